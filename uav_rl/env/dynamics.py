"""Unicycle kinematics of eq. (15): x' = v cos(psi), y' = v sin(psi), psi' = omega.

Pure functions on ``[..., 1]`` / ``[..., 2]`` tensors. The yaw rate is held constant over a step (zero-order
hold), so the exact solution is a circular arc; RK4 is the paper's integrator (section IV.A).
"""

from __future__ import annotations

import math

import torch

TWO_PI = 2 * math.pi
# Below this |omega * dt| the arc formulas divide by ~0; the straight-line limit is exact to O(omega*dt^2).
_STRAIGHT_EPS = 1e-6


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
    position: torch.Tensor, heading: torch.Tensor, omega: torch.Tensor, *, speed: float, times: torch.Tensor
) -> torch.Tensor:
    """Exact positions on the constant-yaw-rate arc after each of ``times [S]``: ``[..., S, 2]``.

    Closed form: x(t) = x0 + v/omega (sin(psi0 + omega t) - sin psi0), y(t) = y0 - v/omega (cos(...) - cos psi0),
    with the straight line as the omega -> 0 limit.
    """
    turned = heading + omega * times  # [..., S]
    straight = omega.abs() * times.max() < _STRAIGHT_EPS  # [..., 1]
    safe_omega = torch.where(straight, 1.0, omega)
    radius = speed / safe_omega
    sin0, cos0 = torch.sin(heading), torch.cos(heading)
    arc_dx = radius * (torch.sin(turned) - sin0)
    arc_dy = -radius * (torch.cos(turned) - cos0)
    dx = torch.where(straight, speed * times * cos0, arc_dx)
    dy = torch.where(straight, speed * times * sin0, arc_dy)
    return position.unsqueeze(-2) + torch.stack([dx, dy], dim=-1)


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
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advance one decision with the named integrator; the returned heading is wrapped to [0, 2π)."""
    step = rk4_step if integrator == "rk4" else exact_step
    position, heading = step(position, heading, omega, speed=speed, dt=dt)
    return position, wrap_heading(heading)
