"""benchmarks/maze_stall.py on a tiny model: one row per episode, margins where the ball is next to a goal."""

import csv
import json

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from benchmarks import maze_stall
from benchmarks._common import checkpoint_root, run_dir
from sb3_delayed import GSAC


def read_rows(path):
    with open(path) as handle:
        assert handle.readline().startswith("# python benchmarks/maze_stall.py")
        return list(csv.DictReader(handle))


def test_stall_measurements_of_a_tiny_model(tmp_path):
    model = GSAC(
        "MlpPolicy", "sb3_delayed/UMaze-v0", policy_kwargs={"net_arch": [8]}, learning_starts=10, seed=0
    )
    model.learn(20)
    # the run's newest checkpoint, in compare's layout (an older one is not read)
    run = checkpoint_root(tmp_path, "sb3_delayed/UMaze-v0", "gsac_w01", 0)
    for steps in (10, 20):
        (run / f"ckpt_{steps:010d}").mkdir(parents=True)
        model.save(run / f"ckpt_{steps:010d}" / "model.zip")
        (run / f"ckpt_{steps:010d}" / "state.json").write_text(json.dumps({"timesteps": steps}))
    run_json = run_dir(tmp_path, "sb3_delayed/UMaze-v0", "gsac_w01", 0) / "run.json"
    run_json.parent.mkdir(parents=True)
    run_json.write_text(json.dumps({"algo": "gsac"}))  # the algorithm the models are loaded with
    (tmp_path / "env_kwargs.json").write_text(json.dumps({"goal_payment": "once"}))
    maze_stall.main(["--out", str(tmp_path), "--episodes", "1"])

    episodes = read_rows(tmp_path / "stall" / "episodes.csv")
    maze = model.get_env().envs[0].unwrapped
    starts = [cell for cell in maze.start_cells() if cell not in maze.goal_cells.values()]
    assert len(episodes) == len(starts)
    assert {(int(row["row"]), int(row["col"])) for row in episodes} == set(starts)
    assert {row["checkpoint_steps"] for row in episodes} == {"20"}
    for row in episodes:
        assert row["goal"] in ("", "best", "deceptive")
        assert (row["arrival_step"] == "") == (row["goal"] == "")
    margins = read_rows(tmp_path / "stall" / "margins.csv")
    assert margins  # the cells next to a goal start there
    for row in margins:
        assert int(row["distance"]) <= 1
        assert float(row["margin"]) == pytest.approx(
            float(row["criterion_enter"]) - float(row["criterion_wait"])
        )
    assert (tmp_path / "stall" / "distance.png").is_file()
    (values,) = read_rows(tmp_path / "stall" / "values.csv")  # one run, not time-indexed: one row
    own = np.array([[float(v) for v in row["policy_levels"].split()] for row in margins])
    np.testing.assert_allclose(
        [float(v) for v in values["policy_levels"].split()], np.median(own, 0), rtol=1e-3
    )
    # another subset into another folder: the first folder's files stay as they were
    before = (tmp_path / "stall" / "episodes.csv").read_text()
    maze_stall.main(["--out", str(tmp_path), "--episodes", "1", "--seeds", "0", "--stall-dir", "stall_seed0"])
    assert (tmp_path / "stall" / "episodes.csv").read_text() == before
    assert len(read_rows(tmp_path / "stall_seed0" / "episodes.csv")) == len(episodes)
    assert int(values["states"]) == len(margins)
    assert float(values["alpha"]) == pytest.approx(float(model.log_ent_coef.detach().exp()), rel=1e-5)


def test_values_over_the_elapsed_step_of_a_time_indexed_model():
    model = GSAC(
        "MlpPolicy",
        "sb3_delayed/UMaze-v0",
        criterion_origin="episode",
        policy_kwargs={"net_arch": [8]},
        seed=2,
    )
    observation = np.array([0.5, -0.5, 0.0, 0.0], dtype=np.float32)
    levels, entropy = maze_stall.own_values(model, observation, 30)
    timed = np.append(observation, 30 * model._step_scale).astype(np.float32)
    action, _ = model.predict(timed, deterministic=True)  # the model's own (time-indexed) observation
    with th.no_grad():
        expected = model.level_values(th.as_tensor(timed[None]), th.as_tensor(action[None]))[:, 0]
    np.testing.assert_allclose(levels, expected.numpy(), rtol=1e-5)
    assert np.isfinite(entropy)
    margins = [{"policy_levels": " ".join(f"{v:.4g}" for v in levels), "entropy": entropy,
                "observation": observation}] * 3  # fmt: skip
    rows = maze_stall.value_rows(model, margins, {"arm": "gsac_episode"})
    assert [row["states"] for row in rows[1:]] == [f"first 3, n = {n}" for n in maze_stall.ELAPSED_GRID]
    at_30 = maze_stall.value_rows(model, margins, {})[0]["policy_levels"]
    assert at_30 == " ".join(f"{v:.4g}" for v in levels)


def test_the_criterion_is_gsacs_actor_term():
    model = GSAC("MlpPolicy", "sb3_delayed/UMaze-v0", policy_kwargs={"net_arch": [8]}, seed=1)
    observation = np.array([0.5, -0.5, 0.0, 0.0], dtype=np.float32)
    actions = np.array([[1.0, 0.0], [0.0, 0.0]], dtype=np.float32)
    values, levels = maze_stall.criterion(model, observation, actions)
    with th.no_grad():
        obs = th.as_tensor(np.repeat(observation[None], 2, axis=0))
        expected = model._actor_value_term(model.level_values(obs, th.as_tensor(actions)))
    np.testing.assert_allclose(values, expected.numpy(), rtol=1e-6)
    assert levels.shape == (2, 2)


def test_a_run_trained_in_a_wrapper_is_measured_in_it(tmp_path):
    from rl_zoo3.wrappers import TimeFeatureWrapper
    from stable_baselines3 import SAC

    env_id = "sb3_delayed/UMaze-v0"
    model = SAC("MlpPolicy", TimeFeatureWrapper(gym.make(env_id)), policy_kwargs={"net_arch": [8]}, seed=0)
    checkpoint = checkpoint_root(tmp_path, env_id, "sac_g997_tl_time", 0) / f"ckpt_{0:010d}"
    checkpoint.mkdir(parents=True)
    model.save(checkpoint / "model.zip")
    (checkpoint / "state.json").write_text(json.dumps({"timesteps": 0}))
    run_json = run_dir(tmp_path, env_id, "sac_g997_tl_time", 0) / "run.json"
    run_json.parent.mkdir(parents=True)
    entry = {"env_wrapper": ["rl_zoo3.wrappers.TimeFeatureWrapper"]}
    run_json.write_text(json.dumps({"algo": "sac", "entry": entry}))
    (tmp_path / "env_kwargs.json").write_text(json.dumps({"goal_payment": "once_terminal"}))
    maze_stall.main(["--out", str(tmp_path), "--episodes", "1"])  # the model reads 5 numbers, the maze 4
    maze = gym.make(env_id).unwrapped
    starts = [cell for cell in maze.start_cells() if cell not in maze.goal_cells.values()]
    assert len(read_rows(tmp_path / "stall" / "episodes.csv")) == len(starts)
