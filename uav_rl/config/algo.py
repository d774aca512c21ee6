"""The ``algo`` group of the training config: PPO's hyper-parameters (:class:`AlgoConfig`) and FD-PPO's frequency
decomposition (:class:`FDConfig`), each validating itself (see :mod:`uav_rl.config.train`)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

from uav_rl.config.checks import check, check_at_least, check_finite_at_least, check_positive_finite

ALGORITHMS = ("ppo", "fdppo")
POLICIES = ("tanh_normal", "gaussian")
CRITIC_LOSSES = ("l2", "l1", "smooth_l1")  # torchrl.objectives.utils.distance_loss
VALUE_NORMS = ("none", "returns", "popart", "symlog")  # the transforms of uav_rl.value_norm (build.py builds them)
# What torchrl_fd accepts (torchrl_fd.CRITIC_MODES, torchrl_fd.WEIGHT_SCHEMES), spelled here rather than imported:
# torchrl_fd imports torchrl.objectives, which an app that only flies a policy (fly, evaluate, the API) must not
# pay for at start-up (issue #36). tests/test_config.py checks they are torchrl_fd's.
CRITIC_HEADS = ("shared", "per_segment")
WEIGHT_SCHEMES = ("geometric", "uniform", "sqrt")
FLOAT32_MAX = 3.4028234663852886e38
"""torch.finfo(torch.float32).max."""
MAX_HIDDEN_WIDTH = 2**16
"""The widest hidden layer ``algo.hidden_sizes`` may ask for."""
MAX_HIDDEN_WEIGHTS = 2**25
"""The most weights ``algo.hidden_sizes`` may put between its hidden layers: 128 MiB in float32, 0.5 GiB with their
gradients and Adam's two moments, per network (e.g. [4096, 4096] and [2048, 2048, 2048, 2048] fit)."""


@dataclass
class FDConfig:
    """``algo.fd``: the frequency decomposition of FD-PPO (torchrl_fd.FrequencyDecompositionReturn)."""

    k: float = 2.0
    """Base of the frequency decomposition, eq. (6)-(7)."""
    num_segments: int = 6
    """M, the number of frequency segments, eq. (8)."""
    weights: Any = "sqrt"
    """Segment weights ω_j of eq. (8): geometric (k^j: exactly PPO), uniform (the paper), sqrt (k^(j/2), our
    default) or a list of M non-negative numbers."""
    critic_heads: str = "shared"
    """``shared`` (one V_FD head, eq. 9) or ``per_segment`` (one value head per frequency segment)."""
    normalize_segments: bool = False
    """Regress each head on its value target divided by the largest value the decomposition allows, so every
    target lies in [-1, 1] (Spectral DQN's critic; uav_rl.value_norm). Not combined with ``algo.value_norm``."""

    def __post_init__(self) -> None:
        check(math.isfinite(self.k) and self.k > 1, "algo.fd.k", self.k, "a finite number > 1")
        check_at_least("algo.fd.num_segments", self.num_segments, 1)
        # The decomposition's widest segment, k ** (M - 1), is computed in float32 (torchrl_fd): past its range
        # every return is inf and the first update's loss NaN.
        widest = int(math.log(FLOAT32_MAX) / math.log(self.k)) + 1
        check(self.num_segments <= widest, "algo.fd.num_segments", self.num_segments,
              f"<= {widest} with algo.fd.k={self.k:g} (k ** (num_segments - 1) must stay finite in float32)")
        check(self.critic_heads in CRITIC_HEADS, "algo.fd.critic_heads", self.critic_heads, f"one of {CRITIC_HEADS}")
        weights = self.weights
        if isinstance(weights, str):
            check(weights.lower() in WEIGHT_SCHEMES, "algo.fd.weights", weights, f"one of {WEIGHT_SCHEMES} or a list")
        else:
            values = list(weights)
            check(len(values) == self.num_segments, "algo.fd.weights", values,
                  f"a list of algo.fd.num_segments={self.num_segments} numbers")
            check(all(isinstance(w, (int, float)) and math.isfinite(w) and w >= 0 for w in values),
                  "algo.fd.weights", values, "finite, non-negative numbers")


@dataclass
class AlgoConfig:
    """The ``algo`` group: PPO hyper-parameters; ``fd`` turns PPO into FD-PPO."""

    name: str = "ppo"
    """The algorithm's label in run names and summaries: ``ppo`` (no ``fd``) or ``fdppo`` (with ``fd``)."""
    gamma: float = 0.99
    """Discount factor (paper section V.A)."""
    lmbda: float = 0.95
    """GAE lambda; 1.0 gives the paper's Monte-Carlo returns."""
    clip_epsilon: float = 0.2
    """PPO clip range ε (paper section V.A)."""
    epochs: int = 10
    """Passes over each collected batch (the paper's template uses K = 80 full-batch epochs)."""
    frames_per_batch: int = 2048
    """Frames collected between updates (num_envs x steps)."""
    minibatch_size: int = 256
    """Frames per gradient step (8 per batch and epoch by default: 80 Adam steps per batch; 512 solves mixed
    faster but PPO on dense worse, docs/PERFORMANCE.md)."""
    lr_actor: float = 3.0e-4
    """Actor learning rate (paper section V.A)."""
    lr_critic: float = 1.0e-3
    """Critic learning rate (the template's 1e-3)."""
    anneal_lr: bool = False
    """Decay both learning rates linearly to 0 over total_frames."""
    entropy_coeff: float = 0.0
    """Entropy bonus c2 of eq. (5)/(10)."""
    critic_coeff: float = 0.5
    """Value-loss weight c1 of eq. (5)/(10)."""
    max_grad_norm: float = 0.5
    """Global gradient-norm clip."""
    normalize_advantage: bool = True
    """Standardise advantages per minibatch (ours; the template does it per batch)."""
    hidden_sizes: list[int] = field(default_factory=lambda: [64, 64])
    """Hidden layer widths of both actor and critic MLPs."""
    activation: str = "tanh"
    """Hidden activation: tanh or relu."""
    policy: str = "tanh_normal"
    """``tanh_normal`` (learned state-independent std, squashed to the yaw-rate bounds) or ``gaussian``
    (the template's fixed std, decayed on a schedule; the env clamps the action)."""
    action_std_init: float = 0.6
    """Initial std of the action distribution (the template's 0.6)."""
    action_std_decay: float = 0.05
    """gaussian only: std decrement per ``action_std_decay_frames`` (the template's 0.05)."""
    action_std_decay_frames: int = 250_000
    """gaussian only: frames between std decrements (the template's 250k)."""
    action_std_min: float = 0.1
    """gaussian only: std floor (the template's 0.1)."""
    critic_loss: str = "l2"
    """Value-loss type of ClipPPOLoss: l2 (the template's MSE), l1 or smooth_l1."""
    adam_eps: float = 1.0e-5
    """Adam's epsilon (CleanRL / the PPO implementation details use 1e-5, not torch's 1e-8)."""
    value_norm: str = "none"
    """What the critic regresses: ``none`` (the value), ``returns`` (standardised by the running mean and std of
    the returns), ``popart`` (``returns`` with the output layer rescaled to preserve the values) or ``symlog``
    (DreamerV3); see uav_rl.value_norm."""
    fd: FDConfig | None = None
    """FD-PPO's frequency decomposition; absent (null) for PPO, which runs GAE on the raw reward."""
    compile: bool = False
    """torch.compile the ClipPPOLoss of the update (its forward and, through AOTAutograd, its backward; inductor):
    a minibatch step in ~0.6x eager's time on CPU, after seconds of compilation before the first update (2-18 s
    measured with inductor's on-disk cache warm; more the first time on a machine), so it pays on long runs only
    (docs/PERFORMANCE.md, update-levers). Float rounding differs from eager (~1e-7; with entropy_coeff > 0 the
    entropy's random sample differs too); same-seed runs with it reproduce each other."""

    def __post_init__(self) -> None:
        check(self.name in ALGORITHMS, "algo.name", self.name, f"one of {ALGORITHMS}")
        check(0 < self.gamma <= 1, "algo.gamma", self.gamma, "in (0, 1]")
        check(0 <= self.lmbda <= 1, "algo.lmbda", self.lmbda, "in [0, 1]")
        check(self.clip_epsilon > 0, "algo.clip_epsilon", self.clip_epsilon, "> 0")
        check_positive_finite("algo.clip_epsilon", self.clip_epsilon)
        for name in ("lr_actor", "lr_critic"):
            check_positive_finite(f"algo.{name}", getattr(self, name))
        for name in ("epochs", "frames_per_batch", "minibatch_size"):
            check_at_least(f"algo.{name}", getattr(self, name), 1)
        check(self.minibatch_size <= self.frames_per_batch, "algo.minibatch_size", self.minibatch_size,
              f"<= algo.frames_per_batch ({self.frames_per_batch})")
        check(self.frames_per_batch % self.minibatch_size == 0, "algo.minibatch_size", self.minibatch_size,
              f"a divisor of algo.frames_per_batch ({self.frames_per_batch}), so every epoch sees every frame once")
        check(self.policy in POLICIES, "algo.policy", self.policy, f"one of {POLICIES}")
        check(self.activation in ("tanh", "relu"), "algo.activation", self.activation, "tanh or relu")
        check(len(self.hidden_sizes) >= 1 and all(h >= 1 for h in self.hidden_sizes), "algo.hidden_sizes",
              list(self.hidden_sizes), "a non-empty list of integers >= 1")
        sizes = list(self.hidden_sizes)
        check(max(sizes) <= MAX_HIDDEN_WIDTH and sum(a * b for a, b in itertools.pairwise(sizes)) <= MAX_HIDDEN_WEIGHTS,
              "algo.hidden_sizes", sizes, f"layers at most {MAX_HIDDEN_WIDTH} wide with at most 2**25 weights between "
              "them (0.5 GiB a network with its gradients and Adam's moments)")
        check(self.action_std_init > 0, "algo.action_std_init", self.action_std_init, "> 0")
        check_positive_finite("algo.action_std_init", self.action_std_init)
        check(self.action_std_min > 0, "algo.action_std_min", self.action_std_min, "> 0")
        check_positive_finite("algo.action_std_min", self.action_std_min)
        check_finite_at_least("algo.action_std_decay", self.action_std_decay, 0)
        check_at_least("algo.action_std_decay_frames", self.action_std_decay_frames, 1)
        check(math.isfinite(self.max_grad_norm) and self.max_grad_norm > 0, "algo.max_grad_norm", self.max_grad_norm,
              "a finite number > 0")
        for name in ("entropy_coeff", "critic_coeff"):
            value = getattr(self, name)
            check(math.isfinite(value) and value >= 0, f"algo.{name}", value, "a finite number >= 0")
        check(self.critic_loss in CRITIC_LOSSES, "algo.critic_loss", self.critic_loss, f"one of {CRITIC_LOSSES}")
        check_positive_finite("algo.adam_eps", self.adam_eps)
        check(self.value_norm in VALUE_NORMS, "algo.value_norm", self.value_norm, f"one of {VALUE_NORMS}")
        expected = "fdppo" if self.fd is not None else "ppo"
        check(self.name == expected, "algo.name", self.name,
              f"{expected!r} when algo.fd is {'set' if self.fd is not None else 'absent'} (algo=ppo or algo=fdppo)")
        if self.fd is not None:
            check(not (self.fd.normalize_segments and self.value_norm != "none"), "algo.fd.normalize_segments",
                  True, f"false with algo.value_norm={self.value_norm!r} (the critic regresses one transform of its "
                  "target)")
