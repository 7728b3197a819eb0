"""Every command that writes a results folder keeps one rule (:mod:`tsla_tools.outdir`), as
typed at the command line: a folder it did not write is never written into, with or without
``--overwrite``; its own previous result is replaced only with ``--overwrite``. Each refusal
is one line, exit 2, before any work, and leaves the folder as it was."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

TSLA = Path(sys.executable).with_name("tsla")
ROOT = Path(__file__).resolve().parents[3]
COMMANDS = {
    "experiment": (["experiment", str(ROOT / "scenarios" / "paper.yaml")], ".tsla-experiment"),
    "teacher": (["teacher", str(ROOT / "scenarios" / "mpc_teacher.yaml")], ".tsla-teacher"),
}


def _tsla(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TSLA), *args], capture_output=True, text=True, timeout=120)


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("overwrite", [False, True])
def test_a_folder_of_the_users_own_is_never_written_into(tmp_path: Path, command: str,
                                                          overwrite: bool) -> None:
    args, marker = COMMANDS[command]
    out = tmp_path / "mine"
    (out / "notes").mkdir(parents=True)
    (out / "summary.json").write_text('{"mine": true}\n')
    (out / "notes" / "a.txt").write_text("keep me\n")
    before = _tree(out)
    proc = _tsla(*args, "--out", str(out), *(["--overwrite"] if overwrite else []))
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert f"was not written by tsla {command} (no {marker} in it)" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert _tree(out) == before


@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_previous_result_is_replaced_only_with_overwrite(tmp_path: Path,
                                                           command: str) -> None:
    args, marker = COMMANDS[command]
    out = tmp_path / "old"
    out.mkdir()
    (out / marker).write_text(f"created by tsla {command}\n")
    (out / "report.md").write_text("an earlier result\n")
    before = _tree(out)
    proc = _tsla(*args, "--out", str(out))
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert f"holds a previous tsla {command} result: pass --overwrite" in proc.stderr
    assert _tree(out) == before


def test_reuse_keeps_only_a_previous_teacher_study(tmp_path: Path) -> None:
    args, _ = COMMANDS["teacher"]
    out = tmp_path / "mine"
    out.mkdir()
    (out / "stage1").mkdir()
    (out / "stage1" / "bag.mcap").write_bytes(b"not the study's")
    before = _tree(out)
    proc = _tsla(*args, "--out", str(out), "--reuse-stage1")
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "--reuse-stage1 keeps the bags of a previous study only" in proc.stderr
    assert _tree(out) == before


@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_folder_that_cannot_be_made_is_named_with_the_reason(tmp_path: Path,
                                                               command: str) -> None:
    args, _marker = COMMANDS[command]
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    proc = _tsla(*args, "--out", str(blocker / "out"))
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert f"--out {blocker / 'out'}: cannot create it" in proc.stderr, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "[Errno" not in proc.stderr
