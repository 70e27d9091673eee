"""Every tunable parameter of ALGORITHM.md sections 3-5, in one frozen dataclass.

The names are words, not the paper's symbols; each field's docstring gives the symbol
and the paper section. ``Settings.from_mapping`` reads the ``[settings]`` TOML table and
names the bad key in its error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Literal

from slipslide.errors import InputError

Onset = Literal["crossing", "search-back"]
End = Literal["crossing", "last-excursion"]
Acceptance = Literal["mean", "edges"]
Interpolation = Literal["linear", "hermite"]
Method = Literal["paper", "truncation", "raw"]
ObserverStart = Literal["rest", "steady", "moving"]

_CHOICES: dict[str, tuple[str, ...]] = {
    "observer_start": ("rest", "steady", "moving"),
    "onset": ("crossing", "search-back"),
    "end": ("crossing", "last-excursion"),
    "acceptance": ("mean", "edges"),
    "interpolation": ("linear", "hermite"),
    "method": ("paper", "truncation", "raw"),
}

#: Named starting points for :class:`Settings` (``Settings.preset``, the ``preset`` key of
#: a ``[settings]`` table, ``slipslide compensate --preset``). ``"paper"`` is the defaults:
#: ALGORITHM.md's readings of the paper. ``"recommended"`` takes the two variants that
#: remove the most slip/slide error in ``benchmarks/accuracy.py`` while no axle-run's max
#: error grows by more than 0.25 m (docs/accuracy.md): the searched-back onset and the
#: Hermite candidate.
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "recommended": {"onset": "search-back", "interpolation": "hermite"},
}


@dataclass(frozen=True, kw_only=True)
class Settings:
    """Parameters of the observer, detector, compensator and baseline.

    Attributes
    ----------
    jerk_rate_std_mps4 : float
        ``sigma_u``, standard deviation of the derivative of jerk driving the observer
        model (§3, paper III-B), m/s^4. The one tuning knob of the observer;
        ``slipslide tune`` applies the paper's procedure to choose it.
    observer_start : {"rest", "steady", "moving"}
        ``"rest"``: the paper's time-varying filter from ``x0 = 0, P0 = 0``, switching to
        the steady-state gain once converged. ``"steady"``: the DARE gain from sample 0.
        ``"moving"`` (batch only, for logs that start while the train moves): the DARE
        gain from sample 0 and the initial speed estimated from the first second of
        counts, so the distance does not lose the observer's start transient.
    initial_speed_mps : float
        Speed the observer starts from, m/s (default 0: at rest, as the paper). Set it
        for a streaming unit that starts while moving; ``"moving"`` estimates it.
    window_samples : int
        ``N``, samples in the rolling standard deviation of acceleration (§4 step 2;
        paper: 300-700).
    min_speed_mps : float
        No interval opens while the observed speed is below this, m/s (not in the
        paper). Below about 1-2.5 m/s consecutive samples often hold the same count and
        the staircase looks like slip to the deviation test (paper III-B); 0 disables.
    start_threshold_mps2 : float
        ``eps1``: an interval opens when the deviation rises above it, m/s^2.
    end_threshold_mps2 : float
        ``eps2 <= eps1``: an open interval closes when the deviation falls below it, m/s^2.
    onset : {"crossing", "search-back"}
        Start index ``k1``: the sample before the crossing (paper), or searched back
        (variant): the first sample of the window whose acceleration left the quiet band
        around the window's opening acceleration, then back over its rising edge to the
        last sample within a quarter band of that baseline.
    end : {"crossing", "last-excursion"}
        End index ``k2``: the crossing sample (paper), or the last excursion out of the
        quiet band plus ``end_guard_samples`` (variant).
    quiet_band_mps2 : float
        Half-width of the band of accelerations a vehicle reaches without slipping,
        m/s^2 (the paper's figure 3 bound). Used by the variants, by the
        interval-shape guard and as the acceleration bound of the truncation baseline.
    end_guard_samples : int
        Samples kept after the last excursion by the ``last-excursion`` end variant.
    acceptance : {"mean", "edges"}
        Step 5 reference acceleration: mean over the interval (Proposition 1, paper) or
        the mean of the accelerations saved at its two ends (variant, paper III-C-2).
    interpolation : {"linear", "hermite"}
        Step 6 candidate speed: the paper's straight line between ``v(k1)`` and
        ``v(k2)``, or (variant) the cubic Hermite curve that also matches the mean end
        accelerations, for intervals over which the vehicle's acceleration changes.
    acceptance_tolerance_mps2 : float
        ``eps3_0``, constant part of the Step 5 tolerance, m/s^2.
    acceptance_tolerance_growth_mps3 : float
        ``eps3_1``, growth of the tolerance with interval duration, m/s^3.
    max_correction_mps : float
        Guard added to Step 5 (not in the paper): refuse an interval whose mean
        speed correction ``|mean(vc - v)|`` exceeds this, m/s. ``inf`` disables it.
    endpoint_tolerance_mps2 : float
        Guard added to Step 5 (not in the paper): refuse an interval unless every
        acceleration over the ``end_average_samples`` up to ``k1`` and up to ``k2`` lies
        within this (plus the tolerance growth times the duration) of the candidate
        slope, i.e. unless both ends look nominal as Assumption A1 requires, m/s^2.
        ``inf`` disables it.
    max_chord_error_m : float
        Guard added to Step 5: refuse an interval when the end accelerations (averaged
        over ``end_average_samples``) differ so much that a straight line between the
        end speeds would misplace the distance by more than this, estimated as
        ``|a2 - a1| D^2 / 12`` for duration ``D``, m (0.25 m: the harm a refused
        interval is allowed to avoid). Not applied to the ``hermite`` interpolation,
        which follows the end accelerations. ``inf`` disables it.
    end_average_samples : int
        Samples averaged (up to ``k1`` and up to ``k2``) for the guards' end accelerations.
    max_interval_s : float
        Guard added to Step 5: refuse intervals longer than this, s (default 60 s). The
        candidate assumes the train's own acceleration is constant (line) or changes
        smoothly between the ends (Hermite) over the interval; the endpoint and chord
        guards check that at the ends, this limit bounds what neither can see, a
        change inside. Several slips merged while starting from rest last up to about
        40 s in the benchmark runs; 15 s refused half of them (docs/accuracy.md).
        ``inf`` disables it.
    reference_axle : str
        Name of another axle of the same log whose speed may replace an interval that
        Step 5 and its guards refused (beyond the paper: ALGORITHM.md §4, last note;
        batch runs of several axles only). Empty (default): off. The reference must
        show no interval of its own over ``[k1, k2]`` and agree with the axle within
        ``reference_tolerance_mps`` at both ends; see
        :func:`slipslide.compensator.reference.apply_reference`.
    reference_tolerance_mps : float
        How closely the two axles' speeds must agree at ``k1`` and ``k2``, m/s.
    method : {"paper", "truncation", "raw"}
        ``"paper"``: detection and interpolation (§4). ``"truncation"``: the §5 baseline
        that the paper shows to diverge. ``"raw"``: the observer alone.
    max_accel_mps2, max_decel_mps2 : float
        ``a_max > 0`` and ``a_min < 0`` of the truncation baseline (§5), m/s^2.
    max_speed_mps : float
        ``v_max``: a counter step beyond ``v_max*T*P/c`` pulses (plus one) is a glitch (§1).
    max_gap_s : float
        Longest gap in a log's time column that is bridged by interpolating the
        counter; longer gaps are refused, s.
    """

    jerk_rate_std_mps4: float = 1.0
    observer_start: ObserverStart = "rest"
    initial_speed_mps: float = 0.0
    window_samples: int = 500
    min_speed_mps: float = 1.0
    start_threshold_mps2: float = 0.08
    end_threshold_mps2: float = 0.05
    onset: Onset = "crossing"
    end: End = "crossing"
    quiet_band_mps2: float = 0.12
    end_guard_samples: int = 50
    acceptance: Acceptance = "mean"
    interpolation: Interpolation = "linear"
    acceptance_tolerance_mps2: float = 0.02
    acceptance_tolerance_growth_mps3: float = 0.001
    max_correction_mps: float = math.inf
    endpoint_tolerance_mps2: float = 0.08
    max_chord_error_m: float = 0.25
    end_average_samples: int = 50
    max_interval_s: float = 60.0
    reference_axle: str = ""
    reference_tolerance_mps: float = 0.05
    method: Method = "paper"
    max_accel_mps2: float = 0.5
    max_decel_mps2: float = -0.8
    max_speed_mps: float = 70.0
    max_gap_s: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "reference_axle":
                if not isinstance(value, str):
                    raise InputError(f"must be an axle name, got {value!r}", field=f.name)
                continue
            if f.name in _CHOICES:
                if value not in _CHOICES[f.name]:
                    options = ", ".join(repr(c) for c in _CHOICES[f.name])
                    raise InputError(f"must be one of {options}, got {value!r}", field=f.name)
                continue
            if f.type in ("int",) or f.name.endswith("_samples"):
                if isinstance(value, bool) or not isinstance(value, int):
                    raise InputError(f"must be a whole number, got {value!r}", field=f.name)
            elif isinstance(value, bool) or not isinstance(value, int | float) or value != value:
                raise InputError(f"must be a number, got {value!r}", field=f.name)
        positive = (
            "jerk_rate_std_mps4",
            "start_threshold_mps2",
            "end_threshold_mps2",
            "quiet_band_mps2",
            "max_accel_mps2",
            "max_speed_mps",
            "max_correction_mps",
            "max_interval_s",
            "endpoint_tolerance_mps2",
            "max_chord_error_m",
            "reference_tolerance_mps",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise InputError(f"must be > 0, got {getattr(self, name)}", field=name)
        for name in (
            "jerk_rate_std_mps4",
            "start_threshold_mps2",
            "end_threshold_mps2",
            "quiet_band_mps2",
            "max_accel_mps2",
            "max_speed_mps",
        ):
            if not math.isfinite(getattr(self, name)):
                raise InputError("must be finite", field=name)
        if self.window_samples < 2:
            raise InputError(f"must be >= 2, got {self.window_samples}", field="window_samples")
        if self.end_threshold_mps2 > self.start_threshold_mps2:
            raise InputError(
                f"must be <= start_threshold_mps2 ({self.start_threshold_mps2}), "
                f"got {self.end_threshold_mps2}",
                field="end_threshold_mps2",
            )
        if self.end_average_samples < 1:
            raise InputError("must be >= 1", field="end_average_samples")
        if self.end_guard_samples < 0:
            raise InputError("must be >= 0", field="end_guard_samples")
        if not (self.initial_speed_mps >= 0 and math.isfinite(self.initial_speed_mps)):
            raise InputError("must be a finite number >= 0", field="initial_speed_mps")
        if not (self.min_speed_mps >= 0 and math.isfinite(self.min_speed_mps)):
            raise InputError("must be a finite number >= 0", field="min_speed_mps")
        for name in ("acceptance_tolerance_mps2", "acceptance_tolerance_growth_mps3"):
            if not (getattr(self, name) >= 0 and math.isfinite(getattr(self, name))):
                raise InputError(
                    f"must be a finite number >= 0, got {getattr(self, name)}", field=name
                )
        if not self.max_decel_mps2 < 0:
            raise InputError(f"must be < 0, got {self.max_decel_mps2}", field="max_decel_mps2")
        if not self.max_gap_s >= 0:
            raise InputError(f"must be >= 0, got {self.max_gap_s}", field="max_gap_s")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], *, file: str | None = None) -> Settings:
        """Settings from a ``[settings]`` table; unknown keys are errors, not ignored.

        Examples
        --------
        >>> Settings.from_mapping({"window_samples": 400}).window_samples
        400
        """
        known = {f.name: f for f in fields(cls)}
        for key in mapping:
            if key not in known and key != "preset":
                raise InputError(
                    f"unknown setting (known: {', '.join(sorted([*known, 'preset']))})",
                    file=file,
                    field=f"settings.{key}",
                )
        values = dict(mapping)
        try:
            start = _preset(values.pop("preset", "paper"))
        except InputError as exc:
            raise InputError(exc.message, file=file, field="settings.preset") from None
        values = {**start, **values}
        for key, value in values.items():
            # TOML writes 'inf' as a float already; accept ints where floats are wanted.
            if (
                known[key].type == "float"
                and isinstance(value, int)
                and not isinstance(value, bool)
            ):
                values[key] = float(value)
        try:
            return cls(**values)
        except InputError as exc:
            raise exc.located(file=file) from None

    @classmethod
    def preset(cls, name: str, **changes: Any) -> Settings:
        """The named starting point of :data:`PRESETS`, with some fields changed.

        Examples
        --------
        >>> s = Settings.preset("recommended")
        >>> s.onset, s.interpolation
        ('search-back', 'hermite')
        >>> Settings.preset("paper") == Settings()
        True
        """
        return cls(**{**_preset(name), **changes})

    def replace(self, **changes: Any) -> Settings:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _preset(name: Any) -> dict[str, Any]:
    if not isinstance(name, str) or name not in PRESETS:
        options = ", ".join(repr(p) for p in PRESETS)
        raise InputError(f"must be one of {options}, got {name!r}", field="preset")
    return PRESETS[name]
