"""The CDR codec of the loop's messages against rclpy's own serializer (the reference), both
ways, and the input checks on CDR bytes against the same checks on message objects."""

from __future__ import annotations

import math
import random
import struct
from typing import Any

import pytest
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from tsla_msgs_py import cdr
from tsla_msgs_py.errors import CdrError, CdrUnsupportedError
from tsla_msgs_py.inputs import Reason, read_disturbance, read_force, read_joint_state

SPECIALS = [0.0, -0.0, 1.5, -2.25e-300, 1e308, math.inf, -math.inf, math.nan, 5e-324]
NAMES = ["cart", "pole", "", "wheel", "π-joint", "a" * 37, "pole ", "Cart"]


def _same(a: float, b: float) -> bool:
    return struct.pack("<d", a) == struct.pack("<d", b)  # NaN and -0.0 exactly


def _doubles(rng: random.Random, n: int) -> list[float]:
    return [rng.choice(SPECIALS) if rng.random() < 0.3 else rng.uniform(-1e3, 1e3)
            for _ in range(n)]


def random_joint_state(rng: random.Random) -> JointState:
    m = JointState()
    m.header.stamp.sec = rng.choice([0, 1, 2**31 - 1, -1, -(2**31), rng.randrange(10**6)])
    m.header.stamp.nanosec = rng.choice([0, 999_999_999, 2**32 - 1, rng.randrange(10**9)])
    m.header.frame_id = rng.choice(["", "base", "ü" * rng.randrange(9)])
    m.name = [rng.choice(NAMES) for _ in range(rng.randrange(5))]
    m.position = _doubles(rng, rng.randrange(5))
    m.velocity = _doubles(rng, rng.randrange(5))
    m.effort = _doubles(rng, rng.randrange(5))
    return m


def plant_sample(k: int, rng: random.Random) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 5_000_000, 10**9)
    m.name = ["cart", "pole"]
    m.position, m.velocity = _doubles(rng, 2), _doubles(rng, 2)
    m.effort = [rng.uniform(-20, 20), 0.0]
    return m


def random_wrench(rng: random.Random) -> WrenchStamped:
    w = WrenchStamped()
    w.header.stamp.sec = rng.choice([0, 3, -5, 2**31 - 1])
    w.header.stamp.nanosec = rng.choice([0, 5_000_000, 2**32 - 1])
    w.header.frame_id = rng.choice(["", "lqr", "disturbance", "mpc", "x" * 13, "ß"])
    f, t = _doubles(rng, 3), _doubles(rng, 3)
    w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = f
    w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = t
    return w


def js_fields(m: JointState) -> tuple[Any, ...]:
    return (m.header.stamp.sec, m.header.stamp.nanosec, list(m.name), list(m.position),
            list(m.velocity), list(m.effort))


def assert_js(got: cdr.JointStateFields, m: JointState) -> None:
    want = js_fields(m)
    assert got[:2] == want[:2] and list(got[2]) == want[2]
    for g, w in zip(got[3:], want[3:]):
        assert len(g) == len(w) and all(_same(a, b) for a, b in zip(g, w))


# ------------------------------------------------------------------ reading rclpy's bytes
def test_decode_joint_state_reads_what_rclpy_writes() -> None:
    rng = random.Random(1)
    for _ in range(400):
        m = random_joint_state(rng)
        assert_js(cdr.decode_joint_state(serialize_message(m)), m)


def test_the_plant_sample_fast_path_reads_what_the_general_walk_reads() -> None:
    rng = random.Random(2)
    for k in range(200):
        m = plant_sample(k, rng)
        data = serialize_message(m)
        assert len(data) == 116  # the one-unpack layout
        assert_js(cdr.decode_joint_state(data), m)
        m.header.frame_id = "f"  # one byte more: the general walk
        assert_js(cdr.decode_joint_state(serialize_message(m)), m)


def test_decode_wrench_and_clock_read_what_rclpy_writes() -> None:
    rng = random.Random(3)
    for _ in range(300):
        w = random_wrench(rng)
        got = cdr.decode_wrench(serialize_message(w))
        assert got[:3] == (w.header.stamp.sec, w.header.stamp.nanosec, w.header.frame_id)
        want = (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z, w.wrench.torque.x,
                w.wrench.torque.y, w.wrench.torque.z)
        assert all(_same(a, b) for a, b in zip(got[3:], want))
    for sec, nsec in ((0, 0), (12, 5_000_000), (2**31 - 1, 2**32 - 1), (-(2**31), 7)):
        c = Clock()
        c.clock.sec, c.clock.nanosec = sec, nsec
        assert cdr.decode_clock(serialize_message(c)) == (sec, nsec)


def test_big_endian_cdr_is_read_too() -> None:
    # written by hand (rclpy writes little-endian only): header 00 00, then big-endian
    clock = b"\x00\x00\x00\x00" + struct.pack(">iI", 7, 9)
    assert cdr.decode_clock(clock) == (7, 9)
    wrench = (b"\x00\x00\x00\x00" + struct.pack(">iII", -3, 11, 4) + b"lqr\x00"
              + struct.pack(">6d", 1.5, 2.0, 3.0, 4.0, 5.0, -6.0))
    assert cdr.decode_wrench(wrench) == (-3, 11, "lqr", 1.5, 2.0, 3.0, 4.0, 5.0, -6.0)
    js = (b"\x00\x00\x00\x00" + struct.pack(">iII", 1, 2, 1) + b"\x00\x00\x00\x00"
          + struct.pack(">II", 1, 2) + b"x\x00\x00\x00" + struct.pack(">I", 1)
          + struct.pack(">d", 0.5) + struct.pack(">I", 0) + struct.pack(">I", 1)
          + struct.pack(">d", -1.0))
    # body offsets: name count at 16, its length at 20, "x" NUL at 24, pad to 28, position
    # count 28, its double at 32, velocity count 40 (empty), effort count 44, its double 48
    assert cdr.decode_joint_state(js) == (1, 2, ["x"], (0.5,), (), (-1.0,))


def test_other_encapsulations_are_unsupported_not_misread() -> None:
    data = bytearray(serialize_message(plant_sample(3, random.Random(4))))
    for head in (b"\x00\x07", b"\x00\x06", b"\x00\x03", b"\x01\x01"):
        data[:2] = head
        with pytest.raises(CdrUnsupportedError, match=head.hex()):
            cdr.decode_joint_state(bytes(data))
    with pytest.raises(CdrUnsupportedError):
        cdr.decode_clock(b"\x00\x07\x00\x00" + bytes(8))


def test_every_truncation_is_a_cdr_error_that_says_where() -> None:
    rng = random.Random(5)
    for m in (plant_sample(1, rng), random_joint_state(rng), random_wrench(rng), Clock()):
        data = serialize_message(m)
        decode = {JointState: cdr.decode_joint_state, WrenchStamped: cdr.decode_wrench,
                  Clock: cdr.decode_clock}[type(m)]
        for n in range(len(data)):
            with pytest.raises(CdrError, match="bytes"):
                decode(data[:n])


def test_absurd_counts_and_bad_strings_are_refused_cheaply() -> None:
    head = b"\x00\x01\x00\x00" + struct.pack("<iII", 0, 0, 1) + b"\x00\x00\x00\x00"
    with pytest.raises(CdrError, match="cannot fit"):
        cdr.decode_joint_state(head + struct.pack("<I", 2**31))
    with pytest.raises(CdrError, match="position"):
        cdr.decode_joint_state(head + struct.pack("<II", 0, 2**30))
    with pytest.raises(CdrError, match="UTF-8"):
        cdr.decode_wrench(b"\x00\x01\x00\x00" + struct.pack("<iII", 0, 0, 3) + b"\xff\xfe\x00"
                          + bytes(5 + 48))
    with pytest.raises(CdrError, match="NUL"):
        cdr.decode_wrench(b"\x00\x01\x00\x00" + struct.pack("<iII", 0, 0, 3) + b"abc"
                          + bytes(5 + 48))


# ------------------------------------------------------------------ rclpy reads our bytes
def test_joint_state_encoder_writes_what_rclpy_reads() -> None:
    rng = random.Random(6)
    for _ in range(200):
        names = [rng.choice(NAMES) for _ in range(rng.randrange(5))]
        frame = rng.choice(["", "base", "ü"])
        enc = cdr.JointStateEncoder(names, frame)
        sec, nsec = rng.randrange(-(2**31), 2**31), rng.randrange(2**32)
        pos, vel, eff = (_doubles(rng, len(names)) for _ in range(3))
        m = deserialize_message(enc(sec, nsec, pos, vel, eff), JointState)
        assert m.header.frame_id == frame
        want = JointState()
        want.header.stamp.sec, want.header.stamp.nanosec = sec, nsec
        want.name, want.position, want.velocity, want.effort = names, pos, vel, eff
        assert_js(cdr.decode_joint_state(serialize_message(m)), want)
        assert_js(tuple(js_fields(m)), want)  # type: ignore[arg-type]


def test_the_plant_encoder_is_byte_for_byte_rclpys_but_for_padding() -> None:
    rng = random.Random(7)
    enc = cdr.JointStateEncoder()
    for k in range(50):
        m = plant_sample(k, rng)
        ours = enc(m.header.stamp.sec, m.header.stamp.nanosec, m.position, m.velocity,
                   m.effort)
        theirs = serialize_message(m)
        assert len(ours) == len(theirs) == 116
        pad = {17, 18, 19, 33, 34, 35, 45, 46, 47, 72, 73, 74, 75, 96, 97, 98, 99}
        assert all(a == b for i, (a, b) in enumerate(zip(ours, theirs)) if i not in pad)


def test_wrench_and_clock_encoders_write_what_rclpy_reads() -> None:
    rng = random.Random(8)
    for frame in ("", "a", "lqr", "disturbance", "x" * 8, "ü"):
        enc = cdr.WrenchEncoder(frame)
        for _ in range(20):
            v = _doubles(rng, 6)
            w = deserialize_message(enc(5, 6, *v), WrenchStamped)
            assert (w.header.stamp.sec, w.header.stamp.nanosec, w.header.frame_id) == \
                (5, 6, frame)
            got = (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z, w.wrench.torque.x,
                   w.wrench.torque.y, w.wrench.torque.z)
            assert all(_same(a, b) for a, b in zip(got, v))
    c = deserialize_message(cdr.encode_clock(2**31 - 1, 2**32 - 1), Clock)
    assert (c.clock.sec, c.clock.nanosec) == (2**31 - 1, 2**32 - 1)
    with pytest.raises(CdrError, match="NUL"):
        cdr.WrenchEncoder("a\x00b")


# ------------------------------------------------------------------ the checks on bytes
def test_input_checks_on_bytes_equal_the_checks_on_objects() -> None:
    rng = random.Random(9)
    samples = [random_joint_state(rng) for _ in range(300)]
    samples += [plant_sample(k, rng) for k in range(100)]
    for m in samples:
        assert read_joint_state(serialize_message(m)) == _eq(read_joint_state(m))
    for _ in range(300):
        w = random_wrench(rng)
        data = serialize_message(w)
        assert read_force(data) == _eq(read_force(w))
        assert read_force(data, 50.0) == _eq(read_force(w, 50.0))
        assert read_disturbance(data) == _eq(read_disturbance(w))


class _eq:  # noqa: N801 - a value that compares NaN equal to NaN
    def __init__(self, v: Any) -> None:
        self.v = v

    def __eq__(self, other: object) -> bool:
        if isinstance(self.v, Reason) or isinstance(other, Reason):
            return self.v is other
        assert isinstance(other, tuple)
        return len(other) == len(self.v) and all(
            a == b or (isinstance(a, float) and _same(a, b)) for a, b in zip(other, self.v))

    def __repr__(self) -> str:
        return repr(self.v)


def test_garbage_bytes_are_malformed_inputs_not_exceptions() -> None:
    rng = random.Random(10)
    good = serialize_message(plant_sample(1, rng))
    for _ in range(300):
        junk = bytes(rng.randrange(256) for _ in range(rng.randrange(130)))
        if rng.random() < 0.5:
            junk = b"\x00\x01\x00\x00" + junk
        for read in (read_joint_state, read_force, read_disturbance):
            got = read(junk)
            assert isinstance(got, (Reason, tuple))
    assert read_joint_state(good[:60]) is Reason.MALFORMED
    assert read_force(b"") is Reason.MALFORMED
    # another encapsulation goes to rclpy's reader: an answer, never an exception
    assert isinstance(read_joint_state(b"\x00\x07" + good[2:]), (Reason, tuple))
