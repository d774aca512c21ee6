"""What several test files share: the repository's paths, a tiny training budget, config and CLI helpers.

A plain module, not a test file: pytest collects nothing here, and test files import from it rather than
from each other.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from uav_rl.cli import to_dataclass
from uav_rl.config import TrainConfig, register_configs

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
# A training run small enough for a test: 512 frames in two batches, one evaluation of 8 episodes, on the CPU, in
# one process (today's loop, whatever the machine: collector=auto and eval.background=null would use its cores).
TINY = [
    "collector=single",
    "eval.background=false",
    "logger=none",
    "env.num_envs=8",
    "algo.frames_per_batch=256",
    "algo.minibatch_size=128",
    "algo.epochs=2",
    "eval.episodes=8",
    "eval.interval_frames=256",
    "total_frames=512",
    "progress=false",
    "device=cpu",
]
# TINY for a Hydra multirun: run dirs named by job number (a dozen overrides would make Hydra's
# override_dirname longer than a file name).
TINY_SWEEP = [o for o in TINY if not o.startswith(("logger=", "progress="))] + [
    "logger.interval_frames=1", "hydra.sweep.subdir=${hydra.job.num}"]


def make_config(*overrides: str) -> TrainConfig:
    """The training config ``conf/config.yaml`` composes to with ``overrides``, as the app's dataclass."""
    register_configs()  # the schemas the YAML files start from (the apps store them at import)
    with initialize_config_dir(config_dir=str(CONF), version_base=None):
        cfg = compose("config", overrides=list(overrides))
    return to_dataclass(cfg, TrainConfig)


def cli(module: str, *args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    """Run ``python -m module args...`` in a subprocess; its exit code and captured output."""
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


TIMED = ("collect_s", "fit_s", "wall_time_s", "phase_time_s")
"""Wall-clock entries of distil.json and summaries: never compared between runs."""


def untimed(value: object) -> object:
    """``value`` without its wall-clock entries (at any depth)."""
    if isinstance(value, dict):
        return {k: untimed(v) for k, v in value.items() if k not in TIMED}
    if isinstance(value, list):
        return [untimed(v) for v in value]
    return value


class Constant(TensorDictModuleBase):
    """A policy that always asks for the same yaw rate."""

    def __init__(self, rate: float) -> None:
        super().__init__()
        self.in_keys, self.out_keys, self.rate = ["observation"], ["action"], rate

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        return td.set("action", torch.full((td.batch_size[0], 1), self.rate))
