"""The replanning search's view of a sensed map (issue #33): the known world as few boxes, and whether a plan is blocked.

A search on a sensed map plans on what the UAV knows (:func:`uav_rl.env.sensing.known_world`: the known obstacles,
the marked cells, unknown cells free) and flies until a newly known cell blocks the rest of its plan, the loop of
D* Lite with the free-space assumption. Two things make that loop cheap enough to run after every decision:

- :func:`search_world`: one env's known world with only what is there. The env's batch tensors pad every env to the
  batch's most obstacles and give each column's run of marked cells its own box; hybrid A*'s swept test costs one
  check per box and chord, so the runs of equal extent in neighbouring columns are merged (a wall seen face on is
  one box, not one a column) and the padding is dropped. The union of the boxes is the marked cells', exactly.
- :func:`first_blocked`: the rest of a plan flown in one batched step through the env's own transition (one row
  per remaining decision, from the plan's own poses), so the test a plan meets is the swept test the search used.
"""

from __future__ import annotations

import numpy as np
import torch

from uav_rl.env import geometry, sensing
from uav_rl.env.sensing import KnownGrid
from uav_rl.env.step import StepParams, UAVState, transition
from uav_rl.env.world import World
from uav_rl.planners.hybrid_astar import PlanResult


def merged_runs(cells: np.ndarray) -> list[tuple[int, int, int, int]]:
    """The marked cells of one grid ``[X, Y]`` as boxes of whole cells ``(i_lo, j_lo, i_hi, j_hi)`` (inclusive): each
    column's runs along y, then runs of the same ``(j_lo, j_hi)`` in neighbouring columns as one box. The boxes cover
    the marked cells exactly and do not overlap."""
    runs: dict[tuple[int, int], list[int]] = {}  # (j_lo, j_hi) -> columns holding that run, in order
    padded = np.pad(cells, ((0, 0), (1, 1)))
    edges = np.diff(padded.astype(np.int8), axis=1)  # +1 where a run starts, -1 one past where it ends
    starts_i, starts_j = np.nonzero(edges == 1)
    ends_j = np.nonzero(edges == -1)[1]  # the same order (row-major): the end of each start's run
    for i, j_lo, j_end in zip(starts_i.tolist(), starts_j.tolist(), ends_j.tolist(), strict=True):
        runs.setdefault((j_lo, j_end - 1), []).append(i)
    boxes = []
    for (j_lo, j_hi), columns in runs.items():
        first = previous = columns[0]
        for i in columns[1:]:
            if i != previous + 1:
                boxes.append((first, j_lo, previous, j_hi))
                first = i
            previous = i
        boxes.append((first, j_lo, previous, j_hi))
    return boxes


def free_around(cells: torch.Tensor, grid: KnownGrid, position: torch.Tensor, radius: float) -> torch.Tensor:
    """``cells [X, Y]`` with those unmarked whose box, grown by ``radius`` m, holds ``position [2]``: the UAV is there,
    so whatever a coarse cell holds, it is not all obstacle; a search from inside a known box could not start."""
    nx, ny = grid.shape
    res = grid.resolution
    centre_x = grid.origin[0, 0] + (torch.arange(nx, dtype=position.dtype) + 0.5) * res
    centre_y = grid.origin[0, 1] + (torch.arange(ny, dtype=position.dtype) + 0.5) * res
    gap_x = ((position[0] - centre_x).abs() - res / 2).clamp(min=0)
    gap_y = ((position[1] - centre_y).abs() - res / 2).clamp(min=0)
    inside = torch.hypot(gap_x[:, None], gap_y[None, :]) <= radius
    return cells & ~inside


def search_world(world: World, known_obstacles: torch.Tensor, cells: torch.Tensor, grid: KnownGrid, *,
                 position: torch.Tensor, uav_radius: float) -> World:
    """One env's known world for a search, leading dim 1: its known real obstacles, then its marked cells (gaps
    closed as :func:`uav_rl.env.sensing.known_world` closes them, the cells around the UAV freed:
    :func:`free_around`) as merged boxes (:func:`merged_runs`), with the true bounds, goal and patrols.

    Args:
        world: the env's true world, leading dim 1 (only its known obstacles are kept).
        known_obstacles: ``[C + R]`` bool, the obstacles known before the flight.
        cells: ``[X, Y]`` bool, the known-occupancy grid.
        grid: the grid's lattice.
        position: ``[2]``, the UAV's position, m.
        uav_radius: the body's radius, m (the search grows every box by it).
    """
    c = world.circles.shape[1]
    circles = world.circles[0][known_obstacles[:c] & geometry.real_circles(world.circles)[0]]
    rectangles = world.rectangles[0][known_obstacles[c:] & geometry.real_rectangles(world.rectangles)[0]]
    closed = sensing.close_gaps(cells.unsqueeze(0))[0]
    closed = free_around(closed, grid, position, uav_radius)
    runs = torch.tensor(merged_runs(closed.cpu().numpy()), dtype=rectangles.dtype).reshape(-1, 4)
    origin = grid.origin[0].to(rectangles.dtype).repeat(2)
    boxes = origin + torch.cat([runs[:, :2], runs[:, 2:] + 1], dim=1) * grid.resolution
    rectangles = torch.cat([rectangles, boxes.to(rectangles.device)])
    # At least one (zero-size) slot of each kind: every geometric test masks padding by its shape.
    if not circles.shape[0]:
        circles = circles.new_zeros(1, 3)
    if not rectangles.shape[0]:
        rectangles = rectangles.new_zeros(1, 4)
    return world._replace(circles=circles.unsqueeze(0), rectangles=rectangles.unsqueeze(0))


def first_blocked(result: PlanResult, ahead: int, start_step: int, world: World, params: StepParams) -> int | None:
    """The first of a plan's decisions from ``ahead`` on whose flight meets an obstacle or a bound of ``world``
    (index into ``result.yaw_rates``), or None when the rest of the plan is clear. ``start_step``: the decision the
    plan began at (patrols move with the clock). One transition over all the remaining decisions at once."""
    rates = result.yaw_rates[ahead:]
    if not rates:
        return None
    rows = len(rates)
    position = torch.as_tensor(result.path[ahead:ahead + rows], dtype=torch.float32)
    heading = torch.tensor(result.headings[ahead:ahead + rows], dtype=torch.float32).unsqueeze(-1)
    steps = torch.arange(start_step + ahead, start_step + ahead + rows).unsqueeze(-1)
    omega = torch.tensor(rates, dtype=torch.float32).unsqueeze(-1)
    flown = transition(UAVState(position, heading, steps), world, omega, params)
    failed = (flown.collision | flown.out_of_bounds).squeeze(-1)
    if not bool(failed.any()):
        return None
    return ahead + int(failed.nonzero()[0, 0])


__all__ = ["first_blocked", "free_around", "merged_runs", "search_world"]
