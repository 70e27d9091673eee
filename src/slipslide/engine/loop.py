"""The per-axle loop of ALGORITHM.md §4, compiled: steps 1-7 for each sample.

:func:`run_axle` is the one implementation of the paper's per-sample method. The batch
path (:func:`slipslide.compensate_axle`) calls it over a whole log, the streaming
:class:`slipslide.Odometer` once per sample, so the two agree bit for bit. The loop body
reads as the paper's listing; each step is a small function of :mod:`.observer`,
:mod:`.detector` or :mod:`.compensator`.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from slipslide.codes import Method, Onset, Reason
from slipslide.engine.compensator import (
    accept_interval,
    end_index,
    interval_correction,
    reference_acceleration,
)
from slipslide.engine.detector import (
    open_interval,
    rolling_deviation,
    window_stats,
    window_sum,
)
from slipslide.engine.observer import observer_step, speed_observer_step

_PAPER = int(Method.PAPER)
_SEARCH_BACK = int(Onset.SEARCH_BACK)
_ACCEPTED = int(Reason.ACCEPTED)

#: Rows of the per-sample output ``out`` of :func:`run_axle`.
OUT_SPEED, OUT_ACCEL, OUT_DEVIATION, OUT_DISTANCE_RAW, OUT_DISTANCE = range(5)


@njit(cache=True, nogil=True)
def run_axle(
    counts: NDArray[np.int64],
    scale: float,
    offset: int,
    state: NDArray[np.void],
    params: NDArray[np.void],
    bufs: NDArray[np.float64],
    gains: NDArray[np.float64],
    events: NDArray[np.void],
    n_events: int,
    out: NDArray[np.float64],
    speed: bool = False,
) -> tuple[int, int]:
    """Run every step over ``counts[offset:]`` (the next samples of the stream), in place.

    The measurement is ``y = count * scale`` (pulses times ``c/P``); with ``speed`` it is
    a speed channel's ``z = counts[j] * scale`` (m/s, NaN: no message in that sample) and
    ``gains`` is its table by the number of empty samples before a message
    (:func:`slipslide.observer.model.speed_gains`). The state comes from
    the ``state`` record (sample ``state.k`` is ``counts[offset]``) and goes back there.
    ``out[:, offset + j]`` gets speed, acceleration, deviation, raw distance and the
    onboard distance (corrections from the sample they are decided at). Decided
    intervals are appended to ``events`` from row ``n_events``; when it is full the run
    stops early. Returns ``(samples done, n_events)``.
    """
    p = params[0]
    T = p.T
    start_threshold = p.start_threshold
    end_threshold = p.end_threshold
    band = p.band
    min_speed = p.min_speed
    window = p.window
    detect = p.method == _PAPER
    search_back = p.onset == _SEARCH_BACK
    average = p.end_average
    last_gain = gains.shape[0] - 1
    capacity = events.shape[0]
    st = state[0]
    x0, x1, x2, x3 = st.d, st.v, st.a, st.j
    s1, s2, shift, filled, since, pos = st.s1, st.s2, st.shift, st.filled, st.since_reseed, st.pos
    draw, corr = st.draw, st.correction
    k, is_open, k1, last_exc, last_k2 = st.k, st.open, st.k1, st.last_excursion, st.last_k2
    missed = st.missed
    sum_a, sum_v, v1, a1 = st.sum_a, st.sum_v, st.v1, st.a1
    a1_mean, a1_min, a1_max = st.a1_mean, st.a1_min, st.a1_max
    size = bufs.shape[1]
    done = 0
    for j in range(offset, counts.shape[0]):
        # 1) v(k), a(k) from the observer; x(0) = [y(0), v0, 0, 0] (or the fitted moving
        # start) is the estimate at sample 0 (§3), the first predict/correct step is
        # sample 1 with the gain K(1); a speed channel is measured at every sample
        if speed:
            z = counts[j] * scale
            g = min(missed, last_gain)
            x0, x1, x2, x3 = speed_observer_step(
                x0, x1, x2, x3, z, gains[g, 1], gains[g, 2], gains[g, 3], T
            )
            missed = missed + 1 if z != z else 0
        elif k == 0:
            x0 = counts[j] * scale + x0  # the state holds x(0) - [y(0), 0, 0, 0]
        else:
            g = min(k - 1, last_gain)
            x0, x1, x2, x3 = observer_step(
                x0, x1, x2, x3, counts[j] * scale,
                gains[g, 0], gains[g, 1], gains[g, 2], gains[g, 3], T,
            )  # fmt: skip
        v = x1
        a = x2
        bufs[0, pos] = a
        bufs[1, pos] = v
        # 2) s(k), the deviation of a over the window
        s, s1, s2, shift, filled, since = rolling_deviation(
            s1, s2, shift, filled, since, bufs, pos, a, window
        )
        decided = False
        if detect:
            if is_open == 0:
                # 3) s > eps1 while low: open at k1
                if s > start_threshold and v >= min_speed:
                    k1, last_exc = open_interval(
                        bufs, k, filled, last_k2, window, band, search_back, average
                    )
                    is_open = 1
                    sum_a = window_sum(bufs, 0, k1, k)
                    sum_v = window_sum(bufs, 1, k1, k)
                    v1 = bufs[1, k1 % size]
                    a1 = bufs[0, k1 % size]
                    oldest = max(0, k + 1 - size)
                    a1_mean, a1_min, a1_max = window_stats(bufs, 0, k1, average, oldest)
            else:
                sum_a += a
                sum_v += v
                if abs(a) > band:
                    last_exc = k
                # 4) s < eps2 while high: close at k2, then 5) accept and 6) compensate
                if s < end_threshold:
                    k2 = end_index(k, k1, last_exc, p.end, p.end_guard, window)
                    applied = decide_interval(
                        bufs, params, k, k1, k2, sum_a, sum_v, v1, a1,
                        a1_mean, a1_min, a1_max, events, n_events,
                    )  # fmt: skip
                    corr += applied
                    last_k2 = k2
                    is_open = 0
                    decided = True
        # 7) d(k+1) = d(k) + T v(k); corrections count from the sample they are decided at
        out[0, j] = v
        out[1, j] = a
        out[2, j] = s
        out[3, j] = draw
        out[4, j] = draw + corr
        draw = draw + T * v
        pos = pos + 1 if pos + 1 < size else 0
        k += 1
        done = j + 1 - offset
        if decided:
            n_events += 1
            if n_events == capacity:
                break
    st.d, st.v, st.a, st.j = x0, x1, x2, x3
    st.s1, st.s2, st.shift, st.filled, st.since_reseed, st.pos = s1, s2, shift, filled, since, pos
    st.draw, st.correction = draw, corr
    st.k, st.open, st.k1, st.last_excursion, st.last_k2 = k, is_open, k1, last_exc, last_k2
    st.missed = missed
    st.sum_a, st.sum_v, st.v1, st.a1 = sum_a, sum_v, v1, a1
    st.a1_mean, st.a1_min, st.a1_max = a1_mean, a1_min, a1_max
    return done, n_events


@njit(cache=True, nogil=True)
def decide_interval(
    bufs: NDArray[np.float64],
    params: NDArray[np.void],
    k: int,
    k1: int,
    k2: int,
    sum_a: float,
    sum_v: float,
    v1: float,
    a1: float,
    a1_mean: float,
    a1_min: float,
    a1_max: float,
    events: NDArray[np.void],
    row: int,
) -> float:
    """Steps 5-6 for ``[k1, k2]`` closed at ``k``: test, write ``events[row]``, and return
    the distance correction to apply from ``k`` on (0 when refused).

    ``sum_a``, ``sum_v`` are the sums over ``[k1, k]``; the tail ``[k2, k]`` is still in
    the window and is taken off here.
    """
    p = params[0]
    T = p.T
    size = bufs.shape[1]
    n = k2 - k1
    sa = sum_a - window_sum(bufs, 0, k2, k)
    sv = sum_v - window_sum(bufs, 1, k2, k)
    v2 = bufs[1, k2 % size]
    a2 = bufs[0, k2 % size]
    duration = n * T
    slope = (v2 - v1) / duration
    reference = reference_acceleration(sa / n, a1, a2, p.acceptance)
    tolerance = p.tolerance0 + p.tolerance1 * duration
    a2_mean, a2_min, a2_max = window_stats(bufs, 0, k2, p.end_average, max(0, k + 1 - size))
    correction = interval_correction(v1, v2, a1_mean, a2_mean, n, T, sv, p.interpolation)
    reason = accept_interval(
        slope, reference, tolerance, a1_mean, a1_min, a1_max, a2_mean, a2_min, a2_max,
        duration, correction, v1, v2, T * sv, params,
    )  # fmt: skip
    e = events[row]
    e.start_index = k1
    e.end_index = k2
    e.decided_index = k
    e.reason = reason
    e.correction_m = correction
    e.slope_mps2 = slope
    e.reference_mps2 = reference
    e.tolerance_mps2 = tolerance
    e.start_accel_mps2 = a1_mean
    e.end_accel_mps2 = a2_mean
    return correction if reason == _ACCEPTED else 0.0
