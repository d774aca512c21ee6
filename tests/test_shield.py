"""The lookahead shield: its viability test by hand, a right decision flown bit for bit, a wall avoided; the
refiner: it turns towards the goal, keeps the shield's safety, and replaces only rates it can beat by its slack."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import TransformedEnv

from tests.helpers import Constant
from uav_rl.env import UAVEnv, fields
from uav_rl.env.step import StepParams, World
from uav_rl.evaluation import run_episodes
from uav_rl.flight import flight_policy
from uav_rl.planners.shield import (
    REFINE_FIELD,
    SHIELDED_KEY,
    Lookahead,
    Refiner,
    Shield,
    ShieldedActions,
    rollouts,
    viable,
)


def wall_ahead(make_map) -> dict:
    """A circle on the straight line from the start (heading 0) to the goal: flying straight hits it."""
    return make_map(goal=[300.0, 0.0], circles=[[120.0, 0.0, 30.0]])


def test_viability_by_hand(make_map) -> None:
    # Heading +x at the origin, a circle of radius 12 at 40 m: its surface is 28 m ahead, inside two decisions.
    env = UAVEnv(make_map(circles=[[40.0, 0.0, 12.0]]), num_envs=1, seed=0, initial_heading=0.0)
    world = World.from_tensordict(env.reset()["world"])
    params = StepParams.of(env.config)
    here, heading, now = torch.zeros(1, 2), torch.zeros(1, 1), torch.zeros(1, 1)
    straight_then_left = torch.tensor([[0.0, 1.0]])
    # One decision: 15 m straight or a left arc, both clear.
    assert viable(here, heading, now, world, straight_then_left, torch.zeros(1), 1, params).tolist() == [[True, True]]
    # Two decisions, going straight on: straight twice reaches 30 m, into the circle; turning left first misses it
    # (after the arc the UAV is at (12.6, 6.9) heading 1 rad, and the next 15 m end 27 m from the centre).
    assert viable(here, heading, now, world, straight_then_left, torch.zeros(1), 2, params).tolist() == [[False, True]]
    # Straight now, then a hard turn: still a way out.
    assert viable(here, heading, now, world, straight_then_left, torch.tensor([-1.0, 0.0, 1.0]), 2,
                  params).tolist() == [[True, True]]


def test_a_right_decision_is_flown_bit_for_bit(make_map) -> None:
    spec = make_map(goal=[300.0, 0.0])

    def flown(policy_of):
        env = UAVEnv(spec, num_envs=3, seed=0, initial_heading=0.0)
        return run_episodes(env, policy_of(env))

    plain = flown(lambda env: Constant(0.0))
    shielded = flown(lambda env: Shield(Constant(0.0), env.config))
    assert plain.success.all() and shielded.success.all()
    assert torch.equal(torch.stack(plain.trajectories), torch.stack(shielded.trajectories))
    assert shielded.shielded.tolist() == [0, 0, 0] and plain.shielded is None
    assert shielded.metrics()["shield_rate"] == 0.0 and "shield_rate" not in plain.metrics()


def test_it_turns_a_policy_that_flies_straight_into_a_wall(make_map) -> None:
    spec = wall_ahead(make_map)
    plain = run_episodes(UAVEnv(spec, num_envs=2, seed=0, initial_heading=0.0), Constant(0.0))
    assert plain.collision.all()
    env = UAVEnv(spec, num_envs=2, seed=0, initial_heading=0.0)
    shielded = run_episodes(env, Shield(Constant(0.0), env.config))
    assert not shielded.collision.any() and not shielded.out_of_bounds.any()
    assert (shielded.shielded > 0).all()
    # Only the decisions near the wall were changed; they are yaw rates the UAV can fly.
    rates = torch.cat(shielded.yaw_rates)
    assert rates.abs().max() <= env.config.omega_max and (rates != 0).sum() == shielded.shielded.sum()


def test_the_shield_writes_the_action_and_its_flag(make_map) -> None:
    env = UAVEnv(wall_ahead(make_map), num_envs=4, seed=0, initial_heading=0.0)
    shield = Shield(Constant(0.0), env.config)
    td = shield(env.reset())
    assert td["action"].shape == (4, 1) and td[SHIELDED_KEY].shape == (4, 1) and td[SHIELDED_KEY].dtype == torch.bool
    assert SHIELDED_KEY in shield.out_keys and "world" in shield.in_keys
    with pytest.raises(ValueError, match="horizon"):
        Shield(Constant(0.0), env.config, horizon=0)


def test_it_sees_patrols_where_they_will_be(make_map) -> None:
    # A patrol crosses the straight line to the goal at x = 90 m at t = 6 s, when a UAV flying straight gets there.
    patrol = {"radius": 10.0, "speed": 10.0, "waypoints": [[90.0, -60.0], [90.0, 60.0]]}
    spec = make_map(goal=[300.0, 0.0], moving=[patrol])

    def flown(shield: bool):
        env = UAVEnv(spec, num_envs=2, seed=0, initial_heading=0.0, observed_moving=1)
        return run_episodes(env, Shield(Constant(0.0), env.config) if shield else Constant(0.0))

    plain, shielded = flown(False), flown(True)
    assert plain.moving_collision.all()
    assert not shielded.collision.any() and (shielded.shielded > 0).all()


def test_kept_rows_are_the_policys_and_changed_rows_pass_the_test() -> None:
    # Random layouts, random headings, a policy that turns a little: some rows are vetoed, most are not.
    env = UAVEnv("random", num_envs=64, seed=5, observation="sensor")
    policy = Constant(0.3)
    shield = Shield(policy, env.config)
    td = env.reset()
    params = StepParams.of(env.config)
    rates = torch.linspace(-env.config.omega_max, env.config.omega_max, 5)
    vetoed = 0
    for _ in range(12):
        bare = policy(td.clone())["action"]
        out = shield(td.clone())
        flagged = out[SHIELDED_KEY].squeeze(-1)
        assert torch.equal(out["action"][~flagged], bare[~flagged])
        if flagged.any():
            world = World.from_tensordict(out["world"])
            args = (out["position"], out["heading"], out["step_count"].float() * env.config.dt, world)
            assert viable(*args, out["action"], rates, shield.lookahead.horizon, params)[flagged].all()
            assert not viable(*args, bare, rates, shield.lookahead.horizon, params)[flagged].any()
        vetoed += int(flagged.sum())
        td = env.step(out)["next"]
    assert vetoed > 0


def test_inside_the_env_the_shields_rate_is_flown_and_the_policys_is_kept() -> None:
    # Training inside the shield: the base env flies the shield's yaw rate, the collected tensordict keeps the
    # policy's action (what PPO's log-prob is of), next gains the flag and the reward pays the penalty.
    base, policy = UAVEnv("random", num_envs=64, seed=5, observation="sensor"), Constant(0.3)
    env = TransformedEnv(base, ShieldedActions(base.config, penalty=-2.0))
    twin = UAVEnv("random", num_envs=64, seed=5, observation="sensor")  # the same layouts, stepped by hand
    lookahead = Lookahead(base.config)
    td, twin_td = env.reset(), twin.reset()
    assert not td[SHIELDED_KEY].any() and env.observation_spec[SHIELDED_KEY].dtype == torch.bool
    vetoed = 0
    for _ in range(12):
        td, twin_td = policy(td), policy(twin_td)
        flown, flagged = lookahead(twin_td)
        out = env.step(td)
        assert torch.equal(out["action"], torch.full_like(out["action"], 0.3))
        assert torch.equal(out["next", SHIELDED_KEY], flagged)
        twin_out = twin.step(twin_td.set("action", flown))
        assert torch.equal(out["next", "position"], twin_out["next", "position"])
        torch.testing.assert_close(out["next", "reward"], twin_out["next", "reward"] - 2.0 * flagged)
        vetoed += int(flagged.sum())
        td, twin_td = env.step_mdp(out), twin.step_mdp(twin_out)
    assert vetoed > 0


def open_field_env(make_map, heading: float, num_envs: int = 2) -> UAVEnv:
    """A goal 300 m along +x, no obstacles, the UAV starting at ``heading``; a sensor policy's env (no field)."""
    env = UAVEnv(make_map(goal=[300.0, 0.0]), num_envs=num_envs, seed=0, initial_heading=heading,
                 observation="sensor")
    assert env.layout_source.field is None
    return env


def refiner_of(env: UAVEnv, slack: float) -> Refiner:
    """The refiner over the fixed map of ``env``, on the field it plans on (as ``fly refine=true`` builds it)."""
    field = env.layout_source.planning_field(REFINE_FIELD)
    assert field.resolution == REFINE_FIELD.resolution
    return Refiner(env.config, lambda: field, slack=slack)


def test_the_refiner_turns_a_policy_that_flies_away_from_the_goal(make_map) -> None:
    # Heading +y with the goal along +x: flying straight leaves the bounds; the refiner turns right, to the goal.
    plain = run_episodes(open_field_env(make_map, heading=1.5708), Constant(0.0))
    assert not plain.success.any()
    env = open_field_env(make_map, heading=1.5708)
    refined = run_episodes(env, Shield(Constant(0.0), env.config, lookahead=refiner_of(env, slack=0.0)))
    assert refined.success.all()
    first = torch.stack([rates[0] for rates in refined.yaw_rates])
    assert (first < 0).all()  # a right (clockwise) turn first
    # About the bound (300 m) plus the quarter turn it has to fly: far from a detour.
    assert (refined.path_length < 360).all() and (refined.shielded > 0).all()


def test_with_a_large_slack_the_refiner_flies_a_safe_policy_bit_for_bit(make_map) -> None:
    plain = run_episodes(open_field_env(make_map, heading=0.0), Constant(0.0))
    env = open_field_env(make_map, heading=0.0)
    kept = run_episodes(env, Shield(Constant(0.0), env.config, lookahead=refiner_of(env, slack=1e6)))
    assert plain.success.all() and kept.shielded.tolist() == [0, 0]
    assert torch.equal(torch.stack(plain.trajectories), torch.stack(kept.trajectories))


def test_the_refiner_keeps_the_shields_safety(make_map) -> None:
    # Even a slack that keeps every safe policy decision cannot keep one that has no way out of the wall.
    env = UAVEnv(wall_ahead(make_map), num_envs=2, seed=0, initial_heading=0.0, observation="sensor")
    refined = run_episodes(env, Shield(Constant(0.0), env.config, lookahead=refiner_of(env, slack=1e6)))
    assert not refined.collision.any() and not refined.out_of_bounds.any() and (refined.shielded > 0).all()


def test_refined_rates_end_nearer_the_goal_than_the_policys() -> None:
    # Random layouts with their fields: wherever the refiner replaces a rate, the replacement's best safe
    # continuation ends at least `slack` m nearer the goal (flight plus the field left) than the policy's
    # (safe: over horizon + margin decisions; the cost: after horizon).
    env = UAVEnv("random", num_envs=32, seed=3, observation="sensor_geodesic")
    policy, slack = Constant(0.3), 3.0
    refiner = Refiner(env.config, lambda: env.layout_source.field, slack=slack)
    params, rates, _ = refiner.constants(torch.device("cpu"))
    td, changed = env.reset(), 0
    for _ in range(6):
        td = policy(td)
        flown, flagged = refiner(td)
        rows = flagged.squeeze(-1)
        if rows.any():
            candidates = torch.cat([td["action"], flown], dim=1)[rows]
            ahead = rollouts(td["position"][rows], td["heading"][rows], td["step_count"][rows].float() * env.config.dt,
                             World.from_tensordict(td["world"][rows]), candidates, rates,
                             refiner.horizon + refiner.margin, params, record=refiner.horizon)
            field = env.layout_source.field
            rows_field = field._replace(distance=field.distance[rows], origin=field.origin[rows])
            cap = env.config.geodesic.cap
            left = fields.sample(rows_field, ahead.position.flatten(1, 2), cap=cap).view_as(ahead.safe)
            step = env.config.speed * env.config.dt
            in_time = (ahead.arrived > 0) & (ahead.arrived <= refiner.horizon)
            cost = torch.where(in_time, ahead.arrived * step, refiner.horizon * step + left)
            cost = cost.masked_fill(~ahead.safe, torch.inf).amin(-1)
            assert (cost[:, 1] + slack < cost[:, 0]).all()
            changed += int(rows.sum())
        td = env.step(td.set("action", flown))["next"]
    assert changed > 0
    with pytest.raises(ValueError, match="slack"):
        Refiner(env.config, lambda: None, slack=-1.0)


def test_a_random_map_without_a_field_cannot_be_refined() -> None:
    with pytest.raises(ValueError, match="no geodesic field"):
        UAVEnv("random", num_envs=2, seed=0, observation="sensor").layout_source.planning_field(REFINE_FIELD)
    pool = UAVEnv("random", num_envs=2, seed=0, observation="sensor_geodesic").layout_source
    assert pool.planning_field(REFINE_FIELD) is pool.field  # a pool plans on its own, kept current


def test_a_margin_keeps_the_lookahead_that_much_further_from_the_obstacles(make_map) -> None:
    """A straight flight passing 5 m from a circle's surface: the bare shield lets it pass, a shield with a 7 m margin
    (planning for a 7 m body) turns it away (then flies straight on, as the policy asks), and the flight keeps at least
    ~7 m (the nominal model is exact here)."""
    spec = make_map(goal=[300.0, 0.0], circles=[[150.0, 35.0, 30.0]])
    bare_env = UAVEnv(spec, num_envs=1, seed=0, initial_heading=0.0, clearance=True)
    bare = run_episodes(bare_env, flight_policy(Constant(0.0), bare_env, shield=True))
    assert bool(bare.success[0]) and int(bare.shielded[0]) == 0
    assert float(bare.min_static_clearance[0]) == pytest.approx(5.0, abs=1e-3)
    env = UAVEnv(spec, num_envs=1, seed=0, initial_heading=0.0, clearance=True)
    policy = flight_policy(Constant(0.0), env, shield=True, margin=7.0)
    assert policy.config.uav_radius == 7.0 and env.config.uav_radius == 0.0  # the env's body is unchanged
    wide = run_episodes(env, policy)
    assert not bool(wide.collision[0]) and int(wide.shielded[0]) > 0
    assert float(wide.min_static_clearance[0]) >= 6.9
