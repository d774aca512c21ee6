"""``env.sensing`` and ``env.map_knowledge``: what the UAV knows of the static obstacles (issue #33).

With ``map_knowledge=full`` (the default, the paper's) the UAV is handed the whole map. With ``sensed`` it knows the
bounds, start and goal and a ``prior`` share of the static obstacles; the rest become known only as cells of a
known-occupancy grid, marked where a beam of the mapping lidar ends on them. Physics, collisions and success are
judged on the true world, always; the geodesic field, the shield and the refiner read the known map.
"""

from __future__ import annotations

from dataclasses import dataclass

from uav_rl.env.config.checks import finite as _finite
from uav_rl.env.config.checks import integer as _integer
from uav_rl.env.config.checks import positive as _positive

MAP_KNOWLEDGE = ("full", "sensed")


@dataclass
class SensingConfig:
    """The mapping lidar and the known-occupancy grid of ``map_knowledge=sensed`` (all ours)."""

    prior: float = 0.0
    """Share of the static obstacles known before the flight, in [0, 1]: each real obstacle is known, whole and
    exact, with this probability, drawn per episode (1: every obstacle, the ``full`` flight bit for bit)."""
    prior_max: float | None = None
    """With a value, each episode draws its prior share uniformly in [``prior``, ``prior_max``] (training on maps
    known in part, from not at all to wholly); null: every episode's share is ``prior``."""
    rays: int = 64
    """Beams of the planar mapping lidar over 360 deg (not the observation's ``n_rays``)."""
    range: float = 150.0
    """Reach of the mapping lidar, m: a beam ending on an obstacle within it marks the cell it ends in."""
    resolution: float | None = None
    """Cell size of the known-occupancy grid, m; null: the geodesic field's (``geodesic.resolution``), whose
    lattice it then shares."""
    refresh: int = 1
    """Decisions between two marches of an env's field from its known map, at least (1: any decision)."""
    refresh_slack: float = 20.0
    """A newly known cell makes the field stale when it lies on a way from the UAV to the goal at most this much
    longer than the field's shortest (its field value plus its distance to the UAV within this of the UAV's
    field value), m: the D* Lite test "a newly known cell blocks the plan"; a cell off every near-shortest way
    marches nothing (the field waits for a cell on one)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        if not _finite(self.prior) or not 0 <= self.prior <= 1:
            raise ValueError(f"sensing.prior={self.prior!r}: must be in [0, 1]")
        if self.prior_max is not None and (not _finite(self.prior_max) or not self.prior <= self.prior_max <= 1):
            raise ValueError(f"sensing.prior_max={self.prior_max!r}: must be in [sensing.prior={self.prior!r}, 1] "
                             "(or null)")
        if not _integer(self.rays) or self.rays < 1:
            raise ValueError(f"sensing.rays={self.rays!r}: must be an integer >= 1")
        _positive("sensing.range", self.range)
        if self.resolution is not None:
            _positive("sensing.resolution", self.resolution)
        if not _integer(self.refresh) or self.refresh < 1:
            raise ValueError(f"sensing.refresh={self.refresh!r}: must be an integer >= 1")
        if not _finite(self.refresh_slack) or self.refresh_slack < 0:
            raise ValueError(f"sensing.refresh_slack={self.refresh_slack!r}: must be a finite number >= 0")
