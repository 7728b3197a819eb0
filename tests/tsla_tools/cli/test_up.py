"""`tsla up` brings the whole loop up (separate processes, or composed in one with
``--compose``), swaps the controller live, and Ctrl-C leaves no process behind."""

from __future__ import annotations

import os
import signal
import subprocess
import time
import uuid
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TSLA = Path(__file__).resolve().parents[3] / ".venv" / "bin" / "tsla"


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


@pytest.mark.parametrize("compose", [False, True], ids=["separate", "composed"])
def test_up_switch_status_and_clean_stop(tmp_path: Path, compose: bool) -> None:
    mark = uuid.uuid4().hex
    env = {**os.environ, "TSLA_TEST_MARK": mark}
    proc = subprocess.Popen([str(TSLA), "up", "--mode", "realtime", "--controllers",
                             "lqr,pid", "--log-dir", str(tmp_path),
                             *(["--compose"] if compose else [])], env=env,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        lines: list[str] = []
        deadline = time.monotonic() + 60
        assert proc.stderr is not None
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            lines.append(line)
            if "graph connected" in line:
                break
        assert any("graph connected" in ln for ln in lines), "".join(lines)
        if compose:  # tsla + the realtime plant + the loop's (lqr, pid, mux, disturbance)
            assert len(_marked(mark)) == 3 and (tmp_path / "loop.log").is_file()
        else:  # tsla + plant, lqr, pid, mux, disturbance
            assert len(_marked(mark)) >= 6
        switch = subprocess.run([str(TSLA), "switch", "pid"], capture_output=True, text=True,
                                timeout=60)
        assert switch.returncode == 0, switch.stderr
        bad = subprocess.run([str(TSLA), "switch", "fuzzy"], capture_output=True, text=True,
                             timeout=60)
        assert bad.returncode == 1 and "available" in bad.stderr
        status = subprocess.run([str(TSLA), "status", "--timeout", "15"], capture_output=True,
                                text=True,
                                timeout=60)
        assert status.returncode == 0 and "active=pid" in status.stdout, status.stdout
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C
        _, err = proc.communicate(timeout=60)
        assert "stopped:" in err
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    deadline = time.monotonic() + 10.0  # exited children may still wait to be reaped
    while _marked(mark) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _marked(mark) == [], "processes left behind"
