"""The view's memory of the loop: the newest sample and the last seconds of x, phi and the
applied force (no ROS import).

Messages are *stored* as they arrive (at up to the plant rate, e.g. 1 kHz) and *read* at
the display rate: the page never redraws per message. Receipt times are wall-clock
(``time.monotonic``), so "no data" means "nothing arrived lately", whatever the plant
clock does.
"""

from __future__ import annotations

import math
import threading
from dataclasses import asdict, dataclass

import numpy as np

from tsla_msgs_py.formats import JsonObject
from tsla_msgs_py.types import FloatArray
from tsla_plant.dynamics import wrap_angle
from tsla_tools.analysis.strict_json import Fields

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class Sample:
    """One ``joint_states`` (or ``true_state``) message.

    Attributes
    ----------
    stamp_ns : int
        ``header.stamp``: plant time [ns].
    x, xdot, theta, thetadot : float
        Measured state [m, m/s, rad, rad/s]; theta from the downward vertical.
    effort : float
        ``effort[cart]``: the force the actuator applied on the cart [N] (NaN if absent).
    origin_ns : int
        The run's time origin [ns]: 0 for lockstep stamps, the first sample's stamp for
        realtime (system-clock) stamps (:mod:`tsla_msgs_py.plant_time`).
    """

    stamp_ns: int
    x: float
    xdot: float
    theta: float
    thetadot: float
    effort: float
    origin_ns: int = 0

    @property
    def t(self) -> float:
        """Plant time [s]: since the origin."""
        return (self.stamp_ns - self.origin_ns) / NS_PER_S

    @property
    def phi(self) -> float:
        """Deviation from upright, wrap(theta - pi) [rad]."""
        return wrap_angle(self.theta - math.pi)

    def to_dict(self) -> JsonObject:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: JsonObject) -> Sample:
        f = Fields(data, source="view sample")
        return cls(stamp_ns=f.int_("stamp_ns"), origin_ns=f.int_("origin_ns", 0),
                   **{k: f.float_(k) for k in ("x", "xdot", "theta", "thetadot", "effort")})


@dataclass(frozen=True)
class Series:
    """Strip-chart data: plant time ``t`` [s] and ``x`` [m], ``phi`` [rad], ``force`` [N],
    each of shape (n,), oldest first."""

    t: FloatArray
    x: FloatArray
    phi: FloatArray
    force: FloatArray

    def __len__(self) -> int:
        return int(self.t.size)


class StateBuffer:
    """Thread-safe ring of the last ``window`` seconds of samples, plus the newest one.

    Parameters
    ----------
    window : float
        Span kept for the strip charts [s] of plant time.
    capacity : int
        Samples kept (at least ``window`` x the highest plant rate; 1 kHz x 10 s by default
        would need 10000: the default, 20000, leaves room for a 2 kHz plant).
    """

    def __init__(self, window: float = 10.0, capacity: int = 20000) -> None:
        if not (window > 0 and capacity >= 2):
            raise ValueError(f"window={window!r} s, capacity={capacity!r}: need window > 0 "
                             "and capacity >= 2")
        self.window = float(window)
        self._lock = threading.Lock()
        self._data = np.zeros((capacity, 4))  # t [s], x, phi, force
        self._n = 0  # samples stored (<= capacity)
        self._head = 0  # next write position
        self._latest: Sample | None = None
        self._received = -math.inf
        self.count = 0
        self.restarts = 0

    def push(self, sample: Sample, received: float) -> None:
        """Store ``sample``, received at wall time ``received`` [s] (``time.monotonic``).
        A stamp older than the newest (a replay that loops, a plant restarted) starts
        the charts over."""
        with self._lock:
            if self._latest is not None and sample.stamp_ns < self._latest.stamp_ns:
                self._n = self._head = 0
                self.restarts += 1
            self._data[self._head] = (sample.t, sample.x, sample.phi, sample.effort)
            self._head = (self._head + 1) % len(self._data)
            self._n = min(self._n + 1, len(self._data))
            self._latest = sample
            self._received = received
            self.count += 1

    def latest(self) -> Sample | None:
        with self._lock:
            return self._latest

    def age(self, now: float) -> float:
        """Wall time since the newest sample arrived [s] (inf before the first)."""
        with self._lock:
            return now - self._received

    def clear(self) -> None:
        with self._lock:
            self._n = self._head = 0
            self._latest = None
            self._received = -math.inf

    def series(self, max_points: int = 400) -> Series:
        """The samples of the last ``window`` seconds (plant time, up to the newest),
        thinned to at most ``max_points`` by keeping every k-th one (the newest kept)."""
        with self._lock:
            n, head = self._n, self._head
            if n == 0:
                empty = np.zeros(0)
                return Series(empty, empty, empty, empty)
            idx = (head - n + np.arange(n)) % len(self._data)
            rows = self._data[idx]
        rows = rows[rows[:, 0] >= rows[-1, 0] - self.window]
        if len(rows) > max_points:
            step = math.ceil(len(rows) / max_points)
            rows = rows[::-1][::step][::-1]
        return Series(t=rows[:, 0].copy(), x=rows[:, 1].copy(), phi=rows[:, 2].copy(),
                      force=rows[:, 3].copy())
