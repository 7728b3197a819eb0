"""The figures of a layout of :mod:`bench_asused`, from the plant's ``diagnostics`` only (no ROS).

The plant publishes its counters and its delay histograms once a second, cumulative since
its start (:mod:`tsla_plant.latency`): ``ticks``, ``deadline_misses``, ``delay_ticks_hist``
(``"1:c1,2:c2,...,10+:c10"``: commands by their delay in ticks, applied at the next tick
= 1) and ``latency_hist_ms`` (``"e0,e1,...;c0,c1,..."``: sample published -> its command
back [ms]). The figures of a measured window are the differences between its first and
its last diagnostics, so they cover every command of the window, not a median of
per-second percentiles; the achieved rate is the plant's own per-second
``rate_hz_achieved`` of each window after the first.

Quantiles follow the plant's convention on a sorted list of ``n`` values: the median is the
value at index ``n // 2``, p99 the one at ``int(0.99 * (n - 1))``. In ticks they are exact
(the last bin is open: ``DELAY_BINS`` or more); in milliseconds they fall in a bin of the
log-spaced histogram (8 bins a decade) and are placed inside it geometrically by rank.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

Row = Mapping[str, str]
"""One ``tsla/plant`` diagnostics status: key -> value, as published (strings)."""


@dataclass(frozen=True)
class LoopStats:
    """What one layout's loop did over its measured window."""

    windows: int
    """One-second diagnostics windows the figures cover."""
    wall_s: float
    """Wall time between the first and the last diagnostics [s]."""
    ticks: int
    steps_per_s: float
    """Plant steps per wall second: sim time advanced x ``rate_hz_target`` / wall [1/s]."""
    rate_median_hz: float
    rate_min_hz: float
    miss_share: float
    """Deadline misses per tick."""
    timed_share: float
    """Commands the plant timed (matched to their sample) per tick."""
    delay_counts: tuple[int, ...]
    """Commands by delay: 1, 2, ..., ``len - 1`` ticks, and the last bin that many or more."""
    next_tick_share: float
    delay_ticks_p50: int
    delay_ticks_p99: int
    delay_ms_p50: float
    delay_ms_p99: float
    watchdog_trips: int
    max_abs_phi_deg: float

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["delay_counts"] = list(self.delay_counts)
        return d


def _num(row: Row, key: str) -> float:
    try:
        return float(row[key])
    except KeyError:
        raise ValueError(f"the plant's diagnostics have no {key!r} (keys: "
                         f"{', '.join(sorted(row)) or 'none'}): is the plant older than this "
                         "bench? rebuild with `make setup`") from None
    except ValueError:
        raise ValueError(f"the plant's diagnostics value {key}={row[key]!r} is not a "
                         "number") from None


def parse_delay_hist(text: str) -> list[int]:
    """``"1:c1,2:c2,...,10+:c10"`` -> ``[c1, ..., c10]``; the bins must run 1, 2, ... in order."""
    counts = []
    for i, item in enumerate(t for t in text.split(",") if t):
        label, sep, count = item.partition(":")
        if not sep or label.rstrip("+") != str(i + 1) or not count.isdigit():
            raise ValueError(f"delay_ticks_hist {text!r}: item {item!r} is not "
                             f"'{i + 1}:COUNT' (expected '1:c1,2:c2,...,N+:cN')")
        counts.append(int(count))
    if not counts:
        raise ValueError(f"delay_ticks_hist {text!r} is empty: expected '1:c1,...,N+:cN'")
    return counts


def parse_latency_hist(text: str) -> tuple[list[float], list[int]]:
    """``"e0,e1,...;c0,c1,..."`` (bin edges [ms]; counts) -> (edges, counts), checked."""
    a, sep, b = text.partition(";")
    try:
        edges = [float(v) for v in a.split(",") if v]
        counts = [int(v) for v in b.split(",") if v]
    except ValueError:
        raise ValueError(f"latency_hist_ms {text[:80]!r}...: not 'e0,e1,...;c0,c1,...'") from None
    if not sep or len(edges) != len(counts) + 1:
        raise ValueError(f"latency_hist_ms: {len(edges)} edges for {len(counts)} counts "
                         "(expected one edge more than counts, 'e0,e1,...;c0,c1,...')")
    return edges, counts


def diff_counts(first: Sequence[int], last: Sequence[int]) -> list[int]:
    """Counts of the window between two cumulative histograms (the same bins)."""
    if len(first) != len(last):
        raise ValueError(f"histograms of {len(first)} and {len(last)} bins: the plant "
                         "restarted during the window?")
    out = [b - a for a, b in zip(first, last)]
    if any(c < 0 for c in out):
        raise ValueError(f"a cumulative histogram went down ({list(first)} -> {list(last)}): "
                         "the plant restarted during the window?")
    return out


def median_index(n: int) -> int:
    """The plant's median: index ``n // 2`` of the sorted values."""
    return n // 2


def p99_index(n: int) -> int:
    """The plant's p99: index ``int(0.99 * (n - 1))`` of the sorted values."""
    return int(0.99 * (n - 1))


def bin_of(counts: Sequence[int], index: int) -> tuple[int, int]:
    """The bin holding the ``index``-th smallest value, and its rank inside that bin."""
    seen = 0
    for i, c in enumerate(counts):
        if index < seen + c:
            return i, index - seen
        seen += c
    raise ValueError(f"index {index} beyond the {seen} values of the histogram")


def ticks_quantile(counts: Sequence[int], index: int) -> int:
    """The delay [ticks] of the ``index``-th smallest command (bin i is i + 1 ticks)."""
    return bin_of(counts, index)[0] + 1


def ms_quantile(edges: Sequence[float], counts: Sequence[int], index: int) -> float:
    """The latency [ms] of the ``index``-th smallest command, placed in its bin
    ``[lo, hi)`` geometrically by its rank ``r`` among the bin's ``c``:
    ``lo * (hi / lo) ** ((r + 0.5) / c)``."""
    i, r = bin_of(counts, index)
    lo, hi = edges[i], edges[i + 1]
    return lo * (hi / lo) ** ((r + 0.5) / counts[i])


def summarise(rows: Sequence[Row], walls: Sequence[float]) -> LoopStats:
    """The window from ``rows[0]`` to ``rows[-1]`` (the plant's diagnostics, in order, with
    the wall times they came at [s])."""
    if len(rows) < 2 or len(walls) != len(rows):
        raise ValueError(f"{len(rows)} plant diagnostics ({len(walls)} wall times) in the "
                         "window: need 2 or more, one per second; did the plant stall?")
    first, last = rows[0], rows[-1]
    ticks = int(_num(last, "ticks") - _num(first, "ticks"))
    wall = walls[-1] - walls[0]
    steps = (_num(last, "sim_time") - _num(first, "sim_time")) * _num(last, "rate_hz_target")
    rates = [_num(r, "rate_hz_achieved") for r in rows[1:]]
    delay = diff_counts(parse_delay_hist(first.get("delay_ticks_hist", "")),
                        parse_delay_hist(last.get("delay_ticks_hist", "")))
    edges, lat_last = parse_latency_hist(last.get("latency_hist_ms", ""))
    lat = diff_counts(parse_latency_hist(first.get("latency_hist_ms", ""))[1], lat_last)
    n, m = sum(delay), sum(lat)
    misses = _num(last, "deadline_misses") - _num(first, "deadline_misses")
    phis = [_num(r, "max_abs_phi_deg_window") for r in rows[1:] if "max_abs_phi_deg_window" in r]
    return LoopStats(
        windows=len(rows) - 1, wall_s=wall, ticks=ticks,
        steps_per_s=steps / wall if wall > 0 else math.nan,
        rate_median_hz=statistics.median(rates), rate_min_hz=min(rates),
        miss_share=misses / ticks if ticks > 0 else math.nan,
        timed_share=n / ticks if ticks > 0 else math.nan,
        delay_counts=tuple(delay),
        next_tick_share=delay[0] / n if n else math.nan,
        delay_ticks_p50=ticks_quantile(delay, median_index(n)) if n else -1,
        delay_ticks_p99=ticks_quantile(delay, p99_index(n)) if n else -1,
        delay_ms_p50=ms_quantile(edges, lat, median_index(m)) if m else math.nan,
        delay_ms_p99=ms_quantile(edges, lat, p99_index(m)) if m else math.nan,
        watchdog_trips=int(_num(last, "watchdog_trips") - _num(first, "watchdog_trips")),
        max_abs_phi_deg=max(phis) if phis else math.nan)


def hist_text(counts: Sequence[int]) -> str:
    """The delay histogram as shares: ``1: 97.2 %, 2: 2.5 %, ..., 10+: 0.1 %`` (empty bins
    after the last non-empty one are left out)."""
    n = sum(counts)
    if not n:
        return "no command timed"
    last = max(i for i, c in enumerate(counts) if c)
    return ", ".join(f"{i + 1}{'+' if i == len(counts) - 1 else ''}: {100 * c / n:.1f} %"
                     for i, c in enumerate(counts[:last + 1]))
