"""What the page says about the loop: the diagnostics of the plant and the mux, the active
controller, the geometry's origin (no ROS import).

The plant publishes ``tsla/plant`` (keys ``rate_hz_achieved``, ``rate_hz_target``,
``latency_ms_median``, ``latency_ms_p99``, ``tripped``, ``mode`` ...) and the mux
``tsla/mux`` (``active``, ``selected``, ``fallback_engaged``), once a second each, as
``diagnostic_msgs/KeyValue`` strings.
"""

from __future__ import annotations

import html
import math
import threading
from dataclasses import asdict, dataclass

from tsla_msgs_py.formats import JsonObject
from tsla_plant.latency import delay_summary
from tsla_tools.analysis.strict_json import Fields

PLANT_STATUS = "tsla/plant"
MUX_STATUS = "tsla/mux"
LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


def _number(text: str | None) -> float:
    try:
        return float(text) if text is not None else math.nan
    except ValueError:
        return math.nan


def _fmt(value: float, digits: int = 1, unit: str = "") -> str:
    return "–" if not math.isfinite(value) else f"{value:.{digits}f}{unit}"


@dataclass(frozen=True)
class LoopStatus:
    """A snapshot of what the diagnostics said (NaN / "" = not heard yet).

    Attributes
    ----------
    rate_hz, rate_target_hz : float
        Achieved and target loop rate [Hz].
    latency_median_ms, latency_p99_ms : float
        Control latency, sample publish -> command arrival [ms].
    delay : str
        The loop's delay in ticks (:func:`tsla_plant.latency.delay_summary`).
    plant_level, plant_message : str
        ``OK``/``WARN``/``ERROR`` and the plant's message (``running``, ``track limit
        tripped`` ...).
    mode : str
        ``realtime`` or ``lockstep``.
    active, selected : str
        The mux's active controller and the one that actually drives (the fallback while
        the active one is stale).
    fallback_engaged : bool or None
        None until the mux has reported.
    mux_alarm : str
        What the mux warns of, ``""`` if nothing: the driving controller is silent with no
        one to take over, or no node publishes for the active controller.
    """

    rate_hz: float = math.nan
    rate_target_hz: float = math.nan
    latency_median_ms: float = math.nan
    latency_p99_ms: float = math.nan
    delay: str = ""
    plant_level: str = ""
    plant_message: str = ""
    mode: str = ""
    active: str = ""
    selected: str = ""
    fallback_engaged: bool | None = None
    mux_alarm: str = ""

    def to_dict(self) -> JsonObject:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: JsonObject) -> LoopStatus:
        f = Fields(data, source="loop status")
        engaged = f.raw("fallback_engaged", None)
        out = cls(rate_hz=f.float_("rate_hz", math.nan),
                  rate_target_hz=f.float_("rate_target_hz", math.nan),
                  latency_median_ms=f.float_("latency_median_ms", math.nan),
                  latency_p99_ms=f.float_("latency_p99_ms", math.nan),
                  delay=f.str_("delay", ""), plant_level=f.str_("plant_level", ""),
                  plant_message=f.str_("plant_message", ""), mode=f.str_("mode", ""),
                  active=f.str_("active", ""), selected=f.str_("selected", ""),
                  fallback_engaged=None if engaged is None else f.bool_("fallback_engaged"),
                  mux_alarm=f.str_("mux_alarm", ""))
        f.done()
        return out

    def html(self) -> str:
        """The page's loop panel (``#tsla-loop``; data attributes for tests and tools)."""
        esc = html.escape
        drives = self.selected or self.active or "?"
        fallback = (" <b style='color:#c0392b'>(fallback engaged)</b>"
                    if self.fallback_engaged else "")
        rows = [
            f"controller: <b>{esc(self.active or '?')}</b>; driving: {esc(drives)}{fallback}",
            f"rate {_fmt(self.rate_hz)} / {_fmt(self.rate_target_hz, 0)} Hz; latency median "
            f"{_fmt(self.latency_median_ms, 3)} ms, p99 {_fmt(self.latency_p99_ms, 3)} ms; "
            f"delay {esc(self.delay or '?')}",
            f"plant: {esc(self.plant_level or '?')} {esc(self.plant_message)}"
            + (f" ({esc(self.mode)})" if self.mode else ""),
        ]
        if self.mux_alarm:
            rows.append(f"<b style='color:#c0392b'>{esc(self.mux_alarm)}</b>")
        attrs = (f'data-active="{esc(self.active)}" data-selected="{esc(self.selected)}" '
                 f'data-fallback="{int(bool(self.fallback_engaged))}" '
                 f'data-mux-alarm="{esc(self.mux_alarm)}" '
                 f'data-rate-hz="{self.rate_hz}" data-latency-median-ms='
                 f'"{self.latency_median_ms}" data-latency-p99-ms="{self.latency_p99_ms}" '
                 f'data-delay="{esc(self.delay)}"')
        return (f'<div id="tsla-loop" {attrs} style="font-size:0.85em;line-height:1.5">'
                + "<br>".join(rows) + "</div>")


def mux_alarm(values: dict[str, str]) -> str:
    """The mux's warning in one line (``""``: none): a silent driving controller, or an
    active controller no node publishes for (the mux's diagnostics values)."""
    if values.get("driver_silent", "").strip().lower() == "true":
        return (f"{values.get('silent_controller', '?')} is silent: no controller drives "
                "the plant")
    active = values.get("switch_pending") or values.get("active", "")  # the one asked for
    if active and active != "none" and values.get(f"{active}_writers") == "0":
        return f"no node publishes for the active controller {active}"
    return ""


class StatusBoard:
    """Collects diagnostics and the latched active controller (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._status = LoopStatus()

    def on_status(self, name: str, level: int, message: str, values: dict[str, str]) -> None:
        """One ``DiagnosticStatus``; statuses other than the plant's and the mux's are
        ignored."""
        with self._lock:
            s = self._status
            if name == PLANT_STATUS:
                self._status = LoopStatus(
                    rate_hz=_number(values.get("rate_hz_achieved")),
                    rate_target_hz=_number(values.get("rate_hz_target")),
                    latency_median_ms=_number(values.get("latency_ms_median")),
                    latency_p99_ms=_number(values.get("latency_ms_p99")),
                    delay=delay_summary(values),
                    plant_level=LEVELS.get(int(level), str(level)), plant_message=message,
                    mode=values.get("mode", ""), active=s.active, selected=s.selected,
                    fallback_engaged=s.fallback_engaged, mux_alarm=s.mux_alarm)
            elif name == MUX_STATUS:
                fallback = values.get("fallback_engaged")
                self._status = LoopStatus(
                    **{**asdict(s), "active": values.get("active", s.active),
                       "selected": values.get("selected", s.selected),
                       "fallback_engaged": (None if fallback is None
                                            else fallback.strip().lower() == "true"),
                       "mux_alarm": mux_alarm(values)})

    def on_active(self, name: str) -> None:
        """The mux's latched ``controllers/active`` (who drives, at once, not once a
        second)."""
        with self._lock:
            self._status = LoopStatus(**{**asdict(self._status), "selected": name})

    def set_active(self, name: str) -> None:
        """The mux accepted ``active = name`` (shown before its next diagnostics)."""
        with self._lock:
            self._status = LoopStatus(**{**asdict(self._status), "active": name})

    def snapshot(self) -> LoopStatus:
        with self._lock:
            return self._status
