"""Unicycle kinematics of eq. (15): hand-worked flights, the analytic circle, heading wrap, constant speed."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_rl.env.dynamics import TWO_PI, arc_points, integrate, rk4_step, wrap_heading

SPEED, DT = 15.0, 1.0


def fly(omegas, *, heading=0.0, integrator="rk4", speed=SPEED, dt=DT):
    """Positions [K+1, 2] and headings [K+1] (float64 copies) after each step with the yaw rates ``omegas``."""
    position, psi = torch.zeros(1, 2), torch.full((1, 1), heading)
    positions, headings = [position[0].double()], [psi[0, 0].double()]
    for omega in omegas:
        position, psi = integrate(position, psi, torch.full((1, 1), omega), speed=speed, dt=dt, integrator=integrator)
        positions.append(position[0].double())
        headings.append(psi[0, 0].double())
    return torch.stack(positions), torch.stack(headings)


@pytest.mark.parametrize("integrator", ["rk4", "exact"])
def test_straight_flight_is_exact(integrator):
    positions, headings = fly([0.0, 0.0, 0.0], integrator=integrator)
    # 3 steps of 15 m along heading 0: (15, 0), (30, 0), (45, 0), exactly (every term is a small integer).
    assert torch.equal(positions[1:], torch.tensor([[15.0, 0.0], [30.0, 0.0], [45.0, 0.0]], dtype=torch.float64))
    assert torch.equal(headings, torch.zeros(4, dtype=torch.float64))


def test_straight_flight_north_west():
    positions, _ = fly([0.0, 0.0], heading=3 * math.pi / 4, integrator="exact")
    step = 15.0 / math.sqrt(2)
    torch.testing.assert_close(positions[-1], torch.tensor([-2 * step, 2 * step], dtype=torch.float64), atol=1e-5, rtol=0)


# RK4's position update is Simpson's rule on v e^{i psi(t)}: an error of v omega^4 dt^5 / 2880 = 5.2e-3 m per
# step, along the velocity at mid-step, so it turns by omega dt each step. Summed, |sum_k e^{ik}| <= 1 / sin(1/2):
# the drift stays below 5.2e-3 / sin(0.5) = 1.09e-2 m forever instead of growing.
RK4_CIRCLE_BOUND = SPEED / 2880 / math.sin(0.5) + 1e-4


@pytest.mark.parametrize(("integrator", "tolerance"), [("rk4", RK4_CIRCLE_BOUND), ("exact", 1e-4)])
def test_constant_turn_stays_on_the_analytic_circle(integrator, tolerance):
    # omega = 1 rad/s at 15 m/s from heading 0: a left turn on the circle of radius v / omega = 15 m around
    # (0, 15); after t seconds the analytic position is (15 sin t, 15 (1 - cos t)).
    steps = 60
    positions, headings = fly([1.0] * steps, integrator=integrator)
    centre = torch.tensor([0.0, 15.0], dtype=torch.float64)
    radius = torch.linalg.vector_norm(positions - centre, dim=-1)
    assert (radius - 15.0).abs().max() < tolerance
    times = torch.arange(steps + 1, dtype=torch.float64)
    analytic = torch.stack([15 * torch.sin(times), 15 * (1 - torch.cos(times))], dim=-1)
    assert (positions - analytic).norm(dim=-1).max() < tolerance
    torch.testing.assert_close(headings, torch.remainder(times, 2 * math.pi), atol=1e-4, rtol=0)


def test_right_turn_goes_clockwise():
    positions, _ = fly([-1.0], integrator="exact")
    # omega = -1: centre (0, -15); after 1 s: (15 sin 1, -15 (1 - cos 1)).
    expected = torch.tensor([15 * math.sin(1.0), -15 * (1 - math.cos(1.0))], dtype=torch.float64)
    torch.testing.assert_close(positions[-1], expected, atol=1e-5, rtol=0)


@pytest.mark.parametrize("omega", [0.3, 1e-3, 1e-4, 1e-5, 3e-6, 1.1e-6, -2e-6, 5e-7, 0.0])
@pytest.mark.parametrize("heading", [0.0, 1.0, 2.5, 4.0])
def test_exact_arc_stays_accurate_for_tiny_yaw_rates(omega, heading):
    # float64 reference: x = v/omega (sin(psi + omega) - sin psi), y = -v/omega (cos(psi + omega) - cos psi).
    if omega == 0.0:
        expected = [15 * math.cos(heading), 15 * math.sin(heading)]
    else:
        radius = 15 / omega
        expected = [
            radius * (math.sin(heading + omega) - math.sin(heading)),
            -radius * (math.cos(heading + omega) - math.cos(heading)),
        ]
    position, _ = integrate(
        torch.zeros(1, 2), torch.tensor([[heading]]), torch.tensor([[omega]]), speed=SPEED, dt=DT, integrator="exact"
    )
    # The substep points of the swept collision test come from the same closed form.
    points = arc_points(
        torch.zeros(1, 2), torch.tensor([[heading]]), torch.tensor([[omega]]), speed=SPEED, times=torch.tensor([0.5, 1.0])
    )
    torch.testing.assert_close(position[0].double(), torch.tensor(expected, dtype=torch.float64), atol=1e-4, rtol=0)
    torch.testing.assert_close(points[0, 1].double(), torch.tensor(expected, dtype=torch.float64), atol=1e-4, rtol=0)
    half_chord = 7.5 if omega == 0.0 else 2 * 15 / abs(omega) * math.sin(abs(omega) * 0.25)  # after 0.5 s
    assert float(points[0, 0].norm()) == pytest.approx(half_chord, abs=1e-4)


def test_rk4_matches_the_closed_form_step():
    position = torch.tensor([[3.0, -4.0]])
    heading = torch.tensor([[0.7]])
    omega = torch.tensor([[0.9]])
    rk4_position, rk4_heading = rk4_step(position, heading, omega, speed=SPEED, dt=DT)
    exact = arc_points(position, heading, omega, speed=SPEED, times=torch.tensor([DT]))[:, 0]
    # The Simpson bound: 15 * 0.9^4 / 2880 = 3.4e-3 m.
    assert (rk4_position - exact).norm() < 3.5e-3
    torch.testing.assert_close(rk4_heading, torch.tensor([[1.6]]))


def test_heading_wraps_to_zero_two_pi():
    _, headings = fly([1.0] * 7, integrator="rk4")
    assert headings[-1].item() == pytest.approx(7.0 - 2 * math.pi, abs=1e-5)
    _, headings = fly([-1.0], heading=0.0)
    assert headings[-1].item() == pytest.approx(2 * math.pi - 1.0, abs=1e-5)


@pytest.mark.parametrize("integrator", ["rk4", "exact"])
def test_tiny_negative_heading_wraps_below_two_pi(integrator):
    # 1e-8 - 2e-8 = -1e-8; remainder(-1e-8, 2π) rounds to float32(2π) > 2π unless folded back onto 0.
    _, heading = integrate(
        torch.zeros(1, 2), torch.tensor([[1e-8]]), torch.tensor([[-2e-8]]), speed=SPEED, dt=DT, integrator=integrator
    )
    assert 0.0 <= heading.double().item() < 2 * math.pi


def test_wrap_heading_by_hand():
    headings = torch.tensor([-1e-8, 0.0, 1.0, TWO_PI, 7.0, -7.0, -1e-3])
    wrapped = wrap_heading(headings).double()
    assert ((wrapped >= 0) & (wrapped < 2 * math.pi)).all()
    expected = torch.tensor([0.0, 0.0, 1.0, 0.0, 7 - TWO_PI, 2 * TWO_PI - 7, TWO_PI - 1e-3], dtype=torch.float64)
    torch.testing.assert_close(wrapped, expected, atol=1e-6, rtol=0)


@settings(max_examples=50, deadline=None)
@given(
    heading=st.floats(-10.0, 10.0, width=32),
    omega=st.floats(-1.0, 1.0, width=32),
    integrator=st.sampled_from(["rk4", "exact"]),
)
def test_one_step_flies_the_chord_of_the_arc(heading, omega, integrator):
    start = torch.tensor([[10.0, -20.0]])
    position, new_heading = integrate(
        start, torch.tensor([[heading]]), torch.tensor([[omega]]), speed=SPEED, dt=DT, integrator=integrator
    )
    displacement = (position - start).double().norm().item()
    # Constant speed along an arc of angle omega*dt: chord = 2 v/omega sin(omega dt / 2) <= v dt.
    chord = SPEED * DT if omega == 0 else 2 * SPEED / abs(omega) * math.sin(abs(omega) * DT / 2)
    assert displacement <= SPEED * DT + 1e-4
    assert displacement == pytest.approx(chord, abs=1e-2 if integrator == "rk4" else 1e-4)
    assert 0.0 <= new_heading.double().item() < 2 * math.pi
    expected_heading = (heading + omega * DT) % (2 * math.pi)
    difference = abs(new_heading.item() - expected_heading)
    assert min(difference, 2 * math.pi - difference) < 1e-5
