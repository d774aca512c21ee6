"""Env steps/s of this tree against an older revision, interleaved in one invocation (before/after a change).

    python bench/revision_throughput.py [--base 4fd1064] [--rounds 3] [--compile] [--no-write]

Checks the base revision out into a git worktree (``/tmp/uav-rl-rev-<sha>``), then alternates base and this
tree, ``--rounds`` times, each a fresh process timing ``env.rollout(200)`` at N = 1024 (best of 3 per round)
for every map and observation; the best of all rounds is kept per side, so machine drift hits both alike.
Writes docs/PERFORMANCE.md (section revision-throughput, or revision-throughput-compiled).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import write_section

ROOT = Path(__file__).resolve().parents[1]


def measure(maps: list[str], observations: list[str], num_envs: int, compiled: bool) -> None:
    """In the child process: one JSON line per (observation, map)."""
    import torch

    from uav_rl.env import UAVEnv

    torch.set_num_threads(1)
    for observation in observations:
        for name in maps:
            extra = {"compile": {"warmup": 4}} if compiled else {}
            env = UAVEnv(name, num_envs, seed=0, observation=observation, **extra)
            env.rollout(30, break_when_any_done=False)
            best = 0.0
            for _ in range(3):
                start = time.perf_counter()
                env.rollout(200, break_when_any_done=False)
                best = max(best, num_envs * 200 / (time.perf_counter() - start))
            print(json.dumps({"observation": observation, "map": name, "steps_per_s": best}), flush=True)


def run_side(tree: Path, args: argparse.Namespace) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": f"{tree}{os.pathsep}{tree / 'transforms'}"}
    command = [sys.executable, str(Path(__file__).resolve()), "--child", "--maps", *args.maps, "--observations",
               *args.observations, "--num-envs", str(args.num_envs), *(["--compile"] if args.compile else [])]
    out = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True, check=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="4fd1064", help="the revision to compare with (before the world redesign)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--maps", nargs="+", default=["mixed", "dense", "random"])
    parser.add_argument("--observations", nargs="+", default=["paper", "sensor"])
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--compile", action="store_true", help="TorchRL's compile={'warmup': 4} (fixed maps only)")
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/ untouched")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        measure(args.maps, args.observations, args.num_envs, args.compile)
        return
    sha = subprocess.run(["git", "rev-parse", "--short", args.base], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.strip()
    base = Path(f"/tmp/uav-rl-rev-{sha}")
    if not base.exists():
        subprocess.run(["git", "worktree", "add", "--detach", str(base), sha], cwd=ROOT, check=True)
    best: dict[tuple[str, str, str], float] = {}
    for round_index in range(args.rounds):
        for side, tree in (("base", base), ("this tree", ROOT)):
            for row in run_side(tree, args):
                key = (row["observation"], row["map"], side)
                best[key] = max(best.get(key, 0.0), row["steps_per_s"])
        print(f"round {round_index + 1}/{args.rounds} done", flush=True)
    lines = [f"| observation | map | {sha} | this tree | ratio |", "|---|---|---|---|---|"]
    for observation in args.observations:
        for name in args.maps:
            old, new = best[(observation, name, "base")], best[(observation, name, "this tree")]
            lines.append(f"| {observation} | {name} | {old:,.0f} | {new:,.0f} | {new / old:.2f} |")
    mode = "compiled" if args.compile else "eager"
    body = (f"### Env steps/s against revision {sha}, {mode}, N = {args.num_envs} (`env.rollout(200)`, best of "
            f"{args.rounds} interleaved rounds of best-of-3)\n\n" + "\n".join(lines))
    print(body)
    if not args.no_write:
        write_section("revision-throughput" + ("-compiled" if args.compile else ""), body)


if __name__ == "__main__":
    main()
