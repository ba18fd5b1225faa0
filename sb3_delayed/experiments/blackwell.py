"""Paper Figure 6: the corridor study, success of delayed policy iteration over (D, gamma).

Corridor of 2000 states: deceptive +0.9 at one end, best +1 at the other, penalty -1 on states
990..1010. For every D = 0..14 and gamma = 1 - 10^-k, k = 1..14 (all gamma_i = gamma), ``--runs``
random initial policies are improved by delayed policy iteration; success = share of start states
whose policy ends in the best cell. The deceptive cell itself is absorbing, so the largest possible
success is ``1 - 1/n_states``: that is "full success" (written 1 in the figure). Cells run in
parallel processes (``--workers``).

Ties: the solver keeps the current action unless another beats it by more than its relative
tolerance (``--rtol``, default the solver's). At gamma = 0.9 one cell near the middle is an exact tie
in exact arithmetic (``0.9 * gamma^a = gamma^(a+1)``), so runs differ there by one cell (1/2000).

    python -m sb3_delayed.experiments.blackwell --delays 0-14 --exponents 1-14 --runs 10
"""

from __future__ import annotations

import csv
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np
from tqdm import tqdm

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.experiments.common import Recorder, output_parser, parse_int_list

COLUMNS = ["delay", "gamma", "run", "success", "converged", "n_iter", "seconds"]

_WORKER: dict = {}


def _corridor(n_states: int):
    """The corridor's MDP and its goal (best) states."""
    from sb3_delayed.envs.corridor import CorridorEnv

    env = CorridorEnv(n_states=n_states)
    return env.to_mdp(), env.goal_states


def _init_worker(n_states: int) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _WORKER["mdp"], _WORKER["goals"] = _corridor(n_states)


def solve_cell(
    delay: int, exponent: int, runs: int, max_iter: int | None = None, rtol: float | None = None
) -> list[dict]:
    """The ``runs`` random-start solves (seeds 0..runs-1) of one (D, gamma = 1 - 10^-exponent) cell."""
    from sb3_delayed.tabular import DelayedPolicyIteration, success_rate

    mdp, goals = _WORKER["mdp"], _WORKER["goals"]
    gamma = 1.0 - 10.0 ** (-exponent)
    discount = DelayedDiscount(np.full(delay + 1, gamma))
    rows = []
    for run in range(runs):
        start = time.perf_counter()
        tolerance = {} if rtol is None else {"rtol": rtol}  # None: the solver's default
        solver = DelayedPolicyIteration(
            mdp, discount, init="random", seed=run, max_iter=max_iter, **tolerance
        )
        result = solver.solve()
        seconds = time.perf_counter() - start
        rows.append(
            {
                "delay": delay,
                "gamma": repr(gamma),
                "run": run,
                "success": float(success_rate(mdp, result.policy, goals)),
                "converged": bool(result.converged),
                "n_iter": int(result.n_iter),
                "seconds": seconds,
            }
        )
    return rows


def run_blackwell(
    delays: list[int],
    exponents: list[int],
    runs: int,
    workers: int,
    n_states: int = 2000,
    max_iter: int | None = None,
    rtol: float | None = None,
) -> list[dict]:
    """All cells of the study, ``workers`` processes in parallel (1: in this process)."""
    cells = [(delay, exponent) for exponent in exponents for delay in delays]
    rows: list[dict] = []
    with tqdm(total=len(cells) * runs, desc="blackwell", unit="solve") as bar:
        if workers <= 1:
            _init_worker(n_states)
            for delay, exponent in cells:
                rows.extend(solve_cell(delay, exponent, runs, max_iter, rtol))
                bar.update(runs)
        else:
            with ProcessPoolExecutor(workers, initializer=_init_worker, initargs=(n_states,)) as pool:
                futures = [
                    pool.submit(solve_cell, delay, exponent, runs, max_iter, rtol)
                    for delay, exponent in cells
                ]
                for future in as_completed(futures):
                    rows.extend(future.result())
                    bar.update(runs)
    rows.sort(key=lambda row: (row["delay"], float(row["gamma"]), row["run"]))
    return rows


def success_grids(rows: list[dict]) -> tuple[list[int], list[float], np.ndarray, np.ndarray, np.ndarray]:
    """Delays, gammas and the (n_gammas, n_delays) best success, mean success and non-converged counts."""
    delays = sorted({row["delay"] for row in rows})
    gammas = sorted({float(row["gamma"]) for row in rows})
    best = np.full((len(gammas), len(delays)), np.nan)
    mean = np.full_like(best, np.nan)
    failed = np.zeros_like(best)
    for i, gamma in enumerate(gammas):
        for j, delay in enumerate(delays):
            cell = [row for row in rows if row["delay"] == delay and float(row["gamma"]) == gamma]
            if cell:
                successes = [row["success"] for row in cell]
                best[i, j], mean[i, j] = max(successes), float(np.mean(successes))
                failed[i, j] = sum(not row["converged"] for row in cell)
    return delays, gammas, best, mean, failed


def frontier(grid: np.ndarray, full_success: float) -> list[int | None]:
    """For each delay (column), the lowest gamma row from which every higher row has full success."""
    lowest: list[int | None] = []
    for column in grid.T:
        full = column >= full_success - 1e-12
        rows_up = [i for i in range(len(column)) if full[i:].all()]
        lowest.append(rows_up[0] if rows_up else None)
    return lowest


def plot_blackwell(rows: list[dict], path, n_states: int) -> None:
    """Best and mean success heat-maps, D on x and gamma = 1 - 10^-k on y (k grows upwards)."""
    import matplotlib.pyplot as plt

    delays, gammas, best, mean, failed = success_grids(rows)
    full_success = 1.0 - 1.0 / n_states
    exponents = [int(round(-np.log10(1.0 - gamma))) for gamma in gammas]
    figure, axes = plt.subplots(1, 2, figsize=(13, 5.4))
    for ax, grid, title in ((axes[0], best, "best of runs"), (axes[1], mean, "mean over runs")):
        image = ax.imshow(grid, origin="lower", cmap="coolwarm", vmin=0.0, vmax=1.0, aspect="auto")
        for i in range(grid.shape[0]):
            for j in range(grid.shape[1]):
                if np.isfinite(grid[i, j]):
                    text = "1" if grid[i, j] >= full_success - 1e-12 else f"{grid[i, j]:.2f}".lstrip("0")
                    ax.text(j, i, text + ("*" if failed[i, j] else ""), ha="center", va="center", fontsize=6)
        # gold line: below it some cell fails, above it every gamma reaches full success
        line = [np.nan if row is None else row - 0.5 for row in frontier(grid, full_success)]
        ax.step(np.arange(len(delays)), line, where="mid", color="gold", lw=2.5)
        ax.set_xticks(range(len(delays)), [str(delay) for delay in delays])
        ax.set_yticks(range(len(gammas)), [f"1-1e-{k}" for k in exponents])
        ax.set(xlabel="delay D", ylabel=r"$\gamma$ (all $\gamma_i$ equal)", title=f"Success rate, {title}")
        figure.colorbar(image, ax=ax, fraction=0.04, pad=0.02)
    figure.suptitle(
        f"Corridor ({n_states} states), delayed policy iteration from random starts. 1: full success "
        f"({full_success:.4f}); gold: full success from there up; *: some runs did not converge",
        fontsize=10,
    )
    figure.tight_layout()
    figure.savefig(path, dpi=130)
    plt.close(figure)


def main(argv: list[str] | None = None) -> None:
    parser = output_parser(__doc__.splitlines()[0])
    parser.add_argument("--delays", type=parse_int_list, default=list(range(15)), help="default 0-14")
    parser.add_argument(
        "--exponents",
        type=parse_int_list,
        default=list(range(1, 15)),
        help="k of gamma = 1 - 10^-k, default 1-14",
    )
    parser.add_argument("--runs", type=int, default=10, help="random starts per cell (default 10)")
    parser.add_argument("--workers", type=int, default=2, help="parallel processes (default 2)")
    parser.add_argument("--n-states", type=int, default=2000, help="corridor length (default 2000)")
    parser.add_argument("--max-iter", type=int, default=None, help="iteration cap of policy iteration")
    parser.add_argument(
        "--rtol", type=float, default=None, help="tie tolerance of the greedy step (solver default)"
    )
    args = parser.parse_args(argv)
    recorder = Recorder("blackwell", args.out, argv)

    rows = run_blackwell(
        args.delays, args.exponents, args.runs, args.workers, args.n_states, args.max_iter, args.rtol
    )
    with open(args.out / "blackwell.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({**row, "success": f"{row['success']:.6f}", "seconds": f"{row['seconds']:.4f}"})
    plot_blackwell(rows, args.out / "blackwell.png", args.n_states)

    delays, gammas, best, mean, failed = success_grids(rows)
    seconds = np.array([row["seconds"] for row in rows])
    full_success = 1.0 - 1.0 / args.n_states

    def describe(grid: np.ndarray) -> str:
        return ", ".join(
            f"D={delay}: " + ("none" if row is None else f"1-1e-{int(round(-np.log10(1 - gammas[row])))}")
            for delay, row in zip(delays, frontier(grid, full_success), strict=True)
        )

    notes = [
        f"{len(rows)} solves, {int(failed.sum())} not converged; "
        f"solve seconds: median {np.median(seconds):.3f}, max {seconds.max():.3f}, "
        f"sum {seconds.sum():.1f} over {args.workers} workers",
        f"full success (>= {full_success:.4f}) from this gamma up, best of runs: {describe(best)}",
        f"full success from this gamma up, every run: {describe(mean)}",
    ]
    print("\n".join(notes))
    recorder.finish("\n".join(notes))


if __name__ == "__main__":
    main()
