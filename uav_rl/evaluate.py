"""Deterministic evaluation episodes -> the metrics of the paper's Table 2."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from uav_rl.env import UAVEnv


@dataclass
class EpisodeResults:
    """One finished episode per env of the evaluation batch."""

    success: torch.Tensor  # [E] bool
    collision: torch.Tensor
    out_of_bounds: torch.Tensor
    timeout: torch.Tensor
    episode_reward: torch.Tensor  # [E]
    path_length: torch.Tensor  # [E], m
    steps: torch.Tensor  # [E]
    mean_abs_omega: torch.Tensor  # [E], rad/s
    initial_heading: torch.Tensor  # [E], rad
    trajectories: list[torch.Tensor] = field(default_factory=list)  # [T_e + 1, 2] each

    def metrics(self) -> dict[str, float | int | None]:
        """Table-2 metrics; path length and steps are means over successful episodes (None if none)."""
        ok = self.success
        n = len(ok)

        def over_success(x: torch.Tensor) -> float | None:
            return float(x[ok].float().mean()) if ok.any() else None

        return {
            "episodes": n,
            "success_rate": float(ok.float().mean()),
            "collision_rate": float(self.collision.float().mean()),
            "out_of_bounds_rate": float(self.out_of_bounds.float().mean()),
            "timeout_rate": float(self.timeout.float().mean()),
            "average_reward": float(self.episode_reward.mean()),
            "path_length": over_success(self.path_length),
            "path_length_std": float(self.path_length[ok].std(correction=0)) if ok.any() else None,
            "steps_to_goal": over_success(self.steps),
            "mean_abs_omega": float(self.mean_abs_omega.mean()),
        }


@torch.no_grad()
def run_episodes(env: UAVEnv, policy: TensorDictModuleBase, *, deterministic: bool = True) -> EpisodeResults:
    """Fly one episode in each of ``env.num_envs`` envs (from a fresh reset) and gather the outcomes.

    Envs that finish early keep stepping until the slowest is done; only their first episode counts.
    """
    n, max_steps = env.num_envs, env.config.max_steps
    exploration = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    td = env.reset()
    finished = torch.zeros(n, dtype=torch.bool, device=env.device)
    keys = ("success", "collision", "out_of_bounds", "truncated", "path_length", "step_count")
    final = {key: torch.zeros_like(td[key].squeeze(-1)) for key in keys}
    episode_reward = torch.zeros(n, device=env.device)
    abs_omega = torch.zeros(n, device=env.device)
    initial_heading = td["heading"].squeeze(-1).clone()
    positions = [td["position"].clone()]
    with set_exploration_type(exploration):
        for _ in range(max_steps):
            td = env.step(policy(td))
            nxt = td["next"]
            live = ~finished
            episode_reward += torch.where(live, nxt["reward"].squeeze(-1), 0.0)
            omega = td["action"].clamp(-env.config.omega_max, env.config.omega_max).abs().squeeze(-1)
            abs_omega += torch.where(live, omega, 0.0)
            positions.append(torch.where(live[:, None], nxt["position"], positions[-1]))
            done_now = nxt["done"].squeeze(-1) & live
            for key in keys:
                final[key] = torch.where(done_now, nxt[key].squeeze(-1), final[key])
            finished |= done_now
            if bool(finished.all()):
                break
            td = step_mdp(td)
    steps = final["step_count"].clamp(min=1)
    path = torch.stack(positions, dim=1)  # [n, T + 1, 2]
    trajectories = [path[i, : int(final["step_count"][i]) + 1].cpu() for i in range(n)]
    return EpisodeResults(
        success=final["success"].cpu(),
        collision=final["collision"].cpu(),
        out_of_bounds=final["out_of_bounds"].cpu(),
        timeout=final["truncated"].cpu(),
        episode_reward=episode_reward.cpu(),
        path_length=final["path_length"].cpu(),
        steps=final["step_count"].cpu(),
        mean_abs_omega=(abs_omega / steps).cpu(),
        initial_heading=initial_heading.cpu(),
        trajectories=trajectories,
    )
