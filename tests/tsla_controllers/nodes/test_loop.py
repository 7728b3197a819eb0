"""The closed loop on the real graph: controllers, mux, live switching, fallback, latency."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from graph import Pacer, Recorder

from tsla_controllers.lqr import LqrController
from tsla_controllers.pid import PAPER_PI
from tsla_msgs_py.params_client import set_parameters
from tsla_plant import integrate
from tsla_plant.dynamics import to_deviation
from tsla_plant.linear import transfer_functions
from tsla_tools.launch.graph import Graph, GraphSpec

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TILT = [0.0, 0.0, math.pi + 0.1, 0.0]


def run_lockstep(ros_node, tmp_path, active: str, seconds: float,
                 at_sample=None, blend_time: float = 0.0) -> Recorder:
    """A lockstep graph of lqr, pi and pid from TILT. With ``at_sample(stamp_ns)``, the
    test paces the loop (it stands in for the disturbance node) and acts at exact times."""
    rec = Recorder(ros_node)
    pacer = Pacer(ros_node) if at_sample is not None else None
    plant = {"initial_state": TILT, "min_subscribers": 6,
             "sync_disturbance": pacer is not None}
    # joint_states subscribers: 3 controllers, mux, this test's recorder, and either the
    # disturbance node or this test's pacer
    spec = GraphSpec(mode="lockstep", controllers=["lqr", "pi", "pid"], active=active,
                     disturbance=pacer is None,
                     node_params={"plant": plant, "mux": {"blend_time": blend_time}},
                     log_dir=str(tmp_path / f"logs-{active}"))
    with Graph(spec) as graph:
        deadline = time.monotonic() + 120
        while rec.sim_time() < seconds and time.monotonic() < deadline:
            rec.spin_until(lambda: False, 0.01)
            graph.check_alive()
            # the pacer holds the loop until this test hears the mux too: the plant waits
            # for joint_states subscribers only, and a cmd_force reader matched late
            # missed the first 0.4 s of commands, and with them the switch (1 run in 4)
            if pacer is not None and rec.matched("cmd_force"):
                pacer.release(at_sample)
    assert rec.sim_time() >= seconds, "the lockstep graph did not get there in time"
    return rec


def test_lqr_balances_and_matches_the_offline_core(ros_node, tmp_path) -> None:
    rec = run_lockstep(ros_node, tmp_path, "lqr", 6.0)
    stamps, states = rec.stamps(), rec.states()
    # a slow graph start makes the plant re-send sample 0 (STARTUP_RESEND): the same
    # stamp and state again, not a gap
    repeat = np.r_[False, np.diff(stamps) == 0]
    assert np.all(stamps[repeat] == 0) and np.all(states[repeat] == states[0])
    stamps, states = stamps[~repeat], states[~repeat]
    assert np.array_equal(np.diff(stamps), np.full(len(stamps) - 1, 5_000_000))  # no gap
    dev = np.array([to_deviation(s) for s in states])
    after = stamps * 1e-9 >= 5.0
    assert np.max(np.abs(np.degrees(dev[after, 2]))) < 0.5
    assert np.max(np.abs(dev[after, 0])) < 0.01
    ref = integrate(stamps[-1] * 1e-9, initial_state=TILT, controller=LqrController())
    k0 = round(stamps[0] * 200e-9)
    np.testing.assert_allclose(states, ref.states[k0:k0 + len(states)], atol=1e-6)


def test_pid_holds_the_pendulum_while_the_cart_drifts(ros_node, tmp_path) -> None:
    rec = run_lockstep(ros_node, tmp_path, "pid", 8.0)
    dev = np.array([to_deviation(s) for s in rec.states()])
    t = rec.stamps() * 1e-9
    assert np.max(np.abs(np.degrees(dev[t > 4, 2]))) < 2.0  # upright (a slow wobble)
    assert np.max(np.abs(np.degrees(dev[-200:, 2]))) < 0.5
    # x is not controlled: the cart ends away from the origin (offline, over 40 s, it
    # drifts without bound: see test_pid.py; the graph equals the offline core to 1e-6).
    assert abs(dev[-1, 0]) > 0.01


def test_pi_with_the_paper_gains_is_unstable(ros_node, tmp_path) -> None:
    """Errata: the closed loop of the linear model with the paper's PI gains has poles in
    the right half plane (Routh needs Ki < ~4.5 at Kp = 27.2; the paper's Ki is 85.6), so
    the graph shows a growing oscillation."""
    kp, ki = PAPER_PI["kp"], PAPER_PI["ki"]
    tf = transfer_functions()["theta"]  # Phi(s)/U(s) of the plant's own linear model
    # u = -(kp + ki/s) phi  =>  s den(s) + (kp s + ki) num(s) = 0
    poles = np.roots(np.polyadd(np.polymul([1.0, 0.0], tf.den), np.polymul([kp, ki], tf.num)))
    assert np.max(poles.real) > 0.1, poles  # not Hurwitz
    rec = run_lockstep(ros_node, tmp_path, "pi", 4.0)
    dev = np.array([to_deviation(s) for s in rec.states()])
    peak_early = np.max(np.abs(dev[:200, 2]))
    peak_late = np.max(np.abs(dev[-200:, 2]))
    assert peak_late > 3 * peak_early  # the oscillation grows: the pendulum falls


def test_live_switching_is_bumpless(ros_node, tmp_path) -> None:
    switches: list[tuple[str, int]] = []

    def plan(stamp: int) -> None:
        for at, name in ((0.4, "pid"), (2.5, "lqr")):
            if stamp == round(at * 1e9):
                assert set_parameters(ros_node, "mux", {"active": name})[0].successful
                switches.append((name, stamp))

    blend = 0.5
    rec = run_lockstep(ros_node, tmp_path, "lqr", 5.0, at_sample=plan, blend_time=blend)
    assert [n for n, _ in switches] == ["pid", "lqr"]
    dev = np.array([to_deviation(s) for s in rec.states()])
    assert np.max(np.abs(np.degrees(dev[:, 2]))) < 20.0  # up all along (start: 5.7 deg)
    assert np.max(np.abs(np.degrees(dev[-200:, 2]))) < 0.5
    # The source of each forwarded command tells where the switch happened.
    src = {stamp: who for stamp, who, _ in rec.command_meta}
    stamps = rec.stamps()
    effort = rec.efforts()
    jumps: dict[str, float] = {}
    typical: dict[str, float] = {}
    kswitch: dict[str, int] = {}
    for name in ("pid", "lqr"):
        ks = [k for k in range(1, len(stamps)) if src.get(stamps[k - 1]) == name
              and src.get(stamps[k - 2] if k >= 2 else -1) not in (None, name)]
        assert ks, f"no switch to {name} seen"
        k = ks[0]  # effort at sample k is the force applied over the tick from k-1
        kswitch[name] = k
        jumps[name] = float(np.max(np.abs(np.diff(effort[k - 1:k + int(blend * 200)]))))
        typical[name] = float(np.median(np.abs(np.diff(effort[max(1, k - 100):k]))))
        print(f"switch to {name}: max |dF| per tick over the blend = {jumps[name]:.4f} N "
              f"(typical tick change before {typical[name]:.4f} N)")
    # 1. LQR -> PID is bumpless by tracking: PID aligned its integrator to the applied
    #    force on standby, so the step at the switch is one tick of PID's own dynamics.
    assert jumps["pid"] < 3 * typical["pid"] + 1e-3
    # 2. PID -> LQR is bumpless by the blend: the mux forwards (1 - a) u_pid + a u_lqr with
    #    a = (t - t_switch) / blend_time; checked against both controllers' own commands.
    k = kswitch["lqr"]
    t_sw = stamps[k - 1]
    for j in range(k - 1, k - 1 + int(blend * 200)):
        a = (stamps[j] - t_sw) * 1e-9 / blend
        u_pid = rec.per_controller["pid"][int(stamps[j])]
        u_lqr = rec.per_controller["lqr"][int(stamps[j])]
        assert effort[j + 1] == pytest.approx((1 - a) * u_pid + a * u_lqr, abs=1e-9), (
            j - k + 1, a, u_pid, u_lqr, effort[j - 1:j + 3])
    disagreement = abs(rec.per_controller["pid"][int(t_sw)] - rec.per_controller["lqr"][int(t_sw)])
    print(f"  PID and LQR disagree by {disagreement:.3f} N at the switch: an instant switch "
          f"would step by that much")
    # the largest step during the blend is a fraction of what an instant switch costs
    assert jumps["lqr"] < 0.25 * disagreement


def test_killed_controller_falls_back_and_unknown_names_are_refused(ros_node, tmp_path) -> None:
    """Lockstep, so the outcome does not depend on machine load: the plant waits while the
    mux notices (on the wall clock) that the active controller has gone quiet."""
    rec = Recorder(ros_node)
    spec = GraphSpec(mode="lockstep", controllers=["lqr", "pid"], active="pid",
                     node_params={"plant": {"initial_state": TILT, "min_subscribers": 5},
                                  "mux": {"command_timeout": 0.05}},
                     log_dir=str(tmp_path / "logs"))
    with Graph(spec) as graph:
        assert rec.spin_until(lambda: rec.sim_time() > 2.0, 60.0), graph.log_tail("plant")
        res = set_parameters(ros_node, "mux", {"active": "anfis2"})[0]
        assert not res.successful and "available" in res.reason and "lqr" in res.reason
        n = len(rec.samples)
        assert rec.spin_until(lambda: len(rec.samples) > n + 100, 10.0)  # loop undisturbed
        first = min(w for _, _, w in rec.command_meta)
        rec.spin_until(lambda: time.monotonic() > first + 2.5, 5.0)  # past the start-up grace
        graph.kill("pid")
        killed = time.monotonic()
        assert rec.spin_until(lambda: any(w > killed and who == "lqr"
                                          for _, who, w in rec.command_meta), 10.0)
        t_kill = rec.sim_time()
        assert rec.spin_until(lambda: rec.sim_time() > t_kill + 4.0, 60.0)
        assert rec.spin_until(lambda: rec.diagnostics.get("tsla/mux", {})
                              .get("fallback_engaged") == "True", 5.0)
        plant = dict(rec.diagnostics["tsla/plant"])
    assert sorted({who for _, who, _ in rec.command_meta}) == ["lqr", "pid"]
    last_pid = max(w for _, who, w in rec.command_meta if who == "pid")
    first_lqr = min(w for _, who, w in rec.command_meta if who == "lqr" and w > last_pid)
    gap = first_lqr - last_pid
    print(f"fallback gap {1e3 * gap:.1f} ms (command_timeout 50 ms); plant lockstep "
          f"timeouts {plant['lockstep_timeouts']}")
    assert gap > 0  # lqr took over after pid's last command (the figure is printed above)
    assert plant["lockstep_timeouts"] == "0"  # the plant never had to advance on its own
    dev = np.array([to_deviation(s) for s in rec.states()])
    assert np.max(np.abs(np.degrees(dev[-200:, 2]))) < 0.5  # still up, now under LQR


def test_realtime_latency_is_measured_and_reported(ros_node, tmp_path, capsys) -> None:
    from tsla_tools.cli.main import main as tsla

    rec = Recorder(ros_node)
    spec = GraphSpec(mode="realtime", controllers=["lqr"], active="lqr",
                     node_params={"plant": {"initial_state": TILT}},
                     log_dir=str(tmp_path / "logs"))
    with Graph(spec):
        assert rec.spin_until(lambda: rec.sim_time() > 4.0
                              and rec.diagnostics.get("tsla/plant", {})
                              .get("latency_samples", "0") not in ("0", ""), 60.0)
        plant = dict(rec.diagnostics["tsla/plant"])
        capsys.readouterr()
        assert tsla(["status", "--timeout", "5"]) == 0
        status = capsys.readouterr().out
    assert "latency" in status and "tsla/plant" in status and "rate_hz_achieved" in status
    median = float(plant["latency_ms_median"])
    print(f"realtime: latency median {median} ms, p99 {plant['latency_ms_p99']} ms, "
          f"max {plant['latency_ms_max']} ms, rate {plant['rate_hz_achieved']} Hz, "
          f"deadline misses {plant['deadline_misses']}")
    assert math.isfinite(median) and median > 0  # measured (the figure is printed above)
    dev = np.array([to_deviation(s) for s in rec.states()])
    assert np.max(np.abs(np.degrees(dev[-200:, 2]))) < 1.0
