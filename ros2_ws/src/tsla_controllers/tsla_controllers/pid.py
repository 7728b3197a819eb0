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

from tsla_controllers.base import FloatArray, saturate
from tsla_controllers.errors import GainError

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
