"""Validation of sweep files into :class:`~tsla_tools.sweep.spec.SweepSpec`.

Every problem is collected and reported at once in one :class:`SweepSpecError`, each line
naming the key path (``parameters.model.pole_mas: unknown parameter (did you mean
'model.pole_mass'?)``); the file is read with the bounded YAML reader
(:func:`tsla_tools.yamlio.load`). See :mod:`tsla_tools.sweep.spec` for the format.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from tsla_controllers import registry
from tsla_msgs_py.errors import ParamError
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.hardware import (
    COMMAND_DELAY,
    PROFILE,
    SENSOR_NAMES,
    command_delay,
    resolve,
    sensor_params,
)
from tsla_plant.params import PendulumParams
from tsla_tools.errors import SweepSpecError
from tsla_tools.sweep.controllers import options as controller_options
from tsla_tools.sweep.params import (
    PARAMETERS,
    ImpulseDef,
    NoiseDef,
    Nominal,
    check_values,
    nearest,
)
from tsla_tools.sweep.spec import DEFAULT_CONFIRM_ABOVE, MAX_RUNS, TOP_KEYS, Axis, SweepSpec
from tsla_tools.yamlio import load as load_yaml


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (bounded YAML reader)."""
    data = load_yaml(path, "sweep file")
    return parse_spec(data, str(path))


def parse_spec(data: Any, source: str = "<sweep>") -> SweepSpec:
    """Validate a mapping (the YAML document); raise one :class:`SweepSpecError` listing all."""
    p = _Parser(source)
    spec = p.parse(data)
    if p.errors:
        lines = "\n  ".join(p.errors)
        raise SweepSpecError(f"{source}: {len(p.errors)} problem(s):\n  {lines}")
    assert spec is not None
    return spec


class _Parser:
    def __init__(self, source: str) -> None:
        self.source = source
        self.errors: list[str] = []

    def err(self, key: str, msg: str) -> None:
        self.errors.append(f"{key}: {msg}")

    def number(self, d: Mapping[str, Any], key: str, path: str, default: float,
               low: float = -math.inf, high: float = math.inf, integer: bool = False,
               allow_inf: bool = False) -> float:
        if key not in d:
            return default
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.err(f"{path}{key}", f"{v!r} is not a number")
            return default
        if math.isnan(v) or (math.isinf(v) and not allow_inf):
            self.err(f"{path}{key}", f"{v!r} is not allowed: give a finite number")
            return default
        if integer and v != int(v):
            self.err(f"{path}{key}", f"{v!r} is not an integer")
            return default
        if not low <= v <= high:
            self.err(f"{path}{key}", f"{v!r} is out of range [{low:g}, {high:g}]")
            return default
        return int(v) if integer else float(v)

    def mapping(self, v: Any, path: str) -> Mapping[str, Any]:
        if v is None:
            return {}
        if not isinstance(v, Mapping):
            self.err(path, f"expected a mapping, got {type(v).__name__} {v!r}")
            return {}
        return v

    def unknown(self, d: Mapping[str, Any], known: tuple[str, ...], path: str) -> None:
        for k in d:
            if k not in known:
                close = difflib.get_close_matches(str(k), known, n=1, cutoff=0.6)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                self.err(f"{path}{k}", f"unknown key{hint}; known: {', '.join(known)}")

    def parse(self, data: Any) -> SweepSpec | None:
        if not isinstance(data, Mapping):
            self.err("(top)", "a sweep file is a mapping (name:, parameters:, controllers:, ...)")
            return None
        self.unknown(data, TOP_KEYS, "")
        mode = data.get("mode", "grid")
        if mode not in ("grid", "monte_carlo"):
            self.err("mode", f"{mode!r} is invalid: use grid or monte_carlo")
            mode = "grid"
        name = data.get("name", Path(self.source).stem)
        if not isinstance(name, str) or not name:
            self.err("name", f"{name!r} is invalid: use a non-empty string")
            name = "sweep"
        inertia = data.get("inertia", "rod")
        if inertia not in ("rod", "fixed"):
            self.err("inertia", f"{inertia!r} is invalid: use rod (I = m l^2/3) or fixed")
        nominal = self.nominal(self.mapping(data.get("nominal"), "nominal"))
        impulse, noise = self.disturbance(self.mapping(data.get("disturbance", {}),
                                                       "disturbance"))
        ctrls, opts = self.controllers(data.get("controllers"))
        samples = int(self.number(data, "samples", "", 0, 0, MAX_RUNS, integer=True))
        if mode == "monte_carlo" and samples < 1:
            self.err("samples", "a monte_carlo sweep needs samples: N (>= 1)")
        seed = int(self.number(data, "seed", "", 0, 0, 2**63 - 1, integer=True))
        spec = SweepSpec(
            name=name, mode=mode, axes=(), controllers=ctrls, controller_options=opts,
            nominal=nominal, impulse=impulse, noise=noise, samples=samples, seed=seed,
            inertia=str(inertia), duration=self.number(data, "duration", "", 10.0, 1e-3, 3600),
            rate_hz=self.number(data, "rate_hz", "", 200.0, 1.0, 1000.0),
            substeps=int(self.number(data, "substeps", "", 5, 1, 1000, integer=True)),
            track_limit=self.number(data, "track_limit", "", 1.0, 1e-6, math.inf,
                                    allow_inf=True),
            onset=(None if data.get("onset") is None
                   else self.number(data, "onset", "", 0.0, 0.0, 3600)),
            chunk_size=int(self.number(data, "chunk_size", "", 0, 0, 1_000_000, integer=True)),
            format=str(data.get("format", "parquet")),
            confirm_above=int(self.number(data, "confirm_above", "", DEFAULT_CONFIRM_ABOVE, 1,
                                          MAX_RUNS, integer=True)),
            source=self.source)
        if spec.format not in ("parquet", "csv"):
            self.err("format", f"{spec.format!r} is invalid: use parquet or csv")
        if not 0 <= spec.t0 < spec.duration:
            self.err("onset", f"the metrics window start {spec.t0:g} s must lie in "
                     f"[0, duration={spec.duration:g}) s")
        axes = self.axes(data.get("parameters"), spec)
        spec = replace(spec, axes=axes)
        self.nyquist(spec)
        if not self.errors and spec.n_runs > MAX_RUNS:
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
        top = (max(float(v) for v in axis.values) if axis.values is not None else
               axis.high * (sens.velocity_cutoff_hz if axis.scale else 1.0))
        if top >= limit:
            self.err(f"parameters.{name}", f"reaches {top:g} Hz, not below the Nyquist "
                     f"frequency {limit:g} Hz of rate_hz")

    def nominal(self, d: Mapping[str, Any]) -> Nominal:
        """The nominal plant from the plant node's flat names (a profile fills the rest)."""
        known = tuple([f"model.{f.name}" for f in fields(PendulumParams)]
                      + [f"actuator.{f.name}" for f in fields(ActuatorParams)]
                      + list(SENSOR_NAMES) + [COMMAND_DELAY, PROFILE])
        self.unknown(d, known, "nominal.")
        try:
            flat = resolve({k: v for k, v in d.items() if k in known})
        except ValueError as exc:
            self.err(f"nominal.{PROFILE}", str(exc))
            flat = {}
        pend = {k[6:]: v for k, v in flat.items() if k.startswith("model.")}
        act = {k[9:]: v for k, v in flat.items() if k.startswith("actuator.")}
        out = Nominal()
        try:
            out = replace(out, pendulum=PendulumParams.from_mapping(pend))
        except (ValueError, TypeError) as exc:
            self.err("nominal", str(exc))
        try:
            out = replace(out, actuator=ActuatorParams.from_mapping(act))
        except (ValueError, TypeError) as exc:
            self.err("nominal", str(exc))
        try:
            out = replace(out, sensors=sensor_params(flat), command_delay=command_delay(flat))
        except (ValueError, TypeError) as exc:
            self.err("nominal", str(exc))
        return out

    def disturbance(self, d: Mapping[str, Any]) -> tuple[ImpulseDef | None, NoiseDef | None]:
        self.unknown(d, ("impulse", "noise"), "disturbance.")
        impulse: ImpulseDef | None = ImpulseDef()
        if "impulse" in d and d["impulse"] is None:
            impulse = None
        elif "impulse" in d:
            m = self.mapping(d["impulse"], "disturbance.impulse")
            self.unknown(m, ("target", "magnitude", "width", "time"), "disturbance.impulse.")
            target = m.get("target", "pole")
            if target not in ("pole", "cart"):
                self.err("disturbance.impulse.target", f"{target!r}: use pole or cart")
                target = "pole"
            pre = "disturbance.impulse."
            impulse = ImpulseDef(str(target), self.number(m, "magnitude", pre, 0.3),
                                 self.number(m, "width", pre, 0.1, 1e-9, 3600),
                                 self.number(m, "time", pre, 1.0, 0.0, 3600))
        noise = None
        if d.get("noise") is not None:
            m = self.mapping(d["noise"], "disturbance.noise")
            pre = "disturbance.noise."
            self.unknown(m, ("power", "ts", "seed", "target", "per_case_seed"), pre)
            target = m.get("target", "cart")
            if target not in ("pole", "cart"):
                self.err(pre + "target", f"{target!r}: use pole or cart")
                target = "cart"
            noise = NoiseDef(self.number(m, "power", pre, 0.0, 0.0),
                             self.number(m, "ts", pre, 0.005, 1e-6, 60.0),
                             int(self.number(m, "seed", pre, 23341, 0, 2**32 - 1, integer=True)),
                             str(target), bool(m.get("per_case_seed", False)))
        return impulse, noise

    def controllers(self, v: Any) -> tuple[tuple[str, ...], dict[str, Mapping[str, Any]]]:
        if v is None:
            self.err("controllers", "missing: list the controllers to sweep "
                     f"({', '.join(registry.names())})")
            return (), {}
        items: dict[str, Mapping[str, Any]] = {}
        if isinstance(v, list):
            for i, name in enumerate(v):
                if not isinstance(name, str):
                    self.err(f"controllers[{i}]", f"{name!r} is not a controller name")
                    continue
                items[name] = {}
        elif isinstance(v, Mapping):
            items = {str(k): self.mapping(o, f"controllers.{k}") for k, o in v.items()}
        else:
            self.err("controllers", f"{v!r}: give a list of names or a mapping name -> options")
        for name, o in items.items():
            if not registry.known(name):
                close = registry.nearest(name)
                hint = f" (did you mean {close!r}?)" if close else ""
                self.err(f"controllers.{name}", f"unknown controller{hint}; known: "
                         f"{', '.join(registry.names())}")
                continue
            known = controller_options(name)
            self.unknown(o, known, f"controllers.{name}.")
            spec = registry.get(name).spec()
            for key, value in o.items():
                if key in known:
                    try:
                        spec[key].convert(value)
                    except ParamError as exc:
                        self.err(f"controllers.{name}.{key}", str(exc))
        if not items and isinstance(v, (list, Mapping)):
            self.err("controllers", "empty: list at least one controller")
        return tuple(items), {k: dict(o) for k, o in items.items() if o}

    def axes(self, v: Any, spec: SweepSpec) -> tuple[Axis, ...]:
        if not isinstance(v, Mapping) or not v:
            self.err("parameters", "missing or empty: give at least one parameter to sweep, "
                     "e.g. model.pole_mass: {scale: [0.5, 2.0], count: 11}")
            return ()
        out = []
        for name, a in v.items():
            axis = self.axis(str(name), a, spec)
            if axis is not None:
                out.append(axis)
        return tuple(out)

    def axis(self, name: str, a: Any, spec: SweepSpec) -> Axis | None:
        path = f"parameters.{name}"
        if name not in PARAMETERS:
            close = nearest(name)
            hint = f" (did you mean {close!r}?)" if close else ""
            self.err(path, f"unknown parameter{hint}")
            return None
        info = PARAMETERS[name]
        if not isinstance(a, Mapping):
            self.err(path, f"{a!r}: give {{values: [...]}}, {{min:, max:}} or {{scale: [a, b]}}")
            return None
        self.unknown(a, ("values", "min", "max", "scale", "count", "log"), path + ".")
        nominal = spec.nominal.value(name, spec.impulse, spec.noise)
        if info.group in ("impulse", "noise") and nominal is None:
            self.err(path, f"the sweep has no {info.group}: define disturbance.{info.group}")
            return None
        if (info.group == "actuator" and name not in ("actuator.kind",)
                and spec.nominal.actuator.kind is ActuatorKind.IDEAL):
            self.err(path, "has no effect with the ideal actuator: set nominal "
                     "actuator.kind: dc_motor (or sweep actuator.kind too)")
        count = 0
        if "count" in a:
            c = a["count"]
            if isinstance(c, bool) or not isinstance(c, int):
                self.err(path + ".count", f"{c!r} is not an integer")
            elif c < 0:
                self.err(path + ".count", f"negative count {c}: give a number of points >= 1")
            elif c == 0:
                self.err(path + ".count", "empty range: count 0 gives no points")
            else:
                count = c
            if spec.mode == "monte_carlo":
                self.err(path + ".count", "a monte_carlo axis is drawn (samples: N), not counted")
        log = bool(a.get("log", False))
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
                self.err(path + ".scale", f"{s!r}: give [low, high] factors of the nominal")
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
        ends = [lo * nominal, hi * nominal] if scale else [lo, hi]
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

    def bound(self, v: Any, path: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.err(path, f"{v!r} is not a number")
            return math.nan
        if not math.isfinite(v):
            self.err(path, f"{v!r} is not allowed: give a finite bound")
            return math.nan
        return float(v)
