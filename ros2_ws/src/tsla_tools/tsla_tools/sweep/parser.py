"""Validation of sweep files into :class:`~tsla_tools.sweep.spec.SweepSpec`.

Every problem is collected (the validation kit, :mod:`tsla_msgs_py.validation`) and
reported at once in one :class:`~tsla_tools.errors.SweepSchemaError` (a
:class:`SweepSpecError`), each line naming the key path
(``parameters.model.pole_mas: unknown parameter (did you mean 'model.pole_mass'?)``); the
file is read with the bounded YAML reader (:func:`tsla_tools.yamlio.load`). See
:mod:`tsla_tools.sweep.spec` for the format.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields, replace
from pathlib import Path

from tsla_controllers import registry
from tsla_msgs_py import validation as v
from tsla_msgs_py.errors import ParamError
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.errors import ParameterError
from tsla_plant.hardware import (
    COMMAND_DELAY,
    PROFILE,
    SENSOR_NAMES,
    command_delay,
    resolve,
    sensor_params,
)
from tsla_plant.params import PendulumParams
from tsla_tools.errors import SweepSchemaError
from tsla_tools.sweep.controllers import options as controller_options
from tsla_tools.sweep.params import (
    PARAMETERS,
    ImpulseDef,
    NoiseDef,
    Nominal,
    check_values,
    nearest,
)
from tsla_tools.sweep.spec import (
    DEFAULT_CONFIRM_ABOVE,
    MAX_RUNS,
    TOP_KEYS,
    Axis,
    ControllerOptions,
    SweepSpec,
)
from tsla_tools.yamlio import load as load_yaml

Doc = Mapping[str, object]
"""A mapping of the decoded file (keys are checked where they are read)."""
AXIS_KEYS = ("values", "min", "max", "scale", "count", "log")
IMPULSE_KEYS = ("target", "magnitude", "width", "time")
NOISE_KEYS = ("power", "ts", "seed", "target", "per_case_seed")
TARGETS = ("pole", "cart")


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (bounded YAML reader)."""
    data = load_yaml(path, "sweep file")
    return parse_spec(data, str(path))


def parse_spec(data: object, source: str = "<sweep>") -> SweepSpec:
    """Validate a mapping (the YAML document); raise one :class:`SweepSchemaError` (a
    :class:`SweepSpecError`) listing every problem."""
    p = _Parser(source)
    spec = p.parse(data)
    p.problems.raise_if_any(source)
    assert spec is not None
    return spec


class _Parser:
    def __init__(self, source: str) -> None:
        self.source = source
        self.problems = v.Problems(SweepSchemaError)

    def err(self, path: str, msg: str, hint: str | None = None) -> None:
        self.problems.add(path, msg, hint=hint)

    def number(self, d: Doc, key: str, path: str, default: float, low: float = -math.inf,
               high: float = math.inf, allow_inf: bool = False) -> float:
        """``d[key]``, a number in [low, high] (finite unless ``allow_inf``), else ``default``."""
        if key not in d:
            return default
        got = v.number(d[key], v.join(path, key), self.problems, low, high,
                       allow_inf=allow_inf)
        return default if got is None else got

    def integer(self, d: Doc, key: str, path: str, default: int, low: int, high: int) -> int:
        """``d[key]``, an integer in [low, high] (``5.0`` counts as 5), else ``default``."""
        if key not in d:
            return default
        got = v.integer(d[key], v.join(path, key), self.problems, low, high, whole_floats=True)
        return default if got is None else got

    def choice(self, d: Doc, key: str, path: str, default: str,
               choices: tuple[str, ...]) -> str:
        """``d[key]``, one of ``choices``, else ``default``."""
        if key not in d:
            return default
        got = v.string(d[key], v.join(path, key), self.problems, choices)
        return default if got is None else got

    def mapping(self, value: object, path: str) -> Doc:
        if value is None:
            return {}
        if not isinstance(value, Mapping):
            self.err(path, f"expected a mapping, got {v.tname(value)} {v.brief(value)}")
            return {}
        return {str(k): x for k, x in value.items()}

    def unknown(self, d: Doc, known: tuple[str, ...], path: str) -> None:
        v.unknown_keys(d, path, self.problems, known)

    def parse(self, data: object) -> SweepSpec | None:
        if not isinstance(data, Mapping):
            self.err("", "a sweep file is a mapping (name:, parameters:, controllers:, ...), "
                     f"got {v.tname(data)}")
            return None
        doc = self.mapping(data, "")
        self.unknown(doc, TOP_KEYS, "")
        mode = self.choice(doc, "mode", "", "grid", ("grid", "monte_carlo"))
        name = doc.get("name", Path(self.source).stem)
        if not isinstance(name, str) or not name:
            self.err("name", f"{v.brief(name)} is invalid: use a non-empty string")
            name = "sweep"
        inertia = self.choice(doc, "inertia", "", "rod", ("rod", "fixed"))
        nominal = self.nominal(self.mapping(doc.get("nominal"), "nominal"))
        impulse, noise = self.disturbance(self.mapping(doc.get("disturbance", {}),
                                                       "disturbance"))
        ctrls, opts = self.controllers(doc.get("controllers"))
        samples = self.integer(doc, "samples", "", 0, 0, MAX_RUNS)
        if mode == "monte_carlo" and samples < 1:
            self.err("samples", "a monte_carlo sweep needs samples: N (>= 1)")
        seed = self.integer(doc, "seed", "", 0, 0, 2**63 - 1)
        spec = SweepSpec(
            name=name, mode=mode, axes=(), controllers=ctrls, controller_options=opts,
            nominal=nominal, impulse=impulse, noise=noise, samples=samples, seed=seed,
            inertia=inertia, duration=self.number(doc, "duration", "", 10.0, 1e-3, 3600),
            rate_hz=self.number(doc, "rate_hz", "", 200.0, 1.0, 1000.0),
            substeps=self.integer(doc, "substeps", "", 5, 1, 1000),
            track_limit=self.number(doc, "track_limit", "", 1.0, 1e-6, math.inf,
                                    allow_inf=True),
            onset=(None if doc.get("onset") is None
                   else self.number(doc, "onset", "", 0.0, 0.0, 3600)),
            chunk_size=self.integer(doc, "chunk_size", "", 0, 0, 1_000_000),
            format=self.choice(doc, "format", "", "parquet", ("parquet", "csv")),
            confirm_above=self.integer(doc, "confirm_above", "", DEFAULT_CONFIRM_ABOVE, 1,
                                       MAX_RUNS),
            source=self.source)
        if not 0 <= spec.t0 < spec.duration:
            self.err("onset", f"the metrics window start {spec.t0:g} s must lie in "
                     f"[0, duration={spec.duration:g}) s")
        axes = self.axes(doc.get("parameters"), spec)
        spec = replace(spec, axes=axes)
        self.nyquist(spec)
        if not self.problems.items and spec.n_runs > MAX_RUNS:
            self.err("parameters", f"{spec.n_runs} runs exceed the limit of {MAX_RUNS}")
        return spec

    def nyquist(self, spec: SweepSpec) -> None:
        """The velocity filter's cut-off must stay below half the control rate."""
        limit = 0.5 * spec.rate_hz
        name = "velocity.cutoff_hz"
        axis = next((a for a in spec.axes if a.name == name), None)
        sens = spec.nominal.sensors
        if axis is None:
            if sens.velocity_order and sens.velocity_cutoff_hz >= limit:
                self.err(f"nominal.{name}", f"{sens.velocity_cutoff_hz:g} Hz is not below the "
                         f"Nyquist frequency {limit:g} Hz of rate_hz")
            return
        top = (max(_float(x) for x in axis.values) if axis.values is not None else
               axis.high * (sens.velocity_cutoff_hz if axis.scale else 1.0))
        if top >= limit:
            self.err(f"parameters.{name}", f"reaches {top:g} Hz, not below the Nyquist "
                     f"frequency {limit:g} Hz of rate_hz")

    def nominal(self, d: Doc) -> Nominal:
        """The nominal plant from the plant node's flat names (a profile fills the rest)."""
        known = tuple([f"model.{f.name}" for f in fields(PendulumParams)]
                      + [f"actuator.{f.name}" for f in fields(ActuatorParams)]
                      + list(SENSOR_NAMES) + [COMMAND_DELAY, PROFILE])
        self.unknown(d, known, "nominal")
        try:
            flat = resolve({k: x for k, x in d.items() if k in known})
        except ValueError as exc:
            self.err(f"nominal.{PROFILE}", str(exc))
            flat = {}
        pend = {k[6:]: x for k, x in flat.items() if k.startswith("model.")}
        act = {k[9:]: x for k, x in flat.items() if k.startswith("actuator.")}
        out = Nominal()
        try:
            out = replace(out, pendulum=PendulumParams.from_mapping(pend))
        except ParameterError as exc:
            self.parameter_error(exc, "nominal.model")
        except (ValueError, TypeError) as exc:
            self.err("nominal", str(exc))
        try:
            out = replace(out, actuator=ActuatorParams.from_mapping(act))
        except ParameterError as exc:
            self.parameter_error(exc, "nominal")
        except (ValueError, TypeError) as exc:
            self.err("nominal", str(exc))
        try:
            out = replace(out, sensors=sensor_params(flat), command_delay=command_delay(flat))
        except ParameterError as exc:
            self.parameter_error(exc, "nominal")
        except (ValueError, TypeError) as exc:
            self.err("nominal", str(exc))
        return out

    def parameter_error(self, exc: ParameterError, path: str) -> None:
        """A plant record's refusal, at the parameter's own path under ``path``."""
        self.err(v.join(path, exc.name), f"{v.brief(exc.value)} is invalid: it must be "
                 f"{exc.requirement}")

    def disturbance(self, d: Doc) -> tuple[ImpulseDef | None, NoiseDef | None]:
        self.unknown(d, ("impulse", "noise"), "disturbance")
        impulse: ImpulseDef | None = ImpulseDef()
        if "impulse" in d and d["impulse"] is None:
            impulse = None
        elif "impulse" in d:
            pre = "disturbance.impulse"
            m = self.mapping(d["impulse"], pre)
            self.unknown(m, IMPULSE_KEYS, pre)
            impulse = ImpulseDef(self.choice(m, "target", pre, "pole", TARGETS),
                                 self.number(m, "magnitude", pre, 0.3),
                                 self.number(m, "width", pre, 0.1, 1e-9, 3600),
                                 self.number(m, "time", pre, 1.0, 0.0, 3600))
        noise = None
        if d.get("noise") is not None:
            pre = "disturbance.noise"
            m = self.mapping(d["noise"], pre)
            self.unknown(m, NOISE_KEYS, pre)
            per_case = m.get("per_case_seed", False)
            if not isinstance(per_case, bool):
                v.boolean(per_case, v.join(pre, "per_case_seed"), self.problems)
                per_case = False
            noise = NoiseDef(self.number(m, "power", pre, 0.0, 0.0),
                             self.number(m, "ts", pre, 0.005, 1e-6, 60.0),
                             self.integer(m, "seed", pre, 23341, 0, 2**32 - 1),
                             self.choice(m, "target", pre, "cart", TARGETS), per_case)
        return impulse, noise

    def controllers(self, value: object) -> tuple[tuple[str, ...], dict[str, ControllerOptions]]:
        if value is None:
            self.err("controllers", "missing: list the controllers to sweep "
                     f"({', '.join(registry.names())})")
            return (), {}
        items: dict[str, Doc] = {}
        if isinstance(value, list):
            for i, name in enumerate(value):
                if not isinstance(name, str):
                    self.err(f"controllers[{i}]", f"{v.brief(name)} is not a controller name")
                    continue
                items[name] = {}
        elif isinstance(value, Mapping):
            items = {str(k): self.mapping(o, f"controllers.{k}") for k, o in value.items()}
        else:
            self.err("controllers", f"{v.brief(value)}: give a list of names or a mapping "
                     "name -> options")
        for name, o in items.items():
            if not registry.known(name):
                self.err(f"controllers.{name}", "unknown controller; known: "
                         f"{', '.join(registry.names())}", hint=registry.nearest(name))
                continue
            known = controller_options(name)
            self.unknown(o, known, f"controllers.{name}")
            spec = registry.get(name).spec()
            for key, x in o.items():
                if key in known:
                    try:
                        spec[key].convert(x)
                    except ParamError as exc:
                        self.err(f"controllers.{name}.{key}", str(exc))
        if not items and isinstance(value, (list, Mapping)):
            self.err("controllers", "empty: list at least one controller")
        return tuple(items), {k: dict(o) for k, o in items.items() if o}

    def axes(self, value: object, spec: SweepSpec) -> tuple[Axis, ...]:
        if not isinstance(value, Mapping) or not value:
            self.err("parameters", "missing or empty: give at least one parameter to sweep, "
                     "e.g. model.pole_mass: {scale: [0.5, 2.0], count: 11}")
            return ()
        out = []
        for name, a in value.items():
            axis = self.axis(str(name), a, spec)
            if axis is not None:
                out.append(axis)
        return tuple(out)

    def axis(self, name: str, raw: object, spec: SweepSpec) -> Axis | None:
        path = f"parameters.{name}"
        if name not in PARAMETERS:
            self.err(path, "unknown parameter", hint=nearest(name))
            return None
        info = PARAMETERS[name]
        if not isinstance(raw, Mapping):
            self.err(path, f"{v.brief(raw)}: give {{values: [...]}}, {{min:, max:}} or "
                     "{scale: [a, b]}")
            return None
        a = self.mapping(raw, path)
        self.unknown(a, AXIS_KEYS, path)
        nominal = spec.nominal.value(name, spec.impulse, spec.noise)
        if info.group in ("impulse", "noise") and nominal is None:
            self.err(path, f"the sweep has no {info.group}: define disturbance.{info.group}")
            return None
        if (info.group == "actuator" and name not in ("actuator.kind",)
                and spec.nominal.actuator.kind is ActuatorKind.IDEAL):
            self.err(path, "has no effect with the ideal actuator: set nominal "
                     "actuator.kind: dc_motor (or sweep actuator.kind too)")
        count = self.count(a, path, spec.mode)
        log = a.get("log", False)
        if not isinstance(log, bool):
            v.boolean(log, path + ".log", self.problems)
            log = False
        if "values" in a:
            vals = a["values"]
            if not isinstance(vals, list) or not vals:
                self.err(path + ".values", "empty range: give a non-empty list")
                return None
            for k in ("min", "max", "scale"):
                if k in a:
                    self.err(f"{path}.{k}", "give either values or a range, not both")
            why = check_values(name, vals)
            if why:
                self.err(path + ".values", why)
            return Axis(name, values=tuple(vals))
        if info.kind in ("choice", "bool"):
            self.err(path, f"a {info.kind} parameter takes values: [...] ({info.domain_text()})")
            return None
        scale = "scale" in a
        if scale:
            s = a["scale"]
            if not (isinstance(s, list) and len(s) == 2):
                self.err(path + ".scale", f"{v.brief(s)}: give [low, high] factors of the "
                         "nominal")
                return None
            lo, hi = self.bound(s[0], f"{path}.scale[0]"), self.bound(s[1], f"{path}.scale[1]")
            if not nominal:
                self.err(path + ".scale", f"the nominal value is {nominal!r}: use min/max")
                return None
        else:
            if "min" not in a or "max" not in a:
                self.err(path, "give values: [...], min: and max:, or scale: [low, high]")
                return None
            lo, hi = self.bound(a["min"], path + ".min"), self.bound(a["max"], path + ".max")
        if math.isnan(lo) or math.isnan(hi):
            return None
        if hi < lo:
            self.err(path, f"empty range: max {hi:g} < min {lo:g}")
            return None
        if spec.mode == "grid" and count == 0 and "count" not in a:
            self.err(path + ".count", "missing: a grid axis needs count: n")
        if count > 1 and hi == lo:
            self.err(path, f"empty range: min = max = {lo:g} with count {count}; give one "
                     "value (values: [..]) or a range")
        ends: list[float] = [lo * _float(nominal), hi * _float(nominal)] if scale else [lo, hi]
        if info.kind == "int":
            ends = [round(e) if float(e).is_integer() else e for e in ends]
        why = check_values(name, ends)
        if why:
            self.err(path, why)
        if log and lo <= 0:
            self.err(path + ".log", f"a log axis needs bounds > 0, got {lo:g}")
        if info.kind == "int":
            self.err(path, "an integer parameter takes values: [...] (e.g. [0, 1, 2, 4])")
        return Axis(name, low=lo, high=hi, count=count, scale=scale, log=log)

    def count(self, a: Doc, path: str, mode: str) -> int:
        """An axis's ``count`` (0 where it has none or it is refused)."""
        if "count" not in a:
            return 0
        where, c = path + ".count", a["count"]
        if mode == "monte_carlo":
            self.err(where, "a monte_carlo axis is drawn (samples: N), not counted")
        if isinstance(c, bool) or not isinstance(c, int):
            v.integer(c, where, self.problems, 1)
        elif c < 0:
            self.err(where, f"negative count {c}: give a number of points >= 1")
        elif c == 0:
            self.err(where, "empty range: count 0 gives no points")
        else:
            return c
        return 0

    def bound(self, value: object, path: str) -> float:
        got = v.number(value, path, self.problems)
        return math.nan if got is None else got


def _float(value: object) -> float:
    """A value the parser has checked to be a number, as a float."""
    assert isinstance(value, (int, float))
    return float(value)
