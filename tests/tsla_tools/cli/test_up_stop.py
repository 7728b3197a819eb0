"""Stopping ``tsla up --record`` as users do: SIGINT (Ctrl-C in a terminal) or SIGTERM
(systemd, docker) to ``tsla up`` alone, in both modes. The graph stops in order within the
stop budget, the exit status is 0 with nothing killed, and the bag is complete: it opens in
rosbags, has its summary and metadata.yaml, and holds every sample an observer in another
process saw before the signal."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from pathlib import Path
from typing import Any

import pytest
from graph import Recorder
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from tsla_tools.bag import BagReader

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TSLA = Path(__file__).resolve().parents[3] / ".venv" / "bin" / "tsla"
STOP_BUDGET_S = 5.0
"""What ``tsla up`` gives its nodes after a signal (cli.graph.STOP_BUDGET, and its exit)."""
MARGIN_NS = 20_000_000
"""Samples the observer saw in the last 20 ms of plant time before the signal may still be
on their way to the recorder (another process, another DDS reader): not required."""


class Lines:
    """A process's stderr, read in the background."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        self.event = threading.Event()
        assert proc.stderr is not None
        threading.Thread(target=self._read, args=(proc.stderr,), daemon=True).start()

    def _read(self, stream: Any) -> None:
        for line in stream:
            self.lines.append(line)
            if "graph connected" in line:
                self.event.set()

    @property
    def text(self) -> str:
        return "".join(self.lines)


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_to_tsla_up_leaves_a_complete_bag_of_every_sample_seen(
        ros_node: Any, tmp_path: Path, mode: str, sig: int) -> None:
    bag = tmp_path / "bag"
    proc = subprocess.Popen([str(TSLA), "up", "--mode", mode, "--controllers", "lqr",
                             "--record", str(bag), "--log-dir", str(tmp_path / "logs")],
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    out = Lines(proc)
    try:
        with Recorder(ros_node, lossy=True, background=True) as seen:
            assert out.event.wait(90), out.text
            assert seen.spin_until(lambda: len(seen.samples) >= 400, 60), out.text
            observed = [t for t, _, _ in list(seen.samples)]
            os.kill(proc.pid, sig)  # tsla up alone, as a terminal or systemd signals it
            proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, out.text
    assert "killed" not in out.text and "Traceback" not in out.text, out.text
    stopped = [ln for ln in out.lines if ln.startswith("stopped:")]
    assert stopped and "=-" not in stopped[-1], out.text  # no node ended by a signal's kill
    # nothing killed: every node stopped within tsla up's own stop budget (it kills and
    # says so past it)
    assert (bag / "metadata.yaml").is_file(), out.text
    reader = BagReader(bag)
    stamps = {int(m.msg.header.stamp.sec) * 1_000_000_000 + int(m.msg.header.stamp.nanosec)
              for m in reader.messages() if m.topic == "/joint_states"}
    assert not reader.truncated, reader.error
    cutoff = max(observed) - MARGIN_NS
    missing = [t for t in observed if t <= cutoff and t not in stamps]
    assert not missing, f"{len(missing)} samples seen before the signal are not in the bag"
    with AnyReader([bag]) as ar:  # an independent reader opens it
        assert any(c.topic == "/joint_states" for c in ar.connections)
    (mcap_file,) = bag.glob("*.mcap")
    with open(mcap_file, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None
