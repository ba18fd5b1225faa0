"""The hyperparameter files shipped with sb3-delayed and the checks run on them before training.

The files live in the top-level ``zoo_hyperparams/`` folder of the source tree. A wheel installs them
as data files (``<prefix>/share/sb3-delayed/zoo_hyperparams``); :func:`hyperparams_dir` finds them in
either place.
"""

from __future__ import annotations

import difflib
import inspect
from importlib import metadata
from pathlib import Path
from typing import Any

# Keys rl_zoo3's ExperimentManager consumes itself: they never reach the model constructor.
ZOO_KEYS = frozenset(
    {
        "n_timesteps",
        "n_envs",
        "normalize",
        "env_kwargs",
        "monitor_kwargs",
        "frame_stack",
        "env_wrapper",
        "vec_env_wrapper",
        "callback",
        "noise_type",
        "noise_std",
    }
)

# Name of the shipped file set selected with ``--conf-file paper``.
PAPER_CONFIG = "paper"

_DIST_NAME = "sb3-delayed"
_FOLDER = "zoo_hyperparams"


class HyperparameterError(ValueError):
    """A hyperparameter file entry the algorithm refuses (raised before any environment step)."""


def _source_tree() -> Path:
    return Path(__file__).resolve().parents[2] / _FOLDER


def hyperparams_dir() -> Path:
    """
    Folder of the shipped hyperparameter files.

    :return: the ``zoo_hyperparams`` folder of the source tree (checkout or editable install), or the
        copy installed with the package's data files
    :raises FileNotFoundError: if neither exists (broken installation)
    """
    source_tree = _source_tree()
    if (source_tree / "gsac.yml").is_file():
        return source_tree
    try:
        files = metadata.distribution(_DIST_NAME).files or []
    except metadata.PackageNotFoundError:
        files = []
    for file in files:
        if file.name == "gsac.yml" and file.parent.name == _FOLDER:
            return Path(str(file.locate())).resolve().parent
    raise FileNotFoundError(
        f"The hyperparameter files of {_DIST_NAME} ({_FOLDER}/gsac.yml) are neither in the source tree nor "
        "among the installed data files: reinstall the package."
    )


def shipped_config(algo: str, config: str | None = None) -> str | None:
    """
    Path of the shipped hyperparameter file for ``algo``.

    :param algo: zoo name of the algorithm (``"gsac"``, ``"sac"``, ...)
    :param config: ``None`` for the default file ``<algo>.yml``, ``"paper"`` for ``paper/<algo>.yml``
    :return: the path, or ``None`` if no such file is shipped (the zoo's own file is then used)
    :raises ValueError: if ``config="paper"`` is asked for an algorithm without a paper file
    """
    if config == PAPER_CONFIG:
        path = hyperparams_dir() / PAPER_CONFIG / f"{algo}.yml"
        if not path.is_file():
            raise ValueError(f"--conf-file paper: the paper's settings exist for gsac and sac, not {algo!r}")
        return str(path)
    path = hyperparams_dir() / f"{algo}.yml"
    return str(path) if path.is_file() else None


def constructor_parameters(algo_class: type) -> set[str]:
    """
    Keyword arguments accepted by ``algo_class(...)``.

    Follows ``**kwargs`` up the class hierarchy (GSAC passes its extra arguments on to SAC) and stops at
    the first ``__init__`` without ``**kwargs``.

    :param algo_class: an SB3 algorithm class
    :return: the parameter names
    """
    named = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    names = {p.name for p in _constructor_chain(algo_class) if p.kind in named}
    names.discard("self")
    return names


def _constructor_chain(algo_class: type) -> list[inspect.Parameter]:
    """The parameters of the ``__init__`` methods up ``algo_class``'s hierarchy, the nearest class first,
    following ``**kwargs`` up to the first ``__init__`` without them."""
    chain: list[inspect.Parameter] = []
    for cls in algo_class.__mro__:
        if "__init__" not in vars(cls):
            continue
        parameters = list(inspect.signature(vars(cls)["__init__"]).parameters.values())
        chain += parameters
        if not any(p.kind is p.VAR_KEYWORD for p in parameters):
            break
    return chain


def check_hyperparameter_names(
    algo: str, algo_class: type, env_id: str, hyperparams: dict[str, Any], config: str
) -> None:
    """
    Refuse a hyperparameter entry with a key that neither the zoo nor the algorithm knows.

    :param algo: zoo name of the algorithm
    :param algo_class: the algorithm class
    :param env_id: environment key of the entry
    :param hyperparams: the entry (after ``-params`` overrides)
    :param config: file the entry came from (for the message)
    :raises HyperparameterError: naming the file, the env key and the unknown key
    """
    accepted = (constructor_parameters(algo_class) | ZOO_KEYS) - {"env"}
    for key in hyperparams:
        if key not in accepted:
            close = difflib.get_close_matches(key, sorted(accepted), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise HyperparameterError(
                f"{config}: entry {env_id!r}: unknown hyperparameter {key!r} for {algo}{hint}"
            )


# keys whose value rl_zoo3 may give as a schedule string ("lin_0.001", parsed by its ExperimentManager)
_SCHEDULE_KEYS = frozenset({"learning_rate", "clip_range", "clip_range_vf", "delta_std"})


def constructor_defaults(algo_class: type) -> dict[str, Any]:
    """
    Default values of the keyword arguments of ``algo_class(...)`` that have one (the first class of the
    hierarchy that names an argument gives its default; see :func:`constructor_parameters`).

    :param algo_class: an SB3 algorithm class
    :return: parameter name -> default
    """
    defaults: dict[str, Any] = {}
    for p in _constructor_chain(algo_class):
        if p.default is not p.empty:
            defaults.setdefault(p.name, p.default)
    return defaults


def check_hyperparameter_values(
    algo: str, algo_class: type, env_id: str, hyperparams: dict[str, Any], config: str
) -> None:
    """
    Refuse a text value for an argument whose default is a number or a boolean (e.g. ``gamma=abc``), but
    for rl-zoo's schedule strings (``learning_rate: lin_0.001``).

    :param algo: zoo name of the algorithm
    :param algo_class: the algorithm class
    :param env_id: environment key of the entry
    :param hyperparams: the entry (after overrides)
    :param config: file the entry came from (for the message)
    :raises HyperparameterError: naming the file, the env key, the key and the value
    """
    defaults = constructor_defaults(algo_class)
    for key, value in hyperparams.items():
        default = defaults.get(key)
        if not isinstance(value, str) or not isinstance(default, (bool, int, float)):
            continue
        if key in _SCHEDULE_KEYS and value.startswith("lin_"):
            continue
        kind = "true or false" if isinstance(default, bool) else "a number"
        raise HyperparameterError(
            f"{config}: entry {env_id!r}: {key} must be {kind} for {algo} "
            f"(default {default!r}), got {value!r}"
        )

