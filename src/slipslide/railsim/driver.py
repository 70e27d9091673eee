"""The driver: discrete notches and brake steps, changed one at a time.

Rules, checked every ``tick_s`` and acting at most once per ``notch_interval_s``
(a driver moves the controller a notch, waits for the train to answer, moves again):

* target speed ``vt``: the leg's braking envelope (``track``) at the front and
  ``look_ahead_s`` ahead;
* ``v > vt + band_high``: power off at once, then one more brake step per interval;
* ``vt < v <= vt + band_high``: one notch down (or hold the brake);
* ``vt - band < v <= vt``: release one brake step; add a notch only while losing speed
  (or standing);
* ``v <= vt - band``: release the brake, then one notch up per interval (this is the
  notching-up when the rear leaves a curve);
* near the stop: full service brake to standstill, dwell, next leg; an emergency
  application at the given positions holds the emergency brake to standstill.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DRIVER_DTYPE = np.dtype(
    [
        ("tick_s", "f8"),
        ("notch_interval_s", "f8"),
        ("look_ahead_s", "f8"),
        ("band_mps", "f8"),
        ("band_high_mps", "f8"),
        ("stop_zone_m", "f8"),
        ("emergency_pause_s", "f8"),
        ("emergency_min_speed_mps", "f8"),
        ("tail_s", "f8"),
    ]
)


@dataclass(frozen=True, kw_only=True)
class Driver:
    """How the driver handles the controller (all in s, m/s, m)."""

    notch_interval_s: float = 2.0
    look_ahead_s: float = 3.0
    band_mps: float = 1.5
    band_high_mps: float = 0.6
    stop_zone_m: float = 4.0
    emergency_pause_s: float = 8.0
    emergency_min_speed_mps: float = 5.0
    tail_s: float = 5.0
    tick_s: float = 0.1

    def __post_init__(self) -> None:
        for name in ("notch_interval_s", "look_ahead_s", "band_mps", "band_high_mps", "tick_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")

    def record(self) -> np.ndarray:
        r = np.zeros(1, DRIVER_DTYPE)
        for name in DRIVER_DTYPE.names or ():
            r[0][name] = getattr(self, name)
        return r
