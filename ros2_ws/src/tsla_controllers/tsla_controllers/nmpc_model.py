r"""The NMPC's prediction model in CasADi: the plant's nonlinear dynamics and actuator (no ROS).

The state is the plant's ``s = [x, xdot, theta, thetadot]`` (theta from the downward
vertical, upright = pi, not wrapped), the input the amplifier voltage ``V`` held over a
shooting interval (``dc_motor``), or the force itself (``ideal``). The equations are those of
:func:`tsla_plant.dynamics.accelerations` (the mass matrix inverted in closed form) with the
cart force of :meth:`tsla_plant.actuator.Actuator.force`, re-evaluated at the stage's cart
velocity as the plant's RK4 does:

.. math::

    F = k_V V - c_{emf}\dot x \quad (k_V = \text{force\_per\_volt [N/V]},\;
        c_{emf} = \text{damping [N s/m]})

    (M + m)\ddot x + b\dot x + m l\ddot\theta\cos\theta - m l\dot\theta^2\sin\theta = F

    (I + m l^2)\ddot\theta + m g l\sin\theta = -m l\ddot x\cos\theta

Every constant comes from :class:`tsla_plant.params.PendulumParams` and
:class:`tsla_plant.actuator.ActuatorParams` (nothing is retyped); the tests compare
:func:`derivative_function` with :func:`tsla_plant.dynamics.derivatives` at random states.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.params import PendulumParams

if TYPE_CHECKING:
    import casadi


def input_gain(actuator: ActuatorParams) -> tuple[float, float]:
    """``(k_V [N/V], c_emf [N s/m])`` of the cart force ``F = k_V u - c_emf xdot``.

    ``dc_motor``: the actuator's :attr:`~ActuatorParams.force_per_volt` and
    :attr:`~ActuatorParams.damping`; ``ideal``: ``(1, 0)`` (the input is the force).
    """
    if actuator.kind is ActuatorKind.DC_MOTOR:
        return actuator.force_per_volt, actuator.damping
    return 1.0, 0.0


def derivative_function(params: PendulumParams, actuator: ActuatorParams
                        ) -> casadi.Function:
    """``f(s (4,), u) -> ds/dt (4,)`` as a ``casadi.Function`` (SX), module equations."""
    import casadi as ca

    s = ca.SX.sym("s", 4)
    u = ca.SX.sym("u")
    p = params
    kv, cemf = input_gain(actuator)
    ml = p.pole_mass * p.pole_length
    a11 = p.cart_mass + p.pole_mass
    a22 = p.pole_inertia + p.pole_mass * p.pole_length * p.pole_length
    xdot, theta, thetadot = s[1], s[2], s[3]
    c = ca.cos(theta)
    sn = ca.sin(theta)
    force = kv * u - cemf * xdot
    a12 = ml * c
    r1 = force - p.cart_friction * xdot + ml * thetadot * thetadot * sn
    r2 = -p.pole_mass * p.gravity * p.pole_length * sn
    det = a11 * a22 - a12 * a12
    xdd = (a22 * r1 - a12 * r2) / det
    tdd = (a11 * r2 - a12 * r1) / det
    return ca.Function("f", [s, u], [ca.vertcat(xdot, xdd, thetadot, tdd)], ["s", "u"],
                       ["sdot"])


def rk4_function(params: PendulumParams, actuator: ActuatorParams, interval: float,
                 substeps: int) -> casadi.Function:
    """``F(s, u) -> s(t + interval)``: ``substeps`` classical RK4 steps with ``u`` held.

    As :func:`tsla_plant.dynamics.step_rk4`, the actuator force is re-evaluated at every
    stage's cart velocity (it is part of ``f``).
    """
    import casadi as ca

    f = derivative_function(params, actuator)
    s = ca.SX.sym("s", 4)
    u = ca.SX.sym("u")
    h = interval / substeps
    z = s
    for _ in range(substeps):
        k1 = f(z, u)
        k2 = f(z + 0.5 * h * k1, u)
        k3 = f(z + 0.5 * h * k2, u)
        k4 = f(z + h * k3, u)
        z = z + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("F", [s, u], [z], ["s", "u"], ["s_next"])
