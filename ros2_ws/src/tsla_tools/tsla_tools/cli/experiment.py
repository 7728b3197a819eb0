"""``tsla experiment SCENARIO --out DIR``: the paper's two stages and tests, and the report."""

from __future__ import annotations

import argparse
import shlex
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from types import FrameType

from tsla_tools.cli.args import number

MAX_JOBS = 16
"""Most graph runs side by side (each a worker process, a graph of five more and a ROS
domain: beyond 101 workers the domains would repeat)."""

DESCRIPTION = """\
Run the paper end to end on the ROS graph (lockstep, deterministic): stage 1 (the LQR
drives the loop and is recorded), stage 2 (the ANFIS is trained from those bags), the
tests of every controller, then what the scenario adds beyond the paper (the tests on
other hardware profiles, the robustness study, the stability-region sweep, the
animations), then metrics.json, report.md and the figures. The scenario is validated
completely first: every problem is listed with its key path (exit code 2) and nothing is
created or started.

Ctrl-C (SIGINT) or SIGTERM stops the graph runs under way in order (the recorder first,
so their bags are complete, only shorter), runs nothing more, and says what it stopped and
whether every bag in DIR is complete; the exit status is 130 (SIGINT) or 143 (SIGTERM).
Run again with --overwrite.
"""


class Stop:
    """SIGINT and SIGTERM stop the experiment in order: the first raises
    ``KeyboardInterrupt`` in the main thread (the runs under way stop their graphs, the
    pool signals its workers'), later ones wait for that stop. The progress lines it
    passes on say where the experiment was."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.stage = ""
        self.started: list[str] = []
        self.ended: set[str] = set()
        self.previous: dict[int, Callable[[int, FrameType | None], object] | int | None] = {}

    def __enter__(self) -> Stop:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self.previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)

    def _on_signal(self, signum: int, _frame: object) -> None:
        if self.signum is None:
            self.signum = signum
            print(f"\n{signal.Signals(signum).name}: stopping the runs under way in order "
                  "(the recorder first)", file=sys.stderr, flush=True)
            raise KeyboardInterrupt
        print(f"{signal.Signals(signum).name}: still stopping", file=sys.stderr, flush=True)

    def progress(self, msg: str) -> None:
        from tsla_tools.experiment.lockstep import stderr_progress

        text = msg.strip()
        if text.startswith("["):
            self.stage = text
        elif text.startswith("starting "):
            self.started.append(text[len("starting "):])
        elif text.startswith("run ") and ": " in text:
            self.ended.add(text.split(": ")[1])
        elif text.startswith("stopping runs under way: "):
            self.started += text[len("stopping runs under way: "):].split(", ")
        stderr_progress(msg)

    def report(self, out: Path) -> tuple[int, str]:
        """The exit status (128 + the signal) and the line saying what was stopped."""
        assert self.signum is not None
        cut = [r for r in dict.fromkeys(self.started) if r not in self.ended]
        bags, broken = bag_check(out)
        where = f" in {self.stage}" if self.stage else " before the first stage"
        line = (f"tsla experiment: {signal.Signals(self.signum).name}: stopped{where}"
                + (f"; cut short: {', '.join(cut)}" if cut else "")
                + (f"; {len(bags)} bag(s) in {out}, each complete (summary and "
                   "metadata.yaml)" if not broken else
                   f"; INCOMPLETE bag(s): {', '.join(broken)}")
                + "; not written: metrics.json, report.md (run again with --overwrite)")
        return 128 + self.signum, line


def bag_check(out: Path) -> tuple[list[str], list[str]]:
    """The bag folders under ``out``, and those that are not complete (no metadata.yaml,
    or an MCAP file without its summary), relative to ``out``."""
    from mcap.reader import make_reader

    bags, broken = [], []
    for meta_dir in sorted({p.parent for p in out.rglob("*.mcap")}):
        name = meta_dir.relative_to(out).as_posix()
        bags.append(name)
        ok = (meta_dir / "metadata.yaml").is_file()
        for f in meta_dir.glob("*.mcap"):
            try:
                with open(f, "rb") as fh:
                    ok = ok and make_reader(fh).get_summary() is not None
            except Exception:  # any failure to read the footer: not complete
                ok = False
        if not ok:
            broken.append(name)
    return bags, broken


def run(args: argparse.Namespace) -> int:
    from tsla_tools.experiment.pool import default_jobs
    from tsla_tools.experiment.runner import run_experiment
    from tsla_tools.experiment.teacher_stage import TeacherStage

    command = "tsla " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else None
    extra = (() if args.teacher is None else
             (TeacherStage.load(args.teacher, "offline" if args.teacher_offline else "graph"),))
    with Stop() as stop:
        try:
            run_experiment(args.scenario, args.out, overwrite=args.overwrite,
                           robustness=False if args.no_robustness else None,
                           sweep=False if args.no_sweep else None, command=command,
                           extra_stages=extra, compose=not args.separate_processes,
                           jobs=default_jobs() if args.jobs is None else args.jobs,
                           progress=stop.progress)
        except BaseException:
            if stop.signum is None:
                raise
            # whatever the signal interrupted (rclpy may wrap it in another exception),
            # the runs under way were stopped by their finally clauses: say what
            code, line = stop.report(Path(args.out).resolve())
            print(line, file=sys.stderr, flush=True)
            return code
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("experiment", help="run the paper's experiments on the graph; write "
                       "the report", description=DESCRIPTION)
    p.add_argument("scenario", help="scenario YAML (e.g. scenarios/paper.yaml, or 'paper'); "
                   "validated completely before anything runs")
    p.add_argument("--out", required=True, help="results directory (created)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a previous experiment in --out")
    p.add_argument("--no-robustness", action="store_true", help="skip the robustness study")
    p.add_argument("--no-sweep", action="store_true", help="skip the scenario's sweep")
    p.add_argument("--teacher", metavar="SCENARIO", default=None,
                   help="also run the MPC-teacher study (e.g. scenarios/mpc_teacher.yaml) "
                        "into DIR/teacher and put its section and figures in the report")
    p.add_argument("--teacher-offline", action="store_true",
                   help="record the teacher's stage 1 on the offline loop (the graph's code "
                        "path) instead of lockstep graphs: minutes instead of ~15 min")
    p.add_argument("--separate-processes", action="store_true",
                   help="run every node of each graph run in its own process (as `ros2 run` "
                        "would) instead of the loop's nodes composed in one: the same "
                        "samples, several times slower")
    p.add_argument("--jobs", type=number(1, MAX_JOBS, integer=True), default=None, metavar="N",
                   help="graph runs side by side, each worker's graphs on a ROS domain of "
                        "its own: the ids after ROS_DOMAIN_ID, or those of "
                        "TSLA_EXPERIMENT_DOMAINS (e.g. 30,31,32); the same samples as one at "
                        "a time (default: one more than the cores, at most 3; 1: one at a "
                        f"time on ROS_DOMAIN_ID; at most {MAX_JOBS})")
    p.set_defaults(func=run)
