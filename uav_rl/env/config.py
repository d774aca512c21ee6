"""Parameters of the UAV world, each with its unit and its source.

Plain dataclasses (no Hydra import): the training app registers them in Hydra's ConfigStore, and
``UAVEnv(**params)`` accepts the same fields as keywords.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

INTEGRATORS = ("rk4", "exact")
OBSERVATIONS = ("paper", "sensor", "sensor_geodesic")
SHAPINGS = ("none", "geodesic")
MIN_PATROL = 40.0
"""Shortest line of a generated patrol, m (shorter ones are dropped)."""


@dataclass
class RewardConfig:
    """Constants of the heuristic reward, eq. (11)-(14)."""

    goal_bonus: float = 10.0
    """r1 when the goal circle is entered this step (eq. 11)."""
    near_obstacle: float = -1.0
    """r1 when the end position is closer than ``d_obs`` to an obstacle surface (eq. 11)."""
    not_closer: float = -1.0
    """r1 when the goal distance did not decrease (eq. 11)."""
    d_obs: float = 10.0
    """Obstacle-proximity threshold d_obs, m (eq. 11; the paper gives no value, our choice)."""
    out_of_bounds: float = -30.0
    """r2 when the UAV leaves the bounds (eq. 12)."""
    c: float = 30.0
    """Constant c of the range term r3 = c - L_step / 2 on the goal step (eq. 13; value ours)."""
    a: float = 10.0
    """Constant a of the distance shaping a / d1 (eq. 14; value ours); d1 is floored at goal_radius."""
    collision_penalty: float = -30.0
    """Reward on touching an obstacle (the paper is silent on collisions; our choice)."""
    shaping: str = "none"
    """``none`` (the paper's reward) or ``geodesic``: adds potential-based shaping F = γΦ(s') − Φ(s) with
    Φ = −geodesic distance / shaping_scale (Ng, Harada & Russell 1999) as its own term, the paper's terms
    untouched; an episode's shaping telescopes to γ^T Φ_end − Φ(s_0) (see reward.potential_shaping)."""
    shaping_scale: float = 10.0
    """Metres of geodesic progress worth 1 reward unit in the shaping (ours)."""
    shaping_gamma: float = 0.99
    """γ of the shaping; it should be the learner's discount (the training config sets it to algo.gamma)."""
    step_cost: float = 0.0
    """Reward added on every decision, <= 0 (not in the paper; 0 is the paper's reward). The UAV flies speed * dt
    metres per decision, so a negative value charges path length directly: unlike potential-based shaping,
    it changes which path is optimal (the lever left by the path-optimality study, docs/studies/path-optimality.md)."""
    scale: float = 1.0
    """Multiplies every term above, the shaping included (the reward-scale study; 1 is the paper's reward)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first constant outside its allowed range."""
        _positive("reward.d_obs", self.d_obs)
        if self.shaping not in SHAPINGS:
            raise ValueError(f"reward.shaping={self.shaping!r}: must be one of {SHAPINGS}")
        _positive("reward.shaping_scale", self.shaping_scale)
        _positive("reward.scale", self.scale)
        shaping_on = self.shaping != "none"  # (checked only when used: it follows algo.gamma in training)
        if shaping_on and (not _finite(self.shaping_gamma) or not 0 <= self.shaping_gamma <= 1):
            raise ValueError(f"reward.shaping_gamma={self.shaping_gamma!r}: must be in [0, 1]")
        for name in ("goal_bonus", "near_obstacle", "not_closer", "out_of_bounds", "c", "a", "collision_penalty",
                     "step_cost"):
            if not _finite(getattr(self, name)):
                raise ValueError(f"reward.{name}={getattr(self, name)!r}: must be a finite float")
        if self.step_cost > 0:
            raise ValueError(f"reward.step_cost={self.step_cost!r}: must be <= 0 (a cost per decision; a "
                             "positive value pays the UAV for flying longer)")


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
    learns (``uav_rl.env.layouts.FieldMarcher``; the same numbers as marching them in the env's process, which
    is what false does, and what happens where ``fork`` or children are not available)."""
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


@dataclass
class EnvConfig:
    """Parameters of :class:`uav_rl.env.UAVEnv`; Table 1 of the paper where it gives a value."""

    speed: float = 15.0
    """Constant airspeed v_p, m/s (Table 1)."""
    omega_max: float = 1.0
    """Yaw-rate bound; the action is clamped to [-omega_max, omega_max], rad/s (Table 1)."""
    dt: float = 1.0
    """Decision interval, s (ours: the paper does not give it)."""
    max_steps: int = 200
    """Decisions per episode before truncation (section V.A)."""
    integrator: str = "rk4"
    """``rk4`` (the paper's fourth-order Runge-Kutta, section IV.A) or ``exact`` (closed-form arc)."""
    initial_heading: float | None = None
    """Initial yaw, rad; ``None`` draws it uniformly in [0, 2π) per episode (Table 1)."""
    observation: str = "paper"
    """``paper`` (s = [s_p, s_o, s_g], section IV.B), ``sensor`` (goal bearing + range finder) or
    ``sensor_geodesic`` (sensor + the geodesic distance to the goal and its descent direction, body frame)."""
    position_scale: float = 300.0
    """Positions and distances are divided by this in observations, m (ours: /300 learned, /1100 not)."""
    n_rays: int = 16
    """Range-finder rays over 360 deg for the ``sensor`` observation (ours)."""
    ray_range: float = 150.0
    """Range-finder reach, m (ours)."""
    collision_substeps: int = 4
    """Chords per step in the swept collision/goal test; arc-vs-chord error 15 m*(1-cos(1/(2*4))) ≈ 0.12 m.
    Moving obstacles are tested exactly within each chord; each may turn at a waypoint at most once per chord."""
    observed_moving: int = 0
    """Nearest moving obstacles (within ``ray_range``) appended to the ``sensor`` observations, 5 entries each:
    body-frame offset / position_scale, body-frame relative velocity / speed, radius / position_scale; empty
    slots are 0 (ours, after NavRL). 0 keeps the observation of static maps."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    random: RandomMapConfig = field(default_factory=RandomMapConfig)
    geodesic: GeodesicConfig = field(default_factory=GeodesicConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)

    def __post_init__(self) -> None:
        if isinstance(self.reward, dict):
            self.reward = _build(RewardConfig, self.reward, "reward")
        if isinstance(self.random, dict):
            self.random = _build(RandomMapConfig, self.random, "random")
        if isinstance(self.geodesic, dict):
            self.geodesic = _build(GeodesicConfig, self.geodesic, "geodesic")
        if isinstance(self.curriculum, dict):
            self.curriculum = _build(CurriculumConfig, self.curriculum, "curriculum")
        self.validate()

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first field outside its allowed range."""
        _positive("speed", self.speed)
        _positive("omega_max", self.omega_max)
        _positive("dt", self.dt)
        _positive("position_scale", self.position_scale)
        _positive("ray_range", self.ray_range)
        if not _integer(self.max_steps) or self.max_steps < 1:
            raise ValueError(f"max_steps={self.max_steps!r}: must be an integer >= 1")
        if not _integer(self.collision_substeps) or self.collision_substeps < 1:
            raise ValueError(f"collision_substeps={self.collision_substeps!r}: must be an integer >= 1")
        if not _integer(self.observed_moving) or self.observed_moving < 0:
            raise ValueError(f"observed_moving={self.observed_moving!r}: must be an integer >= 0")
        if not _integer(self.n_rays) or self.n_rays < 1:
            raise ValueError(f"n_rays={self.n_rays!r}: must be an integer >= 1")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator={self.integrator!r}: must be one of {INTEGRATORS}")
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation={self.observation!r}: must be one of {OBSERVATIONS}")
        if self.initial_heading is not None and not _finite(self.initial_heading):
            raise ValueError(f"initial_heading={self.initial_heading!r}: must be a finite float or null")
        self.random.validate()
        chord = self.random.moving_speed[1] * self.dt / self.collision_substeps
        if self.random.num_moving[1] > 0 and chord > MIN_PATROL:
            raise ValueError(f"random.moving_speed={list(self.random.moving_speed)!r}: a patrol moves {chord:g} m per "
                             f"collision chord (dt / collision_substeps), more than the {MIN_PATROL:g} m shortest "
                             "patrol; raise collision_substeps")
        self.geodesic.validate()
        self.curriculum.validate()
        self.reward.validate()

    @property
    def needs_field(self) -> bool:
        """Whether the geodesic field is computed for each layout."""
        return self.observation == "sensor_geodesic" or self.reward.shaping == "geodesic"

    @classmethod
    def from_kwargs(cls, params: dict[str, Any]) -> EnvConfig:
        """Build from keyword arguments, rejecting unknown names with the list of allowed ones."""
        return _build(cls, params, "env")


_Config = TypeVar("_Config", bound="DataclassInstance")


def _build(cls: type[_Config], params: dict[str, Any], where: str) -> _Config:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(params) - names)
    if unknown:
        raise ValueError(f"{where}: unknown parameter(s) {unknown}; allowed: {sorted(names)}")
    return cls(**params)


def _integer(value: Any) -> bool:
    # bool is an int subclass: max_steps=True would silently mean 1. And an int64, what the tensors hold.
    return isinstance(value, int) and not isinstance(value, bool) and -(2**63) <= value < 2**63


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and abs(float(value)) < float("inf")


def _positive(name: str, value: Any) -> None:
    if not _finite(value) or value <= 0:
        raise ValueError(f"{name}={value!r}: must be a finite number > 0")
