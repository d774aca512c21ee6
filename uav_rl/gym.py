"""Gymnasium adapter: one UAV backed by ``UAVEnv(num_envs=1)``, no second physics implementation.

``import uav_rl`` registers ``UAVPathPlanning-v0`` (the registration names this module; it is imported when
gymnasium makes the env)::

    env = gymnasium.make("UAVPathPlanning-v0", map="mixed", observation="sensor")
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from tensordict import TensorDictBase

from uav_rl import ENV_ID
from uav_rl.env.uav_env import INFO_KEYS, UAVEnv
from uav_rl.plotting import render_rgb

__all__ = ["ENV_ID", "UAVGymEnv"]


class UAVGymEnv(gymnasium.Env):
    """A single-env ``gymnasium.Env`` view of :class:`UAVEnv` (numpy in, numpy out).

    Keyword arguments are those of :class:`UAVEnv` (``map``, ``seed``, EnvConfig fields).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, map: Any = "mixed", *, render_mode: str | None = None, **params: Any) -> None:
        self.env = UAVEnv(map, num_envs=1, device="cpu", **params)
        size = self.env.observation_size
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        omega = self.env.config.omega_max
        self.action_space = spaces.Box(-omega, omega, shape=(1,), dtype=np.float32)
        self.render_mode = render_mode
        self._state: TensorDictBase | None = None
        self._trajectory: list[list[float]] = []

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env.set_seed(seed)
        self._state = self.env.reset()
        self._trajectory = [self._state["position"][0].tolist()]
        return self._observation(self._state), self._info(self._state)

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        action = torch.as_tensor(np.asarray(action, dtype=np.float32).reshape(1, 1))
        self._state.set("action", action)
        out = self.env.step(self._state)["next"]
        self._state = out.clone()
        self._trajectory.append(out["position"][0].tolist())
        reward = float(out["reward"].item())
        terminated, truncated = bool(out["terminated"].item()), bool(out["truncated"].item())
        return self._observation(out), reward, terminated, truncated, self._info(out)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return render_rgb(self.env.layout(0), [self._trajectory])

    @staticmethod
    def _observation(td: TensorDictBase) -> np.ndarray:
        return td["observation"][0].numpy().astype(np.float32)

    @staticmethod
    def _info(td: TensorDictBase) -> dict[str, Any]:
        info: dict[str, Any] = {key: bool(td[key].item()) for key in INFO_KEYS}
        info["path_length"] = float(td["path_length"].item())
        info["position"] = td["position"][0].numpy().copy()
        info["is_success"] = info["success"]
        return info
