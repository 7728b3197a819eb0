"""``tsla sweep SPEC.yaml --out DIR``: stability regions over many plants (batched core).

Heavy modules (numpy, the sweep package, Dask) are imported inside the handler only.
"""

from __future__ import annotations

import argparse
import shlex
import sys

DESCRIPTION = """\
Run a grid or seeded Monte Carlo sweep over plant, actuator, delay or disturbance
parameters for the chosen controllers (designed or trained on the nominal plant), on the
batched offline core, and write DIR/cases.parquet (or .csv) with one row per case and
controller (verdict, settling time, peak |phi|, peak |x|, effort), DIR/summary.json and
DIR/figures/ (a stability-region map with its boundary for each pair of swept parameters
and controller, and the stable fraction of each controller). Chunks run in one process per
core, or on a Dask cluster with --scheduler. Finished chunks survive an interruption:
--resume continues from them. See scenarios/sweep_mass_length.yaml."""


def _confirm(n_runs: str) -> bool:
    if not sys.stdin.isatty():
        return False
    answer = input(f"{n_runs}. Run it? [y/N] ").strip().lower()
    return answer in ("y", "yes")


def run(args: argparse.Namespace) -> int:
    from tsla_tools.sweep import SweepTooLargeError, load_spec, run_sweep

    spec = load_spec(args.spec)
    if args.controllers:
        spec = spec.with_controllers([c.strip() for c in args.controllers.split(",") if c])
    if args.workers is not None and args.workers < 1:
        from tsla_tools.errors import UsageError

        raise UsageError(f"--workers {args.workers} is invalid: give a number >= 1")
    kwargs = dict(anfis=args.anfis, scheduler=args.scheduler, workers=args.workers,
                  resume=args.resume, overwrite=args.overwrite, figures=not args.no_figures)
    try:
        try:
            result = run_sweep(spec, args.out, yes=args.yes, **kwargs)
        except SweepTooLargeError as exc:
            if not _confirm(str(exc).split(": confirm")[0]):
                raise
            result = run_sweep(spec, args.out, yes=True, **kwargs)
    except KeyboardInterrupt:
        again = " ".join(shlex.quote(a) for a in ["tsla", "sweep", args.spec, "--out", args.out,
                                                   "--resume"])
        print(f"\ntsla sweep: interrupted; the finished chunks are kept in {args.out}/chunks. "
              f"Continue with: {again}", file=sys.stderr)
        return 130
    s = result.summary
    print(f"sweep {s.name}: {s.n_cases} cases x {len(s.controllers)} controllers = "
          f"{s.n_runs} runs ({s.chunks_resumed} of {s.chunks} chunks resumed), "
          f"{s.elapsed_s:.1f} s, {s.runs_per_s:,.0f} runs/s, {s.scheduler}")
    print(s.markdown(), end="")
    print(f"table: {args.out}/{s.files.get('cases')}; summary: {args.out}/summary.json")
    for f in s.files.get("figures", []):
        print(f"figure: {args.out}/{f}")
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("sweep", help="stability regions: a grid / Monte Carlo sweep of plants "
                       "on the batched core", description=DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", help="sweep file (e.g. scenarios/sweep_mass_length.yaml)")
    p.add_argument("--out", required=True, help="output directory (created)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run the chunks on this Dask scheduler instead of local processes")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted sweep in --out from its finished chunks")
    p.add_argument("--overwrite", action="store_true", help="replace a previous sweep in --out")
    p.add_argument("--yes", action="store_true",
                   help="run a sweep larger than its confirm_above size without asking")
    p.add_argument("--anfis", metavar="MODEL", help="trained ANFIS model (JSON or .fis) for "
                   "the anfis controller")
    p.add_argument("--controllers", metavar="A,B",
                   help="override the file's controllers (comma-separated names)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.set_defaults(func=run)
