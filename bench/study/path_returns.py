"""Which path does the paper's reward prefer: the learned policy's or hybrid A*'s?

    python -m bench.study.path_returns --runs RUN [RUN ...] [--headings 8] [--no-write]

Each run is a per-map training run (its ``best.pt``; the map is the run's own). From the same initial headings
the script flies the policy and replays hybrid A*'s path (its yaw rates, through the env's own transition),
and scores both under the run's reward (the paper's eq. (11)-(14) unless the run changed it): path length,
the undiscounted return, the γ-discounted return that PPO maximises, and the reward terms summed per
episode. Where the learned detour scores at least the search's shorter path, no training lever can shorten
it without changing the reward. Writes section path-returns on the docs page that holds it (a new one on
docs/studies/planner.md).
"""

from __future__ import annotations

import argparse
import math
import statistics
from collections import defaultdict
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from bench.common import STUDIES, write_section
from uav_rl import flight
from uav_rl.checkpoint import load_policy
from uav_rl.env import UAVEnv
from uav_rl.env.maps import load_map
from uav_rl.env.uav_env import REWARD_TERM_KEYS
from uav_rl.references import reference_plan

PAGE = STUDIES / "planner.md"
"""Where this module's section goes when no docs page holds it yet."""


@torch.no_grad()
def fly(env: UAVEnv, act, gamma: float) -> dict[str, float]:
    """One episode of a single-UAV env, ``act(td)`` setting the action: outcome, length, returns, term sums."""
    td = env.reset()
    terms: dict[str, float] = defaultdict(float)
    total = discounted = 0.0
    for t in range(env.config.max_steps):
        td = env.step(act(td, t))
        nxt = td["next"]
        reward = float(nxt["reward"])
        total += reward
        discounted += gamma**t * reward
        for key in REWARD_TERM_KEYS:
            terms[key] += float(nxt["reward_terms", key])
        if bool(nxt["done"]):
            return {"success": float(nxt["success"]), "path": float(nxt["flown_path_length"]), "return": total,
                    "discounted": discounted, **terms}
        td = step_mdp(td)
    raise RuntimeError("the episode did not end within max_steps")


def compare_run(run: Path, headings: int) -> tuple[str, list[dict[str, float]], list[dict[str, float]]]:
    """The run's map's name, and the policy's and hybrid A*'s episodes from ``headings`` evenly spaced initial
    headings on it (the policy flown as it was trained: inside the shield if it was trained in one)."""
    record = load_policy(run)
    spec = load_map(record.config.env.map)
    gamma = record.config.algo.gamma
    shield = flight.resolve_shield(None, record.config)
    actor = None
    learned, searched = [], []
    for i in range(headings):
        heading = 2 * math.pi * i / headings
        config = record.with_changes({"env.initial_heading": heading}).config
        env = UAVEnv(config.env.map, 1, seed=0, reward_terms=True, **config.env.env_fields())
        actor = actor or flight.load_actor(record, env)  # the same network for every heading
        policy = flight.flight_policy(actor, env, shield=shield)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            learned.append(fly(env, lambda td, t, policy=policy: policy(td), gamma))
        reference = reference_plan(spec, heading, env.config)  # memoised: every seed's run has the same headings
        if reference.success:
            rates = reference.yaw_rates

            def replay(td, t, rates=rates):
                return td.set("action", torch.tensor([[rates[min(t, len(rates) - 1)]]]))
            searched.append(fly(env, replay, gamma))
    return spec.name, learned, searched


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", type=Path, required=True, help="per-map run dirs (their best.pt)")
    parser.add_argument("--headings", type=int, default=8, help="initial headings k * 2π / H")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    by_map: dict[str, tuple[list, list]] = {}
    for run in args.runs:
        name, learned, searched = compare_run(run, args.headings)
        mine, theirs = by_map.setdefault(name, ([], []))
        mine.extend(learned)
        theirs.extend(searched)
    shown = ("r1", "r3", "distance", "collision")
    lines = ["| map | flown by | episodes | success % | path m | return | discounted return | "
             + " | ".join(f"Σ {key}" for key in shown) + " |", "|---" * (8 + len(shown) - 1) + "|"]
    for name, (learned, searched) in sorted(by_map.items()):
        for who, episodes in (("policy (best.pt)", learned), ("hybrid A* replayed", searched)):
            if not episodes:
                continue

            def mean(key: str, episodes: list = episodes) -> float:
                return statistics.mean(e[key] for e in episodes)
            lines.append(f"| {name} | {who} | {len(episodes)} | {100 * mean('success'):.0f} | {mean('path'):.1f} | "
                         f"{mean('return'):.2f} | {mean('discounted'):.2f} | "
                         + " | ".join(f"{mean(key):.2f}" for key in shown) + " |")
    body = (f"### The paper's reward scores the policy's path against hybrid A*'s, from {args.headings} headings per run\n\n"
            + "\n".join(lines))
    print(body)
    if not args.no_write:
        write_section("path-returns", body, path=PAGE)


if __name__ == "__main__":
    main()
