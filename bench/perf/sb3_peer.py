"""Time to solve `mixed`: our PPO / FD-PPO against Stable-Baselines3 PPO, side by side in one invocation.

    pip install -e ".[bench]"
    python -m bench.perf.sb3_peer [--env mixed] [--seeds 0 1 2] [--sb3-max-frames 400000] [--sb3-max-seconds 240]
        [--layouts defaults one-process]

Every run is judged by the same evaluation: 200 deterministic episodes on ``UAVEnv(num_envs=200)`` seeded
``seed + eval.seed_offset`` (the headings our trainer evaluates on), every 8192 frames, until success first
reaches 97.5 %. SB3 trains on the gymnasium adapter (``UAVPathPlanning-v0``: the same env, map, observation
and reward, one UAV per gym env) with (a) SB3's PPO defaults, (b) our settings translated to SB3
(16 envs x 128 steps = 2048 frames per update, minibatch 256, 10 epochs, lr 3e-4, initial std 0.6), and
(c) the settings of (b) on a batched VecEnv adapter (one UAVEnv of 16 UAVs, see batched_vec_env);
an SB3 run stops at the target or at its frame / wall-time cap. One torch thread everywhere. Ours runs in each of
``--layouts``: ``defaults`` (``collector=auto``, ``eval.background=null``: on two cores, the evaluations in a
process beside the learner) and ``one-process`` (today's loop, what the defaults are on one core); our
seconds are those at which the evaluation's result was in. Writes docs/PERFORMANCE.md (section sb3-peer).
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule

from bench.common import ONE_PROCESS, bench_config, write_section
from bench.perf.time_to_solve import run as run_ours
from uav_rl.build import make_env
from uav_rl.evaluation import run_episodes
from uav_rl.gym import UAVGymEnv

LAYOUTS = {"defaults": (), "one-process": ONE_PROCESS}
"""Our layouts (``--layouts``): their overrides."""


def batched_vec_env(n: int, map_name: str, params: dict, seed: int, device: str = "cpu"):
    """SB3's VecEnv interface over one batched ``UAVEnv(num_envs=n)``: one tensor step moves all n UAVs.

    Stepping n gym envs one by one costs n transitions of a few ms each (tensor-op overhead, not physics);
    this adapter gives SB3 the batching our own trainer has, so the comparison is of the algorithms' code
    paths rather than of a per-UAV Python loop. Episode ends follow SB3's convention: the returned
    observation is already the reset one, ``terminal_observation`` and ``TimeLimit.truncated`` in the info.
    On ``device="cuda"`` the env steps on the GPU and every step crosses to the host and back, as SB3's numpy
    interface asks.
    """
    import numpy as np
    from gymnasium import spaces
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    from uav_rl.env import UAVEnv

    class UAVVecEnv(VecEnv):
        def __init__(self) -> None:
            self.env = UAVEnv(map_name, num_envs=n, seed=seed, device=device, **params)
            omega = self.env.config.omega_max
            super().__init__(n, spaces.Box(-np.inf, np.inf, (self.env.observation_size,), np.float32),
                             spaces.Box(-omega, omega, (1,), np.float32))
            self._td = None
            self._actions = None

        def reset(self):
            if self._seeds[0] is not None:
                self.env.set_seed(self._seeds[0])
            self._reset_seeds()
            self._td = self.env.reset()
            return self._td["observation"].cpu().numpy().copy()

        def step_async(self, actions) -> None:
            self._actions = torch.as_tensor(np.asarray(actions, dtype=np.float32).reshape(n, 1), device=device)

        def step_wait(self):
            out, self._td = self.env.step_and_maybe_reset(self._td.set("action", self._actions))
            nxt = out["next"].cpu()  # one copy to the host a step (a no-op on cpu)
            done = nxt["done"].squeeze(-1)
            infos: list[dict] = [{} for _ in range(n)]
            for i in torch.nonzero(done).flatten().tolist():
                infos[i] = {"terminal_observation": nxt["observation"][i].numpy().copy(),
                            "TimeLimit.truncated": bool(nxt["truncated"][i]) and not bool(nxt["terminated"][i]),
                            "is_success": bool(nxt["success"][i])}
            return (self._td["observation"].cpu().numpy().copy(), nxt["reward"].squeeze(-1).numpy().copy(),
                    done.numpy().copy(), infos)

        def close(self) -> None:
            pass

        def get_attr(self, attr_name, indices=None):
            return [getattr(self, attr_name)] * len(self._get_indices(indices))

        def set_attr(self, attr_name, value, indices=None) -> None:
            setattr(self, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [getattr(self, method_name)(*args, **kwargs)] * len(self._get_indices(indices))

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._get_indices(indices))

    return UAVVecEnv()


SB3_SETTINGS = {
    "sb3-default": {"n_envs": 1, "kwargs": {}},
    "sb3-tuned": {"n_envs": 16, "kwargs": {"n_steps": 128, "batch_size": 256, "n_epochs": 10, "learning_rate": 3e-4,
                                           "policy_kwargs": {"log_std_init": math.log(0.6)}}},
    # The same settings on the batched adapter above (SB3's VecEnv API over one UAVEnv of 16 UAVs).
    "sb3-tuned-batched": {"n_envs": 16, "batched": True, "kwargs": {
        "n_steps": 128, "batch_size": 256, "n_epochs": 10, "learning_rate": 3e-4,
        "policy_kwargs": {"log_std_init": math.log(0.6)}}},
}


def run_sb3(name: str, env: str, seed: int, max_frames: int, max_seconds: float) -> dict:
    """Train SB3 PPO until our evaluation reaches the target (or a cap); frames and seconds to the target."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    cfg = bench_config(f"env={env}", f"seed={seed}")
    params = cfg.env.env_fields()
    setting = SB3_SETTINGS[name]
    if setting.get("batched"):
        vec_env = batched_vec_env(setting["n_envs"], cfg.env.map, params, seed)
    else:
        vec_env = make_vec_env(lambda: UAVGymEnv(cfg.env.map, **params), n_envs=setting["n_envs"], seed=seed)
    eval_env = make_env(cfg, num_envs=cfg.eval.episodes, seed=seed + cfg.eval.seed_offset, device=torch.device("cpu"))
    model = PPO("MlpPolicy", vec_env, seed=seed, device="cpu", verbose=0, **setting["kwargs"])
    policy = TensorDictModule(
        lambda obs: torch.as_tensor(model.predict(obs.numpy(), deterministic=True)[0], dtype=torch.float32),
        in_keys=["observation"], out_keys=["action"])
    result = {"seed": seed, "frames": None, "seconds": None, "final_success": 0.0}

    class Evaluate(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next_eval = cfg.eval.interval_frames

        def _on_step(self) -> bool:
            elapsed = time.perf_counter() - started
            if self.num_timesteps >= self.next_eval:
                self.next_eval += cfg.eval.interval_frames
                eval_env.set_seed(seed + cfg.eval.seed_offset)
                success = run_episodes(eval_env, policy).metrics()["success_rate"]
                result["final_success"] = success
                print(f"  {name} seed {seed}: {self.num_timesteps} frames, {elapsed:.0f} s, success {success:.3f}",
                      flush=True)
                if success >= cfg.eval.target_success:
                    result.update(frames=self.num_timesteps, seconds=round(time.perf_counter() - started, 1))
                    return False
            return elapsed < max_seconds

    started = time.perf_counter()
    model.learn(total_timesteps=max_frames, callback=Evaluate())
    result["total_frames"], result["total_s"] = model.num_timesteps, time.perf_counter() - started
    return result


def median_or_bound(rows: list[dict], key: str) -> tuple[float, bool]:
    """Median over seeds; unsolved seeds count as their cap (so the median is then a lower bound)."""
    values = [r[key] if r[key] is not None else r["total_frames" if key == "frames" else "total_s"] for r in rows]
    return statistics.median(values), any(r[key] is None for r in rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mixed")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--ours", nargs="+", default=["ppo", "fdppo"])
    parser.add_argument("--sb3", nargs="+", default=["sb3-default", "sb3-tuned-batched"], choices=list(SB3_SETTINGS))
    parser.add_argument("--our-frames", type=int, default=100_000)
    parser.add_argument("--layouts", nargs="+", default=list(LAYOUTS), choices=list(LAYOUTS))
    parser.add_argument("--sb3-max-frames", type=int, default=400_000)
    parser.add_argument("--sb3-max-seconds", type=float, default=240.0)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    results: dict[str, list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for algo in args.ours:
            for layout in args.layouts:
                name = f"uav-rl {algo}" + ("" if layout == "defaults" else f" ({layout})")
                results[name] = [run_ours(algo, args.env, s, args.our_frames, Path(tmp) / f"{algo}{layout}{s}",
                                          LAYOUTS[layout]) for s in args.seeds]
                for r in results[name]:
                    r["total_frames"] = args.our_frames
                print(f"{name}: {results[name]}", flush=True)
    for name in args.sb3:
        results[name] = [run_sb3(name, args.env, s, args.sb3_max_frames, args.sb3_max_seconds) for s in args.seeds]

    lines = ["| run | seed | frames to 97.5 % | wall s to 97.5 % | last evaluation success % | frames run | wall s run |",
             "|---|---|---|---|---|---|---|"]
    for name, rows in results.items():
        for r in rows:
            lines.append(f"| {name} | {r['seed']} | {r['frames'] or '–'} | {r['seconds'] or '–'} | "
                         f"{100 * r['final_success']:.1f} | {r['total_frames']} | {r['total_s']:.0f} |")
    medians = ["| run | seeds solved | median frames | median wall s |", "|---|---|---|---|"]
    summary = {}
    for name, rows in results.items():
        frames, frames_bound = median_or_bound(rows, "frames")
        seconds, seconds_bound = median_or_bound(rows, "seconds")
        summary[name] = (frames, seconds, frames_bound or seconds_bound)
        mark = "≥ " if frames_bound or seconds_bound else ""
        solved = sum(r["frames"] is not None for r in rows)
        medians.append(f"| {name} | {solved}/{len(rows)} | {mark}{frames:,.0f} | {mark}{seconds:.1f} |")
    ratios = []
    for ours in (n for n in results if n.startswith("uav-rl")):
        for peer in (n for n in results if n.startswith("sb3")):
            if summary[ours][2]:  # our median is itself a cap: the ratio bounds nothing
                ratios.append(f"{peer} / {ours}: n/a (not every seed of ours solved)")
                continue
            bound = "≥ " if summary[peer][2] else ""
            ratios.append(f"{peer} / {ours}: {bound}{summary[peer][1] / summary[ours][1]:.1f}x wall time, "
                          f"{bound}{summary[peer][0] / summary[ours][0]:.1f}x frames")
    body = (f"### Against Stable-Baselines3 PPO: time to 97.5 % on `{args.env}` (same evaluation, one thread)\n\n"
            + "\n".join(medians) + "\n\nRatios of medians: " + "; ".join(ratios) + ". An unsolved SB3 seed counts "
            "at its cap, so a median marked ≥ (and the ratios from it) is a lower bound.\n\nPer seed:\n\n"
            + "\n".join(lines))
    print(body)
    if not args.no_write:
        write_section(f"sb3-peer-{args.env}", body)


if __name__ == "__main__":
    main()
