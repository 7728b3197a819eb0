"""Recorder and replay nodes as real processes (isolated ROS_DOMAIN_ID, all stopped)."""

from __future__ import annotations

import itertools
import signal
import statistics
import time
from pathlib import Path
from typing import Any

import pytest
from helpers import RecorderCounts, spin_until, start_node, stop, warm_up
from rosbags.highlevel import AnyReader

from tsla_tools.bag import BagReader, BagWriter

pytestmark = [pytest.mark.ros, pytest.mark.slow]

N = 300


@pytest.fixture()
def node(rclpy_context: None) -> Any:
    from rclpy.node import Node

    n = Node(f"bag_test_{time.monotonic_ns()}")
    yield n
    n.destroy_node()


def _publish(node: Any, n: int, hz: float) -> dict[str, int]:
    """Warm up until the recorder has written one of each (position / force -1), then
    publish n JointState (position[0] = i) and n WrenchStamped on cmd_force, at ``hz``
    (a source's pace). Returns what the recorder must hold per topic, warm-ups included."""
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    from tsla_msgs_py.convert import force_to_wrench, state_to_joint_state
    from tsla_msgs_py.qos import COMMAND_QOS, STATE_QOS

    js = node.create_publisher(JointState, "joint_states", STATE_QOS)
    cf = node.create_publisher(WrenchStamped, "cmd_force", COMMAND_QOS)
    assert spin_until(node, lambda: js.get_subscription_count() >= 1
                      and cf.get_subscription_count() >= 1, 20.0), "recorder never subscribed"
    counts = RecorderCounts(node)

    def send_both() -> None:
        stamp = time.time_ns()
        js.publish(state_to_joint_state((-1.0, 0.0, 3.0, 0.0), stamp, 0.0))
        cf.publish(force_to_wrench(-1.0, stamp))

    warm = warm_up(node, send_both, lambda: counts.written("/joint_states") >= 1
                   and counts.written("/cmd_force") >= 1)
    counts.close()
    period = 1.0 / hz
    start = time.monotonic()
    for i in range(n):
        stamp = time.time_ns()
        js.publish(state_to_joint_state((float(i), 0.0, 3.0, 0.0), stamp, 0.0))
        cf.publish(force_to_wrench(float(i), stamp))
        delay = start + (i + 1) * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)  # the source's pace
    js.wait_for_all_acked()
    cf.wait_for_all_acked()
    return {"/joint_states": warm + n, "/cmd_force": warm + n}


def _recorder(out: Path, **extra: Any) -> Any:
    params = {"output": str(out), "topics": ["joint_states", "cmd_force"],
              "discovery_period": 0.2, **extra}
    return start_node("tsla_tools.nodes.recorder_node", params)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_stops_cleanly(node: Any, tmp_path: Path, sig: int) -> None:
    out = tmp_path / "rec"
    proc = _recorder(out)
    try:
        _publish(node, N, 400.0)  # acknowledged by the recorder's reader; then the signal
    finally:
        log = stop(proc, sig)
    assert proc.returncode == 0, log
    assert (out / "metadata.yaml").is_file(), log
    r = BagReader(out)
    msgs = list(r.messages())
    assert not r.truncated, r.error
    js = [m for m in msgs if m.topic == "/joint_states" and m.msg.position[0] >= 0]
    cf = [m for m in msgs if m.topic == "/cmd_force" and m.msg.wrench.force.x >= 0]
    assert [m.msg.position[0] for m in js] == [float(i) for i in range(N)]
    assert [m.msg.wrench.force.x for m in cf] == [float(i) for i in range(N)]
    for m in js:  # log = receive time, publish = send time, both wall clock ns
        assert 0 <= m.log_time_ns - m.publish_time_ns < 1_000_000_000
    with AnyReader([out]) as ar:  # the independent reader decodes the DDS bytes
        decoded = [ar.deserialize(raw, c.msgtype) for c, _, raw in ar.messages()]
    assert len(decoded) == len(msgs)
    assert sum(getattr(d, "position", [-1.0])[0] >= 0 for d in decoded) == N


def test_recorder_sigkill_leaves_readable_chunks(node: Any, tmp_path: Path) -> None:
    out = tmp_path / "killed"
    proc = _recorder(out, chunk_period=0.3)
    def on_disk() -> list[Any]:
        return list(BagReader(out).messages()) if (out / "killed_0.mcap").exists() else []

    try:
        _publish(node, N, 400.0)
        # the chunks closed by chunk_period are in the file: the last sample is readable
        assert spin_until(node, lambda: any(m.topic == "/joint_states"
                                            and m.msg.position[0] == N - 1
                                            for m in on_disk()), 30.0)
    finally:
        stop(proc, signal.SIGKILL)
    assert not (out / "metadata.yaml").exists()
    r = BagReader(out)
    msgs = list(r.messages())
    assert r.truncated and r.error
    assert [m.msg.position[0] for m in msgs if m.topic == "/joint_states"
            and m.msg.position[0] >= 0] == [float(i) for i in range(N)]
    assert sum(m.topic == "/cmd_force" and m.msg.wrench.force.x >= 0 for m in msgs) == N


def test_recorder_with_sim_time_stamps_each_message_with_the_clock_at_reception(
        node: Any, tmp_path: Path) -> None:
    """With ``use_sim_time`` a message's log time is the sim time at its reception (the
    newest /clock received before it), however late the batched drain writes it: here
    /clock k, then sample k, 20 ms apart, so the answer is the sample's own time; and a
    burst of 2,000 samples, sent as fast as possible, is recorded whole and in order."""
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from tsla_msgs_py.convert import ns_to_stamp, state_to_joint_state
    from tsla_msgs_py.qos import CLOCK_QOS, STATE_QOS

    out = tmp_path / "sim"
    proc = _recorder(out, topics=["joint_states"], use_sim_time=True)
    try:
        clock = node.create_publisher(Clock, "/clock", CLOCK_QOS)
        js = node.create_publisher(JointState, "joint_states", STATE_QOS)
        assert spin_until(node, lambda: js.get_subscription_count() >= 1
                          and clock.get_subscription_count() >= 1, 20.0), "no recorder"
        sim0 = 5_000_000_000
        _warm_up(node, clock, js, sim0)
        for k in range(40):
            t = sim0 + k * 5_000_000
            clock.publish(Clock(clock=ns_to_stamp(t)))
            time.sleep(0.01)
            js.publish(state_to_joint_state((float(k), 0.0, 3.0, 0.0), t, 0.0))
            time.sleep(0.01)
        for k in range(40, 2040):
            js.publish(state_to_joint_state((float(k), 0.0, 3.0, 0.0), sim0, 0.0))
        js.wait_for_all_acked(rclpy_duration(10.0))  # then the signal: it drains
    finally:
        log = stop(proc)
    assert proc.returncode == 0, log
    msgs = [m for m in BagReader(out).messages()
            if m.topic == "/joint_states" and m.msg.position[0] >= 0]
    assert [m.msg.position[0] for m in msgs] == [float(k) for k in range(2040)]
    paced = msgs[:40]
    assert [m.log_time_ns for m in paced] == [sim0 + k * 5_000_000 for k in range(40)]
    # the burst came after /clock 39: every message of it is timed by that clock
    assert {m.log_time_ns for m in msgs[40:]} == {sim0 + 39 * 5_000_000}


def _warm_up(node: Any, clock: Any, js: Any, sim0: int) -> None:
    """Pairs (position -1, 1 s before ``sim0``) until the recorder has written a sample: a
    writer can see the reader match before the reader's side has (a CI run lost the first
    30)."""
    from rosgraph_msgs.msg import Clock

    from tsla_msgs_py.convert import ns_to_stamp, state_to_joint_state

    def pair() -> None:
        clock.publish(Clock(clock=ns_to_stamp(sim0 - 1_000_000_000)))
        js.publish(state_to_joint_state((-1.0, 0.0, 3.0, 0.0), sim0 - 1_000_000_000, 0.0))

    counts = RecorderCounts(node)
    try:
        warm_up(node, pair, lambda: counts.written("/joint_states") >= 1)
    finally:
        counts.close()


def test_recorder_with_sim_time_times_a_lockstep_stream_exactly_with_one_clock_reader(
        node: Any, tmp_path: Path) -> None:
    """A lockstep plant's stream, as fast as it goes: /clock k, then sample k stamped k.
    Every sample's log time is its own stamp (the /clock received just before it), although
    the recorder drains in batches, many steps at once; /clock is recorded whole; and one
    reader does both (the recorder's only /clock subscription). The recorder's first
    reader kept one /clock (depth 1): in a lockstep run 30 % of the samples were timed by a
    /clock up to 26 steps old."""
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from tsla_msgs_py.convert import ns_to_stamp, state_to_joint_state
    from tsla_msgs_py.qos import CLOCK_QOS, STATE_QOS

    out = tmp_path / "lockstep"
    n, sim0, dt = 3000, 5_000_000_000, 5_000_000
    proc = _recorder(out, topics=["joint_states", "/clock"], use_sim_time=True)
    try:
        # the plant's /clock QoS, but as deep as the sample's: a burst this fast can
        # overrun a transport queue, and what a depth-1 writer drops is not the recorder's
        clock = node.create_publisher(Clock, "/clock", QoSProfile(
            history=CLOCK_QOS.history, depth=STATE_QOS.depth,
            reliability=CLOCK_QOS.reliability, durability=CLOCK_QOS.durability))
        js = node.create_publisher(JointState, "joint_states", STATE_QOS)
        assert spin_until(node, lambda: js.get_subscription_count() >= 1
                          and clock.get_subscription_count() >= 1, 20.0), "no recorder"
        _warm_up(node, clock, js, sim0)
        spin_until(node, lambda: False, 0.6)  # its discovery (0.2 s) subscribes to /clock
        readers = clock.get_subscription_count()
        for k in range(n):
            t = sim0 + k * dt
            clock.publish(Clock(clock=ns_to_stamp(t)))
            js.publish(state_to_joint_state((float(k), 0.0, 3.0, 0.0), t, 0.0))
        js.wait_for_all_acked(rclpy_duration(10.0))
        clock.wait_for_all_acked(rclpy_duration(10.0))  # then the signal: it drains
    finally:
        log = stop(proc)
    assert proc.returncode == 0, log
    msgs = list(BagReader(out).messages())
    samples = [m for m in msgs if m.topic == "/joint_states" and m.msg.position[0] >= 0]
    assert [m.msg.position[0] for m in samples] == [float(k) for k in range(n)]
    late = [(m.msg.position[0], m.log_time_ns) for m in samples
            if m.log_time_ns != sim0 + int(m.msg.position[0]) * dt]
    assert not late, f"{len(late)} of {n} samples not timed by their own /clock: {late[:5]}"
    clocks = [m.msg.clock.sec * 1_000_000_000 + m.msg.clock.nanosec
              for m in msgs if m.topic == "/clock"]
    assert clocks[-n:] == [sim0 + k * dt for k in range(n)]
    assert all(m.log_time_ns == sim0 + k * dt
               for k, m in enumerate([m for m in msgs if m.topic == "/clock"][-n:]))
    assert readers == 1


def rclpy_duration(seconds: float) -> Any:
    from rclpy.duration import Duration

    return Duration(nanoseconds=int(seconds * 1e9))


def _refused(params: dict[str, Any]) -> tuple[int | None, str]:
    """Start a recorder that must refuse to start; stop it whatever happens."""
    proc = start_node("tsla_tools.nodes.recorder_node", params)
    try:
        proc.wait(timeout=20)
    finally:
        log = stop(proc)
    return proc.returncode, log


def test_recorder_refuses_bad_parameters(tmp_path: Path) -> None:
    code, log = _refused({"output": str(tmp_path / "b"), "compression": "lz5"})
    assert code == 2 and "compression='lz5'" in log and "'zstd'" in log
    code, log = _refused({})
    assert code == 2 and "output is required" in log
    assert not list(Path.cwd().glob("*.mcap"))  # nothing was recorded into the cwd


def _synthetic_bag(path: Path, n: int, dt_ns: int) -> None:
    from rclpy.serialization import serialize_message

    from tsla_msgs_py.convert import state_to_joint_state

    t0 = 1_700_000_000_000_000_000
    with BagWriter(path) as w:
        from tsla_msgs_py.qos import STATE_QOS

        w.add_topic("/joint_states", "sensor_msgs/msg/JointState", qos=STATE_QOS)
        for i in range(n):
            data = serialize_message(state_to_joint_state((float(i), 0, 0, 0), t0 + i * dt_ns, 0))
            w.write("/joint_states", data, t0 + i * dt_ns, t0 + i * dt_ns)


def _play(node: Any, bag: Path, expect: int, timeout: float, **params: Any
          ) -> tuple[list[tuple[float, float]], Any]:
    from sensor_msgs.msg import JointState

    from tsla_msgs_py.qos import STATE_QOS

    # (when the replay published it [s]: the writer's source timestamp, so that this test
    # process's own scheduling stays out of the spacing, value)
    got: list[tuple[float, float]] = []
    sub = node.create_subscription(
        JointState, "joint_states",
        lambda m, info: got.append((info["source_timestamp"] * 1e-9, m.position[0])),
        STATE_QOS)
    proc = start_node("tsla_tools.nodes.replay_node",
                      {"bag": str(bag), "delay": 0.2, "wait_subscribers": 1, **params})
    try:
        spin_until(node, lambda: len(got) >= expect, timeout)
        if not params.get("loop"):
            deadline = time.monotonic() + 10
            while proc.poll() is None and time.monotonic() < deadline:
                spin_until(node, lambda: False, 0.1)
    finally:
        stop(proc)
        node.destroy_subscription(sub)
    return got, proc


def test_replay_spacing_rate_and_loop(node: Any, tmp_path: Path) -> None:
    n, dt = 60, 20_000_000  # 50 Hz for 1.18 s
    bag = tmp_path / "syn"
    _synthetic_bag(bag, n, dt)
    recorded = (n - 1) * dt / 1e9

    got, proc = _play(node, bag, n, 15)
    assert proc.returncode == 0
    assert [v for _, v in got] == [float(i) for i in range(n)]  # count and order
    gaps = [b[0] - a[0] for a, b in itertools.pairwise(got)]
    errors = [abs(g - dt / 1e9) for g in gaps]
    # the pacing itself is tested without a clock (test_replay_schedule.py); the figures
    # of this run are printed, not asserted: a loaded machine stretches a wall-clock gap
    print(f"replay rate 1: median |gap error| {statistics.median(errors) * 1e3:.2f} ms, "
          f"max {max(errors) * 1e3:.2f} ms, duration {got[-1][0] - got[0][0]:.4f} s vs "
          f"{recorded:.4f} s")

    got2, _ = _play(node, bag, n, 15, rate=2.0)
    assert [v for _, v in got2] == [float(i) for i in range(n)]
    print(f"replay rate 2: duration {got2[-1][0] - got2[0][0]:.4f} s vs {recorded / 2:.4f} s")

    got3, _ = _play(node, bag, 2 * n + 5, 20, loop=True, rate=4.0)
    values = [v for _, v in got3]
    assert len(values) >= 2 * n + 5
    assert values[:2 * n] == [float(i) for i in range(n)] * 2
