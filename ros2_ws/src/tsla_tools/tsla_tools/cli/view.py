"""``tsla view``: watch a running graph in the browser; ``tsla animate``: a bag as a GIF/MP4.

``tsla view`` runs the view node (``ros2 run tsla_tools view``) in this process: it serves
a page on 127.0.0.1 (this machine only, unless ``--bind`` says otherwise) with the
cart-pole drawn to scale, strip charts of x, phi and the applied force, the loop's rate,
latency and active controller, and controls to switch the controller, knock the pole or
the cart, start or stop noise and reset the plant. It also publishes
``visualization_msgs/MarkerArray`` on ``visualization`` (frame ``world``) for RViz and
Foxglove. Ctrl-C stops it.

``tsla animate BAG -o FILE.gif`` draws a recorded run (``joint_states``; ``true_state`` as
a ghost) with matplotlib and writes a GIF (Pillow) or, with ffmpeg on PATH, an MP4; it
prints how many frames it wrote.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tsla_msgs_py.formats import ParamValues
from tsla_tools.cli.args import number

PORT = number(0, 65535, integer=True)


def _view(args: argparse.Namespace) -> int:
    from tsla_msgs_py.paramspec import yaml_text
    from tsla_msgs_py.runtime import run_node
    from tsla_tools.nodes.view_node import ViewNode, spin_events

    ros = ["tsla-view", "--ros-args", "-r", f"__node:={args.name}"]
    if args.params:
        from tsla_tools.cli.params_file import check_params_file

        # shape, names and values, before the node starts
        check_params_file(args.params, {args.name: "view"})
        ros += ["--params-file", args.params]
    values: ParamValues = {"port": int(args.port), "bind": args.bind, "fps": args.fps}
    if args.no_markers:
        values["markers"] = False
    if args.no_controls:
        values["controls"] = False
    for key, value in values.items():
        ros += ["-p", f"{key}:={yaml_text(value)}"]
    return run_node(ViewNode, ros, body=spin_events)


DEFAULT_SECONDS = 20.0
"""What ``tsla animate`` draws unless asked for more (``--seconds``, ``--all``): about 400
frames, 3 MB of GIF at the default size and rate."""


def _animate(args: argparse.Namespace) -> int:
    import sys

    from tsla_tools.analysis.bag_metrics import load_run
    from tsla_tools.errors import UsageError
    from tsla_tools.view.animate import animate_bag

    out = Path(args.output)
    if out.is_dir():
        raise UsageError(f"-o {out} is a folder: give a FILE.gif or FILE.mp4")
    if out.exists() and not args.overwrite:
        raise UsageError(f"-o {out} exists already: pass --overwrite to replace it, or give "
                         "another file (nothing was drawn)")
    seconds = args.seconds
    if seconds is None and not args.all:
        t = load_run(args.bag).t
        left = float(t[-1] - t[0]) - (args.start or 0.0) if len(t) else 0.0
        if left > DEFAULT_SECONDS:
            seconds = DEFAULT_SECONDS
            print(f"tsla animate: the run has {left:.1f} s from t = {args.start or 0.0:g} s: "
                  f"drawing {DEFAULT_SECONDS:g} s of it (--seconds S or --all for more)",
                  file=sys.stderr)
    shown = [-1]

    def progress(k: int, n: int) -> None:
        tenth = 10 * k // n
        if n > 200 and tenth > shown[0]:  # a long render: every tenth
            shown[0] = tenth
            print(f"tsla animate: frame {k}/{n}", file=sys.stderr, flush=True)

    record = animate_bag(args.bag, args.output, seconds=seconds, start=args.start,
                         fps=args.fps, pole_length=args.pole_length, width=args.width,
                         height=args.height, progress=progress)
    print(f"wrote {record.frames} frames to {record.path} ({record.format}, "
          f"{record.seconds:.2f} s of plant time from t = {record.start_s:.2f} s at "
          f"{record.fps:g} fps; l = {record.pole_length:g} m from {record.geometry_source}"
          f"{'; true_state as a ghost' if record.with_truth else ''})")
    return 0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``tsla view`` and ``tsla animate``."""
    view = subparsers.add_parser(
        "view", help="watch the running graph in the browser (page on 127.0.0.1)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    view.add_argument("--port", type=PORT, default=8080,
                      help="HTTP port (default: %(default)s; 0: any free port; a busy port "
                           "is replaced by the next free one)")
    view.add_argument("--bind", default="127.0.0.1",
                      help="address to serve on (default: %(default)s, this machine only; "
                           "0.0.0.0 exposes the controls to the network, unauthenticated)")
    view.add_argument("--fps", type=number(1.0, 120.0, unit="Hz"), default=30.0,
                      help="display rate of the page and the markers (default: %(default)s)")
    view.add_argument("--no-markers", action="store_true",
                      help="do not publish visualization markers (e.g. while replaying a "
                           "bag that holds them)")
    view.add_argument("--no-controls", action="store_true",
                      help="hide the controls (e.g. beside a replay: nothing to drive)")
    view.add_argument("--params", help="a ROS 2 parameter YAML file for the view node")
    view.add_argument("--name", default="view", help="node name (default: %(default)s)")
    view.set_defaults(func=_view)

    anim = subparsers.add_parser(
        "animate", help="animate a recorded run into a GIF (or an MP4 with ffmpeg)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    anim.add_argument("bag", help="bag directory or .mcap file")
    anim.add_argument("-o", "--output", required=True, help="FILE.gif or FILE.mp4")
    anim.add_argument("--overwrite", action="store_true",
                      help="replace FILE if it exists (default: refuse, before drawing)")
    anim.add_argument("--seconds", type=number(0.0, 1e6, unit="s"),
                      help=f"span to animate [s] (default: the whole run up to "
                           f"{DEFAULT_SECONDS:g} s; --all for all of a longer one)")
    anim.add_argument("--all", action="store_true",
                      help="animate the whole run, however long")
    anim.add_argument("--start", type=number(0.0, 1e6, unit="s"),
                      help="start, seconds after the first sample (default: 0)")
    anim.add_argument("--fps", type=number(0.0, 100.0, low_open=True, unit="Hz"),
                      default=20.0, help="frames per second of plant time (default: "
                                         "%(default)s)")
    anim.add_argument("--pole-length", type=number(0.0, 100.0, low_open=True, unit="m"),
                      help="l [m] (default: the bag's recorded plant parameter, else 0.3)")
    anim.add_argument("--width", type=number(64, 4096, integer=True), default=640,
                      help="frame width [px] (default: %(default)s)")
    anim.add_argument("--height", type=number(64, 4096, integer=True), default=400,
                      help="frame height [px] (default: %(default)s)")
    anim.set_defaults(func=_animate)
