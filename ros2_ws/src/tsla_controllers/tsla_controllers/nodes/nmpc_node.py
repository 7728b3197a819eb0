"""The NMPC controller node: ``ros2 run tsla_controllers nmpc``.

The ``nmpc`` record's node class (``node`` of :data:`tsla_controllers.node_specs.NMPC`): a
controller like the others (:class:`~tsla_controllers.nodes.controller_node.ControllerNode`:
hot standby, ``controllers/nmpc/cmd_force``, the mux's name ``nmpc``); its law is
:class:`tsla_controllers.nmpc.NmpcController`, built from
:data:`tsla_controllers.nmpc_spec.NMPC_SPEC`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Unpack

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType

from tsla_controllers.base import Controller
from tsla_controllers.mpc import SolveTiming
from tsla_controllers.nmpc import NmpcController, NmpcSource
from tsla_controllers.nmpc_spec import NMPC_SPEC, build_nmpc
from tsla_controllers.nodes.controller_node import ControllerNode, run_law
from tsla_msgs_py import inputs, qos, topics
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.inputs import Reason
from tsla_msgs_py.node import NodeOptions
from tsla_msgs_py.paramspec import documented

SOLVER_STATUS = "tsla/controller/nmpc/solver"
"""Name of the node's second diagnostic status (the solver's)."""
MAX_KEPT = 200_000
"""Solve times [s] kept for the since-start percentiles (the oldest half is dropped)."""


@documented(NMPC_SPEC)
class NmpcNode(ControllerNode):
    """``nmpc``: nonlinear MPC solved by IPOPT at every sample (see :mod:`tsla_controllers.nmpc`).

    Topics: see :class:`ControllerNode`, plus a second status ``tsla/controller/nmpc/solver``
    on ``diagnostics`` once a second (steady clock):

    * ``solve_ms_p50``, ``solve_ms_p99``, ``solve_ms_max``: IPOPT wall time per sample over
      the last second [ms]; ``total_solve_ms_p50``, ``total_solve_ms_p99``,
      ``total_solve_ms_max`` and ``solves``: the same since start;
    * ``tick_ms``: the sample period ``1000 / rate_hz`` [ms];
    * the samples it **missed** since start: ``missed_late`` (answered later than one tick
      after the solve began: in realtime the plant had applied the previous command for
      that tick), ``missed_skipped`` (samples never seen, because the node was busy
      solving while the plant published them: gaps in the sample stamps), ``over_budget``
      (solves past ``time_budget``, answered by the LQR fallback);
    * ``ticks_nlp``, ``ticks_fallback`` and ``fallback_<reason>``: ticks per move source and
      fallback reason (``infeasible start``, IPOPT's status, ``over budget``,
      ``build error``); ``iterations``: IPOPT iterations since start.

    The level is WARN while the last second had fallbacks or misses.

    **Lockstep** (``use_sim_time`` true): the plant waits for the command, so the node
    answers every sample however long it solves; a ``time_budget`` would make the run
    depend on the machine's speed, so it is not applied there (one log line says so) and
    nothing is missed. **Realtime**: the plant does not wait; a solve longer than a tick is
    counted as above (set ``time_budget`` below the tick to answer late solves with the
    LQR fallback instead). The NMPC's model and actuator parameters carry the plant's
    names, so one parameter file sets both.
    """

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__(**kwargs)
        self._kept: list[float] = []
        self._late = 0
        self._skipped = 0
        self._last_stamp: int | None = None
        self._reported = (0, 0, 0, 0)  # late, skipped, over budget, fallbacks: last report
        self._solver_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                  qos.DIAGNOSTICS_QOS)
        self.create_timer(1.0, self._publish_solver_status,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        mode = "realtime" if self.realtime() else "lockstep (every sample answered)"
        self.get_logger().info(f"{self.nmpc.describe()}; {mode}")

    @property
    def nmpc(self) -> NmpcController:
        law = self.law
        assert isinstance(law, NmpcController)
        return law

    def realtime(self) -> bool:
        """True unless the node runs on sim time (lockstep)."""
        return not bool(self.get_parameter("use_sim_time").value)

    def tick_s(self) -> float:
        """The sample period [s] (``1 / rate_hz``)."""
        return 1.0 / float(self.get_parameter("rate_hz").value)

    def check(self, values: ParamValues) -> NmpcController:
        if not self.realtime() and values["time_budget"] > 0:
            self.get_logger().warning(
                f"time_budget={values['time_budget']:g} s is not applied in lockstep (the "
                "plant waits for every answer; a budget would make the run depend on this "
                "machine's speed): every sample is solved to the end")
            values = {**values, "time_budget": 0.0}
        return build_nmpc(values)

    def apply(self, values: ParamValues, changed: set[str], prepared: Controller) -> None:
        super().apply(values, changed, prepared)
        self._reported = (self._late, self._skipped, 0, 0)  # a new law counts from 0

    def _on_state(self, msg: bytes) -> None:
        got = inputs.read_joint_state(msg)
        stamp = None if isinstance(got, Reason) else got[0]
        law = self.law
        before = law.last if isinstance(law, NmpcController) else None
        super()._on_state(msg)
        if stamp is None or not isinstance(law, NmpcController) or law.last is before:
            return  # refused, a re-send, or the law raised: no new solve
        if self.realtime():
            last, tick = self._last_stamp, self.tick_s()
            if last is not None and stamp > last:
                self._skipped += max(0, round((stamp - last) * 1e-9 / tick) - 1)
            if law.last is not None and law.last.solve_s > tick:
                self._late += 1
        self._last_stamp = stamp

    def _publish_solver_status(self) -> None:
        law = self.nmpc
        recent = law.drain_solve_times()
        if len(self._kept) + len(recent) > MAX_KEPT:
            del self._kept[: MAX_KEPT // 2]
        self._kept += recent
        now, total = SolveTiming.of(recent), SolveTiming.of(self._kept)
        fallbacks = law.counts[NmpcSource.FALLBACK]
        counts = (self._late, self._skipped, law.misses, fallbacks)
        new = [b - a for a, b in zip(self._reported, counts, strict=True)]
        self._reported = counts
        if any(new):
            self.get_logger().warning(
                f"last second: {new[0]} late, {new[1]} skipped, {new[2]} over budget, "
                f"{new[3]} LQR fallback(s) (last status: "
                f"{law.last.status if law.last is not None else 'n/a'}); since start "
                f"{self._late} late, {self._skipped} skipped, {law.misses} over budget, "
                f"{fallbacks} fallbacks; solve p50/p99/max {1e3 * total.median_s:.3g}/"
                f"{1e3 * total.p99_s:.3g}/{1e3 * total.max_s:.3g} ms vs a "
                f"{1e3 * self.tick_s():.3g} ms tick")

        def ms(timing: SolveTiming, value: float) -> float:
            return 1e3 * value if timing.n else math.nan

        values: dict[str, object] = {
            "horizon": law.config.horizon,
            "tick_ms": 1e3 * self.tick_s(),
            "solves": total.n,
            "solve_ms_p50": ms(now, now.median_s), "solve_ms_p99": ms(now, now.p99_s),
            "solve_ms_max": ms(now, now.max_s),
            "total_solve_ms_p50": ms(total, total.median_s),
            "total_solve_ms_p99": ms(total, total.p99_s),
            "total_solve_ms_max": ms(total, total.max_s),
            "missed_late": self._late, "missed_skipped": self._skipped,
            "over_budget": law.misses,
            **{f"ticks_{s.value}": n for s, n in law.counts.items()},
            **{f"fallback_{r.replace(' ', '_')}": n for r, n in law.reasons.items()},
            "iterations": law.iterations,
            "realtime": self.realtime(),
        }
        level = DiagnosticStatus.WARN if any(new) else DiagnosticStatus.OK
        status = DiagnosticStatus(name=SOLVER_STATUS, level=level,
                                  message="missed samples or fallbacks" if any(new) else "ok")
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        self._solver_diag.publish(DiagnosticArray(status=[status]))


def nmpc_main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_controllers nmpc`` (the ``nmpc`` record's node: this class, its spec)."""
    return run_law("nmpc", args)


if __name__ == "__main__":
    raise SystemExit(nmpc_main())
