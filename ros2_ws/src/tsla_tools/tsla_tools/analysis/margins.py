r"""Stability margins of the linear loops, broken at the plant input (python-control).

The loop is cut where the controller's force enters the plant: with the plant
:math:`P` (force u [N] -> measured output) and the law :math:`C` (output -> u, negative
feedback :math:`u = -C y`), the loop transfer function is :math:`L(s) = C(s) P(s)` and
the closed loop's characteristic equation :math:`1 + L(s) = 0`.

- LQR, state feedback :math:`u = -K x` on the linearised plant
  :math:`\dot x = A x + B u` (:func:`lqr_loop`): :math:`L(s) = K (sI - A)^{-1} B`.
- PI/PID on the pole angle (:func:`pid_loop`):
  :math:`C(s) = K_p + K_i / s + K_d N s / (s + N)`, :math:`P(s) = \Phi(s)/U(s)`.

:func:`loop_margins` gives, from ``control.stability_margins(L, returnall=True)``:

- the gain margins: at each phase crossover :math:`\omega_{pc}` (:math:`\angle L =
  -180°`) the factor :math:`g = 1/|L(j\omega_{pc})|` by which the loop gain may be
  multiplied before a closed-loop pole reaches the imaginary axis; factors > 1 bound
  the gain from above, factors < 1 from below (an open-loop unstable plant, such as the
  inverted pendulum, needs a minimum gain);
- the phase margin :math:`\mathrm{PM} = 180° + \angle L(j\omega_c)` at the gain
  crossover :math:`\omega_c` (:math:`|L(j\omega_c)| = 1`), the smallest over the
  crossovers;
- the delay margin, the smallest pure delay :math:`e^{-s\tau}` in the loop that
  destabilises it: :math:`\tau_{dm} = \min_c \mathrm{PM}_c [\mathrm{rad}] / \omega_c`
  [s], and in control ticks :math:`\tau_{dm} f_s` at the rate :math:`f_s` [Hz].

Margins only mean something for a loop whose closed loop is stable: the closed-loop
poles (:math:`1 + L = 0`, of the minimal realisation, so that a pole-zero cancellation
of the open loop is not counted) decide ``closed_loop_stable``. python-control returns
margins for an unstable loop too; a caller reports "closed loop unstable" instead.

No ROS import; python-control is imported by the functions (about 1 s).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from tsla_msgs_py.formats import JsonObject
from tsla_tools.analysis.strict_json import Fields

if TYPE_CHECKING:
    import control

STABLE_TOL = 1e-9
"""A closed-loop pole counts as unstable when its real part exceeds this [1/s]."""


@dataclass(frozen=True)
class LoopMargins:
    """The margins of one loop (module docstring for the definitions).

    Attributes
    ----------
    gain_margin : float
        python-control's gain margin: the factor at the phase crossover it reports
        [-] (inf: no phase crossover).
    gain_margin_low : float
        Largest crossing factor below 1 [-]: the loop gain may drop to this (0: no lower
        limit).
    gain_margin_high : float
        Smallest crossing factor above 1 [-] (inf: no upper limit).
    phase_crossover_rad_s : float or None
        Frequency of ``gain_margin`` [rad/s] (None: no phase crossover).
    phase_margin_deg : float
        Smallest phase margin over the gain crossovers [deg] (inf: no crossover).
    crossover_rad_s : float or None
        Gain crossover :math:`\\omega_c` of ``phase_margin_deg`` [rad/s] (None: no gain
        crossover).
    delay_margin_s : float or None
        :math:`\\min_c \\mathrm{PM}_c / \\omega_c` [s] (inf: no crossover; None when
        the closed loop is unstable or a phase margin is <= 0).
    delay_margin_ticks : float or None
        ``delay_margin_s * rate_hz`` [ticks].
    rate_hz : float
        Control rate of the ticks [Hz].
    closed_loop_stable : bool
        Every closed-loop pole has a negative real part.
    max_real_pole : float
        Real part of the rightmost closed-loop pole [1/s].
    """

    gain_margin: float
    gain_margin_low: float
    gain_margin_high: float
    phase_crossover_rad_s: float | None
    phase_margin_deg: float
    crossover_rad_s: float | None
    delay_margin_s: float | None
    delay_margin_ticks: float | None
    rate_hz: float
    closed_loop_stable: bool
    max_real_pole: float

    @property
    def gain_margin_low_db(self) -> float:
        """``20 log10(gain_margin_low)`` [dB] (-inf: no lower limit)."""
        return 20.0 * math.log10(self.gain_margin_low) if self.gain_margin_low > 0 \
            else -math.inf

    @property
    def gain_margin_high_db(self) -> float:
        """``20 log10(gain_margin_high)`` [dB] (inf: no upper limit)."""
        return 20.0 * math.log10(self.gain_margin_high)

    def to_dict(self) -> JsonObject:
        return {"gain_margin": self.gain_margin, "gain_margin_low": self.gain_margin_low,
                "gain_margin_high": self.gain_margin_high,
                "phase_crossover_rad_s": self.phase_crossover_rad_s,
                "phase_margin_deg": self.phase_margin_deg,
                "crossover_rad_s": self.crossover_rad_s,
                "delay_margin_s": self.delay_margin_s,
                "delay_margin_ticks": self.delay_margin_ticks, "rate_hz": self.rate_hz,
                "closed_loop_stable": self.closed_loop_stable,
                "max_real_pole": self.max_real_pole}

    @classmethod
    def read(cls, f: Fields) -> LoopMargins:
        out = cls(gain_margin=f.float_("gain_margin"),
                  gain_margin_low=f.float_("gain_margin_low"),
                  gain_margin_high=f.float_("gain_margin_high"),
                  phase_crossover_rad_s=f.opt_float("phase_crossover_rad_s"),
                  phase_margin_deg=f.float_("phase_margin_deg"),
                  crossover_rad_s=f.opt_float("crossover_rad_s"),
                  delay_margin_s=f.opt_float("delay_margin_s"),
                  delay_margin_ticks=f.opt_float("delay_margin_ticks"),
                  rate_hz=f.float_("rate_hz"), closed_loop_stable=f.bool_("closed_loop_stable"),
                  max_real_pole=f.float_("max_real_pole"))
        f.done()
        return out


def delay_margin(phase_margin_deg: float, crossover_rad_s: float) -> float:
    r"""Delay margin of one gain crossover: :math:`\tau = \mathrm{PM}\,\pi/180 / \omega_c` [s].

    A pure delay :math:`e^{-s\tau}` keeps :math:`|L|` and lowers the phase at
    :math:`\omega_c` by :math:`\omega_c \tau` [rad]; the loop reaches the stability
    boundary when that uses up the phase margin.
    """
    return math.radians(phase_margin_deg) / crossover_rad_s


def lqr_loop(A: ArrayLike, B: ArrayLike, K: ArrayLike) -> control.StateSpace:
    r"""Loop :math:`L(s) = K (sI - A)^{-1} B` of ``u = -K x`` broken at the plant input.

    ``A`` (n, n) [1/s], ``B`` (n, 1) [state unit/(N s)], ``K`` (n,) [N/state unit].
    """
    import control

    a = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float).reshape(a.shape[0], 1)
    k = np.asarray(K, dtype=float).reshape(1, a.shape[0])
    return control.ss(a, b, k, np.zeros((1, 1)))


def pid_loop(kp: float, ki: float, kd: float, n: float, num: ArrayLike,
             den: ArrayLike) -> control.TransferFunction:
    r"""Loop :math:`L(s) = (K_p + K_i/s + K_d N s/(s + N))\,P(s)` of PI/PID on the output.

    Gains [N/rad], [N/(rad s)], [N s/rad], filter coefficient ``n`` [1/s]; ``num``,
    ``den``: :math:`P(s)` in descending powers of s (``Phi/U`` [rad/N]). With
    ``kd = 0`` the derivative term is left out (and ``n`` is irrelevant).
    """
    import control

    s = control.tf([1.0, 0.0], [1.0])
    c = kp + ki / s
    if kd != 0.0:
        c = c + kd * n * s / (s + n)
    return c * control.tf(np.asarray(num, dtype=float), np.asarray(den, dtype=float))


def closed_loop_poles(loop: control.LTI) -> np.ndarray:
    """Poles of ``1 + L = 0`` (unit negative feedback) [1/s]; a transfer function's
    cancelling pole-zero pairs are removed first (``control.minreal``; a state-space loop
    is taken as given, as :func:`lqr_loop` builds it minimal)."""
    import control

    sys = (control.minreal(loop, verbose=False)
           if isinstance(loop, control.TransferFunction) else loop)
    return np.asarray(control.poles(control.feedback(sys, 1)), dtype=complex)


def loop_margins(loop: control.LTI, rate_hz: float) -> LoopMargins:
    """Every margin of ``loop`` (module docstring) and its closed-loop stability.

    Parameters
    ----------
    loop : control.LTI
        Continuous-time SISO loop :math:`L(s)` (negative feedback).
    rate_hz : float
        Control rate [Hz]: ``delay_margin_ticks = delay_margin_s * rate_hz``.
    """
    import control

    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz={rate_hz!r} is invalid: the control rate must be > 0 Hz")
    with warnings.catch_warnings():  # its NaN comparisons where a crossing is missing
        warnings.simplefilter("ignore", RuntimeWarning)
        gm, _pm, _sm, wpc, _wgc, _wms = control.stability_margins(loop)
        gms, pms, _, _wpcs, wgcs, _ = control.stability_margins(loop, returnall=True)
    factors = [float(g) for g in np.atleast_1d(gms) if np.isfinite(g)]
    low = max((g for g in factors if g < 1.0), default=0.0)
    high = min((g for g in factors if g > 1.0), default=math.inf)
    poles = closed_loop_poles(loop)
    worst = float(np.max(poles.real)) if poles.size else -math.inf
    stable = worst < STABLE_TOL
    crossings = [(float(p), float(w)) for p, w in zip(np.atleast_1d(pms),
                                                       np.atleast_1d(wgcs), strict=True)
                 if np.isfinite(p) and np.isfinite(w) and w > 0]
    wc: float | None
    if not crossings:
        pm_deg, wc, dm = math.inf, None, math.inf
    else:
        pm_deg, wc = min(crossings)
        dm = (min(delay_margin(p, w) for p, w in crossings)
              if all(p > 0 for p, _ in crossings) else math.nan)
    dm_s = dm if stable and not math.isnan(dm) else None
    return LoopMargins(
        gain_margin=float(gm), gain_margin_low=low, gain_margin_high=high,
        phase_crossover_rad_s=float(wpc) if np.isfinite(wpc) else None,
        phase_margin_deg=pm_deg, crossover_rad_s=wc, delay_margin_s=dm_s,
        delay_margin_ticks=None if dm_s is None else dm_s * rate_hz, rate_hz=float(rate_hz),
        closed_loop_stable=bool(stable), max_real_pole=worst)
