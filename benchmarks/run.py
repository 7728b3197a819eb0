"""TS-LA benchmarks: `make bench` writes their figures to benchmarks/results.md.

Medians over repeats, and ratios measured in the same run. Timing lives here, never in
the test suite's assertions.

- core: offline plant ticks per second (RK4, 5 sub-steps), LQR / PID / ANFIS compute cost
  per sample, and ANFIS training time for the paper's configuration;
- graph: lockstep loop rate (ticks per second of wall time) and realtime achieved rate,
  control latency (sample published -> command back at the plant) and deadline misses;
- recorder: sustained message rates with no drops, bytes per minute (bench_recorder.py).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


def _median_time(fn: Any, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def bench_core() -> dict[str, Any]:
    from tsla_controllers.anfis import train_anfis
    from tsla_controllers.anfis_controller import AnfisController
    from tsla_controllers.lqr import LqrController
    from tsla_controllers.pid import PidController
    from tsla_plant import integrate

    ticks = 2000
    t_plant = _median_time(lambda: integrate(ticks / 200, initial_state=[0, 0, 3.0, 0]))
    rng = np.random.default_rng(0)
    X = rng.normal(size=(591, 4)) * [0.05, 0.2, 0.05, 0.3]
    K = np.array([-34.641, -20.726, 67.034, 13.088])
    y = -X @ K + 0.01 * rng.normal(size=591)
    t_train = _median_time(lambda: train_anfis(X[:500], y[:500], epochs=50,
                                               check=(X[500:], y[500:])), repeats=3)
    model = train_anfis(X[:500], y[:500], epochs=5).model
    laws = {"lqr": LqrController(), "pid": PidController(), "anfis": AnfisController(model)}
    per_sample = {}
    for name, law in laws.items():
        states = [X[i % 500] for i in range(5000)]

        def loop(law: Any = law, states: list[Any] = states) -> None:
            for k, s in enumerate(states):
                law.compute(k * 0.005, s)

        per_sample[name] = _median_time(loop) / 5000
    return {"plant_ticks_per_s": ticks / t_plant, "plant_realtime_factor": ticks / 200 / t_plant,
            "train_paper_config_s": t_train,
            "compute_us": {k: 1e6 * v for k, v in per_sample.items()},
            "anfis_over_lqr": per_sample["anfis"] / per_sample["lqr"]}


def bench_graph() -> dict[str, Any]:
    import rclpy
    from graph_probe import lockstep_rate, realtime_figures

    rclpy.init()
    try:
        return {"lockstep": lockstep_rate(), "realtime": realtime_figures()}
    finally:
        rclpy.try_shutdown()


def write(results: dict[str, Any], out: Path) -> None:
    core, graph, rec = results["core"], results["graph"], results.get("recorder", {})
    lines = [
        "# TS-LA benchmark results",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. "
        "Produced by `make bench` (benchmarks/run.py); medians of repeated runs.",
        "",
        "## Core (offline, no ROS)",
        "",
        "| figure | value |",
        "|---|---|",
        f"| plant ticks per second (RK4, 5 sub-steps, 200 Hz) | {core['plant_ticks_per_s']:,.0f} |",
        f"| offline speed vs real time | {core['plant_realtime_factor']:.1f}x |",
        f"| ANFIS training, paper config (4 in, 2 gbellmf, 16 rules, 50 epochs, 500/91) | "
        f"{core['train_paper_config_s']:.3f} s |",
    ]
    for name, us in core["compute_us"].items():
        lines.append(f"| {name} compute per sample | {us:.2f} us |")
    lines += [f"| ANFIS / LQR cost ratio (same run) | {core['anfis_over_lqr']:.1f}x |", "",
              "## Graph (real nodes over DDS on localhost)", "",
              "| figure | value |", "|---|---|"]
    ls, rt = graph["lockstep"], graph["realtime"]
    lines += [
        f"| lockstep loop rate (plant, lqr, mux, disturbance, recorder) | "
        f"{ls['ticks_per_s']:.0f} ticks/s = {ls['ticks_per_s'] / 200:.2f}x real time |",
        f"| realtime achieved rate (target 200 Hz) | {rt['rate_hz_achieved']} Hz |",
        f"| realtime control latency median / p99 / max | {rt['latency_ms_median']} / "
        f"{rt['latency_ms_p99']} / {rt['latency_ms_max']} ms |",
        f"| realtime deadline misses over the window | {rt['deadline_misses']} |",
    ]
    if rec:
        lines += ["", "## Recorder", "", "```", *[f"{k}: {v}" for k, v in rec.items()], "```"]
    out.write_text("\n".join(lines) + "\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(HERE / "results.md"))
    parser.add_argument("--skip-recorder", action="store_true")
    args = parser.parse_args()
    results: dict[str, Any] = {"core": bench_core()}
    print("core:", results["core"], flush=True)
    results["graph"] = bench_graph()
    print("graph:", results["graph"], flush=True)
    if not args.skip_recorder:
        import bench_recorder

        results["recorder"] = bench_recorder.run()
    write(results, Path(args.out))
    print(f"wrote {args.out}")
    return 0 if all(math.isfinite(v) for v in results["core"]["compute_us"].values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
