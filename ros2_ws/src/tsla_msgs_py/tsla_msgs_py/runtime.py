"""Start-up, spin and shutdown of every TS-LA node: :func:`run_node`."""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import Executor, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from tsla_msgs_py.errors import NodeConfigError

__all__ = ["NodeConfigError", "run_node", "run_nodes", "spin", "spin_all"]

Body = Callable[[Any, threading.Event], None]
"""What runs the node once it is built: ``body(node, stop)`` returns when it is done or
soon after ``stop`` is set (SIGINT/SIGTERM)."""
ManyBody = Callable[[list[Any], threading.Event], None]
""":func:`run_nodes`' body: ``body(nodes, stop)``."""


COMMAND_LINE: list[str] = []
"""The command line :func:`run_node` gave ``rclpy.init`` (``SpecNode`` refuses ``-p`` names
its node does not have; names from a ``--params-file`` only get a warning)."""

EXECUTORS = ("events", "single")
"""``TSLA_EXECUTOR`` values: rclpy's C++ ``EventsExecutor`` (default) or the Python
``SingleThreadedExecutor``."""


def make_executor(threads: int = 1, kind: str | None = None) -> Executor:
    """The executor of a node process.

    Default: rclpy's ``EventsExecutor`` (C++ event queue: no Python wait-set rebuild per
    callback, about a quarter of the CPU of the ``SingleThreadedExecutor`` here and half
    the latency per hop). It is driven with ``spin_once`` in a loop: its ``spin()``
    delivers nothing in these wheels, and it supports only one-argument subscription
    callbacks (no message info). ``TSLA_EXECUTOR=single`` selects the Python executor
    (for comparisons); ``threads > 1`` a ``MultiThreadedExecutor``.
    """
    if threads > 1:
        return MultiThreadedExecutor(num_threads=threads)
    kind = kind or os.environ.get("TSLA_EXECUTOR", "events")
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind != "single":
        raise NodeConfigError(f"TSLA_EXECUTOR={kind!r} is invalid: use one of {EXECUTORS}")
    return SingleThreadedExecutor()


def spin(node: Node, stop: threading.Event, threads: int = 1) -> None:
    """The default body: spin ``node`` until ``stop`` is set (checked every 0.1 s)."""
    spin_all([node], stop, threads)


def spin_all(nodes: Sequence[Node], stop: threading.Event, threads: int = 1) -> None:
    """Spin ``nodes`` under one executor until ``stop`` is set (checked every 0.1 s): the
    body of a composed process (:func:`run_nodes`)."""
    executor = make_executor(threads)
    for node in nodes:
        executor.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        for node in nodes:
            executor.remove_node(node)


def _one_line(exc: BaseException) -> str:
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def run_node(factory: Callable[[], Any], args: Sequence[str] | None = None,
             threads: int = 1, body: Body | None = None) -> int:
    """Init rclpy, build the node, run ``body`` until SIGINT/SIGTERM, shut down; exit code.

    rclpy's own signal handlers are not installed: SIGINT and SIGTERM set an event that
    the body checks (the default body, :func:`spin`, at least every 0.1 s), so the node
    always leaves the executor before anything is torn down; then ``node.close()`` (if it
    has one) and ``destroy_node``; exit code 0. A configuration error at start-up (an
    invalid parameter, an unparsable ``-p``) is printed as one line, exit code 2, without
    a traceback.

    Parameters
    ----------
    factory : callable
        Builds the node (after ``rclpy.init``).
    args : sequence of str, optional
        Command line for ``rclpy.init`` (default ``sys.argv``; ``[]`` for none).
    threads : int
        Executor threads of the default body.
    body : callable, optional
        ``body(node, stop)``; default :func:`spin`. The recorder drains its queues after
        ``stop``; the replay plays the bag and returns when done.
    """
    def one(nodes: list[Any], stop: threading.Event) -> None:
        if body is None:
            spin(nodes[0], stop, threads)
        else:
            body(nodes[0], stop)

    return run_nodes([factory], one, args)


def run_nodes(factories: Sequence[Callable[[], Any]], body: ManyBody,
              args: Sequence[str] | None = None) -> int:
    """:func:`run_node` for several nodes in one process (composition): build them in
    order, run ``body(nodes, stop)`` until SIGINT/SIGTERM, then close and destroy them in
    the reverse order. A configuration error of any node stops the start-up (exit code 2,
    one line naming it) and destroys the nodes already built."""
    COMMAND_LINE[:] = list(args) if args is not None else list(sys.argv)
    try:
        rclpy.init(args=list(COMMAND_LINE), signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:  # rcl's RCLError: e.g. "-p q:=[1, 2.5]" (mixed list)
        print(f"[FATAL] refusing to start: {_one_line(exc)}", file=sys.stderr, flush=True)
        return 2
    stop = threading.Event()

    def on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[Any] = []
    try:
        try:
            for factory in factories:
                nodes.append(factory())
        except (NodeConfigError, InvalidParameterValueException, ValueError) as exc:
            print(f"[FATAL] refusing to start: {_one_line(exc)}", file=sys.stderr, flush=True)
            return 2
        body(nodes, stop)
    finally:
        for node in reversed(nodes):
            closer = getattr(node, "close", None)
            if callable(closer):
                closer()
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0
