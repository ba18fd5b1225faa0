"""rl_zoo3 integration: GSAC as a zoo algorithm, shipped hyperparameters, Optuna search space, plots.

Importing this module does not touch the zoo; :func:`register_algorithms` (called by the
``sb3-delayed`` command line) adds GSAC to it.
"""

from sb3_delayed.zoo.hyperparams import HyperparameterError, hyperparams_dir, shipped_config
from sb3_delayed.zoo.registry import register_algorithms

__all__ = ["HyperparameterError", "hyperparams_dir", "register_algorithms", "shipped_config"]
