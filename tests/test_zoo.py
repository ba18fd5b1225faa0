"""GSAC registered with rl_zoo3: algorithm tables, option defaults, workers, plot aggregation."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rl_zoo3")

import rl_zoo3  # noqa: E402
import rl_zoo3.enjoy  # noqa: E402
import rl_zoo3.exp_manager  # noqa: E402
import rl_zoo3.hyperparams_opt  # noqa: E402
import rl_zoo3.train  # noqa: E402

from sb3_delayed import GSAC  # noqa: E402
from sb3_delayed.zoo import experiment  # noqa: E402
from sb3_delayed.zoo.plotting import aggregate_evaluations, find_envs, find_runs, load_run  # noqa: E402
from sb3_delayed.zoo.registry import register_algorithms  # noqa: E402
from sb3_delayed.zoo.tuning import convert_gsac_params, sample_gsac_params  # noqa: E402

ZOO_ALGOS = {"a2c", "ddpg", "dqn", "ppo", "sac", "td3", "ars", "crossq", "qrdqn", "tqc", "trpo", "ppo_lstm"}


def test_gsac_is_in_every_zoo_table_and_the_zoo_algorithms_stay():
    algos = register_algorithms()
    assert register_algorithms() is algos  # idempotent, same table
    for module in (rl_zoo3, rl_zoo3.train, rl_zoo3.enjoy, rl_zoo3.exp_manager):
        assert module.ALGOS["gsac"] is GSAC, module.__name__
        assert ZOO_ALGOS <= set(module.ALGOS), module.__name__
    for module in (rl_zoo3.hyperparams_opt, rl_zoo3.exp_manager):
        assert module.HYPERPARAMS_SAMPLER["gsac"] is sample_gsac_params
        assert module.HYPERPARAMS_CONVERTER["gsac"] is convert_gsac_params
        assert module.HYPERPARAMS_SAMPLER["sac"] is rl_zoo3.hyperparams_opt.sample_sac_params


def test_gym_packages_and_folder_defaults():
    assert experiment._with_gym_package(["--algo", "sac"]) == [
        "--algo",
        "sac",
        "--gym-packages",
        "sb3_delayed",
    ]
    # the user's packages are kept
    assert experiment._with_gym_package(["--gym-packages", "foo", "-n", "3"]) == [
        "--gym-packages",
        "sb3_delayed",
        "foo",
        "-n",
        "3",
    ]
    assert experiment._with_option(["--algo", "sac"], ("-f", "--folder"), "logs")[-2:] == ["-f", "logs"]
    assert experiment._with_option(["--folder=x"], ("-f", "--folder"), "logs") == ["--folder=x"]
    assert experiment._with_option(["-f", "x"], ("-f", "--folder"), "logs") == ["-f", "x"]


def test_enjoy_loads_off_policy_models_without_replay_memory():
    calls = []

    class Recorder:
        @classmethod
        def load(cls, path, **kwargs):
            calls.append((path, kwargs))

    experiment._ReplayFreeLoader(Recorder).load("model.zip", seed=3)
    experiment._ReplayFreeLoader(Recorder).load("model.zip", buffer_size=7)
    assert calls == [("model.zip", {"seed": 3, "buffer_size": 1}), ("model.zip", {"buffer_size": 7})]


def test_subprocess_workers_build_our_environments(tmp_path):
    # SubprocVecEnv workers are fresh processes: they must find sb3_delayed/... ids
    manager = experiment.train(
        [
            "--algo",
            "ppo",
            "--env",
            "sb3_delayed/Corridor-v0",
            "--vec-env",
            "subproc",
            "-n",
            "32",
            "-f",
            str(tmp_path),
            "--eval-freq",
            "-1",
            "--seed",
            "0",
            "-params",
            "n_envs:2",
            "n_steps:16",
            "batch_size:32",
            "n_epochs:1",
            "policy_kwargs:dict(net_arch=[8])",
        ]
    )
    assert manager is not None and manager.vec_env_class.__name__ == "SubprocVecEnv"
    run = tmp_path / "ppo" / "sb3_delayed-Corridor-v0_1"
    assert (run / "sb3_delayed-Corridor-v0.zip").is_file()
    assert {path.name for path in run.glob("*.monitor.csv")} == {"0.monitor.csv", "1.monitor.csv"}


def write_run(folder, timesteps, results, episodes=None):
    folder.mkdir(parents=True)
    np.savez(folder / "evaluations.npz", timesteps=np.asarray(timesteps), results=np.asarray(results))
    if episodes is not None:
        lines = ['#{"t_start": 0.0, "env_id": "Pendulum-v1"}', "r,l,t"]
        lines += [f"{r},{length},{i}.0" for i, (r, length) in enumerate(episodes)]
        (folder / "0.monitor.csv").write_text("\n".join(lines) + "\n")


def test_plot_aggregation_against_a_direct_computation(tmp_path):
    write_run(
        tmp_path / "gsac" / "Pendulum-v1_1", [10, 20, 30], [[1.0, 3.0], [2.0, 2.0], [5.0, 7.0]], [(-5, 200)]
    )
    write_run(tmp_path / "gsac" / "Pendulum-v1_2", [10, 20], [[0.0, 0.0], [4.0, 6.0]], [(-3, 200), (-1, 200)])
    write_run(tmp_path / "gsac" / "Pendulum-v1_3", [10, 20], [[10.0, 10.0], [-1.0, 1.0]])
    write_run(tmp_path / "gsac" / "Pendulum-v10_1", [10], [[100.0, 100.0]])  # another env: not mixed in
    write_run(tmp_path / "sac" / "sb3_delayed-SMaze-v0_1_0123abcd-0000-0000-0000-000000000000", [5], [[1.0]])

    assert [path.name for path in find_runs(tmp_path, "gsac", "Pendulum-v1")] == [
        "Pendulum-v1_1",
        "Pendulum-v1_2",
        "Pendulum-v1_3",
    ]
    assert len(find_runs(tmp_path, "sac", "sb3_delayed/SMaze-v0")) == 1
    assert find_envs(tmp_path, ["gsac", "sac"]) == ["Pendulum-v1", "Pendulum-v10", "sb3_delayed-SMaze-v0"]

    runs = [load_run(path, episode_window=1) for path in find_runs(tmp_path, "gsac", "Pendulum-v1")]
    timesteps, mean, std_error, median, n_runs = aggregate_evaluations(runs)
    # runs share the first two evaluations; per-run means over episodes: (2, 2), (0, 5), (10, 0)
    np.testing.assert_array_equal(timesteps, [10, 20])
    np.testing.assert_allclose(mean, [4.0, 7.0 / 3.0])
    np.testing.assert_allclose(
        std_error, [np.std([2.0, 0.0, 10.0]) / np.sqrt(3), np.std([2.0, 5.0, 0.0]) / np.sqrt(3)]
    )
    np.testing.assert_allclose(median, [2.0, 2.0])
    assert n_runs == 3
    np.testing.assert_array_equal(runs[1].train_timesteps, [200, 400])  # cumulative episode lengths
    np.testing.assert_array_equal(runs[1].train_returns, [-3, -1])
    clipped = load_run(find_runs(tmp_path, "gsac", "Pendulum-v1")[0], max_timesteps=20)
    np.testing.assert_array_equal(clipped.eval_timesteps, [10, 20])
