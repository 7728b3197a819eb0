"""``tsla bag export --csv``: one CSV per topic with flattened field names.

Columns: ``log_time_ns``, ``publish_time_ns``, then every field of the message flattened
with dots for nested messages and indices for arrays (``header.stamp.sec``,
``name.0``, ``position.1``, ``wrench.force.x``). Variable-length arrays get as many
columns as their longest occurrence; shorter rows leave the rest empty. File names are
the topic without its leading slash, ``/`` replaced by ``__`` (``controllers__lqr__cmd_force.csv``).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from tsla_tools.bag.reader import BagReader
from tsla_tools.errors import BagError


def flatten(msg: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(dotted name, scalar) pairs of a ROS message, in field order."""
    fields = getattr(msg, "get_fields_and_field_types", None)
    if fields is not None:
        for name in fields():
            yield from flatten(getattr(msg, name), f"{prefix}{name}.")
        return
    if isinstance(msg, (bytes, bytearray)):
        for i, b in enumerate(msg):
            yield f"{prefix}{i}", b
        return
    if isinstance(msg, str):
        yield prefix[:-1], msg
        return
    try:
        items = list(msg)
    except TypeError:
        value = msg.item() if hasattr(msg, "item") else msg
        yield prefix[:-1], value
        return
    for i, item in enumerate(items):
        yield from flatten(item, f"{prefix}{i}.")


def csv_name(topic: str) -> str:
    return topic.strip("/").replace("/", "__") + ".csv"


@dataclass(frozen=True)
class CsvExport:
    """What :func:`export_csv` wrote.

    Attributes
    ----------
    files : dict
        Topic -> path of its CSV file.
    rows : dict
        Topic -> rows written.
    truncated : bool
        The bag ended early or was damaged (everything readable was exported).
    error : str or None
        What was wrong with the bag.
    """

    files: dict[str, str]
    rows: dict[str, int]
    truncated: bool
    error: str | None


def export_csv(path: str | os.PathLike[str], out_dir: str | os.PathLike[str],
               topics: Iterable[str] | None = None) -> CsvExport:
    """Write one CSV per topic into ``out_dir``; returns the files, their rows, the status."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise BagError(f"--csv {out} exists and is not a directory; give a directory")
    reader = BagReader(path)  # refuses a bad bag before anything is created
    out.mkdir(parents=True, exist_ok=True)
    # pass 1: the columns of each topic (union, in first-seen order)
    columns: dict[str, dict[str, None]] = {}
    for m in reader.messages(topics):
        cols = columns.setdefault(m.topic, {})
        for key, _ in flatten(m.msg):
            cols.setdefault(key, None)
    files: dict[str, IO[str]] = {}
    writers: dict[str, csv.DictWriter[str]] = {}
    rows: dict[str, int] = {}
    try:
        for topic, cols in columns.items():
            target = out / csv_name(topic)
            fh = open(target, "w", newline="", encoding="utf-8")
            files[topic] = fh
            w = csv.DictWriter(fh, fieldnames=["log_time_ns", "publish_time_ns", *cols],
                               restval="", extrasaction="ignore")
            w.writeheader()
            writers[topic] = w
            rows[topic] = 0
        for m in reader.messages(topics):
            row: dict[str, float | int | str] = {"log_time_ns": m.log_time_ns,
                                                 "publish_time_ns": m.publish_time_ns}
            row.update(flatten(m.msg))
            writers[m.topic].writerow(row)
            rows[m.topic] += 1
    finally:
        for handle in files.values():
            handle.close()
    return CsvExport(files={t: str(out / csv_name(t)) for t in columns}, rows=rows,
                     truncated=reader.truncated, error=reader.error)
