"""Builders: config -> the parts of a run (device, envs, networks, value estimator, loss, optimiser, collector).

Every part is made here and nowhere else, so the trainer, the CLIs and the benches wire the same objects.
Shapes are read from the env's specs. FD-PPO is PPO with ``algo.fd`` set: the only part that differs is
the value estimator (and the critic's width for ``critic_heads=per_segment``).
"""

from __future__ import annotations

import contextlib
import functools
import multiprocessing
import signal
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torchrl.collectors import Collector, MultiAsyncCollector, MultiSyncCollector, RayWeightUpdater
from torchrl.envs import Compose, EnvBase, RewardSum, TransformedEnv
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE
from torchrl.weight_update import SharedMemWeightSyncScheme

import torchrl_fd as fd
from uav_rl import value_norm as vn
from uav_rl.cli import first_line
from uav_rl.collectors import WORKER_SEED_STRIDE, Collection, resolve_layout
from uav_rl.config import AlgoConfig, TrainConfig
from uav_rl.env import UAVEnv
from uav_rl.flight import episode_envs, flight_policy, make_env, resolve_device
from uav_rl.interrupt import RunFailed
from uav_rl.models import build_actor, build_critic, critic_width
from uav_rl.planners.shield import ShieldedActions

__all__ = [
    "TrainingParts",
    "build_actor",
    "build_collector",
    "build_critic",
    "build_loss",
    "build_optimizer",
    "build_value_estimator",
    "build_value_transform",
    "compiled",
    "env_process_env",
    "loss_input_keys",
    "make_env",
    "make_training_env",
    "resolve_device",
    "training_parts",
    "worker_env",
]


def make_training_env(cfg: TrainConfig, device: torch.device) -> TransformedEnv:
    """``env.num_envs`` UAVs seeded with ``seed``, writing each reward term and the running episode reward
    (``shield``: flying inside the lookahead shield; ``env.compile``: the step compiled by ``torch.compile``, TorchRL's ``EnvBase.compile``)."""
    env = make_env(cfg, num_envs=cfg.env.num_envs, seed=cfg.seed, device=device, reward_terms=True, training=True)
    episode_reward = RewardSum(in_keys=["reward"], out_keys=["episode_reward"])
    transformed = TransformedEnv(env, Compose(ShieldedActions(env.config, penalty=cfg.shield_penalty,
                                                              drift=cfg.shield_drift), episode_reward)
                                 if cfg.shield else episode_reward)
    if cfg.env.compile:
        # The collector steps the transformed env: compiling the base env alone would never be called.
        transformed.compile(warmup=2)
    return transformed


def build_value_transform(algo: AlgoConfig, critic: ValueOperator, max_steps: int) -> vn.ValueTransform | None:
    """What the critic regresses instead of the value (``algo.value_norm``, ``algo.fd.normalize_segments``);
    None: the value itself."""
    width = critic_width(algo)
    if algo.fd is not None and algo.fd.normalize_segments:
        weights = fd.segment_weights(_weights(algo), k=algo.fd.k, num_segments=algo.fd.num_segments)
        bounded = vn.Bounded(vn.segment_bounds(algo.gamma, max_steps, weights, per_segment=width > 1))
        vn.match_initial_values(bounded, critic)
        return bounded
    if algo.value_norm == "symlog":
        return vn.Symlog()
    if algo.value_norm in ("returns", "popart"):
        layer = vn.output_layer(critic) if algo.value_norm == "popart" else None
        return vn.RunningNorm(width, output_layer=layer)
    return None


def _weights(algo: AlgoConfig) -> str | list[float]:
    assert algo.fd is not None
    return algo.fd.weights if isinstance(algo.fd.weights, str) else [float(w) for w in algo.fd.weights]


def build_value_estimator(algo: AlgoConfig, critic: ValueOperator,
                          transform: vn.ValueTransform | None = None) -> GAE:
    """GAE on the raw reward (PPO), or GAE on the frequency-decomposed reward (``algo.fd``: FD-PPO).

    With a value ``transform`` the estimator reads the critic's outputs decoded to reward units.
    """
    value_network: Any = critic
    if transform is not None:
        decode = TensorDictModule(transform.decode, in_keys=["state_value"], out_keys=["state_value"])
        value_network = TensorDictSequential(critic, decode)
    if algo.fd is None:
        return GAE(gamma=algo.gamma, lmbda=algo.lmbda, value_network=value_network, average_gae=False)
    return fd.FrequencyDecompositionReturn(
        gamma=algo.gamma,
        lmbda=algo.lmbda,
        value_network=value_network,
        k=algo.fd.k,
        num_segments=algo.fd.num_segments,
        weights=_weights(algo),
        critic=algo.fd.critic_heads,
        average_gae=False,
        # torchrl's vectorised GAE kernel, as FD-PPO used before the estimator became a GAE subclass (GAE's
        # default is the loop kernel; the two differ in float rounding, ~1e-4): the study's runs reproduce.
        vectorized=True,
    )


def build_loss(algo: AlgoConfig, actor: ProbabilisticActor, critic: ValueOperator, estimator: GAE) -> ClipPPOLoss:
    """ClipPPOLoss (eq. 5 / eq. 10) that owns ``estimator`` (the trainer calls it on whole [N, T] batches)."""
    loss = ClipPPOLoss(
        actor,
        critic,
        clip_epsilon=algo.clip_epsilon,
        entropy_coeff=algo.entropy_coeff,
        critic_coeff=algo.critic_coeff,
        loss_critic_type=algo.critic_loss,
        normalize_advantage=algo.normalize_advantage,
        # A PPO loss has no target networks: calling the modules directly saves ~7 % of a step. The entropy of a
        # TanhNormal is a Monte-Carlo estimate (one rsample per step): computed only when it enters the loss.
        functional=False,
        entropy_bonus=algo.entropy_coeff > 0,
        # Logged once per batch by the trainer (uav_rl.run_logging.explained_variance), not in every step.
        log_explained_variance=False,
    )
    # The loss would call this estimator itself on a batch without advantages; the trainer calls it first,
    # on the whole [N, T] batch (never on flattened minibatches, which GAE would read as one trajectory).
    loss.make_value_estimator(estimator)
    return loss


# algo.compile: how many trainers one process may compile the loss for (dynamo's recompile limit is raised to it).
COMPILED_TRAINERS_PER_PROCESS = 64


def compiled(loss: ClipPPOLoss) -> ClipPPOLoss:
    """algo.compile: ``loss`` under torch.compile, compiled on its first call.

    Every trainer's loss compiles once more (dynamo guards on its actor's bound tensors); past dynamo's recompile
    limit (8) the loss of the next trainer in the process would run eagerly without a word, so it is raised. (Here,
    not in uav_rl.train: a launcher that pickles ``python -m uav_rl.train``'s functions by value cannot pickle the
    dynamo config module they would reference.)
    """
    config = torch._dynamo.config
    config.recompile_limit = max(config.recompile_limit, COMPILED_TRAINERS_PER_PROCESS)
    return torch.compile(loss)  # type: ignore[return-value]


class CompileFailed(RunFailed):
    """algo.compile: torch.compile could not build the loss (the message says how to train without it)."""


def warm_up(parts: TrainingParts, batch: TensorDictBase, *, minibatch_size: int) -> None:
    """algo.compile: compile the loss's forward and backward on one minibatch of ``batch``, then drop the
    gradients; no weight, optimiser state or random number changes, so the update that follows is the one an
    eager run would make, up to float rounding. A platform where inductor cannot build is one clear error.

    Raises:
        CompileFailed: the compiled loss failed on its first minibatch.
    """
    data = batch.select(*parts.update_keys).reshape(-1)
    index = torch.arange(minibatch_size, device=data.device)
    rng = torch.get_rng_state()
    cuda_rng = torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None
    try:
        out = parts.loss_step(data[index])
        (out["loss_objective"] + out["loss_critic"] + out.get("loss_entropy", 0.0)).backward()
    except Exception as error:  # inductor has no C++ compiler, an unsupported op, ...
        raise CompileFailed(f"algo.compile=true: the compiled loss failed on its first minibatch "
                            f"({type(error).__name__}: {first_line(error)[:200]}); train with algo.compile=false (an "
                            f"error that stays then is not the compiler's)") from error
    finally:
        torch.set_rng_state(rng)
        if cuda_rng is not None:
            torch.cuda.set_rng_state_all(cuda_rng)
        parts.optimizer.zero_grad(set_to_none=True)


def loss_input_keys(loss: ClipPPOLoss) -> list[Any]:
    """What ``loss`` reads from a batch whose advantages are computed: the networks' inputs, the action and its
    log-prob, the advantage and the value target (and the old value when the value loss is clipped)."""
    keys = loss.tensor_keys
    wanted = [*loss.actor_network.in_keys, *loss.critic_network.in_keys, keys.action, keys.sample_log_prob,
              keys.advantage, keys.value_target]
    if loss.clip_value is not None:
        wanted.append(keys.value)
    return list(dict.fromkeys(wanted))


def build_optimizer(algo: AlgoConfig, actor: torch.nn.Module, critic: torch.nn.Module) -> torch.optim.Adam:
    """Adam with the actor's and the critic's learning rates as two parameter groups (in that order)."""
    return torch.optim.Adam(
        [
            {"params": list(actor.parameters()), "lr": algo.lr_actor},
            {"params": list(critic.parameters()), "lr": algo.lr_critic},
        ],
        eps=algo.adam_eps,
        fused=True,  # one kernel over all parameters: ~0.3 ms of a 2.5 ms minibatch step on CPU
    )


def worker_env(cfg: TrainConfig, worker: int, num_workers: int) -> EnvBase:
    """Worker ``worker``'s training env: ``env.num_envs / num_workers`` UAVs, its own seed (picklable factory)."""
    torch.set_num_threads(cfg.num_threads)
    env = replace(cfg.env, num_envs=cfg.env.num_envs // num_workers)
    return make_training_env(replace(cfg, env=env, seed=cfg.seed + worker * WORKER_SEED_STRIDE), torch.device("cpu"))


def env_process_env(cfg: TrainConfig) -> EnvBase:
    """``collector=async``'s env, built in its env process (picklable factory): the trainer's training env, with
    the actions it samples drawn from a generator seeded ``seed + WORKER_SEED_STRIDE``.

    Its geodesic fields are marched in this process (``env.geodesic.background=false``): the marcher's state does
    not survive a fork, and this process is the one beside the learner already (the fields are the same either way:
    uav_rl.env.layouts.marcher). Ctrl-C is the trainer's to handle (its graceful stop finishes the batch it holds).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    torch.set_num_threads(cfg.num_threads)
    torch.manual_seed(cfg.seed + WORKER_SEED_STRIDE)
    env = replace(cfg.env, geodesic=replace(cfg.env.geodesic, background=False))
    return make_training_env(replace(cfg, env=env), torch.device("cpu"))


@contextlib.contextmanager
def process_start_method(method: str) -> Iterator[None]:
    """Start the processes made inside this block with ``method`` (``fork`` where the platform has it, else as the
    default). TorchRL's multi-process collectors start their workers with the global start method (checked against
    torchrl 0.15: ``torchrl._utils._get_mp_ctx``); the one before is restored after."""
    if method not in multiprocessing.get_all_start_methods():
        yield
        return
    previous = multiprocessing.get_start_method(allow_none=True)
    multiprocessing.set_start_method(method, force=True)
    try:
        yield
    finally:
        multiprocessing.set_start_method(previous, force=True)


class ObjectStoreWeights(RayWeightUpdater):
    """The policy's weights to the Ray actors through Ray's object store, one ``ray.put`` per update.

    TorchRL's default for RayCollector (``RayWeightSyncScheme``) opens a Gloo process group with every actor and
    gives up after 60 s: on a busy machine, where Ray's workers ran at nice 15 (its default), their start-up
    alone took longer. An actor runs its calls in order, so the weights land before its next batch is collected.
    """

    def __init__(self, policy_weights: TensorDictBase) -> None:
        super().__init__(policy_weights=policy_weights, remote_collectors=[])

    def register_collector(self, collector: Any) -> None:
        super().register_collector(collector)
        self.remote_collectors = collector.remote_collectors  # made by now: RayCollector registers us after
        self._batches_since_weight_update = [0] * len(self.remote_collectors)


RAY_ENDLESS = 2**62
"""RayCollector's ``total_frames`` for "until shut down" (it reads -1 as zero frames left); the trainer stops it."""


def build_collector(cfg: TrainConfig, env: EnvBase, actor: torch.nn.Module, device: torch.device, *,
                    kind: str | None = None) -> Collection:
    """The collector of ``kind`` (default ``cfg.collector.kind``; ``auto`` resolved for this machine) over ``env``
    (single) or over copies of it in other processes (async, multi_sync, ray)."""
    algo = cfg.algo
    kind = kind or resolve_layout(cfg, device).collector
    if kind == "single":
        collector = Collector(env, actor, frames_per_batch=algo.frames_per_batch, total_frames=-1, device=device,
                              auto_register_policy_transforms=False)
        return Collection(collector, kind, env.base_env if hasattr(env, "base_env") else env)
    if kind == "async":
        # Forked, not spawned: a spawned process spends seconds importing torch and torchrl before its first
        # frame (4.6-7.9 s measured here on 2 busy cores, against 0.1 s forked), a lot of a 10 s run.
        with process_start_method("fork"):
            collector = MultiAsyncCollector(
                [functools.partial(env_process_env, cfg)], actor, frames_per_batch=algo.frames_per_batch,
                total_frames=-1, device=device, num_threads=cfg.num_threads, num_sub_threads=cfg.num_threads,
                auto_register_policy_transforms=False, use_buffers=True,
                # The learner's weights go over each time a batch is handed over, before the next one starts, and
                # each frame is tagged with the version that collected it (Collection's policy_lag).
                update_at_each_batch=True, track_policy_version=True,
                weight_sync_schemes={"policy": SharedMemWeightSyncScheme(atomic=True)})
        return Collection(collector, kind)
    workers = cfg.collector.num_workers
    factories = [functools.partial(worker_env, cfg, w, workers) for w in range(workers)]
    if kind == "ray":
        from torchrl.collectors.distributed import RayCollector  # needs ray (the cluster extra)

        # One single-process Collector per Ray actor, sampled together (sync): batches of every env at the same
        # policy version. A local instance gets one CPU per actor; on a cluster each actor asks for one CPU.
        ray_init: dict[str, Any] = {"address": cfg.collector.ray_address, "include_dashboard": False,
                                    "log_to_driver": False}
        if cfg.collector.ray_address is None:
            # Ray runs its workers at nice 15 by default; ours step the envs the learner waits for.
            ray_init |= {"num_cpus": workers, "_system_config": {"worker_niceness": 0}}
        collector = RayCollector(factories, actor, frames_per_batch=algo.frames_per_batch,
                                 total_frames=RAY_ENDLESS, device=device, collector_class=Collector,
                                 num_collectors=workers, sync=True, ray_init_config=ray_init,
                                 remote_configs={"num_cpus": 1},
                                 collector_kwargs={"auto_register_policy_transforms": False},
                                 weight_updater=ObjectStoreWeights(TensorDict.from_module(actor)))
        return Collection(collector, kind)
    collector = MultiSyncCollector(factories, actor, frames_per_batch=algo.frames_per_batch, total_frames=-1,
                                   device=device, cat_results=0, num_threads=workers, num_sub_threads=cfg.num_threads,
                                   auto_register_policy_transforms=False, use_buffers=True,
                                   # Workers keep their own copy of the weights and see new ones only when the
                                   # trainer sends them (after each update), never half an optimiser step.
                                   weight_sync_schemes={"policy": SharedMemWeightSyncScheme(atomic=True)})
    return Collection(collector, kind)


@dataclass
class TrainingParts:
    """Everything one training run is made of, as :func:`training_parts` wires it (the trainer's public surface:
    benches and tests that time or drive a part use these, not the trainer's internals)."""

    env: EnvBase
    """The training env (``env.num_envs`` UAVs, reward terms, the running episode reward; in the shield's
    transform with ``shield``)."""
    eval_env: UAVEnv
    """``eval.episodes`` UAVs seeded ``seed + eval.seed_offset``: every evaluation flies the same episodes."""
    actor: ProbabilisticActor
    eval_policy: TensorDictModuleBase
    """What evaluations fly (and so what best.pt is chosen by): the actor, inside the shield if it trains in one."""
    critic: ValueOperator
    value_transform: vn.ValueTransform | None
    advantage: GAE
    """GAE (PPO) or the frequency-decomposition return (FD-PPO), called on whole [N, T] batches."""
    loss: ClipPPOLoss
    loss_step: ClipPPOLoss
    """What an update calls: ``loss``, or (algo.compile) the same module under torch.compile."""
    optimizer: torch.optim.Adam
    update_keys: list[Any]
    """What the loss reads from a batch (an update indexes minibatches of these entries only)."""
    collector: Collection


def training_parts(cfg: TrainConfig, device: torch.device, *, collector: str | None = None) -> TrainingParts:
    """The parts of a run of ``cfg`` on ``device``, built in a fixed order (the networks' initial weights come
    from torch's global generator: same seed, same order, same weights); ``collector``: the kind of collector
    (default: ``cfg.collector.kind``, ``auto`` resolved for this machine)."""
    algo = cfg.algo
    env = make_training_env(cfg, device)
    eval_env = make_env(cfg, num_envs=episode_envs(cfg.eval.episodes), seed=cfg.seed + cfg.eval.seed_offset,
                        device=device)  # eval.episodes flown in batches of at most this many
    actor = build_actor(env, algo).to(device)
    eval_policy = flight_policy(actor, eval_env, shield=cfg.shield, drift=cfg.shield_drift)
    critic = build_critic(env, algo).to(device)
    value_transform = build_value_transform(algo, critic, cfg.env.max_steps)
    if value_transform is not None:
        value_transform.to(device)
    advantage = build_value_estimator(algo, critic, value_transform)
    loss = build_loss(algo, actor, critic, advantage)
    return TrainingParts(env=env, eval_env=eval_env, actor=actor, eval_policy=eval_policy, critic=critic,
                         value_transform=value_transform, advantage=advantage, loss=loss,
                         loss_step=compiled(loss) if algo.compile else loss,
                         optimizer=build_optimizer(algo, actor, critic), update_keys=loss_input_keys(loss),
                         collector=build_collector(cfg, env, actor, device, kind=collector))
