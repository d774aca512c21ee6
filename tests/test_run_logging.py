"""The logger never costs a run: wandb offline works, and a failing wandb falls back to csv with a warning."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
import wandb
from tensordict import TensorDict
from torchrl.record.loggers.wandb import WandbLogger

from tests.helpers import TINY, make_config
from uav_rl.checkpoint import load_checkpoint
from uav_rl.run_logging import explained_variance
from uav_rl.train import train

WANDB = [*[o for o in TINY if not o.startswith("logger")], "logger=wandb"]


def outputs_complete(run_dir: Path) -> None:
    """Summary, evaluations, checkpoint and figures are all there whatever the logger did."""
    for name in ("summary.json", "evaluations.json", "learning_curve.png", "trajectories.png"):
        assert (run_dir / name).is_file(), name
    assert load_checkpoint(run_dir / "checkpoints" / "last.pt")["frames"] == 512


def csv_scalars(run_dir: Path) -> list[str]:
    return sorted(p.name for p in (run_dir / "logs").rglob("*.csv"))


def test_wandb_offline_writes_its_run_without_network(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    train(make_config(*WANDB), tmp_path)
    outputs_complete(tmp_path)
    assert list((tmp_path / "wandb").glob("offline-run-*")), "wandb's offline run dir"
    assert "warning:" not in capsys.readouterr().err


def test_unwritable_wandb_dir_falls_back_to_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "wandb").write_text("a file where wandb wants its directory")
    summary = train(make_config(*WANDB), tmp_path)
    err = capsys.readouterr().err
    assert "warning: wandb could not start (" in err and "logging to csv" in err
    outputs_complete(tmp_path)
    assert summary["frames"] == 512 and "success_rate.csv" in csv_scalars(tmp_path)


def test_wandb_that_cannot_reach_its_server_falls_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    def no_network(*args, **kwargs):
        raise wandb.errors.CommError("Network error (ConnectionError), entering retry loop")

    monkeypatch.setattr(wandb, "init", no_network)
    train(make_config(*WANDB, "logger.mode=online"), tmp_path)
    assert "warning: wandb could not start (CommError: Network error" in capsys.readouterr().err
    outputs_complete(tmp_path)


def test_wandb_failing_mid_run_switches_to_csv_and_keeps_the_metrics(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    def disk_full(self, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(WandbLogger, "log_scalar", disk_full)
    train(make_config(*WANDB, "eval.interval_frames=512"), tmp_path)  # the first batch (256) has no evaluation
    assert capsys.readouterr().err.count("warning: wandb failed while logging (OSError") == 1
    outputs_complete(tmp_path)
    assert "success_rate.csv" in csv_scalars(tmp_path)
    total = next((tmp_path / "logs").rglob("total.csv")).read_text().split()
    assert [row.split(",")[0] for row in total] == ["256", "512"]  # the batch that failed is logged to csv too


def test_a_failing_csv_logger_is_not_hidden(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from torchrl.record.loggers.csv import CSVLogger

    def broken(self, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(CSVLogger, "log_scalar", broken)
    with pytest.raises(OSError, match="No space left"):
        train(make_config(*[o for o in TINY if not o.startswith("logger")], "logger=csv"), tmp_path)


def test_explained_variance_is_one_for_exact_values_and_zero_for_the_mean() -> None:
    target = torch.randn(8, 16, 1)
    exact = TensorDict({"value_target": target, "state_value": target.clone()}, batch_size=[8, 16])
    mean = TensorDict({"value_target": target, "state_value": target.mean().expand_as(target)}, batch_size=[8, 16])
    assert float(explained_variance(exact)) == pytest.approx(1.0)
    assert float(explained_variance(mean)) == pytest.approx(0.0, abs=1e-6)
    # A per-segment critic: the mean over its heads (one exact, one at the mean).
    heads = TensorDict({"value_target": target.expand(8, 16, 2),
                        "state_value": torch.cat([target, target.mean().expand_as(target)], -1)}, batch_size=[8, 16])
    assert float(explained_variance(heads)) == pytest.approx(0.5)
