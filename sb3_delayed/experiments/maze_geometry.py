"""The geometry of the continuous deceptive mazes (the maze study's first stage), measured with the
scripted controller: its arrival times at both goals from every cell, the goal a ``gamma = 0.99`` agent and a
``Phi_1`` (GSAC) agent would prefer at those times (``geometry.csv``, ``geometry.png``), the mazes' top
views (``render.png``), and the contested cells read back from ``geometry.csv`` (where a ``gamma = 0.99``
agent prefers the deceptive goal).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import sb3_delayed.envs  # noqa: F401  (registers the maze ids)
from sb3_delayed.compare.storage import atomic_save, atomic_write_text
from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.evaluation import GOALS, PerCellEvaluation, plot_per_cell

MAZES = {"SMaze": "sb3_delayed/SMaze-v0", "UMaze": "sb3_delayed/UMaze-v0"}
SAC_GAMMA = 0.99


def scripted_arrival(env: gym.Env, cell: tuple[int, int], goal: str) -> tuple[int | None, str | None]:
    """Step at which the scripted controller, started at ``cell``'s centre, reaches a goal, and which."""
    obs, _ = env.reset(options={"reset_cell": cell})
    for step in range(1, env.spec.max_episode_steps + 1):
        obs, _, terminated, truncated, info = env.step(env.unwrapped.expert_action(obs, goal))
        if info["goal"] is not None:
            return step, info["goal"]
        if terminated or truncated:
            break
    return None, None


def measure_geometry(
    out_dir: Path, gsac_gammas: list[float], goal_payment: str = "once"
) -> list[dict[str, Any]]:
    """Arrival times at both goals from every cell (no reset noise) and the goal each criterion prefers."""
    discount = DelayedDiscount(gsac_gammas)
    horizon = gym.spec(MAZES["SMaze"]).max_episode_steps
    phi = discount.eta(horizon)
    # goal_payment="every_step": arriving at step t pays from weight t-1 on, for ever as the learners see it
    # (the time limit truncates and they bootstrap): tail sums of the weights over a long horizon
    long_horizon = 20 * horizon
    tail_phi = np.cumsum(discount.eta(long_horizon)[::-1])[::-1]
    tail_gamma = SAC_GAMMA ** np.arange(long_horizon) / (1.0 - SAC_GAMMA)
    rows = []
    for maze_name, env_id in MAZES.items():
        env = gym.make(env_id, position_noise_range=0.0, goal_payment=goal_payment)
        maze = env.unwrapped
        for cell in maze.start_cells():
            if cell in maze.goal_cells.values():
                continue
            arrival = {goal: scripted_arrival(env, cell, goal) for goal in GOALS}
            t_best, t_deceptive = arrival["best"][0], arrival["deceptive"][0]
            row = {
                "maze": maze_name,
                "row": cell[0],
                "col": cell[1],
                "cells_to_best": int(maze.goal_distances["best"][cell]),
                "cells_to_deceptive": int(maze.goal_distances["deceptive"][cell]),
                "steps_to_best": t_best,
                "steps_to_deceptive": t_deceptive,
            }
            if t_best is not None and t_deceptive is not None:
                # a reward arriving at step t is weighted gamma^(t-1) (SAC) or Phi_1(t-1) (GSAC). gamma^t
                # decreases, so SAC's best plan is the fastest arrival; Phi_1 rises up to t ~ 1/(1-gamma), so
                # GSAC's best plan arrives at the latest step <= horizon that maximises it (the ball can wait)
                best_weight = phi[t_best - 1 : horizon].max()
                deceptive_weight = phi[t_deceptive - 1 : horizon].max()
                sac_values = (1.0 * SAC_GAMMA ** (t_best - 1), 0.8 * SAC_GAMMA ** (t_deceptive - 1))
                if goal_payment == "every_step":
                    # a paying absorbing goal: tail sums decrease, both criteria arrive as fast as they can
                    best_weight, deceptive_weight = tail_phi[t_best - 1], tail_phi[t_deceptive - 1]
                    sac_values = (tail_gamma[t_best - 1], 0.8 * tail_gamma[t_deceptive - 1])
                gsac_values = (1.0 * best_weight, 0.8 * deceptive_weight)
                row["sac_prefers"] = "best" if sac_values[0] >= sac_values[1] else "deceptive"
                row["gsac_prefers"] = "best" if gsac_values[0] >= gsac_values[1] else "deceptive"
            rows.append(row)
        env.close()
    columns = list(rows[0])[:7]
    buffer = io.StringIO()
    buffer.write(
        f"# scripted controller, no reset noise, action_repeat={maze.action_repeat}; SAC gamma={SAC_GAMMA}; "
        f"GSAC gammas={gsac_gammas} (arrival at the best step <= {horizon}); goal_payment={goal_payment}\n"
    )
    writer = csv.DictWriter(buffer, fieldnames=columns + ["sac_prefers", "gsac_prefers"], lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(out_dir / "geometry.csv", buffer.getvalue())
    return rows


def plot_geometry(rows: list[dict[str, Any]], out_dir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 4, figsize=(11, 4.2))
    for maze_index, (maze_name, env_id) in enumerate(MAZES.items()):
        maze = gym.make(env_id).unwrapped
        for algo_index, algo in enumerate(("sac", "gsac")):  # the criteria: gamma = 0.99 and Phi_1
            value = np.full(np.shape(maze.maze_map), np.nan)
            for row in rows:
                if row["maze"] == maze_name and row.get(f"{algo}_prefers"):
                    value[row["row"], row["col"]] = 1.0 if row[f"{algo}_prefers"] == "best" else 0.8
            for goal, cell in maze.goal_cells.items():
                value[cell] = maze.goal_rewards[goal]
            no_share = {goal: np.full_like(value, np.nan) for goal in GOALS}
            grid = PerCellEvaluation(
                env_id, np.asarray(maze.maze_map), dict(maze.goal_cells), value, no_share, 0
            )
            label = "gamma=0.99" if algo == "sac" else "Phi_1 (GSAC)"
            plot_per_cell(
                grid,
                ax=axes[2 * maze_index + algo_index],
                vmin=0.7,
                vmax=1.0,
                title=f"{maze_name}: goal preferred by\n{label} (scripted times)",
            )
    figure.tight_layout()
    atomic_save(out_dir / "geometry.png", lambda path: figure.savefig(path, format="png", dpi=130))
    plt.close(figure)


def plot_renders(out_dir: Path) -> None:
    """MuJoCo top views of both mazes (``render_mode="rgb_array"``), the ball in a middle free cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(MAZES), figsize=(3.2 * len(MAZES), 3.4))
    for ax, (maze_name, env_id) in zip(axes, MAZES.items(), strict=True):
        env = gym.make(env_id, render_mode="rgb_array")
        cells = env.unwrapped.start_cells()
        env.reset(seed=0, options={"reset_cell": cells[len(cells) // 2]})
        ax.imshow(env.render())
        ax.set_title(f"{maze_name}: best goal green, deceptive blue, ball orange", fontsize=7)
        ax.axis("off")
        env.close()
    figure.tight_layout()
    atomic_save(out_dir / "render.png", lambda path: figure.savefig(path, format="png", dpi=130))
    plt.close(figure)


def contested_geometry(out_dir: Path) -> list[dict[str, str]]:
    """The rows of the folder's ``geometry.csv`` whose cell makes a ``gamma = 0.99`` agent prefer the
    deceptive goal (where SAC is expected to be deceived), by maze, nearest the best goal first; none
    without ``geometry.csv``."""
    path = out_dir / "geometry.csv"
    if not path.is_file():
        return []
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    rows = [row for row in csv.DictReader(lines) if row.get("sac_prefers") == "deceptive"]
    return sorted(rows, key=lambda row: (row["maze"], int(row.get("cells_to_best") or 0)))


def contested_cells(out_dir: Path) -> dict[str, list[tuple[int, int]]]:
    """Per maze, the contested cells of :func:`contested_geometry`, as (row, col)."""
    cells: dict[str, list[tuple[int, int]]] = {}
    for row in contested_geometry(out_dir):
        cells.setdefault(row["maze"], []).append((int(row["row"]), int(row["col"])))
    return cells
