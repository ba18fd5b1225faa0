"""
Bootstrap confidence intervals of the comparison report: the percentile bootstrap of a mean over seeds,
and the stratified bootstrap of rliable (runs resampled within each task, independently) for aggregates
of ``(n_runs, n_tasks)`` score matrices: any statistic, the IQM and performance profiles.

rliable's bootstrap (``arch``) is rebuilt here on numpy, as ``rliable.library`` does not import with
recent pandas; the point estimates are rliable's (``sb3_delayed.compare.report``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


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
