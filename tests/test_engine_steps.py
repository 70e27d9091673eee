"""Each step of the compiled engine alone (ALGORITHM.md §4): one test per Step-5 guard
and per onset/end/acceptance variant, on hand-made numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slipslide import Settings
from slipslide.codes import Acceptance, End, Interpolation, Reason
from slipslide.engine.compensator import (
    accept_interval,
    candidate_speed,
    candidate_sum,
    distance_envelope,
    end_index,
    reference_acceleration,
)
from slipslide.engine.detector import open_interval
from slipslide.observer.model import quantisation_noise
from slipslide.runner import engine_params
from slipslide.vehicle import Vehicle

RATE = 100.0


def params(**changes):
    return engine_params(Settings(**changes), RATE)


def decide(p, **overrides):
    """accept_interval on a nominal interval (every test passes), some values changed."""
    values = {
        "slope": 0.10,
        "reference": 0.10,
        "tolerance": 0.02,
        "a1_mean": 0.10,
        "a1_min": 0.09,
        "a1_max": 0.11,
        "a2_mean": 0.10,
        "a2_min": 0.09,
        "a2_max": 0.11,
        "duration": 4.0,
        "correction": 0.4,
        "v1": 10.0,
        "v2": 10.4,
        "wheel_m": None,
    }
    values.update(overrides)
    if values["wheel_m"] is None:  # the wheel ran `correction` less than the line
        line = values["duration"] * (values["v1"] + values["v2"]) / 2.0
        values["wheel_m"] = line - values["correction"]
    return Reason(accept_interval(*values.values(), p))


def test_a_nominal_interval_is_accepted():
    assert decide(params()) == Reason.ACCEPTED


def test_step5_consistency_test():
    # Proposition 1: |slope - reference| < eps3
    assert decide(params(), reference=0.119) == Reason.ACCEPTED
    assert decide(params(), reference=0.121) == Reason.INCONSISTENT


def test_endpoint_guard():
    # every end acceleration within endpoint_tolerance + growth * D of the slope
    p = params(endpoint_tolerance_mps2=0.08, acceptance_tolerance_growth_mps3=0.001)
    limit = 0.08 + 0.001 * 4.0
    assert decide(p, a2_max=0.10 + limit - 1e-6) == Reason.ACCEPTED
    assert decide(p, a2_max=0.10 + limit + 1e-6) == Reason.ENDPOINTS
    assert decide(p, a1_min=0.10 - limit - 1e-6) == Reason.ENDPOINTS
    assert decide(params(endpoint_tolerance_mps2=math.inf), a1_min=-5.0) == Reason.ACCEPTED


def test_chord_guard_and_that_hermite_skips_it():
    # |a2 - a1| D^2 / 12 < max_chord_error_m; D = 4 s: 0.25 m is |a2 - a1| = 0.1875
    p = params(endpoint_tolerance_mps2=math.inf, max_chord_error_m=0.25)
    assert decide(p, a1_mean=0.0, a2_mean=0.18) == Reason.ACCEPTED
    assert decide(p, a1_mean=0.0, a2_mean=0.19) == Reason.CHORD
    hermite = params(endpoint_tolerance_mps2=math.inf, interpolation="hermite")
    assert decide(hermite, a1_mean=0.0, a2_mean=0.19) == Reason.ACCEPTED


def test_duration_guard():
    p = params(max_interval_s=10.0)
    assert decide(p, duration=9.99) == Reason.ACCEPTED
    assert decide(p, duration=10.01) == Reason.TOO_LONG


def test_size_guard():
    p = params(max_correction_mps=0.5)  # mean speed correction correction / D
    assert decide(p, correction=1.99, duration=4.0) == Reason.ACCEPTED
    assert decide(p, correction=-2.01, duration=4.0) == Reason.TOO_LARGE


def test_standstill_guard():
    # both ends below min_speed_mps: the candidate would hold the train standing while
    # the wheel rolled (the tram's stop-to-stop intervals of issue 12)
    p = params(min_speed_mps=1.0)
    standing = {"slope": 0.0, "reference": 0.0, "a1_mean": 0.0, "a1_min": 0.0, "a1_max": 0.0}
    standing |= {"a2_mean": 0.0, "a2_min": 0.0, "a2_max": 0.0, "v1": 0.0, "v2": 0.0}
    assert decide(p, **standing, wheel_m=300.0, correction=-300.0) == Reason.STANDSTILL
    # a departure slip (one end moving) is not refused by it
    departure = {"slope": 0.4, "reference": 0.4, "a1_mean": 0.4, "a1_min": 0.39, "a1_max": 0.41}
    departure |= {"a2_mean": 0.4, "a2_min": 0.39, "a2_max": 0.41, "v1": 0.0, "v2": 1.6}
    assert decide(p, **departure, correction=-0.4) == Reason.ACCEPTED


def test_quantisation_guard():
    # |correction| <= 2 pulse distances (a pulse at each end of the interval): refused
    p = engine_params(Settings(), RATE, pulse_distance_m=0.05)
    assert decide(p, correction=0.1001) == Reason.ACCEPTED
    assert decide(p, correction=-0.0999) == Reason.QUANTISATION
    assert decide(p, correction=0.0) == Reason.QUANTISATION
    # a speed channel has no pulse: nothing is refused for its size
    assert decide(params(), correction=1e-6) == Reason.ACCEPTED


def test_noise_guard():
    # quantisation_sigmas > 0: refused unless the correction exceeds the deviation the
    # observer's predicted quantisation noise at both ends makes of the distance,
    # sqrt(2 ((D/2)^2 var_v + (D^2/12)^2 var_a)) for the Hermite candidate (var_a: that of
    # the mean of end_average accelerations), the line's without the second term
    on = {"quantisation_sigmas": 3.0, "interpolation": "hermite", "end_average_s": 0.01}
    q = quantisation_noise(RATE, 0.05, 1.0, 500, 1)
    D = 20.0
    spread = math.sqrt(2 * ((D / 2) ** 2 * q.speed_var + (D * D / 12) ** 2 * q.end_mean_var))
    assert spread > 0.2  # above the quantisation guard's two pulses
    p = engine_params(Settings(**on), RATE, pulse_distance_m=0.05)
    values = {"duration": D, "v1": 10.0, "v2": 10.0}
    assert decide(p, correction=spread * 0.999, **values) == Reason.NOISE
    assert decide(p, correction=-spread * 0.999, **values) == Reason.NOISE
    assert decide(p, correction=spread * 1.001, **values) == Reason.ACCEPTED
    assert decide(p, correction=-spread * 1.001, **values) == Reason.ACCEPTED
    line = math.sqrt(2 * (D / 2) ** 2 * q.speed_var)
    assert 0.1 < line < spread
    p_line = engine_params(
        Settings(**{**on, "interpolation": "linear"}), RATE, pulse_distance_m=0.05
    )
    assert decide(p_line, correction=line * 0.999, **values) == Reason.NOISE
    assert decide(p_line, correction=line * 1.001, **values) == Reason.ACCEPTED
    # off by default, and for a speed channel (no pulse)
    assert decide(params(), correction=spread * 0.5, **values) == Reason.ACCEPTED
    assert decide(engine_params(Settings(**on), RATE), correction=1e-3) == Reason.ACCEPTED


def test_noise_thresholds():
    # the squared deviation's excess over the noise's expected square plus z of its
    # standard deviations, against eps^2: thresholds sqrt(eps^2 + E + z S) on s
    q = quantisation_noise(10.0, 0.05, 1.0, 50, 5)
    p = engine_params(Settings(quantisation_sigmas=2.0), 10.0, pulse_distance_m=0.05)[0]
    noise = q.deviation_sq + 2.0 * q.deviation_sq_std
    assert p["start_threshold"] == pytest.approx(math.sqrt(0.08**2 + noise), rel=1e-12)
    assert p["end_threshold"] == pytest.approx(math.sqrt(0.05**2 + noise), rel=1e-12)
    # at 10 Hz the noise (about 0.095 m/s^2) is above both thresholds of the paper
    assert math.sqrt(q.deviation_sq) > 0.08
    off = engine_params(Settings(), 10.0, pulse_distance_m=0.05)[0]
    assert (off["start_threshold"], off["end_threshold"]) == (0.08, 0.05)
    assert off["speed_noise_var"] == 0.0


def test_vehicle_limit_guard_envelope():
    # 10 -> 10 m/s in 4 s with |dv/dt| <= 1 (accel) / 2 (decel): the speed lies between
    # max(10 - 2t, 10 - (4 - t)) and min(10 + t, 10 + 2 (4 - t)), the distance in
    # [40 - 16/3, 40 + 16/3]
    lo, hi = distance_envelope(10.0, 10.0, 4.0, 1.0, 2.0)
    assert lo == pytest.approx(40.0 - 16.0 / 3.0)
    assert hi == pytest.approx(40.0 + 16.0 / 3.0)
    # from rest to rest the train may have stood: the least distance is 0, never below
    assert distance_envelope(0.0, 0.0, 4.0, 1.0, 2.0)[0] == 0.0
    # an end-speed change beyond the limits: no motion fits
    assert distance_envelope(0.0, 5.0, 4.0, 1.0, 2.0) == (math.inf, -math.inf)


def test_vehicle_limit_guard_refuses_beyond_and_accepts_a_real_slip():
    p = engine_params(Settings(), RATE, Vehicle(max_accel_mps2=1.0, max_decel_mps2=2.0), 0.05)
    flat = {"slope": 0.0, "reference": 0.0, "a1_mean": 0.0, "a1_min": 0.0, "a1_max": 0.0}
    flat |= {"a2_mean": 0.0, "a2_min": 0.0, "a2_max": 0.0, "v1": 10.0, "v2": 10.0}
    # a real slip: the wheel ran 1.3 m ahead of a steady 10 m/s over 4 s; the line
    # (40 m) is in [34.67, 45.33]
    assert decide(p, **flat, wheel_m=41.3, correction=-1.3) == Reason.ACCEPTED
    # a correction that takes the distance below what the vehicle can do: the wheel
    # read 46 m, the candidate claims 34 m
    assert decide(p, **flat, wheel_m=46.0, correction=-12.0) == Reason.BEYOND_LIMITS
    assert decide(p, **flat, wheel_m=30.0, correction=16.0) == Reason.BEYOND_LIMITS
    # inside by a pulse: accepted (the slack), by 0.5 m outside: refused
    edge = 40.0 - 16.0 / 3.0
    assert decide(p, **flat, wheel_m=edge + 9.0, correction=-9.0 - 0.05) == Reason.ACCEPTED
    assert decide(p, **flat, wheel_m=edge + 9.0, correction=-9.5) == Reason.BEYOND_LIMITS


def test_acceptance_mean_and_edges():
    assert reference_acceleration(0.3, 0.1, 0.2, int(Acceptance.MEAN)) == 0.3
    assert reference_acceleration(0.3, 0.1, 0.2, int(Acceptance.EDGES)) == pytest.approx(0.15)


def test_end_crossing_and_last_excursion():
    # the deviation fell below eps2 at k = 900; the last excursion was at 700
    crossing = int(End.CROSSING)
    last = int(End.LAST_EXCURSION)
    assert end_index(900, 400, 700, crossing, 50, 500) == 900
    assert end_index(900, 400, 700, last, 50, 500) == 750
    # never before k1 + 1, never out of the window
    assert end_index(900, 400, 300, last, 50, 500) == 401
    assert end_index(900, 100, 150, last, 50, 500) == 400


def _ring(a: np.ndarray, window: int) -> np.ndarray:
    """The ring buffers after samples 0..len(a)-1 (acceleration a, speed 5)."""
    bufs = np.zeros((2, window + 1))
    for k, value in enumerate(a):
        bufs[0, k % (window + 1)] = value
        bufs[1, k % (window + 1)] = 5.0
    return bufs


def test_onset_crossing_is_the_sample_before_the_crossing():
    a = np.zeros(300)
    a[200:] = 0.5
    k = 260
    k1, last = open_interval(_ring(a[: k + 1], 100), k, 100, 0, 100, 0.12, False, 10)
    assert k1 == k - 1
    assert last == k  # the latest sample out of the quiet band


def test_onset_search_back_finds_the_rising_edge():
    # quiet at 0.05, the excursion rises from sample 200 (0.05 -> 0.5 over 20 samples)
    a = np.full(300, 0.05)
    a[200:220] = np.linspace(0.05, 0.5, 20)
    a[220:] = 0.5
    k = 260
    k1, _ = open_interval(_ring(a[: k + 1], 100), k, 100, 0, 100, 0.12, True, 10)
    # the last sample within a quarter band (0.03) of the 0.05 baseline
    assert 199 <= k1 <= 201
    assert abs(a[k1] - 0.05) <= 0.03


def test_onset_never_reaches_before_the_last_interval():
    a = np.full(300, 0.05)
    a[200:] = 0.5
    k1, _ = open_interval(_ring(a[:261], 100), 260, 100, 230, 100, 0.12, True, 10)
    assert k1 >= 230


@pytest.mark.parametrize("interpolation", [Interpolation.LINEAR, Interpolation.HERMITE])
def test_step6_closed_form_equals_the_sum_of_the_candidate(interpolation):
    v1, v2, a1, a2, n, T = 3.0, 4.5, 0.2, -0.1, 737, 0.01
    duration = n * T
    direct = sum(
        candidate_speed(i / n, v1, v2, a1, a2, duration, int(interpolation)) for i in range(n)
    )
    assert candidate_sum(v1, v2, a1, a2, n, duration, int(interpolation)) == pytest.approx(
        direct, rel=1e-12
    )
