"""State-space model and Kalman gains of the observer (ALGORITHM.md §3, paper eq. 6).

State ``x = [d, v, a, j]``: distance (m), speed (m/s), acceleration (m/s^2) and jerk
(m/s^3), driven by the derivative of jerk ``u`` (white, std ``sigma_u``, m/s^4). The
measurement is the encoder distance, whose only modelled error is quantisation,
uniform over one pulse distance ``c/P``.

The paper starts at rest with ``x(0) = 0`` and ``P(0) = 0`` and observes that the gain
converges in about 600 samples; it then runs the steady-state gain, the solution of the
discrete algebraic Riccati equation. :func:`observer_gains` gives both: the time-varying
gain sequence up to convergence, then the DARE gain.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from slipslide.engine.observer import SPEED_GAIN_ROWS
from slipslide.errors import InputError


def model_matrices(
    sample_period_s: float, jerk_rate_std_mps4: float, pulse_distance_m: float
) -> tuple[NDArray[np.float64], ...]:
    """``A, B, H, Q, R`` of paper eq. (6) for sampling period ``T``.

    Returns
    -------
    A, B, H, Q, R : ndarray
        Shapes (4, 4), (4,), (1, 4), (4, 4), (1, 1).
    """
    T = sample_period_s
    # eq. (6): x(k+1) = A x(k) + B u(k), a chain of four integrators sampled at T.
    A = np.array(
        [
            [1.0, T, T**2 / 2, T**3 / 6],
            [0.0, 1.0, T, T**2 / 2],
            [0.0, 0.0, 1.0, T],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    B = np.array([T**4 / 24, T**3 / 6, T**2 / 2, T])
    # eq. (6): y(k) = H x(k) + e_q(k), the encoder measures distance only.
    H = np.array([[1.0, 0.0, 0.0, 0.0]])
    # process noise enters through B: Q = sigma_u^2 B B^T.
    Q = jerk_rate_std_mps4**2 * np.outer(B, B)
    # quantisation uniform over one pulse: variance (c/P)^2 / 12.
    R = np.array([[pulse_distance_m**2 / 12.0]])
    return A, B, H, Q, R


def scaled_model(
    sample_period_s: float, jerk_rate_std_mps4: float, pulse_distance_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, NDArray[np.float64]]:
    """The model of eq. (6) in scaled coordinates, free of powers of ``T``.

    With ``x' = D x``, ``D = diag(1, T, T^2, T^3)``, the transition matrix ``A' = D A D^-1``
    no longer depends on ``T``, and with the measurement noise normalised to 1 the
    process noise is ``Q' = r b b'`` with ``r = sigma_u^2 T^8 / R`` and ``b = D B / T^4``.
    Solving there keeps the Riccati equation well conditioned from 10 Hz to 1 MHz, where
    the unscaled matrices span 50 orders of magnitude. Returns ``A', Q', r, D``; the gain
    of the original model is ``K = K' / D``.
    """
    T = sample_period_s
    A = np.array(
        [
            [1.0, 1.0, 1.0 / 2, 1.0 / 6],
            [0.0, 1.0, 1.0, 1.0 / 2],
            [0.0, 0.0, 1.0, 1.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    b = np.array([1.0 / 24, 1.0 / 6, 1.0 / 2, 1.0])
    ratio = jerk_rate_std_mps4**2 * T**8 / (pulse_distance_m**2 / 12.0)
    D = np.array([1.0, T, T * T, T**3])
    return A, ratio * np.outer(b, b), ratio, D


def _gain_error(sample_period_s: float, jerk_rate_std_mps4: float, what: str) -> InputError:
    return InputError(
        f"cannot compute the observer gain at {1.0 / sample_period_s:g} Hz with "
        f"jerk_rate_std_mps4 = {jerk_rate_std_mps4:g} ({what}); choose a jerk_rate_std_mps4 "
        "nearer 0.1-100 or resample the log",
        field="jerk_rate_std_mps4",
    )


def _checked_gain(
    A: NDArray[np.float64], Q: NDArray[np.float64], sample_period_s: float, jerk: float
) -> NDArray[np.float64]:
    """The steady-state Kalman gain of ``x(k+1) = A x(k) + w``, ``z = x_0 + e`` (``Q`` the
    covariance of ``w``, ``e``'s variance 1), solved directly and then checked: the
    solution must satisfy the Riccati equation and the filter must be stable, else
    :class:`~slipslide.InputError` says so (fails fast rather than a wrong gain)."""
    n = A.shape[0]
    H = np.zeros((1, n))
    H[0, 0] = 1.0
    try:
        # a-priori (predicted) covariance of the filter at steady state
        with warnings.catch_warnings():
            # scipy's balancing step may warn on a cast near 1 MHz; the solution is
            # checked below, which is what matters
            warnings.simplefilter("ignore", RuntimeWarning)
            P = scipy.linalg.solve_discrete_are(A.T, H.T, Q, np.array([[1.0]]))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise _gain_error(sample_period_s, jerk, str(exc)) from None
    S = P[0, 0] + 1.0
    K = P[:, 0] / S
    residual = A @ (P - np.outer(P[:, 0], P[0, :]) / S) @ A.T + Q - P
    closed_loop = (np.eye(n) - np.outer(K, H[0])) @ A
    if not (
        np.all(np.isfinite(K))
        and np.max(np.abs(residual)) <= 1e-8 * np.max(np.abs(P))
        and np.max(np.abs(np.linalg.eigvals(closed_loop))) < 1.0
    ):
        raise _gain_error(sample_period_s, jerk, "the Riccati solution fails its check")
    return K


def steady_state_gain(
    sample_period_s: float, jerk_rate_std_mps4: float, pulse_distance_m: float
) -> NDArray[np.float64]:
    """The steady-state Kalman gain ``K`` from the DARE, shape (4,).

    Solved directly (scipy's ``solve_discrete_are``) in the scaled coordinates of
    :func:`scaled_model`, then checked: the solution must satisfy the Riccati equation
    and the filter must be stable, else :class:`~slipslide.InputError` says so (fails fast
    rather than returning a wrong gain).

    Examples
    --------
    >>> K = steady_state_gain(0.01, 10.0, 3.0188 / 60)
    >>> K.shape
    (4,)
    """
    A, Q, ratio, D = scaled_model(sample_period_s, jerk_rate_std_mps4, pulse_distance_m)
    if not (ratio > 1e-280 and math.isfinite(ratio)):
        raise _gain_error(
            sample_period_s, jerk_rate_std_mps4, "the model's noise ratio under/overflows"
        )
    K = _checked_gain(A, Q, sample_period_s, jerk_rate_std_mps4)
    return np.ascontiguousarray(K / D)


@dataclass(frozen=True, kw_only=True)
class ObserverGains:
    """Gains the observer runs with.

    Attributes
    ----------
    sequence : ndarray, shape (n, 4)
        Time-varying gains for samples ``0 .. n-1`` (empty for the steady start).
    steady : ndarray, shape (4,)
        The DARE gain used from sample ``n`` on.
    """

    sequence: NDArray[np.float64]
    steady: NDArray[np.float64]

    @property
    def convergence_samples(self) -> int:
        return int(self.sequence.shape[0])

    @cached_property
    def table(self) -> NDArray[np.float64]:
        """The sequence with the steady gain appended as the last row (kernel layout)."""
        return np.ascontiguousarray(np.vstack([self.sequence, self.steady[None, :]]))


def observer_gains(
    sample_period_s: float,
    jerk_rate_std_mps4: float,
    pulse_distance_m: float,
    *,
    from_rest: bool = True,
    rtol: float = 1e-12,
    max_samples: int = 1 << 20,
) -> ObserverGains:
    """Gains for the observer: the paper's time-varying start, then the DARE gain.

    The Riccati recursion (compiled, in the scaled coordinates of :func:`scaled_model`)
    runs from ``P(0) = 0`` until every gain component is within ``rtol`` (relative) of
    the DARE gain, or for ``max_samples`` samples at most (about 10 s of log at 100 kHz);
    from there on the DARE gain is used.

    Examples
    --------
    >>> g = observer_gains(0.01, 10.0, 3.0188 / 60)
    >>> 300 < g.convergence_samples < 3000
    True
    """
    steady = steady_state_gain(sample_period_s, jerk_rate_std_mps4, pulse_distance_m)
    if not from_rest:
        return ObserverGains(sequence=np.zeros((0, 4)), steady=steady)
    from slipslide.engine.observer import riccati_gains

    A, Q, _, D = scaled_model(sample_period_s, jerk_rate_std_mps4, pulse_distance_m)
    out = np.empty((max_samples, 4))
    n = riccati_gains(A, Q, 1.0, np.ascontiguousarray(steady * D), rtol, out)
    sequence = np.ascontiguousarray(out[:n] / D)
    return ObserverGains(sequence=sequence, steady=steady)


# --- a speed channel: the observer measures speed ---------------------------------------


def speed_gain(
    sample_period_s: float, jerk_rate_std_mps4: float, variance: float, missed: int = 0
) -> NDArray[np.float64]:
    """Steady-state gain ``(0, K_v, K_a, K_j)`` of the observer on a speed channel.

    The measurement is ``z = v + e``, ``H = [0, 1, 0, 0]``, with variance ``variance``
    (quantisation ``resolution^2 / 12`` plus noise). The distance is not observable from
    speed: it is the integral of the estimated motion (its gain is 0), and the DARE is
    solved on ``[v, a, j]`` (the model of ALGORITHM.md §3 without its first row), in the
    scaled coordinates ``[v, T a, T^2 j]`` of :func:`scaled_model`. ``missed`` empty
    samples before a measurement (a sparse or irregular stream on the sample grid): the
    gain of the same model sampled every ``missed + 1`` periods, the process noise summed
    over them (the lifted system), solved directly and checked as
    :func:`steady_state_gain` is.

    Examples
    --------
    >>> K = speed_gain(0.01, 1.0, 0.03**2 / 12)
    >>> float(K[0]), bool(0 < K[1] < 1)
    (0.0, True)
    """
    T = sample_period_s
    if not (variance > 0 and math.isfinite(variance)):
        raise InputError(f"must be > 0, got {variance!r}", field="resolution")
    A1 = np.array([[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    b = np.array([1.0 / 6, 1.0 / 2, 1.0])
    ratio = jerk_rate_std_mps4**2 * T**6 / variance
    if not (ratio > 1e-280 and math.isfinite(ratio)):
        raise _gain_error(T, jerk_rate_std_mps4, "the model's noise ratio under/overflows")
    Q1 = ratio * np.outer(b, b)
    A = np.eye(3)
    Q = np.zeros((3, 3))
    for _ in range(missed + 1):  # x(k+m+1) = A^(m+1) x(k) + noise of every step
        Q = A1 @ Q @ A1.T + Q1
        A = A1 @ A
    K = _checked_gain(A, Q, T, jerk_rate_std_mps4)
    return np.array([0.0, K[0], K[1] / T, K[2] / (T * T)])


def speed_gains(
    sample_period_s: float, jerk_rate_std_mps4: float, variance: float, rows: int = 1
) -> NDArray[np.float64]:
    """The gain table of a speed channel, shape ``(rows, 4)``: row ``m`` is
    :func:`speed_gain` after ``m`` empty samples (``rows`` at most
    :data:`SPEED_GAIN_ROWS`; a longer run of empty samples uses the last row).

    Examples
    --------
    >>> G = speed_gains(0.01, 1.0, 0.03**2 / 12, rows=5)
    >>> G.shape, bool(np.all(np.diff(G[:, 1]) > 0))    # the longer the wait, the more trust
    ((5, 4), True)
    """
    rows = max(1, min(int(rows), SPEED_GAIN_ROWS))
    return np.ascontiguousarray(
        [_speed_gain_row(sample_period_s, jerk_rate_std_mps4, variance, m) for m in range(rows)]
    )


@lru_cache(maxsize=4096)
def _speed_gain_row(T: float, sigma: float, variance: float, missed: int) -> tuple[float, ...]:
    """:func:`speed_gain`, cached by row (each is a DARE solve of about 10 ms)."""
    return tuple(float(k) for k in speed_gain(T, sigma, variance, missed))


def quantisation_floor_mps2(rate_hz: float, pulse_distance_m: float, sigma_u: float) -> float:
    """Std of the observer's acceleration from white quantisation noise, m/s^2.

    The steady-state filter (DARE gain of ALGORITHM.md section 3) is linear and
    time-invariant from the counted distance to the acceleration; a counter read every
    ``T`` whose error is uniform over one pulse and independent from sample to sample
    (several pulses per sample, the low rates) gives it the variance ``(c/P)^2 / 12``
    times the sum of the squared impulse response (a discrete Lyapunov equation). Above
    about one pulse per sample the error is a sawtooth far above the observer's band, so
    this overstates the floor there. The paper method's thresholds must stand above it
    (docs/accuracy-rates.md: at 10-25 Hz they do not).

    Examples
    --------
    >>> round(quantisation_floor_mps2(10.0, 3.0188 / 60, 1.0), 3)
    0.095
    """
    T = 1.0 / rate_hz
    gain = steady_state_gain(T, sigma_u, pulse_distance_m)
    A = model_matrices(T, sigma_u, pulse_distance_m)[0]
    M = (np.eye(4) - np.outer(gain, [1.0, 0.0, 0.0, 0.0])) @ A  # x+(k+1) = M x+(k) + K y
    X = scipy.linalg.solve_discrete_lyapunov(M, np.outer(gain, gain))  # impulse Gramian
    return math.sqrt(pulse_distance_m**2 / 12.0 * float(X[2, 2]))


@dataclass(frozen=True, kw_only=True)
class QuantisationNoise:
    """What white quantisation noise makes of the observer's output at one rate.

    The steady-state filter is linear from the counted distance to the state; a counter
    error uniform over one pulse and independent from sample to sample (variance
    ``(c/P)^2 / 12``, the model's own ``R``) gives the state the covariance ``X`` of a
    discrete Lyapunov equation and the acceleration the autocovariance ``C(t) = (M^t
    X)[2, 2]`` at a lag of ``t`` samples. Every figure here follows from the gain, the
    pulse distance and the window lengths; none is a per-rate constant.

    Attributes
    ----------
    accel_var : float
        Variance of the observer's acceleration, (m/s^2)^2.
    speed_var : float
        Variance of the observer's speed, (m/s)^2.
    end_mean_var : float
        Variance of the mean of ``average`` consecutive accelerations (the guards' and the
        Hermite candidate's end accelerations), (m/s^2)^2.
    deviation_sq : float
        Expected squared rolling deviation over ``window`` samples, (m/s^2)^2.
    deviation_sq_std : float
        Standard deviation of the squared rolling deviation (Gaussian approximation:
        ``2 / N sum (1 - |t| / N) C(t)^2``), (m/s^2)^2.
    """

    accel_var: float
    speed_var: float
    end_mean_var: float
    deviation_sq: float
    deviation_sq_std: float


@lru_cache(maxsize=256)
def quantisation_noise(
    rate_hz: float, pulse_distance_m: float, sigma_u: float, window: int, average: int
) -> QuantisationNoise:
    """:class:`QuantisationNoise` of the steady-state observer at ``rate_hz``.

    ``window`` is the rolling deviation's length and ``average`` the end averages', in
    samples at that rate.

    Examples
    --------
    >>> q = quantisation_noise(10.0, 3.0188 / 60, 1.0, 50, 5)
    >>> round(q.accel_var ** 0.5, 3), round(q.speed_var ** 0.5, 3)
    (0.095, 0.04)
    """
    T = 1.0 / rate_hz
    gain = steady_state_gain(T, sigma_u, pulse_distance_m)
    A = model_matrices(T, sigma_u, pulse_distance_m)[0]
    M = (np.eye(4) - np.outer(gain, [1.0, 0.0, 0.0, 0.0])) @ A
    X = scipy.linalg.solve_discrete_lyapunov(M, np.outer(gain, gain)) * pulse_distance_m**2 / 12
    lags = max(window, average)
    C = np.empty(lags)
    P = X
    for lag in range(lags):
        C[lag] = P[2, 2]  # the autocovariance of the acceleration at this lag
        P = M @ P
    t = np.arange(window)
    w = np.where(t == 0, 1.0, 2.0) * (1.0 - t / window)  # both signs of each lag
    window_mean_var = float(np.sum(w * C[:window])) / window
    s = np.arange(average)
    wa = np.where(s == 0, 1.0, 2.0) * (1.0 - s / average)
    return QuantisationNoise(
        accel_var=float(X[2, 2]),
        speed_var=float(X[1, 1]),
        end_mean_var=max(0.0, float(np.sum(wa * C[:average])) / average),
        deviation_sq=max(0.0, float(X[2, 2]) - window_mean_var),
        deviation_sq_std=math.sqrt(max(0.0, 2.0 / window * float(np.sum(w * C[:window] ** 2)))),
    )
