"""UAVEnv: specs, hand-worked episodes (swept collision, grazed goal, bounds, timeout), observations, seeding."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from uav_rl.env import MAP_NAMES, UAVEnv, load_map
from uav_rl.env.geometry import obstacle_distance
from uav_rl.env.maps import obstacle_tensors

# ------------------------------------------------------------------ specs


@pytest.mark.parametrize("observation", ["paper", "sensor"])
@pytest.mark.parametrize("name", MAP_NAMES)
def test_check_env_specs(name, observation):
    env = UAVEnv(name, num_envs=3, seed=0, observation=observation)
    check_env_specs(env, seed=None)
    if observation == "sensor":  # distance, forward, left, cos, sin + 16 rays
        assert env.observation_spec["observation"].shape == (3, 21)


def test_specs_follow_the_design_contract():
    env = UAVEnv("mixed", num_envs=5, seed=0, omega_max=0.5)
    spec = env.observation_spec
    assert spec["position"].shape == (5, 2)
    for key in ("heading", "path_length"):
        assert spec[key].shape == (5, 1) and spec[key].dtype == torch.float32
    assert spec["step_count"].dtype == torch.int64
    for key in ("success", "collision", "out_of_bounds"):
        assert spec[key].shape == (5, 1) and spec[key].dtype == torch.bool
    for key in ("done", "terminated", "truncated"):
        assert env.full_done_spec[key].shape == (5, 1) and env.full_done_spec[key].dtype == torch.bool
    assert env.full_reward_spec["reward"].shape == (5, 1)
    action = env.full_action_spec["action"]
    assert action.shape == (5, 1)
    assert action.space.low.unique().tolist() == [-0.5] and action.space.high.unique().tolist() == [0.5]


def test_check_env_specs_with_reward_terms():
    check_env_specs(UAVEnv("mixed", num_envs=2, seed=0, reward_terms=True), seed=None)


@pytest.mark.parametrize(("name", "circles", "rectangles"), [("simple", 5, 0), ("mixed", 3, 4), ("dense", 17, 2)])
def test_paper_observation_size_counts_the_obstacles(name, circles, rectangles):
    # s = [s_p (x, y, v, cos, sin), s_o (3 per circle, 4 per padded rectangle slot), s_g (x, y, r)]
    env = UAVEnv(name, num_envs=1, seed=0)
    assert env.observation_size == 5 + 3 * circles + 4 * max(rectangles, 1) + 3


# ------------------------------------------------------------------ hand-worked episodes


def env_on(map_dict, **params):
    params.setdefault("initial_heading", 0.0)
    return UAVEnv(map_dict, num_envs=1, seed=0, **params)


def flags(steps, key):
    return [bool(step[key]) for step in steps]


@pytest.mark.parametrize("substeps", [1, 4])
def test_thin_wall_straddled_by_one_step_collides(make_map, fly, substeps):
    # A 1 m thick wall at 8 <= x <= 9; one 15 m step east goes from x = 0 to x = 15 (and the 4-chord samples
    # 3.75, 7.5, 11.25 are outside it too), so only the swept test can see it.
    wall = [8.0, -50.0, 9.0, 50.0]
    env = env_on(make_map(rectangles=[wall]), collision_substeps=substeps)
    circles, rectangles = obstacle_tensors([load_map(make_map(rectangles=[wall]))])
    samples = torch.tensor([[0.0, 0.0], [3.75, 0.0], [7.5, 0.0], [11.25, 0.0], [15.0, 0.0]])
    assert (obstacle_distance(samples[None], circles, rectangles) > 0).all()
    _, steps = fly(env, [0.0])
    torch.testing.assert_close(steps[0]["position"], torch.tensor([[15.0, 0.0]]))
    assert flags(steps, "collision") == [True]
    assert flags(steps, "terminated") == [True] and flags(steps, "done") == [True]
    assert flags(steps, "truncated") == [False] and flags(steps, "success") == [False]


@pytest.mark.parametrize("substeps", [1, 4])
def test_goal_grazed_between_samples_is_a_success(make_map, fly, substeps):
    # Goal (7, 10), radius 12: the start is sqrt(149) = 12.2 m away, the end (15, 0) sqrt(164) = 12.8 m, but
    # the chord y = 0 passes 10 m from the goal centre.
    env = env_on(make_map(goal=[7.0, 10.0]), collision_substeps=substeps)
    _, steps = fly(env, [0.0])
    assert flags(steps, "success") == [True] and flags(steps, "terminated") == [True]
    # r1 = 10, r3 = 30 - 1/2, a / max(d1, goal_radius) = 10 / sqrt(164)
    assert float(steps[0]["reward"]) == pytest.approx(10 + 29.5 + 10 / math.sqrt(164), abs=1e-5)


def test_goal_reached_in_an_earlier_chord_than_an_obstacle_wins(make_map, fly):
    # Chords of the first step: [0, 3.75], [3.75, 7.5], [7.5, 11.25], [11.25, 15] along y = 0.
    # Goal (20, 0), r 12: first within reach in chord 3 (x = 8 onwards). Disc (14, 0.5, 1): only chord 4.
    env = env_on(make_map(goal=[20.0, 0.0], circles=[[14.0, 0.5, 1.0]]))
    _, steps = fly(env, [0.0])
    assert flags(steps, "success") == [True] and flags(steps, "collision") == [False]


def test_obstacle_in_the_same_chord_as_the_goal_wins(make_map, fly):
    # Disc (10, 0.5, 1) is touched in chord 3, the same chord that first reaches the goal: conservative.
    env = env_on(make_map(goal=[20.0, 0.0], circles=[[10.0, 0.5, 1.0]]))
    _, steps = fly(env, [0.0])
    assert flags(steps, "collision") == [True] and flags(steps, "success") == [False]


def test_leaving_the_bounds_terminates(make_map, fly):
    # x >= -20: flying west the UAV is at -15 after one step (inside), -30 after two (out).
    env = env_on(make_map(bounds=[[-20.0, 600.0], [-50.0, 600.0]]), initial_heading=math.pi)
    _, steps = fly(env, [0.0, 0.0])
    assert flags(steps, "out_of_bounds") == [False, True]
    assert flags(steps, "terminated") == [False, True] and flags(steps, "truncated") == [False, False]
    assert flags(steps, "collision") == [False, False]


def test_reaching_a_bound_exactly_counts_as_out(make_map, fly):
    # Bounds are open (eq. 12: X_low < x < X_high): the second step ends on x = 30 = x_high.
    env = env_on(make_map(goal=[10.0, 40.0], bounds=[[-50.0, 30.0], [-50.0, 50.0]]))
    _, steps = fly(env, [0.0, 0.0])
    assert flags(steps, "out_of_bounds") == [False, True]


def test_timeout_truncates_without_terminating(make_map, fly):
    # Circling at omega = 1 stays within 30 m of the start; the goal (500, 500) is never reached.
    env = env_on(make_map(), max_steps=10)
    _, steps = fly(env, [1.0] * 10)
    assert flags(steps, "truncated") == [False] * 9 + [True]
    assert flags(steps, "done") == [False] * 9 + [True]
    assert not any(flags(steps, "terminated"))
    assert int(steps[-1]["step_count"]) == 10
    assert float(steps[-1]["path_length"]) == pytest.approx(150.0)
    centre = torch.tensor([0.0, 15.0])
    for step in steps:
        assert float(torch.linalg.vector_norm(step["position"][0] - centre)) == pytest.approx(15.0, abs=1.1e-2)


@pytest.mark.parametrize("integrator", ["rk4", "exact"])
def test_env_flies_straight_and_circles_like_the_kinematics(make_map, fly, integrator):
    _, steps = fly(env_on(make_map(), integrator=integrator), [0.0, 0.0, 0.0])
    assert torch.equal(steps[-1]["position"], torch.tensor([[45.0, 0.0]]))
    _, steps = fly(env_on(make_map(), integrator=integrator), [1.0] * 8)
    radius = torch.stack([torch.linalg.vector_norm(s["position"][0] - torch.tensor([0.0, 15.0])) for s in steps])
    assert (radius - 15.0).abs().max() < (1.1e-2 if integrator == "rk4" else 1e-4)


def test_goal_on_the_last_allowed_step_is_a_success_not_a_timeout(make_map, fly):
    # Goal (55, 0): entered on decision 3 (see test_reward), which is also max_steps.
    _, steps = fly(env_on(make_map(goal=[55.0, 0.0]), max_steps=3), [0.0, 0.0, 0.0])
    assert flags(steps, "success") == [False, False, True]
    assert flags(steps, "terminated")[-1] and not flags(steps, "truncated")[-1]


def test_speed_and_dt_are_honoured(make_map, fly):
    # 10 m/s for 0.5 s: 5 m per decision.
    _, steps = fly(env_on(make_map(), speed=10.0, dt=0.5), [0.0, 0.0])
    torch.testing.assert_close(steps[-1]["position"], torch.tensor([[10.0, 0.0]]))
    assert float(steps[-1]["path_length"]) == pytest.approx(10.0)
    # omega = 1 for 0.5 s turns by 0.5 rad
    _, steps = fly(env_on(make_map(), speed=10.0, dt=0.5), [1.0])
    assert float(steps[0]["heading"]) == pytest.approx(0.5, abs=1e-6)


def test_path_length_and_step_count_per_step(fly):
    env = UAVEnv("mixed", num_envs=2, seed=1, initial_heading=math.pi)  # west: nothing in the way for a while
    _, steps = fly(env, [0.0, 0.3, -0.3])
    assert [step["step_count"].tolist() for step in steps] == [[[1], [1]], [[2], [2]], [[3], [3]]]
    torch.testing.assert_close(steps[-1]["path_length"], torch.full((2, 1), 45.0))


# ------------------------------------------------------------------ actions


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_action_is_rejected(bad):
    env = UAVEnv("simple", num_envs=2, seed=0)
    state = env.reset()
    state["action"] = torch.tensor([[0.0], [bad]])
    with pytest.raises(ValueError, match=r"NaN or Inf"):
        env.step(state)


def test_actions_beyond_omega_max_are_clamped(fly):
    big, one = env_on("mixed"), env_on("mixed")
    _, clamped = fly(big, [1e30, -7.0, 3.0])
    _, bounded = fly(one, [1.0, -1.0, 1.0])
    for a, b in zip(clamped, bounded, strict=True):
        assert torch.equal(a["position"], b["position"]) and torch.equal(a["heading"], b["heading"])


FINITE = st.floats(allow_nan=False, allow_infinity=False, width=32)
PROPERTY_ENV = UAVEnv("dense", num_envs=2, seed=0, observation="sensor")
PROPERTY_ENV_PAPER = UAVEnv("mixed", num_envs=2, seed=0)


@settings(max_examples=50, deadline=None)
@given(actions=st.lists(st.tuples(FINITE, FINITE), min_size=1, max_size=12), paper=st.booleans())
def test_any_finite_action_sequence_keeps_everything_finite(actions, paper):
    env = PROPERTY_ENV_PAPER if paper else PROPERTY_ENV
    state = env.reset()
    for a0, a1 in actions:
        previous = state["position"].clone()
        state["action"] = torch.tensor([[a0], [a1]])
        out = env.step(state)["next"]
        for key in ("observation", "position", "heading", "reward", "path_length"):
            assert torch.isfinite(out[key]).all(), key
        assert ((out["heading"] >= 0) & (out["heading"].double() < 2 * math.pi)).all()
        # constant speed: one decision covers at most v * dt, and at least the chord of a full-rate turn
        step = torch.linalg.vector_norm(out["position"] - previous, dim=-1)
        assert (step <= 15.0 + 1e-3).all()
        assert (step >= 2 * 15.0 * math.sin(0.5) - 1e-2).all()
        state = out
        if bool(out["done"].any()):
            break


# ------------------------------------------------------------------ observations


def test_paper_observation_by_hand():
    spec = load_map("mixed")
    env = UAVEnv("mixed", num_envs=1, seed=0, initial_heading=math.pi / 2)
    observation = env.reset()["observation"][0]
    obstacles = [v / 300 for c in spec.circles for v in c] + [v / 300 for r in spec.rectangles for v in r]
    # [x, y] / 300, v / v, cos psi, sin psi (psi = 90 deg), obstacles / 300, [goal x, goal y, radius] / 300
    expected = torch.tensor([0.0, 0.0, 1.0, 0.0, 1.0, *obstacles, 250 / 300, 250 / 300, 12 / 300])
    torch.testing.assert_close(observation, expected, atol=1e-6, rtol=0)


def test_sensor_observation_by_hand():
    env = UAVEnv("mixed", num_envs=1, seed=0, initial_heading=0.0, observation="sensor")
    observation = env.reset()["observation"][0]
    # goal distance / 300, goal bearing in the body frame (forward, left) = 45 deg, cos psi, sin psi
    head = [math.hypot(250, 250) / 300, math.sqrt(0.5), math.sqrt(0.5), 1.0, 0.0]
    # Rays every 22.5 deg: east misses everything (150 m cap); 22.5 deg meets the box (20, 20, 70, 60) on
    # y = 20 at x = 20 / tan 22.5 = 48.28 -> 52.26 m; 45 deg its corner (20, 20) -> 28.28 m; 67.5 deg its face
    # x = 20 at 52.26 m; north reaches the box (-40, 150, 15, 200) at exactly 150 m.
    slant = 20 / math.sin(math.radians(22.5))
    rays = [150.0, slant, math.hypot(20, 20), slant, 150.0]
    torch.testing.assert_close(observation[:5], torch.tensor(head), atol=1e-5, rtol=0)
    torch.testing.assert_close(observation[5:10], torch.tensor(rays) / 150, atol=1e-4, rtol=0)


def test_sensor_bearing_turns_with_the_heading():
    # Heading 225 deg: the goal at 45 deg is straight behind: forward = -1, left = 0.
    env = UAVEnv("simple", num_envs=1, seed=0, initial_heading=math.radians(225), observation="sensor")
    observation = env.reset()["observation"][0]
    torch.testing.assert_close(observation[1:3], torch.tensor([-1.0, 0.0]), atol=1e-6, rtol=0)


# ------------------------------------------------------------------ seeding


def _scripted(td):
    return td.set("action", torch.sin(td["step_count"].float() * 0.7 + td["heading"]))


@pytest.mark.parametrize("name", ["dense", "random"])
def test_same_seed_same_episodes(name):
    rollouts = [
        UAVEnv(name, num_envs=3, seed=11, max_steps=12).rollout(30, policy=_scripted, break_when_any_done=False)
        for _ in range(2)
    ]
    assert rollouts[0]["next", "done"].sum() >= 6  # the comparison covers resets (and new random layouts)
    assert (rollouts[0] == rollouts[1]).all()


def test_set_seed_replays_and_other_seeds_differ():
    env = UAVEnv("random", num_envs=4, seed=3)
    first = env.reset()
    layout = env.layout(2)
    env.set_seed(3)
    again = env.reset()
    assert torch.equal(first["heading"], again["heading"]) and env.layout(2) == layout
    other = UAVEnv("random", num_envs=4, seed=4).reset()
    assert not torch.equal(first["heading"], other["heading"])
    assert (first["heading"] >= 0).all() and (first["heading"] < 2 * math.pi).all()


def test_headings_differ_between_envs_and_episodes():
    env = UAVEnv("simple", num_envs=8, seed=0)
    first, second = env.reset()["heading"], env.reset()["heading"]
    assert first.unique().numel() == 8
    assert not torch.equal(first, second)


@pytest.mark.parametrize(("given", "expected"), [(0.785, 0.785), (7.0, 7.0 - 2 * math.pi), (-1.0, 2 * math.pi - 1.0)])
def test_fixed_initial_heading_is_honoured_and_wrapped(given, expected):
    env = UAVEnv("mixed", num_envs=3, seed=0, initial_heading=given)
    for _ in range(2):
        torch.testing.assert_close(env.reset()["heading"], torch.full((3, 1), expected), atol=1e-6, rtol=0)


def test_partial_reset_leaves_other_envs_alone():
    env = UAVEnv("mixed", num_envs=3, seed=0)
    state = env.reset()
    state["action"] = torch.full((3, 1), 0.2)
    state = env.step_mdp(env.step(state))
    state["_reset"] = torch.tensor([[False], [True], [False]])
    reset = env.reset(state.clone())
    assert reset["step_count"].flatten().tolist() == [1, 0, 1]
    assert torch.equal(reset["position"][[0, 2]], state["position"][[0, 2]])
    torch.testing.assert_close(reset["position"][1], torch.zeros(2))


def test_reset_without_a_tensordict_and_with_an_empty_one():
    env = UAVEnv("simple", num_envs=2, seed=0)
    for out in (env.reset(), env.reset(TensorDict({}, batch_size=[2]))):
        assert out["step_count"].tolist() == [[0], [0]] and out["path_length"].tolist() == [[0.0], [0.0]]


# ------------------------------------------------------------------ device


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
@pytest.mark.parametrize("name", ["mixed", "random"])
def test_cuda_rollout(name):
    env = UAVEnv(name, num_envs=16, seed=0, device="cuda", observation="sensor")
    check_env_specs(env, seed=None)
    rollout = env.rollout(30, policy=_scripted, break_when_any_done=False)
    assert rollout["next", "observation"].is_cuda and rollout["next", "position"].is_cuda
    assert torch.isfinite(rollout["next", "observation"]).all()
    assert rollout["next", "done"].any()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_flies_like_the_cpu():
    # A fixed heading: the random draws come from device-specific generators.
    rollouts = [
        UAVEnv("mixed", num_envs=4, seed=0, device=device, initial_heading=0.3).rollout(
            10, policy=_scripted, break_when_any_done=False
        )
        for device in ("cuda", "cpu")
    ]
    torch.testing.assert_close(
        rollouts[0]["next", "position"].cpu(), rollouts[1]["next", "position"], atol=1e-3, rtol=0
    )
    assert torch.equal(rollouts[0]["next", "done"].cpu(), rollouts[1]["next", "done"])
