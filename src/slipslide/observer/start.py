"""Where the observer starts: at rest, or moving, told by the first second of the log.

ALGORITHM.md §3 starts the observer at ``x(0) = [y(0), v0, 0, 0]`` with ``v0 = 0`` (the
paper's logs start at rest). A log that starts while the train moves then opens with the
observer's transient (2.7-7.9 m lost at 10-20 m/s, issue 12). :func:`fit_start` tells the
two apart from the first samples' counts and, when the train moves, gives the start state
``[x, v, a]`` as the least-squares parabola through the first second of distances:

* **moving** when the distance over the first :data:`START_FIT_S` seconds advances by
  more than :data:`START_PULSES` pulses *and* the fitted speed at sample 0 is more than
  half the mean speed over that second (a start from rest at any acceleration has
  ``v(0) = 0``, half the mean speed of a constant acceleration being the dividing line);
* otherwise **at rest** (the paper's start).

A parabola, not a line: a log cut while the train accelerates or brakes needs ``a(0)``
too, or the observer's transient returns as a speed error of ``a T_fit / 2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

#: Length of the start fit, s (at least :data:`START_MIN_SAMPLES` samples).
START_FIT_S = 1.0
#: Pulses the first second must advance by before a start can be "moving".
START_PULSES = 3
#: Fewest samples of a fit (a parabola needs three; a few more for its noise).
START_MIN_SAMPLES = 5


@dataclass(frozen=True, kw_only=True)
class Start:
    """The observer's start state.

    Attributes
    ----------
    moving : bool
        Whether the log starts while the train moves.
    offset_m : float
        ``x(0) - y(0)``: the fitted distance at sample 0 against the measured one, m.
    speed_mps, accel_mps2 : float
        ``v(0)``, ``a(0)`` (both 0 at rest).
    samples : int
        Samples the decision took (what a streaming unit buffers).
    """

    moving: bool
    offset_m: float = 0.0
    speed_mps: float = 0.0
    accel_mps2: float = 0.0
    samples: int = 0


#: The paper's start.
AT_REST = Start(moving=False)


def start_samples(sample_rate_hz: float) -> int:
    """Samples of the start fit at this rate."""
    return max(START_MIN_SAMPLES, round(START_FIT_S * sample_rate_hz))


def fit_start(
    distance_m: ArrayLike, pulse_distance_m: float, sample_rate_hz: float, *, force: bool = False
) -> Start:
    """The start state from the first samples of a measured distance (module docstring).

    Parameters
    ----------
    distance_m : array_like
        Measured distance ``y(k) = c n(k) / P``, m (at least the first second of it).
    pulse_distance_m : float
        ``c / P``, m.
    sample_rate_hz : float
    force : bool
        Fit whatever the first second shows (``observer_start = "moving"``).

    Examples
    --------
    >>> t = np.arange(300) / 100.0
    >>> s = fit_start(np.floor((15.0 * t + 0.2 * t**2) / 0.05) * 0.05, 0.05, 100.0)
    >>> s.moving, round(s.speed_mps), s.samples       # the 1 s fit: 15 m/s to ~0.1
    (True, 15, 100)
    >>> fit_start(np.floor(0.5 * t**2 / 0.05) * 0.05, 0.05, 100.0).moving  # from rest
    False
    """
    y = np.asarray(distance_m, dtype=np.float64)
    m = min(y.size, start_samples(sample_rate_hz))
    if m < 3:
        return Start(moving=False, samples=m)
    t = np.arange(m) / sample_rate_hz
    rel = y[:m] - y[0]
    c2, c1, c0 = np.polyfit(t, rel, 2)
    mean_speed = rel[-1] / t[-1]
    moving = bool(rel[-1] > START_PULSES * pulse_distance_m and c1 > 0.5 * mean_speed)
    if not (moving or force):
        return Start(moving=False, samples=m)
    return Start(
        moving=True, offset_m=float(c0), speed_mps=float(c1), accel_mps2=float(2.0 * c2), samples=m
    )
