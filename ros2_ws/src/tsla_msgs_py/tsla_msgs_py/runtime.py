"""Small shared pieces of every TS-LA node: start-up, spin and shutdown, parameter errors."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import Executor, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions


class NodeConfigError(ValueError):
    """A node's configuration is invalid; the message names the parameter and value."""


def describe(text: str, read_only: bool = False) -> ParameterDescriptor:
    """A parameter descriptor with a description (shown by ``ros2 param describe``).

    Typing is dynamic so that YAML's ``200`` is accepted for a float parameter; the node's
    own validation (its on-set callback) checks and converts every value.
    """
    return ParameterDescriptor(description=text, read_only=read_only, dynamic_typing=True)


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None,
             threads: int = 1) -> int:
    """Init rclpy, build the node, spin until SIGINT/SIGTERM, shut down; return an exit code.

    rclpy's own signal handlers are not installed: SIGINT and SIGTERM set a flag that the
    spin loop checks between waits (at most 0.1 s apart), so the node always leaves the
    executor before anything is torn down, finalises (``node.close()`` if it has one) and
    exits 0. A configuration error at start-up (invalid parameter) is logged as one line
    and gives exit code 2, without a traceback.
    """
    rclpy.init(args=list(args) if args is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []

    def on_signal(signum: int, _frame: Any) -> None:
        stop.append(signum)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    node: Node | None = None
    try:
        try:
            node = factory()
        except (NodeConfigError, InvalidParameterValueException, ValueError) as exc:
            print(f"[FATAL] refusing to start: {exc}", file=sys.stderr, flush=True)
            return 2
        executor: Executor = (MultiThreadedExecutor(num_threads=threads) if threads > 1
                              else SingleThreadedExecutor())
        executor.add_node(node)
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        executor.remove_node(node)
    finally:
        if node is not None:
            closer = getattr(node, "close", None)
            if callable(closer):
                closer()
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


def param_values(node: Node, names: Sequence[str]) -> dict[str, Any]:
    """Current values of some declared parameters."""
    return {n: node.get_parameter(n).value for n in names if node.has_parameter(n)}
