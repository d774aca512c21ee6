"""``FrequencyDecomposition``: a stateless TorchRL transform that writes the eq. (7) components of the reward."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey, unravel_key
from torchrl.data import Bounded, Composite, TensorSpec
from torchrl.envs.transforms import Transform

from torchrl_fd.decomposition import _check_base, _check_num_segments, frequency_decompose

__all__ = ["FrequencyDecomposition"]


def _as_key_list(keys: NestedKey | Sequence[NestedKey], name: str) -> list[NestedKey]:
    if isinstance(keys, (str, tuple)):
        # A tuple is one nested key, as in TorchRL: ("agents", "reward"); a list holds several.
        keys = [keys]
    keys = [unravel_key(key) for key in keys]
    if not keys:
        raise ValueError(f"{name} must name at least one key, got an empty sequence.")
    return keys


def _with_next(key: NestedKey) -> NestedKey:
    return ("next", key) if isinstance(key, str) else ("next", *key)


class FrequencyDecomposition(Transform):
    """Writes the frequency components of the reward, ``fd_reward [..., M]``, next to the reward.

    The transform is stateless: component i of every reward r is
    ``sign(r) * clamp((|r| - (k^i - 1)/(k - 1)) / k^i, 0, 1)`` (eq. 7, see
    :func:`~torchrl_fd.frequency_decompose`). The original reward is kept, so the env then has two
    reward entries, ``reward [..., 1]`` and ``fd_reward [..., M]`` (a ``Bounded(-1, 1)`` spec):
    ``env.reward_key`` raises because it is ambiguous, and transforms that default to every reward
    key need the reward named, e.g. ``RewardSum(in_keys=["reward"])``.

    It works inside a :class:`~torchrl.envs.TransformedEnv` (during ``step`` the reward sits at the
    root of the ``"next"`` tensordict) and offline on collected batches, in a replay buffer or as
    an ``nn.Module`` (there the reward sits under ``("next", "reward")``): both a root key and its
    ``"next"`` counterpart are decomposed when present. The inverse pass leaves data untouched.

    Args:
        k: decomposition base, > 1 (the paper uses 2).
        num_segments: number of components M, >= 1.
        in_keys: reward keys to decompose; each entry must have a trailing dimension of 1.
        out_keys: where the components go, one per in key; must differ from the in keys.

    Raises:
        ValueError: for ``k`` or ``num_segments`` out of range, mismatched or overlapping keys.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl.envs.custom import PendulumEnv
        >>> env = TransformedEnv(PendulumEnv(), FrequencyDecomposition(k=2.0, num_segments=6))
        >>> env.rollout(3)["next", "fd_reward"].shape
        torch.Size([3, 6])
    """

    def __init__(
        self,
        *,
        k: float = 2.0,
        num_segments: int = 6,
        in_keys: NestedKey | Sequence[NestedKey] = ("reward",),
        out_keys: NestedKey | Sequence[NestedKey] = ("fd_reward",),
    ) -> None:
        in_keys = _as_key_list(in_keys, "in_keys")
        out_keys = _as_key_list(out_keys, "out_keys")
        if len(in_keys) != len(out_keys):
            raise ValueError(
                f"in_keys and out_keys must have the same length (one output per reward), "
                f"got {in_keys} and {out_keys}."
            )
        if set(in_keys) & set(out_keys):
            raise ValueError(
                f"out_keys must differ from in_keys: the original reward is kept next to its "
                f"components, got in_keys={in_keys} and out_keys={out_keys}."
            )
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        self.k = _check_base(k)
        self.num_segments = _check_num_segments(num_segments)

    def _apply_transform(self, reward: torch.Tensor) -> torch.Tensor:
        return frequency_decompose(reward, k=self.k, num_segments=self.num_segments)

    def _decompose_entries(self, tensordict: TensorDictBase) -> TensorDictBase:
        for in_key, out_key in zip(self.in_keys, self.out_keys, strict=True):
            found = False
            # In env.step the reward is at the root of the "next" tensordict; in collected data
            # (replay buffers, offline batches) it is under ("next", key).
            for source, dest in ((in_key, out_key), (_with_next(in_key), _with_next(out_key))):
                reward = tensordict.get(source, None)
                if reward is not None:
                    tensordict.set(dest, self._apply_transform(reward))
                    found = True
            if not found and not self.missing_tolerance:
                raise KeyError(
                    f"{type(self).__name__}: neither {in_key!r} nor {_with_next(in_key)!r} is in the "
                    f"tensordict (keys: {list(tensordict.keys(True, True))})."
                )
        return tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._decompose_entries(next_tensordict)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Decompose the reward of offline data (a batch, a replay-buffer sample) in place.

        Args:
            tensordict: data holding the reward at an in key, at ``("next", in_key)`` or both.

        Returns:
            The same tensordict with the components written at the matching out keys.
        """
        return self._decompose_entries(tensordict)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        # Nothing to undo: the reward is never modified, only complemented.
        return tensordict

    def transform_reward_spec(self, reward_spec: TensorSpec) -> TensorSpec:
        if not isinstance(reward_spec, Composite):
            raise TypeError(
                f"{type(self).__name__} adds entries to the full reward spec and needs a Composite, "
                f"got {type(reward_spec).__name__}."
            )
        for in_key, out_key in zip(self.in_keys, self.out_keys, strict=True):
            if in_key not in reward_spec.keys(True, True):
                raise KeyError(
                    f"{type(self).__name__}: reward key {in_key!r} is not in the env's reward spec "
                    f"(keys: {list(reward_spec.keys(True, True))})."
                )
            spec = reward_spec[in_key]
            if spec.shape[-1:] != torch.Size([1]):
                raise ValueError(
                    f"{type(self).__name__}: reward {in_key!r} must have a trailing dimension of 1, "
                    f"its spec has shape {tuple(spec.shape)}."
                )
            dtype = spec.dtype if spec.dtype.is_floating_point else torch.get_default_dtype()
            reward_spec[out_key] = Bounded(
                low=-1.0,
                high=1.0,
                shape=(*spec.shape[:-1], self.num_segments),
                dtype=dtype,
                device=spec.device,
            )
        return reward_spec

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(k={self.k}, num_segments={self.num_segments}, "
            f"in_keys={self.in_keys}, out_keys={self.out_keys})"
        )
