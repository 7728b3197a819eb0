"""The supervisor of ``tsla up``: restarts a dead node up to its budget, then gives up on it;
giving up on the mux ends the run, giving up on another node makes the exit status non-zero.
Real processes that exit at once stand in for crashing nodes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tsla_tools.launch.supervisor import MAX_RESTARTS, Supervisor


class CrashingGraph:
    """The part of :class:`~tsla_tools.launch.graph.Graph` the supervisor uses: every node
    is a process that exits with code 1 as soon as it starts."""

    def __init__(self, names: list[str], log_dir: Path) -> None:
        self.log_dir = log_dir
        self.started: dict[str, int] = {}
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        for n in names:
            self.restart(n)

    def restart(self, name: str) -> None:
        self.started[name] = self.started.get(name, 0) + 1
        self.procs[name] = subprocess.Popen([sys.executable, "-c", "raise SystemExit(1)"])
        self.procs[name].wait()

    def log_tail(self, name: str, lines: int = 6) -> str:
        return f"{name}: crashed"

    def composed(self) -> list[str]:
        return []


def _poll_until_settled(sup: Supervisor) -> list[str]:
    kinds = []
    for _ in range(3 * (MAX_RESTARTS + 2)):
        kinds += [f"{e.node}:{e.kind}" for e in sup.poll()]
    return kinds


def test_a_node_that_keeps_dying_is_given_up_and_the_run_exits_non_zero(tmp_path: Path) -> None:
    graph = CrashingGraph(["pid"], tmp_path)
    said: list[str] = []
    sup = Supervisor(graph, report=said.append)  # type: ignore[arg-type]
    kinds = _poll_until_settled(sup)
    assert graph.started["pid"] == 1 + MAX_RESTARTS  # started, then restarted 3 times
    assert kinds.count("pid:restarted") == MAX_RESTARTS and kinds[-1] == "pid:given_up"
    assert sup.fatal is None  # the rest of the loop goes on under the mux's fallback
    verdict = sup.verdict()
    assert verdict is not None and "gave up on pid" in verdict and str(tmp_path) in verdict
    assert any("not restarted again" in s and "exit 1" in s for s in said)


def test_giving_up_on_the_mux_ends_the_run(tmp_path: Path) -> None:
    graph = CrashingGraph(["mux"], tmp_path)
    sup = Supervisor(graph, report=lambda _s: None)  # type: ignore[arg-type]
    kinds = _poll_until_settled(sup)
    assert kinds[-1] == "mux:fatal" and kinds.count("mux:restarted") == MAX_RESTARTS
    assert sup.fatal is not None and "mux" in sup.fatal and "cannot run without it" in sup.fatal


def test_a_graph_whose_nodes_live_has_no_verdict(tmp_path: Path) -> None:
    sup = Supervisor(CrashingGraph([], tmp_path))  # type: ignore[arg-type]
    assert sup.poll() == [] and sup.verdict() is None


@pytest.mark.parametrize("controllers", ["lqr,lqr", "lqr,pid,lqr"])
def test_a_controller_named_twice_is_refused_before_anything_starts(
        tmp_path: Path, controllers: str) -> None:
    tsla = str(Path(sys.executable).with_name("tsla"))
    run = subprocess.run([tsla, "up", "--controllers", controllers, "--duration", "1",
                          "--log-dir", str(tmp_path / "logs")], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 2, run.stderr
    assert "lqr listed twice" in run.stderr and "name each controller once" in run.stderr
    assert not (tmp_path / "logs").exists() or not any((tmp_path / "logs").iterdir())
