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
rebuilt here on numpy, as ``rliable.library`` does not import with recent pandas.
"""

from __future__ import annotations

import csv
import os
from collections import defaultdict
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from sb3_delayed.compare.storage import EvalHistory, atomic_save, atomic_write_text, iter_runs

DEFAULT_BASELINE = "sac"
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
#: how the two bounds of an env's normalisation were obtained (``normalisers.csv``)
RANDOM_MEASURED, RANDOM_LOWEST_SEEN = "random_policy", "lowest_seen"
BEST_SEEN, BEST_GIVEN = "best_seen", "given"

Histories = dict[str, dict[str, dict[int, EvalHistory]]]  # env -> arm -> seed -> history


class Normaliser(NamedTuple):
    """The bounds ``(R_random, R_best)`` of an env's normalised score and where each comes from."""

    r_random: float
    r_best: float
    random_source: str = RANDOM_MEASURED
    best_source: str = BEST_SEEN


def _rliable_metrics() -> Any:
    try:
        from rliable import metrics
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise ImportError("the report needs rliable: pip install 'sb3-delayed[plots]'") from error
    return metrics


# ----------------------------------------------------------------------------------------------
# Arms
# ----------------------------------------------------------------------------------------------
def arm_order(arms: Iterable[str], baseline: str = DEFAULT_BASELINE) -> list[str]:
    """The arms, baseline first, then the others by name."""
    return sorted(set(arms), key=lambda arm: (arm != baseline, arm))


def arm_colors(arms: Iterable[str], baseline: str = DEFAULT_BASELINE) -> dict[str, str]:
    """One distinct colour per arm, given by its place in :func:`arm_order` (baseline ``C0``)."""
    ordered = arm_order(arms, baseline)
    if len(ordered) <= 10:
        return {arm: f"C{index}" for index, arm in enumerate(ordered)}
    import matplotlib

    cmap = matplotlib.colormaps["gist_rainbow"]
    return {arm: matplotlib.colors.to_hex(cmap(index / len(ordered))) for index, arm in enumerate(ordered)}


def _seeds_text(counts: Iterable[int]) -> str:
    """``[3, 3] -> '3 seeds'``, ``[1] -> '1 seed'``, ``[2, 3] -> '2-3 seeds'``."""
    counts = [int(n) for n in counts]
    low, high = min(counts), max(counts)
    if low == high:
        return f"{high} seed{'s' * (high != 1)}"
    return f"{low}-{high} seeds"


# ----------------------------------------------------------------------------------------------
# Loading and selecting
# ----------------------------------------------------------------------------------------------
def load_histories(results_dir: str | os.PathLike) -> Histories:
    """Every evaluation history under ``results_dir`` (runs without any evaluation are left out)."""
    histories: Histories = defaultdict(lambda: defaultdict(dict))
    for env_id, arm, seed, path in iter_runs(results_dir):
        history = EvalHistory.load_csv(path)
        if len(history) > 0:
            histories[env_id][arm][seed] = history
    return histories


def load_random_scores(results_dir: str | os.PathLike) -> dict[str, float]:
    """Env -> mean return of the uniform random policy, from ``random_scores.csv`` (empty if absent)."""
    path = Path(results_dir) / "random_scores.csv"
    if not path.is_file():
        return {}
    with open(path, newline="") as handle:
        return {row["env_id"]: float(row["random_return"]) for row in csv.DictReader(handle)}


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
                        [h.successes[i] for i in keep] if h.successes else [],
                    )
    return result


def _arms_of(histories: Histories) -> set[str]:
    return {arm for env_arms in histories.values() for arm, runs in env_arms.items() if runs}


def default_budgets(histories: Histories) -> list[int]:
    """50k, 100k and every multiple of 100k up to the furthest evaluation; the furthest evaluation itself
    when no run reached 50k (a short comparison)."""
    furthest = max(
        max(h.timesteps) for arms in histories.values() for runs in arms.values() for h in runs.values()
    )
    budgets = [50_000] + list(range(100_000, furthest + 1, 100_000))
    return [b for b in budgets if b <= furthest] or [furthest]


# ----------------------------------------------------------------------------------------------
# Scores
# ----------------------------------------------------------------------------------------------
def score_at(history: EvalHistory, budget: int) -> float | None:
    """Mean evaluation return at exactly ``budget`` steps, ``None`` if the run has not reached it."""
    if budget in history.timesteps:
        return float(np.mean(history.results[history.timesteps.index(budget)]))
    return None


def success_at(history: EvalHistory, budget: int) -> float | None:
    """Share of the evaluation episodes at exactly ``budget`` steps that succeeded, ``None`` if the run has
    not reached it or its env reports no success."""
    if budget in history.timesteps:
        return history.success_rate(history.timesteps.index(budget))
    return None


def lengths_at(history: EvalHistory, budget: int) -> np.ndarray | None:
    """Lengths of the evaluation episodes at exactly ``budget`` steps, ``None`` before the run reached it."""
    if budget in history.timesteps:
        return np.asarray(history.ep_lengths[history.timesteps.index(budget)], dtype=np.float64)
    return None


def time_limit(env_id: str) -> int | None:
    """The registered time limit (``max_episode_steps``) of ``env_id``, ``None`` when it has none or the id is
    not registered in this process."""
    import gymnasium as gym

    try:
        return gym.spec(env_id).max_episode_steps
    except gym.error.Error:
        return None


def length_metrics(limit: int | None) -> list[tuple[str, Callable[[EvalHistory, int], float | None]]]:
    """``(metric, per_run)`` pairs of the episode lengths: ``mean_length`` and, with a time ``limit``,
    ``ended_share`` (share of episodes shorter than ``limit``) and ``ended_length`` (their mean length;
    ``None`` for a run where none ended)."""

    def mean_length(history: EvalHistory, budget: int) -> float | None:
        lengths = lengths_at(history, budget)
        return None if lengths is None else float(lengths.mean())

    def ended_share(history: EvalHistory, budget: int) -> float | None:
        lengths = lengths_at(history, budget)
        return None if lengths is None else float(np.mean(lengths < limit))

    def ended_length(history: EvalHistory, budget: int) -> float | None:
        lengths = lengths_at(history, budget)
        ended = None if lengths is None else lengths[lengths < limit]
        return None if ended is None or len(ended) == 0 else float(ended.mean())

    pairs = [("mean_length", mean_length)]
    return pairs if limit is None else pairs + [("ended_share", ended_share), ("ended_length", ended_length)]


def mean_over_evaluations(history: EvalHistory, budget: int) -> float | None:
    """Mean of the evaluation returns at every evaluation up to ``budget`` (area under the curve / steps)."""
    if budget not in history.timesteps:
        return None
    return float(
        np.mean([np.mean(r) for t, r in zip(history.timesteps, history.results, strict=True) if t <= budget])
    )


def normalisers(
    histories: Histories, random_scores: dict[str, float], best_scores: dict[str, float] | None = None
) -> dict[str, Normaliser]:
    """
    Per env the bounds of the normalised score.

    :param histories: the evaluations the best score is taken over (truncate them at the budget first)
    :param random_scores: env -> random policy's return; an env without one falls back to the lowest
        evaluation mean seen
    :param best_scores: env -> best score, used instead of the best evaluation mean seen (envs not in
        ``histories`` are ignored)
    """
    best_scores = best_scores or {}
    result = {}
    for env_id, arms in histories.items():
        means = np.concatenate([h.mean_returns() for runs in arms.values() for h in runs.values()])
        if env_id in random_scores:
            low, low_source = float(random_scores[env_id]), RANDOM_MEASURED
        else:
            low, low_source = float(means.min()), RANDOM_LOWEST_SEEN
        if env_id in best_scores:
            high, high_source = float(best_scores[env_id]), BEST_GIVEN
            if not high > low:
                raise ValueError(
                    f"the best score given for {env_id} ({high:g}) is not above its random score ({low:g})"
                )
        else:
            high, high_source = float(means.max()), BEST_SEEN
            if high <= low:
                high = low + 1.0  # degenerate (nothing beat random): scores stay finite, all <= 0
        result[env_id] = Normaliser(low, high, low_source, high_source)
    return result


def score_matrix(
    histories: Histories, arm: str, envs: list[str], budget: int, norm: dict[str, Normaliser]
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


def _envs_with(histories: Histories, arm_names: Iterable[str], budget: int) -> list[str]:
    """The envs in which every named arm has at least one run that reached ``budget``."""
    arm_names = list(arm_names)
    return sorted(
        env_id
        for env_id, env_arms in histories.items()
        if all(any(score_at(h, budget) is not None for h in env_arms.get(a, {}).values()) for a in arm_names)
    )


# ----------------------------------------------------------------------------------------------
# Bootstrap
# ----------------------------------------------------------------------------------------------
def bootstrap_mean_ci(
    values: np.ndarray, confidence: float = 0.95, n_resamples: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """
    Mean of ``values`` (one per seed) and its percentile-bootstrap confidence interval.

    :return: ``(mean, low, high)``; with a single value the interval collapses to the value.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or len(values) == 0:
        raise ValueError(f"values must be a non-empty 1-D array, got shape {values.shape}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    mean = float(values.mean())
    if len(values) == 1:
        return mean, mean, mean
    rng = np.random.default_rng(seed)
    resampled = values[rng.integers(0, len(values), size=(n_resamples, len(values)))].mean(axis=1)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(resampled, [alpha, 1.0 - alpha])
    return mean, float(low), float(high)


def stratified_bootstrap_ci(
    func: Callable[..., float],
    *score_matrices: np.ndarray,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """
    Point estimate ``func(*score_matrices)`` and its stratified percentile-bootstrap CI: the runs of
    each task (column) of each matrix are resampled with replacement, independently, as rliable's
    ``StratifiedBootstrap`` / ``StratifiedIndependentBootstrap`` do.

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


def stratified_resamples(scores: np.ndarray, reps: int = 2000, seed: int = 0) -> np.ndarray:
    """``reps`` stratified resamples ``(reps, n_runs, n_tasks)`` of a ``(n_runs, n_tasks)`` matrix: the
    runs of each task drawn with replacement, independently of the other tasks."""
    scores = np.asarray(scores, dtype=np.float64)
    n_runs, n_tasks = scores.shape
    rows = np.random.default_rng(seed).integers(0, n_runs, size=(reps, n_runs, n_tasks))
    return np.take_along_axis(np.broadcast_to(scores, (reps, n_runs, n_tasks)), rows, axis=1)


def _percentile_interval(samples: np.ndarray, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(samples, [alpha, 1.0 - alpha], axis=0)
    return low, high


def iqm_ci(
    scores: np.ndarray, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """IQM (25% trimmed mean over all runs and tasks) of ``(n_runs, n_tasks)`` scores and its
    stratified-bootstrap CI, all resamples at once (the estimator of ``rliable.metrics.aggregate_iqm``)."""
    from scipy import stats

    scores = np.asarray(scores, dtype=np.float64)
    samples = stats.trim_mean(stratified_resamples(scores, reps, seed).reshape(reps, -1), 0.25, axis=1)
    low, high = _percentile_interval(samples, confidence)
    return float(stats.trim_mean(scores, 0.25, axis=None)), float(low), float(high)


def performance_profile(
    scores: np.ndarray, taus: np.ndarray, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Performance profile (rliable's run-score distribution): the fraction of all runs of all tasks whose
    score exceeds each ``tau``, with its stratified-bootstrap CI.

    :param scores: normalised scores ``(n_runs, n_tasks)``
    :param taus: thresholds
    :return: ``(profile, low, high)``, each of the shape of ``taus``
    """
    scores = np.asarray(scores, dtype=np.float64)
    taus = np.asarray(taus, dtype=np.float64)
    resampled = stratified_resamples(scores, reps, seed).reshape(reps, -1)
    profile = np.array([np.mean(scores > tau) for tau in taus.ravel()])
    samples = np.stack([np.mean(resampled > tau, axis=1) for tau in taus.ravel()], axis=1)
    low, high = _percentile_interval(samples, confidence)
    return profile.reshape(taus.shape), low.reshape(taus.shape), high.reshape(taus.shape)


# ----------------------------------------------------------------------------------------------
# Statistics
# ----------------------------------------------------------------------------------------------
def curve(
    runs: dict[int, EvalHistory], reps: int, measure: Callable[[EvalHistory, int], float | None] = score_at
) -> dict[str, np.ndarray]:
    """Mean and bootstrap CI over seeds of ``measure`` (default the evaluation return) at every evaluation
    step where at least one seed has it."""
    steps = sorted({t for h in runs.values() for t in h.timesteps})
    rows = []
    for t in steps:
        values = [measure(h, t) for h in runs.values()]
        values = np.array([v for v in values if v is not None])
        if len(values):
            rows.append((t, *bootstrap_mean_ci(values, n_resamples=reps), len(values)))
    table = np.array(rows, dtype=np.float64).reshape(-1, 5)
    return {
        "steps": table[:, 0],
        "mean": table[:, 1],
        "low": table[:, 2],
        "high": table[:, 3],
        "n": table[:, 4],
    }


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
    arms = sorted(_arms_of(histories))
    for budget in budgets:
        norm = norms[budget]
        shared = _envs_with(histories, arms, budget)
        for arm in arms:
            own = _envs_with(histories, [arm], budget)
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
            envs = _envs_with(histories, [arm, baseline], budget)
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
    arms = _arms_of(histories)
    reached = [b for b in budgets if _envs_with(histories, arms, b)]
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
    arms = sorted(_arms_of(histories))
    envs = _envs_with(histories, arms, budget)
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
    arms = sorted(_arms_of(histories))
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
# Figures
# ----------------------------------------------------------------------------------------------
def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _steps_formatter() -> Any:
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda x, _: format_steps(int(round(x))))


def _save_figure(fig: Any, path: Path) -> None:
    atomic_save(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))


def _normalised_text(norm: dict[str, Normaliser] | None = None) -> str:
    sources = {n.best_source for n in (norm or {}).values()}
    best = {
        frozenset({BEST_GIVEN}): "best score given",
        frozenset({BEST_SEEN}): "best seen",
    }.get(frozenset(sources), "best score given or seen")
    return f"0 = random policy, 1 = {best} (normalisers.csv)"


def _plot_per_env(
    histories: Histories,
    envs: list[str],
    path: Path,
    reps: int,
    colors: dict[str, str] | None,
    baseline: str,
    measure: Callable[[EvalHistory, int], float | None],
    ylabel: str,
    title: str,
) -> None:
    """One panel per env of ``envs``: each arm's mean ``measure`` against training steps with its CI."""
    plt = _pyplot()
    colors = colors or arm_colors(_arms_of(histories), baseline)
    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 3.8), squeeze=False)
    for ax, env_id in zip(axes[0], envs, strict=True):
        for arm in arm_order(histories[env_id], baseline):
            c = curve(histories[env_id][arm], reps, measure)
            if not len(c["steps"]):
                continue
            label = f"{arm} ({_seeds_text(c['n'])}, to {format_steps(int(c['steps'].max()))} steps)"
            ax.plot(c["steps"], c["mean"], label=label, color=colors.get(arm))
            ax.fill_between(c["steps"], c["low"], c["high"], alpha=0.25, color=colors.get(arm))
        ax.set_title(env_id)
        ax.set_xlabel("training steps (environment steps)")
        ax.xaxis.set_major_formatter(_steps_formatter())
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    _save_figure(fig, path)
    plt.close(fig)


def plot_curves(
    histories: Histories,
    path: Path,
    reps: int,
    colors: dict[str, str] | None = None,
    baseline: str = DEFAULT_BASELINE,
) -> None:
    """``curves.png``: per env, each arm's mean evaluation return against training steps with its CI."""
    _plot_per_env(
        histories, sorted(histories), path, reps, colors, baseline, score_at,
        "evaluation return (sum of rewards)",
        "Mean evaluation return (deterministic episodes), 95% bootstrap CI over seeds",
    )  # fmt: skip


def plot_success(
    histories: Histories,
    path: Path,
    reps: int,
    colors: dict[str, str] | None = None,
    baseline: str = DEFAULT_BASELINE,
) -> bool:
    """``success.png``: per env whose runs report success, each arm's mean success rate of the evaluation
    episodes against training steps with its CI; ``False`` (no figure) where no env reports success."""
    envs = [
        env_id
        for env_id in sorted(histories)
        if any(h.reports_success for runs in histories[env_id].values() for h in runs.values())
    ]
    if envs:
        _plot_per_env(
            histories, envs, path, reps, colors, baseline, success_at,
            "success rate of the evaluation episodes",
            "Mean success rate (deterministic episodes), 95% bootstrap CI over seeds",
        )  # fmt: skip
    return bool(envs)


def plot_aggregate(
    rows: list[dict],
    path: Path,
    baseline: str = DEFAULT_BASELINE,
    colors: dict[str, str] | None = None,
    norm: dict[str, Normaliser] | None = None,
) -> None:
    """``aggregate.png``: IQM, mean, optimality gap and probability of improvement at each budget."""
    plt = _pyplot()
    colors = colors or arm_colors({r["arm"] for r in rows}, baseline)
    panels = (
        ("iqm_normalised", "IQM of normalised score"),
        ("mean_normalised", "mean normalised score"),
        ("optimality_gap_normalised", "optimality gap (1 - mean of min(score, 1))"),
        (f"prob_improvement_over_{baseline}", f"P(arm > {baseline})"),
    )
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.6))
    budgets = sorted({r["budget"] for r in rows})
    for ax, (metric, ylabel) in zip(axes.ravel(), panels, strict=True):
        selected = [r for r in rows if r["metric"] == metric]
        # per arm and budget, the value on the envs every arm reached (the fewest envs): comparable points
        narrowest: dict[tuple, dict] = {}
        for r in selected:
            key = (r["arm"], r["budget"])
            if key not in narrowest or r["n_envs"] < narrowest[key]["n_envs"]:
                narrowest[key] = r
        selected = list(narrowest.values())
        arms = arm_order({r["arm"] for r in selected}, baseline)
        width = 0.8 / max(len(arms), 1)
        for k, arm in enumerate(arms):
            points = [r for r in selected if r["arm"] == arm]
            label = f"{arm} ({_seeds_text(r['n_seeds'] for r in points)} per env)"
            for index, r in enumerate(sorted(points, key=lambda r: r["budget"])):
                x = budgets.index(r["budget"]) + (k - (len(arms) - 1) / 2) * width
                err = [[r["value"] - r["ci_low"]], [r["ci_high"] - r["value"]]]
                ax.errorbar(
                    x, r["value"], yerr=err, fmt="o", capsize=4, color=colors.get(arm),
                    label=label if index == 0 else None,
                )  # fmt: skip
                ax.annotate(
                    f"{r['n_seeds']}s/{r['n_envs']}e",
                    (x, r["ci_high"]),
                    fontsize=7,
                    ha="center",
                    xytext=(0, 3),
                    textcoords="offset points",
                )
        ax.set_xticks(range(len(budgets)), [format_steps(b) for b in budgets])
        ax.set_xlabel("budget (training steps); labels: seeds per env / envs")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if selected:
            ax.legend(fontsize=8)
    axes[1, 1].axhline(0.5, color="gray", linestyle="--", linewidth=1)
    axes[1, 1].set_ylim(-0.05, 1.1)
    fig.suptitle(
        "Aggregates on the envs every arm reached, 95% stratified-bootstrap CI\n"
        f"normalised score: {_normalised_text(norm)}",
        fontsize=10,
    )
    _save_figure(fig, path)
    plt.close(fig)


def plot_profiles(
    rows: list[dict],
    path: Path,
    colors: dict[str, str] | None = None,
    baseline: str = DEFAULT_BASELINE,
    norm: dict[str, Normaliser] | None = None,
) -> None:
    """``profiles.png``: each arm's fraction of runs above a normalised score ``tau``, with its CI."""
    plt = _pyplot()
    colors = colors or arm_colors({r["arm"] for r in rows}, baseline)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for arm in arm_order({r["arm"] for r in rows}, baseline):
        points = [r for r in rows if r["arm"] == arm]
        tau = [r["tau"] for r in points]
        label = f"{arm} ({_seeds_text([points[0]['n_seeds']])} x {points[0]['n_envs']} envs)"
        ax.plot(tau, [r["value"] for r in points], color=colors.get(arm), label=label)
        ax.fill_between(
            tau,
            [r["ci_low"] for r in points],
            [r["ci_high"] for r in points],
            color=colors.get(arm),
            alpha=0.2,
        )
    ax.set_xlabel(r"normalised score $\tau$" + f" ({_normalised_text(norm)})")
    ax.set_ylabel(r"fraction of runs with score $> \tau$")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    budget, scope = rows[0]["budget"], rows[0]["scope"]
    ax.set_title(
        f"Performance profiles at {format_steps(budget)} training steps on {scope.replace('+', ', ')}\n"
        "95% stratified-bootstrap CI",
        fontsize=10,
    )
    _save_figure(fig, path)
    plt.close(fig)


def plot_sample_efficiency(
    rows: list[dict],
    path: Path,
    colors: dict[str, str] | None = None,
    baseline: str = DEFAULT_BASELINE,
    norm: dict[str, Normaliser] | None = None,
    normalised_at: int | None = None,
) -> None:
    """``sample_efficiency.png``: each arm's IQM of normalised scores against training steps, with its CI.

    :param normalised_at: the budget whose normalisation every step uses (shown in the title)
    """
    plt = _pyplot()
    colors = colors or arm_colors({r["arm"] for r in rows}, baseline)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for arm in arm_order({r["arm"] for r in rows}, baseline):
        points = sorted((r for r in rows if r["arm"] == arm), key=lambda r: r["steps"])
        steps = [r["steps"] for r in points]
        label = f"{arm} ({_seeds_text(r['n_seeds'] for r in points)} per env)"
        ax.plot(steps, [r["value"] for r in points], color=colors.get(arm), label=label)
        ax.fill_between(
            steps,
            [r["ci_low"] for r in points],
            [r["ci_high"] for r in points],
            color=colors.get(arm),
            alpha=0.2,
        )
    ax.set_xlabel("training steps (environment steps)")
    ax.xaxis.set_major_formatter(_steps_formatter())
    ax.set_ylabel("IQM of normalised score")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    scope = rows[0]["scope"].replace("+", ", ")
    at = f" (bounds at {format_steps(normalised_at)} steps)" if normalised_at is not None else ""
    ax.set_title(
        f"Sample efficiency on {scope}, 95% stratified-bootstrap CI\n"
        f"normalised score{at}: {_normalised_text(norm)}",
        fontsize=9,
    )
    _save_figure(fig, path)
    plt.close(fig)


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


def format_steps(steps: int) -> str:
    """``50000 -> '50k'``, ``1500 -> '1500'``."""
    return f"{steps // 1000}k" if steps % 1000 == 0 and steps >= 1000 else str(steps)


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
    found = sorted(_arms_of(histories))
    if baseline not in found:
        raise ValueError(
            f"baseline {baseline!r} has no runs among the arms compared in {results_dir}"
            + (f" (envs {envs})" if envs else "")
            + f"; arms found: {found}"
        )
    colors = arm_colors(_arms_of(everything), baseline)  # the same colours in any report of this folder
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

    plot_curves(histories, out_dir / "curves.png", reps, colors, baseline)
    plot_success(histories, out_dir / "success.png", reps, colors, baseline)
    aggregates = [r for r in rows if r["metric"] not in PER_ENV_METRICS]
    if aggregates:
        plot_aggregate(aggregates, out_dir / "aggregate.png", baseline, colors, last)
    at = profile_budget(histories, budgets)
    profiles = profile_rows(histories, at, norms[at], reps) if at is not None else []
    if profiles:
        write_csv(profiles, PROFILE_COLUMNS, out_dir / "profiles.csv")
        plot_profiles(profiles, out_dir / "profiles.png", colors, baseline, norms[at])
    efficiency = sample_efficiency_rows(truncated(histories, budgets[-1]), last, reps)
    if efficiency:
        write_csv(efficiency, SAMPLE_EFFICIENCY_COLUMNS, out_dir / "sample_efficiency.csv")
        plot_sample_efficiency(
            efficiency, out_dir / "sample_efficiency.png", colors, baseline, last, budgets[-1]
        )
    write_summary(rows, out_dir / "summary.csv")
    write_normalisers(norms, out_dir / "normalisers.csv")
    atomic_write_text(out_dir / "summary.md", summary_markdown(rows, command, baseline))
    return rows
