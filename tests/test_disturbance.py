"""``env.disturbance`` (issue #35): wind drifts the flight by w·dt (the swept test flies the drifted path), beam
noise and dropout keep the observation's shape and bounds, a delay flies the command of ``delay`` decisions ago,
the same seed flies the same disturbed episode, the shield predicts with the nominal model, and bad values are
refused in one line naming the field (the config and the command lines)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import pytest
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

import uav_rl
from tests.helpers import Constant, make_config
from tests.test_hostile_cli import assert_one_line, case, run_children
from uav_rl import benchmark as benchmark_app
from uav_rl import fly as fly_app
from uav_rl.build import make_training_env
from uav_rl.checkpoint import load_policy
from uav_rl.config import BenchmarkConfig, ConfigError, FlyConfig
from uav_rl.config.apps import DisturbanceOverrides, FlownEnvConfig
from uav_rl.env import EnvConfig, UAVEnv
from uav_rl.env.disturbance import MEASURED_DRIFT, Disturbance, draw_decision, draw_wind, perturb_rays
from uav_rl.env.dynamics import arc_points, integrate
from uav_rl.env.step import StepParams, World, swept_events
from uav_rl.evaluation import run_episodes
from uav_rl.flight import flown_policy, make_env
from uav_rl.planners.hybrid_astar import search_params
from uav_rl.planners.shield import Lookahead, ShieldedActions, rollouts

SPEED, DT = 15.0, 1.0
RAYS = slice(5, 21)  # the sensor observation's 16 rays / ray_range
# A circle of radius 3 on the path a 5 m/s crosswind (+y) blows a UAV heading +x onto: (0, 0) -> (15, 5) -> (30, 10)
# passes its centre (22.5, 7.5) mid-chord, while both ends of the second step stay 7.9 m from it. Without wind the
# UAV flies y = 0 and passes 7.5 m away.
BLOWN_INTO = [22.5, 7.5, 3.0]



class Steering(TensorDictModuleBase):
    """A fixed policy that reads the whole observation, rays included (so noise changes what it does)."""

    def __init__(self, width: int) -> None:
        super().__init__()
        self.in_keys, self.out_keys = ["observation"], ["action"]
        self.weights = torch.linspace(-1.0, 1.0, width).unsqueeze(-1)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        return td.set("action", torch.tanh(td.get("observation") @ self.weights))


# ------------------------------------------------------------------ kinematics


@pytest.mark.parametrize("integrator", ["rk4", "exact"])
def test_a_wind_along_the_heading_adds_w_dt_to_the_step(integrator: str) -> None:
    # Heading +x, straight, 15 m/s, a 5 m/s tailwind: 15 + 5 = 20 m in one second, exactly.
    position, heading = integrate(torch.zeros(1, 2), torch.zeros(1, 1), torch.zeros(1, 1), speed=SPEED, dt=DT,
                                  integrator=integrator, drift=torch.tensor([[5.0, 0.0]]))
    assert position.tolist() == [[20.0, 0.0]] and heading.tolist() == [[0.0]]


@pytest.mark.parametrize("integrator", ["rk4", "exact"])
def test_a_crosswind_moves_a_straight_flight_sideways_by_w_dt(integrator: str) -> None:
    position, _ = integrate(torch.zeros(1, 2), torch.zeros(1, 1), torch.zeros(1, 1), speed=SPEED, dt=2.0,
                            integrator=integrator, drift=torch.tensor([[0.0, -4.0]]))
    assert position.tolist() == [[30.0, -8.0]]


@pytest.mark.parametrize("integrator", ["rk4", "exact"])
def test_on_a_turn_the_wind_adds_drift_times_dt_and_leaves_the_heading(integrator: str) -> None:
    start, psi, omega = torch.tensor([[3.0, -2.0]]), torch.tensor([[0.4]]), torch.tensor([[0.8]])
    drift = torch.tensor([[-2.5, 1.5]])
    calm = integrate(start, psi, omega, speed=SPEED, dt=DT, integrator=integrator)
    windy = integrate(start, psi, omega, speed=SPEED, dt=DT, integrator=integrator, drift=drift)
    torch.testing.assert_close(windy[0] - calm[0], drift * DT, atol=1e-5, rtol=0)
    assert torch.equal(windy[1], calm[1])


def test_the_chord_points_are_carried_by_the_drift() -> None:
    times = torch.tensor([0.25, 0.5, 1.0])
    calm = arc_points(torch.zeros(1, 2), torch.zeros(1, 1), torch.ones(1, 1), speed=SPEED, times=times)
    windy = arc_points(torch.zeros(1, 2), torch.zeros(1, 1), torch.ones(1, 1), speed=SPEED, times=times,
                       drift=torch.tensor([[2.0, -1.0]]))
    torch.testing.assert_close(windy - calm, torch.tensor([[[0.5, -0.25], [1.0, -0.5], [2.0, -1.0]]]))


def test_the_swept_test_flies_the_drifted_chords(make_map) -> None:
    # From the origin heading +x with a 10 m/s wind along +y, the step is the straight line to (15, 10): its middle
    # (7.5, 5) is the centre of a circle of radius 2, 9 m from both ends. Chords that ignored the drift, joined to
    # the drifted end ((0, 0), (3.75, 0), (7.5, 0), (11.25, 0), (15, 10)), pass 5 m from the centre and miss it.
    env = UAVEnv(make_map(circles=[[7.5, 5.0, 2.0]]), num_envs=1, seed=0, initial_heading=0.0)
    world, params = World.from_tensordict(env.reset()["world"]), StepParams.of(env.config)
    here, heading, omega, wind = torch.zeros(1, 2), torch.zeros(1, 1), torch.zeros(1, 1), torch.tensor([[0.0, 10.0]])
    end, _ = integrate(here, heading, omega, speed=SPEED, dt=DT, drift=wind)
    assert end.tolist() == [[15.0, 10.0]]

    def hits(drift: torch.Tensor | None) -> bool:
        return bool(swept_events(here, heading, omega, end, torch.zeros(1, 1), world, speed=SPEED,
                                 substep_times=params.substep_times, chord=DT / 4, drift=drift).collision)

    assert hits(wind) and not hits(None)


def test_a_uav_blown_into_a_circle_it_would_miss_collides(make_map, fly) -> None:
    spec = make_map(circles=[BLOWN_INTO])
    calm = UAVEnv(spec, num_envs=1, seed=0, initial_heading=0.0)
    windy = UAVEnv(spec, num_envs=1, seed=0, initial_heading=0.0, disturbance={"wind": 5.0})
    assert not any(bool(step["collision"]) for step in fly(calm, [0.0, 0.0, 0.0])[1])
    td = windy.reset()
    td["wind"] = torch.tensor([[0.0, 5.0]])  # the drawn direction replaced by the one the circle was put for
    outcomes = []
    for _ in range(2):
        td["action"] = torch.zeros(1, 1)
        td = windy.step(td)["next"]
        outcomes.append((td["position"].tolist(), bool(td["collision"])))
    assert outcomes == [([[15.0, 5.0]], False), ([[30.0, 10.0]], True)]


def test_the_env_flies_the_episodes_wind_and_keeps_it_over_the_episode(make_map) -> None:
    env = UAVEnv(make_map(), num_envs=6, seed=3, initial_heading=0.0, max_steps=3, disturbance={"wind": 5.0})
    td = env.rollout(7, Constant(0.0), break_when_any_done=False)
    wind = td["wind"]  # [N, T, 2]
    torch.testing.assert_close(torch.linalg.vector_norm(wind, dim=-1), torch.full((6, 7), 5.0))
    # Each step's displacement: 15 m along the heading (+x) plus the wind's 5 m.
    moved = td["next", "position"] - td["position"]
    torch.testing.assert_close(moved, torch.tensor([SPEED, 0.0]) + wind * DT, atol=1e-5, rtol=0)
    # The same wind within an episode (steps 0-2, 3-5), a new one after each reset.
    assert torch.equal(wind[:, :3], wind[:, :1].expand(-1, 3, -1))
    assert torch.equal(wind[:, 3:6], wind[:, 3:4].expand(-1, 3, -1))
    assert not torch.isclose(wind[:, 0], wind[:, 3]).all(-1).any()


def test_a_partial_reset_draws_a_new_wind_and_an_empty_queue_for_the_reset_rows_only(make_map) -> None:
    env = UAVEnv(make_map(), num_envs=4, seed=0, disturbance={"wind": 5.0, "delay": 2})
    td = env.reset()
    for rate in (0.5, -0.25):
        td["action"] = torch.full((4, 1), rate)
        td = env.step(td)["next"]
    before = td.clone()
    td["_reset"] = torch.tensor([[True], [False], [True], [False]])
    after = env.reset(td)
    kept, reset = [1, 3], [0, 2]
    assert torch.equal(after["wind"][kept], before["wind"][kept])
    assert torch.equal(after["action_queue"][kept], torch.tensor([[0.5, -0.25], [0.5, -0.25]]))
    assert not torch.isclose(after["wind"][reset], before["wind"][reset]).all(-1).any()
    torch.testing.assert_close(torch.linalg.vector_norm(after["wind"], dim=-1), torch.full((4,), 5.0))
    assert after["action_queue"][reset].tolist() == [[0.0, 0.0], [0.0, 0.0]]


def test_gusts_add_at_most_gust_to_the_steady_wind() -> None:
    config = EnvConfig(disturbance={"wind": 5.0, "gust": 2.0}).disturbance
    wind = torch.tensor([[5.0, 0.0]]).expand(4000, 2)
    drift = draw_decision(config, wind, 4000, 16, torch.Generator().manual_seed(0), "cpu").drift
    assert drift is not None
    gust = torch.linalg.vector_norm(drift - wind, dim=-1)
    assert 1.9 < gust.max() <= 2.0 + 1e-6 and gust.min() < 0.1
    assert abs(float(gust.mean()) - 1.0) < 0.05  # magnitude uniform in [0, 2]: mean 1
    # Uniform direction: the mean gust vector is near 0 (std of the mean ~ 1.15 / sqrt(2 * 4000) ~ 0.013).
    assert torch.linalg.vector_norm((drift - wind).mean(0)) < 0.06


# ------------------------------------------------------------------ range finder


def test_noise_and_dropout_keep_the_observations_shape_and_bounds() -> None:
    calm = UAVEnv("dense", num_envs=8, seed=0, observation="sensor", initial_heading=0.5)
    noisy = UAVEnv("dense", num_envs=8, seed=0, observation="sensor", initial_heading=0.5,
                   disturbance={"range_noise": 40.0, "dropout": 0.3})
    assert noisy.observation_spec["observation"] == calm.observation_spec["observation"]
    a, b = (env.rollout(20, Constant(0.3), break_when_any_done=False) for env in (calm, noisy))
    assert a["observation"].shape == b["observation"].shape == (8, 20, 21)
    rays = b["next", "observation"][..., RAYS]
    assert rays.min() >= 0.0 and rays.max() <= 1.0 and not torch.equal(rays, a["next", "observation"][..., RAYS])
    assert (rays == 1.0).float().mean() > 0.3  # dropped beams read max range (and some beams saw nothing anyway)
    # Only the observation sees it: the true world's flight is the nominal one.
    assert torch.equal(a["next", "position"], b["next", "position"])
    assert torch.equal(a["next", "observation"][..., :5], b["next", "observation"][..., :5])


def test_noisy_rays_are_clamped_to_the_range_and_dropped_beams_read_it() -> None:
    rays = torch.tensor([[10.0, 149.0, 0.5, 80.0]])
    noise = torch.tensor([[-20.0, 5.0, 0.25, -1.0]])
    dropped = torch.tensor([[False, False, False, True]])
    assert perturb_rays(rays, Disturbance(ray_noise=noise, ray_dropout=dropped), 150.0).tolist() == [[0.0, 150.0, 0.75,
                                                                                                      150.0]]
    assert perturb_rays(rays, None, 150.0) is rays


def test_dropout_one_gives_every_ray_at_max_range() -> None:
    env = UAVEnv("dense", num_envs=4, seed=0, observation="sensor", disturbance={"dropout": 1.0})
    td = env.rollout(10, Constant(0.0), break_when_any_done=False)
    assert torch.equal(td["observation"][..., RAYS], torch.ones(4, 10, 16))
    assert torch.equal(td["next", "observation"][..., RAYS], torch.ones(4, 10, 16))
    state = td[:, -1]["next"].clone()
    state["_reset"] = torch.tensor([[True], [False], [False], [True]])  # a partial reset observes its rows only
    assert torch.equal(env.reset(state)["observation"][..., RAYS], torch.ones(4, 16))


# ------------------------------------------------------------------ delay


def test_a_delay_of_one_flies_the_previous_command(make_map, fly) -> None:
    env = UAVEnv(make_map(), num_envs=1, seed=0, initial_heading=0.0, disturbance={"delay": 1})
    first, steps = fly(env, [1.0, 0.5, -1.0, 0.0])
    # Flown: 0 (the straight start), then 1, 0.5 and -1 rad/s: headings 0, 1, 1.5, 0.5 rad.
    torch.testing.assert_close(torch.cat([s["heading"] for s in steps]).flatten(), torch.tensor([0.0, 1.0, 1.5, 0.5]))
    assert first["action_queue"].tolist() == [[0.0]] and steps[-1]["action_queue"].tolist() == [[0.0]]


def test_a_delay_of_two_starts_straight_and_restarts_straight_after_a_reset(make_map) -> None:
    env = UAVEnv(make_map(), num_envs=1, seed=0, initial_heading=0.0, max_steps=3, disturbance={"delay": 2})
    td = env.rollout(6, Constant(1.0), break_when_any_done=False)
    # Each 3-decision episode flies 0, 0, 1 rad/s: headings 0, 0, 1 rad, twice.
    torch.testing.assert_close(td["next", "heading"].flatten(), torch.tensor([0.0, 0.0, 1.0, 0.0, 0.0, 1.0]))
    assert td["action_queue"][0, 3].tolist() == [0.0, 0.0]  # the queue starts empty at the second episode


def test_default_knobs_add_no_keys_and_draw_nothing(make_map) -> None:
    plain = UAVEnv("mixed", num_envs=3, seed=5, observation="sensor")
    zeros = UAVEnv("mixed", num_envs=3, seed=5, observation="sensor",
                   disturbance={"wind": 0.0, "gust": 0.0, "range_noise": 0.0, "dropout": 0.0, "delay": 0})
    a, b = (env.rollout(30, Steering(21), break_when_any_done=False) for env in (plain, zeros))
    assert "wind" not in a.keys() and "action_queue" not in a.keys()
    assert (a == b).all()
    assert torch.equal(plain._generator.get_state(), zeros._generator.get_state())


# ------------------------------------------------------------------ seeds and the shield


def test_the_same_seed_flies_the_same_disturbed_episodes() -> None:
    knobs = {"wind": 5.0, "gust": 2.0, "range_noise": 1.0, "dropout": 0.1, "delay": 1}

    def flown(seed: int) -> Any:
        env = UAVEnv("dense", num_envs=4, seed=seed, observation="sensor", disturbance=knobs)
        return run_episodes(env, Steering(21))

    one, again, other = flown(7), flown(7), flown(8)
    assert all(torch.equal(a, b) for a, b in zip(one.trajectories, again.trajectories, strict=True))
    assert torch.equal(one.success, again.success) and torch.equal(one.steps, again.steps)
    assert not torch.equal(one.initial_heading, other.initial_heading)


def test_the_shield_predicts_the_nominal_step_and_misses_the_wind(make_map) -> None:
    env = UAVEnv(make_map(circles=[BLOWN_INTO]), num_envs=1, seed=0, initial_heading=0.0, disturbance={"wind": 5.0})
    td = env.reset()
    td["wind"] = torch.tensor([[0.0, 5.0]])
    td["action"] = torch.zeros(1, 1)
    lookahead = Lookahead(env.config)
    params, _, _ = lookahead.constants(torch.device("cpu"))
    predicted = rollouts(td["position"], td["heading"], torch.zeros(1, 1), World.from_tensordict(td["world"]),
                         td["action"], torch.zeros(1), 1, params).position
    flown = env.step(td.clone())["next", "position"]
    assert predicted.reshape(1, 2).tolist() == [[15.0, 0.0]] and flown.tolist() == [[15.0, 5.0]]
    # Straight on looks safe to the shield: its nominal path passes 7.5 m from the circle for all 4 decisions it
    # looks ahead, while this wind blows a straight flight into it on the second (the test above).
    action, shielded = lookahead(td)
    assert action.tolist() == [[0.0]] and not bool(shielded)


def test_the_measured_drift_is_the_mean_drift_of_the_decisions_flown(make_map) -> None:
    env = UAVEnv(make_map(), num_envs=4, seed=3, initial_heading=0.0, disturbance={"wind": 5.0, "gust": 2.0})
    td = env.rollout(4, Constant(0.0), break_when_any_done=False)
    # Each decision's drift as the vehicle measures it: its displacement less the nominal 15 m along +x, over dt.
    drifts = (td["next", "position"] - td["position"] - torch.tensor([SPEED, 0.0])) / DT  # [N, T, 2]
    running_mean = drifts.cumsum(1) / torch.arange(1, 5).view(1, 4, 1)
    torch.testing.assert_close(td["next", MEASURED_DRIFT], running_mean, atol=1e-4, rtol=0)
    assert torch.equal(td[MEASURED_DRIFT][:, 0], torch.zeros(4, 2))  # nothing flown yet: nothing measured
    # The gusts average out: the estimate's error is below the gust bound, and it is not the last drift alone.
    assert (torch.linalg.vector_norm(running_mean - td["wind"], dim=-1) <= 2.0 + 1e-5).all()
    assert not torch.allclose(td["next", MEASURED_DRIFT][:, -1], drifts[:, -1])
    calm = UAVEnv(make_map(), num_envs=1, seed=3, initial_heading=0.0, disturbance={"delay": 1})
    assert MEASURED_DRIFT not in calm.reset().keys()  # nothing drifts: nothing to measure


def test_a_shield_predicting_in_the_measured_drift_sees_the_wind(make_map) -> None:
    # The case the nominal shield misses (the test above): straight on, blown into the circle on the second step.
    env = UAVEnv(make_map(circles=[BLOWN_INTO]), num_envs=1, seed=0, initial_heading=0.0, disturbance={"wind": 5.0})
    td = env.reset()
    td["wind"] = torch.tensor([[0.0, 5.0]])
    td["action"] = torch.zeros(1, 1)
    lookahead = Lookahead(env.config, drift=True)
    assert lookahead(td)[0].tolist() == [[0.0]]  # no decision flown: no drift measured, the nominal prediction
    td[MEASURED_DRIFT] = torch.tensor([[0.0, 5.0]])  # the wind as measured over the decisions before
    action, shielded = lookahead(td)
    assert bool(shielded) and float(action) != 0.0
    td["action"] = action
    flown = env.step(td.clone())["next"]
    assert not bool(flown["collision"])  # the yaw rate the shield chose clears it in this wind
    flown["action"] = torch.zeros(1, 1)
    assert not bool(env.step(flown)["next", "collision"])


def test_observe_drift_appends_the_measured_drift_in_the_body_frame(make_map) -> None:
    # Heading pi/2 (+y) in a 5 m/s wind of drawn direction with gusts: the entries are the measured drift rotated
    # into the body frame, over the airspeed.
    env = UAVEnv(make_map(), num_envs=3, seed=3, initial_heading=math.pi / 2, observation="sensor",
                 observe_drift=True, disturbance={"wind": 5.0, "gust": 2.0})
    calm = UAVEnv(make_map(), num_envs=3, seed=3, initial_heading=math.pi / 2, observation="sensor")
    assert env.observation_size == calm.observation_size + 2
    td = env.reset()
    assert torch.equal(td["observation"][:, -2:], torch.zeros(3, 2))  # nothing flown yet: nothing measured
    td = env.rollout(3, Constant(0.0), tensordict=td, auto_reset=False, break_when_any_done=False)
    measured, heading = td["next", MEASURED_DRIFT], td["next", "heading"]
    c, s = torch.cos(heading), torch.sin(heading)
    forward = measured[..., :1] * c + measured[..., 1:] * s
    left = measured[..., 1:] * c - measured[..., :1] * s
    torch.testing.assert_close(td["next", "observation"][..., -2:], torch.cat([forward, left], dim=-1) / SPEED)
    # The entries come last: before them, the observation of the same pose without observe_drift.
    position, heading = td["next", "position"][:, -1], td["next", "heading"][:, -1]
    plain = calm._observe_reset(None, position, heading, torch.zeros(3, 1, dtype=torch.int64),
                                calm.layout_source.blank())
    torch.testing.assert_close(td["next", "observation"][:, -1, :-2], plain)
    # In still air the entries stay zero (a policy trained in wind flies calm air with the same input size).
    still = UAVEnv(make_map(), num_envs=2, seed=0, observation="sensor", observe_drift=True).rollout(
        3, Constant(0.0), break_when_any_done=False)
    assert torch.equal(still["next", "observation"][..., -2:], torch.zeros(2, 3, 2))


def test_a_straight_flight_in_a_pure_headwind_observes_minus_w_over_speed_forward(make_map) -> None:
    env = UAVEnv(make_map(), num_envs=1, seed=0, initial_heading=0.0, observation="sensor", observe_drift=True,
                 disturbance={"wind": 5.0})
    td = env.reset()
    td["wind"] = torch.tensor([[-5.0, 0.0]])  # against +x
    td["action"] = torch.zeros(1, 1)
    after = env.step(td)["next"]
    torch.testing.assert_close(after["observation"][0, -2:], torch.tensor([-5.0 / SPEED, 0.0]), atol=1e-5, rtol=0)


def test_wind_low_draws_each_episodes_speed_between_it_and_wind() -> None:
    config = EnvConfig(disturbance={"wind": 5.0, "wind_low": 1.0}).disturbance
    speeds = torch.linalg.vector_norm(draw_wind(config, 4000, torch.Generator().manual_seed(0), "cpu"), dim=-1)
    assert 1.0 - 1e-5 <= float(speeds.min()) < 1.05 and 4.95 < float(speeds.max()) <= 5.0 + 1e-5
    assert abs(float(speeds.mean()) - 3.0) < 0.05  # uniform in [1, 5]
    fixed = EnvConfig(disturbance={"wind": 5.0}).disturbance
    torch.testing.assert_close(torch.linalg.vector_norm(draw_wind(fixed, 8, torch.Generator(), "cpu"), dim=-1),
                               torch.full((8,), 5.0))


def test_observe_drift_needs_a_range_finder_observation() -> None:
    with pytest.raises(ValueError, match=r"^observe_drift=True: needs observation='sensor' or 'sensor_geodesic'"):
        EnvConfig(observation="paper", observe_drift=True)
    with pytest.raises(ValueError, match=r"^observe_drift='false': must be true or false$"):
        EnvConfig(observation="sensor", observe_drift="false")  # type: ignore[arg-type]


def test_shield_drift_needs_the_shield() -> None:
    with pytest.raises(ConfigError, match=r"^shield=False: must be true or null with shield_drift=true"):
        FlyConfig(map="simple", shield=False, shield_drift=True)
    with pytest.raises(ConfigError, match=r"^shield_drift=True: must be false without shield=true"):
        make_config("shield_drift=true")


def test_training_inside_the_drift_shield_flies_the_wind_it_measures() -> None:
    cfg = make_config("env=simple", "env.num_envs=2", "shield=true", "shield_drift=true", "env.disturbance.wind=5")
    env = make_training_env(cfg, torch.device("cpu"))
    shield = env.transform[0]
    assert isinstance(shield, ShieldedActions) and shield.lookahead.drift
    td = env.rollout(3, Constant(0.0))
    assert td["next", MEASURED_DRIFT].abs().sum() > 0  # what the shield predicts in, after the first decision
    record = load_policy(None).with_changes({"shield_drift": True})  # as a run trained so stores it
    flown = flown_policy(record, make_env(record.config, num_envs=1, seed=0, device=torch.device("cpu")),
                         FlyConfig(map="simple"))
    assert flown.lookahead.drift  # shield_drift=null flies it as it was trained


# ------------------------------------------------------------------ refusals


@pytest.mark.parametrize(("knobs", "line"), [
    ({"wind": float("nan")}, "disturbance.wind=nan: must be a finite number >= 0"),
    ({"wind": -1.0}, "disturbance.wind=-1.0: must be a finite number >= 0"),
    ({"gust": -0.5}, "disturbance.gust=-0.5: must be a finite number >= 0"),
    ({"range_noise": -1}, "disturbance.range_noise=-1: must be a finite number >= 0"),
    ({"dropout": 1.5}, "disturbance.dropout=1.5: must be in [0, 1]"),
    ({"dropout": -0.1}, "disturbance.dropout=-0.1: must be in [0, 1]"),
    ({"delay": 1.5}, "disturbance.delay=1.5: must be an integer >= 0"),
    ({"wind": 5.0, "wind_low": 6.0}, "disturbance.wind_low=6.0: must be null or a number in [0, wind=5.0]"),
    ({"wind": 5.0, "wind_low": -1.0}, "disturbance.wind_low=-1.0: must be null or a number in [0, wind=5.0]"),
    ({"delay": -1}, "disturbance.delay=-1: must be an integer >= 0"),
    ({"delay": True}, "disturbance.delay=True: must be an integer >= 0"),
    ({"speed_up": 1}, "disturbance: unknown parameter(s) ['speed_up']; allowed: "),
])
def test_bad_values_are_refused_naming_the_field(knobs: dict[str, Any], line: str) -> None:
    with pytest.raises(ValueError, match="^" + line.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)")):
        EnvConfig(observation="sensor", disturbance=knobs)


def test_ray_perturbations_are_refused_without_rays() -> None:
    with pytest.raises(ValueError, match=r"^disturbance.dropout=0.2: must be 0 with observation='paper'"):
        EnvConfig(observation="paper", disturbance={"dropout": 0.2})
    EnvConfig(observation="paper", disturbance={"wind": 3.0, "delay": 2})  # the flight's knobs need no rays


CLI_CASES = [
    case("wind-nan-train", "train", "logger=none", "progress=false", "env.disturbance.wind=nan",
         says="disturbance.wind=nan: must be a finite number >= 0"),
    case("gust-negative-evaluate", "evaluate", "env.disturbance.gust=-2", says="disturbance.gust=-2.0: must be a "
         "finite number >= 0"),
    case("noise-negative-benchmark", "benchmark", "env.disturbance.range_noise=-1",
         says="disturbance.range_noise=-1.0: must be a finite number >= 0"),
    case("dropout-fly", "fly", "map=simple", "env.disturbance.dropout=1.5", says="disturbance.dropout=1.5: must be "
         "in [0, 1]"),
    case("delay-fly", "fly", "map=simple", "env.disturbance.delay=-1", says="disturbance.delay=-1: must be an "
         "integer >= 0"),
    case("delay-float-train", "train", "logger=none", "progress=false", "env.disturbance.delay=1.5",
         says="env.disturbance.delay=1.5: Value '1.5' of type 'float' could not be converted to Integer"),
]


@pytest.fixture(scope="module")
def cli_results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    workdir = tmp_path_factory.mktemp("disturbance-cli")
    cases = [{**item, "argv": [*item["argv"], f"hydra.run.dir={workdir / 'run' / item['name']}"]} for item in CLI_CASES]
    found = run_children({"refused": cases}, workdir)
    return {item["name"]: {**item, **found[item["name"]], "workdir": workdir} for item in cases}


@pytest.mark.parametrize("name", [c["name"] for c in CLI_CASES])
def test_the_command_lines_refuse_bad_values_in_one_line(name: str, cli_results: dict[str, dict[str, Any]]) -> None:
    result = cli_results[name]
    line = assert_one_line(result)
    assert [text for text in result["stderr"].splitlines() if text.strip()] == [line]
    assert not Path(result["workdir"] / "run" / name).exists()


def test_benchmark_and_fly_override_only_the_knobs_given() -> None:
    fly = FlyConfig(map="simple", env=FlownEnvConfig(DisturbanceOverrides(wind=5.0, delay=1)))
    assert fly.env.changes() == {"env.disturbance.wind": 5.0, "env.disturbance.delay": 1}
    assert BenchmarkConfig().env.changes() == {}
    with pytest.raises(ValueError, match=r"^disturbance.dropout=2.0: must be in \[0, 1\]"):
        DisturbanceOverrides(dropout=2.0)


def test_fly_flies_the_checkpoint_with_the_knobs_given() -> None:
    planner, _ = fly_app.check_fly(FlyConfig(map="simple", env=FlownEnvConfig(DisturbanceOverrides(wind=5.0))))
    assert planner.record.config.env.disturbance.wind == 5.0 and planner.record.config.env.disturbance.delay == 0


def test_benchmark_flies_the_knobs_given_and_records_them(tmp_path: Path) -> None:
    suite = tmp_path / "suite"
    suite.mkdir()
    shutil.copy(benchmark_app.SUITES_DIR / "heldout" / "00_sparse.yaml", suite)

    def flown(name: str, **knobs: Any) -> dict[str, Any]:
        cfg = BenchmarkConfig(checkpoint="generalist", suite=str(suite), episodes=3, planner_episodes=0,
                              env=FlownEnvConfig(DisturbanceOverrides(**knobs)))
        return benchmark_app.benchmark(cfg, tmp_path / name, benchmark_app.check_benchmark(cfg))

    calm, windy = flown("calm"), flown("windy", wind=5.0, range_noise=1.0)
    assert "disturbance" not in calm and windy["disturbance"] == {"wind": 5.0, "range_noise": 1.0}
    (calm_row,), (windy_row,) = calm["checkpoints"][0]["maps"], windy["checkpoints"][0]["maps"]
    assert calm_row["success_rate"] == windy_row["success_rate"] == 1.0  # a sparse map, flown in wind too
    assert calm_row["path_length"] != windy_row["path_length"]


def test_shield_margin_is_checked_and_reaches_the_planner() -> None:
    with pytest.raises(ConfigError, match=r"^shield_margin=-1.0: must be a finite number >= 0"):
        FlyConfig(map="simple", shield_margin=-1.0)
    planner = uav_rl.Planner.load("default", shield_margin=3.0)
    assert planner.flight.shield_margin == 3.0


def test_hybrid_astar_plans_for_a_policy_that_observes_its_drift() -> None:
    # The search flies the paper observation (no rays, no drift entries): a drift-observing config is planned for too.
    params = search_params(EnvConfig(observation="sensor", observe_drift=True, disturbance={"wind": 5.0}))
    assert params.config.observation == "paper" and not params.config.observe_drift


def test_a_wind_given_alone_flies_that_wind_and_drops_the_stored_range() -> None:
    trained = load_policy(None).with_changes({"env.disturbance.wind": 5.0, "env.disturbance.wind_low": 0.0})
    assert trained.config.env.disturbance.wind_low == 0.0  # given together: the range
    flown = trained.with_changes({"env.disturbance.wind": 4.0})
    assert (flown.config.env.disturbance.wind, flown.config.env.disturbance.wind_low) == (4.0, None)
    kept = trained.with_changes({"env.disturbance.gust": 1.0})  # no wind given: the stored range stays
    assert kept.config.env.disturbance.wind_low == 0.0
    # benchmark / fly: wind_low alone is checked against the stored wind, not against a wind of 0
    overrides = DisturbanceOverrides(wind_low=2.0)
    given = {f"env.disturbance.{name}": value for name, value in overrides.given().items()}
    assert trained.with_changes(given).config.env.disturbance.wind_low == 2.0
