"""The training config (``python -m uav_rl.train``): one dataclass per config group, each validating itself.

Ranges that types alone cannot express are checked in ``__post_init__`` (a mistyped key or a wrong type fails
earlier, in Hydra's own message): building a config is validating it, wherever it is built (the command line,
a checkpoint's stored config, ``dataclasses.replace``). A group checks its own fields; :class:`TrainConfig`
checks the fields that span groups.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, fields
from typing import Any

from uav_rl.config.checks import (
    MAX_SEED,
    check,
    check_at_least,
    check_device,
    check_finite_at_least,
    check_positive_finite,
    check_seed,
    check_threads,
)
from uav_rl.env.config import EnvConfig

ALGORITHMS = ("ppo", "fdppo")
POLICIES = ("tanh_normal", "gaussian")
LOGGERS = ("wandb", "csv", "tensorboard", "none")
# Top-level fields that change how a run is run, logged or stored, not what it learns (resume may change them;
# compare does not group runs by them).
BOOKKEEPING_FIELDS = ("checkpoint", "logger", "progress", "device", "num_threads")
# Fields below the top level that change where a run's work is done, not what it learns or reports (an evaluation
# flown in the background is the one flown in-process): resume may change them; compare does not group by them.
LAYOUT_FIELDS = ("eval.background",)
CRITIC_LOSSES = ("l2", "l1", "smooth_l1")  # torchrl.objectives.utils.distance_loss
COLLECTORS = ("auto", "single", "async", "multi_sync", "ray")
RENDER_MODES = ("none", "png", "gif", "true", "false")
VALUE_NORMS = ("none", "returns", "popart", "symlog")  # the transforms of uav_rl.value_norm (build.py builds them)
# What torchrl_fd accepts (torchrl_fd.CRITIC_MODES, torchrl_fd.WEIGHT_SCHEMES), spelled here rather than imported:
# torchrl_fd imports torchrl.objectives, which an app that only flies a policy (fly, evaluate, the API) must not
# pay for at start-up (issue #36). tests/test_config.py checks they are torchrl_fd's.
CRITIC_HEADS = ("shared", "per_segment")
WEIGHT_SCHEMES = ("geometric", "uniform", "sqrt")
FLOAT32_MAX = 3.4028234663852886e38
"""torch.finfo(torch.float32).max."""
MAX_HIDDEN_WIDTH = 2**16
"""The widest hidden layer ``algo.hidden_sizes`` may ask for."""
MAX_HIDDEN_WEIGHTS = 2**25
"""The most weights ``algo.hidden_sizes`` may put between its hidden layers: 128 MiB in float32, 0.5 GiB with their
gradients and Adam's two moments, per network (e.g. [4096, 4096] and [2048, 2048, 2048, 2048] fit)."""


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

    def __post_init__(self) -> None:
        check(math.isfinite(self.k) and self.k > 1, "algo.fd.k", self.k, "a finite number > 1")
        check_at_least("algo.fd.num_segments", self.num_segments, 1)
        # The decomposition's widest segment, k ** (M - 1), is computed in float32 (torchrl_fd): past its range
        # every return is inf and the first update's loss NaN.
        widest = int(math.log(FLOAT32_MAX) / math.log(self.k)) + 1
        check(self.num_segments <= widest, "algo.fd.num_segments", self.num_segments,
              f"<= {widest} with algo.fd.k={self.k:g} (k ** (num_segments - 1) must stay finite in float32)")
        check(self.critic_heads in CRITIC_HEADS, "algo.fd.critic_heads", self.critic_heads, f"one of {CRITIC_HEADS}")
        weights = self.weights
        if isinstance(weights, str):
            check(weights.lower() in WEIGHT_SCHEMES, "algo.fd.weights", weights, f"one of {WEIGHT_SCHEMES} or a list")
        else:
            values = list(weights)
            check(len(values) == self.num_segments, "algo.fd.weights", values,
                  f"a list of algo.fd.num_segments={self.num_segments} numbers")
            check(all(isinstance(w, (int, float)) and math.isfinite(w) and w >= 0 for w in values),
                  "algo.fd.weights", values, "finite, non-negative numbers")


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

    def __post_init__(self) -> None:
        check(self.name in ALGORITHMS, "algo.name", self.name, f"one of {ALGORITHMS}")
        check(0 < self.gamma <= 1, "algo.gamma", self.gamma, "in (0, 1]")
        check(0 <= self.lmbda <= 1, "algo.lmbda", self.lmbda, "in [0, 1]")
        check(self.clip_epsilon > 0, "algo.clip_epsilon", self.clip_epsilon, "> 0")
        check_positive_finite("algo.clip_epsilon", self.clip_epsilon)
        for name in ("lr_actor", "lr_critic"):
            check_positive_finite(f"algo.{name}", getattr(self, name))
        for name in ("epochs", "frames_per_batch", "minibatch_size"):
            check_at_least(f"algo.{name}", getattr(self, name), 1)
        check(self.minibatch_size <= self.frames_per_batch, "algo.minibatch_size", self.minibatch_size,
              f"<= algo.frames_per_batch ({self.frames_per_batch})")
        check(self.frames_per_batch % self.minibatch_size == 0, "algo.minibatch_size", self.minibatch_size,
              f"a divisor of algo.frames_per_batch ({self.frames_per_batch}), so every epoch sees every frame once")
        check(self.policy in POLICIES, "algo.policy", self.policy, f"one of {POLICIES}")
        check(self.activation in ("tanh", "relu"), "algo.activation", self.activation, "tanh or relu")
        check(len(self.hidden_sizes) >= 1 and all(h >= 1 for h in self.hidden_sizes), "algo.hidden_sizes",
              list(self.hidden_sizes), "a non-empty list of integers >= 1")
        sizes = list(self.hidden_sizes)
        check(max(sizes) <= MAX_HIDDEN_WIDTH and sum(a * b for a, b in itertools.pairwise(sizes)) <= MAX_HIDDEN_WEIGHTS,
              "algo.hidden_sizes", sizes, f"layers at most {MAX_HIDDEN_WIDTH} wide with at most 2**25 weights between "
              "them (0.5 GiB a network with its gradients and Adam's moments)")
        check(self.action_std_init > 0, "algo.action_std_init", self.action_std_init, "> 0")
        check_positive_finite("algo.action_std_init", self.action_std_init)
        check(self.action_std_min > 0, "algo.action_std_min", self.action_std_min, "> 0")
        check_positive_finite("algo.action_std_min", self.action_std_min)
        check_finite_at_least("algo.action_std_decay", self.action_std_decay, 0)
        check_at_least("algo.action_std_decay_frames", self.action_std_decay_frames, 1)
        check(math.isfinite(self.max_grad_norm) and self.max_grad_norm > 0, "algo.max_grad_norm", self.max_grad_norm,
              "a finite number > 0")
        for name in ("entropy_coeff", "critic_coeff"):
            value = getattr(self, name)
            check(math.isfinite(value) and value >= 0, f"algo.{name}", value, "a finite number >= 0")
        check(self.critic_loss in CRITIC_LOSSES, "algo.critic_loss", self.critic_loss, f"one of {CRITIC_LOSSES}")
        check_positive_finite("algo.adam_eps", self.adam_eps)
        check(self.value_norm in VALUE_NORMS, "algo.value_norm", self.value_norm, f"one of {VALUE_NORMS}")
        expected = "fdppo" if self.fd is not None else "ppo"
        check(self.name == expected, "algo.name", self.name,
              f"{expected!r} when algo.fd is {'set' if self.fd is not None else 'absent'} (algo=ppo or algo=fdppo)")
        if self.fd is not None:
            check(not (self.fd.normalize_segments and self.value_norm != "none"), "algo.fd.normalize_segments",
                  True, f"false with algo.value_norm={self.value_norm!r} (the critic regresses one transform of its "
                  "target)")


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
