r"""Can the training data determine the ANFIS? (Excitation of the least-squares problem.)

The hybrid rule solves the consequents by least squares on the design matrix
:math:`A` (:func:`tsla_controllers.anfis.training.consequent_regressor`; rows
:math:`\bar w_j(x) [x, 1]`, ``P = R (n + 1)`` columns for a first-order model). The data
determine the consequents only if :math:`A` has full column rank. The rank is the
numerical one of ``numpy.linalg.matrix_rank`` (singular values above
:math:`\sigma_{max} \max(N, P)\,\epsilon`); the condition number is
:math:`\sigma_{max}/\sigma_{min}` on the initial grid partition (genfis1 on the training
inputs), i.e. the first epoch's problem.

An undisturbed upright run is the typical failure: its inputs sit at the 1e-14 level of
round-off, the columns :math:`\bar w_j x_i` vanish next to the constant ones, and the rank
drops to ``R``: the model would fit the noise (a tiny "error obtained") and say nothing
about the law. :func:`check_excitation` refuses it unless forced.

Per input the record also gives the training range against the MF range of the grid
(genfis1 puts the outer MF centres at the training range, so they agree unless a model
is given) and, with checking data, the share of checking samples outside the MF range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tsla_controllers.anfis.model import genfis_grid
from tsla_controllers.anfis.training import consequent_regressor
from tsla_msgs_py.formats import JsonObject
from tsla_msgs_py.types import FloatArray
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.errors import ExcitationError


@dataclass(frozen=True)
class InputRange:
    """One input: its training range, its MF range and checking samples beyond it."""

    name: str
    train_min: float
    train_max: float
    mf_min: float
    mf_max: float
    check_outside_fraction: float | None = None

    @property
    def span(self) -> float:
        return self.train_max - self.train_min

    def to_dict(self) -> JsonObject:
        return {"name": self.name, "train_min": self.train_min, "train_max": self.train_max,
                "mf_min": self.mf_min, "mf_max": self.mf_max,
                "check_outside_fraction": self.check_outside_fraction}

    @classmethod
    def read(cls, f: Fields) -> InputRange:
        out = cls(name=f.str_("name"), train_min=f.float_("train_min"),
                  train_max=f.float_("train_max"), mf_min=f.float_("mf_min"),
                  mf_max=f.float_("mf_max"),
                  check_outside_fraction=f.opt_float("check_outside_fraction"))
        f.done()
        return out


@dataclass(frozen=True)
class Excitation:
    """How well the training data determine the consequents (module docstring).

    Attributes
    ----------
    inputs : tuple of InputRange
    target_min, target_max : float
        Range of the training targets.
    parameters : int
        Consequent parameters ``P`` (columns of the least-squares problem).
    samples : int
        Training samples ``N`` (rows).
    rank : int
        Numerical rank of the design matrix.
    condition : float
        ``sigma_max / sigma_min`` (``inf`` if singular).
    """

    inputs: tuple[InputRange, ...]
    target_min: float
    target_max: float
    parameters: int
    samples: int
    rank: int
    condition: float

    @property
    def identifiable(self) -> bool:
        """True if the data determine every consequent parameter (full column rank)."""
        return self.rank >= self.parameters

    def describe(self) -> str:
        """One line for an error or a note."""
        spans = ", ".join(f"{i.name} {i.span:.2g}" for i in self.inputs)
        return (f"the least-squares problem for the {self.parameters} consequent parameters "
                f"has rank {self.rank} (condition {self.condition:.2g}); input spans: "
                f"{spans}; target range [{self.target_min:.3g}, {self.target_max:.3g}]")

    def to_dict(self) -> JsonObject:
        return {"inputs": [i.to_dict() for i in self.inputs], "target_min": self.target_min,
                "target_max": self.target_max, "parameters": self.parameters,
                "samples": self.samples, "rank": self.rank, "condition": self.condition,
                "identifiable": self.identifiable}

    @classmethod
    def read(cls, f: Fields) -> Excitation:
        f.bool_("identifiable")  # derived
        out = cls(inputs=tuple(InputRange.read(i) for i in f.objs("inputs")),
                  target_min=f.float_("target_min"), target_max=f.float_("target_max"),
                  parameters=f.int_("parameters"), samples=f.int_("samples"),
                  rank=f.int_("rank"), condition=f.float_("condition"))
        f.done()
        return out


def measure_excitation(X: FloatArray, y: FloatArray, *, n_mfs: int, mf: str,
                       input_names: tuple[str, ...], order: int = 1,
                       X_check: FloatArray | None = None) -> Excitation:
    """The :class:`Excitation` of training inputs ``X (N, n)`` and targets ``y (N,)``.

    The initial grid partition (:func:`tsla_controllers.anfis.model.genfis_grid` with
    ``n_mfs`` MFs of type ``mf`` per input) gives the normalised firing strengths; the
    design matrix, its singular values and rank follow (module docstring).
    """
    spans = np.ptp(X, axis=0) if len(X) else np.ones(X.shape[1])
    flat = [name for name, span in zip(input_names, spans, strict=True) if span == 0]
    if flat:  # no grid partition exists, --force or not
        values = ", ".join(f"{name} {span:.2g}" for name, span in zip(input_names, spans,
                                                                       strict=True))
        lo, hi = float(np.min(y)), float(np.max(y))
        raise ExcitationError(
            f"the training data cannot determine the ANFIS: "
            f"{'input' if len(flat) == 1 else 'inputs'} {', '.join(flat)} "
            f"{'is' if len(flat) == 1 else 'are'} constant over all {len(X)} training "
            f"samples (input spans: {values}; target range [{lo:.3g}, {hi:.3g}]), so it has "
            "no range to partition; a run without disturbances does not excite the loop: "
            "record runs with knocks or noise (the scenario's stage1)")
    model = genfis_grid(X, n_mfs, mf, y, order=order, input_names=list(input_names))
    wbar = model.forward(X).wbar
    A = consequent_regressor(X, wbar, order)
    sv = np.linalg.svd(A, compute_uv=False)
    rank = int(np.linalg.matrix_rank(A))
    cond = float(sv[0] / sv[-1]) if sv.size and sv[-1] > 0 else math.inf
    inputs = []
    for i, name in enumerate(input_names):
        lo, hi = (float(v) for v in model.input_ranges[i])
        outside = None
        if X_check is not None and len(X_check):
            col = X_check[:, i]
            outside = float(np.mean((col < lo) | (col > hi)))
        inputs.append(InputRange(name, float(np.min(X[:, i])), float(np.max(X[:, i])),
                                 lo, hi, outside))
    return Excitation(tuple(inputs), float(np.min(y)), float(np.max(y)), int(A.shape[1]),
                      int(A.shape[0]), rank, cond)


def check_excitation(exc: Excitation, force: bool) -> str | None:
    """Refuse data that cannot determine the consequents; with ``force``, return a note.

    Raises
    ------
    ExcitationError
        ``not exc.identifiable`` and not ``force`` (one line saying what to do).
    """
    if exc.identifiable:
        return None
    if not force:
        raise ExcitationError(
            f"the training data cannot determine the ANFIS: {exc.describe()}; a run without "
            "disturbances does not excite the loop: record runs with knocks or noise (the "
            "scenario's stage1), or pass --force to train anyway")
    return f"trained with --force although {exc.describe()}"
