"""``sb3-delayed report --at-a-glance``: P(GSAC > baseline) per task against a hand computation, both score
sources (a compare folder, a maze study's per-cell table), the files written and the errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sb3_delayed.compare.arms import ArmError
from sb3_delayed.compare.glance import at_a_glance, probability_ci, probability_of_improvement, read_tasks
from sb3_delayed.compare.storage import EvalHistory
from sb3_delayed.plot_layout import layout_problems


def test_probability_of_improvement_counts_pairs_and_half_ties():
    # pairs (x, y): 3>1, 3>2, 3=3 (half), 2>1, 2=2 (half), 2<3  -> (1 + 1 + .5 + 1 + .5 + 0) / 6
    assert probability_of_improvement(np.array([3.0, 2.0]), np.array([1.0, 2.0, 3.0])) == pytest.approx(4 / 6)
    assert probability_of_improvement(np.array([5.0]), np.array([1.0, 2.0])) == 1.0
    low, high = probability_ci(np.array([5.0, 6.0]), np.array([1.0, 2.0]), reps=200)
    assert (low, high) == (1.0, 1.0)  # every resample keeps x above y
    low, high = probability_ci(np.array([0.0, 3.0]), np.array([1.0, 2.0]), reps=400)
    assert low == 0.0 and high == 1.0  # resamples of only 0s, or only 3s, exist


def _write_compare(folder: Path) -> None:
    for arm, finals in (("gsac", [10.0, 30.0]), ("sac", [20.0, 20.0, 5.0])):
        for seed, final in enumerate(finals):
            history = EvalHistory([500, 1000], [[0.0, 0.0], [final, final]], [[5, 5], [5, 5]], [1.0, 2.0], [])
            history.save_csv(folder / "runs" / "Pendulum-v1" / arm / f"seed_{seed}" / "evaluations.csv")


def _write_per_cell(path: Path) -> None:
    lines = ["# the command", "maze,algo,seed,row,col,mean_return,best_share,deceptive_share,arrival_step"]
    for algo, seed, shares in (
        ("gsac_w01", 0, (1.0, 0.5)),
        ("gsac_w01", 1, (1.0, 1.0)),
        ("sac", 0, (0.0, 0.5)),
    ):
        for col, share in enumerate(shares):
            lines.append(f"UMaze,{algo},{seed},1,{col},0.5,{share},0.0,")
    lines.append("SMaze,sac,0,1,1,0.5,1.0,0.0,")  # another maze: not read
    path.write_text("\n".join(lines) + "\n")


def test_at_a_glance_reads_both_sources_and_writes_csv_markdown_and_a_readable_figure(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the task file's paths are relative to the current folder
    _write_compare(tmp_path / "pendulum")
    _write_per_cell(tmp_path / "per_cell.csv")
    tasks = tmp_path / "glance" / "tasks.yml"
    tasks.parent.mkdir()
    tasks.write_text(
        '- task: "Pendulum (1k)"\n  results: pendulum\n  env: Pendulum-v1\n  budget: 1000\n'
        "  gsac: gsac\n  baselines: {sac: SAC (gamma 0.99)}\n"
        '- task: "U-maze: best-goal share"\n  per_cell: per_cell.csv\n  maze: UMaze\n  score: best_share\n'
        "  gsac: gsac_w01\n  baselines: {sac: SAC (gamma 0.99)}\n"
    )
    episodes = "arm,seed,steps,episode,success\n" + "".join(
        f"{arm},{seed},100,{k},{float(k < wins)}\n"
        for arm, seed, wins in (("gsac", 0, 2), ("gsac", 1, 3), ("sac", 0, 1))
        for k in range(4)
    )
    (tmp_path / "episodes.csv").write_text(episodes)
    with open(tasks, "a") as handle:
        handle.write('- {task: shared goals, episodes: episodes.csv, gsac: gsac, baselines: {sac: SAC}}\n')
    rows = at_a_glance(tasks, "the command", reps=100)
    pendulum, maze, shared = rows
    assert shared.gsac_scores == [0.5, 0.75] and shared.baseline_scores == [0.25]
    assert shared.probability == 1.0
    assert shared.score == "success, mean over 4 shared episodes"
    assert pendulum.gsac_scores == [10.0, 30.0] and pendulum.baseline_scores == [20.0, 20.0, 5.0]
    # 10 vs (20, 20, 5): 1 win; 30 vs all: 3 wins -> 4 / 6
    assert pendulum.probability == pytest.approx(4 / 6) and pendulum.ci_low <= 4 / 6 <= pendulum.ci_high
    assert maze.gsac_scores == [0.75, 1.0] and maze.baseline_scores == [0.25] and maze.probability == 1.0
    assert maze.score == "best share, mean over start cells" and maze.baseline_arm == "sac"
    names = sorted(path.name for path in tasks.parent.iterdir())
    assert names == ["gsac_vs_sac.csv", "gsac_vs_sac.md", "gsac_vs_sac.png", "tasks.yml"]
    assert (
        "| Pendulum (1k) | SAC (gamma 0.99) (`sac`) | 0.67 [" in (tasks.parent / "gsac_vs_sac.md").read_text()
    )
    assert (tasks.parent / "gsac_vs_sac.csv").read_text().startswith("# the command\ntask,baseline,")


def test_the_glance_figure_reads_alone(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from sb3_delayed.compare import glance

    problems: list[str] = []
    original = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (problems.extend(layout_problems(self)),
                                                                   original(self, *a, **k)))  # fmt: skip
    rows = [
        glance.GlanceRow(
            f"{env} (100k)", label, arm, "mean return", [1.0, 2.0], [1.5], p, max(p - 0.3, 0), 1.0
        )
        for env in ("Hopper-v5", "Walker2d-v5", "U-maze, success ends the episode: return")
        for (label, arm), p in ((("SAC (gamma 0.99)", "sac"), 0.5), (("SAC, longer gamma (0.997)", "g"), 0.8))
    ]
    glance.plot_glance(rows, tmp_path / "glance.png")
    assert not problems, problems


def test_bad_task_files_are_named(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "tasks.yml"
    for text, message in (
        ("[]", "non-empty list"),
        ("- {results: x}", "'task' label"),
        ("- {task: a, results: x, env: E, budget: 1, gsac: g}", "lacks \\['baselines'\\]"),
        ("- {task: a, per_cell: x, maze: M, gsac: g, baselines: {s: S}, colour: red}", "unknown keys"),
        ("- task: a: b", "not valid YAML"),
    ):
        path.write_text(text)
        with pytest.raises(ArmError, match=message):
            read_tasks(path)
    _write_compare(tmp_path / "pendulum")
    path.write_text(
        "- {task: a, results: pendulum, env: Pendulum-v1, budget: 1000, gsac: gsac, baselines: {x: X}}"
    )
    with pytest.raises(ArmError, match="no run of arm 'x'"):
        at_a_glance(path, "cmd", reps=10)
    path.write_text("- {task: a, per_cell: absent.csv, maze: M, gsac: g, baselines: {s: S}}")
    with pytest.raises(ArmError, match="task 'a': no table at .*absent.csv"):
        at_a_glance(path, "cmd", reps=10)
