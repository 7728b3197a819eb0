"""Bag format: writer -> reader round trip, and the independent readers (rosbags, mcap).

Payloads for the independent readers are serialized with the ``rosbags`` type store
(exact CDR): ``rclpy.serialization.serialize_message`` in these wheels returns a few
trailing bytes past the CDR end, which strict readers reject (DDS delivers exact sizes).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_typestore

from tsla_msgs_py import msgdefs
from tsla_msgs_py.qos import STATE_QOS
from tsla_tools.bag import BagReader, BagWriter
from tsla_tools.cli.main import main as tsla
from tsla_tools.errors import BagError

TS = get_typestore(Stores.ROS2_JAZZY)
N = 120
T0 = 1_700_000_000_000_000_000
DT = 5_000_000  # 200 Hz


def _joint_state(i: int) -> bytes:
    Time = TS.types["builtin_interfaces/msg/Time"]
    Header = TS.types["std_msgs/msg/Header"]
    JointState = TS.types["sensor_msgs/msg/JointState"]
    import numpy as np

    msg = JointState(
        header=Header(stamp=Time(sec=1000 + i // 200, nanosec=(i % 200) * DT), frame_id=""),
        name=["cart", "pole"],
        position=np.array([0.001 * i, 3.14159 + 0.01 * i]),
        velocity=np.array([0.5 * i, -0.25 * i]),
        effort=np.array([1.5 * i, 0.0]))
    return bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def _wrench(i: int) -> bytes:
    Time = TS.types["builtin_interfaces/msg/Time"]
    Header = TS.types["std_msgs/msg/Header"]
    V = TS.types["geometry_msgs/msg/Vector3"]
    W = TS.types["geometry_msgs/msg/Wrench"]
    WS = TS.types["geometry_msgs/msg/WrenchStamped"]
    msg = WS(header=Header(stamp=Time(sec=1000 + i // 200, nanosec=(i % 200) * DT),
                           frame_id="cart"),
             wrench=W(force=V(x=-2.0 * i, y=0.0, z=0.0), torque=V(x=0.0, y=0.0, z=0.1 * i)))
    return bytes(TS.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped"))


def write_bag(path: Path, n: int = N, compression: str = "zstd", chunk_size: int = 2048
              ) -> list[tuple[str, int, int, bytes]]:
    """A bag of n JointState + n WrenchStamped (interleaved); returns what was written."""
    from tsla_msgs_py.qos import COMMAND_QOS, STATE_QOS

    written = []
    with BagWriter(path, compression=compression, chunk_size=chunk_size) as w:
        w.add_topic("joint_states", "sensor_msgs/msg/JointState", qos=STATE_QOS)
        w.add_topic("/cmd_force", "geometry_msgs/msg/WrenchStamped", qos=[COMMAND_QOS])
        for i in range(n):
            for topic, data, lag in (("/joint_states", _joint_state(i), 0),
                                     ("/cmd_force", _wrench(i), 700_000)):
                log = T0 + i * DT + lag + 150_000
                pub = T0 + i * DT + lag
                w.write(topic, data, log, pub)
                written.append((topic, log, pub, data))
    return written


@pytest.fixture()
def bag(tmp_path: Path) -> tuple[Path, list[tuple[str, int, int, bytes]]]:
    path = tmp_path / "run1"
    return path, write_bag(path)


def test_schema_text_follows_rosbag2() -> None:
    text = msgdefs.full_text("sensor_msgs/msg/JointState")
    share = Path(msgdefs.share_directories("sensor_msgs")[-1]).parent
    own = (share / "sensor_msgs/msg/JointState.msg").read_text()
    header = (share / "std_msgs/msg/Header.msg").read_text()
    time_ = (share / "builtin_interfaces/msg/Time.msg").read_text()
    sep = "\n" + "=" * 80 + "\n"
    assert text == (own + sep + "MSG: std_msgs/Header\n" + header
                    + sep + "MSG: builtin_interfaces/Time\n" + time_)
    # each dependency once, depth first, sorted at each level
    diag = msgdefs.full_text("diagnostic_msgs/msg/DiagnosticArray")
    names = [line[5:] for line in diag.splitlines() if line.startswith("MSG: ")]
    assert names == ["diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue",
                     "std_msgs/Header", "builtin_interfaces/Time"]
    wrench = msgdefs.full_text("geometry_msgs/msg/WrenchStamped")
    names = [line[5:] for line in wrench.splitlines() if line.startswith("MSG: ")]
    assert names == ["geometry_msgs/Wrench", "geometry_msgs/Vector3", "std_msgs/Header",
                     "builtin_interfaces/Time"]
    assert msgdefs.type_hash("sensor_msgs/msg/JointState").startswith("RIHS01_")
    from sensor_msgs.msg import JointState

    assert msgdefs.message_class("sensor_msgs/JointState") is JointState


def test_round_trip_exact(bag: tuple[Path, list]) -> None:
    path, written = bag
    with BagReader(path) as r:
        got = list(r.messages())
        assert not r.truncated and r.error is None and r.messages_read == 2 * N
    assert [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in got] == written
    js = [m for m in got if m.type == "sensor_msgs/msg/JointState"]
    assert len(js) == N
    for i, m in enumerate(js):
        assert list(m.msg.name) == ["cart", "pole"]
        assert list(m.msg.position) == [0.001 * i, 3.14159 + 0.01 * i]
        assert list(m.msg.effort) == [1.5 * i, 0.0]
        assert m.msg.header.stamp.nanosec == (i % 200) * DT
    ws = list(BagReader(path).messages(topics=["cmd_force"]))  # no leading slash
    assert [m.msg.wrench.force.x for m in ws] == [-2.0 * i for i in range(N)]
    assert {m.topic for m in ws} == {"/cmd_force"}


def test_rclpy_serialized_bytes_round_trip(tmp_path: Path) -> None:
    from rclpy.serialization import serialize_message

    from tsla_msgs_py.convert import force_to_wrench

    with BagWriter(tmp_path / "b", compression="none") as w:
        w.add_topic("/cmd_force", "geometry_msgs/msg/WrenchStamped")
        datas = [serialize_message(force_to_wrench(0.5 * i, 10 * i)) for i in range(10)]
        for i, d in enumerate(datas):
            w.write("/cmd_force", d, 100 + i, 90 + i)
    got = list(BagReader(tmp_path / "b").messages())
    assert [m.data for m in got] == datas
    assert [m.msg.wrench.force.x for m in got] == [0.5 * i for i in range(10)]


def test_rosbags_reads_every_message(bag: tuple[Path, list]) -> None:
    path, written = bag
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            "/joint_states": "sensor_msgs/msg/JointState",
            "/cmd_force": "geometry_msgs/msg/WrenchStamped"}
        out = []
        for conn, stamp, raw in reader.messages():
            out.append((conn.topic, stamp, reader.deserialize(raw, conn.msgtype)))
    assert [(t, s) for t, s, _ in out] == [(t, log) for t, log, _, _ in written]
    js = [m for t, _, m in out if t == "/joint_states"]
    assert [float(m.position[1]) for m in js] == [3.14159 + 0.01 * i for i in range(N)]
    ws = [m for t, _, m in out if t == "/cmd_force"]
    assert [m.wrench.torque.z for m in ws] == [0.1 * i for i in range(N)]
    with Rosbag2Reader(path) as r2:  # metadata.yaml as rosbag2 wrote it
        assert r2.message_count == 2 * N
        assert r2.duration == written[-1][1] - written[0][1] + 1
        qos = r2.connections[0].ext.offered_qos_profiles
        assert qos and qos[0].depth == STATE_QOS.depth and qos[0].reliability.name == "RELIABLE"


def test_mcap_library_reads_and_decodes(bag: tuple[Path, list]) -> None:
    path, written = bag
    with open(path / "run1_0.mcap", "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 2 * N
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        chans = {c.topic: c for c in summary.channels.values()}
        assert {c.message_encoding for c in chans.values()} == {"cdr"}
        qos = yaml.safe_load(chans["/joint_states"].metadata["offered_qos_profiles"])
        assert qos[0]["history"] == "keep_last" and qos[0]["durability"] == "volatile"
        assert chans["/joint_states"].metadata["topic_type_hash"].startswith("RIHS01_")
        meta = list(reader.iter_metadata())
        assert [m.name for m in meta] == ["rosbag2"]
        info = yaml.safe_load(meta[0].metadata["serialized_metadata"])
        assert info["message_count"] == 2 * N and info["version"] == 9
        decoded = [(ch.topic, msg.log_time, msg.publish_time, ros)
                   for _, ch, msg, ros in reader.iter_decoded_messages(log_time_order=False)]
    assert [(t, lt, pt) for t, lt, pt, _ in decoded] == [(t, a, b) for t, a, b, _ in written]
    assert [d[3].velocity[0] for d in decoded if d[0] == "/joint_states"] == [
        0.5 * i for i in range(N)]
    meta_yaml = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta_yaml["storage_identifier"] == "mcap"
    assert meta_yaml["relative_file_paths"] == ["run1_0.mcap"]
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta_yaml["topics_with_message_count"]}
    assert counts == {"/joint_states": N, "/cmd_force": N}


def test_refuses_existing_bag(bag: tuple[Path, list], tmp_path: Path) -> None:
    path, _ = bag
    before = (path / "run1_0.mcap").read_bytes()
    with pytest.raises(BagError, match="already holds a bag"):
        BagWriter(path)
    assert (path / "run1_0.mcap").read_bytes() == before
    only_mcap = tmp_path / "x"
    only_mcap.mkdir()
    (only_mcap / "old.mcap").write_bytes(b"")
    with pytest.raises(BagError, match="already holds a bag"):
        BagWriter(only_mcap)
    with pytest.raises(ValueError, match="compression"):
        BagWriter(tmp_path / "y", compression="lz5")


def _chunk_ends(mcap_path: Path) -> list[tuple[int, int]]:
    """(end offset, messages) of each chunk, found by the mcap library's stream reader."""
    out = []
    from mcap.records import Chunk
    from mcap.stream_reader import breakup_chunk

    with open(mcap_path, "rb") as fh:
        for rec in StreamReader(fh, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                n = sum(1 for r in breakup_chunk(rec) if type(r).__name__ == "Message")
                out.append((fh.tell(), n))
    return out


def test_truncated_file_reads_complete_chunks(bag: tuple[Path, list], tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    path, written = bag
    src = path / "run1_0.mcap"
    size = src.stat().st_size
    chunks = _chunk_ends(src)
    assert len(chunks) >= 5
    cuts = [0, 5, 40, chunks[0][0] - 3, chunks[0][0], chunks[2][0] + 10,
            (chunks[3][0] + chunks[4][0]) // 2, chunks[-1][0], size - 30, size - 1]
    for cut in cuts:
        bad = tmp_path / f"cut{cut}"
        bad.mkdir()
        (bad / "cut_0.mcap").write_bytes(src.read_bytes()[:cut])
        expected = sum(n for end, n in chunks if end <= cut)
        with BagReader(bad) as r:
            got = list(r.messages())
        assert r.truncated, cut
        assert r.error, cut
        assert len(got) == r.messages_read
        assert len(got) == expected, cut
        assert [(m.topic, m.log_time_ns, m.data) for m in got] == [
            (t, log, d) for t, log, _, d in written[:len(got)]]
    # info on a truncated bag reports what could be read
    bad = tmp_path / f"cut{chunks[2][0] + 10}"
    assert tsla(["bag", "info", str(bad)]) == 0
    out = capsys.readouterr().out
    assert "TRUNCATED" in out
    assert f"Messages:          {sum(n for _, n in chunks[:3])}" in out


def test_corrupted_chunk_stops_cleanly(bag: tuple[Path, list], tmp_path: Path) -> None:
    path, _written = bag
    src = path / "run1_0.mcap"
    chunks = _chunk_ends(src)
    data = bytearray(src.read_bytes())
    pos = (chunks[1][0] + chunks[2][0]) // 2  # inside the third chunk
    data[pos] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    r = BagReader(bad)
    got = list(r.messages())
    assert r.truncated and r.error
    assert len(got) == chunks[0][1] + chunks[1][1]


def test_info_and_export_csv(bag: tuple[Path, list], tmp_path: Path,
                             capsys: pytest.CaptureFixture[str]) -> None:
    path, _written = bag
    assert tsla(["bag", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "/joint_states" in out and "sensor_msgs/msg/JointState" in out
    assert f"Count: {N}" in out and "complete" in out and "zstd" in out
    assert f"Messages:          {2 * N}" in out
    outdir = tmp_path / "csv"
    assert tsla(["bag", "export", str(path), "--csv", str(outdir)]) == 0
    import csv

    with open(outdir / "joint_states.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == N
    for key in ("log_time_ns", "header.stamp.sec", "header.stamp.nanosec", "name.0",
                "position.0", "position.1", "velocity.1", "effort.0"):
        assert key in rows[0]
    assert float(rows[7]["position.1"]) == 3.14159 + 0.07
    assert rows[3]["name.1"] == "pole"
    with open(outdir / "cmd_force.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["wrench.force.x"]) for r in rows] == [-2.0 * i for i in range(N)]
    assert tsla(["bag", "info", str(tmp_path / "missing")]) == 2


def test_export_of_a_topic_not_in_the_bag_is_refused_and_writes_nothing(
        bag: tuple[Path, list], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path, _written = bag
    for topic in ("/nosuch", "../../etc/passwd"):
        outdir = tmp_path / "csv"
        assert tsla(["bag", "export", str(path), "--csv", str(outdir), "--topics",
                     "/joint_states", topic]) == 2
        err = capsys.readouterr().err
        assert f"no topic {topic} in this bag" in err and "/cmd_force" in err, err
        assert not outdir.exists()


def test_comma_separated_topics_are_refused_with_the_spaced_form(
        bag: tuple[Path, list], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path, _written = bag
    outdir = tmp_path / "csv"
    assert tsla(["bag", "export", str(path), "--csv", str(outdir), "--topics",
                 "/joint_states,/cmd_force"]) == 2
    err = capsys.readouterr().err
    assert "--topics /joint_states /cmd_force" in err, err
    assert not outdir.exists()


def test_export_does_not_replace_csv_files_without_overwrite(
        bag: tuple[Path, list], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path, _written = bag
    outdir = tmp_path / "csv"
    outdir.mkdir()
    mine = outdir / "joint_states.csv"
    mine.write_text("a user's own file\n")
    assert tsla(["bag", "export", str(path), "--csv", str(outdir)]) == 2
    err = capsys.readouterr().err
    assert f"{mine} already exists" in err and "--overwrite" in err, err
    assert mine.read_text() == "a user's own file\n"
    assert sorted(p.name for p in outdir.iterdir()) == ["joint_states.csv"]  # nothing else
    assert tsla(["bag", "export", str(path), "--csv", str(outdir), "--overwrite"]) == 0
    assert mine.read_text().startswith("log_time_ns,")


def test_bag_without_metadata_yaml(bag: tuple[Path, list]) -> None:
    path, written = bag
    (path / "metadata.yaml").unlink()
    assert len(list(BagReader(path).messages())) == len(written)
    shutil.rmtree(path)
