"""``tsla bag info|export``, ``tsla record`` and ``tsla replay``."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING

from tsla_tools.cli.args import number
from tsla_tools.errors import UsageError

if TYPE_CHECKING:
    import subprocess


def _cmd_info(args: argparse.Namespace) -> int:
    from tsla_tools.bag.info import bag_info, format_info

    info = bag_info(args.bag)
    print(json.dumps(info, indent=2) if args.json else format_info(info))
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from tsla_tools.bag.export import export_csv

    if not args.csv:
        raise UsageError("tsla bag export needs --csv OUT_DIR (the only format so far)")
    result = export_csv(args.bag, args.csv, topics=args.topics or None,
                        overwrite=args.overwrite)
    for topic, path in result.files.items():
        print(f"{topic}: {result.rows[topic]} rows -> {path}")
    for topic, n in result.skipped.items():
        print(f"warning: {topic}: skipped {n} message(s) that do not decode; the first: "
              f"{result.first_skip}")
    if result.truncated:
        print(f"warning: bag is truncated: {result.error}")
    return 0


def _cmd_record(args: argparse.Namespace) -> int:
    from tsla_tools.nodes.recorder_node import record

    return record(args.bag, topics=args.topics or (), compression=args.compression,
                  discovery_period=args.discovery_period)


def _cmd_replay(args: argparse.Namespace) -> int:
    from tsla_tools.nodes.replay_node import replay

    if args.start > 0:
        from tsla_tools.bag.info import bag_info

        info = bag_info(args.bag)
        length = info["duration_ns"] / 1e9
        if args.start >= length:
            raise UsageError(f"--start {args.start:g} s is past the end of {args.bag}, which "
                             f"is {length:.3f} s long; give an offset below that")
    def play() -> int:
        return replay(args.bag, rate=args.rate, loop=args.loop, clock=args.clock,
                      topics=args.topics or (), start_offset=args.start, delay=args.delay,
                      match_timeout=args.match_timeout, match_settle=args.settle)

    if args.foxglove:
        from tsla_tools.view.foxglove import spawn

        link, line = spawn(args.foxglove_port, args.foxglove_bind, sim_time=args.clock)
        print(line, flush=True)
    try:
        if not args.view:
            return play()
        view = _start_view(args)
        try:
            return play()
        finally:
            _stop(view)
    finally:
        if args.foxglove:
            _stop(link)


def _start_view(args: argparse.Namespace) -> subprocess.Popen[bytes]:
    """The view node for a replay: no controls (nothing to drive), no markers if the bag
    has its own, sim time with ``--clock``; its address is printed once it serves."""
    import re
    import subprocess
    import sys
    import tempfile
    import time

    from tsla_tools.bag.reader import BagReader

    has_markers = "/visualization" in BagReader(args.bag).topics()
    log = tempfile.NamedTemporaryFile(prefix="tsla-view-", suffix=".log", delete=False)
    cmd = [sys.executable, "-m", "tsla_tools.nodes.view_node", "--ros-args",
           "-p", "controls:=false", "-p", f"markers:={'false' if has_markers else 'true'}",
           "-p", f"port:={args.view_port}", "-p", f"bind:={args.view_bind}",
           "-p", f"use_sim_time:={'true' if args.clock else 'false'}"]
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and proc.poll() is None:
        m = re.search(r"serving (http://\S+)", open(log.name, errors="replace").read())
        if m:
            print(f"view: {m.group(1)}", flush=True)
            break
        time.sleep(0.1)
    if proc.poll() is not None:
        raise UsageError(f"the view did not start (exit {proc.returncode}); its log: "
                         f"{log.name}")
    return proc


def _stop(proc: subprocess.Popen[bytes]) -> None:
    import os
    import signal
    import subprocess

    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    bag = subparsers.add_parser("bag", help="inspect and export MCAP bags")
    bag_sub = bag.add_subparsers(dest="bag_command", metavar="BAG_COMMAND", required=True)
    info = bag_sub.add_parser("info", help="topics, counts, duration (like ros2 bag info)")
    info.add_argument("bag", help="bag directory or .mcap file")
    info.add_argument("--json", action="store_true", help="print JSON instead of text")
    info.set_defaults(func=_cmd_info)
    export = bag_sub.add_parser("export", help="export topics to CSV (one file per topic)")
    export.add_argument("bag", help="bag directory or .mcap file")
    export.add_argument("--csv", metavar="OUT_DIR", help="directory for the CSV files")
    export.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    export.add_argument("--overwrite", action="store_true",
                        help="replace CSV files of the same topics in OUT_DIR")
    export.set_defaults(func=_cmd_export)

    rec = subparsers.add_parser("record", help="record topics into a rosbag2 MCAP bag")
    rec.add_argument("bag", help="bag directory to create (must not hold a bag)")
    rec.add_argument("--topics", nargs="+", metavar="TOPIC", help="topics (default: all)")
    rec.add_argument("--compression", choices=("zstd", "none"), default="zstd")
    rec.add_argument("--discovery-period", type=number(0.0, 60.0, low_open=True, unit="s"),
                     default=1.0, metavar="S", help="graph re-scan period (default 1)")
    rec.set_defaults(func=_cmd_record)

    rep = subparsers.add_parser("replay", help="play a bag back (like ros2 bag play)")
    rep.add_argument("bag", help="bag directory or .mcap file")
    rep.add_argument("--rate", type=number(0.0, 1000.0, low_open=True), default=1.0,
                     help="speed factor (default 1)")
    rep.add_argument("--loop", action="store_true", help="repeat until interrupted")
    rep.add_argument("--clock", action="store_true", help="publish /clock from bag time")
    rep.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    rep.add_argument("--start", type=number(0.0, 1e9, unit="s"), default=0.0, metavar="OFFSET",
                     help="start this many seconds into the bag")
    rep.add_argument("--match-timeout", type=number(0.0, 3600.0, unit="s"), default=10.0,
                     metavar="S", help="before the first message, wait at most this long for "
                     "every publisher to match the graph's subscribers (default 10)")
    rep.add_argument("--settle", type=number(0.0, 600.0, unit="s"), default=3.5, metavar="S",
                     help="... and for the graph's nodes and subscribers to stay unchanged "
                     "this long, so that a recorder that subscribes on discovery (tsla "
                     "record) is in (default 3.5; 0: no settling)")
    rep.add_argument("--delay", type=number(0.0, 600.0, unit="s"), default=0.0, metavar="S",
                     help="extra wait after that, before the first message (default 0)")
    rep.add_argument("--view", action="store_true",
                     help="watch the replay in the browser (tsla view, without controls)")
    rep.add_argument("--view-port", type=number(0, 65535, integer=True), default=8080,
                     help="port of the page")
    rep.add_argument("--view-bind", default="127.0.0.1", help="address of the page")
    rep.add_argument("--foxglove", action="store_true",
                     help="serve the replay to Foxglove (its WebSocket protocol)")
    rep.add_argument("--foxglove-port", "--port", type=number(0, 65535, integer=True),
                     default=8765, help="port Foxglove connects to (default: 8765)")
    rep.add_argument("--foxglove-bind", default="127.0.0.1",
                     help="address of the Foxglove link (default: this machine only)")
    rep.set_defaults(func=_cmd_replay)
