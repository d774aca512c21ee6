"""Hybrid A* flown as a policy: the classical rival inside the env's own loop, open loop or replanned.

A planned path is perfect only in the world it was planned in. Flown by the env, with wind, a body, a latency or a
map that differs from the planner's, the plan meets what the policy meets. :class:`PlannerPilot` writes ``action``
like any policy, so ``evaluation.run_episodes`` flies it and reports the same metrics:

- ``open_loop``: one search per episode from the first decision's pose; its yaw rates are replayed whatever happens
  (a plan flown without feedback).
- ``replan``: a new search from the current pose every ``every`` decisions (model-predictive control with the
  planner's nominal model; ``every=1``: every decision).

When a search finds no path from a pose, the pilot keeps flying the rest of its previous plan (straight ahead once
that runs out) and counts a failure. The pilot keeps per-env plans, so it flies one batch at a time in order, and
it learns that an episode began from ``step_count == 0``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from uav_rl.env.config import EnvConfig
from uav_rl.env.maps import MapSpec
from uav_rl.planners.hybrid_astar import PlannerConfig, plan

PILOT_MODES = ("open_loop", "replan")


@dataclass
class PilotStats:
    """What the pilot's searches cost: every search, and those that found no path."""

    plan_times_s: list[float] = field(default_factory=list)
    """Wall time of each search, s (the first search of each episode included)."""
    failures: int = 0
    """Searches that found no path from the pose they started at."""
    episodes: int = 0
    """Episodes begun (first decisions seen)."""

    def summary(self) -> dict[str, float | int | None]:
        """Searches per episode after the first (``replans``), their mean and max time, and the failures."""
        times = self.plan_times_s
        return {
            "searches": len(times),
            "replans": len(times) - self.episodes,
            "plan_time_mean_s": round(statistics.fmean(times), 4) if times else None,
            "plan_time_max_s": round(max(times), 4) if times else None,
            "plan_failures": self.failures,
        }


class PlannerPilot(TensorDictModuleBase):
    """Hybrid A*'s yaw rates as a policy for a batch of envs (see the module docstring); writes ``action``.

    Args:
        layout: the map env ``i`` flies (``UAVEnv.layout``): the planner's world.
        env_config: the planner's model of the vehicle and the env (its nominal model: no disturbance).
        mode: ``open_loop`` or ``replan``.
        every: decisions between searches with ``replan`` (>= 1).
        planner: the search's parameters.
    """

    def __init__(self, layout: Callable[[int], MapSpec], env_config: EnvConfig, *, mode: str = "replan",
                 every: int = 1, planner: PlannerConfig | None = None) -> None:
        super().__init__()
        if mode not in PILOT_MODES:
            raise ValueError(f"mode={mode!r}: must be one of {PILOT_MODES}")
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every={every!r}: must be an integer >= 1")
        self.layout, self.env_config, self.mode, self.every = layout, env_config, mode, every
        self.planner = planner or PlannerConfig()
        self.in_keys = ["position", "heading", "step_count"]
        self.out_keys = ["action"]
        self.stats = PilotStats()
        self._rates: list[list[float]] = []  # per env: the plan being flown
        self._planned_at: list[int] = []  # per env: the decision its plan starts at
        self._ended: list[bool] = []  # per env: its episode is over (a batch keeps stepping finished envs)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        n = td.batch_size[0]
        if len(self._rates) != n:
            self._rates, self._planned_at, self._ended = [[] for _ in range(n)], [0] * n, [False] * n
        positions = td.get("position").tolist()
        headings = td.get("heading").squeeze(-1).tolist()
        steps = td.get("step_count").squeeze(-1).tolist()
        done = td.get("done").squeeze(-1).tolist() if "done" in td.keys() else [False] * n
        actions = []
        for i in range(n):
            decision = int(steps[i])
            if decision == 0:
                self._rates[i], self._planned_at[i], self._ended[i] = [], 0, False
                self.stats.episodes += 1
            elif done[i]:
                self._ended[i] = True
            if self._ended[i]:
                actions.append(0.0)
                continue
            due = decision == 0 or (self.mode == "replan" and decision - self._planned_at[i] >= self.every)
            if due:
                self._search(i, positions[i], headings[i], decision)
            ahead = decision - self._planned_at[i]
            actions.append(self._rates[i][ahead] if ahead < len(self._rates[i]) else 0.0)
        td.set("action", torch.tensor(actions, dtype=td.get("position").dtype, device=td.device).unsqueeze(-1))
        return td

    def _search(self, i: int, position: list[float], heading: float, decision: int) -> None:
        started = time.perf_counter()
        result = plan(self.layout(i), initial_heading=heading, env_config=self.env_config, config=self.planner,
                      start=(position[0], position[1]), start_step=decision)
        self.stats.plan_times_s.append(time.perf_counter() - started)
        if result.success:
            self._rates[i], self._planned_at[i] = list(result.yaw_rates), decision
        else:
            self.stats.failures += 1
