"""The MPC controller node: ``ros2 run tsla_controllers mpc``.

The ``mpc`` record's node class (``node`` of :data:`tsla_controllers.node_specs.MPC`): a
controller like the others (:class:`~tsla_controllers.nodes.controller_node.ControllerNode`:
hot standby, ``controllers/mpc/cmd_force``, the mux's name ``mpc``); its law is
:class:`tsla_controllers.mpc.MpcController`, built from :data:`tsla_controllers.mpc_spec.MPC_SPEC`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Unpack

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType

from tsla_controllers.mpc import MoveSource, MpcController, SolveTiming, benchmark
from tsla_controllers.mpc_spec import MPC_SPEC, build_mpc
from tsla_controllers.nodes.controller_node import ControllerNode, run_law
from tsla_msgs_py import qos, topics
from tsla_msgs_py.diagnostics import diagnostic_array
from tsla_msgs_py.errors import ParamError
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.node import NodeOptions
from tsla_msgs_py.paramspec import documented

SOLVER_STATUS = "tsla/controller/mpc/solver"
"""Name of the node's second diagnostic status (the solver's)."""


@documented(MPC_SPEC)
class MpcNode(ControllerNode):
    """``mpc``: constrained linear MPC solved by OSQP at every sample (see
    :mod:`tsla_controllers.mpc`). Topics: see :class:`ControllerNode`, plus a second status
    ``tsla/controller/mpc/solver`` on ``diagnostics`` once a second: OSQP solve time
    percentiles over the last second (median, p90, p99, max) [us], and since start the
    ticks per move source (unconstrained, qp, inaccurate, fallback), the iterations, and
    the start-up benchmark's median solve [us]. An infeasible QP falls back to the
    saturated discrete LQR; the fallbacks are counted and logged at most once a second.

    Realtime mode (``use_sim_time`` false) refuses, at start-up and for a live change, a
    configuration whose median OSQP solve on saturating recoveries
    (:func:`tsla_controllers.mpc.benchmark`) exceeds ``realtime_budget`` ticks
    (``1 / rate_hz``); the reason names the horizon and the measured median. Lockstep
    (``use_sim_time`` true) waits for each command, so any solve time is accepted.
    """

    def __init__(self, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__(**kwargs)
        self._fallbacks_logged = 0
        self._solver_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                  qos.DIAGNOSTICS_QOS)
        self.create_timer(1.0, self._publish_solver_status,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        law = self.mpc
        timing = law.startup_timing
        bench = ("" if timing is None else
                 f"; start-up benchmark: median solve {1e6 * timing.median_s:.0f} us over "
                 f"{timing.n} solves")
        self.get_logger().info(law.describe() + bench)

    @property
    def mpc(self) -> MpcController:
        law = self.law
        assert isinstance(law, MpcController)
        return law

    def realtime(self) -> bool:
        """True unless the node runs on sim time (lockstep)."""
        return not bool(self.get_parameter("use_sim_time").value)

    def check(self, values: ParamValues) -> MpcController:
        law = build_mpc(values)
        if self.realtime():
            timing = benchmark(law.config)
            law.startup_timing = timing
            budget = values["realtime_budget"] / values["rate_hz"]
            if timing.n and timing.median_s > budget:
                raise ParamError(
                    f"horizon={values['horizon']}: the median OSQP solve on saturating "
                    f"recoveries is {1e3 * timing.median_s:.3g} ms, more than "
                    f"realtime_budget={values['realtime_budget']:g} x the tick "
                    f"({1e3 / values['rate_hz']:.3g} ms at rate_hz={values['rate_hz']:g}): "
                    "shorten the horizon, lower rate_hz, or run in lockstep", "horizon",
                    values["horizon"])
        return law

    def _publish_solver_status(self) -> None:
        law = self.mpc
        timing = SolveTiming.of(law.drain_solve_times())
        fallbacks = law.counts[MoveSource.FALLBACK]
        new = fallbacks - self._fallbacks_logged
        if new > 0:
            status = law.last.status if law.last is not None else ""
            self.get_logger().warning(
                f"{new} tick(s) fell back to the saturated LQR in the last second (QP "
                f"infeasible or solver failure; last status: {status or 'n/a'}); "
                f"{fallbacks} since start")
            self._fallbacks_logged = fallbacks
        start = law.startup_timing
        values: dict[str, object] = {
            "horizon": law.config.horizon,
            "solves": timing.n,
            "solve_us_median": 1e6 * timing.median_s if timing.n else math.nan,
            "solve_us_p90": 1e6 * timing.p90_s if timing.n else math.nan,
            "solve_us_p99": 1e6 * timing.p99_s if timing.n else math.nan,
            "solve_us_max": 1e6 * timing.max_s if timing.n else math.nan,
            **{f"ticks_{s.value}": n for s, n in law.counts.items()},
            "iterations": law.iterations,
            "startup_solve_us_median": (1e6 * start.median_s if start is not None
                                        else math.nan),
        }
        level = DiagnosticStatus.WARN if new > 0 else DiagnosticStatus.OK
        status = DiagnosticStatus(name=SOLVER_STATUS, level=level,
                                  message="fallback to LQR" if new > 0 else "ok")
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        self._solver_diag.publish(diagnostic_array(self, status))


def mpc_main(args: Sequence[str] | None = None) -> int:
    """``ros2 run tsla_controllers mpc`` (the ``mpc`` record's node: this class with its spec)."""
    return run_law("mpc", args)


if __name__ == "__main__":
    raise SystemExit(mpc_main())
