"""Compiled steps 2-3 of ALGORITHM.md §4: the rolling deviation and opening an interval.

The rolling standard deviation keeps shifted sums ``S1 = sum(a - c)`` and
``S2 = sum((a - c)^2)`` over the last ``N`` samples and re-seeds them exactly from the
ring buffer every ``N`` samples with ``c`` the window mean, so the variance
``S2/m - (S1/m)^2`` never suffers the cancellation of raw sums of squares, however long
the log (the cost is ``O(1)`` amortised). State is passed and returned as scalars so that
the compiled loop keeps it in registers.

The ring buffer ``bufs`` has two rows, acceleration and speed, of ``N + L`` samples
(``L`` the end average's length): the window, the sample leaving it and the ``L - 1``
before, so that the end averages up to ``k1 >= k - N`` see all their ``L`` samples
(engine bug B3); sample ``k`` sits at column ``k % (N + L)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True, inline="always")
def rolling_deviation(
    s1: float,
    s2: float,
    shift: float,
    filled: int,
    since: int,
    bufs: NDArray[np.float64],
    pos: int,
    a: float,
    window: int,
) -> tuple[float, float, float, float, int, int]:
    """Step 2: add ``a`` (already at ``bufs[0, pos]``); return ``(std, s1, s2, shift,
    filled, since)``.

    ``pos`` is the ring position of the current sample, ``k % size`` (``size >= window +
    1``); positions are advanced by hand because integer division would dominate the loop.
    """
    size = bufs.shape[1]
    if filled == 0:
        shift = a  # a constant signal then has exactly zero sums
    if filled == window:
        leaving = pos - window if pos >= window else pos - window + size  # sample k - window
        old = bufs[0, leaving] - shift
        s1 -= old
        s2 -= old * old
    else:
        filled += 1
    d = a - shift
    s1 += d
    s2 += d * d
    since += 1
    if since >= window:
        # exact re-seed from the buffer, oldest to newest
        first = pos - filled + 1
        if first < 0:
            first += size
        total = 0.0
        j = first
        for _ in range(filled):
            total += bufs[0, j]
            j = j + 1 if j + 1 < size else 0
        shift = total / filled
        s1 = 0.0
        s2 = 0.0
        j = first
        for _ in range(filled):
            e = bufs[0, j] - shift
            s1 += e
            s2 += e * e
            j = j + 1 if j + 1 < size else 0
        since = 0
    mean = s1 / filled
    var = s2 / filled - mean * mean
    return (math.sqrt(var) if var > 0.0 else 0.0), s1, s2, shift, filled, since


@njit(cache=True, nogil=True)
def rolling_std_loop(a: NDArray[np.float64], window: int, out: NDArray[np.float64]) -> None:
    """Step 2 alone over a whole array (``out[k]``: deviation of ``a`` up to ``k``)."""
    bufs = np.zeros((1, window + 1))
    s1 = s2 = shift = 0.0
    filled = since = 0
    pos = 0
    for k in range(a.shape[0]):
        bufs[0, pos] = a[k]
        out[k], s1, s2, shift, filled, since = rolling_deviation(
            s1, s2, shift, filled, since, bufs, pos, a[k], window
        )
        pos = pos + 1 if pos < window else 0


@njit(cache=True, nogil=True)
def window_sum(bufs: NDArray[np.float64], row: int, first: int, last: int) -> float:
    """Sum of ``bufs[row]`` over samples ``first .. last`` (both in the window)."""
    size = bufs.shape[1]
    total = 0.0
    for j in range(first, last + 1):
        total += bufs[row, j % size]
    return total


@njit(cache=True, nogil=True)
def window_stats(
    bufs: NDArray[np.float64], row: int, k: int, count: int, oldest: int
) -> tuple[float, float, float]:
    """Mean, min and max of ``bufs[row]`` over ``count`` samples up to ``k`` (from ``oldest``)."""
    size = bufs.shape[1]
    first = max(k - count + 1, oldest)
    total = 0.0
    low = bufs[row, k % size]
    high = low
    for j in range(first, k + 1):
        value = bufs[row, j % size]
        total += value
        low = min(low, value)
        high = max(high, value)
    return total / (k + 1 - first), low, high


@njit(cache=True, nogil=True)
def open_interval(
    bufs: NDArray[np.float64],
    k: int,
    filled: int,
    last_k2: int,
    window: int,
    band: float,
    search_back: bool,
    average: int,
) -> tuple[int, int]:
    """Step 3: the deviation crossed the start threshold at ``k``; return ``(k1, last
    excursion)``.

    ``k1`` is the sample before the crossing (paper) or, with ``search_back``, the last
    quiet sample before the excursion: the first sample of the window that left the
    band around the window's opening acceleration (the mean of its first ``average``
    samples; the band widened by half their range, the observer's quantisation ripple),
    walked back over its rising edge to within a quarter band of that baseline. The last
    excursion is the latest sample of ``[k1, k]`` whose ``|a|`` left the quiet band
    (``k`` if none did).
    """
    size = bufs.shape[1]
    oldest = max(0, k - filled + 1, last_k2)
    k1 = k - 1
    if search_back:
        baseline, low, high = window_stats(bufs, 0, min(oldest + average - 1, k), average, oldest)
        # the observer's own ripple over those quiet samples (at a few pulses a sample the
        # staircase of counts beats with the sample rate) widens the band by half its
        # range: a ripple peak is no excursion
        ripple = 0.5 * (high - low)
        first = -1
        for j in range(oldest, k + 1):
            if abs(bufs[0, j % size] - baseline) > band + ripple:
                first = j
                break
        if first >= 0:
            k1 = first - 1
            while k1 > oldest and abs(bufs[0, k1 % size] - baseline) > 0.25 * band:
                k1 -= 1
    k1 = max(k1, k - window, last_k2, 0)
    last = k
    for j in range(k, k1 - 1, -1):
        if abs(bufs[0, j % size]) > band:
            last = j
            break
    return k1, last
