"""The simulator's accelerometer channel: specific force, bias, drift, noise, vibration."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from slipslide.errors import InputError
from slipslide.sim.accelerometer import (
    AccelerometerSettings,
    accelerometer_readings,
    ornstein_uhlenbeck,
)
from slipslide.sim.train import G

QUIET = AccelerometerSettings(
    bias_std_mps2=0.0, drift_std_mps2=0.0, noise_std_mps2=0.0, vibration_amplitude_mps2=0.0
)


def profile(n: int = 60_000, rate_hz: float = 100.0):
    """Accelerate at 0.1 m/s^2 to 12 m/s, cruise, brake at 0.3 m/s^2: speed, grade."""
    t = np.arange(n) / rate_hz
    v = np.minimum(0.1 * t, 12.0)
    v = np.minimum(v, np.maximum(0.0, 0.3 * (t[-1] - 50.0 - t)))
    grade = np.where(t < t[-1] / 2, 0.8, -1.2)
    return t, v, grade


def test_a_quiet_sensor_reads_the_mean_acceleration_of_the_last_period_plus_gravity():
    t, v, grade = profile()
    acc = accelerometer_readings(QUIET, t, v, grade, np.random.default_rng(1))
    expected = np.concatenate([[0.0], np.diff(v) * 100.0]) + G * np.sin(np.arctan(grade / 100))
    assert np.allclose(acc.reading_mps2, expected, atol=1e-12)
    assert np.array_equal(acc.reading_mps2, acc.specific_force_mps2)
    # at rest on a 0.8 % climb: g sin(theta), 0.07845 m/s^2
    assert acc.reading_mps2[0] == pytest.approx(G * 0.008 / math.sqrt(1 + 0.008**2), abs=1e-12)


def test_a_sensor_mounted_backwards_reads_the_negative():
    t, v, grade = profile(5000)
    settings = AccelerometerSettings(sign=-1)
    fwd = accelerometer_readings(AccelerometerSettings(), t, v, grade, np.random.default_rng(4))
    back = accelerometer_readings(settings, t, v, grade, np.random.default_rng(4))
    assert np.array_equal(back.reading_mps2, -fwd.reading_mps2)


def test_noise_bias_and_drift_statistics():
    t, v, grade = profile(200_000)
    s = AccelerometerSettings(vibration_amplitude_mps2=0.0, noise_std_mps2=0.04)
    acc = accelerometer_readings(s, t, v, grade, np.random.default_rng(7))
    residual = acc.reading_mps2 - acc.specific_force_mps2
    # the residual is bias plus white noise: its mean is the bias, its spread the noise
    assert residual.mean() == pytest.approx(acc.bias_mps2.mean(), abs=0.001)
    assert np.std(residual - acc.bias_mps2) == pytest.approx(0.04, rel=0.02)
    # the bias drifts slowly: a few mm/s^2 over a minute, not per sample
    assert np.max(np.abs(np.diff(acc.bias_mps2))) < 0.002


def test_the_constant_bias_is_drawn_per_run_with_its_standard_deviation():
    t, v, grade = profile(100)
    s = dataclasses.replace(QUIET, bias_std_mps2=0.03)
    biases = [
        accelerometer_readings(s, t, v, grade, np.random.default_rng(seed)).bias_mps2[0]
        for seed in range(400)
    ]
    assert np.std(biases) == pytest.approx(0.03, rel=0.12)
    assert abs(np.mean(biases)) < 0.006


def test_ornstein_uhlenbeck_is_stationary_with_its_time_constant():
    x = ornstein_uhlenbeck(400_000, 0.1, 0.01, 30.0, np.random.default_rng(2))
    assert np.std(x) == pytest.approx(0.01, rel=0.1)
    lag = 100  # 10 s: correlation exp(-1/3)
    corr = np.corrcoef(x[:-lag], x[lag:])[0, 1]
    assert corr == pytest.approx(math.exp(-10.0 / 30.0), abs=0.05)


def test_vibration_is_zero_at_rest_grows_with_speed_and_lies_in_its_band():
    rate = 100.0
    t = np.arange(40_000) / rate
    s = dataclasses.replace(QUIET, vibration_amplitude_mps2=0.08, vibration_components=3)
    for seed in range(5):
        still = accelerometer_readings(
            s, t, np.zeros_like(t), np.zeros_like(t), np.random.default_rng(seed)
        )
        assert np.all(still.reading_mps2 == 0.0)
        slow = accelerometer_readings(
            s, t, np.full_like(t, 5.0), np.zeros_like(t), np.random.default_rng(seed)
        )
        fast = accelerometer_readings(
            s, t, np.full_like(t, 10.0), np.zeros_like(t), np.random.default_rng(seed)
        )
        assert np.allclose(fast.reading_mps2, 2 * slow.reading_mps2)
        # amplitudes sum to 0.08 at the reference speed (less a little from the averaging)
        assert 0.02 < np.max(np.abs(fast.reading_mps2)) <= 0.08
        power = np.abs(np.fft.rfft(fast.reading_mps2 * np.hanning(t.size))) ** 2
        freq = np.fft.rfftfreq(t.size, 1 / rate)
        band = (freq >= 1.9) & (freq <= 8.1)
        assert power[band].sum() > 0.99 * power.sum()


def test_same_generator_state_gives_the_same_channel():
    t, v, grade = profile(10_000)
    a = accelerometer_readings(AccelerometerSettings(), t, v, grade, np.random.default_rng(9))
    b = accelerometer_readings(AccelerometerSettings(), t, v, grade, np.random.default_rng(9))
    c = accelerometer_readings(AccelerometerSettings(), t, v, grade, np.random.default_rng(10))
    assert np.array_equal(a.reading_mps2, b.reading_mps2)
    assert not np.array_equal(a.reading_mps2, c.reading_mps2)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("sign", 2),
        ("sign", True),
        ("enabled", "yes"),
        ("noise_std_mps2", -0.1),
        ("drift_time_constant_s", 0.0),
        ("vibration_components", 0),
        ("vibration_min_hz", 9.0),
    ],
)
def test_bad_settings_name_the_field(key, value):
    with pytest.raises(InputError) as info:
        AccelerometerSettings(**{key: value})
    assert key in str(info.value.field)
