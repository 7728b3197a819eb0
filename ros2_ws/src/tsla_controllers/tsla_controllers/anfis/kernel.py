"""Fused training kernel: memberships, firing strengths and the premise gradient at once.

The same equations as :func:`.model.forward` and :func:`.gradients.premise_gradient` (the
readable references, which the tests compare this kernel with), arranged for speed:

- every membership function of every input is one *row* of ``mu`` (samples along the
  row, contiguous: every product below runs over long rows); the rows of one MF type form
  a block evaluated by one vectorised call on the inputs repeated per row
  (``Xb[c] = X[:, input(c)]``), so a 4-input, 2-MF gbellmf model costs one call on an
  ``(8, N)`` array instead of four; row 0 of ``mu`` is the "don't care" row of ones;
- the gathered memberships ``G[i, j] = mu[rule_ji]`` give the firing strengths
  ``w_j = weight_j prod_i G_ij`` and, from prefix and suffix products along ``i``, the
  products that exclude one input, ``prod_{l != i} G_lj``, without dividing by ``mu``;
- ``dE/dmu`` of every row is one matrix product with the fixed 0/1 matrix that maps
  ``(input i, rule j)`` to the row ``rule_ji`` uses;
- gbellmf's ``u = (t^2)^b`` is ``exp(b ln t^2)``, and its parameter derivatives reuse
  ``t``, ``ln t^2``, ``u`` and ``mu`` of the forward pass (``dmu/da = 2 b mu^2 u / a``,
  ``dmu/db = -mu^2 u ln t^2``, ``dmu/dc = 2 b mu^2 u / (a t)``); gaussmf and trimf call
  :mod:`.membership`;
- the buffers are allocated once per data set (a fresh array of a few hundred kB costs
  page faults on every epoch).

The parameters live in one ``(M_b, P)`` array per block (:meth:`Kernel.pack` /
:meth:`Kernel.unpack` convert from and to the model's per-input list).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tsla_controllers.anfis.membership import MF_TYPES, evaluate_mf, mf_deriv

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Block:
    """The rows of one MF type: ``mu[start:stop]``, of the inputs ``inputs`` (in order)."""

    kind: str
    inputs: tuple[int, ...]
    column_input: IntArray
    start: int
    stop: int



@dataclass
class Pass:
    """One forward pass over the kernel's ``N`` rows; views into the kernel's buffers.

    Arrays are feature-major (rows last, contiguous), the layout of every product. They
    are overwritten by the next :meth:`Kernel.forward`: copy what must outlive it.

    Attributes
    ----------
    mu : ndarray (1 + M, N)
        Row 0 ones, then one row per MF.
    G : ndarray (n, R, N)
        Gathered memberships ``G[i, j] = mu[rule_ji]``.
    cum : list of n ndarrays (R, N)
        ``cum[i] = prod_{l <= i} G_l``; ``cum[n - 1]`` is the product of all memberships.
    w, s, wbar : ndarray (R, N), (N,), (R, N)
        Firing strengths (weights included), their sum (1 where it is 0) and normalised.
    dead : ndarray (N,) of bool
        Rows where no rule fires.
    """

    mu: FloatArray
    G: FloatArray
    cum: list[FloatArray]
    w: FloatArray
    s: FloatArray
    wbar: FloatArray
    dead: NDArray[np.bool_]


class Kernel:
    """Index structures of one rule base, buffers for one data set, fused passes over it.

    Parameters
    ----------
    mf_types : list of str, length n
    n_mfs : list of int, length n
    rules : ndarray of int (R, n), 1-based (0 = don't care)
    rule_weights : ndarray (R,) or None
    X : ndarray (N, n)
        The rows every pass evaluates (training rows first, then e.g. checking rows).
    n_grad : int
        The first rows that :meth:`premise_gradient` sums over (0: no gradients).
    """

    def __init__(self, mf_types: Sequence[str], n_mfs: Sequence[int], rules: IntArray,
                 rule_weights: FloatArray | None, X: FloatArray, n_grad: int = 0) -> None:
        n = len(mf_types)
        R = int(rules.shape[0])
        N = int(X.shape[0])
        self.n_inputs, self.n_rules, self.n_rows, self.n_grad = n, R, N, int(n_grad)
        self.n_mfs = [int(m) for m in n_mfs]
        column: dict[tuple[int, int], int] = {}
        blocks = []
        g = 1
        for kind in MF_TYPES:
            ins = tuple(i for i in range(n) if mf_types[i] == kind)
            if not ins:
                continue
            start, owner = g, []
            for i in ins:
                for k in range(self.n_mfs[i]):
                    column[(i, k)] = g
                    owner.append(i)
                    g += 1
            blocks.append(Block(kind, ins, np.array(owner, dtype=np.int64), start, g))
        self.blocks = blocks
        self.kinds = [b.kind for b in blocks]
        self.n_columns = g
        gidx = np.zeros((R, n), dtype=np.int64)
        for j in range(R):
            for i in range(n):
                k = int(rules[j, i])
                gidx[j, i] = 0 if k == 0 else column[(i, k - 1)]
        self.gather = np.ascontiguousarray(gidx.T).ravel()  # (n R,), input-major
        scatter = np.zeros((g, n * R))
        scatter[self.gather, np.arange(n * R)] = 1.0
        self.scatter = scatter  # dE/dmu_c = sum over the (i, j) that use row c
        rw = np.ones(R) if rule_weights is None else np.asarray(rule_weights, dtype=float)
        self.rule_weights = rw.reshape(R, 1)
        self.weighted = bool(np.any(rw != 1.0))
        # data and buffers (allocated once: fresh large arrays cost page faults each epoch)
        self.Xb = [np.ascontiguousarray(X[:, b.column_input].T) for b in blocks]
        self._mu = np.empty((g, N))
        self._mu[0] = 1.0
        self._G = np.empty((n, R, N))
        self._cum = np.empty((max(n - 1, 0), R, N))
        self._w = np.empty((R, N))
        self._wbar = np.empty((R, N))
        self._s = np.empty(N)
        self._tmp = [tuple(np.empty((b.stop - b.start, N)) for _ in range(3)) for b in blocks]
        k = self.n_grad
        self._excl = np.empty((n, R, k))
        self._parts: list[tuple[FloatArray, ...]] = []

    # ------------------------------------------------------------------ parameters
    def pack(self, mf_params: Sequence[FloatArray]) -> list[FloatArray]:
        """Per-input parameter arrays -> one ``(M_b, P)`` array per block (copies)."""
        return [np.vstack([np.asarray(mf_params[i], dtype=float) for i in b.inputs])
                for b in self.blocks]

    def unpack(self, packed: Sequence[FloatArray]) -> list[FloatArray]:
        """Inverse of :meth:`pack` (copies), in input order."""
        out: list[FloatArray] = [np.empty((0, 0))] * self.n_inputs
        for b, p in zip(self.blocks, packed):
            row = 0
            for i in b.inputs:
                out[i] = p[row:row + self.n_mfs[i]].copy()
                row += self.n_mfs[i]
        return out

    # ------------------------------------------------------------------ forward
    def forward(self, packed: Sequence[FloatArray], grad: bool = True) -> Pass:
        """Memberships, firing strengths and normalisation of every row.

        ``grad``: also keep what :meth:`premise_gradient` needs (first ``n_grad`` rows).
        """
        k = self.n_grad if grad else 0
        mu = self._mu
        parts: list[tuple[FloatArray, ...]] = []
        for b, x, p, (t, t2, u) in zip(self.blocks, self.Xb, packed, self._tmp):
            m = mu[b.start:b.stop]
            if b.kind == "gbellmf":
                a, bb, c = p[:, 0:1], p[:, 1:2], p[:, 2:3]
                np.subtract(x, c, out=t)
                t /= a
                np.multiply(t, t, out=t2)
                if nonzero_b := bool(np.all(bb != 0.0)):
                    if t2.all():
                        np.log(t2, out=u)
                    else:
                        with np.errstate(divide="ignore"):
                            np.log(t2, out=u)  # ln t^2 (-inf where t == 0)
                    logt2 = u[:, :k].copy() if k else u
                    u *= bb
                    np.exp(u, out=u)  # u = (t^2)^b
                else:
                    np.power(t2, bb, out=u)
                np.add(u, 1.0, out=m)
                np.divide(1.0, m, out=m)
                if k:
                    tg, mg = t[:, :k], m[:, :k]
                    mu2u = mg * mg
                    mu2u *= u[:, :k]
                    nz = tg != 0.0
                    if nz.all():
                        if not nonzero_b:
                            logt2 = np.log(t2[:, :k])
                        inv_t = np.divide(1.0, tg)
                    else:
                        logt2 = np.where(nz, np.log(np.where(nz, t2[:, :k], 1.0)), 0.0)
                        inv_t = np.where(nz, 1.0 / np.where(nz, tg, 1.0), 0.0)
                    parts.append((mu2u, logt2, inv_t))
            else:
                m[:] = evaluate_mf(b.kind, x.T, p).T
                if k:
                    parts.append((mf_deriv(b.kind, x[:, :k].T, p),))
        self._parts = parts
        n = self.n_inputs
        G = self._G
        # (mode="clip": the indices are valid by construction, and "raise" with out= is slow)
        np.take(mu, self.gather, axis=0, out=G.reshape(-1, self.n_rows), mode="clip")
        cum = [G[0]]
        for i in range(1, n):
            cum.append(np.multiply(cum[i - 1], G[i], out=self._cum[i - 1]))
        w = cum[n - 1]
        if self.weighted:
            w = np.multiply(w, self.rule_weights, out=self._w)
        s = np.sum(w, axis=0, out=self._s)
        dead = s == 0.0
        if dead.any():
            s[dead] = 1.0
        wbar = np.divide(w, s, out=self._wbar)
        return Pass(mu, G, cum, w, s, wbar, dead)

    # ------------------------------------------------------------------ gradient
    def premise_gradient(self, fp: Pass, packed: Sequence[FloatArray], dEdy: FloatArray,
                         f: FloatArray, yhat: FloatArray) -> list[FloatArray]:
        """``dE/dtheta`` per block ``(M_b, P)`` over the first ``n_grad`` rows.

        Needs the last :meth:`forward` to have run with ``grad=True``.

        Parameters
        ----------
        dEdy : ndarray (n_grad,)
            ``dE/dyhat`` (``-2 (y - yhat)``, 0 on dead rows).
        f : ndarray (R, n_grad)
            Rule outputs.
        yhat : ndarray (n_grad,)
            Model outputs.
        """
        k = self.n_grad
        n = self.n_inputs
        base = f - yhat
        base *= dEdy / fp.s[:k]  # dE/dw_j, (R, k)
        if self.weighted:
            base *= self.rule_weights
        G, excl = fp.G, self._excl  # excl[i] = base * prod_{l != i} G_l
        excl[n - 1] = base
        for i in range(n - 1, 0, -1):
            np.multiply(excl[i], G[i, :, :k], out=excl[i - 1])
        for i in range(1, n):
            excl[i] *= fp.cum[i - 1][:, :k]
        D = self.scatter @ excl.reshape(-1, k)  # dE/dmu per MF row, (1 + M, k)
        grads = []
        for b, p, part in zip(self.blocks, packed, self._parts):
            Db = D[b.start:b.stop]
            if b.kind == "gbellmf":
                mu2u, logt2, inv_t = part
                Q = np.multiply(Db, mu2u, out=mu2u)
                two_b_a = 2.0 * p[:, 1] / p[:, 0]
                g = np.empty_like(p)
                g[:, 0] = two_b_a * Q.sum(axis=1)
                g[:, 1] = -np.einsum("cn,cn->c", Q, logt2)
                g[:, 2] = two_b_a * np.einsum("cn,cn->c", Q, inv_t)
                grads.append(g)
            else:
                grads.append(np.einsum("cn,ncp->cp", Db, part[0]))
        return grads
