"""benchmarks/maze_hover.py on tiny models: the value next to a goal against its Monte-Carlo parts."""

import csv
import json

import pytest
from stable_baselines3 import SAC

from benchmarks import maze_hover
from benchmarks._common import kept_model_path, run_dir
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
    # measured models are not measured again
    before = (tmp_path / "hover" / "probes.csv").read_text()
    maze_hover.main(["--out", str(tmp_path), "--rollouts", "1", "--horizon", "30"])
    assert (tmp_path / "hover" / "probes.csv").read_text().splitlines()[1:] == before.splitlines()[1:]

