"""Linear-quadratic regulator on the linearised cart-pole (python-control's ``lqr``)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np

from tsla_controllers.base import saturate
from tsla_controllers.errors import GainError
from tsla_msgs_py.inputs import LIMITS
from tsla_msgs_py.types import FloatArray
from tsla_plant.linear import linear_model
from tsla_plant.params import PendulumParams

PAPER_Q = (1200.0, 0.0, 100.0, 0.0)
"""The paper's eq. 76, diagonal."""
PAPER_R = 1.0


def weight_matrix(Q: Sequence[float] | FloatArray) -> FloatArray:
    """Q from 4 diagonal entries or 16 row-major entries; symmetric positive semidefinite.

    Raises
    ------
    GainError
        If the size is neither 4 nor 16, an entry is not finite, or Q is not symmetric
        positive semidefinite.
    """
    q = np.asarray(Q, dtype=float).ravel()
    if q.size == 4:
        mat = np.diag(q)
    elif q.size == 16:
        mat = q.reshape(4, 4)
    else:
        raise GainError("Q", q.tolist(), "4 diagonal entries or 16 row-major entries")
    if not np.all(np.isfinite(mat)):
        raise GainError("Q", q.tolist(), "finite")
    if not np.allclose(mat, mat.T) or np.min(np.linalg.eigvalsh(mat)) < -1e-12:
        raise GainError("Q", q.tolist(), "symmetric positive semidefinite")
    return mat


def lqr_gain(params: PendulumParams | None = None, Q: Sequence[float] | FloatArray = PAPER_Q,
             R: float = PAPER_R) -> FloatArray:
    """K (shape (4,)) of ``u = -K x`` minimising ``∫ xᵀQx + uᵀRu dt`` on the linear model.

    Solves the continuous algebraic Riccati equation ``AᵀX + XA - XBR⁻¹BᵀX + Q = 0`` with
    SciPy's ``solve_continuous_are`` and returns ``K = R⁻¹BᵀX``: the computation
    ``control.lqr`` makes without slycot, to the bit (tested against it), without the
    1.4 s that importing python-control costs every node that starts. The model is
    :func:`tsla_plant.linear.linear_model` of the same parameters as the plant.
    """
    import scipy.linalg

    if not (isinstance(R, (int, float)) and math.isfinite(R) and R > 0):
        raise GainError("R", R, "a finite number > 0")
    lm = linear_model(params)
    A = np.array(lm.A, ndmin=2, dtype=float)
    B = np.array(lm.B, ndmin=2, dtype=float)
    Rm = np.array([[float(R)]], ndmin=2, dtype=float)
    Qm = weight_matrix(Q)
    try:  # where it fails, SciPy warns on stderr first: its words go in the refusal
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            X = scipy.linalg.solve_continuous_are(A, B, Qm, Rm)
            K = np.linalg.solve(Rm, B.T @ X)
        if not np.all(np.isfinite(K)):
            raise ValueError(f"the gain K={K.ravel().tolist()} is not finite")
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise _no_gain(Qm, float(R), B, params or PendulumParams(), exc) from None
    return np.asarray(K, dtype=float).ravel()


GAIN_SPAN = 1e12
"""Q's largest entry and R within this factor of each other: SciPy's Riccati solver finds the
gain of the paper's model up to a ratio of about 1e15 either way."""


def _no_gain(Qm: FloatArray, R: float, B: FloatArray, params: PendulumParams,
             exc: Exception) -> GainError:
    """The refusal when the Riccati solver finds no gain: names the weight (or the model)
    at fault, the range, and the solver's own words."""
    q_max = float(np.max(np.abs(Qm)))
    why = f"SciPy's Riccati solver found no LQR gain ({str(exc).rstrip('.')})"
    if q_max > GAIN_SPAN * R:
        q = np.diag(Qm).tolist() if np.count_nonzero(Qm - np.diag(np.diag(Qm))) == 0 \
            else Qm.ravel().tolist()
        return GainError("Q", q, f"at most {GAIN_SPAN:g} * R = {GAIN_SPAN * R:g} in each entry; "
                         f"{why}")
    if R > GAIN_SPAN * max(q_max, 1.0):
        return GainError("R", R, f"at most {GAIN_SPAN:g} times Q's largest entry "
                         f"({max(q_max, 1.0):g}); {why}")
    if R * GAIN_SPAN < q_max or R < 1.0 / GAIN_SPAN:
        return GainError("R", R, f"at least {1.0 / GAIN_SPAN:g}; {why}")
    pole = (params.pole_mass, params.pole_length, params.pole_inertia)
    return GainError("model.(pole_mass, pole_length, pole_inertia)", pole,
                     f"a pendulum the cart's force reaches (B = {B.ravel().tolist()} leaves "
                     f"it all but uncontrollable); {why}")


class LqrController:
    """``u = -K (x - x_ref)``, optionally clipped to ``±force_limit``.

    Parameters
    ----------
    params : PendulumParams
        Model the gain is designed on (the plant's).
    Q : sequence of 4 or 16 floats
        State weight (diagonal, or full row-major).
    R : float
        Input weight.
    x_ref : sequence of 4 floats
        Reference deviation state ``[x, xdot, phi, phidot]``.
    force_limit : float
        Output clip [N] (``inf``: none).
    K : sequence of 4 floats, optional
        Use this gain instead of designing one.
    """

    name = "lqr"

    def __init__(self, params: PendulumParams | None = None,
                 Q: Sequence[float] | FloatArray = PAPER_Q, R: float = PAPER_R,
                 x_ref: Sequence[float] = (0.0, 0.0, 0.0, 0.0), force_limit: float = math.inf,
                 K: Sequence[float] | None = None) -> None:
        self.K = lqr_gain(params, Q, R) if K is None else np.asarray(K, dtype=float).ravel()
        ref = np.asarray(x_ref, dtype=float).ravel()
        if ref.shape != (4,) or not np.all(np.isfinite(ref)):
            raise GainError("x_ref", ref.tolist(), "4 finite numbers [x, xdot, phi, phidot]")
        with np.errstate(over="ignore"):
            pull = abs(float(self.K @ ref))
        if not (abs(ref[2]) <= math.pi and pull <= LIMITS.force):
            raise GainError("x_ref", ref.tolist(), f"a reference with phi in [-pi, pi] that "
                            f"the gain turns into a plausible force: |K x_ref| = {pull:.3g} N "
                            f"at the upright, at most {LIMITS.force:g} N (a command beyond it "
                            "is refused downstream)")
        if not (force_limit > 0):
            raise GainError("force_limit", force_limit, "> 0 (.inf for none)")
        self.x_ref = ref
        self.force_limit = float(force_limit)
        self._k = [float(v) for v in self.K]
        self._r = [float(v) for v in ref]

    def reset(self) -> None:
        """Memoryless: nothing to reset."""

    def track(self, applied_force: float) -> None:
        """Memoryless: nothing to align."""

    def compute(self, t: float, state: FloatArray) -> float:
        k, r = self._k, self._r
        u = -(k[0] * (state[0] - r[0]) + k[1] * (state[1] - r[1])
              + k[2] * (state[2] - r[2]) + k[3] * (state[3] - r[3]))
        return saturate(u, self.force_limit)
