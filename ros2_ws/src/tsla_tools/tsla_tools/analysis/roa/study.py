"""The regions study: every named controller at every amplifier limit, measured the same way
(:mod:`tsla_tools.analysis.roa.core`), into one :class:`RoaRecord` (JSON round trip), a
markdown table and figures."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from tsla_controllers import registry
from tsla_msgs_py.formats import JsonObject, ParamValues
from tsla_tools.analysis.roa.core import (
    Bisection,
    Criterion,
    Predicate,
    RoaPlant,
    largest_phi0,
    law_factory,
    predicate,
    region_map,
)
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.types import Progress

SCHEMA = "tsla.roa/1"
"""The record's schema tag."""


@dataclass(frozen=True)
class Grid:
    """The 2-D map's grid: ``phi_0`` in ``[0, phi_max]`` (``n_phi`` points) and ``phidot_0``
    in ``[-phidot_max, phidot_max]`` (``n_phidot`` points) [rad, rad/s]."""

    phi_max: float = math.radians(60.0)
    n_phi: int = 9
    phidot_max: float = 3.0
    n_phidot: int = 7

    def __post_init__(self) -> None:
        if not (self.phi_max > 0 and self.phidot_max >= 0 and self.n_phi >= 2
                and self.n_phidot >= 1):
            raise ValueError(f"map grid {self} is invalid: give phi_max > 0, phidot_max >= 0, "
                             "n_phi >= 2, n_phidot >= 1")

    def phis(self) -> list[float]:
        return [float(v) for v in np.linspace(0.0, self.phi_max, self.n_phi)]

    def phidots(self) -> list[float]:
        if self.n_phidot == 1:
            return [0.0]
        return [float(v) for v in np.linspace(-self.phidot_max, self.phidot_max,
                                              self.n_phidot)]


@dataclass(frozen=True)
class Timing:
    """Wall time per decision (one ``compute`` call) over every trial [s]."""

    n: int
    p50: float
    p99: float
    max: float

    @classmethod
    def of(cls, times: Sequence[float]) -> Timing:
        if not times:
            return cls(0, math.nan, math.nan, math.nan)
        p50, p99 = np.percentile(np.asarray(times), [50, 99])
        return cls(len(times), float(p50), float(p99), float(max(times)))

    def to_dict(self) -> JsonObject:
        return {"n": self.n, "p50_s": _num(self.p50), "p99_s": _num(self.p99),
                "max_s": _num(self.max)}

    @classmethod
    def from_dict(cls, data: object, where: str = "decision_time", source: str = "<record>"
                  ) -> Timing:
        """The timing of ``to_dict`` (null: NaN; :class:`~tsla_tools.errors.RecordError`
        naming a missing, unknown or mistyped key)."""
        f = Fields(data, where, source)
        t = cls(f.int_("n"), f.float_("p50_s"), f.float_("p99_s"), f.float_("max_s"))
        f.done()
        return t


def _num(v: float) -> float | None:
    return v if math.isfinite(v) else None


def _from_rest(ok: Predicate) -> Callable[[float], bool]:
    """``ok`` along ``phi_0`` from rest."""
    return lambda phi: ok(phi, 0.0)


def _row(f: Fields, row: object, i: int) -> list[object]:
    """Row ``i`` of the map's ``recovered``: a list."""
    if not isinstance(row, list):
        raise f.error(f"recovered[{i}]", f"expected a list, got {row!r}")
    return row


@dataclass(frozen=True)
class RoaResult:
    """One controller at one amplifier limit."""

    controller: str
    plant: RoaPlant
    options: ParamValues
    from_rest: Bisection
    phis: tuple[float, ...] = ()
    phidots: tuple[float, ...] = ()
    map: tuple[tuple[float, ...], ...] = ()
    timing: Timing = field(default_factory=lambda: Timing.of([]))
    wall_s: float = 0.0

    @property
    def v_max(self) -> float:
        return self.plant.v_max

    def to_dict(self) -> JsonObject:
        return {"controller": self.controller, "display": registry.display(self.controller),
                "plant": self.plant.to_dict(), "options": dict(self.options),
                "from_rest": self.from_rest.to_dict(), "map": {
                    "phi0_rad": list(self.phis), "phidot0_rad_s": list(self.phidots),
                    "recovered": [list(r) for r in self.map]},
                "decision_time": self.timing.to_dict(), "wall_s": self.wall_s}

    @classmethod
    def from_dict(cls, data: object, where: str = "result", source: str = "<record>"
                  ) -> RoaResult:
        """The result of ``to_dict`` (:class:`~tsla_tools.errors.RecordError` naming a
        missing, unknown or mistyped key)."""
        f = Fields(data, where, source)
        f.raw("display")  # derived from the controller's name
        m = f.obj("map")
        rows = tuple(tuple(m.as_float(v, f"recovered[{i}]") for v in _row(m, row, i))
                     for i, row in enumerate(m.list_("recovered")))
        result = cls(f.str_("controller"),
                     RoaPlant.from_dict(f.raw("plant"), f.path("plant"), source),
                     dict(f.obj("options").data),
                     Bisection.from_dict(f.raw("from_rest"), f.path("from_rest"), source),
                     m.floats("phi0_rad"), m.floats("phidot0_rad_s"), rows,
                     Timing.from_dict(f.raw("decision_time"), f.path("decision_time"), source),
                     f.float_("wall_s"))
        m.done()
        f.done()
        return result


@dataclass(frozen=True)
class RoaRecord:
    """Every result of a study, with the criterion and the bisection's settings."""

    criterion: Criterion
    steps: int
    results: tuple[RoaResult, ...]

    def to_dict(self) -> JsonObject:
        return {"schema": SCHEMA, "criterion": self.criterion.to_dict(),
                "criterion_text": self.criterion.describe(), "bisection_steps": self.steps,
                "results": [r.to_dict() for r in self.results]}

    @classmethod
    def from_dict(cls, data: object, source: str = "<record>") -> RoaRecord:
        """The record of ``to_dict``.

        Raises
        ------
        tsla_tools.errors.RecordError
            Another schema (is this a ``tsla roa`` record?), or a key missing, unknown or
            mistyped (the message names ``source`` and the key's path).
        """
        f = Fields(data, source=source)
        if f.raw("schema", None) != SCHEMA:
            raise f.error("schema", f"{f.data.get('schema')!r} is not {SCHEMA!r}: is this a "
                          "tsla roa record?")
        f.raw("criterion_text")  # derived from the criterion
        rec = cls(Criterion.from_dict(f.raw("criterion"), source=source),
                  f.int_("bisection_steps"),
                  tuple(RoaResult.from_dict(r.data, r.where, source) for r in f.objs("results")))
        f.done()
        return rec

    def merged(self, other: RoaRecord) -> RoaRecord:
        """Both records' results (``other``'s win for the same controller and ``v_max``).

        Raises
        ------
        ValueError
            The two were measured with different criteria, bisection steps or hardware
            profiles.
        """
        if (other.criterion, other.steps) != (self.criterion, self.steps):
            raise ValueError("the records were measured with different criteria or bisection "
                             "steps: measure them again with the same settings")
        profiles = sorted({r.plant.hardware for r in (*self.results, *other.results)})
        if len(profiles) > 1:
            raise ValueError(f"the records were measured on different hardware profiles "
                             f"({', '.join(profiles)}): merge records of one profile")
        keys = {(r.controller, r.v_max) for r in other.results}
        return replace(self, results=tuple(
            [r for r in self.results if (r.controller, r.v_max) not in keys]
            + list(other.results)))


def measure(names: Sequence[str], v_maxes: Sequence[float], *, criterion: Criterion,
            plant: RoaPlant, phi_max: float, steps: int, grid: Grid | None,
            options: Mapping[str, ParamValues] | None = None,
            progress: Progress | None = None) -> RoaRecord:
    """Largest ``phi_0`` from rest and (with ``grid``) the 2-D map of each controller at each
    ``v_max`` [V] on ``plant`` (its ``v_max`` replaced).

    Raises
    ------
    tsla_tools.errors.StudyError
        An unknown controller (with the nearest known one), or options it refuses; raised
        before any trial runs.
    """
    opts = {n: dict((options or {}).get(n, {})) for n in names}
    plants = [replace(plant, v_max=float(v)) for v in v_maxes]
    factories = {(n, p.v_max): law_factory(n, p, opts[n]) for n in names for p in plants}
    results = []
    for p in plants:
        for name in names:
            start = time.perf_counter()
            times: list[float] = []

            def log(line: str, name: str = name, p: RoaPlant = p) -> None:
                if progress is not None:
                    progress(f"{name} @ ±{p.v_max:g} V: {line}")
            ok = predicate(p, factories[name, p.v_max], criterion, times, log)
            rest = largest_phi0(_from_rest(ok), phi_max, steps)
            found = "none" if rest.value is None else f"{math.degrees(rest.value):.2f} deg"
            log(f"largest phi0 from rest: {found}")
            phis: list[float] = []
            phidots: list[float] = []
            grid_ok: tuple[tuple[float, ...], ...] = ()
            if grid is not None:
                phis, phidots = grid.phis(), grid.phidots()
                grid_ok = tuple(tuple(r) for r in region_map(ok, phis, phidots).tolist())
            results.append(RoaResult(name, p, opts[name], rest, tuple(phis), tuple(phidots),
                                     grid_ok, Timing.of(times), time.perf_counter() - start))
    return RoaRecord(criterion, steps, tuple(results))
