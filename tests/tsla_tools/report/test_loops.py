"""The margins table of the linear loops and the loop delay measured in a bag."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from bags import DT, write_run_bag

from tsla_tools.analysis.strict_json import jsonable
from tsla_tools.report.loops import (
    MarginsRecord,
    linear_rows,
    margins_record,
    margins_section,
    measure_delay,
)

RATE = 1.0 / DT


def _bag(path: Path, shift: int) -> Path:
    """A bag whose applied force (effort of sample k+1+shift) is the command of sample k."""
    n = 200
    t = np.arange(n) * DT
    rng = np.random.default_rng(5)
    cmd = rng.standard_normal(n)
    effort = np.concatenate([np.zeros(1 + shift), cmd])[:n]
    states = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, math.pi), np.zeros(n)])
    return write_run_bag(path, t, states, effort, cmd=cmd)


@pytest.mark.parametrize("shift", [0, 1, 3])
def test_measured_delay_is_the_command_shift_plus_half_a_tick(tmp_path: Path,
                                                              shift: int) -> None:
    d = measure_delay(_bag(tmp_path / "b", shift), RATE, "ideal")
    assert d is not None
    assert d.command_shift_ticks == shift
    assert d.effective_ticks == shift + 0.5
    assert d.rms_mismatch_n == 0.0
    assert d.commands == d.answered == 200
    assert d.log_lag_ticks == pytest.approx(2e-9 * RATE)  # the bag logs the command 2 ns on


def test_no_delay_without_commands(tmp_path: Path) -> None:
    n = 50
    t = np.arange(n) * DT
    states = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, math.pi), np.zeros(n)])
    assert measure_delay(write_run_bag(tmp_path / "b", t, states, np.zeros(n)), RATE,
                         "ideal") is None


def test_linear_rows_cover_the_linear_controllers_only() -> None:
    rows = linear_rows(["pi", "pid", "lqr", "anfis"], {"rate_hz": 200.0}, 200.0)
    assert [r.controller for r in rows] == ["pi", "pid", "lqr"]
    by = {r.controller: r.margins for r in rows}
    assert not by["pi"].closed_loop_stable and by["pi"].delay_margin_ticks is None
    assert by["lqr"].closed_loop_stable and by["lqr"].phase_margin_deg >= 60.0
    assert by["pid"].closed_loop_stable
    lqr_dm = by["lqr"].delay_margin_s
    assert lqr_dm is not None and by["lqr"].delay_margin_ticks == pytest.approx(lqr_dm * 200)


def test_record_round_trips_and_the_table_says_unstable(tmp_path: Path) -> None:
    _bag(tmp_path / "runs" / "noise" / "lqr", 1)
    rec = margins_record(tmp_path, ["pi", "lqr"], {"rate_hz": RATE}, RATE,
                         [("ip02", "runs/noise/lqr")])
    assert rec is not None and rec.delays[0].effective_ticks == 1.5
    back = MarginsRecord.from_dict(jsonable(rec.to_dict()))
    assert back == rec
    text = "\n".join(margins_section(rec, {"pi": "PI", "lqr": "LQR"}))
    assert "| PI |" in text and "closed loop unstable" in text
    assert "| LQR |" in text and "1.5 ticks on `ip02`" in text


def test_no_record_without_a_linear_loop(tmp_path: Path) -> None:
    assert margins_record(tmp_path, ["anfis"], {"rate_hz": RATE}, RATE, []) is None
