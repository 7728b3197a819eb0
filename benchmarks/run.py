"""TS-LA benchmarks: ``make bench`` writes ``benchmarks/results.md`` and ``results.json``.

Every speed figure of the graph stands beside the limit of the stack measured in the same
run (raw rclpy programs with the graph's messages and QoS, as separate processes:
:mod:`raw_rclpy`) and is given as a ratio to it, with its target. Timing lives
here, never in the test suite's assertions.

Sections (``--only NAME`` runs some of them): ``raw``, ``graph`` (lockstep, realtime
200 Hz and the 60 s 1 kHz run with its figure), ``profile`` (py-spy per node), ``flood``,
``core``, ``anfis`` (trainer vs peers), ``cli``, ``sweep``, ``recorder``, ``demo`` (the
wall time of ``make demo``, with its metrics checked against the baseline when one is
given), ``twohost`` (the plant and the controllers in two network namespaces joined by
veth, beside a raw chain across the same pair: :mod:`bench_twohost`; needs root), ``asused``
(the loop as a user runs it: ``tsla up`` as a subprocess, with the recorder, the view open
in headless Chromium and extra ``joint_states`` or ``/clock`` readers, its rate and delay in
ticks from the plant's diagnostics beside the raw 3-hop chain: :mod:`bench_asused`; the
raw chain of the ``raw`` section when it runs in the same invocation), ``decisions`` (time
per decision of LQR, the 32-rule student in C and in Python, and the NMPC:
:mod:`bench_decisions`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

from bench_raw import bench_raw, section_raw  # noqa: E402
from records import BenchReport, Figure, Section  # noqa: E402

SECTIONS = ("raw", "graph", "profile", "flood", "core", "anfis", "cli", "sweep", "recorder",
            "demo", "twohost", "asused", "decisions")
DEMO_BEFORE_S = 448.0
"""The experiment's wall time before the speed work (448 s inside ``make demo``)."""


def _median(fn: Callable[[], float], n: int = 3) -> float:
    return statistics.median(fn() for _ in range(n))


def section_profile() -> Section:
    import tempfile

    import profile_nodes as pn
    import rclpy  # noqa: F401  (the graph's processes need the bootstrapped environment)

    from tsla_tools.launch.graph import Graph, GraphSpec

    parts: list[str] = []
    for mode, rate in (("lockstep", 200.0), ("realtime", 1000.0)):
        with tempfile.TemporaryDirectory() as tmp:
            plant: dict[str, Any] = {"rate_hz": rate}
            if rate > 500:
                plant["substeps"] = 1
            spec = GraphSpec(mode=mode, controllers=["lqr"] if mode == "lockstep"
                             else ["lqr", "pid", "pi"], active="lqr",
                             record=f"{tmp}/bag" if mode == "lockstep" else None,
                             node_params={"plant": plant}, log_dir=f"{tmp}/logs")
            with Graph(spec) as graph:
                time.sleep(4.0)
                profiles = pn.profile(graph, 10.0)
        parts += pn.markdown(profiles, f"{mode} at {rate:g} Hz")
    return Section("Where the time goes (py-spy, every node at once)", text="\n".join(parts),
                   notes=("busy = CPU samples of the node's threads outside rcl_wait and "
                          "sleep, as a share of one core; categories by the innermost frame",),
                   command="python benchmarks/profile_nodes.py --mode lockstep")


# ---------------------------------------------------------------------------- flood
def section_flood() -> Section:
    import bench_flood

    rows = ["| layout | flooded topic | garbage sent | rate | largest \\|phi\\| after the knock | "
            "slowest second of the loop | watchdog active (1 Hz samples) | watchdog trips | "
            "rejected (plant / mux / lqr) |", "|---|---|---|---|---|---|---|---|---|"]
    figs = []
    for layout, compose in (("separate", False), ("composed", True)):
        res = bench_flood.run(compose=compose)
        for f in res["floods"]:
            rows.append(f"| {layout} | `{f['topic']}` | {f['sent']} | "
                        f"{f['flood_rate_hz']:.0f} Hz | {f['max_abs_phi_deg']:.2f} deg | "
                        f"{f['min_rate_hz']:.1f} Hz | "
                        f"{f['watchdog_active_s']} | {f['watchdog_trips']:.0f} | "
                        f"{f['plant_rejected']:.0f} / {f['mux_rejected']} / {f['lqr_rejected']} |")
            figs.append(Figure(f"{layout}: flood on {f['topic']}: largest |phi|",
                               f["max_abs_phi_deg"], "deg", target=10.0,
                               target_text="up throughout", lower_is_better=True))
    # the limit of the stack: what a raw rclpy subscriber process pays per flooded message
    stack = bench_flood.stack_cost(rate=res["rate_hz"])
    rows += ["", "The limit of the stack, same run: one raw rclpy process subscribed to "
             f"`joint_states` (EventsExecutor, the graph's QoS) beside the flooder at "
             f"{stack['flood_rate_hz']:.0f} Hz, nothing else running "
             "(`python benchmarks/bench_flood.py stack`):", "",
             "| the subscriber | CPU (share of one core) | CPU per flooded message | taken |",
             "|---|---|---|---|"]
    for kind, what in (("notake", "subscribed, never spun (the middleware alone)"),
                       ("raw", "takes serialized bytes (`raw=True`)"),
                       ("message", "takes messages, as the graph's nodes do")):
        k = stack[kind]
        rows.append(f"| {what} | {100 * k['cpu_share']:.0f} % | {k['us_per_msg']:.0f} us | "
                    f"{k['taken']} of {k['offered']} |")
    rows += ["", f"The flooder itself: {100 * stack['flooder_cpu_share']:.0f} % of a core. "
             "A process per node puts five `joint_states` subscriber processes on the 2 cores "
             "(lqr, pi, pid, mux, disturbance; `tsla up`'s status line is a sixth): at "
             f"{100 * stack['message']['cpu_share']:.0f} % each the flood asks "
             f"{5 * stack['message']['cpu_share'] + stack['flooder_cpu_share']:.1f} cores "
             "before any node code runs, and the middleware alone "
             f"{5 * stack['notake']['cpu_share'] + stack['flooder_cpu_share']:.1f}. Composed, "
             "the loop is one process: one receive path, and the nodes' readers share it."]
    return Section(f"Flood resistance: {res['rate_hz']:g} Hz of garbage on each input topic "
                   f"for {res['seconds']:g} s", tuple(figs), text="\n".join(rows),
                   notes=("realtime 200 Hz graph, LQR active, PI and PID on standby; garbage "
                          "alternates two kinds per topic (non-finite / far-future commands; "
                          "stale / malformed samples); the knock: 2 s into each flood the plant "
                          "is reset to its start, 2.8 deg off upright at rest (its ~/reset "
                          "service: the disturbance node reads joint_states too, and under that "
                          "flood it missed a torque pulse); before each flood the plant is "
                          "reset and balances 4 s; every column is for that flood alone; "
                          "layouts: a process per node, and the loop composed "
                          "(`tsla up --compose`)",),
                   command="python benchmarks/run.py --only flood")


# ---------------------------------------------------------------------------- core
def section_core() -> Section:
    import numpy as np

    from tsla_controllers.anfis import genfis_grid
    from tsla_controllers.anfis_controller import AnfisController
    from tsla_controllers.lqr import LqrController
    from tsla_controllers.pid import PidController
    from tsla_plant import integrate

    ticks = 2000
    t_plant = _median(lambda: _timed(lambda: integrate(ticks / 200,
                                                       initial_state=(0.0, 0.0, 3.0, 0.0))))
    rng = np.random.default_rng(0)
    X = rng.normal(size=(500, 4)) * [0.05, 0.2, 0.05, 0.3]
    model = genfis_grid(X, 2)
    laws = {"lqr": LqrController(), "pid": PidController(), "anfis": AnfisController(model)}
    figs = [Figure("plant ticks per second (RK4, 5 sub-steps, 200 Hz)", ticks / t_plant, "/s"),
            Figure("offline speed vs real time", ticks / 200 / t_plant, "x")]
    for name, law in laws.items():
        states = [X[i % 500] for i in range(5000)]

        def loop(law: Any = law, states: list[Any] = states) -> float:
            t = time.perf_counter()
            for k, s in enumerate(states):
                law.compute(k * 0.005, s)
            return time.perf_counter() - t

        figs.append(Figure(f"{name} compute per sample", 1e6 * _median(loop) / 5000, "us"))
    return Section("Core (offline, no ROS)", tuple(figs))


def _timed(fn: Callable[[], Any]) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


# ---------------------------------------------------------------------------- others
def section_anfis() -> Section:
    import bench_anfis

    res = bench_anfis.run()
    return Section("ANFIS training beside the peers", bench_anfis.figures(res),
                   command="python benchmarks/bench_anfis.py", text=bench_anfis.markdown(res))


def section_decisions() -> Section:
    import bench_decisions

    res = bench_decisions.run()
    return Section("Time per decision of the study's laws", bench_decisions.figures(res),
                   command="python benchmarks/run.py --only decisions",
                   text=bench_decisions.markdown(res))


def section_cli() -> Section:
    tsla = ROOT / ".venv" / "bin" / "tsla"
    times = []
    for _ in range(7):
        t = time.perf_counter()
        subprocess.run([str(tsla), "--help"], capture_output=True, check=True)
        times.append(time.perf_counter() - t)
    return Section("CLI start-up", (Figure("`tsla --help` wall time (median of 7)",
                                           statistics.median(times), "s", target=0.5,
                                           target_text="< 0.5 s", lower_is_better=True),))


def section_sweep() -> Section:
    import bench_sweep

    return Section("Sweep", text=bench_sweep.markdown(bench_sweep.run()))


def section_recorder() -> Section:
    import bench_recorder

    res = bench_recorder.run()
    return Section("Recorder", text="```\n" + "\n".join(f"{k}: {v}" for k, v in res.items())
                   + "\n```")


def section_demo(baseline: str | None) -> Section:
    out = Path("/tmp") / f"tsla-bench-demo-{os.getpid()}"
    t = time.perf_counter()
    subprocess.run([str(ROOT / ".venv" / "bin" / "tsla"), "experiment",
                    str(ROOT / "scenarios" / "paper.yaml"), "--out", str(out), "--overwrite"],
                   check=True, cwd=ROOT)
    wall = time.perf_counter() - t
    notes = [f"results in {out}"]
    try:  # where the time goes: the experiment's own stage timings
        stages = json.loads((out / "metrics.json").read_text()).get("timings_s", {})
        notes.append("stages [s] (metrics.json `timings_s`): " + ", ".join(
            f"{k} {v:g}" for k, v in stages.items()))
    except (OSError, ValueError, AttributeError):
        pass
    if baseline:
        cmp = subprocess.run([sys.executable, str(ROOT / "tests" / "tsla_tools" / "experiment" /
                                                  "compare_digest.py"), str(out / "metrics.json"),
                              "--baseline", baseline], capture_output=True, text=True)
        notes.append("response metrics vs the baseline: " + (cmp.stdout.strip().splitlines() or
                                                            ["?"])[-1])
    return Section("make demo", (Figure("`tsla experiment scenarios/paper.yaml` wall time",
                                        wall, "s", DEMO_BEFORE_S, "before this wave",
                                        1.0 / 3.0, "<= 1/3", lower_is_better=True),),
                   tuple(notes), command="make demo")


def section_twohost() -> Section:
    import bench_twohost

    return bench_twohost.section(bench_twohost.run())  # type: ignore[no-any-return]


def section_asused(raw: dict[str, Any] | None) -> Section:
    import bench_asused

    return bench_asused.section(bench_asused.run(raw))  # type: ignore[no-any-return]


# ---------------------------------------------------------------------------- main
def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=str(HERE / "results.md"))
    parser.add_argument("--only", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument("--baseline", help="metrics.json to compare the demo's run with")
    parser.add_argument("--seconds-1khz", type=float, default=60.0)
    args = parser.parse_args()
    sections: list[Section] = []
    raw: dict[str, Any] | None = None

    def guarded(name: str, fn: Callable[[], Section | list[Section]]) -> None:
        print(f"[bench] {name} ...", file=sys.stderr, flush=True)
        t = time.perf_counter()
        try:
            got = fn()
            sections.extend(got if isinstance(got, list) else [got])
        except Exception as exc:  # a failed bench is reported, the others still run
            traceback.print_exc()
            sections.append(Section(f"{name}: failed", notes=(f"{type(exc).__name__}: {exc}",)))
        print(f"[bench] {name} done in {time.perf_counter() - t:.0f} s", file=sys.stderr)

    if "raw" in args.only or "graph" in args.only:
        raw = bench_raw()
        sections.append(section_raw(raw))
    if "graph" in args.only and raw is not None:
        rawd = raw
        import bench_graph as bg

        fig_dir = Path(args.out).resolve().parent / "figures"  # beside --out, nothing else
        guarded("graph", lambda: bg.section(bg.run_all(args.seconds_1khz, fig_dir), rawd))
    for name, fn in (("profile", section_profile), ("flood", section_flood),
                     ("core", section_core), ("anfis", section_anfis), ("cli", section_cli),
                     ("sweep", section_sweep), ("recorder", section_recorder),
                     ("demo", lambda: section_demo(args.baseline)),
                     ("twohost", section_twohost),
                     ("asused", lambda: section_asused(raw)),
                     ("decisions", section_decisions)):
        if name in args.only:
            guarded(name, fn)  # type: ignore[arg-type]
    load = os.getloadavg()
    report = BenchReport(
        machine=(f"{platform.machine()}, {os.cpu_count()} cores, Python "
                 f"{platform.python_version()}; load average at the end {load[0]:.1f}"),
        date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), sections=tuple(sections))
    out = Path(args.out)
    out.write_text(report.markdown())
    out.with_suffix(".json").write_text(json.dumps(report.to_dict(), indent=1))
    print(report.markdown())
    print(f"wrote {out} and {out.with_suffix('.json')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
