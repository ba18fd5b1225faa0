"""Learning curves of GSAC against SAC from an rl_zoo3 log folder (``sb3-delayed plot``).

Reads the files the zoo writes in ``<log folder>/<algo>/<env>_<run id>/``: ``evaluations.npz``
(SB3's ``EvalCallback``, written when training with ``--eval-freq > 0``) and the ``Monitor`` files
(read with SB3's ``load_results`` and smoothed with ``window_func``, like the zoo's ``plot_train``).
One row per environment: evaluation return (mean over runs, shaded standard error) and training
episode return (one line per run). rl_zoo3's ``all_plots`` is not reused for the aggregation because
it drops runs with a single evaluation and fails on one run evaluated on one episode.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from stable_baselines3.common.monitor import LoadMonitorResultsError, load_results
from stable_baselines3.common.results_plotter import X_TIMESTEPS, ts2xy, window_func

DEFAULT_ALGOS = ("gsac", "sac")


@dataclass
class RunCurves:
    """Curves of one training run."""

    path: Path
    eval_timesteps: np.ndarray | None  # (n_evals,)
    eval_returns: np.ndarray | None  # (n_evals,) mean over evaluation episodes
    train_timesteps: np.ndarray | None  # (n_episodes,)
    train_returns: np.ndarray | None  # (n_episodes,)


def _env_folder_name(env_id: str) -> str:
    # the zoo names run folders after huggingface_sb3's EnvironmentName: "/" becomes "-"
    return env_id.replace("/", "-")


def _marker(points: np.ndarray) -> str | None:
    # a curve of one or two points is invisible as a line alone
    return "o" if len(points) < 3 else None


def find_runs(log_folder: str | Path, algo: str, env_id: str) -> list[Path]:
    """
    Run folders of ``algo`` on ``env_id`` in a zoo log folder (``<algo>/<env>_<id>[_<uuid>]``).

    :param log_folder: the zoo's ``-f`` folder
    :param algo: zoo name of the algorithm
    :param env_id: environment id (``sb3_delayed/SMaze-v0`` or its folder form ``sb3_delayed-SMaze-v0``)
    :return: the run folders, by run id
    """
    pattern = re.compile(rf"^{re.escape(_env_folder_name(env_id))}_(\d+)(_.*)?$")
    algo_folder = Path(log_folder) / algo
    if not algo_folder.is_dir():
        return []
    runs = [
        (int(match.group(1)), path) for path in algo_folder.iterdir() if (match := pattern.match(path.name))
    ]
    return [path for _, path in sorted(runs) if path.is_dir()]


def find_envs(log_folder: str | Path, algos: Sequence[str]) -> list[str]:
    """Environment names (folder form) with at least one run of one of ``algos``."""
    names = set()
    for algo in algos:
        algo_folder = Path(log_folder) / algo
        if algo_folder.is_dir():
            for path in algo_folder.iterdir():
                match = re.match(r"^(.+)_(\d+)(_[0-9a-f-]{36})?$", path.name)
                if match and path.is_dir():
                    names.add(match.group(1))
    return sorted(names)


def load_run(path: Path, episode_window: int = 10, max_timesteps: int | None = None) -> RunCurves:
    """
    Evaluation and training curves of one run folder.

    :param path: run folder
    :param episode_window: rolling window (episodes) for the training return
    :param max_timesteps: drop points after this many steps
    :return: the curves (``None`` where the run has no such file)
    """
    eval_timesteps = eval_returns = train_timesteps = train_returns = None
    evaluations = path / "evaluations.npz"
    if evaluations.is_file():
        with np.load(evaluations) as data:
            eval_timesteps = np.asarray(data["timesteps"])
            eval_returns = np.asarray(data["results"]).reshape(len(eval_timesteps), -1).mean(axis=1)
    try:
        monitor = load_results(str(path))
    except LoadMonitorResultsError:
        monitor = None
    if monitor is not None and len(monitor) > 0:
        train_timesteps, train_returns = ts2xy(monitor, X_TIMESTEPS)
        if len(train_timesteps) >= episode_window > 1:
            train_timesteps, train_returns = window_func(
                train_timesteps, train_returns, episode_window, np.mean
            )
    if max_timesteps is not None:
        if eval_timesteps is not None:
            keep = eval_timesteps <= max_timesteps
            eval_timesteps, eval_returns = eval_timesteps[keep], eval_returns[keep]
        if train_timesteps is not None:
            keep = train_timesteps <= max_timesteps
            train_timesteps, train_returns = train_timesteps[keep], train_returns[keep]
    return RunCurves(path, eval_timesteps, eval_returns, train_timesteps, train_returns)


class EvaluationSummary(NamedTuple):
    """Evaluation return over runs, on the evaluations all runs share."""

    timesteps: np.ndarray  # (n_evals,)
    mean: np.ndarray  # (n_evals,) mean over runs
    std_error: np.ndarray  # (n_evals,) standard error of that mean
    median: np.ndarray  # (n_evals,) median over runs
    n_runs: int


def aggregate_evaluations(runs: Sequence[RunCurves]) -> EvaluationSummary | None:
    """
    Mean, standard error and median over runs of the evaluation return, on the evaluations all runs share.

    :param runs: curves of the runs of one algorithm on one environment
    :return: the summary, or ``None`` without evaluations
    """
    curves = [(run.eval_timesteps, run.eval_returns) for run in runs if run.eval_timesteps is not None]
    curves = [(steps, returns) for steps, returns in curves if len(steps) > 0]
    if not curves:
        return None
    length = min(len(steps) for steps, _ in curves)
    timesteps = curves[0][0][:length]
    returns = np.stack([values[:length] for _, values in curves])  # (n_runs, n_evals)
    std_error = returns.std(axis=0) / np.sqrt(len(curves))
    return EvaluationSummary(
        timesteps, returns.mean(axis=0), std_error, np.median(returns, axis=0), len(curves)
    )


def plot_learning_curves(
    log_folder: str | Path,
    env_ids: Sequence[str] | None = None,
    algos: Sequence[str] = DEFAULT_ALGOS,
    output: str | Path | None = None,
    max_timesteps: int | None = None,
    episode_window: int = 10,
) -> Path:
    """
    Draw evaluation and training curves of ``algos`` per environment and save them as PNG.

    :param log_folder: the zoo's ``-f`` folder
    :param env_ids: environments to draw (default: every environment with a run)
    :param algos: algorithms to compare (zoo names)
    :param output: PNG file (default ``<log_folder>/learning_curves.png``)
    :param max_timesteps: cut the curves after this many steps
    :param episode_window: rolling window (episodes) of the training curves
    :return: path of the PNG
    :raises FileNotFoundError: if the folder holds no run of ``algos``
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    env_names = [_env_folder_name(env) for env in env_ids] if env_ids else find_envs(log_folder, algos)
    runs = {
        (env, algo): [
            load_run(path, episode_window, max_timesteps) for path in find_runs(log_folder, algo, env)
        ]
        for env in env_names
        for algo in algos
    }
    if not any(runs.values()):
        raise FileNotFoundError(
            f"no run of {', '.join(algos)} in {log_folder} (for envs: {env_names or 'any'})"
        )
    output = Path(output) if output is not None else Path(log_folder) / "learning_curves.png"
    output.parent.mkdir(parents=True, exist_ok=True)

    colors = {algo: f"C{index}" for index, algo in enumerate(algos)}
    figure, axes = plt.subplots(len(env_names), 2, figsize=(11, 3.6 * len(env_names)), squeeze=False)
    print("last evaluation return over runs:")
    print(f"{'env':<28} {'algo':<6} {'runs':>4} {'timesteps':>10} {'median':>10} {'mean +/- s.e.':>18}")
    for row, env in enumerate(env_names):
        eval_axis, train_axis = axes[row]
        for algo in algos:
            summary = aggregate_evaluations(runs[env, algo])
            if summary is not None:
                steps, mean, std_error, median, n_runs = summary
                label = f"{algo} ({n_runs} run{'s' if n_runs > 1 else ''})"
                eval_axis.plot(
                    steps, mean, color=colors[algo], label=label, linewidth=2, marker=_marker(steps)
                )
                eval_axis.fill_between(
                    steps, mean - std_error, mean + std_error, color=colors[algo], alpha=0.25
                )
                print(
                    f"{env:<28} {algo:<6} {n_runs:>4} {int(steps[-1]):>10} {median[-1]:>10.2f} "
                    f"{mean[-1]:>10.2f} +/- {std_error[-1]:<8.2f}"
                )
            for index, run in enumerate(runs[env, algo]):
                if run.train_timesteps is not None:
                    label = algo if index == 0 else None
                    train_axis.plot(
                        run.train_timesteps,
                        run.train_returns,
                        color=colors[algo],
                        alpha=0.7,
                        label=label,
                        marker=_marker(run.train_timesteps),
                    )
        eval_axis.set_title(f"{env}: evaluation return")
        train_axis.set_title(f"{env}: training episode return (rolling {episode_window})")
        for axis in (eval_axis, train_axis):
            axis.set_xlabel("timesteps")
            axis.set_ylabel("return")
            axis.grid(alpha=0.3)
            if axis.get_legend_handles_labels()[0]:
                axis.legend()
            else:
                axis.text(
                    0.5,
                    0.5,
                    "no data (evaluations need --eval-freq > 0)",
                    ha="center",
                    transform=axis.transAxes,
                )
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    plt.close(figure)
    print(f"Saved {output}")
    return output


def plot_main(argv: Sequence[str]) -> Path:
    """``sb3-delayed plot``: parse ``argv`` and call :func:`plot_learning_curves`."""
    parser = argparse.ArgumentParser(prog="sb3-delayed plot", description=__doc__.split("\n")[0])
    parser.add_argument("-f", "--log-folder", default="logs", help="rl_zoo3 log folder (train's -f)")
    parser.add_argument("-e", "--env", nargs="+", default=None, help="environments (default: all found)")
    parser.add_argument("-a", "--algos", nargs="+", default=list(DEFAULT_ALGOS), help="algorithms to compare")
    parser.add_argument(
        "-o", "--output", default=None, help="PNG file (default: <log folder>/learning_curves.png)"
    )
    parser.add_argument(
        "-max", "--max-timesteps", type=int, default=None, help="cut the curves after N steps"
    )
    parser.add_argument(
        "-w", "--episode-window", type=int, default=10, help="rolling window of training curves"
    )
    args = parser.parse_args(list(argv))
    return plot_learning_curves(
        args.log_folder, args.env, args.algos, args.output, args.max_timesteps, args.episode_window
    )
