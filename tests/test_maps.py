"""Map loading and validation, and the random map generator (clearance, reachability, per-env resampling)."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest
import torch
import yaml

from uav_rl.env import BUILTIN_MAPS, MAP_NAMES, MapError, MapSpec, RandomMapConfig, UAVEnv, load_map
from uav_rl.env.generator import random_layouts
from uav_rl.env.maps import (
    RandomLayouts,
    goal_reachable,
    map_from_dict,
    obstacle_tensors,
    reachable_on_grid,
)

# ------------------------------------------------------------------ built-in maps and loading


def test_builtin_names():
    assert set(MAP_NAMES) == {"simple", "mixed", "dense", "mixed_moving", "dense_moving", "random"}
    assert load_map("random") == "random"


@pytest.mark.parametrize("name", sorted(BUILTIN_MAPS))
def test_builtin_maps_follow_table_1(name):
    spec = load_map(name)
    assert isinstance(spec, MapSpec)
    assert spec.name == name
    assert spec.start == (0.0, 0.0)
    assert spec.goal_radius == 12.0
    assert spec.bounds == ((-300.0, 800.0), (-300.0, 800.0))
    assert math.dist(spec.start, spec.goal) == pytest.approx(353.553, abs=1e-3)  # 250 * sqrt(2)
    assert spec.circles or spec.rectangles


def test_yaml_round_trip(tmp_path):
    original = load_map("mixed")
    path = tmp_path / "my_map.yaml"
    path.write_text(yaml.safe_dump(original.to_dict()))
    loaded = load_map(path)
    assert loaded.to_dict() == original.to_dict()
    assert loaded.name == "my_map"
    assert load_map(str(path)).to_dict() == original.to_dict()  # a str path too


def test_dict_map_with_defaults():
    spec = load_map({"goal": [100, 50], "circles": [[40, 20, 5]]})
    assert spec.start == (0.0, 0.0)
    assert spec.goal == (100.0, 50.0)
    assert spec.goal_radius == 12.0
    assert spec.circles == ((40.0, 20.0, 5.0),)
    assert spec.rectangles == ()


def test_a_mapspec_passes_through_validation():
    spec = MapSpec(goal=(10.0, 10.0))
    assert load_map(spec) is spec
    with pytest.raises(MapError, match=r"map\.goal=\[900\.0, 0\.0\]"):
        load_map(MapSpec(goal=(900.0, 0.0)))


@pytest.mark.parametrize(
    ("overrides", "pattern"),
    [
        ({"start": [60, 110], "circles": [[60, 110, 28]]}, r"map\.start=\[60\.0, 110\.0\]: lies inside an obstacle"),
        ({"rectangles": [[-5, -5, 5, 5]]}, r"map\.start=\[0\.0, 0\.0\]: lies inside an obstacle"),
        ({"circles": [[5, 0, 5]]}, r"map\.start=\[0\.0, 0\.0\]: lies on an obstacle's edge, where the UAV"),
        ({"goal": [250, 250], "rectangles": [[250, 240, 260, 250]]}, r"map\.goal=\[250\.0, 250\.0\]: lies on an"),
        ({"goal": [250, 250], "circles": [[250, 255, 10]]}, r"map\.goal=\[250\.0, 250\.0\]: lies inside an obstacle"),
        ({"goal": [900, 0]}, r"map\.goal=\[900\.0, 0\.0\]: must lie strictly inside bounds"),
        ({"start": [-300, 0]}, r"map\.start=\[-300\.0, 0\.0\]: must lie strictly inside bounds"),
        ({"circles": [[100, 100, 0]]}, r"map\.circles\[0\]=\[100\.0, 100\.0, 0\.0\]: radius must be > 0"),
        ({"circles": [[5, 5, 1], [100, 100, -3]]}, r"map\.circles\[1\]=\[100\.0, 100\.0, -3\.0\]: radius must be > 0"),
        ({"goal_radius": 0}, r"map\.goal_radius=0\.0: must be > 0"),
        ({"bounds": [[10, -10], [-300, 800]]}, r"map\.bounds=\[\[10\.0, -10\.0\], \[-300\.0, 800\.0\]\]: each range"),
        ({"bounds": [[-300, 800], [5, 5]]}, r"map\.bounds=\[\[-300\.0, 800\.0\], \[5\.0, 5\.0\]\]: each range"),
        ({"rectangles": [[30, 30, 20, 40]]}, r"map\.rectangles\[0\]=\[30\.0, 30\.0, 20\.0, 40\.0\]: need x_min < x_max"),
        ({"obstacles": []}, r"unknown key\(s\) \['obstacles'\]"),
        ({"circles": [[1, 2]]}, r"map\.circles\[0\]=\[1, 2\]: must be a list of 3 numbers"),
        ({"goal": [1, float("nan")]}, r"map\.goal=nan: must be a finite number"),
        ({"goal_radius": "12"}, r"map\.goal_radius='12': must be a finite number"),
        ({"goal": [100, True]}, r"map\.goal=True: must be a finite number"),
    ],
)
def test_invalid_dict_maps_name_field_and_value(overrides, pattern):
    with pytest.raises(MapError, match=pattern):
        load_map(overrides)


def test_map_errors_are_value_errors_and_reach_the_env():
    assert issubclass(MapError, ValueError)
    with pytest.raises(MapError, match=r"map\.goal_radius=-1\.0"):
        UAVEnv({"goal_radius": -1}, num_envs=1)


def test_broken_yaml_names_the_file(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("start: [0, 0\ngoal: [1, 2]\n")
    with pytest.raises(MapError, match=r"map='.*broken\.yaml': broken YAML"):
        load_map(path)


def test_yaml_holding_a_list_is_rejected(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(MapError, match=r"list\.yaml'.*must hold a mapping.*got list"):
        load_map(path)


def test_yaml_with_an_invalid_layout_names_the_field(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"goal": [250, 250], "circles": [[250, 250, 30]]}))
    with pytest.raises(MapError, match=r"map\.goal=\[250\.0, 250\.0\]: lies inside an obstacle"):
        load_map(path)


def test_missing_file(tmp_path):
    missing = tmp_path / "nowhere.yaml"
    with pytest.raises(MapError, match=r"map='.*nowhere\.yaml': file not found"):
        load_map(missing)


def test_unknown_name_lists_the_builtins():
    with pytest.raises(MapError, match=r"map='mixd': not a built-in map \['simple', 'mixed', 'dense', 'mixed_moving', 'dense_moving', 'random'\]"):
        load_map("mixd")


def test_obstacle_tensors_pad_with_far_zero_size_obstacles():
    circles, rectangles = obstacle_tensors([load_map("simple"), load_map("mixed")])
    assert circles.shape == (2, 5, 3) and rectangles.shape == (2, 4, 4)
    # mixed has 3 circles: slots 3 and 4 are padding; simple has no rectangles: all 4 slots are padding.
    torch.testing.assert_close(circles[1, 3:], torch.tensor([[1e6, 1e6, 0.0]] * 2))
    torch.testing.assert_close(rectangles[0], torch.full((4, 4), 1e6))
    torch.testing.assert_close(circles[1, :3], torch.tensor(load_map("mixed").circles, dtype=torch.float32))


# ------------------------------------------------------------------ random maps

CONFIG = RandomMapConfig()
CELL = 5.0
# A 10 m cell of the generator's grid is free as a whole; its 5 m quarters then have centres at least 2.5 m
# from any obstacle, so whatever the generator accepted has a path of such centres.
MIN_CLEARANCE = 2.4


def _signed_distance_numpy(points: np.ndarray, circles: np.ndarray, rectangles: np.ndarray) -> np.ndarray:
    """Independent float64 re-implementation of the obstacle signed distance, ``[P]``."""
    distance = np.full(len(points), np.inf)
    for x, y, r in circles:
        if r > 0:
            distance = np.minimum(distance, np.hypot(points[:, 0] - x, points[:, 1] - y) - r)
    for x0, y0, x1, y1 in rectangles:
        if x0 < 0.5e6:
            dx = np.maximum(np.maximum(x0 - points[:, 0], points[:, 0] - x1), 0.0)
            dy = np.maximum(np.maximum(y0 - points[:, 1], points[:, 1] - y1), 0.0)
            inside = np.minimum(np.maximum(np.maximum(x0 - points[:, 0], points[:, 0] - x1),
                                           np.maximum(y0 - points[:, 1], points[:, 1] - y1)), 0.0)
            distance = np.minimum(distance, np.hypot(dx, dy) + inside)
    return distance


def _reachable_by_bfs(start, goal, circles: np.ndarray, rectangles: np.ndarray) -> bool:
    """Breadth-first search on a 5 m grid (8-neighbour) over cells whose centre is 2.4 m clear of obstacles.

    The grid covers the obstacles, start and goal grown by 40 m: beyond the obstacles everything is free,
    so a path leaving that box can always be rerouted along its free rim.
    """
    real_c = circles[circles[:, 2] > 0]
    real_r = rectangles[rectangles[:, 0] < 0.5e6]
    corners = [np.array(start), np.array(goal)]
    corners += [c[:2] - c[2] for c in real_c] + [c[:2] + c[2] for c in real_c]
    corners += [r[:2] for r in real_r] + [r[2:] for r in real_r]
    low, high = np.min(corners, axis=0) - 40.0, np.max(corners, axis=0) + 40.0
    xs, ys = np.arange(low[0], high[0], CELL), np.arange(low[1], high[1], CELL)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    free = (_signed_distance_numpy(grid, real_c, real_r) > MIN_CLEARANCE).reshape(len(xs), len(ys))

    def cell(point):
        return round((point[0] - low[0]) / CELL), round((point[1] - low[1]) / CELL)

    source, target = cell(start), cell(goal)
    assert free[source] and free[target]
    seen = np.zeros_like(free)
    seen[source] = True
    queue = deque([source])
    while queue:
        i, j = queue.popleft()
        if (i, j) == target:
            return True
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if 0 <= a < len(xs) and 0 <= b < len(ys) and free[a, b] and not seen[a, b]:
                    seen[a, b] = True
                    queue.append((a, b))
    return False


def _layouts(seed: int, num: int = 4, config: RandomMapConfig = CONFIG) -> RandomLayouts:
    generator = torch.Generator().manual_seed(seed)
    return random_layouts(num, config, generator=generator)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_layouts_keep_clearance_and_a_reachable_goal(seed):
    layouts = _layouts(seed)
    for b in range(4):
        goal = layouts.goal[b].double().numpy()
        circles, rectangles = layouts.circles[b].double().numpy(), layouts.rectangles[b].double().numpy()
        distance = math.dist(goal, (0.0, 0.0))
        assert CONFIG.goal_distance[0] - 1e-3 <= distance <= CONFIG.goal_distance[1] + 1e-3
        angle = math.atan2(goal[1], goal[0])
        assert CONFIG.goal_angle[0] - 1e-6 <= angle <= CONFIG.goal_angle[1] + 1e-6
        clearance = _signed_distance_numpy(np.array([[0.0, 0.0], goal]), circles, rectangles)
        assert (clearance > CONFIG.clearance).all(), clearance
        assert _reachable_by_bfs((0.0, 0.0), goal, circles, rectangles)
        real = circles[:, 2] > 0
        assert real.sum() <= CONFIG.num_circles[1]
        assert ((circles[real, 2] >= CONFIG.circle_radius[0]) & (circles[real, 2] <= CONFIG.circle_radius[1])).all()


def test_random_layouts_differ_per_env_and_repeat_per_seed():
    first, again, other = _layouts(5), _layouts(5), _layouts(6)
    goals = first.goal
    assert torch.cdist(goals, goals)[~torch.eye(4, dtype=torch.bool)].min() > 1.0  # pairwise distinct goals
    assert not torch.equal(first.circles[0], first.circles[1])
    for a, b in ((first.goal, again.goal), (first.circles, again.circles), (first.rectangles, again.rectangles)):
        assert torch.equal(a, b)
    assert not torch.equal(first.goal, other.goal)


def _box_around(x: float, y: float, inner: float, gap: float = 0.0) -> list[list[float]]:
    """Four 10 m thick walls around (x, y) at half-width ``inner``; ``gap`` opens the south wall."""
    w = 10.0
    south = [[x - inner - w, y - inner - w, x - gap / 2, y - inner]]
    if gap:
        south.append([x + gap / 2, y - inner - w, x + inner + w, y - inner])
    else:
        south = [[x - inner - w, y - inner - w, x + inner + w, y - inner]]
    return [
        *south,
        [x - inner - w, y + inner, x + inner + w, y + inner + w],  # north
        [x - inner - w, y - inner, x - inner, y + inner],  # west
        [x + inner, y - inner, x + inner + w, y + inner],  # east
    ]


@pytest.mark.parametrize(("gap", "reachable"), [(0.0, False), (40.0, True)])
def test_flood_fill_sees_walls_and_gaps(gap, reachable):
    walls = torch.tensor(_box_around(200.0, 100.0, inner=50.0, gap=gap))
    layout = RandomLayouts(
        goal=torch.tensor([[200.0, 100.0]]),
        circles=torch.tensor([[[1e6, 1e6, 0.0]]]),
        rectangles=walls[None],
    )
    assert reachable_on_grid(layout, CONFIG, (0.0, 0.0), ((-300.0, 800.0), (-300.0, 800.0))).tolist() == [reachable]
    assert _reachable_by_bfs((0.0, 0.0), (200.0, 100.0), layout.circles[0].numpy(), walls.numpy()) is reachable


@pytest.mark.parametrize("cell", [10.0, 5.0])
def test_the_free_cells_per_axis_are_the_cells_far_from_every_obstacle_surface(cell):
    from uav_rl.env import geometry
    from uav_rl.env.generator import _sample_layouts
    from uav_rl.env.maps import PAPER_BOUNDS
    from uav_rl.env.maps.flood_fill import _free_cells

    config = RandomMapConfig(num_circles=(0, 12), num_rectangles=(0, 5), num_structures=(0, 2),
                             goal_angle=(0.0, 2 * math.pi), goal_distance=(250.0, 450.0))
    layout = _sample_layouts(32, config, torch.Generator().manual_seed(7), (0.0, 0.0), PAPER_BOUNDS, "cpu", 1.0)
    xs = (-320.0 + cell * (torch.arange(int(1140 / cell)) + 0.5)).expand(32, -1)  # past the bounds on both sides
    ys = xs.clone()
    clearance = cell * math.sqrt(0.5)
    free = _free_cells(xs, ys, layout, clearance, PAPER_BOUNDS)
    points = torch.stack(torch.broadcast_tensors(xs[:, :, None], ys[:, None, :]), dim=-1).reshape(32, -1, 2)
    distance = geometry.obstacle_distance(points, layout.circles.unsqueeze(1), layout.rectangles.unsqueeze(1))
    inside = ((points > -300.0) & (points < 800.0)).all(-1)
    expected = ((distance > clearance) & inside).reshape(free.shape)
    assert torch.equal(free, expected)
    assert 0.2 < expected.float().mean() < 0.95  # obstacles, free space and the outside of the bounds all occur


def test_unsatisfiable_generator_config_fails_with_a_clear_error():
    crowded = RandomMapConfig(num_circles=(60, 60), circle_radius=(45.0, 60.0), clearance=1.0, max_tries=2)
    with pytest.raises(MapError, match=r"map=random: \d+ layout\(s\) stayed unreachable after random\.max_tries=2"):
        _layouts(0, num=2, config=crowded)


def test_partial_reset_resamples_only_the_reset_envs():
    env = UAVEnv("random", num_envs=4, seed=0, observation="paper")
    state = env.reset()
    world = state["world"].clone()
    observation = state["observation"].clone()
    reset = torch.tensor([True, False, False, True])
    state["_reset"] = reset[:, None]
    state = env.reset(state)
    changed = (state["world", "goal"] != world["goal"]).any(-1)
    assert changed.tolist() == reset.tolist()
    keep = ~reset
    assert (state["world"][keep] == world[keep]).all()
    assert torch.equal(state["observation"][keep], observation[keep])
    # the reset envs observe their new layout: the last three entries are (goal x, goal y, radius) / 300
    torch.testing.assert_close(state["observation"][reset, -3:-1], state["world", "goal"][reset] / 300.0)
    assert env.layout(0).goal == pytest.approx(tuple(state["world", "goal"][0].tolist()))
    assert env.layout(0).name == "random[0]"


def test_start_inside_goal_circle_is_rejected() -> None:
    with pytest.raises(MapError, match=r"map.start=\[0.0, 0.0\]: lies inside the goal circle"):
        map_from_dict({"start": [0, 0], "goal": [5, 5], "goal_radius": 12})


def test_a_goal_that_cannot_be_reached_is_refused_at_load(tmp_path) -> None:
    walls = [[250, -50, 260, 50], [340, -50, 350, 50], [250, -50, 350, -40], [250, 40, 350, 50]]
    path = tmp_path / "boxed.yaml"
    path.write_text(f"goal: [300, 0]\nrectangles: {walls}\n")
    with pytest.raises(MapError, match=r"^map 'boxed': the goal \[300.0, 0.0\] cannot be reached from the start "
                                       r"\[0.0, 0.0\] \(the goal is enclosed by obstacles\)$"):
        load_map(path)
    opened = [*walls[:3], [250, 40, 300, 50]]  # a 40 m opening in the top wall
    assert goal_reachable(map_from_dict({"goal": [300, 0], "rectangles": opened}))


def test_a_start_near_an_obstacle_is_accepted_where_the_5_m_grid_found_no_free_cell() -> None:
    # Issue 32's map: the circle's edge is 5.4 m from the start, so the 5 m cell holding the start (centre
    # (2.5, 0.5), 2.9 m from the edge) is not free and a flood fill from it reaches nothing.
    spec = map_from_dict({"start": [0, 0], "goal": [700, 0], "circles": [[10, 3, 5]]})
    circles, rectangles = obstacle_tensors([spec])
    layout = RandomLayouts(torch.tensor([spec.goal]), circles, rectangles)
    assert not reachable_on_grid(layout, RandomMapConfig(grid_cell=5.0), spec.start, spec.bounds)[0]
    assert goal_reachable(spec)
    assert goal_reachable(map_from_dict({"goal": [700, 0], "circles": [[10.1, 0, 10]]}))  # 10 cm off its edge


def _ring(centre: tuple[float, float], gap: float, *, count: int = 12,
          ring: float = 40.0) -> list[list[float]]:
    """``count`` discs on a circle of radius ``ring`` around ``centre``, neighbours ``gap`` m apart (< 0: they
    overlap)."""
    chord = 2 * ring * math.sin(math.pi / count)  # between neighbouring centres
    angles = [2 * math.pi * i / count for i in range(count)]
    return [[centre[0] + ring * math.cos(a), centre[1] + ring * math.sin(a), (chord - gap) / 2]
            for a in angles]


@pytest.mark.parametrize("gap", [-0.01, 0.05, 1.0, 20.0])
@pytest.mark.parametrize(("around", "reason"), [("goal", "the goal is enclosed by obstacles"),
                                                ("start", "the start is enclosed by obstacles")])
def test_a_ring_of_discs_shuts_its_centre_in_exactly_when_neighbours_overlap(gap, around, reason) -> None:
    centre = (0.0, 0.0) if around == "start" else (300.0, 0.0)
    data = {"goal": [300, 0], "circles": _ring(centre, gap)}
    if gap > 0:  # however narrow the way out, a point UAV flies it
        assert goal_reachable(map_from_dict(data))
    else:
        with pytest.raises(MapError, match=rf"cannot be reached from the start \[0.0, 0.0\] \({reason}\)$"):
            map_from_dict(data)


def test_a_wall_from_bound_to_bound_is_refused_and_a_slot_in_it_lets_through() -> None:
    with pytest.raises(MapError, match=r"\(obstacles and the bounds wall the start off from the goal\)$"):
        map_from_dict({"goal": [300, 0], "rectangles": [[100, -300, 110, 800]]})
    slotted = [[100, -300, 110, 50], [100, 50.5, 110, 800]]  # a 0.5 m slot
    assert goal_reachable(map_from_dict({"goal": [300, 0], "rectangles": slotted}))
    # Touching the bound closes a wall as an overlap would: at the bound the UAV is already out.
    with pytest.raises(MapError, match=r"wall the start off"):
        map_from_dict({"goal": [300, 0], "rectangles": [[100, -300, 110, 799]], "circles": [[105, 799, 1]]})


def test_every_map_the_grid_found_reachable_is_reachable_and_rings_decide_by_their_gap() -> None:
    # Rings around the start or the goal and walls with or without a slot, plus clutter that touches neither:
    # the exact check says reachable exactly when the gap (known by construction) is open, and whenever the
    # 5 m flood fill (the check before issue 32) did.
    rng = np.random.default_rng(0)
    specs, gaps = [], []
    for kind in rng.integers(3, size=48):
        gap = float(rng.uniform(-2.0, 12.0))
        if kind == 2:
            slot = float(rng.uniform(-200, 200))
            walls = [(100, -300, 110, slot), (100, slot + gap, 110, 800)]
            if gap <= 0:
                walls = [(100, -300, 110, 800)]
            circles = []
        else:
            centre = (0.0, 0.0) if kind == 0 else (300.0, 0.0)  # the ring's outer edge: within 85 m of it
            circles = _ring(centre, gap, count=int(rng.integers(8, 16)), ring=float(rng.uniform(25, 60)))
            walls = []
        clutter = rng.uniform([140, -150, 3], [260, 150, 20], size=(int(rng.integers(0, 8)), 3)).tolist()
        circles += [c for c in clutter if math.dist(c[:2], (300, 0)) > c[2] + 100]
        specs.append(MapSpec(goal=(300.0, 0.0), circles=tuple(map(tuple, circles)), rectangles=tuple(walls)))
        gaps.append(gap)
    circles, rectangles = obstacle_tensors(specs)
    layout = RandomLayouts(torch.tensor([s.goal for s in specs]), circles, rectangles)
    grid = reachable_on_grid(layout, RandomMapConfig(grid_cell=5.0), (0.0, 0.0), specs[0].bounds).tolist()
    exact = [goal_reachable(spec) for spec in specs]
    assert exact == [gap > 0 for gap in gaps]
    assert all(e for e, g in zip(exact, grid, strict=True) if g)
    assert 0 < sum(grid) < sum(exact) < len(specs)  # the grid misses the narrow gaps; some maps are shut


def test_the_generalist_generator_puts_goals_anywhere_inside_and_builds_structures() -> None:
    from uav_rl.env.config import RandomMapConfig
    from uav_rl.env.generator import random_layouts
    from uav_rl.env.maps import PAD_THRESHOLD

    config = RandomMapConfig(num_circles=(0, 2), num_rectangles=(0, 0), num_structures=(2, 2),
                             goal_distance=(250.0, 450.0), goal_angle=(0.0, 2 * math.pi))
    layouts = random_layouts(64, config, generator=torch.Generator().manual_seed(3))
    distance = torch.linalg.vector_norm(layouts.goal, dim=-1)
    assert ((distance >= 250 - 1e-3) & (distance <= 450 + 1e-3)).all()
    assert (layouts.goal >= -300 + config.clearance).all() and (layouts.goal <= 800 - config.clearance).all()
    angles = torch.atan2(layouts.goal[:, 1], layouts.goal[:, 0])
    assert (angles < 0).any() and (angles > math.pi / 2).any()  # not only the first quadrant
    assert layouts.rectangles.shape[1] == config.rectangle_slots == 7
    walls = (layouts.rectangles[..., 0] < PAD_THRESHOLD).sum(-1)
    assert walls.max() >= 5  # two structures of 2-3 walls each (walls near start or goal are dropped)
    thickness = torch.minimum(layouts.rectangles[..., 2] - layouts.rectangles[..., 0],
                              layouts.rectangles[..., 3] - layouts.rectangles[..., 1])
    real = layouts.rectangles[..., 0] < PAD_THRESHOLD
    assert torch.allclose(thickness[real], torch.tensor(config.wall_thickness), atol=1e-3)
