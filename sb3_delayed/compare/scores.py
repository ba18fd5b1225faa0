"""
The evaluation histories of a results folder (layout in :mod:`sb3_delayed.compare.storage`) and what is
read from them: loading and selecting runs, each run's score at a budget, the normalisation of an env's
scores, the mean curve over seeds, and the arms' order and colours every table and figure shares.
"""

from __future__ import annotations

import csv
import os
from collections import defaultdict
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sb3_delayed.compare.bootstrap import bootstrap_mean_ci
from sb3_delayed.compare.storage import EvalHistory, iter_runs

DEFAULT_BASELINE = "sac"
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


# ----------------------------------------------------------------------------------------------
# Arms and step counts, named alike in every table and figure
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


def format_steps(steps: int) -> str:
    """``50000 -> '50k'``, ``1500 -> '1500'``."""
    return f"{steps // 1000}k" if steps % 1000 == 0 and steps >= 1000 else str(steps)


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


def arms_of(histories: Histories) -> set[str]:
    """The arms with at least one run in some env."""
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


def envs_with(histories: Histories, arm_names: Iterable[str], budget: int) -> list[str]:
    """The envs in which every named arm has at least one run that reached ``budget``."""
    arm_names = list(arm_names)
    return sorted(
        env_id
        for env_id, env_arms in histories.items()
        if all(any(score_at(h, budget) is not None for h in env_arms.get(a, {}).values()) for a in arm_names)
    )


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
