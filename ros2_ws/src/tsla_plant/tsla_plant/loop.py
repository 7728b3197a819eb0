"""The plant's loop without ROS: sensors, command delay, gates, watchdog, inputs, counters.

:class:`PlantLoop` is everything the plant node does between receiving inputs and
publishing samples; the node only converts messages and wires topics, timers and a
thread to it. The clock state machines are in :mod:`tsla_plant.gates`.

Per tick k (time ``t_k``): the true state ``s_k`` is measured by the sensor chain
(:mod:`tsla_plant.sensors`: encoders, velocity estimation, noise, measurement delay)
and published; the command stamped k comes back (lockstep waits for it); the plant
integrates ``[t_k, t_k+1]`` with the command of ``command_delay`` ticks ago (after the
watchdog) and the held disturbance. Exactly :func:`tsla_plant.integrate.integrate`.

Inputs are judged before they touch anything (:mod:`tsla_msgs_py.inputs`): a command
must carry the stamp of a sample this plant published (the current one in lockstep), be
finite and within ``command_limit``; a second, different command for a stamp is a
conflict; an older one than the held command is stale. Rejections are counted per reason.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable

from tsla_msgs_py.inputs import Reason, RecentStamps, RejectLog
from tsla_plant.config import PlantConfig, PlantMode
from tsla_plant.dynamics import State, wrap_angle
from tsla_plant.extremes import FALLEN_DEG, Extremes
from tsla_plant.gates import (
    ARMED_RESEND,
    Clock,
    GateAction,
    Graph,
    LockstepGate,
    RealtimePacer,
    StartGate,
    Watchdog,
    clock_origin,
)
from tsla_plant.latency import RING, LatencyLog
from tsla_plant.sensors import SensorChain
from tsla_plant.simulator import PlantSim, as_state

Publish = Callable[[int, State, float, State | None], None]
"""``(stamp_ns, measured state, applied force, true state or None)``: one sample; the true
state is given only when the sensors are not exact (``true_state`` is then published)."""
Log = Callable[[str, str], None]  # (level: info | warn | error, text)

class PlantLoop:
    """The plant between its inputs and its samples (thread-safe: every entry takes
    :attr:`lock`).

    Parameters
    ----------
    cfg : PlantConfig
        Start-up configuration (later changes through :meth:`configure`).
    publish, graph, log : callables
        Send a sample; count the graph's endpoints; log (see the type aliases).
    clock, sleep, epoch : callables
        Wall clock [s], sleep, system clock [ns]: the realtime stamps' base (fakes in tests).
    """

    def __init__(self, cfg: PlantConfig, publish: Publish, graph: Graph, log: Log,
                 clock: Clock = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep,
                 epoch: Callable[[], int] = time.time_ns) -> None:
        self.cfg = cfg
        self.lockstep = cfg.mode is PlantMode.LOCKSTEP
        self.sim = PlantSim(cfg.model, cfg.actuator, rate_hz=cfg.rate_hz,
                            substeps=cfg.substeps, initial_state=cfg.initial_state,
                            track_limit=cfg.track_limit, track_end=cfg.track_end)
        self._publish, self._log, self.clock, self.sleep = publish, log, clock, sleep
        self.epoch = epoch
        self.origin_ns, self._held_sent = 0, dict[int, float]()  # see :meth:`stamp_ns`
        self.lock = threading.RLock()
        self.watchdog = Watchdog(cfg.watchdog_timeout, self.lockstep)
        self.start_gate = StartGate(self.lockstep, graph, cfg.min_subscribers,
                                    cfg.start_delay, cfg.hold_start, cfg.hold_until_command)
        self.gate = LockstepGate(cfg.lockstep_timeout, cfg.sync_disturbance)
        self.pacer = RealtimePacer(1.0 / cfg.rate_hz, clock, sleep)
        self.sensors = SensorChain(cfg.sensors, self.sim.dt, self.sim.state)
        self._delay_line: deque[float] = deque([0.0] * cfg.command_delay)
        # inputs (zero-order hold)
        self.command, self.command_stamp, self.command_wall = 0.0, -1, -math.inf
        self.disturbance, self.disturbance_stamp = (0.0, 0.0), -1
        self.applied = 0.0
        self.started = False
        self.first_command_seen = False
        self.sample_wall = clock()
        self.counts = {"ticks": 0, "late_commands": 0}
        self.command_rejects = RejectLog("commands")
        self.disturbance_rejects = RejectLog("disturbances")
        self.published = RecentStamps(RING)
        self._measured: tuple[int, State] | None = None
        self.latency = LatencyLog()
        self.extremes = Extremes()
        self._window_ticks, self._window_start, self._last_rate = 0, clock(), 0.0
        self._logged: set[str] = set()

    # ------------------------------------------------------------------ configuration
    def configure(self, cfg: PlantConfig) -> None:
        """A live change (``rate_hz``, ``substeps``, ``mode`` and the profile are start-up
        only). New sensor settings restart the sensors at the current state (filters at
        rest there, encoder zero kept); a new command delay keeps the queued commands."""
        with self.lock:
            old = self.cfg
            self.cfg = cfg
            self.sim.params = cfg.model
            self.sim.actuator.params = cfg.actuator
            self.sim.track_limit = cfg.track_limit
            self.sim.track_end = cfg.track_end
            self.sim.initial_state = as_state(cfg.initial_state)
            self.watchdog.timeout = cfg.watchdog_timeout
            self.start_gate.configure(cfg.min_subscribers, cfg.start_delay, cfg.hold_start)
            self.gate.timeout, self.gate.sync = cfg.lockstep_timeout, cfg.sync_disturbance
            if cfg.sensors != old.sensors:
                offset = self.sensors.offset
                self.sensors = SensorChain(cfg.sensors, self.sim.dt, self.sim.state)
                self.sensors.offset = offset
            while len(self._delay_line) < cfg.command_delay:
                self._delay_line.appendleft(self._delay_line[0] if self._delay_line else 0.0)
            while len(self._delay_line) > cfg.command_delay:
                self._delay_line.popleft()

    # ------------------------------------------------------------------ inputs
    def on_command(self, force: float, stamp: int, received: float | None = None) -> None:
        """A ``cmd_force`` message (read and bounds-checked by the node; non-finite and
        implausible forces are refused here too: they never reach the physics).

        ``received``: when it arrived on :attr:`clock` [s] (a realtime plant takes its
        commands at its next tick, and gives their DDS reception time); default now."""
        now = self.clock() if received is None else received
        with self.lock:
            if not math.isfinite(force):
                self.command_rejects.reject(Reason.NONFINITE)
                return
            if abs(force) > self.cfg.command_limit:
                self.command_rejects.reject(Reason.IMPLAUSIBLE)
                return
            if stamp not in self.published:
                self.command_rejects.reject(Reason.UNKNOWN_STAMP)
                return
            self.latency.received(stamp, now, self.sim.tick_count)
            if self.lockstep:
                current = self.stamp_ns(self.sim.tick_count)
                if stamp != current:
                    self.counts["late_commands"] += 1
                    return
            if stamp == self.command_stamp:
                if force != self.command:
                    self.command_rejects.reject(Reason.CONFLICT)
                return  # a re-send of the same command: already held
            if stamp < self.command_stamp:
                self.command_rejects.reject(Reason.STALE)
                return
            self.command, self.command_stamp, self.command_wall = force, stamp, now
            self.first_command_seen = True
            if self.lockstep:
                self._try_advance()

    def reject_command(self, reason: Reason) -> None:
        with self.lock:
            self.command_rejects.reject(reason)

    def on_disturbance(self, force: float, torque: float, stamp: int) -> None:
        """A ``disturbance`` message (held until the next), read and checked by the node."""
        with self.lock:
            if not (math.isfinite(force) and math.isfinite(torque)):
                self.disturbance_rejects.reject(Reason.NONFINITE)
                return
            if stamp not in self.published:
                self.disturbance_rejects.reject(Reason.UNKNOWN_STAMP)
                return
            if stamp < self.disturbance_stamp:
                self.disturbance_rejects.reject(Reason.STALE)
                return
            if stamp == self.disturbance_stamp:
                if (force, torque) != self.disturbance:
                    self.disturbance_rejects.reject(Reason.CONFLICT)
                return
            self.disturbance, self.disturbance_stamp = (force, torque), stamp
            if self.lockstep and self.cfg.sync_disturbance:
                self._try_advance()

    def reject_disturbance(self, reason: Reason) -> None:
        with self.lock:
            self.disturbance_rejects.reject(reason)

    def reset(self) -> str:
        """Back to ``initial_state`` (plant time keeps running, so stamps stay unique): the
        sensors restart there (as after putting the pendulum back by hand), queued
        commands are dropped."""
        with self.lock:
            self.sim.state = self.sim.initial_state
            self.sim.tripped = self.sim.diverged = False
            self.sim.stuck = False
            self.sensors.reset(self.sim.state)
            self._measured = None
            self._delay_line = deque([0.0] * self.cfg.command_delay)
            self._logged -= {"trip", "diverged"}
            self.extremes.reset()
            self.applied = 0.0
            return (f"reset to initial_state {list(self.sim.initial_state)} at plant time "
                    f"{self.sim.time:.3f} s")

    # ------------------------------------------------------------------ the clock
    def watch(self) -> None:
        """Lockstep timer (every 10 ms): the start gate, then timeouts and re-sends."""
        with self.lock:
            now = self.clock()
            if not self.started:
                if self.start_gate.ready(now):
                    self.started = True
                    self._window_start = now
                    self._log("info", "lockstep: graph connected, publishing the first sample")
                    self._publish_sample()
                return
            if self.sim.tick_count >= self.cfg.last_tick:
                return  # stop_time reached: nothing more to wait for
            action = self.gate.overdue(now, self.sample_wall, self.first_command_seen)
            if action is GateAction.RESEND:
                self._publish_sample()  # nobody answered the first sample yet: send it again
            elif action is GateAction.ADVANCE:
                self._tick_and_publish(now)

    def run_realtime(self, stop: threading.Event,
                     alive: Callable[[], bool] = lambda: True,
                     poll: Callable[[], None] | None = None) -> None:
        """The realtime thread: start gate, held start, then one tick per deadline.

        ``poll``: takes the inputs that arrived (the node's polled subscriptions, which
        call :meth:`on_command` and :meth:`on_disturbance`); called from this thread
        right after each wake-up and before the tick, so that the tick applies every
        command received by its deadline. None: the inputs come from other threads."""
        take = poll or (lambda: None)
        while not stop.is_set():
            take()
            with self.lock:
                if self.start_gate.ready(self.clock()):
                    break
            self.sleep(0.01)
        if self.start_gate.armed:
            self._log("info", "realtime: holding the initial state until the first command")
            sent = -math.inf
            while not stop.is_set() and not self.first_command_seen:
                take()
                if self.clock() - sent > ARMED_RESEND:
                    with self.lock:
                        self._publish_sample()
                    sent = self.clock()
                self.sleep(min(0.005, 0.5 / self.cfg.rate_hz))  # the clock starts on the grid
            if not self.first_command_seen:
                self._log("info", "realtime: stopped while holding the initial state (no "
                          "command came): the clock never started")
                return
            self._log("info", "realtime: the loop is closed, the clock starts")
        with self.lock:
            self.origin_ns, start = clock_origin(self._held_sent, self.command_stamp,
                                                 self.clock(), self.cfg.rate_hz, self.epoch)
            self.started = True
            self._window_start = start
            self.command_wall = start  # the watchdog counts from the start of the clock
            self._publish_sample()
        self.pacer.start(start)
        while not stop.is_set():
            now = self.pacer.wait()
            try:
                take()
                with self.lock:
                    self._tick_and_publish(now)
            except Exception:
                if stop.is_set() or not alive():
                    break  # shutting down: the context went away under us
                raise

    def stamp_ns(self, tick: int) -> int:
        """Sample ``tick``'s stamp [ns]: lockstep, sim time ``tick / rate_hz``; realtime, system
        time: :func:`~tsla_plant.gates.clock_origin` + (tick + skipped ticks) periods."""
        if self.lockstep:
            return self.cfg.stamp_ns(tick)
        return self.origin_ns + self.cfg.stamp_ns(tick + self.pacer.skipped)

    def _try_advance(self) -> None:
        current = self.stamp_ns(self.sim.tick_count)
        if self.started and self.gate.complete(current, self.command_stamp,
                                               self.disturbance_stamp):
            self._tick_and_publish(self.clock())

    def _once(self, key: str, level: str, text: str) -> None:
        if key not in self._logged:
            self._logged.add(key)
            self._log(level, text)

    def _tick_and_publish(self, wall: float) -> None:
        """Advance one tick with the held inputs, then publish the new sample."""
        if self.sim.tick_count >= self.cfg.last_tick:
            self._once("stop", "info", f"stop_time {self.cfg.stop_time:g} s reached: holding")
            return
        now_ns = self.stamp_ns(self.sim.tick_count)
        command, tripped = self.watchdog.output(self.command, self.command_stamp,
                                                self.command_wall, now_ns, wall)
        if tripped:
            self._log("warn", f"watchdog: no fresh command for {self.watchdog.timeout:g} s; "
                              "output zero")
        if self._delay_line:
            self._delay_line.append(command)
            command = self._delay_line.popleft()
        res = self.sim.tick(command, *self.disturbance)
        if res.tripped:
            self._once("trip", "error", f"track limit {self.cfg.track_limit:g} m crossed at "
                                        f"x={self.sim.state[0]:.3f} m: amplifier disabled")
        if res.diverged:
            self._once("diverged", "error", "the state diverged (the pendulum fell and the "
                                            "loop ran away): simulation frozen until ~/reset")
        self.applied = res.applied_force
        self.counts["ticks"] += 1
        self._window_ticks += 1
        state = self.sim.state
        if self.extremes.update(abs(wrap_angle(state[2] - math.pi)), abs(state[0]),
                                self.sim.time):
            self._log("error", f"the pendulum fell (|phi| > {FALLEN_DEG:g} deg at plant "
                               f"time {self.sim.time:.3f} s, x = {state[0]:.3f} m)")
        self._publish_sample()

    def _publish_sample(self) -> None:
        k = self.sim.tick_count
        now = self.sample_wall = self.clock()
        if not (self.lockstep or self.started):
            self.origin_ns = self.epoch()  # held sample 0, taken again: stamped now
            self._held_sent[self.origin_ns] = now
            if len(self._held_sent) > RING:  # one per re-send: keep what a command may answer
                del self._held_sent[next(iter(self._held_sent))]
        stamp = self.stamp_ns(k)
        self.latency.sent(k, stamp, now)
        self.published.add(stamp)
        state = self.sim.state
        if self.sensors.params.exact:
            self._publish(stamp, state, self.applied, None)
            return
        cached = self._measured
        if cached is None or cached[0] != k:  # measure each sample once (re-sends repeat it)
            cached = self._measured = (k, self.sensors.measure(k, state))
        self._publish(stamp, cached[1], self.applied, state)

    # ------------------------------------------------------------------ reporting
    def log_lines(self) -> list[str]:
        """Rejections since the last call, one line per input kind (for a 1 s timer)."""
        with self.lock:
            now = self.clock()
            return [ln for ln in (self.command_rejects.line(now),
                                  self.disturbance_rejects.line(now)) if ln]

    def diagnostics(self) -> dict[str, float | int | bool | str]:
        """Counters, rate over the window since the last call, latency statistics [ms]."""
        now = self.clock()
        with self.lock:
            span = now - self._window_start
            if span > 0:
                self._last_rate = self._window_ticks / span
            self._window_ticks, self._window_start = 0, now
            late, late_at = self.pacer.take_worst()
            cr, dr = self.command_rejects, self.disturbance_rejects
            rejected = {f"rejected_{r.value}": cr.counts[r] + dr.counts[r] for r in Reason}
            values: dict[str, float | int | bool | str] = {
                **self.counts, **rejected,
                "rejected_commands": cr.total, "rejected_disturbances": dr.total,
                "deadline_misses": self.pacer.misses, "skipped_ticks": self.pacer.skipped,
                "late_ms_max_window": round(1e3 * late, 3),
                # when, on the system clock (to line it up with logs): -1 before any tick
                "late_max_wall_s": (round(time.time() - (now - late_at), 3)
                                    if late_at == late_at else -1.0),
                "watchdog_trips": self.watchdog.trips, "lockstep_timeouts": self.gate.timeouts,
                "startup_retries": self.gate.retries,
                "rate_hz_target": self.cfg.rate_hz, "rate_hz_achieved": round(self._last_rate, 3),
                "sim_time": self.sim.time, "watchdog_active": self.watchdog.active,
                "tripped": self.sim.tripped, "diverged": self.sim.diverged,
                "held": not self.started or (not self.first_command_seen
                                             and self.start_gate.armed),
                **self.extremes.take(),
                "hardware_profile": self.cfg.hardware.value,
                **self.latency.take_window(),
                "mode": self.cfg.mode.value}
        return values
