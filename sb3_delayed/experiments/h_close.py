"""Paper Figure 5: H-close optimal control as the non-stationary horizon H grows, D in {5, 10, 15}.

For each maze, D and H, :class:`HCloseControl` plans ``H+1`` non-stationary steps and then follows
its stationary tail policy; both tails are run (``exact``: the true shifted value of the
gamma_0-optimal policy, ``scaled``: the paper's ``||Gamma^{H+1} w||_1 V*_{gamma_0}``). Metrics as in
``stationary`` (4000 steps from a uniform start, in reward units). The grey reference lines are the
best stationary policy of delayed policy iteration at D = 5 (gamma_0-optimal start and
``--reference-runs`` random starts, best Phi_5-weighted return).

    python -m sb3_delayed.experiments.h_close --delays 5,10,15 --horizons 0-120:4
"""

from __future__ import annotations

import time

from tqdm import tqdm

from sb3_delayed.experiments import common
from sb3_delayed.experiments.stationary import read_rows, write_rows

COLUMNS = ["maze", "delay", "tail", "horizon", "average_reward", "weighted_return", "seconds"]
REFERENCE_COLUMNS = ["maze", "delay", "init", "run", "average_reward", "weighted_return", "converged"]
TAILS = ("exact", "scaled")
DELAY_COLORS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange")


def stationary_reference(mdp, delay: int, runs: int) -> list[dict]:
    """Delayed policy iteration at ``delay`` from the gamma_0-optimal start and ``runs`` random starts."""
    from sb3_delayed.tabular import DelayedPolicyIteration

    discount = common.paper_discount(delay)
    rows = []
    for run in range(runs + 1):
        init, seed = ("geometric", None) if run == 0 else ("random", run)
        result = DelayedPolicyIteration(mdp, discount, init=init, seed=seed).solve()
        average, weighted = common.maze_metrics(mdp, discount, result.policy)
        rows.append(
            {
                "delay": delay,
                "init": init,
                "run": run,
                "average_reward": average,
                "weighted_return": weighted,
                "converged": bool(result.converged),
            }
        )
    return rows


def run_h_close(mazes: list[str], delays: list[int], horizons: list[int], tails=TAILS) -> list[dict]:
    """Every (maze, D, tail, H) solve of the study, as CSV rows."""
    from sb3_delayed.tabular import HCloseControl

    mdps = {maze: common.make_maze(maze).to_mdp() for maze in mazes}
    jobs = [
        (maze, delay, tail, horizon)
        for maze in mazes
        for delay in delays
        for tail in tails
        for horizon in horizons
    ]
    rows = []
    for maze, delay, tail, horizon in tqdm(jobs, desc="h_close", unit="solve"):
        discount = common.paper_discount(delay)
        start = time.perf_counter()
        result = HCloseControl(mdps[maze], discount, horizon, tail=tail).solve()
        seconds = time.perf_counter() - start
        average, weighted = common.maze_metrics(
            mdps[maze], discount, result.policies, tail_policy=result.tail_policy
        )
        rows.append(
            {
                "maze": maze,
                "delay": delay,
                "tail": tail,
                "horizon": horizon,
                "average_reward": average,
                "weighted_return": weighted,
                "seconds": seconds,
            }
        )
    return rows


def line_width(index: int, count: int) -> float:
    """Decreasing widths, so that curves which coincide stay visible under each other."""
    return 1.2 + 2.4 * (count - 1 - index) / max(count - 1, 1)


def plot_h_close(rows: list[dict], references: list[dict], path) -> None:
    """Rows: tails; columns: mazes. Solid: average reward, dashed: normalised Phi_D-weighted return."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    mazes = list(dict.fromkeys(row["maze"] for row in rows))
    tails = list(dict.fromkeys(row["tail"] for row in rows))
    delays = sorted({row["delay"] for row in rows})
    figure, axes = plt.subplots(
        len(tails), len(mazes), figsize=(4.6 * len(mazes), 3.4 * len(tails)), squeeze=False, sharex=True
    )
    for i, tail in enumerate(tails):
        for j, maze in enumerate(mazes):
            ax = axes[i][j]
            for k, delay in enumerate(delays):
                selected = sorted(
                    (
                        row
                        for row in rows
                        if row["maze"] == maze and row["tail"] == tail and row["delay"] == delay
                    ),
                    key=lambda row: row["horizon"],
                )
                horizons = [row["horizon"] for row in selected]
                color, width = DELAY_COLORS[k % len(DELAY_COLORS)], line_width(k, len(delays))
                ax.plot(horizons, [row["average_reward"] for row in selected], "-", color=color, lw=width)
                ax.plot(horizons, [row["weighted_return"] for row in selected], "--", color=color, lw=width)
            maze_references = [row for row in references if row["maze"] == maze]
            if maze_references:
                best = max(maze_references, key=lambda row: row["weighted_return"])
                ax.axhline(best["average_reward"], color="gray", lw=1.2, alpha=0.8)
                ax.axhline(best["weighted_return"], color="gray", lw=1.2, ls="--", alpha=0.8)
            ax.axhline(common.best_average_reward(maze), color="black", lw=1.0, ls=":")
            ax.set_title(f"{common.MAZE_TITLES.get(maze, maze)}, tail = {tail}", fontsize=10)
            ax.grid(alpha=0.3)
            if i == len(tails) - 1:
                ax.set_xlabel("non-stationary horizon H")
        axes[i][0].set_ylabel("reward units")
    handles = [
        Line2D(
            [],
            [],
            color=DELAY_COLORS[k % len(DELAY_COLORS)],
            lw=line_width(k, len(delays)),
            label=f"D = {delay}",
        )
        for k, delay in enumerate(delays)
    ]
    reference_delay = references[0]["delay"] if references else None
    handles += [
        Line2D([], [], color="black", ls="-", label="average reward over 4000 steps"),
        Line2D([], [], color="black", ls="--", label=r"$\Phi_D$-weighted return / $\sum\Phi_D$"),
    ]
    handles.append(Line2D([], [], color="black", ls=":", label="best possible average reward"))
    if reference_delay is not None:
        handles.append(
            Line2D([], [], color="gray", lw=1.2, label=f"best stationary policy, D = {reference_delay}")
        )
    figure.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    figure.suptitle(
        "H-close optimal control: H+1 planned steps, then the stationary tail policy", fontsize=10
    )
    figure.tight_layout(rect=(0, 0.05, 1, 0.97))
    figure.savefig(path, dpi=130)
    plt.close(figure)


def main(argv: list[str] | None = None) -> None:
    parser = common.output_parser(__doc__.splitlines()[0])
    parser.add_argument(
        "--mazes", default=",".join(common.MAZES), help=f"comma list of {', '.join(common.MAZES)}"
    )
    parser.add_argument("--delays", type=common.parse_int_list, default=[5, 10, 15], help="default 5,10,15")
    parser.add_argument(
        "--horizons",
        type=common.parse_int_list,
        default=list(range(0, 121, 4)),
        help="H values, e.g. 0-120:4 (default)",
    )
    parser.add_argument("--tails", default="exact,scaled", help="comma list of exact, scaled")
    parser.add_argument("--reference-delay", type=int, default=5, help="D of the stationary reference (5)")
    parser.add_argument("--reference-runs", type=int, default=25, help="random starts of the reference (25)")
    parser.add_argument("--replot", action="store_true", help="only redraw the figure from the CSVs")
    args = parser.parse_args(argv)
    recorder = common.Recorder("h_close", args.out, argv)

    mazes = [name.strip() for name in args.mazes.split(",") if name.strip()]
    tails = [name.strip() for name in args.tails.split(",") if name.strip()]
    if args.replot:
        plot_h_close(
            read_rows(args.out / "h_close.csv"),
            read_rows(args.out / "h_close_reference.csv"),
            args.out / "h_close.png",
        )
        return
    rows = run_h_close(mazes, args.delays, args.horizons, tails)
    references = []
    for maze in tqdm(mazes, desc="stationary reference", unit="maze"):
        for row in stationary_reference(
            common.make_maze(maze).to_mdp(), args.reference_delay, args.reference_runs
        ):
            references.append({"maze": maze, **row})
    write_rows(rows, args.out / "h_close.csv", COLUMNS)
    write_rows(references, args.out / "h_close_reference.csv", REFERENCE_COLUMNS)
    plot_h_close(rows, references, args.out / "h_close.png")

    lines = []
    for maze in mazes:
        best = max((row for row in references if row["maze"] == maze), key=lambda row: row["weighted_return"])
        lines.append(
            f"{maze}: stationary D={args.reference_delay} best: average {best['average_reward']:.4f}, "
            f"weighted {best['weighted_return']:.4f}"
        )
        for delay in args.delays:
            for tail in tails:
                selected = sorted(
                    (
                        row
                        for row in rows
                        if row["maze"] == maze and row["delay"] == delay and row["tail"] == tail
                    ),
                    key=lambda row: row["horizon"],
                )
                final = selected[-1]
                # smallest H whose average reward is within 1e-3 of the largest H's
                reached = next(
                    row["horizon"]
                    for row in selected
                    if row["average_reward"] >= final["average_reward"] - 1e-3
                )
                lines.append(
                    f"{maze} D={delay} tail={tail}: H={final['horizon']}: average "
                    f"{final['average_reward']:.4f}, weighted {final['weighted_return']:.4f}; "
                    f"within 1e-3 of it from H={reached}"
                )
    print("\n".join(lines))
    recorder.finish("\n".join(lines))


if __name__ == "__main__":
    main()
