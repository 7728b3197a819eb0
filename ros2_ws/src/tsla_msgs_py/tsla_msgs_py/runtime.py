"""Small shared pieces of every TS-LA node: start-up, spin and shutdown, parameter errors."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node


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

    A configuration error at start-up (invalid parameter) is logged as one line and gives
    exit code 2, without a traceback.
    """
    rclpy.init(args=list(args) if args is not None else sys.argv)
    node: Node | None = None
    code = 0
    try:
        try:
            node = factory()
        except (NodeConfigError, InvalidParameterValueException, ValueError) as exc:
            print(f"[FATAL] refusing to start: {exc}", file=sys.stderr, flush=True)
            return 2
        executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else None
        if executor is None:
            rclpy.spin(node)
        else:
            executor.add_node(node)
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise  # a real error, not the context going away during shutdown
    finally:
        if node is not None:
            closer = getattr(node, "close", None)
            if callable(closer):
                closer()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def param_values(node: Node, names: Sequence[str]) -> dict[str, Any]:
    """Current values of some declared parameters."""
    return {n: node.get_parameter(n).value for n in names if node.has_parameter(n)}
