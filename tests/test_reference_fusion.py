"""The slow fusion reference (tests/reference_fusion.py) checked on its own, then as the
oracle of the compiled engine (docs/fusion.md; STYLE.md "an independent slow reference").

Part 1 needs nothing but the reference: synthetic logs with a known true distance.
Part 2 and 3 compare it with ``slipslide.fusion`` (batch smoother, causal filter,
streaming ``TrainOdometer``) on random logs drawn by hypothesis.
"""

from __future__ import annotations

import functools
import itertools
import re
import tomllib
from collections.abc import Iterator
from dataclasses import replace
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from reference_fusion import (
    ADHERED,
    REFERENCE_SPLIT,
    SLIDE,
    SLIP,
    Output,
    Params,
    causal_filter,
    dead_axles,
    dead_span_outs,
    dead_spans,
    driven_factor,
    faulty_axles,
    fuse_reference,
    intervals,
    lower_median,
    model,
    observe,
    reference_spans,
    reference_split,
    sliding_rail_brakes,
    start_state,
    steady_state_gain,
    streaming_dead,
    streaming_jitter,
    streaming_share,
)

RATE = 100.0
A_MAX, D_MAX = 1.2, 1.5
#: (circumference m, pulses per revolution, powered)
UNPOWERED = (3.0188, 60, False)
POWERED_1 = (2.9714, 60, True)
POWERED_2 = (3.0426, 60, True)


# ---------------------------------------------------------------------------------------
# synthetic logs with a known truth
# ---------------------------------------------------------------------------------------


def speed_profile(
    segments: list[tuple[float, float]], rate: float = RATE, ease_s: float = 2.0
) -> np.ndarray:
    """Train speed (m/s) from (duration s, acceleration m/s^2) segments, from rest.

    The acceleration steps are eased over ``ease_s`` (jerk 0.5 m/s^3 for a 1 m/s^2 step):
    with the default sigma_u an abrupt stop makes the observer undershoot by 0.26 m/s,
    beyond the 0.2 m/s gate, and the one axle would rightly be flagged at the stop.
    """
    accel = np.concatenate([np.full(round(dur * rate), acc) for dur, acc in segments])
    width = max(1, round(ease_s * rate))
    padded = np.concatenate([np.zeros(width), accel, np.full(width, accel[-1])])
    accel = np.convolve(padded, np.ones(width) / width, mode="same")[width:-width]
    return np.maximum(np.cumsum(accel) / rate, 0.0)


def distance(speed: np.ndarray, rate: float = RATE) -> np.ndarray:
    """Trapezoidal distance (m) of a speed series, 0 at the first sample."""
    steps = (speed[1:] + speed[:-1]) / (2 * rate)
    return np.concatenate([[0.0], np.cumsum(steps)])


def pulse_counts(rolled_m: np.ndarray, circumference_m: float, ppr: int, phase: float, start: int):
    """Unwrapped counts of an encoder whose wheel rolled ``rolled_m``."""
    return np.floor(rolled_m / (circumference_m / ppr) + phase).astype(np.int64) + start


def eased_braking(
    rate: float, seconds: float, start: float, end: float, decel: float
) -> tuple[np.ndarray, np.ndarray]:
    """Times and train speed: 20 m/s, braking at ``decel`` m/s^2 from ``start`` to ``end``
    s, each step of the deceleration eased over 2 s (a moving mean)."""
    t = np.arange(round(seconds * rate)) / rate
    brake = np.where((t >= start) & (t < end), -decel, 0.0)
    width = round(2.0 * rate)
    padded = np.concatenate([np.zeros(width), brake, np.zeros(width)])
    brake = np.convolve(padded, np.ones(width) / width, mode="same")[width:-width]
    return t, 20.0 + np.cumsum(brake) / rate


def bump(n: int, k0: int, width: int, amplitude: float) -> np.ndarray:
    """A smooth sin^2 bump of ``amplitude`` (m/s) over ``width`` samples from ``k0``."""
    out = np.zeros(n)
    out[k0 : k0 + width] = amplitude * np.sin(np.linspace(0, np.pi, width)) ** 2
    return out


def run(
    wheel_speeds: list[np.ndarray],
    axles: list[tuple[float, int, bool]],
    smooth: bool,
    accel: np.ndarray | None = None,
    params: Params = Params(),  # noqa: B008 - frozen
    rate: float = RATE,
    braked: list[bool] | None = None,
) -> Output:
    counts = [
        pulse_counts(distance(w, rate), c, ppr, phase=0.37 * (i + 1) % 1, start=1000 * i)
        for i, (w, (c, ppr, _)) in enumerate(zip(wheel_speeds, axles, strict=True))
    ]
    q = [c / ppr for c, ppr, _ in axles]
    powered = [pw for _, _, pw in axles]
    return reference_once(
        counts, q, powered, rate, accel, A_MAX, D_MAX, params, smooth, braked=braked
    )


_REFERENCE_RUNS: dict[tuple, Output] = {}


def reference_once(
    counts, q, powered, sample_rate_hz, accel, a_max, d_max, p, smooth=True, braked=None
):
    """:func:`fuse_reference`, run once per distinct input: the scenario logs of Part 1 and
    Part 2 are the same logs (keyed on the inputs' exact bytes, so nothing else is shared;
    the outputs are only read). ``braked=None``: every axle braked."""
    braked = [True] * len(q) if braked is None else [bool(x) for x in braked]
    key = (
        tuple(np.asarray(c, dtype=np.int64).tobytes() for c in counts),
        tuple(float(x) for x in q),
        tuple(bool(x) for x in powered),
        float(sample_rate_hz),
        None if accel is None else np.asarray(accel, dtype=np.float64).tobytes(),
        float(a_max),
        float(d_max),
        p,
        bool(smooth),
        tuple(braked),
    )
    if key not in _REFERENCE_RUNS:
        _REFERENCE_RUNS[key] = fuse_reference(
            counts, q, powered, sample_rate_hz, accel, a_max, d_max, p, smooth, braked=braked
        )
    return _REFERENCE_RUNS[key]


#: rest, 1.0 m/s^2 to 8 m/s, cruise, brake at 1.0 m/s^2 to rest, rest (27 s)
TRIP = [(2.0, 0.0), (8.0, 1.0), (6.0, 0.0), (8.0, -1.0), (3.0, 0.0)]
SMOOTH_AND_CAUSAL = pytest.mark.parametrize("smooth", [True, False], ids=["smoother", "causal"])


# ---------------------------------------------------------------------------------------
# Part 1: self-checks of the reference
# ---------------------------------------------------------------------------------------


def test_the_gain_is_the_limit_of_the_riccati_recursion():
    """solve_discrete_are is called on the transposed system: check against iteration."""
    T, sigma_u, q = 0.01, 1.0, 3.0188 / 60
    A, _, H, Q, R = model(T, sigma_u, q)
    P = np.zeros((4, 4))
    for _ in range(20000):
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        P_next = A @ ((np.eye(4) - K @ H) @ P) @ A.T + Q
        if np.allclose(P_next, P, rtol=1e-14, atol=0):
            break
        P = P_next
    else:
        pytest.fail("the Riccati recursion did not converge")
    np.testing.assert_allclose(steady_state_gain(T, sigma_u, q), K[:, 0], rtol=1e-9)


def test_the_observer_tracks_a_constant_acceleration_exactly():
    """Noise-free y = v0 t + a t^2 / 2 from its exact state: no error at any sample."""
    T, acc, v0 = 0.02, 0.7, 3.0
    t = np.arange(500) * T
    y = v0 * t + acc * t**2 / 2
    d, v, a = observe(y, T, 1.0, 0.05, [0.0, v0, acc, 0.0])
    np.testing.assert_allclose(d, y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(v, v0 + acc * t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a, acc, rtol=0, atol=1e-9)


@SMOOTH_AND_CAUSAL
def test_clean_single_axle_gives_the_counted_distance(smooth):
    speed = speed_profile(TRIP)
    res = run([speed], [UNPOWERED], smooth)
    counted = res.axle_distance_raw[0]
    pulse = UNPOWERED[0] / UNPOWERED[1]
    assert counted[-1] > 100.0, "a real trip"
    assert np.max(np.abs(res.distance - counted)) < pulse
    assert np.all(res.state == ADHERED)
    assert np.all(res.used)
    # nothing excluded: the compensated distance is the axle's own
    np.testing.assert_allclose(res.axle_distance[0], counted, atol=1e-9)


@SMOOTH_AND_CAUSAL
def test_a_dead_axle_is_left_out_and_the_distance_follows_the_others(smooth):
    speed = speed_profile(TRIP)
    axles = [UNPOWERED, (3.01, 60, False), (2.99, 60, False)]
    res = run([speed, speed, np.zeros_like(speed)], axles, smooth)
    alone = run([speed, speed], axles[:2], smooth)
    moving = speed > 1.0
    assert not res.used[2][moving].any()
    assert np.all(res.state[2][moving] != ADHERED)
    assert res.used[0][moving].all() and res.used[1][moving].all()
    pulse = max(c / p for c, p, _ in axles)
    # the dead axle is averaged in until its error passes the gate, which near standstill
    # is widened by low_speed_gate: measured 0.055 m (smoother) and 0.153 m (causal) lost
    lag = 2 if smooth else 4
    assert np.max(np.abs(res.distance - alone.distance)) < lag * pulse
    assert abs(res.distance[-1] - distance(speed)[-1]) < (lag + 1) * pulse


@SMOOTH_AND_CAUSAL
def test_a_wheel_lock_among_moving_axles_is_a_slide(smooth):
    speed = speed_profile(TRIP)
    n = speed.size
    k0 = round(12 * RATE)  # cruising at 8 m/s
    locked = speed.copy()
    locked[k0 : k0 + round(2 * RATE)] = 0.0
    axles = [UNPOWERED, (3.01, 60, False), POWERED_1]
    res = run([speed, speed, locked], axles, smooth)
    assert np.all(res.state[2][k0 + 20 : k0 + 200] == SLIDE)
    assert not res.used[2][k0 + 20 : k0 + 200].any()
    assert not (res.state[:2] != ADHERED).any()
    assert abs(res.distance[-1] - distance(speed)[-1]) < 0.2
    assert n > k0 + 400


@SMOOTH_AND_CAUSAL
def test_a_slip_on_a_powered_axle_does_not_move_the_distance(smooth):
    speed = speed_profile(TRIP)
    n = speed.size
    k0 = round(6 * RATE)  # accelerating: traction slip
    slipping = speed + bump(n, k0, round(3 * RATE), 1.5)
    axles = [UNPOWERED, POWERED_1, POWERED_2]
    res = run([speed, slipping, speed], axles, smooth)
    clean = run([speed, speed, speed], axles, smooth)
    # (reading 57: at rest the train moves as its median wheel, the slipped driven axle
    # among them, whose learnt scale and pulse phase differ: the final stop comes to rest
    # 26 samples later in the causal filter and the distances part by up to 0.017 m there,
    # less than a pulse; 1e-9 before)
    atol = 1e-9 if smooth else 0.02
    np.testing.assert_allclose(res.distance, clean.distance, rtol=0, atol=atol)
    np.testing.assert_allclose(res.speed, clean.speed, rtol=0, atol=max(atol, 1e-9) * 5)
    # the slip is seen (wheel faster) and the axle's own distance is put right
    assert np.mean(res.state[1][k0 + 100 : k0 + 200] == SLIP) > 0.9
    assert not res.used[1][k0 + 100 : k0 + 200].any()
    true = distance(speed)[-1]
    raw_error = abs(res.axle_distance_raw[1][-1] - true)
    fixed_error = abs(res.axle_distance[1][-1] - true)
    assert raw_error > 2.0
    assert fixed_error < 0.2 * raw_error


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) of each maximal run of true samples."""
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))


def test_intervals_join_runs_across_left_out_samples_and_end_on_anomalies():
    """Rule 9 on hand-made rows: runs of state != 0 with only left-out samples between
    them are one interval, from its first anomalous sample to its last; a trusted adhered
    sample ends one; the left-out samples before the first, after the last, and a stretch
    left out with no anomaly, are in no interval. Correction: ``z - raw`` at the last
    sample minus the same at the sample before the first (0 from the log's start)."""
    #         0  1  2  3  4  5  6  7  8  9 10 11 12
    state = [0, 0, 1, 0, 0, 2, 0, 0, 0, 0, 1, 0, 0]
    left = [0, 1, 1, 1, 1, 1, 1, 0, 1, 0, 1, 1, 1]
    offset = [0, 0.1, -0.1, -0.3, -0.5, -0.6, -0.7, -0.7, -0.7, -0.7, -0.6, -0.4, -0.2]
    raw = np.arange(13) * 0.5
    z = raw + np.array(offset)
    found = intervals(np.array(state, np.int8), np.array(left, bool), z, raw)
    # (the plain runs of state != 0 were (2,2), (5,5), (10,10); the runs of state != 0 or
    # left out holding an anomaly (1,6), (10,12))
    assert [(a, b, kind) for a, b, kind, _ in found] == [(2, 5, "slip"), (10, 10, "slide")]
    assert [c for *_, c in found] == pytest.approx([-0.6 - 0.1, -0.6 - (-0.7)], abs=1e-12)
    # from the log's start, and to its end
    found = intervals(np.array([2, 0, 1, 0], np.int8), np.array([1, 1, 1, 1], bool), z[:4], raw[:4])
    assert found == [(0, 2, "slip", pytest.approx(-0.1, abs=1e-12))]
    # left out, never anomalous, and never left out: none
    for left_row in ([1, 1, 1, 1], [0, 0, 0, 0]):
        assert not intervals(np.zeros(4, np.int8), np.array(left_row, bool), z[:4], raw[:4])


@SMOOTH_AND_CAUSAL
def test_two_slip_bursts_closer_than_readmit_are_one_interval(smooth):
    """Rule 9: a driven axle slips twice, 0.3 s bursts 0.4 s apart at 50 Hz; its tests
    fire in two or more runs, and it is left out from the first to the second and for
    ``readmit_s`` after it. One interval, from the first anomalous sample to the last,
    every sample of it one kind in the smoother's state column (a run of tests each was
    two intervals); the left-out samples before the first and after the last (the
    passes' readmissions) are in no interval and keep state 0."""
    rate = 50.0
    readmit_n = round(Params().readmit_s * rate)
    speed = speed_profile([(1.0, 0.0), (6.0, 0.8), (3.0, 0.0)], rate=rate)
    n = speed.size
    k0, width, apart = round(5 * rate), round(0.3 * rate), round(0.4 * rate)
    slipping = speed + bump(n, k0, width, 1.0) + bump(n, k0 + width + apart, width, 1.0)
    axles = [UNPOWERED, (3.01, 60, False), POWERED_1]
    res = run([speed, speed, slipping], axles, smooth, rate=rate)
    assert res.left_out is not None
    passes = res.extra["pass_state"] if smooth else res.state  # rule 4's states
    tests = _runs(passes[2] != ADHERED)
    assert len(tests) >= 2, tests  # the old rule's intervals, one per run
    assert all(b0 - a1 - 1 < readmit_n for (_, a1), (b0, _) in itertools.pairwise(tests))
    found = intervals(passes[2], res.left_out[2], res.axle_distance[2], res.axle_distance_raw[2])
    assert len(found) == 1, found
    first, last, kind, correction = found[0]
    # the interval's ends are anomalous samples: the first run's first, the last run's last
    assert (first, last) == (tests[0][0], tests[-1][1]), (found, tests)
    assert res.left_out[2][first : last + 1].all()
    # the left-out tail after it (the axle waits readmit_n samples to be taken back) is in
    # no interval
    tail = np.arange(last + 1, last + readmit_n)
    assert res.left_out[2][tail].all() and not res.left_out[2][last + readmit_n]
    # taken at the last anomalous sample, from the sample before the first
    offset = res.axle_distance[2] - res.axle_distance_raw[2]
    assert correction == pytest.approx(offset[last] - offset[first - 1], abs=1e-12)
    assert kind == "slip" and correction < -0.1  # the axle over-read
    if smooth:
        # the backward pass's readmission: left out before the first anomalous sample, and
        # in no interval either
        assert res.left_out[2][first - 1] and res.state[2][first - 1] == ADHERED
        assert np.all(res.state[2][first : last + 1] == SLIP)
        assert not np.any(np.delete(res.state[2], np.arange(first, last + 1)))
        assert not np.any(res.state[2][tail])  # left out, in no interval: state 0
        # the output states give the same interval (the engine comparison reads them)
        again = intervals(
            res.state[2], res.left_out[2], res.axle_distance[2], res.axle_distance_raw[2]
        )
        assert again == found
    for i in (0, 1):  # the free-rolling axles: adhered, no interval
        assert not (res.state[i] != ADHERED).any()
        assert not intervals(
            res.state[i], res.left_out[i], res.axle_distance[i], res.axle_distance_raw[i]
        )
    true = distance(speed, rate)
    assert np.max(np.abs(res.distance - true)) < 0.1
    # the axle's own distance put right (the causal filter's only from when it saw the
    # slip: measured 0.14 m of 0.27 m left)
    fixed_error = abs(res.axle_distance[2][-1] - true[-1])
    raw_error = abs(res.axle_distance_raw[2][-1] - true[-1])
    assert fixed_error < (0.25 if smooth else 0.75) * raw_error, (fixed_error, raw_error)


def _scenarios():
    """Synthetic logs (wheel speeds, axles, accelerometer, true train speed) by name."""
    rng = np.random.default_rng(7)
    speed = speed_profile(TRIP)
    n = speed.size
    t = np.arange(n) / RATE
    true_accel = np.gradient(speed, 1 / RATE)
    accel = true_accel + 0.04 + 0.02 * rng.standard_normal(n) + 0.1 * np.sin(2 * np.pi * 7 * t)
    k_slip = round(6 * RATE)  # accelerating: traction slip
    k_brake = round(17 * RATE)  # braking: slide
    slip = speed + bump(n, k_slip, round(3 * RATE), 1.5)
    slide = np.maximum(speed - bump(n, k_brake, round(3 * RATE), 2.5), 0.0)
    slip_on_brake = speed + bump(n, k_brake, round(3 * RATE), 2.0)
    two_powered = [POWERED_1, POWERED_2]
    return {
        "clean": ([speed, speed], [UNPOWERED, POWERED_1], None, speed),
        "slip": ([speed, slip, speed], [UNPOWERED, POWERED_1, POWERED_2], None, speed),
        "dead": ([speed, np.zeros(n)], [UNPOWERED, POWERED_1], None, speed),
        # two powered axles that disagree (one slides, one slips): the filter coasts
        "coast": ([slide, slip_on_brake], two_powered, None, speed),
        "coast-accel": ([slide, slip_on_brake], two_powered, accel, speed),
        "slip-slide-accel": ([slip, slide, speed], [POWERED_1, POWERED_2, UNPOWERED], accel, speed),
        # every axle slips or slides together
        "common-slide": ([slide, slide], two_powered, None, speed),
        "common-slip-accel": ([slip, slip], two_powered, accel, speed),
    }


SCENARIOS = _scenarios()
#: the scenarios with an adhered free-rolling axle throughout: D is that axle's distance
WITH_REFERENCE = ["clean", "slip", "dead", "slip-slide-accel"]


@functools.cache
def run_scenario(name: str, smooth: bool) -> Output:
    wheels, axles, accel, _ = SCENARIOS[name]
    return run(wheels, axles, smooth, accel=accel)


def _bounds_cases() -> Iterator[Any]:
    for name in SCENARIOS:
        for smooth in (True, False):
            pass_name = "smoother" if smooth else "causal"
            yield pytest.param(name, smooth, id=f"{name}-{pass_name}")


@pytest.mark.parametrize(("name", "smooth"), list(_bounds_cases()))
def test_the_bounds_contain_the_true_distance(name, smooth):
    speed = SCENARIOS[name][3]
    res = run_scenario(name, smooth)
    true = distance(speed)
    assert np.all(res.lo < res.distance) and np.all(res.distance < res.hi)
    assert np.all(res.lo <= true), f"first over-reading at {np.argmax(res.lo > true)}"
    assert np.all(true <= res.hi), f"first under-reading at {np.argmax(true > res.hi)}"


def test_agreeing_wheels_do_not_run_on_driven_axles_only():
    """docs/fusion.md Step 3 rule 6, agreeing wheels (51557cc): only with ``has_free``. The
    two driven wheels of ``common-slip-accel`` slip by one and the same amount (one
    inverter) and agree at every sample of the smoother's gap; under c6fc0a6 the rule
    bridged it by them (lower bound 0.28 m above the truth). Now the gap's speed is the
    accelerometer's, the same as with the rule left out; its bounds hold both readings
    (d61f184): the wheels' band runs up to 2.94 m of distance ahead of the bridge inside
    the gap (``apart`` -2.94 m at the most, -2.93 m at ``g1``), so each bound moves out by
    up to 2.94 m, the final half-width 6.70 -> 9.63 m, the truth inside either way (0.089 m from the upper bound
    at the closest, as without). With the clause left out (``Params.both_readings``
    False) the bounds are those of the rule left out."""
    wheels, axles, accel, _ = SCENARIOS["common-slip-accel"]
    res = run_scenario("common-slip-accel", True)
    without = run(wheels, axles, True, accel=accel, params=Params(agreeing_wheels=False))
    no_both = run(wheels, axles, True, accel=accel, params=Params(both_readings=False))
    assert res.extra["gaps"] and res.extra["agreeing_gaps"] == []
    assert np.isnan(res.extra["band_lo"]).all() and np.isnan(res.extra["band_hi"]).all()
    np.testing.assert_array_equal(res.distance, without.distance)
    np.testing.assert_array_equal(no_both.hi, without.hi)
    np.testing.assert_array_equal(no_both.lo, without.lo)
    assert res.extra["both_readings_gaps"] == res.extra["gaps"]
    (_, g1), *_ = res.extra["gaps"]
    widened = res.hi - without.hi
    np.testing.assert_allclose(widened, without.lo - res.lo, rtol=0, atol=1e-9)
    assert widened.min() >= -1e-12
    assert np.nanmin(res.extra["both_apart"]) == pytest.approx(-2.94, abs=0.005)
    assert res.extra["both_apart"][g1] == pytest.approx(-2.93, abs=0.005)
    assert widened.max() == pytest.approx(2.94, abs=0.005)
    true = distance(SCENARIOS["common-slip-accel"][3])
    assert np.all(res.lo <= true) and np.all(true <= res.hi)


def _follow_cases():
    for name in WITH_REFERENCE:
        for smooth in (True, False):
            pass_name = "smoother" if smooth else "causal"
            yield pytest.param(name, smooth, id=f"{pass_name}-{name}")


@pytest.mark.parametrize(("name", "smooth"), list(_follow_cases()))
def test_the_distance_follows_the_free_rolling_axle(name, smooth):
    speed = SCENARIOS[name][3]
    res = run_scenario(name, smooth)
    true = distance(speed)
    assert true[-1] > 100.0
    assert np.max(np.abs(res.distance - true)) < 0.1


@pytest.mark.parametrize(
    ("cut", "smooth"),
    [
        ("start", True),
        ("start", False),
        ("end", True),
        ("end", False),
        ("both", True),
        ("both", False),
    ],
)
def test_a_log_cut_while_moving(cut, smooth):
    """From rest to 15 m/s and on (cut at the end), the reverse (cut at the start), or 3 s
    at 15 m/s (cut at both ends): D within 0.5 m and the bounds hold the truth."""
    speed = speed_profile([(2.0, 0.0), (15.0, 1.0), (8.0, 0.0)])
    if cut == "start":
        speed = speed[::-1].copy()
    elif cut == "both":
        speed = np.full(round(3 * RATE), 15.0)
    axles = [UNPOWERED, POWERED_1, POWERED_2]
    res = run([speed, speed, speed], axles, smooth)
    true = distance(speed)
    assert true[-1] > 40.0
    assert abs(res.distance[-1] - true[-1]) < 0.5
    assert np.all(res.lo <= true) and np.all(true <= res.hi)


#: ``Axle.braked`` on the clean TRIP (braking at 1 m/s^2 from 8 m/s, every wheel rolling
#: with the train): (axles, braked); an unbraked free-rolling a0 alone (Wb / W = 0), and
#: beside a braked free-rolling a1 (Wb / W = 1/2); the driven axle is braked
UNBRAKED = {
    "one-free": ([UNPOWERED, POWERED_1], [False, True]),
    "two-free": ([UNPOWERED, (3.01, 60, False), POWERED_1], [False, True, True]),
}


@SMOOTH_AND_CAUSAL
@pytest.mark.parametrize("case", list(UNBRAKED))
def test_an_unbraked_free_axle_has_no_braking_creep_in_the_upper_bound(
    case: str, smooth: bool
) -> None:
    """docs/fusion.md Step 2 rule 5 and Step 3 rule 7: under braking (``A < -1e-9``) with
    an unpowered axle in ``U``, ``C_hi`` grows by ``brake_creep_ratio * (Wb / W) * |dD|``,
    ``Wb`` the braked axles of ``U``. Declaring the free-rolling a0 unbraked changes nothing
    but the upper bound, which grows less, by exactly the unbraked share of that term at
    every braking sample (``braked`` is read nowhere else)."""
    axles, braked = UNBRAKED[case]
    speed = speed_profile(TRIP)
    wheels = [speed] * len(axles)
    every = run(wheels, axles, smooth)  # every axle braked, the default
    assert every is run(wheels, axles, smooth, braked=[True] * len(axles))
    some = run(wheels, axles, smooth, braked=braked)
    for label in ("distance", "speed", "accel", "lo", "state", "used", "axle_distance", "scales"):
        np.testing.assert_array_equal(getattr(some, label), getattr(every, label), err_msg=label)
    margin = every.hi - every.distance
    margin_some = some.hi - some.distance
    assert margin_some[-1] < margin[-1]
    assert np.all(margin_some <= margin)
    # the difference, sample by sample: at a trusted braking sample k >= 1 whose U holds an
    # unpowered axle, brake_creep_ratio * (1 - Wb / W) * |dD(k)|
    powered = np.array([pw for _, _, pw in axles])
    unbraked_share = np.zeros(speed.size)
    for k in range(1, speed.size):
        U = np.flatnonzero(every.used[:, k])
        if U.size and not powered[U].all() and every.accel[k] < -1e-9:
            unbraked_share[k] = sum(not braked[i] for i in U) / U.size
    dD = np.abs(np.diff(every.distance, prepend=every.distance[0]))
    expected = np.cumsum(Params().brake_creep_ratio * unbraked_share * dD)
    np.testing.assert_allclose(margin - margin_some, expected, rtol=0, atol=1e-12)
    # the share: 1 with a0 alone in U, 1/2 beside a1, over the whole brake (32 m) and
    # wherever the observers' A dips below -1e-9 while cruising (measured 60.5 m of 112 m)
    assert set(np.unique(unbraked_share)) == {0.0, 1.0 if case == "one-free" else 0.5}
    braked_m = float(np.sum(dD[unbraked_share > 0]))
    assert 30.0 < braked_m < every.distance[-1], braked_m
    # the unbraked bound still holds the truth (the wheels roll with the train here)
    true = distance(speed)
    assert np.all(some.lo <= true) and np.all(true <= some.hi)


def _braking_slide_on_the_free_axle() -> tuple[
    list[np.ndarray], list[tuple[float, int, bool]], float, np.ndarray
]:
    """100 Hz, 24 s, no accelerometer: 20 m/s, braking at 0.5 m/s^2 from 2 s to 18 s (2 s
    eased steps), down to 12 m/s. The driven a0 rolls with the train throughout; the
    free-rolling a1 slides up to 3 m/s below it, a raised cosine over 5 s from 8 s. Counts
    ``floor(rolled / pulse distance)``. Returns wheel speeds, axles (circumference, pulses
    per revolution, powered), rate, true train speed."""
    rate = 100.0
    t, speed = eased_braking(rate, 24.0, 2.0, 18.0, 0.5)
    k0, span = round(8.0 * rate), round(5.0 * rate)
    slide = np.zeros(t.size)
    slide[k0 : k0 + span] = 1.5 * (1 - np.cos(2 * np.pi * np.arange(span) / span))
    return [speed, np.maximum(speed - slide, 0.0)], [POWERED_1, UNPOWERED], rate, speed


def test_a_braking_gap_is_not_bridged_below_its_fastest_wheel_and_the_chord() -> None:
    """docs/fusion.md Step 3 rule 6, ``braking_accel``: the only free-rolling axle slides
    3 m/s under braking at 0.5 m/s^2 without an accelerometer; the healthy driven a0 is
    left out beside it (taken for slipping), so the smoother bridges the slide with the
    Hermite, whose end acceleration is a single sample of a1 recovering (+1.17 m/s^2 while
    the train brakes). With the rule (``Va - Vb > braking_accel * L``) the bridge is lifted
    to the fastest wheel, capped by the straight line between the gap's ends. Measured
    final |D - true|: 0.06 m with the default braking_accel, 3.05 m with the rule off
    (both without Step 2 rule 2's braking witness, ``Params.braking_witness = False``: with
    it, the spec, F2 relocks to a0 after readmit_s and the gap is B's alone, 0.02 m)."""
    wheels, axles, rate, speed = _braking_slide_on_the_free_axle()
    counts = [
        pulse_counts(distance(w, rate), c, ppr, phase=0.0, start=0)
        for w, (c, ppr, _) in zip(wheels, axles, strict=True)
    ]
    q = [c / ppr for c, ppr, _ in axles]
    powered = [pw for _, _, pw in axles]
    true = distance(speed, rate)
    # Step 2 rule 2's braking witness (which reads braking_accel too) mends most of this
    # slide in the forward passes; left out, the log has the gap this rule is about
    runs = {
        ba: reference_once(
            counts,
            q,
            powered,
            rate,
            None,
            A_MAX,
            D_MAX,
            Params(braking_accel=ba, braking_witness=False),
        )
        for ba in (Params().braking_accel, 100.0)
    }
    ref, ref_off = runs[Params().braking_accel], runs[100.0]
    # one interior gap over the slide, the same either way (the rule moves no sample in or
    # out of a gap), braking by the rule's test with the default and not with 100 m/s^2
    assert ref.extra["gaps"] == ref_off.extra["gaps"]
    assert len(ref.extra["gaps"]) == 1
    g0, g1 = ref.extra["gaps"][0]
    assert 7.5 * rate < g0 < g1 < 13.5 * rate
    assert ref.extra["braking_gaps"] == [(g0, g1)] and ref_off.extra["braking_gaps"] == []
    ka, kb = g0 - 1, g1 + 1
    L = (g1 - g0 + 2) / rate
    assert ref.speed[ka] - ref.speed[kb] > Params().braking_accel * L
    # the passes' states (rule 4, those rule 6 reads): the healthy a0 is taken for slipping
    # over the whole gap, a1 for sliding and, as it recovers, for slipping too: every axle
    # "slips" on part of the gap, where the slips clamp would have held the bridge under
    # the slowest wheel
    gap = np.arange(g0, g1 + 1)
    passes = ref.extra["pass_state"][:, gap]
    assert not ref.used.any(axis=0)[gap].any()
    assert np.all(passes[0] == SLIP)
    assert set(np.unique(passes[1])) == {SLIP, SLIDE}
    every_slip = np.all(passes == SLIP, axis=0)
    assert every_slip.sum() > 0.2 * gap.size, every_slip.sum()
    # the distance: within 1 m of the truth with the rule, worse without it
    error, error_off = abs(ref.distance[-1] - true[-1]), abs(ref_off.distance[-1] - true[-1])
    assert error < 1.0 and error_off > 2.0 * error, (error, error_off)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    # the lift never moves the bridge above the chord (no sample of the gap has every axle
    # sliding, so the slides clamp cannot): where the wheel clamps raised the gap formula,
    # the result is at most the straight line; and it did raise it
    bridge, lifted, chord = (ref.extra[key][gap] for key in ("bridge", "wheel_clamped", "chord"))
    assert not np.all(passes == SLIDE, axis=0).any()
    raised = lifted > bridge
    assert raised.sum() > 0.5 * gap.size, raised.sum()
    assert np.all(lifted[raised] <= chord[raised] + 1e-12)
    tau = (gap - ka) / rate
    np.testing.assert_allclose(chord, ref.speed[ka] + (ref.speed[kb] - ref.speed[ka]) * tau / L)
    # the rule off: the bridge is the Hermite's, only the slips clamp may lower it
    off_bridge, off_clamped = ref_off.extra["bridge"][gap], ref_off.extra["wheel_clamped"][gap]
    assert np.all(off_clamped <= off_bridge)
    assert np.all(off_clamped[~every_slip] == off_bridge[~every_slip])
    # the spec, the braking witness in: a shorter gap inside this one, still braking, and
    # the distance as close
    spec = reference_once(counts, q, powered, rate, None, A_MAX, D_MAX, Params())
    assert len(spec.extra["gaps"]) == 1 and spec.extra["braking_gaps"] == spec.extra["gaps"]
    s0, s1 = spec.extra["gaps"][0]
    assert g0 <= s0 and s1 < g1
    assert abs(spec.distance[-1] - true[-1]) < 1.0
    assert np.all(spec.lo <= true) and np.all(true <= spec.hi)


#: rest, 1.0 m/s^2 to 10 m/s, 30 s at 10 m/s, brake at 1.0 m/s^2 to rest, rest (55 s)
LONG_TRIP = [(2.0, 0.0), (10.0, 1.0), (30.0, 0.0), (10.0, -1.0), (3.0, 0.0)]
#: a free-rolling axle, then two driven ones (Step 3 rule 0b's logs)
FREE_AND_DRIVEN = [UNPOWERED, POWERED_1, POWERED_2]


def _a_sensor_miscounts(
    fault: str = "spurious",
    axle: int = 0,
    rate: float = 50.0,
    seconds: float | None = None,
    seed: int = 17,
) -> tuple[Log, np.ndarray]:
    """Step 3 rule 0b's logs: a free-rolling axle (a0) and two driven ones (a1, a2), every
    wheel on the train's speed, 16-bit counters, no accelerometer. Over ``LONG_TRIP`` from
    rest, or with ``seconds`` a log of that length at a steady 10 m/s from its first
    sample. Axle ``axle``'s sensor then miscounts (a seeded rng): ``fault = "spurious"``
    counts Poisson 20 extra pulses a second wherever the train moves above 1 m/s (10 m/s:
    1 m/s, 10 % over); ``"drops"`` loses each pulse with probability 0.1 above 6 m/s (it
    jitters too, but reads less); ``"none"`` counts right. Returns the log (the engine's
    form) and the true distance."""
    if seconds is None:
        speed = speed_profile(LONG_TRIP, rate=rate)
    else:
        speed = np.full(round(seconds * rate) + 1, 10.0)
    log = _wheels_log([speed] * 3, FREE_AND_DRIVEN, rate, None)
    rng = np.random.default_rng(seed)
    name = f"a{axle}"
    counts = log["counts"][name]
    steps = np.diff(counts, prepend=counts[0])
    if fault == "spurious":
        steps = steps + np.where(speed > 1.0, rng.poisson(20.0 / rate, speed.size), 0)
    elif fault == "drops":
        steps = np.where(speed > 6.0, rng.binomial(steps, 0.9), steps)
    elif fault != "none":
        raise ValueError(fault)
    log["counts"][name] = counts[0] + np.cumsum(steps)
    return log, distance(speed, rate)


def _reference_of(
    log: Log,
    names: list[str] | None = None,
    params: Params = Params(),  # noqa: B008
    smooth: bool = True,
):
    """The batch reference (``smooth``; else the causal filter) on ``log``'s axles
    ``names`` (all of them by default), from the log's own numbers (Part 1: no engine)."""
    names = list(log["axles"]) if names is None else names
    specs = [log["axles"][name] for name in names]
    return reference_once(
        [log["counts"][name] for name in names],
        [c / ppr for c, ppr, *_ in specs],
        [bool(pw) for _, _, _, pw, _ in specs],
        log["rate"],
        log["accel"],
        log["a_max"],
        log["d_max"],
        params,
        smooth,
        braked=[bool(br) for *_, br in specs],
    )


def test_a_free_rolling_sensor_counting_spurious_pulses_is_left_out():
    """docs/fusion.md Step 3 rule 0b (072004e, reference reading 47): over 55 s at 50 Hz
    (10 m/s for 30 s), the only free-rolling axle a0 counts Poisson 20 spurious pulses a
    second while the train moves, beside two sound driven axles. Over its 44 moving
    seconds it jitters (median 0.42 pulse^2, 7.2 times the others', whose regular pulses
    jitter 0.03-0.06) and reads 10.4 % over: it is faulty, left out as a dead
    axle is and put back slipping and unused everywhere, its distance the train's and its
    raw distance its own count, one slip interval over the whole log. The distance is the
    one of the log without a0 (to 1e-9), within 2 pulses of the truth (measured: 0.021 m
    at most, 400.00 m for 400.00 m); without the rule (``Params.faulty_sensors`` False)
    a0 is used on 6.7 % of the log and the distance ends 6.31 m over."""
    log, true = _a_sensor_miscounts("spurious")
    ref = _reference_of(log)
    alone = _reference_of(log, ["a1", "a2"])
    without = _reference_of(log, params=Params(faulty_sensors=False))
    n = true.size
    assert ref.extra["faulty"] == [0] and ref.extra["dead"] == []
    assert alone.extra.get("faulty", []) == []
    # put back: unused, slipping and left out everywhere, the train's distance, scale 1
    assert not ref.used[0].any() and np.all(ref.state[0] == SLIP) and ref.left_out[0].all()
    np.testing.assert_array_equal(ref.axle_distance[0], ref.distance)
    assert ref.scales[0] == 1.0
    c, ppr, *_ = log["axles"]["a0"]
    counts = log["counts"]["a0"]
    own = c / ppr * (counts - counts[0]).astype(np.float64)
    np.testing.assert_allclose(ref.axle_distance_raw[0], own, rtol=0, atol=1e-9)
    assert own[-1] > 1.05 * true[-1]  # it did over-read
    correction = ref.distance[-1] - own[-1]
    got = intervals(ref.state[0], ref.left_out[0], ref.axle_distance[0], ref.axle_distance_raw[0])
    assert len(got) == 1 and got[0][:3] == (0, n - 1, "slip")
    assert got[0][3] == pytest.approx(correction, abs=1e-9)
    # rules 1-10 on the others as if a0 were not in the file
    for field_ in ("distance", "speed", "accel", "lo", "hi"):
        np.testing.assert_allclose(
            getattr(ref, field_), getattr(alone, field_), rtol=0, atol=1e-9, err_msg=field_
        )
    for mine, theirs in ((1, 0), (2, 1)):
        np.testing.assert_array_equal(ref.state[mine], alone.state[theirs])
        np.testing.assert_array_equal(ref.used[mine], alone.used[theirs])
        np.testing.assert_allclose(
            ref.axle_distance[mine], alone.axle_distance[theirs], rtol=0, atol=1e-9
        )
        assert ref.scales[mine] == alone.scales[theirs]
    pulse = max(c / ppr for c, ppr, _ in FREE_AND_DRIVEN)
    error = np.max(np.abs(ref.distance - true))
    assert error < 2 * pulse, error
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    # without the rule the spurious pulses reach the distance
    assert without.extra.get("faulty", []) == []
    error_without = abs(without.distance[-1] - true[-1])
    assert error_without > 10 * error, (error, error_without)


def _blocks(pattern: list[int], blocks: int) -> np.ndarray:
    """Counts (from 0) whose increments repeat ``pattern`` ``blocks`` times."""
    return np.concatenate([[0], np.cumsum(np.tile(pattern, blocks))]).astype(np.int64)


@pytest.mark.parametrize(
    ("patterns", "powered", "blocks", "faulty"),
    [
        ([[2, 3, 2, 3, 2], [2] * 5, [2] * 5], [False, True, True], 20, [0]),
        ([[2, 2, 3, 2, 2], [2] * 5, [2] * 5], [False, False, True], 20, [0]),
        ([[2, 3, 2, 3, 2], [2] * 5], [False, True], 20, [0]),
        ([[2, 3, 2, 3, 2], [2] * 5, [2] * 5], [True, True, True], 20, []),
        ([[2, 3, 2, 3, 2], [2] * 5, [2] * 5], [False, True, True], 19, []),
        ([[1, 2, 3, 4, 5], [2] * 5, [2] * 5], [False, True, True], 20, []),
        ([[2, 3, 2, 3, 2], [1] * 5, [2] * 5], [False, True, True], 20, []),
        ([[2, 3, 2, 3, 2]], [False], 20, []),
    ],
    ids=[
        "jitters-and-over-reads",
        "one-spike-a-second",
        "two-axles-are-enough",
        "powered",
        "19-moving-seconds",
        "a-ramp-is-no-jitter",
        "a-mean-of-1-pulse-is-not-moving",
        "one-axle",
    ],
)
def test_the_spurious_pulse_statistic_by_hand(patterns, powered, blocks, faulty):
    """Rule 0b's statistic on increments worked out by hand, at 5 Hz (``m = 5``), every
    block the same. Against sound axles counting 2 pulses a sample (jitter 0, so the ratio
    takes the floor 1e-3): ``2 3 2 3 2`` has a flat line at 2.4, residuals -0.4, 0.6,
    -0.4, 0.6, -0.4, jitter 1.2 / 3 = 0.4 pulse^2 and reads 12 / 10 - 1 = 20 % over;
    ``2 2 3 2 2`` 0.8 / 3 = 0.267 pulse^2, 10 % over; the ramp ``1 .. 5`` lies on its line
    (jitter 0) however much it over-reads; a sound axle at exactly 1 pulse a sample makes
    no block a moving second (the mean must be above 1)."""
    counts = [_blocks(pattern, blocks) for pattern in patterns]
    q = [0.05] * len(counts)
    assert faulty_axles(counts, q, powered, 0.2) == faulty


@pytest.mark.parametrize(
    ("fault", "axle"),
    [("none", 0), ("drops", 0), ("spurious", 1)],
    ids=["sound", "free-axle-drops-pulses", "driven-axle-counts-spurious-pulses"],
)
def test_sensors_that_read_less_or_drive_are_not_faulty(fault, axle):
    """Rule 0b's controls on the same trip: nothing faulty when every sensor counts right;
    a free-rolling sensor that drops pulses jitters as well but reads less (the rule needs
    an over-read of 1 %); a driven axle with the spurious pulses is no free-rolling one
    (the rule is for unpowered axles). Nothing is left out by the rule. (Step 3's rule
    only: the batch keeps the sensor that reads less, docs/fusion.md 2a7242d; the causal
    filter's streaming rule 0b leaves such a sensor out since then, reference reading 54,
    ``test_the_causal_filter_leaves_out_a_free_wheel_its_jitter_check_flags_reading_less``.)"""
    log, _ = _a_sensor_miscounts(fault, axle=axle)
    ref = _reference_of(log)
    assert ref.extra.get("faulty", []) == []
    if fault == "drops":
        counts = log["counts"]["a0"]
        assert counts[-1] - counts[0] < 0.97 * (log["counts"]["a1"][-1] - log["counts"]["a1"][0])


@pytest.mark.parametrize(("seconds", "faulty"), [(19.0, []), (20.0, [0])], ids=["19-s", "20-s"])
def test_the_rule_needs_twenty_moving_seconds(seconds, faulty):
    """Rule 0b needs at least 20 moving seconds: at a steady 10 m/s from the first sample
    (every whole block a moving second), with the spurious pulses on the free-rolling axle,
    a log of 19 s (N - 1 = 950 increments: 19 blocks of 50) finds nothing, one of 20 s (20
    blocks) the faulty axle."""
    log, _ = _a_sensor_miscounts("spurious", seconds=seconds)
    assert log["counts"]["a0"].size - 1 == round(seconds * 50)
    ref = _reference_of(log)
    assert ref.extra.get("faulty", []) == faulty


@pytest.mark.parametrize(
    ("patterns", "powered", "blocks", "extra", "warned", "left_out"),
    [
        ([[2, 3, 2, 3, 2], [2] * 5, [2] * 5], [False, True, True], 160, 1, [0], {0: 801}),
        ([[2, 3, 2, 3, 2], [2] * 5, [2] * 5], [False, True, True], 159, 1, [], {}),
        ([[2, 3, 2, 3, 2], [2] * 5, [2] * 5], [False, True, True], 160, 0, [0], {}),
        ([[2, 3, 2, 3, 2], [2] * 5, [2] * 5], [True, True, True], 160, 1, [0], {}),
        ([[2, 3, 2, 3, 2], [2, 2, 2, 3, 3]], [False, True], 160, 1, [0], {}),
        ([[2, 3, 2, 3, 2], [2, 3, 2, 3, 2]], [False, False], 160, 1, [], {}),
        ([[2, 3, 2, 3, 2], [2] * 5], [False, False], 160, 1, [0], {0: 801}),
        ([[2, 1, 2, 1, 2], [2] * 5, [2] * 5], [False, True, True], 160, 1, [0], {0: 801}),
        ([[2, 2, 1, 2, 2], [2] * 5, [2] * 5], [False, True, True], 160, 1, [0], {0: 801}),
        ([[20, 19, 20, 19, 21], [20] * 5, [20] * 5], [False, True, True], 160, 1, [0], {0: 801}),
        ([[20, 21, 20, 21, 19], [20] * 5, [20] * 5], [False, True, True], 160, 1, [0], {0: 801}),
        ([[40, 39, 40, 39, 41], [40] * 5, [40] * 5], [False, True, True], 160, 1, [0], {}),
        ([[2, 1, 2, 1, 2], [2] * 5, [2] * 5], [True, True, True], 160, 1, [0], {}),
    ],
    ids=[
        "third-judgement",
        "two-judgements",
        "at-the-last-row",
        "powered",
        "no-over-read",
        "two-alike",
        "the-other-stays",
        "jitters-and-reads-less",
        "one-spike-short-a-second",
        "one-percent-less",
        "one-percent-over",
        "half-a-percent-less",
        "powered-and-reads-less",
    ],
)
def test_the_streaming_jitter_checks_judgements_by_hand(
    patterns, powered, blocks, extra, warned, left_out
):
    """Reference reading 50's judgements on the by-hand blocks of
    ``test_the_spurious_pulse_statistic_by_hand`` (5 Hz, ``m = 5``, every block a moving
    second): judged at the 120th, 140th and 160th second, so ``2 3 2 3 2`` beside sound
    axles is warned of at the third (row 800) and left out from row 801 when the log has
    one (``extra`` increments after the last whole block); 159 seconds are two judgements
    only; a powered axle, or one that jitters against a stepping sound one (jitter 0.1,
    ratio 4) but reads as much (over-read 0), is warned of and stays; two axles that
    jitter alike are not flagged (ratio 1); of two unpowered axles the one flagged is left out, the
    other stays in the fusion (``2 2 2 ...`` is never flagged).

    Reading 54 (docs/fusion.md 2a7242d: ``|over-read| >= 0.01``, either way): an unpowered
    axle that jitters and reads less is left out as one that over-reads is: ``2 1 2 1 2``
    (the mirror of ``2 3 2 3 2``: jitter 0.4, 8 / 10 - 1 = 20 % less) and ``2 2 1 2 2``
    (0.267 pulse^2, 10 % less); at the threshold ``20 19 20 19 21`` beside axles counting
    20 pulses a sample (jitter 2.4 / 3 = 0.8, 99 / 100 - 1 = -0.010000000000000009: at
    least 0.01 less) is left out, as ``20 21 20 21 19`` 1 % over is, while ``40 39 40 39
    41`` beside 40 a sample (199 / 200: 0.5 % less) is warned of and stays; a powered axle
    that reads less stays. The "no-over-read" case above (over-read exactly 0) stays.
    Under the old reading (``Params.streaming_under_read`` False, reading 50) only the
    axles warned of with an over-read of at least +0.01 are left out; the warnings are the
    same either way."""
    counts = [
        np.concatenate([_blocks(pattern, blocks), _blocks(pattern, blocks)[-1] + [2] * extra])
        for pattern in patterns
    ]
    warnings, out = streaming_jitter(counts, [0.05] * len(counts), powered, 0.2, Params())
    assert [axle for axle, _, _ in warnings] == warned
    assert all(r == 800 for _, r, _ in warnings)
    assert out == left_out
    _, none = streaming_jitter(
        counts, [0.05] * len(counts), powered, 0.2, Params(streaming_faulty=False)
    )
    assert none == {}
    old_warnings, old = streaming_jitter(
        counts, [0.05] * len(counts), powered, 0.2, Params(streaming_under_read=False)
    )
    assert old_warnings == warnings
    over = {axle for axle, _, over_read in warnings if over_read > 0}
    assert old == {axle: row for axle, row in left_out.items() if axle in over}


def _causal_reference_of(log: Log, params: Params = Params()) -> Output:  # noqa: B008
    """The causal filter alone (``fuse(smooth=False)``'s reference) on ``log``'s axles,
    from the log's own numbers (Part 1: no engine)."""
    return _reference_of(log, params=params, smooth=False)


def _put_back_from(ref: Output, off: Output, log: Log, r: int, state: int) -> None:
    """Streaming rule 0b's put-back of a0 (readings 50 and 54): nothing changes up to row
    ``r`` against the run without the rule (``off``); from row ``r + 1`` on a0 is in
    ``state``, unused, no candidate, left out, scale 1, its compensated distance moving
    with the train's, its raw distance its own count, and the driven axles carry the
    train."""
    fields = ("distance", "speed", "accel", "lo", "hi", "state", "used", "axle_distance")
    for field_ in fields:
        np.testing.assert_array_equal(
            getattr(ref, field_)[..., : r + 1], getattr(off, field_)[..., : r + 1], field_
        )
    after = slice(r + 1, ref.distance.size)
    assert np.all(ref.state[0, after] == state) and not ref.used[0, after].any()
    assert not ref.candidate[0, after].any() and ref.left_out[0, after].all()
    assert ref.used[1:, after].any(axis=0).all()
    assert ref.scales[0] == 1.0
    np.testing.assert_allclose(
        np.diff(ref.axle_distance[0, r:]), np.diff(ref.distance[r:]), rtol=0, atol=1e-9
    )
    c, ppr, *_ = log["axles"]["a0"]
    counts = log["counts"]["a0"]
    own = c / ppr * (counts - counts[0]).astype(np.float64)
    np.testing.assert_allclose(ref.axle_distance_raw[0], own, rtol=0, atol=1e-9)


def test_the_causal_filter_leaves_out_a_free_wheel_its_jitter_check_flags():
    """docs/fusion.md, Streaming rule 0b (f9cd80e, reference reading 50): 200 s at a
    steady 10 m/s, 20 Hz (seconds of ``m = 20`` increments, every one a moving second),
    the only free-rolling axle a0 counting Poisson 20 spurious pulses a second (9.7 %
    over). The causal filter's jitter check judges at the 120th moving second and every
    20th after it; a0 is flagged at each, so the third judgement (160 s, row 3200) warns
    of it, and with its 9.7 % over-read it is left out from row 3201 on: slipping,
    unused, no candidate, scale 1, its compensated distance moving with the train's and
    its raw distance its own count; reported faulty. Nothing changes before row 3201
    (the run with ``Params.streaming_faulty`` False is the same there, bit for bit). The
    lower bound widens once, at row 3201, by what the fused distance had over the median
    of the others' counts (nothing here; a0 itself had counted about 155 m over them),
    and since 2a7242d (reading 54) the upper one by what that median had over the fused
    distance (0.90 m). The causal filter had left a0 out nearly everywhere already,
    so the distance is nearly the one without the rule here (within 1.33 m of the truth
    all along, 0.89 m short at the end, 7 mm gained from row 3200 on); the next test's
    log is one where the rule mends."""
    log, true = _a_sensor_miscounts("spurious", rate=20.0, seconds=200.0)
    ref = _causal_reference_of(log)
    off = _causal_reference_of(log, Params(streaming_faulty=False))
    off_7 = _causal_reference_of(log, Params(streaming_reference=False))
    [(axle, r, over_read)] = ref.extra["jitter_warnings"]
    assert (axle, r) == (0, 3200) and 0.09 < over_read < 0.11
    assert ref.extra["faulty_from"] == {0: r + 1} and ref.extra["faulty"] == [0]
    # the same judgements without the rule: a warning only
    assert off.extra["jitter_warnings"] == ref.extra["jitter_warnings"]
    assert off.extra["faulty_from"] == {} and "faulty" not in off.extra
    # a0 from row r + 1 on: put back as rule 0b puts it back
    _put_back_from(ref, off, log, r, SLIP)
    # C_lo widened once by D(r) less the median (of two: the mean) of the others' counts
    # (none here: Step 2 had left a0 out nearly everywhere, so D is not above them)
    raw = ref.axle_distance_raw
    widening = max(0.0, ref.distance[r] - (raw[1, r] + raw[2, r]) / 2)
    assert raw[0, r] - ref.distance[r] > 150.0  # (what a0 had counted over the train)
    # (streaming rule 7, reading 52, had widened the lower bound by w |D| from the first
    # kilometre on, a0 reading 10 % over the driven axles; with a0 out only driven axles
    # are left and w = 0 for good from row r + 1: that rule's own part taken out here)
    w = ref.extra["shares"]
    assert w[r] > 0.08 and np.all(w[r + 1 :] == 0.0)
    np.testing.assert_array_equal(ref.lo, off_7.lo - np.where(w > 0, w, 0.0) * np.abs(ref.distance))
    below = ref.distance - off_7.lo
    # and by the base, whose tolerance is driven_circumference_tolerance (0.01) from row
    # r + 1 on, circumference_tolerance (0.003) before (a0 was the only free-rolling axle:
    # reading 53), and the creep allowance now that only driven axles are left
    # (creep_ratio 0.01) times dD
    dD = ref.distance[r + 1] - ref.distance[r]
    base_step = 0.01 * ref.distance[r + 1] - 0.003 * ref.distance[r]
    assert below[r + 1] - below[r] == pytest.approx(widening + base_step + 0.01 * dD, abs=1e-9)
    # (reading 54, docs/fusion.md 2a7242d) the upper bound widens once too, by what the
    # others' median count had over the fused distance, max(0, M - D(r)) (0.90 m here),
    # beside the base and the creep allowance back on rows with A < -1e-9 (driven axles
    # only in U)
    hi_widening = max(0.0, (raw[1, r] + raw[2, r]) / 2 - ref.distance[r])
    assert 0.5 < hi_widening < 1.5
    creep_hi = 0.01 * abs(dD) if ref.accel[r + 1] < -1e-9 else 0.0
    above = ref.hi - ref.distance
    assert above[r + 1] - above[r] == pytest.approx(hi_widening + base_step + creep_hi, abs=1e-9)
    # the distance: within 1.5 m of the truth, the truth inside the bounds from row r on
    error = ref.distance - true
    assert np.max(np.abs(error)) < 1.5, np.max(np.abs(error))
    assert np.all(ref.lo[r:] <= true[r:]) and np.all(true[r:] <= ref.hi[r:])
    assert abs(error[-1] - error[r]) < 0.1


def test_without_streaming_rule_0b_the_faulty_free_wheel_stays_in_the_causal_filter():
    """Streaming rule 0b mends (reference reading 50): the log of the test above at 10 Hz
    (``m = 10``), where the causal filter keeps drawing on a0. The third judgement (160 s,
    row 1600) leaves it out from row 1601 on; the 40 s after lose 0.04 m. Without the rule
    (``Params.streaming_faulty`` False) a0 stays in the fusion, a free-rolling axle the
    driven stand-ins are weighed against, and its spurious pulses keep the filter coasting
    (13 % of those rows): the distance loses 2.9 m over the same 40 s."""
    log, true = _a_sensor_miscounts("spurious", rate=10.0, seconds=200.0)
    ref = _causal_reference_of(log)
    off = _causal_reference_of(log, Params(streaming_faulty=False))
    assert ref.extra["faulty_from"] == {0: 1601}
    r = 1600
    assert off.extra["faulty_from"] == {} and [w[:2] for w in off.extra["jitter_warnings"]] == [
        (0, r)
    ]
    coasting = ~off.used[:, r + 1 :].any(axis=0)
    assert coasting.mean() > 0.1, coasting.mean()
    error_on, error_off = ref.distance - true, off.distance - true
    lost_on, lost_off = error_on[-1] - error_on[r], error_off[-1] - error_off[r]
    assert abs(lost_on) < 0.1 and lost_off < -2.0, (lost_on, lost_off)


def test_the_causal_filter_leaves_out_a_free_wheel_its_jitter_check_flags_reading_less():
    """docs/fusion.md, Streaming rule 0b (2a7242d, reference reading 54): the log of
    ``test_the_causal_filter_leaves_out_a_free_wheel_its_jitter_check_flags`` (200 s at a
    steady 10 m/s, 20 Hz) with the only free-rolling axle a0's sensor losing each pulse
    with probability 0.1 instead (``_a_sensor_miscounts("drops")``: it jitters and reads
    9.7 % less). The jitter check flags it at each judgement, so the third (160 s, row
    3200) warns of it with an over-read of -9.7 %; at least 0.01 either way, it is left
    out from row 3201 on (under reading 50 it stayed: an over-read of at least +0.01 was
    needed), in state 2 (it read less: a slide), unused, no candidate, scale 1, its
    compensated distance moving with the train's and its raw distance its own count;
    reported faulty. Nothing changes up to row 3200 (``Params.streaming_faulty`` False
    is the same there, bit for bit, and ``Params.streaming_under_read`` False, the old
    reading, everywhere). The upper bound widens once, at row 3201, by what the others'
    median count had over the fused distance, ``max(0, M - D(r))`` (0.94 m: Step 2 had
    drawn a little on a0, 0.7 % of the rows), the lower one by ``max(0, D(r) - M)`` = 0.
    The distance is within 1 m of the truth, the truth inside the bounds from row 3201 on
    (the upper bound missed it on 5 % of the rows before)."""
    log, true = _a_sensor_miscounts("drops", rate=20.0, seconds=200.0)
    ref = _causal_reference_of(log)
    off = _causal_reference_of(log, Params(streaming_faulty=False))
    old = _causal_reference_of(log, Params(streaming_under_read=False))
    [(axle, r, over_read)] = ref.extra["jitter_warnings"]
    assert (axle, r) == (0, 3200) and -0.11 < over_read < -0.09
    assert ref.extra["faulty_from"] == {0: r + 1} and ref.extra["faulty"] == [0]
    # the same judgements without the rule, or under reading 50: a warning only
    for other in (off, old):
        assert other.extra["jitter_warnings"] == ref.extra["jitter_warnings"]
        assert other.extra["faulty_from"] == {} and "faulty" not in other.extra
    fields = ("distance", "speed", "accel", "lo", "hi", "state", "used", "axle_distance")
    for field_ in fields:
        np.testing.assert_array_equal(getattr(old, field_), getattr(off, field_), field_)
    # a0 from row r + 1 on: put back sliding (it read less), unused, no candidate
    _put_back_from(ref, off, log, r, SLIDE)
    # M: the median (of two: the mean) of the others' counts at row r; the fused distance
    # had drawn on a0 and lay below it, a0 far below both
    raw = ref.axle_distance_raw
    M = (raw[1, r] + raw[2, r]) / 2
    hi_widening = max(0.0, M - ref.distance[r])
    lo_widening = max(0.0, ref.distance[r] - M)
    assert 0.5 < hi_widening < 1.5 and lo_widening == 0.0
    assert ref.distance[r] - raw[0, r] > 150.0  # (what a0 had counted under the train)
    # C_hi widened once at row r + 1 by max(0, M - D(r)), beside the base, whose tolerance
    # is driven_circumference_tolerance (0.01) from row r + 1 on, circumference_tolerance
    # (0.003) before (a0 was the only free-rolling axle: reading 53), and the creep
    # allowance back (creep_ratio 0.01 times dD on the rows with A < -1e-9: driven axles
    # only in U); the rows either side grow by the base and the creep alone
    above = ref.hi - ref.distance
    D, A = ref.distance, ref.accel
    assert not ref.used[0, r - 1 : r + 3].any()

    def creep_hi(k: int) -> float:
        return 0.01 * abs(D[k] - D[k - 1]) if A[k] < -1e-9 else 0.0

    base_step = 0.01 * D[r + 1] - 0.003 * D[r]
    assert above[r + 1] - above[r] == pytest.approx(
        hi_widening + base_step + creep_hi(r + 1), abs=1e-9
    )
    assert above[r] - above[r - 1] == pytest.approx(
        0.003 * (D[r] - D[r - 1]) + creep_hi(r), abs=1e-9
    )
    assert above[r + 2] - above[r + 1] == pytest.approx(
        0.01 * (D[r + 2] - D[r + 1]) + creep_hi(r + 2), abs=1e-9
    )
    # C_lo by max(0, D(r) - M) = 0: the lower side grows by the base and the creep
    # allowance (creep_ratio 0.01 times dD, only driven axles left) alone; streaming rule
    # 7 never widens here (a0 reads less than the driven axles)
    assert np.all(ref.extra["shares"] == 0.0)
    below = ref.distance - ref.lo
    dD = D[r + 1] - D[r]
    assert below[r + 1] - below[r] == pytest.approx(lo_widening + base_step + 0.01 * dD, abs=1e-9)
    # the distance: within 1 m of the truth, the truth inside the bounds from row r + 1 on
    error = ref.distance - true
    assert np.max(np.abs(error)) < 1.0, np.max(np.abs(error))
    after = slice(r + 1, true.size)
    assert np.all(ref.lo[after] <= true[after]) and np.all(true[after] <= ref.hi[after])
    assert not np.all(true[: r + 1] <= ref.hi[: r + 1])  # (a0 had pulled D below before)
    assert abs(error[-1] - error[r]) < 0.01


def test_streaming_rule_0b_mends_a_free_wheel_reading_less_at_10_hz():
    """Reference reading 54 mends: the log of the test above at 10 Hz (``m = 10``), where
    the causal filter draws more on the dropping a0 (2.5 % of the rows before the
    warning). The third judgement (160 s, row 1600, -9.8 %) leaves it out from row 1601
    on, in state 2; the 40 s after lose under 1 mm. Under reading 50
    (``Params.streaming_under_read`` False: an over-read of +0.01 needed) it stays in the
    fusion, the result that of ``Params.streaming_faulty`` False, and the distance loses
    0.53 m over the same 40 s."""
    log, true = _a_sensor_miscounts("drops", rate=10.0, seconds=200.0)
    ref = _causal_reference_of(log)
    old = _causal_reference_of(log, Params(streaming_under_read=False))
    off = _causal_reference_of(log, Params(streaming_faulty=False))
    r = 1600
    assert ref.extra["faulty_from"] == {0: r + 1}
    assert np.all(ref.state[0, r + 1 :] == SLIDE)
    assert old.extra["faulty_from"] == {} and [w[:2] for w in old.extra["jitter_warnings"]] == [
        (0, r)
    ]
    np.testing.assert_array_equal(old.distance, off.distance)
    error_on, error_old = ref.distance - true, old.distance - true
    lost_on, lost_old = error_on[-1] - error_on[r], error_old[-1] - error_old[r]
    assert abs(lost_on) < 0.01 and lost_old < -0.4, (lost_on, lost_old)


def test_streaming_rule_0b_changes_nothing_on_a_sound_log():
    """Reference reading 50's control: the log of the tests above with every sensor
    counting right: the jitter check warns of nothing, nothing is left out, and the
    causal filter's result is the one without the rule in every output, bit for bit."""
    log, true = _a_sensor_miscounts("none", rate=20.0, seconds=200.0)
    ref = _causal_reference_of(log)
    off = _causal_reference_of(log, Params(streaming_faulty=False))
    assert ref.extra["jitter_warnings"] == [] and ref.extra["faulty_from"] == {}
    assert "faulty" not in ref.extra
    for field_ in ("distance", "speed", "accel", "lo", "hi", "state", "used", "axle_distance"):
        np.testing.assert_array_equal(getattr(ref, field_), getattr(off, field_), field_)
    np.testing.assert_array_equal(ref.scales, off.scales)
    assert abs(ref.distance[-1] - true[-1]) < 0.1


def _a_free_wheel_reads_slow_for_good(seed: int = 3) -> tuple[Log, np.ndarray, np.ndarray, float]:
    """20 Hz, 217 s: from rest, 1 m/s^2 from 2 s to 15 m/s, a cruise of 180 s, braking at
    1 m/s^2 from 197 s to rest (every step eased over 2 s), 5 s at rest. Two braked
    free-rolling axles and two driven ones (16-bit counters): a0's sensor drops each pulse
    with probability 0.05 wherever the train moves above 1 m/s (a seeded rng: it reads 4 %
    slow for good); a1 is sound, its wheel's reading wobbling about the train's speed by
    0.05 m/s (a smoothed white noise, 1 s moving mean), so its observer's acceleration
    crosses 0.1 m/s^2 either way at the steady speed; the driven a2 slides 0.8 m/s below
    the train from 3 s to 10 s into the braking (0.5 s onset, 1 s recovery), a3 rolls with
    the train. An accelerometer with a 0.03 m/s^2 bias, 0.02 m/s^2 noise and an undulating
    grade, ``g sin(grade)`` = 0.05 sin(2 pi t / 60 s) m/s^2. Returns the log, the true
    distance, the times and the time the braking starts."""
    rate, v, cruise = 20.0, 15.0, 180.0
    speed = speed_profile([(2.0, 0.0), (v, 1.0), (cruise, 0.0), (v, -1.0), (5.0, 0.0)], rate=rate)
    n = speed.size
    t = np.arange(n) / rate
    rng = np.random.default_rng(seed)
    width = round(1.0 * rate)
    wobble = np.convolve(rng.standard_normal(n), np.ones(width) / width, mode="same")
    wobble = 0.05 * wobble / np.std(wobble)
    moving = speed > 1.0
    t_brake = 2.0 + v + cruise
    patch = _smooth_window(t, t_brake + 3.0, t_brake + 10.0, 0.5, 1.0)
    wheels = [
        speed,
        np.maximum(speed + wobble * moving, 0.0),
        np.maximum(speed - 0.8 * patch, 0.0),
        speed,
    ]
    accel = (
        np.gradient(speed, 1 / rate)
        + 0.03
        + 0.02 * rng.standard_normal(n)
        + 0.05 * np.sin(2 * np.pi * t / 60.0)
    )
    log = _wheels_log(wheels, [UNPOWERED, UNPOWERED, POWERED_1, POWERED_2], rate, accel)
    counts = log["counts"]["a0"]
    steps = np.diff(counts, prepend=counts[0])
    steps = np.where(moving, rng.binomial(steps, 0.95), steps)
    log["counts"]["a0"] = counts[0] + np.cumsum(steps)
    return log, distance(speed, rate), t, t_brake


def test_a_free_wheel_reading_slow_for_good_is_no_sliding_rail_at_a_steady_speed():
    """docs/fusion.md Step 3 rule 5a, the accelerometer's test (5814947, reference reading
    48): a braked free-rolling sensor that drops 5 % of its pulses (a0) reads slow for good
    and is in state 2 at every sample of the cruise; the sound free-rolling a1, alone in
    the used set, wobbles about the train's speed, and its acceleration dips below
    ``-braking_accel`` again and again at the steady 15 m/s. Read as before 5814947 (the
    reference's ``braking_by_accel = False``) each such dip was a sliding rail: rule 5a
    took a1 out on 926 cruising samples, rule 5b joined the trusted runs between them to
    the gaps, and one gap of 193 s from the cruise into the braking was the
    accelerometer's, whose grade the bridge's one bias does not follow. With the
    accelerometer's mean over the last ``readmit_s`` the rule never fires while the train
    cruises (that mean stays within 0.06 m/s^2 of 0 there), a1 is used, and it still fires
    through the real braking, where a2 slides. Measured max |D - true| over 2925 m: 1.24
    m with the test (0.14 m at the end), 40.4 m without it (40.2 m short at the end)."""
    log, true, t, t_brake = _a_free_wheel_reads_slow_for_good()
    ref = _reference_of(log)
    before = _reference_of(log, params=Params(braking_by_accel=False))
    cruise = (t > 22.0) & (t < t_brake - 1.0)  # the steady speed (the braking eases in 1 s early)
    assert (ref.state[0][cruise] == SLIDE).all()  # a0 reads slow for good
    assert not ref.used[0][cruise].any()
    fired, fired_before = ref.extra["sliding_rail"], before.extra["sliding_rail"]
    # (a) read as before the rule fired at the steady speed; with the test, never there
    assert fired_before[cruise].sum() > 500, fired_before[cruise].sum()
    assert not fired[cruise].any()
    assert not fired[t < t_brake - 1.0].any()
    accel_mean = ref.extra["rail_accel"]
    assert np.all(np.abs(accel_mean[cruise]) < 0.1)
    assert ref.used[1][cruise].mean() > 0.95 and before.used[1][cruise].mean() < 0.05
    # (b) a real braking, a2 sliding (state 2): the rule still fires, a1 leaves U
    patch = (t > t_brake + 3.5) & (t < t_brake + 9.0)
    assert (ref.state[2][patch] == SLIDE).all()
    assert fired[patch].all() and np.all(accel_mean[patch] < -0.9)
    assert not ref.used[:, patch].any()  # every axle is braked: a gap
    np.testing.assert_array_equal(fired[t > t_brake], fired_before[t > t_brake])
    # (c) the distance stays near the truth; read as before it drifts by tens of metres
    error = np.max(np.abs(ref.distance - true))
    error_before = np.max(np.abs(before.distance - true))
    # (reading 57: 2.32 m, 1.21 m before Step 2 rule 2's at-rest rule; not traced, see
    # test_the_engine_agrees_on_a_free_wheel_reading_slow_for_good)
    assert error < 2.5, error
    assert error_before > 10 * error, (error, error_before)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)


def _driven_wheels_spin_down_apart() -> tuple[Log, np.ndarray, np.ndarray]:
    """50 Hz, 50 s, two braked driven axles (a0, a1), no free-rolling axle, and an
    accelerometer: from rest, 0.5 m/s^2 from 2 s to 4 m/s, then 0.1 m/s^2 of traction to
    the end (2 s eased steps). From 20 s both wheels slip together, 0.6 m/s above the
    train over a 10 s smoothstep (slowly enough for the tracker to follow them), hold it
    3 s and spin back down: a0 over 1 s (to the train at 34 s), a1 over 4 s (at 37 s). The
    accelerometer reads the train's acceleration, 0.03 m/s^2 of bias and 0.02 m/s^2 of
    noise: it never says the train brakes. Returns the log (16-bit counters), the true
    distance and the times."""
    rate = 50.0
    speed = speed_profile([(2.0, 0.0), (8.0, 0.5), (40.0, 0.1)], rate=rate)
    n = speed.size
    t = np.arange(n) / rate
    rng = np.random.default_rng(7)
    f = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n)
    wheels = [
        speed + 0.6 * _smooth_window(t, 20.0, 34.0, 10.0, 1.0),
        speed + 0.6 * _smooth_window(t, 20.0, 37.0, 10.0, 4.0),
    ]
    return _wheels_log(wheels, [POWERED_1, POWERED_2], rate, f), distance(speed, rate), t


def test_driven_wheels_spinning_down_beside_a_sliding_one_leave_the_used_set():
    """docs/fusion.md Step 3 rule 5a, the accelerometer asked only where ``U(k)`` holds an
    unpowered axle (e368db6, reference reading 49): two driven wheels slip together under
    traction and spin back down, a0 faster, so that against a1 it reads sliding (state 2)
    while a1, alone in the used set, still decelerates: its observer's acceleration is
    below ``-braking_accel`` though the train accelerates at 0.1 m/s^2 and the
    accelerometer's mean over the last ``readmit_s`` (``extra["rail_accel"]``) stays above
    0.05 m/s^2. With the used axles all driven the rule fires on its other conditions
    alone, as before 5814947 (the reference's ``braking_by_accel = False``, sample for
    sample); read as from 5814947 to e368db6 (``braking_accel_free_only = False``) the
    accelerometer's test kept a1 in ``U`` and the rule never fired. Where ``U`` holds an
    unpowered axle the accelerometer is still asked (the predicate by hand below; on a log,
    ``test_a_free_wheel_reading_slow_for_good_is_no_sliding_rail_at_a_steady_speed``)."""
    log, true, t = _driven_wheels_spin_down_apart()
    ref = _reference_of(log)
    before = _reference_of(log, params=Params(braking_accel_free_only=False))
    pre48 = _reference_of(log, params=Params(braking_by_accel=False))
    fired = ref.extra["sliding_rail"]
    # (a) it fires in the spin-down only, a0 sliding there, the accelerometer not braking
    assert fired.sum() > 30, fired.sum()
    assert not fired[(t < 33.5) | (t > 36.0)].any()
    assert (ref.state[0][fired] == SLIDE).all()
    assert np.all(ref.extra["rail_accel"][fired] > 0.05)
    assert np.all(ref.extra["rail_accel"] > -Params().braking_accel)  # never says it brakes
    # a1 (braked) left U there; both driven wheels out: those samples are a gap's
    assert not ref.used[:, fired].any()
    # (b) driven axles only: as before 5814947, sample for sample
    np.testing.assert_array_equal(fired, pre48.extra["sliding_rail"])
    # (c) read as from 5814947 to e368db6 the accelerometer kept a1 in U
    assert not before.extra["sliding_rail"].any()
    assert before.used[1][fired].all()
    assert np.all(np.isfinite(ref.distance)) and np.max(np.abs(ref.distance - true)) < 10.0


@pytest.mark.parametrize(
    ("U", "accel_mean", "brakes"),
    [
        ([0, 1], 0.1, True),
        ([0, 1], -0.2, True),
        ([2], 0.1, False),
        ([2], -0.1, False),
        ([2], -0.2, True),
        ([2, 3], 0.1, False),
        ([2, 3], -0.2, True),
    ],
    ids=[
        "driven-accel-not-braking",
        "driven-accel-braking",
        "free-accel-not-braking",
        "free-accel-at-braking_accel",
        "free-accel-braking",
        "two-free-accel-not-braking",
        "two-free-accel-braking",
    ],
)
def test_rule_5a_asks_the_accelerometer_only_of_a_used_set_with_an_unpowered_axle(
    U, accel_mean, brakes
):
    """Step 3 rule 5a's braking test (reference readings 48, 49), the reference's predicate
    by hand, axles 0 and 1 driven, 2 and 3 free-rolling, the used wheels' mean ``g`` -0.3
    m/s^2 (below ``-braking_accel`` = -0.1): a used set of driven axles only brakes
    whatever the accelerometer says; one holding an unpowered axle brakes only where the
    accelerometer's mean is below -0.1 too (strict). With the used wheels' mean at -0.05
    nothing brakes; read as from 5814947 (``braking_accel_free_only = False``) the driven
    used set asks the accelerometer too, and without reading 48 (``braking_by_accel =
    False``) nothing does."""
    powered = [True, True, False, False]
    p = Params()
    assert sliding_rail_brakes(U, powered, -0.3, accel_mean, p) is brakes
    assert sliding_rail_brakes(U, powered, -0.05, accel_mean, p) is False
    assert sliding_rail_brakes(U, powered, -0.1, -1.0, p) is False
    old = Params(braking_accel_free_only=False)
    assert sliding_rail_brakes(U, powered, -0.3, accel_mean, old) is (accel_mean < -0.1)
    assert sliding_rail_brakes(U, powered, -0.3, accel_mean, Params(braking_by_accel=False))


# ---------------------------------------------------------------------------------------
# Part 2: the compiled engine agrees with the reference (batch smoother and causal filter)
# ---------------------------------------------------------------------------------------

from hypothesis import HealthCheck, Phase, given  # noqa: E402
from hypothesis import settings as hyp_settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@pytest.fixture(scope="module")
def engine():
    """``slipslide.fusion``; the comparisons skip while it does not exist yet."""
    return pytest.importorskip("slipslide.fusion")


def reference_inputs(counts, axles, sample_rate_hz, accel, vehicle, settings) -> dict:
    """The one place that maps the library's objects onto the reference's plain numbers.

    ``counts``/``axles`` are the engine's dicts (name -> array / ``slipslide.Axle``);
    ``settings`` a ``FusionSettings``, ``vehicle`` a ``Vehicle``.
    """
    names = list(axles)
    params = Params(
        jerk_rate_std=settings.jerk_rate_std_mps4,
        speed_gate=settings.speed_gate_mps,
        speed_gate_ratio=settings.speed_gate_ratio,
        speed_gate_pulse_s=settings.speed_gate_pulse_s,
        drift_time_s=settings.drift_time_s,
        drift_gate=settings.drift_gate_mps,
        drift_gate_ratio=settings.drift_gate_ratio,
        readmit_s=settings.readmit_s,
        bias_time_s=settings.bias_time_s,
        scale_prior_m=settings.scale_prior_m,
        max_scale_deviation=settings.max_scale_deviation,
        bound_pulses=settings.bound_pulses,
        circumference_tolerance=settings.circumference_tolerance,
        driven_circumference_tolerance=settings.driven_circumference_tolerance,
        speed_uncertainty=settings.speed_uncertainty_mps,
        accel_uncertainty=settings.accel_uncertainty_mps2,
        coast_accel_ratio=settings.coast_accel_ratio,
        leak_s=settings.leak_s,
        creep_ratio=settings.creep_ratio,
        brake_creep_ratio=settings.brake_creep_ratio,
        track_time_s=settings.track_time_s,
        accel_margin=settings.accel_margin_mps2,
        grade_accel=settings.grade_accel_mps2,
        braking_accel=settings.braking_accel_mps2,
        standin_ratio=settings.standin_ratio,
        island_s=settings.island_s,
        anchor_s=settings.anchor_s,
        jerk_limit=settings.jerk_limit_mps3,
        low_speed=settings.low_speed_mps,
        low_speed_gate=settings.low_speed_gate_mps,
        relock_s=settings.relock_s,
        standing_speed=settings.standing_speed_mps,
        rolling_speed=settings.rolling_speed_mps,
        # docs/fusion.md a1df02e (reading 56): the setting lands in FusionSettings with the
        # engine's rule; until then the spec's default
        standstill_turn_m=getattr(settings, "standstill_turn_m", 0.3),
        accel_track_ratio=settings.accel_track_ratio,
        smoother_accel_track_ratio=settings.smoother_accel_track_ratio,
        max_coast_s=settings.max_coast_s,
        smoother_max_coast_s=settings.smoother_max_coast_s,
        runaway_coast_s=settings.runaway_coast_s,
        bias_track_s=settings.bias_track_s,
        smoother_bias_track_s=settings.smoother_bias_track_s,
    )
    return {
        "counts": [np.asarray(counts[name]) for name in names],
        "q": [axles[name].circumference_m / axles[name].pulses_per_rev for name in names],
        "powered": [bool(axles[name].powered) for name in names],
        "braked": [bool(axles[name].braked) for name in names],
        "sample_rate_hz": sample_rate_hz,
        "accel": accel,
        "a_max": vehicle.max_accel_mps2,
        "d_max": vehicle.max_decel_mps2,
        "p": params,
    }


@st.composite
def random_logs(draw, max_samples: int = 3000):
    """A short random log: axles, unwrapped counts, accelerometer, rate, vehicle limits.

    The structure comes from hypothesis, the noise from a numpy Generator seeded by it.
    """
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(200, max_samples))
    rate = draw(
        st.one_of(
            st.sampled_from([10.0, 50.0, 100.0, 1000.0]),
            st.floats(10.0, 1000.0, allow_nan=False),
        )
    )
    n_axles = draw(st.integers(1, 5))
    powered = draw(st.lists(st.booleans(), min_size=n_axles, max_size=n_axles))
    # braked independently of powered: an unbraked free-rolling axle (docs/fusion.md
    # Step 2 rule 5's Wb / W) and, never read, an unbraked driven one
    braked = draw(st.lists(st.booleans(), min_size=n_axles, max_size=n_axles))
    has_accel = draw(st.booleans())
    a_max = draw(st.floats(0.3, 2.0))
    d_max = draw(st.floats(0.3, 3.0))
    n_slips = draw(st.integers(0, 3))
    n_slides = draw(st.integers(0, 3))
    n_frozen = draw(st.integers(0, 2))
    start_moving = draw(st.booleans())

    T = 1.0 / rate
    # a smooth train speed: piecewise constant acceleration within the limits, eased
    knots = np.sort(rng.integers(0, n, size=rng.integers(1, 6)))
    accel_true = np.zeros(n)
    for k in knots:
        accel_true[k:] = rng.uniform(-d_max, a_max)
    width = min(n, max(1, round(rng.uniform(0.2, 2.0) * rate)))
    accel_true = np.convolve(accel_true, np.ones(width) / width, mode="same")
    v0 = rng.uniform(0.0, 25.0) if start_moving else 0.0
    speed = np.clip(v0 + np.cumsum(accel_true) * T, 0.0, 30.0)

    axles, counts = {}, {}
    for i in range(n_axles):
        circumference = rng.uniform(2.5, 3.2)
        ppr = int(rng.integers(20, 121))
        creep = rng.uniform(-0.003, 0.003)
        wheel = speed * (1 + creep)
        events = [(+1, n_slips), (-1, n_slides), (0, n_frozen)]
        for sign, count in events:
            for _ in range(count if rng.random() < 0.6 else 0):
                k0 = int(rng.integers(0, n))
                span = int(rng.integers(2, max(3, n // 4)))
                if sign == 0:
                    wheel[k0 : k0 + span] = 0.0
                else:
                    shape = np.sin(np.linspace(0, np.pi, len(wheel[k0 : k0 + span]))) ** 2
                    wheel[k0 : k0 + span] += sign * rng.uniform(0.2, 3.0) * shape
        wheel = np.maximum(wheel, 0.0)
        rolled = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * T])
        q = circumference / ppr
        pulses = np.floor(rolled / q + rng.random()).astype(np.int64)
        # a counter wide enough that one sample's pulses stay below a quarter of it
        step = int(np.max(np.diff(pulses), initial=0))
        bits = int(rng.integers(max(8, (4 * step + 1).bit_length()), 17))
        start = int(rng.integers(0, 2**bits))
        counts[f"axle{i}"] = pulses - pulses[0] + start
        axles[f"axle{i}"] = (circumference, ppr, bits, powered[i], braked[i])

    accel = None
    if has_accel:
        t = np.arange(n) * T
        accel = (
            np.gradient(speed, T)
            + rng.uniform(-0.3, 0.3)  # bias, grade
            + rng.uniform(0, 0.1) * rng.standard_normal(n)  # noise
            + rng.uniform(0, 0.3) * np.sin(2 * np.pi * rng.uniform(1, 0.4 * rate) * t)
        )
    return Log(counts=counts, axles=axles, rate=rate, accel=accel, a_max=a_max, d_max=d_max)


class Log(dict):
    """A drawn log (a dict) whose repr is short enough to read in a failure report."""

    def __repr__(self) -> str:
        n = len(next(iter(self["counts"].values())))
        axles = [
            f"{name}(c={c:.4f}, P={ppr}, bits={bits}, powered={pw}, braked={br}, "
            f"n0={self['counts'][name][0]})"
            for name, (c, ppr, bits, pw, br) in self["axles"].items()
        ]
        return (
            f"Log(N={n}, rate={self['rate']!r}, a_max={self['a_max']!r}, "
            f"d_max={self['d_max']!r}, accel={self['accel'] is not None}, axles={axles})"
        )


def _switched(inputs: dict, **switches: bool) -> dict:
    """``reference_inputs``'s ``inputs`` with some of the reference's non-spec switches
    (``Params.braking_witness``, ``agreeing_wheels``, ``sliding_rail``) set, to show what a
    rule mends."""
    return {**inputs, "p": replace(inputs["p"], **switches)}


def engine_inputs(engine, log, settings=None):
    from slipslide import Axle

    axles = {
        name: Axle(
            circumference_m=c,
            pulses_per_rev=ppr,
            counter_bits=bits,
            powered=pw,
            braked=br,
            name=name,
        )
        for name, (c, ppr, bits, pw, br) in log["axles"].items()
    }
    vehicle = engine.Vehicle(max_accel_mps2=log["a_max"], max_decel_mps2=log["d_max"])
    if settings is None:  # a log's own settings (``_long_coast``), else the defaults
        settings = engine.FusionSettings(**log.get("settings", {}))
    return axles, vehicle, settings


def _long_coast(log: Log) -> Log:
    """``log`` with the causal filter's ``max_coast_s`` at Step 3's ``smoother_max_coast_s``
    (10 s): a test of a rule that acts inside a long causal coast, which the default relock
    (3 s) ends first."""
    return Log({**log, "settings": {"max_coast_s": 10.0}})


def _untracked(log: Log) -> Log:
    """``log`` with Step 2 rule 5's lag term off (``bias_track_s = 0``, as the spec read
    before 36647b0; reference reading 40): a test of a rule that mends a bias the running
    mean has not learnt, which the lag term, learning it faster, partly mends first."""
    return Log({**log, "settings": {**log.get("settings", {}), "bias_track_s": 0.0}})


# absolute tolerances: m and m/s to 1e-9 (the brief); m/s^2 the same
ATOL = 1e-9


def differences(res, ref: Output, names: list[str]) -> list[str]:
    """Every output of the engine against the reference's: one line per field that differs,
    naming its first differing sample (flags exactly, floats to ATOL, scales to 1e-12)."""
    out = []

    def check(label, got, want, atol):
        got, want = np.asarray(got), np.asarray(want)
        if got.shape != want.shape:
            out.append(f"{label}: shape {got.shape} != {want.shape}")
            return
        bad = got != want if atol is None else ~(np.abs(got - want) <= atol)
        if np.any(bad):
            k = int(np.argmax(bad))
            out.append(
                f"{label}: {int(bad.sum())} samples differ, first at k={k}: "
                f"engine {got.flat[k]!r}, reference {want.flat[k]!r}"
            )

    for i, name in enumerate(names):
        check(f"state[{name}]", res.state[name], ref.state[i], None)
        check(f"used[{name}]", res.used[name], ref.used[i], None)
    check("distance_m", res.distance_m, ref.distance, ATOL)
    check("speed_mps", res.speed_mps, ref.speed, ATOL)
    # Step 3 rule 6: in a gap A(k) = (V(k) - V(k-1)) / T, a finite difference of speeds that
    # agree to ATOL, so it agrees to 2 ATOL / T there (the speeds follow v_i / s_i under the
    # wheel clamp, and the scales agree to 1e-12 only: 1640 m/s^2 at 322 Hz differed by
    # 1.5e-9); that the engine's A is that difference of its own speeds is checked as well
    accel_atol = np.full(np.shape(ref.accel), ATOL)
    rate = float(res.sample_rate_hz)
    gap = np.zeros(np.shape(ref.accel), dtype=bool)
    for g0, g1 in ref.extra.get("gaps", []):
        gap[max(g0, 1) : g1 + 1] = True
    accel_atol[gap] = ATOL * (1 + 2 * rate)
    check("accel_mps2", res.accel_mps2, ref.accel, accel_atol)
    own = np.diff(np.asarray(res.speed_mps), prepend=0.0) * rate
    a = np.asarray(res.accel_mps2)
    check("accel_mps2 (gaps: dV/T)", a[gap], own[gap], ATOL * (1 + np.abs(a[gap])))
    check("distance_lo_m", res.distance_lo_m, ref.lo, ATOL)
    check("distance_hi_m", res.distance_hi_m, ref.hi, ATOL)
    for i, name in enumerate(names):
        check(f"axle_distance_m[{name}]", res.axle_distance_m[name], ref.axle_distance[i], ATOL)
        check(
            f"axle_distance_raw_m[{name}]",
            res.axle_distance_raw_m[name],
            ref.axle_distance_raw[i],
            ATOL,
        )
        scale = ref.scales[i]
        # 1e-12; 1e-9 when rule 5's "dD > 0" met a floating-point tie (reference_fusion)
        rtol = 1e-9 if ref.extra.get("scale_ties") else 1e-12
        check(f"scales[{name}]", res.scales[name], scale, rtol * abs(scale))
    # rule 9: the intervals, in axle order then time (from the output states: the
    # smoother's carry each interval's kind over it, so they give its runs again)
    assert ref.left_out is not None
    want = [
        (name, k0, k1, kind, correction)
        for i, name in enumerate(names)
        for k0, k1, kind, correction in intervals(
            ref.state[i], ref.left_out[i], ref.axle_distance[i], ref.axle_distance_raw[i]
        )
    ]
    got = sorted(
        ((iv.axle, iv.start, iv.end, iv.kind, iv.correction_m) for iv in res.intervals),
        key=lambda iv: (names.index(iv[0]), iv[1]),
    )
    if [g[:4] for g in got] != [w[:4] for w in want]:
        first = next(
            (j for j, (g, w) in enumerate(zip(got, want, strict=False)) if g[:4] != w[:4]),
            min(len(got), len(want)),
        )
        out.append(
            f"intervals: {len(got)} vs {len(want)}, first differing #{first}: "
            f"engine {got[first : first + 1]}, reference {want[first : first + 1]}"
        )
    else:
        for g, w in zip(got, want, strict=True):
            if not abs(g[4] - w[4]) <= ATOL:
                out.append(f"interval correction {g[:4]}: engine {g[4]!r}, reference {w[4]!r}")
                break
    # rules 0 and 10: dead axles (those rule 0 left out, and those rule 10 finds)
    found = set(dead_axles(ref_counts(ref), ref.distance)) | set(ref.extra.get("dead", []))
    dead = [names[i] for i in sorted(found)]
    if list(res.dead) != dead:
        out.append(f"dead: engine {list(res.dead)}, reference {dead}")
    # rules 0b and 10: the faulty sensors (an engine without the field names none)
    faulty = [names[i] for i in ref.extra.get("faulty", [])]
    if list(getattr(res, "faulty", [])) != faulty:
        out.append(f"faulty: engine {list(getattr(res, 'faulty', []))}, reference {faulty}")
    return out


def ref_counts(ref: Output) -> list[np.ndarray]:
    """Rule 10 only asks whether a count changed: the raw distance tells as well."""
    return list(ref.axle_distance_raw)


def assert_agrees(res, ref: Output, names: list[str]) -> None:
    problems = differences(res, ref, names)
    assert not problems, "engine != reference:\n" + "\n".join(problems)


def _compare(engine, log, smooth: bool, settings=None):
    axles, vehicle, fs = engine_inputs(engine, log, settings)
    res = engine.fuse(
        log["counts"],
        axles,
        log["rate"],
        accel=log["accel"],
        vehicle=vehicle,
        settings=fs,
        smooth=smooth,
    )
    ref = fuse_reference(
        **reference_inputs(log["counts"], axles, log["rate"], log["accel"], vehicle, fs),
        smooth=smooth,
    )
    assert_agrees(res, ref, list(axles))
    return res, ref


def _inputs_of(engine, log) -> dict:
    """The reference's inputs of ``log`` with its own settings (``reference_inputs``)."""
    axles, vehicle, fs = engine_inputs(engine, log)
    return reference_inputs(log["counts"], axles, log["rate"], log["accel"], vehicle, fs)


def _compare_without(engine, log, smooth: bool, **switches: bool):
    """:func:`_compare`, and the reference again with ``switches`` (rules turned off)."""
    res, ref = _compare(engine, log, smooth=smooth)
    inputs = _inputs_of(engine, log)
    return res, ref, reference_once(**_switched(inputs, **switches), smooth=smooth)


#: no shrinking: a failure names its log (Log's repr) and the first differing sample already,
#: and shrinking the slow reference's inputs costs minutes
NO_SHRINK = [Phase.explicit, Phase.reuse, Phase.generate]
COMPARE = hyp_settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    phases=NO_SHRINK,
)


#: Each engine-against-reference sweep runs twice: a quick one in the fast suite and a
#: wider one under the slow marker (``.ci/run`` runs both); the reference is plain Python,
#: about 60 us a sample and axle, so the examples are most of the suite's time.
SWEEPS = [pytest.param(1, id="quick"), pytest.param(4, id="wide", marks=pytest.mark.slow)]


@pytest.mark.parametrize("smooth", [True, False])
def test_a_steady_train_on_driven_axles_alone_agrees(engine, smooth):
    """Two driven axles at exactly 7 pulses a sample from the start: the observers settle
    on a constant speed, the train acceleration ``A`` is a rounding of 0 whose sign the
    engine and the reference may compute differently; the creep allowance's braking test
    (``A < -1e-9``) must not follow it (a stored hypothesis example, 17.7 Hz: the upper
    bounds parted by 3 mm a sample)."""
    n = 600
    log = {
        "counts": {"a": 7 * np.arange(n), "b": 7 * np.arange(n) + 3},
        "axles": {"a": (3.0, 100, 32, True, True), "b": (3.0, 100, 32, True, True)},
        "rate": 17.7,
        "accel": None,
        "a_max": 0.6,
        "d_max": 2.3,
    }
    res, _ = _compare(engine, log, smooth)
    # no braking anywhere: only the over-reading width grows by the creep allowance; driven
    # axles only, so the base's tolerance is driven_circumference_tolerance (reading 53)
    base = 2 * 0.03 + 0.01 * res.distance_m
    np.testing.assert_allclose(res.distance_hi_m - res.distance_m, base, atol=1e-9)
    assert res.distance_m[-1] - res.distance_lo_m[-1] > base[-1] + 0.009 * res.distance_m[-1]


@pytest.mark.parametrize("width", SWEEPS)
def test_the_engine_smoother_agrees_with_the_reference(engine, width):
    @hyp_settings(COMPARE, max_examples=5 * width)  # three passes per example
    @given(log=random_logs(max_samples=1500))
    def sweep(log):
        _compare(engine, log, smooth=True)

    sweep()


@pytest.mark.parametrize("width", SWEEPS)
def test_the_engine_causal_filter_agrees_with_the_reference(engine, width):
    @hyp_settings(COMPARE, max_examples=10 * width)
    @given(log=random_logs())
    def sweep(log):
        _compare(engine, log, smooth=False)

    sweep()


@st.composite
def random_settings(draw):
    """Keyword arguments for ``FusionSettings``: a few settings away from their defaults."""
    choices = {
        "jerk_rate_std_mps4": st.floats(0.3, 10.0),
        "speed_gate_mps": st.floats(0.05, 0.5),
        "speed_gate_ratio": st.floats(0.001, 0.05),
        "drift_time_s": st.floats(0.5, 20.0),
        "drift_gate_mps": st.floats(0.01, 0.2),
        "readmit_s": st.floats(0.05, 3.0),
        "bias_time_s": st.floats(1.0, 60.0),
        "scale_prior_m": st.floats(10.0, 1000.0),
        "max_scale_deviation": st.floats(0.001, 0.05),
        "bound_pulses": st.floats(0.0, 5.0),
        # Step 2 rule 7's tolerance on driven axles only (reading 53)
        "driven_circumference_tolerance": st.floats(0.0, 0.05),
        "leak_s": st.floats(0.0, 2.0),
        "creep_ratio": st.floats(0.0, 0.1),
        "brake_creep_ratio": st.floats(0.0, 0.1),
        "coast_accel_ratio": st.floats(0.01, 1.0),
        "track_time_s": st.floats(0.2, 10.0),
        "accel_margin_mps2": st.floats(0.0, 2.0),
        "grade_accel_mps2": st.floats(0.0, 2.0),
        "braking_accel_mps2": st.floats(0.0, 1.0),
        "standin_ratio": st.floats(0.0, 1.0),
        "island_s": st.floats(0.0, 30.0),
        "anchor_s": st.floats(0.0, 5.0),
        "jerk_limit_mps3": st.floats(0.2, 10.0),
        "low_speed_mps": st.floats(0.1, 3.0),
        "low_speed_gate_mps": st.floats(0.0, 0.5),
        # Step 2 rule 2b's relock bounds (reading 38)
        "max_coast_s": st.floats(0.5, 10.0),
        "smoother_max_coast_s": st.floats(0.5, 20.0),
        "runaway_coast_s": st.floats(0.5, 20.0),
        # Step 2 rule 5's lag term (reading 40): 0 turns it off
        "bias_track_s": st.one_of(st.just(0.0), st.floats(0.05, 10.0)),
        "smoother_bias_track_s": st.one_of(st.just(0.0), st.floats(0.05, 10.0)),
    }
    keys = draw(st.lists(st.sampled_from(sorted(choices)), max_size=6, unique=True))
    return {key: draw(choices[key]) for key in keys}


@pytest.mark.parametrize("width", SWEEPS)
def test_the_engine_agrees_with_other_settings(engine, width):
    @hyp_settings(COMPARE, max_examples=10 * width)
    @given(log=random_logs(max_samples=1500), kwargs=random_settings(), smooth=st.booleans())
    def sweep(log, kwargs, smooth):
        _compare(engine, log, smooth=smooth, settings=engine.FusionSettings(**kwargs))

    sweep()


# ---------------------------------------------------------------------------------------
# Part 3: streaming (TrainOdometer) equals the causal filter
# ---------------------------------------------------------------------------------------

RESULT_ARRAYS = ("distance_m", "speed_mps", "accel_mps2", "distance_lo_m", "distance_hi_m")
RESULT_DICTS = ("state", "used", "axle_distance_m", "axle_distance_raw_m")


def stream(engine, log):
    """Feed the log's raw (wrapped) counter values to a TrainOdometer, one row per sample."""
    return stream_with_warnings(engine, log)[0]


def stream_with_warnings(engine, log):
    """:func:`stream`, and the unit's warnings."""
    axles, vehicle, fs = engine_inputs(engine, log)
    has_accel = log["accel"] is not None
    odometer = engine.TrainOdometer(
        axles, log["rate"], vehicle=vehicle, settings=fs, accel=has_accel, record=True
    )
    raw = np.array([log["counts"][name] % (1 << axles[name].counter_bits) for name in axles])
    for k in range(raw.shape[1]):
        odometer.update(raw[:, k], accel=float(log["accel"][k]) if has_accel else None)
    return odometer.finish(), list(odometer.warnings)


def accelerometer_left_out_at(warnings: list[str]) -> int | None:
    """The sample (from 0) of the row at which a streaming unit's sign check left the
    accelerometer out (its warning names the row, from 1), or None."""
    for w in warnings:
        if "the accelerometer reads against the axles" in w:
            m = re.search(r"\(row (\d+)\)", w)
            assert m is not None, w
            return int(m.group(1)) - 1
    return None


def stream_differences(streamed, batch, names, atol, upto=None) -> list[str]:
    """Streaming against ``fuse(smooth=False)``: flags exactly, floats to ``atol``; with
    ``upto`` only the samples before it (the final scales not compared)."""
    out = []
    pairs = [(f, getattr(streamed, f), getattr(batch, f)) for f in RESULT_ARRAYS]
    for field_name in RESULT_DICTS:
        for name in names:
            got, want = getattr(streamed, field_name)[name], getattr(batch, field_name)[name]
            pairs.append((f"{field_name}[{name}]", got, want))
    if upto is None:
        pairs += [(f"scales[{n}]", streamed.scales[n], batch.scales[n]) for n in names]
    for label, got, want in pairs:
        got, want = np.asarray(got), np.asarray(want)
        if upto is not None and got.ndim == 1:
            got, want = got[:upto], want[:upto]
        exact = got.dtype.kind in "bi" or atol == 0
        bad = got != want if exact else ~(np.abs(got - want) <= atol)
        if np.any(bad):
            k = int(np.argmax(bad))
            out.append(
                f"{label}: first at k={k}: stream {got.flat[k]!r}, batch {want.flat[k]!r}, "
                f"max {np.max(np.abs(got.astype(float) - want.astype(float))):.3g}"
            )
    return out


@pytest.mark.parametrize("width", SWEEPS)
def test_streaming_agrees_with_the_causal_filter(engine, width):
    """TrainOdometer against fuse(smooth=False) to 1e-10 (flags exactly); the causal
    sweep above holds fuse(smooth=False) against the reference."""

    @hyp_settings(COMPARE, max_examples=8 * width)
    @given(log=random_logs(max_samples=1500))
    def sweep(log):
        _streaming_agrees(engine, log)

    sweep()


def _streaming_agrees(engine, log) -> None:
    streamed, warnings = stream_with_warnings(engine, log)
    axles, vehicle, fs = engine_inputs(engine, log)
    # the batch's sign check (over the whole log, from 10 s on) would leave a random
    # log's accelerometer out of all of it, which a causal unit cannot: not here
    batch = engine.fuse(
        log["counts"],
        axles,
        log["rate"],
        accel=log["accel"],
        vehicle=vehicle,
        settings=fs,
        smooth=False,
        check_accel=False,
    )
    names = list(log["axles"])
    assert list(streamed.state) == names
    # a random log's accelerometer may read against its axles over the streaming sign
    # check's first 30 s: the unit then leaves it out from that row on, which the batch
    # (checking the whole log) need not do; until that row the two are the same
    cut = accelerometer_left_out_at(warnings)
    if cut is not None:
        assert log["accel"] is not None and cut >= 30 * log["rate"] - 1, (cut, warnings)
    problems = stream_differences(streamed, batch, names, atol=1e-10, upto=cut)
    assert not problems, "stream != fuse(smooth=False):\n" + "\n".join(problems)


def _tiny_log(first_count: int) -> Log:
    """One free axle at 10 Hz, at rest for 1 s then 3 pulses a sample (2.5 m/s)."""
    counts = first_count + np.concatenate([np.zeros(10), np.cumsum(np.full(50, 3))])
    return Log(
        counts={"a": counts.astype(np.int64)},
        axles={"a": (3.0, 60, 15, False, True)},
        rate=10.0,
        accel=None,
        a_max=1.0,
        d_max=1.0,
    )


@pytest.mark.parametrize("first_count", [0, 2925])
def test_streaming_is_bit_identical_to_fuse(engine, first_count):
    log = _tiny_log(first_count)
    axles, vehicle, fs = engine_inputs(engine, log)
    batch = engine.fuse(log["counts"], axles, 10.0, vehicle=vehicle, settings=fs, smooth=False)
    problems = stream_differences(stream(engine, log), batch, ["a"], atol=0)
    assert not problems, "\n".join(problems)


# ---------------------------------------------------------------------------------------
# Deterministic comparisons: the synthetic scenarios of part 1, and the smallest case
# ---------------------------------------------------------------------------------------


def scenario_inputs(name: str):
    wheels, axle_specs, accel, _ = SCENARIOS[name]
    from slipslide import Axle

    counts, axles = {}, {}
    for i, (w, (c, ppr, pw)) in enumerate(zip(wheels, axle_specs, strict=True)):
        counts[f"a{i}"] = pulse_counts(
            distance(w), c, ppr, phase=0.37 * (i + 1) % 1, start=1000 * i
        )
        axles[f"a{i}"] = Axle(circumference_m=c, pulses_per_rev=ppr, powered=pw, name=f"a{i}")
    return counts, axles, accel


def _scenario_cases():
    for name in SCENARIOS:
        for smooth in (True, False):
            pass_name = "smoother" if smooth else "causal"
            yield pytest.param(name, smooth, id=f"{name}-{pass_name}")


@pytest.mark.parametrize(("name", "smooth"), list(_scenario_cases()))
def test_the_engine_agrees_on_the_scenarios(engine, name, smooth):
    counts, axles, accel = scenario_inputs(name)
    vehicle = engine.Vehicle(max_accel_mps2=A_MAX, max_decel_mps2=D_MAX)
    fs = engine.FusionSettings()
    res = engine.fuse(counts, axles, RATE, accel=accel, vehicle=vehicle, settings=fs, smooth=smooth)
    ref = reference_once(**reference_inputs(counts, axles, RATE, accel, vehicle, fs), smooth=smooth)
    assert_agrees(res, ref, list(axles))


def _unbraked_cases() -> Iterator[Any]:
    for case in UNBRAKED:
        for smooth in (True, False):
            pass_name = "smoother" if smooth else "causal"
            yield pytest.param(case, smooth, id=f"{case}-{pass_name}")


@pytest.mark.parametrize(("case", "smooth"), list(_unbraked_cases()))
def test_the_engine_agrees_on_an_unbraked_free_axle(
    engine: ModuleType, case: str, smooth: bool
) -> None:
    """``Axle(braked=False)`` through the public API: the engine's bounds take the
    braked share ``Wb / W`` of the braking creep as the reference's do (the reference
    alone: test_an_unbraked_free_axle_has_no_braking_creep_in_the_upper_bound)."""
    from slipslide import Axle

    specs, braked = UNBRAKED[case]
    speed = speed_profile(TRIP)
    counts, axles = {}, {}
    for i, ((c, ppr, pw), br) in enumerate(zip(specs, braked, strict=True)):
        counts[f"a{i}"] = pulse_counts(
            distance(speed), c, ppr, phase=0.37 * (i + 1) % 1, start=1000 * i
        )
        axles[f"a{i}"] = Axle(
            circumference_m=c, pulses_per_rev=ppr, powered=pw, braked=br, name=f"a{i}"
        )
    vehicle = engine.Vehicle(max_accel_mps2=A_MAX, max_decel_mps2=D_MAX)
    fs = engine.FusionSettings()
    res = engine.fuse(counts, axles, RATE, vehicle=vehicle, settings=fs, smooth=smooth)
    inputs = reference_inputs(counts, axles, RATE, None, vehicle, fs)
    assert inputs["braked"] == braked
    ref = reference_once(**inputs, smooth=smooth)
    assert_agrees(res, ref, list(axles))


def test_common_mode_with_one_axle_beyond_its_gate(engine):
    """docs/fusion.md Step 2 rule 2: common mode once one axle is beyond its gate and every
    axle errs on the same side. Two driven axles at 100 Hz, 1 s rest then 1 m/s^2, both
    slide by the same sin^2 bump of 2.5 m/s over 2 s from k=150, causal filter: at k=197
    a1 is beyond its gate (e = -0.2603, gate 0.2546) and a0 is not (e = -0.1712, gate
    0.2522); the whole train changed its motion, both stay adhered and used, and V is the
    mean wheel speed (the stricter first reading, every axle beyond its gate, flagged a1)."""
    from slipslide import Axle

    speed = speed_profile([(1.0, 0.0), (4.0, 1.0)])
    sliding = np.maximum(speed - bump(speed.size, 150, 200, 2.5), 0.0)
    specs = [POWERED_1, POWERED_2]
    counts, axles = {}, {}
    for i, (c, ppr, pw) in enumerate(specs):
        counts[f"a{i}"] = pulse_counts(distance(sliding), c, ppr, phase=0.0, start=0)
        axles[f"a{i}"] = Axle(circumference_m=c, pulses_per_rev=ppr, powered=pw, name=f"a{i}")
    vehicle = engine.Vehicle(max_accel_mps2=A_MAX, max_decel_mps2=D_MAX)
    fs = engine.FusionSettings()
    res = engine.fuse(counts, axles, RATE, vehicle=vehicle, settings=fs, smooth=False)
    ref = fuse_reference(**reference_inputs(counts, axles, RATE, None, vehicle, fs), smooth=False)
    # the stricter reading gave state 2 for a1 and V = u_a0 = 0.6444 m/s here
    assert [ref.state[i][197] for i in (0, 1)] == [0, 0]
    assert abs(ref.speed[197] - 0.5998) < 1e-4
    assert [bool(ref.used[i][197]) for i in (0, 1)] == [True, True]
    assert_agrees(res, ref, list(axles))


def _cruise_under_a_grade_step():
    """25 Hz, 60 s: a clean cruise at 8 m/s on two free-rolling axles and one driven axle
    (60 pulses per revolution). The accelerometer reads 0.03 m/s^2 of bias, 0.02 m/s^2 of
    noise and, from 15 s to 35 s, 0.15 m/s^2 more: an uphill grade change that is not in
    the true acceleration (0). Returns counts, axles, rate, accel, true distance."""
    from slipslide import Axle

    rate = 25.0
    t = np.arange(round(60 * rate)) / rate
    rng = np.random.default_rng(7)
    accel = 0.03 + 0.02 * rng.standard_normal(t.size) + 0.15 * ((t >= 15.0) & (t < 35.0))
    rolled = 8.0 * t
    counts, axles = {}, {}
    specs = [UNPOWERED, (2.9950, 60, False), POWERED_1]
    for i, (c, ppr, pw) in enumerate(specs):
        counts[f"a{i}"] = pulse_counts(rolled, c, ppr, phase=0.37 * (i + 1) % 1, start=0)
        axles[f"a{i}"] = Axle(circumference_m=c, pulses_per_rev=ppr, powered=pw, name=f"a{i}")
    return counts, axles, rate, accel, rolled


@SMOOTH_AND_CAUSAL
def test_a_grade_step_in_the_accelerometer_is_not_a_slide(engine, smooth):
    """docs/fusion.md Step 2 rule 2, common mode on the slower side with an accelerometer:
    the prediction integrates a reading 0.15 m/s^2 too high that the bias has not learnt,
    and every axle falls below it together while the prediction does not brake and no
    wheel gains on it; that says the prediction is high, not that every wheel slides.
    Measured: max |D - true| = 0.009 m (0.2 pulses) with the smoother and the causal filter,
    no axle ever flagged; the reference without the slower side (before this rule) flagged
    every axle on 255 samples and was 0.26 m off with the smoother, 8.2 m with the causal
    filter. The engine agrees with the reference."""
    counts, axles, rate, accel, true = _cruise_under_a_grade_step()
    names = list(axles)
    vehicle = engine.Vehicle(max_accel_mps2=A_MAX, max_decel_mps2=D_MAX)
    fs = engine.FusionSettings()
    ref = fuse_reference(**reference_inputs(counts, axles, rate, accel, vehicle, fs), smooth=smooth)
    res = engine.fuse(counts, axles, rate, accel=accel, vehicle=vehicle, settings=fs, smooth=smooth)
    assert_agrees(res, ref, names)
    pulse = min(a.circumference_m / a.pulses_per_rev for a in axles.values())
    error = np.max(np.abs(ref.distance - true))
    assert error < 1.0 * pulse, error
    assert not (ref.state != ADHERED).any()
    assert ref.used.any(axis=0).all()
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)


def _both_driven_wheels_slip_under_an_accelerometer_step() -> tuple[Log, np.ndarray]:
    """50 Hz, 40 s: from rest, 0.8 m/s^2 from 2 s to 27 s (2 s eased steps), then a cruise
    at 20 m/s, on two driven axles alone. Both wheels slip together, sin^2 bumps of 1.5 and
    1.65 m/s over 4 s from 8 s; the accelerometer reads 0.03 m/s^2 of bias, 0.02 m/s^2 of
    noise and, from 6 s to 30 s, 0.1 m/s^2 more that the bias has not learnt. Returns the
    log (the engine's form, 16-bit counters) and the true distance."""
    rate = 50.0
    speed = speed_profile([(2.0, 0.0), (25.0, 0.8), (13.0, 0.0)], rate=rate)
    n = speed.size
    t = np.arange(n) / rate
    rng = np.random.default_rng(5)
    accel = (
        np.gradient(speed, 1 / rate)
        + 0.03
        + 0.02 * rng.standard_normal(n)
        + 0.1 * ((t >= 6.0) & (t < 30.0))
    )
    counts, axles = {}, {}
    for i, (c, ppr, pw) in enumerate([POWERED_1, POWERED_2]):
        wheel = speed + bump(n, round(8.0 * rate), round(4.0 * rate), 1.5 * (1 + 0.1 * i))
        counts[f"a{i}"] = pulse_counts(
            distance(wheel, rate), c, ppr, phase=0.37 * (i + 1) % 1, start=0
        )
        axles[f"a{i}"] = (c, ppr, 16, pw, True)
    log = Log(counts=counts, axles=axles, rate=rate, accel=accel, a_max=A_MAX, d_max=D_MAX)
    return log, distance(speed, rate)


def test_common_mode_on_driven_axles_with_an_accelerometer_in_the_causal_filter_alone(
    engine: ModuleType,
) -> None:
    """docs/fusion.md Step 2 rule 2, common mode with an accelerometer and driven axles
    only: in the causal filter alone (``fuse(smooth=False)``, streaming) its every-axle-
    slower case. Both driven wheels slip together, the filter coasts on an accelerometer
    reading 0.1 m/s^2 high, and as the slip ends every wheel is slower than the prediction
    while it does not brake: the prediction is high, and once every wheel has been slower
    for ``readmit_s`` (the wait, count ``h_c``) it is taken down to the wheels' mean.
    Measured (reference, causal): max |D - true| 1.07 m with the rule (it fires on 1
    sample), 1.46 m without it (``causal_filter(alone=False)``, as in Step 3's passes: it
    never fires), Step 2 rule 5's lag term (reading 40) taking most of the high prediction
    down by itself; with the lag term off (``bias_track_s = 0``, as the spec read before
    36647b0) 1.29 m with the rule (0.93 m on 2 samples before the wait), 6.48 m without it
    (1004 axle-samples not candidates against 328); bounds hold every way (smoothed 0.25 m).
    The wait's reason, the scenario ``common-slip-accel`` (both driven wheels slip the same
    1.5 m/s, their observers spin down together and lag below the train for a moment):
    causal max |D - true| 0.18 m with the wait (the case never fires there), 5.00 m without
    it. The engine agrees with the reference in both modes and streams as
    ``fuse(smooth=False)``; Step 3's three passes never take the case."""
    log, true = _both_driven_wheels_slip_under_an_accelerometer_step()
    log = _long_coast(log)  # the case fires inside a coast the default relock ends first
    res, ref = _compare(engine, log, smooth=False)
    assert ref.extra["driven_slower"] >= 1
    assert ref.extra["common_modes"] == ref.extra["driven_slower"]
    _streaming_agrees(engine, log)
    # the same causal filter as one of Step 3's passes (alone=False): the rule not taken
    axles, vehicle, fs = engine_inputs(engine, log)
    inputs = reference_inputs(log["counts"], axles, log["rate"], log["accel"], vehicle, fs)
    T = 1.0 / log["rate"]
    y = np.array(
        [qi * (np.asarray(c) - c[0]) for qi, c in zip(inputs["q"], inputs["counts"], strict=True)]
    )
    dva = [
        observe(y[i], T, inputs["p"].jerk_rate_std, qi, start_state(y[i], T, qi))
        for i, qi in enumerate(inputs["q"])
    ]
    d, v, a = (np.array([x[j] for x in dva]) for j in range(3))
    args = (d, v, a, y, inputs["q"], inputs["powered"], inputs["accel"])
    limits = (inputs["a_max"], inputs["d_max"], T, inputs["p"])
    again = causal_filter(*args, *limits, alone=True)
    np.testing.assert_array_equal(again.distance, ref.distance)  # what fuse_reference ran
    without = causal_filter(*args, *limits, alone=False)
    assert without.extra["common_modes"] == 0
    error = np.max(np.abs(res.distance_m - true))
    assert error < 1.5, error
    assert np.max(np.abs(without.distance - true)) > error
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    # the rule alone, rule 5's lag term off (bias_track_s = 0): what it mends by itself
    untracked = (*limits[:3], replace(inputs["p"], bias_track_s=0.0))
    alone0 = causal_filter(*args, *untracked, alone=True)
    without0 = causal_filter(*args, *untracked, alone=False)
    assert alone0.extra["common_modes"] >= 1 and without0.extra["common_modes"] == 0
    error0 = np.max(np.abs(alone0.distance - true))
    assert error0 < 1.5, error0
    assert np.max(np.abs(without0.distance - true)) > 4 * error0
    assert np.all(alone0.lo <= true) and np.all(true <= alone0.hi)
    # Step 3's passes (F1, F2, B) keep the rule without the case
    smoothed = _compare(engine, log, smooth=True)[1]
    for name in ("f1", "f2", "backward"):
        assert smoothed.extra[name].extra["common_modes"] == 0, name
    # the wait: two identical slips spinning down together are not taken for a high
    # prediction (5.00 m without the wait, 0.18 m before the rule)
    counts, axles, accel = scenario_inputs("common-slip-accel")
    vehicle = engine.Vehicle(max_accel_mps2=A_MAX, max_decel_mps2=D_MAX)
    fs = engine.FusionSettings()
    res = engine.fuse(counts, axles, RATE, accel=accel, vehicle=vehicle, settings=fs, smooth=False)
    ref = reference_once(**reference_inputs(counts, axles, RATE, accel, vehicle, fs), smooth=False)
    assert_agrees(res, ref, list(axles))
    true = distance(SCENARIOS["common-slip-accel"][3])
    assert np.max(np.abs(ref.distance - true)) < 0.5, np.max(np.abs(ref.distance - true))
    assert np.max(np.abs(res.distance_m - true)) < 0.5


@pytest.mark.parametrize("braking_accel", [0.1, 50.0], ids=["default", "off"])
def test_the_engine_agrees_on_a_braking_gap_without_an_accelerometer(
    engine: ModuleType, braking_accel: float
) -> None:
    """docs/fusion.md Step 3 rule 6, ``braking_accel``, through the public API: the log of
    test_a_braking_gap_is_not_bridged_below_its_fastest_wheel_and_the_chord (the free-rolling
    axle slides 3 m/s under braking, no accelerometer), with the rule (the default) and
    without it (50 m/s^2, the setting's maximum: the gap never brakes that hard)."""
    from slipslide import Axle

    wheels, specs, rate, _ = _braking_slide_on_the_free_axle()
    counts, axles = {}, {}
    for i, (w, (c, ppr, pw)) in enumerate(zip(wheels, specs, strict=True)):
        counts[f"a{i}"] = pulse_counts(distance(w, rate), c, ppr, phase=0.0, start=0)
        axles[f"a{i}"] = Axle(circumference_m=c, pulses_per_rev=ppr, powered=pw, name=f"a{i}")
    vehicle = engine.Vehicle(max_accel_mps2=A_MAX, max_decel_mps2=D_MAX)
    fs = engine.FusionSettings(braking_accel_mps2=braking_accel)
    res = engine.fuse(counts, axles, rate, vehicle=vehicle, settings=fs)
    inputs = reference_inputs(counts, axles, rate, None, vehicle, fs)
    assert inputs["p"].braking_accel == braking_accel
    ref = reference_once(**inputs)
    assert ref.extra["braking_gaps"] == (ref.extra["gaps"] if braking_accel < 1.0 else [])
    assert_agrees(res, ref, list(axles))


def _slow_slide_of_the_free_axle() -> tuple[
    list[np.ndarray], list[tuple[float, int, bool]], float, np.ndarray, np.ndarray
]:
    """50 Hz, 26 s, no accelerometer: 20 m/s, braking at 0.6 m/s^2 from 2 s to 22 s (2 s
    eased steps), down to 8 m/s. The driven a0 rolls with the train; the only free-rolling
    a1 slides slowly, up to 35 % below the train, a raised cosine over 10 s from 6 s.
    Returns wheel speeds, axles (circumference, pulses per revolution, powered), rate, true
    train speed and a1's slide depth (share of the train's speed)."""
    rate = 50.0
    t, speed = eased_braking(rate, 26.0, 2.0, 22.0, 0.6)
    k0, span = round(6.0 * rate), round(10.0 * rate)
    depth = np.zeros(t.size)
    depth[k0 : k0 + span] = 0.35 * 0.5 * (1 - np.cos(2 * np.pi * np.arange(span) / span))
    return [speed, speed * (1 - depth)], [POWERED_1, UNPOWERED], rate, speed, depth


@SMOOTH_AND_CAUSAL
def test_the_engine_agrees_on_a_braking_witness(engine: ModuleType, smooth: bool) -> None:
    """docs/fusion.md Step 2 rule 2, the braking witness, through the public API (the drawn
    logs never fire it): the only free-rolling axle slides slowly, 35 % deep over 10 s,
    under braking at 0.6 m/s^2, without an accelerometer; the gates follow it down and the
    healthy driven a0 is judged against it. The witness moves the prediction to a0 after
    readmit_s and a0 is used over the slide. Measured (reference): max |D - true| 1.49 m
    causal, 0.12 m smoothed, bounds holding; without the rule (``Params.braking_witness``
    False) 21.8 m / 24.0 m short, a0 never used in the slide, the truth outside the bounds."""
    from slipslide import Axle

    wheels, specs, rate, speed, depth = _slow_slide_of_the_free_axle()
    counts, axles = {}, {}
    for i, (w, (c, ppr, pw)) in enumerate(zip(wheels, specs, strict=True)):
        counts[f"a{i}"] = pulse_counts(distance(w, rate), c, ppr, phase=0.3 * i, start=0)
        axles[f"a{i}"] = Axle(circumference_m=c, pulses_per_rev=ppr, powered=pw, name=f"a{i}")
    vehicle = engine.Vehicle(max_accel_mps2=A_MAX, max_decel_mps2=D_MAX)
    fs = engine.FusionSettings()
    res = engine.fuse(counts, axles, rate, vehicle=vehicle, settings=fs, smooth=smooth)
    inputs = reference_inputs(counts, axles, rate, None, vehicle, fs)
    ref = reference_once(**inputs, smooth=smooth)
    assert_agrees(res, ref, list(axles))
    without = reference_once(**_switched(inputs, braking_witness=False), smooth=smooth)
    if not smooth:
        assert ref.extra["witnesses"] >= 1 and without.extra["witnesses"] == 0
    # the rule fired: the driven a0 is used over the slide (a1 more than 10 % deep)
    sliding = depth > 0.1
    assert np.mean(res.used["a0"][sliding]) > 0.9
    assert not without.used[0][sliding].any()
    true = distance(speed, rate)
    assert np.max(np.abs(res.distance_m - true)) < 2.0
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    assert true[-1] - without.distance[-1] > 10.0


@pytest.mark.slow
@SMOOTH_AND_CAUSAL
def test_the_engine_agrees_on_a_braking_witness_that_waits_on_the_speeds(
    engine: ModuleType, smooth: bool
) -> None:
    """docs/fusion.md Step 2 rule 2, the braking witness's wait on the speeds alone
    (d731529), on railsim ``freight-brake-lock`` seed 11 at 100 Hz without its
    accelerometer, to its stop (the first 200 s): the free-rolling ax3 locks under braking
    while the two driven axles roll faster. The causal filter reaches ``h >= readmit_n``
    with a firing condition failing on 13 samples (26 over the smoother's passes), so the
    log reads both the wait and reading 27's "``h`` is kept then" (reset there instead,
    the engine and the reference differ from k = 17743). Measured (reference): causal, the
    witness fires once, end 2.87 m over (max 3.77 m), bounds holding; without the rule
    20.27 m short, the truth inside the bounds (a braking coast's upper side open by its
    fastest wheel, 59f11bb, reference reading 42, holds the loss), outside them on 9.6 %
    of the samples with that off too (``Params.braking_coast_open`` False, as the spec
    read before 59f11bb); smoothed 0.78 m over, without the rule 2.44 m short (before
    f32e200 and a35ab06; now 0.16 m over, 3.47 m short: see the smoother's branch). Streaming
    rule 0 (68e7eb2, amended 6bae57c): the locked ax3 gives no pulse while the driven
    axles run 10 m and is judged dead at row 17700, but it stopped counting as the train
    braked and the train does not stand and move again before the log ends, so it is
    never *out*: Step 2's parameters keep it (``has_free``, the witness), and the causal
    figures are those with the rule off (``Params.streaming_dead`` False) but for ax3
    taken as standing: the witness fires once (held on 13 samples), end 2.89 m over (2.87
    m with the rule off, max 3.77 m either way), the truth inside the bounds, the engine
    agreeing. As the rule read at 68e7eb2 (``Params.streaming_dead_held`` False: ax3 out
    from row 17701, the driven axles the reference, the witness never firing) 17.17 m
    short; f076da9's per-row braking test gave 14.30 m short."""
    from slipslide import Axle, railsim, unwrap_counts
    from slipslide.railsim.write import axles_toml

    rate, n = 100.0, 20000
    run = railsim.generate("freight-brake-lock", np.random.default_rng(11), sample_rate_hz=rate)
    declared = tomllib.loads(axles_toml(run))["axles"]  # what its axles file says
    axles = {name: Axle(name=name, **spec) for name, spec in declared.items()}
    counts = {
        name: unwrap_counts(run.counters[name], axle, sample_rate_hz=rate).counts[:n]
        for name, axle in axles.items()
    }
    vehicle = engine.Vehicle(max_accel_mps2=run.max_accel_mps2, max_decel_mps2=run.max_decel_mps2)
    fs = engine.FusionSettings()
    res = engine.fuse(counts, axles, rate, vehicle=vehicle, settings=fs, smooth=smooth)
    inputs = reference_inputs(counts, axles, rate, None, vehicle, fs)
    ref = reference_once(**inputs, smooth=smooth)
    assert_agrees(res, ref, list(axles))
    true = run.distance_m[:n]
    without = reference_once(**_switched(inputs, braking_witness=False), smooth=smooth)
    inside = np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    assert inside
    if not smooth:
        assert ref.extra["witnesses"] >= 1 and ref.extra["witness_held"] >= 1
        assert without.extra["witnesses"] == 0
        # streaming rule 0 (68e7eb2, amended 6bae57c): ax3 dead from row 17701 on, held
        # in Step 2's parameters to the end (it stopped as the train braked, no stop since)
        assert ref.extra["dead_judgements"] == [(17700, frozenset({2}), False)]
        assert ref.extra["dead_rows"][2, 17701:].all() and not ref.extra["dead_out"].any()
        error = res.distance_m[-1] - true[-1]
        assert 2.5 < error < 3.2, error
        assert np.max(np.abs(res.distance_m - true)) < 4.0
        # every dead axle out (as at 68e7eb2): the witness never fires, far short
        every_out = reference_once(**_switched(inputs, streaming_dead_held=False), smooth=smooth)
        assert every_out.extra["witnesses"] == 0
        assert true[-1] - every_out.distance[-1] > 15.0
        assert true[-1] - without.distance[-1] > 10.0
        assert np.all((without.lo <= true) & (true <= without.hi))
        neither = reference_once(
            **_switched(inputs, braking_witness=False, braking_coast_open=False), smooth=smooth
        )
        np.testing.assert_array_equal(neither.distance, without.distance)
        assert np.mean((neither.lo > true) | (true > neither.hi)) > 0.05
    else:
        # Step 3 rule 0c as amended (a35ab06, reading 59) restores the old expectation
        # (reading 58 had changed it): the locked ax3 gives no pulse from row 17539 to the
        # cut's end while the driven axles run on, a dead span (dead: standing), but it
        # stopped as the train braked and the train does not move again after a stop
        # inside it, so it is never *out*: ``has_free`` holds and the braking witness runs
        # (it fires in F1 and F2). Measured (reference, after f32e200 and a35ab06): end
        # 0.16 m over (max 0.53 m), without the witness 3.47 m short, the truth inside the
        # bounds; every span out (``Params.dead_span_braking`` False, reading 58's 7.87 m
        # short); rule 0c off 0.14 m over, and without the witness too 3.75 m short
        assert ref.extra["dead_spans"] == [(2, 17539, n - 1)]
        assert ref.extra["dead_span_outs"] == [None]
        assert ref.extra["f1"].extra["witnesses"] >= 1
        assert abs(res.distance_m[-1] - true[-1]) < 1.5
        assert true[-1] - without.distance[-1] > 2.0
        assert np.all((ref.lo <= true) & (true <= ref.hi))
        every_out = reference_once(**_switched(inputs, dead_span_braking=False), smooth=smooth)
        assert true[-1] - every_out.distance[-1] > 7.0


def _one_driven_wheel_slips_under_a_drifting_accelerometer() -> tuple[Log, np.ndarray]:
    """50 Hz, 27 s, one driven axle alone with an accelerometer: from rest, 1.0 m/s^2 from
    2 s to 13 s, then braking at 1.0 m/s^2 to the stop (2 s eased steps). The wheel slips
    a sin^2 bump of 1.5 m/s over 7 s from 5.5 s and rolls with the train again from 12.5 s,
    as the braking begins; the accelerometer reads 0.03 m/s^2 of bias, 0.02 m/s^2 of
    noise and, from 6 s on (during the slip, and never learnt while the wheel is left
    out), 0.1 m/s^2 less. Returns the log (the engine's form, 16-bit counter) and the true
    distance."""
    rate = 50.0
    speed = speed_profile([(2.0, 0.0), (11.0, 1.0), (11.0, -1.0), (3.0, 0.0)], rate=rate)
    n = speed.size
    t = np.arange(n) / rate
    rng = np.random.default_rng(3)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n) - 0.1 * (t >= 6.0)
    wheel = speed + bump(n, round(5.5 * rate), round(7.0 * rate), 1.5)
    c, ppr, pw = POWERED_1
    counts = {"a0": pulse_counts(distance(wheel, rate), c, ppr, phase=0.37, start=0)}
    log = Log(
        counts=counts,
        axles={"a0": (c, ppr, 16, pw, True)},
        rate=rate,
        accel=accel,
        a_max=A_MAX,
        d_max=D_MAX,
    )
    return log, distance(speed, rate)


@SMOOTH_AND_CAUSAL
def test_the_braking_witness_takes_back_a_driven_wheel_above_a_drifted_coast(
    engine: ModuleType, smooth: bool
) -> None:
    """docs/fusion.md Step 2 rule 2, the braking witness with an accelerometer on driven
    axles only (c1ea29e): the one driven wheel slips, the filter coasts on an accelerometer
    whose offset moved 0.1 m/s^2 down during the slip, and the coast runs below the train
    by more than a gate when the wheel re-adheres as the train brakes; rule 2b's relock
    refuses it (``|V_r - P_pred|`` beyond ``speed_gate + a_unc * coast``) until
    ``max_coast_s``. The witness takes the wheel back after ``readmit_s`` of braking.
    Measured (reference): causal end 2.39 m short with the witness (it fires once, at
    13.98 s, the coast from 6.5 s), 4.26 m short without it (``Params.braking_witness``
    False: the coast to 16.5 s, the relock forced at ``max_coast_s``); smoothed 2.80 m
    over with it, 2.11 m without (Step 3 bridges one gap of about 21 s over the offset's
    step from both ends: the witness is no help there). Bounds hold in all four. The
    effect needs the coast a gate below the wheel before ``max_coast_s``: a 5 s slip, the
    offset from 7 s or an offset of 0.08 m/s^2 let the wheel back within a gate, the
    witness does not fire and with or without it the end is 0.61, 0.26, 0.89 m short."""
    log, true = _one_driven_wheel_slips_under_a_drifting_accelerometer()
    # the witness acts inside a coast that the default relock (3 s) ends first
    _the_witness_mends_the_causal_coast(engine, _long_coast(log), true, smooth, 0.7)


def _the_witness_mends_the_causal_coast(
    engine: Any, log: Log, true: np.ndarray, smooth: bool, ratio: float, **off: bool
) -> None:
    """Engine and reference agree on ``log``, the bounds hold the ``true`` distance, and
    the braking witness fires in the causal run (and in the smoother's F2), leaving the
    causal end error below ``ratio`` times the reference's without it (and without the
    rules ``off`` names, the reference's non-spec switches, which may mend the coast too)."""
    res, ref, without = _compare_without(engine, log, smooth, braking_witness=False, **off)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    if not smooth:
        assert ref.extra["witnesses"] > 0 and without.extra["witnesses"] == 0
        error = abs(ref.distance[-1] - true[-1])
        error_without = abs(without.distance[-1] - true[-1])
        assert error < ratio * error_without, (error, error_without)
        _streaming_agrees(engine, log)
    else:
        assert ref.extra["f2"].extra["witnesses"] > 0


def _free_axles_lock_under_an_emergency_brake() -> tuple[Log, np.ndarray]:
    """50 Hz, 26 s, an accelerometer, two driven axles (a0, a1) and two braked free-rolling
    ones (a2, a3): 16 m/s, an emergency brake at 0.8 m/s^2 from 2 s to rest at about 22 s
    (2 s eased steps). The driven wheels roll with the train; a2 slides deeper from 5 s and
    is locked from 7 s (its slide the square of the time since 5 s over 2 s), a3 the same
    0.5 s later. The accelerometer reads 0.03 m/s^2 of bias, 0.02 m/s^2 of noise and, from
    5 s (a 1 s ramp), 0.08 m/s^2 more braking than the train: an offset the bias has not
    learnt (a grade change, the body pitching), so a coast on it drifts below the train.
    Returns the log (the engine's form, 16-bit counters) and the true distance."""
    rate = 50.0
    t, speed = eased_braking(rate, 26.0, 2.0, 22.0, 0.8)
    speed = np.maximum(speed - 4.0, 0.0)  # from 16 m/s, at rest from about 22 s
    n = t.size
    rng = np.random.default_rng(7)
    offset = 0.08 * _smooth_window(t, 5.0, t[-1] + 2.0, 1.0, 1.0)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n) - offset
    specs = [(POWERED_1, None), (POWERED_2, None), (UNPOWERED, 5.0), (UNPOWERED, 5.5)]
    wheels = [
        speed if lock is None else speed * (1 - np.clip((t - lock) / 2.0, 0.0, 1.0) ** 2)
        for _, lock in specs
    ]
    return _wheels_log(wheels, [spec for spec, _ in specs], rate, accel), distance(speed, rate)


def _wheels_log(wheels: list, specs: list, rate: float, accel: np.ndarray) -> Log:
    """The log of wheels turning at ``wheels`` (m/s, one array per axle), axle ``i`` named
    ``a{i}`` with ``specs[i] = (c, ppr, powered)``, braked, a 16-bit counter whose pulses
    start at staggered phases; the vehicle's limits ``A_MAX``, ``D_MAX``."""
    counts, axles = {}, {}
    for i, (wheel, (c, ppr, pw)) in enumerate(zip(wheels, specs, strict=True)):
        counts[f"a{i}"] = pulse_counts(
            distance(wheel, rate), c, ppr, phase=0.37 * (i + 1) % 1, start=0
        )
        axles[f"a{i}"] = (c, ppr, 16, pw, True)
    return Log(counts=counts, axles=axles, rate=rate, accel=accel, a_max=A_MAX, d_max=D_MAX)


@SMOOTH_AND_CAUSAL
def test_the_braking_witness_takes_back_driven_wheels_above_a_coast_as_the_wagons_lock(
    engine: ModuleType, smooth: bool
) -> None:
    """docs/fusion.md Step 2 rule 2, the braking witness with an accelerometer and
    free-rolling axles (23a9558): under an emergency brake both free-rolling wheels lock;
    the driven wheels stand in (pulling the tracker only weakly) while the accelerometer's
    unlearnt offset takes the prediction down, until they are a gate above it and left out
    (12.1 s): the coast then runs below the driven wheels, which roll with the train, and
    rule 2b's relock refuses them. The witness takes them back after ``readmit_s`` of
    braking. Measured (reference): causal end 0.86 m short with the witness (it fires
    once; the coast 12.1-13.5 s, 0.35-0.42 m/s below the train), 5.98 m short without it
    and without the coast's starting line (``Params.braking_witness`` and
    ``Params.coast_line`` False, as the spec read before 23a9558 and 403b560: the coast to
    20.7 s, 0.78 m/s below at the end); without the witness alone 1.58 m short: the driven wheels keep
    to the coast's starting line, so its relock at ``relock_s`` (15.06 s) waives the
    accelerometer's requirement (403b560, reference reading 45; the witness, 1.4 s in, is
    still the better mend). Bounds hold every way. Smoothed 1.39 m over with
    it, 0.83 m without (the witness fires in F2 too; Step 3 bridges the braking from both
    ends, and the witness is no help there), bounds holding. The effect needs the offset
    unlearnt: with it from the start (``b = f(0)`` takes it in) nothing coasts, the witness
    does not fire and the causal end is 0.32 m short either way; from the brake's onset at
    2 s the coast begins later (16.1 s), 0.82 m short with the witness, 2.49 m without it
    and the line (1.31 m without the witness alone, relocking at ``relock_s``).
    These figures are with Step 2 rule 5's lag term off (``bias_track_s = 0``, as the spec
    read before 36647b0): with it (the default) the bias learns the offset fast enough
    that the causal filter never coasts on it, the witness does not fire and the causal
    end is 0.32 m short (smoothed unchanged, the passes run without the lag term)."""
    log, true = _free_axles_lock_under_an_emergency_brake()
    # the witness acts inside a coast that the default relock (3 s) ends first
    log = _long_coast(log)
    # measured against the run without the coast's starting line too (reference reading
    # 45), which also takes the driven wheels back, later
    _the_witness_mends_the_causal_coast(
        engine, _untracked(log), true, smooth, 0.3, coast_line=False
    )
    if not smooth:
        # the line alone (no witness): the driven wheels kept to the coast's starting
        # line, so the relock at relock_s waives the accelerometer's requirement
        inputs = _inputs_of(engine, _untracked(log))
        line = reference_once(**_switched(inputs, braking_witness=False), smooth=False)
        assert line.extra["line_waived"] == 1 and line.extra["witnesses"] == 0
        (k0, k1), *_ = _coasts(line)
        assert k1 - k0 == round(Params().relock_s * log["rate"]), (k0, k1)
        error_line = line.distance[-1] - true[-1]
        assert -2.0 < error_line < -1.0, error_line
        assert np.all(line.lo <= true) and np.all(true <= line.hi)
    # the default (the lag term in): the engine agrees, and the bias learns the offset
    _, ref = _compare(engine, log, smooth)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    if not smooth:
        assert ref.extra["witnesses"] == 0
        assert abs(ref.distance[-1] - true[-1]) < 0.5, ref.distance[-1] - true[-1]


def _smooth_window(t: np.ndarray, t0: float, t1: float, ramp_in: float, ramp_out: float):
    """1 on [t0 + ramp_in, t1 - ramp_out], 0 outside [t0, t1], smoothstep ramps between."""

    def smoothstep(x):
        x = np.clip(x, 0.0, 1.0)
        return x * x * (3 - 2 * x)

    return smoothstep((t - t0) / ramp_in) * (1 - smoothstep((t - (t1 - ramp_out)) / ramp_out))


def _long_slide_with_an_island():
    """25 Hz, 30 s: 20 m/s, braking at 0.8 m/s^2 from 2 s to rest at 27 s. Both axles (a0
    free-rolling, a1 driven) slide 1.5 m/s below the train from 10 s (0.5 s onset) to 22 s
    (3 s recovery); in the middle a0 recovers (2 s ramp) to 0.2 m/s below the train, within
    its gate, for about 3 s and slides again (1 s ramp) from 18.5 s. An accelerometer with
    a 0.03 m/s^2 bias and 0.02 m/s^2 noise. Returns counts, axles, rate, accel, true speed."""
    from slipslide import Axle

    rate = 25.0
    t = np.arange(round(30 * rate)) / rate
    accel_true = -0.8 / (1 + np.exp(-(t - 2.0) / 0.4))
    speed = np.maximum(20.0 + np.cumsum(accel_true) / rate, 0.0)
    slide = 1.5 * _smooth_window(t, 10.0, 22.0, 0.5, 3.0)
    notch = _smooth_window(t, 13.5, 19.5, 2.0, 1.0)
    wheels = [
        np.maximum(speed - (slide * (1 - notch) + 0.2 * notch), 0.0),
        np.maximum(speed - slide, 0.0),
    ]
    rng = np.random.default_rng(3)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(t.size)
    counts, axles = {}, {}
    for i, (w, (c, ppr, pw)) in enumerate(zip(wheels, [UNPOWERED, POWERED_1], strict=True)):
        counts[f"a{i}"] = pulse_counts(distance(w, rate), c, ppr, phase=0.37 * (i + 1) % 1, start=0)
        axles[f"a{i}"] = Axle(circumference_m=c, pulses_per_rev=ppr, powered=pw, name=f"a{i}")
    return counts, axles, rate, accel, speed


def test_a_short_trusted_island_in_a_long_slide_is_bridged(engine):
    """docs/fusion.md Step 3 rule 5b: in a long slide of every axle under braking, a0
    re-adheres for a moment (a trusted run of about 2.8 s, less than island_s = 15 s) while
    still creeping 0.2 m/s below the train. With the rule the run joins the gaps either side
    (used false, a0 excluded, its compensated distance follows the fused one, the states
    kept) and the accelerometer bridges the whole slide; with island_s = 0 the same run stays
    trusted. Rule 5a (braking on a sliding rail, docs/fusion.md fc9f8c7) takes the braked a0
    out of the run's later 2.2 s, where a1 still slides: the island left is its first
    0.64 s. Measured max |D - true|: 0.434 m with the rule, 0.707 m with island_s = 0, 1.94
    m with island_s = 0 and without rule 5a (the reference's ``sliding_rail = False``;
    0.449 m with the rule and without rule 5a, the island then the whole run, the same as
    with rule 5a but without rule 6's floor at the braked wheels it left out, reference
    reading 41, ``sliding_rail_floor = False``, which lifts 7 of its samples onto a0)."""
    counts, axles, rate, accel, speed = _long_slide_with_an_island()
    names = list(axles)
    true = distance(speed, rate)
    vehicle = engine.Vehicle(max_accel_mps2=A_MAX, max_decel_mps2=D_MAX)
    runs = {}
    for island_s in (15.0, 0.0):
        fs = engine.FusionSettings(island_s=island_s)
        res = engine.fuse(counts, axles, rate, accel=accel, vehicle=vehicle, settings=fs)
        inputs = reference_inputs(counts, axles, rate, accel, vehicle, fs)
        ref = fuse_reference(**inputs)
        # (a) the engine agrees with the reference, with the rule and without it
        assert_agrees(res, ref, names)
        runs[island_s] = res, ref, inputs
    (res, ref, inputs_on), (res_off, ref_off, inputs_off) = runs[15.0], runs[0.0]

    # the rule found exactly one island: inside a0's re-adhesion, shorter than island_n.
    # Rule 5a (braking on a sliding rail) runs first and takes the braked a0 out of the
    # re-adhesion's later part, where a1 still slides and rolls under the braking: the
    # island is the part before it, and the two together are the whole trusted run that
    # the reference without rule 5a finds as one island
    assert len(ref.extra["islands"]) == 1
    r0, r1 = ref.extra["islands"][0]
    island = np.arange(r0, r1 + 1)
    rail = np.flatnonzero(ref.extra["sliding_rail"])
    assert (
        rail.size > 0
        and rail[0] == r1 + 1
        and np.array_equal(rail, np.arange(r1 + 1, rail[-1] + 1))
    )
    assert 14.0 * rate < r0 and rail[-1] < 19.0 * rate
    assert 1.0 * rate < island.size + rail.size < 15.0 * rate
    no_rail = fuse_reference(**_switched(inputs_on, sliding_rail=False))
    assert no_rail.extra["islands"] == [(r0, rail[-1])]
    # the same bridge over the same gap, but where rule 6 floors it at the braked a0 that
    # rule 5a left out (reading 41): without that floor the two agree
    no_floor = fuse_reference(**_switched(inputs_on, sliding_rail_floor=False))
    np.testing.assert_allclose(no_rail.distance, no_floor.distance, rtol=0, atol=1e-9)
    assert np.isin(np.flatnonzero(ref.extra["rail_floored"]), rail).all()
    assert ref_off.extra["islands"] == []
    # rule 5a runs before rule 5b: with island_s = 1 s (25 samples) the whole run (71) is
    # no island, the part rule 5a leaves (16) is one, and the engine joins it too
    fs_1 = engine.FusionSettings(island_s=1.0)
    res_1 = engine.fuse(counts, axles, rate, accel=accel, vehicle=vehicle, settings=fs_1)
    ref_1 = fuse_reference(**reference_inputs(counts, axles, rate, accel, vehicle, fs_1))
    assert_agrees(res_1, ref_1, names)
    assert island.size < round(1.0 * rate) <= island.size + rail.size
    assert ref_1.extra["islands"] == [(r0, r1)]
    assert not np.asarray(res_1.used["a0"])[island].any()
    # ... and it is one gap with the slide on either side
    assert any(g0 < r0 and r1 < g1 for g0, g1 in ref.extra["gaps"])

    # (b) with the rule nothing is used on the island, a0 is excluded: its compensated
    # distance follows the fused distance (rule 8), in the engine's own output as well
    for name in names:
        assert not np.asarray(res.used[name])[island].any()
    assert ref.extra["excluded"][0][island].all()
    z_step = np.diff(np.asarray(res.axle_distance_m["a0"]))[island - 1]
    fused_step = np.diff(np.asarray(res.distance_m))[island - 1]
    np.testing.assert_allclose(z_step, res.scales["a0"] * fused_step, rtol=0, atol=1e-9)
    # the passes' states are kept: the same samples are anomalous with the rule and
    # without, but between a0's two intervals of the slide without it (the island and
    # the samples before it, where a0 waited to be taken back): a0 is now left out from
    # one to the other, and rule 9 joins them into one interval of that kind
    before = max(iv.end for iv in res_off.intervals if iv.axle == "a0" and iv.end < r0)
    after = min(iv.start for iv in res_off.intervals if iv.axle == "a0" and iv.start > r1)
    joined = np.arange(before + 1, after)
    outside = np.ones(len(res.distance_m), bool)
    outside[joined] = False
    assert np.isin(island, joined).all()
    for name in names:
        assert np.array_equal(
            (np.asarray(res.state[name]) != 0)[outside],
            (np.asarray(res_off.state[name]) != 0)[outside],
        )
    assert (np.asarray(res.state["a0"])[joined] == 2).all()
    assert [iv.axle for iv in res.intervals].count("a0") == 1

    # (c) with island_s = 0 the same samples are trusted: a0 is used and follows its count
    assert np.asarray(res_off.used["a0"])[island].all()
    assert not ref_off.extra["excluded"][0][island].any()
    own_step = np.diff(np.asarray(res_off.axle_distance_raw_m["a0"]))[island - 1]
    z_off = np.diff(np.asarray(res_off.axle_distance_m["a0"]))[island - 1]
    np.testing.assert_allclose(z_off, own_step, rtol=0, atol=1e-9)

    # (d) the bridge over the whole slide is the better estimate of the known distance;
    # with island_s = 0 rule 5a already bridges the re-adhesion's later part, so the
    # island left to rule 5b is short and mends less than both rules together (against
    # the reference with neither)
    error_on = np.max(np.abs(np.asarray(res.distance_m) - true))
    error_off = np.max(np.abs(np.asarray(res_off.distance_m) - true))
    assert error_on < 0.75 * error_off, (error_on, error_off)
    neither = fuse_reference(**_switched(inputs_off, sliding_rail=False))
    error_neither = np.max(np.abs(neither.distance - true))
    assert error_on < 0.5 * error_neither, (error_on, error_neither)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)


def _braking_on_a_sliding_rail(free_braked: bool, grade: float = 0.0):
    """25 Hz, 24 s: 20 m/s, braking at 1 m/s^2 from 2 s (0.3 s onset) to rest at about 22
    s. On a low-adhesion patch from 5 s (0.5 s onset) to 15 s (1 s recovery) the two driven
    axles a1, a2 slide 0.8 and 0.88 m/s below the train, above their gates, and the
    free-rolling a0 (braked unless ``free_braked`` is false) 0.15 m/s, below its gate. An
    accelerometer with a 0.03 m/s^2 bias and 0.02 m/s^2 noise, and ``g sin(grade)`` moving
    by ``grade`` m/s^2 from 7 s to 12 s (1.5 s smoothstep ramps up and back), inside the
    patch. Returns counts, axles, rate, accel, true speed, time."""
    from slipslide import Axle

    rate = 25.0
    t = np.arange(round(24 * rate)) / rate
    accel_true = -1.0 / (1 + np.exp(-(t - 2.0) / 0.3))
    speed = np.maximum(20.0 + np.cumsum(accel_true) / rate, 0.0)
    patch = _smooth_window(t, 5.0, 15.0, 0.5, 1.0)
    wheels = [np.maximum(speed - slide * patch, 0.0) for slide in (0.15, 0.8, 0.88)]
    rng = np.random.default_rng(5)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(t.size)
    accel = accel + grade * _smooth_window(t, 7.0, 12.0, 1.5, 1.5)
    counts, axles = {}, {}
    specs = [UNPOWERED, POWERED_1, POWERED_2]
    for i, (w, (c, ppr, pw)) in enumerate(zip(wheels, specs, strict=True)):
        counts[f"a{i}"] = pulse_counts(distance(w, rate), c, ppr, phase=0.37 * (i + 1) % 1, start=0)
        axles[f"a{i}"] = Axle(
            circumference_m=c,
            pulses_per_rev=ppr,
            powered=pw,
            braked=free_braked or i > 0,
            name=f"a{i}",
        )
    return counts, axles, rate, accel, speed, t


def test_braking_on_a_sliding_rail_leaves_the_braked_free_axle_out(engine):
    """docs/fusion.md Step 3 rule 5a: braking at 1 m/s^2 on a low-adhesion patch, both
    driven wheels slide 0.8-0.9 m/s (flagged, state 2) and the braked free-rolling a0
    slides 0.15 m/s, below its gate. With the rule a0 leaves U wherever a driven wheel
    slides under the braking (the whole patch; also from 1.4 s, where the backward pass
    holds a1 as drifting, state 2, from the patch back to the braking's onset), and the
    accelerometer bridges it; without it (the reference's ``sliding_rail = False``) a0 is
    used and under-reads. Measured max |D - true|: 0.161 m with the rule, 1.41 m without.
    Declared unbraked, a0 stays used (the rule takes braked axles only): 1.41 m."""
    vehicle = engine.Vehicle(max_accel_mps2=A_MAX, max_decel_mps2=D_MAX)
    fs = engine.FusionSettings()
    counts, axles, rate, accel, speed, t = _braking_on_a_sliding_rail(free_braked=True)
    names = list(axles)
    true = distance(speed, rate)
    res = engine.fuse(counts, axles, rate, accel=accel, vehicle=vehicle, settings=fs)
    inputs = reference_inputs(counts, axles, rate, accel, vehicle, fs)
    ref = fuse_reference(**inputs)
    # (a) the engine (batch) agrees with the reference
    assert_agrees(res, ref, names)
    without = fuse_reference(**_switched(inputs, sliding_rail=False))

    # (b) on the patch the driven wheels slide and the rule takes the braked a0 out, in
    # the engine's output too; without the rule a0 is used there
    patch = (t > 6.0) & (t < 14.0)
    assert (ref.extra["pass_state"][1:, patch] == 2).all()
    assert ref.extra["sliding_rail"][patch].all()
    assert not np.asarray(res.used["a0"])[patch].any()
    assert ref.extra["excluded"][0][patch].all()
    assert without.used[0][patch].all()
    assert not without.extra["sliding_rail"].any()
    # not before the braking, nor at the stop
    assert not ref.extra["sliding_rail"][(t < 1.0) | (t > 16.0)].any()

    # (c) the accelerometer's bridge is the better estimate; the bounds hold
    error_on = np.max(np.abs(np.asarray(res.distance_m) - true))
    error_off = np.max(np.abs(without.distance - true))
    assert error_on < 0.25 * error_off, (error_on, error_off)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)

    # (d) declared unbraked, a0 has no brake to slide under: the rule keeps it used
    counts, axles, rate, accel, speed, t = _braking_on_a_sliding_rail(free_braked=False)
    res_u = engine.fuse(counts, axles, rate, accel=accel, vehicle=vehicle, settings=fs)
    inputs_u = reference_inputs(counts, axles, rate, accel, vehicle, fs)
    assert inputs_u["braked"] == [False, True, True]
    ref_u = fuse_reference(**inputs_u)
    assert_agrees(res_u, ref_u, names)
    assert (ref_u.extra["pass_state"][1:, patch] == 2).all()
    assert not ref_u.extra["sliding_rail"].any()
    assert np.asarray(res_u.used["a0"])[patch].all()
    np.testing.assert_allclose(np.asarray(res_u.distance_m), without.distance, rtol=0, atol=1e-6)


def test_a_sliding_rails_bridge_is_not_below_the_braked_wheels_it_left_out(engine):
    """docs/fusion.md Step 3 rule 6, braked wheels a sliding rail left out (ade12fe,
    reference reading 41): the braking on a sliding rail above, both driven wheels sliding
    through the patch and the braked free-rolling a0 0.15 m/s below the train, so rule 5a
    takes a0 out and the patch is a gap the accelerometer bridges; inside it the
    accelerometer's ``g sin(grade)`` falls by 0.2 m/s^2 for 5 s, a grade the bridge's one
    bias correction cannot follow, and the bridge runs up to 0.35 m/s below a0 (and the
    train). No braked wheel turns faster than a braking train: with the rule the bridge is
    not below a0 where rule 5a took it out. Measured max |D - true|: 0.805 m with the rule,
    2.75 m without it (the reference's ``sliding_rail_floor = False``). The engine agrees."""
    vehicle = engine.Vehicle(max_accel_mps2=A_MAX, max_decel_mps2=D_MAX)
    fs = engine.FusionSettings()
    counts, axles, rate, accel, speed, t = _braking_on_a_sliding_rail(True, grade=-0.2)
    true = distance(speed, rate)
    res = engine.fuse(counts, axles, rate, accel=accel, vehicle=vehicle, settings=fs)
    inputs = reference_inputs(counts, axles, rate, accel, vehicle, fs)
    ref = fuse_reference(**inputs)
    assert_agrees(res, ref, list(axles))
    without = fuse_reference(**_switched(inputs, sliding_rail_floor=False))

    # rule 5a took a0 out through the grade change, and nothing is used there: a gap
    inside = (t > 7.0) & (t < 14.0)
    assert ref.extra["sliding_rail"][inside].all()
    assert not ref.used[:, inside].any() and not np.asarray(res.used["a0"])[inside].any()
    floor = ref.extra["rail_floor"]
    np.testing.assert_array_equal(~np.isnan(floor), ref.extra["sliding_rail"])
    # the floor is a0's speed (forward observer, fixed scale), which reads low, not high
    assert np.all(floor[inside] < speed[inside] + 0.05)
    assert np.all(floor[inside] > speed[inside] - 0.3)
    # without the rule the bridge runs below a0 there; with it, at every gap sample where
    # rule 5a took a0 out, neither the reference's nor the engine's speed is below a0
    gap = ~ref.used.any(axis=0) & ~np.isnan(floor)
    assert np.min(without.speed[inside] - floor[inside]) < -0.25
    assert ref.extra["rail_floored"][inside].sum() > 2.0 * rate
    assert np.all(ref.speed[gap] >= floor[gap] - 1e-12)
    assert np.all(np.asarray(res.speed_mps)[gap] >= floor[gap] - 1e-9)
    assert np.all(ref.extra["wheel_clamped"][gap] >= floor[gap])
    # ... and the distance is nearer the truth; the bounds hold
    error_on = np.max(np.abs(np.asarray(res.distance_m) - true))
    error_off = np.max(np.abs(without.distance - true))
    assert error_on < 0.4 * error_off, (error_on, error_off)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)


def _a_free_wheel_glitches_as_the_train_brakes(free_braked: bool) -> tuple[Log, np.ndarray]:
    """25 Hz, 24 s: 20 m/s, braking at 1 m/s^2 from 3 s (eased over 2 s) to rest at about
    23 s; the driven wheels roll with the train, the free-rolling a0's reading (declared
    braked if ``free_braked``, else unbraked) dips by a sin^2 bump of 1 m/s over 1 s from
    5 s (a sensor that glitches low, railsim's ``freight-notch`` 9). An accelerometer with
    a 0.03 m/s^2 bias and 0.02 m/s^2 noise. Returns the log and the true distance."""
    rate = 25.0
    t, speed = eased_braking(rate, 24.0, 3.0, 30.0, 1.0)
    speed = np.maximum(speed, 0.0)
    n = t.size
    rng = np.random.default_rng(6)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n)
    counts, axles = {}, {}
    for i, (c, ppr, pw) in enumerate([UNPOWERED, POWERED_1, POWERED_2]):
        dip = 0.0 if pw else bump(n, round(5.0 * rate), round(1.0 * rate), 1.0)
        wheel = np.maximum(speed - dip, 0.0)
        counts[f"a{i}"] = pulse_counts(
            distance(wheel, rate), c, ppr, phase=0.37 * (i + 1) % 1, start=0
        )
        axles[f"a{i}"] = (c, ppr, 16, pw, free_braked or pw)
    log = Log(counts=counts, axles=axles, rate=rate, accel=accel, a_max=A_MAX, d_max=D_MAX)
    return log, distance(speed, rate)


def test_an_unbraked_free_wheel_read_sliding_under_braking_is_no_sliding_rail(
    engine: ModuleType,
) -> None:
    """docs/fusion.md Step 3 rule 5a (f9ca16c, reference reading 33): braking at 1 m/s^2,
    the one free-rolling axle's reading dips 1 m/s for a moment (state 2, rolling) while
    the driven wheels roll with the train. Declared unbraked, a0 has no brake to slide
    under: its slide is its sensor's glitch, rule 5a does not fire, and the driven wheels
    stand in for it (used at every sample of its slide). Read as before f9ca16c (the
    reference's ``sliding_rail_braked_only = False``) the same dip took both driven wheels
    out of U on 33 of its 55 sliding samples, a gap the accelerometer bridged; declared
    braked, the identical dip still does (a sliding rail). Measured max |D - true|: 0.099 m
    unbraked, 0.111 m read as before and braked (the bridge is short and anchored on both
    sides: the distance barely moves). The engine agrees on both logs."""
    log, true = _a_free_wheel_glitches_as_the_train_brakes(free_braked=False)
    res, ref = _compare(engine, log, smooth=True)
    inputs = _inputs_of(engine, log)
    assert inputs["braked"] == [False, True, True]
    before = fuse_reference(**_switched(inputs, sliding_rail_braked_only=False))
    # a0's dip is a slide (state 2) under the braking, and a0 is left out through it
    glitch = np.flatnonzero(ref.state[0] == SLIDE)
    assert glitch.size > 0.5 * 25 and glitch[0] > 3.5 * 25 and glitch[-1] < 7.0 * 25
    assert not ref.used[0][glitch].any()
    step = np.diff(true)  # the train brakes through it
    assert (np.diff(step)[glitch[0] - 1 : glitch[-1]] < 0).all()
    # (a) with the change rule 5a never fires: the driven wheels are used at every sample
    # of the slide, in the engine's output too
    assert not ref.extra["sliding_rail"].any()
    driven_used = ref.used[1:][:, glitch].all(axis=0)
    assert driven_used.all()
    assert np.asarray(res.used["a1"])[glitch].all() and np.asarray(res.used["a2"])[glitch].all()
    # ... read as before, the glitch took both driven wheels out of U (a gap)
    fired = before.extra["sliding_rail"]
    assert fired[glitch].sum() > 0.4 * glitch.size
    assert np.isin(np.flatnonzero(fired), glitch).all()
    assert not before.used[:, fired].any()
    # (b) the distance stays near the truth and within the bounds
    error = np.max(np.abs(ref.distance - true))
    assert error < 0.2, error
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)

    # (c) declared braked, the identical dip is read as a sliding rail: the driven wheels
    # leave U on the samples where the old reading took them out
    log_b, _ = _a_free_wheel_glitches_as_the_train_brakes(free_braked=True)
    res_b, ref_b = _compare(engine, log_b, smooth=True)
    np.testing.assert_array_equal(ref_b.state[0], ref.state[0])
    np.testing.assert_array_equal(ref_b.extra["sliding_rail"], fired)
    assert not ref_b.used[:, fired].any()
    assert not np.asarray(res_b.used["a1"])[fired].any()
    np.testing.assert_allclose(ref_b.distance, before.distance, rtol=0, atol=1e-9)


def test_the_engine_agrees_on_a_free_wheel_reading_slow_for_good(engine: ModuleType) -> None:
    """docs/fusion.md Step 3 rule 5a, the accelerometer's test (5814947, reference reading
    48): the log of ``test_a_free_wheel_reading_slow_for_good_is_no_sliding_rail_at_a_steady_speed``
    (a braked free-rolling sensor dropping 5 % of its pulses, the sound free-rolling one
    wobbling at a steady speed, a real braking with a driven wheel sliding). The engine's
    batch result agrees with the reference in every output; the rule fires only in the
    braking, in the engine's used set too (a1 used through the cruise)."""
    log, true, t, t_brake = _a_free_wheel_reads_slow_for_good()
    res, ref = _compare(engine, log, smooth=True)
    cruise = (t > 22.0) & (t < t_brake - 1.0)
    assert not ref.extra["sliding_rail"][cruise].any()
    assert np.asarray(res.used["a1"])[cruise].mean() > 0.95
    # (reading 57: 2.32 m in the smoother, 1.21 m before the at-rest rule of Step 2 rule
    # 2; its cause is not traced: the first 20 s at rest and at the start take a1 in the
    # passes, and its scale ends 1.00094 for 1.00049; docs/fusion-experiments.md, stop 38)
    assert np.max(np.abs(np.asarray(res.distance_m) - true)) < 2.5


def test_the_engine_agrees_on_driven_wheels_spinning_down_apart(engine: ModuleType) -> None:
    """docs/fusion.md Step 3 rule 5a on driven axles only (e368db6, reference reading 49):
    the log of ``test_driven_wheels_spinning_down_beside_a_sliding_one_leave_the_used_set``
    (two driven wheels spinning down from a common slip under traction, a0 faster and read
    sliding, the accelerometer never braking). The engine's batch result agrees with the
    reference in every output; the rule fires in the spin-down, in the engine's used set
    too (a1 out there)."""
    log, true, t = _driven_wheels_spin_down_apart()
    res, ref = _compare(engine, log, smooth=True)
    fired = ref.extra["sliding_rail"]
    assert fired.sum() > 30 and not fired[(t < 33.5) | (t > 36.0)].any()
    assert not np.asarray(res.used["a1"])[fired].any()
    assert np.max(np.abs(np.asarray(res.distance_m) - true)) < 10.0


@pytest.mark.parametrize(
    ("fault", "rate"),
    [("spurious", 20.0), ("spurious", 10.0), ("none", 20.0), ("drops", 20.0), ("drops", 10.0)],
    ids=["spurious-20-Hz", "spurious-10-Hz", "sound", "drops-20-Hz", "drops-10-Hz"],
)
def test_the_engine_causal_filter_agrees_on_streaming_rule_0b(engine, fault, rate):
    """docs/fusion.md, Streaming rule 0b (f9cd80e, reference reading 50): the logs of
    ``test_the_causal_filter_leaves_out_a_free_wheel_its_jitter_check_flags`` (20 Hz),
    ``test_without_streaming_rule_0b_the_faulty_free_wheel_stays_in_the_causal_filter``
    (10 Hz) and ``test_streaming_rule_0b_changes_nothing_on_a_sound_log``: the engine's
    ``fuse(smooth=False)`` agrees with the reference in every output, the faulty axle
    (a0, left out from the third judgement's next row) included, and the streamed result
    (``TrainOdometer``, row by row) equals it (the spec: "so the streamed result equals
    it"; flags exactly, floats to 1e-10 as ``test_streaming_agrees_with_the_causal_filter``).
    Reading 54 (2a7242d) adds the logs of
    ``test_the_causal_filter_leaves_out_a_free_wheel_its_jitter_check_flags_reading_less``
    and ``test_streaming_rule_0b_mends_a_free_wheel_reading_less_at_10_hz`` (a0 dropping
    10 % of its pulses): a0 is faulty there too now (it stayed under reading 50), in
    state 2 from its next row on, ``C_hi`` widened, in the engine as in the reference."""
    log, _ = _a_sensor_miscounts(fault, rate=rate, seconds=200.0)
    res, ref = _compare(engine, log, smooth=False)
    assert ref.extra.get("faulty", []) == ([0] if fault != "none" else [])
    assert list(getattr(res, "faulty", [])) == (["a0"] if fault != "none" else [])
    problems = stream_differences(stream(engine, log), res, list(log["axles"]), 1e-10)
    assert not problems, "stream != fuse(smooth=False):\n" + "\n".join(problems)


def _emergency_brake_slide():
    """50 Hz, 14 s: 12 m/s, an emergency brake at 1.3 m/s^2 from 1 s (0.4 s onset) to rest
    at about 10.2 s. Every axle, the free-rolling a0 among them, slides 0.5 m/s below the
    train from 3 s (within 0.15 s) and re-adheres over 1.5 s up to 7 s. An accelerometer
    with a 0.03 m/s^2 bias and 0.02 m/s^2 noise. Returns counts, axles, rate, accel, true
    speed."""
    from slipslide import Axle

    rate = 50.0
    t = np.arange(round(14 * rate)) / rate
    accel_true = -1.3 / (1 + np.exp(-(t - 1.0) / 0.4))
    speed = np.maximum(12.0 + np.cumsum(accel_true) / rate, 0.0)
    slide = 0.5 * _smooth_window(t, 3.0, 7.0, 0.15, 1.5)
    wheel = np.maximum(speed - slide, 0.0)
    rng = np.random.default_rng(5)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(t.size)
    counts, axles = {}, {}
    for i, (c, ppr, pw) in enumerate([UNPOWERED, POWERED_1]):
        counts[f"a{i}"] = pulse_counts(
            distance(wheel, rate), c, ppr, phase=0.37 * (i + 1) % 1, start=0
        )
        axles[f"a{i}"] = Axle(circumference_m=c, pulses_per_rev=ppr, powered=pw, name=f"a{i}")
    return counts, axles, rate, accel, speed


def test_a_bridge_takes_its_end_speeds_from_before_the_detector_lag(engine):
    """docs/fusion.md Step 3 rule 6, the anchors: under an emergency brake every axle slides
    at once, nothing rolls free to compare with, and the trusted samples right next to the
    gap are on wheels 0.30-0.32 m/s below the train (rule 5's Va: the detector's lag at the
    slide's start; Vb: the wheels still recovering); the accelerometer bridge between them
    carries that error over the 3 s gap (3.34-6.34 s). With anchor_s = 2 s the bridge's end
    speeds are the medians of 2 s of trusted samples beside the gap, carried to its ends by
    the accelerometer, most of them where the wheels still (before) or again (after) roll
    with the train. Measured max |D - true|: 0.200 m with anchor_s = 2, 1.061 m with
    anchor_s = 0 (its bounds hold too, the upper one 0.41 m above the truth at the closest
    from the gap on); the gap's worst speed error 0.079 and 0.316 m/s (an older note here
    gave 0.214 / 1.097 m and 0.086 / 0.320 m/s, from before later rules). The engine agrees
    with the reference with the rule and without it.

    Both wheels slide by the same amount (0.32-0.80 m/s below the train), which the spread
    and reach tests of Step 3 rule 6's agreeing wheels (docs/fusion.md c6fc0a6) cannot tell
    from the train; the grade test (4aaba06) can where the bridge is on the train: with
    ``anchor_s = 2`` the wheels' midrange is 0.25-0.76 m/s below the anchored bridge, beyond
    ``tol + grade_accel tau (L - tau) / L`` first at 3.44 s (on 74 of the gap's 151 samples,
    by 0.24 m/s at most), so the gap is not the agreeing wheels' and the spec's distance is
    the one without the rule (``Params.agreeing_wheels = False``), 0.200 m; its bounds hold
    both readings (d61f184: the wheels pass the spread and reach tests), each moved out by
    |apart(g1)| 1.47 m from the gap on, the final half-width 1.33 -> 2.80 m. Without the grade test
    (``Params.agreeing_grade_test = False``, the spec before 4aaba06) the gap is bridged
    within the wheels (99bae70: the accelerometer's bridge kept inside their band; here above
    it at every sample, so on the fastest wheel): 1.42 m, the gap's worst speed error
    0.69 m/s, |apart(g1)| 1.47 m. With ``anchor_s = 0`` the bridge starts and ends on the
    wheels' trusted speeds off the train, the midrange is at most 0.51 m/s below it and
    within the grade test's allowance at every sample (by 0.002 m/s at the closest): the gap
    is still bridged within the wheels, with the grade test and without it alike, 1.59 m
    (the gap's worst speed error 0.77 m/s; 1.06 m without the rule). Its bounds hold the
    bridge's reading too (51557cc: |apart(g1)| 0.61 m) and contain the truth (measured: the
    upper bound 0.48 m above it at the closest from the gap on; without the |apart| widening
    0.12 m below it). The engine agrees with the reference on all of that; the anchors are
    measured on the reference with the rule left out (``Params.agreeing_wheels = False``,
    not a setting of the spec)."""
    counts, axles, rate, accel, speed = _emergency_brake_slide()
    names = list(axles)
    true = distance(speed, rate)
    vehicle = engine.Vehicle(max_accel_mps2=A_MAX, max_decel_mps2=D_MAX)
    runs = {}
    for anchor_s in (2.0, 0.0):
        fs = engine.FusionSettings(anchor_s=anchor_s)
        inputs = reference_inputs(counts, axles, rate, accel, vehicle, fs)
        spec = fuse_reference(**inputs)
        res = engine.fuse(counts, axles, rate, accel=accel, vehicle=vehicle, settings=fs)
        assert_agrees(res, spec, names)
        assert np.all(spec.lo <= true) and np.all(true <= spec.hi), anchor_s
        runs[anchor_s] = fuse_reference(**_switched(inputs, agreeing_wheels=False))
        assert runs[anchor_s].extra["agreeing_gaps"] == []
        # without the grade test (the spec before 4aaba06) one amount of slide on every
        # wheel is bridged within the wheels' band, with either setting
        no_grade = fuse_reference(**_switched(inputs, agreeing_grade_test=False))
        assert no_grade.extra["agreeing_gaps"] == no_grade.extra["gaps"]
        if anchor_s == 2.0:
            # the grade test refuses the gap: the anchored bridge is on the train, the
            # wheels beyond what a grade explains below it; the spec's distance is the run
            # without the rule, and it mends the wheels' 1.42 m
            assert spec.extra["gaps"] and spec.extra["agreeing_gaps"] == []
            np.testing.assert_array_equal(spec.distance, runs[anchor_s].distance)
            # both readings (d61f184): the bounds gain the |apart| the rule would have had
            assert spec.extra["both_readings_gaps"] == spec.extra["gaps"]
            (g0, g1), *_ = spec.extra["gaps"]
            gap = slice(g0, g1 + 1)
            both_apart = spec.extra["both_apart"]
            np.testing.assert_allclose(both_apart[gap], no_grade.extra["apart"][gap], atol=1e-9)
            assert both_apart[g1] == pytest.approx(1.47, abs=0.005)
            after = slice(g1 + 1, None)
            widened = spec.hi[after] - runs[anchor_s].hi[after]
            np.testing.assert_allclose(widened, both_apart[g1], rtol=0, atol=1e-9)
            error = np.max(np.abs(spec.distance - true))
            error_no_grade = np.max(np.abs(no_grade.distance - true))
            assert error < 0.25 and error_no_grade > 1.3, (error, error_no_grade)
            continue
        assert spec.extra["both_readings_gaps"] == []
        # the un-anchored bridge is off the train with the wheels: the grade test passes it
        assert spec.extra["agreeing_gaps"] == spec.extra["gaps"]
        np.testing.assert_array_equal(spec.distance, no_grade.distance)
        g0, g1 = spec.extra["gaps"][0]
        bridged = spec.extra["bridge"][g0 : g1 + 1]
        assert np.all(spec.extra["band_lo"][g0 : g1 + 1] <= bridged), anchor_s
        assert np.all(bridged <= spec.extra["band_hi"][g0 : g1 + 1]), anchor_s
    ref, ref_off = runs[2.0], runs[0.0]

    # one interior gap over the slide, the same with either setting (the rule moves no
    # sample in or out of a gap); its trusted ends are on wheels off the train's speed
    assert ref.extra["gaps"] == ref_off.extra["gaps"]
    assert len(ref.extra["gaps"]) == 1
    g0, g1 = ref.extra["gaps"][0]
    assert 3.0 * rate < g0 < 4.0 * rate and 5.5 * rate < g1 < 7.0 * rate
    ka, kb = g0 - 1, g1 + 1
    assert speed[ka] - ref.speed[ka] > 0.25 and speed[kb] - ref.speed[kb] > 0.25
    gap = slice(g0, g1 + 1)
    speed_error = np.max(np.abs(ref.speed[gap] - speed[gap]))
    speed_error_off = np.max(np.abs(ref_off.speed[gap] - speed[gap]))
    assert speed_error < 0.15 < 0.25 < speed_error_off, (speed_error, speed_error_off)

    # the known distance: the anchored bridge is the better estimate, and its bounds hold
    error = np.max(np.abs(ref.distance - true))
    error_off = np.max(np.abs(ref_off.distance - true))
    assert error < 0.35 and error_off > 0.8 and error < 0.4 * error_off, (error, error_off)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)


def _braking_through_a_grade_change(
    slides: tuple[float, float, float] | None = None,
) -> tuple[Log, np.ndarray]:
    """50 Hz, 34 s: 20 m/s, braking at 0.8 m/s^2 from 3 s to 27 s (2 s eased steps, 0.8 m/s
    at the end), three axles (a0 free-rolling, a1 and a2 driven) rolling with the train.
    The accelerometer reads 0.03 m/s^2 of bias, 0.02 m/s^2 of noise and a grade the bias
    has not learnt: ``g sin(grade)`` 0.2 m/s^2 higher from 6 s to 20 s (3 s smoothstep
    ramps up and back), so the prediction brakes less than the train. ``slides``: each
    wheel's slide (m/s) over the same 6-20 s (1 s onset, 2 s recovery), instead of rolling.
    Returns the log (the engine's form, 16-bit counters) and the true distance."""
    rate = 50.0
    t, speed = eased_braking(rate, 34.0, 3.0, 27.0, 0.8)
    n = t.size
    rng = np.random.default_rng(11)
    grade = 0.2 * _smooth_window(t, 6.0, 20.0, 3.0, 3.0)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n) + grade
    counts, axles = {}, {}
    for i, (c, ppr, pw) in enumerate([UNPOWERED, POWERED_1, POWERED_2]):
        wheel = speed
        if slides is not None:
            wheel = np.maximum(speed - slides[i] * _smooth_window(t, 6.0, 20.0, 1.0, 2.0), 0.0)
        counts[f"a{i}"] = pulse_counts(
            distance(wheel, rate), c, ppr, phase=0.37 * (i + 1) % 1, start=0
        )
        axles[f"a{i}"] = (c, ppr, 16, pw, True)
    log = Log(counts=counts, axles=axles, rate=rate, accel=accel, a_max=A_MAX, d_max=D_MAX)
    return log, distance(speed, rate)


def test_agreeing_wheels_bridge_a_grade_change_under_braking(engine: ModuleType) -> None:
    """docs/fusion.md Step 3 rule 6, agreeing wheels (c6fc0a6, 99bae70): the train brakes
    while the accelerometer's ``g sin(grade)`` rises 0.2 m/s^2 and falls back; the passes'
    prediction brakes less than the wheels, every axle (the free-rolling one too) is flagged
    sliding and left out although every wheel rolls with the train, and the accelerometer
    bridge's one bias correction cannot follow the grade's rise and fall. The wheels agree
    within ``tol`` at every sample of the gap (10-20 s, the relock at ``max_coast_s``), their
    midrange reachable, and the gap is bridged within them: the accelerometer's bridge kept
    inside the band ``[lo, hi]`` of the slowest and the fastest wheel. Here the bridge is
    above the band at every sample (0.02-0.31 m/s), so the gap runs on the fastest wheel,
    whose pulses put it 0.02 m/s below to 0.08 m/s above the train (the midrange: within
    0.05 m/s). Measured (reference): max |D - true| 0.177 m with the rule (end +0.156 m;
    0.023 m at the midrange, c6fc0a6-51557cc), 2.31 m without it (``Params.agreeing_wheels``
    False; end +2.29 m); bounds hold both ways, and (51557cc) the rule's bounds also hold
    the accelerometer bridge's reading: each moves out by |apart(g1)| = 2.15 m (measured
    2.140 m, base's ``circumference_tolerance * D`` being 0.006 m smaller). The grade test
    (4aaba06) lets the gap through: the 0.2 m/s^2 grade is half of ``grade_accel``, the
    wheels' midrange at most 0.31 m/s from the bridge, never more than 0.37 of the allowance
    ``tol + grade_accel tau (L - tau) / L`` (measured; 0.31 m/s to spare at the closest, the
    gap's last sample), and the run without the test (``Params.agreeing_grade_test`` False)
    is the same. The engine agrees with the reference."""
    log, true = _braking_through_a_grade_change()
    res, ref, without = _compare_without(engine, log, True, agreeing_wheels=False)
    no_grade = reference_once(**_switched(_inputs_of(engine, log), agreeing_grade_test=False))
    np.testing.assert_array_equal(ref.distance, no_grade.distance)
    rate = log["rate"]
    # one gap inside the braking and the grade change, every axle left out and flagged
    assert len(ref.extra["gaps"]) == 1 and ref.extra["agreeing_gaps"] == ref.extra["gaps"]
    assert without.extra["gaps"] == ref.extra["gaps"] and without.extra["agreeing_gaps"] == []
    g0, g1 = ref.extra["gaps"][0]
    assert 6.0 * rate < g0 and g1 < 27.0 * rate and g1 - g0 > 5.0 * rate  # in the braking
    gap = slice(g0, g1 + 1)
    assert ref.extra["excluded"][:, gap].all()
    assert (ref.extra["pass_state"][:, gap] == SLIDE).any(axis=1).all()
    # the rule fired: on the gap its V is the accelerometer's bridge b (the gap's formula,
    # clipped at 0, before the clamps: the run without the rule's "bridge") kept inside the
    # wheels' band, V = min(max(b, lo), hi); here b is above the band throughout, so V = hi
    lo, hi = ref.extra["band_lo"][gap], ref.extra["band_hi"][gap]
    assert not np.isnan(lo).any() and not np.isnan(hi).any() and np.all(lo <= hi)
    b = np.maximum(without.extra["bridge"][gap], 0.0)
    V = ref.extra["bridge"][gap]
    np.testing.assert_allclose(V, np.minimum(np.maximum(b, lo), hi), rtol=0, atol=1e-12)
    assert np.all(b > hi), np.min(b - hi)
    # the fused speed is that V over the gap, in the engine's output as well, so within
    # [lo, hi]; but for its first samples (7 here), where the rate clamp steps it down at
    # (d_max + accel_margin) T a sample from the anchored Va, 0.15 m/s above hi at g0
    # (carried over 2 s by the accelerometer reading the grade)
    settled = slice(round(0.5 * rate), None)
    np.testing.assert_allclose(ref.speed[gap][settled], V[settled], rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.speed_mps[gap][settled], V[settled], rtol=0, atol=1e-9)
    assert np.all(lo[settled] <= ref.speed[gap][settled])
    assert np.all(ref.speed[gap][settled] <= hi[settled])
    assert np.max(np.abs(ref.speed[gap] - V)) < 0.2
    # what it mends: the accelerometer bridge over-reads through the grade's rise and fall
    error = np.max(np.abs(ref.distance - true))
    error_without = np.max(np.abs(without.distance - true))
    assert error < 0.25 and error_without > 1.5, (error, error_without)
    assert error < 0.1 * error_without, (error, error_without)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    # the bounds hold the bridge's reading too (51557cc): apart(k), b less the rule's V,
    # summed over the gap, 2.15 m at g1; each bound moves out by |apart(g1)| from the run
    # without the rule at g1 and for good from kb on (measured 2.140 m on either side:
    # base's circumference_tolerance * D is 0.006 m smaller with the rule)
    T = 1.0 / rate
    apart = np.cumsum(T * (b - V))
    np.testing.assert_allclose(ref.extra["apart"][gap], apart, rtol=0, atol=1e-9)
    assert apart[-1] > 2.0, apart[-1]
    for k in (g1, g1 + 1, -1):
        above = (ref.hi[k] - ref.distance[k]) - (without.hi[k] - without.distance[k])
        below = (ref.distance[k] - ref.lo[k]) - (without.distance[k] - without.lo[k])
        assert min(above, below) > 0.99 * abs(apart[-1]), (k, above, below, apart[-1])


def test_wheels_sliding_by_their_own_amounts_are_not_agreeing_wheels(engine: ModuleType) -> None:
    """docs/fusion.md Step 3 rule 6, agreeing wheels, the other side: the same braking
    through the grade change, every axle sliding, a0 and a1 0.5 m/s and a2 1.5 m/s below
    the train. The wheels spread beyond ``tol`` inside the gap: the rule does not fire and
    the gap is the accelerometer bridge, as with the rule left out. The engine agrees."""
    log, true = _braking_through_a_grade_change(slides=(0.5, 0.5, 1.5))
    res, ref, without = _compare_without(engine, log, True, agreeing_wheels=False)
    assert ref.extra["gaps"] and ref.extra["agreeing_gaps"] == []
    assert np.isnan(ref.extra["band_lo"]).all() and np.isnan(ref.extra["band_hi"]).all()
    np.testing.assert_array_equal(ref.distance, without.distance)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)


def _every_wheel_slides_in_phase_under_braking() -> tuple[Log, np.ndarray, np.ndarray]:
    """50 Hz, 30 s, an accelerometer, two braked free-rolling axles (a0, a1) and two driven
    ones (a2, a3): 20 m/s, braking at 0.7 m/s^2 from 3 s to 26 s (2 s eased steps; 3.9 m/s
    at the end). Every wheel is under one wheel-slide protection controller: all four slide
    together, in phase and by one amount, 1.0 m/s below the train from 8 s to 14 s (1 s
    smoothstep onset, 2 s recovery), then adhere again. The accelerometer reads the train:
    0.03 m/s^2 of bias, 0.02 m/s^2 of noise, no grade. Returns the log (the engine's form,
    16-bit counters), the true distance and the true speed."""
    rate = 50.0
    t, speed = eased_braking(rate, 30.0, 3.0, 26.0, 0.7)
    n = t.size
    rng = np.random.default_rng(23)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n)
    wheel = np.maximum(speed - 1.0 * _smooth_window(t, 8.0, 14.0, 1.0, 2.0), 0.0)
    specs = [UNPOWERED, (2.9950, 60, False), POWERED_1, POWERED_2]
    return _wheels_log([wheel] * 4, specs, rate, accel), distance(speed, rate), speed


def test_wheels_sliding_together_in_phase_are_no_grade_the_bias_has_not_learnt(
    engine: ModuleType,
) -> None:
    """docs/fusion.md Step 3 rule 6, agreeing wheels, the grade test (4aaba06): every wheel,
    the free-rolling ones too, slides by one amount under one wheel-slide protection
    controller while the accelerometer reads the train. The wheels agree within ``tol`` at
    every sample of the gap (7.30-13.04 s, 288 samples, every axle left out and flagged
    sliding) and their midrange is reachable from its ends, so the spread and reach tests
    cannot tell them from the train; but the anchored accelerometer bridge stays within
    0.02 m/s of the train, and the midrange falls up to 1.49 m/s below it (the band up to
    1.47 m/s below the train: the observers lag the 1 s onset, up to 0.47 m/s below the
    wheels' own speed), beyond ``tol + grade_accel tau (L - tau) / L`` first at 8.92 s (on
    146 of the 288 samples, by 0.48 m/s at most). Measured (reference): with the grade test
    the gap stays on the accelerometer's bridge, the same distance as with the rule left
    out (``Params.agreeing_wheels`` False), max |D - true| 0.164 m (end -0.149 m), the
    gap's worst speed error 0.035 m/s, and its bounds hold both readings (d61f184: the
    wheels pass the spread and reach tests), each moved out by the |apart(g1)| 4.32 m the
    rule would have had from the gap on, the final half-width 4.95 -> 9.27 m; without it (``Params.agreeing_grade_test`` False, the spec
    before 4aaba06) the gap is bridged within the wheels, the distance short by the slide
    (4.5 m of it): max |D - true| 4.31 m (end -4.30 m), the gap's worst speed error 1.43
    m/s, |apart(g1)| 4.32 m. The bounds hold both ways. The engine agrees with the
    reference."""
    log, true, speed = _every_wheel_slides_in_phase_under_braking()
    res, ref, no_grade = _compare_without(engine, log, True, agreeing_grade_test=False)
    rate = log["rate"]
    # one gap inside the braking over the slide, every axle left out and flagged sliding
    assert len(ref.extra["gaps"]) == 1 and no_grade.extra["gaps"] == ref.extra["gaps"]
    g0, g1 = ref.extra["gaps"][0]
    assert 7.0 * rate < g0 < 9.0 * rate and 12.0 * rate < g1 < 14.0 * rate
    gap = slice(g0, g1 + 1)
    assert ref.extra["excluded"][:, gap].all()
    assert (ref.extra["pass_state"][:, gap] == SLIDE).any(axis=1).all()
    # without the grade test the wheels pass the spread and reach tests: bridged within them
    assert no_grade.extra["agreeing_gaps"] == no_grade.extra["gaps"]
    lo, hi = no_grade.extra["band_lo"][gap], no_grade.extra["band_hi"][gap]
    assert np.max(speed[gap] - hi) > 0.9
    # with it the gap is refused: the accelerometer's bridge, as with the rule left out
    assert ref.extra["agreeing_gaps"] == []
    assert np.isnan(ref.extra["band_lo"]).all() and np.isnan(ref.extra["apart"]).all()
    inputs = _inputs_of(engine, log)
    without = reference_once(**_switched(inputs, agreeing_wheels=False))
    np.testing.assert_array_equal(ref.distance, without.distance)
    # both readings (d61f184): the bounds gain the |apart| the rule would have had
    assert ref.extra["both_readings_gaps"] == ref.extra["gaps"]
    both_apart = ref.extra["both_apart"]
    np.testing.assert_allclose(both_apart[gap], no_grade.extra["apart"][gap], rtol=0, atol=1e-9)
    assert both_apart[g1] == pytest.approx(4.32, abs=0.005)
    after = slice(g1 + 1, None)
    widened = ref.hi[after] - without.hi[after]
    np.testing.assert_allclose(widened, both_apart[g1], rtol=0, atol=1e-9)
    # the midrange is beyond the grade's allowance of the bridge (the rule's clipped b)
    p, T = inputs["p"], 1.0 / rate
    b = np.maximum(without.extra["bridge"][gap], 0.0)
    assert np.max(np.abs(b - speed[gap])) < 0.05
    tol = p.speed_gate + p.speed_gate_ratio * lo + min(inputs["q"]) / p.speed_gate_pulse_s
    tau = (np.arange(g0, g1 + 1) - (g0 - 1)) * T
    L = (g1 - g0 + 2) * T
    excess = np.abs((lo + hi) / 2 - b) - (tol + p.grade_accel * tau * (L - tau) / L)
    assert np.max(excess) > 0.3, np.max(excess)
    # what it mends: the distance short by the slide
    error = np.max(np.abs(ref.distance - true))
    error_no_grade = np.max(np.abs(no_grade.distance - true))
    assert error < 0.25 and error_no_grade > 3.5, (error, error_no_grade)
    assert no_grade.distance[-1] - true[-1] < -3.5 < -0.25 < ref.distance[-1] - true[-1]
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    assert np.all(no_grade.lo <= true) and np.all(true <= no_grade.hi)


def _bursting_driven_wheels(
    profile: list[tuple[float, float]],
    amplitudes: tuple[float, float],
    first_s: float,
    last_s: float,
    every_s: float,
    accel: bool,
) -> tuple[Log, np.ndarray, np.ndarray]:
    """50 Hz, two driven axles (a0, a1), no free-rolling axle: the train's speed from
    ``profile`` (:func:`speed_profile`); both wheels slip in 1 s bursts, sin^2 bumps of
    ``amplitudes`` (a0, a1) every ``every_s`` from ``first_s`` (a1 0.3 s later) to
    ``last_s``, and roll with the train between them. With ``accel`` an accelerometer
    reads the train's acceleration, 0.03 m/s^2 of bias, 0.02 m/s^2 of noise and a grade
    the bias has not learnt, ``g sin(grade)`` 0.25 m/s^2 higher from 10 s to 22 s (2 s
    smoothstep ramps); else there is none. Returns the log (the engine's form, 16-bit
    counters), the true distance and the true speed."""
    rate = 50.0
    speed = speed_profile(profile, rate=rate)
    n = speed.size
    f = None
    if accel:
        t = np.arange(n) / rate
        rng = np.random.default_rng(5)
        grade = 0.25 * _smooth_window(t, 10.0, 22.0, 2.0, 2.0)
        f = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n) + grade
    wheels = []
    for i, amplitude in enumerate(amplitudes):
        wheel = speed.copy()
        for start in np.arange(first_s, last_s, every_s) + 0.3 * i:
            wheel += bump(n, round(start * rate), round(1.0 * rate), amplitude)
        wheels.append(wheel)
    return _wheels_log(wheels, [POWERED_1, POWERED_2], rate, f), distance(speed, rate), speed


def _driven_wheels_slip_in_bursts_as_the_train_accelerates() -> tuple[Log, np.ndarray, np.ndarray]:
    """50 Hz, 56 s, two driven axles (a0, a1) and an accelerometer, no free-rolling axle:
    from rest, 0.5 m/s^2 from 2 s to 42 s (2 s eased steps), then a cruise at 20 m/s. Both
    wheels slip in short bursts, sin^2 bumps of 2.0 m/s (a0) and 2.5 m/s (a1) over 1 s,
    every 4 s from 6 s (a1 0.3 s later) to 34 s, and roll with the train between them.
    The accelerometer reads 0.03 m/s^2 of bias, 0.02 m/s^2 of noise and a grade the bias
    has not learnt: ``g sin(grade)`` 0.25 m/s^2 higher from 10 s to 22 s (2 s smoothstep
    ramps). Returns the log (the engine's form, 16-bit counters), the true distance and
    the true speed."""
    profile = [(2.0, 0.0), (40.0, 0.5), (14.0, 0.0)]
    return _bursting_driven_wheels(profile, (2.0, 2.5), 6.0, 34.0, 4.0, accel=True)


def test_driven_wheels_under_traction_cap_the_accelerometer_bridge(engine: ModuleType) -> None:
    """docs/fusion.md Step 3 rule 6, driven wheels under traction (9532108, reference
    reading 34): the train accelerates on two driven axles, both wheels slip in short
    bursts, and every axle is left out for one gap of 36.2 s (5.02-41.16 s, three islands
    joined); the accelerometer's bridge, its bias off as the grade rises and falls inside
    the gap, runs up to 1.38 m/s above the train, and so above both wheels between the
    bursts. Where the bridge rises (here at every sample of the gap), it is capped at the
    faster wheel's counted mean speed over the second around the sample plus one pulse,
    which between the bursts is the train's (0.03 m/s below it at most, on 2 samples just
    before the gap's end, where the window is cut short). Measured (reference): the cap lowers the speed on 1143
    of the gap's 1808 samples; max |D - true| 5.29 m with the rule (end 5.28 m over), 18.54
    m without it (``Params.traction_cap`` False, as the spec read before 9532108; end 18.53
    m over). In the bursts from 14 s on the cap is the slipping wheel's and the speed stays
    0.15-1.29 m/s above the train (1.38 m/s without the rule); before the grade's rise the
    bridge runs up to 0.36 m/s below the train, which no cap mends. Bounds hold both ways. The engine agrees with the reference (with the rule left
    out of the reference, it does not: ``traction_capped`` is then empty and the engine's
    speed parts from it in the gap)."""
    log, true, speed = _driven_wheels_slip_in_bursts_as_the_train_accelerates()
    res, ref, without = _compare_without(engine, log, True, traction_cap=False)
    rate = log["rate"]
    # one interior gap over the bursts, inside the acceleration, every axle left out
    assert len(ref.extra["gaps"]) == 1 and ref.extra["islands"]
    assert without.extra["gaps"] == ref.extra["gaps"]
    g0, g1 = ref.extra["gaps"][0]
    assert 0 < g0 < 6.5 * rate and 34.0 * rate < g1 < 42.0 * rate
    gap = slice(g0, g1 + 1)
    assert ref.extra["excluded"][:, gap].all()
    # the rule fired on that gap (and only with it on), lowering the speed on many samples
    assert ref.extra["traction_gaps"] == ref.extra["gaps"]
    _assert_capped_under_the_wheels(ref, without, g0, g1, speed, share=0.4)
    # the bridge without it runs well above the train
    assert np.max(without.speed[gap] - speed[gap]) > 1.0
    # what it mends: the distance the bridge over-reads
    _assert_mended(res, ref, without, true, within=7.0, beyond=15.0, ratio=0.4)


def _assert_capped_under_the_wheels(
    ref: Output, without: Output, g0: int, g1: int, speed: np.ndarray, share: float
) -> None:
    """The driven wheels' cap (Step 3 rule 6) lowered the speed on more than ``share`` of
    the gap ``g0 .. g1`` and nowhere else, only with the rule on; where it did, the cap is
    below the every-axle rules' speed and an upper bound of the train's (up to the window's
    lag at a gap's end); a cap only lowers the speed, and nothing before the gap moves."""
    assert without.extra["traction_gaps"] == [] and not without.extra["traction_capped"].any()
    capped = ref.extra["traction_capped"]
    assert capped[g0 : g1 + 1].sum() > share * (g1 - g0 + 1), capped.sum()
    assert not capped[:g0].any() and not capped[g1 + 1 :].any()
    cap = ref.extra["traction_cap"]
    k = np.flatnonzero(capped)
    assert np.all(cap[k] < ref.extra["wheel_clamped"][k])
    assert np.nanmin(cap - speed) > -0.1, np.nanmin(cap - speed)
    assert np.all(ref.speed <= without.speed + 1e-12)
    np.testing.assert_array_equal(ref.distance[:g0], without.distance[:g0])


def _assert_mended(
    res: Any, ref: Output, without: Output, true: np.ndarray, within: float, beyond: float,
    ratio: float,
) -> None:  # fmt: skip
    """The max |D - true| with a rule below ``within`` m and ``ratio`` of the one without
    it, which is beyond ``beyond`` m; the bounds (the reference's both ways, the engine's
    ``res``) hold the truth."""
    error = np.max(np.abs(ref.distance - true))
    error_without = np.max(np.abs(without.distance - true))
    assert error < within and error_without > beyond, (error, error_without)
    assert error < ratio * error_without, (error, error_without)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    assert np.all(without.lo <= true) and np.all(true <= without.hi)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)


def _driven_wheels_slip_in_bursts_without_an_accelerometer() -> tuple[Log, np.ndarray, np.ndarray]:
    """50 Hz, 42 s, two driven axles (a0, a1), no free-rolling axle and no accelerometer:
    from rest, 0.5 m/s^2 from 2 s to 32 s (2 s eased steps), then a cruise at 15 m/s. Both
    wheels slip in short bursts, sin^2 bumps of 2.0 m/s (a0) and 2.5 m/s (a1) over 1 s,
    every 3 s from 4 s (a1 0.3 s later) to 24 s, and roll with the train between them.
    Returns the log (the engine's form, 16-bit counters), the true distance and the true
    speed."""
    profile = [(2.0, 0.0), (30.0, 0.5), (10.0, 0.0)]
    return _bursting_driven_wheels(profile, (2.0, 2.5), 4.0, 24.0, 3.0, accel=False)


def test_driven_wheels_under_traction_cap_the_hermite_bridge(engine: ModuleType) -> None:
    """docs/fusion.md Step 3 rule 6, driven wheels under traction without an accelerometer
    (fdd34b8, reference reading 35): the train accelerates on two driven axles, both wheels
    slip in short bursts, and every axle is left out for one interior gap of 20.4 s
    (3.88-24.30 s; without an accelerometer there are no islands to join). The wheels
    beside the gap give the cubic Hermite its end accelerations: 0.60 m/s^2 at its start
    (a wheel beginning to slip), -1.46 m/s^2 at its end (the observers still ringing after
    the last burst), so between 0.96 and 10.15 m/s it bulges up to 5.37 m/s above the
    train, and so above both wheels between the bursts. Where the Hermite rises (to its
    crest at 19.5 s), it is capped at the faster wheel's counted mean speed over the second
    around the sample plus one pulse, which between the bursts is the train's. Measured
    (reference): the cap lowers the speed on 698 of the gap's 1022 samples (5.44-19.38 s);
    max |D - true| 12.78 m with the rule (end 11.21 m over), 59.72 m without it
    (``Params.traction_cap`` False, as the spec read before fdd34b8; end 58.15 m over).
    What is left is the Hermite's fall after its crest, which the rule does not cap (there
    the rate clamp lets the speed climb back to it, up to 2.98 m/s above the train; 5.37
    m/s without the rule). A second, short gap (24.46-26.46 s) is tested and not capped.
    Bounds hold both ways. The engine agrees with the reference (with the rule left out of
    the reference, it does not)."""
    log, true, speed = _driven_wheels_slip_in_bursts_without_an_accelerometer()
    res, ref, without = _compare_without(engine, log, True, traction_cap=False)
    rate = log["rate"]
    # one long interior gap over the bursts, inside the acceleration, every axle left out
    gaps = ref.extra["gaps"]
    assert without.extra["gaps"] == gaps and not ref.extra["islands"]
    g0, g1 = gaps[0]
    assert 3.0 * rate < g0 < 4.5 * rate and 23.0 * rate < g1 < 25.0 * rate, gaps
    assert all(g1 < h0 and h1 < 28.0 * rate for h0, h1 in gaps[1:]), gaps
    gap = slice(g0, g1 + 1)
    assert ref.extra["excluded"][:, gap].all()
    assert ref.extra["braking_gaps"] == []
    # the Hermite's end accelerations bulge it well above the train
    assert ref.accel[g0 - 1] > 0.3 and ref.accel[g1 + 1] < -1.0
    assert np.max(ref.extra["bridge"][gap] - speed[gap]) > 4.0
    # the rule was tested on every interior gap (and only with it on), and lowered the
    # speed on many samples of the long one, where the Hermite rises
    assert ref.extra["traction_gaps"] == gaps
    _assert_capped_under_the_wheels(ref, without, g0, g1, speed, share=0.5)
    # what it mends: the distance the Hermite's bulge over-reads
    _assert_mended(res, ref, without, true, within=15.0, beyond=50.0, ratio=0.3)


def _driven_wheels_slip_from_a_standstill(accel: bool) -> tuple[Log, np.ndarray, np.ndarray]:
    """50 Hz, 56 s, two driven axles (a0, a1), no free-rolling axle: the train stands 2 s,
    accelerates at 0.5 m/s^2 for 40 s (2 s eased steps), then cruises at 20 m/s. Both
    wheels slip in short bursts, sin^2 bumps of 1.0 m/s (a0) and 1.2 m/s (a1) over 1 s,
    every 3 s from 6 s (a1 0.3 s later) to 34 s, and roll with the train between them.
    With ``accel`` an accelerometer reads the train's acceleration, 0.03 m/s^2 of bias,
    0.02 m/s^2 of noise and 0.25 m/s^2 more from 10 s to 22 s (2 s smoothstep ramps);
    else none. Returns the log (the engine's form, 16-bit counters), the true distance and
    the true speed."""
    profile = [(2.0, 0.0), (40.0, 0.5), (14.0, 0.0)]
    return _bursting_driven_wheels(profile, (1.0, 1.2), 6.0, 34.0, 3.0, accel=accel)


def test_a_start_gap_of_a_train_at_rest_is_bridged_from_the_standstill(engine: ModuleType) -> None:
    """docs/fusion.md Step 3 rule 6, a gap at the start of a log whose train stood there
    (80fa05e, reference reading 36): the train stands 2 s, then accelerates on two driven
    axles whose wheels slip in 1 s bursts every 3 s through 28 s. The passes leave every
    axle out from the first sample on, and the log's one gap runs from sample 0 to 43.80 s
    (two islands joined). The old extrapolation from the gap's end, ``Vb - Ab (kb - k) T``,
    put the standing train at 24.71 m/s. Every axle's start rule said at rest, so the gap
    is an interior one from a standstill at ``ka = -1`` (``Va = Aa = 0``): the
    accelerometer's bridge from rest to the gap's end, under the driven wheels' traction
    cap (which lowers it on 1237 samples); the speed is 0 through the first second and
    within 0.07 m/s of the train's through the first two. Measured (reference): max
    |D - true| 3.30 m with the rule (end 3.29 m over, the speed at most 0.67 m/s off),
    532.03 m without it
    (``Params.rest_start_gap`` False, as the spec read before 80fa05e; end 532.03 m over,
    the truth outside the bounds). The engine agrees with the reference. The same log
    without its accelerometer has no start gap (the first of its six gaps begins at
    3.76 s, the passes keeping the wheels until the first burst): the rule does not run
    there, 6.03 m max either way, the engine agreeing."""
    log, true, speed = _driven_wheels_slip_from_a_standstill(accel=True)
    res, ref, without = _compare_without(engine, log, True, rest_start_gap=False)
    rate = log["rate"]
    # one gap from the log's first sample, far into the acceleration, every axle left out
    gaps = ref.extra["gaps"]
    assert len(gaps) == 1 and without.extra["gaps"] == gaps, gaps
    g0, g1 = gaps[0]
    assert g0 == 0 and 40.0 * rate < g1 < 46.0 * rate, gaps
    assert ref.extra["excluded"][:, : g1 + 1].all()
    # the rule ran on it (and only with it on), the traction cap too
    assert ref.extra["rest_start_gaps"] == gaps and without.extra["rest_start_gaps"] == []
    assert ref.extra["traction_gaps"] == gaps and without.extra["traction_gaps"] == []
    # the standing train stands: from rest, not at the extrapolation's 24.7 m/s
    first = slice(0, round(2.0 * rate))
    assert np.max(ref.speed[: round(rate)]) < 0.05 and np.max(res.speed_mps[: round(rate)]) < 0.05
    assert np.max(np.abs(ref.speed[first] - speed[first])) < 0.1
    assert np.min(without.speed[first]) > 20.0
    assert np.max(np.abs(ref.speed - speed)) < 1.0
    # what it mends: the distance the extrapolation over-reads, and the bounds
    error = np.max(np.abs(ref.distance - true))
    error_without = np.max(np.abs(without.distance - true))
    assert error < 5.0 and error_without > 400.0, (error, error_without)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    assert not (np.all(without.lo <= true) and np.all(true <= without.hi))
    # without the accelerometer the wheels are kept until the first burst: no start gap
    log, true, _ = _driven_wheels_slip_from_a_standstill(accel=False)
    res, ref = _compare(engine, log, smooth=True)
    assert ref.extra["gaps"][0][0] > 3.0 * rate and ref.extra["rest_start_gaps"] == []
    error = np.max(np.abs(ref.distance - true))
    assert error < 8.0, error
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)


def _driven_wheels_spin_from_a_standstill() -> tuple[Log, np.ndarray, np.ndarray]:
    """50 Hz, 28 s, two driven axles (a0, a1), no free-rolling axle and no accelerometer:
    the train stands 2 s, accelerates at 0.5 m/s^2 for 20 s (2 s eased steps), then
    cruises at 10 m/s. Both wheels spin in 1 s bursts, sin^2 bumps of 2.0 m/s (a0) and
    2.4 m/s (a1), every 1.5 s from 0.1 s (a1 0.3 s later) to 14 s, the first ones while the
    train still stands. Returns the log (the engine's form, 16-bit counters), the true
    distance and the true speed."""
    profile = [(2.0, 0.0), (20.0, 0.5), (6.0, 0.0)]
    return _bursting_driven_wheels(profile, (2.0, 2.4), 0.1, 14.0, 1.5, accel=False)


def test_a_start_gap_of_a_train_at_rest_without_an_accelerometer_is_a_hermite(
    engine: ModuleType,
) -> None:
    """docs/fusion.md Step 3 rule 6, a gap at the start of a log whose train stood there,
    without an accelerometer (80fa05e, reference reading 36): the driven wheels spin from
    0.1 s while the train still stands, every axle is left out from the first sample to
    15.92 s, and the start rule said at rest. The gap is bridged by the cubic Hermite from
    the standstill (``Va = Aa = 0`` at ``ka = -1``) to the gap's end, under the driven
    wheels' traction cap (which lowers it on 208 samples). The old extrapolation from the
    gap's end took its end acceleration, -1.34 m/s^2 (the observers ringing after the last
    burst), back to a standing train at 27.42 m/s. Measured (reference): max |D - true|
    3.93 m with the rule (end 2.82 m over; at most 0.15 m/s through the first second),
    213.15 m without it (``Params.rest_start_gap`` False; end 212.05 m over, the truth
    outside the bounds). The engine agrees with the reference."""
    log, true, _ = _driven_wheels_spin_from_a_standstill()
    res, ref, without = _compare_without(engine, log, True, rest_start_gap=False)
    rate = log["rate"]
    gaps = ref.extra["gaps"]
    assert without.extra["gaps"] == gaps and gaps[0][0] == 0 and gaps[0][1] > 14.0 * rate
    assert ref.extra["rest_start_gaps"] == gaps[:1] and without.extra["rest_start_gaps"] == []
    assert ref.extra["traction_capped"][: gaps[0][1] + 1].any()
    assert np.max(ref.speed[: round(rate)]) < 0.3 and np.min(without.speed[: round(rate)]) > 20.0
    error = np.max(np.abs(ref.distance - true))
    error_without = np.max(np.abs(without.distance - true))
    assert error < 6.0 and error_without > 150.0, (error, error_without)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    assert not (np.all(without.lo <= true) and np.all(true <= without.hi))


def _free_common_modes(ref: Output) -> dict[str, int]:
    """How often Step 2 rule 2's free-rolling common mode fired, per pass (the causal
    filter alone: ``causal``; the smoother: ``f1``, ``f2``, ``backward``)."""
    if "f1" not in ref.extra:
        return {"causal": ref.extra["free_common_modes"]}
    return {name: ref.extra[name].extra["free_common_modes"] for name in ("f1", "f2", "backward")}


def _four_axles_cruising(
    rate: float,
    seed: int,
    wheel: Any,
    accel_extra: Any = None,
    counts_of: Any = None,
) -> tuple[Log, np.ndarray]:
    """50 Hz, 24 s: from rest, 0.8 m/s^2 from 2 s to 12 s (2 s eased steps), then a cruise
    at 8 m/s, on two free-rolling axles and two driven ones (60 pulses per revolution,
    16-bit counters). ``wheel(i, pw, speed, n)`` gives axle ``i``'s wheel speed,
    ``accel_extra(t)`` what the accelerometer reads beyond the truth, 0.03 m/s^2 of bias
    and 0.02 m/s^2 of noise, ``counts_of(i, pw, counts)`` may rewrite a counter. Returns
    the log and the true distance."""
    speed = speed_profile([(2.0, 0.0), (10.0, 0.8), (12.0, 0.0)], rate=rate)
    n = speed.size
    t = np.arange(n) / rate
    rng = np.random.default_rng(seed)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n)
    if accel_extra is not None:
        accel = accel + accel_extra(t)
    counts, axles = {}, {}
    for i, (c, ppr, pw) in enumerate([UNPOWERED, (2.9950, 60, False), POWERED_1, POWERED_2]):
        rolled = distance(wheel(i, pw, speed, n), rate)
        cnt = pulse_counts(rolled, c, ppr, phase=0.37 * (i + 1) % 1, start=0)
        counts[f"a{i}"] = cnt if counts_of is None else counts_of(i, pw, cnt)
        axles[f"a{i}"] = (c, ppr, 16, pw, True)
    log = Log(counts=counts, axles=axles, rate=rate, accel=accel, a_max=A_MAX, d_max=D_MAX)
    return log, distance(speed, rate)


def _driven_wheels_slip_as_the_grade_changes() -> tuple[Log, np.ndarray]:
    """The four-axle cruise; from 13 s the accelerometer reads 0.4 m/s^2 more (a grade
    change the bias has not learnt, not braking), and both driven wheels slip through it,
    sin^2 bumps of 4.0 and 4.5 m/s over 9 s from 12.5 s; the free-rolling wheels roll
    with the train."""
    rate = 50.0

    def wheel(i: int, pw: bool, speed: np.ndarray, n: int) -> np.ndarray:
        slip = bump(n, round(12.5 * rate), round(9.0 * rate), 3.0 + 0.5 * i) if pw else 0.0
        return speed + slip

    return _four_axles_cruising(rate, 3, wheel, accel_extra=lambda t: 0.4 * (t >= 13.0))


@SMOOTH_AND_CAUSAL
def test_free_rolling_wheels_below_a_lagging_prediction_take_it_while_driven_ones_slip(
    engine: ModuleType, smooth: bool
) -> None:
    """docs/fusion.md Step 2 rule 2, the free-rolling common mode (reference reading 32):
    with an accelerometer and two free-rolling axles, the prediction integrates a grade
    change the bias lags and runs above the train while both driven wheels slip; the
    every-axle test cannot fire (the driven wheels are above the prediction), but both
    free-rolling wheels below it together, within two gates, while it does not brake,
    say it is high. Measured (reference): max |D - true| 0.015 m with the rule in both
    modes (it fires on 3 samples of the causal filter, 5 of F1 and of F2); without it
    (``free_common_mode=False``) the free wheels are left out on 688 axle-samples (679
    smoothed), the causal filter coasts 3.94 m over (9.36 m with its relock forced at 10 s,
    ``max_coast_s`` before 4a15340), the smoother 0.59 m. The causal bounds then hold the
    truth only by Step 2 rule 6's ``o_c`` (19afc37: the coast starts from a tracker ahead
    of the wheels): with ``o_c`` forced to 0 as well (``coast_offset=False``) the truth is
    outside them on 29.2 % of the samples. The engine agrees with the reference (and
    streams as ``fuse(smooth=False)``). These figures are with Step 2 rule 5's lag term
    off (``bias_track_s = 0``, as the spec read before 36647b0); with it (the default) the
    bias learns the grade faster and the rule fires on 1 sample of the causal filter, the
    distance as close (0.015 m)."""
    log, true = _driven_wheels_slip_as_the_grade_changes()
    # the default (the lag term in): the engine agrees, the distance as close
    res, ref = _compare(engine, log, smooth)
    assert np.max(np.abs(ref.distance - true)) < UNPOWERED[0] / UNPOWERED[1]
    assert sum(_free_common_modes(ref).values()) >= 1
    log = _untracked(log)
    res, ref, without = _compare_without(engine, log, smooth, free_common_mode=False)
    fired = _free_common_modes(ref)
    assert sum(fired.values()) >= 3, fired
    assert sum(_free_common_modes(without).values()) == 0
    if not smooth:
        assert ref.extra["common_modes"] == 0  # the every-axle test never fires here
        _streaming_agrees(engine, log)
    # with the rule the free-rolling wheels stay adhered and used throughout
    assert not (ref.state[:2] != ADHERED).any()
    assert ref.used[:2].all()
    pulse = UNPOWERED[0] / UNPOWERED[1]
    error = np.max(np.abs(ref.distance - true))
    assert error < pulse, error
    assert np.max(np.abs(res.distance_m - true)) < pulse
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    # without it they fall a gate below the prediction and are left out
    assert (without.state[:2] != ADHERED).sum() > 500
    assert not without.used[:2].all(axis=0).all()
    assert np.max(np.abs(without.distance - true)) > 0.5
    if not smooth:
        assert np.max(np.abs(without.distance - true)) > 3.0
        assert np.all(without.lo <= true) and np.all(true <= without.hi)  # by o_c alone
        inputs = _inputs_of(engine, log)
        neither = reference_once(
            **_switched(inputs, free_common_mode=False, coast_offset=False), smooth=False
        )
        assert not (np.all(neither.lo <= true) and np.all(true <= neither.hi))


def _one_free_wheel_dips() -> tuple[Log, np.ndarray]:
    """50 Hz, 24 s, the four-axle cruise's speed on one free-rolling axle and two driven
    ones (no grade): the free-rolling wheel's reading dips by a sin^2 bump of 1 m/s over
    3 s from 14 s (a sensor that glitches low); the driven wheels roll with the train."""
    rate = 50.0
    speed = speed_profile([(2.0, 0.0), (10.0, 0.8), (12.0, 0.0)], rate=rate)
    n = speed.size
    rng = np.random.default_rng(4)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n)
    specs = [UNPOWERED, POWERED_1, POWERED_2]
    dip = bump(n, round(14 * rate), round(3 * rate), 1.0)
    wheels = [speed if pw else speed - dip for _, _, pw in specs]
    return _wheels_log(wheels, specs, rate, accel), distance(speed, rate)


@SMOOTH_AND_CAUSAL
def test_one_free_rolling_wheel_reading_low_is_not_a_free_rolling_common_mode(
    engine: ModuleType, smooth: bool
) -> None:
    """docs/fusion.md Step 2 rule 2, the free-rolling common mode takes two or more
    free-rolling axles: the only one, reading low, glitches alone. It is left out
    through its dip and the distance follows the driven wheels. Measured (reference): the
    rule never fires in any pass, max |D - true| 0.18 m causal, 0.03 m smoothed; a
    reference that allowed one free-rolling axle followed the dip (it fired once in every
    pass, 1.55 m causal with the truth outside the bounds). The engine agrees."""
    log, true = _one_free_wheel_dips()
    res, ref = _compare(engine, log, smooth=smooth)
    assert sum(_free_common_modes(ref).values()) == 0
    dip = slice(round(14.5 * 50), round(16.5 * 50))
    assert (ref.state[0][dip] != ADHERED).any()  # the dip is not followed: left out
    assert not ref.used[0][dip].all()
    error = np.max(np.abs(ref.distance - true))
    assert error < 0.5, error
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)


def _the_free_rolling_bogie_stops_counting() -> tuple[Log, np.ndarray]:
    """The four-axle cruise, no grade; from 14 s (at 8 m/s) both free-rolling counters
    freeze (the bogie's sensors dead) while the train runs on and the driven wheels roll
    with it."""
    rate = 50.0
    k0 = round(14.0 * rate)

    def counts_of(i: int, pw: bool, cnt: np.ndarray) -> np.ndarray:
        if not pw:
            cnt = cnt.copy()
            cnt[k0:] = cnt[k0]
        return cnt

    return _four_axles_cruising(rate, 6, lambda i, pw, speed, n: speed, counts_of=counts_of)


@SMOOTH_AND_CAUSAL
def test_a_free_rolling_bogie_whose_sensors_stop_does_not_take_the_prediction_down(
    engine: ModuleType, smooth: bool
) -> None:
    """docs/fusion.md Step 2 rule 2, the free-rolling common mode's depth test (every
    free-rolling ``e_i >= -2 gate_i``): both free-rolling counters freeze at 8 m/s, their
    observers drop through the two gates, and the prediction is not taken down with them
    (a grade the bias lags moves it off the wheels a little at a time). The free-rolling
    axles are left out, the driven ones stand in. Measured (reference): the rule never
    fires in the causal filter (once in B), max |D - true| 0.08 m causal, 0.02 m
    smoothed; a reference without the depth test fired once in every pass and read 58 m
    off causal (the truth outside the bounds), 0.47 m smoothed. The engine agrees."""
    log, true = _the_free_rolling_bogie_stops_counting()
    res, ref = _compare(engine, log, smooth=smooth)
    fired = _free_common_modes(ref)
    if not smooth:
        assert fired == {"causal": 0}
        _streaming_agrees(engine, log)
    else:
        assert fired["f1"] == fired["f2"] == 0, fired
    after = slice(round(16.0 * 50), None)
    assert not ref.used[:2][:, after].any()  # left out once they stop
    assert ref.used[2:][:, after].all(axis=0).all()  # the driven wheels stand in
    error = np.max(np.abs(ref.distance - true))
    assert error < 0.25, error
    assert np.max(np.abs(res.distance_m - true)) < 0.25
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)


def _free_wheels_slide_in_turns_under_braking_after_a_grade_change() -> tuple[Log, np.ndarray]:
    """50 Hz, about 40 s, an accelerometer and two braked free-rolling axles: 18 m/s,
    braking at 0.8 m/s^2 from 14 s to rest at about 37 s (2 s eased steps). The
    accelerometer reads 0.03 m/s^2 of bias, 0.02 m/s^2 of noise and, from 12 s (a 1 s
    ramp), 0.25 m/s^2 less braking than the train: a grade change the bias has not learnt,
    so the tracker runs ahead of the wheels. Every 4 s from 16 s both wheels slide, in
    turns: a0 by a sin^2 bump of 1.5 m/s over 2 s, a1 0.6 s later by 3.0 m/s over 3 s
    (their spread beyond a gate: rule 6's agreeing axles do not open the bounds). Returns
    the log (the engine's form, 16-bit counters) and the true distance."""
    rate = 50.0
    t, speed = eased_braking(rate, 40.5, 14.0, 100.0, 0.8)
    speed = np.maximum(speed - 2.0, 0.0)  # from 18 m/s
    n = t.size
    rng = np.random.default_rng(5)
    grade = 0.25 * _smooth_window(t, 12.0, t[-1] + 10.0, 1.0, 1.0)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n) + grade
    slide_a0, slide_a1 = np.zeros(n), np.zeros(n)
    for t0 in (16.0, 20.0, 24.0, 28.0):
        slide_a0 += bump(n, round(t0 * rate), round(2.0 * rate), 1.5)
        slide_a1 += bump(n, round((t0 + 0.6) * rate), round(3.0 * rate), 3.0)
    wheels = [np.maximum(speed - slide_a0, 0.0), np.maximum(speed - slide_a1, 0.0)]
    specs = [UNPOWERED, (2.9950, 60, False)]
    return _wheels_log(wheels, specs, rate, accel), distance(speed, rate)


def test_a_coast_from_a_tracker_ahead_of_the_wheels_opens_the_bounds_by_its_offset(
    engine: ModuleType,
) -> None:
    """docs/fusion.md Step 2 rule 6 (19afc37, reference reading 37): a coast starts from the
    tracker, and the bounds open by its offset from the last trusted speed,
    ``o_c = |P(k-1) - V(k-1)|``, in ``coast_width``'s speed term. Both free-rolling wheels
    slide in turns under braking after a grade change the bias has not learnt; each coast
    begins 0.25-0.5 m/s above the last trusted speed and the streamed distance ends 18.8 m
    over (18.7 m before rule 2b's relock bound of 563de1f). Measured (reference, causal): the truth
    outside the bounds on 0 % of the samples with ``o_c`` (at least 0.9 m inside the lower
    bound after 15 s), below the lower bound on 31.7 % (642 of 2025; by up to 3.8 m) with
    ``o_c`` forced to 0 (``Params.coast_offset`` False, as the spec read before 19afc37);
    the distance is the same both ways (the switch leaves rule 2b's ``o_c``, reference
    reading 38). The engine agrees with the reference, and its streamed bounds equal the
    reference's."""
    log, true = _free_wheels_slide_in_turns_under_braking_after_a_grade_change()
    res, ref, without = _compare_without(engine, log, smooth=False, coast_offset=False)
    np.testing.assert_array_equal(without.distance, ref.distance)
    assert (~ref.used.any(axis=0)).sum() > 500  # every wheel out: coasts
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    below = true < without.lo
    assert below.mean() > 0.2, below.mean()
    assert np.all(true <= without.hi)
    # the streamed (TrainOdometer) bounds are the reference's, and hold the truth
    streamed = stream(engine, log)
    for got, want in ((streamed.distance_lo_m, ref.lo), (streamed.distance_hi_m, ref.hi)):
        assert np.max(np.abs(np.asarray(got) - want)) <= ATOL
    assert np.all(streamed.distance_lo_m <= true) and np.all(true <= streamed.distance_hi_m)
    _streaming_agrees(engine, log)


def _every_wheel_slides_under_braking() -> tuple[Log, np.ndarray]:
    """50 Hz, 30 s, an accelerometer, two braked free-rolling axles and two driven ones:
    20 m/s, braking at 0.7 m/s^2 from 3 s on (2 s eased steps; about 3.6 m/s at the end).
    The accelerometer is correct: 0.03 m/s^2 of bias, 0.02 m/s^2 of noise. From 10 s to
    16.5 s every wheel slides together, by 3.4, 3.8, 3.6 and 4.0 m/s (0.5 s smoothstep
    onset and recovery), then adheres again. Returns the log (the engine's form, 16-bit
    counters) and the true distance."""
    rate = 50.0
    t, speed = eased_braking(rate, 30.0, 3.0, 100.0, 0.7)
    n = t.size
    rng = np.random.default_rng(3)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n)
    slide = _smooth_window(t, 10.0, 16.5, 0.5, 0.5)
    depths = (3.4, 3.8, 3.6, 4.0)
    wheels = [np.maximum(speed - depth * slide, 0.0) for depth in depths]
    specs = [UNPOWERED, (2.9950, 60, False), POWERED_1, POWERED_2]
    return _wheels_log(wheels, specs, rate, accel), distance(speed, rate)


def _coasts(out: Output) -> list[tuple[int, int]]:
    """The causal filter's coasts (no axle used), as ``(first, relock)``: the coast's first
    sample and the one after its last (``relock - first`` samples of coast)."""
    return [(k0, k1 + 1) for k0, k1 in _runs(~np.asarray(out.used).any(axis=0))]


def _streamed_is_the_reference(
    engine: ModuleType, log: Log, ref: Any, true: np.ndarray, upto: int | None = None
) -> None:
    """The streamed (TrainOdometer) distance and bounds are the causal reference's
    ``ref``, its bounds hold the truth ``true`` (at the samples before ``upto``, all if
    None), and streaming agrees with the causal fuse."""
    streamed = stream(engine, log)
    for got, want in (
        (streamed.distance_m, ref.distance),
        (streamed.distance_lo_m, ref.lo),
        (streamed.distance_hi_m, ref.hi),
    ):
        assert np.max(np.abs(np.asarray(got) - want)) <= ATOL
    lo, hi = np.asarray(streamed.distance_lo_m)[:upto], np.asarray(streamed.distance_hi_m)[:upto]
    assert np.all(lo <= true[:upto]) and np.all(true[:upto] <= hi)
    _streaming_agrees(engine, log)


def test_a_coast_past_max_coast_s_relocks_only_on_wheels_a_grade_explains(
    engine: ModuleType,
) -> None:
    """docs/fusion.md Step 2 rule 2b (563de1f, reference reading 38): with an accelerometer,
    a coast past ``max_coast_s`` relocks only on wheels within ``speed_gate + o_c +
    grade_accel * coast`` of its prediction, on any wheels only past ``runaway_coast_s``.
    Every wheel slides 3.4-4.0 m/s for 6.5 s under braking, the accelerometer correct.
    Measured (reference, causal): the coast runs 10.32-16.30 s through the slide and the
    distance ends 1.34 m short (3.6 m at most, in the wheels' recovery), the truth inside
    the bounds throughout; with the rule off (``Params.grade_relock`` False, no bound once
    ``coast >= max_coast_s``, as the spec read before 563de1f) it relocks at 13.32 s on the
    wheels, 3.6 m/s below the train, and ends 12.13 m short, the truth outside the bounds on
    21.5 % of the samples. With ``runaway_coast_s`` at 4 s the same coast relocks on the
    sliding wheels at 4 s (14.32 s, 3.5 m/s below the default's coast), where the default
    bound refuses them (8.45 m short). Smoothed 0.39 m over. The engine (fuse, causal and
    smoothed, and TrainOdometer) agrees with the reference."""
    log, true = _every_wheel_slides_under_braking()
    rate = log["rate"]
    res, ref, without = _compare_without(engine, log, smooth=False, grade_relock=False)
    error, error_without = ref.distance - true, without.distance - true
    assert abs(error[-1]) < 2.0, error[-1]
    assert np.max(np.abs(error)) < 5.0
    assert error_without[-1] < -8.0, error_without[-1]
    assert abs(error_without[-1]) > 5 * abs(error[-1])
    # the first coast: through the slide with the rule, ended at max_coast_s without it
    (k0, k1), (w0, w1) = _coasts(ref)[0], _coasts(without)[0]
    assert k0 == w0 and k0 < round(10.5 * rate)
    assert k1 > round(16.0 * rate), k1 / rate
    assert abs((w1 - w0) - round(Params().max_coast_s * rate)) <= 1, (w1 - w0) / rate
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    outside = (true < without.lo) | (without.hi < true)
    assert outside.mean() > 0.1, outside.mean()
    _streamed_is_the_reference(engine, log, ref, true)
    # past runaway_coast_s any wheels relock: at 4 s the same coast takes the sliding
    # wheels (the default's bound refused them at that sample: its coast went on)
    short = engine.FusionSettings(runaway_coast_s=4.0)
    _, runaway = _compare(engine, log, smooth=False, settings=short)
    r0, r1 = _coasts(runaway)[0]
    assert r0 == k0 and abs((r1 - r0) - round(4.0 * rate)) <= 1, (r1 - r0) / rate
    assert r1 < k1
    assert ref.speed[r1] - runaway.speed[r1] > 3.0  # the wheels, not the prediction
    # Step 3's passes bound the relock up to max(smoother_max_coast_s, runaway_coast_s)
    _compare(engine, log, smooth=True)
    _compare(
        engine,
        log,
        smooth=True,
        settings=engine.FusionSettings(smoother_max_coast_s=3.0, runaway_coast_s=5.0),
    )


def _six_wheels_slide_apart_under_braking() -> tuple[Log, np.ndarray]:
    """50 Hz, 30 s, an accelerometer and six driven axles: 20 m/s, braking at 0.7 m/s^2
    from 3 s on (2 s eased steps). The accelerometer is correct: 0.03 m/s^2 of bias, 0.02
    m/s^2 of noise. From 10 s to 19 s every wheel slides together at its own depth, 2.6,
    2.8, 3.8, 4.2, 4.6 and 5.0 m/s (0.5 s smoothstep onset and recovery): the two shallow
    ones within a gate of each other, the others a metre and more below them. Returns the
    log (the engine's form, 16-bit counters) and the true distance."""
    rate = 50.0
    t, speed = eased_braking(rate, 30.0, 3.0, 100.0, 0.7)
    n = t.size
    rng = np.random.default_rng(3)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n)
    slide = _smooth_window(t, 10.0, 19.0, 0.5, 0.5)
    depths = (2.6, 2.8, 3.8, 4.2, 4.6, 5.0)
    wheels = [np.maximum(speed - depth * slide, 0.0) for depth in depths]
    specs = [(3.0188, 60, True), (2.9950, 60, True), POWERED_1, POWERED_2]
    specs += [(3.0100, 60, True), (2.9850, 60, True)]
    return _wheels_log(wheels, specs, rate, accel), distance(speed, rate)


def test_a_coast_in_the_grade_band_relocks_only_on_half_of_the_rolling_wheels(
    engine: ModuleType,
) -> None:
    """docs/fusion.md Step 2 rule 2b (e76fb0e, reference reading 39): in the grade bound's
    band (``max_coast_s <= coast < max(max_coast_s, runaway_coast_s)``, an accelerometer) a
    relock needs at least half of the rolling axles in its group, ``2 |G| >= |R|``. Six
    driven wheels slide 2.6-5.0 m/s for 9 s under braking, the two shallow ones within a
    gate of each other and inside the grade bound once the coast is 5 s long. Measured
    (reference, causal): the coast runs 10.34-19.92 s through the slide, the distance ends
    1.30 m over (1.31 m at most), the truth inside the bounds throughout; with the rule off
    (``Params.half_group`` False, as the spec read before e76fb0e) it relocks at 15.36 s on
    the two shallow wheels, 2.7 m/s below the train, and ends 16.33 m short: the later
    coasts run below the recovering wheels, and a braking coast's upper side open by its
    fastest wheel (59f11bb, reference reading 42) holds most of the loss; the truth is
    inside the bounds (0.10 m below the upper one at the closest) with the driven axles'
    tolerance (``driven_circumference_tolerance`` 0.01, 467b85d, reading 53), above the
    upper bound on 1.7 % of the samples (by up to 0.28 m) with 0.003, as the bounds read
    before 467b85d; with the fastest wheel's opening off too (``Params.braking_coast_open``
    False, as the spec read before 59f11bb) outside the bounds on 34.3 % (37.4 % with
    0.003). The engine (fuse, causal and
    smoothed, and TrainOdometer) agrees with the reference."""
    log, true = _six_wheels_slide_apart_under_braking()
    rate = log["rate"]
    res, ref, without = _compare_without(engine, log, smooth=False, half_group=False)
    inputs = _inputs_of(engine, log)
    error, error_without = ref.distance - true, without.distance - true
    assert abs(error[-1]) < 2.0, error[-1]
    assert np.max(np.abs(error)) < 2.0
    assert error_without[-1] < -10.0, error_without[-1]
    assert abs(error_without[-1]) > 5 * abs(error[-1])
    # the first coast: through the slide with the rule; without it, a relock in the band
    # on the two shallow wheels alone
    (k0, k1), (w0, w1) = _coasts(ref)[0], _coasts(without)[0]
    assert k0 == w0 and k0 < round(10.5 * rate)
    assert k1 > round(19.0 * rate), k1 / rate
    max_coast_s, runaway_coast_s = Params().max_coast_s, Params().runaway_coast_s
    assert max_coast_s * rate < w1 - w0 < runaway_coast_s * rate, (w1 - w0) / rate
    assert list(np.flatnonzero(np.asarray(without.used)[:, w1])) == [0, 1]
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    outside = (true < without.lo) | (without.hi < true)
    assert not outside.any(), outside.mean()
    narrow = reference_once(
        **_switched(inputs, half_group=False, driven_circumference_tolerance=0.003), smooth=False
    )
    np.testing.assert_array_equal(narrow.distance, without.distance)
    outside = (true < narrow.lo) | (narrow.hi < true)
    assert 0 < outside.mean() < 0.05, outside.mean()
    neither = reference_once(
        **_switched(inputs, half_group=False, braking_coast_open=False), smooth=False
    )
    np.testing.assert_array_equal(neither.distance, without.distance)
    outside = (true < neither.lo) | (neither.hi < true)
    assert outside.mean() > 0.2, outside.mean()
    _streamed_is_the_reference(engine, log, ref, true)
    _compare(engine, log, smooth=True)


def _an_ato_brakes_through_a_vertical_curve(slide: bool = False) -> tuple[Log, np.ndarray]:
    """50 Hz, 24 s, an accelerometer, two braked free-rolling axles (a0, a1) and two driven
    ones (a2, a3), every wheel rolling with the train: 16 m/s, an ATO braking at 1.0 m/s^2
    from 4 s to rest at 20 s (a 2 s eased onset), at rest to the end. The accelerometer
    reads the train's acceleration, 0.03 m/s^2 of bias and 0.02 m/s^2 of noise, and from
    9 s a vertical curve: ``g sin(grade)`` 0.6 m/s^2 higher after a 7 s smoothstep (level
    before the braking, so the bias has learnt the level), the prediction braking less
    than the train. ``slide``: no grade change (the accelerometer correct) and every
    wheel slides together under one wheel-slide protection controller, 1.0 m/s below the
    train from 8 s to 14 s (1 s smoothstep onset, 2 s recovery). Returns the log (the
    engine's form, 16-bit counters) and the true distance."""
    rate = 50.0
    t, speed = eased_braking(rate, 24.0, 4.0, 100.0, 1.0)
    speed = np.maximum(speed - 4.0, 0.0)  # from 16 m/s, at rest from 20 s
    n = t.size
    rng = np.random.default_rng(11 if slide else 7)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n)
    wheel = speed
    if slide:
        wheel = np.maximum(speed - 1.0 * _smooth_window(t, 8.0, 14.0, 1.0, 2.0), 0.0)
    else:
        accel = accel + 0.6 * _smooth_window(t, 9.0, t[-1] + 10.0, 7.0, 1.0)
    specs = [UNPOWERED, (2.9950, 60, False), POWERED_1, POWERED_2]
    return _wheels_log([wheel] * 4, specs, rate, accel), distance(speed, rate)


def test_a_causal_coast_relocks_on_wheels_that_kept_to_its_starting_line(
    engine: ModuleType,
) -> None:
    """docs/fusion.md Step 2 rules 2b and 6 (403b560, reference reading 45): in the causal
    filter alone a relock waives the accelerometer's requirement ``|V_r - P_pred| <=
    allow`` while every rolling wheel has kept within its gate of the coast's starting line
    ``v_c + a_c t``. An ATO brakes at 1.0 m/s^2 through a vertical curve that moves the
    accelerometer's ``g sin(grade)`` by 0.6 m/s^2 in 7 s; every wheel rolls with the train.
    Measured (reference, causal): every axle is left out at 13.14 s and the coast, on the
    accelerometer, relocks on the wheels at ``relock_s`` (16.14 s, 1.76 m/s above the train
    at its last sample), again 16.74-19.74 s (1.83 m/s), each coast on its line at every
    sample and each relock one the requirement refused (two waived); the distance ends
    6.11 m over. Without the waiver (``Params.coast_line`` False, as the spec read before
    403b560) the one coast runs from 13.14 s to the stop at 20.00 s, 3.89 m/s above the
    train at its end, and the distance ends 13.84 m over. The bounds hold both ways.
    Smoothed (Step 3's passes keep the requirement) 0.20 m over. The same braking with a
    correct accelerometer while every wheel slides 1.0 m/s in phase (1 s onset): the
    wheels leave the line 0.28 s into the slide's coast (their last trusted deceleration
    was the slide's onset, -1.80 m/s^2; 0.60 s into the recovery's) and the waiver never
    fires, the same run with or without it: coasts 8.66-11.66 s and 14.84-17.84 s,
    relocking in the grade band; with
    ``max_coast_s`` at 10 s the coast runs 8.66-13.16 s, past ``relock_s`` on the
    accelerometer, where a waiver would have taken the sliding wheels at 11.66 s. The
    engine (fuse, causal and smoothed, and TrainOdometer) agrees with the reference."""
    log, true = _an_ato_brakes_through_a_vertical_curve()
    rate = log["rate"]
    res, ref, without = _compare_without(engine, log, smooth=False, coast_line=False)
    relock_n = round(Params().relock_s * rate)
    # with the waiver: each coast relocks on the wheels at relock_s, on its line throughout
    coasts = _coasts(ref)
    assert len(coasts) == 2 and ref.extra["line_waived"] == 2, (coasts, ref.extra["line_waived"])
    for k0, k1 in coasts:
        assert k1 - k0 == relock_n, (k0 / rate, k1 / rate)
        assert ref.extra["on_line"][k0:k1].all()
        assert np.asarray(ref.candidate)[:, k1].all()  # every axle back
    k0 = coasts[0][0]
    assert 13.0 * rate < k0 < 13.5 * rate, k0 / rate
    # without it: every axle out, the coast on the accelerometer to the stop
    (w0, w1), *_ = _coasts(without)
    assert w0 == k0 and w1 - w0 > 2 * relock_n, (w1 - w0) / rate
    assert not np.asarray(without.used)[:, w0:w1].any()
    assert without.extra["line_waived"] == 0
    error, error_without = ref.distance[-1] - true[-1], without.distance[-1] - true[-1]
    assert 0 < error < 6.5 and error_without > 13.0, (error, error_without)
    assert np.max(np.abs(ref.distance - true)) < 6.5
    for out in (ref, without):
        assert np.all(out.lo <= true) and np.all(true <= out.hi)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    _streamed_is_the_reference(engine, log, ref, true)
    # Step 3's passes keep the requirement (the reference's F1, F2, B never waive it)
    _, smoothed = _compare(engine, log, smooth=True)
    assert abs(smoothed.distance[-1] - true[-1]) < 0.5, smoothed.distance[-1] - true[-1]
    # sliding wheels leave the line as they start: the waiver never takes them, by default
    # (the grade band relocks at relock_s) and with a long coast (the bound refuses them)
    sliding, true = _an_ato_brakes_through_a_vertical_curve(slide=True)
    for slid in (sliding, _long_coast(sliding)):
        _, ref, without = _compare_without(engine, slid, smooth=False, coast_line=False)
        np.testing.assert_array_equal(ref.distance, without.distance)
        np.testing.assert_array_equal(ref.lo, without.lo)
        assert ref.extra["line_waived"] == 0
        coasts = _coasts(ref)
        assert coasts and coasts[0][1] - coasts[0][0] >= relock_n
        for j, (k0, k1) in enumerate(coasts):
            # off the line before relock_s; the slide's coast 0.28 s in, the recovery's 0.60 s
            off = np.flatnonzero(~ref.extra["on_line"][k0:k1])
            assert off.size and off[0] < (0.5 * rate if j == 0 else relock_n), (k0, off[:1])
        assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
        _streaming_agrees(engine, slid)
    # the long coast runs past relock_s on the accelerometer through the slide
    k0, k1 = _coasts(ref)[0]
    assert k1 - k0 > relock_n + rate, (k1 - k0) / rate


def _a_lone_driven_wheel_on_a_changing_grade() -> tuple[Log, np.ndarray]:
    """50 Hz, 50 s, an accelerometer, a driven axle (a0) and a free-rolling one (a1): the
    train cruises at 8 m/s throughout. a1's wheel all but stops at 4 s (0.03 m/s, a pulse
    every 1.7 s: a wheel read standing while another rolls, left out from then on, so a0
    stands in alone, the tracker slow; it counts within every 10 m the other runs, so
    streaming rule 0 never holds it dead, reading 55, which would make a0 the reference).
    From 8 s to 48 s the grade changes steadily: the accelerometer reads 0.01 m/s^3 more
    each second (0.4 m/s^2 at the end; a 0.03 m/s^2 bias, 0.02 m/s^2 of noise). Returns
    the log (the engine's form, 16-bit counters) and the true distance."""
    rate = 50.0
    n = round(50.0 * rate)
    t = np.arange(n) / rate
    speed = np.full(n, 8.0)
    rng = np.random.default_rng(5)
    grade = 0.01 * np.clip(t - 8.0, 0.0, 40.0)
    accel = np.gradient(speed, 1 / rate) + 0.03 + grade + 0.02 * rng.standard_normal(n)
    wheels = [speed, np.where(t < 4.0, speed, 0.03)]
    return _wheels_log(wheels, [POWERED_1, UNPOWERED], rate, accel), distance(speed, rate)


def test_the_bias_learns_the_trackers_lag_on_a_steadily_changing_grade(
    engine: ModuleType,
) -> None:
    """docs/fusion.md Step 2 rule 5 (36647b0, reference reading 40): with an accelerometer
    the bias also learns the tracker's lag behind the used axles where no slip or slide
    explains it, ``b = b - alpha_bias * bias_track * (V - P_pred)``. A lone driven wheel on
    the train's speed (the free-rolling one read standing), the grade changing by 0.01
    m/s^3 for 40 s: ``f - A`` alone leaves the bias 0.1 m/s^2 behind and the slow tracker
    (``beta1 * standin_ratio * accel_track_ratio``) about 1 m/s off the wheel, past its
    gate. Measured (reference, causal): with the lag term (the default ``bias_track_s`` 0.5
    s) a0 is used from 4.04 s to the end, the speed within 0.03 m/s of the train's after
    10 s and the distance 0.22 m short; with it off (``bias_track_s = 0``, as the spec read
    before 36647b0) a0 is left out five times from 20.5 s, each time for 3 s (``max_coast_s``
    then the relock), and the distance ends 7.98 m over; bounds hold both ways. Step 3's
    passes run without the lag term by default (``smoother_bias_track_s`` 0): smoothed
    112.2 m over, 0.14 m short with ``smoother_bias_track_s`` 0.5. The engine (fuse,
    causal and smoothed, and TrainOdometer) agrees with the reference in every case."""
    log, true = _a_lone_driven_wheel_on_a_changing_grade()
    rate = log["rate"]
    k4 = round(4.1 * rate)  # a1 is left out, a0 stands in from here
    res, ref = _compare(engine, log, smooth=False)
    assert not ref.used[1, k4:].any()
    assert ref.used[0, k4:].all()
    assert np.max(np.abs(ref.speed[round(10.0 * rate) :] - 8.0)) < 0.05
    assert abs(ref.distance[-1] - true[-1]) < 0.5, ref.distance[-1] - true[-1]
    assert abs(res.distance_m[-1] - true[-1]) < 0.5
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    _streamed_is_the_reference(engine, log, ref, true)
    # the lag term off: the tracker lags past a gate, the wheel is left out again and again
    _, without = _compare(engine, _untracked(log), smooth=False)
    assert (~without.used[0, k4:]).sum() > 10 * rate, (~without.used[0, k4:]).sum() / rate
    assert len(_coasts(without)) >= 3
    assert without.distance[-1] - true[-1] > 5.0, without.distance[-1] - true[-1]
    assert not np.array_equal(without.distance, ref.distance)
    assert np.all(without.lo <= true) and np.all(true <= without.hi)
    # Step 3's passes: off by default, and the term in the three (B's tau = -1) when set
    _compare(engine, log, smooth=True)
    tracked = Log({**log, "settings": {"smoother_bias_track_s": 0.5}})
    _, smoothed = _compare(engine, tracked, smooth=True)
    assert abs(smoothed.distance[-1] - true[-1]) < 0.5, smoothed.distance[-1] - true[-1]


def _wagons_lock_under_braking_on_an_unlearnt_grade() -> tuple[Log, np.ndarray]:
    """50 Hz, 30 s, an accelerometer, two driven axles (a0, a1) and two braked free-rolling
    ones (a2, a3): 16 m/s, braking at 0.4 m/s^2 from 2 s on (2 s eased steps; about 5 m/s
    at the end). The accelerometer reads 0.03 m/s^2 of bias, 0.02 m/s^2 of noise and, from
    5 s (a 1 s ramp), 0.5 m/s^2 more braking than the train: a grade the bias has not
    learnt. The wagons' free-rolling wheels lock under the brake, a2 from 6 s and a3 0.5 s
    later (each slide the square of the time since over 2 s), and the driven a1 from 6.25 s;
    the driven a0 rolls with the train throughout. Returns the log (the engine's form,
    16-bit counters) and the true distance."""
    rate = 50.0
    t, speed = eased_braking(rate, 30.0, 2.0, 100.0, 0.4)
    speed = speed - 4.0  # from 16 m/s
    n = t.size
    rng = np.random.default_rng(7)
    grade = 0.5 * _smooth_window(t, 5.0, t[-1] + 2.0, 1.0, 1.0)
    accel = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n) - grade
    wheels = [speed] + [
        speed * (1 - np.clip((t - lock) / 2.0, 0.0, 1.0) ** 2) for lock in (6.25, 6.0, 6.5)
    ]
    specs = [POWERED_1, POWERED_2, UNPOWERED, (2.9950, 60, False)]
    return _wheels_log(wheels, specs, rate, accel), distance(speed, rate)


def test_a_braking_coast_keeps_its_upper_bound_open_by_a_wheel_faster_than_it(
    engine: ModuleType,
) -> None:
    """docs/fusion.md Step 2 rule 6 (59f11bb, reference reading 42): a braking coast
    (``A_pred < -1e-9``) with an axle faster than it keeps the upper side open by that axle,
    ``C_hi = C_hi + T (max_i u_i - V)``, whether the axles agree or not. The wagons' wheels
    and one driven wheel lock under braking on a grade the bias has not learnt; the other
    driven wheel, on the train's speed, is left out as slipping above the prediction (the
    braking witness never fires: the locked driven wheel is not above it), and rule 6's
    agreeing axles do not open the bounds (the wheels are metres per second apart).
    Measured (reference, causal): the first coast runs 7.20-16.80 s, braking at 0.79 m/s^2
    on average where the train brakes at 0.4 (5.8 m/s at its end, the train 10.1), and the
    distance ends 28.73 m short either way; the truth inside the bounds throughout with the
    rule, above the upper bound on 65.3 % of the samples (by up to 13.3 m) without it
    (``Params.braking_coast_open`` False, as the spec read before 59f11bb).

    Step 2 rule 2's "the train rolls" (14194d6, reference reading 44): three locked wheels
    of four are not a rolling majority, but one axle (a0) rolls with the prediction
    (``P_pred > rolling_speed``), so the train rolls and the locked wheels are "standing";
    the figures above are those of the spec before the majorities (``Params.majorities``
    False), to the bit. With the majority alone (``Params.rolling_prediction`` False, as
    the spec read between 54999fa and 14194d6) none is standing, and at 18.16 s (the grade
    bound's band, reading 38; three of four in ``G``, reading 39) the coast relocks on the
    locked wheels a2, a3 at 0 m/s and the at-rest rule keeps the train standing while it
    runs on at 9.6-5.2 m/s: 114.59 m short, the truth above the upper bound on 35.5 % of
    the samples (by up to 73.7 m). The engine (fuse, causal and smoothed, and
    TrainOdometer) agrees with the reference."""
    log, true = _wagons_lock_under_braking_on_an_unlearnt_grade()
    rate = log["rate"]
    res, ref, without = _compare_without(engine, log, smooth=False, braking_coast_open=False)
    np.testing.assert_array_equal(without.distance, ref.distance)
    np.testing.assert_array_equal(without.lo, ref.lo)
    assert ref.extra["witnesses"] == 0
    k0, k1 = _coasts(ref)[0]
    assert k0 < round(7.5 * rate) and k1 > round(15.0 * rate), (k0 / rate, k1 / rate)
    assert k1 < round(17.0 * rate), k1 / rate  # relocked on a0, not on the locked wheels
    assert np.all(np.asarray(ref.state)[0, k0:k1] == SLIP)  # a0 left out on the train's speed
    assert ref.used[0, k1] and not ref.used[1:, k1].any()
    assert ref.distance[-1] - true[-1] < -20.0, ref.distance[-1] - true[-1]
    assert ref.distance[-1] - true[-1] > -30.0, ref.distance[-1] - true[-1]
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    above = true > without.hi
    assert above.mean() > 0.5, above.mean()
    assert np.all(without.lo <= true)
    inputs = _inputs_of(engine, log)
    # as before the majorities (reading 43), to the bit
    before = reference_once(**_switched(inputs, majorities=False), smooth=False)
    np.testing.assert_array_equal(before.distance, ref.distance)
    np.testing.assert_array_equal(before.hi, ref.hi)
    # the majority alone (reading 44's clause off): the coast relocks on the locked wheels,
    # a train that stands still, and stands from then on while it runs on
    alone = reference_once(**_switched(inputs, rolling_prediction=False), smooth=False)
    j0, j1 = _coasts(alone)[0]
    assert j0 == k0 and j1 > k1 + round(1.0 * rate), (j0 / rate, j1 / rate)
    assert np.all(alone.used[:, j1] == [False, False, True, True])
    assert not alone.used[0, j1:].any()
    assert np.max(alone.speed[j1:]) < 0.05
    assert alone.distance[-1] - true[-1] < -100.0, alone.distance[-1] - true[-1]
    assert np.mean(true > alone.hi) > 0.3 and np.all(alone.lo <= true)
    _streamed_is_the_reference(engine, log, ref, true)
    _compare(engine, log, smooth=True)


def _shunting_with_a_chattering_sensor(accel: bool) -> tuple[Log, np.ndarray]:
    """50 Hz, 77 s of shunting: three times 8 s at rest, 0.8 m/s^2 for 5 s (to 4 m/s), 5 s
    at 4 m/s and 0.8 m/s^2 of braking for 5 s (2 s eased steps), then 8 s at rest (120 m);
    two free-rolling axles (a0, a1) and a driven one (a2), all on the train's speed. a1's
    sensor counts 30 spurious pulses a second throughout (a chattering pickup), standing or
    not: 1.51 m/s more than its wheel, at every stop and while the train moves. With
    ``accel``, an accelerometer (0.03 m/s^2 of bias, 0.02 m/s^2 of noise). Returns the log
    (the engine's form, 16-bit counters) and the true distance."""
    rate = 50.0
    segments = [(8.0, 0.0), (5.0, 0.8), (5.0, 0.0), (5.0, -0.8)] * 3 + [(8.0, 0.0)]
    speed = speed_profile(segments, rate=rate)
    n = speed.size
    t = np.arange(n) / rate
    rng = np.random.default_rng(8)
    f = np.gradient(speed, 1 / rate) + 0.03 + 0.02 * rng.standard_normal(n) if accel else None
    log = _wheels_log([speed] * 3, [UNPOWERED, (2.9950, 60, False), POWERED_1], rate, f)
    log["counts"]["a1"] = log["counts"]["a1"] + np.floor(30.0 * t + 0.5).astype(np.int64)
    return log, distance(speed, rate)


@SMOOTH_AND_CAUSAL
@pytest.mark.parametrize("accel", [True, False], ids=["accel", "no-accel"])
def test_one_chattering_sensor_of_three_is_one_wheel_that_rolls_not_a_rolling_train(
    engine: ModuleType, accel: bool, smooth: bool
) -> None:
    """docs/fusion.md Step 2 rule 2, the majorities (54999fa, reference reading 43): the
    train rolls when at least half of its axles roll and stands still when more than half
    stand. Shunting, three stops and starts, on two free-rolling axles and a driven one;
    one free-rolling sensor (a1) counts 30 spurious pulses a second throughout, 1.5 m/s
    at every stop. With the majorities the other two stand, the train stands still at
    each stop (the at-rest rule), a1 is left out as fast over the whole log and a0 is used
    throughout. Measured (reference, with an accelerometer or without, causal or
    smoothed): the speed below 0.05 m/s from 2 s into every stop, max |D - true| 0.03 m
    (120.00 m for 120.00 m), the truth inside the bounds. Without them (``Params.majorities`` False, "another axle
    rolls" and "every axle stands" as the spec read before 54999fa) a1 rolling makes a0
    and a2 wheels that stand while another rolls, every axle is left out, and the relock
    takes the only axle not standing, a1: the estimate rolls at 1.5 m/s through every
    stop, a0 and a2 are left out over the whole log (a1 used on 96 % of it) and the
    distance ends 233.1 m causal (233.2 m with the accelerometer), 235.3 m smoothed;
    smoothed with the accelerometer every axle is left out over the whole log, 337.2 m.
    The truth is then outside the bounds on 94.9-99.9 % of the samples. Batch, Step 3
    rule 0b (reference reading 47) finds a1 faulty as well (27 moving seconds: jitter ratio
    2.32, own jitter 0.43 pulse^2, 39 % over) and leaves it out of the file: the same
    outputs, a1 named faulty. The engine (fuse, causal and smoothed, and TrainOdometer)
    agrees with the reference."""
    log, true = _shunting_with_a_chattering_sensor(accel)
    rate = log["rate"]
    # (rule 0b off too: it would leave a1 out of the smoothed counterfactual)
    res, ref, without = _compare_without(
        engine, log, smooth=smooth, majorities=False, faulty_sensors=False
    )
    stops = [slice(round((23 * j + 2) * rate), round((23 * j + 7) * rate)) for j in range(4)]
    # with the majorities: the train stands at every stop, a0 is used throughout, a1 never
    for stop in stops:
        # (the median wheel's observer rings to 0.063 m/s as it stops: reading 57's rest)
        assert np.max(ref.speed[stop]) < 0.1
        assert np.max(res.speed_mps[stop]) < 0.1  # (as the reference's, above)
    assert ref.used[0].all() and not ref.used[1, 1:].any()
    assert ref.extra.get("faulty", []) == ([1] if smooth else [])
    error = np.max(np.abs(ref.distance - true))
    assert error < 0.1, error
    assert np.max(np.abs(res.distance_m - true)) < 0.1
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    # without them: a0 and a2 stand while a1 "rolls", the estimate rolls through the stops
    assert not without.used[[0, 2], 1:].any()
    for stop in stops[1:]:
        assert np.mean(without.speed[stop]) > 1.0
    assert without.distance[-1] - true[-1] > 100.0, without.distance[-1] - true[-1]
    outside = (true < without.lo) | (without.hi < true)
    assert outside.mean() > 0.9, outside.mean()
    if smooth and accel:
        assert not without.used[:, 1:].any()  # every axle left out over the whole log
    if not smooth:
        assert without.used[1].mean() > 0.9  # the relock took the chattering sensor
        _streamed_is_the_reference(engine, log, ref, true)


def _driven_axles_over_vertical_curves(
    n_driven: int, free: bool = False, dead: bool = False
) -> tuple[Log, np.ndarray]:
    """50 Hz, 80 s, an accelerometer and ``n_driven`` driven axles (a0, a1, ...), every
    wheel rolling with the train: from rest at 2 s, 0.8 m/s^2 for 20 s to 16 m/s, a
    cruise, braking at 1.0 m/s^2 from 60 s to rest at 76 s (2 s eased steps). The grade
    goes from level to +3 % over an 8 s vertical curve from 20 s (a smoothstep) and from
    +3 % to -3 % over another from 45 s; the accelerometer reads the train's acceleration,
    ``g sin(grade)``, 0.03 m/s^2 of bias and 0.02 m/s^2 of noise. ``free``: a free-rolling
    axle on the train's speed is added after them; ``dead``: the last axle's sensor never
    counts (Step 3 rule 0's dead axle). Returns the log (the engine's form, 16-bit
    counters) and the true distance."""
    rate = 50.0
    speed = speed_profile([(2.0, 0.0), (20.0, 0.8), (38.0, 0.0), (16.0, -1.0), (4.0, 0.0)], rate)
    n = speed.size
    t = np.arange(n) / rate
    grade = np.zeros(n)
    for t0, step in ((20.0, 0.03), (45.0, -0.06)):
        x = np.clip((t - t0) / 8.0, 0.0, 1.0)
        grade = grade + step * x * x * (3 - 2 * x)
    rng = np.random.default_rng(3)
    accel = (
        np.gradient(speed, 1 / rate)
        + 9.81 * np.sin(np.arctan(grade))
        + 0.03
        + 0.02 * rng.standard_normal(n)
    )
    specs = [POWERED_1, POWERED_2, (2.9950, 60, True), (3.0100, 60, True)][:n_driven]
    if free:
        specs.append(UNPOWERED)
    wheels = [speed] * len(specs)
    if dead:
        wheels[-1] = np.zeros(n)
    return _wheels_log(wheels, specs, rate, accel), distance(speed, rate)


def test_the_smoothers_passes_on_three_or_more_driven_axles_are_the_causal_filters(
    engine: ModuleType,
) -> None:
    """docs/fusion.md Step 3, driven axles only (762b2b1, 11285fa, reference reading 46):
    with an accelerometer, no free-rolling axle and at least three (live) axles, F1, F2
    and B run with the causal filter's ``accel_track_ratio``, ``bias_track_s`` and
    ``max_coast_s`` and its causal-only rules. Four driven wheels roll with the train
    through a start, a cruise and a braking while the grade goes 0 -> +3 % -> -3 % over
    two 8 s vertical curves. Measured (reference, smoothed): with the rule no axle is ever
    left out (no gap), max |D - true| 0.024 m, the truth inside the bounds. Without it
    (``Params.driven_passes_causal`` False, the passes on the smoother's settings as the
    spec read before 762b2b1) the passes' slow tracker runs off the wheels as the grade
    moves the accelerometer: F2 leaves every axle out ten times (some axle used on 62.9 %
    of the samples, B on 38.6 %), and rule 5b joins the seven trusted islands left between
    into one gap from 2.32 s to 74.70 s, bridged on the accelerometer: 70.50 m max error,
    70.49 m over at the end (896.0 m), the bounds holding.
    With only two of the driven axles the rule does not apply (the switch changes
    nothing): one gap from 20.82 s to 74.70 s, 75.12 m max error either way (the truth
    outside the batch bounds on 22.3 % of the samples without Step 3 rule 6's both
    readings, d61f184, and on none with them: the next test; the causal filter alone 0.02 m: the
    spec keeps the smoother's settings for one or two axles, from railsim's
    ``two-powered-allslip``); with a free-rolling axle beside the four it does not either
    (0.042 m either way). Rule 0's dead axles are left out of the count: three driven axles
    and a dead free-rolling one take the rule (0.025 m; 79.02 m without, one gap from
    2.32 s to 74.58 s), three driven with one dead are two and do not (75.12 m either
    way). The engine's batch result agrees with the reference in every case."""

    def error(out: Any, true: np.ndarray) -> float:
        """max |D - true| of the reference's output or the engine's."""
        got = out.distance if isinstance(out, Output) else out.distance_m
        return float(np.max(np.abs(np.asarray(got) - true)))

    log, true = _driven_axles_over_vertical_curves(4)
    res, ref, without = _compare_without(engine, log, smooth=True, driven_passes_causal=False)
    assert not ref.extra["gaps"] and ref.used.any(axis=0).all()
    assert error(ref, true) < 0.05 and error(res, true) < 0.05, error(ref, true)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    # without the rule: the passes leave every axle out, one gap over most of the log
    (g0, g1), *_ = without.extra["gaps"]
    # (reading 57: the gap begins at 21.4 s, the start now taken at rest: 53.6 s long)
    assert (g1 - g0) / log["rate"] > 45.0, (g0, g1)
    assert error(without, true) > 50.0, error(without, true)
    # two driven axles, a free-rolling one beside four, two live driven of three: the
    # passes keep the smoother's settings, the switch changes nothing
    for n_driven, free, dead in ((2, False, False), (4, True, False), (3, False, True)):
        log, true = _driven_axles_over_vertical_curves(n_driven, free=free, dead=dead)
        _, ref, without = _compare_without(engine, log, smooth=True, driven_passes_causal=False)
        for got, want in ((ref.distance, without.distance), (ref.lo, without.lo)):
            np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(ref.hi, without.hi)
        if free:
            assert error(ref, true) < 0.05, error(ref, true)
        else:  # two live driven axles: the passes leave both out, as without the rule
            assert error(ref, true) > 50.0, error(ref, true)
    # three live driven axles and a dead free-rolling one: the rule, counted on live axles
    log, true = _driven_axles_over_vertical_curves(3, free=True, dead=True)
    res, ref, without = _compare_without(engine, log, smooth=True, driven_passes_causal=False)
    assert ref.extra["dead"] == [3]
    assert error(ref, true) < 0.05 and error(res, true) < 0.05, error(ref, true)
    assert error(without, true) > 50.0, error(without, true)


def test_driven_wheels_that_agree_keep_both_readings_in_the_bounds(engine: ModuleType) -> None:
    """docs/fusion.md Step 3 rule 6, agreeing wheels, both readings (d61f184): two driven
    axles (no free-rolling one, so the rule does not run) roll with the train while the
    grade goes 0 -> +3 % -> -3 % (:func:`_driven_axles_over_vertical_curves`). The batch
    passes leave both out from 20.82 s to 74.70 s (one interior gap, 2695 samples) and the
    accelerometer's bridge cannot follow the grade: 75.12 m max error, 75.10 m over at the
    end (896.0 m). The wheels agree with each other and the train at every sample of the
    gap and their midrange is reachable from its ends, so the bounds hold both readings:
    each moves out by ``|apart|``, the bridge's distance over the wheels' band (``kept =
    min(max(b, lo), hi)``), 195.37 m at the gap's last sample. Measured (reference): the
    distance identical with the clause and without it (``Params.both_readings`` False);
    without it the truth is outside the bounds on 763 of the 4000 samples (19.1 %, every
    one below the lower bound, from 64.74 s); with it on none (0.089 m inside the upper
    bound at the closest, at the log's start), the bounds 522.3 m wide at the end (131.57 m
    without). (With ``driven_circumference_tolerance`` 0.003, the base as it read before
    467b85d, reading 53: 892 samples, 22.3 %, from 62.16 s; 508.7 and 117.98 m.) The
    engine's batch result agrees with the reference, its bounds contain the truth."""
    log, true = _driven_axles_over_vertical_curves(2)
    res, ref, without = _compare_without(engine, log, True, both_readings=False)
    np.testing.assert_array_equal(ref.distance, without.distance)
    # one interior gap; driven axles only, so not the agreeing wheels' but the clause's
    assert len(ref.extra["gaps"]) == 1 and ref.extra["agreeing_gaps"] == []
    assert ref.extra["both_readings_gaps"] == ref.extra["gaps"]
    assert without.extra["both_readings_gaps"] == []
    g0, g1 = ref.extra["gaps"][0]
    assert g0 > 0 and g1 < true.size - 1
    assert np.max(np.abs(ref.distance - true)) > 70.0
    assert ref.extra["both_apart"][g1] == pytest.approx(195.37, abs=0.01)
    # without the clause the truth leaves the bounds (below the lower one: the bridge is
    # over); with it, never
    outside = (without.lo > true) | (true > without.hi)
    assert outside.mean() == pytest.approx(0.191, abs=0.001), outside.mean()
    assert np.all(without.lo[outside] > true[outside])
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)
    assert ref.hi[-1] - ref.lo[-1] == pytest.approx(522.3, abs=0.1)


@pytest.mark.parametrize(
    ("fault", "faulty"), [("spurious", ["a0"]), ("none", [])], ids=["spurious", "sound"]
)
def test_the_engine_agrees_on_a_free_rolling_sensor_counting_spurious_pulses(
    engine: ModuleType, fault: str, faulty: list[str]
) -> None:
    """docs/fusion.md Step 3 rule 0b (reference reading 47): the log of
    ``test_a_free_rolling_sensor_counting_spurious_pulses_is_left_out`` (the only
    free-rolling sensor, a0, counting 20 spurious pulses a second) and its control without
    them. The engine's batch result agrees with the reference in every output and names
    the faulty axle (``FusionResult.faulty``, beside ``dead``); none in the control."""
    log, true = _a_sensor_miscounts(fault)
    res, _ = _compare(engine, log, smooth=True)
    assert list(res.faulty) == faulty
    assert list(res.dead) == []
    assert np.max(np.abs(res.distance_m - true)) < 0.2


# ---------------------------------------------------------------------------------------
# Step 3 rule 7, the reference against the driven axles (docs/fusion.md 0344aa7, reading 51)
# ---------------------------------------------------------------------------------------

#: a shunting run at 10 Hz: rest, 0.25 m/s^2 to 1.8 m/s, 800 s at 1.8 m/s, braking at
#: 0.25 m/s^2 to rest, rest (1453.0 m): 28-29 spans of 50 m of the free-rolling count
SHUNTING_RATE = 10.0
SHUNTING = [(2.0, 0.0), (7.2, 0.25), (800.0, 0.0), (7.2, -0.25), (3.0, 0.0)]


def _a_free_wheel_declared_off(off: float) -> tuple[Log, np.ndarray]:
    """The log of ``SHUNTING``: a free-rolling axle (a0) and two driven ones (a1, a2),
    every wheel on the train's speed, no slip, no accelerometer; a0's circumference is
    declared ``1 + off`` times its wheel's (it reads ``1 + off`` times the truth). Returns
    the log (the engine's form) and the true distance."""
    speed = speed_profile(SHUNTING, rate=SHUNTING_RATE)
    log = _wheels_log([speed] * 3, FREE_AND_DRIVEN, SHUNTING_RATE, None)
    c, ppr, bits, pw, br = log["axles"]["a0"]
    log["axles"]["a0"] = (c * (1 + off), ppr, bits, pw, br)
    return log, distance(speed, SHUNTING_RATE)


def _same_but_the_lower_bound(ref: Output, without: Output, *more: str) -> None:
    """The outputs but the lower bound (and ``more`` of them) equal, field by field."""
    for name in (
        "distance",
        "speed",
        "accel",
        "state",
        "used",
        "axle_distance",
        "scales",
        "hi",
        *more,
    ):
        np.testing.assert_array_equal(getattr(ref, name), getattr(without, name), err_msg=name)


def _only_the_lower_bound_differs(ref: Output, without: Output) -> None:
    """Reading 51: nothing but the lower bound changes."""
    _same_but_the_lower_bound(ref, without)
    assert ref.extra["driven_scale"] == without.extra["driven_scale"]
    assert ref.extra["reference_spans"] == without.extra["reference_spans"]
    assert without.extra["split_lo"] == 0.0
    assert without.extra["split_warnings"] == []
    assert "split_hi" not in ref.extra


def test_the_lower_bound_holds_the_driven_axles_reading_where_the_reference_over_reads():
    """docs/fusion.md Step 3 rule 7, the reference against the driven axles (0344aa7,
    reading 51): the only free-rolling axle's circumference declared 2 % too large (it
    over-reads 2 %: the fused distance 1482.01 m for 1452.96 m), two sound driven
    axles. Over the free-rolling count's 29 spans of 50 m each driven axle counts 1 /
    1.02 of it: ``s_d`` 0.98042 (``1 - s_d`` >= 0.01), the lower bound widens by ``1 -
    s_d`` times ``|D|``, 29.01 m at the end. (a5de452's F1 scales had 0.98271: F1 learns
    some of it on this slow log.) Measured: the truth inside the bounds at every sample
    with it (the lower bound 4.51 m below the truth at the end), outside at the end
    without it (``Params.reference_split`` False: 24.50 m above); nothing but the lower
    bound changes, and the warning says ``1 - s_d``."""
    log, true = _a_free_wheel_declared_off(0.02)
    ref = _reference_of(log)
    without = _reference_of(log, params=Params(reference_split=False))
    _only_the_lower_bound_differs(ref, without)
    s_d = ref.extra["driven_scale"]
    factors = ref.extra["driven_factors"]
    assert np.isnan(factors[0])
    assert s_d == (factors[1] + factors[2]) / 2  # the median of two
    assert s_d == pytest.approx(1 / 1.02, abs=2e-4)
    assert len(ref.extra["reference_spans"]) == 29
    lo_f = ref.extra["split_lo"]
    assert lo_f == 1 - s_d
    assert ref.extra["split_warnings"] == [("lo", lo_f)]
    np.testing.assert_array_equal(ref.lo, without.lo - lo_f * np.abs(ref.distance))
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    assert without.lo[-1] > true[-1] + 20.0, without.lo[-1] - true[-1]


def test_a_reference_that_under_reads_does_not_widen_the_bounds():
    """Reading 51 on the log above with the free-rolling circumference declared 2 % too
    small (it under-reads 2 %): the driven axles count 1 / 0.98 of it, ``s_d`` 1.02030;
    the upper side does not widen (0344aa7: a reference that reads less for good is
    followed, and the bounds miss; the spec took that side out), the lower does not
    either: the result bit-identical to the rule's off."""
    log, _ = _a_free_wheel_declared_off(-0.02)
    ref = _reference_of(log)
    without = _reference_of(log, params=Params(reference_split=False))
    _only_the_lower_bound_differs(ref, without)
    assert ref.extra["driven_scale"] == pytest.approx(1 / 0.98, abs=2e-4)
    assert ref.extra["split_lo"] == 0.0 and ref.extra["split_warnings"] == []
    np.testing.assert_array_equal(ref.lo, without.lo)


def test_a_sound_reference_does_not_widen_the_bounds():
    """Reading 51 on the log above with every circumference right: ``s_d`` 0.99996,
    no widening, the result bit-identical to the rule's off."""
    log, true = _a_free_wheel_declared_off(0.0)
    ref = _reference_of(log)
    without = _reference_of(log, params=Params(reference_split=False))
    _only_the_lower_bound_differs(ref, without)
    assert abs(ref.extra["driven_scale"] - 1) < 1e-3
    assert ref.extra["split_lo"] == 0.0
    assert ref.extra["split_warnings"] == []
    np.testing.assert_array_equal(ref.lo, without.lo)
    np.testing.assert_array_equal(ref.hi, without.hi)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)


def test_the_reference_split_threshold_by_hand():
    """Reading 51's :func:`reference_split`: inclusive (shown with a constant floating
    point holds exactly); at the spec's own the floats decide: ``1 - 0.99`` is
    0.010000000000000009 (widens), the next float up does not. Never the upper side."""
    assert REFERENCE_SPLIT == 0.01
    assert reference_split(0.5, 0.5) == 0.5
    assert reference_split(float(np.nextafter(0.5, 1.0)), 0.5) == 0.0
    assert reference_split(0.99) == 1 - 0.99
    assert reference_split(float(np.nextafter(0.99, 1.0))) == 0.0
    assert reference_split(0.98) == pytest.approx(0.02)
    for sound in (1.0, 0.9901, 1.02, 1.05, 1.5):
        assert reference_split(sound) == 0.0


def test_the_reference_spans_by_hand():
    """Reading 51's :func:`reference_spans`: the edges where the running maximum of ``r``
    first reaches each multiple of 50 m (inclusive), no span after the last edge, the
    spans over which ``r`` counts at least 25 m (inclusive) kept; a step past two marks
    gives an empty span (dropped), a fall of ``r`` moves no edge."""
    # 0, 50 (edge 1), 100 (edge 2), 90 (a fall), 149.5, 150 (edge 5), 260 (edges 6 and 6:
    # 200 and 250 at once, the empty span dropped), 285 (the rest: no span)
    r = [0.0, 50.0, 100.0, 90.0, 149.5, 150.0, 260.0, 285.0]
    assert reference_spans(r) == [(0, 1), (1, 2), (2, 5), (5, 6)]
    # the rest after the last mark is no span, however far r counts short of the next
    assert reference_spans([0.0, 50.0, 74.5]) == [(0, 1)]
    assert reference_spans([0.0, 50.0, 99.9]) == [(0, 1)]
    assert reference_spans([0.0, 49.999, 50.0, 75.0]) == [(0, 2)]
    # two marks at once: the empty span [1, 1] dropped, the next counts from that sample
    assert reference_spans([0.0, 100.0, 150.0]) == [(0, 1), (1, 2)]
    # steps past their marks: 60 (edge 1), 100 (edge 2): 40 m, kept; 60, 149 (edge 2), 150
    # (edge 3): 149 -> 150 counts 1 m, dropped
    assert reference_spans([0.0, 60.0, 100.0]) == [(0, 1), (1, 2)]
    assert reference_spans([0.0, 60.0, 149.0, 150.0, 170.0]) == [(0, 1), (1, 2)]
    # a train that never reaches 50 m: no span
    assert reference_spans([0.0, 10.0, 49.0]) == []


def test_the_driven_factor_by_hand():
    """Reading 51's :func:`driven_factor` on a hand-made distance array (m), one sample
    per 50 m of the two free-rolling axles' mean: a0 and a1 free-rolling (5 m under and
    over ``r`` past the start: their mean is ``r``), a2 driven reading 0.98 of ``r``
    but slipping (60 m over 50 m) in span 2, a3 driven reading 0.96 of ``r`` but dead
    (counting nothing) over spans 4 and 5, a4 driven and never counting (left out: not in
    ``s_d``, NaN), a5 driven reading 0.99.
    Spans (``r`` 0, 50, 100, ..., 300): six of 50 m. a2's ratios 0.98 x5 and 1.2: its
    median 0.98 (the slip moves one span, not the median); a3's over spans 1-3 and 6 only
    (count 0 over 4 and 5: not counted in): 0.96 x4, median 0.96; a5's 0.99. ``s_d`` the
    median of 0.98, 0.96, 0.99: 0.98 (a4 not a fourth value)."""
    ks = np.arange(7, dtype=np.float64)
    r = 50.0 * ks
    a0 = r - 5.0 * (ks > 0)
    a1 = r + 5.0 * (ks > 0)
    a2 = 0.98 * r + 11.0 * (ks >= 2)  # 60 m over span 2
    a3 = 0.96 * np.minimum(r, 150.0) + 0.96 * np.maximum(r - 250.0, 0.0)
    a4 = np.zeros(7)
    a5 = 0.99 * r
    y = np.array([a0, a1, a2, a3, a4, a5]) + 1234.0  # counted from y(0)
    powered = [False, False, True, True, True, True]
    s_d, factors, spans = driven_factor(y, powered, count=4)
    assert spans == [(k, k + 1) for k in range(6)]
    assert np.isnan(factors[0]) and np.isnan(factors[1]) and np.isnan(factors[4])
    assert factors[2] == pytest.approx(0.98, abs=1e-12)
    assert factors[3] == pytest.approx(0.96, abs=1e-12)
    assert factors[5] == pytest.approx(0.99, abs=1e-12)
    assert s_d == factors[2]
    # an even count: a5 left out, the mean of 0.96 and 0.98
    s_d, _, _ = driven_factor(y[:5], powered[:5], count=4)
    assert s_d == pytest.approx(0.97, abs=1e-12)
    # (``count=4`` here: the spec's 20 spans of 50 m are 1 km)
    # fewer than 4 kept spans: the rule does not apply
    s_d, factors, spans = driven_factor(y[:, :4], powered, count=4)
    assert len(spans) == 3 and np.isnan(s_d) and all(np.isnan(x) for x in factors)
    # no free-rolling axle, or none that counts; no driven axle that counts
    assert np.isnan(driven_factor(y[2:], powered[2:], count=4)[0])
    y_dead_free = y.copy()
    y_dead_free[:2] = 1234.0
    assert np.isnan(driven_factor(y_dead_free, powered, count=4)[0])
    assert np.isnan(driven_factor(y[[0, 1, 4]], [False, False, True], count=4)[0])
    # a driven axle that counts at all but in no kept span (a sensor counting backwards)
    # has no factor (NaN) and is not in s_d
    s_d, factors, _ = driven_factor(
        np.array([a0, a1, -0.98 * r, a5]), [False, False, True, True], count=4
    )
    assert np.isnan(factors[2]) and s_d == factors[3]
    # a driven axle counting 1 mm in span 6 only: counted in one span, fewer than the
    # spans asked (3852e4e): no factor; counting in four of them, its factor their median
    late = np.where(ks == 6, 1e-3, 0.0)
    s_d, factors, _ = driven_factor(np.array([a0, a1, late]), [False, False, True], count=4)
    assert np.isnan(factors[2]) and np.isnan(s_d)
    four = 0.97 * np.minimum(r, 200.0)  # counts over spans 1-4, nothing over 5 and 6
    s_d, factors, _ = driven_factor(np.array([a0, a1, four]), [False, False, True], count=4)
    assert factors[2] == pytest.approx(0.97, abs=1e-12) and s_d == factors[2]
    # with the spec's 20 spans, these 300 m are too short a log
    assert np.isnan(driven_factor(y, powered)[0])


@pytest.mark.parametrize("off", [0.02, -0.02, 0.0], ids=["over-reads", "under-reads", "sound"])
def test_the_engine_agrees_on_a_reference_against_the_driven_axles(
    engine: ModuleType, off: float
) -> None:
    """Reading 51's logs (the free-rolling axle declared 2 % too large, too small, right):
    the engine's batch result agrees with the reference in every output (the bounds to
    ``ATOL``, as every smoother comparison); with the reference declared too large or right
    its bounds contain the truth."""
    log, true = _a_free_wheel_declared_off(off)
    axles, vehicle, fs = engine_inputs(engine, log)
    res = engine.fuse(
        log["counts"], axles, log["rate"], accel=log["accel"], vehicle=vehicle, settings=fs
    )
    ref = reference_once(**_inputs_of(engine, log), smooth=True)
    lo_diff = np.max(np.abs(np.asarray(res.distance_lo_m) - ref.lo))
    hi_diff = np.max(np.abs(np.asarray(res.distance_hi_m) - ref.hi))
    print(
        f"off {off}: s_d {ref.extra['driven_scale']!r}, max |lo - ref| {lo_diff:.3e} m,"
        f" max |hi - ref| {hi_diff:.3e} m, warnings {list(getattr(res, 'warnings', []))}"
    )
    assert_agrees(res, ref, list(axles))
    if off >= 0:
        assert np.all(res.distance_lo_m <= true) and np.all(true <= res.distance_hi_m)


# ---------------------------------------------------------------------------------------
# Streaming rule 7, the causal filter's lower bound holds the driven axles' reading
# (docs/fusion.md 86c6a30, reading 52)
# ---------------------------------------------------------------------------------------

#: 10 Hz (``m = 10``): rest, 0.5 m/s^2 to 15 m/s, 300 s at 15 m/s, braking at 0.5 m/s^2 to
#: rest, rest (4950 m): a free-rolling count's 20 spans of 50 m (1 km) in its first 70 s
CRUISE_RATE = 10.0
CRUISE = [(2.0, 0.0), (30.0, 0.5), (300.0, 0.0), (30.0, -0.5), (3.0, 0.0)]


def _a_cruise(off: float = 0.0, creep: float = 0.0) -> tuple[Log, np.ndarray]:
    """The log of ``CRUISE``: a free-rolling axle (a0) and two driven ones (a1, a2), no
    slip, no accelerometer; a0's circumference declared ``1 + off`` times its wheel's (it
    reads ``1 + off`` times the truth), the driven wheels turning ``1 + creep`` times the
    train's speed. Returns the log (the engine's form) and the true distance."""
    speed = speed_profile(CRUISE, rate=CRUISE_RATE)
    wheels = [speed, speed * (1 + creep), speed * (1 + creep)]
    log = _wheels_log(wheels, FREE_AND_DRIVEN, CRUISE_RATE, None)
    c, ppr, bits, pw, br = log["axles"]["a0"]
    log["axles"]["a0"] = (c * (1 + off), ppr, bits, pw, br)
    return log, distance(speed, CRUISE_RATE)


def _two_free_wheels_one_counting_spurious_pulses() -> tuple[Log, np.ndarray]:
    """300 s at a steady 10 m/s from the first sample, 10 Hz: two free-rolling axles, a0
    counting Poisson 20 spurious pulses a second (a seeded rng: 10 % over), a1 declared
    2 % too large (2 % over, jittering as a sound sensor), and two driven ones (a2, a3),
    every wheel on the train's speed, no accelerometer (the 4-axle form of
    ``_a_sensor_miscounts``). Returns the log and the true distance."""
    rate = 10.0
    speed = np.full(round(300.0 * rate) + 1, 10.0)
    log = _wheels_log([speed] * 4, [UNPOWERED, UNPOWERED, POWERED_1, POWERED_2], rate, None)
    c, ppr, bits, pw, br = log["axles"]["a1"]
    log["axles"]["a1"] = (c * 1.02, ppr, bits, pw, br)
    rng = np.random.default_rng(17)
    counts = log["counts"]["a0"]
    steps = np.diff(counts, prepend=counts[0]) + rng.poisson(20.0 / rate, speed.size)
    log["counts"]["a0"] = counts[0] + np.cumsum(steps)
    return log, distance(speed, rate)


def _only_the_causal_lower_bound_differs(ref: Output, without: Output) -> None:
    """Reading 52: nothing but the lower bound changes, and the judgements are the same."""
    _same_but_the_lower_bound(ref, without, "candidate", "axle_distance_raw")
    for key in ("reference_share", "reference_warning", "faulty_from", "jitter_warnings"):
        assert ref.extra[key] == without.extra[key], key
    np.testing.assert_array_equal(ref.extra["shares"], without.extra["shares"])
    w = ref.extra["shares"]
    np.testing.assert_array_equal(
        ref.lo, without.lo - np.where(w > 0, w, 0.0) * np.abs(ref.distance)
    )


def _first_judgement_row(r: np.ndarray, mark: float, m: int) -> int:
    """The first row that is a multiple of ``m`` at or after the row where ``r`` (the
    free-rolling axles' mean count) first reaches ``mark`` (the 20th span's edge)."""
    edge = int(np.argmax(r >= mark))
    return -(-edge // m) * m


def test_the_causal_lower_bound_holds_the_driven_axles_reading_from_the_first_km():
    """docs/fusion.md, Streaming rule 7 (86c6a30, reference reading 52): the cruise log
    (4950 m at 10 Hz) with the only free-rolling axle declared 2 % too large (it
    over-reads 2 %), two sound driven axles. The causal filter follows a0 (1010.6 m fused
    for 990.8 m true at row 830); the check's 20th span of 50 m of a0's count ends where
    it reaches 1000 m (row 827), so the first judgement with 20 factors is at row 830:
    ``s_d`` 0.98038 (the driven wheels read 1 / 1.02 of a0), ``w = 1 - s_d`` 0.01962, in
    force from row 831, warned of at row 830. From there to the end ``w`` stays within
    0.0196-0.0199 (re-judged every second), and the truth is inside the bounds at every
    row from 831 on (the lower bound 16.6 m below it at the end); without the rule
    (``Params.streaming_reference`` False) it is outside on 98 % of the rows, the lower
    bound 83.7 m above it at the end. Nothing but the lower bound changes."""
    log, true = _a_cruise(off=0.02)
    ref = _causal_reference_of(log)
    without = _causal_reference_of(log, Params(streaming_reference=False))
    _only_the_causal_lower_bound_differs(ref, without)
    m = 10
    r = ref.axle_distance_raw[0]
    first = _first_judgement_row(r, 1000.0, m)
    assert first == 830
    changes = ref.extra["reference_share"]
    assert changes[0][0] == first and ref.extra["reference_warning"] == first
    judged = {row: (s_d, w) for row, s_d, w in ref.extra["reference_judgements"]}
    # every multiple of m from m on is a judgement; none with 20 factors before row 830
    assert sorted(judged) == list(range(m, true.size, m))
    assert all(np.isnan(judged[row][0]) for row in range(m, first, m))
    s_d, w = judged[first]
    assert s_d == pytest.approx(1 / 1.02, abs=2e-4) and w == 1 - s_d
    w_rows = ref.extra["shares"]
    assert np.all(w_rows[: first + 1] == 0.0)
    assert w_rows[first + 1] == w
    assert np.all((w_rows[first + 1 :] > 0.0195) & (w_rows[first + 1 :] < 0.0200))
    # the bound holds from the first kilometre's judgement on; without it, it misses
    after = slice(first + 1, true.size)
    assert np.all(ref.lo[after] <= true[after]) and np.all(true <= ref.hi)
    assert true[-1] - ref.lo[-1] == pytest.approx(16.6, abs=0.1)
    assert without.lo[-1] - true[-1] == pytest.approx(83.7, abs=0.1)
    assert ((without.lo > true) | (true > without.hi)).mean() > 0.95


def test_driven_wheels_reading_more_than_the_reference_do_not_widen_the_causal_bound():
    """Reading 52's control: the cruise log with every circumference right and the driven
    wheels creeping 0.5 % (they read more than the free-rolling reference): every
    judgement with 20 factors has ``s_d`` about 1.005 (``1 - s_d < 0``), so ``w`` stays 0
    at every row, nothing is warned of, and the causal filter's result is the one without
    the rule, bit for bit; the truth inside the bounds at every row."""
    log, true = _a_cruise(creep=0.005)
    ref = _causal_reference_of(log)
    without = _causal_reference_of(log, Params(streaming_reference=False))
    _only_the_causal_lower_bound_differs(ref, without)
    judged = [(row, s_d) for row, s_d, _ in ref.extra["reference_judgements"] if s_d == s_d]
    assert judged and judged[0][0] == _first_judgement_row(ref.axle_distance_raw[0], 1000.0, 10)
    assert all(s_d == pytest.approx(1.005, abs=2e-4) for _, s_d in judged)
    assert ref.extra["reference_share"] == [] and ref.extra["reference_warning"] is None
    assert np.all(ref.extra["shares"] == 0.0)
    np.testing.assert_array_equal(ref.lo, without.lo)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)


def test_the_causal_reference_check_starts_again_when_rule_0b_leaves_an_axle_out():
    """Reading 52 with streaming rule 0b (reading 50): two free-rolling axles, a0 counting
    spurious pulses (10 % over) and a1 reading 2 % over, two sound driven ones. Their mean
    ``r`` reads about 6 % over, so from the first judgement with 20 factors (row 950) ``w``
    is about 0.055. The jitter check warns of a0 at its third judgement (row 1600) and
    rule 0b leaves it out from row 1601: no judgement at row 1600, ``w = 0`` from row
    1601, and the check starts again over a1 alone; its 20 spans of 50 m (1000 m of a1's
    count, 98 s at 10.2 m/s) end at row 2582, so the first judgement after the restart
    with 20 factors is at row 2590: ``w`` about 0.0196 (a1's 2 %) from row 2591. The
    factors before the restart are forgotten (with them the median would stay near 5 %)."""
    log, true = _two_free_wheels_one_counting_spurious_pulses()
    ref = _causal_reference_of(log)
    without = _causal_reference_of(log, Params(streaming_reference=False))
    _only_the_causal_lower_bound_differs(ref, without)
    assert ref.extra["faulty_from"] == {0: 1601}
    judged = {row: (s_d, w) for row, s_d, w in ref.extra["reference_judgements"]}
    assert 1600 not in judged and 1590 in judged and 1610 in judged
    w_rows = ref.extra["shares"]
    changes = ref.extra["reference_share"]
    assert changes[0][0] == 950 and ref.extra["reference_warning"] == 950
    assert np.all(w_rows[:951] == 0.0)
    assert np.all((w_rows[951:1601] > 0.054) & (w_rows[951:1601] < 0.057))
    assert (1600, 0.0) in changes
    # after the restart: r is a1's count alone, counted afresh from row 1601
    r1 = ref.axle_distance_raw[1]
    restart = _first_judgement_row(r1, r1[1601] + 1000.0, 10)
    assert restart == 2590
    assert np.all(w_rows[1601 : restart + 1] == 0.0)
    assert all(np.isnan(judged[row][0]) for row in range(1610, restart, 10))
    _, w = judged[restart]
    assert w == pytest.approx(1 - 1 / 1.02, abs=3e-4)
    assert w_rows[restart + 1] == w
    # the truth is inside the bounds at the end again
    assert ref.lo[-1] <= true[-1] <= ref.hi[-1]


def test_the_streaming_share_by_hand():
    """Reading 52's :func:`streaming_share` on hand-made distances (m, one row per 50 m of
    the free-rolling count, so every row is an edge), ``T = 0.2`` s (``m = 5``: judged at
    rows 5, 10, ...). a0 free-rolling, ``50 k``; a1 driven, steps of 45 and 50 m in turn
    (factors 0.9 at odd rows, 1.0 at even ones); a2 driven, steps of 48 m (0.96). Rows
    5-15 have fewer than 20 factors: no judgement changes ``w``. Row 20: a1's 20 factors
    are ten of each, its median of an even count ``(0.9 + 1.0) / 2``; ``s_d`` the median of
    a1's and a2's, ``(0.95 + 0.96) / 2``; ``w = 1 - s_d`` from row 21. Row 25: 13 of a1's
    25 are 0.9, its median 0.9, ``s_d = (0.9 + 0.96) / 2``, from row 26. Row 30: 15 and
    15 again."""
    k = np.arange(31, dtype=np.float64)
    a0 = 50.0 * k
    a1 = np.concatenate([[0.0], np.cumsum(np.where(k[1:] % 2 == 1, 45.0, 50.0))])
    a2 = 48.0 * k
    shares, judged, changes, warned = streaming_share(
        np.array([a0, a1, a2]), [False, True, True], 0.2
    )
    assert [row for row, _, _ in judged] == [5, 10, 15, 20, 25, 30]
    assert all(np.isnan(s_d) and w == 0.0 for _, s_d, w in judged[:3])
    s20 = ((0.9 + 1.0) / 2 + 0.96) / 2
    s25 = (0.9 + 0.96) / 2
    assert judged[3] == (20, s20, 1 - s20)
    assert judged[4] == (25, s25, 1 - s25)
    assert judged[5] == (30, s20, 1 - s20)
    assert changes == [(20, 1 - s20), (25, 1 - s25), (30, 1 - s20)] and warned == 20
    assert shares == [0.0] * 21 + [1 - s20] * 5 + [1 - s25] * 5
    # driven axles that read more: s_d above 1, w 0 at every row, no warning
    shares, _, changes, warned = streaming_share(np.array([a0, 51.0 * k]), [False, True], 0.2)
    assert shares == [0.0] * 31 and changes == [] and warned is None
    # one kind only: no judgement at all
    assert streaming_share(np.array([a1, a2]), [True, True], 0.2)[1] == []
    assert streaming_share(np.array([a0, a1]), [False, False], 0.2)[1] == []


def test_the_streaming_share_span_test_is_strict_and_restarts_by_hand():
    """Reading 52's 25 m test and restart, with fewer factors asked (``count``) to keep the
    rows few, ``T = 0.2`` s (``m = 5``). The free-rolling count 0, 125 (marks 50 and 100 at
    once: edges 1 and 2 at row 1, an empty span), 150 (a span of exactly 25 m: not
    counted, the rule's ``ref_j > 25``), 200, 250, 300: four counted spans, the driven axle
    reading 0.97 of each (12.5 m over the 25 m one); with ``count=4`` judged at row 5 (w
    ``1 - 0.97``), with ``count=5`` nothing (Step 3's inclusive test would count five).
    Restart: a0 and a1 free-rolling (``50 k``), a2 driven at 0.9 (45 m a row) to row 10,
    0.95 (47.5 m a row) after; rule 0b leaves a0 out from row 11: row 5's judgement gives
    ``1 - 0.9``, none at row 10, ``w = 0`` from row 11, the check again from row 11 over
    a1: edges at rows 12-15, four factors of 0.95 by row 15 (the ten of 0.9 forgotten),
    ``1 - 0.95`` from row 16; with a0 the only free-rolling axle, ``w = 0`` for good."""
    r = np.array([0.0, 125.0, 150.0, 200.0, 250.0, 300.0])
    d = np.array([0.0, 121.25, 133.75, 182.25, 230.75, 279.25])
    shares, judged, changes, _ = streaming_share(np.array([r, d]), [False, True], 0.2, count=4)
    assert judged == [(5, 0.97, 1 - 0.97)]
    assert changes == [(5, judged[0][2])] and shares == [0.0] * 6
    _, judged, changes, warned = streaming_share(np.array([r, d]), [False, True], 0.2, count=5)
    assert np.isnan(judged[0][1]) and changes == [] and warned is None
    # the restart
    k = np.arange(21, dtype=np.float64)
    a0 = a1 = 50.0 * k
    a2 = np.where(k <= 10, 45.0 * k, 450.0 + 47.5 * (k - 10))
    y = np.array([a0, a1, a2])
    shares, judged, changes, warned = streaming_share(
        y, [False, False, True], 0.2, leave_out={0: 11}, count=4
    )
    assert [row for row, _, _ in judged] == [5, 15, 20]
    assert changes == [(5, 1 - 0.9), (10, 0.0), (15, 1 - 0.95)] and warned == 5
    assert shares == [0.0] * 6 + [1 - 0.9] * 5 + [0.0] * 5 + [1 - 0.95] * 5
    # without the leave-out the ten factors of 0.9 stay: the median 0.9 at row 15, the
    # mean of 0.9 and 0.95 at row 20 (ten of each)
    _, _, changes, _ = streaming_share(y, [False, False, True], 0.2, count=4)
    assert changes == [(5, 1 - 0.9), (20, 1 - (0.9 + 0.95) / 2)]
    # a0 the only free-rolling axle: after it is left out, w = 0 for good
    shares, judged, changes, _ = streaming_share(
        y[[0, 2]], [False, True], 0.2, leave_out={0: 11}, count=4
    )
    assert [row for row, _, _ in judged] == [5]
    assert changes == [(5, 1 - 0.9), (10, 0.0)] and shares[11:] == [0.0] * 10


@pytest.mark.parametrize(
    "case", ["over-reads", "driven-creep", "rule-0b-restart", "last-row"], ids=lambda c: c
)
def test_the_engine_causal_filter_agrees_on_streaming_rule_7(engine, case):
    """Reading 52's logs (the free-rolling axle 2 % over; the driven wheels creeping 0.5 %;
    a spurious-pulse free-rolling axle that rule 0b leaves out beside one 2 % over; the
    first cut after its first judgement with 20 factors, at its last row): the engine's ``fuse(smooth=False)`` agrees with the reference in every output, its lower
    bound the reference's to 1e-9 (``ATOL``)."""
    if case == "over-reads":
        log, _ = _a_cruise(off=0.02)
    elif case == "driven-creep":
        log, _ = _a_cruise(creep=0.005)
    elif case == "last-row":
        # cut after row 830, the first judgement with 20 factors: made and warned of,
        # widening nothing
        log, _ = _a_cruise(off=0.02)
        log = Log({**log, "counts": {k: v[:831] for k, v in log["counts"].items()}})
    else:
        log, _ = _two_free_wheels_one_counting_spurious_pulses()
    axles, vehicle, fs = engine_inputs(engine, log)
    res = engine.fuse(
        log["counts"], axles, log["rate"], accel=None, vehicle=vehicle, settings=fs, smooth=False
    )
    ref = reference_once(**_inputs_of(engine, log), smooth=False)
    lo_diff = np.abs(np.asarray(res.distance_lo_m) - ref.lo)
    print(
        f"{case}: share changes {ref.extra['reference_share'][:3]}, warned at"
        f" {ref.extra['reference_warning']}, max |lo - ref| {lo_diff.max():.3e} m"
        f" (first > 1e-9 at {int(np.argmax(lo_diff > ATOL)) if (lo_diff > ATOL).any() else None}),"
        f" warnings {list(getattr(res, 'warnings', []))}"
    )
    assert_agrees(res, ref, list(axles))
    if case == "last-row":
        assert ref.extra["reference_warning"] == 830 and np.all(ref.extra["shares"] == 0.0)
    # the warning: once, naming the first judgement's sample with w > 0 (none without)
    said = [w for w in getattr(res, "warnings", []) if "Streaming rule 7" in w]
    warned = ref.extra["reference_warning"]
    assert len(said) == (0 if warned is None else 1), said
    if warned is not None:
        assert f"(by sample {warned};" in said[0], said


def test_streaming_rule_7_streamed_equals_the_causal_fuse(engine):
    """Streaming rule 7: "``fuse(..., smooth=False)`` makes the same judgements from its
    measured distances, so the streamed result equals it": the over-reading cruise log fed
    row by row to a ``TrainOdometer`` (``record=True``, then ``finish()``) equals
    ``fuse(smooth=False)`` in every output, bit for bit, and its lower bound is the
    reference's (to 1e-9)."""
    log, _ = _a_cruise(off=0.02)
    streamed, warnings = stream_with_warnings(engine, log)
    axles, vehicle, fs = engine_inputs(engine, log)
    batch = engine.fuse(
        log["counts"], axles, log["rate"], accel=None, vehicle=vehicle, settings=fs, smooth=False
    )
    print(f"streamed warnings: {warnings}")
    problems = stream_differences(streamed, batch, list(log["axles"]), atol=0)
    assert not problems, "stream != fuse(smooth=False):\n" + "\n".join(problems)
    ref = reference_once(**_inputs_of(engine, log), smooth=False)
    assert np.max(np.abs(np.asarray(streamed.distance_lo_m) - ref.lo)) <= ATOL
    # the unit's warning names the row (from 1) of the reference's judgement (from 0)
    said = [w for w in warnings if "Streaming rule 7" in w]
    assert len(said) == 1 and f"(by row {ref.extra['reference_warning'] + 1};" in said[0], said


def _spans_of_exactly_25_m() -> Log:
    """1 Hz (``m = 5``), 407 rows (about 10 km): a free-rolling axle (a0) and two driven
    ones (a1, a2), pulses of 1/16 m (3.75 m, 60 a revolution: every distance exact in
    floating point). a0 counts 24, 25, 26, 24, 26, 24 m in the first six rows, then 26,
    25, 24, 25 m again and again: its count's edges of 50 m come every 100 m in pairs, the
    first 25 m past its mark and the next exactly 25 m on (spans of 75 and 25 m after the
    first three of 75, 50 and 50 m). The driven wheels count 0.97 of a0 over each span of
    more than 25 m and 1.02 of it over each span of exactly 25 m (between edges, the
    nearest pulse)."""
    steps = [24, 25, 26, 24, 26, 24] + [26, 25, 24, 25] * 100
    r = np.concatenate([[0.0], np.cumsum(steps)])
    edges, top, mark = [0], 0.0, 1
    for k, x in enumerate(r):
        top = max(top, x)
        while top >= 50.0 * mark:
            edges.append(k)
            mark += 1
    driven = np.zeros_like(r)
    for k0, k1 in itertools.pairwise(edges):
        if k1 == k0:
            continue
        factor = 1.02 if r[k1] - r[k0] == 25.0 else 0.97
        driven[k0 + 1 : k1 + 1] = driven[k0] + factor * (r[k0 + 1 : k1 + 1] - r[k0])
    driven[edges[-1] + 1 :] = driven[edges[-1]] + 0.97 * (r[edges[-1] + 1 :] - r[edges[-1]])
    pulses_free = (16 * r).astype(np.int64)
    pulses_driven = np.round(16 * driven).astype(np.int64)
    spec = (3.75, 60, 16, False, True)
    return Log(
        counts={"a0": pulses_free, "a1": pulses_driven, "a2": pulses_driven + 7},
        axles={"a0": spec, "a1": (*spec[:3], True, True), "a2": (*spec[:3], True, True)},
        rate=1.0,
        accel=None,
        a_max=A_MAX,
        d_max=D_MAX,
    )


def test_spans_of_exactly_25_m_are_not_counted_in_the_causal_check():
    """Reading 52's strict 25 m test and its edge at the judgement's own row, on a log:
    ``_spans_of_exactly_25_m``'s spans of more than 25 m give the driven axles factors of
    0.97, its spans of exactly 25 m (not counted: ``ref_j > 25``) would give 1.02. The
    20th counted span ends at row 75, a judgement's row (``m = 5``), and counts there:
    ``w = 1 - 0.97`` from row 76, no judgement before with 20 factors. Read with Step 3's
    inclusive test the 25 m spans would count from row 40 on, and the median of an even
    count of both kinds be 0.995 (no widening)."""
    log = _spans_of_exactly_25_m()
    ref = _causal_reference_of(log)
    judged = [(row, s_d, w) for row, s_d, w in ref.extra["reference_judgements"] if s_d == s_d]
    assert judged[0][0] == 75
    assert all(s_d == 0.97 and w == 1 - 0.97 for _, s_d, w in judged)
    assert ref.extra["reference_share"] == [(75, 1 - 0.97)]
    assert np.all(ref.extra["shares"][:76] == 0.0) and np.all(ref.extra["shares"][76:] == 1 - 0.97)


def test_the_engine_causal_filter_agrees_on_spans_of_exactly_25_m(engine):
    """The log of the test above: the engine's ``fuse(smooth=False)`` agrees with the
    reference in every output, its lower bound the reference's to 1e-9."""
    log = _spans_of_exactly_25_m()
    res, ref = _compare(engine, log, smooth=False)
    lo_diff = np.abs(np.asarray(res.distance_lo_m) - ref.lo)
    print(f"max |lo - ref| {lo_diff.max():.3e} m, warnings {list(res.warnings)}")


# ---------------------------------------------------------------------------------------
# Step 2 rule 7's tolerance on driven axles only (docs/fusion.md 467b85d, reading 53)
# ---------------------------------------------------------------------------------------

#: ``driven_circumference_tolerance`` against ``circumference_tolerance`` (their defaults)
DRIVEN_TOL, FREE_TOL = 0.01, 0.003


def _tolerance_log(specs: list, rate: float = 20.0) -> Log:
    """``LONG_TRIP`` at ``rate`` with every wheel on the train's speed (``_wheels_log``)."""
    speed = speed_profile(LONG_TRIP, rate=rate)
    return _wheels_log([speed] * len(specs), specs, rate, None)


def _with_settings(log: Log, **settings: float) -> Log:
    return Log({**log, "settings": {**log.get("settings", {}), **settings}})


def test_the_tolerance_defaults_are_the_specs():
    """docs/fusion.md Inputs: ``driven_circumference_tolerance`` [0.01] beside
    ``circumference_tolerance`` [0.003], in the reference's ``Params`` and in the
    library's ``FusionSettings``."""
    from slipslide.fusion import FusionSettings

    assert Params().driven_circumference_tolerance == DRIVEN_TOL
    assert Params().circumference_tolerance == FREE_TOL
    assert FusionSettings().driven_circumference_tolerance == DRIVEN_TOL
    assert FusionSettings().circumference_tolerance == FREE_TOL


@SMOOTH_AND_CAUSAL
def test_driven_axles_alone_take_the_driven_tolerance(engine, smooth):
    """Reading 53 on two driven axles (``has_free`` false): the engine agrees with the
    reference with the default tolerance (0.01) and with ``driven_circumference_tolerance``
    0.003 (the bounds as the spec read before 467b85d); the distance is the same, and each
    bound lies ``0.007 D`` further out at every sample with the default (the half-width at
    the end 0.007 x 400 m = 2.8 m wider); ``circumference_tolerance`` changes nothing."""
    log = _tolerance_log([POWERED_1, POWERED_2])
    res, ref = _compare(engine, log, smooth)
    old, ref_old = _compare(
        engine, _with_settings(log, driven_circumference_tolerance=FREE_TOL), smooth
    )
    other, _ = _compare(engine, _with_settings(log, circumference_tolerance=0.02), smooth)
    D = ref.distance
    assert D[-1] > 390.0
    np.testing.assert_array_equal(ref.distance, ref_old.distance)
    wider = (DRIVEN_TOL - FREE_TOL) * np.abs(D)
    np.testing.assert_allclose(ref.hi - ref_old.hi, wider, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ref_old.lo - ref.lo, wider, rtol=0, atol=1e-9)
    half, half_old = (ref.hi - ref.lo) / 2, (ref_old.hi - ref_old.lo) / 2
    assert half[-1] - half_old[-1] == pytest.approx(0.007 * D[-1], abs=1e-9)
    np.testing.assert_allclose(
        np.asarray(res.distance_hi_m) - np.asarray(old.distance_hi_m), wider, rtol=0, atol=1e-9
    )
    np.testing.assert_array_equal(np.asarray(other.distance_hi_m), np.asarray(res.distance_hi_m))
    np.testing.assert_array_equal(np.asarray(other.distance_lo_m), np.asarray(res.distance_lo_m))


@SMOOTH_AND_CAUSAL
def test_with_a_free_rolling_axle_the_driven_tolerance_changes_nothing(engine, smooth):
    """Reading 53's control: a free-rolling axle beside two driven ones (``has_free``):
    ``driven_circumference_tolerance`` 0.05 gives every output of the default, bit for
    bit, in the engine and in the reference, which agree; ``circumference_tolerance`` 0.02
    moves each bound by ``0.017 D``."""
    log = _tolerance_log(FREE_AND_DRIVEN)
    res, ref = _compare(engine, log, smooth)
    odd, ref_odd = _compare(
        engine, _with_settings(log, driven_circumference_tolerance=0.05), smooth
    )
    for name in ("distance_m", "distance_lo_m", "distance_hi_m", "speed_mps"):
        np.testing.assert_array_equal(getattr(odd, name), getattr(res, name), name)
    for name in ("distance", "lo", "hi", "speed", "state", "used"):
        np.testing.assert_array_equal(getattr(ref_odd, name), getattr(ref, name), name)
    _, ref_wide = _compare(engine, _with_settings(log, circumference_tolerance=0.02), smooth)
    wider = (0.02 - FREE_TOL) * np.abs(ref.distance)
    np.testing.assert_allclose(ref_wide.hi - ref.hi, wider, rtol=0, atol=1e-9)


@SMOOTH_AND_CAUSAL
def test_a_dead_free_rolling_axle_is_driven_only_in_the_smoother_alone(engine, smooth):
    """Reading 53, a free-rolling axle (a0) that never counts beside two driven ones: Step
    3 rule 0 leaves it out, so the smoother runs on driven axles only and its bounds take
    ``driven_circumference_tolerance``, the bounds with it at 0.003 ``0.007 D`` nearer.
    The causal filter keeps a0 and ``circumference_tolerance`` until streaming rule 0
    judges it dead (reading 55: at row 140, the driven ones past 10 m) and Step 2 starts
    again from the driven axles, ``has_free`` false: from row 141 on both bounds lie
    ``0.007 (D - M)`` further out (the restart's ``C_lo`` and ``C_hi`` keep what the bounds
    allowed at row 140, ``M`` the driven axles' median count there; the upper one ``0.007
    D`` before f32e200, reading 59, whose start left it below ``M``'s): a0
    never counted, so it is *out* of Step 2's parameters from the restart to the end
    (6bae57c; f076da9's per-row braking test had put it back while the train braked).
    Engine and reference agree either way."""
    log = _tolerance_log(FREE_AND_DRIVEN)
    log["counts"]["a0"] = np.full_like(log["counts"]["a0"], log["counts"]["a0"][0])
    res, ref = _compare(engine, log, smooth)
    old, ref_old = _compare(
        engine, _with_settings(log, driven_circumference_tolerance=FREE_TOL), smooth
    )
    assert ref.distance[-1] > 390.0
    D = np.abs(ref.distance)
    if smooth:
        assert ref.extra["dead"] == [0]
        wider_hi = wider_lo = (DRIVEN_TOL - FREE_TOL) * D
    else:
        assert ref.extra["dead_warnings"] == [(0, 140, 2, 2)]
        r = ref.extra["dead_restarts"][0]
        M = np.median(ref.axle_distance_raw[1:, r])
        np.testing.assert_array_equal(ref.distance, ref_old.distance)
        after = np.arange(D.size) > r
        np.testing.assert_array_equal(ref.extra["dead_out"][0], after)
        # both bounds keep what they allowed at row 140 (the restart's C_lo and C_hi): since
        # f32e200 (reading 59, the start's rest rolling on the median wheel's
        # acceleration; followed at the jerk limit since 70ee100, reading 60) the causal
        # D(140) is 10.94 m (10.79 m set at once, 6.71 m before f32e200), its upper bound
        # 15.31 m (15.11 m, 12.04 m) above the restart's M + base_0 (12.93 m), so C_hi > 0
        # and the upper bound too lies 0.007 (D - M) further out (0.007 D before: C_hi = 0)
        wider_hi = wider_lo = np.where(after, (DRIVEN_TOL - FREE_TOL) * (D - M), 0.0)
        assert ref.hi[r] > M + 2 * max(log["axles"][name][0] / 60 for name in log["axles"])
    np.testing.assert_allclose(ref.hi - ref_old.hi, wider_hi, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ref_old.lo - ref.lo, wider_lo, rtol=0, atol=1e-9)
    engine_wider = np.asarray(res.distance_hi_m) - np.asarray(old.distance_hi_m)
    np.testing.assert_allclose(engine_wider, wider_hi, rtol=0, atol=1e-9)


def test_a_faulty_only_free_wheel_leaves_the_smoother_on_driven_axles():
    """Reading 53 with Step 3 rule 0b: ``_a_sensor_miscounts``'s only free-rolling axle,
    counting spurious pulses, is left out of the batch fusion, whose bounds then take
    ``driven_circumference_tolerance`` (the reference; the engine's agreement is the next
    test's)."""
    log, true = _a_sensor_miscounts("spurious")
    ref = _reference_of(log)
    old = _reference_of(log, params=Params(driven_circumference_tolerance=FREE_TOL))
    assert ref.extra["faulty"] == [0]
    wider = (DRIVEN_TOL - FREE_TOL) * np.abs(ref.distance)
    np.testing.assert_allclose(ref.hi - old.hi, wider, rtol=0, atol=1e-9)
    np.testing.assert_allclose(old.lo - ref.lo, wider, rtol=0, atol=1e-9)
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)


def test_the_engine_agrees_where_rule_0b_leaves_the_only_free_wheel_out(engine):
    """The log of the test above, batch: engine and reference agree in every output."""
    log, _ = _a_sensor_miscounts("spurious")
    res, ref = _compare(engine, log, smooth=True)
    assert list(res.faulty) == ["a0"] and ref.extra["faulty"] == [0]


def test_the_tolerance_switches_the_row_after_streaming_rule_0b_leaves_the_free_wheel_out(
    engine,
):
    """Reading 53 in the causal filter: the log of
    ``test_the_causal_filter_leaves_out_a_free_wheel_its_jitter_check_flags``, whose only
    free-rolling axle a0 streaming rule 0b leaves out from row 3201 on. Engine and
    reference agree (``fuse(smooth=False)``); against ``driven_circumference_tolerance``
    0.003 nothing differs up to row 3200, and from row 3201 on each bound lies
    ``0.007 D(k)`` further out, streamed (``TrainOdometer``) too (``D(k)`` the whole
    distance, 1.6 km there: 11 m)."""
    log, _ = _a_sensor_miscounts("spurious", rate=20.0, seconds=200.0)
    res, ref = _compare(engine, log, smooth=False)
    old, ref_old = _compare(
        engine, _with_settings(log, driven_circumference_tolerance=FREE_TOL), smooth=False
    )
    r = 3200
    assert ref.extra["faulty_from"] == {0: r + 1}
    for name in ("distance", "speed", "state", "used"):
        np.testing.assert_array_equal(getattr(ref, name), getattr(ref_old, name), name)
    np.testing.assert_array_equal(ref.lo[: r + 1], ref_old.lo[: r + 1])
    np.testing.assert_array_equal(ref.hi[: r + 1], ref_old.hi[: r + 1])
    wider = (DRIVEN_TOL - FREE_TOL) * np.abs(ref.distance[r + 1 :])
    np.testing.assert_allclose(ref.hi[r + 1 :] - ref_old.hi[r + 1 :], wider, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ref_old.lo[r + 1 :] - ref.lo[r + 1 :], wider, rtol=0, atol=1e-9)
    assert wider[0] > 11.0
    engine_wider = np.asarray(res.distance_hi_m) - np.asarray(old.distance_hi_m)
    np.testing.assert_allclose(engine_wider[: r + 1], 0.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(engine_wider[r + 1 :], wider, rtol=0, atol=1e-9)
    # the streaming unit (TrainOdometer) makes the same switch at the same row
    streamed = stream(engine, log)
    for got, want in ((streamed.distance_lo_m, ref.lo), (streamed.distance_hi_m, ref.hi)):
        assert np.max(np.abs(np.asarray(got) - want)) <= ATOL


# ---------------------------------------------------------------------------------------
# Streaming rule 0, dead sensors (docs/fusion.md 68e7eb2, amended f076da9 and 6bae57c;
# reading 55)
# ---------------------------------------------------------------------------------------

#: 20 Hz (``m = 20``): three runs to 8 m/s, each with a stop of 6 s, 102 s, 432 m
DEAD_RATE = 20.0
THREE_STOPS = [(2.0, 0.0), (8.0, 1.0), (10.0, 0.0), (8.0, -1.0), (6.0, 0.0)] * 3
#: a start from rest, two runs with a stop between them (76 s, 444 m)
TWO_RUNS = [
    (2.0, 0.0),
    (10.0, 1.0),
    (20.0, 0.0),
    (10.0, -1.0),
    (5.0, 0.0),
    (8.0, 1.0),
    (10.0, 0.0),
    (8.0, -1.0),
    (3.0, 0.0),
]


def _frozen(counts: np.ndarray, k0: int, k1: int | None = None) -> np.ndarray:
    """``counts`` with no pulse from row ``k0`` (to ``k1``, after which it counts again
    from the count it held: the pulses in between lost)."""
    out = counts.copy()
    out[k0:] = counts[k0]
    if k1 is not None:
        out[k1:] = counts[k1:] - counts[k1] + counts[k0]
    return out


def _a_free_sensor_that_never_counts() -> tuple[Log, np.ndarray]:
    """(a) A driven axle (a0) beside a free-rolling one (a1) whose sensor never counts,
    ``TWO_RUNS`` from rest at 20 Hz, no accelerometer."""
    speed = speed_profile(TWO_RUNS, rate=DEAD_RATE)
    log = _wheels_log([speed, speed], [POWERED_1, UNPOWERED], DEAD_RATE, None)
    log["counts"]["a1"] = _frozen(log["counts"]["a1"], 0)
    return log, distance(speed, DEAD_RATE)


def _a_free_sensor_dies_mid_run(free_axles: int) -> tuple[Log, np.ndarray]:
    """(b) ``THREE_STOPS`` at 20 Hz: the free-rolling sensor a0 gives no pulse from 40 s
    on (in the second run, at 8 m/s); beside it a driven axle, and with ``free_axles`` 2
    a sound free-rolling one (a1) before it (the driven one last)."""
    speed = speed_profile(THREE_STOPS, rate=DEAD_RATE)
    specs = [UNPOWERED, POWERED_1] if free_axles == 1 else [UNPOWERED, (3.01, 60, False), POWERED_1]
    log = _wheels_log([speed] * len(specs), specs, DEAD_RATE, None)
    log["counts"]["a0"] = _frozen(log["counts"]["a0"], round(40.0 * DEAD_RATE))
    return log, distance(speed, DEAD_RATE)


def _a_free_sensor_dies_braking() -> tuple[Log, np.ndarray]:
    """(e) ``THREE_STOPS`` at 20 Hz, a free-rolling sensor a0 beside a driven axle a1: a0
    gives no pulse from 22 s on (as the train brakes at 1 m/s^2 to the first stop, at 6
    m/s), through the stop and to the end."""
    speed = speed_profile(THREE_STOPS, rate=DEAD_RATE)
    log = _wheels_log([speed, speed], [UNPOWERED, POWERED_1], DEAD_RATE, None)
    log["counts"]["a0"] = _frozen(log["counts"]["a0"], round(22.0 * DEAD_RATE))
    return log, distance(speed, DEAD_RATE)


def _a_free_bogie_dead_for_30_s() -> tuple[Log, np.ndarray]:
    """(c) ``THREE_STOPS`` at 20 Hz on four axles, a free-rolling bogie (a0, a1) and two
    driven ones (a2, a3): the bogie's sensors give no pulse for the first 30 s (the train
    starts, stops and starts again), then count again."""
    return _a_free_bogie_silent(THREE_STOPS, DEAD_RATE, 30.0)


def _a_free_bogie_silent(profile: Any, rate: float, seconds: float) -> tuple[Log, np.ndarray]:
    """``profile`` at ``rate`` on four axles, a free-rolling bogie (a0, a1) and two driven
    ones (a2, a3), the bogie's sensors giving no pulse for the first ``seconds``."""
    speed = speed_profile(profile, rate=rate)
    specs = [UNPOWERED, (3.01, 60, False), POWERED_1, POWERED_2]
    log = _wheels_log([speed] * 4, specs, rate, None)
    for name in ("a0", "a1"):
        log["counts"][name] = _frozen(log["counts"][name], 0, round(seconds * rate))
    return log, distance(speed, rate)


def _a_sensor_chatters_at_the_stops() -> tuple[Log, np.ndarray]:
    """(d) ``THREE_STOPS`` at 20 Hz on three axles (free a0, a1, driven a2): a0 counts
    Poisson 30 spurious pulses a second wherever the train stands (1.5 m/s of counting:
    30 m over the log), and a1, a2 count nothing there."""
    speed = speed_profile(THREE_STOPS, rate=DEAD_RATE)
    log = _wheels_log([speed] * 3, [UNPOWERED, (3.01, 60, False), POWERED_1], DEAD_RATE, None)
    rng = np.random.default_rng(5)
    counts = log["counts"]["a0"]
    steps = np.diff(counts, prepend=counts[0])
    steps = steps + np.where(speed < 0.05, rng.poisson(30.0 / DEAD_RATE, speed.size), 0)
    log["counts"]["a0"] = counts[0] + np.cumsum(steps)
    return log, distance(speed, DEAD_RATE)


def _without_rule_0(log: Log) -> Output:
    return _causal_reference_of(log, Params(streaming_dead=False))


def test_the_dead_sensor_judgements_by_hand():
    """Reading 55's judgements (:func:`streaming_dead`) on measured distances by hand,
    ``T = 0.2`` (``m = 5``: judged at rows 5, 10, ..): the rows ``c_j``, more than 10 m
    (strict), the majority of the others not dead as they were before the row, alive
    again once counted, and the start (``c_j = 0``: Step 2 starts again). The changes are
    row ``r + 1`` -> (dead, restart, out): here every dead axle is out at once (it never
    counted, or its ``c_j`` is before ``4m``, where the train does not brake); the next
    test has the braking."""
    T, n = 0.2, 41
    rows = np.arange(n, dtype=np.float64)
    a, b = rows.copy(), np.zeros(n)  # a runs 1 m a row from the first; b never counts
    c = np.minimum(rows, 12.0)  # c counts to row 12, then stands
    # two axles: a has run 10 m at row 10 (not more), 15 m at row 15: b dead from row 16,
    # and since it never counted, Step 2 starts again after row 15 (b out: c_b = 0)
    changes, warnings, judgements = streaming_dead([a, b], T)
    assert warnings == [(1, 15, 1, 1)]
    assert changes == {16: (frozenset({1}), True, frozenset({1}))}
    assert judgements == [(15, frozenset({1}), True)]
    # three axles: at row 15 both of b's others ran more than 10 m since c_b = 0 (a 15 m,
    # c 12 m); c last counted at row 15 (y_c(15) = 12 != y_c(10) = 10), so c_c = 15, and
    # at row 30 its one other not dead (a; b is dead) has run 15 m since: dead, no
    # restart, out at once (row 15 < 4m = 20: the train did not brake at c_c)
    changes, warnings, judgements = streaming_dead([a, b, c], T)
    assert warnings == [(1, 15, 2, 2), (2, 30, 1, 1)]
    assert changes == {
        16: (frozenset({1}), True, frozenset({1})),
        31: (frozenset({1, 2}), False, frozenset({1, 2})),
    }
    assert judgements == [(15, frozenset({1}), True), (30, frozenset({1, 2}), False)]
    # b counts from row 33: alive from the judgement at row 35 on (row 36), no longer out;
    # c stays dead and out
    b2 = np.where(rows >= 33, rows - 33, 0.0)
    changes, warnings, _ = streaming_dead([a, b2, c], T)
    assert changes[36] == (frozenset({2}), False, frozenset({2})) and len(changes) == 3
    assert warnings == [(1, 15, 2, 2), (2, 30, 1, 1)]  # warned once each
    # one sensor that counts while the others stand does not make them dead: each of b
    # and the third has one of its two others (a) past 10 m, not more than half
    changes, warnings, _ = streaming_dead([a, b, np.zeros(n)], T)
    assert changes == {} and warnings == []
    # rule 0b's left-out axle is not one of the fusion's: the third out from row 16 (its
    # judgement at row 15 comes after rule 0's there), b's others at row 15 are a and the
    # third, at row 20 a alone
    changes, _, _ = streaming_dead([a, b, np.zeros(n)], T, leave_out={2: 16})
    assert changes == {21: (frozenset({1}), True, frozenset({1}))}
    # fewer than two axles: no check
    assert streaming_dead([a], T) == ({}, [], [])


def test_the_dead_axles_out_of_step_2s_parameters_by_hand():
    """Streaming rule 0's *out* axles (docs/fusion.md 6bae57c; reading 55) by hand, ``T =
    0.2`` (``m = 5``, ``m T = 1 s``: the train brakes at a judgement row ``r >= 20`` where
    the median over the axles not dead before the row that counted there of ``(y(r) - y(r
    - 5)) - (y(r - 15) - y(r - 20))`` is below ``-3 braking_accel`` m, -0.3 m). Five axles
    on one train: 2 m a row to row 40, braking (``s^2 / 32`` m less, ``s`` rows since 40) to
    a stop at row 72, standing to row 90, then starting (``(t - 90)^2 / 32`` m). a and e
    are sound; d gives no pulse after row 20 (at cruise); b and c lock after row 45 (as
    the train brakes), and b counts again as the train starts (from row 90, the pulses
    lost), c does not.

    - d: ``c_d = 20``, dead at row 30 (its others ran 20 m since): the train did not brake
      at row 20 (0 m), so d is out from row 31 at once.
    - b, c: ``c = 45``, where the train brakes (``9.21875 - 10 = -0.78125 < -0.3``); both
      dead at row 55 (two of their three others not dead, a and e, ran 13.75 m) and held
      in Step 2's parameters (not out). The train moves at rows 60-75 (a, e count), stands
      at 80, 85, 90 (none of a, e counts), moves at 95: b has counted again there (alive,
      never out), c, dead through the stop, is out from row 96 on.
    - ``held`` False (every dead axle out, as at 68e7eb2): b and c out from row 56; and
      "below" is strict: ``braking_accel`` 0.26 still brakes at row 45 (-0.78 m), 0.261
      (-0.783 m) does not, which makes b and c out at once."""
    T, n = 0.2, 101
    t = np.arange(n, dtype=np.float64)
    s = np.clip(t - 40, 0, 32)
    x = np.where(t <= 40, 2 * t, 80 + 2 * s - s**2 / 32) + np.clip(t - 90, 0, None) ** 2 / 32
    assert x[45] == 89.21875 and x[55] - x[45] == 13.75 and x[72] == x[90] == 112.0
    c = x[np.minimum(np.arange(n), 45)]
    b = np.where(t >= 90, x - (x[90] - x[45]), c)
    d = x[np.minimum(np.arange(n), 20)]
    y = [x, b, c, d, x.copy()]
    dead_d, dead_bcd, dead_cd = frozenset({3}), frozenset({1, 2, 3}), frozenset({2, 3})
    changes, warnings, judgements = streaming_dead(y, T)
    assert warnings == [(3, 30, 4, 4), (1, 55, 2, 3), (2, 55, 2, 3)]
    assert judgements == [(30, dead_d, False), (55, dead_bcd, False), (95, dead_cd, False)]
    assert changes == {
        31: (dead_d, False, dead_d),
        56: (dead_bcd, False, dead_d),  # b and c held: the train braked at row 45
        96: (dead_cd, False, dead_cd),  # b alive again; c out once the train moves again
    }
    every_out = {31: (dead_d, False, dead_d), 56: (dead_bcd, False, dead_bcd), 96: changes[96]}
    assert streaming_dead(y, T, held=False)[0] == every_out
    assert streaming_dead(y, T, braking_accel=0.26)[0] == changes
    assert streaming_dead(y, T, braking_accel=0.261)[0] == every_out


def test_a_free_sensor_that_never_counts_is_dead_and_the_estimate_follows_the_driven_axle():
    """(a) Streaming rule 0 at the start: a free-rolling sensor that never counts beside a
    driven axle. Without the rule the causal filter prefers it and holds the estimate at
    its standstill as the train starts (18.6 m off); with it the free axle is judged dead
    at row 140 (the driven one ran 10 m), Step 2 starts again from the driven axle's count
    (``D = M``), and the estimate follows the driven axle, the truth inside the bounds
    from the restart on. The dead axle is never used after, in state 2, and warned of
    once. It never counted (``c_j = 0``), so it is *out* of Step 2's parameters from the
    restart on (6bae57c): the driven axle's alone, as every dead axle was at 68e7eb2
    (bit for bit), 0.03 m off at the end (f076da9's per-row braking test made it 8.2 m
    over)."""
    log, true = _a_free_sensor_that_never_counts()
    ref = _causal_reference_of(log)
    off = _without_rule_0(log)
    as_68e7eb2 = _causal_reference_of(log, Params(streaming_dead_held=False))
    assert ref.extra["dead_warnings"] == [(1, 140, 1, 1)]
    r = ref.extra["dead_restarts"][0]
    assert ref.extra["dead_restarts"] == [140]
    after = slice(r + 1, None)
    assert ref.extra["dead_rows"][1, after].all() and not ref.extra["dead_rows"][1, : r + 1].any()
    assert not ref.used[1, after].any() and np.all(ref.state[1, after] == SLIDE)
    np.testing.assert_array_equal(ref.extra["dead_out"], ref.extra["dead_rows"])
    assert ref.used[0, after].all()
    # D = M: the driven axle's count at row r (the median of the one axle not dead)
    y0 = POWERED_1[0] / POWERED_1[1] * (log["counts"]["a0"] - log["counts"]["a0"][0])
    assert ref.distance[r + 1] - ref.distance[r] > 8.0  # the estimate stood until then
    assert abs(ref.distance[r + 1] - y0[r]) < 0.5
    np.testing.assert_array_equal(ref.distance[: r + 1], off.distance[: r + 1])
    assert true[-1] > 440.0
    np.testing.assert_array_equal(ref.distance, as_68e7eb2.distance)
    assert abs(ref.distance[-1] - true[-1]) < 0.1, ref.distance[-1] - true[-1]
    assert abs(off.distance[-1] - true[-1]) > 5.0  # what the rule mends
    assert np.all(ref.lo[after] <= true[after]) and np.all(true[after] <= ref.hi[after])
    # the bounds keep what they allowed: at the restart the lower bound stays as low
    assert ref.lo[r + 1] <= ref.lo[r] + 0.5


@pytest.mark.parametrize("free_axles", [1, 2], ids=["beside-a-driven-axle", "of-two-free"])
def test_a_free_sensor_that_dies_mid_run_is_never_used_after_it_is_judged_dead(free_axles):
    """(b) A free-rolling sensor gives no pulse from 40 s on, on a run with three stops.
    Without the rule the causal filter takes it back at each stop (it agrees with every
    wheel while the train stands) and, preferring it, holds the train standing as it
    starts again (beside one driven axle: 30.7 m off, the truth outside the bounds); with
    it the axle is dead from the row after its judgement to the end, never used nor a
    candidate, and the estimate follows the others, the truth inside the bounds at every
    row: 0.09 m off beside a sound free-rolling axle, 1.9 m beside the driven axle alone.
    It dies at cruise (the train did not brake at its ``c_j``), so it is *out* of Step 2's
    parameters from the row after its judgement (6bae57c), as every dead axle was at
    68e7eb2, bit for bit (f076da9's per-row braking test made it 6.8 m beside the driven
    axle)."""
    log, true = _a_free_sensor_dies_mid_run(free_axles)
    ref = _causal_reference_of(log)
    off = _without_rule_0(log)
    as_68e7eb2 = _causal_reference_of(log, Params(streaming_dead_held=False))
    [(axle, r, ran, others)] = ref.extra["dead_warnings"]
    assert axle == 0 and ran == others == free_axles
    assert 40.0 * DEAD_RATE < r < 50.0 * DEAD_RATE and r % round(DEAD_RATE) == 0
    assert ref.extra["dead_restarts"] == []  # it counted before: no restart
    after = slice(r + 1, None)
    assert ref.extra["dead_rows"][0, after].all() and not ref.extra["dead_rows"][0, : r + 1].any()
    assert not ref.used[0, after].any() and not ref.candidate[0, after].any()
    assert np.all(ref.state[0, after] == SLIDE)
    assert off.used[0, after].any()  # taken back at a stop without the rule
    np.testing.assert_array_equal(ref.distance[: r + 1], off.distance[: r + 1])
    np.testing.assert_array_equal(ref.extra["dead_out"], ref.extra["dead_rows"])
    np.testing.assert_array_equal(ref.distance, as_68e7eb2.distance)
    error = np.max(np.abs(ref.distance - true))
    assert error < (2.5 if free_axles == 1 else 0.2), error
    # (reading 57: with two free-rolling axles the at-rest median already keeps the dead
    # one from moving the train at the stops, and the two give the same distance)
    assert error <= np.max(np.abs(off.distance - true))
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)


def test_a_free_bogie_dead_through_the_start_is_taken_back_once_it_counts():
    """(c) A free-rolling bogie (a0, a1) gives no pulse for the first 30 s beside two
    driven axles: both are judged dead at row 140 together (each has two of its three
    others past 10 m), Step 2 starts again from the driven axles (``has_free`` false: the
    reference, not stand-ins), and once they count again (from 30 s, in the first stop:
    from the second start) they are alive from the next judgement on and taken back (used
    again). Without the rule the estimate stood through the first start (15.4 m off);
    with it 0.02 m off at the end. The bogie never counted (``c_j = 0``), so it is *out*
    of Step 2's parameters while dead (6bae57c), as every dead axle was at 68e7eb2, bit
    for bit (f076da9's per-row braking test, all four axles' parameters while the train
    braked to the first stop, made it 8.1 m over)."""
    log, true = _a_free_bogie_dead_for_30_s()
    ref = _causal_reference_of(log)
    off = _without_rule_0(log)
    as_68e7eb2 = _causal_reference_of(log, Params(streaming_dead_held=False))
    assert ref.extra["dead_warnings"] == [(0, 140, 2, 3), (1, 140, 2, 3)]
    assert ref.extra["dead_restarts"] == [140]
    # they stop at 28 s: their first pulse as the train starts again, from 34 s; alive
    # from the judgement row after it (a multiple of m = 20)
    m = round(DEAD_RATE)
    first = int(np.flatnonzero(log["counts"]["a0"] != log["counts"]["a0"][0])[0])
    back = -(-first // m) * m
    assert 34.0 * DEAD_RATE < first < back <= 37.0 * DEAD_RATE
    assert ref.extra["dead_judgements"] == [
        (140, frozenset({0, 1}), True),
        (back, frozenset(), False),
    ]
    dead = ref.extra["dead_rows"][:2]
    assert dead[:, 141 : back + 1].all() and not dead[:, back + 1 :].any()
    assert not ref.used[:2, 141 : back + 1].any()
    np.testing.assert_array_equal(ref.extra["dead_out"], ref.extra["dead_rows"])
    assert ref.used[2:, 141 : back + 1].any(axis=0).all()  # the driven axles carry it
    np.testing.assert_array_equal(ref.distance, as_68e7eb2.distance)
    # taken back: used again soon after, and the free-rolling axles are the used set
    later = slice(back + round(10 * DEAD_RATE), None)
    assert ref.used[0, later].mean() > 0.95 and ref.used[1, later].mean() > 0.95
    assert abs(ref.distance[-1] - true[-1]) < 0.1, ref.distance[-1] - true[-1]
    assert abs(off.distance[-1] - true[-1]) > 2.0
    assert np.all(ref.lo[141:] <= true[141:]) and np.all(true[141:] <= ref.hi[141:])


def test_a_free_sensor_that_stops_as_the_train_brakes_is_out_once_it_moves_again():
    """(e) Streaming rule 0's *out* (6bae57c): a free-rolling sensor that gives no pulse
    from 22 s on, as the train brakes to the first stop, beside a driven axle. Its last
    judgement row that counted is ``c_0 = 440``, where the train brakes (the driven axle's
    last second 1 m/s slower than the one 3 s before it: below -0.3 m); it is judged dead at
    row 500 (the driven axle ran 10 m) but held in Step 2's parameters (``has_free``, the
    driven axle a stand-in): a free wheel that stops as the train brakes is most often
    locked. The train stands at the judgements of rows 580-700 and moves at row 720 with
    a0 still dead: a0 is out from row 721 to the end (the driven axle the reference). The
    estimate differs from every dead axle out (``Params.streaming_dead_held`` False, as at
    68e7eb2) from row 525 on: 1.25 m short at the end against 0.60 m, the truth inside the
    bounds either way; without the rule 19.8 m off."""
    log, true = _a_free_sensor_dies_braking()
    ref = _causal_reference_of(log)
    every_out = _causal_reference_of(log, Params(streaming_dead_held=False))
    off = _without_rule_0(log)
    assert ref.extra["dead_judgements"] == [(500, frozenset({0}), False)]
    after = np.arange(true.size) > 500
    np.testing.assert_array_equal(ref.extra["dead_rows"][0], after)
    np.testing.assert_array_equal(ref.extra["dead_out"][0], np.arange(true.size) > 720)
    np.testing.assert_array_equal(every_out.extra["dead_out"][0], after)
    assert not ref.used[0, after].any() and not ref.candidate[0, after].any()
    differ = np.flatnonzero(ref.distance != every_out.distance)
    assert differ[0] == 525
    error = ref.distance[-1] - true[-1]
    assert -1.4 < error < -1.1, error
    assert abs(every_out.distance[-1] - true[-1]) < 0.7
    assert np.max(np.abs(off.distance - true)) > 15.0
    for out in (ref, every_out):
        assert np.all(out.lo <= true) and np.all(true <= out.hi)


def test_a_sensor_that_counts_while_the_train_stands_does_not_make_the_others_dead():
    """(d) The control: one free-rolling sensor of three counts 30 spurious pulses a
    second at every stop (30 m over the log) while the others count nothing there. At
    each judgement in a stop the others have one of their two others past 10 m, not more
    than half: nothing is dead, nothing warned of, and the causal filter is the same as
    without the rule, bit for bit."""
    log, _ = _a_sensor_chatters_at_the_stops()
    ref = _causal_reference_of(log)
    off = _without_rule_0(log)
    c, ppr, *_ = log["axles"]["a0"]
    counts = log["counts"]["a0"]
    assert (
        c / ppr * (counts[-1] - counts[0])
        - distance(speed_profile(THREE_STOPS, rate=DEAD_RATE), DEAD_RATE)[-1]
        > 20.0
    )
    assert ref.extra["dead_warnings"] == [] and ref.extra["dead_judgements"] == []
    assert not ref.extra["dead_rows"].any()
    for name in ("distance", "speed", "lo", "hi", "state", "used", "scales"):
        np.testing.assert_array_equal(getattr(ref, name), getattr(off, name), name)


def _dead_sensor_cases() -> dict[str, Any]:
    return {
        "never-counts": _a_free_sensor_that_never_counts,
        "dies-mid-run": functools.partial(_a_free_sensor_dies_mid_run, 1),
        "dies-mid-run-of-two-free": functools.partial(_a_free_sensor_dies_mid_run, 2),
        "bogie-dead-for-30-s": _a_free_bogie_dead_for_30_s,
        "dies-braking": _a_free_sensor_dies_braking,
    }


@pytest.mark.parametrize("case", list(_dead_sensor_cases()))
def test_crosscheck_the_engine_causal_filter_agrees_on_streaming_rule_0(engine, case):
    """THE CROSS-CHECK of streaming rule 0 against the compiled engine: on logs (a)-(c)
    and (e) above the reference (written from docs/fusion.md alone) equals
    ``fuse(counts, axles, rate, smooth=False)``: distance, speed and both bounds to 1e-9
    relative (and 1e-9 m absolute), every axle's state and used flag exactly. It fails
    while the engine does not implement the rule (docs/fusion.md 68e7eb2, amended
    f076da9: a dead axle not in rule 2b's ``G``; and 6bae57c: Step 2's parameters those of
    the fusion's axles not *out*: in (a)-(c) every dead axle out at once, in (e) held
    until the train has stood and moves again)."""
    log, _ = _dead_sensor_cases()[case]()
    axles, vehicle, fs = engine_inputs(engine, log)
    res = engine.fuse(
        log["counts"], axles, log["rate"], accel=None, vehicle=vehicle, settings=fs, smooth=False
    )
    ref = fuse_reference(
        **reference_inputs(log["counts"], axles, log["rate"], None, vehicle, fs), smooth=False
    )
    problems = []
    for label, got, want in (
        ("distance_m", res.distance_m, ref.distance),
        ("speed_mps", res.speed_mps, ref.speed),
        ("distance_lo_m", res.distance_lo_m, ref.lo),
        ("distance_hi_m", res.distance_hi_m, ref.hi),
    ):
        got = np.asarray(got)
        bad = ~(np.abs(got - want) <= 1e-9 * np.maximum(1.0, np.abs(want)))
        if bad.any():
            k = int(np.argmax(bad))
            problems.append(f"{label}: {int(bad.sum())} rows, first {k}: {got[k]!r} vs {want[k]!r}")
    for i, name in enumerate(axles):
        for label, got, want in (
            ("state", res.state[name], ref.state[i]),
            ("used", res.used[name], ref.used[i]),
        ):
            bad = np.asarray(got) != want
            if bad.any():
                k = int(np.argmax(bad))
                problems.append(f"{label}[{name}]: {int(bad.sum())} rows, first {k}")
    assert not problems, "engine != reference:\n" + "\n".join(problems)


def test_a_relock_does_not_take_a_dead_axle_back(engine):
    """Streaming rule 0 amended (f076da9): a dead axle is not in rule 2b's group ``G``. On
    ``_free_axles_lock_under_an_emergency_brake``'s log (with the long coast) both
    free-rolling wheels, locked, are judged dead (a2 at row 400, a3 at row 450); they
    stopped counting as the train braked and the log ends at the stop, so neither is ever
    *out* (6bae57c: Step 2's parameters all four axles' to the end). At the
    relock at the stop (row 1160) the two dead wheels, standing as the train does, lie
    within a gate of ``V_r``: read as 68e7eb2 was (``Params.streaming_dead_in_relock``) they
    are adhered and candidates at that row and, free-rolling, the used set, the driven
    axles left out; now they stay standing, no candidate, and the driven axles are used.
    The engine (``fuse(smooth=False)``) follows the amendment."""
    log, true = _free_axles_lock_under_an_emergency_brake()
    log = _long_coast(log)
    inputs = _inputs_of(engine, log)
    ref = reference_once(**inputs, smooth=False)
    as_68e7eb2 = reference_once(**_switched(inputs, streaming_dead_in_relock=True), smooth=False)
    assert ref.extra["dead_judgements"] == [
        (400, frozenset({2}), False),
        (450, frozenset({2, 3}), False),
    ]
    assert not ref.extra["dead_out"].any()
    k = 1160
    differ = (ref.state != as_68e7eb2.state).any(axis=0) | (ref.used != as_68e7eb2.used).any(axis=0)
    assert int(np.argmax(differ)) == k
    np.testing.assert_array_equal(as_68e7eb2.state[:, k], [ADHERED] * 4)
    np.testing.assert_array_equal(as_68e7eb2.used[:, k], [False, False, True, True])
    np.testing.assert_array_equal(ref.state[:, k], [ADHERED, ADHERED, SLIDE, SLIDE])
    np.testing.assert_array_equal(ref.used[:, k], [True, True, False, False])
    assert not ref.candidate[2:, k].any() and as_68e7eb2.candidate[2:, k].all()
    assert not (ref.candidate & ref.extra["dead_rows"]).any()
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    res, _ = _compare(engine, log, smooth=False)
    np.testing.assert_array_equal(np.asarray(res.used["a2"]), ref.used[2])


# ---------------------------------------------------------------------------------------
# Step 2 rule 2, the sticky rest (docs/fusion.md a1df02e, 8e8087a, 1620312; reference
# readings 56, 57)
# ---------------------------------------------------------------------------------------

#: rest 2 s, 0.8 m/s^2 to 8 m/s, cruise 5 s, brake at 0.8 m/s^2 to a stop, stand 25 s,
#: start again at 0.8 m/s^2 and cruise (55 s)
STOP_AND_GO = [
    (2.0, 0.0),
    (10.0, 0.8),
    (5.0, 0.0),
    (10.0, -0.8),
    (25.0, 0.0),
    (10.0, 0.8),
    (3.0, 0.0),
]
#: (name, axle specs, the free-rolling axle that chatters while the train stands)
STAND_AXLES = {
    "two-free-one-driven": ([UNPOWERED, (3.01, 60, False), POWERED_1], 1),
    "one-free-two-driven": ([UNPOWERED, POWERED_1, POWERED_2], 0),
}
STAND_CASES = [
    pytest.param(rate, axles, smooth, id=f"{axles}-{rate:g}hz-{'smoother' if smooth else 'causal'}")
    for rate in (10.0, 50.0)
    for axles in STAND_AXLES
    for smooth in (False, True)
]


def _a_train_stands(
    rate: float, axles: str, chatter: bool, seed: int = 5
) -> tuple[Log, np.ndarray, np.ndarray, int]:
    """``STOP_AND_GO`` on ``STAND_AXLES[axles]`` (every wheel on the train's speed, no
    accelerometer); with ``chatter`` its chattering free-rolling axle counts Poisson 3
    spurious pulses a second (0.05 m a pulse) while the train stands between the two runs,
    and only then. Returns the log, the true distance, the samples of that stand (the train's
    speed exactly 0) and the chattering axle."""
    specs, bad = STAND_AXLES[axles]
    speed = speed_profile(STOP_AND_GO, rate=rate)
    log = _wheels_log([speed] * len(specs), specs, rate, None)
    still = np.flatnonzero(speed == 0.0)
    stand = still[still > np.argmax(speed > 0.0)]
    if chatter:
        name = f"a{bad}"
        counts = log["counts"][name]
        extra = np.zeros(speed.size, dtype=np.int64)
        extra[stand] = np.random.default_rng(seed).poisson(3.0 / rate, stand.size)
        log["counts"][name] = counts + np.cumsum(extra)
    return log, distance(speed, rate), stand, bad


@pytest.mark.parametrize(("rate", "axles", "smooth"), STAND_CASES)
def test_a_wheel_that_turns_while_the_train_stands_is_left_out(rate, axles, smooth):
    """docs/fusion.md a1df02e, 8e8087a (reference readings 56, 57): a train brakes to a
    stop, stands 25 s and starts again, while one free-rolling sensor counts about 3
    spurious pulses a second (0.15 m/s) as it stands. The train (three axles) is at rest
    until half of its axles have turned ``standstill_turn_m`` + a pulse, and moves as its
    median wheel: the distance over the stand grows by less than a pulse (measured: 0.02 m
    at most); at rest ``c_i = 0``, so the chattering axle is flagged by ``turning_i`` once
    it has turned twice 0.35 m (4.1 s into the stand at 10 Hz, 5.3-5.5 s at 50 Hz; at
    10 Hz its observer's spikes flag it fast now and then from 2.2 s) and left out from
    then to its end; no sound axle is ever flagged. The smoother leaves it out over the
    whole stand. Before a1df02e (measured at reading 56 with a switch since removed) the
    chattering wheel, the only one rolling, ended each sample's rest, and with one
    free-rolling axle beside two driven ones it took the used set and the distance with
    it (causal 1.6 m at 10 Hz, 2.9 m at 50 Hz over the stand, the driven axles flagged)."""
    log, true, stand, bad = _a_train_stands(rate, axles, chatter=True)
    ref = _reference_of(log, smooth=smooth)
    k0, k1 = int(stand[0]), int(stand[-1])
    pulse = max(c / ppr for c, ppr, *_ in log["axles"].values())
    grown = ref.distance[k1] - ref.distance[k0]
    assert abs(grown) < pulse, grown
    assert abs(ref.distance[-1] - true[-1]) < 2 * pulse
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    # adhered or slipping, and slipping for good once it has turned 0.7 m (some 4-5.5 s)
    assert np.isin(ref.state[bad][k0 : k1 + 1], [ADHERED, SLIP]).all()
    assert np.all(ref.state[bad][k0 + round(6 * rate) : k1 + 1] == SLIP)
    assert not ref.used[bad][k0 + round(6 * rate) : k1 + 1].any()
    sound = [i for i in range(len(log["axles"])) if i != bad]
    assert np.all(ref.state[sound] == ADHERED)
    if not smooth:
        # at rest over the stand; the wheel turned 2 (0.3 m + a pulse) after some 4-5.5 s
        assert ref.extra["at_rest"][k0 + 1 : k1 + 1].all()
        assert ref.extra["turning"][bad][k0 + round(6 * rate) : k1 + 1].all()
        assert not ref.extra["turning"][sound].any()


@pytest.mark.parametrize(("rate", "axles", "smooth"), STAND_CASES)
def test_a_clean_stop_and_start_flags_nothing(rate, axles, smooth):
    """The same stop and start with every sensor sound: nothing is flagged (the train ends
    its rest as half of its wheels turn 0.35 m, before any turns the 0.7 m of
    ``turning_i``), the distance is the counted one, and each stand is a rest of the
    causal filter that the start ends."""
    log, true, stand, _ = _a_train_stands(rate, axles, chatter=False)
    ref = _reference_of(log, smooth=smooth)
    pulse = max(c / ppr for c, ppr, *_ in log["axles"].values())
    assert np.all(ref.state == ADHERED)
    assert np.all(ref.used[0])  # the free-rolling axle a0 is the reference throughout
    assert np.max(np.abs(ref.distance - true)) < 2 * pulse
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    if not smooth:
        assert not ref.extra["turning"].any()
        assert ref.extra["rests"] == 2  # the first stand and the one between the runs
        rest = ref.extra["at_rest"]
        k0, k1 = int(stand[0]), int(stand[-1])
        assert rest[k0 + 1 : k1 + 1].all()
        speed = speed_profile(STOP_AND_GO, rate=rate)
        assert not rest[speed > 1.0].any()


def test_at_rest_the_train_moves_as_its_median_wheel_by_hand():
    """Step 2 on given observer outputs (10 Hz, four free-rolling axles of 0.0503 m a pulse,
    no accelerometer): a0 and a1 stand, a2 creeps at 0.03 m/s (below standing_speed) and a3
    turns at 0.2 m/s from the first sample. The train comes to rest at k = 1 (``D_z = 0``,
    ``z_i = d_i(0) = 0``) and moves as its median wheel, of an even count the lower of the
    middle two (f32e200, reading 59; the mean of them, ``(0 + d_2) / 2``, before), a1's
    0: D = 0, ``P_pred`` = V = P = 0 (reading 57: rule 2's median, the tracker takes V;
    ``c_i = 0``, so a3 is flagged by ``turning_i`` alone; a2 and a3, off the median wheel's
    distance by more than ``q_i + q_max``, are no candidates, a35ab06, but not flagged).
    a3 turns 0.35 m by k = 18 (one of
    four: the rest holds), twice that by k = 36 (``turning_i``: slipping, left out); a2
    turns 0.35 m at k = 117: two of four, so not at rest there (D takes the used axles' mean
    step, 0.001 m), and at rest again from k = 118 with ``D_z = D(117)`` and ``z_i =
    d_i(117)``, a3's ``turning_i`` then 0.7 m away again (k = 153)."""
    T, n = 0.1, 200
    q = [3.0188 / 60] * 4
    t = np.arange(n) * T
    v = np.array([np.zeros(n), np.zeros(n), np.full(n, 0.03), np.full(n, 0.2)])
    d = v * t
    a = np.zeros_like(d)
    out = causal_filter(d, v, a, d, q, [False] * 4, None, A_MAX, D_MAX, T, Params())
    rest = out.extra["at_rest"]
    k_out = 117
    assert not rest[0] and rest[1:k_out].all() and not rest[k_out] and rest[k_out + 1 :].all()
    assert out.extra["rests"] == 2
    # the lower median (f32e200): a1's 0 (the mean of the middle two gave 0.0015 k, 0.015)
    np.testing.assert_array_equal(out.distance[:k_out], 0.0)
    np.testing.assert_array_equal(out.speed[1:k_out], 0.0)
    # not at rest at k_out: the trusted step's mean over U = {a0, a1, a2}
    assert out.used[:3, k_out].all() and not out.used[3, k_out]
    D_z = out.distance[k_out]
    assert D_z == pytest.approx(0.001, abs=1e-12)  # 0.0015 (k_out - 1) + 0.001 before f32e200
    # ... where the scales of the candidates learn (dD = 0.001 m), and at rest never again
    # (rule 5: the scale in force divides the median wheel's step)
    expected_scales = [200 / 200.001, 200 / 200.001, 200.003 / 200.001, 1.0]
    np.testing.assert_allclose(out.scales, expected_scales, rtol=1e-13, atol=0)
    after = np.arange(k_out + 1, n)
    # the lower median wheel again a standing one (a0's or a1's 0 since k_out; the mean of
    # the middle two moved D by 0.0015 / s_2 a sample before f32e200)
    np.testing.assert_allclose(out.distance[after], D_z, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(out.speed[after], 0.0)
    # a2 off the median wheel's distance by more than q_i + q_max (a35ab06): no candidate
    # at rest, not flagged, a candidate again where the rest ends (k_out)
    off = 0.003 * np.arange(k_out) > q[2] + max(q)
    assert not out.candidate[2, :k_out][off].any() and out.candidate[2, :k_out][~off].all()
    turning = out.extra["turning"]
    assert not turning[:3].any()
    expected = ((t > 2 * (0.3 + q[3]) / 0.2) & (np.arange(n) < k_out)) | (
        np.arange(n) >= k_out + 36
    )
    np.testing.assert_array_equal(turning[3], expected)
    assert np.all(out.state[3][turning[3]] == SLIP) and not out.used[3][turning[3]].any()
    assert np.all(out.state[:3] == ADHERED)
    # with two axles (a0 and a3) there is no rest (8e8087a): the train stands only where
    # P_pred < low_speed and every axle stands, so a3 rolling at 0.2 m/s moves it
    pair = [0, 3]
    two = causal_filter(
        d[pair], v[pair], a[pair], d[pair], q[:2], [False] * 2, None, A_MAX, D_MAX, T, Params()
    )
    assert not two.extra["at_rest"].any() and two.extra["rests"] == 0
    assert not two.extra["turning"].any()


# Expected to pass ONLY once the engine implements docs/fusion.md a1df02e as amended by
# 8e8087a and 1620312 (Step 2 rule 2's sticky rest; ``FusionSettings.standstill_turn_m``): the engine of this worktree does
# not, and disagrees on every log where the rule acts (this one's stand).
@pytest.mark.parametrize(("rate", "axles", "smooth"), STAND_CASES)
def test_the_engine_agrees_on_a_wheel_that_turns_while_the_train_stands(
    engine: ModuleType, rate: float, axles: str, smooth: bool
) -> None:
    """:func:`test_a_wheel_that_turns_while_the_train_stands_is_left_out`'s logs, and the
    clean ones, against the engine (``fuse``, batch and causal), and the causal filter
    against a streaming ``TrainOdometer`` row by row."""
    for chatter in (True, False):
        log, _, _, _ = _a_train_stands(rate, axles, chatter=chatter)
        _compare(engine, log, smooth=smooth)
        if not smooth:
            _streaming_agrees(engine, log)


# ---------------------------------------------------------------------------------------
# Step 3 rule 0c, dead spans (docs/fusion.md b97d348; reading 58)
# ---------------------------------------------------------------------------------------

#: rest, then three runs: 0.8 m/s^2 to 8 m/s, cruise 30 s, brake at 1 m/s^2 to a stop,
#: stand 27 s (227 s, 1488 m)
STOP_RUNS = [(2.0, 0.0)] + [(10.0, 0.8), (30.0, 0.0), (8.0, -1.0), (27.0, 0.0)] * 3
SPAN_RATES = [10.0, 50.0]


@functools.cache
def _a_free_sensor_dies_at_cruise(rate: float, driven: int) -> tuple[Log, np.ndarray]:
    """``STOP_RUNS`` at ``rate``: ``driven`` driven axles (a0, a1 or a0 alone) and a
    free-rolling one last whose sensor gives no pulse from 22 s on (the first run's
    cruise, at 8 m/s) to the end, through the three stops."""
    speed = speed_profile(STOP_RUNS, rate=rate)
    specs = [*[POWERED_1, POWERED_2][:driven], UNPOWERED]
    log = _wheels_log([speed] * len(specs), specs, rate, None)
    free = f"a{driven}"
    log["counts"][free] = _frozen(log["counts"][free], round(22.0 * rate))
    return log, distance(speed, rate)


@functools.cache
def _a_free_bogie_silent_for_45_s(rate: float) -> tuple[Log, np.ndarray]:
    """``STOP_RUNS`` at ``rate`` on four axles, a free-rolling bogie (a0, a1) and two
    driven ones (a2, a3): the bogie's sensors give no pulse for the first 45 s (the train
    starts, cruises and brakes: 5 m/s at 45 s), then count again."""
    return _a_free_bogie_silent(STOP_RUNS, rate, 45.0)


def _silent_run(counts: np.ndarray, k: int) -> tuple[int, int]:
    """The maximal run ``[a, b]`` (``1 <= a``) of samples with no new pulse that holds
    sample ``k``, from the counts (rule 0c: ``y_i(k) = y_i(k-1)`` at each sample of it)."""
    same = np.concatenate([[False], np.diff(np.asarray(counts)) == 0])
    assert same[k]
    a, b = k, k
    while same[a - 1]:
        a -= 1
    while b + 1 < same.size and same[b + 1]:
        b += 1
    return a, b


def _assert_dead_in_every_pass(ref: Output, spans: list[tuple[int, int, int]]) -> None:
    """Each pass (F1, F2, B) holds each axle dead at exactly the samples of its spans (B at
    its sample k, reversed), never a candidate nor used there (standing: anomalous, state
    2), and the smoother never uses it nor takes its count there."""
    n_axles, n = ref.state.shape
    rows = np.zeros((n_axles, n), dtype=bool)
    for i, a, b in spans:
        rows[i, a : b + 1] = True
    assert sorted(ref.extra["dead_spans"]) == sorted(spans)
    np.testing.assert_array_equal(ref.extra["dead_span_rows"], rows)
    for name, flip in (("f1", False), ("f2", False), ("backward", True)):
        out = ref.extra[name]
        dead = out.extra["span_dead"][:, ::-1] if flip else out.extra["span_dead"]
        np.testing.assert_array_equal(dead, rows, name)
        used = out.used[:, ::-1] if flip else out.used
        cand = out.candidate[:, ::-1] if flip else out.candidate
        anom = out.anomalous[:, ::-1] if flip else out.anomalous
        state = out.state[:, ::-1] if flip else out.state
        assert not used[rows].any() and not cand[rows].any(), name
        assert anom[rows].all() and np.all(state[rows] == SLIDE), name
    assert not ref.used[rows].any() and ref.left_out[rows].all()


def test_the_dead_spans_by_hand():
    """Rule 0c's spans (:func:`dead_spans`) on measured distances by hand: maximal runs of
    samples with no new pulse, from sample 1 (sample 0 is in none), a span where more than
    half of the other axles ran more than 10 m (strict, either way) from the sample before
    its first to its last; none with one axle."""
    ramp = np.arange(12.0) * 2.0  # 2 m a sample: over a run of L samples 2 L m
    still = np.zeros(12)
    # silent over 1..4 (the others 8 m: no) and over 6..11 (12 m: yes)
    a0 = np.array([0.0] * 5 + [1.0] * 7)
    assert dead_spans(np.array([a0, ramp, ramp])) == [(0, 6, 11)]
    assert dead_spans(np.array([a0, ramp])) == [(0, 6, 11)]
    # more than half of the others: two of three (a3, silent throughout, too: a0 ran 1 m)
    assert dead_spans(np.array([a0, ramp, ramp, still])) == [(0, 6, 11), (3, 1, 11)]
    # one of three, one of two: not more than half
    assert dead_spans(np.array([a0, ramp, still, still])) == []
    assert dead_spans(np.array([a0, ramp, still])) == []
    # exactly 10 m is not more (runs 1..5 and 7..11 beside 2 m a sample); 10.05 m is
    a0 = np.array([0.0] * 6 + [1.0] * 6)
    assert dead_spans(np.array([a0, ramp])) == []
    assert dead_spans(np.array([a0, ramp * 1.005])) == [(0, 1, 5), (0, 7, 11)]
    # either way (|y_j(b) - y_j(a-1)|), and sample 0 is in no span
    assert dead_spans(np.array([still, -ramp])) == [(0, 1, 11)]
    # one axle: no spans (at least two counter axles)
    assert dead_spans(np.array([still])) == []


@pytest.mark.parametrize("rate", SPAN_RATES, ids=["10Hz", "50Hz"])
@pytest.mark.parametrize("driven", [2, 1], ids=["three-axles", "two-axles"])
def test_a_free_sensor_that_dies_at_cruise_is_dead_to_the_end_in_every_pass(rate, driven):
    """A free-rolling sensor gives no pulse from 22 s on (at cruise) to the end, through
    three stops, beside two driven axles or one: its one dead span runs from the first
    sample of its last silent run to ``N-1`` (the others ran 1.3 km over it), and no
    other axle has one (at the stops every axle stands). In every pass it is dead there,
    never used nor a candidate (B's first sample, ``k = N-1``, starts it as streaming
    rule 0's restart does: anomalous, state 2, no candidate). Without the rule the
    passes take it back at each stop and hold the train against it at the next start:
    the smoothed distance (max |D - truth| over the log) 6.14 m off at 10 Hz, 9.63 m at
    50 Hz beside two driven axles, 3.55 m and 8.92 m beside one; with it 0.08, 0.04, 0.05
    and 0.08 m. The truth stays inside the bounds; the causal filter alone is unchanged."""
    log, true = _a_free_sensor_dies_at_cruise(rate, driven)
    free = driven
    n = true.size
    a, b = _silent_run(log["counts"][f"a{free}"], round(22.0 * rate) + 1)
    assert b == n - 1 and a == round(22.0 * rate) + 1
    ref = _reference_of(log)
    off = _reference_of(log, params=Params(dead_spans=False))
    _assert_dead_in_every_pass(ref, [(free, a, b)])
    bwd = ref.extra["backward"]
    assert bwd.anomalous[free, 0] and not bwd.candidate[free, 0] and bwd.state[free, 0] == SLIDE
    assert off.extra["dead_spans"] == [] and off.used[free, a:].any()  # taken back
    np.testing.assert_array_equal(ref.extra["f1"].distance[:a], off.extra["f1"].distance[:a])
    error = np.max(np.abs(ref.distance - true))
    error_off = np.max(np.abs(off.distance - true))
    assert error < 0.3, error
    assert error_off > 3.0, error_off
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)
    if rate == 10.0:  # the causal filter alone reads no dead span
        causal = _reference_of(log, smooth=False)
        causal_off = _reference_of(log, params=Params(dead_spans=False), smooth=False)
        np.testing.assert_array_equal(causal.distance, causal_off.distance)
        assert "dead_spans" not in causal.extra


@pytest.mark.parametrize("rate", SPAN_RATES, ids=["10Hz", "50Hz"])
def test_a_free_bogie_silent_for_the_first_45_s_is_dead_until_it_counts(rate):
    """A free-rolling bogie (a0, a1) gives no pulse for the first 45 s beside two driven
    axles: each of its sensors has one dead span, from sample 1 to the last sample before
    it counts again (45 s, braking at 5 m/s; two of its three others ran 300 m), the
    driven axles none; in every pass both are dead there (``has_free`` false at those
    samples: the driven axles are the reference) and used again after. Without the rule
    2.10 m off at 10 Hz, 2.42 m at 50 Hz (max |D - truth|); with it 0.05 and 0.11 m."""
    log, true = _a_free_bogie_silent_for_45_s(rate)
    k1 = round(45.0 * rate)
    spans = []
    for i in (0, 1):
        a, b = _silent_run(log["counts"][f"a{i}"], 1)
        assert a == 1 and b == k1
        spans.append((i, a, b))
    ref = _reference_of(log)
    off = _reference_of(log, params=Params(dead_spans=False))
    _assert_dead_in_every_pass(ref, spans)
    assert ref.used[0, k1 + 1 :].any() and ref.used[1, k1 + 1 :].any()  # taken back
    error = np.max(np.abs(ref.distance - true))
    error_off = np.max(np.abs(off.distance - true))
    assert error < 0.4, error
    assert error_off > 1.5, error_off
    assert np.all(ref.lo <= true) and np.all(true <= ref.hi)


def _dead_span_cases() -> dict[str, Any]:
    cases: dict[str, Any] = {}
    for rate in SPAN_RATES:
        hz = f"{rate:.0f}Hz"
        cases[f"dies-at-cruise-three-axles-{hz}"] = functools.partial(
            _a_free_sensor_dies_at_cruise, rate, 2
        )
        cases[f"dies-at-cruise-two-axles-{hz}"] = functools.partial(
            _a_free_sensor_dies_at_cruise, rate, 1
        )
        cases[f"bogie-silent-45-s-{hz}"] = functools.partial(_a_free_bogie_silent_for_45_s, rate)
    return cases


@pytest.mark.parametrize("case", list(_dead_span_cases()))
def test_crosscheck_the_engine_smoother_agrees_on_dead_spans(engine, case):
    """THE CROSS-CHECK of Step 3 rule 0c against the compiled engine: on the logs above
    the reference's smoothed output equals ``fuse(counts, axles, rate)`` (batch) to the
    file's usual tolerance (:func:`assert_agrees`)."""
    log, _ = _dead_span_cases()[case]()
    _compare(engine, log, smooth=True)


def test_the_engine_by_chunks_agrees_with_its_whole_log_on_a_dead_span(engine, tmp_path):
    """The dying free-rolling sensor beside two driven axles (10 Hz, 2270 rows) through
    ``slipslide compensate`` by chunks of 500 rows (its span crosses four borders) and
    over the whole log (``--chunk-rows 0``): the same columns, bit for bit but the bounds
    (1e-9 m, tests/test_chunked.py), and the whole log's train distance the in-memory
    ``fuse``'s."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    from slipslide.cli import main

    log, true = _a_free_sensor_dies_at_cruise(10.0, 2)
    columns = {"time_s": np.arange(true.size) / log["rate"]}
    lines = [f"sample_rate_hz = {log['rate']}"]
    for name, (c, ppr, bits, pw, _) in log["axles"].items():
        columns[name] = np.asarray(log["counts"][name]) % (1 << bits)
        lines += [f"[axles.{name}]", f"circumference_m = {c}", f"pulses_per_rev = {ppr}"]
        lines += [f"counter_bits = {bits}", f"powered = {str(pw).lower()}"]
    lines += ["[vehicle]", f"max_accel_mps2 = {log['a_max']}", f"max_decel_mps2 = {log['d_max']}"]
    pacsv.write_csv(pa.table(columns), tmp_path / "log.csv")
    (tmp_path / "axles.toml").write_text("\n".join(lines) + "\n")
    for rows, out in (("0", "whole.parquet"), ("500", "parts.parquet")):
        args = ["compensate", str(tmp_path / "log.csv"), "--axles", str(tmp_path / "axles.toml")]
        assert main([*args, "-o", str(tmp_path / out), "--chunk-rows", rows]) == 0
    whole = pq.read_table(tmp_path / "whole.parquet")
    parts = pq.read_table(tmp_path / "parts.parquet")
    assert parts.schema.equals(whole.schema) and parts.num_rows == whole.num_rows
    for name in whole.column_names:
        got, want = parts.column(name).to_numpy(), whole.column(name).to_numpy()
        if name in ("train_distance_lo_m", "train_distance_hi_m"):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9, err_msg=name)
        else:
            np.testing.assert_array_equal(got, want, err_msg=name)
    axles, vehicle, fs = engine_inputs(engine, log)
    res = engine.fuse(log["counts"], axles, log["rate"], vehicle=vehicle, settings=fs)
    got = whole.column("train_distance_m").to_numpy()
    np.testing.assert_allclose(got, np.asarray(res.distance_m), rtol=0, atol=ATOL)
    assert np.max(np.abs(got - true)) < 0.3


# ---------------------------------------------------------------------------------------
# Step 2 rule 2's rest, amended (docs/fusion.md f32e200, a35ab06), and Step 3 rule 0c's
# braked spans (a35ab06); reading 59
# ---------------------------------------------------------------------------------------


def test_the_lower_median_at_rest_by_hand():
    """Step 2 rule 2 (f32e200, reading 59): at rest ``med`` is the lower median, the
    ``ceil(n/2)``-th smallest value. Four axles by hand (50 Hz, 4 s, observer outputs
    given, 0.05 m pulses): all stand from the start (the train comes to rest at k = 1),
    then two of them (a2, a3) turn at 0.2 m/s to 0.3 m (1.5 s, not far enough to end the
    rest: ``0.3 + q_i`` strict) and stand again. The train stays at rest throughout and D
    does not move (the two standing wheels' 0 m); the mean of the middle two
    (``Params.rest_accel`` False, as before f32e200) moves it by half their distance,
    0.15 m."""
    assert lower_median([3.0, 1.0, 2.0]) == 2.0
    assert lower_median([4.0, 1.0, 3.0, 2.0]) == 2.0
    assert lower_median([8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0]) == 4.0
    assert lower_median([0.5]) == 0.5
    rate, n, k0 = 50.0, 200, 50
    T = 1 / rate
    q = [0.05] * 4
    t = np.arange(n)
    turned = np.clip(0.2 * (t - k0) * T, 0.0, 0.3)
    speed = np.where((t > k0) & (turned < 0.3), 0.2, 0.0)
    d = np.array([np.zeros(n), np.zeros(n), turned, turned])
    v = np.array([np.zeros(n), np.zeros(n), speed, speed])
    a = np.zeros((4, n))
    powered = [False, True, False, True]
    runs = {}
    for name, p in (("lower", Params()), ("mean", Params(rest_accel=False))):
        runs[name] = causal_filter(d, v, a, d, q, powered, None, A_MAX, D_MAX, T, p)
    lower, mean_of_two = runs["lower"], runs["mean"]
    assert lower.extra["at_rest"][1:].all() and lower.extra["rests"] == 1
    assert mean_of_two.extra["at_rest"][1:].all()
    np.testing.assert_array_equal(lower.distance, np.zeros(n))
    np.testing.assert_array_equal(lower.speed, np.zeros(n))
    assert mean_of_two.distance[-1] == pytest.approx(0.15, abs=1e-12)
    assert mean_of_two.speed.max() == pytest.approx(0.1, abs=1e-12)
    # the turning wheels are off the median wheel's distance by more than q_i + q_max
    # (a35ab06, strict: 0.1 m at k = 75): no candidates from k = 76, but never flagged
    assert not lower.anomalous.any()
    assert lower.candidate[:2].all() and lower.candidate[2:, :76].all()
    assert not lower.candidate[2:, 76:].any()


@functools.cache
def _brisk_starts() -> tuple[Log, np.ndarray]:
    """50 Hz, no accelerometer, four axles (a0, a1 free-rolling, a2, a3 driven): ten starts
    at 1.2 m/s^2 (``A_MAX``) to 7.2 m/s, cruise 5 s, brake at 1 m/s^2 to a stop, stand 5 s
    (234 s, 835 m)."""
    rate = 50.0
    speed = speed_profile(
        [(2.0, 0.0)] + [(6.0, 1.2), (5.0, 0.0), (7.2, -1.0), (5.0, 0.0)] * 10, rate
    )
    specs = [UNPOWERED, (3.01, 60, False), POWERED_1, POWERED_2]
    return _wheels_log([speed] * 4, specs, rate, None), distance(speed, rate)


@pytest.mark.parametrize("smooth", [False, True], ids=["causal", "smoother"])
def test_brisk_starts_roll_on_the_median_wheels_acceleration(smooth):
    """Step 2 rules 1 and 2 (f32e200, reading 59; 70ee100, reading 60): at rest ``Ap``
    follows the median wheel's acceleration at the jerk limit. Ten starts at 1.2 m/s^2 on four axles, no accelerometer (50 Hz): no axle
    is flagged at any start (nor anywhere, in the causal filter and in each of the
    smoother's passes) and the distance stays within a few cm of the truth. Measured: causal
    end 0.010 m short (max 0.044 m), smoothed 0.013 m over (max 0.022 m); with ``Ap = 0``
    at rest and the mean of the middle two (``Params.rest_accel`` False, as before
    f32e200) every wheel is flagged at each start (362-376 anomalous samples an axle) and
    the causal filter ends 3.27 m short (max 3.31 m), the smoother 0.16 m short (max
    0.19 m). Reading 59's ``Ap`` set at rest at once (``Params.rest_accel_follow`` False,
    as before 70ee100) gives the same figures (the causal outputs identical): the rest's
    ``Ap`` differs (by up to 0.05 m/s^2, ``P_pred`` by 1 mm/s where the rest ends) but
    every axle is used throughout, so no output reads it here."""
    log, true = _brisk_starts()
    ref = _reference_of(log, smooth=smooth)
    old = _reference_of(log, params=Params(rest_accel=False), smooth=smooth)
    passes = [ref.extra[name] for name in ("f1", "f2", "backward")] if smooth else [ref]
    for out in passes:
        assert not out.anomalous.any()
    assert not ref.left_out.any()
    error = np.max(np.abs(ref.distance - true))
    assert error < 0.06, error
    assert np.all((ref.lo <= true) & (true <= ref.hi))
    flagged = (old.extra["f1"] if smooth else old).anomalous.sum(axis=1)
    assert np.all(flagged > 300), flagged
    error_old = np.max(np.abs(old.distance - true))
    assert error_old > (0.15 if smooth else 3.0), error_old


#: the stands (s) of :func:`_spurious_pulses_at_short_stands`
SHORT_STANDS = [5.0, 8.0, 6.0, 10.0, 7.0, 5.0, 9.0, 6.0]


@functools.cache
def _spurious_pulses_at_short_stands() -> tuple[Log, np.ndarray, list[tuple[int, int]]]:
    """50 Hz, no accelerometer, three axles (a0 free-rolling, a1, a2 driven): eight runs
    (0.8 m/s^2 5 s, cruise 4 s, brake at 1 m/s^2 to a stop) each followed by a stand of
    ``SHORT_STANDS`` (5-10 s), the free-rolling sensor counting Poisson 3 spurious pulses
    a second while the train stands (129 over the log). Returns the log, the truth and
    the stands ``(first, last)`` sample (the start's 2 s rest the first)."""
    rate = 50.0
    runs = [(2.0, 0.0)]
    for stand in SHORT_STANDS:
        runs += [(5.0, 0.8), (4.0, 0.0), (4.0, -1.0), (stand, 0.0)]
    speed = speed_profile(runs, rate=rate)
    log = _wheels_log([speed] * 3, [UNPOWERED, POWERED_1, POWERED_2], rate, None)
    still = speed < 1e-6
    rng = np.random.default_rng(38)
    log["counts"]["a0"] = log["counts"]["a0"] + np.cumsum(
        np.where(still, rng.poisson(3.0 / rate, speed.size), 0)
    )
    stands, k = [], 0
    while k < speed.size:
        if still[k]:
            a = k
            while k < speed.size and still[k]:
                k += 1
            stands.append((a, k - 1))
        k += 1
    return log, distance(speed, rate), stands


def test_a_sensor_counting_spurious_pulses_at_short_stands_does_not_move_the_batch():
    """Step 2 rule 2 (a35ab06, reading 59): at rest an axle off the median wheel's
    distance by more than ``q_i + q_max`` is not a candidate. One free-rolling sensor of
    three counts 3 spurious pulses a second while the train stands (stands of 5-10 s):
    the smoother's distance over each stand moves by no more than 2 pulses (measured: at
    most 1.09 pulses, at the first, the start's 2 s), end 0.09 m over, the truth inside
    the bounds throughout. Without it (``Params.rest_off_median`` False, as before
    a35ab06) the passes keep the sensor a candidate, the batch uses it at the stands and
    its distance moves by up to 9.0 pulses at a stand (4.9, 6.1, 9.0, 4.9 at four of
    them), end 1.45 m over, the bounds holding on 37 % of the samples. The causal filter's
    distance at rest is rule 5's median anyway (unchanged by the rule here: 0.11 m end)."""
    log, true, stands = _spurious_pulses_at_short_stands()
    assert len(stands) == len(SHORT_STANDS) + 1
    q = UNPOWERED[0] / UNPOWERED[1]
    ref = _reference_of(log)
    old = _reference_of(log, params=Params(rest_off_median=False))
    moves = np.array([ref.distance[b] - ref.distance[a] for a, b in stands])
    moves_old = np.array([old.distance[b] - old.distance[a] for a, b in stands])
    assert np.all(np.abs(moves) <= 2 * q), moves / q
    assert np.max(np.abs(moves_old)) > 8 * q, moves_old / q
    assert np.all((ref.lo <= true) & (true <= ref.hi))
    assert abs(ref.distance[-1] - true[-1]) < 0.15
    assert old.distance[-1] - true[-1] > 1.0
    assert np.mean((old.lo <= true) & (true <= old.hi)) < 0.6


def test_a_braked_dead_span_is_out_once_the_train_moves_after_a_stop_by_hand():
    """Step 3 rule 0c (a35ab06, reading 59, :func:`dead_span_outs`) by hand at 5 Hz (``m =
    5``): the others run 20 m a sample to sample 20, brake by 2 m a sample to a stop at
    29, stand to 39 and run 10 m a sample from 40. a0 stops counting after its count at
    ``r``: at ``r = 25`` the train brakes (the last second 70 m, the one 3 s before 100 m:
    -30 m, below -0.3 m); the first sample ``t >= 5`` of the span at which none of the
    others counted over the second before is 34, and they count again at 40, so a span
    to the end is out from 40, and one that ends as a0 counts again with them at 40 never
    is; should a0 count again only at 42, its span is out at 40 and 41. At ``r = 20``
    (cruise, -0 m) or ``r = 15`` (before ``4m``) the train did not brake: out from ``a``."""
    steps = [0.0] + [20.0] * 20 + [18.0 - 2.0 * j for j in range(9)] + [0.0] * 10 + [10.0] * 15
    other = np.cumsum(steps)
    n = other.size
    assert other[29] == other[30] == other[39] < other[40]

    def a0(r: int, again: int | None = None) -> np.ndarray:
        y = other.copy()
        y[r + 1 :] = other[r]
        if again is not None:
            y[again:] = other[r] + (other[again:] - other[again - 1])
        return y

    for r, again, span, out in (
        (25, None, (0, 26, n - 1), 40),
        (25, 40, (0, 26, 39), None),
        (25, 42, (0, 26, 41), 40),
        (20, None, (0, 21, n - 1), 21),
        (15, None, (0, 16, n - 1), 16),
    ):
        y = np.array([a0(r, again), other, other * 1.001])
        assert dead_spans(y)[:1] == [span], (r, again)
        assert dead_span_outs(y, [span], 0.2) == [out], (r, again)


@functools.cache
def _a_free_wheel_locks_under_braking(dies: bool) -> tuple[Log, np.ndarray, int, int]:
    """50 Hz, no accelerometer, three axles (a0 free-rolling, a1, a2 driven): from rest
    1 m/s^2 to 10 m/s, cruise 10 s, brake at 1 m/s^2 to a stop (42 s), stand 10 s, and the
    same again (80 s). The driven wheels slide 2 % under braking. a0 locks 5 s into the
    first braking (5.45 m/s, at a sample where it is just short of a pulse) and rolls again
    at the next start (the first to count then), or (``dies``) its sensor gives no pulse
    from there to the end. Returns the log, the truth, the lock's sample (a0's last count)
    and the first sample of the next start."""
    rate = 50.0
    runs = [(2.0, 0.0)] + [(10.0, 1.0), (10.0, 0.0), (10.0, -1.0), (10.0, 0.0)] * 2
    speed = speed_profile([*runs[:-1], (8.0, 0.0)], rate=rate)
    n = speed.size
    braking = np.concatenate([[False], np.diff(speed) < -1e-9])
    driven = np.where(braking, 0.98 * speed, speed)
    q = UNPOWERED[0] / UNPOWERED[1]
    phase = np.mod(distance(speed, rate) / q + 0.37, 1.0)  # a0's, as _wheels_log counts it
    k_lock = next(k for k in range(round(26.5 * rate), n) if phase[k] > 0.9)
    k_start = next(k for k in range(round(35.0 * rate), n) if speed[k] > 0)
    free = speed.copy()
    if not dies:
        free[k_lock:k_start] = 0.0
    log = _wheels_log([free, driven, driven], [UNPOWERED, POWERED_1, POWERED_2], rate, None)
    if dies:
        log["counts"]["a0"] = _frozen(log["counts"]["a0"], k_lock)
    return log, distance(speed, rate), k_lock, k_start


@pytest.mark.parametrize("dies", [False, True], ids=["locks", "dies"])
def test_a_free_wheel_that_stops_under_braking_is_out_only_if_it_stays_silent(dies):
    """Step 3 rule 0c (a35ab06, reading 59): a free-rolling wheel locks under braking (5 s
    before the stop, the driven wheels sliding 2 %, no accelerometer) and rolls again at
    the next start: its span (its last count 1327, from 1328 to 2069) began as the train
    braked and the train does not move after the stop inside it (a0 counts first), so it
    is dead but never out: ``has_free`` holds in every pass (the braking witness may run:
    it fires once in B). Its sensor dying there and never counting again: out from the
    first sample at which another axle counts after the stop (2083, a2's first pulse;
    a1's is 2091), to the end. Measured (smoothed): locks 0.433 m short (every span out,
    ``Params.dead_span_braking`` False as before a35ab06: 0.557 m; rule 0c off 0.658 m),
    dies 1.706 m short (1.703 m; off 2.046 m over, max 2.89 m); bounds hold every way.
    (Re-measured at 70ee100, reading 60: ``Ap`` at rest follows the median wheel's
    acceleration at the jerk limit, no longer set at once; reading 59 measured locks
    0.560 m, dies 1.699 m, off 0.657 m and 2.093 m, max 5.93 m.)"""
    log, true, k_lock, k_start = _a_free_wheel_locks_under_braking(dies)
    n = true.size
    counts = {name: np.asarray(c) for name, c in log["counts"].items()}
    first = {
        i: k_start + int(np.argmax(np.diff(counts[f"a{i}"][k_start - 1 :]) != 0)) for i in range(3)
    }
    ref = _reference_of(log)
    old = _reference_of(log, params=Params(dead_span_braking=False))
    a = k_lock + 1
    assert (k_lock, k_start) == (1327, 2051)
    if dies:
        span, out = (0, a, n - 1), min(first[1], first[2])
        assert out == 2083
    else:
        assert first[0] < min(first[1], first[2])  # a0 counts first as the train starts
        span, out = (0, a, first[0] - 1), None
    assert ref.extra["dead_spans"] == [span]
    assert ref.extra["dead_span_outs"] == [out]
    assert old.extra["dead_span_outs"] == [a]
    rows = np.zeros((3, n), dtype=bool)
    if out is not None:
        rows[0, out : span[2] + 1] = True
    for name, flip in (("f1", False), ("f2", False), ("backward", True)):
        got = ref.extra[name].extra["span_out"]
        np.testing.assert_array_equal(got[:, ::-1] if flip else got, rows, name)
    _assert_dead_in_every_pass(ref, [span])
    assert np.all((ref.lo <= true) & (true <= ref.hi))
    assert abs(ref.distance[-1] - true[-1]) < (2.0 if dies else 0.8)


def _rest_amendment_cases() -> dict[str, Any]:
    return {
        "brisk-starts": _brisk_starts,
        "spurious-at-stands": lambda: _spurious_pulses_at_short_stands()[:2],
        "free-wheel-locks": functools.partial(_a_free_wheel_locks_under_braking, False),
        "free-sensor-dies-braking": functools.partial(_a_free_wheel_locks_under_braking, True),
    }


@pytest.mark.parametrize("smooth", [True, False], ids=["smoother", "causal"])
@pytest.mark.parametrize("case", list(_rest_amendment_cases()))
def test_crosscheck_the_engine_agrees_on_the_rest_and_braked_span_amendments(engine, case, smooth):
    """THE CROSS-CHECK of reading 59 (Step 2 rule 2's lower median and its acceleration at
    rest, f32e200; the off-median wheel at rest and Step 3 rule 0c's braked spans,
    a35ab06) against the compiled engine: on the logs above the reference equals
    ``fuse(counts, axles, rate)`` (batch and causal) to the file's usual tolerance."""
    log = _rest_amendment_cases()[case]()[0]
    _compare(engine, log, smooth=smooth)
