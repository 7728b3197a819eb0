"""The sweep's case table, its controllers, and one chunk of work (cases x one controller).

:func:`case_table` enumerates the cases of a :class:`~tsla_tools.sweep.spec.SweepSpec`:
a grid is the Cartesian product of the axes, the first axis varying slowest; a Monte
Carlo sweep draws ``samples`` cases from ``numpy.random.default_rng(seed)``, axis by axis
in the file's order. :func:`make_controllers` builds every controller once, by its
registry record, on the nominal plant. :func:`run_chunk` simulates cases ``[start, stop)``
under one controller on the batched plant (with the record's batched law, or the per-case
law of :mod:`.controllers`) and rates them; it is what the local processes and the Dask workers
run (a top-level function of picklable arguments).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tsla_controllers import registry
from tsla_controllers.base import Controller
from tsla_plant.batch import BatchPlant, simulate
from tsla_plant.batch_inputs import BatchDisturbance
from tsla_plant.batch_sensors import BatchSensors
from tsla_tools.sweep.controllers import TSLA, PerCaseLaw, build
from tsla_tools.sweep.metrics import classify
from tsla_tools.sweep.params import PARAMETERS, build_cases
from tsla_tools.sweep.spec import SweepSpec, grid_values

if TYPE_CHECKING:
    from tsla_plant.batch import BatchTrajectory
    from tsla_plant.batch_inputs import BatchLaw
    from tsla_tools.sweep.controllers import TrainedModel

Batched = Callable[[Sequence[Controller], int], "BatchLaw"]
"""A record's batched form: ``batched(controllers, n)`` -> the law over n cases."""


@dataclass(frozen=True)
class CaseTable:
    """The swept parameters' values of every case.

    Attributes
    ----------
    names : tuple of str
        Swept parameters, in the file's order.
    values : dict name -> ndarray (n,)
        The parameter's value in each case (SI units; strings for ``actuator.kind``).
    factors : dict name -> ndarray (n,)
        For ``scale`` axes, the factor of the nominal value.
    """

    names: tuple[str, ...]
    values: dict[str, np.ndarray]
    factors: dict[str, np.ndarray]

    @property
    def n(self) -> int:
        return len(next(iter(self.values.values()))) if self.values else 0

    def rows(self, start: int, stop: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Values and factors of cases ``[start, stop)``."""
        return ({k: v[start:stop] for k, v in self.values.items()},
                {k: v[start:stop] for k, v in self.factors.items()})


def _typed(name: str, values: Sequence[float | str | bool]) -> np.ndarray:
    kind = PARAMETERS[name].kind
    if kind == "choice":
        return np.array([str(v) for v in values], dtype=object)
    if kind == "bool":
        return np.array(values, dtype=bool)
    if kind == "int":
        return np.array([int(v) for v in values], dtype=np.int64)
    return np.array(values, dtype=float)


def case_table(spec: SweepSpec) -> CaseTable:
    """Every case of the sweep (see the module docstring for the order)."""
    values: dict[str, np.ndarray] = {}
    factors: dict[str, np.ndarray] = {}
    if spec.mode == "grid":
        points = [grid_values(a, spec) for a in spec.axes]
        index = np.meshgrid(*[np.arange(len(p)) for p in points], indexing="ij")
        for axis, pts, idx in zip(spec.axes, points, index):
            col = _typed(axis.name, pts)[idx.ravel()]
            _store(spec, axis.name, axis.scale, col, values, factors)
    else:
        rng = np.random.default_rng(spec.seed)
        n = spec.samples
        for axis in spec.axes:
            if axis.values is not None:
                col = _typed(axis.name, list(axis.values))[rng.integers(len(axis.values), size=n)]
            elif axis.log:
                col = np.exp(rng.uniform(math.log(axis.low), math.log(axis.high), n))
            else:
                col = rng.uniform(axis.low, axis.high, n)
            _store(spec, axis.name, axis.scale, col, values, factors)
    return CaseTable(tuple(a.name for a in spec.axes), values, factors)


def _store(spec: SweepSpec, name: str, scale: bool, col: np.ndarray,
           values: dict[str, np.ndarray], factors: dict[str, np.ndarray]) -> None:
    if scale:
        factors[name] = col.astype(float)
        values[name] = spec.nominal.value(name, spec.impulse, spec.noise) * col.astype(float)
    else:
        values[name] = col


def make_controllers(spec: SweepSpec, anfis: TrainedModel | None = None, *,
                     models: Mapping[str, TrainedModel] | None = None
                     ) -> dict[str, Controller]:
    """Every controller of the spec, built by its record from the sweep file's options and
    designed or trained on the nominal plant (:mod:`.controllers`).

    ``models``: controller name -> trained model (a path; for the ANFIS also an
    :class:`~tsla_controllers.anfis.model.AnfisModel` or
    :class:`~tsla_controllers.anfis_controller.AnfisController`) of a record that
    ``needs_model``, instead of its ``controllers.<name>.model`` option; ``anfis`` is the
    paper's ANFIS's (``models["anfis"]``).

    Raises
    ------
    SweepSpecError
        Naming ``controllers.<name>[.<option>]`` for an invalid option or a missing model.
    """
    given = dict(models or {})
    if anfis is not None:
        given.setdefault(TSLA, anfis)
    out: dict[str, Controller] = {}
    for name in spec.controllers:
        opts = dict(spec.controller_options.get(name, {}))
        where = f"{spec.source}: controllers.{name}"
        out[name] = build(name, opts, spec, given.get(name), where)
    return out


def batched_form(name: str) -> Batched | None:
    """The batched form of controller ``name``, or None (it runs the per-case law)."""
    return registry.get(name).batched


@dataclass(frozen=True)
class ChunkTask:
    """Cases ``[start, stop)`` of a sweep under one controller (picklable)."""

    spec: SweepSpec
    controller_name: str
    controller: Controller
    start: int
    stop: int
    values: dict[str, np.ndarray]
    factors: dict[str, np.ndarray]
    batched: Batched | None = None

    @property
    def key(self) -> str:
        """File-name stem of the chunk's results."""
        return f"{self.controller_name}-{self.start:09d}-{self.stop:09d}"

    @property
    def runs(self) -> int:
        return self.stop - self.start


def simulate_chunk(task: ChunkTask) -> BatchTrajectory:
    """The trajectories of a chunk (for checks; :func:`run_chunk` rates them): the batched
    core, with the record's batched law, or without one the per-case law."""
    spec = task.spec
    idx = np.arange(task.start, task.stop)
    ci = build_cases(task.values, task.factors, idx, spec.nominal, spec.impulse, spec.noise,
                     spec.inertia)
    n_ticks = round(spec.duration * spec.rate_hz)
    if ci.schedules is None or not isinstance(ci.schedules, list):
        dist = BatchDisturbance.shared(ci.schedules, n_ticks, spec.rate_hz)
    else:
        dist = BatchDisturbance.per_case(ci.schedules, n_ticks, spec.rate_hz)
    plant = BatchPlant.from_params(ci.pendulums, ci.actuators)
    law = (PerCaseLaw(task.controller, len(idx)) if task.batched is None
           else task.batched([task.controller], len(idx)))
    sensors = (None if ci.sensors is None
               else BatchSensors(ci.sensors, len(idx), 1.0 / spec.rate_hz))
    return simulate(plant, law, spec.duration, rate_hz=spec.rate_hz, substeps=spec.substeps,
                    initial_state=ci.initial_states, disturbance=dist, delay_ticks=ci.delays,
                    sensor=sensors)


def run_chunk(task: ChunkTask) -> dict[str, np.ndarray]:
    """Simulate and rate one chunk: the table's columns for its cases (one BLAS thread)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        traj = simulate_chunk(task)
        m = classify(traj, task.spec.t0, task.spec.track_limit)
    out: dict[str, np.ndarray] = {
        "case": np.arange(task.start, task.stop, dtype=np.int64),
        "controller": np.full(task.runs, task.controller_name, dtype=object)}
    for name in task.spec.axes:
        out[name.name] = task.values[name.name]
        if name.name in task.factors:
            out[f"{name.name}:scale"] = task.factors[name.name]
    out.update(m.columns())
    return out

