"""Where each node's time goes: py-spy samples of every process of a running graph.

``profile(graph, seconds)`` attaches ``py-spy record --nonblocking`` to every node process
at once (the nodes are not paused), then reads the collapsed stacks back and reduces them
to a breakdown per node: the share of CPU samples (idle threads excluded) by category
(rclpy executor machinery, DDS take/publish, message construction, our code, ...) and the
top leaf functions. ``python benchmarks/profile_nodes.py --mode lockstep`` prints it for a
lockstep graph.
"""

from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
PY_SPY = Path(sys.executable).parent / "py-spy"



def _wait_line() -> str:
    """``executors.py:<line>`` of rclpy's blocking ``wait_set.wait`` (samples there are idle)."""
    import rclpy.executors

    src = Path(rclpy.executors.__file__).read_text().splitlines()
    for i, line in enumerate(src, start=1):
        if "wait_set.wait(" in line:
            return f"rclpy/executors.py:{i})"
    return "rclpy/executors.py:?)"


IDLE = "idle (blocked in rcl_wait)"
# (category, substrings of "function (file:line)" frames; the first matching rule wins),
# applied to the innermost frame of each sample
CATEGORIES: tuple[tuple[str, tuple[str, ...]], ...] = (
    (IDLE, (_wait_line(), "time.sleep", "threading.py:3")),
    ("executor: wait set and dispatch", ("rclpy/executors.py", "rclpy/waitable.py",
                                         "rclpy/task.py", "rclpy/guard_condition.py",
                                         "rclpy/signals.py", "rclpy/context.py")),
    ("take / publish (rclpy)", ("rclpy/subscription.py", "rclpy/publisher.py",
                                "rclpy/qos.py", "rclpy/serialization.py")),
    ("timers and clocks", ("rclpy/timer.py", "rclpy/clock.py", "rclpy/time.py")),
    ("message construction", ("/msg/_",)),
    ("logging", ("rclpy/impl/rcutils_logger.py", "logging/")),
    ("numpy", ("numpy/",)),
    ("plant numerics", ("tsla_plant/dynamics.py", "tsla_plant/simulator.py",
                        "tsla_plant/friction.py", "tsla_plant/actuator.py",
                        "tsla_plant/sensors.py")),
    ("control laws", ("tsla_controllers/lqr.py", "tsla_controllers/pid.py",
                      "tsla_controllers/anfis", "tsla_controllers/mpc")),
    ("bag writing", ("tsla_tools/bag/", "mcap/", "zstd")),
    ("node code (tsla_*)", ("tsla_",)),
    ("other python", ("",)),
)


@dataclass(frozen=True)
class NodeProfile:
    """The breakdown of one node: CPU share by category and top leaf functions (busy
    samples only: those blocked in rcl_wait or sleeping are counted as idle)."""

    node: str
    samples: int
    busy_fraction: float
    categories: tuple[tuple[str, float], ...]
    top: tuple[tuple[str, float], ...]

    def to_dict(self) -> dict[str, Any]:
        return {"node": self.node, "samples": self.samples, "busy_fraction": self.busy_fraction,
                "categories": [list(c) for c in self.categories],
                "top": [list(t) for t in self.top]}


def _category(frame: str) -> str:
    for name, keys in CATEGORIES:
        if any(k in frame for k in keys):
            return name
    return "other python"


def parse_collapsed(text: str, node: str, expected: float, top_n: int = 6) -> NodeProfile:
    """Collapsed stacks (``a;b;c COUNT`` per line) -> :class:`NodeProfile`.

    ``expected`` = seconds x sampling rate: the busy fraction is busy samples / expected
    (summed over threads, so it can exceed 1 for a node with two busy threads).
    """
    by_cat: collections.Counter[str] = collections.Counter()
    by_leaf: collections.Counter[str] = collections.Counter()
    total = 0
    for line in text.splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack or not count.isdigit():
            continue
        n = int(count)
        leaf = stack.split(";")[-1]
        cat = _category(leaf)
        if cat == IDLE:
            continue
        by_cat[cat] += n
        short = leaf.replace(str(HERE.parent) + "/", "")
        for marker in ("site-packages/",):
            if marker in short:
                head, _, tail = short.partition("(")
                short = head + "(" + tail.split(marker)[-1]
        by_leaf[short] += n
        total += n
    cats = tuple((c, 100.0 * n / total) for c, n in by_cat.most_common()) if total else ()
    top = tuple((f, 100.0 * n / total) for f, n in by_leaf.most_common(top_n)) if total else ()
    return NodeProfile(node, total, total / expected if expected else 0.0, cats, top)


def profile(graph: Any, seconds: float = 10.0, rate: int = 200) -> list[NodeProfile]:
    """Sample every node of a running :class:`tsla_tools.launch.graph.Graph` at once."""
    out: list[NodeProfile] = []
    with tempfile.TemporaryDirectory() as tmp:
        spies = {}
        for name, proc in graph.procs.items():
            pid = _python_pid(proc.pid)
            path = Path(tmp) / f"{name}.txt"
            spies[name] = (path, subprocess.Popen(
                [str(PY_SPY), "record", "--pid", str(pid), "--duration", str(int(seconds)),
                 "--rate", str(rate), "--nonblocking", "--format", "raw", "-o", str(path)],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for name, (path, spy) in spies.items():
            spy.wait(timeout=seconds + 60)
            text = path.read_text() if path.exists() else ""
            out.append(parse_collapsed(text, name, seconds * rate))
    return out


def _python_pid(pid: int) -> int:
    """The process to sample: the ROS wheels re-exec Python once, in the same process."""
    return pid


def markdown(profiles: list[NodeProfile], title: str) -> list[str]:
    lines = [f"### {title}", "", "| node | busy (share of one core) | where the busy time goes "
             "| top functions |", "|---|---|---|---|"]
    for p in profiles:
        cats = "; ".join(f"{c} {v:.0f} %" for c, v in p.categories[:5])
        top = "; ".join(f"`{f}` {v:.0f} %" for f, v in p.top[:3])
        lines.append(f"| {p.node} | {100 * p.busy_fraction:.0f} % | {cats} | {top} |")
    return [*lines, ""]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep")
    parser.add_argument("--rate-hz", type=float, default=200.0)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(160 + os.getpid() % 40))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import time

    from tsla_tools.launch.graph import Graph, GraphSpec

    with tempfile.TemporaryDirectory() as tmp:
        plant = {"rate_hz": args.rate_hz}
        if args.rate_hz > 500:
            plant["substeps"] = 1
        spec = GraphSpec(mode=args.mode, controllers=["lqr"] if args.mode == "lockstep"
                         else ["lqr", "pid", "pi"], active="lqr",
                         record=f"{tmp}/bag" if args.mode == "lockstep" else None,
                         node_params={"plant": plant}, log_dir=f"{tmp}/logs")
        with Graph(spec) as graph:
            time.sleep(3.0)
            profiles = profile(graph, args.seconds)
    print("\n".join(markdown(profiles, f"{args.mode} at {args.rate_hz:g} Hz")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
