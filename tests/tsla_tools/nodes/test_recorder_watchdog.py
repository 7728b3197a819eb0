"""The recorder's stop is bounded even when its own thread never comes back from a call into
rcl or DDS: its watchdog closes the bag (complete: summary, metadata.yaml, every message
taken), prints every thread's stack into the log and ends the process with the watchdog's
exit code; the launcher and the runners call a bag complete by what it holds (its summary
and metadata.yaml), whatever the exit code.

The stuck call is made stuck on purpose here (``take_queued`` blocks for ever), in a
recorder process of its own, so that the watchdog's ``os._exit`` ends that process only."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from helpers import RecorderCounts, spin_until, warm_up
from rosbags.highlevel import AnyReader

from tsla_msgs_py.signals import WATCHDOG_EXIT
from tsla_tools.bag import BagWriter
from tsla_tools.launch.stopping import recorder_problem

STUCK_RECORDER = r"""
import sys, threading, time
from tsla_msgs_py.node import overrides
from tsla_msgs_py.runtime import run_node
from tsla_tools.nodes import recorder_node
from tsla_tools.nodes.recorder_stop import spin_then_drain

class Stuck(recorder_node.Recorder):
    def take_queued(self, cutoff_ns, budget_s=1.5):  # a call that never returns
        print("taking the queue", file=sys.stderr, flush=True)
        threading.Event().wait()
        return 0

params = overrides({"output": sys.argv[1], "topics": ["/watchdog_test/joint_states"],
                    "discovery_period": 0.2})
sys.exit(run_node(lambda: Stuck(parameter_overrides=params), args=[], body=spin_then_drain))
"""


TOPIC = "/watchdog_test/joint_states"
SENT = 200


@pytest.mark.ros
def test_a_recorder_stuck_in_its_stop_has_its_bag_closed_by_the_watchdog(
        ros_node: Any, tmp_path: Path) -> None:
    from sensor_msgs.msg import JointState

    from tsla_msgs_py.convert import state_to_joint_state
    from tsla_msgs_py.qos import STATE_QOS

    bag = tmp_path / "bag"
    log = tmp_path / "recorder.log"
    with log.open("wb") as err:
        proc = subprocess.Popen([sys.executable, "-c", STUCK_RECORDER, str(bag)],
                                stdout=err, stderr=subprocess.STDOUT)
    node = ros_node
    pub = node.create_publisher(JointState, TOPIC, STATE_QOS)

    def send(k: int) -> None:
        pub.publish(state_to_joint_state((float(k), 0.0, 3.0, 0.0), time.time_ns(), 0.0))

    try:
        assert spin_until(node, lambda: pub.get_subscription_count() >= 1, 60.0), \
            log.read_text()
        counts = RecorderCounts(node)
        warm_up(node, lambda: send(-1), lambda: counts.written(TOPIC) >= 1)
        for k in range(SENT):
            send(k)
        assert counts.wait({TOPIC: SENT}, 30.0), (counts.values, log.read_text())
        counts.close()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = log.read_text()
    assert code == WATCHDOG_EXIT, text
    assert "taking the queue" in text
    assert "closing it from the watchdog" in text and "bag closed by the watchdog" in text
    # every thread's stack, the stuck one included, where it is stuck
    assert "(most recent call first)" in text and "in take_queued" in text, text
    # the bag is complete (metadata.yaml, an MCAP with its summary) and holds every message
    # taken before the stop, in order, as an independent reader sees it
    assert (bag / "metadata.yaml").is_file()
    assert recorder_problem(code, bag) is None
    with AnyReader([bag]) as reader:
        values = [int(reader.deserialize(raw, c.msgtype).position[0])
                  for c, _, raw in reader.messages()]
    assert [v for v in values if v >= 0] == list(range(SENT))


def _bag(path: Path, close: bool) -> Path:
    writer = BagWriter(path)
    writer.add_topic("/t", "std_msgs/msg/Empty")
    writer.write("/t", b"\x00\x01\x00\x00", 1_000)
    if close:
        writer.close()
    else:
        writer.flush()  # a chunk on disk, but no summary and no metadata.yaml
    return path


def test_a_bag_counts_as_complete_after_a_bad_stop_only_when_it_is(tmp_path: Path) -> None:
    whole = _bag(tmp_path / "whole", close=True)
    cut = _bag(tmp_path / "cut", close=False)
    assert recorder_problem(0, None) is None
    # closed by the watchdog, or killed after its close (a stuck shutdown): complete
    assert recorder_problem(WATCHDOG_EXIT, whole) is None
    assert recorder_problem(-9, whole) is None
    for code in (WATCHDOG_EXIT, -9):  # killed before its close: up to its last chunk
        problem = recorder_problem(code, cut)
        assert problem is not None and str(cut) in problem and str(code) in problem
        assert "incomplete" in problem


HUNG_NODE = r"""
import sys, time
from rclpy.node import Node
from tsla_msgs_py.runtime import run_nodes

def hang(nodes, stop):
    print("up", file=sys.stderr, flush=True)
    while True:  # ignores its stop: the launcher has to kill it
        time.sleep(0.05)

sys.exit(run_nodes([lambda: Node("hung_node_test")], hang, args=[]))
"""


@pytest.mark.ros
def test_a_node_that_overruns_its_stop_prints_its_stacks_before_the_kill(
        tmp_path: Path) -> None:
    from tsla_tools.launch.stopping import kill_with_stacks

    log = tmp_path / "node.log"
    with log.open("wb") as err:
        proc = subprocess.Popen([sys.executable, "-c", HUNG_NODE], stdout=err,
                                stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while b"up" not in log.read_bytes():
            assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        with pytest.raises(subprocess.TimeoutExpired):
            proc.wait(timeout=1.0)
        kill_with_stacks(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = log.read_text()
    assert proc.returncode == -signal.SIGKILL
    assert "stopping: SIGINT received" in text
    assert "(most recent call first)" in text and "in hang" in text, text
