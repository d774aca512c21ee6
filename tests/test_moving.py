"""Moving obstacles: patrol positions, the exact swept test, validation, observations, the env and resume."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from torchrl.envs.utils import check_env_specs

from uav_rl.env import MapError, MapSpec, UAVEnv, load_map
from uav_rl.env.layouts import world_of
from uav_rl.env.maps import MovingObstacle, validate_map
from uav_rl.env.moving import centres_at, moving_specs, moving_tensors, swept_clearance
from uav_rl.env.step import StepParams, UAVState, transition

OPEN = ((-300.0, 800.0), (-300.0, 800.0))


def one_patrol(obstacle: MovingObstacle, **fields) -> MapSpec:
    """An open map (start (0, 0), goal far east) holding one patrol."""
    return MapSpec(goal=(400.0, 0.0), bounds=OPEN, moving=(obstacle,), name="patrol", **fields)


def fly_straight(spec: MapSpec, *, substeps: int = 4, steps_before: int = 0):
    """One decision east from the start (omega = 0), at episode time ``steps_before`` s."""
    from uav_rl.env.config import EnvConfig

    params = StepParams.of(EnvConfig(collision_substeps=substeps, observation="sensor", observed_moving=2))
    uav = UAVState(torch.tensor([list(spec.start)]), torch.zeros(1, 1), torch.full((1, 1), steps_before))
    return transition(uav, world_of(spec), torch.zeros(1, 1), params)


# ------------------------------------------------------------------ positions


def test_pingpong_reverses_at_the_last_waypoint_and_loop_closes_back_to_the_first() -> None:
    pingpong = MovingObstacle(radius=1.0, speed=10.0, waypoints=((0.0, 0.0), (100.0, 0.0), (100.0, 50.0)))
    loop = MovingObstacle(radius=1.0, speed=10.0, waypoints=((0.0, 0.0), (100.0, 0.0), (100.0, 50.0)), mode="loop")
    # pingpong cycle: 100 + 50 + 50 + 100 = 300 m; loop: 100 + 50 + hypot(100, 50)
    expected_pingpong = {0.0: (0, 0), 5.0: (50, 0), 12.0: (100, 20), 16.0: (100, 40), 20.0: (100, 0), 24.0: (60, 0),
                         30.0: (0, 0), 31.0: (10, 0)}
    diagonal = math.hypot(100, 50)
    expected_loop = {12.0: (100, 20), 15.0 + diagonal / 20: (50, 25), 15.0 + diagonal / 10: (0, 0)}
    for obstacle, expected in ((pingpong, expected_pingpong), (loop, expected_loop)):
        moving = moving_tensors([one_patrol(obstacle)])
        for t, point in expected.items():
            assert obstacle.position(t) == pytest.approx(point, abs=1e-9), (obstacle.mode, t)
            centre, velocity = centres_at(moving, torch.tensor([[t]]))
            torch.testing.assert_close(centre[0, 0], torch.tensor(point, dtype=torch.float32), atol=1e-3, rtol=0)
            assert float(torch.linalg.vector_norm(velocity[0, 0])) == pytest.approx(10.0, abs=1e-4)
    # offset shifts the cycle: 50 m in, the pingpong patrol starts half-way along its first segment
    shifted = MovingObstacle(radius=1.0, speed=10.0, waypoints=pingpong.waypoints, offset=50.0)
    assert shifted.position(0.0) == pytest.approx((50.0, 0.0))
    centre, _ = centres_at(moving_tensors([one_patrol(shifted)]), torch.tensor([[25.0]]))
    torch.testing.assert_close(centre[0, 0], torch.tensor([0.0, 0.0]), atol=1e-3, rtol=0)  # 300 m = one cycle


def test_moving_specs_inverts_moving_tensors() -> None:
    patrols = (MovingObstacle(radius=3.0, speed=2.0, waypoints=((10.0, 10.0), (40.0, 10.0), (40.0, 80.0)), offset=5.0),
               MovingObstacle(radius=4.0, speed=0.0, waypoints=((90.0, 0.0), (90.0, 60.0), (150.0, 60.0)), mode="loop"))
    spec = MapSpec(goal=(400.0, 0.0), bounds=OPEN, moving=patrols)
    assert moving_specs(moving_tensors([spec], slots=3), 0) == patrols


# ------------------------------------------------------------------ the swept test


def test_an_obstacle_crossing_between_two_samples_is_a_collision_and_one_passing_behind_is_not() -> None:
    # The UAV flies (0, 0) -> (15, 0) in 1 s. A 1 m disc crosses x = 7.5 northwards at 40 m/s, at y = 0 at
    # t = 0.5 s: at t = 0 and t = 1 it is 20 m away, so sampling the ends (or the chord ends, 1 chord) misses it.
    crossing = MovingObstacle(radius=1.0, speed=40.0, waypoints=((7.5, -20.0), (7.5, 100.0)))
    result = fly_straight(one_patrol(crossing), substeps=1)
    assert bool(result.collision) and bool(result.moving_collision)
    assert float(result.moving_separation) < 0
    # The same disc 0.4 s later: it reaches y = 0 at t = 0.9 s, when the UAV is at x = 13.5, 6 m past it
    # (5 m behind the UAV's tail once the radius is counted).
    behind = MovingObstacle(radius=1.0, speed=40.0, waypoints=((7.5, -36.0), (7.5, 100.0)))
    result = fly_straight(one_patrol(behind), substeps=1)
    assert not bool(result.collision) and not bool(result.moving_collision)
    assert float(result.moving_separation) > 4.0


def test_a_waypoint_corner_inside_a_chord_is_followed() -> None:
    # East along y = 10 at 20 m/s, turning south at (7.5, 10) at t = 0.25 s: at y = 0 at t = 0.75 s... while the
    # UAV is at x = 11.25. Make it meet the UAV: from the corner it needs 10 m in 0.25 s (t = 0.5): 40 m/s.
    corner = MovingObstacle(radius=1.0, speed=40.0, waypoints=((-2.5, 10.0), (7.5, 10.0), (7.5, -100.0)))
    assert bool(fly_straight(one_patrol(corner), substeps=1).collision)
    # Without the corner it stays on y = 10, 9 m clear of the UAV's line.
    straight = MovingObstacle(radius=1.0, speed=40.0, waypoints=((-2.5, 10.0), (300.0, 10.0)))
    result = fly_straight(one_patrol(straight), substeps=1)
    assert not bool(result.collision)
    assert float(result.moving_separation) == pytest.approx(9.0, abs=1e-3)


def test_the_clock_moves_patrols_between_episodes_steps() -> None:
    patrol = MovingObstacle(radius=4.0, speed=5.0, waypoints=((7.5, -200.0), (7.5, 200.0)), offset=200.0 - 50.0)
    # At t = 0 the patrol is 50 m south of the line; it is 2.5 m north of it when the UAV passes at t = 10.5 s.
    assert not bool(fly_straight(one_patrol(patrol), steps_before=0).collision)
    assert bool(fly_straight(one_patrol(patrol), steps_before=10).collision)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    a=st.tuples(st.floats(-40, 40), st.floats(-40, 40)),
    b=st.tuples(st.floats(-40, 40), st.floats(-40, 40)),
    p0=st.tuples(st.floats(-60, 60), st.floats(-60, 60)),
    turn=st.floats(-math.pi, math.pi),
    lengths=st.tuples(st.floats(15.0, 80.0), st.floats(15.0, 80.0)),
    speed=st.floats(0.0, 50.0),
    radius=st.floats(1.0, 15.0),
    offset=st.floats(0.0, 300.0),
    start_time=st.floats(0.0, 20.0),
)
def test_swept_clearance_matches_dense_time_sampling(a, b, p0, turn, lengths, speed, radius, offset, start_time) -> None:
    duration = 0.25  # one chord of the default step; patrol segments >= 15 m >= 50 m/s x 0.25 s
    heading = turn
    p1 = (p0[0] + lengths[0] * math.cos(heading), p0[1] + lengths[0] * math.sin(heading))
    p2 = (p1[0] + lengths[1] * math.cos(heading + 1.7), p1[1] + lengths[1] * math.sin(heading + 1.7))
    patrol = MovingObstacle(radius=radius, speed=speed, waypoints=(p0, p1, p2), offset=offset)
    spec = MapSpec(goal=(700.0, 700.0), bounds=((-1000.0, 1000.0), (-1000.0, 1000.0)), moving=(patrol,))
    clearance = swept_clearance(torch.tensor([[a]]), torch.tensor([[b]]), torch.tensor([[start_time]]), duration,
                                moving_tensors([spec]))
    times = np.linspace(0.0, duration, 10_000)
    uav = np.asarray(a) + (times[:, None] / duration) * (np.asarray(b) - np.asarray(a))
    centres = np.asarray([patrol.position(start_time + t) for t in times])
    dense = float(np.linalg.norm(uav - centres, axis=1).min()) - radius
    assume(abs(dense) > 0.05)  # grazing contacts are within sampling and float32 error of either answer
    assert (float(clearance) <= 0) == (dense <= 0)
    assert float(clearance) == pytest.approx(dense, abs=0.05)


def test_the_broad_phase_keeps_every_clearance_below_its_range_exact() -> None:
    from uav_rl.env.moving import NEAR, swept_clearance_near

    generator = torch.Generator().manual_seed(0)
    spec = load_map("dense_moving")
    moving = moving_tensors([spec] * 256)
    origin = torch.rand(256, 1, 2, generator=generator) * 400 - 100
    heading = torch.rand(256, 1, 1, generator=generator) * 6.28
    step = torch.cat([torch.cos(heading), torch.sin(heading)], -1) * 3.75  # 15 m in four chords
    starts = origin + torch.arange(4).view(1, 4, 1) * step
    ends = starts + step
    chord_start = torch.rand(256, 1, generator=generator) * 100 + torch.arange(4) * 0.25
    dense = swept_clearance(starts, ends, chord_start, 0.25, moving)
    centres, _ = centres_at(moving, chord_start[:, :1] + 1.0)  # at the step's end
    near = swept_clearance_near(starts, ends, chord_start, 0.25, moving, reach=15.0, centres=centres)
    close = dense <= NEAR
    assert close.any() and (~close).any()
    torch.testing.assert_close(near[close], dense[close])
    assert bool((near[~close] > NEAR).all()) and bool((near[~close] <= dense[~close] + 1e-3).all())


# ------------------------------------------------------------------ validation


@pytest.mark.parametrize(
    ("entry", "pattern"),
    [
        ({"radius": 0, "speed": 1, "waypoints": [[100, 0], [100, 50]]}, r"moving\[0\]\.radius=0.0: must be > 0"),
        ({"radius": 5, "speed": -1, "waypoints": [[100, 0], [100, 50]]}, r"moving\[0\]\.speed=-1.0: must be a finite"),
        ({"radius": 5, "speed": float("inf"), "waypoints": [[100, 0], [100, 50]]}, r"moving\[0\]\.speed=inf: must be a finite"),
        ({"radius": 5, "speed": 1, "waypoints": [[100, 0]]}, r"moving\[0\]\.waypoints=\[\[100.0, 0.0\]\]: needs at least 2"),
        ({"radius": 5, "speed": 1, "waypoints": [[100, 0], [100, 900]]}, r"moving\[0\]\.waypoints\[1\]=\[100.0, 900.0\]: lies outside bounds"),
        ({"radius": 5, "speed": 1, "waypoints": [[3, 0], [3, 90]]}, r"moving\[0\]: overlaps the start \[0.0, 0.0\] at t = 0"),
        ({"radius": 5, "speed": 1, "waypoints": [[250, 100], [250, 400]]}, r"moving\[0\]: its path crosses the goal circle"),
        ({"radius": 5, "speed": 1, "waypoints": [[100, 0], [100, 0], [100, 50]]}, r"moving\[0\]\.waypoints: the segment 0 .* zero length"),
        ({"radius": 5, "speed": 1, "waypoints": [[100, 0], [100, 50]], "mode": "zigzag"}, r"moving\[0\]\.mode='zigzag': must be one of"),
        ({"radius": 5, "speed": 1, "waypoints": [[100, 0], [100, 50]], "colour": "red"}, r"moving\[0\]: unknown key\(s\) \['colour'\]"),
        ({"radius": 5, "waypoints": [[100, 0], [100, 50]]}, r"moving\[0\]\.speed: missing"),
        ({"radius": 5, "speed": 1, "waypoints": [[100, 0], [100, 50]], "offset": "x"}, r"moving\[0\]\.offset='x': must be a finite number"),
    ],
)
def test_each_bad_moving_entry_is_refused_naming_the_entry_and_field(entry, pattern) -> None:
    with pytest.raises(MapError, match=pattern):
        load_map({"goal": [250, 250], "moving": [entry]})


def test_a_patrol_too_fast_for_its_segments_is_refused_at_construction() -> None:
    # 4 m segments at 40 m/s: 10 m per chord of 0.25 s, more than one turn per chord.
    fast = {"radius": 2, "speed": 40, "waypoints": [[100, 0], [104, 0]]}
    with pytest.raises(MapError, match=r"moving\[0\] has a 4.0 m segment, shorter than the 10.0 m"):
        UAVEnv({"goal": [250, 250], "moving": [fast]})
    UAVEnv({"goal": [250, 250], "moving": [fast]}, collision_substeps=16)  # 2.5 m per chord: fine


def test_yaml_round_trip_keeps_the_patrols() -> None:
    spec = load_map("mixed_moving")
    assert isinstance(spec, MapSpec) and len(spec.moving) == 4
    assert load_map(spec.to_dict()).moving == spec.moving


# ------------------------------------------------------------------ the env


@pytest.mark.parametrize("map_name", ["mixed_moving", "dense_moving"])
@pytest.mark.parametrize("observation", ["paper", "sensor"])
def test_moving_maps_pass_check_env_specs(map_name: str, observation: str) -> None:
    env = UAVEnv(map_name, 4, seed=0, observation=observation, observed_moving=3, max_steps=7)
    check_env_specs(env)
    td = env.rollout(30, break_when_any_done=False)  # through partial resets
    assert td["world", "moving", "radius"].shape == (4, 30, 4)
    assert td["next", "done"].sum() >= 4


def test_random_patrols_are_valid_maps_and_leave_the_static_layout_alone() -> None:
    moving = {"num_moving": (2, 4), "num_circles": (3, 6)}
    env = UAVEnv("random", 16, seed=4, observation="sensor", random=moving, observed_moving=2)
    static = UAVEnv("random", 16, seed=4, observation="sensor", random={"num_circles": (3, 6)})
    td, td_static = env.reset(), static.reset()
    for key in ("circles", "rectangles", "goal"):
        assert torch.equal(td["world", key], td_static["world", key])  # patrols are drawn after the layouts
    counts = []
    for i in range(16):
        spec = env.layout(i)
        validate_map(spec)
        counts.append(len(spec.moving))
        for patrol in spec.moving:
            assert math.dist(patrol.position(0.0), spec.start) > patrol.radius + 30
    assert max(counts) >= 2 and all(c <= 4 for c in counts)


def test_sensor_lists_the_nearest_moving_obstacles_in_the_body_frame() -> None:
    # A patrol 40 m ahead (east), moving north at 5 m/s; the UAV heads east at 15 m/s.
    near = MovingObstacle(radius=6.0, speed=5.0, waypoints=((40.0, -100.0), (40.0, 100.0)), offset=100.0)
    far = MovingObstacle(radius=3.0, speed=5.0, waypoints=((600.0, -100.0), (600.0, 100.0)))  # beyond ray range
    spec = MapSpec(goal=(400.0, 100.0), bounds=OPEN, moving=(far, near))
    env = UAVEnv(spec, 1, seed=0, observation="sensor", observed_moving=2, initial_heading=0.0)
    td = env.reset()
    entries = td["observation"][0, -10:]
    expected = [40.0 / 300, 0.0, -15.0 / 15, 5.0 / 15, 6.0 / 300]  # offset (fwd, left), rel. velocity, radius
    torch.testing.assert_close(entries[:5], torch.tensor(expected), atol=1e-5, rtol=0)
    assert torch.equal(entries[5:], torch.zeros(5))  # the far one is out of range: an empty slot
    # the rays see it where it is: the forward ray stops at its surface, 34 m ahead
    rays = td["observation"][0, 5:21] * 150
    assert float(rays[0]) == pytest.approx(34.0, abs=1e-3)


def test_paper_observation_holds_patrols_where_they_are() -> None:
    env = UAVEnv("mixed_moving", 2, seed=0, observation="paper")
    td = env.reset()
    td["action"] = torch.zeros(2, 1)
    out = env.step(td)["next"]
    spec = load_map("mixed_moving")
    moving = out["observation"][0, 5 + 3 * 3 + 4 * 4: -3].reshape(4, 5)
    for m, patrol in enumerate(spec.moving):
        expected = [*(v / 300 for v in patrol.position(1.0)), patrol.radius / 300]
        torch.testing.assert_close(moving[m, :3], torch.tensor(expected), atol=1e-4, rtol=0)
        assert float(torch.linalg.vector_norm(moving[m, 3:])) == pytest.approx(patrol.speed / 15, abs=1e-4)


def test_resume_from_state_dict_and_the_tensordict_is_exact_with_patrols() -> None:
    config = {"random": {"num_moving": (1, 3), "batch": 8}, "observation": "sensor", "observed_moving": 2}
    env = UAVEnv("random", 6, seed=1, **config)
    policy_generator = torch.Generator().manual_seed(0)

    def policy(td):
        td["action"] = torch.rand(6, 1, generator=policy_generator) * 2 - 1
        return td

    td = env.reset()
    for _ in range(40):  # past some episode ends: partial resets draw from the pool
        _, td = env.step_and_maybe_reset(policy(td))
    saved_env, saved_td, saved_policy = env.state_dict(), td.clone(), policy_generator.get_state()
    ahead = []
    for _ in range(60):
        step, td = env.step_and_maybe_reset(policy(td))
        ahead.append(step["next"].exclude("world").clone())

    resumed = UAVEnv("random", 6, seed=99, **config)
    resumed.load_state_dict(saved_env)
    policy_generator.set_state(saved_policy)
    td = saved_td
    for expected in ahead:
        step, td = resumed.step_and_maybe_reset(policy(td))
        assert (step["next"].exclude("world") == expected).all()


# ------------------------------------------------------------------ static maps unchanged

GOLDEN_CASES = [("simple", "paper", {}), ("mixed", "sensor", {}), ("dense", "sensor_geodesic", {}),
                ("random", "sensor", {}), ("random", "paper", {}),
                # the whole-bounds field of 4fd1064 (a window reads the same near the layout, not 300 m off it)
                ("random", "sensor_geodesic", {"reward": {"shaping": "geodesic"}, "geodesic": {"window": False}}),
                ("mixed", "sensor", {"reward": {"shaping": "geodesic"}})]


@pytest.mark.parametrize(("map_name", "observation", "extra"), GOLDEN_CASES)
def test_static_maps_fly_as_before_the_world_moved_into_the_tensordict(map_name, observation, extra) -> None:
    """Rollouts recorded with commit 4fd1064 (env attributes, before ``world``): the same to 1e-4 m over
    200 steps and the same events (bit-identical on the machine that recorded them)."""
    from pathlib import Path

    golden = torch.load(Path(__file__).parent / "data/static_rollouts_4fd1064.pt", weights_only=True)
    expected = golden[f"{map_name}-{observation}-{bool(extra)}"]
    env = UAVEnv(map_name, 16, seed=3, observation=observation, **extra)
    generator = torch.Generator().manual_seed(0)

    def policy(td):
        td["action"] = torch.rand(16, 1, generator=generator) * 2 - 1
        return td

    rollout = env.rollout(200, policy, break_when_any_done=False)["next"]
    for key in ("position", "heading", "reward"):
        torch.testing.assert_close(rollout[key][:4], expected[key], atol=1e-4, rtol=0)
    torch.testing.assert_close(rollout["observation"][:4, :20], expected["observation"], atol=1e-4, rtol=0)
    for key in ("done", "collision", "success"):
        assert torch.equal(rollout[key][:4], expected[key]), key
