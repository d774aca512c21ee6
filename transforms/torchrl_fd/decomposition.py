"""Frequency decomposition of rewards (paper section III.A, eq. 6-8) as pure tensor functions.

A reward r is split into M "frequency" components. Segment i (0-based) covers the magnitudes
[(k^i - 1)/(k - 1), (k^(i+1) - 1)/(k - 1)], of length k^i; component i is the fraction of that segment
that |r| fills, signed like r (eq. 7). With the geometric weights k^i the components sum back to r
while |r| stays within the capacity (k^M - 1)/(k - 1); beyond it the decomposition saturates.

This is the decomposition of Spectral DQN (Dann & Thangarajah, ICLR 2021, "Adapting to reward
progressivity via spectral reinforcement learning").
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import torch
from torch import Tensor

__all__ = [
    "decomposition_capacity",
    "frequency_decompose",
    "frequency_recompose",
    "saturation_fraction",
    "segment_weights",
]

WEIGHT_SCHEMES = ("geometric", "uniform", "sqrt")
"""Named segment-weight schemes of :func:`segment_weights` (case-insensitive)."""


def _check_base(k: float) -> float:
    if isinstance(k, bool) or not isinstance(k, numbers.Real) or not math.isfinite(k) or k <= 1:
        raise ValueError(f"k must be a finite real number > 1 (the decomposition base), got {k!r}.")
    return float(k)


def _check_num_segments(num_segments: int) -> int:
    if isinstance(num_segments, bool) or not isinstance(num_segments, numbers.Integral) or num_segments < 1:
        raise ValueError(f"num_segments must be an integer >= 1, got {num_segments!r}.")
    return int(num_segments)


def _compute_dtype(dtype: torch.dtype) -> torch.dtype:
    # Half-precision rewards are decomposed in float32 and cast back: k^i and the segment
    # offsets lose too many bits in float16/bfloat16.
    return torch.promote_types(dtype, torch.float32)


def decomposition_capacity(k: float = 2.0, num_segments: int = 6) -> float:
    """Largest |r| that ``num_segments`` segments of base ``k`` can represent.

    Args:
        k: decomposition base, > 1.
        num_segments: number of segments M, >= 1.

    Returns:
        (k^M - 1) / (k - 1), the sum of the segment lengths k^0 ... k^(M-1) (eq. 6 with i = M + 1).

    Raises:
        ValueError: if ``k`` or ``num_segments`` is out of range.
    """
    k = _check_base(k)
    num_segments = _check_num_segments(num_segments)
    return (k**num_segments - 1.0) / (k - 1.0)


def frequency_decompose(reward: Tensor, *, k: float = 2.0, num_segments: int = 6) -> Tensor:
    """Decompose rewards into their frequency components (eq. 7).

    Component i (0-based) is ``sign(r) * clamp((|r| - (k^i - 1)/(k - 1)) / k^i, 0, 1)``: the filled
    fraction of segment i, whose lower end is the sum of the previous segment lengths (eq. 6).
    For r = 9, k = 2, M = 6 this gives (1, 1, 1, 0.25, 0, 0).

    Args:
        reward: rewards of shape ``[..., 1]`` (TorchRL's reward layout). Floating dtypes are kept;
            integer or boolean rewards give the default floating dtype.
        k: decomposition base, > 1.
        num_segments: number of components M, >= 1.

    Returns:
        Components of shape ``[..., M]`` in [-1, 1], on the device of ``reward``.

    Raises:
        ValueError: if the last dimension of ``reward`` is not 1, or ``k`` / ``num_segments`` is
            out of range.
    """
    k = _check_base(k)
    num_segments = _check_num_segments(num_segments)
    if reward.ndim == 0 or reward.shape[-1] != 1:
        raise ValueError(
            f"reward must have a trailing dimension of size 1 ([..., 1], TorchRL's reward layout), "
            f"got shape {tuple(reward.shape)}; use reward.unsqueeze(-1) for a [...] tensor."
        )
    out_dtype = reward.dtype if reward.is_floating_point() else torch.get_default_dtype()
    work = reward.to(_compute_dtype(out_dtype))
    powers = k ** torch.arange(num_segments, device=reward.device, dtype=work.dtype)
    # eq. (6): what is left of |r| once the segments before i, of lengths k^0 .. k^(i-1), are full.
    lower_ends = (powers - 1.0) / (k - 1.0)
    fill = ((work.abs() - lower_ends) / powers).clamp(0.0, 1.0)
    return (work.sign() * fill).to(out_dtype)


def segment_weights(
    scheme: str | Sequence[float] | Tensor,
    *,
    k: float = 2.0,
    num_segments: int = 6,
    dtype: torch.dtype | None = None,
    device: torch.device | str | None = None,
) -> Tensor:
    """Weights w_j of the frequency segments in the recombined return (eq. 8).

    Args:
        scheme: ``"geometric"`` (w_i = k^i: the components sum back to r exactly while
            |r| <= :func:`decomposition_capacity`, so FD returns equal ordinary returns),
            ``"uniform"`` (all ones: |r| is compressed roughly like log_k(1 + (k - 1)|r|), the
            paper's "different weights to balance the return"), ``"sqrt"`` (w_i = k^(i/2): a
            compression between the two, uav-rl's FD-PPO default), or M finite, non-negative
            weights (a sequence or a 1-D tensor). Names are case-insensitive.
        k: decomposition base, > 1.
        num_segments: number of segments M, >= 1.
        dtype: dtype of the result; defaults to ``torch.get_default_dtype()`` (or the dtype of a
            floating tensor ``scheme``).
        device: device of the result; defaults to the CPU (or the device of a tensor ``scheme``).

    Returns:
        A tensor of shape ``[M]``.

    Raises:
        ValueError: for an unknown scheme name, a wrong number of weights, negative or non-finite
            weights, or ``k`` / ``num_segments`` out of range.
    """
    k = _check_base(k)
    num_segments = _check_num_segments(num_segments)
    if isinstance(scheme, str):
        scheme = scheme.lower()
        if scheme not in WEIGHT_SCHEMES:
            raise ValueError(
                f"weights must be one of {WEIGHT_SCHEMES} or a sequence of {num_segments} finite, "
                f"non-negative floats, got {scheme!r}."
            )
        dtype = dtype or torch.get_default_dtype()
        if scheme == "uniform":
            return torch.ones(num_segments, dtype=dtype, device=device)
        exponents = torch.arange(num_segments, dtype=torch.float64, device=device)
        if scheme == "sqrt":
            exponents = exponents / 2
        return (k**exponents).to(dtype)

    if isinstance(scheme, Tensor):
        values = scheme.detach()
        if dtype is None and values.is_floating_point():
            dtype = values.dtype
        if device is None:
            device = values.device
    else:
        try:
            items = list(scheme)
        except TypeError:
            raise ValueError(
                f"weights must be one of {WEIGHT_SCHEMES} or a sequence of {num_segments} finite, "
                f"non-negative floats, got {scheme!r}."
            ) from None
        if any(isinstance(w, bool) or not isinstance(w, numbers.Real) for w in items):
            raise ValueError(f"weights must be real numbers, got {scheme!r}.")
        values = torch.tensor([float(w) for w in items], dtype=torch.float64)
    if values.ndim != 1 or values.numel() != num_segments:
        raise ValueError(
            f"weights must hold num_segments={num_segments} values (one per segment), "
            f"got {values.numel()} (shape {tuple(values.shape)}): {scheme!r}."
        )
    if not bool(torch.isfinite(values).all()) or bool((values < 0).any()):
        raise ValueError(f"weights must be finite and non-negative, got {scheme!r}.")
    return values.to(dtype=dtype or torch.get_default_dtype(), device=device)


def frequency_recompose(components: Tensor, weights: Tensor | Sequence[float]) -> Tensor:
    """Weighted sum of frequency components, the inner sum of eq. (8): ``sum_j w_j r^j``.

    Args:
        components: tensor of shape ``[..., M]`` (rewards, returns or advantages per segment).
        weights: M segment weights (see :func:`segment_weights`).

    Returns:
        A tensor of shape ``[..., 1]`` with the dtype and device of ``components``.

    Raises:
        ValueError: if the number of weights differs from the last dimension of ``components``.
    """
    weights = torch.as_tensor(weights, dtype=components.dtype, device=components.device)
    if components.ndim == 0 or weights.ndim != 1 or weights.numel() != components.shape[-1]:
        raise ValueError(
            f"components of shape {tuple(components.shape)} need one weight per segment "
            f"(a [{components.shape[-1] if components.ndim else '?'}] tensor), "
            f"got weights of shape {tuple(weights.shape)}."
        )
    return (components * weights).sum(dim=-1, keepdim=True)


def saturation_fraction(reward: Tensor, *, k: float = 2.0, num_segments: int = 6) -> float:
    """Fraction of rewards whose magnitude exceeds the decomposition capacity.

    A non-zero value means ``num_segments`` is too small for these rewards: the decomposition
    clips them at +-capacity, so even geometric weights no longer reproduce the reward.

    Args:
        reward: rewards of any shape (every element counts once).
        k: decomposition base, > 1.
        num_segments: number of segments M, >= 1.

    Returns:
        The fraction in [0, 1] of elements with |r| > (k^M - 1)/(k - 1); 0.0 for an empty tensor.
    """
    capacity = decomposition_capacity(k, num_segments)
    if reward.numel() == 0:
        return 0.0
    return (reward.abs() > capacity).double().mean().item()
