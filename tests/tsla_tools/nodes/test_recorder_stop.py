"""``tsla record DIR`` stopped by SIGINT or SIGTERM while the graph keeps publishing:
the bag is closed within a second or two (not when the graph goes quiet), holds every
message received before the signal, and opens in rosbags and in the mcap reader."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from helpers import RecorderCounts, spin_until, warm_up
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from tsla_tools.bag import BagReader

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[3]
TSLA = ROOT / ".venv" / "bin" / "tsla"
TOPIC = "/stop_test/joint_states"
BEFORE = 3000
"""Messages published (and acknowledged by the recorder) before the signal."""
HZ = 2000.0
CLOSE_BUDGET_S = 3.0
"""The recorder's share of the launcher's stop budget (60 % of 5 s)."""


@pytest.fixture()
def node(rclpy_context: None) -> Any:
    from rclpy.node import Node

    n = Node(f"recorder_stop_test_{time.monotonic_ns()}")
    yield n
    n.destroy_node()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_record_closes_at_once_with_every_message_received_before_the_signal(
        node: Any, tmp_path: Path, sig: int) -> None:
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState

    from tsla_msgs_py.convert import state_to_joint_state
    from tsla_msgs_py.qos import STATE_QOS

    out = tmp_path / "rec"
    proc = subprocess.Popen([str(TSLA), "record", str(out), "--topics", TOPIC,
                             "--discovery-period", "0.2"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    pub = node.create_publisher(JointState, TOPIC, STATE_QOS)
    done = threading.Event()

    def send(k: int) -> None:
        pub.publish(state_to_joint_state((float(k), 0.0, 3.0, 0.0), time.time_ns(), 0.0))

    def keep_publishing() -> None:  # the graph does not stop with the recorder
        k, start = BEFORE, time.monotonic()
        while not done.is_set():
            send(k)
            k += 1
            delay = start + (k - BEFORE) / HZ - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    thread = threading.Thread(target=keep_publishing)
    try:
        assert spin_until(node, lambda: pub.get_subscription_count() >= 1, 30.0), \
            "the recorder never subscribed"
        counts = RecorderCounts(node)
        warm_up(node, lambda: send(-1), lambda: counts.written(TOPIC) >= 1)
        counts.close()
        start = time.monotonic()
        for k in range(BEFORE):
            send(k)
            delay = start + (k + 1) / HZ - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        assert pub.wait_for_all_acked(Duration(seconds=10)), "recorder did not acknowledge"
        thread.start()
        os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    finally:
        done.set()
        if thread.is_alive():
            thread.join()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    log = proc.stdout.read() if proc.stdout else ""
    assert proc.returncode == 0, log
    # exit 0 is a close within the recorder's own bound: its watchdog ends a stop that has
    # not closed the bag 2.5 s after the signal with exit 3 (test_recorder_watchdog.py)
    assert (out / "metadata.yaml").is_file(), log
    reader = BagReader(out)
    everything = [int(m.msg.position[0]) for m in reader.messages()]
    assert not reader.truncated, reader.error
    values = [v for v in everything if v >= 0]  # after the warm-up messages (-1)
    assert values[:BEFORE] == list(range(BEFORE))
    assert values == list(range(len(values)))  # nothing lost in between either
    with AnyReader([out]) as ar:  # an independent reader
        assert sum(1 for _ in ar.messages()) == len(everything)
    (mcap_file,) = out.glob("*.mcap")
    with open(mcap_file, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == len(everything)
