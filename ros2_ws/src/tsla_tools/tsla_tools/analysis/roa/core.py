r"""Regions of attraction of any registered controller, measured on the offline core (no ROS).

Every trial is one run of :func:`tsla_plant.integrate.integrate` (the code path of the graph
in lockstep) on the IP02 actuator (``dc_motor`` at its defaults: the amplifier saturates at
``±v_max``, back-EMF, the back-EMF-compensated force-to-voltage conversion) with the track
limit: the amplifier trips off past ``|x| = track_limit`` and the trial ends there
(``stop_on_trip``). The track's end stops sit at ``|x| = track_end``, by default
:data:`TRACK_END_MARGIN` beyond the trip: a cart that reaches one stops dead there and the
pendulum takes the impulse (:func:`tsla_plant.dynamics.end_stop`), and the trial is lost.
Sensors are exact, no delay, unless the plant names a hardware profile
(:mod:`tsla_plant.hardware`, ``ip02``: encoders, filtered velocities, the DAC, a tick of
command delay, dry friction), which the trial then runs through as the graph's plant does.
Every controller is its registry record's law designed on the same plant
(:func:`tsla_tools.analysis.robustness.controllers.design_factory`): its ``model.*`` are the
plant's, its plant-side parameters (``actuator.*``, ``rate_hz``, ``track_limit``) those of
the trial, the rest its defaults or the options given.

**Recovered** (:func:`recovered`, :class:`Criterion`): the trial from the deviation
``[0, 0, phi_0, phidot_0]`` does not trip the track limit, meets no end stop, stays finite,
and over the last ``settle_window`` seconds of ``duration``

.. math::

    |\operatorname{wrap}(\theta - \pi)| \le \text{settle\_phi}, \qquad
    |x| \le \text{settle\_x},

with ``wrap`` onto :math:`(-\pi, \pi]`: any upright :math:`\theta = \pi + 2\pi j` counts, so
a swing through the bottom that ends at :math:`\theta = 3\pi` is recovered.

**Largest phi_0 from rest** (:func:`largest_phi0`): bisection of ``[0, phi_max]`` on
"recovered from ``[0, 0, phi_0, 0]``" (``steps`` halvings after checking ``phi_max``). The
result is exact for a region that is an interval ``[0, phi*]`` along the ray: then
``phi* in [value, value + resolution)``. Recovery need not be monotone (a swing-through law
may lose a middle start and catch a larger one); the 2-D map (:func:`region_map`) shows it.
By the plant's symmetry (:math:`(\phi, \dot\phi, x, \dot x) \to -(\cdot)`), positive
``phi_0`` stand for both signs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from tsla_controllers import registry
from tsla_controllers.base import Controller
from tsla_msgs_py.formats import JsonObject
from tsla_msgs_py.types import FloatArray
from tsla_plant import hardware as hw
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.integrate import Trajectory, integrate
from tsla_plant.params import PendulumParams
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.types import Progress

if TYPE_CHECKING:
    from tsla_plant.config import PlantConfig
    from tsla_tools.analysis.robustness.controllers import ModelSource

ENV_NAMES = ("actuator.kind", "actuator.v_max", "rate_hz", "track_limit")
"""The plant-side parameters a record may declare that follow the trial's plant."""

TRACK_END_MARGIN = 0.05
"""Default distance [m] from the trip (``track_limit``) to the end stops (``track_end``).

Neither the design card nor the README gives the IP02 track's length; the trip (a limit
switch, or the driver's software limit) is taken to sit a little inside the bumpers, so a
tripped cart coasts 5 cm before it hits them. With the default 0.5 m trip the stops are at
±0.55 m (a 1.1 m stroke)."""


@dataclass(frozen=True)
class RoaPlant:
    """The plant of every trial.

    Attributes
    ----------
    v_max : float
        Amplifier limit [V] (``dc_motor``: the IP02 motor at its defaults).
    track_limit : float
        The amplifier trips off past ``|x|`` = this [m].
    track_end : float
        The end stops [m]: the cart stops dead at ``|x|`` = this (``inf``: none; the default
        NaN puts them :data:`TRACK_END_MARGIN` beyond ``track_limit``).
    rate_hz : float
        Control rate [Hz].
    substeps : int
        RK4 steps per tick.
    model : PendulumParams
        The pendulum (and every law's design model).
    hardware : str
        The plant's hardware profile (``ideal``: exact state, no delay; ``ip02``: its
        sensors, DAC, delay and friction act in the trial; the laws are designed on
        ``model`` as the graph's nodes are).
    """

    v_max: float = 5.0
    track_limit: float = 0.5
    track_end: float = math.nan
    rate_hz: float = 200.0
    substeps: int = 5
    model: PendulumParams = field(default_factory=PendulumParams)
    hardware: str = hw.HardwareProfile.IDEAL.value

    def __post_init__(self) -> None:
        object.__setattr__(self, "hardware", hw.HardwareProfile.parse(self.hardware).value)
        if math.isnan(self.track_end):
            object.__setattr__(self, "track_end", self.track_limit + TRACK_END_MARGIN)
        for name, ok, want in (("v_max", 0 < self.v_max < 1e3, "in (0, 1000) V"),
                               ("track_limit", self.track_limit > 0, "> 0 m (inf: none)"),
                               ("track_end", self.track_end > 0, "> 0 m (inf: none)"),
                               ("rate_hz", 0 < self.rate_hz <= 10_000, "in (0, 10000] Hz"),
                               ("substeps", 1 <= self.substeps <= 100, "in [1, 100]")):
            if not ok:
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid: give a value "
                                 f"{want}")

    @property
    def actuator(self) -> ActuatorParams:
        return ActuatorParams(kind=ActuatorKind.DC_MOTOR, v_max=self.v_max)

    def sensing(self) -> str:
        """What the laws see, for a report: ``exact sensors`` or the profile's parts."""
        if self.hardware == hw.HardwareProfile.IDEAL.value:
            return "exact sensors"
        return (f"the {self.hardware} hardware profile (encoders, filtered velocities, DAC, "
                "a tick of command delay, dry friction)")

    def physics(self) -> PlantConfig:
        """The trial's plant as the plant node reads it: the profile's values for what it
        names (friction, DAC, sensors, delay), this plant's for the rest."""
        from tsla_plant.config import PlantConfig

        profile = hw.PROFILES[hw.HardwareProfile(self.hardware)]
        model = {f"model.{k}": v for k, v in self.model.to_dict().items()
                 if f"model.{k}" not in profile}
        return PlantConfig.from_flat({**model, hw.PROFILE: self.hardware,
                                      "actuator.kind": "dc_motor", "actuator.v_max": self.v_max,
                                      "rate_hz": self.rate_hz, "substeps": self.substeps},
                                     source=f"the {self.hardware} trial plant")

    def env(self) -> dict[str, object]:
        """Values of :data:`ENV_NAMES`: what a law that declares them is given."""
        return {"actuator.kind": "dc_motor", "actuator.v_max": self.v_max,
                "rate_hz": self.rate_hz, "track_limit": self.track_limit}

    def to_dict(self) -> JsonObject:
        return {"v_max": self.v_max, "track_limit": self.track_limit,
                "track_end": self.track_end, "rate_hz": self.rate_hz,
                "substeps": self.substeps, "model": dict(self.model.to_dict()),
                "hardware": self.hardware}

    @classmethod
    def from_dict(cls, data: object, where: str = "plant", source: str = "<record>"
                  ) -> RoaPlant:
        """The plant of ``to_dict`` (a record without ``track_end`` had no end stops).

        Raises
        ------
        tsla_tools.errors.RecordError
            A key missing, unknown or of the wrong type (the message names its path).
        """
        f = Fields(data, where, source)
        plant = cls(f.float_("v_max"), f.float_("track_limit"),
                    f.float_("track_end", "inf"), f.float_("rate_hz"), f.int_("substeps"),
                    PendulumParams.from_mapping(f.obj("model").data),
                    f.str_("hardware", hw.HardwareProfile.IDEAL.value))
        f.done()
        return plant


@dataclass(frozen=True)
class Criterion:
    """When a trial counts as recovered (module docstring).

    Attributes
    ----------
    duration : float
        Trial length T [s].
    settle_window : float
        The last this many seconds are checked [s].
    settle_phi : float
        Band on the angle from the nearest upright [rad].
    settle_x : float
        Band on the cart position [m].
    """

    duration: float = 5.0
    settle_window: float = 0.5
    settle_phi: float = 0.05
    settle_x: float = 0.25

    def __post_init__(self) -> None:
        if not (0 < self.settle_window <= self.duration and self.settle_phi > 0
                and self.settle_x > 0 and math.isfinite(self.duration)):
            raise ValueError(f"criterion {self} is invalid: give 0 < settle_window <= "
                             "duration (finite) and positive bands")

    def describe(self) -> str:
        return (f"no track trip, no end stop, and over the last {self.settle_window:g} s of "
                f"{self.duration:g} s |phi| <= {math.degrees(self.settle_phi):.3g} deg from "
                f"the nearest upright and |x| <= {self.settle_x:g} m")

    def to_dict(self) -> JsonObject:
        return {"duration": self.duration, "settle_window": self.settle_window,
                "settle_phi": self.settle_phi, "settle_x": self.settle_x}

    @classmethod
    def from_dict(cls, data: object, where: str = "criterion", source: str = "<record>"
                  ) -> Criterion:
        """The criterion of ``to_dict`` (:class:`~tsla_tools.errors.RecordError` naming a
        missing, unknown or mistyped key)."""
        f = Fields(data, where, source)
        c = cls(f.float_("duration"), f.float_("settle_window"), f.float_("settle_phi"),
                f.float_("settle_x"))
        f.done()
        return c


def recovered(tr: Trajectory, c: Criterion) -> bool:
    """Whether the trial ``tr`` meets ``c`` (module docstring)."""
    if tr.tripped_at is not None or tr.end_at is not None or tr.t[-1] < c.duration - 1e-9:
        return False
    s = tr.states
    if not np.all(np.isfinite(s)):
        return False
    tail = s[tr.t >= tr.t[-1] - c.settle_window]
    phi = np.angle(np.exp(1j * (tail[:, 2] - math.pi)))
    return bool(np.max(np.abs(phi)) <= c.settle_phi and np.max(np.abs(tail[:, 0])) <= c.settle_x)


class TimedLaw:
    """``law`` as the offline core's callable ``(t, dev) -> force``, timing each decision."""

    def __init__(self, law: Controller, times: list[float]) -> None:
        self.law, self.times = law, times

    def __call__(self, t: float, dev: FloatArray) -> float:
        start = time.perf_counter()
        u = float(self.law.compute(t, dev))
        self.times.append(time.perf_counter() - start)
        return u


LawFactory = Callable[[], Controller]
"""A fresh controller per trial."""


def law_factory(name: str, plant: RoaPlant, options: Mapping[str, object] | None = None,
                anfis: ModelSource | None = None) -> LawFactory:
    """Registered controller ``name`` designed on ``plant`` (module docstring).

    Raises
    ------
    tsla_tools.errors.StudyError
        An unknown name (with the nearest known one), or an option the record refuses.
    """
    from tsla_tools.analysis.robustness.controllers import check_names, design_factory

    check_names([name])
    declared = {p.name for p in registry.get(name).params}
    opts = {k: v for k, v in plant.env().items() if k in declared}
    opts.update(options or {})
    return design_factory(name, plant.model, rate_hz=plant.rate_hz, options=opts, model=anfis)


def trial(plant: RoaPlant, law: Callable[[float, FloatArray], float] | Controller,
          phi0: float, phidot0: float, duration: float) -> Trajectory:
    """One run from rest at the deviation ``[0, 0, phi0, phidot0]`` [rad, rad/s]."""
    start = (0.0, 0.0, math.pi + phi0, phidot0)
    if plant.hardware == hw.HardwareProfile.IDEAL.value:
        return integrate(duration, plant.model, start, law, actuator=plant.actuator,
                         rate_hz=plant.rate_hz, substeps=plant.substeps,
                         track_limit=plant.track_limit, track_end=plant.track_end,
                         stop_on_trip=True)
    cfg = plant.physics()
    return integrate(duration, cfg.model, start, law, actuator=cfg.actuator,
                     rate_hz=plant.rate_hz, substeps=plant.substeps,
                     delay_ticks=cfg.command_delay, sensors=cfg.sensors,
                     track_limit=plant.track_limit, track_end=plant.track_end,
                     stop_on_trip=True)


Predicate = Callable[[float, float], bool]
"""``ok(phi0, phidot0)``: recovered from that start."""


def predicate(plant: RoaPlant, factory: LawFactory, c: Criterion,
              times: list[float] | None = None,
              log: Progress | None = None) -> Predicate:
    """``ok(phi0, phidot0)`` for a controller: a fresh law per trial, its decision times
    appended to ``times`` [s], one ``log`` line per trial."""
    kept: list[float] = [] if times is None else times

    def ok(phi0: float, phidot0: float) -> bool:
        start = time.perf_counter()
        tr = trial(plant, TimedLaw(factory(), kept), phi0, phidot0, c.duration)
        good = recovered(tr, c)
        if log is not None:
            end = ("tripped" if tr.tripped_at is not None else "end stop"
                   if tr.end_at is not None else f"theta_T={tr.states[-1, 2]:.3f}")
            wall = time.perf_counter() - start
            log(f"phi0={math.degrees(phi0):7.2f} deg phidot0={phidot0:+6.2f} rad/s -> "
                f"{'recovered' if good else 'lost':9s} ({end}; {wall:.1f} s)")
        return good
    return ok


@dataclass(frozen=True)
class Bisection:
    """Result of :func:`largest_phi0`.

    Attributes
    ----------
    value : float or None
        Largest ``phi_0`` found recovered [rad]; None: not even ``phi_0 = 0``.
    resolution : float
        Width of the last bracket [rad] (0 when ``phi_max`` itself was recovered).
    phi_max : float
        The upper end searched [rad].
    points : tuple of (float, bool)
        Every ``phi_0`` tried [rad] and its outcome, in order.
    """

    value: float | None
    resolution: float
    phi_max: float
    points: tuple[tuple[float, bool], ...]

    def to_dict(self) -> JsonObject:
        return {"value": self.value, "resolution": self.resolution, "phi_max": self.phi_max,
                "points": [[p, ok] for p, ok in self.points]}

    @classmethod
    def from_dict(cls, data: object, where: str = "from_rest", source: str = "<record>"
                  ) -> Bisection:
        """The result of ``to_dict`` (:class:`~tsla_tools.errors.RecordError` naming a
        missing, unknown or mistyped key)."""
        f = Fields(data, where, source)
        points = []
        for i, item in enumerate(f.list_("points")):
            if not (isinstance(item, list) and len(item) == 2 and isinstance(item[1], bool)):
                raise f.error(f"points[{i}]", f"expected [phi0, recovered], got {item!r}")
            points.append((f.as_float(item[0], f"points[{i}]"), item[1]))
        b = cls(f.opt_float("value"), f.float_("resolution"), f.float_("phi_max"),
                tuple(points))
        f.done()
        return b


def largest_phi0(ok: Callable[[float], bool], phi_max: float, steps: int) -> Bisection:
    """Largest ``phi_0`` in ``[0, phi_max]`` with ``ok(phi_0)``, by bisection (module
    docstring): ``phi_max`` first, then ``0``, then ``steps`` halvings of ``[0, phi_max]``."""
    if not (phi_max > 0 and steps >= 0):
        raise ValueError(f"phi_max={phi_max!r}, steps={steps!r}: give phi_max > 0 [rad] and "
                         "steps >= 0")
    points: list[tuple[float, bool]] = []

    def test(p: float) -> bool:
        good = bool(ok(p))
        points.append((p, good))
        return good
    if test(phi_max):
        return Bisection(phi_max, 0.0, phi_max, tuple(points))
    if not test(0.0):
        return Bisection(None, phi_max, phi_max, tuple(points))
    lo, hi = 0.0, phi_max
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if test(mid):
            lo = mid
        else:
            hi = mid
    return Bisection(lo, hi - lo, phi_max, tuple(points))


def region_map(ok: Predicate, phis: Sequence[float], phidots: Sequence[float]
               ) -> FloatArray:
    """Recovered (1.0) or lost (0.0) on the grid, shape ``(len(phidots), len(phis))``:
    entry ``[i, j]`` is ``ok(phis[j], phidots[i])``."""
    out = np.zeros((len(phidots), len(phis)))
    for i, w in enumerate(phidots):
        for j, p in enumerate(phis):
            out[i, j] = 1.0 if ok(float(p), float(w)) else 0.0
    return out
