"""Where the cart, the hinge and the pole are for a state: the one drawing rule of the view,
the markers and the animations (no ROS import).

Frame (the markers' fixed frame, ``world``): x along the track, z up, y towards the
viewer's far side; the track runs on z = 0. The measured angle theta is from the
*downward* vertical (upright = pi), and the pendulum's centre of mass is at

.. math::

    p_{com} = h + l\\,(\\sin\\theta,\\; 0,\\; -\\cos\\theta), \\qquad
    h = (x,\\; 0,\\; z_h)

with the hinge h on top of the cart (z_h = cart height) and l the hinge to centre-of-mass
distance (``model.pole_length``); the rod is 2 l long, so its tip is at
h + 2 l (sin theta, 0, -cos theta). These are the kinematics of
:mod:`tsla_plant.dynamics` (its Lagrangian uses x_com = x + l sin theta,
z_com = -l cos theta). A positive deviation phi = theta - pi therefore tilts the pole
towards -x. The pole is drawn as a body whose local +z axis is turned about +y by
alpha = pi - theta = -phi.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from tsla_msgs_py.formats import JsonObject
from tsla_plant.dynamics import wrap_angle
from tsla_plant.params import PendulumParams
from tsla_tools.analysis.strict_json import Fields

DEFAULT_POLE_LENGTH = PendulumParams().pole_length
"""l [m] of the default plant (used until the plant tells its own)."""


@dataclass(frozen=True)
class CartPoleGeometry:
    """Sizes of the drawn cart-pole [m].

    Attributes
    ----------
    pole_length : float
        l, hinge to the pendulum's centre of mass; the rod is 2 l long.
    track_limit : float
        The plant trips at |x| > track_limit; stops are drawn there (inf: no stops).
    track_length : float
        Half length of the drawn track when ``track_limit`` is infinite.
    cart_width, cart_depth, cart_height : float
        The cart box (x, y, z extents); the hinge is on its top face.
    pole_radius : float
        Drawn radius of the rod.
    """

    pole_length: float = DEFAULT_POLE_LENGTH
    track_limit: float = math.inf
    track_length: float = 1.0
    cart_width: float = 0.20
    cart_depth: float = 0.12
    cart_height: float = 0.08
    pole_radius: float = 0.012

    def __post_init__(self) -> None:
        for name in ("pole_length", "track_length", "cart_width", "cart_depth",
                     "cart_height", "pole_radius"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r} is invalid: it must be a finite number "
                                 "> 0 [m]")
        if not self.track_limit > 0:
            raise ValueError(f"track_limit={self.track_limit!r} is invalid: it must be > 0 "
                             "[m] (inf: no limit)")

    @property
    def rod_length(self) -> float:
        """2 l [m]."""
        return 2.0 * self.pole_length

    @property
    def has_stops(self) -> bool:
        return math.isfinite(self.track_limit)

    @property
    def track_half(self) -> float:
        """Half length of the drawn track [m]: the limit plus half a cart, or track_length."""
        if self.has_stops:
            return self.track_limit + 0.5 * self.cart_width
        return self.track_length

    @property
    def hinge_height(self) -> float:
        return self.cart_height

    def track_centre(self, x: float) -> float:
        """Centre of the drawn track for a cart at ``x`` [m]: 0 when the track has stops;
        without stops the track is endless, and the drawn piece (2 x track_half long)
        steps along with the cart: ``2 h round(x / (2 h))``, so that it always holds it."""
        if self.has_stops or not math.isfinite(x):
            return 0.0
        span = 2.0 * self.track_half
        return span * round(x / span)

    def to_dict(self) -> JsonObject:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: JsonObject) -> CartPoleGeometry:
        f = Fields(data, source="cart-pole geometry")
        out = cls(**{fl.name: f.float_(fl.name, fl.default) for fl in fields(cls)})
        f.done()
        return out


@dataclass(frozen=True)
class Pose:
    """The drawn configuration for one state (points in the world frame [m]).

    Attributes
    ----------
    x, theta, phi : float
        Cart position [m], measured angle [rad], deviation wrap(theta - pi) [rad].
    cart : tuple of 3 float
        Centre of the cart box.
    hinge, com, tip : tuple of 3 float
        The hinge, the pendulum's centre of mass (at l) and the rod's tip (at 2 l).
    pole_angle : float
        alpha = pi - theta [rad]: rotation of the rod about +y from straight up.
    """

    x: float
    theta: float
    phi: float
    cart: tuple[float, float, float]
    hinge: tuple[float, float, float]
    com: tuple[float, float, float]
    tip: tuple[float, float, float]
    pole_angle: float

    @property
    def rod_centre(self) -> tuple[float, float, float]:
        """Middle of the rod (= the centre of mass: the rod is 2 l long)."""
        return self.com

    def wxyz(self) -> tuple[float, float, float, float]:
        """Unit quaternion (w, x, y, z) turning +z onto the rod (hinge -> tip)."""
        half = 0.5 * self.pole_angle
        return (math.cos(half), 0.0, math.sin(half), 0.0)

    def xyzw(self) -> tuple[float, float, float, float]:
        """The same quaternion in ROS order (x, y, z, w)."""
        w, x, y, z = self.wxyz()
        return (x, y, z, w)


def pose(geometry: CartPoleGeometry, x: float, theta: float) -> Pose:
    """The drawn configuration for cart position ``x`` [m] and angle ``theta`` [rad].

    Parameters
    ----------
    geometry : CartPoleGeometry
        Sizes (l, cart box).
    x : float
        Cart position [m].
    theta : float
        Pole angle from the downward vertical [rad] (upright = pi, not wrapped).

    Returns
    -------
    Pose
        hinge = (x, 0, z_h); com = hinge + l (sin theta, 0, -cos theta); tip at 2 l.
    """
    x, theta = float(x), float(theta)
    l, zh = geometry.pole_length, geometry.hinge_height
    s, c = math.sin(theta), math.cos(theta)
    hinge = (x, 0.0, zh)
    com = (x + l * s, 0.0, zh - l * c)
    tip = (x + 2.0 * l * s, 0.0, zh - 2.0 * l * c)
    cart = (x, 0.0, 0.5 * geometry.cart_height)
    return Pose(x=x, theta=theta, phi=wrap_angle(theta - math.pi), cart=cart, hinge=hinge,
                com=com, tip=tip, pole_angle=math.pi - theta)


def angle_from_points(hinge: tuple[float, float], tip: tuple[float, float]) -> float:
    """Deviation phi [rad] of a rod drawn from ``hinge`` to ``tip`` in the (x, z) plane
    (the inverse of :func:`pose`: phi = atan2(-(x_tip - x_h), z_tip - z_h))."""
    dx, dz = tip[0] - hinge[0], tip[1] - hinge[1]
    return math.atan2(-dx, dz)
