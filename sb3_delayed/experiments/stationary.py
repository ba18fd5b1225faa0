"""Paper Figure 4: delayed policy iteration (the tabular "GSAC") as the delay D grows, on the three mazes.

For each maze and D, ``--runs`` random initial policies and one gamma_0-optimal initial policy (a
deterministic start, so a single run); ``gamma_i = 0.99 - i/1000``. Metrics over 4000 steps from a
uniform start state: the average reward and the Phi_D-weighted return divided by ``sum_{t<4000}
Phi_D(t)`` (both in reward units). Runs that cycle or hit ``--max-iter`` are counted and reported.

    python -m sb3_delayed.experiments.stationary --delays 0-10 --runs 25
"""

from __future__ import annotations

import csv
import time

import numpy as np
from tqdm import tqdm

from sb3_delayed.experiments.common import (
    HORIZON,
    MAZE_TITLES,
    MAZES,
    Recorder,
    best_average_reward,
    make_maze,
    maze_metrics,
    output_parser,
    paper_discount,
    parse_int_list,
)

COLUMNS = [
    "maze",
    "delay",
    "init",
    "run",
    "average_reward",
    "weighted_return",
    "converged",
    "cycle",
    "n_iter",
    "seconds",
]


def run_stationary(mazes: list[str], delays: list[int], runs: int, max_iter: int | None = None) -> list[dict]:
    """Every (maze, D, init, run) solve of the study, as a list of CSV rows."""
    from sb3_delayed.tabular import DelayedPolicyIteration

    rows = []
    jobs = [(maze, delay, run) for maze in mazes for delay in delays for run in range(runs + 1)]
    mdps = {maze: make_maze(maze).to_mdp() for maze in mazes}
    for maze, delay, run in tqdm(jobs, desc="stationary", unit="solve"):
        discount = paper_discount(delay)
        # run 0: the gamma_0-optimal start; runs 1..runs: random starts seeded by their index
        init, seed = ("geometric", None) if run == 0 else ("random", run)
        start = time.perf_counter()
        result = DelayedPolicyIteration(mdps[maze], discount, init=init, seed=seed, max_iter=max_iter).solve()
        seconds = time.perf_counter() - start
        average, weighted = maze_metrics(mdps[maze], discount, result.policy)
        rows.append(
            {
                "maze": maze,
                "delay": delay,
                "init": init,
                "run": run if run else 0,
                "average_reward": average,
                "weighted_return": weighted,
                "converged": bool(result.converged),
                "cycle": bool(result.cycle),
                "n_iter": int(result.n_iter),
                "seconds": seconds,
            }
        )
    return rows


def plot_stationary(rows: list[dict], path) -> None:
    """One panel per maze: mean and range over random starts (blue), gamma_0-optimal start (red)."""
    import matplotlib.pyplot as plt

    mazes = list(dict.fromkeys(row["maze"] for row in rows))
    figure, axes = plt.subplots(1, len(mazes), figsize=(4.6 * len(mazes), 3.8), squeeze=False)
    for ax, maze in zip(axes[0], mazes, strict=True):
        maze_rows = [row for row in rows if row["maze"] == maze]
        delays = sorted({row["delay"] for row in maze_rows})
        for metric, style in (("average_reward", "-"), ("weighted_return", "--")):
            random_values = [
                [row[metric] for row in maze_rows if row["delay"] == d and row["init"] == "random"]
                for d in delays
            ]
            if all(random_values):
                mean = np.array([np.mean(values) for values in random_values])
                ax.plot(delays, mean, style, color="tab:blue", lw=4.5, alpha=0.45, marker="o", markersize=6)
                ax.fill_between(
                    delays,
                    [min(v) for v in random_values],
                    [max(v) for v in random_values],
                    color="tab:blue",
                    alpha=0.12 if metric == "average_reward" else 0.06,
                )
            geometric = [
                next(row[metric] for row in maze_rows if row["delay"] == d and row["init"] == "geometric")
                for d in delays
            ]
            ax.plot(delays, geometric, style, color="tab:red", lw=1.4, marker="s", markersize=3)
        # how many random starts did not converge (cycle or iteration cap), written above each D
        for d in delays:
            failed = sum(
                not row["converged"] for row in maze_rows if row["delay"] == d and row["init"] == "random"
            )
            geometric_failed = any(
                not row["converged"] for row in maze_rows if row["delay"] == d and row["init"] == "geometric"
            )
            if failed or geometric_failed:
                label = f"{failed}" + ("*" if geometric_failed else "")
                ax.annotate(
                    label,
                    (d, 1.0),
                    textcoords="offset points",
                    xytext=(0, 4),
                    ha="center",
                    fontsize=7,
                    color="black",
                    annotation_clip=False,
                )
        ax.axhline(best_average_reward(maze), color="green", lw=1.0, ls=":")
        ax.set(title=MAZE_TITLES.get(maze, maze), xlabel="delay D", xticks=delays)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("reward units")
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color="tab:blue", lw=4.5, alpha=0.45, label="random starts: mean (band: min-max)"),
        Line2D([], [], color="tab:red", label=r"$\gamma_0$-optimal start"),
        Line2D([], [], color="gray", ls="-", label="average reward over 4000 steps"),
        Line2D([], [], color="gray", ls="--", label=r"$\Phi_D$-weighted return / $\sum\Phi_D$"),
        Line2D([], [], color="green", ls=":", label="best possible average reward (4000-step optimum)"),
    ]
    figure.legend(handles=handles, loc="lower center", ncol=5, fontsize=8, frameon=False)
    figure.suptitle(
        "Delayed policy iteration, stationary policies (numbers on top: non-converged random "
        "starts; * the $\\gamma_0$ start too)",
        fontsize=10,
    )
    figure.tight_layout(rect=(0, 0.06, 1, 0.97))
    figure.savefig(path, dpi=130)
    plt.close(figure)


def write_rows(rows: list[dict], path, columns: list[str]) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {key: (f"{value:.6f}" if isinstance(value, float) else value) for key, value in row.items()}
            )


def read_rows(path) -> list[dict]:
    """Rows of a CSV written by :func:`write_rows`, numbers and booleans parsed back."""

    def parse(value: str):
        if value in ("True", "False"):
            return value == "True"
        for kind in (int, float):
            try:
                return kind(value)
            except ValueError:
                pass
        return value

    with open(path, newline="") as handle:
        return [{key: parse(value) for key, value in row.items()} for row in csv.DictReader(handle)]


def main(argv: list[str] | None = None) -> None:
    parser = output_parser(__doc__.splitlines()[0])
    parser.add_argument("--mazes", default=",".join(MAZES), help=f"comma list of {', '.join(MAZES)}")
    parser.add_argument("--delays", type=parse_int_list, default=list(range(11)), help="e.g. 0-10 (default)")
    parser.add_argument("--runs", type=int, default=25, help="random starts per (maze, D) (default 25)")
    parser.add_argument("--max-iter", type=int, default=None, help="iteration cap of policy iteration")
    parser.add_argument("--replot", action="store_true", help="only redraw the figure from the CSV")
    args = parser.parse_args(argv)
    recorder = Recorder("stationary", args.out, argv)

    mazes = [name.strip() for name in args.mazes.split(",") if name.strip()]
    if args.replot:
        rows = read_rows(args.out / "stationary.csv")
        mazes = list(dict.fromkeys(row["maze"] for row in rows))
    else:
        rows = run_stationary(mazes, args.delays, args.runs, args.max_iter)
        write_rows(rows, args.out / "stationary.csv", COLUMNS)
    plot_stationary(rows, args.out / "stationary.png")

    lines = []
    for maze in mazes:
        lines.append(
            f"{maze}: best possible average reward over {HORIZON} steps {best_average_reward(maze):.6f}"
        )
        for init in ("random", "geometric"):
            selected = [row for row in rows if row["maze"] == maze and row["init"] == init]
            failed = [row for row in selected if not row["converged"]]
            cycles = [row for row in selected if row["cycle"]]
            lines.append(
                f"{maze} {init}: {len(failed)}/{len(selected)} not converged, {len(cycles)} cycling, "
                f"at delays {sorted({row['delay'] for row in failed})}"
            )
    print("\n".join(lines))
    if not args.replot:  # a redrawn figure keeps the command file of the run that made the CSV
        recorder.finish("\n".join(lines))


if __name__ == "__main__":
    main()
