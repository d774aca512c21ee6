"""The exported runtime from inside uav_rl: ``python -m uav_rl.fly runtime=exported|auto`` flies a policy's exported
files (:mod:`uav_rl.export.flight`: ONNX Runtime, the numpy observation and shield) instead of the env, no torch.

Every shipped policy has its export beside it, ``uav_rl/pretrained/exported/<name>/`` (``policy.onnx``,
``policy.json``; ``make exports`` writes them, tests/test_export_runtime.py checks they are the shipped files'):
:func:`export_dir` finds a checkpoint's, or takes an export dir itself (``checkpoint=DIR`` holding ``policy.json``).
:class:`ExportedPlanner` flies one, returning the :class:`~uav_rl.flight_path.FlightPath` that
:meth:`uav_rl.api.Planner.plan` returns for the same flight; :func:`unsupported` says when it cannot fly what the
command asks exactly as the env would (then ``auto`` flies the torch env).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from uav_rl.config import FlyConfig
from uav_rl.env.maps import MapSpec
from uav_rl.export import flight, observation
from uav_rl.files import PRETRAINED_DIR, CheckpointError, file_digest, resolve_checkpoint
from uav_rl.flight_path import FlightPath

__all__ = ["EXPORTED_DIR", "ExportedPlanner", "Unsupported", "export_dir", "unsupported"]

EXPORTED_DIR = PRETRAINED_DIR / "exported"
"""The shipped policies' exports, one dir per shipped name."""
MANIFEST = "policy.json"


class Unsupported(ValueError):
    """A flight the exported runtime cannot fly as the env would (one line saying why)."""


def export_dir(checkpoint: Any) -> Path:
    """The exported files of ``checkpoint`` (null or a shipped name: its shipped export; a dir holding
    ``policy.json``: that dir).

    Raises:
        Unsupported: it has no export (a training run's checkpoint: export it first), or the shipped export is not of
            the shipped file (its SHA-256 differs).
    """
    if checkpoint not in (None, "", "None", "null") and (Path(str(checkpoint)) / MANIFEST).is_file():
        return Path(str(checkpoint))
    try:
        source = resolve_checkpoint(checkpoint)
    except CheckpointError as error:
        raise Unsupported(str(error)) from None
    directory = EXPORTED_DIR / source.stem
    if source.parent != PRETRAINED_DIR or not (directory / MANIFEST).is_file():
        raise Unsupported(f"checkpoint={str(checkpoint)!r} has no exported files (python -m uav_rl.export "
                          f"checkpoint=... out=DIR, then checkpoint=DIR)")
    stored = json.loads((directory / MANIFEST).read_text())["checkpoint"]["sha256"]
    if stored != file_digest(source):
        raise Unsupported(f"{directory} was exported from another {source.name} than the one shipped (make exports)")
    return directory


def unsupported(cfg: FlyConfig) -> str | None:
    """Why the exported runtime cannot fly ``cfg`` exactly as the env would, or None when it can (its export found)."""
    if cfg.heading is None:
        return "heading=null: the heading is drawn from torch's generator"
    if cfg.refine:
        return "refine=true: the refiner flies in the env"
    if cfg.shield_drift:
        return "shield_drift=true: the measured drift is the env's (a wind or gusts)"
    if cfg.device not in ("cpu", "auto"):
        return f"device={cfg.device!r}: the exported runtime flies on the CPU"
    changes = cfg.env.changes()
    if changes:
        key = next(iter(changes))
        return f"{key}={changes[key]!r}: the exported runtime flies the policy's own env settings"
    try:
        env = json.loads((export_dir(cfg.checkpoint) / MANIFEST).read_text())["env"]
    except Unsupported as error:
        return str(error)
    knowledge = env.get("map_knowledge", "full")
    if knowledge != "full":
        return f"env.map_knowledge={knowledge!r} (the policy's): the exported runtime knows the whole map"
    for name, value in env.get("disturbance", {}).items():
        if value:
            return f"env.disturbance.{name}={value!r} (the policy's): the exported runtime flies the nominal model"
    return None


class ExportedPlanner:
    """An exported policy and how to fly it: :meth:`plan` is :meth:`uav_rl.api.Planner.plan` without torch.

    Args:
        directory: the export (``policy.onnx``, ``policy.json``).
        shield: fly inside the lookahead shield (None: as the policy was trained).
        shield_margin: metres the shield's lookahead keeps clear beyond the body.
    """

    def __init__(self, directory: Path, *, shield: bool | None = None, shield_margin: float = 0.0) -> None:
        self.directory = directory
        self.manifest = json.loads((directory / MANIFEST).read_text())
        self.policy, self.settings, self.kinematics = flight.load(directory)
        trained = bool(self.manifest["checkpoint"].get("trained_with_shield", False))
        self.shield = trained if shield is None else shield
        self.shield_margin = shield_margin
        self._fields: dict[MapSpec, observation.Field | None] = {}

    @classmethod
    def load(cls, cfg: FlyConfig) -> ExportedPlanner:
        """The export ``cfg.checkpoint`` names, flown as ``cfg`` asks (see :func:`unsupported` for what it must not)."""
        return cls(export_dir(cfg.checkpoint), shield=cfg.shield, shield_margin=cfg.shield_margin)

    @property
    def source(self) -> str:
        """The checkpoint the export was written from (its file as ``policy.json`` names it)."""
        return str(self.manifest["checkpoint"].get("file") or self.directory)

    @property
    def uav_radius(self) -> float:
        return self.kinematics.uav_radius

    def plan(self, spec: MapSpec, *, heading: float) -> FlightPath:
        """One flight on ``spec`` from its start at ``heading`` rad.

        Raises:
            Unsupported: the map asks for what the runtime does not fly (one line).
        """
        world = observation.World.from_map(spec.to_dict())
        try:
            field = self._field(spec, world)
            flown = flight.fly(self.policy, self.settings, self.kinematics, world, spec.start, heading,
                               shield=self.shield, shield_margin=self.shield_margin, field=field)
        except ValueError as error:
            raise Unsupported(str(error)) from None
        return FlightPath(
            map=spec, positions=flown.positions, headings=flown.headings, yaw_rates=flown.yaw_rates,
            length=float(flown.length), outcome=flown.outcome, steps=int(flown.steps),
            initial_heading=float(flown.headings[0]), shielded=flown.shielded,
            decision_length=float(flown.decision_length), static_clearance=_finite(flown.static_clearance),
            patrol_clearance=_finite(flown.patrol_clearance))

    def _field(self, spec: MapSpec, world: observation.World) -> observation.Field | None:
        """The map's geodesic field, marched once per map (None: the policy does not observe it)."""
        if self.settings.observation != "sensor_geodesic":
            return None
        if spec not in self._fields:
            self._fields[spec] = observation.geodesic_field(world, self.settings)
        return self._fields[spec]


def _finite(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)

