"""The regions study: every named controller at every amplifier limit, measured the same way
(:mod:`tsla_tools.analysis.roa.core`), into one :class:`RoaRecord` (JSON round trip), a
markdown table and figures."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tsla_controllers import registry
from tsla_tools.analysis.roa.core import (
    Bisection,
    Criterion,
    RoaPlant,
    largest_phi0,
    law_factory,
    predicate,
    region_map,
)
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

    def to_dict(self) -> dict[str, Any]:
        return {"n": self.n, "p50_s": _num(self.p50), "p99_s": _num(self.p99),
                "max_s": _num(self.max)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Timing:
        return cls(int(d["n"]), *(math.nan if d[k] is None else float(d[k])
                                  for k in ("p50_s", "p99_s", "max_s")))


def _num(v: float) -> float | None:
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class RoaResult:
    """One controller at one amplifier limit."""

    controller: str
    plant: RoaPlant
    options: dict[str, Any]
    from_rest: Bisection
    phis: tuple[float, ...] = ()
    phidots: tuple[float, ...] = ()
    map: tuple[tuple[float, ...], ...] = ()
    timing: Timing = field(default_factory=lambda: Timing.of([]))
    wall_s: float = 0.0

    @property
    def v_max(self) -> float:
        return self.plant.v_max

    def to_dict(self) -> dict[str, Any]:
        return {"controller": self.controller, "display": registry.display(self.controller),
                "plant": self.plant.to_dict(), "options": dict(self.options),
                "from_rest": self.from_rest.to_dict(), "map": {
                    "phi0_rad": list(self.phis), "phidot0_rad_s": list(self.phidots),
                    "recovered": [list(r) for r in self.map]},
                "decision_time": self.timing.to_dict(), "wall_s": self.wall_s}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RoaResult:
        m = d["map"]
        return cls(str(d["controller"]), RoaPlant.from_dict(d["plant"]), dict(d["options"]),
                   Bisection.from_dict(d["from_rest"]), tuple(map(float, m["phi0_rad"])),
                   tuple(map(float, m["phidot0_rad_s"])),
                   tuple(tuple(map(float, r)) for r in m["recovered"]),
                   Timing.from_dict(d["decision_time"]), float(d["wall_s"]))


@dataclass(frozen=True)
class RoaRecord:
    """Every result of a study, with the criterion and the bisection's settings."""

    criterion: Criterion
    steps: int
    results: tuple[RoaResult, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"schema": SCHEMA, "criterion": self.criterion.to_dict(),
                "criterion_text": self.criterion.describe(), "bisection_steps": self.steps,
                "results": [r.to_dict() for r in self.results]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RoaRecord:
        if d.get("schema") != SCHEMA:
            raise ValueError(f"schema {d.get('schema')!r} is not {SCHEMA!r}: is this a "
                             "tsla roa record?")
        return cls(Criterion.from_dict(d["criterion"]), int(d["bisection_steps"]),
                   tuple(RoaResult.from_dict(r) for r in d["results"]))

    def merged(self, other: RoaRecord) -> RoaRecord:
        """Both records' results (``other``'s win for the same controller and ``v_max``).

        Raises
        ------
        ValueError
            The two were measured with different criteria or bisection steps.
        """
        if (other.criterion, other.steps) != (self.criterion, self.steps):
            raise ValueError("the records were measured with different criteria or bisection "
                             "steps: measure them again with the same settings")
        keys = {(r.controller, r.v_max) for r in other.results}
        return replace(self, results=tuple(
            [r for r in self.results if (r.controller, r.v_max) not in keys]
            + list(other.results)))


def measure(names: Sequence[str], v_maxes: Sequence[float], *, criterion: Criterion,
            plant: RoaPlant, phi_max: float, steps: int, grid: Grid | None,
            options: Mapping[str, Mapping[str, Any]] | None = None,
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
            rest = largest_phi0(lambda phi, ok=ok: ok(phi, 0.0), phi_max, steps)  # type: ignore[misc]
            found = "none" if rest.value is None else f"{math.degrees(rest.value):.2f} deg"
            log(f"largest phi0 from rest: {found}")
            phis: list[float] = []
            phidots: list[float] = []
            grid_ok: Any = ()
            if grid is not None:
                phis, phidots = grid.phis(), grid.phidots()
                grid_ok = tuple(tuple(r) for r in region_map(ok, phis, phidots).tolist())
            results.append(RoaResult(name, p, opts[name], rest, tuple(phis), tuple(phidots),
                                     grid_ok, Timing.of(times), time.perf_counter() - start))
    return RoaRecord(criterion, steps, tuple(results))
