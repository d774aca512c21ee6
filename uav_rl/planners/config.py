"""Hybrid A*'s search parameters (:mod:`uav_rl.planners.hybrid_astar`): the ``planner`` group of ``plan`` and
``benchmark``, readable without torch (the apps' configs import it)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class PlannerConfig:
    """Search parameters (all ours)."""

    yaw_rates: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.5, 1.0)
    """Yaw rates tried at each node, as fractions of omega_max."""
    xy_resolution: float = 4.0
    """Position bin size, m."""
    heading_bins: int = 48
    """Heading bins over 2π."""
    batch_size: int = 16
    """Frontier nodes expanded per tensor call (1 = textbook A*)."""
    max_expansions: int = 400_000
    """Give up after this many expanded nodes."""
    sensed_margin: float = 10.0
    """``env.map_knowledge=sensed`` only (the replanning pilot, ``PlannerPilot(mode="sensed")``): the search plans on
    the known map for a body this much larger than ``env.uav_radius``, m, and falls back to the body itself where
    that finds no path. A surface seen late (the far side of a circle, the back wall of a trap) then leaves room to
    turn (ours: on held-out maps 18_trap and 06_medium, 4 headings each, 5 m cells, 3, 1, 0 and 0 of the 8 flights
    collided with 0, 5, 10 and 15 m; 15 m flies 5 % longer than 10 m: docs/guide/sensed-planner.md)."""

    def __post_init__(self) -> None:
        if self.batch_size < 1 or self.heading_bins < 1 or self.xy_resolution <= 0:
            raise ValueError(f"planner={vars(self)}: batch_size, heading_bins >= 1 and xy_resolution > 0")
        if self.max_expansions < 1 or not self.yaw_rates:
            raise ValueError(f"planner={vars(self)}: max_expansions >= 1 and at least one yaw rate")
        # NaN passes the comparisons above (and inf the one of xy_resolution): the floats are checked finite too.
        if not math.isfinite(self.xy_resolution):
            raise ValueError(f"planner.xy_resolution={self.xy_resolution!r}: must be a finite number of metres > 0")
        margin = self.sensed_margin
        if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not math.isfinite(margin) or margin < 0:
            raise ValueError(f"planner.sensed_margin={margin!r}: must be a finite number of metres >= 0")
        rates = list(self.yaw_rates)
        if not all(isinstance(r, (int, float)) and math.isfinite(r) and -1 <= r <= 1 for r in rates):
            raise ValueError(f"planner.yaw_rates={rates!r}: must be fractions of omega_max in [-1, 1]")
