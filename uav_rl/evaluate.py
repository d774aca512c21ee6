"""Deterministic evaluation episodes -> the metrics of the paper's Table 2."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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


# ---------------------------------------------------------------------------------------------------
# python -m uav_rl.evaluate checkpoint=PATH [overrides]
# ---------------------------------------------------------------------------------------------------

EVALUATE_KEYS = ("env", "eval", "seed", "device", "num_threads")


def merged_config(stored: dict[str, Any], cli: Any, overrides: list[str]) -> Any:
    """The checkpoint's training config with the command line's overrides applied on top."""
    from omegaconf import OmegaConf

    from uav_rl.cli import to_dataclass
    from uav_rl.config import TrainConfig

    config = OmegaConf.merge(OmegaConf.structured(TrainConfig), stored)
    cli = OmegaConf.structured(cli)
    for override in overrides:
        key = override.lstrip("+~").split("=", 1)[0]
        if key.split(".")[0] not in EVALUATE_KEYS:
            continue
        if key == "env":
            # `env=dense` changes the map only: observation, kinematics and reward stay the checkpoint's.
            OmegaConf.update(config, "env.map", cli.env.map)
        else:
            OmegaConf.update(config, key, OmegaConf.select(cli, key), merge=False)
    return to_dataclass(config, TrainConfig)


def evaluate_checkpoint(cfg: Any, run_dir: Path) -> dict[str, Any]:
    """Load ``cfg.checkpoint``, fly ``eval.episodes`` deterministic episodes, write evaluation.json."""
    from hydra.core.hydra_config import HydraConfig

    from uav_rl import checkpoint as ckpt
    from uav_rl.config import ConfigError
    from uav_rl.models import build_actor
    from uav_rl.train import make_env, resolve_device

    state = ckpt.load_checkpoint(cfg.checkpoint)
    config = merged_config(state["config"], cfg, list(HydraConfig.get().overrides.task))
    torch.set_num_threads(config.num_threads)
    device = resolve_device(config.device)
    env = make_env(config, num_envs=config.eval.episodes, seed=config.seed + config.eval.seed_offset, device=device)
    actor = build_actor(env, config.algo).to(device)
    try:
        actor.load_state_dict(state["actor"])
    except RuntimeError:
        width = state["actor"]["module.0.module.0.0.weight"].shape[-1] if "module.0.module.0.0.weight" in state["actor"] else "?"
        raise ConfigError(
            f"env={config.env.map!r} with observation={config.env.observation!r} gives "
            f"{env.observation_size} observation entries but the checkpoint's actor takes {width}: the 'paper' "
            "observation depends on the map's obstacle count; evaluate on a map with the same counts or train "
            "with env.observation=sensor"
        ) from None
    results = run_episodes(env, actor)
    metrics = {"checkpoint": str(cfg.checkpoint), "algo": config.algo.name, "env": config.env.map,
               "seed": config.seed, "frames": state["frames"], **results.metrics()}
    if not env.is_random:
        metrics.update(optimality(env, results, planner=config.eval.planner))
    ckpt.write_json(run_dir / "evaluation.json", metrics)
    print(markdown_metrics(metrics))
    if config.eval.render:
        plot_episodes(env, results, count=config.eval.trajectories, path=run_dir / "trajectories.png",
                      title=f"{config.algo.name} on {config.env.map}: evaluation paths")
    return metrics


def optimality(env: UAVEnv, results: EpisodeResults, *, planner: bool) -> dict[str, Any]:
    """Path lengths against references: the visibility-graph lower bound and, with ``planner``, hybrid A*.

    ``path_ratio_lower_bound`` is the mean over successful episodes of path / lower bound (>= 1);
    ``path_ratio_planner`` the mean of path / hybrid-A* path from the episode's own start heading (can be
    below 1: the planner's bins and yaw-rate set make it near-optimal, not optimal).
    """
    from tqdm import tqdm

    from uav_rl.planners import plan, visibility_lower_bound

    bound = visibility_lower_bound(env.map_spec).length
    ok = results.success.nonzero().flatten().tolist()
    paths = results.path_length
    finite = math.isfinite(bound)  # inf: the goal is enclosed (JSON has no inf: written as null)
    out: dict[str, Any] = {"path_length_lower_bound": round(bound, 2) if finite else None,
                           "path_ratio_lower_bound": float((paths[ok] / bound).mean()) if ok and finite else None}
    if planner:
        ratios, failures = [], 0
        for i in tqdm(ok, desc="planner", unit="episode", disable=not ok):
            reference = plan(env.map_spec, initial_heading=float(results.initial_heading[i]), env_config=env.config)
            if reference.success:
                ratios.append(float(paths[i]) / reference.path_length)
            else:
                failures += 1
        out.update(path_ratio_planner=sum(ratios) / len(ratios) if ratios else None, planner_failures=failures)
    return out


def plot_episodes(env: UAVEnv, results: EpisodeResults, *, count: int, path: Path, title: str) -> None:
    """Draw the first ``count`` evaluation paths over the map (trajectories.png).

    A random map gives every env its own layout, so there only env 0's path is drawn, on env 0's layout.
    """
    from uav_rl.plotting import plot_map

    count = 1 if env.is_random else count
    plot_map(env.layout(0), trajectories=results.trajectories[:count], successes=results.success[:count].tolist(),
             path=path, title=title)


def markdown_metrics(metrics: dict[str, Any]) -> str:
    """A Table-2-style markdown table of one evaluation."""
    def fmt(value: Any, digits: int = 2) -> str:
        return "–" if value is None else f"{value:.{digits}f}"

    return "\n".join([
        "| algorithm | map | episodes | average reward | path length (m) | success (%) | collision (%) | "
        "out of bounds (%) | timeout (%) | mean abs ω (rad/s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| {metrics['algo']} | {metrics['env']} | {metrics['episodes']} | {fmt(metrics['average_reward'])} | "
        f"{fmt(metrics['path_length'])} ± {fmt(metrics['path_length_std'])} | {100 * metrics['success_rate']:.1f} | "
        f"{100 * metrics['collision_rate']:.1f} | {100 * metrics['out_of_bounds_rate']:.1f} | "
        f"{100 * metrics['timeout_rate']:.1f} | {fmt(metrics['mean_abs_omega'], 3)} |",
        *([f"\npath / lower bound ({fmt(metrics['path_length_lower_bound'], 1)} m): "
           f"{fmt(metrics['path_ratio_lower_bound'], 3)}"] if "path_length_lower_bound" in metrics else []),
        *([f"path / hybrid A* from the same heading: {fmt(metrics['path_ratio_planner'], 3)} "
           f"({metrics['planner_failures']} plans failed)"] if "path_ratio_planner" in metrics else []),
    ])


def _check_evaluate(config: Any) -> None:
    from uav_rl.checkpoint import load_checkpoint
    from uav_rl.config import ConfigError
    from uav_rl.env.maps import load_map

    if config.eval.episodes < 1:
        raise ConfigError(f"eval.episodes={config.eval.episodes!r}: must be an integer >= 1")
    load_map(config.env.map)
    load_checkpoint(config.checkpoint)


def _main() -> None:
    import sys

    import hydra

    from uav_rl.cli import run_app
    from uav_rl.config import CONF_DIR, EvaluateConfig, register_configs

    register_configs()

    @hydra.main(version_base=None, config_path=CONF_DIR, config_name="evaluate")
    def main(cfg: Any) -> None:
        code = run_app(cfg, EvaluateConfig, evaluate_checkpoint, check=_check_evaluate)
        if code:
            sys.exit(code)

    main()


if __name__ == "__main__":
    _main()
