"""A replay into a running recorder delivers every message of the bag .

``tsla record`` (all topics, its default 1 s discovery period) runs first; ``tsla replay
--rate 4`` then plays a bag of joint_states and cmd_force into it. The replay waits until
its publishers have matched the recorder (which subscribes only once it discovers the
replay's topics) and says how long it waited. The new bag, read with an independent
reader (``rosbags``), holds every message of each topic, in order.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from bags import write_run_bag
from rosbags.highlevel import AnyReader

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TSLA = Path(__file__).resolve().parents[3] / ".venv" / "bin" / "tsla"
N = 1001  # 5 s of joint_states at 200 Hz, and as many cmd_force
TOPICS = ("/joint_states", "/cmd_force")


def _positions(bag: Path) -> dict[str, list[float]]:
    """Per topic, the first number of each message (joint_states x, cmd_force force.x),
    decoded by rosbags."""
    out: dict[str, list[float]] = {t: [] for t in TOPICS}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic in TOPICS]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            value = msg.position[0] if conn.topic == "/joint_states" else msg.wrench.force.x
            out[conn.topic].append(float(value))
    return out


def _wait_for(path: Path, text: str, proc: subprocess.Popen[bytes], timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        log = path.read_text(errors="replace") if path.exists() else ""
        if text in log:
            return log
        time.sleep(0.1)
    return path.read_text(errors="replace") if path.exists() else ""


def test_a_replay_into_a_running_recorder_delivers_every_message(tmp_path: Path) -> None:
    t = np.arange(N) * 0.005
    states = np.zeros((N, 4))
    states[:, 0] = np.arange(N)  # x = message index: order and completeness in one look
    states[:, 2] = np.pi
    source = write_run_bag(tmp_path / "source", t, states, np.zeros(N),
                           cmd=np.arange(N, dtype=float))
    expected = _positions(source)
    assert {k: len(v) for k, v in expected.items()} == {t: N for t in TOPICS}

    out = tmp_path / "recorded"
    rec_log = tmp_path / "record.log"
    with open(rec_log, "wb") as log:
        rec = subprocess.Popen([str(TSLA), "record", str(out)], stdout=log,
                               stderr=subprocess.STDOUT, env=os.environ.copy(),
                               start_new_session=True)
    try:
        text = _wait_for(rec_log, "recording all topics", rec, 60)
        assert "recording all topics" in text, text
        play = subprocess.run([str(TSLA), "replay", str(source), "--rate", "4"],
                              capture_output=True, text=True, timeout=180,
                              env=os.environ.copy())
        assert play.returncode == 0, play.stderr
        assert "Traceback" not in play.stderr
        waited = [ln for ln in play.stderr.splitlines() if "waited" in ln]
        assert waited and "for the subscribers" in waited[0], play.stderr
        assert f"published {2 * N} messages" in play.stderr, play.stderr
    finally:
        if rec.poll() is None:
            os.killpg(rec.pid, signal.SIGINT)
        try:
            rec.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(rec.pid, signal.SIGKILL)
            rec.wait()
    assert rec.returncode == 0, rec_log.read_text(errors="replace")
    got = _positions(out)
    for topic in TOPICS:
        assert len(got[topic]) == N, (topic, len(got[topic]), rec_log.read_text())
        assert got[topic] == expected[topic], topic  # every message, in order
