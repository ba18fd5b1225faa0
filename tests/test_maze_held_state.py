"""benchmarks/maze_held_state.py on tiny models: the held goal state's values, checkpoint by checkpoint."""

import csv
import json

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from benchmarks import maze_held_state
from benchmarks._common import kept_model_path, run_dir
from sb3_delayed import GSAC


@pytest.mark.parametrize("criterion_origin", ["state", "episode"])
def test_held_state_values_of_tiny_checkpoints(tmp_path, criterion_origin):
    model = GSAC(
        "MlpPolicy",
        "sb3_delayed/UMaze-v0",
        policy_kwargs={"net_arch": [8]},
        learning_starts=10,
        seed=0,
        criterion_origin=criterion_origin,
    )
    for steps in (20, 40):  # each checkpoint's model, kept by compare (keep_models)
        model.learn(20, reset_num_timesteps=False)
        path = kept_model_path(tmp_path, "sb3_delayed/UMaze-v0", "gsac_w01", 0, steps)
        path.parent.mkdir(parents=True, exist_ok=True)
        model.save(path)
    run_json = run_dir(tmp_path, "sb3_delayed/UMaze-v0", "gsac_w01", 0) / "run.json"
    run_json.parent.mkdir(parents=True)
    run_json.write_text(json.dumps({"algo": "gsac"}))  # the algorithm the models are loaded with
    (tmp_path / "env_kwargs.json").write_text(json.dumps({"goal_payment": "once"}))
    maze_held_state.main(["--out", str(tmp_path)])

    with open(tmp_path / "held_state" / "held_state.csv") as handle:
        assert handle.readline().startswith("# python benchmarks/maze_held_state.py")
        rows = list(csv.DictReader(handle))
    assert [(row["step"], row["goal"]) for row in rows] == [
        ("20", "best"), ("20", "deceptive"), ("40", "best"), ("40", "deceptive")
    ]  # fmt: skip
    last = GSAC.load(path)
    env = gym.make("sb3_delayed/UMaze-v0")
    goal = env.unwrapped.goal_positions["best"]
    held = np.tile(np.concatenate([goal, [0.0, 0.0]]).astype(np.float32), (5, 1))
    observations = th.as_tensor(held)
    if last._time_indexed:  # the held state at step 0 of an episode, as the benchmark reads it
        observations = th.cat([observations, th.zeros(5, 1)], dim=1)
    with th.no_grad():
        expected = last.level_values(observations, th.as_tensor(maze_held_state.ACTIONS))[0].mean()
    assert float(rows[2]["held_q0"]) == pytest.approx(float(expected), rel=1e-5)
    assert float(rows[2]["arrival_q0"]) == pytest.approx(1.0 + last.gamma * float(expected), rel=1e-5)
    assert 0 <= int(rows[2]["cells_arriving"]) <= 12
    assert (tmp_path / "held_state" / "held_state.png").is_file()
