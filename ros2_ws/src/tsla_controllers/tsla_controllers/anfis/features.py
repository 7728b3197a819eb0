r"""Input maps of an ANFIS control law: which features of the deviation state it reads.

A model file records its input map through its input names. A model with the 4 state
inputs (any names; the paper's ``x, xdot, phi, phidot``) reads the deviation state itself,
as every model file did before input maps existed. A model whose input names are one of
:data:`MAPS`' other entries reads those features, computed from the deviation state
``[x, xdot, phi, phidot]`` [m, m/s, rad, rad/s] identically in training and at run time:

``trig``: ``[x, xdot, sin(phi), cos(phi), phidot]`` -- continuous through the bottom
(:math:`\phi = \pm\pi`), where the wrapped ``phi`` jumps, so a law that swings the pole
through the bottom to the next upright is one smooth map.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from tsla_msgs_py.types import FloatArray

STATE = ("x", "xdot", "phi", "phidot")
"""The deviation state itself (the paper's inputs)."""
TRIG = ("x", "xdot", "sin_phi", "cos_phi", "phidot")
"""The deviation state with ``phi`` as its sine and cosine."""
MAPS: dict[str, tuple[str, ...]] = {"state": STATE, "trig": TRIG}
"""Input map name -> the input names a model of that map has."""

Features = Callable[[Sequence[float] | FloatArray], list[float]]
"""One deviation state (4,) -> that model's inputs."""


def _trig(s: Sequence[float] | FloatArray) -> list[float]:
    phi = float(s[2])
    return [float(s[0]), float(s[1]), math.sin(phi), math.cos(phi), float(s[3])]


def map_of(names: Sequence[str]) -> str | None:
    """The input map a model with input names ``names`` reads (None: the 4 state inputs
    themselves, whatever their names).

    Raises
    ------
    ValueError
        Not 4 inputs and not the names of an input map of :data:`MAPS`.
    """
    names = tuple(names)
    if len(names) == 4:
        return None
    for key, want in MAPS.items():
        if names == want:
            return key
    known = "; ".join(f"{k}: {', '.join(v)}" for k, v in MAPS.items())
    raise ValueError(f"the ANFIS model has {len(names)} inputs ({', '.join(names)}); the "
                     "controller needs 4 (x, xdot, phi, phidot) or the inputs of an input "
                     f"map ({known})")


def features_fn(key: str | None) -> Features | None:
    """The per-sample map of input map ``key`` (None: the state itself)."""
    if key is None or key == "state":
        return None
    if key == "trig":
        return _trig
    raise ValueError(f"input map {key!r} is unknown: use one of {sorted(MAPS)}")


def features(key: str, X: FloatArray) -> FloatArray:
    """Inputs of input map ``key`` for deviation states ``X (N, 4)`` -> ``(N, k)``."""
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != 4:
        raise ValueError(f"deviation states must have shape (N, 4), got {X.shape}")
    if key == "state":
        return X.copy()
    if key == "trig":
        return np.column_stack([X[:, 0], X[:, 1], np.sin(X[:, 2]), np.cos(X[:, 2]), X[:, 3]])
    raise ValueError(f"input map {key!r} is unknown: use one of {sorted(MAPS)}")
