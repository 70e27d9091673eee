"""The slow fusion reference (tests/reference_fusion.py) checked on its own, then as the
oracle of the compiled engine (docs/fusion.md; STYLE.md "an independent slow reference").

Part 1 needs nothing but the reference: synthetic logs with a known true distance.
Part 2 and 3 compare it with ``slipslide.fusion`` (batch smoother, causal filter,
streaming ``TrainOdometer``) on random logs drawn by hypothesis.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from reference_fusion import ADHERED, SLIDE, SLIP, Output, Params, fuse_reference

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
) -> Output:
    counts = [
        pulse_counts(distance(w, rate), c, ppr, phase=0.37 * (i + 1) % 1, start=1000 * i)
        for i, (w, (c, ppr, _)) in enumerate(zip(wheel_speeds, axles, strict=True))
    ]
    q = [c / ppr for c, ppr, _ in axles]
    powered = [pw for _, _, pw in axles]
    return fuse_reference(counts, q, powered, rate, accel, A_MAX, D_MAX, params, smooth)


#: rest, 1.0 m/s^2 to 8 m/s, cruise, brake at 1.0 m/s^2 to rest, rest (27 s)
TRIP = [(2.0, 0.0), (8.0, 1.0), (6.0, 0.0), (8.0, -1.0), (3.0, 0.0)]
SMOOTH_AND_CAUSAL = pytest.mark.parametrize("smooth", [True, False], ids=["smoother", "causal"])


# ---------------------------------------------------------------------------------------
# Part 1: self-checks of the reference
# ---------------------------------------------------------------------------------------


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
    # the causal filter averages the dead axle in until its error passes the gate (about
    # 0.3 m/s here): 1.8 pulses lost at the start; the smoother's backward pass has it out
    lag = 1 if smooth else 2
    assert np.max(np.abs(res.distance - alone.distance)) < lag * pulse
    assert abs(res.distance[-1] - distance(speed)[-1]) < 2 * pulse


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
    np.testing.assert_allclose(res.distance, clean.distance, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.speed, clean.speed, rtol=0, atol=1e-9)
    # the slip is seen (wheel faster) and the axle's own distance is put right
    assert np.mean(res.state[1][k0 + 100 : k0 + 200] == SLIP) > 0.9
    assert not res.used[1][k0 + 100 : k0 + 200].any()
    true = distance(speed)[-1]
    raw_error = abs(res.axle_distance_raw[1][-1] - true)
    fixed_error = abs(res.axle_distance[1][-1] - true)
    assert raw_error > 2.0
    assert fixed_error < 0.2 * raw_error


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

# Where the spec as written (docs/fusion.md, 2026-12-14) falls short on these logs; each is a
# strict xfail so that it turns into a failure (to be unmarked) once the spec is changed.
ONE_STEP = (
    "V is reset to the used axles' mean on every trusted sample, so the consistency test is "
    "a one-sample innovation: a set of used axles that slips or slides together (or the one "
    "axle left in U) is caught only by a jump |a_wheel - A_pred| T > speed_gate (0.2 m/s), "
    "never at 100 Hz, with or without an accelerometer"
)
HELD_ACCEL = (
    "without an accelerometer a coast holds the last trusted acceleration (A = A_pred = "
    "A(k-1)) for ever, so it ends only if the axles meet that extrapolation; the backward "
    "pass coasts from the event to the start of the log and the smoother trusts no sample "
    "(D = 0 over a 112 m trip)"
)
SPEC_SHORTFALLS = {
    ("common-slide", "bounds"): ONE_STEP,
    ("common-slide", "accuracy"): ONE_STEP,
    ("common-slip-accel", "bounds"): ONE_STEP,
    ("common-slip-accel", "accuracy"): ONE_STEP,
    ("coast-accel", "accuracy"): ONE_STEP,
    ("coast-accel/causal", "bounds"): ONE_STEP,
    ("coast", "accuracy"): HELD_ACCEL,
}


def _cases(check: str):
    for name in SCENARIOS:
        for smooth in (True, False):
            pass_name = "smoother" if smooth else "causal"
            reason = SPEC_SHORTFALLS.get((name, check)) or SPEC_SHORTFALLS.get(
                (f"{name}/{pass_name}", check)
            )
            marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
            yield pytest.param(name, smooth, marks=marks, id=f"{name}-{pass_name}")


@functools.cache
def run_scenario(name: str, smooth: bool) -> Output:
    wheels, axles, accel, _ = SCENARIOS[name]
    return run(wheels, axles, smooth, accel=accel)


@pytest.mark.parametrize(("name", "smooth"), list(_cases("bounds")))
def test_the_bounds_contain_the_true_distance(name, smooth):
    speed = SCENARIOS[name][3]
    res = run_scenario(name, smooth)
    true = distance(speed)
    assert np.all(res.lo < res.distance) and np.all(res.distance < res.hi)
    assert np.all(res.lo <= true), f"first over-reading at {np.argmax(res.lo > true)}"
    assert np.all(true <= res.hi), f"first under-reading at {np.argmax(true > res.hi)}"


@pytest.mark.parametrize(("name", "smooth"), list(_cases("accuracy")))
def test_the_distance_is_within_half_a_metre(name, smooth):
    """Every scenario's final distance within 0.5 m of the truth (0.5 % of the trip)."""
    speed = SCENARIOS[name][3]
    res = run_scenario(name, smooth)
    true = distance(speed)
    assert true[-1] > 100.0
    assert abs(res.distance[-1] - true[-1]) < 0.5


IN_MOTION = (
    "the observer starts at rest (x(0) = [y(0), 0, 0, 0]; the backward pass from 0) and "
    "V(0) = 0, so a log cut while the train moves opens with the observer's transient "
    "(about 0.3 m/s per sample at 15 m/s, 100 Hz, beyond the 0.2 m/s gate): every axle is "
    "anomalous and, without an accelerometer, the coast never ends (see HELD_ACCEL)"
)


@pytest.mark.parametrize(
    ("cut", "smooth"),
    [
        pytest.param("start", True, marks=pytest.mark.xfail(strict=True, reason=IN_MOTION)),
        pytest.param("start", False, marks=pytest.mark.xfail(strict=True, reason=IN_MOTION)),
        pytest.param("end", True, marks=pytest.mark.xfail(strict=True, reason=IN_MOTION)),
        pytest.param("end", False),
    ],
)
def test_a_log_cut_while_moving(cut, smooth):
    """From rest to 15 m/s and on (cut at the end), or the reverse (cut at the start)."""
    speed = speed_profile([(2.0, 0.0), (15.0, 1.0), (8.0, 0.0)])
    if cut == "start":
        speed = speed[::-1].copy()
    axles = [UNPOWERED, POWERED_1, POWERED_2]
    res = run([speed, speed, speed], axles, smooth)
    true = distance(speed)
    assert true[-1] > 200.0
    assert abs(res.distance[-1] - true[-1]) < 0.5
