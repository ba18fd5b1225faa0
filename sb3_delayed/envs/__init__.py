"""Gymnasium environments of sb3-delayed, registered under the ``sb3_delayed/`` namespace.

Entry points are strings, so registering costs nothing: each module is imported on ``gym.make``.
:func:`import_gym_packages` imports the modules that register other environments (``--gym-packages``),
with gymnasium-robotics made to work on newer MuJoCo releases (``sb3_delayed.envs.robotics``).
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Sequence

import gymnasium as gym

from sb3_delayed.envs import robotics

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


def import_gym_packages(packages: Sequence[str]) -> None:
    """Import each module of ``packages`` (they register environments, as rl-zoo's ``--gym-packages``), then
    patch gymnasium-robotics' joint helpers where the installed MuJoCo needs it (when it is imported).

    :raises ImportError: a package cannot be imported (the message names it)
    """
    if isinstance(packages, str):
        raise TypeError(f"packages must be a sequence of module names, not the string {packages!r}")
    for package in packages:
        importlib.import_module(package)
    robotics.patch_if_imported()


register_envs()
try:  # gymnasium-robotics imported before sb3_delayed
    robotics.patch_if_imported()
except RuntimeError as error:  # a MuJoCo the patch does not cover: only its robotics envs fail, when made
    warnings.warn(str(error), stacklevel=2)
