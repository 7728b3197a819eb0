"""Dry friction (Coulomb + static, Karnopp): sticking, breakaway against solve_ivp, no chatter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tsla_plant import PendulumParams, derivatives, energy, integrate
from tsla_plant.friction import holding_force

FC, FS = 0.3, 0.5
P = PendulumParams(coulomb_friction=FC, static_friction=FS)


def test_a_force_below_breakaway_leaves_the_cart_exactly_still() -> None:
    """Pendulum hanging at rest, 0.4 N < F_s pushes: the cart does not move at all."""
    traj = integrate(2.0, P, initial_state=[0.1, 0, 0.0, 0], controller=lambda t, s: 0.4)
    assert np.all(traj.states[:, 0] == 0.1)
    assert np.all(traj.states[:, 1] == 0.0)


def test_holding_force_is_the_first_equation_of_motion_at_rest() -> None:
    """With xdot = xddot = 0 the first equation gives the friction that holds the cart."""
    th, thd, force, tau = 2.5, 1.3, 0.7, 0.02
    m, l, inertia, g = P.pole_mass, P.pole_length, P.pole_inertia, P.gravity
    tdd = (tau - m * g * l * math.sin(th)) / (inertia + m * l * l)
    hand = m * l * tdd * math.cos(th) - m * l * thd**2 * math.sin(th) - force
    assert holding_force(P, th, thd, force, tau) == pytest.approx(hand, rel=1e-12)


def test_breakaway_then_slip_matches_solve_ivp() -> None:
    """1.2 N > F_s: the cart slips forward from the start; friction is then -F_c throughout,
    so the model is smooth and solve_ivp (DOP853, tight) is an independent reference."""
    force = 1.2
    traj = integrate(1.0, P, initial_state=[0, 0, 0.0, 0], controller=lambda t, s: force,
                     rate_hz=200, substeps=10)
    assert np.all(traj.states[1:, 1] > 0)  # slipping forward the whole time

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        return derivatives(PendulumParams(), s, force - FC)

    ref = solve_ivp(rhs, (0, 1.0), [0, 0, 0.0, 0], method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=traj.t)
    np.testing.assert_allclose(traj.states, ref.y.T, atol=1e-8)


def test_a_coasting_cart_stops_and_stays_stopped_without_chatter() -> None:
    traj = integrate(3.0, P, initial_state=[0, 0.5, 0.0, 0], rate_hz=200, substeps=5)
    v = traj.states[:, 1]
    stop = int(np.argmax(v == 0.0))
    assert 0 < stop < len(v) - 100
    assert np.all(v[stop:] == 0.0)  # stuck for good: exactly zero, no sign flipping
    assert np.all(v[:stop] > 0.0)
    assert np.all(traj.states[stop:, 0] == traj.states[stop, 0])


def test_energy_balance_with_coulomb_friction() -> None:
    """dE/dt = F xdot - b xdot^2 - F_c |xdot| while slipping (work-energy theorem)."""
    p = PendulumParams(coulomb_friction=FC)  # F_s = F_c
    traj = integrate(1.5, p, initial_state=[0, 0.8, math.pi - 0.3, 0],
                     controller=lambda t, s: 2.0 + 0.5 * math.sin(3 * t), rate_hz=1000,
                     substeps=4)
    xd = traj.states[:, 1]
    assert np.all(xd[1:] > 0)  # one direction: the test does not cross a reversal
    e = np.array([energy(p, s) for s in traj.states])
    mid = 0.5 * (xd[:-1] + xd[1:])
    power = (traj.commands * mid - p.cart_friction * 0.5 * (xd[:-1] ** 2 + xd[1:] ** 2)
             - FC * mid)
    work = np.concatenate([[0], np.cumsum(power * np.diff(traj.t))])
    np.testing.assert_allclose(e - e[0], work, atol=2e-5)


def test_no_dry_friction_is_the_papers_model_bit_for_bit() -> None:
    a = integrate(2.0, PendulumParams(), initial_state=[0, 0.2, math.pi - 0.2, 0],
                  controller=lambda t, s: 0.3)
    b = integrate(2.0, PendulumParams(coulomb_friction=0.0, static_friction=0.0),
                  initial_state=[0, 0.2, math.pi - 0.2, 0], controller=lambda t, s: 0.3)
    np.testing.assert_array_equal(a.states, b.states)
