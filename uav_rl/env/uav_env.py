"""``UAVEnv``: the paper's UAV world as a batched TorchRL ``EnvBase``.

The per-step state (position, heading, step_count, path_length) travels in the tensordict, so ``_step``
reads everything it integrates from its input; the env holds the layouts (static per episode), on random
maps the pool of generated layouts, the geodesic fields when the config needs them, and the seeded
generator. Physics, geometry and reward are the pure functions of the sibling modules.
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

from uav_rl.env.config import EnvConfig
from uav_rl.env.dynamics import TWO_PI, wrap_heading
from uav_rl.env.fields import GeodesicField, geodesic_field, grid_shape
from uav_rl.env.generator import random_layouts
from uav_rl.env.maps import PAD_THRESHOLD, MapSpec, RandomLayouts, load_map, obstacle_tensors
from uav_rl.env.reward import RewardTerms
from uav_rl.env.step import Layout, observe, transition

INFO_KEYS = ("success", "collision", "out_of_bounds")
REWARD_TERM_KEYS = RewardTerms._fields


class UAVEnv(EnvBase):
    """A batch of ``num_envs`` UAVs, each flying its own episode on its own copy of the map.

    Args:
        map: a built-in name (``simple``, ``mixed``, ``dense``, ``random``), a YAML path, a dict in the
            DESIGN.md format, or a :class:`~uav_rl.env.maps.MapSpec`.
        num_envs: batch size N.
        seed: seed of the env's generator (initial headings, random maps); ``None`` draws one.
        device: torch device of every tensor.
        reward_terms: also write each reward term under ``("reward_terms", name)`` for logging.

        config: an :class:`EnvConfig`; keyword ``params`` override its fields.
        **params: :class:`EnvConfig` fields (``speed``, ``dt``, ``observation``, ``reward={...}``, ...).

    Raises:
        ValueError: an unknown parameter or a value outside its allowed range (the message names it).
        uav_rl.env.maps.MapError: an invalid map.

    Note:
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
        layout = load_map(map)
        self.is_random = layout == "random"
        self.map_spec = layout if isinstance(layout, MapSpec) else MapSpec(name="random")
        self._layout_pool: RandomLayouts | None = None
        self._pool_next = 0
        self._init_layout()
        self._substep_times = torch.arange(1, config.collision_substeps + 1, device=self.device) * (
            config.dt / config.collision_substeps
        )
        self._ray_angles = torch.arange(config.n_rays, device=self.device) * (TWO_PI / config.n_rays)
        self._make_specs()
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_().item())
        self.set_seed(seed)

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

    def _init_layout(self) -> None:
        spec, cfg, dev = self.map_spec, self.config, self.device
        (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
        self._bounds = torch.tensor([[x_lo, y_lo, x_hi, y_hi]], device=dev)
        self._start = torch.tensor([spec.start], device=dev)
        self._goal_radius = torch.full((1, 1), spec.goal_radius, device=dev)
        if self.is_random:
            # Per-env layouts, filled at each reset; goal varies per env too.
            n = self.num_envs
            self._goal = torch.zeros(n, 2, device=dev)
            self._circles = torch.zeros(n, cfg.random.circle_slots, 3, device=dev)
            self._rectangles = torch.zeros(n, cfg.random.rectangle_slots, 4, device=dev)
        else:
            # One shared layout, broadcast over the batch: [1, C, 3] / [1, R, 4].
            self._goal = torch.tensor([spec.goal], device=dev)
            circles, rectangles = obstacle_tensors([spec])
            self._circles, self._rectangles = circles.to(dev), rectangles.to(dev)
        self._field: GeodesicField | None = None
        self._pool_fields: torch.Tensor | None = None  # [pool, X, Y], the fields of the random-layout pool
        if cfg.needs_field:
            # A fixed map: one field, now; a random map: a field per env, filled from the pool at each reset.
            if self.is_random:
                shape = grid_shape(self._bounds, cfg.geodesic.resolution)
                self._field = GeodesicField(torch.full((self.num_envs, *shape), math.inf, device=dev),
                                            self._bounds[:, :2].clone(), cfg.geodesic.resolution)
            else:
                self._field = self._fields_of(self._goal, self._circles, self._rectangles)
        self._refresh_obstacle_observation()

    def _fields_of(self, goal: torch.Tensor, circles: torch.Tensor, rectangles: torch.Tensor) -> GeodesicField:
        return geodesic_field(circles, rectangles, goal, self._goal_radius, self._bounds, self.config.geodesic)

    def _refresh_obstacle_observation(self) -> None:
        """The static s_o part of the paper observation: obstacle parameters / position_scale, pads as 0."""
        scale = self.config.position_scale
        real_c = self._circles[..., 2:] > 0
        real_r = self._rectangles[..., :1] < PAD_THRESHOLD
        circles = torch.where(real_c, self._circles / scale, 0.0).flatten(-2)
        rectangles = torch.where(real_r, self._rectangles / scale, 0.0).flatten(-2)
        self._obstacle_observation = torch.cat([circles, rectangles], dim=-1)

    def layout(self, index: int = 0) -> MapSpec:
        """The layout env ``index`` is flying now (for plotting and planners)."""
        if not self.is_random:
            return self.map_spec
        circles = [tuple(c) for c in self._circles[index].tolist() if c[2] > 0]
        rectangles = [tuple(r) for r in self._rectangles[index].tolist() if r[0] < PAD_THRESHOLD]
        return MapSpec(
            start=self.map_spec.start,
            goal=tuple(self._goal[index].tolist()),
            goal_radius=self.map_spec.goal_radius,
            bounds=self.map_spec.bounds,
            circles=tuple(circles),
            rectangles=tuple(rectangles),
            name=f"random[{index}]",
        )

    # ------------------------------------------------------------------ specs

    @property
    def observation_size(self) -> int:
        if self.config.observation == "sensor":
            return 5 + self.config.n_rays
        if self.config.observation == "sensor_geodesic":
            return 5 + self.config.n_rays + 3
        return 5 + self._obstacle_observation.shape[-1] + 3

    def _make_specs(self) -> None:
        n, dev = self.batch_size, self.device
        flag = {"n": 2, "shape": (*n, 1), "dtype": torch.bool, "device": dev}
        observation = {
            "observation": Unbounded((*n, self.observation_size), device=dev),
            "position": Unbounded((*n, 2), device=dev),
            "heading": Unbounded((*n, 1), device=dev),
            "step_count": Unbounded((*n, 1), dtype=torch.int64, device=dev),
            "path_length": Unbounded((*n, 1), device=dev),
            **{key: Categorical(**flag) for key in INFO_KEYS},
        }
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
        self._layout_pool, self._pool_next = None, 0

    # ------------------------------------------------------------------ reset / step

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        n, dev, cfg = self.num_envs, self.device, self.config
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(n)
        if self.is_random:
            self._resample_layouts(mask)
        if cfg.initial_heading is None:
            heading = torch.rand(n, 1, generator=self._generator, device=dev) * TWO_PI
        else:
            # Wrapped in float64 first (precise for large angles), then again after the cast to float32.
            wrapped = math.remainder(cfg.initial_heading, TWO_PI) % TWO_PI
            heading = wrap_heading(torch.full((n, 1), wrapped, device=dev))
        position = self._start.expand(n, 2).clone()
        false = torch.zeros(n, 1, dtype=torch.bool, device=dev)
        out: dict[str, torch.Tensor | dict[str, torch.Tensor]] = {
            "position": position,
            "heading": heading,
            "step_count": torch.zeros(n, 1, dtype=torch.int64, device=dev),
            "path_length": torch.zeros(n, 1, device=dev),
            "observation": self._observe(position, heading),
            "done": false,
            "terminated": false.clone(),
            "truncated": false.clone(),
            **{key: false.clone() for key in INFO_KEYS},
        }
        if self.write_reward_terms:
            out["reward_terms"] = {key: torch.zeros(n, 1, device=dev) for key in REWARD_TERM_KEYS}
        return TensorDict(out, batch_size=self.batch_size, device=dev)

    def _resample_layouts(self, mask: torch.Tensor | None) -> None:
        """Give each reset env a new layout from the pool, generating a whole batch when it runs dry.

        The flood-fill reachability check costs about the same for one layout as for a thousand (its loop
        is over grid steps, not maps), so layouts are made ``random.batch`` at a time; none is reused.
        """
        index = torch.arange(self.num_envs, device=self.device) if mask is None else mask.nonzero().squeeze(-1)
        count = index.numel()
        if count == 0:
            return
        pool = self._layout_pool
        if pool is None or pool.goal.shape[0] - self._pool_next < count:
            spec = self.map_spec
            fresh = random_layouts(
                max(count, self.config.random.batch),
                self.config.random,
                generator=self._generator,
                start=spec.start,
                bounds=spec.bounds,
                device=self.device,
            )
            fresh_fields = self._pool_fields_of(fresh)
            if pool is not None:  # keep the unused rest, in order
                rest = slice(self._pool_next, None)
                fresh = RandomLayouts(*(torch.cat([old[rest], new]) for old, new in zip(pool, fresh, strict=True)))
                if fresh_fields is not None and self._pool_fields is not None:
                    fresh_fields = torch.cat([self._pool_fields[rest], fresh_fields])
            self._layout_pool, self._pool_next, pool = fresh, 0, fresh
            self._pool_fields = fresh_fields
        taken = slice(self._pool_next, self._pool_next + count)
        self._pool_next += count
        self._goal[index] = pool.goal[taken]
        self._circles[index] = pool.circles[taken]
        self._rectangles[index] = pool.rectangles[taken]
        if self._field is not None and self._pool_fields is not None:
            self._field.distance[index] = self._pool_fields[taken]
        self._refresh_obstacle_observation()

    def _pool_fields_of(self, layouts: RandomLayouts) -> torch.Tensor | None:
        if not self.config.needs_field:
            return None
        return self._fields_of(layouts.goal, layouts.circles, layouts.rectangles).distance

    def random_state(self) -> dict[str, Any]:
        """The layouts in flight and the unused pool (``random`` maps), for exact checkpoint/resume.

        The generator's state is not included: save and restore it with ``env._generator`` as for any map.
        """
        return {
            "layouts": (self._goal.clone(), self._circles.clone(), self._rectangles.clone()),
            "pool": None if self._layout_pool is None else tuple(t.clone() for t in self._layout_pool),
            "pool_next": self._pool_next,
        }

    def load_random_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`random_state` returned."""
        goal, circles, rectangles = (t.to(self.device) for t in state["layouts"])  # checkpoints load on the CPU
        self._goal[:], self._circles[:], self._rectangles[:] = goal, circles, rectangles
        pool = state["pool"]
        self._layout_pool = None if pool is None else RandomLayouts(*(t.to(self.device) for t in pool))
        self._pool_next = state["pool_next"]
        if self._field is not None:  # fields are a function of the layouts: recomputed, not stored
            self._field = self._fields_of(self._goal, self._circles, self._rectangles)
            self._pool_fields = None if self._layout_pool is None else self._pool_fields_of(self._layout_pool)
        self._refresh_obstacle_observation()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        cfg = self.config
        action = tensordict.get("action")
        if not bool(torch.isfinite(action).all()):
            raise ValueError(f"UAVEnv.step: the action holds NaN or Inf ({action.flatten()[:8].tolist()} ...)")
        decisions = tensordict.get("step_count") + 1
        result = transition(
            tensordict.get("position"),
            tensordict.get("heading"),
            action.clamp(-cfg.omega_max, cfg.omega_max),
            decisions,
            self._layout(),
            cfg,
            self._substep_times,
            self._ray_angles,
        )
        terminated = result.success | result.collision | result.out_of_bounds
        truncated = (decisions >= cfg.max_steps) & ~terminated
        out: dict[str, torch.Tensor | dict[str, torch.Tensor]] = {
            "position": result.position,
            "heading": result.heading,
            "step_count": decisions,
            "path_length": tensordict.get("path_length") + cfg.speed * cfg.dt,
            "observation": result.observation,
            "reward": result.terms.total,
            "done": terminated | truncated,
            "terminated": terminated,
            "truncated": truncated,
            "success": result.success,
            "collision": result.collision,
            "out_of_bounds": result.out_of_bounds,
        }
        if self.write_reward_terms:
            out["reward_terms"] = result.terms._asdict()
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _layout(self) -> Layout:
        return Layout(self._circles, self._rectangles, self._bounds, self._goal, self._goal_radius,
                      self._obstacle_observation, self._field)

    # ------------------------------------------------------------------ observations

    def _observe(self, position: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
        return observe(position, heading, self._layout(), self.config, self._ray_angles)
