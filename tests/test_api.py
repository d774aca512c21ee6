"""The Python API (uav_rl.api.Planner): the same path as ``fly``, ``decide`` in a loop reproduces ``plan``, and bad
input raises the one-line errors the apps print."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

import uav_rl
from tests.helpers import ROOT, cli
from uav_rl.api import FlightPath, Planner, PoseError
from uav_rl.checkpoint import CheckpointError, load_policy
from uav_rl.config import ConfigError
from uav_rl.env.disturbance import MEASURED_DRIFT
from uav_rl.env.maps import MapError, load_map
from uav_rl.flight import load_actor, make_env

HELDOUT = ROOT / "uav_rl" / "benchmarks" / "heldout"


@pytest.fixture(scope="module")
def planner() -> Planner:
    return Planner.load()  # the shipped default, inside the shield as it was trained


def test_plan_flies_the_path_fly_writes(planner: Planner, tmp_path: Path) -> None:
    map_file = HELDOUT / "07_medium.yaml"
    # The env's flight, bit for bit (fly as typed flies the export, the same to float32 rounding:
    # tests/test_export_runtime.py).
    done = cli("uav_rl.fly", f"map={map_file}", "heading=0.5", "runtime=torch", f"hydra.run.dir={tmp_path}")
    assert done.returncode == 0, done.stderr
    written = json.loads((tmp_path / "path.json").read_text())
    flight = planner.plan(map_file, heading=0.5)
    assert flight.positions.tolist() == written["path"]
    assert flight.yaw_rates.tolist() == written["yaw_rates"]
    assert (flight.outcome, flight.length, flight.steps, flight.shielded) == (
        written["outcome"], written["path_length"], written["steps"], written["shielded"])


def test_decide_in_a_loop_reproduces_plan(planner: Planner) -> None:
    spec = load_map(HELDOUT / "18_trap.yaml")
    flight = planner.plan(spec, heading=2.0)
    assert flight.steps == len(flight.yaw_rates) >= 10
    decided = [planner.decide((*flight.positions[k], flight.headings[k]), spec, t=k * 1.0) for k in range(flight.steps)]
    assert decided == flight.yaw_rates.tolist()  # bit for bit, the shield's decisions included


def test_a_flight_path_holds_the_flown_kinematics(planner: Planner) -> None:
    flight = planner.plan("simple", heading=0.0, start=(10.0, -5.0))
    assert isinstance(flight, FlightPath) and flight.success
    assert flight.positions[0].tolist() == [10.0, -5.0] and flight.headings[0] == 0.0
    # Constant yaw rate over a decision of dt = 1 s: the heading advances by the yaw rate (eq. (15), psi' = omega).
    expected = np.mod(flight.headings[:-1] + flight.yaw_rates, 2 * math.pi)
    np.testing.assert_allclose(flight.headings[1:], expected, atol=1e-5)
    # 15 m/s for 1 s per decision: each chord is at most 15 m; the whole decisions count speed x time, and the length
    # flown stops inside the last one, where the goal circle is entered.
    chords = np.linalg.norm(np.diff(flight.positions, axis=0), axis=-1)
    assert chords.max() <= 15.0 + 1e-4 and flight.decision_length == 15.0 * flight.steps
    assert 15.0 * (flight.steps - 1) < flight.length <= flight.decision_length


def test_unknown_policy_is_the_line_the_cli_prints(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError) as raised:
        Planner.load("no_such_policy")
    done = cli("uav_rl.fly", "map=simple", "checkpoint=no_such_policy", f"hydra.run.dir={tmp_path}")
    assert done.returncode == 2
    assert done.stderr.strip() == f"error: {raised.value}"
    assert "\n" not in str(raised.value) and "generalist_charge" in str(raised.value)


def test_a_map_that_fails_validation_is_one_line(planner: Planner) -> None:
    bad = {"start": [0, 0], "goal": [250, 250], "circles": [[250, 250, 30]]}
    with pytest.raises(MapError, match=r"^map\.goal=.*inside") as raised:
        planner.plan(bad, heading=0.0)
    assert "\n" not in str(raised.value)
    with pytest.raises(MapError, match="start"):
        planner.plan("simple", heading=0.0, start=(1e9, 0.0))


def test_a_pose_outside_the_bounds_is_refused(planner: Planner) -> None:
    with pytest.raises(PoseError, match=r"^pose=\(900\.0, 0\.0\): must lie inside the map's bounds "
                                        r"\[\[-300, 800\], \[-300, 800\]\]$"):
        planner.decide((900.0, 0.0, 0.0), "simple")
    with pytest.raises(PoseError, match="must be finite"):
        planner.decide((0.0, math.nan, 0.0), "simple")


def test_flight_options_are_checked() -> None:
    with pytest.raises(ConfigError, match=r"^shield=False: must be true or null with refine=true"):
        Planner.load(refine=True, shield=False)


# What a flight has no use for (issue #36: fly's start-up): the FD transform and TorchRL's losses (training's
# value estimators), the trainer's wiring and collectors, and, until a figure is drawn, matplotlib.
TRAINING_ONLY = ("torchrl_fd", "torchrl.objectives", "torchrl.collectors", "uav_rl.build")
DRAWING = ("matplotlib", "uav_rl.plotting")


def test_import_uav_rl_stays_light_and_a_flight_imports_no_trainer() -> None:
    # One interpreter for both (each start imports torch: seconds of the suite's budget).
    code = ("import json, sys, uav_rl\n"
            "light = 'torch' in sys.modules\n"
            "uav_rl.Planner.load(shield=False).plan('simple', heading=0.0)\n"
            f"flown = sorted(m for m in sys.modules if m.startswith({TRAINING_ONLY + DRAWING!r}))\n"
            "import uav_rl.fly\n"
            f"fly = sorted(m for m in {TRAINING_ONLY + DRAWING!r} if m in sys.modules)\n"
            "print(json.dumps([light, flown, fly]))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    light, flown, fly = json.loads(done.stdout.strip().splitlines()[-1])
    assert light is False  # Planner is imported when first named
    assert uav_rl.Planner is Planner
    assert flown == []  # the planner as a library: no trainer, no figure
    assert fly == sorted(DRAWING)  # the app draws path.png: matplotlib, and still no trainer


def test_decide_observes_the_drift_it_is_given_as_the_env_does() -> None:
    planner = Planner.load("generalist_wind", shield=False)
    record = load_policy("generalist_wind").with_changes(
        {"env.map": "mixed", "env.initial_heading": 0.5, "env.disturbance.wind": 5.0})
    env = make_env(record.config, num_envs=1, seed=0, device=torch.device("cpu"))
    actor = load_actor(record, env)
    td, changed = env.reset(), 0
    for k in range(8):
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            td = actor(td)
        pose = (*td["position"][0].tolist(), float(td["heading"][0]))
        drift = tuple(td[MEASURED_DRIFT][0].tolist())
        assert planner.decide(pose, "mixed", t=float(k), drift=drift) == pytest.approx(float(td["action"]), abs=1e-5)
        changed += abs(planner.decide(pose, "mixed", t=float(k)) - float(td["action"])) > 1e-4  # still air differs
        td = env.step(td)["next"]
    assert changed >= 1
    with pytest.raises(PoseError, match=r"^drift=\(1.0, nan\): must be two finite numbers"):
        planner.decide((0.0, 0.0, 0.0), "mixed", drift=(1.0, float("nan")))
