"""Registration of sb3-delayed's algorithms with rl_zoo3 (no fork of the zoo).

As the zoo documents for SBX, the algorithm classes are added to ``rl_zoo3.ALGOS`` and to every zoo
module that holds its own reference to that table; the Optuna sampler and its converter go to
``HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``. After :func:`register_algorithms`, the zoo's own
``train()`` and ``enjoy()`` know ``--algo gsac`` with all their flags.
"""

from __future__ import annotations

import importlib
import sys

from stable_baselines3.common.base_class import BaseAlgorithm

# zoo modules that import ALGOS by name; they are imported here so that none misses the new entries
_ZOO_MODULES = ("rl_zoo3", "rl_zoo3.utils", "rl_zoo3.exp_manager", "rl_zoo3.train", "rl_zoo3.enjoy")


def delayed_algorithms() -> dict[str, type[BaseAlgorithm]]:
    """
    The algorithms sb3-delayed adds to the zoo.

    :return: zoo name -> algorithm class
    """
    from sb3_delayed.gsac import GSAC

    return {"gsac": GSAC}


def register_algorithms() -> dict[str, type[BaseAlgorithm]]:
    """
    Add GSAC to rl_zoo3 (algorithm table, Optuna sampler and converter). Idempotent.

    :return: the zoo's algorithm table, with every zoo algorithm and ``gsac``
    """
    from sb3_delayed.zoo.tuning import convert_gsac_params, sample_gsac_params

    for name in _ZOO_MODULES:
        importlib.import_module(name)
    importlib.import_module("rl_zoo3.hyperparams_opt")

    algorithms = delayed_algorithms()
    # every loaded zoo module holding an algorithm table (the same dict, or a copy in older zoo versions)
    for module_name, module in list(sys.modules.items()):
        if module_name.split(".")[0] == "rl_zoo3" and isinstance(getattr(module, "ALGOS", None), dict):
            module.ALGOS.update(algorithms)
    for module_name in ("rl_zoo3.hyperparams_opt", "rl_zoo3.exp_manager"):
        module = sys.modules[module_name]
        module.HYPERPARAMS_SAMPLER["gsac"] = sample_gsac_params
        module.HYPERPARAMS_CONVERTER["gsac"] = convert_gsac_params
    return sys.modules["rl_zoo3"].ALGOS
