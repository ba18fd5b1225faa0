"""Grid-maze geometry shared by the mazes and their drawing: cells and the four moves.

It sits below both :mod:`sb3_delayed.envs.grid_maze` and :mod:`sb3_delayed.envs.rendering`, so
neither has to import the other's module for these constants.
"""

from __future__ import annotations

import numpy as np

#: a grid cell, (row, column)
Cell = tuple[int, int]

#: action index -> (row step, column step): up, right, down, left
MOVES: np.ndarray = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]], dtype=np.int64)
ACTION_NAMES: tuple[str, ...] = ("up", "right", "down", "left")
