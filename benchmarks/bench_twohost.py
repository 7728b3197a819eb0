"""Two hosts: the plant on one, LQR and the mux on the other, beside a raw chain across them.

Both hosts are network namespaces of this machine joined by a veth pair (``tests/netns.py``:
a private /30 inside them only; UDPv4 only, discovery on the subnet), so every sample and
command crosses the pair as it would cross a LAN, less the wire's own time. The graph:
plant (and a probe recording ``joint_states`` and the plant's diagnostics) on host a, LQR
and the mux on host b: a sample goes a -> b, LQR's command goes to the mux on b, the mux's
goes b -> a. The raw limit: ``raw_rclpy``'s 3-hop chain laid out the same way (driver on
a, both relays on b). Needs root and ``ip``; ``python benchmarks/bench_twohost.py`` prints
the JSON.
"""

from __future__ import annotations

import json
import math
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(HERE))

import netns  # noqa: E402
from raw_rclpy import TOPIC_CMD, TOPIC_MID, TOPIC_STATE  # noqa: E402

TILT = [0.0, 0.0, math.pi + 0.05, 0.0]
LAYOUTS: tuple[tuple[str, float, float], ...] = (("lockstep", 200.0, 30.0),
                                                 ("realtime", 200.0, 20.0),
                                                 ("realtime", 1000.0, 20.0))
"""(mode, rate [Hz], plant time or seconds of the run [s])."""


def _raw(hosts: netns.TwoHosts, tmp: Path, mode: str, rate: float,
         seconds: float) -> dict[str, Any]:
    """``raw_rclpy``'s chain3 across the pair: driver on a, both relays on b."""
    me = str(HERE / "raw_rclpy.py")
    hosts.popen(1, [sys.executable, me, "relay", TOPIC_STATE, "js", TOPIC_MID],
                tmp / "relay1.log")
    hosts.popen(1, [sys.executable, me, "relay", TOPIC_MID, "wrench", TOPIC_CMD],
                tmp / "relay2.log")
    log = tmp / f"driver-{mode}-{rate:g}.log"
    driver = hosts.popen(0, [sys.executable, me, "driver", "--mode", mode, "--rate", str(rate),
                             "--seconds", str(seconds), "--subscribers", "1"], log)
    try:
        driver.wait(timeout=seconds + 90)
    finally:
        hosts.stop_all()
        hosts.procs.clear()
    if driver.returncode != 0:
        raise RuntimeError(f"raw driver across the veth failed: {log.read_text()[-1500:]}")
    return json.loads(log.read_text().strip().splitlines()[-1])  # type: ignore[no-any-return]


def _graph(hosts: netns.TwoHosts, tmp: Path, mode: str, rate: float,
           stop: float) -> dict[str, Any]:
    """The graph across the pair until plant time ``stop``: the plant's delay (median over
    its 1 s diagnostics windows of each window's p50 and p99), steps/s and the largest
    |phi| over the last 2 s."""
    from tsla_plant.dynamics import to_deviation
    from tsla_tools.launch.graph import Graph, GraphSpec

    plant: dict[str, Any] = {"initial_state": TILT, "rate_hz": rate, "stop_time": stop,
                             "min_subscribers": 3}
    if rate > 500:
        plant["substeps"] = 1
    spec = GraphSpec(mode=mode, controllers=["lqr"], active="lqr", disturbance=False,
                     node_params={"plant": plant}, log_dir=str(tmp / f"logs-{mode}-{rate:g}"))
    graph = Graph(spec)
    out = tmp / f"probe-{mode}-{rate:g}.json"
    probe = hosts.popen(0, [sys.executable, str(Path(netns.__file__).resolve()), str(out),
                            "--stop-time", str(stop), "--timeout", str(stop * 3 + 120)],
                        tmp / "probe.log")
    hosts.popen(0, graph.command("plant"), tmp / "plant.log")
    for name in ("lqr", "mux"):
        hosts.popen(1, graph.command(name), tmp / f"{name}.log")
    try:
        probe.wait(timeout=stop * 3 + 150)
    finally:
        hosts.stop_all()
        hosts.procs.clear()
    if probe.returncode != 0:
        raise RuntimeError(f"the graph across the veth did not reach plant time {stop} s: "
                           f"{(tmp / 'plant.log').read_text()[-1500:]}")
    data = json.loads(out.read_text())
    rows = [r for i, r in enumerate(data["samples"])
            if i == 0 or r[0] > data["samples"][i - 1][0]]
    windows = [d for d in data["diagnostics"] if int(d.get("latency_samples", 0)) > 0]
    moving = [r for r in rows if r[0] > 0]
    steps = (len(moving) - 1) / (moving[-1][6] - moving[0][6]) if len(moving) > 1 else None
    last = [abs(math.degrees(to_deviation(r[1:5])[2])) for r in rows if r[0] >= stop - 2.0]
    return {"mode": mode, "rate_hz": rate, "samples": len(rows), "steps_per_s": steps,
            "latency_ms_p50": statistics.median(float(d["latency_ms_median"])
                                                for d in windows) if windows else None,
            "latency_ms_p99": statistics.median(float(d["latency_ms_p99"])
                                                for d in windows) if windows else None,
            "max_abs_phi_deg_last_2s": max(last) if last else None,
            "deadline_misses": int(data["diagnostics"][-1].get("deadline_misses", 0)),
            "lockstep_timeouts": int(data["diagnostics"][-1].get("lockstep_timeouts", 0))}


def run() -> list[dict[str, Any]]:
    """Every layout of :data:`LAYOUTS`, the raw chain first, on one veth pair each."""
    import os

    reason = netns.unavailable()
    if reason:
        raise RuntimeError(reason)
    results = []
    for mode, rate, seconds in LAYOUTS:
        with tempfile.TemporaryDirectory() as tmp, \
                netns.TwoHosts(f"tslab{os.getpid()}") as hosts:
            raw = _raw(hosts, Path(tmp), mode, rate, 10.0)
            graph = _graph(hosts, Path(tmp), mode, rate, seconds)
            results.append({"mode": mode, "rate_hz": rate, "raw": raw, "graph": graph})
    return results


def section(results: list[dict[str, Any]]) -> Any:
    """The bench section: delay (realtime) or steps/s (lockstep) against the raw chain."""
    from records import Figure, Section

    figs: list[Figure] = []
    rows = ["| layout | graph across the veth | raw 3-hop chain across the veth | "
            "largest \\|phi\\|, last 2 s |", "|---|---|---|---|"]
    for r in results:
        g, raw, label = r["graph"], r["raw"], f"{r['mode']} {r['rate_hz']:g} Hz"
        if r["mode"] == "lockstep":
            figs.append(Figure(f"two hosts, {label}: steps/s", g["steps_per_s"], "/s",
                               raw.get("steps_per_s"), "raw chain3 across the veth"))
            rows.append(f"| {label} | {g['steps_per_s']:.0f} steps/s, delay p50 "
                        f"{g['latency_ms_p50']:.2f} ms | {raw['steps_per_s']:.0f} steps/s | "
                        f"{g['max_abs_phi_deg_last_2s']:.3f} deg |")
        else:
            figs.append(Figure(f"two hosts, {label}: delay p50", g["latency_ms_p50"], "ms",
                               raw.get("latency_ms_p50"), "raw chain3 across the veth", 1.5,
                               "<= 1.5x", lower_is_better=True))
            figs.append(Figure(f"two hosts, {label}: delay p99", g["latency_ms_p99"], "ms",
                               raw.get("latency_ms_p99"), "raw chain3 across the veth",
                               lower_is_better=True))
            rows.append(f"| {label} | p50 {g['latency_ms_p50']:.2f} ms, p99 "
                        f"{g['latency_ms_p99']:.2f} ms, {g['deadline_misses']} deadline misses "
                        f"| p50 {raw['latency_ms_p50']:.2f} ms, p99 "
                        f"{raw['latency_ms_p99']:.2f} ms | "
                        f"{g['max_abs_phi_deg_last_2s']:.3f} deg |")
        figs.append(Figure(f"two hosts, {label}: largest |phi| over the last 2 s",
                           g["max_abs_phi_deg_last_2s"], "deg", target=1.0,
                           target_text="balances (< 1 deg)", lower_is_better=True))
    return Section("Two hosts: plant and controllers in two network namespaces (veth, UDPv4)",
                   tuple(figs), text="\n".join(rows),
                   notes=("delay = sample published -> its command back at the plant; the "
                          "graph's p50/p99: median over the run's 1 s diagnostics windows of "
                          "the plant's window p50/p99; the raw chain's over its whole run "
                          "(driver on host a, both relays on host b); "
                          "FASTDDS_BUILTIN_TRANSPORTS=UDPv4, "
                          "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET",),
                   command="python benchmarks/run.py --only twohost")


if __name__ == "__main__":
    print(json.dumps(run(), indent=1))
