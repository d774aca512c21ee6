"""The gymnasium adapter: the official checker, hand-worked episodes with their info, and rgb_array rendering."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uav_rl  # noqa: F401  registers UAVPathPlanning-v0
from uav_rl.gym import ENV_ID, UAVGymEnv

INFO_KEYS = {"success", "collision", "out_of_bounds", "moving_collision", "path_length", "position", "is_success"}


@pytest.mark.parametrize("observation", ["paper", "sensor"])
def test_gymnasium_checker_passes(observation):
    env = gymnasium.make(ENV_ID, map="mixed", observation=observation)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the unbounded Box draws a "probably too low/high" warning
        check_env(env.unwrapped)
    assert env.unwrapped.observation_space.shape == ((21,) if observation == "sensor" else (33,))


def test_spaces_follow_the_env():
    env = gymnasium.make(ENV_ID, map="dense", omega_max=0.5).unwrapped
    assert env.action_space.shape == (1,)
    assert float(env.action_space.low[0]) == -0.5 and float(env.action_space.high[0]) == 0.5
    assert env.observation_space.dtype == np.float32


def test_straight_into_the_east_bound_terminates_with_info():
    # Heading 0 on mixed: y = 0 clears every obstacle; x = 15 k first reaches x_high = 800 at k = 54 (810 m).
    env = gymnasium.make(ENV_ID, map="mixed", initial_heading=0.0)
    observation, info = env.reset(seed=0)
    assert set(info) == INFO_KEYS and info["path_length"] == 0.0
    assert observation.dtype == np.float32 and observation.shape == (33,)
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated):
        observation, reward, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        steps += 1
        assert isinstance(reward, float)
    assert (steps, terminated, truncated) == (54, True, False)
    assert info["out_of_bounds"] and not info["success"] and not info["collision"] and not info["is_success"]
    assert info["path_length"] == pytest.approx(810.0)
    np.testing.assert_allclose(info["position"], [810.0, 0.0], atol=1e-3)


def test_success_episode_reports_is_success():
    # Goal 100 m east: the 6th step's chord (75 -> 90) comes within 10 m of it.
    env = gymnasium.make(ENV_ID, map={"goal": [100.0, 0.0]}, initial_heading=0.0)
    env.reset(seed=1)
    rewards = []
    for _ in range(6):
        _, reward, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        rewards.append(reward)
    assert terminated and not truncated
    assert info["success"] and info["is_success"] and info["path_length"] == pytest.approx(90.0)
    # goal step: 10 + (30 - 6 / 2) + 10 / max(10, 12)
    assert rewards[-1] == pytest.approx(10 + 27 + 10 / 12, abs=1e-5)


def test_timeout_is_truncation():
    env = gymnasium.make(ENV_ID, map={"goal": [500.0, 500.0]}, initial_heading=0.0, max_steps=5)
    env.reset(seed=0)
    outcomes = [env.step(np.ones(1, dtype=np.float32))[2:4] for _ in range(5)]
    assert outcomes == [(False, False)] * 4 + [(False, True)]


def test_reset_seed_reproduces_the_initial_heading():
    env = gymnasium.make(ENV_ID, map="simple")
    first, _ = env.reset(seed=42)
    second, _ = env.reset(seed=42)
    third, _ = env.reset(seed=43)
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first, third)
    # paper observation: cos psi, sin psi at indices 3, 4 lie on the unit circle
    assert math.hypot(first[3], first[4]) == pytest.approx(1.0, abs=1e-6)


def test_step_before_reset_is_an_error():
    with pytest.raises(RuntimeError, match="reset"):
        UAVGymEnv("simple").step(np.zeros(1, dtype=np.float32))


def test_nan_action_is_rejected():
    env = gymnasium.make(ENV_ID, map="simple")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or Inf"):
        env.step(np.array([np.nan], dtype=np.float32))


def test_render_returns_an_rgb_frame_with_the_path():
    env = gymnasium.make(ENV_ID, map="mixed", render_mode="rgb_array", initial_heading=math.pi)
    env.reset(seed=0)
    before = env.render()
    for _ in range(8):
        env.step(np.zeros(1, dtype=np.float32))
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape == before.shape
    red = (frame[..., 0] > 200) & (frame[..., 1] < 60) & (frame[..., 2] < 60)
    red_before = (before[..., 0] > 200) & (before[..., 1] < 60) & (before[..., 2] < 60)
    assert red.sum() > red_before.sum() + 50  # the 120 m dashed path west adds red pixels


def test_no_render_mode_renders_nothing():
    env = UAVGymEnv("simple")
    env.reset(seed=0)
    assert env.render() is None
