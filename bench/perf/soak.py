"""Soak: millions of env steps with random actions on ``random`` maps; no NaN, no growth of memory.

    python -m bench.perf.soak [--steps 10000000] [--num-envs 1024] [--observation sensor] [--seed 0]

Steps through ``step_and_maybe_reset`` (the collector's path, partial resets and a fresh random layout per
episode included), checks every observation and reward for NaN/Inf, and samples the process's resident
memory; writes the table to docs/PERFORMANCE.md (section soak) and docs/figures/soak_memory.png.
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import torch
from tqdm import tqdm

from bench.common import DOCS, write_section
from uav_rl.env import UAVEnv


def resident_mib() -> float:
    """Current resident set size (Linux /proc), else the peak from getrusage."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
        return pages * resource.getpagesize() / 2**20
    except (OSError, IndexError, ValueError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**10


def soak(steps: int, num_envs: int, observation: str, seed: int, samples: int = 10) -> tuple[list[dict], int]:
    torch.set_num_threads(1)
    env = UAVEnv("random", num_envs, seed=seed, observation=observation)
    generator = torch.Generator().manual_seed(seed)
    td = env.reset()
    iterations = -(-steps // num_envs)
    every = max(iterations // samples, 1)
    rows, bad, episodes, outcomes = [], 0, 0, torch.zeros(4, dtype=torch.long)
    start = time.perf_counter()
    rows.append({"steps": 0, "rss_mib": resident_mib(), "episodes": 0, "seconds": 0.0})
    for i in tqdm(range(1, iterations + 1), desc="soak", unit="batch", mininterval=5):
        action = torch.rand(num_envs, 1, generator=generator) * 2 - 1
        out, td = env.step_and_maybe_reset(td.set("action", action))
        nxt = out["next"]
        bad += int((~torch.isfinite(nxt["observation"])).any(-1).sum() + (~torch.isfinite(nxt["reward"])).sum())
        done = nxt["done"].squeeze(-1)
        episodes += int(done.sum())
        outcomes += torch.stack([nxt[k].squeeze(-1)[done].sum() for k in ("success", "collision", "out_of_bounds",
                                                                           "truncated")])
        if i % every == 0 or i == iterations:
            rows.append({"steps": i * num_envs, "rss_mib": resident_mib(), "episodes": episodes,
                         "seconds": time.perf_counter() - start})
    return rows, bad, outcomes.tolist()


def plot(rows: list[dict], path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6, 3.2))
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    ax.plot([r["steps"] / 1e6 for r in rows], [r["rss_mib"] for r in rows], marker="o")
    ax.set(xlabel="env steps (millions)", ylabel="resident memory (MiB)", title="soak on random maps")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000_000)
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--observation", default="sensor", choices=["sensor", "paper"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    rows, bad, (success, collision, out, timeout) = soak(args.steps, args.num_envs, args.observation, args.seed)
    first = rows[1]  # after the first sample: imports, the first layout pools and allocator caches are warm
    lines = ["| env steps | resident MiB | episodes finished | seconds |", "|---|---|---|---|"]
    lines += [f"| {r['steps']:,} | {r['rss_mib']:.0f} | {r['episodes']:,} | {r['seconds']:.0f} |" for r in rows]
    total = rows[-1]
    body = (f"### Soak: {total['steps']:,} random-action steps on `random` maps (N = {args.num_envs}, "
            f"{args.observation} observation)\n\n" + "\n".join(lines) + "\n\n"
            f"Non-finite observations or rewards: **{bad}**. Episodes: {total['episodes']:,} (success {success:,}, "
            f"collision {collision:,}, out of bounds {out:,}, timeout {timeout:,}), each on a fresh random layout. "
            f"Resident memory {first['rss_mib']:.0f} MiB after {first['steps']:,} steps and "
            f"{total['rss_mib']:.0f} MiB at the end ({total['rss_mib'] - first['rss_mib']:+.0f} MiB); "
            f"{total['steps'] / total['seconds']:,.0f} steps/s overall.\n\n"
            "![soak memory](figures/soak_memory.png)")
    print(body)
    if not args.no_write:
        plot(rows, DOCS / "figures" / "soak_memory.png")
        write_section("soak", body)


if __name__ == "__main__":
    main()
