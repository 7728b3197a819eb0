"""Disturbance signals of the TS-LA experiments (numerics only, no rclpy import).

Two kinds of disturbance, as in the paper's Sections 4.2 and 4.3:

* :class:`Impulse`: Simulink-style "two cascaded steps": a step of ``+amplitude`` at
  ``time`` and a step of ``-amplitude`` at ``time + width``, i.e. a rectangular pulse of
  area ``amplitude * width`` (N s on the cart, N m s on the hinge).
* :class:`BandLimitedWhiteNoise`: Simulink's *Band-Limited White Noise* block: a
  sample-and-hold sequence with sample time ``Ts`` whose samples are
  ``sqrt(power / Ts) * N(0, 1)`` (variance ``power / Ts``), seeded.

Targets (:class:`Target`): ``cart`` = a force on the cart [N] (``wrench.force.x`` of the
``disturbance`` topic); ``pole`` = a torque about the pole hinge [N m], positive towards
increasing theta (``wrench.torque.z``).

Time is handled in integer nanoseconds (the resolution of a ROS stamp): every time given
in seconds is rounded to the nearest nanosecond before it is compared with a sample
instant. So a pulse starting at 1.0 s of width 0.1 s, sampled at 200 Hz (stamps
``k * 5_000_000`` ns), is active on exactly 20 ticks, with no floating-point edge
effects. Intervals are half-open: a pulse is active for ``time <= t < time + width``.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from tsla_msgs_py.types import FloatArray
from tsla_plant.errors import DisturbanceError

NS_PER_S = 1_000_000_000
NOISE_BLOCK = 1024
"""Noise samples generated per block; block ``b`` holds samples ``b*NOISE_BLOCK ...``."""


class Target(StrEnum):
    """Where a disturbance acts."""

    CART = "cart"  # force on the cart [N], wrench.force.x
    POLE = "pole"  # torque on the pole hinge [N m], + towards increasing theta, wrench.torque.z

    @classmethod
    def parse(cls, value: str | Target, name: str = "target") -> Target:
        """``"cart"``/``"pole"`` (case-insensitive) -> :class:`Target`."""
        if isinstance(value, Target):
            return value
        try:
            return cls(str(value).strip().lower())
        except ValueError:
            raise DisturbanceError(
                f"{name}={value!r} is invalid: use one of {[t.value for t in cls]}") from None


def to_ns(t: float | int, name: str = "time") -> int:
    """Seconds -> integer nanoseconds (rounded to the nearest nanosecond)."""
    value = float(t)
    if not math.isfinite(value):
        raise DisturbanceError(f"{name}={t!r} is invalid: it must be a finite time in seconds")
    return round(value * NS_PER_S)


def _finite(value: float, name: str) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise DisturbanceError(f"{name}={value!r} is invalid: it must be a finite number")
    return v


@dataclass(frozen=True)
class Impulse:
    """A rectangular pulse built from two cascaded steps.

    ``+amplitude`` from ``time`` (a step up) and back to 0 at ``time + width`` (a step of
    ``-amplitude``): value ``amplitude`` for ``time <= t < time + width``, 0 elsewhere.
    Area ``amplitude * width``.

    Parameters
    ----------
    amplitude : float
        Height of the pulse: N for :attr:`Target.CART`, N m for :attr:`Target.POLE`.
        Any sign.
    width : float
        Duration [s], > 0.
    target : Target or str
        ``"cart"`` or ``"pole"``.
    time : float
        Onset [s], in the plant's time (the ``joint_states`` stamps).
    """

    amplitude: float
    width: float
    target: Target | str = Target.CART
    time: float = 0.0
    start_ns: int = field(init=False, repr=False)
    stop_ns: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        _finite(self.amplitude, "impulse amplitude")
        width = _finite(self.width, "impulse width")
        if width <= 0.0:
            raise DisturbanceError(f"impulse width={self.width!r} s is invalid: it must be > 0")
        object.__setattr__(self, "target", Target.parse(self.target, "impulse target"))
        start = to_ns(self.time, "impulse time")
        stop = start + to_ns(width, "impulse width")
        if stop <= start:
            raise DisturbanceError(
                f"impulse width={self.width!r} s is invalid: shorter than 1 ns")
        object.__setattr__(self, "start_ns", start)
        object.__setattr__(self, "stop_ns", stop)

    @property
    def area(self) -> float:
        """``amplitude * width`` (N s or N m s)."""
        return float(self.amplitude) * float(self.width)

    def value_ns(self, t_ns: int) -> float:
        """Pulse value at ``t_ns`` [ns]: the sum of the two steps."""
        up = self.amplitude if t_ns >= self.start_ns else 0.0
        down = -self.amplitude if t_ns >= self.stop_ns else 0.0
        return float(up + down)

    def value(self, t: float) -> float:
        """Pulse value at ``t`` [s]."""
        return self.value_ns(to_ns(t))


class BandLimitedWhiteNoise:
    """Simulink's Band-Limited White Noise: seeded sample-and-hold Gaussian noise.

    The k-th held sample is ``n_k = sqrt(power / ts) * z_k`` with ``z_k ~ N(0, 1)``,
    held for ``start + k*ts <= t < start + (k+1)*ts``; variance ``power / ts``, so the
    power spectral density is ``power`` (one-sided band up to ~``1/(2 ts)``), as in
    Simulink (whose grid starts at ``start = 0``).

    ``z_k`` is a deterministic function of ``(seed, k)``: samples are drawn in blocks of
    :data:`NOISE_BLOCK`, block ``b`` from ``numpy.random.Generator(PCG64(SeedSequence(
    seed, spawn_key=(b,))))``. Any query order therefore gives the same values.

    Parameters
    ----------
    power : float
        Noise power (PSD height), >= 0 (0 gives a zero signal).
    ts : float
        Sample time [s], > 0.
    seed : int
        Non-negative integer seed (Simulink's default is 23341).
    target : Target or str
        ``"cart"`` (N) or ``"pole"`` (N m).
    start : float
        Time [s] the noise switches on; the sample grid starts there.
    stop : float or None
        Time [s] it switches off (exclusive). ``None``, ``inf`` or ``<= 0`` mean never.
    """

    def __init__(self, power: float, ts: float, seed: int = 23341,
                 target: Target | str = Target.CART, start: float = 0.0,
                 stop: float | None = None) -> None:
        p = _finite(power, "noise power")
        if p < 0.0:
            raise DisturbanceError(f"noise power={power!r} is invalid: it must be >= 0")
        step = _finite(ts, "noise ts")
        if step <= 0.0:
            raise DisturbanceError(f"noise ts={ts!r} s is invalid: it must be > 0")
        if isinstance(seed, bool) or int(seed) != seed or int(seed) < 0:
            raise DisturbanceError(
                f"noise seed={seed!r} is invalid: it must be a non-negative integer")
        self.power = p
        self.ts = step
        self.seed = int(seed)
        self.target = Target.parse(target, "noise target")
        self.start = _finite(start, "noise start")
        self.start_ns = to_ns(self.start, "noise start")
        self.ts_ns = to_ns(step, "noise ts")
        if self.ts_ns <= 0:
            raise DisturbanceError(f"noise ts={ts!r} s is invalid: shorter than 1 ns")
        if stop is not None and math.isnan(float(stop)):
            raise DisturbanceError(f"noise stop={stop!r} is invalid: use a time, <= 0 or inf")
        if stop is None or math.isinf(float(stop)) or float(stop) <= 0.0:
            self.stop: float = math.inf
            self.stop_ns: int | None = None
        else:
            self.stop = _finite(stop, "noise stop")
            self.stop_ns = to_ns(self.stop, "noise stop")
            if self.stop_ns <= self.start_ns:
                raise DisturbanceError(
                    f"noise stop={stop!r} s is invalid: it must be after start={start!r} s "
                    "(or <= 0 / inf for never)")
        self.std = math.sqrt(p / step)
        self._blocks: OrderedDict[int, FloatArray] = OrderedDict()

    def __repr__(self) -> str:
        return (f"BandLimitedWhiteNoise(power={self.power!r}, ts={self.ts!r}, "
                f"seed={self.seed!r}, target={self.target.value!r}, start={self.start!r}, "
                f"stop={self.stop!r})")

    def _block(self, b: int) -> FloatArray:
        blk = self._blocks.get(b)
        if blk is None:
            ss = np.random.SeedSequence(self.seed, spawn_key=(b,))
            blk = np.random.Generator(np.random.PCG64(ss)).standard_normal(NOISE_BLOCK)
            self._blocks[b] = blk
            if len(self._blocks) > 8:
                self._blocks.popitem(last=False)
        else:
            self._blocks.move_to_end(b)
        return blk

    def sample(self, k: int) -> float:
        """The k-th held sample (k >= 0), ``sqrt(power/ts) * z_k``."""
        if k < 0:
            raise DisturbanceError(f"noise sample index k={k} is invalid: it must be >= 0")
        b, i = divmod(int(k), NOISE_BLOCK)
        return float(self.std * self._block(b)[i])

    def index_ns(self, t_ns: int) -> int | None:
        """Index of the sample held at ``t_ns``, or ``None`` outside ``[start, stop)``."""
        if t_ns < self.start_ns or (self.stop_ns is not None and t_ns >= self.stop_ns):
            return None
        return (t_ns - self.start_ns) // self.ts_ns

    def value_ns(self, t_ns: int) -> float:
        """Noise value at ``t_ns`` [ns] (0 outside ``[start, stop)``)."""
        k = self.index_ns(t_ns)
        return 0.0 if k is None else self.sample(k)

    def value(self, t: float) -> float:
        """Noise value at ``t`` [s]."""
        return self.value_ns(to_ns(t))


class DisturbanceSchedule:
    """Impulses and noise sources summed per target: ``value(t) -> (force, torque)``.

    Parameters
    ----------
    impulses : iterable of Impulse
    noise : BandLimitedWhiteNoise, iterable of them, or None
    """

    def __init__(self, impulses: Iterable[Impulse] = (),
                 noise: BandLimitedWhiteNoise | Iterable[BandLimitedWhiteNoise] | None = None
                 ) -> None:
        self.impulses: list[Impulse] = list(impulses)
        if noise is None:
            self.noise: list[BandLimitedWhiteNoise] = []
        elif isinstance(noise, BandLimitedWhiteNoise):
            self.noise = [noise]
        else:
            self.noise = list(noise)

    def __repr__(self) -> str:
        return f"DisturbanceSchedule(impulses={self.impulses!r}, noise={self.noise!r})"

    def add_impulse(self, impulse: Impulse) -> None:
        """Append an impulse (for example one fired on request)."""
        self.impulses.append(impulse)

    def value_ns(self, t_ns: int) -> tuple[float, float]:
        """(cart force [N], hinge torque [N m]) at ``t_ns`` [ns]."""
        force = 0.0
        torque = 0.0
        sources: list[Impulse | BandLimitedWhiteNoise] = [*self.impulses, *self.noise]
        for src in sources:
            v = src.value_ns(t_ns)
            if src.target is Target.CART:
                force += v
            else:
                torque += v
        return force, torque

    def value(self, t: float) -> tuple[float, float]:
        """(cart force [N], hinge torque [N m]) at ``t`` [s]."""
        return self.value_ns(to_ns(t))

    def values(self, times: Sequence[float] | FloatArray) -> FloatArray:
        """``(N, 2)`` array of ``[force, torque]`` at each time [s]."""
        out = np.zeros((len(times), 2))
        for i, t in enumerate(times):
            out[i] = self.value(float(t))
        return out
