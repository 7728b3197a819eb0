"""The loop as used: ``tsla up`` as a user starts it, with its observers, beside the raw limit.

``make bench``'s ``graph`` section runs the graph bare through ``launch.Graph``. Here each
layout is ``.venv/bin/tsla up ...`` as a subprocess (its status line on: it reads
``joint_states`` and ``diagnostics``), with what a user attaches:

- lockstep: ``tsla up --mode lockstep --record DIR`` and one more ``/clock`` reader process:
  steps/s beside the raw 3-hop chain's (:mod:`raw_rclpy`);
- realtime 1 kHz (``--set plant:rate_hz=1000 --set plant:substeps=1``): ``tsla up``;
  ``+ --record``; ``+ --record --view`` with the page open in headless Chromium; the same
  with one and with three more ``joint_states`` reader processes; and the graph bare
  (``launch.Graph``, no ``tsla up``) for the bare delay figures.

The extra readers and the page are processes of :mod:`asused_roles` (a user's
``ros2 topic echo``: rclpy, default QoS; Debian's Chromium driven by Playwright). The
bench itself reads the plant's ``diagnostics`` only (:mod:`asused_stats`), never a
loop topic, so it adds no reader the layout does not have. Every process it starts is
stopped with SIGINT and waited for, then killed, and a kill is reported; so is every
descendant of ``tsla up`` or the browser still running after them (:mod:`asused_procs`).

``python benchmarks/bench_asused.py`` prints the JSON; ``run.py --only asused`` the section.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from asused_procs import Procs  # noqa: E402
from asused_stats import LoopStats, hist_text, summarise  # noqa: E402

TSLA = ROOT / ".venv" / "bin" / "tsla"
ROLES = str(HERE / "asused_roles.py")
"""The observers' processes: ``reader TOPIC``, ``browser URL``."""
LAYOUT_SECONDS = 22.0
"""Measured window of each layout [s, wall], after :data:`WARMUP_S`."""
WARMUP_S = 3.0
START_TIMEOUT_S = 120.0
"""From ``tsla up`` to the plant's first diagnostics with its clock running [s]."""
READY_TIMEOUT_S = 300.0
"""From starting the observers to each one's first message (the page: Chromium up, the page
loaded and drawing; minutes on a loaded 2-core machine) [s]."""
RAW_SECONDS = 10.0
KHZ = ["--set", "plant:rate_hz=1000", "--set", "plant:substeps=1"]
VIEW_URL = re.compile(r"view: (http://[^\s;]+)")


@dataclass(frozen=True)
class Layout:
    key: str
    title: str
    mode: str = "realtime"
    record: bool = False
    view: bool = False
    js_readers: int = 0
    clock_readers: int = 0
    bare: bool = False
    """``launch.Graph`` in the bench process instead of ``tsla up``."""
    compose: bool = False
    """``tsla up --compose``: the controllers, the mux and the disturbance node in one
    process."""

    def command(self, bag: Path, logs: Path) -> list[str]:
        cmd = [str(TSLA), "up", "--mode", self.mode, "--log-dir", str(logs)]
        cmd += KHZ if self.mode == "realtime" else []
        cmd += ["--record", str(bag)] if self.record else []
        cmd += ["--view", "--view-port", "0"] if self.view else []
        cmd += ["--compose"] if self.compose else []
        return cmd

    def shown(self) -> str:
        """The command a user types, and the readers beside it."""
        if self.bare:
            return "launch.Graph, realtime 1 kHz, lqr + pi + pid, mux, disturbance"
        cmd = " ".join(["tsla", *self.command(Path("DIR"), Path("LOGS"))[1:]]).replace(
            " --log-dir LOGS", "")
        extra = [f"{n} extra `{t}` reader{'s' if n > 1 else ''}"
                 for n, t in ((self.js_readers, "joint_states"), (self.clock_readers, "/clock"))
                 if n]
        return f"`{cmd}`" + (" + page in headless Chromium" if self.view else "") + (
            " + " + " + ".join(extra) if extra else "")


LAYOUTS = (
    Layout("lockstep", "lockstep, --record, one more /clock reader", "lockstep", record=True,
           clock_readers=1),
    Layout("bare", "1 kHz bare graph (launch.Graph)", bare=True),
    Layout("up", "1 kHz tsla up (status line)"),
    Layout("record", "1 kHz tsla up --record", record=True),
    Layout("view", "1 kHz tsla up --record --view", record=True, view=True),
    Layout("view_js1", "1 kHz --record --view + 1 joint_states reader", record=True, view=True,
           js_readers=1),
    Layout("view_js3", "1 kHz --record --view + 3 joint_states readers", record=True,
           view=True, js_readers=3),
    Layout("compose_js1", "1 kHz --compose --record --view + 1 joint_states reader",
           record=True, view=True, js_readers=1, compose=True))


# ---------------------------------------------------------------------------- running
def _spin(node: Any, seconds: float, procs: Procs, until: Any = None) -> bool:
    """Spin ``node`` for ``seconds`` or until ``until()``; raise if a started process died."""
    import rclpy

    end = time.monotonic() + seconds
    checked = 0.0
    while time.monotonic() < end:
        if until is not None and until():
            return True
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() - checked > 0.5:
            checked = time.monotonic()
            procs.check_alive()
    return bool(until()) if until is not None else True


def _domain_free(node: Any, timeout: float = 30.0) -> None:
    """Wait until no plant or mux of an earlier layout is seen on the domain."""
    import rclpy

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        names = {n for n, _ in node.get_node_names_and_namespaces()}
        if not names & {"plant", "mux"}:
            return
        rclpy.spin_once(node, timeout_sec=0.2)


def _running(log: Any, mode: str) -> bool:
    """The plant of this layout publishes diagnostics with its clock running."""
    return bool(log.rows) and log.rows[-1].get("mode") == mode and log.last("sim_time", -1) > 0


def run_up(node: Any, layout: Layout, seconds: float, out: dict[str, Any], logs: Path) -> None:
    """One ``tsla up`` layout: start it and its observers, measure, stop everything; the
    figures and the stop's notes go into ``out`` (the notes even when it fails), every
    process's output into ``logs`` (kept), the bag into a temporary folder."""
    import bench_graph as bg
    from diagnostic_msgs.msg import DiagnosticArray

    from tsla_msgs_py import qos, topics

    log = bg.DiagLog()
    sub = node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, log.on_diag,
                                   qos.DIAGNOSTICS_QOS)
    try:
        with tempfile.TemporaryDirectory(prefix="tsla-asused-bag-") as tmpdir:
            _domain_free(node)
            procs = Procs(logs)
            try:
                procs.start("tsla up", layout.command(Path(tmpdir) / "bag", logs / "nodes"))
                if not _spin(node, START_TIMEOUT_S, procs, lambda: _running(log, layout.mode)):
                    raise RuntimeError(f"no running plant within {START_TIMEOUT_S:g} s:\n"
                                       + procs.tail("tsla up"))
                if layout.view:
                    _spin(node, 60.0, procs,
                          lambda: bool(VIEW_URL.search(procs.output("tsla up"))))
                    found = VIEW_URL.findall(procs.output("tsla up"))
                    if not found:
                        raise RuntimeError("tsla up printed no view address:\n"
                                           + procs.tail("tsla up"))
                    procs.start("browser", [sys.executable, ROLES, "browser", found[0]])
                readers = [("joint_states", layout.js_readers), (topics.CLOCK,
                                                                 layout.clock_readers)]
                for topic, n in readers:
                    for i in range(n):
                        procs.start(f"reader {topic} {i + 1}",
                                    [sys.executable, ROLES, "reader", topic])
                observers = [n for n in procs.names() if n != "tsla up"]
                if not _spin(node, READY_TIMEOUT_S, procs, lambda: all(
                        "ready" in procs.output(n).split() for n in observers)):
                    late = [n for n in observers if "ready" not in procs.output(n).split()]
                    raise RuntimeError(f"not ready within {READY_TIMEOUT_S:g} s: "
                                       f"{', '.join(late)}:\n"
                                       + "\n".join(procs.tail(n) for n in late))
                procs.watch()
                _spin(node, WARMUP_S, procs)
                log.rows.clear()
                log.walls.clear()
                cpu0, t0 = procs.cpu_by_role(), time.monotonic()
                _spin(node, seconds / 2, procs)
                procs.watch()
                _spin(node, seconds / 2, procs)
                cpu1, t1 = procs.cpu_by_role(), time.monotonic()
                out["cpu_share"] = {role: round((used - cpu0.get(role, 0.0)) / (t1 - t0), 4)
                                    for role, used in sorted(cpu1.items())}
                out["stats"] = summarise(log.rows, log.walls).to_dict()
                out["load_1min"] = os.getloadavg()[0]
            finally:
                out["stop_notes"] = procs.stop_all()
            out["observers"] = {n: procs.result(n) for n in procs.names() if n != "tsla up"}
    finally:
        node.destroy_subscription(sub)


def run_bare(node: Any, seconds: float, out: dict[str, Any], logs: Path) -> None:
    """The 1 kHz graph bare: ``launch.Graph`` (its context manager stops every node)."""
    import bench_graph as bg

    from tsla_tools.launch.graph import GraphSpec

    _domain_free(node)
    spec = GraphSpec(mode="realtime", controllers=["lqr", "pi", "pid"], active="lqr",
                     node_params={"plant": {"rate_hz": 1000.0, "substeps": 1}},
                     log_dir=str(logs / "nodes"))
    log = bg._run_graph(spec, seconds, node, warmup=WARMUP_S)
    out.update(stats=summarise(log.rows, log.walls).to_dict(), load_1min=os.getloadavg()[0])


def run(raw: dict[str, Any] | None = None, seconds: float = LAYOUT_SECONDS,
        only: tuple[str, ...] = ()) -> dict[str, Any]:
    """Every layout (or those of ``only``), beside the raw chain: ``raw`` from the ``raw``
    section of the same invocation, else measured here first."""
    import bench_graph as bg
    import raw_rclpy

    if raw is None or "chain3" not in raw or "rt1000" not in raw:
        raw = {"chain3": raw_rclpy.run("chain3", "lockstep", seconds=RAW_SECONDS),
               "rt1000": raw_rclpy.run("chain3", "realtime", 1000.0, RAW_SECONDS)}
    logs = Path(tempfile.mkdtemp(prefix="tsla-asused-logs-"))
    results: dict[str, Any] = {"seconds": seconds, "logs": str(logs), "raw": {
        "chain3_steps_per_s": raw["chain3"]["steps_per_s"],
        "rt1000_latency_ms_p50": raw["rt1000"]["latency_ms_p50"],
        "rt1000_latency_ms_p99": raw["rt1000"]["latency_ms_p99"]}, "layouts": {}}
    node = bg.init()
    try:
        for layout in LAYOUTS:
            if only and layout.key not in only:
                continue
            print(f"[asused] {layout.title} ...", file=sys.stderr, flush=True)
            got: dict[str, Any] = {}
            results["layouts"][layout.key] = got
            (logs / layout.key).mkdir()
            try:
                if layout.bare:
                    run_bare(node, seconds, got, logs / layout.key)
                else:
                    run_up(node, layout, seconds, got, logs / layout.key)
            except Exception as exc:  # a failed layout loses its row, not the section
                traceback.print_exc()
                got["error"] = f"{type(exc).__name__}: {exc}"[:600]
    finally:
        bg.shutdown(node)
    return results


# ---------------------------------------------------------------------------- section
def _v(x: float | None) -> float | None:
    """A figure's value: None where nothing was measured (NaN, or -1 ticks)."""
    return None if x is None or not math.isfinite(x) or x < 0 else float(x)


def section(res: dict[str, Any]) -> Any:
    """The bench section: each layout's figures with the targets, beside the raw chain."""
    from records import Figure, Section

    raw, figs, notes = res["raw"], [], []
    rows = ["| layout | rate median (min) | deadline misses | next tick | delay p50 / p99 "
            "[ticks] | delay p50 / p99 [ms] | commands timed per tick | delay histogram "
            "[ticks] | load (1 min) |", "|---|---|---|---|---|---|---|---|---|"]
    for layout in LAYOUTS:
        got = res["layouts"].get(layout.key)
        if got is None:
            continue
        notes += [f"{layout.title}: {n}" for n in got.get("stop_notes", [])]
        if "error" in got:
            notes.append(f"{layout.title}: failed: {got['error']}")
            continue
        s = LoopStats(**{**got["stats"], "delay_counts": tuple(got["stats"]["delay_counts"])})
        seen = ", ".join(f"{n}: {', '.join(f'{k} {v}' for k, v in r.items())}"
                         for n, r in got.get("observers", {}).items())
        if seen:
            notes.append(f"{layout.title}: the observers took {seen}")
        if layout.mode == "lockstep":
            figs.append(Figure(f"{layout.title}: steps/s", _v(s.steps_per_s), "/s",
                               raw["chain3_steps_per_s"], "raw 3-hop chain", 0.9, ">= 0.9x",
                               note=f"window rates median {s.rate_median_hz:.0f}, min "
                               f"{s.rate_min_hz:.0f}; load {got['load_1min']:.1f}"))
            continue
        open_bin = len(s.delay_counts)
        figs += [
            Figure(f"{layout.title}: rate, median of 1 s windows", _v(s.rate_median_hz), "Hz",
                   target=995.0, target_text=">= 995 Hz", note=f"min {s.rate_min_hz:.1f}"),
            Figure(f"{layout.title}: deadline misses", _v(100 * s.miss_share), "%", target=1.0,
                   target_text="< 1 %", lower_is_better=True),
            Figure(f"{layout.title}: commands applied at the next tick",
                   _v(100 * s.next_tick_share), "%", target=99.9 if layout.bare else 99.0,
                   target_text=">= 99.9 % (bare)" if layout.bare else ">= 99 %"),
            Figure(f"{layout.title}: delay p99", _v(s.delay_ticks_p99), "ticks", target=2.0,
                   target_text="<= 2 ticks", lower_is_better=True,
                   note=f"{open_bin} = {open_bin} or more" if s.delay_ticks_p99 >= open_bin
                   else ""),
            Figure(f"{layout.title}: delay p50 (sample -> command at the plant)",
                   _v(s.delay_ms_p50), "ms", raw["rt1000_latency_ms_p50"],
                   "raw 3-hop chain at 1 kHz, round trip p50", lower_is_better=True),
            Figure(f"{layout.title}: delay p99", _v(s.delay_ms_p99), "ms",
                   raw["rt1000_latency_ms_p99"], "raw 3-hop chain at 1 kHz, round trip p99",
                   lower_is_better=True)]
        rows.append(f"| {layout.title} | {s.rate_median_hz:.1f} ({s.rate_min_hz:.1f}) Hz | "
                    f"{100 * s.miss_share:.2f} % | {100 * s.next_tick_share:.1f} % | "
                    f"{s.delay_ticks_p50} / {s.delay_ticks_p99} | {s.delay_ms_p50:.2f} / "
                    f"{s.delay_ms_p99:.2f} | {100 * s.timed_share:.0f} % | "
                    f"{hist_text(s.delay_counts)} | {got['load_1min']:.1f} |")
    cpu = [(layout.title, res["layouts"][layout.key]["cpu_share"]) for layout in LAYOUTS
           if "cpu_share" in res["layouts"].get(layout.key, {})]
    if cpu:
        roles = sorted({r for _, shares in cpu for r in shares},
                       key=lambda r: (r != "tsla up", r))
        rows += ["", "CPU per process over the window [CPU s per s; 2 cores = 2.0]:", "",
                 "| layout | " + " | ".join(roles) + " | all |",
                 "|---|" + "---|" * (len(roles) + 1)]
        for title, shares in cpu:
            rows.append(f"| {title} | " + " | ".join(
                f"{shares[r]:.3f}" if r in shares else "" for r in roles)
                + f" | {sum(shares.values()):.3f} |")
    notes += ["layouts: " + "; ".join(f"{lo.title} = {lo.shown()}" for lo in LAYOUTS),
              f"{res['seconds']:g} s measured per layout after {WARMUP_S:g} s of warm-up; "
              "every figure from the plant's `diagnostics` (read by the bench, which takes "
              "no loop topic): ticks, misses and both delay histograms are the differences "
              "of the plant's cumulative counters over the window, so the quantiles cover "
              "every command timed in it (ticks exact, the last bin open; ms placed inside "
              "the plant's log-spaced bins, 8 a decade); rate: the plant's per-second "
              "`rate_hz_achieved`",
              "next tick = commands applied at the tick after their sample (delay 1 tick), "
              "as a share of the commands the plant timed; commands timed per tick: those "
              "it matched to their sample (a command the mux dropped as stale, or that "
              "never came, is not timed)",
              "raw limit, same invocation: `python benchmarks/raw_rclpy.py run chain3 "
              "--mode lockstep` and `... --mode realtime --rate 1000` (10 s each)",
              f"every process's output: {res.get('logs', '?')}/LAYOUT"]
    return Section("The loop as used: tsla up with its observers, beside the raw limit",
                   tuple(figs), tuple(notes), command="python benchmarks/run.py --only asused",
                   text="\n".join(rows))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=LAYOUT_SECONDS)
    parser.add_argument("--only", nargs="+", choices=[lo.key for lo in LAYOUTS], default=[])
    args = parser.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    print(json.dumps(run(seconds=args.seconds, only=tuple(args.only)), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
