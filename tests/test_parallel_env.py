"""``UAVEnv`` in worker processes: ParallelEnv specs, the same rollout as in-process, resets, a collector.

The workers are spawned (torchrl's default start method), so each env is built from a picklable
``functools.partial`` of ``UAVEnv`` in a fresh interpreter, as training with several processes would.
Worker 0 truncates after 6 steps, so every few steps some envs are done and the others are not.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator

import pytest
import torch
from tensordict import TensorDictBase
from torchrl.collectors import MultiSyncCollector, RandomPolicy
from torchrl.envs import ParallelEnv
from torchrl.envs.utils import check_env_specs

from uav_rl.env import UAVEnv, load_map

NUM_ENVS = 4  # per worker
SHORT_EPISODES = 6  # worker 0's max_steps
FACTORIES = [
    functools.partial(UAVEnv, "mixed", num_envs=NUM_ENVS, seed=0, max_steps=SHORT_EPISODES),
    functools.partial(UAVEnv, "mixed", num_envs=NUM_ENVS, seed=1),
]
START = torch.tensor(load_map("mixed").start)


def fixed_actions(steps: int) -> list[torch.Tensor]:
    """[2, N, 1] yaw rates, different for every env and step, some beyond the bound (clamped)."""
    spread = torch.linspace(-1.5, 1.5, 2 * NUM_ENVS).reshape(2, NUM_ENVS, 1)
    return [spread * torch.cos(torch.tensor(0.7 * t)) for t in range(steps)]


@pytest.fixture(scope="module")
def parallel_env() -> Iterator[ParallelEnv]:
    env = ParallelEnv(2, FACTORIES)
    try:
        yield env
    finally:
        env.close()


def assert_same(got: TensorDictBase, expected: TensorDictBase, where: str) -> None:
    keys = set(expected.keys(True, True))
    assert set(got.keys(True, True)) == keys, where
    for key in keys:
        assert torch.equal(got[key], expected[key]), (where, key)


def test_specs_check_in_worker_processes(parallel_env: ParallelEnv) -> None:
    check_env_specs(parallel_env)
    assert parallel_env.batch_size == (2, NUM_ENVS)
    assert parallel_env.action_spec.shape == (2, NUM_ENVS, 1)
    reference = FACTORIES[0]()
    for key in ("observation", "position", "heading", "step_count"):
        assert parallel_env.observation_spec[key].shape == (2, *reference.observation_spec[key].shape), key


def test_rollout_matches_the_same_envs_stepped_in_process(parallel_env: ParallelEnv) -> None:
    envs = [make() for make in FACTORIES]
    seed = 123
    parallel_env.set_seed(seed)
    for env in envs:  # ParallelEnv seeds worker i with what worker i - 1's set_seed returned
        seed = env.set_seed(seed)
    state = parallel_env.reset()
    states = [env.reset() for env in envs]
    assert_same(state, torch.stack(states), "reset")
    dones = 0
    for step, action in enumerate(fixed_actions(10)):
        out, state = parallel_env.step_and_maybe_reset(state.set("action", action))
        outs = []
        for i, env in enumerate(envs):
            out_i, states[i] = env.step_and_maybe_reset(states[i].set("action", action[i]))
            outs.append(out_i)
        assert_same(out, torch.stack(outs), f"step {step}")
        assert_same(state, torch.stack(states), f"state after step {step}")
        dones += int(out["next", "done"].sum())
    assert dones >= NUM_ENVS  # the comparison covered resets: worker 0's envs all truncated at step 6


def test_partial_resets_restart_only_the_done_envs(parallel_env: ParallelEnv) -> None:
    parallel_env.set_seed(7)
    state = parallel_env.reset()
    partial_steps = 0
    for action in fixed_actions(2 * SHORT_EPISODES):
        out, state = parallel_env.step_and_maybe_reset(state.set("action", action))
        done = out["next", "done"].squeeze(-1)
        finished = out["next"]
        assert (finished["step_count"][done] >= 1).all()
        assert (state["step_count"][done] == 0).all() and (state["path_length"][done] == 0).all()
        assert (state["position"][done] == START).all()
        # The others carry on from where the step left them.
        for key in ("step_count", "position", "heading", "path_length"):
            assert torch.equal(state[key][~done], finished[key][~done]), key
        partial_steps += bool(done.any() and not done.all())
    assert partial_steps >= 2  # worker 0 truncates at steps 6 and 12 while worker 1 flies on


def test_multi_process_collector_resets_done_envs() -> None:
    policy = RandomPolicy(FACTORIES[0]().action_spec)
    steps = 16
    collector = MultiSyncCollector(FACTORIES, policy, frames_per_batch=2 * NUM_ENVS * steps,
                                   total_frames=2 * 2 * NUM_ENVS * steps, cat_results="stack")
    try:
        batches = [batch.clone() for batch in collector]
    finally:
        collector.shutdown()
    assert len(batches) == 2
    for batch in batches:
        assert batch.batch_size == (2, NUM_ENVS, steps)  # [worker, env, time]
        assert torch.isfinite(batch["next", "reward"]).all()
        assert torch.isfinite(batch["next", "observation"]).all()
        assert (batch["action"].abs() <= 1.0).all()  # drawn from the action spec
        assert (batch["next", "step_count"][0] <= SHORT_EPISODES).all()
        short = batch[0]["next"]  # worker 0: truncated exactly at its max_steps, unless terminated then
        assert torch.equal(short["truncated"], (short["step_count"] == SHORT_EPISODES) & ~short["terminated"])
    trajectory = torch.cat(batches, dim=-1)  # each worker's second batch continues its first
    done = trajectory["next", "done"][..., :-1, :]
    assert done.sum() >= 2 * NUM_ENVS  # worker 0's envs end at least every 6 of the 32 steps
    following = trajectory["step_count"][..., 1:, :]
    expected = torch.where(done, 0, trajectory["next", "step_count"][..., :-1, :])
    assert torch.equal(following, expected)  # a done env starts its next episode at step 0
