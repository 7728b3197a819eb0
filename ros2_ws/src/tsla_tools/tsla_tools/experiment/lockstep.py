"""Running one graph in lockstep until a plant time (:class:`Runner`), recorded into a bag."""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from tsla_tools.errors import ToolError, UsageError
from tsla_tools.experiment.scenario_parts import NodeParams
from tsla_tools.launch.graph import Graph, GraphSpec, recorder_problem, wait_until
from tsla_tools.types import PlantValue, Progress

if TYPE_CHECKING:
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock


def stderr_progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


@dataclass(frozen=True)
class RunRecord:
    """One graph run: its label, bag, wall and simulated time [s], the nodes' exit codes."""

    name: str
    bag: Path
    wall_s: float
    sim_s: float
    exit_codes: dict[str, int | None] = field(default_factory=dict)


def inside(out: Path, path: Path, what: str) -> Path:
    """``path`` resolved, if it lies inside ``out`` (else a :class:`ToolError`)."""
    resolved = path.resolve()
    if not resolved.is_relative_to(out.resolve()):
        raise ToolError(f"{what} {path} would be written outside the results directory "
                        f"{out}; use plain names in the scenario")
    return resolved


def compose_max_samples() -> int:
    """The longest run (samples per topic) whose loop runs composed: the least depth of
    the writers' histories (``qos.STATE_QOS``, ``COMMAND_QOS``, ``DISTURBANCE_QOS``) and
    of the recorder's readers (``qos.RECORDER_DEPTH``). A composed lockstep loop can run
    ahead of the recorder (a process of its own); up to this many, every message waits in
    those histories until it is taken."""
    from tsla_msgs_py import qos

    return int(min(qos.STATE_QOS.depth, qos.COMMAND_QOS.depth, qos.DISTURBANCE_QOS.depth,
                   qos.RECORDER_DEPTH))


def _into(message: str) -> str:
    """The bag directory a recorder's status message names ("N messages into <file>")."""
    _, sep, path = message.partition(" into ")
    return str(Path(path).parent) if sep else ""


class Runner:
    """Runs graphs in lockstep until a plant time, watching ``/clock``.

    ``compose``: the loop's nodes of each run (plant, controller, mux, disturbance) in one
    process (``GraphSpec.compose``), for runs of at most :func:`compose_max_samples`
    samples; the recorder in its own. Lockstep is deterministic: composed or not, a run
    gives the same samples (tests/tsla_tools/launch/test_compose.py).
    """

    def __init__(self, out: Path, plant: Mapping[str, PlantValue],
                 progress: Progress = stderr_progress, compose: bool = False) -> None:
        import rclpy
        from rosgraph_msgs.msg import Clock

        self.out = out
        self.plant = dict(plant)
        self.compose = compose
        self.progress = progress
        self._own = not rclpy.ok()
        if self._own:
            from rclpy.signals import SignalHandlerOptions

            rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        from diagnostic_msgs.msg import DiagnosticArray

        from tsla_msgs_py import qos, topics

        self.node = rclpy.create_node("tsla_experiment")
        self.sim_ns = -1
        self.recorded: dict[str, int] = {}
        self._bag = ""  # the bag of the run under way: only its recorder's counts count
        self._stop_ns = 0  # the plant time at which the run under way ends
        self._clock_seen = False  # a /clock before that time came during this run
        # RELIABLE, as the plant writes it (qos.CLOCK_QOS): a best-effort reader can lose the
        # run's last /clock, after which a plant at its stop_time publishes no other, and
        # the run was never seen to end (a composed loop runs fast enough to lose it)
        self.node.create_subscription(Clock, "/clock", self._on_clock, qos.CLOCK_QOS)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag,
                                      qos.DIAGNOSTICS_QOS)

    def _on_clock(self, msg: Clock) -> None:
        ns = int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)
        if not self._clock_seen:
            if ns >= self._stop_ns:
                # the last /clock of the previous run, still queued for this node (it is
                # spun only during a run): taken for this run's end, it stopped a run at
                # 18 of its 35 s (make bench, three runs at a time)
                return
            self._clock_seen = True
        self.sim_ns = ns

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            # only the recorder of this run's bag ("N messages into <bag>/<file>.mcap"):
            # the previous run's recorder says it wrote every sample, and its last words
            # can still be queued for this node when the next run starts
            if st.name == "tsla/recorder" and self._bag and _into(st.message) == self._bag:
                for kv in st.values:
                    if kv.key.startswith("count:"):
                        self.recorded[kv.key[len("count:"):]] = int(kv.value)

    def _wait_recorded(self, graph: Graph, expected: dict[str, int], label: str) -> None:
        """Until the recorder has written at least ``expected[topic]`` messages of each
        topic: a lockstep plant runs ahead of a recorder on a busy machine, and stopping
        the recorder before it has taken what was published would cut the bag short."""
        def done() -> bool:
            return all(self.recorded.get(t, 0) >= n for t, n in expected.items())

        if not wait_until(done, 60.0, self.node, graph, poll=0.05):
            short = {t: (self.recorded.get(t, 0), n) for t, n in expected.items()
                     if self.recorded.get(t, 0) < n}
            raise ToolError(f"{label}: the recorder did not receive every message within "
                            f"60 s (topic: (written, published) {short}); logs in "
                            f"{graph.log_dir}")

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        if self._own:
            rclpy.try_shutdown()

    def run(self, label: str, controller: str, bag: Path, duration: float,
            disturbance: NodeParams, anfis_model: Path | None = None,
            plant: Mapping[str, PlantValue] | None = None, *,
            plant_base: Mapping[str, PlantValue] | None = None,
            external: bool = False) -> RunRecord:
        """One recorded lockstep run of ``controller`` until plant time ``duration`` [s].

        The plant's parameters: ``plant_base`` (default the scenario's), updated with
        ``plant``. ``external``: ``controller`` is a node of the user's own
        (``GraphSpec.external``, docs/external.md), not started here: it must run on this
        ROS domain, and one that stays silent ends the run with a line naming it.
        """
        bag = inside(self.out, bag, "the bag")
        log_dir = inside(self.out, self.out / "logs" / label, "the log folder")
        # the plant stops itself at the run's duration: every run of a test has exactly the
        # same samples, whenever the runner gets round to stopping the graph
        base = self.plant if plant_base is None else dict(plant_base)
        plant_params = {**base, **(plant or {}), "stop_time": float(duration)}
        rate_hz = plant_params.get("rate_hz", 200.0)
        if isinstance(rate_hz, list):
            raise UsageError(f"plant rate_hz={rate_hz!r} is a list: give one rate [Hz]")
        rate = float(rate_hz)
        samples = round(duration * rate) + 1
        spec = GraphSpec(mode="lockstep", controllers=[controller], active=controller,
                         external=[controller] if external else [],
                         node_params={"plant": plant_params,
                                      "disturbance": dict(disturbance),
                                      "mux": {"fallback": controller}},
                         anfis_model=str(anfis_model) if anfis_model else None,
                         record=str(bag), log_dir=str(log_dir),
                         compose=self.compose and samples <= compose_max_samples())
        bag.parent.mkdir(parents=True, exist_ok=True)
        graph = Graph(spec)
        self.sim_ns = -1
        self.recorded = {}
        self._bag, self._stop_ns, self._clock_seen = str(bag), round(duration * 1e9), False
        # /clock is not waited for: its QoS is rclpy's TimeSource's (keep last 1), so a
        # recorder may rightly miss some; the metrics are computed from the other topics
        expected = {t: samples for t in ("/joint_states", "/cmd_force",
                                         f"/controllers/{controller}/cmd_force")}
        if "disturbance" in graph.node_names():
            expected["/disturbance"] = samples
        start = time.monotonic()
        graph.start()
        last = 0.0
        try:
            def reached() -> bool:
                # /clock, or the recorder's count of samples: a /clock reader that matched
                # the plant after its last sample (volatile) would otherwise never see the
                # end of a run that a composed loop finishes within a second
                return (self.sim_ns >= duration * 1e9
                        or self.recorded.get("/joint_states", 0) >= samples)

            deadline = start + 60 + 20 * duration
            while not reached():
                wait_until(reached, 1.0, self.node, graph, poll=0.05)
                now = time.monotonic()
                if now > deadline:
                    raise ToolError(f"{label}: the graph did not reach t={duration:g} s in "
                                    f"{now - start:.0f} s; logs in {graph.log_dir}")
                if now - last >= 2.0:
                    last = now
                    sim = max(self.sim_ns, 0) * 1e-9
                    self.progress(f"    {label}: t = {sim:5.1f} / {duration:g} s simulated")
            # reached: the plant is at its stop time (by /clock or by the samples recorded)
            self.sim_ns = max(self.sim_ns, round(duration * 1e9))
            self._wait_recorded(graph, expected, label)
        finally:
            codes = graph.stop()
        wall = time.monotonic() - start
        problem = recorder_problem(codes.get("recorder"), bag)
        if problem is not None:
            raise ToolError(f"{label}: {problem}; logs in {graph.log_dir}")
        slow = [n for n, c in codes.items() if c not in (0, None)]
        if slow:  # the run itself was complete (nodes are checked alive while it runs)
            self.progress(f"    note: {', '.join(slow)} did not stop within the grace period "
                          f"and were ended after the run ({codes}; the bag is complete); "
                          f"their logs hold the stacks: {graph.log_dir}")
        return RunRecord(label, bag, wall, self.sim_ns * 1e-9, dict(codes))
