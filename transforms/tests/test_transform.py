"""``FrequencyDecomposition`` against TorchRL's transform checklist, on ``PendulumEnv``.

Checklist (torchrl's ``TransformBase``): single env, serial / parallel env (transform inside and
outside the batched env), no env, compose, env behaviour (reset vs step), model, replay buffer,
inverse; plus a collector with partial resets.
"""

from __future__ import annotations

import multiprocessing

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Bounded, LazyTensorStorage, ReplayBuffer, Unbounded
from torchrl.envs import (
    Compose,
    ParallelEnv,
    RewardSum,
    SerialEnv,
    StepCounter,
    TransformedEnv,
)
from torchrl.envs.custom import PendulumEnv
from torchrl.envs.utils import check_env_specs

from torchrl_fd import FrequencyDecomposition, frequency_decompose

M = 6
# fork keeps ParallelEnv start-up well under a second; spawn (torchrl's default) re-imports torch.
START_METHOD = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"


def make_transformed_pendulum() -> TransformedEnv:
    return TransformedEnv(PendulumEnv(seed=0), FrequencyDecomposition(num_segments=M))


def assert_components_match_reward(data: TensorDict) -> None:
    # frequency_decompose is checked by hand in test_decomposition.py; here it is the oracle.
    reward = data["next", "reward"]
    torch.testing.assert_close(data["next", "fd_reward"], frequency_decompose(reward, num_segments=M))
    # Pendulum rewards lie in [-16.3, 0]: the first component is -1 as soon as r <= -1.
    assert bool((data["next", "fd_reward"][..., 0][reward[..., 0] <= -1] == -1).all())


def test_single_trans_env_check():
    env = make_transformed_pendulum()
    check_env_specs(env)
    spec = env.full_reward_spec["fd_reward"]
    assert isinstance(spec, Bounded) and spec.shape == (M,)
    assert spec.space.low.tolist() == [-1.0] * M and spec.space.high.tolist() == [1.0] * M
    # the original reward stays, unchanged
    assert isinstance(env.full_reward_spec["reward"], Unbounded)
    assert env.full_reward_spec["reward"].shape == (1,)


def test_two_reward_keys_side_effect():
    env = make_transformed_pendulum()
    assert set(env.reward_keys) == {"reward", "fd_reward"}
    with pytest.raises(KeyError, match="more than one"):
        _ = env.reward_key
    # The documented pattern: name the reward for transforms that default to all reward keys.
    env.append_transform(RewardSum(in_keys=["reward"]))
    data = env.rollout(4)
    torch.testing.assert_close(data["next", "episode_reward"][-1], data["next", "reward"].sum(0))


def test_serial_trans_env_check():
    env = SerialEnv(2, make_transformed_pendulum)
    try:
        check_env_specs(env)
        assert env.full_reward_spec["fd_reward"].shape == (2, M)
    finally:
        env.close()


def test_parallel_trans_env_check():
    env = ParallelEnv(2, make_transformed_pendulum, mp_start_method=START_METHOD)
    try:
        check_env_specs(env)
        assert_components_match_reward(env.rollout(5))
    finally:
        env.close()


def test_trans_serial_env_check():
    env = TransformedEnv(SerialEnv(2, PendulumEnv), FrequencyDecomposition(num_segments=M))
    try:
        check_env_specs(env)
        assert env.full_reward_spec["fd_reward"].shape == (2, M)
    finally:
        env.close()


def test_trans_parallel_env_check():
    env = TransformedEnv(
        ParallelEnv(2, PendulumEnv, mp_start_method=START_METHOD), FrequencyDecomposition(num_segments=M)
    )
    try:
        check_env_specs(env)
        assert_components_match_reward(env.rollout(5))
    finally:
        env.close()


def test_transform_no_env():
    transform = FrequencyDecomposition(k=2.0, num_segments=M)
    # a root reward (as in env.step's "next" tensordict) ...
    step = transform(TensorDict({"reward": torch.tensor([[9.0], [-3.0]])}, [2]))
    assert step["fd_reward"].tolist() == [[1, 1, 1, 0.25, 0, 0], [-1, -1, 0, 0, 0, 0]]
    # ... and a reward under "next" (collected data)
    batch = transform(TensorDict({"next": {"reward": torch.tensor([[1.5]])}}, [1]))
    assert batch["next", "fd_reward"].tolist() == [[1, 0.25, 0, 0, 0, 0]]
    assert "fd_reward" not in batch


def test_transform_no_env_missing_reward():
    with pytest.raises(KeyError, match="neither 'reward' nor"):
        FrequencyDecomposition()(TensorDict({"observation": torch.zeros(2, 3)}, [2]))


def test_transform_compose():
    compose = Compose(FrequencyDecomposition(num_segments=M))
    data = compose(TensorDict({"next": {"reward": torch.tensor([[9.0]])}}, [1]))
    assert data["next", "fd_reward"].tolist() == [[1, 1, 1, 0.25, 0, 0]]


def test_transform_env():
    env = TransformedEnv(
        PendulumEnv(seed=0), Compose(StepCounter(max_steps=4), FrequencyDecomposition(num_segments=M))
    )
    reset = env.reset()
    assert "fd_reward" not in reset  # rewards exist only after a step
    step = env.rand_step(reset)
    assert step["next", "fd_reward"].shape == (M,)
    torch.testing.assert_close(
        step["next", "fd_reward"], frequency_decompose(step["next", "reward"], num_segments=M)
    )
    data = env.rollout(10, break_when_any_done=False)
    assert_components_match_reward(data)
    # the step-limit reset happened mid-rollout and the transform kept writing components
    assert data["next", "truncated"].sum() == 2


def test_transform_model():
    # The transform before an nn.Module that reads its output (a linear head on the components).
    head = nn.Linear(M, 1, bias=False)
    nn.init.ones_(head.weight)
    reader = TensorDictModule(head, in_keys=[("next", "fd_reward")], out_keys=["fd_sum"])
    data = TensorDict({"next": {"reward": torch.tensor([[9.0], [39.0]])}}, [2])
    for model in (
        nn.Sequential(FrequencyDecomposition(num_segments=M), reader),
        TensorDictSequential(FrequencyDecomposition(num_segments=M), reader),
    ):
        out = model(data.clone())
        # uniform sum of the components: 9 -> 3.25, 39 -> 5.25 (see test_decomposition.py)
        torch.testing.assert_close(out["fd_sum"], torch.tensor([[3.25], [5.25]]))


def test_transform_rb():
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(8), transform=FrequencyDecomposition(num_segments=M), batch_size=4
    )
    rewards = torch.tensor([[9.0], [-1.5], [0.0], [63.0]])
    buffer.extend(TensorDict({"index": torch.arange(4), "next": {"reward": rewards}}, [4]))
    # stored data is left as it was (the inverse pass is the identity) ...
    assert "fd_reward" not in buffer.storage[:]["next"]
    # ... and the components are added on sampling
    sample = buffer.sample()
    expected = frequency_decompose(rewards, num_segments=M)[sample["index"]]
    torch.testing.assert_close(sample["next", "fd_reward"], expected)


def test_transform_inverse():
    transform = FrequencyDecomposition(num_segments=M)
    data = TensorDict({"action": torch.randn(3, 1), "next": {"reward": torch.randn(3, 1)}}, [3])
    inverted = transform.inv(data.clone())
    assert set(inverted.keys(True, True)) == set(data.keys(True, True))
    assert (inverted == data).all()


def test_collector_with_partial_resets():
    # Two sub-envs truncated at different steps (3 and 5), so the collector resets them apart.
    def make_env(max_steps: int) -> TransformedEnv:
        return TransformedEnv(
            PendulumEnv(seed=max_steps),
            Compose(StepCounter(max_steps=max_steps), FrequencyDecomposition(num_segments=M)),
        )

    env = SerialEnv(2, [lambda: make_env(3), lambda: make_env(5)])
    env = TransformedEnv(env, RewardSum(in_keys=["reward"]))
    collector = Collector(
        env, None, frames_per_batch=30, total_frames=30, auto_register_policy_transforms=False
    )
    try:
        batch = next(iter(collector))
    finally:
        collector.shutdown()
    assert batch.shape == (2, 15)
    assert_components_match_reward(batch)
    truncated = batch["next", "truncated"].squeeze(-1)
    assert truncated[0].nonzero().flatten().tolist() == [2, 5, 8, 11, 14]
    assert truncated[1].nonzero().flatten().tolist() == [4, 9, 14]


def test_offline_on_collected_batch_matches_online():
    env = TransformedEnv(PendulumEnv(seed=1), FrequencyDecomposition(num_segments=M))
    data = env.rollout(6)
    offline = FrequencyDecomposition(num_segments=M)(data.exclude(("next", "fd_reward")))
    torch.testing.assert_close(offline["next", "fd_reward"], data["next", "fd_reward"])


def test_custom_keys_and_base():
    transform = FrequencyDecomposition(k=3.0, num_segments=3, in_keys=["reward"], out_keys=[("fd", "reward")])
    out = transform(TensorDict({"next": {"reward": torch.tensor([[5.0]])}}, [1]))
    torch.testing.assert_close(out["next", "fd", "reward"], torch.tensor([[1.0, 1.0, 1.0 / 9.0]]))
    env = TransformedEnv(PendulumEnv(), transform)
    check_env_specs(env)
    assert env.full_reward_spec["fd", "reward"].shape == (3,)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"k": 1.0}, "k must be"),
        ({"num_segments": 0}, "num_segments must be"),
        ({"in_keys": ["reward"], "out_keys": ["a", "b"]}, "same length"),
        ({"out_keys": ["reward"]}, "must differ from in_keys"),
        ({"in_keys": []}, "at least one key"),
    ],
)
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FrequencyDecomposition(**kwargs)


def test_multi_dimensional_reward_spec_is_rejected():
    transform = FrequencyDecomposition(num_segments=M)
    from torchrl.data import Composite

    with pytest.raises(ValueError, match=r"trailing dimension of 1.*\(2,\)"):
        transform.transform_reward_spec(Composite(reward=Unbounded(shape=(2,))))
    with pytest.raises(KeyError, match="not in the env's reward spec"):
        transform.transform_reward_spec(Composite(other=Unbounded(shape=(1,))))
