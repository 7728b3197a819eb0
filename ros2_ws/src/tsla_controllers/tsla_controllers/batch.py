r"""The control laws over a batch of N cases (numpy, batch on the last axis; no ROS).

Each class evaluates one law of :mod:`tsla_controllers` for N cases at once, with the
per-case object's arithmetic, operation for operation, so that a batched run equals the
per-case run (:func:`tsla_plant.integrate.integrate` with the same controller objects) to
rounding:

* :class:`BatchLqr`: ``u = -K (x - x_ref)`` summed term by term like
  :class:`~tsla_controllers.lqr.LqrController`, clipped to ``±force_limit``;
* :class:`BatchPid`: :class:`~tsla_controllers.pid.PidController` with per-case state:
  forward-Euler integrator ``I += Ki e Ts``, backward-Euler derivative filter
  ``D = (D + Kd N (e - e_prev)) / (1 + N Ts)``, clamping anti-windup (the integrator holds
  while the output is saturated and ``raw * e > 0``), ``Ts`` from the sample stamps;
* :class:`BatchAnfis`: :meth:`~tsla_controllers.anfis.model.AnfisModel.evaluate_one` over
  the batch: memberships, product AND, rules in order (a rule with zero firing strength is
  skipped), weighted average, the output range's middle where no rule fires.

``exact=True`` (the default) evaluates the ANFIS's ``pow``/``exp`` with Python's own
functions elementwise, because numpy's SIMD versions differ from libm in the last bit on
some CPUs (AVX-512 here); ``exact=False`` uses numpy's (faster, equal to ~1 ulp).

Input ``dev`` has shape ``(4, N)``: rows ``x [m], xdot [m/s], phi [rad], phidot [rad/s]``.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence

import numpy as np

from tsla_controllers.anfis_controller import AnfisController
from tsla_controllers.errors import BatchControllerError
from tsla_controllers.lqr import LqrController
from tsla_controllers.pid import PidController
from tsla_msgs_py.types import FloatArray

_POW = np.frompyfunc(operator.pow, 2, 1)
_EXP = np.frompyfunc(math.exp, 1, 1)


def _clip(u: FloatArray, limit: FloatArray | float) -> FloatArray:
    """``saturate`` elementwise: ``max(-limit, min(limit, u))`` with Python's ``min``/``max``
    semantics (a NaN gives ``+limit``, as in the per-case law)."""
    low = np.where(u < limit, u, limit)
    out: FloatArray = np.where(low > -limit, low, -limit)
    return out


def _stack(values: Sequence[float], n: int, name: str) -> FloatArray:
    arr = np.asarray(values, dtype=float)
    if arr.shape == (1,):
        arr = np.full(n, arr[0])
    if arr.shape != (n,):
        raise BatchControllerError(f"{name}: {arr.shape[0]} values for {n} cases; give one "
                                   "controller, or one per case")
    return arr


class BatchLqr:
    """N LQR laws (one gain for all, or one per case).

    Parameters
    ----------
    controllers : LqrController or sequence of them (one per case)
    n : int
        Number of cases N.
    """

    def __init__(self, controllers: LqrController | Sequence[LqrController], n: int) -> None:
        ctrls = [controllers] if isinstance(controllers, LqrController) else list(controllers)
        self.n = int(n)
        self.k = [_stack([c._k[i] for c in ctrls], n, "lqr K") for i in range(4)]
        self.r = [_stack([c._r[i] for c in ctrls], n, "lqr x_ref") for i in range(4)]
        self.limit = _stack([c.force_limit for c in ctrls], n, "lqr force_limit")

    def reset(self) -> None:
        """Memoryless."""

    def compute(self, t: float, dev: FloatArray) -> FloatArray:
        k, r = self.k, self.r
        u = -(k[0] * (dev[0] - r[0]) + k[1] * (dev[1] - r[1])
              + k[2] * (dev[2] - r[2]) + k[3] * (dev[3] - r[3]))
        return _clip(u, self.limit)


class BatchPid:
    """N PI/PID laws on phi, each with its own integrator and derivative filter state.

    Parameters
    ----------
    controllers : PidController or sequence of them (one per case)
    n : int
        Number of cases N.
    """

    def __init__(self, controllers: PidController | Sequence[PidController], n: int) -> None:
        ctrls = [controllers] if isinstance(controllers, PidController) else list(controllers)
        self.n = int(n)
        g = {name: _stack([getattr(c, name) for c in ctrls], n, f"pid {name}")
             for name in ("kp", "ki", "kd", "n", "setpoint", "output_limit")}
        self.kp, self.ki, self.kd, self.nf = g["kp"], g["ki"], g["kd"], g["n"]
        self.kdn = self.kd * self.nf
        self.setpoint, self.limit = g["setpoint"], g["output_limit"]
        times = {c.sample_time for c in ctrls}
        if len(times) != 1:
            raise BatchControllerError(f"pid sample_time differs between cases ({sorted(times)});"
                                       " the batch shares one clock: use one sample_time")
        self.sample_time = times.pop()
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(self.n)
        self.derivative = np.zeros(self.n)
        self._e_prev: FloatArray | None = None
        self._t_prev: float | None = None

    def compute(self, t: float, dev: FloatArray) -> FloatArray:
        e = self.setpoint - dev[2]
        if self._t_prev is None or t <= self._t_prev:
            dt = self.sample_time
        else:
            dt = t - self._t_prev
        e_prev = e if self._e_prev is None else self._e_prev
        self.derivative = (self.derivative + self.kdn * (e - e_prev)) / (1.0 + self.nf * dt)
        raw = self.kp * e + self.integral + self.derivative
        u = _clip(raw, self.limit)
        further = (raw != u) & (raw * e > 0)
        self.integral = np.where(further, self.integral, self.integral + self.ki * e * dt)
        self._e_prev, self._t_prev = e, t
        return u


class BatchAnfis:
    """N evaluations of one trained ANFIS (the TS-LA stage-2 law).

    Parameters
    ----------
    controller : AnfisController
        The per-case controller (its model and ``force_limit``).
    n : int
        Number of cases N.
    exact : bool
        Python's ``pow``/``exp`` elementwise (bit-equal to ``evaluate_one``), or numpy's.
    """

    def __init__(self, controller: AnfisController, n: int, exact: bool = True) -> None:
        if getattr(controller, "input_map", None) is not None:
            raise ValueError(f"the ANFIS model reads the {controller.input_map!r} input map "
                             "(tsla_controllers.anfis.features); the batched form reads the "
                             "4 state inputs only: run it on the per-case core")
        self.n = int(n)
        self.exact = bool(exact)
        self.limit = float(controller.force_limit)
        mfs, rules, weights, cons, mid = controller.model._fast
        self.mfs: tuple[tuple[int, tuple[tuple[float, ...], ...]], ...] = mfs
        self.rules: tuple[tuple[int, ...], ...] = rules
        self.weights: tuple[float, ...] = weights
        self.cons: tuple[tuple[tuple[float, ...], float], ...] = cons
        self.mid = float(mid)

    def reset(self) -> None:
        """Memoryless."""

    def _pow(self, a: FloatArray, b: float) -> FloatArray:
        if self.exact:
            return np.asarray(_POW(a, b), dtype=float)
        out: FloatArray = a ** b
        return out

    def _exp(self, a: FloatArray) -> FloatArray:
        if self.exact:
            return np.asarray(_EXP(a), dtype=float)
        out: FloatArray = np.exp(a)
        return out

    def _memberships(self, xs: list[FloatArray]) -> list[list[FloatArray | float]]:
        mu: list[list[FloatArray | float]] = []
        for xi, (kind, prm) in zip(xs, self.mfs):
            row: list[FloatArray | float] = [1.0]
            for p in prm:
                if kind == 0:  # gbellmf [a, b, c]
                    t = (xi - p[2]) / p[0]
                    row.append(1.0 / (1.0 + self._pow(t * t, p[1])))
                elif kind == 1:  # gaussmf [sigma, c]
                    d = xi - p[1]
                    row.append(self._exp(-d * d / (2.0 * p[0] * p[0])))
                else:  # trimf [a, b, c]
                    a, b, c = p
                    right = np.where((b < xi) & (xi < c), (c - xi) / (c - b), 0.0)
                    inner = np.where((a < xi) & (xi < b), (xi - a) / (b - a), right)
                    row.append(np.where(xi == b, 1.0, inner))
            mu.append(row)
        return mu

    def evaluate(self, dev: FloatArray) -> FloatArray:
        """Model output for ``dev (4, N) -> (N,)`` (no clipping)."""
        with np.errstate(all="ignore"):
            xs = [np.asarray(dev[i], dtype=float) for i in range(len(self.mfs))]
            mu = self._memberships(xs)
            num = np.zeros(self.n)
            den = np.zeros(self.n)
            for idx, wgt, (coef, r) in zip(self.rules, self.weights, self.cons):
                w: FloatArray | float = wgt
                for i, k in enumerate(idx):
                    w = w * mu[i][k]
                wa = np.broadcast_to(np.asarray(w, dtype=float), (self.n,))
                f: FloatArray | float = r
                for c_, xi in zip(coef, xs):
                    f = f + c_ * xi
                fire = wa != 0.0
                num = np.where(fire, num + wa * f, num)
                den = np.where(fire, den + wa, den)
            finite = np.all([np.isfinite(x) for x in xs], axis=0)
            dead = np.where(finite, self.mid, math.nan)
            out: FloatArray = np.where(den == 0.0, dead, num / den)
        return out

    def compute(self, t: float, dev: FloatArray) -> FloatArray:
        return _clip(self.evaluate(dev), self.limit)


def batch_law(controller: object, n: int, *, exact: bool = True
              ) -> BatchLqr | BatchPid | BatchAnfis:
    """The batched form of a controller object (or of one per case, all of one kind).

    Raises
    ------
    BatchControllerError
        For a controller type without a batched form, or mixed types.
    """
    items: list[object] = (list(controller) if isinstance(controller, (list, tuple))
                           else [controller])
    if not items:
        raise BatchControllerError("no controller given: pass one, or one per case")
    kinds = {type(c) for c in items}
    if len(kinds) != 1:
        raise BatchControllerError(f"mixed controller types {sorted(k.__name__ for k in kinds)}"
                                   ": batch one kind at a time")
    first = items[0]
    # every item is of the type of the first: each filter below keeps them all
    if isinstance(first, LqrController):
        return BatchLqr([c for c in items if isinstance(c, LqrController)], n)
    if isinstance(first, PidController):
        return BatchPid([c for c in items if isinstance(c, PidController)], n)
    if isinstance(first, AnfisController):
        anfis = [c for c in items if isinstance(c, AnfisController)]
        if any(c.model is not first.model or c.force_limit != first.force_limit for c in anfis):
            raise BatchControllerError("anfis: the batch evaluates one model with one "
                                       "force_limit; give the same controller for every case")
        return BatchAnfis(first, n, exact=exact)
    raise BatchControllerError(f"{type(first).__name__} has no batched form: use an "
                               "LqrController, PidController or AnfisController")
