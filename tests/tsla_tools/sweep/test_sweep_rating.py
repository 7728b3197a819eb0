"""The batched rating of runs agrees with the robustness study's per-case rating.

Reference: :func:`tsla_tools.analysis.robustness.run_case` (the per-case core plus
``compute_metrics``) on random cases; every verdict and metric must agree to 1e-12.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from tsla_controllers.batch import batch_law
from tsla_plant.actuator import ActuatorParams
from tsla_plant.batch import BatchPlant, simulate
from tsla_plant.batch_inputs import BatchDisturbance
from tsla_tools.analysis import robustness as rb
from tsla_tools.sweep import metrics as sm
from tsla_tools.sweep.metrics import classify


def _close(a: Any, b: Any) -> bool:
    if a is None:
        a = math.nan
    if b is None:
        b = math.nan
    if isinstance(a, str) or isinstance(b, str):
        return str(a) == str(b)
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b or abs(a - b) <= 1e-12 * max(1.0, abs(b))


def test_constants_are_the_studys() -> None:
    assert sm.DIVERGE_DEG == rb.DIVERGE_DEG and sm.RUNAWAY_LIMIT_M == rb.RUNAWAY_LIMIT_M


@pytest.mark.slow
@pytest.mark.parametrize("track_limit", [1.0, 0.3, math.inf])
def test_verdicts_and_metrics_equal_run_case(track_limit: float) -> None:
    rng = np.random.default_rng(11 if math.isinf(track_limit) else int(track_limit * 10))
    n = 16
    cases = []
    for i in range(n):
        act = rb.dc_motor(rng.uniform(1.0, 12.0)) if rng.random() < 0.4 else ActuatorParams()
        cases.append(rb.Case(f"c{i}", "", rb.scaled_pendulum(rng.uniform(0.25, 2.5),
                                                            rng.uniform(0.25, 2.5),
                                                            rng.uniform(0.2, 5.0)),
                             act, delay_ticks=int(rng.integers(0, 4))))
    impulse = rb.ImpulseSpec(magnitude=float(rng.uniform(0.2, 0.8)), time=0.8)
    duration = 5.0
    seen: set[str] = set()
    for name, factory in rb.default_controllers().items():
        refs = [rb.run_case(c, factory, impulse=impulse, duration=duration,
                            track_limit=track_limit) for c in cases]
        plant = BatchPlant.from_params([c.pendulum for c in cases], [c.actuator for c in cases])
        traj = simulate(plant, batch_law(factory(), n), duration,
                        disturbance=BatchDisturbance.shared(impulse.schedule(),
                                                            round(duration * 200), 200.0),
                        delay_ticks=[c.delay_ticks for c in cases])
        m = classify(traj, impulse.time, track_limit)
        names = m.verdict_names()
        for i, r in enumerate(refs):
            seen.add(r.verdict)
            got = {"verdict": names[i], "pole": "diverged" if m.pole_diverged[i] else "stable",
                   "failure": m.failure_time_s[i], "tripped_at": m.tripped_at_s[i],
                   "ts": m.settling_time_s[i], "peak_phi": m.peak_phi_deg[i],
                   "peak_x": m.peak_x_m[i], "effort": m.effort_u2[i], "peak_u": m.peak_u_N[i]}
            want = {"verdict": r.verdict, "pole": r.pole_verdict, "failure": r.failure_time_s,
                    "tripped_at": r.tripped_at, "ts": r.metrics.get("settling_time_s"),
                    "peak_phi": r.metrics.get("peak_phi_deg"),
                    "peak_x": r.metrics.get("peak_x_m"), "effort": r.metrics.get("effort_u2"),
                    "peak_u": r.metrics.get("peak_u_N")}
            for key in got:
                assert _close(got[key], want[key]), (name, i, key, got[key], want[key])
    expected = ({"diverged"} | ({"tripped"} if math.isfinite(track_limit) else set())
                | ({"stable"} if track_limit >= 1.0 else set()))
    assert expected <= seen, seen


def test_a_failure_before_the_window_gives_inf_metrics() -> None:
    """A cart that leaves a tiny track before t0: 'tripped' at the first sample past the
    limit, and every metric inf (the study's MetricsError path: < 2 samples after t0)."""
    case = rb.Case("push", "", rb.scaled_pendulum())
    traj = simulate(BatchPlant.from_params([case.pendulum]), None, 3.0,
                    initial_state=[0.0, 0.01, math.pi, 0.0])
    m = classify(traj, 2.0, 1e-9)
    assert m.verdict_names() == ["tripped"] and m.failure_time_s[0] == 0.005
    assert math.isinf(m.peak_phi_deg[0]) and math.isinf(m.effort_u2[0])
    assert math.isinf(m.settling_time_s[0]) and m.pole_diverged[0]  # open loop: it falls
