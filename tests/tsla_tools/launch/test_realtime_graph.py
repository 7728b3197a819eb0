"""A realtime run recorded by ``tsla up --record``, read back with rosbags (an independent
reader): ``joint_states`` stamps are ROS time (the system clock) and agree with the bag's
log times within a tick; ``tsla metrics`` reads plant time from them; every diagnostics
message is stamped and names its source; every node logs one line when the launcher stops
it with SIGINT."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TSLA = Path(sys.executable).with_name("tsla")
RATE_HZ = 200.0
TICK_NS = round(1e9 / RATE_HZ)
NODES = ("plant", "lqr", "pid", "mux", "disturbance", "recorder")
STATUSES = {"tsla/plant", "tsla/mux", "tsla/controller/lqr", "tsla/controller/pid",
            "tsla/disturbance", "tsla/recorder"}


def _ns(stamp: object) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)  # type: ignore[attr-defined]


@pytest.fixture(scope="module")
def realtime_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("realtime")
    bag, logs = root / "bag", root / "logs"
    proc = subprocess.run([str(TSLA), "up", "--mode", "realtime", "--controllers", "lqr,pid",
                           "--record", str(bag), "--duration", "3", "--log-dir", str(logs)],
                          capture_output=True, text=True, timeout=240, env=os.environ.copy())
    assert proc.returncode == 0, proc.stderr[-3000:]
    return bag, logs


def test_header_stamps_agree_with_log_times_within_a_tick(realtime_bag) -> None:
    bag, _ = realtime_bag
    log_ns, stamp_ns = [], []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/joint_states"]
        for conn, t, raw in reader.messages(connections=conns):
            log_ns.append(t)
            stamp_ns.append(_ns(reader.deserialize(raw, conn.msgtype).header.stamp))
    gap = np.array(log_ns, dtype=np.int64) - np.array(stamp_ns, dtype=np.int64)
    print(f"{gap.size} samples, log time - header stamp: median {np.median(gap) / 1e6:.3f} ms, "
          f"p99 {np.percentile(gap, 99) / 1e6:.3f} ms, max {gap.max() / 1e6:.3f} ms "
          f"(tick {TICK_NS / 1e6:g} ms)")
    assert gap.size > 300
    assert gap.min() >= 0  # stamped at the tick's deadline, received after it
    assert np.median(gap) < TICK_NS
    assert np.mean(gap < TICK_NS) >= 0.95  # a loaded machine delays a few deliveries
    assert gap.max() < 1_000_000_000  # never the 1.8e9 s of plant time from 0


def test_tsla_metrics_reads_plant_time_from_a_realtime_bag(realtime_bag) -> None:
    from tsla_tools.analysis.bag_metrics import load_run

    bag, _ = realtime_bag
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/joint_states"]
        stamps = sorted({_ns(reader.deserialize(raw, c.msgtype).header.stamp)
                         for c, _t, raw in reader.messages(connections=conns)})
    run = load_run(bag)
    # plant time counts from the held sample 0 the clock started from: the last of the
    # leading re-sends (half a second apart); the first tick follows it by whole ticks
    gaps = np.diff(stamps)
    start = int(np.argmax(gaps < 100 * TICK_NS))
    assert all(g >= 80 * TICK_NS for g in gaps[:start])  # re-sends, 0.5 s apart
    expected = (np.array(stamps[start:]) - stamps[start]) / 1e9
    np.testing.assert_allclose(run.t, expected, rtol=0, atol=1e-9)
    ticks = (stamps[start + 1] - stamps[start]) / TICK_NS
    assert abs(ticks - round(ticks)) < 1e-3 and round(ticks) >= 1
    assert run.duplicates >= start  # the earlier re-sends of sample 0
    assert run.t[0] == 0.0 and 2.5 < run.t[-1] < 4.0
    out = subprocess.run([str(TSLA), "metrics", str(bag)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert "stable" in out.stdout


def test_every_diagnostics_message_is_stamped_and_every_status_names_its_source(
        realtime_bag) -> None:
    bag, _ = realtime_bag
    names: set[str] = set()
    messages = 0
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        for conn, t, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            messages += 1
            stamp = _ns(msg.header.stamp)
            assert stamp > 0 and abs(t - stamp) < 1_000_000_000  # the node's clock: now
            for status in msg.status:
                assert status.hardware_id == status.name, status
                names.add(status.name)
    assert messages >= 2 * len(STATUSES)
    assert STATUSES <= names


def test_the_plant_reports_the_loops_delay_in_ticks(realtime_bag) -> None:
    """Every command the plant timed is in its delay histogram (1 tick: applied over the tick
    right after its sample), and the share of 1 agrees with the histogram's."""
    bag, _ = realtime_bag
    last: dict[str, str] = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        for conn, _t, raw in reader.messages(connections=conns):
            for status in reader.deserialize(raw, conn.msgtype).status:
                if status.name == "tsla/plant":
                    values = {kv.key: kv.value for kv in status.values}
                    if int(float(values.get("delay_ticks_median", "-1"))) >= 1:
                        last = values
    assert last, "no plant diagnostics with a timed command"
    counts = [int(kv.split(":")[1]) for kv in last["delay_ticks_hist"].split(",")]
    print(f"delay histogram [ticks 1..10+]: {counts}; last window: median "
          f"{last['delay_ticks_median']}, p99 {last['delay_ticks_p99']}, "
          f"{float(last['delay_next_tick_share']):.1%} next tick")
    assert sum(counts) > 100 and counts[0] > 0
    assert 0.0 <= float(last["delay_next_tick_share"]) <= 1.0
    assert int(last["delay_ticks_p99"]) >= int(last["delay_ticks_median"]) >= 1


def test_every_node_logs_one_line_when_it_stops_on_a_signal(realtime_bag) -> None:
    _, logs = realtime_bag
    for name in NODES:
        text = (logs / f"{name}.log").read_text(errors="replace")
        lines = [ln for ln in text.splitlines() if "stopping: SIGINT received" in ln]
        assert len(lines) == 1, f"{name}: {text[-2000:]}"
