"""``env.reward``: the constants of the heuristic reward, eq. (11)-(14)."""

from __future__ import annotations

from dataclasses import dataclass

from uav_rl.env.config.checks import finite as _finite
from uav_rl.env.config.checks import positive as _positive

SHAPINGS = ("none", "geodesic")


@dataclass
class RewardConfig:
    """Constants of the heuristic reward, eq. (11)-(14)."""

    goal_bonus: float = 10.0
    """r1 when the goal circle is entered this step (eq. 11)."""
    near_obstacle: float = -1.0
    """r1 when the end position is closer than ``d_obs`` to an obstacle surface (eq. 11)."""
    not_closer: float = -1.0
    """r1 when the goal distance did not decrease (eq. 11)."""
    d_obs: float = 10.0
    """Obstacle-proximity threshold d_obs, m (eq. 11; the paper gives no value, our choice)."""
    out_of_bounds: float = -30.0
    """r2 when the UAV leaves the bounds (eq. 12)."""
    c: float = 30.0
    """Constant c of the range term r3 = c - L_step / 2 on the goal step (eq. 13; value ours)."""
    a: float = 10.0
    """Constant a of the distance shaping a / d1 (eq. 14; value ours); d1 is floored at goal_radius."""
    collision_penalty: float = -30.0
    """Reward on touching an obstacle (the paper is silent on collisions; our choice)."""
    shaping: str = "none"
    """``none`` (the paper's reward) or ``geodesic``: adds potential-based shaping F = γΦ(s') − Φ(s) with
    Φ = −geodesic distance / shaping_scale (Ng, Harada & Russell 1999) as its own term, the paper's terms
    untouched; an episode's shaping telescopes to γ^T Φ_end − Φ(s_0) (see reward.potential_shaping)."""
    shaping_scale: float = 10.0
    """Metres of geodesic progress worth 1 reward unit in the shaping (ours)."""
    shaping_gamma: float = 0.99
    """γ of the shaping; it should be the learner's discount (the training config sets it to algo.gamma)."""
    step_cost: float = 0.0
    """Reward added on every decision, <= 0 (not in the paper; 0 is the paper's reward). The UAV flies speed * dt
    metres per decision, so a negative value charges path length directly: unlike potential-based shaping,
    it changes which path is optimal (the lever left by the path-optimality study, docs/studies/path-optimality.md)."""
    scale: float = 1.0
    """Multiplies every term above, the shaping included (the reward-scale study; 1 is the paper's reward)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first constant outside its allowed range."""
        _positive("reward.d_obs", self.d_obs)
        if self.shaping not in SHAPINGS:
            raise ValueError(f"reward.shaping={self.shaping!r}: must be one of {SHAPINGS}")
        _positive("reward.shaping_scale", self.shaping_scale)
        _positive("reward.scale", self.scale)
        shaping_on = self.shaping != "none"  # (checked only when used: it follows algo.gamma in training)
        if shaping_on and (not _finite(self.shaping_gamma) or not 0 <= self.shaping_gamma <= 1):
            raise ValueError(f"reward.shaping_gamma={self.shaping_gamma!r}: must be in [0, 1]")
        for name in ("goal_bonus", "near_obstacle", "not_closer", "out_of_bounds", "c", "a", "collision_penalty",
                     "step_cost"):
            if not _finite(getattr(self, name)):
                raise ValueError(f"reward.{name}={getattr(self, name)!r}: must be a finite float")
        if self.step_cost > 0:
            raise ValueError(f"reward.step_cost={self.step_cost!r}: must be <= 0 (a cost per decision; a "
                             "positive value pays the UAV for flying longer)")
