"""UAVEnv under ``torchrl.collectors.Collector``: partial resets give fresh state, everything else carries on."""

from __future__ import annotations

import math

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import RandomPolicy

from tests.helpers import make_config
from uav_rl.env import UAVEnv

NUM_ENVS, FRAMES_PER_ENV, BATCHES = 4, 40, 3


def training_layout() -> tuple[int, int]:
    """(N, T) of a training batch with the defaults: env.num_envs and algo.frames_per_batch / N."""
    cfg = make_config()
    return cfg.env.num_envs, cfg.algo.frames_per_batch // cfg.env.num_envs


def collect(env: UAVEnv, frames_per_env: int = FRAMES_PER_ENV) -> torch.Tensor:
    """BATCHES consecutive [N, T] batches of a random policy, concatenated along time: [N, BATCHES * T]."""
    n = env.num_envs
    collector = Collector(
        env,
        RandomPolicy(env.action_spec),
        frames_per_batch=n * frames_per_env,
        total_frames=n * frames_per_env * BATCHES,
    )
    try:
        batches = [batch.clone() for batch in collector]
    finally:
        collector.shutdown()
    assert [tuple(b.batch_size) for b in batches] == [(n, frames_per_env)] * BATCHES
    return torch.cat(batches, dim=1)


# A long-rollout layout, and the training defaults' (many envs, short rollouts: most batch boundaries fall
# mid-episode, and episodes span several batches).
@pytest.fixture(scope="module", params=[(NUM_ENVS, FRAMES_PER_ENV), "defaults"], ids=["n4_t40", "training_defaults"])
def dense_data(request):
    num_envs, frames_per_env = training_layout() if request.param == "defaults" else request.param
    torch.manual_seed(0)  # RandomPolicy draws from the global generator
    return collect(UAVEnv("dense", num_envs=num_envs, seed=0), frames_per_env)


def test_the_batches_contain_both_resets_and_carry_overs(dense_data):
    done = dense_data["next", "done"].squeeze(-1)
    n = dense_data.shape[0]
    assert done[:, :-1].sum() >= n  # random yaw rates crash into the dense field quickly
    assert (~done[:, :-1]).sum() >= n * 10


def test_state_is_fresh_right_after_each_done(dense_data):
    done = dense_data["next", "done"].squeeze(-1)[:, :-1]
    after = dense_data[:, 1:][done]  # the root entries of the step after a done
    assert after["step_count"].eq(0).all()
    assert after["path_length"].eq(0).all()
    assert torch.equal(after["position"], torch.zeros_like(after["position"]))  # dense starts at (0, 0)
    assert not after["done"].any() and not after["collision"].any() and not after["success"].any()
    heading = after["heading"].double()
    assert ((heading >= 0) & (heading < 2 * math.pi)).all()


def test_state_carries_over_when_not_done(dense_data):
    done = dense_data["next", "done"].squeeze(-1)[:, :-1]
    following = dense_data[:, 1:][~done]
    previous_next = dense_data["next"][:, :-1][~done]
    for key in ("position", "heading", "step_count", "path_length", "observation"):
        assert torch.equal(following[key], previous_next[key]), key


def test_every_step_advances_the_clock(dense_data):
    torch.testing.assert_close(dense_data["next", "step_count"], dense_data["step_count"] + 1)
    torch.testing.assert_close(dense_data["next", "path_length"], dense_data["path_length"] + 15.0)
    moved = torch.linalg.vector_norm(dense_data["next", "position"] - dense_data["position"], dim=-1)
    assert (moved <= 15.0 + 1e-4).all() and (moved >= 2 * 15.0 * math.sin(0.5) - 1e-2).all()


def test_trajectory_ids_change_exactly_after_a_done(dense_data):
    traj_ids = dense_data["collector", "traj_ids"]
    done = dense_data["next", "done"].squeeze(-1)[:, :-1]
    changed = traj_ids[:, 1:] != traj_ids[:, :-1]
    assert torch.equal(changed, done)


def test_random_layouts_change_only_for_the_envs_that_reset():
    torch.manual_seed(1)
    data = collect(UAVEnv("random", num_envs=NUM_ENVS, seed=1, max_steps=15))
    # paper observation: [x, y, v, cos, sin | obstacles | goal]: index 5 onwards is the layout
    layout = data["observation"][..., 5:]
    next_layout = data["next", "observation"][..., 5:]
    assert torch.equal(layout, next_layout)  # a layout never changes during a step
    done = data["next", "done"].squeeze(-1)[:, :-1]
    same = (layout[:, 1:] == layout[:, :-1]).all(-1)
    assert same[~done].all()  # no reset: the env keeps its layout
    assert (~same[done]).all()  # each reset draws a new goal and obstacles for that env only
    assert done.sum() >= 2 * NUM_ENVS  # max_steps=15 forces several resets per env


@pytest.mark.slow
def test_the_compiled_training_env_collects_what_the_eager_one_does(tmp_path):
    """env.compile=true (torch.compile of the step, ~20-50 s to compile): the same batch, to float rounding."""
    from uav_rl.train import Trainer

    def first_batches(compiled: bool):
        cfg = make_config("logger=none", "progress=false", "device=cpu", "env=simple", "env.num_envs=16",
                          "algo.frames_per_batch=512", f"env.compile={str(compiled).lower()}",
                          "collector=single")  # both in this process, whatever the default layout
        trainer = Trainer(cfg, tmp_path / str(compiled))
        batches = iter(trainer.parts.collector)
        out = [next(batches).clone() for _ in range(2)]
        trainer.parts.collector.shutdown()
        return torch.cat(out, dim=1)

    eager, compiled = first_batches(False), first_batches(True)
    torch.testing.assert_close(compiled["next", "done"], eager["next", "done"])
    torch.testing.assert_close(compiled["next", "observation"], eager["next", "observation"], atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(compiled["next", "reward"], eager["next", "reward"], atol=1e-4, rtol=1e-4)
