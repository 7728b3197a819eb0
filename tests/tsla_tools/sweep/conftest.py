"""Shared helpers of the sweep tests, as fixtures: a small sweep and a table comparison."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from tsla_tools.sweep import SweepSpec, parse_spec


def _small_spec(**over: Any) -> SweepSpec:
    """4 x 3 grid of pole mass x length, LQR and PID, 2 s runs, chunks of 5 cases."""
    data: dict[str, Any] = {
        "name": "small", "mode": "grid", "controllers": ["lqr", "pid"],
        "parameters": {"model.pole_mass": {"scale": [0.5, 2.0], "count": 4},
                       "model.pole_length": {"scale": [0.6, 1.6], "count": 3}},
        "disturbance": {"impulse": {"target": "pole", "magnitude": 0.4, "width": 0.1,
                                    "time": 0.5}},
        "duration": 2.0, "track_limit": 0.3, "chunk_size": 5}
    data.update(over)
    return parse_spec(data, "small.yaml")


def _tables_equal(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    """Same columns, same values (floats compared exactly, NaN equal to NaN)."""
    assert list(a) == list(b)
    for k in a:
        if a[k].dtype.kind == "f":
            np.testing.assert_array_equal(a[k], b[k].astype(float), err_msg=k)
        else:
            assert a[k].tolist() == b[k].tolist(), k


@pytest.fixture
def small_spec() -> Callable[..., SweepSpec]:
    return _small_spec


@pytest.fixture
def tables_equal() -> Callable[[dict[str, np.ndarray], dict[str, np.ndarray]], None]:
    return _tables_equal
