"""The README's node parameter tables are the specs' (regenerate: python -m
tsla_msgs_py.paramdoc --write)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tsla_msgs_py import paramdoc
from tsla_msgs_py.errors import StaleReadmeError

ROOT = Path(__file__).resolve().parents[2]


def test_readme_parameter_tables_are_up_to_date() -> None:
    paramdoc.check(ROOT / "README.md")


def test_every_node_has_a_table_and_a_stale_readme_is_detected(tmp_path: Path) -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    body = text.split(paramdoc.BEGIN, 1)[1].split(paramdoc.END, 1)[0]
    for spec in paramdoc.all_specs():
        assert f"#### `{spec.node}`" in body
        for name in spec.names:
            assert f"| `{name}` |" in body
    stale = tmp_path / "README.md"
    stale.write_text(text.replace("| `rate_hz` |", "| `rate` |"), encoding="utf-8")
    with pytest.raises(StaleReadmeError, match="paramdoc --write"):
        paramdoc.check(stale)
    assert paramdoc.write(stale) and paramdoc.check(stale) is None
    assert stale.read_text(encoding="utf-8") == text  # only the section is rewritten
