"""Pieces of GSAC's fast update path, each with the arithmetic of the SB3 code it replaces.

- ``TensorReplaySampler``: ``ReplayBuffer.sample`` (the same numpy random draws, so the same batches)
  gathered with one ``index_select`` per field from torch views of the buffer's numpy storage.
- ``squashed_gaussian``: SB3's ``SquashedDiagGaussianDistribution`` sample and log-probability
  (same operations in the same order, same random draws) without building distribution objects.
- ``ForeachPolyak``: SB3's ``polyak_update`` over all parameters in two ``_foreach`` kernels.
- ``denormals_flushed``: a context that flushes denormal floats to zero and restores the caller's setting.
- ``matmul_precision``: a context that runs float32 matrix products at a chosen internal precision (e.g.
  bfloat16 inputs with float32 accumulation on CPUs with bf16 units) and restores the caller's setting.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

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


# the smallest positive float32 (a denormal), made from its bits so that its value does not depend on
# the flush setting in force when this module is imported
_DENORMAL_PROBE = th.tensor([1], dtype=th.int32).view(th.float32)


def flushing_denormals() -> bool:
    """Whether this thread currently flushes denormal floats to zero (``torch.set_flush_denormal``)."""
    return float((_DENORMAL_PROBE * 2.0)[0]) == 0.0


@contextmanager
def denormals_flushed(enabled: bool = True) -> Iterator[None]:
    """Flush denormal floats to zero inside the block (CPU FTZ/DAZ); the caller's setting is restored.

    Does nothing when ``enabled`` is False, when flushing is already on, or on CPUs without the mode.
    """
    switch = enabled and not flushing_denormals() and th.set_flush_denormal(True)
    try:
        yield
    finally:
        if switch:
            th.set_flush_denormal(False)


#: Internal precisions of float32 matrix products (``torch.backends.*.matmul.fp32_precision``): "ieee" is
#: full float32; "bf16" rounds the inputs to bfloat16 and accumulates in float32 (CPU, oneDNN); "tf32" uses
#: TensorFloat-32 (CUDA, NVIDIA Ampere and later).
MATMUL_PRECISIONS: dict[str, tuple[str, ...]] = {"cpu": ("ieee", "bf16"), "cuda": ("ieee", "tf32")}


def check_matmul_precision(precision: str | None, device: th.device | str) -> str | None:
    """``precision`` if the device's matrix products support it (None: leave torch's setting alone).

    :raises ValueError: for an unknown precision, one the device type does not offer, or "bf16" on a
        CPU without bfloat16 instructions (AVX512-BF16 or AMX), where oneDNN would emulate it slowly
    """
    if precision is None:
        return None
    device_type = th.device(device).type
    offered = MATMUL_PRECISIONS.get(device_type, ())
    if precision not in offered:
        raise ValueError(
            f"matmul_precision must be None or one of {offered} on {device_type}, got {precision!r}"
        )
    if precision == "bf16" and not cpu_supports_bf16():
        message = "matmul_precision='bf16' needs a CPU with bfloat16 instructions (AVX512-BF16 or AMX)"
        raise ValueError(message)
    return precision


def cpu_supports_bf16() -> bool:
    """Whether this CPU has the bfloat16 instructions that oneDNN's bf16 matrix products need."""
    return bool(th.ops.mkldnn._is_mkldnn_bf16_supported())


def _matmul_backend(device: th.device) -> object:
    return th.backends.cuda.matmul if device.type == "cuda" else th.backends.mkldnn.matmul


@contextmanager
def matmul_precision(precision: str | None, device: th.device | str = "cpu") -> Iterator[None]:
    """Run float32 matrix products of ``device`` at ``precision`` inside the block (see
    ``MATMUL_PRECISIONS``); the caller's setting is restored. Does nothing when ``precision`` is None."""
    if precision is None:
        yield
        return
    backend = _matmul_backend(th.device(device))
    previous = backend.fp32_precision  # type: ignore[attr-defined]
    backend.fp32_precision = precision  # type: ignore[attr-defined]
    try:
        yield
    finally:
        backend.fp32_precision = previous  # type: ignore[attr-defined]
