"""What the page's controls send, checked before anything is sent (no ROS import).

Every control ends in a :class:`ControlResult` that the page shows: either what the node
answered, or why the request was refused (on the page: a magnitude that is not a number or
is negative; by the node: its own reason, e.g. the mux's list of controllers, or the
disturbance node's rule for ``impulse.width``).

Knocks. The page asks for a magnitude >= 0 and a direction on the screen, ``+x`` (right)
or ``-x`` (left). On the cart that is the sign of the force. On the pole it is the
direction the knock pushes the rod's top: a torque tau > 0 increases theta, which moves
the centre of mass by l cos(theta) d theta = -l d theta near upright (towards -x), so a
knock towards +x is a negative hinge torque.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Protocol, TypeAlias

from tsla_msgs_py.formats import JsonObject
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.errors import UsageError

TARGETS = ("pole", "cart")
DIRECTIONS = ("+x", "-x")
MAX_MAGNITUDE = 1e6


@dataclass(frozen=True)
class ControlResult:
    """The outcome of one control, as the page shows it.

    Attributes
    ----------
    ok : bool
        The request was sent and accepted.
    action : str
        ``switch``, ``knock``, ``noise`` or ``reset``.
    message : str
        What was done, or the reason it was refused (the node's own words when it refused).
    """

    ok: bool
    action: str
    message: str

    def to_dict(self) -> JsonObject:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: JsonObject) -> ControlResult:
        f = Fields(data, source="control result")
        out = cls(ok=f.bool_("ok"), action=f.str_("action"), message=f.str_("message"))
        f.done()
        return out


ParamSetting: TypeAlias = "tuple[str, float | str | bool]"
"""A parameter's name and the value a control sets it to."""


class Actions(Protocol):
    """What the page's buttons call (the view node implements it over ROS services)."""

    def switch(self, controller: str) -> ControlResult: ...

    def knock(self, params: list[ParamSetting]) -> ControlResult: ...

    def noise(self, params: list[ParamSetting]) -> ControlResult: ...

    def reset(self) -> ControlResult: ...


def parse_number(text: str, name: str, *, low: float = -math.inf, low_open: bool = False,
                 unit: str = "") -> float:
    """A finite number typed into the page; ``UsageError`` names the field and the rule."""
    span = f"{'>' if low_open else '>='} {low:g}" if math.isfinite(low) else "finite"
    unit_text = f" [{unit}]" if unit else ""
    try:
        value = float(str(text).strip())
    except ValueError:
        raise UsageError(f"{name}={text!r} is not a number: type a number "
                         f"{span}{unit_text}") from None
    if not math.isfinite(value) or abs(value) > MAX_MAGNITUDE:
        raise UsageError(f"{name}={text!r} is refused: it must be a finite number of at most "
                         f"{MAX_MAGNITUDE:g}{unit_text}")
    if value < low or (low_open and value == low):
        raise UsageError(f"{name}={value:g} is refused: it must be {span}{unit_text}; choose "
                         "the direction with the direction control")
    return value


def knock_sign(target: str, towards: str) -> float:
    """+1 or -1: the sign of the force (cart) or hinge torque (pole) that pushes towards
    ``towards`` (``+x`` or ``-x``); see the module docstring."""
    if target not in TARGETS:
        raise UsageError(f"target={target!r}: use one of {', '.join(TARGETS)}")
    if towards not in DIRECTIONS:
        raise UsageError(f"direction={towards!r}: use one of {', '.join(DIRECTIONS)}")
    sign = 1.0 if towards == "+x" else -1.0
    return sign if target == "cart" else -sign


def knock_params(magnitude_text: str, width_text: str, target: str, towards: str
                 ) -> list[ParamSetting]:
    """The disturbance node's ``impulse.*`` parameters for one knock (then ``~/impulse``).

    The magnitude is checked here (a number >= 0: N on the cart, N m on the pole); the
    width only has to be a number: its rule is the disturbance node's (``> 0 s``), and
    the node's reason is shown if it refuses.
    """
    magnitude = parse_number(magnitude_text, "magnitude", low=0.0,
                             unit="N on the cart, N m on the pole")
    width = parse_number(width_text, "width", unit="s")
    sign = knock_sign(target, towards)
    return [("impulse.magnitude", sign * magnitude if magnitude else 0.0),
            ("impulse.width", width), ("impulse.target", target)]


def noise_params(on: bool, power_text: str = "", ts_text: str = "",
                 target: str = "pole") -> list[ParamSetting]:
    """The disturbance node's ``noise.*`` parameters to start (from its next sample, until
    switched off) or stop band-limited white noise, as ``tsla disturb noise`` sets them."""
    if not on:
        return [("noise.enabled", False)]
    if target not in TARGETS:
        raise UsageError(f"target={target!r}: use one of {', '.join(TARGETS)}")
    power = parse_number(power_text, "noise power", low=0.0, unit="N^2 s or N^2 m^2 s")
    ts = parse_number(ts_text, "noise Ts", low=0.0, low_open=True, unit="s")
    return [("noise.power", power), ("noise.ts", ts), ("noise.target", target),
            ("noise.stop", math.inf), ("noise.start", -1.0), ("noise.enabled", True)]


def controller_name(label: str) -> str:
    """A button's label (``PID``) -> the controller's name (``pid``)."""
    return str(label).strip().lower()
