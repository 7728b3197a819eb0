"""rosbag2-compatible MCAP bag writer.

What it writes (the layout of ``ros2 bag record -s mcap`` on Jazzy, rosbag2 metadata
version 9):

- ``<dir>/<dir-name>_0.mcap``: header profile ``ros2``; one schema per type (encoding
  ``ros2msg``, name ``pkg/msg/Type``, the full dependency text of :mod:`.msgdefs`); one
  channel per topic (message encoding ``cdr``, metadata ``offered_qos_profiles`` = the
  YAML list rosbag2's ``serialize_rclcpp_qos_vector`` dumps, and ``topic_type_hash``);
  messages with ``log_time`` = receive time and ``publish_time`` = send time (integer ns);
  at close a ``rosbag2`` metadata record whose ``serialized_metadata`` is the bag
  information YAML (what rosbag2's ``update_metadata`` writes), then the summary and footer.
- ``<dir>/metadata.yaml``: ``rosbag2_bagfile_information`` (version 9).

Crash safety: messages go into chunks that are closed and handed to the OS when they
reach ``chunk_size`` bytes or are ``chunk_period`` seconds old (on the next
:meth:`BagWriter.write` or :meth:`BagWriter.flush_if_due`). A writer killed hard leaves
an MCAP without summary that :class:`~tsla_tools.bag.reader.BagReader` (and the
``mcap``/``rosbags`` stream readers) read up to the last complete chunk.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, TypeAlias, cast

import yaml
from mcap.writer import CompressionType, Writer

from tsla_msgs_py import msgdefs
from tsla_tools.bag.metadata import (
    METADATA_FILE,
    BagFileInformation,
    MetadataDocument,
    QosProfile,
    QosTime,
)
from tsla_tools.errors import BagError, UsageError

METADATA_VERSION = 9
STORAGE_ID = "mcap"
COMPRESSIONS = ("zstd", "none")
DEFAULT_CHUNK_SIZE = 256 * 1024
DEFAULT_CHUNK_PERIOD = 1.0
LIBRARY = "tsla_tools.bag (mcap-python)"
NS_PER_S = 1_000_000_000
INFINITE_NS = 9_223_372_036_854_775_807  # RMW_DURATION_INFINITE


class OfferedQos(Protocol):
    """What the writer reads of an rclpy ``QoSProfile``: the policies (enums with a
    ``name``), the depth, the durations (rclpy ``Duration``s with ``nanoseconds``)."""

    @property
    def history(self) -> object: ...
    @property
    def depth(self) -> int: ...
    @property
    def reliability(self) -> object: ...
    @property
    def durability(self) -> object: ...
    @property
    def deadline(self) -> object: ...
    @property
    def lifespan(self) -> object: ...
    @property
    def liveliness(self) -> object: ...
    @property
    def liveliness_lease_duration(self) -> object: ...
    @property
    def avoid_ros_namespace_conventions(self) -> object: ...


QosGiven: TypeAlias = "OfferedQos | Mapping[str, object]"
"""A publisher's offered QoS: an rclpy ``QoSProfile``, or a rosbag2 QoS mapping (written as
given)."""


def _duration(ns: int | float) -> QosTime:
    sec, nsec = divmod(int(ns), NS_PER_S)
    return {"sec": sec, "nsec": nsec}


def _policy_name(value: object) -> str:
    name = getattr(value, "name", None)
    if name is None:
        return str(value).lower()
    return str(name).lower()


def qos_to_dict(profile: QosGiven) -> QosProfile:
    """An rclpy ``QoSProfile`` (or an already-serialized dict) -> rosbag2's v9 QoS mapping."""
    if isinstance(profile, Mapping):
        return cast(QosProfile, dict(profile))  # the caller's rosbag2 mapping, as given

    def ns(d: object) -> int:
        value = getattr(d, "nanoseconds", d) or 0
        if not isinstance(value, (int, float)):
            raise UsageError(f"QoS duration {d!r} is neither an rclpy Duration nor a number of "
                             "nanoseconds; give a QoSProfile or a rosbag2 QoS mapping")
        return int(value)

    return {
        "history": _policy_name(profile.history),
        "depth": int(profile.depth),
        "reliability": _policy_name(profile.reliability),
        "durability": _policy_name(profile.durability),
        "deadline": _duration(ns(profile.deadline)),
        "lifespan": _duration(ns(profile.lifespan)),
        "liveliness": _policy_name(profile.liveliness),
        "liveliness_lease_duration": _duration(ns(profile.liveliness_lease_duration)),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def qos_yaml(profiles: Iterable[QosProfile]) -> str:
    """The ``offered_qos_profiles`` channel-metadata string (a YAML block list)."""
    items = [dict(p) for p in profiles]
    if not items:
        return ""
    return yaml.safe_dump(items, sort_keys=False, default_flow_style=False).rstrip("\n")


class _IndentDumper(yaml.SafeDumper):
    """Indents block sequences under their key, like yaml-cpp (rosbag2's emitter)."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)


def dump_yaml(data: MetadataDocument | BagFileInformation) -> str:
    return yaml.dump(data, Dumper=_IndentDumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True)


def normalize_topic(name: str) -> str:
    """Fully-qualified topic name (leading ``/``)."""
    name = name.strip()
    if not name or name == "/":
        raise UsageError(f"topic name {name!r} is empty")
    return name if name.startswith("/") else "/" + name


def existing_bag_files(directory: Path) -> list[Path]:
    """Files that mark ``directory`` as already holding a bag."""
    if not directory.is_dir():
        return []
    found = sorted(directory.glob("*.mcap"))
    if (directory / "metadata.yaml").exists():
        found.insert(0, directory / "metadata.yaml")
    return found


@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    qos: list[QosProfile]
    type_hash: str
    count: int = 0


@dataclass
class _Stats:
    count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    chunks: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)


class BagWriter:
    """Writes one rosbag2-compatible MCAP bag directory.

    Parameters
    ----------
    directory
        Bag directory to create. Refused if it already holds ``metadata.yaml`` or an
        ``.mcap`` file (a bag is never overwritten).
    compression
        Chunk compression, ``"zstd"`` (default) or ``"none"``.
    chunk_size
        Uncompressed bytes after which a chunk is closed and flushed to the OS.
    chunk_period
        Seconds after which a non-empty chunk is closed and flushed.
    """

    def __init__(self, directory: str | os.PathLike[str], compression: str = "zstd",
                 chunk_size: int = DEFAULT_CHUNK_SIZE,
                 chunk_period: float = DEFAULT_CHUNK_PERIOD) -> None:
        if compression not in COMPRESSIONS:
            raise UsageError(f"compression={compression!r} is invalid: use one of {COMPRESSIONS}")
        if int(chunk_size) < 1:
            raise UsageError(f"chunk_size={chunk_size!r} must be a positive number of bytes")
        if not float(chunk_period) > 0:
            raise UsageError(f"chunk_period={chunk_period!r} must be > 0 s")
        self.directory = Path(directory)
        if self.directory.exists() and not self.directory.is_dir():
            raise BagError(f"bag path {self.directory} exists and is not a directory; "
                           "choose a new directory name")
        existing = existing_bag_files(self.directory)
        if existing:
            raise BagError(f"{self.directory} already holds a bag ({existing[0].name}); "
                           "choose a new directory or remove the old bag first")
        self.directory.mkdir(parents=True, exist_ok=True)
        name = self.directory.resolve().name or "bag"
        self.relative_path = f"{name}_0.mcap"
        self.path = self.directory / self.relative_path
        try:
            self._file = open(self.path, "xb")  # never overwrite
        except FileExistsError:
            raise BagError(f"{self.path} already exists; choose a new bag directory") from None
        self.compression = compression
        self._chunk_size = int(chunk_size)
        self._chunk_period = float(chunk_period)
        self._mcap = Writer(
            self._file, chunk_size=1 << 62,  # chunks are closed by this class's policy
            compression=CompressionType.ZSTD if compression == "zstd" else CompressionType.NONE,
            enable_crcs=True)
        self._mcap.start(profile="ros2", library=LIBRARY)
        self._file.flush()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._stats = _Stats()
        self._pending_bytes = 0
        self._pending_since: float | None = None
        self._lock = threading.Lock()
        self.closed = False

    # -- topics and messages -------------------------------------------------------------
    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> type of the topics added so far."""
        return {t.name: t.type for t in self._topics.values()}

    @property
    def message_count(self) -> int:
        return self._stats.count

    def add_topic(self, name: str, type_name: str,
                  qos: QosGiven | list[QosGiven] | tuple[QosGiven, ...] | None = None,
                  type_hash: str | None = None) -> None:
        """Declare a topic (idempotent). ``qos``: the publishers' offered profiles
        (rclpy ``QoSProfile`` objects or rosbag2 QoS dicts; one or a list)."""
        topic = normalize_topic(name)
        full_type = msgdefs.normalize_type(type_name)
        with self._lock:
            self._check_open()
            if topic in self._topics:
                if self._topics[topic].type != full_type:
                    raise BagError(f"topic {topic} is already recorded as "
                                   f"{self._topics[topic].type}, not {full_type}")
                return
            if qos is None:
                profiles: list[QosProfile] = []
            elif isinstance(qos, (list, tuple)):
                profiles = [qos_to_dict(p) for p in qos]
            else:
                profiles = [qos_to_dict(qos)]
            digest = type_hash if type_hash is not None else msgdefs.type_hash(full_type)
            if full_type not in self._schemas:
                text = msgdefs.full_text(full_type)
                self._schemas[full_type] = self._mcap.register_schema(
                    name=full_type, encoding="ros2msg", data=text.encode("utf-8"))
            channel_id = self._mcap.register_channel(
                topic=topic, message_encoding="cdr", schema_id=self._schemas[full_type],
                metadata={"offered_qos_profiles": qos_yaml(profiles),
                          "topic_type_hash": digest})
            self._topics[topic] = _Topic(topic, full_type, channel_id, profiles, digest)

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one CDR-serialized message. ``log_time_ns``: receive time;
        ``publish_time_ns``: send time (defaults to the receive time)."""
        name = topic if topic.startswith("/") else "/" + topic
        with self._lock:
            self._check_open()
            info = self._topics.get(name)
            if info is None:
                raise BagError(f"topic {name} was not added; call add_topic() first")
            log_ns = int(log_time_ns)
            pub_ns = log_ns if publish_time_ns is None else int(publish_time_ns)
            if log_ns < 0 or pub_ns < 0:
                raise BagError(f"negative timestamp on {name}: log={log_ns}, publish={pub_ns}")
            self._mcap.add_message(channel_id=info.channel_id, log_time=log_ns,
                                   data=bytes(data), publish_time=pub_ns, sequence=info.count)
            info.count += 1
            st = self._stats
            st.count += 1
            st.start_ns = log_ns if st.start_ns is None else min(st.start_ns, log_ns)
            st.end_ns = log_ns if st.end_ns is None else max(st.end_ns, log_ns)
            self._pending_bytes += len(data) + 31 + len(name)
            if self._pending_since is None:
                self._pending_since = time.monotonic()
            if self._pending_bytes >= self._chunk_size:
                self._flush_locked()
            elif time.monotonic() - self._pending_since >= self._chunk_period:
                self._flush_locked()

    def flush(self) -> None:
        """Close the current chunk and hand everything written so far to the OS."""
        with self._lock:
            if not self.closed:
                self._flush_locked()

    def flush_if_due(self) -> bool:
        """Flush if the open chunk is older than ``chunk_period``; True if it flushed."""
        with self._lock:
            if (self.closed or self._pending_since is None
                    or time.monotonic() - self._pending_since < self._chunk_period):
                return False
            self._flush_locked()
            return True

    def _flush_locked(self) -> None:
        if self._pending_since is not None:
            self._stats.chunks += 1
        self._mcap.flush()  # finalizes the chunk (if it holds messages) and flushes the file
        self._pending_bytes = 0
        self._pending_since = None

    def _check_open(self) -> None:
        if self.closed:
            raise BagError(f"bag {self.directory} is already closed")

    # -- metadata --------------------------------------------------------------------------
    def bag_information(self) -> BagFileInformation:
        """The ``rosbag2_bagfile_information`` mapping (rosbag2 metadata version 9)."""
        st = self._stats
        start = st.start_ns or 0
        duration = (st.end_ns - st.start_ns
                    if st.start_ns is not None and st.end_ns is not None else 0)
        return {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_ID,
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": st.count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos,
                                    "type_description_hash": t.type_hash},
                 "message_count": t.count}
                for t in self._topics.values()],
            "compression_format": "",  # rosbag2 file/message compression: not used; MCAP
            "compression_mode": "",    # chunk compression is internal to the storage
            "relative_file_paths": [self.relative_path],
            "files": [{"path": self.relative_path,
                       "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration},
                       "message_count": st.count}],
            "custom_data": None,
            "ros_distro": os.environ.get("ROS_DISTRO", "jazzy"),
        }

    def close(self) -> None:
        """Finish the MCAP (rosbag2 metadata record, summary, footer) and write metadata.yaml."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            info = self.bag_information()
            try:
                self._mcap.flush()
                self._mcap.add_metadata("rosbag2", {"serialized_metadata": dump_yaml(info)})
                self._mcap.finish()
            finally:
                self._file.close()
            document: MetadataDocument = {"rosbag2_bagfile_information": info}
            text = dump_yaml(document)
            tmp = self.directory / f".{METADATA_FILE}.tmp"
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, self.directory / METADATA_FILE)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
