"""
Statistics and figures of a comparison: arms x envs x seeds, read from a results folder (layout in
:mod:`sb3_delayed.compare.storage`). Nothing here depends on which arms were run: any arm of the folder
can be the baseline.

- Per env: mean evaluation return against training steps with a 95% percentile-bootstrap CI over
  seeds, every curve labelled with its number of seeds and last step (``curves.png``); where the env
  reports success (``info["is_success"]``, or ``info["success"]`` as gymnasium-robotics' mazes do, at an
  episode's end), the success rate of the evaluation episodes the same way (``success.png``) and in the
  summary (``success_rate``).
- Per env, how the evaluation episodes end: their mean length (``mean_length``) and, where the env has a
  registered time limit, the share that ended before it (``ended_share``: by termination, a pay-once
  task's arrival or a fall) with the mean length of those (``ended_length``: the arrival step).
- Aggregate over envs at each budget (50k, 100k and every multiple of 100k reached, or the budgets
  asked for): IQM, mean and optimality gap of normalised scores with stratified-bootstrap 95% CIs, and
  the probability of improvement of each arm over the baseline with its CI (``aggregate.png``).
- Performance profiles: the fraction of runs whose normalised score exceeds ``tau``, per arm, with
  stratified-bootstrap CIs, at the largest budget every arm reached in some env (``profiles.png``,
  ``profiles.csv``).
- Sample efficiency: IQM of normalised scores against training steps, per arm, with CIs
  (``sample_efficiency.png``, ``sample_efficiency.csv``).
- ``summary.csv`` (one row per budget x scope x metric x arm), ``summary.md`` (the same as a table,
  headed by the command that made it) and ``normalisers.csv`` (the normalisation of each budget and env
  and where each bound comes from).

Normalised score: ``(R - R_random) / (R_best - R_random)`` per env. ``R_random`` is the uniform random
policy's mean return (``random_scores.csv``; the lowest evaluation mean seen when the env has none).
``R_best`` is the best score given for the env (``best_scores``), else the best evaluation mean
return reached by any run of the compared arms in that env up to the budget (so 1 = best seen in this
study by then, and a budget's statistics never change when runs go on past it). The probability of
improvement does not depend on the normalisation (it compares runs within an env).

rliable (``pip install sb3-delayed[plots]``) gives the point estimates; its bootstrap (``arch``) is
rebuilt on numpy in :mod:`sb3_delayed.compare.bootstrap`, as ``rliable.library`` does not import with
recent pandas. The histories and their scores are read in :mod:`sb3_delayed.compare.scores`, the figures
drawn in :mod:`sb3_delayed.compare.figures`; this module makes the tables and writes the report.
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from sb3_delayed.compare.bootstrap import (
    bootstrap_mean_ci,
    iqm_ci,
    performance_profile,
    stratified_bootstrap_ci,
)
from sb3_delayed.compare.figures import (
    plot_aggregate,
    plot_curves,
    plot_profiles,
    plot_sample_efficiency,
    plot_success,
)
from sb3_delayed.compare.scores import (
    DEFAULT_BASELINE,
    Histories,
    Normaliser,
    arm_colors,
    arm_order,
    arms_of,
    default_budgets,
    envs_with,
    format_steps,
    length_metrics,
    load_histories,
    load_random_scores,
    mean_over_evaluations,
    normalisers,
    score_at,
    score_matrix,
    select_histories,
    success_at,
    time_limit,
    truncated,
)
from sb3_delayed.compare.storage import atomic_write_text

SUMMARY_COLUMNS = ("budget", "scope", "metric", "arm", "n_seeds", "n_envs", "value", "ci_low", "ci_high")
#: the metrics of one env (not normalised, not aggregated over envs)
PER_ENV_METRICS = (
    "mean_return", "mean_return_to_budget", "success_rate", "mean_length", "ended_share", "ended_length"
)  # fmt: skip
PROFILE_COLUMNS = ("budget", "scope", "arm", "n_seeds", "n_envs", "tau", "value", "ci_low", "ci_high")
SAMPLE_EFFICIENCY_COLUMNS = ("steps", "scope", "arm", "n_seeds", "n_envs", "value", "ci_low", "ci_high")
#: the aggregate metrics of normalised scores, each with its rliable estimator's name
AGGREGATES = (
    ("iqm_normalised", "aggregate_iqm"),
    ("mean_normalised", "aggregate_mean"),
    ("optimality_gap_normalised", "aggregate_optimality_gap"),
)


def _rliable_metrics() -> Any:
    try:
        from rliable import metrics
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise ImportError("the report needs rliable: pip install 'sb3-delayed[plots]'") from error
    return metrics


# ----------------------------------------------------------------------------------------------
# Statistics
# ----------------------------------------------------------------------------------------------
def per_env_rows(
    histories: Histories, budgets: list[int], reps: int, baseline: str = DEFAULT_BASELINE
) -> list[dict]:
    """
    Per env and arm: ``mean_return`` (evaluation return at the budget) and ``mean_return_to_budget``
    (mean of all evaluations up to the budget, a sample-efficiency measure less noisy than one
    evaluation), ``success_rate`` where the env reports success, and the episode lengths
    (``length_metrics``), each the mean over the seeds that reached the budget (``ended_length``: over the
    seeds with an episode that ended), with a bootstrap CI.
    """
    rows = []
    limits = {env_id: time_limit(env_id) for env_id in histories}
    for budget in budgets:
        for env_id in sorted(histories):
            for arm in arm_order(histories[env_id], baseline):
                for metric, per_run in (
                    ("mean_return", score_at),
                    ("mean_return_to_budget", mean_over_evaluations),
                    ("success_rate", success_at),
                    *length_metrics(limits[env_id]),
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


def aggregate_rows(
    histories: Histories,
    budgets: list[int],
    norms: dict[int, dict[str, Normaliser]],
    reps: int,
    seed: int = 0,
    baseline: str = DEFAULT_BASELINE,
) -> list[dict]:
    """
    At each budget, normalised with that budget's ``norms[budget]``: IQM, mean and optimality gap (of
    scores clipped at 1) per arm, and the probability of improvement of each other arm over ``baseline``.

    Each arm's aggregates are computed on the envs every arm reached (so that arms are compared on the
    same envs when a sweep is partial) and, when wider, on the envs the arm itself reached.
    """
    metrics = _rliable_metrics()
    rows = []
    arms = sorted(arms_of(histories))
    for budget in budgets:
        norm = norms[budget]
        shared = envs_with(histories, arms, budget)
        for arm in arms:
            own = envs_with(histories, [arm], budget)
            for envs in dict.fromkeys(tuple(scope) for scope in (shared, own) if scope):
                matrix = score_matrix(histories, arm, list(envs), budget, norm)
                for metric, estimator in AGGREGATES:
                    value, low, high = stratified_bootstrap_ci(
                        getattr(metrics, estimator), matrix, reps=reps, seed=seed
                    )
                    rows.append(
                        dict(budget=budget, scope="+".join(envs), metric=metric, arm=arm,
                             n_seeds=matrix.shape[0], n_envs=len(envs), value=value, ci_low=low,
                             ci_high=high)
                    )  # fmt: skip
        for arm in arms:
            if arm == baseline:
                continue
            envs = envs_with(histories, [arm, baseline], budget)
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


def profile_budget(histories: Histories, budgets: list[int]) -> int | None:
    """The largest budget at which every arm has a run in some common env (``None`` if there is none)."""
    arms = arms_of(histories)
    reached = [b for b in budgets if envs_with(histories, arms, b)]
    return max(reached) if reached else None


def profile_rows(
    histories: Histories,
    budget: int,
    norm: dict[str, Normaliser],
    reps: int,
    taus: np.ndarray | None = None,
    seed: int = 0,
) -> list[dict]:
    """
    Performance profile of every arm at ``budget``, on the envs every arm reached.

    :param taus: thresholds (default 101 from ``min(0, lowest score)`` to ``max(1, highest score)``)
    :return: one row per arm and ``tau`` (``PROFILE_COLUMNS``); empty when the arms share no env
    """
    arms = sorted(arms_of(histories))
    envs = envs_with(histories, arms, budget)
    if not envs:
        return []
    matrices = {arm: score_matrix(histories, arm, envs, budget, norm) for arm in arms}
    if taus is None:
        every = np.concatenate([m.ravel() for m in matrices.values()])
        taus = np.linspace(min(0.0, float(every.min())), max(1.0, float(every.max())), 101)
    rows = []
    for arm, matrix in matrices.items():
        profile, low, high = performance_profile(matrix, taus, reps=reps, seed=seed)
        for tau, value, lo, hi in zip(np.ravel(taus), profile, low, high, strict=True):
            rows.append(
                dict(budget=budget, scope="+".join(envs), arm=arm, n_seeds=matrix.shape[0], n_envs=len(envs),
                     tau=float(tau), value=float(value), ci_low=float(lo), ci_high=float(hi))
            )  # fmt: skip
    return rows


def sample_efficiency_rows(
    histories: Histories, norm: dict[str, Normaliser], reps: int, seed: int = 0
) -> list[dict]:
    """
    IQM of normalised scores (and its stratified-bootstrap CI) of every arm at each evaluation step,
    on the envs in which every arm has runs, at each step every one of these envs has a run of the arm
    at (the first ``n`` seeds of each env, ``n`` the fewest that reached the step, as for the IQM).

    :param histories: the evaluations (truncate them at the last budget first)
    :param norm: one normalisation for every step (the last budget's)
    :return: one row per arm and step (``SAMPLE_EFFICIENCY_COLUMNS``); empty when the arms share no env
    """
    arms = sorted(arms_of(histories))
    envs = sorted(env for env, env_arms in histories.items() if all(env_arms.get(a) for a in arms))
    rows = []
    for arm in arms:
        steps = sorted({t for env in envs for h in histories[env][arm].values() for t in h.timesteps})
        for step in steps:
            if not all(
                any(score_at(h, step) is not None for h in histories[env][arm].values()) for env in envs
            ):
                continue
            matrix = score_matrix(histories, arm, envs, step, norm)
            value, low, high = iqm_ci(matrix, reps=reps, seed=seed)
            rows.append(
                dict(steps=step, scope="+".join(envs), arm=arm, n_seeds=matrix.shape[0], n_envs=len(envs),
                     value=value, ci_low=low, ci_high=high)
            )  # fmt: skip
    return rows


# ----------------------------------------------------------------------------------------------
# Text outputs
# ----------------------------------------------------------------------------------------------
def _format_cell(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def write_csv(rows: list[dict], columns: Iterable[str], path: Path) -> None:
    """``rows`` as CSV with the given columns, floats to 6 significant digits, written atomically."""
    columns = tuple(columns)
    lines = [",".join(columns)]
    lines += [",".join(_format_cell(row[c]) for c in columns) for row in rows]
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_summary(rows: list[dict], path: Path) -> None:
    """``summary.csv``: the summary rows (``SUMMARY_COLUMNS``)."""
    write_csv(rows, SUMMARY_COLUMNS, path)


def write_normalisers(norms: dict[int, dict[str, Normaliser]], path: Path) -> None:
    """``normalisers.csv``: the ``R_random`` and ``R_best`` of every budget and env, with their sources."""
    lines = ["budget,env_id,r_random,r_best,random_source,best_source"]
    lines += [
        f"{budget},{env_id},{n.r_random:.6g},{n.r_best:.6g},{n.random_source},{n.best_source}"
        for budget, per_env in sorted(norms.items())
        for env_id, n in sorted(per_env.items())
    ]
    atomic_write_text(path, "\n".join(lines) + "\n")


def summary_markdown(rows: list[dict], command: str | None = None, baseline: str = DEFAULT_BASELINE) -> str:
    """
    The summary as one markdown table: a row per budget x scope x metric, a column per arm.

    :param command: the command that produced the report, shown first (in a code block)
    """
    arms = arm_order({r["arm"] for r in rows}, baseline)
    cells: dict[tuple, dict[str, str]] = defaultdict(dict)
    for r in rows:
        cells[(r["budget"], r["metric"] not in PER_ENV_METRICS, r["scope"], r["metric"])][r["arm"]] = (
            f"{r['value']:.3g} [{r['ci_low']:.3g}, {r['ci_high']:.3g}] (n={r['n_seeds']})"
        )
    lines = []
    if command is not None:
        lines += ["```", command, "```", ""]
    if any(r["metric"] not in PER_ENV_METRICS for r in rows):
        lines += [
            "Cells: value [95% CI] (n = seeds per env). Normalised score: 0 = random policy, "
            "1 = best score (normalisers.csv).",
            "",
        ]
    lines += ["| steps | scope | metric | " + " | ".join(arms) + " |", "|---" * (3 + len(arms)) + "|"]
    for (budget, _, scope, metric), by_arm in sorted(cells.items()):
        row = [format_steps(budget), scope, metric] + [by_arm.get(arm, "") for arm in arms]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------
# The report
# ----------------------------------------------------------------------------------------------
def make_report(
    results_dir: str | os.PathLike,
    budgets: list[int] | None = None,
    reps: int = 2000,
    baseline: str = DEFAULT_BASELINE,
    arms: list[str] | None = None,
    envs: list[str] | None = None,
    out_dir: str | os.PathLike | None = None,
    *,
    best_scores: dict[str, float] | None = None,
    command: str | None = None,
    labels: dict[str, str] | None = None,
) -> list[dict]:
    """
    Compute every statistic and write ``curves.png``, ``success.png`` (envs that report success),
    ``aggregate.png``, ``profiles.png``,
    ``sample_efficiency.png``, ``summary.csv``, ``summary.md``, ``normalisers.csv``, ``profiles.csv`` and
    ``sample_efficiency.csv`` into ``out_dir``.

    :param results_dir: a results folder (``runs/<env>/<arm>/seed_<s>/evaluations.csv``)
    :param budgets: budgets (steps) of the summary, the curves stopping at the last; default 50k, 100k and
        every multiple of 100k reached
    :param reps: bootstrap resamples
    :param baseline: the arm the probability of improvement is over (any arm with runs)
    :param arms: the arms compared (default: every arm of the folder); the normalisation's best score is
        taken over these arms only, so adding runs of another arm to the folder changes nothing here
    :param envs: the envs compared (default: every env of the folder)
    :param out_dir: where the figures and summaries go (default ``results_dir``)
    :param best_scores: env -> score that normalises to 1, instead of the best seen in these runs
    :param command: the command that produced the report, written at the top of ``summary.md``
    :param labels: arm -> its name in the figures' legends (e.g. ``{"sac_g997": "SAC (gamma 0.997)"}``);
        arms without one are named by their folder; the tables keep the folder names
    :return: the summary rows (``SUMMARY_COLUMNS``)
    """
    results_dir = Path(results_dir)
    everything = load_histories(results_dir)
    histories = select_histories(everything, arms, envs)
    if not histories:
        raise ValueError(
            f"results_dir {results_dir} holds no evaluation history (runs/*/*/seed_*/evaluations.csv)"
            + (f" of arms {arms}" if arms else "")
            + (f" in envs {envs}" if envs else "")
        )
    found = sorted(arms_of(histories))
    if baseline not in found:
        raise ValueError(
            f"baseline {baseline!r} has no runs among the arms compared in {results_dir}"
            + (f" (envs {envs})" if envs else "")
            + f"; arms found: {found}"
        )
    colors = arm_colors(arms_of(everything), baseline)  # the same colours in any report of this folder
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
    norms = {
        budget: normalisers(truncated(histories, budget), random_scores, best_scores) for budget in budgets
    }
    last = norms[budgets[-1]]
    rows = per_env_rows(histories, budgets, reps, baseline)
    rows += aggregate_rows(histories, budgets, norms, reps, baseline=baseline)

    plot_curves(histories, out_dir / "curves.png", reps, colors, baseline, labels)
    plot_success(histories, out_dir / "success.png", reps, colors, baseline, labels)
    aggregates = [r for r in rows if r["metric"] not in PER_ENV_METRICS]
    if aggregates:
        plot_aggregate(aggregates, out_dir / "aggregate.png", baseline, colors, last, labels)
    at = profile_budget(histories, budgets)
    profiles = profile_rows(histories, at, norms[at], reps) if at is not None else []
    if profiles:
        write_csv(profiles, PROFILE_COLUMNS, out_dir / "profiles.csv")
        plot_profiles(profiles, out_dir / "profiles.png", colors, baseline, norms[at], labels)
    efficiency = sample_efficiency_rows(truncated(histories, budgets[-1]), last, reps)
    if efficiency:
        write_csv(efficiency, SAMPLE_EFFICIENCY_COLUMNS, out_dir / "sample_efficiency.csv")
        plot_sample_efficiency(
            efficiency, out_dir / "sample_efficiency.png", colors, baseline, last, budgets[-1], labels
        )
    write_summary(rows, out_dir / "summary.csv")
    write_normalisers(norms, out_dir / "normalisers.csv")
    atomic_write_text(out_dir / "summary.md", summary_markdown(rows, command, baseline))
    return rows
