"""``python -m uav_rl.evaluate checkpoint=PATH [env=... env.* eval.* seed=...]``: a trained policy's Table-2 row.

Flies ``eval.episodes`` deterministic episodes with the checkpoint's actor and writes ``evaluation.json``
(the metrics of :meth:`uav_rl.evaluation.EpisodeResults.metrics`, and on fixed maps the path ratio to the
visibility-graph lower bound; with ``eval.planner=true`` also to hybrid A* from each episode's heading).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from uav_rl import build
from uav_rl import checkpoint as ckpt
from uav_rl.cli import command, exit_on_failure, run_app, task_override_keys
from uav_rl.config import CONF_DIR, EvaluateConfig, register_configs, render_mode
from uav_rl.env.maps import load_map
from uav_rl.env.sensing import KnownCells
from uav_rl.evaluation import markdown_metrics, run_episodes
from uav_rl.flight import episode_envs, flown_policy
from uav_rl.plotting import animate_episodes, plot_flown_paths
from uav_rl.references import optimality

register_configs()

# The parts of the checkpoint's training config the command line may replace (EvaluateConfig's fields; its
# checkpoint, shield, refine*, device and num_threads say how to fly, not what was trained).
STORED_KEYS = ("env", "eval", "seed")
# Fields of the training env that an evaluation never reads (it flies eval.episodes UAVs, uncompiled): the flown
# config keeps them off, so that no training-run check (a batch of num_envs, compile on fixed maps) refuses it.
FLOWN_AS = {"env.compile": False}


def stored_overrides(cfg: EvaluateConfig, keys: list[str]) -> dict[str, Any]:
    """The command line's changes to the stored config, in the order given: ``env=NAME`` changes the map only
    (observation, kinematics and reward stay the checkpoint's); ``env.*``, ``eval.*`` and ``seed`` their values
    (``env.num_envs`` and ``env.compile`` are ignored: see :data:`FLOWN_AS`)."""
    given = OmegaConf.structured(cfg)
    changes: dict[str, Any] = dict(FLOWN_AS)
    for key in keys:
        if key.split(".")[0] not in STORED_KEYS or key in ("env.num_envs", "env.compile"):
            continue
        key = "env.map" if key == "env" else key
        changes[key] = OmegaConf.select(given, key)
    return changes


def evaluate_checkpoint(cfg: EvaluateConfig, run_dir: Path, record: ckpt.PolicyCheckpoint) -> dict[str, Any]:
    """Fly ``eval.episodes`` deterministic episodes of the record's policy, write evaluation.json."""
    record = record.with_changes(stored_overrides(cfg, task_override_keys()))
    config = record.config
    torch.set_num_threads(cfg.num_threads)
    env = build.make_env(config, num_envs=episode_envs(config.eval.episodes), seed=config.seed + config.eval.seed_offset,
                         device=build.resolve_device(cfg.device))
    results = run_episodes(env, flown_policy(record, env, cfg), episodes=config.eval.episodes)
    metrics = {"checkpoint": str(record.source), "algo": config.algo.name, "env": config.env.map,
               "seed": config.seed, "frames": record.frames, **results.metrics(),
               **({"refine_slack": cfg.refine_slack} if cfg.refine else {})}
    if not env.is_random:
        metrics.update(optimality(env, results, planner=config.eval.planner))
    ckpt.write_json(run_dir / "evaluation.json", metrics)
    print(markdown_metrics(metrics))
    mode = render_mode(config.eval.render)
    if mode != "none":
        plot_flown_paths(env, results, count=config.eval.trajectories, path=run_dir / "trajectories.png",
                         title=f"{config.algo.name} on {config.env.map}: evaluation paths")
    if mode == "gif":
        count = 1 if env.is_random else config.eval.gif_episodes
        known = None
        if env.known_map is not None and results.known_maps:  # a sensed map: the first UAV's known map filling in
            origin = env.known_map.grid.origin[0].tolist()
            prior = results.known_priors[0].numpy() if results.known_priors else None
            known = KnownCells(results.known_maps[0].numpy(), (origin[0], origin[1]), env.known_map.grid.resolution,
                               prior)
        gif = animate_episodes(env.layout(0), results.trajectories[:count], results.success[:count].tolist(),
                               path=run_dir / "trajectories.gif", dt=env.config.dt, title=config.env.map,
                               known=known)
        print(f"animation: {gif}")
    return metrics


def check_evaluate(config: EvaluateConfig) -> ckpt.PolicyCheckpoint:
    """The files: the map to fly and the checkpoint (read once, returned); the device."""
    build.resolve_device(config.device)
    load_map(config.env.map)
    return ckpt.load_policy(config.checkpoint)


@command
@hydra.main(version_base=None, config_path=CONF_DIR, config_name="evaluate")
def main(cfg: DictConfig) -> None:
    code, _ = run_app(cfg, EvaluateConfig, evaluate_checkpoint, check=check_evaluate)
    exit_on_failure(code)


if __name__ == "__main__":
    main()
