"""Speed and exactness of the tabular solvers on the 2000-state corridor.

Measures, side by side in one run:

1. D = 5, gamma = 0.999, random starts: delayed policy iteration with the functional-graph
   evaluation (incremental updates) against the plain method (a sparse LU solve per level per step).
2. D = 0, gamma = 0.999, the same random start: against pymdptoolbox's ``PolicyIteration``
   (same policy checked).
3. D = 14, gamma = 1 - 1e-14: convergence and the largest relative error of Q_D against the closed
   form of the final path.
4. The corridor grid D = 0..14 x gamma = 1 - 10^-k, k = 1..14: time of every solve.

Writes ``speed.csv``, ``grid.csv``, ``tabular_speed.png`` and ``COMMAND.txt`` under ``--out``.

    python benchmarks/tabular_speed.py --out results/tabular_speed
"""

from __future__ import annotations

import argparse
import csv
import os
import shlex
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from sb3_delayed import DelayedDiscount
from sb3_delayed.envs.corridor import CorridorEnv
from sb3_delayed.tabular import DelayedPolicyIteration, evaluate_levels, solve_corridor, success_rate

GRAPH, SPARSE, MDPTOOLBOX = "graph (incremental)", "sparse LU per level", "pymdptoolbox PolicyIteration"
D5, D0 = "D=5 gamma=0.999", "D=0 gamma=0.999"


def timed(function, *args, **kwargs):
    start = time.perf_counter()
    value = function(*args, **kwargs)
    return value, time.perf_counter() - start


def random_start(n_states: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(2, size=n_states)


def solve_row(mdp, goals, discount, start, case: str, method: str, seed: int) -> dict:
    """One timed DelayedPolicyIteration solve, as a row of speed.csv."""
    solver_method = "sparse" if method == SPARSE else "auto"
    solver = DelayedPolicyIteration(mdp, discount, init=start, method=solver_method)
    result, seconds = timed(solver.solve)
    return policy_row(mdp, goals, case, method, seed, seconds, result.n_iter, result.converged, result.policy)


def policy_row(
    mdp,
    goals,
    case: str,
    method: str,
    seed: int,
    seconds: float,
    n_iter: int,
    converged: bool,
    policy: np.ndarray,
) -> dict:
    return dict(
        case=case,
        method=method,
        seed=seed,
        seconds=seconds,
        n_iter=n_iter,
        converged=converged,
        success=success_rate(mdp, policy, goals),
        policy=policy,
    )


def delayed_speed(mdp, goals, seeds: list[int], sparse_seeds: list[int]) -> list[dict]:
    """D = 5, gamma = 0.999: graph (incremental) vs sparse LU per level per step."""
    discount = DelayedDiscount([0.999] * 6)
    rows = [
        solve_row(mdp, goals, discount, random_start(2000, seed), D5, GRAPH, seed)
        for seed in tqdm(seeds, desc="D=5 graph")
    ]
    rows += [
        solve_row(mdp, goals, discount, random_start(2000, seed), D5, SPARSE, seed)
        for seed in tqdm(sparse_seeds, desc="D=5 sparse")
    ]
    return rows


def geometric_speed(mdp, goals, seeds: list[int], with_mdptoolbox: bool) -> list[dict]:
    """D = 0, gamma = 0.999 from the same random start: ours vs pymdptoolbox PolicyIteration."""
    discount = DelayedDiscount([0.999])
    start = random_start(2000, seeds[0])
    start[[0, -1]] = 0  # absorbing ends: both actions tie; pymdptoolbox picks action 0 there
    rows = [
        solve_row(mdp, goals, discount, start, D0, GRAPH, repeat)
        for repeat in tqdm(range(len(seeds)), desc="D=0 graph")
    ]
    rows.append(solve_row(mdp, goals, discount, start, D0, SPARSE, 0))
    if with_mdptoolbox:
        from mdptoolbox.mdp import PolicyIteration

        dense = mdp.transitions.toarray().reshape(2000, 2, 2000).transpose(1, 0, 2)
        print("pymdptoolbox PolicyIteration (dense solves, takes minutes) ...", flush=True)
        reference = PolicyIteration(dense, mdp.rewards, 0.999, policy0=start, max_iter=100_000)
        _, seconds = timed(reference.run)
        policy = np.asarray(reference.policy)
        rows.append(policy_row(mdp, goals, D0, MDPTOOLBOX, 0, seconds, reference.iter, True, policy))
    return rows


def extreme_exactness(mdp) -> dict:
    """D = 14, gamma = 1 - 1e-14: converged? largest relative error of Q_D(s, right) vs the closed form."""
    delay, gamma = 14, 1 - 1e-14
    discount = DelayedDiscount([gamma] * (delay + 1))
    result, seconds = timed(DelayedPolicyIteration(mdp, discount, init=random_start(2000, 0)).solve)
    q_values = evaluate_levels(mdp, discount, result.policy)
    phi = discount.phi(2000)[delay]
    rewards = CorridorEnv().cell_rewards
    errors = []
    for cell in range(1, 1999):
        steps = 1999 - cell
        exact = phi[:steps] @ rewards[cell:1999] + (discount.mass() - phi[:steps].sum())
        errors.append(abs(q_values[delay, cell, 1] - exact) / abs(exact))
    return dict(
        case="D=14 gamma=1-1e-14",
        method=GRAPH,
        seed=0,
        seconds=seconds,
        n_iter=result.n_iter,
        converged=result.converged,
        success=success_rate(mdp, result.policy, [1999]),
        max_relative_error=max(errors),
        max_value=float(np.abs(q_values).max()),
    )


def grid_times(seeds: list[int]) -> list[dict]:
    rows = []
    cells = [(k, delay, seed) for k in range(1, 15) for delay in range(15) for seed in seeds]
    for k, delay, seed in tqdm(cells, desc="grid"):
        solution = solve_corridor(delay, 1 - 10.0**-k, init="random", seed=seed)
        rows.append(
            dict(
                k=k,
                delay=delay,
                seed=seed,
                seconds=solution.seconds,
                n_iter=solution.n_iter,
                converged=solution.converged,
                cycle=solution.cycle,
                success=solution.success_rate,
            )
        )
    return rows


def plot(speed_rows: list[dict], grid_rows: list[dict], path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, (bars, heat) = plt.subplots(1, 2, figsize=(13, 4.8))
    labels, medians = [], []
    for case in dict.fromkeys(row["case"] for row in speed_rows if row["case"] != "D=14 gamma=1-1e-14"):
        for method in dict.fromkeys(row["method"] for row in speed_rows if row["case"] == case):
            times = [row["seconds"] for row in speed_rows if row["case"] == case and row["method"] == method]
            labels.append(f"{case}\n{method}")
            medians.append(float(np.median(times)))
    positions = np.arange(len(labels))
    bars.barh(positions, medians, color="tab:blue")
    bars.set_yticks(positions, labels, fontsize=8)
    bars.set_xscale("log")
    bars.set_xlabel("seconds per corridor solve (median, log scale)")
    for position, value in zip(positions, medians, strict=True):
        bars.text(value, position, f" {value:.3g} s", va="center", fontsize=8)
    bars.invert_yaxis()
    bars.set_title("Policy iteration on the 2000-state corridor")
    table = np.zeros((14, 15))
    for row in grid_rows:
        table[row["k"] - 1, row["delay"]] = max(table[row["k"] - 1, row["delay"]], row["seconds"])
    image = heat.imshow(table, origin="lower", aspect="auto", cmap="viridis")
    heat.set_xticks(range(15))
    heat.set_yticks(range(14), [f"1-1e-{k}" for k in range(1, 15)], fontsize=7)
    heat.set_xlabel("delay D")
    heat.set_ylabel("gamma (all levels)")
    heat.set_title("slowest solve per grid cell (s), random starts")
    fig.colorbar(image, ax=heat)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("results/tabular_speed"))
    parser.add_argument("--seeds", type=int, default=10, help="random starts for the graph timings")
    parser.add_argument("--sparse-seeds", type=int, default=3, help="random starts for the sparse timings")
    parser.add_argument("--grid-seeds", type=int, default=1, help="random starts per grid cell")
    parser.add_argument("--no-mdptoolbox", action="store_true", help="skip pymdptoolbox (minutes)")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    command = " ".join(
        ["python", "benchmarks/tabular_speed.py", *map(shlex.quote, sys.argv[1:] if argv is None else argv)]
    )
    env = CorridorEnv()
    mdp, goals = env.to_mdp(), env.goal_states
    seeds = list(range(args.seeds))

    speed_rows = delayed_speed(mdp, goals, seeds, list(range(args.sparse_seeds)))
    speed_rows += geometric_speed(mdp, goals, seeds, with_mdptoolbox=not args.no_mdptoolbox)
    speed_rows.append(extreme_exactness(mdp))
    grid_rows = grid_times(list(range(args.grid_seeds)))

    # the graph policy of the same start, for every other method
    for case in ("D=5 gamma=0.999", "D=0 gamma=0.999"):
        rows = [row for row in speed_rows if row["case"] == case]
        graph = {row["seed"]: row["policy"] for row in rows if row["method"] == GRAPH}
        for row in rows:
            if row["method"] != GRAPH:
                row["same_policy_as_graph"] = bool(np.array_equal(row["policy"], graph[row["seed"]]))

    fields = ["case", "method", "seed", "seconds", "n_iter", "converged", "success"]
    fields += ["same_policy_as_graph", "max_relative_error", "max_value"]
    with open(args.out / "speed.csv", "w", newline="") as handle:
        handle.write(f"# {command}\n")
        writer = csv.DictWriter(handle, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(speed_rows)
    with open(args.out / "grid.csv", "w", newline="") as handle:
        handle.write(f"# {command}\n")
        writer = csv.DictWriter(handle, fieldnames=list(grid_rows[0]))
        writer.writeheader()
        writer.writerows(grid_rows)
    plot(speed_rows, grid_rows, args.out / "tabular_speed.png")
    wall = time.perf_counter() - started

    lines = [f"{'case':19s} | {'method':29s} | median s | runs | steps | success | same policy"]
    for case in dict.fromkeys(row["case"] for row in speed_rows):
        for method in dict.fromkeys(row["method"] for row in speed_rows if row["case"] == case):
            rows = [row for row in speed_rows if row["case"] == case and row["method"] == method]
            median_seconds = np.median([row["seconds"] for row in rows])
            steps = int(np.median([row["n_iter"] for row in rows]))
            success = np.mean([row["success"] for row in rows])
            same = rows[0].get("same_policy_as_graph", "-")
            lines.append(
                f"{case:19s} | {method:29s} | {median_seconds:8.4f} | {len(rows):4d} | {steps:5d} | "
                f"{success:.4f}  | {same}"
            )
    for case, slow_method in ((D5, SPARSE), (D0, MDPTOOLBOX), (D0, SPARSE)):
        fast = [row["seconds"] for row in speed_rows if row["case"] == case and row["method"] == GRAPH]
        slow = [row["seconds"] for row in speed_rows if row["case"] == case and row["method"] == slow_method]
        if fast and slow:
            lines.append(f"{case}: {slow_method} / graph = {np.median(slow) / np.median(fast):.0f}x")
    extreme = speed_rows[-1]
    lines.append(
        f"D=14 gamma=1-1e-14: converged={extreme['converged']} steps={extreme['n_iter']} "
        f"max |Q| = {extreme['max_value']:.3g}, "
        f"max relative error of Q_D vs closed form = {extreme['max_relative_error']:.2e}"
    )
    grid_seconds = np.array([row["seconds"] for row in grid_rows])
    lines.append(
        f"grid D=0..14 x gamma=1-10^-k (k=1..14) x {args.grid_seeds} random start(s): "
        f"{len(grid_rows)} solves, median {np.median(grid_seconds):.3f} s, max {grid_seconds.max():.3f} s, "
        f"total {grid_seconds.sum():.1f} s; "
        f"not converged {sum(not row['converged'] for row in grid_rows)}, "
        f"cycles {sum(row['cycle'] for row in grid_rows)}"
    )
    lines.append(f"wall time {wall:.0f} s on {os.cpu_count()} CPU cores (shared)")
    summary = "\n".join(lines)
    print("\n" + summary)
    (args.out / "summary.txt").write_text(summary + "\n")
    (args.out / "COMMAND.txt").write_text(command + "\n")


if __name__ == "__main__":
    main()
