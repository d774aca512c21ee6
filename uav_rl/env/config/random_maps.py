"""``env.random`` and ``env.curriculum``: the random map generator's ranges and the curriculum over them."""

from __future__ import annotations

from dataclasses import dataclass

from uav_rl.env.config.checks import finite as _finite
from uav_rl.env.config.checks import integer as _integer
from uav_rl.env.config.checks import positive as _positive

MIN_PATROL = 40.0
"""Shortest line of a generated patrol, m (shorter ones are dropped)."""


@dataclass
class RandomMapConfig:
    """Ranges of the ``random`` map generator (all ours: the paper publishes no maps)."""

    num_circles: tuple[int, int] = (4, 10)
    """Inclusive range of circular obstacles drawn per map (those within ``clearance`` of start or goal are
    then dropped, so a map can hold fewer)."""
    num_rectangles: tuple[int, int] = (0, 4)
    """Inclusive range of rectangular obstacles per map."""
    circle_radius: tuple[float, float] = (12.0, 35.0)
    """Range of circle radii, m."""
    rectangle_size: tuple[float, float] = (15.0, 70.0)
    """Range of each rectangle side, m."""
    goal_distance: tuple[float, float] = (250.0, 400.0)
    """Range of the straight start-goal distance, m (the built-in maps use 353.6 m)."""
    goal_angle: tuple[float, float] = (0.0, 1.5707963267948966)
    """Range of the start-to-goal direction, rad (the first quadrant, where the paper's bounds leave room);
    a goal outside the bounds (less ``clearance``) is drawn again, so (0, 2π) means "any direction the bounds
    allow"."""
    num_structures: tuple[int, int] = (0, 0)
    """Inclusive range of concave structures per map (U-shapes, dead-end corridors, walls with one gap), each
    made of axis-aligned wall rectangles across the start-goal line, opening towards the start (ours)."""
    structure_size: tuple[float, float] = (50.0, 110.0)
    """Range of a structure's width and depth, m (ours)."""
    wall_thickness: float = 8.0
    """Thickness of a structure's walls, m (ours)."""
    gap: tuple[float, float] = (30.0, 45.0)
    """Range of the opening of a wall with one gap, m (ours: wider than two turn radii is not needed, 2 x
    the 15 m step is)."""
    num_moving: tuple[int, int] = (0, 0)
    """Inclusive range of patrols (moving circles) per map, each going back and forth along a straight line
    that crosses the start-goal line (ours; the default keeps maps static)."""
    moving_speed: tuple[float, float] = (2.0, 8.0)
    """Range of a patrol's speed, m/s (ours; the UAV flies 15)."""
    moving_radius: tuple[float, float] = (8.0, 15.0)
    """Range of a patrol's radius, m (ours)."""
    moving_span: tuple[float, float] = (80.0, 240.0)
    """Range of a patrol's line length, m (ours; clipped to the bounds, and patrols shorter than
    ``MIN_PATROL`` m after clipping are dropped)."""
    margin: float = 60.0
    """Obstacles are placed in the start-goal bounding box grown by this margin, m."""
    clearance: float = 30.0
    """Free distance kept around start and goal, m."""
    grid_cell: float = 10.0
    """Cell size of the occupancy grid of the reachability check, m."""
    max_tries: int = 20
    """Resampling attempts for an unreachable layout before giving up with an error."""
    batch: int = 64
    """Layouts generated at a time (a pool the resets draw from: one batched check is cheaper than many small ones)."""

    @property
    def circle_slots(self) -> int:
        """Circle slots per layout (at least 1)."""
        return max(self.num_circles[1], 1)

    @property
    def rectangle_slots(self) -> int:
        """Rectangle slots per layout: the free rectangles (at least 1 slot) and three walls per structure."""
        return max(self.num_rectangles[1], 1) + 3 * self.num_structures[1]

    @property
    def moving_slots(self) -> int:
        """Patrol slots per layout (0: static maps)."""
        return self.num_moving[1]

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first range or size outside what the generator can use."""
        for name in ("num_circles", "num_rectangles", "num_structures", "circle_radius", "rectangle_size",
                     "goal_distance", "goal_angle", "structure_size", "gap", "num_moving", "moving_speed",
                     "moving_radius", "moving_span"):
            value = list(getattr(self, name))
            if len(value) != 2 or not all(_finite(v) for v in value) or value[0] > value[1]:
                raise ValueError(f"random.{name}={value!r}: must be [low, high] with low <= high")
        for name in ("num_circles", "num_rectangles", "num_structures", "num_moving"):
            low, _ = getattr(self, name)
            if not _integer(low) or low < 0 or not _integer(getattr(self, name)[1]):
                raise ValueError(f"random.{name}={list(getattr(self, name))!r}: must be integers >= 0")
        if self.moving_speed[0] < 0:
            raise ValueError(f"random.moving_speed={list(self.moving_speed)!r}: must be >= 0")
        _positive("random.wall_thickness", self.wall_thickness)
        for name in ("circle_radius", "rectangle_size", "goal_distance", "structure_size", "gap", "moving_radius",
                     "moving_span"):
            if getattr(self, name)[0] <= 0:
                raise ValueError(f"random.{name}={list(getattr(self, name))!r}: must be > 0")
        _positive("random.grid_cell", self.grid_cell)
        for name in ("margin", "clearance"):
            if not _finite(getattr(self, name)) or getattr(self, name) < 0:
                raise ValueError(f"random.{name}={getattr(self, name)!r}: must be a finite number >= 0")
        if not _integer(self.batch) or self.batch < 1:
            raise ValueError(f"random.batch={self.batch!r}: must be an integer >= 1")
        if not _integer(self.max_tries) or self.max_tries < 1:
            raise ValueError(f"random.max_tries={self.max_tries!r}: must be an integer >= 1")


@dataclass
class CurriculumConfig:
    """``env.curriculum``: random maps whose obstacle counts rise with the training success (ours).

    At level L in (0, 1] each count range ``[low, high]`` of ``env.random`` (circles, boxes, structures,
    patrols) is drawn from ``[low, low + round(L x (high - low))]``; level 1 is the ranges themselves. The
    level starts at ``start`` and rises by ``step`` whenever at least ``success`` of the last ``episodes``
    training episodes (counted over every env of the batch) reached the goal. New layouts are drawn at the new
    level from the next pool refill (``random.batch`` layouts a refill). Evaluation, ``benchmark`` and ``fly``
    always fly the full ranges.
    """

    enabled: bool = False
    """Raise the obstacle counts with the training success (``map=random`` only)."""
    start: float = 0.25
    """The level training starts at, in (0, 1]."""
    step: float = 0.25
    """How much the level rises at a time, in (0, 1]."""
    success: float = 0.9
    """The training success rate over the last ``episodes`` episodes that raises the level, in [0, 1]."""
    episodes: int = 512
    """Training episodes per decision (each window of this many ended episodes is judged once)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        for name in ("start", "step"):
            value = getattr(self, name)
            if not _finite(value) or not 0 < value <= 1:
                raise ValueError(f"curriculum.{name}={value!r}: must be in (0, 1]")
        if not _finite(self.success) or not 0 <= self.success <= 1:
            raise ValueError(f"curriculum.success={self.success!r}: must be in [0, 1]")
        if not _integer(self.episodes) or self.episodes < 1:
            raise ValueError(f"curriculum.episodes={self.episodes!r}: must be an integer >= 1")
