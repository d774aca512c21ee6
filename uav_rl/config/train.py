"""The training config (``python -m uav_rl.train``): one dataclass per config group, each validating itself.

Ranges that types alone cannot express are checked in ``__post_init__`` (a mistyped key or a wrong type fails
earlier, in Hydra's own message): building a config is validating it, wherever it is built (the command line,
a checkpoint's stored config, ``dataclasses.replace``). A group checks its own fields; :class:`TrainConfig`
checks the fields that span groups.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from uav_rl.config.algo import AlgoConfig
from uav_rl.config.checks import (
    MAX_SEED,
    check,
    check_at_least,
    check_device,
    check_seed,
    check_threads,
)
from uav_rl.env.config import EnvConfig

LOGGERS = ("wandb", "csv", "tensorboard", "none")
# Top-level fields that change how a run is run, logged or stored, not what it learns (resume may change them;
# compare does not group runs by them).
BOOKKEEPING_FIELDS = ("checkpoint", "logger", "progress", "device", "num_threads")
# Fields below the top level that change where a run's work is done, not what it learns or reports (an evaluation
# flown in the background is the one flown in-process): resume may change them; compare does not group by them.
LAYOUT_FIELDS = ("eval.background",)
COLLECTORS = ("auto", "single", "async", "multi_sync", "ray")
RENDER_MODES = ("none", "png", "gif", "true", "false")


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

    def __post_init__(self) -> None:
        super().__post_init__()
        check_at_least("env.num_envs", self.num_envs, 1)
        check(not (self.compile and self.map == "random"), "env.compile", True,
              "false with env=random (inductor cannot compile the layout generator's data-dependent resets)")

    def env_fields(self) -> dict[str, Any]:
        """The :class:`EnvConfig` fields alone (UAVEnv's keywords), without ``map`` and ``num_envs``."""
        return {f.name: getattr(self, f.name) for f in fields(EnvConfig)}


def check_shaping_gamma(env: EnvConfig) -> None:
    """``env.reward.shaping_gamma`` finite even where no shaping reads it. Checked by the config that holds the env
    group, after every group: it follows ``${algo.gamma}``, whose own refusal names the field the user set."""
    gamma = env.reward.shaping_gamma
    check(math.isfinite(gamma), "env.reward.shaping_gamma", gamma, "in [0, 1]")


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

    def __post_init__(self) -> None:
        check(self.backend in LOGGERS, "logger.backend", self.backend, f"one of {LOGGERS}")
        check(self.mode in ("offline", "online"), "logger.mode", self.mode, "offline or online")
        check_at_least("logger.interval_frames", self.interval_frames, 1)


@dataclass
class EvalConfig:
    """The ``eval`` group: the deterministic evaluations of a run (and of ``python -m uav_rl.evaluate``)."""

    episodes: int = 200
    """Deterministic evaluation episodes (the paper tests 200), flown in batches of at most 1024 envs
    (``uav_rl.evaluation.EPISODE_BATCH``: up to that many, one batch), so memory does not grow with them."""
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
    background: bool | None = None
    """train only: fly each evaluation in a process of its own, on a copy of the weights taken at its frame count,
    while training goes on (evaluations.json, frames_to_target and best.pt mean what they mean in-process; the run
    waits for them only at its end). null: on where the machine has a core beside the learner's ``num_threads``
    and the run is on the CPU (uav_rl.collectors.resolve_layout); false: in the trainer's process."""
    planner: bool = False
    """evaluate only: the ratio of each successful path to the hybrid-A* path from the same start heading
    (one plan per successful episode, ~0.3-1 s each on one core; fixed maps only)."""

    def __post_init__(self) -> None:
        check_at_least("eval.episodes", self.episodes, 1)
        check_at_least("eval.interval_frames", self.interval_frames, 1)
        check(str(self.render).lower() in RENDER_MODES, "eval.render", self.render, f"one of {RENDER_MODES}")
        check_at_least("eval.gif_episodes", self.gif_episodes, 1)
        check(0 <= self.target_success <= 1, "eval.target_success", self.target_success, "in [0, 1]")
        check_at_least("eval.trajectories", self.trajectories, 0)
        check_seed("eval.seed_offset", self.seed_offset)




@dataclass
class CollectorConfig:
    """The ``collector`` group: who steps the training env (uav_rl.collectors)."""

    kind: str = "auto"
    """``auto`` (``single``: async's stale batches cost FD-PPO more frames to target than they save in wall time;
    uav_rl.collectors.resolve_layout), ``single`` (the trainer's process; exact mid-episode
    resume), ``async`` (one env process collecting the next batch while the learner updates on this one, with the
    weights of the update before: docs/guide/whole-machine.md), ``multi_sync`` (``num_workers`` processes, each
    ``env.num_envs / num_workers`` UAVs; a resume restarts the workers' episodes) or ``ray`` (the same split over
    ``num_workers`` Ray actors, on a local Ray instance or the cluster at ``ray_address``)."""
    num_workers: int = 1
    """multi_sync and ray: worker processes (Ray actors for ray); async: 1 (one env process)."""
    ray_address: str | None = None
    """ray only: the cluster to join (``auto``, ``HOST:6379`` or ``ray://HOST:10001``); null starts a local Ray
    instance with ``num_workers`` CPUs."""

    def __post_init__(self) -> None:
        check(self.kind in COLLECTORS, "collector.kind", self.kind, f"one of {COLLECTORS}")
        check_at_least("collector.num_workers", self.num_workers, 1)
        check(self.kind != "async" or self.num_workers == 1, "collector.num_workers", self.num_workers,
              "1 with collector=async (one env process beside the learner)")


@dataclass
class CheckpointConfig:
    """The ``checkpoint`` group: when last.pt is written and what a run resumes from."""

    interval_frames: int = 65536
    """Frames between checkpoints (always one at the end)."""
    resume: str | None = None
    """Path to a checkpoint to continue from (models, optimisers, frames, RNG, logger step)."""

    def __post_init__(self) -> None:
        check_at_least("checkpoint.interval_frames", self.interval_frames, 1)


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
    shield_drift: bool = False
    """With ``shield``: its lookahead predicts in the wind the UAV measures along its track (``measured_drift``, with
    ``env.disturbance.wind`` or ``gust``), in training and in every evaluation; the flying apps then fly it so too
    (``shield_drift=null``)."""

    def __post_init__(self) -> None:
        """The checks that span groups (each group has checked its own fields by now)."""
        env, algo, collector = self.env, self.algo, self.collector
        check(algo.frames_per_batch % env.num_envs == 0, "algo.frames_per_batch", algo.frames_per_batch,
              f"a multiple of env.num_envs ({env.num_envs})")
        check_at_least("total_frames", self.total_frames, 1)
        check_shaping_gamma(env)
        check(math.isfinite(self.shield_penalty) and self.shield_penalty <= 0, "shield_penalty", self.shield_penalty,
              "a finite number <= 0")
        check(self.shield or not self.shield_drift, "shield_drift", self.shield_drift, "false without shield=true")
        check(self.shield or self.shield_penalty == 0, "shield_penalty", self.shield_penalty,
              "0 without shield=true (the penalty is paid only for decisions the shield replaced)")
        check_at_least("num_threads", self.num_threads, 1)
        check_threads("num_threads", self.num_threads)
        check_device(self.device)
        check_seed("seed", self.seed)
        check(self.seed + self.eval.seed_offset <= MAX_SEED, "eval.seed_offset", self.eval.seed_offset,
              f"<= 2**63 - 1 - seed ({self.seed}): the evaluation env is seeded with seed + eval.seed_offset")
        if collector.kind in ("multi_sync", "ray", "async"):
            check(env.num_envs % collector.num_workers == 0, "collector.num_workers", collector.num_workers,
                  f"a divisor of env.num_envs ({env.num_envs}): each worker steps the same number of UAVs")
            check(not env.compile, "env.compile", True, f"false with collector={collector.kind} (compile in the "
                  "workers is not wired)")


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


def render_mode(render: str | bool) -> str:
    """``eval.render`` as none, png or gif (``true`` / ``false`` from older command lines mean png / none)."""
    mode = str(render).lower()
    return {"true": "png", "false": "none"}.get(mode, mode)
