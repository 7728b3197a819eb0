"""Results directories: one rule for every command that writes one.

A command claims its ``--out`` directory with :func:`claim`: a missing or empty directory is
created and marked (a marker file naming the command); a directory holding that command's
marker is replaced only with ``overwrite``; a non-empty directory without it (the user's own
files, another command's results) is never written into, with or without ``overwrite``.
Nothing is touched before the check has passed.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from tsla_tools.errors import OutputDirError


def check(out: Path, marker: str, command: str, overwrite: bool) -> bool:
    """Whether ``out`` holds a previous result of ``command`` (to be replaced), after
    refusing what :func:`claim` refuses; changes nothing.

    Raises
    ------
    OutputDirError
        ``out`` is a file, holds files ``command`` did not write, or holds a previous result
        and ``overwrite`` is false.
    """
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"{out} exists and is not a folder: choose another --out")
    if not out.exists() or not any(out.iterdir()):
        return False
    if not (out / marker).exists():
        raise OutputDirError(f"{out} exists and was not written by {command} (no {marker} "
                             "in it): choose another --out (nothing is overwritten)")
    if not overwrite:
        raise OutputDirError(f"{out} holds a previous {command} result: pass --overwrite to "
                             "replace it, or choose another --out")
    return True


def claim(out: Path, marker: str, command: str, overwrite: bool) -> None:
    """Make ``out`` the empty, marked result directory of ``command`` (module docstring)."""
    if check(out, marker, command, overwrite):
        for child in out.iterdir():
            if child.is_dir() and not child.is_symlink():
                shutil.rmtree(child)
            else:
                child.unlink()
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / marker).write_text(f"created by {command}\n")
    except OSError as exc:
        raise OutputDirError(f"--out {out}: cannot create it ({exc.strerror or exc}): choose "
                             "a folder you can write to") from None
