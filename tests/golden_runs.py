"""Golden runs: every app's outputs recorded before a behaviour-preserving refactor, replayed after it.

Each case runs one CLI (``python -m uav_rl.<app> ...``) in a fresh directory and reduces what it wrote to a
comparable record: the JSON outputs without wall-clock fields, and a SHA-256 per tensor of each checkpoint it
wrote (bit for bit). ``python -m tests.golden_runs`` records every case into :data:`GOLDEN`;
tests/test_golden_replay.py replays them.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).resolve().parent / "data" / "golden_runs.json"
TINY = ["collector=single", "eval.background=false", "logger=none", "env.num_envs=8", "algo.frames_per_batch=256", "algo.minibatch_size=128", "algo.epochs=2",
        "eval.episodes=8", "eval.interval_frames=256", "progress=false", "device=cpu"]
# Keys whose values are wall-clock times or machine-dependent (never compared).
TIMED = ("wall_time_s", "phase_time_s", "plan_time_s", "collect_s", "fit_s")


@dataclass(frozen=True)
class Case:
    """One command: ``steps`` run one after another in the same directory (a resume needs two)."""

    name: str
    steps: tuple[tuple[str, ...], ...]
    slow: bool = False


def _run(module: str, *args: str) -> tuple[str, ...]:
    return (module, *args)


CASES = (
    # runtime=torch: the env's flight, as recorded (fly's default flies a shipped policy's export, the same flight to
    # float32 rounding: tests/test_export_runtime.py).
    *(Case(f"fly-{policy}", (_run("uav_rl.fly", "map=mixed", "heading=0.5", f"checkpoint={policy}", "runtime=torch"),))
      for policy in ("generalist", "generalist_charge", "generalist_shielded", "generalist_distilled")),
    Case("fly-dense-refined", (_run("uav_rl.fly", "map=dense", "heading=-0.3", "refine=true"),)),
    Case("fly-unshielded", (_run("uav_rl.fly", "map=simple", "checkpoint=generalist_shielded", "shield=false",
                                 "seed=4"),)),
    Case("evaluate-dense", (_run("uav_rl.evaluate", "env=dense", "eval.episodes=12", "eval.render=none"),)),
    Case("evaluate-random-overrides", (_run("uav_rl.evaluate", "checkpoint=generalist", "env=random",
                                            "eval.episodes=6", "seed=3", "env.max_steps=120"),)),
    Case("benchmark-paper", (_run("uav_rl.benchmark", "suite=paper", "episodes=4", "planner_episodes=1",
                                  "checkpoint=[generalist,generalist_charge]"),), slow=True),
    Case("benchmark-refined", (_run("uav_rl.benchmark", "suite=paper", "episodes=3", "planner_episodes=0",
                                    "refine=true", "shield=null"),)),
    Case("plan-simple", (_run("uav_rl.plan", "env=simple", "env.initial_heading=0.785"),)),
    Case("train-fdppo-simple", (_run("uav_rl.train", "env=simple", "algo=fdppo", "total_frames=512", *TINY),)),
    Case("train-ppo-shielded-random", (_run("uav_rl.train", "env=random", "algo=ppo", "shield=true",
                                            "shield_penalty=-1", "total_frames=512", *TINY),), slow=True),
    # Resume: 256 frames, then on to 512 from its last.pt (compared with train-fdppo-simple's actor by the test).
    Case("train-resume", (_run("uav_rl.train", "env=simple", "algo=fdppo", "total_frames=256", *TINY,
                               "hydra.run.dir=first"),
                          _run("uav_rl.train", "env=simple", "algo=fdppo", "total_frames=512", *TINY,
                               "checkpoint.resume=first", "hydra.run.dir=second"))),
    Case("distil-tiny", (_run("uav_rl.distil", "iterations=2", "steps=6", "num_envs=4", "eval_episodes=4",
                              "epochs=2", "minibatch_size=8", "progress=false"),), slow=True),
)


def tensor_hashes(path: Path) -> dict[str, Any]:
    """SHA-256 of every tensor in a checkpoint (nested dicts flattened to dotted keys), and its plain values."""
    state = torch.load(path, map_location="cpu", weights_only=True)
    out: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, torch.Tensor):
            data = value.detach().contiguous().cpu()
            out[prefix] = f"{data.dtype}{list(data.shape)}:" + hashlib.sha256(data.view(-1).view(torch.uint8)
                                                                                .numpy().tobytes()).hexdigest()[:16]
        elif isinstance(value, dict):
            for key in sorted(value, key=str):
                if str(key) not in TIMED:
                    walk(f"{prefix}.{key}" if prefix else str(key), value[key])
        elif isinstance(value, (list, tuple)) and any(isinstance(v, (torch.Tensor, dict)) for v in value):
            for i, item in enumerate(value):
                walk(f"{prefix}[{i}]", item)
        else:
            out[prefix] = value

    walk("", state)
    return out


def _clean(value: Any, run_dir: Path) -> Any:
    """JSON data without wall-clock fields; the run dir and the repository's paths as placeholders."""
    if isinstance(value, dict):
        return {k: _clean(v, run_dir) for k, v in value.items() if k not in TIMED}
    if isinstance(value, list):
        return [_clean(v, run_dir) for v in value]
    if isinstance(value, str):
        return value.replace(str(run_dir), "<run>").replace(str(ROOT), "<root>")
    return value


def run_case(case: Case, workdir: Path) -> dict[str, Any]:
    """Run ``case`` in ``workdir`` and return its record: every JSON written, every checkpoint's tensor hashes."""
    for step in case.steps:
        module, *args = step
        if not any(a.startswith("hydra.run.dir=") for a in args):
            args = [*args, "hydra.run.dir=run"]
        done = subprocess.run([sys.executable, "-m", module, *args], cwd=workdir, capture_output=True, text=True,
                              timeout=900, env=_environ())
        if done.returncode != 0:
            raise RuntimeError(f"{case.name}: {' '.join(step)} failed ({done.returncode}):\n{done.stderr[-3000:]}")
    record: dict[str, Any] = {}
    for path in sorted(workdir.rglob("*")):
        relative = str(path.relative_to(workdir))
        if ".hydra" in path.parts or not path.is_file():
            continue
        if path.suffix == ".json":
            record[relative] = _clean(json.loads(path.read_text()), workdir.resolve())
        elif path.suffix == ".pt":
            record[relative] = _clean(tensor_hashes(path), workdir.resolve())
    return json.loads(json.dumps(record))  # as recorded (tuples become lists)


def _environ() -> dict[str, str]:
    """This tree's packages first (a recording made from another checkout imports that checkout's code)."""
    path = os.pathsep.join([str(ROOT), str(ROOT / "transforms"), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, "PYTHONPATH": path.rstrip(os.pathsep)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=GOLDEN)
    parser.add_argument("--cases", nargs="*", help="names of the cases to record (default: all)")
    args = parser.parse_args()
    records = json.loads(args.out.read_text()) if args.out.is_file() else {}
    for case in CASES:
        if args.cases and case.name not in args.cases:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            records[case.name] = run_case(case, Path(tmp))
        print(f"recorded {case.name}: {len(records[case.name])} files", flush=True)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(records, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
