"""The controller mux without ROS: selection, bumpless switching, fallback, input checks.

:class:`MuxCore` receives the plant's samples (their stamps and applied force) and every
controller's commands, and decides what goes to the plant: the selected controller's
command for each sample, exactly once (again only when the controller answers a re-sent
sample again); a linear blend from the outgoing controller over ``blend_time`` after a
switch; the fallback controller while the active one is stale (it has sent nothing for
``command_timeout`` while others answered newer samples, or while a sample the plant
published that long ago is still unanswered by it). A switch takes effect at the next
real sample. The mux goes back to the active controller once it answers the newest sample the
plant has published, not merely the newest one answered: a law slower than the sample
period (or one that answers a second late) must not take the plant back whenever the
fallback lags behind it for a moment (on a loaded machine the two would flap, each turn
driving the plant with an old command).

Nothing fails silently: when the controller that drives is the fallback (engaged, or the
active one is its own fallback) and it answers no sample for ``command_timeout`` while the
plant's samples go on, nothing can take over: one error line, counted (``silences``) and
flagged on diagnostics (``driver_silent``, ``silent_controller``) until it answers again.

Nothing is trusted: the plant's clock is followed from its samples
(:class:`~tsla_msgs_py.inputs.SampleClock`), and a command counts only if it carries
the stamp of a sample the plant published (one that arrives before its sample waits for
it, briefly). A command from the far future or the past is rejected, never adopted (it
cannot freeze the mux, nor block a switch); a second, different command for a stamp is a
conflict; all are counted per reason. Plain Python, no ROS import.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass, field

from tsla_msgs_py.inputs import (
    NS_PER_S,
    STARTUP_RESEND,
    Reason,
    RecentStamps,
    RejectLog,
    SampleClock,
)
from tsla_msgs_py.plant_time import PlantTime

NONE = "none"
STARTUP_GRACE = STARTUP_RESEND + 1.0
"""Seconds after the first command during which an active controller that has answered
nothing yet is not stale (one that has answered is stale after ``command_timeout``, as
ever: a law that answers late does not drive the plant through the grace): longer than a
lockstep plant waits before it sends an unanswered first sample again
(:data:`tsla_msgs_py.inputs.STARTUP_RESEND`), so that a controller whose subscription matched
the plant just after sample 0 answers the re-send before it counts as stale (a slow-starting
MPC node was declared stale 0.5 s before the re-send; a fresh-clone CI run found it)."""
EXTERNAL_SILENT_EXIT = 3
"""Exit code of a lockstep mux whose external controller is not running or never answers: the
run cannot go on (the launcher's supervisor does not restart it)."""
PENDING = 64
"""Commands held for samples not seen yet (a command can overtake its sample)."""

Forward = Callable[[int, float, str], None]  # (stamp, force, source controller)
Announce = Callable[[str], None]  # the controller now driving the plant
Log = Callable[[str, str], None]  # (level, text)


@dataclass
class Channel:
    """The latest commands of one controller (by stamp) and when the newest arrived."""

    name: str
    commands: OrderedDict[int, float] = field(default_factory=OrderedDict)
    last_stamp: int = -1
    last_wall: float = -math.inf

    def put(self, stamp: int, force: float, wall: float) -> None:
        self.commands[stamp] = force
        while len(self.commands) > 64:
            self.commands.popitem(last=False)
        if stamp > self.last_stamp:
            self.last_stamp, self.last_wall = stamp, wall


class MuxCore:
    """The mux's decisions (see the module docstring). Not thread-safe: the node locks.

    Parameters
    ----------
    names : list of str
        The controllers listened to.
    active, fallback : str
        The initial active controller (or ``none``) and the one used while it is stale.
    command_timeout : float
        Wall seconds of silence after which the active controller is stale [s].
    blend_time : float
        Ramp from the outgoing to the incoming controller after a switch [s, plant time].
    command_limit : float
        Commands beyond ±this [N] are rejected as implausible.
    forward, announce, log : callables
        Send a command to the plant; tell the controllers who drives; log a line.
    clock : callable
        Wall clock [s].
    """

    def __init__(self, names: list[str], active: str, fallback: str, command_timeout: float,
                 blend_time: float, command_limit: float, forward: Forward,
                 announce: Announce, log: Log, clock: Callable[[], float] = time.monotonic
                 ) -> None:
        self.channels = {n: Channel(n) for n in names}
        self.active, self.fallback, self.selected = active, fallback, active
        self.command_timeout, self.blend_time = command_timeout, blend_time
        self.command_limit = command_limit
        self._forward, self._announce, self._log, self.clock = forward, announce, log, clock
        self.samples = SampleClock()
        self.plant_time = PlantTime()  # for the log lines: time since the first sample
        self.seen = RecentStamps(256)
        self.rejects = RejectLog("controller commands")
        self.sample_rejects = RejectLog("joint_states samples")
        self.by_channel: dict[str, int] = dict.fromkeys(names, 0)
        self._pending: OrderedDict[tuple[str, int], float] = OrderedDict()
        self._blend_from: str | None = None
        self._blend_start: int | None = None
        self.switch_pending: str | None = None
        self._newest = (-1, -math.inf)  # (stamp, wall) of the newest sample answered
        self._arrivals: deque[tuple[int, float]] = deque(maxlen=4096)  # (stamp, wall) seen
        self.forwarded_stamp = -1
        self.switches = 0
        self.fallbacks = 0
        self.last_jump = math.nan
        self._jump_watch: tuple[float, int] | None = None  # (force before, switch stamp)
        self._applied: OrderedDict[int, float] = OrderedDict()
        self._last_sample: tuple[int, float] | None = None
        self._active_since = clock()
        self._fallback_since = -math.inf  # when the fallback took over
        self._grace_until = -math.inf  # start-up grace of an active one yet to answer
        self.silent: str | None = None  # the driving fallback, silent, with no one to take over
        self.silences = 0
        self.unpublished_switches = 0  # switches to a controller no node published for
        self.last_unpublished = ""

    # ------------------------------------------------------------------ inputs
    def on_sample(self, stamp: int, effort: float) -> None:
        """A valid ``joint_states`` sample of the plant (its stamp and applied force)."""
        reanchors = self.samples.reanchors
        reason = self.samples.judge(stamp)
        if reason is not None:
            self.sample_rejects.reject(reason)
            return
        if self.samples.reanchors != reanchors:
            self._restart_clock()
        if self._last_sample is not None and self._last_sample[0] == stamp:
            if self._last_sample[1] != effort and effort == effort:
                self.sample_rejects.reject(Reason.CONFLICT)
            return
        self._last_sample = (stamp, effort)
        self._arrivals.append((stamp, self.clock()))
        self.plant_time.since(stamp)  # anchored on the first sample
        self.seen.add(stamp)
        self._applied[stamp] = effort
        while len(self._applied) > 64:
            self._applied.popitem(last=False)
        if self._jump_watch is not None and stamp > self._jump_watch[1]:
            # the sample after the switch carries the first force applied by the new one
            self.last_jump = abs(effort - self._jump_watch[0])
            self._jump_watch = None
        for key in [k for k in self._pending if k[1] <= stamp]:
            force = self._pending.pop(key)
            if key[1] == stamp:
                self._take(key[0], stamp, force)
            else:
                self._reject(key[0], Reason.UNKNOWN_STAMP)  # a sample never published

    def _restart_clock(self) -> None:
        """The plant's clock was re-anchored (a restarted plant, or a bogus first stamp
        that had been adopted): nothing judged on the old clock may hold the new one up."""
        for name in self.channels:
            self.channels[name] = Channel(name)
        self.seen = RecentStamps(256)
        self._pending.clear()
        self._applied.clear()
        self._last_sample = None
        self._newest = (-1, self._newest[1])
        self._arrivals.clear()
        self.forwarded_stamp = -1
        self._blend_from = self._blend_start = None
        self._jump_watch = None
        self._log("warning", "the plant's clock restarted: commands are judged afresh")

    def reject_sample(self, reason: Reason) -> None:
        self.sample_rejects.reject(reason)

    def on_command(self, name: str, stamp: int, force: float) -> None:
        """A command read from ``controllers/<name>/cmd_force`` (finite, checked)."""
        if not math.isfinite(force) or abs(force) > self.command_limit:
            self._reject(name, Reason.NONFINITE if not math.isfinite(force)
                         else Reason.IMPLAUSIBLE)
            return
        if stamp in self.seen:
            self._take(name, stamp, force)
            return
        last = self.samples.last
        if last is not None and stamp <= last:
            self._reject(name, Reason.STALE)  # older than the window, or never published
            return
        if last is not None and stamp > last + self.samples.max_advance_ns:
            self._reject(name, Reason.FUTURE)
            return
        held = self._pending.get((name, stamp))
        if held is not None:
            if held != force:
                self._reject(name, Reason.CONFLICT)  # the first one wins
            return
        self._pending[(name, stamp)] = force  # overtook its sample: wait for it
        while len(self._pending) > PENDING:
            (who, _), _f = self._pending.popitem(last=False)
            self._reject(who, Reason.UNKNOWN_STAMP)

    def reject_command(self, name: str, reason: Reason) -> None:
        self._reject(name, reason)

    def _reject(self, name: str, reason: Reason) -> None:
        self.rejects.reject(reason)
        self.by_channel[name] = self.by_channel.get(name, 0) + 1

    def _take(self, name: str, stamp: int, force: float) -> None:
        ch = self.channels[name]
        if stamp < ch.last_stamp and stamp not in ch.commands:
            self._reject(name, Reason.STALE)
            return
        old = ch.commands.get(stamp)
        if old is not None and old != force:
            self._reject(name, Reason.CONFLICT)
            return
        now = self.clock()
        ch.put(stamp, force, now)
        if stamp > self._newest[0]:
            if self._newest[0] < 0:
                # the loop starts: a controller that comes up later gets a start-up grace
                # until it answers (one that answers late is stale after command_timeout)
                self._grace_until = now + STARTUP_GRACE
            self._newest = (stamp, now)
            if self.switch_pending is not None:
                self._apply_switch(stamp)
        self._maybe_forward(stamp, resend=name == self.selected)

    # ------------------------------------------------------------------ switching
    def request_switch(self, name: str) -> None:
        """``active`` was set: switch at the next real sample."""
        self.switch_pending = name if name != self.active else None

    def _apply_switch(self, stamp: int) -> None:
        new = self.switch_pending
        if new is None:
            return
        self.switch_pending = None
        old = self.selected
        self.active = self.selected = new
        self._active_since = self.clock()
        self._grace_until = -math.inf  # a switch gives command_timeout, no grace
        self.switches += 1
        if self.blend_time > 0 and old in self.channels and new in self.channels:
            self._blend_from, self._blend_start = old, stamp
        else:
            self._blend_from = self._blend_start = None
        before = self._applied[next(reversed(self._applied))] if self._applied else math.nan
        self._jump_watch = (before, stamp)
        self._announce(new)
        self._log("info", f"switched {old} -> {new} at t={self.plant_time.seconds(stamp):.3f} s")

    def _command_for(self, stamp: int) -> float | None:
        sel = self.channels.get(self.selected)
        if sel is None or stamp not in sel.commands:
            return None
        u = sel.commands[stamp]
        if self._blend_from is not None and self._blend_start is not None:
            # a sample older than the switch (a late answer) is not blended backwards
            alpha = max(0.0, (stamp - self._blend_start) / (self.blend_time * NS_PER_S))
            if alpha >= 1.0:
                self._blend_from = self._blend_start = None
            else:
                old = self.channels[self._blend_from].commands.get(stamp)
                if old is None:
                    return None  # wait for the outgoing controller's command (or timeout)
                u = (1.0 - alpha) * old + alpha * u
        return u

    def _maybe_forward(self, stamp: int, resend: bool = False) -> None:
        """Forward the selected command for ``stamp`` once; ``resend`` forwards it again
        when the selected controller answers the same sample again (the plant re-sent a
        sample nobody answered at start-up: our first forward may have been lost)."""
        if self.selected == NONE or stamp < self.forwarded_stamp:
            return
        if stamp == self.forwarded_stamp and not resend:
            return
        u = self._command_for(stamp)
        if u is None:
            return
        self.forwarded_stamp = stamp
        self._forward(stamp, u, self.selected)

    def watch(self) -> None:
        """Stale-command fallback and recovery, and blend timeouts (call often)."""
        stamp, seen = self._newest
        if stamp < 0 or self.active == NONE:
            return
        now = self.clock()
        late = now - seen > self.command_timeout
        if late and self.forwarded_stamp < stamp and self._blend_from is not None:
            self._blend_from = self._blend_start = None  # outgoing controller is gone
            self._maybe_forward(stamp)
        active = self.channels.get(self.active)
        # Stale: others have answered newer samples, and the active controller has sent
        # nothing for command_timeout (counted from the switch to it, at the earliest; from
        # the end of the start-up grace while it has answered nothing yet).
        since = self._active_since
        if active is not None and active.last_stamp < 0:
            since = max(since, self._grace_until)
        quiet = now - max(active.last_wall if active else -math.inf, since)
        # behind: others answered newer samples; or (once it has answered at all) a sample
        # published command_timeout ago is still unanswered by it, whoever else answered: a
        # loaded machine can starve the fallback too, and old commands must not drive
        behind = active is not None and (
            active.last_stamp < stamp
            or 0 <= active.last_stamp < self._due(now - self.command_timeout)
            < (self.samples.last or -1))  # the plant went on (realtime): lockstep waits
        active_stale = active is None or (behind and quiet > self.command_timeout)
        if self.selected == self.active and active_stale and self.fallback != self.active:
            self.selected = self.fallback
            self._fallback_since = now
            self.fallbacks += 1
            self._log("error", f"active controller {self.active!r} is stale (no command for "
                               f"the sample at t={self.plant_time.seconds(stamp):.3f} s within "
                               f"{self.command_timeout:g} s): falling back to "
                               f"{self.fallback!r}")
            self._announce(self.fallback)
            self._maybe_forward(stamp)
        elif self.selected != self.active and active is not None and \
                active.last_stamp >= max(stamp, self.samples.last or -1):
            self.selected = self.active
            self._log("info", f"{self.active!r} is answering again: back to it")
            self._announce(self.active)
            self._maybe_forward(stamp)
        self._watch_silence(now)

    def _due(self, before: float) -> int:
        """The newest sample stamp that arrived at or before wall time ``before`` (-1)."""
        arrivals = self._arrivals
        while len(arrivals) > 1 and arrivals[1][1] <= before:
            arrivals.popleft()  # a later one is due too: this one is no longer needed
        return arrivals[0][0] if arrivals and arrivals[0][1] <= before else -1

    def _watch_silence(self, now: float) -> None:
        """Flag (one error line) a driving fallback that answers nothing while the plant's
        samples go on: no controller is left to take over (see the module docstring)."""
        driver = self.selected
        newest = self.samples.last
        if driver == NONE or driver != self.fallback or newest is None:
            self.silent = None
            return
        ch = self.channels.get(driver)
        since = self._active_since if driver == self.active else self._fallback_since
        quiet = now - max(ch.last_wall if ch else -math.inf, since)
        silent = ch is None or (ch.last_stamp < newest and quiet > self.command_timeout)
        if silent and self.silent != driver:
            self.silent = driver
            self.silences += 1
            why = (f"the active controller {driver!r} is its own fallback" if
                   driver == self.active else
                   f"the fallback {driver!r} is silent too (the active {self.active!r} is "
                   "stale)")
            self._log("error", f"{why}: no command for {quiet:.2f} s while the plant's "
                               "samples go on, nothing drives the plant (its watchdog zeroes "
                               "the force); start it, or set active/fallback to a running "
                               "controller")
        elif not silent and self.silent is not None:
            self._log("info", f"{self.silent!r} answers again: it drives the plant")
            self.silent = None

    def note_unpublished_switch(self, name: str) -> None:
        """``active`` was set to a controller no node publishes for (counted; the node
        warns): it drives once it answers, the fallback meanwhile."""
        self.unpublished_switches += 1
        self.last_unpublished = name

    # ------------------------------------------------------------------ reporting
    def diagnostics(self) -> dict[str, object]:
        return {"active": self.active, "selected": self.selected,
                "fallback_engaged": self.selected != self.active,
                "switch_pending": self.switch_pending or "",
                "switches": self.switches, "fallbacks": self.fallbacks,
                "driver_silent": self.silent is not None,
                "silent_controller": self.silent or "", "silences": self.silences,
                "unpublished_switches": self.unpublished_switches,
                "last_unpublished_switch": self.last_unpublished,
                "last_switch_jump_N": self.last_jump,
                "last_forwarded_stamp_ns": self.forwarded_stamp,
                "plant_clock_ns": -1 if self.samples.last is None else self.samples.last,
                **self.rejects.diagnostics(),
                **self.sample_rejects.diagnostics("rejected_samples"),
                **{f"from_{n}_rejected": c for n, c in self.by_channel.items()}}
