r"""A faster scalar evaluation of a grid-partition ANFIS (the models ``genfis_grid`` builds).

For rules that are every MF combination in ``genfis1`` order (the last input varies
fastest) with unit weights, the firing strengths are the tensor product of the inputs'
membership rows, built input by input (:math:`\sum_i \prod_{k \le i} m_k` products instead
of :math:`R \cdot n`), and each rule output is one dot product (unrolled for 5 inputs).
The result equals :meth:`tsla_controllers.anfis.model.AnfisModel.evaluate_one` to rounding
(the products are taken in another order). It serves the models with an input map
(:class:`tsla_controllers.anfis_controller.AnfisController`); models of the 4 state inputs
keep :meth:`evaluate_one`, so their results stay bit-identical.

:func:`compiled_evaluator` is the same evaluation in C (``_ceval.c``, built into the
library of :mod:`.compiled` by ``make setup``), called through ctypes: about 5x faster for
the 32-rule student; :func:`grid_evaluator` uses it when the library is there.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable, Sequence
from functools import lru_cache

import numpy as np

from tsla_controllers.anfis.model import AnfisModel, grid_rules

Scalar = Callable[[Sequence[float]], float]
"""Inputs of the model -> its output."""


def _bell(xi: float, a: float, b: float, c: float) -> float:
    """One gbellmf membership where a power leaves the float range (numpy's inf: 0)."""
    try:
        power: float = (((xi - c) / a) ** 2) ** b  # real: the base is never negative
        return 1.0 / (1.0 + power)
    except (OverflowError, ZeroDivisionError):
        return 0.0


def _is_grid(model: AnfisModel) -> bool:
    """A gbellmf grid partition with unit rule weights (module docstring)."""
    weights = model.rule_weights
    return (all(t == "gbellmf" for t in model.mf_types)
            and np.array_equal(model.rules, grid_rules(model.n_mfs))
            and (weights is None or bool(np.all(weights == 1.0))))


class _Grid(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("rules", ctypes.c_int), ("nmf", ctypes.c_void_p),
                ("mf", ctypes.c_void_p), ("cons", ctypes.c_void_p), ("mid", ctypes.c_double),
                ("w", ctypes.c_void_p)]
    """grid_t of _ceval.c."""


@lru_cache(maxsize=1)
def _eval_function() -> Callable[..., float] | None:
    from tsla_controllers.anfis.compiled import LIBRARY

    try:
        fn = ctypes.CDLL(str(LIBRARY)).tsla_anfis_eval_grid
    except (OSError, AttributeError):  # not built, or built before the evaluation was in it
        return None
    fn.restype, fn.argtypes = ctypes.c_double, [ctypes.POINTER(_Grid), ctypes.c_void_p]
    return fn


def compiled_evaluator(model: AnfisModel) -> Scalar | None:
    """:func:`grid_evaluator`'s evaluation in C (module docstring), or None when the library
    is not built or the model is not a grid partition of at most 16 MFs per input."""
    fn = _eval_function()
    if fn is None or not _is_grid(model) or max(model.n_mfs) > 16:
        return None
    n, rules = model.n_inputs, int(model.n_rules)
    arrays = (np.ascontiguousarray(model.n_mfs, dtype=np.intc),
              np.ascontiguousarray(np.concatenate([np.asarray(p, dtype=float).ravel()
                                                   for p in model.mf_params])),
              np.ascontiguousarray(model.consequents, dtype=float), np.zeros(rules))
    mid = float(np.mean(model.output_range)) if model.output_range is not None else 0.5
    grid = _Grid(n, rules, *(a.ctypes.data for a in arrays[:3]), mid, arrays[3].ctypes.data)
    ref, xs = ctypes.byref(grid), (ctypes.c_double * n)()

    def evaluate(x: Sequence[float], _memory: object = (arrays, grid)) -> float:
        # _memory: what the C side reads, alive as long as this function
        if len(x) != n:
            raise ValueError(f"the model needs {n} inputs, got {len(x)}")
        xs[:] = list(x)
        return float(fn(ref, xs))
    return evaluate


def grid_evaluator(model: AnfisModel, compiled: bool = True) -> Scalar | None:
    """The fast scalar evaluation of ``model`` (module docstring; ``compiled``: in C where
    the library is built), or None when the model is not a gbellmf grid partition with unit
    rule weights (then use ``evaluate_one``)."""
    if not _is_grid(model):
        return None
    fast = compiled_evaluator(model) if compiled else None
    if fast is not None:
        return fast
    mfs = tuple(tuple((float(a), float(b), float(c)) for a, b, c in p) for p in model.mf_params)
    cons = tuple(tuple(float(v) for v in row) for row in model.consequents)
    mid = float(np.mean(model.output_range)) if model.output_range is not None else 0.5
    n = model.n_inputs

    def firing(xs: Sequence[float]) -> list[float]:
        w = [1.0]
        for xi, prm in zip(xs, mfs):
            try:
                row = [1.0 / (1.0 + (((xi - c) / a) ** 2) ** b) for a, b, c in prm]
            except (OverflowError, ZeroDivisionError):  # a power past the float range
                row = [_bell(xi, a, b, c) for a, b, c in prm]
            w = [wi * m for wi in w for m in row]
        return w

    def evaluate(x: Sequence[float]) -> float:
        xs = [float(v) for v in x]
        if len(xs) != n:
            raise ValueError(f"the model needs {n} inputs, got {len(xs)}")
        w = firing(xs)
        den = sum(w)
        if den == 0.0:
            return mid if all(math.isfinite(v) for v in xs) else math.nan
        num = 0.0
        for wj, coef in zip(w, cons):
            f = coef[n]
            for c_, xi in zip(coef, xs):
                f += c_ * xi
            num += wj * f
        return num / den

    def evaluate5(x: Sequence[float]) -> float:  # the rule outputs unrolled: 5 inputs
        if len(x) != 5:
            raise ValueError(f"the model needs 5 inputs, got {len(x)}")
        x0, x1, x2, x3, x4 = (float(v) for v in x)
        w = firing((x0, x1, x2, x3, x4))
        den = sum(w)
        if den == 0.0:
            return mid if all(math.isfinite(v) for v in (x0, x1, x2, x3, x4)) else math.nan
        num = 0.0
        for wj, c in zip(w, cons):
            num += wj * (c[0] * x0 + c[1] * x1 + c[2] * x2 + c[3] * x3 + c[4] * x4 + c[5])
        return num / den
    return evaluate5 if n == 5 else evaluate
