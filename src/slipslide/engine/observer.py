"""Compiled observer of ALGORITHM.md §3 (paper eq. 6): one step, a whole log, the gains.

``predict x-(k) = A x(k-1)`` and ``correct x(k) = x-(k) + K (y(k) - H x-(k))``, written
out for the four-state model on plain scalars, so that the compiled loops keep the state
in registers (an array-held state runs about seven times slower). The same step serves
the per-axle loop (:mod:`.loop`), the observer alone and any other compiled loop that
observes an axle. :func:`speed_observer_step` is the step of a speed channel
(``z = v + e``, ``H = [0, 1, 0, 0]``), beside it.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

#: Most rows of a speed channel's gain table, by empty samples before a message (a longer
#: run of empty samples uses the last row).
SPEED_GAIN_ROWS = 64


@njit(cache=True, nogil=True, inline="always")
def observer_step(
    x0: float,
    x1: float,
    x2: float,
    x3: float,
    y: float,
    k0: float,
    k1: float,
    k2: float,
    k3: float,
    T: float,
) -> tuple[float, float, float, float]:
    """One predict/correct step with gain ``(k0..k3)``; returns the new ``(d, v, a, j)``."""
    # predict with A of eq. (6)
    p0 = x0 + T * x1 + (T * T / 2.0) * x2 + (T * T * T / 6.0) * x3
    p1 = x1 + T * x2 + (T * T / 2.0) * x3
    p2 = x2 + T * x3
    innovation = y - p0
    # correct: x = x- + K (y - H x-)
    return p0 + k0 * innovation, p1 + k1 * innovation, p2 + k2 * innovation, x3 + k3 * innovation


@njit(cache=True, nogil=True, inline="always")
def speed_observer_step(
    x0: float,
    x1: float,
    x2: float,
    x3: float,
    z: float,
    k1: float,
    k2: float,
    k3: float,
    T: float,
) -> tuple[float, float, float, float]:
    """One step of the observer on a speed channel: predict with ``A``, then, when ``z``
    (a speed, m/s) is a number, correct ``x = x- + K (z - v-)`` with ``K = (0, k1, k2, k3)``;
    ``z`` NaN (no message in this sample): the prediction alone. The distance is the
    integral of the estimated motion (its gain is 0: speed does not observe it)."""
    p0 = x0 + T * x1 + (T * T / 2.0) * x2 + (T * T * T / 6.0) * x3
    p1 = x1 + T * x2 + (T * T / 2.0) * x3
    p2 = x2 + T * x3
    if z != z:
        return p0, p1, p2, x3
    innovation = z - p1
    return p0, p1 + k1 * innovation, p2 + k2 * innovation, x3 + k3 * innovation


@njit(cache=True, nogil=True)
def observe_loop(
    y: NDArray[np.float64],
    T: float,
    gains: NDArray[np.float64],
    speed: NDArray[np.float64],
    accel: NDArray[np.float64],
) -> None:
    """Run the observer over a whole array (the observer alone): ``x(0) = [y(0), 0, 0, 0]``
    is the estimate at sample 0 (§3), each later sample ``k`` one step with ``K(k)``.

    ``gains`` holds the time-varying gains ``K(1), K(2), ...``, one row per step, then
    the steady gain as its last row.
    """
    if y.shape[0] == 0:
        return
    x0 = y[0]
    x1 = x2 = x3 = 0.0
    speed[0] = 0.0
    accel[0] = 0.0
    last = gains.shape[0] - 1
    for k in range(1, y.shape[0]):
        g = min(k - 1, last)
        x0, x1, x2, x3 = observer_step(
            x0, x1, x2, x3, y[k], gains[g, 0], gains[g, 1], gains[g, 2], gains[g, 3], T
        )
        speed[k] = x1
        accel[k] = x2


@njit(cache=True, nogil=True)
def riccati_gains(
    A: NDArray[np.float64],
    Q: NDArray[np.float64],
    R: float,
    steady: NDArray[np.float64],
    rtol: float,
    out: NDArray[np.float64],
) -> int:
    """The paper's time-varying gains from ``P(0) = 0`` (Riccati recursion, Joseph form).

    Writes ``K(k)`` to ``out[k]`` until every component is within ``rtol`` (relative) of
    ``steady``, or the recursion stalls (no component moves by more than a few units in
    the last place: it has converged as far as double precision allows), or ``out`` is
    full; returns the number of rows written. ``H = [1, 0, 0, 0]``.
    """
    n = 4
    P = np.zeros((n, n))
    AP = np.zeros((n, n))
    M = np.zeros((n, n))
    K = np.zeros(n)
    previous = np.zeros(n)
    ulp = 4.0 * np.finfo(np.float64).eps
    rows = out.shape[0]
    for k in range(rows):
        # P- = A P A' + Q
        for i in range(n):
            for j in range(n):
                s = 0.0
                for m in range(n):
                    s += A[i, m] * P[m, j]
                AP[i, j] = s
        for i in range(n):
            for j in range(n):
                s = Q[i, j]
                for m in range(n):
                    s += AP[i, m] * A[j, m]
                M[i, j] = s
        # K = P- H' / (H P- H' + R)
        denominator = M[0, 0] + R
        done = True
        stalled = k > 0
        for i in range(n):
            K[i] = M[i, 0] / denominator
            if abs(K[i] - steady[i]) > rtol * abs(steady[i]):
                done = False
            if abs(K[i] - previous[i]) > ulp * abs(K[i]):
                stalled = False
            previous[i] = K[i]
        if done or stalled:
            return k
        for i in range(n):
            out[k, i] = K[i]
        # Joseph form keeps P symmetric positive semi-definite over many steps:
        # P = (I - K H) P- (I - K H)' + K R K'; (I - K H) only changes column 0
        for i in range(n):
            for j in range(n):
                AP[i, j] = M[i, j] - K[i] * M[0, j]  # (I - K H) P-
        for i in range(n):
            for j in range(n):
                P[i, j] = AP[i, j] - AP[i, 0] * K[j] + K[i] * R * K[j]
    return rows
