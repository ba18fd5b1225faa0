"""The ``sb3-delayed`` command line: train, enjoy and plot on tiny budgets, help and errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rl_zoo3")

from sb3_delayed import GSAC  # noqa: E402
from sb3_delayed.cli import main  # noqa: E402
from sb3_delayed.zoo.hyperparams import hyperparams_dir  # noqa: E402

ENV = "Pendulum-v1"
STEPS = 300
# a tiny run: 300 steps, 50 updates of small networks, evaluations at 100, 200 and 300 steps
TINY = ["-n", str(STEPS), "--eval-freq", "100", "--eval-episodes", "1", "--seed", "0", "--verbose", "0"]
TINY_PARAMS = ["-params", "learning_starts:250", "policy_kwargs:dict(net_arch=[32])"]


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("logs")
    for algo in ("gsac", "sac"):
        assert main(["train", "--algo", algo, "--env", ENV, "-f", str(folder), *TINY, *TINY_PARAMS]) == 0
    return folder


@pytest.mark.parametrize("algo", ["gsac", "sac"])
def test_train_writes_the_model_and_the_zoo_files(logs, algo):
    run = logs / algo / f"{ENV}_1"
    for name in (f"{ENV}.zip", "best_model.zip", "evaluations.npz", "0.monitor.csv"):
        assert (run / name).is_file(), name
    for name in ("config.yml", "args.yml", "command.txt"):
        assert (run / ENV / name).is_file(), name
    config = dict(yaml.load((run / ENV / "config.yml").read_text(), Loader=yaml.UnsafeLoader))
    args = dict(yaml.load((run / ENV / "args.yml").read_text(), Loader=yaml.UnsafeLoader))
    # defaults: the shipped file, our environments imported in workers
    assert args["conf_file"] == str(hyperparams_dir() / f"{algo}.yml")
    assert "sb3_delayed" in args["gym_packages"]
    assert config["learning_rate"] == 1e-3  # the shipped Pendulum entry
    assert config["learning_starts"] == 250  # the -params override
    with np.load(run / "evaluations.npz") as evaluations:
        np.testing.assert_array_equal(evaluations["timesteps"], [100, 200, 300])
    if algo == "gsac":
        assert (config["delay"], config["gammas"]) == (1, [0.99, 0.99])
        model = GSAC.load(run / f"{ENV}.zip", buffer_size=1)
        assert model.delay == 1 and list(model.gammas) == [0.99, 0.99]
        assert model.num_timesteps == STEPS


@pytest.mark.parametrize("algo", ["gsac", "sac"])
def test_enjoy_replays_the_trained_agent(logs, algo, capsys):
    argv = [
        "enjoy",
        "--algo",
        algo,
        "--env",
        ENV,
        "-f",
        str(logs),
        "-n",
        "210",
        "--no-render",
        "--deterministic",
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert f"Loading {logs / algo / f'{ENV}_1' / f'{ENV}.zip'}" in out
    assert "Episode Length 200" in out and "Mean reward" in out


def test_plot_writes_a_png(logs, tmp_path, capsys):
    output = tmp_path / "curves.png"
    assert main(["plot", "-f", str(logs), "-e", ENV, "-o", str(output)]) == 0
    assert output.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = capsys.readouterr().out
    assert "gsac" in out and "sac" in out and "Saved" in out


def test_plot_without_runs_fails_clearly(tmp_path, capsys):
    assert main(["plot", "-f", str(tmp_path)]) == 2  # a FileNotFoundError, told in one line
    error = capsys.readouterr().err.strip()
    assert "no run" in error and len(error.splitlines()) == 1


def test_help_and_usage_errors(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(f"  {command} " in out for command in ("train", "enjoy", "plot", "demo"))
    assert main([]) == 2
    assert main(["fly"]) == 2
    assert "unknown command 'fly'" in capsys.readouterr().err
    # the zoo's own parser: gsac is a valid --algo choice, next to the zoo's algorithms
    assert main(["train", "--help"]) == 0
    assert "gsac" in capsys.readouterr().out
    assert main(["train", "--algo", "nope"]) == 2


def test_python_dash_m_runs_the_command_line():
    result = subprocess.run(
        [sys.executable, "-m", "sb3_delayed", "--help"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0 and "sb3-delayed" in result.stdout


def corridor_successes_by_walking(corridor, policy: np.ndarray) -> np.ndarray:
    """Independent success mask: follow the deterministic policy from every cell for n_states steps."""
    n_states = corridor.n_states
    next_state = np.array([[corridor.next_state(s, a) for a in range(2)] for s in range(n_states)])
    cells = np.arange(n_states)
    for _ in range(n_states):
        cells = next_state[cells, policy[cells]]
    return cells == n_states - 1


def test_demo_trains_evaluates_solves_and_plots(tmp_path, capsys):
    from sb3_delayed.zoo.demo import demo_main

    argv = ["--full", "-n", "150", "--eval-episodes", "1", "--training-evals", "1"]
    argv += ["-o", str(tmp_path / "demo")]
    result = demo_main([*argv, "-f", str(tmp_path / "logs")])
    out = capsys.readouterr().out
    # trained through `train` (the zoo's files), evaluated, mean return printed
    assert (result.save_path / f"{ENV}.zip").is_file() and (result.save_path / ENV / "config.yml").is_file()
    assert GSAC.load(result.save_path / f"{ENV}.zip", buffer_size=1).num_timesteps == 150
    assert f"GSAC mean return over 1 episodes: {result.mean_return:.1f}" in out
    assert -200 * 16.3 <= result.mean_return <= 0  # Pendulum's reward per step lies in [-16.3, 0]
    # stock SAC: same steps and seed, the shipped sac.yml, evaluated on the same episodes
    from stable_baselines3 import SAC

    assert result.sac_save_path.parent == tmp_path / "logs" / "sac"
    assert result.save_path.parent == tmp_path / "logs" / "gsac"
    sac = SAC.load(result.sac_save_path / f"{ENV}.zip", buffer_size=1)
    assert type(sac) is SAC and sac.num_timesteps == 150 and sac.seed == 0
    sac_config = (result.sac_save_path / ENV / "args.yml").read_text()
    assert "zoo_hyperparams/sac.yml" in sac_config.replace("\\", "/")
    assert f"SAC mean return over 1 episodes: {result.sac_mean_return:.1f}" in out
    assert -200 * 16.3 <= result.sac_mean_return <= 0
    assert f"random actions on the same episodes: {result.random_mean_return:.1f}" in out
    # corridor: geometric D = 0 against delayed D = 5, success rates printed and checked by walking
    geometric, delayed = result.corridor
    assert (geometric.delay, delayed.delay) == (0, 5)
    from sb3_delayed.envs.corridor import CorridorEnv

    corridor = CorridorEnv()
    for solution in result.corridor:
        walked = corridor_successes_by_walking(corridor, solution.policy)
        np.testing.assert_array_equal(solution.success, walked)
        assert solution.success_rate == walked.mean()
        assert f"D = {solution.delay} " in out and f"success rate {solution.success_rate:.4f}" in out
    assert delayed.success_rate > geometric.success_rate  # the delayed criterion crosses the penalty zone
    summary = (tmp_path / "demo" / "full_summary.txt").read_text()
    assert f"D = 5: success rate {delayed.success_rate:.4f}" in summary and "wall time" in summary
    gsac_text = "GSAC (D = 1, gammas = [0.99, 0.99], delay_weights = [1.0, 0.1])"  # the default criterion
    assert f"{gsac_text} on {ENV}, 150 steps, seed 0" in summary
    assert f"episodes {result.mean_return:.1f} +/- {result.std_return:.1f}" in summary
    assert f"SAC on {ENV}, 150 steps, seed 0" in summary
    assert f"episodes {result.sac_mean_return:.1f} +/- {result.sac_std_return:.1f}" in summary
    assert sorted(path.name for path in result.figures) == ["corridor.png", "pendulum_gsac_vs_sac.png"]
    assert sorted(path.name for path in (tmp_path / "demo").iterdir()) == [
        "corridor.png",
        "full_summary.txt",
        "pendulum_gsac_vs_sac.png",
    ]
    for path in result.figures:
        assert path.parent == tmp_path / "demo" and path.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "arguments, expected",
    [
        (["train", "--algo", "gsac", "--env", "NoSuchEnv-v0"], "NoSuchEnv-v0 not found in gym registry"),
        (["train", "--algo", "gsac", "--env", "Pendulum-v1", "-params", "delay:-1"], "delay must be >= 0"),
    ],
    ids=["unknown-env", "refused-hyperparameter"],
)
def test_bad_input_is_one_line_not_a_traceback(arguments, expected, tmp_path, capsys):
    assert main([*arguments, "-n", "10", "-f", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("sb3-delayed train: error:")]
    assert len(lines) == 1 and expected in lines[0], err
    assert "Traceback" not in err
