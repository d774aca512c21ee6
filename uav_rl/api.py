"""The planner as a library: :class:`Planner` loads a policy once, then plans whole paths or decides one yaw rate.

``Planner.load(name | run dir | checkpoint file)`` reads the policy record (:mod:`uav_rl.checkpoint`) and how to
fly it (bare, inside the lookahead shield, inside the refiner: :mod:`uav_rl.flight`). :meth:`Planner.plan` flies one
episode on a map and returns the :class:`FlightPath` that ``python -m uav_rl.fly`` writes as ``path.json``;
:meth:`Planner.decide` gives the yaw rate for one pose in a world, shield included, for a control loop at the
decision rate. Both fly the env's own transition and observation, so a loop of ``decide`` over a planned path's
poses gives the path's yaw rates bit for bit.

Bad input raises the one-line exceptions the apps print: :class:`~uav_rl.checkpoint.CheckpointError` (an unknown
policy name, an unreadable file), :class:`~uav_rl.env.maps.MapError` (a map that fails validation),
:class:`~uav_rl.config.ConfigError` (a flight option out of range, an observation that does not fit the actor) and
:class:`PoseError` (a pose outside the map's bounds). See docs/guide/api.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from uav_rl.checkpoint import PolicyCheckpoint, load_policy
from uav_rl.config import ConfigError, FlightAppConfig
from uav_rl.env import UAVEnv
from uav_rl.env.config import EnvConfig
from uav_rl.env.disturbance import MEASURED_DRIFT, drift_observation
from uav_rl.env.dynamics import integrate, wrap_heading
from uav_rl.env.maps import MapError, MapSpec, load_map
from uav_rl.env.sensing import KnownCells
from uav_rl.env.step import StepParams, UAVState, World, advance_world, observe
from uav_rl.evaluation import EpisodeResults, run_episodes
from uav_rl.flight import episode_envs, flown_policy, make_env, resolve_device
from uav_rl.flight_path import FlightPath, MapSource, Pose, PoseError, outcome

__all__ = ["DEFAULT", "FlightPath", "MapSource", "Planner", "Pose", "PoseError", "outcome"]

DEFAULT = "default"
"""The name :meth:`Planner.load` reads as the shipped default policy (``uav_rl.checkpoint.PRETRAINED``)."""

@dataclass
class _Flight:
    """What :meth:`Planner.decide` keeps for the world it flies: the env, its policy and a tensordict to fill."""

    spec: MapSpec
    env: UAVEnv
    policy: TensorDictModuleBase
    params: StepParams
    template: TensorDictBase


class Planner:
    """A trained policy and how to fly it; build it with :meth:`load`.

    Args:
        record: the policy record (:func:`uav_rl.checkpoint.load_policy`).
        flight: how to fly it (``shield``, ``refine``, ``refine_slack``, ``seed``, ``device``), validated.
        device: the device already resolved from ``flight.device`` (default: resolved here).
    """

    def __init__(self, record: PolicyCheckpoint, flight: FlightAppConfig, *, device: torch.device | None = None) -> None:
        self.record, self.flight = record, flight
        self.device = resolve_device(flight.device) if device is None else device
        self._decider: _Flight | None = None

    @classmethod
    def load(cls, source: str | Path | None = DEFAULT, *, shield: bool | None = None, refine: bool = False,
             refine_slack: float = 3.0, shield_margin: float = 0.0, shield_drift: bool | None = None, device: str = "cpu",
             seed: int = 0, changes: Mapping[str, Any] | None = None) -> Planner:
        """The policy of ``source`` ("default" or None: the shipped default; a shipped name such as
        ``generalist_charge``; a run dir; a checkpoint file), flown as asked (``shield=None``: as it was trained).

        ``changes``: the stored training config's values to fly with instead, by dotted key (``{"env.uav_radius":
        1.0, "env.disturbance.wind": 5.0}``: :meth:`PolicyCheckpoint.with_changes`).

        Raises:
            CheckpointError: the name, dir or file holds no policy we can read (the message lists the shipped names).
            ConfigError: a flight option out of range (``refine=True`` with ``shield=False``, a device not here).
        """
        flight = FlightAppConfig(checkpoint=source, seed=seed, device=device, shield=shield, refine=refine,
                                 refine_slack=refine_slack, shield_margin=shield_margin, shield_drift=shield_drift)
        resolve_device(device)
        record = load_policy(None if source in (None, DEFAULT) else source)
        return cls(record.with_changes(dict(changes)) if changes else record, flight)

    @property
    def source(self) -> str:
        """The checkpoint file the policy was read from."""
        return str(self.record.source)

    @property
    def uav_radius(self) -> float:
        """The body the policy flies, m (its config's ``env.uav_radius``, changes included)."""
        return float(self.record.config.env.uav_radius)

    @property
    def name(self) -> str:
        """How the policy was named (a shipped name stays a name), else its file."""
        return self.record.name or str(self.record.source)

    def plan(self, map: MapSource, *, heading: float | None, start: tuple[float, float] | None = None,
             seed: int | None = None) -> FlightPath:
        """One deterministic episode on ``map`` from ``start`` (default: the map's) at ``heading`` rad (None: drawn
        from ``seed``, default the planner's), as ``python -m uav_rl.fly`` flies it.

        Raises:
            MapError: the map (or the map with this start) fails validation; ``map='random'`` is not one layout.
            ConfigError: ``heading`` is not finite; the map's observation does not fit the actor.
        """
        spec = _layout(map, start)
        if heading is not None and not math.isfinite(heading):
            raise ConfigError(f"heading={heading!r}: must be a finite number of radians (or None)")
        changes: dict[str, Any] = {"env.initial_heading": heading}
        if isinstance(map, (str, Path)):
            changes["env.map"] = str(map)  # the config names the map flown (the record's error messages read it)
        record = self.record.with_changes(changes)
        env = make_env(record.config, num_envs=1, seed=self.flight.seed if seed is None else seed,
                       device=self.device, map=spec)
        results = run_episodes(env, flown_policy(record, env, self.flight))
        yaw_rates = results.yaw_rates[0]
        return FlightPath(
            map=spec,
            positions=results.trajectories[0].cpu().numpy(),
            headings=_headings(results.initial_heading[:1], yaw_rates, env),
            yaw_rates=yaw_rates.cpu().numpy(),
            length=float(results.path_length[0]),
            outcome=outcome(bool(results.success[0]), bool(results.collision[0]), bool(results.out_of_bounds[0])),
            steps=int(results.steps[0]),
            initial_heading=float(results.initial_heading[0]),
            shielded=int(results.shielded[0]) if results.shielded is not None else None,
            decision_length=float(results.decision_path_length[0]) if results.decision_path_length is not None
            else None,
            static_clearance=_first_finite(results.min_static_clearance),
            patrol_clearance=_first_finite(results.min_separation),
            known=_known_cells(env, results),
            discovered=float(results.discovered[0]) if results.discovered is not None else None,
        )

    def episodes(self, map: MapSource, *, episodes: int, seed: int | None = None,
                 ) -> tuple[EpisodeResults, EnvConfig]:
        """``episodes`` deterministic episodes on ``map`` from initial headings drawn from ``seed`` (default: the
        planner's), flown ``flight.EPISODE_BATCH`` at a time, as ``python -m uav_rl.benchmark`` flies a map; and
        the env settings they were flown with (what a reference planner needs to fly the same UAV).

        Raises:
            MapError: the map fails validation.
        """
        spec = _layout(map, None)
        record = self.record.with_changes({"env.map": str(map)}) if isinstance(map, (str, Path)) else self.record
        env = make_env(record.config, num_envs=episode_envs(episodes), seed=self.flight.seed if seed is None else seed,
                       device=self.device, map=spec)
        return run_episodes(env, flown_policy(record, env, self.flight), episodes=episodes), env.config

    @torch.no_grad()
    def decide(self, pose: Pose | tuple[float, float, float], world: MapSource, *, t: float = 0.0,
               drift: tuple[float, float] | None = None) -> float:
        """The yaw rate (rad/s) to fly for ``pose`` (x m, y m, heading rad) in ``world``, ``t`` s into the flight
        (patrols move with it; the env's clock counts decisions, so ``t`` is taken to the nearest one), shield or
        refiner included. The world's env and field are built on the first call and kept while the same world is
        passed (pass the :class:`MapSpec`, or the same file, in a loop). ``drift``: the wind the vehicle measured
        along its track, (x, y) m/s, for a policy that observes it (``env.observe_drift``) and a shield that predicts
        in it (``shield_drift``); None: still air.

        Raises:
            MapError: ``world`` fails validation.
            PoseError: the pose is not finite or lies outside the world's bounds; ``t`` is negative or not finite;
                ``drift`` is not two finite numbers.
        """
        flight = self._flight(world)
        x, y, heading = (float(v) for v in pose)
        (x_lo, x_hi), (y_lo, y_hi) = flight.spec.bounds
        if not all(math.isfinite(v) for v in (x, y, heading)):
            raise PoseError(f"pose=({x!r}, {y!r}, {heading!r}): must be finite (x m, y m, heading rad)")
        if not (x_lo < x < x_hi and y_lo < y < y_hi):
            raise PoseError(f"pose=({x!r}, {y!r}): must lie inside the map's bounds "
                            f"[[{x_lo:g}, {x_hi:g}], [{y_lo:g}, {y_hi:g}]]")
        if not (math.isfinite(t) and t >= 0):
            raise PoseError(f"t={t!r}: must be a finite number of seconds >= 0")
        env, device = flight.env, self.device
        td = flight.template.clone()
        position = torch.tensor([[x, y]], device=device)
        # As the env keeps it: wrapped in float64 first (precise for large angles), then again in float32.
        angle = wrap_heading(torch.tensor([[math.remainder(heading, 2 * math.pi) % (2 * math.pi)]], device=device))
        step_count = torch.full((1, 1), round(t / env.config.dt), dtype=torch.int64, device=device)
        world_now = World.from_tensordict(td.get("world"))
        uav = UAVState(position, angle, step_count)
        observation = observe(uav, world_now, advance_world(world_now, step_count.to(position.dtype) * env.config.dt),
                              flight.params)
        measured = None
        if drift is not None:
            wind = tuple(float(v) for v in drift)
            if len(wind) != 2 or not all(math.isfinite(v) for v in wind):
                raise PoseError(f"drift={drift!r}: must be two finite numbers (x, y) m/s")
            measured = torch.tensor([wind], device=device)
            if MEASURED_DRIFT in td.keys():  # the drift-aware shield predicts in it
                td.set(MEASURED_DRIFT, measured)
        if env.config.observe_drift:
            observation = torch.cat([observation, drift_observation(measured, angle, env.config.speed)], dim=-1)
        td.update({"position": position, "heading": angle, "step_count": step_count, "observation": observation})
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            action = flight.policy(td).get("action")
        return float(action.clamp(-env.config.omega_max, env.config.omega_max))

    def _flight(self, world: MapSource) -> _Flight:
        """The env and policy for ``world``, built once per world (the last one is kept)."""
        if isinstance(world, MapSpec) and self._decider is not None and self._decider.spec == world:
            return self._decider
        spec = _layout(world, None)
        if self._decider is None or self._decider.spec != spec:
            record = self.record.with_changes({"env.initial_heading": 0.0})
            env = make_env(record.config, num_envs=1, seed=self.flight.seed, device=self.device, map=spec)
            params = StepParams.of(env.config, env.device, env.layout_source.field)
            self._decider = _Flight(spec, env, flown_policy(record, env, self.flight), params, env.reset())
        return self._decider


def _known_cells(env: UAVEnv, results: EpisodeResults) -> KnownCells | None:
    """The first episode's known map at its end, to draw (None on a full map)."""
    if env.known_map is None or not results.known_maps:
        return None
    grid = env.known_map.grid
    origin = grid.origin[0].tolist()
    prior = results.known_priors[0].numpy() if results.known_priors else None
    return KnownCells(results.known_maps[0].numpy() >= 0, (origin[0], origin[1]), grid.resolution, prior)


def _first_finite(values: torch.Tensor | None) -> float | None:
    """The first episode's value, None where it is missing or inf (JSON has no inf)."""
    return float(values[0]) if values is not None and math.isfinite(float(values[0])) else None


def _layout(map: MapSource, start: tuple[float, float] | None) -> MapSpec:
    """``map`` read and validated as one layout, its start replaced by ``start`` (validated again).

    Raises:
        MapError: it fails validation, or it is ``random`` (a generator, not a layout).
    """
    spec = load_map(map)
    if not isinstance(spec, MapSpec):
        raise MapError(f"map={map!r}: the planner needs one layout (a YAML file, a dict, a MapSpec or a built-in "
                       "name), not the random generator")
    if start is None:
        return spec
    try:
        x, y = (float(v) for v in start)
    except (TypeError, ValueError):
        raise MapError(f"start={start!r}: must be [x, y] in metres") from None
    if (x, y) == tuple(spec.start):
        return spec
    moved = load_map(replace(spec, start=(x, y)))  # validated again: the start must be free and reach the goal
    assert isinstance(moved, MapSpec)
    return moved


def _headings(initial: torch.Tensor, yaw_rates: torch.Tensor, env: UAVEnv) -> np.ndarray:
    """The headings along a flight, ``[T + 1]``: the start's, then each decision's through the env's own integrator
    (the heading does not depend on the position, so these are the env's headings bit for bit)."""
    config = env.config
    heading = initial.reshape(1, 1)
    headings = [heading]
    origin = torch.zeros(1, 2, device=heading.device)
    for omega in yaw_rates.reshape(-1, 1, 1):
        _, heading = integrate(origin, heading, omega, speed=config.speed, dt=config.dt, integrator=config.integrator)
        headings.append(heading)
    return torch.cat(headings).reshape(-1).cpu().numpy()
