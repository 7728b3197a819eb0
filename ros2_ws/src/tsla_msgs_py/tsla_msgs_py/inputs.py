"""Every input of the graph checked once, cheaply, before any work (no ROS import).

A ROS 2 graph is open: any process on the domain may publish on ``joint_states``,
``cmd_force`` or ``controllers/<name>/cmd_force``. Each node reads its inputs through the
functions here, which either return the values or a :class:`Reason` for the rejection;
a rejected message leaves no trace in the node's state and is counted per reason
(:class:`RejectLog`, on ``diagnostics`` as ``rejected_<reason>``, logged at most once a
second).

What is checked:

- **shape**: the joint names, two positions and two velocities, numbers;
- **finiteness** and **plausibility**: positions and velocities within :class:`Limits`
  (far beyond anything the plant produces before it declares divergence), forces within
  the loop's physical bound (a 1e300 N command is not a command);
- **stamps against the loop's clock**: a consumer of ``joint_states`` follows the
  plant's clock with a :class:`SampleClock` (a stamp from the far future or the past is
  rejected, never adopted); a command must carry the stamp of a sample the plant really
  published (the plant and the mux know which: :class:`RecentStamps`);
- **conflicts**: a second, different message for a stamp already taken is refused and
  counted (the first one wins); an identical repeat is a re-send, not a conflict.

The functions take message objects duck-typed (``msg.header.stamp.sec`` ...), so they
are tested without DDS, or the message's CDR bytes (a ``raw=True`` subscription, as the
loop's nodes make them: :mod:`tsla_msgs_py.cdr`), with the same checks.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol, cast

from tsla_msgs_py.cdr import decode_joint_state, decode_wrench
from tsla_msgs_py.errors import CdrError, CdrUnsupportedError
from tsla_msgs_py.topics import JOINT_CART, JOINT_POLE

NS_PER_S = 1_000_000_000


class Reason(StrEnum):
    """Why an input was rejected (the suffix of its ``rejected_*`` counter)."""

    MALFORMED = "malformed"
    NONFINITE = "nonfinite"
    IMPLAUSIBLE = "implausible"
    STALE = "stale"
    FUTURE = "future"
    UNKNOWN_STAMP = "unknown_stamp"
    CONFLICT = "conflict"


@dataclass(frozen=True)
class Limits:
    """Plausibility bounds of a state sample and of forces (SI units).

    The plant freezes a run whose velocities pass 1e6 (divergence), so genuine samples
    stay inside these. The force bound is the default of every node's ``command_limit``:
    far beyond any command of the controllers here (the paper's PI, diverged, winds its
    integrator up to about 1e4 N in 35 s), so that only an absurd value (1e300 N) is
    refused.
    """

    position: float = 1e6
    velocity: float = 1e7
    force: float = 1e6
    torque: float = 1e4


LIMITS = Limits()
"""The bounds every node uses unless configured otherwise."""

StateTuple = tuple[int, float, float, float, float, float]
"""``(stamp_ns, x, xdot, theta, thetadot, effort)``; effort NaN when absent."""


class _Time(Protocol):
    sec: int
    nanosec: int


class _Header(Protocol):
    stamp: _Time


class Stamped(Protocol):
    """The fields read of a stamped message: ``header.stamp.sec``, ``.nanosec``."""

    header: _Header


class JointStateLike(Stamped, Protocol):
    """The fields read of a ``sensor_msgs/JointState``.

    A message from the graph is not trusted to have them or their types: the readers cast
    an ``object`` to this and read it inside ``try``, refusing it as malformed on the
    errors a missing field or a wrong type raises."""

    name: Sequence[str]
    position: Sequence[float]
    velocity: Sequence[float]
    effort: Sequence[float]


class _Vector(Protocol):
    x: float
    z: float


class _Wrench(Protocol):
    force: _Vector
    torque: _Vector


class WrenchLike(Stamped, Protocol):
    """The fields read of a ``geometry_msgs/WrenchStamped`` (read as :class:`JointStateLike`
    is)."""

    wrench: _Wrench


def stamp_ns(msg: Stamped) -> int:
    """``header.stamp`` in integer nanoseconds."""
    st = msg.header.stamp
    return int(st.sec) * NS_PER_S + int(st.nanosec)


def read_with_rclpy(data: bytes, module: str, name: str) -> object:
    """rclpy's reading of CDR bytes :mod:`tsla_msgs_py.cdr` does not read (XCDR2), or None
    (rclpy imported here: this module imports no ROS when it loads)."""
    from importlib import import_module

    from rclpy.serialization import deserialize_message
    try:
        msg: object = deserialize_message(data, getattr(import_module(module), name))
        return msg
    except Exception:  # rclpy raises a bare RuntimeError-like _rclpy error for bad bytes
        return None


def read_joint_state(msg: object, limits: Limits = LIMITS) -> StateTuple | Reason:
    """A ``sensor_msgs/JointState`` of the plant -> its values, or why it is refused.

    ``msg`` is a message object, or its CDR bytes as a ``raw=True`` subscription gives them
    (read by :func:`tsla_msgs_py.cdr.decode_joint_state`, the same checks after).
    """
    if type(msg) is bytes:
        try:
            sec, nsec, names, pos, vel, eff = decode_joint_state(msg)
        except CdrUnsupportedError:
            return read_joint_state(read_with_rclpy(msg, "sensor_msgs.msg", "JointState"), limits)
        except CdrError:
            return Reason.MALFORMED
        stamp = sec * NS_PER_S + nsec
    elif isinstance(msg, bytes):  # a subclass of bytes: neither a raw sample nor a message
        return Reason.MALFORMED
    else:
        try:
            fields = cast(JointStateLike, msg)
            names, pos, vel, eff = fields.name, fields.position, fields.velocity, fields.effort
            stamp = stamp_ns(fields)
        except (ValueError, TypeError, AttributeError, OverflowError):
            return Reason.MALFORMED
    try:
        if len(names) == 2 and names[0] == JOINT_CART and names[1] == JOINT_POLE:
            ic, ip = 0, 1
        else:
            names = list(names)
            ic, ip = names.index(JOINT_CART), names.index(JOINT_POLE)
        if len(pos) < 2 or len(vel) < 2 or max(ic, ip) >= min(len(pos), len(vel)):
            return Reason.MALFORMED
        x, th = float(pos[ic]), float(pos[ip])
        xd, thd = float(vel[ic]), float(vel[ip])
        effort = float(eff[ic]) if len(eff) > ic else math.nan
    except (ValueError, TypeError, AttributeError, IndexError, OverflowError):
        return Reason.MALFORMED
    if not (math.isfinite(x) and math.isfinite(th) and math.isfinite(xd)
            and math.isfinite(thd)) or math.isinf(effort):
        return Reason.NONFINITE
    if (abs(x) > limits.position or abs(th) > limits.position or abs(xd) > limits.velocity
            or abs(thd) > limits.velocity or (effort == effort and abs(effort) > limits.force)
            or stamp < 0):
        return Reason.IMPLAUSIBLE
    return stamp, x, xd, th, thd, effort


def _wrench(msg: object, torque: bool) -> tuple[int, float, float] | Reason:
    """(stamp ns, force.x, torque.z or 0.0 unless ``torque``) of a WrenchStamped object or
    its CDR bytes."""
    if type(msg) is bytes:
        try:
            sec, nsec, _frame, fx, _fy, _fz, _tx, _ty, tz = decode_wrench(msg)
        except CdrUnsupportedError:
            return _wrench(read_with_rclpy(msg, "geometry_msgs.msg", "WrenchStamped"), torque)
        except CdrError:
            return Reason.MALFORMED
        return sec * NS_PER_S + nsec, fx, tz
    if isinstance(msg, bytes):  # a subclass of bytes: neither a raw sample nor a message
        return Reason.MALFORMED
    try:
        fields = cast(WrenchLike, msg)
        return stamp_ns(fields), fields.wrench.force.x, fields.wrench.torque.z if torque else 0.0
    except (ValueError, TypeError, AttributeError, OverflowError):
        return Reason.MALFORMED


def read_force(msg: object, limit: float = LIMITS.force) -> tuple[int, float] | Reason:
    """A command (``geometry_msgs/WrenchStamped``, ``wrench.force.x`` [N], or its CDR
    bytes) -> (stamp, force)."""
    got = _wrench(msg, False)
    if isinstance(got, Reason):
        return got
    try:
        force = float(got[1])
    except (ValueError, TypeError, OverflowError):
        return Reason.MALFORMED
    stamp = got[0]
    if not math.isfinite(force):
        return Reason.NONFINITE
    if abs(force) > limit or stamp < 0:
        return Reason.IMPLAUSIBLE
    return stamp, force


def read_disturbance(msg: object, limits: Limits = LIMITS
                     ) -> tuple[int, float, float] | Reason:
    """A ``disturbance`` wrench (or its CDR bytes) -> (stamp, cart force [N], hinge
    torque [N m])."""
    got = _wrench(msg, True)
    if isinstance(got, Reason):
        return got
    try:
        force, torque = float(got[1]), float(got[2])
    except (ValueError, TypeError, OverflowError):
        return Reason.MALFORMED
    stamp = got[0]
    if not (math.isfinite(force) and math.isfinite(torque)):
        return Reason.NONFINITE
    if abs(force) > limits.force or abs(torque) > limits.torque or stamp < 0:
        return Reason.IMPLAUSIBLE
    return stamp, force, torque


STARTUP_RESEND = 5.0
"""Lockstep: wall seconds before the plant sends its first sample again if nobody answered
it (:class:`tsla_plant.gates.LockstepGate`); the mux's start-up grace is longer."""

MAX_ADVANCE_NS = 3600 * NS_PER_S
"""Largest accepted advance of a stamp on the last one [ns]: an hour of plant time, beyond
any lag of a live subscriber and far short of a bogus stamp (``2**62`` ns is 146 years)."""


class SampleClock:
    """The plant's clock as a consumer of ``joint_states`` sees it; judges each stamp.

    The first stamp anchors the clock. A stamp is then accepted when it advances by at
    most ``max_advance_ns`` (a subscriber that lags behind a lockstep plant loses all but
    the newest samples of its queue, so it legitimately sees jumps of many samples);
    the same stamp again is a repeat (the caller compares the values); anything older is
    STALE and anything further ahead is FUTURE, and neither is adopted. Because a bogus
    first stamp (or a restarted plant) must not lock a node out for good, a run of
    ``reanchor_after`` rejected stamps that are consistent among themselves (each
    advancing by at most ``max_advance_ns`` on the one before) re-anchors the clock on
    them: a single outlier never can.
    """

    def __init__(self, max_advance_ns: int = MAX_ADVANCE_NS, reanchor_after: int = 50) -> None:
        self.max_advance_ns = int(max_advance_ns)
        self.reanchor_after = int(reanchor_after)
        self.last: int | None = None
        self._run_last: int | None = None
        self._run = 0
        self.reanchors = 0

    def judge(self, stamp: int) -> Reason | None:
        """None (accepted, ``last`` updated, or a repeat of ``last``) or the reason."""
        last = self.last
        if last is None or stamp == last or last < stamp <= last + self.max_advance_ns:
            self.last = stamp
            self._run = 0
            return None
        reason = Reason.STALE if stamp < last else Reason.FUTURE
        run_last = self._run_last
        if run_last is not None and run_last < stamp <= run_last + self.max_advance_ns:
            self._run += 1
        else:
            self._run = 1
        self._run_last = stamp
        if self._run >= self.reanchor_after:
            self.last, self._run = stamp, 0
            self.reanchors += 1
            return None
        return reason


class RecentStamps:
    """The stamps of the last ``size`` samples really published (a command must carry one)."""

    def __init__(self, size: int = 256) -> None:
        self._order: deque[int] = deque(maxlen=size)
        self._set: set[int] = set()

    def add(self, stamp: int) -> None:
        if stamp in self._set:
            return
        if len(self._order) == self._order.maxlen:
            self._set.discard(self._order[0])
        self._order.append(stamp)
        self._set.add(stamp)

    def __contains__(self, stamp: object) -> bool:
        return stamp in self._set

    @property
    def newest(self) -> int:
        """The newest stamp (-1 before any)."""
        return self._order[-1] if self._order else -1


class RejectLog:
    """Counts rejected inputs per reason; one log line at most every ``period`` s."""

    def __init__(self, what: str, period: float = 1.0) -> None:
        self.what = what
        self.period = period
        self.counts: dict[Reason, int] = dict.fromkeys(Reason, 0)
        self._since: dict[Reason, int] = dict.fromkeys(Reason, 0)
        self._last_log = -math.inf

    def reject(self, reason: Reason) -> None:
        self.counts[reason] += 1
        self._since[reason] += 1

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def line(self, now: float | None = None) -> str | None:
        """The log line for what was rejected since the last line, if one is due."""
        now = time.monotonic() if now is None else now
        if now - self._last_log < self.period or not any(self._since.values()):
            return None
        self._last_log = now
        parts = [f"{n} {r.value}" for r, n in self._since.items() if n]
        self._since = dict.fromkeys(Reason, 0)
        return (f"rejected {self.what} in the last second: {', '.join(parts)} (totals on "
                "diagnostics, rejected_*)")

    def diagnostics(self, prefix: str = "rejected") -> dict[str, int]:
        """``{"rejected_<reason>": count}`` for every reason (zeros included)."""
        return {f"{prefix}_{r.value}": n for r, n in self.counts.items()}
