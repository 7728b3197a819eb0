r"""The plant's control latency: sample published -> command back at the plant (no ROS).

:class:`LatencyLog` keeps the wall time at which each of the last :data:`RING` samples was
sent, and, for every command that comes back, the interval since its sample was sent: the
window's values (median, p99, max for the diagnostics) and a cumulative histogram over
:data:`HIST_EDGES_MS`.

The same commands give the loop's delay in ticks: a command for sample ``k`` that arrives
while ``n`` is the newest sample is applied over the next tick, ``n -> n + 1``, so its delay
is

.. math::

    d = n + 1 - k \quad [\text{ticks}],

1 when it came back before the next tick (what a hardware loop, read -> compute -> write
in one period, does), more when later ticks went out with an older command. In lockstep
``d`` is 1 by construction (the plant waits for it). The window's share of ``d = 1`` and a
cumulative histogram over ``1 .. DELAY_BINS`` (the last bin: that many or more) go on the
diagnostics.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping

RING = 512
"""Published samples whose send time is kept for the latency of their commands."""
HIST_EDGES_MS: tuple[float, ...] = tuple(round(0.05 * 10 ** (i / 8), 4) for i in range(41))
"""Latency histogram bin edges [ms], log-spaced from 0.05 ms to 5 s (8 per decade)."""
DELAY_BINS = 10
"""Delay histogram bins [ticks]: 1, 2, ..., ``DELAY_BINS`` (and more)."""


class LatencyLog:
    """Send times of recent samples and the latencies of their commands [s]."""

    def __init__(self) -> None:
        self._sent_wall = [math.nan] * RING
        self._sent_stamp = [-1] * RING
        self._sent_tick = [-1] * RING
        self._window: list[float] = []
        self._hist = [0] * (len(HIST_EDGES_MS) - 1)
        self._ticks_window: list[int] = []
        self._ticks_hist = [0] * DELAY_BINS

    def sent(self, k: int, stamp: int, wall: float) -> None:
        """Sample ``k`` (stamp [ns]) went out at ``wall`` [s]."""
        i = k % RING
        self._sent_stamp[i], self._sent_wall[i], self._sent_tick[i] = stamp, wall, k

    def received(self, stamp: int, wall: float, k: int) -> None:
        """A command for ``stamp`` came back at ``wall``; ``k`` is the current tick, the
        newest sample's index (where to look first). A stamp no longer in the ring is not
        timed."""
        i = self._slot(stamp, k)
        if i is None:
            return
        ticks = k + 1 - self._sent_tick[i]  # applied over the tick k -> k + 1
        if ticks >= 1:
            self._ticks_window.append(ticks)
            self._ticks_hist[min(ticks, DELAY_BINS) - 1] += 1
        seconds = wall - self._sent_wall[i]
        if not math.isfinite(seconds) or seconds < 0:
            return
        self._window.append(seconds)
        j = bisect.bisect_right(HIST_EDGES_MS, 1e3 * seconds) - 1
        self._hist[min(max(j, 0), len(self._hist) - 1)] += 1

    def _slot(self, stamp: int, k: int) -> int | None:
        for kk in (k, k - 1):
            i = kk % RING
            if self._sent_stamp[i] == stamp:
                return i
        for i, s in enumerate(self._sent_stamp):  # older samples (rare): a linear look-up
            if s == stamp:
                return i
        return None

    def take_window(self) -> dict[str, float | int | str]:
        """The diagnostics' latency values since the last call [ms], the delay in ticks
        (the window's share of 1, median, p99; see the module docstring), and the
        histograms since the start."""
        lat, self._window = sorted(self._window), []
        ticks, self._ticks_window = sorted(self._ticks_window), []
        return {
            "delay_next_tick_share": (round(sum(1 for d in ticks if d == 1) / len(ticks), 4)
                                      if ticks else math.nan),
            "delay_ticks_median": ticks[len(ticks) // 2] if ticks else -1,
            "delay_ticks_p99": ticks[int(0.99 * (len(ticks) - 1))] if ticks else -1,
            "delay_ticks_hist": ",".join(
                f"{d}{'+' if d == DELAY_BINS else ''}:{c}"
                for d, c in enumerate(self._ticks_hist, start=1)),
            "latency_samples": len(lat),
            "latency_ms_median": round(1e3 * lat[len(lat) // 2], 4) if lat else math.nan,
            "latency_ms_p99": (round(1e3 * lat[int(0.99 * (len(lat) - 1))], 4)
                               if lat else math.nan),
            "latency_ms_max": round(1e3 * lat[-1], 4) if lat else math.nan,
            "latency_hist_ms": (",".join(f"{e:g}" for e in HIST_EDGES_MS) + ";"
                                + ",".join(str(c) for c in self._hist))}


def delay_summary(values: Mapping[str, str]) -> str:
    """The loop's delay in ticks in a few words, from the plant's diagnostics values
    (:meth:`LatencyLog.take_window`'s keys, as strings): ``1 tick (98 % next)``,
    ``1 tick median, p99 3 (64 % next)``; ``?`` before a command was timed."""
    try:
        median = int(float(values.get("delay_ticks_median", "-1")))
        p99 = int(float(values.get("delay_ticks_p99", "-1")))
        share = float(values.get("delay_next_tick_share", "nan"))
    except ValueError:
        return "?"
    if median < 1 or not math.isfinite(share):
        return "?"
    text = f"{median} tick{'s' if median > 1 else ''}"
    if p99 > median:
        text += f" median, p99 {p99}"
    return f"{text} ({100 * share:.0f} % next)"
