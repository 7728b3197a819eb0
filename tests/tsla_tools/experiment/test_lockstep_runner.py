"""The lockstep Runner's end-of-run detection: what it takes from /clock and the recorder."""

from __future__ import annotations

from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock

from tsla_tools.experiment.lockstep import Runner

pytestmark = pytest.mark.ros


def _clock(sec: float) -> Clock:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = int(sec), round((sec % 1) * 1e9)
    return msg


def _recorder(path: str, joint_states: int) -> DiagnosticArray:
    st = DiagnosticStatus(name="tsla/recorder", message=f"{joint_states} messages into {path}")
    st.values = [KeyValue(key="count:/joint_states", value=str(joint_states))]
    return DiagnosticArray(status=[st])


def test_a_previous_runs_last_words_do_not_end_the_next_run(rclpy_context, tmp_path) -> None:
    """Found by make bench (three runs at a time): the previous run's last /clock and its
    recorder's final count, still queued for the runner's node, ended a run at 18 of 35 s."""
    runner = Runner(tmp_path, {})
    try:
        bag = tmp_path / "runs" / "impulse_30" / "anfis"
        # what run() sets for a 35 s run into that bag
        runner._bag, runner._stop_ns, runner._clock_seen = str(bag), 35_000_000_000, False
        runner.sim_ns, runner.recorded = -1, {}
        runner._on_clock(_clock(35.0))  # the previous plant's final /clock
        assert runner.sim_ns == -1
        previous = tmp_path / "runs" / "impulse_30" / "lqr" / "lqr_0.mcap"
        runner._on_diag(_recorder(str(previous), 7001))  # the previous recorder: all written
        assert runner.recorded == {}
        # this run's own messages count
        runner._on_clock(_clock(0.0))
        runner._on_clock(_clock(12.5))
        assert runner.sim_ns == 12_500_000_000
        runner._on_clock(_clock(35.0))
        assert runner.sim_ns == 35_000_000_000
        runner._on_diag(_recorder(str(bag / "anfis_0.mcap"), 3688))
        assert runner.recorded == {"/joint_states": 3688}
    finally:
        runner.close()


def test_the_recorders_status_names_its_bag(tmp_path: Path) -> None:
    from tsla_tools.experiment.lockstep import _into

    assert _into(f"12 messages into {tmp_path}/b/b_0.mcap") == str(tmp_path / "b")
    assert _into("no bag open") == ""
