"""The realtime stage: a student alone in the realtime graph (needs ROS).

The graph (:class:`tsla_tools.launch.graph.Graph`, one process per node) runs the plant in
realtime at ``rate_hz`` on the hardware ``profile`` (``ip02``: encoders, filtered
velocities, the DC motor behind a 12-bit DAC, a tick of command delay, dry friction) with
the student's amplifier limit, the scenario's track limit and model, and the student's
``anfis`` node behind the mux. The plant starts at the deviation ``[0, 0, phi0, 0]`` and
holds it until the first command arrives (``hold_until_command``, as a hand holds the
pendulum on the bench).

Everything is read from the plant's own diagnostics (``tsla/plant``, once a second): the
achieved rate (ticks over wall time), the deadline misses, the largest ``|phi|`` and ``|x|``
over the run (the plant's ``*_run`` values) and in the last window, the watchdog's trips (no
fresh command for its timeout: the plant applies zero). **Recovered**: no trip (nor a
diverged simulation), and in the last window ``|phi| <= settle_phi`` from the nearest
upright and ``|x| <= settle_x``: the regions' criterion, so a swing through the bottom to the
next upright counts (``fallen`` then says it passed 90 deg on the way).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from tsla_tools.analysis.roa.core import Criterion
from tsla_tools.analysis.strict_json import Fields, JsonObject
from tsla_tools.errors import ToolError
from tsla_tools.teacher.checks import MODEL_PREFIX
from tsla_tools.teacher.lineup import Member
from tsla_tools.teacher.scenario import TeacherScenario
from tsla_tools.teacher.stages import RealtimeConfig
from tsla_tools.types import Progress

if TYPE_CHECKING:
    from diagnostic_msgs.msg import DiagnosticArray

    from tsla_msgs_py.formats import ParamValues
    from tsla_tools.launch.graph import GraphSpec

START_TIMEOUT_S = 90.0
"""Longest wait for the plant's clock to start [s]."""


@dataclass(frozen=True)
class RealtimeResult:
    """One realtime run; ``skipped`` (non-empty) says why it did not run, and then the
    figures are NaN."""

    student: str
    model: str
    v_max: float
    profile: str
    rate_hz: float
    phi0: float
    seconds: float
    achieved_hz: float = math.nan
    ticks: int = 0
    deadline_misses: int = 0
    max_phi_deg: float = math.nan
    last_phi_deg: float = math.nan
    max_x: float = math.nan
    fallen: bool = False
    tripped: bool = False
    recovered: bool = False
    skipped: str = ""
    watchdog_trips: int = 0

    @property
    def miss_fraction(self) -> float:
        return self.deadline_misses / self.ticks if self.ticks else math.nan

    def to_dict(self) -> JsonObject:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    @classmethod
    def from_dict(cls, data: object, where: str = "realtime") -> RealtimeResult:
        f = Fields(data, where)
        r = cls(f.str_("student"), f.str_("model"), f.float_("v_max"), f.str_("profile"),
                f.float_("rate_hz"), f.float_("phi0"), f.float_("seconds"),
                f.float_("achieved_hz"), f.int_("ticks"), f.int_("deadline_misses"),
                f.float_("max_phi_deg"), f.float_("last_phi_deg"), f.float_("max_x"),
                f.bool_("fallen"), f.bool_("tripped"), f.bool_("recovered"), f.str_("skipped"),
                f.int_("watchdog_trips", 0))
        f.done()
        return r


def plant_params(scenario: TeacherScenario, cfg: RealtimeConfig, v_max: float, phi0: float
                 ) -> ParamValues:
    """The realtime plant's parameters (module docstring)."""
    model = {k: v for k, v in scenario.plant.items() if k.startswith(MODEL_PREFIX)}
    return {**model, "rate_hz": cfg.rate_hz, "substeps": 1 if cfg.rate_hz > 500 else
            scenario.substeps, "track_limit": scenario.track_limit, "actuator.v_max": v_max,
            "initial_state": [0.0, 0.0, math.pi + phi0, 0.0], "hold_until_command": True}


def summarise(rows: list[tuple[float, dict[str, str]]], base: RealtimeResult,
              crit: Criterion) -> RealtimeResult:
    """The result of the plant's diagnostics ``rows`` (wall time, values) of the run."""
    def num(row: dict[str, str], key: str) -> float:
        try:
            return float(row[key])
        except (KeyError, ValueError):
            return math.nan
    if len(rows) < 2:
        return replace(base, skipped=f"only {len(rows)} diagnostics messages came from the "
                                     "plant: the graph did not run")
    (w0, first), (w1, last) = rows[0], rows[-1]
    ticks = int(num(last, "ticks") - num(first, "ticks"))
    misses = int(num(last, "deadline_misses") - num(first, "deadline_misses"))
    trips = num(last, "watchdog_trips") - num(first, "watchdog_trips")
    fallen = any(r.get("fallen") == "True" for _, r in rows)
    tripped = any(r.get(k) == "True" for _, r in rows for k in ("tripped", "diverged"))
    last_phi, last_x = num(last, "max_abs_phi_deg_window"), num(last, "max_abs_x_m_window")
    # as in the regions stage: a swing through the bottom (fallen: past 90 deg) that ends at
    # the next upright counts (the plant's |phi| is from the nearest upright)
    ok = (not tripped and last_phi <= math.degrees(crit.settle_phi)
          and last_x <= crit.settle_x)
    return replace(base, achieved_hz=ticks / (w1 - w0) if w1 > w0 else math.nan, ticks=ticks,
                   deadline_misses=misses,
                   max_phi_deg=_run_max(rows, "max_abs_phi_deg"), last_phi_deg=last_phi,
                   max_x=_run_max(rows, "max_abs_x_m"),
                   fallen=fallen, tripped=tripped, recovered=ok,
                   watchdog_trips=int(trips) if math.isfinite(trips) else 0)


def _run_max(rows: list[tuple[float, dict[str, str]]], key: str) -> float:
    """The run's largest ``key`` (``max_abs_phi_deg``, ``max_abs_x_m``): the plant's own
    maximum since its start (a window lost before this reader matched is in it), else the
    largest of the windows read."""
    values = []
    for _, r in rows:
        for k in (f"{key}_run", f"{key}_window"):
            try:
                values.append(float(r[k]))
            except (KeyError, ValueError):
                pass
    return max(values, default=math.nan)


def _collect(spec: GraphSpec, seconds: float) -> list[tuple[float, dict[str, str]]]:
    """Start ``spec``, wait for the plant's clock to run, log ``seconds`` of diagnostics."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.signals import SignalHandlerOptions

    from tsla_msgs_py import qos, topics
    from tsla_tools.launch.graph import Graph, GraphError, wait_until

    rows: list[tuple[float, dict[str, str]]] = []

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == "tsla/plant":
                rows.append((time.monotonic(), {kv.key: kv.value for kv in st.values}))

    own = not rclpy.ok()
    if own:
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("tsla_teacher_realtime")
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, qos.DIAGNOSTICS_QOS)
    try:
        with Graph(spec) as graph:
            def released(row: dict[str, str]) -> bool:
                return row.get("held") == "False" and float(row.get("sim_time", "0")) > 0.0

            def running() -> bool:
                return any(released(r) for _, r in rows)
            if not wait_until(running, START_TIMEOUT_S, node, graph):
                raise GraphError(f"the plant's clock did not start within {START_TIMEOUT_S:g} "
                                 f"s; logs in {graph.log_dir}")
            # keep from the first released window on: it holds the start's |phi|, and several
            # windows may have come in one spin
            del rows[:next(i for i, (_, r) in enumerate(rows) if released(r))]
            wait_until(lambda: False, seconds, node, graph)
    finally:
        node.destroy_node()
        if own:
            rclpy.try_shutdown()
    return rows


def run_realtime(scenario: TeacherScenario, cfg: RealtimeConfig, member: Member, phi0: float,
                 crit: Criterion, out: Path, progress: Progress) -> RealtimeResult:
    """The run (module docstring); a graph that cannot start gives a skipped result."""
    model = str(member.options.get("model", ""))
    base = RealtimeResult(member.label, model, member.v_max, cfg.profile, cfg.rate_hz, phi0,
                          cfg.seconds)
    try:
        from tsla_tools.launch.graph import GraphSpec
    except ImportError as exc:  # no ROS in this environment
        return replace(base, skipped=f"ROS is not available ({exc})")
    if not Path(model).is_file():
        return replace(base, skipped=f"the student's model {model} does not exist")
    spec = GraphSpec(mode="realtime", controllers=[member.name], active=member.name,
                     node_params={"plant": plant_params(scenario, cfg, member.v_max, phi0),
                                  member.name: {"model": model}},
                     hardware=cfg.profile, disturbance=False,
                     log_dir=str(out / "logs" / "realtime"))
    progress(f"  realtime: {member.label} at {cfg.rate_hz:g} Hz on {cfg.profile}, ±"
             f"{member.v_max:g} V, from phi0 = {math.degrees(phi0):.2f} deg (held start), "
             f"{cfg.seconds:g} s")
    try:
        rows = _collect(spec, cfg.seconds)
    except (ToolError, RuntimeError, OSError, ImportError) as exc:
        return replace(base, skipped=f"the realtime graph failed: {exc}")
    return summarise(rows, base, crit)
