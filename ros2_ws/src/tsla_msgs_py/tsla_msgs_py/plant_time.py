"""Plant time from ``joint_states`` stamps, in both modes (no ROS import).

The stamps are ROS time in both modes:

- ``lockstep``: sim time, the plant's ``/clock``: sample k is stamped ``k / rate_hz``
  from 0;
- ``realtime``: the system clock (epoch): sample k is stamped with the wall time at
  which its tick was due, ``start + k / rate_hz`` (``start``: the stamp of the held
  sample 0 the first command answered, each re-send being stamped when sent; or the
  system time when the clock started, for a free start).

Whatever needs the time since the run began (a disturbance schedule, a metric, a plot,
a status line) takes ``stamp - origin``: the origin is 0 for stamps that count plant time
from 0, and the first stamp for stamps on the system clock. The two never mix up: a
plant time of :data:`SYSTEM_CLOCK_MIN_NS` would be 31 years of running.

A realtime plant that holds its initial state re-sends sample 0 every
:data:`HELD_RESEND_S` until a command answers one, each re-send stamped when sent; its clock
then starts from the answered one. So on the system clock the origin moves on to each new
stamp that follows the one before by a re-send interval (within :data:`HELD_GAP_NS`), until
the first gap of another length (a tick): the origin is then the last held sample, the one
the loop's clock started from, as in lockstep where every re-send carries stamp 0.
(A plant ticking at about ``1 / HELD_RESEND_S`` Hz, 1.3 to 2.1 Hz, would be taken for one
still holding; the project's plants tick at 10 Hz and more.)
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["HELD_GAP_NS", "HELD_RESEND_S", "SYSTEM_CLOCK_MIN_NS", "PlantTime",
           "on_system_clock", "run_origin_ns", "time_origin_ns"]

SYSTEM_CLOCK_MIN_NS = 10**18
"""Stamps from here on [ns] (2001-09-09 on the system clock) are epoch-based."""

HELD_RESEND_S = 0.5
"""A realtime plant holding its initial state re-sends sample 0 this often [s] (wall)."""

HELD_GAP_NS = (round(0.9 * HELD_RESEND_S * 1e9), round(1.5 * HELD_RESEND_S * 1e9))
"""The gaps between two stamps [ns] taken for two re-sends of the held sample 0 (the
interval, late by up to half of it on a loaded machine)."""


def on_system_clock(stamp_ns: int) -> bool:
    """Whether ``stamp_ns`` is a system-clock (epoch) stamp rather than plant time from 0."""
    return stamp_ns >= SYSTEM_CLOCK_MIN_NS


def time_origin_ns(first_stamp_ns: int) -> int:
    """The origin of a run whose first sample has ``first_stamp_ns``: that stamp when it
    is on the system clock (realtime), else 0 (lockstep: plant time already)."""
    return int(first_stamp_ns) if on_system_clock(first_stamp_ns) else 0


class PlantTime:
    """Time since the run began, anchored on the stamps given to :meth:`since`.

    Lockstep stamps are their own plant time (origin 0). On the system clock the origin is
    the first stamp, moved on over the re-sends of a held sample 0 (see the module
    docstring) until the first tick. A restarted realtime plant keeps the old origin (its
    stamps are later system times: still monotonic); :meth:`reset` drops it (a replay that
    loops).
    """

    def __init__(self) -> None:
        self.origin: int | None = None
        self._last: int | None = None
        self._held = False  # the origin may still move on (system clock, no tick yet)

    def reset(self) -> None:
        """Anchor again on the next stamp."""
        self.origin = self._last = None
        self._held = False

    def since(self, stamp_ns: int) -> int:
        """``stamp_ns - origin`` [ns] (anchoring on it when there is no origin yet)."""
        stamp_ns = int(stamp_ns)
        if self.origin is None:
            self.origin = time_origin_ns(stamp_ns)
            self._held = on_system_clock(stamp_ns)
        elif self._held and self._last is not None and stamp_ns > self._last:
            if HELD_GAP_NS[0] <= stamp_ns - self._last <= HELD_GAP_NS[1]:
                self.origin = stamp_ns  # a re-send of the held sample 0
            else:
                self._held = False  # a tick: the clock runs from the origin
        if self._last is None or stamp_ns > self._last:
            self._last = stamp_ns
        return stamp_ns - self.origin

    @property
    def holding(self) -> bool:
        """Whether the origin may still move on (system clock, no tick seen yet)."""
        return self._held

    def seconds(self, stamp_ns: int) -> float:
        """:meth:`since` in seconds (``stamp * 1e-9`` exactly, for lockstep stamps)."""
        return self.since(stamp_ns) * 1e-9


def run_origin_ns(stamps: Iterable[int]) -> int:
    """The origin of a recorded run [ns] from its samples' stamps in time order: 0 in
    lockstep, the held sample 0 the clock started from on the system clock (the rule of
    :class:`PlantTime`); 0 for no stamps."""
    pt = PlantTime()
    for stamp in stamps:
        pt.since(stamp)
        if not pt.holding:
            break
    return 0 if pt.origin is None else pt.origin
