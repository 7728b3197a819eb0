"""The view's loop panel shows what the mux warns of: a silent driving controller, an active
controller no node publishes for (from the mux's diagnostics values, as published)."""

from __future__ import annotations

from tsla_tools.view.status import StatusBoard, mux_alarm

OK = {"active": "lqr", "selected": "lqr", "fallback_engaged": "False", "lqr_writers": "1",
      "driver_silent": "False", "silent_controller": ""}


def test_the_panel_names_a_silent_driver_and_an_unpublished_active_controller() -> None:
    board = StatusBoard()
    board.on_status("tsla/mux", 0, "lqr drives the plant", OK)
    assert board.snapshot().mux_alarm == "" and 'data-mux-alarm=""' in board.snapshot().html()
    silent = {**OK, "selected": "pid", "fallback_engaged": "True", "driver_silent": "True",
              "silent_controller": "pid"}
    board.on_status("tsla/mux", 2, "pid is silent: nothing drives the plant", silent)
    text = "pid is silent: no controller drives the plant"
    assert board.snapshot().mux_alarm == text and text in board.snapshot().html()
    board.on_status("tsla/plant", 0, "running", {"rate_hz_achieved": "200.0"})
    assert board.snapshot().mux_alarm == text  # the plant's status keeps the mux's alarm
    board.on_status("tsla/mux", 0, "lqr drives the plant", OK)
    assert board.snapshot().mux_alarm == ""


def test_an_active_or_pending_controller_without_a_publisher_is_named() -> None:
    assert mux_alarm({**OK, "lqr_writers": "0"}) == ("no node publishes for the active "
                                                     "controller lqr")
    assert mux_alarm({**OK, "switch_pending": "pid", "pid_writers": "0"}) == (
        "no node publishes for the active controller pid")
    assert mux_alarm({**OK, "active": "none"}) == ""
