"""The experiment's offline runs (tsla_tools.experiment.offline) against independent paths:
hand-built schedules and plants, a bag written from the same trajectory and read back with
``load_run``, and (marked ``ros``) the lockstep graph itself.

"LQR on ip02 balances for 60 s under the paper's noise test" is tested as the
offline core for 60 s plus one shorter graph run (10 s) that equals the offline core: a
60 s lockstep graph run is too slow for the suite.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tsla_controllers.lqr import LqrController
from tsla_plant.config import PlantConfig
from tsla_plant.disturbance import BandLimitedWhiteNoise, DisturbanceSchedule, Impulse
from tsla_plant.integrate import integrate
from tsla_tools.analysis.bag_metrics import Run, load_run, run_metrics
from tsla_tools.bag import BagWriter
from tsla_tools.experiment import offline
from tsla_tools.experiment.beyond import profile_plant
from tsla_tools.experiment.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]
PAPER = load_scenario(ROOT / "scenarios" / "paper.yaml")
PLANS = {p.name: p for p in PAPER.test_runs()}
IP02 = profile_plant(PAPER.plant, "ip02")


def test_profile_plant_lets_the_profile_win_where_it_has_settings() -> None:
    assert PAPER.plant["actuator.kind"] == "ideal"  # the paper's own setting...
    cfg = PlantConfig.from_flat(IP02)
    ref = PlantConfig.from_flat({"hardware.profile": "ip02", "rate_hz": 200.0, "substeps": 5})
    assert cfg.actuator == ref.actuator and cfg.actuator.kind.value == "dc_motor"  # ...yields
    assert (cfg.sensors, cfg.command_delay, cfg.model) == (ref.sensors, ref.command_delay,
                                                           ref.model)
    assert cfg.initial_state == (0.0, 0.0, math.pi, 0.0)  # the rest of the plant is kept


def test_schedules_equal_hand_built_ones() -> None:
    times = np.arange(0, 7001) / 200.0
    imp = offline.schedule_from_params(PLANS["impulse_20"].disturbance)
    ref = DisturbanceSchedule([Impulse(0.02, 0.1, "pole", 20.0)])
    np.testing.assert_array_equal(imp.values(times), ref.values(times))
    assert np.count_nonzero(imp.values(times)[:, 1]) == 20  # 0.1 s at 200 Hz, on the hinge
    noise = offline.schedule_from_params(PLANS["noise"].disturbance)
    ref = DisturbanceSchedule(noise=BandLimitedWhiteNoise(1e-4, 0.01, 23341, "pole", 0.0))
    np.testing.assert_array_equal(noise.values(times[:6001]), ref.values(times[:6001]))
    with pytest.raises(ValueError, match=r"noise\.start"):
        offline.schedule_from_params({"noise.enabled": True, "noise.start": -1.0})


def test_stamp_time_hands_the_law_the_nodes_time() -> None:
    seen: list[float] = []

    class Law:
        def compute(self, t: float, state: np.ndarray) -> float:
            seen.append(t)
            return 0.0

    cfg = PlantConfig.from_flat(PAPER.plant)
    wrapped = offline.StampTime(Law(), cfg)  # type: ignore[arg-type]
    for k in range(2001):
        wrapped.compute(k / 200.0, np.zeros(4))
    # what the controller node computes with: the stamp in integer ns, times 1e-9
    assert seen == [round(k * 1_000_000_000 / 200) * 1e-9 for k in range(2001)]
    assert any(k / 200.0 != t for k, t in enumerate(seen))  # which the tick time is not


def test_an_ip02_run_is_the_plant_config_on_the_offline_core() -> None:
    plan = PLANS["noise"]
    traj = offline.simulate_run(IP02, "lqr", 2.0, plan.disturbance)
    cfg = PlantConfig.from_flat({"hardware.profile": "ip02"})
    sched = DisturbanceSchedule(noise=BandLimitedWhiteNoise(1e-4, 0.01, 23341, "pole", 0.0))
    ref = integrate(2.0, cfg.model, controller=LqrController(), disturbance=sched.value,
                    actuator=cfg.actuator, delay_ticks=cfg.command_delay, sensors=cfg.sensors)
    np.testing.assert_array_equal(traj.states, ref.states)
    assert traj.measured is not None and ref.measured is not None
    np.testing.assert_array_equal(traj.measured, ref.measured)
    np.testing.assert_array_equal(traj.applied, ref.applied)


def _write_bag(path: Path, run: Run) -> Path:
    """The run as the plant, the disturbance node and the recorder would have recorded it."""
    from rclpy.serialization import serialize_message

    from tsla_msgs_py.convert import disturbance_to_wrench, state_to_joint_state

    assert run.measured is not None and run.disturbance is not None
    with BagWriter(path, compression="none") as w:
        for topic, typ in (("joint_states", "sensor_msgs/msg/JointState"),
                           ("true_state", "sensor_msgs/msg/JointState"),
                           ("disturbance", "geometry_msgs/msg/WrenchStamped")):
            w.add_topic(topic, typ)
        for k in range(run.n):
            ns = round(k * 1e9 / 200)
            w.write("/joint_states", serialize_message(state_to_joint_state(
                run.measured[k], ns, float(run.effort[k]))), ns + 1, ns + 1)
            w.write("/true_state", serialize_message(state_to_joint_state(
                run.states[k], ns, float(run.effort[k]))), ns + 2, ns + 2)
            if k < run.disturbance.t.size:
                w.write("/disturbance", serialize_message(disturbance_to_wrench(
                    float(run.disturbance.force[k]), float(run.disturbance.torque[k]), ns)),
                    ns + 3, ns + 3)
    return path


def test_the_offline_run_is_what_load_run_reads_from_its_bag(tmp_path: Path) -> None:
    plan = PLANS["impulse_30"]
    cfg = PlantConfig.from_flat(IP02)
    traj = offline.simulate_run(IP02, "lqr", 21.0, plan.disturbance)
    run = offline.trajectory_run(traj, cfg)
    assert run.state_source == "true_state"
    back = load_run(_write_bag(tmp_path / "bag", run))
    assert back.state_source == "true_state" and back.n == run.n
    for name in ("t", "states", "dev", "effort", "u_applied", "measured"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name), err_msg=name)
    assert back.default_t0() == run.default_t0() == pytest.approx(20.0)
    assert run_metrics(back, PAPER.metrics) == run_metrics(run, PAPER.metrics)


def test_lqr_on_ip02_balances_for_60_s_under_the_paper_noise_test() -> None:
    plan = PLANS["noise"]
    traj = offline.simulate_run(IP02, "lqr", 60.0, plan.disturbance)
    assert len(traj.t) == 12001 and np.isfinite(traj.states).all()
    phi = np.degrees(np.abs(traj.deviation[:, 2]))
    x = np.abs(traj.states[:, 0])
    assert phi.max() < 15.0 and x.max() < 0.5  # up and on a short track, for the whole minute
    assert phi[6000:].max() < 15.0  # and still in the second half
    # the controller saw encoder counts and filtered rates, not the state
    assert traj.measured is not None and not np.array_equal(traj.measured, traj.states)
    m = run_metrics(offline.trajectory_run(traj, PlantConfig.from_flat(IP02)), PAPER.metrics)
    assert m.response.verdict == "stable" and m.state_source == "true_state"


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("compose", [False, True], ids=["separate", "composed"])
def test_the_lockstep_graph_equals_the_offline_core(tmp_path: Path, compose: bool) -> None:
    """LQR on ip02 under the noise test (10 s), and PID (a law of time) on the ideal plant
    through a knock: the graph's bags against the offline core, sample for sample; with a
    process per node and with the loop composed in one (what ``tsla experiment`` runs)."""
    from tsla_tools.experiment.lockstep import Runner

    runner = Runner(tmp_path, PAPER.plant, lambda _m: None, compose=compose)
    try:
        noise = PLANS["noise"]
        runner.run("ip02_noise_lqr", "lqr", tmp_path / "ip02", 10.0, noise.disturbance,
                   plant_base=IP02)
        imp = {**PLANS["impulse_30"].disturbance, "impulse.times": [0.5]}
        runner.run("ideal_pid", "pid", tmp_path / "pid", 3.0, imp)
    finally:
        runner.close()
    logs = {p.name for p in (tmp_path / "logs" / "ideal_pid").iterdir()}
    assert ("loop.log" in logs) == compose and ("plant.log" in logs) != compose, logs
    graph = load_run(tmp_path / "ip02")
    ref = offline.trajectory_run(offline.simulate_run(IP02, "lqr", 10.0, noise.disturbance),
                                 PlantConfig.from_flat(IP02))
    assert graph.state_source == "true_state" and graph.n == ref.n == 2001
    assert graph.measured is not None and ref.measured is not None
    assert np.max(np.abs(graph.states - ref.states)) <= 1e-9
    assert np.max(np.abs(graph.measured - ref.measured)) <= 1e-9
    assert np.max(np.degrees(np.abs(graph.dev[:, 2]))) < 15.0  # balancing on the graph too
    g, o = run_metrics(graph, PAPER.metrics), run_metrics(ref, PAPER.metrics)
    assert g.response.verdict == o.response.verdict == "stable"
    assert g.response.peak_phi_deg == pytest.approx(o.response.peak_phi_deg, abs=1e-9)
    pid_graph = load_run(tmp_path / "pid")
    pid_ref = offline.trajectory_run(offline.simulate_run(PAPER.plant, "pid", 3.0, imp),
                                     PlantConfig.from_flat(PAPER.plant))
    assert pid_graph.state_source == "joint_states" and pid_graph.n == pid_ref.n
    np.testing.assert_array_equal(pid_graph.states, pid_ref.states)  # bit for bit
    np.testing.assert_array_equal(pid_graph.effort, pid_ref.effort)
