"""How the recorder stops: spin until SIGINT/SIGTERM, take what is queued, close the bag,
within a bound however the node's own thread fares (:func:`spin_then_drain`)."""

from __future__ import annotations

import faulthandler
import os
import sys
import threading
import time
from typing import Protocol, runtime_checkable

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from tsla_msgs_py.signals import WATCHDOG_EXIT

BATCH_PERIOD = 0.004
"""Seconds the recorder lets messages gather between two wake-ups (s): one wake-up of
rclpy's executor costs about as much as writing a hundred messages."""
FINAL_DRAIN_S = 1.5
"""Seconds the recorder spends at most, once stopped, taking what is still queued (s):
10,000 queued messages take about 0.3 s. The close itself (summary, metadata.yaml)
takes milliseconds."""
WATCHDOG_MARGIN_S = 1.0
"""Seconds beyond the drain's budget that the node's thread gets to close the bag, and then
to leave rcl, before the watchdog does it for it (s)."""


@runtime_checkable
class Stoppable(Protocol):
    """What :func:`spin_then_drain` needs of the recorder."""

    received: int

    def take_queued(self, cutoff_ns: int, budget_s: float = FINAL_DRAIN_S) -> int: ...

    def close(self) -> None: ...

    @property
    def bag_closed(self) -> bool: ...


class CloseWatchdog:
    """A thread that bounds the recorder's stop.

    Once ``stop`` is set, the node's thread has ``after_s`` to close the bag. If it has not,
    the watchdog prints every thread's stack (so that the log shows where it was stuck),
    closes the bag itself (the writer is locked: a write under way finishes first) and ends
    the process with :data:`~tsla_msgs_py.signals.WATCHDOG_EXIT`. Once the bag is closed it
    has nothing left to do: a shutdown stuck after the close is the launcher's to kill,
    and the bag is complete all the same.
    """

    def __init__(self, node: Stoppable, log: Node, stop: threading.Event,
                 after_s: float) -> None:
        self._node, self._log, self._stop, self._after = node, log, stop, after_s
        self._thread = threading.Thread(target=self._watch, name="recorder-stop-watchdog",
                                        daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _watch(self) -> None:
        self._stop.wait()
        deadline = time.monotonic() + self._after
        while not self._node.bag_closed:
            if time.monotonic() >= deadline:
                self._rescue()
                return
            time.sleep(0.05)

    def _rescue(self) -> None:
        self._say(f"the recorder's thread did not close the bag within {self._after:g} s of "
                  f"the stop; closing it from the watchdog ({self._node.received} messages "
                  "taken); the threads' stacks follow")
        self._stacks()
        try:
            self._node.close()
        finally:
            self._say(f"bag closed by the watchdog; ending the process (exit {WATCHDOG_EXIT})")
            sys.stderr.flush()
            os._exit(WATCHDOG_EXIT)

    def _say(self, line: str) -> None:
        try:
            self._log.get_logger().error(line)
        except Exception:  # a logger that is gone must not stop the rescue
            print(f"[ERROR] [recorder]: {line}", file=sys.stderr, flush=True)

    @staticmethod
    def _stacks() -> None:
        try:
            faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
        except (OSError, ValueError, AttributeError, RuntimeError):
            pass  # stderr is not a file here


def spin_then_drain(node: Node, stop: threading.Event,
                    drain_max_s: float = FINAL_DRAIN_S) -> None:
    """The recorder's ``run_node`` body: spin until ``stop`` (SIGINT/SIGTERM), then take
    what is already queued (``take_queued``: every message received before the stop,
    nothing after it, at most ``drain_max_s``) and return, so that the bag is closed at
    once, however busy the graph still is. A recorder that lags behind a fast lockstep graph
    still writes every message it was sent before the stop: those wait in its
    subscriptions' queues (depth 10,000).

    The stop is bounded: a :class:`CloseWatchdog` closes the bag and ends the process if
    this thread has not closed it ``drain_max_s`` + :data:`WATCHDOG_MARGIN_S` after the
    stop (a call into rcl or DDS that never returns)."""
    if not isinstance(node, Stoppable):
        raise TypeError(f"spin_then_drain runs a recorder, not {type(node).__name__}")
    CloseWatchdog(node, node, stop, drain_max_s + WATCHDOG_MARGIN_S).start()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok():
            seen = node.received
            executor.spin_once(timeout_sec=0.1)
            if node.received != seen:
                stop.wait(BATCH_PERIOD)  # let the next messages gather (depth 10,000)
        if rclpy.ok():
            node.take_queued(time.time_ns(), drain_max_s)
    finally:
        executor.remove_node(node)
