"""Every PNG of the tools comes from one helper: an Agg figure saved at one resolution, so
a figure of w x h inches is w*DPI x h*DPI pixels; no module draws its own way."""

from __future__ import annotations

import re
import struct
import subprocess
import sys
from pathlib import Path

from tsla_tools import figure

ROOT = Path(__file__).resolve().parents[2]
TOOLS = ROOT / "ros2_ws" / "src" / "tsla_tools" / "tsla_tools"
OWN_PIXELS = {"view/animate.py"}
"""Sized in pixels, not inches: the animation's frames (the user gives width x height)."""


def _png_size(path: Path) -> tuple[int, int]:
    """(width, height) from the PNG's IHDR chunk, read without matplotlib."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    width, height = struct.unpack(">II", head[16:24])
    return int(width), int(height)


def test_a_saved_figure_has_its_size_in_inches_times_the_dpi(tmp_path: Path) -> None:
    fig = figure.new_figure((2.0, 1.5))
    fig.subplots().plot([0.0, 1.0], [0.0, 1.0])
    out = figure.save_png(fig, tmp_path / "new" / "folder" / "line.png")
    assert out == tmp_path / "new" / "folder" / "line.png"
    assert _png_size(out) == (round(2.0 * figure.DPI), round(1.5 * figure.DPI))


def test_importing_the_helper_loads_no_matplotlib_and_drawing_uses_no_pyplot() -> None:
    code = ("import sys; from tsla_tools import figure; "
            "assert 'matplotlib' not in sys.modules; "
            "figure.new_figure((1.0, 1.0)); "
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_no_module_of_the_tools_makes_or_saves_a_figure_itself() -> None:
    own = re.compile(r"\bFigure\(|\.savefig\(|pyplot|FigureCanvasAgg|\bdpi\s*=")
    found = [f"{path.relative_to(TOOLS)}:{n}: {line.strip()}"
             for path in sorted(TOOLS.rglob("*.py"))
             if path.name != "figure.py" or path.parent != TOOLS
             if str(path.relative_to(TOOLS)) not in OWN_PIXELS
             for n, line in enumerate(path.read_text().splitlines(), 1) if own.search(line)]
    assert not found, ("draw with tsla_tools.figure.new_figure and save with save_png:\n"
                       + "\n".join(found))
