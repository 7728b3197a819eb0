"""The sweep file: a grid or seeded Monte Carlo over plant, actuator, delay or disturbance.

This module holds the validated meaning (:class:`SweepSpec`); :mod:`.parser` reads and
checks a file into it, reporting every problem at once with its key path. Example
(``scenarios/sweep_mass_length.yaml``)::

    name: mass_length
    mode: grid                      # or monte_carlo (with samples: and seed:)
    parameters:
      model.pole_mass:   {scale: [0.25, 2.0], count: 41}   # x nominal
      model.pole_length: {scale: [0.25, 2.0], count: 41}
    inertia: rod                    # I = m l^2 / 3 follows m and l (or: fixed)
    controllers: [lqr, pid, pi]     # designed on the nominal plant; or a mapping of options
    disturbance:
      impulse: {target: pole, magnitude: 0.3, width: 0.1, time: 1.0}
    duration: 10.0
    rate_hz: 200.0
    substeps: 5
    track_limit: 1.0

An axis is ``{values: [...]}``, ``{min: a, max: b}`` or ``{scale: [a, b]}`` (factors of the
nominal value); a grid axis adds ``count: n`` (``log: true`` spaces it geometrically);
a Monte Carlo axis is drawn uniformly (log-uniformly with ``log: true``; ``values`` are
drawn as a uniform choice). Integer and categorical parameters take ``values``. The
parameter names are those of :data:`tsla_tools.sweep.params.PARAMETERS` (the plant
node's flat names); ``nominal:`` takes the same names plus ``hardware.profile``.

Other keys: ``samples``/``seed`` (Monte Carlo), ``inertia`` (``rod``/``fixed``),
``controllers`` (a list of registered controllers, or ``name: {options}``: the options
are the record's parameters, e.g. lqr ``Q``, ``R``, ``force_limit``; pid/pi ``kp``, ``ki``,
``kd``, ``n``, ``output_limit``; anfis ``model``, ``force_limit``; see
:mod:`tsla_tools.sweep.controllers`: the design model is the nominal plant; a controller
without a batched form runs on the per-case core),
``disturbance`` (``impulse``: target, magnitude, width, time, or null; ``noise``: power,
ts, seed, target, per_case_seed), ``duration``, ``rate_hz``, ``substeps``,
``track_limit`` (m, ``.inf`` for none), ``onset`` (metrics window start, default the
impulse time), ``chunk_size``, ``format`` (parquet/csv), ``confirm_above`` (runs beyond
which ``--yes`` is needed).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import TypeAlias

import numpy as np

from tsla_controllers import registry
from tsla_msgs_py.formats import JsonObject
from tsla_msgs_py.validation import Problems
from tsla_tools.errors import SweepSchemaError
from tsla_tools.sweep.params import ImpulseDef, NoiseDef, Nominal

DEFAULT_CONFIRM_ABOVE = 200_000
"""Runs (cases x controllers) beyond which a sweep needs ``--yes``."""
AxisValue: TypeAlias = float | str | bool
"""One value of an axis: a number, a choice (``actuator.kind``) or a flag."""
ControllerOptions: TypeAlias = Mapping[str, object]
"""A controller's options in a sweep file (its record's parameters, checked by its spec)."""
MAX_RUNS = 50_000_000
"""Largest sweep accepted at all."""
TOP_KEYS = ("name", "mode", "parameters", "samples", "seed", "inertia", "controllers",
            "nominal", "disturbance", "duration", "rate_hz", "substeps", "track_limit",
            "onset", "chunk_size", "format", "confirm_above")


@dataclass(frozen=True)
class Axis:
    """One swept parameter.

    Attributes
    ----------
    name : str
        Parameter name (see :data:`tsla_tools.sweep.params.PARAMETERS`).
    values : tuple or None
        Explicit values (grid: all of them; Monte Carlo: a uniform choice).
    low, high : float
        Bounds (of the factor if ``scale``).
    count : int
        Grid points (grid mode).
    scale : bool
        Bounds/values are factors of the nominal value.
    log : bool
        Geometric spacing / log-uniform draws.
    """

    name: str
    values: tuple[AxisValue, ...] | None = None
    low: float = math.nan
    high: float = math.nan
    count: int = 0
    scale: bool = False
    log: bool = False


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep (the YAML's meaning; see the module docstring)."""

    name: str
    mode: str
    axes: tuple[Axis, ...]
    controllers: tuple[str, ...]
    controller_options: Mapping[str, ControllerOptions] = field(default_factory=dict)
    nominal: Nominal = field(default_factory=Nominal)
    impulse: ImpulseDef | None = field(default_factory=ImpulseDef)
    noise: NoiseDef | None = None
    samples: int = 0
    seed: int = 0
    inertia: str = "rod"
    duration: float = 10.0
    rate_hz: float = 200.0
    substeps: int = 5
    track_limit: float = 1.0
    onset: float | None = None
    chunk_size: int = 0
    format: str = "parquet"
    confirm_above: int = DEFAULT_CONFIRM_ABOVE
    source: str = "<sweep>"

    @property
    def t0(self) -> float:
        """Start of the metrics window [s]: ``onset``, else the impulse time, else 0."""
        if self.onset is not None:
            return float(self.onset)
        return float(self.impulse.time) if self.impulse is not None else 0.0

    @property
    def n_cases(self) -> int:
        if self.mode == "monte_carlo":
            return self.samples
        return int(np.prod([len(grid_values(a, self)) for a in self.axes]))

    @property
    def n_runs(self) -> int:
        return self.n_cases * len(self.controllers)

    def with_controllers(self, names: tuple[str, ...] | list[str],
                         options: Mapping[str, ControllerOptions] | None = None) -> SweepSpec:
        """A copy running these controllers (e.g. adding ``anfis`` for the report)."""
        p = Problems(SweepSchemaError)
        for i, n in enumerate(names):
            if not registry.known(n):
                p.add(f"controllers[{i}]", f"{n!r} unknown; known: "
                      f"{', '.join(registry.names())}", hint=registry.nearest(n))
        p.raise_if_any(self.source)
        opts = dict(self.controller_options)
        opts.update(options or {})
        return replace(self, controllers=tuple(names),
                       controller_options={k: v for k, v in opts.items() if k in names})

    def to_dict(self) -> JsonObject:
        """Plain data (JSON), the normalised meaning of the file."""
        out = asdict(self)
        out["nominal"] = {"pendulum": self.nominal.pendulum.to_dict(),
                          "actuator": self.nominal.actuator.to_dict(),
                          "sensors": asdict(self.nominal.sensors),
                          "command_delay": self.nominal.command_delay,
                          "initial": list(self.nominal.initial)}
        out["controller_options"] = {k: dict(v) for k, v in self.controller_options.items()}
        out["axes"] = [{**asdict(a), "values": None if a.values is None else list(a.values)}
                       for a in self.axes]
        plain = json.loads(json.dumps(out, default=str))
        assert isinstance(plain, dict)
        return plain

    def digest(self) -> str:
        """SHA-256 of the normalised spec (what ``--resume`` checks), without its path."""
        data = self.to_dict()
        data.pop("source", None)
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def grid_values(axis: Axis, spec: SweepSpec | None = None) -> list[AxisValue]:
    """The grid points of an axis (as factors for a ``scale`` axis)."""
    if axis.values is not None:
        return list(axis.values)
    if axis.log:
        return list(np.geomspace(axis.low, axis.high, axis.count))
    return list(np.linspace(axis.low, axis.high, axis.count))
