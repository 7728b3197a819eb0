"""The small types the tools share, defined once.

No ROS import. The numeric array type is lower, :data:`tsla_msgs_py.types.FloatArray`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeAlias

__all__ = ["PlantValue", "Progress"]

Progress: TypeAlias = Callable[[str], None]
"""Where a long job reports a line of progress (``print``, a stderr writer, a log)."""

PlantValue: TypeAlias = float | int | bool | str | list[float]
"""A plant-node parameter value under its flat ROS name (``model.pole_mass``), as a
scenario sets it (:meth:`tsla_plant.config.PlantConfig.from_flat` reads them)."""
