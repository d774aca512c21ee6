"""The heuristic reward of eq. (11)-(14): the pure function case by case, then the same numbers via env.step."""

from __future__ import annotations

import pytest
import torch
from tensordict.nn import TensorDictModule

from uav_rl.env import RewardConfig, UAVEnv
from uav_rl.env.reward import heuristic_reward

PARAMS = RewardConfig()  # goal_bonus 10, near_obstacle -1, not_closer -1, d_obs 10, oob -30, c 30, a 10, crash -30


def reward(
    *,
    d1,
    d1_previous,
    d2=100.0,
    goal=False,
    out=False,
    crash=False,
    decisions=1,
    goal_radius=12.0,
    params=PARAMS,
):
    def column(value, dtype=torch.float32):
        return torch.tensor([[value]], dtype=dtype)

    return heuristic_reward(
        goal_distance=column(d1),
        previous_goal_distance=column(d1_previous),
        obstacle_distance=column(d2),
        reached_goal=column(goal, torch.bool),
        out_of_bounds=column(out, torch.bool),
        collided=column(crash, torch.bool),
        decisions=column(decisions, torch.int64),
        goal_radius=goal_radius,
        params=params,
    )


def values(terms) -> dict[str, float]:
    """The paper's terms and the total; the shaping term of the paper's reward is always exactly 0."""
    named = {name: float(value) for name, value in terms._asdict().items()}
    assert named.pop("shaping") == 0.0
    assert named.pop("step") == 0.0
    return named | {"total": float(terms.total)}


# ------------------------------------------------------------------ the pure function


def test_closer_gives_zero_r1_and_the_distance_shaping():
    # r1 = 0 (d1 fell 100 -> 85); a / d1 = 10 / 85.
    assert values(reward(d1=85.0, d1_previous=100.0)) == pytest.approx(
        {"r1": 0.0, "r2": 0.0, "r3": 0.0, "distance": 10 / 85, "collision": 0.0, "total": 10 / 85}
    )


@pytest.mark.parametrize("d1", [115.0, 100.0])  # farther, and equal (eq. 11: d1(t) >= d1(t-1))
def test_not_closer_costs_one(d1):
    got = values(reward(d1=d1, d1_previous=100.0))
    assert got["r1"] == -1.0
    assert got["total"] == pytest.approx(-1 + 10 / d1)


def test_near_an_obstacle_costs_one_even_when_closer():
    got = values(reward(d1=85.0, d1_previous=100.0, d2=5.0))
    assert got["r1"] == -1.0
    assert got["total"] == pytest.approx(-1 + 10 / 85)
    # exactly at d_obs is not "closer than d_obs"
    assert values(reward(d1=85.0, d1_previous=100.0, d2=10.0))["r1"] == 0.0


def test_goal_step_adds_bonus_and_range_term_and_floors_d1_at_goal_radius():
    # Entered the goal on decision 7 with d1 = 5 < goal_radius: r1 = 10, r3 = c - L_step / 2 = 30 - 3.5,
    # a / max(d1, goal_radius) = 10 / 12; the goal case wins over "near an obstacle" (d2 = 3).
    got = values(reward(d1=5.0, d1_previous=20.0, d2=3.0, goal=True, decisions=7))
    assert got == pytest.approx(
        {"r1": 10.0, "r2": 0.0, "r3": 26.5, "distance": 10 / 12, "collision": 0.0, "total": 10 + 26.5 + 10 / 12}
    )


def test_range_term_falls_by_half_per_decision():
    r3 = [values(reward(d1=5.0, d1_previous=20.0, goal=True, decisions=k))["r3"] for k in (1, 2, 60, 200)]
    assert r3 == [29.5, 29.0, 0.0, -70.0]


def test_out_of_bounds_penalty():
    got = values(reward(d1=700.0, d1_previous=690.0, out=True))
    assert got["r2"] == -30.0
    assert got["total"] == pytest.approx(-30 - 1 + 10 / 700)


def test_collision_penalty_with_the_proximity_term():
    # Inside the obstacle at the end of the step (d2 = -2 < d_obs): r1 = -1, plus the crash -30.
    got = values(reward(d1=200.0, d1_previous=215.0, d2=-2.0, crash=True))
    assert got["collision"] == -30.0
    assert got["r1"] == -1.0
    assert got["total"] == pytest.approx(-31 + 10 / 200)


def test_constants_come_from_the_config():
    params = RewardConfig(goal_bonus=5.0, c=100.0, a=2.0, collision_penalty=-7.0)
    got = values(reward(d1=1.0, d1_previous=20.0, goal=True, decisions=10, goal_radius=4.0, params=params))
    assert got["total"] == pytest.approx(5 + (100 - 5) + 2 / 4)
    assert values(reward(d1=50.0, d1_previous=60.0, crash=True, params=params))["collision"] == -7.0


def test_batched_rows_are_independent():
    terms = heuristic_reward(
        goal_distance=torch.tensor([[85.0], [115.0], [5.0]]),
        previous_goal_distance=torch.tensor([[100.0], [100.0], [20.0]]),
        obstacle_distance=torch.tensor([[100.0], [100.0], [100.0]]),
        reached_goal=torch.tensor([[False], [False], [True]]),
        out_of_bounds=torch.zeros(3, 1, dtype=torch.bool),
        collided=torch.zeros(3, 1, dtype=torch.bool),
        decisions=torch.tensor([[1], [1], [3]]),
        goal_radius=torch.full((1, 1), 12.0),
        params=PARAMS,
    )
    torch.testing.assert_close(terms.total, torch.tensor([[10 / 85], [-1 + 10 / 115], [10 + 28.5 + 10 / 12]]))


# ------------------------------------------------------------------ through env.step


def env_on(map_dict, *, heading, **params):
    return UAVEnv(map_dict, num_envs=1, seed=0, initial_heading=heading, reward_terms=True, **params)


def step_rewards(fly, env, actions):
    _, steps = fly(env, actions)
    return [float(step["reward"]) for step in steps], steps


def test_env_reward_closer_and_not_closer(make_map, fly):
    goal_east = make_map(goal=[100.0, 0.0])
    # East: (15, 0), d1 = 85 < 100.
    rewards, _ = step_rewards(fly, env_on(goal_east, heading=0.0), [0.0])
    assert rewards == pytest.approx([10 / 85])
    # West: (-15, 0), d1 = 115 >= 100.
    rewards, _ = step_rewards(fly, env_on(goal_east, heading=3.141592653589793), [0.0])
    assert rewards == pytest.approx([-1 + 10 / 115], abs=1e-5)


def test_env_reward_near_obstacle(make_map, fly):
    # A disc of radius 25 around (15, 30): 5 m from the end point (15, 0), never touched by the chord.
    spec = make_map(goal=[100.0, 0.0], circles=[[15.0, 30.0, 25.0]])
    rewards, steps = step_rewards(fly, env_on(spec, heading=0.0), [0.0])
    assert rewards == pytest.approx([-1 + 10 / 85])
    assert float(steps[0]["reward_terms", "r1"]) == -1.0
    assert not bool(steps[0]["collision"])


def test_env_reward_goal_step(make_map, fly):
    # Goal (55, 0), radius 12: ends at 15 (d1 40), 30 (d1 25), 45 (d1 10 -> entered on decision 3).
    rewards, steps = step_rewards(fly, env_on(make_map(goal=[55.0, 0.0]), heading=0.0), [0.0, 0.0, 0.0])
    assert rewards == pytest.approx([10 / 40, 10 / 25, 10 + (30 - 3 / 2) + 10 / 12])
    assert [bool(s["success"]) for s in steps] == [False, False, True]
    assert bool(steps[-1]["terminated"]) and bool(steps[-1]["done"])
    assert float(steps[-1]["reward_terms", "r3"]) == 28.5


def test_env_reward_collision(make_map, fly):
    # Disc (38, 0, 10): the second chord (15 -> 30) reaches its surface at x = 28; end point (30, 0) is
    # 2 m inside, so r1 = -1 (d2 < d_obs), plus the crash penalty, plus a / d1 = 10 / 70.
    spec = make_map(goal=[100.0, 0.0], circles=[[38.0, 0.0, 10.0]])
    rewards, steps = step_rewards(fly, env_on(spec, heading=0.0), [0.0, 0.0])
    # step 1 ends at (15, 0): 13 m from the surface, closer to the goal: 10 / 85.
    assert rewards == pytest.approx([10 / 85, -1 - 30 + 10 / 70])
    assert [bool(s["collision"]) for s in steps] == [False, True]


def test_env_reward_out_of_bounds(make_map, fly):
    # Bounds x >= -20: flying west, (-15, 0) is inside, (-30, 0) is out on decision 2.
    spec = make_map(goal=[100.0, 0.0], bounds=[[-20.0, 200.0], [-50.0, 50.0]])
    rewards, steps = step_rewards(fly, env_on(spec, heading=3.141592653589793), [0.0, 0.0])
    assert rewards == pytest.approx([-1 + 10 / 115, -1 - 30 + 10 / 130], abs=1e-5)
    assert [bool(s["out_of_bounds"]) for s in steps] == [False, True]


def test_env_reward_terms_sum_to_the_reward(fly):
    env = UAVEnv("dense", num_envs=8, seed=3, reward_terms=True)
    _, steps = fly(env, [0.5, -0.5, 1.0, 0.0, 0.3])
    for step in steps:
        total = sum(step["reward_terms", name] for name in ("r1", "r2", "r3", "distance", "collision"))
        torch.testing.assert_close(total, step["reward"])


def test_step_cost_charges_every_decision_and_leaves_the_paper_terms() -> None:
    """reward.step_cost = -0.5: on the same flight each step's reward is 0.5 lower, the paper's terms equal."""

    def flown(step_cost: float):
        env = UAVEnv("dense", 6, seed=3, reward_terms=True, reward={"step_cost": step_cost})
        steer = TensorDictModule(lambda step: 0.3 * torch.sin(0.2 * step.float() + torch.arange(6.0)[:, None]),
                                 in_keys=["step_count"], out_keys=["action"])
        return env.rollout(60, steer, break_when_any_done=False)

    base, charged = flown(0.0), flown(-0.5)
    torch.testing.assert_close(charged["next", "position"], base["next", "position"])
    assert base["next", "done"].any()  # the terminal steps are charged too
    for term in ("r1", "r2", "r3", "distance", "collision", "shaping"):
        torch.testing.assert_close(charged["next", "reward_terms", term], base["next", "reward_terms", term])
    assert (base["next", "reward_terms", "step"] == 0).all()
    assert (charged["next", "reward_terms", "step"] == -0.5).all()
    torch.testing.assert_close(charged["next", "reward"], base["next", "reward"] - 0.5)


@pytest.mark.parametrize("cost", [0.1, float("nan")])
def test_step_cost_must_be_finite_and_not_positive(cost: float) -> None:
    with pytest.raises(ValueError, match=r"^reward.step_cost="):
        UAVEnv("mixed", 1, reward={"step_cost": cost})


@pytest.mark.parametrize("shaping", ["none", "geodesic"])
def test_reward_scale_multiplies_every_term_on_the_same_trajectory(shaping: str) -> None:
    """reward.scale = 10: each term (and the total) is 10x scale 1's, step for step, on the same flight."""

    def flown(scale: float):
        env = UAVEnv("mixed", 6, seed=3, reward_terms=True, reward={"scale": scale, "shaping": shaping})
        # A fixed yaw-rate schedule per UAV: the flight cannot depend on the reward.
        steer = TensorDictModule(lambda step: 0.3 * torch.sin(0.2 * step.float() + torch.arange(6.0)[:, None]),
                                 in_keys=["step_count"], out_keys=["action"])
        return env.rollout(60, steer, break_when_any_done=False)

    base, scaled = flown(1.0), flown(10.0)
    torch.testing.assert_close(scaled["next", "position"], base["next", "position"])
    assert base["next", "done"].any()  # the goal, collision and bounds terms take part
    for term in ("r1", "r2", "r3", "distance", "collision", "shaping", "step"):
        torch.testing.assert_close(scaled["next", "reward_terms", term], 10 * base["next", "reward_terms", term])
    torch.testing.assert_close(scaled["next", "reward"], 10 * base["next", "reward"])


@pytest.mark.parametrize("scale", [0.0, -1.0, float("inf"), float("nan")])
def test_reward_scale_must_be_finite_and_positive(scale: float) -> None:
    with pytest.raises(ValueError, match=r"^reward.scale=.*must be a finite number > 0"):
        UAVEnv("mixed", 1, reward={"scale": scale})
