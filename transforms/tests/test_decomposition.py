"""The eq. (6)-(8) math: hand-worked values, validation and hypothesis properties."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from torchrl_fd import (
    decomposition_capacity,
    frequency_decompose,
    frequency_recompose,
    saturation_fraction,
    segment_weights,
)

PROPERTY = settings(max_examples=150, deadline=None)


def test_paper_example_r9_k2():
    # Section III.A: segments [0,1], [1,3], [3,7], [7,15]: 9 fills three and 2/8 of the fourth.
    components = frequency_decompose(torch.tensor([[9.0]]), k=2.0, num_segments=6)
    assert components.shape == (1, 6)
    assert components[0].tolist() == [1.0, 1.0, 1.0, 0.25, 0.0, 0.0]


def test_negative_reward_mirrors_positive():
    assert frequency_decompose(torch.tensor([-9.0]), k=2.0, num_segments=6).tolist() == [
        -1.0,
        -1.0,
        -1.0,
        -0.25,
        0.0,
        0.0,
    ]


def test_base_three_by_hand():
    # k = 3: segments [0,1], [1,4], [4,13]; r = 5 leaves 1 of the third segment's 9.
    components = frequency_decompose(torch.tensor([5.0], dtype=torch.float64), k=3.0, num_segments=3)
    torch.testing.assert_close(components, torch.tensor([1.0, 1.0, 1.0 / 9.0], dtype=torch.float64))
    # Geometric weights 1, 3, 9 give 1 + 3 + 1 = 5 back.
    assert frequency_recompose(components, segment_weights("geometric", k=3.0, num_segments=3)).item() == 5.0


@pytest.mark.parametrize(
    ("reward", "expected"),
    [
        (0.0, [0.0, 0.0, 0.0]),
        (0.5, [0.5, 0.0, 0.0]),
        (1.0, [1.0, 0.0, 0.0]),  # exactly the end of the first segment
        (3.0, [1.0, 1.0, 0.0]),
        (5.0, [1.0, 1.0, 0.5]),
        (7.0, [1.0, 1.0, 1.0]),  # capacity of three segments
        (100.0, [1.0, 1.0, 1.0]),  # saturated
    ],
)
def test_segment_boundaries_k2(reward, expected):
    assert frequency_decompose(torch.tensor([reward]), k=2.0, num_segments=3).tolist() == expected


def test_non_integer_base_by_hand():
    # k = 1.5: segment lengths 1, 1.5, 2.25 starting at 0, 1, 2.5; r = 2 fills 1 / 1.5 of the second.
    components = frequency_decompose(torch.tensor([2.0], dtype=torch.float64), k=1.5, num_segments=3)
    torch.testing.assert_close(components, torch.tensor([1.0, 2.0 / 3.0, 0.0], dtype=torch.float64))


def test_batch_shape_is_kept():
    reward = torch.arange(24, dtype=torch.float32).reshape(2, 3, 4, 1)
    assert frequency_decompose(reward, num_segments=5).shape == (2, 3, 4, 5)


@pytest.mark.parametrize("dtype", [torch.float16, torch.bfloat16, torch.float32, torch.float64])
def test_dtype_is_kept(dtype):
    components = frequency_decompose(torch.tensor([[9.0]], dtype=dtype), k=2.0, num_segments=6)
    assert components.dtype == dtype
    # 1 and 0.25 are exact in every floating format.
    assert components[0].tolist() == [1.0, 1.0, 1.0, 0.25, 0.0, 0.0]


def test_integer_reward_gives_default_float():
    components = frequency_decompose(torch.tensor([[9]]), k=2.0, num_segments=6)
    assert components.dtype == torch.get_default_dtype()
    assert components[0].tolist() == [1.0, 1.0, 1.0, 0.25, 0.0, 0.0]


def test_device_is_kept():
    # The meta device checks device propagation without an accelerator.
    components = frequency_decompose(torch.empty(4, 1, device="meta"), num_segments=3)
    assert components.device.type == "meta"
    assert components.shape == (4, 3)


@pytest.mark.parametrize("shape", [(), (3,), (3, 2), (2, 0)])
def test_reward_without_trailing_singleton_is_rejected(shape):
    with pytest.raises(ValueError, match=r"\[\.\.\., 1\]"):
        frequency_decompose(torch.zeros(shape))


@pytest.mark.parametrize("k", [1.0, 0.5, -2.0, math.inf, math.nan, True, "2"])
def test_bad_base_is_rejected(k):
    with pytest.raises(ValueError, match="k must be a finite real number > 1"):
        frequency_decompose(torch.zeros(1, 1), k=k)
    with pytest.raises(ValueError, match="k must be"):
        segment_weights("uniform", k=k)
    with pytest.raises(ValueError, match="k must be"):
        decomposition_capacity(k, 6)


@pytest.mark.parametrize("num_segments", [0, -1, 2.5, True, "6"])
def test_bad_num_segments_is_rejected(num_segments):
    with pytest.raises(ValueError, match="num_segments must be an integer >= 1"):
        frequency_decompose(torch.zeros(1, 1), num_segments=num_segments)
    with pytest.raises(ValueError, match="num_segments must be"):
        decomposition_capacity(2.0, num_segments)


def test_capacity_by_hand():
    assert decomposition_capacity(2.0, 6) == 63.0  # 1 + 2 + 4 + 8 + 16 + 32
    assert decomposition_capacity(3.0, 3) == 13.0  # 1 + 3 + 9
    assert decomposition_capacity(1.5, 2) == 2.5  # 1 + 1.5
    assert decomposition_capacity(2.0, 1) == 1.0


def test_saturation_fraction_counts_rewards_beyond_capacity():
    reward = torch.tensor([[0.0], [63.0], [63.5], [-100.0]])  # capacity 63: the last two saturate
    assert saturation_fraction(reward, k=2.0, num_segments=6) == 0.5
    assert saturation_fraction(reward, k=2.0, num_segments=7) == 0.0  # capacity 127
    assert saturation_fraction(torch.zeros(0, 1)) == 0.0


def test_segment_weights_schemes():
    assert segment_weights("geometric", k=2.0, num_segments=4).tolist() == [1.0, 2.0, 4.0, 8.0]
    # sqrt: k^(i/2); for k = 4 the exponents give whole numbers 1, 2, 4, 8.
    assert segment_weights("sqrt", k=4.0, num_segments=4).tolist() == [1.0, 2.0, 4.0, 8.0]
    assert segment_weights("SQRT", k=2.0, num_segments=3, dtype=torch.float64).tolist() == [1.0, 2**0.5, 2.0]
    assert segment_weights("Uniform", num_segments=2).tolist() == [1.0, 1.0]
    assert segment_weights("geometric", k=3.0, num_segments=3).tolist() == [1.0, 3.0, 9.0]
    assert segment_weights("uniform", num_segments=3).tolist() == [1.0, 1.0, 1.0]
    assert segment_weights([0.5, 0.0, 2.0], num_segments=3).tolist() == [0.5, 0.0, 2.0]
    explicit = segment_weights(torch.tensor([1.0, 2.0], dtype=torch.float64), num_segments=2)
    assert explicit.dtype == torch.float64 and explicit.tolist() == [1.0, 2.0]
    assert segment_weights("uniform", num_segments=2, dtype=torch.float64).dtype == torch.float64


@pytest.mark.parametrize(
    ("weights", "message"),
    [
        ("exponential", r"one of \('geometric', 'uniform', 'sqrt'\).*'exponential'"),
        ([1.0, 1.0], r"num_segments=3.*got 2"),
        (torch.ones(2, 3), r"num_segments=3"),
        ([1.0, -1.0, 1.0], r"finite and non-negative.*-1\.0"),
        ([1.0, math.nan, 1.0], r"finite and non-negative"),
        ([1.0, math.inf, 1.0], r"finite and non-negative"),
        ([1.0, "a", 1.0], r"real numbers.*'a'"),
        (3.0, r"one of \('geometric', 'uniform', 'sqrt'\).*3\.0"),
    ],
)
def test_bad_weights_are_rejected(weights, message):
    with pytest.raises(ValueError, match=message):
        segment_weights(weights, num_segments=3)


def test_recompose_by_hand():
    components = torch.tensor([[1.0, 1.0, 1.0, 0.25, 0.0, 0.0]])
    assert frequency_recompose(components, segment_weights("geometric")).tolist() == [[9.0]]
    assert frequency_recompose(components, segment_weights("uniform")).tolist() == [[3.25]]
    assert frequency_recompose(components, [0.0, 0.0, 0.0, 4.0, 0.0, 0.0]).tolist() == [[1.0]]


def test_uniform_weights_compress_logarithmically():
    # 39 fills five segments (capacity 31) and 8/32 of the sixth: 39 -> 5.25, as transforms/README.md notes.
    components = frequency_decompose(torch.tensor([[39.0], [63.0], [1.0]]), k=2.0, num_segments=6)
    assert frequency_recompose(components, segment_weights("uniform")).flatten().tolist() == [5.25, 6.0, 1.0]


def test_recompose_rejects_mismatched_weights():
    with pytest.raises(ValueError, match=r"shape \(2, 6\).*weights of shape \(3,\)"):
        frequency_recompose(torch.zeros(2, 6), torch.ones(3))


rewards = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, width=64)
bases = st.floats(min_value=1.05, max_value=8.0, allow_nan=False)
segment_counts = st.integers(min_value=1, max_value=10)


@PROPERTY
@given(reward=rewards, k=bases, num_segments=segment_counts)
def test_components_lie_in_unit_interval(reward, k, num_segments):
    components = frequency_decompose(
        torch.tensor([reward], dtype=torch.float64), k=k, num_segments=num_segments
    )
    assert bool(((components >= -1) & (components <= 1)).all())
    # every component shares the sign of the reward
    assert bool((components * reward >= 0).all())


@PROPERTY
@given(a=rewards, b=rewards, k=bases, num_segments=segment_counts)
def test_components_are_monotone_in_reward(a, b, k, num_segments):
    low, high = min(a, b), max(a, b)
    components = frequency_decompose(
        torch.tensor([[low], [high]], dtype=torch.float64), k=k, num_segments=num_segments
    )
    assert bool((components[0] <= components[1]).all())


@PROPERTY
@given(reward=rewards, k=bases, num_segments=segment_counts)
def test_decomposition_is_odd(reward, k, num_segments):
    both = frequency_decompose(
        torch.tensor([[reward], [-reward]], dtype=torch.float64), k=k, num_segments=num_segments
    )
    assert torch.equal(both[1], -both[0])


@PROPERTY
@given(fraction=st.floats(min_value=-1.0, max_value=1.0), k=bases, num_segments=segment_counts)
def test_geometric_weights_reconstruct_within_capacity(fraction, k, num_segments):
    capacity = decomposition_capacity(k, num_segments)
    reward = torch.tensor([fraction * capacity], dtype=torch.float64)
    components = frequency_decompose(reward, k=k, num_segments=num_segments)
    weights = segment_weights("geometric", k=k, num_segments=num_segments, dtype=torch.float64)
    torch.testing.assert_close(
        frequency_recompose(components, weights), reward, rtol=1e-12, atol=1e-9 * capacity
    )


@PROPERTY
@given(
    excess=st.floats(min_value=1.001, max_value=100.0),
    sign=st.sampled_from([-1.0, 1.0]),
    k=bases,
    num_segments=segment_counts,
)
def test_beyond_capacity_saturates_at_capacity(excess, sign, k, num_segments):
    capacity = decomposition_capacity(k, num_segments)
    reward = torch.tensor([sign * capacity * excess], dtype=torch.float64)
    components = frequency_decompose(reward, k=k, num_segments=num_segments)
    assert torch.equal(components, torch.full((num_segments,), sign, dtype=torch.float64))
    weights = segment_weights("geometric", k=k, num_segments=num_segments, dtype=torch.float64)
    torch.testing.assert_close(frequency_recompose(components, weights).item(), sign * capacity)
