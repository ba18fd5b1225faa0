"""The summary of the maze study (its last stage): tables and figures of the per-cell evaluations of one
budget, for the arms named in ``arm_names`` (arm -> label, in the tables' order).

``summarize`` writes ``per_cell<tag>.csv`` (one row per run and cell, with the mean arrival step of its
episodes that reached a goal), ``arrival_ratio<tag>.csv`` (per run, the mean over start cells of the arrival
step divided by the scripted controller's time to the goal reached, ``geometry.csv``), ``summary<tag>.csv``
and ``summary<tag>.md`` (per maze and arm, then per arm
over both mazes, with 95% bootstrap CIs over runs, the tests against the reference arms and the contested
cells seed by seed) and one figure per maze
(``<maze><tag>.png``). The contested cells are those where the scripted arrival times of ``geometry.csv``
make a ``gamma = 0.99`` agent prefer the deceptive goal.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from sb3_delayed.compare.bootstrap import bootstrap_mean_ci
from sb3_delayed.compare.storage import atomic_save, atomic_write_text, write_commented_csv
from sb3_delayed.evaluation import PerCellEvaluation, plot_per_cell
from sb3_delayed.experiments.maze_geometry import MAZES, contested_cells
from sb3_delayed.plot_layout import groups, wrapped

#: Per (maze, arm), the seeds and their per-cell evaluations
Runs = dict[tuple[str, str], list[tuple[int, PerCellEvaluation]]]


def run_metrics(grid: PerCellEvaluation, contested: list[tuple[int, int]]) -> dict[str, float]:
    """One run's share of episodes reaching the best goal from the contested cells (absent without
    contested cells), share reaching some goal (all cells), mean return (all cells) and mean arrival step
    (absent for evaluations written before arrival steps were measured)."""
    free = np.isfinite(grid.mean_return)
    reached = grid.goal_share["best"] + grid.goal_share["deceptive"]
    metrics = {}
    if contested:
        metrics["contested_best"] = float(np.mean([grid.goal_share["best"][cell] for cell in contested]))
    metrics["any_goal"] = float(np.mean(reached[free]))
    metrics["return"] = float(np.mean(grid.mean_return[free]))
    # the mean arrival step over the cells some episode reached a goal from (evaluations that measured it)
    if grid.arrival_step is not None and np.any(np.isfinite(grid.arrival_step)):
        metrics["arrival_step"] = float(np.nanmean(grid.arrival_step))
    return metrics


def arrival_text(grid: PerCellEvaluation, row: int, col: int) -> str:
    """The mean arrival step of a cell's episodes that reached a goal; empty where none did or where the
    evaluation did not measure it."""
    if grid.arrival_step is None or not np.isfinite(grid.arrival_step[row, col]):
        return ""
    return f"{grid.arrival_step[row, col]:.1f}"


def mean_ci_text(per_run: dict[str, list[float]]) -> dict[str, str]:
    """``"mean [low, high]"`` (95% bootstrap CI over runs) of each metric's per-run values."""
    metrics = {}
    for name, values in per_run.items():
        if values:
            mean, low, high = bootstrap_mean_ci(np.array(values))
            metrics[name] = f"{mean:.3f} [{low:.3f}, {high:.3f}]"
        else:
            metrics[name] = ""
    return metrics


def metrics_over_runs(runs: list[tuple[PerCellEvaluation, list[tuple[int, int]]]]) -> dict[str, str]:
    """``"mean [low, high]"`` over runs of :func:`run_metrics`, each run with its maze's contested cells."""
    per_run: dict[str, list[float]] = {"contested_best": [], "any_goal": [], "return": [], "arrival_step": []}
    for grid, contested in runs:
        for name, value in run_metrics(grid, contested).items():
            per_run[name].append(value)
    metrics = mean_ci_text(per_run)
    measured = len(per_run["arrival_step"])
    if 0 < measured < len(runs):  # older evaluations did not measure it: say over how many runs it is
        metrics["arrival_step"] += f" ({measured} of {len(runs)} runs)"
    return metrics


def headline_metrics(grids: list[PerCellEvaluation], contested: list[tuple[int, int]]) -> dict[str, str]:
    """Mean over seeds and 95% bootstrap CI over seeds of: the share of episodes reaching the best goal
    from the contested cells, the share reaching some goal (all cells), the mean return (all cells)."""
    return metrics_over_runs([(grid, contested) for grid in grids])


def runs_of_both_mazes(
    runs: Runs, contested: dict[str, list], algo: str
) -> list[tuple[str, PerCellEvaluation, list]] | None:
    """Every run of ``algo`` in both mazes as (label, grid, its maze's contested cells), labels like
    ``U0`` / ``S3``; ``None`` unless ``algo`` has runs in every maze."""
    if not all((maze_name, algo) in runs for maze_name in MAZES):
        return None
    return [
        (f"{maze_name[0]}{seed}", grid, contested.get(maze_name, []))
        for maze_name in MAZES
        for seed, grid in runs[(maze_name, algo)]
    ]


def pooled_rows(runs: Runs, contested: dict[str, list], arms: list[str]) -> list[dict[str, Any]]:
    """Per arm of ``arms`` (in that order), the headline metrics over every run of both mazes (each run
    weighs the same; bootstrap over runs): the average "over the seeds and both mazes" of the study's
    criterion."""
    rows = []
    for algo in arms:
        labelled = runs_of_both_mazes(runs, contested, algo)
        if labelled is None:
            continue
        metrics = metrics_over_runs([(grid, cells) for _, grid, cells in labelled])
        rows.append({"algo": algo, "runs": " ".join(label for label, _, _ in labelled), **metrics})
    return rows


def comparison_rows(
    runs: Runs,
    contested: dict[str, list],
    arms: list[str],
    reference: str,
    n_resamples: int = 100_000,
) -> list[dict[str, Any]]:
    """Per arm of ``arms`` other than ``reference``, over every run of both mazes: the
    per-run share of the contested cells' episodes reaching the best goal, the difference of means
    (reference minus arm) and one-sided p-values that the reference's runs reach it more often (a
    permutation test of that difference and a Mann-Whitney U test), and over the runs both arms have
    (the same maze and seed) the same test paired by run (random sign flips of the paired differences)."""
    from scipy import stats

    def per_run(algo: str) -> dict[str, float] | None:
        labelled = runs_of_both_mazes(runs, contested, algo)
        if labelled is None:
            return None
        return {
            label: run_metrics(grid, cells).get("contested_best", np.nan) for label, grid, cells in labelled
        }

    def mean_difference(a: np.ndarray, b: np.ndarray, axis: int) -> np.ndarray:
        return np.mean(a, axis=axis) - np.mean(b, axis=axis)

    ours = per_run(reference)
    rows: list[dict[str, Any]] = []
    if ours is None or not np.all(np.isfinite(list(ours.values()))):
        return rows
    for algo in arms:
        theirs = per_run(algo) if algo != reference else None
        if theirs is None or not np.all(np.isfinite(list(theirs.values()))):
            continue
        x, y = np.array(list(ours.values())), np.array(list(theirs.values()))
        shared = [label for label in ours if label in theirs]
        x_paired, y_paired = np.array([ours[k] for k in shared]), np.array([theirs[k] for k in shared])
        paired_p = np.nan  # no test without two runs in common
        if len(shared) >= 2:
            paired_p = stats.permutation_test(  # swaps within each pair: exact while 2^pairs <= n_resamples
                (x_paired, y_paired),
                mean_difference,
                permutation_type="samples",
                alternative="greater",
                n_resamples=n_resamples,
                vectorized=True,
                random_state=0,
            ).pvalue
        permutation = stats.permutation_test(
            (x, y),
            mean_difference,
            alternative="greater",
            n_resamples=n_resamples,
            vectorized=True,
            random_state=0,
        )
        mann_whitney = stats.mannwhitneyu(x, y, alternative="greater") if np.ptp(np.r_[x, y]) > 0 else None
        rows.append(
            {
                "algo": algo,
                "reference": reference,
                "runs": f"{len(x)} / {len(y)}",
                "reference_mean": float(x.mean()),
                "mean": float(y.mean()),
                "difference": float(x.mean() - y.mean()),
                "permutation_p": float(permutation.pvalue),
                "mann_whitney_p": float(mann_whitney.pvalue) if mann_whitney is not None else 1.0,
                "paired_runs": len(shared),
                "paired_permutation_p": float(paired_p),
            }
        )
    return rows


def comparison_markdown(rows: list[dict[str, Any]], arm_names: dict[str, str]) -> str:
    """The table of :func:`comparison_rows`, arms by their labels."""
    if not rows:
        return ""
    reference = arm_names[rows[0]["reference"]]
    lines = [
        f"\nAgainst {reference}, both mazes: share of a run's contested-cell episodes that reach the best "
        f"goal, mean over runs; one-sided p-values that {reference} reaches it more often:\n\n",
        f"| arm | runs ({reference} / arm) | {reference} | arm | difference | permutation p "
        "| Mann-Whitney p | paired runs | paired permutation p |\n|---|---|---|---|---|---|---|---|---|\n",
    ]
    for row in rows:
        lines.append(
            f"| {arm_names[row['algo']]} | {row['runs']} | {row['reference_mean']:.3f} | {row['mean']:.3f} "
            f"| {row['difference']:+.3f} | {row['permutation_p']:.2g} | {row['mann_whitney_p']:.2g} "
            f"| {row['paired_runs']} | {_p_text(row['paired_permutation_p'])} |\n"
        )
    return "".join(lines)


def _p_text(p_value: float) -> str:
    return "-" if np.isnan(p_value) else f"{p_value:.2g}"


def _share_text(value: float) -> str:
    return f"{value:.2f}".rstrip("0").rstrip(".")


def contested_cell_markdown(runs: Runs, contested: dict[str, list], arm_names: dict[str, str]) -> str:
    """Per maze, a table of each arm's share of episodes reaching the best goal from every contested
    cell (nearest the best goal first), seed by seed in the order of the seeds column."""
    lines = []
    for maze_name in MAZES:
        cells = contested.get(maze_name, [])
        arms = [algo for algo in arm_names if (maze_name, algo) in runs]
        if not cells or not arms:
            continue
        lines.append(
            f"\n{maze_name}, share of the episodes from each contested cell (row, col) that reach the best "
            "goal, nearest the best goal first:\n\n"
        )
        lines.append("| arm | seeds | " + " | ".join(f"({row}, {col})" for row, col in cells) + " |\n")
        lines.append("|---|---|" + "---|" * len(cells) + "\n")
        for algo in arms:
            seeds = runs[(maze_name, algo)]
            entries = []
            for cell in cells:
                values = [_share_text(float(grid.goal_share["best"][cell])) for _, grid in seeds]
                same = len(values) > 1 and len(set(values)) == 1
                entries.append(f"{values[0]} ({len(values)} seeds)" if same else ", ".join(values))
            seed_text = " ".join(str(seed) for seed, _ in seeds)
            lines.append(f"| {arm_names[algo]} | {seed_text} | " + " | ".join(entries) + " |\n")
    return "".join(lines)


def summary_markdown(
    summary_rows: list[dict[str, Any]],
    pooled: list[dict[str, Any]],
    command: str,
    steps: int | None,
    arm_names: dict[str, str],
    cell_table: str = "",
) -> str:
    """The summary as Markdown tables (per maze and arm, then per arm over both mazes), for the docs."""
    header = (
        "| {first} | arm | {runs} | best goal from the contested cells | some goal (all cells) "
        "| mean 100-step return | mean arrival step |\n|---|---|---|---|---|---|---|\n"
    )
    lines = [f"<!-- {command} -->\n", f"Per maze, {steps or 'any number of'} steps:\n\n"]
    lines.append(header.format(first="maze", runs="seeds"))
    for row in summary_rows:
        lines.append(
            f"| {row['maze']} | {arm_names[row['algo']]} | {row['seeds']} | {row['contested_best']} "
            f"| {row['any_goal']} | {row['return']} | {row.get('arrival_step', '')} |\n"
        )
    if pooled:
        lines.append("\nBoth mazes together (each run weighs the same; U = UMaze, S = SMaze seeds):\n\n")
        lines.append(header.format(first="mazes", runs="runs"))
        for row in pooled:
            lines.append(
                f"| both | {arm_names[row['algo']]} | {row['runs']} | {row['contested_best']} "
                f"| {row['any_goal']} | {row['return']} | {row.get('arrival_step', '')} |\n"
            )
    lines.append(cell_table)
    return "".join(lines)


def arrival_ratio_rows(per_cell_text: str, geometry_path: Path) -> list[dict[str, Any]]:
    """Per run (maze, arm, seed) of a ``per_cell.csv`` text: the mean over its start cells with an arrival
    of the mean arrival step divided by the scripted controller's steps (``geometry.csv``) to the goal most
    of the cell's episodes reached: 1 is as fast as the script, 1.25 a quarter slower; none without
    ``geometry.csv``."""
    if not geometry_path.is_file():
        return []
    geometry_lines = [line for line in geometry_path.read_text().splitlines() if not line.startswith("#")]
    scripted = {
        (row["maze"], int(row["row"]), int(row["col"])): (
            float(row["steps_to_best"]),
            float(row["steps_to_deceptive"]),
        )
        for row in csv.DictReader(geometry_lines)
    }
    ratios: dict[tuple[str, str, str], list[float]] = {}
    for row in csv.DictReader(line for line in per_cell_text.splitlines() if not line.startswith("#")):
        key = (row["maze"], int(row["row"]), int(row["col"]))
        if not row.get("arrival_step") or key not in scripted:
            continue
        to_best, to_deceptive = scripted[key]
        reference = to_best if float(row["best_share"]) >= float(row["deceptive_share"]) else to_deceptive
        ratios.setdefault((row["maze"], row["algo"], row["seed"]), []).append(
            float(row["arrival_step"]) / reference
        )
    return [
        {
            "maze": maze,
            "algo": algo,
            "seed": seed,
            "cells": len(values),
            "arrival_ratio": round(float(np.mean(values)), 4),
        }
        for (maze, algo, seed), values in ratios.items()
    ]


def arrival_ratio_markdown(rows: list[dict[str, Any]], arm_names: dict[str, str]) -> str:
    """Per arm over its runs of both mazes: the mean arrival ratio with its 95% bootstrap CI over runs."""
    if not rows:
        return ""
    lines = [
        "\nArrival against the scripted controller (per run, the mean over its start cells of the arrival "
        "step over the script's steps to the goal reached; `arrival_ratio.csv`):\n\n",
        "| arm | runs | arrival ratio |\n|---|---|---|\n",
    ]
    for algo in arm_names:
        values = [row["arrival_ratio"] for row in rows if row["algo"] == algo]
        if values:
            mean, low, high = bootstrap_mean_ci(np.array(values))
            lines.append(f"| {arm_names[algo]} | {len(values)} | {mean:.2f} [{low:.2f}, {high:.2f}] |\n")
    return "".join(lines)


def summarize(
    out_dir: Path,
    runs: Runs,
    steps: int | None,
    command: str,
    arm_names: dict[str, str],
    reference_arms: tuple[str, ...] = (),
    tag: str = "",
) -> list[dict[str, Any]]:
    """``per_cell<tag>.csv``, ``summary<tag>.csv``, ``summary<tag>.md`` and ``<maze><tag>.png`` of a
    budget's evaluations ``runs`` (per (maze, arm), the seeds and their per-cell evaluations) of the arms
    ``arm_names`` names (arm -> label, in the tables' order), every other arm tested against each of
    ``reference_arms``."""
    arms = list(arm_names)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    contested = contested_cells(out_dir)
    per_cell = io.StringIO()
    per_cell.write(f"# {command}\n")
    cell_writer = csv.writer(per_cell, lineterminator="\n")
    cell_writer.writerow(
        ["maze", "algo", "seed", "row", "col", "mean_return", "best_share", "deceptive_share", "arrival_step"]
    )
    summary_rows = []
    for (maze_name, algo), seeds in sorted(
        runs.items(), key=lambda item: (item[0][0], arms.index(item[0][1]))
    ):
        for seed, grid in seeds:
            for row, col in zip(*np.nonzero(np.isfinite(grid.mean_return)), strict=True):
                cell_writer.writerow(
                    [
                        maze_name,
                        algo,
                        seed,
                        row,
                        col,
                        f"{grid.mean_return[row, col]:.4f}",
                        f"{grid.goal_share['best'][row, col]:.4f}",
                        f"{grid.goal_share['deceptive'][row, col]:.4f}",
                        arrival_text(grid, row, col),
                    ]
                )
        average = PerCellEvaluation.average([grid for _, grid in seeds])
        free = np.isfinite(average.mean_return)
        per_seed_best = [float(np.mean(grid.goal_share["best"][free] > 0.5)) for _, grid in seeds]
        summary_rows.append(
            {
                "maze": maze_name,
                "algo": algo,
                "n_seeds": len(seeds),
                "seeds": " ".join(str(seed) for seed, _ in seeds),
                **headline_metrics([grid for _, grid in seeds], contested.get(maze_name, [])),
                "mean_return": round(float(np.mean(average.mean_return[free])), 4),
                "best_share": round(float(np.mean(average.goal_share["best"][free])), 4),
                "deceptive_share": round(float(np.mean(average.goal_share["deceptive"][free])), 4),
                "ends_nearer_best_share": round(float(np.mean(average.nearer_share["best"][free])), 4)
                if "best" in average.nearer_share
                else "",
                "no_goal_share": round(
                    float(
                        1 - np.mean(average.goal_share["best"][free] + average.goal_share["deceptive"][free])
                    ),
                    4,
                ),
                "cells_mostly_best_per_seed": " ".join(f"{v:.3f}" for v in per_seed_best),
            }
        )
    atomic_write_text(out_dir / f"per_cell{tag}.csv", per_cell.getvalue())
    ratios = arrival_ratio_rows(per_cell.getvalue(), out_dir / "geometry.csv")
    if ratios:
        write_commented_csv(out_dir / f"arrival_ratio{tag}.csv", ratios, ratios[0], command)
    if summary_rows:
        write_commented_csv(out_dir / f"summary{tag}.csv", summary_rows, summary_rows[0], command)
        atomic_write_text(
            out_dir / f"summary{tag}.md",
            summary_markdown(
                summary_rows,
                pooled_rows(runs, contested, arms),
                command,
                steps,
                arm_names,
                "".join(
                    comparison_markdown(comparison_rows(runs, contested, arms, arm), arm_names)
                    for arm in reference_arms
                )
                + contested_cell_markdown(runs, contested, arm_names)
                + arrival_ratio_markdown(ratios, arm_names),
            ),
        )

    for maze_name in MAZES:
        maze_arms = [(algo, runs[(maze_name, algo)]) for algo in arms if (maze_name, algo) in runs]
        if maze_arms:
            figure = _maze_figure(plt, maze_name, maze_arms, arm_names, steps)
            path = out_dir / f"{maze_name}{tag}.png"
            atomic_save(path, lambda tmp, f=figure: f.savefig(tmp, format="png", dpi=110))
            plt.close(figure)
    return summary_rows


#: the figure's three rows per group of arms: (quantity of ``plot_per_cell``, row label, colour map)
_FIGURE_ROWS = (
    ("mean_return", "mean return\nper start cell", "viridis"),
    ("best_share", "share of episodes\nreaching the best goal", "RdYlGn"),
    ("best_nearer_share", "share ending nearer\nthe best goal (reached or not)", "RdYlGn"),
)


def _maze_figure(
    plt: Any,
    maze_name: str,
    maze_arms: list[tuple[str, list[tuple[int, PerCellEvaluation]]]],
    arm_names: dict[str, str],
    steps: int | None,
) -> Any:
    """One maze's figure: per arm (a column, at most six to a row of arms, more in further rows) its mean
    return, share reaching the best goal and share ending nearer the best goal per start cell, averaged
    over its seeds; one colour scale per quantity."""
    arm_rows = groups(maze_arms)
    n_columns = max(len(row) for row in arm_rows)
    quantities = [entry for entry in _FIGURE_ROWS if all(
        entry[0] != "best_nearer_share" or "best" in grid.nearer_share
        for _, seeds in maze_arms for _, grid in seeds
    )]  # fmt: skip
    figure, axes = plt.subplots(
        len(quantities) * len(arm_rows),
        n_columns,
        figsize=(3.3 * n_columns + 1.6, 2.9 * len(quantities) * len(arm_rows) + 1.0),
        squeeze=False,
        layout="constrained",
    )
    # one colour scale for every arm: 0 .. the largest mean return (above 1 when goals pay every step)
    largest = max(float(np.nanmax(grid.mean_return)) for _, seeds in maze_arms for _, grid in seeds)
    scales = {"mean_return": max(1.0, largest)}
    images: dict[str, Any] = {}
    for group, arm_row in enumerate(arm_rows):
        for column in range(n_columns):
            for offset, (quantity, label, cmap) in enumerate(quantities):
                ax = axes[group * len(quantities) + offset, column]
                if column >= len(arm_row):
                    ax.set_axis_off()
                    continue
                algo, seeds = arm_row[column]
                average = PerCellEvaluation.average([grid for _, grid in seeds])
                title = wrapped(f"{arm_names[algo]} ({len(seeds)} seeds)", 34) if offset == 0 else None
                images[quantity] = plot_per_cell(
                    average, ax=ax, quantity=quantity, cmap=cmap, vmax=scales.get(quantity, 1.0), title=title
                )
                if column == 0:
                    ax.set_ylabel(label, fontsize=9)
    for row in range(axes.shape[0]):  # a colour bar beside each row
        figure.colorbar(images[quantities[row % len(quantities)][0]], ax=axes[row, :].tolist(), shrink=0.8)
    figure.suptitle(
        f"{maze_name}: per start cell, the mean over seeds of deterministic evaluation episodes "
        f"after {steps or '?'} training steps (goals outlined: green best, blue deceptive)",
        fontsize=10,
    )
    return figure
