"""Which study cases to re-run on the ROS graph (:func:`graph_cross_check_cases`)."""

from __future__ import annotations

import math

from tsla_tools.analysis.robustness.cases import LOOP_KINDS, Case
from tsla_tools.analysis.robustness.results import StudyResult
from tsla_tools.errors import StudyError

GROUPS: dict[str, tuple[str, ...]] = {
    "nominal": ("nominal",), "model": ("model",), "actuator": ("actuator",),
    "loop": LOOP_KINDS, "combined": ("combined",)}
"""The groups the sample is drawn from (``loop``: delay, sensor and hardware cases)."""


def graph_cross_check_cases(result: StudyResult, n: int = 3) -> list[str]:
    """A small sample of cases to re-run on the ROS graph (every case can be).

    Order: ``nominal``; then the ``model`` case, the ``actuator`` case and the ``loop``
    case (delay, sensors or the whole ``ip02`` profile) whose outcome differs most from
    nominal (verdicts changed, then the largest relative change of peak |phi| over the
    controllers; ties: the grid order); then the remaining cases (combined first) in the
    same ranking.
    """
    if n < 1:
        raise StudyError(f"n={n!r} is invalid: use an integer >= 1")
    nominal = next((c for c in result.cases if c.kind == "nominal"), None)

    def score(case: Case) -> tuple[int, float]:
        if nominal is None:
            return (0, 0.0)
        changed = 0
        rel = 0.0
        for ctrl in result.controllers:
            try:
                a, b = result.run(case.name, ctrl), result.run(nominal.name, ctrl)
            except KeyError:
                continue
            changed += a.verdict != b.verdict
            pa = a.metrics.peak_phi_deg if a.metrics is not None else 0.0
            pb = b.metrics.peak_phi_deg if b.metrics is not None else 0.0
            if math.isfinite(pa) and math.isfinite(pb) and pb > 0:
                rel = max(rel, abs(pa - pb) / pb)
        return (changed, rel)

    def best(group: str, exclude: list[str]) -> list[Case]:
        pool = [c for c in result.cases if c.kind in GROUPS[group] and c.name not in exclude]
        return sorted(pool, key=lambda c: (-score(c)[0], -score(c)[1]))

    chosen: list[str] = [nominal.name] if nominal is not None else []
    for group in ("model", "actuator", "loop"):
        pick = best(group, chosen)
        if pick:
            chosen.append(pick[0].name)
    for group in ("combined", "model", "actuator", "loop", "nominal"):
        chosen += [c.name for c in best(group, chosen)]
    chosen += [c.name for c in result.cases if c.name not in chosen]
    return chosen[:n]
