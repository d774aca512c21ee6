"""Env steps/s of this tree against an older revision, interleaved in one invocation (before/after a change).

    python -m bench.perf.revision_throughput [--base 4fd1064] [--rounds 3] [--compile] [--no-write]

Checks the base revision out into a git worktree (``/tmp/uav-rl-rev-<sha>``), then alternates base and this
tree, ``--rounds`` times, each a fresh process (``bench.perf.rollout_rates``) timing ``env.rollout(200)`` at
N = 1024 (best of 3 per round) for every map and observation; the best of all rounds is kept per side, so machine drift hits both alike.
Writes docs/PERFORMANCE.md (section revision-throughput, or revision-throughput-compiled).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from bench.common import ROOT, write_section

# Run by its file path, not with -m: the measured tree's uav_rl comes first on PYTHONPATH, and no other copy of
# the repository (this one's uav_rl) may come before it on the import path.
CHILD = Path(__file__).resolve().with_name("rollout_rates.py")


def run_side(tree: Path, args: argparse.Namespace) -> list[dict]:
    """One fresh process timing ``tree``'s env (``bench.perf.rollout_rates``); its JSON rows."""
    env = {**os.environ, "PYTHONPATH": f"{tree}{os.pathsep}{tree / 'transforms'}"}
    command = [sys.executable, str(CHILD), "--maps", *args.maps, "--observations",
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
    args = parser.parse_args()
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
