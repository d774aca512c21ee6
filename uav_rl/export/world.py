"""The map as a vehicle holds it, in numpy: its obstacles, bounds, goal and patrols as float32 arrays, and the
obstacles a body meets (:func:`grow`). A sibling of ``observation.py`` (which re-exports it), copied beside an
exported model; numpy only."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

F32 = np.float32


@dataclass(frozen=True)
class Patrol:
    """A circle patrolling its waypoints at constant speed (a map's ``moving`` entry; m, m/s): to the last waypoint
    and back for ``pingpong``, around the closed polyline for ``loop``, ``offset`` m along that cycle at t = 0
    (``uav_rl/env/maps/spec.py: MovingObstacle``)."""

    radius: float
    speed: float
    waypoints: tuple[tuple[float, float], ...]
    offset: float = 0.0
    mode: str = "pingpong"

    @classmethod
    def from_map(cls, entry: dict[str, Any]) -> Patrol:
        """One ``moving`` entry of a map dict; ``offset`` and ``mode`` take the format's defaults."""
        return cls(float(entry["radius"]), float(entry["speed"]),
                   tuple((float(x), float(y)) for x, y in entry["waypoints"]), float(entry.get("offset", 0.0)),
                   str(entry.get("mode", "pingpong")))

    def cycle(self) -> tuple[tuple[float, float], ...]:
        """The closed cycle's vertices, the first repeated at the end (``MovingObstacle.cycle``)."""
        points = self.waypoints
        return (*points, points[0]) if self.mode == "loop" else (*points, *points[-2::-1])


@dataclass(frozen=True)
class World:
    """One map's world as float32 arrays (the map format of docs/ARCHITECTURE.md; units m) and its patrols."""

    circles: np.ndarray  # [C, 3]: x, y, r
    rectangles: np.ndarray  # [R, 4]: x_min, y_min, x_max, y_max
    bounds: np.ndarray  # [4]: x_lo, y_lo, x_hi, y_hi
    goal: np.ndarray  # [2]
    goal_radius: float
    moving: tuple[Patrol, ...] = ()

    @classmethod
    def from_map(cls, data: dict[str, Any]) -> World:
        """The world of a map dict (``yaml.safe_load`` of a map file); absent keys take the format's defaults."""
        (x_lo, x_hi), (y_lo, y_hi) = data.get("bounds", [[-300.0, 800.0], [-300.0, 800.0]])
        return cls(np.asarray(data.get("circles", []), F32).reshape(-1, 3),
                   np.asarray(data.get("rectangles", []), F32).reshape(-1, 4),
                   np.asarray([x_lo, y_lo, x_hi, y_hi], F32), np.asarray(data.get("goal", [250.0, 250.0]), F32),
                   float(data.get("goal_radius", 12.0)),
                   tuple(Patrol.from_map(entry) for entry in data.get("moving") or ()))


def grow(circles: np.ndarray, rectangles: np.ndarray, bounds: np.ndarray,
         radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The obstacles and bounds a body of ``radius`` m meets as a point meets these (``geometry.grow``, in its
    float32 operations): each circle's radius grown; each box as the box grown along x, the box grown along y
    (``[2R, 4]``: the x-grown ones first) and a circle of ``radius`` on each corner (``[C + 4R, 3]``: the circles,
    then four corners per box); the bounds shrunk. The inputs themselves at 0."""
    if radius == 0:
        return circles, rectangles, bounds
    r = F32(radius)
    real_c = circles[:, 2] > 0
    grown = np.concatenate([circles[:, :2], np.where(real_c, circles[:, 2] + r, circles[:, 2])[:, None]], axis=-1)
    real_r = ((rectangles[:, 0] < rectangles[:, 2]) & (rectangles[:, 1] < rectangles[:, 3]))[:, None]
    x0, y0, x1, y1 = rectangles.T
    wide = np.where(real_r, np.stack([x0 - r, y0, x1 + r, y1], -1), rectangles)
    tall = np.where(real_r, np.stack([x0, y0 - r, x1, y1 + r], -1), rectangles)
    corner = real_r[:, 0].astype(F32) * r
    corners = np.stack([np.stack([x, y, corner], -1) for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))], axis=-2)
    return (np.concatenate([grown, corners.reshape(-1, 3)]).astype(F32), np.concatenate([wide, tall]).astype(F32),
            (bounds + np.array([r, r, -r, -r], F32)).astype(F32))
