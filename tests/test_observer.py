"""The observer (ALGORITHM.md §3): exact cases, the DARE gain, an independent filter."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from slipslide.observer import observe, observer_gains, steady_state_gain
from slipslide.observer.model import model_matrices

T = 0.01
Q_M = 3.0188 / 60


def test_steady_gain_solves_the_riccati_equation():
    A, _, H, Q, R = model_matrices(T, 2.0, Q_M)
    P = scipy.linalg.solve_discrete_are(A.T, H.T, Q, R)
    # P = A (P - P H' (H P H' + R)^-1 H P) A' + Q, the a-priori form
    S = H @ P @ H.T + R
    P_next = A @ (P - P @ H.T @ np.linalg.inv(S) @ H @ P) @ A.T + Q
    np.testing.assert_allclose(P_next, P, rtol=1e-9, atol=1e-18)
    K = steady_state_gain(T, 2.0, Q_M)
    np.testing.assert_allclose(K, (P @ H.T / S)[:, 0], rtol=1e-12)


@pytest.mark.parametrize("sigma", [0.5, 2.0, 10.0])
def test_time_varying_gain_converges_to_the_dare_gain(sigma):
    g = observer_gains(T, sigma, Q_M, from_rest=True)
    assert g.sequence.shape[0] > 10
    np.testing.assert_allclose(g.sequence[-1], g.steady, rtol=1e-9)
    # starts from P0 = 0: the first gain is small, the distance gain grows
    assert g.sequence[0, 0] < g.steady[0]


def test_paper_convergence_time_about_600_samples():
    # Paper III-B: "in about 600 samples or 6 s, the Kalman gain converged"; with
    # sigma_u = 10 m/s^4 our gain is within 1e-9 (relative) of the DARE gain by then.
    g = observer_gains(T, 10.0, Q_M, rtol=1e-9)
    assert 400 <= g.convergence_samples <= 800


def test_noise_free_constant_acceleration_gives_exact_speed_after_convergence():
    n = 6000
    t = np.arange(n) * T
    a0, v0 = 0.3, 2.0
    y = v0 * t + 0.5 * a0 * t**2  # exact distance, no quantisation
    gains = observer_gains(T, 2.0, Q_M, from_rest=False)
    obs = observe(y, T, gains)
    # a constant-acceleration path lies in the model's null space of u: error decays to 0
    np.testing.assert_allclose(obs.speed_mps[-1000:], v0 + a0 * t[-1000:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(obs.accel_mps2[-1000:], a0, rtol=0, atol=1e-9)


def test_agrees_with_filterpy_to_1e9(rng):
    from filterpy.kalman import KalmanFilter

    sigma = 2.0
    A, _B, H, Q, R = model_matrices(T, sigma, Q_M)
    n = 3000
    speed = np.clip(np.cumsum(rng.normal(0, 0.02, n)) + 3.0, 0, None)
    y = np.floor(np.cumsum(speed) * T / Q_M) * Q_M
    kf = KalmanFilter(dim_x=4, dim_z=1)
    kf.F, kf.H, kf.Q, kf.R = A, H, Q, R
    # ALGORITHM.md §3: x(0) = [y(0), 0, 0, 0], P(0) = 0 is the estimate at sample 0;
    # every later sample is one predict/update step
    kf.x = np.array([[y[0]], [0.0], [0.0], [0.0]])
    kf.P = np.zeros((4, 4))
    ref_v = np.zeros(n)
    ref_a = np.zeros(n)
    gains = np.empty((n - 1, 4))
    for k in range(1, n):
        kf.predict()
        kf.update(y[k])
        gains[k - 1] = kf.K[:, 0]
        ref_v[k] = kf.x[1, 0]
        ref_a[k] = kf.x[2, 0]
    g = observer_gains(T, sigma, Q_M, from_rest=True)
    m = g.convergence_samples
    np.testing.assert_allclose(gains[:m], g.sequence, rtol=1e-9, atol=1e-12)
    obs = observe(y, T, g)
    np.testing.assert_allclose(obs.speed_mps, ref_v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(obs.accel_mps2, ref_a, rtol=0, atol=1e-9)


def test_steady_and_rest_starts_agree_once_converged(rng):
    y = np.floor(np.cumsum(np.full(8000, 4.0)) * T / Q_M) * Q_M
    a = observe(y, T, observer_gains(T, 2.0, Q_M, from_rest=True)).speed_mps
    b = observe(y, T, observer_gains(T, 2.0, Q_M, from_rest=False)).speed_mps
    assert abs(a[-1] - b[-1]) < 1e-9


def test_a_log_that_starts_while_moving():
    from slipslide import Axle, Odometer, Settings, compensate_axle

    axle = Axle(circumference_m=3.0188)
    n = 3000
    # already at 13.7 m/s when the log starts (away from the 3-pulses-a-sample beat at 15.1)
    d = 13.7 * np.arange(n) * T + 0.3
    raw = (np.floor(d / axle.pulse_distance_m).astype(np.int64) + 123) % 65536
    truth = d - d[0]
    at_rest = compensate_axle(raw, axle, settings=Settings(observer_start="rest"))
    moving = compensate_axle(raw, axle, settings=Settings(observer_start="moving"))
    auto = compensate_axle(raw, axle)  # the default detects the moving start
    np.testing.assert_array_equal(auto.distance_m, moving.distance_m)
    # the paper's start at rest loses the observer's start transient in distance
    assert abs(at_rest.distance_raw_m[-1] - truth[-1]) > 5.0
    # started from the estimated speed: within a few pulses (the 1 s estimate carries
    # the quantisation of the counts); what is left of the start transient is refused
    assert abs(moving.distance_raw_m[-1] - truth[-1]) < 5 * axle.pulse_distance_m
    assert abs(moving.distance_m[-1] - truth[-1]) < 5 * axle.pulse_distance_m
    assert abs(moving.speed_raw_mps[0] - 13.7) < 0.05
    # a streaming unit buffers the first second, fits the same start and agrees
    for s in (Settings(), Settings(observer_start="moving")):
        odo = Odometer(axle, settings=s, record=True)
        for c in raw:
            odo.update(int(c))
        np.testing.assert_array_equal(odo.finish().distance_m, moving.distance_m)


@pytest.mark.parametrize("rate", [10.0, 100.0, 1000.0, 3.0e4, 1.0e6])
def test_gains_at_any_rate_are_a_stable_filter_that_tracks_a_forward_run(rate):
    # issue 12: 10 Hz .. 1 MHz either works or fails clearly; never a wrong gain
    from slipslide import Axle, Settings, compensate_axle

    axle = Axle(circumference_m=3.0188)
    g = observer_gains(1.0 / rate, 1.0, axle.pulse_distance_m)
    A, _, H, _, _ = model_matrices(1.0 / rate, 1.0, axle.pulse_distance_m)
    closed = (np.eye(4) - np.outer(g.steady, H[0])) @ A
    assert np.all(np.isfinite(g.table))
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 1.0
    n = int(min(20 * rate, 400_000))
    d = 7.3 * np.arange(n) / rate  # a forward run at 7.3 m/s
    raw = np.floor(d / axle.pulse_distance_m).astype(np.int64) % 65536
    settings = Settings(observer_start="steady", initial_speed_mps=7.3, method="raw")
    r = compensate_axle(raw, axle, rate, settings)
    # (the unconverged gain of issue 12 gave -842 m at 3e4 Hz for such a run)
    assert abs(r.speed_raw_mps[-1] - 7.3) < 0.15  # 1 MHz: a pulse every 7000 samples
    assert abs(r.distance_raw_m[-1] - d[-1]) < 0.01 * d[-1]


def test_an_impossible_gain_fails_fast_and_names_the_setting():
    from slipslide.errors import InputError

    with pytest.raises(InputError, match="jerk_rate_std_mps4"):
        observer_gains(1e-6, 1e-150, Q_M)  # 1 MHz with an absurd sigma_u: no noise left
