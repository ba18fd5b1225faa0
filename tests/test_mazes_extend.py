"""benchmarks/mazes.py on compare: the arms as arm specs, the per-cell evaluation once per budget, the
summary of either budget, and the conversion of a folder in the script's earlier layout."""

import csv
import json
import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.save_util import load_from_pkl

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import maze_summary, mazes  # noqa: E402
from benchmarks._common import EvalHistory, checkpoint_root, kept_model_path, read_json, run_dir  # noqa: E402
from sb3_delayed import GSAC  # noqa: E402
from sb3_delayed.compare.arms import parse_arm, parse_arms  # noqa: E402
from sb3_delayed.compare.sweep import arm_entries, config_files  # noqa: E402
from sb3_delayed.evaluation import PerCellEvaluation, evaluate_per_cell  # noqa: E402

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
        assert len(read_csv(tmp_path / f"per_cell{tag}.csv")) == np.isfinite(grid.mean_return).sum()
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
    [pooled] = maze_summary.pooled_rows(runs, contested)
    assert pooled["algo"] == "gsac_mass" and pooled["runs"] == "S3 S4 U0"
    assert pooled["contested_best"].startswith(f"{np.mean([0.2, 0.8, 0.8]):.3f} [")
    table = maze_summary.contested_cell_markdown(runs, contested).splitlines()
    assert "| GSAC (D=1, mass) | 0 | 0.2 |" in table
    assert "| GSAC (D=1, mass) | 3 4 | 0.6 (2 seeds) | 1 (2 seeds) |" in table
    assert "| arm | seeds | (1, 2) | (1, 3) |" in table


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
    (row,) = maze_summary.comparison_rows(runs, cells, n_resamples=2000)
    x, y = np.ones(6), np.array([0.5, 1.0, 0.25] * 2)
    assert row["algo"] == "sac_g997" and row["runs"] == "6 / 6"
    assert row["difference"] == pytest.approx(x.mean() - y.mean())
    assert row["mann_whitney_p"] == pytest.approx(stats.mannwhitneyu(x, y, alternative="greater").pvalue)
    assert 0 < row["permutation_p"] < 0.1
    table = maze_summary.comparison_markdown([row]).splitlines()
    assert any(line.startswith("| SAC (gamma 0.997) | 6 / 6 | 1.000 | 0.583 | +0.417 |") for line in table)
    assert maze_summary.comparison_rows({k: v for k, v in runs.items() if k[1] != "gsac_mass"}, cells) == []
    # against the other reference arm: the same test from its side
    runs.update({(maze, "gsac_w01"): ours[maze] for maze in mazes.MAZES})
    rows = maze_summary.comparison_rows(runs, cells, reference="gsac_w01", n_resamples=2000)
    assert [r["algo"] for r in rows] == ["sac_g997", "gsac_mass"] and rows[1]["difference"] == 0.0
    assert rows[0]["mann_whitney_p"] == pytest.approx(row["mann_whitney_p"])


# ----------------------------------------------------------------------------------------------
# Conversion of the earlier layout
# ----------------------------------------------------------------------------------------------
#: gsac_mass's hyperparameters as the earlier script recorded them: the zoo entry without n_timesteps, and
#: the arm's overrides
GSAC_MASS = {"policy": "MlpPolicy", "learning_starts": 1000, "delay": 1, "gammas": [0.99, 0.99],
             "entropy_scale": "mass", "delay_weights": [0.0, 1.0]}  # fmt: skip
EVERY_STEP = {"goal_payment": "every_step"}


def legacy_folder(out: Path) -> dict[str, PerCellEvaluation]:
    """A results folder as the earlier script left it: UMaze gsac_mass seed 0 trained to 200 steps (step
    models at 100 and 200, the final model and replay buffer, ``trained.json``), evaluated at 200 with its
    100-step evaluation kept in ``budget_100/``; UMaze sac seed 1 evaluated at 200, without models."""
    env_id = UMAZE
    model = GSAC(
        "MlpPolicy",
        gym.make(env_id, **EVERY_STEP),
        seed=0,
        **{k: v for k, v in GSAC_MASS.items() if k != "policy"},
    )
    old_models = out / "models" / "UMaze" / "gsac_mass" / "seed_0"
    old_models.mkdir(parents=True)
    model.learn(100)
    model.save(old_models / "step_100.zip")
    model.learn(100, reset_num_timesteps=False)
    model.save(old_models / "step_200.zip")
    model.save(old_models.with_suffix(".zip"))
    model.save_replay_buffer(old_models / "replay_buffer.pkl")
    (old_models / "trained.json").write_text(json.dumps({"steps": 200, "train_wall_s": 1.5}))
    grids = {}
    for steps, seed, arm, folder in ((200, 0, "gsac_mass", ""), (100, 0, "gsac_mass", "budget_100"),
                                     (200, 1, "sac", "")):  # fmt: skip
        grid = evaluate_per_cell(model, env_id, 1, seed=steps + seed, env_kwargs=EVERY_STEP)
        grid.goal_share["best"][np.isfinite(grid.goal_share["best"])] = steps / 1000 + seed / 10
        grids[f"{arm}_{seed}_{steps}"] = grid
        path = out / "runs" / "UMaze" / arm / f"seed_{seed}" / folder
        path.mkdir(parents=True, exist_ok=True)
        grid.save(str(path / "grid.npz"))
        hyperparams = GSAC_MASS if arm == "gsac_mass" else {"policy": "MlpPolicy", "learning_starts": 1000}
        record = {"maze": "UMaze", "env_id": env_id, "algo": arm, "seed": seed, "steps": steps,
                  "episodes_per_cell": 1, "hyperparams": hyperparams, "env_kwargs": EVERY_STEP,
                  "train_wall_s": 1.5, "eval_wall_s": 0.5}  # fmt: skip
        (path / "run.json").write_text(json.dumps(record))
    (out / "runs" / "UMaze" / "gsac_mass" / "seed_0" / "training.csv").write_text("timestep,ent_coef\n")
    (out / "env_kwargs.json").write_text(json.dumps(EVERY_STEP))
    return grids


def test_a_legacy_folder_is_converted_summarised_and_extended(tmp_path, capsys):
    grids = legacy_folder(tmp_path)
    buffer_200 = load_from_pkl(tmp_path / "models" / "UMaze" / "gsac_mass" / "seed_0" / "replay_buffer.pkl")
    lock = tmp_path / "runs" / "UMaze" / "gsac_mass" / "seed_0" / "running.pid"
    lock.write_text(str(os.getpid()))  # the earlier script is still training there: not converted
    with pytest.raises(RuntimeError, match="convert later"):
        mazes.convert_legacy(tmp_path)
    lock.unlink()
    arguments = ["--out", str(tmp_path), "--goal-payment", "every_step", "--mazes", "UMaze", "--seeds", "0"]
    arguments += ["--algos", "gsac_mass", "--episodes-per-cell", "1", "--checkpoint-every", "100"]
    mazes.main(arguments + ["--summary-only", "--steps", "200"])
    assert "converting them" in capsys.readouterr().out
    assert not (tmp_path / "runs" / "UMaze").exists() and not (tmp_path / "models" / "UMaze").exists()
    assert mazes.legacy_runs(tmp_path) == []
    folder, models = (
        run_dir(tmp_path, UMAZE, "gsac_mass", 0),
        checkpoint_root(tmp_path, UMAZE, "gsac_mass", 0),
    )
    assert sorted(path.name for path in folder.iterdir()) == [
        "cells_100.json", "cells_100.npz", "cells_200.json", "cells_200.npz", "evaluations.csv", "run.json",
        "training.csv",
    ]  # fmt: skip
    assert sorted(path.name for path in models.iterdir()) == [
        "ckpt_0000000200", "model_0000000100.zip", "model_0000000200.zip"
    ]  # fmt: skip
    assert sorted(p.name for p in (models / "ckpt_0000000200").iterdir()) == [
        "model.zip", "replay_buffer.npz", "state.json"
    ]  # fmt: skip
    state = read_json(models / "ckpt_0000000200" / "state.json")
    assert state["timesteps"] == 200 and state["evaluations"]["timesteps"] == []
    info = read_json(folder / "run.json")
    assert info["timesteps"] == 200 and info["status"] == "done" and info["algo"] == "gsac"
    assert info["entry"]["env_kwargs"] == EVERY_STEP and info["entry"]["delay_weights"] == [0.0, 1.0]
    # the run without models keeps its evaluation, done at its budget: a command at that budget trains nothing
    sac = run_dir(tmp_path, UMAZE, "sac", 1)
    assert sorted(path.name for path in sac.iterdir()) == [
        "cells_200.json", "cells_200.npz", "evaluations.csv", "run.json"
    ]  # fmt: skip
    assert read_json(sac / "cells_200.json")["earlier_run_json"]["train_wall_s"] == 1.5
    assert read_json(sac / "run.json")["timesteps"] == 200 and read_json(sac / "run.json")["status"] == "done"
    sac_arguments = ["--out", str(tmp_path), "--goal-payment", "every_step", "--mazes", "UMaze"]
    mazes.main(
        sac_arguments + ["--seeds", "1", "--algos", "sac", "--steps", "200", "--checkpoint-every", "100"]
    )
    assert not checkpoint_root(tmp_path, UMAZE, "sac", 1).exists()

    # the summaries read the converted evaluations of either budget
    for steps in (100, 200):
        mazes.main(arguments[:2] + ["--goal-payment", "every_step", "--summary-only", "--steps", str(steps)])
        rows = read_csv(tmp_path / "per_cell.csv")
        expected = [("gsac_mass", "0", grids[f"gsac_mass_0_{steps}"])]
        if steps == 200:
            expected.append(("sac", "1", grids["sac_1_200"]))
        assert sorted({(row["algo"], row["seed"]) for row in rows}) == [(a, s) for a, s, _ in expected]
        for arm, seed, grid in expected:
            shares = [float(r["best_share"]) for r in rows if (r["algo"], r["seed"]) == (arm, seed)]
            assert shares == pytest.approx(grid.goal_share["best"][np.isfinite(grid.mean_return)], abs=1e-4)

    # a larger budget: compare goes on from the converted checkpoint
    mazes.main(arguments + ["--steps", "300"])
    info = read_json(folder / "run.json")
    assert info["timesteps"] == 300 and info["resumes"] == 1
    assert EvalHistory.load_csv(folder / "evaluations.csv").timesteps == [300]  # from the converted step on
    model = GSAC.load(kept_model_path(tmp_path, UMAZE, "gsac_mass", 0, 300))
    assert model.num_timesteps == 300 and (folder / "cells_300.npz").is_file()
    with np.load(models / "ckpt_0000000300" / "replay_buffer.npz") as data:
        assert int(data["pos"]) == 300
        np.testing.assert_array_equal(data["array:observations"][:200], buffer_200.observations[:200])
        assert data["array:dones"][199, 0] == 1  # the converted episode ended as a truncation
