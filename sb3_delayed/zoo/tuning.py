"""Optuna search space of GSAC for rl_zoo3's ``-optimize``.

GSAC's space is SAC's (rl_zoo3's ``sample_sac_params``: gamma, batch size, learning rate, train
frequency, tau, network size) plus the delay keys:

- ``delay`` D in {0, 1, 2, 3};
- one extra discount per level, ``gamma_d = 1 - one_minus_gamma_d`` (log-uniform like SAC's gamma),
  with ``gamma_0`` SAC's sampled ``gamma``;
- ``delayed_update_ratio`` in {1, 2, 4} (only when D >= 1).

The zoo keeps the *raw* sampled values (``trial.params``) in the study; :func:`convert_gsac_params`
turns them back into GSAC arguments (the zoo's ``HYPERPARAMS_CONVERTER`` contract, used by
``--trial-id``), and :func:`sample_gsac_params` returns exactly that conversion.
"""

from __future__ import annotations

from typing import Any

import optuna
from rl_zoo3.hyperparams_opt import convert_offpolicy_params, sample_sac_params

DELAY_CHOICES = (0, 1, 2, 3)
DELAYED_UPDATE_RATIO_CHOICES = (1, 2, 4)
ONE_MINUS_GAMMA_RANGE = (0.0001, 0.03)  # the range of rl_zoo3's SAC sampler for gamma_0


def _extra_discount_name(level: int) -> str:
    return f"one_minus_gamma_{level}"


def _is_delay_key(name: str) -> bool:
    return name in ("delay", "delayed_update_ratio") or (
        name.startswith("one_minus_gamma_") and name.removeprefix("one_minus_gamma_").isdigit()
    )


def _convert_delay_params(raw: dict[str, Any], gamma: float) -> dict[str, Any]:
    """Raw delay values of a trial -> ``delay``, ``gammas`` and ``delayed_update_ratio`` of GSAC."""
    delay = int(raw["delay"])
    gammas = [float(gamma)] + [1.0 - float(raw[_extra_discount_name(level)]) for level in range(1, delay + 1)]
    return {"delay": delay, "gammas": gammas, "delayed_update_ratio": int(raw.get("delayed_update_ratio", 1))}


def convert_gsac_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    Convert the raw values of a GSAC trial (``trial.params``) into GSAC keyword arguments.

    :param sampled_params: raw sampled values, SAC's and the delay keys
    :return: SAC's converted hyperparameters plus ``delay``, ``gammas`` and ``delayed_update_ratio``
    """
    sac_params = {name: value for name, value in sampled_params.items() if not _is_delay_key(name)}
    delay_params = {name: value for name, value in sampled_params.items() if _is_delay_key(name)}
    hyperparams = convert_offpolicy_params(sac_params)
    hyperparams.update(_convert_delay_params(delay_params, gamma=hyperparams["gamma"]))
    return hyperparams


def sample_gsac_params(
    trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]
) -> dict[str, Any]:
    """
    Sampler for GSAC hyperparameters (rl_zoo3 ``HYPERPARAMS_SAMPLER`` signature).

    :param trial: the Optuna trial
    :param n_actions: dimension of the action space
    :param n_envs: number of environments
    :param additional_args: the zoo's extra sampler arguments (HER settings)
    :return: GSAC keyword arguments
    """
    hyperparams = sample_sac_params(trial, n_actions, n_envs, additional_args)
    delay = trial.suggest_categorical("delay", list(DELAY_CHOICES))
    raw: dict[str, Any] = {"delay": delay}
    for level in range(1, delay + 1):
        name = _extra_discount_name(level)
        raw[name] = trial.suggest_float(name, *ONE_MINUS_GAMMA_RANGE, log=True)
    if delay > 0:
        raw["delayed_update_ratio"] = trial.suggest_categorical(
            "delayed_update_ratio", list(DELAYED_UPDATE_RATIO_CHOICES)
        )
    delay_hyperparams = _convert_delay_params(raw, gamma=hyperparams["gamma"])
    trial.set_user_attr("gammas", delay_hyperparams["gammas"])
    hyperparams.update(delay_hyperparams)
    return hyperparams
