"""Constrained linear MPC of the cart-pole, solved by OSQP: a stage-1 teacher.

At every sample the controller solves the condensed QP of :mod:`tsla_controllers.mpc_qp`
(linear model of the plant's parameters, ZOH-discretised at the control period; the
discrete LQR's Riccati solution as terminal cost; the amplifier's voltage limit and the
track limit as constraints) and applies the first move. Per tick:

1. **unconstrained**: the unconstrained minimiser ``U* = L x_0`` is computed in closed
   form; if it meets every constraint over the horizon it *is* the QP's solution (a convex
   QP whose unconstrained minimiser is feasible), and the move is the discrete LQR's
   ``-K_d x_0`` exactly; no solver call;
2. **qp**: otherwise OSQP solves the QP, warm-started from the previous solution shifted
   by one tick (or from ``U*``);
3. **inaccurate**: OSQP stopped on its iteration or time limit (or "solved inaccurate"):
   its iterate is used;
4. **fallback**: the QP is infeasible (the state is outside the set from which the
   constraints can be met over the horizon) or the solver failed: the saturated discrete
   LQR command.

The move is finally projected onto the admissible force band at the measured cart
velocity (:class:`~tsla_controllers.mpc_qp.ForceBand`), so the command never asks the
amplifier for more than ``±v_max`` (to rounding). Each OSQP call is timed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, cast

import numpy as np
import osqp
import scipy.sparse as sparse

from tsla_controllers.errors import GainError
from tsla_controllers.lqr import PAPER_Q, PAPER_R
from tsla_controllers.mpc_defaults import MPC_HORIZON
from tsla_controllers.mpc_qp import CondensedQp, build_qp
from tsla_controllers.plant_config_io import config_to_dict, config_values
from tsla_msgs_py.formats import JsonObject
from tsla_msgs_py.types import FloatArray
from tsla_plant.actuator import ActuatorParams
from tsla_plant.params import PendulumParams

if TYPE_CHECKING:
    from _typeshed import ConvertibleToFloat, ConvertibleToInt


@dataclass(frozen=True)
class MpcConfig:
    """Plant, weights, constraints and solver settings of the MPC.

    Attributes
    ----------
    params : PendulumParams
        Design model (the plant's).
    actuator : ActuatorParams
        The plant's actuator: its kind, voltage limit and back-EMF compensation give the
        input constraint (:func:`tsla_controllers.mpc_qp.force_band`).
    rate_hz : float
        Control rate [Hz]: the model is discretised at ``1 / rate_hz``; must equal the
        plant's.
    horizon : int
        Prediction horizon N [ticks].
    Q : tuple of 4 or 16 floats
        State weight (as the LQR's).
    R : float
        Input weight.
    track_limit : float
        The plant's track limit [m] (``inf``: none).
    track_margin : float
        The QP keeps ``|x| <= track_limit - track_margin`` [m].
    force_limit : float
        ``ideal`` actuator only: ``|u| <= force_limit`` [N] (``inf``: none).
    eps_abs, eps_rel : float
        OSQP tolerances (on the scaled constraints, whose bounds are ``±1``).
    max_iter : int
        OSQP iteration limit per solve.
    time_limit : float
        OSQP time limit per solve [s] (0: none).
    warm_start : bool
        Start OSQP from the previous solution shifted by one tick.
    """

    params: PendulumParams = field(default_factory=PendulumParams)
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    rate_hz: float = 200.0
    horizon: int = MPC_HORIZON
    Q: tuple[float, ...] = PAPER_Q
    R: float = PAPER_R
    track_limit: float = math.inf
    track_margin: float = 0.05
    force_limit: float = math.inf
    eps_abs: float = 1e-3
    eps_rel: float = 1e-3
    max_iter: int = 4000
    time_limit: float = 0.0
    warm_start: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "Q", tuple(float(v) for v in self.Q))
        for name in ("eps_abs", "eps_rel"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise GainError(name, v, "a finite number > 0")
        if not (isinstance(self.max_iter, int) and self.max_iter >= 1):
            raise GainError("max_iter", self.max_iter, "an integer >= 1")
        if not (math.isfinite(self.time_limit) and self.time_limit >= 0):
            raise GainError("time_limit", self.time_limit, "a number >= 0 [s] (0: none)")
        if not (self.track_margin >= 0 and math.isfinite(self.track_margin)):
            raise GainError("track_margin", self.track_margin, "a finite number >= 0 [m]")
        if not self.force_limit > 0:
            raise GainError("force_limit", self.force_limit, "> 0 [N] (.inf: none)")

    def build(self) -> CondensedQp:
        """The condensed QP of this configuration."""
        return build_qp(self.params, self.actuator, rate_hz=self.rate_hz,
                        horizon=self.horizon, Q=np.asarray(self.Q), R=self.R,
                        track_limit=self.track_limit, track_margin=self.track_margin,
                        force_limit=self.force_limit)

    def to_dict(self) -> JsonObject:
        return config_to_dict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> MpcConfig:
        values = config_values(cls, data, "mpc config")
        if "Q" in values:
            values["Q"] = tuple(values["Q"])
        return cls(**values)


class MoveSource(StrEnum):
    """Where a tick's move came from (module docstring)."""

    UNCONSTRAINED = "unconstrained"
    QP = "qp"
    INACCURATE = "inaccurate"
    FALLBACK = "fallback"


@dataclass(frozen=True)
class MpcStep:
    """What one tick did: the move [N], its source, OSQP's status, iterations and time [s]
    (``solve_s = 0`` and ``iterations = 0`` when no solver call was needed)."""

    force: float
    source: MoveSource
    status: str = ""
    iterations: int = 0
    solve_s: float = 0.0


@dataclass(frozen=True)
class SolveTiming:
    """Percentiles of OSQP solve times [s] over ``n`` solves (all 0 when ``n == 0``)."""

    n: int
    median_s: float
    p90_s: float
    p99_s: float
    max_s: float

    @classmethod
    def of(cls, samples: Sequence[float]) -> SolveTiming:
        if not len(samples):
            return cls(0, 0.0, 0.0, 0.0, 0.0)
        a = np.asarray(samples, dtype=float)
        p50, p90, p99 = np.percentile(a, [50, 90, 99])
        return cls(int(a.size), float(p50), float(p90), float(p99), float(a.max()))

    def to_dict(self) -> JsonObject:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> SolveTiming:
        def num(key: str) -> float:  # float() refuses what is not a number
            return float(cast("ConvertibleToFloat", data[key]))

        return cls(n=int(cast("ConvertibleToInt", data["n"])), median_s=num("median_s"),
                   p90_s=num("p90_s"), p99_s=num("p99_s"), max_s=num("max_s"))


MAX_TIMES = 100_000
"""Solve times kept between two :meth:`MpcController.drain_solve_times` calls."""

_ACCEPTED = {osqp.SolverStatus.OSQP_SOLVED: MoveSource.QP,
             osqp.SolverStatus.OSQP_SOLVED_INACCURATE: MoveSource.INACCURATE,
             osqp.SolverStatus.OSQP_MAX_ITER_REACHED: MoveSource.INACCURATE,
             osqp.SolverStatus.OSQP_TIME_LIMIT_REACHED: MoveSource.INACCURATE}


class MpcController:
    """The MPC as a :class:`~tsla_controllers.base.Controller` (module docstring).

    Parameters
    ----------
    config : MpcConfig
        Plant, weights, constraints, solver settings.

    Attributes
    ----------
    counts : dict
        Ticks per :class:`MoveSource` since construction.
    last : MpcStep or None
        The latest tick.
    solve_times : list of float
        OSQP solve times [s] since the last :meth:`drain_solve_times`.
    startup_timing : SolveTiming or None
        The node's start-up :func:`benchmark` of this law (realtime mode), if it ran.
    """

    name = "mpc"

    def __init__(self, config: MpcConfig | None = None) -> None:
        self.config = config or MpcConfig()
        self.qp = self.config.build()
        self.K = self.qp.K
        self.counts = {s: 0 for s in MoveSource}
        self.iterations = 0
        self.last: MpcStep | None = None
        self.solve_times: list[float] = []
        self.startup_timing: SolveTiming | None = None
        self._U: FloatArray | None = None
        self._y: FloatArray | None = None
        self._solver: osqp.OSQP | None = None
        if self.qp.n_constraints:
            self._solver = self._setup()

    def __reduce__(self) -> tuple[type[MpcController], tuple[MpcConfig]]:
        """Copies and pickles are a fresh law of the same configuration (the OSQP solver
        handle is rebuilt, the warm start and counters start over): what the sweep's
        per-case core and its worker processes need."""
        return (type(self), (self.config,))

    def _setup(self) -> osqp.OSQP:
        c = self.config
        m = self.qp.n_constraints
        solver = osqp.OSQP()
        settings: dict[str, bool | int | float] = dict(
            verbose=False, warm_starting=c.warm_start, polishing=False, scaling=0,
            eps_abs=c.eps_abs, eps_rel=c.eps_rel, max_iter=c.max_iter, check_termination=5)
        if c.time_limit > 0:
            settings["time_limit"] = c.time_limit
        solver.setup(sparse.csc_matrix(np.triu(self.qp.H)), np.zeros(self.qp.horizon),
                     sparse.csc_matrix(self.qp.G), -np.ones(m), np.ones(m), **settings)
        return solver

    # ------------------------------------------------------------------ Controller
    def reset(self) -> None:
        """Forget the warm start (the counters are kept)."""
        self._U = None
        self._y = None

    def track(self, applied_force: float) -> None:
        """Memoryless law (the warm start is only a solver hint): nothing to align."""

    def compute(self, t: float, state: FloatArray) -> float:
        return self.step(state).force

    # ------------------------------------------------------------------ the tick
    def lqr_force(self, x0: FloatArray) -> float:
        """The saturated discrete LQR command at ``x0`` [N] (the fallback)."""
        return self.qp.band.clip(float(-self.K @ x0), float(x0[1]))

    def step(self, state: FloatArray | Sequence[float]) -> MpcStep:
        """Compute one move (module docstring) and record it in :attr:`last`."""
        x0 = np.asarray(state, dtype=float).reshape(4)
        if not np.all(np.isfinite(x0)):
            self.reset()
            return self._record(MpcStep(0.0, MoveSource.FALLBACK, "non-finite state"))
        U = self.qp.unconstrained(x0)
        if self._solver is None or self.qp.feasible(U, x0):
            self._U = None
            force = self.qp.band.clip(float(U[0]), float(x0[1]))
            return self._record(MpcStep(force, MoveSource.UNCONSTRAINED))
        return self._record(self._solve(x0, U))

    def solve_qp(self, state: FloatArray | Sequence[float]) -> MpcStep:
        """Solve the QP with OSQP even where the unconstrained optimum is feasible (the
        step of :meth:`step` without its closed-form shortcut; not recorded)."""
        x0 = np.asarray(state, dtype=float).reshape(4)
        if self._solver is None:
            raise GainError("constraints", "none", "present for a QP (dc_motor actuator, a "
                            "force_limit or a track_limit)")
        return self._solve(x0, self.qp.unconstrained(x0))

    def _solve(self, x0: FloatArray, U_star: FloatArray) -> MpcStep:
        qp, solver = self.qp, self._solver
        assert solver is not None  # a QP is solved only where there are constraints
        g = qp.Gx @ x0
        start = time.perf_counter()
        solver.update(q=qp.F @ x0, l=-1.0 - g, u=1.0 - g)
        if self.config.warm_start:
            if self._U is not None and self._y is not None:
                solver.warm_start(x=np.r_[self._U[1:], self._U[-1]], y=self._shift_duals(self._y))
            else:
                solver.warm_start(x=U_star, y=np.zeros(qp.n_constraints))
        res = solver.solve(raise_error=False)
        elapsed = time.perf_counter() - start
        if len(self.solve_times) >= MAX_TIMES:  # nobody drains them: keep the newest half
            del self.solve_times[: MAX_TIMES // 2]
        self.solve_times.append(elapsed)
        info = res.info
        self.iterations += int(info.iter)
        source = _ACCEPTED.get(info.status_val)
        x = np.asarray(res.x, dtype=float) if res.x is not None else np.full(qp.horizon, np.nan)
        if source is None or x.shape != (qp.horizon,) or not np.all(np.isfinite(x)):
            self.reset()
            return MpcStep(self.lqr_force(x0), MoveSource.FALLBACK, str(info.status),
                           int(info.iter), elapsed)
        self._U = x.copy()
        self._y = np.asarray(res.y, dtype=float).copy()
        force = qp.band.clip(float(x[0]), float(x0[1]))
        return MpcStep(force, source, str(info.status), int(info.iter), elapsed)

    def _shift_duals(self, y: FloatArray) -> FloatArray:
        parts = []
        start = 0
        for size in (self.qp.n_band, self.qp.n_track):
            if size:
                block = y[start:start + size]
                parts.append(np.r_[block[1:], 0.0])
                start += size
        return np.concatenate(parts)

    def _record(self, step: MpcStep) -> MpcStep:
        self.counts[step.source] += 1
        self.last = step
        return step

    # ------------------------------------------------------------------ reporting
    def drain_solve_times(self) -> list[float]:
        """The solve times [s] since the previous call, and forget them."""
        out, self.solve_times = self.solve_times, []
        return out

    def describe(self) -> str:
        c, qp = self.config, self.qp
        track = f"|x| <= {qp.x_max:.4g} m" if qp.n_track else "no track constraint"
        return (f"MPC: horizon {c.horizon} ticks ({c.horizon / c.rate_hz:.3g} s at "
                f"{c.rate_hz:g} Hz), {qp.band.describe()}, {track}, "
                f"{qp.n_constraints} constraint rows")


def benchmark(config: MpcConfig, ticks: int = 80) -> SolveTiming:
    """OSQP solve times of ``config`` along saturating recoveries on the linear model.

    Episodes from rest at ``phi_0`` such that the discrete LQR asks for 1.5 times the
    force bound (at most 0.35 rad), and, with a track limit, at ``x_0 = ±0.9 x_max``;
    ``ticks`` samples each, the linear model ``x_{k+1} = A_d x_k + B_d u_k`` in between.
    Only ticks that call the solver are timed (unconstrained ticks cost no solve).
    """
    ctrl = MpcController(config)
    qp = ctrl.qp
    starts: list[FloatArray] = []
    if qp.band.bounded:
        phi = min(0.35, 1.5 * qp.band.limit / max(abs(qp.K[2]), 1e-9))
        starts += [np.array([0.0, 0.0, phi, 0.0]), np.array([0.0, 0.0, -phi, 0.0])]
    if qp.n_track:
        starts += [np.array([0.9 * qp.x_max, 0.0, 0.0, 0.0])]
    times: list[float] = []
    for x0 in starts:
        ctrl.reset()
        x = x0.copy()
        for _ in range(ticks):
            u = ctrl.compute(0.0, x)
            x = qp.Ad @ x + qp.Bd[:, 0] * u
        times += ctrl.drain_solve_times()
    return SolveTiming.of(times)
