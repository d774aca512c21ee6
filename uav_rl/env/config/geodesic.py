"""``env.geodesic``: the geodesic distance-to-goal field."""

from __future__ import annotations

from dataclasses import dataclass

from uav_rl.env.config.checks import finite as _finite
from uav_rl.env.config.checks import integer as _integer
from uav_rl.env.config.checks import positive as _positive


@dataclass
class GeodesicConfig:
    """The geodesic distance-to-goal field (``observation=sensor_geodesic``, ``reward.shaping=geodesic``)."""

    resolution: float = 10.0
    """Grid cell size of the field, m (ours: 10 m costs ~3.5 ms a layout on one core, 5 m ~15 ms: python -m bench.perf.generalist_cost)."""
    inflation: float = 5.0
    """Within this distance of an obstacle surface the front travels at ``inflation_speed``, m (ours)."""
    inflation_speed: float = 0.25
    """Relative speed of the front near obstacles, in (0, 1]: paths hugging obstacles cost more (ours)."""
    cap: float = 3000.0
    """Largest geodesic distance observed, m; unreachable cells read this (ours)."""
    window: bool = True
    """Random maps: march each layout on a square around its start and goal (``layouts.WINDOW_PAD`` beyond
    where obstacles are placed; ~2.5x fewer cells, the same field there, and off it the straight distance to
    its edge is added); false: on the whole bounds (ours)."""
    patch: int = 0
    """``sensor_geodesic`` only (other observations ignore it): also observe the field on a ``patch`` x ``patch`` grid around the UAV in its body
    frame (odd, >= 3; 0: off), ``patch_spacing`` apart: for each point but the centre the slope
    (field there - field here) / distance, clipped to [-1, 3] (-1: straight down the way to the goal; large:
    towards an obstacle). The cue's descent direction is one point of it; the patch shows the way ahead (ours)."""
    patch_spacing: float = 15.0
    """Distance between neighbouring patch points, m (one decision's flight at the paper's speed)."""
    background: bool = True
    """Random maps: march the pool's fields in one background process while the env steps and the trainer
    learns (``uav_rl.env.layouts.FieldMarcher``); sensed maps: march half of the fields a step needs at once in a
    partner process (``uav_rl.env.field_partner``). The same numbers as marching them all in the env's process,
    which is what false does, and what happens where ``fork`` or children are not available."""
    max_cells: int = 4_000_000
    """Most grid cells of one layout's field, cells (ours: marching takes ~70 bytes a cell at its peak, so
    ~300 MB and ~1 s on one core at this budget; the paper's bounds at 5 m need 48,400). A fixed map whose bounds
    would need more is marched on the part around its obstacles and goal when that fits (with a warning), else
    refused, as is a random layout's field that does not fit; a random pool holds ``num_envs`` fields and more."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        _positive("geodesic.resolution", self.resolution)
        _positive("geodesic.cap", self.cap)
        if not _finite(self.inflation) or self.inflation < 0:
            raise ValueError(f"geodesic.inflation={self.inflation!r}: must be a finite number >= 0")
        if not _finite(self.inflation_speed) or not 0 < self.inflation_speed <= 1:
            raise ValueError(f"geodesic.inflation_speed={self.inflation_speed!r}: must be in (0, 1]")
        if not _integer(self.patch) or not (self.patch == 0 or (self.patch >= 3 and self.patch % 2 == 1)):
            raise ValueError(f"geodesic.patch={self.patch!r}: must be 0 (off) or an odd integer >= 3")
        _positive("geodesic.patch_spacing", self.patch_spacing)
        if not _integer(self.max_cells) or self.max_cells < 1:
            raise ValueError(f"geodesic.max_cells={self.max_cells!r}: must be an integer >= 1")
