"""A node killed by SIGKILL and restarted by ``tsla up`` drives again: its old writer
leaves nothing behind that makes the mux or the plant refuse the new process.

- A controller: while it is down the mux's fallback keeps the tilted pendulum up; once the
  new process answers, the mux goes back to it, its commands (stamped with samples after
  the restart) drive the plant, and an impulse afterwards is caught.
- The mux, in lockstep: nothing drives the plant while it is down, and a lockstep plant
  then advances one tick per ``lockstep_timeout`` only, so the tilted pendulum hardly
  moves however long the restart takes (a realtime pendulum falls in the seconds a
  loaded machine takes to start a process); the run goes on at full speed only on the new
  mux's commands, which keep it balanced, and once the killed process's lease has run
  out the plant counts one writer on ``cmd_force`` again.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from graph import Recorder
from helpers import node_pids

from tsla_plant.dynamics import to_deviation

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TSLA = Path(sys.executable).with_name("tsla")
TILT = f"[0.0, 0.0, {math.pi + 0.05!r}, 0.0]"  # 2.9 degrees off upright: it falls if let go


def _lines(proc: subprocess.Popen[str]) -> list[str]:
    lines: list[str] = []

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append(line)

    threading.Thread(target=read, daemon=True).start()
    return lines


def test_a_killed_active_controller_is_restarted_and_drives_again(ros_node,
                                                                  tmp_path: Path) -> None:
    rec = Recorder(ros_node)
    proc = subprocess.Popen(
        [str(TSLA), "up", "--controllers", "lqr,pid", "--controller", "lqr",
         "--set", "mux:fallback=pid", "--set", f"plant:initial_state={TILT}",
         "--log-dir", str(tmp_path / "logs")],
        stderr=subprocess.PIPE, text=True, start_new_session=True)
    lines = _lines(proc)

    def mux() -> dict[str, str]:
        return rec.diagnostics.get("tsla/mux", {})

    def said(text: str) -> bool:
        return any(text in ln for ln in lines)

    try:
        assert rec.spin_until(lambda: said("graph connected") and rec.sim_time() > 2.0
                              and mux().get("selected") == "lqr", 90.0), "".join(lines)
        victims = node_pids("lqr", proc.pid)
        assert len(victims) == 1, victims
        os.kill(victims[0], signal.SIGKILL)
        killed_at = rec.samples[-1][0]
        assert rec.spin_until(lambda: said("restarted lqr"), 30.0), "".join(lines)
        # the new process answers, the mux goes back to it: nothing refuses it
        assert rec.spin_until(lambda: mux().get("selected") == "lqr"
                              and mux().get("fallback_engaged") == "False"
                              and any(s > killed_at for s in rec.per_controller["lqr"]),
                              90.0), (mux(), "".join(lines))
        assert node_pids("lqr", proc.pid) and node_pids("lqr", proc.pid) != victims
        back_at = rec.samples[-1][0]
        assert rec.spin_until(lambda: rec.samples[-1][0] > back_at + 2_000_000_000, 30.0)
        impulse = subprocess.run([str(TSLA), "disturb", "impulse", "--magnitude", "1.0"],
                                 capture_output=True, text=True, timeout=60)
        assert impulse.returncode == 0, impulse.stderr
        hit_at = rec.samples[-1][0]
        assert rec.spin_until(lambda: rec.samples[-1][0] > hit_at + 4_000_000_000, 30.0)
        assert proc.poll() is None, "".join(lines)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    phi = np.degrees(np.abs([to_deviation(x)[2] for _, x, _ in rec.samples]))
    print(f"max |phi| {phi.max():.2f} deg over {len(phi)} samples; the fallback drove while "
          f"lqr was down; mux: switches {mux().get('switches')}, fallbacks "
          f"{mux().get('fallbacks')}, lqr writers {mux().get('lqr_writers')}")
    assert phi.max() < 10.0  # up throughout: the kill, the restart, the impulse
    last = [x for t, x, _ in rec.samples if t > rec.samples[-1][0] - 1_000_000_000]
    assert max(abs(math.degrees(to_deviation(x)[2])) for x in last) < 2.0  # and caught


def test_a_killed_mux_is_restarted_in_lockstep_and_its_commands_drive_the_plant(
        ros_node, tmp_path: Path) -> None:
    rec = Recorder(ros_node, lossy=True)  # samples and diagnostics: it keeps up under load
    proc = subprocess.Popen(
        [str(TSLA), "up", "--mode", "lockstep", "--controller", "lqr",
         "--set", f"plant:initial_state={TILT}", "--log-dir", str(tmp_path / "logs")],
        stderr=subprocess.PIPE, text=True, start_new_session=True)
    lines = _lines(proc)

    def said(text: str) -> bool:
        return any(text in ln for ln in lines)

    def plant() -> dict[str, str]:
        return rec.diagnostics.get("tsla/plant", {})

    try:
        assert rec.spin_until(lambda: said("graph connected") and rec.sim_time() > 2.0, 90.0), \
            "".join(lines)
        victims = node_pids("mux", proc.pid, "mux_node")
        assert len(victims) == 1, victims
        os.kill(victims[0], signal.SIGKILL)
        killed_at = rec.sim_time()
        assert rec.spin_until(lambda: said("restarted mux"), 30.0), "".join(lines)
        # without commands the plant advances one tick per lockstep_timeout (1 s): 5 s of
        # plant time within the minute only come from the new mux forwarding every sample
        assert rec.spin_until(lambda: rec.sim_time() > killed_at + 5.0, 60.0), \
            (rec.sim_time(), killed_at, "".join(lines))
        new = node_pids("mux", proc.pid, "mux_node")
        assert new and new != victims
        # the killed mux's writer is still shown until its participant's lease ends (Fast
        # DDS: 20 s), and counted meanwhile; it refused nothing, and then it is gone
        assert rec.spin_until(lambda: plant().get("cmd_force_writers") == "1", 60.0), plant()
        assert proc.poll() is None, "".join(lines)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    t = rec.times()
    phi = np.degrees(np.abs([to_deviation(x)[2] for _, x, _ in rec.samples]))
    print(f"max |phi| {phi.max():.2f} deg; mux killed at plant time {killed_at:.2f} s")
    assert phi.max() < 10.0  # up throughout: the kill and the restart
    assert np.max(phi[t > t[-1] - 1.0]) < 1.0  # and balanced by the new mux's commands
