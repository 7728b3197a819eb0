"""Hardware profiles: what the emulated loop adds to the perfect simulation.

``hardware.profile`` names a set of defaults for the plant's flat parameters; every part
is also a parameter of its own, so a profile can be mixed and matched (explicit values
win over the profile). No ROS import.

``ideal`` (the default, and the paper's scenario)
    The exact state on ``joint_states``, the commanded force applied at once.

``ip02`` (Quanser IP02 on a HIL board, as a controller on the bench sees it)
    - cart encoder 2.275e-5 m/count and pendulum encoder 2 pi / 4096 rad/count (IP02
      manual figures), zeroed at start;
    - velocities from a second-order filtered differentiator, 50 Hz, damping 0.9 (the
      usual choice in Quanser's IP02 controllers), Tustin at the plant rate;
    - the IP02 DC-motor actuator (``dc_motor``, ±10 V amplifier) behind a 12-bit DAC;
    - one tick of command delay: the output computed from sample k is written by the
      sample-and-hold DAC at sample k + 1 (the one-sample computational delay of a
      digital loop that does not assume zero computation time);
    - dry friction on the cart: Coulomb 0.1 N, static 0.15 N. **Assumed values**, of the
      order reported for linear-bearing carts; the IP02 manual gives no figure and
      nothing here was identified on a rig.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from enum import StrEnum

from tsla_msgs_py.formats import ParamValues
from tsla_plant.errors import ParameterError
from tsla_plant.params import as_integer, as_number
from tsla_plant.sensors import SensorParams


class HardwareProfile(StrEnum):
    """The named hardware profiles."""

    IDEAL = "ideal"
    IP02 = "ip02"

    @classmethod
    def parse(cls, value: object) -> HardwareProfile:
        """A profile name, with an error that lists the valid ones."""
        if isinstance(value, HardwareProfile):
            return value
        if isinstance(value, str):
            try:
                return cls(value)
            except ValueError:
                pass
        raise ParameterError("hardware.profile", value,
                             "one of: " + ", ".join(p.value for p in cls))


PROFILES: dict[HardwareProfile, dict[str, object]] = {
    HardwareProfile.IDEAL: {},
    HardwareProfile.IP02: {
        "actuator.kind": "dc_motor",
        "actuator.dac_bits": 12,
        "encoder.cart_resolution": 2.275e-5,
        "encoder.pole_resolution": 2.0 * math.pi / 4096.0,
        "velocity.filter_order": 2,
        "velocity.cutoff_hz": 50.0,
        "velocity.damping": 0.9,
        "delay.command_ticks": 1,
        "model.coulomb_friction": 0.1,
        "model.static_friction": 0.15,
    },
}
"""Profile -> the flat plant parameters it sets (anything not listed keeps its default)."""

SENSOR_NAMES: dict[str, str] = {
    "encoder.cart_resolution": "cart_resolution",
    "encoder.pole_resolution": "pole_resolution",
    "velocity.filter_order": "velocity_order",
    "velocity.cutoff_hz": "velocity_cutoff_hz",
    "velocity.damping": "velocity_damping",
    "sensor_noise.cart_std": "cart_noise_std",
    "sensor_noise.pole_std": "pole_noise_std",
    "sensor_noise.seed": "noise_seed",
    "delay.measurement_ticks": "measurement_delay",
}
"""Flat parameter name -> :class:`SensorParams` field."""

COMMAND_DELAY = "delay.command_ticks"
PROFILE = "hardware.profile"
MAX_DELAY_TICKS = 200
"""Largest I/O delay accepted [ticks] (1 s at 200 Hz)."""

_INTEGER_FIELDS = ("velocity_order", "noise_seed", "measurement_delay")


def resolve(values: Mapping[str, object]) -> ParamValues:
    """``values`` with the defaults of its ``hardware.profile`` filled in (values win)."""
    profile = HardwareProfile.parse(values.get(PROFILE, HardwareProfile.IDEAL.value))
    out: ParamValues = dict(PROFILES[profile])
    out.update(values)
    out[PROFILE] = profile.value
    return out


def sensor_params(values: Mapping[str, object]) -> SensorParams:
    """The :class:`SensorParams` of flat values (names of :data:`SENSOR_NAMES`; others ignored).

    Raises
    ------
    ParameterError
        Naming the flat parameter and its value.
    """
    kwargs: ParamValues = {}  # the checked values, by SensorParams field
    for flat, field in SENSOR_NAMES.items():
        if flat not in values:
            continue
        v = values[flat]
        kwargs[field] = as_integer(flat, v) if field in _INTEGER_FIELDS else as_number(flat, v)
    if kwargs.get("measurement_delay", 0) > MAX_DELAY_TICKS:
        raise ParameterError("delay.measurement_ticks", kwargs["measurement_delay"],
                             f"at most {MAX_DELAY_TICKS} ticks")
    try:
        return SensorParams(**kwargs)
    except ParameterError as exc:
        flat = next((k for k, f in SENSOR_NAMES.items() if f == exc.name), exc.name)
        raise ParameterError(flat, exc.value, exc.requirement) from None


def command_delay(values: Mapping[str, object]) -> int:
    """``delay.command_ticks`` of flat values (0 if absent), checked."""
    d = as_integer(COMMAND_DELAY, values.get(COMMAND_DELAY, 0))
    if not 0 <= d <= MAX_DELAY_TICKS:
        raise ParameterError(COMMAND_DELAY, d, f"an integer in [0, {MAX_DELAY_TICKS}]")
    return d
