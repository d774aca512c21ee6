"""Host syncs per env step and per update step on CUDA (``torch.cuda.set_sync_debug_mode``), counted, not assumed.

    python -m bench.perf.gpu_sync [--num-envs 4096] [--steps 20] [--no-write]

A host sync (a ``.item()``, a ``bool(tensor)``, a device-to-host copy) stalls the GPU's queue until the work before
it is done; a step without any keeps the GPU fed. Counted for ``env.step`` (our step), TorchRL's
``step_and_maybe_reset`` (what the collector calls: it checks for done envs), a whole collector batch, and one
update. Writes docs/PERFORMANCE.md (section gpu-host-syncs). Needs CUDA.
"""

from __future__ import annotations

import argparse
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import torch

from bench.common import ONE_PROCESS, bench_config, write_section
from uav_rl.env import UAVEnv
from uav_rl.train import Trainer


def syncs(work: Callable[[], object], repeats: int) -> float:
    """Host syncs per call of ``work`` (after one warm-up call), from the sync debug mode's warnings."""
    work()
    torch.cuda.synchronize()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        torch.cuda.set_sync_debug_mode("warn")
        try:
            for _ in range(repeats):
                work()
        finally:
            torch.cuda.set_sync_debug_mode("default")
    return sum("synchroniz" in str(w.message) for w in caught) / repeats


def env_rows(map_name: str, num_envs: int, steps: int) -> list[tuple[str, float]]:
    """Syncs per ``env.step`` and per ``env.step_and_maybe_reset`` (straight ahead: episodes end at the bounds)."""
    env = UAVEnv(map_name, num_envs, seed=0, device="cuda", observation="sensor")
    first = env.reset()
    first["action"] = torch.zeros(num_envs, 1, device="cuda")
    carried = [first]

    def step_and_reset() -> None:
        _, carried[0] = env.step_and_maybe_reset(carried[0])
        carried[0]["action"] = torch.zeros(num_envs, 1, device="cuda")

    return [(f"`env.step` ({map_name}, N = {num_envs})", syncs(lambda: env.step(first.clone()), steps)),
            (f"`env.step_and_maybe_reset` ({map_name})", syncs(step_and_reset, steps))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    if not torch.cuda.is_available():
        raise SystemExit("error: bench.perf.gpu_sync needs CUDA (torch.cuda.is_available() is False)")
    rows = [row for map_name in ("mixed", "random") for row in env_rows(map_name, args.num_envs, args.steps)]
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(bench_config("device=cuda", "algo=ppo", *ONE_PROCESS), Path(tmp))
        collector = trainer.parts.collector
        batch = collector.next_batch()
        rows.append((f"one collector batch ({trainer.cfg.algo.frames_per_batch} frames)",
                     syncs(collector.next_batch, 3)))
        trainer.prepare(batch)
        rows.append((f"one update ({trainer.cfg.algo.epochs} epochs of minibatch {trainer.cfg.algo.minibatch_size})",
                     syncs(lambda: trainer.update(batch), 2)))
        collector.shutdown()
    lines = ["| what | host syncs per call |", "|---|---|"] + [f"| {name} | {n:g} |" for name, n in rows]
    body = (f"### Host syncs on {torch.cuda.get_device_name()} (`torch.cuda.set_sync_debug_mode`)\n\n"
            + "\n".join(lines))
    print(body)
    if not args.no_write:
        write_section("gpu-host-syncs", body)


if __name__ == "__main__":
    main()
