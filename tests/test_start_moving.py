"""A log that starts while the train moves (issue 12): detected from the first second of
counts and started from the least-squares state ``[x, v, a]``, with no setting, in the
paper's method (batch and streaming) and in the fused estimator (batch and streaming).
Before, the observer started at rest and the distance ended 2.7-7.9 m short."""

from __future__ import annotations

import numpy as np
import pytest

from slipslide import Axle, Odometer, Settings, compensate_axle
from slipslide.fusion import fuse
from slipslide.fusion.streaming import TrainOdometer
from slipslide.observer.start import fit_start

RATE = 100.0
FREE = Axle(circumference_m=3.0188, powered=False)
DRIVEN = Axle(circumference_m=3.0188, powered=True)


def moving_log(rate: float = RATE) -> tuple[np.ndarray, np.ndarray]:
    """Pulses of a wheel already at 15 m/s, braking at 0.5 m/s^2 to 5 m/s from 20 s; the
    true distance since the first sample."""
    T = 1.0 / rate
    t = np.arange(round(40 * rate)) * T
    v = np.where(t < 20.0, 15.0, np.maximum(15.0 - 0.5 * (t - 20.0), 5.0))
    d = np.concatenate([[0.0], np.cumsum(v[:-1]) * T]) + 0.37  # a pulse phase
    pulses = np.floor(d / FREE.pulse_distance_m).astype(np.int64)
    return pulses, d - d[0]


@pytest.mark.parametrize("preset", ["paper", "recommended"])
def test_the_paper_method_starts_moving_without_a_setting(preset):
    pulses, truth = moving_log()
    raw = (pulses + 40_000) % FREE.counter_modulus
    settings = Settings.preset(preset)
    r = compensate_axle(raw, FREE, RATE, settings)
    assert abs(r.distance_m[-1] - truth[-1]) < 0.2
    assert np.max(np.abs(r.distance_m - truth)) < 0.2
    assert abs(r.speed_raw_mps[0] - 15.0) < 0.1
    # streaming: the unit buffers the first second, then agrees with the batch run
    odo = Odometer(FREE, RATE, settings, record=True)
    reported = [odo.update(int(c)) for c in raw]
    np.testing.assert_array_equal(odo.finish().distance_m, r.distance_m)
    after = round(RATE)  # from the end of the buffered second on, sample for sample
    np.testing.assert_array_equal(
        [e.distance_m for e in reported[after:]], r.distance_online_m[after:]
    )
    # the paper's start at rest, asked for, still loses the transient
    rest = compensate_axle(raw, FREE, RATE, Settings.preset(preset, observer_start="rest"))
    assert abs(rest.distance_m[-1] - truth[-1]) > 2.0


@pytest.mark.parametrize("smooth", [True, False])
def test_the_fused_estimator_starts_moving(smooth):
    pulses, truth = moving_log()
    counts = {"a": pulses, "b": pulses.copy(), "c": pulses.copy()}
    axles = {"a": FREE, "b": DRIVEN, "c": DRIVEN}
    res = fuse(counts, axles, RATE, smooth=smooth)
    assert abs(res.distance_m[-1] - truth[-1]) < 0.2
    assert np.max(np.abs(res.distance_m - truth)) < 0.2
    assert np.all(res.distance_lo_m <= truth + 1e-9) and np.all(truth <= res.distance_hi_m + 1e-9)
    if not smooth:  # the streaming unit buffers the first second and agrees
        odo = TrainOdometer(axles, RATE, record=True)
        for k in range(pulses.size):
            odo.update([int(counts[n][k]) % 65536 for n in counts])
        np.testing.assert_allclose(odo.finish().distance_m, res.distance_m, rtol=0, atol=1e-9)


def test_a_start_from_rest_is_the_papers():
    # from rest at 0.3 m/s^2: the fit sees v(0) = 0, the start stays the paper's
    t = np.arange(3000) / RATE
    d = 0.15 * t**2
    raw = np.floor(d / FREE.pulse_distance_m).astype(np.int64)
    assert not fit_start(raw * FREE.pulse_distance_m, FREE.pulse_distance_m, RATE).moving
    auto = compensate_axle(raw, FREE, RATE)
    rest = compensate_axle(raw, FREE, RATE, Settings(observer_start="rest"))
    np.testing.assert_array_equal(auto.distance_m, rest.distance_m)


def test_a_log_cut_while_braking_fits_the_deceleration():
    t = np.arange(300) / RATE
    d = 12.0 * t - 0.5 * 0.9 * t**2
    s = fit_start(np.floor(d / 0.01) * 0.01, 0.01, RATE)
    assert s.moving
    assert s.speed_mps == pytest.approx(12.0, abs=0.05)
    assert s.accel_mps2 == pytest.approx(-0.9, abs=0.2)
