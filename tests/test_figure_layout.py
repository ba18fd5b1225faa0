"""Every figure function of the package, drawn on small synthetic data, reads on its own: no two of its text
boxes overlap (titles, axis and tick labels, legends, annotations) and no row holds more than
``MAX_PANELS_PER_ROW`` panels (``sb3_delayed.plot_layout``). Each test names the overlapping boxes.

Each figure is checked when it is saved (``Figure.savefig`` is wrapped), so the functions run as they do
for the committed figures. No training: the data are made up, or exact solves of a few milliseconds.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from sb3_delayed.plot_layout import (  # noqa: E402
    MAX_PANELS_PER_ROW,
    groups,
    layout_problems,
    overlapping_texts,
    panels_per_row,
    wrapped,
)


@pytest.fixture()
def saved(monkeypatch) -> dict[str, list[str]]:
    """File name -> layout problems of every figure saved during the test (temporary names of
    ``atomic_save`` read back to the file's own)."""
    found: dict[str, list[str]] = {}
    original = Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        name = re.sub(r"^\.(.+?)\.[^.]+\.tmp$", r"\1", Path(str(fname)).name)
        found[name] = layout_problems(self)
        return original(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    return found


def assert_readable(saved: dict[str, list[str]], expected: set[str]) -> None:
    assert expected <= set(saved), f"figures not drawn: {sorted(expected - set(saved))}"
    problems = [f"{name}: {problem}" for name in sorted(saved) for problem in saved[name]]
    assert not problems, "\n".join(problems)


# ----------------------------------------------------------------------------------------------
# The checks themselves
# ----------------------------------------------------------------------------------------------
def test_overlapping_texts_names_both_boxes():
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(4, 2))
    left.set_title("a long title that runs into its neighbour")
    right.set_title("the neighbour's title")
    left.text(0.5, 0.5, "here")
    left.text(0.52, 0.5, "there")
    pairs = overlapping_texts(fig)
    assert ("annotation of panel 1 'here'", "annotation of panel 1 'there'") in pairs
    assert any("title of panel 1" in a and "title of panel 2" in b for a, b in pairs)
    plt.close(fig)


def test_a_readable_figure_has_no_problem():
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(8, 3), layout="constrained")
    for ax in axes:
        ax.plot([0, 1], [0, 1], label="a line")
        ax.set(title="title", xlabel="steps", ylabel="return")
        ax.legend(loc="lower right")
    assert layout_problems(fig) == []
    plt.close(fig)


def test_panels_per_row_and_groups():
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 7, figsize=(14, 4))
    image = axes[0, 0].imshow(np.zeros((2, 2)))
    fig.colorbar(image, ax=axes[0, 0])  # a colour bar is no panel
    assert panels_per_row(fig) == 7
    assert layout_problems(fig)[-1] == f"7 panels in a row (at most {MAX_PANELS_PER_ROW})"
    plt.close(fig)
    assert groups(list(range(14))) == [list(range(5)), list(range(5, 10)), list(range(10, 14))]
    assert groups([1, 2, 3]) == [[1, 2, 3]] and groups([]) == []
    assert wrapped("one two three four", 9) == "one two\nthree\nfour"


# ----------------------------------------------------------------------------------------------
# The comparison report (sb3_delayed.compare.figures)
# ----------------------------------------------------------------------------------------------
MUJOCO = ("Ant-v5", "HalfCheetah-v5", "Hopper-v5", "Humanoid-v5", "Walker2d-v5")
REPORT_ARMS = ("sac", "sac_g995", "gsac_d1", "gsac_d1_w01")


def _compare_folder(folder: Path) -> None:
    from sb3_delayed.compare.storage import EvalHistory

    rng = np.random.default_rng(0)
    steps = [25_000, 50_000, 75_000, 100_000]
    for env_id in (*MUJOCO, "PointMaze_Medium-v3"):
        for shift, arm in enumerate(REPORT_ARMS):
            for seed in range(3):
                returns = [list(rng.normal(1000 * shift + t / 100, 200, size=3)) for t in steps]
                lengths = [[1000, 1000, 400]] * len(steps)
                successes = [list(rng.integers(0, 2, size=3).astype(float)) for _ in steps]
                history = EvalHistory(
                    list(steps), returns, lengths, [t / 100 for t in steps],
                    successes if env_id.startswith("PointMaze") else [],
                )  # fmt: skip
                history.save_csv(folder / "runs" / env_id / arm / f"seed_{seed}" / "evaluations.csv")


def test_the_comparison_report(saved, tmp_path: Path):
    pytest.importorskip("rliable")
    from sb3_delayed.compare import report

    _compare_folder(tmp_path / "results")
    report.make_report(tmp_path / "results", budgets=[50_000, 100_000], reps=50, out_dir=tmp_path / "out")
    expected = {"curves.png", "success.png", "aggregate.png", "profiles.png", "sample_efficiency.png"}
    assert_readable(saved, expected)


def test_the_report_names_arms_by_their_labels(tmp_path: Path, monkeypatch):
    pytest.importorskip("rliable")
    from sb3_delayed.compare import report

    legends: dict[str, list[str]] = {}
    original = Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        name = re.sub(r"^\.(.+?)\.[^.]+\.tmp$", r"\1", Path(str(fname)).name)
        found = [text.get_text() for legend in [*self.legends, *(ax.get_legend() for ax in self.axes)]
                 if legend is not None for text in legend.get_texts()]  # fmt: skip
        legends[name] = found
        return original(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    _compare_folder(tmp_path / "results")
    labels = {"sac_g995": "SAC (gamma 0.995)", "gsac_d1_w01": "GSAC default"}
    out = tmp_path / "out"
    report.make_report(tmp_path / "results", budgets=[100_000], reps=20, out_dir=out, labels=labels)
    for name in ("curves.png", "aggregate.png", "profiles.png", "sample_efficiency.png"):
        texts = " | ".join(legends[name])
        assert "SAC (gamma 0.995) (3 seeds" in texts and "GSAC default (3 seeds" in texts, (name, texts)
        assert "sac_g995" not in texts and "gsac_d1_w01" not in texts and "gsac_d1 (3 seeds" in texts


# ----------------------------------------------------------------------------------------------
# rl-zoo log folders: sb3-delayed plot and the demo
# ----------------------------------------------------------------------------------------------
def _zoo_run(folder: Path, seed: int) -> None:
    folder.mkdir(parents=True)
    timesteps = np.arange(1000, 6001, 1000)
    results = -1500 + 200 * np.arange(len(timesteps))[:, None] + seed * np.ones((1, 3))
    np.savez(folder / "evaluations.npz", timesteps=timesteps, results=results, ep_lengths=results * 0 + 200)
    lines = ["#" + json.dumps({"t_start": 0.0, "env_id": "Pendulum-v1"}), "r,l,t"]
    lines += [f"{-1500 + 40 * k + seed},200,{k + 1.0}" for k in range(30)]
    (folder / "0.monitor.csv").write_text("\n".join(lines) + "\n")


def test_sb3_delayed_plot(saved, tmp_path: Path):
    from sb3_delayed.zoo.plotting import plot_learning_curves

    for algo in ("gsac", "sac"):
        for seed in range(2):
            _zoo_run(tmp_path / "logs" / algo / f"Pendulum-v1_{seed + 1}", seed)
    plot_learning_curves(tmp_path / "logs", output=tmp_path / "curves.png")
    assert_readable(saved, {"curves.png"})


def test_the_demo_figures(saved, tmp_path: Path):
    from sb3_delayed.zoo.demo import CorridorResult, plot_corridor, plot_pendulum

    for label in ("gsac", "sac"):
        _zoo_run(tmp_path / label, 0)
    plot_pendulum(
        {"GSAC (D=1)": tmp_path / "gsac", "SAC": tmp_path / "sac"}, tmp_path / "pendulum.png", "title"
    )
    n_states = 200
    results = [
        CorridorResult(delay, np.ones(n_states, int), np.arange(n_states) > cut, 0.5, True, 3)
        for delay, cut in ((0, 98), (5, 0))
    ]
    corridor = SimpleNamespace(n_states=n_states, penalty_cells=(95, 105))
    plot_corridor(results, corridor, 0.999, tmp_path / "corridor.png")
    assert_readable(saved, {"pendulum.png", "corridor.png"})


def test_the_maze_demo(saved, tmp_path: Path):
    from sb3_delayed.zoo.maze_demo import run_maze_demo

    run_maze_demo("umaze", tmp_path)
    assert_readable(saved, {"goals_umaze.png"})


# ----------------------------------------------------------------------------------------------
# The continuous mazes: per-cell figures (sb3_delayed.experiments.maze_summary, maze_geometry)
# ----------------------------------------------------------------------------------------------
def _grid(maze_name: str, rng: np.random.Generator):
    from sb3_delayed.envs import point_maze
    from sb3_delayed.evaluation import PerCellEvaluation

    pm = point_maze
    layout = {"UMaze": (pm.U_MAZE, pm.U_MAZE_BEST_GOAL, pm.U_MAZE_DECEPTIVE_GOAL),
              "SMaze": (pm.S_MAZE, pm.S_MAZE_BEST_GOAL, pm.S_MAZE_DECEPTIVE_GOAL)}  # fmt: skip
    maze_map, best, deceptive = layout[maze_name]
    maze_map = np.array(maze_map)
    free = maze_map == 0

    def grid(values):
        return np.where(free, values, np.nan)

    best_share = grid(rng.uniform(0, 1, maze_map.shape))
    return PerCellEvaluation(
        f"sb3_delayed/{maze_name}-v0", maze_map, {"best": best, "deceptive": deceptive},
        grid(rng.uniform(0, 100, maze_map.shape)),
        {"best": best_share, "deceptive": 1 - best_share}, 10,
        nearer_share={"best": best_share, "deceptive": 1 - best_share},
        arrival_step=grid(rng.uniform(1, 90, maze_map.shape)),
    )  # fmt: skip


def test_the_maze_summary_with_many_arms(saved, tmp_path: Path):
    from benchmarks.mazes import ALGO_NAMES
    from sb3_delayed.experiments.maze_summary import summarize

    rng = np.random.default_rng(0)
    arms = dict(list(ALGO_NAMES.items())[:12])  # twelve arms, the longest names among them
    runs = {(maze, arm): [(seed, _grid(maze, rng)) for seed in range(2)] for maze in ("UMaze", "SMaze")
            for arm in arms}  # fmt: skip
    summarize(tmp_path, runs, 100_000, "command", arms)
    assert_readable(saved, {"UMaze.png", "SMaze.png"})


def test_the_maze_geometry_and_renders(saved, tmp_path: Path, monkeypatch):
    from sb3_delayed.experiments import maze_geometry

    rows = []
    for maze_name in maze_geometry.MAZES:
        grid = _grid(maze_name, np.random.default_rng(1))
        for row, col in zip(*np.nonzero(np.isfinite(grid.mean_return)), strict=True):
            prefers = "best" if (row + col) % 2 else "deceptive"
            rows.append(
                dict(maze=maze_name, row=int(row), col=int(col), sac_prefers=prefers, gsac_prefers="best")
            )
    maze_geometry.plot_geometry(rows, tmp_path)

    class Env:  # a maze's top view without MuJoCo's renderer
        unwrapped = SimpleNamespace(start_cells=lambda: [(1, 1), (1, 2)])

        def reset(self, **kwargs):
            return None, {}

        def render(self):
            return np.zeros((120, 100, 3), dtype=np.uint8)

        def close(self):
            pass

    monkeypatch.setattr(maze_geometry.gym, "make", lambda *args, **kwargs: Env())
    maze_geometry.plot_renders(tmp_path)
    assert_readable(saved, {"geometry.png", "render.png"})


def test_one_per_cell_grid(saved, tmp_path: Path):
    import matplotlib.pyplot as plt

    from sb3_delayed.evaluation import plot_per_cell

    plot_per_cell(_grid("SMaze", np.random.default_rng(2)), quantity="best_share", title="S-maze, best goal")
    plt.gcf().savefig(tmp_path / "cells.png")
    plt.close("all")
    assert_readable(saved, {"cells.png"})


def test_the_pointmaze_reach(saved, tmp_path: Path):
    from sb3_delayed.experiments.pointmaze_reach import plot

    summary = [
        dict(arm=arm, distance=d, seeds=3, success=s, success_low=s - 0.1, success_high=min(s + 0.1, 1.0))
        for arm, shift in (("sac", 0.0), ("gsac", 0.05), ("sac_matched", 0.02))
        for d, s in ((d, max(0.0, 1.0 - d / 11 + shift)) for d in range(1, 12))
    ]
    plot(summary, "PointMaze_Medium-v3", 100, tmp_path / "reach.png")
    assert_readable(saved, {"reach.png"})


# ----------------------------------------------------------------------------------------------
# The tabular experiments (paper Figures 2-6)
# ----------------------------------------------------------------------------------------------
TABULAR_MAZES = ("umaze", "tmaze", "randommaze")


def test_the_stationary_policies(saved, tmp_path: Path):
    from sb3_delayed.experiments.stationary import plot_stationary

    rows = [
        dict(maze=maze, delay=d, init=init, average_reward=0.9 + d / 200, weighted_return=0.8 + d / 100,
             converged=not (init == "random" and d == 3 and run == 0))
        for maze in TABULAR_MAZES for d in range(11)
        for init, run in (("random", 0), ("random", 1), ("geometric", 0))
    ]  # fmt: skip
    plot_stationary(rows, tmp_path / "stationary.png")
    assert_readable(saved, {"stationary.png"})


def test_h_close_control(saved, tmp_path: Path):
    from sb3_delayed.experiments.h_close import plot_h_close

    rows = [
        dict(maze=maze, delay=d, tail=tail, horizon=h, average_reward=0.93 + min(h, 30) / 500,
             weighted_return=0.94 + min(h, 30) / 500)
        for maze in TABULAR_MAZES for d in (5, 10, 15) for tail in ("exact", "scaled")
        for h in range(0, 121, 8)
    ]  # fmt: skip
    references = [
        dict(maze=maze, delay=5, average_reward=0.99, weighted_return=0.999) for maze in TABULAR_MAZES
    ]
    plot_h_close(rows, references, tmp_path / "h_close.png")
    assert_readable(saved, {"h_close.png"})


def test_the_blackwell_corridor(saved, tmp_path: Path):
    from sb3_delayed.experiments.blackwell import plot_blackwell

    rows = [
        dict(delay=d, gamma=1 - 10.0**-k, run=run, success=1.0 if k > 3 else 0.5 + d / 100,
             converged=run or k != 2)
        for d in range(15) for k in range(1, 15) for run in range(2)
    ]  # fmt: skip
    plot_blackwell(rows, tmp_path / "blackwell.png", 2000)
    assert_readable(saved, {"blackwell.png"})


def test_the_phi_coefficients(saved, tmp_path: Path):
    from sb3_delayed.experiments import phi_coefficients

    phi_coefficients.main(["--out", str(tmp_path), "--max-delay", "9", "--horizon", "400"])
    assert_readable(saved, {"phi_coefficients.png"})


def test_the_value_maps_and_the_mazes(saved, tmp_path: Path):
    from sb3_delayed.experiments import value_maps

    value_maps.plot_mazes(tmp_path / "mazes.png")
    value_maps.main(["--out", str(tmp_path), "--delay", "2"])
    assert_readable(saved, {"mazes.png", "value_maps.png"})
