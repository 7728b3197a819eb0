"""Helpers for tests that start real ROS 2 nodes as separate processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

from tsla_tools.launch.catalog import yaml_value


def ros_args(params: Mapping[str, Any] | None = None, name: str | None = None,
             params_file: str | None = None) -> list[str]:
    """``--ros-args`` for a node: ``-p k:=v`` per parameter (YAML-style values)."""
    out = ["--ros-args"]
    if name:
        out += ["-r", f"__node:={name}"]
    if params_file:
        out += ["--params-file", params_file]
    for key, value in (params or {}).items():
        out += ["-p", f"{key}:={yaml_value(value)}"]
    return out


def start_node(module: str, params: Mapping[str, Any] | None = None,
               name: str | None = None, extra: Sequence[str] = ()) -> subprocess.Popen[str]:
    """Start ``python -m module --ros-args ...`` in its own process group."""
    cmd = [sys.executable, "-m", module, *extra, *ros_args(params, name)]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=os.environ.copy(), start_new_session=True)


def stop(proc: subprocess.Popen[str], sig: int = signal.SIGINT, timeout: float = 10.0) -> str:
    """Stop a started node (signal, then kill) and return its output."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if not hasattr(proc, "captured"):
        proc.captured = (proc.stdout.read() if proc.stdout else "") or ""  # type: ignore[attr-defined]
    return proc.captured  # type: ignore[attr-defined,no-any-return]


@contextmanager
def nodes(*procs: subprocess.Popen[str]) -> Iterator[tuple[subprocess.Popen[str], ...]]:
    """Context manager that stops every process on exit, even on failure."""
    try:
        yield procs
    finally:
        for p in procs:
            stop(p)


def spin_until(node: Any, predicate: Callable[[], bool], timeout: float) -> bool:
    """Spin ``node`` until ``predicate()`` or the timeout [s]; return the predicate."""
    import rclpy

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        rclpy.spin_once(node, timeout_sec=0.02)
    return predicate()
