"""The realtime pacer and the start gate on fake clocks and a fake graph (no ROS, no sleep).

Periods and times are binary fractions (0.25 s, 0.125 s ...), so every deadline is exact
in floating point and the expected wake-ups, misses and skipped slots are computed by hand
from ``t0 + k * period``. (``test_plant_loop.py`` covers the gates inside the plant loop.)
"""

from __future__ import annotations

import pytest

from tsla_plant.gates import GateAction, LockstepGate, RealtimePacer, StartGate, fifo_priority

P = 0.25  # pacer period [s]


class FakeTime:
    """A clock that moves only when slept on, or when the test moves it [s]."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = t
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        assert dt > 0, "the pacer never sleeps a non-positive time"
        self.sleeps.append(dt)
        self.t += dt


def pacer(t0: float = 10.0) -> tuple[RealtimePacer, FakeTime]:
    clock = FakeTime(t0)
    p = RealtimePacer(P, clock, clock.sleep)
    p.start(t0)
    return p, clock


# ---------------------------------------------------------------------------- pacer
def test_pacer_wakes_exactly_on_the_absolute_grid() -> None:
    p, clock = pacer(10.0)
    wakes = [p.wait() for _ in range(8)]
    assert wakes == [10.0 + k * P for k in range(1, 9)]
    assert clock.sleeps == [P] * 8  # one sleep per tick, of the time left
    assert (p.misses, p.skipped, p.k) == (0, 0, 8)


def test_pacer_sleeps_only_what_is_left_after_the_work() -> None:
    p, clock = pacer(0.0)
    p.wait()  # wakes at 0.25
    clock.t += 0.125  # the tick's work took half a period
    assert p.wait() == 0.5 and clock.sleeps[-1] == 0.125
    clock.t += 0.1875
    assert p.wait() == 0.75 and clock.sleeps[-1] == 0.0625
    assert p.misses == 0


def test_pacer_late_by_less_than_a_period_does_not_sleep_and_keeps_the_grid() -> None:
    p, clock = pacer(0.0)
    clock.t = 0.375  # tick 1 (deadline 0.25) is half a period late
    assert p.wait() == 0.375 and clock.sleeps == []  # no sleep, no spin
    assert p.misses == 0
    assert p.wait() == 0.5  # tick 2 keeps its deadline


def test_pacer_late_by_exactly_one_period_is_not_a_miss() -> None:
    p, clock = pacer(0.0)
    clock.t = 0.5  # deadline 0.25, late 0.25: "more than one period" it is not
    assert p.wait() == 0.5 and p.misses == 0 and p.skipped == 0
    assert p.wait() == 0.5 and clock.sleeps == []  # deadline 2 is now: no sleep
    assert p.wait() == 0.75


@pytest.mark.parametrize("late_periods, skipped", [(1.5, 1), (2.0, 2), (3.75, 3), (10.0, 10)])
def test_pacer_a_late_tick_counts_one_miss_and_skips_the_slots_it_missed(
        late_periods: float, skipped: int) -> None:
    p, clock = pacer(0.0)
    assert p.wait() == P
    clock.t = 2 * P + late_periods * P  # tick 2 (deadline 0.5) wakes this late
    assert p.wait() == clock.t
    assert p.misses == 1 and p.skipped == skipped
    # the next deadline is slot 2 + skipped + 1
    assert p.wait() == (3 + skipped) * P
    assert p.misses == 1


def test_pacer_misses_accumulate_and_start_resets_the_grid_only() -> None:
    p, clock = pacer(0.0)
    clock.t = 1.0  # deadline 0.25: 3 periods late
    p.wait()
    clock.t = 3.0  # next deadline (slot 5) 1.25: 7 periods late
    p.wait()
    assert (p.misses, p.skipped) == (2, 3 + 7)
    p.start(100.0)  # a new grid at 100 s (counters are totals)
    clock.t = 100.0
    assert [p.wait(), p.wait()] == [100.25, 100.5]
    assert (p.misses, p.skipped, p.k) == (2, 10, 2)


def test_pacer_defaults_to_real_time() -> None:
    """With no clock given it sleeps for real: order and count, never tight timing."""
    import time

    p = RealtimePacer(0.002)
    t0 = time.monotonic()
    p.start(t0)
    wakes = [p.wait() for _ in range(5)]
    assert wakes == sorted(wakes)
    assert wakes[-1] >= t0 + 5 * 0.002 - 1e-6  # never before its deadline
    assert p.k >= 5


# ---------------------------------------------------------------------------- start gate
class FakeGraph:
    """``() -> (joint_states subscribers, cmd_force publishers)``, set by the test."""

    def __init__(self, subs: int = 0, cmd_pubs: int = 0) -> None:
        self.subs, self.cmd_pubs = subs, cmd_pubs
        self.asked = 0

    def __call__(self) -> tuple[int, int]:
        self.asked += 1
        return self.subs, self.cmd_pubs


def test_realtime_without_requirements_starts_after_start_delay() -> None:
    graph = FakeGraph()
    gate = StartGate(False, graph, start_delay=0.5)
    assert not gate.ready(10.0)  # the delay counts from the first look
    assert not gate.ready(10.25)
    assert gate.ready(10.5) and gate.ready(11.0)
    assert not gate.armed
    assert StartGate(False, FakeGraph()).ready(0.0)  # no delay: at once


def test_realtime_min_subscribers_needs_them_and_a_command_publisher() -> None:
    graph = FakeGraph()
    gate = StartGate(False, graph, min_subscribers=2, start_delay=0.25)
    assert gate.armed  # min_subscribers > 0: sample 0 is held until answered
    for subs, pubs in ((0, 0), (1, 1), (2, 0), (5, 0)):
        graph.subs, graph.cmd_pubs = subs, pubs
        assert not gate.ready(100.0), (subs, pubs)
    graph.subs, graph.cmd_pubs = 2, 1
    assert not gate.ready(1.0) and gate.ready(1.25)
    graph.subs = 1  # one left: not ready, and the delay starts again
    assert not gate.ready(1.5)
    graph.subs = 3
    assert not gate.ready(2.0) and not gate.ready(2.125) and gate.ready(2.25)


def test_lockstep_needs_one_subscriber_and_a_command_publisher() -> None:
    graph = FakeGraph(subs=1, cmd_pubs=0)
    gate = StartGate(True, graph)
    assert not gate.ready(0.0)
    graph.cmd_pubs = 1
    assert gate.ready(0.0)
    graph.subs = 0
    assert not gate.ready(1.0)
    assert not gate.armed  # lockstep alone is not an armed (realtime) start


def test_hold_start_holds_the_clock_whatever_the_graph() -> None:
    graph = FakeGraph(subs=9, cmd_pubs=9)
    gate = StartGate(False, graph, start_delay=0.5, hold_start=True)
    assert gate.armed  # a held start is an armed start
    assert not any(gate.ready(t) for t in (0.0, 1.0, 1e6))
    assert graph.asked == 0  # the graph is not even asked
    gate.configure(0, 0.5, hold_start=False)  # released live
    assert not gate.ready(2.0) and gate.ready(2.5)  # the delay counts from the release
    gate.configure(0, 0.5, hold_start=True)  # held again (before the clock started)
    assert not gate.ready(3.0) and gate.ready_since is None
    gate.configure(0, 0.5, hold_start=False)
    assert not gate.ready(4.0) and gate.ready(4.5)  # a fresh delay, not the old one


def test_armed_start() -> None:
    graph = FakeGraph()
    assert StartGate(False, graph, hold_until_command=True).armed
    assert not StartGate(False, graph).armed
    gate = StartGate(False, graph)
    gate.configure(1, 0.0, hold_start=False)  # min_subscribers set live
    assert gate.armed


def test_configure_changes_requirements_live() -> None:
    graph = FakeGraph(subs=1, cmd_pubs=1)
    gate = StartGate(False, graph, min_subscribers=3, start_delay=0.0)
    assert not gate.ready(0.0)
    gate.configure(1, 0.0, hold_start=False)
    assert gate.ready(0.0)


# ---------------------------------------------------------------------------- lockstep gate
def test_lockstep_gate_resend_waits_for_the_longer_of_timeout_and_resend() -> None:
    gate = LockstepGate(timeout=8.0, sync_disturbance=False, resend=5.0)
    # nobody answered yet: the timeout (8 s) is longer than the re-send time (5 s)
    assert gate.overdue(107.75, 100.0, answered_before=False) is GateAction.WAIT
    assert gate.overdue(108.0, 100.0, answered_before=False) is GateAction.RESEND
    short = LockstepGate(timeout=0.5, sync_disturbance=False, resend=2.0)
    assert short.overdue(1.0, 0.0, answered_before=False) is GateAction.WAIT
    assert short.overdue(1.0, 0.0, answered_before=True) is GateAction.ADVANCE
    assert short.overdue(2.0, 0.0, answered_before=False) is GateAction.RESEND
    assert (gate.retries, gate.timeouts, short.retries, short.timeouts) == (1, 0, 1, 1)


# ---------------------------------------------------------------------------- fifo_priority
def test_fifo_priority_asks_the_kernel_for_the_calling_thread_only() -> None:
    import os

    calls: list[tuple[int, int, int]] = []

    def setter(pid: int, policy: int, param: object) -> None:
        calls.append((pid, policy, param.sched_priority))  # type: ignore[attr-defined]

    assert fifo_priority(50, setter) is None
    # pid 0: the calling thread (Linux); reset on fork: no child inherits a realtime policy
    assert calls == [(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, 50)]
    assert fifo_priority(0, setter) is None and len(calls) == 1  # 0: left alone


def test_a_refused_fifo_priority_says_why_and_what_to_do() -> None:
    def refuse(pid: int, policy: int, param: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    why = fifo_priority(80, refuse)
    assert why is not None
    assert "realtime_priority=80" in why and "Operation not permitted" in why
    assert "CAP_SYS_NICE" in why and "realtime_priority:=0" in why


def test_fifo_priority_changes_this_thread_and_not_the_others() -> None:
    """On the real kernel, where permitted: a thread that asks gets SCHED_FIFO; the main
    thread keeps its policy (the plant's executor thread stays normal)."""
    import os
    import subprocess
    import sys
    import threading

    seen: dict[str, object] = {}

    def body() -> None:
        seen["refused"] = fifo_priority(10)
        seen["policy"] = os.sched_getscheduler(0)
        child = subprocess.run([sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
                               capture_output=True, text=True, check=True)
        seen["child"] = int(child.stdout)

    t = threading.Thread(target=body)
    t.start()
    t.join()
    if seen["refused"] is not None:
        pytest.skip(f"not permitted here: {seen['refused']}")
    assert seen["policy"] & ~os.SCHED_RESET_ON_FORK == os.SCHED_FIFO
    assert seen["child"] == os.SCHED_OTHER  # a process it starts is normal again
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
