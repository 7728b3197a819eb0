"""``tsla teacher``: the teacher study (a registered controller, by default the constrained
MPC, as stage 1; an ANFIS as its stand-in)."""

from __future__ import annotations

import argparse
from pathlib import Path

DESCRIPTION = """\
Stage 1 records each teacher of the scenario (teachers[i].controller: any registered
controller, a plugin too; default the constrained MPC: OSQP, amplifier voltage and track
limits) over its initial conditions and knocks, on lockstep graphs (or --offline on the
offline loop, the graph's code path). Stage 2 trains an ANFIS on those bags (tsla train
... --teacher NAME). Then comparison.controllers (default the LQR), the teacher and the
ANFIS are compared under the dc_motor actuator at each teacher's v_max: regions of
attraction along phi and x, the largest knock, the quadratic cost, and the compute time
against a 1 ms tick. The scenario's optional stages follow (scenario sections regions,
timing, realtime, swingup: every controller's regions of attraction as tsla roa measures
them, its time per decision, the student in the realtime graph, a swing-up from hanging).
Writes DIR/study.json, DIR/teacher.md (a report section) and DIR/figures/teacher_*.png.
"""


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``teacher`` sub-command."""
    p = subparsers.add_parser(
        "teacher", help="a registered controller (default MPC) as the stage-1 teacher, ANFIS "
        "as its fast stand-in (study)",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", metavar="SCENARIO", help="e.g. scenarios/mpc_teacher.yaml")
    p.add_argument("--out", required=True, metavar="DIR", help="results directory")
    p.add_argument("--offline", action="store_true",
                   help="record stage 1 on the offline loop instead of lockstep graphs")
    p.add_argument("--reuse-stage1", action="store_true",
                   help="keep DIR's complete stage-1 bags and record only the missing ones "
                        "(resumes an interrupted run)")
    p.add_argument("--overwrite", action="store_true", help="clear a non-empty DIR first")
    p.add_argument("--no-realtime", action="store_true",
                   help="skip the scenario's realtime stage (the student in a realtime ROS "
                        "graph), with one line")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``tsla teacher``; returns the exit code."""
    from tsla_tools.teacher.scenario import load_scenario
    from tsla_tools.teacher.study import prepare_out, run_study

    scenario = load_scenario(args.scenario)
    out = Path(args.out)
    prepare_out(out, args.overwrite, args.reuse_stage1)
    rec = run_study(scenario, out, stage1="offline" if args.offline else "graph",
                    reuse_stage1=args.reuse_stage1, realtime=not args.no_realtime)
    phases = ", ".join(f"{k} {v:.0f} s" for k, v in rec.phases.items())
    print(f"study: {out / 'study.json'}; section: {out / 'teacher.md'}; {phases}")
    return 0
