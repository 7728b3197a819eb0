"""What a model file must hold beyond its syntax: values a controller can run on.

The readers of both formats call these after parsing, so a file that loads is one that
evaluates to finite numbers somewhere in its input ranges:

- rule weights in MATLAB's range ``[0, 1]`` (:data:`WEIGHT_RANGE`), not all of them 0;
- ``gaussmf`` widths whose square does not underflow (``2 sigma^2 > 0``: else the
  membership is ``0/0`` at its centre);
- a probe over the input ranges (:func:`probe_problem`): the output is finite at every
  probe point, and some rule fires at one of them (else the model outputs the constant
  middle of its output range everywhere, as ``evalfis`` does where no rule fires).

A model that is valid but slow gets one warning line (:func:`cost_warning`): its measured
time per evaluation against the period of the default 200 Hz loop.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from tsla_controllers.anfis.model import AnfisModel

WEIGHT_RANGE = (0.0, 1.0)
"""Rule weights a model file may hold (MATLAB's ``[0, 1]``)."""
LOOP_RATE_HZ = 200.0
"""The default control rate (``rate_hz`` of the plant) the cost warning compares with."""
COST_FRACTION = 0.2
"""Warn when one evaluation takes more than this fraction of the loop period."""
COST_MIN_RULES = 256
"""Models with fewer rules are not timed (the paper's 16 rules take tens of microseconds)."""
PROBE_BUDGET = 1 << 20
"""Probe points x rules evaluated by :func:`probe_problem` (16 to 1024 points)."""

log = logging.getLogger(__name__)


def weight_problem(weight: float) -> str | None:
    """Why ``weight`` cannot be a rule weight of a file, or None."""
    lo, hi = WEIGHT_RANGE
    if not lo <= weight <= hi:
        return (f"rule weight {weight!r} is outside [{lo:g}, {hi:g}] (MATLAB's range for "
                "rule weights); use a weight in that range")
    return None


def mf_problem(mf_type: str, params: list[float]) -> str | None:
    """Why one membership function cannot be evaluated, or None."""
    if mf_type == "gaussmf" and not 2.0 * params[0] * params[0] > 0.0:
        return (f"gaussmf sigma {params[0]!r} is so small that sigma^2 underflows to 0 "
                "(the membership is 0/0 at its centre); use |sigma| >= 1e-150")
    return None


def all_zero_problem(weights: list[float]) -> str | None:
    """Why a rule base whose weights are ``weights`` is useless, or None."""
    if weights and not any(w > 0.0 for w in weights):
        return ("every rule weight is 0: no rule can fire, so the model outputs the constant "
                "middle of its output range everywhere; give the rules weights in (0, 1]")
    return None


def probe_points(model: AnfisModel) -> np.ndarray:
    """Points spread over the input ranges (seeded): the box's centre, then uniform samples;
    ``PROBE_BUDGET / R`` of them, 16 to 1024."""
    n_points = int(np.clip(PROBE_BUDGET // max(model.n_rules, 1), 16, 1024))
    lo, hi = model.input_ranges[:, 0], model.input_ranges[:, 1]
    rng = np.random.default_rng(0)
    X = lo + (hi - lo) * rng.random((n_points, model.n_inputs))
    X[0] = 0.5 * (lo + hi)
    return X


def probe_problem(model: AnfisModel) -> str | None:
    """Why ``model`` is useless or dangerous over its input ranges, or None: a non-finite
    output at a probe point, or no rule firing at any of them."""
    X = probe_points(model)
    with np.errstate(all="ignore"):
        fw = model.forward(X)
    bad = np.flatnonzero(~np.isfinite(fw.y))
    if bad.size:
        k = int(bad[0])
        at = ", ".join(f"{name}={v:.6g}" for name, v in zip(model.input_names, X[k]))
        return (f"the model's output is {float(fw.y[k])} at {at} (checked at {len(X)} points "
                "of the input ranges); the MF widths, rule weights or consequents are out of "
                "the float range")
    if bool(np.all(fw.dead)):
        assert model.output_range is not None
        i, k, width = _narrowest(model)
        return (f"no rule fires at any of {len(X)} points spread over the input ranges, so "
                f"the output is the constant {float(np.mean(model.output_range)):g} (the middle "
                f"of the output range) everywhere; the narrowest MF is input {i + 1} "
                f"({model.input_names[i]}) MF {k + 1}, width {width:g}: widen the MFs to "
                "cover the input ranges")
    return None


def _narrowest(model: AnfisModel) -> tuple[int, int, float]:
    best = (0, 0, float("inf"))
    for i, (t, p) in enumerate(zip(model.mf_types, model.mf_params)):
        widths = np.abs(p[:, 0]) if t in ("gbellmf", "gaussmf") else p[:, 2] - p[:, 0]
        k = int(np.argmin(widths))
        if widths[k] < best[2]:
            best = (i, k, float(widths[k]))
    return best


def evaluation_seconds(model: AnfisModel, repeats: int = 3) -> float:
    """Measured wall time of one :meth:`AnfisModel.evaluate_one` here (the best of
    ``repeats``, at probe points) [s]."""
    X = probe_points(model)
    model.evaluate_one(X[0])  # builds the scalar path's tables, not timed
    best = float("inf")
    for x in X[:repeats]:
        t0 = time.perf_counter()
        model.evaluate_one(x)
        best = min(best, time.perf_counter() - t0)
    return best


def cost_warning(model: AnfisModel, source: str, rate_hz: float = LOOP_RATE_HZ) -> str | None:
    """One line naming ``source`` and the cost of one evaluation against the loop period,
    for a model of at least :data:`COST_MIN_RULES` rules that takes more than
    :data:`COST_FRACTION` of the period; None otherwise."""
    if model.n_rules < COST_MIN_RULES:
        return None
    seconds = evaluation_seconds(model)
    period = 1.0 / rate_hz
    if seconds <= COST_FRACTION * period:
        return None
    return (f"warning: {source}: {model.n_rules} rules take about {seconds * 1e3:.3g} ms per "
            f"evaluation here, {seconds / period:.2g} times the {period * 1e3:g} ms period of "
            f"a {rate_hz:g} Hz loop: a realtime anfis controller misses samples (the mux "
            "falls back); use fewer MFs per input")


def warn_cost(model: AnfisModel, source: str) -> None:
    """Log :func:`cost_warning`'s line, if any (stderr when logging is not set up)."""
    line = cost_warning(model, source)
    if line is not None:
        log.warning(line)
