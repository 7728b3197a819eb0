"""The input checks of every node, on duck-typed messages (no DDS): shape, finiteness,
plausibility, the plant's clock as a consumer follows it, and the rejection counters.

Expected values are derived by hand from the rules in the module docstring; no output of
the code under test is used as a reference.
"""

from __future__ import annotations

import math
import re
from types import SimpleNamespace
from typing import Any

import pytest

from tsla_msgs_py.inputs import (
    LIMITS,
    MAX_ADVANCE_NS,
    NS_PER_S,
    Limits,
    Reason,
    RecentStamps,
    RejectLog,
    SampleClock,
    read_disturbance,
    read_force,
    read_joint_state,
    stamp_ns,
)


def stamp(sec: Any = 12, nanosec: Any = 345_000_000) -> SimpleNamespace:
    return SimpleNamespace(sec=sec, nanosec=nanosec)


def joint_state(name: Any = ("cart", "pole"), position: Any = (0.25, 3.0),
                velocity: Any = (-0.5, 0.125), effort: Any = (7.5, 0.0),
                sec: Any = 12, nanosec: Any = 345_000_000) -> SimpleNamespace:
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(sec, nanosec)), name=name,
                           position=position, velocity=velocity, effort=effort)


def wrench(force: Any = 2.5, torque: Any = -0.75, sec: Any = 3,
           nanosec: Any = 5_000_000) -> SimpleNamespace:
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(sec, nanosec)),
                           wrench=SimpleNamespace(force=SimpleNamespace(x=force),
                                                  torque=SimpleNamespace(z=torque)))


T_NS = 12 * NS_PER_S + 345_000_000  # the stamp of the default joint_state() [ns]


# ---------------------------------------------------------------------------- stamps
def test_stamp_ns_is_seconds_times_1e9_plus_nanoseconds() -> None:
    assert stamp_ns(joint_state()) == 12_345_000_000
    assert stamp_ns(joint_state(sec=0, nanosec=1)) == 1
    assert stamp_ns(joint_state(sec=0, nanosec=0)) == 0
    # 2**31 - 1 s (the int32 maximum of builtin_interfaces/Time), exact as an integer
    assert stamp_ns(joint_state(sec=2**31 - 1, nanosec=999_999_999)) == 2**31 * NS_PER_S - 1


# ---------------------------------------------------------------------------- joint_states
def test_joint_state_values_in_the_documented_order() -> None:
    assert read_joint_state(joint_state()) == (T_NS, 0.25, -0.5, 3.0, 0.125, 7.5)


def test_joint_state_swapped_names_are_looked_up_by_name() -> None:
    got = read_joint_state(joint_state(name=["pole", "cart"], position=[3.0, 0.25],
                                       velocity=[0.125, -0.5], effort=[0.0, 7.5]))
    assert got == (T_NS, 0.25, -0.5, 3.0, 0.125, 7.5)


def test_joint_state_extra_joints_are_ignored() -> None:
    got = read_joint_state(joint_state(name=["wheel", "pole", "lamp", "cart"],
                                       position=[9.0, 3.0, 8.0, 0.25],
                                       velocity=[9.0, 0.125, 8.0, -0.5],
                                       effort=[9.0, 0.0, 8.0, 7.5]))
    assert got == (T_NS, 0.25, -0.5, 3.0, 0.125, 7.5)


@pytest.mark.parametrize("name", [["cart"], ["pole", "pole"], ["cart", "hinge"], [], None, 5])
def test_joint_state_without_both_joints_is_malformed(name: Any) -> None:
    assert read_joint_state(joint_state(name=name)) is Reason.MALFORMED


@pytest.mark.parametrize("field, value", [
    ("position", [0.25]), ("velocity", [-0.5]), ("position", []), ("velocity", None),
])
def test_joint_state_too_few_values_is_malformed(field: str, value: Any) -> None:
    assert read_joint_state(joint_state(**{field: value})) is Reason.MALFORMED


def test_joint_state_joint_index_beyond_the_arrays_is_malformed() -> None:
    # three names, the cart third, but only two positions and velocities
    msg = joint_state(name=["pole", "x", "cart"], position=[3.0, 0.0], velocity=[0.0, 0.0])
    assert read_joint_state(msg) is Reason.MALFORMED


@pytest.mark.parametrize("kwargs", [
    {"position": ["a", 3.0]}, {"velocity": [0.0, None]}, {"position": [0.0, [1.0]]},
    {"effort": ["newtons"]}, {"sec": "noon"}, {"nanosec": None},
])
def test_joint_state_non_numeric_is_malformed(kwargs: dict[str, Any]) -> None:
    assert read_joint_state(joint_state(**kwargs)) is Reason.MALFORMED


def test_bytes_of_a_subclass_are_neither_a_raw_sample_nor_a_message() -> None:
    class Tagged(bytes):
        pass

    data = Tagged(b"\x00\x01" * 40)
    assert read_joint_state(data) is Reason.MALFORMED
    assert read_force(data) is Reason.MALFORMED
    assert read_disturbance(data) is Reason.MALFORMED


def test_joint_state_missing_fields_are_malformed() -> None:
    assert read_joint_state(SimpleNamespace(name=["cart", "pole"])) is Reason.MALFORMED
    assert read_joint_state(object()) is Reason.MALFORMED
    no_stamp = joint_state()
    no_stamp.header = SimpleNamespace()
    assert read_joint_state(no_stamp) is Reason.MALFORMED


@pytest.mark.parametrize("kwargs", [
    {"position": [math.nan, 3.0]}, {"position": [0.0, math.inf]},
    {"velocity": [-math.inf, 0.0]}, {"velocity": [0.0, math.nan]},
    {"effort": [math.inf, 0.0]}, {"effort": [-math.inf]},
])
def test_joint_state_non_finite_is_refused(kwargs: dict[str, Any]) -> None:
    assert read_joint_state(joint_state(**kwargs)) is Reason.NONFINITE


def test_joint_state_effort_absent_or_nan_reads_as_nan() -> None:
    for effort in ([], (), [math.nan, 0.0]):
        got = read_joint_state(joint_state(effort=effort))
        assert not isinstance(got, Reason)
        assert got[:5] == (T_NS, 0.25, -0.5, 3.0, 0.125) and math.isnan(got[5])
    # names swapped: the cart is index 1, and a single effort is the pole's: absent
    got = read_joint_state(joint_state(name=["pole", "cart"], position=[3.0, 0.25],
                                       velocity=[0.125, -0.5], effort=[4.0]))
    assert not isinstance(got, Reason) and math.isnan(got[5])


def test_joint_state_plausibility_bounds_are_inclusive() -> None:
    lim = Limits(position=10.0, velocity=20.0, force=30.0)
    at = joint_state(position=[-10.0, 10.0], velocity=[20.0, -20.0], effort=[-30.0])
    assert read_joint_state(at, lim) == (T_NS, -10.0, 20.0, 10.0, -20.0, -30.0)
    above = math.nextafter
    for kwargs in ({"position": [above(10.0, 11.0), 0.0]},
                   {"position": [0.0, above(-10.0, -11.0)]},
                   {"velocity": [above(20.0, 21.0), 0.0]},
                   {"velocity": [0.0, -21.0]},
                   {"effort": [30.5, 0.0]}):
        assert read_joint_state(joint_state(**kwargs), lim) is Reason.IMPLAUSIBLE, kwargs


def test_joint_state_default_limits_refuse_only_the_absurd() -> None:
    assert not isinstance(read_joint_state(joint_state(velocity=[9e6, -9e6])), Reason)
    assert read_joint_state(joint_state(position=[1e300, 3.0])) is Reason.IMPLAUSIBLE
    assert read_joint_state(joint_state(velocity=[0.0, 1.1e7])) is Reason.IMPLAUSIBLE
    assert read_joint_state(joint_state(effort=[2e6])) is Reason.IMPLAUSIBLE


@pytest.mark.parametrize("sec, nanosec", [(-1, 0), (0, -1), (-5, 999_999_999)])
def test_joint_state_negative_stamp_is_implausible(sec: int, nanosec: int) -> None:
    assert read_joint_state(joint_state(sec=sec, nanosec=nanosec)) is Reason.IMPLAUSIBLE


def test_joint_state_stamp_zero_is_valid() -> None:
    got = read_joint_state(joint_state(sec=0, nanosec=0))
    assert not isinstance(got, Reason) and got[0] == 0


# ---------------------------------------------------------------------------- commands
def test_force_reads_stamp_and_force() -> None:
    assert read_force(wrench()) == (3 * NS_PER_S + 5_000_000, 2.5)
    assert read_force(wrench(force=-1e6)) == (3_005_000_000, -1e6)  # the bound is inclusive


def test_force_refusals_per_reason() -> None:
    assert read_force(wrench(force=math.nan)) is Reason.NONFINITE
    assert read_force(wrench(force=-math.inf)) is Reason.NONFINITE
    assert read_force(wrench(force=1e300)) is Reason.IMPLAUSIBLE
    assert read_force(wrench(force=math.nextafter(LIMITS.force, math.inf))) is \
        Reason.IMPLAUSIBLE
    assert read_force(wrench(force=51.0), limit=50.0) is Reason.IMPLAUSIBLE
    assert read_force(wrench(force=-50.0), limit=50.0) == (3_005_000_000, -50.0)
    assert read_force(wrench(sec=-1)) is Reason.IMPLAUSIBLE
    assert read_force(wrench(force="strong")) is Reason.MALFORMED
    assert read_force(wrench(force=None)) is Reason.MALFORMED
    assert read_force(SimpleNamespace(header=wrench().header)) is Reason.MALFORMED
    assert read_force(SimpleNamespace(wrench=wrench().wrench)) is Reason.MALFORMED


@pytest.mark.parametrize("read, msg", [
    (read_joint_state, joint_state(sec=math.inf)),
    (read_force, wrench(sec=math.inf)),
    (read_disturbance, wrench(nanosec=-math.inf)),
])
def test_an_infinite_stamp_is_refused_not_raised(read: Any, msg: Any) -> None:
    """The module's contract: every reader returns the values or a Reason, never raises."""
    assert read(msg) is Reason.MALFORMED


def test_disturbance_reads_force_and_torque() -> None:
    assert read_disturbance(wrench()) == (3_005_000_000, 2.5, -0.75)
    lim = Limits(force=5.0, torque=1.0)
    assert read_disturbance(wrench(force=5.0, torque=-1.0), lim) == (3_005_000_000, 5.0, -1.0)


def test_disturbance_refusals_per_reason() -> None:
    lim = Limits(force=5.0, torque=1.0)
    assert read_disturbance(wrench(torque=math.nan)) is Reason.NONFINITE
    assert read_disturbance(wrench(force=math.inf)) is Reason.NONFINITE
    assert read_disturbance(wrench(force=5.5), lim) is Reason.IMPLAUSIBLE
    assert read_disturbance(wrench(torque=1.5), lim) is Reason.IMPLAUSIBLE
    assert read_disturbance(wrench(torque=2e4)) is Reason.IMPLAUSIBLE  # default 1e4 N m
    assert read_disturbance(wrench(nanosec=-1, sec=0)) is Reason.IMPLAUSIBLE
    assert read_disturbance(wrench(torque="twist")) is Reason.MALFORMED
    no_torque = wrench()
    no_torque.wrench = SimpleNamespace(force=SimpleNamespace(x=1.0))
    assert read_disturbance(no_torque) is Reason.MALFORMED


# ---------------------------------------------------------------------------- SampleClock
def test_sample_clock_anchors_on_the_first_stamp() -> None:
    for first in (0, 7, 2**62):
        clock = SampleClock()
        assert clock.last is None
        assert clock.judge(first) is None and clock.last == first


def test_sample_clock_accepts_advances_up_to_max_advance_and_repeats() -> None:
    clock = SampleClock(max_advance_ns=100)
    assert clock.judge(1000) is None
    assert clock.judge(1000) is None and clock.last == 1000  # a repeat
    assert clock.judge(1001) is None and clock.last == 1001
    assert clock.judge(1101) is None and clock.last == 1101  # exactly max_advance on
    assert clock.judge(1101 + 101) is Reason.FUTURE and clock.last == 1101  # not adopted
    assert clock.judge(1100) is Reason.STALE and clock.last == 1101
    assert clock.judge(0) is Reason.STALE and clock.last == 1101
    assert clock.reanchors == 0


def test_sample_clock_default_max_advance_is_an_hour() -> None:
    assert MAX_ADVANCE_NS == 3_600_000_000_000
    clock = SampleClock()
    clock.judge(5 * NS_PER_S)
    hour_on = 5 * NS_PER_S + 3600 * NS_PER_S
    assert clock.judge(hour_on) is None and clock.last == hour_on
    assert clock.judge(hour_on + 3600 * NS_PER_S + 1) is Reason.FUTURE
    assert clock.judge(2**62) is Reason.FUTURE and clock.last == hour_on


def test_sample_clock_never_adopts_a_single_outlier() -> None:
    clock = SampleClock(max_advance_ns=100, reanchor_after=5)
    clock.judge(1000)
    for i in range(1000):  # the same bogus stamp, over and over, between real samples
        assert clock.judge(10**18) is Reason.FUTURE
        assert clock.judge(1001 + i) is None
    for _ in range(1000):  # the same bogus stamp alone: a repeat does not advance the run
        assert clock.judge(10**18) is Reason.FUTURE
    assert clock.last == 2000 and clock.reanchors == 0


def test_sample_clock_reanchors_after_a_consistent_run() -> None:
    clock = SampleClock(max_advance_ns=10, reanchor_after=3)
    clock.judge(1000)
    # a restarted plant: 5, 6, 7 advance on each other; the third re-anchors (None)
    assert clock.judge(5) is Reason.STALE
    assert clock.judge(6) is Reason.STALE
    assert clock.judge(7) is None
    assert clock.last == 7 and clock.reanchors == 1
    assert clock.judge(8) is None and clock.judge(1000) is Reason.FUTURE
    # and back (a bogus first stamp, far ahead of the real run): FUTURE runs re-anchor too
    assert clock.judge(10**9) is Reason.FUTURE
    assert clock.judge(10**9 + 10) is Reason.FUTURE
    assert clock.judge(10**9 + 20) is None
    assert clock.last == 10**9 + 20 and clock.reanchors == 2


def test_sample_clock_inconsistent_rejections_never_reanchor() -> None:
    clock = SampleClock(max_advance_ns=10, reanchor_after=3)
    clock.judge(1000)
    for i in range(100):  # each older than the one before: no run builds up
        assert clock.judge(900 - i) is Reason.STALE
    for i in range(1, 100):  # each jumps 11 ns on the one before: beyond max_advance
        assert clock.judge(2000 + 11 * i) is Reason.FUTURE
    assert clock.last == 1000 and clock.reanchors == 0


def test_sample_clock_an_accepted_stamp_restarts_the_run() -> None:
    clock = SampleClock(max_advance_ns=10, reanchor_after=3)
    clock.judge(1000)
    assert clock.judge(5) is Reason.STALE and clock.judge(6) is Reason.STALE
    assert clock.judge(1001) is None  # the real clock: the run of 2 is forgotten
    assert clock.judge(7) is Reason.STALE  # 1
    assert clock.judge(8) is Reason.STALE  # 2
    assert clock.judge(9) is None  # 3: re-anchored
    assert clock.last == 9 and clock.reanchors == 1


# ---------------------------------------------------------------------------- RecentStamps
def test_recent_stamps_keeps_the_last_size_distinct_stamps() -> None:
    recent = RecentStamps(size=3)
    assert recent.newest == -1 and 0 not in recent
    for s in (10, 20, 30):
        recent.add(s)
    assert all(s in recent for s in (10, 20, 30)) and recent.newest == 30
    recent.add(40)
    assert 10 not in recent and all(s in recent for s in (20, 30, 40))
    recent.add(30)  # a repeat is not a new stamp: nothing evicted
    assert all(s in recent for s in (20, 30, 40)) and recent.newest == 40
    recent.add(50)
    recent.add(60)
    assert [s in recent for s in (20, 30, 40, 50, 60)] == [False, False, True, True, True]
    assert recent.newest == 60
    assert "40" not in recent  # membership is by value and type


def test_recent_stamps_default_window_holds_256_samples() -> None:
    recent = RecentStamps()
    for k in range(300):
        recent.add(k * 5_000_000)
    kept = [k for k in range(300) if k * 5_000_000 in recent]
    assert kept == list(range(300 - 256, 300))


# ---------------------------------------------------------------------------- RejectLog
def _parts(line: str) -> dict[str, int]:
    m = re.fullmatch(r"rejected (.+) in the last second: (.+) \(totals on diagnostics, "
                     r"rejected_\*\)", line)
    assert m, line
    return {p.split(" ", 1)[1]: int(p.split(" ", 1)[0]) for p in m.group(2).split(", ")}


def test_reject_log_counts_per_reason_and_diagnostics_keys() -> None:
    log = RejectLog("commands")
    assert log.total == 0
    keys = {"rejected_malformed", "rejected_nonfinite", "rejected_implausible",
            "rejected_stale", "rejected_future", "rejected_unknown_stamp",
            "rejected_conflict"}
    assert log.diagnostics() == dict.fromkeys(keys, 0)
    for reason in [Reason.STALE, Reason.STALE, Reason.FUTURE, Reason.CONFLICT]:
        log.reject(reason)
    assert log.total == 4
    assert log.diagnostics() == {**dict.fromkeys(keys, 0), "rejected_stale": 2,
                                 "rejected_future": 1, "rejected_conflict": 1}
    assert log.diagnostics("rejected_samples")["rejected_samples_stale"] == 2
    assert len(log.diagnostics("x")) == 7


def test_reject_log_line_at_most_once_a_period() -> None:
    log = RejectLog("controller commands", period=1.0)
    assert log.line(now=0.0) is None  # nothing rejected: nothing to say
    log.reject(Reason.STALE)
    log.reject(Reason.STALE)
    log.reject(Reason.NONFINITE)
    first = log.line(now=10.0)
    assert first is not None and first.startswith("rejected controller commands ")
    assert _parts(first) == {"stale": 2, "nonfinite": 1}
    log.reject(Reason.FUTURE)
    assert log.line(now=10.5) is None  # within the period: held back
    assert log.line(now=10.999) is None
    log.reject(Reason.FUTURE)
    second = log.line(now=11.0)
    assert second is not None and _parts(second) == {"future": 2}  # only since the last line
    assert log.line(now=20.0) is None  # nothing new
    log.reject(Reason.MALFORMED)
    third = log.line(now=20.1)  # quiet since 11.0: due at once
    assert third is not None and _parts(third) == {"malformed": 1}
    # the totals keep everything
    assert log.diagnostics()["rejected_stale"] == 2 and log.total == 6


def test_reject_log_period_is_configurable() -> None:
    log = RejectLog("x", period=5.0)
    log.reject(Reason.CONFLICT)
    assert log.line(now=0.0) is not None
    log.reject(Reason.CONFLICT)
    assert log.line(now=4.9) is None
    line = log.line(now=5.0)
    assert line is not None and _parts(line) == {"conflict": 1}
