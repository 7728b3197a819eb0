"""``tsla bag info`` on what is not a bag and on a topic that carries two types: a file
that is not MCAP at all (text, a sparse file of zeros) is said to be so, exit 2, not called
a truncated bag; a topic written with two types gets a line for each, with its own count, as
``ros2 bag info`` prints it (the file is written with the mcap library itself)."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.writer import Writer

from tsla_tools.bag.info import bag_info, format_info
from tsla_tools.cli.main import main as tsla


@pytest.mark.parametrize("content", [b"hello world, not a bag\n", b"\0" * 4096])
def test_a_file_that_is_not_mcap_is_said_to_be_so(tmp_path: Path, content: bytes,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    assert tsla(["bag", "info", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path} is not an MCAP file (it starts with {content[:8]!r}" in err
    assert "TRUNCATED" not in err
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "y.mcap").write_bytes(content)
    assert tsla(["bag", "info", str(folder)]) == 2
    assert "y.mcap is not an MCAP file" in capsys.readouterr().err


def test_a_device_is_said_to_be_no_file_and_a_missing_path_missing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert tsla(["bag", "info", "/dev/null"]) == 2
    err = capsys.readouterr().err
    assert "/dev/null is not a regular file or a directory" in err and "not exist" not in err
    assert tsla(["bag", "info", str(tmp_path / "gone")]) == 2
    assert "gone does not exist" in capsys.readouterr().err


def test_a_recording_cut_right_after_it_began_is_truncated_not_foreign(tmp_path: Path) -> None:
    path = tmp_path / "cut.mcap"
    path.write_bytes(b"\x89MCAP0")  # the first bytes of the magic, then nothing
    info = bag_info(path)
    assert info["truncated"] and info["message_count"] == 0


def test_a_topic_with_two_types_gets_a_line_for_each(tmp_path: Path) -> None:
    path = tmp_path / "two.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="test")
        a = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        b = w.register_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data")
        ca = w.register_channel("/x", "cdr", a)
        cb = w.register_channel("/x", "cdr", b)
        for i in range(3):
            w.add_message(ca, log_time=10 + i, data=b"\0\1\0\0\1\0\0\0\0", publish_time=10 + i)
        for i in range(5):
            w.add_message(cb, log_time=20 + i, data=b"\0\1\0\0" + bytes(8), publish_time=20 + i)
        w.finish()
    info = bag_info(path)
    assert [(t["name"], t["type"], t["count"]) for t in info["topics"]] == [
        ("/x", "std_msgs/msg/String", 3), ("/x", "std_msgs/msg/Float64", 5)]
    text = format_info(info)
    assert "Topic: /x | Type: std_msgs/msg/String | Count: 3" in text
    assert "Topic: /x | Type: std_msgs/msg/Float64 | Count: 5" in text
    assert info["message_count"] == 8 and not info["truncated"]
