"""``FrequencyDecompositionReturn`` against independent computations: torchrl's GAE, hand-worked
examples and eq. (8) written as a loop. Its use inside ``ClipPPOLoss`` is in test_ppo_loss.py."""

from __future__ import annotations

import copy

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives.value import GAE

from torchrl_fd import (
    FrequencyDecomposition,
    FrequencyDecompositionReturn,
    frequency_decompose,
    segment_weights,
)

N, T, D, M = 3, 8, 4, 6
GAMMA, LMBDA = 0.9, 0.8


def make_batch(seed: int = 0, low: float = -20.0, high: float = 40.0) -> TensorDict:
    """[N, T] transitions; rewards within capacity 63; a termination, a truncation, an open row."""
    generator = torch.Generator().manual_seed(seed)
    done = torch.zeros(N, T, 1, dtype=torch.bool)
    terminated = torch.zeros_like(done)
    done[0, 3] = terminated[0, 3] = True
    done[1, 5] = True  # truncated: bootstrap through it
    return TensorDict(
        {
            "observation": torch.randn(N, T, D, generator=generator),
            "next": {
                "observation": torch.randn(N, T, D, generator=generator),
                "reward": torch.rand(N, T, 1, generator=generator) * (high - low) + low,
                "done": done,
                "terminated": terminated,
                "truncated": done & ~terminated,
            },
        },
        [N, T],
    )


def make_critic(width: int, seed: int = 0) -> TensorDictModule:
    torch.manual_seed(seed)
    return TensorDictModule(nn.Linear(D, width), in_keys=["observation"], out_keys=["state_value"])


def with_reward(data: TensorDict, reward: torch.Tensor) -> TensorDict:
    data = data.clone()
    data["next", "reward"] = reward
    return data


@pytest.mark.parametrize("vectorized", [True, False])
@pytest.mark.parametrize("lmbda", [0.8, 1.0])
def test_geometric_shared_equals_gae_on_raw_reward(vectorized, lmbda):
    # GAE is linear in the reward and geometric weights sum the components back to r.
    data, critic = make_batch(), make_critic(1)
    expected = GAE(gamma=GAMMA, lmbda=lmbda, value_network=critic, vectorized=vectorized)(data.clone())
    estimator = FrequencyDecompositionReturn(
        gamma=GAMMA, lmbda=lmbda, value_network=critic, weights="geometric", vectorized=vectorized
    )
    out = estimator(data.clone())
    assert out["advantage"].shape == out["value_target"].shape == (N, T, 1)
    torch.testing.assert_close(out["advantage"], expected["advantage"], rtol=1e-5, atol=1e-4)
    torch.testing.assert_close(out["value_target"], expected["value_target"], rtol=1e-5, atol=1e-4)


def test_uniform_shared_equals_gae_on_summed_components():
    data, critic = make_batch(), make_critic(1)
    summed = frequency_decompose(data["next", "reward"], num_segments=M).sum(-1, keepdim=True)
    expected = GAE(gamma=GAMMA, lmbda=LMBDA, value_network=critic)(with_reward(data, summed))
    out = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=critic)(data.clone())
    torch.testing.assert_close(out["advantage"], expected["advantage"])
    torch.testing.assert_close(out["value_target"], expected["value_target"])
    # and it is not plain GAE: large rewards are compressed
    plain = GAE(gamma=GAMMA, lmbda=LMBDA, value_network=critic)(data.clone())
    assert not torch.allclose(out["advantage"], plain["advantage"])


@pytest.mark.parametrize("vectorized", [True, False])
def test_per_segment_equals_separate_gaes(vectorized):
    data, critic = make_batch(), make_critic(M)
    weights = [0.5, 1.0, 2.0, 0.0, 3.0, 1.0]
    out = FrequencyDecompositionReturn(
        gamma=GAMMA,
        lmbda=LMBDA,
        value_network=critic,
        weights=weights,
        critic="per_segment",
        vectorized=vectorized,
    )(data.clone())
    assert out["advantage"].shape == (N, T, 1)
    assert out["value_target"].shape == (N, T, M)
    components = frequency_decompose(data["next", "reward"], num_segments=M)
    advantage = torch.zeros(N, T, 1)
    for j in range(M):
        head = TensorDictModule(
            lambda obs, j=j: critic.module(obs)[..., j : j + 1], ["observation"], ["state_value"]
        )
        gae_j = GAE(gamma=GAMMA, lmbda=LMBDA, value_network=head)(
            with_reward(data, components[..., j : j + 1])
        )
        torch.testing.assert_close(out["value_target"][..., j : j + 1], gae_j["value_target"])
        advantage += weights[j] * gae_j["advantage"]
    torch.testing.assert_close(out["advantage"], advantage)


def three_steps(done: list[bool], terminated: list[bool], state_value, next_state_value) -> TensorDict:
    """One row, rewards 1, 2, 3 (k = 2, M = 2: components (1, 0), (1, 0.5), (1, 1))."""

    def column(values, dtype=torch.float32):
        return torch.tensor(values, dtype=dtype).view(1, 3, -1)

    return TensorDict(
        {
            "state_value": column(state_value),
            "next": {
                "state_value": column(next_state_value),
                "reward": column([1.0, 2.0, 3.0]),
                "done": column(done, torch.bool),
                "terminated": column(terminated, torch.bool),
            },
        },
        [1, 3],
    )


# gamma = 0.5, lmbda = 1, uniform weights: r_FD = (1, 1.5, 2); V = (0.1, 0.2, 0.3), V' = (0.2, 0.3, 4.0).
# deltas with bootstrapping: 1 + 0.1 - 0.1 = 1.0, 1.5 + 0.15 - 0.2 = 1.45, 2 + 2 - 0.3 = 3.7.
@pytest.mark.parametrize(
    ("terminated_at_1", "advantage"),
    [
        # truncation at t = 1: A1 bootstraps V'1 and stops; A0 = 1.0 + 0.5 * 1.45
        (False, [1.725, 1.45, 3.7]),
        # termination at t = 1: delta1 = 1.5 - 0.2 = 1.3 (no bootstrap); A0 = 1.0 + 0.5 * 1.3
        (True, [1.65, 1.3, 3.7]),
    ],
)
@pytest.mark.parametrize("critic", ["shared", "per_segment"])
def test_truncation_vs_termination_by_hand(terminated_at_1, advantage, critic):
    done, terminated = [False, True, False], [False, terminated_at_1, False]
    estimator = FrequencyDecompositionReturn(
        gamma=0.5, lmbda=1.0, value_network=None, k=2.0, num_segments=2, weights="uniform", critic=critic
    )
    if critic == "shared":
        data = three_steps(done, terminated, [0.1, 0.2, 0.3], [0.2, 0.3, 4.0])
        expected_target = [a + v for a, v in zip(advantage, [0.1, 0.2, 0.3], strict=True)]
    else:
        # head 0 carries the values, head 1 is zero: by linearity the advantage is unchanged.
        data = three_steps(done, terminated, [[0.1, 0], [0.2, 0], [0.3, 0]], [[0.2, 0], [0.3, 0], [4.0, 0]])
        # head 0, rewards (1, 1, 1): deltas 1.0, 0.95 (0.8 if terminated), 2.7
        # head 1, rewards (0, 0.5, 1), zero values: deltas 0, 0.5, 1
        head0 = [1.0 + 0.5 * (0.8 if terminated_at_1 else 0.95), 0.8 if terminated_at_1 else 0.95, 2.7]
        head1 = [0.25, 0.5, 1.0]
        expected_target = [[h0 + v, h1] for h0, v, h1 in zip(head0, [0.1, 0.2, 0.3], head1, strict=True)]
    out = estimator(data)
    torch.testing.assert_close(out["advantage"].flatten(), torch.tensor(advantage))
    torch.testing.assert_close(out["value_target"].view(3, -1).squeeze(-1), torch.tensor(expected_target))


def test_monte_carlo_value_target_is_eq8():
    # lmbda = 1 and termination at the end: the value target is G_FD = sum_j sum_i gamma^i r_i^j w_j.
    rewards = [3.0, -5.0, 0.5, 12.0, 40.0]
    gamma, weights = 0.9, [1.0, 0.5, 2.0, 1.0, 0.25, 1.0]
    done = torch.zeros(1, 5, 1, dtype=torch.bool)
    done[0, -1] = True
    # consistent values, V(next s_t) = V(s_{t+1}), so they telescope away; the last is never used
    values = torch.randn(1, 6, 1)
    data = TensorDict(
        {
            "state_value": values[:, :5],
            "next": {
                "state_value": values[:, 1:],
                "reward": torch.tensor(rewards).view(1, 5, 1),
                "done": done,
                "terminated": done.clone(),
            },
        },
        [1, 5],
    )
    out = FrequencyDecompositionReturn(gamma=gamma, lmbda=1.0, value_network=None, weights=weights)(data)
    components = frequency_decompose(torch.tensor(rewards).view(5, 1), num_segments=M).tolist()
    expected = [
        sum(gamma ** (i - t) * components[i][j] * weights[j] for j in range(M) for i in range(t, 5))
        for t in range(5)
    ]
    torch.testing.assert_close(out["value_target"].flatten(), torch.tensor(expected))


def test_time_dimension_named_time():
    data, critic = make_batch(), make_critic(1)
    reference = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=critic)(data.clone())
    transposed = data.clone().transpose(0, 1).contiguous()  # [T, N]
    transposed.refine_names("time", None)
    out = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=critic)(transposed)
    torch.testing.assert_close(out["advantage"].transpose(0, 1), reference["advantage"])
    explicit = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=critic, time_dim=0)
    torch.testing.assert_close(
        explicit(data.clone().transpose(0, 1).contiguous())["advantage"].transpose(0, 1),
        reference["advantage"],
    )


@pytest.mark.parametrize("critic", ["shared", "per_segment"])
def test_already_decomposed_reward_gives_the_same_result(critic):
    data = make_batch()
    data = FrequencyDecomposition(num_segments=M)(data)  # adds ("next", "fd_reward")
    network = make_critic(1 if critic == "shared" else M)
    raw = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=network, critic=critic)
    decomposed = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=network, critic=critic)
    decomposed.set_keys(reward="fd_reward")
    torch.testing.assert_close(decomposed(data.clone())["advantage"], raw(data.clone())["advantage"])


@pytest.mark.parametrize(
    "options",
    [{"average_gae": True}, {"shifted": True}],
)
def test_options_match_gae(options):
    data, critic = make_batch(), make_critic(1)
    expected = GAE(gamma=GAMMA, lmbda=LMBDA, value_network=critic, **options)(data.clone())
    out = FrequencyDecompositionReturn(
        gamma=GAMMA, lmbda=LMBDA, value_network=critic, weights="geometric", **options
    )(data.clone())
    torch.testing.assert_close(out["advantage"], expected["advantage"], rtol=1e-5, atol=1e-4)
    torch.testing.assert_close(out["value_target"], expected["value_target"], rtol=1e-5, atol=1e-4)


def test_steps_to_next_obs_matches_gae():
    data, critic = make_batch(), make_critic(1)
    data["steps_to_next_obs"] = torch.randint(1, 4, (N, T, 1), generator=torch.Generator().manual_seed(1))
    expected = GAE(gamma=GAMMA, lmbda=LMBDA, value_network=critic)(data.clone())
    out = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=critic, weights="geometric")(
        data.clone()
    )
    torch.testing.assert_close(out["advantage"], expected["advantage"], rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize(("critic", "width"), [("shared", M), ("per_segment", 1), ("per_segment", 3)])
def test_critic_width_mismatch_is_a_clear_error(critic, width):
    estimator = FrequencyDecompositionReturn(
        gamma=GAMMA, lmbda=LMBDA, value_network=make_critic(width), critic=critic
    )
    expected = 1 if critic == "shared" else M
    with pytest.raises(ValueError, match=rf"critic='{critic}'.*width {expected}, got width {width}"):
        estimator(make_batch())


def test_reward_of_unexpected_width_is_rejected():
    data = with_reward(make_batch(), torch.zeros(N, T, 3))
    estimator = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=make_critic(1))
    with pytest.raises(ValueError, match=r"\[\.\.\., 1\] \(raw\) or \[\.\.\., 6\].*\(3, 8, 3\)"):
        estimator(data)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"critic": "both"}, r"critic must be one of \('shared', 'per_segment'\), got 'both'"),
        ({"gamma": 1.5}, "gamma must lie in"),
        ({"lmbda": -0.1}, "lmbda must lie in"),
        ({"gamma": "0.9"}, "gamma must be a real number"),
        ({"k": 1.0}, "k must be"),
        ({"num_segments": 0}, "num_segments must be"),
        ({"weights": "exponential"}, "weights must be one of"),
        ({"weights": [1.0, 2.0]}, "num_segments=6"),
    ],
)
def test_bad_arguments(kwargs, message):
    arguments = {"gamma": GAMMA, "lmbda": LMBDA, "value_network": make_critic(1), **kwargs}
    with pytest.raises(ValueError, match=message):
        FrequencyDecompositionReturn(**arguments)


def test_weights_and_buffers_follow_the_module():
    estimator = FrequencyDecompositionReturn(
        gamma=0.99, lmbda=0.95, value_network=make_critic(1), weights="geometric", k=3.0, num_segments=3
    )
    assert (
        estimator.weights.tolist()
        == segment_weights("geometric", k=3.0, num_segments=3).tolist()
        == [1, 3, 9]
    )
    state = estimator.state_dict()
    assert {"gamma", "lmbda", "weights"} <= set(state)
    assert estimator.double().weights.dtype == torch.float64


DEVICES = ["cpu", *(["cuda"] if torch.cuda.is_available() else [])]


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("critic", ["shared", "per_segment"])
def test_device_argument_and_data_device(device, critic):
    data, network = make_batch(), make_critic(1 if critic == "shared" else M)
    reference = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=network, critic=critic)
    expected = reference(data.clone())
    estimator = FrequencyDecompositionReturn(
        gamma=GAMMA,
        lmbda=LMBDA,
        value_network=copy.deepcopy(network).to(device),
        critic=critic,
        device=device,
    )
    assert estimator.weights.device.type == estimator.gamma.device.type == device
    out = estimator(data.clone().to(device))
    assert out["advantage"].device.type == out["value_target"].device.type == device
    torch.testing.assert_close(out["advantage"].cpu(), expected["advantage"], rtol=1e-5, atol=1e-4)
    torch.testing.assert_close(out["value_target"].cpu(), expected["value_target"], rtol=1e-5, atol=1e-4)


def test_value_estimate_returns_the_target_and_leaves_the_data_alone():
    data, critic = make_batch(), make_critic(M)
    estimator = FrequencyDecompositionReturn(
        gamma=GAMMA, lmbda=LMBDA, value_network=critic, critic="per_segment"
    )
    keys_before = set(data.keys(True, True))
    target = estimator.value_estimate(data)
    assert set(data.keys(True, True)) == keys_before
    torch.testing.assert_close(target, estimator(data.clone())["value_target"])


@pytest.mark.parametrize("reward_scale", [1.0, 0.25])
def test_defaults_match_gae_defaults_bit_for_bit(reward_scale):
    # Integer-valued rewards (times a power of two) decompose and recompose exactly in float32, so with
    # the same (default) kernel the two estimators do the same arithmetic.
    data, critic = make_batch(), make_critic(1)
    data["next", "reward"] = data["next", "reward"].round() * reward_scale
    expected = GAE(gamma=GAMMA, lmbda=LMBDA, value_network=critic)(data.clone())
    out = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=critic, weights="geometric")(
        data.clone()
    )
    assert torch.equal(out["advantage"], expected["advantage"])
    assert torch.equal(out["value_target"], expected["value_target"])


@pytest.mark.parametrize("critic_mode", ["shared", "per_segment"])
def test_valid_mask_and_auto_reset_behave_as_in_gae(critic_mode):
    """GAE's own options work: a padded tail masked by ``valid`` gives the unpadded result, zeros after."""
    data = make_batch()
    width = 1 if critic_mode == "shared" else M
    critic = make_critic(width)
    estimator = FrequencyDecompositionReturn(
        gamma=GAMMA, lmbda=LMBDA, value_network=critic, weights="uniform", critic=critic_mode
    )
    estimator.set_keys(valid="valid")
    valid = torch.ones(N, T, 1, dtype=torch.bool)
    valid[2, 6:] = False  # row 2: the last two steps are padding
    padded = data.clone()
    padded["valid"] = valid
    padded["next", "reward"][2, 6:] = 1.0e4  # garbage that must not leak into the valid steps
    out = estimator(padded)
    reference = estimator.__class__(gamma=GAMMA, lmbda=LMBDA, value_network=critic, weights="uniform",
                                    critic=critic_mode)(data[2:, :6].clone())
    torch.testing.assert_close(out["advantage"][2:, :6], reference["advantage"])
    assert (out["advantage"][2, 6:] == 0).all() and (out["value_target"][2, 6:] == 0).all()
    # auto_reset_env: GAE's option is accepted and changes only rows that hold a truncation.
    auto = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=critic, weights="uniform",
                                        critic=critic_mode, auto_reset_env=True)(data.clone())
    plain = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=critic, weights="uniform",
                                         critic=critic_mode)(data.clone())
    assert torch.equal(auto["advantage"][2], plain["advantage"][2])  # row 2 has no truncation


def test_repr_shows_the_decomposition():
    estimator = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=make_critic(1), k=3.0,
                                             num_segments=2, weights="uniform")
    text = repr(estimator)
    assert text.startswith("FrequencyDecompositionReturn(k=3.0, num_segments=2, weights=[1.0, 1.0], critic='shared'")


def test_saturation_warns_only_when_asked_and_above_the_threshold():
    import warnings

    data = with_reward(make_batch(), torch.full((N, T, 1), 100.0))  # > capacity 63 of k = 2, M = 6
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the default: no check, no warning
        FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=make_critic(1))(data.clone())
    asking = FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=make_critic(1), warn_saturation=0.5)
    with pytest.warns(RuntimeWarning, match=r"100.0% of the rewards reach the capacity 63 of k=2, num_segments=6"):
        asking(data.clone())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        asking(make_batch())  # rewards within [-20, 40]: nothing saturates
    with pytest.raises(ValueError, match=r"warn_saturation must be None or in \[0, 1\)"):
        FrequencyDecompositionReturn(gamma=GAMMA, lmbda=LMBDA, value_network=None, warn_saturation=1.5)
