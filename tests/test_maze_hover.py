"""benchmarks/maze_hover.py on tiny models: the value next to a goal against its Monte-Carlo parts."""

import csv
import json

import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC

from benchmarks import maze_hover
from benchmarks._common import kept_model_path, run_dir
from benchmarks.maze_diagnostics import action_grid
from sb3_delayed import GSAC, DelayedDiscount


def read_rows(path):
    with open(path) as handle:
        assert handle.readline().startswith("# python benchmarks/maze_hover.py")
        return list(csv.DictReader(handle))


def save_run(results, model, arm, algo, steps):
    path = kept_model_path(results, "sb3_delayed/UMaze-v0", arm, 0, steps)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    run_json = run_dir(results, "sb3_delayed/UMaze-v0", arm, 0) / "run.json"
    run_json.parent.mkdir(parents=True, exist_ok=True)
    run_json.write_text(json.dumps({"algo": algo}))


def test_probe_cells_are_one_or_two_cells_from_a_goal():
    import gymnasium as gym

    env = gym.make("sb3_delayed/UMaze-v0").unwrapped
    cells = maze_hover.probe_cells(env)
    assert {distance for _, distance in cells} == {1, 2}
    for cell, distance in cells:
        assert cell not in env.goal_cells.values()
        assert min(d[cell] for d in env.goal_distances.values()) == distance


def test_hover_measurements_of_tiny_models(tmp_path):
    env_kwargs = {"goal_payment": "once_terminal"}
    (tmp_path / "env_kwargs.json").write_text(json.dumps(env_kwargs))
    kwargs = {"policy_kwargs": {"net_arch": [8]}, "learning_starts": 10, "seed": 0}
    sac = SAC("MlpPolicy", "sb3_delayed/UMaze-v0", gamma=0.9, **kwargs)
    sac.learn(20)
    save_run(tmp_path, sac, "sac", "sac", 20)
    gsac = GSAC("MlpPolicy", "sb3_delayed/UMaze-v0", backup_entropy=False, **kwargs)
    gsac.learn(20)
    save_run(tmp_path, gsac, "gsac_w01_noent", "gsac", 20)
    maze_hover.main(["--out", str(tmp_path), "--rollouts", "1", "--horizon", "30"])

    rows = read_rows(tmp_path / "hover" / "probes.csv")
    by_arm = {arm: [r for r in rows if r["arm"] == arm] for arm in ("sac", "gsac_w01_noent")}
    assert {r["level"] for r in by_arm["sac"]} == {"0"}
    assert {r["level"] for r in by_arm["gsac_w01_noent"]} == {"0", "1"}
    phi = DelayedDiscount([0.99, 0.99]).phi(30)
    for arm, arm_rows in by_arm.items():
        for row in arm_rows:
            value, reward, entropy = (float(row[key]) for key in ("value", "reward_part", "entropy_part"))
            backup = row["backup_entropy"] == "True"
            assert backup == (arm == "sac")
            # the excess is the value less what the targets hold: rewards, and the entropy where backed up
            held = value - reward - (entropy if backup else 0.0)
            assert float(row["excess"]) == pytest.approx(held, abs=1e-9)
            # a goal pays at most 1 once: the rewards' worth is within [0, bound]
            assert 0.0 <= reward <= float(row["bound"]) + 1e-9
            if arm == "gsac_w01_noent":
                assert float(row["bound"]) == pytest.approx(phi[int(row["level"])].max())
    summary = read_rows(tmp_path / "hover" / "summary.csv")
    expected = {("sac", "0"), ("gsac_w01_noent", "0"), ("gsac_w01_noent", "1")}
    assert {(r["arm"], r["level"]) for r in summary} == expected
    assert (tmp_path / "hover" / "UMaze.png").is_file()
    assert (tmp_path / "hover" / "levels.png").is_file()  # gsac_w01_noent has two levels
    gaps = read_rows(tmp_path / "hover" / "actor_gap.csv")
    assert {(r["arm"], r["row"], r["col"]) for r in gaps} == {(r["arm"], r["row"], r["col"]) for r in rows}
    # measured models are not measured again
    before = [(tmp_path / "hover" / name).read_text() for name in ("probes.csv", "actor_gap.csv")]
    maze_hover.main(["--out", str(tmp_path), "--rollouts", "1", "--horizon", "30"])
    after = [(tmp_path / "hover" / name).read_text() for name in ("probes.csv", "actor_gap.csv")]
    assert [text.splitlines()[1:] for text in after] == [text.splitlines()[1:] for text in before]


def test_action_grid_covers_the_box():
    grid = action_grid(np.array([-1.0, -2.0]), np.array([1.0, 2.0]), 3)
    assert grid.shape == (9, 2)
    assert {tuple(a) for a in grid} == {(x, y) for x in (-1.0, 0.0, 1.0) for y in (-2.0, 0.0, 2.0)}


@pytest.mark.parametrize("algo", ["sac", "gsac"])
def test_actor_gap_is_the_criterion_at_the_grids_best_action(algo):
    kwargs = {"policy_kwargs": {"net_arch": [8]}, "learning_starts": 10, "seed": 0}
    env_id = "sb3_delayed/UMaze-v0"
    if algo == "sac":
        model = SAC("MlpPolicy", env_id, **kwargs)
    else:
        model = GSAC("MlpPolicy", env_id, delay_weights=[0.3, 0.7], **kwargs)
    model.learn(20)
    pool = maze_hover.ProbePool(env_id, {"goal_payment": "once_terminal"}, n_rollouts=1)
    rows = maze_hover.actor_gap(model, pool, points=5)
    observations = pool.reset()
    pool.close()
    assert [(r["row"], r["col"]) for r in rows] == [cell for cell, _ in pool.cells]
    grid = action_grid(model.action_space.low, model.action_space.high, 5)
    weights = [1.0] if algo == "sac" else [0.3, 0.7]

    def by_hand(observation, action):  # sum_d w_d min_j Q_{d,j}(s, a), level by level
        obs = th.as_tensor(observation[None])
        act = th.as_tensor(model.policy.scale_action(np.asarray(action, dtype=np.float32)[None]))
        with th.no_grad():
            if algo == "sac":
                levels = [min(float(q) for q in model.critic(obs, act))]
            else:
                q = model.critic(obs, act) / model._level_scales[:, None, None]
                levels = [float(q[d].min()) for d in range(2)]
        return sum(w * v for w, v in zip(weights, levels, strict=True))

    for row, observation in zip(rows, observations, strict=True):
        values = [by_hand(observation, action) for action in grid]
        assert row["best_value"] == pytest.approx(max(values), abs=1e-5)
        policy_action = [float(x) for x in row["policy_action"].split()]
        assert row["policy_value"] == pytest.approx(by_hand(observation, policy_action), abs=1e-3)
        assert row["gap"] == pytest.approx(row["best_value"] - row["policy_value"], abs=1e-5)


def test_models_that_observe_the_elapsed_step_are_refused():
    model = GSAC(
        "MlpPolicy", "sb3_delayed/UMaze-v0", criterion_origin="episode", policy_kwargs={"net_arch": [8]}
    )
    pool = maze_hover.ProbePool("sb3_delayed/UMaze-v0", {"goal_payment": "once_terminal"}, n_rollouts=1)
    with pytest.raises(ValueError, match="elapsed step"):
        maze_hover.actor_gap(model, pool, points=3)
    with pytest.raises(ValueError, match="elapsed step"):
        maze_hover.measure_model(model, pool, horizon=5, seed=0)
    pool.close()
