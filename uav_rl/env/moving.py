"""Moving obstacles as tensors: where each patrol is at time t, and the exact swept test against them.

A patrol is a circle moving at constant speed around a closed cycle of straight segments (the map's
waypoints there and back for ``pingpong``, closed for ``loop``). Within one collision chord the UAV flies a
straight segment and each obstacle a straight segment too, or two when it turns at a vertex during the
chord; in the obstacle's frame the UAV then flies straight, so "does it touch the disc" is the closed-form
segment-vs-point distance of :mod:`uav_rl.env.geometry`, exact at any speed (no tunnelling).

Shapes: ``[N, M]`` per obstacle, ``[N, M, V, 2]`` per cycle segment (V the most segments of any patrol,
shorter cycles padded with zero-length segments that start at the cycle's end). A padding slot is a
zero-radius circle (parked at :data:`~uav_rl.env.maps.PAD_COORDINATE`) that never moves; its radius, not its
place, marks it: it is never hit and its clearance is inf, wherever a real UAV flies.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from uav_rl.env.maps import PAD_COORDINATE, MapSpec, MovingObstacle

SEGMENT_FIELDS = ("x", "y", "dx", "dy", "arc", "length")
"""The last dim of ``MovingTensors.segments``: first point, unit direction (0 for padding), cycle length
before the segment (= period for padding) and length, m."""


class MovingTensors(NamedTuple):
    """The patrols of a batch of worlds; every field is a leaf of the env's ``("world", "moving")`` entry."""

    radius: torch.Tensor  # [N, M], m; 0 for a padding slot
    speed: torch.Tensor  # [N, M], m/s
    offset: torch.Tensor  # [N, M], m along the cycle at t = 0
    period: torch.Tensor  # [N, M], cycle length, m
    segments: torch.Tensor  # [N, M, V, 6]: SEGMENT_FIELDS of each cycle segment (one table: one lookup)
    pingpong: torch.Tensor  # [N, M] bool: the cycle is the waypoints there and back (else a closed loop)

    @property
    def slots(self) -> int:
        """Slots per world, M (0: a static world)."""
        return self.radius.shape[-1]

    @property
    def start(self) -> torch.Tensor:
        """``[N, M, V, 2]``: each segment's first point."""
        return self.segments[..., 0:2]

    @property
    def arc(self) -> torch.Tensor:
        """``[N, M, V]``: cycle length before each segment, m."""
        return self.segments[..., 4]

    @property
    def length(self) -> torch.Tensor:
        """``[N, M, V]``: segment lengths, m."""
        return self.segments[..., 5]


def moving_tensors(specs: list[MapSpec], *, slots: int | None = None, segments: int | None = None) -> MovingTensors:
    """Stack the patrols of ``specs`` into padded :class:`MovingTensors` (M = ``slots`` or the most of any map)."""
    num_m = max(slots or 0, *(len(s.moving) for s in specs)) if specs else (slots or 0)
    num_v = max(segments or 1, 1, *(len(m.segments()) for s in specs for m in s.moving))
    b = len(specs)
    radius, speed, offset = torch.zeros(b, num_m), torch.zeros(b, num_m), torch.zeros(b, num_m)
    period = torch.ones(b, num_m)
    start = torch.full((b, num_m, num_v, 2), PAD_COORDINATE)
    direction = torch.zeros(b, num_m, num_v, 2)
    arc = torch.ones(b, num_m, num_v)
    length = torch.zeros(b, num_m, num_v)
    pingpong = torch.ones(b, num_m, dtype=torch.bool)
    arc[..., 0] = 0.0
    for i, spec in enumerate(specs):
        for m, obstacle in enumerate(spec.moving):
            pieces = obstacle.segments()
            a = torch.tensor([p for p, _ in pieces], dtype=torch.float64)
            delta = torch.tensor([q for _, q in pieces], dtype=torch.float64) - a
            lengths = torch.linalg.vector_norm(delta, dim=-1)
            total = float(lengths.sum())
            k = len(pieces)
            radius[i, m], speed[i, m], period[i, m] = obstacle.radius, obstacle.speed, total
            offset[i, m] = obstacle.offset % total
            start[i, m, :k] = a.float()
            start[i, m, k:] = torch.tensor(obstacle.cycle()[-1])
            direction[i, m, :k] = (delta / lengths[:, None]).float()
            arc[i, m] = total
            arc[i, m, :k] = torch.cat([torch.zeros(1, dtype=torch.float64), lengths.cumsum(0)[:-1]]).float()
            length[i, m, :k] = lengths.float()
            pingpong[i, m] = obstacle.mode == "pingpong"
    table = torch.cat([start, direction, arc.unsqueeze(-1), length.unsqueeze(-1)], dim=-1)
    return MovingTensors(radius, speed, offset, period, table, pingpong)


def moving_specs(moving: MovingTensors, index: int) -> tuple[MovingObstacle, ...]:
    """The patrols of world ``index`` as map entries (the inverse of :func:`moving_tensors`)."""
    out = []
    for m in range(moving.slots):
        radius = float(moving.radius[index, m])
        if radius <= 0:
            continue
        segments = int((moving.length[index, m] > 0).sum())
        pingpong = bool(moving.pingpong[index, m])
        count = segments // 2 + 1 if pingpong else segments
        points = tuple((float(x), float(y)) for x, y in moving.start[index, m, :count].tolist())
        out.append(MovingObstacle(radius=radius, speed=float(moving.speed[index, m]), waypoints=points,
                                  offset=float(moving.offset[index, m]), mode="pingpong" if pingpong else "loop"))
    return tuple(out)


class _Segments(NamedTuple):
    """Per (world, chord, patrol): a cycle segment's first point, unit direction, start arc and length."""

    x: torch.Tensor
    y: torch.Tensor
    dx: torch.Tensor
    dy: torch.Tensor
    arc: torch.Tensor
    length: torch.Tensor


def _locate(moving: MovingTensors, s: torch.Tensor) -> tuple[_Segments, _Segments]:
    """The segment each patrol is on at arc positions ``s [N, S, M]`` (in [0, period]) and the one after it.

    Fields are ``[N, S, M]``. Written in x/y components with one ``index_select`` per table: reductions over a
    trailing dim of 2 and advanced indexing are slow on CPU.
    """
    n, m, v = moving.arc.shape
    arc = moving.arc.unsqueeze(1)  # [N, 1, M, V]
    index = torch.zeros_like(s, dtype=torch.int64)
    for j in range(1, v):  # V is small (a patrol's segment count): a count of passed segment starts
        index += arc[..., j] <= s
    base = (torch.arange(n, device=s.device).view(n, 1, 1) * m + torch.arange(m, device=s.device)) * v
    table = moving.segments.reshape(n * m * v, 6)
    # The segment after the last real one is the cycle's first (a padding segment has arc = period).
    after = (index + 1).clamp(max=v - 1)
    after_arc = moving.arc.reshape(-1).index_select(0, (base + after).reshape(-1)).view_as(s)
    has_next = (index + 1 < v) & (after_arc < moving.period.unsqueeze(1))
    rows = (base + index, torch.where(has_next, base + after, base))
    out = []
    for row in rows:
        picked = table.index_select(0, row.reshape(-1)).view(*s.shape, 6).unbind(-1)
        out.append(_Segments(*picked))
    return out[0], out[1]


def _arc_position(moving: MovingTensors, t: torch.Tensor) -> torch.Tensor:
    """Arc position on the cycle at times ``t [N, S]``: ``[N, S, M]``."""
    travelled = moving.offset.unsqueeze(1) + moving.speed.unsqueeze(1) * t.unsqueeze(-1)
    period = moving.period.unsqueeze(1)
    return travelled - torch.floor(travelled / period) * period  # torch.remainder is ~20x slower on CPU


def centres_at(moving: MovingTensors, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Centres and velocities at times ``t [N, 1]``: ``[N, M, 2]`` each."""
    s = _arc_position(moving, t)
    here, _ = _locate(moving, s)
    along = s - here.arc
    centre = torch.stack([here.x + along * here.dx, here.y + along * here.dy], dim=-1)
    speed = moving.speed.unsqueeze(1)
    velocity = torch.stack([speed * here.dx, speed * here.dy], dim=-1)
    return centre.squeeze(1), velocity.squeeze(1)


def swept_clearance(
    starts: torch.Tensor, ends: torch.Tensor, chord_start: torch.Tensor, duration: float, moving: MovingTensors
) -> torch.Tensor:
    """Least distance from each chord to each moving disc's surface while both move: ``[N, S, M]`` (<= 0: a hit;
    inf for a padding slot).

    Args:
        starts, ends: the UAV's chords ``[N, S, 2]``, flown at constant velocity.
        chord_start: time at each chord's start, ``[N, S]``, s.
        duration: time per chord, s.
        moving: the patrols; each may turn at most once per chord (the env checks this at construction).
    """
    s = _arc_position(moving, chord_start)
    here, ahead = _locate(moving, s)
    along = s - here.arc
    speed = moving.speed.unsqueeze(1)  # [N, 1, M]
    # Time to the turn, capped at the chord's end (and so inf -> duration for a patrol standing still).
    turn = torch.where(speed > 0, (here.length - along) / speed.clamp(min=1e-30), duration).clamp(max=duration)
    ax, ay = starts[..., 0:1], starts[..., 1:2]  # [N, S, 1]
    ux, uy = (ends[..., 0:1] - ax) / duration, (ends[..., 1:2] - ay) / duration  # the UAV's velocity
    # Relative position r = uav - obstacle, linear in time on each piece: r0 -> r1 before the turn, r2 -> r3 after.
    px, py = here.x + along * here.dx, here.y + along * here.dy
    r0x, r0y = ax - px, ay - py
    travelled = speed * turn
    tx, ty = ax + turn * ux, ay + turn * uy  # the UAV at the turn
    r1x, r1y = tx - (px + travelled * here.dx), ty - (py + travelled * here.dy)
    second = turn < duration
    rest = speed * (duration - turn)
    r2x, r2y = torch.where(second, tx - ahead.x, r1x), torch.where(second, ty - ahead.y, r1y)
    r3x = torch.where(second, ends[..., 0:1] - (ahead.x + rest * ahead.dx), r1x)
    r3y = torch.where(second, ends[..., 1:2] - (ahead.y + rest * ahead.dy), r1y)
    distance = torch.minimum(_origin_distance(r0x, r0y, r1x, r1y), _origin_distance(r2x, r2y, r3x, r3y))
    radius = moving.radius.unsqueeze(1)
    return distance - torch.where(radius > 0, radius, -torch.inf)  # padding: inf, masked on the [N, 1, M] radii


NEAR = 50.0
"""Broad phase of :func:`swept_clearance_near`: pairs whose clearance cannot drop below this during the step
skip the exact test, m."""


def swept_clearance_near(
    starts: torch.Tensor, ends: torch.Tensor, chord_start: torch.Tensor, duration: float, moving: MovingTensors,
    reach: float, centres: torch.Tensor,
) -> torch.Tensor:
    """:func:`swept_clearance`, exact where it is below ``NEAR`` and a lower bound (> ``NEAR``) elsewhere.

    A broad phase bounds each (env, patrol) pair's clearance over the step from the distance between the
    UAV's start and the patrol's centre at the step's end (``centres [N, M, 2]``), less how far both can fly
    (``reach`` m for the UAV); only the pairs that can come within ``NEAR`` get the exact test, on a compacted
    batch (a host sync: eager mode only; under ``torch.compile`` use the dense one).
    """
    n, s_count, m = chord_start.shape[0], chord_start.shape[1], moving.slots
    gap = torch.linalg.vector_norm(starts[:, :1] - centres, dim=-1) - moving.radius  # [N, M]
    gap = torch.where(moving.radius > 0, gap, torch.inf)  # a padding slot is never near
    bound = gap - reach - moving.speed * (duration * s_count)
    near = (bound <= NEAR).nonzero()
    out = bound.clamp(min=NEAR + 1e-3).unsqueeze(1).expand(n, s_count, m).clone()
    if len(near):
        env, slot = near[:, 0], near[:, 1]
        world = env if moving.radius.shape[0] == n else torch.zeros_like(env)  # one world shared by all
        pairs = MovingTensors(*(t[world, slot].unsqueeze(1) for t in moving))
        exact = swept_clearance(starts[env], ends[env], chord_start[env], duration, pairs)  # [K, S, 1]
        out[env, :, slot] = exact.squeeze(-1)
    result: torch.Tensor = out
    return result


def _origin_distance(px: torch.Tensor, py: torch.Tensor, qx: torch.Tensor, qy: torch.Tensor) -> torch.Tensor:
    """Distance from the origin to the segments ``p -> q`` (coordinates as separate tensors)."""
    dx, dy = qx - px, qy - py
    t = (-(px * dx + py * dy) / (dx * dx + dy * dy).clamp(min=1e-12)).clamp(0.0, 1.0)
    cx, cy = px + t * dx, py + t * dy
    return torch.sqrt(cx * cx + cy * cy)


def shortest_segment(moving: MovingTensors) -> torch.Tensor:
    """Each patrol's shortest cycle segment, m: ``[N, M]`` (inf for a padding slot)."""
    real = (moving.length > 0) & (moving.radius.unsqueeze(-1) > 0)
    return torch.where(real, moving.length, torch.inf).amin(-1)
