r"""A faster scalar evaluation of a grid-partition ANFIS (the models ``genfis_grid`` builds).

For rules that are every MF combination in ``genfis1`` order (the last input varies
fastest) with unit weights, the firing strengths are the tensor product of the inputs'
membership rows, built input by input (:math:`\sum_i \prod_{k \le i} m_k` products instead
of :math:`R \cdot n`), and each rule output is one dot product (unrolled for 5 inputs).
The result equals :meth:`tsla_controllers.anfis.model.AnfisModel.evaluate_one` to rounding
(the products are taken in another order). It serves the models with an input map
(:class:`tsla_controllers.anfis_controller.AnfisController`); models of the 4 state inputs
keep :meth:`evaluate_one`, so their results stay bit-identical.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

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


def grid_evaluator(model: AnfisModel) -> Scalar | None:
    """The fast scalar evaluation of ``model`` (module docstring), or None when the model is
    not a gbellmf grid partition with unit rule weights (then use ``evaluate_one``)."""
    if any(t != "gbellmf" for t in model.mf_types):
        return None
    if not np.array_equal(model.rules, grid_rules(model.n_mfs)):
        return None
    weights = model.rule_weights
    if weights is not None and not np.all(weights == 1.0):
        return None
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
