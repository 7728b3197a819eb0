r"""The sensors of the hardware profile over a batch: N :class:`~tsla_plant.sensors.SensorChain`.

:class:`BatchSensors` is the :class:`~tsla_plant.batch_inputs.MeasurementStage` that
:func:`tsla_plant.batch.simulate` calls once per sample: true state ``(4, N)`` -> measured
state ``(4, N)``, each case with its own :class:`~tsla_plant.sensors.SensorParams` and
filter state, with the per-case chain's arithmetic operation for operation:

* seeded position noise: sample k uses draws ``2k`` and ``2k + 1`` of the case's stream
  (blocks of ``NOISE_BLOCK`` from ``PCG64(SeedSequence(seed, spawn_key=(b,)))``);
* encoders: ``y0 + r * floor((p - y0 + n) / r + 1/2)`` about the start position (r = 0:
  the value itself);
* velocities: the Tustin filtered differentiator (direct form II transposed), started at
  rest at the start position, or the true velocity (order 0);
* measurement delay: the measurement of sample ``k - d`` (the start one before that).

A first-order filter is run as a second-order one with ``b2 = a2 = 0`` (its second state
stays 0, so the values are the same).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tsla_msgs_py.types import FloatArray
from tsla_plant.errors import ParameterError
from tsla_plant.sensors import NOISE_BLOCK, SensorParams, differentiator_coefficients


class BatchSensors:
    """N sensor chains (see the module docstring).

    Parameters
    ----------
    params : SensorParams or sequence of them (one per case)
    n : int
        Number of cases N.
    dt : float
        Sample period [s] (the filters' discretisation).
    """

    def __init__(self, params: SensorParams | Sequence[SensorParams], n: int, dt: float) -> None:
        ps = [params] * n if isinstance(params, SensorParams) else list(params)
        if len(ps) != n:
            raise ParameterError("sensors", f"{len(ps)} SensorParams",
                                 f"one for all cases or one per case ({n})")
        self.n = n
        self.params = ps

        def col(values: list[float]) -> FloatArray:
            return np.array(values, dtype=float)

        self.exact = np.array([p.exact for p in ps])
        self.res_x = col([p.cart_resolution for p in ps])
        self.res_th = col([p.pole_resolution for p in ps])
        self.std_x = col([p.cart_noise_std for p in ps])
        self.std_th = col([p.pole_noise_std for p in ps])
        self.noisy = np.array([p.cart_noise_std != 0 or p.pole_noise_std != 0 for p in ps])
        self.seeds = [p.noise_seed for p in ps]
        self.order = np.array([p.velocity_order for p in ps])
        coef = np.zeros((5, n))  # b0, b1, b2, a1, a2
        for i, p in enumerate(ps):
            if p.velocity_order:
                b, a = differentiator_coefficients(p.velocity_order, p.velocity_cutoff_hz,
                                                   p.velocity_damping, float(dt))
                coef[:, i] = (b[0], b[1], b[2] if len(b) > 2 else 0.0, a[1],
                              a[2] if len(a) > 2 else 0.0)
        self.b0: FloatArray = coef[0]
        self.b1: FloatArray = coef[1]
        self.b2: FloatArray = coef[2]
        self.a1: FloatArray = coef[3]
        self.a2: FloatArray = coef[4]
        self.delay = np.array([p.measurement_delay for p in ps], dtype=np.int64)
        self.depth = int(self.delay.max()) + 1 if n else 1

    @property
    def all_exact(self) -> bool:
        return bool(self.exact.all())

    def reset(self, initial: FloatArray) -> None:
        """Zero the encoders at ``initial (4, N)``, rest the filters, fill the delay line."""
        self.off_x = initial[0].astype(float).copy()
        self.off_th = initial[2].astype(float).copy()
        filt = self.order > 0
        self.z: list[list[FloatArray]] = []
        for off in (self.off_x, self.off_th):
            z0 = (self.b1 + self.b2) * off - (self.a1 + self.a2) * 0.0
            self.z.append([z0, self.b2 * off])
        first = np.stack([self.off_x, np.where(filt, 0.0, initial[1]), self.off_th,
                          np.where(filt, 0.0, initial[3])])
        self.first = first
        self.line = np.repeat(first[None], self.depth, axis=0)
        self.calls = 0
        self._block = -1
        self._z = np.zeros((self.n, NOISE_BLOCK))

    def _noise(self, k: int) -> tuple[FloatArray, FloatArray]:
        b, i = divmod(2 * k, NOISE_BLOCK)
        if b != self._block:
            for c in np.flatnonzero(self.noisy):
                seq = np.random.SeedSequence(self.seeds[c], spawn_key=(b,))
                self._z[c] = np.random.Generator(np.random.PCG64(seq)).standard_normal(
                    NOISE_BLOCK)
            self._block = b
        nx = np.where(self.noisy, self.std_x * self._z[:, i], 0.0)
        nt = np.where(self.noisy, self.std_th * self._z[:, i + 1], 0.0)
        return nx, nt

    @staticmethod
    def _quantise(value: FloatArray, offset: FloatArray, res: FloatArray) -> FloatArray:
        q = offset + res * np.floor((value - offset) / np.where(res != 0, res, 1.0) + 0.5)
        out: FloatArray = np.where(res != 0.0, q, value)
        return out

    def _step(self, axis: int, u: FloatArray) -> FloatArray:
        z = self.z[axis]
        y = self.b0 * u + z[0]
        z0 = self.b1 * u - self.a1 * y + z[1]
        z[1] = self.b2 * u - self.a2 * y
        z[0] = z0
        return y

    def measure(self, k: int, t: float, state: FloatArray) -> FloatArray:
        """The measurement ``(4, N)`` of sample ``k`` of the true ``state (4, N)``."""
        if self.all_exact:
            return state
        with np.errstate(all="ignore"):
            nx, nt = self._noise(k)
            x = self._quantise(state[0] + nx, self.off_x, self.res_x)
            th = self._quantise(state[2] + nt, self.off_th, self.res_th)
            filt = self.order > 0
            xd = np.where(filt, self._step(0, x), state[1])
            thd = np.where(filt, self._step(1, th), state[3])
        now = np.stack([x, xd, th, thd])
        slot = self.calls % self.depth
        self.line[slot] = now
        back = (self.calls - self.delay) % self.depth
        delayed = np.where(self.calls >= self.delay,
                           self.line[back, :, np.arange(self.n)].T, self.first)
        self.calls += 1
        out: FloatArray = np.where(self.exact, state, delayed)
        return out
