"""``tsla metrics BAG... [--t0 T] [--window W] [--u-source S] [--json]``: response metrics.

One row per bag (table) or a JSON list. Any bag with ``joint_states`` works; a truncated
bag is reported (``truncated`` column / field) and measured on what was read; a bag that
cannot be read at all gives a row with its error, and the exit code is 1. When no bag can
be read, there is nothing to show: one line per bag on stderr, exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from tsla_tools.analysis.records import U_SOURCES
from tsla_tools.cli.args import number

if TYPE_CHECKING:
    from tsla_msgs_py.formats import JsonObject
    from tsla_tools.analysis.records import RunMetrics

COLUMNS = (
    ("verdict", "verdict", ""),
    ("t0_s", "t0[s]", ".3f"),
    ("settling_time_s", "Ts[s]", ".3f"),
    ("peak_phi_deg", "peak|phi|[deg]", ".3f"),
    ("rise_time_s", "Tr[s]", ".4f"),
    ("ss_error_phi_deg", "ss_phi[deg]", ".4f"),
    ("ss_error_x_m", "ss_x[m]", ".4f"),
    ("peak_xdot_mps", "peak|xdot|[m/s]", ".3f"),
    ("effort_u2", "effort[N^2 s]", ".3f"),
    ("truncated", "truncated", ""),
)


def _run(args: argparse.Namespace) -> int:
    from tsla_tools.analysis.bag_metrics import bag_metrics
    from tsla_tools.analysis.records import RUN_METRICS_SCHEMA, MetricOptions
    from tsla_tools.analysis.strict_json import INF_ENCODING, dumps
    from tsla_tools.errors import ToolError
    from tsla_tools.report.fmt import plain

    options = MetricOptions(window=args.window, u_source=args.u_source)
    rows: list[tuple[str, RunMetrics | None, str | None]] = []
    for bag in args.bags:
        try:
            rows.append((bag, bag_metrics(bag, options, args.t0), None))
        except (ToolError, ValueError, OSError) as exc:
            rows.append((bag, None, str(exc)))
    failed = any(m is None for _, m, _ in rows)
    if all(m is None for _, m, _ in rows):
        for bag, _, err in rows:
            text = str(err) if bag in str(err) else f"{bag}: {err}"
            print(f"tsla metrics: error: {text}", file=sys.stderr)
        return 2
    if args.json:
        runs: list[JsonObject] = [{"bag": bag, "metrics": None if m is None else m.to_dict(),
                                   "error": err} for bag, m, err in rows]
        print(dumps({"schema": RUN_METRICS_SCHEMA, "encoding": INF_ENCODING, "runs": runs}))
        return 1 if failed else 0
    header = ["bag"] + [c[1] for c in COLUMNS]
    table = [header]
    for bag, m, err in rows:
        if m is None:
            table.append([bag, "error: " + str(err)] + [""] * (len(COLUMNS) - 1))
        else:
            table.append([bag] + [plain(m.get(k), spec) for k, _, spec in COLUMNS])
    widths = [max(len(row[i]) for row in table if not row[i].startswith("error: "))
              for i in range(len(header))]
    for row in table:
        print("  ".join(c.ljust(w) if not c.startswith("error: ") else c
                        for c, w in zip(row, widths, strict=True)).rstrip())
    for bag, m, _ in rows:
        if m is not None and m.truncated:
            print(f"note: {bag} is truncated (recording interrupted); its metrics use the "
                  "messages up to the last complete chunk")
    return 1 if failed else 0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``tsla metrics`` to the ``tsla`` sub-commands."""
    p = subparsers.add_parser(
        "metrics", help="response metrics of recorded runs (one row per bag)",
        description=("Settling time, peak deviation, rise time, steady-state errors, peak "
                     "cart speed, effort and cost of each bag's joint_states, as defined in "
                     "tsla_tools.analysis.records.DEFINITIONS. t0 defaults to the first non-zero "
                     "disturbance sample in the bag, else the first joint_states stamp."))
    p.add_argument("bags", nargs="+", metavar="BAG", help="bag directory or .mcap file")
    p.add_argument("--t0", type=number(-1e9, 1e9, unit="s"), default=None,
                   help="disturbance onset [s, plant time of the stamps] (default: detected)")
    p.add_argument("--window", type=number(0.0, 1e9, low_open=True, unit="s"), default=None,
                   help="window length after t0 [s] (default: to the end of the bag)")
    p.add_argument("--u-source", choices=U_SOURCES, default="applied",
                   help="u for effort/cost: applied force (joint_states effort, default) or "
                        "cmd_force paired by stamp")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_run)
