"""The compiled engine against the independent reference (``tests/reference_paper.py``).

``slipslide.compensate_axle`` and the plain NumPy reference, written from ALGORITHM.md
sections 1, 3-5 without reading the engine, must agree on random short logs with injected
slips and slides and under every variant: speeds and accelerations to 1e-9 (relative to
the run's largest value), distances to 1e-6 m, the same intervals and the same
accept/refuse decisions. Plus the exact cases of STYLE.md (tests, kind 1).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

import reference_paper as ref
from slipslide import Axle, Settings, compensate_axle
from slipslide.vehicle import Vehicle

# --- the one place that knows the Settings field names --------------------------------
#
# Other work renames settings (e.g. window_samples -> window_s, in seconds). Both
# directions of the mapping live here, side by side, so that one edit adapts the file.


def engine_settings(p: ref.Params, rate_hz: float) -> Settings:
    """The :class:`Settings` that ask the engine for what ``p`` asks the reference."""
    return Settings(
        jerk_rate_std_mps4=p.sigma_u,
        observer_start=p.observer_start,
        initial_speed_mps=p.v0,
        window_s=p.window / rate_hz,
        min_speed_mps=p.v_min,
        start_threshold_mps2=p.eps1,
        end_threshold_mps2=p.eps2,
        onset=p.onset,
        end=p.end,
        quiet_band_mps2=p.band,
        end_guard_s=p.end_guard / rate_hz,
        acceptance=p.acceptance,
        interpolation=p.interpolation,
        acceptance_tolerance_mps2=p.eps3_0,
        acceptance_tolerance_growth_mps3=p.eps3_1,
        max_correction_mps=p.max_correction,
        endpoint_tolerance_mps2=p.endpoint_tol,
        max_chord_error_m=p.max_chord,
        end_average_s=p.end_average / rate_hz,
        max_interval_s=p.max_interval,
        method=p.method,
        max_accel_mps2=p.a_max,
        max_decel_mps2=p.a_min,
        max_speed_mps=p.v_max,
        quantisation_sigmas=p.noise_sigmas,
    )


def reference_params(
    s: Settings, rate_hz: float, pulse_m: float = 0.0, vehicle: Vehicle | None = None
) -> ref.Params:
    """The reference's plain parameters for the engine's :class:`Settings`."""
    vehicle = Vehicle() if vehicle is None else vehicle
    return ref.Params(
        sigma_u=s.jerk_rate_std_mps4,
        observer_start=s.observer_start,
        v0=s.initial_speed_mps,
        window=s.samples("window_s", rate_hz, least=2),
        v_min=s.min_speed_mps,
        eps1=s.start_threshold_mps2,
        eps2=s.end_threshold_mps2,
        onset=s.onset,
        end=s.end,
        band=s.quiet_band_mps2,
        end_guard=s.samples("end_guard_s", rate_hz),
        acceptance=s.acceptance,
        interpolation=s.interpolation,
        eps3_0=s.acceptance_tolerance_mps2,
        eps3_1=s.acceptance_tolerance_growth_mps3,
        max_correction=s.max_correction_mps,
        endpoint_tol=s.endpoint_tolerance_mps2,
        max_chord=s.max_chord_error_m,
        end_average=max(1, s.samples("end_average_s", rate_hz)),
        max_interval=s.max_interval_s,
        method=s.method,
        a_max=s.max_accel_mps2,
        a_min=s.max_decel_mps2,
        v_max=s.max_speed_mps,
        # the vehicle's limits of the size guard and the pulse (its slack)
        veh_accel=vehicle.max_accel_mps2,
        veh_decel=vehicle.max_decel_mps2,
        pulse_m=pulse_m,
        # x(0), P(0) are the estimate at sample 0 (§3; engine bug B1, fixed) and the end
        # averages see all their samples (engine bug B3, fixed)
        start_before_first_sample=False,
        ring_limited=False,
        noise_sigmas=s.quantisation_sigmas,
    )


# --- random logs -----------------------------------------------------------------------


def make_log(
    rng: np.random.Generator, n: int, rate_hz: float, axle: Axle, bursts: int, from_rest: bool
) -> np.ndarray:
    """Raw wrapped counts of a wheel: a smooth train speed plus slip/slide bursts."""
    T = 1.0 / rate_hz
    accel = np.zeros(n)
    for k in np.sort(rng.integers(0, n, 4)):
        accel[k:] = rng.uniform(-0.5, 0.6)
    v0 = 0.0 if from_rest else rng.uniform(0.5, 30.0)
    # 0-40 m/s: within v_max (70 m/s) of the glitch test and the counter widths drawn.
    train = np.clip(v0 + np.cumsum(accel) * T, 0.0, 40.0)
    wheel = train.copy()
    for _ in range(bursts):
        width = int(rng.integers(max(3, n // 40), max(4, n // 4)))
        k = int(rng.integers(0, max(1, n - width)))
        t = np.arange(min(width, n - k)) / width
        amp = rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 2.0)
        wheel[k : k + t.size] += amp * np.sin(np.pi * t) * (1 + 0.6 * np.sin(5 * np.pi * t))
    wheel = np.maximum(wheel, 0.0)  # a slide can lock the wheel, never turn it back
    pulses = np.floor(np.cumsum(wheel) * T / axle.pulse_distance_m).astype(np.int64)
    return (pulses + int(rng.integers(0, axle.counter_modulus))) % axle.counter_modulus


@st.composite
def cases(draw: st.DrawFn, max_n: int = 3000) -> tuple[np.ndarray, Axle, float, ref.Params]:
    start = draw(st.sampled_from(["rest", "steady"]))
    if start == "rest":
        # The engine's Riccati start needs up to 1e6 Python steps (minutes) for models
        # whose gain never gets within 1e-12 of scipy's DARE gain (engine bug B2), and
        # ~1 s per new model even when it does: a few models that converge, cached.
        rate = draw(st.sampled_from([10.0, 20.0, 50.0, 100.0]))
        c, P = draw(st.sampled_from([(3.0188, 60), (2.0, 10)]))
        sigma_u = 10.0
    else:
        rate = draw(st.sampled_from([10.0, 20.0, 50.0, 100.0, 200.0, 400.0, 1000.0]))
        c = draw(st.floats(0.5, 4.0))
        P = draw(st.integers(1, 400))
        sigma_u = draw(st.floats(0.1, 10.0))
    n = draw(st.integers(100, max_n))
    # Enough bits that one sample's pulses (at most ~40 m/s) cannot alias a wrap.
    need = math.ceil(math.log2(42.0 / rate / (c / P) + 2)) + 1
    bits = draw(st.integers(max(1, need), max(need, 24)))
    axle = Axle(circumference_m=c, pulses_per_rev=P, counter_bits=bits)
    seed = draw(st.integers(0, 2**32 - 1))
    raw = make_log(
        np.random.default_rng(seed),
        n,
        rate,
        axle,
        bursts=draw(st.integers(0, 4)),
        from_rest=draw(st.booleans()),
    )
    window = draw(st.integers(2, max(2, n // 4)))
    eps1 = draw(st.floats(0.02, 0.5))
    # Wide tolerances half of the time, so that accepted intervals are common too.
    tolerance = st.one_of(st.just(math.inf), st.floats(0.01, 0.5), st.floats(0.5, 20.0))
    p = ref.Params(
        sigma_u=sigma_u,
        observer_start=start,
        v0=draw(st.one_of(st.just(0.0), st.floats(0.0, 20.0))),
        window=window,
        v_min=draw(st.floats(0.0, 2.0)),
        eps1=eps1,
        eps2=eps1 * draw(st.floats(0.2, 1.0)),
        onset=draw(st.sampled_from(["crossing", "search-back"])),
        end=draw(st.sampled_from(["crossing", "last-excursion"])),
        band=draw(st.floats(0.03, 1.0)),
        end_guard=draw(st.integers(0, window)),
        acceptance=draw(st.sampled_from(["mean", "edges"])),
        interpolation=draw(st.sampled_from(["linear", "hermite"])),
        eps3_0=draw(st.one_of(st.floats(0.0, 0.5), st.floats(0.5, 20.0))),
        eps3_1=draw(st.floats(0.0, 0.01)),
        max_correction=draw(tolerance),
        endpoint_tol=draw(tolerance),
        max_chord=draw(tolerance),
        end_average=draw(st.integers(1, max(1, n // 10))),
        max_interval=draw(st.one_of(st.just(math.inf), st.floats(0.5, 60.0))),
        method=draw(st.sampled_from(["paper", "paper", "paper", "truncation", "raw"])),
        a_max=draw(st.floats(0.05, 1.0)),
        a_min=-draw(st.floats(0.05, 1.5)),
        # the quantisation-noise tests (R13) a third of the time
        noise_sigmas=draw(st.one_of(st.just(0.0), st.just(0.0), st.floats(0.5, 4.0))),
    )
    return raw, axle, rate, p


# --- comparing -------------------------------------------------------------------------


def run_both(raw: np.ndarray, axle: Axle, rate: float, p: ref.Params):  # type: ignore[no-untyped-def]
    """The engine's result and the reference's output for the same log and settings.

    The ``search-back`` start and ``last-excursion`` end are taken from the engine's
    events (their walks are not pinned down by the documentation; reference_paper.py,
    "Not verified"); everything else the reference computes on its own.
    """
    s = engine_settings(p, rate)
    vehicle = Vehicle(max_accel_mps2=p.veh_accel, max_decel_mps2=p.veh_decel)
    result = compensate_axle(raw, axle, rate, s, vehicle=vehicle)
    given = [(e.start_index, e.end_index) for e in result.events]
    out = ref.run(
        raw,
        axle.circumference_m,
        axle.pulses_per_rev,
        axle.counter_bits,
        rate,
        reference_params(s, rate, axle.pulse_distance_m, vehicle),
        given=given,
    )
    return result, out


def close(actual: np.ndarray, expected: np.ndarray, rtol: float, name: str) -> None:
    """Equal within ``rtol`` of the largest magnitude of ``expected`` (and 1e-12)."""
    scale = max(1.0, float(np.max(np.abs(expected)))) if expected.size else 1.0
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale, err_msg=name)


def assert_agree(result, out: ref.Output) -> None:  # type: ignore[no-untyped-def]
    close(result.speed_raw_mps, out.speed_raw, 1e-9, "observer speed")
    close(result.accel_mps2, out.accel, 1e-9, "observer acceleration")
    # The deviation is compared as a variance: near zero its square root magnifies the
    # rounding of any running-sum formula (a 1e-16 variance error is a 1e-8 deviation).
    close(result.accel_std_mps2**2, out.accel_std**2, 1e-10, "rolling variance")
    close(result.speed_mps, out.speed, 1e-9, "compensated speed")
    np.testing.assert_allclose(result.distance_raw_m, out.distance_raw, rtol=0, atol=1e-6)
    # the onboard distance (corrections from the decided sample, ALGORITHM.md section 4)
    np.testing.assert_allclose(result.distance_online_m, out.distance, rtol=0, atol=1e-6)
    engine = [(e.start_index, e.end_index, e.decided_index, e.accepted) for e in result.events]
    mine = [(iv.k1, iv.k2, iv.decided, iv.accepted) for iv in out.intervals]
    assert engine == mine
    np.testing.assert_array_equal(result.slip, out.slip)
    for e, iv in zip(result.events, out.intervals, strict=True):
        if iv.still_open or not iv.k2 > iv.k1:
            continue
        assert e.correction_m == pytest.approx(iv.correction, rel=0, abs=1e-6)
        scale = 1e-9 * max(1.0, float(np.max(np.abs(out.accel))))
        assert e.slope_mps2 == pytest.approx(iv.slope, rel=0, abs=scale)
        assert e.reference_mps2 == pytest.approx(iv.reference, rel=0, abs=scale)
        assert e.tolerance_mps2 == pytest.approx(iv.tolerance, rel=1e-12)
        assert e.start_accel_mps2 == pytest.approx(iv.a1, rel=0, abs=scale)
        assert e.end_accel_mps2 == pytest.approx(iv.a2, rel=0, abs=scale)


# --- the property tests ----------------------------------------------------------------


# No shrinking: a failing log of 3000 samples shrinks for minutes; the failure prints it.
NO_SHRINK = [Phase.explicit, Phase.reuse, Phase.generate]


@settings(max_examples=20, phases=NO_SHRINK, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_engine_agrees_with_reference_under_every_variant(case):
    raw, axle, rate, p = case
    result, out = run_both(raw, axle, rate, p)
    # A decision that lies within 1e-9 of its threshold is rounding's to make.
    assume(out.margin > 1e-9)
    assert_agree(result, out)


def permissive(p: ref.Params) -> ref.Params:
    """``p`` with Step 5 and every guard wide open: every closed interval is accepted."""
    return dataclasses.replace(
        p,
        method="paper",
        eps3_0=1e6,
        max_correction=math.inf,
        endpoint_tol=math.inf,
        max_chord=math.inf,
        max_interval=math.inf,
        v_min=0.0,  # no standstill guard
        veh_accel=20.0,  # the widest limits a Vehicle takes
        veh_decel=20.0,
    )


@settings(max_examples=10, phases=NO_SHRINK, suppress_health_check=[HealthCheck.too_slow])
@given(cases(max_n=1500))
def test_engine_agrees_with_reference_on_accepted_intervals(case):
    # Step 6 and the distance bookkeeping, which the first test reaches less often.
    raw, axle, rate, p = case
    result, out = run_both(raw, axle, rate, permissive(p))
    assume(out.margin > 1e-9)
    closed = [iv for iv in out.intervals if not iv.still_open and iv.k2 > iv.k1]
    # left: the guards that are not settings (the vehicle's limits, the quantisation) and
    # the noise guard's own test (a correction within its noise, R13)
    left = {"limits", "quantisation", "noise"}
    assert all(iv.accepted or set(iv.reasons) <= left for iv in closed)
    assert_agree(result, out)


def test_the_random_logs_reach_every_decision():
    # The agreement above is not vacuous: the same generator opens intervals that are
    # accepted and refused for each reason, under both end and onset variants.
    strategy = cases(max_n=1500)
    reasons: set[str] = set()
    accepted = 0

    @settings(max_examples=30, database=None, derandomize=True)
    @given(strategy)
    def collect(case):  # type: ignore[no-untyped-def]
        nonlocal accepted
        raw, axle, rate, p = case
        _, out = run_both(raw, axle, rate, p)
        for iv in out.intervals:
            reasons.update(iv.reasons)
            accepted += iv.accepted

    collect()
    assert accepted >= 1
    assert {"step 5", "still open"} <= reasons
    assert len(reasons) >= 3  # of step 5, endpoint, chord, correction, too long, still open


# --- exact cases -----------------------------------------------------------------------


@pytest.mark.parametrize("start", ["rest", "steady"])
def test_noise_free_constant_acceleration_gives_exact_speed_after_convergence(start):
    # d(k) = (p k + q k^2) pulses exactly: a quadratic path lies in the model with u = 0,
    # so once the gain has converged the observer's error decays to zero (§3). (The
    # numbers are not a train's: integer pulses at every sample need a = 2 q (c/P) / T^2.)
    rate, axle = 10.0, Axle(circumference_m=3.0188, pulses_per_rev=60, counter_bits=16)
    pulse_m, T = axle.pulse_distance_m, 1.0 / rate
    k = np.arange(1000)
    p_, q_ = 3, 1
    raw = (p_ * k + q_ * k**2) % axle.counter_modulus
    speed = p_ * pulse_m / T + 2 * q_ * pulse_m / T**2 * k * T
    accel = 2 * q_ * pulse_m / T**2
    p = ref.Params(sigma_u=10.0, observer_start=start, method="raw", v_max=1e4)
    result, out = run_both(raw, axle, rate, p)
    tail = slice(500, None)
    for name, v, a in (
        ("reference", out.speed_raw, out.accel),
        ("engine", result.speed_raw_mps, result.accel_mps2),
    ):
        np.testing.assert_allclose(v[tail], speed[tail], rtol=1e-12, atol=0, err_msg=name)
        np.testing.assert_allclose(a[tail], accel, rtol=1e-9, atol=0, err_msg=name)


@pytest.mark.parametrize(
    ("rate", "sigma", "c", "P"), [(100.0, 1.0, 3.0188, 60), (10.0, 10.0, 2.0, 10)]
)
def test_steady_gain_equals_scipy_dare_solution(rate, sigma, c, P):
    # The engine's steady gain, read from its response to one pulse at sample 5: with
    # x-(5) = 0 the correction is K (c / P), so speed and acceleration there are K[1], K[2].
    axle = Axle(circumference_m=c, pulses_per_rev=P)
    raw = np.r_[np.zeros(5, np.int64), np.ones(20, np.int64)]
    s = engine_settings(ref.Params(sigma_u=sigma, observer_start="steady", method="raw"), rate)
    result = compensate_axle(raw, axle, rate, s)
    A, _B, H, Q, R = ref.model(1 / rate, sigma, c / P)
    Pr = scipy.linalg.solve_discrete_are(A.T, H.T, Q, R)
    K = (Pr @ H.T / (H @ Pr @ H.T + R))[:, 0]
    pulse = c / P
    np.testing.assert_allclose(result.speed_raw_mps[5] / pulse, K[1], rtol=1e-9)
    np.testing.assert_allclose(result.accel_mps2[5] / pulse, K[2], rtol=1e-9)
    np.testing.assert_allclose(ref.dare_gain(1 / rate, sigma, pulse), K, rtol=1e-12)


# --- engine bugs found by the reference (B1 and B3, fixed) ----------------------------


@pytest.mark.parametrize("start", ["rest", "steady"])
def test_known_initial_speed_is_kept_on_a_noise_free_log(start):
    # ALGORITHM.md §3: x(0) = [0, v0, 0, 0] at sample 0. A log at exactly v0 (two pulses
    # a sample) then needs no correction at all: the reference keeps v0 to 1e-12. The
    # engine used to predict x(0) from x0 as if x0 were one sample earlier, saw y(0) one
    # sample's travel short, dipped (to 6.9 m/s from 10 m/s at 10 Hz) and lost v0*T.
    rate, axle = 10.0, Axle(circumference_m=3.0, pulses_per_rev=60)
    raw = np.arange(3000) * 20 % axle.counter_modulus  # 1 m a sample: 10 m/s
    p = ref.Params(observer_start=start, v0=10.0, method="raw")
    out = ref.run(raw, 3.0, 60, 16, rate, p)
    np.testing.assert_allclose(out.speed_raw, 10.0, rtol=0, atol=1e-9)
    result = compensate_axle(raw, axle, rate, engine_settings(p, rate))
    np.testing.assert_allclose(result.speed_raw_mps, 10.0, rtol=0, atol=1e-6)


def test_time_varying_gain_reaches_its_switch_criterion():
    # README: the rest start runs the time-varying gain "then the DARE gain once within
    # 1e-12". For this model (10 Hz, sigma_u 0.1, a 2 mm pulse) the Riccati recursion
    # settles 7e-12 (relative) from scipy's DARE gain and never meets the criterion, so
    # the engine iterates in Python up to max_samples (1e6 by default: 110-250 s per axle).
    from slipslide.observer import observer_gains

    gains = observer_gains(0.1, 0.1, 0.002, max_samples=5000)
    assert gains.convergence_samples < 5000


def test_end_accelerations_average_end_average_samples():
    # README: end_average_samples (50) are averaged "up to k1" and "up to k2", and the
    # endpoint guard checks every one of them. The engine used to average only the
    # samples its ring buffer (N + 1) still held when the interval opened / closed: with
    # search-back (k1 up to N samples before the crossing) here 37 samples instead of 50.
    # The ring now holds N + L samples.
    import synthetic

    rng = np.random.default_rng(12)
    speed, wheel = synthetic.profile(rng, 6000, slips=3)
    speed, wheel, _ = synthetic.with_ramp(speed, wheel)
    raw = synthetic.counts_from_distance(np.cumsum(wheel) * 0.01)
    s = Settings.preset("recommended")
    result = compensate_axle(raw, synthetic.AXLE, 100.0, s)
    a, L = result.accel_mps2, max(1, s.samples("end_average_s", 100.0))
    closed = [e for e in result.events if not math.isnan(e.slope_mps2)]
    assert closed
    for e in closed:
        k1, k2 = e.start_index, e.end_index
        assert e.start_accel_mps2 == pytest.approx(a[max(0, k1 - L + 1) : k1 + 1].mean(), abs=1e-9)
        assert e.end_accel_mps2 == pytest.approx(a[max(0, k2 - L + 1) : k2 + 1].mean(), abs=1e-9)


@pytest.mark.slow
@settings(max_examples=300, phases=NO_SHRINK, suppress_health_check=[HealthCheck.too_slow])
@given(cases(max_n=3000))
def test_engine_agrees_with_reference_bigger_sweep(case):
    raw, axle, rate, p = case
    for q in (p, permissive(p)):
        result, out = run_both(raw, axle, rate, q)
        assume(out.margin > 1e-9)
        assert_agree(result, out)
