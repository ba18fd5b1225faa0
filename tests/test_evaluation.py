import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import SAC

import sb3_delayed  # noqa: F401  (registers the ids)
from sb3_delayed.envs.point_maze import S_MAZE, U_MAZE
from sb3_delayed.evaluation import PerCellEvaluation, evaluate_per_cell, plot_per_cell


class ScriptedModel:
    """An SB3-like ``predict`` that drives the ball to one goal with the maze's scripted controller."""

    def __init__(self, env_id: str, goal: str) -> None:
        self.maze = gym.make(env_id).unwrapped
        self.goal = goal

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        actions = np.stack([self.maze.expert_action(obs, self.goal) for obs in observation])
        return actions, state


@pytest.mark.parametrize(
    "env_id, maze_map", [("sb3_delayed/SMaze-v0", S_MAZE), ("sb3_delayed/UMaze-v0", U_MAZE)]
)
def test_untrained_sac_gives_a_grid_of_the_maze_shape(env_id, maze_map):
    model = SAC("MlpPolicy", gym.make(env_id), policy_kwargs={"net_arch": [8]}, seed=0)
    evaluation = evaluate_per_cell(model, env_id, episodes_per_cell=1)
    walls = np.array(maze_map) == 1
    for grid in (evaluation.mean_return, evaluation.goal_share["best"], evaluation.goal_share["deceptive"]):
        assert grid.shape == walls.shape
        assert np.all(np.isnan(grid[walls])) and np.all(np.isfinite(grid[~walls]))
    total_share = evaluation.goal_share["best"] + evaluation.goal_share["deceptive"]
    assert np.all(total_share[~walls] <= 1.0)
    # a return is 0 (no goal), 0.8 or 1.0 per episode
    assert set(np.unique(evaluation.mean_return[~walls])) <= {0.0, 0.8, 1.0}


def test_a_model_trained_with_a_wrapper_is_evaluated_in_it():
    from rl_zoo3.wrappers import TimeFeatureWrapper

    env_id = "sb3_delayed/UMaze-v0"
    model = SAC("MlpPolicy", TimeFeatureWrapper(gym.make(env_id)), policy_kwargs={"net_arch": [8]}, seed=0)
    seen = []

    def wrapper(env):  # the time feature, and a record of the observations the model is given
        seen.append(env)
        return TimeFeatureWrapper(env)

    evaluation = evaluate_per_cell(model, env_id, episodes_per_cell=1, env_wrapper=wrapper)
    starts = seen[0].unwrapped.start_cells()
    assert len(seen) == 1 and np.isfinite(evaluation.mean_return).sum() == len(starts)
    with pytest.raises(ValueError):  # without it the observations lack the feature the model reads
        evaluate_per_cell(model, env_id, episodes_per_cell=1)


@pytest.mark.parametrize("goal, value", [("best", 1.0), ("deceptive", 0.8)])
def test_scripted_policy_reaches_its_goal_from_every_cell(goal, value):
    env_id = "sb3_delayed/SMaze-v0"
    evaluation = evaluate_per_cell(ScriptedModel(env_id, goal), env_id, episodes_per_cell=2)
    other = "deceptive" if goal == "best" else "best"
    # from the other goal's own cell the ball may start inside that goal's radius: left out
    cells = np.array(S_MAZE) == 0
    cells[evaluation.goal_cells[other]] = False
    np.testing.assert_allclose(evaluation.mean_return[cells], value)
    np.testing.assert_allclose(evaluation.goal_share[goal][cells], 1.0)
    np.testing.assert_allclose(evaluation.goal_share[other][cells], 0.0)
    np.testing.assert_allclose(evaluation.nearer_share[goal][cells], 1.0)
    assert evaluation.goal_cells == {"best": (1, 5), "deceptive": (10, 1)}


def test_mixed_outcomes_are_averaged_per_cell():
    """A policy heading to the best goal on odd episodes only: shares of 1/2 in every non-goal cell."""
    env_id = "sb3_delayed/UMaze-v0"
    scripted = {goal: ScriptedModel(env_id, goal) for goal in ("best", "deceptive")}

    class Alternating:
        episode = 0

        def predict(self, observation, state=None, episode_start=None, deterministic=False):
            if episode_start is not None and episode_start[0]:
                self.episode += 1
            return scripted["best" if self.episode % 2 else "deceptive"].predict(observation)

    evaluation = evaluate_per_cell(Alternating(), env_id, episodes_per_cell=4)
    maze = gym.make(env_id).unwrapped
    for cell in maze.start_cells():
        if cell in maze.goal_cells.values():
            continue
        assert evaluation.goal_share["best"][cell] == pytest.approx(0.5)
        assert evaluation.mean_return[cell] == pytest.approx(0.9)


class StandStill:
    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        return np.zeros((len(observation), 2), dtype=np.float32), state


def test_nearer_share_follows_the_maze_distance():
    """A ball that never moves times out where it started: nearer to whichever goal is fewer cells away."""
    env_id = "sb3_delayed/UMaze-v0"
    evaluation = evaluate_per_cell(StandStill(), env_id, episodes_per_cell=1)
    maze = gym.make(env_id).unwrapped
    for cell in maze.start_cells():
        to_best, to_deceptive = (maze.goal_distances[goal][cell] for goal in ("best", "deceptive"))
        if min(to_best, to_deceptive) == 0:
            continue  # starts in a goal cell, may start inside the goal
        assert evaluation.mean_return[cell] == 0.0
        assert evaluation.nearer_share["best"][cell] == float(to_best < to_deceptive)
        assert evaluation.nearer_share["deceptive"][cell] == float(to_deceptive < to_best)
    # U-maze cell (3, 5) is 6 cells from the best goal and 7 from the deceptive one
    assert evaluation.nearer_share["best"][3, 5] == 1.0 and evaluation.nearer_share["best"][4, 5] == 0.0


def test_reproducible_save_load_and_average(tmp_path):
    env_id = "sb3_delayed/UMaze-v0"
    model = SAC("MlpPolicy", gym.make(env_id), policy_kwargs={"net_arch": [8]}, seed=1)
    # the reset noise is seeded per cell: a deterministic policy gives the same grid twice
    first = evaluate_per_cell(model, env_id, episodes_per_cell=1, seed=5)
    second = evaluate_per_cell(model, env_id, episodes_per_cell=1, seed=5)
    np.testing.assert_array_equal(first.mean_return, second.mean_return)

    path = str(tmp_path / "grid.npz")
    first.save(path)
    loaded = PerCellEvaluation.load(path)
    np.testing.assert_array_equal(loaded.mean_return, first.mean_return)
    np.testing.assert_array_equal(loaded.goal_share["deceptive"], first.goal_share["deceptive"])
    np.testing.assert_array_equal(loaded.nearer_share["best"], first.nearer_share["best"])
    assert loaded.goal_cells == first.goal_cells and loaded.env_id == env_id

    shifted = PerCellEvaluation.load(path)
    shifted.mean_return = shifted.mean_return + 1.0
    average = PerCellEvaluation.average([first, shifted])
    np.testing.assert_allclose(average.mean_return, first.mean_return + 0.5)
    assert average.n_seeds == 2


def test_plot_per_cell(tmp_path):
    import matplotlib.pyplot as plt

    env_id = "sb3_delayed/SMaze-v0"
    evaluation = evaluate_per_cell(ScriptedModel(env_id, "deceptive"), env_id, episodes_per_cell=1)
    figure, axes = plt.subplots(1, 2)
    image = plot_per_cell(evaluation, ax=axes[0], title="return")
    plot_per_cell(evaluation, ax=axes[1], quantity="deceptive_share")
    figure.colorbar(image, ax=axes)
    # one annotation per free cell
    assert len(axes[0].texts) == int((np.array(S_MAZE) == 0).sum())
    figure.savefig(tmp_path / "grid.png")
    plt.close(figure)
    with pytest.raises(ValueError, match="quantity"):
        plot_per_cell(evaluation, quantity="median")


def test_bad_arguments():
    model = ScriptedModel("sb3_delayed/SMaze-v0", "best")
    with pytest.raises(ValueError, match="episodes_per_cell"):
        evaluate_per_cell(model, "sb3_delayed/SMaze-v0", episodes_per_cell=0)
    with pytest.raises(ValueError, match="start_cells"):
        evaluate_per_cell(model, "Pendulum-v1", episodes_per_cell=1)


def test_maze_benchmark_runs_resumes_and_plots(tmp_path):
    """The benchmark end to end on a tiny budget (no gradient step before learning_starts), then resumed."""
    import json
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from benchmarks import mazes

    arguments = ["--steps", "120", "--seeds", "0", "--episodes-per-cell", "1", "--out", str(tmp_path)]
    arguments += ["--checkpoint-every", "120"]
    mazes.main(arguments + ["--mazes", "UMaze"])
    for name in ("geometry.csv", "geometry.png", "UMaze.png", "summary.csv", "per_cell.csv", "COMMAND.txt"):
        assert (tmp_path / name).is_file(), name
    runs = tmp_path / "runs" / "sb3_delayed__UMaze-v0"
    for algo in ("sac", "gsac"):
        status = json.loads((runs / algo / "seed_0" / "run.json").read_text())
        assert status["timesteps"] == 120 and status["algo"] == algo
        assert json.loads((runs / algo / "seed_0" / "cells_120.json").read_text())["arm"] == algo
        grid = PerCellEvaluation.load(str(runs / algo / "seed_0" / "cells_120.npz"))
        assert grid.mean_return.shape == (8, 7)
    # geometry: deceptive preferred by gamma = 0.99 from a few U-maze cells, by Phi_1 from none
    geometry = (tmp_path / "geometry.csv").read_text().splitlines()[1:]
    rows = [dict(zip(geometry[0].split(","), line.split(","), strict=True)) for line in geometry[1:]]
    umaze = [row for row in rows if row["maze"] == "UMaze"]
    assert len(umaze) == 12
    assert 2 <= sum(row["sac_prefers"] == "deceptive" for row in umaze) <= 6
    assert sum(row["gsac_prefers"] == "deceptive" for row in umaze) == 0
    # resumed: finished runs are not trained again; the optional gsac_mass arm is added
    stamp = (runs / "sac" / "seed_0" / "cells_120.npz").stat().st_mtime_ns
    mazes.main(arguments + ["--mazes", "UMaze", "--algos", "sac", "gsac_mass"])
    assert (runs / "sac" / "seed_0" / "cells_120.npz").stat().st_mtime_ns == stamp
    status = json.loads((runs / "gsac_mass" / "seed_0" / "run.json").read_text())
    assert status["entry"]["entropy_scale"] == "mass" and status["entry"]["delay"] == 1
    summary = (tmp_path / "summary.csv").read_text().splitlines()
    # a comment line with the command, the header, one row per algorithm
    assert summary[0].startswith("# python benchmarks/mazes.py") and len(summary) == 5
    # one folder, one env design: runs made with goal_payment="once" are not mixed with "every_step"
    with pytest.raises(ValueError, match="goal_payment"):
        mazes.main(arguments + ["--mazes", "UMaze", "--goal-payment", "every_step"])


def test_maze_geometry_with_paying_absorbing_goals(tmp_path):
    from sb3_delayed.experiments import maze_geometry

    rows = maze_geometry.measure_geometry(tmp_path, [0.99, 0.99], goal_payment="every_step")
    for maze in ("SMaze", "UMaze"):
        cells = [row for row in rows if row["maze"] == maze]
        # gamma = 0.99 still settles for the deceptive goal near it; Phi_1's tail sums prefer the best goal
        assert 2 <= sum(row["sac_prefers"] == "deceptive" for row in cells) <= 6
        assert sum(row["gsac_prefers"] == "deceptive" for row in cells) == 0
        for row in cells:
            if row["sac_prefers"] == "deceptive":
                assert row["steps_to_deceptive"] < row["steps_to_best"]
    assert "goal_payment=every_step" in (tmp_path / "geometry.csv").read_text().splitlines()[0]


def test_arrival_steps_follow_the_distance_to_the_goal(tmp_path):
    """The scripted controller reaches the best goal later from farther cells; standing still reaches none."""
    env_id = "sb3_delayed/SMaze-v0"
    evaluation = evaluate_per_cell(ScriptedModel(env_id, "best"), env_id, episodes_per_cell=2)
    maze = gym.make(env_id).unwrapped
    cells = [cell for cell in maze.start_cells() if cell not in maze.goal_cells.values()]
    distances = np.array([maze.goal_distances["best"][cell] for cell in cells])
    steps = np.array([evaluation.arrival_step[cell] for cell in cells])
    assert np.all(np.isfinite(steps)) and np.all(steps >= 1)
    # about 4 steps a cell at full speed (action_repeat): strictly later from every farther cell
    order = np.argsort(distances, kind="stable")
    farther = np.diff(distances[order]) > 0
    assert np.all(np.diff(steps[order])[farther] > 0)
    assert steps.max() < 100  # the registered time limit
    still = evaluate_per_cell(StandStill(), env_id, episodes_per_cell=1)
    assert np.all(np.isnan([still.arrival_step[cell] for cell in cells]))
    # saved, loaded and averaged (a cell reached in one evaluation only keeps that one's step)
    evaluation.save(tmp_path / "grid.npz")
    loaded = PerCellEvaluation.load(tmp_path / "grid.npz")
    np.testing.assert_array_equal(loaded.arrival_step, evaluation.arrival_step)
    mean = PerCellEvaluation.average([evaluation, still])
    for cell in cells:
        assert mean.arrival_step[cell] == evaluation.arrival_step[cell]
