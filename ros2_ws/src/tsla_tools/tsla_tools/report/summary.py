"""From measured runs to the report's numbers: the runs of a results tree
(:func:`discover_runs`, :class:`RunEntry`), their means per test family
(:class:`Summary`) and the comparisons (TS-LA vs LQR, the paper's claims recomputed,
:class:`Comparisons`). Everything here is a pure function of the runs.

Tests are named ``<family>_<level>`` (``impulse_10``, ``impulse_20``, ...) or ``<family>``
(``noise``); the summary groups runs by family and keeps the per-level values.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tsla_controllers import registry
from tsla_msgs_py.formats import JsonObject, JsonValue
from tsla_tools.analysis.records import RunMetrics
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.errors import ReportError
from tsla_tools.report.paper import CLAIMS, DERIVED_DEFINITIONS, PAPER

SEVERITY = {"stable": 0, "diverged": 1, "tripped": 2}
LQR_TOLERANCE_PERCENT = 2.0
EXCLUDED_FROM_MEAN = ("samples", "x_drift", "duplicates")
INF = math.inf
Value = float | str | bool | None
"""A summary value: a mean, the worst verdict, a shared string or flag, or None."""


@dataclass(frozen=True)
class RunEntry:
    """One measured run: ``runs/<test>/<controller>/`` (a bag, relative to the results
    directory), or an offline run (``bag`` None)."""

    test: str
    controller: str
    bag: str | None
    metrics: RunMetrics | None
    error: str | None = None

    def to_dict(self) -> JsonObject:
        return {"test": self.test, "controller": self.controller, "bag": self.bag,
                "metrics": None if self.metrics is None else self.metrics.to_dict(),
                "error": self.error}

    @classmethod
    def read(cls, f: Fields) -> RunEntry:
        raw = f.raw("metrics")
        out = cls(test=f.str_("test"), controller=f.str_("controller"), bag=f.opt_str("bag"),
                  metrics=None if raw is None else RunMetrics.from_dict(
                      raw, f.source, f.path("metrics")),
                  error=f.opt_str("error"))
        f.done()
        return out


def _is_bag(path: Path) -> bool:
    return path.is_dir() and ((path / "metadata.yaml").is_file() or any(path.glob("*.mcap")))


def discover_runs(results_dir: str | os.PathLike[str]) -> list[tuple[str, str, Path]]:
    """``(test, controller, bag)`` for every bag under ``runs/<test>/<controller>/``."""
    root = Path(results_dir) / "runs"
    if not root.is_dir():
        raise ReportError(f"{root} does not exist: the results directory holds no runs")
    out: list[tuple[str, str, Path]] = []
    for test_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        for ctrl_dir in sorted((p for p in test_dir.iterdir() if p.is_dir()),
                               key=lambda p: registry.order_key(p.name)):
            if _is_bag(ctrl_dir):
                out.append((test_dir.name, ctrl_dir.name, ctrl_dir))
            else:
                out.extend((test_dir.name, ctrl_dir.name, b)
                           for b in sorted(ctrl_dir.iterdir()) if _is_bag(b))
    return out


def split_test(test: str) -> tuple[str, str | None]:
    """``"impulse_10"`` -> ``("impulse", "10")``; ``"noise"`` -> ``("noise", None)``."""
    m = re.fullmatch(r"(.+?)_([0-9]+(?:\.[0-9]+)?)", test)
    return (m.group(1), m.group(2)) if m else (test, None)


# --------------------------------------------------------------------------- summary
@dataclass(frozen=True)
class Aggregate:
    """One controller over the runs of a family: per-metric means (:func:`summarise`)."""

    values: dict[str, Value]
    n_runs: int
    per_magnitude: dict[str, Aggregate] = field(default_factory=dict)

    def get(self, key: str) -> Value:
        return self.values.get(key)

    def to_dict(self) -> JsonObject:
        out: JsonObject = dict(self.values)
        out["n_runs"] = self.n_runs
        if self.per_magnitude:
            out["per_magnitude"] = {k: v.to_dict() for k, v in self.per_magnitude.items()}
        return out


def _mean(values: Sequence[JsonValue]) -> Value:
    nums = [v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if not nums or len(nums) != len(values):
        if values and all(isinstance(v, bool) for v in values):
            return any(bool(v) for v in values)
        first = values[0] if values else None
        same = values and all(v == first for v in values)
        return first if same and isinstance(first, (str, bool, float)) else None
    if any(math.isinf(v) for v in nums):
        return INF if any(v == INF for v in nums) else -INF
    return float(np.mean(nums))


def _aggregate(metrics: Sequence[RunMetrics]) -> Aggregate:
    dicts = [m.to_dict() for m in metrics]
    values: dict[str, Value] = {}
    for k in (k for k in dicts[0] if k not in EXCLUDED_FROM_MEAN):
        vals = [d.get(k) for d in dicts]
        if k == "verdict":
            values[k] = str(max(vals, key=lambda v: SEVERITY.get(str(v), 3)))
        else:
            values[k] = _mean(vals)
    return Aggregate(values, len(metrics))


@dataclass(frozen=True)
class Summary:
    """``family -> controller -> Aggregate`` (controllers in the registry's order)."""

    families: dict[str, dict[str, Aggregate]]

    def get(self, family: str, controller: str) -> Aggregate | None:
        return self.families.get(family, {}).get(controller)

    def value(self, family: str, controller: str, key: str) -> Value:
        agg = self.get(family, controller)
        return None if agg is None else agg.get(key)

    def to_dict(self) -> JsonObject:
        return {fam: {c: a.to_dict() for c, a in ctrls.items()}
                for fam, ctrls in self.families.items()}


def summarise(runs: Sequence[RunEntry]) -> Summary:
    """Means per family and controller, and per level (see :data:`DERIVED_DEFINITIONS`)."""
    groups: dict[str, dict[str, dict[str | None, list[RunMetrics]]]] = {}
    for r in runs:
        if r.metrics is None:
            continue
        fam, level = split_test(r.test)
        groups.setdefault(fam, {}).setdefault(r.controller, {}).setdefault(
            level, []).append(r.metrics)
    out: dict[str, dict[str, Aggregate]] = {}
    for fam, ctrls in groups.items():
        out[fam] = {}
        for ctrl in sorted(ctrls, key=registry.order_key):
            levels = ctrls[ctrl]
            entry = _aggregate([m for ms in levels.values() for m in ms])
            if any(lv is not None for lv in levels):
                per = {str(lv): _aggregate(ms) for lv, ms in sorted(
                    levels.items(), key=lambda kv: float(kv[0] or 0))}
                entry = Aggregate(entry.values, entry.n_runs, per)
            out[fam][ctrl] = entry
    return Summary(out)


# --------------------------------------------------------------------------- comparisons
def _num(v: Value) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def rel_diff(a: Value, b: Value) -> float | None:
    """``100 (a - b) / b``, None if undefined."""
    x, y = _num(a), _num(b)
    if x is None or y is None or math.isinf(x) or math.isinf(y):
        return None
    if y == 0:
        return 0.0 if x == 0 else None
    return 100.0 * (x - y) / y


def claim_percent(tsla: Value, other: Value, formula: str) -> float | None:
    """The ``p`` of a claim (:data:`DERIVED_DEFINITIONS` ``less``/``more``)."""
    t, o = _num(tsla), _num(other)
    if t is None or o is None:
        return None
    if formula == "less":
        if math.isinf(o) and math.isfinite(t):
            return 100.0
        if math.isinf(o) or math.isinf(t) or o == 0:
            return None
        return 100.0 * (o - t) / o
    if math.isinf(o) and math.isfinite(t):
        return INF
    if math.isinf(o) or math.isinf(t) or t == 0:
        return None
    return 100.0 * (o - t) / t


STUDENT = "anfis"
"""The trained ANFIS (TS-LA): the paper compares it with its teacher :data:`TEACHER`."""
TEACHER = "lqr"
"""The controller stage 1 records and the ANFIS learns from."""


@dataclass(frozen=True)
class MetricComparison:
    """TS-LA against LQR on one metric (keys :data:`STUDENT`, :data:`TEACHER`)."""

    anfis: Value
    lqr: Value
    rel_diff_percent: float | None
    within: bool

    def to_dict(self) -> JsonObject:
        return {STUDENT: self.anfis, TEACHER: self.lqr,
                "rel_diff_percent": self.rel_diff_percent, "within": self.within}


@dataclass(frozen=True)
class AnfisVsLqr:
    """TS-LA against its teacher on the impulse test (means and per magnitude)."""

    tolerance_percent: float
    metrics: dict[str, MetricComparison]
    per_magnitude: dict[str, dict[str, MetricComparison]]
    all_within: bool | None

    def to_dict(self) -> JsonObject:
        return {"tolerance_percent": self.tolerance_percent,
                "definition": DERIVED_DEFINITIONS["rel_diff_percent"],
                "metrics": {k: v.to_dict() for k, v in self.metrics.items()},
                "per_magnitude": {lv: {k: v.to_dict() for k, v in d.items()}
                                  for lv, d in self.per_magnitude.items()},
                "all_within": self.all_within}


@dataclass(frozen=True)
class PaperClaim:
    """A claim of the paper (:data:`.paper.CLAIMS`) recomputed on our runs."""

    id: str
    test: str
    metric: str
    versus: str
    claim: str
    formula: str
    paper_percent: float
    paper_table_percent: float | None
    anfis: Value
    other: Value
    ours_percent: float | None

    @property
    def holds(self) -> bool | None:
        return None if self.ours_percent is None else bool(self.ours_percent > 0)

    def to_dict(self) -> JsonObject:
        return {"id": self.id, "test": self.test, "metric": self.metric, "versus": self.versus,
                "claim": self.claim, "formula": self.formula,
                "paper_percent": self.paper_percent,
                "paper_table_percent": self.paper_table_percent, "anfis": self.anfis,
                "other": self.other, "ours_percent": self.ours_percent, "holds": self.holds}


@dataclass(frozen=True)
class Comparisons:
    anfis_vs_lqr: AnfisVsLqr
    paper_claims: tuple[PaperClaim, ...]

    def to_dict(self) -> JsonObject:
        return {"anfis_vs_lqr": self.anfis_vs_lqr.to_dict(),
                "paper_claims": [c.to_dict() for c in self.paper_claims]}


def _versus(t: Aggregate, lq: Aggregate) -> dict[str, MetricComparison]:
    out = {}
    for k in ("settling_time_s", "peak_phi_deg"):
        rel = rel_diff(t.get(k), lq.get(k))
        out[k] = MetricComparison(t.get(k), lq.get(k), rel,
                                  rel is not None and abs(rel) <= LQR_TOLERANCE_PERCENT)
    return out


def comparisons(summary: Summary) -> Comparisons:
    """TS-LA vs LQR (impulse, within 2 %) and the paper's relative claims recomputed."""
    t, lq = summary.get("impulse", STUDENT), summary.get("impulse", TEACHER)
    vs = AnfisVsLqr(LQR_TOLERANCE_PERCENT, {}, {}, None)
    if t is not None and lq is not None:
        means = _versus(t, lq)
        per = {lv: _versus(a, lq.per_magnitude[lv]) for lv, a in t.per_magnitude.items()
               if lv in lq.per_magnitude}
        checks = [c.within for c in means.values()]
        checks += [c.within for d in per.values() for c in d.values()]
        vs = AnfisVsLqr(LQR_TOLERANCE_PERCENT, means, per, all(checks))
    claims = []
    for c in CLAIMS:
        table = PAPER.table(c.family)
        ours_t = summary.value(c.family, STUDENT, c.metric)
        ours_o = summary.value(c.family, c.versus, c.metric)
        claims.append(PaperClaim(
            c.id, c.family, c.metric, c.versus, c.text, c.formula, c.percent,
            claim_percent(table[STUDENT][c.metric], table[c.versus][c.metric], c.formula),
            ours_t, ours_o, claim_percent(ours_t, ours_o, c.formula)))
    return Comparisons(vs, tuple(claims))


def order(controllers: Iterable[str]) -> list[str]:
    """Controller names in the registry's order (unknown names last)."""
    return sorted(controllers, key=registry.order_key)
