"""The example an outside user copies: it runs, with either estimator, at a tiny budget."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ppo_pendulum.py"


def load_example():
    spec = importlib.util.spec_from_file_location("ppo_pendulum", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("options", [["--estimator", "gae"], ["--estimator", "fd", "--critic", "per_segment"],
                                     ["--estimator", "fd", "--weights", "geometric"]])
def test_the_pendulum_example_runs_a_few_hundred_frames(options: list[str]) -> None:
    out = load_example().main([*options, "--frames", "512", "--frames-per-batch", "256", "--minibatch", "128",
                               "--epochs", "1"])
    assert out["frames"] == 512
    assert math.isfinite(out["final_return"]) and out["final_return"] < 0  # Pendulum pays for every step
