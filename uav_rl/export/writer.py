"""A policy as files that run without this repository: the deterministic yaw rate as ONNX or torch.export, and
its observation layout.

:func:`deterministic_policy` is the actor's deterministic action as a plain module (observation ``[B, D]`` ->
yaw rate ``[B, 1]``, rad/s): the mean network, then TanhNormal's deterministic sample (the safe tanh, clamped
``1 - eps`` short of the bounds, scaled onto ``[-omega_max, omega_max]``), which is what the apps fly.
:func:`export` writes it (``policy.onnx``, opset :data:`OPSET`, or ``policy.pt2``), ``policy.json`` (:func:`manifest`)
and copies of :mod:`uav_rl.export.observation` and :mod:`uav_rl.export.flight` (the flight inside the shield, numpy
and ONNX Runtime only). See docs/guide/api.md, "Export".
"""

from __future__ import annotations

import dataclasses
import io
import sys
import warnings
from pathlib import Path
from typing import Any

import torch
from torch import nn

from uav_rl.checkpoint import PRETRAINED_DIR, PolicyCheckpoint, atomic_write_bytes, load_policy, write_json
from uav_rl.config import ConfigError
from uav_rl.env.config import EnvConfig
from uav_rl.export import field, flight, observation, transition, world
from uav_rl.files import file_digest
from uav_rl.flight import load_actor, make_env
from uav_rl.models import policy_mean

__all__ = ["FORMAT", "INPUT", "OPSET", "OUTPUT", "DeterministicPolicy", "deterministic_policy", "export", "manifest"]

FORMAT = "uav-rl-exported-policy-v1"
"""``policy.json``'s ``format``."""
OPSET = 17
"""The ONNX opset the policy is written with (pinned: every op of an MLP with tanh and clip is in it, and ONNX
Runtime 1.x runs it)."""
INPUT, OUTPUT = "observation", "yaw_rate"
"""The model's input and output names."""
BUILD_MAP = "simple"
"""A fixed map the actor is built on: the network reads only the observation and action widths from the env."""


class DeterministicPolicy(nn.Module):
    """The actor's deterministic yaw rate: ``low + (high - low) / 2 · (clamp(tanh(loc), ±(1 - eps)) + 1)``, with
    ``loc = mean(observation)`` (torchrl's ``TanhNormal.deterministic_sample`` with its safe tanh)."""

    def __init__(self, mean: nn.Module, low: float, high: float) -> None:
        super().__init__()
        self.mean = mean
        self.limit = 1.0 - torch.finfo(torch.float32).resolution  # the safe tanh's clamp (torchrl 0.15)
        self.centre, self.half_width = (high + low) / 2, (high - low) / 2
        self.affine = low != -1.0 or high != 1.0  # TanhNormal skips the affine map on the bounds (-1, 1)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        squashed = torch.tanh(self.mean(observation)).clamp(-self.limit, self.limit)
        return self.centre + self.half_width * squashed if self.affine else squashed


def settings_of(config: EnvConfig) -> observation.Settings:
    """The env settings the observation depends on, as the numpy reference reads them.

    Raises:
        ConfigError: an observation the export does not describe (``paper``).
    """
    try:
        return observation.Settings.from_dict(env_entry(config))
    except ValueError as error:
        raise ConfigError(f"env.{error}; export supports policies that observe 'sensor' or 'sensor_geodesic'") from None


def env_entry(config: EnvConfig) -> dict[str, Any]:
    """``policy.json``'s ``env``: the settings the observation, the action and the flight depend on (m, s, rad):
    what :class:`observation.Settings` and :class:`flight.Kinematics` read, and the map knowledge and disturbance
    the policy was trained with (the numpy flight refuses a sensed map or a disturbance)."""
    return {"observation": config.observation, "position_scale": config.position_scale, "n_rays": config.n_rays,
            "ray_range": config.ray_range, "observed_moving": config.observed_moving, "speed": config.speed,
            "dt": config.dt, "omega_max": config.omega_max, "integrator": config.integrator,
            "collision_substeps": config.collision_substeps, "max_steps": config.max_steps,
            "uav_radius": config.uav_radius, "map_knowledge": config.map_knowledge,
            **({"observe_drift": True} if config.observe_drift else {}),
            "disturbance": dataclasses.asdict(config.disturbance),
            "geodesic": {key: value for key, value in dataclasses.asdict(config.geodesic).items()
                         if key not in ("window", "background")}}


def deterministic_policy(record: PolicyCheckpoint) -> tuple[DeterministicPolicy, EnvConfig]:
    """The record's deterministic yaw rate as a module (eval mode, CPU) and the env settings it was trained with.

    Raises:
        ConfigError: the record's observation cannot be exported (see :func:`settings_of`).
    """
    flying = record.with_changes({"env.map": BUILD_MAP, "env.initial_heading": 0.0})
    env = make_env(flying.config, num_envs=1, seed=0, device=torch.device("cpu"))
    settings_of(env.config)
    actor = load_actor(flying, env)
    omega = env.config.omega_max
    return DeterministicPolicy(policy_mean(actor), -omega, omega).eval(), env.config


def _source_name(source: Path | None) -> str | None:
    """The checkpoint file as ``policy.json`` names it: a shipped policy's relative to the package
    (``uav_rl/pretrained/NAME.pt``, the same on every machine), any other as given."""
    if source is None:
        return None
    if source.resolve().parent == PRETRAINED_DIR:
        return f"uav_rl/pretrained/{source.name}"
    return str(source)


def manifest(record: PolicyCheckpoint, config: EnvConfig, *, model: str, fmt: str) -> dict[str, Any]:
    """``policy.json``: the checkpoint (name, file, SHA-256), the model file and its tensors, the action bound, the
    env settings the observation depends on, and the observation's layout entry by entry."""
    settings = settings_of(config)
    return {
        "format": FORMAT,
        "checkpoint": {"name": record.name, "file": _source_name(record.source), "frames": record.frames,
                       "sha256": file_digest(record.source) if record.source is not None else None,
                       "trained_with_shield": record.config.shield},
        "model": {"file": model, "format": fmt, **({"opset": OPSET} if fmt == "onnx" else {}),
                  "input": {"name": INPUT, "shape": ["batch", settings.size], "dtype": "float32"},
                  "output": {"name": OUTPUT, "shape": ["batch", 1], "dtype": "float32", "unit": "rad/s"},
                  "computes": "the policy's deterministic yaw rate (TanhNormal's deterministic sample); no shield"},
        "action": {"name": OUTPUT, "unit": "rad/s", "low": -config.omega_max, "high": config.omega_max,
                   "held_for_s": config.dt},
        "env": env_entry(config),
        "observation": settings.entries(),
    }


def export(record: PolicyCheckpoint, out: Path, *, fmt: str, sources: bool = True) -> list[Path]:
    """Write the record's policy into ``out`` as ``fmt`` (``onnx`` or ``pt2``), with ``policy.json``,
    ``world.py``, ``field.py``, ``observation.py``, ``transition.py`` and ``flight.py`` (``sources=False``: without the modules, as the shipped exports that
    :mod:`uav_rl.export.runtime` flies from inside the package); the files written.

    Raises:
        ConfigError: the record's observation cannot be exported.
        WriteError: a file could not be written.
    """
    policy, config = deterministic_policy(record)
    example = torch.zeros(2, settings_of(config).size)
    model = out / f"policy.{fmt}"
    with torch.no_grad():
        if fmt == "onnx":
            buffer = io.BytesIO()
            with warnings.catch_warnings():
                # The TorchScript exporter, deprecated since torch 2.9 in favour of the torch.export-based one, which
                # needs onnxscript besides onnx; for an MLP both write the same graph.
                warnings.simplefilter("ignore", DeprecationWarning)
                torch.onnx.export(policy, (example,), buffer, dynamo=False, opset_version=OPSET, input_names=[INPUT],
                                  output_names=[OUTPUT], dynamic_axes={INPUT: {0: "batch"}, OUTPUT: {0: "batch"}})
            atomic_write_bytes(model, lambda handle: handle.write(buffer.getvalue()))
        else:
            program = torch.export.export(policy, (example,), dynamic_shapes=({0: torch.export.Dim("batch")},))
            atomic_write_bytes(model, lambda handle: torch.export.save(program, handle))
    write_json(out / "policy.json", manifest(record, config, model=model.name, fmt=fmt))
    written = [model, out / "policy.json"]
    for module in (world, field, observation, transition, flight) if sources else ():  # standalone numpy modules: they run beside the model
        source = Path(module.__file__).read_bytes()
        written.append(out / Path(module.__file__).name)
        atomic_write_bytes(written[-1], lambda handle, source=source: handle.write(source))
    return written


def export_shipped(names: list[str] | None = None) -> list[Path]:
    """Export the shipped policies (default: every ``uav_rl/pretrained/*.pt``) as ONNX into
    ``uav_rl/pretrained/exported/<name>/`` (``make exports``); the dirs written."""
    written = []
    for name in names or sorted(path.stem for path in PRETRAINED_DIR.glob("*.pt")):
        out = PRETRAINED_DIR / "exported" / name
        export(load_policy(name), out, fmt="onnx", sources=False)
        written.append(out)
    return written


if __name__ == "__main__":  # make exports
    for directory in export_shipped(sys.argv[1:]):
        print(f"exported {directory.name} -> {directory}")
