"""``python -m uav_rl.export [checkpoint=NAME|RUN|FILE] [format=onnx|pt2] out=DIR``: a policy as deployable files.

Writes ``DIR/policy.onnx`` (or ``policy.pt2``), ``DIR/policy.json`` and the numpy modules ``world.py``, ``field.py``,
``observation.py``, ``transition.py`` and ``flight.py`` (see :mod:`uav_rl.export`) and prints one line naming them. Refused input (an unknown policy, ``format=tflite``, a policy
whose observation cannot be exported) is one line, exit 2.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig

from uav_rl import checkpoint as ckpt
from uav_rl.cli import command, exit_on_failure, run_app
from uav_rl.config import CONF_DIR, ExportConfig, register_configs
from uav_rl.export.writer import deterministic_policy, export

register_configs()


def run_export(cfg: ExportConfig, run_dir: Path, record: ckpt.PolicyCheckpoint) -> dict[str, Any]:
    """Export the record into ``cfg.out``; the files written."""
    torch.set_num_threads(cfg.num_threads)
    out = Path(cfg.out).expanduser()
    written = export(record, out, fmt=cfg.format)
    print(f"exported {record.name} ({cfg.format}) -> {out} ({', '.join(path.name for path in written)})")
    return {"files": [str(path) for path in written]}


def check_export(cfg: ExportConfig) -> ckpt.PolicyCheckpoint:
    """The checkpoint, read once; a policy whose observation cannot be exported is refused here."""
    record = ckpt.load_policy(cfg.checkpoint)
    deterministic_policy(record)
    return record


@command
@hydra.main(version_base=None, config_path=CONF_DIR, config_name="export")
def main(cfg: DictConfig) -> None:
    code, _ = run_app(cfg, ExportConfig, run_export, check=check_export)
    exit_on_failure(code)


if __name__ == "__main__":
    main()
