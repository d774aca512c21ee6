"""``python -m uav_rl.evaluate checkpoint=PATH [env=... env.* eval.* seed=...]``: a trained policy's Table-2 row.

Flies ``eval.episodes`` deterministic episodes with the checkpoint's actor and writes ``evaluation.json``
(the metrics of :meth:`uav_rl.evaluation.EpisodeResults.metrics`, and on fixed maps the path ratio to the
visibility-graph lower bound; with ``eval.planner=true`` also to hybrid A* from each episode's heading).
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from uav_rl import build
from uav_rl import checkpoint as ckpt
from uav_rl.cli import exit_on_failure, override_key, run_app, to_dataclass
from uav_rl.config import (
    CONF_DIR,
    RENDER_MODES,
    ConfigError,
    EvaluateConfig,
    RefineFields,
    TrainConfig,
    check_refine,
    register_configs,
    render_mode,
    upgrade_stored_config,
)
from uav_rl.env.maps import load_map
from uav_rl.evaluation import markdown_metrics, optimality, run_episodes
from uav_rl.plotting import animate_episodes, plot_episodes

register_configs()

# The command line may override these parts of the checkpoint's config (EvaluateConfig's fields).
_FLIGHT_ONLY = ("checkpoint", "shield", *(f.name for f in fields(RefineFields)))  # not in a training config
EVALUATE_KEYS = tuple(f.name for f in fields(EvaluateConfig) if f.name not in _FLIGHT_ONLY)


def merged_config(stored: dict[str, Any], cli: EvaluateConfig, overrides: list[str]) -> TrainConfig:
    """The checkpoint's training config with the command line's overrides applied on top."""
    config = OmegaConf.merge(OmegaConf.structured(TrainConfig), upgrade_stored_config(stored))
    given = OmegaConf.structured(cli)
    for key in map(override_key, overrides):
        if key.split(".")[0] not in EVALUATE_KEYS:
            continue
        if key == "env":
            # `env=dense` changes the map only: observation, kinematics and reward stay the checkpoint's.
            OmegaConf.update(config, "env.map", given.env.map)
        else:
            OmegaConf.update(config, key, OmegaConf.select(given, key), merge=False)
    return to_dataclass(config, TrainConfig)


def evaluate_checkpoint(cfg: EvaluateConfig, run_dir: Path) -> dict[str, Any]:
    """Load ``cfg.checkpoint``, fly ``eval.episodes`` deterministic episodes, write evaluation.json."""
    state = ckpt.load_checkpoint(cfg.checkpoint)
    config = merged_config(state["config"], cfg, list(HydraConfig.get().overrides.task))
    torch.set_num_threads(config.num_threads)
    device = build.resolve_device(config.device)
    env, actor = build.policy_for(state, config, num_envs=config.eval.episodes,
                                  seed=config.seed + config.eval.seed_offset, device=device, shield=cfg.shield,
                                  refine=cfg.refine, refine_slack=cfg.refine_slack)
    results = run_episodes(env, actor)
    metrics = {"checkpoint": str(ckpt.resolve_checkpoint(cfg.checkpoint)), "algo": config.algo.name, "env": config.env.map,
               "seed": config.seed, "frames": state["frames"], **results.metrics(),
               **({"refine_slack": cfg.refine_slack} if cfg.refine else {})}
    if not env.is_random:
        metrics.update(optimality(env, results, planner=config.eval.planner))
    ckpt.write_json(run_dir / "evaluation.json", metrics)
    print(markdown_metrics(metrics))
    mode = render_mode(config.eval.render)
    if mode != "none":
        # On a random map every env flies its own layout: draw env 0's path on env 0's layout only.
        count = 1 if env.is_random else config.eval.trajectories
        plot_episodes(env.layout(0), results.trajectories[:count], results.success[:count].tolist(),
                      path=run_dir / "trajectories.png", title=f"{config.algo.name} on {config.env.map}: evaluation paths")
    if mode == "gif":
        count = 1 if env.is_random else config.eval.gif_episodes
        gif = animate_episodes(env.layout(0), results.trajectories[:count], results.success[:count].tolist(),
                               path=run_dir / "trajectories.gif", dt=env.config.dt, title=config.env.map)
        print(f"animation: {gif}")
    return metrics


def check_evaluate(config: EvaluateConfig) -> None:
    check_refine(config)
    if config.eval.episodes < 1:
        raise ConfigError(f"eval.episodes={config.eval.episodes!r}: must be an integer >= 1")
    if str(config.eval.render).lower() not in RENDER_MODES:
        raise ConfigError(f"eval.render={config.eval.render!r}: must be one of {RENDER_MODES}")
    load_map(config.env.map)
    ckpt.load_checkpoint(config.checkpoint)


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="evaluate")
def main(cfg: DictConfig) -> None:
    code = run_app(cfg, EvaluateConfig, evaluate_checkpoint, check=check_evaluate)
    exit_on_failure(code)


if __name__ == "__main__":
    main()
