"""Value-target transforms: the critic regresses f(V) instead of V, for rewards of any scale.

``algo.value_norm`` (PPO and FD-PPO) and ``algo.fd.normalize_segments`` (FD-PPO) pick one:

* ``returns``: f(V) = (V - mu) / sigma with the running mean and std of the value targets (the returns) of
  every batch so far (the return normalisation of MAPPO's ValueNorm and of the PPO implementation details).
* ``popart``: ``returns`` whose critic output layer is rescaled whenever mu and sigma move, so the values it
  predicts are preserved (van Hasselt et al. 2016, "Learning values across many orders of magnitude").
* ``symlog``: f(V) = sign(V) log(1 + |V|) (DreamerV3), no statistics.
* ``segments`` (FD-PPO): f(V) = V / bound, bound the largest |V| the decomposed reward allows: each component
  lies in [-1, 1] (eq. 7), so a per-segment head's value is within 1 / (1 - gamma) (at most ``max_steps``), and
  the shared V_FD within that times sum_j w_j. Every head's target lies in [-1, 1] (Spectral DQN's critic).

The value estimator reads the critic through :meth:`ValueTransform.decode` (GAE needs values in reward units)
and the trainer :meth:`~ValueTransform.update`\\ s the statistics, then :meth:`~ValueTransform.encode`\\ s the
value targets that ClipPPOLoss regresses the critic on.
"""

from __future__ import annotations

import torch
from torch import nn


class ValueTransform(nn.Module):
    """f and its inverse over the critic's ``width`` outputs; stateless unless it keeps running statistics."""

    def encode(self, value: torch.Tensor) -> torch.Tensor:
        """Value (reward units) -> what the critic is trained to output."""
        raise NotImplementedError

    def decode(self, output: torch.Tensor) -> torch.Tensor:
        """The critic's output -> value (reward units)."""
        raise NotImplementedError

    def update(self, targets: torch.Tensor) -> None:
        """Fold a batch's value targets ``[..., width]`` into the statistics (no-op without statistics)."""


class Symlog(ValueTransform):
    def encode(self, value: torch.Tensor) -> torch.Tensor:
        return torch.sign(value) * torch.log1p(value.abs())

    def decode(self, output: torch.Tensor) -> torch.Tensor:
        return torch.sign(output) * torch.expm1(output.abs())


class Bounded(ValueTransform):
    """f(V) = V / bound, one fixed bound per output; decode clamps to [-bound, bound], the values that can occur,
    so every n-step (and TD(lambda)) target that bootstraps from it is within the bound too."""

    def __init__(self, bound: torch.Tensor) -> None:
        super().__init__()
        if not bool((bound > 0).all()):
            raise ValueError(f"bounds must be > 0, got {bound.tolist()}")
        self.register_buffer("bound", bound.clone())

    def encode(self, value: torch.Tensor) -> torch.Tensor:
        return value / self.bound

    def decode(self, output: torch.Tensor) -> torch.Tensor:
        return output.clamp(-1.0, 1.0) * self.bound


class RunningNorm(ValueTransform):
    """(V - mean) / std with the running mean and variance of every target seen (Chan et al.'s parallel update).

    Before the first update it is the identity (mean 0, std 1). ``std`` is floored at ``min_std``.
    With ``preserve`` (PopArt), each update also rescales ``output_layer`` so that decode(critic(s)) is the same
    before and after: W <- W sigma_old / sigma_new, b <- (sigma_old b + mu_old - mu_new) / sigma_new.
    """

    def __init__(self, width: int, *, output_layer: nn.Linear | None = None, min_std: float = 1e-4) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(width))
        self.register_buffer("var", torch.ones(width))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.min_std = min_std
        self.output_layer = [output_layer] if output_layer is not None else []  # a list: not a submodule

    @property
    def std(self) -> torch.Tensor:
        return self.var.sqrt().clamp_min(self.min_std)

    def encode(self, value: torch.Tensor) -> torch.Tensor:
        return (value - self.mean) / self.std

    def decode(self, output: torch.Tensor) -> torch.Tensor:
        return output * self.std + self.mean

    @torch.no_grad()
    def update(self, targets: torch.Tensor) -> None:
        flat = targets.reshape(-1, self.mean.shape[0]).to(self.mean.dtype)
        n = flat.shape[0]
        if n == 0:
            return
        batch_mean, batch_var = flat.mean(0), flat.var(0, unbiased=False)
        old_mean, old_std, old_count = self.mean.clone(), self.std, float(self.count)
        total = old_count + n
        delta = batch_mean - old_mean
        if old_count == 0:
            mean, var = batch_mean, batch_var
        else:
            mean = old_mean + delta * (n / total)
            var = (self.var * old_count + batch_var * n + delta**2 * (old_count * n / total)) / total
        self.mean.copy_(mean)
        self.var.copy_(var)
        self.count.fill_(total)
        for layer in self.output_layer:  # PopArt: keep decode(critic(s)) unchanged
            new_std = self.std
            layer.weight.mul_((old_std / new_std).unsqueeze(-1))
            layer.bias.copy_((old_std * layer.bias + old_mean - self.mean) / new_std)


def value_bound(gamma: float, max_steps: int) -> float:
    """The largest discounted sum of per-step rewards in [-1, 1]: 1 / (1 - gamma), at most ``max_steps``."""
    return float(max_steps) if gamma >= 1 else min(1.0 / (1.0 - gamma), float(max_steps))


def segment_bounds(gamma: float, max_steps: int, weights: torch.Tensor, per_segment: bool) -> torch.Tensor:
    """Bounds of :class:`Bounded` for FD-PPO: per head ``value_bound`` (per segment), or times sum_j w_j (shared)."""
    bound = value_bound(gamma, max_steps)
    if per_segment:
        return torch.full((weights.shape[0],), bound)
    return torch.tensor([bound * float(weights.sum())])


@torch.no_grad()
def match_initial_values(transform: Bounded, critic: nn.Module) -> None:
    """Divide the critic's output layer by the bounds, so the values it starts with (decoded) are those of the
    untransformed critic. Without it an initial output of ~±1 decodes to ~±bound (100 per head at gamma 0.99):
    the lambda-returns bootstrap from that noise, which swamps the [-1, 1] components in every advantage
    (measured: 0-54 % success on mixed at 100k frames, docs/studies/reward-scale.md)."""
    layer = output_layer(critic)
    layer.weight.div_(transform.bound.to(layer.weight).unsqueeze(-1))
    layer.bias.div_(transform.bound.to(layer.bias))


def output_layer(critic: nn.Module) -> nn.Linear:
    """The critic's last ``nn.Linear`` (the one PopArt rescales)."""
    layers = [m for m in critic.modules() if isinstance(m, nn.Linear)]
    if not layers:
        raise ValueError("popart: the critic has no nn.Linear output layer to rescale")
    return layers[-1]


__all__ = ["Bounded", "RunningNorm", "Symlog", "ValueTransform", "match_initial_values", "output_layer",
           "segment_bounds", "value_bound"]
