"""Graph figures: lockstep steps/s, realtime latency at 200 Hz and 1 kHz, the 60 s 1 kHz run.

Every figure is read from the plant's own ``diagnostics`` (``tsla/plant``): it measures
the achieved rate per second of wall time, deadline misses, watchdog trips, and the
control latency from publishing a sample to receiving the command computed from it, the
same interval the raw rclpy driver measures (:mod:`raw_rclpy`). The bench adds no
subscriber to the loop's topics, so it does not load what it measures.
"""

from __future__ import annotations

import itertools
import math
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from records import Figure, Section

from tsla_msgs_py import qos, topics
from tsla_tools.launch.graph import Graph, GraphSpec, wait_until

HERE = Path(__file__).resolve().parent


@dataclass
class DiagLog:
    """The plant's diagnostics as they arrive: one dict per message, with the wall time."""

    rows: list[dict[str, str]] = field(default_factory=list)
    walls: list[float] = field(default_factory=list)
    others: dict[str, dict[str, str]] = field(default_factory=dict)

    def on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if st.name == "tsla/plant":
                self.rows.append(values)
                self.walls.append(time.monotonic())
            else:
                self.others[st.name] = values

    def last(self, key: str, default: float = math.nan) -> float:
        for row in reversed(self.rows):
            if key in row:
                try:
                    return float(row[key])
                except ValueError:
                    return default
        return default

    def series(self, key: str) -> list[float]:
        out = []
        for row in self.rows:
            try:
                out.append(float(row[key]))
            except (KeyError, ValueError):
                continue
        return out


def _run_graph(spec: GraphSpec, seconds: float, node: Any, warmup: float = 2.0,
               during: Any = None) -> DiagLog:
    """Start ``spec``, wait until the plant's clock runs, log ``seconds`` of diagnostics."""
    log = DiagLog()
    sub = node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, log.on_diag,
                                   qos.DIAGNOSTICS_QOS)
    try:
        with Graph(spec) as graph:
            if not wait_until(lambda: log.last("sim_time", -1.0) > 0.0, 90, node, graph):
                raise RuntimeError(f"the graph did not start; logs in {graph.log_dir}")
            wait_until(lambda: False, warmup, node, graph)
            log.rows.clear()
            log.walls.clear()
            end = time.monotonic() + seconds
            last_action = time.monotonic()
            while time.monotonic() < end:
                wait_until(lambda: False, 0.2, node, graph)
                if during is not None and time.monotonic() - last_action >= 0.2:
                    during(graph, time.monotonic() - (end - seconds))
                    last_action = time.monotonic()
    finally:
        node.destroy_subscription(sub)
    return log


def lockstep_rate(node: Any, seconds: float = 15.0, record: bool = True,
                  compose: bool = False) -> dict[str, Any]:
    """Steps per wall second of the lockstep graph (plant, lqr, mux, disturbance, recorder);
    ``compose``: all but the recorder in one process (``tsla up --compose``)."""
    with tempfile.TemporaryDirectory() as tmp:
        spec = GraphSpec(mode="lockstep", controllers=["lqr"], active="lqr",
                         record=f"{tmp}/bag" if record else None, log_dir=f"{tmp}/logs",
                         compose=compose)
        log = _run_graph(spec, seconds, node)
    rates = log.series("rate_hz_achieved")[1:]  # the first window straddles the warm-up
    sims = log.series("sim_time")
    wall = log.walls[-1] - log.walls[0] if len(log.walls) > 1 else math.nan
    steps = (sims[-1] - sims[0]) * 200.0 if len(sims) > 1 else math.nan
    return {"steps_per_s": steps / wall if wall else math.nan,
            "window_rates": rates, "wall_s": wall,
            "lockstep_timeouts": log.last("lockstep_timeouts", 0.0)}


def realtime(node: Any, rate_hz: float, seconds: float, controllers: list[str],
             knock_every: float | None = None, compose: bool = False) -> dict[str, Any]:
    """A realtime run: achieved rate per window, misses, watchdog, latency, pendulum up;
    ``compose``: the loop's nodes in one process (``tsla up --compose``)."""
    plant: dict[str, Any] = {"rate_hz": float(rate_hz)}
    if rate_hz > 500:
        plant["substeps"] = 1
    knocks: list[float] = []

    def knock(graph: Graph, t: float) -> None:
        # as a user knocks: `tsla disturb` in a process of its own (a participant that
        # joins and leaves the graph: tsla_msgs_py.runtime.short_lived_participant)
        if knock_every and t >= (len(knocks) + 1) * knock_every:
            subprocess.run([str(Path(sys.executable).with_name("tsla")), "disturb", "impulse",
                            "--target", "pole", "--magnitude", "0.03", "--width", "0.1"],
                           check=True, capture_output=True, timeout=30)
            knocks.append(t)

    with tempfile.TemporaryDirectory() as tmp:
        spec = GraphSpec(mode="realtime", controllers=controllers, active=controllers[0],
                         node_params={"plant": plant}, log_dir=f"{tmp}/logs", compose=compose)
        log = _run_graph(spec, seconds, node, during=knock if knock_every else None)
    rates = log.series("rate_hz_achieved")[1:]
    ticks = log.series("ticks")
    misses = log.series("deadline_misses")
    span_ticks = ticks[-1] - ticks[0] if len(ticks) > 1 else math.nan
    span_misses = misses[-1] - misses[0] if len(misses) > 1 else math.nan
    wall = log.walls[-1] - log.walls[0] if len(log.walls) > 1 else math.nan
    p50 = log.series("latency_ms_median")
    p99 = log.series("latency_ms_p99")
    phis = log.series("max_abs_phi_deg_window")
    lates = log.series("late_ms_max_window")
    worst = max(range(len(lates)), key=lates.__getitem__) if lates else None
    skipped = log.series("skipped_ticks")
    return {
        "rate_hz": rate_hz, "seconds": seconds,
        "achieved_hz": span_ticks / wall if wall else math.nan,
        "window_rates": rates,
        "miss_fraction": span_misses / span_ticks if span_ticks else math.nan,
        "watchdog_trips": log.last("watchdog_trips", math.nan) - (
            log.series("watchdog_trips")[0] if log.series("watchdog_trips") else 0.0),
        "latency_ms_p50": statistics.median(p50) if p50 else math.nan,
        "latency_ms_p99": statistics.median(p99) if p99 else math.nan,
        "latency_ms_p99_worst_window": max(p99) if p99 else math.nan,
        "latency_hist": log.rows[-1].get("latency_hist_ms", "") if log.rows else "",
        "max_abs_phi_deg": max(phis) if phis else math.nan,
        "diverged": log.last("diverged", 0.0) if False else any(
            r.get("diverged") == "True" for r in log.rows),
        "knocks": len(knocks),
        # the longest stall of the tick thread (its latest wake-up) and when it woke
        "late_ms_max": lates[worst] if worst is not None else math.nan,
        "late_max_wall_s": (log.series("late_max_wall_s")[worst] if worst is not None
                            else math.nan),
        "skipped_ticks": skipped[-1] - skipped[0] if len(skipped) > 1 else math.nan,
    }


def plot_1khz(run: dict[str, Any], path: Path) -> Path:
    """Achieved rate over time and the latency histogram of the 60 s 1 kHz run (PNG)."""
    from tsla_tools.figure import new_figure, save_png

    fig = new_figure((9.0, 6.5))
    ax1, ax2 = fig.subplots(2, 1)
    rates = run["window_rates"]
    ax1.plot(range(1, len(rates) + 1), rates, "o-", ms=3)
    ax1.axhline(995, color="C3", ls="--", lw=1, label="target 995 Hz")
    ax1.set_xlabel("wall time [s]")
    ax1.set_ylabel("achieved rate [Hz]")
    ax1.set_title(f"1 kHz realtime, {run['seconds']:g} s: LQR active, PID and PI on standby, "
                  f"a knock every 10 s ({run['knocks']} knocks)")
    ax1.legend()
    ax1.grid(True, alpha=0.3)
    edges, counts = parse_hist(run.get("latency_hist", ""))
    if counts:
        ax2.bar(edges[:-1], counts, width=[b - a for a, b in itertools.pairwise(edges)],
                align="edge", edgecolor="k", linewidth=0.3)
        ax2.set_xscale("log")
    ax2.set_xlabel("control latency: sample published -> command back at the plant [ms]")
    ax2.set_ylabel("samples")
    ax2.grid(True, alpha=0.3)
    return save_png(fig, path)


def parse_hist(text: str) -> tuple[list[float], list[int]]:
    """``"e0,e1,...;c0,c1,..."`` (bin edges [ms]; counts) -> (edges, counts)."""
    if not text or ";" not in text:
        return [], []
    a, b = text.split(";", 1)
    return [float(v) for v in a.split(",") if v], [int(v) for v in b.split(",") if v]


def init() -> Any:
    rclpy.init()
    return rclpy.create_node("tsla_bench")


def shutdown(node: Any) -> None:
    node.destroy_node()
    rclpy.try_shutdown()


def run_all(seconds_1k: float = 60.0, fig_dir: Path | None = None) -> dict[str, Any]:
    """Every graph run of ``make bench``: lockstep, 200 Hz, 1 kHz, separate and composed;
    the 1 kHz figures go into ``fig_dir`` (default ``benchmarks/figures``)."""
    figs = fig_dir or HERE / "figures"
    node = init()
    try:
        out: dict[str, Any] = {"lockstep": lockstep_rate(node, 15.0)}
        out["rt200"] = realtime(node, 200.0, 15.0, ["lqr", "pid", "pi"])
        out["rt1000"] = realtime(node, 1000.0, seconds_1k, ["lqr", "pid", "pi"],
                                    knock_every=10.0)
        png = plot_1khz(out["rt1000"], figs / "realtime_1khz.png")
        out["figure"] = f"{figs.name}/{png.name}"  # relative to the results file beside it
        # the same runs with the loop's nodes composed in one process (tsla up --compose)
        out["lockstep_composed"] = lockstep_rate(node, 15.0, compose=True)
        out["rt1000_composed"] = realtime(node, 1000.0, seconds_1k, ["lqr", "pid", "pi"],
                                             knock_every=10.0, compose=True)
        png = plot_1khz(out["rt1000_composed"], figs / "realtime_1khz_composed.png")
        out["figure_composed"] = f"{figs.name}/{png.name}"
    finally:
        shutdown(node)
    return out


def _figures_1khz(one: dict[str, Any], r1k: dict[str, Any], how: str,
                  topo: dict[str, Any] | None = None) -> list[Figure]:
    """``topo``: the raw rclpy program of the same topology (EventsExecutor), same run."""
    raw_rate = (f"raw same topology {topo['achieved_hz']:.1f} Hz, 3-hop chain "
                f"{r1k.get('achieved_hz', math.nan):.1f} Hz" if topo else "")
    raw_miss = (f"raw same topology {100 * topo['miss_fraction']:.2f} %, 3-hop chain "
                f"{100 * r1k.get('miss_fraction', math.nan):.2f} %" if topo else "")
    return [
        Figure(f"1 kHz realtime{how}, {one['seconds']:g} s, achieved rate", one["achieved_hz"],
               "Hz", target=995.0, target_text=">= 995 Hz", note=raw_rate),
        Figure(f"1 kHz{how} deadline misses", 100.0 * one["miss_fraction"], "%", target=1.0,
               target_text="< 1 %", lower_is_better=True, note=raw_miss),
        Figure(f"1 kHz{how} watchdog trips", one["watchdog_trips"], "", target=0.0,
               target_text="0", lower_is_better=True),
        Figure(f"1 kHz{how} longest stall of the tick thread (its latest wake-up)",
               one.get("late_ms_max"), "ms",
               note=f"{one.get('skipped_ticks', math.nan):.0f} ticks skipped in all"),
        Figure(f"1 kHz{how} largest |phi| of the true pendulum (a knock every 10 s)",
               one["max_abs_phi_deg"], "deg", target=10.0, target_text="up throughout",
               lower_is_better=True),
        Figure(f"1 kHz{how} latency p50", one["latency_ms_p50"], "ms", r1k["latency_ms_p50"],
               "raw chain at 1 kHz p50", 1.5, "<= 1.5x", lower_is_better=True),
        Figure(f"1 kHz{how} latency p99", one["latency_ms_p99"], "ms", r1k["latency_ms_p99"],
               "raw chain at 1 kHz p99", 3.0, "<= 3x", lower_is_better=True)]


def section(g: dict[str, Any], raw: dict[str, Any]) -> Section:
    """The graph's figures (:func:`run_all`) beside the raw baselines of the same run."""
    chain = raw["chain3"]["steps_per_s"]
    r200, r1k = raw["rt200"], raw["rt1000"]
    figs = [
        Figure("lockstep steps/s: plant, lqr, mux, disturbance, recorder",
               g["lockstep"]["steps_per_s"], "/s", chain, "raw 3-hop chain", 0.8, ">= 0.8x"),
        Figure("lockstep steps/s, beside the raw chain on CDR bytes (for comparison)",
               g["lockstep"]["steps_per_s"], "/s", raw.get("chain3_bytes", {}).get("steps_per_s"),
               "raw 3-hop chain, raw=True and publish_raw"),
        Figure("200 Hz realtime latency p50 (sample -> command at the plant)",
               g["rt200"]["latency_ms_p50"], "ms", r200["latency_ms_p50"], "raw chain p50",
               1.5, "<= 1.5x", lower_is_better=True),
        Figure("200 Hz realtime latency p99", g["rt200"]["latency_ms_p99"], "ms",
               r200["latency_ms_p99"], "raw chain p99", 3.0, "<= 3x", lower_is_better=True),
        *_figures_1khz(g["rt1000"], r1k, "", raw.get("graph1000_events")),
        Figure("composed: lockstep steps/s (recorder in its own process)",
               g["lockstep_composed"]["steps_per_s"], "/s", chain, "raw 3-hop chain", 0.8,
               ">= 0.8x"),
        *_figures_1khz(g["rt1000_composed"], r1k, " composed", raw.get("graph1000_events"))]
    notes = (f"1 kHz run: LQR active, PID and PI on hot standby, mux, disturbance node, a pole "
             "knock (0.03 N m x 0.1 s) every 10 s, each by `tsla disturb impulse` in a process "
             "of its own, as a user knocks (its DDS participant joins and leaves the graph: "
             "tsla_msgs_py.runtime.short_lived_participant); the longest stall is the "
             "plant's latest wake-up after a deadline (`late_ms_max_window` on its "
             f"diagnostics); figure: ![1 kHz]({g.get('figure', '')})",
             "composed rows: the same runs with `compose` (`tsla up --compose`): controllers, "
             "mux and disturbance node in one process under one EventsExecutor (a realtime "
             "plant keeps its own process), and in lockstep the plant with them; "
             f"figure: ![1 kHz composed]({g.get('figure_composed', '')})",
             "latencies are medians of the plant's one-second windows (its diagnostics); the "
             "raw chain's are over its whole run.")
    return Section("The graph beside it", tuple(figs), notes,
                   command="python benchmarks/run.py --only raw graph")
