"""One UAV flying one map with an exported policy, in pure numpy: ``uav_rl.api.Planner.plan`` without torch.

:func:`fly` flies a deterministic episode as the torch env does, decision for decision: the observation of the sibling
:mod:`observation` module (the patrols' circles where they are), the ONNX policy's yaw rate (:class:`OnnxPolicy`),
the lookahead shield's veto (:class:`Lookahead`, ``uav_rl/planners/shield.py``), then one step of
``uav_rl/env/step.py: transition``: eq. (15) integrated (``env/dynamics.py``) and the swept test of the step's chords
against the obstacles grown by the body, the bounds, the goal and the patrols (``env/swept.py``, ``env/moving.py``,
``env/geometry.py``). Each port follows its torch original's float32 operations in the same order. Two things differ
below the last bit: float32 ``sin`` and ``cos`` (torch's vectorised SLEEF is within 1 ulp of the correctly rounded
value taken here) and ONNX Runtime's matmul, so positions and yaw rates follow the torch flight's to float32 noise,
and a shield decision that sits on the edge of its test can go the other way (tests/test_export_flight.py measures it).
The transition itself (kinematics, body, patrols, the swept test) is the sibling :mod:`transition`.

Standalone on purpose, as :mod:`observation` is: numpy, onnxruntime (imported when :class:`OnnxPolicy` is built) and
those two siblings, so ``python -m uav_rl.export`` copies this file beside ``policy.onnx``. What it cannot fly exactly as
the env does is refused with one ``ValueError`` line: a disturbance, a sensed map, an unknown integrator, a patrol
whose segment is shorter than a collision chord, a model whose input width is not the observation's.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

try:
    from uav_rl.export import observation, transition
except ImportError:  # copied beside policy.onnx by python -m uav_rl.export
    import observation  # type: ignore[import-not-found,no-redef]
    import transition  # type: ignore[import-not-found,no-redef]

__all__ = ["Flight", "Kinematics", "Lookahead", "OnnxPolicy", "fly", "load"]

F32 = np.float32
Kinematics = transition.Kinematics  # what load() reads (defined beside the transition it drives)


class OnnxPolicy:
    """The exported deterministic yaw rate, run by ONNX Runtime on one thread: ``policy(obs [B, D]) -> [B]`` rad/s."""

    def __init__(self, path: str | Path) -> None:
        import onnxruntime  # type: ignore[import-untyped]  # here: the numpy parts of this module import without it

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads, options.inter_op_num_threads = 1, 1
        self.session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        (entry,) = self.session.get_inputs()
        self.input_name = entry.name
        self.size: int | None = entry.shape[-1] if isinstance(entry.shape[-1], int) else None

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        batch = np.asarray(observation, F32)
        if batch.ndim != 2 or (self.size is not None and batch.shape[1] != self.size):
            raise ValueError(f"observation shape {list(batch.shape)}: the policy takes [batch, {self.size}]")
        return np.asarray(self.session.run(None, {self.input_name: batch})[0], F32).reshape(-1)


# ---------------------------------------------------------------- the lookahead shield (planners/shield.py)

def _linspace(low: float, high: float, steps: int) -> np.ndarray:
    """``torch.linspace`` in float32: from each end halfway, ``start + step * i`` as one fused multiply-add."""
    start, end = F32(low), F32(high)
    step = np.float64((end - start) / F32(steps - 1))
    i = np.arange(steps)
    rates: np.ndarray = np.where(i < steps // 2, np.float64(start) + step * i,
                                 np.float64(end) - step * (steps - i - 1)).astype(F32)
    return rates


class Lookahead:
    """The shield's veto (``shield.Lookahead``): the policy's clamped yaw rate is kept when one of ``continuations``
    constant rates flown after it for ``horizon - 1`` decisions stays clear (or reaches the goal); else the fan's
    passing rate nearest it (ties: the lower), else the policy's. ``body``: the world grown by the body the shield
    plans for (the UAV's radius plus the app's ``shield_margin``)."""

    def __init__(self, kinematics: transition.Kinematics, body: transition.Body, *, horizon: int = 4, fan: int = 9,
                 continuations: int = 5) -> None:
        if horizon < 1 or fan < 2 or continuations < 1:
            raise ValueError(f"Shield(horizon={horizon}, fan={fan}, continuations={continuations}): "
                             "needs horizon >= 1, fan >= 2, continuations >= 1")
        self.kinematics, self.body, self.horizon = kinematics, body, horizon
        w = kinematics.omega_max
        self.rates = _linspace(-w, w, continuations) if continuations > 1 else np.zeros(1, F32)
        self.fan = _linspace(-w, w, fan)

    def viable(self, position: np.ndarray, heading: np.float32, start_time: np.float32,
               first: np.ndarray) -> np.ndarray:
        """Whether each first yaw rate ``first [K]`` has a safe continuation: ``[K]`` bool (``shield.viable``)."""
        k, c = len(first), len(self.rates)
        rates = (np.repeat(first, c), np.tile(self.rates, k))
        where = np.broadcast_to(position, (k * c, 2))
        heading_now, time = np.full(k * c, heading, F32), np.full(k * c, start_time, F32)
        alive, arrived = np.ones(k * c, bool), np.zeros(k * c, bool)
        for decision in range(self.horizon):
            omega = rates[min(decision, 1)]
            new_position, new_heading = transition.integrate(where, heading_now, omega, self.kinematics)
            events = transition.swept_events(where, heading_now, omega, new_position, time, self.body, self.kinematics)
            alive &= arrived | ~(events.collision | events.out_of_bounds)
            reached = events.success & alive & ~arrived
            arrived |= reached
            moving = ~arrived | reached  # an arrived rollout stays where it reached the goal
            where = np.where(moving[:, None], new_position, where)
            heading_now, time = new_heading, time + F32(self.kinematics.dt)
        safe: np.ndarray = np.any(alive.reshape(k, c), axis=-1)
        return safe

    def __call__(self, action: np.float32, position: np.ndarray, heading: np.float32,
                 step_count: int) -> tuple[np.float32, bool]:
        """The yaw rate to fly for the policy's ``action`` at the pose, and whether it replaced the action."""
        k = self.kinematics
        wanted = np.clip(action, F32(-k.omega_max), F32(k.omega_max))
        start_time = F32(step_count) * F32(k.dt)
        if self.viable(position, heading, start_time, np.array([wanted], F32))[0]:
            return action, False
        safe = self.viable(position, heading, start_time, self.fan)
        if not safe.any():
            return action, False
        return self.fan[np.argmin(np.where(safe, np.abs(self.fan - wanted), np.inf))], True


# ---------------------------------------------------------------- the episode (env/uav_env.py, evaluation.py)

@dataclass(frozen=True)
class Flight:
    """One episode, as ``uav_rl.api.FlightPath`` holds it: ``positions [T + 1, 2]`` m and ``headings [T + 1]`` rad in
    [0, 2π) from the start; ``yaw_rates [T]`` rad/s as flown (clamped; the shield's where it replaced the policy's);
    ``length`` m flown up to the goal circle's edge and ``decision_length`` the whole decisions'; ``outcome``:
    ``success``, ``collision``, ``out_of_bounds`` or ``timeout``; ``shielded``: decisions the shield changed (None
    flown bare); the body's least clearance from a static obstacle and from a patrol, m (None: none met)."""

    positions: np.ndarray
    headings: np.ndarray
    yaw_rates: np.ndarray
    length: float
    decision_length: float
    outcome: str
    steps: int
    shielded: int | None
    static_clearance: float | None
    patrol_clearance: float | None

    @property
    def success(self) -> bool:
        return self.outcome == "success"


def world_at(world: observation.World, patrols: transition.Patrols, centres: np.ndarray | None) -> observation.World:
    """``world`` with its patrols' circles at ``centres [M, 2]`` after the static ones, as the rays see them (the
    env's ``advance_world``)."""
    if centres is None or not len(patrols.radius):
        return world
    return replace(world, circles=np.concatenate([world.circles, np.concatenate([centres, patrols.radius[:, None]], 1)]))


def fly(policy: OnnxPolicy, settings: observation.Settings, kinematics: transition.Kinematics, world: observation.World,
        start: tuple[float, float], heading: float, *, shield: bool = True, shield_margin: float = 0.0,
        field: observation.Field | None = None) -> Flight:
    """One deterministic episode from ``start`` (m) at ``heading`` (rad, any value), as ``Planner.plan`` flies it:
    inside the lookahead shield (planning for a body of ``uav_radius + shield_margin`` m) or bare; ``field``: the
    map's :func:`observation.geodesic_field` for the body (marched here if not given).

    Raises:
        ValueError: what the env would fly otherwise (see the module docstring), a heading that is not finite.
    """
    k = kinematics
    if not math.isfinite(heading):
        raise ValueError(f"heading={heading!r}: must be a finite number of radians")
    if settings.observation == "sensor_geodesic" and field is None:
        field = observation.geodesic_field(world, settings, uav_radius=k.uav_radius)
    patrols = transition.Patrols.of(world.moving, k)
    body = transition.Body.of(world, patrols, k.uav_radius)
    lookahead = Lookahead(k, transition.Body.of(world, patrols, k.uav_radius + shield_margin)) if shield else None
    position = np.asarray(start, F32).reshape(1, 2)
    # As the env's reset: wrapped in float64 first (precise for large angles), then again in float32.
    pointing = transition.wrap_heading(np.array([math.remainder(heading, transition.TWO_PI) % transition.TWO_PI], F32))
    positions, headings, yaw_rates = [position[0]], [pointing[0]], []
    step_length = F32(k.speed * k.dt)
    length = decision_length = F32(0)
    static, patrol = F32(np.inf), F32(np.inf)
    now = np.zeros(1, F32)
    shielded, view, events = 0, world_at(world, patrols, patrols.centres_at(now)[0]), None
    seen = (patrols.centres_at(now)[0], patrols.velocities_at(now)[0], patrols.radius)  # the observed patrols
    for steps in range(k.max_steps):
        pose = (float(position[0, 0]), float(position[0, 1]), float(pointing[0]))
        action = policy(observation.observe(settings, view, pose, field=field, patrols=seen)[None])[0]
        if lookahead is not None:
            action, vetoed = lookahead(action, position[0], pointing[0], steps)
            shielded += vetoed
        omega = np.clip(np.array([action], F32), F32(-k.omega_max), F32(k.omega_max))
        new_position, new_heading = transition.integrate(position, pointing, omega, k)
        step_start = np.array([steps], F32) * F32(k.dt)
        centres = patrols.centres_at(step_start + F32(k.dt))
        events = transition.swept_events(position, pointing, omega, new_position, step_start, body, k,
                                         moving_centres=centres, report_clearance=True)
        assert events.static_separation is not None
        decision_length = decision_length + step_length
        length = length + events.goal_crossing[0] * step_length
        static, patrol = min(static, events.static_separation[0]), min(patrol, events.moving_separation[0])
        position, pointing = new_position, new_heading
        positions.append(position[0])
        headings.append(pointing[0])
        yaw_rates.append(omega[0])
        if events.success[0] or events.collision[0] or events.out_of_bounds[0]:
            break
        view = world_at(world, patrols, centres[0])
        seen = (centres[0], patrols.velocities_at(step_start + F32(k.dt))[0], patrols.radius)
    assert events is not None
    outcome = ("success" if events.success[0] else "collision" if events.collision[0]
               else "out_of_bounds" if events.out_of_bounds[0] else "timeout")
    return Flight(np.stack(positions), np.array(headings, F32), np.array(yaw_rates, F32), float(length),
                  float(decision_length), outcome, len(yaw_rates), shielded if shield else None,
                  float(static) if math.isfinite(static) else None, float(patrol) if math.isfinite(patrol) else None)


def load(directory: str | Path) -> tuple[OnnxPolicy, observation.Settings, transition.Kinematics]:
    """The policy, the observation settings and the kinematics of an export (``DIR/policy.json``, ``DIR/policy.onnx``).

    Raises:
        ValueError: a policy this runtime cannot fly (one line naming why), a model whose input width is not the
            observation's.
    """
    directory = Path(directory)
    manifest = json.loads((directory / "policy.json").read_text())
    model = manifest.get("model", {})
    if model.get("format", "onnx") != "onnx":
        raise ValueError(f"model.format={model.get('format')!r}: the numpy flight runs ONNX models only")
    env = manifest["env"]
    settings, kinematics = observation.Settings.from_dict(env), transition.Kinematics.from_dict(env)
    policy = OnnxPolicy(directory / model.get("file", "policy.onnx"))
    if policy.size is not None and policy.size != settings.size:
        raise ValueError(f"policy.onnx takes {policy.size} observation entries but policy.json's env settings "
                         f"give {settings.size}")
    return policy, settings, kinematics
