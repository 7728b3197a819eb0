"""Fused training kernel: memberships, firing strengths and the premise gradient at once.

The same equations as :func:`.model.forward` and :func:`.gradients.premise_gradient` (the
readable references, which the tests compare this kernel with), arranged for speed:

- every membership function of every input is one *row* of ``mu`` (samples along the
  row, contiguous: every product below runs over long rows); the rows of one MF type form
  a block evaluated by one vectorised call on the inputs repeated per row
  (``Xb[c] = X[:, input(c)]``), so a 4-input, 2-MF gbellmf model costs one call on an
  ``(8, N)`` array instead of four; row 0 of ``mu`` is the "don't care" row of ones;
- the firing strengths ``w_j = weight_j prod_i mu[rule_ji]`` come from a
  :class:`ProductTree` over the rules' shared prefixes (a grid partition's ``m^n`` rules
  cost ``m + m^2 + ... + m^n`` row products, each level one broadcast multiply);
- the premise gradient uses the log-derivative: with ``H_j = dE/dyhat (f_j - yhat) wbar_j``
  (``= dE/dw_j w_j``), ``dE/dtheta_c = sum_n D_c dln(mu_c)/dtheta`` where
  ``D_c = sum_{j: rule j uses row c} H_j`` is one product with a fixed 0/1 matrix. For
  gbellmf (``t = (x - c)/a``, ``u = (t^2)^b = exp(b ln t^2)``, ``mu = 1/(1 + u)``,
  ``v = u mu``): ``dln mu/da = 2 b v / a``, ``dln mu/db = -v ln t^2``,
  ``dln mu/dc = 2 b v / (a t)`` (the ``t = 0`` terms are 0, as in the reference); for
  gaussmf (``d = (x - c)/sigma``): ``dln mu/dsigma = d^2/sigma``, ``dln mu/dc = d/sigma``;
  for trimf ``dE/dmu_c = D_c / mu_c`` where ``mu_c > 0`` (its derivatives vanish
  elsewhere) times :func:`.membership.mf_deriv`. No excluded products are needed, and a
  membership that underflows to 0 contributes its true (vanishing) term;
- the MF arguments ``t = (x - c)/a`` (gaussmf ``(x - c)/sigma``) of a block are one small
  matrix product ``Coef @ [x - xm; 1]`` (no broadcast subtract and divide);
- the buffers are allocated once per data set (a fresh array of a few hundred kB costs
  page faults on every epoch). The infinities of ``ln 0``, ``1/0`` and ``exp`` overflow are
  handled explicitly (their warnings are off inside :meth:`Kernel.forward`).

Speed: at these sizes (8 MF rows, 16 rules, 1000 samples) a numpy call costs about as much
as its arithmetic, so the passes are arranged to make few calls on whole blocks.

The parameters live in one ``(M_b, P)`` array per block (:meth:`Kernel.pack` /
:meth:`Kernel.unpack` convert from and to the model's per-input list).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tsla_controllers.anfis.membership import MF_TYPES, evaluate_mf, mf_deriv
from tsla_msgs_py.types import BoolArray, FloatArray, IntArray


class ProductTree:
    """Products ``P_j = prod_i F[idx[i, j]]`` of factor rows, level by level over ``i``.

    Level ``i`` holds one row per distinct prefix ``(idx[0, j] ... idx[i, j])``, the product
    of its parent prefix's row and factor row ``idx[i, j]``. A level that is the full
    product of the previous level and the consecutive factor rows ``group[i]`` (in that
    order: a grid partition) is one broadcast multiply; other levels gather.

    Parameters
    ----------
    idx : ndarray of int (n, J)
        Factor row of each level and product.
    groups : list of n (start, count)
        The consecutive factor rows of each level for the broadcast case.
    width : int
        Length of the rows (samples).
    """

    def __init__(self, idx: IntArray, groups: Sequence[tuple[int, int]], width: int) -> None:
        n, J = idx.shape
        prefixes: list[tuple[int, ...]] = [()] * J
        prev: dict[tuple[int, ...], int] = {(): 0}
        self.levels: list[tuple[bool, IntArray, IntArray, FloatArray | None,
                                FloatArray | None]] = []
        for i in range(n):
            keys = [prefixes[j] + (int(idx[i, j]),) for j in range(J)]
            nodes = list(dict.fromkeys(keys))
            start, count = groups[i]
            full = nodes == [(*p, start + k) for p in prev for k in range(count)]
            parent = np.array([prev[k[:-1]] for k in nodes], dtype=np.int64)
            row = np.array([k[-1] for k in nodes], dtype=np.int64)
            view = full and i == 0  # level 0, full: the factor rows themselves
            buf = None if view else np.empty((len(nodes), width))
            tmp = None if (full or i == 0) else np.empty((len(nodes), width))
            self.levels.append((full, parent, row, buf, tmp))
            prev = {k: u for u, k in enumerate(nodes)}
            prefixes = keys
        leaf = np.array([prev[k] for k in prefixes], dtype=np.int64)
        self.leaf = None if np.array_equal(leaf, np.arange(len(prev))) else leaf
        self.groups = list(groups)
        self.n_nodes = len(prev)

    def evaluate(self, F: FloatArray, out: FloatArray) -> FloatArray:
        """``out[j] = prod_i F[idx[i, j]]``; ``F (rows, width)``, ``out (J, width)``."""
        L = F
        last = len(self.levels) - 1
        for i, (full, parent, row, buf, tmp) in enumerate(self.levels):
            dest = out if (i == last and self.leaf is None) else buf
            start, count = self.groups[i]
            if full and i == 0:
                L = F[start:start + count]
                if dest is out:
                    np.copyto(out, L)
                    L = out
                continue
            assert dest is not None
            if full:
                np.multiply(L[:, None, :], F[None, start:start + count, :],
                            out=dest.reshape(L.shape[0], count, -1))
            elif i == 0:
                np.take(F, row, axis=0, out=dest, mode="clip")
            else:
                assert tmp is not None
                np.take(L, parent, axis=0, out=tmp, mode="clip")
                np.multiply(tmp, np.take(F, row, axis=0, mode="clip"), out=dest)
            L = dest
        if self.leaf is not None:
            np.take(L, self.leaf, axis=0, out=out, mode="clip")
        return out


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
    w, s, wbar : ndarray (R, N), (N,), (R, N)
        Firing strengths (weights included), their sum (1 where it is 0) and normalised.
    dead : ndarray (N,) of bool
        Rows where no rule fires (read only).
    any_dead : bool
        ``dead.any()``.
    """

    mu: FloatArray
    w: FloatArray
    s: FloatArray
    wbar: FloatArray
    dead: BoolArray
    any_dead: bool = False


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
        self.column = column
        gidx = np.array([[0 if int(rules[j, i]) == 0 else column[(i, int(rules[j, i]) - 1)]
                          for j in range(R)] for i in range(n)], dtype=np.int64).reshape(n, R)
        self.gather = gidx  # (n, R): the mu row of input i that rule j uses (0: ones)
        self.tree = ProductTree(gidx, [(column[(i, 0)], self.n_mfs[i]) for i in range(n)], N)
        uses = np.zeros((g, R))
        for i in range(n):
            uses[gidx[i], np.arange(R)] = 1.0
        self.uses = np.ascontiguousarray(uses[1:])  # (M, R): rule j uses MF row c + 1
        rw = np.ones(R) if rule_weights is None else np.asarray(rule_weights, dtype=float)
        self.rule_weights = rw.reshape(R, 1)
        self.weighted = bool(np.any(rw != 1.0))
        # data and buffers (allocated once: fresh large arrays cost page faults each epoch)
        self.Xb = [np.ascontiguousarray(X[:, b.column_input].T) for b in blocks]
        self.xm = X.mean(axis=0) if N else np.zeros(n)
        self.Za = np.vstack([(X - self.xm).T, np.ones((1, N))])  # (n + 1, N)
        self._coef = {b.start: np.zeros((b.stop - b.start, n + 1)) for b in blocks}
        self._rows = {b.start: np.arange(b.stop - b.start) for b in blocks}
        self._inp = {b.start: b.column_input for b in blocks}
        self._mu = np.empty((g, N))
        self._mu[0] = 1.0
        self._w = np.empty((R, N))
        self._wbar = np.empty((R, N))
        self._s = np.empty(N)
        self._inv_s = np.empty(N)
        self._alive = np.zeros(N, dtype=bool)  # ``dead`` when every row fires
        self._alive.flags.writeable = False
        k = self.n_grad
        self._tmp = [tuple(np.empty((b.stop - b.start, N)) for _ in range(3)) for b in blocks]
        self._v = [np.empty((b.stop - b.start, k)) for b in blocks]
        self._Q = {b.start: np.empty((b.stop - b.start, k)) for b in blocks}
        nk = {"gbellmf": 3, "gaussmf": 2, "trimf": 0}
        self._K = [np.ones((b.stop - b.start, nk[b.kind], k)) for b in blocks]
        self._H = np.empty((R, k))
        self._D = np.empty((g - 1, k))
        self._parts: list[FloatArray] = []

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
    def _arguments(self, b: Block, p: FloatArray, out: FloatArray) -> FloatArray:
        """``(x - c) / w`` of every row of block ``b`` (``w = a`` or ``sigma``), one product.

        ``out = Coef @ Za`` with ``Za = [x - xm; 1]`` and, per row, ``1/w`` at its input and
        ``-(c - xm) / w`` at the ones row: ``(x - xm - (c - xm)) / w`` (centred, so the
        rounding error is a few ulps of the data range over ``w``).
        """
        coef, rows, inp = self._coef[b.start], self._rows[b.start], self._inp[b.start]
        inv_w = 1.0 / p[:, 0]
        coef[rows, inp] = inv_w
        coef[:, -1] = (self.xm[inp] - p[:, -1]) * inv_w
        return np.matmul(coef, self.Za, out=out)

    def forward(self, packed: Sequence[FloatArray], grad: bool = True) -> Pass:
        """Memberships, firing strengths and normalisation of every row.

        ``grad``: also keep what :meth:`premise_gradient` needs (first ``n_grad`` rows).
        """
        # ln 0, 1/0 and exp overflow are handled explicitly (module docstring)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            return self._forward(packed, self.n_grad if grad else 0)

    def _forward(self, packed: Sequence[FloatArray], k: int) -> Pass:
        mu = self._mu
        parts: list[FloatArray] = []
        for b, x, p, (t, L, u), v, K in zip(self.blocks, self.Xb, packed, self._tmp,
                                           self._v, self._K):
            m = mu[b.start:b.stop]
            if b.kind == "gbellmf":
                self._arguments(b, p, t)  # t = (x - c)/a
                np.multiply(t, t, out=L)
                np.log(L, out=L)  # ln t^2 (-inf where t = 0)
                bb = p[:, 1:2]
                np.multiply(L, bb, out=u)
                np.exp(u, out=u)  # u = (t^2)^b
                if not bb.all():  # b = 0: (t^2)^0 = 1 (exp(0 ln 0) is NaN)
                    u[bb[:, 0] == 0.0] = 1.0
                np.add(u, 1.0, out=m)
                np.divide(1.0, m, out=m)
                if k:
                    np.multiply(u[:, :k], m[:, :k], out=v)  # v = u mu = u / (1 + u)
                    if math.isnan(float(v.max())):
                        v[np.isnan(v)] = 1.0  # u = inf: u / (1 + u) = 1
                    two_b_a = (2.0 * p[:, 1] / p[:, 0])[:, None]
                    # the rows of K: dln(mu)/d[a, b, c] = v * K
                    np.copyto(K[:, 0], two_b_a)
                    np.negative(L[:, :k], out=K[:, 1])
                    np.divide(two_b_a, t[:, :k], out=K[:, 2])
                    if not t[:, :k].all():  # t = 0: the reference's 0 terms
                        zero = t[:, :k] == 0.0
                        K[:, 1][zero] = 0.0
                        K[:, 2][zero] = 0.0
                    parts.append(v)
            elif b.kind == "gaussmf":
                self._arguments(b, p, t)  # d = (x - c)/sigma
                np.multiply(t, t, out=L)
                np.multiply(L, -0.5, out=m)
                np.exp(m, out=m)
                if k:
                    inv_s = (1.0 / p[:, 0])[:, None]  # dln(mu)/d[sigma, c] = K
                    np.multiply(L[:, :k], inv_s, out=K[:, 0])
                    np.multiply(t[:, :k], inv_s, out=K[:, 1])
                    parts.append(K)
            else:
                m[:] = evaluate_mf(b.kind, x.T, p).T
                if k:
                    parts.append(mf_deriv(b.kind, x[:, :k].T, p))
        self._parts = parts
        w = self.tree.evaluate(mu, self._w)
        if self.weighted:
            w *= self.rule_weights
        s = np.add.reduce(w, axis=0, out=self._s)
        dead, any_dead = self._alive, False
        if not s.all():
            dead = s == 0.0
            any_dead = bool(dead.any())
            s[dead] = 1.0
        inv_s = np.divide(1.0, s, out=self._inv_s)
        wbar = np.multiply(w, inv_s, out=self._wbar)
        return Pass(mu, w, s, wbar, dead, any_dead)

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
        H = np.subtract(f, yhat, out=self._H)
        H *= fp.wbar[:, :k]
        H *= dEdy  # dE/dw_j w_j, (R, k)
        D = np.matmul(self.uses, H, out=self._D)  # dE/dln(mu_c), (M, k)
        grads = []
        for b, part, K in zip(self.blocks, self._parts, self._K):
            Db = D[b.start - 1:b.stop - 1]
            if b.kind == "gbellmf":
                Q = np.multiply(Db, part, out=self._Q[b.start])  # D v
                grads.append(np.matmul(K, Q[:, :, None]).reshape(K.shape[:2]))
            elif b.kind == "gaussmf":
                grads.append(np.matmul(K, Db[:, :, None]).reshape(K.shape[:2]))
            else:
                mug = fp.mu[b.start:b.stop, :k]
                Dm = np.divide(Db, mug, out=np.zeros_like(Db), where=mug > 0.0)
                grads.append(np.einsum("cn,ncp->cp", Dm, part))
        return grads
