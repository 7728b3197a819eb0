"""The paper's tests on another hardware profile: the records and the comparison.

- :class:`ProfileResult`: every test run of every controller on one profile (``ip02``),
  measured like the main runs (:func:`~tsla_tools.analysis.bag_metrics.run_metrics`, on the
  true state), with their means (:attr:`ProfileResult.summary`) and the runs re-run on the
  ROS graph to check the offline core (:class:`ProfileCheck`);
- :class:`ProfileComparison` (:func:`compare_profile`): each metric on the profile against
  the main (ideal) runs, ``change = 100 (profile - ideal) / ideal`` [%], and the
  controllers that survive the profile's loop (stable in every run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import cast

from tsla_controllers import registry
from tsla_msgs_py.formats import JsonObject, JsonValue
from tsla_tools.analysis.records import RunMetrics
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.report.summary import RunEntry, Summary, Value, rel_diff, summarise

COMPARED: dict[str, tuple[str, ...]] = {
    "impulse": ("settling_time_s", "peak_phi_deg", "rise_time_s", "peak_x_m", "peak_xdot_mps",
                "effort_u2", "cost_J"),
    "noise": ("peak_phi_deg", "rms_phi_deg", "mean_abs_phi_deg", "peak_x_m", "peak_xdot_mps",
              "effort_u2", "cost_J"),
}
"""The metrics compared per test family (profile against ideal; not the steady-state
errors, which are ~0 on ideal, so that a relative change says nothing)."""
CHANGE_DEFINITION = ("change = 100 (value on the profile − value on ideal) / value on ideal "
                     "[%], on the summary means, for the controllers stable in both; positive "
                     "= larger on the profile (worse, for every metric compared here); "
                     "undefined (—) when either value is ∞ or ideal is 0")


@dataclass(frozen=True)
class ProfileCheck:
    """One offline profile run re-run on the ROS graph (lockstep) and compared.

    ``max_abs_state_difference``: ``max |x_graph - x_offline|`` of the true state over the
    ``samples`` samples and the four states; ``metrics_identical``: the bag's metrics
    equal the offline run's, value for value.
    """

    test: str
    controller: str
    bag: str
    samples: int
    max_abs_state_difference: float
    metrics_identical: bool
    graph_metrics: RunMetrics
    wall_s: float

    def to_dict(self) -> JsonObject:
        return {"test": self.test, "controller": self.controller, "bag": self.bag,
                "samples": self.samples,
                "max_abs_state_difference": self.max_abs_state_difference,
                "metrics_identical": self.metrics_identical,
                "graph_metrics": self.graph_metrics.to_dict(), "wall_s": self.wall_s}

    @classmethod
    def read(cls, f: Fields) -> ProfileCheck:
        out = cls(test=f.str_("test"), controller=f.str_("controller"), bag=f.str_("bag"),
                  samples=f.int_("samples"),
                  max_abs_state_difference=f.float_("max_abs_state_difference"),
                  metrics_identical=f.bool_("metrics_identical"),
                  graph_metrics=RunMetrics.from_dict(f.raw("graph_metrics"), f.source,
                                                     f.path("graph_metrics")),
                  wall_s=f.float_("wall_s"))
        f.done()
        return out


@dataclass(frozen=True)
class ProfileResult:
    """The paper's tests on one hardware profile.

    Attributes
    ----------
    profile : str
        ``tsla_plant.hardware`` profile name.
    runner : str
        ``offline`` (the offline core) or ``graph`` (the ROS graph, bags under
        ``profiles/<profile>/runs/``).
    settings : dict
        The flat plant parameters the profile sets (``tsla_plant.hardware.PROFILES``).
    runs : tuple of RunEntry
        One per test and controller (``bag`` is None for an offline run).
    checks : tuple of ProfileCheck
        Offline runs re-run on the graph.
    figures : dict
        Test -> overlay PNG (relative to the results directory).
    elapsed_s : float
        Wall time of the offline runs [s].
    """

    profile: str
    runner: str
    settings: dict[str, JsonValue]
    runs: tuple[RunEntry, ...]
    checks: tuple[ProfileCheck, ...] = ()
    figures: dict[str, str] = field(default_factory=dict)
    elapsed_s: float = 0.0
    summary: Summary = field(init=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "summary", summarise(self.runs))

    def to_dict(self) -> JsonObject:
        return {"profile": self.profile, "runner": self.runner,
                "settings": dict(self.settings), "runs": [r.to_dict() for r in self.runs],
                "checks": [c.to_dict() for c in self.checks], "figures": dict(self.figures),
                "elapsed_s": self.elapsed_s, "summary": self.summary.to_dict()}

    @classmethod
    def read(cls, f: Fields) -> ProfileResult:
        settings = f.obj("settings")
        figures = f.obj("figures")
        out = cls(profile=f.str_("profile"), runner=f.str_("runner"),
                  settings={k: cast(JsonValue, settings.raw(k)) for k in list(settings.data)},
                  runs=tuple(RunEntry.read(r) for r in f.objs("runs")),
                  checks=tuple(ProfileCheck.read(c) for c in f.objs("checks")),
                  figures={k: figures.str_(k) for k in list(figures.data)},
                  elapsed_s=f.float_("elapsed_s"))
        settings.done()
        figures.done()
        f.raw("summary")  # derived: the caller compares it with the recomputed one
        f.done()
        return out


@dataclass(frozen=True)
class MetricChange:
    """One metric of one controller: ideal, on the profile, and the change [%]."""

    ideal: Value
    profile: Value
    change_percent: float | None

    def to_dict(self) -> JsonObject:
        return {"ideal": self.ideal, "profile": self.profile,
                "change_percent": self.change_percent}


@dataclass(frozen=True)
class ProfileComparison:
    """A profile against the main runs (:func:`compare_profile`).

    ``changes``: family -> controller -> metric -> :class:`MetricChange`, for the
    controllers stable on ideal and on the profile in that family; ``verdicts``: family ->
    controller -> (worst verdict on ideal, on the profile); ``survivors``: the controllers
    stable in every run on the profile; ``lost``: stable in every main run but not on the
    profile; ``pole_count_deg``: one count of the profile's pendulum encoder [deg] (None
    without one), the floor below which a settling band cannot be held.
    """

    profile: str
    changes: dict[str, dict[str, dict[str, MetricChange]]]
    verdicts: dict[str, dict[str, tuple[Value, Value]]]
    survivors: tuple[str, ...]
    lost: tuple[str, ...]
    pole_count_deg: float | None = None

    def to_dict(self) -> JsonObject:
        return {"profile": self.profile, "definition": CHANGE_DEFINITION,
                "changes": {fam: {c: {k: v.to_dict() for k, v in ms.items()}
                                  for c, ms in ctrls.items()}
                            for fam, ctrls in self.changes.items()},
                "verdicts": {fam: {c: {"ideal": a, "profile": b} for c, (a, b) in v.items()}
                             for fam, v in self.verdicts.items()},
                "survivors": list(self.survivors), "lost": list(self.lost),
                "pole_count_deg": self.pole_count_deg}


def _always_stable(summary: Summary, controller: str) -> bool:
    fams = [f for f in summary.families.values() if controller in f]
    return bool(fams) and all(f[controller].get("verdict") == "stable" for f in fams)


def compare_profile(main: Summary, result: ProfileResult) -> ProfileComparison:
    """Every compared metric (:data:`COMPARED`) on the profile against the main runs."""
    prof = result.summary
    changes: dict[str, dict[str, dict[str, MetricChange]]] = {}
    verdicts: dict[str, dict[str, tuple[Value, Value]]] = {}
    for fam, ctrls in prof.families.items():
        keys = COMPARED.get(fam, ())
        for ctrl in sorted(ctrls, key=registry.order_key):
            ideal, on = main.get(fam, ctrl), ctrls[ctrl]
            verdicts.setdefault(fam, {})[ctrl] = (
                None if ideal is None else ideal.get("verdict"), on.get("verdict"))
            if ideal is None or not ideal.get("verdict") == on.get("verdict") == "stable":
                continue
            changes.setdefault(fam, {})[ctrl] = {
                k: MetricChange(ideal.get(k), on.get(k), rel_diff(on.get(k), ideal.get(k)))
                for k in keys}
    ctrls_all = sorted({c for f in prof.families.values() for c in f}, key=registry.order_key)
    survivors = tuple(c for c in ctrls_all if _always_stable(prof, c))
    lost = tuple(c for c in ctrls_all if _always_stable(main, c) and c not in survivors)
    count = result.settings.get("encoder.pole_resolution")
    count_deg = (math.degrees(float(count)) if isinstance(count, (int, float))
                 and not isinstance(count, bool) and count > 0 else None)
    return ProfileComparison(result.profile, changes, verdicts, survivors, lost, count_deg)
