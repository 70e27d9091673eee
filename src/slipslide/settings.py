"""Every tunable parameter of ALGORITHM.md sections 3-5, in one frozen dataclass.

Each field is declared once: its default, unit, range, choices and documentation are in
the field's metadata (:func:`setting`). The validation, the ``[settings]`` TOML table,
the command line's choices and the documentation are derived from it. Every setting is
in physical units (seconds, m/s, m/s^2), never in samples: the engine converts to
samples at the log's own rate, so one settings file serves a 10 Hz and a 1000 Hz log.
The names are words, not the paper's symbols; each field's doc names the symbol.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from enum import IntEnum
from typing import Any, Literal

from slipslide.codes import Acceptance, End, Interpolation, Method, ObserverStart, Onset
from slipslide.errors import InputError

OnsetName = Literal["crossing", "search-back"]
EndName = Literal["crossing", "last-excursion"]
AcceptanceName = Literal["mean", "edges"]
InterpolationName = Literal["linear", "hermite"]
MethodName = Literal["paper", "truncation", "raw"]
ObserverStartName = Literal["rest", "steady", "moving", "auto"]

#: Where a setting acts: in both the batch and the streaming runs, or in batch only.
BOTH = "batch and streaming"
BATCH = "batch only"

#: Named starting points for :class:`Settings` (``Settings.preset``, the ``preset`` key of
#: a ``[settings]`` table, ``slipslide compensate --preset``). ``"paper"`` is the defaults:
#: ALGORITHM.md's readings of the paper. ``"recommended"`` takes the two variants that
#: remove the most slip/slide error in ``benchmarks/accuracy.py`` while no axle-run's max
#: error grew by more than 0.25 m when chosen (docs/accuracy.md; since Step 5's
#: quantisation guard one long-haul axle-run grows by 0.35 m): the searched-back onset
#: and the Hermite candidate. ``quantisation_sigmas`` is not in it (docs/accuracy-rates.md:
#: safer on the main simulator at 10-50 Hz, but a railsim tram run made 28 m worse).
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "recommended": {"onset": "search-back", "interpolation": "hermite"},
}

#: Settings renamed when they became physical units: old name -> (new name, hint).
RENAMED = {
    "window_samples": ("window_s", "seconds: window_samples / sample_rate_hz"),
    "end_guard_samples": ("end_guard_s", "seconds: end_guard_samples / sample_rate_hz"),
    "end_average_samples": ("end_average_s", "seconds: end_average_samples / sample_rate_hz"),
}


def setting(
    default: Any,
    *,
    doc: str,
    unit: str = "",
    minimum: float | None = None,
    maximum: float | None = None,
    above: float | None = None,
    below: float | None = None,
    finite: bool = True,
    choices: type[IntEnum] | None = None,
    text: bool = False,
    scope: str = BOTH,
) -> Any:
    """A :class:`Settings` field with its unit, range and documentation.

    ``minimum``/``maximum`` are inclusive, ``above``/``below`` exclusive; ``finite=False`` allows
    ``inf`` (a guard switched off); ``choices`` names the :mod:`slipslide.codes` enum
    whose labels the value must be one of; ``text`` marks a free string.
    """
    metadata = {
        "doc": doc,
        "unit": unit,
        "minimum": minimum,
        "maximum": maximum,
        "above": above,
        "below": below,
        "finite": finite,
        "choices": choices,
        "text": text,
        "scope": scope,
    }
    return field(default=default, metadata=metadata)


@dataclass(frozen=True, kw_only=True)
class Settings:
    """Parameters of the observer, detector, compensator and baseline.

    Every field, its unit, its range and its meaning: :meth:`describe` (and the README's
    settings table). Invalid values raise :class:`~slipslide.InputError` naming the field.

    Examples
    --------
    >>> Settings(window_s=3.0).window_s
    3.0
    >>> Settings(window_s=0)
    Traceback (most recent call last):
    ...
    slipslide.errors.InputError: field 'window_s': must be > 0, got 0
    """

    # -- the observer (§3) -------------------------------------------------------------
    jerk_rate_std_mps4: float = setting(
        1.0,
        unit="m/s^4",
        above=0.0,
        doc="``sigma_u``, standard deviation of the derivative of jerk driving the observer "
        "model (§3, paper III-B). The one tuning knob of the observer (the paper's final-stop "
        "procedure for it made the recommended preset worse: README, Settings).",
    )
    observer_start: ObserverStartName = setting(
        "auto",
        choices=ObserverStart,
        doc="``auto`` (default): ``moving`` when the first second of counts advances by more "
        "than 3 pulses and its fitted speed at sample 0 is more than half its mean speed, "
        "else ``rest`` (no setting needed for a log that starts while the train moves; a "
        "streaming unit buffers that first second). ``rest``: the paper's time-varying "
        "filter from ``x(0) = [y(0), v0, 0, 0], P(0) = 0``, switching to the steady-state "
        "gain once converged. ``steady``: the DARE gain from sample 0. ``moving``: the DARE "
        "gain from sample 0 and ``[x, v, a](0)`` the least-squares parabola through the "
        "first second of distances (:mod:`slipslide.observer.start`).",
    )
    initial_speed_mps: float = setting(
        0.0,
        unit="m/s",
        minimum=0.0,
        doc="``v0`` of the ``rest`` and ``steady`` starts (and of ``auto`` when the first "
        "second shows no motion); default 0: at rest, as the paper.",
    )
    # -- detection and compensation (§4), batch and streaming ---------------------------
    window_s: float = setting(
        5.0,
        unit="s",
        above=0.0,
        doc="``N T``, length of the rolling standard deviation of acceleration (§4 step 2; "
        "paper: 300-700 samples at 100 Hz, 3-7 s). At least 2 samples at the log's rate.",
    )
    min_speed_mps: float = setting(
        1.0,
        unit="m/s",
        minimum=0.0,
        doc="No interval opens while the observed speed is below this (not in the paper): "
        "below about 1-2.5 m/s consecutive samples often hold the same count and the "
        "staircase looks like slip to the deviation test (paper III-B); 0 disables.",
    )
    start_threshold_mps2: float = setting(
        0.08,
        unit="m/s^2",
        above=0.0,
        doc="``eps1``: an interval opens when the deviation rises above it.",
    )
    end_threshold_mps2: float = setting(
        0.05,
        unit="m/s^2",
        above=0.0,
        doc="``eps2 <= eps1``: an open interval closes when the deviation falls below it.",
    )
    onset: OnsetName = setting(
        "crossing",
        choices=Onset,
        doc="Start index ``k1``: the sample before the crossing (paper), or ``search-back``: "
        "the first sample of the window whose acceleration left the quiet band (widened by "
        "half the range of the opening samples, the observer's quantisation ripple) around "
        "the window's opening acceleration, then back over its rising edge to the last "
        "sample within a quarter band of that baseline.",
    )
    end: EndName = setting(
        "crossing",
        choices=End,
        doc="End index ``k2``: the crossing sample (paper), or ``last-excursion``: the last "
        "excursion out of the quiet band plus ``end_guard_s``.",
    )
    quiet_band_mps2: float = setting(
        0.12,
        unit="m/s^2",
        above=0.0,
        doc="Half-width of the band of accelerations a vehicle reaches without slipping (the "
        "paper's figure 3 bound). Used by the ``search-back`` and ``last-excursion`` "
        "variants to tell an excursion from the vehicle's own acceleration.",
    )
    end_guard_s: float = setting(
        0.5,
        unit="s",
        minimum=0.0,
        doc="Time kept after the last excursion by the ``last-excursion`` end variant.",
    )
    acceptance: AcceptanceName = setting(
        "mean",
        choices=Acceptance,
        doc="Step 5 reference acceleration: the mean over the interval (Proposition 1, "
        "paper) or ``edges``: the mean of the accelerations at its two ends (paper III-C-2).",
    )
    interpolation: InterpolationName = setting(
        "linear",
        choices=Interpolation,
        doc="Step 6 candidate speed: the paper's straight line between ``v(k1)`` and "
        "``v(k2)``, or ``hermite``: the cubic curve that also matches the mean end "
        "accelerations, for intervals over which the vehicle's acceleration changes.",
    )
    acceptance_tolerance_mps2: float = setting(
        0.02,
        unit="m/s^2",
        minimum=0.0,
        doc="``eps3_0``, constant part of the Step 5 tolerance.",
    )
    acceptance_tolerance_growth_mps3: float = setting(
        0.001,
        unit="m/s^3",
        minimum=0.0,
        doc="``eps3_1``, growth of the tolerance with the interval's duration.",
    )
    max_correction_mps: float = setting(
        math.inf,
        unit="m/s",
        above=0.0,
        finite=False,
        doc="Guard added to Step 5 (not in the paper): refuse an interval whose mean speed "
        "correction ``|mean(vc - v)|`` exceeds this. ``inf`` disables it.",
    )
    endpoint_tolerance_mps2: float = setting(
        0.08,
        unit="m/s^2",
        above=0.0,
        finite=False,
        doc="Guard added to Step 5: refuse an interval unless every acceleration over the "
        "``end_average_s`` up to ``k1`` and up to ``k2`` lies within this (plus the "
        "tolerance growth times the duration) of the candidate slope, i.e. unless both ends "
        "look nominal as Assumption A1 requires. ``inf`` disables it.",
    )
    max_chord_error_m: float = setting(
        0.25,
        unit="m",
        above=0.0,
        finite=False,
        doc="Guard added to Step 5: refuse an interval when the end accelerations differ so "
        "much that a straight line would misplace the distance by more than this, "
        "estimated as ``|a2 - a1| D^2 / 12`` for duration ``D``. Not applied to the "
        "``hermite`` candidate, which follows the end accelerations. ``inf`` disables it.",
    )
    quantisation_sigmas: float = setting(
        0.0,
        minimum=0.0,
        doc="Not in the paper (issue 12, docs/accuracy-rates.md; in no preset): 0 off; ``z > 0`` "
        "makes Steps 3-5 count the quantisation noise the observer itself predicts at the "
        "log's rate and pulse distance (a white counter error of ``(c/P)^2 / 12`` through "
        "its steady gain: ``slipslide.observer.model.quantisation_noise``; no per-rate "
        "constant). An interval opens when the squared deviation exceeds that noise's "
        "expected square plus ``z`` of its standard deviations by more than ``eps1^2`` and "
        "closes when it does by less than ``eps2^2``; and the **noise guard** refuses a "
        "correction no larger than the standard deviation of what the noise of the "
        "candidate's end speeds and end accelerations alone makes of the distance. Off for "
        "a speed channel (no pulse).",
    )
    end_average_s: float = setting(
        0.5,
        unit="s",
        above=0.0,
        doc="Time averaged (up to ``k1`` and up to ``k2``) for the guards' end accelerations "
        "and the ``hermite`` candidate's end slopes (at least one sample).",
    )
    max_interval_s: float = setting(
        60.0,
        unit="s",
        above=0.0,
        finite=False,
        doc="Guard added to Step 5: refuse intervals longer than this. The candidate assumes "
        "the train's own acceleration is constant (line) or changes smoothly (Hermite) over "
        "the interval; the endpoint and chord guards check that at the ends, this limit "
        "bounds what neither can see, a change inside. ``inf`` disables it.",
    )
    method: MethodName = setting(
        "paper",
        choices=Method,
        doc="``paper``: detection and interpolation (§4). ``truncation`` (batch only): the "
        "§5 baseline that the paper shows to diverge. ``raw``: the observer alone.",
    )
    max_speed_mps: float = setting(
        70.0,
        unit="m/s",
        above=0.0,
        doc="``v_max``: a counter step beyond ``v_max T P / c`` pulses (plus one) is a glitch "
        "(§1).",
    )
    # -- batch only ---------------------------------------------------------------------
    reference_axle: str = setting(
        "",
        text=True,
        scope=BATCH,
        doc="Name of another axle of the same log whose speed may replace an interval that "
        "Step 5 and its guards refused (beyond the paper: ALGORITHM.md §4, last note). "
        "Empty (default): off. See :func:`slipslide.compensator.reference.apply_reference`.",
    )
    reference_tolerance_mps: float = setting(
        0.05,
        unit="m/s",
        above=0.0,
        scope=BATCH,
        doc="How closely the two axles' speeds must agree at ``k1`` and ``k2``.",
    )
    max_accel_mps2: float = setting(
        0.5,
        unit="m/s^2",
        above=0.0,
        scope=BATCH,
        doc="``a_max > 0`` of the truncation baseline (§5).",
    )
    max_decel_mps2: float = setting(
        -0.8,
        unit="m/s^2",
        below=0.0,
        scope=BATCH,
        doc="``a_min < 0`` of the truncation baseline (§5).",
    )
    max_gap_s: float = setting(
        1.0,
        unit="s",
        minimum=0.0,
        finite=False,
        scope=BATCH,
        doc="Longest gap in a log's time column that is bridged by filling the counter "
        "(:func:`slipslide.counter.gap_fill`); a longer gap splits the log there.",
    )

    def __post_init__(self) -> None:
        check_fields(self)
        if self.end_threshold_mps2 > self.start_threshold_mps2:
            raise InputError(
                f"must be <= start_threshold_mps2 ({self.start_threshold_mps2}), "
                f"got {self.end_threshold_mps2}",
                field="end_threshold_mps2",
            )

    @classmethod
    def choices(cls, name: str) -> tuple[str, ...]:
        """The allowed values of a choice setting (the command line's ``choices``).

        Examples
        --------
        >>> Settings.choices("method")
        ('paper', 'truncation', 'raw')
        """
        enum = _FIELDS[name].metadata["choices"]
        return tuple(enum.labels())

    @classmethod
    def describe(cls) -> list[dict[str, Any]]:
        """Every field: name, default, unit, range, choices, scope and documentation."""
        return describe_fields(cls)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], *, file: str | None = None) -> Settings:
        """Settings from a ``[settings]`` table; unknown keys are errors, not ignored.

        Examples
        --------
        >>> Settings.from_mapping({"window_s": 4}).window_s
        4.0
        """
        for key in mapping:
            if key in RENAMED:
                new, hint = RENAMED[key]
                raise InputError(f"renamed to {new} ({hint})", file=file, field=f"settings.{key}")
            if key not in _FIELDS and key != "preset":
                raise InputError(
                    f"unknown setting of the paper's per-axle method (known: "
                    f"{', '.join(sorted([*_FIELDS, 'preset']))}; the fusion's settings go in a "
                    "[fusion] table)",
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
                _is_number_field(_FIELDS[key])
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

    def samples(self, name: str, sample_rate_hz: float, *, least: int = 0) -> int:
        """A duration setting in samples at ``sample_rate_hz`` (rounded), at least ``least``.

        Examples
        --------
        >>> Settings().samples("window_s", 100.0), Settings().samples("window_s", 10.0)
        (500, 50)
        """
        n = round(getattr(self, name) * sample_rate_hz)
        if n < least:
            raise InputError(
                f"{getattr(self, name):g} s is {n} sample(s) at {sample_rate_hz:g} Hz; at least "
                f"{least} needed",
                field=name,
            )
        return n


_FIELDS = {f.name: f for f in fields(Settings)}


def _is_number_field(f: Any) -> bool:
    return not (f.metadata["choices"] or f.metadata["text"])


def check_fields(obj: Any, *, numbers_as_float: bool = False, prefix: str = "") -> None:
    """Validate every field of a dataclass declared with :func:`setting` (``Settings``,
    ``FusionSettings``, ``Vehicle``; other fields are skipped); ``numbers_as_float`` stores
    an integral number as a float; ``prefix`` goes before the field's name in errors."""
    for f in fields(obj):
        if "scope" not in f.metadata:
            continue
        value = getattr(obj, f.name)
        _check(prefix + f.name, value, f.metadata)
        if numbers_as_float and _is_number_field(f) and not isinstance(value, float):
            object.__setattr__(obj, f.name, float(value))


def describe_fields(cls: Any) -> list[dict[str, Any]]:
    """Every field of a :func:`setting` dataclass: name, default, unit, range, choices,
    scope and documentation."""
    rows = []
    for f in fields(cls):
        m = f.metadata
        rows.append(
            {
                "name": f.name,
                "default": f.default,
                "unit": m["unit"],
                "range": _range_text(m),
                "choices": tuple(m["choices"].labels()) if m["choices"] else (),
                "scope": m["scope"],
                "doc": m["doc"],
            }
        )
    return rows


def _check(name: str, value: Any, m: Mapping[str, Any]) -> None:
    """Validate one value against its field's metadata."""
    if m["choices"] is not None:
        labels = m["choices"].labels()
        if value not in labels:
            options = ", ".join(repr(c) for c in labels)
            raise InputError(f"must be one of {options}, got {value!r}", field=name)
        return
    if m["text"]:
        if not isinstance(value, str):
            raise InputError(f"must be text, got {value!r}", field=name)
        return
    if isinstance(value, bool) or not isinstance(value, int | float) or value != value:
        raise InputError(f"must be a number, got {value!r}", field=name)
    if m["above"] is not None and not value > m["above"]:
        raise InputError(f"must be > {m['above']:g}, got {value}", field=name)
    if m["below"] is not None and not value < m["below"]:
        raise InputError(f"must be < {m['below']:g}, got {value}", field=name)
    if m["minimum"] is not None and not value >= m["minimum"]:
        raise InputError(f"must be >= {m['minimum']:g}, got {value}", field=name)
    if m["maximum"] is not None and not value <= m["maximum"]:
        raise InputError(f"must be <= {m['maximum']:g}, got {value}", field=name)
    if m["finite"] and not math.isfinite(value):
        raise InputError(f"must be finite, got {value}", field=name)


def _range_text(m: Mapping[str, Any]) -> str:
    parts = []
    if m["above"] is not None:
        parts.append(f"> {m['above']:g}")
    if m["below"] is not None:
        parts.append(f"< {m['below']:g}")
    if m["minimum"] is not None:
        parts.append(f">= {m['minimum']:g}")
    if m["maximum"] is not None:
        parts.append(f"<= {m['maximum']:g}")
    if not m["choices"] and not m["text"] and not m["finite"]:
        parts.append("inf allowed")
    return ", ".join(parts)


def _preset(name: Any) -> dict[str, Any]:
    if not isinstance(name, str) or name not in PRESETS:
        options = ", ".join(repr(p) for p in PRESETS)
        raise InputError(f"must be one of {options}, got {name!r}", field="preset")
    return PRESETS[name]


def _attributes_section() -> str:
    lines = ["    Attributes", "    ----------"]
    for row in Settings.describe():
        unit = f", {row['unit']}" if row["unit"] else ""
        kind = " | ".join(repr(c) for c in row["choices"]) if row["choices"] else ""
        head = f"    {row['name']} : {kind or 'float'}{unit}"
        lines.append(head + (f" ({row['range']})" if row["range"] else ""))
        lines.append(f"        {row['doc']} Default {row['default']!r}; {row['scope']}.")
    return "\n".join(lines) + "\n\n"


if Settings.__doc__:  # not under python -OO
    Settings.__doc__ = Settings.__doc__.replace(
        "    Examples\n", _attributes_section() + "    Examples\n"
    )
