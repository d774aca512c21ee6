"""Unicycle kinematics of eq. (15): x' = v cos(psi), y' = v sin(psi), psi' = omega.

Pure functions on ``[..., 1]`` / ``[..., 2]`` tensors. The yaw rate is held constant over a step (zero-order
hold), so the exact solution is a circular arc; RK4 is the paper's integrator (section IV.A). A wind
(``drift [..., 2]``, m/s, constant over the step) adds to the ground velocity: x' = v cos(psi) + w_x,
y' = v sin(psi) + w_y; the heading does not depend on it, so its displacement is exactly drift * t, in RK4 too.
"""

from __future__ import annotations

import math

import torch

TWO_PI = 2 * math.pi


def unicycle_derivative(heading: torch.Tensor, omega: torch.Tensor, speed: float) -> torch.Tensor:
    """Time derivative of the state (x, y, psi): eq. (15); ``[..., 3]``."""
    return torch.cat([speed * torch.cos(heading), speed * torch.sin(heading), omega], dim=-1)


def rk4_step(
    position: torch.Tensor, heading: torch.Tensor, omega: torch.Tensor, *, speed: float, dt: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """One classical fourth-order Runge-Kutta step of eq. (15); heading is not wrapped."""
    k1 = unicycle_derivative(heading, omega, speed)
    k2 = unicycle_derivative(heading + 0.5 * dt * k1[..., 2:], omega, speed)
    k3 = unicycle_derivative(heading + 0.5 * dt * k2[..., 2:], omega, speed)
    k4 = unicycle_derivative(heading + dt * k3[..., 2:], omega, speed)
    delta = (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return position + delta[..., :2], heading + delta[..., 2:]


def arc_points(
    position: torch.Tensor, heading: torch.Tensor, omega: torch.Tensor, *, speed: float, times: torch.Tensor,
    drift: torch.Tensor | None = None,
) -> torch.Tensor:
    """Exact positions on the constant-yaw-rate arc after each of ``times [S]``: ``[..., S, 2]``; with a
    ``drift [..., 2]`` (m/s), the arc carried by it (``drift * t`` added).

    Closed form: after t the UAV has moved along the chord of the arc, of length 2 v/omega sin(omega t / 2)
    = v t sinc(omega t / 2), in the direction of the mid-arc heading psi0 + omega t / 2. (The textbook form
    v/omega (sin(psi0 + omega t) - sin psi0) is the same in exact arithmetic but cancels catastrophically in
    float32 for small omega: 3 m wrong in a 15 m step at omega = 1e-6 rad/s. The sinc form is exact at omega = 0.)
    """
    half_turn = 0.5 * omega * times  # [..., S]
    chord = speed * times * torch.sinc(half_turn / math.pi)  # torch.sinc(x) = sin(pi x) / (pi x)
    mid_heading = heading + half_turn
    dx = chord * torch.cos(mid_heading)
    dy = chord * torch.sin(mid_heading)
    points = position.unsqueeze(-2) + torch.stack([dx, dy], dim=-1)
    if drift is not None:
        points = points + drift.unsqueeze(-2) * times.unsqueeze(-1)
    return points


def exact_step(
    position: torch.Tensor, heading: torch.Tensor, omega: torch.Tensor, *, speed: float, dt: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """The closed-form arc over one step; heading is not wrapped."""
    times = torch.tensor([dt], dtype=position.dtype, device=position.device)
    return arc_points(position, heading, omega, speed=speed, times=times)[..., 0, :], heading + omega * dt


def wrap_heading(heading: torch.Tensor) -> torch.Tensor:
    """Heading wrapped to [0, 2π).

    ``torch.remainder`` alone can return 2π itself: in float32, remainder(-1e-8, 2π) = 2π - 1e-8 rounds up
    to float32(2π); that value is folded onto 0.
    """
    heading = torch.remainder(heading, TWO_PI)
    return torch.where(heading >= TWO_PI, heading - TWO_PI, heading)


def integrate(
    position: torch.Tensor,
    heading: torch.Tensor,
    omega: torch.Tensor,
    *,
    speed: float,
    dt: float,
    integrator: str = "rk4",
    drift: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advance one decision with the named integrator; the returned heading is wrapped to [0, 2π).

    ``drift [..., 2]``: the wind over the step, m/s (None: still air). Its term of the derivative is constant, so
    each integrator's displacement gains exactly ``drift * dt``.
    """
    step = rk4_step if integrator == "rk4" else exact_step
    position, heading = step(position, heading, omega, speed=speed, dt=dt)
    if drift is not None:
        position = position + drift * dt
    return position, wrap_heading(heading)
