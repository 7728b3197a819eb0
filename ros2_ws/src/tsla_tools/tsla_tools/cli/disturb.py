"""``tsla disturb impulse|noise``: drive a running graph's disturbance node.

Both commands go through the node's standard parameter service
(``rcl_interfaces/srv/SetParameters`` on ``/<node>/set_parameters``, what ``ros2 param
set`` calls), so they work with any ROS 2 tooling; ``impulse`` then calls the node's
``/<node>/impulse`` (``std_srvs/Trigger``) service, which fires at the node's next sample.
``noise`` sets ``noise.start = -1`` (start at the node's next sample) and turns it on.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from tsla_msgs_py.inputs import LIMITS
from tsla_msgs_py.topics import DISTURBANCE_NODE
from tsla_tools.cli.args import SECONDS, number
from tsla_tools.errors import DisturbError, UsageError

if TYPE_CHECKING:
    from rcl_interfaces.msg import Parameter
    from rclpy.client import Client


def _node_path(name: str) -> str:
    name = name.strip().rstrip("/")
    if not name:
        raise UsageError("--node='' is invalid: give the disturbance node's name")
    return name if name.startswith("/") else "/" + name


def _param(name: str, value: object) -> Parameter:
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue

    pv = ParameterValue()
    if isinstance(value, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
    else:
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, str(value)
    return Parameter(name=name, value=pv)


def _check(params: Sequence[tuple[str, object]]) -> None:
    """Refuse, before anything is sent, a value the node's own spec refuses (its range, a
    64-bit integer): :data:`tsla_tools.nodes.specs.DISTURBANCE_SPEC`."""
    from tsla_msgs_py.errors import ParamError
    from tsla_tools.nodes.specs import DISTURBANCE_SPEC

    for name, value in params:
        try:
            DISTURBANCE_SPEC[name].convert(value)
        except ParamError as exc:
            raise UsageError(f"{exc} (nothing was sent)") from None


def drive(node_name: str, params: Sequence[tuple[str, object]], fire: bool,
          timeout: float = 5.0) -> str:
    """Set ``params`` on the disturbance node (checked against its spec first, then set
    in one atomic call), then optionally fire an impulse.

    Returns a one-line summary; raises :class:`DisturbError` if no node answers within
    ``timeout`` seconds or a parameter is refused (with the node's reason).
    """
    import rclpy
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    from tsla_msgs_py.qos import SERVICE_QOS
    from tsla_msgs_py.runtime import short_lived_participant

    path = _node_path(node_name)
    _check(params)
    context = rclpy.Context()
    with short_lived_participant():  # UDP: see there (it stalled a 1 kHz plant)
        rclpy.init(context=context)
        node = rclpy.create_node("tsla_disturb_cli", context=context,
                                 start_parameter_services=False)
    try:
        def call(client: Client, request: object, what: str) -> Any:  # a service reply
            if not client.wait_for_service(timeout_sec=timeout):
                raise DisturbError(f"no disturbance node answers on {client.srv_name} within "
                                   f"{timeout:g} s: is the graph running (node {path!r})?")
            future = client.call_async(request)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            executor.spin_until_future_complete(future, timeout_sec=timeout)
            executor.remove_node(node)
            if not future.done() or future.result() is None:
                raise DisturbError(f"{what}: {client.srv_name} did not reply within "
                                   f"{timeout:g} s")
            return future.result()

        parts: list[str] = []
        if params:
            # one atomic call: the node takes all of them or none (a refused request
            # changes nothing)
            client = node.create_client(SetParametersAtomically,
                                        f"{path}/set_parameters_atomically",
                                        qos_profile=SERVICE_QOS)
            request = SetParametersAtomically.Request(
                parameters=[_param(n, v) for n, v in params])
            res = call(client, request, "set parameters").result
            if not res.successful:
                asked = ", ".join(f"{n}={v!r}" for n, v in params)
                if "undeclared parameter" in (res.reason or ""):  # rclpy's words
                    names = ", ".join(n for n, _ in params)
                    raise DisturbError(f"{path} does not declare {names}: it is not a "
                                       "disturbance node (nothing was changed); give --node "
                                       f"the disturbance node's name (default: "
                                       f"{DISTURBANCE_NODE})")
                raise DisturbError(f"{path} refused {asked} (nothing was changed): "
                                   f"{res.reason or 'no reason'}")
            parts.append(", ".join(f"{n}={v}" for n, v in params))
        if fire:
            client = node.create_client(Trigger, f"{path}/impulse", qos_profile=SERVICE_QOS)
            reply = call(client, Trigger.Request(), "impulse")
            if not reply.success:
                raise DisturbError(f"{path}/impulse refused: {reply.message}")
            parts.append(reply.message)
        return f"{path}: " + "; ".join(parts)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _impulse(args: argparse.Namespace) -> int:
    params: list[tuple[str, object]] = [("impulse.magnitude", float(args.magnitude))]
    if args.width is not None:
        if not args.width > 0:
            raise UsageError(f"--width={args.width!r} is invalid: it must be > 0 s")
        params.append(("impulse.width", float(args.width)))
    if args.target is not None:
        params.append(("impulse.target", args.target))
    print(drive(args.node, params, fire=True, timeout=args.timeout))
    return 0


def _noise(args: argparse.Namespace) -> int:
    if args.off:
        params: list[tuple[str, object]] = [("noise.enabled", False)]
    else:
        if args.power is None or args.ts is None:
            raise UsageError("tsla disturb noise needs --power and --ts (or --off)")
        if not args.power >= 0:
            raise UsageError(f"--power={args.power!r} is invalid: it must be >= 0")
        if not args.ts > 0:
            raise UsageError(f"--ts={args.ts!r} is invalid: it must be > 0 s")
        params = [("noise.power", float(args.power)), ("noise.ts", float(args.ts))]
        if args.seed is not None:
            params.append(("noise.seed", int(args.seed)))
        if args.target is not None:
            params.append(("noise.target", args.target))
        stop = math.inf if args.stop is None else float(args.stop)
        params += [("noise.stop", stop), ("noise.start", -1.0), ("noise.enabled", True)]
    print(drive(args.node, params, fire=False, timeout=args.timeout))
    return 0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``tsla disturb impulse`` and ``tsla disturb noise``."""
    parser = subparsers.add_parser(
        "disturb", help="fire an impulse or switch noise on a running graph",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="disturb_command", metavar="KIND", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--target", choices=("cart", "pole"),
                       help="cart (force, N) or pole (hinge torque, N m); default: the "
                            "node's current setting")
        p.add_argument("--node", default=DISTURBANCE_NODE,
                       help="disturbance node name (default: %(default)s)")
        p.add_argument("--timeout", type=SECONDS, default=5.0,
                       help="seconds to wait for the node (default: %(default)s)")

    imp = sub.add_parser("impulse", help="fire one impulse at the node's next sample")
    imp.add_argument("--magnitude", type=number(-LIMITS.force, LIMITS.force), required=True,
                     help="amplitude: N on the cart, N m on the pole hinge")
    imp.add_argument("--width", type=number(0.0, 3600.0, low_open=True, unit="s"),
                     help="width [s] (default: the node's)")
    common(imp)
    imp.set_defaults(func=_impulse)

    noi = sub.add_parser("noise", help="band-limited white noise from the node's next sample")
    noi.add_argument("--power", type=number(0.0, LIMITS.force),
                     help="noise power (variance = power / ts)")
    noi.add_argument("--ts", type=number(0.0, 60.0, low_open=True, unit="s"),
                     help="sample time [s]")
    noi.add_argument("--seed", type=int, help="seed (default: the node's)")
    noi.add_argument("--stop", type=number(0.0, 1e9, unit="s"),
                     help="plant time [s] at which the noise stops (default: never)")
    noi.add_argument("--off", action="store_true", help="switch the noise off")
    common(noi)
    noi.set_defaults(func=_noise)
