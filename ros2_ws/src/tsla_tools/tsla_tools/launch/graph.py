"""Start, watch and stop a whole TS-LA graph, one process per node (like boxes on a bench).

There is no ``ros2 launch`` here, so this is the project's launcher. Each node runs as
``python -m <module> --ros-args ...`` in its own process group; :meth:`Graph.stop` stops
them all (SIGINT, then SIGKILL after a grace period) and leaves no process behind.
With ``compose``, the loop's nodes (controllers, mux, disturbance, and in lockstep the
plant) run in one process, :data:`COMPOSED` (:mod:`tsla_tools.launch.compose`), and the
recorder, the view and a realtime plant in their own.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import IO, TYPE_CHECKING, Protocol

from tsla_msgs_py.formats import ParamValues
from tsla_tools.errors import GraphError
from tsla_tools.launch.catalog import MODULES, yaml_value
from tsla_tools.launch.spec import GraphSpec
from tsla_tools.launch.stopping import kill_with_stacks, recorder_problem

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = ["COMPOSED", "Graph", "GraphError", "GraphSpec", "recorder_problem", "wait_until"]

RECORD_MATCH_S = 20.0
"""Longest wait for the recorder to match every publisher of the graph [s]."""
COMPOSED = "loop"
"""The process name (and log file) of the composed nodes."""
RECORD_SETTLE_S = 0.3
"""Wait after the recorder has matched them, before the plant is released [s]."""


class Graph:
    """A running graph: its processes, and the means to stop them."""

    def __init__(self, spec: GraphSpec) -> None:
        spec.validate()
        self.spec = spec
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self._logs: dict[str, IO[bytes]] = {}
        self.log_dir = Path(spec.log_dir or tempfile.mkdtemp(prefix="tsla-graph-"))
        self.log_dir.mkdir(parents=True, exist_ok=True)

    # ------------------------------------------------------------------ parameters
    def joint_state_subscribers(self) -> int:
        """How many nodes subscribe to joint_states (the plant waits for them in lockstep)."""
        n = len(self.spec.controllers) + 1  # + mux
        n += 1 if self.spec.disturbance else 0
        n += 1 if self.spec.record else 0
        n += 1 if self.spec.view else 0
        n += 1 if self.spec.foxglove else 0
        return n

    def params_for(self, name: str) -> ParamValues:
        """The ``-p`` parameters of node ``name``: what the graph sets, then
        ``node_params``."""
        lockstep = self.spec.mode == "lockstep"
        params: ParamValues = {}
        if name == "plant":
            params["mode"] = self.spec.mode
            params["min_subscribers"] = self.joint_state_subscribers()
            if self.spec.hardware:
                params["hardware.profile"] = self.spec.hardware
            if self.spec.record:
                params["hold_start"] = True  # released by start() once the recorder listens
            if lockstep:
                params["sync_disturbance"] = self.spec.disturbance
                # wall-clock timeouts must not fire on a merely busy machine in lockstep,
                # or a run would stop being deterministic
                params["lockstep_timeout"] = 5.0
        else:
            params["use_sim_time"] = lockstep
        if name == "mux":
            params["controllers"] = list(self.spec.controllers)
            params["active"] = self.spec.active
            params["fallback"] = self.spec.fallback()
            if lockstep:
                params["command_timeout"] = 1.0  # (same reason; realtime keeps 50 ms)
        if name == "foxglove":
            params["controllers"] = list(self.spec.controllers)
        if name == "anfis" and self.spec.anfis_model:
            params["model"] = str(self.spec.anfis_model)
        if name == "mux" and self.spec.external:
            params["external"] = list(self.spec.external)  # named if they never answer
        if name == "recorder" and self.spec.record:
            params["output"] = str(self.spec.record)
            params["discovery_period"] = 0.2
        params.update(self.spec.node_params.get(name, {}))
        return params

    def composed(self) -> list[str]:
        """The nodes that run in the composed process (none without ``compose``): the
        controllers, the mux and the disturbance node, and in lockstep the plant (a
        realtime plant keeps its process: its deadline thread must not wait for the GIL
        of the executor thread that runs the others)."""
        from tsla_tools.launch.compose import composable

        if not self.spec.compose:
            return []
        return [n for n in self.node_names() if composable(n)
                and (n != "plant" or self.spec.mode == "lockstep")]

    def processes(self) -> list[str]:
        """The processes to start, in order: node names, and :data:`COMPOSED`."""
        composed = self.composed()
        if not composed:
            return self.node_names()
        return [n for n in self.node_names() if n not in composed] + [COMPOSED]

    def process_of(self, name: str) -> str:
        """The process that runs node ``name``."""
        return COMPOSED if name in self.composed() else name

    def command(self, name: str) -> list[str]:
        if name == COMPOSED:
            from tsla_tools.launch.compose import ComposedNode, ComposePlan

            plan = ComposePlan(tuple(ComposedNode(n, self.params_for(n))
                                     for n in self.composed()), self.spec.params_file)
            path = plan.write(self.log_dir / f"{COMPOSED}.plan.json")
            return [sys.executable, "-m", "tsla_tools.launch.compose", str(path)]
        cmd = [sys.executable, "-m", *MODULES[name], "--ros-args", "-r", f"__node:={name}"]
        if self.spec.params_file:
            cmd += ["--params-file", str(self.spec.params_file)]
        for key, value in self.params_for(name).items():
            cmd += ["-p", f"{key}:={yaml_value(value)}"]
        return cmd

    # ------------------------------------------------------------------ life cycle
    def node_names(self) -> list[str]:
        names = [*self.spec.started_controllers(), "mux"]  # not the external ones
        if self.spec.disturbance:
            names.append("disturbance")
        if self.spec.view:
            names.append("view")
        if self.spec.foxglove:
            names.append("foxglove")
        if self.spec.record:
            names.insert(0, "recorder")
        if not self.spec.external_plant:
            names.append("plant")  # last: in lockstep it waits for the others anyway
        return names

    def start(self, timeout: float = 90.0) -> None:
        """Start every node; with a recorder, return once it listens to every topic.
        If that fails, every node started is stopped before the error propagates."""
        try:
            for name in self.processes():
                self._spawn(name, "wb")
            if self.spec.record:
                self._release_when_recording(timeout)
        except BaseException:
            self.stop()
            raise

    def _spawn(self, name: str, mode: str) -> None:
        log = open(self.log_dir / f"{name}.log", mode)
        old = self._logs.get(name)
        if old is not None:
            old.close()
        self._logs[name] = log
        self.procs[name] = subprocess.Popen(self.command(name), stdout=log,
                                            stderr=subprocess.STDOUT, env=os.environ.copy(),
                                            preexec_fn=_detach_but_die_with_parent,
                                            stdin=subprocess.DEVNULL)

    def restart(self, name: str) -> None:
        """Start node ``name`` (or process) again with the same command (its log is
        appended to); a composed node restarts its whole process."""
        name = self.process_of(name)
        proc = self.procs[name]
        if proc.poll() is None:
            self.kill(name)
        self._logs[name].write(b"\n--- restarted by the supervisor ---\n")
        self._logs[name].flush()
        self._spawn(name, "ab")

    def recorded_topics(self) -> list[str]:
        """The topics the recorder must listen to before the plant's clock starts."""
        out = ["/joint_states", "/cmd_force", "/diagnostics", "/controllers/active"]
        out += [f"/controllers/{c}/cmd_force" for c in self.spec.controllers]
        if self.spec.disturbance:
            out.append("/disturbance")
        if self.spec.mode == "lockstep":
            out.append("/clock")
        if self.spec.view and self.spec.node_params.get("view", {}).get("markers", True):
            out.append("/visualization")
        return out

    def started_publishers(self) -> set[str]:
        """The recorded topics a node this launcher starts publishes: the recorder must
        have matched at least one writer on each, even before this launcher sees it."""
        spec = self.spec
        out = {"/cmd_force", "/controllers/active"}
        out |= {f"/controllers/{c}/cmd_force" for c in spec.controllers
                if c not in spec.external}
        if not spec.external_plant:
            out |= {"/joint_states"} | ({"/clock"} if spec.mode == "lockstep" else set())
        if spec.disturbance:
            out.add("/disturbance")
        return out & set(self.recorded_topics())

    def _release_when_recording(self, timeout: float) -> None:
        """Hold the plant (``hold_start``) until the recorder subscribes to every topic of
        the graph and has matched every publisher this launcher sees on them (it says so
        on ``/diagnostics``: ``matched:<topic>``), so that the bag starts with sample 0 on
        every topic; then release it."""
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.signals import SignalHandlerOptions

        from tsla_msgs_py import qos, topics
        from tsla_msgs_py.params_client import set_parameters

        own = not rclpy.ok()
        if own:
            rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("tsla_launcher")
        matched: dict[str, int] = {}

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                if status.name == "tsla/recorder":
                    matched.update({kv.key[len("matched:"):]: int(kv.value)
                                    for kv in status.values if kv.key.startswith("matched:")})

        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics,
                                 qos.DIAGNOSTICS_QOS)
        try:
            wanted = self.recorded_topics()

            def missing() -> list[str]:
                return [t for t in wanted if not any(
                    i.node_name == "recorder" for i in node.get_subscriptions_info_by_topic(t))]

            started = self.started_publishers()

            def unmatched() -> list[str]:  # a writer still starting counts: one at least
                return [t for t in wanted if matched.get(t, -1) < max(len(
                    [i for i in node.get_publishers_info_by_topic(t)
                     if i.node_name != node.get_name()]), 1 if t in started else 0)]

            if not wait_until(lambda: not missing(), timeout, node, self):
                raise GraphError(f"the recorder did not subscribe to {missing()} within "
                                 f"{timeout:g} s; logs in {self.log_dir}")
            # the recorder's subscriptions existing does not mean every publisher has
            # matched them (volatile QoS: a message published before the match is lost to
            # the bag): wait for the recorder's own count of matched publishers, and a
            # little more for the writers' side of each match
            if not wait_until(lambda: not unmatched(), RECORD_MATCH_S, node, self):
                print(f"tsla: the recorder has not matched every publisher of {unmatched()} "
                      f"after {RECORD_MATCH_S:g} s: the bag may miss their first messages",
                      file=sys.stderr)
            wait_until(lambda: False, RECORD_SETTLE_S, node, self)
            result = set_parameters(node, "plant", {"hold_start": False}, timeout=timeout,
                                    resend_every=2.0)[0]
            if not result.successful:
                raise GraphError(f"the plant refused to start: {result.reason}")
        finally:
            node.destroy_node()
            if own:
                rclpy.try_shutdown()

    def check_alive(self) -> None:
        """Raise :class:`GraphError` with the node's log tail if a node has exited."""
        for name, proc in self.procs.items():
            code = proc.poll()
            if code is not None:
                raise GraphError(f"node {name} exited with code {code}:\n{self.log_tail(name)}")

    def log_tail(self, name: str, lines: int = 15) -> str:
        """The last ``lines`` of the log of node ``name`` (or of its process)."""
        name = self.process_of(name)
        try:
            text = (self.log_dir / f"{name}.log").read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Kill one node (tests: a controller dying mid-run); a composed node takes its
        whole process with it."""
        proc = self.procs[self.process_of(name)]
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)

    def stop(self, grace: float = 8.0, budget: float | None = None) -> dict[str, int | None]:
        """Stop every node and return the exit codes (-9: it had to be killed).

        Order: the recorder first, while every publisher is still alive, so that it can
        take what is still queued for it (DDS drops a sample whose writer has gone before
        the reader took it); then the plant; then the controllers, mux and disturbance
        node. Each group gets SIGINT and ``grace`` seconds (the recorder 20 s, for its
        drain) before SIGKILL. With ``stop_time`` a lockstep plant holds after its last
        sample, so nothing is published after the recorder stops.

        ``budget`` [s] bounds the whole stop instead (what Ctrl-C on ``tsla up`` uses: every
        node is gone within it, at any load): the recorder gets 60 % of it to drain, then
        every other node is signalled at once, and whatever still runs at the end is
        killed. A recorder killed hard leaves a bag readable to its last chunk.
        """
        names = list(self.procs)
        groups = [[n for n in names if n == "recorder"],
                  [n for n in names if n in ("plant", COMPOSED)],
                  [n for n in names if n not in ("plant", "recorder", COMPOSED)]]
        if budget is not None:
            groups = [groups[0], groups[1] + groups[2]]
        ends: tuple[float, float] | None = None  # (the recorder's deadline, everyone's)
        if budget is not None:
            end = time.monotonic() + budget
            ends = (end - 0.4 * budget, end)
        codes: dict[str, int | None] = {}
        for i, group in enumerate(groups):
            for name in group:
                proc = self.procs[name]
                if proc.poll() is None:
                    try:
                        os.killpg(proc.pid, signal.SIGINT)
                    except ProcessLookupError:
                        pass
            if ends is not None:
                deadline = ends[0] if i == 0 else ends[1]
            else:
                deadline = time.monotonic() + (20.0 if group == ["recorder"] else grace)
            for name in group:
                proc = self.procs[name]
                try:
                    proc.wait(timeout=max(0.05, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    kill_with_stacks(proc)
                codes[name] = proc.returncode
        for log in self._logs.values():
            log.close()
        self.exit_codes = codes
        return codes

    def __enter__(self) -> Graph:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _detach_but_die_with_parent() -> None:
    """In the child: its own session (a terminal's Ctrl-C reaches the launcher, which stops
    the nodes in order), and SIGTERM when the launcher dies, even by SIGKILL, so that no
    node outlives it (Linux ``PR_SET_PDEATHSIG``)."""
    os.setsid()
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Predicate(Protocol):
    """What :func:`wait_until` waits on: no arguments, true when done."""

    def __call__(self) -> object: ...


def wait_until(predicate: Predicate, timeout: float, node: Node,
               graph: Graph | None = None,
               poll: float = 0.02) -> bool:
    """Spin ``node`` until ``predicate()``; raise if a graph node dies meanwhile."""
    import rclpy

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        rclpy.spin_once(node, timeout_sec=poll)
        if graph is not None:
            graph.check_alive()
    return bool(predicate())
