"""Parameters of the ``mpc`` controller node, declared once, and the law built from them
(no ROS import).

The plant-side names (``model.*``, ``actuator.*``, ``rate_hz``, ``track_limit``) are the
plant node's own (:data:`tsla_plant.node_spec.PLANT_SPEC`), so one parameter file
(``/**: ros__parameters:``, ``tsla up --params F``) configures the plant and the MPC's
design model and constraints alike. The MPC's own parameters are its horizon, weights,
track margin and solver settings.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from tsla_controllers import registry
from tsla_controllers.lqr import PAPER_Q, PAPER_R
from tsla_controllers.mpc_defaults import MPC_HORIZON
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.paramspec import Param, ParamSpec, ParamType, Range
from tsla_plant.actuator import ActuatorParams
from tsla_plant.node_spec import PLANT_SPEC
from tsla_plant.params import PendulumParams

if TYPE_CHECKING:  # the law (OSQP, scipy) is imported when a law is built, not with the spec
    from tsla_controllers.mpc import MpcConfig, MpcController

DOUBLE, INT, BOOL = ParamType.DOUBLE, ParamType.INT, ParamType.BOOL
POSITIVE = Range(0.0, None, low_open=True)
MAX_HORIZON = 400
"""Largest horizon accepted [ticks] (the condensed QP is dense: N^2 entries)."""

_PLANT_NAMES = tuple(p.name for p in PLANT_SPEC
                     if p.name.startswith(("model.", "actuator."))
                     or p.name in ("rate_hz", "track_limit"))


def _plant_param(p: Param) -> Param:
    prefix = ("design model: " if p.name.startswith("model.") else
              "the plant's (same name, so one file sets both): ")
    return dataclasses.replace(p, description=prefix + p.description, startup_only=False)


MPC_SPEC = ParamSpec("mpc", (
    *(_plant_param(PLANT_SPEC[n]) for n in _PLANT_NAMES),
    Param("horizon", INT, MPC_HORIZON, "prediction horizon N (the model is discretised at "
          "1 / rate_hz)", "ticks", range=Range(1, MAX_HORIZON)),
    Param("Q", ParamType.DOUBLE_ARRAY, PAPER_Q, "state weight: 4 diagonal or 16 row-major "
          "entries (symmetric positive semidefinite)", lengths=(4, 16)),
    Param("R", DOUBLE, PAPER_R, "input weight", range=POSITIVE),
    Param("track_margin", DOUBLE, 0.05, "the QP keeps |x| <= track_limit - track_margin", "m",
          range=Range(0.0, None)),
    Param("force_limit", DOUBLE, float("inf"), "ideal actuator only: |u| <= this in the QP "
          "(.inf: none)", "N", range=POSITIVE, allow_inf=True),
    Param("eps_abs", DOUBLE, 1e-3, "OSQP absolute tolerance (scaled constraints, bounds ±1)",
          range=POSITIVE),
    Param("eps_rel", DOUBLE, 1e-3, "OSQP relative tolerance", range=POSITIVE),
    Param("max_iter", INT, 4000, "OSQP iterations per solve (then its iterate is used)",
          range=Range(1, None)),
    Param("time_limit", DOUBLE, 0.0, "OSQP time limit per solve (0: none)", "s",
          range=Range(0.0, None)),
    Param("warm_start", BOOL, True, "start OSQP from the previous solution shifted by a tick"),
    Param("realtime_budget", DOUBLE, 1.0, "realtime mode (use_sim_time false): refuse a "
          "configuration whose median solve on saturating recoveries exceeds this fraction "
          "of the tick 1 / rate_hz", range=POSITIVE),
), package=registry.PACKAGE, executable="mpc",
    summary="constrained linear MPC (OSQP): amplifier voltage and track limits; the teacher "
            "of the ANFIS")


def mpc_config(values: ParamValues) -> MpcConfig:
    """The :class:`MpcConfig` of validated parameter values of :data:`MPC_SPEC`.

    Raises
    ------
    ValueError
        A combination the QP cannot be built from (e.g. ``track_margin >= track_limit``).
    """
    from tsla_controllers.mpc import MpcConfig

    model = PendulumParams.from_mapping({k[len("model."):]: v for k, v in values.items()
                                         if k.startswith("model.")})
    actuator = ActuatorParams.from_mapping({k[len("actuator."):]: v for k, v in values.items()
                                            if k.startswith("actuator.")})
    return MpcConfig(params=model, actuator=actuator, rate_hz=values["rate_hz"],
                     horizon=values["horizon"], Q=tuple(values["Q"]), R=values["R"],
                     track_limit=values["track_limit"], track_margin=values["track_margin"],
                     force_limit=values["force_limit"], eps_abs=values["eps_abs"],
                     eps_rel=values["eps_rel"], max_iter=values["max_iter"],
                     time_limit=values["time_limit"], warm_start=values["warm_start"])


def build_mpc(values: ParamValues) -> MpcController:
    """The MPC law of validated parameter values (what the node runs)."""
    from tsla_controllers.mpc import MpcController

    return MpcController(mpc_config(values))
