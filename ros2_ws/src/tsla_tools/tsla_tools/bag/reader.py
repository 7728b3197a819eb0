"""Reader of rosbag2 MCAP bags (ours, or ``ros2 bag record -s mcap``), robust to truncation.

The file is read sequentially (file order, which is receive order for bags this package
records) with the ``mcap`` stream reader and chunk CRC checks. A file cut short or
damaged is read up to its last complete, valid chunk: :meth:`BagReader.messages` then
stops without raising and sets ``truncated`` and ``error``.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, Header, McapRecord, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from tsla_msgs_py import msgdefs
from tsla_msgs_py.formats import YamlMapping
from tsla_tools import yamlio
from tsla_tools.bag.metadata import BagMetadata, read_metadata
from tsla_tools.errors import BagError, UndecodableMessageError, YamlError


def _decompression_errors() -> tuple[type[BaseException], ...]:
    """The errors of the chunk decompressors mcap uses (zstd's is no ``ValueError``)."""
    out: list[type[BaseException]] = []
    try:
        import zstandard

        out.append(zstandard.ZstdError)
    except ImportError:  # pragma: no cover - mcap depends on it
        pass
    return tuple(out)


# What a damaged or cut file can raise inside the mcap library (never let it escape).
_READ_ERRORS: tuple[type[BaseException], ...] = (
    McapError, ValueError, EOFError, OSError, struct.error, MemoryError, KeyError, IndexError,
    TypeError, AttributeError, RuntimeError, *_decompression_errors())


class BagMessage:
    """One recorded message. ``msg`` is deserialized on first access."""

    __slots__ = ("_msg", "data", "log_time_ns", "publish_time_ns", "topic", "type")

    def __init__(self, topic: str, type_name: str, data: bytes, log_time_ns: int,
                 publish_time_ns: int) -> None:
        self.topic = topic
        self.type = type_name
        self.data = data
        self.log_time_ns = log_time_ns
        self.publish_time_ns = publish_time_ns
        self._msg: object = None

    @property
    def msg(self) -> Any:  # a ROS message class: generated Python without types
        """The message deserialized with ``rclpy.serialization.deserialize_message``."""
        if self._msg is None:
            from rclpy.serialization import deserialize_message

            try:
                self._msg = deserialize_message(self.data, msgdefs.message_class(self.type))
            except Exception as exc:  # rclpy's RMWError, a missing type, a cut buffer
                raise UndecodableMessageError(
                    f"a message on {self.topic} logged at {self.log_time_ns} ns does not "
                    f"decode as {self.type} ({len(self.data)} bytes): "
                    f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
                ) from exc
        return self._msg

    def __repr__(self) -> str:
        return (f"BagMessage(topic={self.topic!r}, type={self.type!r}, "
                f"log_time_ns={self.log_time_ns}, {len(self.data)} bytes)")


@dataclass
class TopicInfo:
    """A recorded topic: name, type, offered QoS (rosbag2 dicts), type hash, count."""

    name: str
    type: str
    qos_profiles: list[YamlMapping] = field(default_factory=list)
    type_hash: str = ""
    message_count: int = 0


def parse_qos(text: object) -> list[YamlMapping]:
    """``offered_qos_profiles`` (YAML string or list) -> list of rosbag2 QoS dicts."""
    if not text:
        return []
    try:
        items = yamlio.loads(text, "offered_qos_profiles") if isinstance(text, str) else text
    except YamlError:
        return []
    return [dict(i) for i in items if isinstance(i, dict)] if isinstance(items, list) else []


def _topic_filter(topics: Iterable[str] | None) -> set[str] | None:
    if topics is None:
        return None
    names = [t for t in ([topics] if isinstance(topics, str) else topics) if t]
    if not names:
        return None
    return {t if t.startswith("/") else "/" + t for t in names}


MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The first 8 bytes of every MCAP file."""


def _check_magic(path: Path) -> None:
    """Refuse a file that is not MCAP at all (text, zeros, another format): it is not a
    truncated bag. A file shorter than the magic that starts like it is (a recording cut
    right after it began) is left to the reader, which calls it truncated."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise BagError(f"{path} cannot be read: {exc.strerror or exc}") from None
    if head != MCAP_MAGIC[:len(head)] or (not head and path.stat().st_size > 0):
        raise BagError(f"{path} is not an MCAP file (it starts with {head!r}, not the MCAP "
                       f"magic {MCAP_MAGIC!r}): give a rosbag2 bag recorded with the mcap "
                       "storage, or its .mcap file")


class BagReader:
    """Reads a bag directory (``metadata.yaml`` + ``.mcap``) or a single ``.mcap`` file.

    Attributes (updated while reading): ``truncated`` (the file ended before its footer
    or a record was damaged), ``error`` (what happened, or None), ``messages_read``.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.metadata: BagMetadata | None = None
        if self.path.is_dir():
            self.metadata = read_metadata(self.path)  # checked: files stay inside the bag
            files: list[Path] = []
            if self.metadata is not None:
                files = [self.path / p for p in self.metadata.relative_file_paths]
                files = [f for f in files if f.is_file()]
            if not files:
                files = sorted(self.path.glob("*.mcap"))
            if not files:
                raise BagError(f"{self.path} holds no .mcap file; is it a bag directory?")
            self.files = files
        elif self.path.is_file():
            self.files = [self.path]
        elif self.path.exists():  # a device, a pipe, a socket: there, but no file
            raise BagError(f"bag {self.path} is not a regular file or a directory; give a "
                           "bag directory or .mcap file")
        else:
            raise BagError(f"bag {self.path} does not exist; give a bag directory or .mcap file")
        for f in self.files:
            _check_magic(f)
        self.truncated = False
        self.error: str | None = None
        self.messages_read = 0
        self.complete_files = 0
        self.library = ""
        self.profile = ""
        self.chunk_compression: set[str] = set()
        self._channels: dict[tuple[int, int], TopicInfo] = {}

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Nothing stays open between calls; kept for the context-manager protocol."""

    @property
    def size_bytes(self) -> int:
        return sum(f.stat().st_size for f in self.files if f.exists())

    # -- reading ---------------------------------------------------------------------------
    def _records(self, index: int, path: Path) -> Iterator[McapRecord]:
        """Records of one file; on truncation/corruption sets the flags and stops."""
        schemas: dict[int, Schema] = {}
        chunk = (0, "")  # chunks seen; the compression of the one being decoded, else ""
        try:
            size = path.stat().st_size
            with open(path, "rb") as fh:
                reader = StreamReader(fh, emit_chunks=True, validate_crcs=True,
                                      record_size_limit=max(size, 1024))
                footer = False
                for outer in reader.records:
                    inner: list[McapRecord] = [outer]
                    if isinstance(outer, Chunk):
                        chunk = (chunk[0] + 1, outer.compression or "none")
                        self.chunk_compression.add(chunk[1])
                        # the whole chunk is decoded (and CRC-checked) before any of it is used
                        inner = breakup_chunk(outer, validate_crc=True)
                        chunk = (chunk[0], "")
                    for record in inner:
                        if isinstance(record, Schema):
                            schemas[record.id] = record
                        elif isinstance(record, Channel):
                            schema = schemas.get(record.schema_id)
                            self._channels[(index, record.id)] = TopicInfo(
                                name=record.topic, type=schema.name if schema else "",
                                qos_profiles=parse_qos(
                                    record.metadata.get("offered_qos_profiles")),
                                type_hash=record.metadata.get("topic_type_hash", ""))
                        elif isinstance(record, Footer):
                            footer = True
                        elif isinstance(record, Header):
                            self.profile = record.profile
                            self.library = record.library
                        yield record
                if footer:
                    self.complete_files += 1
                else:  # pragma: no cover - StreamReader stops only at a footer
                    self._mark(path, "ended before its footer")
        except _READ_ERRORS as exc:
            detail = str(exc) or exc.__class__.__name__
            if isinstance(exc, (EOFError, struct.error)) or type(exc).__name__ == "EndOfFile":
                detail = "file ends in the middle of a record (recording was interrupted?)"
            elif chunk[1]:
                detail = f"chunk {chunk[0]} ({chunk[1]}) is damaged: {detail}"
            self._mark(path, detail)

    def _mark(self, path: Path, detail: str) -> None:
        self.truncated = True
        msg = (f"{path.name}: {detail}; read {self.messages_read} messages up to the last "
               "complete chunk")
        self.error = msg if self.error is None else f"{self.error}; {msg}"

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Messages in file order. ``topics``: names with or without the leading ``/``."""
        wanted = _topic_filter(topics)
        self.truncated = False
        self.error = None
        self.messages_read = 0
        self.complete_files = 0
        for index, path in enumerate(self.files):
            for record in self._records(index, path):
                if not isinstance(record, Message):
                    continue
                info = self._channels.get((index, record.channel_id))
                if info is None:
                    continue
                if wanted is not None and info.name not in wanted:
                    continue
                self.messages_read += 1
                yield BagMessage(info.name, info.type, bytes(record.data), int(record.log_time),
                                 int(record.publish_time))

    def seen_topics(self) -> list[TopicInfo]:
        """Channels met by the last read (no counts), in file order."""
        return list(self._channels.values())

    def topics(self) -> dict[str, TopicInfo]:
        """Recorded topics (name -> TopicInfo with message counts), from a full scan."""
        counts: dict[str, int] = {}
        for m in self.messages():
            counts[m.topic] = counts.get(m.topic, 0) + 1
        out: dict[str, TopicInfo] = {}
        for info in self._channels.values():
            if info.name not in out:
                out[info.name] = TopicInfo(info.name, info.type, list(info.qos_profiles),
                                           info.type_hash, counts.get(info.name, 0))
        return out
