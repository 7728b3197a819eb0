"""``tsla up``, ``tsla switch``, ``tsla status``: run and steer a live graph."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from typing import TYPE_CHECKING

from tsla_tools.cli.args import SECONDS, number
from tsla_tools.errors import DomainBusyError, ToolError, UsageError
from tsla_tools.launch.domain import WATCH_S, launcher_name, newcomer_error, refuse_if_busy
from tsla_tools.launch.graph import Graph, GraphSpec, recorder_problem
from tsla_tools.launch.overrides import merge, parse_node_params
from tsla_tools.launch.spec import default_graph
from tsla_tools.launch.status import StatusView
from tsla_tools.launch.supervisor import Supervisor

if TYPE_CHECKING:
    from rclpy.node import Node

_OWN_INIT: list[bool] = []
STOP_BUDGET = 4.5
"""Seconds Ctrl-C gives ``tsla up`` to stop every node (killed after it)."""


def _monitor_node(name: str, short_lived: bool = False) -> Node:
    """A node for a CLI command; rclpy is initialised here unless the caller already did.
    ``short_lived``: a command that joins a running graph for a moment (its participant
    on UDP: :func:`tsla_msgs_py.runtime.short_lived_participant`)."""
    import contextlib

    import rclpy

    from tsla_msgs_py.runtime import short_lived_participant

    with short_lived_participant() if short_lived else contextlib.nullcontext():
        if not rclpy.ok():
            from rclpy.signals import SignalHandlerOptions

            # Python's own SIGINT handling: Ctrl-C raises KeyboardInterrupt in our loop, so
            # the graph is stopped in order instead of rclpy shutting the context under us.
            rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
            _OWN_INIT.append(True)
        return rclpy.create_node(name)


def _done(node: Node) -> None:
    import rclpy

    node.destroy_node()
    if _OWN_INIT:
        _OWN_INIT.pop()
        rclpy.try_shutdown()


def run_up(args: argparse.Namespace) -> int:
    import rclpy

    controllers = [c for c in args.controllers.split(",") if c] or default_graph()
    external = [c for c in (args.external or "").split(",") if c]
    if args.anfis_model is not None and not args.anfis_model.strip():
        raise UsageError("--anfis-model '': give the path of a trained model (.json or .fis), "
                         "or leave the option out")
    if args.anfis_model and "anfis" not in controllers:
        controllers.append("anfis")
    extra: dict[str, dict[str, object]] = {}
    if args.initial_state:
        extra["plant"] = {"initial_state": list(args.initial_state)}
    if args.hardware:
        extra.setdefault("plant", {})["hardware.profile"] = args.hardware
    if args.view:
        extra["view"] = {"port": args.view_port, "bind": args.view_bind}
    if args.foxglove:
        extra["foxglove"] = {"port": args.foxglove_port, "bind": args.foxglove_bind}
    node_params = merge(parse_node_params(args.set or []), extra)
    _check_inputs(args)
    _check_laws(args, [c for c in controllers if c not in external], node_params)
    spec = GraphSpec(mode=args.mode, controllers=controllers, active=args.controller,
                     params_file=args.params, node_params=node_params,
                     anfis_model=args.anfis_model, record=args.record,
                     log_dir=args.log_dir, view=args.view, foxglove=args.foxglove,
                     hardware=args.hardware, compose=args.compose, external=external,
                     external_plant=args.external_plant)
    graph = Graph(spec)
    node = _monitor_node(launcher_name())
    try:
        refuse_if_busy(node)
    except ToolError:
        _done(node)
        raise
    view = StatusView(node)

    def report(msg: str) -> None:
        print(f"\n{msg}", file=sys.stderr, flush=True)

    supervisor = Supervisor(graph, report=report)
    print(f"starting {', '.join(graph.node_names())} ({spec.mode}); logs in {graph.log_dir}",
          file=sys.stderr)
    outside = [*external, *(["plant"] if spec.external_plant else [])]
    if outside:
        print(f"not started (run outside, docs/external.md): {', '.join(outside)}",
              file=sys.stderr)
    signalled: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        signalled.append(signum)  # the loop below stops the graph in order

    # SIGINT (Ctrl-C) and SIGTERM (systemd, docker) set a flag the loop reads between
    # spins: a KeyboardInterrupt raised inside rclpy's message conversion would surface as
    # another exception, and SIGTERM would end the launcher with its graph still running.
    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    graph.start()
    start = time.monotonic()
    code = 0
    served = foxglove = ""
    interrupted = False
    try:
        connected = False
        last = looked = 0.0
        while True:
            if signalled:
                print(f"\n{signal.Signals(signalled[0]).name}: stopping the graph",
                      file=sys.stderr)
                interrupted = True
                break
            rclpy.spin_once(node, timeout_sec=0.05)
            view.poll()
            supervisor.poll()
            if supervisor.fatal:
                raise ToolError(supervisor.fatal)
            now = time.monotonic()
            if now - start < WATCH_S and now - looked > 0.5:
                looked = now  # discovery may show an older graph only now
                busy = newcomer_error(node, node.get_name(), supervisor.restarts)
                if busy is not None:
                    raise busy
            if not connected and view.state is not None:
                connected = True
                print(f"graph connected after {time.monotonic() - start:.1f} s; Ctrl-C stops it",
                      file=sys.stderr)
            if args.view and not served:
                served = _view_url(graph)
                if served:
                    print(f"view: {served}", file=sys.stderr, flush=True)
            if args.foxglove and not foxglove:
                foxglove = _served(graph, "foxglove", r"(foxglove: serving .*)")
                if foxglove:
                    print(foxglove, file=sys.stderr, flush=True)
            tty = sys.stderr.isatty()
            if now - last > (0.2 if tty else 1.0):
                last = now
                print(view.line().ljust(120), end="\r" if tty else "\n", file=sys.stderr,
                      flush=True)
            if args.duration and view.state is not None and view.state[0] * 1e-9 >= args.duration:
                break
            if args.duration and now - start > args.duration * 20 + 60:
                raise ToolError(f"the graph did not reach t={args.duration} s in time")
    except KeyboardInterrupt:
        print("", file=sys.stderr)
        interrupted = True
    except DomainBusyError as exc:
        print(f"\n{exc}", file=sys.stderr)
        code = 2
    except ToolError as exc:
        print(f"\n{exc}", file=sys.stderr)
        code = 1
    finally:
        # Ctrl-C: every node is gone within STOP_BUDGET s, however loaded the machine
        codes = graph.stop(budget=STOP_BUDGET if interrupted else None)
        view.close()
        _done(node)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        print(f"stopped: {', '.join(f'{n}={c}' for n, c in codes.items())}", file=sys.stderr)
    killed = [n for n, c in codes.items() if c == -signal.SIGKILL]
    if killed:
        print(f"tsla up: killed {', '.join(killed)}: did not stop within the stop budget "
              f"(their logs: {graph.log_dir})", file=sys.stderr)
        code = code or 1
    if "recorder" in codes:
        problem = recorder_problem(codes["recorder"], args.record)
        if problem is not None:
            print(f"tsla up: {problem} (its log: {graph.log_dir})", file=sys.stderr)
            code = code or 1
        elif codes["recorder"] != 0:
            print(f"tsla up: the recorder's stop overran (exit {codes['recorder']}); its bag "
                  f"is complete (the stacks are in its log: {graph.log_dir})", file=sys.stderr)
            code = code or 1
    lost = supervisor.verdict()
    if lost is not None:
        print(f"tsla up: {lost}", file=sys.stderr)
        code = code or 1
    return code


def _check_inputs(args: argparse.Namespace) -> None:
    """Files the nodes would read, checked before any node starts: the parameter file
    against the nodes' specs, the ANFIS model by reading it (a node that refuses its file
    would only die after the graph is up)."""
    if args.params:
        from tsla_tools.cli.params_file import check_params_file

        check_params_file(args.params)
    if args.anfis_model:
        from tsla_controllers.anfis.io import read_model
        from tsla_controllers.anfis_controller import AnfisController

        try:  # the controller's own check too: its inputs (4, or an input map)
            AnfisController(read_model(args.anfis_model).model)
        except (ValueError, OSError) as exc:
            raise UsageError(f"--anfis-model: {exc}") from None


def _check_laws(args: argparse.Namespace, controllers: list[str],
                node_params: dict[str, dict[str, object]]) -> None:
    """The law of each controller whose parameters the user set (the parameter file, --set)
    built once from the values its node will get: a combination no single value's range
    shows (a Q that is not positive semidefinite, weights with no Riccati solution) is
    refused now, not by a node that dies after the graph is up."""
    from tsla_controllers import registry
    from tsla_tools.cli.params_file import check_params_file, params_for

    sections = check_params_file(args.params) if args.params else {}
    for name in controllers:
        if not registry.known(name):
            continue
        record = registry.get(name)
        spec = record.spec()
        values = {k: v for k, v in params_for(sections, name).items() if k in spec}
        values.update({k: v for k, v in node_params.get(name, {}).items() if k in spec})
        if not values or (record.needs_model and "model" not in values):
            continue
        try:
            record.factory(spec.validate(values))
        except (ValueError, OSError) as exc:
            given = " and ".join(w for w, on in (("--params", bool(params_for(
                sections, name))), ("--set", bool(node_params.get(name)))) if on)
            raise UsageError(f"the {name} controller cannot run with its parameters "
                             f"({given}): {exc}") from None


def _view_url(graph: Graph) -> str:
    """The page's address, from the view node's log (it moves to a free port if needed)."""
    import re

    m = re.search(r"serving (http://\S+)", graph.log_tail("view", lines=40))
    return m.group(1) if m else ""


def _served(graph: Graph, node: str, pattern: str) -> str:
    """The first match of ``pattern`` in the start-up log of ``node`` ("" before it)."""
    import re

    m = re.search(pattern, graph.log_tail(node, lines=40))
    return m.group(1) if m else ""


def run_switch(args: argparse.Namespace) -> int:
    from tsla_msgs_py.errors import ParameterServiceError
    from tsla_msgs_py.params_client import set_parameters

    node = _monitor_node("tsla_switch", short_lived=True)
    try:
        results = set_parameters(node, args.mux, {"active": args.name}, timeout=args.timeout)
    except ParameterServiceError as exc:
        raise ToolError(str(exc)) from exc
    finally:
        _done(node)
    if not results[0].successful:
        reason = results[0].reason
        if "undeclared parameter" in reason:  # rclpy's words, without the name
            reason = (f"{args.mux} has no parameter 'active': it is not a mux; give --mux "
                      "the mux node's name (default: mux)")
        print(f"refused: {reason}", file=sys.stderr)
        return 1
    print(f"active controller: {args.name}")
    return 0


def run_status(args: argparse.Namespace) -> int:
    import rclpy

    from tsla_controllers import registry

    registry.problems()  # a broken plugin: one line naming it and its entry point, then on
    node = _monitor_node("tsla_status", short_lived=True)
    view = StatusView(node)
    deadline = time.monotonic() + args.timeout
    try:
        while time.monotonic() < deadline and not ("tsla/plant" in view.diag
                                                   and "tsla/mux" in view.diag
                                                   and view.state is not None):
            rclpy.spin_once(node, timeout_sec=0.05)
            view.poll()
    finally:
        view.close()
        _done(node)
    if not view.diag:
        raise ToolError(f"no diagnostics within {args.timeout:g} s: is a graph running "
                        "(tsla up) in this ROS_DOMAIN_ID?")
    print(view.line())
    lines = view.controllers()
    if lines:
        print("controllers:")
        for text in lines:
            print(f"  {text}")
    for name in sorted(view.diag):
        values = view.diag[name]
        print(f"{name}:")
        for k, v in values.items():
            print(f"  {k}: {v}")
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("up", help="start the plant, controllers, mux and disturbance nodes",
                       description="Bring the whole loop up, one process per node; "
                                   "Ctrl-C stops everything.")
    p.add_argument("--controller", default="",
                   help="initially active controller: a registered one (tsla status lists "
                        "those of a running graph), an --external one, or none (default: lqr "
                        "if the graph runs it, else the first of --controllers)")
    p.add_argument("--controllers", default="",
                   help="controllers of the graph (comma-separated; default: lqr,pi,pid); "
                        "the launcher starts each but the --external ones")
    p.add_argument("--external", metavar="NAME[,NAME]",
                   help="controllers of --controllers that run outside the launcher (a node "
                        "of your own, any language, started by hand: docs/external.md); the "
                        "mux listens to controllers/NAME/cmd_force, and in lockstep ends the "
                        "run, naming it, when one never answers")
    p.add_argument("--external-plant", action="store_true",
                   help="the plant runs outside the launcher (a rig's driver, or a plant "
                        "started by hand: docs/external.md): not started")
    p.add_argument("--mode", choices=["realtime", "lockstep"], default="realtime")
    p.add_argument("--params", help="ROS 2 parameter YAML for every node")
    p.add_argument("--anfis-model", help="trained ANFIS model: also start the anfis node")
    p.add_argument("--record", metavar="DIR", help="record every topic into a new bag DIR")
    p.add_argument("--initial-state", type=number(-1e3, 1e3), nargs=4,
                   metavar=("X", "XD", "TH", "THD"))
    p.add_argument("--set", action="append", metavar="NODE:NAME=VALUE",
                   help="a parameter for one node (repeatable)")
    p.add_argument("--duration", type=number(0.0, 1e6, low_open=True, unit="s"),
                   help="stop at this plant time [s]")
    p.add_argument("--hardware", choices=["ideal", "ip02"],
                   help="the plant's hardware profile (ip02: encoders, filtered velocities, "
                        "DAC, delay, friction; default: ideal)")
    p.add_argument("--view", action="store_true",
                   help="also start the view: a live page in the browser and the "
                        "visualization markers")
    p.add_argument("--view-port", type=number(0, 65535, integer=True), default=8080,
                   help="port of the page")
    p.add_argument("--view-bind", default="127.0.0.1",
                   help="address the page listens on (default: this machine only)")
    p.add_argument("--foxglove", action="store_true",
                   help="also serve the graph to Foxglove (its WebSocket protocol: "
                        "joint_states, true_state, commands, diagnostics, markers)")
    p.add_argument("--foxglove-port", "--port", type=number(0, 65535, integer=True),
                   default=8765, help="port Foxglove connects to (default: %(default)s)")
    p.add_argument("--foxglove-bind", default="127.0.0.1",
                   help="address the Foxglove link listens on (default: this machine only)")
    p.add_argument("--compose", action="store_true",
                   help="run the controllers, the mux and the disturbance node (and a "
                        "lockstep plant) in one process under one executor; a realtime plant, "
                        "the recorder and the view keep their own. At 1 kHz it holds the rate "
                        "where separate processes miss deadlines (`make bench` measures both)")
    p.add_argument("--log-dir", help="where node logs go (default: a temporary folder)")
    p.set_defaults(func=run_up)

    s = sub.add_parser("switch", help="swap the active controller of a running graph")
    s.add_argument("name", help="a controller of the running graph (tsla status lists "
                   "them, external ones alike) or none")
    s.add_argument("--mux", default="mux", help="the mux node's name")
    s.add_argument("--timeout", type=SECONDS, default=5.0,
                   help="seconds to wait for the mux (default: %(default)s)")
    s.set_defaults(func=run_switch)

    st = sub.add_parser("status", help="print the running graph's state and diagnostics")
    st.add_argument("--timeout", type=SECONDS, default=5.0,
                    help="seconds to wait for diagnostics (default: %(default)s)")
    st.set_defaults(func=run_status)
