"""Does ``torch.compile`` pay for the PPO update on CPU? Eager vs compiled, one minibatch step at a time.

    python -m bench.perf.compile_update [--steps 200] [--repeats 3]

One default batch (mixed, fdppo) is collected, then the same Adam step of ClipPPOLoss on a 256-frame
minibatch is timed (a) eager, (b) with the actor and critic MLPs compiled, and (c) with the whole loss module
compiled, as ``algo.compile=true`` does (reported as failed when dynamo cannot trace it). Alternating repeats,
best of each; writes docs/PERFORMANCE.md (section compile-update).
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import time
from pathlib import Path

import torch

from bench.common import ONE_PROCESS, bench_config, write_section
from uav_rl.build import build_loss, build_optimizer, build_value_estimator
from uav_rl.train import Trainer


def compiled_mlps(module: torch.nn.Module) -> torch.nn.Module:
    """A copy of ``module`` whose torchrl MLPs are wrapped in torch.compile."""
    module = copy.deepcopy(module)
    for name, sub in list(module.named_modules()):
        if type(sub).__name__ == "MLP":
            parent_name, _, child = name.rpartition(".")
            setattr(module.get_submodule(parent_name) if parent_name else module, child, torch.compile(sub))
    return module


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    trainer = Trainer(bench_config(*ONE_PROCESS), Path(tempfile.mkdtemp()))
    parts = trainer.parts
    batch = parts.collector.next_batch()
    trainer.prepare(batch)
    minibatch = batch.select(*parts.update_keys).reshape(-1)[:trainer.cfg.algo.minibatch_size]
    algo = trainer.cfg.algo

    def variant(actor, critic):
        # The trainer's own builders: the same loss (normalize_advantage included) and Adam as in training.
        loss = build_loss(algo, actor, critic, build_value_estimator(algo, critic))
        return loss, build_optimizer(algo, actor, critic)

    variants = {"eager": variant(copy.deepcopy(parts.actor), copy.deepcopy(parts.critic)),
                "compiled MLPs": variant(compiled_mlps(parts.actor), compiled_mlps(parts.critic))}
    whole = variant(copy.deepcopy(parts.actor), copy.deepcopy(parts.critic))
    variants["compiled loss module"] = (torch.compile(whole[0]), whole[1])

    def step(loss_module, optimizer) -> None:
        out = loss_module(minibatch)
        loss = out["loss_objective"] + out["loss_critic"] + out.get("loss_entropy", 0.0)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    warmup, failed = {}, {}
    for name, (loss_module, optimizer) in variants.items():
        start = time.perf_counter()
        try:
            for _ in range(3):
                step(loss_module, optimizer)
        except Exception as error:  # dynamo cannot trace it: report, do not time
            failed[name] = f"{type(error).__name__}: {str(error).strip().splitlines()[0][:160]}"
        warmup[name] = time.perf_counter() - start
    best = {name: float("inf") for name in variants if name not in failed}
    for _ in range(args.repeats):
        for name in best:
            start = time.perf_counter()
            for _ in range(args.steps):
                step(*variants[name])
            best[name] = min(best[name], (time.perf_counter() - start) / args.steps * 1e3)
    lines = ["| update step (ClipPPOLoss + backward + Adam, minibatch 256) | ms per step (best of repeats) | "
             "first 3 steps s (compilation) |", "|---|---|---|"]
    for name in variants:
        cell = f"failed: {failed[name]}" if name in failed else f"{best[name]:.2f}"
        lines.append(f"| {name} | {cell} | {warmup[name]:.1f} |")
    body = "### torch.compile of the update (defaults: fdppo, 64x64 tanh MLPs, CPU)\n\n" + "\n".join(lines)
    print(body)
    if not args.no_write:
        write_section("compile-update", body)


if __name__ == "__main__":
    main()
