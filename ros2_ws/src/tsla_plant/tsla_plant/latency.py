"""The plant's control latency: sample published -> command back at the plant (no ROS).

:class:`LatencyLog` keeps the wall time at which each of the last :data:`RING` samples was
sent, and, for every command that comes back, the interval since its sample was sent: the
window's values (median, p99, max for the diagnostics) and a cumulative histogram over
:data:`HIST_EDGES_MS`.
"""

from __future__ import annotations

import bisect
import math

RING = 512
"""Published samples whose send time is kept for the latency of their commands."""
HIST_EDGES_MS: tuple[float, ...] = tuple(round(0.05 * 10 ** (i / 8), 4) for i in range(41))
"""Latency histogram bin edges [ms], log-spaced from 0.05 ms to 5 s (8 per decade)."""


class LatencyLog:
    """Send times of recent samples and the latencies of their commands [s]."""

    def __init__(self) -> None:
        self._sent_wall = [math.nan] * RING
        self._sent_stamp = [-1] * RING
        self._window: list[float] = []
        self._hist = [0] * (len(HIST_EDGES_MS) - 1)

    def sent(self, k: int, stamp: int, wall: float) -> None:
        """Sample ``k`` (stamp [ns]) went out at ``wall`` [s]."""
        i = k % RING
        self._sent_stamp[i], self._sent_wall[i] = stamp, wall

    def received(self, stamp: int, wall: float, k: int) -> None:
        """A command for ``stamp`` came back at ``wall``; ``k`` is the current tick (where
        to look first). A stamp no longer in the ring is not timed."""
        i = self._slot(stamp, k)
        if i is None:
            return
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
        """The diagnostics' latency values since the last call [ms], and the histogram."""
        lat, self._window = sorted(self._window), []
        return {
            "latency_samples": len(lat),
            "latency_ms_median": round(1e3 * lat[len(lat) // 2], 4) if lat else math.nan,
            "latency_ms_p99": (round(1e3 * lat[int(0.99 * (len(lat) - 1))], 4)
                               if lat else math.nan),
            "latency_ms_max": round(1e3 * lat[-1], 4) if lat else math.nan,
            "latency_hist_ms": (",".join(f"{e:g}" for e in HIST_EDGES_MS) + ";"
                                + ",".join(str(c) for c in self._hist))}
