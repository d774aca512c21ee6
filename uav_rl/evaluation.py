"""Deterministic evaluation episodes -> the metrics of the paper's Table 2, path optimality, and the
:class:`Evaluator` that evaluates a policy over training and keeps the best one (``checkpoints/best.pt``).

Used by the trainer, distil and the evaluation CLIs.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from uav_rl.checkpoint import PolicyCheckpoint, policy_from_state, save_policy
from uav_rl.env import UAVEnv
from uav_rl.env.maps import MapSpec
from uav_rl.env.sensing import discovered_share
from uav_rl.env.world import World
from uav_rl.planners.shield import SHIELDED_KEY


@dataclass
class EpisodeResults:
    """The finished episodes of an evaluation (:func:`run_episodes`), one entry each; ``trajectories`` and ``yaw_rates``
    hold the first ones only when the episodes were flown in several batches (the last batch's, listed first)."""

    success: torch.Tensor  # [E] bool
    collision: torch.Tensor
    out_of_bounds: torch.Tensor
    timeout: torch.Tensor
    episode_reward: torch.Tensor  # [E]
    path_length: torch.Tensor  # [E], m flown, the last decision up to where the goal circle was entered
    steps: torch.Tensor  # [E]
    mean_abs_omega: torch.Tensor  # [E], rad/s
    initial_heading: torch.Tensor  # [E], rad
    moving_collision: torch.Tensor | None = None  # [E] bool: the collision was with a moving obstacle
    min_separation: torch.Tensor | None = None  # [E]: least body clearance from a moving obstacle, m (inf: none)
    min_static_clearance: torch.Tensor | None = None  # [E]: least body clearance from a static obstacle, m (inf: none)
    decision_path_length: torch.Tensor | None = None  # [E]: whole decisions x speed x dt, m (the paper's count)
    trajectories: list[torch.Tensor] = field(default_factory=list)  # [T_e + 1, 2] each
    yaw_rates: list[torch.Tensor] = field(default_factory=list)  # [T_e] each, rad/s (clamped as flown)
    shielded: torch.Tensor | None = None  # [E]: decisions the shield changed (None: flown without one)
    discovered: torch.Tensor | None = None  # [E]: share of the map's obstacles known at the end (sensed maps only)
    known_maps: list[torch.Tensor] = field(default_factory=list)  # [X, Y] int16 each (sensed maps; kept as the
    # paths are): the decision at which each cell of the known-occupancy grid became known (0: the first scan), -1: never
    known_priors: list[torch.Tensor] = field(default_factory=list)  # [C + R] bool each (sensed maps; kept as the
    # paths are): the obstacles known before the flight (the prior share drawn for the episode)
    decision_time_s: float | None = None  # the policy's wall time (its shield included) per UAV-decision, s (batched)
    layout: MapSpec | None = None  # the layout env 0 flew (the first batch's): what a figure of its path draws, also
    # where the episodes were flown in another process (eval.background), whose env this one is not

    def metrics(self) -> dict[str, float | int | None]:
        """Table-2 metrics; path length and steps are means over successful episodes (None if none).

        ``path_length`` is the length flown up to the goal circle's edge; ``decision_path_length`` the paper's
        whole decisions x speed x dt. The clearances (the body's least distance to a surface per episode, m;
        ``env.uav_radius`` less than the centre's) are over every episode that met such an obstacle (a collision
        gives 0 for a static obstacle, the depth below 0 for a patrol): ``static_clearance_*`` from the static obstacles, ``patrol_clearance_*`` from the patrols (null
        without any; ``min_separation`` and ``mean_min_separation`` are its min and mean under their older names).
        """
        ok = self.success
        n = len(ok)

        def over_success(x: torch.Tensor) -> float | None:
            return float(x[ok].float().mean()) if ok.any() else None

        moving = self.moving_collision if self.moving_collision is not None else torch.zeros_like(self.collision)
        separation = self.min_separation if self.min_separation is not None else torch.full((n,), torch.inf)
        near = separation[torch.isfinite(separation)]  # episodes that met a moving obstacle at all
        decisions = self.decision_path_length if self.decision_path_length is not None else self.path_length
        static = self.min_static_clearance
        return {
            "episodes": n,
            "success_rate": float(ok.float().mean()),
            "collision_rate": float(self.collision.float().mean()),
            "moving_collision_rate": float(moving.float().mean()),
            "static_collision_rate": float((self.collision & ~moving).float().mean()),
            # per episode, the closest approach to a moving obstacle's surface (null on static maps)
            "min_separation": float(near.min()) if len(near) else None,
            "mean_min_separation": float(near.mean()) if len(near) else None,
            "out_of_bounds_rate": float(self.out_of_bounds.float().mean()),
            "timeout_rate": float(self.timeout.float().mean()),
            "average_reward": float(self.episode_reward.mean()),
            "path_length": over_success(self.path_length),
            "path_length_std": float(self.path_length[ok].std(correction=0)) if ok.any() else None,
            "decision_path_length": over_success(decisions),
            **clearance_summary("static_clearance", static[torch.isfinite(static)] if static is not None else None),
            **clearance_summary("patrol_clearance", near),
            "steps_to_goal": over_success(self.steps),
            "mean_abs_omega": float(self.mean_abs_omega.mean()),
            # flown with the lookahead shield: the share of decisions whose yaw rate it replaced
            **({"shield_rate": float(self.shielded.sum() / self.steps.sum().clamp(min=1))}
               if self.shielded is not None else {}),
            # sensed maps: the mean share of the obstacles known (a priori or seen) when the episode ended
            **({"discovered": float(self.discovered.mean())} if self.discovered is not None else {}),
        }


CLEARANCE_KEYS = tuple(f"{obstacle}_clearance_{stat}" for obstacle in ("static", "patrol") for stat in ("mean", "p5", "min"))
"""The clearance metrics of :meth:`EpisodeResults.metrics`, m."""


def clearance_summary(name: str, clearance: torch.Tensor | None) -> dict[str, float | None]:
    """``{name}_mean``, ``{name}_p5`` (the 5th percentile, linear between ranks) and ``{name}_min`` of per-episode
    clearances ``[E]`` m (None each when there are none)."""
    if clearance is None or not len(clearance):
        return {f"{name}_mean": None, f"{name}_p5": None, f"{name}_min": None}
    values = clearance.double()
    return {f"{name}_mean": float(values.mean()), f"{name}_p5": float(torch.quantile(values, 0.05)),
            f"{name}_min": float(values.min())}


def better(metrics: dict[str, Any], best: dict[str, Any] | None) -> bool:
    """Whether evaluation ``metrics`` beat ``best`` (None: nothing yet): higher success wins; at equal success, the
    shorter mean path (RL Zoo's EvalCallback keeps the best too). What ``checkpoints/best.pt`` is chosen by.

    The path compared is the whole-decision one (``decision_path_length``; an older record's ``path_length`` is
    that): the choice stays the one made before the flown length was reported."""
    if best is None or metrics["success_rate"] > best["success_rate"]:
        return True
    mine, theirs = _decision_path(metrics), _decision_path(best)
    if metrics["success_rate"] < best["success_rate"] or mine is None:
        return False
    return theirs is None or mine < theirs


def _decision_path(metrics: dict[str, Any]) -> float | None:
    path: float | None = metrics.get("decision_path_length", metrics["path_length"])
    return path


class Evaluator:
    """Evaluations of one policy over a run: the same deterministic episodes each time, their history, the first
    that reaches ``target_success``, and the best (:func:`better`), written to ``best_path`` when it improves.

    ``record(metrics)`` makes the policy record best.pt holds, from the policy as it is when it improved;
    ``episodes``: how many each evaluation flies, in batches of ``env.num_envs`` (default: one batch).
    """

    def __init__(self, env: UAVEnv, policy: TensorDictModuleBase, *, seed: int, target_success: float,
                 best_path: Path, record: Callable[[dict[str, Any]], PolicyCheckpoint],
                 episodes: int | None = None) -> None:
        self.env, self.policy, self.seed, self.target_success = env, policy, seed, target_success
        self.episodes = episodes
        self.best_path, self.record = best_path, record
        self.history: list[dict[str, Any]] = []
        self.frames_to_target: int | None = None
        self.best: dict[str, Any] | None = None  # the evaluation best.pt holds (success, then shorter path)
        self.best_policy: PolicyCheckpoint | None = None  # best.pt, kept for a resumed run's new run dir
        self.last_episodes: EpisodeResults | None = None

    def __call__(self, frames: int, wall_time_s: float) -> dict[str, Any]:
        """Evaluate the policy as it is now, at ``frames``; the metrics as ``eval/*`` log entries."""
        results = evaluation_episodes(self.env, self.policy, seed=self.seed, episodes=self.episodes)
        return self.add(frames, wall_time_s, results, self.record)

    def add(self, frames: int, wall_time_s: float, results: EpisodeResults,
            record: Callable[[dict[str, Any]], PolicyCheckpoint]) -> dict[str, Any]:
        """Book ``results``, the evaluation of the policy at ``frames`` (``wall_time_s`` seconds trained): history,
        frames_to_target, and best.pt, made by ``record(metrics)`` from that policy, when it beats the best so far.
        Evaluations are booked in the order of their frames. The metrics as ``eval/*`` log entries."""
        self.last_episodes = results
        metrics = results.metrics()
        self.history.append({"frames": frames, "wall_time_s": round(wall_time_s, 2), **metrics})
        if self.frames_to_target is None and metrics["success_rate"] >= self.target_success:
            self.frames_to_target = frames
        if better(metrics, self.best):
            self.best = {"frames": frames, **metrics}
            self.best_policy = record(self.best)
            save_policy(self.best_path, self.best_policy)
        return {f"eval/{k}": v for k, v in metrics.items() if v is not None}

    def state_dict(self) -> dict[str, Any]:
        """What a resume needs (the keys of last.pt they have always had)."""
        return {"history": self.history, "frames_to_target": self.frames_to_target, "best": self.best,
                "best_policy": None if self.best_policy is None else self.best_policy.state()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`; best.pt is written again into this run's dir (a resume makes a new one)."""
        self.history, self.frames_to_target = state["history"], state["frames_to_target"]
        self.best, best_policy = state.get("best"), state.get("best_policy")
        self.best_policy = None if best_policy is None else policy_from_state(best_policy, label="last.pt best_policy")
        if self.best_policy is not None:
            save_policy(self.best_path, self.best_policy)


def evaluation_episodes(env: UAVEnv, policy: TensorDictModuleBase, *, seed: int,
                        episodes: int | None) -> EpisodeResults:
    """One evaluation: ``episodes`` deterministic episodes of ``policy`` on ``env`` re-seeded with ``seed``.

    Re-seeded every time: each evaluation flies the same initial headings (and random layouts), so evaluations are
    comparable over training, a resumed run evaluates as the uninterrupted one, and an evaluation flown in another
    process (``eval.background``) is the one flown here.
    """
    env.set_seed(seed)
    return run_episodes(env, policy, episodes=episodes)


@torch.no_grad()
def run_episodes(env: UAVEnv, policy: TensorDictModuleBase, *, episodes: int | None = None,
                 deterministic: bool = True) -> EpisodeResults:
    """Fly ``episodes`` episodes (default ``env.num_envs``), one in each env of a batch, batch after batch, and gather
    the outcomes: memory holds one batch's flight and a few numbers per episode, however many episodes.

    Each batch starts from a fresh reset; envs that finish early keep stepping until the slowest is done, and only
    their first episode counts (a last, partial batch counts its first envs). Over several batches the paths and yaw
    rates kept are the last batch's (whose layouts the env still holds: ``env.layout(i)`` is episode i's), and that
    batch's episodes come first in the results, so that ``trajectories[i]`` is episode ``i``'s.
    """
    total = env.num_envs if episodes is None else episodes
    if total < 1:
        raise ValueError(f"episodes={total}: must be >= 1")
    exploration = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    sizes = [min(env.num_envs, total - start) for start in range(0, total, env.num_envs)]
    batches = [_fly_batch(env, policy, exploration, count=size, paths=i == len(sizes) - 1)
               for i, size in enumerate(sizes)]
    return batches[0] if len(batches) == 1 else _merged([batches[-1], *batches[:-1]])


def _fly_batch(env: UAVEnv, policy: TensorDictModuleBase, exploration: ExplorationType, *, count: int,
               paths: bool) -> EpisodeResults:
    """One episode in each env from a fresh reset; the first ``count`` envs' outcomes (their paths if ``paths``)."""
    n, max_steps = env.num_envs, env.config.max_steps
    td = env.reset()
    finished = torch.zeros(n, dtype=torch.bool, device=env.device)
    keys = ("success", "collision", "out_of_bounds", "moving_collision", "truncated", "path_length",
            "flown_path_length", "step_count")
    final = {key: torch.zeros_like(td[key].squeeze(-1)) for key in keys}
    separation = torch.full((n,), torch.inf, device=env.device)
    static = torch.full((n,), torch.inf, device=env.device) if "static_separation" in td.keys() else None
    episode_reward = torch.zeros(n, device=env.device)
    abs_omega = torch.zeros(n, device=env.device)
    shielded = None
    initial_heading = td["heading"].squeeze(-1).clone()
    positions = [td["position"].clone()]
    omegas = []
    sensed = "seen_obstacles" in td.keys()
    known = torch.full(td["known_cells"].shape, -1, dtype=torch.int16, device=env.device) if sensed and paths else None
    priors = td["known_obstacles"].clone() if known is not None else None
    if known is not None:
        known[td["known_cells"]] = 0
    discovered = torch.zeros(n, device=env.device) if sensed else None
    deciding, decisions = 0.0, 0
    with set_exploration_type(exploration):
        for decision in range(max_steps):
            started = time.perf_counter()
            td = policy(td)
            deciding += time.perf_counter() - started
            decisions += int((~finished).sum())
            td = env.step(td)
            nxt = td["next"]
            live = ~finished
            episode_reward += torch.where(live, nxt["reward"].squeeze(-1), 0.0)
            omega = td["action"].clamp(-env.config.omega_max, env.config.omega_max).squeeze(-1)
            abs_omega += torch.where(live, omega.abs(), 0.0)
            if paths:  # only the batch whose paths are kept stores them
                omegas.append(omega)
                positions.append(torch.where(live[:, None], nxt["position"], positions[-1]))
            if SHIELDED_KEY in td.keys():
                vetoed = td[SHIELDED_KEY].squeeze(-1) & live
                shielded = vetoed.long() if shielded is None else shielded + vetoed
            separation = torch.where(live, torch.minimum(separation, nxt["moving_separation"].squeeze(-1)), separation)
            if static is not None:
                static = torch.where(live, torch.minimum(static, nxt["static_separation"].squeeze(-1)), static)
            done_now = nxt["done"].squeeze(-1) & live
            for key in keys:
                final[key] = torch.where(done_now, nxt[key].squeeze(-1), final[key])
            if discovered is not None:
                share = discovered_share(nxt["seen_obstacles"], World.from_tensordict(nxt["world"])).squeeze(-1)
                discovered = torch.where(done_now, share, discovered)
            if known is not None:  # the cells the decision's scan marked, in the episodes still flying
                known[nxt["known_cells"] & (known < 0) & live[:, None, None]] = decision + 1
            finished |= done_now
            if bool(finished.all()):
                break
            td = step_mdp(td)
    steps = final["step_count"].clamp(min=1)
    trajectories, yaw_rates = [], []
    if paths:
        path = torch.stack(positions, dim=1)  # [n, T + 1, 2]
        trajectories = [path[i, : int(final["step_count"][i]) + 1].cpu() for i in range(count)]
        flown = torch.stack(omegas, dim=1).cpu()  # [n, T]
        yaw_rates = [flown[i, : int(final["step_count"][i])] for i in range(count)]

    def first(x: torch.Tensor) -> torch.Tensor:
        return (x if count == n else x[:count]).cpu()

    return EpisodeResults(
        success=first(final["success"]),
        collision=first(final["collision"]),
        out_of_bounds=first(final["out_of_bounds"]),
        timeout=first(final["truncated"]),
        moving_collision=first(final["moving_collision"]),
        min_separation=first(separation),
        min_static_clearance=first(static) if static is not None else None,
        episode_reward=first(episode_reward),
        path_length=first(final["flown_path_length"]),
        decision_path_length=first(final["path_length"]),
        steps=first(final["step_count"]),
        mean_abs_omega=first(abs_omega / steps),
        initial_heading=first(initial_heading),
        trajectories=trajectories,
        yaw_rates=yaw_rates,
        shielded=first(shielded) if shielded is not None else None,
        discovered=first(discovered) if discovered is not None else None,
        known_maps=[known[i].cpu() for i in range(count)] if known is not None else [],
        known_priors=[priors[i].cpu() for i in range(count)] if priors is not None else [],
        decision_time_s=deciding / max(decisions, 1),
        layout=env.layout(0),
    )


def _merged(batches: list[EpisodeResults]) -> EpisodeResults:
    """The episodes of ``batches`` in one :class:`EpisodeResults`, in order (the paths are the first batch's)."""
    def cat(name: str) -> torch.Tensor | None:
        parts = [getattr(b, name) for b in batches]
        return None if any(p is None for p in parts) else torch.cat(parts)

    kept = ("trajectories", "yaw_rates", "known_maps", "known_priors", "decision_time_s", "layout")
    tensors = {f.name: cat(f.name) for f in dataclasses.fields(EpisodeResults) if f.name not in kept}
    timed = [b.decision_time_s for b in batches if b.decision_time_s is not None]
    return EpisodeResults(**tensors, trajectories=batches[0].trajectories, yaw_rates=batches[0].yaw_rates,
                          known_maps=batches[0].known_maps, known_priors=batches[0].known_priors,
                          decision_time_s=sum(timed) / len(timed) if timed else None, layout=batches[0].layout)


def flown_inside(metrics: dict[str, Any]) -> str:
    """What the policy of ``metrics`` was flown inside: the lookahead shield, or the refiner (with its slack)."""
    if "refine_slack" in metrics:
        return f"refiner (slack {metrics['refine_slack']:g} m)"
    return "lookahead shield"


def markdown_metrics(metrics: dict[str, Any]) -> str:
    """A Table-2-style markdown table of one evaluation."""
    def fmt(value: Any, digits: int = 2) -> str:
        return "–" if value is None else f"{value:.{digits}f}"

    return "\n".join([
        "| algorithm | map | episodes | average reward | path length (m) | success (%) | collision (%) | "
        "out of bounds (%) | timeout (%) | mean abs ω (rad/s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| {metrics['algo']} | {metrics['env']} | {metrics['episodes']} | {fmt(metrics['average_reward'])} | "
        f"{fmt(metrics['path_length'])} ± {fmt(metrics['path_length_std'])} | {100 * metrics['success_rate']:.1f} | "
        f"{100 * metrics['collision_rate']:.1f} | {100 * metrics['out_of_bounds_rate']:.1f} | "
        f"{100 * metrics['timeout_rate']:.1f} | {fmt(metrics['mean_abs_omega'], 3)} |",
        *([f"\nmoving obstacles: {100 * metrics['moving_collision_rate']:.1f} % of episodes hit one "
           f"(static: {100 * metrics['static_collision_rate']:.1f} %); closest approach {fmt(metrics['min_separation'], 1)} m, "
           f"mean per episode {fmt(metrics['mean_min_separation'], 1)} m"] if metrics.get("min_separation") is not None else []),
        *([f"\nclearance per episode (m): {clearance_line(metrics)}"] if clearance_line(metrics) else []),
        *([f"path length in whole decisions (the paper's count): {fmt(metrics['decision_path_length'], 1)} m"]
          if metrics.get("decision_path_length") is not None else []),
        *([f"\npath / lower bound ({fmt(metrics['path_length_lower_bound'], 1)} m): "
           f"{fmt(metrics['path_ratio_lower_bound'], 3)}"] if "path_length_lower_bound" in metrics else []),
        *([f"path / hybrid A* from the same heading: {fmt(metrics['path_ratio_planner'], 3)} "
           f"({metrics['planner_failures']} plans failed)"] if "path_ratio_planner" in metrics else []),
        *([f"inside the {flown_inside(metrics)}: it changed {100 * metrics['shield_rate']:.2f} % of the decisions"]
          if "shield_rate" in metrics else []),
    ])


def clearance_line(metrics: dict[str, Any]) -> str:
    """The clearances of ``metrics`` in one line: mean / 5th percentile / min, static and patrols ("" without any)."""
    parts = []
    for name, label in (("static_clearance", "static obstacles"), ("patrol_clearance", "patrols")):
        if metrics.get(f"{name}_min") is not None:
            parts.append(f"{label} {metrics[f'{name}_mean']:.2f} / {metrics[f'{name}_p5']:.2f} / "
                         f"{metrics[f'{name}_min']:.2f}")
    return "; ".join(parts) + " (mean / 5th percentile / min)" if parts else ""
