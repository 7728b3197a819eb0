"""Composition: chain3's three roles, messages and QoS as three nodes in ONE process.

The ``tsla up --compose`` evaluation. :func:`composed` runs the driver
(plant), relay(js) (controller) and relay(wrench) (mux) of :mod:`raw_rclpy`'s chain3 in
one process, spun by one ``SingleThreadedExecutor`` (``single``: ``spin()``;
``spin_once``: a ``spin_once(timeout_sec=0.1)`` loop), a ``MultiThreadedExecutor``
(``multi``, 2 threads), the ``EventsExecutor`` (``events``), one
``SingleThreadedExecutor`` per node in its own thread (``threads``), or as plain function
calls in one node (``intra``, no DDS: the upper bound).
``python benchmarks/raw_rclpy.py run chain3 --compose events`` prints one JSON object.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from typing import Any

from raw_messages import sample, stamp_to_k
from raw_rclpy import Timing, _executor, _qos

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
            cmd = mux(controller(sample(k)))
            if stamp_to_k(cmd.header.stamp) == k:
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
    timing = Timing(pub)
    done = threading.Event()
    t_end = {"t": 0.0}
    end = {"t": float("inf")}

    def on_cmd(msg: Any) -> None:
        now = timing.receive(msg)
        if mode == "lockstep":
            if now < end["t"]:
                timing.next()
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
        timing.publish(0)
    else:
        period = 1.0 / rate

        def ticker() -> None:
            k = 0
            while not stop.is_set():
                k += 1
                delay = start + k * period - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                timing.publish(k)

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
        return {"mode": mode, "steps": timing.back, "wall_s": wall,
                "steps_per_s": timing.back / wall, "cpu_s": cpu}
    return {"mode": mode, "wall_s": wall, **timing.realtime(seconds, rate), "cpu_s": cpu}


def run_composed(kind: str, mode: str = "lockstep", rate: float = 200.0,
                 seconds: float = 5.0) -> dict[str, Any]:
    """:func:`composed` in a fresh process (the caller's rclpy and GIL stay out of it)."""
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "raw_rclpy.py")
    out = subprocess.run([sys.executable, script, "run", "chain3",
                          "--compose", kind, "--mode", mode, "--rate", str(rate),
                          "--seconds", str(seconds)],
                         capture_output=True, text=True, timeout=seconds + 90)
    if out.returncode != 0:
        raise RuntimeError(f"composed {kind} failed: {out.stderr[-2000:]}")
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result
