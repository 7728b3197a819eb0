"""The limit of the stack: raw rclpy programs with the graph's messages and QoS.

Every TS-LA speed figure is reported beside these, measured in the same run. Each role is
a separate process, as the graph's nodes are, spinning a ``SingleThreadedExecutor``:

- ``relay IN OUT``: takes a ``sensor_msgs/JointState`` (``--in-type js``) or a
  ``geometry_msgs/WrenchStamped`` on IN and publishes a ``WrenchStamped`` on OUT with the
  same stamp (what a controller, or the mux, does, minus the control law);
- ``driver``: plays the plant. ``--mode lockstep`` publishes sample k+1 as soon as the
  command stamped k comes back (steps per second); ``--mode realtime --rate R`` publishes
  on the wall clock with absolute deadlines and measures the latency from publishing a
  sample to receiving its command (p50, p99).

Chains: ``pingpong`` = driver -> relay -> driver (2 hops); ``chain3`` = driver ->
relay(js) -> relay(wrench) -> driver (3 hops: plant -> controller -> mux -> plant).
``python benchmarks/raw_rclpy.py run chain3 --mode lockstep --seconds 10`` prints one
JSON object.

Composition (``run chain3 --compose KIND``, :func:`composed`): the same three roles, messages
and QoS as three nodes in ONE process, spun by one ``SingleThreadedExecutor`` (``single``:
``spin()``; ``spin_once``: a ``spin_once(timeout_sec=0.1)`` loop), a
``MultiThreadedExecutor`` (``multi``, 2 threads), the ``EventsExecutor`` (``events``), one
``SingleThreadedExecutor`` per node in its own thread (``threads``), or as plain function
calls in one node (``intra``, no DDS: the upper bound).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from typing import Any

TOPIC_STATE = "raw/joint_states"
TOPIC_MID = "raw/controller_cmd"
TOPIC_CMD = "raw/cmd_force"


def _qos() -> tuple[Any, Any]:
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "ros2_ws", "src",
                                    "tsla_msgs_py"))
    from tsla_msgs_py import qos

    return qos.STATE_QOS, qos.COMMAND_QOS


def _executor(kind: str) -> Any:
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def relay(topic_in: str, in_type: str, topic_out: str, executor: str = "single") -> int:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import JointState

    state_qos, cmd_qos = _qos()
    rclpy.init()
    node = rclpy.create_node(f"raw_relay_{os.getpid()}")
    pub = node.create_publisher(WrenchStamped, topic_out, cmd_qos)
    cpu_first: list[float] = []  # process CPU when the first message came (one clock read)

    def on_msg(msg: Any) -> None:
        if not cpu_first:
            cpu_first.append(time.process_time())
        out = WrenchStamped()
        out.header.stamp = msg.header.stamp
        out.wrench.force.x = 1.0
        pub.publish(out)

    if in_type == "js":
        node.create_subscription(JointState, topic_in, on_msg, state_qos)
    else:
        node.create_subscription(WrenchStamped, topic_in, on_msg, cmd_qos)
    ex = _executor(executor)
    ex.add_node(node)
    try:
        # spin_once in a loop: the EventsExecutor's spin() delivers nothing in these wheels
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # the CPU it spent from its first message to the end (the driver is done by then)
        cpu = time.process_time() - cpu_first[0] if cpu_first else 0.0
        node.destroy_node()
        rclpy.try_shutdown()
        print(json.dumps({"cpu_s": cpu}), flush=True)
    return 0


def driver(mode: str, rate: float, seconds: float, subscribers: int,
           executor_kind: str = "single") -> dict[str, Any]:
    import rclpy
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    state_qos, cmd_qos = _qos()
    rclpy.init()
    node = rclpy.create_node("raw_driver")
    pub = node.create_publisher(JointState, TOPIC_STATE, state_qos)
    sent: dict[int, float] = {}
    latencies: list[float] = []
    counter = {"k": 0, "back": 0}
    lock = threading.Lock()

    def sample(k: int) -> JointState:
        msg = JointState()
        msg.header.stamp = Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000)
        msg.name = ["cart", "pole"]
        msg.position = [0.0, 3.14159]
        msg.velocity = [0.0, 0.0]
        msg.effort = [0.0, 0.0]
        return msg

    def publish(k: int) -> None:
        with lock:
            sent[k] = time.perf_counter()
        pub.publish(sample(k))

    def on_cmd(msg: WrenchStamped) -> None:
        k = msg.header.stamp.sec * 1000 + msg.header.stamp.nanosec // 1_000_000
        now = time.perf_counter()
        with lock:
            t = sent.pop(k, None)
        if t is not None:
            latencies.append(now - t)
            counter["back"] += 1
        if mode == "lockstep":
            counter["k"] += 1
            publish(counter["k"])

    node.create_subscription(WrenchStamped, TOPIC_CMD, on_cmd, cmd_qos)
    executor = _executor(executor_kind)
    executor.add_node(node)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < subscribers and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    time.sleep(0.5)
    stop = threading.Event()
    cpu0 = time.process_time()
    if mode == "lockstep":
        start = time.perf_counter()
        publish(0)
        end = start + seconds
        while time.perf_counter() < end:
            executor.spin_once(timeout_sec=0.1)
        wall = time.perf_counter() - start
        steps = counter["back"]
        result = {"mode": mode, "steps": steps, "wall_s": wall, "steps_per_s": steps / wall}
    else:
        period = 1.0 / rate

        def ticker() -> None:
            t0 = time.perf_counter()
            k = 0
            while not stop.is_set():
                k += 1
                target = t0 + k * period
                delay = target - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                publish(k)

        thread = threading.Thread(target=ticker, daemon=True)
        start = time.perf_counter()
        thread.start()
        while time.perf_counter() < start + seconds:
            executor.spin_once(timeout_sec=0.1)
        stop.set()
        thread.join()
        wall = time.perf_counter() - start
        lat = sorted(latencies[int(0.1 * len(latencies)):])  # drop the first 10 %: warm-up
        result = {"mode": mode, "rate_hz": rate, "samples": len(lat), "wall_s": wall,
                  "lost": max(0, int(seconds * rate) - counter["back"]),
                  "latency_ms_p50": 1e3 * statistics.median(lat) if lat else None,
                  "latency_ms_p99": 1e3 * lat[int(0.99 * (len(lat) - 1))] if lat else None}
    result["cpu_s"] = time.process_time() - cpu0
    node.destroy_node()
    rclpy.try_shutdown()
    return result


def run(chain: str, mode: str, rate: float = 200.0, seconds: float = 10.0,
        executor: str = "single") -> dict[str, Any]:
    """Start the chain's relays as processes, run the driver as a process, return its JSON."""
    me = os.path.abspath(__file__)
    if chain == "pingpong":
        relays = [["relay", TOPIC_STATE, "js", TOPIC_CMD]]
    elif chain == "chain3":
        relays = [["relay", TOPIC_STATE, "js", TOPIC_MID], ["relay", TOPIC_MID, "wrench",
                                                            TOPIC_CMD]]
    else:
        raise ValueError(f"chain={chain!r}: use pingpong or chain3")
    procs = [subprocess.Popen([sys.executable, me, *r, "--executor", executor],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                              start_new_session=True)
             for r in relays]
    result: dict[str, Any] = {}
    try:
        out = subprocess.run([sys.executable, me, "driver", "--mode", mode, "--rate", str(rate),
                              "--seconds", str(seconds), "--subscribers", "1",
                              "--executor", executor],
                             capture_output=True, text=True, timeout=seconds + 90)
        if out.returncode != 0:
            raise RuntimeError(f"raw driver failed: {out.stderr[-2000:]}")
        result.update(json.loads(out.stdout.strip().splitlines()[-1]))
        result["chain"] = chain
        result["hops"] = len(relays) + 1
        result["executor"] = executor
    finally:
        relay_cpu: list[float] = []
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGINT)
                text, _ = p.communicate(timeout=5)
                relay_cpu.append(json.loads(text.strip().splitlines()[-1])["cpu_s"])
            except (ProcessLookupError, subprocess.TimeoutExpired, ValueError, IndexError,
                    KeyError):
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.communicate()
    if "cpu_s" in result and len(relay_cpu) == len(procs):
        # the CPU of all the chain's processes (driver over its window, relays from their
        # first message): comparable with a composed run's process CPU
        result["cpu_s_driver"] = result["cpu_s"]
        result["cpu_s"] += sum(relay_cpu)
    return result


# ------------------------------------------------------------------ composition
COMPOSE_KINDS = ("single", "spin_once", "multi", "events", "threads", "intra")
"""How :func:`composed` runs chain3's three roles in one process:

- ``single``: one ``SingleThreadedExecutor`` spinning the three nodes with ``spin()``;
- ``spin_once``: the same executor in a ``spin_once(timeout_sec=0.1)`` loop (what the
  separate-process driver does);
- ``multi``: one ``MultiThreadedExecutor(num_threads=2)`` with ``spin()``;
- ``events``: rclpy's C++ ``EventsExecutor`` in a ``spin_once`` loop (its ``spin()``
  delivers nothing in these wheels);
- ``threads``: one ``SingleThreadedExecutor`` per node, each spinning in its own thread
  (separates the executor's cost from the GIL's);
- ``intra``: the upper bound: the three roles as plain function calls inside one node, no
  DDS between them (rclpy has no intra-process transport).
"""
COMPOSED_TOPICS = ("raw_composed/joint_states", "raw_composed/controller_cmd",
                   "raw_composed/cmd_force")


def _stamp_to_k(stamp: Any) -> int:
    return int(stamp.sec * 1000 + stamp.nanosec // 1_000_000)


def _sample(k: int) -> Any:
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.stamp = Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000)
    msg.name = ["cart", "pole"]
    msg.position = [0.0, 3.14159]
    msg.velocity = [0.0, 0.0]
    msg.effort = [0.0, 0.0]
    return msg


def _relay_msg(msg: Any) -> Any:
    from geometry_msgs.msg import WrenchStamped

    out = WrenchStamped()
    out.header.stamp = msg.header.stamp
    out.wrench.force.x = 1.0
    return out


def _composed_intra(seconds: float) -> dict[str, Any]:
    """Plant -> controller -> mux -> plant as function calls in one node: no DDS at all."""
    import rclpy

    rclpy.init()
    node = rclpy.create_node("raw_composed_intra")
    try:
        controller = mux = _relay_msg
        steps = 0
        k = 0
        cpu0 = time.process_time()
        start = time.perf_counter()
        end = start + seconds
        while time.perf_counter() < end:
            cmd = mux(controller(_sample(k)))
            if _stamp_to_k(cmd.header.stamp) == k:
                steps += 1
            k += 1
        wall = time.perf_counter() - start
        cpu = time.process_time() - cpu0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return {"mode": "lockstep", "steps": steps, "wall_s": wall, "steps_per_s": steps / wall,
            "cpu_s": cpu}


def composed(kind: str, mode: str = "lockstep", rate: float = 200.0,
             seconds: float = 5.0) -> dict[str, Any]:
    """chain3 with its three roles (driver, relay js, relay wrench) as three nodes in ONE
    process, spun as ``kind`` says (:data:`COMPOSE_KINDS`); returns the driver's JSON."""
    if kind not in COMPOSE_KINDS:
        raise ValueError(f"kind={kind!r}: use one of {COMPOSE_KINDS}")
    if kind == "intra":
        if mode != "lockstep":
            raise ValueError("intra: lockstep only (there is no transport to time)")
        result = _composed_intra(seconds)
    else:
        result = _composed_dds(kind, mode, rate, seconds)
    result.update(chain="chain3", hops=3, compose=kind, processes=1)
    return result


def _composed_dds(kind: str, mode: str, rate: float, seconds: float) -> dict[str, Any]:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import (
        ExternalShutdownException,
        MultiThreadedExecutor,
        SingleThreadedExecutor,
    )
    from sensor_msgs.msg import JointState

    t_state, t_mid, t_cmd = COMPOSED_TOPICS
    state_qos, cmd_qos = _qos()
    rclpy.init()
    drv = rclpy.create_node("raw_composed_driver")
    ctl = rclpy.create_node("raw_composed_controller")
    mux = rclpy.create_node("raw_composed_mux")
    nodes = (drv, ctl, mux)

    def make_relay(node: Any, msg_type: Any, topic_in: str, qos_in: Any, topic_out: str) -> Any:
        pub = node.create_publisher(WrenchStamped, topic_out, cmd_qos)

        def on_msg(msg: Any) -> None:
            pub.publish(_relay_msg(msg))

        node.create_subscription(msg_type, topic_in, on_msg, qos_in)
        return pub

    pubs = [drv.create_publisher(JointState, t_state, state_qos),
            make_relay(ctl, JointState, t_state, state_qos, t_mid),
            make_relay(mux, WrenchStamped, t_mid, cmd_qos, t_cmd)]
    pub = pubs[0]
    sent: dict[int, float] = {}
    latencies: list[float] = []
    counter = {"k": 0, "back": 0}
    lock = threading.Lock()
    done = threading.Event()
    t_end = {"t": 0.0}
    end = {"t": float("inf")}

    def publish(k: int) -> None:
        with lock:
            sent[k] = time.perf_counter()
        pub.publish(_sample(k))

    def on_cmd(msg: Any) -> None:
        k = _stamp_to_k(msg.header.stamp)
        now = time.perf_counter()
        with lock:
            t = sent.pop(k, None)
        if t is not None:
            latencies.append(now - t)
            counter["back"] += 1
        if mode == "lockstep":
            if now < end["t"]:
                counter["k"] += 1
                publish(counter["k"])
            elif not done.is_set():
                t_end["t"] = now
                done.set()

    drv.create_subscription(WrenchStamped, t_cmd, on_cmd, cmd_qos)

    # the executors
    executors: list[Any]
    if kind == "threads":
        executors = [SingleThreadedExecutor() for _ in nodes]
        for ex, node in zip(executors, nodes):
            ex.add_node(node)
    else:
        if kind in ("single", "spin_once"):
            ex = SingleThreadedExecutor()
        elif kind == "multi":
            ex = MultiThreadedExecutor(num_threads=2)
        else:
            ex = _executor("events")
        for node in nodes:
            ex.add_node(node)
        executors = [ex]
    # discovery is in-process: wait until every writer has matched its reader
    deadline = time.monotonic() + 30
    while (any(p.get_subscription_count() < 1 for p in pubs)
           and time.monotonic() < deadline):
        time.sleep(0.02)
    time.sleep(0.5)

    def spin_forever(ex: Any) -> None:
        try:
            ex.spin()
        except ExternalShutdownException:
            pass

    def spin_loop(ex: Any) -> None:
        while not done.is_set():
            ex.spin_once(timeout_sec=0.1)

    spinners = [threading.Thread(target=spin_forever, args=(e,), daemon=True)
                for e in executors] if kind in ("single", "multi", "threads") else []
    stop = threading.Event()
    ticker_thread = None
    cpu0 = time.process_time()
    start = time.perf_counter()
    end["t"] = start + seconds
    for s in spinners:
        s.start()
    if mode == "lockstep":
        publish(0)
    else:
        period = 1.0 / rate

        def ticker() -> None:
            k = 0
            while not stop.is_set():
                k += 1
                delay = start + k * period - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                publish(k)

        def finish() -> None:
            time.sleep(seconds)
            stop.set()
            t_end["t"] = time.perf_counter()
            done.set()

        ticker_thread = threading.Thread(target=ticker, daemon=True)
        ticker_thread.start()
        threading.Thread(target=finish, daemon=True).start()
    if spinners:
        done.wait(seconds + 30)
    else:
        spin_loop(executors[0])
    if ticker_thread is not None:
        ticker_thread.join()
    wall = (t_end["t"] or time.perf_counter()) - start
    cpu = time.process_time() - cpu0  # every thread of the process, DDS's included
    rclpy.try_shutdown()  # wakes spin() and makes it return
    for s in spinners:
        s.join(timeout=5)
    for e in executors:
        e.shutdown(timeout_sec=1)
    for node in nodes:
        node.destroy_node()
    if mode == "lockstep":
        return {"mode": mode, "steps": counter["back"], "wall_s": wall,
                "steps_per_s": counter["back"] / wall, "cpu_s": cpu}
    lat = sorted(latencies[int(0.1 * len(latencies)):])  # drop the first 10 %: warm-up
    return {"mode": mode, "rate_hz": rate, "samples": len(lat), "wall_s": wall,
            "lost": max(0, int(seconds * rate) - counter["back"]),
            "latency_ms_p50": 1e3 * statistics.median(lat) if lat else None,
            "latency_ms_p99": 1e3 * lat[int(0.99 * (len(lat) - 1))] if lat else None,
            "cpu_s": cpu}


def run_composed(kind: str, mode: str = "lockstep", rate: float = 200.0,
                 seconds: float = 5.0) -> dict[str, Any]:
    """:func:`composed` in a fresh process (the caller's rclpy and GIL stay out of it)."""
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "run", "chain3",
                          "--compose", kind, "--mode", mode, "--rate", str(rate),
                          "--seconds", str(seconds)],
                         capture_output=True, text=True, timeout=seconds + 90)
    if out.returncode != 0:
        raise RuntimeError(f"composed {kind} failed: {out.stderr[-2000:]}")
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="role", required=True)
    r = sub.add_parser("relay")
    r.add_argument("topic_in")
    r.add_argument("in_type", choices=["js", "wrench"])
    r.add_argument("topic_out")
    r.add_argument("--executor", choices=["single", "events"], default="single")
    d = sub.add_parser("driver")
    d.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep")
    d.add_argument("--rate", type=float, default=200.0)
    d.add_argument("--seconds", type=float, default=10.0)
    d.add_argument("--subscribers", type=int, default=1)
    d.add_argument("--executor", choices=["single", "events"], default="single")
    c = sub.add_parser("run")
    c.add_argument("chain", choices=["pingpong", "chain3"])
    c.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep")
    c.add_argument("--rate", type=float, default=200.0)
    c.add_argument("--seconds", type=float, default=10.0)
    c.add_argument("--executor", choices=["single", "events"], default="single")
    c.add_argument("--compose", choices=COMPOSE_KINDS,
                   help="chain3 only: the three roles in one process, spun this way")
    args = parser.parse_args()
    if args.role == "relay":
        return relay(args.topic_in, args.in_type, args.topic_out, args.executor)
    if args.role == "driver":
        print(json.dumps(driver(args.mode, args.rate, args.seconds, args.subscribers,
                                args.executor)))
        return 0
    if args.compose:
        if args.chain != "chain3":
            parser.error("--compose: chain3 only")
        print(json.dumps(composed(args.compose, args.mode, args.rate, args.seconds)))
        return 0
    print(json.dumps(run(args.chain, args.mode, args.rate, args.seconds, args.executor)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
