"""The replay's pacing without a clock: message k goes at ``wall0 + (log_k - log_0) / rate``,
to absolute deadlines (hand-computed here; the live test checks order, count and loop)."""

from __future__ import annotations

import pytest

from tsla_tools.nodes.replay_node import send_at_ns

WALL0 = 1_000_000_000_000
T0 = 1_700_000_000_000_000_000


@pytest.mark.parametrize(("rate", "expected_ms"), [
    (1.0, [0, 20, 40, 1180]),
    (2.0, [0, 10, 20, 590]),
    (0.5, [0, 40, 80, 2360]),
])
def test_each_message_goes_at_its_recorded_offset_over_the_rate(
        rate: float, expected_ms: list[int]) -> None:
    offsets_ms = [0, 20, 40, 1180]  # 50 Hz samples 0, 1, 2 and 59
    got = [send_at_ns(WALL0, T0, T0 + o * 1_000_000, rate) for o in offsets_ms]
    assert [(g - WALL0) / 1e6 for g in got] == expected_ms


def test_deadlines_are_absolute_and_an_earlier_message_goes_at_once() -> None:
    # the deadline of message k depends on its own log time only, never on when the one
    # before it went out: a late message shortens the next gap instead of shifting all
    stamps = [T0 + k * 20_000_000 for k in range(60)]
    deadlines = [send_at_ns(WALL0, T0, s, 1.0) for s in stamps]
    assert deadlines[-1] - deadlines[0] == 59 * 20_000_000
    assert send_at_ns(WALL0, T0, T0 - 5_000_000, 1.0) == WALL0
