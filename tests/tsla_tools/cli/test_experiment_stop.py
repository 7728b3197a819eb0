"""Stopping ``tsla experiment`` as users do: Ctrl-C (SIGINT to the process group, as a
terminal sends it, or to ``tsla experiment`` alone) or SIGTERM (systemd, docker), one graph
run at a time and two side by side (a pool worker each). The runs under way stop in order,
nothing more runs, every bag in the results folder is complete (summary, metadata.yaml,
opening in rosbags and the mcap library, its samples gap-free), no process is left behind,
the exit status is 128 + the signal (as the command's help says) and one line says what
was stopped."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TSLA = Path(__file__).resolve().parents[3] / ".venv" / "bin" / "tsla"
RATE_HZ = 200.0
SCENARIO = f"""\
name: stop
plant:
  rate_hz: {RATE_HZ}
  substeps: 5
  actuator.kind: ideal
  initial_state: [0.0, 0.0, 3.141592653589793, 0.0]
controllers: [lqr]
tests:
  impulse: {{target: pole, time: 1.0, width: 0.1, magnitudes: [30, 40], unit: 0.001,
            duration: 600.0}}
metrics: {{settling_fraction: 0.02}}
robustness: {{enabled: false}}
"""
"""Two test runs of 600 s simulated: minutes each, so the signal always comes mid-run."""


class Lines:
    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        assert proc.stderr is not None
        self._thread = threading.Thread(target=self._read, args=(proc.stderr,), daemon=True)
        self._thread.start()

    def _read(self, stream: Any) -> None:
        for line in stream:
            self.lines.append(line)

    def text(self) -> str:
        self._thread.join(timeout=10)
        return "".join(self.lines)


def recording(out: Path, n: int, timeout: float) -> bool:
    """Until ``n`` runs are recording (their MCAP files past their first chunks)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        bags = list(out.glob("runs/*/*/*.mcap"))
        if len(bags) >= n and all(b.stat().st_size > 30_000 for b in bags):
            return True
        time.sleep(0.2)
    return False


def ours(out: Path) -> list[int]:
    """Processes whose command line names ``out`` (the nodes of its graph runs)."""
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if str(out) in cmd:
                found.append(int(d.name))
    return found


def check_bag(bag: Path) -> None:
    assert (bag / "metadata.yaml").is_file(), bag
    (mcap_file,) = bag.glob("*.mcap")
    with open(mcap_file, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    with AnyReader([bag]) as reader:  # an independent reader opens it
        conns = [c for c in reader.connections if c.topic == "/joint_states"]
        stamps = []
        for conn, _, raw in reader.messages(connections=conns):
            msg: Any = reader.deserialize(raw, conn.msgtype)
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
    assert len(stamps) == counts["/joint_states"] > 100
    ticks = np.diff(np.unique(stamps))  # the plant's sample grid, nothing missing
    assert np.all(ticks == round(1e9 / RATE_HZ)), np.unique(ticks)


@pytest.mark.parametrize("sig, to_group, jobs", [
    (signal.SIGINT, False, 1), (signal.SIGINT, True, 1), (signal.SIGTERM, False, 1),
    (signal.SIGINT, True, 2), (signal.SIGTERM, False, 2)],
    ids=["SIGINT-alone-1", "SIGINT-group-1", "SIGTERM-1", "SIGINT-group-2", "SIGTERM-2"])
def test_a_signal_stops_the_experiment_in_order_and_leaves_complete_bags(
        tmp_path: Path, sig: int, to_group: bool, jobs: int) -> None:
    scenario = tmp_path / "stop.yaml"
    scenario.write_text(SCENARIO)
    out = tmp_path / "out"
    proc = subprocess.Popen([str(TSLA), "experiment", str(scenario), "--out", str(out),
                             "--jobs", str(jobs)], stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    err = Lines(proc)
    try:
        assert recording(out, jobs, 240), "".join(err.lines)
        (os.killpg if to_group else os.kill)(proc.pid, sig)
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = err.text()
    assert proc.returncode == 128 + sig, text
    assert "Traceback" not in text, text
    last = text.strip().splitlines()[-1]
    name = signal.Signals(sig).name
    assert last.startswith(f"tsla experiment: {name}: stopped in [1/2] tests on the graph"), last
    cut = ["impulse_30_lqr", "impulse_40_lqr"][:jobs]
    assert f"cut short: {', '.join(sorted(cut))}" in last or \
        f"cut short: {', '.join(cut[::-1])}" in last, last
    bags = sorted(p.parent for p in out.glob("runs/*/*/*.mcap"))
    assert len(bags) == jobs and f"{jobs} bag(s) in {out}, each complete" in last, last
    for bag in bags:
        check_bag(bag)
    assert not (out / "metrics.json").exists() and not (out / "report.md").exists()
    deadline = time.monotonic() + 10
    while ours(out) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not ours(out), "processes of the experiment are left behind"
