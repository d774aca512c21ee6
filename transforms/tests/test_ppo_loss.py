"""``FrequencyDecompositionReturn`` inside ``ClipPPOLoss`` on Pendulum batches: gradients, the
per-head critic loss, precomputed advantages and minibatches, ``make_value_estimator`` and ``set_keys``."""

from __future__ import annotations

import pytest
import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.envs import CatTensors, Compose, SerialEnv, StepCounter, TransformedEnv, UnsqueezeTransform
from torchrl.envs.custom import PendulumEnv
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss

from torchrl_fd import FrequencyDecomposition, FrequencyDecompositionReturn

M = 6


def make_pendulum(max_steps: int) -> TransformedEnv:
    return TransformedEnv(
        PendulumEnv(seed=max_steps),
        Compose(
            UnsqueezeTransform(dim=-1, in_keys=["th", "thdot"], in_keys_inv=["th", "thdot"]),
            CatTensors(in_keys=["th", "thdot"], out_key="observation", del_keys=False),
            StepCounter(max_steps=max_steps),
            FrequencyDecomposition(num_segments=M),
        ),
    )


@pytest.fixture(scope="module")
def pendulum_setup():
    """A [2, 12] Pendulum batch (episodes truncated at 5 and 7 steps) and its actor."""
    torch.manual_seed(0)
    env = SerialEnv(2, [lambda: make_pendulum(5), lambda: make_pendulum(7)])
    actor = ProbabilisticActor(
        TensorDictModule(
            nn.Sequential(nn.Linear(2, 2), NormalParamExtractor()), ["observation"], ["loc", "scale"]
        ),
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -2.0, "high": 2.0},
        return_log_prob=True,
        spec=env.action_spec,
    )
    with torch.no_grad():
        batch = env.rollout(12, actor, break_when_any_done=False)
    env.close()
    return batch, actor


def make_loss(actor, critic_mode: str, **loss_kwargs) -> tuple[ClipPPOLoss, FrequencyDecompositionReturn]:
    torch.manual_seed(1)
    critic = ValueOperator(nn.Linear(2, 1 if critic_mode == "shared" else M), in_keys=["observation"])
    loss = ClipPPOLoss(actor, critic, **loss_kwargs)
    estimator = FrequencyDecompositionReturn(gamma=0.99, lmbda=0.95, value_network=critic, critic=critic_mode)
    loss.make_value_estimator(estimator)
    return loss, estimator


@pytest.mark.parametrize("critic_mode", ["shared", "per_segment"])
def test_clip_ppo_backward_reaches_actor_and_critic(pendulum_setup, critic_mode):
    batch, actor = pendulum_setup
    loss, estimator = make_loss(actor, critic_mode)
    assert loss.value_estimator is estimator
    actor.zero_grad()
    losses = loss(batch.clone())  # no advantage in the batch: computed inside forward
    (losses["loss_objective"] + losses["loss_critic"] + losses["loss_entropy"]).backward()
    for name, parameter in [*actor.named_parameters(), *loss.critic_network.named_parameters()]:
        assert parameter.grad is not None and parameter.grad.abs().sum() > 0, name
    # the advantage itself carries no gradient to the critic (as GAE): only loss_critic trains it
    loss.critic_network.zero_grad()
    loss(batch.clone())["loss_objective"].backward()
    assert all(p.grad is None or not p.grad.any() for p in loss.critic_network.parameters())


@pytest.mark.parametrize("critic_mode", ["shared", "per_segment"])
def test_clip_ppo_critic_loss_is_the_mean_per_head_mse(pendulum_setup, critic_mode):
    batch, actor = pendulum_setup
    loss, estimator = make_loss(actor, critic_mode, loss_critic_type="l2", critic_coeff=1.0)
    losses = loss(batch.clone())
    with torch.no_grad():
        data = estimator(batch.clone())
        value = loss.critic_network(data.clone())["state_value"]
    width = 1 if critic_mode == "shared" else M
    assert data["value_target"].shape == value.shape == (2, 12, width)
    per_head = ((value - data["value_target"]) ** 2).mean(dim=(0, 1))  # one MSE per head
    torch.testing.assert_close(losses["loss_critic"], per_head.mean())


def test_precomputed_advantage_then_minibatches(pendulum_setup):
    batch, actor = pendulum_setup
    loss, estimator = make_loss(actor, "per_segment")
    inside = loss(batch.clone())
    with torch.no_grad():
        full = estimator(batch.clone())  # the recommended use: the whole [N, T] batch
    outside = loss(full.clone())  # the advantage is present, so the loss does not recompute it
    torch.testing.assert_close(outside["loss_objective"], inside["loss_objective"])
    flat = full.reshape(-1)
    minibatch_losses = [loss(flat[index])["loss_objective"] for index in torch.arange(24).split(8)]
    torch.testing.assert_close(torch.stack(minibatch_losses).mean(), inside["loss_objective"])
    # Recomputing on a flattened batch would chain the two rows into one trajectory.
    with torch.no_grad():
        wrong = estimator(flat.exclude("advantage", "value_target"))
    assert not torch.allclose(wrong["advantage"], flat["advantage"])


def test_make_value_estimator_with_the_class(pendulum_setup):
    batch, actor = pendulum_setup
    critic = ValueOperator(nn.Linear(2, 1), in_keys=["observation"])
    loss = ClipPPOLoss(actor, critic)
    loss.make_value_estimator(FrequencyDecompositionReturn, gamma=0.99, lmbda=0.95, value_network=critic)
    assert isinstance(loss.value_estimator, FrequencyDecompositionReturn)
    assert torch.isfinite(loss(batch.clone())["loss_objective"])


def test_loss_set_keys_forwards_every_key_but_keeps_the_estimators_reward_key(pendulum_setup):
    batch, actor = pendulum_setup
    loss, estimator = make_loss(actor, "per_segment")
    estimator.set_keys(reward="fd_reward")
    assert loss.value_estimator.tensor_keys.reward == "fd_reward"  # make_value_estimator keeps it
    # torchrl 0.15: any loss.set_keys(...) resends all of the loss's keys, its default reward="reward" too:
    # the estimator keeps the reward key it was given, and says so once.
    with pytest.warns(UserWarning, match=r"the loss forwarded reward='reward'; keeping the estimator's reward='fd_reward'"):
        loss.set_keys(value_target="fd_value_target")
    assert estimator.tensor_keys.value_target == "fd_value_target"
    assert estimator.tensor_keys.reward == "fd_reward"
    with torch.no_grad():
        assert "fd_value_target" in estimator(batch.clone())
    # the estimator's own call back to "reward" is honoured, and a loss's explicit choice reaches it
    estimator.set_keys(reward="reward")
    loss.set_keys(value_target="fd_value_target")
    assert estimator.tensor_keys.reward == "reward"
    loss.set_keys(reward="fd_reward")
    assert estimator.tensor_keys.reward == "fd_reward"
    assert torch.isfinite(loss(batch.clone())["loss_critic"])
