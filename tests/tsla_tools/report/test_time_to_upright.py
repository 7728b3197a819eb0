"""``time_to_upright_s``: the first time after which |phi| stays inside the upright band to
the end of the run, against cases counted by hand, and the key it adds to a run's metrics
only when a band is given (the paper's runs keep their keys)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tsla_tools.analysis.bag_metrics import Run, run_metrics
from tsla_tools.analysis.metrics import time_to_upright
from tsla_tools.analysis.records import RunMetrics
from tsla_tools.errors import MetricsError
from tsla_tools.report.metrics_file import DEFINITIONS

T = np.arange(6, dtype=np.float64) * 0.5  # 0, 0.5, ..., 2.5 s
DEG = math.pi / 180


@pytest.mark.parametrize("phi_deg, expected", [
    ([180, 90, 20, 10, 5, 1], 1.5),      # inside from the 4th sample (10 < 15) on
    ([180, 10, 20, 10, 5, 1], 1.5),      # the first entry does not count: it left again
    ([1, 2, 3, 2, 1, 0], 0.0),           # inside throughout
    ([180, 90, 20, 10, 5, 16], math.inf),  # outside at the end: not held
    ([180, 90, 20, 10, 5, -15], math.inf),  # the band is open: 15 deg is outside
    ([-179, -90, -14.9, 3, -2, 0], 1.0),  # the sign does not matter
])
def test_the_time_is_the_start_of_the_last_stretch_inside_the_band(
        phi_deg: list[float], expected: float) -> None:
    assert time_to_upright(T, np.array(phi_deg) * DEG, 15.0) == expected


def test_a_trip_or_a_non_finite_angle_is_never_upright() -> None:
    phi = np.zeros(6)
    assert time_to_upright(T, phi, 15.0, tripped=True) == math.inf
    phi[2] = math.nan
    assert time_to_upright(T, phi, 15.0) == math.inf
    with pytest.raises(MetricsError, match="band_deg=0"):
        time_to_upright(T, np.zeros(6), 0.0)


def _run(phi_deg: list[float]) -> Run:
    dev = np.zeros((6, 4))
    dev[:, 2] = np.array(phi_deg) * DEG
    states = dev.copy()
    states[:, 2] += math.pi
    return Run(path=Path("synthetic"), t=T.copy(), states=states, dev=dev,
               effort=np.zeros(6), u_applied=np.zeros(6))


def test_a_run_measured_with_a_band_carries_the_key_and_reads_back() -> None:
    run = _run([180, 90, 20, 10, 5, 1])
    plain = run_metrics(run)
    assert plain.time_to_upright_s is None and "time_to_upright_s" not in plain.to_dict()
    banded = run_metrics(run, upright_band_deg=15.0)
    assert banded.time_to_upright_s == 1.5 and banded.get("time_to_upright_s") == 1.5
    assert banded.to_dict() == {**plain.to_dict(), "time_to_upright_s": 1.5}
    assert RunMetrics.from_dict(banded.to_dict()) == banded
    assert RunMetrics.from_dict(plain.to_dict()) == plain
    assert "first sample from which on every sample" in DEFINITIONS["time_to_upright_s"]
