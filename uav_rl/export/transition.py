"""One decision of one UAV's flight in pure numpy: ``uav_rl/env/step.py: transition`` without torch, for
:mod:`flight` (the exported runtime) and the vehicle it is copied onto.

:class:`Kinematics` (``policy.json``'s ``env``: how the UAV flies, what ends an episode), eq. (15) integrated
(``env/dynamics.py``: RK4 or the exact arc), the patrols on their cycles (``env/moving.py``), the body's grown world
(``env/geometry.py: grow``) and the swept test of a step's chords against the obstacles, the bounds, the goal and
the patrols (``env/swept.py``). Each port follows its torch original's float32 operations in the same order (see
:mod:`flight` for what differs below the last bit). Standalone: numpy and the sibling :mod:`observation` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

try:
    from uav_rl.export import observation
except ImportError:  # copied beside policy.onnx by python -m uav_rl.export
    import observation  # type: ignore[import-not-found,no-redef]

F32 = np.float32
TWO_PI = 2 * math.pi
INTEGRATORS = ("rk4", "exact")
LENGTH_FLOOR = F32(1e-12)  # geometry._segment_parameters, moving._origin_distance: a zero-length segment's |d|²
SPEED_FLOOR = F32(1e-30)  # moving.swept_clearance: the speed a standing patrol's time to its turn divides by
NEAR = 50.0  # moving.NEAR: pairs that cannot come this close during a step get a lower bound, not the exact test, m
KINEMATIC_KEYS = ("speed", "dt", "omega_max", "integrator", "collision_substeps", "max_steps", "uav_radius",
                  "map_knowledge", "disturbance")


@dataclass(frozen=True)
class Kinematics:
    """How the UAV flies and what ends an episode: ``policy.json``'s ``env`` entry (m, s, rad; EnvConfig's fields)."""

    speed: float
    dt: float
    omega_max: float
    integrator: str
    collision_substeps: int
    max_steps: int
    uav_radius: float = 0.0

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator={self.integrator!r}: the numpy flight integrates {list(INTEGRATORS)}")

    @classmethod
    def from_dict(cls, env: dict[str, Any]) -> Kinematics:
        """The kinematics of ``policy.json``'s ``env`` entry.

        Raises:
            ValueError: a key is missing (an export older than this module), or the policy flies what this runtime
                does not (a sensed map, a disturbance).
        """
        missing = [key for key in KINEMATIC_KEYS if key not in env]
        if missing:
            raise ValueError(f"policy.json env.{missing[0]}: missing (exported before the numpy flight; export the "
                             "policy again)")
        if env["map_knowledge"] != "full":
            raise ValueError(f"map_knowledge={env['map_knowledge']!r}: the numpy flight flies fully known maps only")
        for name, value in env["disturbance"].items():
            if value:
                raise ValueError(f"disturbance.{name}={value!r}: the numpy flight flies the nominal model only "
                                 "(no wind, gust, beam noise, dropout or delay)")
        return cls(float(env["speed"]), float(env["dt"]), float(env["omega_max"]), str(env["integrator"]),
                   int(env["collision_substeps"]), int(env["max_steps"]), float(env["uav_radius"]))

    @property
    def substep_times(self) -> np.ndarray:
        """Chord end times of the swept test within a step, ``[S]`` s (``StepParams.substep_times``)."""
        s = self.collision_substeps
        times: np.ndarray = np.arange(1, s + 1).astype(F32) * F32(self.dt / s)
        return times



# ---------------------------------------------------------------- kinematics of eq. (15) (env/dynamics.py)

def _cos(x: np.ndarray) -> np.ndarray:
    return np.cos(x.astype(np.float64)).astype(F32)  # correctly rounded: the nearest to torch's SLEEF


def _sin(x: np.ndarray) -> np.ndarray:
    return np.sin(x.astype(np.float64)).astype(F32)


def rk4_step(position: np.ndarray, heading: np.ndarray, omega: np.ndarray, *, speed: float,
             dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One classical Runge-Kutta step (``dynamics.rk4_step``): ``position [B, 2]``, ``heading``, ``omega [B]``."""
    v = F32(speed)

    def velocity(h: np.ndarray) -> np.ndarray:
        return np.stack([v * _cos(h), v * _sin(h)], axis=-1)

    k1 = velocity(heading)
    k2 = velocity(heading + F32(0.5 * dt) * omega)  # k3 is k2: the yaw rate is held, so is the midpoint heading
    k4 = velocity(heading + F32(dt) * omega)
    sixth, two = F32(dt / 6.0), F32(2)
    turn = sixth * (((omega + two * omega) + two * omega) + omega)
    return position + sixth * (((k1 + two * k2) + two * k2) + k4), heading + turn


def arc_points(position: np.ndarray, heading: np.ndarray, omega: np.ndarray, *, speed: float,
               times: np.ndarray) -> np.ndarray:
    """Positions on the constant-yaw-rate arc after each of ``times [S]``: ``[B, S, 2]`` (``dynamics.arc_points``:
    the chord v t sinc(omega t / 2) along the mid-arc heading, exact at omega = 0)."""
    half_turn = (F32(0.5) * omega)[:, None] * times
    x = half_turn / F32(math.pi)
    product = F32(math.pi) * x  # torch.sinc: sin(pi x) / (pi x), 1 at 0
    with np.errstate(divide="ignore", invalid="ignore"):
        sinc = np.where(x == 0, F32(1), _sin(product) / product)
    chord = (F32(speed) * times) * sinc
    mid_heading = heading[:, None] + half_turn
    points: np.ndarray = position[:, None, :] + np.stack([chord * _cos(mid_heading), chord * _sin(mid_heading)], -1)
    return points


def wrap_heading(heading: np.ndarray) -> np.ndarray:
    """Heading wrapped to [0, 2π) as ``dynamics.wrap_heading`` does (torch.remainder, then float32(2π) onto 0)."""
    two_pi = F32(TWO_PI)
    mod = np.fmod(heading, two_pi)
    mod = np.where(mod < 0, mod + two_pi, mod)
    wrapped: np.ndarray = np.where(mod >= two_pi, mod - two_pi, mod)
    return wrapped


def integrate(position: np.ndarray, heading: np.ndarray, omega: np.ndarray,
              kinematics: Kinematics) -> tuple[np.ndarray, np.ndarray]:
    """One decision with the kinematics' integrator; the heading wrapped (``dynamics.integrate``, still air)."""
    k = kinematics
    if k.integrator == "rk4":
        position, heading = rk4_step(position, heading, omega, speed=k.speed, dt=k.dt)
    else:
        position = arc_points(position, heading, omega, speed=k.speed, times=np.array([k.dt], F32))[:, 0]
        heading = heading + omega * F32(k.dt)
    return position, wrap_heading(heading)


# ---------------------------------------------------------------- patrols (env/moving.py)

class Patrols(NamedTuple):
    """A world's patrols as float32 tables (``moving.MovingTensors`` of one world): ``[M]`` per patrol, ``[M, V]``
    per cycle segment (V the most segments of any; shorter cycles padded with zero-length segments)."""

    radius: np.ndarray
    speed: np.ndarray
    offset: np.ndarray  # m along the cycle at t = 0
    period: np.ndarray  # cycle length, m
    x: np.ndarray  # each segment's first point, its unit direction, the cycle length before it and its length
    y: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    arc: np.ndarray
    length: np.ndarray

    @classmethod
    def of(cls, patrols: tuple[observation.Patrol, ...], kinematics: Kinematics) -> Patrols:
        """The tables ``moving.moving_tensors`` builds (in float64, then cast).

        Raises:
            ValueError: a patrol with fewer than 2 waypoints or a zero-length segment, or one that would turn twice
                in a collision chord (the env's ``_check_turns``).
        """
        m, v = len(patrols), max([1, *(len(p.cycle()) - 1 for p in patrols)])
        radius, speed, offset, period = (np.zeros(m, F32) for _ in range(4))
        x, y, dx, dy, length = (np.zeros((m, v), F32) for _ in range(5))
        arc = np.zeros((m, v), F32)
        for i, patrol in enumerate(patrols):
            cycle = np.asarray(patrol.cycle(), np.float64)
            delta = cycle[1:] - cycle[:-1]
            lengths = np.sqrt((delta * delta).sum(-1))
            if len(patrol.waypoints) < 2 or not (lengths > 0).all():
                raise ValueError(f"moving[{i}]: needs at least 2 waypoints and no zero-length segment")
            total, k = float(lengths.sum()), len(lengths)
            radius[i], speed[i], period[i], offset[i] = patrol.radius, patrol.speed, total, patrol.offset % total
            x[i], y[i] = cycle[-1]
            x[i, :k], y[i, :k] = cycle[:-1, 0], cycle[:-1, 1]
            dx[i, :k], dy[i, :k] = delta[:, 0] / lengths, delta[:, 1] / lengths
            arc[i] = total
            arc[i, :k] = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
            length[i, :k] = lengths
        chord = speed * F32(kinematics.dt / kinematics.collision_substeps)
        shortest = np.where(length > 0, length, np.inf).min(-1, initial=np.inf)
        for short in np.flatnonzero(chord > shortest):
            raise ValueError(f"moving[{short}]: a {shortest[short]:.1f} m segment, shorter than the {chord[short]:.1f} m "
                             "it travels per collision chord (speed x dt / collision_substeps)")
        return cls(radius, speed, offset, period, x, y, dx, dy, arc, length)

    def grown(self, radius: float) -> Patrols:
        """The patrols a body of ``radius`` m meets (``geometry.grow_radii``)."""
        return self if radius == 0 else self._replace(radius=self.radius + F32(radius))

    def _locate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """At times ``t [..., 1]``: the arc position ``[..., M]``, the segment each patrol is on, the one after it
        (the cycle's first after the last real one) and the arc along the segment (``moving._locate``)."""
        travelled = self.offset + self.speed * t
        s = travelled - np.floor(travelled / self.period) * self.period
        v = self.arc.shape[1]
        index = np.zeros(s.shape, np.int64)
        for j in range(1, v):
            index += self.arc[:, j] <= s
        slot = np.arange(len(self.radius))
        after = np.minimum(index + 1, v - 1)
        has_next = (index + 1 < v) & (self.arc[slot, after] < self.period)
        return s, index, np.where(has_next, after, 0), s - self.arc[slot, index]

    def centres_at(self, t: np.ndarray) -> np.ndarray:
        """Centres at times ``t [B]``: ``[B, M, 2]`` (``moving.centres_at``)."""
        if not len(self.radius):
            return np.zeros((len(t), 0, 2), F32)
        _, here, _, along = self._locate(t[:, None])
        slot = np.arange(len(self.radius))
        return np.stack([self.x[slot, here] + along * self.dx[slot, here],
                         self.y[slot, here] + along * self.dy[slot, here]], axis=-1)

    def velocities_at(self, t: np.ndarray) -> np.ndarray:
        """Velocities at times ``t [B]``: ``[B, M, 2]`` m/s (``moving.centres_at``'s second output)."""
        if not len(self.radius):
            return np.zeros((len(t), 0, 2), F32)
        _, here, _, _ = self._locate(t[:, None])
        slot = np.arange(len(self.radius))
        return np.stack([self.speed * self.dx[slot, here], self.speed * self.dy[slot, here]], axis=-1)

    def swept_clearance(self, starts: np.ndarray, ends: np.ndarray, chord_start: np.ndarray,
                        duration: float) -> np.ndarray:
        """Least distance from each chord ``[B, S, 2]`` to each patrol's surface while both move, ``[B, S, M]``
        (<= 0: a hit), in relative motion with at most one turn per chord (``moving.swept_clearance``)."""
        _, here, ahead, along = self._locate(chord_start[..., None])
        slot, d = np.arange(len(self.radius)), F32(duration)
        speed = self.speed
        turn = np.minimum(np.where(speed > 0, (self.length[slot, here] - along) / np.maximum(speed, SPEED_FLOOR), d), d)
        ax, ay = starts[..., 0:1], starts[..., 1:2]
        ux, uy = (ends[..., 0:1] - ax) / d, (ends[..., 1:2] - ay) / d
        hx, hy, hdx, hdy = self.x[slot, here], self.y[slot, here], self.dx[slot, here], self.dy[slot, here]
        px, py = hx + along * hdx, hy + along * hdy
        travelled = speed * turn
        tx, ty = ax + turn * ux, ay + turn * uy
        r1x, r1y = tx - (px + travelled * hdx), ty - (py + travelled * hdy)
        second = turn < d
        rest = speed * (d - turn)
        nx, ny, ndx, ndy = self.x[slot, ahead], self.y[slot, ahead], self.dx[slot, ahead], self.dy[slot, ahead]
        r2x, r2y = np.where(second, tx - nx, r1x), np.where(second, ty - ny, r1y)
        r3x = np.where(second, ends[..., 0:1] - (nx + rest * ndx), r1x)
        r3y = np.where(second, ends[..., 1:2] - (ny + rest * ndy), r1y)
        distance = np.minimum(_origin_distance(ax - px, ay - py, r1x, r1y), _origin_distance(r2x, r2y, r3x, r3y))
        clearance: np.ndarray = distance - self.radius
        return clearance

    def swept_clearance_near(self, starts: np.ndarray, ends: np.ndarray, chord_start: np.ndarray, duration: float,
                             reach: float, centres: np.ndarray) -> np.ndarray:
        """:meth:`swept_clearance` where a pair can come within ``NEAR`` m during the step, the broad phase's lower
        bound elsewhere (``moving.swept_clearance_near``: its values, computed densely)."""
        offset = starts[:, :1] - centres  # [B, M, 2]
        gap = np.sqrt(offset[..., 0] * offset[..., 0] + offset[..., 1] * offset[..., 1]) - self.radius
        bound = (gap - F32(reach)) - self.speed * F32(duration * starts.shape[1])
        exact = self.swept_clearance(starts, ends, chord_start, duration)
        return np.where((bound <= NEAR)[:, None], exact, np.maximum(bound, F32(NEAR + 1e-3))[:, None])


def _origin_distance(px: np.ndarray, py: np.ndarray, qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
    """Distance from the origin to the segments ``p -> q`` (``moving._origin_distance``)."""
    dx, dy = qx - px, qy - py
    t = np.clip(-(px * dx + py * dy) / np.maximum(dx * dx + dy * dy, LENGTH_FLOOR), F32(0), F32(1))
    cx, cy = px + t * dx, py + t * dy
    distance: np.ndarray = np.sqrt(cx * cx + cy * cy)
    return distance


# ---------------------------------------------------------------- the swept test (env/swept.py, env/geometry.py)

class Body(NamedTuple):
    """The world a body meets as a point meets the true one (``World.grown``): obstacles grown, bounds shrunk."""

    circles: np.ndarray  # [C, 3]
    rectangles: np.ndarray  # [R, 4]
    bounds: np.ndarray  # [4]
    goal: np.ndarray  # [2]
    goal_radius: np.float32
    patrols: Patrols

    @classmethod
    def of(cls, world: observation.World, patrols: Patrols, radius: float) -> Body:
        circles, rectangles, bounds = observation.grow(world.circles, world.rectangles, world.bounds, radius)
        return cls(circles, rectangles, bounds, world.goal, F32(world.goal_radius), patrols.grown(radius))


class Events(NamedTuple):
    """What a step's path met first, ``[B]`` each (``swept.Events``)."""

    success: np.ndarray
    collision: np.ndarray
    out_of_bounds: np.ndarray
    moving_separation: np.ndarray  # the body's least clearance from a patrol, m (inf without one)
    static_separation: np.ndarray | None  # from a static obstacle, m >= 0 (inf without one); with report_clearance
    goal_crossing: np.ndarray  # the share of the step flown when the goal circle was entered (1: not)


def _offsets(sx: np.ndarray, sy: np.ndarray, ex: np.ndarray, ey: np.ndarray, px: np.ndarray,
             py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Offsets from the closest point of each segment ``s -> e`` to the points ``p`` (``geometry._segment_parameters``)."""
    dx, dy = ex - sx, ey - sy
    fx, fy = px - sx, py - sy
    inverse = F32(1) / np.maximum(dx * dx + dy * dy, LENGTH_FLOOR)
    t = np.clip((fx * dx + fy * dy) * inverse, F32(0), F32(1))
    return fx - t * dx, fy - t * dy


def _box_distance(x: np.ndarray, y: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance from points to each box, 0 inside (``geometry.rectangle_signed_distance`` clamped at 0)."""
    qx = np.maximum(boxes[:, 0] - x, x - boxes[:, 2])
    qy = np.maximum(boxes[:, 1] - y, y - boxes[:, 3])
    ox, oy = np.maximum(qx, F32(0)), np.maximum(qy, F32(0))
    distance: np.ndarray = np.maximum(np.sqrt(ox * ox + oy * oy) + np.minimum(np.maximum(qx, qy), F32(0)), F32(0))
    return distance


def swept_events(position: np.ndarray, heading: np.ndarray, omega: np.ndarray, new_position: np.ndarray,
                 step_start: np.ndarray, body: Body, kinematics: Kinematics, *, moving_centres: np.ndarray | None = None,
                 report_clearance: bool = False) -> Events:
    """The swept test of one decision of B rollouts in one world (``swept.swept_events``): the arc cut into chords
    ending at the integrator's position; the first event along it decides (an obstacle or bound in the goal's chord
    wins); patrols in relative motion from ``step_start [B]`` s (``moving_centres [B, M, 2]``: where they are at
    the step's end, for the broad phase)."""
    k, times = kinematics, kinematics.substep_times
    s, chord, rows = len(times), k.dt / k.collision_substeps, np.arange(len(position))
    points = arc_points(position, heading, omega, speed=k.speed, times=times)
    ends = np.concatenate([points[:, :-1], new_position[:, None]], axis=1)
    starts = np.concatenate([position[:, None], ends[:, :-1]], axis=1)
    sx, sy, ex, ey = starts[..., 0:1], starts[..., 1:2], ends[..., 0:1], ends[..., 1:2]  # [B, S, 1]
    circles, boxes = body.circles, body.rectangles
    ox, oy = _offsets(sx, sy, ex, ey, circles[:, 0], circles[:, 1])  # [B, S, C]
    radius = circles[:, 2]
    hit = (ox * ox + oy * oy <= np.where(radius > 0, radius * radius, F32(-1))).any(-1)
    x_in, x_out = observation.axis_interval(sx, ex - sx, boxes[:, 0], boxes[:, 2])
    y_in, y_out = observation.axis_interval(sy, ey - sy, boxes[:, 1], boxes[:, 3])
    real = (boxes[:, 0] < boxes[:, 2]) & (boxes[:, 1] < boxes[:, 3])
    box_hit = (np.maximum(np.maximum(x_in, y_in), 0) <= np.minimum(np.minimum(x_out, y_out), 1)) & real  # [B, S, R]
    hit |= box_hit.any(-1)
    patrols, moving_hit, clearance = body.patrols, None, None
    if len(patrols.radius):
        chord_start = step_start[:, None] + np.concatenate([np.zeros(1, F32), times[:-1]])
        if moving_centres is None:
            moving_centres = patrols.centres_at(step_start + F32(chord * s))
        clearance = patrols.swept_clearance_near(starts, ends, chord_start, chord, k.speed * chord * s, moving_centres)
        moving_hit = (clearance <= 0).any(-1)
        hit |= moving_hit
    outside = ((ends <= body.bounds[:2]) | (ends >= body.bounds[2:])).any(-1)
    gx, gy = _offsets(sx, sy, ex, ey, body.goal[0:1], body.goal[1:2])
    goal = np.sqrt(gx * gx + gy * gy)[..., 0] <= body.goal_radius

    order = np.arange(s)
    first_hit, first_out, first_goal = (np.where(event, order, s).min(-1) for event in (hit, outside, goal))
    success = first_goal < np.minimum(first_hit, first_out)
    collision = ~success & (first_hit < s) & (first_hit <= first_out)
    out_of_bounds = ~success & ~collision & (first_out < s)
    flown = order <= np.minimum(np.minimum(first_hit, first_out), first_goal)[:, None]  # up to the chord that ended it
    static_separation = None
    if report_clearance:
        to_circles = np.sqrt(ox * ox + oy * oy) - np.where(radius > 0, radius, -np.inf).astype(F32)
        x0, y0, x1, y1 = boxes.T
        cx, cy = np.stack([x0, x1, x1, x0], -1), np.stack([y0, y0, y1, y1], -1)  # [R, 4]
        kx, ky = _offsets(sx[..., None], sy[..., None], ex[..., None], ey[..., None], cx, cy)  # [B, S, R, 4]
        to_ends = np.minimum(_box_distance(sx, sy, boxes), _box_distance(ex, ey, boxes))
        to_corners = np.sqrt(kx * kx + ky * ky).min(-1, initial=np.inf)
        to_boxes = np.where(box_hit, F32(0), np.where(real, np.minimum(to_ends, to_corners), F32(np.inf)))
        static = np.minimum(to_circles.min(-1, initial=np.inf), to_boxes.min(-1, initial=np.inf))  # [B, S]
        # Clamped at 0 (touched or hit), as the env reports it.
        static_separation = np.maximum(np.where(flown, static, F32(np.inf)).min(-1), F32(0))
    entered = np.minimum(first_goal, s - 1)
    entry = _circle_entry(starts[rows, entered], ends[rows, entered], body.goal, body.goal_radius)
    goal_crossing = np.where(success, (entered.astype(F32) + entry) / F32(s), F32(1))
    if moving_hit is None or clearance is None:
        separation = np.full(len(position), np.inf, F32)
    else:
        separation = np.where(flown[..., None], clearance, F32(np.inf)).min(-1).min(-1)
    return Events(success, collision, out_of_bounds, separation, static_separation, goal_crossing)


def _circle_entry(start: np.ndarray, end: np.ndarray, centre: np.ndarray, radius: np.float32) -> np.ndarray:
    """Where along each segment ``[B, 2]`` it first enters the closed disc: t in [0, 1], 0 from inside, 1 for a miss
    (``geometry.segment_circle_entry``)."""
    d, f = end - start, start - centre
    a = np.maximum(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1], LENGTH_FLOOR)
    b = f[:, 0] * d[:, 0] + f[:, 1] * d[:, 1]
    c = (f[:, 0] * f[:, 0] + f[:, 1] * f[:, 1]) - radius * radius
    root = (-b - np.sqrt(np.maximum(b * b - a * c, F32(0)))) / a
    entry: np.ndarray = np.where(c <= 0, F32(0), np.clip(root, F32(0), F32(1)))
    return entry
