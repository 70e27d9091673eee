"""Integer codes shared by the settings, the compiled engine and the results.

Each option of :class:`~slipslide.Settings` that picks a variant of the algorithm
(ALGORITHM.md §3-5) is an :class:`IntEnum` whose members carry the setting's spelling
(``Onset.SEARCH_BACK.label == "search-back"``); the settings keep the spelling (what a TOML
file and the command line say), the engine gets the integer. :class:`Reason` says why
an interval was refused; callers compare with its members, never with text.

Standard library only: the command line's ``--help`` imports this.
"""

from __future__ import annotations

from enum import IntEnum


class _Labelled(IntEnum):
    """An IntEnum whose members are spelled ``lower-case-with-dashes`` in settings."""

    @property
    def label(self) -> str:
        return self.name.lower().replace("_", "-")

    @classmethod
    def labels(cls) -> tuple[str, ...]:
        """Every spelling, in code order (the choices of a setting)."""
        return tuple(m.label for m in cls)

    @classmethod
    def from_label(cls, label: str) -> _Labelled:
        """The member spelled ``label``.

        Examples
        --------
        >>> Onset.from_label("search-back")
        <Onset.SEARCH_BACK: 1>
        """
        for m in cls:
            if m.label == label:
                return m
        raise ValueError(f"{label!r} is not one of {cls.labels()}")


class Method(_Labelled):
    """What a run computes: the paper's method (§4), the truncation baseline (§5), or the
    observer alone (§3)."""

    PAPER = 0
    TRUNCATION = 1
    RAW = 2


class ObserverStart(_Labelled):
    """How the observer starts (§3): the paper's time-varying gain from rest, the DARE gain
    from sample 0, the DARE gain from the state fitted to the first second (moving), or
    (auto, the default) moving when the first second shows motion, else from rest
    (:mod:`slipslide.observer.start`)."""

    REST = 0
    STEADY = 1
    MOVING = 2
    AUTO = 3


class Onset(_Labelled):
    """Step 3 start index ``k1``: the sample before the crossing (paper) or searched back."""

    CROSSING = 0
    SEARCH_BACK = 1


class End(_Labelled):
    """Step 4 end index ``k2``: the crossing (paper) or the last excursion plus a guard."""

    CROSSING = 0
    LAST_EXCURSION = 1


class Acceptance(_Labelled):
    """Step 5 reference acceleration: the interval's mean (paper) or the two ends' mean."""

    MEAN = 0
    EDGES = 1


class Interpolation(_Labelled):
    """Step 6 candidate speed: the straight line (paper) or the cubic Hermite curve."""

    LINEAR = 0
    HERMITE = 1


class Reason(IntEnum):
    """Why an interval was decided as it was (``Event.reason``)."""

    ACCEPTED = 0
    INCONSISTENT = 1
    OPEN_AT_END = 2
    TOO_LONG = 3
    TOO_LARGE = 4
    ENDPOINTS = 5
    CHORD = 6
    BEYOND_LIMITS = 7
    STANDSTILL = 8
    QUANTISATION = 9
    NOISE = 10

    @property
    def text(self) -> str:
        """The explanation written to the events file (empty when accepted)."""
        return _REASON_TEXT[self]


_REASON_TEXT = {
    Reason.ACCEPTED: "",
    Reason.INCONSISTENT: "Step 5 consistency test failed: |slope - reference accel| >= tolerance",
    Reason.OPEN_AT_END: "still open at the end of the log: not compensated",
    Reason.TOO_LONG: "longer than max_interval_s",
    Reason.TOO_LARGE: "mean speed correction larger than max_correction_mps",
    Reason.ENDPOINTS: "endpoint guard: a(k1) or a(k2) differs from the candidate slope by more "
    "than endpoint_tolerance_mps2 + growth * duration (an end was not nominal)",
    Reason.CHORD: "chord guard: the end accelerations differ so much that a straight line "
    "would misplace the distance by more than max_chord_error_m",
    Reason.BEYOND_LIMITS: "size guard: the corrected distance lies outside what the vehicle's "
    "acceleration limits allow between v(k1) and v(k2) over the interval's duration",
    Reason.STANDSTILL: "standstill guard: both ends below min_speed_mps, the candidate would "
    "hold the train standing while the wheel rolled",
    Reason.QUANTISATION: "quantisation guard: the correction is within two pulse distances, "
    "what the counts' quantisation alone makes at the interval's two ends: nothing to correct",
    Reason.NOISE: "noise guard: the correction is within one standard deviation of what the "
    "observer's quantisation noise at the candidate's end speeds and accelerations alone "
    "makes of the distance (quantisation_sigmas > 0)",
}
