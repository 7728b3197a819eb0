"""The mux says so when nothing drives the plant: a driving fallback that goes silent, or an
active controller that is its own fallback; the rig of ``test_mux`` (a fake wall clock, a
200 Hz grid, hand-written laws), the expected lines and counters derived by hand."""

from __future__ import annotations

from test_mux import Rig

from tsla_controllers.mux import STARTUP_GRACE

EPOCH_S = 1_766_620_800  # a realtime plant's stamps are system time


def errors(rig: Rig) -> list[str]:
    return [text for level, text in rig.logs if level == "error"]


def test_a_silent_fallback_is_one_error_line_counted_until_it_answers() -> None:
    rig = Rig(active="lqr", fallback="pid", command_timeout=0.1)
    for k in range(5):
        rig.step(k, ["lqr", "pid"])
        rig.mux.watch()
    # lqr dies: pid takes over (the existing fallback), then pid dies too
    for k in range(5, 40):
        rig.step(k, ["pid"] if k < 30 else [])
        rig.mux.watch()
    assert rig.mux.selected == "pid" and rig.mux.fallbacks == 1
    # pid's last answer was sample 29; silence counts after command_timeout (0.1 s = 20
    # samples at 5 ms), so only the first error of the stale lqr so far
    assert len(errors(rig)) == 1 and "'lqr' is stale" in errors(rig)[0]
    for k in range(40, 60):
        rig.step(k, [])
        rig.mux.watch()
    lines = errors(rig)[1:]
    assert len(lines) == 1  # one line, not one per watch
    assert lines[0].startswith("the fallback 'pid' is silent too (the active 'lqr' is stale)")
    assert "nothing drives the plant" in lines[0]
    d = rig.mux.diagnostics()
    assert (d["driver_silent"], d["silent_controller"], d["silences"]) == (True, "pid", 1)
    rig.step(60, ["pid"])  # pid answers again
    rig.mux.watch()
    d = rig.mux.diagnostics()
    assert (d["driver_silent"], d["silent_controller"], d["silences"]) == (False, "", 1)
    assert ("info", "'pid' answers again: it drives the plant") in rig.logs


def test_an_active_controller_that_is_its_own_fallback_is_flagged_when_silent() -> None:
    rig = Rig(active="lqr", fallback="lqr", command_timeout=0.1)
    for k in range(5):
        rig.step(k, ["lqr", "pid"])
        rig.mux.watch()
    rig.wall.t += STARTUP_GRACE  # past any start-up grace
    for k in range(5, 40):
        rig.step(k, ["pid"])  # only pid answers: lqr, active and fallback, is silent
        rig.mux.watch()
    assert rig.mux.selected == "lqr" and rig.mux.fallbacks == 0  # no one to fall back to
    lines = errors(rig)
    assert len(lines) == 1
    assert lines[0].startswith("the active controller 'lqr' is its own fallback: no command")
    assert rig.mux.diagnostics()["driver_silent"] is True


def test_an_answering_driver_is_never_flagged_and_the_log_uses_plant_time() -> None:
    """A live loop gives no silence line, and a realtime (system-clock) stamp is logged as
    the time since the first sample, not as 1.8e9 s."""
    rig = Rig(active="lqr", fallback="lqr", command_timeout=0.1)
    base = EPOCH_S * 10**9
    for k in range(30):
        rig.wall.t += 0.005
        rig.mux.on_sample(base + k * 5_000_000, 0.0)
        rig.mux.on_command("lqr", base + k * 5_000_000, 1.0)
        rig.mux.watch()
    assert errors(rig) == [] and rig.mux.diagnostics()["silences"] == 0
    rig.mux.request_switch("pid")
    rig.wall.t += 0.005
    rig.mux.on_sample(base + 30 * 5_000_000, 0.0)
    rig.mux.on_command("pid", base + 30 * 5_000_000, 2.0)
    assert ("info", "switched lqr -> pid at t=0.150 s") in rig.logs
