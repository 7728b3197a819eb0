r"""Dry friction of the cart: Coulomb (kinetic) and static friction, integrated without chatter.

Beside the viscous term ``b xdot`` of the model, the cart feels

.. math::

    F_f = -F_c \operatorname{sign}(\dot x) \quad (\dot x \ne 0), \qquad
    |F_f| \le F_s^* = \max(F_s, F_c) \quad (\dot x = 0, \text{stuck})

A plain ``sign`` inside a fixed-step integrator chatters: every step overshoots zero
velocity and the friction flips. The stick phase is therefore a state of its own
(Karnopp's model), handled per RK4 sub-step:

- **slipping**: the friction direction is frozen at the sign of ``xdot`` at the start of
  the sub-step (smooth dynamics inside the step, so RK4 keeps its order). If ``xdot``
  changes sign during the step, the cart stops (``xdot = 0``) when the force needed to
  hold it there is within ``F_s^*``, and becomes **stuck**; otherwise it keeps slipping
  with the new direction (an O(h) error at the reversal, ``h`` = sub-step).
- **stuck**: the cart is held (``x`` fixed, ``xdot = 0``) and only the pendulum moves, with
  the cart's acceleration zero. The holding force follows from the first equation of
  motion with ``xddot = 0`` (:func:`holding_force`); when it exceeds ``F_s^*`` the cart
  breaks away in the direction the other forces push it.

With ``F_c = F_s = 0`` this module is not used and the model is the paper's.
"""

from __future__ import annotations

import math

from tsla_plant.dynamics import ForceLaw, State, step_rk4
from tsla_plant.params import PendulumParams


def pendulum_acceleration(p: PendulumParams, theta: float, torque: float) -> float:
    """``thetaddot`` with the cart held still: ``(tau - m g l sin theta) / (I + m l^2)``."""
    m, l = p.pole_mass, p.pole_length
    return (torque - m * p.gravity * l * math.sin(theta)) / (p.pole_inertia + m * l * l)


def holding_force(p: PendulumParams, theta: float, thetadot: float, force: float,
                  torque: float) -> float:
    r"""Friction force [N] that keeps the cart at rest (``xdot = xddot = 0``).

    From :math:`(M+m)\ddot x + b\dot x + m l\ddot\theta\cos\theta - m l\dot\theta^2\sin\theta
    = F + F_f` with :math:`\ddot x = \dot x = 0`:
    :math:`F_f = m l(\ddot\theta\cos\theta - \dot\theta^2\sin\theta) - F`.
    """
    ml = p.pole_mass * p.pole_length
    tdd = pendulum_acceleration(p, theta, torque)
    return ml * (tdd * math.cos(theta) - thetadot * thetadot * math.sin(theta)) - force


def _pendulum_rk4(p: PendulumParams, theta: float, w: float, h: float,
                  torque: float) -> tuple[float, float]:
    b1 = pendulum_acceleration(p, theta, torque)
    t2, w2 = theta + 0.5 * h * w, w + 0.5 * h * b1
    b2 = pendulum_acceleration(p, t2, torque)
    t3, w3 = theta + 0.5 * h * w2, w + 0.5 * h * b2
    b3 = pendulum_acceleration(p, t3, torque)
    t4, w4 = theta + h * w3, w + h * b3
    b4 = pendulum_acceleration(p, t4, torque)
    k = h / 6.0
    return theta + k * (w + 2 * w2 + 2 * w3 + w4), w + k * (b1 + 2 * b2 + 2 * b3 + b4)


def step_with_dry_friction(p: PendulumParams, state: State, h: float, force_law: ForceLaw,
                           torque: float, stuck: bool) -> tuple[State, float, bool]:
    """One sub-step of length ``h`` [s] with Coulomb and static friction on the cart.

    Parameters
    ----------
    p : PendulumParams
        With ``coulomb_friction`` and/or ``static_friction`` > 0.
    state : tuple of 4 floats
        ``[x, xdot, theta, thetadot]`` at the start of the sub-step.
    force_law : callable
        ``F = force_law(xdot)``: actuator plus disturbance force on the cart [N].
    torque : float
        Hinge torque [N m].
    stuck : bool
        The cart is held by static friction at the start of the sub-step.

    Returns
    -------
    (new_state, mean_force, stuck)
        ``mean_force`` is the RK4 mean of ``force_law`` over the sub-step (friction not
        included), as :func:`tsla_plant.dynamics.step_rk4` returns it.
    """
    x, v, th, w = state
    limit = max(p.static_friction, p.coulomb_friction)
    if stuck or v == 0.0:
        f0 = force_law(0.0)
        need = holding_force(p, th, w, f0, torque)
        if abs(need) <= limit:
            th2, w2 = _pendulum_rk4(p, th, w, h, torque)
            return (x, 0.0, th2, w2), f0, True
        direction = -1.0 if need > 0 else 1.0  # the cart breaks away where it is pushed
    else:
        direction = 1.0 if v > 0 else -1.0
    fc = p.coulomb_friction * direction

    def with_friction(xdot: float) -> float:
        return force_law(xdot) - fc

    new, mean = step_rk4(p, state, h, with_friction, torque)
    stuck_now = False
    if new[1] * direction < 0.0:  # the velocity went through zero in this sub-step
        f0 = force_law(0.0)
        if abs(holding_force(p, new[2], new[3], f0, torque)) <= limit:
            new = (new[0], 0.0, new[2], new[3])
            stuck_now = True
    return new, mean + fc, stuck_now
