"""PI and PID on the pole angle, in Simulink's parallel form, discretised at the sample time.

.. math::

    C(s) = K_p + \\frac{K_i}{s} + K_d \\frac{N s}{s + N}, \\qquad e = \\varphi_{ref} - \\varphi,
    \\qquad u = C(s)\\,e

Discretisation (state it, as Simulink's block does): the integrator is forward Euler
(Simulink's default, ``I[k+1] = I[k] + Ki e[k] Ts``); the derivative filter is backward
Euler, ``D[k] = (D[k-1] + Kd N (e[k] - e[k-1])) / (1 + N Ts)``, which is stable for any
``N Ts`` (the paper's N = 678.6 with Ts = 5 ms gives N Ts = 3.4, for which forward Euler's
filter would diverge). ``Ts`` is the time between successive samples (from their stamps).

Anti-windup is by clamping (conditional integration): the integrator does not move
while the output is saturated and the error would push it further into saturation.

The paper's gains (Table 3, Table 4 (PID gains)) are the defaults. The errata show that
the PI gains cannot stabilise this plant: PI is kept with the printed gains on purpose,
so that the reproduction is honest.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields

import numpy as np

from tsla_controllers.base import saturate
from tsla_controllers.errors import GainError
from tsla_msgs_py.types import FloatArray
from tsla_plant.params import PendulumParams

PAPER_PI = {"kp": 27.234, "ki": 85.597, "kd": 0.0, "n": 100.0}
"""Table 3. (N is irrelevant with kd = 0.)"""
PAPER_PID = {"kp": 36.887, "ki": 165.496, "kd": 1.505, "n": 678.646}
"""Table 4 (PID gains)."""


class PidController:
    """Discrete PID on the pole-angle deviation phi (the cart position is not controlled).

    Parameters
    ----------
    kp, ki, kd : float
        Proportional [N/rad], integral [N/(rad s)] and derivative [N s/rad] gains.
    n : float
        Derivative filter coefficient [1/s] (> 0).
    setpoint : float
        phi reference [rad] (0 = upright).
    output_limit : float
        |u| limit [N] (``inf``: none).
    sample_time : float
        Ts used for the very first sample [s]; afterwards the stamp difference is used.
    name : str
        ``pi`` or ``pid`` (for logs).
    """

    def __init__(self, kp: float = PAPER_PID["kp"], ki: float = PAPER_PID["ki"],
                 kd: float = PAPER_PID["kd"], n: float = PAPER_PID["n"], setpoint: float = 0.0,
                 output_limit: float = math.inf, sample_time: float = 0.005,
                 name: str = "pid") -> None:
        for key, value in (("kp", kp), ("ki", ki), ("kd", kd), ("setpoint", setpoint)):
            if not math.isfinite(value):
                raise GainError(key, value, "finite")
        if not (math.isfinite(n) and n > 0):
            raise GainError("n", n, "a finite number > 0 [1/s]")
        if not (output_limit > 0):
            raise GainError("output_limit", output_limit, "> 0 (.inf for none)")
        if not (math.isfinite(sample_time) and sample_time > 0):
            raise GainError("sample_time", sample_time, "a finite number > 0 [s]")
        self.kp, self.ki, self.kd, self.n = float(kp), float(ki), float(kd), float(n)
        self.setpoint = float(setpoint)
        self.output_limit = float(output_limit)
        self.sample_time = float(sample_time)
        self.name = name
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.derivative = 0.0
        self._e_prev: float | None = None
        self._t_prev: float | None = None
        self._track: float | None = None

    def track(self, applied_force: float) -> None:
        self._track = float(applied_force)

    def compute(self, t: float, state: FloatArray) -> float:
        e = self.setpoint - float(state[2])
        if self._t_prev is None or t <= self._t_prev:
            dt = self.sample_time
        else:
            dt = t - self._t_prev
        e_prev = e if self._e_prev is None else self._e_prev
        self.derivative = (self.derivative + self.kd * self.n * (e - e_prev)) / (1.0 + self.n * dt)
        p = self.kp * e
        if self._track is not None:
            # bumpless: choose the integrator so that this sample's output is the applied one
            self.integral = self._track - p - self.derivative
            self._track = None
        raw = p + self.integral + self.derivative
        u = saturate(raw, self.output_limit)
        saturated_further = (raw != u) and (raw * e > 0)
        if not saturated_further:
            self.integral += self.ki * e * dt
        self._e_prev, self._t_prev = e, t
        return u


ROUTH_POLYNOMIAL = "s^3 + a2 s^2 + (a1 + c Kp) s + (a0 + c Ki) (times s: the cart mode)"
"""The characteristic polynomial of the theta loop closed by PI (see :func:`pi_routh`)."""


@dataclass(frozen=True)
class PiRouth:
    """The errata's Routh test of PI on theta, from the model (:func:`pi_routh`).

    With ``Phi(s)/U(s) = c s / (s^3 + a2 s^2 + a1 s + a0)`` (one pole at 0 cancelled: the
    cart mode) and ``u = -(Kp + Ki/s) phi`` the closed loop is :data:`ROUTH_POLYNOMIAL`;
    Routh for a monic cubic needs every coefficient > 0 and
    ``a2 (a1 + c Kp) > a0 + c Ki``, i.e. ``Ki < ki_max = (a2 (a1 + c Kp) - a0) / c``.

    Attributes
    ----------
    pole_inertia : float
        I of the model used [kg m^2].
    c, a2, a1, a0 : float
        Normalised coefficients of ``Phi/U`` [1/s^k].
    kp, ki : float
        The gains tested [N/rad, N/(rad s)].
    ki_max : float
        Largest stable Ki at this Kp [N/(rad s)].
    max_real_pole : float
        Real part of the rightmost closed-loop pole [1/s].
    stable : bool
        ``ki < ki_max`` (and the other Routh conditions).
    """

    pole_inertia: float
    c: float
    a2: float
    a1: float
    a0: float
    kp: float
    ki: float
    ki_max: float
    max_real_pole: float
    stable: bool

    @property
    def polynomial(self) -> str:
        return ROUTH_POLYNOMIAL

    def to_dict(self) -> dict[str, float | bool | str]:
        out: dict[str, float | bool | str] = dict(asdict(self))
        out["polynomial"] = ROUTH_POLYNOMIAL
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> PiRouth:
        """Inverse of :meth:`to_dict` (``ValueError`` naming a missing or mistyped key)."""
        names = [f.name for f in fields(cls)]
        unknown = set(data) - set(names) - {"polynomial"}
        if unknown:
            raise ValueError(f"pi_routh: unknown keys {sorted(unknown)}")
        values: dict[str, float] = {}
        for name in names[:-1]:
            v = data.get(name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"pi_routh.{name}: expected a number, got {v!r}")
            values[name] = float(v)
        stable = data.get("stable")
        if not isinstance(stable, bool):
            raise ValueError(f"pi_routh.stable: expected true or false, got {stable!r}")
        return cls(**values, stable=stable)


def pi_routh(kp: float = PAPER_PI["kp"], ki: float = PAPER_PI["ki"],
             params: PendulumParams | None = None) -> PiRouth:
    """Routh test of PI on theta for the model's ``Phi(s)/U(s)`` (default: Table 3's gains).

    The errata show that the paper's PI gains cannot stabilise the plant: at Kp = 27.234,
    Routh needs Ki < about 4.5, and the rightmost closed-loop pole is at +1.7 1/s.
    """
    from tsla_plant.linear import transfer_functions

    p = params or PendulumParams()
    tf = transfer_functions(p)["theta"].normalised()
    c = float(tf.num[0])
    _, a2, a1, a0 = (float(v) for v in tf.den)
    ki_max = (a2 * (a1 + c * kp) - a0) / c
    poles = np.roots([1.0, a2, a1 + c * kp, a0 + c * ki])
    coeffs_positive = a2 > 0 and a1 + c * kp > 0 and a0 + c * ki > 0
    return PiRouth(pole_inertia=p.pole_inertia, c=c, a2=a2, a1=a1, a0=a0, kp=float(kp),
                   ki=float(ki), ki_max=ki_max, max_real_pole=float(np.max(poles.real)),
                   stable=bool(coeffs_positive and ki < ki_max))
