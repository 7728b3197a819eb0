"""TS-LA plant: the nonlinear cart-pole, its actuator and its linear model.

Everything in this package except :mod:`tsla_plant.plant_node` is plain numerics and
imports no ROS.
"""

from __future__ import annotations

from tsla_plant.actuator import Actuator, ActuatorKind, ActuatorParams
from tsla_plant.dynamics import derivatives, energy, step_rk4
from tsla_plant.errors import ParameterError, PlantError
from tsla_plant.integrate import Trajectory, integrate
from tsla_plant.linear import LinearModel, linear_model, linearise_numeric, transfer_functions
from tsla_plant.params import PendulumParams
from tsla_plant.simulator import PlantSim, TickResult

__all__ = [
    "Actuator",
    "ActuatorKind",
    "ActuatorParams",
    "LinearModel",
    "ParameterError",
    "PendulumParams",
    "PlantError",
    "PlantSim",
    "TickResult",
    "Trajectory",
    "derivatives",
    "energy",
    "integrate",
    "linear_model",
    "linearise_numeric",
    "step_rk4",
    "transfer_functions",
]
