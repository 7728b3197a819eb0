"""The processes :mod:`bench_asused` starts, and their stop: SIGINT, wait, then kill, said so.

Each process gets a session of its own and a log file (its stdout and stderr). Stopping goes
in the reverse order of starting (the observers before ``tsla up``): SIGINT to the process,
:data:`STOP_WAIT_S` to exit, then SIGKILL to its process group. Descendants (``tsla up``'s
nodes, the browser's Chromium) are noted while they run (:meth:`Procs.watch`, by pid and
start time, so a reused pid is not mistaken for one); any still running after the stop is
killed. Every kill comes back as a line for the bench's notes.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

STOP_WAIT_S = 30.0
"""How long a process has to exit after SIGINT [s] (``tsla up`` stops its graph within its
4.5 s budget; the recorder drains first)."""
KILLED_WAIT_S = 5.0


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time [clock ticks since boot]) of ``pid``, or None if it is gone
    (or a zombie: it has exited)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) ": state, ppid, ...
    return None if fields[0] in ("Z", "X") else (int(fields[1]), int(fields[19]))


def descendants(root: int) -> dict[int, int]:
    """Every living descendant of ``root``: pid -> start time."""
    children: dict[int, list[tuple[int, int]]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            st = _stat(int(entry))
            if st is not None:
                children.setdefault(st[0], []).append((int(entry), st[1]))
    out: dict[int, int] = {}
    todo = [root]
    while todo:
        for pid, start in children.get(todo.pop(), []):
            if pid not in out:
                out[pid] = start
                todo.append(pid)
    return out


CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
"""The kernel's clock ticks per second (the unit of ``/proc/PID/stat``'s CPU times)."""


def cpu_seconds(pid: int) -> float | None:
    """CPU time [s, user + system] that ``pid`` has used, or None if it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def role_of(pid: int, started: str) -> str:
    """What a process is, for the CPU table: the node's name for a node the launcher
    started (``plant``, ``mux``, ``lqr``, ``recorder``, ``view``, ...), the module for
    another ``python -m`` process (``compose``: the composed loop), else whose it is (the
    browser's helpers count as ``browser``)."""
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return started
    for arg in argv:  # a node started by the launcher: --ros-args -r __node:=NAME
        if arg.startswith(b"__node:="):
            return arg.split(b"=", 1)[1].decode(errors="replace")
    if b"-m" in argv:
        module = argv[argv.index(b"-m") + 1].decode(errors="replace")
        leaf = module.rsplit(".", 1)[-1]
        return leaf.removesuffix("_node") if leaf.endswith("_node") else leaf
    return started


class Procs:
    """Named processes started in ``log_dir``, stopped together by :meth:`stop_all`."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self._procs: dict[str, subprocess.Popen[bytes]] = {}
        self._seen: dict[int, tuple[int, str]] = {}
        """Descendants seen by :meth:`watch`: pid -> (start time, whose)."""
        self._stopped = False

    def names(self) -> list[str]:
        return list(self._procs)

    def _log(self, name: str) -> Path:
        return self.log_dir / (name.replace(" ", "_").replace("/", "") + ".log")

    def start(self, name: str, cmd: list[str]) -> subprocess.Popen[bytes]:
        with open(self._log(name), "wb") as log:  # the child keeps its own descriptor
            proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True,
                                    cwd=Path(__file__).resolve().parents[1])
        self._procs[name] = proc
        return proc

    def output(self, name: str) -> str:
        try:
            return self._log(name).read_text(errors="replace")
        except OSError:
            return ""

    def tail(self, name: str, lines: int = 25) -> str:
        return f"--- {name} ---\n" + "\n".join(self.output(name).splitlines()[-lines:])

    def result(self, name: str) -> dict[str, Any]:
        """The JSON object on the last line of a stopped process's output ({} if none)."""
        for line in reversed(self.output(name).splitlines()):
            if line.startswith("{"):
                try:
                    got = json.loads(line)
                except ValueError:
                    break
                return got if isinstance(got, dict) else {}
        return {}

    def check_alive(self) -> None:
        """Raise, with its output, if a started process has exited."""
        for name, proc in self._procs.items():
            if proc.poll() is not None:
                raise RuntimeError(f"{name} exited with {proc.returncode}:\n{self.tail(name)}")

    def cpu_by_role(self) -> dict[str, float]:
        """CPU time [s] used so far by every started process and its descendants, summed
        per :func:`role_of` (a ``tsla up`` process is ``tsla up``: its status line)."""
        out: dict[str, float] = {}
        for name, proc in self._procs.items():
            for pid in [proc.pid, *descendants(proc.pid)]:
                used = cpu_seconds(pid)
                if used is not None:
                    role = name if pid == proc.pid else role_of(pid, name)
                    out[role] = out.get(role, 0.0) + used
        return out

    def watch(self) -> None:
        """Note the descendants of every started process (to stop any they leave behind)."""
        for name, proc in self._procs.items():
            for pid, start in descendants(proc.pid).items():
                self._seen.setdefault(pid, (start, name))

    def stop_all(self) -> list[str]:
        """Stop every process, the last started first; return a line per kill."""
        if self._stopped:
            return []
        self._stopped = True
        self.watch()
        notes: list[str] = []
        for name, proc in reversed(list(self._procs.items())):
            if proc.poll() is not None:
                continue
            try:
                os.kill(proc.pid, signal.SIGINT)
                proc.wait(timeout=STOP_WAIT_S)
            except ProcessLookupError:
                pass
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait(timeout=KILLED_WAIT_S)
                notes.append(f"killed {name} (pid {proc.pid}): still running "
                             f"{STOP_WAIT_S:g} s after SIGINT")
        left = self._left()
        end = time.monotonic() + KILLED_WAIT_S  # descendants may exit just after their parent
        while left and time.monotonic() < end:
            time.sleep(0.1)
            left = self._left()
        for pid, whose in left:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                continue
            notes.append(f"killed pid {pid}, started by {whose}: still running after it stopped")
        return notes

    def _left(self) -> list[tuple[int, str]]:
        """Descendants seen by :meth:`watch` that still run: (pid, whose)."""
        out = []
        for pid, (start, whose) in sorted(self._seen.items()):
            st = _stat(pid)
            if st is not None and st[1] == start:  # not gone, and not a reused pid
                out.append((pid, whose))
        return out
