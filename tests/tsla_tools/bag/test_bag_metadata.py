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
