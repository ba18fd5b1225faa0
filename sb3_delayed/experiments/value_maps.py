"""Paper Figure 1: U-maze optimal values and greedy arrows, gamma = 0.99 geometric against delayed.

(a) the maze and its rewards, (b) the gamma = 0.99 optimal value and policy, (c) the optimal stationary
policy of the delayed criterion L_D (``gamma_i = 0.99 - i/1000``, delayed policy iteration started from
the gamma_0-optimal policy). Values are divided by the criterion's mass ``sum_t Phi_D(t)``, so both
maps read in reward units, on one colour scale. Cells whose policy ends in the deceptive cell are
hatched. Also draws ``mazes.png``, the three mazes side by side (paper Figure 3).

    python -m sb3_delayed.experiments.value_maps --delay 5
"""

from __future__ import annotations

import csv

import numpy as np

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.experiments.common import MAZE_TITLES, Recorder, make_maze, output_parser, paper_discount


def solve_maze(maze_name: str, discount: DelayedDiscount, max_iter: int | None = None) -> dict:
    """Delayed policy iteration from the gamma_0-optimal policy on a maze.

    Returns a dict with the ``env``, the ``result`` of the solver, the normalised state value
    ``value`` (S,) of its policy, and the boolean (S,) masks ``to_best`` / ``to_deceptive`` of the
    start cells whose trajectory ends in the best / deceptive cell.
    """
    from sb3_delayed.tabular import DelayedPolicyIteration, success_rate

    env = make_maze(maze_name)
    mdp = env.to_mdp()
    result = DelayedPolicyIteration(mdp, discount, init="geometric", max_iter=max_iter).solve()
    states = np.arange(mdp.n_states)
    # V_eta(s) = sum_d w_d Q_d(s, pi(s)), normalised by the mass of eta
    value = np.tensordot(discount.weights, result.q[:, states, result.policy], axes=1) / discount.mass()
    return {
        "env": env,
        "result": result,
        "value": value,
        "to_best": np.asarray(success_rate(mdp, result.policy, [env.best_state], per_state=True), dtype=bool),
        "to_deceptive": np.asarray(
            success_rate(mdp, result.policy, [env.deceptive_state], per_state=True), dtype=bool
        ),
    }


def plot_mazes(path) -> None:
    """Paper Figure 3: the three mazes and their rewards, side by side."""
    import matplotlib.pyplot as plt

    from sb3_delayed.envs.rendering import draw_maze

    envs = {name: make_maze(name) for name in MAZE_TITLES}
    widths = [env.free_mask.shape[1] for env in envs.values()]
    figure, axes = plt.subplots(
        1, len(envs), figsize=(0.24 * sum(widths) + 1, 4.2), gridspec_kw={"width_ratios": widths}
    )
    for ax, (name, env) in zip(axes, envs.items(), strict=True):
        draw_maze(ax, env, title=f"{MAZE_TITLES[name]} ({env.n_states} cells)")
    figure.suptitle(
        "Hard-exploration mazes: best +1 (green), deceptive +0.9 (blue), penalty -1 (red)", fontsize=10
    )
    figure.tight_layout()
    figure.savefig(path, dpi=130)
    plt.close(figure)


def main(argv: list[str] | None = None) -> None:
    parser = output_parser(__doc__.splitlines()[0])
    parser.add_argument("--delay", type=int, default=5, help="delay D of the delayed criterion (default 5)")
    parser.add_argument("--maze", default="umaze", help="umaze (default), tmaze or randommaze")
    args = parser.parse_args(argv)
    # U-maze (the paper's figure): value_maps.*; other mazes: value_maps_<maze>.*
    stem = "value_maps" if args.maze == "umaze" else f"value_maps_{args.maze}"
    recorder = Recorder("value_maps", args.out, argv, stem=stem)

    geometric = solve_maze(args.maze, DelayedDiscount([0.99]))
    delayed = solve_maze(args.maze, paper_discount(args.delay))
    env = geometric["env"]

    with open(args.out / f"{stem}.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "state",
                "row",
                "col",
                "reward",
                "geometric_value",
                "geometric_action",
                "geometric_goal",
                "delayed_value",
                "delayed_action",
                "delayed_goal",
            ]
        )

        def goal(run: dict, state: int) -> str:
            return (
                "best" if run["to_best"][state] else ("deceptive" if run["to_deceptive"][state] else "none")
            )

        for state, (row, col) in enumerate(env.cells):
            writer.writerow(
                [
                    state,
                    row,
                    col,
                    env.cell_rewards[state],
                    f"{geometric['value'][state]:.6f}",
                    geometric["result"].policy[state],
                    goal(geometric, state),
                    f"{delayed['value'][state]:.6f}",
                    delayed["result"].policy[state],
                    goal(delayed, state),
                ]
            )

    import matplotlib.pyplot as plt

    from sb3_delayed.envs.rendering import draw_maze

    height, width = env.free_mask.shape
    figure, axes = plt.subplots(3, 1, figsize=(0.42 * width + 1.5, 3 * (0.42 * height + 0.7)))
    draw_maze(
        axes[0],
        env,
        title=f"(a) {MAZE_TITLES[args.maze]}: best +1 (green), deceptive +0.9 (blue), penalty -1 (red)",
    )
    n_moving = env.n_states - 2
    # one colour scale for both maps: the delayed values are nearly flat at the best reward
    value_range = (min(geometric["value"].min(), delayed["value"].min()), 1.0)
    for ax, run, label in (
        (axes[1], geometric, r"(b) geometric $\gamma$ = 0.99"),
        (axes[2], delayed, rf"(c) delayed $L_{{{args.delay}}}$, $\gamma_i$ = 0.99 - i/1000"),
    ):
        share = (run["to_deceptive"].sum() - 1) / n_moving
        image = draw_maze(
            ax,
            env,
            values=run["value"],
            policy=run["result"].policy,
            value_range=value_range,
            title=f"{label}: {share:.0%} of the other cells go to the deceptive cell (hatched)",
        )
        for state in np.flatnonzero(run["to_deceptive"]):
            row, col = env.cells[state]
            ax.add_patch(
                plt.Rectangle(
                    (col - 0.5, row - 0.5), 1, 1, fill=False, hatch="///", edgecolor="white", linewidth=0
                )
            )
        figure.colorbar(image, ax=ax, fraction=0.025, pad=0.01, label="value / mass")
    figure.tight_layout()
    figure.savefig(args.out / f"{stem}.png", dpi=130)
    plt.close(figure)
    notes = "\n".join(
        f"{name}: converged={run['result'].converged} n_iter={run['result'].n_iter} "
        f"cells to deceptive={int(run['to_deceptive'].sum()) - 1}/{n_moving} "
        f"cells to best={int(run['to_best'].sum()) - 1}/{n_moving}"
        for name, run in (("geometric", geometric), (f"delayed D={args.delay}", delayed))
    )
    print(notes)
    plot_mazes(args.out / "mazes.png")
    recorder.finish(notes)


if __name__ == "__main__":
    main()
