"""Training throughput side by side: our PPO / FD-PPO, SB3 PPO and a bare-torch PPO loop on the same env.

    pip install -e ".[bench]"
    python -m bench.perf.throughput [--frames 65536] [--rounds 2] [--env mixed] [--compiled] [--device cuda]
        [--runners NAME ...] [OVERRIDE ...]

Every runner trains on the same batched env (``UAVEnv`` of ``env.num_envs`` UAVs on ``--env``) with the same
hyper-parameters (the defaults plus the Hydra OVERRIDEs: N x T frames per batch, minibatch, epochs, lr,
networks) for ``--frames`` frames, without evaluations (they are the same for all; time_to_solve.py counts
them): our trainer (``uav_rl.train.Trainer``, PPO and FD-PPO), Stable-Baselines3 PPO through a VecEnv over
the same batched env (``bench.perf.sb3_peer``'s adapter), and ``bench.perf.bare_ppo`` (plain torch, the ceiling). Our
PPO also runs on ``random`` maps (the generalist's training set: with the sensor observation, and with the
``env=random`` defaults, the geodesic cue and shaping) and, with ``--compiled``, with the
compiled env step (``env.compile=true``), the compiled loss (``algo.compile=true``) and both, beside the bare-torch
loop with both compiled (the ceiling of a compiled PyTorch loop on this env). Frames/s leave
out ``algo.compile``'s compilation before the first update (its own column); the compiled env's compilation
is inside its collection. Our runners train in one process (``collector=single``: today's loop) and, as
``..., async``, with the env in a process of its own beside the learner (``collector=async``, asked for, never the
default: docs/guide/whole-machine.md); their frames/s is the learner's wall clock (the async collect
column is the time it waited for a batch). Runners interleave over ``--rounds`` rounds; the best round of
each is reported; ``--runners`` keeps the runners named. Writes docs/PERFORMANCE.md (section throughput-<env>).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import torch

from bench.common import ONE_PROCESS, bench_config, write_section
from bench.perf.bare_ppo import BarePPO
from bench.perf.sb3_peer import batched_vec_env
from uav_rl.config import TrainConfig
from uav_rl.train import Trainer

PHASES = ("collect", "advantage", "update")  # a runner's frames/s counts these and "other"


def ours(cfg: TrainConfig) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(cfg, Path(tmp))
        trainer.run()
    seconds = trainer.timer.total
    return {**{p: seconds[p] for p in PHASES}, "other": seconds["log"] + seconds["checkpoint"],
            "compile": seconds["compile"], "frames": trainer.frames}


def bare(cfg: TrainConfig) -> dict[str, float]:
    return {**BarePPO(cfg).train(cfg.total_frames), "other": 0.0, "compile": 0.0}


def bare_compiled(cfg: TrainConfig) -> dict[str, float]:
    """``bench.perf.bare_ppo`` with its loss under torch.compile (its compilation apart, as our compiled loss's)."""
    loop = BarePPO(cfg, compile=True)
    return {**loop.train(cfg.total_frames), "other": 0.0, "compile": loop.compile_seconds}


def sb3(cfg: TrainConfig) -> dict[str, float]:
    """SB3 PPO with ``cfg``'s hyper-parameters; its rollout and train phases timed by wrapping them."""
    from stable_baselines3 import PPO

    algo, n = cfg.algo, cfg.env.num_envs
    env = batched_vec_env(n, cfg.env.map, cfg.env.env_fields(), cfg.seed, device=cfg.device)
    model = PPO("MlpPolicy", env, seed=cfg.seed, device=cfg.device, verbose=0, n_steps=algo.frames_per_batch // n,
                batch_size=algo.minibatch_size, n_epochs=algo.epochs, learning_rate=algo.lr_actor,
                gamma=algo.gamma, gae_lambda=algo.lmbda, clip_range=algo.clip_epsilon, ent_coef=algo.entropy_coeff,
                vf_coef=algo.critic_coeff, max_grad_norm=algo.max_grad_norm,
                policy_kwargs={"net_arch": {"pi": list(algo.hidden_sizes), "vf": list(algo.hidden_sizes)},
                               "activation_fn": torch.nn.Tanh if algo.activation == "tanh" else torch.nn.ReLU,
                               "log_std_init": math.log(algo.action_std_init)})
    seconds = {"collect": 0.0, "update": 0.0}

    def timed(phase: str, method: Callable) -> Callable:
        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                seconds[phase] += time.perf_counter() - start
        return wrapper

    model.collect_rollouts = timed("collect", model.collect_rollouts)  # GAE runs inside it
    model.train = timed("update", model.train)
    start = time.perf_counter()
    model.learn(total_timesteps=cfg.total_frames)
    total = time.perf_counter() - start
    return {**seconds, "advantage": 0.0, "other": total - seconds["collect"] - seconds["update"],
            "frames": model.num_timesteps}


ASYNC = ", async"
"""The suffix of a runner that is another one with ``collector=async``."""
CEILING = "bare torch ppo, compiled env + loss"
"""``bench.perf.bare_ppo`` with the compiled env step and its loss compiled: what a PyTorch loop reaches here."""
GENERALIST = "uav-rl ppo, random maps, geodesic cue + shaping"
"""Our PPO with the ``env=random`` defaults (the generalist's training set)."""
IN_PROCESS = "the same, fields marched in the env's process"
"""The generalist-default runner with ``env.geodesic.background=false``."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=65_536)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--env", default="mixed")
    parser.add_argument("--compiled", action="store_true",
                        help="also our PPO with env.compile=true, algo.compile=true and both")
    parser.add_argument("--device", default="cpu", help="where every runner's env and networks live (cuda: the "
                        "GPU; SB3's env then crosses to the host every step, as its numpy interface asks)")
    parser.add_argument("--no-sb3", action="store_true")
    parser.add_argument("--section", help="docs/PERFORMANCE.md section name (default: throughput-<env>)")
    parser.add_argument("--no-write", action="store_true")
    parser.add_argument("--runners", nargs="+", metavar="NAME", help="run only these runners (their full names)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides applied to every runner")
    args = parser.parse_args()
    torch.set_num_threads(1)
    common = (f"env={args.env}", f"total_frames={args.frames}", "eval.interval_frames=1000000000", "eval.episodes=1",
              "checkpoint.interval_frames=1000000000", f"device={args.device}", *ONE_PROCESS, *args.overrides)
    runners: dict[str, tuple[Callable, TrainConfig]] = {
        "uav-rl ppo": (ours, bench_config("algo=ppo", *common)),
        "uav-rl fdppo": (ours, bench_config("algo=fdppo", *common)),
        "bare torch ppo": (bare, bench_config("algo=ppo", *common)),
    }
    if args.device == "cpu":
        runners["uav-rl ppo" + ASYNC] = (ours, bench_config("algo=ppo", *common, "collector=async"))
        runners["uav-rl fdppo" + ASYNC] = (ours, bench_config("algo=fdppo", *common, "collector=async"))
    if not args.no_sb3:
        runners["sb3 ppo"] = (sb3, bench_config("algo=ppo", *common))
    if args.compiled:
        runners["uav-rl ppo, compiled env"] = (ours, bench_config("algo=ppo", *common, "env.compile=true"))
        runners["uav-rl ppo, compiled loss"] = (ours, bench_config("algo=ppo", *common, "algo.compile=true"))
        runners["uav-rl fdppo, compiled loss"] = (ours, bench_config("algo=fdppo", *common, "algo.compile=true"))
        runners["uav-rl ppo, compiled env + loss"] = (ours, bench_config("algo=ppo", *common, "env.compile=true",
                                                                         "algo.compile=true"))
        runners[CEILING] = (bare_compiled, bench_config("algo=ppo", *common, "env.compile=true"))
    # random maps: the layouts alone (sensor observation), and the generalist default (+ the geodesic field)
    runners["uav-rl ppo, random maps"] = (ours, bench_config("algo=ppo", *common, "env=random", "env.observation=sensor",
                                                             "env.reward.shaping=none"))
    runners[GENERALIST] = (ours, bench_config("algo=ppo", *common, "env=random"))
    runners[IN_PROCESS] = (
        ours, bench_config("algo=ppo", *common, "env=random", "env.geodesic.background=false"))
    if args.device == "cpu":
        runners[GENERALIST + ASYNC] = (ours, bench_config("algo=ppo", *common, "env=random", "collector=async"))
    if args.runners:
        unknown = sorted(set(args.runners) - set(runners))
        if unknown:
            raise SystemExit(f"--runners: no runner named {unknown}; the runners are {sorted(runners)}")
        runners = {name: runner for name, runner in runners.items() if name in args.runners}
    best: dict[str, dict[str, float]] = {}
    first: dict[str, dict[str, float]] = {}
    for round_ in range(args.rounds):
        for name, (runner, cfg) in runners.items():
            result = runner(cfg)
            result["total"] = sum(result[p] for p in (*PHASES, "other"))
            print(f"round {round_}: {name}: {result['frames'] / result['total']:,.0f} frames/s {result}", flush=True)
            first.setdefault(name, result)
            if name not in best or result["total"] < best[name]["total"]:
                best[name] = result
    cfg = next(iter(runners.values()))[1]
    algo = cfg.algo
    steps_per_batch = algo.epochs * (algo.frames_per_batch // algo.minibatch_size)
    lines = ["| runner | frames/s | collect ms/frame | advantage ms/frame | update ms/frame | other ms/frame | "
             "update ms per minibatch step | compile s (not in frames/s) |", "|---|---|---|---|---|---|---|---|"]
    fps = {}
    for name, r in best.items():
        fps[name] = r["frames"] / r["total"]
        per_frame = " | ".join(f"{1e3 * r[p] / r['frames']:.3f}" for p in (*PHASES, "other"))
        step = 1e3 * r["update"] / (r["frames"] / algo.frames_per_batch * steps_per_batch)
        lines.append(f"| {name} | {fps[name]:,.0f} | {per_frame} | {step:.2f} | {r.get('compile', 0.0):.1f} |")
    ratios = throughput_ratios(best, first, fps, env=args.env, compiled=args.compiled)
    where = "" if args.device == "cpu" else f", on {args.device}"
    body = (f"### Training throughput on `{args.env}`{where}: N = {cfg.env.num_envs}, T = {algo.frames_per_batch // cfg.env.num_envs}, "
            f"minibatch {algo.minibatch_size}, {algo.epochs} epochs, {args.frames:,} frames, no evaluations "
            f"(best of {args.rounds} interleaved rounds)\n\n" + "\n".join(lines) + "\n\nRatios: " + "; ".join(ratios)
            + "." + (f" Overrides: `{' '.join(args.overrides)}`." if args.overrides else ""))
    print(body)
    if not args.no_write:
        write_section(args.section or f"throughput-{args.env}", body)


def throughput_ratios(best: dict[str, dict[str, float]], first: dict[str, dict[str, float]], fps: dict[str, float],
                      *, env: str, compiled: bool) -> list[str]:
    """The ratios the section states, of the runners that ran (``--runners`` may leave some out)."""
    step_ms = {n: best[n]["update"] / best[n]["frames"] for n in best}
    ratios = []
    if "uav-rl ppo" in fps and "bare torch ppo" in fps:
        ratios.append(f"uav-rl ppo / bare torch: {fps['uav-rl ppo'] / fps['bare torch ppo']:.2f}x frames/s (target >= "
                      f"0.7x), update step {step_ms['uav-rl ppo'] / step_ms['bare torch ppo']:.2f}x bare torch's "
                      "(target <= 1.3x)")
    if "uav-rl fdppo" in fps and "bare torch ppo" in fps:
        ratios.append(f"uav-rl fdppo / bare torch: {fps['uav-rl fdppo'] / fps['bare torch ppo']:.2f}x frames/s")
    for name in ("uav-rl ppo", "uav-rl fdppo", GENERALIST):
        if name in fps and name + ASYNC in fps:
            ratios.append(f"{name}{ASYNC} / one process: {fps[name + ASYNC] / fps[name]:.2f}x frames/s (target >= "
                          "1.5x)")
    if "sb3 ppo" in fps:
        ratios += [f"{name} / sb3: {fps[name] / fps['sb3 ppo']:.2f}x frames/s"
                   + (" (target >= 2x)" if name == "uav-rl ppo" + ASYNC else "")
                   for name in ("uav-rl ppo", "uav-rl fdppo", "uav-rl ppo" + ASYNC, "uav-rl fdppo" + ASYNC,
                                "bare torch ppo") if name in fps]
    if "uav-rl ppo, random maps" in fps and "uav-rl ppo" in fps and GENERALIST in fps and IN_PROCESS in fps:
        ratios.append(f"random maps / {env}: {fps['uav-rl ppo, random maps'] / fps['uav-rl ppo']:.2f}x (target >= "
                      f"0.67x); with the geodesic cue + shaping (the generalist default): "
                      f"{fps[GENERALIST] / fps['uav-rl ppo']:.2f}x (fields marched in the env's process: "
                      f"{fps[IN_PROCESS] / fps['uav-rl ppo']:.2f}x)")
    if compiled:  # (--compiled with --runners: name every compiled runner, eager ppo and fdppo, and bare torch)
        cold = first["uav-rl ppo, compiled env"]
        ratios.append(f"compiled env / eager: {fps['uav-rl ppo, compiled env'] / fps['uav-rl ppo']:.2f}x in its best "
                      f"round (a later round finds inductor's on-disk cache warm); its first round, compiling cold, "
                      f"ran at {cold['frames'] / cold['total']:,.0f} frames/s ({cold['collect']:.0f} s collecting)")
        for algo_name in ("ppo", "fdppo"):
            name = f"uav-rl {algo_name}, compiled loss"
            ratios.append(f"{name} / eager: {fps[name] / fps[f'uav-rl {algo_name}']:.2f}x frames/s, update step "
                          f"{step_ms[name] / step_ms[f'uav-rl {algo_name}']:.2f}x eager's and "
                          f"{step_ms[name] / step_ms['bare torch ppo']:.2f}x bare torch's, after "
                          f"{best[name]['compile']:.0f} s of compilation (first round: {first[name]['compile']:.0f} s)")
        both = "uav-rl ppo, compiled env + loss"
        ratios.append(f"{both} / bare torch: {fps[both] / fps['bare torch ppo']:.2f}x"
                      + (f", / sb3: {fps[both] / fps['sb3 ppo']:.2f}x" if "sb3 ppo" in fps else "")
                      + f", / {CEILING}: {fps[both] / fps[CEILING]:.2f}x")
        if "sb3 ppo" in fps:
            ratios.append(f"{CEILING} / sb3: {fps[CEILING] / fps['sb3 ppo']:.2f}x (3x sb3 is "
                          f"{3 * fps['sb3 ppo']:,.0f} frames/s, {3 * fps['sb3 ppo'] / fps[CEILING]:.2f}x this ceiling)")
    return ratios


if __name__ == "__main__":
    main()
