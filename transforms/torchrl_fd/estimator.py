"""``FrequencyDecompositionReturn``: GAE on frequency-decomposed rewards (eq. 8-10), a TorchRL value estimator."""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from contextlib import nullcontext

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, dispatch, set_skip_existing
from torch import Tensor
from torchrl.objectives.utils import hold_out_net
from torchrl.objectives.value import ValueEstimatorBase
from torchrl.objectives.value.functional import (
    generalized_advantage_estimate,
    vec_generalized_advantage_estimate,
)

from torchrl_fd.decomposition import (
    _check_base,
    _check_num_segments,
    frequency_decompose,
    frequency_recompose,
    segment_weights,
)

try:
    from torch.compiler import is_dynamo_compiling
except ImportError:  # torch < 2.3
    from torch._dynamo import is_compiling as is_dynamo_compiling

__all__ = ["FrequencyDecompositionReturn"]

CRITIC_MODES = ("shared", "per_segment")


def _discount_buffer(value: float | Tensor, name: str, device: torch.device) -> Tensor:
    tensor = value.detach().clone() if isinstance(value, Tensor) else None
    if tensor is None:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ValueError(f"{name} must be a real number in [0, 1], got {value!r}.")
        tensor = torch.tensor(float(value))
    if not bool(((tensor >= 0) & (tensor <= 1)).all()):
        raise ValueError(f"{name} must lie in [0, 1], got {value!r}.")
    return tensor.to(device)


def _standardize(advantage: Tensor, valid: Tensor | None) -> Tensor:
    # Same statistics as torchrl's GAE(average_gae=True): unbiased std, floored at 1e-4.
    if valid is None:
        return (advantage - advantage.mean()) / advantage.std().clamp_min(1e-4)
    mask = valid.reshape(*valid.shape, *([1] * (advantage.ndim - valid.ndim))).expand_as(advantage)
    count = mask.sum().clamp_min(1)
    mean = advantage.masked_fill(~mask, 0).sum() / count
    var = (advantage - mean).masked_fill(~mask, 0).pow(2).sum() / (count - 1).clamp_min(1)
    return (advantage - mean) / var.sqrt().clamp_min(1e-4)


class FrequencyDecompositionReturn(ValueEstimatorBase):
    """Generalized advantage estimation on frequency-decomposed rewards (FD-PPO, eq. 8-10).

    The reward at ``("next", reward_key)`` is split into M components r^j (eq. 7), unless it
    already has M entries in its last dimension (the output of
    :class:`~torchrl_fd.FrequencyDecomposition`, e.g. after ``set_keys(reward="fd_reward")``).
    Then torchrl's functional GAE runs with the usual boundaries: the value of the next state is
    bootstrapped through truncation (``done & ~terminated``) and dropped at termination, exactly as
    in :class:`~torchrl.objectives.value.GAE`.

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
    the loss's keys (advantage, value_target, value, reward, done, terminated) to the estimator:
    set the reward key on the loss (``loss.set_keys(reward="fd_reward")``), not only on the
    estimator, or it falls back to ``"reward"``, which this estimator decomposes itself.
    Compute advantages on whole ``[N, T]`` batches, never on flattened minibatches.

    Args:
        gamma: discount factor, in [0, 1].
        lmbda: GAE trace-decay parameter, in [0, 1] (1 gives Monte-Carlo returns).
        value_network: critic writing ``state_value`` (``[..., 1]`` or ``[..., M]``, see
            ``critic``); ``None`` to read ``state_value`` and ``("next", "state_value")`` from
            the data.
        k: decomposition base, > 1.
        num_segments: number of segments M, >= 1.
        weights: segment weights w_j: ``"uniform"``, ``"geometric"`` or M non-negative floats
            (see :func:`~torchrl_fd.segment_weights`).
        critic: ``"shared"`` (one V_FD head) or ``"per_segment"`` (M heads).
        average_gae: standardize the advantage over the batch, as ``GAE(average_gae=True)``.
        differentiable: let gradients flow through the value estimates.
        vectorized: use torchrl's vectorized GAE (the loop version when compiling).
        skip_existing: passed to :func:`tensordict.nn.set_skip_existing` around the critic.
        shifted: call the critic once on a time-shifted sequence (see ``GAE``); keep ``False``
            unless ``("next", obs)[t] == obs[t + 1]`` holds away from resets.
        device: device of the buffers (gamma, lmbda, weights).
        time_dim: the time dimension of the batch; defaults to the dimension named ``"time"``,
            else the last one.
        deactivate_vmap: call the critic without ``vmap`` (needed for recurrent critics).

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
        average_gae: bool = False,
        differentiable: bool = False,
        vectorized: bool = True,
        skip_existing: bool | None = None,
        shifted: bool = False,
        device: torch.device | None = None,
        time_dim: int | None = None,
        deactivate_vmap: bool = False,
    ) -> None:
        if critic not in CRITIC_MODES:
            raise ValueError(f"critic must be one of {CRITIC_MODES}, got {critic!r}.")
        super().__init__(
            value_network=value_network,
            shifted=shifted,
            differentiable=differentiable,
            skip_existing=skip_existing,
            device=device,
            deactivate_vmap=deactivate_vmap,
        )
        self.k = _check_base(k)
        self.num_segments = _check_num_segments(num_segments)
        self.critic = critic
        self.average_gae = average_gae
        self.vectorized = vectorized
        self.time_dim = time_dim
        self.register_buffer("gamma", _discount_buffer(gamma, "gamma", self._device))
        self.register_buffer("lmbda", _discount_buffer(lmbda, "lmbda", self._device))
        self.register_buffer(
            "weights", segment_weights(weights, k=self.k, num_segments=self.num_segments, device=self._device)
        )

    @property
    def vectorized(self) -> bool:
        # The vectorized kernel has data-dependent shapes that dynamo cannot trace.
        return self._vectorized and not is_dynamo_compiling()

    @vectorized.setter
    def vectorized(self, value: bool) -> None:
        self._vectorized = bool(value)

    @property
    def value_width(self) -> int:
        """Width of ``state_value`` expected from the critic: 1 (shared) or M (per segment)."""
        return 1 if self.critic == "shared" else self.num_segments

    def _components(self, reward: Tensor) -> Tensor:
        if reward.ndim == 0 or reward.shape[-1] not in (1, self.num_segments):
            raise ValueError(
                f"the reward at {('next', self.tensor_keys.reward)!r} must be [..., 1] (raw) or "
                f"[..., {self.num_segments}] (already decomposed), got shape {tuple(reward.shape)}."
            )
        if reward.shape[-1] == self.num_segments and self.num_segments != 1:
            return reward
        # For M == 1 a decomposed reward c in [-1, 1] decomposes to itself: no ambiguity.
        return frequency_decompose(reward, k=self.k, num_segments=self.num_segments)

    def _values(
        self,
        tensordict: TensorDictBase,
        params: TensorDictBase | None,
        target_params: TensorDictBase | None,
    ) -> tuple[Tensor, Tensor, Tensor | None]:
        value_key = self.tensor_keys.value
        if self.value_network is None:
            value = tensordict.get(value_key, None)
            next_value = tensordict.get(("next", value_key), None)
            if value is None or next_value is None:
                raise KeyError(
                    f"no value_network was given, so {value_key!r} and {('next', value_key)!r} must be "
                    "in the data."
                )
            return value, next_value, tensordict.get("shifted_valid", None)
        # As GAE: the critic's parameters never receive gradients from the estimate.
        if params is not None:
            params = params.detach()
            if target_params is None:
                target_params = params.clone(False)
        held_out = params is None and target_params is None
        with hold_out_net(self.value_network) if held_out else nullcontext():
            value, next_value, shifted_valid = self._call_value_nets(
                data=tensordict,
                params=params,
                next_params=target_params,
                single_call=self.shifted,
                value_key=value_key,
                detach_next=True,
                vmap_randomness=self.vmap_randomness,
            )
        if shifted_valid is not None:
            tensordict.set("shifted_valid", shifted_valid)
        return value, next_value, shifted_valid

    def _check_value_width(self, value: Tensor) -> None:
        if value.ndim == 0 or value.shape[-1] != self.value_width:
            width = value.shape[-1] if value.ndim else "a scalar"
            raise ValueError(
                f"critic={self.critic!r} with num_segments={self.num_segments} needs a critic output "
                f"{self.tensor_keys.value!r} of width {self.value_width}, got width {width} "
                f"(shape {tuple(value.shape)}); use critic="
                f"{'per_segment' if self.critic == 'shared' else 'shared'!r} or resize the critic's head."
            )

    @dispatch
    def forward(
        self,
        tensordict: TensorDictBase,
        *,
        params: TensorDictBase | None = None,
        target_params: TensorDictBase | None = None,
        time_dim: int | None = None,
    ) -> TensorDictBase:
        """Write ``advantage`` and ``value_target`` for a ``[*B, T]`` batch of transitions.

        Args:
            tensordict: the batch, with the critic's inputs at the root and under ``"next"``,
                and ``("next", reward | done | terminated)``.
            params: critic parameters (functional use, as passed by torchrl losses).
            target_params: critic parameters for the next state; default ``params``.
            time_dim: overrides the constructor's ``time_dim``.

        Returns:
            ``tensordict``, updated in place with the advantage ``[..., 1]`` and the value target
            (``[..., 1]`` shared, ``[..., M]`` per segment), and the critic's ``state_value``.
        """
        if tensordict.batch_dims < 1:
            raise ValueError(
                f"expected a batch with a time dimension, got batch_size={tuple(tensordict.batch_size)}."
            )
        reward = tensordict.get(("next", self.tensor_keys.reward), None)
        if reward is None:
            raise KeyError(f"the reward {('next', self.tensor_keys.reward)!r} is missing from the data.")
        components = self._components(reward)
        skip = set_skip_existing(self.skip_existing) if self.skip_existing is not None else nullcontext()
        with skip, torch.set_grad_enabled(self.differentiable):
            value, next_value, shifted_valid = self._values(tensordict, params, target_params)
            self._check_value_width(value)
            time_dim = self._get_time_dim(time_dim, tensordict)
            # With shifted=True, the last retained step of each row becomes a truncation boundary.
            data = self._prepare_shifted_tensordict(tensordict, shifted_valid, time_dim)
            done = data.get(("next", self.tensor_keys.done))
            terminated = data.get(("next", self.tensor_keys.terminated), default=done)

            gamma = self.gamma.to(reward.device)
            lmbda = self.lmbda.to(reward.device)
            steps_to_next_obs = tensordict.get(self.tensor_keys.steps_to_next_obs, None)
            if steps_to_next_obs is not None:
                gamma = gamma ** steps_to_next_obs.view(*reward.shape[:-1], 1)

            if self.critic == "shared":
                # eq. (8): r_FD = sum_j w_j r^j, then one GAE, linear in the reward.
                signal = frequency_recompose(components, self.weights)
            else:
                # One GAE per segment: broadcast the per-step boundaries (and discounts) to M heads.
                signal = components
                done = done.expand_as(signal)
                terminated = terminated.expand_as(signal)
                if gamma.ndim:
                    gamma = gamma.expand_as(signal)
            gae = vec_generalized_advantage_estimate if self.vectorized else generalized_advantage_estimate
            advantage, value_target = gae(
                gamma,
                lmbda,
                value,
                next_value,
                signal.to(value.dtype),
                done=done,
                terminated=terminated,
                time_dim=time_dim,
            )
            if self.critic == "per_segment":
                # One advantage per decision, so PPO clips one surrogate (eq. 10), not M.
                advantage = frequency_recompose(advantage, self.weights)
            if self.average_gae:
                advantage = _standardize(advantage, shifted_valid)

        tensordict.set(self.tensor_keys.advantage, advantage)
        tensordict.set(self.tensor_keys.value_target, value_target)
        self._mask_shifted_output(tensordict, shifted_valid)
        return tensordict

    def value_estimate(
        self,
        tensordict: TensorDictBase,
        params: TensorDictBase | None = None,
        target_params: TensorDictBase | None = None,
        time_dim: int | None = None,
        **kwargs,
    ) -> Tensor:
        """Return the value target (G_FD with ``lmbda=1``, eq. 8) without touching ``tensordict``."""
        out = self.forward(tensordict.copy(), params=params, target_params=target_params, time_dim=time_dim)
        return out.get(self.tensor_keys.value_target)
