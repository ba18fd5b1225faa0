"""Exact grid-maze solve: value maps and policies of gamma = 0.99 and of the delayed criterion L_D.

    python examples/tabular_grid_maze.py                     # U-maze, D = 5
    python examples/tabular_grid_maze.py --maze tmaze        # also: randommaze
    python examples/tabular_grid_maze.py --tiny              # D = 2 (seconds either way)

The best cell (+1, green) lies behind penalty cells (-1, red); the deceptive cell (+0.9, blue) is
easy to reach. Both reward cells are absorbing and pay at every step. The geometric optimum heads for
the deceptive cell from most of the maze; the delayed criterion crosses the penalty to the best cell.
Writes ``tabular_grid_maze.png`` into ``--out``.
"""

from __future__ import annotations

import argparse
import os

import matplotlib

matplotlib.use("Agg")
import gymnasium as gym  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

import sb3_delayed  # noqa: E402, F401  (registers the grid mazes)
from sb3_delayed import DelayedDiscount  # noqa: E402
from sb3_delayed.envs.rendering import draw_maze  # noqa: E402
from sb3_delayed.tabular import DelayedPolicyIteration, average_reward, success_rate  # noqa: E402

MAZES = {"umaze": "sb3_delayed/GridUMaze-v0", "tmaze": "sb3_delayed/GridTMaze-v0",
         "randommaze": "sb3_delayed/GridRandomMaze-v0"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maze", choices=sorted(MAZES), default="umaze")
    parser.add_argument("--delay", type=int, default=5)
    parser.add_argument("--out", default="results/examples")
    parser.add_argument("--tiny", action="store_true",
                        default=os.environ.get("SB3_DELAYED_EXAMPLE_TINY") == "1",
                        help="delay 2 (also SB3_DELAYED_EXAMPLE_TINY=1)")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    delay = 2 if args.tiny else args.delay

    maze = gym.make(MAZES[args.maze]).unwrapped
    mdp = maze.to_mdp()  # the exact TabularMDP of the maze (deterministic moves, uniform start)
    best = [maze.best_state]

    # the paper's maze discounts gamma_i = 0.99 - i/1000, criterion L_D (weight one-hot on level D)
    criteria = {"gamma = 0.99 (D = 0)": DelayedDiscount([0.99]),
                f"delayed, D = {delay}": DelayedDiscount([0.99 - i / 1000 for i in range(delay + 1)])}
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.4))
    for ax, (name, discount) in zip(axes, criteria.items(), strict=True):
        result = DelayedPolicyIteration(mdp, discount, init="geometric").solve()
        # value of the criterion per start cell, divided by its mass (1 = in the best cell from step 0)
        value = result.q[-1][range(mdp.n_states), result.policy] / discount.mass()
        rate = success_rate(mdp, result.policy, best)
        reward = average_reward(mdp, result.policy, 4000)  # exact (1/T) sum_t E[r_t], uniform start
        print(f"{name}: {result.n_iter} policy-iteration steps, reaches the best cell from {rate:.0%} "
              f"of the cells, average reward over 4000 steps {reward:.4f}")
        image = draw_maze(ax, maze, values=value, policy=result.policy, value_range=(0, 1),
                          title=f"{name}: best cell from {rate:.0%}")
        fig.colorbar(image, ax=ax, fraction=0.03)
    fig.tight_layout()
    path = os.path.join(args.out, "tabular_grid_maze.png")
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
