"""A bag directory's ``metadata.yaml`` read as a typed record, refused when it is unsafe.

rosbag2 writes ``rosbag2_bagfile_information`` (version 9 on Jazzy) beside the storage
files. A reader trusts only what it checks: the file is read with the bounded YAML reader
(:mod:`tsla_tools.yamlio`), the top level must be that mapping, and every entry of
``relative_file_paths`` must be a relative path that stays inside the bag directory (a
metadata file cannot make a reader open ``../../etc/passwd``). Anything else is a
:class:`~tsla_tools.errors.BagError` that names the file and the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import TypedDict

from tsla_tools import yamlio
from tsla_tools.errors import BagError, YamlError

METADATA_FILE = "metadata.yaml"
TOP_KEY = "rosbag2_bagfile_information"


# What rosbag2 writes (version 9), with the field names and types ``rosbags`` gives them
# (``rosbags.rosbag2.metadata``): the writer builds these, the reader checks a file
# against what it uses of them.
class QosTime(TypedDict):
    """A QoS duration: seconds and nanoseconds (``RMW_DURATION_INFINITE`` when unset)."""

    sec: int
    nsec: int


class QosProfile(TypedDict):
    """One publisher's offered QoS, as rosbag2 writes it in ``offered_qos_profiles``.

    The policies are lower-case names (``keep_last``, ``reliable``, ``volatile``,
    ``automatic``); older rosbag2 versions wrote their integer values.
    """

    history: str | int
    depth: int
    reliability: str | int
    durability: str | int
    deadline: QosTime
    lifespan: QosTime
    liveliness: str | int
    liveliness_lease_duration: QosTime
    avoid_ros_namespace_conventions: bool


class Duration(TypedDict):
    """A span of bag time [ns]."""

    nanoseconds: int


class StartingTime(TypedDict):
    """A point of bag time [ns since the epoch]."""

    nanoseconds_since_epoch: int


class TopicMetadata(TypedDict):
    """A recorded topic: name, type, ``cdr``, the offered profiles, the type hash."""

    name: str
    type: str
    serialization_format: str
    offered_qos_profiles: list[QosProfile]
    type_description_hash: str


class TopicWithMessageCount(TypedDict):
    """A recorded topic and the messages recorded on it."""

    topic_metadata: TopicMetadata
    message_count: int


class FileInformation(TypedDict):
    """One storage file: its path (relative to the bag), start, duration and count."""

    path: str
    starting_time: StartingTime
    duration: Duration
    message_count: int


class BagFileInformation(TypedDict):
    """``rosbag2_bagfile_information``: the bag as a whole."""

    version: int
    storage_identifier: str
    duration: Duration
    starting_time: StartingTime
    message_count: int
    topics_with_message_count: list[TopicWithMessageCount]
    compression_format: str
    compression_mode: str
    relative_file_paths: list[str]
    files: list[FileInformation]
    custom_data: dict[str, str] | None
    ros_distro: str


class MetadataDocument(TypedDict):
    """The whole ``metadata.yaml``: one key, :data:`TOP_KEY`."""

    rosbag2_bagfile_information: BagFileInformation


@dataclass(frozen=True)
class BagMetadata:
    """What a reader uses of ``metadata.yaml``.

    Attributes
    ----------
    version : int or None
        rosbag2 metadata version.
    storage_identifier : str
        ``mcap`` for the bags this project reads.
    relative_file_paths : tuple of str
        The storage files, relative to the bag directory, checked to stay inside it.
    message_count : int or None
        The count rosbag2 wrote (a reader counts again).
    ros_distro : str
    """

    version: int | None
    storage_identifier: str
    relative_file_paths: tuple[str, ...]
    message_count: int | None
    ros_distro: str

    @classmethod
    def from_document(cls, doc: object, source: str, directory: Path) -> BagMetadata:
        """Check a parsed ``metadata.yaml`` document and build the record.

        Raises
        ------
        BagError
            Naming ``source`` and the offending key or value.
        """
        what = "remove or regenerate it (the .mcap files can be read without it)"
        if not isinstance(doc, Mapping) or not isinstance(doc.get(TOP_KEY), Mapping):
            raise BagError(f"{source}: expected a mapping with '{TOP_KEY}' at the top level, "
                           f"got {type(doc).__name__}; {what}")
        info = doc[TOP_KEY]
        paths = info.get("relative_file_paths", [])
        if not isinstance(paths, list) or not all(isinstance(p, str) for p in paths):
            shown = repr(paths) if len(repr(paths)) <= 80 else repr(paths)[:80] + "..."
            raise BagError(f"{source}: relative_file_paths must be a list of file names, "
                           f"got {shown}; {what}")
        root = directory.resolve()
        for name in paths:
            pure = PurePosixPath(name)
            target = (directory / name).resolve()
            if (not name or pure.is_absolute() or ".." in pure.parts
                    or not target.is_relative_to(root)):
                raise BagError(f"{source}: relative_file_paths names {name!r}, which is not a "
                               f"file inside the bag directory {directory} (a bag's files lie "
                               f"inside it); {what}")
        version = info.get("version")
        count = info.get("message_count")
        storage = info.get("storage_identifier", "mcap")
        distro = info.get("ros_distro", "")
        for key, value, kind in (("version", version, int), ("message_count", count, int),
                                 ("storage_identifier", storage, str),
                                 ("ros_distro", distro, str)):
            if value is not None and (not isinstance(value, kind) or isinstance(value, bool)):
                expected = "an integer" if kind is int else "a string"
                raise BagError(f"{source}: {key} must be {expected}, got {value!r}; {what}")
        return cls(version=version, storage_identifier=str(storage),
                   relative_file_paths=tuple(paths), message_count=count,
                   ros_distro=str(distro or ""))


def read_metadata(directory: Path) -> BagMetadata | None:
    """The checked ``metadata.yaml`` of a bag directory, or None if it has none.

    Raises
    ------
    BagError
        The file is unreadable, malformed, too large, or unsafe (see the module docstring).
    """
    path = directory / METADATA_FILE
    if not path.is_file():
        return None
    try:
        doc = yamlio.load(path, "bag metadata")
    except YamlError as exc:
        problem = str(exc).split("; ", 1)[0]  # the reader's own advice is about YAML files
        raise BagError(f"{problem}; remove or regenerate it (the .mcap files can be read "
                       "without it)") from None
    return BagMetadata.from_document(doc, f"bag metadata {path}", directory)
