"""metadata.yaml is checked before it is trusted: wrong shapes, paths outside the bag, alias bombs.

Every case gives one line on stderr naming metadata.yaml and the key, exit code 2 for
``tsla bag info`` and ``tsla bag export`` (and a non-zero exit for ``tsla metrics``, which
reports per bag), and no traceback; nothing outside the bag is opened.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bags import write_run_bag

from tsla_tools.bag import BagReader
from tsla_tools.cli import main as tsla
from tsla_tools.errors import BagError

BOMB = ("a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
        "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
        "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: [*e, *e, *e, *e, *e, *e, *e, *e, *e]\n")
CASES = {
    "integer": ("5\n", "rosbag2_bagfile_information"),
    "list": ("- 1\n- 2\n", "rosbag2_bagfile_information"),
    "paths_int": ("rosbag2_bagfile_information:\n  relative_file_paths: 5\n",
                  "relative_file_paths"),
    "paths_nested": ("rosbag2_bagfile_information:\n  relative_file_paths: [[a.mcap]]\n",
                     "relative_file_paths"),
    "traversal": ("rosbag2_bagfile_information:\n  relative_file_paths: "
                  "['../../../../etc/passwd']\n", "inside the bag directory"),
    "absolute": ("rosbag2_bagfile_information:\n  relative_file_paths: ['/etc/passwd']\n",
                 "inside the bag directory"),
    "bomb": (BOMB, "expands to more than"),
}


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    t = np.arange(50) * 0.01
    states = np.column_stack([0.01 * t, np.zeros(50), np.pi + 0.001 * t, np.zeros(50)])
    return write_run_bag(tmp_path / "run", t, states, np.zeros(50))


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_metadata_is_refused_with_one_line(case: str, bag: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    text, words = CASES[case]
    (bag / "metadata.yaml").write_text(text)
    with pytest.raises(BagError, match=r"metadata\.yaml"):
        BagReader(bag)
    for argv, code in ((["bag", "info", str(bag)], 2),
                       (["bag", "export", str(bag), "--csv", str(tmp_path / "csv")], 2),
                       (["metrics", str(bag)], None)):
        rc = tsla(argv)
        out = capsys.readouterr()
        lines = [ln for ln in (out.err + out.out).splitlines() if "metadata.yaml" in ln]
        assert lines, (argv, out)
        assert words in lines[0], (argv, lines)
        assert "Traceback" not in out.err + out.out
        assert rc == code if code is not None else rc != 0, (argv, rc)


def test_a_good_bag_with_metadata_still_reads(bag: Path) -> None:
    reader = BagReader(bag)
    assert reader.metadata is not None and reader.metadata.relative_file_paths
    assert sum(1 for _ in reader.messages()) == 50


def test_the_typed_metadata_record_round_trips_and_rosbags_reads_it(tmp_path: Path) -> None:
    """What the writer builds as a typed record is what metadata.yaml and the MCAP's
    rosbag2 record hold, field for field; the field names are rosbags' own, its reader
    opens the bag on them, and its QoS reader gives our profiles back unchanged."""
    import yaml
    from mcap.reader import make_reader
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import Reader as Rosbag2Reader
    from rosbags.rosbag2 import metadata as theirs

    from tsla_msgs_py.convert import force_to_wrench
    from tsla_msgs_py.qos import STATE_QOS
    from tsla_tools.bag import BagWriter
    from tsla_tools.bag import metadata as ours

    path = tmp_path / "typed"
    stamps = [1_000_000_000 + 5_000_000 * k for k in range(7)]  # 7 messages, 5 ms apart
    with BagWriter(path, compression="none") as writer:
        writer.add_topic("cmd_force", "geometry_msgs/msg/WrenchStamped", qos=STATE_QOS)
        for k, ns in enumerate(stamps):
            writer.write("/cmd_force", serialize_message(force_to_wrench(0.5 * k, ns)), ns)
    record = writer.bag_information()

    for mine, reference in ((ours.BagFileInformation, theirs.Metadata),
                            (ours.TopicMetadata, theirs.TopicMetadata),
                            (ours.TopicWithMessageCount, theirs.TopicWithMessageCount),
                            (ours.FileInformation, theirs.FileInformation),
                            (ours.Duration, theirs.Duration),
                            (ours.StartingTime, theirs.StartingTime)):
        assert set(mine.__annotations__) == set(reference.__annotations__), mine.__name__

    assert record["message_count"] == 7
    assert record["starting_time"] == {"nanoseconds_since_epoch": stamps[0]}
    assert record["duration"] == {"nanoseconds": stamps[-1] - stamps[0]}
    assert record["relative_file_paths"] == ["typed_0.mcap"]
    assert record["files"][0]["message_count"] == 7

    on_disk = yaml.safe_load((path / ours.METADATA_FILE).read_text())
    assert on_disk == {ours.TOP_KEY: record}
    with open(path / "typed_0.mcap", "rb") as fh:
        embedded = [m for m in make_reader(fh).iter_metadata() if m.name == "rosbag2"]
    assert yaml.safe_load(embedded[0].metadata["serialized_metadata"]) == record

    profiles = record["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"]
    assert theirs.dump_qos_v9(theirs.parse_qos(profiles)) == profiles
    assert profiles[0]["depth"] == STATE_QOS.depth and profiles[0]["reliability"] == "reliable"

    with Rosbag2Reader(path) as r2:
        assert r2.message_count == 7
        assert r2.start_time == stamps[0]
        assert r2.duration == stamps[-1] - stamps[0] + 1  # rosbags counts the end inclusive
        assert {c.topic: c.msgtype for c in r2.connections} == {
            "/cmd_force": "geometry_msgs/msg/WrenchStamped"}
    back = ours.read_metadata(path)
    assert back is not None
    assert (back.version, back.storage_identifier, back.relative_file_paths,
            back.message_count) == (9, "mcap", ("typed_0.mcap",), 7)
