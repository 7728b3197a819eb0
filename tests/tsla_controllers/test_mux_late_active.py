"""The mux's start-up grace shields an active controller that has not answered yet (a
process that comes up late), not one that answers late: a law that takes 100 ms a call is
stale after ``command_timeout`` from its last answer, inside the grace too, and the
fallback drives (the pendulum would fall through 6 s of 100 ms-old commands)."""

from __future__ import annotations

from test_mux import LAW, Rig, s

from tsla_controllers.mux import STARTUP_GRACE


def test_an_active_one_that_answers_late_is_stale_within_the_start_up_grace() -> None:
    rig = Rig(active="lqr", fallback="pid", command_timeout=0.05)
    rig.step(0, ["pid", "lqr"])  # the loop starts: both answer sample 0
    for k in range(1, 20):  # lqr answers nothing newer (it computes for 100 ms)
        rig.step(k, ["pid"])
    assert rig.wall.t - 100.005 < STARTUP_GRACE  # still in the start-up grace
    rig.mux.watch()
    assert rig.mux.selected == "pid", rig.logs
    assert rig.forwarded[-1] == (s(19), LAW["pid"](19), "pid")
    assert any("'lqr' is stale" in text for _, text in rig.logs), rig.logs


def test_an_active_one_that_has_not_answered_yet_keeps_the_grace() -> None:
    rig = Rig(active="lqr", fallback="pid", command_timeout=0.05)
    for k in range(20):  # lqr's process is not up yet
        rig.step(k, ["pid"])
    rig.mux.watch()
    assert rig.mux.selected == "lqr" and rig.forwarded == []
    rig.cmd("lqr", 19)  # it comes up and answers: it drives, no fallback
    assert rig.forwarded == [(s(19), LAW["lqr"](19), "lqr")]
    rig.wall.t += 0.01
    rig.mux.watch()
    assert rig.mux.selected == "lqr" and rig.mux.fallbacks == 0
