"""GSAC against SAC at a glance: one row per task, the probability that a GSAC run beats a SAC run.

``sb3-delayed report --at-a-glance TASKS.yml`` reads a list of tasks, each naming where its committed runs
are, and writes beside the file ``gsac_vs_sac.csv``, ``gsac_vs_sac.md`` and ``gsac_vs_sac.png``. A task
reads its per-run scores from one of two sources:

- a ``compare`` folder (``results:``, ``env:``, ``budget:``): each run's mean evaluation return at the
  budget, or its success rate there (``score: success``);
- a maze study's ``per_cell.csv`` (``per_cell:``, ``maze:``): each run's mean over start cells of a
  column (``score:``, default ``mean_return``);
- a table of shared episodes (``episodes:``, e.g. ``pointmaze_reach``'s ``reach.csv`` or
  ``goal_success``'s ``episodes.csv``, one row per run and episode): each run's mean of a column
  (``score:``, default ``success``) over its episodes.

For every baseline of a task the row gives ``P(GSAC > baseline)``: the chance that a GSAC run picked at
random scores above a baseline run picked at random (ties count half), over every pair of their seeds,
with a 95% percentile-bootstrap interval that resamples each arm's seeds. A task file::

    - task: Hopper-v5, 100k steps          # the row's label
      results: results/mujoco_default
      env: Hopper-v5
      budget: 100000
      gsac: gsac_d1_w01                    # the arm of GSAC's default
      baselines: {sac: SAC (gamma 0.99), sac_g995: SAC (gamma 0.995)}
    - task: U-maze, goals keep paying, 100k steps
      per_cell: results/mazes_every_step_50k/per_cell_100k.csv
      maze: UMaze
      gsac: gsac_w01
      baselines: {sac: SAC (gamma 0.99)}
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_delayed.compare.arms import ArmError
from sb3_delayed.compare.scores import load_histories, score_at, success_at
from sb3_delayed.compare.storage import atomic_save, atomic_write_text, read_commented_csv, write_csv

#: The files :func:`at_a_glance` writes beside the task file
OUTPUT_STEM = "gsac_vs_sac"
_COMPARE_KEYS = {"task", "results", "env", "budget", "gsac", "baselines", "score"}
_PER_CELL_KEYS = {"task", "per_cell", "maze", "gsac", "baselines", "score"}
_EPISODES_KEYS = {"task", "episodes", "gsac", "baselines", "score"}


@dataclass
class GlanceRow:
    """One task against one baseline."""

    task: str
    baseline: str  #: the baseline's label, e.g. "SAC (gamma 0.99)"
    baseline_arm: str  #: its arm (folder name), e.g. "sac"
    score: str  #: what each run scores, e.g. "mean return at 100k steps"
    gsac_scores: list[float]
    baseline_scores: list[float]
    probability: float  #: P(a GSAC run scores above a baseline run), ties half
    ci_low: float
    ci_high: float


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """``P(X > Y) + P(X = Y) / 2`` over every pair of an ``x`` and a ``y`` (the Mann-Whitney statistic)."""
    x, y = np.asarray(x, dtype=np.float64)[:, None], np.asarray(y, dtype=np.float64)[None, :]
    return float(np.mean((x > y) + 0.5 * (x == y)))


def probability_ci(
    x: np.ndarray, y: np.ndarray, reps: int = 2000, seed: int = 0, confidence: float = 0.95
) -> tuple[float, float]:
    """Percentile-bootstrap interval of :func:`probability_of_improvement`, resampling ``x`` and ``y``
    (each arm's seeds) independently."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    rng = np.random.default_rng(seed)
    xs = x[rng.integers(0, len(x), size=(reps, len(x)))]
    ys = y[rng.integers(0, len(y), size=(reps, len(y)))]
    wins = (xs[:, :, None] > ys[:, None, :]) + 0.5 * (xs[:, :, None] == ys[:, None, :])
    samples = wins.mean(axis=(1, 2))
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(samples, [alpha, 1.0 - alpha])
    return float(low), float(high)


def _compare_scores(base: Path, task: dict[str, Any], arm: str) -> tuple[list[float], str]:
    results, env_id, budget = base / str(task["results"]), str(task["env"]), int(task["budget"])
    kind = task.get("score", "return")
    if kind not in ("return", "success"):
        raise ArmError(f"task {task['task']!r}: score must be 'return' or 'success', got {kind!r}")
    runs = load_histories(results).get(env_id, {}).get(arm, {})
    read = score_at if kind == "return" else success_at
    scores = [value for _, history in sorted(runs.items()) if (value := read(history, budget)) is not None]
    steps = f"{budget // 1000}k" if budget % 1000 == 0 else str(budget)
    what = "mean evaluation return" if kind == "return" else "evaluation success rate"
    return scores, f"{what} at {steps} steps"


def _task_rows(path: Path, task: dict[str, Any]) -> list[dict[str, str]]:
    """The rows of a task's table; a missing table is the task file's error, not an empty row."""
    if not path.is_file():
        raise ArmError(f"task {task['task']!r}: no table at {path}")
    return read_commented_csv(path)


def _per_cell_scores(base: Path, task: dict[str, Any], arm: str) -> tuple[list[float], str]:
    path, maze, column = base / str(task["per_cell"]), str(task["maze"]), task.get("score", "mean_return")
    per_seed: dict[str, list[float]] = {}
    for row in _task_rows(path, task):
        if row["maze"] == maze and row["algo"] == arm:
            if column not in row:
                raise ArmError(f"task {task['task']!r}: {path.name} has no column {column!r}")
            per_seed.setdefault(row["seed"], []).append(float(row[column]))
    scores = [float(np.mean(values)) for _, values in sorted(per_seed.items())]
    return scores, f"{column.replace('_', ' ')}, mean over start cells"


def _episode_scores(base: Path, task: dict[str, Any], arm: str) -> tuple[list[float], str]:
    path, column = base / str(task["episodes"]), task.get("score", "success")
    per_seed: dict[int, list[float]] = {}
    for row in _task_rows(path, task):
        if row["arm"] == arm:
            if column not in row:
                raise ArmError(f"task {task['task']!r}: {path.name} has no column {column!r}")
            per_seed.setdefault(int(row["seed"]), []).append(float(row[column]))
    scores = [float(np.mean(values)) for _, values in sorted(per_seed.items())]
    episodes = {len(values) for values in per_seed.values()}
    count = f"{episodes.pop()} shared episodes" if len(episodes) == 1 else "shared episodes"
    return scores, f"{column.replace('_', ' ')}, mean over {count}"


def _source(task: dict[str, Any]) -> tuple[set[str], Any]:
    """The keys a task may hold and the function reading its per-run scores."""
    if "per_cell" in task:
        return _PER_CELL_KEYS, _per_cell_scores
    if "episodes" in task:
        return _EPISODES_KEYS, _episode_scores
    return _COMPARE_KEYS, _compare_scores


def read_tasks(path: str | Path) -> list[dict[str, Any]]:
    """The tasks of a task file, checked (``ArmError`` names what is missing or unknown)."""
    try:
        tasks = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as error:
        raise ArmError(f"{path} is not valid YAML: {error}") from None
    if not isinstance(tasks, list) or not tasks:
        raise ArmError(f"{path}: expected a non-empty list of tasks")
    for index, task in enumerate(tasks):
        if not isinstance(task, dict) or "task" not in task:
            raise ArmError(f"{path}: task {index} is not a mapping with a 'task' label")
        keys = _source(task)[0]
        required = keys - {"score"}
        if missing := sorted(required - set(task)):
            raise ArmError(f"{path}: task {task['task']!r} lacks {missing}")
        if unknown := sorted(set(task) - keys):
            raise ArmError(
                f"{path}: task {task['task']!r} has unknown keys {unknown} (known: {sorted(keys)})"
            )
        if not isinstance(task["baselines"], dict) or not task["baselines"]:
            raise ArmError(f"{path}: task {task['task']!r}: baselines must map arms to labels")
    return tasks


def glance_rows(task_file: str | Path, reps: int = 2000) -> list[GlanceRow]:
    """Every (task, baseline) row of the task file (paths in it are relative to the current folder)."""
    rows = []
    for task in read_tasks(task_file):
        scores_of = _source(task)[1]
        gsac, what = scores_of(Path("."), task, str(task["gsac"]))
        for arm, label in task["baselines"].items():
            baseline, _ = scores_of(Path("."), task, str(arm))
            if not gsac or not baseline:
                empty = task["gsac"] if not gsac else arm
                raise ArmError(f"task {task['task']!r}: no run of arm {empty!r} found")
            low, high = probability_ci(np.array(gsac), np.array(baseline), reps)
            rows.append(
                GlanceRow(
                    str(task["task"]), str(label), str(arm), what, gsac, baseline,
                    probability_of_improvement(np.array(gsac), np.array(baseline)), low, high,
                )
            )  # fmt: skip
    return rows


def glance_markdown(rows: list[GlanceRow], command: str) -> str:
    lines = [
        f"<!-- {command} -->",
        "| task | against | P(GSAC > it) [95% CI] | GSAC seeds | its seeds | score per run |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.task} | {r.baseline} (`{r.baseline_arm}`) | "
            f"{r.probability:.2f} [{r.ci_low:.2f}, {r.ci_high:.2f}] | "
            f"{len(r.gsac_scores)} | {len(r.baseline_scores)} | {r.score} |"
        )
    return "\n".join(lines) + "\n"


def plot_glance(rows: list[GlanceRow], path: Path) -> None:
    """One row per task: ``P(GSAC > baseline)`` with its interval, one marker per baseline."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(dict.fromkeys(r.task for r in rows))
    baselines = list(dict.fromkeys(r.baseline for r in rows))
    colours = plt.get_cmap("tab10")
    figure, ax = plt.subplots(figsize=(8.5, 0.42 * len(tasks) + 1.9), layout="constrained")
    spread = 0.5 / max(len(baselines), 1)
    for k, baseline in enumerate(baselines):
        offset = (k - (len(baselines) - 1) / 2) * spread
        mine = [r for r in rows if r.baseline == baseline]
        y = [tasks.index(r.task) + offset for r in mine]
        x = [r.probability for r in mine]
        err = [[r.probability - r.ci_low for r in mine], [r.ci_high - r.probability for r in mine]]
        ax.errorbar(x, y, xerr=err, fmt="o", capsize=3, color=colours(k), label=f"GSAC against {baseline}")
    ax.axvline(0.5, color="gray", linestyle="--", linewidth=1)
    ax.set_yticks(range(len(tasks)), tasks)
    ax.invert_yaxis()
    ax.set_xlim(-0.03, 1.03)
    ax.set_xlabel("P(a GSAC run scores above a baseline run); 0.5: level; 95% bootstrap CI over seeds")
    ax.grid(axis="x", alpha=0.3)
    ax.set_title(
        "GSAC's default against SAC on every task measured\n"
        "(right of the dashed line: GSAC's runs score higher)"
    )
    figure.legend(loc="outside lower center", ncol=1, frameon=False, fontsize=9)
    atomic_save(path, lambda tmp: figure.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))
    plt.close(figure)


def at_a_glance(task_file: str | Path, command: str, reps: int = 2000) -> list[GlanceRow]:
    """Write ``gsac_vs_sac.csv``, ``.md`` and ``.png`` beside ``task_file``; return the rows."""
    rows = glance_rows(task_file, reps)
    out_dir = Path(task_file).parent
    table = [
        {
            "task": r.task, "baseline": r.baseline, "baseline_arm": r.baseline_arm, "score": r.score,
            "probability": f"{r.probability:.4f}", "ci_low": f"{r.ci_low:.4f}", "ci_high": f"{r.ci_high:.4f}",
            "gsac_runs": " ".join(f"{v:.4g}" for v in r.gsac_scores),
            "baseline_runs": " ".join(f"{v:.4g}" for v in r.baseline_scores),
        }
        for r in rows
    ]  # fmt: skip
    columns = ["task", "baseline", "baseline_arm", "score", "probability", "ci_low", "ci_high"]
    write_csv(out_dir / f"{OUTPUT_STEM}.csv", table, [*columns, "gsac_runs", "baseline_runs"], command)
    atomic_write_text(out_dir / f"{OUTPUT_STEM}.md", glance_markdown(rows, command))
    plot_glance(rows, out_dir / f"{OUTPUT_STEM}.png")
    return rows
