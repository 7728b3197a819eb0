"""Damaged bags as users meet them: a chunk whose compressed bytes are corrupted, and a
message that does not decode as its channel's type. Every reader (``bag info``, ``bag
export``, ``metrics``) reads what can be read, names the damaged chunk or message and goes
on; none ends in a traceback."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from mcap.records import Chunk
from mcap.stream_reader import StreamReader, breakup_chunk
from test_bag_format import _joint_state, write_bag

from tsla_tools.bag import BagReader, BagWriter
from tsla_tools.cli.main import main as tsla


def _chunks(path: Path) -> list[tuple[int, int, int]]:
    """(start, end, messages) byte offsets of each chunk record, by the mcap library."""
    out = []
    with open(path, "rb") as fh:
        start = fh.tell()
        for rec in StreamReader(fh, emit_chunks=True).records:
            end = fh.tell()
            if isinstance(rec, Chunk):
                n = sum(1 for r in breakup_chunk(rec) if type(r).__name__ == "Message")
                out.append((start, end, n))
            start = end
    return out


PAYLOAD = 1 + 8 + 8 + 8 + 8 + 4 + 4 + len("zstd") + 8
"""Offset of a zstd chunk's compressed bytes in its record (opcode, length, start and end
times, uncompressed size and CRC, compression string, records length): a damaged frame
header there fails in the decompressor, damage further in fails the CRC check."""


@pytest.mark.parametrize("where", [None, 0.3, 0.5, 0.8], ids=["frame", "30%", "50%", "80%"])
def test_a_corrupted_zstd_chunk_is_named_and_the_rest_before_it_is_read(
        tmp_path: Path, where: float | None, capsys: pytest.CaptureFixture[str]) -> None:
    good = tmp_path / "good"
    write_bag(good)
    (src,) = good.glob("*.mcap")
    chunks = _chunks(src)
    assert len(chunks) >= 4
    start, end, _n = chunks[1]
    data = bytearray(src.read_bytes())
    at = start + PAYLOAD if where is None else int(start + where * (end - start))
    for k in range(8):  # a run of damaged bytes in the compressed payload
        data[at + k] ^= 0x5A
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "bad_0.mcap").write_bytes(bytes(data))
    reader = BagReader(bad)
    got = list(reader.messages())
    assert reader.truncated and reader.error is not None
    assert "chunk 2 (zstd) is damaged" in reader.error, reader.error
    assert len(got) == chunks[0][2]  # everything before the damaged chunk
    assert f"read {chunks[0][2]} messages" in reader.error
    capsys.readouterr()
    assert tsla(["bag", "info", str(bad)]) == 0
    assert "chunk 2 (zstd) is damaged" in capsys.readouterr().out
    assert tsla(["bag", "export", str(bad), "--csv", str(tmp_path / "csv")]) == 0
    out = capsys.readouterr()
    assert "warning: bag is truncated" in out.out and "chunk 2" in out.out
    assert "Traceback" not in out.err


def test_a_message_that_does_not_decode_is_skipped_and_counted(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "mixed"
    with BagWriter(path) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        for i in range(10):
            data = _joint_state(i) if i != 4 else b"\x00\x01\x00\x00\xff\xff"  # cut short
            w.write("/joint_states", data, 1_000 + i, 1_000 + i)
    reader = BagReader(path)
    decoded, bad = 0, []
    for m in reader.messages():
        try:
            _ = m.msg
            decoded += 1
        except ValueError as exc:  # the one error every reader catches
            bad.append(str(exc))
    assert decoded == 9 and len(bad) == 1
    assert "/joint_states logged at 1004 ns does not decode as sensor_msgs/msg/JointState" \
        in bad[0]
    out_dir = tmp_path / "csv"
    assert tsla(["bag", "export", str(path), "--csv", str(out_dir)]) == 0
    printed = capsys.readouterr().out
    assert "/joint_states: 9 rows" in printed
    assert "skipped 1 message(s) that do not decode" in printed and "1004 ns" in printed
    with open(out_dir / "joint_states.csv") as fh:
        assert [int(r["log_time_ns"]) for r in csv.DictReader(fh)] == \
            [1_000 + i for i in range(10) if i != 4]
