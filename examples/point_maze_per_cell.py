"""A continuous maze end to end: train SAC and GSAC, evaluate from every start cell, draw the grids.

    python examples/point_maze_per_cell.py --maze UMaze --timesteps 30000   # about the benchmark's budget
    python examples/point_maze_per_cell.py --tiny                           # 200 steps, 1 episode per cell

``sb3_delayed/UMaze-v0`` and ``SMaze-v0`` (the ``mujoco`` extra) are a MuJoCo ball in a 14-cell corridor
with the best goal (+1.0) at one end and a deceptive one (+0.8) at the other. ``evaluate_per_cell``
starts deterministic episodes in every free cell; ``plot_per_cell`` draws the mean return per start
cell (the paper's figure). The full multi-seed study is ``benchmarks/mazes.py``. Writes
``point_maze_per_cell.png`` and one ``.npz`` grid per algorithm into ``--out``.
"""

from __future__ import annotations

import argparse
import os

import matplotlib

matplotlib.use("Agg")
import gymnasium as gym  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch as th  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402

import sb3_delayed  # noqa: E402, F401  (registers the mazes)
from sb3_delayed import GSAC  # noqa: E402
from sb3_delayed.evaluation import evaluate_per_cell, plot_per_cell  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maze", choices=["UMaze", "SMaze"], default="UMaze")
    parser.add_argument("--timesteps", type=int, default=30_000)
    parser.add_argument("--episodes-per-cell", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="results/examples")
    parser.add_argument("--tiny", action="store_true",
                        default=os.environ.get("SB3_DELAYED_EXAMPLE_TINY") == "1",
                        help="200 steps, 1 episode per cell (also SB3_DELAYED_EXAMPLE_TINY=1)")
    args = parser.parse_args()
    if args.tiny:  # a smoke run of the pipeline: the policies learn nothing in 200 steps
        args.timesteps, args.episodes_per_cell = 200, 1
    os.makedirs(args.out, exist_ok=True)
    th.set_num_threads(1)
    env_id = f"sb3_delayed/{args.maze}-v0"

    env = gym.make(env_id)  # obs = (x, y, vx, vy); action = 2-D force in [-1, 1]
    print(f"{env_id}: start cells {env.unwrapped.start_cells()}")
    # the same settings for both; GSAC adds one level (delay 1, gammas [0.99, 0.99])
    settings = dict(learning_starts=min(1000, args.timesteps // 2), seed=args.seed)
    models = {"SAC": SAC("MlpPolicy", env, **settings),
              "GSAC (delay 1)": GSAC("MlpPolicy", env, delay=1, gammas=[0.99, 0.99], **settings)}

    fig, axes = plt.subplots(1, len(models), figsize=(4.5 * len(models), 4.5))
    for ax, (name, model) in zip(axes, models.items(), strict=True):
        model.learn(args.timesteps)
        grid = evaluate_per_cell(model, env_id, episodes_per_cell=args.episodes_per_cell, seed=args.seed)
        # (rows, cols) grids, NaN on walls: mean return, share of episodes reaching each goal, ...
        cells = ~np.isnan(grid.mean_return)
        print(f"{name}: mean return {np.mean(grid.mean_return[cells]):.3f}, episodes reaching the best goal "
              f"{np.mean(grid.goal_share['best'][cells]):.0%}, the deceptive goal "
              f"{np.mean(grid.goal_share['deceptive'][cells]):.0%}")
        grid.save(os.path.join(args.out, f"point_maze_{name.split()[0].lower()}.npz"))
        plot_per_cell(grid, ax=ax, title=f"{name}, {args.timesteps} steps")
    fig.tight_layout()
    path = os.path.join(args.out, "point_maze_per_cell.png")
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
