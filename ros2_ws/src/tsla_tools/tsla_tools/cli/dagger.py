"""``tsla dagger --iterations N --out DIR [--starts ...]``: an ANFIS student of a registered
teacher (default the NMPC) by data aggregation on the offline core.

Heavy modules (numpy, the plant, the laws, CasADi) are imported inside the handler only.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from tsla_tools.cli.args import number

if TYPE_CHECKING:
    from tsla_msgs_py.formats import ParamValues
    from tsla_tools.teacher.dagger import DaggerConfig
    from tsla_tools.teacher.dagger_runs import Start

PRESET_NAMES = {
    "swing": "the NMPC at track_margin 0.35 m (it swings the pole through above ~13 deg "
             "from rest), starts from rest every 2 to 36 deg and at +-1.5 rad/s, one "
             "student-driven iteration at mix 0.5, 80 epochs on up to 65000 samples, the "
             "better student on a screen from rest at 0.5..30 deg",
}
"""The presets of :data:`tsla_tools.teacher.dagger.PRESETS`, named here so that --help needs
no import of the loop (a test checks that both name the same)."""

HELP = "an ANFIS student of a teacher (default NMPC) by data aggregation (DAgger), offline"
DESCRIPTION = """\
Data aggregation (DAgger, Ross et al. 2011) on the offline core with the plant of
`tsla roa` (IP02 dc_motor actuator at +-v_max, back-EMF, the track limit and its end stops).
Iteration 0 records the teacher's own runs from every start; each later iteration lets the
previous student drive from every start, the teacher labels every state it visits
(warm-started along the trajectory), the labelled states are aggregated and the student is
trained again with the trainer of `tsla train`. Writes DIR/iter_NN/<start>/ (a rosbag2 MCAP
bag per run: joint_states and controllers/<teacher>/cmd_force, the teacher's labels),
DIR/iter_NN/student.json, DIR/student.json (the last student; `tsla roa --controllers anfis
--set anfis:model=DIR/student.json` measures it) and DIR/dagger.json; progress on stderr."""


def _starts(text: str) -> tuple[Start, ...]:
    import math

    from tsla_tools.errors import UsageError
    from tsla_tools.teacher.dagger_runs import Start

    out = []
    for item in (t.strip() for t in text.split(",")):
        if not item:
            continue
        deg, _, rate = item.partition(":")
        try:
            out.append(Start(math.radians(float(deg)), float(rate) if rate else 0.0))
        except ValueError:
            raise UsageError(f"--starts item {item!r}: give PHI0_DEG[:PHIDOT0_RADPS], e.g. "
                             "24 or 20:-1.5") from None
    if not out or not all(math.isfinite(s.phi0) and math.isfinite(s.phidot0) for s in out):
        raise UsageError(f"--starts {text!r}: give finite PHI0_DEG[:PHIDOT0_RADPS] items, "
                         "comma-separated")
    return tuple(out)


def _options(items: list[str]) -> ParamValues:
    import yaml

    from tsla_tools.errors import UsageError

    out: ParamValues = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not (key and eq):
            raise UsageError(f"--set {item!r}: give PARAM=VALUE, e.g. horizon=60")
        out[key] = yaml.safe_load(value)
    return out


def _screen(text: str) -> tuple[float, ...]:
    """``MAX_DEG[:STEP_DEG]`` -> ``phi_0`` = STEP, 2 STEP, ... MAX [rad] (STEP 0.5 deg);
    ``0``: no screen."""
    from tsla_tools.errors import UsageError

    top, _, step = text.partition(":")
    try:
        hi, dx = float(top), float(step) if step else 0.5
    except ValueError:
        raise UsageError(f"--screen {text!r}: give MAX_DEG[:STEP_DEG], e.g. 30:0.5") from None
    if hi == 0:
        return ()
    if not (0 < hi < 180 and 0 < dx <= hi and hi / dx <= 10_000):
        raise UsageError(f"--screen {text!r}: give 0 < MAX_DEG < 180 and 0 < STEP_DEG <= "
                         "MAX_DEG (at most 10000 angles), e.g. 30:0.5; 0: no screen")
    from tsla_tools.teacher.dagger import every

    return every(dx, hi)


def _config(args: argparse.Namespace) -> DaggerConfig:
    """The preset's setup (``--preset``; else the defaults) with every option given on the
    command line in its place (``--set`` adds to the preset's teacher parameters)."""
    from dataclasses import replace

    from tsla_tools.teacher import dagger

    base = dagger.PRESETS[args.preset] if args.preset else dagger.DaggerConfig()
    a = args
    return replace(
        base, starts=_starts(a.starts) if a.starts else base.starts,
        iterations=base.iterations if a.iterations is None else a.iterations,
        teacher=base.teacher if a.teacher is None else a.teacher,
        teacher_options={**base.teacher_options, **_options(a.set or [])},
        plant=replace(base.plant,
                      v_max=base.plant.v_max if a.v_max is None else a.v_max,
                      rate_hz=base.plant.rate_hz if a.rate_hz is None else a.rate_hz,
                      hardware=base.plant.hardware if a.hardware is None else a.hardware),
        label_every=base.label_every if a.label_every is None else a.label_every,
        duration=base.duration if a.duration is None else a.duration,
        input_map=base.input_map if a.inputs is None else a.inputs,
        mfs=base.mfs if a.mfs is None else a.mfs, mf=base.mf if a.mf is None else a.mf,
        epochs=base.epochs if a.epochs is None else a.epochs,
        max_train=base.max_train if a.max_train is None else a.max_train,
        mirror=base.mirror and not a.no_mirror, mix=base.mix if a.mix is None else a.mix,
        seed=base.seed if a.seed is None else a.seed,
        jobs=base.jobs if a.jobs is None else a.jobs,
        screen=base.screen if a.screen is None else _screen(a.screen))


def run(args: argparse.Namespace) -> int:
    """Run ``tsla dagger``; returns the exit code."""
    from pathlib import Path

    from tsla_tools import outdir
    from tsla_tools.analysis.roa.core import law_factory
    from tsla_tools.teacher.dagger import MARKER, run_dagger

    cfg = _config(args)
    law_factory(cfg.teacher, cfg.plant, cfg.teacher_options)  # refuse a bad teacher now
    out = Path(args.out)
    if args.previous:
        from tsla_tools.teacher.dagger import previous_result

        previous_result(Path(args.previous))  # refuse a folder that is not one, now
    outdir.claim(out, MARKER, "tsla dagger", args.overwrite)

    def progress(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    rec = run_dagger(cfg, out, progress, Path(args.previous) if args.previous else None)
    for it in rec.iterations:
        print(f"iteration {it.index}: {it.driver} recovered {it.recovered}/{len(it.runs)}; "
              f"{it.new_samples} new, {it.total_samples} aggregated labelled states; "
              f"RMSE train {it.train_rmse:.4f} N, check {it.check_rmse:.4f} N")
    print(f"student: {rec.student}; record: {out / 'dagger.json'}")
    return 0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``dagger`` sub-command."""
    p = subparsers.add_parser("dagger", help=HELP, description=DESCRIPTION,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, metavar="DIR", help="results directory")
    p.add_argument("--preset", choices=sorted(PRESET_NAMES), help="a recorded recipe (its "
                   "starts, iterations, teacher parameters and mixing; the options below "
                   "override it, --set adds to its teacher parameters): "
                   + "; ".join(f"{k}: {v}" for k, v in sorted(PRESET_NAMES.items())))
    p.add_argument("--iterations", type=number(0, 100, integer=True),
                   help="student-driven iterations after the teacher's (default: 3)")
    p.add_argument("--starts", help="PHI0_DEG[:PHIDOT0_RADPS], comma-separated (default: "
                   "from rest at 2..38 deg every 4, and 10, 20, 30 deg at +-1.5 rad/s)")
    p.add_argument("--teacher", help="registered controller that labels "
                   "(default: nmpc)")
    p.add_argument("--set", action="append", metavar="PARAM=VALUE",
                   help="a parameter of the teacher (repeatable), e.g. horizon=60")
    p.add_argument("--v-max", type=number(0.0, 1e3, low_open=True, unit="V"),
                   help="amplifier limit [V] (default: 5)")
    p.add_argument("--rate-hz", type=number(0.0, 10_000.0, low_open=True, unit="Hz"),
                   help="control rate of every run [Hz] (default: 200)")
    p.add_argument("--hardware", choices=["ideal", "ip02"],
                   help="the plant's hardware profile (ip02: encoders, filtered velocities, "
                   "DAC, a tick of command delay, dry friction; the teacher labels the "
                   "measured state the student sees; default: ideal)")
    p.add_argument("--label-every", type=number(1, 1000, integer=True),
                   help="label student-driven runs at every N-th tick only (N times less "
                   "teacher time, e.g. 5 at 1 kHz; default: 1)")
    p.add_argument("--duration", type=number(0.0, 600.0, low_open=True, unit="s"),
                   help="length of every run [s] (default: 4)")
    p.add_argument("--inputs", choices=["trig", "state"],
                   help="the student's inputs: trig = x, xdot, sin phi, cos phi, phidot "
                   "(default); state = x, xdot, phi, phidot")
    p.add_argument("--mfs", type=number(2, 5, integer=True),
                   help="membership functions per input (default: 2)")
    p.add_argument("--mf", choices=["gbellmf", "gaussmf", "trimf"],
                   help="membership-function type (default: gbellmf)")
    p.add_argument("--epochs", type=number(1, 10_000, integer=True),
                   help="training epochs per iteration (default: 40)")
    p.add_argument("--max-train", type=number(1, 10_000_000, integer=True),
                   help="training samples drawn from the aggregate at most (default: 20000)")
    p.add_argument("--no-mirror", action="store_true",
                   help="do not double the aggregate by the plant's symmetry")
    p.add_argument("--mix", type=number(0.0, 0.99),
                   help="iteration i >= 1 applies the teacher's command at a tick with "
                   "probability mix**i (Ross et al.'s beta_i; default 0: the student alone)")
    p.add_argument("--seed", type=number(0, 2**32 - 1, integer=True),
                   help="seed of the training draw (default: 0)")
    p.add_argument("--jobs", type=number(1, 64, integer=True),
                   help="runs in parallel processes (default: 1)")
    p.add_argument("--screen", metavar="MAX_DEG[:STEP_DEG]", help="try every iteration's "
                   "student from rest at STEP, 2 STEP, ... MAX deg, both signs (tsla roa's "
                   "criterion), and make the one that loses the fewest DIR/student.json "
                   "(default step 0.5 deg; default: no screen, the last iteration's)")
    p.add_argument("--previous", metavar="DIR", help="continue an earlier tsla dagger "
                   "result: its bags start the aggregate, its student drives iteration 1")
    p.add_argument("--overwrite", action="store_true",
                   help="replace DIR's previous tsla dagger result")
    p.set_defaults(func=run)
