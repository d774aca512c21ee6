"""Fuzzed bad input through the real command line: exit code, one message, no traceback, no run dir.

Each example calls ``uav_rl.train.main`` (the ``@hydra.main`` entry point) in-process with a drawn
``sys.argv``, the way ``python -m uav_rl.train ...`` would run it: ~1-2 s a case on 2 cores (Hydra composes
the config twice), without the import of torch and the app a subprocess pays first (16 s measured with the
machine loaded).
tests/test_config.py runs the same checks through real subprocesses.
"""

from __future__ import annotations

import contextlib
import io
import re
import sys
import tempfile
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzz_cases import INVALID, MAP_FILES
from uav_rl import train
from uav_rl.env import UAVEnv
from uav_rl.env.config import RandomMapConfig

# Valid overrides mixed in with the invalid ones: none sets a key the invalid ones set (the last value of a key
# wins, so that could make the config valid again), and at most one group choice per group.
VALID = st.sampled_from(["env=dense", "algo=fdppo", "seed=7", "eval.episodes=16", "env.omega_max=0.8"])
assert not {v.split("=")[0] for v in VALID.elements} & set(INVALID)  # type: ignore[attr-defined]


def run_main(argv: list[str], run_dir: Path) -> tuple[int, str]:
    """Run the training entry point with ``argv``; its exit code and everything it printed to stderr."""
    stderr = io.StringIO()
    args = ["uav_rl.train", "logger=none", "progress=false", *argv, f"hydra.run.dir={run_dir}"]
    with mock.patch.object(sys, "argv", args), contextlib.redirect_stderr(stderr):
        try:
            train.main()
            code = 0
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else 1
    return code, stderr.getvalue()


def assert_refused(code: int, stderr: str, run_dir: Path) -> None:
    # Exactly one line naming the field, Hydra's own composition errors included (uav_rl.cli.command).
    assert code == 2, (code, stderr)
    assert "Traceback" not in stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and re.match(r"error: [\w.\[\]/~+]+[=:]", lines[0]), stderr  # "error: FIELD=VALUE: ..."
    assert not run_dir.exists(), sorted(p.name for p in run_dir.iterdir())


@pytest.mark.slow  # ~28 s: 30 command lines (the default suite keeps its 10 minutes; CI runs it in make test-slow)
@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    bad=st.lists(st.sampled_from(sorted(INVALID)), min_size=1, max_size=3, unique=True).flatmap(
        lambda keys: st.tuples(*[INVALID[k].map(lambda v, k=k: f"{k}={v}") for k in keys])),
    good=st.lists(VALID, max_size=2, unique=True),
    order=st.randoms(use_true_random=False),
)
def test_invalid_overrides_exit_with_one_message_and_no_run_dir(bad, good, order) -> None:
    argv = [*bad, *good]
    order.shuffle(argv)
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        code, stderr = run_main(argv, run_dir)
        assert_refused(code, stderr, run_dir)


@settings(max_examples=len(MAP_FILES) * 2, deadline=None, derandomize=True)
@given(text=st.sampled_from(MAP_FILES), good=st.lists(VALID, max_size=2, unique=True))
def test_invalid_map_files_exit_2_naming_the_map(text: str, good: list[str]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path, run_dir = Path(tmp) / "map.yaml", Path(tmp) / "run"
        path.write_text(text)
        code, stderr = run_main([*good, f"env.map={path}"], run_dir)
        assert code == 2, stderr
        assert stderr.startswith("error: map"), stderr
        assert_refused(code, stderr, run_dir)


# ------------------------------------------------------------------ valid random maps never crash or NaN

def _range(low: float, high: float, *, integer: bool = False):
    draw = st.integers(int(low), int(high)) if integer else st.floats(low, high, allow_nan=False)
    return st.tuples(draw, draw).map(sorted).map(tuple)


RANDOM_CONFIGS = st.builds(
    RandomMapConfig,
    num_circles=_range(0, 10, integer=True),
    num_rectangles=_range(0, 4, integer=True),
    circle_radius=_range(5.0, 35.0),
    rectangle_size=_range(5.0, 60.0),
    goal_distance=_range(120.0, 420.0),
    goal_angle=_range(0.0, 1.5707963267948966),
    margin=st.floats(0.0, 100.0),
    clearance=st.floats(20.0, 40.0),
    batch=st.integers(1, 16),
)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(random=RANDOM_CONFIGS, observation=st.sampled_from(["paper", "sensor"]), seed=st.integers(0, 2**16),
       integrator=st.sampled_from(["rk4", "exact"]))
def test_valid_random_maps_never_crash_or_produce_nan(random, observation, seed, integrator) -> None:
    env = UAVEnv("random", num_envs=6, seed=seed, observation=observation, integrator=integrator, random=random)
    generator = torch.Generator().manual_seed(seed)
    td = env.reset()
    episodes = 0
    for _ in range(120):  # long enough for several episodes to end (collisions, exits) and reset
        action = (torch.rand(6, 1, generator=generator) * 4 - 2)  # beyond the yaw-rate bounds: clamped
        out, td = env.step_and_maybe_reset(td.set("action", action))
        nxt = out["next"]
        assert torch.isfinite(nxt["observation"]).all() and torch.isfinite(nxt["reward"]).all()
        assert torch.isfinite(td["observation"]).all()
        terminated = nxt["terminated"].squeeze(-1)
        outcome = nxt["success"] | nxt["collision"] | nxt["out_of_bounds"]
        assert torch.equal(terminated, outcome.squeeze(-1))
        episodes += int(nxt["done"].sum())
    assert np.isfinite(float(td["position"].abs().max()))
    assert episodes > 0
