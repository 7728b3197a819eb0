"""Disturbance signals: Simulink band-limited white noise and the two-step impulse."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tsla_plant.disturbance import (
    NOISE_BLOCK,
    BandLimitedWhiteNoise,
    DisturbanceSchedule,
    Impulse,
    Target,
)
from tsla_plant.errors import DisturbanceError

RATE = 200
DT_NS = 1_000_000_000 // RATE


def ticks(n: int, start: int = 0) -> list[int]:
    return [(start + k) * DT_NS for k in range(n)]


# --- band-limited white noise -------------------------------------------------------------

@pytest.mark.parametrize(("power", "ts"), [(0.1, 0.1), (0.01, 0.005), (2.0, 0.02)])
def test_noise_variance_is_power_over_ts(power: float, ts: float) -> None:
    noise = BandLimitedWhiteNoise(power, ts, seed=5)
    n = 10_000
    # one query per held sample, in the middle of its hold interval
    v = np.array([noise.value((k + 0.5) * ts) for k in range(n)])
    expected = power / ts
    assert abs(v.var() / expected - 1.0) < 0.05  # std error of the variance ~ 1.4 %
    assert abs(v.mean()) < 4 * math.sqrt(expected / n)


def test_noise_is_held_over_each_sample_time() -> None:
    noise = BandLimitedWhiteNoise(0.1, 0.1, seed=1)  # Ts = 20 ticks at 200 Hz
    vals = [noise.value_ns(t) for t in ticks(200)]
    blocks = np.array(vals).reshape(10, 20)
    assert np.all(blocks == blocks[:, :1])
    assert len(set(blocks[:, 0])) == 10


def test_same_seed_same_sequence_other_seed_different() -> None:
    times = [k * 0.01 for k in range(3000)]
    a = [BandLimitedWhiteNoise(0.1, 0.01, seed=42).value(t) for t in times]
    b_src = BandLimitedWhiteNoise(0.1, 0.01, seed=42)
    b = [b_src.value(t) for t in times]
    c_src = BandLimitedWhiteNoise(0.1, 0.01, seed=43)
    c = [c_src.value(t) for t in times]
    assert a == b
    assert a != c
    assert abs(np.corrcoef(a, c)[0, 1]) < 0.1


def test_query_order_independence() -> None:
    n = 3 * NOISE_BLOCK + 17  # spans several generation blocks
    forward = BandLimitedWhiteNoise(0.5, 0.01, seed=9)
    ref = [forward.sample(k) for k in range(n)]
    rng = np.random.default_rng(0)
    order = rng.permutation(n)
    shuffled = BandLimitedWhiteNoise(0.5, 0.01, seed=9)
    got = {int(k): shuffled.sample(int(k)) for k in order}
    assert [got[k] for k in range(n)] == ref
    backwards = BandLimitedWhiteNoise(0.5, 0.01, seed=9)
    assert [backwards.value((k + 0.5) * 0.01) for k in reversed(range(n))] == ref[::-1]


def test_noise_start_stop_and_grid() -> None:
    noise = BandLimitedWhiteNoise(1.0, 0.1, seed=3, start=1.0, stop=2.0)
    assert noise.value(0.999) == 0.0
    assert noise.value(1.0) == noise.sample(0) != 0.0
    assert noise.value(1.0999) == noise.sample(0)
    assert noise.value(1.1) == noise.sample(1)
    assert noise.value(1.995) == noise.sample(9)
    assert noise.value(2.0) == 0.0
    never = BandLimitedWhiteNoise(1.0, 0.1, seed=3, stop=0.0)
    assert never.stop == math.inf and never.value(1e6) != 0.0
    assert BandLimitedWhiteNoise(1.0, 0.1, stop=math.inf).stop == math.inf


def test_zero_power_is_silent() -> None:
    assert BandLimitedWhiteNoise(0.0, 0.1).value(0.3) == 0.0


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"power": -1.0, "ts": 0.1}, "power=-1.0"),
    ({"power": 0.1, "ts": 0.0}, "ts=0.0"),
    ({"power": 0.1, "ts": -0.5}, "ts=-0.5"),
    ({"power": 0.1, "ts": 0.1, "seed": -3}, "seed=-3"),
    ({"power": 0.1, "ts": 0.1, "target": "wall"}, "'wall'"),
    ({"power": 0.1, "ts": 0.1, "start": 2.0, "stop": 1.0}, "stop=1.0"),
    ({"power": math.nan, "ts": 0.1}, "nan"),
])
def test_noise_validation_names_the_value(kwargs: dict, needle: str) -> None:
    with pytest.raises(DisturbanceError, match=None) as info:
        BandLimitedWhiteNoise(**kwargs)
    assert needle in str(info.value)


# --- impulse -------------------------------------------------------------------------------

@pytest.mark.parametrize(("time", "width"), [(1.0, 0.1), (20.0, 0.1), (0.3, 0.05),
                                             (2.01, 0.005), (0.7, 0.25)])
def test_impulse_lasts_exactly_width_times_rate_ticks(time: float, width: float) -> None:
    imp = Impulse(10.0, width, Target.CART, time)
    n_ticks = round((time + width) * RATE) + 40
    vals = np.array([imp.value_ns(t) for t in ticks(n_ticks)])
    on = np.flatnonzero(vals)
    assert on.size == round(width * RATE)
    assert on[0] == round(time * RATE)  # the first step at `time` itself
    assert np.all(np.diff(on) == 1)
    assert np.all(vals[on] == 10.0)
    # area of the sampled pulse (zero-order hold) = amplitude * width
    assert math.isclose(vals.sum() / RATE, 10.0 * width, rel_tol=1e-12)
    assert math.isclose(imp.area, 10.0 * width)


def test_impulse_is_two_cascaded_steps() -> None:
    imp = Impulse(-3.0, 0.2, "pole", 1.0)
    assert imp.target is Target.POLE
    assert imp.value(0.9999999) == 0.0
    assert imp.value(1.0) == -3.0
    assert imp.value(1.1999999) == -3.0
    assert imp.value(1.2) == 0.0  # + step, then - step: back to exactly zero
    assert imp.value(50.0) == 0.0


@pytest.mark.parametrize(("args", "needle"), [
    ((1.0, 0.0), "width=0.0"),
    ((1.0, -0.1), "width=-0.1"),
    ((1.0, 0.1, "nose"), "'nose'"),
    ((math.inf, 0.1), "inf"),
])
def test_impulse_validation_names_the_value(args: tuple, needle: str) -> None:
    with pytest.raises(DisturbanceError) as info:
        Impulse(*args)
    assert needle in str(info.value)


def test_target_parse() -> None:
    assert Target.parse("CART") is Target.CART
    assert Target.parse(" pole ") is Target.POLE
    with pytest.raises(DisturbanceError, match="hinge"):
        Target.parse("hinge")


# --- schedule ------------------------------------------------------------------------------

def test_schedule_sums_per_target() -> None:
    noise = BandLimitedWhiteNoise(0.1, 0.1, seed=2, target="pole", start=0.0)
    sched = DisturbanceSchedule([Impulse(10.0, 0.1, "cart", 1.0),
                                 Impulse(2.0, 0.5, "pole", 1.05),
                                 Impulse(5.0, 0.1, "cart", 1.05)], noise)
    f, tq = sched.value(1.06)
    assert f == 15.0
    assert tq == pytest.approx(2.0 + noise.value(1.06))
    f, tq = sched.value(0.5)
    assert f == 0.0 and tq == noise.value(0.5)
    sched.add_impulse(Impulse(1.0, 0.1, "cart", 3.0))
    assert sched.value(3.0)[0] == 1.0
    arr = sched.values([0.5, 1.06, 3.0])
    assert arr.shape == (3, 2) and arr[1, 0] == 15.0


def test_empty_schedule_is_zero() -> None:
    assert DisturbanceSchedule().value(1.0) == (0.0, 0.0)
