"""``tsla train``: train an ANFIS offline from recorded bags (or CSV) like MATLAB ``anfis``."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from tsla_tools.cli.args import number
from tsla_tools.errors import UsageError
from tsla_tools.training import limits

DESCRIPTION = """\
Train the stage-2 ANFIS of the paper from the stage-1 teacher's recorded commands.

Data: from each BAG, every command on controllers/<teacher>/cmd_force is paired with the
joint_states sample of the same header.stamp (the sample it was computed from); inputs are
the deviation state (x, xdot, phi = theta - pi, phidot), the target is the commanded force
(N). Truncated bags are read up to their last valid chunk (counts are reported). Or --csv
FILE: header row, one sample per row, last column = target.

Draw: a seeded random draw without replacement (numpy default_rng(--seed) permutation):
--train samples train and the next --check distinct samples check. With fewer samples
than --train + --check, all are used, split in the same proportion. --check-csv FILE
checks on that file's rows instead.

Training: MATLAB genfis1 grid partition (--mfs MFs of type --mf per input, all rule
combinations, linear consequents) and anfis hybrid learning (least squares + gradient
descent, initial step 0.01, x1.1 after four error decreases, x0.9 after two alternations).
The model at the minimum checking error is saved (the minimum training error without
checking data), with a learning-curve PNG beside it (<model>_learning.png). A JSON model
carries the training record (the --json object) as its metadata.

Excitation: data that cannot determine the consequents (rank-deficient least squares, as
from an undisturbed run whose states are round-off) are refused unless --force.

Error obtained (%) = 100 * checking RMSE / (max - min of the commanded force over the
training and checking samples); the training RMSE when there are no checking data.
"""


def _span(bounds: tuple[int, int]) -> str:
    return f"{bounds[0]:,} to {bounds[1]:,}"


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``train`` sub-command."""
    p = subparsers.add_parser(
        "train", help="train an ANFIS from recorded bags or CSV (MATLAB anfis semantics)",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bags", nargs="*", metavar="BAG",
                   help="bag directories or .mcap files recorded with the teacher running")
    p.add_argument("-o", "--output", required=True, metavar="MODEL.json",
                   help="model file to write (.json with metadata, or .fis for MATLAB)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing model file (and its learning curve)")
    p.add_argument("--teacher", default="lqr",
                   help="controller whose commands are the targets (default: lqr)")
    p.add_argument("--epochs", type=number(*limits.EPOCHS, integer=True), default=50,
                   help=f"training epochs, {_span(limits.EPOCHS)} (default: 50)")
    p.add_argument("--mfs", type=number(*limits.MFS, integer=True), default=2,
                   help=f"membership functions per input, {_span(limits.MFS)} (default: 2)")
    p.add_argument("--mf", default="gbellmf", choices=["gbellmf", "gaussmf", "trimf"],
                   help="membership-function type (default: gbellmf)")
    p.add_argument("--method", default="hybrid", choices=["hybrid", "backprop"],
                   help="hybrid (least squares + gradient, default) or backprop")
    p.add_argument("--train", type=number(*limits.TRAIN, integer=True), default=500,
                   metavar="N", help=f"training samples to draw, {_span(limits.TRAIN)} "
                                     "(default: 500)")
    p.add_argument("--check", type=number(*limits.CHECK, integer=True), default=91,
                   metavar="N", help=f"checking samples to draw, {_span(limits.CHECK)}, 0 "
                                     "for none (default: 91)")
    p.add_argument("--seed", type=number(*limits.SEED, integer=True), default=0,
                   help=f"seed of the draw, {_span(limits.SEED)} (default: 0)")
    p.add_argument("--csv", metavar="FILE", help="train from this CSV instead of bags")
    p.add_argument("--check-csv", metavar="FILE", help="checking data from this CSV")
    p.add_argument("--no-plot", action="store_true", help="do not write the learning curve")
    p.add_argument("--force", action="store_true",
                   help="train even if the data cannot determine the model (an undisturbed "
                        "run: rank-deficient least squares); the record says so")
    p.add_argument("--json", action="store_true",
                   help="print the training record (schema tsla-training/1: model, "
                        "train_rmse, check_rmse, epochs_run, error_percent, excitation, ...) "
                        "instead of the text summary")
    p.add_argument("-q", "--quiet", action="store_true", help="no per-epoch progress on stderr")
    p.set_defaults(func=run)


def _check_args(args: argparse.Namespace) -> None:
    if bool(args.bags) == bool(args.csv):
        raise UsageError("give either BAG... or --csv FILE (one source of training data)")
    csvs = [b for b in args.bags or () if str(b).lower().endswith(".csv")]
    if csvs:
        raise UsageError(f"{csvs[0]} is a CSV file, not a bag: give it as --csv {csvs[0]}")
    _check_output(Path(args.output), args.overwrite, plot=not args.no_plot)


def _check_output(out: Path, overwrite: bool, plot: bool) -> None:
    """Refuse, before any data is read or any epoch run, a model path that training
    could not write or that would replace a file without ``--overwrite``."""
    from tsla_tools.training.plot import plot_path_for

    if out.suffix.lower() not in (".json", ".fis"):
        raise UsageError(f"-o {str(out)!r}: the model file must end in .json (TS-LA model "
                         "with metadata) or .fis (MATLAB)")
    folder = out.absolute().parent
    while not folder.exists():  # missing folders are created: the first existing one counts
        folder = folder.parent
    if not folder.is_dir():
        raise UsageError(f"-o {out}: {folder} is not a folder: give another path")
    if not os.access(folder, os.W_OK):
        raise UsageError(f"-o {out}: the folder {folder} is not writable: give another path")
    if out.is_dir():
        raise UsageError(f"-o {out} is a folder: give a file name ending in .json or .fis")
    written = [out, *([plot_path_for(out)] if plot else [])]
    existing = [str(p) for p in written if p.exists()]
    if existing and not overwrite:
        raise UsageError(f"{', '.join(existing)} already exists: give --overwrite to replace "
                         "it, or another -o")


def run(args: argparse.Namespace) -> int:
    """Run ``tsla train``; returns the exit code."""
    from tsla_tools.analysis.strict_json import dumps
    from tsla_tools.training import data as training_data
    from tsla_tools.training.trainer import train_from_dataset

    _check_args(args)
    if args.bags:
        training_data.sources_exist(args.bags)
        data = training_data.load_bags(args.bags, teacher=args.teacher)
    else:
        data = training_data.load_csv(args.csv)
    check = training_data.load_csv(args.check_csv) if args.check_csv else None
    for note in data.notes:
        print(f"tsla train: note: {note}", file=sys.stderr)

    def progress(epoch: int, tr: float, ck: float, ss: float) -> None:
        cks = "-" if math.isnan(ck) else f"{ck:.6g}"
        print(f"epoch {epoch:4d}/{args.epochs}  train RMSE {tr:.6g}  check RMSE {cks}  "
              f"step size {ss:.4g}", file=sys.stderr, flush=True)

    s = train_from_dataset(
        data, args.output, epochs=args.epochs, n_mfs=args.mfs, mf=args.mf,
        n_train=args.train, n_check=args.check, seed=args.seed, check_data=check,
        method=args.method, teacher=args.teacher if args.bags else None, force=args.force,
        plot=not args.no_plot, progress=None if args.quiet else progress)
    for note in s.notes[len(data.notes):]:
        print(f"tsla train: note: {note}", file=sys.stderr)
    if args.json:
        print(dumps(s.to_dict(), indent=None))
        return 0
    src = (f"{len(s.sources)} bag(s)" if s.source_kind == "bag" else s.sources[0].path)
    print(f"ANFIS: {s.inputs} inputs ({', '.join(s.input_names)}), {s.n_mfs} {s.mf} each, "
          f"{s.rules} rules, {s.epochs_run} epochs, {s.method} ({s.training_seconds:.2f} s)")
    print(f"data: {s.n_available} samples from {src}; training {s.n_train}, "
          f"checking {s.n_check} (seeded random draw, seed {s.seed})")
    exc = s.excitation
    print(f"excitation: least-squares rank {exc.rank} of {exc.parameters} consequent "
          f"parameters, condition {exc.condition:.3g}")
    line = f"training RMSE {s.best_train_rmse:.6g} (min, epoch {s.best_train_epoch})"
    if s.best_check_rmse is not None:
        line += f"; checking RMSE {s.best_check_rmse:.6g} (min, epoch {s.best_epoch})"
    print(line)
    lo, hi = s.force_range
    print(f"error obtained: {s.error_percent:.4g} % = 100 * {s.error_basis} RMSE / "
          f"range of the target [{lo:.4g}, {hi:.4g}]")
    print(f"model: {s.model}")
    if s.learning_curve is not None:
        print(f"learning curve: {s.learning_curve}")
    return 0
