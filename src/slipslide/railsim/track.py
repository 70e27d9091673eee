"""The line: speed limits (curves), stops, grades and rail-head condition along it.

Everything is tabulated on a 1 m grid of the front's position so the engine reads it by
index. The driver's target speed is a braking envelope per leg (stop to stop): at each
position the highest speed from which the train can still meet every limit ahead and
the leg's stop with the planned deceleration, ``env(x) = min(limit(x),
sqrt(env(x + dx)^2 + 2 b dx))``. A curve's limit holds until the rear of the train has
left it, so the driver notches up only then.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from slipslide.railsim.adhesion import RailCondition

GRID_M = 1.0


@dataclass(frozen=True, kw_only=True)
class Patch:
    """A stretch of rail in another condition (wet, leaves, oil), m of front position."""

    start_m: float
    end_m: float
    condition: RailCondition


@dataclass(frozen=True, kw_only=True)
class Curve:
    """A curve with its speed limit, m and m/s."""

    start_m: float
    end_m: float
    limit_mps: float


@dataclass(frozen=True, kw_only=True)
class Switch:
    """A point where an unpowered wheel sticks briefly (stiction through a switch)."""

    position_m: float
    wheel: int
    duration_s: float


@dataclass(frozen=True, kw_only=True)
class TrackPlan:
    """What the line looks like, before tabulation.

    Parameters
    ----------
    stops_m : tuple of float
        Positions where the front stops (the last one ends the run), increasing.
    dwell_s : tuple of float
        Standing time at each stop but the last, s.
    grades : tuple of (float, float)
        ``(start_m, grade)``, piecewise constant, grade as a fraction (0.03 = 3 %),
        rising positive; smoothed over ``vertical_curve_m``.
    emergencies_m : tuple of float
        Front positions where the driver makes an emergency brake application.
    """

    line_speed_mps: float
    base: RailCondition
    stops_m: tuple[float, ...]
    dwell_s: tuple[float, ...]
    curves: tuple[Curve, ...] = ()
    patches: tuple[Patch, ...] = ()
    grades: tuple[tuple[float, float], ...] = ()
    switches: tuple[Switch, ...] = ()
    emergencies_m: tuple[float, ...] = ()
    adhesion_noise: float = 0.05
    vertical_curve_m: float = 100.0

    def __post_init__(self) -> None:
        if not self.stops_m or any(
            b <= a for a, b in zip(self.stops_m, self.stops_m[1:], strict=False)
        ):
            raise ValueError("stops_m must be increasing and not empty")
        if len(self.dwell_s) != len(self.stops_m) - 1:
            raise ValueError("one dwell per intermediate stop")
        if not self.line_speed_mps > 0:
            raise ValueError("line_speed_mps must be > 0")

    @property
    def length_m(self) -> float:
        return self.stops_m[-1]


@dataclass(frozen=True, kw_only=True)
class Track:
    """The tabulated line: arrays on ``x0_m + GRID_M * k``."""

    plan: TrackPlan
    x0_m: float
    mu0: NDArray[np.float64]
    creep_stiffness: NDArray[np.float64]
    fall_ratio: NDArray[np.float64]
    fall_rate: NDArray[np.float64]
    sin_grade: NDArray[np.float64]
    sin_grade_train: NDArray[np.float64]
    limit_mps: NDArray[np.float64]
    envelopes: NDArray[np.float64]

    def index(self, x_m: NDArray[np.float64]) -> NDArray[np.int64]:
        k = np.floor((np.asarray(x_m) - self.x0_m) / GRID_M).astype(np.int64)
        return np.clip(k, 0, self.mu0.size - 1)


def _blend(grid: NDArray, start: float, end: float, ramp: float) -> NDArray:
    """0 outside ``[start, end]``, 1 inside, linear ramps of ``ramp`` m at the edges."""
    up = np.clip((grid - start) / ramp + 0.5, 0.0, 1.0)
    down = np.clip((end - grid) / ramp + 0.5, 0.0, 1.0)
    return np.minimum(up, down)


def build_track(
    plan: TrackPlan, *, train_length_m: float, plan_decel_mps2: float, rng: np.random.Generator
) -> Track:
    """Tabulate a plan for a train of ``train_length_m`` braking at ``plan_decel_mps2``."""
    from slipslide.railsim.engine import braking_envelope

    x0 = -train_length_m - 100.0
    n = int(np.ceil((plan.length_m + 800.0 - x0) / GRID_M))
    grid = x0 + GRID_M * np.arange(n)
    base = plan.base
    params = np.empty((4, n))
    params[0] = base.mu0
    params[1] = base.creep_stiffness
    params[2] = base.fall_ratio
    params[3] = base.fall_rate_s_per_m
    for p in plan.patches:
        w = _blend(grid, p.start_m, p.end_m, ramp=8.0)
        c = p.condition
        target = np.array([c.mu0, c.creep_stiffness, c.fall_ratio, c.fall_rate_s_per_m])
        params = params * (1.0 - w) + target[:, None] * w
    # slow random variation of the friction level (rail head, sun, traffic), ~30 m long
    if plan.adhesion_noise > 0:
        white = rng.standard_normal(n + 60)
        kernel = np.hanning(61)
        smooth = np.convolve(white, kernel / np.sqrt(np.sum(kernel**2)), mode="valid")[:n]
        params[0] *= np.clip(1.0 + plan.adhesion_noise * smooth, 0.5, 1.5)
    grade = np.zeros(n)
    for start, g in plan.grades:
        grade[grid >= start] = g
    m = max(int(plan.vertical_curve_m / GRID_M), 1)
    if m > 1:
        padded = np.concatenate([np.full(m, grade[0]), grade, np.full(m, grade[-1])])
        grade = np.convolve(padded, np.ones(m) / m, mode="same")[m:-m]
    sin_grade = grade / np.sqrt(1.0 + grade**2)
    # the train's weight is spread over its length: mean sine between rear and front
    cum = np.concatenate([[0.0], np.cumsum(sin_grade)])
    L = max(round(train_length_m / GRID_M), 1)
    idx = np.arange(n)
    lo = np.clip(idx - L, 0, n)
    sin_train = (cum[idx + 1] - cum[lo]) / (idx + 1 - lo)
    limit = np.full(n, plan.line_speed_mps)
    for curve in plan.curves:
        inside = (grid >= curve.start_m) & (grid <= curve.end_m + train_length_m)
        limit[inside] = np.minimum(limit[inside], curve.limit_mps)
    stops_k = ((np.asarray(plan.stops_m) - x0) / GRID_M).astype(np.int64)
    envelopes = np.empty((len(plan.stops_m), n))
    for j, k in enumerate(stops_k.tolist()):
        envelopes[j] = braking_envelope(limit, int(k), plan_decel_mps2, GRID_M)
    return Track(
        plan=plan,
        x0_m=x0,
        mu0=params[0].copy(),
        creep_stiffness=params[1].copy(),
        fall_ratio=params[2].copy(),
        fall_rate=params[3].copy(),
        sin_grade=sin_grade,
        sin_grade_train=sin_train,
        limit_mps=limit,
        envelopes=envelopes,
    )
