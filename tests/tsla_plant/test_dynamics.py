"""The nonlinear model against references: energy conservation and scipy's solve_ivp."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tsla_plant import PendulumParams, derivatives, energy, integrate
from tsla_plant.dynamics import from_deviation, to_deviation, wrap_angle


def test_upright_and_hanging_are_equilibria() -> None:
    p = PendulumParams()
    for theta in (0.0, math.pi):
        np.testing.assert_allclose(derivatives(p, [0.3, 0, theta, 0], 0.0), 0, atol=1e-12)


def test_equations_hold_at_random_states() -> None:
    """The solved accelerations satisfy both equations of the errata, term by term."""
    p = PendulumParams()
    rng = np.random.default_rng(1)
    M, m, b, l, I, g = 0.5, 0.2, 0.1, 0.3, 0.006, 9.8
    for _ in range(20):
        x, xd, th, thd = rng.normal(size=4) * [1, 2, 3, 5]
        F, tau = rng.normal(size=2)
        _, xdd, _, thdd = derivatives(p, [x, xd, th, thd], F, tau)
        e1 = (M + m) * xdd + b * xd + m * l * thdd * math.cos(th) - m * l * thd**2 * math.sin(th)
        e2 = (I + m * l**2) * thdd + m * g * l * math.sin(th) + m * l * xdd * math.cos(th)
        assert e1 == pytest.approx(F, abs=1e-9)
        assert e2 == pytest.approx(tau, abs=1e-9)


def test_energy_is_conserved_without_friction() -> None:
    p = PendulumParams(cart_friction=0.0)
    traj = integrate(10.0, p, initial_state=[0, 0, math.pi - 0.5, 0], rate_hz=200, substeps=5)
    e = np.array([energy(p, s) for s in traj.states])
    scale = abs(e[0]) + 0.5 * p.pole_mass * p.gravity * p.pole_length
    assert np.max(np.abs(e - e[0])) / scale < 1e-6
    # and the pendulum really swung (not a trivial test)
    assert np.ptp(traj.states[:, 2]) > 3.0


def test_energy_balance_with_friction_and_force() -> None:
    """dE/dt = F xdot - b xdot^2 along the trajectory (work-energy theorem)."""
    p = PendulumParams()
    traj = integrate(2.0, p, initial_state=[0, 0, math.pi - 0.3, 0],
                     controller=lambda t, s: 0.5 * math.sin(3 * t), rate_hz=1000, substeps=4)
    e = np.array([energy(p, s) for s in traj.states])
    xd = traj.states[:, 1]
    power = traj.commands * 0.5 * (xd[:-1] + xd[1:]) - p.cart_friction * (
        0.5 * (xd[:-1] ** 2 + xd[1:] ** 2))
    work = np.concatenate([[0], np.cumsum(power * np.diff(traj.t))])
    np.testing.assert_allclose(e - e[0], work, atol=2e-5)


def test_trajectory_matches_solve_ivp() -> None:
    p = PendulumParams()
    x0 = [0.0, 0.0, math.pi - 0.2, 0.0]
    traj = integrate(3.0, p, initial_state=x0, rate_hz=200, substeps=5)

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        return derivatives(p, s, 0.0)

    ref = solve_ivp(rhs, (0, 3.0), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=traj.t)
    assert ref.success
    np.testing.assert_allclose(traj.states, ref.y.T, atol=1e-6)
    assert abs(traj.states[-1, 2] - math.pi) > 1.0  # it fell


def test_closed_loop_with_force_matches_solve_ivp() -> None:
    """Zero-order hold: a piecewise-constant force, integrated tick by tick by scipy."""
    p = PendulumParams()
    x0 = [0.0, 0.0, math.pi + 0.1, 0.0]
    K = np.array([-34.641, -20.726, 67.034, 13.088])
    traj = integrate(2.0, p, initial_state=x0, controller=lambda t, d: float(-K @ d),
                     rate_hz=200, substeps=5)
    s = np.array(x0)
    for k in range(len(traj.commands)):
        u = float(-K @ to_deviation(s))
        assert u == pytest.approx(traj.commands[k], abs=1e-6)
        sol = solve_ivp(lambda _t, y, u=u: derivatives(p, y, u), (0, 0.005), s,
                        method="DOP853", rtol=1e-12, atol=1e-12)
        s = sol.y[:, -1]
        np.testing.assert_allclose(traj.states[k + 1], s, atol=1e-6)


def test_wrap_and_deviation() -> None:
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi + 0.1) == pytest.approx(-math.pi + 0.1)
    d = to_deviation([1, 2, 3 * math.pi + 0.1, 4])
    assert d[2] == pytest.approx(0.1)
    np.testing.assert_allclose(to_deviation(from_deviation([1, 2, 0.3, 4])), [1, 2, 0.3, 4])


def test_seeded_run_is_deterministic() -> None:
    rng = np.random.default_rng(42)
    noise = rng.normal(size=2000)
    runs = [integrate(5.0, initial_state=[0, 0, math.pi + 0.05, 0],
                      controller=lambda t, d: float(-np.array([-34.6, -20.7, 67.0, 13.1]) @ d),
                      disturbance=lambda t: (float(noise[round(t * 200) % 2000]), 0.0))
            for _ in range(2)]
    assert np.array_equal(runs[0].states, runs[1].states)
