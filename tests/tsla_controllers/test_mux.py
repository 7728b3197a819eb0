"""The mux's decisions without ROS: a fake wall clock, recorded forward/announce/log calls.

The samples are on a 200 Hz grid (stamp k is ``k * 5 ms``); each controller answers with a
simple law of k (below), so every expected forward, blend value and switch jump is
computed by hand from the rules in the module docstring.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from tsla_controllers.mux import PENDING, STARTUP_GRACE, MuxCore
from tsla_msgs_py.inputs import MAX_ADVANCE_NS, Reason

DT = 5_000_000  # sample period [ns] (200 Hz)
NAMES = ["lqr", "pid", "pi"]
LAW: dict[str, Callable[[int], float]] = {
    "lqr": lambda k: 1.0 + k,
    "pid": lambda k: -2.0 * k - 0.5,
    "pi": lambda k: 100.0 + 3.0 * k,
}


def s(k: int) -> int:
    """The stamp of sample k [ns]."""
    return k * DT


class Wall:
    """A wall clock that moves only when the test moves it [s]."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class Rig:
    """A MuxCore with recorded outputs; ``step`` plays the plant and some controllers."""

    def __init__(self, active: str = "lqr", fallback: str = "pid", command_timeout: float = 0.1,
                 blend_time: float = 0.0, command_limit: float = 1e6) -> None:
        self.wall = Wall()
        self.forwarded: list[tuple[int, float, str]] = []
        self.announced: list[str] = []
        self.logs: list[tuple[str, str]] = []
        self.mux = MuxCore(list(NAMES), active, fallback, command_timeout, blend_time,
                           command_limit,
                           lambda stamp, force, who: self.forwarded.append((stamp, force, who)),
                           self.announced.append,
                           lambda level, text: self.logs.append((level, text)),
                           clock=self.wall)

    def sample(self, k: int, effort: float = 0.0) -> None:
        self.mux.on_sample(s(k), effort)

    def cmd(self, name: str, k: int, force: float | None = None) -> None:
        self.mux.on_command(name, s(k), LAW[name](k) if force is None else force)

    def step(self, k: int, answer: list[str], dt_wall: float = 0.005,
             effort: float = 0.0) -> None:
        """Sample k after ``dt_wall`` s; the controllers in ``answer`` answer it (law)."""
        self.wall.t += dt_wall
        self.sample(k, effort)
        for name in answer:
            self.cmd(name, k)

    def rejected(self, reason: Reason) -> int:
        return self.mux.rejects.counts[reason]

    def stamps(self) -> list[int]:
        return [st for st, _, _ in self.forwarded]


# ---------------------------------------------------------------------------- forwarding
def test_each_samples_selected_command_is_forwarded_exactly_once() -> None:
    rig = Rig()
    orders = [NAMES, ["pid", "lqr", "pi"], ["pi", "pid", "lqr"]]  # the selected one 1st..3rd
    for k in range(30):
        rig.step(k, orders[k % 3])
    assert rig.forwarded == [(s(k), LAW["lqr"](k), "lqr") for k in range(30)]
    assert rig.mux.rejects.total == 0 and rig.announced == []
    diag = rig.mux.diagnostics()
    assert diag["last_forwarded_stamp_ns"] == s(29) and diag["plant_clock_ns"] == s(29)
    assert diag["active"] == diag["selected"] == "lqr" and diag["fallback_engaged"] is False


def test_a_sample_is_forwarded_again_only_when_the_selected_controller_answers_again() -> None:
    rig = Rig()
    rig.step(0, NAMES)
    assert rig.forwarded == [(0, 1.0, "lqr")]
    rig.sample(0)  # the plant re-sends sample 0 (nobody answered it, it thinks)
    rig.cmd("pid", 0)  # a standby controller answers it again: not forwarded
    rig.cmd("pi", 0)
    assert len(rig.forwarded) == 1
    rig.cmd("lqr", 0)  # the selected one answers it again: forwarded again (ours was lost?)
    assert rig.forwarded == [(0, 1.0, "lqr")] * 2
    rig.step(1, NAMES)
    assert rig.forwarded[-1] == (s(1), 2.0, "lqr") and len(rig.forwarded) == 3
    rig.cmd("lqr", 0)  # an older sample answered again: the plant has moved on
    assert len(rig.forwarded) == 3
    assert rig.mux.rejects.total == 0  # an identical repeat is a re-send, not a conflict


def test_a_command_that_overtakes_its_sample_waits_for_it() -> None:
    rig = Rig()
    rig.cmd("lqr", 0, 3.0)  # before any sample at all
    assert rig.forwarded == []
    rig.sample(0)
    assert rig.forwarded == [(0, 3.0, "lqr")]
    rig.cmd("pid", 1, -1.0)
    rig.cmd("lqr", 1, 5.0)  # sample 1 is not here yet
    assert len(rig.forwarded) == 1
    rig.sample(1)
    assert rig.forwarded[-1] == (s(1), 5.0, "lqr") and len(rig.forwarded) == 2
    # a lagging subscriber misses sample 2: the command for 3 waits through it
    rig.cmd("lqr", 3, 7.0)
    rig.sample(3)
    assert rig.forwarded[-1] == (s(3), 7.0, "lqr")
    assert rig.mux.rejects.total == 0


def test_a_command_for_a_stamp_never_published_is_unknown_once_a_newer_sample_comes() -> None:
    rig = Rig()
    rig.step(0, NAMES)
    rig.mux.on_command("lqr", s(0) + DT // 2, 9.0)  # between two samples: never published
    rig.cmd("pid", 2, -9.0)  # two samples ahead: still waiting after sample 1
    assert rig.rejected(Reason.UNKNOWN_STAMP) == 0
    rig.step(1, ["lqr"])
    assert rig.rejected(Reason.UNKNOWN_STAMP) == 1
    assert rig.mux.by_channel == {"lqr": 1, "pid": 0, "pi": 0}
    assert rig.forwarded == [(0, 1.0, "lqr"), (s(1), 2.0, "lqr")]  # 9.0 never went out
    rig.step(2, [])
    assert rig.rejected(Reason.UNKNOWN_STAMP) == 1  # pid's command for 2 was real
    diag = rig.mux.diagnostics()
    assert diag["rejected_unknown_stamp"] == 1 and diag["from_lqr_rejected"] == 1
    assert diag["from_pid_rejected"] == 0


def test_at_most_pending_commands_wait_and_the_oldest_is_dropped() -> None:
    rig = Rig()
    rig.step(0, ["lqr"])
    n = PENDING + 1
    for k in range(1, n + 1):  # commands for samples 1..65, none of them here yet
        rig.cmd("lqr", k)
    assert rig.rejected(Reason.UNKNOWN_STAMP) == n - PENDING  # the one for sample 1
    for k in range(1, n + 1):
        rig.sample(k)
    assert rig.stamps() == [0, *[s(k) for k in range(2, n + 1)]]


def test_stale_commands_are_rejected_and_not_adopted() -> None:
    rig = Rig()
    for k in range(6):
        rig.step(k, ["lqr", "pid"] if k != 3 else ["lqr"])
    rig.mux.on_command("lqr", s(2) + 1, 50.0)  # older than the clock, never published
    assert rig.rejected(Reason.STALE) == 1
    rig.cmd("pid", 3)  # published, but pid has answered sample 5 already
    assert rig.rejected(Reason.STALE) == 2
    assert rig.mux.by_channel == {"lqr": 1, "pid": 1, "pi": 0}
    for k in range(6, 300):
        rig.step(k, ["lqr"])
    rig.cmd("lqr", 10)  # sample 10 was published, but is out of the 256-sample window
    assert rig.rejected(Reason.STALE) == 3
    rig.cmd("pi", 300 - 257)  # pi never answered: the window alone decides (44..299 kept)
    assert rig.rejected(Reason.STALE) == 4
    rig.cmd("pi", 300 - 256)
    assert rig.rejected(Reason.STALE) == 4
    assert rig.forwarded == [(s(k), LAW["lqr"](k), "lqr") for k in range(300)]


def test_future_commands_are_rejected_and_cannot_block_a_switch() -> None:
    rig = Rig()
    for k in range(3):
        rig.step(k, NAMES)
    rig.mux.on_command("lqr", s(2) + MAX_ADVANCE_NS + 1, 1.0)
    rig.mux.on_command("pid", 2**62, 1.0)
    assert rig.rejected(Reason.FUTURE) == 2
    rig.mux.on_command("pi", s(2) + MAX_ADVANCE_NS, 1.0)  # at the bound: waits, not FUTURE
    assert rig.rejected(Reason.FUTURE) == 2
    rig.mux.on_sample(2**62, 0.0)  # nor does a far-future sample move the mux's clock
    assert rig.mux.sample_rejects.counts[Reason.FUTURE] == 1
    assert rig.mux.diagnostics()["rejected_samples_future"] == 1
    rig.mux.request_switch("pid")
    rig.step(3, NAMES)
    assert rig.announced == ["pid"] and rig.mux.active == rig.mux.selected == "pid"
    assert rig.forwarded[-1] == (s(3), LAW["pid"](3), "pid")
    rig.step(4, NAMES)
    assert rig.forwarded[-1] == (s(4), LAW["pid"](4), "pid")
    assert rig.mux.diagnostics()["plant_clock_ns"] == s(4)


def test_a_second_different_command_for_a_stamp_is_a_conflict_and_the_first_wins() -> None:
    rig = Rig()
    rig.sample(0)
    rig.cmd("lqr", 0, 1.0)
    rig.cmd("lqr", 0, 2.0)
    assert rig.rejected(Reason.CONFLICT) == 1 and rig.forwarded == [(0, 1.0, "lqr")]
    rig.cmd("lqr", 0, 1.0)  # the first one again is a re-send
    assert rig.forwarded == [(0, 1.0, "lqr")] * 2 and rig.rejected(Reason.CONFLICT) == 1
    rig.cmd("pid", 0, 3.0)
    rig.cmd("pid", 0, -3.0)  # a conflict on a standby channel counts too
    assert rig.rejected(Reason.CONFLICT) == 2
    assert rig.mux.by_channel == {"lqr": 1, "pid": 1, "pi": 0}
    assert rig.mux.channels["pid"].commands[0] == 3.0  # pid's first one was kept


def test_a_conflict_between_waiting_commands_is_refused_and_the_first_wins() -> None:
    rig = Rig()
    rig.sample(0)
    rig.cmd("lqr", 1, 1.0)  # both overtake sample 1
    rig.cmd("lqr", 1, 2.0)
    rig.sample(1)
    assert rig.forwarded == [(s(1), 1.0, "lqr")]
    assert rig.rejected(Reason.CONFLICT) == 1


def test_a_re_sent_sample_with_a_different_applied_force_is_a_sample_conflict() -> None:
    rig = Rig()
    rig.step(0, NAMES, effort=1.5)
    rig.sample(0, 1.5)  # the plant re-sends it: fine
    rig.sample(0, math.nan)  # no effort: nothing to compare
    assert rig.mux.sample_rejects.total == 0
    rig.sample(0, -4.0)  # someone else's sample with our stamp
    assert rig.mux.sample_rejects.counts[Reason.CONFLICT] == 1
    assert rig.mux.diagnostics()["rejected_samples_conflict"] == 1
    assert rig.mux.rejects.total == 0 and rig.forwarded == [(0, 1.0, "lqr")]


@pytest.mark.parametrize("force, reason", [
    (math.nan, Reason.NONFINITE), (math.inf, Reason.NONFINITE), (-math.inf, Reason.NONFINITE),
    (50.5, Reason.IMPLAUSIBLE), (-1e300, Reason.IMPLAUSIBLE),
])
def test_non_finite_and_out_of_limit_commands_are_rejected(force: float,
                                                           reason: Reason) -> None:
    rig = Rig(command_limit=50.0)
    rig.sample(0)
    rig.cmd("lqr", 0, force)
    assert rig.rejected(reason) == 1 and rig.mux.rejects.total == 1
    assert rig.forwarded == [] and rig.mux.channels["lqr"].commands == {}
    rig.cmd("lqr", 0, -50.0)  # the bound itself is a command; the rejected one left no trace
    assert rig.forwarded == [(0, -50.0, "lqr")] and rig.rejected(Reason.CONFLICT) == 0
    assert rig.mux.diagnostics()["from_lqr_rejected"] == 1


# ---------------------------------------------------------------------------- switching
def test_a_switch_takes_effect_at_the_next_real_sample_and_is_announced() -> None:
    rig = Rig()
    for k in range(3):
        rig.step(k, NAMES)
    rig.mux.request_switch("pid")
    assert rig.announced == [] and rig.mux.diagnostics()["switch_pending"] == "pid"
    rig.cmd("pi", 2)  # a late answer to an old sample is not the next sample
    rig.cmd("lqr", 1)
    assert rig.mux.active == "lqr" and rig.announced == []
    rig.step(3, ["lqr"])  # the next sample; the outgoing controller answers it first
    assert rig.announced == ["pid"] and rig.mux.switches == 1
    assert rig.stamps()[-1] == s(2)  # pid's answer is awaited
    rig.cmd("pid", 3)
    assert rig.forwarded[-1] == (s(3), LAW["pid"](3), "pid")
    rig.step(4, ["pid", "lqr"])
    assert rig.forwarded[3:] == [(s(3), -6.5, "pid"), (s(4), -8.5, "pid")]
    assert ("info", "switched lqr -> pid at t=0.015 s") in rig.logs
    diag = rig.mux.diagnostics()
    assert diag["switch_pending"] == "" and diag["switches"] == 1
    assert diag["active"] == diag["selected"] == "pid"


def test_switching_to_the_active_one_is_nothing_and_none_forwards_nothing() -> None:
    rig = Rig()
    rig.step(0, NAMES)
    rig.mux.request_switch("lqr")
    rig.step(1, NAMES)
    assert rig.announced == [] and rig.mux.switches == 0
    rig.mux.request_switch("none")
    rig.step(2, NAMES)
    rig.step(3, NAMES)
    assert rig.announced == ["none"] and rig.stamps() == [0, s(1)]
    rig.wall.t += 10.0
    rig.mux.watch()  # no active controller: nothing is stale
    assert rig.mux.fallbacks == 0
    rig.mux.request_switch("pi")
    rig.step(4, NAMES)
    assert rig.announced == ["none", "pi"] and rig.forwarded[-1] == (s(4), 112.0, "pi")


def test_blend_is_a_linear_ramp_over_blend_time() -> None:
    rig = Rig(blend_time=0.1)
    j = 4
    for k in range(j):
        rig.step(k, NAMES)
    rig.mux.request_switch("pid")
    for k in range(j, j + 30):
        rig.step(k, ["pid", "lqr"] if k % 2 else ["lqr", "pid"])  # either may come first
    assert rig.stamps() == [s(k) for k in range(j + 30)]  # each exactly once
    for k in range(j, j + 30):
        _, force, who = rig.forwarded[k]
        alpha = (k - j) * 0.005 / 0.1  # plant time since the switch over blend_time
        expected = ((1 - alpha) * LAW["lqr"](k) + alpha * LAW["pid"](k) if alpha < 1
                    else LAW["pid"](k))
        assert force == pytest.approx(expected, rel=1e-12, abs=1e-12), k
        assert who == "pid"
    assert rig.forwarded[j][1] == LAW["lqr"](j)  # alpha 0: the outgoing command exactly
    # k = j + 10: alpha = 0.5, lqr 15, pid -28.5
    assert rig.forwarded[j + 10][1] == pytest.approx(0.5 * 15.0 + 0.5 * -28.5)


def test_blend_waits_for_the_outgoing_controller_then_times_out_without_it() -> None:
    rig = Rig(blend_time=0.1, command_timeout=0.1)
    for k in range(4):
        rig.step(k, NAMES)
    rig.mux.request_switch("pid")
    rig.step(4, ["pid", "lqr"])
    rig.step(5, ["pid"])  # lqr has gone: the blend for 5 needs its command
    assert rig.stamps()[-1] == s(4)
    rig.wall.t += 0.05
    rig.mux.watch()
    assert rig.stamps()[-1] == s(4)  # not late yet
    rig.wall.t += 0.06  # 0.11 s since pid answered sample 5
    rig.mux.watch()
    assert rig.forwarded[-1] == (s(5), LAW["pid"](5), "pid")  # the incoming one alone
    rig.step(6, ["pid"])
    assert rig.forwarded[-1] == (s(6), LAW["pid"](6), "pid")  # and no blend any more
    assert rig.mux.fallbacks == 0


def test_blend_of_a_sample_before_the_switch_stays_between_the_two_commands() -> None:
    rig = Rig(blend_time=0.1)
    rig.step(0, NAMES)
    rig.step(1, [])
    rig.step(2, [])
    rig.cmd("pid", 1, 20.0)  # lqr is slower than pid by more than a sample
    rig.mux.request_switch("pid")
    rig.cmd("pid", 2, 30.0)  # the next sample: the switch happens at stamp 2
    rig.cmd("lqr", 1, 10.0)  # sample 1 (before the switch) can now be forwarded
    stamp, force, _ = rig.forwarded[-1]
    assert stamp == s(1)
    assert 10.0 <= force <= 20.0  # got 1.05 * 10 - 0.05 * 20 = 9.5


def test_switch_jump_is_the_step_between_the_applied_forces() -> None:
    """The plant applies the forwarded force of sample k over (k, k+1] and reports it in
    sample k+1's effort; the jump is |first force of the new one - last of the old one|."""
    rig = Rig()
    applied = 0.0
    for k in range(8):
        if k == 5:
            rig.mux.request_switch("pi")
        rig.step(k, NAMES, effort=applied)
        applied = rig.forwarded[-1][1]
    # before the switch at 5: sample 5 carries lqr's force of 4 (5.0); after it, sample 6
    # carries pi's force of 5 (115.0)
    assert rig.mux.last_jump == pytest.approx(abs(115.0 - 5.0))
    assert rig.mux.diagnostics()["last_switch_jump_N"] == pytest.approx(110.0)


# ---------------------------------------------------------------------------- fallback
def _past_grace(rig: Rig, answer: list[str], upto: int) -> None:
    """Samples 0..upto-1, wall time beyond the start-up grace of the first command."""
    rig.step(0, answer)
    rig.wall.t += STARTUP_GRACE + 1.0
    for k in range(1, upto):
        rig.step(k, answer)


def test_fallback_while_the_active_one_is_stale_and_back_when_it_answers() -> None:
    rig = Rig(command_timeout=0.1)
    _past_grace(rig, NAMES, 3)
    lqr_last = rig.wall.t  # lqr answered sample 2 at this wall time
    rig.step(3, ["pid", "pi"])  # lqr is silent from here
    rig.mux.watch()
    assert rig.mux.selected == "lqr" and rig.stamps()[-1] == s(2)  # sample 3 waits for lqr
    rig.wall.t = lqr_last + 0.09
    rig.mux.watch()
    assert rig.mux.selected == "lqr" and rig.announced == []
    rig.wall.t = lqr_last + 0.11  # beyond command_timeout
    rig.mux.watch()
    assert rig.mux.selected == "pid" and rig.mux.active == "lqr" and rig.mux.fallbacks == 1
    assert rig.announced == ["pid"]
    assert rig.forwarded[-1] == (s(3), LAW["pid"](3), "pid")  # the waiting sample, at once
    assert [lv for lv, text in rig.logs if "'lqr' is stale" in text] == ["error"]
    rig.mux.watch()
    assert rig.mux.fallbacks == 1 and rig.announced == ["pid"]  # once
    diag = rig.mux.diagnostics()
    assert diag["fallback_engaged"] is True and diag["selected"] == "pid"
    for k in (4, 5):
        rig.step(k, ["pid", "pi"])
        rig.mux.watch()
    assert rig.forwarded[-2:] == [(s(4), -8.5, "pid"), (s(5), -10.5, "pid")]
    rig.cmd("lqr", 4)  # lqr answers, but not the newest sample: not yet back
    rig.mux.watch()
    assert rig.mux.selected == "pid"
    rig.cmd("lqr", 5)  # now it answers the newest one
    rig.mux.watch()
    assert rig.mux.selected == "lqr" and rig.announced == ["pid", "lqr"]
    assert any(lv == "info" and "answering again" in text for lv, text in rig.logs)
    rig.step(6, NAMES)
    assert rig.forwarded[-1] == (s(6), 7.0, "lqr")
    assert rig.mux.diagnostics()["fallback_engaged"] is False
    assert rig.stamps() == [s(k) for k in range(7)]  # every sample exactly once


def test_rejected_commands_do_not_keep_the_active_one_alive() -> None:
    rig = Rig(command_timeout=0.1)
    _past_grace(rig, NAMES, 3)
    rig.wall.t += 0.005
    rig.sample(3)
    rig.cmd("pid", 3)
    rig.cmd("lqr", 3, math.nan)
    rig.wall.t += 0.2
    rig.cmd("lqr", 3, math.inf)  # only rejected commands for 0.2 s
    rig.mux.watch()
    assert rig.mux.selected == "pid" and rig.forwarded[-1] == (s(3), -6.5, "pid")


def test_no_fallback_while_the_loop_waits() -> None:
    """Stale means others answered newer samples: a paused plant makes no one stale."""
    rig = Rig(command_timeout=0.1)
    _past_grace(rig, NAMES, 5)
    rig.wall.t += 30.0
    rig.mux.watch()
    assert rig.mux.selected == "lqr" and rig.mux.fallbacks == 0


def test_no_fallback_when_the_fallback_is_the_active_one() -> None:
    rig = Rig(active="pid", fallback="pid")
    _past_grace(rig, ["lqr"], 3)
    rig.wall.t += 5.0
    rig.mux.watch()
    assert rig.mux.selected == "pid" and rig.mux.fallbacks == 0 and rig.forwarded == []


def test_startup_grace_before_a_silent_active_one_is_stale() -> None:
    rig = Rig(command_timeout=0.1)
    for k in range(5):
        rig.step(k, ["pid"])  # lqr never answers; pid's first command at 100.005 s
    first = 100.005
    for t in (first + 1.0, first + STARTUP_GRACE - 0.01, first + STARTUP_GRACE + 0.05):
        rig.wall.t = t
        rig.mux.watch()
        assert rig.mux.selected == "lqr", t
    rig.wall.t = first + STARTUP_GRACE + 0.15  # grace, then command_timeout
    rig.mux.watch()
    assert rig.mux.selected == "pid" and rig.forwarded == [(s(4), -8.5, "pid")]


def test_a_switch_gives_the_new_controller_command_timeout_to_answer() -> None:
    rig = Rig(command_timeout=0.1)
    _past_grace(rig, ["lqr", "pid"], 3)
    rig.mux.request_switch("pi")  # pi is not running
    rig.step(3, ["lqr", "pid"])
    switched = rig.wall.t
    assert rig.announced == ["pi"]
    rig.wall.t = switched + 0.05
    rig.mux.watch()
    assert rig.mux.selected == "pi"
    rig.wall.t = switched + 0.15
    rig.mux.watch()
    assert rig.mux.selected == "pid" and rig.announced == ["pi", "pid"]
    assert rig.forwarded[-1] == (s(3), -6.5, "pid")


def test_recovery_forwards_the_active_ones_answer_to_the_newest_sample() -> None:
    rig = Rig(command_timeout=0.1)
    _past_grace(rig, NAMES, 3)
    rig.step(3, ["pid"])
    rig.wall.t += 0.2
    rig.mux.watch()
    assert rig.mux.selected == "pid" and rig.stamps()[-1] == s(3)
    rig.step(4, ["lqr"])  # lqr is back and answers sample 4 first; pid is gone too
    rig.mux.watch()
    assert rig.mux.selected == "lqr"
    rig.wall.t += 0.2
    rig.mux.watch()
    assert rig.forwarded[-1] == (s(4), LAW["lqr"](4), "lqr")


# ---------------------------------------------------------------------------- restarts
def _bogus_first_sample(rig: Rig) -> None:
    """A stranger's sample far ahead comes first; every controller answers it."""
    bogus = (2**31 - 1) * 1_000_000_000  # the latest stamp a builtin_interfaces/Time holds
    rig.mux.on_sample(bogus, 0.0)
    for name in NAMES:
        rig.mux.on_command(name, bogus, 0.0)


def _restarted_plant(rig: Rig) -> None:
    """A plant ran 100 samples, then restarted its clock at 0."""
    for k in range(100):
        rig.step(k, NAMES)


@pytest.mark.parametrize("before", [_bogus_first_sample, _restarted_plant])
def test_the_mux_follows_a_reanchored_plant_clock(before: Callable[[Rig], None]) -> None:
    rig = Rig()
    before(rig)
    for k in range(60):  # the real clock: rejected until the SampleClock re-anchors on it
        rig.step(k, [])
    assert rig.mux.samples.reanchors == 1
    for k in range(60, 70):  # the controllers re-anchored too, and answer
        rig.step(k, NAMES)
    assert rig.forwarded[-1] == (s(69), LAW["lqr"](69), "lqr")
