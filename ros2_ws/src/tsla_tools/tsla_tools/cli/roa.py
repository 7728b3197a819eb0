"""``tsla roa --controllers NAMES --v-max 5,10 --out DIR``: regions of attraction;
``tsla roa certify --controller NAME --phi-max DEG --phidot-max RADPS --n N --out DIR``: a
sampled certificate of a claimed region.

Heavy modules (numpy, the plant, the laws) are imported inside the handler only.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING

from tsla_tools.cli.args import number

if TYPE_CHECKING:
    from tsla_msgs_py.formats import ParamValues
    from tsla_tools.analysis.roa.core import Criterion, RoaPlant

HELP = "regions of attraction of registered controllers on the offline core (phi0 from rest, map)"
DESCRIPTION = """\
For each named registered controller at each amplifier limit: the largest phi0 from rest
that it recovers (bisection), and a 2-D map over (phi0, phidot0), on the offline core with
the IP02 DC-motor actuator (amplifier +-v_max, back-EMF), the track limit (a trip ends the
trial) and the track's end stops (default: 5 cm beyond the track limit, where the cart
stops dead); the laws see the exact state, or with --hardware ip02 the profile's encoders,
filtered velocities, DAC, command delay and friction act. Recovered: no trip, no end
stop, and over the last settle window |phi| (from the nearest upright: a swing-through
counts) and |x| within their bands. Writes
DIR/roa.json, DIR/roa.md and DIR/roa_map_<v>V.png; progress on stderr. --merge combines
earlier records (measured with the same criterion) into DIR. `tsla roa certify --help`:
a sampled certificate (success fraction and its Hoeffding bound) of a claimed region."""

CERTIFY_HELP = "sampled certificate of a claimed region (success fraction, Hoeffding bound)"
CERTIFY_DESCRIPTION = """\
Draws N starts uniformly from the claimed region |phi0| <= phi_max, |phidot0| <= phidot_max
(cart at rest at x = 0; seeded), runs each on the offline core with the plant and the
success criterion of `tsla roa`, and reports the recovered fraction p_hat and its one-sided
Hoeffding lower bound p_hat - sqrt(ln(1/delta) / (2 N)): with probability >= 1 - delta over
the draw, at least that fraction of the region is recovered. Writes DIR/certificate.json,
DIR/certificate.md and DIR/certificate.png (recovered and lost starts over the region);
progress on stderr."""


def _names(text: str) -> list[str]:
    from tsla_controllers import registry
    from tsla_tools.errors import UsageError

    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise UsageError("--controllers is empty: name at least one registered controller "
                         f"({', '.join(registry.names())})")
    for n in names:
        if not registry.known(n):
            close = registry.nearest(n)
            hint = f" (did you mean {close!r}?)" if close else ""
            raise UsageError(f"--controllers: {n!r} is not a registered controller{hint}; "
                             f"known: {', '.join(registry.names())}")
    if len(set(names)) != len(names):
        raise UsageError(f"--controllers {text!r} names a controller twice: give each once")
    return names


def _volts(text: str) -> list[float]:
    from tsla_tools.errors import UsageError

    try:
        out = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UsageError(f"--v-max {text!r}: give comma-separated volts, e.g. 5,10") from None
    if not out or not all(0 < v < 1e3 for v in out):
        raise UsageError(f"--v-max {text!r}: give volts in (0, 1000), e.g. 5,10")
    return out


def _options(items: list[str], names: list[str]) -> dict[str, ParamValues]:
    import yaml

    from tsla_tools.errors import UsageError

    out: dict[str, ParamValues] = {}
    for item in items:
        who, _, rest = item.partition(":")
        key, eq, value = rest.partition("=")
        if not (who and key and eq):
            raise UsageError(f"--set {item!r}: give NAME:PARAM=VALUE, e.g. nmpc:horizon=60")
        if who not in names:
            raise UsageError(f"--set {item!r}: {who!r} is not among --controllers "
                             f"({','.join(names)})")
        out.setdefault(who, {})[key] = yaml.safe_load(value)
    return out


def _plant(args: argparse.Namespace) -> RoaPlant:
    from tsla_tools.analysis.roa.core import RoaPlant

    end = math.nan if args.track_end is None else args.track_end  # nan: the default stops
    return RoaPlant(track_limit=args.track_limit, track_end=end, rate_hz=args.rate_hz,
                    hardware=args.hardware)


def _criterion(args: argparse.Namespace) -> Criterion:
    from tsla_tools.analysis.roa.core import Criterion

    return Criterion(args.duration, args.settle_window, math.radians(args.settle_phi),
                     args.settle_x)


def _progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tsla_tools.analysis.roa import report
    from tsla_tools.analysis.roa.study import Grid, measure
    from tsla_tools.errors import StudyError, UsageError

    if args.out is None:
        raise UsageError("--out is missing: give the output folder, e.g. --out results/roa")
    out = Path(args.out)
    if args.merge:
        record = report.read(Path(args.merge[0]))
        for other in args.merge[1:]:
            record = record.merged(report.read(Path(other)))
    else:
        names = _names(args.controllers)
        grid = None if args.no_map else Grid(math.radians(args.map_phi_max), args.map_n_phi,
                                             args.map_phidot_max, args.map_n_phidot)
        try:
            record = measure(names, _volts(args.v_max), criterion=_criterion(args),
                             plant=_plant(args), phi_max=math.radians(args.phi_max),
                             steps=args.steps, grid=grid,
                             options=_options(args.set or [], names), progress=_progress)
        except StudyError as exc:
            raise UsageError(str(exc)) from None
    paths = report.write(record, out)
    print(report.table(record), end="")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def run_certify(args: argparse.Namespace) -> int:
    from dataclasses import replace
    from pathlib import Path

    from tsla_tools.analysis.roa import certify_report
    from tsla_tools.analysis.roa.certify import Region, certify
    from tsla_tools.errors import StudyError, UsageError

    name = _names(args.controller)
    if len(name) != 1:
        raise UsageError(f"--controller {args.controller!r}: name one registered controller")
    items = [f"{name[0]}:{item}" for item in args.set or []]
    try:
        cert = certify(name[0], Region(math.radians(args.phi_max), args.phidot_max),
                       int(args.n), int(args.seed), delta=args.delta,
                       plant=replace(_plant(args), v_max=args.v_max),
                       criterion=_criterion(args),
                       options=_options(items, name).get(name[0], {}), progress=_progress)
    except StudyError as exc:
        raise UsageError(str(exc)) from None
    paths = certify_report.write(cert, Path(args.out))
    print(certify_report.table(cert), end="")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _trial_args(p: argparse.ArgumentParser) -> None:
    """The plant and the success criterion, shared by the regions and the certificate."""
    p.add_argument("--duration", type=number(0.0, 600.0, low_open=True, unit="s"),
                   default=5.0, help="trial length T [s] (default: 5)")
    p.add_argument("--settle-window", type=number(0.0, 600.0, low_open=True, unit="s"),
                   default=0.5, help="the last this many seconds are checked (default: 0.5)")
    p.add_argument("--settle-phi", type=number(0.0, 90.0, low_open=True, unit="deg"),
                   default=math.degrees(0.05), help="band on phi from the nearest upright "
                   "[deg] (default: 2.86 = 0.05 rad)")
    p.add_argument("--settle-x", type=number(0.0, 100.0, low_open=True, unit="m"),
                   default=0.25, help="band on |x| [m] (default: 0.25)")
    p.add_argument("--track-limit", type=number(0.0, 1e3, low_open=True, unit="m"),
                   default=0.5, help="the amplifier trips off past |x| = this [m] "
                   "(default: 0.5)")
    p.add_argument("--track-end", type=number(0.0, 1e3, low_open=True, unit="m"),
                   default=None, help="the end stops: the cart stops dead at |x| = this [m] "
                   "(default: the track limit + 0.05)")
    p.add_argument("--rate-hz", type=number(0.0, 10_000.0, low_open=True, unit="Hz"),
                   default=200.0, help="control rate [Hz] (default: 200)")
    p.add_argument("--hardware", choices=["ideal", "ip02"], default="ideal",
                   help="the plant's hardware profile in every trial (ip02: encoders, filtered "
                   "velocities, DAC, a tick of command delay, dry friction, as tsla up "
                   "--hardware ip02; default: ideal, the exact state)")


def _register_certify(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]
                      ) -> None:
    c = subparsers.add_parser("certify", help=CERTIFY_HELP, description=CERTIFY_DESCRIPTION)
    c.add_argument("--controller", required=True, help="one registered controller")
    c.add_argument("--v-max", type=number(0.0, 1e3, low_open=True, unit="V"), default=5.0,
                   help="amplifier limit [V] (default: 5)")
    c.add_argument("--phi-max", type=number(0.0, 179.9, low_open=True, unit="deg"),
                   required=True, help="the region's |phi0| <= this [deg]")
    c.add_argument("--phidot-max", type=number(0.0, 50.0, unit="rad/s"), default=0.0,
                   help="the region's |phidot0| <= this [rad/s] (default: 0, from rest)")
    c.add_argument("--n", type=number(1, 1_000_000, integer=True), default=1000,
                   help="number of sampled starts (default: 1000)")
    c.add_argument("--seed", type=number(0, 2**32 - 1, integer=True), default=0,
                   help="seed of the draw (default: 0)")
    c.add_argument("--delta", type=number(0.0, 0.5, low_open=True), default=0.01,
                   help="the bound holds with probability 1 - delta (default: 0.01)")
    c.add_argument("--set", action="append", metavar="PARAM=VALUE",
                   help="a parameter of the controller (repeatable), e.g. horizon=60")
    c.add_argument("--out", required=True, help="output folder")
    _trial_args(c)
    c.set_defaults(func=run_certify)


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``tsla roa`` (and ``tsla roa certify``) to the ``tsla`` sub-commands."""
    p = subparsers.add_parser("roa", help=HELP, description=DESCRIPTION)
    p.add_argument("--controllers", default="lqr",
                   help="registered controllers, comma-separated (default: lqr)")
    p.add_argument("--v-max", default="5,10", help="amplifier limits [V], comma-separated "
                   "(default: 5,10)")
    p.add_argument("--out", help="output folder (required)")
    p.add_argument("--merge", nargs="+", metavar="DIR", help="combine these earlier records "
                   "(folders or roa.json) into --out instead of measuring")
    p.add_argument("--set", action="append", metavar="NAME:PARAM=VALUE",
                   help="a parameter of one controller (repeatable), e.g. nmpc:horizon=60")
    p.add_argument("--phi-max", type=number(0.0, 179.9, low_open=True, unit="deg"),
                   default=90.0, help="upper end of the bisection [deg] (default: 90)")
    p.add_argument("--steps", type=number(0, 30, integer=True), default=10,
                   help="bisection halvings (default: 10)")
    _trial_args(p)
    p.add_argument("--no-map", action="store_true", help="only the largest phi0 from rest")
    p.add_argument("--map-phi-max", type=number(0.0, 180.0, low_open=True, unit="deg"),
                   default=60.0, help="the map's phi0 in [0, this] [deg] (default: 60)")
    p.add_argument("--map-n-phi", type=number(2, 200, integer=True), default=9,
                   help="phi0 points of the map (default: 9)")
    p.add_argument("--map-phidot-max", type=number(0.0, 50.0, unit="rad/s"), default=3.0,
                   help="the map's phidot0 in [-this, this] [rad/s] (default: 3)")
    p.add_argument("--map-n-phidot", type=number(1, 200, integer=True), default=7,
                   help="phidot0 points of the map (default: 7)")
    p.set_defaults(func=run)
    _register_certify(p.add_subparsers(dest="roa_action", metavar="ACTION"))
