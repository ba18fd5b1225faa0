"""GSAC's options: validation of its arguments and the default criterion (``default_delay_weights``)."""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_delayed.discount import DelayedDiscount, check_gammas, check_weights

_DEFAULT_GAMMA = 0.99


def check_int(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def check_level_gammas(gammas: Sequence[float] | None, gamma: float, delay: int) -> list[float]:
    if gammas is None:
        return check_gammas([gamma], name="gamma").tolist() * (delay + 1)
    values = check_gammas(gammas, n_levels=delay + 1)
    if gamma != _DEFAULT_GAMMA and gamma != values[0]:
        raise ValueError(f"gamma ({gamma}) must be left at its default or equal gammas[0] ({values[0]})")
    return values.tolist()


#: In GSAC's default criterion ``Phi_0 + w_D Phi_D`` the last level carries this many times level 0's
#: discount mass: the current step keeps a weight of order ``1 / (1 + ratio)`` of SAC's (measured on the
#: five MuJoCo tasks, where the paper's one-hot ``Phi_D`` lets the action's own cost go unseen).
DEFAULT_LAST_LEVEL_MASS_RATIO = 10.0


def default_delay_weights(gammas: Sequence[float]) -> list[float]:
    """
    GSAC's default ``delay_weights`` for discounts ``gamma_0 .. gamma_D``: ``w_0 = 1``,
    ``w_D = r * prod_{1<=i<=D} (1 - gamma_i)`` with ``r = DEFAULT_LAST_LEVEL_MASS_RATIO = 10`` (level D's
    mass ``sum_t w_D Phi_D(t)`` is ten times level 0's), zeros between; ``[1.0]`` for ``D = 0`` (SAC).
    For ``D = 1`` and gammas 0.99: ``[1, 0.1]``, the criterion ``Phi_0 + 0.1 Phi_1``.
    The paper's criterion ``L_D`` is the one-hot ``[0, .., 0, 1]``.

    :param gammas: The D+1 discounts, each in (0, 1)
    :return: D+1 weights
    """
    masses = DelayedDiscount(check_gammas(gammas)).level_masses()
    weights = [0.0] * len(masses)
    weights[0] = 1.0
    if len(masses) > 1:
        # w_D m_D = ratio * m_0 with the level masses m_d; 12 digits so that gammas 0.99 give exactly 0.1
        weights[-1] = float(f"{DEFAULT_LAST_LEVEL_MASS_RATIO * masses[0] / masses[-1]:.12g}")
    return weights


def check_delay_weights(delay_weights: Sequence[float] | None, gammas: Sequence[float]) -> list[float]:
    """Validated weights for the (already validated) ``gammas``; None gives ``default_delay_weights``."""
    if delay_weights is None:
        return default_delay_weights(gammas)
    values = check_weights(delay_weights, len(gammas), name="delay_weights")
    if not np.any(values != 0.0):
        raise ValueError("delay_weights must not be all zero (the actor would have no objective)")
    return values.tolist()


#: Weight of the actor's entropy term: per step of reward (the paper) or per unit of criterion mass.
ENTROPY_SCALES = ("step", "mass")

#: The value after a termination: none (SAC's, "cut"), or an absorbing state paying its last reward on.
TERMINAL_TARGETS = ("cut", "absorbing")


#: Where the criterion's clock starts: at every state (stationary, the paper's GSAC) or at the episode start
#: (time-consistent: the elapsed step is observed and the actor maximises the shifted criterion).
CRITERION_ORIGINS = ("state", "episode")

#: The elapsed step that a time-limit-truncated episode's final observation carries (``"episode"`` only):
#: ``"next"``, its count ``n + 1``, or ``"last"``, the count ``n`` of its last step, so that the truncation's
#: bootstrap reads the critics at an elapsed step they train on (``n + 1`` at a fixed time limit never is).
TRUNCATED_ELAPSED_STEPS = ("next", "last")

#: Elapsed steps with their own actor weights under ``criterion_origin="episode"``; later steps use the
#: last row (for the default ``Phi_0 + 0.1 Phi_1`` 1% of the criterion's mass is then left on level 1).
TIME_INDEX_HORIZON = 10_000


def check_bool(value: Any, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a bool, got {value!r}")
    return bool(value)


def check_choice(value: Any, name: str, choices: Sequence[str]) -> str:
    if value not in choices:
        raise ValueError(f"{name} must be one of {tuple(choices)}, got {value!r}")
    return value


class UnsupportedSpaceError(ValueError, AssertionError):
    """An action space GSAC cannot use. Both a ``ValueError`` (with a clear message) and the
    ``AssertionError`` that SB3's ``SAC`` raises, so callers written for either catch it."""


def level_scales(gammas: Sequence[float], normalize_levels: bool) -> np.ndarray:
    """Trained units of each level: ``q_d = Q_d * scale_d`` with ``scale_d = prod_{1<=i<=d} (1 - gamma_i)``
    when normalised (every level at the scale of level 0, SAC's critic unchanged), else ones."""
    scales = np.cumprod(1.0 - np.asarray(gammas)) / (1.0 - gammas[0])
    return scales if normalize_levels else np.ones(len(gammas))


def actor_value_scale(discount: DelayedDiscount, entropy_scale: str) -> float:
    """The factor of the actor's value term ``sum_d w_d Q_d``: ``1 / M`` for ``"mass"``, with the criterion's
    mass relative to level 0 ``M = sum_d w_d m_d / m_0`` (level masses ``m_d = prod_{i<=d} 1/(1-gamma_i)``),
    so the actor maximises ``sum_d w_d Q_d / M - alpha log pi``; 1 for ``"step"``."""
    criterion_mass = discount.mass() * (1.0 - discount.gammas[0])
    if entropy_scale == "step":
        return 1.0
    if criterion_mass <= 0.0:
        raise ValueError(
            f"entropy_scale='mass' needs a positive criterion mass sum_d w_d m_d, got {criterion_mass} "
            f"for delay_weights={discount.weights.tolist()}"
        )
    return 1.0 / criterion_mass
