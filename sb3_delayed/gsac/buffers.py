"""Delayed n-step replay: exact multi-level n-step targets from the ordinary replay storage.

Shift identity (the n-step form of the level Bellman equations). For the criterion ``e_d`` (level d)
and a window of k steps,

    Q_d(s_0, a_0) = sum_{t<k} Phi_d(t) r_t + (1 - terminated_k) * sum_{i<=d} (Gamma^k)[i, d] * V_i(s_k)

because ``<1, Gamma^t e_d> = Phi_d(t)`` and ``f^k(e_d)`` has weights ``Gamma^k e_d``. The buffer
stores transitions exactly like SB3's ``ReplayBuffer`` (memory does not depend on the delay) and
computes, at sampling time, per level d the delayed reward ``sum_{t<k} Phi_d(t) r_t`` and the
bootstrap weights ``(Gamma^k)[:, d]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import torch as th
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.vec_env import VecNormalize

from sb3_delayed.discount import DelayedDiscount


class DelayedReplayBufferSamples(NamedTuple):
    """A replay batch with per-level n-step quantities.

    ``rewards`` and ``discounts`` keep SB3's n-step meaning for level 0 (``gamma_0``-discounted sum,
    ``gamma_0^k``); ``level_rewards[b, d] = sum_{t<k} Phi_d(t) r_t``,
    ``bootstrap_weights[b, i, d] = (Gamma^k)[i, d]`` and ``absorbing_terms[b, d]``: what level d gains when
    the window's termination enters an absorbing state paying ``(1 - gamma_0) r_{k-1}`` at every step from
    step ``k-1`` on (``GSAC(terminal_targets="absorbing")``; zero for level 0).
    """

    observations: th.Tensor
    actions: th.Tensor
    next_observations: th.Tensor
    dones: th.Tensor
    rewards: th.Tensor
    discounts: th.Tensor
    level_rewards: th.Tensor
    bootstrap_weights: th.Tensor
    absorbing_terms: th.Tensor


class DelayedNStepReplayBuffer(ReplayBuffer):
    """
    Replay buffer sampling n-step windows for the D+1 levels of a delayed geometric discount.

    A window starting at a stored transition has ``k = n_steps`` steps, or ends earlier at the
    first termination (no bootstrap) or truncation (bootstrap from that state) of its episode.
    Windows never run past the newest transition, nor across environments.

    :param buffer_size: Max number of elements in the buffer
    :param observation_space: Observation space
    :param action_space: Action space
    :param device: PyTorch device
    :param n_envs: Number of parallel environments
    :param optimize_memory_usage: Not supported (must be False)
    :param handle_timeout_termination: Treat time-limit truncations as non-terminal (bootstrap)
    :param n_steps: Window length ``n >= 1``
    :param gammas: The D+1 discounts ``gamma_0 .. gamma_D``
    """

    def __init__(self, *args: Any, n_steps: int = 3, gammas: Sequence[float] = (0.99,), **kwargs: Any):
        super().__init__(*args, **kwargs)
        if int(n_steps) < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        if self.optimize_memory_usage:
            raise ValueError("DelayedNStepReplayBuffer does not support optimize_memory_usage=True")
        self.n_steps = int(n_steps)
        self.discount = DelayedDiscount(gammas)
        # Phi_d(t) for t < n: weights of the n rewards of a window, (D+1, n)
        self.phi_table = self.discount.phi(self.n_steps).astype(np.float32)
        # Gamma^k for k = 1..n: bootstrap weights of a window of k steps, (n, D+1, D+1)
        powers = [self.discount.gamma_power(k) for k in range(1, self.n_steps + 1)]
        self.gamma_powers = np.stack(powers).astype(np.float32)
        # g Gamma^j, j = 0..n-1 (g: DelayedDiscount.absorbing_gains): the absorbing terms' weights, (n, D+1)
        gains = self.discount.absorbing_gains()
        rows = [gains @ self.discount.gamma_power(j) for j in range(self.n_steps)]
        self.absorbing_rows = np.stack(rows).astype(np.float32)

    def _window_end(self, batch_inds: np.ndarray, env_indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Offsets ``(B, n)`` of the window steps and the index of each window's last step ``(B,)``."""
        offsets = np.arange(self.n_steps)[None, :]
        indices = (batch_inds[:, None] + offsets) % self.buffer_size
        columns = env_indices[:, None]
        ends = np.logical_or(self.dones[indices, columns], self.timeouts[indices, columns])
        # the newest transition ends every window: the slot after it is old (or empty) data
        ends |= indices == (self.pos - 1) % self.buffer_size
        last_offset = np.where(ends.any(axis=1), ends.argmax(axis=1), self.n_steps - 1)
        return indices, last_offset

    def _get_samples(
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> DelayedReplayBufferSamples:
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        indices, last_offset = self._window_end(batch_inds, env_indices)
        in_window = (np.arange(self.n_steps)[None, :] <= last_offset[:, None]).astype(np.float32)
        # rewards of the window, zero after its last step, (B, n)
        rewards = self._normalize_reward(self.rewards[indices, env_indices[:, None]], env) * in_window

        # level_rewards[b, d] = sum_{t<k} Phi_d(t) r_t
        level_rewards = rewards @ self.phi_table.T
        # bootstrap_weights[b] = Gamma^k with k = last_offset + 1
        bootstrap_weights = self.gamma_powers[last_offset]
        # a window's last reward r_{k-1} paid at every step from step k-1 on at the rate (1 - gamma_0) r:
        # sum_{t>=k-1} Phi_d(t) (1 - gamma_0) r - Phi_d(k-1) r = r * (g Gamma^{k-1})_d, g = absorbing gains
        last_rewards = np.take_along_axis(rewards, last_offset[:, None], axis=1)  # (B, 1)
        absorbing_terms = last_rewards * self.absorbing_rows[last_offset]

        last_indices = (batch_inds + last_offset) % self.buffer_size
        # terminated (not truncated) at the window's last step: no bootstrap
        dones = self.dones[last_indices, env_indices] * (1.0 - self.timeouts[last_indices, env_indices])
        next_obs = self._normalize_obs(self.next_observations[last_indices, env_indices, :], env)
        obs = self._normalize_obs(self.observations[batch_inds, env_indices, :], env)

        return DelayedReplayBufferSamples(
            observations=self.to_torch(obs),
            actions=self.to_torch(self.actions[batch_inds, env_indices, :]),
            next_observations=self.to_torch(next_obs),
            dones=self.to_torch(dones.reshape(-1, 1)),
            rewards=self.to_torch(level_rewards[:, :1]),
            discounts=self.to_torch(bootstrap_weights[:, :1, 0]),
            level_rewards=self.to_torch(level_rewards),
            bootstrap_weights=self.to_torch(bootstrap_weights),
            absorbing_terms=self.to_torch(absorbing_terms),
        )


def level_replay_buffer(
    buffer_class: type[ReplayBuffer] | None,
    buffer_kwargs: dict[str, Any],
    n_steps: int,
    gammas: Sequence[float],
    dict_observations: bool,
) -> tuple[type[ReplayBuffer] | None, dict[str, Any]]:
    """GSAC's replay buffer class and keyword arguments (a new dict) for SAC's ``replay_buffer_*`` options:
    ``n_steps > 1`` without a class gives ``DelayedNStepReplayBuffer`` with the window and the gammas."""
    if buffer_class is None and n_steps > 1:
        if dict_observations:
            raise ValueError("n_steps > 1 is not supported for dict observation spaces; use n_steps=1")
        buffer_class = DelayedNStepReplayBuffer
    if buffer_class is not None and issubclass(buffer_class, DelayedNStepReplayBuffer):
        return buffer_class, {**buffer_kwargs, "n_steps": n_steps, "gammas": list(gammas)}
    if buffer_class is not None and issubclass(buffer_class, NStepReplayBuffer):
        raise ValueError(
            "replay_buffer_class=NStepReplayBuffer discounts with one gamma; GSAC needs the per-level "
            "quantities of DelayedNStepReplayBuffer (set n_steps instead)"
        )
    return buffer_class, dict(buffer_kwargs)
