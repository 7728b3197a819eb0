"""LatencyLog: send times of recent samples, the latencies of their commands, the histogram."""

from __future__ import annotations

import pytest

from tsla_plant.latency import DELAY_BINS, HIST_EDGES_MS, RING, LatencyLog, delay_summary


def test_latencies_window_and_histogram_by_hand() -> None:
    log = LatencyLog()
    for k in range(10):
        log.sent(k, k * 1_000_000, 100.0 + k * 1e-3)
    log.received(9_000_000, 100.009 + 0.0004, 9)  # the current sample: 0.4 ms
    log.received(2_000_000, 100.002 + 0.0030, 9)  # an older one (linear look-up): 3 ms
    log.received(77, 101.0, 9)  # never sent: not timed
    got = log.take_window()
    assert got["latency_samples"] == 2
    assert got["latency_ms_max"] == pytest.approx(3.0, abs=1e-6)
    edges, counts = got["latency_hist_ms"].split(";")
    assert [float(e) for e in edges.split(",")] == pytest.approx(HIST_EDGES_MS, rel=1e-5)
    counts_i = [int(c) for c in counts.split(",")]
    # 0.4 ms falls in [0.3749, 0.4217), 3 ms in [2.6667, 3.0] ... by the log-spaced edges
    hit = [i for i, c in enumerate(counts_i) if c]
    assert [HIST_EDGES_MS[i] <= v < HIST_EDGES_MS[i + 1] for i, v in zip(hit, (0.4, 3.0))] \
        == [True, True]
    assert log.take_window()["latency_samples"] == 0  # the window restarts; the histogram not
    assert sum(int(c) for c in log.take_window()["latency_hist_ms"].split(";")[1].split(",")) == 2


def test_a_sample_that_left_the_ring_is_not_timed() -> None:
    log = LatencyLog()
    for k in range(RING + 1):
        log.sent(k, k, float(k))
    log.received(0, 1e6, RING)  # sample 0's slot now holds sample RING
    assert log.take_window()["latency_samples"] == 0


def test_the_delay_in_ticks_counts_the_ticks_until_the_command_is_applied() -> None:
    """A command for sample k arriving while n is the newest sample is applied over the
    tick n -> n + 1: its delay is n + 1 - k ticks (by hand for each command below)."""
    log = LatencyLog()
    for k in range(40):
        log.sent(k, k * 1_000_000, k * 1e-3)
    log.received(20_000_000, 0.0205, 20)  # before the next tick: 1
    log.received(21_000_000, 0.0215, 21)  # 1
    log.received(21_000_000, 0.0225, 22)  # the same sample's, a tick later: 2
    log.received(19_000_000, 0.0225, 22)  # 4
    log.received(5_000_000, 0.0395, 39)  # 35: the last bin ("10+")
    got = log.take_window()
    assert got["delay_next_tick_share"] == 0.4
    assert got["delay_ticks_median"] == 2  # sorted 1, 1, 2, 4, 35
    assert got["delay_ticks_p99"] == 4  # the 99th percentile by index: floor(0.99 * 4) = 3
    hist = dict(kv.split(":") for kv in got["delay_ticks_hist"].split(","))
    assert list(hist) == [*(str(d) for d in range(1, DELAY_BINS)), f"{DELAY_BINS}+"]
    assert {d: int(c) for d, c in hist.items() if int(c)} == {"1": 2, "2": 1, "4": 1,
                                                              f"{DELAY_BINS}+": 1}
    empty = log.take_window()  # the window restarts, the histogram goes on
    assert empty["delay_ticks_median"] == -1 and empty["delay_ticks_hist"] == \
        got["delay_ticks_hist"]


@pytest.mark.parametrize(("values", "text"), [
    ({"delay_ticks_median": "1", "delay_ticks_p99": "1", "delay_next_tick_share": "0.987"},
     "1 tick (99 % next)"),
    ({"delay_ticks_median": "1", "delay_ticks_p99": "3", "delay_next_tick_share": "0.64"},
     "1 tick median, p99 3 (64 % next)"),
    ({"delay_ticks_median": "2", "delay_ticks_p99": "2", "delay_next_tick_share": "0.0"},
     "2 ticks (0 % next)"),
    ({"delay_ticks_median": "-1", "delay_ticks_p99": "-1", "delay_next_tick_share": "nan"},
     "?"),
    ({}, "?"),
    ({"delay_ticks_median": "x"}, "?"),
])
def test_the_delay_summary_reads_the_diagnostics_values(values: dict[str, str],
                                                        text: str) -> None:
    assert delay_summary(values) == text
