"""Training on the whole machine (issue #34): ``collector=async`` (the env in a process of its own, one update
stale) and ``eval.background`` (evaluations in a process of their own, on the weights at their frame count), and
the ``auto`` layout (one process for the env, the evaluations on a spare core). Tiny budgets, no timing: bench/perf/throughput.py measures the speed."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest
import torch

from tests.helpers import TINY, make_config, untimed
from uav_rl.checkpoint import load_checkpoint
from uav_rl.collectors import LAG_KEY, CollectorFailed, resolve_layout
from uav_rl.config import ConfigError
from uav_rl.evaluation import evaluation_episodes
from uav_rl.evaluation_process import EvaluationFailed, Snapshot
from uav_rl.models import policy_scale
from uav_rl.train import STALE_WEIGHT_CAP, Trainer, check_train, train

ASYNC = [*TINY, "collector=async"]  # (a later override wins over TINY's collector=single)
BACKGROUND = [*TINY, "eval.background=true"]
CPU = torch.device("cpu")


def evaluations(run: Path) -> list[dict]:
    return untimed(json.loads((run / "evaluations.json").read_text())["evaluations"])  # type: ignore[return-value]


def turn_hard_left(trainer: Trainer) -> float:
    """Weights whose every action is +omega_max (a loc far past the bound, almost no std); omega_max."""
    with torch.no_grad():
        last = [m for m in trainer.parts.actor.modules() if isinstance(m, torch.nn.Linear)][-1]
        last.weight.zero_()
        last.bias.fill_(50.0)
    policy_scale(trainer.parts.actor).set_std(1e-3)
    return trainer.parts.env.base_env.config.omega_max


def test_auto_uses_a_spare_core_for_the_evaluations_and_one_core_keeps_todays_loop() -> None:
    cfg = make_config(*TINY, "collector=auto", "eval.background=null")
    # the env stays in the trainer's process: async is asked for, never picked (its stale batches cost FD-PPO more
    # frames to target than they save, docs/guide/whole-machine.md)
    assert resolve_layout(cfg, CPU, cores=2).describe() == {"collector": "single", "evaluation": "background process"}
    assert resolve_layout(cfg, CPU, cores=1).describe() == {"collector": "single",
                                                              "evaluation": "in the trainer's process"}
    threads = make_config(*TINY, "collector=auto", "eval.background=null", "num_threads=2")
    assert resolve_layout(threads, CPU, cores=2) == resolve_layout(cfg, CPU, cores=1)  # the learner takes both
    assert not resolve_layout(cfg, torch.device("cuda"), cores=8).background_evaluation  # evaluations on the GPU
    assert resolve_layout(make_config(*ASYNC), CPU, cores=1).collector == "async"  # asked for: as asked
    with pytest.raises(ConfigError, match=r"^collector.num_workers=2: must be 1 with collector=async"):
        make_config(*ASYNC, "collector.num_workers=2")


def test_weights_reach_the_env_process_one_batch_later_and_the_lag_says_so(tmp_path: Path) -> None:
    trainer = Trainer(make_config(*ASYNC), tmp_path)
    collection = trainer.parts.collector
    try:
        first = collection.next_batch()
        assert first.batch_size == (8, 32) and (first[LAG_KEY] == 0).all()  # the initial weights, on-policy
        omega = turn_hard_left(trainer)
        collection.update_policy_weights_(trainer.parts.actor)  # "update 1" done
        second = collection.next_batch()  # collected while update 1 ran: the initial weights, one update behind
        assert (second[LAG_KEY] == 1).all()
        assert (second["action"].abs() < 0.999 * omega).float().mean() > 0.5
        collection.update_policy_weights_(trainer.parts.actor)
        third = collection.next_batch()  # collected with update 1's weights, the whole batch
        assert (third[LAG_KEY] == 1).all()
        torch.testing.assert_close(third["action"], torch.full_like(third["action"], omega), atol=1e-3, rtol=0)
        staleness = trainer.staleness(third)
        assert staleness["train/policy_lag"] == staleness["train/policy_lag_max"] == 1.0
    finally:
        collection.shutdown()


def test_a_stale_batch_is_clipped_around_the_learners_policy_and_weighted_by_the_ratio(tmp_path: Path) -> None:
    """Decoupled PPO: after Trainer.decouple the batch's log-probabilities are the learner's (PPO's ratio starts the
    update at 1) and each advantage is scaled by pi_learner / pi_collected, capped at STALE_WEIGHT_CAP."""
    trainer = Trainer(make_config(*ASYNC), tmp_path)
    collection = trainer.parts.collector
    try:
        collection.next_batch()
        with torch.no_grad():  # "update 1": the learner's policy moves away from the one collecting
            for parameter in trainer.parts.actor.parameters():
                parameter.add_(0.3 * torch.randn_like(parameter))
        collection.update_policy_weights_(trainer.parts.actor)
        stale = collection.next_batch()  # collected with the initial weights
        trainer.prepare(stale)
        collected, advantage = stale["action_log_prob"].clone(), stale["advantage"].clone()
        capped_share = trainer.decouple(stale)["train/stale_weight_capped"]
        learner = trainer.parts.actor.get_dist(stale).log_prob(stale["action"])
        torch.testing.assert_close(stale["action_log_prob"], learner)
        assert (learner - collected).abs().max() > 1e-3  # the two policies differ: the test has something to show
        weight = (learner - collected).exp().clamp(max=STALE_WEIGHT_CAP)
        torch.testing.assert_close(stale["advantage"], advantage * weight.unsqueeze(-1))
        ratio = (learner - collected).exp()
        assert bool((ratio > STALE_WEIGHT_CAP).any()) and bool((ratio < STALE_WEIGHT_CAP).any())  # both kinds occur
        capped = ratio > STALE_WEIGHT_CAP
        torch.testing.assert_close(stale["advantage"][capped], STALE_WEIGHT_CAP * advantage[capped])
        assert capped_share == float(capped.float().mean())  # logged: how often the cap decided
    finally:
        collection.shutdown()


def test_async_trains_end_to_end_and_resumes_the_learner_exactly(tmp_path: Path) -> None:
    first = train(make_config(*ASYNC, "total_frames=512"), tmp_path / "first")
    assert first["frames"] == 512 and first["layout"] == {"collector": "async", "evaluation": "in the trainer's process"}
    last = tmp_path / "first/checkpoints/last.pt"
    resumed = make_config(*ASYNC, "total_frames=768", f"checkpoint.resume={last}")
    trainer = Trainer(resumed, tmp_path / "second", resume=check_train(resumed))
    stored = load_checkpoint(last)
    for key, value in trainer.parts.actor.state_dict().items():
        assert torch.equal(value, stored["actor"][key])
    assert trainer.parts.optimizer.state_dict()["state"][0]["step"] == stored["optimizer"]["state"][0]["step"]
    summary = trainer.run()
    assert summary["frames"] == 768
    assert [e["frames"] for e in evaluations(tmp_path / "second")] == [256, 512, 768]
    assert evaluations(tmp_path / "second")[:2] == evaluations(tmp_path / "first")


def test_background_evaluations_are_the_in_process_ones_and_best_pt_holds_the_weights_at_their_frame(
        tmp_path: Path) -> None:
    """The same training (collector=single) evaluated in-process and in the background: the same evaluations,
    frames_to_target and best.pt, whose weights are those of its frame (256), not the run's last (768)."""
    overrides = [*TINY, "total_frames=768", "eval.target_success=0"]
    here = train(make_config(*overrides), tmp_path / "here")
    there = train(make_config(*overrides, "eval.background=true"), tmp_path / "there")
    assert there["layout"]["evaluation"] == "background process"
    assert evaluations(tmp_path / "there") == evaluations(tmp_path / "here")
    assert {k: v for k, v in untimed(there).items() if k != "layout"} == {  # type: ignore[union-attr]
        k: v for k, v in untimed(here).items() if k != "layout"}  # type: ignore[union-attr]
    assert here["frames_to_target"] == there["frames_to_target"] == 256
    best = {run: load_checkpoint(tmp_path / run / "checkpoints/best.pt") for run in ("here", "there")}
    assert best["here"]["frames"] == best["there"]["frames"] == 256
    last = load_checkpoint(tmp_path / "there/checkpoints/last.pt")
    for key, value in best["here"]["actor"].items():
        assert torch.equal(best["there"]["actor"][key], value)
    assert any(not torch.equal(best["there"]["actor"][k], v) for k, v in last["actor"].items())


def test_a_random_map_run_evaluated_in_the_background_draws_the_layout_it_flew(tmp_path: Path) -> None:
    """trajectories.png of a random-map run is drawn on the layout the evaluation process flew (this process's
    evaluation env never flies: its layouts are blank, and drawing one refused the run at its very end)."""
    overrides = [*BACKGROUND, "env=random", "total_frames=512", "eval.episodes=4"]
    summary = train(make_config(*overrides), tmp_path / "run")
    assert summary["layout"]["evaluation"] == "background process"
    assert (tmp_path / "run" / "trajectories.png").stat().st_size > 0
    flown = load_checkpoint(tmp_path / "run/checkpoints/last.pt")
    assert flown["frames"] == 512


def test_a_dead_evaluation_process_stops_the_run_naming_it_and_the_last_checkpoint(tmp_path: Path) -> None:
    trainer = Trainer(make_config(*BACKGROUND, "total_frames=1024"), tmp_path / "run")
    trainer.save()
    checkpoint = tmp_path / "run/checkpoints/last.pt"
    process = trainer.evaluations.process  # type: ignore[union-attr]
    os.kill(process.pid, signal.SIGKILL)  # type: ignore[arg-type]
    process.join()
    with pytest.raises(EvaluationFailed) as failure:
        trainer.run()
    message = str(failure.value)
    assert "\n" not in message
    assert message.startswith(f"the evaluation process (pid {process.pid}, exit code -9) ended before the "
                              "evaluation of frame 256 was back, at frame 256; ")
    assert message.endswith(f"the last checkpoint {checkpoint} is intact: resume with checkpoint.resume={checkpoint}")


def test_a_checkpoint_keeps_the_evaluations_not_back_and_a_resume_flies_them(tmp_path: Path) -> None:
    trainer = Trainer(make_config(*BACKGROUND, "total_frames=512"), tmp_path / "run")
    snapshot = Snapshot.of(trainer.parts.actor, trainer.parts.critic, frames=256, wall_time_s=1.5)
    trainer.evaluations.submit(snapshot)  # type: ignore[union-attr]
    trainer.save()  # before its evaluation is booked
    trainer.evaluations.close()  # type: ignore[union-attr]
    last = tmp_path / "run/checkpoints/last.pt"
    assert [p["frames"] for p in load_checkpoint(last)["pending_evaluations"]] == [256]
    resumed = make_config(*TINY, "total_frames=512", f"checkpoint.resume={last}")  # eval.background=false now
    again = Trainer(resumed, tmp_path / "resumed", resume=check_train(resumed))
    expected = evaluation_episodes(trainer.parts.eval_env, trainer.parts.eval_policy, seed=trainer.evaluator.seed,
                                   episodes=trainer.evaluator.episodes).metrics()
    assert again.evaluator.history == [{"frames": 256, "wall_time_s": 1.5, **expected}]


def test_queued_evaluations_come_back_in_order_one_in_the_pipe_at_a_time(tmp_path: Path) -> None:
    """Evaluations submitted faster than they fly: one snapshot is in the pipe at a time (a queue in the pipe would
    fill it while the process waits to send a reply: a deadlock), and all come back, oldest first."""
    trainer = Trainer(make_config(*BACKGROUND, "eval.episodes=16", "eval.trajectories=16"), tmp_path / "run")
    process = trainer.evaluations
    assert process is not None
    try:
        sent = []
        process._send = lambda snapshot, send=process._send: (sent.append(snapshot.frames), send(snapshot))[1]
        for frames in range(256, 256 * 9, 256):
            process.submit(Snapshot.of(trainer.parts.actor, trainer.parts.critic, frames=frames, wall_time_s=0.0))
        assert sent == [256]  # the others wait in the trainer
        done = process.finished(frames=2048, wait=True)
        assert [snapshot.frames for snapshot, _ in done] == sent == list(range(256, 256 * 9, 256))
        assert all(len(results.success) == 16 for _, results in done)
    finally:
        process.close()


def test_a_trainer_that_fails_to_build_leaves_no_evaluation_process(tmp_path: Path) -> None:
    import multiprocessing
    from unittest import mock

    from uav_rl import train as trainer_module

    with mock.patch.object(trainer_module.build, "training_parts", side_effect=RuntimeError("no parts")), \
            pytest.raises(RuntimeError, match="no parts"):
        Trainer(make_config(*BACKGROUND), tmp_path)
    assert not [p for p in multiprocessing.active_children() if p.name == "uav-rl evaluation"]


def test_a_dead_env_process_stops_the_run_naming_it_and_the_last_checkpoint(tmp_path: Path) -> None:
    trainer = Trainer(make_config(*ASYNC, "total_frames=1024"), tmp_path / "run")
    trainer.parts.collector.next_batch()
    trainer.save()
    checkpoint = tmp_path / "run/checkpoints/last.pt"
    os.kill(trainer.parts.collector.collector.procs[0].pid, signal.SIGKILL)
    with pytest.raises(CollectorFailed) as failure:
        trainer.run()
    message = str(failure.value)
    assert "\n" not in message
    assert message.startswith("collector worker 0 (exit code -9) ended during collection at frame 0; ")
    assert message.endswith(f"the last checkpoint {checkpoint} is intact: resume with checkpoint.resume={checkpoint}")
