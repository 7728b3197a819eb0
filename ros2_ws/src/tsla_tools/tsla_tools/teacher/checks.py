"""The checks the teacher scenario's readers share (its sections and its stages'), on the
validation kit (:mod:`tsla_msgs_py.validation`); they import nothing of the scenario, so
that both readers stand on them.

Two forms: the collecting checks (:func:`section`, :func:`real`, :func:`count`,
:func:`registered`, :func:`check_params`) take the key path and a
:class:`~tsla_msgs_py.validation.Problems` and return None after recording what is wrong,
so that :func:`tsla_tools.teacher.scenario.parse` reports every problem of a file at once;
the raising ones (:func:`keys`, :func:`number`, :func:`integer`, :func:`controller`,
:func:`own_params`) take ``"<source>: <key path>"`` and raise the first problem as a
:class:`~tsla_tools.errors.TeacherSchemaError` (a :class:`ScenarioError`) naming it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Collection, Mapping

from tsla_controllers import registry
from tsla_msgs_py.errors import ParamError
from tsla_msgs_py.formats import YamlMapping
from tsla_msgs_py.validation import (
    Problems,
    ValidationError,
    brief,
    join,
    tname,
    unknown_keys,
)
from tsla_msgs_py.validation import integer as _integer
from tsla_msgs_py.validation import number as _number
from tsla_tools.errors import ScenarioError, TeacherSchemaError
from tsla_tools.types import PlantValue

STUDENT = "anfis"
"""The student's controller: the registered ANFIS law, on the model trained on the teacher."""
MODEL_PREFIX = "model."

Doc = Mapping[str, object]
"""A mapping of the decoded file, its keys checked by :func:`section`."""
Options = Mapping[str, object]
"""A controller's parameters or a disturbance's, as the file gives them (checked)."""
Vec4 = tuple[float, float, float, float]


def problems() -> Problems:
    """A collector raising the teacher scenario's error."""
    return Problems(TeacherSchemaError)


# -- collecting -----------------------------------------------------------------------


def section(d: object, path: str, p: Problems, required: Collection[str] = (),
            optional: Collection[str] | None = None) -> Doc | None:
    """A mapping with every ``required`` key and, unless ``optional`` is None (any key),
    no key outside ``required`` and ``optional``."""
    if not isinstance(d, Mapping):
        p.add(path, f"expected a mapping, got {tname(d)} {brief(d)}")
        return None
    for key in sorted(set(required) - set(d)):
        p.add(join(path, key), "missing")
    if optional is not None:
        unknown_keys(d, path, p, sorted({*required, *optional}))
    return {str(k): v for k, v in d.items()}


def real(v: object, path: str, p: Problems, low: float = -math.inf,
         positive: bool = False) -> float | None:
    """A finite number ``>= low`` (``> 0`` if ``positive``)."""
    return _number(v, path, p, 0.0 if positive else low, lo_open=positive)


def count(v: object, path: str, p: Problems, low: int = 0) -> int | None:
    """An integer ``>= low``."""
    return _integer(v, path, p, low)


def registered(v: object, path: str, p: Problems) -> str | None:
    """A registered controller's name (else the nearest one)."""
    if isinstance(v, str) and registry.known(v):
        return v
    p.add(path, f"{brief(v)} is not a registered controller; known: "
          f"{', '.join(registry.names())}", hint=registry.nearest(str(v)))
    return None


def check_params(name: str, params: Doc, path: str, p: Problems) -> None:
    """Record the parameters controller ``name`` does not declare, the design model's (the
    plant is the design model) and invalid values."""
    declared = {q.name: q for q in registry.get(name).params}
    for key, value in params.items():
        where = join(path, key)
        if key.startswith(MODEL_PREFIX):
            p.add(where, f"every controller is designed on the plant: set plant.{key} instead")
        elif key not in declared:
            p.add(where, f"{name} has no parameter {key!r}; it has {sorted(declared)}",
                  hint=registry.nearest(key, list(declared)))
        else:
            try:
                declared[key].convert(value)
            except ParamError as exc:
                p.add(where, str(exc))


def vec4(v: object, path: str, p: Problems) -> Vec4 | None:
    """``[x, xdot, phi, phidot]``: four finite numbers."""
    if not isinstance(v, list) or len(v) != 4:
        p.add(path, f"{brief(v)}: expected [x, xdot, phi, phidot] (4 numbers)")
        return None
    got = [real(x, join(path, i), p) for i, x in enumerate(v)]
    a, b, c, d = got
    if a is None or b is None or c is None or d is None:
        return None
    return (a, b, c, d)


def plant_values(d: Doc, p: Problems) -> dict[str, PlantValue]:
    """The plant's flat values (the plant and the controllers check each where they use it:
    here only that it is a value a plant parameter can have)."""
    out: dict[str, PlantValue] = {}
    for k, v in d.items():
        if isinstance(v, (bool, int, float, str)):
            out[k] = v
        elif isinstance(v, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                         for x in v):
            out[k] = [float(x) for x in v]
        else:
            p.add(join("plant", k), f"{brief(v)} is not a plant parameter's value (a number, "
                  "a string, true/false or a list of numbers)")
    return out


STAGE_TEXT = re.compile(r"(?P<path>[A-Za-z_][\w.\[\]-]*)(?:=(?P<value>.+?))?: (?P<rest>.+)",
                         re.S)


def stage_problem(p: Problems, exc: ScenarioError, source: str) -> None:
    """A stage reader's refusal (:mod:`.stages` raises the first of a section) as a problem."""
    inner = exc.__context__  # a check's error a stage reader wrapped into its own text
    for error in (exc, inner):
        if isinstance(error, ValidationError):
            for path, message in error.problems:
                p.add(path, message)
            return
    text = str(exc).removeprefix(f"{source}: ")
    m = STAGE_TEXT.fullmatch(text)
    if m is None:
        p.add("", text)
    else:
        value = m.group("value")
        p.add(m.group("path"), (f"{value}: " if value else "") + m.group("rest"))


def num(v: object, default: float) -> float:
    """A checked number of a disturbance mapping (``default`` where absent)."""
    if v is None:
        return default
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{brief(v)} is not a number")
    return float(v)


def compared(v: object, path: str, p: Problems) -> tuple[tuple[str, ...], dict[str, Options]]:
    """``comparison.controllers``: a list of names or a mapping name -> parameters; the
    valid names and each one's parameters."""
    items: list[tuple[object, object]] | None = (
        list(v.items()) if isinstance(v, Mapping) else
        [(n, {}) for n in v] if isinstance(v, list) else None)
    if items is None:
        p.add(path, f"{brief(v)}: expected a list of controller names or a mapping "
              "name -> parameters")
        return (), {}
    names: list[str] = []
    options: dict[str, Options] = {}
    for i, (n, opts) in enumerate(items):
        where = join(path, i)
        name = registered(n, where, p)
        if name is None:
            continue
        if name == STUDENT or registry.get(name).needs_model:
            p.add(where, f"{name!r}: a controller that needs a trained model cannot be "
                  f"compared here (the student is the {STUDENT})")
            continue
        if name in names:
            p.add(where, f"{name!r} is named twice")
            continue
        own = section(opts or {}, join(path, name), p)
        if own is None:
            continue
        check_params(name, own, join(path, name), p)
        names.append(name)
        options[name] = dict(own)
    return tuple(names), options


# -- raising (the first problem) ------------------------------------------------------


def _first(where: str, check: Problems) -> None:
    """Raise what ``check`` recorded as one error naming ``where``'s source part."""
    source, sep, _ = where.rpartition(": ")
    check.raise_if_any(source if sep else "teacher scenario")


def _path(where: str) -> str:
    return where.rpartition(": ")[2]


def keys(d: object, where: str, required: set[str], optional: set[str] | None = None
         ) -> YamlMapping:
    """:func:`section` (``optional`` None: only ``required``), raising; the YAML mapping
    itself (its values are the stages' readers' to check)."""
    p = problems()
    section(d, _path(where), p, required, optional or set())
    _first(where, p)
    assert isinstance(d, Mapping)
    return dict(d)


def number(v: object, where: str, low: float = -math.inf, positive: bool = False) -> float:
    """:func:`real`, raising."""
    p = problems()
    out = real(v, _path(where), p, low, positive)
    _first(where, p)
    assert out is not None
    return out


def integer(v: object, where: str, low: int = 0) -> int:
    """:func:`count`, raising."""
    p = problems()
    out = count(v, _path(where), p, low)
    _first(where, p)
    assert out is not None
    return out


def controller(v: object, where: str) -> str:
    """:func:`registered`, raising."""
    p = problems()
    out = registered(v, _path(where), p)
    _first(where, p)
    assert out is not None
    return out


def own_params(name: str, params: Doc, where: str) -> None:
    """:func:`check_params`, raising."""
    p = problems()
    check_params(name, params, _path(where), p)
    _first(where, p)
