r"""The swing-up stage: a controller (default the NMPC) from hanging at rest, on the offline core.

One run of :func:`tsla_tools.analysis.roa.core.trial` from :math:`\theta = 0` (the deviation
:math:`\phi_0 = -\pi`; the controller sees the wrapped deviation) on the scenario's plant
(the IP02 actuator at ``v_max``, the track limit, its end stops). :math:`\theta` is not
wrapped: a swing-up that goes over the other side ends at :math:`\theta = -\pi` (or a
swing-through at :math:`3\pi`), and any :math:`\pi + 2\pi j` is upright.

**Time to upright**: the first sample time from which :math:`|\operatorname{wrap}(\theta -
\pi)| \le` ``band`` holds to the end of the run (``inf``: never, or the run tripped or hit an
end stop). **Peak excursion**: :math:`\max_k |x_k|` over the run. The bound's figures
(``bound_time``, ``bound_peak_x``) are those of the optimal-control bound on an independent
model, beside which the result is reported.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from tsla_plant.integrate import Trajectory
from tsla_tools.analysis.roa.core import law_factory, trial
from tsla_tools.analysis.strict_json import Fields, JsonObject, jsonable
from tsla_tools.teacher.lineup import roa_plant
from tsla_tools.teacher.scenario import TeacherScenario
from tsla_tools.teacher.stages import SwingupConfig


@dataclass(frozen=True)
class SwingupResult:
    """One swing-up (module docstring); times [s], lengths [m], angles [rad]."""

    controller: str
    options: dict[str, object]
    v_max: float
    duration: float
    band: float
    time_to_upright: float
    peak_x: float
    final_theta: float
    ended: str
    bound_time: float
    bound_peak_x: float
    wall_s: float

    @property
    def upright(self) -> bool:
        return math.isfinite(self.time_to_upright)

    @property
    def within_bound(self) -> bool:
        """Upright within the bound's time, with the cart within its peak excursion."""
        return self.time_to_upright <= self.bound_time and self.peak_x <= self.bound_peak_x

    def to_dict(self) -> JsonObject:
        return {"controller": self.controller, "options": jsonable(self.options),
                "v_max": self.v_max, "duration": self.duration, "band": self.band,
                "time_to_upright": jsonable(self.time_to_upright), "peak_x": self.peak_x,
                "final_theta": self.final_theta, "ended": self.ended,
                "bound_time": self.bound_time, "bound_peak_x": self.bound_peak_x,
                "wall_s": self.wall_s}

    @classmethod
    def from_dict(cls, data: object, where: str = "swingup") -> SwingupResult:
        f = Fields(data, where)
        r = cls(f.str_("controller"), dict(f.obj("options").data), f.float_("v_max"),
                f.float_("duration"), f.float_("band"), f.float_("time_to_upright"),
                f.float_("peak_x"), f.float_("final_theta"), f.str_("ended"),
                f.float_("bound_time"), f.float_("bound_peak_x"), f.float_("wall_s"))
        f.done()
        return r


def time_to_upright(tr: Trajectory, band: float) -> float:
    """The first time from which the pendulum stays within ``band`` [rad] of the nearest
    upright to the end (``inf``: never; module docstring)."""
    if tr.tripped_at is not None or tr.end_at is not None:
        return math.inf
    phi = np.angle(np.exp(1j * (tr.states[:, 2] - math.pi)))
    out = np.abs(phi) > band
    if out[-1]:
        return math.inf
    last_out = np.flatnonzero(out)
    return float(tr.t[last_out[-1] + 1]) if last_out.size else float(tr.t[0])


def _ended(tr: Trajectory) -> str:
    if tr.tripped_at is not None:
        return f"tripped at t = {tr.tripped_at:.2f} s"
    if tr.end_at is not None:
        return f"end stop at t = {tr.end_at:.2f} s"
    return f"theta = {tr.states[-1, 2]:.3f} rad at t = {tr.t[-1]:.2f} s"


def run_swingup(scenario: TeacherScenario, cfg: SwingupConfig, track_end: float = math.nan
                ) -> tuple[SwingupResult, Trajectory]:
    """The swing-up (module docstring) and its trajectory."""
    plant = roa_plant(scenario, cfg.v_max, track_end)
    law = law_factory(cfg.controller, plant, dict(cfg.params))()
    start = time.perf_counter()
    tr = trial(plant, law, -math.pi, 0.0, cfg.duration)
    wall = time.perf_counter() - start
    return SwingupResult(cfg.controller, dict(cfg.params), cfg.v_max, cfg.duration, cfg.band,
                         time_to_upright(tr, cfg.band), float(np.max(np.abs(tr.states[:, 0]))),
                         float(tr.states[-1, 2]), _ended(tr), cfg.bound_time,
                         cfg.bound_peak_x, wall), tr
