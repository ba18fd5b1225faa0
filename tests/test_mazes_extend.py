"""The maze benchmark extends a finished run to a larger budget from its saved model and replay buffer."""

import csv
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.save_util import load_from_pkl

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import mazes  # noqa: E402


def read_csv(path: Path) -> list[dict[str, str]]:
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    return list(csv.DictReader(lines))


def test_a_larger_budget_extends_the_run_and_keeps_the_smaller_budgets_evaluation(tmp_path):
    arguments = ["--seeds", "0", "--episodes-per-cell", "1", "--out", str(tmp_path), "--mazes", "UMaze"]
    arguments += ["--algos", "gsac_mass", "--goal-payment", "every_step", "--checkpoint-every", "120"]
    mazes.main(arguments + ["--steps", "240"])
    run_dir = tmp_path / "runs" / "UMaze" / "gsac_mass" / "seed_0"
    model_dir = tmp_path / "models" / "UMaze" / "gsac_mass" / "seed_0"
    before = {name: (run_dir / name).read_bytes() for name in ("grid.npz", "run.json")}
    earlier = json.loads(before["run.json"])
    assert earlier["steps"] == 240 and "extended_from" not in earlier
    buffer_240 = load_from_pkl(model_dir / "replay_buffer.pkl")
    assert buffer_240.pos == 240 and buffer_240.dones[239, 0] == 0  # 100-step episodes: 239 is mid-episode
    # training.csv logs every 1000 steps: rows stand in for the earlier ones (one beyond 240, dropped)
    (run_dir / "training.csv").write_text(
        "timestep,ent_coef,train_return\n120,0.5,0.25\n240,0.4,0.5\n300,0.3,0.75\n"
    )
    shutil.copy(model_dir / "replay_buffer.pkl", tmp_path / "buffer_240.pkl")

    mazes.main(arguments + ["--steps", "360"])
    status = json.loads((run_dir / "run.json").read_text())
    assert status["steps"] == 360 and status["extended_from"] == 240
    assert status["train_wall_s"] >= earlier["train_wall_s"]
    trained = json.loads((model_dir / "trained.json").read_text())
    assert trained["steps"] == 360 and trained["extended_from"] == 240
    assert trained["train_wall_s"] == status["train_wall_s"]
    # the smaller budget's evaluation, kept as it was
    assert {p.name for p in (run_dir / "budget_240").iterdir()} == {"grid.npz", "run.json"}
    assert all((run_dir / "budget_240" / name).read_bytes() == data for name, data in before.items())
    # the model went on from step 240 (checkpoints every 120 steps on the run's step count)
    model = mazes.arm_class("gsac_mass").load(tmp_path / "models" / "UMaze" / "gsac_mass" / "seed_0.zip")
    assert model.num_timesteps == 360
    assert {p.name for p in model_dir.glob("step_*.zip")} == {"step_120.zip", "step_240.zip", "step_360.zip"}
    # the buffer holds the 240 earlier transitions, the cut episode ended as a truncation, then 120 more
    buffer = load_from_pkl(model_dir / "replay_buffer.pkl")
    assert buffer.pos == 360 and not buffer.full
    assert buffer.dones[239, 0] == 1 and buffer.timeouts[239, 0] == 1
    for name in ("observations", "next_observations", "actions", "rewards"):
        assert np.array_equal(getattr(buffer, name)[:240], getattr(buffer_240, name)[:240]), name
    assert np.array_equal(buffer.dones[:239], buffer_240.dones[:239])
    assert np.array_equal(buffer.timeouts[:239], buffer_240.timeouts[:239])
    # the earlier training rows are kept (none is logged between 240 and 360)
    rows = read_csv(run_dir / "training.csv")
    assert [row["timestep"] for row in rows] == ["120", "240"]

    # either budget is summarised; the smaller from budget_240/
    for steps in ("240", "360"):
        mazes.main(arguments + ["--summary-only", "--steps", steps])
        summary = read_csv(tmp_path / "summary.csv")
        assert [(row["algo"], row["seeds"]) for row in summary] == [("gsac_mass", "0")], steps
        table = (tmp_path / "summary.md").read_text().splitlines()
        row = summary[0]
        metrics = f"{row['contested_best']} | {row['any_goal']} | {row['return']} | {row['arrival_step']}"
        expected = f"| UMaze | GSAC (D=1, mass) | 0 | {metrics} |"
        assert expected in table and f"Per maze, {steps} steps:" in table
        assert not any(line.startswith("| both") for line in table)  # one maze only: no pooled row
    # --steps 360: one row per cell of the extended run's grid, not also of its budget_240 copy
    grid = mazes.PerCellEvaluation.load(str(run_dir / "grid.npz"))
    assert len(read_csv(tmp_path / "per_cell.csv")) == np.isfinite(grid.mean_return).sum()
    assert mazes.finished_runs(tmp_path, None)[("UMaze", "gsac_mass")][0][0] == 0
    # pooled over both mazes: each run weighs the same, each maze with its own contested cells
    runs = {("UMaze", "gsac_mass"): [(0, grid)], ("SMaze", "gsac_mass"): [(3, grid), (4, grid)]}
    best = grid.goal_share["best"]
    free_cells = list(zip(*np.nonzero(np.isfinite(grid.mean_return)), strict=True))
    contested = {"UMaze": free_cells[:1], "SMaze": free_cells[1:3]}
    [pooled] = mazes.pooled_rows(runs, contested)
    expected = np.mean([best[free_cells[0]], *[np.mean([best[c] for c in free_cells[1:3]])] * 2])
    assert pooled["algo"] == "gsac_mass" and pooled["runs"] == "S3 S4 U0"
    assert pooled["contested_best"].startswith(f"{expected:.3f} [")
    # per contested cell, seed by seed (equal seeds folded)
    cells_table = mazes.contested_cell_markdown(runs, contested).splitlines()
    share = lambda cell: f"{best[cell]:.2f}".rstrip("0").rstrip(".")  # noqa: E731
    (u_cell,), s_cells = contested["UMaze"], contested["SMaze"]
    assert f"| GSAC (D=1, mass) | 0 | {share(u_cell)} |" in cells_table
    expected_s = " | ".join(f"{share(cell)} (2 seeds)" for cell in s_cells)
    assert f"| GSAC (D=1, mass) | 3 4 | {expected_s} |" in cells_table
    assert "| arm | seeds | " + " | ".join(f"({r}, {c})" for r, c in s_cells) + " |" in cells_table

    # resumed at either budget, nothing is trained or evaluated again; a smaller budget is refused
    stamps = {path: path.stat().st_mtime_ns for path in (run_dir / "grid.npz", model_dir / "step_360.zip")}
    assert mazes.run_one(tmp_path, "UMaze", "gsac_mass", 0, 240, {}, 1)["steps"] == 240
    mazes.main(arguments + ["--steps", "360"])
    mazes.main(arguments + ["--steps", "240"])
    assert all(path.stat().st_mtime_ns == stamp for path, stamp in stamps.items())
    with pytest.raises(ValueError, match="never shortened"):
        mazes.main(arguments + ["--steps", "120"])
    assert not (run_dir / "running.pid").exists()


def test_a_run_killed_while_training_goes_on_from_its_last_checkpoint(tmp_path, monkeypatch):
    arguments = ["--seeds", "0", "--episodes-per-cell", "1", "--out", str(tmp_path), "--mazes", "UMaze"]
    arguments += ["--algos", "sac", "--goal-payment", "every_step", "--checkpoint-every", "120"]
    arguments += ["--steps", "240"]
    run_dir = tmp_path / "runs" / "UMaze" / "sac" / "seed_0"
    model_dir = tmp_path / "models" / "UMaze" / "sac" / "seed_0"

    class Killed(Exception):
        pass

    class KilledAt180(mazes.ProgressPrinter):
        def _on_step(self) -> bool:
            if self.num_timesteps == 180:
                raise Killed
            return True

    monkeypatch.setattr(mazes, "ProgressPrinter", KilledAt180)
    with pytest.raises(Killed):
        mazes.main(arguments)
    monkeypatch.undo()
    progress = json.loads((model_dir / "progress.json").read_text())
    assert progress["steps"] == 120 and progress["train_wall_s"] >= 0 and progress["rows"] == []
    assert not (run_dir / "run.json").exists() and not (model_dir / "trained.json").exists()
    buffer_120 = load_from_pkl(model_dir / "replay_buffer.pkl")
    assert buffer_120.pos == 120

    mazes.main(arguments)
    status = json.loads((run_dir / "run.json").read_text())
    assert status["steps"] == 240 and status["resumed_from"] == 120 and "extended_from" not in status
    assert status["train_wall_s"] >= progress["train_wall_s"]
    assert not (model_dir / "progress.json").exists()
    model = mazes.arm_class("sac").load(tmp_path / "models" / "UMaze" / "sac" / "seed_0.zip")
    assert model.num_timesteps == 240
    buffer = load_from_pkl(model_dir / "replay_buffer.pkl")
    assert buffer.pos == 240
    for name in ("observations", "next_observations", "actions", "rewards"):
        assert np.array_equal(getattr(buffer, name)[:120], getattr(buffer_120, name)[:120]), name
    # the transitions the killed process made after its checkpoint are not in the buffer twice
    assert not np.array_equal(buffer.observations[120:180], buffer_120.observations[120:180])
    assert not (run_dir / "running.pid").exists()


def test_comparison_with_the_defaults_matches_scipy():
    from scipy import stats

    def grid(shares: list[float]) -> mazes.PerCellEvaluation:
        best = np.array([shares], dtype=float)
        return mazes.PerCellEvaluation(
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
    (row,) = mazes.comparison_rows(runs, cells, n_resamples=2000)
    x, y = np.ones(6), np.array([0.5, 1.0, 0.25] * 2)
    assert row["algo"] == "sac_g997" and row["runs"] == "6 / 6"
    assert row["difference"] == pytest.approx(x.mean() - y.mean())
    assert row["mann_whitney_p"] == pytest.approx(stats.mannwhitneyu(x, y, alternative="greater").pvalue)
    assert 0 < row["permutation_p"] < 0.1
    table = mazes.comparison_markdown([row]).splitlines()
    assert any(line.startswith("| SAC (gamma 0.997) | 6 / 6 | 1.000 | 0.583 | +0.417 |") for line in table)
    assert mazes.comparison_rows({k: v for k, v in runs.items() if k[1] != "gsac_mass"}, cells) == []
    # against the other reference arm: the same test from its side
    runs.update({(maze, "gsac_w01"): ours[maze] for maze in mazes.MAZES})
    rows = mazes.comparison_rows(runs, cells, reference="gsac_w01", n_resamples=2000)
    assert [r["algo"] for r in rows] == ["sac_g997", "gsac_mass"] and rows[1]["difference"] == 0.0
    assert rows[0]["mann_whitney_p"] == pytest.approx(row["mann_whitney_p"])
