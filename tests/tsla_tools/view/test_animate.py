"""``tsla animate`` / ``animate_bag``: the file opens with Pillow, holds as many frames as
it says (floor(seconds * fps) + 1, by hand), and each frame draws the state of its time
(the pole's angle measured on the frame)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from bags import write_run_bag
from PIL import Image, ImageSequence
from viewkit import pole_angle

from tsla_tools.cli.main import main as tsla
from tsla_tools.errors import BagError, UsageError
from tsla_tools.view.animate import AnimationRecord, animate_bag

DT = 0.01


def _run(tmp_path: Path) -> tuple[Path, np.ndarray, np.ndarray]:
    t = np.arange(0.0, 4.0 + DT / 2, DT)
    phi = 0.4 * np.sin(t)
    states = np.c_[0.2 * np.sin(0.5 * t), np.zeros_like(t), math.pi + phi, np.zeros_like(t)]
    bag = write_run_bag(tmp_path / "run", t, states, 3.0 * np.cos(t),
                        disturbance=[(1.5, 0.0, 0.5)])
    return bag, t, phi


def test_animation_frames_and_drawn_angles(tmp_path: Path) -> None:
    bag, _, phi = _run(tmp_path)
    out = tmp_path / "anim" / "run.gif"
    record = animate_bag(bag, out, seconds=2.0, fps=10, start=0.5)
    assert record.frames == math.floor(2.0 * 10) + 1 == 21
    assert record.start_s == pytest.approx(0.5) and record.seconds == pytest.approx(2.0)
    assert record.geometry_source == "default" and record.pole_length == 0.3
    assert AnimationRecord.from_dict(record.to_dict()) == record
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == record.frames
        assert gif.size == (record.width, record.height)
        durations = [f.info["duration"] for f in ImageSequence.Iterator(gif)]
        assert durations == [100] * record.frames
        for k in (0, 5, 20):  # frame k shows the sample at 0.5 + k / 10 s
            gif.seek(k)
            frame = tmp_path / f"frame{k}.png"
            gif.convert("RGB").crop((0, 0, record.width, int(0.62 * record.height))
                                    ).save(frame)
            want = phi[round((0.5 + k / 10) / DT)]
            assert pole_angle(frame) == pytest.approx(want, abs=math.radians(2.0))


def test_cli_prints_the_frames_it_wrote(tmp_path: Path, capsys) -> None:
    bag, _, _ = _run(tmp_path)
    out = tmp_path / "cli.gif"
    assert tsla(["animate", str(bag), "-o", str(out), "--seconds", "1", "--fps", "5"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("wrote 6 frames to ")
    with Image.open(out) as gif:
        assert gif.n_frames == 6


def test_a_long_run_is_drawn_for_20_s_unless_asked_and_says_so(tmp_path: Path,
                                                                capsys) -> None:
    t = np.arange(0.0, 30.0 + DT / 2, DT)
    states = np.c_[np.zeros_like(t), np.zeros_like(t), math.pi + 0.1 * np.sin(t),
                   np.zeros_like(t)]
    bag = write_run_bag(tmp_path / "long", t, states, np.zeros_like(t))
    out = tmp_path / "long.gif"
    assert tsla(["animate", str(bag), "-o", str(out), "--fps", "2"]) == 0
    cap = capsys.readouterr()
    assert "the run has 30.0 s from t = 0 s: drawing 20 s of it" in cap.err
    with Image.open(out) as gif:
        assert gif.n_frames == math.floor(20 * 2) + 1
    assert tsla(["animate", str(bag), "-o", str(out), "--fps", "2", "--all",
                 "--overwrite"]) == 0
    assert "drawing" not in capsys.readouterr().err
    with Image.open(out) as gif:
        assert gif.n_frames == math.floor(30 * 2) + 1


def test_a_long_render_shows_its_progress(tmp_path: Path, capsys) -> None:
    bag, _, _ = _run(tmp_path)
    assert tsla(["animate", str(bag), "-o", str(tmp_path / "p.gif"), "--fps", "60"]) == 0
    err = capsys.readouterr().err  # 4 s at 60 fps: 241 frames
    shown = [ln for ln in err.splitlines() if ln.startswith("tsla animate: frame ")]
    assert shown[0] == "tsla animate: frame 0/241" and len(shown) == 10


def test_refusals(tmp_path: Path, capsys) -> None:
    bag, _, _ = _run(tmp_path)
    with pytest.raises(UsageError, match="start="):
        animate_bag(bag, tmp_path / "a.gif", start=10.0)
    with pytest.raises(UsageError, match="fps="):
        animate_bag(bag, tmp_path / "a.gif", fps=0.0)
    with pytest.raises(UsageError, match=r"\.gif or an \.mp4"):
        animate_bag(bag, tmp_path / "a.avi")
    with pytest.raises(BagError):
        animate_bag(tmp_path / "nothing", tmp_path / "a.gif")
    if shutil.which("ffmpeg") is None:
        assert tsla(["animate", str(bag), "-o", str(tmp_path / "a.mp4")]) == 2
        assert "needs ffmpeg" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed")
def test_mp4_with_ffmpeg(tmp_path: Path) -> None:
    bag, _, _ = _run(tmp_path)
    record = animate_bag(bag, tmp_path / "run.mp4", seconds=1.0, fps=10)
    assert record.format == "mp4" and record.frames == 11
    assert (tmp_path / "run.mp4").stat().st_size > 0


def test_an_existing_file_is_replaced_only_with_overwrite(tmp_path: Path, capsys) -> None:
    bag, _, _ = _run(tmp_path)
    mine = tmp_path / "mine.gif"
    mine.write_bytes(b"the user's own file")
    assert tsla(["animate", str(bag), "-o", str(mine), "--seconds", "1"]) == 2
    err = capsys.readouterr().err
    assert f"-o {mine} exists already: pass --overwrite" in err and "nothing was drawn" in err
    assert mine.read_bytes() == b"the user's own file"
    assert tsla(["animate", str(bag), "-o", str(tmp_path), "--seconds", "1"]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert tsla(["animate", str(bag), "-o", str(mine), "--seconds", "1", "--fps", "5",
                 "--overwrite"]) == 0
    with Image.open(mine) as gif:
        assert gif.n_frames == 6
