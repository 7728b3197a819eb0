"""The raw rclpy programs' messages (:mod:`raw_rclpy`, :mod:`raw_composed`): the driver's
sample as a message object, or as CDR bytes built by hand for ``--wire bytes`` (XCDR1
little-endian, with code of its own here, not the project's ``tsla_msgs_py.cdr``)."""

from __future__ import annotations

import functools
import struct
from typing import Any


def stamp_to_k(stamp: Any) -> int:
    """The sample number k of a driver's stamp (k ms)."""
    return int(stamp.sec * 1000 + stamp.nanosec // 1_000_000)


# --wire bytes: the CDR (XCDR1 little-endian) of the two messages, by hand
_CDR_STAMP = struct.Struct("<iI")
_CDR_JS = struct.Struct("<4siI40s2dI4x2dI4x2d")  # header, frame_id "", names [cart, pole]
_CDR_JS_NAMES = (struct.pack("<I", 1) + bytes(4) + struct.pack("<II", 2, 5) + b"cart" + bytes(4)
                 + struct.pack("<I", 5) + b"pole" + bytes(4) + struct.pack("<I", 2))
_CDR_WRENCH = struct.Struct("<4s8sI4x6d")  # header (frame_id "", padded), wrench
_LE = b"\x00\x01\x00\x00"


def sample_bytes(k: int) -> bytes:
    """The driver's sample k as CDR bytes (the same values as :func:`sample`)."""
    return _CDR_JS.pack(_LE, k // 1000, (k % 1000) * 1_000_000, _CDR_JS_NAMES,
                        0.0, 3.14159, 2, 0.0, 0.0, 2, 0.0, 0.0)


def wrench_bytes(stamp: bytes, force: float) -> bytes:
    """A WrenchStamped with the 8 stamp bytes of a received message."""
    return _CDR_WRENCH.pack(_LE, stamp, 1, force, 0.0, 0.0, 0.0, 0.0, 0.0)


def bytes_to_k(data: bytes) -> int:
    sec, nsec = _CDR_STAMP.unpack_from(data, 4)
    return int(sec * 1000 + nsec // 1_000_000)


@functools.cache
def _sample_types() -> tuple[Any, Any]:
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import JointState

    return Time, JointState


def sample(k: int) -> Any:
    """The driver's sample k: a JointState as the plant's, stamped k ms."""
    Time, JointState = _sample_types()
    msg = JointState()
    msg.header.stamp = Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000)
    msg.name = ["cart", "pole"]
    msg.position = [0.0, 3.14159]
    msg.velocity = [0.0, 0.0]
    msg.effort = [0.0, 0.0]
    return msg
