"""A map as data: the layout record, its patrolling obstacles and the error every map check raises."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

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
        """The map dict (docs/ARCHITECTURE.md, "The map format"; what ``load_map`` reads back); ``moving``
        only when there is one."""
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
