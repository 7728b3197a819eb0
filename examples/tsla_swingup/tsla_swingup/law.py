"""Energy-based swing-up with a catch by LQR near upright (plain Python, no ROS import).

Åström & Furuta (2000), "Swinging up a pendulum by energy control", Automatica 36(2):
drive the pendulum's own energy to that of the upright rest, then catch it with a linear
regulator. On the cart-pole of :mod:`tsla_plant.dynamics`, with the deviation state
``[x, xdot, phi, phidot]`` (phi = theta - pi wrapped to (-pi, pi], 0 upright) and
``J = I + m l^2`` (the pole's inertia about the hinge):

.. math::

    E = \\tfrac12 J \\dot\\phi^2 + m g l (\\cos\\phi - 1)

is 0 at the upright rest and ``-2 m g l`` hanging at rest. The pole's equation
``J \\ddot\\phi - m g l \\sin\\phi = m l \\ddot x \\cos\\phi`` gives
``dE/dt = m l \\ddot x \\dot\\phi \\cos\\phi``: a cart acceleration

.. math::

    a = \\mathrm{sat}_{a_{max}}\\big(k_E\\,(E_0 - E)/(m g l)\\;
        \\mathrm{sign}(\\dot\\phi \\cos\\phi)\\big) - k_x x - k_v \\dot x

pumps energy in (the first term, with ``E_0`` a little above 0 so that the pole passes
over the top rather than stopping short) while a spring and damper on the cart keep it on
the track. The force that gives this acceleration on the design model is the cart's
equation solved for F (inverse dynamics, viscous friction included):

.. math::

    F = (M + m) a + b \\dot x - m l \\ddot\\phi \\cos\\phi + m l \\dot\\phi^2 \\sin\\phi,
    \\qquad \\ddot\\phi = (m g l \\sin\\phi + m l a \\cos\\phi) / J

Catch: when ``|phi| < catch_angle`` and ``|phidot| < catch_rate`` (Quanser's IP02
self-erecting lab: 15 deg and 150 deg/s) the law becomes ``u = -K s`` with the LQR gain of
the same model (:func:`tsla_controllers.lqr.lqr_gain`), and stays so until ``|phi|``
exceeds ``release_angle`` (then it swings up again). The output is clipped to
``±force_limit`` [N].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import StrEnum

from tsla_controllers.lqr import lqr_gain
from tsla_controllers.registry import ControllerRecord
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.paramspec import Param, ParamType, Range
from tsla_msgs_py.types import FloatArray
from tsla_plant.params import PendulumParams

NAME = "swingup"
"""The controller's name (node, mux channel, scenario key)."""


class Mode(StrEnum):
    """What the law is doing."""

    SWING = "swing"
    CATCH = "catch"


def pole_energy(p: PendulumParams, phi: float, phidot: float) -> float:
    """The pole's energy about the hinge [J], 0 at the upright rest (module docstring)."""
    J = p.pole_inertia + p.pole_mass * p.pole_length**2
    return 0.5 * J * phidot**2 + p.pole_mass * p.gravity * p.pole_length * (math.cos(phi) - 1)


def force_for_acceleration(p: PendulumParams, state: FloatArray, a: float) -> float:
    """The cart force [N] that gives the cart the acceleration ``a`` [m/s^2] on the model.

    ``state`` is the deviation ``[x, xdot, phi, phidot]``; no hinge torque.
    """
    _, xdot, phi, phidot = (float(v) for v in state)
    m, l, g = p.pole_mass, p.pole_length, p.gravity
    J = p.pole_inertia + m * l**2
    c, s = math.cos(phi), math.sin(phi)
    phidd = (m * g * l * s + m * l * a * c) / J
    return ((p.cart_mass + m) * a + p.cart_friction * xdot - m * l * phidd * c
            + m * l * phidot**2 * s)


class SwingUpController:
    """Energy swing-up, LQR catch (module docstring).

    Parameters
    ----------
    params : PendulumParams
        The design model (the plant's).
    k_energy : float
        Energy gain k_E [m/s^2 per unit of E / (m g l)].
    a_max : float
        Largest pumping acceleration [m/s^2].
    energy_margin : float
        E_0 = energy_margin * m g l [-] (a little above 0: the pole goes over the top).
    k_x, k_v : float
        The cart's spring [1/s^2] and damper [1/s] during the swing-up.
    catch_angle, catch_rate : float
        Catch when ``|phi| <`` catch_angle [rad] and ``|phidot| <`` catch_rate [rad/s].
    release_angle : float
        Back to swinging when ``|phi| >`` release_angle [rad] (>= catch_angle).
    Q, R : LQR weights of the catch (4 diagonal entries or 16 row-major; R > 0).
    force_limit : float
        Output clip [N] (``inf``: none).
    """

    name = NAME

    def __init__(self, params: PendulumParams | None = None, *, k_energy: float = 20.0,
                 a_max: float = 4.0, energy_margin: float = 0.05, k_x: float = 12.0,
                 k_v: float = 4.0, catch_angle: float = math.radians(15.0),
                 catch_rate: float = math.radians(150.0),
                 release_angle: float = math.radians(30.0),
                 Q: Sequence[float] = (50.0, 0.0, 100.0, 0.0), R: float = 1.0,
                 force_limit: float = math.inf) -> None:
        if release_angle < catch_angle:
            raise ValueError(f"release_angle={release_angle!r} rad is below catch_angle="
                             f"{catch_angle!r} rad: give release_angle >= catch_angle")
        self.params = params or PendulumParams()
        self.k_energy = float(k_energy)
        self.a_max = float(a_max)
        self.k_x, self.k_v = float(k_x), float(k_v)
        self.catch_angle, self.catch_rate = float(catch_angle), float(catch_rate)
        self.release_angle = float(release_angle)
        self.force_limit = float(force_limit)
        p = self.params
        self.mgl = p.pole_mass * p.gravity * p.pole_length
        self.e0 = float(energy_margin) * self.mgl
        self.K = lqr_gain(p, list(Q), R)
        self.mode = Mode.SWING

    def reset(self) -> None:
        """Start swinging again."""
        self.mode = Mode.SWING

    def track(self, applied_force: float) -> None:
        """Nothing to align: the law has no integrator."""

    def swing_acceleration(self, state: FloatArray) -> float:
        """The cart acceleration of the swing-up [m/s^2] (module docstring)."""
        x, xdot, phi, phidot = (float(v) for v in state)
        e = pole_energy(self.params, phi, phidot)
        w = phidot * math.cos(phi)
        # at rest hanging w = 0: push one way to start the swing
        direction = 1.0 if w >= 0.0 else -1.0
        pump = self.k_energy * (self.e0 - e) / self.mgl * direction
        pump = max(-self.a_max, min(self.a_max, pump))
        return pump - self.k_x * x - self.k_v * xdot

    def compute(self, t: float, state: FloatArray) -> float:
        phi, phidot = float(state[2]), float(state[3])
        if self.mode is Mode.SWING:
            if abs(phi) < self.catch_angle and abs(phidot) < self.catch_rate:
                self.mode = Mode.CATCH
        elif abs(phi) > self.release_angle:
            self.mode = Mode.SWING
        if self.mode is Mode.CATCH:
            k = self.K
            u = -(k[0] * state[0] + k[1] * state[1] + k[2] * state[2] + k[3] * state[3])
        else:
            u = force_for_acceleration(self.params, state, self.swing_acceleration(state))
        return max(-self.force_limit, min(self.force_limit, float(u)))


# ---------------------------------------------------------------------------- the plugin
DOUBLE = ParamType.DOUBLE
POSITIVE = Range(0.0, None, low_open=True)
NON_NEGATIVE = Range(0.0, None)

PARAMS: tuple[Param, ...] = (
    Param("k_energy", DOUBLE, 20.0, "energy gain k_E of the swing-up", "m/s^2",
          range=NON_NEGATIVE),
    Param("a_max", DOUBLE, 4.0, "largest pumping acceleration of the cart", "m/s^2",
          range=POSITIVE),
    Param("energy_margin", DOUBLE, 0.05, "E_0 / (m g l): the target energy above the "
          "upright rest's", "", range=Range(0.0, 1.0)),
    Param("k_x", DOUBLE, 12.0, "cart spring during the swing-up (keeps it on the track)",
          "1/s^2", range=NON_NEGATIVE),
    Param("k_v", DOUBLE, 4.0, "cart damper during the swing-up", "1/s", range=NON_NEGATIVE),
    Param("catch_angle", DOUBLE, math.radians(15.0), "catch by LQR when |phi| is below "
          "this (IP02 self-erecting lab: 15 deg)", "rad", range=Range(0.0, math.pi / 2,
                                                                         low_open=True)),
    Param("catch_rate", DOUBLE, math.radians(150.0), "and |phidot| below this (IP02 lab: "
          "150 deg/s)", "rad/s", range=POSITIVE),
    Param("release_angle", DOUBLE, math.radians(30.0), "back to swinging when |phi| exceeds "
          "this (>= catch_angle)", "rad", range=Range(0.0, math.pi, low_open=True)),
    Param("Q", ParamType.DOUBLE_ARRAY, (50.0, 0.0, 100.0, 0.0), "LQR state weight of the "
          "catch, diagonal [x, xdot, phi, phidot]", "1/m^2, s^2/m^2, 1/rad^2, s^2/rad^2",
          range=NON_NEGATIVE, lengths=(4,)),
    Param("R", DOUBLE, 1.0, "LQR input weight of the catch", "1/N^2", range=POSITIVE),
    Param("force_limit", DOUBLE, math.inf, "output clip: |u| <= this (.inf: none)", "N",
          range=POSITIVE, allow_inf=True),
)
"""The law's parameters (``ros2 param describe /swingup k_energy``: ranges and units)."""


def build(values: ParamValues) -> SwingUpController:
    """The law from validated values, designed on the nominal model (raises ``ValueError``
    for a release angle below the catch angle)."""
    return SwingUpController(
        k_energy=values["k_energy"], a_max=values["a_max"],
        energy_margin=values["energy_margin"], k_x=values["k_x"], k_v=values["k_v"],
        catch_angle=values["catch_angle"], catch_rate=values["catch_rate"],
        release_angle=values["release_angle"], Q=list(values["Q"]), R=values["R"],
        force_limit=values["force_limit"])


RECORD = ControllerRecord(
    name=NAME,
    display="Swing-up",
    description="energy swing-up (Astrom & Furuta 2000) with an LQR catch near upright",
    params=PARAMS,
    factory=build,
)
"""The registry record (entry point ``swingup = tsla_swingup.law:RECORD``)."""


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_swingup swingup``: the law as a ROS node until Ctrl-C; exit code."""
    from tsla_controllers.nodes.controller_node import run_law

    return run_law(NAME, args)
