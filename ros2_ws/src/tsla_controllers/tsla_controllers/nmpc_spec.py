"""Parameters of the ``nmpc`` controller, declared once, and the law built from them (no ROS
import; CasADi is imported when a law is built, not with the spec).

The plant-side names (``model.*``, ``actuator.*``, ``rate_hz``, ``track_limit``) are the plant
node's own (:data:`tsla_plant.node_spec.PLANT_SPEC`), so one parameter file configures the
plant and the NMPC's prediction model alike. The NMPC's own parameters are its horizon, shooting
interval, RK4 steps, weights, track margin and IPOPT settings, each with its range.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from tsla_controllers.mpc_defaults import NMPC_Q, NMPC_R
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.paramspec import Param, ParamSpec, ParamType, Range
from tsla_plant.actuator import ActuatorParams
from tsla_plant.node_spec import PLANT_SPEC
from tsla_plant.params import PendulumParams

if TYPE_CHECKING:
    from tsla_controllers.nmpc import NmpcController
    from tsla_controllers.nmpc_config import NmpcConfig

DOUBLE, INT, BOOL = ParamType.DOUBLE, ParamType.INT, ParamType.BOOL
POSITIVE = Range(0.0, None, low_open=True)
NON_NEGATIVE = Range(0.0, None)

_PLANT_NAMES = tuple(p.name for p in PLANT_SPEC
                     if p.name.startswith(("model.", "actuator."))
                     or p.name in ("rate_hz", "track_limit"))


def _plant_param(p: Param) -> Param:
    prefix = ("prediction model: " if p.name.startswith("model.") else
              "the plant's (same name, so one file sets both): ")
    return dataclasses.replace(p, description=prefix + p.description, startup_only=False)


NMPC_PARAMS: tuple[Param, ...] = (
    *(_plant_param(PLANT_SPEC[n]) for n in _PLANT_NAMES),
    Param("horizon", INT, 40, "shooting intervals N of the prediction", "intervals",
          range=Range(2, 400)),
    Param("interval", DOUBLE, 0.05, "length of one shooting interval (the horizon spans "
          "horizon x interval)", "s", range=Range(0.0, 0.5, low_open=True)),
    Param("substeps", INT, 2, "RK4 steps per shooting interval", range=Range(1, 20)),
    Param("Q", ParamType.DOUBLE_ARRAY, NMPC_Q, "stage weights on x^2, xdot^2, "
          "2 (1 - cos phi), phidot^2 (each >= 0)", lengths=(4,)),
    Param("R", DOUBLE, NMPC_R, "stage weight on the input squared (V^2 for dc_motor, N^2 "
          "for ideal)", range=POSITIVE),
    Param("track_margin", DOUBLE, 0.05, "the OCP keeps |x| <= track_limit - track_margin",
          "m", range=NON_NEGATIVE),
    Param("force_limit", DOUBLE, float("inf"), "ideal actuator only: |u| <= this (.inf: the "
          "graph's force bound)", "N", range=POSITIVE, allow_inf=True),
    Param("max_iter", INT, 300, "IPOPT iterations per solve (not converged: LQR fallback)",
          range=Range(1, 10000)),
    Param("tol", DOUBLE, 1e-6, "IPOPT convergence tolerance", range=Range(1e-12, 1.0)),
    Param("time_budget", DOUBLE, 0.0, "wall time per solve; a solve over it is a miss, "
          "answered by the LQR fallback (0: none, as lockstep needs)", "s",
          range=NON_NEGATIVE),
    Param("warm_start", BOOL, True, "start IPOPT from the previous solution shifted by a tick"),
    Param("recovery_margin", DOUBLE, float("inf"), "a tick with no solution at track_margin "
          "(the cart beyond its bound, or IPOPT not converged) is solved again with |x| <= "
          "track_limit - recovery_margin before the LQR fallback answers (.inf: never; below "
          "track_margin)", "m", range=NON_NEGATIVE, allow_inf=True),
)
"""The ``nmpc`` law's parameters (the record's ``params``)."""

NMPC_SPEC = ParamSpec("nmpc", NMPC_PARAMS, package="tsla_controllers", executable="nmpc",
                      summary="nonlinear MPC (CasADi + IPOPT): the full plant model with the "
                              "actuator's back-EMF and voltage limit, the track limit")


def nmpc_config(values: ParamValues) -> NmpcConfig:
    """The :class:`~tsla_controllers.nmpc.NmpcConfig` of validated values of :data:`NMPC_SPEC`.

    Raises
    ------
    GainError
        A combination the OCP cannot be built from (``track_margin >= track_limit``).
    """
    from tsla_controllers.nmpc_config import NmpcConfig

    model = PendulumParams.from_mapping({k[len("model."):]: v for k, v in values.items()
                                         if k.startswith("model.")})
    actuator = ActuatorParams.from_mapping({k[len("actuator."):]: v for k, v in values.items()
                                            if k.startswith("actuator.")})
    return NmpcConfig(params=model, actuator=actuator, rate_hz=values["rate_hz"],
                      horizon=values["horizon"], interval=values["interval"],
                      substeps=values["substeps"], Q=tuple(values["Q"]), R=values["R"],
                      track_limit=values["track_limit"], track_margin=values["track_margin"],
                      force_limit=values["force_limit"], max_iter=values["max_iter"],
                      tol=values["tol"], time_budget=values["time_budget"],
                      warm_start=values["warm_start"],
                      recovery_margin=values["recovery_margin"])


def build_nmpc(values: ParamValues) -> NmpcController:
    """The NMPC law of validated parameter values (what the node runs)."""
    from tsla_controllers.nmpc import NmpcController

    return NmpcController(nmpc_config(values))
