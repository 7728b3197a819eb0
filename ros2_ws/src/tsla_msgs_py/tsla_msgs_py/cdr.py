"""The loop's three messages in CDR, read and written without rclpy's conversion (no ROS import).

Why: rclpy turns every received message into Python message objects (a constructor and a
property setter per nested field) and back for every publish. Measured here (``make bench``,
"Where the time goes"): 32-34 us to take one ``JointState`` or ``WrenchStamped`` and 11-17
us to publish one, against 1-2 us for the :mod:`struct` calls below; a lockstep step takes
six messages and publishes five. So the loop's nodes subscribe with ``raw=True`` and
publish ``bytes`` (rclpy's ``publish_raw``): the wire format is unchanged, and any other
node, bag or tool reads the same messages.

The format is the one rosbag2 and every ROS 2 RMW use for these types: OMG XCDR version 1
("plain CDR"), a 4-byte encapsulation header (``00 01`` little-endian, ``00 00``
big-endian, two option bytes), then the fields in order, each aligned to its size
counted from the end of the header; a string is a ``uint32`` length that counts its NUL
terminator, the bytes, the NUL; a sequence a ``uint32`` count, then the elements.

- ``sensor_msgs/JointState``: ``int32 sec, uint32 nanosec, string frame_id,
  string[] name, float64[] position, float64[] velocity, float64[] effort``;
- ``geometry_msgs/WrenchStamped``: the header, then ``force.{x,y,z}, torque.{x,y,z}``
  (``float64``, 8-aligned);
- ``rosgraph_msgs/Clock``: ``int32 sec, uint32 nanosec``.

Reading raises :class:`~tsla_msgs_py.errors.CdrError` for bytes that are not such a
message (short, lengths past the end, invalid UTF-8) and
:class:`~tsla_msgs_py.errors.CdrUnsupportedError` for another encapsulation (XCDR2), which
the caller hands to rclpy's deserializer instead. The tests check every function against
rclpy's own ``serialize_message`` / ``deserialize_message``.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from tsla_msgs_py.errors import CdrError, CdrUnsupportedError

__all__ = [
    "JointStateEncoder",
    "JointStateFields",
    "WrenchEncoder",
    "WrenchFields",
    "decode_clock",
    "decode_joint_state",
    "decode_wrench",
    "encode_clock",
]

ENCAPSULATION_LE = b"\x00\x01\x00\x00"
"""CDR_LE with no options: what this module writes (and what rmw_fastrtps writes here)."""

_ORDER = {b"\x00\x01": "<", b"\x00\x00": ">"}

JointStateFields = tuple[int, int, Sequence[str], Sequence[float], Sequence[float],
                         Sequence[float]]
"""``(sec, nanosec, name, position, velocity, effort)`` of a ``JointState``."""

WrenchFields = tuple[int, int, str, float, float, float, float, float, float]
"""``(sec, nanosec, frame_id, force.x, force.y, force.z, torque.x, torque.y, torque.z)``."""


def _order(data: bytes) -> str:
    if len(data) < 4:
        raise CdrError(f"{len(data)} bytes: shorter than the 4-byte CDR header")
    order = _ORDER.get(data[:2])
    if order is None:
        raise CdrUnsupportedError(f"encapsulation {data[:2].hex()}: not XCDR1 (00 00 or 00 01)")
    return order


def _cstring(s: str) -> bytes:
    raw = s.encode()
    if b"\x00" in raw:
        raise CdrError(f"string {s!r} contains a NUL byte: CDR strings cannot")
    return struct.pack("<I", len(raw) + 1) + raw + b"\x00"


def _pad(offset: int, align: int) -> bytes:
    """Zero bytes that bring body offset ``offset`` to a multiple of ``align``."""
    return b"\x00" * (-offset % align)


# --------------------------------------------------------------------------- reading
class _Reader:
    """A walk over a CDR body; offsets count from the end of the header."""

    __slots__ = ("data", "end", "order", "pos")

    def __init__(self, data: bytes) -> None:
        self.order = _order(data)
        self.data = data
        self.pos = 4
        self.end = len(data)

    def _need(self, n: int, what: str) -> None:
        if self.pos + n > self.end:
            raise CdrError(f"{what} at byte {self.pos} needs {n} bytes; the message has "
                           f"{self.end}")

    def align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def u32(self, what: str) -> int:
        self.align(4)
        self._need(4, what)
        (v,) = struct.unpack_from(self.order + "I", self.data, self.pos)
        self.pos += 4
        return int(v)

    def stamp(self) -> tuple[int, int]:
        self._need(8, "header.stamp")
        sec, nsec = struct.unpack_from(self.order + "iI", self.data, self.pos)
        self.pos += 8
        return int(sec), int(nsec)

    def string(self, what: str) -> str:
        n = self.u32(what)
        self._need(n, what)
        raw = self.data[self.pos:self.pos + n]
        self.pos += n
        if n and raw[-1] != 0:
            raise CdrError(f"{what} at byte {self.pos - n}: no NUL terminator")
        try:
            return raw[:-1].decode() if n else ""
        except UnicodeDecodeError as exc:
            raise CdrError(f"{what}: not UTF-8 ({exc.reason})") from None

    def doubles(self, what: str) -> tuple[float, ...]:
        n = self.u32(what)
        if n:
            self.align(8)
        self._need(8 * n, what)
        values = struct.unpack_from(f"{self.order}{n}d", self.data, self.pos)
        self.pos += 8 * n
        return values


# The plant's own sample: frame_id "", names [cart, pole], two of each: one unpack.
_PLANT_SAMPLE = struct.Struct("<4xiII1s3xII5s3xI5s3xI2dI4x2dI4x2d")
_CART, _POLE = b"cart\x00", b"pole\x00"
_NAMES = ("cart", "pole")


def decode_joint_state(data: bytes) -> JointStateFields:
    """CDR bytes of a ``sensor_msgs/JointState`` -> its fields (``frame_id`` skipped).

    Raises
    ------
    CdrError
        The bytes are not a JointState (the message says where it stops making sense).
    CdrUnsupportedError
        Another encapsulation than XCDR1.
    """
    if len(data) == _PLANT_SAMPLE.size and data[:2] == b"\x00\x01":
        (sec, nsec, flen, fnul, count, l1, n1, l2, n2, pc, p0, p1, vc, v0, v1, ec, e0,
         e1) = _PLANT_SAMPLE.unpack(data)
        if (flen == 1 and count == 2 and l1 == 5 and l2 == 5 and n1 == _CART
                and n2 == _POLE and pc == 2 and vc == 2 and ec == 2 and fnul == b"\x00"):
            return sec, nsec, _NAMES, (p0, p1), (v0, v1), (e0, e1)
    r = _Reader(data)
    sec, nsec = r.stamp()
    r.string("header.frame_id")
    count = r.u32("name")
    if 4 * count > r.end - r.pos:
        raise CdrError(f"name: {count} strings cannot fit in {r.end} bytes")
    names = [r.string(f"name[{i}]") for i in range(count)]
    return (sec, nsec, names, r.doubles("position"), r.doubles("velocity"),
            r.doubles("effort"))


def decode_wrench(data: bytes) -> WrenchFields:
    """CDR bytes of a ``geometry_msgs/WrenchStamped`` -> its fields.

    Raises
    ------
    CdrError, CdrUnsupportedError
        As :func:`decode_joint_state`.
    """
    r = _Reader(data)
    sec, nsec = r.stamp()
    frame_id = r.string("header.frame_id")
    r.align(8)
    r._need(48, "wrench")
    fx, fy, fz, tx, ty, tz = struct.unpack_from(r.order + "6d", data, r.pos)
    return sec, nsec, frame_id, fx, fy, fz, tx, ty, tz


_CLOCK = struct.Struct("<4xiI")


def decode_clock(data: bytes) -> tuple[int, int]:
    """CDR bytes of a ``rosgraph_msgs/Clock`` -> ``(sec, nanosec)``.

    Raises
    ------
    CdrError, CdrUnsupportedError
        As :func:`decode_joint_state`.
    """
    order = _order(data)
    if len(data) < 12:
        raise CdrError(f"{len(data)} bytes: a Clock needs 12")
    if order == "<":
        sec, nsec = _CLOCK.unpack_from(data)
    else:
        sec, nsec = struct.unpack_from(">iI", data, 4)
    return int(sec), int(nsec)


# --------------------------------------------------------------------------- writing
def encode_clock(sec: int, nanosec: int) -> bytes:
    """``rosgraph_msgs/Clock`` -> CDR bytes (little-endian)."""
    return _CLOCK_OUT.pack(ENCAPSULATION_LE, sec, nanosec)


_CLOCK_OUT = struct.Struct("<4siI")


class WrenchEncoder:
    """``geometry_msgs/WrenchStamped`` with a fixed ``frame_id`` -> CDR bytes, one
    :meth:`struct.Struct.pack` per message."""

    def __init__(self, frame_id: str = "") -> None:
        head = _cstring(frame_id)
        head += _pad(8 + len(head), 8)
        self.frame_id = frame_id
        self._head = head
        self._struct = struct.Struct(f"<4siI{len(head)}s6d")

    def __call__(self, sec: int, nanosec: int, fx: float = 0.0, fy: float = 0.0,
                 fz: float = 0.0, tx: float = 0.0, ty: float = 0.0,
                 tz: float = 0.0) -> bytes:
        return self._struct.pack(ENCAPSULATION_LE, sec, nanosec, self._head, fx, fy, fz,
                                 tx, ty, tz)


class JointStateEncoder:
    """``sensor_msgs/JointState`` with fixed names (and ``frame_id``) -> CDR bytes: a
    position, a velocity and an effort per name, one :meth:`struct.Struct.pack` per
    message."""

    def __init__(self, names: Sequence[str] = _NAMES, frame_id: str = "") -> None:
        n = len(names)
        self.names = tuple(names)
        self.size = n
        body = _cstring(frame_id)  # after sec, nanosec: body offset 8
        body += _pad(8 + len(body), 4) + struct.pack("<I", n)
        for name in names:
            body += _pad(8 + len(body), 4) + _cstring(name)
        offset = 8 + len(body)
        parts = []
        for _ in range(3):  # position, velocity, effort: count, then n doubles 8-aligned
            count = _pad(offset, 4) + struct.pack("<I", n)
            offset += len(count)
            if n:
                count += _pad(offset, 8)
                offset = offset + -offset % 8 + 8 * n
            parts.append(count)
        body += parts[0]
        self._c1, self._c2, self._c3 = body, parts[1], parts[2]
        self._struct = struct.Struct(f"<4siI{len(body)}s{n}d{len(parts[1])}s{n}d"
                                     f"{len(parts[2])}s{n}d")

    def __call__(self, sec: int, nanosec: int, position: Sequence[float],
                 velocity: Sequence[float], effort: Sequence[float]) -> bytes:
        return self._struct.pack(ENCAPSULATION_LE, sec, nanosec, self._c1, *position,
                                 self._c2, *velocity, self._c3, *effort)
