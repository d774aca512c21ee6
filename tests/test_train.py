"""The training app: config composition, outputs, the FD estimator really used, resume, learning."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf
from torchrl.objectives.value import GAE

import torchrl_fd as fd
from tests.helpers import ROOT, TINY, make_config
from uav_rl.build import build_value_estimator
from uav_rl.checkpoint import config_as_dict, stored_train_config
from uav_rl.train import Trainer, check_train, train

PHASES = ("collect", "advantage", "compile", "update", "eval", "log", "checkpoint")  # summary.json's phase_time_s
SUMMARY_KEYS = {
    "algo", "env", "seed", "frames", "wall_time_s", "success_rate", "collision_rate", "out_of_bounds_rate",
    "timeout_rate", "average_reward", "path_length", "episodes", "frames_to_target", "phase_time_s",
    "moving_collision_rate", "min_separation", "decision_path_length", "layout",
}


@pytest.mark.parametrize("env", ["simple", "mixed", "dense", "random"])
@pytest.mark.parametrize("algo", ["ppo", "fdppo", "ppo_paper", "fdppo_paper", "ppo_returns", "ppo_popart",
                                  "ppo_symlog", "fdppo_uniform", "fdppo_normalized"])
def test_every_env_and_algo_composes(env: str, algo: str) -> None:
    cfg = make_config(f"env={env}", f"algo={algo}")
    assert cfg.env.map == env
    assert cfg.algo.name == algo.split("_")[0]
    if algo.endswith("_paper"):
        assert (cfg.algo.lmbda, cfg.algo.epochs, cfg.algo.frames_per_batch) == (1.0, 80, 800)
        assert cfg.algo.policy == "gaussian"


def test_defaults_are_mixed_fdppo_wandb_offline() -> None:
    cfg = make_config()
    assert (cfg.env.map, cfg.algo.name, cfg.logger.backend, cfg.logger.mode) == ("mixed", "fdppo", "wandb", "offline")
    assert cfg.num_threads == 1


def test_paper_experiment_uses_paper_observation() -> None:
    cfg = make_config("experiment=paper_fdppo")
    assert cfg.env.observation == "paper"
    assert cfg.algo.name == "fdppo" and cfg.algo.fd.weights == "uniform" and cfg.algo.epochs == 80


def test_generalist_experiment_is_the_shipped_generalists_recipe() -> None:
    cfg = make_config("experiment=generalist")
    assert (cfg.env.map, cfg.env.observation, cfg.env.reward.shaping) == ("random", "sensor_geodesic", "geodesic")
    assert (cfg.env.geodesic.inflation, cfg.env.geodesic.inflation_speed, cfg.env.geodesic.patch) == (10.0, 0.1, 5)
    assert cfg.env.reward.a == 0 and cfg.env.reward.d_obs == 5 and cfg.env.n_rays == 16
    assert list(cfg.algo.hidden_sizes) == [64, 64]
    assert (cfg.seed, cfg.total_frames, cfg.algo.name) == (0, 300000, "fdppo")
    shipped = shipped_config("generalist.pt")  # in today's schema: a newer field reads as its default
    for key in ("observation", "reward", "geodesic", "random", "n_rays"):  # what it was trained with
        assert shipped["env"][key] == OmegaConf.to_container(OmegaConf.structured(cfg))["env"][key], key


def shipped_config(name: str) -> dict:
    """A shipped policy's training config in today's schema (a field newer than it reads as its default)."""
    state = torch.load(ROOT / "uav_rl/pretrained" / name, weights_only=True)
    return config_as_dict(stored_train_config(state["config"]))


def test_generalist_charge_experiment_is_its_shipped_policys_recipe() -> None:
    cfg = make_config("experiment=generalist_charge")
    assert cfg.env.reward.step_cost == -2 and cfg.seed == 0 and cfg.env.reward.d_obs == 5
    shipped = shipped_config("generalist_charge.pt")
    mine = OmegaConf.to_container(OmegaConf.structured(cfg))
    assert shipped["env"] == mine["env"] and shipped["algo"] == mine["algo"] and shipped["seed"] == mine["seed"]


def test_generalist_shielded_experiment_is_its_shipped_policys_recipe() -> None:
    cfg = make_config("experiment=generalist_shielded")
    assert cfg.shield and cfg.env.reward.step_cost == -2 and cfg.seed == 0
    geodesic = cfg.env.geodesic
    assert (geodesic.resolution, geodesic.inflation, geodesic.inflation_speed) == (5, 2.5, 0.25)
    shipped = shipped_config("generalist_shielded.pt")
    mine = OmegaConf.to_container(OmegaConf.structured(cfg))
    for key in ("env", "algo", "seed", "shield", "shield_penalty", "total_frames", "eval"):
        assert shipped[key] == mine[key], key


def test_cli_tiny_run_writes_every_output(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "-m", "uav_rl.train", *TINY, "logger=csv", f"hydra.run.dir={run_dir}"],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    # What the user sees: one line of ours (the Table-2 numbers and the run dir's files), no library INFO.
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 1, result.stdout
    assert lines[0].startswith("fdppo on mixed (seed 0, 512 frames, ")
    assert f"-> {run_dir} (evaluations.json, learning_curve.png, summary.json, trajectories.png, " in lines[0]
    assert "[torchrl]" not in result.stdout + result.stderr  # library log lines go to train.log only
    assert (run_dir / "train.log").is_file()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert set(summary) == SUMMARY_KEYS
    assert summary["frames"] == 512 and summary["episodes"] == 8
    rates = [summary[k] for k in ("success_rate", "collision_rate", "out_of_bounds_rate", "timeout_rate")]
    assert sum(rates) == pytest.approx(1.0)
    phases = summary["phase_time_s"]
    assert tuple(phases) == PHASES
    assert all(phases[k] > 0 for k in ("collect", "advantage", "update", "eval", "log"))
    assert phases["checkpoint"] == 0  # the 65536-frame default interval is not reached; the final save is no phase
    assert phases["compile"] == 0  # algo.compile is off
    assert sum(phases.values()) <= summary["wall_time_s"] + 0.01  # the phases partition the loop's time
    for name in ("checkpoints/last.pt", "trajectories.png", "learning_curve.png", ".hydra/config.yaml"):
        assert (run_dir / name).is_file(), name
    assert list((run_dir / "logs").rglob("eval/success_rate.csv"))


def test_phase_times_count_the_phases_that_ran_and_survive_a_resume(tmp_path: Path) -> None:
    # Two batches; checkpoint.interval_frames=256 makes the first one also write a periodic checkpoint.
    every_batch = [*TINY, "checkpoint.interval_frames=256"]
    first = train(make_config(*every_batch), tmp_path / "first")
    phases = first["phase_time_s"]
    ran = [k for k in PHASES if k != "compile"]  # algo.compile is off
    assert tuple(phases) == PHASES and all(phases[k] > 0 for k in ran) and phases["compile"] == 0
    assert sum(phases.values()) <= first["wall_time_s"] + 0.01
    stored = torch.load(tmp_path / "first/checkpoints/last.pt", weights_only=True)
    assert {k: round(v, 3) for k, v in stored["phase_time_s"].items()} == phases  # the final save holds them

    # One more batch from that checkpoint: the times go on from the stored ones. It is the last batch, so
    # no periodic checkpoint is due and that phase's time stays where it was.
    resume = f"checkpoint.resume={tmp_path / 'first/checkpoints/last.pt'}"
    resumed = train(make_config(*every_batch, "total_frames=768", resume), tmp_path / "resumed")
    after = resumed["phase_time_s"]
    assert tuple(after) == PHASES
    assert after["checkpoint"] == phases["checkpoint"]
    assert all(after[k] >= phases[k] for k in PHASES)
    assert all(after[k] > phases[k] for k in ("collect", "update", "eval"))  # a batch, its update, an evaluation
    assert resumed["wall_time_s"] > first["wall_time_s"]
    assert sum(after.values()) <= resumed["wall_time_s"] + 0.01


def test_fdppo_per_segment_critic_has_one_head_per_segment(tmp_path: Path) -> None:
    cfg = make_config(*TINY, "algo=fdppo", "algo.fd.critic_heads=per_segment", "algo.fd.num_segments=5",
                      "algo.fd.weights=uniform")
    trainer = Trainer(cfg, tmp_path)
    assert isinstance(trainer.parts.advantage, fd.FrequencyDecompositionReturn)
    batch = next(iter(trainer.parts.collector))
    trainer.parts.advantage(batch)
    assert batch["state_value"].shape[-1] == 5
    assert batch["value_target"].shape[-1] == 5
    assert batch["advantage"].shape[-1] == 1
    trainer.parts.collector.shutdown()


@pytest.mark.parametrize(("weights", "same"), [("geometric", True), ("uniform", False), ("sqrt", False)])
def test_fdppo_advantage_differs_from_ppo_unless_geometric(tmp_path: Path, weights: str, same: bool) -> None:
    cfg = make_config(*TINY, "algo=fdppo", f"algo.fd.weights={weights}", "algo.fd.num_segments=8")
    trainer = Trainer(cfg, tmp_path)
    batch = next(iter(trainer.parts.collector))
    trainer.parts.collector.shutdown()
    # Rewards on the goal step reach ~45, inside the 2^8 - 1 = 255 capacity of M = 8 geometric segments.
    gae = GAE(gamma=cfg.algo.gamma, lmbda=cfg.algo.lmbda, value_network=trainer.parts.critic)
    expected = gae(batch.clone())["advantage"]
    got = build_value_estimator(cfg.algo, trainer.parts.critic)(batch.clone())["advantage"]
    assert torch.allclose(got, expected, atol=1e-4) is same


@pytest.mark.parametrize("env", [[], ["env=dense_moving"], ["env=random", "env.random.num_moving=[1,3]",
                                                              "env.observed_moving=2"],
                                 ["algo.value_norm=popart", "env.reward.scale=10"],
                                 ["env=random", "env.observation=sensor", "env.curriculum.enabled=true",
                                  "env.curriculum.episodes=2", "env.curriculum.success=0", "env.random.batch=8"]])
def test_resume_ends_like_the_uninterrupted_run(tmp_path: Path, env: list[str]) -> None:
    full = ["eval.interval_frames=256", "checkpoint.interval_frames=256", *env]
    cfg = make_config(*TINY, *full, "total_frames=768")
    uninterrupted = train(cfg, tmp_path / "full")
    weights_full = torch.load(tmp_path / "full/checkpoints/last.pt", weights_only=True)["actor"]

    train(make_config(*TINY, *full, "total_frames=512"), tmp_path / "part")  # the "interrupted" run
    resumed_cfg = make_config(*TINY, *full, "total_frames=768",
                              f"checkpoint.resume={tmp_path / 'part/checkpoints/last.pt'}")
    resumed = train(resumed_cfg, tmp_path / "resumed")
    weights_resumed = torch.load(tmp_path / "resumed/checkpoints/last.pt", weights_only=True)["actor"]

    for key in ("frames", "success_rate", "average_reward", "collision_rate", "path_length", "frames_to_target"):
        assert resumed[key] == uninterrupted[key], key
    for name, tensor in weights_full.items():
        assert torch.equal(tensor, weights_resumed[name]), name


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "fdppo"])
def test_learns_on_simple(tmp_path: Path, algo: str) -> None:
    cfg = make_config("env=simple", f"algo={algo}", "logger=none", "progress=false", "device=cpu",
                      "total_frames=49152", "eval.interval_frames=8192", "eval.episodes=100")
    summary = train(cfg, tmp_path)
    evaluations = json.loads((tmp_path / "evaluations.json").read_text())["evaluations"]
    # The first evaluation (8k frames) is near chance; by 49k frames the policy has learned.
    assert evaluations[0]["success_rate"] < 0.5
    assert summary["success_rate"] >= 0.9 > evaluations[0]["success_rate"]


def test_resume_with_other_overrides_is_a_clear_error(tmp_path: Path) -> None:
    from uav_rl.config import ConfigError

    train(make_config(*TINY, "total_frames=256"), tmp_path / "part")
    resume = f"checkpoint.resume={tmp_path / 'part/checkpoints/last.pt'}"
    check_train(make_config(*TINY, "total_frames=1024", resume))  # frames may change
    check_train(make_config(*TINY, "collector=auto", resume))  # auto is the single it resolves to (runs before it)
    with pytest.raises(ConfigError, match=r"^checkpoint.resume: algo.fd=None differs from the checkpoint's algo.fd="):
        check_train(make_config(*TINY, "algo=ppo", resume))
    with pytest.raises(ConfigError, match=r"^checkpoint.resume: collector.kind='async' differs"):
        check_train(make_config(*TINY, "collector=async", resume))


def test_same_seed_same_summary_other_seed_differs(tmp_path: Path) -> None:
    runs = [train(make_config(*TINY, f"seed={seed}"), tmp_path / f"run{i}") for i, seed in enumerate((5, 5, 6))]
    for run in runs:
        run.pop("wall_time_s"), run.pop("phase_time_s")
    assert runs[0] == runs[1]
    weights = [torch.load(tmp_path / f"run{i}/checkpoints/last.pt", weights_only=True)["actor"] for i in range(3)]
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert not all(torch.equal(weights[0][k], weights[2][k]) for k in weights[0])


@pytest.mark.slow
def test_compiled_update_is_the_eager_update_up_to_rounding_and_reproduces(tmp_path: Path) -> None:
    # algo.compile: the same ClipPPOLoss under torch.compile. Two batches of 4 minibatch steps each.
    actors, summaries = {}, {}
    for name, extra in (("eager", []), ("compiled", ["algo.compile=true"]), ("again", ["algo.compile=true"])):
        summaries[name] = train(make_config(*TINY, *extra), tmp_path / name)
        actors[name] = torch.load(tmp_path / name / "checkpoints/last.pt", weights_only=True)["actor"]
    assert summaries["eager"]["phase_time_s"]["compile"] == 0
    assert summaries["compiled"]["phase_time_s"]["compile"] > 0  # compiled before the first update, timed apart
    assert summaries["compiled"]["frames"] == summaries["eager"]["frames"] == 512
    for name, tensor in actors["compiled"].items():
        assert torch.equal(tensor, actors["again"][name]), name  # the same seed reproduces, compiled
        # Against eager: the same updates up to float rounding (the warm-up step changed no weight or RNG).
        torch.testing.assert_close(tensor, actors["eager"][name], rtol=1e-4, atol=1e-5)
