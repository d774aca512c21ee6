"""The one way a config refuses a value: :class:`ConfigError` with ``FIELD=VALUE: must be ...``."""

from __future__ import annotations

import math
import re
from typing import Any


class ConfigError(ValueError):
    """A config value outside its allowed range; the message names field, value and what is allowed."""


MAX_INT = 2**63 - 1
"""The largest integer a field may hold: torch's int64 (Python's ints are unbounded, a tensor's are not)."""
MAX_SEED = MAX_INT
"""The largest seed: torch's generators take at most 2**64 - 1, and a seed (plus its offsets, checked with it) must
still fit the int64 a checkpoint may store it in."""
MAX_THREADS = 1024
"""The most torch threads a config may ask for: past a few thousand, OpenMP cannot create them and the process
aborts (measured: 20000 on a 2-core machine); no machine this runs on has more cores than this."""


def check(ok: bool, name: str, value: Any, allowed: str) -> None:
    """Raise :class:`ConfigError` ``name=value: must be allowed`` unless ``ok``."""
    if not ok:
        raise ConfigError(f"{name}={value!r}: must be {allowed}")


def check_at_least(name: str, value: Any, low: int) -> None:
    """An integer field's lower bound (``an integer >= low``), and the int64 a tensor or torch holds it in."""
    check(value >= low, name, value, f"an integer >= {low}")
    check(value <= MAX_INT, name, value, f"an integer in [{low}, 2**63 - 1]")


def check_positive_finite(name: str, value: float) -> None:
    check(math.isfinite(value) and value > 0, name, value, "a finite number > 0")


def check_finite_at_least(name: str, value: float, low: float) -> None:
    """A float field that must be finite and ``>= low``."""
    check(math.isfinite(value) and value >= low, name, value, f"a finite number >= {low:g}")


def check_seed(name: str, value: int) -> None:
    """A seed (or a seed's offset): an integer in [0, :data:`MAX_SEED`]."""
    check(0 <= value <= MAX_SEED, name, value, "an integer in [0, 2**63 - 1]")


def check_threads(name: str, value: int) -> None:
    """Torch's intra-op threads: an integer in [1, :data:`MAX_THREADS`]."""
    check(1 <= value <= MAX_THREADS, name, value, f"an integer in [1, {MAX_THREADS}]")


def check_device(device: str) -> None:
    """``device``: auto, cpu, cuda or cuda:N (whether CUDA is there is checked when the device is made)."""
    check(device in ("auto", "cpu", "cuda") or re.fullmatch(r"cuda:\d+", device) is not None, "device", device,
          "auto, cpu or cuda")


def check_slack(slack: float) -> None:
    """``refine_slack``, wherever the refiner is configured: metres, finite, not negative."""
    check(math.isfinite(slack) and slack >= 0, "refine_slack", slack, "a finite number of metres >= 0")
