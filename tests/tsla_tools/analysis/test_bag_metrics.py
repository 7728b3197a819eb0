"""Metrics from bags (tsla_tools.analysis.bag_metrics) and the ``tsla metrics`` command.

Synthetic bags come from ``tests/bags.py`` (BagWriter, rclpy's serialize_message).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest
from bags import DT, truncate_mcap, write_run_bag

from tsla_tools.analysis.bag_metrics import load_run, run_metrics
from tsla_tools.analysis.metrics import compute_metrics
from tsla_tools.analysis.records import ALL_DEFINITIONS, MetricOptions, RunMetrics
from tsla_tools.analysis.strict_json import dumps, jsonable
from tsla_tools.bag import BagWriter
from tsla_tools.errors import BagError


def damped(n: int = 1200, t_on: float = 2.0, amp_deg: float = 5.0, zeta: float = 0.2,
           wn: float = 6.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t, measured states (theta around pi), applied effort for a damped sine after t_on."""
    t = np.arange(n) * DT
    tau = np.clip(t - t_on, 0.0, None)
    wd = wn * math.sqrt(1 - zeta**2)
    phi = np.where(t >= t_on, math.radians(amp_deg) * np.exp(-zeta * wn * tau)
                   * np.sin(wd * tau), 0.0)
    phidot = np.gradient(phi, t)
    x = 0.05 * np.where(t >= t_on, np.exp(-tau) * np.sin(2 * tau), 0.0)
    xdot = np.gradient(x, t)
    states = np.column_stack([x, xdot, phi + math.pi, phidot])
    effort = 30.0 * phi + 3.0 * phidot
    return t, states, effort


def _same(a: RunMetrics, b: object) -> None:
    """Every response metric of ``a`` equals ``b``'s (a ResponseMetrics or a RunMetrics)."""
    want = b.to_dict()  # type: ignore[attr-defined]
    got = a.to_dict()
    for key in (k for k in want if k in got):
        value = want[key]
        if isinstance(value, float) and math.isfinite(value):
            assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
        else:
            assert got[key] == value, key


def test_load_run_arrays(tmp_path: Path) -> None:
    t, states, effort = damped(300)
    run = load_run(write_run_bag(tmp_path / "b", t, states, effort))
    assert run.n == 300 and not run.truncated and run.disturbance is None
    np.testing.assert_allclose(run.t, t, atol=1e-9)
    np.testing.assert_allclose(run.states, states)
    np.testing.assert_allclose(run.dev[:, 2], states[:, 2] - math.pi, atol=1e-12)
    np.testing.assert_allclose(run.u_applied[:-1], effort[1:])
    assert run.u_applied[-1] == effort[-1]
    assert run.default_t0() == pytest.approx(0.0)


def test_metrics_equal_compute_metrics_on_same_arrays(tmp_path: Path) -> None:
    t, states, effort = damped()
    run = load_run(write_run_bag(tmp_path / "b", t, states, effort))
    dev = states.copy()
    dev[:, 2] -= math.pi
    u = np.append(effort[1:], effort[-1])
    expected = compute_metrics(t, dev, u, 2.0, 8.0)
    got = run_metrics(run, MetricOptions(window=8.0), 2.0)
    _same(got, expected)  # the same arrays (stamps via integer ns) give the same metrics
    # the damped sine's 2 % band: exp(-zeta wn Ts) ~ 0.02 * peak / amp -> a few tenths of s
    zeta, wn = 0.2, 6.0
    assert got.response.verdict == "stable"
    assert got.response.settling_time_s == pytest.approx(-math.log(0.02) / (zeta * wn),
                                                         rel=0.25)
    assert list(got.to_dict()) == list(ALL_DEFINITIONS)


def _profile_bag(path: Path, t: np.ndarray, truth: np.ndarray, measured: np.ndarray,
                 effort: np.ndarray, true_from: int = 0) -> Path:
    """A bag as a plant with a hardware profile records it: joint_states = the measurement,
    true_state = the exact state (same stamps; from sample ``true_from`` on)."""
    from rclpy.serialization import serialize_message

    from tsla_msgs_py.convert import state_to_joint_state

    with BagWriter(path, compression="none") as w:
        w.add_topic("joint_states", "sensor_msgs/msg/JointState")
        w.add_topic("true_state", "sensor_msgs/msg/JointState")
        for k, tk in enumerate(t):
            ns = round(tk * 1e9)
            w.write("/joint_states", serialize_message(
                state_to_joint_state(measured[k], ns, float(effort[k]))), ns + 10, ns + 10)
            if k >= true_from:
                w.write("/true_state", serialize_message(
                    state_to_joint_state(truth[k], ns, float(effort[k]))), ns + 20, ns + 20)
    return path


def test_true_state_is_the_state_when_the_bag_has_it(tmp_path: Path) -> None:
    t, truth, effort = damped()
    count = 2 * math.pi / 4096  # the measurement: whole encoder counts, a lagging rate
    measured = truth.copy()
    measured[:, 2] = math.pi + np.round((truth[:, 2] - math.pi) / count) * count
    measured[:, 3] = np.roll(truth[:, 3], 3)
    bag = _profile_bag(tmp_path / "b", t, truth, measured, effort)
    run = load_run(bag)
    assert run.state_source == "true_state"
    np.testing.assert_allclose(run.states, truth)
    assert run.measured is not None
    np.testing.assert_allclose(run.measured, measured)
    np.testing.assert_allclose(run.u_applied[:-1], effort[1:])  # effort as before
    # the metrics are those of the true state, computed directly on its arrays
    dev = truth.copy()
    dev[:, 2] -= math.pi
    expected = compute_metrics(t, dev, np.append(effort[1:], effort[-1]), 2.0)
    got = run_metrics(run, t0=2.0)
    _same(got, expected)
    assert got.state_source == "true_state"
    assert RunMetrics.from_dict(json.loads(dumps(got.to_dict()))) == got
    # the measurement, when asked for, and its metrics differ (quantised, lagging rate)
    meas = load_run(bag, state="joint_states")
    assert meas.state_source == "joint_states" and meas.measured is None
    np.testing.assert_allclose(meas.states, measured)
    assert run_metrics(meas, t0=2.0).response.peak_phi_deg != \
        got.response.peak_phi_deg
    # a bag without true_state: joint_states, and state="true_state" refuses it
    plain = write_run_bag(tmp_path / "c", t, truth, effort)
    assert load_run(plain).state_source == "joint_states"
    with pytest.raises(BagError, match="no true_state"):
        load_run(plain, state="true_state")
    with pytest.raises(BagError, match="state='x' is invalid"):
        load_run(plain, state="x")
    # samples are the stamps present on both topics (a true_state that starts late)
    late = load_run(_profile_bag(tmp_path / "d", t, truth, measured, effort, true_from=5))
    assert late.n == len(t) - 5 and late.t[0] == pytest.approx(t[5])


def test_metrics_files_without_state_source_read_as_joint_states() -> None:
    t, states, effort = damped(300)
    dev = states.copy()
    dev[:, 2] -= math.pi
    m = RunMetrics(compute_metrics(t, dev, effort, 0.5))
    data = json.loads(dumps(m.to_dict()))
    assert data["state_source"] == "joint_states"
    del data["state_source"]  # a metrics.json written before the key existed
    assert RunMetrics.from_dict(data) == m
    with pytest.raises(ValueError, match="state_source"):
        RunMetrics.from_dict({**data, "state_source": "guess"})


def test_t0_from_disturbance_topic(tmp_path: Path) -> None:
    t, states, effort = damped(600)
    # zeros before the onset are ignored; the first non-zero sample is the onset
    dist = [(0.5, 0.0, 0.0), (1.0, 0.0, 0.0), (2.0, 10.0, 0.0), (2.1, 0.0, 0.0)]
    run = load_run(write_run_bag(tmp_path / "b", t, states, effort, disturbance=dist))
    assert run.disturbance is not None and run.disturbance.t.size == 4
    assert run.default_t0() == pytest.approx(2.0)
    m = run_metrics(run)
    assert m.response.t0_s == pytest.approx(2.0)
    _same(m, run_metrics(run, t0=2.0))
    # a torque-only knock counts too
    run2 = load_run(write_run_bag(tmp_path / "c", t, states, effort,
                                  disturbance=[(1.5, 0.0, 0.3)]))
    assert run2.default_t0() == pytest.approx(1.5)


def test_command_source_and_tripped(tmp_path: Path) -> None:
    t, states, effort = damped(400)
    cmd = effort * 0.5
    run = load_run(write_run_bag(tmp_path / "b", t, states, effort, cmd=cmd, tripped_at=2.5))
    assert run.tripped and run.tripped_at == pytest.approx(3.0, abs=0.02)
    np.testing.assert_allclose(run.u("command"), cmd)
    m = run_metrics(run, MetricOptions(u_source="command"))
    assert m.response.verdict == "tripped" and m.u_source == "command"
    assert m.tripped_at_s == pytest.approx(run.tripped_at)
    assert m.response.peak_u_N == pytest.approx(float(np.max(np.abs(cmd))), rel=1e-9)
    assert run_metrics(run, tripped=False).response.verdict == "stable"
    run_nocmd = load_run(write_run_bag(tmp_path / "c", t, states, effort))
    with pytest.raises(BagError):
        run_nocmd.u("command")


def test_truncated_bag_reported(tmp_path: Path) -> None:
    t, states, effort = damped(2000)
    bag = tmp_path / "b"
    # small chunks so that a cut keeps most of the data
    from rclpy.serialization import serialize_message

    from tsla_msgs_py.convert import state_to_joint_state as js

    with BagWriter(bag, compression="none", chunk_size=4096) as w:
        w.add_topic("joint_states", "sensor_msgs/msg/JointState")
        for k, tk in enumerate(t):
            ns = round(tk * 1e9)
            w.write("/joint_states", serialize_message(js(states[k], ns, float(effort[k]))),
                    ns, ns)
    truncate_mcap(bag)
    run = load_run(bag)
    assert run.truncated and run.error
    assert 100 < run.n < 2000
    m = run_metrics(run)
    assert m.truncated is True
    assert RunMetrics.from_dict(json.loads(dumps(m.to_dict()))) == m  # strict JSON round trip


def test_not_a_bag(tmp_path: Path) -> None:
    with pytest.raises(BagError):
        load_run(tmp_path / "missing")
    empty = tmp_path / "e"
    with BagWriter(empty, compression="none") as w:
        w.add_topic("cmd_force", "geometry_msgs/msg/WrenchStamped")
    with pytest.raises(BagError, match="joint_states"):
        load_run(empty)


def test_jsonable_encoding() -> None:
    data = {"a": math.inf, "b": -math.inf, "c": math.nan, "d": np.float64(1.5),
            "e": (1, 2), "f": np.array([1.0, math.inf]), "g": np.int64(3), "h": np.bool_(True)}
    back = json.loads(json.dumps(jsonable(data), allow_nan=False))
    assert back == {"a": "inf", "b": "-inf", "c": None, "d": 1.5, "e": [1, 2],
                    "f": [1.0, "inf"], "g": 3, "h": True}
    with pytest.raises(TypeError):
        jsonable(object())


def _cli(argv: list[str]) -> int:
    from tsla_tools.cli.metrics import register

    parser = argparse.ArgumentParser(prog="tsla")
    sub = parser.add_subparsers(dest="command")
    register(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))


def test_cli_table_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t, states, effort = damped(500)
    a = write_run_bag(tmp_path / "a", t, states, effort, disturbance=[(2.0, 10.0, 0.0)])
    b = write_run_bag(tmp_path / "b", t, states, effort, stamp_offset_ns=10**18)
    assert _cli(["metrics", str(a), str(b)]) == 0
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert lines[0].startswith("bag") and "Ts[s]" in lines[0]
    assert len(lines) == 3 and "stable" in lines[1]
    assert _cli(["metrics", str(a), "--t0", "2.0", "--window", "2.5", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["schema"] == "tsla-run-metrics/1"
    m = RunMetrics.from_dict(data["runs"][0]["metrics"])  # read back through the record
    assert m.response.t0_s == 2.0 and m.response.window_s == pytest.approx(2.5)
    assert m == run_metrics(load_run(a), MetricOptions(window=2.5), 2.0)


def test_cli_truncated_and_missing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t, states, effort = damped(3000)
    bag = tmp_path / "t"
    from rclpy.serialization import serialize_message

    from tsla_msgs_py.convert import state_to_joint_state as js

    with BagWriter(bag, compression="none", chunk_size=4096) as w:
        w.add_topic("joint_states", "sensor_msgs/msg/JointState")
        for k, tk in enumerate(t):
            ns = round(tk * 1e9)
            w.write("/joint_states", serialize_message(js(states[k], ns, float(effort[k]))),
                    ns, ns)
    truncate_mcap(bag)
    assert _cli(["metrics", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "truncated" in out and "yes" in out
    assert _cli(["metrics", str(bag), str(tmp_path / "nope")]) == 1
    out = capsys.readouterr().out
    assert "error:" in out and "yes" in out


def test_cli_registered_in_tsla_main(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from tsla_tools.cli import main as tsla
    from tsla_tools.cli.main import COMMAND_MODULES

    assert "tsla_tools.cli.metrics" in COMMAND_MODULES
    t, states, effort = damped(300)
    a = write_run_bag(tmp_path / "a", t, states, effort)
    assert tsla(["metrics", str(a), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["runs"][0]["metrics"]["verdict"] == "stable"
