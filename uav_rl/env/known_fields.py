"""The geodesic fields of sensed maps (``map_knowledge=sensed``): each env's field, marched from what it knows.

:class:`~uav_rl.env.known_map.KnownMap` marches an env's field at reset and again whenever a newly known cell blocks
its way, many times an episode. What a march starts from has two parts: one fixed for the episode (the grid, a random
layout's window around its start and goal; the level set of the goal circle; the cells covered by the obstacles known
before the flight) and the known cells, which only grow. :class:`KnownFields` makes the fixed part once, at the
episode's first march, and covers only the known cells at each march: the same masks, hence the same fields bit for
bit, as covering the whole known map anew (a cell is covered when some obstacle covers it, whichever are tested first).
With ``geodesic.background`` the last half of the fields a step marches at once go to a partner process on the other
core (:mod:`uav_rl.env.field_partner`), the same numbers either way.
"""

from __future__ import annotations

import math

import torch

from uav_rl.env import geometry, sensing
from uav_rl.env.config import EnvConfig
from uav_rl.env.field_partner import FieldPartner
from uav_rl.env.fields import (
    FieldGrid,
    GeodesicField,
    covered_by_cells,
    covered_cells,
    field_grid,
    field_shape,
    goal_level,
    grid_at,
    travel_times,
)
from uav_rl.env.layouts import LayoutSource
from uav_rl.env.world import World


def cells_on(cells: torch.Tensor, grid: sensing.KnownGrid, field: FieldGrid, shape: tuple[int, int]) -> torch.Tensor:
    """The known-occupancy ``cells [B, GX, GY]`` on a field's grid of ``shape`` on the same lattice (the same
    resolution, origins a whole number of cells apart): ``[B, NX, NY]``, off the known grid unmarked."""
    b, (nx, ny), (gx, gy) = cells.shape[0], shape, grid.shape
    offset = torch.round((field.origin - grid.origin) / grid.resolution).long().expand(b, 2)  # [B, 2] cells
    i = offset[:, :1, None] + torch.arange(nx, device=offset.device)[None, :, None]  # [B, NX, 1]
    j = offset[:, 1:, None] + torch.arange(ny, device=offset.device)[None, None, :]  # [B, 1, NY]
    inside = (i >= 0) & (i < gx) & (j >= 0) & (j < gy)
    rows = torch.arange(b, device=offset.device)[:, None, None]
    return cells[rows, i.clamp(0, gx - 1), j.clamp(0, gy - 1)] & inside


class KnownFields:
    """The fields of ``num_envs`` sensed episodes (``field``), and what each episode's marches share.

    Args:
        config: the env's config (``geodesic``: the field; ``uav_radius``: the body the obstacles are grown by).
        source: the layouts' source (their bounds and field windows).
        grid: the known-occupancy grid's lattice.
    """

    def __init__(self, config: EnvConfig, source: LayoutSource, grid: sensing.KnownGrid, num_envs: int,
                 device: torch.device) -> None:
        self.config, self.source, self.grid = config, source, grid
        geodesic = config.geodesic
        self.shape = field_shape(source.bounds, geodesic, side=source.field_side)
        self.on_lattice = grid.resolution == geodesic.resolution
        self.field = GeodesicField(torch.full((num_envs, *self.shape), math.inf, device=device),
                                   source.bounds[:, :2].repeat(num_envs, 1), geodesic.resolution)
        # Per env, made at its episode's first march: its grid's origin, the goal's level set, and the cells the
        # obstacles known before the flight cover (inside them, and within the inflation of them).
        self.ready = torch.zeros(num_envs, dtype=torch.bool, device=device)
        self.origin = torch.zeros(num_envs, 2, device=device)
        self.level = torch.zeros(num_envs, *self.shape, device=device)
        self.goal, self.goal_radius = torch.zeros(num_envs, 2, device=device), torch.zeros(1, 1, device=device)
        self.blocked = torch.zeros(num_envs, *self.shape, dtype=torch.bool, device=device)
        self.slow = torch.zeros_like(self.blocked)

    def forget(self, rows: torch.Tensor) -> None:
        """Envs ``rows`` start a new episode: their next march makes their fixed part anew."""
        self.ready[rows] = False

    def march(self, rows: torch.Tensor, world: World, known: torch.Tensor, cells: torch.Tensor) -> None:
        """March the fields of envs ``rows`` from their known maps (``world``, ``known``, ``cells``: their rows)."""
        fresh = (~self.ready[rows]).nonzero().squeeze(-1)  # (positions in ``rows``)
        if fresh.numel():
            part = world._replace(circles=world.circles[fresh], rectangles=world.rectangles[fresh],
                                  goal=world.goal[fresh], goal_radius=world.goal_radius[:1])
            self._prepare(rows[fresh], part, known[fresh])
        geodesic, radius = self.config.geodesic, self.config.uav_radius
        grid = grid_at(self.origin[rows], self.shape, geodesic.resolution)
        marked = sensing.close_gaps(cells)
        if self.on_lattice:  # the known cells are cells of the field's grid: covered by a dilation
            blocked, slow = covered_by_cells(cells_on(marked, self.grid, grid, self.shape), geodesic.resolution,
                                             radius, geodesic)
        else:  # another lattice: the known cells as boxes
            boxes = sensing.cell_boxes(marked, self.grid)
            circles, boxes, _ = geometry.grow(boxes.new_zeros(boxes.shape[0], 0, 3), boxes, self.source.bounds, radius)
            blocked, slow = covered_cells(grid, circles, boxes, geodesic)
        self.field.distance[rows] = self._travel_times(rows, blocked | self.blocked[rows], slow | self.slow[rows])
        self.field.origin[rows] = self.origin[rows]

    def _travel_times(self, rows: torch.Tensor, blocked: torch.Tensor, slow: torch.Tensor) -> torch.Tensor:
        """:func:`~uav_rl.env.fields.travel_times` of envs ``rows`` given their masks; with ``geodesic.background``,
        the last half marched by the :class:`~uav_rl.env.field_partner.FieldPartner` while this process marches the
        first (the same numbers either way)."""
        geodesic = self.config.geodesic
        there = rows.numel() // 2
        sent = False
        if there and geodesic.background and FieldPartner.available():
            far = rows[-there:]
            codes = blocked[-there:].to(torch.uint8) | (slow[-there:].to(torch.uint8) << 1)
            sent = FieldPartner.send(self.origin[far], self.goal[far], self.goal_radius, codes, geodesic)
        if not sent:
            return travel_times(self.level[rows], blocked, slow, geodesic)
        here = travel_times(self.level[rows[:-there]], blocked[:-there], slow[:-there], geodesic)
        done = FieldPartner.receive()
        rest = (travel_times(self.level[rows[-there:]], blocked[-there:], slow[-there:], geodesic) if done is None
                else torch.as_tensor(done, device=blocked.device))
        return torch.cat([here, rest])

    def _prepare(self, rows: torch.Tensor, world: World, known: torch.Tensor) -> None:
        """The fixed part of the episodes of envs ``rows`` (``world``, ``known``: their rows)."""
        # Only the obstacle slots some row knows a priori (none at prior 0): the others would be tested as padding.
        slots, c = known.any(0), world.circles.shape[1]
        seen = sensing.prior_world(world._replace(circles=world.circles[:, slots[:c]],
                                                  rectangles=world.rectangles[:, slots[c:]]), known[:, slots])
        bounds, geodesic, goal, goal_radius = self.source.bounds, self.config.geodesic, seen.goal, world.goal_radius[:1]
        circles, rectangles, _ = geometry.grow(seen.circles, seen.rectangles, bounds, self.config.uav_radius)
        grid = field_grid(circles, rectangles, goal, goal_radius, bounds, geodesic, window=self.source.field_window(goal))
        self.blocked[rows], self.slow[rows] = covered_cells(grid, circles, rectangles, geodesic)
        self.level[rows] = goal_level(grid, goal, goal_radius)
        self.goal[rows], self.goal_radius = goal, goal_radius
        self.origin[rows] = grid.origin.expand(rows.numel(), 2).float()
        self.ready[rows] = True

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The fields (the fixed parts are made again after a restore)."""
        return {"distance": self.field.distance.clone(), "origin": self.field.origin.clone()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.field.distance.copy_(state["distance"])
        self.field.origin.copy_(state["origin"])
        self.ready.zero_()

