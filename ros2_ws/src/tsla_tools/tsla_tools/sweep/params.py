"""The parameters a sweep can vary, their domains, and how a row of values becomes a case.

Names (flat, dotted like the plant node's parameters):

* ``model.<field>`` of :class:`tsla_plant.params.PendulumParams` (cart_mass, pole_mass,
  cart_friction, pole_length, pole_inertia, gravity, and the dry friction of the hardware
  profile, coulomb_friction and static_friction);
* ``actuator.<field>`` of :class:`tsla_plant.actuator.ActuatorParams` (kind, v_max,
  motor_resistance, ..., back_emf_compensation, dac_bits);
* the hardware profile's sensors and delays, with the plant node's flat names
  (:data:`tsla_plant.hardware.SENSOR_NAMES`): ``encoder.cart_resolution``,
  ``encoder.pole_resolution``, ``velocity.filter_order``, ``velocity.cutoff_hz``,
  ``velocity.damping``, ``sensor_noise.cart_std``, ``sensor_noise.pole_std``,
  ``sensor_noise.seed``, ``delay.measurement_ticks``, and ``delay.command_ticks`` (the
  command transport delay [ticks]);
* ``initial.x``, ``initial.xdot``, ``initial.phi``, ``initial.phidot``: the initial
  deviation state (m, m/s, rad, rad/s);
* ``impulse.magnitude``, ``impulse.width``: the impulse test's pulse;
* ``noise.power``: the band-limited white noise's power.

The nominal plant may name a profile (``hardware.profile: ip02``), whose values fill in
whatever the nominal section does not give (:func:`tsla_plant.hardware.resolve`).

**Pendulum inertia.** With ``inertia: rod`` (the default, as
:func:`tsla_tools.analysis.robustness.scaled_pendulum`), the pendulum is a uniform rod:
when the pole mass or length is swept and the inertia is not, ``I = I0 * (k_m * k_l**2)``
with the mass and length factors ``k = value / nominal`` (the scale factor itself for a
``scale`` axis), so ``I = m l^2 / 3`` holds for the CTMS values. ``inertia: fixed`` keeps I.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from tsla_msgs_py import validation
from tsla_msgs_py.formats import ParamValues
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.disturbance import BandLimitedWhiteNoise, DisturbanceSchedule, Impulse
from tsla_plant.hardware import COMMAND_DELAY, MAX_DELAY_TICKS, SENSOR_NAMES
from tsla_plant.params import PHYSICAL_MAX, PendulumParams
from tsla_plant.sensors import SensorParams


@dataclass(frozen=True)
class ParamInfo:
    """One sweepable parameter.

    Attributes
    ----------
    name : str
        Flat name (``model.pole_mass``).
    group : str
        ``model``, ``actuator``, ``delay``, ``initial``, ``impulse`` or ``noise``.
    unit : str
        SI unit for labels.
    kind : str
        ``float``, ``int``, ``choice`` or ``bool``.
    low, high : float
        Domain bounds; ``low_open``/``high_open`` say whether they are excluded.
    choices : tuple of str
        The values of a ``choice`` parameter.
    """

    name: str
    group: str
    unit: str
    kind: str = "float"
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()

    def domain_text(self) -> str:
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        if self.kind == "bool":
            return "true or false"
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        what = "an integer" if self.kind == "int" else "a number"
        return f"{what} in {lo}{self.low:g}, {self.high:g}{hi}"

    def contains(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.kind == "int" and value != int(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below


_MODEL_UNITS = {"cart_mass": "kg", "pole_mass": "kg", "cart_friction": "N s/m",
                "pole_length": "m", "pole_inertia": "kg m^2", "gravity": "m/s^2",
                "coulomb_friction": "N", "static_friction": "N"}
_ACT_UNITS = {"motor_resistance": "ohm", "torque_constant": "N m/A",
              "back_emf_constant": "V s/rad", "gear_ratio": "-", "pinion_radius": "m",
              "gearbox_efficiency": "-", "motor_efficiency": "-", "v_max": "V"}


_SENSOR_DOMAINS: dict[str, tuple[str, str, float, float, bool]] = {
    "encoder.cart_resolution": ("m/count", "float", 0.0, math.inf, False),
    "encoder.pole_resolution": ("rad/count", "float", 0.0, math.inf, False),
    "velocity.filter_order": ("-", "int", 0.0, 2.0, False),
    "velocity.cutoff_hz": ("Hz", "float", 0.0, math.inf, True),
    "velocity.damping": ("-", "float", 0.0, 10.0, True),
    "sensor_noise.cart_std": ("m", "float", 0.0, math.inf, False),
    "sensor_noise.pole_std": ("rad", "float", 0.0, math.inf, False),
    "sensor_noise.seed": ("-", "int", 0.0, 2.0**32 - 1, False),
    "delay.measurement_ticks": ("ticks", "int", 0.0, float(MAX_DELAY_TICKS), False),
}
"""Unit, kind and domain (low, high, low excluded) of each sensor parameter."""


def _table() -> dict[str, ParamInfo]:
    out: dict[str, ParamInfo] = {}
    for f in fields(PendulumParams):
        if f.name not in _MODEL_UNITS:
            continue  # a field this table does not know yet: not sweepable
        nonneg = f.name in ("cart_friction", "coulomb_friction", "static_friction")
        # the plant's own bound (PendulumParams refuses beyond it): a case past it would
        # fail mid-run, after chunks and the manifest were written
        out[f"model.{f.name}"] = ParamInfo(f"model.{f.name}", "model", _MODEL_UNITS[f.name],
                                           low=0.0, high=PHYSICAL_MAX, low_open=not nonneg)
    for f in fields(ActuatorParams):
        name = f"actuator.{f.name}"
        if f.name == "kind":
            out[name] = ParamInfo(name, "actuator", "-", "choice",
                                  choices=tuple(k.value for k in ActuatorKind))
        elif f.name == "back_emf_compensation":
            out[name] = ParamInfo(name, "actuator", "-", "bool")
        elif f.name == "dac_bits":
            out[name] = ParamInfo(name, "actuator", "bits", "int", low=0.0, high=32.0)
        elif f.name not in _ACT_UNITS:
            continue
        elif f.name.endswith("efficiency"):
            out[name] = ParamInfo(name, "actuator", "-", low=0.0, high=1.0, low_open=True)
        else:
            out[name] = ParamInfo(name, "actuator", _ACT_UNITS[f.name], low=0.0, low_open=True)
    top = float(MAX_DELAY_TICKS)
    out[COMMAND_DELAY] = ParamInfo(COMMAND_DELAY, "delay", "ticks", "int", low=0.0, high=top)
    for flat, (unit, kind, lo, hi, lo_open) in _SENSOR_DOMAINS.items():
        if flat in SENSOR_NAMES:
            out[flat] = ParamInfo(flat, "sensor", unit, kind, lo, hi, lo_open)
    for key, unit in (("x", "m"), ("xdot", "m/s"), ("phidot", "rad/s")):
        out[f"initial.{key}"] = ParamInfo(f"initial.{key}", "initial", unit)
    out["initial.phi"] = ParamInfo("initial.phi", "initial", "rad", low=-math.pi, high=math.pi)
    out["impulse.magnitude"] = ParamInfo("impulse.magnitude", "impulse", "N or N m")
    out["impulse.width"] = ParamInfo("impulse.width", "impulse", "s", low=0.0, low_open=True)
    out["noise.power"] = ParamInfo("noise.power", "noise", "N^2 s or (N m)^2 s", low=0.0)
    return out


PARAMETERS: dict[str, ParamInfo] = _table()
"""Every sweepable parameter by name."""


def nearest(name: str) -> str | None:
    """The known parameter name closest to ``name`` (the kit's "did you mean"), else one
    whose last part is ``name``'s (``pole_length`` -> ``model.pole_length``), or None."""
    close = validation.nearest(name, PARAMETERS)
    if close is None:
        tail = str(name).rsplit(".", 1)[-1]
        close = next((k for k in PARAMETERS if k.rsplit(".", 1)[-1] == tail), None)
    return close


@dataclass(frozen=True)
class ImpulseDef:
    """The impulse test (two cascaded steps), as ``tsla_plant.disturbance.Impulse``."""

    target: str = "pole"
    magnitude: float = 0.3
    width: float = 0.1
    time: float = 1.0

    def impulse(self, magnitude: float | None = None, width: float | None = None) -> Impulse:
        return Impulse(amplitude=self.magnitude if magnitude is None else magnitude,
                       width=self.width if width is None else width, target=self.target,
                       time=self.time)


@dataclass(frozen=True)
class NoiseDef:
    """Band-limited white noise (Simulink semantics); ``per_case_seed``: seed + case index."""

    power: float
    ts: float
    seed: int = 23341
    target: str = "cart"
    per_case_seed: bool = False

    def noise(self, power: float | None = None, case: int = 0) -> BandLimitedWhiteNoise:
        seed = self.seed + (case if self.per_case_seed else 0)
        return BandLimitedWhiteNoise(self.power if power is None else power, self.ts,
                                     seed=seed, target=self.target)


@dataclass(frozen=True)
class Nominal:
    """The nominal plant the controllers are designed on, and the sweep's base case."""

    pendulum: PendulumParams = field(default_factory=PendulumParams)
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    command_delay: int = 0
    initial: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def value(self, name: str, impulse: ImpulseDef | None, noise: NoiseDef | None) -> Any:
        """The nominal value of a parameter (``None`` where it has none)."""
        group, _, key = name.partition(".")
        if group == "model":
            return getattr(self.pendulum, key)
        if group == "actuator":
            v = getattr(self.actuator, key)
            return v.value if isinstance(v, ActuatorKind) else v
        if name == COMMAND_DELAY:
            return self.command_delay
        if name in SENSOR_NAMES:
            return getattr(self.sensors, SENSOR_NAMES[name])
        if group == "initial":
            return self.initial[("x", "xdot", "phi", "phidot").index(key)]
        if group == "impulse":
            return None if impulse is None else getattr(impulse, key)
        if group == "noise":
            return None if noise is None else getattr(noise, key)
        return None


@dataclass(frozen=True)
class CaseInputs:
    """What the batched core needs for a set of cases (lists of length N)."""

    pendulums: list[PendulumParams]
    actuators: list[ActuatorParams]
    sensors: list[SensorParams] | None
    delays: np.ndarray
    initial_states: np.ndarray
    schedules: list[DisturbanceSchedule] | DisturbanceSchedule | None


def build_cases(rows: Mapping[str, np.ndarray], factors: Mapping[str, np.ndarray],
                case_index: np.ndarray, nominal: Nominal, impulse: ImpulseDef | None,
                noise: NoiseDef | None, inertia: str = "rod") -> CaseInputs:
    """Turn columns of parameter values into the per-case records.

    Parameters
    ----------
    rows : mapping name -> (N,) array
        The swept parameters' values per case.
    factors : mapping name -> (N,) array
        For ``scale`` axes, the factor of the nominal value (used by the rod inertia).
    case_index : (N,) ints
        Global case numbers (for per-case noise seeds).
    """
    n = len(case_index)
    model_keys = [k for k in rows if k.startswith("model.")]
    act_keys = [k for k in rows if k.startswith("actuator.")]
    p0 = nominal.pendulum
    rod = (inertia == "rod" and "model.pole_inertia" not in rows
           and ("model.pole_mass" in rows or "model.pole_length" in rows))

    def factor(name: str, i: int, base: float) -> float:
        if name in factors:
            return float(factors[name][i])
        return float(rows[name][i]) / base if name in rows else 1.0

    pendulums: list[PendulumParams] = []
    actuators: list[ActuatorParams] = []
    for i in range(n):
        changes: dict[str, float] = {k[6:]: float(rows[k][i]) for k in model_keys}
        if rod:
            km = factor("model.pole_mass", i, p0.pole_mass)
            kl = factor("model.pole_length", i, p0.pole_length)
            changes["pole_inertia"] = p0.pole_inertia * (km * kl**2)
        pendulums.append(p0.replace(**changes) if changes else p0)
        if act_keys:
            achanges: ParamValues = {}  # actuator.* of this case, by field
            for k in act_keys:
                v = rows[k][i]
                key = k[9:]
                achanges[key] = (ActuatorKind.parse(str(v)) if key == "kind" else
                                 bool(v) if key == "back_emf_compensation" else
                                 int(v) if key == "dac_bits" else float(v))
            actuators.append(replace(nominal.actuator, **achanges))
        else:
            actuators.append(nominal.actuator)
    delays = (np.asarray(rows[COMMAND_DELAY], dtype=np.int64) if COMMAND_DELAY in rows
              else np.full(n, nominal.command_delay, dtype=np.int64))
    sensor_keys = [k for k in rows if k in SENSOR_NAMES]
    sensors: list[SensorParams] | None = None
    if sensor_keys:
        sensors = []
        for i in range(n):
            schanges: ParamValues = {  # the sensor parameters of this case, by field
                SENSOR_NAMES[k]: (int(rows[k][i]) if PARAMETERS[k].kind == "int"
                                  else float(rows[k][i])) for k in sensor_keys}
            sensors.append(replace(nominal.sensors, **schanges))
    elif not nominal.sensors.exact:
        sensors = [nominal.sensors] * n
    init = np.tile(np.asarray(nominal.initial, dtype=float), (n, 1))
    for j, key in enumerate(("x", "xdot", "phi", "phidot")):
        if f"initial.{key}" in rows:
            init[:, j] = np.asarray(rows[f"initial.{key}"], dtype=float)
    init[:, 2] = init[:, 2] + math.pi  # deviation phi -> measured theta
    per_case = (any(k in rows for k in ("impulse.magnitude", "impulse.width", "noise.power"))
                or (noise is not None and noise.per_case_seed))
    schedules: list[DisturbanceSchedule] | DisturbanceSchedule | None
    if not per_case:
        schedules = _schedule(impulse, noise, None, None, None, 0)
    else:
        schedules = [_schedule(impulse, noise, _get(rows, "impulse.magnitude", i),
                               _get(rows, "impulse.width", i), _get(rows, "noise.power", i),
                               int(case_index[i])) for i in range(n)]
    return CaseInputs(pendulums, actuators, sensors, delays, init, schedules)


def _get(rows: Mapping[str, np.ndarray], name: str, i: int) -> float | None:
    return float(rows[name][i]) if name in rows else None


def _schedule(impulse: ImpulseDef | None, noise: NoiseDef | None, magnitude: float | None,
              width: float | None, power: float | None, case: int) -> DisturbanceSchedule:
    imps = [] if impulse is None else [impulse.impulse(magnitude, width)]
    return DisturbanceSchedule(imps, None if noise is None else noise.noise(power, case))


def label(name: str, scaled: bool) -> str:
    """Axis label of a parameter (``pole mass m [kg]`` or ``pole mass (x nominal)``)."""
    info = PARAMETERS.get(name)
    text = name.split(".", 1)[-1].replace("_", " ")
    if scaled:
        return f"{text} (× nominal)"
    unit = info.unit if info is not None else ""
    return f"{text} [{unit}]" if unit and unit != "-" else text


def check_values(name: str, values: Sequence[object]) -> str | None:
    """Why ``values`` are outside the parameter's domain, or None if they are all inside."""
    info = PARAMETERS[name]
    for v in values:
        if info.kind == "choice":
            if str(v) not in info.choices:
                return f"{v!r} is not {info.domain_text()}"
        elif info.kind == "bool":
            if not isinstance(v, (bool, np.bool_)):
                return f"{v!r} is not {info.domain_text()}"
        elif isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.number)):
            return f"{v!r} is not a number"
        elif not info.contains(float(v)):
            return f"{v!r} is outside the domain: it must be {info.domain_text()}"
    return None
