"""The timing stage: time per decision of every controller of the study.

Each member (:func:`~.lineup.lineup`) drives one run of the offline core from rest at
``phi0`` (the scenario's plant at its limit, as in the regions stage) with a fresh law;
every ``compute`` call on the states of that run is timed on the wall clock
(:class:`tsla_tools.analysis.roa.core.TimedLaw`; for the NMPC that is its IPOPT solve),
and :class:`tsla_tools.analysis.roa.study.Timing` gives the median, p99 and max. A
decision fits a loop's period when its p99 does.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass

from tsla_tools.analysis.roa.core import TimedLaw, law_factory, trial
from tsla_tools.analysis.roa.study import Timing
from tsla_tools.analysis.strict_json import Fields, JsonObject
from tsla_tools.teacher.lineup import Member, roa_plant
from tsla_tools.teacher.scenario import TeacherScenario
from tsla_tools.teacher.stages import TimingConfig
from tsla_tools.types import Progress


@dataclass(frozen=True)
class DecisionTime:
    """One member's time per decision [s] over its run from ``phi0`` [rad] (``duration``
    [s]); ``load``: the machine's 1-minute load average when it ran (a wall-clock p99 on a
    loaded machine counts the preemptions)."""

    member: Member
    phi0: float
    duration: float
    timing: Timing
    load: float = math.nan

    def fits(self, rate_hz: float) -> bool:
        """The p99 fits in the period ``1 / rate_hz``."""
        return math.isfinite(self.timing.p99) and self.timing.p99 <= 1.0 / rate_hz

    def to_dict(self) -> JsonObject:
        return {"member": self.member.to_dict(), "phi0": self.phi0, "duration": self.duration,
                "timing": self.timing.to_dict(), "load": self.load}

    @classmethod
    def from_dict(cls, data: object, where: str = "decision_time") -> DecisionTime:
        f = Fields(data, where)
        d = cls(Member.from_dict(f.raw("member"), f.path("member")), f.float_("phi0"),
                f.float_("duration"), Timing.from_dict(f.obj("timing").data),
                f.float_("load", None))
        f.done()
        return d


def time_member(scenario: TeacherScenario, cfg: TimingConfig, member: Member,
                track_end: float = math.nan) -> DecisionTime:
    """One member's run, timed (module docstring)."""
    plant = roa_plant(scenario, member.v_max, track_end)
    law = law_factory(member.name, plant, dict(member.options))()
    times: list[float] = []
    load = os.getloadavg()[0]
    trial(plant, TimedLaw(law, times), cfg.phi0, 0.0, cfg.duration)
    return DecisionTime(member, cfg.phi0, cfg.duration, Timing.of(times), load)


def run_timing(scenario: TeacherScenario, cfg: TimingConfig, members: tuple[Member, ...],
               progress: Progress, track_end: float = math.nan,
               skip: Callable[[Member], str | None] = lambda m: None
               ) -> tuple[DecisionTime, ...]:
    """Every member timed but those ``skip`` names a reason for (one line each)."""
    out = []
    for m in members:
        reason = skip(m)
        if reason is not None:
            progress(f"  timing: {reason}")
            continue
        d = time_member(scenario, cfg, m, track_end)
        t = d.timing
        progress(f"  timing: {m.key}: median {1e6 * t.p50:.1f} µs, p99 {1e6 * t.p99:.1f} µs, "
                 f"max {1e6 * t.max:.1f} µs over {t.n} decisions")
        out.append(d)
    return tuple(out)
