"""Maps: the built-in layouts, YAML/dict loading with validation, and the reachability check.

The random-map generator is :mod:`uav_rl.env.generator`.

The paper does not publish its maps; ``simple``, ``mixed`` and ``dense`` reconstruct Fig. 6, 8 and 10 at
the paper's scale (start (0, 0), goal (250, 250): a straight start-goal distance of 353.6 m).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, NamedTuple, overload

import torch
import yaml

from uav_rl.env import geometry
from uav_rl.env.config import RandomMapConfig

MAP_KEYS = ("start", "goal", "goal_radius", "bounds", "circles", "rectangles", "moving")
MOVING_KEYS = ("radius", "speed", "waypoints", "offset", "mode")
MOVING_MODES = ("pingpong", "loop")
PAPER_BOUNDS = ((-300.0, 800.0), (-300.0, 800.0))  # Table 1


class MapError(ValueError):
    """A map that cannot be flown: the message names the field, the value and what is allowed."""


@dataclass(frozen=True)
class MovingObstacle:
    """A circle patrolling a polyline at constant speed (metres, m/s).

    ``pingpong`` goes to the last waypoint and back along the same polyline; ``loop`` closes the polyline
    back to its first waypoint. ``offset`` is where on that cycle the obstacle is at t = 0, m.
    """

    radius: float
    speed: float
    waypoints: tuple[tuple[float, float], ...]
    offset: float = 0.0
    mode: str = "pingpong"

    def cycle(self) -> tuple[tuple[float, float], ...]:
        """The closed cycle's vertices, first point repeated at the end: one vertex more than segments."""
        points = self.waypoints
        if self.mode == "loop":
            return (*points, points[0])
        return (*points, *points[-2::-1])

    def segments(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        cycle = self.cycle()
        return list(itertools.pairwise(cycle))

    @property
    def period(self) -> float:
        """Length of one cycle, m."""
        return sum(math.dist(a, b) for a, b in self.segments())

    def position(self, t: float) -> tuple[float, float]:
        """Centre at time ``t`` s (a float64 reference for tests and plots; the env uses tensors)."""
        s = (self.offset + self.speed * t) % self.period
        for a, b in self.segments():
            length = math.dist(a, b)
            if s <= length:
                u = s / length
                return (a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]))
            s -= length
        return self.waypoints[0]

    def to_dict(self) -> dict[str, Any]:
        return {"radius": self.radius, "speed": self.speed, "waypoints": [list(w) for w in self.waypoints],
                "offset": self.offset, "mode": self.mode}


@dataclass(frozen=True)
class MapSpec:
    """One layout. Circles are (x, y, r); rectangles are (x_min, y_min, x_max, y_max), in metres; ``moving``
    holds the patrolling circles (empty: a static map)."""

    start: tuple[float, float] = (0.0, 0.0)
    goal: tuple[float, float] = (250.0, 250.0)
    goal_radius: float = 12.0
    bounds: tuple[tuple[float, float], tuple[float, float]] = PAPER_BOUNDS
    circles: tuple[tuple[float, float, float], ...] = ()
    rectangles: tuple[tuple[float, float, float, float], ...] = ()
    name: str = "custom"
    moving: tuple[MovingObstacle, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The DESIGN.md dict format (what :func:`load_map` reads back); ``moving`` only when there is one."""
        out: dict[str, Any] = {
            "start": list(self.start),
            "goal": list(self.goal),
            "goal_radius": self.goal_radius,
            "bounds": [list(b) for b in self.bounds],
            "circles": [list(c) for c in self.circles],
            "rectangles": [list(r) for r in self.rectangles],
        }
        if self.moving:
            out["moving"] = [m.to_dict() for m in self.moving]
        return out


BUILTIN_MAPS: dict[str, MapSpec] = {
    "simple": MapSpec(
        name="simple",
        circles=((70, 40, 25), (125, 125, 40), (60, 170, 30), (190, 80, 30), (215, 190, 22)),
    ),
    "mixed": MapSpec(
        name="mixed",
        circles=((60, 110, 28), (170, 55, 25), (205, 175, 24)),
        rectangles=((20, 20, 70, 60), (95, 70, 150, 185), (150, 205, 230, 230), (-40, 150, 15, 200)),
    ),
    "dense": MapSpec(
        name="dense",
        circles=(
            (40, 30, 14), (90, 20, 16), (140, 40, 15), (200, 30, 14), (30, 90, 15), (80, 80, 18),
            (135, 100, 16), (190, 95, 15), (235, 120, 14), (45, 150, 16), (100, 140, 14), (150, 160, 18),
            (205, 160, 14), (70, 205, 15), (120, 210, 14), (175, 220, 16), (230, 200, 12),
        ),
        rectangles=((-10, 235, 40, 260), (245, 40, 270, 90)),
    ),
}
# The paper maps with patrols across the start-goal diagonal (ours; the paper's future work). Patrols may
# fly over static obstacles: they stand for aircraft and moving radar zones.
BUILTIN_MAPS["mixed_moving"] = dataclasses.replace(BUILTIN_MAPS["mixed"], name="mixed_moving", moving=(
    MovingObstacle(radius=10.0, speed=5.0, waypoints=((-20.0, 120.0), (110.0, -10.0)), offset=40.0),
    MovingObstacle(radius=9.0, speed=6.0, waypoints=((150.0, 90.0), (260.0, 120.0))),
    MovingObstacle(radius=10.0, speed=4.0, waypoints=((60.0, 150.0), (75.0, 280.0)), offset=60.0),
    MovingObstacle(radius=8.0, speed=7.0, mode="loop",
                   waypoints=((170.0, 245.0), (200.0, 300.0), (290.0, 300.0), (300.0, 190.0))),
))
BUILTIN_MAPS["dense_moving"] = dataclasses.replace(BUILTIN_MAPS["dense"], name="dense_moving", moving=(
    MovingObstacle(radius=8.0, speed=5.0, waypoints=((-30.0, 60.0), (60.0, -30.0)), offset=30.0),
    MovingObstacle(radius=8.0, speed=6.0, waypoints=((60.0, 170.0), (170.0, 60.0))),
    MovingObstacle(radius=9.0, speed=4.0, waypoints=((120.0, 250.0), (255.0, 170.0)), offset=50.0),
    MovingObstacle(radius=7.0, speed=8.0, waypoints=((0.0, 120.0), (0.0, 230.0), (110.0, 260.0)), offset=20.0),
))
MAP_NAMES = (*BUILTIN_MAPS, "random")


def load_map(source: str | Path | dict[str, Any] | MapSpec) -> MapSpec | str:
    """Resolve a map argument: a built-in name, a YAML path, a dict or a :class:`MapSpec`.

    Returns the validated :class:`MapSpec`, or the string ``"random"`` for the generator.

    Raises:
        MapError: unknown name, missing or broken file, or an invalid layout.
    """
    if isinstance(source, MapSpec):
        validate_map(source)
        return source
    if isinstance(source, dict):
        return map_from_dict(source)
    text = str(source)
    if text == "random":
        return "random"
    if text in BUILTIN_MAPS:
        return BUILTIN_MAPS[text]
    path = Path(text).expanduser()
    if path.suffix.lower() not in (".yaml", ".yml", ".json") and not path.exists():
        raise MapError(f"map={text!r}: not a built-in map {list(MAP_NAMES)} nor a YAML file")
    if not path.is_file():
        raise MapError(f"map={text!r}: file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        first_line = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise MapError(f"map={text!r}: broken YAML ({first_line})") from None
    if not isinstance(data, dict):
        raise MapError(f"map={text!r}: must hold a mapping with keys {list(MAP_KEYS)}, got {type(data).__name__}")
    return map_from_dict(data, name=path.stem)


def map_from_dict(data: dict[str, Any], *, name: str = "custom") -> MapSpec:
    """Parse and validate the DESIGN.md dict format."""
    unknown = sorted(set(data) - set(MAP_KEYS))
    if unknown:
        raise MapError(f"map: unknown key(s) {unknown}; allowed: {list(MAP_KEYS)}")
    default = MapSpec()
    spec = MapSpec(
        start=_vector(data.get("start", default.start), "start", 2),
        goal=_vector(data.get("goal", default.goal), "goal", 2),
        goal_radius=_number(data.get("goal_radius", default.goal_radius), "goal_radius"),
        bounds=_bounds(data.get("bounds", default.bounds)),
        circles=tuple(_vector(c, f"circles[{i}]", 3) for i, c in enumerate(data.get("circles") or ())),
        rectangles=tuple(_vector(r, f"rectangles[{i}]", 4) for i, r in enumerate(data.get("rectangles") or ())),
        name=name,
        moving=tuple(_moving(m, f"moving[{i}]") for i, m in enumerate(_list(data.get("moving"), "moving"))),
    )
    validate_map(spec)
    return spec


def _list(value: Any, field: str) -> list[Any]:
    if value is None:
        return []
    if not isinstance(value, (list, tuple)):
        raise MapError(f"map.{field}={value!r}: must be a list")
    return list(value)


def _moving(entry: Any, field: str) -> MovingObstacle:
    """One ``moving`` entry, with types checked here and ranges in :func:`validate_map`."""
    if not isinstance(entry, dict):
        raise MapError(f"map.{field}={entry!r}: must be a mapping with keys {list(MOVING_KEYS)}")
    unknown = sorted(set(entry) - set(MOVING_KEYS))
    if unknown:
        raise MapError(f"map.{field}: unknown key(s) {unknown}; allowed: {list(MOVING_KEYS)}")
    for key in ("radius", "speed", "waypoints"):
        if key not in entry:
            raise MapError(f"map.{field}.{key}: missing (required: radius, speed, waypoints)")
    waypoints = entry["waypoints"]
    if not isinstance(waypoints, (list, tuple)):
        raise MapError(f"map.{field}.waypoints={waypoints!r}: must be a list of [x, y] points")
    mode = entry.get("mode", "pingpong")
    if mode not in MOVING_MODES:
        raise MapError(f"map.{field}.mode={mode!r}: must be one of {list(MOVING_MODES)}")
    return MovingObstacle(
        radius=_number(entry["radius"], f"{field}.radius"),
        speed=_number(entry["speed"], f"{field}.speed"),
        waypoints=tuple(_vector(w, f"{field}.waypoints[{j}]", 2) for j, w in enumerate(waypoints)),
        offset=_number(entry.get("offset", 0.0), f"{field}.offset"),
        mode=mode,
    )


def validate_map(spec: MapSpec) -> None:
    """Raise :class:`MapError` for a layout that cannot be flown."""
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    if not (x_lo < x_hi and y_lo < y_hi):
        raise MapError(f"map.bounds={[list(b) for b in spec.bounds]}: each range must be [low, high] with low < high")
    if spec.goal_radius <= 0:
        raise MapError(f"map.goal_radius={spec.goal_radius}: must be > 0")
    for i, (_, _, radius) in enumerate(spec.circles):
        if radius <= 0:
            raise MapError(f"map.circles[{i}]={list(spec.circles[i])}: radius must be > 0")
    for i, (x0, y0, x1, y1) in enumerate(spec.rectangles):
        if not (x0 < x1 and y0 < y1):
            raise MapError(f"map.rectangles[{i}]={list(spec.rectangles[i])}: need x_min < x_max and y_min < y_max")
    for label, point in (("start", spec.start), ("goal", spec.goal)):
        x, y = point
        if not (x_lo < x < x_hi and y_lo < y < y_hi):
            raise MapError(f"map.{label}={list(point)}: must lie strictly inside bounds {[list(b) for b in spec.bounds]}")
        distance = obstacle_distance_at(spec, point)
        if distance <= 0:
            raise MapError(f"map.{label}={list(point)}: lies inside an obstacle")
    if math.dist(spec.start, spec.goal) <= spec.goal_radius:
        raise MapError(f"map.start={list(spec.start)}: lies inside the goal circle (goal {list(spec.goal)}, "
                       f"goal_radius {spec.goal_radius}); the episode would end before it starts")
    for i, obstacle in enumerate(spec.moving):
        _validate_moving(spec, obstacle, f"map.moving[{i}]")
    if not goal_reachable(spec):
        raise MapError(f"map {spec.name!r}: the goal {list(spec.goal)} cannot be reached from the start "
                       f"{list(spec.start)} (enclosed by obstacles, or the way is narrower than "
                       f"{REACHABILITY_CELL:g} m)")


def _validate_moving(spec: MapSpec, obstacle: MovingObstacle, field: str) -> None:
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    if not math.isfinite(obstacle.radius) or obstacle.radius <= 0:
        raise MapError(f"{field}.radius={obstacle.radius}: must be > 0")
    if not math.isfinite(obstacle.speed) or obstacle.speed < 0:
        raise MapError(f"{field}.speed={obstacle.speed}: must be a finite number >= 0")
    if obstacle.mode not in MOVING_MODES:
        raise MapError(f"{field}.mode={obstacle.mode!r}: must be one of {list(MOVING_MODES)}")
    if not math.isfinite(obstacle.offset):
        raise MapError(f"{field}.offset={obstacle.offset}: must be a finite number")
    points = obstacle.waypoints
    if len(points) < 2:
        raise MapError(f"{field}.waypoints={[list(p) for p in points]}: needs at least 2 points")
    for j, (x, y) in enumerate(points):
        if not (x_lo <= x <= x_hi and y_lo <= y <= y_hi):
            raise MapError(f"{field}.waypoints[{j}]={[x, y]}: lies outside bounds {[list(b) for b in spec.bounds]}")
    for j, (a, b) in enumerate(obstacle.segments()):
        if a == b:
            raise MapError(f"{field}.waypoints: the segment {j} of the cycle has zero length (a point repeats "
                           f"{list(a)}; a loop's last point must not repeat its first)")
    at_start = math.dist(obstacle.position(0.0), spec.start)
    if at_start <= obstacle.radius:
        raise MapError(f"{field}: overlaps the start {list(spec.start)} at t = 0 (centre {at_start:.1f} m away, "
                       f"radius {obstacle.radius}); move its waypoints or offset")
    clearance = _polyline_distance(obstacle.segments(), spec.goal)
    if clearance <= obstacle.radius + spec.goal_radius:
        raise MapError(f"{field}: its path crosses the goal circle (passes {clearance:.1f} m from the goal centre, "
                       f"radius {obstacle.radius} + goal_radius {spec.goal_radius})")


def _polyline_distance(segments: list[tuple[tuple[float, float], tuple[float, float]]],
                       point: tuple[float, float]) -> float:
    starts = torch.tensor([a for a, _ in segments], dtype=torch.float64)
    ends = torch.tensor([b for _, b in segments], dtype=torch.float64)
    target = torch.tensor([[point]], dtype=torch.float64)
    return float(geometry.segment_point_distance(starts, ends, target.expand(len(segments), 1, 2)).min())


REACHABILITY_CELL = 5.0
"""Grid cell of the reachability check of loaded maps, m (a gap must hold a free cell centre ~3.5 m from
both sides to count as passable)."""


def goal_reachable(spec: MapSpec) -> bool:
    """Whether a flood fill on a ``REACHABILITY_CELL`` grid connects start and goal (the generator's check)."""
    circles, rectangles = obstacle_tensors([spec])
    layout = RandomLayouts(torch.tensor([spec.goal], dtype=torch.float32), circles, rectangles)
    check = RandomMapConfig(grid_cell=REACHABILITY_CELL)
    return bool(reachable_on_grid(layout, check, spec.start, spec.bounds)[0])


def obstacle_distance_at(spec: MapSpec, point: tuple[float, float]) -> float:
    """Signed distance from ``point`` to the nearest obstacle surface (about 1.4e6 m, the distance to the
    padding slots, when the map has no obstacles)."""
    circles, rectangles = obstacle_tensors([spec])
    p = torch.tensor([[point]], dtype=torch.float32)
    return float(geometry.obstacle_distance(p[:, 0], circles, rectangles)[0])


# Padding for per-env obstacle tensors: a zero-size obstacle far outside any map, so padded slots need no
# mask in the hot path (they never collide, never intersect a ray, never count as nearest).
PAD_COORDINATE = 1.0e6
# A rectangle whose x_min is at or beyond this is a padding slot (real maps stay far below it).
PAD_THRESHOLD = PAD_COORDINATE / 2


def obstacle_tensors(
    specs: list[MapSpec], *, max_circles: int | None = None, max_rectangles: int | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Stack layouts into padded ``circles [B, C, 3]`` and ``rectangles [B, R, 4]`` (C, R >= 1)."""
    num_c = max(1, max_circles or 0, *(len(s.circles) for s in specs))
    num_r = max(1, max_rectangles or 0, *(len(s.rectangles) for s in specs))
    circles = torch.tensor([[PAD_COORDINATE, PAD_COORDINATE, 0.0]]).repeat(len(specs), num_c, 1)
    rectangles = torch.tensor([[PAD_COORDINATE, PAD_COORDINATE, PAD_COORDINATE, PAD_COORDINATE]]).repeat(
        len(specs), num_r, 1
    )
    for b, spec in enumerate(specs):
        if spec.circles:
            circles[b, : len(spec.circles)] = torch.tensor(spec.circles, dtype=torch.float32)
        if spec.rectangles:
            rectangles[b, : len(spec.rectangles)] = torch.tensor(spec.rectangles, dtype=torch.float32)
    return circles, rectangles


@overload
def _vector(value: Any, field: str, length: Literal[2]) -> tuple[float, float]: ...
@overload
def _vector(value: Any, field: str, length: Literal[3]) -> tuple[float, float, float]: ...
@overload
def _vector(value: Any, field: str, length: Literal[4]) -> tuple[float, float, float, float]: ...
def _vector(value: Any, field: str, length: int) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise MapError(f"map.{field}={value!r}: must be a list of {length} numbers")
    return tuple(_number(v, field) for v in value)


def _number(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MapError(f"map.{field}={value!r}: must be a finite number")
    return float(value)


def _bounds(value: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise MapError(f"map.bounds={value!r}: must be [[x_lo, x_hi], [y_lo, y_hi]]")
    x_range, y_range = (_vector(v, "bounds", 2) for v in value)
    return (x_range, y_range)


# ---------------------------------------------------------------------------------------------------
# Random maps
# ---------------------------------------------------------------------------------------------------


class RandomLayouts(NamedTuple):
    """A batch of generated layouts as padded tensors."""

    goal: torch.Tensor  # [B, 2]
    circles: torch.Tensor  # [B, C, 3]
    rectangles: torch.Tensor  # [B, R, 4]


def _free_cells(xs: torch.Tensor, ys: torch.Tensor, layout: RandomLayouts, clearance: float,
                bounds: tuple[tuple[float, float], tuple[float, float]]) -> torch.Tensor:
    """Grid cells (centres ``xs [B, X]`` x ``ys [B, Y]``) inside the bounds whose centre lies more than
    ``clearance`` from every obstacle surface: ``[B, X, Y]`` bool.

    The same test as ``geometry.obstacle_distance(centre) > clearance``, done per axis: a circle's squared
    distance and a box's squared outside distance are sums of an x part and a y part, so the ``[B, K, X, Y]``
    work is one add and one compare (no square root), ~4x cheaper than the distances themselves.
    """
    (x_lo, x_hi), (y_lo, y_hi) = bounds
    gx, gy = xs[:, None, :], ys[:, None, :]  # [B, 1, X], [B, 1, Y]
    circles, rectangles = layout.circles, layout.rectangles
    dx2 = (gx - circles[..., 0:1]) ** 2  # [B, C, X]
    dy2 = (gy - circles[..., 1:2]) ** 2
    reach2 = ((circles[..., 2:3] + clearance) ** 2)[..., None]  # [B, C, 1, 1]
    near = (dx2[..., :, None] + dy2[..., None, :] <= reach2).any(1)
    ox = torch.maximum(rectangles[..., 0:1] - gx, gx - rectangles[..., 2:3]).clamp(min=0)  # [B, R, X]
    oy = torch.maximum(rectangles[..., 1:2] - gy, gy - rectangles[..., 3:4]).clamp(min=0)
    near |= (ox[..., :, None] ** 2 + oy[..., None, :] ** 2 <= clearance**2).any(1)
    inside = ((xs > x_lo) & (xs < x_hi))[:, :, None] & ((ys > y_lo) & (ys < y_hi))[:, None, :]
    return inside & ~near


def reachable_on_grid(
    layout: RandomLayouts,
    config: RandomMapConfig,
    start: tuple[float, float],
    bounds: tuple[tuple[float, float], tuple[float, float]],
) -> torch.Tensor:
    # (config.grid_cell is the cell size; the generator passes its own config, map loading a 5 m one.)
    """Flood fill from the start cell over free grid cells until the goal cell is reached; [B] bool.

    The grid of each map covers its start, goal and obstacles grown by two free cells (clipped to the
    bounds): any way around lies inside that window, so the answer equals a fill over the whole bounds at
    a fraction of the cells.
    """
    device, cell, num = layout.goal.device, config.grid_cell, layout.goal.shape[0]
    (x_lo, x_hi), (y_lo, y_hi) = bounds
    bound_lo = torch.tensor([x_lo, y_lo], device=device)
    bound_hi = torch.tensor([x_hi, y_hi], device=device)
    start_t = torch.tensor(start, dtype=torch.float32, device=device).expand(num, 2)
    real_circle = (layout.circles[..., 2:] > 0).expand(-1, -1, 2)
    centre, radius = layout.circles[..., :2], layout.circles[..., 2:]
    real_rectangle = (layout.rectangles[..., :1] < PAD_THRESHOLD).expand(-1, -1, 2)
    anchor = start_t.unsqueeze(1)  # padding slots fall back to the start: no effect on the extent
    lows = torch.cat([torch.where(real_circle, centre - radius, anchor),
                      torch.where(real_rectangle, layout.rectangles[..., :2], anchor),
                      anchor, layout.goal.unsqueeze(1)], dim=1)
    highs = torch.cat([torch.where(real_circle, centre + radius, anchor),
                       torch.where(real_rectangle, layout.rectangles[..., 2:], anchor),
                       anchor, layout.goal.unsqueeze(1)], dim=1)
    low = torch.maximum(lows.amin(1) - 2 * cell, bound_lo)  # [B, 2]
    high = torch.minimum(highs.amax(1) + 2 * cell, bound_hi)
    nx, ny = (int(v) for v in torch.ceil((high - low).amax(0) / cell).tolist())
    xs = low[:, :1] + cell * (torch.arange(nx, device=device) + 0.5)  # [B, nx]
    ys = low[:, 1:] + cell * (torch.arange(ny, device=device) + 0.5)  # [B, ny]
    free = _free_cells(xs, ys, layout, cell * math.sqrt(0.5), bounds)

    def cell_index(p: torch.Tensor) -> torch.Tensor:
        index = ((p - low) / cell).long()
        return index[:, 0].clamp(0, nx - 1) * ny + index[:, 1].clamp(0, ny - 1)

    reached = torch.zeros(num, nx * ny, dtype=torch.bool, device=device)
    reached[torch.arange(num, device=device), cell_index(start_t)] = True
    reached = reached.reshape(num, nx, ny) & free
    goal_cells = cell_index(layout.goal)[:, None]
    # Each dilation (a 3x3 box, done separably as shifted ORs: far cheaper than max_pool2d on CPU) grows the
    # reached set by one cell; the longest free path is bounded by the cell count.
    for step in range(nx * ny):
        grown = reached.clone()
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        wide = grown.clone()
        grown[:, :, 1:] |= wide[:, :, :-1]
        grown[:, :, :-1] |= wide[:, :, 1:]
        grown &= free
        if step % 8 == 0:
            at_goal = grown.reshape(num, -1).gather(1, goal_cells).squeeze(1)
            if bool(at_goal.all()) or torch.equal(grown, reached):
                return at_goal
        if torch.equal(grown, reached):
            break
        reached = grown
    return reached.reshape(num, -1).gather(1, goal_cells).squeeze(1)
