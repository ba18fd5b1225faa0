"""sb3-delayed: delayed geometric discounts for Stable-Baselines3.

``import sb3_delayed`` registers the gymnasium environments (``sb3_delayed/...``); the torch-based
algorithm ``GSAC`` is imported on first access, so tabular users do not pay for torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from sb3_delayed import envs as _envs  # noqa: F401  (registers the environments)
from sb3_delayed.discount import DelayedDiscount

if TYPE_CHECKING:
    from sb3_delayed.gsac import GSAC

__version__ = "0.1.0"

__all__ = ["GSAC", "DelayedDiscount", "__version__"]


def __getattr__(name: str) -> Any:
    if name == "GSAC":
        from sb3_delayed.gsac import GSAC

        return GSAC
    raise AttributeError(f"module 'sb3_delayed' has no attribute {name!r}")
