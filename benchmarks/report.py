"""
Statistics and figures of the MuJoCo benchmark (``benchmarks/mujoco.py``): SAC against GSAC.

- Per env: mean evaluation return against training steps with a 95% percentile-bootstrap CI over
  seeds, every curve labelled with its number of seeds and last step (``curves.png``).
- Aggregate over envs with rliable at each budget (50k, 100k and every multiple of 100k reached):
  IQM of normalised scores with stratified-bootstrap 95% CIs, and the probability of improvement
  of each GSAC arm over SAC with its CI (``aggregate.png``).
- ``summary.csv`` (one row per budget x scope x metric x arm) and ``summary.md`` (the same as tables);
  ``normalisers.csv`` (the normalisation of each budget and env).

Normalised score: ``(R - R_random) / (R_best - R_random)`` per env, with ``R_random`` the uniform
random policy's mean return (``random_scores.csv``, measured by the runner) and ``R_best`` the best
evaluation mean return reached by any run of the compared arms in that env up to the budget (so 1 =
best seen in this study by then; a budget's statistics never change when runs go on past it). The
values used are written to ``normalisers.csv``. The probability of improvement does not depend on
this choice (it compares runs within an env).

Example::

    python benchmarks/report.py --results-dir results/mujoco
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from collections import defaultdict
from pathlib import Path

if __package__ in (None, ""):  # run as a script: import ``benchmarks`` from the repository root
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

import numpy as np  # noqa: E402

from benchmarks._common import (  # noqa: E402
    ARMS,
    EvalHistory,
    atomic_save,
    atomic_write_text,
    bootstrap_mean_ci,
    iter_runs,
)

SUMMARY_COLUMNS = ("budget", "scope", "metric", "arm", "n_seeds", "n_envs", "value", "ci_low", "ci_high")
BASELINE = "sac"
#: one fixed colour per arm, the same in every figure (sac blue, gsac_d1 orange, gsac_d2 green, ...)
ARM_COLORS = {arm: f"C{index}" for index, arm in enumerate(ARMS)}


def _arm_order(arm: str) -> tuple[bool, str]:
    return (arm != BASELINE, arm)


Histories = dict[str, dict[str, dict[int, EvalHistory]]]  # env -> arm -> seed -> history


def load_histories(results_dir: str | Path) -> Histories:
    """Every evaluation history under ``results_dir`` (runs without any evaluation are left out)."""
    histories: Histories = defaultdict(lambda: defaultdict(dict))
    for env_id, arm, seed, path in iter_runs(results_dir):
        history = EvalHistory.load_csv(path)
        if len(history) > 0:
            histories[env_id][arm][seed] = history
    return histories


def load_random_scores(results_dir: str | Path) -> dict[str, float]:
    path = Path(results_dir) / "random_scores.csv"
    if not path.is_file():
        return {}
    with open(path, newline="") as handle:
        return {row["env_id"]: float(row["random_return"]) for row in csv.DictReader(handle)}


def score_at(history: EvalHistory, budget: int) -> float | None:
    """Mean evaluation return at exactly ``budget`` steps, ``None`` if the run has not reached it."""
    if budget in history.timesteps:
        return float(np.mean(history.results[history.timesteps.index(budget)]))
    return None


def truncated(histories: Histories, up_to: int) -> Histories:
    """The histories without their evaluations past ``up_to`` steps (runs left with none are dropped)."""
    result: Histories = defaultdict(lambda: defaultdict(dict))
    for env_id, arms in histories.items():
        for arm, runs in arms.items():
            for seed, h in runs.items():
                keep = [i for i, t in enumerate(h.timesteps) if t <= up_to]
                if keep:
                    result[env_id][arm][seed] = EvalHistory(
                        [h.timesteps[i] for i in keep],
                        [h.results[i] for i in keep],
                        [h.ep_lengths[i] for i in keep],
                        [h.wall_time_s[i] for i in keep],
                    )
    return result


def default_budgets(histories: Histories) -> list[int]:
    """50k, 100k and every multiple of 100k up to the furthest evaluation."""
    furthest = max(
        max(h.timesteps) for arms in histories.values() for runs in arms.values() for h in runs.values()
    )
    budgets = [50_000] + list(range(100_000, furthest + 1, 100_000))
    return [b for b in budgets if b <= furthest]


def normalisers(histories: Histories, random_scores: dict[str, float]) -> dict[str, tuple[float, float]]:
    """Per env ``(R_random, R_best)``; ``R_random`` falls back to the lowest mean return seen."""
    result = {}
    for env_id, arms in histories.items():
        means = np.concatenate([h.mean_returns() for runs in arms.values() for h in runs.values()])
        low = random_scores.get(env_id, float(means.min()))
        high = float(means.max())
        if high <= low:
            high = low + 1.0  # degenerate (nothing beat random): scores stay finite, all <= 0
        result[env_id] = (low, high)
    return result


def curve(runs: dict[int, EvalHistory], reps: int) -> dict[str, np.ndarray]:
    """Mean and bootstrap CI over seeds at every evaluation step reached by at least one seed."""
    steps = sorted({t for h in runs.values() for t in h.timesteps})
    rows = []
    for t in steps:
        values = [score_at(h, t) for h in runs.values()]
        values = np.array([v for v in values if v is not None])
        rows.append((t, *bootstrap_mean_ci(values, n_resamples=reps), len(values)))
    table = np.array(rows, dtype=np.float64)
    return {
        "steps": table[:, 0],
        "mean": table[:, 1],
        "low": table[:, 2],
        "high": table[:, 3],
        "n": table[:, 4],
    }


def mean_over_evaluations(history: EvalHistory, budget: int) -> float | None:
    """Mean of the evaluation returns at every evaluation up to ``budget`` (area under the curve / steps)."""
    if budget not in history.timesteps:
        return None
    return float(
        np.mean([np.mean(r) for t, r in zip(history.timesteps, history.results, strict=True) if t <= budget])
    )


def per_env_rows(histories: Histories, budgets: list[int], reps: int) -> list[dict]:
    """
    Per env and arm: ``mean_return`` (evaluation return at the budget) and ``mean_return_to_budget``
    (mean of all evaluations up to the budget, a sample-efficiency measure less noisy than one
    evaluation), each the mean over the seeds that reached the budget, with a bootstrap CI.
    """
    rows = []
    for budget in budgets:
        for env_id in sorted(histories):
            for arm in sorted(histories[env_id], key=_arm_order):
                for metric, per_run in (
                    ("mean_return", score_at),
                    ("mean_return_to_budget", mean_over_evaluations),
                ):
                    values = [per_run(h, budget) for h in histories[env_id][arm].values()]
                    values = np.array([v for v in values if v is not None])
                    if len(values) == 0:
                        continue
                    mean, low, high = bootstrap_mean_ci(values, n_resamples=reps)
                    rows.append(
                        dict(budget=budget, scope=env_id, metric=metric, arm=arm, n_seeds=len(values),
                             n_envs=1, value=mean, ci_low=low, ci_high=high)
                    )  # fmt: skip
    return rows


def score_matrix(
    histories: Histories, arm: str, envs: list[str], budget: int, norm: dict[str, tuple[float, float]]
) -> np.ndarray:
    """Normalised scores ``(n_runs, n_envs)`` of ``arm`` at ``budget``: the first ``n_runs`` seeds (sorted)
    of each env, ``n_runs`` being the smallest number of seeds that reached the budget in these envs."""
    columns = []
    for env_id in envs:
        runs = histories[env_id][arm]
        values = [score_at(runs[s], budget) for s in sorted(runs)]
        columns.append([v for v in values if v is not None])
    n_runs = min(len(c) for c in columns)
    matrix = np.array([c[:n_runs] for c in columns], dtype=np.float64).T
    low = np.array([norm[e][0] for e in envs])
    high = np.array([norm[e][1] for e in envs])
    return (matrix - low) / (high - low)


def stratified_bootstrap_ci(
    func, *score_matrices: np.ndarray, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """
    Point estimate ``func(*score_matrices)`` and its stratified percentile-bootstrap CI: the runs of
    each task (column) of each matrix are resampled with replacement, independently, as rliable's
    ``StratifiedBootstrap`` / ``StratifiedIndependentBootstrap`` do (rliable 1.2's own bootstrap
    needs ``arch < 8``, which does not import with pandas 3, so it is rebuilt here on numpy).

    :param func: statistic of ``(n_runs, n_tasks)`` matrices, e.g. ``rliable.metrics.aggregate_iqm``
    :param score_matrices: one ``(n_runs, n_tasks)`` matrix per argument of ``func``
    :return: ``(estimate, low, high)``
    """
    rng = np.random.default_rng(seed)
    estimate = float(func(*score_matrices))
    samples = np.empty(reps)
    for k in range(reps):
        resampled = []
        for matrix in score_matrices:
            n_runs, n_tasks = matrix.shape
            rows = rng.integers(0, n_runs, size=(n_runs, n_tasks))
            resampled.append(np.take_along_axis(matrix, rows, axis=0))
        samples[k] = func(*resampled)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(samples, [alpha, 1.0 - alpha])
    return estimate, float(low), float(high)


def aggregate_rows(
    histories: Histories,
    budgets: list[int],
    norms: dict[int, dict[str, tuple[float, float]]],
    reps: int,
    seed: int = 0,
    baseline: str = BASELINE,
) -> list[dict]:
    """rliable IQM per arm and probability of improvement of each other arm over ``baseline`` (SAC by
    default), at each budget, normalised with that budget's ``norms[budget]``."""
    from rliable import metrics

    rows = []
    arms = sorted({arm for env_arms in histories.values() for arm in env_arms})
    for budget in budgets:
        norm = norms[budget]

        # envs in which every named arm has at least one run at this budget
        def envs_with(arm_names: list[str], budget: int = budget) -> list[str]:
            return sorted(
                env_id
                for env_id, env_arms in histories.items()
                if all(
                    any(score_at(h, budget) is not None for h in env_arms.get(a, {}).values())
                    for a in arm_names
                )
            )

        # IQMs side by side on the envs every arm reached (a partial sweep would otherwise compare an
        # arm's IQM over some envs with another's over others), and an arm's own wider set next to it
        shared = envs_with(arms)
        for arm in arms:
            own = envs_with([arm])
            for envs in dict.fromkeys(tuple(scope) for scope in (shared, own) if scope):
                matrix = score_matrix(histories, arm, list(envs), budget, norm)
                value, low, high = stratified_bootstrap_ci(
                    metrics.aggregate_iqm, matrix, reps=reps, seed=seed
                )
                rows.append(
                    dict(budget=budget, scope="+".join(envs), metric="iqm_normalised", arm=arm,
                         n_seeds=matrix.shape[0], n_envs=len(envs), value=value, ci_low=low, ci_high=high)
                )  # fmt: skip
        for arm in arms:
            if arm == baseline:
                continue
            envs = envs_with([arm, baseline])
            if not envs:
                continue
            x = score_matrix(histories, arm, envs, budget, norm)
            y = score_matrix(histories, baseline, envs, budget, norm)
            value, low, high = stratified_bootstrap_ci(
                metrics.probability_of_improvement, x, y, reps=reps, seed=seed
            )
            rows.append(
                dict(budget=budget, scope="+".join(envs), metric=f"prob_improvement_over_{baseline}",
                     arm=arm, n_seeds=min(x.shape[0], y.shape[0]), n_envs=len(envs), value=value,
                     ci_low=low, ci_high=high)
            )  # fmt: skip
    return rows


# ----------------------------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------------------------
def _save_figure(fig, path: Path) -> None:
    atomic_save(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))


def plot_curves(histories: Histories, path: Path, reps: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = sorted(histories)
    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 3.8), squeeze=False)
    for ax, env_id in zip(axes[0], envs, strict=True):
        for arm in sorted(histories[env_id], key=_arm_order):
            c = curve(histories[env_id][arm], reps)
            n_min, n_max = int(c["n"].min()), int(c["n"].max())
            seeds = f"{n_max} seed{'s' * (n_max > 1)}" if n_min == n_max else f"{n_min}-{n_max} seeds"
            label = f"{arm} ({seeds}, to {format_steps(int(c['steps'].max()))} steps)"
            color = ARM_COLORS.get(arm)
            ax.plot(c["steps"], c["mean"], label=label, color=color)
            ax.fill_between(c["steps"], c["low"], c["high"], alpha=0.25, color=color)
        ax.set_title(env_id)
        ax.set_xlabel("environment steps")
        ax.set_ylabel("evaluation return")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Mean evaluation return (deterministic episodes), 95% bootstrap CI over seeds", fontsize=10)
    _save_figure(fig, path)
    plt.close(fig)


def plot_aggregate(rows: list[dict], path: Path, baseline: str = BASELINE) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_iqm, ax_poi) = plt.subplots(1, 2, figsize=(11, 3.8))
    budgets = sorted({r["budget"] for r in rows})
    for ax, metric in ((ax_iqm, "iqm_normalised"), (ax_poi, f"prob_improvement_over_{baseline}")):
        selected = [r for r in rows if r["metric"] == metric]
        # per arm and budget, the IQM on the envs every arm reached (the fewest envs): comparable points
        narrowest = {}
        for r in selected:
            key = (r["arm"], r["budget"])
            if key not in narrowest or r["n_envs"] < narrowest[key]["n_envs"]:
                narrowest[key] = r
        selected = list(narrowest.values())
        arms = sorted({r["arm"] for r in selected}, key=_arm_order)
        width = 0.8 / max(len(arms), 1)
        for k, arm in enumerate(arms):
            for r in (r for r in selected if r["arm"] == arm):
                x = budgets.index(r["budget"]) + (k - (len(arms) - 1) / 2) * width
                err = [[r["value"] - r["ci_low"]], [r["ci_high"] - r["value"]]]
                ax.errorbar(
                    x,
                    r["value"],
                    yerr=err,
                    fmt="o",
                    capsize=4,
                    color=ARM_COLORS.get(arm),
                    label=arm
                    if r["budget"] == min(s["budget"] for s in selected if s["arm"] == arm)
                    else None,
                )
                ax.annotate(
                    f"{r['n_seeds']}s/{r['n_envs']}e",
                    (x, r["ci_high"]),
                    fontsize=7,
                    ha="center",
                    xytext=(0, 3),
                    textcoords="offset points",
                )
        ax.set_xticks(range(len(budgets)), [format_steps(b) for b in budgets])
        ax.set_xlabel("budget (environment steps); labels: seeds per env / envs")
        ax.grid(alpha=0.3)
        if selected:
            ax.legend(fontsize=8)
    ax_iqm.set_ylabel("IQM of normalised score")
    ax_poi.set_ylabel(f"P(arm > {baseline})")
    ax_poi.axhline(0.5, color="gray", linestyle="--", linewidth=1)
    ax_poi.set_ylim(-0.05, 1.1)
    fig.suptitle("rliable aggregates on the envs every arm reached, 95% stratified-bootstrap CI", fontsize=10)
    _save_figure(fig, path)
    plt.close(fig)


def write_summary(rows: list[dict], path: Path) -> None:
    lines = [",".join(SUMMARY_COLUMNS)]
    for row in rows:
        lines.append(
            ",".join(f"{row[c]:.6g}" if isinstance(row[c], float) else str(row[c]) for c in SUMMARY_COLUMNS)
        )
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_normalisers(norms: dict[int, dict[str, tuple[float, float]]], path: Path) -> None:
    """``normalisers.csv``: the ``R_random`` and ``R_best`` of every budget and env."""
    lines = ["budget,env_id,r_random,r_best"]
    lines += [
        f"{budget},{env_id},{low:.6g},{high:.6g}"
        for budget, per_env in sorted(norms.items())
        for env_id, (low, high) in sorted(per_env.items())
    ]
    atomic_write_text(path, "\n".join(lines) + "\n")


def format_steps(steps: int) -> str:
    """``50000 -> '50k'``, ``1500 -> '1500'``."""
    return f"{steps // 1000}k" if steps % 1000 == 0 and steps >= 1000 else str(steps)


def summary_markdown(rows: list[dict]) -> str:
    """The summary as one markdown table: a row per budget x scope x metric, a column per arm."""
    arms = sorted({r["arm"] for r in rows}, key=_arm_order)
    cells: dict[tuple, dict[str, str]] = defaultdict(dict)
    for r in rows:
        cells[(r["budget"], not r["metric"].startswith("mean_return"), r["scope"], r["metric"])][r["arm"]] = (
            f"{r['value']:.3g} [{r['ci_low']:.3g}, {r['ci_high']:.3g}] (n={r['n_seeds']})"
        )
    lines = ["| steps | scope | metric | " + " | ".join(arms) + " |", "|---" * (3 + len(arms)) + "|"]
    for (budget, _, scope, metric), by_arm in sorted(cells.items()):
        row = [format_steps(budget), scope, metric] + [by_arm.get(arm, "") for arm in arms]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def select_histories(
    histories: Histories, arms: list[str] | None = None, envs: list[str] | None = None
) -> Histories:
    """The histories of the named arms and envs only (all when ``None``)."""
    selected: Histories = defaultdict(lambda: defaultdict(dict))
    for env_id, env_arms in histories.items():
        if envs is not None and env_id not in envs:
            continue
        for arm, runs in env_arms.items():
            if arms is None or arm in arms:
                selected[env_id][arm] = runs
    return selected


def make_report(
    results_dir: str | Path,
    budgets: list[int] | None = None,
    reps: int = 2000,
    baseline: str = BASELINE,
    arms: list[str] | None = None,
    envs: list[str] | None = None,
    out_dir: str | Path | None = None,
) -> list[dict]:
    """
    Compute every statistic and write ``curves.png``, ``aggregate.png``, ``summary.csv``,
    ``normalisers.csv`` and ``summary.md`` into ``out_dir``.

    :param results_dir: the runner's results folder
    :param budgets: budgets (steps) of the summary, the curves stopping at the last; default 50k, 100k and
        every multiple of 100k reached
    :param reps: bootstrap resamples
    :param baseline: the arm the probability of improvement is over
    :param arms: the arms compared (default: every arm of the folder); the normalisation's best score is
        taken over these arms only, so adding runs of another arm to the folder changes nothing here
    :param envs: the envs compared (default: every env of the folder)
    :param out_dir: where the figures and summaries go (default ``results_dir``)
    :return: the summary rows
    """
    results_dir = Path(results_dir)
    histories = select_histories(load_histories(results_dir), arms, envs)
    if not histories:
        raise ValueError(
            f"results_dir {results_dir} holds no evaluation history (runs/*/*/seed_*/evaluations.csv)"
            + (f" of arms {arms}" if arms else "")
            + (f" in envs {envs}" if envs else "")
        )
    if arms is not None and baseline not in arms:
        raise ValueError(f"baseline {baseline!r} is not among the arms compared {arms}")
    out_dir = Path(out_dir) if out_dir is not None else results_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    if budgets:  # the figures stop at the last budget asked for, as the statistics do
        budgets = sorted(budgets)
        histories = truncated(histories, budgets[-1])
        if not histories:
            raise ValueError(f"no evaluation in {results_dir} at or before {budgets[-1]} steps")
    else:
        budgets = default_budgets(histories)
    random_scores = load_random_scores(results_dir)
    norms = {budget: normalisers(truncated(histories, budget), random_scores) for budget in budgets}
    rows = per_env_rows(histories, budgets, reps)
    rows += aggregate_rows(histories, budgets, norms, reps, baseline=baseline)
    plot_curves(histories, out_dir / "curves.png", reps)
    aggregates = [r for r in rows if not r["metric"].startswith("mean_return")]
    if aggregates:
        plot_aggregate(aggregates, out_dir / "aggregate.png", baseline)
    write_summary(rows, out_dir / "summary.csv")
    write_normalisers(norms, out_dir / "normalisers.csv")
    atomic_write_text(out_dir / "summary.md", summary_markdown(rows))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--results-dir", default=str(Path(__file__).resolve().parent.parent / "results" / "mujoco")
    )
    parser.add_argument("--budgets", nargs="*", type=int, default=None, help="default: 50k, 100k, 200k, ...")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap resamples")
    parser.add_argument(
        "--baseline", default=BASELINE, choices=list(ARMS), help="arm the probability of improvement is over"
    )
    parser.add_argument(
        "--arms", nargs="+", default=None, choices=list(ARMS), help="arms compared (default: every arm found)"
    )
    parser.add_argument("--envs", nargs="+", default=None, help="default: every env found")
    parser.add_argument("--out", default=None, help="figures and summaries go here (default: --results-dir)")
    args = parser.parse_args(argv)
    start = time.monotonic()
    rows = make_report(
        args.results_dir, args.budgets, args.reps, args.baseline, args.arms, args.envs, args.out
    )
    command = "python benchmarks/report.py " + " ".join(sys.argv[1:] if argv is None else argv)
    atomic_write_text(Path(args.out or args.results_dir) / "COMMAND_report.txt", command + "\n")
    print(summary_markdown(rows))
    print(f"wall time: {time.monotonic() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
