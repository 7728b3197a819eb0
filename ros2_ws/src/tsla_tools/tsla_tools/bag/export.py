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
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from tsla_tools.bag.reader import BagReader
from tsla_tools.errors import BagError, UndecodableMessageError


def flatten(msg: object, prefix: str = "") -> Iterator[tuple[str, object]]:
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
    items: list[object] | None = None
    if isinstance(msg, Iterable):
        try:
            items = list(msg)
        except TypeError:  # a 0-d array: iterable in type only
            items = None
    if items is None:
        value = msg.item() if hasattr(msg, "item") else msg  # numpy scalars -> Python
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
    skipped : dict
        Topic -> messages that do not decode as their channel's type (not exported).
    first_skip : str or None
        Why the first of them was skipped.
    """

    files: dict[str, str]
    rows: dict[str, int]
    truncated: bool
    error: str | None
    skipped: dict[str, int] = field(default_factory=dict)
    first_skip: str | None = None


def export_csv(path: str | os.PathLike[str], out_dir: str | os.PathLike[str],
               topics: Iterable[str] | None = None, overwrite: bool = False) -> CsvExport:
    """Write one CSV per topic into ``out_dir``; returns the files, their rows, the status.

    Nothing is written when a requested topic is not in the bag, or when a CSV file it
    would write exists already and ``overwrite`` is false.

    Raises
    ------
    BagError
        The bag cannot be read, ``out_dir`` is a file, a topic is not in the bag (the
        message names it and lists the bag's topics), or a file would be replaced.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise BagError(f"--csv {out} exists and is not a directory; give a directory")
    reader = BagReader(path)  # refuses a bad bag before anything is created
    available = reader.topics()
    wanted = list(dict.fromkeys(topics)) if topics is not None else list(available)
    missing = [t for t in wanted if t not in available]
    if missing:
        commas = [t for t in missing if "," in t]
        hint = (f" (--topics takes names separated by spaces: --topics "
                f"{' '.join(p for p in commas[0].split(',') if p)})" if commas else "")
        raise BagError(f"{path}: no topic {', '.join(missing)} in this bag; "
                       f"its topics: {', '.join(available) or '(none)'}{hint}")
    existing = [str(out / csv_name(t)) for t in wanted if (out / csv_name(t)).exists()]
    if existing and not overwrite:
        raise BagError(f"{', '.join(existing)} already exists: give --overwrite to replace "
                       "it, or another --csv directory")
    out.mkdir(parents=True, exist_ok=True)
    # pass 1: the columns of each topic (union, in first-seen order)
    columns: dict[str, dict[str, None]] = {}
    skipped: dict[str, int] = {}
    first_skip: str | None = None
    for m in reader.messages(topics):
        cols = columns.setdefault(m.topic, {})
        try:
            fields = list(flatten(m.msg))
        except UndecodableMessageError as exc:
            skipped[m.topic] = skipped.get(m.topic, 0) + 1
            first_skip = first_skip or str(exc)
            continue
        for key, _ in fields:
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
            row: dict[str, object] = {"log_time_ns": m.log_time_ns,
                                      "publish_time_ns": m.publish_time_ns}
            try:
                row.update(flatten(m.msg))
            except UndecodableMessageError:
                continue  # counted in the first pass
            writers[m.topic].writerow(row)
            rows[m.topic] += 1
    finally:
        for handle in files.values():
            handle.close()
    return CsvExport(files={t: str(out / csv_name(t)) for t in columns}, rows=rows,
                     truncated=reader.truncated, error=reader.error, skipped=skipped,
                     first_skip=first_skip)
