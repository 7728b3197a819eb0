"""The plant node as a real process: samples, lockstep determinism, refusals, diagnostics."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys

import numpy as np
import pytest
from graph import EchoController, Recorder, wait_connected
from helpers import nodes, start_node
from rcl_interfaces.msg import ParameterType, SetParametersResult
from std_srvs.srv import Trigger

from tsla_msgs_py.params_client import describe_parameters, get_parameters, set_parameters
from tsla_plant import integrate
from tsla_plant.dynamics import to_deviation
from tsla_plant.params import PHYSICAL_MAX

pytestmark = pytest.mark.ros
TILT = [0.0, 0.0, math.pi - 0.05, 0.0]
FREE = {"initial_state": TILT, "hold_until_command": False}
"""A bare plant that runs free from the start (the default holds until a command comes)."""
K = np.array([-34.641, -20.726, 67.034, 13.088])


def _ticks(samples: list, ref_states: np.ndarray, rate_hz: float = 200.0) -> list[int]:
    """The tick index of each sample: realtime stamps are the system time of each tick's
    deadline, which the recorder may have joined late and which skip the deadlines a loaded
    machine missed (the plant integrates one tick per sample all the same), so the first
    sample is placed on the offline trajectory by its state (to 1e-12), and the others
    follow it one tick each (the reader is reliable: it loses none); their stamps advance by
    whole periods, at least one each."""
    first_state = np.asarray(samples[0][1])
    k0 = int(np.argmin(np.max(np.abs(ref_states - first_state), axis=1)))
    np.testing.assert_allclose(first_state, ref_states[k0], atol=1e-12)
    period = 1e9 / rate_hz
    for (a, _, _), (b, _, _) in itertools.pairwise(samples):
        steps = (b - a) / period
        assert steps >= 1 - 1e-6 and abs(steps - round(steps)) < 1e-3, (a, b)
    return [k0 + i for i in range(len(samples))]


def test_falling_pendulum_matches_offline_core(ros_node) -> None:
    """Realtime, no controller: the watchdog holds zero force, so every sample equals the
    offline trajectory's sample of the same stamp."""
    rec = Recorder(ros_node)
    with nodes(start_node("tsla_plant.plant_node", {"initial_state": TILT, "rate_hz": 200.0,
                                                    "hold_until_command": False})):
        assert wait_connected(ros_node, "joint_states", publishers=1)
        assert rec.spin_until(lambda: len(rec.samples) >= 150, 20.0)
    span = (rec.samples[-1][0] - rec.samples[0][0]) * 1e-9
    ref = integrate(span + 10.0, initial_state=TILT, rate_hz=200, substeps=5)
    checked = 0
    for (_stamp, state, effort), k in zip(rec.samples, _ticks(rec.samples, ref.states),
                                          strict=True):
        if k < len(ref.t):
            np.testing.assert_allclose(state, ref.states[k], atol=1e-12)
            assert effort == 0.0
            checked += 1
    assert checked >= 100
    assert abs(rec.samples[-1][1][2] - math.pi) > abs(TILT[2] - math.pi)  # it is falling


def _lockstep_run(ros_node, ticks: int) -> np.ndarray:
    rec = Recorder(ros_node)
    EchoController(ros_node, lambda s: float(-K @ [s[0], s[1], s[2] - math.pi, s[3]])
                   + 0.3 * math.sin(7 * s[0]))
    params = {"mode": "lockstep", "initial_state": TILT, "min_subscribers": 2}
    with nodes(start_node("tsla_plant.plant_node", params)):
        assert rec.spin_until(lambda: len(rec.samples) >= ticks, 30.0)
    return rec.states()[:ticks]


def test_lockstep_runs_are_identical(rclpy_context) -> None:
    import rclpy

    runs = []
    for i in range(2):
        node = rclpy.create_node(f"lockstep_run_{i}")
        runs.append(_lockstep_run(node, 400))
        node.destroy_node()
    assert np.array_equal(runs[0], runs[1])
    # and the loop really closed (the pendulum came back up)
    assert abs(runs[0][-1][2] - math.pi) < 0.01


def test_lockstep_equals_offline_closed_loop(ros_node) -> None:
    states = _lockstep_run(ros_node, 300)

    def law(t: float, d: np.ndarray) -> float:
        return float(-K @ d) + 0.3 * math.sin(7 * d[0])

    ref = integrate(299 / 200, initial_state=TILT, controller=law)
    np.testing.assert_allclose(states, ref.states, atol=1e-9)


def test_nan_commands_are_rejected_and_the_plant_keeps_running(ros_node) -> None:
    rec = Recorder(ros_node)
    EchoController(ros_node, lambda s: math.nan)
    with nodes(start_node("tsla_plant.plant_node", FREE)) as (proc,):
        assert rec.spin_until(lambda: int(rec.diagnostics.get("tsla/plant", {})
                                          .get("rejected_commands", 0)) > 50, 20.0)
        assert proc.poll() is None
        assert np.all(np.isfinite(rec.states()))
        n = len(rec.samples)
        assert rec.spin_until(lambda: len(rec.samples) > n + 250, 5.0)  # > 1 s: a log line
    out = proc.captured
    assert "rejected commands" in out and "nonfinite" in out


@pytest.mark.parametrize("param,value,needle", [("model.pole_mass", "-1.0", "model.pole_mass"),
                                                ("mode", "fast", "mode='fast'"),
                                                ("rate_hz", "5000.0", "rate_hz")])
def test_invalid_parameter_refuses_to_start(param: str, value: str, needle: str) -> None:
    proc = subprocess.run([sys.executable, "-m", "tsla_plant.plant_node", "--ros-args", "-p",
                           f"{param}:={value}"], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert needle in proc.stderr and "must be" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_invalid_live_parameter_is_refused_and_plant_keeps_running(ros_node) -> None:
    rec = Recorder(ros_node)
    with nodes(start_node("tsla_plant.plant_node", FREE)) as (proc,):
        assert rec.spin_until(lambda: len(rec.samples) > 10, 20.0)
        results: list[SetParametersResult] = set_parameters(ros_node, "plant",
                                                            {"model.pole_mass": -1.0})
        assert not results[0].successful and "model.pole_mass" in results[0].reason
        results = set_parameters(ros_node, "plant", {"mode": "lockstep"})
        assert not results[0].successful  # start-up only: read-only in ROS
        assert "read-only" in results[0].reason and "mode" in results[0].reason
        results = set_parameters(ros_node, "plant", {"actuator.kind": "jet"})
        assert not results[0].successful and "dc_motor" in results[0].reason
        ok = set_parameters(ros_node, "plant", {"track_limit": 2.0})
        assert ok[0].successful
        n = len(rec.samples)
        assert rec.spin_until(lambda: len(rec.samples) > n + 20, 5.0)
        assert proc.poll() is None


def _fifo_permitted() -> bool:
    import threading

    from tsla_plant.gates import fifo_priority

    got: list[str | None] = []
    t = threading.Thread(target=lambda: got.append(fifo_priority(50)))
    t.start()
    t.join()
    return got[0] is None


def test_reset_service_and_realtime_rate(ros_node) -> None:
    rec = Recorder(ros_node)
    with nodes(start_node("tsla_plant.plant_node", FREE)):
        assert rec.spin_until(lambda: "rate_hz_achieved" in rec.diagnostics.get("tsla/plant", {})
                              and len(rec.samples) > 300, 20.0)
        client = ros_node.create_client(Trigger, "plant/reset")
        assert client.wait_for_service(timeout_sec=10)
        fut = client.call_async(Trigger.Request())
        assert rec.spin_until(fut.done, 10.0) and fut.result().success
        n = len(rec.samples)
        before = [s for _, s, _ in rec.samples[:n]]
        # samples published before the reset may still be queued (a loaded machine): wait
        # for the first one near the initial tilt again
        assert rec.spin_until(lambda: any(abs(s[2] - TILT[2]) < 0.01
                                          for _, s, _ in rec.samples[n:]), 30.0)
        rate = float(rec.diagnostics["tsla/plant"]["rate_hz_achieved"])
        priority = int(rec.diagnostics["tsla/plant"]["realtime_priority"])
    # the tick thread asked for SCHED_FIFO 50 (the default); a machine that refuses it
    # (no CAP_SYS_NICE) gets normal scheduling and the plant says so: 0
    assert priority == (50 if _fifo_permitted() else 0)
    # it had fallen away from the tilt (an undamped swing comes back to it once a period,
    # so not every sample is far from it)
    assert max(abs(s[2] - TILT[2]) for s in before) > 1.0
    # A diagnostic figure, not a timing assertion: printed for the report, sanity only.
    print(f"realtime achieved rate: {rate:.2f} Hz (target 200)")
    assert rate > 0


def test_stop_time_gives_exactly_the_samples_up_to_it(ros_node) -> None:
    rec = Recorder(ros_node)
    EchoController(ros_node, lambda s: 0.0)
    params = {"mode": "lockstep", "initial_state": TILT, "min_subscribers": 2,
              "stop_time": 0.5}
    with nodes(start_node("tsla_plant.plant_node", params)):
        assert rec.spin_until(lambda: len(rec.samples) >= 101, 30.0)
        rec.spin_until(lambda: False, 1.5)  # nothing more comes
    assert [s for s, _, _ in rec.samples] == [k * 5_000_000 for k in range(101)]


def test_watchdog_zeroes_the_output_when_commands_stop(ros_node) -> None:
    """Commands of 0.5 N for the first 50 samples, then silence: after watchdog_timeout
    the applied force is zero, as an amplifier with a watchdog does."""
    rec = Recorder(ros_node)
    sent = {"n": 0}

    def law(_s: np.ndarray) -> float:
        sent["n"] += 1
        return 0.5 if sent["n"] <= 50 else math.nan  # NaN: rejected, i.e. no fresh command

    EchoController(ros_node, law)
    with nodes(start_node("tsla_plant.plant_node", {"watchdog_timeout": 0.1,
                                                    "min_subscribers": 2})):
        assert rec.spin_until(lambda: int(rec.diagnostics.get("tsla/plant", {})
                                          .get("watchdog_trips", 0)) >= 1
                              and len(rec.samples) > 200, 30.0)
    efforts = rec.efforts()
    assert np.any(np.isclose(efforts, 0.5))  # the commands were applied ...
    assert np.all(efforts[-50:] == 0.0)  # ... and the output went to zero


def test_one_yaml_file_configures_the_node(ros_node, tmp_path) -> None:
    """`/**:` applies to every node, `plant:` to this one (ros2 --params-file semantics)."""
    f = tmp_path / "graph.yaml"
    f.write_text("/**:\n  ros__parameters:\n    model:\n      pole_mass: 0.3\n"
                 "plant:\n  ros__parameters:\n    initial_state: [0.0, 0.0, 3.0, 0.0]\n"
                 "    hold_until_command: false\n")
    rec = Recorder(ros_node)
    with nodes(start_node("tsla_plant.plant_node", extra=["--ros-args", "--params-file",
                                                         str(f), "--"])):
        assert rec.spin_until(lambda: len(rec.samples) >= 100, 30.0)
    from tsla_plant import PendulumParams

    span = (rec.samples[-1][0] - rec.samples[0][0]) * 1e-9
    ref = integrate(span + 10.0, PendulumParams(pole_mass=0.3),
                    initial_state=[0.0, 0.0, 3.0, 0.0])
    for (_stamp, state, _), k in zip(rec.samples, _ticks(rec.samples, ref.states),
                                     strict=True):
        np.testing.assert_allclose(state, ref.states[k], atol=1e-12)


def test_describe_parameters_shows_ranges_and_out_of_range_values_are_refused(ros_node) -> None:
    """What ``ros2 param describe /plant model.pole_mass`` calls: the DescribeParameters
    service of a running plant; the range it reports is enforced, live and at start-up."""
    rec = Recorder(ros_node)
    with nodes(start_node("tsla_plant.plant_node", FREE)) as (proc,):
        assert rec.spin_until(lambda: len(rec.samples) > 10, 20.0)
        d = describe_parameters(ros_node, "plant", ["model.pole_mass", "rate_hz", "mode",
                                                    "substeps", "initial_state"])
        mass = d["model.pole_mass"]
        assert mass.type == ParameterType.PARAMETER_DOUBLE and "[kg]" in mass.description
        assert len(mass.floating_point_range) == 1
        assert mass.floating_point_range[0].from_value == 0.0
        assert mass.floating_point_range[0].to_value == PHYSICAL_MAX
        assert not mass.read_only and "in (0, 1e+06]" in mass.additional_constraints
        rate = d["rate_hz"]
        assert rate.read_only and rate.floating_point_range[0].to_value == 1000.0
        assert d["substeps"].integer_range[0].from_value == 1
        assert d["mode"].read_only and "'lockstep'" in d["mode"].additional_constraints
        assert d["initial_state"].type == ParameterType.PARAMETER_DOUBLE_ARRAY

        # below the range: refused by rclpy from the descriptor, with the reason
        (res,) = set_parameters(ros_node, "plant", {"model.pole_mass": -1.0})
        assert not res.successful and "model.pole_mass" in res.reason and "-1" in res.reason
        # on the open edge (0 is not > 0): refused by the spec, naming value and requirement
        (res,) = set_parameters(ros_node, "plant", {"model.pole_mass": 0})
        assert not res.successful and "model.pole_mass=0.0 is invalid" in res.reason
        assert "in (0, 1e+06]" in res.reason
        # an integer for a double is accepted and stored as a double
        (res,) = set_parameters(ros_node, "plant", {"model.pole_mass": 1})
        assert res.successful, res.reason
        assert get_parameters(ros_node, "plant", ["model.pole_mass"]) == {"model.pole_mass": 1.0}
        # a quoted "false" is a string, not a bool
        (res,) = set_parameters(ros_node, "plant", {"hold_start": "false"})
        assert not res.successful
        assert proc.poll() is None


def test_out_of_range_start_up_value_exits_2_with_one_line() -> None:
    proc = subprocess.run([sys.executable, "-m", "tsla_plant.plant_node", "--ros-args", "-p",
                           "model.pole_mass:=-1"], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "model.pole_mass=-1 is invalid" in lines[0] and "in (0, 1e+06]" in lines[0]
    assert "-p model.pole_mass:=" in lines[0]  # and what to do


def test_unknown_parameter_is_refused_with_the_nearest_name() -> None:
    """A -p name the plant does not have is refused, not ignored."""
    proc = subprocess.run([sys.executable, "-m", "tsla_plant.plant_node", "--ros-args", "-p",
                           "model.pole_mas:=0.3"], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "'model.pole_mas' (did you mean 'model.pole_mass'?)" in lines[0], lines


def test_a_bare_plant_holds_the_pendulum_until_the_first_command(ros_node) -> None:
    """The default held start: sample 0 (the tilted initial state) again and again, the
    clock still; the first command starts it (a hand lets go of the pendulum)."""
    rec = Recorder(ros_node)
    with nodes(start_node("tsla_plant.plant_node", {"initial_state": TILT})):
        assert rec.spin_until(lambda: len(rec.samples) >= 4, 20.0)
        rec.spin_until(lambda: False, 1.0)
        held = list(rec.samples)
        stamps = [s for s, _, _ in held]  # sample 0 re-sent, stamped with the time it is sent
        assert all(b - a >= 0.4e9 for a, b in itertools.pairwise(stamps))
        assert all(np.array_equal(x, TILT) for _, x, _ in held)
        assert rec.diagnostics.get("tsla/plant", {}).get("held") in (None, "True")
        EchoController(ros_node, lambda s: float(-K @ [s[0], s[1], s[2] - math.pi, s[3]]))
        assert rec.spin_until(lambda: rec.sim_time() > 2.0, 20.0)
    dev = rec.states()[-50:]
    assert np.all(np.abs(dev[:, 2] - math.pi) < 0.05)  # the controller caught it


def test_a_fall_is_detected_at_1_khz(ros_node) -> None:
    """At 1 kHz, with nothing holding it, the pendulum falls and the plant says so
    (``fallen``, the plant time), whatever rate it achieves."""
    rec = Recorder(ros_node)
    params = {**FREE, "rate_hz": 1000.0, "substeps": 1}
    with nodes(start_node("tsla_plant.plant_node", params)):
        assert rec.spin_until(lambda: rec.diagnostics.get("tsla/plant", {})
                              .get("fallen") == "True", 30.0)
        plant = dict(rec.diagnostics["tsla/plant"])
    ref = integrate(3.0, initial_state=TILT, rate_hz=1000, substeps=1)
    phi = np.abs(np.array([to_deviation(s)[2] for s in ref.states]))
    t_fall = ref.t[int(np.argmax(phi > math.pi / 2))]
    assert float(plant["fallen_at_s"]) == pytest.approx(t_fall, abs=1.5e-3)
    assert plant["rate_hz_target"] == "1000.0"
