"""Result types of a compensation run: :class:`AxleResult` and :class:`Event`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from slipslide.axle import Axle
from slipslide.settings import Settings

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure


@dataclass(frozen=True, kw_only=True)
class Event:
    """One identified slip/slide interval ``[k1, k2]`` (ALGORITHM.md §4).

    Attributes
    ----------
    start_index, end_index : int
        ``k1`` and ``k2``, sample indices.
    decided_index : int
        Sample at which the interval closed and was decided (``>= k2``); a streaming
        unit reports the correction from this sample on.
    start_s, end_s, duration_s : float
        Times of ``k1``, ``k2`` and their difference, s.
    accepted : bool
        Whether the speed was replaced and the distance corrected.
    correction_m : float
        ``T * sum(vc - v)`` over ``[k1, k2)``: the distance correction, m (applied only
        when accepted).
    slope_mps2 : float
        Slope of the candidate speed ``(v(k2) - v(k1)) / (k2 - k1) T``, m/s^2.
    reference_mps2 : float
        The acceleration the slope is compared with (Step 5), m/s^2.
    tolerance_mps2 : float
        ``eps3`` for this duration, m/s^2.
    reason : str
        Why a refused interval was refused (empty when accepted).
    start_accel_mps2, end_accel_mps2 : float
        Mean acceleration over the ``end_average_samples`` up to ``k1`` and up to ``k2``,
        m/s^2 (the end slopes of the ``hermite`` interpolation).
    reference_axle : str
        The axle whose speed replaced this interval after Step 5 refused it
        (``Settings.reference_axle``); empty when the axle's own candidate was used.
    """

    start_index: int
    end_index: int
    decided_index: int
    start_s: float
    end_s: float
    duration_s: float
    accepted: bool
    correction_m: float
    slope_mps2: float
    reference_mps2: float
    tolerance_mps2: float
    reason: str
    start_accel_mps2: float = float("nan")
    end_accel_mps2: float = float("nan")
    reference_axle: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {
            "start_s": self.start_s,
            "end_s": self.end_s,
            "duration_s": self.duration_s,
            "accepted": self.accepted,
            "correction_m": self.correction_m,
            "slope_mps2": self.slope_mps2,
            "reference_mps2": self.reference_mps2,
            "tolerance_mps2": self.tolerance_mps2,
            "reason": self.reason,
            "reference_axle": self.reference_axle,
        }


#: The per-sample array fields of :class:`AxleResult`.
ARRAY_FIELDS = (
    "distance_m",
    "distance_raw_m",
    "speed_mps",
    "speed_raw_mps",
    "accel_mps2",
    "accel_std_mps2",
    "slip",
)


@dataclass(frozen=True, kw_only=True, eq=False)
class AxleResult:
    """Speed, acceleration and distance of one axle, raw and compensated.

    Attributes
    ----------
    distance_m : ndarray
        Compensated distance since the first sample, m: the encoder-side Euler integral
        plus each accepted correction from the sample at which it was decided (what an
        onboard unit reports; ALGORITHM.md §4). For ``method="truncation"`` the
        baseline's distance.
    distance_raw_m : ndarray
        Euler integral of the observer speed, uncompensated, m.
    speed_mps : ndarray
        Compensated speed (accepted intervals replaced by their line), m/s.
    speed_raw_mps : ndarray
        Observer speed, m/s.
    accel_mps2 : ndarray
        Observer acceleration, m/s^2.
    accel_std_mps2 : ndarray
        Rolling standard deviation of the acceleration over the window, m/s^2.
    slip : ndarray of uint8
        1 inside an identified interval (accepted or not), else 0.
    events : list of Event
        The identified intervals in order.
    spikes : ndarray of int64
        Samples whose counter value was a one-sample spike, held at the last good count.
    sample_rate_hz : float
    start_time_s : float
        Time of sample 0, s.
    axle : Axle
    settings : Settings
    """

    distance_m: NDArray[np.float64]
    distance_raw_m: NDArray[np.float64]
    speed_mps: NDArray[np.float64]
    speed_raw_mps: NDArray[np.float64]
    accel_mps2: NDArray[np.float64]
    accel_std_mps2: NDArray[np.float64]
    slip: NDArray[np.uint8]
    events: list[Event] = field(default_factory=list)
    spikes: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    sample_rate_hz: float = 100.0
    start_time_s: float = 0.0
    axle: Axle | None = None
    settings: Settings = field(default_factory=Settings)

    @property
    def time_s(self) -> NDArray[np.float64]:
        """Sample times, s."""
        return self.start_time_s + np.arange(self.distance_m.size) / self.sample_rate_hz

    @property
    def total_correction_m(self) -> float:
        """Sum of the accepted corrections, m."""
        return float(sum(e.correction_m for e in self.events if e.accepted))

    def summary(self) -> dict[str, Any]:
        """Per-axle figures for the command line's summary."""
        accepted = [e for e in self.events if e.accepted]
        return {
            "samples": int(self.distance_m.size),
            "duration_s": float(self.distance_m.size / self.sample_rate_hz),
            "distance_raw_m": float(self.distance_raw_m[-1]) if self.distance_m.size else 0.0,
            "distance_m": float(self.distance_m[-1]) if self.distance_m.size else 0.0,
            "intervals": len(self.events),
            "accepted": len(accepted),
            "refused": len(self.events) - len(accepted),
            "correction_m": self.total_correction_m,
            "spikes": int(self.spikes.size),
            "method": self.settings.method,
        }

    def plot(self, truth: Any = None) -> Figure:
        """Speed, acceleration with the deviation, and the intervals (matplotlib figure)."""
        from slipslide import plotting

        return plotting.plot_axle(self, truth=truth)
