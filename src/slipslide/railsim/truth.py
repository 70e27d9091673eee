"""Ground truth derived from the simulated motion: event intervals and adhered distance.

* An event of an axle is a span where the wheel runs more than 0.1 m/s ahead of the
  train (``slip``) or behind it (``slide``; ``stiction`` when a switch held the wheel),
  spans of one kind closer than 0.5 s merged. A dead sensor's span is an event of kind
  ``dead``.
* The adhered distance of an axle (ALGORITHM.md section 8, the benchmark's physical
  limit): what its counter would report with the declared circumference had it never
  slipped, slid or stuck, i.e. the rolled distance with each event's excess replaced
  by the train speed times ``1 +`` the creep just before the event (taken against at
  least 1 m/s and bounded to +/-2 %), scaled by
  ``c_declared / c_true``. Outside events it is the rolled distance itself (scaled), to
  the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

EVENT_THRESHOLD_MPS = 0.1
MERGE_GAP_S = 0.5
#: The creep before an event is taken against at least this train speed, m/s, and
#: bounded by MAX_PRE_CREEP: near standstill a 0.1 m/s difference would read as tens
#: of per cent of "creep" and carry through the whole event.
PRE_CREEP_SPEED_MPS = 1.0
MAX_PRE_CREEP = 0.02


@dataclass(frozen=True, kw_only=True)
class RailEvent:
    """One true interval of one axle, s."""

    axle: str
    start_s: float
    end_s: float
    kind: str

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


def spans(mask: NDArray[np.bool_], time_s: NDArray[np.float64], merge_s: float) -> list:
    """Index spans ``[i0, i1]`` (inclusive) where ``mask`` holds, gaps < ``merge_s`` merged."""
    if not mask.any():
        return []
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    starts, ends = edges[0::2], edges[1::2] - 1
    out: list[list[int]] = []
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        if out and time_s[s] - time_s[out[-1][1]] < merge_s:
            out[-1][1] = e
        else:
            out.append([s, e])
    return [(s, e) for s, e in out]


def anomaly_spans(
    time_s: NDArray[np.float64],
    train_speed_mps: NDArray[np.float64],
    wheel_speed_mps: NDArray[np.float64],
) -> list[tuple[int, int]]:
    """Spans where ``|wheel - train| > 0.1 m/s``, gaps < 0.5 s merged (either sign)."""
    diff = wheel_speed_mps - train_speed_mps
    return spans(np.abs(diff) > EVENT_THRESHOLD_MPS, time_s, MERGE_GAP_S)


def wheel_events(
    time_s: NDArray[np.float64],
    train_speed_mps: NDArray[np.float64],
    wheel_speed_mps: NDArray[np.float64],
    stiction_windows: list[tuple[float, float]],
) -> list[tuple[int, int, str]]:
    """One wheel's events as ``(i0, i1, kind)``, sorted by start.

    Slip (``wheel - train > 0.1 m/s``) and slide (``< -0.1 m/s``) spans are merged
    separately, so a traction slip that turns into a braking slide within half a second
    gives one slip and one slide event (their union is one :func:`anomaly_spans` span).
    A slide that a switch caused is ``stiction``.
    """
    diff = wheel_speed_mps - train_speed_mps
    out = []
    for s, e in spans(diff > EVENT_THRESHOLD_MPS, time_s, MERGE_GAP_S):
        out.append((s, e, "slip"))
    for s, e in spans(diff < -EVENT_THRESHOLD_MPS, time_s, MERGE_GAP_S):
        t0, t1 = time_s[s], time_s[e]
        stuck = any(a <= t1 and b >= t0 for a, b in stiction_windows)
        out.append((s, e, "stiction" if stuck else "slide"))
    out.sort()
    return out


def adhered_distance(
    time_s: NDArray[np.float64],
    train_speed_mps: NDArray[np.float64],
    wheel_speed_mps: NDArray[np.float64],
    rolled_m: NDArray[np.float64],
    events: list[tuple[int, int]],
    scale: float,
) -> NDArray[np.float64]:
    """The adhered distance of one axle, m (see the module docstring).

    Parameters
    ----------
    rolled_m : ndarray
        The wheel's rolled distance, m.
    events : list of (int, int)
        Its spans from :func:`anomaly_spans`.
    scale : float
        ``c_declared / c_true``.
    """
    excess = np.zeros(time_s.size)  # rolled minus adhered, per sample step
    for s, e in events:
        before = max(s - 1, 0)
        v0 = train_speed_mps[before]
        creep = (wheel_speed_mps[before] - v0) / max(v0, PRE_CREEP_SPEED_MPS)
        creep = min(max(creep, -MAX_PRE_CREEP), MAX_PRE_CREEP)
        lo = max(s - 1, 0)
        hi = min(e + 1, time_s.size - 1)
        seg = slice(lo, hi + 1)
        u = wheel_speed_mps[seg] - train_speed_mps[seg] * (1.0 + creep)
        u[0] = 0.0  # the neighbours outside the span are adhered
        u[-1] = 0.0 if hi > e else u[-1]
        dt = np.diff(time_s[seg])
        excess[lo + 1 : hi + 1] += 0.5 * (u[1:] + u[:-1]) * dt
    return (rolled_m - np.cumsum(excess)) * scale
