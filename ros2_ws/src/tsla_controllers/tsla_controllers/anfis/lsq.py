"""The consequents' least-squares problem of hybrid learning, and a fast exact solver for it.

For ``N`` samples, ``n`` inputs and ``R`` rules, first order: the design matrix is
``A[s, j (n+1) + l] = wbar_sj [x_s, 1]_l`` (``(N, R (n+1))``), zero order ``A = wbar``;
the consequents minimise ``||y - A theta||^2``.

:func:`least_squares_consequents` is the reference: ``numpy.linalg.lstsq`` (SVD, the
minimum-norm solution when ``A`` is rank deficient). :class:`ConsequentSolver` gives the
same solution at a fraction of the cost for the full-rank problems training meets: it
centres the inputs (``f_j = p_j . (x - xm) + r'_j``, the same column space, better
conditioned), forms the normal equations ``(D A^T A D) z = D A^T y`` with Jacobi scaling
``D = diag(1 / ||A_col||)``, solves them and refines the solution with the true residual
(seminormal iterative refinement: ``z += (D A^T A D)^{-1} D A^T (y - A D z)``), which
brings it to the accuracy of a QR or SVD solution. Each correction estimates the error of
the previous solution; if the corrections do not fall below ``1e-8`` of the solution within
:data:`MAX_REFINEMENTS` steps (``cond(A)`` beyond about ``1e7``), if a column is zero (a
rule that never fires) or the system is singular, the solver returns ``None`` and the
caller uses :func:`least_squares_consequents`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

MAX_REFINEMENTS = 3
"""Refinement steps before :class:`ConsequentSolver` gives up (and lstsq is used)."""
ACCEPT = 1e-8
"""Accept when the last correction is at most this fraction of the solution (inf-norm of
the scaled solution ``z = theta ||A_col||``, its components in units of fit)."""


def consequent_regressor(X: FloatArray, wbar: FloatArray, order: int) -> FloatArray:
    """Design matrix of the consequents' least-squares problem.

    First order: ``A[n, j (n+1) + l] = wbar_nj * [x_n, 1]_l``, shape ``(N, R (n + 1))``;
    zero order: ``A = wbar``, shape ``(N, R)``. The consequents are determined by the data
    only if ``A`` has full column rank.
    """
    if order == 0:
        return wbar
    N, n = X.shape
    R = wbar.shape[1]
    Xa = np.hstack([X, np.ones((N, 1))])
    return (wbar[:, :, None] * Xa[:, None, :]).reshape(N, R * (n + 1))


def least_squares_consequents(X: FloatArray, y: FloatArray, wbar: FloatArray,
                              order: int) -> FloatArray:
    """Consequents ``(R, n + 1)`` minimising ``sum (y - sum_j wbar_j f_j)^2`` (lstsq).

    Design matrix :func:`consequent_regressor`. ``numpy.linalg.lstsq`` (SVD) gives the
    minimum-norm solution when the system is rank deficient.
    """
    n = X.shape[1]
    R = wbar.shape[1]
    A = consequent_regressor(X, wbar, order)
    if order == 0:
        r, *_ = np.linalg.lstsq(A, y, rcond=None)
        out = np.zeros((R, n + 1))
        out[:, n] = r
        return out
    theta, *_ = np.linalg.lstsq(A, y, rcond=None)
    return np.asarray(theta.reshape(R, n + 1), dtype=float)


class ConsequentSolver:
    """Least squares for the consequents of one training set, many times (once per epoch).

    Parameters
    ----------
    X : ndarray (N, n)
        Training inputs (fixed); ``y`` ``(N,)`` the targets.
    n_rules : int
    order : int
        1 (linear consequents) or 0 (constant).
    """

    def __init__(self, X: FloatArray, y: FloatArray, n_rules: int, order: int) -> None:
        N, n = X.shape
        self.X, self.y, self.order = X, y, order
        self.n, self.R = n, n_rules
        self.xm = X.mean(axis=0) if order == 1 else np.zeros(n)
        Xa = np.hstack([X - self.xm, np.ones((N, 1))]) if order == 1 else np.ones((N, 1))
        self.XaT = np.ascontiguousarray(Xa.T)  # (n + 1, N) or (1, N)
        self._AT = np.empty((n_rules, self.XaT.shape[0], N))
        self.fallbacks = 0
        """Solves that went to lstsq."""
        self.refinements = 0
        """Refinement steps in all solves."""

    def solve(self, wbarT: FloatArray) -> FloatArray:
        """Consequents ``(R, n + 1)`` for normalised firing strengths ``wbarT (R, N)``.

        Equal to :func:`least_squares_consequents` (``wbar = wbarT.T``) to rounding (module
        docstring).
        """
        theta = self._normal(wbarT)
        if theta is None:
            self.fallbacks += 1
            return least_squares_consequents(self.X, self.y, wbarT.T, self.order)
        n, R = self.n, self.R
        out = np.zeros((R, n + 1))
        if self.order == 1:
            t = theta.reshape(R, n + 1)
            out[:, :n] = t[:, :n]
            out[:, n] = t[:, n] - t[:, :n] @ self.xm
        else:
            out[:, n] = theta
        return out

    def _normal(self, wbarT: FloatArray) -> FloatArray | None:
        N = wbarT.shape[1]
        AT = np.multiply(wbarT[:, None, :], self.XaT[None, :, :], out=self._AT).reshape(-1, N)
        M = AT @ AT.T
        d = M.diagonal().copy()
        if not (float(d.min()) > 0.0 and math.isfinite(float(d.max()))):
            return None  # a rule that never fires: lstsq's minimum-norm solution
        sc = 1.0 / np.sqrt(d)
        M *= sc[:, None]
        M *= sc[None, :]
        y = self.y
        try:
            z = np.linalg.solve(M, sc * (AT @ y))
            for _ in range(MAX_REFINEMENTS):
                r = y - (sc * z) @ AT
                dz = np.linalg.solve(M, sc * (AT @ r))
                z += dz
                self.refinements += 1
                zmax = float(abs(z).max())
                if not math.isfinite(zmax):
                    return None
                if float(abs(dz).max()) <= ACCEPT * zmax:
                    return sc * z
        except np.linalg.LinAlgError:
            return None
        return None
