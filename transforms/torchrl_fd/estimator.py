"""``FrequencyDecompositionReturn``: GAE on frequency-decomposed rewards (eq. 8-10), a TorchRL value estimator."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase, unravel_key
from tensordict.nn import TensorDictModuleBase
from torch import Tensor
from torchrl.objectives.value import GAE

from torchrl_fd.decomposition import (
    _check_base,
    _check_num_segments,
    decomposition_capacity,
    frequency_decompose,
    frequency_recompose,
    segment_weights,
)

__all__ = ["CRITIC_MODES", "FrequencyDecompositionReturn"]

CRITIC_MODES = ("shared", "per_segment")
"""Critic layouts of :class:`FrequencyDecompositionReturn`: one V_FD head, or one head per segment."""


class FrequencyDecompositionReturn(GAE):
    """Generalized advantage estimation on frequency-decomposed rewards (FD-PPO, eq. 8-10).

    The reward at ``("next", reward_key)`` is split into M components r^j (eq. 7), unless it
    already has M entries in its last dimension (the output of
    :class:`~torchrl_fd.FrequencyDecomposition`, e.g. after ``set_keys(reward="fd_reward")``).
    Then :class:`~torchrl.objectives.value.GAE` itself runs (this class subclasses it), so every
    boundary and option of GAE applies unchanged: the next state's value is bootstrapped through
    truncation (``done & ~terminated``) and dropped at termination, the ``valid`` padding mask
    (``set_keys(valid=...)``), ``auto_reset_env``, ``group_key`` and ``shifted`` behave as in GAE,
    and ``vectorized`` has GAE's default.

    * ``critic="shared"``: the critic outputs ``state_value [..., 1]``, read as V_FD (eq. 9);
      GAE runs on ``r_FD = sum_j w_j r^j``. ``advantage`` and ``value_target`` are ``[..., 1]``;
      with ``lmbda=1`` the value target is the paper's Monte-Carlo G_FD (eq. 8) and the critic
      loss of :class:`~torchrl.objectives.ClipPPOLoss` is eq. (10)'s value term.
    * ``critic="per_segment"``: the critic outputs ``state_value [..., M]``, one head per
      segment; GAE runs per segment, so ``value_target`` is ``[..., M]`` (one regression target
      per head) and ``advantage = sum_j w_j A^j`` is ``[..., 1]``, so PPO clips one surrogate.

    With geometric weights and a shared critic this is exactly GAE on the raw reward (GAE is
    linear in the reward) as long as |r| stays within the capacity (k^M - 1)/(k - 1).

    Use it inside a loss with ``loss.make_value_estimator(estimator)`` (torchrl 0.15 accepts an
    instance and keeps its keys as they are). ``loss.set_keys(...)`` afterwards forwards *all*
    the loss's keys (advantage, value_target, value, reward, done, terminated) to the estimator;
    a reward key chosen on the estimator (``estimator.set_keys(reward="fd_reward")``) survives the
    loss forwarding its default ``"reward"``, with one warning naming both keys (set it on the loss,
    ``loss.set_keys(reward="fd_reward")``, to be explicit). Compute advantages on whole ``[N, T]``
    batches, never on flattened minibatches.

    Args:
        gamma: discount factor, in [0, 1].
        lmbda: GAE trace-decay parameter, in [0, 1] (1 gives Monte-Carlo returns).
        value_network: critic writing ``state_value`` (``[..., 1]`` or ``[..., M]``, see
            ``critic``); ``None`` to read ``state_value`` and ``("next", "state_value")`` from
            the data.
        k: decomposition base, > 1.
        num_segments: number of segments M, >= 1.
        weights: segment weights w_j: ``"uniform"``, ``"geometric"``, ``"sqrt"`` or M non-negative floats
            (see :func:`~torchrl_fd.segment_weights`).
        critic: ``"shared"`` (one V_FD head) or ``"per_segment"`` (M heads).
        warn_saturation: warn (``RuntimeWarning``) when more than this fraction of a batch's rewards
            exceeds the capacity (k^M - 1)/(k - 1) and is clipped; ``None`` (default) never checks.
        **gae_kwargs: every other keyword of :class:`~torchrl.objectives.value.GAE`
            (``average_gae``, ``differentiable``, ``vectorized``, ``skip_existing``, ``shifted``,
            ``device``, ``time_dim``, ``auto_reset_env``, ``group_key``, ...), with GAE's defaults.

    Raises:
        ValueError: for out-of-range arguments; at call time for a reward whose last dimension is
            neither 1 nor M, or a critic whose output width does not match ``critic``.
    """

    def __init__(
        self,
        *,
        gamma: float | Tensor,
        lmbda: float | Tensor,
        value_network: TensorDictModuleBase | None,
        k: float = 2.0,
        num_segments: int = 6,
        weights: str | Sequence[float] | Tensor = "uniform",
        critic: str = "shared",
        warn_saturation: float | None = None,
        **gae_kwargs: Any,
    ) -> None:
        if critic not in CRITIC_MODES:
            raise ValueError(f"critic must be one of {CRITIC_MODES}, got {critic!r}.")
        if warn_saturation is not None and not 0 <= warn_saturation < 1:
            raise ValueError(f"warn_saturation must be None or in [0, 1), got {warn_saturation!r}.")
        self._chosen_reward: Any = None  # a reward key set on the estimator itself (kept against a loss's default)
        gamma, lmbda = _discount(gamma, "gamma"), _discount(lmbda, "lmbda")
        super().__init__(gamma=gamma, lmbda=lmbda, value_network=value_network, **gae_kwargs)
        self.k = _check_base(k)
        self.num_segments = _check_num_segments(num_segments)
        self.critic = critic
        self.warn_saturation = warn_saturation
        self.register_buffer(
            "weights", segment_weights(weights, k=self.k, num_segments=self.num_segments, device=self._device)
        )

    @property
    def value_width(self) -> int:
        """Width of ``state_value`` expected from the critic: 1 (shared) or M (per segment)."""
        return 1 if self.critic == "shared" else self.num_segments

    def __repr__(self) -> str:
        weights = [round(w, 4) for w in self.weights.tolist()]
        return (f"{type(self).__name__}(k={self.k}, num_segments={self.num_segments}, weights={weights}, "
                f"critic={self.critic!r}, warn_saturation={self.warn_saturation}, gamma={float(self.gamma):.4g}, lmbda={float(self.lmbda):.4g}, "
                f"in_keys={self.in_keys}, out_keys={self.out_keys})")

    def set_keys(self, **kwargs: Any) -> None:
        """GAE's ``set_keys``; a loss forwarding its keys (``sample_log_prob`` among them) with the default
        ``reward`` keeps a reward key set on the estimator itself, and warns once naming both."""
        default = self.default_keys.reward
        reward = kwargs.get("reward")
        if reward is not None:
            forwarded = "sample_log_prob" in kwargs  # what ClipPPOLoss._forward_value_estimator_keys passes
            if forwarded and unravel_key(reward) == default and self._chosen_reward is not None:
                if not getattr(self, "_warned_keys", False):
                    warnings.warn(f"FrequencyDecompositionReturn: the loss forwarded reward={default!r}; keeping the "
                                  f"estimator's reward={self._chosen_reward!r} (call loss.set_keys(reward=...) to "
                                  "choose on the loss)", UserWarning, stacklevel=2)
                    self._warned_keys = True
                kwargs["reward"] = self._chosen_reward
            elif not forwarded:
                self._chosen_reward = None if unravel_key(reward) == default else unravel_key(reward)
        super().set_keys(**kwargs)

    def forward(self, tensordict: TensorDictBase, **kwargs: Any) -> TensorDictBase:
        """Write ``advantage [..., 1]`` and ``value_target`` (``[..., 1]`` shared, ``[..., M]`` per
        segment) for a ``[*B, T]`` batch, as :meth:`GAE.forward <torchrl.objectives.value.GAE.forward>`
        (same keyword arguments: ``params``, ``target_params``, ``time_dim``)."""
        if tensordict.batch_dims >= 1 and tensordict.get(("next", self.tensor_keys.reward), None) is None:
            raise KeyError(f"the reward {('next', self.tensor_keys.reward)!r} is missing from the data.")
        out: TensorDictBase = super().forward(tensordict, **kwargs)
        if self.critic == "per_segment":
            # One advantage per decision, so PPO clips one surrogate (eq. 10), not M. GAE skipped the
            # standardisation for the M segment advantages (see _normalize_advantage); do it on the sum.
            key = self.tensor_keys.advantage
            advantage = frequency_recompose(out.get(key), self.weights)
            if self.average_gae:
                valid = _optional_mask(out, self.tensor_keys.valid)
                advantage = super()._normalize_advantage(advantage, valid, groups=self._group_ids(out))
            out.set(key, advantage)
        return out

    def value_estimate(
        self,
        tensordict: TensorDictBase,
        params: TensorDictBase | None = None,
        target_params: TensorDictBase | None = None,
        time_dim: int | None = None,
        **kwargs: Any,
    ) -> Tensor:
        """Return the value target (G_FD with ``lmbda=1``, eq. 8) without touching ``tensordict``."""
        out = self.forward(tensordict.copy(), params=params, target_params=target_params, time_dim=time_dim)
        target: Tensor = out.get(self.tensor_keys.value_target)
        return target

    # GAE's subclass hooks (the ones MultiAgentGAE overrides; torchrl 0.15).

    def _prepare_signals(
        self, reward: Tensor, done: Tensor, terminated: Tensor, value: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        self._check_value_width(value)
        components = self._components(reward)
        if self.critic == "shared":
            # eq. (8): r_FD = sum_j w_j r^j, then one GAE (linear in the reward).
            return frequency_recompose(components, self.weights).to(value.dtype), done, terminated
        # One GAE per segment: the per-step boundaries broadcast to the M heads.
        return components.to(value.dtype), done.expand_as(components), terminated.expand_as(components)

    def _broadcast_optional(self, tensor: Tensor, value: Tensor) -> Tensor:
        return tensor.expand_as(value) if self.critic == "per_segment" else tensor

    def _normalize_advantage(
        self, adv: Tensor, valid: Tensor | None = None, groups: Tensor | None = None
    ) -> Tensor:
        if self.critic == "per_segment":
            return adv  # standardised after the segments are recombined, in forward
        normalized: Tensor = super()._normalize_advantage(adv, valid, groups=groups)
        return normalized

    def _components(self, reward: Tensor) -> Tensor:
        if reward.ndim == 0 or reward.shape[-1] not in (1, self.num_segments):
            raise ValueError(
                f"the reward at {('next', self.tensor_keys.reward)!r} must be [..., 1] (raw) or "
                f"[..., {self.num_segments}] (already decomposed), got shape {tuple(reward.shape)}."
            )
        if reward.shape[-1] == self.num_segments and self.num_segments != 1:
            components = reward
        else:
            # For M == 1 a decomposed reward c in [-1, 1] decomposes to itself: no ambiguity.
            components = frequency_decompose(reward, k=self.k, num_segments=self.num_segments)
        if self.warn_saturation is not None and components.numel():
            # The last segment full: |r| reached the capacity (beyond it, the excess is clipped).
            saturated = float((components[..., -1].abs() >= 1).float().mean())
            if saturated > self.warn_saturation:
                capacity = decomposition_capacity(self.k, self.num_segments)
                warnings.warn(f"FrequencyDecompositionReturn: {saturated:.1%} of the rewards reach the capacity "
                              f"{capacity:g} of k={self.k:g}, num_segments={self.num_segments} and are clipped "
                              f"(warn_saturation={self.warn_saturation:g}); raise num_segments or k",
                              RuntimeWarning, stacklevel=2)
        return components

    def _check_value_width(self, value: Tensor) -> None:
        if value.ndim == 0 or value.shape[-1] != self.value_width:
            width = value.shape[-1] if value.ndim else "a scalar"
            raise ValueError(
                f"critic={self.critic!r} with num_segments={self.num_segments} needs a critic output "
                f"{self.tensor_keys.value!r} of width {self.value_width}, got width {width} "
                f"(shape {tuple(value.shape)}); use critic="
                f"{'per_segment' if self.critic == 'shared' else 'shared'!r} or resize the critic's head."
            )


def _discount(value: float | Tensor, name: str) -> float | Tensor:
    """``value`` checked to lie in [0, 1]; a Python number becomes a float (GAE keeps an int as int64)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, Tensor)):
        raise ValueError(f"{name} must be a real number in [0, 1], got {value!r}.")
    if not bool(((torch.as_tensor(value) >= 0) & (torch.as_tensor(value) <= 1)).all()):
        raise ValueError(f"{name} must lie in [0, 1], got {value!r}.")
    return value.detach().clone() if isinstance(value, Tensor) else float(value)


def _optional_mask(tensordict: TensorDictBase, key: Any) -> Tensor | None:
    return None if key is None else tensordict.get(key, None)
