"""Physical parameters of the cart-pole: the single source of truth.

The simulator, the linearisation and the LQR design all read :class:`PendulumParams`.
Defaults are the CTMS values with the consistent inertia of the errata
(``shared/design/errata.md``): the paper's Table 1 prints J = 0.06, but its A, B,
controllability matrix and poles are only reproduced with I = 0.006 kg m^2.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields

from tsla_plant.errors import ParameterError

PHYSICAL_MAX = 1e6
"""Largest value of a model parameter (SI units): far beyond any cart-pole (1,000 t, 1,000 km)
and short of the values that overflow the simulation (a pole mass of 1e308). The plant
node's spec declares the same range."""


def _check_positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value)
            and 0 < value <= PHYSICAL_MAX):
        raise ParameterError(name, value, f"a finite number in (0, {PHYSICAL_MAX:g}]")


def _check_non_negative(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value)
            and 0 <= value <= PHYSICAL_MAX):
        raise ParameterError(name, value, f"a finite number in [0, {PHYSICAL_MAX:g}]")


def as_number(name: str, value: object) -> float:
    """``value`` as a float if it is a real number (not a bool, list or string).

    Raises
    ------
    ParameterError
        Naming the parameter and the value.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, f"a number, not {type(value).__name__}")
    return float(value)


def as_integer(name: str, value: object) -> int:
    """``value`` if it is a whole number (``3`` or ``3.0``; not a bool or a string).

    Raises
    ------
    ParameterError
        Naming the parameter and the value.
    """
    if (isinstance(value, bool) or not isinstance(value, (int, float))
            or not math.isfinite(value) or int(value) != value):
        raise ParameterError(name, value, "an integer")
    return int(value)


def as_flag(name: str, value: object) -> bool:
    """``value`` if it is a bool (a quoted ``"false"`` is a string, and refused).

    Raises
    ------
    ParameterError
        Naming the parameter and the value.
    """
    if not isinstance(value, bool):
        raise ParameterError(name, value, f"true or false, not {type(value).__name__}")
    return value


@dataclass(frozen=True)
class PendulumParams:
    """Cart-pole parameters (CTMS model, errata-consistent).

    Attributes
    ----------
    cart_mass : float
        M, mass of the cart [kg].
    pole_mass : float
        m, mass of the pendulum [kg].
    cart_friction : float
        b, viscous friction coefficient of the cart on the track [N s/m].
    pole_length : float
        l, distance from the hinge to the pendulum's centre of mass [m].
    pole_inertia : float
        I, moment of inertia of the pendulum about its centre of mass [kg m^2].
    gravity : float
        g, gravitational acceleration [m/s^2].
    coulomb_friction : float
        F_c, kinetic (Coulomb) friction of the cart on the track [N], opposing the motion
        beside the viscous ``b xdot`` (0: none, the paper's model).
    static_friction : float
        F_s, breakaway (static) friction of the cart [N]: a cart at rest stays at rest
        while the force needed to hold it is at most ``max(F_s, F_c)`` (Karnopp's model,
        see :mod:`tsla_plant.friction`). 0: no stiction beyond F_c.
    """

    cart_mass: float = 0.5  # M [kg]
    pole_mass: float = 0.2  # m [kg]
    cart_friction: float = 0.1  # b [N s/m]
    pole_length: float = 0.3  # l [m], hinge to centre of mass
    pole_inertia: float = 0.006  # I [kg m^2] (errata: Table 1's 0.06 is a misprint)
    gravity: float = 9.8  # g [m/s^2]
    coulomb_friction: float = 0.0  # F_c [N]
    static_friction: float = 0.0  # F_s [N]

    def __post_init__(self) -> None:
        for name in ("cart_mass", "pole_mass", "pole_length", "pole_inertia", "gravity"):
            _check_positive(name, getattr(self, name))
        for name in ("cart_friction", "coulomb_friction", "static_friction"):
            _check_non_negative(name, getattr(self, name))

    @property
    def has_dry_friction(self) -> bool:
        """True if the cart has Coulomb or static friction (the stick-slip integrator runs)."""
        return self.coulomb_friction > 0 or self.static_friction > 0

    @property
    def denominator(self) -> float:
        """p = (M + m)(I + m l^2) - (m l)^2 [kg^2 m^2] (0.0132 for the defaults)."""
        M, m, l, I = self.cart_mass, self.pole_mass, self.pole_length, self.pole_inertia
        return (M + m) * (I + m * l**2) - (m * l) ** 2

    def to_dict(self) -> dict[str, float]:
        """The parameters as a plain dict (field name -> value)."""
        return asdict(self)

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> PendulumParams:
        """Build from a mapping, refusing unknown keys.

        Raises
        ------
        ParameterError
            If a key is not a field of :class:`PendulumParams` or a value is invalid.
        """
        known = {f.name for f in fields(cls)}
        for key in values:
            if key not in known:
                raise ParameterError(key, values[key], f"one of the known fields {sorted(known)}")
        return cls(**{k: as_number(k, v) for k, v in values.items()})

    def replace(self, **changes: float) -> PendulumParams:
        """A copy with some fields changed (validated)."""
        data = self.to_dict()
        data.update(changes)
        return PendulumParams.from_mapping(data)
