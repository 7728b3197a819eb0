"""The ``tsla`` command: one entry point for every TS-LA tool.

Each command group lives in its own module exposing ``register(subparsers)``, which adds
its sub-commands and sets ``func`` (``args -> exit code``) with ``set_defaults``. Errors
derived from :class:`tsla_tools.errors.ToolError` (and the core packages' ``ValueError``
subclasses) are printed as one line, exit code 2, without a traceback.

Start-up is lazy: :data:`COMMANDS` names every command, its module and its one-line help,
so ``tsla --help`` imports no command module at all, and ``tsla <command>`` imports only
the module of that command. Command modules import numpy, rclpy, python-control or
matplotlib inside their handlers, never at module level (``tests/tsla_tools/cli`` checks
both rules).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from tsla_tools.errors import ToolError

COMMANDS: dict[str, tuple[str, str]] = {
    "model": ("tsla_tools.cli.model", "print the linear model, poles, controllability and K"),
    "up": ("tsla_tools.cli.graph", "start the plant, controllers, mux and disturbance nodes"),
    "switch": ("tsla_tools.cli.graph", "swap the active controller of a running graph"),
    "status": ("tsla_tools.cli.graph", "print the running graph's state and diagnostics"),
    "disturb": ("tsla_tools.cli.disturb", "fire an impulse or switch noise on a running graph"),
    "bag": ("tsla_tools.cli.bag", "inspect and export MCAP bags"),
    "record": ("tsla_tools.cli.bag", "record topics into a rosbag2 MCAP bag"),
    "replay": ("tsla_tools.cli.bag", "play a bag back (like ros2 bag play)"),
    "train": ("tsla_tools.cli.train", "train an ANFIS from recorded bags or CSV (MATLAB "
              "anfis semantics)"),
    "metrics": ("tsla_tools.cli.metrics", "response metrics of recorded runs (one row per "
                "bag)"),
    "experiment": ("tsla_tools.cli.experiment", "run the paper's experiments on the graph; "
                   "write the report"),
    "sweep": ("tsla_tools.cli.sweep", "stability regions: a grid / Monte Carlo sweep of "
              "plants on the batched core"),
    "roa": ("tsla_tools.cli.roa", "regions of attraction of registered controllers on the "
            "offline core (phi0 from rest, map)"),
    "teacher": ("tsla_tools.cli.teacher", "a registered controller (default MPC) as the "
                "stage-1 teacher, ANFIS as its fast stand-in (study)"),
    "dagger": ("tsla_tools.cli.dagger", "an ANFIS student of a teacher (default NMPC) by "
               "data aggregation (DAgger), offline"),
    "view": ("tsla_tools.cli.view", "watch the running graph in the browser (page on "
             "127.0.0.1)"),
    "animate": ("tsla_tools.cli.view", "animate a recorded run into a GIF (or an MP4 with "
                "ffmpeg)"),
    "new": ("tsla_tools.cli.new", "scaffold a controller plugin package (tsla new controller "
            "NAME)"),
}
"""Command -> (module that registers it, one-line help), in the order of ``tsla --help``."""

COMMAND_MODULES: tuple[str, ...] = tuple(dict.fromkeys(m for m, _ in COMMANDS.values()))
"""Every command module, once each."""

DESCRIPTION = "TS-LA: LQR-ANFIS cart-pole on an emulated ROS 2 hardware loop."


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr, exit code 2: the
    message, the value and what to do (``--help`` shows the usage), without the usage
    block argparse prints. Sub-parsers inherit the class."""

    def error(self, message: str) -> NoReturn:
        import re

        from tsla_msgs_py.validation import did_you_mean

        m = re.search(r"invalid choice: '(.*?)' \(choose from (.*)\)", message)
        if m:
            message += did_you_mean(m.group(1), re.findall(r"'([^']*)'", m.group(2)))
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _selected(argv: Sequence[str]) -> str | None:
    """The command named on the command line (the first word that is not an option)."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser, with the full sub-parser of the selected command only.

    With ``argv=None`` every command module is imported (the complete parser, for tools and
    tests); otherwise only the module of the command ``argv`` names, and the other
    commands get a placeholder with their help line.
    """
    parser = OneLineParser(prog="tsla", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    if argv is None:
        modules = list(COMMAND_MODULES)
    else:
        chosen = _selected(argv)
        modules = [COMMANDS[chosen][0]] if chosen else []
    for command, (module, text) in COMMANDS.items():  # in the order of COMMANDS
        if command in sub.choices:
            continue
        if module in modules:
            importlib.import_module(module).register(sub)
        else:
            sub.add_parser(command, help=text)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(words)
    args = parser.parse_args(words)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 1
    try:
        return int(func(args) or 0)
    except (ToolError, ValueError, OSError) as exc:
        print(f"tsla {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
