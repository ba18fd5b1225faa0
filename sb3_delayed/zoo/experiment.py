"""rl_zoo3's ``train`` and ``enjoy``, run with sb3-delayed's algorithms, files and checks.

The zoo's own entry points do all the work; sb3-delayed only

- registers GSAC (:func:`~sb3_delayed.zoo.registry.register_algorithms`),
- imports ``sb3_delayed`` in the zoo's ``--gym-packages`` (so our environments are registered,
  SubprocVecEnv workers included), and makes gymnasium-robotics' joint helpers work on the installed
  MuJoCo once the zoo has imported the packages (``sb3_delayed.envs.robotics``),
- makes the shipped ``zoo_hyperparams/<algo>.yml`` the default ``--conf-file`` (``--conf-file paper``
  selects ``zoo_hyperparams/paper/<algo>.yml``),
- checks each hyperparameter entry before any environment is stepped: unknown keys when the file is
  read, refused values when the model is built (also ahead of an Optuna search, whose trials would
  otherwise be pruned one by one), with the file, the env key and the parameter in the message.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator, Sequence
from typing import Any

import rl_zoo3.enjoy
import rl_zoo3.train
from rl_zoo3.exp_manager import ExperimentManager
from stable_baselines3.common.vec_env import VecEnv

from sb3_delayed.envs.robotics import patch_if_imported
from sb3_delayed.zoo.hyperparams import (
    HyperparameterError,
    check_hyperparameter_names,
    check_hyperparameter_values,
    constructor_parameters,
    shipped_config,
)
from sb3_delayed.zoo.registry import delayed_algorithms, register_algorithms

GYM_PACKAGE = "sb3_delayed"


class DelayedExperimentManager(ExperimentManager):
    """
    rl_zoo3's ``ExperimentManager`` with sb3-delayed's default hyperparameter files and early checks.

    Same arguments as the zoo's class; ``config`` may be ``None`` (shipped ``<algo>.yml`` if there is
    one, else the zoo's file) or ``"paper"`` (shipped ``paper/<algo>.yml``).
    """

    #: the manager of the last experiment set up (lets callers find the save path)
    last_instance: DelayedExperimentManager | None = None

    def __init__(self, *args: Any, config: str | None = None, **kwargs: Any):
        algo = kwargs["algo"] if "algo" in kwargs else args[1]
        if config is None or config == "paper":
            config = shipped_config(algo, config) or config
        patch_if_imported()  # the zoo has imported --gym-packages by now; gymnasium-robotics may need it
        super().__init__(*args, config=config, **kwargs)
        if self.args is not None:
            # record the file actually read in args.yml
            self.args.conf_file = self.config
        #: the hyperparameters of the run, as saved in config.yml (set when the experiment is set up)
        self.saved_config: dict[str, Any] = {}
        DelayedExperimentManager.last_instance = self

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        # rl-zoo gives the evaluation env the entry's ``env_kwargs`` only when --env-kwargs is also on the
        # command line: with them in the hyperparameter file alone, it evaluates on the default env
        if eval_env and self._eval_env_kwargs_args is None:
            self.eval_env_kwargs = self.env_kwargs
        return super().create_envs(n_envs, eval_env=eval_env, no_log=no_log)

    def _entry_name(self) -> str:
        return f"{self.config}: entry {self.env_name.gym_id!r}"

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        hyperparams, saved_hyperparams = super().read_hyperparameters()
        algo_class = rl_zoo3.train.ALGOS[self.algo]
        check_hyperparameter_names(self.algo, algo_class, self.env_name.gym_id, hyperparams, self.config)
        check_hyperparameter_values(self.algo, algo_class, self.env_name.gym_id, hyperparams, self.config)
        return hyperparams, saved_hyperparams

    def setup_experiment(self):  # type: ignore[no-untyped-def]
        try:
            return super().setup_experiment()
        except HyperparameterError:
            raise
        except (ValueError, TypeError) as error:
            message = f"{self._entry_name()}: {self.algo} could not be set up: {error}"
            raise HyperparameterError(message) from error

    def _save_config(self, saved_hyperparams: dict[str, Any]) -> None:
        self.saved_config = dict(saved_hyperparams)
        super()._save_config(saved_hyperparams)

    def _preprocess_action_noise(
        self, hyperparams: dict[str, Any], saved_hyperparams: dict[str, Any], env: VecEnv
    ) -> dict[str, Any]:
        hyperparams = super()._preprocess_action_noise(hyperparams, saved_hyperparams, env)
        if self.optimize_hyperparameters and not self.continue_training:
            self._check_model_builds(hyperparams, env)
        return hyperparams

    def _check_model_builds(self, hyperparams: dict[str, Any], env: VecEnv) -> None:
        """Build (and drop) the model of the entry, so a refused value fails before the first trial."""
        algo_class = rl_zoo3.train.ALGOS[self.algo]
        kwargs = dict(hyperparams)
        if "buffer_size" in constructor_parameters(algo_class):
            kwargs["buffer_size"] = 1  # no replay memory for a check
        algo_class(env=env, verbose=0, device="cpu", **kwargs)


@contextlib.contextmanager
def _patched(module: Any, name: str, value: Any) -> Iterator[None]:
    original = getattr(module, name)
    setattr(module, name, value)
    try:
        yield
    finally:
        setattr(module, name, original)


@contextlib.contextmanager
def _command_line(program: str, argv: Sequence[str]) -> Iterator[None]:
    original = sys.argv
    sys.argv = [program, *argv]
    try:
        yield
    finally:
        sys.argv = original


def _with_option(argv: list[str], flags: Sequence[str], value: str) -> list[str]:
    """Append ``flags[0] value`` unless one of ``flags`` is already given."""
    if any(arg in flags or arg.startswith(tuple(f"{flag}=" for flag in flags)) for arg in argv):
        return argv
    return [*argv, flags[0], value]


def _with_gym_package(argv: list[str]) -> list[str]:
    """Add ``sb3_delayed`` to ``--gym-packages`` (keeping the user's packages)."""
    if "--gym-packages" in argv:
        position = argv.index("--gym-packages") + 1
        return [*argv[:position], GYM_PACKAGE, *argv[position:]]
    return [*argv, "--gym-packages", GYM_PACKAGE]


def train(argv: Sequence[str]) -> DelayedExperimentManager | None:
    """
    rl_zoo3's ``train`` with GSAC registered (every zoo flag works).

    :param argv: the zoo's train arguments, e.g. ``["--algo", "gsac", "--env", "Pendulum-v1"]``
    :return: the experiment manager of the run (its ``save_path`` holds the model and the zoo's files)
    """
    register_algorithms()
    argv = _with_gym_package(list(argv))
    DelayedExperimentManager.last_instance = None
    with _patched(rl_zoo3.train, "ExperimentManager", DelayedExperimentManager):
        with _command_line("sb3-delayed train", argv):
            rl_zoo3.train.train()
    return DelayedExperimentManager.last_instance


class _ReplayFreeLoader:
    """``load`` of an off-policy algorithm without its replay memory (what enjoy does for SAC)."""

    def __init__(self, algo_class: type):
        self.algo_class = algo_class

    def load(self, path: str, **kwargs: Any) -> Any:
        kwargs.setdefault("buffer_size", 1)
        return self.algo_class.load(path, **kwargs)


def enjoy(argv: Sequence[str]) -> None:
    """
    rl_zoo3's ``enjoy`` with GSAC registered. ``-f`` defaults to ``logs`` (the train default).

    :param argv: the zoo's enjoy arguments, e.g. ``["--algo", "gsac", "--env", "Pendulum-v1", "--no-render"]``
    """
    algos = register_algorithms()
    argv = _with_option(_with_gym_package(list(argv)), ("-f", "--folder"), "logs")
    # the zoo skips the replay memory of the off-policy algorithms it lists by name; do the same for ours
    loaders = {**algos, **{name: _ReplayFreeLoader(cls) for name, cls in delayed_algorithms().items()}}
    make_test_env = rl_zoo3.enjoy.create_test_env

    def create_test_env(*args: Any, **kwargs: Any) -> VecEnv:
        patch_if_imported()  # after the zoo imported --gym-packages, before it makes the env
        return make_test_env(*args, **kwargs)

    with _patched(rl_zoo3.enjoy, "ALGOS", loaders), _patched(
        rl_zoo3.enjoy, "create_test_env", create_test_env
    ):
        with _command_line("sb3-delayed enjoy", argv):
            rl_zoo3.enjoy.enjoy()
