"""The data set DAgger aggregates (``uav_rl.distil``): observations and the teacher's labels in a ring buffer."""

from __future__ import annotations

from typing import Any

import torch

__all__ = ["LabelRing"]


class LabelRing:
    """The aggregated data set (a ring buffer): observations and the teacher's yaw rates, the oldest dropped past ``capacity``."""

    def __init__(self, capacity: int) -> None:
        self.capacity, self.size, self._next = capacity, 0, 0
        self.observations: torch.Tensor | None = None
        self.actions: torch.Tensor | None = None

    def add(self, observations: torch.Tensor, actions: torch.Tensor) -> None:
        if self.observations is None or self.actions is None:
            self.observations = observations.new_empty(self.capacity, *observations.shape[1:])
            self.actions = actions.new_empty(self.capacity, *actions.shape[1:])
        rows = torch.arange(self._next, self._next + observations.shape[0], device=observations.device) % self.capacity
        self.observations[rows], self.actions[rows] = observations, actions
        self._next = int(rows[-1]) + 1 if rows.numel() else self._next
        self.size = min(self.size + observations.shape[0], self.capacity)

    def kept(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The observations and labels kept, ``[size, ...]`` each (in storage order)."""
        assert self.observations is not None and self.actions is not None
        return self.observations[: self.size], self.actions[: self.size]

    def batches(self, size: int, generator: torch.Generator) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Every kept label once, in minibatches of ``size`` in a random order."""
        assert self.observations is not None and self.actions is not None
        order = torch.randperm(self.size, generator=generator).to(self.observations.device)
        return [(self.observations[i], self.actions[i]) for i in order.split(size)]

    def state_dict(self) -> dict[str, Any]:
        """The labels kept (in storage order; copies: a view would save the whole ring), their count and the next
        slot to write."""
        kept = [t.clone() for t in self.kept()] if self.size else [None, None]
        return {"observations": kept[0], "actions": kept[1], "size": self.size, "next": self._next}

    def load_state_dict(self, state: dict[str, Any], device: torch.device | None = None) -> None:
        """Restore :meth:`state_dict` (onto ``device``) into this ring, whose capacity may be larger (a resume that
        raised the iterations, before the ring first wraps)."""
        size = int(state["size"])
        if size > self.capacity:
            raise ValueError(f"{size} labels kept, more than this run's buffer of {self.capacity}")
        self.size, self._next = 0, 0
        if size:
            self.add(state["observations"].to(device), state["actions"].to(device))
        self.size, self._next = size, int(state["next"])
