"""A user's own controller, from nothing to driving the live loop.

``tsla new controller mine --dir DIR`` scaffolds the package; with its folder on the path
(as after ``pip install -e``) every ``tsla`` command finds the controller ``mine``; its own
generated test passes; ``tsla up --controllers lqr,mine --controller lqr`` (realtime, as a
user starts it) runs it in hot standby, ``tsla switch mine`` hands it the plant, and the
pendulum stays up under it, until Ctrl-C stops every process.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from graph import Recorder
from plugins import plugin_env, scaffold

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TSLA = Path(sys.executable).with_name("tsla")
AFTER_S = 3.0
"""Plant seconds watched under ``mine`` after the switch."""


def _marked(mark: str) -> list[int]:
    """PIDs whose environment carries our marker."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            env = (entry / "environ").read_bytes()
        except OSError:
            continue
        if f"TSLA_TEST_MARK={mark}".encode() in env:
            pids.append(int(entry.name))
    return pids


def _wait_line(proc: subprocess.Popen[str], text: str, timeout: float) -> list[str]:
    """Lines of ``proc``'s stderr up to the first containing ``text`` (or its end)."""
    assert proc.stderr is not None
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        lines.append(line)
        if text in line:
            break
    return lines


def _phi_deg(state: np.ndarray) -> float:
    """The pole's angle from upright [deg] (theta = pi upright)."""
    return math.degrees(math.remainder(float(state[2]) - math.pi, 2 * math.pi))


def test_a_scaffolded_controller_is_found_passes_its_test_and_balances_after_a_live_switch(
        ros_node, tmp_path: Path) -> None:
    pkg = scaffold(tmp_path / "src", "mine")
    mark = uuid.uuid4().hex
    env = {**plugin_env(pkg), "TSLA_TEST_MARK": mark}

    # the registry of a fresh process finds it, through its entry point
    found = subprocess.run([sys.executable, "-c", "from tsla_controllers import registry; "
                            "print(registry.source('mine'))"], env=env, capture_output=True,
                           text=True, timeout=60)
    assert found.returncode == 0, found.stderr
    assert "mine = tsla_mine.law:RECORD" in found.stdout and "tsla.controllers" in found.stdout

    # its generated test passes as generated (pytest in the package's folder)
    own = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"],
                         cwd=pkg, env=env, capture_output=True, text=True, timeout=120)
    assert own.returncode == 0, own.stdout + own.stderr
    assert "3 passed" in own.stdout, own.stdout

    rec = Recorder(ros_node, lossy=True)
    up = subprocess.Popen([str(TSLA), "up", "--controllers", "lqr,mine", "--controller", "lqr",
                           "--log-dir", str(tmp_path / "logs")], env=env,
                          stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        lines = _wait_line(up, "graph connected", 60)
        assert any("graph connected" in ln for ln in lines), "".join(lines)
        assert not any("plugin skipped" in ln for ln in lines), "".join(lines)

        switch = subprocess.run([str(TSLA), "switch", "mine"], env=env, capture_output=True,
                                text=True, timeout=60)
        assert switch.returncode == 0, switch.stdout + switch.stderr
        assert "active controller: mine" in switch.stdout

        def mux() -> dict[str, str]:
            return rec.diagnostics.get("tsla/mux", {})

        assert rec.spin_until(lambda: mux().get("active") == "mine"
                              and mux().get("selected") == "mine" and bool(rec.samples),
                              15.0), mux()
        t_switch = rec.sim_time()
        start = len(rec.samples)
        assert rec.spin_until(lambda: rec.sim_time() >= t_switch + AFTER_S, 30.0), \
            "the plant did not run on after the switch"
        after = [s for _, s, _ in rec.samples[start:]]
        worst = max(abs(_phi_deg(s)) for s in after)
        assert worst < 5.0, f"|phi| reached {worst:.2f} deg under mine"
        assert max(abs(float(s[0])) for s in after) < 0.2  # near the centre of the track
        assert mux().get("selected") == "mine" and mux().get("fallback_engaged") == "False", \
            mux()

        # tsla status prints what has reported by the time it has the loop; a node's
        # diagnostics come once a second, so ask until mine's is there too
        for _ in range(6):
            status = subprocess.run([str(TSLA), "status", "--timeout", "15"], env=env,
                                    capture_output=True, text=True, timeout=60)
            assert status.returncode == 0, status.stderr
            if "tsla/controller/mine:" in status.stdout:
                break
        assert "active=mine" in status.stdout, status.stdout
        assert "tsla/controller/mine:" in status.stdout, status.stdout

        os.killpg(up.pid, signal.SIGINT)  # Ctrl-C
        _, err = up.communicate(timeout=60)
        assert up.returncode == 0, err
        assert "stopped:" in err and "Traceback" not in err, err
    finally:
        if up.poll() is None:  # Ctrl-C (the launcher stops its nodes), then kill
            os.killpg(up.pid, signal.SIGINT)
            try:
                up.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(up.pid, signal.SIGKILL)
                up.wait()
    deadline = time.monotonic() + 5
    while _marked(mark) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _marked(mark) == [], "processes left behind"
