"""The ``collector`` group: single, multi_sync and ray behind one interface; weights reach the workers; a dead
worker stops the run with one line and a resumable checkpoint. The ray cases need the cluster extra."""

from __future__ import annotations

import importlib.util
import multiprocessing
import os
import signal
from pathlib import Path

import pytest
import torch

from tests.helpers import TINY, make_config
from uav_rl.checkpoint import load_checkpoint
from uav_rl.collectors import Collection, CollectorFailed, WorkerDied
from uav_rl.config import ConfigError
from uav_rl.models import policy_scale
from uav_rl.train import Trainer, check_train

MULTI = [*TINY, "collector=multi_sync"]
HAS_RAY = importlib.util.find_spec("ray") is not None
# Ray's workers start a local Ray instance (30-70 s a test on 2 cores): slow, run by CI's `make test-slow`.
WORKER_KINDS = ["multi_sync", pytest.param("ray", marks=[pytest.mark.slow, pytest.mark.skipif(
    not HAS_RAY, reason="the cluster extra is not installed (pip install 'uav-rl[cluster]')")])]


def kill_worker(trainer: Trainer, worker: int) -> None:
    """SIGKILL a multi_sync worker process, or kill a ray worker's actor."""
    if trainer.cfg.collector.kind == "ray":
        import ray

        ray.kill(trainer.parts.collector.collector.remote_collectors[worker])
    else:
        os.kill(trainer.parts.collector.collector.procs[worker].pid, signal.SIGKILL)


def first_batch(tmp_path: Path, *overrides: str):
    trainer = Trainer(make_config(*TINY, *overrides), tmp_path)
    try:
        return trainer.parts.collector.next_batch().clone()
    finally:
        trainer.parts.collector.shutdown()


def test_one_worker_steps_the_same_envs_as_single(tmp_path: Path) -> None:
    """Documented difference: the worker samples actions from its own RNG, so only the envs (seed, initial
    headings, first observations) are the same, not the actions."""
    single = first_batch(tmp_path / "single")
    multi = first_batch(tmp_path / "multi", "collector=multi_sync", "collector.num_workers=1")
    assert multi.batch_size == single.batch_size
    torch.testing.assert_close(multi[:, 0]["observation"], single[:, 0]["observation"])
    torch.testing.assert_close(multi[:, 0]["heading"], single[:, 0]["heading"])


@pytest.mark.parametrize("kind", WORKER_KINDS)
def test_two_workers_give_one_batch_of_every_env_and_new_weights_reach_them(tmp_path: Path, kind: str) -> None:
    trainer = Trainer(make_config(*TINY, f"collector={kind}", "collector.num_workers=2"), tmp_path)
    try:
        batch = trainer.parts.collector.next_batch()
        n, t = trainer.cfg.env.num_envs, trainer.cfg.algo.frames_per_batch // trainer.cfg.env.num_envs
        assert batch.batch_size == (n, t)
        assert not torch.equal(batch[: n // 2, 0]["heading"], batch[n // 2:, 0]["heading"])  # own seeds
        omega = trainer.parts.env.base_env.config.omega_max
        assert (batch["action"].abs() < 0.999 * omega).float().mean() > 0.5  # the initial policy spreads its actions
        with torch.no_grad():  # a policy that always turns hard left: a loc far beyond the bound, almost no std
            last = [m for m in trainer.parts.actor.modules() if isinstance(m, torch.nn.Linear)][-1]
            last.weight.zero_()
            last.bias.fill_(50.0)
        policy_scale(trainer.parts.actor).set_std(1e-3)
        trainer.parts.collector.update_policy_weights_(trainer.parts.actor)
        after = trainer.parts.collector.next_batch()
        torch.testing.assert_close(after["action"], torch.full_like(after["action"], omega), atol=1e-3, rtol=0)
    finally:
        trainer.parts.collector.shutdown()


@pytest.mark.parametrize("kind", WORKER_KINDS)
def test_a_dead_worker_stops_the_run_naming_it_and_the_checkpoint_that_resumes(tmp_path: Path, kind: str) -> None:
    workers = [*TINY, f"collector={kind}", "collector.num_workers=2"]
    trainer = Trainer(make_config(*workers, "total_frames=1024"), tmp_path / "run")
    trainer.parts.collector.next_batch()
    trainer.save()
    checkpoint = tmp_path / "run/checkpoints/last.pt"
    kill_worker(trainer, 1)
    with pytest.raises(CollectorFailed) as failure:
        trainer.run()
    message = str(failure.value)
    assert "\n" not in message
    dead = "worker 1 (exit code -9)" if kind == "multi_sync" else "worker 1 (Ray actor)"
    assert message.startswith(f"collector {dead} ended during collection at frame 0")
    assert f"the last checkpoint {checkpoint} is intact: resume with checkpoint.resume={checkpoint}" in message
    assert isinstance(failure.value.__cause__, WorkerDied)
    trainer.parts.collector.shutdown()
    assert "optimizer" in load_checkpoint(checkpoint)  # intact
    resumed = make_config(*workers, "total_frames=512", f"checkpoint.resume={checkpoint}")
    check_train(resumed)
    summary = Trainer(resumed, tmp_path / "resumed").run()
    assert summary["frames"] == 512


def test_multi_sync_config_is_checked() -> None:
    with pytest.raises(ConfigError, match=r"^collector.num_workers=3: must be a divisor of env.num_envs \(8\)"):
        make_config(*MULTI, "collector.num_workers=3")
    with pytest.raises(ConfigError, match=r"^collector.kind='mpi'"):
        make_config(*TINY, "collector.kind=mpi")
    with pytest.raises(ConfigError, match=r"^collector.num_workers=3: must be a divisor"):
        make_config(*TINY, "collector=ray", "collector.num_workers=3")


def test_ray_without_ray_is_one_line_naming_the_install(monkeypatch: pytest.MonkeyPatch) -> None:
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else find_spec(name, *a))
    with pytest.raises(ConfigError, match=r"^collector=ray needs ray: pip install 'uav-rl\[cluster\]'$"):
        check_train(make_config(*TINY, "collector=ray"))


def test_two_workers_fly_inside_the_shield_and_keep_the_policys_actions(tmp_path: Path) -> None:
    trainer = Trainer(make_config(*TINY, "env=random", "shield=true", "shield_penalty=-1", "collector=multi_sync",
                                  "collector.num_workers=2"), tmp_path)
    try:
        batch = trainer.parts.collector.next_batch().clone()
        with torch.no_grad():
            log_prob = trainer.parts.actor.get_dist(batch).log_prob(batch["action"])
    finally:
        trainer.parts.collector.shutdown()
    # The stored action is the policy's: its log-prob under the (unchanged) policy is the stored one.
    torch.testing.assert_close(log_prob, batch["action_log_prob"], rtol=1e-4, atol=1e-4)
    flags = batch["next", "shielded"]
    assert flags.dtype == torch.bool and flags.shape == batch["next", "reward"].shape
    terms = sum(batch["next", "reward_terms", key] for key in batch["next", "reward_terms"].keys())
    torch.testing.assert_close(batch["next", "reward"] - terms, -flags.float())


class _Process:
    def __init__(self, exitcode: int | None) -> None:
        self.exitcode, self._closed = exitcode, False

    def is_alive(self) -> bool:
        return self.exitcode is None


class _Failing:
    """A multi_sync collector whose next batch fails as torchrl's can when a worker dies: on a pipe to the dead
    worker, or in torchrl's own check, which closes the workers it terminated before they have exited."""

    def __init__(self, error: Exception, *exitcodes: int | None) -> None:
        self.error, self.procs = error, [_Process(code) for code in exitcodes]

    def __iter__(self) -> _Failing:
        return self

    def __next__(self) -> None:
        raise self.error


@pytest.mark.parametrize("error", [BrokenPipeError(32, "Broken pipe"),
                                   ValueError("Cannot close a process while it is still running.")])
def test_a_worker_death_torchrl_does_not_name_is_named(error: Exception) -> None:
    # Worker 0 was terminated by torchrl (SIGTERM) after worker 1 was killed: worker 1 is the one named.
    with pytest.raises(WorkerDied, match=r"^collector worker 1 \(exit code -9\) ended during collection$"):
        Collection(_Failing(error, -signal.SIGTERM, -9), "multi_sync").next_batch()
    with pytest.raises(type(error)):  # every worker alive: not a death, the error itself
        Collection(_Failing(error, None, None), "multi_sync").next_batch()


def test_a_dead_worker_is_named_when_torchrls_own_check_fails_first(tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """The race a slow machine hit: torchrl terminates the live workers and closes them 0.1 s later, before they
    have exited. Without that wait it happens every time."""
    import time

    import torchrl._utils

    class NoWait:
        def __getattr__(self, name: str):
            return getattr(time, name)

        def sleep(self, seconds: float) -> None:
            pass

    monkeypatch.setattr(torchrl._utils, "time", NoWait())
    trainer = Trainer(make_config(*TINY, "collector=multi_sync", "collector.num_workers=2", "total_frames=1024"),
                      tmp_path)
    trainer.parts.collector.next_batch()
    kill_worker(trainer, 1)
    try:
        with pytest.raises(CollectorFailed, match=r"^collector worker 1 \(exit code -9\) ended during collection"):
            trainer.run()
    finally:
        trainer.parts.collector.shutdown()


def test_a_run_that_fails_mid_training_leaves_no_collector_worker(tmp_path: Path) -> None:
    before = set(multiprocessing.active_children())
    trainer = Trainer(make_config(*MULTI, "collector.num_workers=2", "total_frames=1024"), tmp_path / "run")
    trainer.parts.collector.next_batch()  # the workers are up
    workers = [p for p in multiprocessing.active_children() if p not in before]
    assert workers  # the collector's processes, started with the trainer

    def fail(batch):  # type: ignore[no-untyped-def]
        raise FloatingPointError("non-finite loss (injected)")

    trainer.update = fail  # type: ignore[method-assign]
    with pytest.raises(FloatingPointError, match="injected"):
        trainer.run()
    for process in workers:
        process.join(timeout=30)
    assert not [p for p in workers if p.is_alive()]
