"""Floating-point modes of GSAC's update, each a context that restores the caller's setting.

- ``denormals_flushed``: flushes denormal floats to zero (CPU FTZ/DAZ).
- ``matmul_precision``: runs float32 matrix products at a chosen internal precision (bfloat16 inputs with
  float32 accumulation on CPUs with bf16 units, TensorFloat-32 on CUDA); ``cpu_supports_bf16`` decides by
  effect whether this CPU's "bf16" products are bfloat16 products at all.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from contextlib import contextmanager

import torch as th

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
        CPU whose products under that setting are not bfloat16 products (``cpu_supports_bf16``), where it
        would silently be full float32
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
        flags = cpu_flags()
        listed = sorted(flags.intersection(BF16_CPU_FLAGS))
        if flags and not listed:
            lacks = f"this CPU has neither {' nor '.join(BF16_CPU_FLAGS)}; "
        elif listed:  # seen on an AMD EPYC listing avx512_bf16: oneDNN's float32 kernels do not use it
            lacks = f"this CPU lists {' and '.join(listed)}, which oneDNN's float32 kernels do not use; "
        else:
            lacks = ""
        message = (
            "matmul_precision='bf16' needs a CPU with bfloat16 instructions (AVX512-BF16 or AMX): "
            f"{lacks}float32 products under that setting are full float32 here (use None)"
        )
        raise ValueError(message)
    return precision


#: The CPU feature flags (Linux ``/proc/cpuinfo`` names) of the bfloat16 instructions oneDNN's bf16
#: matrix products run on: AVX512-BF16 or AMX-BF16.
BF16_CPU_FLAGS = ("avx512_bf16", "amx_bf16")


@functools.cache
def cpu_flags() -> frozenset[str]:
    """The CPU's feature flags as Linux lists them (empty where ``/proc/cpuinfo`` cannot be read)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("flags"):
                    return frozenset(line.split(":", 1)[1].split())
    except OSError:
        pass
    return frozenset()


def _bf16_products_round() -> bool:
    """Measured: does a float32 product under ``fp32_precision = "bf16"`` round its inputs to bfloat16?

    The inputs ``1 + 2**-10`` have mantissa bits below bfloat16's 8 (it rounds them to 1), so a product
    of rounded inputs differs from the float32 one. oneDNN may accept the setting and still compute in
    float32 (e.g. AVX-512F without AVX512-BF16): only the effect tells.
    """
    a = th.full((64, 256), 1 + 2**-10)
    b = th.ones(256, 64)
    full = a @ b
    with matmul_precision("bf16", "cpu"):
        product = a @ b
    return not th.equal(product, full)


def _mkldnn_reports_bf16() -> bool:
    return bool(th.ops.mkldnn._is_mkldnn_bf16_supported())


@functools.cache
def cpu_supports_bf16() -> bool:
    """Whether this CPU's float32 products under ``matmul_precision("bf16")`` are bfloat16 products.

    Decided by effect, once per process: oneDNN must report bf16 support *and* a probe product under the
    setting must differ from the float32 one (``_bf16_products_round``). oneDNN's own report only says it
    can convert to bfloat16, which AVX-512F alone can, without the units that make the product bf16.
    """
    try:
        return _mkldnn_reports_bf16() and _bf16_products_round()
    except RuntimeError:  # a torch build without oneDNN's matmul
        return False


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
