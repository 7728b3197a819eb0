"""Flood resistance: the loop balances while garbage floods each input topic.

A realtime graph (LQR active, PI and PID on standby, mux, disturbance) balances from a
small tilt. A separate flooder process then publishes garbage at ``rate`` Hz for
``seconds`` on one input topic at a time: non-finite and far-future commands on
``controllers/lqr/cmd_force`` and ``cmd_force``, malformed and stale samples on
``joint_states``, non-finite disturbances on ``disturbance``. Two seconds into each
flood the pole is knocked: the plant is reset (``~/reset``) to its start, 2.8 deg off
upright at rest, so that staying up needs the controller (a pendulum at rest on the exact
equilibrium stays up even without commands). The knock goes through the plant's own
service, not the disturbance node: that node reads ``joint_states`` too, and under that
flood it missed the 0.1 s torque pulse a first version sent (the pendulum never moved).
The figures, each for that flood alone: the largest |phi| of the true pendulum after the
knock (the plant's own diagnostics), the seconds with the watchdog active (no fresh
command for ``watchdog_timeout``), watchdog trips, the loop's slowest second, and the
rejections counted. Before each flood the plant is reset and balances for 4 s.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any

FLOODS = ("controllers/lqr/cmd_force", "cmd_force", "joint_states", "disturbance")


def flooder(topic: str, rate: float, seconds: float) -> int:
    """The flooding process: garbage on ``topic`` at ``rate`` Hz for ``seconds``."""
    import rclpy
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    from tsla_msgs_py import qos

    rclpy.init()
    node = rclpy.create_node("flooder")
    if topic == "joint_states":
        pub = node.create_publisher(JointState, topic, qos.STATE_QOS)
        bad = [JointState(), JointState()]
        bad[0].header.stamp = Time(sec=0, nanosec=1)  # stale: plant time 1 ns
        bad[0].name, bad[0].position, bad[0].velocity = ["cart", "pole"], [0.0, 3.1], [0.0, 0.0]
        bad[1].name, bad[1].position, bad[1].velocity = ["foo"], [1.0], [0.0]  # malformed
    else:
        pub = node.create_publisher(WrenchStamped, topic, qos.COMMAND_QOS)
        bad = [WrenchStamped(), WrenchStamped()]
        bad[0].wrench.force.x = math.inf
        bad[1].header.stamp = Time(sec=10**9, nanosec=0)  # the far future
        bad[1].wrench.force.x = 1.0
        if topic == "disturbance":
            bad[1].wrench.torque.z = math.nan
    time.sleep(1.0)  # discovery
    period = 1.0 / rate
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    n = 0
    while time.perf_counter() - t0 < seconds:
        pub.publish(bad[n % 2])
        n += 1
        delay = t0 + n * period - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    wall = time.perf_counter() - t0
    print(json.dumps({"topic": topic, "sent": n, "rate_hz": n / wall,
                      "cpu_share": (time.process_time() - cpu0) / wall}))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def absorber(kind: str, seconds: float) -> int:
    """A raw rclpy process that only subscribes to ``joint_states`` (EventsExecutor, the
    graph's QoS): ``kind`` = ``notake`` (subscribed, never spun: the middleware's work
    alone), ``raw`` (takes the serialized bytes), ``message`` (takes deserialized
    messages, as the graph's nodes do). Prints its CPU time over ``seconds`` of the flood
    and what it took."""
    import resource

    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from tsla_msgs_py import qos

    rclpy.init()
    node = rclpy.create_node(f"absorber_{kind}")
    taken = [0]

    def cb(_msg: Any) -> None:
        taken[0] += 1

    node.create_subscription(JointState, "joint_states", cb, qos.LOOP_QOS, raw=kind == "raw")
    executor = EventsExecutor()
    executor.add_node(node)

    def cpu() -> float:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime

    print("ready", flush=True)
    sys.stdin.readline()  # the flood has started
    c0, t0, n0 = cpu(), time.monotonic(), taken[0]
    while time.monotonic() - t0 < seconds:
        if kind == "notake":
            time.sleep(0.05)
        else:
            executor.spin_once(timeout_sec=0.05)
    print(json.dumps({"kind": kind, "cpu_s": cpu() - c0, "wall_s": time.monotonic() - t0,
                      "taken": taken[0] - n0}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def stack_cost(rate: float = 5000.0, seconds: float = 6.0) -> dict[str, Any]:
    """The limit of the stack under a flood: what one subscriber process pays per flooded
    ``joint_states`` message before any node code runs, for each way of taking it (one
    absorber at a time beside the flooder, nothing else running), and the flooder's own
    CPU. Returns ``{kind: {"cpu_share": share of one core, "us_per_msg": ..., "taken":
    ...}, "flooder_cpu_share": ...}``."""
    out: dict[str, Any] = {"rate_hz": rate}
    me = os.path.abspath(__file__)
    for kind in ("notake", "raw", "message"):
        absorber_proc = subprocess.Popen([sys.executable, me, "absorb", kind, str(seconds)],
                                         stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         text=True, start_new_session=True)
        assert absorber_proc.stdout is not None and absorber_proc.stdin is not None
        absorber_proc.stdout.readline()  # ready
        flood = subprocess.Popen([sys.executable, me, "joint_states", str(rate),
                                  str(seconds + 2.5)], stdout=subprocess.PIPE,
                                 text=True, start_new_session=True)
        time.sleep(2.0)  # the flooder's discovery (1 s) and its first second of flood
        absorber_proc.stdin.write("go\n")
        absorber_proc.stdin.flush()
        res = json.loads(absorber_proc.stdout.readline())
        absorber_proc.wait(timeout=30)
        sent = json.loads((flood.communicate(timeout=60)[0] or "{}").strip() or "{}")
        msgs = sent.get("rate_hz", rate) * res["wall_s"]
        out[kind] = {"cpu_share": res["cpu_s"] / res["wall_s"],
                     "us_per_msg": 1e6 * res["cpu_s"] / msgs if msgs else math.nan,
                     "taken": res["taken"], "offered": round(msgs)}
        out["flooder_cpu_share"] = sent.get("cpu_share", math.nan)
        out["flood_rate_hz"] = sent.get("rate_hz", math.nan)
    return out


def _rejected(log: Any, status: str) -> int:
    """The rejections a node has counted so far (its ``rejected_*`` diagnostics; for the
    mux, its rejected commands only)."""
    values = log.others.get(status, {})
    return sum(int(float(v)) for k, v in values.items()
               if k.startswith("rejected_") and not k.startswith("rejected_samples"))


KNOCK_AT_S = 2.0
"""Seconds into each flood (after the flooder's 1 s of discovery) of the knock."""


def _reset(node: Any, graph: Any, settle: float = 0.0) -> None:
    """The plant back to its initial state (``~/reset``), then ``settle`` s to balance."""
    from std_srvs.srv import Trigger

    from tsla_tools.launch.graph import wait_until

    client = node.create_client(Trigger, "plant/reset")
    try:
        if client.wait_for_service(timeout_sec=10.0):
            future = client.call_async(Trigger.Request())
            wait_until(future.done, 10.0, node, graph)
        wait_until(lambda: False, settle, node, graph)
    finally:
        node.destroy_client(client)


def run(rate: float = 5000.0, seconds: float = 10.0, plant: dict[str, Any] | None = None,
        compose: bool = False) -> dict[str, Any]:
    """Each flood in turn against one realtime graph; returns the figures per topic.
    ``plant``: extra plant parameters; ``compose``: the graph's loop composed."""
    import rclpy
    from bench_graph import DiagLog
    from diagnostic_msgs.msg import DiagnosticArray

    from tsla_msgs_py import qos, topics
    from tsla_tools.launch.graph import Graph, GraphSpec, wait_until

    rclpy.init()
    node = rclpy.create_node("bench_flood")
    log = DiagLog()
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, log.on_diag, qos.DIAGNOSTICS_QOS)
    out: dict[str, Any] = {"rate_hz": rate, "seconds": seconds, "floods": []}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            spec = GraphSpec(mode="realtime", controllers=["lqr", "pi", "pid"], active="lqr",
                             node_params={"plant": {"initial_state": [0.0, 0.0, 3.19, 0.0],
                                                    **(plant or {})}},
                             log_dir=f"{tmp}/logs", compose=compose)
            with Graph(spec) as graph:
                wait_until(lambda: log.last("ticks", 0) > 400, 90, node, graph)
                for topic in FLOODS:
                    _reset(node, graph, settle=4.0)
                    trips0 = log.last("watchdog_trips", 0)
                    mux0, lqr0 = _rejected(log, "tsla/mux"), _rejected(log, "tsla/controller/lqr")
                    plant0 = (log.last("rejected_commands", 0)
                              + log.last("rejected_disturbances", 0))
                    proc = subprocess.Popen([sys.executable, os.path.abspath(__file__),
                                             topic, str(rate), str(seconds)],
                                            stdout=subprocess.PIPE, text=True,
                                            start_new_session=True)
                    wait_until(lambda: False, 1.0 + KNOCK_AT_S, node, graph)  # its discovery
                    log.rows.clear()
                    _reset(node, graph)  # the knock
                    wait_until(lambda p=proc: p.poll() is not None, seconds + 30, node, graph)
                    if proc.poll() is None:
                        os.killpg(proc.pid, signal.SIGKILL)
                    sent = json.loads((proc.stdout.read() if proc.stdout else "{}") or "{}")
                    wait_until(lambda: False, 1.5, node, graph)
                    phis = log.series("max_abs_phi_deg_window")
                    rates = log.series("rate_hz_achieved")
                    out["floods"].append({
                        "topic": topic, "sent": sent.get("sent", 0),
                        "flood_rate_hz": sent.get("rate_hz", math.nan),
                        "max_abs_phi_deg": max(phis) if phis else math.nan,
                        "min_rate_hz": min(rates) if rates else math.nan,
                        "watchdog_trips": log.last("watchdog_trips", 0) - trips0,
                        "watchdog_active_s": sum(r.get("watchdog_active") == "True"
                                                 for r in log.rows),
                        "plant_rejected": log.last("rejected_commands", 0)
                        + log.last("rejected_disturbances", 0) - plant0,
                        "mux_rejected": _rejected(log, "tsla/mux") - mux0,
                        "lqr_rejected": _rejected(log, "tsla/controller/lqr") - lqr0,
                        "fallen": log.last("fallen", 0) == 1.0 or any(
                            r.get("fallen") == "True" for r in log.rows)})
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return out


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "absorb":
        raise SystemExit(absorber(sys.argv[2], float(sys.argv[3])))
    if len(sys.argv) == 4:
        raise SystemExit(flooder(sys.argv[1], float(sys.argv[2]), float(sys.argv[3])))
    if sys.argv[1:] == ["stack"]:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        print(json.dumps(stack_cost(), indent=1))
        raise SystemExit(0)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    print(json.dumps(run(), indent=1))
