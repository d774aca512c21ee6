"""``UAVEnv``: the paper's UAV world as a batched TorchRL ``EnvBase``.

Everything ``_step`` integrates travels in the tensordict: the UAV state (position, heading, step_count,
path_length) and the episode's ``world`` (obstacles, goal, bounds and the moving obstacles' patrols, which
move with the episode clock ``step_count * dt``). The env holds the :class:`~uav_rl.env.layouts.LayoutSource`
(where new worlds come from, and the geodesic fields of the worlds in flight) and the seeded generator; both
are saved by ``state_dict()``. Physics, geometry and reward are the pure functions of the sibling modules.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase
from torchrl.envs.utils import make_composite_from_td

from uav_rl.env.config import EnvConfig
from uav_rl.env.disturbance import (
    MEASURED_DRIFT,
    Disturbance,
    draw_decision,
    draw_rays,
    draw_wind,
    drift_observation,
)
from uav_rl.env.dynamics import TWO_PI, wrap_heading
from uav_rl.env.known_map import KnownMap, world_rows
from uav_rl.env.layouts import LayoutSource, layout_source
from uav_rl.env.maps import MapSpec, load_map
from uav_rl.env.reward import RewardTerms
from uav_rl.env.step import MOVING_FEATURES, StepParams, UAVState, World, advance_world, observe, transition

INFO_KEYS = ("success", "collision", "out_of_bounds", "moving_collision")
REWARD_TERM_KEYS = RewardTerms._fields


class UAVEnv(EnvBase):
    """A batch of ``num_envs`` UAVs, each flying its own episode on its own copy of the map.

    Args:
        map: a built-in name (``simple``, ``mixed``, ``dense``, ``mixed_moving``, ``dense_moving``, ``random``),
            a YAML path, a dict in the map format (docs/ARCHITECTURE.md, "The map format"; with an optional
            ``moving`` list of patrols), or a :class:`~uav_rl.env.maps.MapSpec`.
        num_envs: batch size N.
        seed: seed of the env's generator (initial headings, random maps); ``None`` draws one.
        device: torch device of every tensor.
        reward_terms: also write each reward term under ``("reward_terms", name)`` for logging.
        clearance: also write ``static_separation``, the body's least clearance from the static obstacles during
            each step (what the evaluators report; it costs a few % of a step, so training leaves it off).

        config: an :class:`EnvConfig`; keyword ``params`` override its fields.
        **params: :class:`EnvConfig` fields (``speed``, ``dt``, ``observation``, ``reward={...}``, ...).

    Raises:
        ValueError: an unknown parameter or a value outside its allowed range (the message names it).
        uav_rl.env.maps.MapError: an invalid map.

    Note:
        The tensordict carries, besides TorchRL's keys and the UAV state: ``world`` (the episode's obstacles,
        goal, bounds and patrols), ``moving_collision`` (the collision was with a patrol),
        ``moving_separation`` and, with ``clearance``, ``static_separation`` (the body's least clearance from a
        patrol's, a static obstacle's surface during the step, m; inf without any), ``path_length`` (whole decisions
        flown x speed x dt, the paper's count) and ``flown_path_length`` (the same, but the last decision counted only
        up to where the goal circle was entered). With ``disturbance.wind > 0`` it carries the episode's steady
        ``wind [N, 2]`` (m/s), with a wind or gusts the wind as the vehicle measures it along its track,
        ``measured_drift [N, 2]`` (m/s: :data:`~uav_rl.env.disturbance.MEASURED_DRIFT`), with ``disturbance.delay=d
        > 0`` the commands not yet flown, ``action_queue [N, d]`` (docs/guide/disturbances.md). ``state_dict()`` holds
        the generator and the layout pool (an exact resume with the collector's tensordict).

        TorchRL's own ``compile=`` keyword (handled by ``EnvBase``'s metaclass) compiles
        ``step_and_maybe_reset`` with ``torch.compile``: ``UAVEnv("dense", 1024, compile={"warmup": 4})``
        fuses the transition and the partial resets (faster rollouts, see docs/PERFORMANCE.md) at the
        price of tens of seconds of compilation on first use.
    """

    batch_locked = True

    def __init__(
        self,
        map: str | Path | dict[str, Any] | MapSpec = "mixed",
        num_envs: int = 1,
        *,
        seed: int | None = None,
        device: torch.device | str = "cpu",
        reward_terms: bool = False,
        clearance: bool = False,
        config: EnvConfig | None = None,
        **params: Any,
    ) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be an integer >= 1")
        if config is None:
            config = EnvConfig.from_kwargs(params)
        elif params:
            # Through from_kwargs rather than dataclasses.replace, so an unknown name is a ValueError that
            # lists the allowed ones (replace raises a bare TypeError).
            fields = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
            config = EnvConfig.from_kwargs({**fields, **params})
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.config = config
        self.num_envs = num_envs
        self.write_reward_terms = reward_terms
        self.write_clearance = clearance
        layout = load_map(map)
        self.layout_source: LayoutSource = layout_source(layout, config, num_envs, self.device)
        self.is_random = self.layout_source.is_random
        if config.curriculum.enabled and not self.is_random:
            raise ValueError(f"curriculum.enabled=true: needs map='random' (it raises the random maps' obstacle "
                             f"counts), not map={self.layout_source.spec.name!r}")
        self._curriculum = self.layout_source.curriculum if config.curriculum.enabled else None  # what _step counts
        self.map_spec = self.layout_source.spec
        # map_knowledge=sensed: what each UAV knows, and the fields marched from it (the observation's and shaping's).
        self.known_map = KnownMap(config, self.layout_source, num_envs, self.device) if config.sensed else None
        self._params = StepParams.of(config, self.device, self._field(), clearance=clearance)
        disturbance = config.disturbance
        # Each decision draws only when a knob asks (the default env steps and draws as before the knobs).
        self._draws = disturbance.drifts or disturbance.perturbs_rays
        self._make_specs()
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_().item())
        self.set_seed(seed)

    def _field(self) -> Any:
        """The geodesic field the observation and the shaping read: the known maps' (sensed) or the layouts'."""
        return self.known_map.field if self.known_map is not None else self.layout_source.field

    def compile(self, **kwargs: Any) -> UAVEnv:
        """TorchRL's ``EnvBase.compile`` (``torch.compile`` of ``step_and_maybe_reset``); fixed maps only."""
        if self.is_random:
            raise ValueError(
                "compile: not supported with map='random' (inductor fails to compile the layout generator's "
                "data-dependent resets); use the eager env"
            )
        compiled: UAVEnv = super().compile(**kwargs)  # EnvBase.compile returns self
        return compiled

    # ------------------------------------------------------------------ layout

    def layout(self, index: int = 0) -> MapSpec:
        """The map env ``index`` is flying now (for plotting and planners)."""
        return self.layout_source.layout(index)

    # ------------------------------------------------------------------ specs

    @property
    def curriculum_level(self) -> float:
        """The obstacle-count level of ``env.curriculum`` (1: the full ``env.random`` ranges)."""
        curriculum = self.layout_source.curriculum
        return 1.0 if curriculum is None else curriculum.level

    @property
    def observation_size(self) -> int:
        cfg = self.config
        if cfg.observation in ("sensor", "sensor_geodesic"):
            geodesic = 3 + max(cfg.geodesic.patch**2 - 1, 0) if cfg.observation == "sensor_geodesic" else 0
            drift = 2 if cfg.observe_drift else 0
            return 5 + cfg.n_rays + geodesic + MOVING_FEATURES * cfg.observed_moving + drift
        world = World.from_tensordict(self.layout_source.blank())
        circles, rectangles = world.circles.shape[1], world.rectangles.shape[1]
        return 5 + 3 * circles + 4 * rectangles + 5 * world.moving.slots + 3

    def _make_specs(self) -> None:
        n, dev = self.batch_size, self.device
        flag = {"n": 2, "shape": (*n, 1), "dtype": torch.bool, "device": dev}
        observation = {
            "observation": Unbounded((*n, self.observation_size), device=dev),
            "position": Unbounded((*n, 2), device=dev),
            "heading": Unbounded((*n, 1), device=dev),
            "step_count": Unbounded((*n, 1), dtype=torch.int64, device=dev),
            "path_length": Unbounded((*n, 1), device=dev),
            "flown_path_length": Unbounded((*n, 1), device=dev),
            "moving_separation": Unbounded((*n, 1), device=dev),
            "world": make_composite_from_td(self.layout_source.blank()),
            **{key: Categorical(**flag) for key in INFO_KEYS},
        }
        disturbance = self.config.disturbance
        if disturbance.wind > 0:
            observation["wind"] = Unbounded((*n, 2), device=dev)
        if disturbance.drifts:
            observation[MEASURED_DRIFT] = Unbounded((*n, 2), device=dev)
        if disturbance.delay:
            observation["action_queue"] = Unbounded((*n, disturbance.delay), device=dev)
        if self.write_clearance:
            observation["static_separation"] = Unbounded((*n, 1), device=dev)
        if self.known_map is not None:
            observation.update(self.known_map.specs())
        if self.write_reward_terms:
            observation["reward_terms"] = Composite(
                {key: Unbounded((*n, 1), device=dev) for key in REWARD_TERM_KEYS}, shape=n, device=dev
            )
        self.observation_spec = Composite(observation, shape=n, device=dev)
        omega = self.config.omega_max
        self.action_spec = Bounded(-omega, omega, (*n, 1), device=dev)
        self.reward_spec = Unbounded((*n, 1), device=dev)
        self.done_spec = Composite(
            {key: Categorical(**flag) for key in ("done", "terminated", "truncated")}, shape=n, device=dev
        )

    # ------------------------------------------------------------------ seeding

    def _set_seed(self, seed: int | None) -> None:
        if seed is None:  # as at construction: a fresh random seed, not a fixed one
            seed = int(torch.empty((), dtype=torch.int64).random_().item())
        self._generator = torch.Generator(device=self.device)
        self._generator.manual_seed(int(seed))
        # A new seed means a new sequence of random layouts: drop what the old one generated.
        self.layout_source.reseed()

    def get_extra_state(self) -> dict[str, Any]:
        """What ``state_dict()`` holds beyond tensors: the generator and the layout source (pool, worlds in
        flight). With the collector's tensordict (the episodes in flight) this is an exact resume."""
        state = {"generator": self._generator.get_state(), "layouts": self.layout_source.state_dict()}
        if self.known_map is not None:
            state["known_map"] = self.known_map.state_dict()
        return state

    def set_extra_state(self, state: dict[str, Any]) -> None:
        self._generator.set_state(state["generator"])
        self.layout_source.load_state_dict(state["layouts"])
        if self.known_map is not None:
            self.known_map.load_state_dict(state.get("known_map", {}))
        self._params = self._params._replace(field=self._field())

    # ------------------------------------------------------------------ reset / step

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        n, dev, cfg = self.num_envs, self.device, self.config
        index: torch.Tensor | None = None  # the envs being reset; None: all
        if tensordict is not None and "_reset" in tensordict.keys():
            # Only the reset rows are observed: faster eager, and compiled too (a graph break, but observing
            # every row inside the graph measured 330k / 189k steps/s against 363k / 246k, dense paper / sensor).
            index = tensordict.get("_reset").reshape(n).nonzero().squeeze(-1)
        if self.layout_source.is_random and (index is None or index.numel()):
            self.layout_source.reset(torch.arange(n, device=dev) if index is None else index, self._generator)
        world_td = self.layout_source.blank()
        if cfg.initial_heading is None:
            heading = torch.rand(n, 1, generator=self._generator, device=dev) * TWO_PI
        else:
            # Wrapped in float64 first (precise for large angles), then again after the cast to float32.
            wrapped = math.remainder(cfg.initial_heading, TWO_PI) % TWO_PI
            heading = wrap_heading(torch.full((n, 1), wrapped, device=dev))
        position = torch.tensor([self.map_spec.start], device=dev).expand(n, 2).clone()
        step_count = torch.zeros(n, 1, dtype=torch.int64, device=dev)
        disturbance = cfg.disturbance
        wind = draw_wind(disturbance, n, self._generator, dev)  # drawn for every row, as the headings are
        rays = draw_rays(disturbance, n, cfg.n_rays, self._generator, dev) if disturbance.perturbs_rays else None
        known: dict[str, torch.Tensor] = {}
        if self.known_map is not None:  # the prior and the first scan, and the field marched from them
            rows = torch.arange(n, device=dev) if index is None else index
            known = self.known_map.reset(rows, world_rows(World.from_tensordict(world_td), rows), position[rows],
                                         heading[rows], self._generator)
        observation = self._observe_reset(index, position, heading, step_count, world_td, rays)
        false = torch.zeros(n, 1, dtype=torch.bool, device=dev)
        out: dict[str, Any] = {
            "position": position,
            "heading": heading,
            "step_count": step_count,
            "path_length": torch.zeros(n, 1, device=dev),
            "flown_path_length": torch.zeros(n, 1, device=dev),
            "moving_separation": torch.full((n, 1), math.inf, device=dev),
            "observation": observation,
            "world": world_td,
            "done": false,
            "terminated": false.clone(),
            "truncated": false.clone(),
            **{key: false.clone() for key in INFO_KEYS},
            **known,
        }
        if self.write_clearance:
            out["static_separation"] = torch.full((n, 1), math.inf, device=dev)
        if self.write_reward_terms:
            out["reward_terms"] = {key: torch.zeros(n, 1, device=dev) for key in REWARD_TERM_KEYS}
        if wind is not None:
            out["wind"] = wind
        if disturbance.drifts:
            out[MEASURED_DRIFT] = torch.zeros(n, 2, device=dev)  # nothing flown yet: nothing measured
        if cfg.observe_drift:
            out["observation"] = torch.cat([observation, drift_observation(None, heading, cfg.speed)], dim=-1)
        if disturbance.delay:
            out["action_queue"] = torch.zeros(n, disturbance.delay, device=dev)  # the first decisions fly straight
        return TensorDict(out, batch_size=self.batch_size, device=dev)

    def _observe_reset(self, index: torch.Tensor | None, position: torch.Tensor, heading: torch.Tensor,
                       step_count: torch.Tensor, world_td: TensorDictBase,
                       rays: Disturbance | None = None) -> torch.Tensor:
        """The first observation of the envs being reset (``index``; None: all), its beams perturbed by ``rays``
        (``[N, K]`` entries); the other rows are zeros (TorchRL keeps their own)."""
        n = self.num_envs
        if index is None or index.numel() == n:
            world = World.from_tensordict(world_td)
            uav = UAVState(position, heading, step_count)
            return observe(uav, world, advance_world(world, step_count.to(position.dtype)), self._params,
                           disturbance=rays)
        params = self._params
        if params.field is not None and params.field.distance.shape[0] == n:  # one field per env
            field = params.field
            origin = field.origin[index] if field.origin.shape[0] == n else field.origin
            params = params._replace(field=field._replace(distance=field.distance[index], origin=origin))
        world = self.layout_source.worlds(index)
        uav = UAVState(position[index], heading[index], step_count[index])
        if rays is not None:
            rays = Disturbance(*(None if t is None else t[index] for t in rays))
        rows = observe(uav, world, advance_world(world, uav.step_count.to(position.dtype)), params, disturbance=rays)
        return rows.new_zeros(n, rows.shape[-1]).index_copy_(0, index, rows)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        cfg = self.config
        action = tensordict.get("action")
        # Checked on the CPU only: on a GPU the check would stall every step on a host sync (a NaN action there
        # shows as a non-finite loss, which the trainer refuses).
        if action.device.type == "cpu" and not bool(torch.isfinite(action).all()):
            raise ValueError(f"UAVEnv.step: the action holds NaN or Inf ({action.flatten()[:8].tolist()} ...)")
        world_td = tensordict.get("world")
        uav = UAVState(tensordict.get("position"), tensordict.get("heading"), tensordict.get("step_count"))
        disturbance = cfg.disturbance
        flown, queue = action, None
        if disturbance.delay:  # the command latency: fly the oldest command queued, queue the new one
            queue = tensordict.get("action_queue")
            flown, queue = queue[:, :1], torch.cat([queue[:, 1:], action.to(queue.dtype)], dim=1)
        drawn = None
        if self._draws:
            drawn = draw_decision(disturbance, tensordict.get("wind", None), self.num_envs, cfg.n_rays,
                                  self._generator, self.device)
        world = World.from_tensordict(world_td)
        result = transition(uav, world, flown, self._params, drawn)
        decisions = result.uav.step_count
        observation, known = result.observation, dict[str, torch.Tensor]()
        if self.known_map is not None:  # the new scan marked; a field it made stale is marched, and observed anew
            known, remarched = self.known_map.step(tensordict, world, result.uav.position, result.uav.heading)
            if remarched.numel():
                again = self._observe_reset(remarched, result.uav.position, result.uav.heading, decisions, world_td,
                                            drawn)
                rows = torch.zeros(self.num_envs, 1, dtype=torch.bool, device=self.device)
                rows[remarched] = True
                observation = torch.where(rows, again, observation)
        terminated = result.success | result.collision | result.out_of_bounds
        truncated = (decisions >= cfg.max_steps) & ~terminated
        out: dict[str, Any] = {
            "position": result.uav.position,
            "heading": result.uav.heading,
            "step_count": decisions,
            "path_length": tensordict.get("path_length") + cfg.speed * cfg.dt,  # whole decisions (the paper's)
            "flown_path_length": tensordict.get("flown_path_length") + result.flown_length,  # up to the goal's edge
            "moving_separation": result.moving_separation,
            "observation": observation,
            "world": world_td,
            "reward": result.terms.total,
            "done": terminated | truncated,
            "terminated": terminated,
            "truncated": truncated,
            "success": result.success,
            "collision": result.collision,
            "out_of_bounds": result.out_of_bounds,
            "moving_collision": result.moving_collision,
            **known,
        }
        if result.static_separation is not None:
            out["static_separation"] = result.static_separation
        if self.write_reward_terms:
            out["reward_terms"] = result.terms._asdict()
        if disturbance.wind > 0:
            out["wind"] = tensordict.get("wind")
        if drawn is not None and drawn.drift is not None:
            # What the vehicle measures of the wind: each decision's displacement less the nominal model's, over dt,
            # is the drift flown exactly (eq. 15 plus a constant drift: dynamics.integrate); their running mean over
            # the episode is its estimate of the steady wind (the gusts, of uniform direction, average out).
            measured = tensordict.get(MEASURED_DRIFT)
            out[MEASURED_DRIFT] = measured + (drawn.drift - measured) / decisions.to(measured.dtype)
        if cfg.observe_drift:
            out["observation"] = torch.cat(
                [observation, drift_observation(out.get(MEASURED_DRIFT), result.uav.heading, cfg.speed)], dim=-1)
        if queue is not None:
            out["action_queue"] = queue
        if self._curriculum is not None:
            self._curriculum.record(out["done"], result.success)
        return TensorDict(out, batch_size=self.batch_size, device=self.device)
