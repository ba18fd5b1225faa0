"""Gymnasium environments of sb3-delayed, registered under the ``sb3_delayed/`` namespace.

Entry points are strings, so registering costs nothing: each module is imported on ``gym.make``.
"""

from __future__ import annotations

import gymnasium as gym

# id -> (entry point, max_episode_steps)
ENV_IDS: dict[str, tuple[str, int]] = {
    "sb3_delayed/Corridor-v0": ("sb3_delayed.envs.corridor:CorridorEnv", 4000),
    "sb3_delayed/GridUMaze-v0": ("sb3_delayed.envs.grid_maze:GridUMazeEnv", 4000),
    "sb3_delayed/GridTMaze-v0": ("sb3_delayed.envs.grid_maze:GridTMazeEnv", 4000),
    "sb3_delayed/GridRandomMaze-v0": ("sb3_delayed.envs.grid_maze:GridRandomMazeEnv", 4000),
    "sb3_delayed/SMaze-v0": ("sb3_delayed.envs.point_maze:SMazeEnv", 100),
    "sb3_delayed/UMaze-v0": ("sb3_delayed.envs.point_maze:UMazeEnv", 100),
}


def register_envs() -> None:
    """Register every environment of the package (idempotent)."""
    for env_id, (entry_point, max_episode_steps) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=max_episode_steps)


register_envs()
