"""Per-start-cell evaluation of a policy in the continuous mazes, and the paper's per-cell figure.

``evaluate_per_cell`` runs ``episodes_per_cell`` episodes from every free cell of a maze with SB3's
``evaluate_policy`` and returns grids of the mean return and of the share of episodes that ended at
each goal; ``plot_per_cell`` draws one such grid (walls, one coloured square per start cell).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv
from tqdm.auto import tqdm

GOALS = ("best", "deceptive")


class FixedResetCell(gym.Wrapper):
    """Start every episode in ``reset_cell`` (the attribute may be changed between episodes)."""

    def __init__(self, env: gym.Env, reset_cell: tuple[int, int]) -> None:
        super().__init__(env)
        self.reset_cell = tuple(reset_cell)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        return self.env.reset(seed=seed, options={**(options or {}), "reset_cell": self.reset_cell})


@dataclass
class PerCellEvaluation:
    """
    Grids of the maze's shape (``NaN`` on walls) summarising episodes started in each free cell.

    :param env_id: the evaluated environment
    :param maze_map: 0 (free) / 1 (wall) array of the maze
    :param goal_cells: ``{"best": (row, col), "deceptive": (row, col)}``
    :param mean_return: mean undiscounted episode return per start cell
    :param goal_share: per goal, the share of episodes that reached it
    :param nearer_share: per goal, the share of episodes whose ball ended nearer (in cells along the
        maze) to that goal than to the other one (a reached goal counts as nearest); it tells where a
        policy heads even when it does not arrive within the time limit
    :param episodes_per_cell: episodes run from each cell (per seed, once averaged)
    :param n_seeds: how many evaluations were averaged into this one
    :param arrival_step: per start cell, the mean step (1 = the first) at which the episodes that reached a
        goal reached it (``NaN`` where none did); None for files written before it was measured
    """

    env_id: str
    maze_map: np.ndarray
    goal_cells: dict[str, tuple[int, int]]
    mean_return: np.ndarray
    goal_share: dict[str, np.ndarray]
    episodes_per_cell: int
    n_seeds: int = 1
    nearer_share: dict[str, np.ndarray] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    arrival_step: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.maze_map.shape

    def save(self, path: str) -> None:
        """Write the grids to ``path`` in numpy's ``.npz`` format (the name is kept as given)."""
        with open(path, "wb") as handle:
            self._save(handle)

    def _save(self, handle: Any) -> None:
        np.savez(
            handle,
            env_id=self.env_id,
            maze_map=self.maze_map,
            goal_cells=np.array([self.goal_cells[goal] for goal in GOALS]),
            mean_return=self.mean_return,
            best_share=self.goal_share["best"],
            deceptive_share=self.goal_share["deceptive"],
            **{
                f"{goal}_nearer_share": self.nearer_share[goal] for goal in GOALS if goal in self.nearer_share
            },
            episodes_per_cell=self.episodes_per_cell,
            n_seeds=self.n_seeds,
            **({} if self.arrival_step is None else {"arrival_step": self.arrival_step}),
        )

    @classmethod
    def load(cls, path: str) -> PerCellEvaluation:
        """Read a file written by :meth:`save`."""
        with np.load(path) as data:
            return cls(
                env_id=str(data["env_id"]),
                maze_map=data["maze_map"],
                goal_cells={
                    goal: tuple(int(v) for v in cell)
                    for goal, cell in zip(GOALS, data["goal_cells"], strict=True)
                },
                mean_return=data["mean_return"],
                goal_share={goal: data[f"{goal}_share"] for goal in GOALS},
                nearer_share={
                    goal: data[f"{goal}_nearer_share"] for goal in GOALS if f"{goal}_nearer_share" in data
                },
                episodes_per_cell=int(data["episodes_per_cell"]),
                n_seeds=int(data["n_seeds"]),
                arrival_step=data["arrival_step"] if "arrival_step" in data else None,
            )

    @classmethod
    def average(cls, evaluations: Sequence[PerCellEvaluation]) -> PerCellEvaluation:
        """Cell-wise mean of evaluations of the same maze (e.g. over training seeds)."""
        if len(evaluations) == 0:
            raise ValueError("evaluations must not be empty")
        first = evaluations[0]
        if any(not np.array_equal(e.maze_map, first.maze_map) for e in evaluations):
            raise ValueError("evaluations must all be of the same maze")
        return cls(
            env_id=first.env_id,
            maze_map=first.maze_map,
            goal_cells=first.goal_cells,
            mean_return=np.mean([e.mean_return for e in evaluations], axis=0),
            goal_share={goal: np.mean([e.goal_share[goal] for e in evaluations], axis=0) for goal in GOALS},
            nearer_share={
                goal: np.mean([e.nearer_share[goal] for e in evaluations], axis=0)
                for goal in GOALS
                if all(goal in e.nearer_share for e in evaluations)
            },
            episodes_per_cell=first.episodes_per_cell,
            n_seeds=sum(e.n_seeds for e in evaluations),
            arrival_step=_mean_defined([e.arrival_step for e in evaluations]),
        )


def _mean_defined(grids: Sequence[np.ndarray | None]) -> np.ndarray | None:
    """Cell-wise mean of the defined (non-NaN) entries of the grids; NaN where none is; None if any grid
    is None (an evaluation without arrival steps)."""
    if any(grid is None for grid in grids):
        return None
    stacked = np.stack(grids)
    defined = ~np.isnan(stacked)
    counts = defined.sum(axis=0)
    totals = np.where(defined, stacked, 0.0).sum(axis=0)
    return np.where(counts > 0, totals / np.maximum(counts, 1), np.nan)


def evaluate_per_cell(
    model: BaseAlgorithm,
    env_id: str,
    episodes_per_cell: int = 10,
    deterministic: bool = True,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    progress_bar: bool = False,
    env_wrapper: Callable[[gym.Env], gym.Env] | None = None,
) -> PerCellEvaluation:
    """
    Run ``episodes_per_cell`` episodes of ``model`` from every free cell of a continuous maze.

    Episodes start at the cell centre plus the environment's reset noise (seeded by ``seed`` and the
    cell index, so a call is reproducible) and last at most the registered ``max_episode_steps``.

    :param model: any SB3 model with ``predict`` (e.g. ``SAC``, ``GSAC``)
    :param env_id: a maze id with ``start_cells()``, e.g. ``"sb3_delayed/SMaze-v0"``
    :param episodes_per_cell: episodes per start cell
    :param deterministic: use the deterministic action (the mean of SAC's squashed Gaussian)
    :param seed: base seed of the reset noise
    :param env_kwargs: keyword arguments for ``gym.make``
    :param progress_bar: show a tqdm bar over the cells
    :param env_wrapper: the wrapper the model was trained with (e.g. rl-zoo's ``env_wrapper`` entry, from
        ``rl_zoo3.utils.get_wrapper_class``), put around the maze that starts at the chosen cell
    :return: the grids of mean return and of goal shares
    """
    if episodes_per_cell < 1:
        raise ValueError(f"episodes_per_cell must be >= 1, got {episodes_per_cell}")
    env = gym.make(env_id, **(env_kwargs or {}))
    maze = env.unwrapped
    if not hasattr(maze, "start_cells"):
        raise ValueError(f"env_id={env_id!r} has no start_cells(): not a continuous maze of this package")
    maze_map = np.asarray(maze.maze_map)
    cells = maze.start_cells()
    wrapper = FixedResetCell(env, cells[0])
    wrapped = env_wrapper(wrapper) if env_wrapper is not None else wrapper
    vec_env = DummyVecEnv([lambda: Monitor(wrapped)])

    mean_return = np.full(maze_map.shape, np.nan)
    arrival_step = np.full(maze_map.shape, np.nan)
    goal_share = {goal: np.full(maze_map.shape, np.nan) for goal in GOALS}
    nearer_share = {goal: np.full(maze_map.shape, np.nan) for goal in GOALS}
    for index, cell in enumerate(tqdm(cells, desc=f"per-cell {env_id}", disable=not progress_bar)):
        wrapper.reset_cell = cell
        vec_env.seed(seed + index)
        ends: list[str | None] = []
        nearest: list[str | None] = []
        arrivals: list[int | None] = []
        episode: dict[str, int | None] = {"arrival": None}

        def record_goal(
            local_vars: dict[str, Any],
            _globals: dict[str, Any],
            ends: list = ends,
            nearest: list = nearest,
            arrivals: list = arrivals,
            episode: dict = episode,
        ) -> None:
            info = local_vars["info"]
            if episode["arrival"] is None and info.get("goal") is not None:
                # the first step whose info names a goal is the arrival (the held steps after it name it too)
                episode["arrival"] = int(local_vars["current_lengths"][local_vars["i"]])
            if local_vars["done"]:
                arrivals.append(episode["arrival"])
                episode["arrival"] = None
                ends.append(info.get("goal"))
                # where the ball stopped: the goal nearer along the maze (the reached one if any)
                end_cell = tuple(
                    int(v) for v in maze.maze.cell_xy_to_rowcol(info["terminal_observation"][:2])
                )
                distance = {goal: maze.goal_distances[goal][end_cell] for goal in GOALS}
                if info.get("goal") is not None:
                    nearest.append(info["goal"])
                elif distance["best"] != distance["deceptive"]:
                    nearest.append(min(GOALS, key=lambda goal: distance[goal]))
                else:
                    nearest.append(None)

        returns, _ = evaluate_policy(
            model,
            vec_env,
            n_eval_episodes=episodes_per_cell,
            deterministic=deterministic,
            return_episode_rewards=True,
            callback=record_goal,
        )
        mean_return[cell] = np.mean(returns)
        reached = [step for step in arrivals if step is not None]
        arrival_step[cell] = np.mean(reached) if reached else np.nan
        for goal in GOALS:
            goal_share[goal][cell] = np.mean([end == goal for end in ends])
            nearer_share[goal][cell] = np.mean([end == goal for end in nearest])
    vec_env.close()
    return PerCellEvaluation(
        env_id=env_id,
        maze_map=maze_map,
        goal_cells=dict(maze.goal_cells),
        mean_return=mean_return,
        goal_share=goal_share,
        nearer_share=nearer_share,
        episodes_per_cell=episodes_per_cell,
        arrival_step=arrival_step,
    )


def plot_per_cell(
    evaluation: PerCellEvaluation,
    ax: Any = None,
    quantity: str = "mean_return",
    title: str | None = None,
    vmin: float = 0.0,
    vmax: float = 1.0,
    cmap: str = "viridis",
    annotate: bool = True,
) -> Any:
    """
    Draw one per-cell grid: walls in grey, one coloured square per start cell, goals outlined.

    :param evaluation: the result of :func:`evaluate_per_cell` (or an average of several)
    :param ax: matplotlib axes to draw on (a new figure if ``None``)
    :param quantity: ``"mean_return"``, ``"best_share"``, ``"deceptive_share"``, ``"best_nearer_share"``
        or ``"deceptive_nearer_share"``
    :param title: axes title
    :param vmin: colour scale minimum
    :param vmax: colour scale maximum
    :param cmap: matplotlib colormap name
    :param annotate: write each cell's value in it
    :return: the image (for a colour bar)
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    grids = {"mean_return": evaluation.mean_return, **{f"{g}_share": evaluation.goal_share[g] for g in GOALS}}
    grids.update({f"{g}_nearer_share": evaluation.nearer_share[g] for g in evaluation.nearer_share})
    if quantity not in grids:
        raise ValueError(f"quantity must be one of {sorted(grids)}, got {quantity!r}")
    values = grids[quantity]
    if ax is None:
        _, ax = plt.subplots(figsize=(0.5 * values.shape[1] + 1.0, 0.5 * values.shape[0] + 0.6))
    ax.imshow(np.where(evaluation.maze_map == 1, 1.0, np.nan), cmap="Greys", vmin=0.0, vmax=2.0)
    image = ax.imshow(np.ma.masked_invalid(values), cmap=cmap, vmin=vmin, vmax=vmax)
    for goal, colour in (("best", "tab:green"), ("deceptive", "tab:blue")):
        row, col = evaluation.goal_cells[goal]
        ax.add_patch(Rectangle((col - 0.5, row - 0.5), 1, 1, fill=False, edgecolor=colour, linewidth=2.5))
    if annotate:
        for row, col in zip(*np.nonzero(np.isfinite(values)), strict=True):
            shade = (values[row, col] - vmin) / max(vmax - vmin, 1e-12)
            ax.text(
                col,
                row,
                f"{values[row, col]:.3g}" if abs(values[row, col]) >= 10 else f"{values[row, col]:.2f}",
                ha="center",
                va="center",
                fontsize=6,
                color="black" if shade > 0.6 else "white",
            )
    ax.set_xticks([])
    ax.set_yticks([])
    if title is not None:
        ax.set_title(title, fontsize=9)
    return image
