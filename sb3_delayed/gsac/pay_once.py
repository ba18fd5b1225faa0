"""The pay-once warning: a stationary criterion that rises postpones a reward paid once at the episode's end.

SPEC section 8: under a stationary GSAC whose weights ``eta(t)`` rise, a reward that a termination pays
once looks better the later it comes. ``GSAC.train`` reads the transitions stored since its last call
(``terminal_rewards``) and warns once, with ``pay_once_message``, at the first such reward.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer


def terminal_rewards(buffer: ReplayBuffer, start: int | None) -> tuple[np.ndarray, int] | None:
    """The non-zero rewards of transitions that ended their episode by termination (not by a time limit),
    stored from row ``start`` up to the buffer's position, and that position (where to look next time).

    None when there is nothing to check: ``start`` is None, or the buffer lacks SB3's fields."""
    if start is None or not all(hasattr(buffer, name) for name in ("pos", "rewards", "dones", "timeouts")):
        return None
    end = buffer.pos
    rows = np.r_[start:end] if end >= start else np.r_[start : buffer.buffer_size, 0:end]
    terminal = buffer.dones[rows] * (1.0 - buffer.timeouts[rows])  # (rows, n_envs)
    rewards = buffer.rewards[rows]
    return rewards[(terminal != 0.0) & (rewards != 0.0)], end


def pay_once_message(reward: float, eta: np.ndarray, time_limit: int | None) -> str:
    """The warning for a terminal ``reward`` under the criterion's weights ``eta`` (``eta[t]``, t >= 0),
    naming where they peak and, when the env's ``time_limit`` ends the episode first, its last step."""
    peak = int(np.argmax(eta >= eta.max() * (1.0 - 1e-12)))  # the first of tied maxima
    rise = f"until step {peak} ({eta[peak] / eta[0]:.3g} times its weight at step 0"
    if time_limit is not None and time_limit <= peak:  # the env ends the episode before the peak
        rise += f"; {eta[time_limit - 1] / eta[0]:.3g} times at the last step of the time limit, {time_limit}"
    effect = (
        "a reward paid once at the end looks better the later it comes, so a stationary GSAC may postpone it"
        if reward > 0
        else "a penalty paid once at the end weighs more the later it comes, so a stationary GSAC may hurry "
        "into it"
    )
    return (
        f"GSAC: an episode ended by termination with reward {reward:.4g}, and the criterion rises {rise}): "
        f"{effect}. criterion_origin='episode' counts the criterion from the episode start up to its end, "
        "time limit included: the one GSAC option measured to arrive on the terminating mazes (late, where "
        "the criterion weighs the arrival most). SAC with the time left observed (rl-zoo's "
        "TimeFeatureWrapper) and the time limit as the end (handle_timeout_termination=False) arrived there "
        "as often and sooner (docs: 'Which criterion for which task')."
    )
