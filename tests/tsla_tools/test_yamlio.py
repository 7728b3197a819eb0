"""The bounded YAML reader refuses a key given twice in one mapping (PyYAML keeps the last
one silently), naming the key and both lines, in every file users hand the tools: a sweep
spec, a parameter file, a scenario; merge keys and equal keys in different mappings are not
duplicates."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tsla_tools import yamlio
from tsla_tools.errors import YamlError

TSLA = Path(sys.executable).with_name("tsla")
ROOT = Path(__file__).resolve().parents[2]


def test_a_key_given_twice_is_refused_naming_it_and_both_lines() -> None:
    text = "a: 1\nb:\n  c: 2\n  d: 0\n  c: 3\n"
    assert yaml.safe_load(text) == {"a": 1, "b": {"c": 3, "d": 0}}  # what PyYAML does
    with pytest.raises(YamlError, match=r"<t>: the key 'c' is given twice in one "
                                               r"mapping \(lines 3 and 5\)"):
        yamlio.loads(text, "<t>")


@pytest.mark.parametrize("text", [
    "x: &a {p: 1}\ny:\n  <<: *a\n  q: 2\n",  # a merge key
    "one: {k: 1}\ntwo: {k: 2}\n",  # the same key in two mappings
    "'1': a\n1: b\n",  # a string and an integer key
])
def test_what_is_not_a_duplicate_loads_as_pyyaml_loads_it(text: str) -> None:
    assert yamlio.loads(text) == yaml.safe_load(text)


def test_a_sweep_spec_with_a_key_twice_is_refused_at_the_cli(tmp_path: Path) -> None:
    spec = (ROOT / "scenarios" / "sweep_mass_length.yaml").read_text()
    lines = spec.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln[:1].isalpha() and ":" in ln)
    first = lines[at]
    bad = tmp_path / "spec.yaml"
    bad.write_text(spec + "\n" + first + "\n")
    proc = subprocess.run([str(TSLA), "sweep", str(bad), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    key = first.split(":")[0].strip()
    assert proc.returncode == 2, proc.stderr
    assert f"the key {key!r} is given twice in one mapping (lines {at + 1} and" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_a_parameter_file_with_a_key_twice_is_refused_at_the_cli(tmp_path: Path) -> None:
    params = tmp_path / "p.yaml"
    params.write_text("plant:\n  ros__parameters:\n    rate_hz: 100.0\n    rate_hz: 500.0\n")
    proc = subprocess.run([str(TSLA), "model", "--params", str(params)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "the key 'rate_hz' is given twice in one mapping (lines 3 and 4)" in proc.stderr
