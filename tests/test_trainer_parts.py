"""The trainer's parts: builders, the phase timer, loss averaging, stored-config upgrades, the tensorboard logger."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDictBase
from torchrl.objectives.value import GAE

import torchrl_fd as fd
from tests.helpers import TINY, make_config
from uav_rl import build
from uav_rl.checkpoint import load_checkpoint, load_policy, save_checkpoint
from uav_rl.config import ConfigError, FlyConfig, upgrade_stored_config
from uav_rl.flight import flown_policy
from uav_rl.planners.shield import Shield
from uav_rl.run_logging import PhaseTimer, tensorboard_missing
from uav_rl.train import LOSS_KEYS, Trainer, check_train, train


def test_ppo_builds_gae_and_fdppo_the_fd_estimator_with_its_config() -> None:
    ppo, fdppo = make_config(*TINY, "algo=ppo"), make_config(*TINY, "algo=fdppo", "algo.fd.k=3",
                                                             "algo.fd.num_segments=4", "algo.fd.weights=uniform")
    assert ppo.algo.fd is None and fdppo.algo.fd is not None
    env = build.make_env(ppo, num_envs=2, seed=0, device=torch.device("cpu"))
    critic = build.build_critic(env, ppo.algo)
    gae = build.build_value_estimator(ppo.algo, critic)
    assert type(gae) is GAE
    estimator = build.build_value_estimator(fdppo.algo, critic)
    assert isinstance(estimator, fd.FrequencyDecompositionReturn)
    assert (estimator.k, estimator.num_segments, estimator.critic) == (3.0, 4, "shared")
    assert estimator.weights.tolist() == [1.0, 1.0, 1.0, 1.0]


def test_loss_and_optimizer_take_their_config_fields() -> None:
    cfg = make_config(*TINY, "algo=ppo", "algo.critic_loss=smooth_l1", "algo.adam_eps=1e-7")
    env = build.make_env(cfg, num_envs=2, seed=0, device=torch.device("cpu"))
    actor, critic = build.build_actor(env, cfg.algo), build.build_critic(env, cfg.algo)
    loss = build.build_loss(cfg.algo, actor, critic, build.build_value_estimator(cfg.algo, critic))
    assert loss.loss_critic_type == "smooth_l1"
    optimizer = build.build_optimizer(cfg.algo, actor, critic)
    assert [group["eps"] for group in optimizer.param_groups] == [1e-7, 1e-7]
    assert [group["lr"] for group in optimizer.param_groups] == [cfg.algo.lr_actor, cfg.algo.lr_critic]
    assert optimizer.defaults["fused"]
    assert not loss.entropy_bonus  # entropy_coeff 0: the Monte-Carlo entropy is not estimated
    weighted = build.build_loss(replace(cfg.algo, entropy_coeff=0.01), actor, critic,
                                build.build_value_estimator(cfg.algo, critic))
    assert weighted.entropy_bonus
    assert build.loss_input_keys(loss) == ["observation", "action", "action_log_prob", "advantage", "value_target"]


def test_phase_timer_adds_each_phase_and_keeps_the_last(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = iter([10.0, 10.5, 20.0, 20.25])
    timer = PhaseTimer(("collect", "update"))
    monkeypatch.setattr("uav_rl.train.time.perf_counter", lambda: next(clock))
    with timer.phase("collect"):
        pass
    with timer.phase("collect"):
        pass
    monkeypatch.undo()
    assert timer.total == {"collect": 0.75, "update": 0.0}
    assert timer.last["collect"] == 0.25


def ppo_with_a_batch(run_dir: Path) -> tuple[Trainer, TensorDictBase]:
    """A tiny PPO trainer and one collected batch with its advantages."""
    trainer = Trainer(make_config(*TINY, "algo=ppo"), run_dir)
    batch = next(iter(trainer.parts.collector))
    trainer.parts.collector.shutdown()
    with torch.no_grad():
        trainer.parts.advantage(batch)
    return trainer, batch


def test_update_returns_the_mean_of_each_minibatch_loss(tmp_path: Path) -> None:
    trainer, batch = ppo_with_a_batch(tmp_path)
    seen: list[dict[str, float]] = []
    loss = trainer.parts.loss_step

    def recording(minibatch):  # the real loss, each output recorded
        out = loss(minibatch)
        seen.append({k: float(out[k].detach().float().mean()) for k in LOSS_KEYS if k in out.keys()})
        return out

    trainer.parts.loss_step = recording  # type: ignore[assignment]
    metrics = trainer.update(batch)
    algo = trainer.cfg.algo
    steps = algo.epochs * algo.frames_per_batch // algo.minibatch_size
    assert len(seen) == steps
    for key in seen[0]:
        assert metrics[f"train/{key}"] == pytest.approx(sum(s[key] for s in seen) / steps, rel=1e-5, abs=1e-7)
    assert metrics["train/grad_norm"] > 0


def test_each_epoch_visits_every_frame_once(tmp_path: Path) -> None:
    trainer, batch = ppo_with_a_batch(tmp_path)
    seen: list[torch.Tensor] = []
    loss = trainer.parts.loss_step

    def recording(minibatch):
        seen.append(minibatch["observation"].clone())
        return loss(minibatch)

    trainer.parts.loss_step = recording  # type: ignore[assignment]
    trainer.update(batch)
    algo = trainer.cfg.algo
    per_epoch = algo.frames_per_batch // algo.minibatch_size
    every = batch["observation"].reshape(-1, batch["observation"].shape[-1])
    for epoch in range(algo.epochs):
        visited = torch.cat(seen[epoch * per_epoch:(epoch + 1) * per_epoch])
        assert torch.equal(visited.sort(0).values, every.sort(0).values)  # each column: the same multiset
    assert not torch.equal(seen[0], seen[per_epoch])  # a fresh order each epoch


def test_a_loss_that_will_not_compile_is_one_line_naming_the_way_out(tmp_path: Path) -> None:
    from uav_rl.build import CompileFailed

    trainer, batch = ppo_with_a_batch(tmp_path)
    weights = {k: v.clone() for k, v in trainer.parts.actor.state_dict().items()}
    rng = torch.get_rng_state()

    def no_compiler(minibatch):  # draws a random number and leaves gradients, then fails as inductor would
        torch.rand(1)
        sum(p.sum() for p in trainer.parts.actor.parameters()).backward()
        raise RuntimeError("InvalidCxxCompiler: No working C++ compiler found\n(traceback ...)")

    trainer.parts.loss_step = no_compiler  # type: ignore[assignment]
    with pytest.raises(CompileFailed, match=r"^algo.compile=true: the compiled loss failed on its first minibatch "
                                            r"\(RuntimeError: InvalidCxxCompiler: No working C\+\+ compiler found\); "
                                            r"train with algo.compile=false \(an error that stays then is not the "
                                            r"compiler's\)$"):
        trainer.compile_loss(batch)
    assert all(torch.equal(v, weights[k]) for k, v in trainer.parts.actor.state_dict().items())
    assert torch.equal(torch.get_rng_state(), rng)  # the draw was undone
    assert all(p.grad is None for p in trainer.parts.actor.parameters())  # and the gradients dropped


def test_a_non_finite_loss_stops_with_the_last_good_checkpoint_named(tmp_path: Path) -> None:
    trainer, batch = ppo_with_a_batch(tmp_path)
    batch["advantage"][3] = float("nan")
    with pytest.raises(FloatingPointError, match=r"^non-finite loss at frame 0 .*the last good checkpoint is .*last\.pt"):
        trainer.update(batch)


def test_stored_configs_from_before_algo_fd_are_upgraded(tmp_path: Path) -> None:
    """A checkpoint written when k, num_segments, weights and critic sat at the top of ``algo``."""
    train(make_config(*TINY, "total_frames=256"), tmp_path / "run")
    path = tmp_path / "run/checkpoints/last.pt"
    state = load_checkpoint(path)
    algo = state["config"]["algo"]
    fd_config = algo.pop("fd")
    algo.update(k=fd_config["k"], num_segments=fd_config["num_segments"], weights=fd_config["weights"],
                critic=fd_config["critic_heads"])
    del algo["value_norm"], algo["compile"], state["config"]["env"]["reward"]["scale"]  # newer fields
    del state["config"]["env"]["compile"]
    save_checkpoint(path, {k: v for k, v in state.items() if k != "format"})
    upgraded = upgrade_stored_config(load_checkpoint(path)["config"])
    legacy = ("k", "num_segments", "weights", "critic_heads")
    assert upgraded["algo"]["fd"] == {key: fd_config[key] for key in legacy} and "k" not in upgraded["algo"]
    check_train(make_config(*TINY, "total_frames=512", f"checkpoint.resume={path}"))  # resumable as before
    ppo = {"algo": {"name": "ppo", "k": 2.0, "num_segments": 6, "weights": "sqrt", "critic": "shared"}}
    assert upgrade_stored_config(ppo)["algo"] == {"name": "ppo", "fd": None}
    current = OmegaConf.to_container(OmegaConf.structured(make_config()))
    assert upgrade_stored_config(current) is current  # today's configs pass through untouched


@pytest.mark.skipif(tensorboard_missing() is not None, reason="tensorboard is not installed")
def test_tensorboard_logger_writes_event_files(tmp_path: Path) -> None:
    train(make_config(*[o for o in TINY if not o.startswith("logger")], "logger=tensorboard"), tmp_path)
    assert list((tmp_path / "tensorboard").rglob("events.out.tfevents.*"))


def test_tensorboard_missing_is_one_line_naming_the_install(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "tensorboard" else find_spec(name, *a))
    with pytest.raises(ConfigError, match=r"^logger=tensorboard: .*pip install 'uav-rl\[tensorboard\]'") as error:
        check_train(make_config(*TINY, "logger=tensorboard"))
    assert "\n" not in str(error.value)


def test_best_is_higher_success_then_shorter_path() -> None:
    from uav_rl.evaluation import better

    best = {"success_rate": 0.9, "path_length": 400.0}
    assert better({"success_rate": 0.95, "path_length": 500.0}, best)
    assert better({"success_rate": 0.9, "path_length": 390.0}, best)
    assert not better({"success_rate": 0.9, "path_length": 410.0}, best)
    assert not better({"success_rate": 0.85, "path_length": 300.0}, best)
    assert not better({"success_rate": 0.0, "path_length": None}, {"success_rate": 0.0, "path_length": None})
    assert better({"success_rate": 0.0, "path_length": None}, None)


def test_best_checkpoint_holds_the_best_evaluation_and_run_dirs_resolve_to_it(tmp_path: Path) -> None:
    from uav_rl.checkpoint import resolve_checkpoint

    summary = train(make_config(*TINY, "total_frames=768", "eval.interval_frames=256"), tmp_path)
    history = json.loads((tmp_path / "evaluations.json").read_text())["evaluations"]
    best = load_checkpoint(tmp_path / "checkpoints/best.pt")
    chosen = max(history, key=lambda e: (e["success_rate"], -(e["path_length"] or float("inf")), -e["frames"]))
    assert best["frames"] == chosen["frames"] and best["evaluation"]["success_rate"] == chosen["success_rate"]
    assert "optimizer" not in best and summary["frames"] == 768
    assert resolve_checkpoint(tmp_path) == tmp_path / "checkpoints/best.pt"
    with pytest.raises(ConfigError, match=r"holds a policy only \(best.pt\); resume from the run's checkpoints/last.pt"):
        check_train(make_config(*TINY, f"checkpoint.resume={tmp_path / 'checkpoints/best.pt'}"))


def test_a_resumed_run_writes_the_best_checkpoint_it_resumed_with(tmp_path: Path) -> None:
    train(make_config(*TINY, "total_frames=512", "eval.interval_frames=256"), tmp_path / "part")
    before = load_checkpoint(tmp_path / "part/checkpoints/best.pt")
    resumed = make_config(*TINY, "total_frames=512", "eval.interval_frames=256",
                          f"checkpoint.resume={tmp_path / 'part/checkpoints/last.pt'}")
    check_train(make_config(*TINY, f"checkpoint.resume={tmp_path / 'part'}"))  # a run dir resumes from last.pt
    trainer = Trainer(resumed, tmp_path / "resumed")  # nothing left to train: the restore alone writes best.pt
    after = load_checkpoint(tmp_path / "resumed/checkpoints/best.pt")
    trainer.parts.collector.shutdown()
    assert after["frames"] == before["frames"] and after["evaluation"] == before["evaluation"]
    for name, tensor in before["actor"].items():
        assert torch.equal(tensor, after["actor"][name]), name


def test_training_inside_the_shield_logs_its_rate_and_evaluates_inside_it(tmp_path: Path) -> None:
    cfg = make_config(*TINY, "env=random", "shield=true", "shield_penalty=-1", "total_frames=512",
                      "eval.interval_frames=256", "logger=csv")
    train(cfg, tmp_path)
    history = json.loads((tmp_path / "evaluations.json").read_text())["evaluations"]
    assert all(0 <= e["shield_rate"] <= 1 for e in history)
    assert "shield_rate" in load_checkpoint(tmp_path / "checkpoints/best.pt")["evaluation"]
    assert list(tmp_path.glob("logs/*/scalars/train/shield_rate.csv"))
    assert list(tmp_path.glob("logs/*/scalars/train/explained_variance.csv"))
    # Flown as it was trained unless told otherwise.
    record = load_policy(tmp_path / "checkpoints/best.pt")
    env = build.make_env(record.config, num_envs=2, seed=0, device=torch.device("cpu"))
    as_trained = flown_policy(record, env, FlyConfig(map="mixed"))
    plain = flown_policy(record, env, FlyConfig(map="mixed", shield=False))
    assert isinstance(as_trained, Shield) and not isinstance(plain, Shield)


def test_an_actor_with_other_yaw_bounds_acts_on_any_batch_size(tmp_path: Path) -> None:
    # The distribution's bounds are per action, not per UAV: minibatches and evaluation envs of other sizes work.
    summary = train(make_config(*TINY, "env.omega_max=0.8", "total_frames=256", "eval.interval_frames=256"), tmp_path)
    assert summary["frames"] == 256


@pytest.mark.parametrize("bound", [1.0, 2.5])
def test_bounded_tanh_normal_is_torchrls_tanh_normal_bit_for_bit(bound: float) -> None:
    from torchrl.modules import TanhNormal

    from uav_rl.models import BoundedTanhNormal

    low, high = torch.tensor([-bound]), torch.tensor([bound])
    torch.manual_seed(0)
    for n in (1, 256):
        loc, scale = torch.randn(n, 1, requires_grad=True), torch.rand(n, 1) + 0.1
        ours, theirs = BoundedTanhNormal(loc, scale, low, high), TanhNormal(loc, scale, low=low, high=high)
        value = (torch.rand(n, 1) * 2 - 1) * 0.999 * bound
        assert torch.equal(ours.log_prob(value), theirs.log_prob(value))
        grad_ours, = torch.autograd.grad(ours.log_prob(value).sum(), loc)
        grad_theirs, = torch.autograd.grad(theirs.log_prob(value).sum(), loc)
        assert torch.equal(grad_ours, grad_theirs)
        samples = []
        for dist in (ours, theirs):
            torch.manual_seed(3)
            samples.append(dist.rsample())
        assert torch.equal(*samples)
        assert torch.equal(ours.deterministic_sample, theirs.deterministic_sample)


def test_bounded_tanh_normal_keeps_its_inverse_transforms_alive() -> None:
    """torch.compile (algo.compile) guards on a transform's weakly held inverse; one that the garbage collector
    takes between two updates would recompile the loss. The shared transform's inverses are pinned."""
    import gc

    from uav_rl.models import BoundedTanhNormal

    low, high = torch.tensor([-0.5]), torch.tensor([0.5])
    dist = BoundedTanhNormal(torch.zeros(4, 1), torch.ones(4, 1), low, high)
    dist.log_prob(torch.full((4, 1), 0.1))
    gc.collect()
    for part in [dist._t, *getattr(dist._t, "parts", ())]:
        assert part._inv is not None and part._inv() is not None
        assert part.inv is part.inv  # the same inverse every time, never a fresh one
