r"""Dry friction of the cart over a batch: :mod:`tsla_plant.friction` elementwise.

Each RK4 sub-step of :func:`tsla_plant.friction.step_with_dry_friction` (Karnopp's
stick-slip model), for every case at once, with the same arithmetic:

* a case that is **stuck** (or at exactly zero velocity) stays held while the friction
  needed to hold it, :math:`F_f = m l(\ddot\theta\cos\theta - \dot\theta^2\sin\theta) - F`
  with :math:`\ddot\theta = (\tau - m g l\sin\theta)/(I + m l^2)`, is within
  :math:`F_s^* = \max(F_s, F_c)`: only the pendulum moves (its own RK4, cart still);
* otherwise it **slips** against :math:`-F_c\,\mathrm{sign}`, the sign frozen over the
  sub-step (that of ``xdot``, or of the push at a breakaway), and sticks at the end of the
  sub-step if the velocity went through zero and the holding force is within
  :math:`F_s^*`.

Cases without dry friction reduce exactly to the plain RK4 step (``F_c = 0``, never held).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from tsla_msgs_py.types import BoolArray, FloatArray


class FrictionPlant(Protocol):
    """What the friction reads of a :class:`~tsla_plant.batch.BatchPlant`."""

    @property
    def coulomb_friction(self) -> FloatArray: ...

    @property
    def static_friction(self) -> FloatArray: ...


class Rk4Core(Protocol):
    """What the friction uses of the batch plant's RK4 (``tsla_plant.batch._Rk4``): its
    constants ``m l``, ``I + m l^2``, ``m g l`` per case and its step."""

    @property
    def ml(self) -> FloatArray: ...

    @property
    def a22(self) -> FloatArray: ...

    @property
    def mgl(self) -> FloatArray: ...

    def step(self, Z: FloatArray, dt: float, base: FloatArray, damp: FloatArray | None,
             df: FloatArray, tau: FloatArray, fc: FloatArray | None = None
             ) -> tuple[FloatArray, FloatArray]: ...


class DryFriction:
    """Stick-slip state and sub-step of N carts.

    Parameters
    ----------
    plant : BatchPlant
        Its ``coulomb_friction`` and ``static_friction`` arrays [N] give F_c and F_s.
    rk : tsla_plant.batch._Rk4
        The plant's RK4 (its constants and its ``step``).
    """

    def __init__(self, plant: FrictionPlant, rk: Rk4Core) -> None:
        self.rk = rk
        self.fc = plant.coulomb_friction
        self.limit = np.maximum(plant.static_friction, plant.coulomb_friction)
        self.active: BoolArray = (self.fc > 0) | (plant.static_friction > 0)
        self.stuck = np.zeros(self.fc.shape, dtype=bool)

    def _pendulum_acc(self, th: FloatArray, tau: FloatArray) -> FloatArray:
        out: FloatArray = (tau - self.rk.mgl * np.sin(th)) / self.rk.a22
        return out

    def _holding(self, th: FloatArray, w: FloatArray, f: FloatArray,
                 tau: FloatArray) -> FloatArray:
        tdd = self._pendulum_acc(th, tau)
        out: FloatArray = self.rk.ml * (tdd * np.cos(th) - w * w * np.sin(th)) - f
        return out

    def _pendulum_rk4(self, th: FloatArray, w: FloatArray, h: float,
                      tau: FloatArray) -> tuple[FloatArray, FloatArray]:
        b1 = self._pendulum_acc(th, tau)
        t2, w2 = th + 0.5 * h * w, w + 0.5 * h * b1
        b2 = self._pendulum_acc(t2, tau)
        t3, w3 = th + 0.5 * h * w2, w + 0.5 * h * b2
        b3 = self._pendulum_acc(t3, tau)
        t4, w4 = th + h * w3, w + h * b3
        b4 = self._pendulum_acc(t4, tau)
        k = h / 6.0
        return th + k * (w + 2 * w2 + 2 * w3 + w4), w + k * (b1 + 2 * b2 + 2 * b3 + b4)

    def step(self, Z: FloatArray, h: float, base: FloatArray, damp: FloatArray | None,
             df: FloatArray, tau: FloatArray) -> tuple[FloatArray, FloatArray]:
        """One sub-step of ``h`` [s] -> (new Z, mean force without friction); updates
        :attr:`stuck`. The force law is that of ``_Rk4.step``."""
        v, th, w = Z[1], Z[2], Z[3]
        f0 = base + df if damp is None else base - damp * 0.0 + df
        check = self.active & (self.stuck | (v == 0.0))
        need = self._holding(th, w, f0, tau)
        hold = check & (np.abs(need) <= self.limit)
        direction = np.where(check, np.where(need > 0, -1.0, 1.0), np.where(v > 0, 1.0, -1.0))
        fc = self.fc * direction
        new, mean = self.rk.step(Z, h, base, damp, df, tau, fc)
        reversed_ = self.active & ~hold & (new[1] * direction < 0.0)
        stick = reversed_ & (np.abs(self._holding(new[2], new[3], f0, tau)) <= self.limit)
        th2, w2 = self._pendulum_rk4(th, w, h, tau)
        out = new.copy()
        out[1] = np.where(stick, 0.0, new[1])
        held = np.stack([Z[0], np.zeros_like(v), th2, w2])
        out = np.where(hold, held, out)
        self.stuck = hold | stick
        mean_out: FloatArray = np.where(hold, f0, mean + fc)
        return out, mean_out
