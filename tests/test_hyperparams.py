"""Shipped rl_zoo3 hyperparameter files: content, packaging, every entry builds, bad entries fail early."""

from __future__ import annotations

import argparse
import configparser
import glob
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

pytest.importorskip("rl_zoo3")

import rl_zoo3  # noqa: E402

from sb3_delayed.cli import main  # noqa: E402
from sb3_delayed.compare.arms import GSAC_ONLY_KEYS as DELAY_KEYS  # noqa: E402
from sb3_delayed.zoo import hyperparams as hp  # noqa: E402
from sb3_delayed.zoo.experiment import DelayedExperimentManager, train  # noqa: E402
from sb3_delayed.zoo.hyperparams import HyperparameterError, hyperparams_dir, shipped_config  # noqa: E402
from sb3_delayed.zoo.registry import register_algorithms  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
ENVS = [
    "Pendulum-v1",
    "Hopper-v5",
    "Walker2d-v5",
    "HalfCheetah-v5",
    "Ant-v5",
    "Humanoid-v5",
    "sb3_delayed/SMaze-v0",
    "sb3_delayed/UMaze-v0",
]
MUJOCO = ["Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5", "Humanoid-v5"]

FILE_SETS = ["", "paper/"]


def load(name: str) -> dict:
    with open(hyperparams_dir() / name) as file:
        return yaml.safe_load(file)


@pytest.mark.parametrize("prefix", FILE_SETS)
def test_gsac_and_sac_entries_differ_only_by_delay_keys(prefix):
    gsac, sac = load(f"{prefix}gsac.yml"), load(f"{prefix}sac.yml")
    assert set(gsac) == set(sac)
    assert set(ENVS) <= set(gsac)
    for env_id in gsac:
        assert DELAY_KEYS.isdisjoint(sac[env_id]), env_id
        without_delay = {key: value for key, value in gsac[env_id].items() if key not in DELAY_KEYS}
        assert without_delay == sac[env_id], env_id
        assert gsac[env_id]["delay"] == 1
        assert len(gsac[env_id]["gammas"]) == 2


def test_mujoco_entries_start_from_the_zoo_sac_settings():
    with open(Path(rl_zoo3.__file__).parent / "hyperparams" / "sac.yml") as file:
        zoo = yaml.safe_load(file)
    ours = load("sac.yml")
    for env_id in MUJOCO:
        assert ours[env_id] == zoo[env_id.replace("-v5", "-v4")], env_id


def test_paper_entries_follow_the_paper_table():
    # the paper's table: one hidden layer of 256, fixed entropy 0.2, tau 0.05, lr 3e-4, batch 256, gamma 0.99
    for algo in ("gsac", "sac"):
        for env_id, entry in load(f"paper/{algo}.yml").items():
            assert eval(entry["policy_kwargs"]) == {"net_arch": [256]}, env_id
            assert (entry["ent_coef"], entry["tau"], entry["learning_rate"]) == (0.2, 0.05, 3e-4), env_id
            assert (entry["batch_size"], entry["gamma"], entry["train_freq"], entry["gradient_steps"]) == (
                256,
                0.99,
                1,
                1,
            ), env_id
            if algo == "gsac":
                assert entry["gammas"] == [0.99, 0.99] and entry["delayed_update_ratio"] == 1
                # the paper's criterion L_1 and actor, not GSAC's defaults
                assert entry["delay_weights"] == [0.0, 1.0] and entry["entropy_scale"] == "step", env_id


def test_default_entries_leave_the_criterion_to_the_library_default():
    # gsac.yml ships GSAC's default criterion by not naming one (default_delay_weights of its gammas)
    for env_id, entry in load("gsac.yml").items():
        assert "delay_weights" not in entry, env_id


def test_every_shipped_file_is_packaged_as_data():
    config = configparser.ConfigParser()
    config.read(REPO / "setup.cfg")
    data_files = config["options.data_files"]
    packaged = set()
    for target, patterns in data_files.items():
        for pattern in patterns.replace(",", " ").split():
            for path in glob.glob(str(REPO / pattern)):
                packaged.add((target, Path(path).relative_to(REPO).as_posix()))
    shipped = {path.relative_to(REPO).as_posix() for path in (REPO / "zoo_hyperparams").rglob("*.yml")}
    assert {source for _, source in packaged} == shipped
    for target, source in packaged:
        # installed as <prefix>/share/sb3-delayed/zoo_hyperparams/..., the layout hyperparams_dir() finds
        assert target == f"share/sb3-delayed/{Path(source).parent.as_posix()}"


def test_installed_copy_is_found_without_a_source_tree(tmp_path, monkeypatch):
    installed = tmp_path / "share" / "sb3-delayed" / "zoo_hyperparams"
    (installed / "paper").mkdir(parents=True)
    for name in ("gsac.yml", "sac.yml", "paper/gsac.yml"):
        (installed / name).write_text((hyperparams_dir() / name).read_text())

    class FakeFile:
        def __init__(self, relative: str):
            self.path = Path(relative)
            self.name, self.parent = self.path.name, self.path.parent

        def locate(self):
            return tmp_path / self.path

    class FakeDistribution:
        files = [
            FakeFile("lib/sb3_delayed/__init__.py"),
            FakeFile("share/sb3-delayed/zoo_hyperparams/gsac.yml"),
        ]

    monkeypatch.setattr(hp, "_source_tree", lambda: tmp_path / "no-checkout")
    monkeypatch.setattr(hp.metadata, "distribution", lambda name: FakeDistribution())
    assert hyperparams_dir() == installed
    assert shipped_config("gsac") == str(installed / "gsac.yml")
    assert shipped_config("gsac", "paper") == str(installed / "paper" / "gsac.yml")
    assert shipped_config("ppo") is None  # the zoo's own file is used
    with pytest.raises(ValueError, match="paper"):
        shipped_config("ppo", "paper")


def build_model(tmp_path: Path, algo: str, env_id: str, config: str | None, **overrides):
    """Set up an experiment through the zoo's ExperimentManager (envs and model built, nothing stepped)."""
    manager = DelayedExperimentManager(
        argparse.Namespace(),
        algo,
        env_id,
        str(tmp_path),
        n_timesteps=1,
        eval_freq=-1,
        hyperparams=overrides or None,
        config=config,
        verbose=0,
        device="cpu",
        seed=0,
    )
    model, saved = manager.setup_experiment()
    model.env.close()
    return model, saved


@pytest.mark.parametrize("prefix", FILE_SETS)
@pytest.mark.parametrize("algo", ["gsac", "sac"])
def test_every_entry_builds_its_model(tmp_path, algo, prefix):
    algos = register_algorithms()
    config = None if prefix == "" else "paper"
    entries = load(f"{prefix}{algo}.yml")
    for env_id in ENVS:
        entry = entries[env_id]
        # a small replay memory: the buffer size is the only value not taken from the file
        model, saved = build_model(tmp_path / env_id, algo, env_id, config, buffer_size=1000)
        assert type(model) is algos[algo]
        assert model.learning_starts == entry.get("learning_starts", 100)
        assert model.lr_schedule(1.0) == entry.get("learning_rate", 3e-4)
        assert saved["n_timesteps"] == entry["n_timesteps"]
        assert model.tau == entry.get("tau", 0.005)
        if "policy_kwargs" in entry:
            assert model.policy.actor.latent_pi[0].out_features == 256
            assert len(model.policy.actor.latent_pi) == 2  # one hidden layer + activation
        if entry.get("ent_coef") == 0.2:
            assert model.ent_coef_optimizer is None and float(model.ent_coef_tensor) == pytest.approx(0.2)
        if algo == "gsac":
            assert model.delay == entry["delay"]
            assert list(model.gammas) == entry["gammas"]
            assert model.gamma == entry["gammas"][0]
    # the default entry, for any other environment
    model, _ = build_model(tmp_path / "default", algo, "MountainCarContinuous-v0", config, buffer_size=1000)
    assert type(model) is algos[algo]


def write_conf(tmp_path: Path, entry: dict) -> str:
    path = tmp_path / "bad.yml"
    path.write_text(yaml.safe_dump({"Pendulum-v1": {"n_timesteps": 100, "policy": "MlpPolicy", **entry}}))
    return str(path)


@pytest.fixture
def no_env_step(monkeypatch):
    """Any step or reset of Pendulum fails the test: bad entries must be refused before."""
    from gymnasium.envs.classic_control.pendulum import PendulumEnv

    def forbidden(*args, **kwargs):
        raise AssertionError("the environment was stepped before the hyperparameters were checked")

    monkeypatch.setattr(PendulumEnv, "step", forbidden)
    monkeypatch.setattr(PendulumEnv, "reset", forbidden)


BAD_ENTRIES = [
    ({"delay": -1}, "delay"),
    ({"delay": 1, "gammas": [0.99, 0.98, 0.97]}, "gammas"),
    ({"delay": 1, "gammas": [0.99, 1.5]}, "gammas"),
    ({"delay": 1, "delay_weights": [1.0]}, "delay_weights"),
    ({"delay": 1, "delayed_update_ratio": 0}, "delayed_update_ratio"),
    ({"delay": 1, "learning_rat": 0.001}, "learning_rat"),
    ({"critic_layout": "tangled"}, "critic_layout"),
    ({"gamma": "abc"}, "gamma must be a number"),
    ({"learning_rate": "fast"}, "learning_rate must be a number"),
]


@pytest.mark.parametrize(("entry", "parameter"), BAD_ENTRIES)
def test_bad_entry_fails_before_any_step(tmp_path, capsys, no_env_step, entry, parameter):
    conf = write_conf(tmp_path, entry)
    argv = ["--algo", "gsac", "--env", "Pendulum-v1", "-f", str(tmp_path / "logs"), "--conf-file", conf]
    with pytest.raises(HyperparameterError) as error:
        train(argv)
    message = str(error.value)
    assert "'Pendulum-v1'" in message and parameter in message and conf in message
    # the command line reports it as a usage error
    assert main(["train", *argv]) == 2
    assert parameter in capsys.readouterr().err


def test_unknown_key_suggests_the_close_name(tmp_path, no_env_step):
    conf = write_conf(tmp_path, {"delayed_update_ration": 2})
    with pytest.raises(HyperparameterError, match="did you mean 'delayed_update_ratio'"):
        train(["--algo", "gsac", "--env", "Pendulum-v1", "-f", str(tmp_path), "--conf-file", conf])


def test_bad_entry_fails_before_an_optuna_search(tmp_path, no_env_step):
    conf = write_conf(tmp_path, {"delay": 2, "gammas": [0.99, 0.98]})
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    argv = ["--algo", "gsac", "--env", "Pendulum-v1", "-f", str(tmp_path), "--conf-file", conf, "-optimize"]
    with pytest.raises(HyperparameterError, match="gammas"):
        train([*argv, "--n-trials", "2", "--storage", storage, "--study-name", "bad", "--no-optim-plots"])
    assert not (tmp_path / "study.db").exists()  # no study was created


def test_command_line_override_is_checked_too(tmp_path, no_env_step):
    argv = ["--algo", "gsac", "--env", "Pendulum-v1", "-f", str(tmp_path), "-params", "delay:-1"]
    with pytest.raises(HyperparameterError, match="delay"):
        train(argv)


def test_registered_envs_are_known():
    # the maze entries need our environments in gymnasium's registry
    for env_id in ENVS:
        assert env_id in gym.registry, env_id


@pytest.mark.parametrize("algo", ["gsac", "sac"])
def test_the_pointmaze_entry_builds_with_her(tmp_path, algo):
    # gymnasium-robotics' goal-conditioned maze (registered by importing the package, as --gym-packages does)
    import gymnasium_robotics  # noqa: F401
    from stable_baselines3 import HerReplayBuffer

    algos = register_algorithms()
    model, saved = build_model(tmp_path, algo, "PointMaze_Medium-v3", None, buffer_size=1000)
    assert type(model) is algos[algo] and isinstance(model.replay_buffer, HerReplayBuffer)
    assert saved["n_timesteps"] == 200_000 and model.learning_starts == 1000


def test_the_entrys_env_kwargs_reach_the_evaluation_env(tmp_path):
    # rl-zoo alone builds its evaluation env without the file's env_kwargs (unless given on the command line)
    conf = tmp_path / "kwargs.yml"
    entry = {"n_timesteps": 10, "policy": "MlpPolicy", "env_kwargs": {"g": 3.5}}
    conf.write_text(yaml.safe_dump({"Pendulum-v1": entry}))
    manager = DelayedExperimentManager(
        argparse.Namespace(), "sac", "Pendulum-v1", str(tmp_path), config=str(conf), n_timesteps=10
    )
    manager.setup_experiment()
    for eval_env in (False, True):
        env = manager.create_envs(1, eval_env=eval_env, no_log=True)
        assert env.get_attr("g") == [3.5], eval_env
        env.close()
    given = DelayedExperimentManager(
        argparse.Namespace(), "sac", "Pendulum-v1", str(tmp_path), config=str(conf), n_timesteps=10,
        eval_env_kwargs={"g": 7.0},
    )  # fmt: skip
    given.setup_experiment()
    assert given.create_envs(1, eval_env=True, no_log=True).get_attr("g") == [7.0]  # an explicit choice stays
