"""LatencyLog: send times of recent samples, the latencies of their commands, the histogram."""

from __future__ import annotations

import pytest

from tsla_plant.latency import HIST_EDGES_MS, RING, LatencyLog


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
