"""Hostile map files and far-away maps: one line for every bad one, bounded memory, and coordinates anywhere.

Each cause of a refusal is a map file flown with ``python -m uav_rl.fly map=FILE`` under a memory cap the CI
machine can afford: exit 2, exactly one ``error:`` line, never a traceback (three of them in the default run,
every one with ``-m slow``; the same files are read in-process in the default run). A hypothesis fuzz over map
documents asserts "a map or one MapError line"; translating a valid map by up to 1e6 m changes nothing.
"""

from __future__ import annotations

import math
import re
import resource
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import torch
import yaml
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from tests.helpers import ROOT
from uav_rl.env import geometry
from uav_rl.env.config import EnvConfig, GeodesicConfig
from uav_rl.env.dynamics import arc_points
from uav_rl.env.fields import geodesic_field
from uav_rl.env.layouts import world_of
from uav_rl.env.maps import (
    BUILTIN_MAPS,
    PAD_COORDINATE,
    MapError,
    MapSpec,
    load_map,
    obstacle_tensors,
    unreachable_reason,
)
from uav_rl.env.maps.limits import (
    MAX_COORDINATE,
    MAX_FILE_BYTES,
    MAX_OBSTACLES,
    MAX_PATROLS,
    MAX_WAYPOINTS,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
)
from uav_rl.env.step import StepParams, UAVState, advance_world, obstacle_observation, transition

MEMORY_CAP = 4 * 1024**3
"""Address space of each CLI run, bytes (before the limits, the 50 km map alone took 7 GB)."""

BILLION_LAUGHS = "".join(
    [
        'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n',
        *(f"{b}: &{b} [{','.join([f'*{a}'] * 9)}]\n" for a, b in zip("abcdefg", "bcdefgh", strict=True)),
        "circles: [*h,*h,*h,*h,*h,*h,*h,*h,*h]\n",
    ]
)
PATROL = "{radius: 5, speed: 1, waypoints: [[-100, 500], [-50, 500]]}"

# cause -> (the map file's text, or bytes, and a piece of the one error line it must give).
HOSTILE: dict[str, tuple[str | bytes, str]] = {
    "file size": ("# " + "x" * MAX_FILE_BYTES + "\n", f"at most {MAX_FILE_BYTES} bytes"),
    "nesting depth": ("circles: " + "[" * 100_000 + "]" * 100_000 + "\n", f"deeper than {MAX_YAML_DEPTH} levels"),
    "alias bomb": (BILLION_LAUGHS, f"at most {MAX_YAML_NODES}"),
    "duplicate key": ("goal: [250, 250]\ncircles: []\ngoal: [100, 100]\n", "duplicate key 'goal' (line 3)"),
    "obstacle count": ("circles:\n" + "".join(f"  - [{i % 50 * 20}, {i // 50 * 20 + 400}, 1]\n"
                                                for i in range(MAX_OBSTACLES + 1)),
                       f"static obstacles: at most {MAX_OBSTACLES}"),
    "patrol count": ("moving:\n" + f"  - {PATROL}\n" * (MAX_PATROLS + 1), f"at most {MAX_PATROLS}"),
    "waypoint count": ("moving:\n  - {radius: 5, speed: 1, waypoints: ["
                       + ", ".join(f"[{i}, 500]" for i in range(MAX_WAYPOINTS + 1)) + "]}\n",
                       f"at most {MAX_WAYPOINTS}"),
    "coordinate beyond the extent": (f"goal: [{int(MAX_COORDINATE) + 1}, 250]\nbounds: [[-300, 5.0e+6], [-300, 800]]\n",
                                     "must lie within 4,000,000 m"),
    "field beyond the cell budget": ("start: [100, 100]\ngoal: [350, 350]\nbounds: [[0, 50000], [0, 50000]]\n"
                                     "circles: [[220, 240, 30], [40000, 40000, 10]]\n", "geodesic.max_cells="),
    "scalar for a list": ("circles: 5\n", "map.circles=5: must be a list"),
    "string for a list": ("rectangles: walls\n", "map.rectangles='walls': must be a list"),
    "mapping for a list": ("moving: {radius: 5}\n", "map.moving={'radius': 5}: must be a list"),
    "scalar for an entry": ("moving: [3]\n", "map.moving[0]=3: must be a mapping"),
    "integer too large for a float": ("start: [" + "9" * 400 + ", 0]\n", "too large for a float"),
    "integer too long to read": ("start: [" + "9" * 5000 + ", 0]\n", "unreadable value"),
    "nan": ("goal_radius: .nan\n", "map.goal_radius=nan: must be a finite number"),
    "infinity": ("goal: [.inf, 250]\n", "map.goal=inf: must be a finite number"),
    "string for a number": ("goal: [far, 250]\n", "map.goal='far': must be a finite number"),
    "bool for a number": ("goal_radius: true\n", "map.goal_radius=True: must be a finite number"),
    "exponent without a sign": ("goal_radius: 1.2e1\n", "(YAML reads '1.2e1' as a string: write 1.2e+1)"),
    "non-string keys": ("1: 2\nwalls: []\n", "unknown key(s) [1, 'walls']"),
    "unhashable key": ("? [1, 2]\n: 3\n", "broken YAML"),
    "self-referencing alias": ("circles: &a [*a]\n", "map.circles[0]=[[...]]: must be a list of 3 numbers"),
    "python tag": ("start: !!python/object/apply:os.system [ls]\n", "broken YAML (could not determine a constructor"),
    "binary": (bytes(range(256)) * 8, "broken YAML"),
    "not a mapping": ("42\n", "must hold a mapping"),
}
IN_DEFAULT_RUN = ("alias bomb", "scalar for a list", "field beyond the cell budget")


def _write(tmp_path: Path, cause: str, content: str | bytes) -> Path:
    path = tmp_path / (re.sub(r"\W+", "_", cause) + ".yaml")
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


def _capped() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def _fly(map_path: Path, tmp_path: Path, *overrides: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uav_rl.fly", f"map={map_path}", f"hydra.run.dir={tmp_path / 'run'}",
                           *overrides], capture_output=True, text=True, cwd=ROOT, timeout=600, preexec_fn=_capped)


def _one_error_line(done: subprocess.CompletedProcess[str]) -> str:
    assert "Traceback" not in done.stderr, done.stderr[-3000:]
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert done.returncode == 2 and len(errors) == 1, (done.returncode, done.stderr[-3000:])
    return errors[0]


@pytest.mark.parametrize("cause", [c for c in HOSTILE if c != "field beyond the cell budget"])
def test_every_hostile_map_file_is_one_map_error_line(cause: str, tmp_path: Path) -> None:
    content, expected = HOSTILE[cause]
    with pytest.raises(MapError) as refused:
        load_map(_write(tmp_path, cause, content))
    message = str(refused.value)
    assert "\n" not in message and len(message) < 400 and expected in message


def _cli_case(cause: str) -> Any:
    return pytest.param(cause, id=cause, marks=[] if cause in IN_DEFAULT_RUN else [pytest.mark.slow])


@pytest.mark.parametrize("cause", [_cli_case(c) for c in HOSTILE])
def test_fly_refuses_every_hostile_map_with_one_line_within_the_memory_cap(cause: str, tmp_path: Path) -> None:
    content, expected = HOSTILE[cause]
    line = _one_error_line(_fly(_write(tmp_path, cause, content), tmp_path))
    assert expected in line


def test_a_50_km_square_flies_within_the_memory_cap(tmp_path: Path) -> None:
    """Its field would need 1e8 cells at the policy's 5 m (7 GB before): it is marched around the obstacles."""
    path = tmp_path / "square.yaml"
    path.write_text("start: [100, 100]\ngoal: [350, 350]\nbounds: [[0, 50000], [0, 50000]]\ncircles: [[220, 240, 30]]\n")
    done = _fly(path, tmp_path)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr[-3000:]
    assert done.stdout.splitlines()[-1].startswith("success:")
    assert "geodesic.max_cells=4000000; marched on" in done.stdout + done.stderr  # the warning (Hydra's log)


def test_a_field_beyond_the_budget_is_refused_before_it_is_allocated() -> None:
    """``simple`` at 1 mm: its bounds would take 1.21e12 cells (4.8 TB of float32), the box around its obstacles
    and goal x in [30, 262], y in [15, 262] m grown by inflation 5 m + 2 cells, 242.005 x 257.005 m, 6.2e10."""
    spec = BUILTIN_MAPS["simple"]
    world = world_of(spec)
    with pytest.raises(MapError, match=r"geodesic.resolution=0.001: .* would have 242005 x 257005 = 6.22e\+10 cells, "
                                       r"more than geodesic.max_cells=4000000"):
        geodesic_field(world.circles, world.rectangles, world.goal, world.goal_radius,
                       torch.tensor([[-300.0, -300.0, 800.0, 800.0]]), GeodesicConfig(resolution=0.001))


def test_the_field_marched_around_the_obstacles_is_the_field_of_the_whole_bounds() -> None:
    """Forced by a small budget: inside the window the two fields agree to a fraction of a cell (fast marching
    on different grids), and beyond it the windowed one adds the straight way to its edge."""
    spec = BUILTIN_MAPS["mixed"]
    world = world_of(spec)
    bounds = torch.tensor([[-1000.0, -1000.0, 1500.0, 1500.0]])
    whole = geodesic_field(world.circles, world.rectangles, world.goal, world.goal_radius, bounds,
                           GeodesicConfig(resolution=10.0))
    part = geodesic_field(world.circles, world.rectangles, world.goal, world.goal_radius, bounds,
                          GeodesicConfig(resolution=10.0, max_cells=20_000))
    assert part.distance.numel() < 20_000 < whole.distance.numel()
    offset = ((part.origin - whole.origin) / 10.0).round().long()[0].tolist()
    nx, ny = part.distance.shape[1:]
    inside = whole.distance[0, offset[0]:offset[0] + nx, offset[1]:offset[1] + ny]
    finite = torch.isfinite(inside)
    assert torch.equal(finite, torch.isfinite(part.distance[0]))
    assert (inside[finite] - part.distance[0][finite]).abs().max() < 5.0  # half a cell, on ~300 m
    assert bool((part.distance[0][finite] >= inside[finite] - 1e-3).all())  # no way around is missed


# ---- coordinates anywhere ---------------------------------------------------------------------------------

def _translated(spec: MapSpec, dx: float, dy: float) -> MapSpec:
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    return MapSpec(start=(spec.start[0] + dx, spec.start[1] + dy), goal=(spec.goal[0] + dx, spec.goal[1] + dy),
                   goal_radius=spec.goal_radius, bounds=((x_lo + dx, x_hi + dx), (y_lo + dy, y_hi + dy)),
                   circles=tuple((x + dx, y + dy, r) for x, y, r in spec.circles),
                   rectangles=tuple((a + dx, b + dy, c + dx, d + dy) for a, b, c, d in spec.rectangles),
                   name=spec.name)


def _refusal(spec: MapSpec) -> str | None:
    """The refusal with its numbers blanked (they move with the map), or None for a valid map."""
    try:
        load_map(spec)
    except MapError as error:
        return re.sub(r"-?\d+(\.\d+)?(e[+-]?\d+)?", "#", str(error))
    return None


def _flight(spec: MapSpec, heading: float, omega: float, steps: int) -> tuple[tuple[bool, bool, bool, int], list[Any]]:
    """A constant-yaw-rate flight through the env's own transition: (success, collision, out of bounds,
    decisions) and the (position, heading) before each decision."""
    config = EnvConfig(observation="sensor")
    params, world = StepParams.of(config), world_of(spec)
    uav = UAVState(torch.tensor([spec.start]), torch.tensor([[heading]]), torch.zeros(1, 1, dtype=torch.long))
    action, flown = torch.tensor([[omega]]), []
    for decision in range(1, steps + 1):
        flown.append((uav.position[0].double(), uav.heading[0].double()))
        step = transition(uav, world, action, params)
        events = (bool(step.success), bool(step.collision), bool(step.out_of_bounds))
        if any(events):
            return (*events, decision), flown
        uav = step.uav
    return (False, False, False, steps), flown


def _margin(spec: MapSpec, flown: list[Any], omega: float) -> float:
    """How near the flown arcs come to deciding otherwise (an obstacle surface, the goal circle, a bound), m,
    in float64 from where each decision started."""
    circles, rectangles = (t.double() for t in obstacle_tensors([spec]))
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    times = torch.linspace(0.0, 1.0, 33, dtype=torch.float64)
    margin = math.inf
    for position, heading in flown:
        points = arc_points(position, heading, torch.tensor([omega], dtype=torch.float64), speed=15.0, times=times)
        surface = geometry.obstacle_distance(points.unsqueeze(-2), circles, rectangles).abs().min()
        goal = (torch.linalg.vector_norm(points - torch.tensor(spec.goal, dtype=torch.float64), dim=-1)
                - spec.goal_radius).abs().min()
        walls = torch.stack([points[:, 0] - x_lo, x_hi - points[:, 0], points[:, 1] - y_lo, y_hi - points[:, 1]]).abs()
        margin = min(margin, float(surface), float(goal), float(walls.min()))
    return margin


coordinate = st.integers(-250, 550)
maps = st.builds(
    lambda start, goal, radius, circles, rectangles: MapSpec(
        start=start, goal=goal, goal_radius=float(radius),
        circles=tuple((float(x), float(y), float(r)) for x, y, r in circles),
        rectangles=tuple((float(x), float(y), float(x + w), float(y + h)) for x, y, w, h in rectangles)),
    st.tuples(coordinate.map(float), coordinate.map(float)),
    st.tuples(coordinate.map(float), coordinate.map(float)),
    st.integers(5, 30),
    st.lists(st.tuples(coordinate, coordinate, st.integers(3, 60)), max_size=8),
    st.lists(st.tuples(coordinate, coordinate, st.integers(5, 120), st.integers(5, 120)), max_size=4),
)
offsets = st.integers(-1_000_000, 1_000_000)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(spec=maps, dx=offsets, dy=offsets, aim=st.floats(-0.6, 0.6), omega=st.sampled_from([-0.3, -0.05, 0.0, 0.1]))
# The goal on the padding's coordinates (1e6, 1e6): refused as "on an obstacle's edge" before the masks.
@example(spec=MapSpec(circles=((100.0, 150.0, 20.0),)), dx=999_750, dy=999_750, aim=0.0, omega=0.0)
def test_translating_a_map_by_up_to_1e6_m_changes_no_outcome(spec: MapSpec, dx: int, dy: int, aim: float,
                                                                 omega: float) -> None:
    """Integer coordinates move exactly, so validation and the exact reachability check must agree to the bit;
    a short flight (heading ``aim`` rad off the goal, a constant yaw rate) agrees unless it passes within float32
    rounding (under 0.04 m a decision at 1e6 m) of deciding otherwise."""
    far = _translated(spec, dx, dy)
    assert _refusal(far) == _refusal(spec)
    assert unreachable_reason(far) == unreachable_reason(spec)
    if _refusal(spec) is not None:
        return
    heading = math.atan2(spec.goal[1] - spec.start[1], spec.goal[0] - spec.start[0]) % (2 * math.pi) + aim
    near_outcome, flown = _flight(spec, heading, omega, steps=40)
    assume(_margin(spec, flown, omega) > 2.0)  # 40 x 0.031 m of rounding, the chords 0.12 m
    far_outcome, _ = _flight(far, heading, omega, steps=40)
    assert far_outcome == near_outcome  # success, collision, out of bounds and the decisions (path length / 15 m)


def test_a_map_on_the_padding_coordinates_is_valid_and_its_boxes_are_observed() -> None:
    """Before the masks, a start at (1e6, 1e6) lay 'on an obstacle's edge' (the padding) and a box beyond 5e5 m
    was observed as padding (zeros) by the paper observation."""
    far = _translated(BUILTIN_MAPS["mixed"], PAD_COORDINATE, PAD_COORDINATE)
    assert _refusal(far) is None
    assert _refusal(_translated(BUILTIN_MAPS["simple"], PAD_COORDINATE, PAD_COORDINATE)) is None
    world = world_of(far)
    seen = obstacle_observation(world, advance_world(world, torch.zeros(1, 1)), EnvConfig())
    assert bool((seen != 0).all())  # 3 circles and 4 boxes, none taken for padding


# ---- fuzz ------------------------------------------------------------------------------------------------

numbers = st.one_of(st.integers(-400, 900), st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(min_value=10**300, max_value=10**400), st.booleans(), st.none(), st.text(max_size=4))
values = st.recursive(numbers, lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=6), inner,
                                                                                           max_size=3), max_leaves=20)
points = st.lists(numbers, min_size=2, max_size=2)
documents = st.dictionaries(
    st.sampled_from(["start", "goal", "goal_radius", "bounds", "circles", "rectangles", "moving", "walls"]),
    st.one_of(values, points, st.lists(st.lists(numbers, min_size=3, max_size=4), max_size=4),
              st.lists(st.fixed_dictionaries({"radius": numbers, "speed": numbers, "waypoints": st.lists(points)},
                                             optional={"mode": st.sampled_from(["loop", "pingpong", "x"]),
                                                       "offset": numbers}), max_size=2)),
    max_size=7,
)


def _loads_or_one_line(source: Any) -> None:
    try:
        spec = load_map(source)
    except MapError as error:
        assert "\n" not in str(error) and len(str(error)) < 400
    else:
        assert isinstance(spec, MapSpec)


@settings(max_examples=300, deadline=None)
@given(document=documents)
def test_any_map_document_loads_or_is_one_map_error_line(document: dict[str, Any]) -> None:
    _loads_or_one_line(document)


@settings(max_examples=100, deadline=None)
@given(document=documents)
def test_any_map_file_loads_or_is_one_map_error_line(document: dict[str, Any], tmp_path_factory: Any) -> None:
    path = tmp_path_factory.mktemp("fuzz") / "map.yaml"
    path.write_text(yaml.safe_dump(document))
    _loads_or_one_line(path)


@pytest.mark.slow
@settings(max_examples=4, deadline=None)
@given(document=documents)
def test_fly_on_any_map_file_exits_0_or_with_one_line(document: dict[str, Any], tmp_path_factory: Any) -> None:
    tmp_path = tmp_path_factory.mktemp("fly")
    path = tmp_path / "map.yaml"
    path.write_text(yaml.safe_dump(document))
    done = _fly(path, tmp_path)
    if done.returncode != 0:
        _one_error_line(done)
    assert "Traceback" not in done.stderr
