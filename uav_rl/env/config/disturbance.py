"""``env.disturbance``: what the real world adds to the nominal model (issue #35): wind, range-finder noise and
dropout, command latency. All off by default: nothing is drawn and every step is the nominal one, bit for bit.

The shield and the refiner are not told: they predict with the nominal model (eq. (15) without wind, the true
obstacles, the command flown at once), as a vehicle's onboard planner would.
"""

from __future__ import annotations

from dataclasses import dataclass

from uav_rl.env.config.checks import finite as _finite
from uav_rl.env.config.checks import integer as _integer


@dataclass
class DisturbanceConfig:
    """Perturbations of the flight and of the sensor, each drawn from the env's seeded generator (ours)."""

    wind: float = 0.0
    """Speed of a steady wind, m/s: each episode draws its direction uniformly in [0, 2π) and the UAV drifts with
    it (x' = v cos ψ + w_x, y' = v sin ψ + w_y: the airspeed stays ``speed``). 0: no wind (ours)."""
    wind_low: float | None = None
    """Slowest steady wind, m/s: each episode draws its wind speed uniformly in [``wind_low``, ``wind``] (domain
    randomisation for training); null: every episode's is ``wind`` (ours)."""
    gust: float = 0.0
    """Largest gust, m/s: each decision adds to the steady wind a vector of uniform direction and a magnitude
    uniform in [0, ``gust``], held over the decision. 0: no gusts (ours)."""
    range_noise: float = 0.0
    """Standard deviation of the Gaussian noise on each range-finder beam, m; a noisy reading is clamped to
    [0, ``ray_range``]. Only the observation sees it (ours)."""
    dropout: float = 0.0
    """Share of beams, each drawn independently every decision, that return ``ray_range`` (no echo), in [0, 1]
    (ours)."""
    delay: int = 0
    """Command latency, decisions: the yaw rate flown at decision k is the one chosen at k - ``delay``; the first
    ``delay`` decisions of an episode fly straight (0 rad/s). 0: flown at once (ours)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        for name in ("wind", "gust", "range_noise"):
            value = getattr(self, name)
            if not _finite(value) or value < 0:
                raise ValueError(f"disturbance.{name}={value!r}: must be a finite number >= 0")
        if self.wind_low is not None and (not _finite(self.wind_low) or not 0 <= self.wind_low <= self.wind):
            raise ValueError(f"disturbance.wind_low={self.wind_low!r}: must be null or a number in [0, wind={self.wind!r}]")
        if not _finite(self.dropout) or not 0 <= self.dropout <= 1:
            raise ValueError(f"disturbance.dropout={self.dropout!r}: must be in [0, 1]")
        if not _integer(self.delay) or self.delay < 0:
            raise ValueError(f"disturbance.delay={self.delay!r}: must be an integer >= 0")

    @property
    def drifts(self) -> bool:
        """Whether the UAV drifts (a steady wind or gusts)."""
        return self.wind > 0 or self.gust > 0

    @property
    def perturbs_rays(self) -> bool:
        """Whether the range finder's beams are perturbed (noise or dropout)."""
        return self.range_noise > 0 or self.dropout > 0

    @property
    def active(self) -> bool:
        """Whether any knob is on (off: nothing is drawn, the nominal step)."""
        return self.drifts or self.perturbs_rays or self.delay > 0
