"""Gymnasium environments of sb3-delayed, registered under the ``sb3_delayed/`` namespace.

Entry points are strings, so registering costs nothing: each module is imported on ``gym.make``.
"""

from __future__ import annotations

import gymnasium as gym

ENV_IDS: dict[str, dict] = {
    "sb3_delayed/Corridor-v0": {"entry_point": "sb3_delayed.envs.corridor:CorridorEnv", "max_episode_steps": 4000},
    "sb3_delayed/GridUMaze-v0": {"entry_point": "sb3_delayed.envs.grid_maze:GridUMazeEnv", "max_episode_steps": 4000},
    "sb3_delayed/GridTMaze-v0": {"entry_point": "sb3_delayed.envs.grid_maze:GridTMazeEnv", "max_episode_steps": 4000},
    "sb3_delayed/GridRandomMaze-v0": {
        "entry_point": "sb3_delayed.envs.grid_maze:GridRandomMazeEnv",
        "max_episode_steps": 4000,
    },
    "sb3_delayed/SMaze-v0": {"entry_point": "sb3_delayed.envs.point_maze:SMazeEnv", "max_episode_steps": 100},
    "sb3_delayed/UMaze-v0": {"entry_point": "sb3_delayed.envs.point_maze:UMazeEnv", "max_episode_steps": 100},
}


def register_envs() -> None:
    """Register every environment of the package (idempotent)."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, **kwargs)


register_envs()
