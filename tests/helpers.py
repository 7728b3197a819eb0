"""Helpers for tests that start real ROS 2 nodes as separate processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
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
    """Spin ``node`` (a node, or an executor holding several) until ``predicate()`` or the
    timeout [s]; return the predicate."""
    import rclpy
    from rclpy.executors import Executor

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        if isinstance(node, Executor):
            node.spin_once(timeout_sec=0.02)
        else:
            rclpy.spin_once(node, timeout_sec=0.02)
    return predicate()


class RecorderCounts:
    """What the recorder node says it has written, per topic (its ``count:<topic>``
    diagnostics, published about once a second): the event a test waits on before it
    stops the recorder, instead of a sleep."""

    def __init__(self, node: Any, name: str = "tsla/recorder") -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from tsla_msgs_py.qos import DIAGNOSTICS_QOS

        self.node, self.name = node, name
        self.values: dict[str, str] = {}
        self._sub = node.create_subscription(DiagnosticArray, "/diagnostics", self._on,
                                             DIAGNOSTICS_QOS)

    def _on(self, msg: Any) -> None:
        for st in msg.status:
            if st.name == self.name:
                self.values = {kv.key: kv.value for kv in st.values}

    def written(self, topic: str) -> int:
        """Messages of ``topic`` (with its leading slash) written so far."""
        return int(self.values.get(f"count:{topic}", "0"))

    def wait(self, counts: Mapping[str, int], timeout: float) -> bool:
        """Spin until the recorder has written at least ``counts[topic]`` of each topic."""
        return spin_until(self.node, lambda: all(self.written(t) >= n
                                                 for t, n in counts.items()), timeout)

    def close(self) -> None:
        self.node.destroy_subscription(self._sub)


def warm_up(node: Any, send: Callable[[], None], done: Callable[[], bool],
            timeout: float = 30.0) -> int:
    """``send()`` a warm-up message every 50 ms until ``done()`` (e.g. the reader has
    taken one): a writer can see the reader match before the reader's side has, and
    what it publishes meanwhile may be lost. Returns how many were sent.

    Raises
    ------
    AssertionError
        If ``done()`` is still false after ``timeout`` s.
    """
    sent = 0
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, f"no reader took any of {sent} warm-up messages"
        send()
        sent += 1
        spin_until(node, done, 0.05)
    return sent


def _parent_pid(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("PPid:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def node_pids(node: str, root: int, module: str = "controller_node") -> list[int]:
    """The processes of node ``module`` named ``node`` that descend from ``root`` (a test's
    own ``tsla up``: other tests, on the other worker, may run graphs of their own)."""
    out = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            cmd = (p / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if module not in cmd or f"__node:={node} " not in cmd + " ":
            continue
        pid = ancestor = int(p.name)
        while ancestor > 1 and ancestor != root:
            ancestor = _parent_pid(ancestor)
        if ancestor == root:
            out.append(pid)
    return out
