"""What one ``python -m uav_rl.fly`` costs end to end, start-up included, through the exported runtime (as typed)
and through the env (``runtime=torch``), and the floor of imports under them: CPU seconds (user + system) of a fresh
process.

    python -m bench.perf.fly_cost [--map 14_dense] [--runs 5] [--baseline DIR] [--no-write]

Every row runs in a fresh interpreter; the rounds are interleaved (each row once per round), so the shared
machine's load falls on every row alike; a row's CPU is its child's (``resource.getrusage(RUSAGE_CHILDREN)``),
best and median of ``--runs``. The import rows are the floor a flight through torch cannot go below: the
interpreter, torch, tensordict (whose ``tensordict.utils`` calls ``torch.compiler.allow_in_graph`` at import, which
imports ``torch._dynamo``), TorchRL's env and module packages (the env is an ``EnvBase``, the actor a
``ProbabilisticActor``; ``torchrl.data`` imports Ray where it is installed) and Hydra and matplotlib's Agg canvas
(fly composes its config and draws path.png). ``--baseline DIR``: a source tree of another revision (``git archive
REV | tar -x -C DIR``), whose ``import uav_rl.fly`` and fly rows run in the same rounds. Writes docs/PERFORMANCE.md
section fly-cost.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from bench.common import ROOT, publish
from uav_rl.benchmark import SUITES_DIR

FLOOR = [
    ("the interpreter", "pass"),
    ("torch", "import torch"),
    ("torch, torch._dynamo", "import torch, torch._dynamo"),
    ("torch, ray", "import torch, ray"),
    ("tensordict (torch, torch._dynamo)", "import tensordict"),
    ("+ torchrl.envs, torchrl.modules", "import tensordict, torchrl.envs, torchrl.modules"),
    ("+ hydra, matplotlib (Agg)", "import tensordict, torchrl.envs, torchrl.modules, hydra, matplotlib.figure, "
                                  "matplotlib.backends.backend_agg"),
]
"""The import floor, row by row: (what, the code ``python -c`` runs)."""
TORCH_FREE = ("numpy, scikit-fmm, onnxruntime, yaml, hydra, matplotlib (Agg): no torch",
              "import numpy, skfmm, onnxruntime, yaml, hydra, matplotlib.figure, matplotlib.backends.backend_agg")
"""For scale: what a flight through the exported files (``uav_rl.export``: policy.onnx, the numpy observation) with
the same config and figure would import."""


@dataclass
class Row:
    """One measured command: what it is, its arguments after the interpreter, the source tree it imports."""

    what: str
    args: list[str]
    tree: Path | None = None
    cpu: list[float] = field(default_factory=list)
    wall: list[float] = field(default_factory=list)

    def run(self, run_dir: Path) -> None:
        """Run it once in a fresh process; record its CPU (user + system) and wall seconds."""
        env = dict(os.environ)
        if self.tree is not None:  # its uav_rl and torchrl_fd before any installed copy
            env["PYTHONPATH"] = os.pathsep.join([str(self.tree), str(self.tree / "transforms")])
        args = [a.replace("{run_dir}", str(run_dir)) for a in self.args]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run([sys.executable, *args], check=True, env=env, cwd=self.tree or ROOT,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self.wall.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        self.cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)


def app_rows(tree: Path, map_file: str, label: str, *, runtimes: bool = True) -> list[Row]:
    """``import uav_rl.api``, ``import uav_rl.fly`` and the flight end to end (as a user types it: ``runtime=auto``,
    the exported runtime for the shipped default; and ``runtime=torch``, the env), importing ``tree``'s uav_rl;
    ``runtimes=False``: a tree from before ``fly`` had a runtime (its one flight)."""
    fly = ["-m", "uav_rl.fly", f"map={map_file}", "heading=1.0", "hydra.run.dir={run_dir}"]
    rows = [Row(f"`import uav_rl.api`{label}", ["-c", "import uav_rl.api"], tree),
            Row(f"`import uav_rl.fly`{label}", ["-c", "import uav_rl.fly"], tree),
            Row(f"**`python -m uav_rl.fly map=... heading=1.0`**{label}", fly, tree)]
    if runtimes:
        rows.append(Row(f"`python -m uav_rl.fly map=... heading=1.0 runtime=torch`{label}", [*fly, "runtime=torch"],
                        tree))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="14_dense", help="a map of the held-out suite")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--baseline", type=Path, help="a source tree of another revision, measured beside this one")
    parser.add_argument("--baseline-runtimes", action="store_true",
                        help="the baseline's fly has runtime= (else it is measured as one flight)")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    map_file = f"uav_rl/benchmarks/heldout/{args.map}.yaml"  # relative: each tree flies its own copy
    if not (SUITES_DIR / "heldout" / f"{args.map}.yaml").is_file():
        raise SystemExit(f"--map {args.map!r}: no such map in {SUITES_DIR / 'heldout'}")
    floor = [Row(what, ["-c", code], ROOT) for what, code in FLOOR]
    _, imports, fly, torch_fly = ours = app_rows(ROOT, map_file, "")
    rows = [*floor, *ours, Row(TORCH_FREE[0], ["-c", TORCH_FREE[1]], ROOT)]
    if args.baseline is not None:
        baseline = args.baseline.resolve()
        rows += app_rows(baseline, map_file, f", baseline `{baseline.name}`", runtimes=args.baseline_runtimes)
    with tempfile.TemporaryDirectory() as scratch:
        for round_ in range(args.runs):
            for row in rows:
                row.run(Path(scratch) / "fly")
            print(f"round {round_ + 1}/{args.runs}: " + ", ".join(f"{r.cpu[-1]:.2f}" for r in rows), flush=True)
    lines = [f"### `python -m uav_rl.fly` end to end, and the imports under it (held-out {args.map}, heading 1 rad; "
             f"CPU s = user + system of a fresh process, {args.runs} interleaved rounds)", "",
             "| what | best CPU s | median CPU s | median wall s |", "|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row.what} | {min(row.cpu):.2f} | {statistics.median(row.cpu):.2f} | "
                     f"{statistics.median(row.wall):.2f} |")
    lines += ["", f"`fly` as typed flies the shipped default through its exported files (no torch imported): "
                  f"{min(fly.cpu):.2f} s of CPU at best, {min(fly.cpu) / min(torch_fly.cpu):.2f}x the "
                  f"{min(torch_fly.cpu):.2f} s of the same flight through the env (`runtime=torch`); the flight after "
                  f"start-up (composing the config, reading the policy and the map, marching its field, flying inside "
                  f"the shield, path.json, path.png) costs {min(fly.cpu) - min(imports.cpu):.2f} s of it (best fly less "
                  f"best `import uav_rl.fly`)."]
    publish("fly-cost", lines, write=not args.no_write)


if __name__ == "__main__":
    main()
