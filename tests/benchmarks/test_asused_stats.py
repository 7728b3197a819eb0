"""The as-used bench's figures from the plant's diagnostics, and the stop of its processes.

The diagnostics are made by the plant's own :class:`tsla_plant.latency.LatencyLog` from
hand-chosen delays and latencies; the figures are checked against those lists, sorted by
hand, and against the plant's own window figures for the same commands.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import asused_procs
from asused_stats import (
    hist_text,
    parse_delay_hist,
    parse_latency_hist,
    summarise,
)

from tsla_plant.latency import DELAY_BINS, LatencyLog

BIN_RATIO = 10 ** (1 / 8)
"""Width of a bin of the plant's latency histogram (8 a decade), as a ratio."""


def _commands(log: LatencyLog, first: int, delays: list[int], lat_ms: list[float]) -> int:
    """Samples ``first, first + 1, ...``, each answered ``delay`` ticks later, ``lat_ms``
    after it went out; returns the next sample number."""
    k = first
    for d, ms in zip(delays, lat_ms):
        log.sent(k, k, k * 1e-3)
        log.received(k, k * 1e-3 + ms * 1e-3, k + d - 1)  # applied over tick k+d-1 -> k+d
        k += 1
    return k


def _row(log: LatencyLog, **counters: float) -> dict[str, str]:
    base = {"ticks": 0, "sim_time": 0.0, "rate_hz_target": 1000.0, "rate_hz_achieved": 1000.0,
            "deadline_misses": 0, "watchdog_trips": 0, "max_abs_phi_deg_window": 0.0}
    return {k: str(v) for k, v in {**base, **counters, **log.take_window()}.items()}


def test_delay_figures_cover_the_window_only_and_match_the_sorted_commands() -> None:
    log = LatencyLog()
    k = _commands(log, 0, [5] * 50, [9.0] * 50)  # before the window: must not count
    first = _row(log, ticks=k)
    delays = [1] * 970 + [2] * 25 + [3] * 4 + [12]
    lat = [0.3 + 0.004 * i for i in range(1000)]  # 0.3 .. 4.3 ms, one each
    k = _commands(log, k, delays, lat)
    last = _row(log, ticks=k)
    s = summarise([first, last], [0.0, 1.0])

    by_hand = sorted(delays)
    assert s.delay_counts == (970, 25, 4, 0, 0, 0, 0, 0, 0, 1)  # 12 in the open last bin
    assert len(s.delay_counts) == DELAY_BINS
    assert s.next_tick_share == pytest.approx(0.97)
    assert s.delay_ticks_p50 == by_hand[500] == 1
    assert s.delay_ticks_p99 == by_hand[989] == 2  # int(0.99 * 999) = 989
    # the plant's own figures for the same window agree
    assert s.delay_ticks_p50 == int(last["delay_ticks_median"])
    assert s.delay_ticks_p99 == int(last["delay_ticks_p99"])
    assert s.timed_share == pytest.approx(1000 / 1000)
    exact = sorted(lat)
    for got, want in ((s.delay_ms_p50, exact[500]), (s.delay_ms_p99, exact[989])):
        assert want / BIN_RATIO <= got <= want * BIN_RATIO  # within the bin it falls in
    assert float(last["latency_ms_median"]) == pytest.approx(exact[500], abs=1e-3)


def test_rate_misses_and_steps_come_from_the_counters_over_the_window() -> None:
    log = LatencyLog()
    rows = [_row(log, ticks=1000, sim_time=1.0, deadline_misses=2, rate_hz_achieved=900.0),
            _row(log, ticks=1990, sim_time=1.99, deadline_misses=7, rate_hz_achieved=990.0,
                 watchdog_trips=1),
            _row(log, ticks=2985, sim_time=2.985, deadline_misses=12, rate_hz_achieved=995.0,
                 watchdog_trips=1, max_abs_phi_deg_window=0.4)]
    s = summarise(rows, [10.0, 11.0, 12.0])
    assert s.windows == 2 and s.ticks == 1985
    assert s.miss_share == pytest.approx(10 / 1985)
    assert s.steps_per_s == pytest.approx(1985 / 2.0)
    # the first row's window came before the measured one: 900 Hz is not a window of it
    assert (s.rate_median_hz, s.rate_min_hz) == (pytest.approx(992.5), 990.0)
    assert s.watchdog_trips == 1 and s.max_abs_phi_deg == 0.4
    assert math.isnan(s.next_tick_share) and s.delay_ticks_p99 == -1  # no command timed
    assert hist_text(s.delay_counts) == "no command timed"


def test_bad_diagnostics_are_refused_naming_what_is_wrong() -> None:
    log = LatencyLog()
    row = _row(log, ticks=10)
    with pytest.raises(ValueError, match="need 2 or more"):
        summarise([row], [0.0])
    with pytest.raises(ValueError, match="'deadline_misses'"):
        summarise([row, {k: v for k, v in row.items() if k != "deadline_misses"}], [0.0, 1.0])
    with pytest.raises(ValueError, match="'3:5' is not '2:COUNT'"):
        parse_delay_hist("1:3,3:5")
    with pytest.raises(ValueError, match="one edge more"):
        parse_latency_hist("0.1,0.2;1,2")
    later = dict(row, delay_ticks_hist="1:0,2:0,3:0,4:0,5:0,6:0,7:0,8:0,9:0,10+:0")
    ahead = dict(row, delay_ticks_hist="1:4,2:0,3:0,4:0,5:0,6:0,7:0,8:0,9:0,10+:0")
    with pytest.raises(ValueError, match="restarted"):
        summarise([ahead, later], [0.0, 1.0])


def test_hist_text_gives_shares_up_to_the_last_used_bin() -> None:
    assert hist_text([3, 1, 0, 0]) == "1: 75.0 %, 2: 25.0 %"
    assert hist_text([1, 0, 0, 1]) == "1: 50.0 %, 2: 0.0 %, 3: 0.0 %, 4+: 50.0 %"


def test_stop_kills_what_ignores_sigint_and_what_it_left_behind(tmp_path, monkeypatch) -> None:
    """A process that ignores SIGINT, with a child in a session of its own (out of reach of
    a kill of the parent's group): both are gone after stop_all, and both kills are said."""
    monkeypatch.setattr(asused_procs, "STOP_WAIT_S", 1.0)
    monkeypatch.setattr(asused_procs, "KILLED_WAIT_S", 0.5)
    procs = asused_procs.Procs(tmp_path)
    stubborn = ("import signal, subprocess, sys, time; signal.signal(signal.SIGINT, "
                "signal.SIG_IGN); c = subprocess.Popen([sys.executable, '-c', 'import signal, "
                "time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(60)'], "
                "start_new_session=True); print(c.pid, flush=True); time.sleep(60)")
    parent = procs.start("stubborn", [sys.executable, "-c", stubborn])
    deadline = time.monotonic() + 30
    while not procs.output("stubborn").strip() and time.monotonic() < deadline:
        time.sleep(0.05)
    child = int(procs.output("stubborn").split()[0])
    procs.watch()
    notes = procs.stop_all()
    assert parent.returncode is not None
    deadline = time.monotonic() + 10  # SIGKILL is delivered when the child next runs
    while asused_procs._stat(child) is not None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert asused_procs._stat(child) is None  # gone (or a zombie of init's)
    assert [n.split()[0:2] for n in notes] == [["killed", "stubborn"], ["killed", "pid"]]
    assert f"pid {child}" in notes[1]
    assert procs.stop_all() == []  # once only


def test_cpu_per_role_agrees_with_psutil_and_names_a_node_by_its_name_or_module(tmp_path) -> None:
    import psutil

    # a process named like a node (python -m ..._node) that burns CPU, then idles
    pkg = tmp_path / "fakepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "burner_node.py").write_text(
        "import time\nend = time.process_time() + 0.4\n"
        "while time.process_time() < end:\n    pass\nprint('ready', flush=True)\n"
        "time.sleep(60)\n")
    procs = asused_procs.Procs(tmp_path)
    # the parent runs the node as ``python -m`` would, so that its cmdline has -m
    # and a second one as the launcher starts a node (its name after __node:=)
    procs.start("launcher", [sys.executable, "-c",
                             "import subprocess, sys; a = subprocess.Popen([sys.executable, "
                             "'-m', 'fakepkg.burner_node', '--ros-args', '-r', '__node:=lqr'], "
                             f"cwd={str(tmp_path)!r}); subprocess.run([sys.executable, '-m', "
                             f"'fakepkg.burner_node'], cwd={str(tmp_path)!r})"])
    try:
        deadline = time.monotonic() + 30
        while procs.output("launcher").split().count("ready") < 2:
            assert time.monotonic() < deadline, procs.output("launcher")
            time.sleep(0.05)
        shares = procs.cpu_by_role()
        children = psutil.Process(procs._procs["launcher"].pid).children()
        used = {("lqr" if "__node:=lqr" in c.cmdline() else "burner"):
                c.cpu_times().user + c.cpu_times().system for c in children}
        assert set(shares) == {"launcher", "burner", "lqr"}
        for role in ("burner", "lqr"):
            assert shares[role] >= 0.35  # each burnt 0.4 s of CPU
            assert math.isclose(shares[role], used[role], abs_tol=0.02)
    finally:  # the burners idle until killed: end their session at once
        os.killpg(procs._procs["launcher"].pid, signal.SIGKILL)
        procs.stop_all()
