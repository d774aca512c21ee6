"""Whether each generated layout of a batch can be flown: a flood fill over free grid cells (torch, batched).

Unlike the exact check of a loaded map (:mod:`uav_rl.env.maps.reachability`) it also asks for room to fly: a gap
must hold a free cell.
"""

from __future__ import annotations

import math

import torch

from uav_rl.env import geometry
from uav_rl.env.config import RandomMapConfig
from uav_rl.env.maps.limits import FLOOD_FILL_MAX_CELLS
from uav_rl.env.maps.spec import MapError
from uav_rl.env.maps.tensors import RandomLayouts

_SUM_ELEMENTS = 1 << 24
"""Elements of the [B, K, X, Y] distance sums of :func:`_free_cells` computed at once (64 MB of float32)."""

def _free_cells(xs: torch.Tensor, ys: torch.Tensor, layout: RandomLayouts, clearance: float,
                bounds: tuple[tuple[float, float], tuple[float, float]]) -> torch.Tensor:
    """Grid cells (centres ``xs [B, X]`` x ``ys [B, Y]``) inside the bounds whose centre lies more than
    ``clearance`` from every obstacle surface: ``[B, X, Y]`` bool.

    The same test as ``geometry.obstacle_distance(centre) > clearance``, done per axis: a circle's squared
    distance and a box's squared outside distance are sums of an x part and a y part, so the ``[B, K, X, Y]``
    work is one add and one compare (no square root), ~4x cheaper than the distances themselves.
    """
    (x_lo, x_hi), (y_lo, y_hi) = bounds
    gx, gy = xs[:, None, :], ys[:, None, :]  # [B, 1, X], [B, 1, Y]
    circles, rectangles = layout.circles, layout.rectangles
    dx2 = (gx - circles[..., 0:1]) ** 2  # [B, C, X]
    dy2 = (gy - circles[..., 1:2]) ** 2
    # Padding covers nothing: a squared reach of -1, and an infinite outside distance for a padding box.
    radius = circles[..., 2:3]
    reach2 = torch.where(radius > 0, (radius + clearance) ** 2, -1.0)[..., None]  # [B, C, 1, 1]
    real_box = geometry.real_rectangles(rectangles).unsqueeze(-1)  # [B, R, 1]
    ox = torch.maximum(rectangles[..., 0:1] - gx, gx - rectangles[..., 2:3]).clamp(min=0)  # [B, R, X]
    ox = torch.where(real_box, ox, torch.inf)
    oy = torch.maximum(rectangles[..., 1:2] - gy, gy - rectangles[..., 3:4]).clamp(min=0)
    near = torch.zeros(xs.shape[0], xs.shape[1], ys.shape[1], dtype=torch.bool, device=xs.device)
    # The [B, K, X, Y] sums, a few obstacle slots at a time: memory stays near the [B, X, Y] grid however many
    # slots there are (the same cells either way).
    step = max(1, _SUM_ELEMENTS // max(near.numel(), 1))
    for k in range(0, circles.shape[1], step):
        near |= (dx2[:, k:k + step, :, None] + dy2[:, k:k + step, None, :] <= reach2[:, k:k + step]).any(1)
    for k in range(0, rectangles.shape[1], step):
        near |= (ox[:, k:k + step, :, None] ** 2 + oy[:, k:k + step, None, :] ** 2 <= clearance**2).any(1)
    inside = ((xs > x_lo) & (xs < x_hi))[:, :, None] & ((ys > y_lo) & (ys < y_hi))[:, None, :]
    return inside & ~near


def reachable_on_grid(
    layout: RandomLayouts,
    config: RandomMapConfig,
    start: tuple[float, float],
    bounds: tuple[tuple[float, float], tuple[float, float]],
    *,
    uav_radius: float = 0.0,
) -> torch.Tensor:
    """Flood fill from the start cell over free grid cells until the goal cell is reached; [B] bool.

    With ``uav_radius`` m, among the obstacles and bounds a body of that radius meets
    (:func:`~uav_rl.env.geometry.grow`).

    A cell (``config.grid_cell`` m) is free when it holds no obstacle at all, so every fill is a way a point
    UAV can fly; narrow gaps and a start or goal near an obstacle read as shut. The grid of each map covers
    its start, goal and obstacles grown by two free cells (clipped to the bounds): any way around lies inside
    that window, so the answer equals a fill over the whole bounds at a fraction of the cells.
    """
    device, cell, num = layout.goal.device, config.grid_cell, layout.goal.shape[0]
    if uav_radius:
        (x_lo, x_hi), (y_lo, y_hi) = bounds
        box = torch.tensor([x_lo, y_lo, x_hi, y_hi], dtype=layout.circles.dtype, device=device)
        circles, rectangles, box = geometry.grow(layout.circles, layout.rectangles, box, uav_radius)
        layout = layout._replace(circles=circles, rectangles=rectangles)
        bounds = ((float(box[0]), float(box[2])), (float(box[1]), float(box[3])))
    (x_lo, x_hi), (y_lo, y_hi) = bounds
    bound_lo = torch.tensor([x_lo, y_lo], device=device)
    bound_hi = torch.tensor([x_hi, y_hi], device=device)
    start_t = torch.tensor(start, dtype=torch.float32, device=device).expand(num, 2)
    real_circle = geometry.real_circles(layout.circles).unsqueeze(-1).expand(-1, -1, 2)
    centre, radius = layout.circles[..., :2], layout.circles[..., 2:]
    real_rectangle = geometry.real_rectangles(layout.rectangles).unsqueeze(-1).expand(-1, -1, 2)
    anchor = start_t.unsqueeze(1)  # padding slots fall back to the start: no effect on the extent
    lows = torch.cat([torch.where(real_circle, centre - radius, anchor),
                      torch.where(real_rectangle, layout.rectangles[..., :2], anchor),
                      anchor, layout.goal.unsqueeze(1)], dim=1)
    highs = torch.cat([torch.where(real_circle, centre + radius, anchor),
                       torch.where(real_rectangle, layout.rectangles[..., 2:], anchor),
                       anchor, layout.goal.unsqueeze(1)], dim=1)
    low = torch.maximum(lows.amin(1) - 2 * cell, bound_lo)  # [B, 2]
    high = torch.minimum(highs.amax(1) + 2 * cell, bound_hi)
    nx, ny = (int(v) for v in torch.ceil((high - low).amax(0) / cell).tolist())
    if nx * ny > FLOOD_FILL_MAX_CELLS:
        raise MapError(f"random.grid_cell={cell!r}: the reachability grid of a random layout would have {nx} x {ny} = "
                       f"{nx * ny:.3g} cells, more than {FLOOD_FILL_MAX_CELLS} (env.maps.limits.FLOOD_FILL_MAX_CELLS); "
                       "raise random.grid_cell")
    xs = low[:, :1] + cell * (torch.arange(nx, device=device) + 0.5)  # [B, nx]
    ys = low[:, 1:] + cell * (torch.arange(ny, device=device) + 0.5)  # [B, ny]
    free = _free_cells(xs, ys, layout, cell * math.sqrt(0.5), bounds)

    def cell_index(p: torch.Tensor) -> torch.Tensor:
        index = ((p - low) / cell).long()
        return index[:, 0].clamp(0, nx - 1) * ny + index[:, 1].clamp(0, ny - 1)

    reached = torch.zeros(num, nx * ny, dtype=torch.bool, device=device)
    reached[torch.arange(num, device=device), cell_index(start_t)] = True
    reached = reached.reshape(num, nx, ny) & free
    goal_cells = cell_index(layout.goal)[:, None]
    # Each dilation (a 3x3 box, done separably as shifted ORs: far cheaper than max_pool2d on CPU) grows the
    # reached set by one cell; the longest free path is bounded by the cell count.
    for step in range(nx * ny):
        grown = reached.clone()
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        wide = grown.clone()
        grown[:, :, 1:] |= wide[:, :, :-1]
        grown[:, :, :-1] |= wide[:, :, 1:]
        grown &= free
        if step % 8 == 0:
            at_goal = grown.reshape(num, -1).gather(1, goal_cells).squeeze(1)
            if bool(at_goal.all()) or torch.equal(grown, reached):
                return at_goal
        if torch.equal(grown, reached):
            break
        reached = grown
    return reached.reshape(num, -1).gather(1, goal_cells).squeeze(1)
