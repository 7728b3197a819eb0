"""Training data: teacher commands paired with the states they were computed from.

*Bags* (:func:`load_bags`): each teacher command (``controllers/<teacher>/cmd_force``,
``geometry_msgs/WrenchStamped``, ``wrench.force.x``) is paired with the ``joint_states``
sample whose ``header.stamp`` equals the command's ``header.stamp`` (the sample it was
computed from). Inputs are the deviation state ``[x, xdot, phi, phidot]``
(``phi = theta - pi`` wrapped, :func:`tsla_plant.dynamics.to_deviation`); the target is
the commanded force (N). Pairing is done per bag (stamps restart in each run). Commands
or states with no partner, duplicate stamps and malformed messages are counted and
skipped. A truncated bag is read up to its last valid chunk; the count of messages and
pairs recovered is reported, and training goes on if there are enough pairs.

*CSV* (:func:`load_csv`): a header row, then one sample per row; the last column is the
target, the others the inputs (named by the header).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Iterable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from tsla_msgs_py.formats import JsonObject
from tsla_msgs_py.types import FloatArray
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.errors import TrainDataError

STATE_INPUTS = ("x", "xdot", "phi", "phidot")
"""Input names of a model trained from bags (the deviation state)."""


class _Message(Protocol):
    @property
    def topic(self) -> str: ...
    @property
    def msg(self) -> object: ...


class _Reader(Protocol):
    truncated: bool
    error: str | None
    messages_read: int

    def messages(self, topics: Sequence[str] | None = None) -> Iterable[_Message]: ...


ReaderFactory = Callable[[str], AbstractContextManager[_Reader]]
"""``factory(path)`` -> a context manager with the :class:`tsla_tools.bag.reader.BagReader`
API (``messages()``, ``truncated``, ``error``, ``messages_read``)."""


@dataclass(frozen=True)
class SourceStats:
    """What one source (a bag or a CSV file) gave.

    ``samples`` are the usable (input, target) pairs; for a bag also the messages read
    and seen per topic, the duplicate-stamp and malformed (or non-finite) ones skipped,
    and whether it was cut short (``truncated``, with the reader's ``error``).
    """

    path: str
    kind: str  # "bag" or "csv"
    samples: int
    messages_read: int = 0
    joint_states: int = 0
    commands: int = 0
    duplicates: int = 0
    rejected: int = 0
    truncated: bool = False
    error: str | None = None

    def to_dict(self) -> JsonObject:
        return {"path": self.path, "kind": self.kind, "samples": self.samples,
                "messages_read": self.messages_read, "joint_states": self.joint_states,
                "commands": self.commands, "duplicates": self.duplicates,
                "rejected": self.rejected, "truncated": self.truncated, "error": self.error}

    @classmethod
    def read(cls, f: Fields) -> SourceStats:
        out = cls(path=f.str_("path"), kind=f.str_("kind"), samples=f.int_("samples"),
                  messages_read=f.int_("messages_read"), joint_states=f.int_("joint_states"),
                  commands=f.int_("commands"), duplicates=f.int_("duplicates"),
                  rejected=f.int_("rejected"), truncated=f.bool_("truncated"),
                  error=f.opt_str("error"))
        f.done()
        return out


@dataclass(frozen=True)
class Dataset:
    """Samples for training: inputs ``X (N, n)``, targets ``y (N,)`` and provenance."""

    X: FloatArray
    y: FloatArray
    input_names: tuple[str, ...]
    output_name: str
    sources: tuple[SourceStats, ...]
    kind: str  # "bag" or "csv"
    notes: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.X.shape[0])

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(s.path for s in self.sources)


def load_bags(paths: Sequence[str | os.PathLike[str]], teacher: str = "lqr",
              reader_factory: ReaderFactory | None = None) -> Dataset:
    """Pair teacher commands with the joint states they were computed from (module doc).

    Parameters
    ----------
    paths : bag directories or ``.mcap`` files
    teacher : controller whose commands are the targets (``controllers/<teacher>/cmd_force``)
    reader_factory : callable, optional
        Default :class:`tsla_tools.bag.reader.BagReader`.
    """
    from tsla_msgs_py.convert import joint_state_to_state, wrench_to_force
    from tsla_msgs_py.topics import JOINT_STATES, controller_cmd_topic
    from tsla_plant.dynamics import to_deviation

    factory: ReaderFactory
    if reader_factory is None:
        from tsla_tools.bag.reader import BagReader

        factory = BagReader
    else:
        factory = reader_factory
    if not teacher or "/" in teacher:
        raise TrainDataError(f"--teacher={teacher!r} is invalid: give a controller name such "
                             "as lqr")
    js_topic = "/" + JOINT_STATES
    cmd_topic = "/" + controller_cmd_topic(teacher)
    X_parts: list[FloatArray] = []
    y_parts: list[FloatArray] = []
    notes: list[str] = []
    stats: list[SourceStats] = []
    for path in paths:
        states: dict[int, FloatArray] = {}
        cmds: dict[int, float] = {}
        n_js = n_cmd = dup = bad = 0
        with factory(str(path)) as reader:
            for m in reader.messages(topics=[js_topic, cmd_topic]):
                topic = "/" + str(m.topic).lstrip("/")
                try:
                    if topic == js_topic:
                        n_js += 1
                        state, _effort, stamp = joint_state_to_state(m.msg)
                        if stamp in states:
                            dup += 1
                            continue
                        states[stamp] = to_deviation(state)
                    elif topic == cmd_topic:
                        n_cmd += 1
                        force, stamp = wrench_to_force(m.msg)
                        if stamp in cmds:
                            dup += 1
                            continue
                        cmds[stamp] = force
                except (ValueError, TypeError, AttributeError, IndexError):
                    bad += 1
            truncated = bool(getattr(reader, "truncated", False))
            error = getattr(reader, "error", None)
            read = int(getattr(reader, "messages_read", n_js + n_cmd))
        stamps = sorted(set(states) & set(cmds))
        good = [s for s in stamps
                if np.all(np.isfinite(states[s])) and math.isfinite(cmds[s])]
        bad += len(stamps) - len(good)
        if good:
            X_parts.append(np.array([states[s] for s in good]))
            y_parts.append(np.array([cmds[s] for s in good]))
        stats.append(SourceStats(str(path), "bag", len(good), read, n_js, n_cmd, dup, bad,
                                 truncated, None if error is None else str(error)))
        if truncated:
            notes.append(f"{path}: bag is truncated ({error or 'cut short'}); read {read} "
                         f"messages, {len(good)} command/state pairs from it")
        if n_cmd == 0:
            notes.append(f"{path}: no messages on {cmd_topic}; was the {teacher!r} controller "
                         "running and recorded?")
        if dup or bad:
            notes.append(f"{path}: skipped {dup} duplicate-stamp and {bad} malformed or "
                         "non-finite messages")
    if not X_parts:
        raise TrainDataError(
            f"no command/state pairs in {', '.join(str(p) for p in paths)}: need messages on "
            f"{cmd_topic} whose header.stamp matches a {js_topic} sample; record both topics "
            f"(tsla record) with the {teacher!r} controller running")
    return Dataset(np.vstack(X_parts), np.concatenate(y_parts), STATE_INPUTS, "force",
                   tuple(stats), "bag", tuple(notes))


def load_csv(path: str | os.PathLike[str], max_bytes: int = 512 * 1024 * 1024) -> Dataset:
    """Read a CSV: header row, numeric rows, last column = target (module docstring)."""
    p = Path(path)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise TrainDataError(f"CSV file {str(p)!r} cannot be read: {exc.strerror or exc}") from None
    if size > max_bytes:
        raise TrainDataError(f"CSV file {str(p)!r} is {size} bytes, more than {max_bytes}")
    try:
        with open(p, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise TrainDataError(f"CSV file {str(p)!r} cannot be read: {exc}") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if len(rows) < 2:
        raise TrainDataError(f"CSV file {str(p)!r} needs a header row and at least one data row")
    header = [h.strip() for h in rows[0]]
    if len(header) < 2:
        raise TrainDataError(f"CSV file {str(p)!r}: the header {header} needs at least one input "
                             "column and the target (last) column")
    if all(_is_number(h) for h in header):
        raise TrainDataError(f"CSV file {str(p)!r}: the first row {header} is numeric; add a "
                             "header row naming the columns (last = target)")
    data = np.empty((len(rows) - 1, len(header)))
    for k, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise TrainDataError(f"{p}: line {k} has {len(row)} fields, the header "
                                 f"{len(header)}")
        for j, cell in enumerate(row):
            try:
                v = float(cell)
            except ValueError:
                raise TrainDataError(f"{p}: line {k}, column {header[j]!r}: {cell!r} is not a "
                                     "number") from None
            if not math.isfinite(v):
                raise TrainDataError(f"{p}: line {k}, column {header[j]!r}: {cell!r} is not "
                                     "finite")
            data[k - 2, j] = v
    return Dataset(data[:, :-1], data[:, -1], tuple(header[:-1]), header[-1],
                   (SourceStats(str(p), "csv", int(data.shape[0])),), "csv")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def sources_exist(paths: Iterable[str]) -> None:
    """Raise :class:`TrainDataError` for the first path that does not exist."""
    for p in paths:
        if not Path(p).exists():
            raise TrainDataError(f"{p!r} does not exist: give a bag directory, an .mcap file, "
                                 "or --csv FILE")
