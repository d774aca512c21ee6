"""The one way a config refuses a value: :class:`ConfigError` with ``FIELD=VALUE: must be ...``."""

from __future__ import annotations

import math
from typing import Any


class ConfigError(ValueError):
    """A config value outside its allowed range; the message names field, value and what is allowed."""


def check(ok: bool, name: str, value: Any, allowed: str) -> None:
    """Raise :class:`ConfigError` ``name=value: must be allowed`` unless ``ok``."""
    if not ok:
        raise ConfigError(f"{name}={value!r}: must be {allowed}")


def check_at_least(name: str, value: Any, low: int) -> None:
    """An integer field's lower bound (``an integer >= low``)."""
    check(value >= low, name, value, f"an integer >= {low}")


def check_positive_finite(name: str, value: float) -> None:
    check(math.isfinite(value) and value > 0, name, value, "a finite number > 0")


def check_device(device: str) -> None:
    """``device``: auto, cpu, cuda or cuda:N (whether CUDA is there is checked when the device is made)."""
    check(device in ("auto", "cpu", "cuda") or device.startswith("cuda:"), "device", device, "auto, cpu or cuda")


def check_slack(slack: float) -> None:
    """``refine_slack``, wherever the refiner is configured: metres, finite, not negative."""
    check(math.isfinite(slack) and slack >= 0, "refine_slack", slack, "a finite number of metres >= 0")
