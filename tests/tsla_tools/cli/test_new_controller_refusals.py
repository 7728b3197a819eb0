"""``tsla new controller NAME`` refuses, with one line naming the value (exit code 2) and
writing nothing, what it must not write: a name that is not a controller name, a name
already registered, a package name Python already has, an existing folder without
``--overwrite``; and writes over it with ``--overwrite``."""

from __future__ import annotations

from pathlib import Path

import pytest
from plugins import scaffold, visible

from tsla_tools.cli.main import main


def _tree(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (relative path -> bytes)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def _refused(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """The one error line of a refused ``tsla`` command line."""
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("name", ["Mine", "2fast", "my-law", "_x", "none", "a" * 64, ""])
def test_a_name_that_is_not_a_controller_name_is_refused_and_nothing_written(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, name: str) -> None:
    line = _refused(capsys, ["new", "controller", name, "--dir", str(tmp_path)])
    assert repr(name) in line and "not a controller name" in line, line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["lqr", "anfis"])
def test_a_built_in_name_is_refused_naming_its_entry_point(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, name: str) -> None:
    line = _refused(capsys, ["new", "controller", name, "--dir", str(tmp_path)])
    assert f"{name!r} is already registered" in line, line
    assert f"entry point {name} = tsla_controllers." in line, line
    assert list(tmp_path.iterdir()) == []


def test_a_plugins_name_is_refused_elsewhere(capsys: pytest.CaptureFixture[str],
                                             tmp_path: Path) -> None:
    pkg = scaffold(tmp_path / "one", "mine")
    with visible(pkg):
        line = _refused(capsys, ["new", "controller", "mine", "--dir", str(tmp_path / "two")])
    assert "'mine' is already registered" in line and "tsla_mine.law:RECORD" in line, line
    assert not (tmp_path / "two").exists()


def test_a_package_python_already_has_is_refused(capsys: pytest.CaptureFixture[str],
                                                tmp_path: Path) -> None:
    line = _refused(capsys, ["new", "controller", "plant", "--dir", str(tmp_path)])
    assert "'tsla_plant' already exists" in line and "another controller name" in line, line
    assert list(tmp_path.iterdir()) == []


def test_an_existing_folder_is_kept_without_overwrite_and_written_over_with_it(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    target = tmp_path / "tsla_mine"
    (target / "tsla_mine").mkdir(parents=True)
    (target / "tsla_mine" / "law.py").write_text("# my own work\n")
    (target / "notes.txt").write_text("keep me\n")
    before = _tree(target)
    line = _refused(capsys, ["new", "controller", "mine", "--dir", str(tmp_path)])
    assert str(target) in line and "--overwrite" in line, line
    assert _tree(target) == before  # nothing written, nothing removed

    assert main(["new", "controller", "mine", "--dir", str(tmp_path), "--overwrite"]) == 0
    out = capsys.readouterr().out
    assert f"created {target}" in out and "tsla switch mine" in out, out
    after = _tree(target)
    assert after["notes.txt"] == b"keep me\n"  # only the package's own files are written
    assert b"RECORD = ControllerRecord(" in after["tsla_mine/law.py"]
    assert {"setup.py", "package.xml", "test/test_law.py", "resource/tsla_mine"} <= set(after)


def test_a_file_where_the_package_folder_goes_is_refused(capsys: pytest.CaptureFixture[str],
                                                         tmp_path: Path) -> None:
    (tmp_path / "tsla_mine").write_text("a file\n")
    line = _refused(capsys, ["new", "controller", "mine", "--dir", str(tmp_path),
                             "--overwrite"])
    assert "is not a folder" in line and "--dir" in line, line
    assert (tmp_path / "tsla_mine").read_text() == "a file\n"
