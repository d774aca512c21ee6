"""A sensed map's fields (``uav_rl.env.known_fields``): the part fixed for an episode (grid, goal level set, the
prior obstacles' cover) is made once and kept, yet every march equals marching the whole known map from scratch;
the share marched by the partner process (``uav_rl.env.field_partner``) flies as the fields marched here."""

from __future__ import annotations

import os
import signal

import pytest
import torch
from torchrl.envs.utils import step_mdp

from uav_rl.env import UAVEnv, sensing
from uav_rl.env.field_partner import FieldPartner
from uav_rl.env.fields import geodesic_field
from uav_rl.env.world import World


def _from_scratch(env: UAVEnv, td, row: int) -> torch.Tensor:
    """Env ``row``'s field marched anew from its known world: the prior obstacles and the cells as boxes."""
    assert env.known_map is not None
    world = World.from_tensordict(td["world"][row:row + 1])
    known = sensing.known_world(world, td["known_obstacles"][row:row + 1], td["known_cells"][row:row + 1],
                                env.known_map.grid)
    source = env.layout_source
    return geodesic_field(known.circles, known.rectangles, known.goal, known.goal_radius, source.bounds,
                          env.config.geodesic, window=source.field_window(known.goal),
                          uav_radius=env.config.uav_radius).distance[0]


@pytest.mark.parametrize("sensing_resolution", [None, 5.0])  # the field's lattice (a dilation), or boxes on another
def test_every_march_equals_the_known_map_marched_from_scratch(sensing_resolution: float | None) -> None:
    env = UAVEnv("random", 6, seed=1, observation="sensor_geodesic", map_knowledge="sensed", max_steps=25,
                 geodesic={"resolution": 10.0, "inflation": 10.0, "inflation_speed": 0.1},  # type: ignore[arg-type]
                 sensing={"prior": 0.0, "prior_max": 1.0, "resolution": sensing_resolution})  # type: ignore[arg-type]
    assert env.known_map is not None and env.known_map.field is not None
    field = env.known_map.field
    td = env.reset()
    rates = torch.Generator().manual_seed(0)
    marched = episodes = 0
    for _ in range(60):  # episodes end (a timeout at 25 decisions at the latest) and start again, partly
        td["action"] = torch.rand(6, 1, generator=rates) * 2 - 1
        td = env.step(td)
        fresh = td["next", "field_age"].squeeze(-1) == 0
        for row in fresh.nonzero().squeeze(-1).tolist():
            assert torch.equal(field.distance[row], _from_scratch(env, td["next"], row))
            marched += 1
        td = step_mdp(td)
        done = td["done"].squeeze(-1)
        episodes += int(done.sum())
        if done.any():
            td = env.reset(td.clone().set("_reset", td["done"]))
            for row in done.nonzero().squeeze(-1).tolist():  # a new episode: a new grid, goal and prior
                assert torch.equal(field.distance[row], _from_scratch(env, td, row))
    assert marched > 10 and episodes > 6
    assert bool(td["known_obstacles"].any()) and bool(td["known_cells"].any())


def test_a_restored_env_marches_as_the_one_it_was_saved_from() -> None:
    def make() -> UAVEnv:
        return UAVEnv("random", 4, seed=2, observation="sensor_geodesic", map_knowledge="sensed",
                      sensing={"prior": 0.5})  # type: ignore[arg-type]

    env = make()
    td = env.reset()
    td["action"] = torch.zeros(4, 1)
    td = step_mdp(env.step(td))
    other = make()
    other.load_state_dict(env.state_dict())  # the fields travel; the kept parts are made again
    for _ in range(8):
        td["action"] = torch.full((4, 1), 0.3)
        a, b = env.step(td.clone()), other.step(td.clone())
        assert torch.equal(a["next", "observation"], b["next", "observation"])
        assert env.known_map is not None and other.known_map is not None
        assert env.known_map.field is not None and other.known_map.field is not None
        assert torch.equal(env.known_map.field.distance, other.known_map.field.distance)
        td = step_mdp(a)


def _fly_sensed(steps: int = 40, kill_partner_at: int | None = None):
    """A sensed random-map rollout, steering fixed; the field partner killed on request."""
    from tensordict.nn import TensorDictModule

    env = UAVEnv("random", 16, seed=5, observation="sensor_geodesic", map_knowledge="sensed",
                 reward={"shaping": "geodesic"}, geodesic={"inflation": 10, "inflation_speed": 0.1},  # type: ignore[arg-type]
                 sensing={"prior": 0.0, "prior_max": 1.0})  # type: ignore[arg-type]
    steer = TensorDictModule(lambda s: 0.4 * torch.sin(0.3 * s.float() + torch.arange(16.0)[:, None]),
                             in_keys=["step_count"], out_keys=["action"])
    if kill_partner_at is None:
        return env.rollout(steps, steer, break_when_any_done=False)
    first = env.rollout(kill_partner_at, steer, break_when_any_done=False)
    process = FieldPartner._process
    assert process is not None and process.pid is not None, "the partner never started"
    os.kill(process.pid, signal.SIGKILL)
    process.join(timeout=30)
    rest = env.rollout(steps - kill_partner_at, steer, auto_reset=False, tensordict=step_mdp(first[..., -1]),
                       break_when_any_done=False)
    return torch.cat([first, rest], dim=-1)


@pytest.fixture
def partner(monkeypatch: pytest.MonkeyPatch):
    """A fresh FieldPartner for the test (stopped after it, and the old one back)."""
    monkeypatch.setattr(FieldPartner, "_process", None)
    monkeypatch.setattr(FieldPartner, "_connection", None)
    monkeypatch.setattr(FieldPartner, "_broken", False)
    yield FieldPartner
    if FieldPartner._process is not None:
        FieldPartner._give_up()


def test_fields_shared_with_the_partner_fly_exactly_as_those_marched_here(partner) -> None:
    partner._broken = True  # everything marched here
    alone = _fly_sensed()
    partner._broken = False
    shared = _fly_sensed()
    assert partner._process is not None and partner._process.is_alive()  # the partner marched its share
    assert shared["next", "field_age"].eq(0).sum() > 20  # marches on the way, besides those at the resets
    for key in (("next", "observation"), ("next", "reward"), ("next", "position"), ("next", "known_cells")):
        assert torch.equal(shared[key], alone[key])


def test_a_dead_partner_falls_back_to_marching_here_with_the_same_numbers(partner) -> None:
    partner._broken = True
    alone = _fly_sensed()
    partner._broken = False
    survived = _fly_sensed(kill_partner_at=15)
    assert partner._broken and partner._process is None  # noticed, and given up
    for key in (("next", "observation"), ("next", "reward")):
        assert torch.equal(survived[key], alone[key])


def test_the_partner_takes_the_default_sigterm_and_ignores_ctrl_c(partner) -> None:
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: None)  # the trainer's handler
    try:
        _fly_sensed(steps=2)
        process = partner._process
        assert process is not None and process.pid is not None
        os.kill(process.pid, signal.SIGINT)  # Ctrl-C reaches the whole group: the trainer's to handle
        process.join(timeout=1)
        assert process.is_alive()
        os.kill(process.pid, signal.SIGTERM)
        process.join(timeout=30)
        assert process.exitcode == -signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, previous)
