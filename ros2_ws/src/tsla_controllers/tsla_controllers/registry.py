"""The one registry of controllers: every name the graph, the CLI and the report use.

A controller is a :class:`ControllerRecord`, found through the Python entry-point group
``tsla.controllers`` (:data:`GROUP`): an entry ``mine = my_pkg.law:RECORD`` loads to the
record of the controller ``mine``. The five built-ins (``pi``, ``pid``, ``lqr``, ``anfis``,
``mpc``) register the same way, through this package's own ``setup.py``.

A controller has one name everywhere: its node name, its mux channel, its command topic
(``controllers/<name>/cmd_force``), its key in scenarios, ``metrics.json`` and the results
tree. Only the report's display name differs (the paper calls the stage-2 ANFIS "TS-LA").

Discovery looks at the interpreter's own path (``pip install -e`` plugins, this project's
packages) and at the site-packages of every package a ``colcon build`` installed in the
project's ``ros2_ws/install`` (and in any sourced workspace of ``AMENT_PREFIX_PATH``), which
it appends to ``sys.path`` so that their records load. A plugin that fails to import, does
not load to a :class:`ControllerRecord`, reuses a name, or whose parameter defaults fail
its own spec is skipped with one warning line naming it and its entry point (once per
process); it never takes its caller down. Plain data, no ROS import.
"""

from __future__ import annotations

import logging
import math
import os
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tsla_controllers.errors import UnknownControllerError
from tsla_msgs_py import validation

if TYPE_CHECKING:
    from tsla_controllers.base import Controller
    from tsla_msgs_py.formats import ParamValues
    from tsla_msgs_py.paramspec import Param, ParamSpec

PACKAGE = "tsla_controllers"
GROUP = "tsla.controllers"
"""The entry-point group of controller records."""
MUX_NONE = "none"
"""The mux's ``active`` value that forwards nothing."""
GENERIC_MODULE = "tsla_controllers.nodes.controller_node"
"""The generic controller node (``python -m`` it with ``--ros-args -p law:=<name>``)."""
GENERIC_EXECUTABLE = "controller"
"""``ros2 run tsla_controllers controller --ros-args -p law:=<name>``."""
NAME_PATTERN = re.compile(r"^[a-z][a-z0-9_]{0,62}$")
"""A controller name: a ROS node name and topic token (lower case, digits, ``_``)."""
PLUGIN_ORDER = 1000
"""Default :attr:`ControllerRecord.order`: after the built-ins, then by name."""
COLOR_CYCLE = ("C5", "C6", "C7", "C8", "C9")
"""Report colours of records without their own (matplotlib's cycle, after the built-ins')."""

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ControllerRecord:
    """One controller: what the graph, the studies and the report need to run and show it.

    Attributes
    ----------
    name : str
        Node name, mux channel, topic ``controllers/<name>/cmd_force``, scenario key
        (:data:`NAME_PATTERN`).
    display : str
        Name in the report's tables and figures.
    description : str
        One line for ``--help`` texts and the node's spec.
    params : tuple of tsla_msgs_py.paramspec.Param
        The law's parameters (ranges, units); the node declares them.
    factory : callable
        ``factory(values) -> Controller``: builds the law from validated values (raises
        ``ValueError``/``OSError`` to refuse them).
    needs_model : bool
        The law needs a trained model file (its ``model`` parameter).
    batched : callable or None
        ``batched(controllers, n)``: the law over a batch of n cases (the sweep's core);
        None: sweeps run the per-case core.
    color : str or None
        Report colour (a matplotlib colour); None: one of :data:`COLOR_CYCLE`.
    order : int
        Position in the report's tables (the built-ins 0-4; plugins keep
        :data:`PLUGIN_ORDER` and sort by name after them).
    node : str or None
        ``module:Class`` of a :class:`~tsla_controllers.nodes.controller_node.ControllerNode`
        subclass with more than the generic node (the MPC's solver diagnostics); None: the
        generic node.
    """

    name: str
    display: str
    description: str
    params: tuple[Param, ...]
    factory: Callable[[ParamValues], Controller]
    needs_model: bool = False
    batched: Callable[[Sequence[Controller], int], Any] | None = None
    color: str | None = None
    order: int = PLUGIN_ORDER
    node: str | None = None

    def spec(self) -> ParamSpec:
        """The law's parameters as a spec named after the controller."""
        from tsla_msgs_py.paramspec import ParamSpec

        return ParamSpec(self.name, tuple(self.params), package=PACKAGE,
                         executable=GENERIC_EXECUTABLE, summary=self.description)


@dataclass(frozen=True)
class Problem:
    """A plugin that was skipped, and why (one line)."""

    entry_point: str
    message: str


@dataclass
class _State:
    records: dict[str, ControllerRecord] | None = None
    sources: dict[str, str] = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)
    warned: set[str] = field(default_factory=set)


_STATE = _State()


# ---------------------------------------------------------------------------- discovery
def workspace_site_dirs() -> list[Path]:
    """The site-packages folders of the packages a ``colcon build`` installed: the
    project's ``ros2_ws/install/*`` (found from this file, or ``TSLA_WORKSPACE``) and
    every prefix of ``AMENT_PREFIX_PATH``."""
    prefixes: list[Path] = []
    roots = [Path(os.environ["TSLA_WORKSPACE"])] if os.environ.get("TSLA_WORKSPACE") else []
    roots += [p for p in Path(__file__).resolve().parents if p.name == "ros2_ws"]
    for root in roots:
        install = root / "install"
        if install.is_dir():
            prefixes += sorted(p for p in install.iterdir() if p.is_dir())
    prefixes += [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    py = f"python{sys.version_info.major}.{sys.version_info.minor}"
    out: list[Path] = []
    for prefix in prefixes:
        site = prefix / "lib" / py / "site-packages"
        if site.is_dir() and site not in out:
            out.append(site)
    return out


def _entry_points() -> list[metadata.EntryPoint]:
    for site in workspace_site_dirs():
        if str(site) not in sys.path:
            sys.path.append(str(site))  # after the source tree: the project's code wins
    seen: set[tuple[str, str]] = set()
    out = []
    for ep in metadata.entry_points(group=GROUP):
        if (ep.name, ep.value) not in seen:  # one distribution found twice (src + install)
            seen.add((ep.name, ep.value))
            out.append(ep)
    return out


def _where(ep: metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    owner = f" of {dist.name}" if dist is not None and getattr(dist, "name", None) else ""
    return f"entry point {ep.name} = {ep.value}{owner} (group {GROUP})"


def check_record(record: ControllerRecord) -> str | None:
    """What is wrong with ``record`` (one line), or None."""
    from tsla_msgs_py.paramspec import Param, ParamSpec

    if not isinstance(record.name, str) or not NAME_PATTERN.match(record.name):
        return (f"name {record.name!r} is not a controller name (lower case letters, digits "
                "and _, starting with a letter)")
    if record.name == MUX_NONE:
        return f"name {MUX_NONE!r} is the mux's 'no controller'"
    if not callable(record.factory):
        return "factory is not callable"
    if record.batched is not None and not callable(record.batched):
        return "batched is neither None nor callable"
    if not all(isinstance(p, Param) for p in record.params):
        return "params must be tsla_msgs_py.paramspec.Param objects"
    if "law" in {p.name for p in record.params}:
        return "'law' is the generic node's own parameter: rename the law's"
    try:
        ParamSpec(record.name, tuple(record.params))  # distinct names
        for p in record.params:
            if not p.required:
                p.convert(p.default)
    except (ValueError, TypeError) as exc:
        return f"invalid parameter default: {exc}"
    return None


def _warn(key: str, line: str) -> None:
    if key in _STATE.warned:
        return
    _STATE.warned.add(key)
    log.warning(line)  # no logging set up: Python's last-resort handler prints it to stderr


def _load() -> dict[str, ControllerRecord]:
    from tsla_msgs_py.errors import ParamError

    if _STATE.records is not None:
        return _STATE.records
    loaded: list[tuple[ControllerRecord, str]] = []
    problems: list[Problem] = []
    for ep in _entry_points():
        where = _where(ep)
        try:
            obj = ep.load()
        except ParamError as exc:
            problems.append(Problem(where, f"invalid parameter default: {exc}"))
            continue
        except (Exception, SystemExit) as exc:  # a plugin's bug must not stop the caller
            problems.append(Problem(where, f"failed to import: {type(exc).__name__}: {exc}"))
            continue
        if not isinstance(obj, ControllerRecord):
            problems.append(Problem(where, f"loads a {type(obj).__name__}, not a "
                                           "tsla_controllers.registry.ControllerRecord"))
            continue
        bad = check_record(obj)
        if bad is None and obj.name != ep.name:
            bad = f"its record is named {obj.name!r}: name the entry point {obj.name}"
        if bad is not None:
            problems.append(Problem(where, bad))
            continue
        loaded.append((obj, where))
    loaded.sort(key=lambda rw: (rw[0].order, rw[0].name, rw[1]))
    records: dict[str, ControllerRecord] = {}
    sources: dict[str, str] = {}
    for rec, where in loaded:
        if rec.name in records:
            if records[rec.name] is not rec:
                problems.append(Problem(where, f"duplicate controller name {rec.name!r} "
                                               f"(kept {sources[rec.name]})"))
            continue
        records[rec.name] = rec
        sources[rec.name] = where
    for p in problems:
        _warn(p.entry_point, f"controller plugin skipped: {p.entry_point}: {p.message}")
    _STATE.records, _STATE.sources, _STATE.problems = records, sources, problems
    return records


def refresh() -> None:
    """Forget the discovered records (tests that add a plugin; a new build)."""
    _STATE.records = None
    _STATE.sources = {}
    _STATE.problems = []


def problems() -> tuple[Problem, ...]:
    """The plugins skipped by discovery (each also warned once)."""
    _load()
    return tuple(_STATE.problems)


def source(name: str) -> str:
    """The entry point the record ``name`` came from."""
    _load()
    get(name)
    return _STATE.sources[name]


# ---------------------------------------------------------------------------- look-ups
def records() -> tuple[ControllerRecord, ...]:
    """Every controller, in the report's order (the built-ins, then plugins by name)."""
    return tuple(_load().values())


def names() -> tuple[str, ...]:
    """Controller names in the report's order."""
    return tuple(_load())


def get(name: str) -> ControllerRecord:
    """The controller called ``name``.

    Raises
    ------
    UnknownControllerError
        Naming the value, the known names and the nearest one.
    """
    found = _load().get(name)
    if found is None:
        raise UnknownControllerError(name, names(), nearest(name))
    return found


def known(name: str) -> bool:
    """Whether a controller ``name`` is registered."""
    return name in _load()


def nearest(name: str, choices: Sequence[str] | None = None) -> str | None:
    """The known name (of ``choices``, by default the controllers) closest to ``name``, for
    "did you mean" hints (:func:`tsla_msgs_py.validation.nearest`), or None."""
    return validation.nearest(name, names() if choices is None else choices)


def display(name: str) -> str:
    """Display name of a controller (unknown names are upper-cased)."""
    found = _load().get(name)
    return found.display if found is not None else name.upper()


def color(name: str) -> str:
    """Report colour of a controller: its record's, else one of :data:`COLOR_CYCLE` picked by
    its place among the records without one (unknown names after them)."""
    recs = _load()
    found = recs.get(name)
    if found is not None and found.color:
        return found.color
    uncoloured = [n for n, r in recs.items() if not r.color]
    i = uncoloured.index(name) if name in uncoloured else len(uncoloured) + sum(map(ord, name))
    return COLOR_CYCLE[i % len(COLOR_CYCLE)]


def order_key(name: str) -> tuple[float, str]:
    """Sort key: the registry's order, then unknown names alphabetically."""
    found = _load().get(name)
    return (list(_load()).index(name) if found is not None else math.inf, name)


def __getattr__(attr: str) -> Any:
    """``NAMES`` and ``CONTROLLERS``: the discovered names and records (read at access)."""
    if attr == "NAMES":
        return names()
    if attr == "CONTROLLERS":
        return records()
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")
