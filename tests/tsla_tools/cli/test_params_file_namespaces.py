"""A parameter-file section for a node in another namespace (``/ns/plant:``) would be
ignored by the graph, whose nodes run in the root namespace: the up-front check refuses
it, naming the namespace and the spelling that applies, in ``tsla model`` and ``tsla up``
alike; ``/plant:`` and ``/**/plant:`` apply."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

TSLA = Path(sys.executable).with_name("tsla")


def _file(tmp_path: Path, section: str) -> Path:
    path = tmp_path / "params.yaml"
    path.write_text(f"{section}:\n  ros__parameters:\n    model:\n      pole_mass: 0.3\n")
    return path


def _tsla(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TSLA), *args], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("command", [["model"], ["up", "--duration", "1"]])
def test_a_section_in_another_namespace_is_refused_naming_it(tmp_path: Path,
                                                            command: list[str]) -> None:
    proc = _tsla(*command, "--params", str(_file(tmp_path, "/ns/plant")))
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert ("\n  /ns/plant: this section is for node 'plant' in the namespace '/ns', but the "
            "graph's nodes run in the root namespace, so it would be ignored; write '/plant' "
            "(or '/**/plant')") in proc.stderr
    assert "Traceback" not in proc.stderr and "started" not in proc.stderr


def test_a_wildcard_under_a_namespace_is_refused_too(tmp_path: Path) -> None:
    proc = _tsla("model", "--params", str(_file(tmp_path, "/ns/**")))
    assert proc.returncode == 2 and "in the namespace '/ns'" in proc.stderr, proc.stderr


@pytest.mark.parametrize("section", ["plant", "/plant", "/**/plant", "/**"])
def test_the_root_namespace_spellings_apply(tmp_path: Path, section: str) -> None:
    proc = _tsla("model", "--params", str(_file(tmp_path, section)))
    assert proc.returncode == 0, proc.stderr
    assert "pole_mass=0.3," in proc.stdout
