"""The checkpoint's owner: the policy record every app reads, and atomic files that a kill never leaves half written.

A policy checkpoint (``checkpoints/best.pt`` of a training or distillation run, a shipped policy) is one
:class:`PolicyCheckpoint`: the training config it was trained with (upgraded to today's schema and validated as it
is read), the actor's and critic's weights, the frames trained and the evaluation it was chosen by. It is written by
:func:`save_policy` and read by :func:`load_policy` only; a training run's resumable state (``last.pt``, which holds
the policy's keys too) is :mod:`uav_rl.run_state`'s. See docs/ARCHITECTURE.md, "The checkpoint record".
"""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from uav_rl.config import TrainConfig, upgrade_stored_config
from uav_rl.files import (
    PRETRAINED,
    PRETRAINED_DIR,
    CheckpointError,
    WriteError,
    atomic_write_bytes,
    resolve_checkpoint,
    write_json,
)

__all__ = ["FORMAT", "POLICY_EXTRAS", "PRETRAINED", "PRETRAINED_DIR", "REQUIRED_KEYS", "CheckpointError", "PolicyCheckpoint",
           "WriteError", "atomic_write_bytes", "config_as_dict", "load_checkpoint", "load_policy", "policy_from_state",
           "policy_record", "resolve_checkpoint", "save_checkpoint", "save_policy", "stored_train_config", "write_json"]

FORMAT = "uav-rl-checkpoint-v1"


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> None:
    """Atomically save ``state`` tagged with our format name.

    ``state`` must hold only tensors and plain containers (dict, list, tuple, str, numbers, None): what
    :func:`load_checkpoint` reads back with ``weights_only=True`` (convert a TensorDict with ``to_dict()``).
    """
    atomic_write_bytes(path, lambda f: torch.save({"format": FORMAT, **state}, f))


def load_checkpoint(path: str | Path | None, *, prefer: tuple[str, ...] = ("best.pt", "last.pt")) -> dict[str, Any]:
    """The raw contents of a checkpoint written by :func:`save_checkpoint` (a run dir: the first of ``prefer``).

    Apps read :func:`load_policy`'s record instead; this is for the two owners of the files' keys (this module and
    :mod:`uav_rl.run_state`).

    Loaded with ``weights_only=True``: a file whose pickle names anything but tensors and plain containers is
    refused before any of it runs.

    Raises:
        CheckpointError: the file is missing, truncated, not written by uav-rl, or needs more than tensors.
    """
    path = resolve_checkpoint(path, prefer=prefer)
    if not path.is_file():
        shipped = ", ".join(sorted(p.stem for p in PRETRAINED_DIR.glob("*.pt")))
        raise CheckpointError(f"checkpoint={str(path)!r}: file not found (shipped policies, by name: {shipped})")
    try:
        # weights_only: tensors and plain containers only, so loading a shared checkpoint never runs code
        # (a pickle can name any callable; torch's restricted unpickler refuses them).
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        # torch's restricted unpickler names the callable it refused ("... unsupported GLOBAL ..."); any other
        # failure of the unpickler is a broken or foreign file.
        if "global" not in str(error).lower():
            raise CheckpointError(f"checkpoint={str(path)!r}: not a readable checkpoint (UnpicklingError)") from None
        raise CheckpointError(
            f"checkpoint={str(path)!r}: refused: it holds objects other than tensors and plain containers, and "
            "loading those could run code (uav-rl checkpoints never do)"
        ) from None
    except Exception as error:  # torch raises several types for truncated or foreign files
        raise CheckpointError(f"checkpoint={str(path)!r}: not a readable checkpoint ({type(error).__name__})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint={str(path)!r}: not a uav-rl checkpoint (format {FORMAT} expected)")
    return state


def stored_train_config(stored: dict[str, Any], *, label: str = "checkpoint") -> TrainConfig:
    """A stored training config as today's validated :class:`TrainConfig` (older layouts upgraded; a field newer
    than the checkpoint takes its default, the behaviour when it was written).

    Raises:
        CheckpointError: the stored config does not fit today's schema or its ranges.
    """
    try:
        merged = OmegaConf.merge(OmegaConf.structured(TrainConfig), upgrade_stored_config(stored))
        config = OmegaConf.to_object(merged)
    except (OmegaConfBaseException, ValueError) as error:
        raise CheckpointError(f"{label}: its stored training config does not fit this version "
                              f"({str(error).splitlines()[0] if str(error) else type(error).__name__})") from None
    assert isinstance(config, TrainConfig)
    return config


def config_as_dict(config: TrainConfig) -> dict[str, Any]:
    """A training config as the plain dict checkpoints store (and summaries and run dirs compare)."""
    stored = OmegaConf.to_container(OmegaConf.structured(config))
    assert isinstance(stored, dict)
    return stored  # type: ignore[return-value]


WIND, WIND_LOW = "env.disturbance.wind", "env.disturbance.wind_low"


@dataclass(frozen=True)
class PolicyCheckpoint:
    """A trained policy as every app reads it: the config it was trained with and its networks' weights.

    ``extra`` holds what a writer adds beside the policy (``distil``: how it was distilled); ``source`` and ``name``
    say where it was read from (None for a record not read from a file) and how the user named it.
    """

    config: TrainConfig
    actor: dict[str, torch.Tensor]
    critic: dict[str, torch.Tensor]
    frames: int | None = None
    evaluation: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    source: Path | None = None
    name: str | None = None

    def state(self) -> dict[str, Any]:
        """The file's contents (:data:`FORMAT` is added by :func:`save_checkpoint`)."""
        return {"config": config_as_dict(self.config), "actor": self.actor, "critic": self.critic,
                "frames": self.frames, "evaluation": self.evaluation, **self.extra}

    def with_changes(self, changes: Mapping[str, Any]) -> PolicyCheckpoint:
        """This policy with ``changes`` (dotted key -> value) applied to its training config and validated: the
        one place an app's overrides (a map to fly, a heading, the command line's ``env.*`` / ``eval.*``) meet a
        stored config. The weights are shared, not copied.

        A wind given without ``env.disturbance.wind_low`` is that wind: the stored ``wind_low`` (a policy trained on
        a range of wind speeds) is dropped, so ``env.disturbance.wind=5`` flies 5 m/s in every episode."""
        if WIND in changes and WIND_LOW not in changes:
            changes = {**changes, WIND_LOW: None}
        config = OmegaConf.structured(self.config)
        for key, value in changes.items():
            OmegaConf.update(config, key, value, merge=False)
        changed = OmegaConf.to_object(config)
        assert isinstance(changed, TrainConfig)
        return replace(self, config=changed)


def policy_record(config: TrainConfig, actor: torch.nn.Module | dict[str, torch.Tensor],
                  critic: torch.nn.Module | dict[str, torch.Tensor], *, frames: int | None,
                  evaluation: dict[str, Any] | None, **extra: Any) -> PolicyCheckpoint:
    """A record of ``actor`` and ``critic`` (modules as they are now, or state dicts) as detached CPU copies of
    their weights."""
    def weights(module: torch.nn.Module | dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        state = module if isinstance(module, dict) else module.state_dict()
        return {k: v.detach().cpu().clone() for k, v in state.items()}

    return PolicyCheckpoint(config=config, actor=weights(actor), critic=weights(critic), frames=frames,
                            evaluation=evaluation, extra=extra)


REQUIRED_KEYS = ("config", "actor", "critic")
"""What a policy file must hold (``frames`` and ``evaluation`` may be absent, and a run's last.pt holds more)."""
POLICY_EXTRAS = ("distil",)
"""Keys a policy file may hold beside the record's own fields."""


def save_policy(path: str | Path, record: PolicyCheckpoint) -> None:
    """Atomically write ``record`` (what :func:`load_policy` reads back)."""
    save_checkpoint(path, record.state())


def load_policy(path: str | Path | None) -> PolicyCheckpoint:
    """The policy of a checkpoint, a run dir (its best.pt, else last.pt), a shipped name, or None (the default).

    Raises:
        CheckpointError: the file is missing, unreadable or not ours, or its config does not fit this version.
    """
    source = resolve_checkpoint(path)
    # A shipped name (or the default) stays a name, not this machine's path to it.
    return policy_from_state(load_checkpoint(source), label=f"checkpoint={str(source)!r}", path=source,
                             name=source.stem if path is None else str(path))


def policy_from_state(state: dict[str, Any], *, label: str, path: Path | None = None,
                      name: str | None = None) -> PolicyCheckpoint:
    """The record of a policy file's contents (``label``: what to call them in an error; ``path``, ``name``: the
    record's ``source`` and ``name``).

    Raises:
        CheckpointError: the contents hold no policy, or its config does not fit this version.
    """
    missing = [key for key in REQUIRED_KEYS if key not in state]
    if missing:
        raise CheckpointError(f"{label}: holds no policy (missing {', '.join(missing)})")
    return PolicyCheckpoint(config=stored_train_config(state["config"], label=label), actor=state["actor"],
                            critic=state["critic"], frames=state.get("frames"), evaluation=state.get("evaluation"),
                            extra={key: state[key] for key in POLICY_EXTRAS if key in state}, source=path, name=name)
