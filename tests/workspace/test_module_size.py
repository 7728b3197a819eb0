"""Small single-job files: no module of the four packages is over 400 lines (CONTRIBUTING's
rule 7: over that, a module is doing two jobs; split it)."""

from __future__ import annotations

from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "ros2_ws" / "src"
PACKAGES = ("tsla_msgs_py", "tsla_plant", "tsla_controllers", "tsla_tools")
MAX_LINES = 400


def test_no_module_is_over_400_lines() -> None:
    modules = [p for pkg in PACKAGES for p in (SRC / pkg / pkg).rglob("*.py")]
    assert len(modules) > 100  # the packages were found
    long = {str(p.relative_to(SRC)): n for p in modules
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines (split each into its jobs): {long}"
