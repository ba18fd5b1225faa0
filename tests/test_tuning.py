"""Optuna tuning of GSAC through rl_zoo3: search space, converter, SQLite and multi-process studies."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

optuna = pytest.importorskip("optuna")
pytest.importorskip("rl_zoo3")

from rl_zoo3.hyperparams_opt import sample_sac_params  # noqa: E402

from sb3_delayed import GSAC  # noqa: E402
from sb3_delayed.cli import main  # noqa: E402
from sb3_delayed.zoo.tuning import (  # noqa: E402
    DELAY_CHOICES,
    DELAYED_UPDATE_RATIO_CHOICES,
    ONE_MINUS_GAMMA_RANGE,
    convert_gsac_params,
    sample_gsac_params,
)

NO_HER = {"using_her_replay_buffer": False, "her_kwargs": {}}
# a trial: 200 steps, updates from step 190, one evaluation episode at the end
TRIAL = [
    "--algo",
    "gsac",
    "--env",
    "Pendulum-v1",
    "-n",
    "200",
    "--eval-episodes",
    "1",
    "--n-evaluations",
    "1",
]
TRIAL += ["--sampler", "random", "--pruner", "none", "--no-optim-plots", "-params", "learning_starts:190"]


def sampled_trials(n_trials: int = 40):
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    samples = []

    def objective(trial):
        samples.append((sample_gsac_params(trial, 1, 1, NO_HER), trial))
        return 0.0

    study.optimize(objective, n_trials=n_trials)
    return samples


def test_sampler_is_sac_space_plus_delay_keys_and_matches_the_converter():
    samples = sampled_trials()
    assert {params["delay"] for params, _ in samples} == set(DELAY_CHOICES)
    for params, trial in samples:
        # the zoo stores trial.params; the converter must give back exactly what the sampler returned
        assert convert_gsac_params(trial.params) == params
        delay = params["delay"]
        assert len(params["gammas"]) == delay + 1 and params["gammas"][0] == params["gamma"]
        low, high = ONE_MINUS_GAMMA_RANGE
        assert all(1 - high <= gamma <= 1 - low for gamma in params["gammas"])
        for level in range(1, delay + 1):
            assert params["gammas"][level] == 1 - trial.params[f"one_minus_gamma_{level}"]
        assert params["delayed_update_ratio"] in DELAYED_UPDATE_RATIO_CHOICES
        if delay == 0:
            assert "delayed_update_ratio" not in trial.params and params["delayed_update_ratio"] == 1
        # SAC's part is rl_zoo3's own sampler on the same values
        sac_trial = optuna.trial.FixedTrial(
            {k: v for k, v in trial.params.items() if not k.startswith(("delay", "one_minus_gamma_"))}
        )
        sac_params = sample_sac_params(sac_trial, 1, 1, NO_HER)
        assert {key: params[key] for key in sac_params} == sac_params
        assert set(params) - set(sac_params) == {"delay", "gammas", "delayed_update_ratio"}


def test_gsac_accepts_every_sampled_delay():
    env = gym.make("Pendulum-v1")
    seen = set()
    for params, _ in sampled_trials():
        if params["delay"] in seen:
            continue
        seen.add(params["delay"])
        model = GSAC("MlpPolicy", env, buffer_size=1, device="cpu", **params)
        assert model.delay == params["delay"] and list(model.gammas) == params["gammas"]
    assert seen == set(DELAY_CHOICES)


def test_optimize_with_sqlite_then_train_from_a_trial(tmp_path):
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    argv = [
        "train",
        *TRIAL,
        "-f",
        str(tmp_path),
        "--seed",
        "3",
        "--storage",
        storage,
        "--study-name",
        "pendulum",
    ]
    assert main([*argv, "-optimize", "--n-trials", "2"]) == 0
    study = optuna.load_study(study_name="pendulum", storage=storage)
    assert len(study.trials) == 2
    assert all(trial.state == optuna.trial.TrialState.COMPLETE for trial in study.trials)
    assert np.isfinite([trial.value for trial in study.trials]).all()
    assert list((tmp_path / "gsac").glob("report_Pendulum-v1_2-trials-200-random-none_*.csv"))
    # --trial-id trains with that trial's hyperparameters, converted back by our converter
    trial = study.trials[1]
    assert main([*argv, "--trial-id", "1", "-n", "50", "--eval-freq", "-1"]) == 0
    run = max((tmp_path / "gsac").glob("Pendulum-v1_*"), key=lambda path: int(path.name.split("_")[1]))
    config = dict(yaml.load((run / "Pendulum-v1" / "config.yml").read_text(), Loader=yaml.UnsafeLoader))
    expected = convert_gsac_params(trial.params)
    for key in ("delay", "gammas", "delayed_update_ratio", "batch_size", "tau", "learning_rate", "gamma"):
        assert config[key] == expected[key], key


def test_two_worker_processes_share_one_journal_study(tmp_path):
    storage = str(tmp_path / "study.log")  # rl_zoo3 opens a *.log storage as an Optuna JournalStorage
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    workers = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "sb3_delayed",
                "train",
                *TRIAL,
                "-f",
                str(tmp_path / f"worker{seed}"),
                "--seed",
                str(seed),
                "-optimize",
                "--n-trials",
                "2",
                "--storage",
                storage,
                "--study-name",
                "shared",
                "--verbose",
                "0",
                "-n",
                "100",  # no update at all (learning_starts 190): the test is about the shared storage
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        for seed in (1, 2)
    ]
    outputs = [worker.communicate(timeout=300)[0] for worker in workers]
    assert [worker.returncode for worker in workers] == [0, 0], outputs
    study = optuna.load_study(
        study_name="shared",
        storage=optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(storage)),
    )
    # each worker ran 2 trials (--n-trials is per worker): 4 in the study, none lost, none twice
    assert sorted(trial.number for trial in study.trials) == [0, 1, 2, 3]
    assert len({trial._trial_id for trial in study.trials}) == 4
    assert all(trial.state == optuna.trial.TrialState.COMPLETE for trial in study.trials)
    # the two workers sampled from different seeds: their trials are not copies of each other
    assert len({tuple(sorted(trial.params.items())) for trial in study.trials}) == 4
    for seed in (1, 2):
        assert list(Path(tmp_path / f"worker{seed}" / "gsac").glob("report_*.csv"))
