"""The page: a viser scene of the cart-pole, its strip charts, the loop panel and the
controls (no ROS import; the ROS side is :class:`~tsla_tools.view.controls.Actions`).

viser serves its own three.js client from the installed package (no CDN). The scene is
updated by :meth:`ViewPage.render`, which the caller runs at the display rate; the
values drawn are also written into the DOM (``#tsla-view``: ``data-phi`` [rad],
``data-x`` [m], ``data-stamp-ns`` ...) in the same atomic update, so a test or a tool can
read what the scene shows. ``#tsla-loop`` holds the diagnostics and ``#tsla-message``
the outcome of the last control (``data-ok``, ``data-action``).
"""

from __future__ import annotations

import html
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tsla_msgs_py.types import FloatArray
from tsla_tools.view.buffer import Sample, Series
from tsla_tools.view.controls import (
    DIRECTIONS,
    TARGETS,
    Actions,
    ControlResult,
    controller_name,
    knock_params,
    noise_params,
)
from tsla_tools.view.geometry import CartPoleGeometry, pose
from tsla_tools.view.status import LoopStatus

if TYPE_CHECKING:
    from viser import GuiUplotHandle, SceneNodeHandle, ViserServer, uplot

POLE_RGB = (230, 30, 20)
CART_RGB = (40, 110, 220)
STALE_RGB = (150, 150, 150)
GHOST_RGB = (120, 120, 120)
FORCE_RGB = (30, 160, 60)


def camera(geometry: CartPoleGeometry) -> tuple[tuple[float, float, float], ...]:
    """Initial camera (position, look-at) [m]: from the front (-y), level with the middle
    of the upright rod, far enough to see the whole track, and shifted so that the track
    sits left of the control panel."""
    distance = 2.6 * max(1.0, geometry.track_half, geometry.rod_length)
    x, z = 0.29 * distance, geometry.hinge_height + 0.5 * geometry.rod_length
    return (x, -distance, z), (x, 0.0, z)


@dataclass(frozen=True)
class Frame:
    """What one displayed frame shows.

    Attributes
    ----------
    number : int
        Frames rendered so far.
    sample : Sample or None
        The newest ``joint_states`` sample (None before the first).
    truth : Sample or None
        The newest ``true_state``, when the plant publishes it.
    age : float
        Wall time since ``sample`` arrived [s].
    stale : bool
        ``age`` exceeds the node's ``stale_after``: the page says "no data".
    """

    number: int
    sample: Sample | None
    truth: Sample | None
    age: float
    stale: bool


def _f(value: float, digits: int = 3) -> str:
    return f"{value:+.{digits}f}" if math.isfinite(value) else "–"


def state_html(frame: Frame, geometry: CartPoleGeometry) -> str:
    """``#tsla-view``: the drawn values as text and data attributes."""
    s = frame.sample
    attrs = {"data-frame": str(frame.number), "data-stale": str(int(frame.stale)),
             "data-pole-length": repr(geometry.pole_length)}
    if s is None:
        text = "no data yet: waiting for joint_states"
        attrs["data-stale"] = "1"
    else:
        attrs.update({"data-stamp-ns": str(s.stamp_ns), "data-t": repr(s.t),
                      "data-track-centre": repr(geometry.track_centre(s.x)),
                      "data-x": repr(s.x), "data-theta": repr(s.theta),
                      "data-phi": repr(s.phi), "data-force": repr(s.effort)})
        text = (f"t = {s.t:.3f} s &nbsp; x = {_f(s.x)} m &nbsp; "
                f"&phi; = {_f(math.degrees(s.phi), 2)}&deg; &nbsp; F = {_f(s.effort, 2)} N")
        if frame.truth is not None:
            attrs["data-true-phi"] = repr(frame.truth.phi)
            attrs["data-true-x"] = repr(frame.truth.x)
            text += (f"<br><span style='color:#777'>true state (ghost): x = "
                     f"{_f(frame.truth.x)} m, &phi; = "
                     f"{_f(math.degrees(frame.truth.phi), 2)}&deg;</span>")
        if frame.stale:
            text = (f"<b style='color:#c0392b'>no data</b>: joint_states silent for "
                    f"{frame.age:.1f} s (last shown below)<br>" + text)
    shown = " ".join(f'{k}="{html.escape(v)}"' for k, v in attrs.items())
    return f'<div id="tsla-view" {shown} style="font-size:0.9em">{text}</div>'


def message_html(result: ControlResult | None, seq: int = 0) -> str:
    """``#tsla-message``: the outcome of the last control (``data-seq``: controls answered
    so far)."""
    if result is None:
        return f'<div id="tsla-message" data-ok="" data-action="" data-seq="{seq}"></div>'
    color = "#1e8449" if result.ok else "#c0392b"
    word = "done" if result.ok else "refused"
    return (f'<div id="tsla-message" data-ok="{int(result.ok)}" data-seq="{seq}" '
            f'data-action="{html.escape(result.action)}" style="color:{color};'
            f'font-size:0.85em">{html.escape(result.action)} {word}: '
            f"{html.escape(result.message)}</div>")


class ViewPage:
    """The page of one viser server.

    Parameters
    ----------
    server : viser.ViserServer
        Already started; the page adds its scene and GUI to it.
    geometry : CartPoleGeometry
        Sizes drawn (see :meth:`set_geometry`).
    actions : Actions
        What the controls call; each call returns the :class:`ControlResult` shown.
    controllers : sequence of str
        Controller names, one button each (labelled in upper case).
    force_scale : float
        Length of the force arrow per newton [m/N].
    controls : bool
        Show the controls (off for a replay: there is nothing to drive).
    """

    def __init__(self, server: ViserServer, geometry: CartPoleGeometry, actions: Actions,
                 controllers: Sequence[str], force_scale: float = 0.02,
                 controls: bool = True) -> None:
        self.server = server
        self.geometry = geometry
        self.actions = actions
        self.force_scale = force_scale
        self._lock = threading.RLock()
        self._stale: bool | None = None
        self._charts_truth: bool | None = None
        self._charts: list[GuiUplotHandle] = []
        self._centre = 0.0
        self.answered = 0
        self.last_result: ControlResult | None = None
        server.gui.configure_theme(show_share_button=False, control_width="large",
                                   show_logo=False)
        server.scene.set_up_direction("+z")
        server.initial_camera.position, server.initial_camera.look_at = camera(geometry)
        self._build_scene()
        self._build_gui(list(controllers), controls)

    # ------------------------------------------------------------------ scene
    def _build_scene(self) -> None:
        scene, g = self.server.scene, self.geometry
        self._root = scene.add_frame("/world", show_axes=False)
        self._label = scene.add_label("/world/centre", "", position=(0.0, 0.0, -0.06),
                                      visible=False)
        self._track = scene.add_box("/world/track", color=(110, 110, 110),
                                    dimensions=(2 * g.track_half, 0.04, 0.01),
                                    position=(0.0, 0.0, -0.005))
        self._stops = [scene.add_box(f"/world/stop{i}", color=(30, 30, 30),
                                     dimensions=(0.01, 1.5 * g.cart_depth, g.cart_height))
                       for i in range(2)]
        self._cart = scene.add_box("/world/cart", color=CART_RGB,
                                   dimensions=(g.cart_width, g.cart_depth, g.cart_height))
        self._pole = scene.add_cylinder("/world/pole", radius=g.pole_radius, height=g.rod_length,
                                        color=POLE_RGB)
        self._ghost_cart = scene.add_box("/world/true/cart", color=GHOST_RGB, opacity=0.35,
                                         dimensions=(g.cart_width, g.cart_depth,
                                                     g.cart_height), visible=False)
        self._ghost_pole = scene.add_cylinder("/world/true/pole", radius=g.pole_radius,
                                              height=g.rod_length, color=GHOST_RGB,
                                              opacity=0.35, visible=False)
        self._arrow = scene.add_arrows("/world/force", np.zeros((1, 2, 3)), FORCE_RGB,
                                       shaft_radius=0.008, head_radius=0.018,
                                       head_length=0.03, visible=False)
        self._place_stops()
        self._draw(self._pole, self._cart, Sample(0, 0.0, 0.0, math.pi, 0.0, 0.0))

    def _place_stops(self) -> None:
        g = self.geometry
        sx = g.track_limit + 0.5 * g.cart_width if g.has_stops else 0.0
        for stop, x in zip(self._stops, (-sx, sx)):
            stop.position = (x, 0.0, 0.5 * g.cart_height)
            stop.visible = g.has_stops

    def _draw(self, pole: SceneNodeHandle, cart: SceneNodeHandle, s: Sample) -> None:
        p = pose(self.geometry, s.x, s.theta)
        cart.position = p.cart
        pole.position = p.com
        pole.wxyz = p.wxyz()

    def _follow(self, centre: float) -> None:
        """Keep the cart in view on a track without stops: the scene is shifted by the
        drawn track's centre (it steps along with the cart, see
        :meth:`~tsla_tools.view.geometry.CartPoleGeometry.track_centre`) and a label
        says where that is."""
        if centre == self._centre:
            return
        self._centre = centre
        self._root.position = (-centre, 0.0, 0.0)
        self._track.position = (centre, 0.0, -0.005)
        self._label.position = (centre, 0.0, -0.06)
        self._label.text = f"x = {centre:+g} m"
        self._label.visible = centre != 0.0

    def set_geometry(self, geometry: CartPoleGeometry) -> None:
        """Redraw with new sizes (the plant's ``model.pole_length`` or ``track_limit``
        changed)."""
        with self._lock:
            if geometry == self.geometry:
                return
            self.geometry = g = geometry
            self._track.dimensions = (2 * g.track_half, 0.04, 0.01)
            for pole in (self._pole, self._ghost_pole):
                pole.height = g.rod_length
            self._place_stops()

    def render(self, frame: Frame) -> None:
        """Draw one frame: scene, ``#tsla-view``, in one atomic update."""
        with self._lock, self.server.atomic():
            s = frame.sample
            if s is not None:
                self._follow(self.geometry.track_centre(s.x))
                self._draw(self._pole, self._cart, s)
                length = s.effort * self.force_scale if math.isfinite(s.effort) else 0.0
                start = np.array(pose(self.geometry, s.x, s.theta).cart)
                start[0] += math.copysign(0.5 * self.geometry.cart_width, length)
                self._arrow.points = np.array([[start, start + np.array([length, 0.0, 0.0])]])
                self._arrow.visible = abs(length) >= 1e-3 and not frame.stale
            truth = frame.truth
            if truth is not None:
                self._draw(self._ghost_pole, self._ghost_cart, truth)
            for ghost in (self._ghost_pole, self._ghost_cart):
                ghost.visible = truth is not None and not frame.stale
            stale = frame.stale or s is None
            if stale != self._stale:
                self._cart.color = STALE_RGB if stale else CART_RGB
                self._stale = stale
            self._state.content = state_html(frame, self.geometry)

    # ------------------------------------------------------------------ GUI
    def _build_gui(self, controllers: list[str], controls: bool) -> None:
        gui = self.server.gui
        gui.add_markdown("**TS-LA cart-pole**: live view")
        self._state = gui.add_html(state_html(Frame(0, None, None, math.inf, True),
                                              self.geometry))
        self._loop = gui.add_html(LoopStatus().html())
        self._message = gui.add_html(message_html(None))
        if controls:
            self._build_controls(controllers)
        else:
            gui.add_markdown("*Controls are off* (a replay has no plant or mux to drive).")
        self._chart_folder = gui.add_folder("Last seconds")

    def _build_controls(self, controllers: list[str]) -> None:
        gui = self.server.gui
        with gui.add_folder("Controller"):
            self._switch = gui.add_button_group("switch to",
                                                [c.upper() for c in controllers])
            self._switch.on_click(lambda event: self._run("switch", lambda: self.actions.switch(
                controller_name(event.target.value))))
        with gui.add_folder("Disturbance"):
            self._target = gui.add_dropdown("target", TARGETS, initial_value="pole")
            self._towards = gui.add_dropdown("direction", DIRECTIONS, initial_value="+x",
                                             hint="+x: push to the right (cart) or push "
                                                  "the pole's top to the right")
            self._magnitude = gui.add_text("magnitude", "0.5",
                                           hint="N on the cart, N m on the pole; >= 0")
            self._width = gui.add_text("width [s]", "0.1")
            gui.add_button("Knock").on_click(lambda _e: self._run("knock", self._knock))
            self._power = gui.add_text("noise power", "1e-4",
                                       hint="N^2 s (cart) or N^2 m^2 s (pole)")
            self._ts = gui.add_text("noise Ts [s]", "0.01")
            gui.add_button("Noise on").on_click(lambda _e: self._run("noise", lambda: (
                self.actions.noise(noise_params(True, self._power.value, self._ts.value,
                                                self._target.value)))))
            gui.add_button("Noise off").on_click(lambda _e: self._run(
                "noise", lambda: self.actions.noise(noise_params(False))))
        gui.add_button("Reset plant").on_click(lambda _e: self._run("reset", self.actions.reset))
        self._inputs = gui.add_html(self._inputs_html())
        for field in (self._target, self._towards, self._magnitude, self._width, self._power,
                      self._ts):
            field.on_update(lambda _e: self._echo_inputs())

    def _inputs_html(self) -> str:
        """``#tsla-inputs`` (hidden): the control values as the server has them, so that a
        script can wait for a typed value to arrive before it clicks."""
        fields = {"target": self._target, "direction": self._towards,
                  "magnitude": self._magnitude, "width": self._width, "power": self._power,
                  "ts": self._ts}
        attrs = " ".join(f'data-{k}="{html.escape(str(f.value))}"' for k, f in fields.items())
        return f'<div id="tsla-inputs" {attrs} style="display:none"></div>'

    def _echo_inputs(self) -> None:
        with self._lock:
            self._inputs.content = self._inputs_html()

    def _knock(self) -> ControlResult:
        params = knock_params(self._magnitude.value, self._width.value, self._target.value,
                              self._towards.value)
        return self.actions.knock(params)

    def _run(self, action: str, call: Callable[[], ControlResult]) -> None:
        """Run a control (in viser's callback thread) and show its outcome."""
        try:
            result = call()
        except ValueError as exc:  # refused on the page (UsageError) or a bad reply
            result = ControlResult(False, action, str(exc))
        except Exception as exc:  # never leave a click without an answer on the page
            result = ControlResult(False, action, f"{type(exc).__name__}: {exc}")
        self.show(result)

    def show(self, result: ControlResult) -> None:
        with self._lock:
            self.answered += 1
            self.last_result = result
            self._message.content = message_html(result, self.answered)

    def update_loop(self, status: LoopStatus) -> None:
        with self._lock:
            self._loop.content = status.html()

    # ------------------------------------------------------------------ charts
    def update_charts(self, series: Series, truth: Series | None = None) -> None:
        """Strip charts of x [m], phi [deg] and the applied force [N]; with ``truth``,
        the exact x and phi beside the measured ones (interpolated onto the same times:
        they share stamps)."""
        with_truth = truth is not None and len(truth) > 1
        with self._lock:
            if with_truth != self._charts_truth:
                self._make_charts(with_truth)
            t = series.t
            columns: list[tuple[FloatArray, ...]] = [(series.x,), (np.degrees(series.phi),),
                                                     (series.force,)]
            if with_truth and truth is not None and len(t):
                columns[0] += (np.interp(t, truth.t, truth.x),)
                columns[1] += (np.degrees(np.interp(t, truth.t, truth.phi)),)
            for chart, cols in zip(self._charts, columns):
                chart.data = (t, *cols)

    def _make_charts(self, with_truth: bool) -> None:
        for chart in self._charts:
            chart.remove()
        self._charts = []
        specs = [("x [m]", "#2866dc"), ("phi [deg]", "#e61e14"), ("force [N]", "#1ea03c")]
        with self._chart_folder:
            for i, (label, color) in enumerate(specs):
                series: list[uplot.Series] = [{"label": "t [s]"},
                                              {"label": label, "stroke": color, "width": 1.5}]
                if with_truth and i < 2:
                    series.append({"label": "true", "stroke": "#888888", "width": 1.0,
                                   "dash": (4, 4)})
                empty = tuple(np.zeros(0) for _ in series)
                self._charts.append(self.server.gui.add_uplot(
                    empty, tuple(series), title=label, height=140,
                    scales={"x": {"time": False}}, order=i))
        self._charts_truth = with_truth
