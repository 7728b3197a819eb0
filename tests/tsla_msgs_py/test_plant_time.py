"""Plant time from stamps in both modes: lockstep stamps are plant time already, realtime
stamps are system time and count from the first sample (values derived by hand)."""

from __future__ import annotations

from tsla_msgs_py.plant_time import (
    HELD_RESEND_S,
    SYSTEM_CLOCK_MIN_NS,
    PlantTime,
    on_system_clock,
    run_origin_ns,
    time_origin_ns,
)

REALTIME_START = 1_766_620_800_123_456_789  # 2025-12-25 00:00:00.123456789 UTC [ns]


def test_lockstep_stamps_are_their_own_plant_time_bit_for_bit() -> None:
    pt = PlantTime()
    for k in (0, 1, 7, 200, 12_345):
        stamp = round(k * 1e9 / 200)
        assert pt.since(stamp) == stamp
        assert pt.seconds(stamp) == stamp * 1e-9  # the controllers' t, as before
    assert pt.origin == 0
    late = PlantTime()  # a node that joins a lockstep run late still sees plant time
    assert late.seconds(5_000_000_000) == 5.0 and late.origin == 0


def test_realtime_stamps_count_from_the_first_sample() -> None:
    pt = PlantTime()
    assert pt.since(REALTIME_START) == 0
    assert pt.since(REALTIME_START + 1_500_000_000) == 1_500_000_000
    assert pt.seconds(REALTIME_START + 5_000_000) == 0.005
    pt.reset()
    assert pt.since(REALTIME_START + 10) == 0


def test_the_boundary_is_2001_on_the_system_clock() -> None:
    assert SYSTEM_CLOCK_MIN_NS == 1_000_000_000_000_000_000
    assert not on_system_clock(SYSTEM_CLOCK_MIN_NS - 1) and on_system_clock(SYSTEM_CLOCK_MIN_NS)
    assert time_origin_ns(31 * 365 * 86_400 * 10**9) == 0  # 31 years of plant time
    assert time_origin_ns(REALTIME_START) == REALTIME_START


RESEND = round(HELD_RESEND_S * 1e9)
TICK = 5_000_000  # 200 Hz
HELD = [REALTIME_START + i * (RESEND + 2_000_000) for i in range(4)]  # re-sends, 2 ms late
"""A realtime held start: sample 0 sent four times; the fourth is answered, and the clock
starts from it (:func:`tsla_plant.gates.clock_origin`): tick k at HELD[-1] + k ticks."""
RUN = [*HELD, *(HELD[-1] + k * TICK for k in range(1, 400))]


def test_a_held_start_counts_from_the_sample_the_clock_started_from() -> None:
    pt = PlantTime()
    assert [pt.since(s) for s in HELD] == [0, 0, 0, 0]  # each re-send is sample 0 again
    assert pt.holding
    assert pt.since(HELD[-1] + TICK) == TICK and not pt.holding
    assert pt.seconds(HELD[-1] + 200 * TICK) == 1.0
    assert pt.origin == HELD[-1]
    # once the clock runs, a gap of a re-send interval is a lost stretch, not a re-send
    assert pt.since(HELD[-1] + 200 * TICK + RESEND) == 200 * TICK + RESEND


def test_a_recorded_run_finds_the_same_origin_as_a_live_node() -> None:
    assert run_origin_ns(RUN) == HELD[-1]
    assert run_origin_ns(RUN[2:]) == HELD[-1]  # a recorder that joined late
    assert run_origin_ns(RUN[4:]) == RUN[4]  # joined after the start: its first sample
    assert run_origin_ns([0, 0, 5_000_000, 10_000_000]) == 0  # lockstep: plant time
    assert run_origin_ns([]) == 0


def test_a_free_start_counts_from_its_first_tick() -> None:
    pt = PlantTime()
    assert pt.since(REALTIME_START) == 0
    assert pt.since(REALTIME_START + TICK) == TICK and not pt.holding
