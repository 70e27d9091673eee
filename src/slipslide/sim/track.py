"""Track profile: curves, grades, adhesion zones and switches along the line.

Curvature is given in US degrees of curve (the angle subtended by a 100 ft chord), as
for the Transportation Technology Center's High Tonnage Loop: radius
``R = 30.48 / (2 sin(D/2))`` m. Curve resistance follows AREMA (Manual for Railway
Engineering, ch. 16): 0.8 lbf per short ton per degree of curve, i.e. about 3.9 N per
tonne per degree. In curves the longitudinal adhesion available to a non-steerable
wheelset is reduced because lateral creep uses part of the friction; we scale it by
``1 - curve_adhesion_loss_per_deg * D``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from slipslide.errors import InputError

#: AREMA curve resistance, 0.8 lbf/short ton/degree, in N per kg per degree.
CURVE_RESISTANCE_N_PER_KG_DEG = 0.8 * 4.448222 / 907.18474


@dataclass(frozen=True, kw_only=True)
class Segment:
    """A stretch of track from ``start_m`` to ``end_m``."""

    start_m: float
    end_m: float
    curve_deg: float = 0.0
    grade_percent: float = 0.0


@dataclass(frozen=True, kw_only=True)
class AdhesionZone:
    """A stretch where the rail condition differs (wet patch, leaves)."""

    start_m: float
    end_m: float
    condition: str
    scale: float = 1.0


@dataclass(frozen=True, kw_only=True)
class Switch:
    """A turnout whose frog/guard rail makes a passively steered wheelset stick briefly."""

    position_m: float
    name: str = ""
    stiction_torque_nm: float = 90_000.0
    duration_s: float = 0.35


@dataclass(frozen=True, kw_only=True)
class Track:
    """A line: segments (with spirals given as short segments), zones and switches."""

    length_m: float
    segments: tuple[Segment, ...] = ()
    zones: tuple[AdhesionZone, ...] = ()
    switches: tuple[Switch, ...] = ()
    loop: bool = False
    curve_adhesion_loss_per_deg: float = 0.035
    _grid: dict[str, NDArray[np.float64]] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.length_m, int | float) and 0 < self.length_m < 1e7):
            raise InputError(
                f"must be a length > 0 m, got {self.length_m!r}", field="track.length_m"
            )
        # tabulate curvature and grade every metre for fast look-ups
        n = math.ceil(self.length_m) + 2
        curve = np.zeros(n)
        grade = np.zeros(n)
        for seg in self.segments:
            a = max(0, int(seg.start_m))
            b = min(n, math.ceil(seg.end_m))
            curve[a:b] = seg.curve_deg
            grade[a:b] = seg.grade_percent
        # the zone covering each metre (the first listed wins where they overlap)
        zone = np.full(n, -1.0)
        for j in range(len(self.zones) - 1, -1, -1):
            z = self.zones[j]
            a = max(0, int(z.start_m))
            b = min(n, math.ceil(z.end_m))
            zone[a:b] = j
        self._grid["curve"] = curve
        self._grid["grade"] = grade
        self._grid["zone"] = zone

    def _index(self, x: float) -> int:
        if self.loop:
            x = x % self.length_m
        return min(max(int(x), 0), self._grid["curve"].size - 1)

    def metre_tables(self) -> MetreTables:
        """The per-metre profile as Python lists, for a per-sample loop: what
        :meth:`curve_deg`, :meth:`grade_percent`, :meth:`curve_adhesion_scale` and
        :meth:`zone_at` return at ``x`` is the entry at ``index(x)`` (the same values: a
        list look-up costs a fraction of these methods' numpy scalar look-ups)."""
        curve = self._grid["curve"].tolist()
        zones = [None if j < 0 else self.zones[int(j)] for j in self._grid["zone"].tolist()]
        last = len(curve) - 1
        length = self.length_m

        def index(x: float) -> int:  # _index, without its attribute look-ups
            return min(max(int(x % length), 0), last)

        def index_open(x: float) -> int:
            return min(max(int(x), 0), last)

        return MetreTables(
            index=index if self.loop else index_open,
            curve_deg=curve,
            grade_percent=self._grid["grade"].tolist(),
            curve_adhesion_scale=[self._curve_scale(c) for c in curve],
            zone=zones,
        )

    def curve_deg(self, x: float) -> float:
        return float(self._grid["curve"][self._index(x)])

    def grade_percent(self, x: float) -> float:
        return float(self._grid["grade"][self._index(x)])

    def zone_at(self, x: float) -> AdhesionZone | None:
        """The adhesion zone at ``x`` (1 m resolution), or None."""
        j = int(self._grid["zone"][self._index(x)])
        return None if j < 0 else self.zones[j]

    def grade_range_percent(self) -> tuple[float, float]:
        """Steepest downgrade and steepest upgrade of the line, per cent: ``(min, max)``."""
        grade = self._grid["grade"]
        return float(grade.min()), float(grade.max())

    def max_curve_deg(self) -> float:
        """Sharpest curve of the line, degrees."""
        return float(self._grid["curve"].max())

    def grades_percent(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Grade at many positions ``x`` (m) at once, per cent."""
        x = np.asarray(x, dtype=np.float64)
        if self.loop:
            x = np.mod(x, self.length_m)
        grade = self._grid["grade"]
        index = np.clip(x.astype(np.int64), 0, grade.size - 1)
        return grade[index]

    def curve_adhesion_scale(self, x: float) -> float:
        return self._curve_scale(self.curve_deg(x))

    def _curve_scale(self, curve_deg: float) -> float:
        return max(0.3, 1.0 - self.curve_adhesion_loss_per_deg * curve_deg)


@dataclass(frozen=True, kw_only=True)
class MetreTables:
    """:meth:`Track.metre_tables`: entry ``index(x)`` of each list is the track at ``x``."""

    index: Callable[[float], int]
    curve_deg: list[float]
    grade_percent: list[float]
    curve_adhesion_scale: list[float]
    zone: list[AdhesionZone | None]
