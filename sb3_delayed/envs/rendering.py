"""Matplotlib drawing of grid mazes: walls, reward cells, a value map and a policy's arrows.

The functions take any object with a grid maze's attributes (:class:`DrawableMaze`, which
:class:`~sb3_delayed.envs.grid_maze.GridMazeEnv` is), so this module does not import the mazes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

from sb3_delayed.envs.grid_geometry import MOVES, Cell

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.image import AxesImage


class DrawableMaze(Protocol):
    """What drawing needs of a grid maze (the attributes of a ``GridMazeEnv``)."""

    free_mask: np.ndarray  #: (rows, cols) bool, True on free cells
    cells: np.ndarray  #: (S, 2) (row, col) of every state
    best_cell: Cell
    deceptive_cell: Cell
    penalty_cells: Sequence[Cell]
    best_state: int
    deceptive_state: int

    @property
    def n_states(self) -> int: ...


BEST_COLOR = "#2ca02c"
DECEPTIVE_COLOR = "#1f77b4"
PENALTY_COLOR = "#d62728"
WALL_COLOR = "#3b3b3b"


def draw_maze(
    ax: Axes,
    env: DrawableMaze,
    values: np.ndarray | None = None,
    policy: np.ndarray | None = None,
    agent_state: int | None = None,
    cmap: str = "viridis",
    value_range: tuple[float, float] | None = None,
    title: str | None = None,
) -> AxesImage | None:
    """Draw ``env`` on ``ax``; returns the value image (for a colour bar) or ``None``.

    :param values: (S,) value per free cell, drawn as a colour map (walls stay dark).
    :param policy: (S,) deterministic actions, drawn as arrows (not on absorbing cells).
    :param agent_state: state index of the agent, drawn as a black dot.
    :param value_range: (vmin, vmax) of the colour map; default the range of ``values``.
    """
    from matplotlib.colors import ListedColormap

    height, width = env.free_mask.shape
    ax.imshow(
        np.where(env.free_mask, 0.0, 1.0),
        cmap=ListedColormap(["white", WALL_COLOR]),
        vmin=0,
        vmax=1,
        interpolation="nearest",
    )
    image = None
    if values is not None:
        values = np.asarray(values, dtype=np.float64)
        grid = np.full((height, width), np.nan)
        grid[env.cells[:, 0], env.cells[:, 1]] = values
        vmin, vmax = value_range if value_range is not None else (np.nanmin(values), np.nanmax(values))
        image = ax.imshow(
            np.ma.masked_invalid(grid), cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest"
        )
    if policy is not None:
        policy = np.asarray(policy, dtype=np.int64)
        moving = np.ones(env.n_states, dtype=bool)
        moving[[env.best_state, env.deceptive_state]] = False
        rows, cols = env.cells[moving, 0], env.cells[moving, 1]
        steps = MOVES[policy[moving]]
        ax.quiver(
            cols,
            rows,
            steps[:, 1],
            -steps[:, 0],
            color="white" if values is not None else "black",
            pivot="middle",
            scale=1.6,
            scale_units="xy",
            width=0.006,
            headwidth=4,
        )
    penalty = np.asarray(env.penalty_cells).reshape(-1, 2)
    ax.scatter(
        penalty[:, 1],
        penalty[:, 0],
        s=40,
        c=PENALTY_COLOR,
        marker="o",
        edgecolors="white",
        linewidths=0.5,
        zorder=3,
    )
    ax.scatter([env.best_cell[1]], [env.best_cell[0]], s=140, c=BEST_COLOR, edgecolors="white", zorder=4)
    ax.scatter(
        [env.deceptive_cell[1]],
        [env.deceptive_cell[0]],
        s=140,
        c=DECEPTIVE_COLOR,
        edgecolors="white",
        zorder=4,
    )
    if agent_state is not None:
        row, col = env.cells[int(agent_state)]
        ax.scatter([col], [row], s=60, c="black", marker="s", zorder=5)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_xlim(-0.5, width - 0.5)
    ax.set_ylim(height - 0.5, -0.5)
    if title:
        ax.set_title(title, fontsize=9)
    return image


def maze_rgb_array(
    env: DrawableMaze,
    agent_state: int | None = None,
    policy: np.ndarray | None = None,
    values: np.ndarray | None = None,
    pixels_per_cell: int = 24,
) -> np.ndarray:
    """Render ``env`` to an (H, W, 3) uint8 image with an off-screen matplotlib canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    height, width = env.free_mask.shape
    dpi = 100
    figure = Figure(figsize=(width * pixels_per_cell / dpi, height * pixels_per_cell / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(figure)
    ax = figure.add_axes((0, 0, 1, 1))
    draw_maze(ax, env, values=values, policy=policy, agent_state=agent_state)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
