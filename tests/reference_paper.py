"""A slow, plainly written NumPy reference of the paper's per-axle method.

Written from ALGORITHM.md sections 1, 3, 4 and 5 and the README's "Settings" and "Method
notes" sections alone, without reading the compiled engine (``slipslide.pipeline`` and the
kernels it calls). It is the oracle that ``tests/test_reference_paper.py`` checks
``slipslide.compensate_axle`` against. Every step is a Python loop over samples or a plain
NumPy expression; nothing here is fast or clever, on purpose.

Readings of my own, where ALGORITHM.md / the README leave a choice open
----------------------------------------------------------------------
R1  Unwrap (§1): ``n(0) = 0`` ("distance since the first sample"), then
    ``n(k) = n(k-1) + ((raw(k) - raw(k-1)) mod 2^M)``; a step above
    ``v_max T P / c + 1`` pulses is a glitch and raises (the reference does not repair).
R2  Observer start (§3): ``x(0) = [0, v0, 0, 0]`` (``v0 = initial_speed_mps``, 0 at rest)
    is the estimate at sample 0 and ``P(0) = 0`` (but see E1); for ``k >= 1``: predict
    ``x- = A x``, ``P- = A P A' + Q``, gain ``K = P- H' / (H P- H' + R)``, correct,
    ``P = (I - K H) P-``. (Correcting sample 0 with ``P-(0) = 0`` gives ``K = 0``, the same.)
    ``rest``: this time-varying gain until every component is within 1e-12 (relative,
    E1) of the DARE gain, the DARE gain from then on. ``steady``: the DARE gain at every sample ``k >= 1``.
R3  Rolling deviation (§4 step 2): population deviation (divide by the number of samples);
    for ``k < N - 1`` the deviation of the samples ``a(0..k)`` available so far.
R4  Opening (step 3): ``s(k) > eps1``, flag low and the observer speed ``v(k) >= v_min``
    (README ``min_speed_mps``). Closing (step 4): ``s(k) < eps2`` with the flag high. One
    transition per sample; the sample that closes an interval cannot open the next one.
R5  ``onset = crossing``: ``k1 = kc - 1`` (``kc`` the opening sample), not below 0.
    ``onset = search-back`` (the Settings docstring's words): baseline ``b = a(w0)``, the
    window's first sample ``w0 = max(0, kc - N + 1)``; ``j`` = the first sample of
    ``w0..kc`` with ``|a(j) - b| > band``; then ``k1`` = the last sample before ``j``
    with ``|a(i) - b| <= band / 4`` (``w0`` if none). If no sample leaves the band,
    ``k1 = kc - 1`` as for crossing.
R6  ``end = crossing``: ``k2 = kd`` (``kd`` the closing sample). ``end = last-excursion``:
    the last sample ``e`` of ``k1..kd`` with ``|a(e)| > band`` (band around zero, the
    paper's Fig. 3), ``k2 = min(e + guard, kd)``; ``k2 = kd`` if there is none.
    The interval is always decided at ``kd`` (``Event.decided_index``).
R7  Step 5, ``mean``: ``ref = mean(a(k1 .. k2-1))``; ``edges``: ``ref = (a(k1) + a(k2)) / 2``
    (README: "mean of a(k1), a(k2)"). Accept if ``|slope - ref| < eps3_0 + eps3_1 D``,
    ``D = (k2 - k1) T``, ``slope = (v(k2) - v(k1)) / D``.
R8  End accelerations: ``a1 = mean(a(k1-L+1 .. k1))``, ``a2 = mean(a(k2-L+1 .. k2))``
    (``L = end_average_samples``, clipped at sample 0).
R9  Guards (all must pass; any one refuses): ``D <= max_interval_s``; endpoint: every
    ``a`` of both end windows of R8 within ``endpoint_tol + eps3_1 D`` of ``slope``
    (the line's slope, also for Hermite); chord (linear only):
    ``|a2 - a1| D^2 / 12 <= max_chord_error_m``; ``|correction| / D <= max_correction``;
    standstill (issue 12): not both ``v(k1)`` and ``v(k2)`` below ``v_min``; vehicle limits
    (issue 12, README "Step 5 guards"): the corrected distance ``T sum v(k1..k2-1) +
    correction`` within ``[L - s, U + s]``, ``L, U`` the integrals of
    ``max(v1 - d t, v2 - a (D - t), 0)`` and ``min(v1 + a t, v2 + d (D - t))`` over
    ``[0, D]`` (``v1, v2 = max(v(k1), 0), max(v(k2), 0)``, ``a, d`` the vehicle's limits),
    refused outright when ``v2 - v1 > a D`` or ``v1 - v2 > d D``;
    slack ``s = 2 c/P + T (|v(k1)| + |v(k2)|)``; quantisation (README "Step 5 guards"):
    ``|correction| > 2 c/P``.
R10 Step 6: linear ``vc(i) = v(k1) + (v(k2) - v(k1)) (i - k1) / (k2 - k1)``; Hermite the
    cubic with ``vc(k1) = v(k1)``, ``vc(k2) = v(k2)``, slopes ``a1``, ``a2``.
    ``correction = T sum_{i=k1}^{k2-1} (vc(i) - v(i))``. Accepted: ``v(k1..k2) = vc``
    in the compensated speed, and the compensated distance is the raw Euler distance plus
    every accepted correction from its decided sample on (inclusive).
R11 ``slip = 1`` on ``k1..k2`` of every interval; an interval still open at the end of the
    log runs to the last sample, is refused and changes nothing.
R13 ``quantisation_sigmas = z > 0`` (the Settings docstring): the quantisation noise
    the steady observer predicts, by its impulse response ``h(i) = M^i K`` (``M = (I -
    K H) A``, ``K`` the DARE gain) summed until it has died out, the counter error white
    with variance ``R = (c/P)^2 / 12``: autocovariance ``C(t) = R sum_i h(i + t) h(i)'``.
    With ``c_a(t)`` its acceleration entry: the window mean's variance ``m = (1/N) sum_{|t|
    < N} (1 - |t|/N) c_a(t)``, ``E = c_a(0) - m``, ``S = sqrt((2/N) sum_{|t| < N} (1 -
    |t|/N) c_a(t)^2)``; an interval opens when ``s^2 - E - z S > eps1^2`` and closes when
    ``s^2 - E - z S < eps2^2``; the end-mean variance ``e = (1/L) sum_{|t| < L} (1 -
    |t|/L) c_a(t)`` and the speed's ``c_v(0)`` give the noise guard's spread ``sigma =
    sqrt(2 ((D/2)^2 c_v(0) + [hermite] (D^2/12)^2 e))``: refused unless ``sigma <
    |correction|``. Off for a counter without a pulse (``pulse_m = 0``).
R12 Truncation (§5): ``v_t(0) = v(0)``, ``v_t(k+1) = v_t(k) + T clip(a(k))``,
    ``d_t(k+1) = d_t(k) + T v_t(k)``; no intervals. ``raw``: the observer alone, no
    intervals, ``slip`` all 0.

Every one of R1, R3, R4, R7, R9 (``edges`` included), R10, R11 and the crossing halves of
R5/R6 agreed with the engine as first written, to 1e-12 on random logs.

Readings resolved against the engine's documentation
----------------------------------------------------
E1  (R2) ``observer_gains``: "The Riccati recursion runs from P(0) = 0 until every gain
    component is within rtol (relative) of the DARE gain"; its gain sequence covers
    "samples 0 .. n-1". The engine puts ``x0``, ``P0 = 0`` one sample *before* sample 0
    and predicts and corrects sample 0 like any other (``Params.start_before_first_sample``).
    With ``v0 = 0`` this only shifts the converging gain sequence by one sample; with
    ``v0 > 0`` it contradicts §3 (engine bug B1 in the tests). The switch criterion is
    relative, per component.
E2  (R12) ``Truncated.truncated``: "Samples whose acceleration was clipped"; under
    ``method = truncation`` the engine's ``slip`` marks those samples (README and
    ``AxleResult.slip`` say "inside an identified interval"; a documentation gap).
E3  (R5) ``open_interval`` takes ``last_k2``: a searched-back ``k1`` never goes before
    the previous interval's ``k2`` (intervals do not overlap).
E4  (R8) ``detector.kernel``: "The ring buffer bufs has two rows ... of N + 1 samples";
    the engine's end averages and endpoint guard see only the samples the ring still
    holds when the interval opens (for ``a1``) or is decided (for ``a2``), so fewer than
    ``end_average_samples`` when ``k1`` lies far back or ``L > N``
    (``Params.ring_limited``; README contradicts it: engine bug B3 in the tests).
E5  (R3) ``detector.rolling_std``: population deviation, the first ``N - 1`` outputs over
    the samples seen so far, as R3. The engine's shifted running sums agree with the
    two-pass deviation to 1e-10 in variance (not in deviation near zero, where the square
    root magnifies rounding), so the tests compare variances.

Not verified (the documentation does not pin them down)
-------------------------------------------------------
N1  The ``search-back`` walk. The Settings docstring ("the first sample of the window
    whose acceleration left the quiet band around the window's opening acceleration,
    then back over its rising edge to the last sample within a quarter band of that
    baseline") is R5; the engine differs from R5 on about a third of random logs (for
    example N = 60, band 0.81, a = 0, 0.17, 0.44, 0.88, ...: R5 gives k1 = 1, the engine
    0), and neither an N + 1 window nor a shifted baseline explains all cases.
N2  The ``last-excursion`` band: R6 (around zero) matches 48 of 51 random intervals;
    a baseline at the window's start, ``a(k1)`` or the end average match fewer.
The tests therefore take ``k1`` of ``search-back`` and ``k2`` of ``last-excursion`` from
the engine's events (``given``) and check everything downstream of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

#: The time-varying gain switches to the DARE gain once every component is this close
#: (relative) to it (R2, E1).
GAIN_SWITCH_RTOL = 1e-12


@dataclass(frozen=True)
class Params:
    """Plain parameters of the reference, in the units ALGORITHM.md writes them."""

    sigma_u: float = 1.0
    observer_start: str = "rest"  # "rest" or "steady"
    v0: float = 0.0
    window: int = 500  # N, samples
    v_min: float = 1.0
    eps1: float = 0.08
    eps2: float = 0.05
    onset: str = "crossing"  # or "search-back"
    end: str = "crossing"  # or "last-excursion"
    band: float = 0.12
    end_guard: int = 50  # samples
    acceptance: str = "mean"  # or "edges"
    interpolation: str = "linear"  # or "hermite"
    eps3_0: float = 0.02
    eps3_1: float = 0.001
    max_correction: float = math.inf
    endpoint_tol: float = 0.08
    max_chord: float = 0.25
    end_average: int = 50  # samples
    max_interval: float = 60.0  # s
    method: str = "paper"  # "paper", "truncation" or "raw"
    a_max: float = 0.5
    a_min: float = -0.8
    v_max: float = 70.0
    #: The vehicle's limits (magnitudes, m/s^2) of the size guard (R9); the pulse, m.
    veh_accel: float = 1.6
    veh_decel: float = 3.2
    pulse_m: float = 0.0
    #: False: ``x(0)``, ``P(0)`` are the estimate at sample 0 (ALGORITHM.md §3, R2).
    #: True: they sit one sample before sample 0, which is predicted and corrected as every
    #: other sample (the engine's convention, E1).
    start_before_first_sample: bool = False
    #: True: the end averages only see the engine's ring buffer (E4, an engine bug).
    ring_limited: bool = False
    #: ``quantisation_sigmas`` (R13): 0 off.
    noise_sigmas: float = 0.0


@dataclass
class Interval:
    k1: int
    k2: int
    decided: int
    opened: int = 0  # the sample whose deviation opened the interval
    still_open: bool = False
    accepted: bool = False
    reasons: list[str] = field(default_factory=list)
    slope: float = math.nan
    reference: float = math.nan
    tolerance: float = math.nan
    correction: float = 0.0
    a1: float = math.nan
    a2: float = math.nan


@dataclass
class Output:
    distance: np.ndarray
    distance_raw: np.ndarray
    speed: np.ndarray
    speed_raw: np.ndarray
    accel: np.ndarray
    accel_std: np.ndarray
    slip: np.ndarray
    intervals: list[Interval]
    margin: float = math.inf  # smallest distance of a decision from its threshold


# --- §1 sensor -------------------------------------------------------------------------


def unwrap(raw: np.ndarray, bits: int, max_step: float) -> np.ndarray:
    """Unwrapped pulse count ``n(k)`` from the wrapping counter (R1)."""
    modulus = 2**bits
    n = np.zeros(len(raw), dtype=np.int64)
    for k in range(1, len(raw)):
        step = (int(raw[k]) - int(raw[k - 1])) % modulus
        if step > max_step:
            raise ValueError(f"glitch at sample {k}: {step} pulses")
        n[k] = n[k - 1] + step
    return n


# --- §3 observer -----------------------------------------------------------------------


def model(T: float, sigma_u: float, pulse_m: float) -> tuple[np.ndarray, ...]:
    A = np.array(
        [
            [1.0, T, T**2 / 2, T**3 / 6],
            [0.0, 1.0, T, T**2 / 2],
            [0.0, 0.0, 1.0, T],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    B = np.array([[T**4 / 24], [T**3 / 6], [T**2 / 2], [T]])
    H = np.array([[1.0, 0.0, 0.0, 0.0]])
    Q = sigma_u**2 * (B @ B.T)
    R = np.array([[pulse_m**2 / 12]])
    return A, B, H, Q, R


def dare_gain(T: float, sigma_u: float, pulse_m: float) -> np.ndarray:
    """Steady-state gain from scipy's DARE solution (the a-priori covariance)."""
    A, _B, H, Q, R = model(T, sigma_u, pulse_m)
    P = scipy.linalg.solve_discrete_are(A.T, H.T, Q, R)
    return (P @ H.T / (H @ P @ H.T + R))[:, 0]


def observe(y: np.ndarray, T: float, pulse_m: float, p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Speed and acceleration of the Kalman observer (R2, E1)."""
    A, _B, H, Q, R = model(T, p.sigma_u, pulse_m)
    K_ss = dare_gain(T, p.sigma_u, pulse_m)
    x = np.array([0.0, p.v0, 0.0, 0.0])
    P = np.zeros((4, 4))
    steady = p.observer_start == "steady"
    speed = np.zeros(len(y))
    accel = np.zeros(len(y))
    eye = np.eye(4)
    first = 0 if p.start_before_first_sample else 1
    speed[0], accel[0] = x[1], x[2]
    for k in range(first, len(y)):
        x = A @ x
        if steady:
            K = K_ss
        else:
            P = A @ P @ A.T + Q
            K = (P @ H.T / (H @ P @ H.T + R))[:, 0]
            P = (eye - np.outer(K, H[0])) @ P
            if np.all(np.abs(K - K_ss) <= GAIN_SWITCH_RTOL * np.abs(K_ss)):
                steady = True
        x = x + K * (y[k] - x[0])
        speed[k], accel[k] = x[1], x[2]
    return speed, accel


def noise(T: float, pulse_m: float, p: Params) -> tuple[float, float, float, float]:
    """R13: ``(E + z S, c_a(0), c_v(0), e)`` of the observer's quantisation noise."""
    A, _B, H, _Q, R = model(T, p.sigma_u, pulse_m)
    K = dare_gain(T, p.sigma_u, pulse_m)
    M = (np.eye(4) - np.outer(K, H[0])) @ A
    h = [K]
    while np.max(np.abs(h[-1])) > 1e-17 * np.max(np.abs(K)) and len(h) < 10**6:
        h.append(M @ h[-1])
    H_ = np.array(h)  # impulse response, one row per sample
    lags = max(p.window, p.end_average)
    c_a = np.zeros(lags)
    for t in range(min(lags, len(h))):
        c_a[t] = R[0, 0] * float(np.sum(H_[t:, 2] * H_[: len(h) - t, 2]))
    c_v0 = R[0, 0] * float(np.sum(H_[:, 1] ** 2))

    def weighted(c: np.ndarray, n: int) -> float:
        total = c[0]
        for t in range(1, n):
            total += 2 * (1 - t / n) * c[t]
        return total / n

    E = c_a[0] - weighted(c_a, p.window)
    S = math.sqrt(2 * weighted(c_a**2, p.window))
    e = weighted(c_a, p.end_average)
    return E + p.noise_sigmas * S, c_a[0], c_v0, e


# --- §4 detector -----------------------------------------------------------------------


def rolling_std(a: np.ndarray, N: int) -> np.ndarray:
    """``s(k)``: population deviation of ``a(k-N+1 .. k)``, of ``a(0 .. k)`` early on (R3)."""
    padded = np.concatenate([np.full(N - 1, np.nan), a])
    windows = np.lib.stride_tricks.sliding_window_view(padded, N)
    return np.nanstd(windows, axis=1)


def search_back(a: np.ndarray, kc: int, p: Params) -> int:
    """Start index of the ``search-back`` onset (R5)."""
    w0 = max(0, kc - p.window + 1)
    base = a[w0]
    j = None
    for i in range(w0, kc + 1):
        if abs(a[i] - base) > p.band:
            j = i
            break
    if j is None:
        return max(0, kc - 1)
    for i in range(j - 1, w0 - 1, -1):
        if abs(a[i] - base) <= p.band / 4:
            return i
    return w0


def last_excursion(a: np.ndarray, k1: int, kd: int, p: Params) -> int:
    """End index of the ``last-excursion`` variant (R6)."""
    for e in range(kd, k1 - 1, -1):
        if abs(a[e]) > p.band:
            return min(e + p.end_guard, kd)
    return kd


def detect(
    v: np.ndarray,
    a: np.ndarray,
    s: np.ndarray,
    p: Params,
    given: list[tuple[int, int]] | None = None,
    excess: float | None = None,
) -> tuple[list[Interval], float]:
    """Steps 3-4: the hysteresis detector; also the closest call to any threshold.

    ``given`` (one ``(k1, k2)`` per interval, in order) replaces the ``search-back`` start
    and the ``last-excursion`` end by the engine's own; see "Not verified" at the top.
    ``excess``: R13's ``E + z S``, the statistic is then ``s^2 - excess`` against the
    squared thresholds.
    """
    intervals = []
    margin = math.inf
    high = False
    k1 = kc = last_k2 = 0
    if excess is None:
        stat, eps1, eps2 = s, p.eps1, p.eps2
    else:
        stat, eps1, eps2 = s**2 - excess, p.eps1**2, p.eps2**2
    for k in range(len(a)):
        if not high:
            margin = min(margin, abs(stat[k] - eps1))
            if stat[k] > eps1:
                margin = min(margin, abs(v[k] - p.v_min))
            if stat[k] > eps1 and v[k] >= p.v_min:
                kc = k
                if p.onset == "search-back":
                    k1 = search_back(a, k, p)
                    if given is not None and len(intervals) < len(given):
                        k1 = given[len(intervals)][0]
                else:
                    k1 = max(0, k - 1)
                k1 = max(k1, last_k2)  # E3: intervals never overlap
                high = True
        else:
            margin = min(margin, abs(stat[k] - eps2))
            if stat[k] < eps2:
                k2 = k
                if p.end == "last-excursion":
                    k2 = last_excursion(a, k1, k, p)
                    if given is not None and len(intervals) < len(given):
                        k2 = given[len(intervals)][1]
                intervals.append(Interval(k1=k1, k2=k2, decided=k, opened=kc))
                last_k2 = k2
                high = False
    if high:
        intervals.append(
            Interval(k1=k1, k2=len(a) - 1, decided=len(a) - 1, opened=kc, still_open=True)
        )
    return intervals, margin


# --- §4 steps 5-6 ----------------------------------------------------------------------


def end_window(a: np.ndarray, k: int, oldest: int, p: Params) -> np.ndarray:
    """The accelerations "up to ``k``" of the end averages and the endpoint guard (R8).

    With ``p.ring_limited`` (E4) only samples from ``oldest - N`` on, the ones the engine's
    ring buffer still holds at the sample ``oldest`` (opening or deciding sample).
    """
    first = max(0, k - p.end_average + 1)
    if p.ring_limited:
        first = max(first, oldest - p.window)
    return a[first : k + 1]


def candidate(v: np.ndarray, iv: Interval, T: float, interpolation: str) -> np.ndarray:
    """Step 6 candidate speed ``vc(k1 .. k2)`` (R10)."""
    k1, k2 = iv.k1, iv.k2
    m = k2 - k1
    i = np.arange(k1, k2 + 1)
    if interpolation == "linear":
        return v[k1] + (v[k2] - v[k1]) * (i - k1) / m
    t = (i - k1) / m
    D = m * T
    h00 = 2 * t**3 - 3 * t**2 + 1
    h10 = t**3 - 2 * t**2 + t
    h01 = -2 * t**3 + 3 * t**2
    h11 = t**3 - t**2
    return h00 * v[k1] + h10 * D * iv.a1 + h01 * v[k2] + h11 * D * iv.a2


def decide(
    v: np.ndarray,
    a: np.ndarray,
    iv: Interval,
    T: float,
    p: Params,
    q: tuple[float, float, float, float] | None = None,
) -> float:
    """Step 5 and the guards (R7-R9, R13 with ``q`` of :func:`noise`); fills ``iv``,
    returns the closest call."""
    k1, k2 = iv.k1, iv.k2
    start_window = end_window(a, k1, iv.opened, p)
    end_window_ = end_window(a, k2, iv.decided, p)
    iv.a1 = float(np.mean(start_window)) if start_window.size else 0.0
    iv.a2 = float(np.mean(end_window_)) if end_window_.size else 0.0
    if iv.still_open or k2 <= k1:
        iv.reasons.append("still open" if iv.still_open else "empty")
        return math.inf
    D = (k2 - k1) * T
    iv.slope = (v[k2] - v[k1]) / D
    if p.acceptance == "mean":
        iv.reference = float(np.mean(a[k1:k2]))
    else:
        iv.reference = (a[k1] + a[k2]) / 2
    iv.tolerance = p.eps3_0 + p.eps3_1 * D
    vc = candidate(v, iv, T, p.interpolation)
    iv.correction = T * float(np.sum(vc[:-1] - v[k1:k2]))
    margins = []
    step5 = abs(iv.slope - iv.reference)
    margins.append(abs(step5 - iv.tolerance))
    if not step5 < iv.tolerance:
        iv.reasons.append("step 5")
    if p.max_interval < D:
        iv.reasons.append("too long")
    margins.append(abs(D - p.max_interval))
    ends = np.concatenate([start_window, end_window_])
    worst = float(np.max(np.abs(ends - iv.slope)))
    bound = p.endpoint_tol + p.eps3_1 * D
    margins.append(abs(worst - bound))
    if worst > bound:
        iv.reasons.append("endpoint")
    if p.interpolation == "linear":
        chord = abs(iv.a2 - iv.a1) * D**2 / 12
        margins.append(abs(chord - p.max_chord))
        if chord > p.max_chord:
            iv.reasons.append("chord")
    mean_correction = abs(iv.correction) / D
    margins.append(abs(mean_correction - p.max_correction))
    if mean_correction > p.max_correction:
        iv.reasons.append("correction")
    if p.v_min > 0:
        fastest = max(v[k1], v[k2])
        margins.append(abs(fastest - p.v_min))
        if fastest < p.v_min:
            iv.reasons.append("standstill")
    v1, v2 = max(v[k1], 0.0), max(v[k2], 0.0)
    A, B = p.veh_accel, p.veh_decel
    if v2 - v1 > A * D or v1 - v2 > B * D:
        iv.reasons.append("limits")
        margins.append(min(abs(v2 - v1 - A * D), abs(v1 - v2 - B * D)))
    else:
        # both bounds are piecewise linear: exact by the trapezoid rule on a grid that
        # holds every kink (the meeting points and the zero crossings of the lower one)
        kinks = [(v2 - v1 + B * D) / (A + B), (v1 - v2 + A * D) / (A + B), v1 / B, D - v2 / A]
        t = np.union1d(np.linspace(0.0, D, 201), np.clip(kinks, 0.0, D))
        upper = np.minimum(v1 + A * t, v2 + B * (D - t))
        lower = np.maximum(np.maximum(v1 - B * t, v2 - A * (D - t)), 0.0)
        L = float(np.sum((lower[1:] + lower[:-1]) / 2 * np.diff(t)))
        U = float(np.sum((upper[1:] + upper[:-1]) / 2 * np.diff(t)))
        corrected = T * float(np.sum(v[k1:k2])) + iv.correction
        slack = 2 * p.pulse_m + T * (abs(v[k1]) + abs(v[k2]))
        margins.append(min(abs(corrected - (L - slack)), abs(corrected - (U + slack))))
        if not L - slack <= corrected <= U + slack:
            iv.reasons.append("limits")
    if q is not None:
        var = (D / 2) ** 2 * q[2]
        if p.interpolation == "hermite":
            var += (D**2 / 12) ** 2 * q[3]
        spread = math.sqrt(2 * var)
        margins.append(abs(spread - abs(iv.correction)))
        if not spread < abs(iv.correction):
            iv.reasons.append("noise")
    if p.pulse_m > 0:
        margins.append(abs(abs(iv.correction) - 2 * p.pulse_m))
        if abs(iv.correction) <= 2 * p.pulse_m:
            iv.reasons.append("quantisation")
    iv.accepted = not iv.reasons
    return min(m for m in margins if math.isfinite(m)) if margins else math.inf


# --- §5 baseline -----------------------------------------------------------------------


def truncate(v: np.ndarray, a: np.ndarray, T: float, p: Params) -> tuple[np.ndarray, np.ndarray]:
    vt = np.zeros(len(v))
    dt = np.zeros(len(v))
    vt[0] = v[0]
    for k in range(len(v) - 1):
        at = min(max(a[k], p.a_min), p.a_max)
        vt[k + 1] = vt[k] + T * at
        dt[k + 1] = dt[k] + T * vt[k]
    return vt, dt


def euler(v: np.ndarray, T: float) -> np.ndarray:
    d = np.zeros(len(v))
    for k in range(len(v) - 1):
        d[k + 1] = d[k] + T * v[k]
    return d


# --- the whole run ---------------------------------------------------------------------


def run(
    raw: np.ndarray,
    circumference_m: float,
    pulses: int,
    bits: int,
    rate_hz: float,
    p: Params,
    given: list[tuple[int, int]] | None = None,
) -> Output:
    """ALGORITHM.md §1, 3, 4, 5 on one axle's raw counter log."""
    T = 1.0 / rate_hz
    pulse_m = circumference_m / pulses
    n = unwrap(raw, bits, p.v_max * T / pulse_m + 1)
    y = pulse_m * n
    v, a = observe(y, T, pulse_m, p)
    s = rolling_std(a, p.window)
    d_raw = euler(v, T)
    slip = np.zeros(len(v), dtype=np.uint8)
    if p.method == "raw":
        return Output(d_raw, d_raw, v.copy(), v, a, s, slip, [])
    if p.method == "truncation":
        vt, dt = truncate(v, a, T, p)
        slip = ((a > p.a_max) | (a < p.a_min)).astype(np.uint8)  # E2
        return Output(dt, d_raw, vt, v, a, s, slip, [])
    q = noise(T, pulse_m, p) if p.noise_sigmas > 0 and p.pulse_m > 0 else None
    intervals, margin = detect(v, a, s, p, given, None if q is None else q[0])
    speed = v.copy()
    distance = d_raw.copy()
    for iv in intervals:
        margin = min(margin, decide(v, a, iv, T, p, q))
        slip[iv.k1 : iv.k2 + 1] = 1
        if iv.accepted:
            speed[iv.k1 : iv.k2 + 1] = candidate(v, iv, T, p.interpolation)
            distance[iv.decided :] += iv.correction
    return Output(distance, d_raw, speed, v, a, s, slip, intervals, margin)
