"""``tsla bag info``: what ``ros2 bag info`` prints, computed by reading the bag itself.

The counts, start, end and duration come from a full read of the MCAP (so they are right
for a bag whose recorder was killed and that has no summary or metadata.yaml); for a
truncated bag the report says so and how much could be read.
"""

from __future__ import annotations

import os
from datetime import UTC, datetime
from typing import TypedDict

from tsla_tools.bag.reader import BagReader

NS_PER_S = 1_000_000_000


class TopicLine(TypedDict):
    """One topic and type of a bag, with the messages read on it."""

    name: str
    type: str
    count: int
    serialization_format: str


class BagInfo(TypedDict):
    """What :func:`bag_info` gives (``tsla bag info --json`` prints it as one object)."""

    path: str
    files: list[str]
    size_bytes: int
    storage_identifier: str
    ros_distro: str
    has_metadata_yaml: bool
    message_count: int
    start_ns: int | None
    end_ns: int | None
    duration_ns: int
    topics: list[TopicLine]
    compression: list[str]
    library: str
    truncated: bool
    error: str | None
    metadata_message_count: int | None


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """Summary of a bag directory or ``.mcap`` file (see :func:`format_info`)."""
    reader = BagReader(path)
    counts: dict[tuple[str, str], int] = {}  # by topic and type: a topic may carry two
    start: int | None = None
    end: int | None = None
    total = 0
    for m in reader.messages():
        key = (m.topic, m.type)
        counts[key] = counts.get(key, 0) + 1
        t = m.log_time_ns
        start = t if start is None else min(start, t)
        end = t if end is None else max(end, t)
        total += 1
    topics: list[TopicLine] = []
    seen: set[tuple[str, str]] = set()
    for info in reader.seen_topics():  # one line per topic and type, as ros2 bag info
        if (info.name, info.type) in seen:
            continue
        seen.add((info.name, info.type))
        topics.append({"name": info.name, "type": info.type,
                       "count": counts.get((info.name, info.type), 0),
                       "serialization_format": "cdr"})
    meta = reader.metadata
    return {
        "path": str(reader.path),
        "files": [f.name for f in reader.files],
        "size_bytes": reader.size_bytes,
        "storage_identifier": meta.storage_identifier if meta else "mcap",
        "ros_distro": meta.ros_distro if meta else "",
        "has_metadata_yaml": reader.metadata is not None,
        "message_count": total,
        "start_ns": start,
        "end_ns": end,
        "duration_ns": (end - start) if start is not None and end is not None else 0,
        "topics": topics,
        "compression": sorted(reader.chunk_compression) or ["none"],
        "library": reader.library,
        "truncated": reader.truncated,
        "error": reader.error,
        "metadata_message_count": meta.message_count if meta else None,
    }


def _size(n: int) -> str:
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.1f} {unit}" if unit != "B" else f"{n} B"
        value /= 1024
    return f"{n} B"


def _stamp(ns: int | None) -> str:
    if ns is None:
        return "-"
    dt = datetime.fromtimestamp(ns // NS_PER_S, tz=UTC)
    return f"{dt:%b %d %Y %H:%M:%S}.{ns % NS_PER_S:09d} UTC ({ns // NS_PER_S}.{ns % NS_PER_S:09d})"


def format_info(info: BagInfo) -> str:
    """The report as text, in the layout of ``ros2 bag info``."""
    lines = [
        f"Files:             {', '.join(info['files'])}",
        f"Bag size:          {_size(info['size_bytes'])}",
        f"Storage id:        {info['storage_identifier']}",
    ]
    if info["ros_distro"]:
        lines.append(f"ROS Distro:        {info['ros_distro']}")
    lines += [
        f"Duration:          {info['duration_ns'] / NS_PER_S:.9f}s",
        f"Start:             {_stamp(info['start_ns'])}",
        f"End:               {_stamp(info['end_ns'])}",
        f"Messages:          {info['message_count']}",
        f"Compression:       {', '.join(info['compression'])} (MCAP chunks)",
    ]
    topics = info["topics"]
    if topics:
        width = max(len(t["name"]) for t in topics)
        for i, t in enumerate(topics):
            head = "Topic information: " if i == 0 else " " * 19
            lines.append(f"{head}Topic: {t['name']:<{width}} | Type: {t['type']} | "
                         f"Count: {t['count']} | Serialization Format: {t['serialization_format']}")
    else:
        lines.append("Topic information: (none)")
    if info["truncated"]:
        lines.append(f"Status:            TRUNCATED: {info['error']}")
        lines.append(f"                   readable: {info['message_count']} messages, "
                     f"{info['duration_ns'] / NS_PER_S:.3f} s")
    else:
        lines.append("Status:            complete" + (
            "" if info["has_metadata_yaml"] else " (no metadata.yaml)"))
    return "\n".join(lines)
