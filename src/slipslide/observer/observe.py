"""Run the observer alone over a whole log (ALGORITHM.md §3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from slipslide.engine.observer import observe_loop
from slipslide.observer.model import ObserverGains


@dataclass(frozen=True, kw_only=True)
class Observation:
    """Observer output.

    Attributes
    ----------
    speed_mps : ndarray
        Estimated speed ``v(k)``, m/s.
    accel_mps2 : ndarray
        Estimated acceleration ``a(k)``, m/s^2.
    """

    speed_mps: NDArray[np.float64]
    accel_mps2: NDArray[np.float64]


def observe(distance_m: ArrayLike, sample_period_s: float, gains: ObserverGains) -> Observation:
    """Observe speed and acceleration from encoder distance (starting from ``x = 0``).

    Parameters
    ----------
    distance_m : array_like
        Encoder distance ``y(k) = c n(k) / P`` since the first sample, m.
    sample_period_s : float
        ``T``, s.
    gains : ObserverGains
        From :func:`~slipslide.observer.observer_gains`.

    Examples
    --------
    >>> from slipslide.observer import observer_gains
    >>> g = observer_gains(0.01, 10.0, 0.05, from_rest=False)
    >>> obs = observe(0.05 * np.arange(2000), 0.01, g)   # 5 m/s, one pulse a sample
    >>> round(float(obs.speed_mps[-1]), 9)
    5.0
    """
    y = np.ascontiguousarray(distance_m, dtype=np.float64)
    speed = np.empty_like(y)
    accel = np.empty_like(y)
    observe_loop(y, float(sample_period_s), gains.table, speed, accel)
    return Observation(speed_mps=speed, accel_mps2=accel)
