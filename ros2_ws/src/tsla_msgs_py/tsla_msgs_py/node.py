"""``SpecNode``: the base of every TS-LA node; its parameters come from one :class:`ParamSpec`.

What a node gets from it (the ros2/demos pattern, one code path for every node):

* every parameter of the spec is declared, statically typed, with a
  ``ParameterDescriptor``: the description with its unit, a ``FloatingPointRange`` /
  ``IntegerRange`` where the spec bounds a number (``ros2 param describe`` shows it and
  rclpy itself refuses an out-of-range number), ``read_only`` for start-up-only
  parameters, and the requirement in words in ``additional_constraints``;
* start-up values (``-p``, ``--params-file``, ``parameter_overrides``) are validated by
  the spec and :meth:`SpecNode.check` before anything is declared; an invalid one raises
  :class:`~tsla_msgs_py.errors.NodeConfigError` (``run_node`` exits 2 with one line);
* live changes: a pre-set callback converts integers given for doubles (``200`` ->
  ``200.0``, so the typed parameter accepts them), the on-set callback validates
  (spec + :meth:`SpecNode.check`) and returns ``SetParametersResult(successful=False,
  reason=...)`` on error, and the post-set callback applies (:meth:`SpecNode.apply`);
* an override that names no parameter of the node is refused (``NodeConfigError``, with
  the nearest known name) when it was given explicitly: ``-p name:=value`` on the command
  line or ``parameter_overrides``; one that comes only from a ``--params-file`` gets one
  warning line (a file's ``/**:`` section is shared by every node);
* with :attr:`SpecNode.SAMPLE_CLOCK`, sim time from the samples, without a ``/clock``
  reader: the node calls :meth:`SpecNode.advance_clock` with each sample's stamp
  (:mod:`.sim_time`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, ClassVar, Generic, TypedDict, TypeVar, Unpack, cast

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.context import Context
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node
from rclpy.parameter import Parameter

from tsla_msgs_py import validation
from tsla_msgs_py.errors import NodeConfigError
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.paramspec import Param, ParamSpec, ParamType, ParamValue
from tsla_msgs_py.sim_time import SampleTimeSource, install

INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1

if TYPE_CHECKING:  # the default (Python 3.13's TypeVar(default=)) is the checker's only
    from typing_extensions import TypeVar as DefaultedTypeVar

    PreparedT = DefaultedTypeVar("PreparedT", default=None)
else:
    PreparedT = TypeVar("PreparedT")
"""What a node's :meth:`SpecNode.check` prepares for :meth:`SpecNode.apply` (``None``, the
default: nothing)."""

ROS_TYPES: dict[ParamType, Parameter.Type] = {
    ParamType.BOOL: Parameter.Type.BOOL,
    ParamType.INT: Parameter.Type.INTEGER,
    ParamType.DOUBLE: Parameter.Type.DOUBLE,
    ParamType.STRING: Parameter.Type.STRING,
    ParamType.INT_ARRAY: Parameter.Type.INTEGER_ARRAY,
    ParamType.DOUBLE_ARRAY: Parameter.Type.DOUBLE_ARRAY,
    ParamType.STRING_ARRAY: Parameter.Type.STRING_ARRAY,
}
_ARRAYS = {Parameter.Type.BYTE_ARRAY, Parameter.Type.BOOL_ARRAY, Parameter.Type.INTEGER_ARRAY,
           Parameter.Type.DOUBLE_ARRAY, Parameter.Type.STRING_ARRAY}


def descriptor(param: Param, choices: Sequence[str] | None = None) -> ParameterDescriptor:
    """The ROS descriptor of a spec parameter (what ``ros2 param describe`` shows).

    ``additional_constraints`` says what a valid value is in words; for a parameter that
    takes a name it lists the allowed names: the spec's ``choices``, or ``choices`` given
    here (names a node knows only at start-up, :meth:`SpecNode.choices`)."""
    text = f"{param.description} [{param.unit}]" if param.unit else param.description
    constraints = f"must be {param.requirement(None if choices is None else tuple(choices))}"
    if param.startup_only:
        constraints += "; start-up only (restart the node to change it)"
    d = ParameterDescriptor(description=text, additional_constraints=constraints,
                            read_only=param.startup_only, type=ROS_TYPES[param.type].value)
    r = param.range
    if r is not None and (r.low is not None or r.high is not None):
        if param.type is ParamType.DOUBLE:
            d.floating_point_range = [FloatingPointRange(
                from_value=-math.inf if r.low is None else float(r.low),
                to_value=math.inf if r.high is None else float(r.high), step=0.0)]
        elif param.type is ParamType.INT:
            d.integer_range = [IntegerRange(
                from_value=INT64_MIN if r.low is None else math.ceil(r.low),
                to_value=INT64_MAX if r.high is None else math.floor(r.high), step=1)]
    return d


def coerce(param: Param, value: Parameter) -> Parameter:
    """A set request converted to the spec's ROS type where that loses nothing: an integer
    for a double, an integer list for a double list, an empty list of any type."""
    want = ROS_TYPES[param.type]
    got = value.type_
    if got == want:
        return value
    if want == Parameter.Type.DOUBLE and got == Parameter.Type.INTEGER:
        return Parameter(value.name, want, float(value.value))
    if want in _ARRAYS and got in _ARRAYS:
        items = list(value.value)
        if not items:
            return Parameter(value.name, want, [])
        if want == Parameter.Type.DOUBLE_ARRAY and got == Parameter.Type.INTEGER_ARRAY:
            return Parameter(value.name, want, [float(v) for v in items])
    return value


class NodeOptions(TypedDict, total=False):
    """The keyword arguments of ``rclpy.node.Node`` that a node passes on to it."""

    context: Context | None
    cli_args: list[str] | None
    namespace: str | None
    use_global_arguments: bool
    enable_rosout: bool
    start_parameter_services: bool
    parameter_overrides: list[Parameter] | None
    allow_undeclared_parameters: bool
    automatically_declare_parameters_from_overrides: bool
    enable_logger_service: bool


class SpecNode(Node, Generic[PreparedT]):
    """A node whose parameters are declared and validated from a :class:`ParamSpec`.

    ``SpecNode[P]``: its :meth:`check` prepares a ``P`` (a plant configuration, a control
    law) that :attr:`prepared` holds and :meth:`apply` receives; a bare ``SpecNode``
    prepares nothing (``P`` is ``None``).

    Subclasses call ``super().__init__(SPEC)`` first, then read :attr:`values` (the
    validated start-up values) and :attr:`prepared` (what :meth:`check` returned for
    them). They override :meth:`check` for validation across parameters (and for any
    work that can fail, such as loading a model file, so that a live change that would
    break the node is refused instead of crashing it) and :meth:`apply` to make a live
    change effective.

    Parameters
    ----------
    spec : ParamSpec, or a callable ``overrides -> ParamSpec``
        The node's parameters. A callable chooses the spec from the start-up overrides
        (``{name: value}``): the plant's defaults depend on its ``hardware.profile``.
    node_name : str, optional
        Default: ``spec.node`` (``-r __node:=`` remaps it as usual).
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``parameter_overrides``).

    Raises
    ------
    NodeConfigError
        If a start-up value is invalid; the message names it.
    """

    SAMPLE_CLOCK: ClassVar[bool] = False
    """With ``use_sim_time``, the node's clock follows the stamps given to
    :meth:`advance_clock` instead of a ``/clock`` reader (:mod:`.sim_time`). For nodes that
    time everything by their samples; a node with ROS-time timers must keep it False."""

    def __init__(self, spec: ParamSpec | Callable[[ParamValues], ParamSpec],
                 node_name: str | None = None, **kwargs: Unpack[NodeOptions]) -> None:
        if isinstance(spec, ParamSpec):
            super().__init__(node_name or spec.node, **kwargs)
        else:
            if node_name is None:
                raise TypeError("a spec chosen from the overrides needs node_name")
            super().__init__(node_name, **kwargs)
            try:
                spec = spec({n: p.value for n, p in self._parameter_overrides.items()})
            except (ValueError, TypeError) as exc:
                raise NodeConfigError(str(exc)) from None
        self.spec = spec
        self._pending: tuple[ParamValues, set[str], PreparedT] | None = None
        given = {n: p.value for n, p in self._parameter_overrides.items() if n in spec}
        try:
            values = spec.validate(given)
            prepared = self.check(values)
        except NodeConfigError:
            raise
        except (ValueError, TypeError, OSError) as exc:
            raise NodeConfigError(str(exc)) from None
        self.values: ParamValues = values
        self.prepared: PreparedT = prepared
        named = self.choices(values)
        for param in spec:
            self._declare(param, values[param.name], named.get(param.name))
        self.add_pre_set_parameters_callback(self._coerce)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)
        self._check_unknown_overrides(kwargs.get("parameter_overrides") or ())
        self._sample_time: SampleTimeSource | None = install(self) if self.SAMPLE_CLOCK \
            else None

    # ------------------------------------------------------------------ hooks
    def check(self, values: ParamValues) -> PreparedT:
        """Validate ``values`` (every parameter, already type- and range-checked) as a whole
        and prepare what :meth:`apply` needs. Must not change the node; raise ``ValueError``
        (or ``OSError``) with a message naming the parameter to refuse. This default
        prepares nothing: a node that prepares a ``P`` overrides it."""
        return cast(PreparedT, None)

    def apply(self, values: ParamValues, changed: set[str], prepared: PreparedT) -> None:
        """Make a live change effective (``values`` is already :attr:`values`)."""

    def close(self) -> None:
        """Called by ``run_node`` before the node is destroyed."""

    def choices(self, values: ParamValues) -> Mapping[str, Sequence[str]]:
        """Allowed names of string parameters that the spec cannot list (they depend on
        start-up values), by parameter: their descriptors list them. Default: none."""
        return {}

    def advance_clock(self, stamp_ns: int) -> None:
        """The plant time of the sample just handled [ns]: with :attr:`SAMPLE_CLOCK` and
        ``use_sim_time`` the node's clock reads it from now on; otherwise nothing."""
        if self._sample_time is not None:
            self._sample_time.advance(stamp_ns)

    # rclpy leaves these two unannotated: their typed forms, for every node of the packages.
    def get_logger(self) -> RcutilsLogger:
        """The node's logger (``rclpy.node.Node.get_logger``)."""
        logger: RcutilsLogger = Node.get_logger(self)
        return logger

    def destroy_node(self) -> None:
        """Destroy the node (``rclpy.node.Node.destroy_node``)."""
        Node.destroy_node(self)

    # ------------------------------------------------------------------ machinery
    def _declare(self, param: Param, value: ParamValue,
                 choices: Sequence[str] | None = None) -> None:
        d = descriptor(param, choices)
        if param.type.is_array and isinstance(value, tuple) and len(value) == 0:
            # rclpy cannot infer a type from [], so an empty list stays typed but unset
            self.declare_parameter(param.name, ROS_TYPES[param.type], d, ignore_override=True)
        else:
            self.declare_parameter(param.name, list(value) if isinstance(value, tuple) else value,
                                   d, ignore_override=True)

    def _coerce(self, params: list[Parameter]) -> list[Parameter]:
        return [coerce(self.spec[p.name], p) if p.name in self.spec else p for p in params]

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in self.spec}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            values = self.spec.validate({**self.values, **changes})
            prepared = self.check(values)
        except (ValueError, TypeError, OSError) as exc:
            self.get_logger().warning(f"parameter refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = (values, set(changes), prepared)
        return SetParametersResult(successful=True)

    def _post_set(self, params: list[Parameter]) -> None:
        pending, self._pending = self._pending, None
        if pending is None:
            return
        values, changed, prepared = pending
        self.values = values
        self.prepared = prepared
        self.apply(values, changed, prepared)

    def _check_unknown_overrides(self, given: Sequence[Parameter]) -> None:
        unknown = [n for n in self._parameter_overrides if not self.has_parameter(n)]
        if not unknown:
            return
        from tsla_msgs_py import runtime

        explicit = command_line_params(runtime.COMMAND_LINE, self.get_name())
        explicit |= {p.name for p in given}
        parts = []
        for name in unknown:
            parts.append(f"{name!r}{validation.did_you_mean(name, self.spec.names)}")
        refused = [p for name, p in zip(unknown, parts, strict=True) if name in explicit]
        if refused:
            raise NodeConfigError(
                f"{', '.join(refused)} {'is' if len(refused) == 1 else 'are'} not "
                f"{'a parameter' if len(refused) == 1 else 'parameters'} of "
                f"{self.get_name()}; fix or remove the -p (the README lists every parameter "
                f"of {self.spec.node})")
        self.get_logger().warning(
            f"ignoring {', '.join(parts)} from the parameter file: not a parameter of "
            f"{self.get_name()} (ros2 param list /{self.get_name()} shows them)")


def command_line_params(args: Sequence[str], node: str) -> set[str]:
    """Parameter names set with ``-p``/``--param`` in the ``--ros-args`` of ``args``, for
    the node ``node`` (``name:=v``, or ``node:name:=v`` naming this node)."""
    names: set[str] = set()
    ros = False
    words = iter(args)
    for word in words:
        if word == "--ros-args":
            ros = True
        elif word == "--":
            ros = False
        elif ros and word in ("-p", "--param"):
            name, sep, _ = next(words, "").partition(":=")
            if not sep:
                continue
            target, colon, param = name.rpartition(":")
            if not colon:
                names.add(name)
            elif target == node:
                names.add(param)
    return names


def overrides(values: Mapping[str, object]) -> list[Parameter]:
    """``parameter_overrides`` for an in-process node (``Recorder(parameter_overrides=...)``)."""
    out = []
    for name, value in values.items():
        if isinstance(value, (list, tuple)) and not value:
            out.append(Parameter(name, Parameter.Type.STRING_ARRAY, []))
        else:
            out.append(Parameter(name, value=list(value) if isinstance(value, tuple) else value))
    return out
