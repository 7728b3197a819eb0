"""Keep a running graph alive: report a crashed node and restart it (``tsla up``).

A node that exits while the graph runs is reported with its exit code and the tail of
its log, then started again with the same command, up to :data:`MAX_RESTARTS` times per
node. Meanwhile the rest of the loop keeps running: when the active controller dies the
mux falls back to its fallback controller on its own (stale-command detection) and goes
back to it once the restarted node answers again. The plant is the exception: its
state is the emulated hardware, so a plant that dies ends the run (reported, exit 1).
A node given up on (it died more than :data:`MAX_RESTARTS` times) is not started again;
the mux is the loop's only way to the plant, so giving up on it ends the run, and giving
up on any other node makes the run's exit status non-zero (:meth:`Supervisor.verdict`).

Experiments do not use this: a run in which a node died is not a valid run, so the
experiment runner stops at the first exit (:meth:`Graph.check_alive`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from tsla_controllers.mux import EXTERNAL_SILENT_EXIT
from tsla_tools.launch.graph import COMPOSED, Graph

MAX_RESTARTS = 3
"""Restarts per node before the supervisor gives up on it."""
NOT_RESTARTED = ("plant",)
"""Nodes whose exit ends the run (and the composed process when it holds the plant)."""
ESSENTIAL = ("mux",)
"""Nodes restarted like any other, but giving up on one ends the run: the loop cannot go
on without it."""


@dataclass(frozen=True)
class NodeEvent:
    """Something the supervisor did: a node exited, was restarted, or was given up."""

    node: str
    kind: str  # "exited", "restarted", "given_up", "fatal"
    message: str


@dataclass
class Supervisor:
    """Polls the graph's processes; call :meth:`poll` from the supervising loop."""

    graph: Graph
    max_restarts: int = MAX_RESTARTS
    report: Callable[[str], None] = print
    restarts: dict[str, int] = field(default_factory=dict)
    given_up: set[str] = field(default_factory=set)
    fatal: str | None = None

    def poll(self) -> list[NodeEvent]:
        """Check every node once; restart the ones that died. Returns what happened."""
        events: list[NodeEvent] = []
        for name, proc in list(self.graph.procs.items()):
            code = proc.poll()
            if code is None or name in self.given_up:
                continue
            tail = self.graph.log_tail(name, lines=6)
            if code == EXTERNAL_SILENT_EXIT:  # a lockstep mux: an external controller is silent
                # one line naming it: the mux's own, not the log around it
                said = [ln for ln in tail.splitlines() if "external controller" in ln]
                self.fatal = (said[-1].strip() if said else
                              f"the {name} node ended the run: an external controller never "
                              f"answered (its log: {self.graph.log_dir / name}.log)")
                self.given_up.add(name)
                events.append(NodeEvent(name, "fatal", self.fatal))
                continue
            events.append(NodeEvent(name, "exited",
                                    f"node {name} exited with code {code}; last log lines:\n"
                                    f"{tail}"))
            if name in NOT_RESTARTED or (name == COMPOSED
                                         and "plant" in self.graph.composed()):
                self.fatal = (f"the {name} node exited (code {code}): the emulated hardware is "
                              f"gone, stopping the graph; its log: {self.graph.log_dir / name}"
                              ".log")
                self.given_up.add(name)
                events.append(NodeEvent(name, "fatal", self.fatal))
                continue
            n = self.restarts.get(name, 0)
            if n >= self.max_restarts:
                self.given_up.add(name)
                if name in ESSENTIAL:
                    self.fatal = (f"node {name} died {n + 1} times: not restarted again, and "
                                  "the loop cannot run without it: stopping the graph; its "
                                  f"log: {self.graph.log_dir / name}.log")
                    events.append(NodeEvent(name, "fatal", self.fatal))
                    continue
                events.append(NodeEvent(name, "given_up",
                                        f"node {name} died {n + 1} times: not restarted again "
                                        "(the rest of the graph keeps running; tsla up will "
                                        "exit 1)"))
                continue
            self.restarts[name] = n + 1
            self.graph.restart(name)
            events.append(NodeEvent(name, "restarted",
                                    f"restarted {name} (restart {n + 1} of "
                                    f"{self.max_restarts}); the rest of the loop kept running"))
        for e in events:
            if e.kind != "fatal":  # the caller ends the run with it (``fatal``)
                self.report(e.message)
        return events

    def verdict(self) -> str | None:
        """The line that makes the run's exit status non-zero: the nodes given up on (None
        if every node kept running or was restarted)."""
        lost = sorted(self.given_up)
        if not lost:
            return None
        return (f"gave up on {', '.join(lost)} (died more than {self.max_restarts} "
                f"restarts allow): see {self.graph.log_dir}")

    def wait_poll(self, seconds: float) -> list[NodeEvent]:
        """Poll repeatedly for ``seconds`` (tests and simple loops)."""
        out: list[NodeEvent] = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            out += self.poll()
            time.sleep(0.05)
        return out
