"""The consequents' least-squares problem of hybrid learning, and a fast exact solver for it.

For ``N`` samples, ``n`` inputs and ``R`` rules, first order: the design matrix is
``A[s, j q + l] = wbar_sj xa_sl`` with ``xa_s = [x_s, 1]`` (``q = n + 1``, ``A`` of shape
``(N, R q)``, row ``s`` is ``kron(wbar_s, xa_s)``), zero order ``A = wbar`` (``q = 1``,
``xa_s = [1]``); the consequents minimise ``||y - A theta||^2``.

:func:`least_squares_consequents` is the reference: ``numpy.linalg.lstsq`` (SVD, the
minimum-norm solution when ``A`` is rank deficient). :class:`ConsequentSolver` gives the
same solution at a fraction of the cost for the full-rank problems training meets:

- it centres the inputs (``f_j = p_j . (x - xm) + r'_j``: the same column space, better
  conditioned);
- it builds the normal matrix from the Kronecker structure of the rows,
  ``A^T A = sum_s (wbar_s wbar_s^T) kron (xa_s xa_s^T)``, i.e.
  ``(A^T A)[(j, l), (k, m)] = sum_s wbar_sj wbar_sk xa_sl xa_sm``: one matrix product
  ``C = W2 @ Pu`` of the *distinct* rule-pair products ``W2 (U, N)`` and the distinct
  input-pair products ``Pu[s, (l <= m)] = xa_sl xa_sm`` ``(N, q (q + 1)/2)``, scattered
  into the ``(R q, R q)`` matrix. Two rule pairs ``(j, k)`` whose unordered MF indices
  agree on every input have equal products (up to their rule weights); a grid partition
  with ``m`` MFs on ``n`` inputs has ``U = (m (m + 1)/2)^n`` distinct pairs (81 for 2 MFs
  on 4 inputs, against ``(R q)^2 / 2 = 3200`` distinct entries of a plain ``A^T A``:
  ``1.2`` instead of ``3.2`` MFLOP for 500 samples);
- it solves ``A^T A theta = A^T y`` by a Cholesky factorisation (LAPACK
  ``dpotrf``/``dpotrs``) and refines the solution with the true residual (seminormal
  iterative refinement: ``theta += (A^T A)^{-1} A^T (y - A theta)``), which brings it to
  the accuracy of a QR or SVD solution. The factorisation and the triangular solves are
  invariant to the Jacobi scaling ``D = diag(1 / ||A_col||)`` (their rounding errors are
  those of ``D A^T A D``: van der Sluis; Demmel 1989), so it is not applied; it enters
  the tests below, in the units of fit ``z = theta ||A_col||``.

The conditioning is checked twice. A squared Cholesky pivot ``r_ii^2 / ||A_i||^2`` of
the scaled matrix (unit diagonal) below ``PIVOT_MIN`` proves ``cond(D A^T A D) > 1e14``
(its smallest eigenvalue is at most every pivot). Each correction estimates the error of
the previous solution; if the corrections do not fall below ``ACCEPT`` of the solution
(2-norms of ``z``) within :data:`MAX_REFINEMENTS` steps (``cond(A)`` beyond about
``1e7``), if a column is zero (a rule that never fires) or the factorisation fails, the
solver falls back to :func:`least_squares_consequents`.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.linalg import lapack

from tsla_msgs_py.types import FloatArray, IntArray

MAX_REFINEMENTS = 3
"""Refinement steps before :class:`ConsequentSolver` gives up (and lstsq is used)."""
ACCEPT = 1e-8
"""Accept when the last correction is at most this fraction of the solution (2-norms of
the scaled solution ``z = theta ||A_col||``, its components in units of fit)."""
PIVOT_MIN = 1e-14
"""Fall back when a squared Cholesky pivot of the unit-diagonal scaled normal matrix is
below this (its condition number is then above ``1 / PIVOT_MIN``)."""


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


def rule_pair_classes(n_rules: int, rules: IntArray | None = None,
                      rule_weights: FloatArray | None = None
                      ) -> tuple[IntArray, IntArray, IntArray, FloatArray | None]:
    """Distinct products ``wbar_j wbar_k`` of the rule pairs (module docstring).

    Parameters
    ----------
    n_rules : int
        ``R``.
    rules : ndarray of int (R, n), optional
        1-based MF indices (0: don't care). Without them every unordered pair is its own
        class.
    rule_weights : ndarray (R,), optional
        With ``rules``: the weights ``c_j`` (``wbar_j`` carries ``c_j``).

    Returns
    -------
    cls : ndarray of int (R, R)
        Class of each ordered pair (symmetric).
    jrep, krep : ndarray of int (U,)
        A representative pair per class: ``wbar_jrep wbar_krep`` is its product.
    scale : ndarray (U, 1) or None
        ``1 / (c_jrep c_krep)``: the representative's product times ``scale`` is the
        unweighted product ``prod_i mu mu / S^2``; None when every weight is 1.
    """
    R = int(n_rules)
    j, k = np.triu_indices(R)
    wt = np.ones(R) if rule_weights is None else np.asarray(rule_weights, dtype=float)
    if rules is None:
        inv, first = np.arange(j.size), np.arange(j.size)
    else:
        # per input the unordered pair (lo, hi): classes in lexicographic order over inputs
        sig = np.stack([np.minimum(rules[j], rules[k]), np.maximum(rules[j], rules[k])],
                       axis=2).reshape(j.size, -1)
        # the representative of a class: its pair of largest |c_j c_k| (nonzero if any)
        order = np.argsort(-np.abs(wt[j] * wt[k]), kind="stable")
        _, first_sorted, inv_sorted = np.unique(sig[order], axis=0, return_index=True,
                                                return_inverse=True)
        first = order[first_sorted]
        inv = np.empty(j.size, dtype=np.int64)
        inv[order] = inv_sorted.ravel()
    cls = np.empty((R, R), dtype=np.int64)
    cls[j, k] = inv
    cls[k, j] = inv
    jrep, krep = j[first].astype(np.int64), k[first].astype(np.int64)
    scale = None
    if rules is not None and np.any(wt != 1.0):
        with np.errstate(divide="ignore"):
            scale = (1.0 / (wt[jrep] * wt[krep])).reshape(-1, 1)
    return cls, jrep, krep, scale


@lru_cache(maxsize=32)
def pair_structure(R: int, q: int, rules: bytes | None, n: int, weights: bytes | None
                   ) -> tuple[IntArray, IntArray, IntArray, FloatArray | None]:
    """``(index, jrep, krep, scale)`` of a rule base (:class:`ConsequentSolver`), cached:
    a rule base is trained many times (its classes cost about 0.5 ms, a fast training
    about 15)."""
    rl = None if rules is None else np.frombuffer(rules, dtype=np.int64).reshape(R, n)
    wt = None if weights is None else np.frombuffer(weights, dtype=np.float64)
    cls, jrep, krep, scale = rule_pair_classes(R, rl, wt)
    lo, hi = np.triu_indices(q)
    lm = np.empty((q, q), dtype=np.int64)
    lm[lo, hi] = np.arange(lo.size)
    lm[hi, lo] = np.arange(lo.size)
    P = R * q
    index = (cls[:, None, :, None] * lo.size + lm[None, :, None, :]).reshape(P * P)
    for a in (index, jrep, krep, scale):
        if a is not None:
            a.flags.writeable = False
    return index, jrep, krep, scale


class ConsequentSolver:
    """Least squares for the consequents of one training set, many times (once per epoch).

    Parameters
    ----------
    X : ndarray (N, n)
        Training inputs (fixed); ``y`` ``(N,)`` the targets.
    n_rules : int
    order : int
        1 (linear consequents) or 0 (constant).
    rules : ndarray of int (R, n), optional
        The rule base (1-based MF indices, 0: don't care): rule pairs with equal products
        share one row of the normal-matrix product (:func:`rule_pair_classes`).
    rule_weights : ndarray (R,), optional
        The rules' weights (with ``rules``).
    """

    def __init__(self, X: FloatArray, y: FloatArray, n_rules: int, order: int,
                 rules: IntArray | None = None, rule_weights: FloatArray | None = None
                 ) -> None:
        N, n = X.shape
        self.X, self.y, self.order = X, y, order
        self.n, self.R = n, int(n_rules)
        self.xm = X.mean(axis=0) if order == 1 else np.zeros(n)
        Xa = np.hstack([X - self.xm, np.ones((N, 1))]) if order == 1 else np.ones((N, 1))
        q = Xa.shape[1]
        self.q = q
        self.Xa = np.ascontiguousarray(Xa)  # (N, q)
        self.XaT = np.ascontiguousarray(Xa.T)  # (q, N)
        self.XaY = self.Xa * y[:, None]  # (N, q)
        lo, hi = np.triu_indices(q)
        self.Pu = np.ascontiguousarray(Xa[:, lo] * Xa[:, hi])  # (N, q (q + 1)/2)
        rl = None if rules is None else np.ascontiguousarray(rules, dtype=np.int64)
        rw = None if rules is None or rule_weights is None else \
            np.ascontiguousarray(rule_weights, dtype=np.float64)
        self.index, self.jrep, self.krep, self.scale = pair_structure(
            self.R, q, None if rl is None else rl.tobytes(), 0 if rl is None else rl.shape[1],
            None if rw is None else rw.tobytes())
        wt = np.ones(self.R) if rules is None or rule_weights is None else \
            np.asarray(rule_weights, dtype=float)
        self.zero_weight = bool(np.any(wt == 0.0))
        self.inv_wt = None if rules is None or not np.any(wt != 1.0) else \
            np.repeat(1.0 / np.where(wt == 0.0, 1.0, wt), q)
        P = self.R * q
        self.diag = np.ascontiguousarray(self.index[::P + 1])
        U = self.jrep.size
        self._W2 = np.empty((U, N))
        self._W2b = np.empty((U, N))
        self._C = np.empty((U, lo.size))
        self._M = np.empty((P, P))
        self.fallbacks = 0
        """Solves that went to lstsq."""
        self.refinements = 0
        """Refinement steps in all solves."""

    def solve(self, wbarT: FloatArray) -> FloatArray:
        """Consequents ``(R, n + 1)`` for normalised firing strengths ``wbarT (R, N)``.

        Equal to :func:`least_squares_consequents` (``wbar = wbarT.T``) to rounding (module
        docstring); its result itself when the solver falls back to it.
        """
        cons, centred = self._solve(wbarT)
        return self.uncentre(cons) if centred else cons

    def solve_centred(self, wbarT: FloatArray) -> FloatArray:
        """:meth:`solve` in the centred form ``f_j = p_j . (x - xm) + r'_j``: ``(R, n + 1)``.

        ``[p_j, r'_j]`` with ``r'_j = r_j + p_j . xm`` (``xm`` = :attr:`xm`, 0 for zero
        order).
        """
        cons, centred = self._solve(wbarT)
        if not centred:
            cons[:, self.n] += cons[:, :self.n] @ self.xm
        return cons

    def _solve(self, wbarT: FloatArray) -> tuple[FloatArray, bool]:
        theta = None if self.zero_weight else self._normal(wbarT)
        if theta is None:
            self.fallbacks += 1
            return least_squares_consequents(self.X, self.y, wbarT.T, self.order), False
        if self.order == 1:
            return theta.reshape(self.R, self.n + 1), True
        out = np.zeros((self.R, self.n + 1))
        out[:, self.n] = theta
        return out, True

    def uncentre(self, cons: FloatArray) -> FloatArray:
        """Centred consequents (:meth:`solve_centred`) -> ``[p_j, r_j]`` (a new array)."""
        out = np.array(cons, dtype=float)
        out[:, self.n] -= out[:, :self.n] @ self.xm
        return out

    def normal_matrix(self, wbarT: FloatArray) -> FloatArray:
        """``A^T A`` (or its unweighted form, module docstring) from the Kronecker structure.

        Returns the solver's buffer ``(R q, R q)``, overwritten by the next call.
        """
        W2 = np.take(wbarT, self.jrep, axis=0, out=self._W2, mode="clip")
        W2 *= np.take(wbarT, self.krep, axis=0, out=self._W2b, mode="clip")
        C = np.matmul(W2, self.Pu, out=self._C)
        if self.scale is not None:
            C *= self.scale
        M = self._M
        np.take(C.ravel(), self.index, out=M.ravel(), mode="clip")
        return M

    def _normal(self, wbarT: FloatArray) -> FloatArray | None:
        M = self.normal_matrix(wbarT)
        d = M.diagonal().copy()  # squared column norms (of the unweighted columns)
        if not (float(d.min()) > 0.0 and math.isfinite(float(d.max()))):
            return None  # a rule that never fires: lstsq's minimum-norm solution
        # Cholesky of M itself: the factor of D M D (D = diag(d)^(-1/2)) is the factor of M
        # times D, and the rounding errors of the factorisation and of the triangular
        # solves are those of the scaled problem (van der Sluis; Demmel 1989), so the
        # scaling only enters the tests: the scaled pivots and the scaled correction.
        # (M is symmetric: its transpose is the Fortran-ordered matrix LAPACK factors.)
        c, info = lapack.dpotrf(M.T, lower=0, clean=0, overwrite_a=1)
        if info != 0 or float((c.diagonal() ** 2 / d).min()) < PIVOT_MIN:
            return None
        # with rule weights M is the unweighted matrix: solve for phi = weight * theta
        iw = self.inv_wt
        y, R, q = self.y, self.R, self.q
        rhs = (wbarT @ self.XaY).ravel()
        phi, info = lapack.dpotrs(c, rhs if iw is None else rhs * iw)
        for _ in range(MAX_REFINEMENTS):
            if info != 0:
                return None
            th = (phi if iw is None else phi * iw).reshape(R, q)
            r = y - np.einsum("ln,ln->n", th.T @ wbarT, self.XaT)  # y - A theta
            g = (wbarT @ (self.Xa * r[:, None])).ravel()  # A^T r
            dphi, info = lapack.dpotrs(c, g if iw is None else g * iw)
            phi += dphi
            self.refinements += 1
            # the correction in units of fit (z = theta ||A_col|| = phi sqrt(d), 2-norms)
            dz2, z2 = float(dphi @ (d * dphi)), float(phi @ (d * phi))
            if not math.isfinite(z2):
                return None
            if info == 0 and dz2 <= ACCEPT ** 2 * z2:
                return np.asarray(phi if iw is None else phi * iw, dtype=float)
        return None
