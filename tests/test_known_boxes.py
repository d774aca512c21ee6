"""A sensed map's known cells as boxes (``sensing.cell_boxes``): runs merged across columns cover exactly the marked
cells, and a segment meets the merged boxes iff it meets a marked cell; the part of the grid a planner reads around
each UAV (``sensing.cells_near``) and the obstacles within its reach (``near_circles``) change no answer."""

from __future__ import annotations

import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_rl.env import geometry, sensing

GRID = sensing.KnownGrid(torch.tensor([[-30.0, 20.0]]), 10.0, (6, 5))


def boxes_of(cells: list[list[int]]) -> list[list[float]]:
    """The real boxes of one hand-drawn grid (rows of the list are columns i, entries j)."""
    boxes = sensing.cell_boxes(torch.tensor([cells], dtype=torch.bool), GRID)[0]
    return sorted(boxes[geometry.real_rectangles(boxes)].tolist())


def one_box_per_cell(cells: torch.Tensor, grid: sensing.KnownGrid) -> torch.Tensor:
    """Each marked cell of ``cells [X, Y]`` as its own box ``[K, 4]`` (the independent reference)."""
    i, j = cells.nonzero(as_tuple=True)
    (x0, y0), res = grid.origin[0], grid.resolution
    return torch.stack([x0 + i * res, y0 + j * res, x0 + (i + 1) * res, y0 + (j + 1) * res], dim=-1).float()


def test_a_wall_along_x_is_one_box_and_an_l_two() -> None:
    # Columns 1 ... 3 each hold the run j = 2: one box from x = -20 to 10. Column 5's run j = 0 ... 1 stands alone.
    wall = [[0, 0, 0, 0, 0], [0, 0, 1, 0, 0], [0, 0, 1, 0, 0], [0, 0, 1, 0, 0], [0, 0, 0, 0, 0], [1, 1, 0, 0, 0]]
    assert boxes_of(wall) == [[-20.0, 40.0, 10.0, 50.0], [20.0, 20.0, 30.0, 40.0]]
    # An L: column 0 holds j = 0 ... 3, columns 1 and 2 only j = 0: the long run, and the foot as one box.
    ell = [[1, 1, 1, 1, 0], [1, 0, 0, 0, 0], [1, 0, 0, 0, 0], [0] * 5, [0] * 5, [0] * 5]
    assert boxes_of(ell) == [[-30.0, 20.0, -20.0, 60.0], [-20.0, 20.0, 0.0, 30.0]]
    # Equal runs in columns 0 and 2, not 1: two boxes (only neighbouring columns merge); a different run between.
    apart = [[0, 1, 1, 0, 0], [0, 0, 1, 1, 0], [0, 1, 1, 0, 0], [0] * 5, [0] * 5, [0] * 5]
    assert boxes_of(apart) == [[-30.0, 30.0, -20.0, 50.0], [-20.0, 40.0, -10.0, 60.0], [-10.0, 30.0, 0.0, 50.0]]
    assert sensing.cell_boxes(torch.zeros(2, 6, 5, dtype=torch.bool), GRID).shape == (2, 0, 4)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.05, 0.95))
def test_merged_boxes_tile_the_marked_cells_exactly(seed: int, share: float) -> None:
    cells = torch.rand(3, 6, 5, generator=torch.Generator().manual_seed(seed)) < share
    boxes = sensing.cell_boxes(cells, GRID)
    for row in range(3):
        real = boxes[row][geometry.real_rectangles(boxes[row])]
        count = torch.zeros(6, 5, dtype=torch.int64)
        for x_lo, y_lo, x_hi, y_hi in real.tolist():  # paint each box's cells
            count[round((x_lo + 30) / 10):round((x_hi + 30) / 10), round((y_lo - 20) / 10):round((y_hi - 20) / 10)] += 1
        assert torch.equal(count, cells[row].long())  # every marked cell once, no other
        assert real.shape[0] <= one_box_per_cell(cells[row], GRID).shape[0]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.1, 0.9))
def test_a_segment_meets_the_merged_boxes_iff_it_meets_a_marked_cell(seed: int, share: float) -> None:
    generator = torch.Generator().manual_seed(seed)
    cells = torch.rand(1, 6, 5, generator=generator) < share
    merged = sensing.cell_boxes(cells, GRID)[0]
    single = one_box_per_cell(cells[0], GRID)
    # Ends on a 5 m lattice over the grid and around it: along grid lines, through corners, touching faces.
    ends = torch.randint(-2, 15, (400, 2, 2), generator=generator).float() * 5.0 + torch.tensor([-30.0, 20.0])
    start, end = ends[:, 0].unsqueeze(1), ends[:, 1].unsqueeze(1)
    hit_merged = geometry.segment_hits_rectangles(start, end, merged.unsqueeze(0)).any(-1)
    hit_cells = geometry.segment_hits_rectangles(start, end, single.unsqueeze(0)).any(-1)
    assert torch.equal(hit_merged, hit_cells)


def test_the_part_near_a_uav_holds_the_whole_grids_cells_and_boxes_within_reach() -> None:
    grid = sensing.KnownGrid(torch.tensor([[0.0, 0.0]]), 10.0, (40, 30))
    generator = torch.Generator().manual_seed(0)
    cells = torch.rand(4, 40, 30, generator=generator) < 0.15
    # Inside, at an edge, at a corner, and off the grid: 31 m of reach, 5 cells either side (and one more).
    position = torch.tensor([[200.0, 150.0], [3.0, 120.0], [395.0, 295.0], [-200.0, 100.0]])
    part, offset = sensing.cells_near(cells, grid, position, 31.0)
    assert part.shape == (4, 11, 11)
    closed = torch.nn.functional.pad(sensing.close_gaps(cells), (20, 20, 20, 20))  # off the grid: unmarked
    for row in range(4):
        i, j = offset[row].tolist()
        assert torch.equal(part[row], closed[row, 20 + i:31 + i, 20 + j:31 + j])
    assert offset[0].tolist() == [15, 10] and offset[2].tolist() == [34, 24]
    assert offset[3].tolist() == [-10, 5] and not part[3, :10].any()  # off the grid: the part at its edge
    # Segments within reach meet the part's boxes where they meet the whole grid's.
    whole = sensing.cell_boxes(sensing.close_gaps(cells), grid)
    near = sensing.cell_boxes(part, grid, offset=offset)
    angle = torch.rand(4, 500, 1, generator=generator) * 6.3
    length = torch.rand(4, 500, 1, generator=generator) * 30.0
    start = position.unsqueeze(1) + torch.rand(4, 500, 2, generator=generator) * 2.0 - 1.0
    end = start + length * torch.cat([angle.cos(), angle.sin()], dim=-1)
    hits = [geometry.segment_hits_rectangles(start, end, b.unsqueeze(1)).any(-1)
            for b in (whole, near)]
    assert torch.equal(hits[0], hits[1]) and bool(hits[0].any()) and not bool(hits[0].all())


def test_a_planner_reads_only_the_circles_within_its_reach() -> None:
    circles = torch.tensor([[[30.0, 0.0, 5.0], [80.0, 0.0, 5.0], [0.0, 0.0, 0.0], [0.0, 44.0, 5.0]]])
    position = torch.zeros(1, 2)
    # 25 m to the first's surface, 75 m to the second's, padding never, 39 m to the last's.
    assert sensing.near_circles(circles, position, 40.0).tolist() == [[[30.0, 0.0, 5.0], [0.0, 44.0, 5.0]]]
    assert sensing.near_circles(circles, position, 25.0).tolist() == [[[30.0, 0.0, 5.0]]]
    assert sensing.near_circles(circles, position, 10.0).shape == (1, 0, 3)
