"""The condensed quadratic program of the cart-pole MPC (numerics only, no ROS, no solver).

Model: the linearisation :func:`tsla_plant.linear.linear_model` of the plant's
:class:`~tsla_plant.params.PendulumParams`, zero-order-hold discretised at the control
period ``T``:

.. math::

    x_{k+1} = A_d x_k + B_d u_k, \\qquad
    \\begin{pmatrix}A_d & B_d\\\\ 0 & 1\\end{pmatrix}
        = \\exp\\left(\\begin{pmatrix}A & B\\\\ 0 & 0\\end{pmatrix} T\\right)

with the deviation state ``x = [x, xdot, phi, phidot]`` and the commanded cart force
``u`` [N]. Cost over the horizon of ``N`` ticks, with the discrete LQR's Riccati solution
``P`` (``control.dare``) as the terminal weight, so that without active constraints the
first move is exactly the discrete LQR's ``u_0 = -K_d x_0``:

.. math::

    J = \\sum_{k=0}^{N-1} (x_k^T Q x_k + R u_k^2) + x_N^T P x_N

Condensed (the moves ``U = [u_0 .. u_{N-1}]`` are the variables):
``x_k = S_x[k] x_0 + S_u[k] U``, ``J = ½ Uᵀ H U + x_0ᵀ Fᵀ U + const`` with
``H = 2 (S_uᵀ Q̄ S_u + R I)``, ``F = 2 S_uᵀ Q̄ S_x``. The unconstrained minimiser is
``U* = L x_0`` with ``L = -H⁻¹ F``.

Constraints, every row scaled so that its bounds are ``[-1, 1]``
(``G U + G_x x_0 ∈ [-1, 1]``):

* **voltage** (``dc_motor`` with back-EMF compensation, the default): the amplifier is
  commanded ``V = u / c_F + (K_g K_m / r_mp) xdot`` and saturates at ``|V| <= v_max``
  (:meth:`tsla_plant.actuator.Actuator.voltage`), so the admissible force is a band that
  moves with the cart velocity: ``|u_k + d xdot_k| <= c_F v_max`` with
  ``c_F = force_per_volt`` [N/V] and ``d = damping`` [N s/m] (``d = c_F K_g K_m / r_mp``),
  for ``k = 0 .. N-1`` on the predicted ``xdot_k``. Without compensation the conversion is
  ``V = u / c_F``: the box ``|u_k| <= c_F v_max``. ``ideal`` actuator: the box
  ``|u_k| <= force_limit`` if that is finite, else none;
* **track**: ``|x_k| <= track_limit - track_margin`` for ``k = 1 .. N`` (``x_0`` is
  measured, not decided).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg

from tsla_controllers.errors import GainError
from tsla_controllers.lqr import weight_matrix
from tsla_msgs_py.types import FloatArray
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.linear import linear_model
from tsla_plant.params import PendulumParams

E_X = np.array([1.0, 0.0, 0.0, 0.0])
E_XDOT = np.array([0.0, 1.0, 0.0, 0.0])


def zoh(A: FloatArray, B: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Zero-order-hold discretisation ``(A_d, B_d)`` of ``xdot = A x + B u`` at period ``dt`` [s].

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    dt : float
        Sample period [s], > 0.
    """
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    e = scipy.linalg.expm(block * dt)
    return e[:n, :n], e[:n, n:]


@dataclass(frozen=True)
class ForceBand:
    """The admissible force at one sample: ``|u + damping * xdot| <= limit`` [N].

    ``damping = 0`` is a plain box; ``limit = inf`` means no input constraint.
    """

    limit: float
    damping: float

    @property
    def bounded(self) -> bool:
        return math.isfinite(self.limit)

    def interval(self, xdot: float) -> tuple[float, float]:
        """``(low, high)`` force [N] admissible at cart velocity ``xdot`` [m/s]."""
        shift = self.damping * xdot
        return -self.limit - shift, self.limit - shift

    def clip(self, u: float, xdot: float) -> float:
        """``u`` projected onto :meth:`interval` (what the amplifier would apply)."""
        if not self.bounded:
            return u
        lo, hi = self.interval(xdot)
        return min(max(u, lo), hi)

    def describe(self) -> str:
        if not self.bounded:
            return "no input constraint"
        if self.damping:
            return (f"|u + {self.damping:.4g} xdot| <= {self.limit:.4g} N "
                    "(amplifier voltage limit through the back-EMF-compensated conversion)")
        return f"|u| <= {self.limit:.4g} N"


def force_band(actuator: ActuatorParams, force_limit: float = math.inf) -> ForceBand:
    """The input constraint the actuator implies (module docstring), tightened by an
    optional ``force_limit`` [N] on ``|u|`` for the ``ideal`` actuator."""
    if actuator.kind is ActuatorKind.IDEAL:
        return ForceBand(float(force_limit), 0.0)
    limit = actuator.force_per_volt * actuator.v_max
    damping = actuator.damping if actuator.back_emf_compensation else 0.0
    if math.isfinite(force_limit) and damping == 0.0:
        limit = min(limit, float(force_limit))
    return ForceBand(limit, damping)


@dataclass(frozen=True)
class CondensedQp:
    """Everything the MPC solves at each tick, built once (module docstring for the maths).

    Attributes
    ----------
    Ad, Bd : ndarray, shapes (4, 4), (4, 1)
        Discretised model.
    K : ndarray, shape (4,)
        Discrete LQR gain (``u = -K x``) of the same ``Q, R`` (``control.dlqr``).
    P : ndarray, shape (4, 4)
        Riccati solution, the terminal weight.
    H : ndarray, shape (N, N)
        Hessian of ``J`` in ``U``.
    F : ndarray, shape (N, 4)
        ``q = F x_0``.
    L : ndarray, shape (N, 4)
        Unconstrained minimiser ``U* = L x_0``.
    G, Gx : ndarray, shapes (m, N), (m, 4)
        Scaled constraints ``G U + Gx x_0 ∈ [-1, 1]``; rows: ``n_band`` input rows
        (k = 0 .. N-1), then ``n_track`` track rows (k = 1 .. N).
    band : ForceBand
        The input constraint of the first move (for the final projection).
    x_max : float
        Track bound used in the QP [m] (``inf``: none).
    """

    Ad: FloatArray
    Bd: FloatArray
    K: FloatArray
    P: FloatArray
    H: FloatArray
    F: FloatArray
    L: FloatArray
    G: FloatArray
    Gx: FloatArray
    band: ForceBand
    x_max: float
    n_band: int
    n_track: int

    @property
    def horizon(self) -> int:
        return int(self.H.shape[0])

    @property
    def n_constraints(self) -> int:
        return int(self.G.shape[0])

    def unconstrained(self, x0: FloatArray) -> FloatArray:
        """``U* = L x_0`` [N], shape (N,)."""
        return self.L @ x0

    def feasible(self, U: FloatArray, x0: FloatArray, tol: float = 0.0) -> bool:
        """Whether ``U`` meets every constraint at ``x0`` (to ``tol`` in scaled units)."""
        if not self.n_constraints:
            return True
        return bool(np.max(np.abs(self.G @ U + self.Gx @ x0)) <= 1.0 + tol)

    def predict(self, x0: FloatArray, U: FloatArray) -> FloatArray:
        """States ``x_0 .. x_N`` of the discrete model under ``U``, shape (N + 1, 4)."""
        out = np.empty((len(U) + 1, 4))
        out[0] = x0
        for k, u in enumerate(U):
            out[k + 1] = self.Ad @ out[k] + self.Bd[:, 0] * u
        return out


def build_qp(params: PendulumParams, actuator: ActuatorParams, *, rate_hz: float,
             horizon: int, Q: FloatArray, R: float, track_limit: float = math.inf,
             track_margin: float = 0.0, force_limit: float = math.inf) -> CondensedQp:
    """Build the condensed QP (module docstring) of the configured plant.

    Raises
    ------
    GainError
        If a weight, the horizon, the rate or the track bound is invalid.
    """
    if not (isinstance(horizon, int) and not isinstance(horizon, bool) and horizon >= 1):
        raise GainError("horizon", horizon, "an integer >= 1 (ticks)")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise GainError("rate_hz", rate_hz, "a finite number > 0 [Hz]")
    if not (isinstance(R, (int, float)) and math.isfinite(R) and R > 0):
        raise GainError("R", R, "a finite number > 0")
    Qm = weight_matrix(Q)
    x_max = float(track_limit) - float(track_margin)
    if not x_max > 0:
        raise GainError("track_margin", track_margin,
                        f"smaller than track_limit={track_limit} (the QP's bound is their "
                        "difference)")
    lm = linear_model(params)
    Ad, Bd = zoh(lm.A, lm.B, 1.0 / rate_hz)
    Rm = np.array([[float(R)]])
    P = np.asarray(control.dare(Ad, Bd, Qm, Rm)[0], dtype=float)
    K = np.linalg.solve(Rm + Bd.T @ P @ Bd, Bd.T @ P @ Ad).ravel()
    N = horizon
    Sx = np.empty((N + 1, 4, 4))
    Su = np.zeros((N + 1, 4, N))
    Sx[0] = np.eye(4)
    for k in range(N):
        Sx[k + 1] = Ad @ Sx[k]
        Su[k + 1] = Ad @ Su[k]
        Su[k + 1, :, k] += Bd[:, 0]
    # stage weights Q on x_0 .. x_{N-1}, P on x_N (x_0 is fixed: it only shifts J)
    Qs = np.concatenate([np.broadcast_to(Qm, (N, 4, 4)), P[None]], axis=0)
    SuQ = np.einsum("kin,kij->knj", Su, Qs)  # (N+1, N, 4) = Su[k]^T Q_k
    H = 2.0 * (np.einsum("knj,kjm->nm", SuQ, Su) + float(R) * np.eye(N))
    H = 0.5 * (H + H.T)
    F = 2.0 * np.einsum("knj,kji->ni", SuQ, Sx)
    L = -np.linalg.solve(H, F)
    band = force_band(actuator, force_limit)
    rows: list[FloatArray] = []
    rows_x: list[FloatArray] = []
    n_band = n_track = 0
    if band.bounded:
        xdot_u = np.einsum("i,kin->kn", E_XDOT, Su[:N])  # (N, N)
        xdot_x = np.einsum("i,kij->kj", E_XDOT, Sx[:N])  # (N, 4)
        rows.append((np.eye(N) + band.damping * xdot_u) / band.limit)
        rows_x.append(band.damping * xdot_x / band.limit)
        n_band = N
    if math.isfinite(x_max):
        rows.append(np.einsum("i,kin->kn", E_X, Su[1:]) / x_max)
        rows_x.append(np.einsum("i,kij->kj", E_X, Sx[1:]) / x_max)
        n_track = N
    G = np.vstack(rows) if rows else np.zeros((0, N))
    Gx = np.vstack(rows_x) if rows_x else np.zeros((0, 4))
    return CondensedQp(Ad=Ad, Bd=Bd, K=K, P=P, H=H, F=F, L=L, G=G, Gx=Gx, band=band,
                       x_max=x_max, n_band=n_band, n_track=n_track)
