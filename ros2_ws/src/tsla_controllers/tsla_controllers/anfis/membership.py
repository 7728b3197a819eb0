"""Membership functions with MATLAB Fuzzy Logic Toolbox semantics and parameter derivatives.

All functions are vectorised: ``x`` has shape ``(N,)`` and ``params`` shape ``(M, P)`` (one row
per membership function of one input); values have shape ``(N, M)`` and parameter derivatives
shape ``(N, M, P)``. ``x`` may also have shape ``(N, M)``, one column per membership function
(the training kernel evaluates the MFs of several inputs in one call that way).

``gbellmf``, params ``[a, b, c]``
    :math:`\\mu(x) = 1 / (1 + |(x - c)/a|^{2b})`
``gaussmf``, params ``[sigma, c]``
    :math:`\\mu(x) = \\exp(-(x - c)^2 / (2 \\sigma^2))`
``trimf``, params ``[a, b, c]`` with ``a <= b <= c``
    :math:`\\mu(x) = \\max(\\min((x-a)/(b-a), (c-x)/(c-b)), 0)`, 1 at ``x == b`` (MATLAB's
    handling of ``a == b`` and ``b == c`` shoulders).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from tsla_controllers.anfis.errors import AnfisError
from tsla_msgs_py.types import FloatArray

MF_TYPES = ("gbellmf", "gaussmf", "trimf")
"""Supported membership-function types (MATLAB names)."""

N_PARAMS = {"gbellmf": 3, "gaussmf": 2, "trimf": 3}
"""Number of parameters of each membership-function type."""


def _cols(x: ArrayLike, params: ArrayLike) -> tuple[FloatArray, FloatArray]:
    xa = np.asarray(x, dtype=float)
    p = np.asarray(params, dtype=float)
    if p.ndim == 1:
        p = p.reshape(1, -1)
    if xa.ndim == 2 and xa.shape[1] == p.shape[0]:
        return xa, p
    return xa.reshape(-1, 1), p


def gbellmf(x: ArrayLike, params: ArrayLike) -> FloatArray:
    """Generalised bell: ``1 / (1 + |(x - c)/a|^(2b))``; ``(N,), (M, 3) -> (N, M)``."""
    x, p = _cols(x, params)
    t2 = ((x - p[:, 2]) / p[:, 0]) ** 2
    out: FloatArray = 1.0 / (1.0 + t2 ** p[:, 1])
    return out


def gbellmf_deriv(x: ArrayLike, params: ArrayLike) -> FloatArray:
    """Derivatives of :func:`gbellmf` w.r.t. ``[a, b, c]``; ``-> (N, M, 3)``.

    With ``t = (x - c)/a``, ``u = |t|^(2b)`` and ``mu = 1/(1+u)``:
    ``dmu/da = 2 b u mu^2 / a``, ``dmu/db = -2 mu^2 u ln|t|``,
    ``dmu/dc = 2 b mu^2 u / (a t)`` (0 where ``t == 0``).
    """
    x, p = _cols(x, params)
    a, b, c = p[:, 0], p[:, 1], p[:, 2]
    t = (x - c) / a
    t2 = t * t
    u = t2 ** b
    mu = 1.0 / (1.0 + u)
    mu2u = mu * mu * u
    nz = t != 0.0
    safe_t = np.where(nz, t, 1.0)
    d = np.empty((*mu.shape, 3))
    d[..., 0] = 2.0 * b * mu2u / a
    d[..., 1] = np.where(nz, -mu2u * np.log(np.where(nz, t2, 1.0)), 0.0)
    d[..., 2] = np.where(nz, 2.0 * b * mu2u / (a * safe_t), 0.0)
    return d


def gaussmf(x: ArrayLike, params: ArrayLike) -> FloatArray:
    """Gaussian: ``exp(-(x - c)^2 / (2 sigma^2))``; ``(N,), (M, 2) -> (N, M)``."""
    x, p = _cols(x, params)
    out: FloatArray = np.exp(-((x - p[:, 1]) ** 2) / (2.0 * p[:, 0] ** 2))
    return out


def gaussmf_deriv(x: ArrayLike, params: ArrayLike) -> FloatArray:
    """Derivatives of :func:`gaussmf` w.r.t. ``[sigma, c]``; ``-> (N, M, 2)``.

    ``dmu/dsigma = mu (x - c)^2 / sigma^3``, ``dmu/dc = mu (x - c) / sigma^2``.
    """
    x, p = _cols(x, params)
    s, c = p[:, 0], p[:, 1]
    dx = x - c
    mu = np.exp(-(dx ** 2) / (2.0 * s ** 2))
    d = np.empty((*mu.shape, 2))
    d[..., 0] = mu * dx ** 2 / s ** 3
    d[..., 1] = mu * dx / s ** 2
    return d


def trimf(x: ArrayLike, params: ArrayLike) -> FloatArray:
    """Triangle ``[a, b, c]`` (MATLAB ``trimf``); ``(N,), (M, 3) -> (N, M)``."""
    return _trimf_both(x, params)[0]


def trimf_deriv(x: ArrayLike, params: ArrayLike) -> FloatArray:
    """Derivatives of :func:`trimf` w.r.t. ``[a, b, c]``; ``-> (N, M, 3)``.

    Left slope ``a < x < b``: ``dmu/da = (x - b)/(b - a)^2``, ``dmu/db = -(x - a)/(b - a)^2``.
    Right slope ``b < x < c``: ``dmu/db = (c - x)/(c - b)^2``, ``dmu/dc = (x - b)/(c - b)^2``.
    Zero elsewhere (including the kinks, where the derivative does not exist).
    """
    return _trimf_both(x, params)[1]


def _trimf_both(x: ArrayLike, params: ArrayLike) -> tuple[FloatArray, FloatArray]:
    x, p = _cols(x, params)
    a, b, c = p[:, 0], p[:, 1], p[:, 2]
    left = (a < x) & (x < b)
    right = (b < x) & (x < c)
    bl = np.where(b != a, b - a, 1.0)
    br = np.where(c != b, c - b, 1.0)
    mu = np.zeros(left.shape)
    mu = np.where(left, (x - a) / bl, mu)
    mu = np.where(right, (c - x) / br, mu)
    mu = np.where(x == b, 1.0, mu)
    d = np.zeros((*mu.shape, 3))
    d[..., 0] = np.where(left, (x - b) / bl ** 2, 0.0)
    d[..., 1] = np.where(left, -(x - a) / bl ** 2, np.where(right, (c - x) / br ** 2, 0.0))
    d[..., 2] = np.where(right, (x - b) / br ** 2, 0.0)
    return mu, d


MfFunc = Callable[[ArrayLike, ArrayLike], FloatArray]

_EVAL: dict[str, MfFunc] = {"gbellmf": gbellmf, "gaussmf": gaussmf, "trimf": trimf}
_DERIV: dict[str, MfFunc] = {"gbellmf": gbellmf_deriv, "gaussmf": gaussmf_deriv,
                             "trimf": trimf_deriv}


def check_type(mf: str) -> str:
    """Return ``mf`` if it is a supported type, else raise :class:`AnfisError`."""
    if mf not in _EVAL:
        raise AnfisError(f"membership function type {mf!r} is not supported: use one of "
                         f"{list(MF_TYPES)}")
    return mf


def evaluate_mf(mf: str, x: ArrayLike, params: ArrayLike) -> FloatArray:
    """Membership values of type ``mf``: ``(N,), (M, P) -> (N, M)``."""
    return _EVAL[check_type(mf)](x, params)


def mf_deriv(mf: str, x: ArrayLike, params: ArrayLike) -> FloatArray:
    """Parameter derivatives of type ``mf``: ``(N,), (M, P) -> (N, M, P)``."""
    return _DERIV[check_type(mf)](x, params)


def check_params(mf: str, params: ArrayLike, where: str = "params") -> None:
    """Validate one MF's parameter row; raise :class:`AnfisError` naming ``where``."""
    p = np.asarray(params, dtype=float).ravel()
    n = N_PARAMS[check_type(mf)]
    if p.size != n:
        raise AnfisError(f"{where}: {mf} needs {n} parameters, got {p.size}")
    if not np.all(np.isfinite(p)):
        raise AnfisError(f"{where}: {mf} parameters {p.tolist()} must be finite")
    if mf == "gbellmf" and p[0] == 0.0:
        raise AnfisError(f"{where}: gbellmf width a must be non-zero, got {p.tolist()}")
    if mf == "gaussmf" and p[0] == 0.0:
        raise AnfisError(f"{where}: gaussmf sigma must be non-zero, got {p.tolist()}")
    if mf == "trimf" and not (p[0] <= p[1] <= p[2]):
        raise AnfisError(f"{where}: trimf needs a <= b <= c, got {p.tolist()}")


def init_params(mf: str, lo: float, hi: float, n: int) -> FloatArray:
    """Initial parameters of ``n`` MFs on ``[lo, hi]`` exactly as MATLAB ``genfis1``/``genparam``.

    With centres ``c = linspace(lo, hi, n)`` and ``h = (hi - lo) / (2 (n - 1))``:

    - ``gbellmf``: ``[h, 2, c]``
    - ``gaussmf``: ``[h / sqrt(2 ln 2), c]``
    - ``trimf``: ``[c - 2h, c, c + 2h]``

    Returns
    -------
    ndarray, shape (n, P)
    """
    check_type(mf)
    if n < 2:
        raise AnfisError(f"n_mfs={n} is too small: genfis1's grid partition needs >= 2 MFs "
                         "per input")
    c = np.linspace(lo, hi, n)
    h = (hi - lo) / 2.0 / (n - 1)
    ones = np.ones(n)
    if mf == "gbellmf":
        return np.column_stack([h * ones, 2.0 * ones, c])
    if mf == "gaussmf":
        return np.column_stack([h / np.sqrt(2.0 * np.log(2.0)) * ones, c])
    return np.column_stack([c - 2.0 * h, c, c + 2.0 * h])
