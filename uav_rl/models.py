"""Actor and critic builders that read their shapes from the env specs."""

from __future__ import annotations

from typing import Any

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.envs import EnvBase
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.modules.distributions import IndependentNormal

from uav_rl.config import AlgoConfig

ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU}


class StateIndependentScale(nn.Module):
    """Appends a std that does not depend on the state: learned (log-parameterised) or fixed.

    A fixed std follows the paper template's schedule through :meth:`set_std`.
    """

    def __init__(self, action_dim: int, *, init_std: float, learned: bool) -> None:
        super().__init__()
        log_std = torch.full((action_dim,), float(torch.tensor(init_std).log()))
        if learned:
            self.log_std = nn.Parameter(log_std)
        else:
            self.register_buffer("log_std", log_std)

    def forward(self, loc: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return loc, self.log_std.exp().expand_as(loc)

    def set_std(self, std: float) -> None:
        with torch.no_grad():
            self.log_std.fill_(float(torch.tensor(std).log()))


# (id(low), id(high)) -> the bound tensors (kept alive, so the ids stay theirs) and a TanhNormal built with them.
_BOUNDS: dict[tuple[int, int], tuple[torch.Tensor, torch.Tensor, TanhNormal, list[Any]]] = {}
_BOUNDS_KEPT = 64  # pairs of bounds remembered (one per actor built); beyond that the memory starts over


def _pin_inverses(transform: Any) -> list[Any]:
    """Build the inverse of ``transform`` (and of its parts) now and return strong references to them.

    A torch ``Transform`` makes its inverse on first use and keeps only a weak reference, so whether
    ``transform._inv`` is set depends on when the garbage collector last ran. torch.compile guards on it
    (algo.compile): a shared transform whose inverse comes and goes would recompile the loss. The inverses are
    stateless; pinned, ``_inv`` is always set and the guard always holds.
    """
    parts = [transform, *getattr(transform, "parts", ())]
    return [part.inv for part in parts]


class BoundedTanhNormal(TanhNormal):
    """TorchRL's ``TanhNormal`` for fixed action bounds: the same distribution, sample for sample and log-prob for
    log-prob, without redoing per call what depends on the bounds only.

    ``TanhNormal.__init__`` checks ``high > low``, tests whether the bounds are (-1, 1) and builds the tanh and
    affine transforms every time a distribution is made, which is every minibatch step of the update and every
    collector step. Here that is done once per pair of bound tensors (the actor passes the same two every call;
    change them in place and the memory is stale) and the transform, stateless with no cache, is shared. Any
    other ``TanhNormal`` argument falls back to ``TanhNormal`` itself.
    """

    def __init__(self, loc: torch.Tensor, scale: torch.Tensor, low: torch.Tensor, high: torch.Tensor,
                 **kwargs: Any) -> None:
        if kwargs:
            super().__init__(loc, scale, low=low, high=high, **kwargs)
            return
        key = (id(low), id(high))
        if key not in _BOUNDS or loc.device != _BOUNDS[key][2].device:
            if len(_BOUNDS) >= _BOUNDS_KEPT:
                _BOUNDS.clear()
            template = TanhNormal(loc.detach(), scale.detach(), low=low, high=high)
            _BOUNDS[key] = (low, high, template, _pin_inverses(template._t))
        template = _BOUNDS[key][2]
        self.tanh_loc, self._event_dims, self.device, self.upscale = False, min(1, loc.ndim), loc.device, 5.0
        self.non_trivial_max, self.non_trivial_min = template.non_trivial_max, template.non_trivial_min
        self.low, self.high, self._t = template.low, template.high, template._t
        self.update(loc, scale)


def _mlp(in_features: int, out_features: int, cfg: AlgoConfig, *, out_gain: float) -> nn.Module:
    net = MLP(
        in_features=in_features,
        out_features=out_features,
        num_cells=list(cfg.hidden_sizes),
        activation_class=ACTIVATIONS[cfg.activation],
    )
    # Orthogonal init as in CleanRL / the PPO implementation details; small output gain for the policy.
    for layer in net.modules():
        if isinstance(layer, nn.Linear):
            nn.init.orthogonal_(layer.weight, gain=2**0.5)
            nn.init.zeros_(layer.bias)
    last = [m for m in net.modules() if isinstance(m, nn.Linear)][-1]
    nn.init.orthogonal_(last.weight, gain=out_gain)
    return net


def build_actor(env: EnvBase, cfg: AlgoConfig) -> ProbabilisticActor:
    """A Gaussian policy over the yaw rate: TanhNormal within the action bounds, or the template's Normal."""
    obs_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.action_spec
    action_dim = action_spec.shape[-1]
    learned = cfg.policy == "tanh_normal"
    loc_net = _mlp(obs_dim, action_dim, cfg, out_gain=0.01)
    scale = StateIndependentScale(action_dim, init_std=cfg.action_std_init, learned=learned)
    module = TensorDictModule(nn.Sequential(loc_net, scale), in_keys=["observation"], out_keys=["loc", "scale"])
    if learned:
        # One bound per action dimension (the spec's are per UAV): any batch of observations can be acted on.
        bounds = {key: getattr(action_spec.space, key).reshape(-1, action_dim)[0] for key in ("low", "high")}
        distribution_class, kwargs = BoundedTanhNormal, bounds
    else:
        # The template samples an unbounded Gaussian and the env clamps the action.
        distribution_class, kwargs = IndependentNormal, {}
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=distribution_class,
        distribution_kwargs=kwargs,
        return_log_prob=True,
        default_interaction_type="random",
    )


def critic_width(cfg: AlgoConfig) -> int:
    """1, or M heads for the FD-PPO per-segment critic."""
    return cfg.fd.num_segments if cfg.fd is not None and cfg.fd.critic_heads == "per_segment" else 1


def build_critic(env: EnvBase, cfg: AlgoConfig) -> ValueOperator:
    obs_dim = env.observation_spec["observation"].shape[-1]
    net = _mlp(obs_dim, critic_width(cfg), cfg, out_gain=1.0)
    return ValueOperator(net, in_keys=["observation"], out_keys=["state_value"])


def policy_scale(actor: ProbabilisticActor) -> StateIndependentScale:
    """The std module inside an actor built by :func:`build_actor`."""
    return next(m for m in actor.modules() if isinstance(m, StateIndependentScale))


def policy_mean(actor: ProbabilisticActor) -> nn.Module:
    """The network inside an actor built by :func:`build_actor` that maps an observation to ``loc`` (the
    distribution's location before the tanh): the ``nn.Sequential(loc_net, scale)`` the actor's module wraps."""
    sequential = next(m for m in actor.modules() if isinstance(m, nn.Sequential)
                      and any(isinstance(part, StateIndependentScale) for part in m))
    return sequential[0]


__all__ = ["BoundedTanhNormal", "StateIndependentScale", "build_actor", "build_critic", "critic_width", "policy_mean", "policy_scale"]
