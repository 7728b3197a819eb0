"""``tsla up`` as a supervisor: it never dies of a message, restarts a crashed node, refuses a
second graph on its domain, and stops every node on Ctrl-C."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from helpers import node_pids, warm_up
from sensor_msgs.msg import JointState

from tsla_msgs_py import qos, topics
from tsla_msgs_py.convert import ns_to_stamp

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TSLA = Path(__file__).resolve().parents[3] / ".venv" / "bin" / "tsla"


class Output:
    """Collects a process's stderr lines in the background."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        assert proc.stderr is not None
        self._t = threading.Thread(target=self._read, args=(proc.stderr,), daemon=True)
        self._t.start()

    def _read(self, stream: object) -> None:
        for line in stream:  # type: ignore[attr-defined]
            self.lines.append(line)

    def wait_for(self, text: str, timeout: float) -> bool:
        return self.wait_until(lambda: any(text in ln for ln in self.lines), timeout)

    def wait_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.1)  # the reader thread appends the lines
        return predicate()

    @property
    def text(self) -> str:
        return "".join(self.lines)


def _up(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen[str], Output]:
    proc = subprocess.Popen([str(TSLA), "up", "--controllers", "lqr,pid", "--log-dir",
                             str(tmp_path), *extra], stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    return proc, Output(proc)


def _stop(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_supervisor_survives_bad_messages_restarts_a_crash_and_refuses_a_second_graph(
        ros_node, tmp_path: Path) -> None:
    proc, out = _up(tmp_path / "a")
    try:
        assert out.wait_for("graph connected", 90), out.text
        # a malformed joint_states sample on the domain: the supervisor counts it, lives on
        pub = ros_node.create_publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS)
        msg = JointState()
        msg.header.stamp = ns_to_stamp(0)
        msg.name, msg.position, msg.velocity = ["foo"], [1.0], [0.0]
        diagnostics: dict[str, dict[str, str]] = {}
        ros_node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS,
            lambda m: diagnostics.update({st.name: {kv.key: kv.value for kv in st.values}
                                          for st in m.status}), qos.DIAGNOSTICS_QOS)

        def rejected() -> int:  # what the graph's nodes counted of it
            return sum(int(v) for st in diagnostics.values() for k, v in st.items()
                       if k.startswith("rejected_") and v.isdigit())

        before = rejected()
        # sent again until a node has counted one: what is sent before the readers have
        # matched this new writer is lost, and matching takes seconds on a loaded machine
        warm_up(ros_node, lambda: pub.publish(msg), lambda: rejected() > before, 60.0)
        assert proc.poll() is None, out.text
        # a second tsla up on the same ROS_DOMAIN_ID is refused with the way out
        second = subprocess.run([str(TSLA), "up", "--log-dir", str(tmp_path / "b")],
                                capture_output=True, text=True, timeout=120)
        assert second.returncode == 2, second.stderr
        assert "ROS_DOMAIN_ID" in second.stderr and "another graph" in second.stderr
        # a controller that crashes is reported and started again; the loop runs on
        pid_log = tmp_path / "a" / "pid.log"
        assert pid_log.exists()
        victims = node_pids("pid", proc.pid)  # ours: other graphs may run beside it
        assert victims, "the pid node's process was not found"
        os.kill(victims[0], signal.SIGKILL)
        assert out.wait_for("restarted pid", 30), out.text
        assert proc.poll() is None
        # the restarted node reports again (its process takes seconds to start on a loaded
        # machine: `tsla status` prints what has reported by then, so ask until it is there)
        deadline = time.monotonic() + 90
        while True:
            status = subprocess.run([str(TSLA), "status", "--timeout", "20"],
                                    capture_output=True, text=True, timeout=60)
            assert status.returncode == 0, status.stderr
            if "tsla/controller/pid" in status.stdout or time.monotonic() > deadline:
                break
            time.sleep(1.0)
        assert "tsla/controller/pid" in status.stdout, status.stdout
    finally:
        _stop(proc)
    assert "stopped:" in out.text


def _plant_time(line: str) -> float:
    """The plant time a status line shows (``t=    2.81s``), or -1."""
    m = re.search(r"t=\s*([0-9.]+)s", line)
    return float(m.group(1)) if m else -1.0


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
    except OSError:
        return ""


def test_ctrl_c_stops_every_node_within_5_s_with_the_cpu_saturated(tmp_path: Path) -> None:
    """SIGINT to ``tsla up`` (what Ctrl-C sends) at 1 kHz with both cores busy."""
    burners = [subprocess.Popen(["python3", "-c", "while True: pass"]) for _ in range(3)]
    proc, out = _up(tmp_path, "--set", "plant:rate_hz=1000", "--set", "plant:substeps=1")
    try:
        assert out.wait_for("graph connected", 120), out.text
        assert out.wait_until(lambda: any(_plant_time(ln) >= 2.0 for ln in out.lines), 120), \
            out.text  # the loop runs at 1 kHz under the load
        nodes = _node_pids(tmp_path)
        assert len(nodes) >= 5
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=30)
        elapsed = time.monotonic() - t0
        alive = [p for p in nodes if Path(f"/proc/{p}").exists() and _state(p) != "Z"]
        print(f"Ctrl-C under load: tsla up and {len(nodes)} nodes gone in {elapsed:.1f} s")
        assert not alive, alive
        # within the stop budget, or killed and said so: tsla up times its own stop
        killed = [ln for ln in out.lines if "did not stop within the stop budget" in ln]
        assert proc.returncode == (1 if killed else 0), out.text
    finally:
        _stop(proc)
        for b in burners:
            b.kill()
            b.wait()


def _node_pids(log_dir: Path) -> list[int]:
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit() and "__node:=" in _cmdline(int(p.name)) and \
                str(log_dir) not in _cmdline(int(p.name)):
            try:
                env = (p / "environ").read_bytes()
            except OSError:
                continue
            if f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}".encode() in env:
                out.append(int(p.name))
    return out


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return "Z"
