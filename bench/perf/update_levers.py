"""The PPO update's levers, one at a time, in one invocation: ms per minibatch step of the same batch.

    python -m bench.perf.update_levers [--repeats 5] [--minibatch 256]

From the update as it was (a ReplayBuffer over every entry of the batch, ClipPPOLoss with functional=True
and its Monte-Carlo entropy, the explained variance in every step, TorchRL's TanhNormal, Adam's for-loop
kernel, every step's outputs kept as a TensorDict) to the one the trainer runs now, adding one lever per row; then
the same update with ``algo.compile=true`` (the loss under torch.compile; compiled first, its seconds in the
section's last line), and ``bench.perf.bare_ppo``'s plain-torch step of the same networks and minibatch as the yardstick. Rows interleave over ``--repeats`` rounds; the best round of each is reported.
Writes docs/PERFORMANCE.md (section update-levers).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.modules import ProbabilisticActor, TanhNormal
from torchrl.objectives import ClipPPOLoss

from bench.common import ONE_PROCESS, bench_config, write_section
from bench.perf.bare_ppo import BarePPO
from uav_rl.train import LOSS_KEYS, Trainer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--minibatch", type=int, default=256)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = bench_config("algo=ppo", f"algo.minibatch_size={args.minibatch}", *ONE_PROCESS)
    trainer = Trainer(cfg, Path(tempfile.mkdtemp()))
    parts = trainer.parts
    batch = parts.collector.next_batch()
    trainer.prepare(batch)
    algo = cfg.algo
    steps = algo.epochs * algo.frames_per_batch // algo.minibatch_size
    actor, critic = parts.actor, parts.critic
    parameters = list(actor.parameters()) + list(critic.parameters())
    every_entry = batch.exclude("world", ("next", "world")).reshape(-1)
    needed = batch.select(*parts.update_keys).reshape(-1)

    # The same networks behind TorchRL's own TanhNormal, as the actor was before BoundedTanhNormal.
    head = actor.module[-1]
    plain_actor = ProbabilisticActor(actor.module[0], in_keys=["loc", "scale"], spec=parts.env.action_spec,
                                     distribution_class=TanhNormal, distribution_kwargs=head.distribution_kwargs,
                                     return_log_prob=True)

    def loss(**kwargs) -> ClipPPOLoss:
        return ClipPPOLoss(plain_actor, critic, clip_epsilon=algo.clip_epsilon, entropy_coeff=algo.entropy_coeff,
                           critic_coeff=algo.critic_coeff, loss_critic_type=algo.critic_loss,
                           normalize_advantage=algo.normalize_advantage, **kwargs)

    def adam(**kwargs) -> torch.optim.Adam:
        return torch.optim.Adam([{"params": list(actor.parameters()), "lr": algo.lr_actor},
                                 {"params": list(critic.parameters()), "lr": algo.lr_critic}], eps=algo.adam_eps,
                                **kwargs)

    def update(loss_module, optimizer, *, buffer: bool, data, lean: bool) -> Callable[[], None]:
        storage = ReplayBuffer(storage=LazyTensorStorage(algo.frames_per_batch), sampler=SamplerWithoutReplacement(),
                               batch_size=algo.minibatch_size)

        def minibatches():
            if buffer:
                storage.empty()
                storage.extend(data)
                for _ in range(steps):
                    yield storage.sample()
            else:
                for _ in range(algo.epochs):
                    for index in torch.randperm(data.shape[0]).split(algo.minibatch_size):
                        yield data[index]

        def run() -> None:
            kept = []
            for minibatch in minibatches():
                out = loss_module(minibatch)
                total = out["loss_objective"] + out["loss_critic"] + out.get("loss_entropy", 0.0)
                optimizer.zero_grad(set_to_none=True)
                total.backward()
                norm = torch.nn.utils.clip_grad_norm_(parameters, algo.max_grad_norm, foreach=lean)
                optimizer.step()
                if lean:
                    kept.append(torch.stack([out[k].detach().float().mean() for k in LOSS_KEYS if k in out.keys()]
                                            + [norm]))
                else:
                    kept.append(out.select(*(k for k in LOSS_KEYS if k in out.keys())).detach().set("grad_norm", norm))
            if lean:
                torch.stack(kept).mean(0).tolist()
            else:
                means = torch.stack(kept).float().mean(dim=0)
                torch.stack([v.mean() for v in means.values()]).tolist()
        return run

    compiled = Trainer(bench_config("algo=ppo", f"algo.minibatch_size={args.minibatch}", "algo.compile=true", *ONE_PROCESS),
                       Path(tempfile.mkdtemp()))
    start = time.perf_counter()
    compiled.compile_loss(batch)
    compile_seconds = time.perf_counter() - start
    bare = BarePPO(cfg)
    bare_batch = bare.collect()
    bare.advantages(bare_batch)
    rows: dict[str, Callable[[], None]] = {
        "before: ReplayBuffer of every entry, functional loss with entropy, for-loop Adam, TensorDict per step":
            update(loss(), adam(foreach=False), buffer=True, data=every_entry, lean=False),
        "+ minibatches indexed from the loss's 5 inputs (no ReplayBuffer)":
            update(loss(), adam(foreach=False), buffer=False, data=needed, lean=False),
        "+ fused Adam": update(loss(), adam(fused=True), buffer=False, data=needed, lean=False),
        "+ step scalars as one tensor, one host sync per update":
            update(loss(), adam(fused=True), buffer=False, data=needed, lean=True),
        "+ functional=False": update(loss(functional=False), adam(fused=True), buffer=False, data=needed, lean=True),
        "+ no Monte-Carlo entropy when entropy_coeff = 0":
            update(loss(functional=False, entropy_bonus=False), adam(fused=True), buffer=False, data=needed, lean=True),
        "+ explained variance once per batch, not in every step":
            update(loss(functional=False, entropy_bonus=False, log_explained_variance=False), adam(fused=True),
                   buffer=False, data=needed, lean=True),
        "+ BoundedTanhNormal: the bounds' checks and transforms made once (now: the trainer's update)":
            lambda: trainer.update(batch),
        "+ torch.compile of the loss (algo.compile=true)": lambda: compiled.update(batch),
        "bare torch (bench.perf.bare_ppo), same networks and minibatch": lambda: bare.update(bare_batch),
    }
    best = dict.fromkeys(rows, float("inf"))
    for run in rows.values():
        run()  # warm-up
    for _ in range(args.repeats):
        for name, run in rows.items():
            start = time.perf_counter()
            run()
            best[name] = min(best[name], (time.perf_counter() - start) / steps * 1e3)
    yardstick = best["bare torch (bench.perf.bare_ppo), same networks and minibatch"]
    lines = [f"| update (minibatch {algo.minibatch_size}, {steps} steps per {algo.frames_per_batch}-frame batch) | "
             "ms per step | / bare torch |", "|---|---|---|"]
    lines += [f"| {name} | {ms:.2f} | {ms / yardstick:.2f}x |" for name, ms in best.items()]
    body = (f"### The PPO update, lever by lever (ppo on mixed, 64x64 tanh MLPs, best of {args.repeats} "
            "interleaved rounds)\n\n" + "\n".join(lines)
            + f"\n\nalgo.compile's compilation before the first update: {compile_seconds:.1f} s.")
    print(body)
    if not args.no_write:
        write_section(f"update-levers-mb{algo.minibatch_size}", body)


if __name__ == "__main__":
    main()
