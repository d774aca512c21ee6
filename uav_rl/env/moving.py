"""Moving obstacles as tensors: where each patrol is at time t, and the exact swept test against them.

A patrol is a circle moving at constant speed around a closed cycle of straight segments (the map's
waypoints there and back for ``pingpong``, closed for ``loop``). Within one collision chord the UAV flies a
straight segment and each obstacle a straight segment too, or two when it turns at a vertex during the
chord; in the obstacle's frame the UAV then flies straight, so "does it touch the disc" is the closed-form
segment-vs-point distance of :mod:`uav_rl.env.geometry`, exact at any speed (no tunnelling).

Shapes: ``[N, M]`` per obstacle, ``[N, M, V, 2]`` per cycle segment (V the most segments of any patrol,
shorter cycles padded with zero-length segments that start at the cycle's end). A padding slot is a
zero-radius circle far away (:data:`~uav_rl.env.maps.PAD_COORDINATE`) that never moves.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from uav_rl.env.maps import PAD_COORDINATE, MapSpec, MovingObstacle


class MovingTensors(NamedTuple):
    """The patrols of a batch of worlds; every field is a leaf of the env's ``("world", "moving")`` entry."""

    radius: torch.Tensor  # [N, M], m; 0 for a padding slot
    speed: torch.Tensor  # [N, M], m/s
    offset: torch.Tensor  # [N, M], m along the cycle at t = 0
    period: torch.Tensor  # [N, M], cycle length, m
    start: torch.Tensor  # [N, M, V, 2], each segment's first point
    direction: torch.Tensor  # [N, M, V, 2], unit direction (0 for padding)
    arc: torch.Tensor  # [N, M, V], cycle length before the segment, m (= period for padding)
    length: torch.Tensor  # [N, M, V], m
    pingpong: torch.Tensor  # [N, M] bool: the cycle is the waypoints there and back (else a closed loop)

    @property
    def count(self) -> int:
        """Slots per world, M (0: a static world)."""
        return self.radius.shape[-1]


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
    return MovingTensors(radius, speed, offset, period, start, direction, arc, length, pingpong)


def moving_specs(moving: MovingTensors, index: int) -> tuple[MovingObstacle, ...]:
    """The patrols of world ``index`` as map entries (the inverse of :func:`moving_tensors`)."""
    out = []
    for m in range(moving.count):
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


def _locate(moving: MovingTensors, s: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """For arc positions ``s [N, S, M]`` in [0, period): the segment there and the next one's start and direction.

    Returns (point at s, direction there, arc left on the segment, next segment's start, next direction),
    each ``[N, S, M(, 2)]``.
    """
    arc = moving.arc.unsqueeze(1)  # [N, 1, M, V]
    v = arc.shape[-1]
    index = ((arc <= s.unsqueeze(-1)).sum(-1) - 1).clamp(0, v - 1)  # [N, S, M]
    after = (index + 1).clamp(max=v - 1)
    period = moving.period.unsqueeze(1)
    # The segment after the last real one is the cycle's first (a padding segment has arc = period).
    has_next = (index + 1 < v) & (torch.gather(arc.expand(*s.shape, v), -1, after.unsqueeze(-1)).squeeze(-1) < period)
    after = torch.where(has_next, after, 0)

    def pick(values: torch.Tensor, at: torch.Tensor) -> torch.Tensor:  # values [N, M, V(, 2)]
        if values.dim() == 3:
            return torch.gather(values.unsqueeze(1).expand(*s.shape, v), -1, at.unsqueeze(-1)).squeeze(-1)
        wide = values.unsqueeze(1).expand(*s.shape, v, 2)
        return torch.gather(wide, -2, at[..., None, None].expand(*s.shape, 1, 2)).squeeze(-2)

    start, direction = pick(moving.start, index), pick(moving.direction, index)
    along = s - pick(moving.arc, index)
    point = start + along.unsqueeze(-1) * direction
    left = pick(moving.length, index) - along
    return point, direction, left, pick(moving.start, after), pick(moving.direction, after)


def _arc_position(moving: MovingTensors, t: torch.Tensor) -> torch.Tensor:
    """Arc position on the cycle at times ``t [N, S]``: ``[N, S, M]``."""
    travelled = moving.offset.unsqueeze(1) + moving.speed.unsqueeze(1) * t.unsqueeze(-1)
    return torch.remainder(travelled, moving.period.unsqueeze(1))


def centres_at(moving: MovingTensors, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Centres and velocities at times ``t [N, 1]``: ``[N, M, 2]`` each."""
    point, direction, *_ = _locate(moving, _arc_position(moving, t))
    return point.squeeze(1), (moving.speed.unsqueeze(-1) * direction.squeeze(1))


def swept_clearance(
    starts: torch.Tensor, ends: torch.Tensor, chord_start: torch.Tensor, duration: float, moving: MovingTensors
) -> torch.Tensor:
    """Least distance from each chord to each moving disc's surface while both move: ``[N, S, M]`` (<= 0: a hit).

    Args:
        starts, ends: the UAV's chords ``[N, S, 2]``, flown at constant velocity.
        chord_start: time at each chord's start, ``[N, S]``, s.
        duration: time per chord, s.
        moving: the patrols; each may turn at most once per chord (the env checks this at construction).
    """
    point, direction, left, next_start, next_direction = _locate(moving, _arc_position(moving, chord_start))
    speed = moving.speed.unsqueeze(1)  # [N, 1, M]
    # Time to the turn: inf when the obstacle stands still.
    turn = torch.where(speed > 0, left / speed.clamp(min=1e-30), torch.inf).clamp(max=duration)  # [N, S, M]
    a, b = starts.unsqueeze(2), ends.unsqueeze(2)  # [N, S, 1, 2]
    uav_velocity = (b - a) / duration
    # Relative position r = uav - obstacle, linear in time on each piece.
    r0 = a - point
    at_turn = a + turn.unsqueeze(-1) * uav_velocity  # the UAV when the obstacle turns
    r1 = at_turn - (point + (speed * turn).unsqueeze(-1) * direction)
    second = turn < duration
    r2 = torch.where(second.unsqueeze(-1), at_turn - next_start, r1)
    r3 = torch.where(second.unsqueeze(-1),
                     b - (next_start + (speed * (duration - turn)).unsqueeze(-1) * next_direction), r1)
    distance = torch.minimum(_origin_distance(r0, r1), _origin_distance(r2, r3))
    return distance - moving.radius.unsqueeze(1)


def _origin_distance(p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Distance from the origin to segments ``p -> q [..., 2]``: ``[...]``."""
    d = q - p
    length_sq = (d * d).sum(-1).clamp(min=1e-12)
    t = (-(p * d).sum(-1) / length_sq).clamp(0.0, 1.0)
    closest = p + t.unsqueeze(-1) * d
    return torch.linalg.vector_norm(closest, dim=-1)


def shortest_segment(moving: MovingTensors) -> torch.Tensor:
    """Each patrol's shortest cycle segment, m: ``[N, M]`` (inf for a padding slot)."""
    real = (moving.length > 0) & (moving.radius.unsqueeze(-1) > 0)
    return torch.where(real, moving.length, torch.inf).amin(-1)
