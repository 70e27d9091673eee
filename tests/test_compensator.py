"""Compensation (ALGORITHM.md §4 steps 5-7) and the truncation baseline (§5)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slipslide import Settings, compensate_axle
from slipslide.codes import Reason
from slipslide.compensator import interpolate_intervals, truncate_acceleration
from slipslide.settings import PRESETS
from synthetic import AXLE, counts_from_distance, profile, with_ramp

T = 0.01


def test_correction_equals_the_area_between_line_and_speed(rng):
    _speed, wheel = profile(rng, 8000, slips=3)
    d = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * T])
    r = compensate_axle(counts_from_distance(d), AXLE, settings=Settings(onset="search-back"))
    assert r.events
    for e in r.events:
        k1, k2 = e.start_index, e.end_index
        area = T * np.sum(r.speed_mps[k1:k2] - r.speed_raw_mps[k1:k2])
        if e.accepted:
            assert e.correction_m == pytest.approx(area, abs=1e-9)
    # onboard: the raw integral plus each accepted correction from its decision on
    expected = r.distance_raw_m.copy()
    for e in r.events:
        if e.accepted:
            expected[e.decided_index :] += e.correction_m
    np.testing.assert_allclose(r.distance_online_m, expected, atol=1e-9)
    # batch (Step 6): the Euler integral of the compensated speed, equal to the onboard
    # distance from each decided sample on
    integral = np.concatenate([[0.0], np.cumsum(r.speed_mps[:-1]) * T])
    np.testing.assert_allclose(r.distance_m, integral, atol=1e-9)
    last = max(e.decided_index for e in r.events if e.accepted)
    np.testing.assert_allclose(r.distance_m[last:], r.distance_online_m[last:], atol=1e-9)


def test_batch_reintegration_lowers_the_max_error_over_the_interval():
    # issue 11 item 4 (the paper's Step 6): over an accepted interval the batch distance
    # follows the candidate, so the largest error over time falls, not only the last
    n = 6000
    speed = np.full(n, 6.0)
    wheel = speed.copy()
    k = np.arange(200)
    wheel[3000:3200] += 1.0 * np.sin(np.pi * k / 200) * (1 + 0.4 * np.sin(8 * np.pi * k / 200))
    speed, wheel, _ = with_ramp(speed, wheel)
    d_true = np.concatenate([[0.0], np.cumsum(speed[:-1]) * T])
    d_wheel = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * T])
    r = compensate_axle(
        counts_from_distance(d_wheel), AXLE, settings=Settings.preset("recommended")
    )
    accepted = [e for e in r.events if e.accepted]
    assert accepted
    e = accepted[0]
    span = slice(e.start_index, e.decided_index)
    raw = np.max(np.abs(r.distance_raw_m[span] - d_true[span]))
    online = np.max(np.abs(r.distance_online_m[span] - d_true[span]))
    batch = np.max(np.abs(r.distance_m[span] - d_true[span]))
    assert raw > 1.0 and online == pytest.approx(raw)  # onboard: nothing until decided
    assert batch < 0.2 * raw


def test_accepted_slips_reduce_the_error_of_an_injected_slip():
    n = 6000
    speed = np.full(n, 6.0)
    wheel = speed.copy()
    k = np.arange(200)
    wheel[3000:3200] += 1.0 * np.sin(np.pi * k / 200) * (1 + 0.4 * np.sin(8 * np.pi * k / 200))
    speed, wheel, _ = with_ramp(speed, wheel)
    d_true = np.concatenate([[0.0], np.cumsum(speed[:-1]) * T])
    d_wheel = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * T])
    r = compensate_axle(counts_from_distance(d_wheel), AXLE, settings=Settings(onset="search-back"))
    raw_error = abs(r.distance_raw_m[-1] - d_true[-1])
    comp_error = abs(r.distance_m[-1] - d_true[-1])
    assert raw_error > 1.0
    assert any(e.accepted for e in r.events)
    assert comp_error < 0.2 * raw_error


def _clean_run(seed: int, settings: Settings):  # type: ignore[no-untyped-def]
    """The clean log of ``seed`` (benchmarks/clean_data.py draws the same) compensated."""
    # clean data inside the detector's design envelope: the vehicle's own acceleration
    # changes by less than twice the start threshold within a window (a step of size D
    # alone gives a deviation of D/2)
    rng = np.random.default_rng(seed)
    speed, _ = profile(rng, 5000, slips=0, accel_range=(0.0, 0.15))
    d = np.concatenate([[0.0], np.cumsum(speed[:-1]) * T])
    return compensate_axle(counts_from_distance(d, phase=rng.random()), AXLE, settings=settings)


#: Largest change clean data may see: a presets' run, m (issue 12).
CLEAN_LIMIT_M = 0.05


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    onset=st.sampled_from(["crossing", "search-back"]),
    interpolation=st.sampled_from(["linear", "hermite"]),
)
def test_clean_data_is_never_changed(seed, onset, interpolation):
    r = _clean_run(seed, Settings(onset=onset, interpolation=interpolation))
    # never changed beyond the encoder's own resolution: at most two pulses (c/P = 5 cm
    # each); the straight line of search-back may misplace an interval over which the
    # vehicle's own acceleration changes by up to max_chord_error_m (a preset holds
    # CLEAN_LIMIT_M: test_every_preset_keeps_clean_data)
    limit = 2 * AXLE.pulse_distance_m
    assert not any(e.accepted and abs(e.correction_m) > limit for e in r.events)
    assert abs(r.distance_m[-1] - r.distance_raw_m[-1]) <= limit


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), preset=st.sampled_from(sorted(PRESETS)))
def test_every_preset_keeps_clean_data(seed, preset):
    r = _clean_run(seed, Settings.preset(preset))
    assert np.max(np.abs(r.distance_m - r.distance_raw_m)) <= CLEAN_LIMIT_M


@pytest.mark.parametrize("seed", [276, 1726, 2399])
@pytest.mark.parametrize("preset", ["recommended", "search-back"])
def test_clean_seeds_that_search_back_changed(seed, preset):
    # issue 12: these seeds' clean logs were changed by 0.20, 0.31 and 0.68 m with the
    # recommended preset (0.20, 0 and 0.88 m with search-back alone). At 2.5-5 m/s the
    # 5 cm pulses at 100 Hz make the observer's acceleration ripple by +-0.1-0.15 m/s^2,
    # as much as the quiet band: the search-back walked back into that ripple, taking
    # its first peak up to a window before the crossing as the onset, and the 7-9 s
    # intervals it opened carried the ripple's error at their ends over their whole
    # length. The band is now widened by the ripple seen over the baseline.
    settings = Settings.preset(preset) if preset in PRESETS else Settings(onset=preset)
    r = _clean_run(seed, settings)
    assert np.max(np.abs(r.distance_m - r.distance_raw_m)) <= CLEAN_LIMIT_M


def test_clean_seed_1496_with_the_hermite_candidate():
    # at 4.5-5.8 m/s (about one 5 cm pulse a sample at 100 Hz) the observer's acceleration
    # ripples by +-0.3 m/s^2; the recommended preset opens a 6.3 s interval there and the
    # Hermite candidate's end slopes carry the ripple: a -0.068 m correction (1.35 pulses),
    # the one seed of 3000 over 0.05 m (benchmarks/clean_data.py) until the quantisation
    # guard (README, Step 5 guards) refused corrections within two pulses; with the
    # noise-aware detector (quantisation_sigmas) that interval does not open at all
    r = _clean_run(1496, Settings.preset("recommended"))
    first = next(e for e in r.events if e.end_index > e.start_index)
    assert first.reason == Reason.QUANTISATION
    assert np.max(np.abs(r.distance_m - r.distance_raw_m)) <= CLEAN_LIMIT_M
    r = _clean_run(1496, Settings.preset("recommended", quantisation_sigmas=3.0))
    assert not any(e.accepted for e in r.events)
    assert r.events[0].start_index > 4500  # only one, opened at the end of the log
    assert np.max(np.abs(r.distance_m - r.distance_raw_m)) <= CLEAN_LIMIT_M


@pytest.mark.xfail(
    strict=True,
    reason="not traced: search-back with the straight line (a variant, not a preset) "
    "accepts a -0.130 m correction (2.6 pulses) over 43.8-49.0 s of clean seed 2494 "
    "(benchmarks/clean_data.py, seeds 0-2999: the one case over 0.05 m)",
)
def test_clean_seed_2494_with_search_back_and_the_line():
    r = _clean_run(2494, Settings(onset="search-back", interpolation="linear"))
    assert not any(e.accepted and abs(e.correction_m) > 2 * AXLE.pulse_distance_m for e in r.events)


def test_interpolation_is_the_straight_line():
    v = np.array([1.0, 9.0, -3.0, 7.0, 2.0, 2.0])
    out = interpolate_intervals(v, [(1, 4)])
    np.testing.assert_allclose(out, [1.0, 9.0, 6.666666666666667, 4.333333333333333, 2.0, 2.0])


def test_truncation_keeps_a_residual_speed_error_for_ever():
    # ALGORITHM.md §5 example: constant speed, a slide then a slip with accelerations
    # beyond the bounds; after the wheel rolls freely again the truncated speed keeps a
    # residual error, so its distance error grows linearly while the encoder's stays put.
    n = 20000
    accel = np.zeros(n)
    accel[1000:1050] = -3.0  # slide: the wheel decelerates hard
    accel[1050:1200] = 1.0  # then spins back up to the train speed
    r = truncate_acceleration(accel, 10.0, T, 0.5, -0.8)
    v_wheel = 10.0 + np.concatenate([[0.0], np.cumsum(accel[:-1]) * T])
    assert abs(v_wheel[-1] - 10.0) < 1e-9
    residual = r.speed_mps[-1] - 10.0
    # truncated: -0.8 * 0.5 s + 0.5 * 1.5 s = +0.35 m/s that never goes away
    assert residual == pytest.approx(0.35, abs=1e-9)
    err = r.distance_m - 10.0 * np.arange(n) * T
    assert err[-1] - err[10000] == pytest.approx(residual * (n - 1 - 10000) * T, rel=1e-6)


def test_truncation_method_through_the_pipeline(rng):
    _speed, wheel = profile(rng, 6000, slips=2)
    d = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * T])
    r = compensate_axle(counts_from_distance(d), AXLE, settings=Settings(method="truncation"))
    assert r.events == []
    assert r.slip.any()  # samples whose acceleration was clipped
    assert np.all(np.diff(r.speed_mps) <= 0.5 * T + 1e-12)
