"""The view's server: the page on a viser server, drawn at the display rate (no ROS import).

Messages go into :class:`~tsla_tools.view.buffer.StateBuffer` s as they arrive; one
thread samples them every 1/fps s and redraws only when the newest sample (or the "no
data" state) changed, so the cost of the page does not depend on the plant rate. The
same thread calls ``on_frame`` (the node publishes its markers there), so the markers are
the frames the page shows.
"""

from __future__ import annotations

import contextlib
import io
import ipaddress
import math
import socket
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from tsla_tools.errors import UsageError
from tsla_tools.view.buffer import StateBuffer
from tsla_tools.view.controls import Actions
from tsla_tools.view.geometry import CartPoleGeometry
from tsla_tools.view.page import Frame, ViewPage
from tsla_tools.view.status import StatusBoard

Log = Callable[[str], None]


@dataclass(frozen=True)
class Binding:
    """Where the page is served.

    Attributes
    ----------
    host : str
        The address bound (as given: ``127.0.0.1``, ``0.0.0.0``, a host name).
    port : int
        The port bound (the next free one if the requested one was taken).
    requested_port : int
        The port asked for (0: any).
    loopback : bool
        Only this machine can connect.
    """

    host: str
    port: int
    requested_port: int
    loopback: bool

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{self.port}/"

    def describe(self) -> str:
        """The line printed at start-up: where, and who can reach it."""
        moved = (f" (port {self.requested_port} was taken)"
                 if self.requested_port and self.requested_port != self.port else "")
        if self.loopback:
            who = f"bound to {self.host}: this machine only"
        else:
            who = (f"bound to {self.host}: reachable from other machines, with no "
                   "authentication (anyone who reaches it can switch controllers, knock the "
                   "pendulum and reset the plant)")
        return f"tsla view: serving {self.url}{moved}; {who}"


def check_bind(host: str) -> bool:
    """Refuse an address this machine cannot listen on; return whether it is loopback.

    Raises
    ------
    UsageError
        Naming the address and what to use instead.
    """
    hint = "use 127.0.0.1 (this machine only, the default) or 0.0.0.0 (every interface)"
    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise UsageError(f"bind={host!r} is not an address: {exc}; {hint}") from None
    errors = []
    for family, kind, proto, _, addr in infos:
        try:
            with socket.socket(family, kind, proto) as probe:
                probe.bind(addr)
        except OSError as exc:
            errors.append(str(exc))
            continue
        return all(ipaddress.ip_address(i[4][0]).is_loopback for i in infos)
    raise UsageError(f"bind={host!r}: this machine cannot listen there ({errors[0]}); {hint}")


class ViewServer:
    """The served page and its display loop.

    Parameters
    ----------
    actions : Actions
        What the page's controls call.
    controllers : sequence of str
        One button each.
    bind, port : str, int
        Where to serve (``port`` 0: any free port).
    fps, chart_rate : float
        Display rate and strip-chart refresh rate [Hz].
    window : float
        Strip-chart span [s] (plant time).
    stale_after : float
        "No data" after this much wall time without ``joint_states`` [s].
    geometry : CartPoleGeometry
        Sizes drawn (:meth:`set_geometry` changes them).
    force_scale : float
        Force arrow length per newton [m/N].
    controls : bool
        Show the page's controls (off for a replay).
    on_frame : callable, optional
        ``on_frame(frame, geometry)`` after each drawn frame with a fresh sample.
    log : callable, optional
        Where a failed frame is reported (once per distinct error).
    """

    def __init__(self, actions: Actions, controllers: Sequence[str], *,
                 bind: str = "127.0.0.1", port: int = 8080, fps: float = 30.0,
                 chart_rate: float = 5.0, window: float = 10.0, stale_after: float = 0.5,
                 geometry: CartPoleGeometry | None = None, force_scale: float = 0.02,
                 controls: bool = True,
                 on_frame: Callable[[Frame, CartPoleGeometry], None] | None = None,
                 log: Log | None = None) -> None:
        loopback = check_bind(bind)
        import viser

        self.fps, self.chart_rate, self.stale_after = fps, chart_rate, stale_after
        self.geometry = geometry or CartPoleGeometry()
        self.joint = StateBuffer(window)
        self.truth = StateBuffer(window)
        self.board = StatusBoard()
        self.on_frame = on_frame
        self.log = log or (lambda _text: None)
        self.frames = 0
        self._errors: set[str] = set()
        self._stop = threading.Event()
        with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: we print our own
            self.server = viser.ViserServer(host=bind, port=port, verbose=False)
        # viser can open a public share tunnel when a client asks for one: never from here
        setattr(self.server, "request_share_url", self._refuse_share)  # noqa: B010
        self.binding = Binding(bind, int(self.server.get_port()), port, loopback)
        self.page = ViewPage(self.server, self.geometry, actions, controllers, force_scale,
                             controls)
        self._thread = threading.Thread(target=self._loop, name="tsla-view-display",
                                        daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return self.binding.url

    def _refuse_share(self, *_args: object, **_kwargs: object) -> None:
        self.log("a client asked for a public share URL: refused (the page is served on "
                 f"{self.binding.host} only)")

    def set_geometry(self, geometry: CartPoleGeometry) -> None:
        self.geometry = geometry
        self.page.set_geometry(geometry)

    def frame(self, now: float) -> Frame:
        """What the page shows at wall time ``now`` (``time.monotonic``)."""
        sample, age = self.joint.latest(), self.joint.age(now)
        truth = self.truth.latest() if self.truth.age(now) <= self.stale_after else None
        return Frame(self.frames, sample, truth, age, age > self.stale_after)

    def _loop(self) -> None:
        period, chart_period = 1.0 / self.fps, 1.0 / self.chart_rate
        next_frame = next_chart = next_status = time.monotonic()
        shown: tuple[int | None, int | None, bool, float | None] | None = None
        charted: tuple[int, int, bool] | None = None
        reported = ""
        while not self._stop.wait(max(0.0, next_frame - time.monotonic())):
            now = time.monotonic()
            next_frame = max(next_frame + period, now)  # behind: drop frames, no burst
            try:
                frame = self.frame(now)
                key = (frame.sample.stamp_ns if frame.sample else None,
                       frame.truth.stamp_ns if frame.truth else None, frame.stale,
                       round(frame.age, 1) if frame.stale and math.isfinite(frame.age)
                       else None)
                if key != shown:
                    self.frames += 1
                    frame = Frame(self.frames, frame.sample, frame.truth, frame.age,
                                  frame.stale)
                    self.page.render(frame)
                    shown = key
                    if self.on_frame is not None and frame.sample is not None and \
                            not frame.stale:
                        self.on_frame(frame, self.geometry)
                counts = (self.joint.count, self.truth.count, frame.truth is None)
                if now >= next_chart and counts != charted:  # redraw only what changed
                    next_chart, charted = now + chart_period, counts
                    truth = self.truth.series() if frame.truth is not None else None
                    self.page.update_charts(self.joint.series(), truth)
                status = self.board.snapshot()
                if now >= next_status and status.html() != reported:
                    next_status, reported = now + 0.5, status.html()
                    self.page.update_loop(status)
            except Exception as exc:  # a frame must never stop the display loop
                text = f"{type(exc).__name__}: {exc}"
                if text not in self._errors:
                    self._errors.add(text)
                    self.log(f"display frame failed: {text}")

    def stop(self) -> None:
        """Stop drawing and close the server (idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.server.stop()
