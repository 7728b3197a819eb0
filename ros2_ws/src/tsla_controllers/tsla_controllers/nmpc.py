"""Nonlinear MPC of the cart-pole on CasADi + IPOPT: a teacher that knows the nonlinear plant.

At every sample the controller solves the OCP of :mod:`tsla_controllers.nmpc_ocp` (the
plant's full nonlinear model with the actuator's back-EMF and ``±v_max``, the track limit;
multiple shooting, RK4) from the measured state, warm-started from the previous solution
shifted by one tick, and applies the first input. Per tick, the move's source:

1. **nlp**: IPOPT converged (``Solve_Succeeded`` or ``Solved_To_Acceptable_Level``);
   With ``recovery_margin`` finite, a tick whose OCP has no solution (the start beyond
   its track bound, or IPOPT does not converge) is solved again with the wider bound
   ``|x| <= track_limit - recovery_margin``, from the same warm start: the way back inside
   (counted in ``recoveries``), so a state the track margin excludes still gets the NMPC's
   move (what data aggregation labels with);
2. **fallback**, with one log line per kind (then counted), when there is no usable
   solution: the start is outside the track constraint (``infeasible start``), IPOPT did not
   converge (its return status), the solve exceeded ``time_budget`` (``over budget``: IPOPT's
   wall-time limit), or the CasADi problem could not be built (``build error``). The move is
   then the LQR's (paper weights, the plant's model) projected onto the amplifier's force band,
   and the warm start is dropped.

The input is the amplifier voltage (``dc_motor``); the command sent is the force that the
plant's force-to-voltage conversion (:meth:`tsla_plant.actuator.Actuator.voltage`, with or
without back-EMF compensation) turns back into that voltage. For ``ideal`` the input is the
force, bounded by ``force_limit`` (and the graph's ``LIMITS.force``).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from tsla_controllers.lqr import PAPER_Q, PAPER_R, lqr_gain
from tsla_controllers.mpc import SolveTiming
from tsla_controllers.mpc_qp import force_band
from tsla_controllers.nmpc_config import NmpcConfig
from tsla_controllers.nmpc_ocp import OcpShape, build_solver, terminal_weight
from tsla_msgs_py.inputs import LIMITS
from tsla_msgs_py.types import FloatArray

if TYPE_CHECKING:
    import casadi

__all__ = ["MAX_TIMES", "NmpcConfig", "NmpcController", "NmpcSource", "NmpcStep"]

LOG = logging.getLogger(__name__)

_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_OVER_BUDGET = ("Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded")


class NmpcSource(StrEnum):
    """Where a tick's move came from (module docstring)."""

    NLP = "nlp"
    FALLBACK = "fallback"


@dataclass(frozen=True)
class NmpcStep:
    """One tick: the command [N], its source, why (IPOPT's status or the fallback's reason),
    IPOPT's iterations and the solve's wall time [s] (0 when no solve ran)."""

    force: float
    source: NmpcSource
    status: str = ""
    iterations: int = 0
    solve_s: float = 0.0


MAX_TIMES = 100_000
"""Solve times kept between two :meth:`NmpcController.drain_solve_times` calls."""


class NmpcController:
    """The NMPC as a :class:`~tsla_controllers.base.Controller` (module docstring).

    Attributes
    ----------
    counts : dict
        Ticks per :class:`NmpcSource` since construction.
    reasons : dict
        Fallback ticks per reason (``infeasible start``, ``over budget``, ``build error``,
        or IPOPT's return status).
    misses : int
        Solves that exceeded ``time_budget``.
    build_error : str
        Why the CasADi problem could not be built ("" if it was).
    last : NmpcStep or None
        The latest tick.
    solve_times : list of float
        Solve wall times [s] since the last :meth:`drain_solve_times`.
    """

    name = "nmpc"

    def __init__(self, config: NmpcConfig | None = None) -> None:
        self.config = c = config or NmpcConfig()
        self.shape = c.shape()
        self.K = lqr_gain(c.params, PAPER_Q, PAPER_R)
        self.band = force_band(c.actuator, c.force_limit)
        kv = c.actuator.force_per_volt
        self._emf = (c.actuator.gear_ratio * c.actuator.back_emf_constant
                     / c.actuator.pinion_radius if c.actuator.back_emf_compensation else 0.0)
        self._kv = kv
        self.counts = {s: 0 for s in NmpcSource}
        self.reasons: dict[str, int] = {}
        self.misses = 0
        self.iterations = 0
        self.last: NmpcStep | None = None
        self.solve_times: list[float] = []
        self._w: FloatArray | None = None
        self._lam_x: FloatArray | None = None
        self._lam_g: FloatArray | None = None
        self._lbx, self._ubx = self.shape.bounds()
        wide = c.x_recovery
        self._wide = (None if wide is None else
                      OcpShape(c.horizon, c.interval, c.u_max, wide).bounds())
        self.recoveries = 0
        self.build_error = ""
        self._solver: casadi.Function | None = None
        try:
            self._solver = self._build()
        except Exception as exc:  # CasADi raises RuntimeError, a missing wheel ImportError
            lines = str(exc).strip().splitlines() or [""]
            self.build_error = f"{type(exc).__name__}: {lines[-1]}"
            self.reasons["build error"] = 0  # logged here, once; counted per tick
            LOG.warning("nmpc: the CasADi problem could not be built (%s); every sample is "
                        "answered by the LQR fallback: check the horizon, interval and the "
                        "casadi install", self.build_error)

    def __reduce__(self) -> tuple[type[NmpcController], tuple[NmpcConfig]]:
        """Copies and pickles are a fresh law of the same configuration (the CasADi solver is
        rebuilt, the warm start and counters start over): what the sweep's per-case core and
        its worker processes need (a CasADi ``Function`` does not pickle)."""
        return (type(self), (self.config,))

    def _build(self) -> casadi.Function:
        c = self.config
        P = terminal_weight(c.params, c.actuator, c.Q, c.R)
        solver = build_solver(c.params, c.actuator, horizon=c.horizon, interval=c.interval,
                              substeps=c.substeps, Q=c.Q, R=c.R, terminal=P,
                              max_iter=c.max_iter, tol=c.tol, time_budget=c.time_budget)
        return solver

    # ------------------------------------------------------------------ Controller
    def reset(self) -> None:
        """Forget the warm start (the counters are kept)."""
        self._w = self._lam_x = self._lam_g = None

    def track(self, applied_force: float) -> None:
        """Memoryless law (the warm start is only a solver hint): nothing to align."""

    def compute(self, t: float, state: FloatArray) -> float:
        return self.step(state).force

    # ------------------------------------------------------------------ the tick
    def lqr_force(self, dev: FloatArray) -> float:
        """The LQR's command at ``dev`` projected onto the force band [N] (the fallback)."""
        u = self.band.clip(float(-self.K @ dev), float(dev[1]))
        return max(-LIMITS.force, min(LIMITS.force, u))

    def command(self, u: float, xdot: float) -> float:
        """The force command [N] that the plant's conversion turns into the input ``u``."""
        if not self.config.dc_motor:
            return u
        return self._kv * (u - self._emf * xdot)

    def step(self, state: FloatArray | Sequence[float]) -> NmpcStep:
        """Compute one move (module docstring) and record it in :attr:`last`."""
        dev = np.asarray(state, dtype=float).reshape(4)
        if not np.all(np.isfinite(dev)):
            self.reset()
            return self._record(NmpcStep(0.0, NmpcSource.FALLBACK, "non-finite state"))
        if self._solver is None:
            return self._fallback(dev, "build error", self.build_error)
        s0 = np.array([dev[0], dev[1], dev[2] + math.pi, dev[3]])
        w0, lam_x, lam_g = self._guess(s0)
        outside = abs(dev[0]) > self.shape.x_max
        wide = self.config.x_recovery
        if outside and (wide is None or abs(dev[0]) > wide):
            return self._fallback(dev, "infeasible start",
                                  f"|x|={abs(dev[0]):.4g} m is beyond the OCP's track bound "
                                  f"{self.shape.x_max:.4g} m (track_limit - track_margin)"
                                  + ("" if wide is None else f" and its recovery bound "
                                     f"{wide:.4g} m (track_limit - recovery_margin)"))
        res = None
        status, iters, elapsed = "", 0, 0.0
        if not outside:
            res, status, iters, elapsed = self._solve(s0, w0, lam_x, lam_g, self._lbx,
                                                      self._ubx)
        budget = self.config.time_budget
        over = status in _OVER_BUDGET or (budget > 0 and elapsed > budget)
        if self._wide is not None and not over and status not in _CONVERGED:
            res, status, more, spent = self._solve(s0, w0, lam_x, lam_g, *self._wide)
            iters, elapsed = iters + more, elapsed + spent
            over = status in _OVER_BUDGET or (budget > 0 and elapsed > budget)
            self.recoveries += status in _CONVERGED
        if over:
            self.misses += 1
            return self._fallback(dev, "over budget",
                                  f"solve took {1e3 * elapsed:.3g} ms > time_budget "
                                  f"{1e3 * budget:.3g} ms", iters, elapsed)
        w = None if res is None else np.asarray(res["x"], dtype=float).ravel()
        if status not in _CONVERGED or w is None or not np.all(np.isfinite(w)):
            return self._fallback(dev, status, f"IPOPT returned {status} after {iters} "
                                  "iterations", iters, elapsed)
        assert res is not None
        self._w = w
        self._lam_x = np.asarray(res["lam_x"], dtype=float).ravel()
        self._lam_g = np.asarray(res["lam_g"], dtype=float).ravel()
        u0 = min(max(float(self.shape.split(w)[1][0]), -self.shape.u_max), self.shape.u_max)
        return self._record(NmpcStep(self.command(u0, float(dev[1])), NmpcSource.NLP, status,
                                     iters, elapsed))

    def _solve(self, s0: FloatArray, w0: FloatArray, lam_x: FloatArray | None,
               lam_g: FloatArray | None, lbx: FloatArray, ubx: FloatArray
               ) -> tuple[dict[str, casadi.DM] | None, str, int, float]:
        """One IPOPT solve from ``s0`` within the bounds: its result (None: a solver error),
        status, iterations and wall time [s] (kept in :attr:`solve_times`)."""
        assert self._solver is not None
        args: dict[str, FloatArray | float] = dict(x0=w0, p=s0, lbx=lbx, ubx=ubx, lbg=0.0,
                                                   ubg=0.0)
        if lam_x is not None and lam_g is not None:
            args.update(lam_x0=lam_x, lam_g0=lam_g)
        start = time.perf_counter()
        res: dict[str, casadi.DM] | None
        try:
            res = self._solver(**args)
            status = str(self._solver.stats().get("return_status", "unknown"))
            iters = int(self._solver.stats().get("iter_count", 0))
        except RuntimeError as exc:
            res, status, iters = None, f"solver error: {str(exc).strip()[:80]}", 0
        elapsed = time.perf_counter() - start
        if len(self.solve_times) >= MAX_TIMES:
            del self.solve_times[: MAX_TIMES // 2]
        self.solve_times.append(elapsed)
        self.iterations += iters
        return res, status, iters, elapsed

    def _guess(self, s0: FloatArray) -> tuple[FloatArray, FloatArray | None, FloatArray | None]:
        """The warm start: the previous solution advanced by one tick (linear interpolation
        on the shooting grid), its theta moved by the multiple of 2 pi nearest ``s0``'s; or,
        cold, ``s0`` held with zero input."""
        shape = self.shape
        n = shape.horizon
        if not self.config.warm_start or self._w is None:
            return np.r_[np.tile(s0, n + 1), np.zeros(n)], None, None
        S, u = shape.split(self._w)
        frac = (1.0 / self.config.rate_hz) / shape.interval
        grid = np.arange(n + 1, dtype=float)
        at = np.minimum(grid + frac, n)
        S_new = np.stack([np.interp(at, grid, S[:, i]) for i in range(4)], axis=1)
        u_new = np.interp(np.minimum(np.arange(n) + frac, n - 1), np.arange(n), u)
        S_new[:, 2] += 2.0 * math.pi * round((s0[2] - S_new[0, 2]) / (2.0 * math.pi))
        S_new[0] = s0
        return np.r_[S_new.ravel(), u_new], self._lam_x, self._lam_g

    def _fallback(self, dev: FloatArray, reason: str, detail: str, iters: int = 0,
                  elapsed: float = 0.0) -> NmpcStep:
        if reason not in self.reasons:
            LOG.warning("nmpc: %s (%s); this tick and every later one like it is answered by "
                        "the LQR fallback (counted in the diagnostics)", reason, detail)
        self.reasons[reason] = self.reasons.get(reason, 0) + 1
        self.reset()
        return self._record(NmpcStep(self.lqr_force(dev), NmpcSource.FALLBACK, reason, iters,
                                     elapsed))

    def _record(self, step: NmpcStep) -> NmpcStep:
        self.counts[step.source] += 1
        self.last = step
        return step

    # ------------------------------------------------------------------ reporting
    def drain_solve_times(self) -> list[float]:
        """The solve times [s] since the previous call, and forget them."""
        out, self.solve_times = self.solve_times, []
        return out

    def timing(self) -> SolveTiming:
        """Percentiles of the solve times not yet drained."""
        return SolveTiming.of(self.solve_times)

    def describe(self) -> str:
        c = self.config
        unit = "V" if c.dc_motor else "N"
        track = f"|x| <= {c.x_max:.4g} m" if math.isfinite(c.x_max) else "no track bound"
        state = f"build error: {self.build_error}" if self.build_error else "IPOPT"
        return (f"NMPC ({state}): {c.horizon} intervals of {1e3 * c.interval:.3g} ms "
                f"({c.horizon * c.interval:.3g} s), RK4 x{c.substeps}, |u| <= {c.u_max:.4g} "
                f"{unit}, {track}")
