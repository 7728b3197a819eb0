"""How the launcher ends a node that overran its stop, and how it judges the recorder's bag
after a stop that did not go to plan."""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

from tsla_msgs_py.signals import STACKS_SIGNAL

__all__ = ["STACKS_WAIT_S", "kill_with_stacks", "recorder_problem"]


def recorder_problem(code: int | None, bag: str | os.PathLike[str] | None) -> str | None:
    """Why the recorder's bag may be incomplete, from its exit ``code``; None if it is
    complete.

    Exit 0 is a complete bag. Any other code (:data:`~tsla_msgs_py.signals.WATCHDOG_EXIT`:
    the recorder's watchdog closed the bag because its thread did not; -9: killed after
    its stop budget) is a complete bag only if the bag says so: its MCAP has a summary and
    ``metadata.yaml`` is there, both written last by a finished close. The caller still
    says that the stop overran (the recorder's log holds the stacks)."""
    if code == 0:
        return None
    if bag is not None and _bag_complete(Path(bag)):
        return None
    return (f"the recorder exited with {code} and its bag {bag} is incomplete (no summary "
            "or no metadata.yaml): it holds the messages up to its last chunk")


def _bag_complete(bag: Path) -> bool:
    """A bag directory whose ``metadata.yaml`` is there and whose every MCAP file has its
    summary (written only by a finished writer)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    if not (bag / "metadata.yaml").is_file():
        return False
    files = sorted(bag.glob("*.mcap"))
    if not files:
        return False
    for path in files:
        try:
            with path.open("rb") as f:
                if make_reader(f).get_summary() is None:
                    return False
        except (McapError, OSError, ValueError, EOFError):
            return False
    return True


STACKS_WAIT_S = 0.5
"""How long a node that overran its stop gets to print its threads' stacks before the
SIGKILL [s]."""


def kill_with_stacks(proc: subprocess.Popen[bytes]) -> None:
    """Kill a node that did not stop in time, after asking it for every thread's stack
    (SIGUSR1, :data:`tsla_msgs_py.signals.STACKS_SIGNAL`: printed to its log from C, so it
    shows where a thread is stuck in rcl or DDS)."""
    try:
        os.kill(proc.pid, STACKS_SIGNAL)
        proc.wait(timeout=STACKS_WAIT_S)  # it may still finish its stop meanwhile
        return
    except subprocess.TimeoutExpired:
        pass
    except ProcessLookupError:
        proc.wait()
        return
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()
