"""Jang's Mackey-Glass benchmark set (Jang 1993; MATLAB ``mgdata``), generated with numpy.

The delay equation

    dx/dt = 0.2 x(t - 17) / (1 + x(t - 17)^10) - 0.1 x(t),   x(0) = 1.2,  x(t < 0) = 0,

is integrated with classical RK4 at a step of 0.1 (the delayed value is taken on the
grid, ``x(t - 17)`` at the start of each step and held through its four stages, the usual
scheme for this set). Pairs ``[x(t-18), x(t-12), x(t-6), x(t)] -> x(t+6)`` for
``t = 118 ... 1117`` give 1000 samples: the first 500 are the training set, the last 500
the checking set.

Plain numpy and the standard library: the peers' runners import it from their own
environment (``benchmarks/.venv-peers``), the project's benchmark from the main one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

TAU = 17.0
"""Delay (time units)."""
DT = 0.1
"""RK4 step (time units)."""
X0 = 1.2
"""Initial value ``x(0)``."""
T_FIRST, T_LAST = 118, 1117
"""First and last ``t`` of the pairs."""


def series(t_end: float = 1124.0, dt: float = DT, tau: float = TAU, x0: float = X0
           ) -> FloatArray:
    """``x(k dt)`` for ``k = 0 ... t_end / dt`` (RK4, delayed value held over a step).

    Returns
    -------
    ndarray, shape (round(t_end / dt) + 1,)
    """
    n = round(t_end / dt) + 1
    lag = round(tau / dt)
    x = np.zeros(n)
    x[0] = x0

    def rhs(xv: float, xd: float) -> float:
        return 0.2 * xd / (1.0 + xd ** 10) - 0.1 * xv

    for k in range(n - 1):
        xd = float(x[k - lag]) if k >= lag else 0.0
        xk = float(x[k])
        k1 = rhs(xk, xd)
        k2 = rhs(xk + 0.5 * dt * k1, xd)
        k3 = rhs(xk + 0.5 * dt * k2, xd)
        k4 = rhs(xk + dt * k3, xd)
        x[k + 1] = xk + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def pairs() -> tuple[FloatArray, FloatArray]:
    """The 1000 input/target pairs: ``X (1000, 4)``, ``y (1000,)``."""
    x = series()
    per_unit = round(1.0 / DT)
    t = np.arange(T_FIRST, T_LAST + 1)
    at = lambda s: x[(t + s) * per_unit]  # noqa: E731 - x at integer times t + s
    X = np.column_stack([at(-18), at(-12), at(-6), at(0)])
    return X, at(6)


def train_check() -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(X_train, y_train, X_check, y_check)``: 500 and 500 pairs."""
    X, y = pairs()
    return X[:500], y[:500], X[500:], y[500:]


if __name__ == "__main__":
    Xt, yt, Xc, yc = train_check()
    print(Xt.shape, Xc.shape, float(yt.min()), float(yt.max()), Xt[0].tolist(), float(yt[0]))
