"""The disturbance node as a real process, and ``tsla disturb`` against it."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import pytest
from helpers import nodes, spin_until, start_node, stop

from tsla_plant.disturbance import BandLimitedWhiteNoise

pytestmark = pytest.mark.ros

MODULE = "tsla_tools.nodes.disturbance_node"
DT_NS = 5_000_000  # 200 Hz


class Probe:
    """Plays the plant: publishes JointState samples, collects the disturbances."""

    def __init__(self) -> None:
        import rclpy
        from geometry_msgs.msg import WrenchStamped
        from sensor_msgs.msg import JointState

        from tsla_msgs_py.qos import DISTURBANCE_QOS, STATE_QOS

        self.node = rclpy.create_node(f"probe_{time.monotonic_ns()}")
        self.pub = self.node.create_publisher(JointState, "joint_states", STATE_QOS)
        self.got: list[tuple[int, float, float]] = []
        self.handshake = -1
        """The stamp of the last handshake sample (:meth:`connect`)."""
        self.sub = self.node.create_subscription(WrenchStamped, "disturbance",
                                                 self._on, DISTURBANCE_QOS)

    def _on(self, msg: Any) -> None:
        from tsla_msgs_py.convert import wrench_to_disturbance

        force, torque, stamp = wrench_to_disturbance(msg)
        self.got.append((stamp, force, torque))

    def connect(self, first_stamp_ns: int = 0, timeout: float = 15.0) -> None:
        """Wait until a sample reaches the node and its answer reaches this probe.

        Seeing the other side in the graph (or one's own match) does not mean the node's
        writer has matched this reader yet: the first answer may be lost. The handshake
        sends the run's first sample until it is answered; the node takes the same stamp
        again as a repeat, and its value is a pure function of the stamp.
        """
        from tsla_msgs_py.convert import state_to_joint_state

        ok = spin_until(self.node, lambda: self.pub.get_subscription_count() > 0
                        and self.sub.get_publisher_count() > 0, timeout)
        assert ok, "disturbance node did not connect"
        self.got.clear()  # an answer to the last run's sample of the same stamp is no answer
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.pub.publish(state_to_joint_state((0.0, 0.0, 3.14159, 0.0), first_stamp_ns, 0.0))
            if spin_until(self.node, lambda: any(s == first_stamp_ns for s, _, _ in self.got),
                          0.5):
                self.handshake = first_stamp_ns  # late answers to earlier tries may follow
                self.got.clear()
                return
        raise AssertionError(f"no answer to the sample stamped {first_stamp_ns} ns "
                             f"within {timeout:g} s")

    def step(self, stamp_ns: int, timeout: float = 5.0) -> tuple[int, float, float]:
        """Publish one sample and wait for its disturbance (the lockstep protocol).

        Late answers to the handshake's tries (its stamp) may still come in; any other
        extra answer fails the test.
        """
        from tsla_msgs_py.convert import state_to_joint_state

        n = len(self.got)
        self.pub.publish(state_to_joint_state((0.0, 0.0, 3.14159, 0.0), stamp_ns, 0.0))
        assert spin_until(self.node, lambda: any(s == stamp_ns for s, _, _ in self.got[n:]),
                          timeout), f"no disturbance for stamp {stamp_ns}"
        new, self.got[n:] = self.got[n:], []
        mine = [g for g in new if g[0] == stamp_ns]
        late = [g for g in new if g[0] != stamp_ns]
        assert all(g[0] == self.handshake for g in late), f"answers not asked for: {late}"
        assert len(mine) == 1 or stamp_ns == self.handshake, \
            "more than one disturbance for one sample"
        assert len({g[1:] for g in mine}) == 1, f"different answers to one sample: {mine}"
        self.got.append(mine[0])
        return mine[0]

    def run(self, stamps: list[int]) -> list[tuple[int, float, float]]:
        out = [self.step(s) for s in stamps]
        assert [s for s, _, _ in out] == stamps
        return out

    def set_params(self, **values: Any) -> list[Any]:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self.node.create_client(SetParameters, "/disturbance/set_parameters")
        assert client.wait_for_service(timeout_sec=10.0)
        req = SetParameters.Request(parameters=[Parameter(k.replace("__", "."), value=v)
                                                .to_parameter_msg()
                                                for k, v in values.items()])
        future = client.call_async(req)
        assert spin_until(self.node, future.done, 10.0)
        self.node.destroy_client(client)
        return list(future.result().results)

    def close(self) -> None:
        self.node.destroy_node()


@pytest.fixture
def probe(rclpy_context: None) -> Iterator[Probe]:
    p = Probe()
    yield p
    p.close()


def stamps(n: int, start: int = 0) -> list[int]:
    return [(start + k) * DT_NS for k in range(n)]


def test_impulse_on_the_right_samples_and_clean_sigterm(probe: Probe) -> None:
    proc = start_node(MODULE, {"impulse.times": [0.5], "impulse.magnitude": 10.0,
                               "impulse.width": 0.1, "impulse.target": "pole"})
    with nodes(proc):
        probe.connect()
        out = probe.run(stamps(160))
        torques = [tq for _, _, tq in out]
        on = [k for k, tq in enumerate(torques) if tq != 0.0]
        assert on == list(range(100, 120))  # 0.5 s .. 0.6 s at 200 Hz: exactly 20 ticks
        assert all(torques[k] == 10.0 for k in on)
        assert all(f == 0.0 for _, f, _ in out)
        assert proc.poll() is None
        log = stop(proc, signal.SIGTERM)
        assert proc.returncode == 0, log


def _noise_run(probe: Probe, seed: int) -> list[float]:
    proc = start_node(MODULE, {"noise.enabled": True, "noise.power": 0.1, "noise.ts": 0.01,
                               "noise.seed": seed, "noise.target": "cart"})
    with nodes(proc):
        probe.connect(200 * DT_NS)
        forces = [f for _, f, _ in probe.run(stamps(60, start=200))]
    # wait until the finished node has left the graph before the next run
    spin_until(probe.node, lambda: probe.pub.get_subscription_count() == 0, 5.0)
    return forces


@pytest.mark.slow
def test_noise_identical_across_runs_with_same_seed(probe: Probe) -> None:
    first = _noise_run(probe, seed=7)
    second = _noise_run(probe, seed=7)
    assert first == second
    ref = BandLimitedWhiteNoise(0.1, 0.01, seed=7)
    assert first == [ref.value_ns(s) for s in stamps(60, start=200)]
    assert first[0] == first[1] and first[0] != first[2]  # held for Ts = 2 ticks


def test_invalid_parameters_refused_live_node_keeps_running(probe: Probe) -> None:
    proc = start_node(MODULE)
    with nodes(proc):
        probe.connect(DT_NS)
        (res,) = probe.set_params(noise__power=-1.0)  # below the descriptor's range: rclpy
        assert not res.successful and "noise.power" in res.reason and "-1.0" in res.reason
        (res,) = probe.set_params(impulse__target="wall")
        assert not res.successful and "'wall'" in res.reason
        (res,) = probe.set_params(impulse__width=0.0)
        assert not res.successful and "impulse.width=0.0" in res.reason
        (res,) = probe.set_params(noise__seed=5)
        assert res.successful
        assert proc.poll() is None
        probe.step(DT_NS)  # still serving samples


def test_invalid_parameter_at_startup_exits_nonzero() -> None:
    proc = start_node(MODULE, {"noise.power": -1.0})
    try:
        proc.wait(timeout=30)
    finally:
        out = stop(proc)
    assert proc.returncode == 2
    assert "noise.power=-1.0" in out
    assert "Traceback" not in out


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    """Run ``tsla disturb ...`` as a separate process (what a user types)."""
    code = "import sys; from tsla_tools.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, "disturb", *args], text=True,
                          capture_output=True, timeout=60)


@pytest.mark.slow
def test_tsla_disturb_impulse_and_noise(probe: Probe) -> None:
    proc = start_node(MODULE)
    with nodes(proc):
        probe.connect()
        assert all(tq == 0.0 and f == 0.0 for _, f, tq in probe.run(stamps(10)))
        res = _cli("impulse", "--magnitude", "4", "--width", "0.05", "--target", "pole")
        assert res.returncode == 0, res.stderr
        out = probe.run(stamps(20, start=10))
        on = [k for k, (_, _, tq) in enumerate(out) if tq != 0.0]
        assert on == list(range(10))  # from the next sample, 0.05 s = 10 ticks
        assert all(out[k][2] == 4.0 for k in on)

        res = _cli("noise", "--power", "0.1", "--ts", "0.01", "--seed", "3")
        assert res.returncode == 0, res.stderr
        out = probe.run(stamps(10, start=40))
        ref = BandLimitedWhiteNoise(0.1, 0.01, seed=3, start=40 * DT_NS / 1e9)
        assert [f for _, f, _ in out] == [ref.value_ns(s) for s in stamps(10, start=40)]

        res = _cli("noise", "--off")
        assert res.returncode == 0, res.stderr
        assert probe.step(60 * DT_NS)[1] == 0.0

        res = _cli("impulse", "--magnitude", "1", "--width", "-1")
        assert res.returncode == 2 and "--width" in res.stderr and "-1" in res.stderr


def test_tsla_disturb_without_node_fails_clearly() -> None:
    res = _cli("impulse", "--magnitude", "1", "--node", "nobody", "--timeout", "0.5")
    assert res.returncode == 2
    assert "no disturbance node answers on /nobody/set_parameters" in res.stderr


def _get(probe: Probe, *names: str) -> dict[str, Any]:
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    client = probe.node.create_client(GetParameters, "/disturbance/get_parameters")
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(GetParameters.Request(names=list(names)))
    assert spin_until(probe.node, future.done, 10.0)
    probe.node.destroy_client(client)
    return {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values)}


def _atomic(probe: Probe, **values: Any) -> Any:
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.parameter import Parameter

    client = probe.node.create_client(SetParametersAtomically,
                                      "/disturbance/set_parameters_atomically")
    assert client.wait_for_service(timeout_sec=10.0)
    req = SetParametersAtomically.Request(parameters=[
        Parameter(k.replace("__", "."), value=v).to_parameter_msg() for k, v in values.items()])
    future = client.call_async(req)
    assert spin_until(probe.node, future.done, 10.0)
    probe.node.destroy_client(client)
    return future.result().result


@pytest.mark.slow
def test_a_refused_disturb_request_changes_nothing(probe: Probe) -> None:
    names = ("noise.enabled", "noise.power", "noise.ts", "noise.seed")
    proc = start_node(MODULE)
    with nodes(proc):
        probe.connect()
        before = _get(probe, *names)
        assert before["noise.enabled"] is False
        for seed, words in (("-1", "noise.seed=-1 is invalid"),
                            (str(2**70), "a ROS integer parameter is 64-bit")):
            res = _cli("noise", "--power", "0.5", "--ts", "0.01", "--seed", seed)
            assert res.returncode == 2, res.stdout + res.stderr
            assert words in res.stderr and "nothing was sent" in res.stderr, res.stderr
            assert "Traceback" not in res.stderr
            assert _get(probe, *names) == before
        # the node itself takes a request whole or not at all
        result = _atomic(probe, noise__power=0.5, noise__ts=0.01, noise__seed=-1,
                         noise__enabled=True)
        assert not result.successful and "noise.seed" in result.reason
        assert _get(probe, *names) == before
        assert all(f == 0.0 for _, f, _ in probe.run(stamps(5, start=5)))
