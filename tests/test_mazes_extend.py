"""benchmarks/mazes.py on compare: the arms as arm specs, the per-cell evaluation once per budget, the
summary of either budget."""

import csv
import itertools
import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import mazes  # noqa: E402
from benchmarks._common import EvalHistory, checkpoint_root, kept_model_path, read_json, run_dir  # noqa: E402
from sb3_delayed import GSAC  # noqa: E402
from sb3_delayed.compare.arms import parse_arm, parse_arms  # noqa: E402
from sb3_delayed.compare.sweep import arm_entries, config_files  # noqa: E402
from sb3_delayed.evaluation import PerCellEvaluation, evaluate_per_cell  # noqa: E402
from sb3_delayed.experiments import maze_summary  # noqa: E402

ARMS = list(mazes.ALGOS)

UMAZE = "sb3_delayed/UMaze-v0"


def read_csv(path: Path) -> list[dict[str, str]]:
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    return list(csv.DictReader(lines))


# ----------------------------------------------------------------------------------------------
# Arms
# ----------------------------------------------------------------------------------------------
def test_every_arm_is_a_compare_arm_spec_that_reads_back_as_the_arm():
    for arm, (algo, overrides) in mazes.ARMS.items():
        parsed = parse_arm(mazes.arm_spec(arm))
        assert (parsed.name, parsed.algo, parsed.overrides) == (arm, algo, overrides), arm
    assert mazes.arm_spec("sac") == "sac@sac"
    assert mazes.arm_spec("gsac_w01") == "gsac:entropy_scale=mass,delay_weights=[1.0,0.1]@gsac_w01"
    assert "replay_buffer_kwargs={handle_timeout_termination: false}" in mazes.arm_spec("gsac_episode_tl")
    # compare's entries of every arm from the shipped files: SAC and GSAC agree beyond GSAC's own keys
    files = config_files({"sac", "gsac"}, mazes.REPO_ROOT / "zoo_hyperparams", None)
    arms = parse_arms([mazes.arm_spec(arm) for arm in mazes.ARMS])
    entries, notes = arm_entries(arms, UMAZE, files, {"goal_payment": "once"})
    assert "SAC and GSAC read the same entry apart from GSAC's own keys" in notes[0]
    assert entries["sac_g995"]["gamma"] == 0.995 and "delay" not in entries["sac_g995"]
    assert entries["gsac_episode_tl"]["replay_buffer_kwargs"] == {"handle_timeout_termination": False}
    assert entries["gsac"]["entropy_scale"] == "step" and entries["gsac"]["env_kwargs"] == {
        "goal_payment": "once"
    }


def test_an_arm_whose_spec_would_read_back_otherwise_is_refused(monkeypatch):
    monkeypatch.setitem(mazes.ARMS, "bad", ("sac", {"learning_rate": "1e-3"}))  # a string read back as 0.001
    with pytest.raises(ValueError, match="reads back as"):
        mazes.arm_spec("bad")
    monkeypatch.setitem(mazes.ARMS, "bad", ("sac", {"policy_kwargs": {"net_arch": [8, 8]}}))
    assert parse_arm(mazes.arm_spec("bad")).overrides == {"policy_kwargs": {"net_arch": [8, 8]}}


# ----------------------------------------------------------------------------------------------
# Training through compare, the per-cell evaluation of each budget, the summaries
# ----------------------------------------------------------------------------------------------
def test_each_budget_is_evaluated_once_and_summarised(tmp_path):
    arguments = ["--seeds", "0", "--episodes-per-cell", "1", "--out", str(tmp_path), "--mazes", "UMaze"]
    arguments += ["--algos", "gsac_mass", "--goal-payment", "every_step", "--checkpoint-every", "120"]
    mazes.main(arguments + ["--steps", "240"])
    folder, models = (
        run_dir(tmp_path, UMAZE, "gsac_mass", 0),
        checkpoint_root(tmp_path, UMAZE, "gsac_mass", 0),
    )
    record = json.loads((folder / "cells_240.json").read_text())
    assert record["maze"] == "UMaze" and record["arm"] == "gsac_mass" and record["steps"] == 240
    assert record["episodes_per_cell"] == 1 and record["env_kwargs"] == {"goal_payment": "every_step"}
    # compare's run, with each checkpoint's model kept (and the newest checkpoint's buffer only)
    assert EvalHistory.load_csv(folder / "evaluations.csv").timesteps == [120, 240]
    assert sorted(p.name for p in models.iterdir() if p.name != "zoo") == [
        "ckpt_0000000240", "model_0000000120.zip", "model_0000000240.zip"
    ]  # fmt: skip
    stamp = (folder / "cells_240.npz").stat().st_mtime_ns
    mazes.main(arguments + ["--steps", "240"])  # done: neither trained nor evaluated again
    assert (folder / "cells_240.npz").stat().st_mtime_ns == stamp

    mazes.main(arguments + ["--steps", "360"])  # compare extends the run; the 240 evaluation stays
    assert read_json(folder / "run.json")["timesteps"] == 360
    assert EvalHistory.load_csv(folder / "evaluations.csv").timesteps == [120, 240, 360]
    assert (folder / "cells_240.npz").stat().st_mtime_ns == stamp and (folder / "cells_360.npz").is_file()
    for steps, tag in (("240", "_240"), ("360", "")):
        mazes.main(arguments + ["--summary-only", "--steps", steps, "--summary-tag", tag])
        summary = read_csv(tmp_path / f"summary{tag}.csv")
        assert [(row["algo"], row["seeds"]) for row in summary] == [("gsac_mass", "0")], steps
        table = (tmp_path / f"summary{tag}.md").read_text().splitlines()
        row = summary[0]
        metrics = f"{row['contested_best']} | {row['any_goal']} | {row['return']} | {row['arrival_step']}"
        assert (
            f"| UMaze | GSAC (D=1, mass) | 0 | {metrics} |" in table and f"Per maze, {steps} steps:" in table
        )
        grid = PerCellEvaluation.load(str(folder / f"cells_{steps}.npz"))
        cells = read_csv(tmp_path / f"per_cell{tag}.csv")
        assert len(cells) == np.isfinite(grid.mean_return).sum()
        arrived = [row["arrival_step"] != "" for row in cells]
        assert arrived == [np.isfinite(grid.arrival_step[int(row["row"]), int(row["col"])]) for row in cells]
    assert (tmp_path / "UMaze_240.png").is_file() and (tmp_path / "UMaze.png").is_file()
    assert mazes.finished_runs(tmp_path, None)[("UMaze", "gsac_mass")][0][0] == 0  # the newest budget

    # a budget below the run's steps is evaluated from the model kept at that checkpoint
    (folder / "cells_240.npz").unlink()
    mazes.main(arguments + ["--steps", "240"])
    again = PerCellEvaluation.load(str(folder / "cells_240.npz"))
    model = GSAC.load(kept_model_path(tmp_path, UMAZE, "gsac_mass", 0, 240))
    assert model.num_timesteps == 240
    expected = evaluate_per_cell(model, UMAZE, 1, seed=1000, env_kwargs={"goal_payment": "every_step"})
    np.testing.assert_array_equal(again.mean_return, expected.mean_return)
    assert mazes.evaluate_run(tmp_path, "UMaze", "gsac_mass", 0, 480, 1, {}) is None  # not reached
    stamp = (folder / "cells_360.npz").stat().st_mtime_ns
    mazes.main(arguments + ["--steps", "360", "--reevaluate"])
    assert (folder / "cells_360.npz").stat().st_mtime_ns != stamp
    with pytest.raises(SystemExit):  # the evaluations and checkpoints must fall on the budget
        mazes.main(arguments + ["--steps", "300"])


def test_pooled_rows_and_the_contested_cell_table():
    maze_map = np.ones((3, 5))
    maze_map[1, 1:4] = 0
    share = {"best": np.full((3, 5), np.nan), "deceptive": np.full((3, 5), np.nan)}
    share["best"][1, 1:4] = [0.2, 0.6, 1.0]
    share["deceptive"][1, 1:4] = 1 - share["best"][1, 1:4]
    grid = PerCellEvaluation("x", maze_map, {"best": (1, 3), "deceptive": (1, 1)}, share["best"], share, 1)
    runs = {("UMaze", "gsac_mass"): [(0, grid)], ("SMaze", "gsac_mass"): [(3, grid), (4, grid)]}
    contested = {"UMaze": [(1, 1)], "SMaze": [(1, 2), (1, 3)]}
    [pooled] = maze_summary.pooled_rows(runs, contested, ARMS)
    assert pooled["algo"] == "gsac_mass" and pooled["runs"] == "S3 S4 U0"
    assert pooled["contested_best"].startswith(f"{np.mean([0.2, 0.8, 0.8]):.3f} [")
    table = maze_summary.contested_cell_markdown(runs, contested, mazes.ALGO_NAMES).splitlines()
    assert "| GSAC (D=1, mass) | 0 | 0.2 |" in table
    assert "| GSAC (D=1, mass) | 3 4 | 0.6 (2 seeds) | 1 (2 seeds) |" in table
    assert "| arm | seeds | (1, 2) | (1, 3) |" in table


def test_the_per_cell_arrival_step_is_written_where_an_episode_arrived():
    maze_map = np.ones((3, 4))
    maze_map[1, 1:3] = 0
    share = {"best": np.full((3, 4), np.nan), "deceptive": np.full((3, 4), np.nan)}
    share["best"][1, 1:3], share["deceptive"][1, 1:3] = [0.5, 0.0], [0.0, 0.0]
    arrival = np.full((3, 4), np.nan)
    arrival[1, 1] = 12.34
    grid = PerCellEvaluation("x", maze_map, {"best": (1, 1), "deceptive": (1, 2)}, share["best"], share, 1)
    assert maze_summary.arrival_text(grid, 1, 1) == ""  # written before arrival steps were measured
    grid.arrival_step = arrival
    assert [maze_summary.arrival_text(grid, 1, col) for col in (1, 2)] == ["12.3", ""]


def test_comparison_with_the_defaults_matches_scipy():
    from scipy import stats

    def grid(shares: list[float]) -> PerCellEvaluation:
        best = np.array([shares], dtype=float)
        return PerCellEvaluation(
            env_id="x", maze_map=np.zeros((1, len(shares))), goal_cells={"best": (0, 0), "deceptive": (0, 1)},
            mean_return=np.ones_like(best), goal_share={"best": best, "deceptive": 1 - best},
            episodes_per_cell=1,
        )  # fmt: skip

    cells = {maze: [(0, 0), (0, 1)] for maze in mazes.MAZES}
    ours = {maze: [(s, grid([1.0, 1.0])) for s in range(3)] for maze in mazes.MAZES}
    mixed = [(0, grid([1.0, 0.0])), (1, grid([1.0, 1.0])), (2, grid([0.5, 0.0]))]
    theirs = {maze: mixed for maze in mazes.MAZES}
    runs = {(maze, "gsac_mass"): ours[maze] for maze in mazes.MAZES}
    runs.update({(maze, "sac_g997"): theirs[maze] for maze in mazes.MAZES})
    runs[("UMaze", "sac")] = theirs["UMaze"]  # one maze only: no pooled comparison
    (row,) = maze_summary.comparison_rows(runs, cells, ARMS, "gsac_mass", n_resamples=2000)
    x, y = np.ones(6), np.array([0.5, 1.0, 0.25] * 2)
    assert row["algo"] == "sac_g997" and row["runs"] == "6 / 6"
    assert row["difference"] == pytest.approx(x.mean() - y.mean())
    assert row["mann_whitney_p"] == pytest.approx(stats.mannwhitneyu(x, y, alternative="greater").pvalue)
    assert 0 < row["permutation_p"] < 0.1
    # paired by run: of the 2^6 sign patterns of d = x - y (two zeros), 4 reach the observed mean
    d = x - y
    flips = np.array(list(itertools.product([1, -1], repeat=6)))
    assert row["paired_runs"] == 6
    assert row["paired_permutation_p"] == pytest.approx(np.mean((flips * d).mean(1) >= d.mean() - 1e-12))
    assert row["paired_permutation_p"] == pytest.approx(4 / 64)
    table = maze_summary.comparison_markdown([row], mazes.ALGO_NAMES).splitlines()
    assert any(line.startswith("| SAC (gamma 0.997) | 6 / 6 | 1.000 | 0.583 | +0.417 |") for line in table)
    assert any(line.endswith("| 6 | 0.062 |") for line in table)
    fewer = {**runs, ("SMaze", "sac_g997"): mixed[:2]}  # pairs only the runs both arms have
    (row_fewer,) = maze_summary.comparison_rows(fewer, cells, ARMS, "gsac_mass", n_resamples=2000)
    assert row_fewer["runs"] == "6 / 5" and row_fewer["paired_runs"] == 5
    disjoint = {**runs, **{(maze, "sac_g997"): [(9, grid([1.0, 0.0]))] for maze in mazes.MAZES}}
    (row_disjoint,) = maze_summary.comparison_rows(disjoint, cells, ARMS, "gsac_mass", n_resamples=2000)
    assert row_disjoint["paired_runs"] == 0 and np.isnan(row_disjoint["paired_permutation_p"])
    last_line = maze_summary.comparison_markdown([row_disjoint], mazes.ALGO_NAMES).splitlines()[-1]
    assert last_line.endswith("| 0 | - |")
    without_reference = {k: v for k, v in runs.items() if k[1] != "gsac_mass"}
    assert maze_summary.comparison_rows(without_reference, cells, ARMS, "gsac_mass") == []
    # against the other reference arm: the same test from its side
    runs.update({(maze, "gsac_w01"): ours[maze] for maze in mazes.MAZES})
    rows = maze_summary.comparison_rows(runs, cells, ARMS, "gsac_w01", n_resamples=2000)
    assert [r["algo"] for r in rows] == ["sac_g997", "gsac_mass"] and rows[1]["difference"] == 0.0
    assert rows[0]["mann_whitney_p"] == pytest.approx(row["mann_whitney_p"])
