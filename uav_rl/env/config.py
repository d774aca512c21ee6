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
OBSERVATIONS = ("paper", "sensor")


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
    """Range of the start-to-goal direction, rad (the first quadrant, where the paper's bounds leave room)."""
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

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first range or size outside what the generator can use."""
        for name in ("num_circles", "num_rectangles", "circle_radius", "rectangle_size", "goal_distance",
                     "goal_angle"):
            value = list(getattr(self, name))
            if len(value) != 2 or not all(_finite(v) for v in value) or value[0] > value[1]:
                raise ValueError(f"random.{name}={value!r}: must be [low, high] with low <= high")
        for name in ("num_circles", "num_rectangles"):
            low, _ = getattr(self, name)
            if not _integer(low) or low < 0 or not _integer(getattr(self, name)[1]):
                raise ValueError(f"random.{name}={list(getattr(self, name))!r}: must be integers >= 0")
        for name in ("circle_radius", "rectangle_size", "goal_distance"):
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
    """``paper`` (s = [s_p, s_o, s_g], section IV.B) or ``sensor`` (goal bearing + range finder)."""
    position_scale: float = 300.0
    """Positions and distances are divided by this in observations, m (ours: /300 learned, /1100 not)."""
    n_rays: int = 16
    """Range-finder rays over 360 deg for the ``sensor`` observation (ours)."""
    ray_range: float = 150.0
    """Range-finder reach, m (ours)."""
    collision_substeps: int = 4
    """Chords per step in the swept collision/goal test; arc-vs-chord error 15 m*(1-cos(1/(2*4))) ≈ 0.12 m."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    random: RandomMapConfig = field(default_factory=RandomMapConfig)

    def __post_init__(self) -> None:
        if isinstance(self.reward, dict):
            self.reward = _build(RewardConfig, self.reward, "reward")
        if isinstance(self.random, dict):
            self.random = _build(RandomMapConfig, self.random, "random")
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
        if not _integer(self.n_rays) or self.n_rays < 1:
            raise ValueError(f"n_rays={self.n_rays!r}: must be an integer >= 1")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator={self.integrator!r}: must be one of {INTEGRATORS}")
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation={self.observation!r}: must be one of {OBSERVATIONS}")
        if self.initial_heading is not None and not _finite(self.initial_heading):
            raise ValueError(f"initial_heading={self.initial_heading!r}: must be a finite float or null")
        self.random.validate()
        _positive("reward.d_obs", self.reward.d_obs)
        for name in ("goal_bonus", "near_obstacle", "not_closer", "out_of_bounds", "c", "a", "collision_penalty"):
            if not _finite(getattr(self.reward, name)):
                raise ValueError(f"reward.{name}={getattr(self.reward, name)!r}: must be a finite float")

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
    # bool is an int subclass: max_steps=True would silently mean 1.
    return isinstance(value, int) and not isinstance(value, bool)


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and abs(float(value)) < float("inf")


def _positive(name: str, value: Any) -> None:
    if not _finite(value) or value <= 0:
        raise ValueError(f"{name}={value!r}: must be a finite number > 0")
