"""The NMPC's configuration: plant, horizon, weights, track bounds and solver settings (no
CasADi, no ROS import; :mod:`tsla_controllers.nmpc` is the law, :mod:`.nmpc_spec` its
parameters).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from tsla_controllers.errors import GainError
from tsla_controllers.mpc_defaults import NMPC_Q, NMPC_R
from tsla_controllers.nmpc_ocp import OcpShape
from tsla_controllers.plant_config_io import config_to_dict, config_values
from tsla_msgs_py.formats import JsonObject
from tsla_msgs_py.inputs import LIMITS
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.params import PendulumParams


@dataclass(frozen=True)
class NmpcConfig:
    """Plant, horizon, weights and solver settings of the NMPC.

    Attributes
    ----------
    params : PendulumParams
        Prediction model (the plant's).
    actuator : ActuatorParams
        The plant's actuator (kind, ``v_max``, back-EMF constants and compensation).
    rate_hz : float
        Control rate [Hz] (the warm start is shifted by ``1 / rate_hz``).
    horizon : int
        Shooting intervals N.
    interval : float
        Length of one shooting interval [s] (the horizon spans ``N * interval``).
    substeps : int
        RK4 steps per interval.
    Q : tuple of 4 floats
        Stage weights on ``x^2 [m^2], xdot^2, 2 (1 - cos phi), phidot^2``.
    R : float
        Stage weight on ``u^2`` (V^2 for ``dc_motor``, N^2 for ``ideal``).
    track_limit, track_margin : float
        The OCP keeps ``|x| <= track_limit - track_margin`` [m] (``inf``: no bound).
    force_limit : float
        ``ideal`` only: ``|u| <= force_limit`` [N] (also at most ``LIMITS.force``).
    max_iter : int
        IPOPT iterations per solve.
    tol : float
        IPOPT's convergence tolerance.
    time_budget : float
        Wall time allowed per solve [s] (0: none, lockstep answers every sample however long
        it solves); a solve that exceeds it falls back.
    recovery_margin : float
        A tick without a solution at ``track_margin`` is solved again with ``|x| <=
        track_limit - recovery_margin`` [m] (module docstring; ``inf``: none, the fallback
        answers). Below ``track_margin``.
    warm_start : bool
        Start IPOPT from the previous solution shifted by one tick (primal and duals).
    """

    params: PendulumParams = field(default_factory=PendulumParams)
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    rate_hz: float = 200.0
    horizon: int = 40
    interval: float = 0.05
    substeps: int = 2
    Q: tuple[float, ...] = NMPC_Q
    R: float = NMPC_R
    track_limit: float = math.inf
    track_margin: float = 0.05
    force_limit: float = math.inf
    max_iter: int = 300
    tol: float = 1e-6
    time_budget: float = 0.0
    warm_start: bool = True
    recovery_margin: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "Q", tuple(float(v) for v in self.Q))
        if len(self.Q) != 4 or not all(math.isfinite(q) and q >= 0 for q in self.Q):
            raise GainError("Q", list(self.Q), "4 finite numbers >= 0")
        checks: tuple[tuple[str, bool, str], ...] = (
            ("rate_hz", math.isfinite(self.rate_hz) and 0 < self.rate_hz <= 1000,
             "in (0, 1000] Hz"),
            ("horizon", isinstance(self.horizon, int) and 2 <= self.horizon <= 400,
             "an integer in [2, 400]"),
            ("interval", math.isfinite(self.interval) and 0 < self.interval <= 0.5,
             "in (0, 0.5] s"),
            ("substeps", isinstance(self.substeps, int) and 1 <= self.substeps <= 20,
             "an integer in [1, 20]"),
            ("R", math.isfinite(self.R) and self.R > 0, "a finite number > 0"),
            ("track_limit", self.track_limit > 0, "> 0 [m] (inf: none)"),
            ("track_margin", math.isfinite(self.track_margin) and self.track_margin >= 0,
             "a finite number >= 0 [m]"),
            ("force_limit", self.force_limit > 0, "> 0 [N] (inf: none)"),
            ("max_iter", isinstance(self.max_iter, int) and self.max_iter >= 1,
             "an integer >= 1"),
            ("tol", math.isfinite(self.tol) and self.tol > 0, "a finite number > 0"),
            ("time_budget", math.isfinite(self.time_budget) and self.time_budget >= 0,
             "a number >= 0 [s] (0: none)"),
        )
        for name, ok, requirement in checks:
            if not ok:
                raise GainError(name, getattr(self, name), requirement)
        if self.x_max <= 0:
            raise GainError("track_margin", self.track_margin,
                            f"below track_limit={self.track_limit:g} m")
        if not (self.recovery_margin == math.inf or 0 <= self.recovery_margin
                < self.track_margin):
            raise GainError("recovery_margin", self.recovery_margin,
                            f">= 0 and below track_margin={self.track_margin:g} m (inf: none)")

    @property
    def dc_motor(self) -> bool:
        return self.actuator.kind is ActuatorKind.DC_MOTOR

    @property
    def u_max(self) -> float:
        """Bound on the OCP's input: ``v_max`` [V] or the force bound [N]."""
        if self.dc_motor:
            return float(self.actuator.v_max)
        return float(min(self.force_limit, LIMITS.force))

    @property
    def x_max(self) -> float:
        """The OCP's track bound [m] (``inf``: none)."""
        return self.track_limit - self.track_margin

    @property
    def x_recovery(self) -> float | None:
        """The OCP's wider track bound of a tick without a solution [m] (None: none)."""
        if self.recovery_margin == math.inf or not math.isfinite(self.track_limit):
            return None
        return self.track_limit - self.recovery_margin

    def shape(self) -> OcpShape:
        return OcpShape(self.horizon, self.interval, self.u_max, self.x_max)

    def to_dict(self) -> JsonObject:
        return config_to_dict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> NmpcConfig:
        values = config_values(cls, data, "nmpc config")
        return cls(**values)
