"""The scenario's ``plant:`` section: the plant node's flat parameters, checked.

Keys are the plant node's flat names (``model.*``, ``actuator.*``, the top-level names of
:class:`tsla_plant.config.PlantConfig`, the sensors' ``encoder.*``, ``velocity.*``,
``sensor_noise.*``, ``delay.*`` and ``hardware.profile``), typed from their defaults and
checked by :meth:`PlantConfig.from_flat`. ``hardware`` is short for ``hardware.profile``
(``plant: {hardware: ip02}``; stored as ``hardware.profile``). The parameters the
experiment sets itself (lockstep graph, stopped at each run's end) are refused.
"""

from __future__ import annotations

import dataclasses
import math
from enum import Enum

from tsla_msgs_py.validation import ValidationError, absorb
from tsla_plant import hardware
from tsla_plant.actuator import ActuatorParams
from tsla_plant.config import PlantConfig
from tsla_plant.params import PendulumParams
from tsla_plant.sensors import SensorParams
from tsla_tools.experiment import schema as s
from tsla_tools.types import PlantValue

EXPERIMENT_PLANT_KEYS = ("mode", "stop_time", "hold_start", "min_subscribers",
                         "sync_disturbance")
"""Plant parameters the experiment sets itself (lockstep graph, stop at the run's end)."""
ALIASES = {"hardware": hardware.PROFILE}
"""Short scenario keys -> the plant's flat name."""
_STRUCTURED = ("model", "actuator", "hardware", "sensors", "command_delay")


def plant_defaults() -> dict[str, object]:
    """Every flat plant parameter a scenario may set -> its default (which gives its type)."""
    out: dict[str, object] = {}
    for cls, prefix in ((PendulumParams, "model."), (ActuatorParams, "actuator.")):
        out.update({prefix + f.name: getattr(cls(), f.name) for f in dataclasses.fields(cls)})
    cfg = PlantConfig()
    out.update({f.name: getattr(cfg, f.name) for f in dataclasses.fields(PlantConfig)
                if f.name not in _STRUCTURED})
    sensors = SensorParams()
    out.update({flat: getattr(sensors, name) for flat, name in hardware.SENSOR_NAMES.items()})
    out[hardware.COMMAND_DELAY] = cfg.command_delay
    out[hardware.PROFILE] = cfg.hardware
    return out


def parse_plant(v: object, p: s.Problems) -> dict[str, PlantValue]:
    """The checked ``plant:`` mapping (flat names, aliases resolved)."""
    if v is None:
        return {}
    if not isinstance(v, dict):
        p.add("plant", f"expected a mapping of plant parameters, got {s.tname(v)}")
        return {}
    defaults = plant_defaults()
    out: dict[str, PlantValue] = {}
    for raw_key, value in v.items():
        path = s.join("plant", str(raw_key))
        key = ALIASES.get(str(raw_key), str(raw_key))
        if key in EXPERIMENT_PLANT_KEYS:
            p.add(path, "is set by the experiment (lockstep graph, stopped at each run's "
                  "duration); remove it")
            continue
        if key not in defaults:
            p.add(path, "unknown plant parameter", hint=s.nearest(key, [*defaults, *ALIASES]))
            continue
        if key in out:
            p.add(path, f"is given twice ({key} and its short form)")
            continue
        checked = _plant_value(value, defaults[key], path, p)
        if checked is None:
            continue
        try:
            PlantConfig.from_flat({key: checked})
        except ValueError as exc:  # one parameter: its problems at its own path
            for _, message in (exc.problems if isinstance(exc, ValidationError)
                               else [("", str(exc))]):
                p.add(path, message)
            continue
        out[key] = checked
    if len(out) == len(v):
        try:
            PlantConfig.from_flat(out)
        except ValueError as exc:  # between parameters: at the names it gives
            absorb(p, "plant", exc)
    return out


def _plant_value(value: object, default: object, path: str, p: s.Problems
                 ) -> PlantValue | None:
    """The value if its type matches the parameter's (from its default); inf allowed."""
    if isinstance(default, bool):
        return s.boolean(value, path, p)
    if isinstance(default, Enum) or isinstance(default, str):
        choices = [e.value for e in type(default)] if isinstance(default, Enum) else None
        return s.string(value, path, p, choices)
    if isinstance(default, int):
        return s.integer(value, path, p)
    if isinstance(default, tuple):
        vals = s.number_list(value, path, p, min_len=0)
        if vals is not None and len(vals) != len(default):
            p.add(path, f"needs {len(default)} numbers, got {len(vals)}")
            return None
        return None if vals is None else list(vals)
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isinf(value):
        return float(value)  # e.g. track_limit: .inf (PlantConfig checks the sign)
    return s.number(value, path, p)
