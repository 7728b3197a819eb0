"""``tsla experiment SCENARIO --out DIR``: the paper's two stages and tests, and the report."""

from __future__ import annotations

import argparse
import shlex
import sys

DESCRIPTION = """\
Run the paper end to end on the ROS graph (lockstep, deterministic): stage 1 (the LQR
drives the loop and is recorded), stage 2 (the ANFIS is trained from those bags), the
tests of every controller, then what the scenario adds beyond the paper (the tests on
other hardware profiles, the robustness study, the stability-region sweep, the
animations), then metrics.json, report.md and the figures. The scenario is validated
completely first: every problem is listed with its key path (exit code 2) and nothing is
created or started.
"""


def run(args: argparse.Namespace) -> int:
    from tsla_tools.experiment.pool import default_jobs
    from tsla_tools.experiment.runner import run_experiment
    from tsla_tools.experiment.teacher_stage import TeacherStage

    command = "tsla " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else None
    extra = (() if args.teacher is None else
             (TeacherStage.load(args.teacher, "offline" if args.teacher_offline else "graph"),))
    run_experiment(args.scenario, args.out, overwrite=args.overwrite,
                   robustness=False if args.no_robustness else None,
                   sweep=False if args.no_sweep else None, command=command,
                   extra_stages=extra, compose=not args.separate_processes,
                   jobs=default_jobs() if args.jobs is None else args.jobs)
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
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="graph runs side by side, each worker's graphs on a ROS domain of "
                        "its own: the ids after ROS_DOMAIN_ID, or those of "
                        "TSLA_EXPERIMENT_DOMAINS (e.g. 30,31,32); the same samples as one at "
                        "a time (default: one more than the cores, at most 3; 1: one at a "
                        "time on ROS_DOMAIN_ID)")
    p.set_defaults(func=run)
