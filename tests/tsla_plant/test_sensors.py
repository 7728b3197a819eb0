"""The sensing side of the hardware profile against hand computation and scipy."""

from __future__ import annotations

import cmath
import math
import re

import numpy as np
import pytest
from scipy import signal

from tsla_plant import hardware
from tsla_plant.errors import ParameterError
from tsla_plant.sensors import Differentiator, SensorChain, SensorParams, quantise

DT = 0.005
RES_X = 2.275e-5
RES_TH = 2 * math.pi / 4096


def test_quantisation_grid_is_exact() -> None:
    """Every measured position is the start offset plus a whole number of counts, and the
    nearest such value to the true position (half a count at most)."""
    rng = np.random.default_rng(3)
    start = (0.0123, 0.0, math.pi + 0.01, 0.0)
    chain = SensorChain(SensorParams(cart_resolution=RES_X, pole_resolution=RES_TH), DT, start)
    for k in range(500):
        true = (start[0] + rng.normal() * 0.2, 0.0, start[2] + rng.normal() * 0.3, 0.0)
        x, _, th, _ = chain.measure(k, true)
        for meas, tru, off, res in ((x, true[0], start[0], RES_X), (th, true[2], start[2], RES_TH)):
            counts = (meas - off) / res
            assert counts == pytest.approx(round(counts), abs=1e-6)
            assert abs(meas - tru) <= 0.5 * res * (1 + 1e-9)
    assert quantise(0.7, 0.0, 0.0) == 0.7  # resolution 0: exact


def _response(f: Differentiator, freq_hz: float, n: int = 4000) -> complex:
    """Steady-state complex gain of the filter to x = sin(w t), by least squares."""
    w = 2 * math.pi * freq_hz
    t = np.arange(n) * DT
    y = np.array([f.step(math.sin(w * tk)) for tk in t])
    sel = slice(n // 2, None)
    basis = np.column_stack([np.sin(w * t[sel]), np.cos(w * t[sel])])
    (a, b), *_ = np.linalg.lstsq(basis, y[sel], rcond=None)
    return complex(a, b)  # y = a sin + b cos = Im[(a + j b) e^{j w t}]


@pytest.mark.parametrize("order", [1, 2])
def test_velocity_estimator_gain_and_phase_match_its_transfer_function(order: int) -> None:
    fc, zeta = 20.0, 0.9
    wc = 2 * math.pi * fc
    num, den = ([wc, 0.0], [1.0, wc]) if order == 1 else ([wc * wc, 0.0],
                                                          [1.0, 2 * zeta * wc, wc * wc])
    # Tustin is scipy's bilinear map at the sample rate: an independent discretisation
    bz, az = signal.bilinear(num, den, fs=1 / DT)
    for freq in (fc, 3.0):
        g = _response(Differentiator(order, fc, zeta, DT), freq)
        _, h = signal.freqz(bz, az, worN=[2 * math.pi * freq * DT])
        assert abs(g) == pytest.approx(abs(h[0]), rel=1e-6)
        assert cmath.phase(g) == pytest.approx(cmath.phase(h[0]), abs=1e-6)
    # Tustin maps the analog frequency (2/T) tan(w T / 2) onto w: the discrete filter at w
    # equals the continuous H at the warped frequency, exactly
    for freq in (fc, 3.0):
        g = _response(Differentiator(order, fc, zeta, DT), freq)
        s = 1j * (2 / DT) * math.tan(math.pi * freq * DT)
        h_cont = np.polyval(num, s) / np.polyval(den, s)
        assert abs(g) == pytest.approx(abs(h_cont), rel=1e-6)
        assert cmath.phase(g) == pytest.approx(cmath.phase(h_cont), abs=1e-6)


def test_velocity_estimator_starts_at_rest_and_tracks_a_ramp() -> None:
    f = Differentiator(2, 50.0, 0.9, DT, initial=1.5)
    assert f.step(1.5) == pytest.approx(0.0, abs=1e-12)
    # a ramp of 0.3 units/s: the estimate settles on 0.3
    out = [f.step(1.5 + 0.3 * k * DT) for k in range(1, 400)]
    assert out[-1] == pytest.approx(0.3, rel=1e-6)


def test_cutoff_above_nyquist_is_refused() -> None:
    with pytest.raises(ParameterError, match="Nyquist"):
        SensorChain(SensorParams(velocity_order=1, velocity_cutoff_hz=150.0), DT,
                    (0, 0, math.pi, 0))


def test_measurement_noise_is_seeded_and_has_its_spread() -> None:
    start = (0.0, 0.0, math.pi, 0.0)
    p = SensorParams(cart_noise_std=1e-3, pole_noise_std=2e-3, noise_seed=7)

    def run(params: SensorParams) -> np.ndarray:
        chain = SensorChain(params, DT, start)
        return np.array([chain.measure(k, start) for k in range(4000)])

    a, b = run(p), run(p)
    np.testing.assert_array_equal(a, b)
    other = run(SensorParams(cart_noise_std=1e-3, pole_noise_std=2e-3, noise_seed=8))
    assert not np.array_equal(a, other)
    assert np.std(a[:, 0]) == pytest.approx(1e-3, rel=0.05)
    assert np.std(a[:, 2] - math.pi) == pytest.approx(2e-3, rel=0.05)


def test_measurement_delay_shifts_by_whole_ticks() -> None:
    start = (0.0, 0.0, math.pi, 0.0)
    chain = SensorChain(SensorParams(measurement_delay=3), DT, start)
    seen = [chain.measure(k, (0.01 * k, 0.0, math.pi, 0.0))[0] for k in range(10)]
    assert seen[:3] == [0.0, 0.0, 0.0]  # the measurement at start
    assert seen[3:] == pytest.approx([0.01 * k for k in range(7)])


@pytest.mark.parametrize("bad", [{"encoder.cart_resolution": -1e-5},
                                 {"velocity.cutoff_hz": 0.0},
                                 {"delay.measurement_ticks": 10_000},
                                 {"sensor_noise.pole_std": math.nan},
                                 {"velocity.filter_order": 3}])
def test_bad_profile_values_are_refused_with_their_name(bad: dict[str, float]) -> None:
    with pytest.raises(ParameterError, match=re.escape(next(iter(bad)))):
        hardware.sensor_params(bad)


def test_profiles_fill_defaults_and_explicit_values_win() -> None:
    values = hardware.resolve({"hardware.profile": "ip02", "encoder.cart_resolution": 1e-4})
    assert values["encoder.cart_resolution"] == 1e-4
    assert values["encoder.pole_resolution"] == pytest.approx(2 * math.pi / 4096)
    assert values["actuator.kind"] == "dc_motor"
    assert hardware.resolve({}) == {"hardware.profile": "ideal"}
    with pytest.raises(ParameterError, match=r"hardware\.profile"):
        hardware.resolve({"hardware.profile": "ip03"})
