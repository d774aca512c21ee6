"""Hybrid A* flown as a policy: the classical rival inside the env's own loop, open loop or replanned.

A planned path is perfect only in the world it was planned in. Flown by the env, with wind, a body, a latency or a
map that differs from the planner's, the plan meets what the policy meets. :class:`PlannerPilot` writes ``action``
like any policy, so ``evaluation.run_episodes`` flies it and reports the same metrics:

- ``open_loop``: one search per episode from the first decision's pose; its yaw rates are replayed whatever happens
  (a plan flown without feedback).
- ``replan``: a new search from the current pose every ``every`` decisions (model-predictive control with the
  planner's nominal model; ``every=1``: every decision).
- ``sensed``: the classical rival of ``map_knowledge=sensed`` (issue #33), the D* Lite-style loop with the
  free-space assumption: search on the known map (``known_obstacles`` and ``known_cells`` of the tensordict, unknown
  cells free: :func:`uav_rl.planners.known_world.search_world`), fly the plan, and after each decision that marked a
  new cell test the rest of the plan against the known map with the env's swept test
  (:func:`~uav_rl.planners.known_world.first_blocked`); search anew from the current pose when it is blocked (or
  when the plan ran out short of the goal). On a full map (or ``sensing.prior=1``) it flies one plan, as
  ``open_loop``. The search plans for a body ``planner.sensed_margin`` m larger than the env's (room to turn when
  a surface is seen late), and for the body itself where that finds no path; a plan is tested for the body it was
  searched for.

On a sensed map (``env_config.sensed``) every mode searches on the known map; only ``sensed`` tests its plan as the
map grows.

When a search finds no path from a pose, the pilot keeps flying the rest of its previous plan (straight ahead once
that runs out) and counts a failure (``sensed``: and searches again once the known map has grown). The pilot keeps per-env plans, so it flies one batch at a time in order, and
it learns that an episode began from ``step_count == 0``.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from uav_rl.env import sensing
from uav_rl.env.config import EnvConfig
from uav_rl.env.known_map import world_rows
from uav_rl.env.maps import MapSpec
from uav_rl.env.world import World
from uav_rl.planners.hybrid_astar import PlannerConfig, PlanResult, plan, search_params
from uav_rl.planners.known_world import first_blocked, search_world

PILOT_MODES = ("open_loop", "replan", "sensed")


@dataclass
class PilotStats:
    """What the pilot's searches cost: every search, and those that found no path."""

    plan_times_s: list[float] = field(default_factory=list)
    """Wall time of each search, s (the first search of each episode included)."""
    replan_times_s: list[float] = field(default_factory=list)
    """Wall time of each search after an episode's first, s (``sensed``: from building the known map's boxes, through
    the test that found the plan blocked, to the new plan)."""
    check_times_s: list[float] = field(default_factory=list)
    """``sensed``: wall time of each test of a plan against a grown known map, s (its boxes built included)."""
    failures: int = 0
    """Searches that found no path from the pose they started at."""
    episodes: int = 0
    """Episodes begun (first decisions seen)."""

    def summary(self) -> dict[str, float | int | None]:
        """Searches, those after an episode's first (``replans``), the mean and max time of each kind, the failures."""
        times = self.plan_times_s
        return {
            "searches": len(times),
            "replans": len(times) - self.episodes,
            "plan_time_mean_s": _mean(times),
            "plan_time_max_s": round(max(times), 4) if times else None,
            "replan_time_mean_s": _mean(self.replan_times_s),
            "replan_time_max_s": round(max(self.replan_times_s), 4) if self.replan_times_s else None,
            "checks": len(self.check_times_s),
            "check_time_mean_s": _mean(self.check_times_s),
            "plan_failures": self.failures,
        }


def _mean(times: list[float]) -> float | None:
    return round(statistics.fmean(times), 4) if times else None


class PlannerPilot(TensorDictModuleBase):
    """Hybrid A*'s yaw rates as a policy for a batch of envs (see the module docstring); writes ``action``.

    Args:
        layout: the map env ``i`` flies (``UAVEnv.layout``): the planner's world (with ``sensed``: its start, goal
            and patrols; the obstacles are the known map's).
        env_config: the planner's model of the vehicle and the env (its nominal model: no disturbance); with
            ``sensed``, the env's ``map_knowledge`` and ``sensing`` (the known-occupancy grid's lattice).
        mode: ``open_loop``, ``replan`` or ``sensed``.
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
        self.sensed = env_config.sensed  # every search on the known map (mode sensed: tested as it grows)
        self.in_keys = ["position", "heading", "step_count"]
        if self.sensed:
            self.in_keys += ["world", "known_obstacles", "known_cells"]
        self.out_keys = ["action"]
        self.stats = PilotStats()
        # On a sensed map the search plans for a body grown by planner.sensed_margin, then for the body itself.
        margin = self.planner.sensed_margin if self.sensed else 0.0
        bodies = [env_config.uav_radius + margin, env_config.uav_radius] if margin else [env_config.uav_radius]
        self._models = [dataclasses.replace(env_config, uav_radius=radius) for radius in bodies]
        self._params = [search_params(model) for model in self._models]
        self._body: list[int] = []  # per env: which of the models its plan was searched with
        self._plans: list[PlanResult | None] = []  # per env: the plan being flown
        self._planned_at: list[int] = []  # per env: the decision its plan starts at
        self._ended: list[bool] = []  # per env: its episode is over (a batch keeps stepping finished envs)
        self._marked: list[int] = []  # per env (sensed): marked cells when its plan was last tested
        self._failed: list[bool] = []  # per env: its last search found no path
        # Per env (sensed): its known_obstacles and known_cells at the last decision it flew (what a figure draws).
        self.last_known: list[tuple[torch.Tensor, torch.Tensor] | None] = []

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        n = td.batch_size[0]
        if len(self._plans) != n:
            self._plans, self._planned_at, self._marked = [None] * n, [0] * n, [0] * n
            self._ended, self._failed, self.last_known, self._body = [False] * n, [False] * n, [None] * n, [0] * n
        positions = td.get("position").tolist()
        headings = td.get("heading").squeeze(-1).tolist()
        steps = td.get("step_count").squeeze(-1).tolist()
        done = td.get("done").squeeze(-1).tolist() if "done" in td.keys() else [False] * n
        marked = td.get("known_cells").flatten(1).sum(-1).tolist() if self.sensed else [0] * n
        actions = []
        for i in range(n):
            decision = int(steps[i])
            if decision == 0:
                self._plans[i], self._planned_at[i], self._ended[i] = None, 0, False
                self.stats.episodes += 1
            elif done[i]:
                self._ended[i] = True
            if self._ended[i]:
                actions.append(0.0)
                continue
            if decision == 0 or (self.mode == "replan" and decision - self._planned_at[i] >= self.every):
                self._search(i, positions[i], headings[i], decision, self._known(td, i) if self.sensed else None)
            elif self.sensed and self.mode == "sensed":
                self._follow(td, i, positions[i], headings[i], decision, int(marked[i]))
            self._marked[i] = int(marked[i])
            if self.sensed:
                self.last_known[i] = (td.get("known_obstacles")[i], td.get("known_cells")[i])
            rates = [] if self._plans[i] is None else self._plans[i].yaw_rates  # type: ignore[union-attr]
            ahead = decision - self._planned_at[i]
            actions.append(rates[ahead] if ahead < len(rates) else 0.0)
        td.set("action", torch.tensor(actions, dtype=td.get("position").dtype, device=td.device).unsqueeze(-1))
        return td

    def _known(self, td: TensorDictBase, i: int) -> World:
        """Env ``i``'s known world as the search meets it (:func:`search_world`), from where it is now."""
        world = world_rows(World.from_tensordict(td.get("world")), torch.tensor([i], device=td.device))
        grid = sensing.known_grid(world.bounds, self.env_config.sensing_resolution)
        return search_world(world, td.get("known_obstacles")[i], td.get("known_cells")[i], grid,
                            position=td.get("position")[i], uav_radius=self.env_config.uav_radius)

    def _follow(self, td: TensorDictBase, i: int, position: list[float], heading: float, decision: int,
                marked: int) -> None:
        """``sensed``, after the first decision: search anew when the plan ran out, or when the known map grew and
        the rest of the plan meets it (the free-space assumption: a plan only the new cells can block)."""
        current = self._plans[i]
        ahead = decision - self._planned_at[i]
        flying = current is not None and ahead < len(current.yaw_rates)
        if marked == self._marked[i] and (flying or self._failed[i]):  # nothing new to plan with
            return
        started = time.perf_counter()
        world = self._known(td, i)
        params = self._params[self._body[i]]  # the plan is tested for the body it was searched for
        blocked = current is None or first_blocked(current, ahead, self._planned_at[i], world, params) is not None
        self.stats.check_times_s.append(time.perf_counter() - started)
        if blocked or not flying:
            self._search(i, position, heading, decision, world, since=started)

    def _search(self, i: int, position: list[float], heading: float, decision: int, world: World | None, *,
                since: float | None = None) -> None:
        """A search from the pose of env ``i`` at ``decision`` (on ``world``, else its layout's); ``since``: when
        the work that led to it began (a replan's time counts its known map's boxes)."""
        started = time.perf_counter()
        for body, model in enumerate(self._models):  # the grown body first (sensed); the body itself if it fails
            result = plan(self.layout(i), initial_heading=heading, env_config=model, config=self.planner,
                          start=(position[0], position[1]), start_step=decision, world=world)
            if result.success:
                self._body[i] = body
                break
        finished = time.perf_counter()
        self.stats.plan_times_s.append(finished - started)
        if decision > 0:
            self.stats.replan_times_s.append(finished - (started if since is None else since))
        self._failed[i] = not result.success
        if result.success:
            self._plans[i], self._planned_at[i] = result, decision
        else:
            self.stats.failures += 1
