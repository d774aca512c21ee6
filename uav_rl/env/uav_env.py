"""``UAVEnv``: the paper's UAV world as a batched TorchRL ``EnvBase``.

The per-step state (position, heading, step_count, path_length) travels in the tensordict, so ``_step``
reads everything it integrates from its input; the env holds only the layout (static per episode) and the
seeded generator. Physics, geometry and reward are the pure functions of the sibling modules.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from uav_rl.env import geometry
from uav_rl.env.config import EnvConfig
from uav_rl.env.dynamics import TWO_PI, arc_points, integrate, wrap_heading
from uav_rl.env.maps import MapSpec, load_map, obstacle_tensors, random_layouts
from uav_rl.env.reward import RewardTerms, heuristic_reward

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
            import dataclasses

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
        self.map_spec: MapSpec = MapSpec(name="random") if self.is_random else layout  # type: ignore[assignment]
        self._init_layout()
        self._substep_times = torch.arange(1, config.collision_substeps + 1, device=self.device) * (
            config.dt / config.collision_substeps
        )
        self._ray_angles = torch.arange(config.n_rays, device=self.device) * (TWO_PI / config.n_rays)
        self._make_specs()
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_().item())
        self.set_seed(seed)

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
            self._circles = torch.zeros(n, max(cfg.random.num_circles[1], 1), 3, device=dev)
            self._rectangles = torch.zeros(n, max(cfg.random.num_rectangles[1], 1), 4, device=dev)
        else:
            # One shared layout, broadcast over the batch: [1, C, 3] / [1, R, 4].
            self._goal = torch.tensor([spec.goal], device=dev)
            circles, rectangles = obstacle_tensors([spec])
            self._circles, self._rectangles = circles.to(dev), rectangles.to(dev)
        self._refresh_obstacle_observation()

    def _refresh_obstacle_observation(self) -> None:
        """The static s_o part of the paper observation: obstacle parameters / position_scale, pads as 0."""
        scale = self.config.position_scale
        real_c = self._circles[..., 2:] > 0
        real_r = self._rectangles[..., :1] < 0.5 * 1.0e6
        circles = torch.where(real_c, self._circles / scale, 0.0).flatten(-2)
        rectangles = torch.where(real_r, self._rectangles / scale, 0.0).flatten(-2)
        self._obstacle_observation = torch.cat([circles, rectangles], dim=-1)

    def layout(self, index: int = 0) -> MapSpec:
        """The layout env ``index`` is flying now (for plotting and planners)."""
        if not self.is_random:
            return self.map_spec
        circles = [tuple(c) for c in self._circles[index].tolist() if c[2] > 0]
        rectangles = [tuple(r) for r in self._rectangles[index].tolist() if r[0] < 0.5e6]
        return MapSpec(
            start=self.map_spec.start,
            goal=tuple(self._goal[index].tolist()),  # type: ignore[arg-type]
            goal_radius=self.map_spec.goal_radius,
            bounds=self.map_spec.bounds,
            circles=tuple(circles),  # type: ignore[arg-type]
            rectangles=tuple(rectangles),  # type: ignore[arg-type]
            name=f"random[{index}]",
        )

    # ------------------------------------------------------------------ specs

    @property
    def observation_size(self) -> int:
        if self.config.observation == "sensor":
            return 5 + self.config.n_rays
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
        out = {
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
        index = torch.arange(self.num_envs, device=self.device) if mask is None else mask.nonzero().squeeze(-1)
        if index.numel() == 0:
            return
        spec = self.map_spec
        layouts = random_layouts(
            index.numel(),
            self.config.random,
            generator=self._generator,
            start=spec.start,
            bounds=spec.bounds,
            device=self.device,
        )
        self._goal[index] = layouts.goal
        self._circles[index] = layouts.circles
        self._rectangles[index] = layouts.rectangles
        self._refresh_obstacle_observation()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        cfg = self.config
        action = tensordict.get("action")
        if not bool(torch.isfinite(action).all()):
            raise ValueError(f"UAVEnv.step: the action holds NaN or Inf ({action.flatten()[:8].tolist()} ...)")
        omega = action.clamp(-cfg.omega_max, cfg.omega_max)
        position, heading = tensordict.get("position"), tensordict.get("heading")
        decisions = tensordict.get("step_count") + 1
        new_position, new_heading = integrate(
            position, heading, omega, speed=cfg.speed, dt=cfg.dt, integrator=cfg.integrator
        )
        success, collision, out_of_bounds = self._swept_events(position, heading, omega, new_position)

        goal_distance = torch.linalg.vector_norm(new_position - self._goal, dim=-1, keepdim=True)
        terms = heuristic_reward(
            goal_distance=goal_distance,
            previous_goal_distance=torch.linalg.vector_norm(position - self._goal, dim=-1, keepdim=True),
            obstacle_distance=geometry.obstacle_distance(new_position, self._circles, self._rectangles).unsqueeze(-1),
            reached_goal=success,
            out_of_bounds=out_of_bounds,
            collided=collision,
            decisions=decisions,
            goal_radius=self._goal_radius,
            params=cfg.reward,
        )
        terminated = success | collision | out_of_bounds
        truncated = (decisions >= cfg.max_steps) & ~terminated
        out = {
            "position": new_position,
            "heading": new_heading,
            "step_count": decisions,
            "path_length": tensordict.get("path_length") + cfg.speed * cfg.dt,
            "observation": self._observe(new_position, new_heading),
            "reward": terms.total,
            "done": terminated | truncated,
            "terminated": terminated,
            "truncated": truncated,
            "success": success,
            "collision": collision,
            "out_of_bounds": out_of_bounds,
        }
        if self.write_reward_terms:
            out["reward_terms"] = terms._asdict()
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _swept_events(
        self, position: torch.Tensor, heading: torch.Tensor, omega: torch.Tensor, new_position: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Success, collision and out-of-bounds flags ``[N, 1]`` from the path flown during the step.

        The arc is cut into ``collision_substeps`` chords; the first event along the path decides the
        outcome, and an obstacle or bound touched in the same chord as the goal wins (conservative).
        """
        cfg, s = self.config, self.config.collision_substeps
        points = arc_points(position, heading, omega, speed=cfg.speed, times=self._substep_times)  # [N, S, 2]
        # The last point is the integrator's end position, so the swept path ends where the UAV is.
        ends = torch.cat([points[:, :-1], new_position.unsqueeze(1)], dim=1)
        starts = torch.cat([position.unsqueeze(1), ends[:, :-1]], dim=1)
        hit = geometry.segment_hits_circles(starts, ends, self._circles.unsqueeze(1)).any(-1)
        hit |= geometry.segment_hits_rectangles(starts, ends, self._rectangles.unsqueeze(1)).any(-1)
        bounds = self._bounds.unsqueeze(1)
        outside = ((ends <= bounds[..., :2]) | (ends >= bounds[..., 2:])).any(-1)
        goal_distance = geometry.segment_point_distance(starts, ends, self._goal.unsqueeze(1).unsqueeze(1))
        goal = goal_distance.squeeze(-1) <= self._goal_radius

        order = torch.arange(s, device=self.device)
        first_hit = torch.where(hit, order, s).amin(-1, keepdim=True)
        first_out = torch.where(outside, order, s).amin(-1, keepdim=True)
        first_goal = torch.where(goal, order, s).amin(-1, keepdim=True)
        success = first_goal < torch.minimum(first_hit, first_out)
        collision = ~success & (first_hit < s) & (first_hit <= first_out)
        out_of_bounds = ~success & ~collision & (first_out < s)
        return success, collision, out_of_bounds

    # ------------------------------------------------------------------ observations

    def _observe(self, position: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
        cfg = self.config
        cos_h, sin_h = torch.cos(heading), torch.sin(heading)
        if cfg.observation == "sensor":
            return self._sensor_observation(position, cos_h, sin_h, heading)
        n, scale = position.shape[0], cfg.position_scale
        goal = torch.cat([self._goal.expand(n, 2), self._goal_radius.expand(n, 1)], dim=-1) / scale
        speed = torch.full_like(cos_h, 1.0)  # v_p / speed: constant, kept because s_p holds it (section IV.B)
        # s = [s_p, s_o, s_g]; heading as (cos, sin) rather than an angle is our deviation (no 2π jump).
        return torch.cat(
            [position / scale, speed, cos_h, sin_h, self._obstacle_observation.expand(n, -1), goal], dim=-1
        )

    def _sensor_observation(
        self, position: torch.Tensor, cos_h: torch.Tensor, sin_h: torch.Tensor, heading: torch.Tensor
    ) -> torch.Tensor:
        cfg = self.config
        to_goal = self._goal - position
        distance = torch.linalg.vector_norm(to_goal, dim=-1, keepdim=True).clamp(min=1e-6)
        # Goal bearing in the body frame: rotate the goal direction by -heading.
        forward = (to_goal[:, :1] * cos_h + to_goal[:, 1:] * sin_h) / distance
        left = (to_goal[:, 1:] * cos_h - to_goal[:, :1] * sin_h) / distance
        angles = heading + self._ray_angles
        directions = torch.stack([torch.cos(angles), torch.sin(angles)], dim=-1)
        rays = geometry.ray_distances(
            position, directions, self._circles, self._rectangles, self._bounds, cfg.ray_range
        )
        return torch.cat([distance / cfg.position_scale, forward, left, cos_h, sin_h, rays / cfg.ray_range], dim=-1)
