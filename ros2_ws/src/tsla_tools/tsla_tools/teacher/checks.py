"""The checks the teacher scenario's readers share (its sections and its stages'): each
refuses a value with a :class:`~tsla_tools.errors.ScenarioError` naming where it is, and
imports nothing of the scenario, so that both readers stand on it."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from tsla_controllers import registry
from tsla_msgs_py.errors import ParamError
from tsla_tools.errors import ScenarioError

STUDENT = "anfis"
"""The student's controller: the registered ANFIS law, on the model trained on the teacher."""
MODEL_PREFIX = "model."


def keys(d: Any, where: str, required: set[str], optional: set[str] | None = None
          ) -> Mapping[str, Any]:
    if not isinstance(d, Mapping):
        raise ScenarioError(f"{where}: expected a mapping, got {type(d).__name__}")
    missing = required - set(d)
    if missing:
        raise ScenarioError(f"{where}: missing {sorted(missing)}")
    allowed = required | (optional or set())
    unknown = set(d) - allowed
    if unknown:
        raise ScenarioError(f"{where}: unknown keys {sorted(unknown)}; known: "
                            f"{sorted(allowed)}")
    return d


def number(v: Any, where: str, low: float = -math.inf, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioError(f"{where}={v!r}: expected a finite number")
    if v < low or (positive and v <= 0):
        raise ScenarioError(f"{where}={v!r}: expected {'> 0' if positive else f'>= {low}'}")
    return float(v)


def integer(v: Any, where: str, low: int = 0) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise ScenarioError(f"{where}={v!r}: expected an integer >= {low}")
    return v


def controller(v: Any, where: str) -> str:
    """A registered controller's name, or the error naming the nearest one."""
    if not isinstance(v, str) or not registry.known(v):
        close = registry.nearest(str(v))
        hint = f" (did you mean {close!r}?)" if close else ""
        raise ScenarioError(f"{where}={v!r}: not a registered controller{hint}; known: "
                            f"{', '.join(registry.names())}")
    return v


def own_params(name: str, params: Mapping[str, Any], where: str) -> None:
    """Refuse parameters controller ``name`` does not declare, the design model's (the plant
    is the design model) and invalid values."""
    for key in params:
        if str(key).startswith(MODEL_PREFIX):
            raise ScenarioError(f"{where}.{key}: every controller is designed on the plant: "
                                f"set plant.{key} instead")
    declared = {p.name: p for p in registry.get(name).params}
    unknown = sorted(set(params) - set(declared))
    if unknown:
        raise ScenarioError(f"{where}: {name} has no parameters {unknown}; it has "
                            f"{sorted(declared)}")
    for key, value in params.items():
        try:
            declared[key].convert(value)
        except ParamError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
