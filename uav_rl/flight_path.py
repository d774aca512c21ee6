"""What a flight of the planner is and takes: :class:`FlightPath` (what ``python -m uav_rl.fly`` writes as
``path.json``), :class:`Pose`, the map sources the API reads, and :class:`PoseError`.

Plain records (numpy, no torch): :class:`uav_rl.api.Planner` (the env, torch) and the exported runtime
(:mod:`uav_rl.export.runtime`, numpy and ONNX Runtime) both return a :class:`FlightPath`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from uav_rl.env.maps import MapSpec

if TYPE_CHECKING:
    from uav_rl.env.sensing import KnownCells

__all__ = ["FlightPath", "MapSource", "Pose", "PoseError", "outcome"]

MapSource = str | Path | dict[str, Any] | MapSpec
"""A map as the API takes it: a YAML file, a built-in name, a dict in the map format, or a :class:`MapSpec`."""


class PoseError(ValueError):
    """A pose the planner cannot decide for: not finite, or outside the map's bounds (one line naming it)."""


class Pose(NamedTuple):
    """Where the UAV is: position in m, heading in rad (any value; taken modulo 2π)."""

    x: float
    y: float
    heading: float


def outcome(success: bool, collision: bool, out_of_bounds: bool) -> str:
    """How an episode ended: ``success``, ``collision``, ``out_of_bounds`` or ``timeout``."""
    return "success" if success else "collision" if collision else "out_of_bounds" if out_of_bounds else "timeout"


@dataclass(frozen=True)
class FlightPath:
    """One flight of the policy on a map: what ``fly`` computes and writes as ``path.json``.

    ``positions [T + 1, 2]`` (m) and ``headings [T + 1]`` (rad in [0, 2π)) from the start to where the episode
    ended; ``yaw_rates [T]`` (rad/s, as flown: clamped to ``[-omega_max, omega_max]``, the shield's where it
    replaced the policy's); ``length``: metres flown up to the goal circle's edge (speed x time), and
    ``decision_length`` the whole decisions' (the paper's count); ``outcome``: :func:`outcome`'s word;
    ``shielded``: decisions the shield or the refiner changed (None when flown bare); ``static_clearance`` and
    ``patrol_clearance``: the body's closest approach to a static obstacle and to a patrol, m (None: none on the map).
    """

    map: MapSpec
    positions: np.ndarray
    headings: np.ndarray
    yaw_rates: np.ndarray
    length: float
    outcome: str
    steps: int
    initial_heading: float
    shielded: int | None
    decision_length: float | None = None
    static_clearance: float | None = None
    patrol_clearance: float | None = None
    known: KnownCells | None = None  # env.map_knowledge=sensed: the map as the UAV knew it when the flight ended
    discovered: float | None = None  # sensed: the share of the map's obstacles it knew then

    @property
    def success(self) -> bool:
        return self.outcome == "success"
