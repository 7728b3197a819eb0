"""Voltage-to-force actuator models.

``ideal``: the applied force equals the command (the paper's linear design).

``dc_motor`` (Quanser IP02 style): the commanded force is converted to an amplifier
voltage, saturated at ``v_max``, and the cart force follows the motor equation with
back-EMF:

.. math::

    F = \\frac{\\eta_g K_g \\eta_m K_t (V r_{mp} - K_g K_m \\dot x)}{R_m r_{mp}^2}

The voltage is held for a control tick (zero-order hold, as an amplifier does); the force
is re-evaluated with the current cart velocity inside every integration stage.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from enum import StrEnum

from tsla_msgs_py.formats import ParamValues
from tsla_plant.errors import ParameterError
from tsla_plant.params import as_flag, as_integer, as_number


class ActuatorKind(StrEnum):
    """Which actuator model drives the cart."""

    IDEAL = "ideal"
    DC_MOTOR = "dc_motor"

    @classmethod
    def parse(cls, value: str) -> ActuatorKind:
        """Parse a kind name, with an error that lists the valid names."""
        try:
            return cls(value)
        except ValueError:
            valid = ", ".join(k.value for k in cls)
            raise ParameterError("actuator.kind", value, f"one of: {valid}") from None


@dataclass(frozen=True)
class ActuatorParams:
    """Constants of the actuator (defaults: Quanser IP02 with a ±10 V amplifier).

    Attributes
    ----------
    kind : ActuatorKind
        ``ideal`` or ``dc_motor``.
    motor_resistance : float
        Rm, armature resistance [ohm].
    torque_constant : float
        Kt, motor torque constant [N m/A].
    back_emf_constant : float
        Km, back-EMF constant [V s/rad].
    gear_ratio : float
        Kg, planetary gearbox ratio [-].
    pinion_radius : float
        r_mp, motor pinion radius [m].
    gearbox_efficiency : float
        eta_g [-], in (0, 1].
    motor_efficiency : float
        eta_m [-], in (0, 1].
    v_max : float
        Amplifier saturation voltage [V] (|V| <= v_max).
    back_emf_compensation : bool
        If true, the force-to-voltage conversion adds the back-EMF term for the measured
        cart velocity, so that an unsaturated command is applied exactly at the start of
        the tick.
    dac_bits : int
        Resolution of the DAC in front of the amplifier: the held voltage is rounded to
        the nearest of the ``2**dac_bits`` steps of ``2 v_max / 2**dac_bits`` volts over
        ``±v_max`` (0: exact). ``dc_motor`` only.
    """

    kind: ActuatorKind = ActuatorKind.IDEAL
    motor_resistance: float = 2.6  # Rm [ohm]
    torque_constant: float = 0.00767  # Kt [N m/A]
    back_emf_constant: float = 0.00767  # Km [V s/rad]
    gear_ratio: float = 3.71  # Kg [-]
    pinion_radius: float = 6.35e-3  # r_mp [m]
    gearbox_efficiency: float = 1.0  # eta_g [-]
    motor_efficiency: float = 1.0  # eta_m [-]
    v_max: float = 10.0  # [V]
    back_emf_compensation: bool = True
    dac_bits: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.kind, ActuatorKind):
            object.__setattr__(self, "kind", ActuatorKind.parse(str(self.kind)))
        for name in ("motor_resistance", "torque_constant", "back_emf_constant", "gear_ratio",
                     "pinion_radius", "v_max"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"actuator.{name}", value, "a finite number > 0")
        if (isinstance(self.dac_bits, bool) or not isinstance(self.dac_bits, int)
                or not 0 <= self.dac_bits <= 32):
            raise ParameterError("actuator.dac_bits", self.dac_bits, "an integer in [0, 32] "
                                 "(0: exact)")
        for name in ("gearbox_efficiency", "motor_efficiency"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value <= 1):
                raise ParameterError(f"actuator.{name}", value, "a number in (0, 1]")

    @property
    def force_per_volt(self) -> float:
        """dF/dV at standstill = eta_g Kg eta_m Kt / (Rm r_mp) [N/V]."""
        return (self.gearbox_efficiency * self.gear_ratio * self.motor_efficiency
                * self.torque_constant) / (self.motor_resistance * self.pinion_radius)

    @property
    def damping(self) -> float:
        """Back-EMF damping -dF/dxdot = eta_g Kg^2 eta_m Kt Km / (Rm r_mp^2) [N s/m]."""
        return (self.gearbox_efficiency * self.gear_ratio**2 * self.motor_efficiency
                * self.torque_constant * self.back_emf_constant) / (
                    self.motor_resistance * self.pinion_radius**2)

    def to_dict(self) -> dict[str, float | int | str | bool]:
        data = asdict(self)
        data["kind"] = self.kind.value
        return data

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> ActuatorParams:
        """Build from a mapping, refusing unknown keys (named ``actuator.<key>``)."""
        known = {f.name for f in fields(cls)}
        for key in values:
            if key not in known:
                raise ParameterError(f"actuator.{key}", values[key],
                                     f"one of the known fields {sorted(known)}")
        data: ParamValues = dict(values)
        if "kind" in data:
            if not isinstance(data["kind"], (str, ActuatorKind)):
                raise ParameterError("actuator.kind", data["kind"], "a string: ideal or dc_motor")
            data["kind"] = ActuatorKind.parse(str(data["kind"]))
        for key, value in list(data.items()):
            if key == "dac_bits":
                data[key] = as_integer(f"actuator.{key}", value)
            elif key not in ("kind", "back_emf_compensation"):
                data[key] = as_number(f"actuator.{key}", value)
        if "back_emf_compensation" in data:
            data["back_emf_compensation"] = as_flag("actuator.back_emf_compensation",
                                                    data["back_emf_compensation"])
        return cls(**data)


class Actuator:
    """The amplifier and motor between a force command and the cart.

    Parameters
    ----------
    params : ActuatorParams
        The actuator's constants.
    """

    def __init__(self, params: ActuatorParams | None = None) -> None:
        self.params = params or ActuatorParams()

    def voltage(self, command: float, cart_velocity: float) -> float:
        """Amplifier voltage for a force command [V], saturated at ±v_max.

        For ``ideal`` the "voltage" is the force itself (no conversion, no limit).
        """
        p = self.params
        if p.kind is ActuatorKind.IDEAL:
            return float(command)
        v = command / p.force_per_volt
        if p.back_emf_compensation:
            v += p.gear_ratio * p.back_emf_constant * cart_velocity / p.pinion_radius
        v = min(max(v, -p.v_max), p.v_max)
        if p.dac_bits:
            step = 2.0 * p.v_max / 2**p.dac_bits
            v = min(max(step * round(v / step), -p.v_max), p.v_max)
        return float(v)

    def force(self, voltage: float, cart_velocity: float) -> float:
        """Force on the cart [N] for a held voltage and the current cart velocity."""
        p = self.params
        if p.kind is ActuatorKind.IDEAL:
            return float(voltage)
        return p.force_per_volt * voltage - p.damping * cart_velocity
