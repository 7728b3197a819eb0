"""``visualization_msgs/MarkerArray`` of the cart-pole for RViz and Foxglove (messages only,
no rclpy).

One array per displayed frame, in a fixed frame (``world`` by default; x along the track,
z up, see :mod:`tsla_tools.view.geometry`), stamped with the plant time of the drawn
sample. Namespaces (one marker each, id 0 unless said):

* ``track`` (CUBE) and ``stops`` (CUBE, ids 0 and 1 at -/+; DELETE when the track has no
  limit): the cart touches a stop when its centre reaches +-track_limit; a track without
  stops is drawn as a piece that steps along with the cart
  (:meth:`~tsla_tools.view.geometry.CartPoleGeometry.track_centre`);
* ``cart`` (CUBE) and ``pole`` (CYLINDER, centred on the centre of mass at l, 2 l long,
  its axis turned about +y by pi - theta);
* ``force`` (ARROW from the side of the cart it pushes, along x, ``force_scale`` m per N
  of the applied force ``effort[0]``; DELETE below 1 mm);
* ``true_cart``, ``true_pole`` (translucent): the exact state from ``true_state`` when
  the plant publishes it (DELETE otherwise).
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from tsla_tools.view.buffer import NS_PER_S, Sample
from tsla_tools.view.geometry import CartPoleGeometry, pose

TRACK = ColorRGBA(r=0.45, g=0.45, b=0.45, a=1.0)
STOP = ColorRGBA(r=0.75, g=0.15, b=0.15, a=1.0)
CART = ColorRGBA(r=0.15, g=0.45, b=0.85, a=1.0)
POLE = ColorRGBA(r=0.95, g=0.35, b=0.10, a=1.0)
FORCE = ColorRGBA(r=0.10, g=0.65, b=0.25, a=1.0)
GHOST = ColorRGBA(r=0.5, g=0.5, b=0.5, a=0.35)
MIN_ARROW = 1e-3  # m


def _header(frame_id: str, stamp_ns: int) -> Header:
    h = Header(frame_id=frame_id)
    h.stamp.sec, h.stamp.nanosec = divmod(int(stamp_ns), NS_PER_S)
    return h


def _marker(header: Header, ns: str, mid: int, kind: int, color: ColorRGBA,
            position: tuple[float, float, float] = (0.0, 0.0, 0.0),
            xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0),
            scale: tuple[float, float, float] = (1.0, 1.0, 1.0), show: bool = True) -> Marker:
    m = Marker(header=header, ns=ns, id=mid, type=kind,
               action=Marker.ADD if show else Marker.DELETE, color=color,
               lifetime=Duration(sec=0, nanosec=0), frame_locked=False)
    m.pose = Pose(position=Point(x=position[0], y=position[1], z=position[2]),
                  orientation=Quaternion(x=xyzw[0], y=xyzw[1], z=xyzw[2], w=xyzw[3]))
    m.scale = Vector3(x=scale[0], y=scale[1], z=scale[2])
    return m


def _body(header: Header, geometry: CartPoleGeometry, s: Sample, prefix: str,
          cart_color: ColorRGBA, pole_color: ColorRGBA, show: bool = True) -> list[Marker]:
    p = pose(geometry, s.x, s.theta)
    g = geometry
    return [
        _marker(header, f"{prefix}cart", 0, Marker.CUBE, cart_color, p.cart,
                scale=(g.cart_width, g.cart_depth, g.cart_height), show=show),
        _marker(header, f"{prefix}pole", 0, Marker.CYLINDER, pole_color, p.com, p.xyzw(),
                scale=(2 * g.pole_radius, 2 * g.pole_radius, g.rod_length), show=show),
    ]


def marker_array(geometry: CartPoleGeometry, sample: Sample, truth: Sample | None = None,
                 frame_id: str = "world", force_scale: float = 0.02) -> MarkerArray:
    """The markers for one drawn ``sample`` (and the exact state ``truth``, if known).

    Parameters
    ----------
    geometry : CartPoleGeometry
        l, track, cart sizes [m].
    sample : Sample
        The measured state drawn (``joint_states``); its stamp stamps every marker.
    truth : Sample, optional
        ``true_state``, drawn as a translucent ghost.
    frame_id : str
        Fixed frame of the markers.
    force_scale : float
        Arrow length per newton [m/N].
    """
    header = _header(frame_id, sample.stamp_ns)
    g = geometry
    half = g.track_half
    stop_x = g.track_limit + 0.5 * g.cart_width if g.has_stops else 0.0
    markers = [
        _marker(header, "track", 0, Marker.CUBE, TRACK,
                (g.track_centre(sample.x), 0.0, -0.005), scale=(2 * half, 0.04, 0.01)),
        *(_marker(header, "stops", i, Marker.CUBE, STOP, (sx, 0.0, 0.5 * g.cart_height),
                  scale=(0.01, g.cart_depth * 1.5, g.cart_height), show=g.has_stops)
          for i, sx in enumerate((-stop_x, stop_x))),
        *_body(header, g, sample, "", CART, POLE),
    ]
    force = sample.effort if sample.effort == sample.effort else 0.0  # NaN: no arrow
    length = force * force_scale
    arrow = _marker(header, "force", 0, Marker.ARROW, FORCE,
                    scale=(0.015, 0.03, 0.03), show=abs(length) >= MIN_ARROW)
    start = (sample.x + math.copysign(0.5 * g.cart_width, length), 0.0, 0.5 * g.cart_height)
    arrow.points = [Point(x=start[0], y=start[1], z=start[2]),
                    Point(x=start[0] + length, y=start[1], z=start[2])]
    markers.append(arrow)
    if truth is not None:
        markers += _body(header, g, truth, "true_", GHOST, GHOST)
    else:
        markers += _body(header, g, sample, "true_", GHOST, GHOST, show=False)
    return MarkerArray(markers=markers)
