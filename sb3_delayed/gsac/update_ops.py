"""Tensor operations of GSAC's update, each with the arithmetic of the SB3 code it replaces.

- ``TensorReplaySampler``: ``ReplayBuffer.sample`` (the same numpy random draws, so the same batches)
  gathered with one ``index_select`` per field from torch views of the buffer's numpy storage.
- ``squashed_gaussian``: SB3's ``SquashedDiagGaussianDistribution`` sample and log-probability
  (same operations in the same order, same random draws) without building distribution objects.
- ``ForeachPolyak``: SB3's ``polyak_update`` over all parameters in two ``_foreach`` kernels.
- ``check_finite``: the update's guard against a non-finite loss, one read per check.
"""

from __future__ import annotations

import math

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


def squashed_gaussian(
    mean: th.Tensor, log_std: th.Tensor, epsilon: float = 1e-6, noise: th.Tensor | None = None
) -> tuple[th.Tensor, th.Tensor]:
    """A reparametrised sample ``tanh(mean + std * noise)`` and its log-probability ``(B,)``.

    Same arithmetic as ``SquashedDiagGaussianDistribution.log_prob_from_params`` (``Normal.rsample``
    then ``Normal.log_prob`` summed over action dimensions, minus the tanh correction).

    :param mean: Gaussian means ``(B, A)``
    :param log_std: log standard deviations ``(B, A)`` (already clamped)
    :param epsilon: the squash correction's epsilon (SB3's default 1e-6)
    :param noise: standard normal draws ``(B, A)``; drawn here (as ``Normal.rsample`` does) when None
    """
    std = log_std.exp()
    if noise is None:
        noise = th.empty_like(mean).normal_()
    gaussian = mean + noise * std
    actions = th.tanh(gaussian)
    log_prob = -((gaussian - mean) ** 2) / (2 * std**2) - std.log() - _LOG_SQRT_2PI
    log_prob = log_prob.sum(dim=1) - th.log(1 - actions**2 + epsilon).sum(dim=1)
    return actions, log_prob


class TensorReplaySampler:
    """Samples an SB3 ``ReplayBuffer`` as ``ReplayBuffer.sample`` does, without its copies.

    The index draws are ``ReplayBuffer.sample``'s (numpy's global generator, in the same order),
    so both give the same batch; the fields are gathered from ``torch.from_numpy`` views (shared
    memory, no copy of the buffer). Only for the plain ``ReplayBuffer`` class (no dict observations,
    no n-step windows) and no ``VecNormalize``: use ``supports`` first.

    :param buffer: the replay buffer
    :param device: where the batch goes (the views are on the CPU)
    """

    def __init__(self, buffer: ReplayBuffer, device: th.device | str = "cpu"):
        if not self.supports(buffer):
            raise ValueError(f"TensorReplaySampler needs a plain ReplayBuffer, got {type(buffer).__name__}")
        self.buffer = buffer
        self.device = th.device(device)
        size = buffer.buffer_size * buffer.n_envs

        def flat(array: np.ndarray) -> th.Tensor:
            # (buffer_size, n_envs, ...) -> (buffer_size * n_envs, ...): row i * n_envs + env
            return th.from_numpy(array).reshape(size, *array.shape[2:])

        self.observations = flat(buffer.observations)
        self.next_observations = None if buffer.optimize_memory_usage else flat(buffer.next_observations)
        self.actions = flat(buffer.actions)
        self.rewards = flat(buffer.rewards)
        self.dones = flat(buffer.dones)
        self.timeouts = flat(buffer.timeouts)

    @staticmethod
    def supports(buffer: object) -> bool:
        return type(buffer) is ReplayBuffer

    def _indices(self, batch_size: int) -> tuple[np.ndarray, np.ndarray]:
        buffer = self.buffer
        # ReplayBuffer.sample, then ReplayBuffer._get_samples: the same draws in the same order
        if buffer.optimize_memory_usage and buffer.full:
            draws = np.random.randint(1, buffer.buffer_size, size=batch_size)
            batch_inds = (draws + buffer.pos) % buffer.buffer_size
        else:
            upper_bound = buffer.buffer_size if buffer.full else buffer.pos
            batch_inds = np.random.randint(0, upper_bound, size=batch_size)
        env_indices = np.random.randint(0, high=buffer.n_envs, size=(batch_size,))
        return batch_inds, env_indices

    def sample(self, batch_size: int) -> ReplayBufferSamples:
        batch_inds, env_indices = self._indices(batch_size)
        n_envs = self.buffer.n_envs
        rows = th.from_numpy(batch_inds * n_envs + env_indices)
        if self.next_observations is None:
            next_rows = th.from_numpy((batch_inds + 1) % self.buffer.buffer_size * n_envs + env_indices)
            next_obs = self.observations.index_select(0, next_rows)
        else:
            next_obs = self.next_observations.index_select(0, rows)
        # only terminations that are not time-limit truncations (1 - timeouts is exact in float32)
        dones = self.dones.index_select(0, rows) * (1 - self.timeouts.index_select(0, rows))
        data = (
            self.observations.index_select(0, rows),
            self.actions.index_select(0, rows),
            next_obs,
            dones.reshape(-1, 1),
            self.rewards.index_select(0, rows).reshape(-1, 1),
        )
        if self.device.type != "cpu":
            data = tuple(tensor.to(self.device) for tensor in data)
        return ReplayBufferSamples(*data)


class ForeachPolyak:
    """``target <- (1 - tau) * target + tau * online`` for lists of tensors, as SB3's ``polyak_update``
    (a multiply then an add with ``alpha=tau``), in two ``_foreach`` kernels instead of a Python loop."""

    def __init__(self, params: list[th.Tensor], target_params: list[th.Tensor]):
        if len(params) != len(target_params):
            raise ValueError(f"{len(params)} parameters but {len(target_params)} target parameters")
        self.params = list(params)
        self.targets = list(target_params)

    @th.no_grad()
    def __call__(self, tau: float) -> None:
        if not self.params:
            return
        th._foreach_mul_(self.targets, 1 - tau)
        th._foreach_add_(self.targets, self.params, alpha=tau)


def check_finite(values: th.Tensor, what: str, update_index: int, timestep: int) -> None:
    """One read of ``isfinite(values).all()``; a ``FloatingPointError`` naming the first non-finite entry
    (``what`` formatted with its index) only when there is one."""
    if not bool(th.isfinite(values).all()):
        flat = values.detach().reshape(-1).tolist()
        entry = next(index for index, value in enumerate(flat) if not math.isfinite(value))
        raise FloatingPointError(
            f"GSAC: {what.format(entry)} is {flat[entry]} at gradient step {update_index} (timestep "
            f"{timestep}); check the reward scale, the learning rate and normalize_levels"
        )
