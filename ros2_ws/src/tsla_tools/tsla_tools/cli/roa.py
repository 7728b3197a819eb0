"""``tsla roa --controllers NAMES --v-max 5,10 --out DIR``: regions of attraction.

Heavy modules (numpy, the plant, the laws) are imported inside the handler only.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from tsla_tools.cli.args import number

HELP = "regions of attraction of registered controllers on the offline core (phi0 from rest, map)"
DESCRIPTION = """\
For each named registered controller at each amplifier limit: the largest phi0 from rest
that it recovers (bisection), and a 2-D map over (phi0, phidot0), on the offline core with
the IP02 DC-motor actuator (amplifier +-v_max, back-EMF) and the track limit (a trip ends the
trial; end stops are not modelled). Recovered: no trip, and over the last settle window
|phi| (from the nearest upright: a swing-through counts) and |x| within their bands.
Writes DIR/roa.json, DIR/roa.md and DIR/roa_map_<v>V.png; progress on stderr. --merge
combines earlier records (measured with the same criterion) into DIR."""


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


def _options(items: list[str], names: list[str]) -> dict[str, dict[str, Any]]:
    import yaml

    from tsla_tools.errors import UsageError

    out: dict[str, dict[str, Any]] = {}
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


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tsla_tools.analysis.roa import report
    from tsla_tools.analysis.roa.core import Criterion, RoaPlant
    from tsla_tools.analysis.roa.study import Grid, measure
    from tsla_tools.analysis.robustness.cases import StudyError
    from tsla_tools.errors import UsageError

    out = Path(args.out)
    if args.merge:
        record = report.read(Path(args.merge[0]))
        for other in args.merge[1:]:
            record = record.merged(report.read(Path(other)))
    else:
        names = _names(args.controllers)
        criterion = Criterion(args.duration, args.settle_window,
                              math.radians(args.settle_phi), args.settle_x)
        plant = RoaPlant(track_limit=args.track_limit, rate_hz=args.rate_hz)
        grid = None if args.no_map else Grid(math.radians(args.map_phi_max), args.map_n_phi,
                                             args.map_phidot_max, args.map_n_phidot)

        def progress(line: str) -> None:
            print(line, file=sys.stderr, flush=True)
        try:
            record = measure(names, _volts(args.v_max), criterion=criterion, plant=plant,
                             phi_max=math.radians(args.phi_max), steps=args.steps, grid=grid,
                             options=_options(args.set or [], names), progress=progress)
        except StudyError as exc:
            raise UsageError(str(exc)) from None
    paths = report.write(record, out)
    print(report.table(record), end="")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def register(subparsers: Any) -> None:
    """Add ``tsla roa`` to the ``tsla`` sub-commands."""
    p = subparsers.add_parser("roa", help=HELP, description=DESCRIPTION)
    p.add_argument("--controllers", default="lqr",
                   help="registered controllers, comma-separated (default: lqr)")
    p.add_argument("--v-max", default="5,10", help="amplifier limits [V], comma-separated "
                   "(default: 5,10)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--merge", nargs="+", metavar="DIR", help="combine these earlier records "
                   "(folders or roa.json) into --out instead of measuring")
    p.add_argument("--set", action="append", metavar="NAME:PARAM=VALUE",
                   help="a parameter of one controller (repeatable), e.g. nmpc:horizon=60")
    p.add_argument("--phi-max", type=number(0.0, 179.9, low_open=True, unit="deg"),
                   default=90.0, help="upper end of the bisection [deg] (default: 90)")
    p.add_argument("--steps", type=number(0, 30, integer=True), default=10,
                   help="bisection halvings (default: 10)")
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
    p.add_argument("--rate-hz", type=number(0.0, 10_000.0, low_open=True, unit="Hz"),
                   default=200.0, help="control rate [Hz] (default: 200)")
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
