"""The plant on one host, LQR and the mux on another: two network namespaces joined by veth.

Each namespace is a host of its own (its own interfaces, loopback and routes; no shared
memory transport, UDPv4 only), so every sample and every command crosses the veth pair.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import netns
import numpy as np
import pytest

from tsla_controllers.lqr import LqrController
from tsla_plant import integrate
from tsla_plant.dynamics import to_deviation
from tsla_tools.launch.graph import Graph, GraphSpec

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TILT = [0.0, 0.0, math.pi + 0.1, 0.0]
RATE_HZ = 200.0
STOP_S = 6.0
PROBE = str(Path(netns.__file__).resolve())


@pytest.fixture
def hosts() -> netns.TwoHosts:
    reason = netns.unavailable()
    if reason:
        pytest.skip(reason)
    pair = netns.TwoHosts(f"tsla{os.getpid()}")
    try:
        pair.__enter__()
    except OSError as exc:
        pytest.skip(f"two-host test: cannot make network namespaces here ({exc})")
    try:
        yield pair
    finally:
        pair.close()


def run_two_hosts(hosts: netns.TwoHosts, tmp_path: Path, mode: str) -> dict:
    """Plant and probe on host a, LQR and the mux on host b, until plant time STOP_S."""
    plant = {"initial_state": TILT, "rate_hz": RATE_HZ, "stop_time": STOP_S,
             "min_subscribers": 3}  # lqr, mux and the probe on joint_states
    spec = GraphSpec(mode=mode, controllers=["lqr"], active="lqr", disturbance=False,
                     node_params={"plant": plant}, log_dir=str(tmp_path / "logs"))
    graph = Graph(spec)
    out = tmp_path / "probe.json"
    probe = hosts.popen(0, [sys.executable, PROBE, str(out), "--stop-time", str(STOP_S),
                            "--timeout", "150"], tmp_path / "probe.log")
    hosts.popen(0, graph.command("plant"), tmp_path / "plant.log")
    for name in ("lqr", "mux"):
        hosts.popen(1, graph.command(name), tmp_path / f"{name}.log")
    code = probe.wait(timeout=180)
    logs = {p.name: p.read_text(errors="replace")[-1500:] for p in tmp_path.glob("*.log")}
    assert code == 0, f"the probe did not see plant time {STOP_S} s: {logs}"
    return json.loads(out.read_text())


def _run(data: dict) -> tuple[np.ndarray, np.ndarray]:
    rows = np.array(data["samples"])
    stamps, states = rows[:, 0], rows[:, 1:5]
    keep = np.r_[True, np.diff(stamps) > 0]  # sample 0 re-sent until the graph is connected
    return stamps[keep], states[keep]


def test_lockstep_across_two_hosts_is_the_offline_run(hosts, tmp_path) -> None:
    stamps, states = _run(run_two_hosts(hosts, tmp_path, "lockstep"))
    assert stamps[-1] == pytest.approx(STOP_S)
    assert np.allclose(np.diff(stamps), 1.0 / RATE_HZ)  # every sample, none lost
    ref = integrate(STOP_S, initial_state=TILT, controller=LqrController())
    k0 = round(stamps[0] * RATE_HZ)
    np.testing.assert_allclose(states, ref.states[k0:k0 + len(states)], atol=1e-6)
    dev = np.array([to_deviation(s) for s in states])
    assert np.max(np.abs(np.degrees(dev[stamps >= STOP_S - 1.0, 2]))) < 0.5  # balanced


def test_realtime_at_200_hz_across_two_hosts_balances(hosts, tmp_path) -> None:
    data = run_two_hosts(hosts, tmp_path, "realtime")
    stamps, states = _run(data)
    # plant time from the held sample 0 the first command answered (realtime stamps are
    # system time): every stamp is a tick deadline k / rate; a loaded machine may skip
    # deadlines (the plant stops after stop_time * rate ticks, so its last stamp is late by
    # the deadlines it skipped)
    ticks = stamps * RATE_HZ
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)
    assert STOP_S - 1e-6 <= stamps[-1] <= STOP_S + 0.5
    assert np.mean(np.diff(stamps) < 1.5 / RATE_HZ) > 0.9  # most deadlines were met
    dev = np.array([to_deviation(s) for s in states])
    assert abs(dev[0, 2] - 0.1) < 1e-9  # it started tilted: LQR had to act
    assert np.max(np.abs(dev[:, 2])) < 0.2  # never fell
    last = stamps >= STOP_S - 1.0
    assert np.max(np.abs(np.degrees(dev[last, 2]))) < 1.0
    assert np.max(np.abs(dev[last, 0])) < 0.05
    plant = data["diagnostics"][-1]  # its commands came back across the veth, and were timed
    assert int(plant["latency_samples"]) > 0 and float(plant["latency_ms_median"]) > 0
