"""Compiled steps 4-6 of ALGORITHM.md §4: close an interval, accept it, compensate it.

The candidate speed over ``[k1, k2]`` is the paper's straight line from ``v(k1)`` to
``v(k2)`` or (variant) the cubic Hermite curve that also matches the mean end
accelerations; both are :func:`candidate_speed`. Step 5 compares the candidate's slope
with a reference acceleration within a tolerance growing with the duration (Proposition
1); the guards beyond the paper (endpoint, chord, duration, mean correction, standstill,
vehicle limits) then check that both ends look nominal and the candidate is plausible:
the last (:func:`distance_envelope`) refuses any correction that takes the distance over
the interval outside what the vehicle's acceleration limits allow between ``v(k1)`` and
``v(k2)`` in its duration. Step 6 replaces the speed and
re-integrates the distance from ``k1`` (:func:`reintegrate`, batch); a streaming unit
keeps no speed history beyond the window and adds the same total ``T * sum(vc - v)``
over ``[k1, k2)`` when the interval closes (:func:`interval_correction`, closed form).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from slipslide.codes import Acceptance, End, Interpolation, Reason

_ACCEPTED = int(Reason.ACCEPTED)
_INCONSISTENT = int(Reason.INCONSISTENT)
_ENDPOINTS = int(Reason.ENDPOINTS)
_CHORD = int(Reason.CHORD)
_TOO_LONG = int(Reason.TOO_LONG)
_TOO_LARGE = int(Reason.TOO_LARGE)
_BEYOND_LIMITS = int(Reason.BEYOND_LIMITS)
_STANDSTILL = int(Reason.STANDSTILL)
_QUANTISATION = int(Reason.QUANTISATION)
_NOISE = int(Reason.NOISE)
_LAST_EXCURSION = int(End.LAST_EXCURSION)
_EDGES = int(Acceptance.EDGES)
_HERMITE = int(Interpolation.HERMITE)


@njit(cache=True, nogil=True)
def end_index(k: int, k1: int, last_excursion: int, end: int, guard: int, window: int) -> int:
    """Step 4: the deviation fell below the end threshold at ``k``; the end index ``k2``.

    The crossing itself (paper) or, for ``End.LAST_EXCURSION``, the last excursion out
    of the quiet band plus ``guard`` samples; never before ``k1 + 1`` nor out of the window.
    """
    k2 = k
    if end == _LAST_EXCURSION:
        k2 = min(k, last_excursion + guard)
    return max(k2, k1 + 1, k - window)


@njit(cache=True, nogil=True)
def reference_acceleration(mean_a: float, a1: float, a2: float, acceptance: int) -> float:
    """Step 5's reference: the mean of ``a`` over ``[k1, k2)`` (Proposition 1) or the mean
    of ``a(k1)`` and ``a(k2)`` (``Acceptance.EDGES``)."""
    return 0.5 * (a1 + a2) if acceptance == _EDGES else mean_a


@njit(cache=True, nogil=True)
def consistent(slope: float, reference: float, tolerance: float) -> bool:
    """Step 5 (Proposition 1): ``|slope - reference| < eps3``."""
    return abs(slope - reference) < tolerance


@njit(cache=True, nogil=True)
def ends_nominal(
    a1_min: float, a1_max: float, a2_min: float, a2_max: float, slope: float, limit: float
) -> bool:
    """Endpoint guard: every acceleration averaged at both ends lies within ``limit`` of
    the candidate's slope (Assumption A1: both ends nominal)."""
    deviation = max(
        abs(a1_min - slope), abs(a1_max - slope), abs(a2_min - slope), abs(a2_max - slope)
    )
    return deviation < limit


@njit(cache=True, nogil=True)
def chord_error(a1_mean: float, a2_mean: float, duration: float) -> float:
    """Distance a straight line misplaces when the acceleration goes linearly from
    ``a1`` to ``a2`` over ``duration``: ``|a2 - a1| D^2 / 12``, m."""
    return abs(a2_mean - a1_mean) * duration * duration / 12.0


@njit(cache=True, nogil=True)
def candidate_noise(duration: float, speed_var: float, end_var: float, interpolation: int) -> float:
    """Std of the distance error the candidate takes from the observer's quantisation
    noise at its two ends, m.

    The candidate covers ``D (v1 + v2) / 2`` (line) plus ``D^2 (a1 - a2) / 12``
    (Hermite); with each end's speed noise of variance ``speed_var`` and end
    acceleration noise ``end_var``, independent between the ends (an interval is longer
    than the observer's correlation time; the speed-acceleration covariance of one end
    cancels between the two), the variance is ``2 ((D/2)^2 speed_var + (D^2/12)^2
    end_var)`` (the line: the first term only).
    """
    var = 0.25 * duration * duration * speed_var
    if interpolation == _HERMITE:
        chord = duration * duration / 12.0
        var += chord * chord * end_var
    return np.sqrt(2.0 * var)


@njit(cache=True, nogil=True, inline="always")
def positive_area(f0: float, f1: float, duration: float) -> float:
    """``integral_0^D max(0, f(t)) dt`` for ``f`` linear from ``f0`` to ``f1`` over ``D``."""
    if duration <= 0.0 or (f0 <= 0.0 and f1 <= 0.0):
        return 0.0
    if f0 >= 0.0 and f1 >= 0.0:
        return 0.5 * (f0 + f1) * duration
    t = duration * f0 / (f0 - f1)  # the zero crossing
    return 0.5 * f0 * t if f0 > 0.0 else 0.5 * f1 * (duration - t)


@njit(cache=True, nogil=True)
def distance_envelope(
    v1: float, v2: float, duration: float, accel: float, decel: float
) -> tuple[float, float]:
    """The least and the most distance a train can cover in ``D`` from ``v1`` to ``v2``.

    A train whose acceleration stays within ``-decel <= dv/dt <= accel`` (the vehicle's
    limits, :class:`slipslide.vehicle.Vehicle`) and whose speed is ``v1`` at ``t = 0``
    and ``v2`` at ``t = D`` (both ends nominal, Assumption A1) has at every ``t``

    ``l(t) = max(v1 - decel t, v2 - accel (D - t), 0) <= v(t)
    <= u(t) = min(v1 + accel t, v2 + decel (D - t))``

    (it cannot have gained or lost speed faster than its limits since ``k1``, nor
    faster than them until ``k2``; it does not run backwards), so its distance over the
    interval lies in ``[L, U] = [integral l, integral u]``. Both are areas under two
    straight pieces meeting at ``t_u = (v2 - v1 + decel D) / (accel + decel)`` (``u``)
    and ``t_l = (v1 - v2 + accel D) / (accel + decel)`` (``l``). Returns ``(L, U)``, m;
    ``(inf, -inf)`` when no such motion exists (``v2 - v1 > accel D`` or
    ``v1 - v2 > decel D``).
    """
    v1 = max(v1, 0.0)
    v2 = max(v2, 0.0)
    if v2 - v1 > accel * duration or v1 - v2 > decel * duration:
        return np.inf, -np.inf
    if not (accel < np.inf and decel < np.inf):
        return 0.0, np.inf
    t_u = (v2 - v1 + decel * duration) / (accel + decel)
    peak = v1 + accel * t_u
    hi = 0.5 * (v1 + peak) * t_u + 0.5 * (peak + v2) * (duration - t_u)
    t_l = (v1 - v2 + accel * duration) / (accel + decel)
    low = v1 - decel * t_l
    lo = positive_area(v1, low, t_l) + positive_area(low, v2, duration - t_l)
    return lo, hi


@njit(cache=True, nogil=True)
def within_limits(
    wheel_m: float,
    correction: float,
    v1: float,
    v2: float,
    duration: float,
    accel: float,
    decel: float,
    slack: float,
) -> bool:
    """Size guard: the corrected distance ``wheel_m + correction`` over the interval lies
    in :func:`distance_envelope` (within ``slack``, m).

    The true distance ``X`` lies in ``[L, U]``, so the wheel's own distance ``W`` cannot
    have been off by less than its distance outside ``[L, U]`` nor by more than
    ``max(W - L, U - W)``: a correction that takes the distance outside ``[L, U]``
    claims an error the vehicle cannot have made, whatever the wheel did.
    """
    lo, hi = distance_envelope(v1, v2, duration, accel, decel)
    corrected = wheel_m + correction
    return lo - slack <= corrected <= hi + slack


@njit(cache=True, nogil=True)
def accept_interval(
    slope: float,
    reference: float,
    tolerance: float,
    a1_mean: float,
    a1_min: float,
    a1_max: float,
    a2_mean: float,
    a2_min: float,
    a2_max: float,
    duration: float,
    correction: float,
    v1: float,
    v2: float,
    wheel_m: float,
    params: NDArray[np.void],
) -> int:
    """Step 5 and its guards, in order; the :class:`~slipslide.codes.Reason` code.

    ``v1, v2`` are the speeds at ``k1, k2`` and ``wheel_m`` the wheel's own distance over
    ``[k1, k2)`` (``T`` times the sum of its speed), which ``correction`` changes.
    """
    p = params[0]
    if not consistent(slope, reference, tolerance):
        return _INCONSISTENT
    if not ends_nominal(
        a1_min, a1_max, a2_min, a2_max, slope, p.endpoint_tolerance + p.tolerance1 * duration
    ):
        return _ENDPOINTS
    if p.interpolation != _HERMITE and not chord_error(a1_mean, a2_mean, duration) < p.max_chord:
        return _CHORD
    if duration > p.max_interval:
        return _TOO_LONG
    if abs(correction / duration) > p.max_correction:
        return _TOO_LARGE
    if p.min_speed > 0.0 and max(v1, v2) < p.min_speed:
        return _STANDSTILL
    # the Euler sums over n samples differ from the integrals by up to T |v1 - v2| / 2
    # and the observer's speeds by a pulse or two
    slack = 2.0 * p.quantum + p.T * (abs(v1) + abs(v2))
    if not within_limits(wheel_m, correction, v1, v2, duration, p.max_accel, p.max_decel, slack):
        return _BEYOND_LIMITS
    # the candidate's ends carry the observer's quantisation noise: a correction no larger
    # than the deviation that noise alone makes of the distance cannot be told from it
    # (quantisation_sigmas, issue 12)
    if p.speed_noise_var > 0.0 and not (
        candidate_noise(duration, p.speed_noise_var, p.end_noise_var, p.interpolation)
        < abs(correction)
    ):
        return _NOISE
    # the counted distance over [k1, k2] is uncertain by a pulse at each end: a correction
    # no larger cannot be told from quantisation (clean data changed by it, issue 12)
    if abs(correction) <= 2.0 * p.quantum:
        return _QUANTISATION
    return _ACCEPTED


@njit(cache=True, nogil=True, inline="always")
def candidate_speed(
    s: float, v1: float, v2: float, a1: float, a2: float, duration: float, interpolation: int
) -> float:
    """Step 6 candidate at ``s = (i - k1) / (k2 - k1)``: the line, or the cubic Hermite
    curve through ``(v1, a1)`` and ``(v2, a2)`` over ``duration``."""
    if interpolation != _HERMITE:
        return v1 + (v2 - v1) * s
    s2 = s * s
    s3 = s2 * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    return h00 * v1 + h10 * duration * a1 + h01 * v2 + h11 * duration * a2


@njit(cache=True, nogil=True)
def candidate_sum(
    v1: float, v2: float, a1: float, a2: float, n: int, duration: float, interpolation: int
) -> float:
    """``sum_{i=0}^{n-1} vc(i / n)`` in closed form (Faulhaber's sums of powers)."""
    if interpolation != _HERMITE:
        return n * v1 + (v2 - v1) * (n - 1) / 2.0
    p1 = (n - 1) * n / 2.0
    p2 = (n - 1) * n * (2 * n - 1) / 6.0
    p3 = p1 * p1
    s0 = float(n)
    s1 = p1 / n
    s2 = p2 / (n * n)
    s3 = p3 / (n * n * n)
    h00 = 2 * s3 - 3 * s2 + s0
    h10 = s3 - 2 * s2 + s1
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    return h00 * v1 + h10 * duration * a1 + h01 * v2 + h11 * duration * a2


@njit(cache=True, nogil=True)
def interval_correction(
    v1: float,
    v2: float,
    a1: float,
    a2: float,
    n: int,
    T: float,
    sum_v: float,
    interpolation: int,
) -> float:
    """Step 6's distance correction ``T * sum(vc - v)`` over ``[k1, k2)``, from the sum of
    the observed speed there (no speed history needed)."""
    return T * (candidate_sum(v1, v2, a1, a2, n, n * T, interpolation) - sum_v)


@njit(cache=True, nogil=True)
def replace_speed(
    speed: NDArray[np.float64],
    k1: int,
    k2: int,
    a1: float,
    a2: float,
    T: float,
    interpolation: int,
) -> None:
    """Step 6's speed alone: ``speed[k1..k2]`` replaced by the candidate, in place."""
    n = k2 - k1
    duration = n * T
    v1 = speed[k1]
    v2 = speed[k2]
    for i in range(k1, k2):
        speed[i] = candidate_speed((i - k1) / n, v1, v2, a1, a2, duration, interpolation)
    speed[k2] = v2


@njit(cache=True, nogil=True)
def reintegrate(
    speed: NDArray[np.float64],
    distance: NDArray[np.float64],
    k1: int,
    k2: int,
    decided: int,
    a1: float,
    a2: float,
    T: float,
    interpolation: int,
) -> None:
    """Step 6 in batch: replace ``speed[k1..k2]`` by the candidate and re-integrate the
    distance from ``k1``, in place.

    ``distance`` holds the distance with this interval's correction applied from
    ``decided`` on (the onboard form); afterwards it is the Euler integral of the
    replaced speed from ``k1``: the partial sums over ``(k1, k2]``, the whole correction
    over ``(k2, decided)``. ``speed`` must still hold the observed speed over ``[k1, k2]``.
    """
    n = k2 - k1
    duration = n * T
    v1 = speed[k1]
    v2 = speed[k2]
    partial = 0.0
    for i in range(k1, k2):
        vc = candidate_speed((i - k1) / n, v1, v2, a1, a2, duration, interpolation)
        partial += T * (vc - speed[i])
        speed[i] = vc
        if i + 1 < decided:
            distance[i + 1] += partial
    speed[k2] = v2
    for i in range(k2 + 1, min(decided, distance.shape[0])):
        distance[i] += partial
