"""Declarative node parameters: one :class:`ParamSpec` per node (no ROS import).

A spec lists every parameter of a node once: name, type, default, description, unit,
allowed range or choices, and whether it can be changed while the node runs. The same
spec is used by

* the node (:class:`tsla_msgs_py.node.SpecNode`): it declares the parameters with ROS
  descriptors and validates every value, at start-up and when set live;
* the README's parameter tables (:mod:`tsla_msgs_py.paramdoc`);
* the node's class docstring (:func:`documented`).

Validation is strict: a bool must be a bool (a quoted ``"false"`` is a string), an
integer an integer; integers are accepted for doubles and converted; NaN is refused
unless a parameter allows it, infinity unless it allows it; ranges and choices are
checked. :class:`~tsla_msgs_py.errors.ParamError` names the parameter, the value, the
requirement and what to do.
"""

from __future__ import annotations

import array
import math
import numbers
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import TypeAlias, TypeVar

from tsla_msgs_py import validation
from tsla_msgs_py.errors import ParamError
from tsla_msgs_py.formats import ParamValues

INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
"""The range of a ROS integer parameter (``int64``)."""

__all__ = ["Param", "ParamError", "ParamScalar", "ParamSpec", "ParamType", "ParamValue", "Range",
           "documented", "yaml_text"]

ParamScalar: TypeAlias = bool | int | float | str
"""One validated value of a scalar parameter, or one element of an array parameter."""
ParamValue: TypeAlias = ParamScalar | tuple[ParamScalar, ...]
"""A validated parameter value: a scalar, or an array as a tuple of its elements."""


class ParamType(Enum):
    """The ROS parameter types the graph uses."""

    BOOL = "bool"
    INT = "int"
    DOUBLE = "double"
    STRING = "string"
    INT_ARRAY = "int[]"
    DOUBLE_ARRAY = "double[]"
    STRING_ARRAY = "string[]"

    @property
    def is_array(self) -> bool:
        return self.value.endswith("[]")

    @property
    def element(self) -> ParamType:
        """The scalar type of an array type (the type itself for a scalar)."""
        return ParamType(self.value[:-2]) if self.is_array else self


def _num(v: float) -> str:
    return format(v, "g") if isinstance(v, float) else str(v)


@dataclass(frozen=True)
class Range:
    """An interval of allowed numbers; ``None`` = unbounded; bounds inclusive unless open."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def contains(self, v: float) -> bool:
        if self.low is not None and (v < self.low or (self.low_open and v == self.low)):
            return False
        return not (self.high is not None
                    and (v > self.high or (self.high_open and v == self.high)))

    def text(self) -> str:
        """``(0, 1000]``, ``> 0``, ``>= 0`` or ``""`` (unbounded)."""
        lo, hi = self.low, self.high
        if lo is not None and hi is not None:
            return (f"{'(' if self.low_open else '['}{_num(lo)}, {_num(hi)}"
                    f"{')' if self.high_open else ']'}")
        if lo is not None:
            return f"{'>' if self.low_open else '>='} {_num(lo)}"
        if hi is not None:
            return f"{'<' if self.high_open else '<='} {_num(hi)}"
        return ""


def yaml_text(value: object) -> str:
    """A value as YAML flow text, as it is written after ``-p name:=`` (``.inf``, ``[a, b]``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(value)
    if isinstance(value, str):
        return value if value.strip() and value == value.strip() else f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_text(v) for v in value) + "]"
    return str(value)


def _shown(value: object) -> str:
    if isinstance(value, (list, tuple, array.array)):
        return repr(list(value))
    return repr(value)


@dataclass(frozen=True)
class Param:
    """One parameter of a node.

    Attributes
    ----------
    name : str
        Flat, dotted ROS name (``model.pole_mass``).
    type : ParamType
        ROS type.
    default : object
        Default value (arrays as tuples).
    description : str
        One line, without the unit.
    unit : str
        SI unit (``kg``, ``s``), ``""`` if none.
    range : Range or None
        Allowed numbers (of each element, for numeric arrays).
    choices : tuple of str
        Allowed strings (exact match).
    startup_only : bool
        Read at start-up only (read-only in ROS: a live change is refused).
    allow_nan, allow_inf : bool
        Whether NaN / +-inf are valid numbers for this parameter.
    lengths : tuple of int
        Allowed array lengths (empty: any).
    required : bool
        A string that must not be empty (its default is ``""``).
    hint : str
        What to do, appended to error messages (default: the ``-p`` form of the default).
    """

    name: str
    type: ParamType
    default: ParamValue
    description: str
    unit: str = ""
    range: Range | None = None
    choices: tuple[str, ...] = ()
    startup_only: bool = False
    allow_nan: bool = False
    allow_inf: bool = False
    lengths: tuple[int, ...] = ()
    required: bool = False
    hint: str = ""

    def __post_init__(self) -> None:
        default: object = self.default  # a spec may list an array's default: kept as a tuple
        if self.type.is_array and isinstance(default, Iterable):
            object.__setattr__(self, "default", tuple(default))
        if not self.required:
            self.convert(self.default)  # a spec with an invalid default is a bug: fail early

    # ------------------------------------------------------------------ text
    def requirement(self, choices: tuple[str, ...] | None = None) -> str:
        """What a valid value is, in words (``a finite number > 0 [kg]``).

        ``choices``: the allowed strings when the node knows them only at start-up (the
        mux's ``active``: the graph's controllers and ``none``); default :attr:`choices`."""
        element = self.type.element
        choices = self.choices if choices is None else choices
        if element is ParamType.BOOL:
            text = "true or false (a YAML bool, unquoted)"
        elif element is ParamType.STRING:
            if choices:
                text = "one of " + ", ".join(repr(c) for c in choices)
            else:
                text = "a non-empty string" if self.required else "a string"
        else:
            text = "an integer" if element is ParamType.INT else (
                "a number" if self.allow_inf else "a finite number")
            bounds = self.range.text() if self.range else ""
            text += f" {'in ' if bounds[:1] in '[(' else ''}{bounds}" if bounds else ""
            text += f" [{self.unit}]" if self.unit else ""
        if not self.type.is_array:
            return text
        count = " or ".join(str(n) for n in self.lengths) if self.lengths else "any number of"
        return f"a list of {count} values, each {text}"

    def allowed(self) -> str:
        """The constraint column of the README table."""
        if self.choices:
            return ", ".join(f"`{c}`" for c in self.choices)
        parts = [self.range.text()] if self.range and self.range.text() else []
        if self.lengths:
            parts.append(" or ".join(str(n) for n in self.lengths) + " values")
        if self.required:
            parts.append("required")
        if self.type.element is ParamType.DOUBLE:
            parts.append(".inf allowed" if self.allow_inf else "finite")
        return ", ".join(parts)

    def what_to_do(self) -> str:
        return self.hint or f"e.g. -p {self.name}:={yaml_text(self.default)} (the default)"

    def error(self, value: object) -> ParamError:
        if self.required and isinstance(value, str) and not value.strip():
            return ParamError(f"{self.name} is required: {self.what_to_do()}", self.name, value)
        return ParamError(f"{self.name}={_shown(value)} is invalid: it must be "
                          f"{self.requirement()}; {self.what_to_do()}", self.name, value)

    # ------------------------------------------------------------------ checking
    def convert(self, value: object) -> ParamValue:
        """The validated value (doubles as float, arrays as tuples).

        Raises
        ------
        ParamError
            Naming the parameter, the value, the requirement and what to do.
        """
        if not self.type.is_array:
            return self._scalar(value, value)
        if value is None:  # ``-p name:=[]``: rcl gives an untyped, unset value
            items: list[object] = []
        elif isinstance(value, (str, bytes, bytearray, Mapping)) and len(value) > 0:
            raise self.error(value)
        elif not isinstance(value, Iterable):
            raise self.error(value)
        else:
            try:
                items = list(value)
            except TypeError:
                raise self.error(value) from None
        if self.lengths and len(items) not in self.lengths:
            raise self.error(value)
        return tuple(self._scalar(v, value) for v in items)

    def _scalar(self, v: object, whole: object) -> ParamScalar:
        kind = self.type.element
        if kind is ParamType.BOOL:
            if isinstance(v, bool):
                return v
        elif kind is ParamType.STRING:
            if isinstance(v, str) and (not self.choices or v in self.choices) and (
                    not self.required or self.type.is_array or v.strip()):
                return v
        elif isinstance(v, numbers.Integral) and not isinstance(v, bool):
            if kind is ParamType.INT:
                if not INT64_MIN <= int(v) <= INT64_MAX:
                    raise ParamError(f"{self.name}={_shown(v)} is invalid: a ROS integer "
                                     f"parameter is 64-bit ({INT64_MIN} to {INT64_MAX}); "
                                     f"{self.what_to_do()}", self.name, whole)
                if self.range is None or self.range.contains(int(v)):
                    return int(v)
            else:
                try:
                    return self._double(float(v), whole)
                except OverflowError:  # an integer past the float range
                    raise self.error(whole) from None
        elif kind is ParamType.DOUBLE and isinstance(v, numbers.Real):
            return self._double(float(v), whole)
        raise self.error(whole)

    def _double(self, f: float, whole: object) -> float:
        if math.isnan(f):
            if self.allow_nan:
                return f
            raise self.error(whole)
        if (math.isinf(f) and not self.allow_inf) or (self.range and not self.range.contains(f)):
            raise self.error(whole)
        return f


@dataclass(frozen=True)
class ParamSpec:
    """Every parameter of one node.

    Attributes
    ----------
    node : str
        Default node name.
    params : tuple of Param
        In the order they are declared and documented.
    package, executable : str
        ``ros2 run <package> <executable>``.
    summary : str
        One line for the README.
    """

    node: str
    params: tuple[Param, ...]
    package: str = ""
    executable: str = ""
    summary: str = ""
    _index: dict[str, Param] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        index = {p.name: p for p in self.params}
        if len(index) != len(self.params):
            raise ValueError(f"spec of {self.node}: duplicate parameter names")
        object.__setattr__(self, "_index", index)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._index)

    def __getitem__(self, name: str) -> Param:
        return self._index[name]

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __iter__(self) -> Iterator[Param]:
        return iter(self.params)

    def defaults(self) -> ParamValues:
        return {p.name: p.default for p in self.params}

    def closest(self, name: str, n: int = 5) -> list[str]:
        """Up to ``n`` known names close to ``name``, the closest first (may be empty)."""
        return validation.closest(name, self.names, n)

    def nearest(self, name: str) -> str | None:
        """The known name closest to ``name`` (for "did you mean" hints), or None."""
        return validation.nearest(name, self.names)

    def unknown_error(self, name: str) -> ParamError:
        hint = validation.did_you_mean(name, self.names)
        return ParamError(f"{name!r} is not a parameter of {self.node}{hint}; known: "
                          f"{', '.join(self.names)}", name)

    def validate(self, values: Mapping[str, object]) -> ParamValues:
        """Defaults updated with ``values``, each checked: name -> Python value.

        Raises
        ------
        ParamError
            For the first unknown name or invalid value.
        """
        for name in values:
            if name not in self._index:
                raise self.unknown_error(name)
        return {p.name: p.convert(values[p.name] if p.name in values else p.default)
                if p.name in values or p.required else p.default for p in self.params}

    # ------------------------------------------------------------------ documentation
    def markdown_table(self) -> str:
        """The README table: one row per parameter."""
        rows = ["| parameter | type | default | allowed | unit | set | description |",
                "|---|---|---|---|---|---|---|"]
        for p in self.params:
            default = "(required)" if p.required else f"`{yaml_text(p.default)}`"
            cells = [f"`{p.name}`", p.type.value, default, p.allowed(), p.unit,
                     "start-up" if p.startup_only else "live", p.description]
            rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        return "\n".join(rows)

    def doc_section(self, indent: str = "    ") -> str:
        """A numpydoc ``Parameters`` section (the node's ROS parameters)."""
        lines = ["ROS parameters", "--------------",
                 f"Generated from the spec ``{self.node}`` (:mod:`tsla_msgs_py.paramspec`); "
                 "invalid values are refused with the reason, at start-up (exit code 2) and "
                 "when set live."]
        for p in self.params:
            extra = ", ".join(x for x in (p.unit, p.allowed(),
                                          "start-up only" if p.startup_only else "") if x)
            default = "required" if p.required else f"default {yaml_text(p.default)}"
            lines.append(f"``{p.name}`` ({p.type.value}, {default}{', ' + extra if extra else ''})")
            lines.append(f"    {p.description}")
        return "\n".join(indent + line if line else line for line in lines)


T = TypeVar("T", bound=type)


def documented(spec: ParamSpec) -> Callable[[T], T]:
    """Class decorator: append ``spec``'s parameter section to the class docstring."""

    def wrap(cls: T) -> T:
        cls.__doc__ = (cls.__doc__ or "").rstrip() + "\n\n" + spec.doc_section() + "\n"
        return cls

    return wrap
