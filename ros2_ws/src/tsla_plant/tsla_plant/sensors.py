r"""What a driver measures: encoders, a velocity estimator, measurement noise, I/O delay.

The plant integrates the true state; a :class:`SensorChain` turns it, sample by sample,
into the measured state that goes on ``joint_states`` (the true one goes on
``true_state``). Plain numerics, no ROS import.

Encoders (incremental, zeroed at start)
    :math:`y = y_0 + r \cdot \lfloor (p - y_0 + n)/r + \tfrac12 \rfloor`: the position
    :math:`p` plus optional noise :math:`n`, quantised to whole counts of resolution
    :math:`r` [m or rad per count] about the offset :math:`y_0`, the position at start
    (the encoder counts from where the plant was held). :math:`r = 0` passes the value
    through.

Velocity (what a driver does with counts)
    A filtered differentiator of the measured position, :math:`\omega_c = 2\pi f_c`,

    .. math::

        H_1(s) = \frac{\omega_c s}{s + \omega_c}, \qquad
        H_2(s) = \frac{\omega_c^2 s}{s^2 + 2\zeta\omega_c s + \omega_c^2}

    discretised with Tustin's rule :math:`s \to (2/T)(z - 1)/(z + 1)` (no pre-warping:
    the derivative is exact at low frequency, where a velocity estimate matters, while
    the corner moves down to :math:`(1/\pi T)\arctan(\omega_c T/2)`, e.g. 42.3 Hz for
    50 Hz at 200 Hz). The filter starts at rest (output 0 for a constant position).
    Order 0 passes the true velocity through (the ``ideal`` profile).

Measurement noise
    Optional Gaussian noise on each position before quantisation, seeded: the noise of
    sample k is a pure function of (seed, k), so lockstep runs repeat exactly.

Measurement delay
    The sample published at tick k carries what was measured at tick k - d (the
    measurement at start before that).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from tsla_plant.errors import ParameterError

NOISE_BLOCK = 1024
"""Noise draws generated per block (two per sample: cart, pole)."""


@dataclass(frozen=True)
class SensorParams:
    """The sensing side of a hardware profile (see the module docstring).

    Attributes
    ----------
    cart_resolution : float
        Cart encoder resolution [m/count]; 0 = exact.
    pole_resolution : float
        Pendulum encoder resolution [rad/count]; 0 = exact.
    velocity_order : int
        0 (true velocity), 1 or 2 (filtered differentiator).
    velocity_cutoff_hz : float
        Cut-off f_c of the differentiator [Hz], below Nyquist.
    velocity_damping : float
        Damping ratio zeta of the second-order filter [-].
    cart_noise_std, pole_noise_std : float
        Standard deviation of the position noise [m], [rad] (0: none).
    noise_seed : int
        Seed of the measurement noise.
    measurement_delay : int
        Delay of the published measurement [ticks].
    """

    cart_resolution: float = 0.0
    pole_resolution: float = 0.0
    velocity_order: int = 0
    velocity_cutoff_hz: float = 50.0
    velocity_damping: float = 0.9
    cart_noise_std: float = 0.0
    pole_noise_std: float = 0.0
    noise_seed: int = 0
    measurement_delay: int = 0

    def __post_init__(self) -> None:
        for name in ("cart_resolution", "pole_resolution", "cart_noise_std", "pole_noise_std"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v >= 0):
                raise ParameterError(name, v, "a finite number >= 0 (0: off)")
        if self.velocity_order not in (0, 1, 2) or isinstance(self.velocity_order, bool):
            raise ParameterError("velocity_order", self.velocity_order, "0, 1 or 2")
        v = self.velocity_cutoff_hz
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v > 0):
            raise ParameterError("velocity_cutoff_hz", v, "a finite frequency > 0 Hz")
        z = self.velocity_damping
        if isinstance(z, bool) or not isinstance(z, (int, float)) or not (
                math.isfinite(z) and 0 < z <= 10):
            raise ParameterError("velocity_damping", z, "a damping ratio in (0, 10]")
        for name in ("noise_seed", "measurement_delay"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ParameterError(name, v, "an integer >= 0")

    @property
    def exact(self) -> bool:
        """True when the measurement is the true state (today's ideal plant)."""
        return (self.cart_resolution == 0 and self.pole_resolution == 0
                and self.velocity_order == 0 and self.cart_noise_std == 0
                and self.pole_noise_std == 0 and self.measurement_delay == 0)


def quantise(value: float, offset: float, resolution: float) -> float:
    """``offset + resolution * floor((value - offset) / resolution + 1/2)``; exact if 0."""
    if resolution == 0.0:
        return value
    return offset + resolution * math.floor((value - offset) / resolution + 0.5)


def differentiator_coefficients(order: int, cutoff_hz: float, damping: float,
                                dt: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    r"""Tustin coefficients ``(b, a)`` of the filtered differentiator.

    ``H(z) = (b_0 + b_1 z^{-1} [+ b_2 z^{-2}]) / (1 + a_1 z^{-1} [+ a_2 z^{-2}])``, with
    ``a[0] = 1``; see the module docstring for :math:`H(s)`.

    Raises
    ------
    ParameterError
        If the cut-off is not below the Nyquist frequency ``1 / (2 dt)``.
    """
    if not 0 < cutoff_hz < 0.5 / dt:
        raise ParameterError("velocity_cutoff_hz", cutoff_hz,
                             f"below the Nyquist frequency {0.5 / dt:g} Hz of the plant rate")
    w = 2.0 * math.pi * cutoff_hz
    k = 2.0 / dt
    if order == 1:
        # w s / (s + w), s = k (z-1)/(z+1):  w k (1 - z^-1) / ((k + w) + (w - k) z^-1)
        d0 = k + w
        return (w * k / d0, -w * k / d0), (1.0, (w - k) / d0)
    if order == 2:
        # w^2 s / (s^2 + 2 zeta w s + w^2)
        d0 = k * k + 2 * damping * w * k + w * w
        b0 = w * w * k / d0
        a1 = (2 * w * w - 2 * k * k) / d0
        a2 = (k * k - 2 * damping * w * k + w * w) / d0
        return (b0, 0.0, -b0), (1.0, a1, a2)
    raise ParameterError("velocity_order", order, "1 or 2 for a filtered differentiator")


class Differentiator:
    """The velocity estimator of one axis: a direct-form-II-transposed IIR filter.

    Parameters
    ----------
    order, cutoff_hz, damping : see :class:`SensorParams`
    dt : float
        Sample period [s].
    initial : float
        Position at start: the filter starts at rest there (output 0).
    """

    def __init__(self, order: int, cutoff_hz: float, damping: float, dt: float,
                 initial: float = 0.0) -> None:
        self.b, self.a = differentiator_coefficients(order, cutoff_hz, damping, dt)
        self.reset(initial)

    def reset(self, initial: float = 0.0) -> None:
        """Rest at ``initial``: the state a constant input ``initial`` leaves."""
        b, a = self.b, self.a
        # steady state of DF-II-T for a constant input u with output y = H(1) u = 0
        if len(b) == 2:
            self.z = [b[1] * initial - a[1] * 0.0]
        else:
            z1 = (b[1] + b[2]) * initial - (a[1] + a[2]) * 0.0
            self.z = [z1, b[2] * initial]

    def step(self, u: float) -> float:
        """Feed one position sample; return the velocity estimate."""
        b, a, z = self.b, self.a, self.z
        y = b[0] * u + z[0]
        if len(z) == 1:
            z[0] = b[1] * u - a[1] * y
        else:
            z[0] = b[1] * u - a[1] * y + z[1]
            z[1] = b[2] * u - a[2] * y
        return y


class SensorChain:
    """True state -> measured state, one call per sample (see the module docstring).

    Parameters
    ----------
    params : SensorParams
    dt : float
        Sample period [s].
    initial_state : sequence of 4 floats
        ``[x, xdot, theta, thetadot]`` at start: the encoder offsets, and the measurement
        the delay line holds before the first delayed sample.
    """

    def __init__(self, params: SensorParams, dt: float,
                 initial_state: tuple[float, float, float, float]) -> None:
        self.params = params
        self.dt = float(dt)
        p = params
        if p.velocity_order:  # checks the cut-off against Nyquist now
            differentiator_coefficients(p.velocity_order, p.velocity_cutoff_hz,
                                        p.velocity_damping, self.dt)
        self.reset(initial_state)

    def reset(self, initial_state: tuple[float, float, float, float]) -> None:
        """Zero the encoders at ``initial_state`` and empty the filters and delay line."""
        p = self.params
        self.offset = (float(initial_state[0]), float(initial_state[2]))
        self._filters: tuple[Differentiator, Differentiator] | None = None
        if p.velocity_order:
            self._filters = (
                Differentiator(p.velocity_order, p.velocity_cutoff_hz, p.velocity_damping,
                               self.dt, self.offset[0]),
                Differentiator(p.velocity_order, p.velocity_cutoff_hz, p.velocity_damping,
                               self.dt, self.offset[1]))
        first = (self.offset[0], 0.0 if p.velocity_order else float(initial_state[1]),
                 self.offset[1], 0.0 if p.velocity_order else float(initial_state[3]))
        self._line: deque[tuple[float, float, float, float]] = deque(
            [first] * p.measurement_delay)
        self._blocks: dict[int, np.ndarray] = {}

    def _noise(self, k: int) -> tuple[float, float]:
        p = self.params
        if p.cart_noise_std == 0 and p.pole_noise_std == 0:
            return 0.0, 0.0
        b, i = divmod(2 * k, NOISE_BLOCK)
        blk = self._blocks.get(b)
        if blk is None:
            seq = np.random.SeedSequence(p.noise_seed, spawn_key=(b,))
            blk = np.random.Generator(np.random.PCG64(seq)).standard_normal(NOISE_BLOCK)
            self._blocks = {b: blk}  # samples are read in order: keep one block
        return p.cart_noise_std * float(blk[i]), p.pole_noise_std * float(blk[i + 1])

    def measure(self, k: int, state: tuple[float, float, float, float]
                ) -> tuple[float, float, float, float]:
        """The measurement of sample ``k`` (>= 0) of the true ``state``, after the delay."""
        p = self.params
        if p.exact:
            return (float(state[0]), float(state[1]), float(state[2]), float(state[3]))
        nx, nt = self._noise(k)
        x = quantise(float(state[0]) + nx, self.offset[0], p.cart_resolution)
        th = quantise(float(state[2]) + nt, self.offset[1], p.pole_resolution)
        if self._filters is not None:
            xd, thd = self._filters[0].step(x), self._filters[1].step(th)
        else:
            xd, thd = float(state[1]), float(state[3])
        now = (x, xd, th, thd)
        if not p.measurement_delay:
            return now
        self._line.append(now)
        return self._line.popleft()
