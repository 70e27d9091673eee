"""Step 5's guards that bound a correction by the vehicle (issue 12): the tram case.

A tram's 10 Hz bogie speeds turned into counters (0.01 m per pulse, the 5 s window at
10 Hz): before these guards ``--preset recommended`` accepted 31-55 s intervals from one
stop to the next on the unpowered bogie (search-back walked ``k1`` back to the stop, the
deviation stayed high until the next) and took 106-390 m off each, making the distance
630-970 m worse; the paper preset did no harm. The log is made here with the second
generator (``slipslide.railsim``, seed 3: three such intervals per wheel before).
"""

from __future__ import annotations

import numpy as np
import pytest

from slipslide import Axle, Odometer, Settings, compensate_axle, railsim
from slipslide.codes import Reason
from slipslide.vehicle import Vehicle

RATE = 10.0
AXLE = Axle(circumference_m=1.0, pulses_per_rev=100, counter_bits=32)  # 0.01 m a pulse


@pytest.fixture(scope="module")
def tram():
    run = railsim.generate("tram-8axle", np.random.default_rng(3), sample_rate_hz=RATE)
    vehicle = Vehicle(
        max_accel_mps2=run.max_accel_mps2, max_decel_mps2=run.max_decel_mps2, vehicle_class="tram"
    )
    logs = {}
    for wheel in run.wheels:
        if wheel.powered:
            continue
        speed = run.wheel_speed_mps[wheel.name]
        rolled = np.concatenate([[0.0], np.cumsum(speed[:-1]) / RATE])
        logs[wheel.name] = np.floor(rolled / AXLE.pulse_distance_m).astype(np.int64)
    return run, vehicle, logs


@pytest.mark.parametrize("preset", ["paper", "recommended"])
def test_no_preset_makes_the_trams_unpowered_bogie_worse(tram, preset):
    run, vehicle, logs = tram
    truth = float(run.distance_m[-1])
    assert len(logs) == 4 and truth > 1000.0
    refused = set()
    for counts in logs.values():
        r = compensate_axle(counts, AXLE, RATE, Settings.preset(preset), vehicle=vehicle)
        worse = abs(r.distance_m[-1] - truth) - abs(r.distance_raw_m[-1] - truth)
        assert worse <= 0.05
        assert max(abs(r.distance_m - r.distance_raw_m)) <= 0.5
        refused |= {e.reason for e in r.events if not e.accepted}
    if preset == "recommended":
        # the stop-to-stop intervals are still found, and refused by the standstill guard
        assert Reason.STANDSTILL in refused


def test_the_streaming_unit_refuses_them_too(tram):
    _run, vehicle, logs = tram
    counts = next(iter(logs.values()))
    for z in (0.0, 3.0):  # without and with the noise-aware tests (quantisation_sigmas)
        settings = Settings.preset("recommended", quantisation_sigmas=z)
        odo = Odometer(AXLE, RATE, settings, record=True, vehicle=vehicle)
        for c in counts:
            odo.update(int(c))
        streamed = odo.finish()
        batch = compensate_axle(counts, AXLE, RATE, settings, vehicle=vehicle)
        np.testing.assert_array_equal(streamed.distance_m, batch.distance_m)
        assert [e.reason for e in streamed.events] == [e.reason for e in batch.events]
        if z == 0.0:
            assert any(e.reason == Reason.STANDSTILL for e in streamed.events)


def test_a_real_slip_is_still_accepted_under_the_tightest_limits():
    # a freight train's limits (0.5 / 1.2 m/s^2) are the tightest class: a 3 s wheel slip
    # of up to 0.9 m/s at a steady 8 m/s (about 0.6 m over-read) is inside what the
    # vehicle allows (24 +- 1.6 m over those 3 s) and is corrected under every class
    rate = 100.0
    axle = Axle(circumference_m=3.0188)
    n = 6000
    t = np.arange(n) / rate
    speed = np.minimum(t * 0.4, 8.0)
    wheel = speed.copy()
    k = np.arange(300)
    wheel[4000:4300] += 0.6 * np.sin(np.pi * k / 300) * (1 + 0.5 * np.sin(6 * np.pi * k / 300))
    rolled = np.concatenate([[0.0], np.cumsum(wheel[:-1]) / rate])
    true = np.concatenate([[0.0], np.cumsum(speed[:-1]) / rate])
    counts = np.floor(rolled / axle.pulse_distance_m).astype(np.int64)
    for name in ("freight", "passenger", "tram"):
        r = compensate_axle(
            counts, axle, rate, Settings.preset("recommended"), vehicle=Vehicle.of_class(name)
        )
        assert any(e.accepted for e in r.events), name
        raw_error = abs(r.distance_raw_m[-1] - true[-1])
        assert raw_error > 0.5
        assert abs(r.distance_m[-1] - true[-1]) < 0.3 * raw_error, name


@pytest.mark.xfail(
    strict=True,
    reason="not fixed (docs/accuracy-rates.md, why quantisation_sigmas is in no preset): on "
    "railsim tram-8axle seed 2 at 10 Hz the noise-aware detector closes an interval at "
    "96.5 s instead of 114.5 s, where both ends look nominal, and the Hermite candidate over "
    "those 19.4 s takes 28.5 m off the unpowered ax8 (the tram's own speed changes inside; "
    "the vehicle envelope allows it); without the option it was refused",
)
def test_the_noise_aware_tests_make_no_tram_wheel_worse():
    run = railsim.generate("tram-8axle", np.random.default_rng(2), sample_rate_hz=RATE)
    vehicle = Vehicle(
        max_accel_mps2=run.max_accel_mps2, max_decel_mps2=run.max_decel_mps2, vehicle_class="tram"
    )
    truth = float(run.distance_m[-1])
    settings = Settings.preset("recommended", quantisation_sigmas=3.0)
    worst = 0.0
    for wheel in run.wheels:
        speed = run.wheel_speed_mps[wheel.name]
        rolled = np.concatenate([[0.0], np.cumsum(speed[:-1]) / RATE])
        counts = np.floor(rolled / AXLE.pulse_distance_m).astype(np.int64)
        r = compensate_axle(counts, AXLE, RATE, settings, vehicle=vehicle)
        worst = max(worst, abs(r.distance_m[-1] - truth) - abs(r.distance_raw_m[-1] - truth))
    assert worst <= 0.05
