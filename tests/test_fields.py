"""The geodesic distance-to-goal field against independent computations, the cue it gives, and the shaping."""

from __future__ import annotations

import heapq
import itertools
import math
import multiprocessing
import os
import signal

import numpy as np
import pytest
import torch
from torchrl.envs.utils import step_mdp

from uav_rl.env import UAVEnv, layouts
from uav_rl.env.config import EnvConfig, GeodesicConfig
from uav_rl.env.fields import descent, geodesic_field, sample
from uav_rl.env.maps import PAD_COORDINATE, MapSpec

BOUNDS = torch.tensor([[0.0, 0.0, 200.0, 200.0]])
NO_CIRCLE = torch.tensor([[[PAD_COORDINATE, PAD_COORDINATE, 0.0]]])
NO_BOX = torch.full((1, 1, 4), PAD_COORDINATE)
GOAL = torch.tensor([[150.0, 100.0]])
RADIUS = torch.tensor([[5.0]])
EXACT = GeodesicConfig(resolution=5.0, inflation=0.0, inflation_speed=1.0)


def field_of(circles=NO_CIRCLE, rectangles=NO_BOX, config=EXACT):
    return geodesic_field(circles, rectangles, GOAL, RADIUS, BOUNDS, config)


def centres(n: int, resolution: float) -> np.ndarray:
    return (np.arange(n) + 0.5) * resolution


def dijkstra_8(free: np.ndarray, sources: np.ndarray, resolution: float) -> np.ndarray:
    """Shortest 8-connected grid paths from the source cells over free cells (an independent solver)."""
    distance = np.full(free.shape, np.inf)
    heap = [(0.0, i, j) for i, j in zip(*np.nonzero(sources & free), strict=True)]
    for _, i, j in heap:
        distance[i, j] = 0.0
    heapq.heapify(heap)
    steps = [(di, dj, resolution * math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
    while heap:
        d, i, j = heapq.heappop(heap)
        if d > distance[i, j]:
            continue
        for di, dj, cost in steps:
            a, b = i + di, j + dj
            if 0 <= a < free.shape[0] and 0 <= b < free.shape[1] and free[a, b] and d + cost < distance[a, b]:
                distance[a, b] = d + cost
                heapq.heappush(heap, (d + cost, a, b))
    return distance


def test_open_field_is_the_straight_distance_to_the_goal_circle() -> None:
    field = field_of().distance[0].numpy()
    xs, ys = np.meshgrid(centres(40, 5.0), centres(40, 5.0), indexing="ij")
    straight = np.maximum(np.hypot(xs - 150, ys - 100) - 5.0, 0.0)
    # First-order fast marching: exact along the grid axes, a few per cent high on diagonals.
    assert np.all(field >= straight - 5.0)
    assert np.all(field <= straight * 1.06 + 5.0)
    assert field[30, 20] == pytest.approx(straight[30, 20], abs=2.5)  # the goal row, along x


def test_a_wall_makes_the_way_round_longer_and_matches_an_8_connected_search() -> None:
    wall = torch.tensor([[[100.0, 20.0, 110.0, 180.0]]])  # between x = 100 and 110, gaps at both ends
    field = field_of(rectangles=wall).distance[0].numpy()
    xs, ys = np.meshgrid(centres(40, 5.0), centres(40, 5.0), indexing="ij")
    inside_wall = (xs > 100) & (xs < 110) & (ys > 20) & (ys < 180)
    assert np.all(np.isinf(field[inside_wall])) and np.isfinite(field[~inside_wall]).all()
    graph = dijkstra_8(~inside_wall, np.hypot(xs - 150, ys - 100) <= 5.0, 5.0)
    free = ~inside_wall
    # The 8-connected graph overestimates Euclidean lengths by at most 8.2 %; fast marching lies between.
    assert np.all(field[free] <= graph[free] + 5.0)
    assert np.all(field[free] >= graph[free] / 1.083 - 5.0)
    behind = (10, 20)  # x = 52.5, y = 102.5: the wall is in the way
    assert field[behind] > 97.5 + 30  # far longer than the 97.5 m straight line


def test_an_enclosed_pocket_is_unreachable_and_the_field_decreases_along_a_free_path() -> None:
    box = torch.tensor([[[20.0, 20.0, 80.0, 25.0], [20.0, 75.0, 80.0, 80.0],
                         [20.0, 20.0, 25.0, 80.0], [75.0, 20.0, 80.0, 80.0]]])  # a closed square room
    field = field_of(rectangles=box).distance[0].numpy()
    assert np.isinf(field[10, 10])  # (52.5, 52.5), inside the room
    assert np.isfinite(field[2, 2])
    # Monotone along a free path: walking down the 8-connected gradient never increases the field.
    xs, ys = np.meshgrid(centres(40, 5.0), centres(40, 5.0), indexing="ij")
    free = np.isfinite(field)
    graph = dijkstra_8(free, np.hypot(xs - 150, ys - 100) <= 5.0, 5.0)
    i, j, values = 1, 38, []
    while graph[i, j] > 0:
        values.append(field[i, j])
        i, j = min(((i + a, j + b) for a in (-1, 0, 1) for b in (-1, 0, 1)
                    if 0 <= i + a < 40 and 0 <= j + b < 40), key=lambda c: graph[c])
    assert all(b <= a + 1e-6 for a, b in itertools.pairwise(values))


def test_sample_interpolates_and_descent_points_to_the_goal_in_the_open() -> None:
    field = field_of()
    grid = field.distance[0]
    at_centre = sample(field, torch.tensor([[[52.5, 102.5]]]), cap=1e4)
    assert at_centre.item() == pytest.approx(grid[10, 20].item(), rel=1e-6)
    value, direction = descent(field, torch.tensor([[40.0, 60.0]]), cap=1e4)
    to_goal = torch.tensor([110.0, 40.0]) / math.hypot(110.0, 40.0)
    assert float(direction[0] @ to_goal) > 0.99
    assert value.item() == pytest.approx(math.hypot(110, 40) - 5, rel=0.05)


def test_a_point_between_obstacle_cells_still_reads_a_finite_distance() -> None:
    # A 3 m gap between two boxes: every cell centre around it lies inside an obstacle.
    boxes = torch.tensor([[[40.0, 0.0, 69.0, 200.0], [72.0, 0.0, 100.0, 120.0]]])
    field = field_of(rectangles=boxes, config=GeodesicConfig(resolution=10.0, inflation=0.0))
    # At (70.5, 110) the four surrounding cell centres (x 65/75, y 105/115) all lie inside a box.
    value = sample(field, torch.tensor([[[70.5, 110.0]]]), cap=5000.0)
    assert torch.isfinite(value).all() and value.item() < 5000.0


def test_the_env_observes_the_cue_and_the_shaping_telescopes() -> None:
    spec = MapSpec(goal=(300.0, 0.0), circles=((150.0, 0.0, 30.0),), name="one circle")
    gamma = 0.9
    env = UAVEnv(spec, 4, seed=0, observation="sensor_geodesic", initial_heading=0.0, reward_terms=True,
                 reward={"shaping": "geodesic", "shaping_gamma": gamma})
    assert env.observation_size == 5 + env.config.n_rays + 3
    td = env.reset()
    assert td["observation"][:, -3] == pytest.approx(float(sample(env.layout_source.field, td["position"][:1, None], cap=3000)[0]) / 300)
    actions = torch.tensor([[0.3], [-0.3], [1.0], [0.0]])  # round the circle either way, circle, or crash
    steps = []
    for _ in range(60):  # each env's first episode is summed below; stepping past its end does not matter
        td = env.step(td.set("action", actions))
        steps.append(td.clone())
        td = step_mdp(td)
    rollout = torch.stack(steps, dim=1)
    done = rollout["next", "done"].squeeze(-1)
    for n in range(4):
        end = int(done[n].nonzero()[0]) if done[n].any() else 59
        terms = rollout["next", "reward_terms", "shaping"][n, : end + 1, 0]
        discount = gamma ** torch.arange(end + 1, dtype=torch.float32)
        start = sample(env.layout_source.field, rollout["position"][n, :1][None], cap=3000).item()
        nxt = rollout["next"][n, end]
        if nxt["success"]:
            final = 0.0
        elif nxt["collision"] or nxt["out_of_bounds"]:
            final = -sample(env.layout_source.field, rollout["position"][n, end][None, None], cap=3000).item() / 10
        else:
            final = -sample(env.layout_source.field, nxt["position"][None, None], cap=3000).item() / 10
        expected = gamma ** (end + 1) * final + start / 10
        assert float((discount * terms).sum()) == pytest.approx(expected, rel=1e-4, abs=1e-3)
    # The paper's own terms do not see the shaping: the total is their sum plus it.
    t = rollout["next", "reward_terms"]
    paper = t["r1"] + t["r2"] + t["r3"] + t["distance"] + t["collision"]
    torch.testing.assert_close(rollout["next", "reward"], paper + t["shaping"])


@pytest.mark.parametrize("heading", [0.0, math.pi / 2, 2.0])
def test_the_patch_reads_the_fields_slope_to_points_around_the_uav_in_its_body_frame(heading: float) -> None:
    spec = MapSpec(goal=(300.0, 0.0), circles=((150.0, 0.0, 30.0),), name="one circle")
    env = UAVEnv(spec, 2, seed=0, observation="sensor_geodesic", initial_heading=heading,
                 geodesic={"patch": 3, "patch_spacing": 20.0})
    assert env.observation_size == 5 + env.config.n_rays + 3 + 8
    td = env.reset()
    field, position = env.layout_source.field, td["position"][:1]
    here = float(sample(field, position[:, None], cap=3000)[0, 0])
    # The patch's order: forward offsets -20, 0, 20 (outer), left offsets -20, 0, 20 (inner), the centre left out.
    offsets = [(ahead, aside) for ahead in (-20.0, 0.0, 20.0) for aside in (-20.0, 0.0, 20.0) if ahead or aside]
    cos_h, sin_h = math.cos(heading), math.sin(heading)
    for k, (ahead, aside) in enumerate(offsets):
        point = position + torch.tensor([[ahead * cos_h - aside * sin_h, ahead * sin_h + aside * cos_h]])
        there = float(sample(field, point[:, None], cap=3000)[0, 0])
        expected = min(max((there - here) / math.hypot(ahead, aside), -1.0), 3.0)
        assert float(td["observation"][0, -8 + k]) == pytest.approx(expected, abs=1e-5), (ahead, aside)
    # The goal lies along +x: the point ahead along +x is downhill, the one behind uphill.
    ahead = offsets.index((20.0, 0.0)) if heading == 0.0 else None
    if ahead is not None:
        assert float(td["observation"][0, -8 + ahead]) < -0.9 < 0.9 < float(td["observation"][0, -8 + offsets.index((-20.0, 0.0))])


def test_a_random_pool_marches_a_window_that_reads_as_the_whole_grid() -> None:
    from uav_rl.env.config import RandomMapConfig
    from uav_rl.env.layouts import RandomPool

    random = RandomMapConfig(num_circles=(4, 12), num_rectangles=(0, 5), num_structures=(0, 2),
                             goal_distance=(250.0, 450.0), goal_angle=(0.0, 2 * math.pi))
    config = EnvConfig(observation="sensor_geodesic", random=random)
    pool = RandomPool(MapSpec(name="random"), config, 4, torch.device("cpu"))
    worlds = pool._generate(24, torch.Generator().manual_seed(3))
    window = pool._field_of(worlds["goal"], worlds["circles"], worlds["rectangles"])
    assert window.distance.shape == (24, 69, 69) and window.origin.shape == (24, 2)  # 690 m, not the bounds' 1100
    whole = geodesic_field(worlds["circles"], worlds["rectangles"], worlds["goal"], pool.goal_radius, pool.bounds,
                           config.geodesic)
    assert whole.distance.shape[1:] == (110, 110)
    # Anywhere within 100 m of the start-goal box (and off it, by the straight distance added), the same field.
    goal = worlds["goal"][:, None]
    low, high = torch.minimum(goal, torch.zeros_like(goal)) - 100, torch.maximum(goal, torch.zeros_like(goal)) + 100
    points = low + torch.rand(24, 400, 2, generator=torch.Generator().manual_seed(4)) * (high - low)
    assert torch.allclose(sample(window, points, cap=3000), sample(whole, points, cap=3000), atol=1e-2)
    # and the envs read their own window's origin after a reset
    pool.reset(torch.tensor([2]), torch.Generator().manual_seed(5))
    assert pool.field.origin[2].tolist() == pool._pool_fields.origin[0].tolist()


def test_geodesic_config_is_validated() -> None:
    with pytest.raises(ValueError, match=r"^geodesic.inflation_speed=0.0: must be in \(0, 1\]"):
        EnvConfig(geodesic={"inflation_speed": 0.0})
    with pytest.raises(ValueError, match=r"^reward.shaping='potential': must be one of \('none', 'geodesic'\)"):
        EnvConfig(reward={"shaping": "potential"})
    for patch in (1, 4, -3, 2.0):
        with pytest.raises(ValueError, match=rf"^geodesic.patch={patch!r}: must be 0 \(off\) or an odd integer >= 3"):
            EnvConfig(observation="sensor_geodesic", geodesic={"patch": patch})
    with pytest.raises(ValueError, match=r"^geodesic.patch_spacing=0: must be a finite number > 0"):
        EnvConfig(observation="sensor_geodesic", geodesic={"patch": 3, "patch_spacing": 0})
    # Other observations ignore the patch (env=random sets one; env=random env.observation=sensor is the baseline).
    assert UAVEnv("mixed", 1, observation="sensor", geodesic={"patch": 5}).observation_size == 5 + 16


def _fly_random(steps: int = 200, kill_marcher_at: int | None = None):
    """A random-map rollout with the generalist's cue and shaping, fixed steering; the marcher killed on request."""
    from tensordict.nn import TensorDictModule

    env = UAVEnv("random", 16, seed=5, observation="sensor_geodesic", reward={"shaping": "geodesic"},
                 geodesic={"inflation": 10, "inflation_speed": 0.1}, random={"batch": 32})
    steer = TensorDictModule(lambda s: 0.4 * torch.sin(0.3 * s.float() + torch.arange(16.0)[:, None]),
                             in_keys=["step_count"], out_keys=["action"])
    if kill_marcher_at is None:
        return env.rollout(steps, steer, break_when_any_done=False)
    first = env.rollout(kill_marcher_at, steer, break_when_any_done=False)
    executor = layouts.FieldMarcher._executor
    assert executor is not None, "the background marcher never started"
    for process in list(executor._processes.values()):
        os.kill(process.pid, signal.SIGKILL)
    rest = env.rollout(steps - kill_marcher_at, steer, auto_reset=False, tensordict=step_mdp(first[..., -1]),
                       break_when_any_done=False)
    return torch.cat([first, rest], dim=-1)


@pytest.fixture
def marcher(monkeypatch: pytest.MonkeyPatch):
    """A fresh FieldMarcher state for the test (and the old one back after it)."""
    monkeypatch.setattr(layouts.FieldMarcher, "_executor", None)
    monkeypatch.setattr(layouts.FieldMarcher, "_broken", False)
    yield layouts.FieldMarcher
    if layouts.FieldMarcher._executor is not None:
        layouts.FieldMarcher._executor.shutdown(cancel_futures=True)


def test_fields_marched_in_the_background_fly_exactly_as_the_synchronous_ones(marcher) -> None:
    marcher._broken = True  # the synchronous path
    synchronous = _fly_random()
    marcher._broken = False
    background = _fly_random()
    assert marcher._executor is not None  # the background process did the marching
    assert background["next", "done"].sum() > 32  # more episodes than the first pool: the refills were exercised
    for key in (("next", "observation"), ("next", "reward"), ("next", "position")):
        assert torch.equal(background[key], synchronous[key])


def test_a_dead_marcher_falls_back_to_marching_here_with_the_same_numbers(marcher) -> None:
    marcher._broken = True
    synchronous = _fly_random()
    marcher._broken = False
    survived = _fly_random(kill_marcher_at=60)
    assert marcher._broken  # noticed, and given up
    for key in (("next", "observation"), ("next", "reward")):
        assert torch.equal(survived[key], synchronous[key])


def _marcher_process(marcher) -> multiprocessing.Process:
    env = UAVEnv("random", 4, seed=0, observation="sensor_geodesic", random={"batch": 32})
    env.reset()  # a fresh pool: its fields go to the background
    assert marcher._executor is not None, "the background marcher never started"
    # Its initializer has run once it has taken a job: a signal sent before that would meet the handler the fork
    # copied from this process (on a loaded machine the test then failed, and its teardown waited on the process).
    marcher._executor.submit(int).result(timeout=120)
    return next(iter(marcher._executor._processes.values()))


def test_the_marcher_takes_the_default_sigterm_not_the_trainers_handler(marcher) -> None:
    caught: list[int] = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: caught.append(signum))  # the trainer's handler
    try:
        process = _marcher_process(marcher)
        os.kill(process.pid, signal.SIGTERM)
        process.join(timeout=30)
        assert process.exitcode == -signal.SIGTERM and not caught
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_a_multiprocessing_worker_that_used_the_marcher_exits() -> None:
    """A multiprocessing child joins its children before the interpreter's exit hooks run (joblib's loky workers
    end this way): the marcher must be stopped by then, or the worker never exits and the sweep hangs."""
    context = multiprocessing.get_context("fork")
    helper = context.Value("i", 0)
    worker = context.Process(target=_reset_a_random_env, args=(helper,))
    worker.start()
    worker.join(timeout=60)
    alive = worker.is_alive()
    if alive:  # clean up what the bug leaves behind: the worker, and the marcher it waits for
        worker.kill()
        os.kill(helper.value, signal.SIGKILL)
    assert not alive and worker.exitcode == 0


def _reset_a_random_env(helper) -> None:
    layouts.FieldMarcher._executor, layouts.FieldMarcher._broken = None, False
    env = UAVEnv("random", 4, seed=0, observation="sensor_geodesic", random={"batch": 32})
    env.reset()
    assert layouts.FieldMarcher._executor is not None
    helper.value = next(iter(layouts.FieldMarcher._executor._processes))


def test_the_cue_looked_up_with_the_shaping_reads_as_the_cue_alone() -> None:
    """With shaping the step reads the cue's points and both ends of the step in one lookup; the observation is
    the one the cue computes alone, to the bit."""
    from tensordict.nn import TensorDictModule

    steer = TensorDictModule(lambda s: 0.4 * torch.sin(0.3 * s.float() + torch.arange(8.0)[:, None]),
                             in_keys=["step_count"], out_keys=["action"])
    rollouts = [UAVEnv("random", 8, seed=3, observation="sensor_geodesic", geodesic={"patch": 5},
                       reward={"shaping": shaping}, random={"batch": 16}).rollout(80, steer, break_when_any_done=False)
                for shaping in ("geodesic", "none")]
    assert torch.equal(rollouts[0]["next", "observation"], rollouts[1]["next", "observation"])
