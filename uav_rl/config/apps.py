"""The configs of the apps that fly a trained policy (evaluate, benchmark, fly, distil) and of the planner.

They share one base, :class:`PolicyAppConfig` (checkpoint, seed, device, num_threads; one device default, the
CPU: a flight of 1-200 UAVs gains nothing from a GPU), and the apps that fly a policy the user chooses how to fly
share :class:`FlightAppConfig` (shield, refine, refine_slack). Every dataclass validates itself; app code keeps
only the checks that read files (the map, the checkpoint).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from uav_rl.config.checks import (
    ConfigError,
    check,
    check_at_least,
    check_device,
    check_finite_at_least,
    check_positive_finite,
    check_seed,
    check_slack,
    check_threads,
)
from uav_rl.config.train import EvalConfig, TrainEnvConfig, check_shaping_gamma
from uav_rl.env.config import MAP_KNOWLEDGE, DisturbanceConfig, SensingConfig
from uav_rl.planners.config import PlannerConfig


@dataclass
class PolicyAppConfig:
    """What every app that loads a trained policy takes."""

    checkpoint: Any = None
    """A checkpoint written by ``uav_rl.train`` or ``uav_rl.distil``, a run dir (its ``checkpoints/best.pt``) or
    the name of a shipped policy; null: the shipped default (``uav_rl.checkpoint.PRETRAINED``)."""
    seed: int = 0
    """Seeds the flights' initial headings (and random layouts)."""
    device: str = "cpu"
    """cpu, cuda or auto (cuda when available)."""
    num_threads: int = 1
    """Torch threads (1 on a 2-core machine: contended threads collapse throughput)."""

    def __post_init__(self) -> None:
        check_device(self.device)
        check_at_least("num_threads", self.num_threads, 1)
        check_threads("num_threads", self.num_threads)
        check_seed("seed", self.seed)


@dataclass
class FlightAppConfig(PolicyAppConfig):
    """How ``evaluate``, ``benchmark`` and ``fly`` fly the policy: bare, inside the shield, or inside the refiner."""

    shield: bool | None = None
    """Fly inside the lookahead shield (``uav_rl.planners.shield``), which replaces a yaw rate that has no
    collision-free continuation over the next 4 decisions; the outputs gain the share it replaced. null: as the
    checkpoint was trained (inside the shield if its training config has ``shield=true``)."""
    refine: bool = False
    """Fly inside the lookahead as a local planner (``uav_rl.planners.shield.Refiner``): each decision the policy's
    yaw rate and 17 others are flown ahead (5 decisions for safety), and the one whose safe continuation is nearest
    the goal after 4 on a geodesic field (a fixed map's on 2.5 m cells; a random pool's own) is flown: the
    policy's, unless another is ``refine_slack`` m better; where none is safe, the shield decides. Not learned: off
    by default, and policies are compared without it."""
    refine_slack: float = 3.0
    """With ``refine``: metres by which another yaw rate's lookahead must beat the policy's to replace it (0: the
    planner alone decides; larger: the policy flies more of its own decisions)."""
    shield_margin: float = 0.0
    """Metres the shield's (and the refiner's) lookahead keeps clear beyond the body: it plans for a body of
    ``env.uav_radius + shield_margin``. Its model is the nominal one, which knows no wind: about (wind + gust) x dt
    covers one decision's drift (ours; 0: the body only, as trained)."""
    shield_drift: bool | None = None
    """The shield's (and the refiner's) lookahead flies its rollouts in the wind as the UAV estimates it from its own
    track (the mean drift of the decisions flown so far: each one's displacement less the nominal model's), held over
    the horizon, instead of in still air. Changes nothing without ``env.disturbance.wind`` or ``gust``; the next gust
    stays unknown (``shield_margin`` covers it). null: as the policy was trained (its ``shield_drift``)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_slack(self.refine_slack)
        check_finite_at_least("shield_margin", self.shield_margin, 0)
        check(not (self.shield_drift and self.shield is False), "shield", False,
              "true or null with shield_drift=true (the drift is the shield's prediction)")
        check(not (self.refine and self.shield is False), "shield", False,
              "true or null with refine=true (the refiner keeps the shield's safety test)")


@dataclass
class DisturbanceOverrides:
    """``env.disturbance`` of ``benchmark`` and ``fly``: each knob given replaces the checkpoint's stored one
    (:class:`uav_rl.env.config.DisturbanceConfig`, its units and checks); null keeps the stored value (0 unless the
    policy was trained with disturbances)."""

    wind: float | None = None
    """Steady wind, m/s (direction drawn per episode)."""
    wind_low: float | None = None
    """Slowest steady wind, m/s: each episode's speed uniform in [wind_low, wind] (null with ``wind`` given: that
    wind in every episode)."""
    gust: float | None = None
    """Largest gust, m/s (drawn per decision)."""
    range_noise: float | None = None
    """Beam noise standard deviation, m."""
    dropout: float | None = None
    """Share of beams returning max range, in [0, 1]."""
    delay: int | None = None
    """Command latency, decisions."""

    def __post_init__(self) -> None:
        given = self.given()
        if "wind" not in given:  # wind_low alone is checked against the stored wind (PolicyCheckpoint.with_changes)
            given.pop("wind_low", None)
        DisturbanceConfig(**given)  # each given knob refused here in one line, as train's are

    def given(self) -> dict[str, Any]:
        """The knobs set on the command line."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}


@dataclass
class SensingOverrides:
    """``env.sensing`` of ``benchmark`` and ``fly`` (:class:`uav_rl.env.config.SensingConfig`, its units and checks):
    each knob given replaces the checkpoint's stored one; null keeps it."""

    prior: float | None = None
    """Share of the static obstacles known before the flight, in [0, 1]."""
    prior_max: float | None = None
    """With a value, each episode draws its share uniformly in [prior, prior_max]."""
    rays: int | None = None
    """Beams of the mapping lidar."""
    range: float | None = None
    """Reach of the mapping lidar, m."""
    resolution: float | None = None
    """Cell size of the known-occupancy grid, m (null: the stored one, by default the field's)."""
    refresh: int | None = None
    """Decisions between two marches of a field, at least."""
    refresh_slack: float | None = None
    """How far off the field's shortest way a newly known cell still makes it stale, m."""

    def __post_init__(self) -> None:
        SensingConfig(**self.given())

    def given(self) -> dict[str, Any]:
        """The knobs set on the command line."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}


@dataclass
class FlownEnvConfig:
    """The ``env`` group of ``benchmark`` and ``fly``: what they may change of the checkpoint's env besides the map."""

    disturbance: DisturbanceOverrides = field(default_factory=DisturbanceOverrides)
    uav_radius: float | None = None
    """The UAV's body radius, m (``uav_rl.env.EnvConfig.uav_radius``); null: the checkpoint's."""
    map_knowledge: str | None = None
    """``full`` or ``sensed`` (``uav_rl.env.EnvConfig.map_knowledge``); null: the checkpoint's."""
    sensing: SensingOverrides = field(default_factory=SensingOverrides)

    def __post_init__(self) -> None:
        radius = self.uav_radius
        finite = isinstance(radius, (int, float)) and not isinstance(radius, bool) and math.isfinite(radius)
        check(radius is None or (finite and radius >= 0), "env.uav_radius", radius, "a finite number >= 0 (or null)")
        knowledge = self.map_knowledge
        check(knowledge is None or knowledge in MAP_KNOWLEDGE, "env.map_knowledge", knowledge,
              f"one of {list(MAP_KNOWLEDGE)} (or null)")

    def changes(self) -> dict[str, Any]:
        """The stored config's changes (dotted key -> value, for ``PolicyCheckpoint.with_changes``; none where null)."""
        body = {} if self.uav_radius is None else {"env.uav_radius": self.uav_radius}
        if self.map_knowledge is not None:
            body["env.map_knowledge"] = self.map_knowledge
        body.update({f"env.sensing.{name}": value for name, value in self.sensing.given().items()})
        return {**body, **{f"env.disturbance.{name}": value for name, value in self.disturbance.given().items()}}


@dataclass
class EvaluateConfig(FlightAppConfig):
    """Top level of ``python -m uav_rl.evaluate``: the checkpoint's stored config is the default; the
    overrides given on the command line (``env=...``, ``env.*``, ``eval.*``, ``seed``) replace its values."""

    env: TrainEnvConfig = field(default_factory=TrainEnvConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_shaping_gamma(self.env)


@dataclass
class BenchmarkConfig(FlightAppConfig):
    """Top level of ``python -m uav_rl.benchmark``: checkpoints flown on every map of a suite."""

    checkpoint: Any = None
    """A checkpoint or run dir, a list of them (a side-by-side table), or null for the shipped default."""
    suite: str = "heldout"
    """A suite under uav_rl/benchmarks/ (paper, heldout, moving) or a directory of map YAML files."""
    episodes: int = 100
    """Deterministic episodes per map, from random initial headings."""
    planner_episodes: int = 4
    """Successful episodes per map whose path is also compared with hybrid A* from the same heading
    (~0.3-1 s a plan; 0 skips the planner)."""
    paths_per_map: int = 4
    """Paths drawn per panel of the grid figure (the first checkpoint's)."""
    seed: int = 0
    """Seeds the initial headings (episode i of every map and checkpoint starts from the same heading)."""
    env: FlownEnvConfig = field(default_factory=FlownEnvConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_at_least("episodes", self.episodes, 1)
        check_at_least("paths_per_map", self.paths_per_map, 1)
        check_at_least("planner_episodes", self.planner_episodes, 0)


RUNTIMES = ("auto", "exported", "torch")
"""``fly``'s ``runtime``: see :attr:`FlyConfig.runtime`."""


@dataclass
class FlyConfig(FlightAppConfig):
    """Top level of ``python -m uav_rl.fly``: one episode of a policy on one map."""

    map: str = "???"
    """A YAML map file or a built-in name (simple, mixed, dense)."""
    heading: float | None = None
    """Initial heading, rad; null draws one from ``seed``."""
    env: FlownEnvConfig = field(default_factory=FlownEnvConfig)
    runtime: str = "auto"
    """What flies the policy: ``exported`` (its exported files, ``policy.onnx`` through ONNX Runtime with the numpy
    observation and shield of :mod:`uav_rl.export`: no torch, the flight a fraction of a second), ``torch`` (the
    env and the checkpoint), or ``auto``: exported where that flies the same flight (a shipped policy or an export
    dir, a given heading, the whole map known, no refiner, no env changes), else torch."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check(self.runtime in RUNTIMES, "runtime", self.runtime, f"one of {list(RUNTIMES)}")
        if self.map == "random":
            raise ConfigError("map='random': fly needs a fixed layout (a YAML file or simple, mixed, dense)")
        check(self.heading is None or math.isfinite(self.heading), "heading", self.heading,
              "a finite number of radians (or null)")


@dataclass
class DistilConfig(PolicyAppConfig):
    """Top level of ``python -m uav_rl.distil``: the refiner distilled into a policy by DAgger (Ross et al. 2011).

    Each iteration flies ``num_envs`` UAVs for ``steps`` decisions on the checkpoint's training map, each decision
    flown by the refiner (the teacher) with probability ``teacher_share * teacher_decay ** iteration`` and by the
    policy otherwise; every state visited is labelled with the refiner's yaw rate, kept (up to ``buffer``), and the
    policy's deterministic yaw rate is regressed on all the labels kept for ``epochs`` passes."""

    checkpoint: Any = None
    """The policy to start from, whose training config (env, observation, network, shield) the distilled one keeps:
    a checkpoint, a run dir (its best.pt) or a shipped name; null: the shipped default (``generalist_distilled``, itself
    ``generalist_shielded`` distilled: distilling it again goes on from there)."""
    seed: int = 0
    """Seeds the training env's layouts and headings, who flies each decision, and the minibatch order."""
    iterations: int = 10
    """DAgger iterations: collect, then fit on everything labelled so far, then evaluate."""
    steps: int = 300
    """Decisions per UAV per iteration (episodes run on over iterations; a finished one restarts)."""
    num_envs: int = 64
    """UAVs flown at once while collecting (each iteration labels ``num_envs * steps`` decisions)."""
    teacher_share: float = 1.0
    """The share of decisions the refiner flies in the first iteration (1: only the refiner's states)."""
    teacher_decay: float = 0.5
    """That share's factor per iteration (DAgger's beta_i = teacher_share * teacher_decay ** i)."""
    epochs: int = 16
    """Passes over the labels kept, per iteration."""
    minibatch_size: int = 512
    """Labels per gradient step."""
    lr: float = 3e-4
    """Adam's learning rate on the actor's weights (the critic is kept as it was)."""
    buffer: int = 1_000_000
    """Labelled decisions kept, the oldest dropped first (at least ``num_envs``: one decision of every UAV)."""
    refine_slack: float = 3.0
    """The teacher's slack (``uav_rl.planners.shield.Refiner``): a label keeps the policy's own yaw rate unless
    another's lookahead is this many metres better."""
    shield_margin: float = 0.0
    """Metres the teacher's lookahead keeps clear beyond the body (it plans for a body of ``env.uav_radius +
    shield_margin``): labels that keep that clearance, which the student then keeps without a shield (0: the body)."""
    eval_episodes: int = 100
    """Evaluation episodes after each iteration, flown as the policy is flown (inside the shield if it was trained
    in one) on the checkpoint's evaluation env; ``checkpoints/best.pt``: the best of them, the start included."""
    progress: bool = True
    """A tqdm bar over the decisions collected."""
    resume: str | None = None
    """The ``checkpoints/last.pt`` (or the run dir) of a distillation stopped by SIGTERM / Ctrl-C, to go on from
    exactly where it stopped: the same settings, except ``iterations`` (at least those it finished), ``device``,
    ``num_threads`` and ``progress``. null: start from ``checkpoint``."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("iterations", "steps", "num_envs", "epochs", "minibatch_size", "buffer", "eval_episodes"):
            check_at_least(name, getattr(self, name), 1)
        check(self.buffer >= self.num_envs, "buffer", self.buffer, f"at least num_envs={self.num_envs}")
        check(0 <= self.teacher_share <= 1, "teacher_share", self.teacher_share, "in [0, 1]")
        check(0 <= self.teacher_decay <= 1, "teacher_decay", self.teacher_decay, "in [0, 1]")
        check_positive_finite("lr", self.lr)
        check_slack(self.refine_slack)
        check_finite_at_least("shield_margin", self.shield_margin, 0)


EXPORT_FORMATS = ("onnx", "pt2")


@dataclass
class ExportConfig(PolicyAppConfig):
    """Top level of ``python -m uav_rl.export``: a policy's deterministic yaw rate as a file that runs without this
    repository (``policy.onnx`` or ``policy.pt2``), its observation layout (``policy.json``) and the numpy
    reference of the observation (``observation.py``)."""

    format: str = "onnx"
    """``onnx`` (ONNX Runtime, the deployment stacks' runtime) or ``pt2`` (``torch.export``, for PyTorch runtimes)."""
    out: str = ""
    """The directory the files are written into (made if missing; files of the same names are replaced)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check(self.format in EXPORT_FORMATS, "format", self.format, f"one of {list(EXPORT_FORMATS)}")
        check(bool(str(self.out).strip()), "out", self.out, "a directory to write the export into")


@dataclass
class PlanConfig:
    """Top level of ``python -m uav_rl.plan``: the env (map, kinematics, initial_heading) and the search."""

    env: TrainEnvConfig = field(default_factory=TrainEnvConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    num_threads: int = 1
    """Torch threads."""

    def __post_init__(self) -> None:
        if self.env.map == "random":
            raise ConfigError("env.map='random': the planner needs a fixed layout (a built-in name or a YAML file)")
        if self.env.initial_heading is None:
            raise ConfigError("env.initial_heading=null: the planner needs a start heading in rad, e.g. 0.785")
        check_at_least("num_threads", self.num_threads, 1)
        check_threads("num_threads", self.num_threads)
        check_shaping_gamma(self.env)
