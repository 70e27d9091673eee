"""Array form of Step 6: replace the speed of accepted intervals (ALGORITHM.md §4).

The candidate is the engine's own (:func:`slipslide.engine.compensator.candidate_speed`):
Step 6 is written once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from slipslide.codes import Interpolation
from slipslide.engine.compensator import replace_speed


def interpolate_intervals(
    speed_mps: NDArray[np.float64], intervals: list[tuple[int, int]]
) -> NDArray[np.float64]:
    """The speed with each ``[k1, k2]`` replaced by the line from ``v(k1)`` to ``v(k2)``.

    Examples
    --------
    >>> interpolate_intervals(np.array([1.0, 5.0, -2.0, 3.0, 4.0]), [(0, 3)]).round(3).tolist()
    [1.0, 1.667, 2.333, 3.0, 4.0]
    """
    out = np.array(speed_mps, dtype=np.float64, copy=True)
    for k1, k2 in intervals:
        replace_speed(out, k1, k2, 0.0, 0.0, 1.0, int(Interpolation.LINEAR))
    return out


def hermite_intervals(
    speed_mps: NDArray[np.float64],
    intervals: list[tuple[int, int, float, float]],
    sample_period_s: float,
) -> NDArray[np.float64]:
    """The speed with each ``[k1, k2]`` replaced by the cubic Hermite curve through
    ``(v(k1), a1)`` and ``(v(k2), a2)``: a variant of Step 6 that follows a changing
    vehicle acceleration (the paper allows other interpolations, II-B).

    Examples
    --------
    >>> v = np.array([0.0, 9.0, 9.0, 9.0, 2.0])
    >>> hermite_intervals(v, [(0, 4, 1.0, 0.0)], 0.5).round(4).tolist()
    [0.0, 0.5938, 1.25, 1.7812, 2.0]
    """
    out = np.array(speed_mps, dtype=np.float64, copy=True)
    for k1, k2, a1, a2 in intervals:
        replace_speed(out, k1, k2, a1, a2, sample_period_s, int(Interpolation.HERMITE))
    return out
