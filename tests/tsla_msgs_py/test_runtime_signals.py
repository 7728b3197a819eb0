"""A node stops on SIGINT and SIGTERM wherever its main thread is: even inside a wait on the
stop event itself. A Python signal handler that set the event there deadlocked (the event's
lock is not reentrant): a recorder hung that way in CI until it was killed. The body here
spends its time in that wait, so a signal nearly always lands inside it; each run must end
with exit 0 and its one stop line."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

BODY = r"""
import sys
from rclpy.node import Node
from tsla_msgs_py.runtime import run_nodes

def body(nodes, stop):
    print("up", file=sys.stderr, flush=True)
    while not stop.is_set():
        stop.wait(0)  # the main thread holds the event's lock much of the time

sys.exit(run_nodes([lambda: Node("signal_relay_test")], body, args=[]))
"""
RUNS = 8
"""Runs per signal: the handler that set the event in the main thread hung in 5 of 10."""


@pytest.mark.ros
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_a_node_whose_main_thread_is_waiting_on_the_stop_event(
        sig: signal.Signals) -> None:
    for run in range(RUNS):
        proc = subprocess.Popen([sys.executable, "-c", BODY], stderr=subprocess.PIPE,
                                text=True)
        try:
            assert proc.stderr is not None
            assert proc.stderr.readline().strip() == "up"
            proc.send_signal(sig)
            _, err = proc.communicate(timeout=30)  # a deadlocked node never ends
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert proc.returncode == 0, (run, err)
        lines = [ln for ln in err.splitlines() if f"stopping: {sig.name} received" in ln]
        assert len(lines) == 1, (run, err)
