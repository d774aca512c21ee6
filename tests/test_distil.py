"""``python -m uav_rl.distil``: DAgger of the refiner into a policy, its labels, its checkpoints and its CLI."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from tests.helpers import TINY, cli, make_config, untimed
from uav_rl import checkpoint as ckpt
from uav_rl.config import ConfigError, DistilConfig
from uav_rl.distil import RESUME_KEY, Distiller, check_distil
from uav_rl.evaluation import better
from uav_rl.interrupt import Interrupted
from uav_rl.label_ring import LabelRing
from uav_rl.train import train

SMALL = {"iterations": 2, "steps": 12, "num_envs": 4, "eval_episodes": 4, "progress": False}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("tiny")
    train(make_config(*TINY, "env=simple"), folder)
    return folder


def test_the_label_ring_keeps_the_newest_and_visit_each_once_per_pass() -> None:
    labels = LabelRing(capacity=5)
    labels.add(torch.arange(3.0)[:, None], -torch.arange(3.0)[:, None])
    labels.add(torch.arange(3.0, 7.0)[:, None], -torch.arange(3.0, 7.0)[:, None])
    assert labels.size == 5
    batches = labels.batches(2, torch.Generator().manual_seed(0))
    observations = torch.cat([o for o, _ in batches]).squeeze(-1)
    actions = torch.cat([a for _, a in batches]).squeeze(-1)
    assert [len(o) for o, _ in batches] == [2, 2, 1]
    assert sorted(observations.tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]  # 0 and 1, the oldest, were dropped
    assert sorted(labels.kept()[0].squeeze(-1).tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]
    assert torch.equal(actions, -observations)  # each label stays with its observation


def test_the_label_ring_state_restores_into_a_ring_as_large_or_larger() -> None:
    wrapped = LabelRing(capacity=5)
    for start in (0, 3, 6):  # 9 labels in a ring of 5: it wrapped, the next slot is 4
        wrapped.add(torch.arange(start, start + 3.0)[:, None], -torch.arange(start, start + 3.0)[:, None])
    state = wrapped.state_dict()
    assert state["size"] == 5 and state["next"] == 4
    again = LabelRing(capacity=5)
    again.load_state_dict(state)
    for ring in (wrapped, again):  # both go on alike: the next label overwrites slot 4 (label 4, the oldest)
        ring.add(torch.tensor([[9.0]]), torch.tensor([[-9.0]]))
    assert torch.equal(again.kept()[0], wrapped.kept()[0]) and again.kept()[0].squeeze(-1).tolist() == [5, 6, 7, 8, 9]
    early = LabelRing(capacity=4)
    early.add(torch.arange(3.0)[:, None], torch.zeros(3, 1))
    larger = LabelRing(capacity=10)  # a resume that raised the iterations, before the ring first wrapped
    larger.load_state_dict(early.state_dict())
    assert larger.size == 3 and larger.kept()[0].squeeze(-1).tolist() == [0.0, 1.0, 2.0]
    with pytest.raises(ValueError, match="3 labels kept, more than this run's buffer of 2"):
        LabelRing(capacity=2).load_state_dict(early.state_dict())
    empty = LabelRing(capacity=3)
    empty.load_state_dict(LabelRing(capacity=3).state_dict())
    assert empty.size == 0


def distiller(run_dir: Path | None, out: Path, **overrides: object) -> Distiller:
    cfg = DistilConfig(checkpoint=None if run_dir is None else str(run_dir), **{**SMALL, **overrides})
    return Distiller(cfg, out, *check_distil(cfg))


class StopAfter:
    """A stand-in for GracefulStop: a signal "arrives" once ``boundaries`` iteration boundaries have been read."""

    def __init__(self, boundaries: int) -> None:
        self.reads, self.boundaries = 0, boundaries

    @property
    def received(self) -> int | None:
        self.reads += 1
        return 15 if self.reads > self.boundaries else None


def assert_same_policy_files(one: Path, other: Path) -> None:
    """best.pt and last.pt of two run dirs: every tensor bit for bit, every other value equal (but timings)."""
    for name in ("best.pt", "last.pt"):
        a, b = (torch.load(d / "checkpoints" / name, weights_only=True) for d in (one, other))
        assert sorted(a) == sorted(b), name
        for key in a:
            if isinstance(a[key], dict) and all(isinstance(v, torch.Tensor) for v in a[key].values()):
                assert a[key].keys() == b[key].keys() and all(torch.equal(a[key][k], b[key][k]) for k in a[key]), key
            else:
                assert untimed(a[key]) == untimed(b[key]), (name, key)


def test_a_stopped_distillation_resumes_bit_for_bit(tmp_path: Path) -> None:
    # The shipped default flies random layouts with geodesic fields: the pool, the fields and the episodes in flight
    # are restored. The stopped run was asked for 50 iterations, the resume for 3: a run of 3 is the first 3 of 50.
    straight = distiller(None, tmp_path / "straight", iterations=3, epochs=2, minibatch_size=8).run()
    stopped = distiller(None, tmp_path / "stopped", iterations=50, epochs=2, minibatch_size=8)
    with pytest.raises(Interrupted) as raised:
        stopped.run(StopAfter(1))  # read after iteration 0 (the start's evaluation) and after iteration 1
    last = tmp_path / "stopped" / "checkpoints" / "last.pt"
    assert str(raised.value) == (
        f"stopped by signal 15 after iteration 1 of 50; kept {last} and {tmp_path / 'stopped' / 'distil.json'}. "
        f"Resume with: python -m uav_rl.distil <the same overrides> resume={last}")
    kept = json.loads((tmp_path / "stopped" / "distil.json").read_text())
    assert kept["complete"] is False and [h["iteration"] for h in kept["iterations"]] == [0, 1]
    assert not (tmp_path / "stopped" / "distil.png").exists()
    state = ckpt.load_checkpoint(last)
    assert state[RESUME_KEY]["iterations_done"] == 1 and state[RESUME_KEY]["labels"]["size"] == 12 * 4
    assert ckpt.load_policy(last).evaluation == kept["iterations"][-1]  # a policy file too
    resumed = distiller(None, tmp_path / "resumed", iterations=3, epochs=2, minibatch_size=8, resume=str(last)).run()
    assert_same_policy_files(tmp_path / "straight", tmp_path / "resumed")
    assert resumed.pop("resumed_from") == str(last)
    assert untimed(resumed) == untimed(straight) and "complete" not in straight
    written = json.loads((tmp_path / "resumed" / "distil.json").read_text())
    assert untimed(written) == untimed({**json.loads((tmp_path / "straight" / "distil.json").read_text()),
                                        "resumed_from": str(last)})


def test_a_resume_is_refused_unless_it_continues_a_stopped_run(run_dir: Path, tmp_path: Path) -> None:
    stopped = distiller(run_dir, tmp_path / "stopped", iterations=4)
    with pytest.raises(Interrupted):
        stopped.run(StopAfter(2))  # after iteration 2
    last = tmp_path / "stopped" / "checkpoints" / "last.pt"

    def refused(**overrides: object) -> str:
        cfg = DistilConfig(**{**SMALL, "checkpoint": str(run_dir), "iterations": 4, "resume": str(last), **overrides})
        with pytest.raises((ConfigError, ckpt.CheckpointError)) as error:
            check_distil(cfg)
        return str(error.value)

    assert refused(steps=13) == ("steps=13: differs from the stopped run's steps=12; resume with its overrides "
                                 "(only iterations, device, num_threads, progress may change)")
    assert refused(iterations=1) == (f"iterations=1: must be at least the 2 iterations the stopped run finished "
                                     f"(resume={str(last)!r})")
    assert refused(resume=str(run_dir)).startswith(f"resume={str(run_dir)!r}: holds no stopped distillation")
    assert refused(resume=str(tmp_path / "none.pt")).startswith(f"resume={str(tmp_path / 'none.pt')!r}: file not found")
    assert refused(checkpoint="generalist").startswith("checkpoint='generalist': differs from the stopped run's")
    finished = distiller(run_dir, tmp_path / "finished", iterations=1)
    finished.run()
    assert refused(resume=str(tmp_path / "finished")).startswith(f"resume={str(tmp_path / 'finished')!r}: holds no")
    # The settings may change where they change nothing: iterations (up), progress, threads.
    cfg = DistilConfig(checkpoint=str(run_dir), **{**SMALL, "iterations": 6, "progress": True, "resume": str(last)})
    _, resume = check_distil(cfg)
    assert resume is not None and resume[RESUME_KEY]["iterations_done"] == 2


def test_the_teacher_flies_what_it_labels_when_its_share_is_one(run_dir: Path, tmp_path: Path) -> None:
    parts = distiller(run_dir, tmp_path, teacher_share=1.0, teacher_decay=1.0)
    flown: list[torch.Tensor] = []
    step = parts.env.step_and_maybe_reset

    def spy(td):  # type: ignore[no-untyped-def]
        flown.append(td.get("action").clone())
        return step(td)

    parts.env.step_and_maybe_reset = spy  # type: ignore[method-assign]
    _, relabelled = parts.collect(parts.env.reset(), 1.0, bar=_NoBar())
    assert parts.labels.size == SMALL["steps"] * SMALL["num_envs"]
    assert torch.equal(torch.cat(flown), parts.labels.kept()[1])
    assert 0.0 < relabelled <= 1.0  # a policy of two tiny updates is corrected somewhere
    assert parts.share(0) == 1.0 and distiller(run_dir, tmp_path, teacher_decay=0.5).share(2) == 0.25


def test_the_teacher_plans_for_the_body_grown_by_the_shield_margin(run_dir: Path, tmp_path: Path) -> None:
    plain, kept = distiller(run_dir, tmp_path), distiller(run_dir, tmp_path, shield_margin=2.0)
    assert plain.teacher.config.uav_radius == 0.0 and kept.teacher.config.uav_radius == 2.0
    assert kept.env.config.uav_radius == 0.0  # the flight itself meets the true body
    td = kept.env.reset()
    td["action"] = torch.zeros(td.shape[0], 1)
    assert kept.teacher(td)[0].shape == (td.shape[0], 1)


def test_with_no_teacher_share_the_policy_flies_and_the_buffer_keeps_the_newest(run_dir: Path, tmp_path: Path) -> None:
    parts = distiller(run_dir, tmp_path, buffer=20)
    flown: list[torch.Tensor] = []
    own: list[torch.Tensor] = []
    observed: list[torch.Tensor] = []
    step, act = parts.env.step_and_maybe_reset, parts.actor.forward

    def spy_step(td):  # type: ignore[no-untyped-def]
        flown.append(td.get("action").clone())
        return step(td)

    def spy_actor(td):  # type: ignore[no-untyped-def]
        observed.append(td.get("observation").clone())
        td = act(td)
        own.append(td.get("action").clone())
        return td

    parts.env.step_and_maybe_reset = spy_step  # type: ignore[method-assign]
    parts.actor.forward = spy_actor  # type: ignore[method-assign]
    parts.collect(parts.env.reset(), 0.0, bar=_NoBar())
    assert torch.equal(torch.cat(flown), torch.cat(own))  # share 0: every decision is the policy's own
    observations, _ = parts.labels.kept()
    assert parts.labels.size == 20  # 48 labelled, the last 20 kept: the last five decisions of the 4 UAVs
    # Stored in a ring of 20 slots, 4 rows a decision: decisions 11 and 12 wrote slots 0-7 over decisions 6 and 7.
    seen = torch.cat(observed)[-20:]
    assert torch.equal(observations, torch.roll(seen, 8, dims=0))


def test_distillation_fits_the_labels_and_keeps_the_best_evaluation(run_dir: Path, tmp_path: Path) -> None:
    parts = distiller(run_dir, tmp_path, epochs=50, minibatch_size=32, lr=1e-3)
    start = {k: v.clone() for k, v in parts.actor.state_dict().items()}
    summary = parts.run()
    observations, labels = parts.labels.kept()

    def error(weights: dict[str, torch.Tensor]) -> float:
        parts.actor.load_state_dict(weights)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            flown = parts.actor(TensorDict({"observation": observations}, batch_size=[len(labels)]))["action"]
        return float(((flown - labels) ** 2).mean())

    last = ckpt.load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert error(last["actor"]) < 0.5 * error(start)
    history = summary["iterations"]
    assert [h["iteration"] for h in history] == [0, 1, 2] and history[0]["labels"] == 0
    assert [h["teacher_share"] for h in history[1:]] == [1.0, 0.5]
    assert history[-1]["labels"] == SMALL["iterations"] * SMALL["steps"] * SMALL["num_envs"]
    best = None
    for entry in history:
        best = entry if better(entry, best) else best
    assert summary["best"] == best
    stored = ckpt.load_checkpoint(tmp_path / "checkpoints" / "best.pt")
    assert stored["evaluation"] == best and stored["distil"]["source"] == str(run_dir)  # as it was named
    assert ckpt.load_checkpoint(tmp_path / "checkpoints" / "last.pt")["evaluation"] == history[-1]
    assert ckpt.load_policy(tmp_path / "checkpoints" / "best.pt").config == ckpt.load_policy(run_dir).config  # as the start
    written = json.loads((tmp_path / "distil.json").read_text())
    assert written["best"] == best and set(written["teacher"]) >= {"success_rate", "path_length", "shield_rate"}
    assert (tmp_path / "distil.png").stat().st_size > 0


@pytest.mark.slow  # ~25 s: distil's CLI and three apps flying its output (the default suite is at its 10 minutes; CI runs it in make test-slow)
def test_distil_cli_writes_a_checkpoint_the_other_apps_fly(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "distil"
    result = cli("uav_rl.distil", f"checkpoint={run_dir}", "iterations=1", "steps=6", "num_envs=2", "eval_episodes=2",
                 "progress=false", f"hydra.run.dir={out}")
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.startswith(f"distilled {run_dir} in ") and "(the refiner over the start: " in result.stdout
    flown = cli("uav_rl.fly", "map=simple", "heading=0.5", f"checkpoint={out}", f"hydra.run.dir={tmp_path / 'fly'}")
    assert flown.returncode == 0, flown.stderr[-2000:]
    evaluated = cli("uav_rl.evaluate", f"checkpoint={out}", "eval.episodes=2", f"hydra.run.dir={tmp_path / 'evaluate'}")
    assert evaluated.returncode == 0, evaluated.stderr[-2000:]
    refused = cli("uav_rl.distil", f"checkpoint={run_dir}", "iterations=0", f"hydra.run.dir={tmp_path / 'bad'}")
    assert refused.returncode == 2 and refused.stderr.strip().splitlines() == [
        "error: iterations=0: must be an integer >= 1"], refused.stderr
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize(("field", "value", "message"), [
    ("steps", 0, "steps=0: must be an integer >= 1"),
    ("buffer", 63, "buffer=63: must be at least num_envs=64"),
    ("teacher_share", 2.0, "teacher_share=2.0: must be in [0, 1]"),
    ("teacher_decay", -0.5, "teacher_decay=-0.5: must be in [0, 1]"),
    ("lr", 0.0, "lr=0.0: must be a finite number > 0"),
    ("refine_slack", float("nan"), "refine_slack=nan: must be a finite number of metres >= 0"),
    ("shield_margin", -1.0, "shield_margin=-1.0: must be a finite number >= 0"),
])
def test_bad_distil_settings_are_refused_by_name(field: str, value: object, message: str) -> None:
    with pytest.raises(ConfigError, match=f"^{re.escape(message)}$"):
        DistilConfig(**{field: value})  # type: ignore[arg-type]


class _NoBar:
    def update(self, n: int) -> None:
        pass
