"""Inputs of the batched plant: the law and sensor interfaces, and the disturbance arrays.

:class:`BatchLaw` and :class:`MeasurementStage` are the interfaces of the control law and
of the per-sample sensor stage that :func:`tsla_plant.batch.simulate` calls.

:class:`BatchDisturbance` holds, for every control tick k, the cart force [N] and the hinge
torque [N m] that :meth:`tsla_plant.disturbance.DisturbanceSchedule.value` gives at the
tick start ``t_k = k / rate_hz`` (sampled and held, as :func:`tsla_plant.integrate.integrate`
does), either one series shared by every case ``(n, 1)`` or one per case ``(n, N)``.

The series are computed with the schedule's own semantics, vectorised over the ticks:
``t_k`` is rounded to integer nanoseconds, an :class:`~tsla_plant.disturbance.Impulse` is
the sum of its two steps (``+a`` from ``start_ns``, ``-a`` from ``stop_ns``), a
:class:`~tsla_plant.disturbance.BandLimitedWhiteNoise` sample ``k`` is ``std * z_k`` with
``z`` drawn in blocks of ``NOISE_BLOCK`` from ``PCG64(SeedSequence(seed, spawn_key=(b,)))``
(the documented construction), and the sources are summed per target in the schedule's
order (impulses, then noise). The tests compare every value with ``schedule.value``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tsla_msgs_py.types import FloatArray
from tsla_plant.disturbance import (
    NOISE_BLOCK,
    NS_PER_S,
    BandLimitedWhiteNoise,
    DisturbanceSchedule,
    Impulse,
    Target,
)
from tsla_plant.errors import ParameterError


class BatchLaw(Protocol):
    """A control law over a batch: deviation states ``(4, N)`` -> forces ``(N,)`` [N].

    ``dev`` rows are ``x [m], xdot [m/s], phi [rad], phidot [rad/s]`` (phi wrapped to
    (-pi, pi]); ``t`` is the sample time [s], shared by every case.
    """

    def reset(self) -> None: ...

    def compute(self, t: float, dev: FloatArray) -> FloatArray: ...


class MeasurementStage(Protocol):
    """Per-sample sensor stage: true state ``(4, N)`` -> measured state ``(4, N)``.

    The hardware profile's sensors (:class:`tsla_plant.batch_sensors.BatchSensors`:
    encoder quantisation, filtered differentiator, seeded noise, measurement delay), with
    per-case filter state kept by the object. ``reset`` gets the initial true state
    ``(4, N)`` (the encoders' zero) once before the first sample; ``measure`` is called for
    samples 0, 1, ... in order.
    """

    def reset(self, initial: FloatArray) -> None: ...

    def measure(self, k: int, t: float, state: FloatArray) -> FloatArray: ...


def tick_ns(n_ticks: int, rate_hz: float) -> np.ndarray:
    """Integer-nanosecond stamps of the tick starts, ``round((k / rate_hz) * 1e9)``, (n,)."""
    t = np.arange(n_ticks) / float(rate_hz)
    return np.rint(t * NS_PER_S).astype(np.int64)


def _impulse_series(imp: Impulse, t_ns: np.ndarray) -> FloatArray:
    a = float(imp.amplitude)
    up = np.where(t_ns >= imp.start_ns, a, 0.0)
    down = np.where(t_ns >= imp.stop_ns, -a, 0.0)
    out: FloatArray = up + down
    return out


def _noise_series(noise: BandLimitedWhiteNoise, t_ns: np.ndarray) -> FloatArray:
    active = t_ns >= noise.start_ns
    if noise.stop_ns is not None:
        active &= t_ns < noise.stop_ns
    out = np.zeros(t_ns.shape)
    if not active.any():
        return out
    idx = (t_ns[active] - noise.start_ns) // noise.ts_ns
    n_blocks = int(idx.max()) // NOISE_BLOCK + 1
    z = np.concatenate([
        np.random.Generator(np.random.PCG64(
            np.random.SeedSequence(noise.seed, spawn_key=(b,)))).standard_normal(NOISE_BLOCK)
        for b in range(n_blocks)])
    out[active] = noise.std * z[idx]
    return out


def schedule_series(schedule: DisturbanceSchedule | None, n_ticks: int, rate_hz: float
                    ) -> tuple[FloatArray, FloatArray]:
    """``(force (n,), torque (n,))`` of one schedule at the tick starts."""
    t_ns = tick_ns(n_ticks, rate_hz)
    force = np.zeros(n_ticks)
    torque = np.zeros(n_ticks)
    if schedule is None:
        return force, torque
    sources: list[Impulse | BandLimitedWhiteNoise] = [*schedule.impulses, *schedule.noise]
    for src in sources:
        v = (_impulse_series(src, t_ns) if isinstance(src, Impulse)
             else _noise_series(src, t_ns))
        if src.target is Target.CART:
            force = force + v
        else:
            torque = torque + v
    return force, torque


@dataclass(frozen=True)
class BatchDisturbance:
    """Per-tick disturbance of a batch.

    Attributes
    ----------
    force : ndarray (n, 1) or (n, N)
        Force on the cart held over tick k [N].
    torque : ndarray (n, 1) or (n, N)
        Torque on the pole hinge held over tick k [N m], + towards increasing theta.
    """

    force: FloatArray
    torque: FloatArray

    def __post_init__(self) -> None:
        for name in ("force", "torque"):
            arr = getattr(self, name)
            if arr.ndim != 2 or not np.all(np.isfinite(arr)):
                raise ParameterError(f"disturbance.{name}", f"array {arr.shape}",
                                     "a finite (n_ticks, 1 or N) array")
        if self.force.shape[0] != self.torque.shape[0]:
            raise ParameterError("disturbance", f"{self.force.shape} / {self.torque.shape}",
                                 "force and torque of the same number of ticks")

    @property
    def n_ticks(self) -> int:
        return int(self.force.shape[0])

    def at(self, k: int) -> tuple[FloatArray, FloatArray]:
        """``(force, torque)`` of tick k, shapes (1,) or (N,)."""
        return self.force[k], self.torque[k]

    @classmethod
    def zero(cls, n_ticks: int) -> BatchDisturbance:
        return cls(np.zeros((n_ticks, 1)), np.zeros((n_ticks, 1)))

    @classmethod
    def shared(cls, schedule: DisturbanceSchedule | None, n_ticks: int,
               rate_hz: float) -> BatchDisturbance:
        """One schedule for every case."""
        f, tq = schedule_series(schedule, n_ticks, rate_hz)
        return cls(f[:, None], tq[:, None])

    @classmethod
    def per_case(cls, schedules: Sequence[DisturbanceSchedule | None], n_ticks: int,
                 rate_hz: float) -> BatchDisturbance:
        """One schedule per case (``None``: no disturbance)."""
        pairs = [schedule_series(s, n_ticks, rate_hz) for s in schedules]
        return cls(np.stack([p[0] for p in pairs], axis=1),
                   np.stack([p[1] for p in pairs], axis=1))
