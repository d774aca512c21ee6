"""EnvConfig: defaults from Table 1, and every bad value rejected with a ValueError naming the field."""

from __future__ import annotations

import pytest

from uav_rl.env import EnvConfig, RandomMapConfig, RewardConfig, UAVEnv


def test_defaults_follow_the_paper():
    config = EnvConfig()
    assert (config.speed, config.omega_max, config.max_steps, config.integrator) == (15.0, 1.0, 200, "rk4")
    assert config.initial_heading is None  # drawn in [0, 2π) per episode (Table 1)
    assert isinstance(config.reward, RewardConfig) and isinstance(config.random, RandomMapConfig)


def test_nested_dicts_become_dataclasses():
    config = EnvConfig.from_kwargs({"reward": {"a": 3.0}, "random": {"clearance": 40.0}})
    assert config.reward.a == 3.0 and config.reward.c == 30.0
    assert config.random.clearance == 40.0


@pytest.mark.parametrize(
    ("params", "pattern"),
    [
        ({"spd": 15.0}, r"env: unknown parameter\(s\) \['spd'\]; allowed: \[.*'speed'"),
        ({"speed": -15.0}, r"speed=-15\.0: must be a finite number > 0"),
        ({"speed": 0}, r"speed=0: must be a finite number > 0"),
        ({"speed": "15"}, r"speed='15'"),
        ({"dt": float("inf")}, r"dt=inf"),
        ({"omega_max": float("nan")}, r"omega_max=nan"),
        ({"integrator": "euler"}, r"integrator='euler': must be one of \('rk4', 'exact'\)"),
        ({"observation": "pixels"}, r"observation='pixels': must be one of \('paper', 'sensor', 'sensor_geodesic'\)"),
        ({"max_steps": 0}, r"max_steps=0: must be an integer >= 1"),
        ({"max_steps": 20.5}, r"max_steps=20\.5"),
        ({"max_steps": True}, r"max_steps=True"),
        ({"n_rays": 0}, r"n_rays=0"),
        ({"collision_substeps": -1}, r"collision_substeps=-1"),
        ({"position_scale": 0.0}, r"position_scale=0\.0"),
        ({"ray_range": -5.0}, r"ray_range=-5\.0"),
        ({"initial_heading": float("nan")}, r"initial_heading=nan: must be a finite float or null"),
        ({"reward": {"bonus": 1.0}}, r"reward: unknown parameter\(s\) \['bonus'\]"),
        ({"reward": {"d_obs": 0.0}}, r"reward\.d_obs=0\.0"),
        ({"reward": {"c": float("inf")}}, r"reward\.c=inf: must be a finite float"),
        ({"random": {"cells": 3}}, r"random: unknown parameter\(s\) \['cells'\]"),
    ],
)
def test_bad_values_name_the_field(params, pattern):
    with pytest.raises(ValueError, match=pattern):
        EnvConfig.from_kwargs(params)
    with pytest.raises(ValueError, match=pattern):  # the env's keywords take the same path
        UAVEnv("simple", num_envs=1, **params)


def test_keywords_override_a_given_config_and_are_checked():
    env = UAVEnv("simple", num_envs=1, config=EnvConfig(speed=10.0), dt=0.5)
    assert (env.config.speed, env.config.dt) == (10.0, 0.5)
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['spd'\]"):
        UAVEnv("simple", num_envs=1, config=EnvConfig(), spd=3.0)
    with pytest.raises(ValueError, match=r"speed=-3\.0"):
        UAVEnv("simple", num_envs=1, config=EnvConfig(), speed=-3.0)


@pytest.mark.parametrize("num_envs", [0, -2, 1.5])
def test_num_envs_must_be_a_positive_integer(num_envs):
    with pytest.raises(ValueError, match=rf"num_envs={num_envs!r}"):
        UAVEnv("simple", num_envs=num_envs)


@pytest.mark.parametrize(
    ("random", "field"),
    [
        ({"num_circles": [5, 2]}, "random.num_circles"),
        ({"num_rectangles": [-1, 2]}, "random.num_rectangles"),
        ({"circle_radius": [0.0, 10.0]}, "random.circle_radius"),
        ({"goal_distance": [300.0, 200.0]}, "random.goal_distance"),
        ({"grid_cell": 0.0}, "random.grid_cell"),
        ({"clearance": -5.0}, "random.clearance"),
        ({"max_tries": 0}, "random.max_tries"),
    ],
)
def test_random_map_ranges_are_validated(random: dict, field: str) -> None:
    with pytest.raises(ValueError, match=rf"^{field}="):
        EnvConfig(random=random)
