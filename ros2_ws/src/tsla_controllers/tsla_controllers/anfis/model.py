"""First-order (or zero-order) Sugeno fuzzy inference system as used by MATLAB ``anfis``.

Layers (paper Section 3.3, eq. 65-69), for an input row ``x`` of ``n`` values and ``R`` rules:

1. memberships ``mu_ik = MF_ik(x_i)`` (:mod:`.membership`);
2. firing strengths, product AND: ``w_j = weight_j * prod_i mu_{i, rule_ji}``;
3. normalisation: ``wbar_j = w_j / sum_j w_j``;
4. rule outputs ``f_j = p_j . x + r_j`` (first order) or ``f_j = r_j`` (zero order);
5. weighted average: ``y = sum_j wbar_j f_j``.

Rules hold 1-based MF indices per input like MATLAB (0 = "don't care": membership 1). If
every rule has zero firing strength for a sample, the output is the middle of the output
range, as MATLAB ``evalfis`` does.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from tsla_controllers.anfis.errors import AnfisError, TrainingDataError
from tsla_controllers.anfis.membership import (
    N_PARAMS,
    check_params,
    check_type,
    evaluate_mf,
    init_params,
)
from tsla_msgs_py.types import BoolArray, FloatArray, IntArray

_FAST_KIND = {"gbellmf": 0, "gaussmf": 1, "trimf": 2}
_FastModel = tuple[tuple[tuple[int, tuple[tuple[float, ...], ...]], ...],  # (MF kind, params)
                   tuple[tuple[int, ...], ...], tuple[float, ...],  # rules, weights
                   tuple[tuple[tuple[float, ...], float], ...], float]  # consequents, middle


@dataclass
class Forward:
    """Intermediate values of one forward pass over ``N`` samples (used by training).

    Attributes
    ----------
    mu : list of ndarray, each (N, m_i + 1)
        Memberships per input; column 0 is the "don't care" column of ones.
    w : ndarray (N, R)
        Firing strengths (rule weights included).
    s : ndarray (N,)
        ``sum_j w_j`` (1 where it is 0, see ``dead``).
    wbar : ndarray (N, R)
        Normalised firing strengths.
    f : ndarray (N, R)
        Rule outputs.
    y : ndarray (N,)
        Model output.
    dead : ndarray (N,) of bool
        Samples where no rule fires.
    """

    mu: list[FloatArray]
    w: FloatArray
    s: FloatArray
    wbar: FloatArray
    f: FloatArray
    y: FloatArray
    dead: BoolArray


@dataclass
class AnfisModel:
    """A Sugeno FIS with ``n`` inputs, one output, and ``R`` rules.

    Parameters
    ----------
    input_names : list of str, length n
    input_ranges : ndarray (n, 2)
        ``[min, max]`` per input (genfis1: the training data's range).
    mf_types : list of str, length n
        Membership-function type per input (``gbellmf``, ``gaussmf``, ``trimf``).
    mf_params : list of ndarray, each (m_i, P)
        Membership-function parameters per input, MATLAB order.
    rules : ndarray of int (R, n)
        1-based MF index per input and rule (0 = don't care).
    consequents : ndarray (R, n + 1)
        ``[p_1 ... p_n, r]`` per rule (MATLAB's ``linear`` output MF). For ``order == 0``
        the ``p`` columns are 0.
    order : int
        1 (first-order Sugeno, default) or 0 (constant consequents).
    rule_weights : ndarray (R,), optional
        Rule weights (default 1).
    output_name : str
    output_range : ndarray (2,)
        ``[min, max]`` of the training targets.
    name : str
        The FIS name (MATLAB ``Name``).
    mf_names : list of list of str, optional
        MF names per input (default ``in<i>mf<k>`` like MATLAB).
    """

    input_names: list[str]
    input_ranges: FloatArray
    mf_types: list[str]
    mf_params: list[FloatArray]
    rules: IntArray
    consequents: FloatArray
    order: int = 1
    rule_weights: FloatArray | None = None
    output_name: str = "output"
    output_range: FloatArray | None = None
    name: str = "anfis"
    mf_names: list[list[str]] | None = None
    _fast_cache: _FastModel | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = len(self.input_names)
        if n < 1:
            raise AnfisError("an ANFIS model needs at least one input")
        self.input_names = [str(s) for s in self.input_names]
        self.input_ranges = np.asarray(self.input_ranges, dtype=float).reshape(n, 2)
        if len(self.mf_types) != n or len(self.mf_params) != n:
            raise AnfisError(f"model has {n} inputs but {len(self.mf_types)} MF types and "
                             f"{len(self.mf_params)} MF parameter sets")
        self.mf_types = [check_type(t) for t in self.mf_types]
        params = []
        for i, (t, p) in enumerate(zip(self.mf_types, self.mf_params)):
            arr = np.array(p, dtype=float)
            if arr.ndim != 2 or arr.shape[1] != N_PARAMS[t] or arr.shape[0] < 1:
                raise AnfisError(f"input {i + 1} ({self.input_names[i]}): {t} parameters "
                                 f"must have shape (m, {N_PARAMS[t]}), got {arr.shape}")
            if not _rows_valid(t, arr):  # the row at fault, named
                for k, row in enumerate(arr):
                    check_params(t, row, f"input {i + 1} MF {k + 1}")
            params.append(arr)
        self.mf_params = params
        self.rules = np.array(self.rules, dtype=np.int64)
        if self.rules.ndim != 2 or self.rules.shape[1] != n or self.rules.shape[0] < 1:
            raise AnfisError(f"rules must have shape (R, {n}), got {self.rules.shape}")
        for i in range(n):
            col = self.rules[:, i]
            if col.min() < 0 or col.max() > self.n_mfs[i]:
                raise AnfisError(f"rules reference MF indices {sorted(set(col.tolist()))} of "
                                 f"input {i + 1}, which has {self.n_mfs[i]} MFs (0 = don't care)")
        r = self.rules.shape[0]
        self.consequents = np.array(self.consequents, dtype=float)
        if self.consequents.shape != (r, n + 1):
            raise AnfisError(f"consequents must have shape ({r}, {n + 1}) = (rules, inputs + 1), "
                             f"got {self.consequents.shape}")
        if self.order not in (0, 1):
            raise AnfisError(f"order={self.order!r} is invalid: use 1 (linear) or 0 (constant)")
        if self.order == 0 and np.any(self.consequents[:, :n] != 0.0):
            raise AnfisError("order=0 model has non-zero linear consequent coefficients")
        self.rule_weights = (np.ones(r) if self.rule_weights is None
                             else np.array(self.rule_weights, dtype=float).reshape(r))
        if self.output_range is None:
            self.output_range = np.array([0.0, 1.0])
        self.output_range = np.asarray(self.output_range, dtype=float).reshape(2)
        if self.mf_names is None:
            self.mf_names = [[f"in{i + 1}mf{k + 1}" for k in range(m)]
                             for i, m in enumerate(self.n_mfs)]
        for arr_ in (self.input_ranges, self.consequents, self.rule_weights, self.output_range):
            if not np.all(np.isfinite(arr_)):
                raise AnfisError("model ranges, consequents and rule weights must be finite")

    @property
    def _fast(self) -> _FastModel:
        """The model as Python tuples for the scalar path, built on first use (a training
        builds three models and evaluates none of them; this costs about 0.1 ms each)."""
        if self._fast_cache is None:
            self._fast_cache = self._build_fast()
        return self._fast_cache

    # ----------------------------------------------------------------------------- shape
    @property
    def n_inputs(self) -> int:
        """Number of inputs ``n``."""
        return len(self.input_names)

    @property
    def n_mfs(self) -> list[int]:
        """Number of MFs per input."""
        return [int(p.shape[0]) for p in self.mf_params]

    @property
    def n_rules(self) -> int:
        """Number of rules ``R``."""
        return int(self.rules.shape[0])

    def copy(self) -> AnfisModel:  # a deep copy
        return AnfisModel(list(self.input_names), self.input_ranges.copy(), list(self.mf_types),
                          [p.copy() for p in self.mf_params], self.rules.copy(),
                          self.consequents.copy(), self.order,
                          None if self.rule_weights is None else self.rule_weights.copy(),
                          self.output_name,
                          None if self.output_range is None else self.output_range.copy(),
                          self.name, [list(m) for m in (self.mf_names or [])] or None)

    # ----------------------------------------------------------------------------- evaluation
    def _check_X(self, X: FloatArray | Sequence[Sequence[float]]) -> FloatArray:
        arr = np.asarray(X, dtype=float)
        if arr.ndim == 1 and self.n_inputs == 1:
            arr = arr.reshape(-1, 1)
        if arr.ndim != 2 or arr.shape[1] != self.n_inputs:
            raise TrainingDataError(f"inputs must have shape (N, {self.n_inputs}) "
                                    f"({', '.join(self.input_names)}), got {arr.shape}")
        return arr

    def forward(self, X: FloatArray, mf_params: Sequence[FloatArray] | None = None,
                consequents: FloatArray | None = None) -> Forward:
        """Forward pass over samples ``X (N, n)``, optionally with other parameters.

        ``mf_params`` and ``consequents`` default to the model's own (training and
        finite-difference checks pass trial values).
        """
        X = self._check_X(X)
        return forward(X, self.mf_types, self.mf_params if mf_params is None else mf_params,
                       self.rules, self.rule_weights,
                       self.consequents if consequents is None else consequents,
                       self._fast[4])

    def evaluate(self, X: FloatArray | Sequence[Sequence[float]]) -> FloatArray:
        """Model output for samples ``X (N, n_inputs) -> (N,)`` (eq. 69)."""
        return self.forward(self._check_X(X)).y

    def evaluate_one(self, x: Sequence[float] | FloatArray) -> float:
        """Model output for one sample of ``n_inputs`` floats (pure-Python fast path):
        ``evaluate([x])[0]`` to rounding (powers past the float range included), a few tens
        of microseconds for the paper's 16-rule model. NaN inputs give NaN."""
        mfs, rules, weights, cons, mid = self._fast
        if len(x) != len(mfs):
            raise TrainingDataError(f"evaluate_one needs {len(mfs)} inputs "
                                    f"({', '.join(self.input_names)}), got {len(x)}")
        xs = [float(v) for v in x]
        mu: list[list[float]] = []
        for xi, (kind, prm) in zip(xs, mfs):
            row = [1.0]
            if kind == 0:
                for a, b, c in prm:
                    t = (xi - c) / a
                    try:
                        row.append(1.0 / (1.0 + (t * t) ** b))
                    except (OverflowError, ZeroDivisionError):  # numpy: inf, membership 0
                        row.append(0.0)
            elif kind == 1:
                for s, c in prm:
                    d = xi - c
                    q = 2.0 * s * s  # 0 once sigma^2 underflows: numpy's exp(-d^2/0)
                    row.append(math.exp(-d * d / q) if q > 0.0 else 0.0 if d else math.nan)
            else:
                for a, b, c in prm:
                    if xi == b:
                        v = 1.0
                    elif a < xi < b:
                        v = (xi - a) / (b - a)
                    elif b < xi < c:
                        v = (c - xi) / (c - b)
                    else:
                        v = 0.0
                    row.append(v)
            mu.append(row)
        num = 0.0
        den = 0.0
        for idx, wgt, (coef, r) in zip(rules, weights, cons):
            w = wgt
            for i, k in enumerate(idx):
                w *= mu[i][k]
            if w != 0.0:
                f = r
                for c_, xi in zip(coef, xs):
                    f += c_ * xi
                num += w * f
                den += w
        if den == 0.0:
            return mid if all(math.isfinite(v) for v in xs) else math.nan
        return num / den

    def _build_fast(self) -> _FastModel:
        mfs = tuple((_FAST_KIND[t], tuple(tuple(float(v) for v in row) for row in p))
                    for t, p in zip(self.mf_types, self.mf_params))
        rules = tuple(tuple(int(v) for v in row) for row in self.rules)
        assert self.rule_weights is not None and self.output_range is not None
        weights = tuple(float(v) for v in self.rule_weights)
        n = self.n_inputs
        cons = tuple((tuple(float(v) for v in row[:n]), float(row[n]))
                     for row in self.consequents)
        return mfs, rules, weights, cons, float(np.mean(self.output_range))


def _rows_valid(mf: str, arr: FloatArray) -> bool:
    """Every row of ``arr (m, P)`` passes :func:`.membership.check_params` (one test for
    all of them: a model is built three times in every training)."""
    if not np.isfinite(arr).all():
        return False
    if mf in ("gbellmf", "gaussmf"):
        return bool((arr[:, 0] != 0.0).all())
    if mf == "trimf":
        return bool(((arr[:, 0] <= arr[:, 1]) & (arr[:, 1] <= arr[:, 2])).all())
    return False


def forward(X: FloatArray, mf_types: Sequence[str], mf_params: Sequence[FloatArray],
            rules: IntArray, rule_weights: FloatArray | None, consequents: FloatArray,
            dead_output: float = 0.0) -> Forward:
    """Vectorised forward pass (see the module docstring for the equations).

    Parameters
    ----------
    X : ndarray (N, n)
    mf_types, mf_params : per input, as in :class:`AnfisModel`
    rules : ndarray of int (R, n), 1-based (0 = don't care)
    rule_weights : ndarray (R,) or None
    consequents : ndarray (R, n + 1)
    dead_output : float
        Output where no rule fires.
    """
    N, n = X.shape
    ones = np.ones((N, 1))
    mu = [np.hstack([ones, evaluate_mf(t, X[:, i], p)])
          for i, (t, p) in enumerate(zip(mf_types, mf_params))]
    w = mu[0][:, rules[:, 0]]
    for i in range(1, n):
        w = w * mu[i][:, rules[:, i]]
    if rule_weights is not None:
        w = w * rule_weights
    s = w.sum(axis=1)
    dead = s == 0.0
    s_safe = np.where(dead, 1.0, s)
    wbar = w / s_safe[:, None]
    f = X @ consequents[:, :n].T + consequents[:, n]
    y = np.einsum("nr,nr->n", wbar, f)
    if np.any(dead):
        y = np.where(dead, dead_output, y)
    return Forward(mu, w, s_safe, wbar, f, y, dead)


def grid_rules(n_mfs: Sequence[int]) -> IntArray:
    """All MF combinations, 1-based, MATLAB ``genfis1`` order (the last input varies fastest).

    Returns
    -------
    ndarray of int, shape (prod(n_mfs), len(n_mfs))
    """
    combos = itertools.product(*[range(1, m + 1) for m in n_mfs])
    return np.array(list(combos), dtype=np.int64).reshape(-1, len(n_mfs))


def genfis_grid(X: FloatArray | Sequence[Sequence[float]], n_mfs: int | Sequence[int] = 2,
                mf: str | Sequence[str] = "gbellmf", y: FloatArray | None = None, *,
                order: int = 1, input_names: Sequence[str] | None = None,
                output_name: str = "output", name: str = "anfis") -> AnfisModel:
    """Initial FIS by grid partition, like MATLAB ``genfis1(data, n_mfs, mf, 'linear')``.

    Per input ``i`` on its data range ``[lo_i, hi_i]``: ``n_mfs`` MFs with centres
    ``linspace(lo_i, hi_i, n_mfs)`` and widths from :func:`.membership.init_params`
    (gbellmf ``a = (hi - lo)/(2 (n - 1))``, ``b = 2``); rules = all combinations (last input
    fastest); consequents 0.

    Parameters
    ----------
    X : ndarray (N, n)
        Input samples (only their per-column min and max are used).
    n_mfs : int or sequence of int
        MFs per input.
    mf : str or sequence of str
        MF type (per input).
    y : ndarray (N,), optional
        Targets; their range becomes the output range (default ``[0, 1]``).
    order : int
        1 (linear consequents, MATLAB default) or 0 (constant).
    """
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[0] < 1:
        raise TrainingDataError(f"X must have shape (N, n_inputs) with N >= 1, got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise TrainingDataError("X contains NaN or infinite values; remove those samples")
    n = X.shape[1]
    ns = [int(n_mfs)] * n if isinstance(n_mfs, (int, np.integer)) else [int(v) for v in n_mfs]
    types = [mf] * n if isinstance(mf, str) else list(mf)
    if len(ns) != n or len(types) != n:
        raise AnfisError(f"n_mfs and mf must be one value or one per input ({n})")
    names = list(input_names) if input_names is not None else [f"input{i + 1}" for i in range(n)]
    if len(names) != n:
        raise AnfisError(f"input_names has {len(names)} names for {n} inputs")
    lo, hi = X.min(axis=0), X.max(axis=0)
    for i in range(n):
        if not hi[i] > lo[i]:
            raise TrainingDataError(f"input {i + 1} ({names[i]}) is constant ({lo[i]!r}) in "
                                    "the data: a grid partition needs a range; drop the "
                                    "input or add varied data")
    params = [init_params(check_type(t), float(lo[i]), float(hi[i]), ns[i])
              for i, t in enumerate(types)]
    rules = grid_rules(ns)
    out_range = (np.array([0.0, 1.0]) if y is None
                 else np.array([float(np.min(y)), float(np.max(y))]))
    return AnfisModel(names, np.column_stack([lo, hi]), types, params, rules,
                      np.zeros((rules.shape[0], n + 1)), order=order, output_name=output_name,
                      output_range=out_range, name=name)
