"""The plant's clock state machines, ROS-free and tested alone with fake clocks.

* :class:`RealtimePacer`: absolute deadlines ``t0 + k / rate_hz``; a tick later than
  one period is a deadline miss, and the ticks it skipped are dropped (the plant lives on
  wall time, as hardware does);
* :class:`StartGate`: the clock starts once the graph is connected (``min_subscribers``
  ``joint_states`` subscribers and a ``cmd_force`` publisher) for ``start_delay`` s, and
  never while ``hold_start`` is true; an "armed" start (the default
  ``hold_until_command``, or ``min_subscribers > 0``) first holds sample 0 until it has
  been answered;
* :class:`LockstepGate`: sample k is out; the plant advances when the command stamped k
  (and, with ``sync_disturbance``, the disturbance stamped k) has arrived, or after
  ``lockstep_timeout`` wall seconds with the held command (counted); while no command has
  ever come back, sample k is sent again instead (a graph that is still starting);
* :class:`Watchdog`: no fresh command for ``watchdog_timeout`` s: output zero;
* :func:`fifo_priority`: the tick thread's SCHED_FIFO priority (``realtime_priority``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from enum import Enum

from tsla_msgs_py.inputs import STARTUP_RESEND
from tsla_msgs_py.plant_time import HELD_RESEND_S

__all__ = ["ARMED_RESEND", "STARTUP_RESEND", "Clock", "GateAction", "Graph", "LockstepGate",
           "RealtimePacer", "StartGate", "Watchdog", "fifo_priority"]

ARMED_RESEND = HELD_RESEND_S
"""Armed start: wall seconds between re-sends of sample 0 until it is answered."""

Clock = Callable[[], float]
Graph = Callable[[], tuple[int, int]]  # () -> (joint_states subscribers, cmd_force publishers)


class RealtimePacer:
    """Ticks on absolute deadlines ``t0 + k * period`` of ``clock`` [s].

    Sleeps until each deadline and never spins: ``time.sleep`` releases the GIL, and on
    Linux it wakes within about 0.1 ms of the deadline, while a spin holds the GIL and
    starves the executor thread that must take the commands (at 1 kHz a 1 ms spin left
    the callbacks about nothing). The wake-up jitter stays far inside a tick. A tick that
    wakes more than one period late counts one deadline miss and skips the slots it
    missed.
    """

    def __init__(self, period: float, clock: Clock = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.period, self.clock, self.sleep = period, clock, sleep
        self.t0 = 0.0
        self.k = 0
        self.misses = 0
        self.skipped = 0
        self.worst_late = 0.0
        """The latest wake-up since :meth:`take_worst` [s after its deadline]."""
        self.worst_at = math.nan
        """When it woke [clock s]."""

    def start(self, t0: float) -> None:
        self.t0, self.k = t0, 0

    def wait(self) -> float:
        """Sleep until the next deadline; return the wake-up time."""
        self.k += 1
        deadline = self.t0 + self.k * self.period
        delay = deadline - self.clock()
        if delay > 0:
            self.sleep(delay)
        now = self.clock()
        late = now - deadline
        if late > self.worst_late:
            self.worst_late, self.worst_at = late, now
        if late > self.period:
            self.misses += 1
            missed = int(late / self.period)
            self.k += missed
            self.skipped += missed
        return now

    def take_worst(self) -> tuple[float, float]:
        """``(latest wake-up [s late], its clock time)`` since the last call; resets."""
        got = (self.worst_late, self.worst_at)
        self.worst_late, self.worst_at = 0.0, math.nan
        return got


def fifo_priority(priority: int,
                  set_scheduler: Callable[[int, int, object], None] | None = None) -> str | None:
    """Give the calling thread SCHED_FIFO ``priority`` (1-99; 0 leaves it as it is).

    On Linux the policy is per thread (``sched_setscheduler(0, ...)`` changes the caller
    only), so the plant's tick thread wakes for its deadline ahead of every normal
    thread on the machine, while its other threads (the executor) stay normal. It sleeps
    between ticks, so it never holds a core. ``SCHED_RESET_ON_FORK``: a thread or process
    it starts gets normal scheduling again (a realtime busy loop inherited by a child would
    hold a core). Call it from the thread that must tick, never from a main thread that
    starts others. Returns None, or why the priority was not applied (no permission:
    CAP_SYS_NICE or an ``rtprio`` limit is needed).
    """
    import os

    if priority <= 0:
        return None
    setter = set_scheduler or getattr(os, "sched_setscheduler", None)
    policy = getattr(os, "SCHED_FIFO", None)
    if setter is None or policy is None:
        return "SCHED_FIFO is not available on this system"
    try:
        setter(0, policy | getattr(os, "SCHED_RESET_ON_FORK", 0), os.sched_param(priority))
    except OSError as exc:
        return (f"realtime_priority={priority} was refused ({exc.strerror or exc}): the "
                "process needs CAP_SYS_NICE or an rtprio limit (limits.conf); ticking with "
                "normal scheduling (realtime_priority:=0 silences this)")
    return None


class Watchdog:
    """Zero output when no fresh command came for ``timeout`` s (``<= 0``: off).

    Lockstep measures plant time since the held command's stamp; realtime, wall time
    since it arrived.
    """

    def __init__(self, timeout: float, lockstep: bool) -> None:
        self.timeout, self.lockstep = timeout, lockstep
        self.active = False
        self.trips = 0

    def output(self, command: float, stamp: int, wall: float, now_ns: int,
               now_wall: float) -> tuple[float, bool]:
        """(force to apply, whether the watchdog tripped just now)."""
        if self.timeout <= 0:
            self.active = False
            return command, False
        if self.lockstep:
            stale = stamp < 0 or (now_ns - stamp) > self.timeout * 1e9
        else:
            stale = (now_wall - wall) > self.timeout
        tripped = stale and not self.active and stamp >= 0
        self.trips += tripped
        self.active = stale
        return (0.0 if stale else command), tripped


class StartGate:
    """When the plant's clock may start (see the module docstring)."""

    def __init__(self, lockstep: bool, graph: Graph, min_subscribers: int = 0,
                 start_delay: float = 0.0, hold_start: bool = False,
                 hold_until_command: bool = False) -> None:
        self.lockstep, self.graph = lockstep, graph
        self.hold_was_set = hold_start
        self.hold_until_command = hold_until_command
        self.configure(min_subscribers, start_delay, hold_start)
        self.ready_since: float | None = None

    def configure(self, min_subscribers: int, start_delay: float, hold_start: bool) -> None:
        self.min_subscribers, self.start_delay, self.hold = (min_subscribers, start_delay,
                                                             hold_start)

    @property
    def armed(self) -> bool:
        """Realtime: hold sample 0 until answered (a tilted start must not fall meanwhile)."""
        return self.hold_until_command or self.min_subscribers > 0 or self.hold_was_set

    def ready(self, now: float) -> bool:
        """The graph is there (what the launcher asks for) and nothing holds the clock."""
        if self.hold:
            self.ready_since = None
            return False
        need_subs = max(self.min_subscribers, 1 if self.lockstep else 0)
        need_cmd = self.lockstep or self.min_subscribers > 0
        subs, cmd_pubs = self.graph()
        if subs < need_subs or (need_cmd and cmd_pubs < 1):
            self.ready_since = None
            return False
        if self.ready_since is None:
            self.ready_since = now
        return now - self.ready_since >= self.start_delay


class GateAction(Enum):
    """What the lockstep timer does with an incomplete sample."""

    WAIT, RESEND, ADVANCE = "wait", "resend", "advance"


class LockstepGate:
    """Lockstep advance rules (see the module docstring); counts timeouts and re-sends."""

    def __init__(self, timeout: float, sync_disturbance: bool,
                 resend: float = STARTUP_RESEND) -> None:
        self.timeout, self.sync, self.resend = timeout, sync_disturbance, resend
        self.timeouts = 0
        self.retries = 0

    def complete(self, current: int, command_stamp: int, disturbance_stamp: int) -> bool:
        """Every awaited input for sample ``current`` is here."""
        return command_stamp == current and (not self.sync or disturbance_stamp == current)

    def overdue(self, now: float, sent: float, answered_before: bool) -> GateAction:
        """What to do when sample was sent at ``sent`` and is still not complete at ``now``."""
        if now - sent < self.timeout:
            return GateAction.WAIT
        if not answered_before:
            if now - sent < max(self.timeout, self.resend):
                return GateAction.WAIT  # a graph that has just started can be slow to answer
            self.retries += 1
            return GateAction.RESEND
        self.timeouts += 1
        return GateAction.ADVANCE


def clock_origin(held_sent: Mapping[int, float], answered: int, now: float, rate_hz: float,
                 epoch: Callable[[], int]) -> tuple[int, float]:
    """Where a realtime plant's clock starts: (stamp of its sample 0 [ns, system time], the
    start of its deadlines [s, on the clock of ``now``]).

    After a held start (``held_sent``: the held sample 0's stamps -> when each was sent),
    the held sample the first command ``answered`` (the run's first sample is the one every
    node has seen), moved on by the whole periods that passed until ``now``; else (a free
    start) ``(epoch(), now)``. Either way a tick's stamp is the system time of its deadline.
    """
    sent = held_sent.get(answered)
    if sent is None:
        return epoch(), now
    periods = max(0, math.floor((now - sent) * rate_hz))
    return answered + round(periods * 1_000_000_000 / rate_hz), sent + periods / rate_hz
