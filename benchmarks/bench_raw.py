"""The ``raw`` section of ``make bench``: the limit of the stack, raw rclpy, same run.

:func:`bench_raw` runs the raw programs (:mod:`raw_rclpy`, :mod:`raw_graph`,
:mod:`raw_composed`); :func:`section_raw` makes their table. Every graph figure of
:mod:`bench_graph` is read beside these.
"""

from __future__ import annotations

import math
import traceback
from typing import Any

from records import Figure, Section


def bench_raw(seconds: float = 10.0) -> dict[str, Any]:
    import raw_composed
    import raw_rclpy

    out: dict[str, Any] = {}
    out["pingpong"] = raw_rclpy.run("pingpong", "lockstep", seconds=seconds)
    out["chain3"] = raw_rclpy.run("chain3", "lockstep", seconds=seconds)
    out["rt200"] = raw_rclpy.run("chain3", "realtime", 200.0, seconds)
    out["rt1000"] = raw_rclpy.run("chain3", "realtime", 1000.0, seconds)
    out["chain3_events"] = raw_rclpy.run("chain3", "lockstep", seconds=seconds,
                                         executor="events")
    out["chain3_bytes"] = raw_rclpy.run("chain3", "lockstep", seconds=seconds, wire="bytes")
    # the 1 kHz target run's whole topology (3 controllers, mux, disturbance, driver), raw:
    # with the default executor and with the EventsExecutor the graph's nodes use
    for kind in ("single", "events"):
        out[f"graph1000_{kind}"] = raw_rclpy.run("graph", "realtime", 1000.0, seconds,
                                                 executor=kind)
    # composition: chain3's three nodes in one process (about 30 s for the six runs)
    for kind in raw_composed.COMPOSE_KINDS:
        try:
            out[f"composed_{kind}"] = raw_composed.run_composed(
                kind, "lockstep", seconds=2.0 if kind == "intra" else COMPOSED_SECONDS)
        except Exception:  # a failed variant loses its row, not the section
            traceback.print_exc()
    return out


COMPOSED_SECONDS = 4.0
COMPOSED_ROWS = {
    "single": "one SingleThreadedExecutor, spin()",
    "spin_once": "one SingleThreadedExecutor, spin_once(timeout_sec=0.1) loop",
    "multi": "one MultiThreadedExecutor (2 threads), spin()",
    "events": "one EventsExecutor, spin_once loop",
    "threads": "a SingleThreadedExecutor per node, one thread each",
    "intra": "upper bound: the three roles as function calls in one node, no DDS",
}
COMPOSED_PROFILE = (
    "Profile of `--compose single` (py-spy at 250 Hz over 5 s and cProfile, on the loaded "
    "2-core machine; measured once, not in this run): its one thread is never idle (2.5 % "
    "of the samples in `wait_set.wait`) and 73 % of its time is rclpy's "
    "`Executor._wait_for_ready_callbacks`. Before every callback it walks every entity of "
    "every node (13 %: `can_execute` over, per node, 1 subscription, 7 services and 6 "
    "QoS-event waitables), builds a fresh wait set one handle at a time (34 %: "
    "`ExitStack.enter_context`, `NumberOfEntities.__add__`, `EventHandler.add_to_wait_set`) "
    "and matches what is ready back to nodes, wrapping each in a Task (20 %). Taking and "
    "deserialising the message is 14 %, `publish` 10 %, building the messages 3 %: 3 "
    "rebuilds per step over ~45 entities, where each separate process rebuilds once over "
    "~15. Separate processes pay for the inter-process DDS hop instead (1.4-2.1 ms of CPU "
    "per step over the three processes, against 0.7-1.1 ms composed), so with nodes this "
    "small one composed SingleThreadedExecutor ties or wins in steps/s (0.5-1.6x over "
    "five short runs): it is not 10x slower.",
    "What makes one Python executor collapse is entities: every publisher or subscription "
    "adds 2 QoS-event waitables and the rebuild checks each with `wt in waitables` over "
    "the waitables of all the nodes (quadratic in the process's entities). With 30 extra "
    "publishers per node the composed chain fell to 150-290 steps/s (py-spy: 50 % building "
    "the wait set, 24 % in that check, 12 % real work). The MultiThreadedExecutor is "
    "erratic (120-780 steps/s, up to 8 ms of CPU per step): until a pool thread has "
    "started the callback it was handed, the spinning thread yields that task again and "
    "rebuilds instead of blocking, holding the GIL the pool thread waits for (5 ms switch "
    "interval). An executor per node in its own thread is not consistently better (in "
    "lockstep the chain is serial: the GIL is not the limit as long as no other thread is "
    "busy). rclpy's EventsExecutor (C++ event queue, no wait set per callback) "
    "composed runs 4-10x the separate-process rate at ~0.15 ms CPU per step (its "
    "C++ spin_once 37 %, publish 24 %, building messages 14 %): compose with it, never "
    "with one Python executor over all the nodes.")


def _cpu_note(got: dict[str, Any], chain: dict[str, Any]) -> str:
    """CPU per step of a composed run (its process) and of the separate chain (its three)."""
    def per_step(r: dict[str, Any]) -> float | None:
        return 1e6 * r["cpu_s"] / r["steps"] if r.get("cpu_s") and r.get("steps") else None

    mine, theirs = per_step(got), per_step(chain)
    if mine is None:
        return ""
    return f"{mine:,.0f} µs CPU/step" + (f" vs {theirs:,.0f}" if theirs else "")


def section_raw(raw: dict[str, Any]) -> Section:
    f = [Figure("2-hop ping-pong (JointState -> WrenchStamped), round trips/s",
                raw["pingpong"]["steps_per_s"], "/s"),
         Figure("3-hop chain (JointState -> WrenchStamped -> WrenchStamped), steps/s",
                raw["chain3"]["steps_per_s"], "/s"),
         Figure("3-hop chain at 200 Hz, latency p50", raw["rt200"]["latency_ms_p50"], "ms"),
         Figure("3-hop chain at 200 Hz, latency p99", raw["rt200"]["latency_ms_p99"], "ms"),
         Figure("3-hop chain at 1 kHz, latency p50", raw["rt1000"]["latency_ms_p50"], "ms"),
         Figure("3-hop chain at 1 kHz, latency p99", raw["rt1000"]["latency_ms_p99"], "ms"),
         Figure("3-hop chain with rclpy's EventsExecutor, steps/s (for comparison)",
                raw["chain3_events"]["steps_per_s"], "/s"),
         Figure("3-hop chain taking and giving CDR bytes (raw=True, publish_raw), steps/s "
                "(for comparison)", raw.get("chain3_bytes", {}).get("steps_per_s"), "/s"),
         Figure("3-hop chain at 1 kHz, achieved rate", raw["rt1000"].get("achieved_hz"), "Hz"),
         Figure("3-hop chain at 1 kHz, deadline misses",
                100.0 * raw["rt1000"].get("miss_fraction", math.nan), "%")]
    for kind, how in (("single", "SingleThreadedExecutor"), ("events", "EventsExecutor")):
        g = raw.get(f"graph1000_{kind}")
        if g is not None:
            cores = 100 * g["cpu_s"] / (2 * g["wall_s"])
            f += [Figure(f"1 kHz target topology ({how}), achieved rate", g["achieved_hz"],
                         "Hz", note=f"{g['processes']} processes, {cores:.0f} % of 2 cores"),
                  Figure(f"1 kHz target topology ({how}), deadline misses",
                         100.0 * g["miss_fraction"], "%"),
                  Figure(f"1 kHz target topology ({how}), latency p50", g["latency_ms_p50"], "ms")]
    chain = raw["chain3"]
    for kind in COMPOSED_ROWS:  # raw_composed.COMPOSE_KINDS, in the order of the rows
        got = raw.get(f"composed_{kind}")
        if got is not None:
            f.append(Figure(f"3-hop chain composed in one process: {COMPOSED_ROWS[kind]}, "
                            "steps/s", got["steps_per_s"], "/s", chain["steps_per_s"],
                            "separate processes, SingleThreadedExecutor",
                            note=_cpu_note(got, chain)))
    return Section("The limit of the stack: raw rclpy, same run", tuple(f), notes=(
        "Separate processes as the graph's nodes are, the graph's message types and QoS "
        "(RELIABLE; KEEP_LAST), SingleThreadedExecutor spin (the default a raw rclpy program "
        "gets); the seventh row is the same chain on the C++ EventsExecutor the graph's "
        "nodes use; the eighth the same chain with `raw=True` subscriptions and serialized "
        "publishing, its CDR built with `struct` (`--wire bytes`), as the graph's loop "
        "nodes take and give their messages (tsla_msgs_py.cdr).",
        "1 kHz target topology (`python benchmarks/raw_rclpy.py run graph --mode realtime "
        "--rate 1000 --executor events`): the graph of the 1 kHz run in raw rclpy, "
        "each a process: the driver (the plant: a SCHED_FIFO tick thread on absolute "
        "deadlines, misses counted as the plant's pacer counts them) publishes JointState; "
        "three relays (lqr active, pid and pi on hot standby) and a disturbance relay take "
        "every sample and publish a WrenchStamped; a mux role takes the samples and the "
        "three commands and forwards the active one; the driver takes commands and "
        "disturbances on its executor thread. What a raw rclpy program of that shape gets "
        "on this machine: the graph's own 1 kHz figures are read beside it.",
        "Composed rows (`tsla up --compose` evaluation): the same three roles, messages and "
        f"QoS as three nodes in ONE process, {COMPOSED_SECONDS:.0f} s each, ratio to the "
        "separate-process chain of this run; in brackets the CPU per step of the composed "
        "process vs that of the separate chain's three processes (`python "
        "benchmarks/raw_rclpy.py run chain3 --compose "
        "single|spin_once|multi|events|threads|intra`).",
        *COMPOSED_PROFILE), command="python benchmarks/raw_rclpy.py run chain3 --mode lockstep")


# ---------------------------------------------------------------------------- graph
# ---------------------------------------------------------------------------- profile
