"""Structured configs: dataclass schemas stored in Hydra's ConfigStore.

The YAML files under ``conf/`` start from these schemas (``defaults: [base_..., _self_]``), so a mistyped
key or a wrong type fails at start with Hydra's own message; :func:`validate` checks the ranges.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore

from torchrl_fd import CRITIC_MODES, WEIGHT_SCHEMES
from uav_rl.env.config import EnvConfig
from uav_rl.planners.hybrid_astar import PlannerConfig
from uav_rl.value_norm import VALUE_NORMS

# The Hydra config tree, by absolute path: the apps work however they are started (python -m, import, tests).
CONF_DIR = str(Path(__file__).resolve().parents[1] / "conf")

ALGORITHMS = ("ppo", "fdppo")
POLICIES = ("tanh_normal", "gaussian")
LOGGERS = ("wandb", "csv", "tensorboard", "none")
# Top-level fields that change how a run is run, logged or stored, not what it learns (resume may change them;
# compare does not group runs by them).
BOOKKEEPING_FIELDS = ("checkpoint", "logger", "progress", "device", "num_threads")
CRITIC_LOSSES = ("l2", "l1", "smooth_l1")  # torchrl.objectives.utils.distance_loss


@dataclass
class TrainEnvConfig(EnvConfig):
    """The ``env`` group: an :class:`EnvConfig` plus the map and the batch size."""

    map: str = "mixed"
    """Built-in name (simple, mixed, dense, random) or a path to a YAML map."""
    num_envs: int = 128
    """UAVs simulated in parallel by the collector (128 x 16 steps per 2048-frame batch: see docs/PERFORMANCE.md,
    time to solve, for the layouts measured)."""
    compile: bool = False
    """torch.compile the training env's step (TorchRL's ``EnvBase.compile``; fixed maps only): ~1.7x the
    collector's frames/s (1.1-1.3x end to end) after 12-33 s of compilation on first use, so it pays on long runs
    only (docs/PERFORMANCE.md)."""

    def env_fields(self) -> dict[str, Any]:
        """The :class:`EnvConfig` fields alone (UAVEnv's keywords), without ``map`` and ``num_envs``."""
        return {f.name: getattr(self, f.name) for f in fields(EnvConfig)}


@dataclass
class FDConfig:
    """``algo.fd``: the frequency decomposition of FD-PPO (torchrl_fd.FrequencyDecompositionReturn)."""

    k: float = 2.0
    """Base of the frequency decomposition, eq. (6)-(7)."""
    num_segments: int = 6
    """M, the number of frequency segments, eq. (8)."""
    weights: Any = "sqrt"
    """Segment weights ω_j of eq. (8): geometric (k^j: exactly PPO), uniform (the paper), sqrt (k^(j/2), our
    default) or a list of M non-negative numbers."""
    critic_heads: str = "shared"
    """``shared`` (one V_FD head, eq. 9) or ``per_segment`` (one value head per frequency segment)."""
    normalize_segments: bool = False
    """Regress each head on its value target divided by the largest value the decomposition allows, so every
    target lies in [-1, 1] (Spectral DQN's critic; uav_rl.value_norm). Not combined with ``algo.value_norm``."""


@dataclass
class AlgoConfig:
    """The ``algo`` group: PPO hyper-parameters; ``fd`` turns PPO into FD-PPO."""

    name: str = "ppo"
    """The algorithm's label in run names and summaries: ``ppo`` (no ``fd``) or ``fdppo`` (with ``fd``)."""
    gamma: float = 0.99
    """Discount factor (paper section V.A)."""
    lmbda: float = 0.95
    """GAE lambda; 1.0 gives the paper's Monte-Carlo returns."""
    clip_epsilon: float = 0.2
    """PPO clip range ε (paper section V.A)."""
    epochs: int = 10
    """Passes over each collected batch (the paper's template uses K = 80 full-batch epochs)."""
    frames_per_batch: int = 2048
    """Frames collected between updates (num_envs x steps)."""
    minibatch_size: int = 256
    """Frames per gradient step (8 per batch and epoch by default: 80 Adam steps per batch; 512 solves mixed
    faster but PPO on dense worse, docs/PERFORMANCE.md)."""
    lr_actor: float = 3.0e-4
    """Actor learning rate (paper section V.A)."""
    lr_critic: float = 1.0e-3
    """Critic learning rate (the template's 1e-3)."""
    anneal_lr: bool = False
    """Decay both learning rates linearly to 0 over total_frames."""
    entropy_coeff: float = 0.0
    """Entropy bonus c2 of eq. (5)/(10)."""
    critic_coeff: float = 0.5
    """Value-loss weight c1 of eq. (5)/(10)."""
    max_grad_norm: float = 0.5
    """Global gradient-norm clip."""
    normalize_advantage: bool = True
    """Standardise advantages per minibatch (ours; the template does it per batch)."""
    hidden_sizes: list[int] = field(default_factory=lambda: [64, 64])
    """Hidden layer widths of both actor and critic MLPs."""
    activation: str = "tanh"
    """Hidden activation: tanh or relu."""
    policy: str = "tanh_normal"
    """``tanh_normal`` (learned state-independent std, squashed to the yaw-rate bounds) or ``gaussian``
    (the template's fixed std, decayed on a schedule; the env clamps the action)."""
    action_std_init: float = 0.6
    """Initial std of the action distribution (the template's 0.6)."""
    action_std_decay: float = 0.05
    """gaussian only: std decrement per ``action_std_decay_frames`` (the template's 0.05)."""
    action_std_decay_frames: int = 250_000
    """gaussian only: frames between std decrements (the template's 250k)."""
    action_std_min: float = 0.1
    """gaussian only: std floor (the template's 0.1)."""
    critic_loss: str = "l2"
    """Value-loss type of ClipPPOLoss: l2 (the template's MSE), l1 or smooth_l1."""
    adam_eps: float = 1.0e-5
    """Adam's epsilon (CleanRL / the PPO implementation details use 1e-5, not torch's 1e-8)."""
    value_norm: str = "none"
    """What the critic regresses: ``none`` (the value), ``returns`` (standardised by the running mean and std of
    the returns), ``popart`` (``returns`` with the output layer rescaled to preserve the values) or ``symlog``
    (DreamerV3); see uav_rl.value_norm."""
    fd: FDConfig | None = None
    """FD-PPO's frequency decomposition; absent (null) for PPO, which runs GAE on the raw reward."""
    compile: bool = False
    """torch.compile the ClipPPOLoss of the update (its forward and, through AOTAutograd, its backward; inductor):
    a minibatch step in ~0.6x eager's time on CPU, after seconds of compilation before the first update (2-18 s
    measured with inductor's on-disk cache warm; more the first time on a machine), so it pays on long runs only
    (docs/PERFORMANCE.md, update-levers). Float rounding differs from eager (~1e-7; with entropy_coeff > 0 the
    entropy's random sample differs too); same-seed runs with it reproduce each other."""


@dataclass
class LoggerConfig:
    """The ``logger`` group (torchrl.record.loggers)."""

    backend: str = "wandb"
    """wandb, csv, tensorboard or none."""
    mode: str = "offline"
    """wandb only: offline (default, no network needed) or online."""
    project: str = "uav-rl"
    """wandb only: project name."""
    interval_frames: int = 4096
    """Frames between training-metric log lines (at most once per batch)."""


@dataclass
class EvalConfig:
    episodes: int = 200
    """Deterministic evaluation episodes (the paper tests 200), run as one batch of envs."""
    interval_frames: int = 8192
    """Frames between evaluations; one more runs at the end."""
    seed_offset: int = 10_000
    """The evaluation env is seeded with seed + seed_offset, apart from the training env."""
    target_success: float = 0.975
    """frames_to_target is the first evaluation at or above this success rate (Table 2's 97.5 %)."""
    trajectories: int = 12
    """Evaluation paths drawn in trajectories.png."""
    render: str = "none"
    """evaluate only: ``none``, ``png`` (trajectories.png) or ``gif`` (trajectories.png and trajectories.gif, an
    animation of the first ``gif_episodes`` paths with the obstacles moving); ``true`` / ``false`` mean png / none."""
    gif_episodes: int = 4
    """evaluate only: paths animated in trajectories.gif (one on a random map: each env flies its own)."""
    planner: bool = False
    """evaluate only: the ratio of each successful path to the hybrid-A* path from the same start heading
    (one plan per successful episode, ~0.3-1 s each on one core; fixed maps only)."""


COLLECTORS = ("single", "multi_sync", "ray")


@dataclass
class CollectorConfig:
    """The ``collector`` group: who steps the training env (uav_rl.collectors)."""

    kind: str = "single"
    """``single`` (the trainer's process; exact mid-episode resume), ``multi_sync`` (``num_workers`` processes,
    each ``env.num_envs / num_workers`` UAVs; a resume restarts the workers' episodes) or ``ray`` (the same split
    over ``num_workers`` Ray actors, on a local Ray instance or the cluster at ``ray_address``)."""
    num_workers: int = 1
    """multi_sync and ray: worker processes (Ray actors for ray)."""
    ray_address: str | None = None
    """ray only: the cluster to join (``auto``, ``HOST:6379`` or ``ray://HOST:10001``); null starts a local Ray
    instance with ``num_workers`` CPUs."""


@dataclass
class CheckpointConfig:
    interval_frames: int = 65536
    """Frames between checkpoints (always one at the end)."""
    resume: str | None = None
    """Path to a checkpoint to continue from (models, optimisers, frames, RNG, logger step)."""


@dataclass
class TrainConfig:
    """Top level of ``python -m uav_rl.train``."""

    env: TrainEnvConfig = field(default_factory=TrainEnvConfig)
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    collector: CollectorConfig = field(default_factory=CollectorConfig)
    seed: int = 0
    """Seeds torch, the training env (seed) and the evaluation env (seed + eval.seed_offset)."""
    device: str = "auto"
    """auto (cuda when available), cpu or cuda."""
    total_frames: int = 100_000
    """Environment frames to train for."""
    num_threads: int = 1
    """torch intra-op threads; 1 is fastest on small machines (contended threads collapse throughput)."""
    progress: bool = True
    """Show a tqdm progress bar."""
    shield: bool = False
    """Train inside the lookahead shield (``uav_rl.planners.shield.ShieldedActions``): the training env flies the
    shield's yaw rate where the policy's has no collision-free continuation, PPO learns from the policy's own
    action, and every evaluation (and so best.pt) flies the policy inside the shield; ``fly``, ``benchmark`` and
    ``evaluate`` then fly its checkpoints inside the shield too, unless given ``shield=false``."""
    shield_penalty: float = 0.0
    """With ``shield``: added to the reward of each decision the shield replaced (<= 0; 0: none)."""


@dataclass
class RefineFields:
    """The refiner's fields of ``evaluate``, ``benchmark`` and ``fly`` (checked by :func:`check_refine`)."""

    refine: bool = False
    """Fly inside the lookahead as a local planner (``uav_rl.planners.shield.Refiner``): each decision the policy's
    yaw rate and 17 others are flown ahead (5 decisions for safety), and the one whose safe continuation is nearest
    the goal after 4 on a geodesic field (a fixed map's on 2.5 m cells; a random pool's own) is flown: the
    policy's, unless another is ``refine_slack`` m better; where none is safe, the shield decides. Not learned: off
    by default, and policies are compared without it."""
    refine_slack: float = 3.0
    """With ``refine``: metres by which another yaw rate's lookahead must beat the policy's to replace it (0: the
    planner alone decides; larger: the policy flies more of its own decisions)."""


@dataclass
class EvaluateConfig(RefineFields):
    """Top level of ``python -m uav_rl.evaluate``: the checkpoint's stored config is the default; the
    overrides given on the command line (``env=...``, ``env.*``, ``eval.*``, ``seed``) replace its values."""

    checkpoint: Any = None
    """A checkpoint written by ``uav_rl.train``, or a run dir (its ``checkpoints/best.pt``); null: the shipped
    generalist."""
    env: TrainEnvConfig = field(default_factory=TrainEnvConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    shield: bool | None = None
    """Fly the policy inside the lookahead shield (``uav_rl.planners.shield``), which replaces a yaw rate that has
    no collision-free continuation over the next 4 decisions; evaluation.json gains ``shield_rate``. null: as the
    checkpoint was trained (inside the shield if its training config has ``shield=true``)."""
    seed: int = 0
    device: str = "auto"
    num_threads: int = 1


@dataclass
class BenchmarkConfig(RefineFields):
    """Top level of ``python -m uav_rl.benchmark``: checkpoints flown on every map of a suite."""

    checkpoint: Any = None
    """A checkpoint or run dir, a list of them (a side-by-side table), or null for the shipped generalist."""
    suite: str = "heldout"
    """A suite under uav_rl/benchmarks/ (paper, heldout) or a directory of map YAML files."""
    episodes: int = 100
    """Deterministic episodes per map, from random initial headings."""
    planner_episodes: int = 4
    """Successful episodes per map whose path is also compared with hybrid A* from the same heading
    (~0.3-1 s a plan; 0 skips the planner)."""
    paths_per_map: int = 4
    """Paths drawn per panel of the grid figure (the first checkpoint's)."""
    seed: int = 0
    """Seeds the initial headings (episode i of every map and checkpoint starts from the same heading)."""
    shield: bool | None = None
    """Fly each policy inside the lookahead shield (``uav_rl.planners.shield``); rows gain ``shield_rate``. null: each
    as it was trained (inside the shield if its training config has ``shield=true``)."""
    device: str = "cpu"
    num_threads: int = 1


@dataclass
class FlyConfig(RefineFields):
    """Top level of ``python -m uav_rl.fly``: one episode of a policy on one map."""

    map: str = "???"
    """A YAML map file or a built-in name (simple, mixed, dense)."""
    heading: float | None = None
    """Initial heading, rad; null draws one from ``seed``."""
    checkpoint: Any = None
    """A checkpoint or run dir (its best.pt); null flies the shipped generalist."""
    shield: bool | None = None
    """Fly inside the lookahead shield (``uav_rl.planners.shield``): path.json gains ``shielded``, the decisions it
    changed. null: as the checkpoint was trained (inside the shield if its training config has ``shield=true``)."""
    seed: int = 0
    device: str = "cpu"
    num_threads: int = 1


@dataclass
class DistilConfig:
    """Top level of ``python -m uav_rl.distil``: the refiner distilled into a policy by DAgger (Ross et al. 2011).

    Each iteration flies ``num_envs`` UAVs for ``steps`` decisions on the checkpoint's training map, each decision
    flown by the refiner (the teacher) with probability ``teacher_share * teacher_decay ** iteration`` and by the
    policy otherwise; every state visited is labelled with the refiner's yaw rate, kept (up to ``buffer``), and the
    policy's deterministic yaw rate is regressed on all the labels kept for ``epochs`` passes."""

    checkpoint: Any = None
    """The policy to start from, whose training config (env, observation, network, shield) the distilled one keeps:
    a checkpoint, a run dir (its best.pt) or a shipped name; null: the shipped default (``generalist_distilled``, itself
    ``generalist_shielded`` distilled: distilling it again goes on from there)."""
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
    eval_episodes: int = 100
    """Evaluation episodes after each iteration, flown as the policy is flown (inside the shield if it was trained
    in one) on the checkpoint's evaluation env; ``checkpoints/best.pt``: the best of them, the start included."""
    seed: int = 0
    """Seeds the training env's layouts and headings, who flies each decision, and the minibatch order."""
    device: str = "cpu"
    num_threads: int = 1
    """Torch threads (1 on a 2-core machine: contended threads collapse throughput)."""
    progress: bool = True
    """A tqdm bar over the decisions collected."""


@dataclass
class PlanConfig:
    """Top level of ``python -m uav_rl.plan``: the env (map, kinematics, initial_heading) and the search."""

    env: TrainEnvConfig = field(default_factory=TrainEnvConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    num_threads: int = 1


def register_configs() -> None:
    """Store the schemas so YAML files can start from them (``defaults: [base_train, _self_]``)."""
    store = ConfigStore.instance()
    store.store(name="base_train", node=TrainConfig)
    store.store(name="base_evaluate", node=EvaluateConfig)
    store.store(name="base_plan", node=PlanConfig)
    store.store(name="base_benchmark", node=BenchmarkConfig)
    store.store(name="base_fly", node=FlyConfig)
    store.store(name="base_distil", node=DistilConfig)
    store.store(group="env", name="base_env", node=TrainEnvConfig)
    store.store(group="algo", name="base_algo", node=AlgoConfig)
    store.store(group="logger", name="base_logger", node=LoggerConfig)
    store.store(group="collector", name="base_collector", node=CollectorConfig)


class ConfigError(ValueError):
    """A config value outside its allowed range; the message names field, value and what is allowed."""


def validate(cfg: Any) -> None:
    """Check ranges that types alone cannot; raises :class:`ConfigError` on the first violation."""
    algo = cfg.algo
    _check(cfg.env.num_envs >= 1, "env.num_envs", cfg.env.num_envs, "an integer >= 1")
    _check(not (cfg.env.compile and cfg.env.map == "random"), "env.compile", True,
           "false with env=random (inductor cannot compile the layout generator's data-dependent resets)")
    _check(algo.name in ALGORITHMS, "algo.name", algo.name, f"one of {ALGORITHMS}")
    _check(0 < algo.gamma <= 1, "algo.gamma", algo.gamma, "in (0, 1]")
    _check(0 <= algo.lmbda <= 1, "algo.lmbda", algo.lmbda, "in [0, 1]")
    _check(algo.clip_epsilon > 0, "algo.clip_epsilon", algo.clip_epsilon, "> 0")
    for name in ("lr_actor", "lr_critic"):
        value = getattr(algo, name)
        _check(math.isfinite(value) and value > 0, f"algo.{name}", value, "a finite number > 0")
    for name in ("epochs", "frames_per_batch", "minibatch_size"):
        _check(getattr(algo, name) >= 1, f"algo.{name}", getattr(algo, name), "an integer >= 1")
    _check(algo.minibatch_size <= algo.frames_per_batch, "algo.minibatch_size", algo.minibatch_size,
           f"<= algo.frames_per_batch ({algo.frames_per_batch})")
    _check(algo.frames_per_batch % algo.minibatch_size == 0, "algo.minibatch_size", algo.minibatch_size,
           f"a divisor of algo.frames_per_batch ({algo.frames_per_batch}), so every epoch sees every frame once")
    _check(algo.frames_per_batch % cfg.env.num_envs == 0, "algo.frames_per_batch", algo.frames_per_batch,
           f"a multiple of env.num_envs ({cfg.env.num_envs})")
    _check(algo.policy in POLICIES, "algo.policy", algo.policy, f"one of {POLICIES}")
    _check(algo.activation in ("tanh", "relu"), "algo.activation", algo.activation, "tanh or relu")
    _check(len(algo.hidden_sizes) >= 1 and all(h >= 1 for h in algo.hidden_sizes), "algo.hidden_sizes",
           list(algo.hidden_sizes), "a non-empty list of integers >= 1")
    _check(algo.action_std_init > 0, "algo.action_std_init", algo.action_std_init, "> 0")
    _check(algo.critic_loss in CRITIC_LOSSES, "algo.critic_loss", algo.critic_loss, f"one of {CRITIC_LOSSES}")
    _check(math.isfinite(algo.adam_eps) and algo.adam_eps > 0, "algo.adam_eps", algo.adam_eps, "a finite number > 0")
    _check(algo.value_norm in VALUE_NORMS, "algo.value_norm", algo.value_norm, f"one of {VALUE_NORMS}")
    expected = "fdppo" if algo.fd is not None else "ppo"
    _check(algo.name == expected, "algo.name", algo.name,
           f"{expected!r} when algo.fd is {'set' if algo.fd is not None else 'absent'} (algo=ppo or algo=fdppo)")
    if algo.fd is not None:
        _validate_fd(algo.fd, algo)
    _check(cfg.total_frames >= 1, "total_frames", cfg.total_frames, "an integer >= 1")
    _check(math.isfinite(cfg.shield_penalty) and cfg.shield_penalty <= 0, "shield_penalty", cfg.shield_penalty,
           "a finite number <= 0")
    _check(cfg.shield or cfg.shield_penalty == 0, "shield_penalty", cfg.shield_penalty,
           "0 without shield=true (the penalty is paid only for decisions the shield replaced)")
    _check(cfg.num_threads >= 1, "num_threads", cfg.num_threads, "an integer >= 1")
    _check(cfg.device in ("auto", "cpu", "cuda") or cfg.device.startswith("cuda:"), "device", cfg.device,
           "auto, cpu or cuda")
    _check(cfg.logger.backend in LOGGERS, "logger.backend", cfg.logger.backend, f"one of {LOGGERS}")
    _check(cfg.logger.mode in ("offline", "online"), "logger.mode", cfg.logger.mode, "offline or online")
    _check(cfg.eval.episodes >= 1, "eval.episodes", cfg.eval.episodes, "an integer >= 1")
    _check(cfg.eval.interval_frames >= 1, "eval.interval_frames", cfg.eval.interval_frames, "an integer >= 1")
    _check(str(cfg.eval.render).lower() in RENDER_MODES, "eval.render", cfg.eval.render, f"one of {RENDER_MODES}")
    _check(cfg.eval.gif_episodes >= 1, "eval.gif_episodes", cfg.eval.gif_episodes, "an integer >= 1")
    _validate_collector(cfg)
    _check(cfg.checkpoint.interval_frames >= 1, "checkpoint.interval_frames", cfg.checkpoint.interval_frames,
           "an integer >= 1")


def _validate_collector(cfg: Any) -> None:
    collector = cfg.collector
    _check(collector.kind in COLLECTORS, "collector.kind", collector.kind, f"one of {COLLECTORS}")
    _check(collector.num_workers >= 1, "collector.num_workers", collector.num_workers, "an integer >= 1")
    if collector.kind != "single":
        _check(cfg.env.num_envs % collector.num_workers == 0, "collector.num_workers", collector.num_workers,
               f"a divisor of env.num_envs ({cfg.env.num_envs}): each worker steps the same number of UAVs")
        _check(not cfg.env.compile, "env.compile", True, f"false with collector={collector.kind} (compile in the "
               "workers is not wired)")
    if collector.kind == "ray" and importlib.util.find_spec("ray") is None:
        raise ConfigError("collector=ray needs ray: pip install 'uav-rl[cluster]'")


def _validate_fd(fd: FDConfig, algo: AlgoConfig) -> None:
    _check(math.isfinite(fd.k) and fd.k > 1, "algo.fd.k", fd.k, "a finite number > 1")
    _check(fd.num_segments >= 1, "algo.fd.num_segments", fd.num_segments, "an integer >= 1")
    _check(not (fd.normalize_segments and algo.value_norm != "none"), "algo.fd.normalize_segments", True,
           f"false with algo.value_norm={algo.value_norm!r} (the critic regresses one transform of its target)")
    _check(fd.critic_heads in CRITIC_MODES, "algo.fd.critic_heads", fd.critic_heads, f"one of {CRITIC_MODES}")
    weights = fd.weights
    if isinstance(weights, str):
        _check(weights.lower() in WEIGHT_SCHEMES, "algo.fd.weights", weights, f"one of {WEIGHT_SCHEMES} or a list")
    else:
        values = list(weights)
        _check(len(values) == fd.num_segments, "algo.fd.weights", values,
               f"a list of algo.fd.num_segments={fd.num_segments} numbers")
        _check(all(isinstance(w, (int, float)) and math.isfinite(w) and w >= 0 for w in values),
               "algo.fd.weights", values, "finite, non-negative numbers")


# The FD fields that sat at the top of ``algo`` before ``algo.fd`` (checkpoints written before it).
_LEGACY_FD_FIELDS = {"k": "k", "num_segments": "num_segments", "weights": "weights", "critic": "critic_heads"}


def upgrade_stored_config(stored: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint's stored config in today's schema: FD fields at the top of ``algo`` move to ``algo.fd``."""
    algo = dict(stored.get("algo", {}))
    if not any(key in algo for key in _LEGACY_FD_FIELDS):
        return stored
    fd = {new: algo.pop(old) for old, new in _LEGACY_FD_FIELDS.items() if old in algo}
    algo["fd"] = fd if algo.get("name") == "fdppo" else None
    return {**stored, "algo": algo}


RENDER_MODES = ("none", "png", "gif", "true", "false")


def render_mode(render: str | bool) -> str:
    """``eval.render`` as none, png or gif (``true`` / ``false`` from older command lines mean png / none)."""
    mode = str(render).lower()
    return {"true": "png", "false": "none"}.get(mode, mode)


def check_refine(cfg: EvaluateConfig | BenchmarkConfig | FlyConfig) -> None:
    """The refiner's fields of a flying app (``refine``, ``refine_slack``, and ``shield`` beside them)."""
    _check_slack(cfg.refine_slack)
    _check(not (cfg.refine and cfg.shield is False), "shield", False,
           "true or null with refine=true (the refiner keeps the shield's safety test)")


def check_distil(cfg: DistilConfig) -> None:
    """The ranges of ``python -m uav_rl.distil``'s fields."""
    for name in ("iterations", "steps", "num_envs", "epochs", "minibatch_size", "buffer", "eval_episodes"):
        _check(getattr(cfg, name) >= 1, name, getattr(cfg, name), "an integer >= 1")
    _check(cfg.buffer >= cfg.num_envs, "buffer", cfg.buffer, f"at least num_envs={cfg.num_envs}")
    _check(0 <= cfg.teacher_share <= 1, "teacher_share", cfg.teacher_share, "in [0, 1]")
    _check(0 <= cfg.teacher_decay <= 1, "teacher_decay", cfg.teacher_decay, "in [0, 1]")
    _check(math.isfinite(cfg.lr) and cfg.lr > 0, "lr", cfg.lr, "a finite number > 0")
    _check_slack(cfg.refine_slack)


def _check_slack(slack: float) -> None:
    """``refine_slack``, wherever the refiner is configured: metres, finite, not negative."""
    _check(math.isfinite(slack) and slack >= 0, "refine_slack", slack, "a finite number of metres >= 0")


def _check(ok: bool, name: str, value: Any, allowed: str) -> None:
    if not ok:
        raise ConfigError(f"{name}={value!r}: must be {allowed}")
