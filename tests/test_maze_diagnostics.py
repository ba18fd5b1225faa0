"""The maze diagnostic: Monte Carlo values, accuracy statistics, buffer outcomes, a tiny end-to-end run."""

import shutil
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import maze_diagnostics, mazes  # noqa: E402
from benchmarks._common import checkpoint_root, read_commented_csv  # noqa: E402
from sb3_delayed import GSAC, DelayedDiscount  # noqa: E402
from sb3_delayed.experiments import maze_geometry, maze_summary  # noqa: E402


def test_episode_goals_labels_every_transition_by_its_episodes_first_goal():
    rewards = np.array([0, 0, 0.8, 0.8, 0, 1.0, 1.0, 0, 0, 0.0])
    dones = np.array([0, 0, 0, 1, 0, 0, 1, 0, 1, 0])
    outcome = maze_diagnostics.episode_goals(rewards, dones, best_reward=1.0)
    # episode 1 reached the deceptive goal, episode 2 the best one, episode 3 none, the last is unfinished
    assert outcome.tolist() == [0, 0, 0, 0, 1, 1, 1, -1, -1, -1]


def test_accuracy_rows_of_a_perfect_and_of_a_reversed_critic():
    mc = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0], [4.0, 40.0]])
    groups = np.array([0, 1, 2, 3])
    exact = maze_diagnostics.accuracy_rows({"q": mc, "mc": mc, "mc_entropy": 0 * mc}, groups)
    assert [float(row["relative_error"]) for row in exact] == [0.0, 0.0]
    assert [float(row["spearman"]) for row in exact] == [1.0, 1.0]
    reversed_q = mc[::-1] * 2
    rows = maze_diagnostics.accuracy_rows({"q": reversed_q, "mc": mc, "mc_entropy": 0 * mc}, groups)
    assert [float(row["spearman"]) for row in rows] == [-1.0, -1.0]
    # level 0: |8-1| + |6-2| + |4-3| + |2-4| = 14 over sum |mc| = 10
    assert float(rows[0]["relative_error"]) == pytest.approx(1.4)


def test_monte_carlo_reward_part_from_an_absorbing_goal_is_the_phi_sum():
    env_id = "sb3_delayed/UMaze-v0"
    model = GSAC("MlpPolicy", gym.make(env_id, goal_payment="every_step"), delay=1, gammas=[0.9, 0.8], seed=0)
    envs = maze_diagnostics.make_envs(env_id, 2, {"goal_payment": "every_step"}, seed=0)
    goal = envs[0].goal_positions["best"]
    starts = np.array([env.restore_observation(np.array([*goal, 0.0, 0.0])) for env in envs])
    horizon = 50
    values = maze_diagnostics.monte_carlo_values(model, envs, starts, horizon, ent_coef=0.1)
    phi = DelayedDiscount([0.9, 0.8]).phi(horizon)
    # the held best goal pays 1.0 at every step, whatever the actions
    assert np.allclose(values["mc_reward"], np.tile(phi.sum(axis=1), (2, 1)))
    assert values["q"].shape == values["mc"].shape == (2, 2)
    assert np.all(np.isfinite(values["mc"]))


def test_diagnostics_end_to_end_on_a_tiny_run(tmp_path):
    arguments = ["--steps", "240", "--seeds", "0", "--episodes-per-cell", "1", "--out", str(tmp_path)]
    arguments += ["--mazes", "UMaze", "--algos", "sac_g995", "gsac", "--goal-payment", "every_step"]
    mazes.main(arguments + ["--checkpoint-every", "120"])
    # the summary of one budget under its own names
    mazes.main(arguments + ["--summary-only", "--summary-tag", "_240"])
    for name in ("summary_240.csv", "per_cell_240.csv", "UMaze_240.png"):
        assert (tmp_path / name).is_file(), name
    small = ["--out", str(tmp_path), "--horizon", "20", "--rollouts", "1", "--buffer-states", "2"]
    # a model kept beyond the newest checkpoint's buffer (a run still training) is left for later
    gsac_dir = checkpoint_root(tmp_path, "sb3_delayed/UMaze-v0", "gsac", 0)
    shutil.copy(gsac_dir / "model_0000000240.zip", gsac_dir / "model_0000000360.zip")
    maze_diagnostics.main(small + ["--timesteps", "240", "360"])
    accuracy = read_commented_csv(tmp_path / "diagnostics" / "critic_accuracy.csv")
    assert {row["timestep"] for row in accuracy} == {"240"} and len(accuracy) == 2 * (1 + 2)
    (gsac_dir / "model_0000000360.zip").unlink()
    maze_diagnostics.main(small)
    accuracy = read_commented_csv(tmp_path / "diagnostics" / "critic_accuracy.csv")
    # 2 arms x 2 checkpoints x 2 sources, levels: SAC 1, GSAC 2
    assert len(accuracy) == 2 * 2 * (1 + 2)
    preference = read_commented_csv(tmp_path / "diagnostics" / "preference.csv")
    contested = maze_geometry.contested_cells(tmp_path)["UMaze"]
    assert contested == [(6, 5), (6, 4), (6, 3), (6, 2)]  # nearest the best goal first
    # the summary's per-cell table names them in that order, with both arms' rows
    cell_table = (tmp_path / "summary_240.md").read_text()
    assert "| arm | seeds | (6, 5) | (6, 4) | (6, 3) | (6, 2) |" in cell_table
    assert "| SAC (gamma 0.995) | 0 | " in cell_table and "| GSAC (D=1, step) | 0 | " in cell_table
    assert len(preference) == 2 * len(contested) * (1 + 2)
    buffer = read_commented_csv(tmp_path / "diagnostics" / "buffer.csv")
    assert len(buffer) == 2 * 2 * len(contested)
    assert sum(int(row["transitions"]) for row in buffer if row["timestep"] == "120") <= 4 * 120
    # the buffer rows count the transitions the newest checkpoint's buffer held by each step
    replay = maze_diagnostics.stored_transitions(tmp_path, "sb3_delayed/UMaze-v0", "gsac", 0)
    assert len(replay["observations"]) == 240 and replay["observations"].shape[1] == 4
    maze = gym.make("sb3_delayed/UMaze-v0").unwrapped.maze
    here = [tuple(maze.cell_xy_to_rowcol(obs[:2])) for obs in replay["observations"][:120]]
    first = [row for row in buffer if (row["arm"], row["timestep"]) == ("gsac", "120")]
    assert [int(row["transitions"]) for row in first] == [here.count(cell) for cell in contested]
    assert (tmp_path / "diagnostics" / "critic_accuracy.png").stat().st_size > 0
    assert (tmp_path / "diagnostics" / "preference.png").stat().st_size > 0
    # resumed: nothing is recomputed
    stamp = (tmp_path / "diagnostics" / "preference.csv").stat().st_mtime_ns
    maze_diagnostics.main(small)
    assert (tmp_path / "diagnostics" / "preference.csv").stat().st_mtime_ns == stamp
    # the buffer alone: the same rows, no rollouts
    shutil.rmtree(tmp_path / "diagnostics")
    maze_diagnostics.main(small + ["--measurements", "buffer"])

    def ordered(rows):
        return sorted(rows, key=lambda row: (maze_diagnostics.run_key(row), row["row"], row["col"]))

    assert ordered(read_commented_csv(tmp_path / "diagnostics" / "buffer.csv")) == ordered(buffer)
    assert sorted(path.name for path in (tmp_path / "diagnostics").iterdir()) == ["buffer.csv"]


def _two_cell_grid(best: float, arrival_step: list[float] | None = None):
    """A per-cell evaluation of a 3 x 4 maze with two free cells, (1, 1) (the deceptive goal) and (1, 2)
    (the best goal): from (1, 1) a share ``best`` of the episodes reach the best goal, the rest the
    deceptive one; from (1, 2) all reach the best goal. ``arrival_step``: the two cells' mean arrival steps
    (``None``: an evaluation written before arrivals were measured)."""
    from sb3_delayed.evaluation import PerCellEvaluation

    maze_map = np.ones((3, 4))
    maze_map[1, 1:3] = 0
    share = {"best": np.full((3, 4), np.nan), "deceptive": np.full((3, 4), np.nan)}
    share["best"][1, 1:3] = [best, 1.0]
    share["deceptive"][1, 1:3] = [1.0 - best, 0.0]
    mean_return = np.full((3, 4), np.nan)
    mean_return[1, 1:3] = [10.0 * best, 10.0]
    goals = {"best": (1, 2), "deceptive": (1, 1)}
    arrival = None
    if arrival_step is not None:
        arrival = np.full((3, 4), np.nan)
        arrival[1, 1:3] = arrival_step
    return PerCellEvaluation("x", maze_map, goals, mean_return, share, 1, arrival_step=arrival)


def test_headline_metrics_over_seeds():
    grids = [_two_cell_grid(best) for best in (1.0, 0.5)]
    metrics = maze_summary.headline_metrics(grids, contested=[(1, 1)])
    # contested cell (1, 1): 1.0 and 0.5 over the two seeds; every episode reached a goal
    assert metrics["contested_best"].startswith("0.750 [0.500, 1.000]")
    assert metrics["any_goal"].startswith("1.000")
    assert metrics["return"].startswith("8.750")
    assert maze_summary.headline_metrics(grids, contested=[])["contested_best"] == ""


def test_an_arrival_step_measured_by_some_runs_only_says_over_how_many():
    older = _two_cell_grid(1.0)  # written before arrivals were measured
    newer = _two_cell_grid(1.0, arrival_step=[4.0, 1.0])
    assert maze_summary.headline_metrics([newer, newer], [(1, 1)])["arrival_step"] == "2.500 [2.500, 2.500]"
    assert maze_summary.headline_metrics([older, newer, older], [(1, 1)])["arrival_step"] == (
        "2.500 [2.500, 2.500] (1 of 3 runs)"
    )
    assert maze_summary.headline_metrics([older], [(1, 1)])["arrival_step"] == ""
