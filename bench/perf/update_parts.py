"""Where a minibatch step of the trainer's update goes, part by part, eager and with ``algo.compile=true``.

    python -m bench.perf.update_parts [--steps 400] [--no-write]

Times each part of ``Trainer.update``'s minibatch step (the same code, split by ``time.perf_counter`` marks): the
minibatch's indexing, the loss's forward, the sum of its terms, ``zero_grad``, the backward, gradient clipping, the
Adam step and the step's scalars. Then the clip + Adam pair three ways: as the trainer runs it (fused Adam, eager),
with Adam's for-each kernels instead, and both under torch.compile (the optimiser step compiled, as PyTorch's
"compiling the optimizer" recipe does). One torch thread, PPO on ``mixed``, minibatch 256; means over ``--steps``
steps after a warm-up. Writes docs/PERFORMANCE.md (section update-parts).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import torch

from bench.common import ONE_PROCESS, bench_config, write_section
from uav_rl.train import LOSS_KEYS, Trainer

PARTS = ("index", "forward", "sum", "zero_grad", "backward", "clip", "adam", "scalars")


def trainer_for(compiled: bool) -> tuple[Trainer, object]:
    """A trainer on mixed with one batch collected and its advantages computed (the loss compiled if asked)."""
    cfg = bench_config("algo=ppo", f"algo.compile={str(compiled).lower()}", *ONE_PROCESS)
    trainer = Trainer(cfg, Path(tempfile.mkdtemp()))
    batch = trainer.parts.collector.next_batch()
    trainer.prepare(batch)
    if compiled:
        trainer.compile_loss(batch)
    trainer.parts.collector.shutdown()
    return trainer, batch.select(*trainer.parts.update_keys).reshape(-1)


def parts(trainer: Trainer, data, steps: int) -> dict[str, float]:
    """Mean ms per part over ``steps`` minibatch steps (after one warm-up epoch)."""
    algo, model = trainer.cfg.algo, trainer.parts
    parameters = list(model.actor.parameters()) + list(model.critic.parameters())
    total = dict.fromkeys(PARTS, 0.0)
    done = -data.shape[0] // algo.minibatch_size  # the first epoch warms up
    while done < steps:
        for index in torch.randperm(data.shape[0]).split(algo.minibatch_size):
            if done >= steps:
                break
            marks = [time.perf_counter()]
            minibatch = data[index]
            marks.append(time.perf_counter())
            out = model.loss_step(minibatch)
            marks.append(time.perf_counter())
            loss = out["loss_objective"] + out["loss_critic"] + out.get("loss_entropy", 0.0)
            marks.append(time.perf_counter())
            model.optimizer.zero_grad(set_to_none=True)
            marks.append(time.perf_counter())
            loss.backward()
            marks.append(time.perf_counter())
            grad_norm = torch.nn.utils.clip_grad_norm_(parameters, algo.max_grad_norm, foreach=True)
            marks.append(time.perf_counter())
            model.optimizer.step()
            marks.append(time.perf_counter())
            torch.stack([*(out[key].detach().float().mean() for key in LOSS_KEYS if key in out.keys()), grad_norm])
            marks.append(time.perf_counter())
            if done >= 0:
                for name, start, end in zip(PARTS, marks[:-1], marks[1:], strict=True):
                    total[name] += end - start
            done += 1
    return {name: 1e3 * seconds / steps for name, seconds in total.items()}


def optimiser_steps(trainer: Trainer, data, steps: int) -> dict[str, float]:
    """Mean ms of clip + Adam per step, four ways, on the gradients of the same minibatch."""
    algo, model = trainer.cfg.algo, trainer.parts
    parameters = list(model.actor.parameters()) + list(model.critic.parameters())
    minibatch = data[: algo.minibatch_size]

    def adam(fused: bool) -> torch.optim.Adam:
        groups = [{"params": list(model.actor.parameters()), "lr": algo.lr_actor},
                  {"params": list(model.critic.parameters()), "lr": algo.lr_critic}]
        return torch.optim.Adam(groups, eps=algo.adam_eps, fused=fused or None, foreach=None if fused else True)

    def clip_and_step(optimizer: torch.optim.Adam) -> None:
        torch.nn.utils.clip_grad_norm_(parameters, algo.max_grad_norm, foreach=True)
        optimizer.step()

    variants: dict[str, tuple[torch.optim.Adam, Callable]] = {
        "fused Adam, eager (the trainer's)": (adam(True), clip_and_step),
        "for-each Adam, eager": (adam(False), clip_and_step),
        "fused Adam, compiled": (adam(True), torch.compile(clip_and_step)),
        "for-each Adam, compiled": (adam(False), torch.compile(clip_and_step)),
    }
    result = {}
    for name, (optimizer, step) in variants.items():
        seconds = 0.0
        try:
            for i in range(steps + 5):
                out = model.loss_step(minibatch)
                model.optimizer.zero_grad(set_to_none=True)
                (out["loss_objective"] + out["loss_critic"]).backward()
                start = time.perf_counter()
                step(optimizer)
                if i >= 5:  # the first steps compile
                    seconds += time.perf_counter() - start
            result[name] = 1e3 * seconds / steps
        except Exception as error:  # a variant that does not compile is a finding, reported
            result[name] = f"fails ({type(error).__name__})"
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = {}
    for compiled in (False, True):
        trainer, data = trainer_for(compiled)
        rows["algo.compile=true" if compiled else "eager"] = parts(trainer, data, args.steps)
    lines = ["| update | " + " | ".join(PARTS) + " | step |", "|---|" + "---|" * (len(PARTS) + 1)]
    for name, ms in rows.items():
        lines.append(f"| {name} | " + " | ".join(f"{ms[p]:.3f}" for p in PARTS) + f" | {sum(ms.values()):.2f} |")
    optimisers = optimiser_steps(trainer, data, args.steps)  # the compiled trainer's loss makes the gradients
    lines += ["", "| clip + Adam | ms per step |", "|---|---|"]
    lines += [f"| {name} | {ms if isinstance(ms, str) else f'{ms:.3f}'} |" for name, ms in optimisers.items()]
    body = ("### A minibatch step of the update, part by part (ppo on mixed, minibatch 256, ms, mean of "
            f"{args.steps} steps)\n\n" + "\n".join(lines))
    print(body)
    if not args.no_write:
        write_section("update-parts", body)


if __name__ == "__main__":
    main()
