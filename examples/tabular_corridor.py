"""Exact corridor solve: the geometric discount (D = 0) against a delayed one (D = 5), with a value map.

    python examples/tabular_corridor.py            # the paper's 2000-cell corridor, gamma = 0.999
    python examples/tabular_corridor.py --tiny     # a 200-cell corridor (seconds)

The corridor pays 0.9 at cell 0, 1.0 at the last cell and -1 on a penalty zone in between. Delayed
policy iteration finds each criterion's policy exactly (one direct solve per level, no sampling);
the figure shows each policy's value per start cell (divided by the criterion's mass, so 1 means
"sits in the best cell from step 0") and where it ends. Writes ``tabular_corridor.png`` into ``--out``.
"""

from __future__ import annotations

import argparse
import os

import matplotlib

matplotlib.use("Agg")
import gymnasium as gym  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

import sb3_delayed  # noqa: E402, F401  (registers sb3_delayed/Corridor-v0)
from sb3_delayed import DelayedDiscount  # noqa: E402
from sb3_delayed.tabular import DelayedPolicyIteration, evaluate_levels, success_rate  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gamma", type=float, default=0.999)
    parser.add_argument("--delay", type=int, default=5)
    parser.add_argument("--out", default="results/examples")
    parser.add_argument("--tiny", action="store_true",
                        default=os.environ.get("SB3_DELAYED_EXAMPLE_TINY") == "1",
                        help="a 200-cell corridor (also SB3_DELAYED_EXAMPLE_TINY=1)")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)

    # the registered corridor: 2000 cells, penalty on 990..1010; tiny: 200 cells, penalty on 90..110
    env_kwargs = {"n_states": 200, "penalty_cells": (90, 110)} if args.tiny else {}
    corridor = gym.make("sb3_delayed/Corridor-v0", **env_kwargs).unwrapped
    mdp = corridor.to_mdp()  # TabularMDP: sparse (S*A, S) transitions, rewards r(s, a)

    fig, (values_ax, ends_ax) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for delay in (0, args.delay):
        discount = DelayedDiscount([args.gamma] * (delay + 1))  # all gamma_d equal; criterion L_D
        # start from the gamma_0-optimal policy (init="geometric", the default)
        result = DelayedPolicyIteration(mdp, discount).solve()
        rate = success_rate(mdp, result.policy, corridor.goal_states)
        print(f"D = {delay}: converged={result.converged} after {result.n_iter} steps, "
              f"success rate {rate:.4f}")

        # exact values of every level; the criterion's value is level D's, V(s) = Q_D(s, pi(s))
        q = evaluate_levels(mdp, discount, result.policy)
        value = q[-1][range(mdp.n_states), result.policy] / discount.mass()
        values_ax.plot(value, label=f"D = {delay}")
        reaches = success_rate(mdp, result.policy, corridor.goal_states, per_state=True)
        ends_ax.plot(reaches.astype(float) + 0.02 * delay, label=f"D = {delay} (success {rate:.4f})")

    first, last = corridor.penalty_cells
    for ax in (values_ax, ends_ax):
        ax.axvspan(first, last, color="red", alpha=0.15, lw=0)
    values_ax.set(ylabel="value / mass", title=f"corridor, gamma = {args.gamma}: exact values per start cell")
    ends_ax.set(xlabel="start cell", ylabel="reaches best end", yticks=[0, 1])
    values_ax.legend()
    ends_ax.legend(loc="center right")
    fig.tight_layout()
    path = os.path.join(args.out, "tabular_corridor.png")
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
