"""The flight policy: a checkpoint's actor, flown bare, inside the lookahead shield, or inside the refiner.

Every app that flies a policy builds it here: the trainer's evaluations, evaluate, fly, benchmark, distil and the
Python API. :func:`make_env` builds the env a config describes (here rather than in :mod:`uav_rl.build`, so that a
flight imports no trainer: collectors, losses, weight sync); :func:`load_actor` puts a checkpoint's weights into the
network its config describes for an env; :func:`flight_policy` wraps it as asked. See docs/ARCHITECTURE.md,
"Data flow".
"""

from __future__ import annotations

from dataclasses import replace

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.modules import ProbabilisticActor

from uav_rl.checkpoint import PolicyCheckpoint
from uav_rl.config import ConfigError, FlightAppConfig, TrainConfig
from uav_rl.env import EnvConfig, UAVEnv
from uav_rl.env.maps import MapSpec
from uav_rl.models import build_actor
from uav_rl.planners.shield import REFINE_FIELD, Refiner, Shield

__all__ = ["EPISODE_BATCH", "episode_envs", "flight_policy", "flown_policy", "load_actor", "make_env", "refiner_for",
           "resolve_device", "resolve_shield"]

EPISODE_BATCH = 1024
"""Episodes flown at a time: an app flying more builds its env with this many UAVs and :func:`run_episodes` flies
them batch after batch (ours: more than any default or study flies at once, 200, so those stay one batch and their
numbers unchanged; measured: ``evaluate eval.episodes=20000000`` with the shipped policy inside its shield held
0.65-1.25 GB resident, batch after batch, where it once asked for 11 GB at once)."""


def episode_envs(episodes: int, batch_size: int = EPISODE_BATCH) -> int:
    """The UAVs to build the env with for ``episodes`` episodes flown ``batch_size`` at a time."""
    return max(1, min(episodes, batch_size))


def resolve_device(name: str) -> torch.device:
    """``auto`` -> cuda when available, else cpu.

    The apps call it in their ``check``, before anything runs: a device this machine does not have is refused there.

    Raises:
        ConfigError: ``cuda`` on a machine without CUDA, or ``cuda:N`` past its last GPU.
    """
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"device={name!r}: CUDA is not available on this machine; use device=cpu or auto")
    device = torch.device(name)
    if device.type == "cuda" and device.index is not None and device.index >= torch.cuda.device_count():
        raise ConfigError(f"device={name!r}: this machine has {torch.cuda.device_count()} CUDA device(s), "
                          f"cuda:0 to cuda:{torch.cuda.device_count() - 1}")
    return device


def make_env(
    cfg: TrainConfig, *, num_envs: int, seed: int, device: torch.device, reward_terms: bool = False,
    training: bool = False, map: MapSpec | None = None,
) -> UAVEnv:
    """The UAV env described by ``cfg.env`` (every EnvConfig field passes through). ``env.curriculum`` applies
    to the ``training`` env only: every other env (evaluation, benchmark, fly) flies the full ranges and reports
    the static clearance (``static_separation``, which training does not pay for). ``map``: a layout already read
    (the Python API's dict or MapSpec) instead of ``cfg.env.map``."""
    fields = cfg.env.env_fields()
    if not training:
        fields["curriculum"] = replace(cfg.env.curriculum, enabled=False)
    return UAVEnv(cfg.env.map if map is None else map, num_envs, seed=seed, device=device,
                  reward_terms=reward_terms, clearance=not training, **fields)


def load_actor(record: PolicyCheckpoint, env: UAVEnv) -> ProbabilisticActor:
    """The record's actor, built for ``env``'s observation and loaded with the record's weights.

    Raises:
        ConfigError: the env's observation does not fit the actor (the message names both sizes).
    """
    config = record.config
    actor = build_actor(env, config.algo).to(env.device)
    try:
        actor.load_state_dict(record.actor)
    except RuntimeError:
        first_layer = record.actor.get("module.0.module.0.0.weight")
        width = first_layer.shape[-1] if first_layer is not None else "?"
        raise ConfigError(
            f"env={config.env.map!r} with observation={config.env.observation!r} gives {env.observation_size} "
            f"observation entries but the checkpoint's actor takes {width}: the 'paper' observation depends on "
            "the map's obstacle count; fly it on a map with the same counts or train with env.observation=sensor"
        ) from None
    return actor


def refiner_for(env: UAVEnv, *, slack: float, config: EnvConfig | None = None, drift: bool = False) -> Refiner:
    """The refiner over ``env``: on a fixed map's field marched with ``REFINE_FIELD``, or a random pool's own, or a
    sensed map's known fields;
    ``config``: the model it plans with (default the env's).

    Raises:
        ConfigError: the map's field cannot be marched at the refiner's resolution.
    """
    known = env.known_map
    if known is not None:  # a sensed map: the refiner plans on the field of what each UAV knows, as the policy sees it
        if known.field is None:
            raise ConfigError("refine=true: on env.map_knowledge=sensed the refiner plans on the known map's field, "
                              "which only a policy with env.observation=sensor_geodesic has")
        known_field = known.field
        return Refiner(env.config if config is None else config, lambda: known_field, slack=slack, drift=drift)
    source = env.layout_source
    try:
        planned = source.planning_field(REFINE_FIELD)
    except ValueError as error:
        raise ConfigError(f"refine=true: {error}") from None
    field = (lambda: source.field) if source.is_random else (lambda: planned)  # a pool's field changes in place
    return Refiner(env.config if config is None else config, field, slack=slack, drift=drift)


def flight_policy(actor: TensorDictModuleBase, env: UAVEnv, *, shield: bool, refine: bool = False,
                  slack: float = 3.0, margin: float = 0.0, drift: bool = False) -> TensorDictModuleBase:
    """``actor`` as it flies ``env``: inside the :class:`~uav_rl.planners.shield.Refiner` (``refine``, with its
    ``slack`` in m; it keeps the shield's safety test), else inside the lookahead
    :class:`~uav_rl.planners.shield.Shield` (``shield``), else bare. ``margin``: metres the lookahead keeps clear
    beyond the body (it plans for a body of ``env.uav_radius + margin``: its nominal model does not know the wind);
    ``drift``: the lookahead predicts in the wind the UAV measured along its track (the env's ``measured_drift``)."""
    if not (refine or shield):
        return actor
    config = env.config if margin == 0 else replace(env.config, uav_radius=env.config.uav_radius + margin)
    if refine:
        return Shield(actor, config, lookahead=refiner_for(env, slack=slack, config=config, drift=drift))
    return Shield(actor, config, drift=drift)


def resolve_shield(requested: bool | None, trained: TrainConfig) -> bool:
    """Whether to fly inside the shield: as ``requested``, or (None) as the policy was trained."""
    return trained.shield if requested is None else requested


def flown_policy(record: PolicyCheckpoint, env: UAVEnv, app: FlightAppConfig) -> TensorDictModuleBase:
    """The record's actor on ``env``, flown as a flying app's config asks (``shield``, ``refine``,
    ``refine_slack``, ``shield_margin``, ``shield_drift``; ``shield=null``: as the policy was trained)."""
    return flight_policy(load_actor(record, env), env, shield=resolve_shield(app.shield, record.config),
                         refine=app.refine, slack=app.refine_slack, margin=app.shield_margin,
                         drift=record.config.shield_drift if app.shield_drift is None else app.shield_drift)
