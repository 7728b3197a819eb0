"""The plant's clocks, gates and watchdog without DDS: fake clocks, hand-derived times."""

from __future__ import annotations

import itertools
import math
import os
import threading

import numpy as np
import pytest

from tsla_plant import integrate
from tsla_plant.config import PlantConfig, PlantMode
from tsla_plant.dynamics import to_deviation
from tsla_plant.gates import (
    ARMED_RESEND,
    STARTUP_RESEND,
    GateAction,
    LockstepGate,
    RealtimePacer,
    StartGate,
    Watchdog,
)
from tsla_plant.loop import PlantLoop

TILT = (0.0, 0.0, math.pi - 0.05, 0.0)
K = np.array([-34.641, -20.726, 67.034, 13.088])


EPOCH_NS = 1_766_620_800 * 10**9
"""The fake system clock's reading at monotonic 0 (a realtime plant stamps on it)."""
PERIOD_NS = 5_000_000  # 200 Hz, the default rate


class FakeClock:
    """Monotonic time that moves only when slept on (and by ``tick`` per read)."""

    def __init__(self, t: float = 100.0, tick: float = 1e-6) -> None:
        self.t, self.tick = t, tick
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        self.t += self.tick
        return self.t

    def sleep(self, dt: float) -> None:
        self.sleeps.append(dt)
        self.t += max(dt, 0.0)


# ---------------------------------------------------------------------------- pacer
def test_pacer_wakes_on_absolute_deadlines() -> None:
    clock = FakeClock()
    pacer = RealtimePacer(0.005, clock, clock.sleep)
    t0 = clock()
    pacer.start(t0)
    wakes = [pacer.wait() for _ in range(50)]
    deadlines = t0 + 0.005 * np.arange(1, 51)
    assert np.all(np.array(wakes) >= deadlines)
    assert np.all(np.array(wakes) - deadlines < 1e-5)  # one sleep ends right at the deadline
    assert pacer.misses == 0 and pacer.skipped == 0
    # it only sleeps (a spin would hold the GIL): one sleep of about a period per tick
    assert len(clock.sleeps) == 50
    assert all(abs(s - 0.005) < 1e-4 for s in clock.sleeps[1:])


def test_pacer_late_tick_counts_one_miss_and_skips_the_missed_slots() -> None:
    clock = FakeClock()
    pacer = RealtimePacer(0.01, clock, clock.sleep)
    t0 = clock()
    pacer.start(t0)
    pacer.wait()
    clock.t = t0 + 0.01 * 2 + 0.035  # the thread was away: tick 2 is 3.5 periods late
    late = pacer.wait()
    assert pacer.misses == 1 and pacer.skipped == 3
    assert late > t0 + 0.02 + 0.035
    nxt = pacer.wait()  # back on the grid: slot 2 + 3 skipped + 1
    assert t0 + 0.06 <= nxt < t0 + 0.06 + 1e-5


def test_pacer_less_than_a_period_late_catches_up_without_a_miss() -> None:
    clock = FakeClock()
    pacer = RealtimePacer(0.01, clock, clock.sleep)
    t0 = clock()
    pacer.start(t0)
    clock.t = t0 + 0.018  # tick 1 is 0.8 periods late
    pacer.wait()
    assert pacer.misses == 0
    assert t0 + 0.02 <= pacer.wait() < t0 + 0.02 + 1e-5  # tick 2 keeps its deadline


# ---------------------------------------------------------------------------- watchdog
def test_watchdog_realtime_trips_once_then_recovers() -> None:
    wd = Watchdog(0.1, lockstep=False)
    assert wd.output(2.0, 0, wall=10.0, now_ns=0, now_wall=10.05) == (2.0, False)
    assert wd.output(2.0, 0, wall=10.0, now_ns=0, now_wall=10.11) == (0.0, True)
    assert wd.output(2.0, 0, wall=10.0, now_ns=0, now_wall=10.5) == (0.0, False)  # no re-trip
    assert wd.trips == 1 and wd.active
    assert wd.output(3.0, 5, wall=10.6, now_ns=0, now_wall=10.6) == (3.0, False)
    assert not wd.active


def test_watchdog_lockstep_counts_plant_time_and_ignores_the_start() -> None:
    wd = Watchdog(0.1, lockstep=True)
    assert wd.output(1.0, -1, 0.0, now_ns=0, now_wall=99.0) == (0.0, False)  # none yet: zero
    assert wd.trips == 0
    assert wd.output(1.0, 0, 0.0, now_ns=100_000_000, now_wall=1e9)[0] == 1.0  # 0.1 s: fresh
    assert wd.output(1.0, 0, 0.0, now_ns=105_000_000, now_wall=0.0) == (0.0, True)


def test_watchdog_off() -> None:
    wd = Watchdog(0.0, lockstep=False)
    assert wd.output(4.0, 0, wall=0.0, now_ns=0, now_wall=1e6) == (4.0, False)
    assert not wd.active


# ---------------------------------------------------------------------------- start gate
def test_start_gate_realtime_free_running_and_held() -> None:
    counts = [0, 0]
    gate = StartGate(False, lambda: (counts[0], counts[1]), min_subscribers=0,
                     start_delay=0.3)
    assert not gate.armed
    assert not gate.ready(1.0) and not gate.ready(1.29) and gate.ready(1.3)
    held = StartGate(False, lambda: (5, 1), hold_start=True)
    assert not held.ready(0.0) and not held.ready(100.0)
    held.configure(0, 0.0, hold_start=False)  # released (live)
    assert held.ready(100.0) and held.armed  # a held start is an armed start


def test_start_gate_lockstep_needs_a_subscriber_and_a_command_publisher() -> None:
    counts = [0, 0]
    gate = StartGate(True, lambda: (counts[0], counts[1]), min_subscribers=0, start_delay=0.5)
    assert not gate.ready(0.0)
    counts[0] = 1
    assert not gate.ready(1.0)  # no cmd_force publisher yet
    counts[1] = 1
    assert not gate.ready(2.0) and not gate.ready(2.4) and gate.ready(2.5)
    counts[0] = 0  # a subscriber left: the delay starts again once it is back
    assert not gate.ready(3.0)
    counts[0] = 1
    assert not gate.ready(3.1) and gate.ready(3.6)


# ---------------------------------------------------------------------------- lockstep gate
def test_lockstep_gate_rules() -> None:
    gate = LockstepGate(timeout=1.0, sync_disturbance=True)
    assert not gate.complete(5, 5, 4) and gate.complete(5, 5, 5)
    assert LockstepGate(1.0, sync_disturbance=False).complete(5, 5, -1)
    assert gate.overdue(10.9, 10.0, answered_before=True) is GateAction.WAIT
    assert gate.overdue(11.0, 10.0, answered_before=True) is GateAction.ADVANCE
    assert gate.overdue(10.0 + STARTUP_RESEND - 0.1, 10.0, False) is GateAction.WAIT
    assert gate.overdue(10.0 + STARTUP_RESEND, 10.0, False) is GateAction.RESEND
    assert (gate.timeouts, gate.retries) == (1, 1)


# ---------------------------------------------------------------------------- the whole loop
class Harness:
    """A PlantLoop with a fake clock; samples go to a list, the graph is always connected."""

    def __init__(self, **cfg: object) -> None:
        self.clock = FakeClock()
        self.samples: list[tuple[int, tuple[float, ...], float]] = []
        self.truth: list[tuple[float, ...]] = []  # the true state of every sample
        self.logs: list[tuple[str, str]] = []
        self.cfg = PlantConfig.from_flat({"start_delay": 0.0, **cfg})
        self.loop = PlantLoop(self.cfg, self._sample, lambda: (3, 1),
                              lambda lv, t: self.logs.append((lv, t)), self.clock,
                              self.clock.sleep, epoch=self.epoch)

    def epoch(self) -> int:
        """The fake system clock [ns]: :data:`EPOCH_NS` at fake monotonic time 0."""
        return EPOCH_NS + round(self.clock.t * 1e9)

    def _sample(self, stamp: int, state: tuple[float, ...], force: float,
                true: tuple[float, ...] | None) -> None:
        self.samples.append((stamp, state, force))
        self.truth.append(state if true is None else true)

    def answer(self, law, n: int, disturbance: bool = False) -> None:
        """Play a controller (and a disturbance node) for n samples."""
        answered = 0
        while answered < n:
            stamp, state, _ = self.samples[-1]
            if disturbance:
                self.loop.on_disturbance(0.0, 0.0, stamp)
            self.loop.on_command(law(np.array(state)), stamp)
            answered += 1


def test_lockstep_loop_equals_the_offline_closed_loop() -> None:
    h = Harness(mode="lockstep", initial_state=list(TILT))
    h.loop.watch()  # the start gate opens: sample 0
    assert [s for s, _, _ in h.samples] == [0]
    law = lambda x: float(-K @ to_deviation(x))  # noqa: E731
    h.answer(law, 300)
    ref = integrate(300 / 200, initial_state=TILT, controller=lambda t, d: float(-K @ d))
    np.testing.assert_array_equal(np.array([x for _, x, _ in h.samples]), ref.states)
    assert [s for s, _, _ in h.samples] == [round(k * 1e9 / 200) for k in range(301)]
    np.testing.assert_array_equal([f for _, _, f in h.samples[1:]], ref.applied)


def test_lockstep_sync_disturbance_waits_for_both_inputs() -> None:
    h = Harness(mode="lockstep", sync_disturbance=True)
    h.loop.watch()
    h.loop.on_command(0.0, 0)
    assert len(h.samples) == 1  # the disturbance for sample 0 is missing
    h.loop.on_disturbance(0.0, 0.5, 0)
    assert len(h.samples) == 2 and h.samples[1][0] == 5_000_000


def test_lockstep_refuses_bad_commands_per_reason() -> None:
    h = Harness(mode="lockstep")
    h.loop.watch()
    h.loop.on_command(1.0, 5_000_000)  # a sample this plant never published
    h.loop.on_command(1.0, 10**18)  # from the far future
    h.loop.on_command(math.nan, 0)
    h.loop.on_command(1e300, 0)  # beyond command_limit: not a command
    assert len(h.samples) == 1  # none of them advanced the plant
    h.loop.on_command(0.5, 0)  # the real one
    h.loop.on_command(0.5, 0)  # late: sample 0 is over
    d = h.loop.diagnostics()
    assert d["rejected_unknown_stamp"] == 2 and d["rejected_nonfinite"] == 1
    assert d["rejected_implausible"] == 1 and d["rejected_commands"] == 4
    assert d["late_commands"] == 1 and len(h.samples) == 2
    lines = h.loop.log_lines()
    assert len(lines) == 1 and "2 unknown_stamp" in lines[0]
    assert h.loop.log_lines() == []  # at most one line a second


def test_realtime_conflicting_and_stale_commands_are_refused() -> None:
    h = Harness(mode="realtime", hold_until_command=False, watchdog_timeout=0.0)
    h.loop.started = True
    for _ in range(3):
        h.loop._tick_and_publish(h.clock())
    s1, s2 = h.samples[1][0], h.samples[2][0]
    h.loop.on_command(0.25, s2)
    h.loop.on_command(0.75, s2)  # a second, different command for the same sample
    h.loop.on_command(0.25, s2)  # the same one again: a re-send, fine
    h.loop.on_command(0.9, s1)  # older than the held command
    assert h.loop.command == 0.25
    d = h.loop.diagnostics()
    assert d["rejected_conflict"] == 1 and d["rejected_stale"] == 1


def test_lockstep_timeout_advances_with_the_held_command_and_counts() -> None:
    h = Harness(mode="lockstep", lockstep_timeout=1.0, watchdog_timeout=0.0)
    h.loop.watch()
    h.loop.on_command(0.7, 0)  # sample 1 is out; nobody answers it
    h.clock.t += 0.99
    h.loop.watch()
    assert len(h.samples) == 2
    h.clock.t += 0.02
    h.loop.watch()
    assert len(h.samples) == 3 and h.loop.diagnostics()["lockstep_timeouts"] == 1
    assert h.samples[2][2] == pytest.approx(0.7)  # the held command was applied


def test_lockstep_resends_the_first_sample_until_it_is_answered() -> None:
    h = Harness(mode="lockstep", lockstep_timeout=1.0)
    h.loop.watch()
    h.clock.t += STARTUP_RESEND - 0.1
    h.loop.watch()
    assert len(h.samples) == 1
    h.clock.t += 0.2
    h.loop.watch()
    assert [s for s, _, _ in h.samples] == [0, 0] and h.samples[0][1] == h.samples[1][1]
    assert h.loop.diagnostics()["startup_retries"] == 1


def test_stop_time_gives_exactly_the_samples_up_to_it_then_holds() -> None:
    h = Harness(mode="lockstep", stop_time=0.1)
    h.loop.watch()
    h.answer(lambda x: 0.0, 25)
    assert [s for s, _, _ in h.samples] == [k * 5_000_000 for k in range(21)]
    h.clock.t += 10.0
    h.loop.watch()  # no timeout advance past the stop time either
    assert len(h.samples) == 21
    assert ("info", "stop_time 0.1 s reached: holding") in h.logs


def test_realtime_thread_paces_samples_and_counts_a_missed_deadline() -> None:
    h = Harness(mode="realtime", watchdog_timeout=0.0, hold_until_command=False)
    stop = threading.Event()
    slow_at = 20

    walls: list[int] = []

    def publish(stamp: int, state: object, force: float, _true: object = None) -> None:
        h.samples.append((stamp, (), force))
        walls.append(h.epoch())
        if len(h.samples) == slow_at:
            h.clock.t += 0.0125  # this tick took 2.5 periods
        if len(h.samples) == 60:
            stop.set()

    h.loop._publish = publish
    h.loop.run_realtime(stop)
    # the loop leaves the calling thread's scheduling alone (the plant node's tick thread
    # asks for realtime_priority itself: a main thread made realtime here once passed it on
    # to every process the test suite started)
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
    stamps = [s for s, _, _ in h.samples]
    # ROS time: the system time of each tick's deadline, from the clock's start; the tick
    # the pacer skipped (after the slow one) leaves a gap, so the stamps stay on the wall
    start = EPOCH_NS + round(h.loop.pacer.t0 * 1e9)
    assert stamps == [start + (k + (k >= slow_at)) * PERIOD_NS for k in range(60)]
    assert all(0 <= w - s < PERIOD_NS for s, w in zip(stamps, walls, strict=True))
    d = h.loop.diagnostics()
    assert d["deadline_misses"] == 1 and h.loop.pacer.skipped == 1  # 1.5 periods late
    # the window's latest wake-up: 2.5 periods of work left the next deadline 1.5 late
    assert d["skipped_ticks"] == 1 and d["late_ms_max_window"] == pytest.approx(7.5, abs=0.01)
    assert h.loop.diagnostics()["late_ms_max_window"] == 0.0  # a new window: reset


def test_realtime_poll_takes_inputs_before_each_tick_and_times_them_at_reception() -> None:
    """The node's polled subscriptions: ``poll`` runs on the tick thread right after each
    wake-up, so a command that arrived by a deadline is applied at that tick; its latency
    runs from the sample's send to the reception time it carries, not to the take."""
    h = Harness(mode="realtime", watchdog_timeout=0.0, hold_until_command=False)
    stop = threading.Event()
    sent: dict[int, float] = {}
    queued: list[tuple[float, int, float]] = []  # (force, stamp, received) "on the wire"

    def publish(stamp: int, state: object, force: float, _true: object = None) -> None:
        h.samples.append((stamp, (), force))
        sent[stamp] = h.clock.t
        # a controller answers every sample 0.4 ms after it was sent; it waits for a take
        queued.append((1.0 + len(h.samples), stamp, h.clock.t + 0.0004))
        if len(h.samples) == 40:
            stop.set()

    def poll() -> None:
        while queued:
            h.loop.on_command(*queued.pop(0))

    h.loop._publish = publish
    h.loop.run_realtime(stop, poll=poll)
    # every tick applied the command for the sample before it (taken at its wake-up):
    # sample k carries the force applied over the tick before it, sample k-1's answer
    applied = [f for _, _, f in h.samples[1:]]
    assert applied == [2.0 + k for k in range(len(applied))]
    d = h.loop.diagnostics()
    assert d["latency_samples"] == len(h.samples) - 1
    # 0.4 ms from send to reception, though each was taken about a period (5 ms) later
    assert d["latency_ms_median"] == pytest.approx(0.4, abs=1e-3)
    assert d["latency_ms_max"] == pytest.approx(0.4, abs=1e-3)


def test_realtime_armed_start_resends_sample_0_until_answered() -> None:
    h = Harness(mode="realtime", min_subscribers=2)
    stop = threading.Event()
    sent_at: list[float] = []

    def publish(stamp: int, state: object, force: float, _true: object = None) -> None:
        sent_at.append(h.clock.t)
        h.samples.append((stamp, (), force))
        # stamped when sent (a re-send), or with its deadline (the clock's samples): never
        # after the wall, nor a period before it
        assert 0 <= h.epoch() - stamp < PERIOD_NS
        if len(h.samples) == 3:
            h.loop.on_command(0.0, stamp)  # the loop closes at the third send
        if len(h.samples) == 8:
            stop.set()

    h.loop._publish = publish
    h.loop.run_realtime(stop)
    # 3 resends of sample 0, each stamped with the system time it was sent at, then the
    # clock's sample 0 and its ticks
    stamps = [s for s, _, _ in h.samples]
    assert all(0 <= EPOCH_NS + round(t * 1e9) - s < 20_000  # the fake clock: 1 us per read
               for s, t in zip(stamps[:3], sent_at, strict=False))
    assert all(b - a >= ARMED_RESEND for a, b in itertools.pairwise(sent_at[:3]))
    # the clock starts on the held sample the command answered, moved on by the whole periods
    # until the hold loop saw it (it polls every half period: none here)
    assert stamps[3] == stamps[2]
    assert stamps[3:] == [stamps[3] + k * PERIOD_NS for k in range(5)]
    assert ("info", "realtime: the loop is closed, the clock starts") in h.logs


def test_live_configure_and_reset() -> None:
    h = Harness(mode="lockstep", initial_state=list(TILT))
    h.loop.watch()
    h.answer(lambda x: 1.0, 10)
    cfg = PlantConfig.from_flat({**h.cfg.to_flat(), "initial_state": [0.1, 0.0, 3.0, 0.0],
                                 "watchdog_timeout": 0.5})
    h.loop.configure(cfg)
    assert h.loop.watchdog.timeout == 0.5
    assert h.loop.reset().startswith("reset to initial_state [0.1, 0.0, 3.0, 0.0] at plant time")
    assert h.loop.sim.state == (0.1, 0.0, 3.0, 0.0)
    assert h.loop.sim.tick_count == 10  # plant time keeps running: stamps stay unique
    assert h.loop.cfg.mode is PlantMode.LOCKSTEP


def test_every_plant_config_field_has_ros_metadata() -> None:
    from tsla_plant.node_spec import PLANT_SPEC, UNDOCUMENTED

    assert UNDOCUMENTED == ()
    assert set(PLANT_SPEC.names) == set(PlantConfig().to_flat())
    assert PLANT_SPEC.defaults() == {k: tuple(v) if isinstance(v, list) else v
                                     for k, v in PlantConfig().to_flat().items()}


# ---------------------------------------------------------------------------- hardware loop
def test_a_bare_realtime_plant_holds_until_the_first_command() -> None:
    """The default held start: no graph needed, sample 0 re-sent until a command comes."""
    h = Harness(mode="realtime", initial_state=list(TILT))
    stop = threading.Event()

    def publish(stamp: int, state: object, force: float, _true: object = None) -> None:
        h.samples.append((stamp, tuple(state), force))  # type: ignore[arg-type]
        if len(h.samples) == 5:
            h.loop.on_command(0.0, stamp)
        if len(h.samples) == 9:
            stop.set()

    h.loop._publish = publish
    h.loop.run_realtime(stop)
    stamps = [s for s, _, _ in h.samples]
    assert all(b - a >= ARMED_RESEND * 1e9 for a, b in itertools.pairwise(stamps[:5]))
    assert all(x == TILT for _, x, _ in h.samples[:5])  # held: the pendulum did not fall
    assert stamps[5] == stamps[4]  # the clock starts on the held sample the command answered
    assert stamps[5:] == [stamps[5] + k * PERIOD_NS for k in range(4)]


def test_the_clock_starts_on_the_answered_held_sample_in_whole_periods() -> None:
    """A command that answers a held sample late: the clock's sample 0 is that sample's
    stamp plus the whole periods since it was sent, so every tick stays within a period
    before the wall (hand-derived: sent at 100.5 s, the clock starts 12.3 ms later, at
    200 Hz that is 2 whole periods)."""
    from tsla_plant.gates import clock_origin

    held = {EPOCH_NS + 100_000_000_000: 100.0, EPOCH_NS + 100_500_000_000: 100.5}
    answered = EPOCH_NS + 100_500_000_000
    assert clock_origin(held, answered, 100.5123, 200.0, lambda: 0) == (answered + 10_000_000,
                                                                         100.51)
    assert clock_origin(held, answered, 100.5001, 200.0, lambda: 0) == (answered, 100.5)
    assert clock_origin({}, -1, 100.0, 200.0, lambda: 7) == (7, 100.0)  # a free start: now


def test_a_plant_stopped_while_holding_does_not_claim_the_loop_closed() -> None:
    h = Harness(mode="realtime", initial_state=list(TILT))
    stop = threading.Event()

    def publish(stamp: int, state: object, force: float, _true: object = None) -> None:
        h.samples.append((stamp, tuple(state), force))  # type: ignore[arg-type]
        if len(h.samples) == 3:
            stop.set()  # stopped before any command came

    h.loop._publish = publish
    h.loop.run_realtime(stop)
    stamps = [s for s, _, _ in h.samples]  # only the held sample 0, re-sent (stamped anew)
    assert len(stamps) == 3 and all(b - a >= ARMED_RESEND * 1e9
                                    for a, b in itertools.pairwise(stamps))
    assert ("info", "realtime: the loop is closed, the clock starts") not in h.logs
    assert ("info", "realtime: stopped while holding the initial state (no command came): "
            "the clock never started") in h.logs
    assert not h.loop.started


def _lockstep_run(n: int, law, **cfg: object) -> Harness:
    h = Harness(mode="lockstep", initial_state=list(TILT), **cfg)
    h.loop.watch()
    h.answer(law, n)
    return h


@pytest.mark.parametrize("d_meas,d_cmd", [(0, 3), (2, 0), (1, 2)])
def test_lockstep_with_delays_equals_the_offline_core(d_meas: int, d_cmd: int) -> None:
    from tsla_plant.sensors import SensorParams

    law = lambda x: float(-K @ to_deviation(x))  # noqa: E731
    h = _lockstep_run(400, law, **{"delay.measurement_ticks": d_meas,
                                   "delay.command_ticks": d_cmd})
    ref = integrate(2.0, initial_state=TILT, controller=lambda t, d: float(-K @ d),
                    delay_ticks=d_cmd, sensors=SensorParams(measurement_delay=d_meas))
    true = np.array(h.truth)
    np.testing.assert_allclose(true, ref.states, atol=1e-9, rtol=0)
    seen = np.array([x for _, x, _ in h.samples])
    expected = ref.states if ref.measured is None else ref.measured
    np.testing.assert_allclose(seen, expected, atol=1e-9, rtol=0)


def test_lockstep_ip02_sensors_equal_the_offline_core() -> None:
    from tsla_plant.config import PlantConfig as Cfg

    law = lambda x: float(-K @ to_deviation(x))  # noqa: E731
    h = _lockstep_run(400, law, **{"hardware.profile": "ip02"})
    cfg = Cfg.from_flat({"hardware.profile": "ip02"})
    ref = integrate(2.0, cfg.model, initial_state=TILT, actuator=cfg.actuator,
                    controller=lambda t, d: float(-K @ d), delay_ticks=cfg.command_delay,
                    sensors=cfg.sensors)
    np.testing.assert_allclose(np.array(h.truth), ref.states, atol=1e-9, rtol=0)
    assert ref.measured is not None
    np.testing.assert_allclose(np.array([x for _, x, _ in h.samples]), ref.measured,
                               atol=1e-9, rtol=0)
    # the published positions are whole encoder counts from the start position
    counts = (np.array([x for _, x, _ in h.samples])[:, 0] - TILT[0]) / cfg.sensors.cart_resolution
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)


def test_the_loop_has_the_end_stops_of_its_config_and_equals_the_offline_core() -> None:
    """A cart pushed into the stop (a constant 5 N, no controller) ends on it in the loop as
    on the offline core, sample for sample; a live change of ``track_end`` reaches it."""
    h = Harness(mode="lockstep", initial_state=[0.0, 0.0, 0.0, 0.0], track_end=0.05)
    h.loop.watch()
    h.answer(lambda x: 5.0, 200)
    ref = integrate(200 / 200, initial_state=[0.0, 0.0, 0.0, 0.0],
                    controller=lambda t, d: 5.0, track_end=0.05)
    states = np.array([x for _, x, _ in h.samples])
    np.testing.assert_array_equal(states, ref.states)
    assert states[-1][0] == 0.05 and states[:, 0].max() == 0.05  # on the stop, not past it
    h.loop.configure(PlantConfig.from_flat({**h.cfg.to_flat(), "track_end": 0.5}))
    assert h.loop.sim.track_end == 0.5
