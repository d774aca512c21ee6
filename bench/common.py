"""Shared helpers for the benchmarks: machine description and the docs/PERFORMANCE.md sections."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import torch

DOCS = Path(__file__).resolve().parents[1] / "docs"


def machine() -> str:
    """CPU model, core count, memory, torch version and thread count, in one line."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory = ""
    try:
        kb = int(re.search(r"MemTotal:\s+(\d+)", Path("/proc/meminfo").read_text()).group(1))  # type: ignore[union-attr]
        memory = f", {kb / 2**20:.0f} GiB"
    except (OSError, AttributeError):
        pass
    gpu = f", GPU {torch.cuda.get_device_name()}" if torch.cuda.is_available() else ""
    return (f"{cpu}, {os.cpu_count()} cores{memory}{gpu}; Python {platform.python_version()}, "
            f"torch {torch.__version__}, {torch.get_num_threads()} torch thread(s)")


def command() -> str:
    return " ".join(["python", *[a if " " not in a else repr(a) for a in sys.argv]])


def git_revision() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True, cwd=DOCS.parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def write_section(name: str, body: str, *, path: Path = DOCS / "PERFORMANCE.md") -> None:
    """Replace (or append) the section between ``<!-- name:start -->`` and ``<!-- name:end -->``."""
    header = (f"<!-- {name}:start -->\n_Command:_ `{command()}`  \n_Date:_ {_dt.date.today().isoformat()}, "
              f"revision {git_revision()}  \n_Machine:_ {machine()}\n\n")
    block = f"{header}{body.rstrip()}\n<!-- {name}:end -->"
    text = path.read_text() if path.exists() else "# Performance\n\nEvery figure here was written by a script in `bench/`.\n"
    pattern = re.compile(rf"<!-- {re.escape(name)}:start -->.*?<!-- {re.escape(name)}:end -->", re.S)
    text = pattern.sub(lambda _: block, text) if pattern.search(text) else text.rstrip() + "\n\n" + block + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def bench_config(*overrides: str):
    """The training config a benchmark runs: the defaults plus ``overrides``, no logger, no bar, CPU."""
    from hydra import compose, initialize_config_dir

    from uav_rl.cli import to_dataclass
    from uav_rl.config import CONF_DIR, TrainConfig, register_configs

    register_configs()  # the YAML files start from the schemas in Hydra's ConfigStore
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("config", overrides=["logger=none", "progress=false", "device=cpu", *overrides])
    return to_dataclass(cfg, TrainConfig)
