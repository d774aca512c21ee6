"""Value-target transforms (uav_rl.value_norm): hand-computed statistics, PopArt's preserved outputs, bounds."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch
from torch import nn

from tests.helpers import TINY, make_config
from uav_rl.config import ConfigError
from uav_rl.train import Trainer
from uav_rl.value_norm import Bounded, RunningNorm, Symlog, segment_bounds, value_bound


def test_running_norm_is_the_identity_until_its_first_update() -> None:
    norm = RunningNorm(1)
    value = torch.tensor([[3.0], [-7.0]])
    torch.testing.assert_close(norm.encode(value), value)
    torch.testing.assert_close(norm.decode(value), value)


def test_running_norm_statistics_are_those_of_every_target_so_far() -> None:
    """Two batches, {1, 2, 3} then {5, 9}: mean 4, population variance (9+4+1+1+25)/5 = 8."""
    norm = RunningNorm(1)
    norm.update(torch.tensor([[1.0], [2.0], [3.0]]))
    assert float(norm.mean) == pytest.approx(2.0)
    assert float(norm.var) == pytest.approx(2 / 3)
    norm.update(torch.tensor([[5.0], [9.0]]))
    assert float(norm.count) == 5
    assert float(norm.mean) == pytest.approx(4.0)
    assert float(norm.var) == pytest.approx(8.0)
    torch.testing.assert_close(norm.encode(torch.tensor([[4.0 + math.sqrt(8.0)]])), torch.tensor([[1.0]]))
    torch.testing.assert_close(norm.decode(norm.encode(torch.tensor([[-3.0]]))), torch.tensor([[-3.0]]))


def test_running_norm_keeps_one_statistic_per_head() -> None:
    norm = RunningNorm(2)
    norm.update(torch.tensor([[0.0, 10.0], [2.0, 30.0]]))
    torch.testing.assert_close(norm.mean, torch.tensor([1.0, 20.0]))
    torch.testing.assert_close(norm.var, torch.tensor([1.0, 100.0]))


def test_popart_rescales_the_output_layer_so_the_values_are_preserved() -> None:
    torch.manual_seed(0)
    critic = nn.Sequential(nn.Linear(3, 8), nn.Tanh(), nn.Linear(8, 2))
    norm = RunningNorm(2, output_layer=critic[-1])
    states = torch.randn(16, 3)
    norm.update(torch.randn(64, 2) * torch.tensor([50.0, 0.1]) + torch.tensor([-200.0, 3.0]))
    before = norm.decode(critic(states)).detach()
    norm.update(torch.randn(64, 2) * torch.tensor([500.0, 2.0]) + torch.tensor([1000.0, -5.0]))  # the stats move a lot
    torch.testing.assert_close(norm.decode(critic(states)).detach(), before, rtol=1e-4, atol=1e-3)


def test_returns_without_popart_leave_the_layer_alone() -> None:
    layer = nn.Linear(3, 1)
    weight = layer.weight.detach().clone()
    RunningNorm(1).update(torch.randn(10, 1) * 100)
    RunningNorm(1, output_layer=None).update(torch.randn(10, 1))
    torch.testing.assert_close(layer.weight.detach(), weight)


def test_symlog_hand_values_and_inverse() -> None:
    symlog = Symlog()
    value = torch.tensor([0.0, math.e - 1, -(math.e**2 - 1), 1e4])
    torch.testing.assert_close(symlog.encode(value), torch.tensor([0.0, 1.0, -2.0, math.log1p(1e4)]))
    torch.testing.assert_close(symlog.decode(symlog.encode(value)), value)


def test_segment_bounds() -> None:
    assert value_bound(0.99, 500) == pytest.approx(100.0)
    assert value_bound(1.0, 500) == 500 and value_bound(0.999, 300) == 300
    weights = torch.tensor([1.0, 2.0, 4.0])
    torch.testing.assert_close(segment_bounds(0.9, 500, weights, per_segment=True), torch.full((3,), 10.0))
    torch.testing.assert_close(segment_bounds(0.9, 500, weights, per_segment=False), torch.tensor([70.0]))
    with pytest.raises(ValueError, match="bounds must be > 0"):
        Bounded(torch.tensor([1.0, 0.0]))


def encoded_batch(cfg, run_dir: Path):
    """A trainer of ``cfg``, one collected batch with its advantages and encoded targets, and the raw targets."""
    trainer = Trainer(cfg, run_dir)
    batch = next(iter(trainer.parts.collector))
    trainer.parts.collector.shutdown()
    with torch.no_grad():
        raw = trainer.parts.advantage(batch.clone())["value_target"]  # the targets before the transform
    trainer.prepare(batch)
    return trainer, batch, raw


@pytest.mark.parametrize("heads", ["shared", "per_segment"])
def test_normalized_segments_keep_every_target_in_range(tmp_path: Path, heads: str) -> None:
    """On a real batch with rewards of ~1000 per goal step, every head's encoded target lies in [-1, 1]."""
    cfg = make_config(*TINY, "algo=fdppo", f"algo.fd.critic_heads={heads}", "algo.fd.normalize_segments=true",
                      "env.reward.scale=30")
    trainer, batch, raw = encoded_batch(cfg, tmp_path)
    width = cfg.algo.fd.num_segments if heads == "per_segment" else 1
    assert batch["value_target"].shape[-1] == width
    assert float(batch["next", "reward"].abs().max()) > 60  # beyond the 63 capacity: saturated segments
    assert float(batch["value_target"].abs().max()) <= 1.0
    torch.testing.assert_close(trainer.parts.value_transform.decode(batch["value_target"]), raw)


def test_bounded_critics_start_from_the_values_of_an_untransformed_one(tmp_path: Path) -> None:
    """The segment bounds rescale the output layer: decode(critic(s)) at init equals a plain critic's output."""
    torch.manual_seed(0)
    plain = Trainer(make_config(*TINY, "algo=fdppo", "algo.fd.critic_heads=per_segment"), tmp_path / "plain")
    torch.manual_seed(0)
    bounded = Trainer(make_config(*TINY, "algo=fdppo", "algo.fd.critic_heads=per_segment",
                                  "algo.fd.normalize_segments=true"), tmp_path / "bounded")
    for trainer in (plain, bounded):
        trainer.parts.collector.shutdown()
    states = torch.randn(32, plain.parts.env.base_env.observation_size)
    expected = plain.parts.critic.module(states)
    got = bounded.parts.value_transform.decode(bounded.parts.critic.module(states))
    torch.testing.assert_close(got, expected)
    assert float(bounded.parts.critic.module(states).abs().max()) < 0.1  # what the critic regresses starts small


@pytest.mark.parametrize("mode", ["returns", "popart", "symlog"])
def test_the_trainer_trains_the_critic_on_encoded_targets(tmp_path: Path, mode: str) -> None:
    cfg = make_config(*TINY, "algo=ppo", f"algo.value_norm={mode}", "env.reward.scale=100")
    trainer, batch, raw = encoded_batch(cfg, tmp_path)
    encoded = batch["value_target"]
    torch.testing.assert_close(encoded, trainer.parts.value_transform.encode(raw))
    if mode != "symlog":  # standardised with statistics that include this batch
        assert float(trainer.parts.value_transform.count) == raw.numel()
        assert abs(float(encoded.mean())) < 1e-3 and float(encoded.std()) == pytest.approx(1.0, rel=1e-2)
    losses = trainer.update(batch)
    assert math.isfinite(losses["train/loss_critic"])


def test_normalized_segments_and_value_norm_do_not_combine() -> None:
    with pytest.raises(ConfigError, match=r"^algo.fd.normalize_segments=True: must be false with algo.value_norm"):
        make_config("algo=fdppo", "algo.fd.normalize_segments=true", "algo.value_norm=symlog")
    with pytest.raises(ConfigError, match=r"^algo.value_norm='bogus'"):
        make_config("algo.value_norm=bogus")
