"""The random maps' curriculum: the level that scales the obstacle counts, raised as training succeeds."""

from __future__ import annotations

from typing import Any

import torch

from uav_rl.env.config import CurriculumConfig


class Curriculum:
    """The level of ``env.curriculum``: raised by ``step`` when a window of ``episodes`` training episodes
    succeeded at least ``success`` of the time (:meth:`record` counts on the env's device, without a host
    sync; :meth:`advance` decides, at pool refills). Disabled, the level stays 1: the full count ranges."""

    def __init__(self, config: CurriculumConfig, device: torch.device) -> None:
        self.config = config
        self.level = config.start if config.enabled else 1.0
        self._tally = torch.zeros(2, dtype=torch.int64, device=device)  # episodes ended, successes

    @property
    def active(self) -> bool:
        return self.config.enabled and self.level < 1.0

    def record(self, done: torch.Tensor, success: torch.Tensor) -> None:
        """Count the episodes that ended this step (``done``) and those that reached the goal."""
        self._tally += torch.stack([done.sum(), (done & success).sum()])

    def advance(self) -> None:
        """Judge the episodes counted since the last decision, once there are ``episodes`` of them."""
        if not self.active:
            return
        episodes, successes = self._tally.tolist()
        if episodes < self.config.episodes:
            return
        if successes >= self.config.success * episodes:
            self.level = min(1.0, self.level + self.config.step)
        self._tally.zero_()

    def state_dict(self) -> dict[str, Any]:
        return {"level": self.level, "tally": self._tally.clone()}

    def load_state_dict(self, state: dict[str, Any] | None) -> None:
        if state is not None:  # checkpoints from before the curriculum have none
            self.level = float(state["level"])
            self._tally = state["tally"].to(self._tally.device)
