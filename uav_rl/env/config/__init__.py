"""Parameters of the UAV world, each with its unit and its source.

Plain dataclasses (no Hydra import): the training app registers them in Hydra's ConfigStore, and
``UAVEnv(**params)`` accepts the same fields as keywords.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from uav_rl.env.config.checks import build as _build
from uav_rl.env.config.checks import finite as _finite
from uav_rl.env.config.checks import integer as _integer
from uav_rl.env.config.checks import positive as _positive
from uav_rl.env.config.disturbance import DisturbanceConfig
from uav_rl.env.config.geodesic import GeodesicConfig
from uav_rl.env.config.random_maps import MIN_PATROL, CurriculumConfig, RandomMapConfig
from uav_rl.env.config.reward import SHAPINGS, RewardConfig
from uav_rl.env.config.sensing import MAP_KNOWLEDGE, SensingConfig

INTEGRATORS = ("rk4", "exact")
OBSERVATIONS = ("paper", "sensor", "sensor_geodesic")

__all__ = ["INTEGRATORS", "MAP_KNOWLEDGE", "MIN_PATROL", "OBSERVATIONS", "SHAPINGS", "CurriculumConfig", "DisturbanceConfig", "EnvConfig",
           "GeodesicConfig", "RandomMapConfig", "RewardConfig", "SensingConfig"]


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
    observe_drift: bool = False
    """Append to the ``sensor`` observations the wind the UAV measured along its track (the env's
    ``measured_drift``, :data:`uav_rl.env.disturbance.MEASURED_DRIFT`) in the body frame (forward, left) / speed:
    2 entries, zero before the first decision and in still air (ours: a vehicle's odometry knows its drift)."""
    uav_radius: float = 0.0
    """Radius of the UAV's body, m (ours; 0: the paper's point UAV). Every collision and bounds test, the
    reachability check, the geodesic field, hybrid A*, the visibility bound, the shield and the refiner meet the
    obstacles grown by it (:func:`uav_rl.env.geometry.grow`); the sensors and the observation see them as they
    are. The reward's proximity term d2 and the clearances reported (``static_separation``,
    ``moving_separation``) are the body's clearance: the distance to the surfaces less this radius."""
    map_knowledge: str = "full"
    """What the UAV knows of the static obstacles: ``full`` (the whole map, the paper's) or ``sensed`` (the bounds,
    start, goal and a ``sensing.prior`` share of the obstacles; the rest as the cells its mapping lidar has seen,
    ``env.sensing``; docs/guide/sensed-maps.md). Physics, collisions and success always meet the true world (ours)."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    random: RandomMapConfig = field(default_factory=RandomMapConfig)
    geodesic: GeodesicConfig = field(default_factory=GeodesicConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    sensing: SensingConfig = field(default_factory=SensingConfig)

    def __post_init__(self) -> None:
        if isinstance(self.reward, dict):
            self.reward = _build(RewardConfig, self.reward, "reward")
        if isinstance(self.random, dict):
            self.random = _build(RandomMapConfig, self.random, "random")
        if isinstance(self.geodesic, dict):
            self.geodesic = _build(GeodesicConfig, self.geodesic, "geodesic")
        if isinstance(self.curriculum, dict):
            self.curriculum = _build(CurriculumConfig, self.curriculum, "curriculum")
        if isinstance(self.disturbance, dict):
            self.disturbance = _build(DisturbanceConfig, self.disturbance, "disturbance")
        if isinstance(self.sensing, dict):
            self.sensing = _build(SensingConfig, self.sensing, "sensing")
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
        if not _finite(self.uav_radius) or self.uav_radius < 0:
            raise ValueError(f"uav_radius={self.uav_radius!r}: must be a finite number >= 0")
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
        self.disturbance.validate()
        self.sensing.validate()
        if self.map_knowledge not in MAP_KNOWLEDGE:
            raise ValueError(f"map_knowledge={self.map_knowledge!r}: must be one of {MAP_KNOWLEDGE}")
        if self.sensed and self.observation == "paper":
            raise ValueError("map_knowledge='sensed': needs observation='sensor' or 'sensor_geodesic' (the paper "
                             "observation lists every obstacle of the map)")
        if not isinstance(self.observe_drift, bool):
            raise ValueError(f"observe_drift={self.observe_drift!r}: must be true or false")
        if self.observe_drift and self.observation == "paper":
            raise ValueError(f"observe_drift={self.observe_drift!r}: needs observation='sensor' or 'sensor_geodesic' "
                             "(the paper observation is the paper's, entry for entry)")
        if self.disturbance.perturbs_rays and self.observation == "paper":
            name = "range_noise" if self.disturbance.range_noise > 0 else "dropout"
            raise ValueError(f"disturbance.{name}={getattr(self.disturbance, name)!r}: must be 0 with "
                             "observation='paper' (it has no range finder to perturb)")

    @property
    def needs_field(self) -> bool:
        """Whether the geodesic field is computed for each layout."""
        return self.observation == "sensor_geodesic" or self.reward.shaping == "geodesic"

    @property
    def sensed(self) -> bool:
        """Whether the UAV knows only what its mapping lidar has seen (``map_knowledge=sensed`` with a prior share that
        can be below 1; ``prior=1`` leaves ``prior_max`` no room: the whole map)."""
        return self.map_knowledge == "sensed" and self.sensing.prior < 1

    @property
    def sensing_resolution(self) -> float:
        """Cell size of the known-occupancy grid, m (``sensing.resolution``, else the field's)."""
        return self.sensing.resolution if self.sensing.resolution is not None else self.geodesic.resolution

    @classmethod
    def from_kwargs(cls, params: dict[str, Any]) -> EnvConfig:
        """Build from keyword arguments, rejecting unknown names with the list of allowed ones."""
        return _build(cls, params, "env")
