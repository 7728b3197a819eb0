"""The plant's extremes: window maxima restart on each read, run maxima only on reset."""

from __future__ import annotations

import math

from tsla_plant.extremes import FALLEN_DEG, Extremes


def test_the_window_restarts_on_each_read_and_the_run_keeps_its_maximum() -> None:
    e = Extremes()
    assert not e.update(math.radians(5.0), 0.07, 0.01)
    first = e.take()
    assert first["max_abs_phi_deg_window"] == first["max_abs_phi_deg_run"] == 5.0
    assert first["max_abs_x_m_window"] == 0.07
    e.update(math.radians(1.0), 0.01, 1.0)
    second = e.take()  # a reader that lost the first window still reads the 5 deg
    assert second["max_abs_phi_deg_window"] == 1.0 and second["max_abs_phi_deg_run"] == 5.0
    assert second["max_abs_x_m_window"] == 0.01 and second["max_abs_x_m_run"] == 0.07
    assert second["fallen"] is False and second["fallen_at_s"] == -1.0


def test_a_fall_is_reported_once_with_its_time_and_a_reset_starts_a_new_run() -> None:
    e = Extremes()
    past = math.radians(FALLEN_DEG + 1.0)
    assert e.update(past, 0.2, 2.5) and not e.update(past + 0.1, 0.2, 2.6)
    assert e.take()["fallen_at_s"] == 2.5
    e.reset()
    after = e.take()
    assert after["fallen"] is False and after["max_abs_phi_deg_run"] == 0.0
