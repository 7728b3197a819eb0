"""The small types every package shares, defined once at the bottom of the workspace.

No ROS import: the numerics of :mod:`tsla_plant`, :mod:`tsla_controllers` and
:mod:`tsla_tools` take these without pulling in ``rclpy``.
"""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

__all__ = ["BoolArray", "FloatArray", "IntArray"]

FloatArray: TypeAlias = NDArray[np.float64]
"""A float64 array of any shape: a state, a gain, a batch of plants, a signal's samples
(each signature's docstring gives the shape and the units)."""
IntArray: TypeAlias = NDArray[np.int64]
"""An int64 array: indices (rules, memberships, cases)."""
BoolArray: TypeAlias = NDArray[np.bool_]
"""A boolean mask."""
