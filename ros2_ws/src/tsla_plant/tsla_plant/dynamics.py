"""Nonlinear cart-pole equations of motion (CTMS form, errata-consistent).

State ``s = [x, xdot, theta, thetadot]``: cart position [m] and velocity [m/s], pole angle
[rad] measured from the *downward* vertical (upright = pi, not wrapped) and its rate
[rad/s]. Inputs: the force F on the cart [N] and a torque tau on the pole hinge [N m],
positive in the sense of increasing theta (a knock on the pendulum).

.. math::

    (M + m)\\ddot x + b\\dot x + m l\\ddot\\theta\\cos\\theta - m l\\dot\\theta^2\\sin\\theta = F

    (I + m l^2)\\ddot\\theta + m g l\\sin\\theta = -m l\\ddot x\\cos\\theta + \\tau

The track's end stops (:func:`end_stop`) add an inelastic impact of the cart at
``|x| = track_end``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from tsla_msgs_py.types import FloatArray
from tsla_plant.params import PendulumParams

State = tuple[float, float, float, float]


def accelerations(p: PendulumParams, xdot: float, theta: float, thetadot: float,
                  force: float, torque: float = 0.0) -> tuple[float, float]:
    """Solve the two equations of motion for (xddot [m/s^2], thetaddot [rad/s^2]).

    The mass matrix ``[[M+m, m l cos], [m l cos, I + m l^2]]`` is inverted in closed form;
    its determinant ``(M+m)(I+m l^2) - (m l cos)^2`` is positive for every theta.
    """
    M, m, b, l, inertia, g = (p.cart_mass, p.pole_mass, p.cart_friction, p.pole_length,
                              p.pole_inertia, p.gravity)
    c = math.cos(theta)
    s = math.sin(theta)
    ml = m * l
    a11 = M + m
    a12 = ml * c
    a22 = inertia + m * l * l
    r1 = force - b * xdot + ml * thetadot * thetadot * s
    r2 = torque - m * g * l * s
    det = a11 * a22 - a12 * a12
    xdd = (a22 * r1 - a12 * r2) / det
    tdd = (a11 * r2 - a12 * r1) / det
    return xdd, tdd


def derivatives(p: PendulumParams, state: FloatArray | State, force: float,
                torque: float = 0.0) -> FloatArray:
    """Time derivative of the state, ``ds/dt = f(s, F, tau)``.

    Parameters
    ----------
    p : PendulumParams
        Physical parameters.
    state : array_like, shape (4,)
        ``[x, xdot, theta, thetadot]`` in [m, m/s, rad, rad/s].
    force : float
        Force on the cart [N].
    torque : float, optional
        Torque on the pole hinge [N m], positive towards increasing theta.

    Returns
    -------
    ndarray, shape (4,)
        ``[xdot, xddot, thetadot, thetaddot]``.
    """
    _, xdot, theta, thetadot = (float(v) for v in state)
    xdd, tdd = accelerations(p, xdot, theta, thetadot, force, torque)
    return np.array([xdot, xdd, thetadot, tdd])


def energy(p: PendulumParams, state: FloatArray | State) -> float:
    """Total mechanical energy [J], potential energy zero at the hinge height.

    .. math::

        E = \\tfrac12 (M+m)\\dot x^2 + m l\\cos\\theta\\,\\dot x\\dot\\theta
            + \\tfrac12 (I + m l^2)\\dot\\theta^2 - m g l\\cos\\theta
    """
    _, xdot, theta, thetadot = (float(v) for v in state)
    M, m, l, inertia, g = p.cart_mass, p.pole_mass, p.pole_length, p.pole_inertia, p.gravity
    return (0.5 * (M + m) * xdot**2 + m * l * math.cos(theta) * xdot * thetadot
            + 0.5 * (inertia + m * l**2) * thetadot**2 - m * g * l * math.cos(theta))


ForceLaw = Callable[[float], float]
"""Force on the cart as a function of the current cart velocity (the actuator)."""


def step_rk4(p: PendulumParams, state: State, dt: float, force_law: ForceLaw,
             torque: float = 0.0) -> tuple[State, float]:
    """One classical Runge-Kutta 4 step of length ``dt`` [s].

    Parameters
    ----------
    p : PendulumParams
        Physical parameters.
    state : tuple of 4 floats
        State at the start of the step.
    dt : float
        Step length [s].
    force_law : callable
        ``F = force_law(xdot)``, evaluated at each stage (the actuator; for a constant
        force, a function that ignores its argument).
    torque : float
        Hinge torque held over the step [N m].

    Returns
    -------
    new_state : tuple of 4 floats
        The state after ``dt``.
    mean_force : float
        The RK4-weighted mean of the stage forces, i.e. the applied force averaged
        over the step [N].
    """
    x, v, th, w = state
    f1 = force_law(v)
    a1, b1 = accelerations(p, v, th, w, f1, torque)
    h = 0.5 * dt
    v2, th2, w2 = v + h * a1, th + h * w, w + h * b1
    f2 = force_law(v2)
    a2, b2 = accelerations(p, v2, th2, w2, f2, torque)
    v3, th3, w3 = v + h * a2, th + h * w2, w + h * b2
    f3 = force_law(v3)
    a3, b3 = accelerations(p, v3, th3, w3, f3, torque)
    v4, th4, w4 = v + dt * a3, th + dt * w3, w + dt * b3
    f4 = force_law(v4)
    a4, b4 = accelerations(p, v4, th4, w4, f4, torque)
    k = dt / 6.0
    new = (x + k * (v + 2 * v2 + 2 * v3 + v4),
           v + k * (a1 + 2 * a2 + 2 * a3 + a4),
           th + k * (w + 2 * w2 + 2 * w3 + w4),
           w + k * (b1 + 2 * b2 + 2 * b3 + b4))
    return new, (f1 + 2 * f2 + 2 * f3 + f4) / 6.0


def end_stop(p: PendulumParams, state: State, track_end: float) -> tuple[State, bool]:
    r"""The track's end stops: an inelastic impact of the cart at ``|x| = track_end`` [m].

    A cart past a stop is put back on it, ``x = sign(x) track_end``. If it is moving
    outward (``x xdot > 0``) it stops dead there (coefficient of restitution 0: the bumper
    absorbs the impact), and the pendulum takes the impulse of that sudden stop:

    .. math::

        \dot x^+ = 0, \qquad
        \dot\theta^+ = \dot\theta^- - \frac{m l\cos\theta}{I + m l^2}
                        (\dot x^+ - \dot x^-)
                      = \dot\theta^- + \frac{m l\cos\theta}{I + m l^2}\,\dot x^-,
        \qquad \theta^+ = \theta^-.

    Derivation: the impact lasts an instant, so the positions do not change and every finite
    force (gravity, the motor, friction, the hinge torque) gives no impulse; only the stop's
    impulse on the cart acts, and the hinge passes its reaction to the pendulum. That
    reaction acts *at* the hinge, so it has no moment about the hinge, and the pendulum's
    angular momentum about the hinge is conserved through the impact. With the centre of mass
    at ``r = l (sin theta, -cos theta)`` from the hinge and velocity
    ``(xdot + l cos theta thetadot, l sin theta thetadot)``, that momentum is
    :math:`H = (I + m l^2)\dot\theta + m l\cos\theta\,\dot x`, and
    :math:`\Delta H = 0` gives the rule above (the integral over the impact of the second
    equation of motion of the module docstring, whose other terms are finite). Sign: hanging
    (``cos theta = 1``), a cart stopped while moving towards +x leaves the bob swinging on
    towards +x (``thetadot`` grows); upright (``cos theta = -1``) the bob is above the hinge
    and falls on over the stop (``thetadot`` falls). A cart past a stop but already moving
    back in keeps its velocity.

    Parameters
    ----------
    p : PendulumParams
        Physical parameters (m, l, I).
    state : tuple of 4 floats
        ``[x, xdot, theta, thetadot]`` [m, m/s, rad, rad/s] after an integration step.
    track_end : float
        Distance of each stop from the track's centre [m], > 0 (``inf``: no stops).

    Returns
    -------
    new_state : tuple of 4 floats
        The state after the impact (``state`` itself where the cart is within the stops).
    at_end : bool
        The cart was past a stop (and has been put back on it).
    """
    x, v, th, w = state
    if not abs(x) > track_end:
        return state, False
    if x * v > 0.0:
        m, l = p.pole_mass, p.pole_length
        w = w + (m * l / (p.pole_inertia + m * l * l)) * math.cos(th) * v
        v = 0.0
    return (math.copysign(track_end, x), v, th, w), True


def end_stops(Z: FloatArray, track_end: float, gain: FloatArray) -> FloatArray:
    """:func:`end_stop` for N carts at once, with its arithmetic.

    Parameters
    ----------
    Z : ndarray, shape (4, N)
        Rows ``x [m], xdot [m/s], theta [rad], thetadot [rad/s]``.
    track_end : float
        The stops [m], shared by the batch.
    gain : ndarray, shape (N,)
        ``m l / (I + m l^2)`` of each case [1/m].

    Returns
    -------
    ndarray, shape (4, N)
        The states after the impacts (``Z`` itself where no cart is past a stop).
    """
    x, v, th, w = Z[0], Z[1], Z[2], Z[3]
    past = np.abs(x) > track_end
    if not past.any():
        return Z
    hit = past & (x * v > 0.0)
    out: FloatArray = np.stack([np.where(past, np.copysign(track_end, x), x),
                                np.where(hit, 0.0, v), th,
                                np.where(hit, w + gain * np.cos(th) * v, w)])
    return out


def wrap_angle(angle: float) -> float:
    """Wrap an angle [rad] to (-pi, pi]."""
    a = math.fmod(angle + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def to_deviation(state: FloatArray | State) -> FloatArray:
    """Measured state ``[x, xdot, theta, thetadot]`` -> deviation ``[x, xdot, phi, phidot]``.

    ``phi = theta - pi`` wrapped to (-pi, pi]: the deviation from upright that the linear
    model, the LQR and the ANFIS use.
    """
    x, xdot, theta, thetadot = (float(v) for v in state)
    return np.array([x, xdot, wrap_angle(theta - math.pi), thetadot])


def from_deviation(dev: FloatArray | State) -> FloatArray:
    """Deviation state ``[x, xdot, phi, phidot]`` -> measured state (theta = phi + pi)."""
    x, xdot, phi, phidot = (float(v) for v in dev)
    return np.array([x, xdot, phi + math.pi, phidot])
