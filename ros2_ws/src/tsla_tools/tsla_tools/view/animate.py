"""Animations of a recorded run for reports: ``animate_bag`` (GIF with Pillow, MP4 with ffmpeg).

Each frame shows the cart-pole from the front, drawn with the rule of
:mod:`tsla_tools.view.geometry` (the rod 2 l long, l from the recorded plant's
``model.pole_length`` when the bag holds its ``/parameter_events``), the applied force as
an arrow, the exact state as a grey ghost when the bag has ``true_state``, and below it
phi(t) [deg] with a cursor. Frame k shows the newest ``joint_states`` sample at or before
t0 + k / fps (sample and hold: what the plant had published at that time), so
``n = floor(seconds * fps) + 1`` frames span ``seconds``.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from tsla_msgs_py.formats import JsonObject
from tsla_msgs_py.types import FloatArray
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.errors import BagError, UsageError
from tsla_tools.view.geometry import DEFAULT_POLE_LENGTH, CartPoleGeometry, pose

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from PIL.Image import Image as PilImage

FORMATS = ("gif", "mp4")


@dataclass(frozen=True)
class AnimationRecord:
    """What :func:`animate_bag` wrote.

    Attributes
    ----------
    path : str
        The file written.
    format : str
        ``gif`` or ``mp4``.
    frames : int
        Frames written.
    fps : float
        Frames per second of plant time (a GIF stores whole 10 ms steps: ``frame_ms``).
    frame_ms : int
        Display time of one frame [ms].
    start_s, seconds : float
        Plant time of the first frame [s] and the span animated [s].
    width, height : int
        Frame size [px].
    pole_length : float
        l [m] drawn (the rod is 2 l).
    geometry_source : str
        ``bag`` (the plant's ``/parameter_events``), ``argument`` or ``default``.
    with_truth : bool
        The bag's ``true_state`` is drawn as a ghost.
    bag : str
        The bag read.
    """

    path: str
    format: str
    frames: int
    fps: float
    frame_ms: int
    start_s: float
    seconds: float
    width: int
    height: int
    pole_length: float
    geometry_source: str
    with_truth: bool
    bag: str

    def to_dict(self) -> JsonObject:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: JsonObject) -> AnimationRecord:
        f = Fields(data, source="animation record")
        out = cls(path=f.str_("path"), format=f.str_("format"), frames=f.int_("frames"),
                  fps=f.float_("fps"), frame_ms=f.int_("frame_ms"), start_s=f.float_("start_s"),
                  seconds=f.float_("seconds"), width=f.int_("width"), height=f.int_("height"),
                  pole_length=f.float_("pole_length"),
                  geometry_source=f.str_("geometry_source"),
                  with_truth=f.bool_("with_truth"), bag=f.str_("bag"))
        f.done()
        return out


def frame_times(t: FloatArray, fps: float, start: float | None, seconds: float | None
                ) -> FloatArray:
    """Plant times [s] of the frames: ``t0 + k / fps``, k = 0 .. floor(seconds * fps).

    ``start`` is measured from the first sample (default 0); ``seconds`` defaults to the
    rest of the run.
    """
    if not (math.isfinite(fps) and 0 < fps <= 100):
        raise UsageError(f"fps={fps!r} is invalid: use a number in (0, 100]")
    t_first, t_last = float(t[0]), float(t[-1])
    t0 = t_first + (start or 0.0)
    if start is not None and not (math.isfinite(start) and 0 <= start <= t_last - t_first):
        raise UsageError(f"start={start!r} s is outside the run (0 .. "
                         f"{t_last - t_first:.3f} s after its first sample)")
    span = t_last - t0 if seconds is None else seconds
    if not (math.isfinite(span) and span >= 0):
        raise UsageError(f"seconds={seconds!r} is invalid: use a duration >= 0 s")
    n = math.floor(span * fps + 1e-9) + 1
    return t0 + np.arange(n) / fps


def held_indices(t: FloatArray, times: FloatArray) -> NDArray[np.intp]:
    """Index of the newest sample at or before each time (the first sample before it)."""
    return np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 1)


def bag_geometry(bag: str | os.PathLike[str], plant: str = "/plant"
                 ) -> dict[str, float]:
    """The plant's ``model.pole_length`` and ``track_limit`` from the bag's
    ``/parameter_events`` (the last value of each; empty if not recorded)."""
    from rclpy.parameter import parameter_value_to_python

    from tsla_tools.bag import BagReader

    found: dict[str, float] = {}
    with BagReader(bag) as reader:
        for m in reader.messages(topics=["/parameter_events"]):
            try:
                event = m.msg
            except (ValueError, TypeError, RuntimeError):
                continue
            if event.node != plant:
                continue
            for p in [*event.new_parameters, *event.changed_parameters]:
                if p.name in ("model.pole_length", "track_limit"):
                    value = parameter_value_to_python(p.value)
                    if isinstance(value, (int, float)):
                        found[p.name] = float(value)
    return found


def _truth(bag: str | os.PathLike[str]) -> tuple[FloatArray, FloatArray] | None:
    """``true_state`` as (t [s], states (n, 4)), or None."""
    from tsla_msgs_py.convert import joint_state_to_state
    from tsla_tools.bag import BagReader

    rows: dict[int, FloatArray] = {}
    with BagReader(bag) as reader:
        for m in reader.messages(topics=["/true_state"]):
            try:
                state, _, ns = joint_state_to_state(m.msg)
            except (ValueError, TypeError, RuntimeError):
                continue
            rows.setdefault(ns, state)
    if not rows:
        return None
    stamps = sorted(rows)
    return np.array(stamps, dtype=float) / 1e9, np.array([rows[s] for s in stamps])


class _Drawing:
    """One matplotlib figure (no pyplot), redrawn per frame by blitting: the static parts
    are drawn once, each frame only restores them and draws the moving artists."""

    def __init__(self, geometry: CartPoleGeometry, t: FloatArray, phi_deg: FloatArray,
                 width: int, height: int, title: str, ghost: bool) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Rectangle

        dpi = 100
        self.fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        grid = self.fig.add_gridspec(2, 1, height_ratios=(2.2, 1.0), hspace=0.45,
                                     left=0.09, right=0.98, top=0.86, bottom=0.12)
        self.ax = ax = self.fig.add_subplot(grid[0])
        self.geometry = g = geometry
        ax.set_ylim(-0.05, g.hinge_height + 2.0 * g.pole_length + 0.05)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]", fontsize=8)
        ax.tick_params(labelsize=7)
        self.track = ax.plot([], [], color="0.45", lw=2)[0]
        if g.has_stops:
            sx = g.track_limit + 0.5 * g.cart_width
            for x in (-sx, sx):
                ax.plot([x, x], [0.0, g.cart_height], color="0.1", lw=3)
        self.cart = Rectangle((0.0, 0.0), g.cart_width, g.cart_height, color="#2866dc",
                              animated=True)
        ax.add_patch(self.cart)
        self.ghost = (ax.plot([], [], color="0.55", lw=4, alpha=0.5, animated=True)[0]
                      if ghost else None)
        self.pole = ax.plot([], [], color="#e61e14", lw=4, solid_capstyle="round",
                            animated=True)[0]
        self.com = ax.plot([], [], "o", color="#7a0c06", ms=5, animated=True)[0]
        self.force = ax.plot([], [], color="#1ea03c", lw=2, animated=True)[0]
        self.head = ax.plot([], [], ">", color="#1ea03c", ms=6, animated=True)[0]
        self.label = ax.text(0.5, 1.04, "", transform=ax.transAxes, ha="center",
                             fontsize=9, family="monospace", animated=True)
        self.fig.suptitle(title, fontsize=10)
        self.strip = strip = self.fig.add_subplot(grid[1])
        strip.plot(t, phi_deg, color="#7d3c98", lw=1)  # not red: the pole is
        strip.set_ylabel("phi [deg]", fontsize=8)
        strip.set_xlabel("plant time [s]", fontsize=8)
        strip.tick_params(labelsize=7)
        strip.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
        self.cursor = strip.axvline(float(t[0]), color="0.2", lw=1, animated=True)
        self._centre: float | None = None
        self._background: object = None  # the Agg canvas's saved static parts

    def _recentre(self, centre: float) -> None:
        """Move the drawn piece of track (and the view) to ``centre``; redraw the static
        parts (see :meth:`CartPoleGeometry.track_centre`)."""
        half = self.geometry.track_half
        self.ax.set_xlim(centre - half - 0.1, centre + half + 0.1)
        self.track.set_data([centre - half, centre + half], [0.0, 0.0])
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        self._centre = centre

    def frame(self, time: float, state: FloatArray, force: float,
              truth: FloatArray | None, note: str, force_scale: float = 0.02
              ) -> NDArray[np.uint8]:
        g = self.geometry
        p = pose(g, float(state[0]), float(state[2]))
        centre = g.track_centre(p.x)
        if centre != self._centre:
            self._recentre(centre)
        self.canvas.restore_region(self._background)
        self.cart.set_xy((p.x - 0.5 * g.cart_width, 0.0))
        self.pole.set_data([p.hinge[0], p.tip[0]], [p.hinge[2], p.tip[2]])
        self.com.set_data([p.com[0]], [p.com[2]])
        moving: list[Artist] = [self.cart, self.pole, self.com, self.force, self.head,
                                self.label]
        if self.ghost is not None and truth is not None:
            q = pose(g, float(truth[0]), float(truth[2]))
            self.ghost.set_data([q.hinge[0], q.tip[0]], [q.hinge[2], q.tip[2]])
            moving.insert(0, self.ghost)
        length = force * force_scale if math.isfinite(force) else 0.0
        z = 0.5 * g.cart_height
        shown = abs(length) > 1e-3
        x0 = p.x + math.copysign(0.5 * g.cart_width, length)  # from the side it pushes
        self.force.set_data([x0, x0 + length] if shown else [], [z, z] if shown else [])
        self.head.set_data([x0 + length] if shown else [], [z] if shown else [])
        self.head.set_marker(">" if length >= 0 else "<")
        self.label.set_text(f"t = {time:7.2f} s  x = {p.x:+.3f} m  phi = "
                            f"{math.degrees(p.phi):+6.2f} deg  F = {force:+7.2f} N{note}")
        self.cursor.set_xdata([time, time])
        for artist in moving:
            self.ax.draw_artist(artist)
        self.strip.draw_artist(self.cursor)
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()


def _writer_format(out: Path) -> str:
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise UsageError(f"{out}: write a .gif or an .mp4 (got {out.suffix or 'no suffix'})")
    if fmt == "mp4" and shutil.which("ffmpeg") is None:
        raise UsageError(f"{out}: an .mp4 needs ffmpeg on PATH, which is not installed; write "
                         "a .gif instead (Pillow)")
    return fmt


def animate_bag(bag: str | os.PathLike[str], out: str | os.PathLike[str], *,
                seconds: float | None = None, start: float | None = None, fps: float = 20.0,
                pole_length: float | None = None, track_limit: float | None = None,
                width: int = 640, height: int = 400, title: str | None = None,
                force_scale: float = 0.02,
                progress: Callable[[int, int], None] | None = None) -> AnimationRecord:
    """Animate a bag's ``joint_states`` into ``out`` (``.gif``, or ``.mp4`` with ffmpeg).

    Parameters
    ----------
    bag : path
        Bag directory or ``.mcap`` file.
    out : path
        File to write (its folder is created).
    seconds : float, optional
        Span to animate [s] of plant time (default: to the end of the run).
    start : float, optional
        Start, in seconds after the first sample (default 0).
    fps : float
        Frames per second of plant time.
    pole_length, track_limit : float, optional
        l and the track limit [m]; default: the bag's recorded plant parameters, else the
        default plant's (l = 0.3 m, no limit).
    width, height : int
        Frame size [px] (rounded up to even numbers).
    title : str, optional
        Figure title (default: the bag's name).
    force_scale : float
        Arrow length per newton [m/N].
    progress : callable, optional
        ``progress(k, n)`` before frame k of n is drawn.

    Returns
    -------
    AnimationRecord

    Raises
    ------
    BagError
        The bag holds no ``joint_states``.
    UsageError
        Bad span, fps or format (an ``.mp4`` without ffmpeg).
    """
    from tsla_tools.analysis.bag_metrics import load_run

    out_path = Path(out)
    fmt = _writer_format(out_path)
    run = load_run(bag)
    times = frame_times(run.t, fps, start, seconds)
    recorded = bag_geometry(bag) if pole_length is None or track_limit is None else {}
    source = "argument" if pole_length is not None else (
        "bag" if "model.pole_length" in recorded else "default")
    limit = track_limit if track_limit is not None else recorded.get("track_limit", math.inf)
    geometry = CartPoleGeometry(
        pole_length=pole_length or recorded.get("model.pole_length", DEFAULT_POLE_LENGTH),
        track_limit=limit if limit > 0 else math.inf)
    truth = _truth(bag)
    width, height = width + width % 2, height + height % 2
    drawing = _Drawing(geometry, run.t, np.degrees(run.dev[:, 2]), width, height,
                       title if title is not None else Path(bag).name, truth is not None)
    idx = held_indices(run.t, times)
    tidx = held_indices(truth[0], times) if truth is not None else None
    dist = run.disturbance
    didx = held_indices(dist.t, times) if dist is not None and dist.t.size else None
    frame_ms = max(10, round(100.0 / fps) * 10) if fmt == "gif" else round(1000.0 / fps)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    images: list[PilImage] = []
    ffmpeg = _start_ffmpeg(out_path, width, height, fps) if fmt == "mp4" else None
    try:
        for k, time in enumerate(times):
            if progress is not None:
                progress(k, len(times))
            note = ""
            if didx is not None and dist is not None and (dist.force[didx[k]] or
                                                          dist.torque[didx[k]]):
                note = "  [disturbance]"
            rgb = drawing.frame(float(time), run.states[idx[k]], float(run.effort[idx[k]]),
                                truth[1][tidx[k]] if truth is not None and tidx is not None
                                else None, note, force_scale)
            if ffmpeg is not None and ffmpeg.stdin is not None:
                ffmpeg.stdin.write(rgb.tobytes())
            else:
                from PIL import Image

                images.append(Image.fromarray(rgb).quantize(
                    colors=64, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE))
    finally:
        if ffmpeg is not None:
            _finish_ffmpeg(ffmpeg, out_path)
    if images:
        images[0].save(out_path, save_all=True, append_images=images[1:], duration=frame_ms,
                       loop=0, disposal=1, optimize=False)
    return AnimationRecord(path=str(out_path), format=fmt, frames=len(times), fps=float(fps),
                           frame_ms=int(frame_ms), start_s=float(times[0]),
                           seconds=float(times[-1] - times[0]), width=width, height=height,
                           pole_length=geometry.pole_length, geometry_source=source,
                           with_truth=truth is not None, bag=str(bag))


def _start_ffmpeg(out: Path, width: int, height: int, fps: float) -> subprocess.Popen[bytes]:
    cmd = ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
           "-s", f"{width}x{height}", "-r", f"{fps:g}", "-i", "-", "-pix_fmt", "yuv420p",
           str(out)]
    return subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)


def _finish_ffmpeg(proc: subprocess.Popen[bytes], out: Path) -> None:
    if proc.stdin is not None:
        proc.stdin.close()
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if proc.wait() != 0:
        raise BagError(f"{out}: ffmpeg failed: {err.strip()[:300]}")
