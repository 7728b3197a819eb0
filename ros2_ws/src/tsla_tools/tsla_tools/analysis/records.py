"""The records of a measured run: :class:`ResponseMetrics`, :class:`RunMetrics` and the
options they are computed with (:class:`MetricOptions`). Plain data, no ROS (and no numpy) import.

:func:`tsla_tools.analysis.metrics.compute_metrics` returns a :class:`ResponseMetrics`;
:func:`tsla_tools.analysis.bag_metrics.run_metrics` a :class:`RunMetrics` (the response plus
what the bag says about the recording). Both serialise to one flat JSON object keyed as in
:data:`DEFINITIONS` and :data:`BAG_DEFINITIONS` (``tsla metrics --json``, the ``runs`` of
``metrics.json``); they carry no ``schema`` key of their own: the document that holds them
does (:data:`RUN_METRICS_SCHEMA`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from enum import StrEnum

from tsla_msgs_py.formats import JsonObject
from tsla_tools.analysis.strict_json import Fields

RUN_METRICS_SCHEMA = "tsla-run-metrics/1"
"""Version of the flat metrics object (the keys below)."""


class Verdict(StrEnum):
    """Outcome of a run."""

    STABLE = "stable"      # finite and |phi| within the divergence limit throughout
    DIVERGED = "diverged"  # |phi| beyond the limit (90 deg by default) or non-finite
    TRIPPED = "tripped"    # the plant's watchdog/safety stop fired (flag passed in)


DEFINITIONS: dict[str, str] = {
    "verdict": ("'tripped' if the plant's safety stop fired; else 'diverged' if |phi| "
                "exceeded the divergence limit (default 90 deg) or a value was non-finite; "
                "else 'stable'. After a non-finite sample the window is cut there."),
    "t0_s": "disturbance onset t0 [s]; every metric uses t0 <= t <= t0 + W",
    "window_s": "window length W [s] actually used (last sample time - t0)",
    "samples": "number of samples in the window",
    "peak_phi_deg": "peak pendulum deviation max |phi(t)| over the window [deg], phi = theta - pi",
    "peak_phi_time_s": "time of that peak after t0 [s]",
    "mean_abs_phi_deg": "mean |phi| over the window (time-weighted, trapezoid) [deg]",
    "rms_phi_deg": "RMS of phi over the window, sqrt(1/W ∫ phi² dt) [deg]",
    "phi_band_deg": ("settling band b_phi = max(2 % of peak |phi|, absolute floor) [deg] "
                     "(MATLAB lsiminfo SettlingTimeThreshold = 0.02, final value 0)"),
    "settling_time_s": ("settling time of phi: time after t0 after which |phi| stays within "
                        "b_phi, crossing interpolated linearly (lsiminfo SettlingTime); "
                        "0 if it never leaves the band; inf if still outside at the end"),
    "rise_time_s": ("rise time of |phi| for the disturbance response: time from the first "
                    "crossing of 10 % to the first crossing of 90 % of the peak |phi| "
                    "between t0 and the peak (stepinfo's 10-90 % RiseTime applied to |phi|)"),
    "ss_error_phi_deg": ("steady-state error of phi: |mean phi| over the last 10 % of the "
                         "window [deg]; inf if phi grows (see drift) or the run diverged"),
    "ss_error_x_m": ("steady-state error of x: |mean x| over the last 10 % of the window "
                     "[m]; inf if x drifts: mean |x| over the last 10 % > 1.5 × mean |x| over "
                     "the 10 % ending at mid-window AND larger by > 0.05 m"),
    "x_drift": "1.0 if the cart position drift test above fired, else 0.0",
    "x_band_m": ("settling band of x: max(2 % of peak |x - x_ss|, floor) [m], x_ss = mean x "
                 "over the last 10 % of the window"),
    "settling_time_x_s": ("settling time of x: time after t0 after which |x - x_ss| stays "
                          "within x_band_m; inf if x drifts or never settles"),
    "peak_x_m": "peak cart excursion max |x| over the window [m]",
    "peak_xdot_mps": "peak cart speed max |xdot| over the window [m/s]",
    "peak_phidot_degps": "peak pendulum rate max |phidot| over the window [deg/s]",
    "peak_u_N": "peak command max |u| over the window [N]",
    "effort_u2": "control effort ∫ u² dt over the window (trapezoid) [N² s]",
    "cost_J": ("quadratic cost ∫ (xᵀ Q x + uᵀ R u) dt over the window (trapezoid), "
               "x = [x, xdot, phi (rad), phidot (rad/s)], Q = diag(1200, 0, 100, 0), R = 1 "
               "unless stated"),
}
"""Human-readable definition of every field of :class:`ResponseMetrics`."""

BAG_DEFINITIONS: dict[str, str] = {
    "truncated": ("the bag ended before its footer (interrupted recording); metrics use "
                  "what was read"),
    "tripped_at_s": ("stamp [s] of the first plant diagnostics message with tripped=True "
                     "(null if none)"),
    "u_source": ("u used for peak_u_N, effort_u2 and cost_J: 'applied' = joint_states "
                 "effort[cart] of the next sample (the force applied in response to this "
                 "sample), 'command' = cmd_force paired by stamp"),
    "duplicates": "joint_states samples dropped because their stamp repeated an earlier one",
    "state_source": ("topic the state [x, xdot, theta, thetadot] of every metric came from: "
                     "'true_state' (the exact simulated state, published beside joint_states "
                     "when a hardware profile makes joint_states a measurement) when the bag "
                     "has it, else 'joint_states'"),
}
"""Definitions of the fields :class:`RunMetrics` adds to :data:`DEFINITIONS`."""

UPRIGHT_DEFINITIONS: dict[str, str] = {
    "time_to_upright_s": (
        "time to upright (runs of a test with an upright band, e.g. the response test's "
        "upright_band_deg, default 15 deg): the stamp [s, from the run's first sample] of "
        "the first sample from which on every sample to the end of the run has |phi| < the "
        "band, phi = theta - pi wrapped to (-180, 180] deg (sample resolution, no "
        "interpolation); 0 if every sample is inside; inf if the last sample is outside, a "
        "value is non-finite or the plant's safety stop fired. It swung up and held for "
        "the rest of the run (run length - this) exactly when it is finite. Only runs of "
        "such a test carry the key"),
}
"""The optional field of :class:`RunMetrics` measured only for runs of a test that sets
an upright band (not in :data:`ALL_DEFINITIONS`: not every run has it)."""

ALL_DEFINITIONS: dict[str, str] = {**DEFINITIONS, **BAG_DEFINITIONS}
"""Every key of a :class:`RunMetrics` object -> its definition."""

U_SOURCES = ("applied", "command")
"""The command series a bag's metrics can use (see :mod:`.bag_metrics`)."""
STATE_SOURCES = ("joint_states", "true_state")
"""The topics a bag's state can come from (see :mod:`.bag_metrics`)."""


@dataclass(frozen=True)
class ResponseMetrics:
    """Every response metric of one run (units and definitions in :data:`DEFINITIONS`)."""

    verdict: Verdict
    t0_s: float
    window_s: float
    samples: float
    peak_phi_deg: float
    peak_phi_time_s: float
    mean_abs_phi_deg: float
    rms_phi_deg: float
    phi_band_deg: float
    settling_time_s: float
    rise_time_s: float
    ss_error_phi_deg: float
    ss_error_x_m: float
    x_drift: float
    x_band_m: float
    settling_time_x_s: float
    peak_x_m: float
    peak_xdot_mps: float
    peak_phidot_degps: float
    peak_u_N: float
    effort_u2: float
    cost_J: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "verdict", Verdict(self.verdict))

    @classmethod
    def failed(cls, verdict: Verdict, t0: float, samples: int = 0) -> ResponseMetrics:
        """A run with fewer than two usable samples after ``t0``: every metric ``inf``."""
        inf = math.inf
        values = {f.name: inf for f in fields(cls)}
        values.update(t0_s=float(t0), samples=float(samples), window_s=0.0, x_drift=0.0)
        return cls(verdict=verdict, **{k: v for k, v in values.items() if k != "verdict"})

    def get(self, key: str) -> float | str:
        """The metric called ``key`` (a key of :data:`DEFINITIONS`)."""
        if key not in DEFINITIONS:
            raise KeyError(f"{key!r} is not a response metric; see DEFINITIONS")
        value: float | str = getattr(self, key)
        return value

    def to_dict(self) -> JsonObject:
        out: JsonObject = {"verdict": self.verdict.value}
        out.update({f.name: float(getattr(self, f.name)) for f in fields(self)
                    if f.name != "verdict"})
        return out

    @classmethod
    def read(cls, f: Fields) -> ResponseMetrics:
        """The response keys of ``f`` (the caller checks for unknown keys)."""
        verdict = f.str_("verdict")
        if verdict not in {v.value for v in Verdict}:
            raise f.error("verdict", f"{verdict!r} is not one of {[v.value for v in Verdict]}")
        values = {fl.name: f.float_(fl.name) for fl in fields(cls) if fl.name != "verdict"}
        return cls(verdict=Verdict(verdict), **values)

    @classmethod
    def from_dict(cls, data: object, source: str = "<metrics>") -> ResponseMetrics:
        f = Fields(data, "metrics", source)
        out = cls.read(f)
        f.done()
        return out


@dataclass(frozen=True)
class RunMetrics:
    """A recorded run's :class:`ResponseMetrics` and what the bag says about the recording.

    Attributes
    ----------
    response : ResponseMetrics
    truncated : bool
        The bag ended before its footer.
    tripped_at_s : float or None
        First plant diagnostics stamp with ``tripped=True`` [s].
    u_source : str
        ``"applied"`` or ``"command"`` (:data:`U_SOURCES`).
    duplicates : float
        ``joint_states`` samples dropped for a repeated stamp (a fact about the
        recording, not a response metric).
    state_source : str
        ``"true_state"`` or ``"joint_states"`` (:data:`STATE_SOURCES`): where the state
        came from.
    time_to_upright_s : float or None
        :data:`UPRIGHT_DEFINITIONS` [s]; None (and no key in :meth:`to_dict`) for a run
        measured without an upright band.
    """

    response: ResponseMetrics
    truncated: bool = False
    tripped_at_s: float | None = None
    u_source: str = "applied"
    duplicates: float = 0.0
    state_source: str = "joint_states"
    time_to_upright_s: float | None = None

    def __post_init__(self) -> None:
        if self.state_source not in STATE_SOURCES:
            raise ValueError(f"state_source={self.state_source!r} is not one of "
                             f"{list(STATE_SOURCES)}")

    def get(self, key: str) -> float | str | bool | None:
        """A key of :data:`ALL_DEFINITIONS`."""
        if key in BAG_DEFINITIONS or key in UPRIGHT_DEFINITIONS:
            value: float | str | bool | None = getattr(self, key)
            return value
        return self.response.get(key)

    def to_dict(self) -> JsonObject:
        out = self.response.to_dict()
        out.update(truncated=self.truncated, tripped_at_s=self.tripped_at_s,
                   u_source=self.u_source, duplicates=float(self.duplicates),
                   state_source=self.state_source)
        if self.time_to_upright_s is not None:
            out["time_to_upright_s"] = self.time_to_upright_s
        return out

    @classmethod
    def from_dict(cls, data: object, source: str = "<metrics>", where: str = "metrics"
                  ) -> RunMetrics:
        f = Fields(data, where, source)
        response = ResponseMetrics.read(f)
        u_source = f.str_("u_source")
        if u_source not in U_SOURCES:
            raise f.error("u_source", f"{u_source!r} is not one of {list(U_SOURCES)}")
        # files written before state_source existed measured joint_states
        state = f.str_("state_source", "joint_states")
        if state not in STATE_SOURCES:
            raise f.error("state_source", f"{state!r} is not one of {list(STATE_SOURCES)}")
        out = cls(response, truncated=f.bool_("truncated"),
                  tripped_at_s=f.opt_float("tripped_at_s"), u_source=u_source,
                  duplicates=f.float_("duplicates"), state_source=state,
                  time_to_upright_s=f.opt_float("time_to_upright_s"))
        f.done()
        return out


@dataclass(frozen=True)
class MetricOptions:
    """How a run is measured (the scenario's ``metrics:``; ``tsla metrics`` options).

    ``window`` [s] after ``t0`` (None: to the end), ``u_source`` for a bag, and the
    parameters of :func:`tsla_tools.analysis.metrics.compute_metrics` (its defaults).
    """

    window: float | None = None
    u_source: str = "applied"
    settling_fraction: float = 0.02
    phi_band_floor_deg: float = 0.0
    x_band_floor_m: float = 0.0
    rise_low: float = 0.1
    rise_high: float = 0.9
    ss_fraction: float = 0.1
    drift_factor: float = 1.5
    drift_threshold_x_m: float = 0.05
    drift_threshold_phi_deg: float = 1.0
    diverge_deg: float = 90.0
    Q: tuple[float, float, float, float] | None = None
    R: float | None = None

    def to_dict(self) -> JsonObject:
        out: JsonObject = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_dict(cls, data: object, source: str = "<metrics options>",
                  where: str = "metrics") -> MetricOptions:
        f = Fields(data, where, source)
        d = cls()
        q = f.raw("Q", None)
        out = cls(window=f.opt_float("window"), u_source=f.str_("u_source", d.u_source),
                  **{fl.name: f.float_(fl.name, getattr(d, fl.name)) for fl in fields(cls)
                     if fl.name not in ("window", "u_source", "Q", "R")},
                  Q=None if q is None else _four(f.floats("Q")),
                  R=f.opt_float("R"))
        f.done()
        return out


def _four(values: Sequence[float]) -> tuple[float, float, float, float]:
    if len(values) != 4:
        raise ValueError(f"Q needs 4 weights (the diagonal), got {len(values)}")
    return (float(values[0]), float(values[1]), float(values[2]), float(values[3]))
