"""The decisions bench times every law on one run's states and reports the student's C
evaluation beside its Python one (no timing is asserted: only what is timed)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import bench_decisions


def test_the_bench_times_each_law_on_the_runs_states_and_reports_the_student() -> None:
    res = bench_decisions.run(n_states=40, nmpc=False)
    assert res["states"] == 41  # samples 0 .. 40 of the LQR run at 1 kHz
    assert set(res["laws"]) == {"lqr", "student (C)", "student (Python)"}
    assert all(math.isfinite(v["p50_us"]) and v["p99_us"] >= v["p50_us"] > 0
               for v in res["laws"].values())
    fast, slow = bench_decisions.figures(res)
    assert fast.baseline == res["laws"]["student (Python)"]["p50_us"]
    assert slow.baseline == bench_decisions.TICK_US
    assert "| student (C) |" in bench_decisions.markdown(res)
