"""The numpy flight runtime (``uav_rl/export/flight.py``): hand-worked kinematics, swept tests, patrols and shield
vetoes; the torch planner's flights reproduced decision for decision from an exported policy; bad input refused in
one line; the copied files flying without this repository or torch."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from tests.helpers import ROOT
from uav_rl.api import Planner
from uav_rl.checkpoint import load_policy
from uav_rl.env.step import MOVING_FEATURES
from uav_rl.export import flight, transition
from uav_rl.export import observation as numpy_observation
from uav_rl.export.writer import env_entry, export
from uav_rl.flight import make_env

F32 = np.float32
HELDOUT = ROOT / "uav_rl" / "benchmarks" / "heldout"
MOVING = ROOT / "uav_rl" / "benchmarks" / "moving"
KINEMATICS = flight.Kinematics(speed=15.0, dt=1.0, omega_max=1.0, integrator="rk4", collision_substeps=4, max_steps=200)
SENSOR = numpy_observation.Settings("sensor", 300.0, 16, 150.0, 0, {})
# What the numpy flight must reproduce of the torch one (float32 sin/cos/sqrt and ONNX Runtime's matmul are not
# torch's bit for bit: measured on the default policy, positions agree within 1.5e-4 m and yaw rates within 1e-5).
POSITION_TOLERANCE, YAW_TOLERANCE, LENGTH_TOLERANCE = 1e-3, 1e-4, 1e-3


class Constant:
    """A policy that always asks for one yaw rate."""

    def __init__(self, rate: float) -> None:
        self.rate = rate

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return np.full(len(observation), self.rate, F32)


def world_of(**entries: object) -> numpy_observation.World:
    return numpy_observation.World.from_map({"goal": [500.0, 500.0], **entries})


def step(body: transition.Body, start: tuple[float, float], end: tuple[float, float],
         kinematics: flight.Kinematics = KINEMATICS) -> transition.Events:
    """The swept test of one straight decision from ``start`` to ``end`` (along +x, 15 m) at t = 0."""
    return transition.swept_events(np.array([start], F32), np.zeros(1, F32), np.zeros(1, F32), np.array([end], F32),
                               np.zeros(1, F32), body, kinematics, report_clearance=True)


# ---------------------------------------------------------------- hand-worked

def test_a_straight_flight_ends_where_it_enters_the_goal_circle() -> None:
    """Goal 100 m ahead, radius 12: six decisions of 15 m, the circle entered at x = 88 (75 m + 3.47 chords of 3.75 m)."""
    world = world_of(goal=[100.0, 0.0], goal_radius=12.0)
    flown = flight.fly(Constant(0.0), SENSOR, KINEMATICS, world, (0.0, 0.0), 0.0, shield=False)
    assert (flown.outcome, flown.steps, flown.shielded) == ("success", 6, None)
    np.testing.assert_allclose(flown.positions, [[15.0 * i, 0.0] for i in range(7)], atol=1e-4)
    assert flown.length == pytest.approx(88.0, abs=1e-4) and flown.decision_length == pytest.approx(90.0)
    assert not flown.headings.any() and not flown.yaw_rates.any()
    assert flown.static_clearance is None and flown.patrol_clearance is None  # nothing to clear


def test_a_flight_that_never_arrives_times_out_at_the_step_limit() -> None:
    limited = flight.Kinematics(15.0, 1.0, 1.0, "rk4", 4, max_steps=7)
    flown = flight.fly(Constant(1.0), SENSOR, limited, world_of(), (0.0, 0.0), 0.0, shield=False)  # circling
    assert (flown.outcome, flown.steps, len(flown.positions)) == ("timeout", 7, 8)
    assert flown.headings[-1] == pytest.approx(7.0 - 2 * math.pi, abs=1e-5)  # wrapped to [0, 2π)


def test_rk4_is_simpson_s_rule_and_the_exact_step_the_closed_form_arc() -> None:
    """From heading 0.3 at 0.5 rad/s for 1 s: the arc is 30 (sin 0.8 - sin 0.3, cos 0.3 - cos 0.8); RK4, whose
    derivative does not depend on the position, is Simpson's rule on it, 0.3 mm off the arc."""
    origin, heading, omega = np.zeros((1, 2), F32), np.array([0.3], F32), np.array([0.5], F32)
    rk4, rk4_heading = transition.integrate(origin, heading, omega, KINEMATICS)
    exact, exact_heading = transition.integrate(origin, heading, omega, flight.Kinematics(15.0, 1.0, 1.0, "exact", 4, 200))
    arc = 30 * np.array([math.sin(0.8) - math.sin(0.3), math.cos(0.3) - math.cos(0.8)])
    simpson = 15 / 6 * np.array([math.cos(0.3) + 4 * math.cos(0.55) + math.cos(0.8),
                                 math.sin(0.3) + 4 * math.sin(0.55) + math.sin(0.8)])
    np.testing.assert_allclose(exact[0], arc, atol=1e-5)
    np.testing.assert_allclose(rk4[0], simpson, atol=1e-5)
    assert 2e-4 < np.abs(rk4[0] - arc).max() < 4e-4
    assert rk4_heading[0] == pytest.approx(0.8) and exact_heading[0] == pytest.approx(0.8)


@pytest.mark.parametrize("obstacle", [{"circles": [[0.0, 0.0, 5.0]]}, {"rectangles": [[-5.0, -5.0, 5.0, 5.0]]}])
def test_a_body_of_radius_2_hits_what_it_passes_1_5_m_from_and_clears_2_5_m_by_0_5(obstacle: dict) -> None:
    world = world_of(**obstacle)
    body = transition.Body.of(world, transition.Patrols.of((), KINEMATICS), 2.0)
    near, far = step(body, (-7.5, 6.5), (7.5, 6.5)), step(body, (-7.5, 7.5), (7.5, 7.5))
    assert bool(near.collision[0]) and near.static_separation is not None and near.static_separation[0] == 0
    assert not far.collision[0] and far.static_separation is not None
    assert far.static_separation[0] == pytest.approx(0.5, abs=1e-5)
    point = step(transition.Body.of(world, transition.Patrols.of((), KINEMATICS), 0.0), (-7.5, 6.5), (7.5, 6.5))
    assert not point.collision[0] and point.static_separation is not None
    assert point.static_separation[0] == pytest.approx(1.5, abs=1e-5)  # the point UAV passes the same chord


def test_a_patrol_is_where_its_cycle_puts_it_and_is_hit_in_relative_motion() -> None:
    there_and_back = numpy_observation.Patrol(2.0, 2.0, ((0.0, 0.0), (10.0, 0.0)))  # a 20 m cycle, 10 s
    table = transition.Patrols.of((there_and_back,), KINEMATICS)
    centres = table.centres_at(np.array([0.0, 2.5, 7.5, 11.0], F32))[:, 0]
    np.testing.assert_allclose(centres, [[0, 0], [5, 0], [5, 0], [2, 0]], atol=1e-6)
    # Crossing the UAV's path (0, 0) -> (15, 0): at t = 0.5 s both are at (7.5, 0), yet 10.6 m apart at either end.
    crossing = numpy_observation.Patrol(2.0, 15.0, ((7.5, -7.5), (7.5, 100.0)))
    body = transition.Body.of(world_of(), transition.Patrols.of((crossing,), KINEMATICS), 0.0)
    events = step(body, (0.0, 0.0), (15.0, 0.0))
    assert bool(events.collision[0]) and events.moving_separation[0] == pytest.approx(-2.0, abs=1e-5)
    late = numpy_observation.Patrol(2.0, 15.0, ((7.5, -30.0), (7.5, 100.0)))  # nearest at the step's end: (7.5, 15)
    events = step(transition.Body.of(world_of(), transition.Patrols.of((late,), KINEMATICS), 0.0), (0.0, 0.0), (15.0, 0.0))
    assert not events.collision[0] and events.moving_separation[0] == pytest.approx(math.hypot(7.5, 15) - 2, abs=1e-4)


def test_the_observed_patrols_are_the_env_s(tmp_path: Path) -> None:
    """A policy observing the 4 nearest patrols (``observed_moving=4``), flown on two moving maps with drawn yaw
    rates: every decision's numpy observation, patrol entries included, is the env's within 1e-5 (1e-4 for the
    rays and slopes the env's float32 sqrt rounds differently, as in tests/test_export.py)."""
    checked, valued = 0, False
    for name in ("02_patrols_sparse", "09_patrols_medium"):
        record = load_policy(None).with_changes({"env.map": str(MOVING / f"{name}.yaml"), "env.observed_moving": 4})
        env = make_env(record.config, num_envs=8, seed=3, device=torch.device("cpu"))
        settings = numpy_observation.Settings.from_dict(env_entry(env.config))
        assert settings.size == env.observation_size == 48 + 4 * MOVING_FEATURES
        world = numpy_observation.World.from_map(yaml.safe_load((MOVING / f"{name}.yaml").read_text()))
        field = numpy_observation.geodesic_field(world, settings)
        patrols = transition.Patrols.of(world.moving, KINEMATICS)
        generator = torch.Generator().manual_seed(0)
        td = env.reset()
        for decision in range(12):
            t = np.array([decision], F32)
            seen = (patrols.centres_at(t)[0], patrols.velocities_at(t)[0], patrols.radius)
            view = flight.world_at(world, patrols, seen[0])
            for row in range(8):
                if bool(td["done"][row]):
                    continue
                pose = (*td["position"][row].tolist(), float(td["heading"][row]))
                built = numpy_observation.observe(settings, view, pose, field=field, patrols=seen)
                expected = td["observation"][row].numpy()
                patrol_entries = slice(48, 48 + 4 * MOVING_FEATURES)
                assert np.abs(built[patrol_entries] - expected[patrol_entries]).max() <= 1e-5
                assert np.abs(built - expected).max() <= 1e-4
                checked += 1
                valued |= bool((expected[patrol_entries] != 0).any())
            td["action"] = torch.rand(8, 1, generator=generator) * 2 - 1
            td = env.step(td)["next"]
            if bool(td["done"].all()):
                break
    assert checked >= 100 and valued  # patrols were in view: the entries were tested on values, not on zeros


def test_the_shield_vetoes_a_rate_into_a_wall_and_keeps_a_safe_one() -> None:
    """A wall 25 m ahead: flying straight for a decision leaves no turn (radius 15 m at 1 rad/s) that clears it, nor
    does ±0.25 rad/s; from ±0.5 rad/s the full turn clears it (22 m). The fan's nearest safe rate replaces the policy's
    (0 -> -0.5: a tie goes to the lower; 0.3 -> 0.5); a safe rate is kept, and with no safe rate the policy's."""
    wall = world_of(rectangles=[[25.0, -200.0, 45.0, 200.0]])
    lookahead = flight.Lookahead(KINEMATICS, transition.Body.of(wall, transition.Patrols.of((), KINEMATICS), 0.0))
    here = np.zeros(2, F32)
    safe = lookahead.viable(here, F32(0), F32(0), lookahead.fan)
    assert safe.tolist() == [True, True, True, False, False, False, True, True, True]
    assert lookahead(F32(0.0), here, F32(0), 0) == (-0.5, True)
    assert lookahead(F32(0.3), here, F32(0), 0) == (0.5, True)
    assert lookahead(F32(1.0), here, F32(0), 0) == (1.0, False)
    assert lookahead(F32(-0.6), here, F32(0), 0) == (F32(-0.6), False)
    assert lookahead(F32(0.2), np.array([20.0, 0.0], F32), F32(0), 0) == (F32(0.2), False)  # nothing passes


# ---------------------------------------------------------------- against the torch planner

@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("default")
    written = export(load_policy(None), out, fmt="onnx")
    assert [path.name for path in written] == ["policy.onnx", "policy.json", "world.py", "field.py", "observation.py",
                                               "transition.py", "flight.py"]
    assert (out / "flight.py").read_bytes() == Path(flight.__file__).read_bytes()
    return out


@pytest.fixture(scope="module")
def planner() -> Planner:
    return Planner.load("default")


def compare(planner: Planner, runtime: tuple, map_file: Path, heading: float) -> dict[str, float | bool]:
    """The torch planner's flight and the numpy one on ``map_file`` from ``heading``: whether outcome, steps and
    shield count agree, and the worst differences over the decisions both flew."""
    policy, settings, kinematics = runtime
    planned = planner.plan(map_file, heading=heading)
    data = yaml.safe_load(map_file.read_text())
    flown = flight.fly(policy, settings, kinematics, numpy_observation.World.from_map(data),
                       tuple(data.get("start", [0.0, 0.0])), heading, shield=planner.record.config.shield)
    n = min(len(planned.positions), len(flown.positions))
    return {"same": (planned.outcome, planned.steps, planned.shielded) == (flown.outcome, flown.steps, flown.shielded),
            "position": float(np.abs(planned.positions[:n] - flown.positions[:n]).max()),
            "yaw_rate": float(np.abs(planned.yaw_rates[: n - 1] - flown.yaw_rates[: n - 1]).max(initial=0.0)),
            "length": abs(planned.length - flown.length)
            + abs((planned.decision_length or 0.0) - flown.decision_length),
            "clearance": abs((planned.static_clearance or 0.0) - (flown.static_clearance or 0.0))
            + abs((planned.patrol_clearance or 0.0) - (flown.patrol_clearance or 0.0))}


def assert_agree(result: dict[str, float | bool], label: str) -> None:
    assert result["same"], label
    assert result["position"] <= POSITION_TOLERANCE and result["yaw_rate"] <= YAW_TOLERANCE, (label, result)
    assert result["length"] <= LENGTH_TOLERANCE and result["clearance"] <= LENGTH_TOLERANCE, (label, result)


@pytest.mark.parametrize(("map_file", "heading"), [(HELDOUT / "14_dense.yaml", 1.0), (HELDOUT / "20_trap.yaml", 3.0),
                                                   (MOVING / "12_patrols_trap.yaml", 4.5)])
def test_the_numpy_flight_is_the_torch_planner_s(exported: Path, planner: Planner, map_file: Path,
                                                 heading: float) -> None:
    """Inside the shield (the default policy's: it vetoes on two of these flights), patrols included."""
    assert_agree(compare(planner, flight.load(exported), map_file, heading), f"{map_file.stem} at {heading}")


@pytest.mark.slow
def test_every_held_out_and_moving_map_flies_as_in_torch(exported: Path, planner: Planner) -> None:
    runtime = flight.load(exported)
    results = {f"{path.stem} at {heading}": compare(planner, runtime, path, heading)
               for path in [*sorted(HELDOUT.glob("*.yaml")), *sorted(MOVING.glob("*.yaml"))]
               for heading in (0.5, 2.5, 4.5)}
    agreed = sum(bool(r["same"]) for r in results.values())
    worst = max(float(r["position"]) for r in results.values())
    print(f"{agreed}/{len(results)} flights agree (outcome, steps, shielded); worst position difference {worst:.2e} m")
    for label, result in results.items():
        assert_agree(result, label)


# ---------------------------------------------------------------- bad input

def edited_export(exported: Path, tmp_path: Path, **env: object) -> Path:
    """A copy of the export whose policy.json ``env`` entry has ``env`` changed (None: the key removed)."""
    out = tmp_path / "edited"
    shutil.copytree(exported, out)
    manifest = json.loads((out / "policy.json").read_text())
    for key, value in env.items():
        if value is None:
            manifest["env"].pop(key)
        else:
            manifest["env"][key] = value
    (out / "policy.json").write_text(json.dumps(manifest))
    return out


@pytest.mark.parametrize(("env", "message"), [
    ({"n_rays": 12}, "policy.onnx takes 48 observation entries but policy.json's env settings give 44"),
    ({"collision_substeps": None}, "policy.json env.collision_substeps: missing (exported before the numpy flight; "
                                   "export the policy again)"),
    ({"map_knowledge": "sensed"}, "map_knowledge='sensed': the numpy flight flies fully known maps only"),
    ({"disturbance": {"wind": 3.0, "delay": 0}}, "disturbance.wind=3.0: the numpy flight flies the nominal model only "
                                                 "(no wind, gust, beam noise, dropout or delay)"),
])
def test_a_policy_the_runtime_cannot_fly_is_one_line(exported: Path, tmp_path: Path, env: dict, message: str) -> None:
    with pytest.raises(ValueError) as refused:
        flight.load(edited_export(exported, tmp_path, **env))
    assert str(refused.value) == message


def test_a_wrong_observation_width_and_a_patrol_too_fast_for_its_chords_are_one_line(exported: Path) -> None:
    policy, settings, kinematics = flight.load(exported)
    with pytest.raises(ValueError, match=r"^observation shape \[1, 40\]: the policy takes \[batch, 48\]$"):
        policy(np.zeros((1, 40), F32))
    racing = world_of(moving=[{"radius": 3.0, "speed": 100.0, "waypoints": [[100.0, 100.0], [110.0, 100.0]]}])
    with pytest.raises(ValueError, match=r"^moving\[0\]: a 10\.0 m segment, shorter than the 25\.0 m it travels"):
        flight.fly(policy, settings, kinematics, racing, (0.0, 0.0), 0.0)  # 100 m/s: 25 m per chord of 0.25 s


# ---------------------------------------------------------------- standalone

def test_the_copied_files_fly_without_this_repository_or_torch(exported: Path) -> None:
    """flight.py beside policy.onnx finds its siblings (observation.py, transition.py, world.py, field.py) there when
    uav_rl cannot be imported."""
    code = f"""
import sys
sys.modules["uav_rl"] = None  # as on a vehicle: no repository
sys.path.insert(0, {str(exported)!r})
import flight, observation, yaml
assert flight.observation is observation and observation.__file__.startswith({str(exported)!r})
assert flight.transition.__file__.startswith({str(exported)!r})
assert all(sys.modules[name].__file__.startswith({str(exported)!r}) for name in ("world", "field"))
policy, settings, kinematics = flight.load({str(exported)!r})
data = yaml.safe_load(open({str(HELDOUT / "14_dense.yaml")!r}))
flown = flight.fly(policy, settings, kinematics, observation.World.from_map(data), tuple(data["start"]), 1.0)
print(flown.outcome, sorted(m for m in ("torch", "torchrl", "tensordict") if m in sys.modules))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd="/")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["success", "[]"]
