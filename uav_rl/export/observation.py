"""The policy's observation for one UAV in pure numpy: what an exported policy (``policy.onnx``) takes as input.

A reference for a vehicle: from its pose, its map and (optionally) its own range-finder scan, :func:`observe` builds
the ``sensor`` / ``sensor_geodesic`` observation vector of the env (``uav_rl/env/step.py: observe``) in the order
and with the scaling ``policy.json`` lists (:class:`Settings`). The map is its sibling ``world.py`` (:class:`World`,
:func:`grow`); the geodesic cue needs the map's distance-to-goal field, its sibling ``field.py``
(:func:`geodesic_field`, with scikit-fmm, as the env marches it, once per map). Both are re-exported here.

Standalone on purpose: it imports numpy, scikit-fmm and its siblings only (no torch, no uav_rl), so ``python -m
uav_rl.export`` copies these files beside the model and a deployment takes them. The arithmetic follows the env's float32
operations in the same order, so the vector matches the env's within 1e-5 (tests/test_export.py checks it on
1,000 recorded decisions per shipped policy).

With ``observe_drift`` the vector ends with the measured wind in the body frame (``observe(..., drift=)``).

With ``observed_moving`` it observes the nearest patrols (``observe(..., patrols=)``).

Limits (refused with one line): the ``paper`` observation (no shipped policy uses it); a map whose field would exceed ``geodesic.max_cells`` cells (the env then marches a window around the
obstacles). :func:`observe` casts its rays on the world's static ``circles`` and ``rectangles``: a world's patrols
(``World.moving``) are seen where they are once their circles are added to ``circles`` (``flight.py`` does so each
decision), or through the vehicle's own ``scan``.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

try:  # as a package, or as the files copied beside the model
    from uav_rl.export.field import Field, geodesic_field, sample
    from uav_rl.export.world import Patrol, World, grow
except ImportError:
    from field import Field, geodesic_field, sample  # type: ignore[import-not-found,no-redef]
    from world import Patrol, World, grow  # type: ignore[import-not-found,no-redef]

__all__ = ["Field", "Patrol", "Settings", "World", "geodesic_field", "grow", "observe", "sample"]

F32 = np.float32
TWO_PI = 2 * math.pi
PARALLEL_EPS = 1e-12  # geometry._PARALLEL_EPS: a ray parallel to a slab or a bound
DISTANCE_FLOOR = 1e-6  # step.observe: the goal distance the bearing divides by, m
DESCENT_FLOOR = 1e-6  # fields.descent_of: a gradient below this has no direction
SLOPE_CLIP = (-1.0, 3.0)  # step._geodesic_cue: the patch slopes' range


@dataclass(frozen=True)
class Settings:
    """The env settings the observation depends on: ``policy.json``'s ``env`` entry (units as there)."""

    observation: str
    position_scale: float
    n_rays: int
    ray_range: float
    observed_moving: int
    geodesic: dict[str, float]
    observe_drift: bool = False
    speed: float = 15.0

    @classmethod
    def load(cls, path: str | Path) -> Settings:
        """The settings of an exported policy's ``policy.json``.

        Raises:
            ValueError: an observation this reference cannot build (one line naming it).
        """
        return cls.from_dict(json.loads(Path(path).read_text())["env"])

    @classmethod
    def from_dict(cls, env: dict[str, Any]) -> Settings:
        settings = cls(str(env["observation"]), float(env["position_scale"]), int(env["n_rays"]),
                       float(env["ray_range"]), int(env.get("observed_moving", 0)), dict(env.get("geodesic", {})),
                       bool(env.get("observe_drift", False)), float(env.get("speed", 15.0)))
        if settings.observation not in ("sensor", "sensor_geodesic"):
            raise ValueError(f"observation={settings.observation!r}: the numpy reference builds 'sensor' and "
                             "'sensor_geodesic' only")
        return settings

    @functools.cached_property
    def patch(self) -> np.ndarray:
        """The geodesic patch's points but the centre, (forward, left) m: ``[P, 2]`` (``[0, 2]`` without a patch)."""
        k = int(self.geodesic.get("patch", 0))
        if not k:
            return np.zeros((0, 2), F32)
        steps = np.arange(-(k // 2), k // 2 + 1, dtype=F32) * F32(self.geodesic["patch_spacing"])
        grid = np.stack(np.meshgrid(steps, steps, indexing="ij"), axis=-1).reshape(-1, 2)
        return grid[np.linalg.norm(grid, axis=-1) > 0]

    def entries(self) -> list[dict[str, Any]]:
        """The observation vector's layout, in order: each entry's name, unit, the divisor it is scaled by (or
        the range it is clipped to) and what it is (``policy.json``'s ``observation``)."""
        scale, reach = self.position_scale, self.ray_range
        entries: list[dict[str, Any]] = [
            {"name": "goal_distance", "unit": "m", "divided_by": scale, "what": "straight distance to the goal centre"},
            {"name": "goal_forward", "unit": "1", "divided_by": 1.0,
             "what": "goal direction in the body frame, along the heading (unit vector component)"},
            {"name": "goal_left", "unit": "1", "divided_by": 1.0,
             "what": "goal direction in the body frame, to the left of the heading"},
            {"name": "heading_cos", "unit": "1", "divided_by": 1.0, "what": "cos(heading), heading from +x, ccw"},
            {"name": "heading_sin", "unit": "1", "divided_by": 1.0, "what": "sin(heading)"},
        ]
        for i in range(self.n_rays):
            entries.append({"name": f"ray_{i:02d}", "unit": "m", "divided_by": reach,
                            "what": f"range to the first obstacle or bound along heading + {i} x 2pi/{self.n_rays} "
                                    f"rad (ccw), capped at {reach:g} m; 0 from inside an obstacle"})
        if self.observation == "sensor_geodesic":
            entries += [
                {"name": "geodesic_distance", "unit": "m", "divided_by": scale,
                 "what": f"geodesic distance to the goal around the obstacles (the field, capped at "
                         f"{self.geodesic['cap']:g} m)"},
                {"name": "descent_forward", "unit": "1", "divided_by": 1.0,
                 "what": "steepest-descent direction of the field, body frame, along the heading"},
                {"name": "descent_left", "unit": "1", "divided_by": 1.0, "what": "the same, to the left"},
            ]
            for ahead, aside in self.patch.tolist():
                entries.append({"name": f"slope_{ahead:+g}_{aside:+g}", "unit": "m/m", "clipped_to": list(SLOPE_CLIP),
                                "what": f"(field at {ahead:g} m ahead, {aside:g} m left - field here) / "
                                        f"{math.hypot(ahead, aside):.6g} m"})
        for slot in range(self.observed_moving):
            entries += [
                {"name": f"patrol_{slot}_forward", "unit": "m", "divided_by": scale,
                 "what": f"the {_ordinal(slot)} nearest patrol (by distance to its surface, within {reach:g} m; all 5 "
                         "entries 0 when none): its centre's offset in the body frame, along the heading"},
                {"name": f"patrol_{slot}_left", "unit": "m", "divided_by": scale, "what": "the same, to the left"},
                {"name": f"patrol_{slot}_velocity_forward", "unit": "m/s", "divided_by": self.speed,
                 "what": "its velocity less the UAV's (speed along the heading), body frame, along the heading"},
                {"name": f"patrol_{slot}_velocity_left", "unit": "m/s", "divided_by": self.speed,
                 "what": "the same, to the left"},
                {"name": f"patrol_{slot}_radius", "unit": "m", "divided_by": scale, "what": "its radius"},
            ]
        if self.observe_drift:
            entries += [
                {"name": "drift_forward", "unit": "m/s", "divided_by": self.speed,
                 "what": "the wind measured along the track (the mean over the decisions flown of each one's "
                         "displacement less the still-air model's, over dt), body frame, along the heading; 0 before "
                         "the first decision"},
                {"name": "drift_left", "unit": "m/s", "divided_by": self.speed, "what": "the same, to the left"},
            ]
        return [{"index": i, **entry} for i, entry in enumerate(entries)]

    @property
    def size(self) -> int:
        """Entries of the observation vector."""
        geodesic = 3 + len(self.patch) if self.observation == "sensor_geodesic" else 0
        return 5 + self.n_rays + geodesic + PATROL_FEATURES * self.observed_moving + (2 if self.observe_drift else 0)


def ray_distances(position: np.ndarray, directions: np.ndarray, world: World, max_range: float) -> np.ndarray:
    """Distance along unit rays ``directions [K, 2]`` to the first circle, box or bound, capped at ``max_range``
    (``geometry.ray_distances``): ``[K]`` m, 0 for a ray from inside an obstacle."""
    ox, oy = position
    ux, uy = directions[:, :1], directions[:, 1:]  # [K, 1]
    circles = world.circles
    fx, fy, radius = ox - circles[:, 0], oy - circles[:, 1], circles[:, 2]  # [C]
    b = fx * ux + fy * uy  # [K, C]
    c = np.where(radius > 0, fx * fx + fy * fy - radius * radius, np.inf).astype(F32)
    disc = b * b - c
    root = -b - np.sqrt(np.maximum(disc, 0))
    t_circle = np.where(c <= 0, F32(0), np.where((disc >= 0) & (root >= 0), root, np.inf)).min(-1, initial=np.inf)
    boxes = world.rectangles
    real = (boxes[:, 0] < boxes[:, 2]) & (boxes[:, 1] < boxes[:, 3])
    x_in, x_out = axis_interval(ox, ux, boxes[:, 0], boxes[:, 2])
    y_in, y_out = axis_interval(oy, uy, boxes[:, 1], boxes[:, 3])
    enter, leave = np.maximum(x_in, y_in), np.minimum(x_out, y_out)
    hit = (enter <= leave) & (leave >= 0) & real
    t_rect = np.where(hit, np.maximum(enter, 0), np.inf).min(-1, initial=np.inf)
    walls = []
    for axis, (o, u) in enumerate(((ox, ux[:, 0]), (oy, uy[:, 0]))):
        wall = np.where(u > 0, world.bounds[axis + 2], world.bounds[axis])
        parallel = np.abs(u) < PARALLEL_EPS
        walls.append(np.where(parallel, np.inf, np.maximum((wall - o) / np.where(parallel, F32(1), u), 0)))
    return np.minimum(np.minimum(np.minimum(t_circle, t_rect), np.minimum(*walls)), F32(max_range)).astype(F32)


def axis_interval(start: np.float32 | np.ndarray, delta: np.ndarray, low: np.ndarray, high: np.ndarray,
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Parameters (t_in, t_out) where ``start + t · delta`` lies within [low, high] on one axis; a ray or segment
    parallel to the slab: all of it from inside, none from outside (``geometry._axis_interval``)."""
    parallel = np.abs(delta) < PARALLEL_EPS
    inverse = F32(1) / np.where(parallel, F32(1), delta)
    t0, t1 = (low - start) * inverse, (high - start) * inverse
    big = np.where((start >= low) & (start <= high), F32(np.inf), F32(-np.inf))
    return np.where(parallel, -big, np.minimum(t0, t1)), np.where(parallel, big, np.maximum(t0, t1))


def observe(settings: Settings, world: World, pose: tuple[float, float, float], *, field: Field | None = None,
            scan: np.ndarray | None = None, drift: tuple[float, float] | None = None,
            patrols: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """The observation vector ``[D]`` float32 for a UAV at ``pose`` (x m, y m, heading rad, counterclockwise from
    +x), in ``policy.json``'s order: goal distance / position_scale, the goal's body-frame bearing (forward, left),
    heading (cos, sin), each ray / ray_range; with ``sensor_geodesic`` the geodesic distance / position_scale, its
    descent direction (forward, left) and each patch point's slope.

    The rays see ``world.circles`` and ``world.rectangles`` (not ``world.moving``: add the patrols' circles where
    they are now to ``circles`` first).

    Args:
        scan: the vehicle's own ranges ``[n_rays]`` m (ray i at heading + i · 2π / n_rays), used instead of casting
            rays on ``world``; capped at ray_range.
        field: :func:`geodesic_field` of ``world`` (``sensor_geodesic`` needs it).
        patrols: with ``observed_moving``, the patrols now: centres ``[M, 2]`` m, velocities ``[M, 2]`` m/s and radii
            ``[M]`` m (``flight.fly`` passes them from the map's cycles); None: no patrol.
        drift: with ``observe_drift``, the wind the vehicle measured along its track (x, y) m/s (the mean over the
            decisions flown of each one's displacement less the still-air model's, over dt); None: still air.

    Raises:
        ValueError: ``sensor_geodesic`` without ``field``, or a ``scan`` of the wrong length.
    """
    scale = F32(settings.position_scale)
    heading = F32(math.remainder(float(pose[2]), TWO_PI) % TWO_PI)
    heading = heading - F32(TWO_PI) if heading >= F32(TWO_PI) else heading
    position = np.asarray(pose[:2], F32)
    cos_h, sin_h = np.cos(heading), np.sin(heading)
    to_goal = world.goal - position
    distance = max(np.linalg.norm(to_goal).astype(F32), F32(DISTANCE_FLOOR))
    forward = (to_goal[0] * cos_h + to_goal[1] * sin_h) / distance
    left = (to_goal[1] * cos_h - to_goal[0] * sin_h) / distance
    if scan is None:
        angles = heading + np.arange(settings.n_rays, dtype=F32) * F32(TWO_PI / settings.n_rays)
        rays = ray_distances(position, np.stack([np.cos(angles), np.sin(angles)], axis=-1), world, settings.ray_range)
    else:
        rays = np.minimum(np.asarray(scan, F32).reshape(-1), F32(settings.ray_range))
        if rays.shape != (settings.n_rays,):
            raise ValueError(f"scan: must hold n_rays={settings.n_rays} ranges, got {rays.shape[0]}")
    parts = [np.array([distance / scale, forward, left, cos_h, sin_h], F32), rays / F32(settings.ray_range)]
    if settings.observation == "sensor_geodesic":
        if field is None:
            raise ValueError("field: observation='sensor_geodesic' needs the map's geodesic_field(world, settings)")
        parts.append(_geodesic_cue(settings, field, position, cos_h, sin_h))
    if settings.observed_moving:
        parts.append(_nearest_patrols(settings, position, cos_h, sin_h, patrols))
    if settings.observe_drift:
        dx, dy = (F32(0), F32(0)) if drift is None else (F32(drift[0]), F32(drift[1]))
        speed = F32(settings.speed)
        parts.append(np.array([(dx * cos_h + dy * sin_h) / speed, (dy * cos_h - dx * sin_h) / speed], F32))
    return np.concatenate(parts).astype(F32)


def _geodesic_cue(settings: Settings, field: Field, position: np.ndarray, cos_h: np.float32,
                  sin_h: np.float32) -> np.ndarray:
    """The geodesic distance / position_scale, the descent direction (forward, left), the patch's slopes."""
    h = F32(field.resolution)
    offsets = np.array([[0, 0], [h, 0], [-h, 0], [0, h], [0, -h]], F32)
    patch = settings.patch
    ahead, aside = patch[:, 0], patch[:, 1]
    around = np.stack([position[0] + ahead * cos_h - aside * sin_h, position[1] + ahead * sin_h + aside * cos_h], -1)
    values = sample(field, np.concatenate([position + offsets, around]), cap=settings.geodesic["cap"])
    gradient = np.array([values[1] - values[2], values[3] - values[4]], F32) / (F32(2) * h)
    norm = np.linalg.norm(gradient).astype(F32)
    direction = -gradient / max(norm, F32(DESCENT_FLOOR)) if norm > DESCENT_FLOOR else np.zeros(2, F32)
    distance = values[0]
    cue = [distance / F32(settings.position_scale), direction[0] * cos_h + direction[1] * sin_h,
           direction[1] * cos_h - direction[0] * sin_h]
    slopes = np.clip((values[5:] - distance) / np.linalg.norm(patch, axis=-1).astype(F32), *SLOPE_CLIP)
    return np.concatenate([np.array(cue, F32), slopes.astype(F32)])


PATROL_FEATURES = 5
"""Entries per observed patrol (the env's ``step.MOVING_FEATURES``)."""


def _ordinal(slot: int) -> str:
    return {0: "1st", 1: "2nd", 2: "3rd"}.get(slot, f"{slot + 1}th")


def _nearest_patrols(settings: Settings, position: np.ndarray, cos_h: np.float32, sin_h: np.float32,
                     patrols: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> np.ndarray:
    """The ``observed_moving`` nearest patrols within ray_range, nearest surface first, zero-padded: ``[5 k]``
    (``env/step.py: _nearest_moving``)."""
    k = settings.observed_moving
    out = np.zeros((k, PATROL_FEATURES), F32)
    if patrols is None or not len(patrols[2]):
        return out.reshape(-1)
    centres, velocities, radius = (np.asarray(a, F32) for a in patrols)
    offset = centres - position
    surface = np.sqrt((offset * offset).sum(-1)) - radius
    seen = (radius > 0) & (surface <= F32(settings.ray_range))
    surface = np.where(seen, surface, np.inf)
    take = min(k, len(radius))
    order = np.argsort(surface, kind="stable")[:take]
    speed = F32(settings.speed)
    relative = velocities - speed * np.array([cos_h, sin_h], F32)

    def body(v: np.ndarray) -> np.ndarray:  # world -> body frame (forward, left)
        return np.stack([v[:, 0] * cos_h + v[:, 1] * sin_h, v[:, 1] * cos_h - v[:, 0] * sin_h], axis=-1)

    scale = F32(settings.position_scale)
    features = np.concatenate([body(offset) / scale, body(relative) / speed, (radius / scale)[:, None]], axis=-1)
    out[:take] = np.where(seen[order, None], features[order], F32(0))
    return out.reshape(-1)

