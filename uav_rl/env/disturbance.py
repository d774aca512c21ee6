"""The perturbations of ``env.disturbance`` as tensors: what one decision is flown and observed in, and its draws.

The env draws them from its own seeded generator (:class:`uav_rl.env.UAVEnv`), in a fixed order (the episode's
wind at reset; each decision's gust, then beam noise, then dropout), and hands them to the pure
:func:`uav_rl.env.step.transition`. A knob at 0 draws nothing, so the default env consumes its generator as it
did before the knobs existed.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from uav_rl.env.config import DisturbanceConfig
from uav_rl.env.dynamics import TWO_PI

MEASURED_DRIFT = "measured_drift"
"""The env's key ``[N, 2]`` (m/s, with a wind or gusts): the wind as the vehicle estimates it from its own track, the
mean over the decisions flown this episode of each one's drift (its displacement less the nominal model's, over dt:
the steady wind plus that decision's gust); zero before the first decision. The shield may predict with it
(``shield_drift``); the policy observes it with ``env.observe_drift`` (:func:`drift_observation`)."""


class Disturbance(NamedTuple):
    """What the real world adds to one decision: each entry None when its knob is off.

    ``transition`` takes it as an input, so the step stays a pure function; the shield and the refiner fly the
    step's parts without one (they predict with the nominal model).
    """

    drift: torch.Tensor | None = None  # [N, 2]: the wind over the step (steady + gust), m/s
    ray_noise: torch.Tensor | None = None  # [N, K]: added to each beam's distance, m
    ray_dropout: torch.Tensor | None = None  # [N, K] bool: the beam returns ray_range


def perturb_rays(rays: torch.Tensor, disturbance: Disturbance | None, ray_range: float) -> torch.Tensor:
    """The range finder's readings ``[N, K]`` (m) with the disturbance's noise (then clamped to [0, ray_range])
    and dropped beams (ray_range); unchanged without one."""
    if disturbance is None:
        return rays
    if disturbance.ray_noise is not None:
        rays = (rays + disturbance.ray_noise).clamp(0.0, ray_range)
    if disturbance.ray_dropout is not None:
        rays = rays.masked_fill(disturbance.ray_dropout, ray_range)
    return rays


def _planar(magnitude: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Vectors of the given magnitudes ``[N, 1]`` in directions drawn uniformly in [0, 2π): ``[N, 2]``."""
    angle = torch.rand(magnitude.shape, generator=generator, device=magnitude.device, dtype=magnitude.dtype) * TWO_PI
    return magnitude * torch.cat([torch.cos(angle), torch.sin(angle)], dim=-1)


def draw_wind(config: DisturbanceConfig, n: int, generator: torch.Generator,
              device: torch.device | str) -> torch.Tensor | None:
    """The episodes' steady winds ``[N, 2]`` (m/s): speed ``wind`` (or uniform in [``wind_low``, ``wind``]),
    direction uniform; None without wind."""
    if config.wind <= 0:
        return None
    speed = torch.full((n, 1), float(config.wind), device=device)
    if config.wind_low is not None:
        low = float(config.wind_low)
        speed = low + (speed - low) * torch.rand(n, 1, generator=generator, device=device)
    return _planar(speed, generator)


def draw_rays(config: DisturbanceConfig, n: int, n_rays: int, generator: torch.Generator,
              device: torch.device | str) -> Disturbance:
    """The beams' perturbation of one observation of ``n`` UAVs (Gaussian noise, then dropout), no drift."""
    noise = dropout = None
    if config.range_noise > 0:
        noise = torch.randn(n, n_rays, generator=generator, device=device) * config.range_noise
    if config.dropout > 0:
        # rand is in [0, 1): dropout=1 drops every beam (and dropout=0 is not drawn at all).
        dropout = torch.rand(n, n_rays, generator=generator, device=device) < config.dropout
    return Disturbance(None, noise, dropout)


def draw_decision(config: DisturbanceConfig, wind: torch.Tensor | None, n: int, n_rays: int,
                  generator: torch.Generator, device: torch.device | str) -> Disturbance:
    """One decision's :class:`Disturbance` for ``n`` UAVs: the steady ``wind [N, 2]`` (or None) plus a gust of
    uniform direction and magnitude uniform in [0, ``gust``], then the beams' (:func:`draw_rays`)."""
    drift = wind
    if config.gust > 0:
        gust = _planar(torch.rand(n, 1, generator=generator, device=device) * config.gust, generator)
        drift = gust if drift is None else drift + gust
    return draw_rays(config, n, n_rays, generator, device)._replace(drift=drift)


def drift_observation(measured: torch.Tensor | None, heading: torch.Tensor, speed: float) -> torch.Tensor:
    """The ``observe_drift`` entries ``[N, 2]``: the measured drift ``[N, 2]`` (m/s; None: still air, zeros) in the
    body frame of ``heading [N, 1]`` (forward, left), over the airspeed ``speed``."""
    if measured is None:
        return heading.new_zeros(heading.shape[0], 2)
    cos_h, sin_h = torch.cos(heading), torch.sin(heading)
    dx, dy = measured[:, :1], measured[:, 1:]
    return torch.cat([dx * cos_h + dy * sin_h, dy * cos_h - dx * sin_h], dim=-1) / speed
