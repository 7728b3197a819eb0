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
relay(js) -> relay(wrench) -> driver (3 hops: plant -> controller -> mux -> plant);
``graph`` = the graph's whole realtime topology at 1 kHz (the 1 kHz target run, its roles in
:mod:`raw_graph`): three
controller relays (one active, two in hot standby: every relay takes every sample and
publishes its command), a ``mux`` role that takes the samples and the three commands and
forwards the active one, and a disturbance relay, each a process; the driver takes the
commands and the disturbances. Its realtime driver counts deadline misses as the plant's
``RealtimePacer`` does (a wake-up more than a period late is one miss, and the slots it
missed are skipped), so its achieved rate and misses are the stack's limit for that run.
``python benchmarks/raw_rclpy.py run chain3 --mode lockstep --seconds 10`` prints one
JSON object.

Composition (``run chain3 --compose KIND``): the same three roles in ONE process, in
:mod:`raw_composed`.

Wire (``--wire bytes``): every role subscribes with ``raw=True`` and publishes ``bytes``
(rclpy's ``publish_raw``), building and reading the CDR with :mod:`struct` itself: the
stack's limit for programs that skip rclpy's message conversion, as the graph's loop nodes
do (:mod:`tsla_msgs_py.cdr`). Code of its own here, not the project's.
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

from raw_messages import bytes_to_k, sample, sample_bytes, stamp_to_k, wrench_bytes

TOPIC_STATE = "raw/joint_states"
TOPIC_MID = "raw/controller_cmd"
TOPIC_CMD = "raw/cmd_force"
TOPIC_DIST = "raw/disturbance"
WIRES = ("objects", "bytes")
"""How the chain's roles take and give messages: rclpy's message objects, or CDR bytes."""
FIFO_PRIORITY = 50
"""The realtime driver's tick thread priority: the plant's default ``realtime_priority``."""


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


class Timing:
    """A driver's bookkeeping: when each sample went out and when its command came back.

    ``publish(k)`` sends sample k; ``receive(msg)`` takes a command and returns the time it
    came [perf_counter s]; ``realtime(seconds, rate)`` summarises the latencies.
    """

    def __init__(self, pub: Any, wire: str = "objects") -> None:
        self.pub = pub
        self.wire = wire
        self.k = 0
        """The last sample number sent in lockstep (:meth:`next`)."""
        self.back = 0
        """Commands received for a sample that was sent."""
        self.latencies: list[float] = []
        self._sent: dict[int, float] = {}
        self._lock = threading.Lock()

    def publish(self, k: int) -> None:
        with self._lock:
            self._sent[k] = time.perf_counter()
        self.pub.publish(sample_bytes(k) if self.wire == "bytes" else sample(k))

    def next(self) -> None:
        """Lockstep: send the next sample."""
        self.k += 1
        self.publish(self.k)

    def receive(self, msg: Any) -> float:
        now = time.perf_counter()
        with self._lock:
            k = bytes_to_k(msg) if type(msg) is bytes else stamp_to_k(msg.header.stamp)
            t = self._sent.pop(k, None)
        if t is not None:
            self.latencies.append(now - t)
            self.back += 1
        return now

    def realtime(self, seconds: float, rate: float) -> dict[str, Any]:
        """Samples, lost commands, latency p50 and p99 [ms]; the first 10 % (warm-up)
        are left out."""
        lat = sorted(self.latencies[int(0.1 * len(self.latencies)):])
        return {"rate_hz": rate, "samples": len(lat),
                "lost": max(0, int(seconds * rate) - self.back),
                "latency_ms_p50": 1e3 * statistics.median(lat) if lat else None,
                "latency_ms_p99": 1e3 * lat[int(0.99 * (len(lat) - 1))] if lat else None}


def spin_until_shutdown(node: Any, executor: str, cpu_first: list[float]) -> int:
    """A role's body: spin ``node`` until SIGINT, then print the CPU it spent from its
    first message (``cpu_first``, set by its callback) as one JSON line."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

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


def relay(topic_in: str, in_type: str, topic_out: str, executor: str = "single",
          wire: str = "objects") -> int:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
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

    def on_bytes(data: bytes) -> None:
        if not cpu_first:
            cpu_first.append(time.process_time())
        pub.publish(wrench_bytes(data[4:12], 1.0))

    raw = wire == "bytes"
    callback = on_bytes if raw else on_msg
    if in_type == "js":
        node.create_subscription(JointState, topic_in, callback, state_qos, raw=raw)
    else:
        node.create_subscription(WrenchStamped, topic_in, callback, cmd_qos, raw=raw)
    return spin_until_shutdown(node, executor, cpu_first)


def driver(mode: str, rate: float, seconds: float, subscribers: int,
           executor_kind: str = "single", disturbance: bool = False,
           wire: str = "objects") -> dict[str, Any]:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    state_qos, cmd_qos = _qos()
    rclpy.init()
    node = rclpy.create_node("raw_driver")
    pub = node.create_publisher(JointState, TOPIC_STATE, state_qos)
    timing = Timing(pub, wire)

    def on_cmd(msg: WrenchStamped) -> None:
        timing.receive(msg)
        if mode == "lockstep":
            timing.next()

    node.create_subscription(WrenchStamped, TOPIC_CMD, on_cmd, cmd_qos, raw=wire == "bytes")
    if disturbance:  # taken and applied, as the plant does (here: dropped)
        node.create_subscription(WrenchStamped, TOPIC_DIST, lambda _m: None, cmd_qos)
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
        timing.publish(0)
        end = start + seconds
        while time.perf_counter() < end:
            executor.spin_once(timeout_sec=0.1)
        wall = time.perf_counter() - start
        steps = timing.back
        result = {"mode": mode, "steps": steps, "wall_s": wall, "steps_per_s": steps / wall}
    else:
        period = 1.0 / rate
        ticks = {"published": 0, "misses": 0}

        def ticker() -> None:
            # the plant's tick thread: SCHED_FIFO at its default priority where permitted
            # (tsla_plant's realtime_priority), then its RealtimePacer: absolute deadlines;
            # a wake-up more than a period late is one miss, and the slots it missed are
            # skipped
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO | getattr(os, "SCHED_RESET_ON_FORK", 0),
                                      os.sched_param(FIFO_PRIORITY))
            except (AttributeError, OSError):
                pass
            t0 = time.perf_counter()
            k = 0
            while not stop.is_set():
                k += 1
                target = t0 + k * period
                delay = target - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                late = time.perf_counter() - target
                if late > period:
                    ticks["misses"] += 1
                    k += int(late / period)
                timing.publish(k)
                ticks["published"] += 1

        thread = threading.Thread(target=ticker, daemon=True)
        start = time.perf_counter()
        thread.start()
        while time.perf_counter() < start + seconds:
            executor.spin_once(timeout_sec=0.1)
        stop.set()
        thread.join()
        wall = time.perf_counter() - start
        result = {"mode": mode, "wall_s": wall, **timing.realtime(seconds, rate),
                  "achieved_hz": ticks["published"] / wall,
                  "miss_fraction": ticks["misses"] / max(1, ticks["published"])}
    result["cpu_s"] = time.process_time() - cpu0
    node.destroy_node()
    rclpy.try_shutdown()
    return result


def run(chain: str, mode: str, rate: float = 200.0, seconds: float = 10.0,
        executor: str = "single", wire: str = "objects") -> dict[str, Any]:
    """Start the chain's relays as processes, run the driver as a process, return its JSON."""
    me = os.path.abspath(__file__)
    if chain == "pingpong":
        relays = [["relay", TOPIC_STATE, "js", TOPIC_CMD]]
    elif chain == "chain3":
        relays = [["relay", TOPIC_STATE, "js", TOPIC_MID], ["relay", TOPIC_MID, "wrench",
                                                            TOPIC_CMD]]
    elif chain == "graph":
        import raw_graph

        relays = raw_graph.roles()
    else:
        raise ValueError(f"chain={chain!r}: use pingpong, chain3 or graph")
    subscribers = sum(1 for r in relays if r[0] == "mux" or r[2] == "js")
    if wire != "objects" and chain != "chain3":
        raise ValueError(f"wire={wire!r}: chain3 only")
    wire_args = ["--wire", wire] if chain == "chain3" else []
    procs = [subprocess.Popen([sys.executable, me, *r, "--executor", executor, *wire_args],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                              start_new_session=True)
             for r in relays]
    result: dict[str, Any] = {}
    try:
        out = subprocess.run([sys.executable, me, "driver", "--mode", mode, "--rate", str(rate),
                              "--seconds", str(seconds), "--subscribers",
                              str(subscribers), "--executor", executor, *wire_args,
                              *(["--disturbance"] if chain == "graph" else [])],
                             capture_output=True, text=True, timeout=seconds + 90)
        if out.returncode != 0:
            raise RuntimeError(f"raw driver failed: {out.stderr[-2000:]}")
        result.update(json.loads(out.stdout.strip().splitlines()[-1]))
        result["chain"] = chain
        result["hops"] = 3 if chain == "graph" else len(relays) + 1
        result["processes"] = len(relays) + 1
        result["executor"] = executor
        result["wire"] = wire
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


def main() -> int:
    import raw_composed

    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="role", required=True)
    r = sub.add_parser("relay")
    r.add_argument("topic_in")
    r.add_argument("in_type", choices=["js", "wrench"])
    r.add_argument("topic_out")
    r.add_argument("--executor", choices=["single", "events"], default="single")
    r.add_argument("--wire", choices=WIRES, default="objects")
    m = sub.add_parser("mux")
    m.add_argument("topic_out")
    m.add_argument("active")
    m.add_argument("standby", nargs="*")
    m.add_argument("--executor", choices=["single", "events"], default="single")
    d = sub.add_parser("driver")
    d.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep")
    d.add_argument("--rate", type=float, default=200.0)
    d.add_argument("--seconds", type=float, default=10.0)
    d.add_argument("--subscribers", type=int, default=1)
    d.add_argument("--executor", choices=["single", "events"], default="single")
    d.add_argument("--disturbance", action="store_true",
                   help="also take the disturbance relay's messages (the graph chain)")
    d.add_argument("--wire", choices=WIRES, default="objects")
    c = sub.add_parser("run")
    c.add_argument("chain", choices=["pingpong", "chain3", "graph"])
    c.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep")
    c.add_argument("--rate", type=float, default=200.0)
    c.add_argument("--seconds", type=float, default=10.0)
    c.add_argument("--executor", choices=["single", "events"], default="single")
    c.add_argument("--compose", choices=raw_composed.COMPOSE_KINDS,
                   help="chain3 only: the three roles in one process, spun this way")
    c.add_argument("--wire", choices=WIRES, default="objects",
                   help="chain3 only: bytes = raw=True subscriptions and publish_raw")
    args = parser.parse_args()
    if args.role == "relay":
        return relay(args.topic_in, args.in_type, args.topic_out, args.executor, args.wire)
    if args.role == "mux":
        import raw_graph

        return raw_graph.mux(args.topic_out, args.active, args.standby, args.executor)
    if args.role == "driver":
        print(json.dumps(driver(args.mode, args.rate, args.seconds, args.subscribers,
                                args.executor, args.disturbance, args.wire)))
        return 0
    if args.compose:
        if args.chain != "chain3":
            parser.error("--compose: chain3 only")
        print(json.dumps(raw_composed.composed(args.compose, args.mode, args.rate, args.seconds)))
        return 0
    print(json.dumps(run(args.chain, args.mode, args.rate, args.seconds, args.executor,
                         args.wire)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
