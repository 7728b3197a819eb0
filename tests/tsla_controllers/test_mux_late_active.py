"""The mux's start-up grace shields an active controller that has not answered yet (a
process that comes up late), not one that answers late: a law that takes 100 ms a call is
stale after ``command_timeout`` from its last answer, inside the grace too, and the
fallback drives (the pendulum would fall through 6 s of 100 ms-old commands). It gets the
plant back only by answering the newest sample the plant published, never because the
fallback lags behind it for a moment."""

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


def test_a_slow_active_one_gets_the_plant_back_only_by_answering_the_newest_sample() -> None:
    rig = Rig(active="lqr", fallback="pid", command_timeout=0.05)
    rig.step(0, ["pid", "lqr"])
    for k in range(1, 20):  # lqr computes sample 1 for 100 ms; pid answers every sample
        rig.step(k, ["pid"])
    rig.mux.watch()
    assert rig.mux.selected == "pid" and rig.mux.fallbacks == 1
    # a loaded moment: pid falls behind, and lqr's late answer to sample 1 is, for once,
    # not older than the newest answered (pid answered up to 19; lqr now answers 20 late)
    for k in range(20, 24):
        rig.step(k, [])  # nobody answers 20..23 yet
    rig.cmd("lqr", 20)  # lqr's answer to 20 comes while 21..23 are out
    rig.mux.watch()
    assert rig.mux.selected == "pid", rig.logs  # 23 is the newest sample: not answered
    assert not any("answering again" in text for _, text in rig.logs)
    rig.cmd("pid", 23)
    assert rig.forwarded[-1] == (s(23), LAW["pid"](23), "pid")
    rig.cmd("lqr", 23)  # it answers the newest sample: back to it
    rig.mux.watch()
    assert rig.mux.selected == "lqr" and rig.mux.fallbacks == 1
    assert any("answering again" in text for _, text in rig.logs)


def test_a_slow_active_one_is_stale_even_while_the_fallback_lags_as_well() -> None:
    # a loaded machine starves the fallback too: it has answered nothing newer than the
    # slow law, yet the plant's samples go on; the slow law's old answers must stop
    # driving once a sample it has not answered is command_timeout old
    rig = Rig(active="lqr", fallback="pid", command_timeout=0.05)
    rig.step(0, ["lqr", "pid"])
    for k in range(1, 8):  # 35 ms of samples, answered by nobody
        rig.step(k, [])
    rig.mux.watch()
    assert rig.mux.selected == "lqr"  # sample 1 arrived 30 ms ago: not yet due
    for k in range(8, 12):  # sample 1 is now 50 ms old, still unanswered
        rig.step(k, [])
    rig.wall.t += 0.001
    rig.mux.watch()
    assert rig.mux.selected == "pid" and rig.mux.fallbacks == 1, rig.logs
    rig.cmd("lqr", 2)  # the slow law's late answer is not forwarded any more
    assert all(who != "lqr" or st == s(0) for st, _, who in rig.forwarded)
    rig.cmd("pid", 11)  # the fallback catches up: its answer drives
    assert rig.forwarded[-1] == (s(11), LAW["pid"](11), "pid")
