"""``slipslide evaluate``: the fused train distance and every method against a truth.

:func:`method_settings` is the one registry of the methods compared (the evaluation,
``reproduce`` and ``benchmarks/accuracy.py`` all take theirs from it).

The truth is a user's ``time_s, distance_m`` or a simulated run's
(:mod:`slipslide.evaluation.truth`), interpolated onto the log's samples. For the fused
train distance (the default method) it reports the max and final absolute error, the
share of samples whose bounds hold the truth and the ETCS SUBSET-041 check (``5 m +
5 %`` at every sample, ALGORITHM.md section 7). For each axle and each method (raw
observer, truncation baseline, the paper's default, each variant, the fusion's per-axle
distance) the max and final absolute error of the compensated and of the raw distance,
the ETCS check and, when the truth has the wheel speeds and the true intervals (the
simulator's), the slip/slide share removed (creep separated) and the detection
precision/recall with onset/offset errors.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from slipslide.errors import InputError
from slipslide.evaluation.metrics import (
    Detection,
    creep_error,
    detection_scores,
    share_removed,
    within_etcs,
)
from slipslide.evaluation.truth import Aligned, Truth, align, read_truth
from slipslide.result import AxleResult
from slipslide.settings import PRESETS, Settings


def method_settings(
    base: Settings | None = None, reference_axle: str | None = None
) -> dict[str, Settings]:
    """The methods compared: raw, truncation, the paper's default and each variant.

    With ``reference_axle`` (an unpowered axle of the log), also the recommended preset
    with that axle as the reference for refused intervals.
    """
    b = Settings() if base is None else base
    methods = {
        "raw": b.replace(method="raw"),
        "truncation": b.replace(method="truncation"),
        "paper": b,
        "search-back": b.replace(onset="search-back"),
        "last-excursion": b.replace(end="last-excursion"),
        "edges": b.replace(acceptance="edges"),
        "search-back+last-excursion": b.replace(onset="search-back", end="last-excursion"),
        "search-back+hermite": b.replace(**PRESETS["recommended"]),
    }
    if reference_axle:
        methods["search-back+hermite+reference"] = methods["search-back+hermite"].replace(
            reference_axle=reference_axle
        )
    return methods


def reference_candidate(axles: dict[str, Any]) -> str | None:
    """The first axle marked ``powered = false``: the natural reference, if any."""
    return next((n for n, a in axles.items() if a.powered is False), None)


@dataclass(frozen=True, kw_only=True)
class AxleScore:
    """Scores of one axle under one method (distances from the first scored sample).

    ``slip_*`` and ``share_*`` are nan when the truth cannot separate creep from
    slip/slide for this axle (:meth:`Truth.can_separate_creep`); ``detection`` is None
    without true intervals.
    """

    axle: str
    method: str
    max_error_m: float
    final_error_m: float
    raw_max_error_m: float
    raw_final_error_m: float
    slip_error_raw_final_m: float
    slip_error_final_m: float
    slip_error_raw_max_m: float
    slip_error_max_m: float
    share_final: float
    share_max: float
    worse_max_m: float
    within_etcs: bool
    detection: Detection | None

    def as_dict(self) -> dict[str, Any]:
        """The scores as strict-JSON values (nan is None)."""
        return json_safe(asdict(self))


@dataclass(frozen=True, kw_only=True)
class TrainScore:
    """The fused train distance (``train_distance_m``) against the truth.

    Attributes
    ----------
    distance_m, true_distance_m : float
        Estimated and true distance over the scored samples, m.
    max_error_m, final_error_m : float
        ``max_k |D(k) - d_true(k)|`` and ``|D(end) - d_true(end)|``, m.
    bounds_share : float
        Share of the scored samples with ``lo(k) <= d_true(k) <= hi(k)``.
    bounds_worst_miss_m : float
        How far the truth lies outside the bounds at worst, m (0 when always inside).
    within_etcs : bool
        ``|D(k) - d_true(k)| <= 5 m + 5 %`` of the true distance at every scored sample.
    """

    method: str
    distance_m: float
    true_distance_m: float
    max_error_m: float
    final_error_m: float
    bounds_share: float
    bounds_worst_miss_m: float
    within_etcs: bool

    def as_dict(self) -> dict[str, Any]:
        """The scores as strict-JSON values (nan is None)."""
        return json_safe(asdict(self))


@dataclass(frozen=True, kw_only=True)
class Evaluation:
    """What ``slipslide evaluate`` reports: the train, every axle under every method.

    Attributes
    ----------
    train : TrainScore
    axles : list of AxleScore
    scored_samples, log_samples : int
        The log's samples inside the truth's time span, and all of them.
    scored_from_s, scored_to_s : float
        The first and last scored sample's time, s.
    not_scored : tuple of str
        What the truth could not score, one sentence each (nothing is made up).
    warnings : tuple of str
        What reading the log repaired or split, and what the fusion left out (an
        accelerometer that reads against the axles), one line each, as ``compensate``
        prints them.
    """

    train: TrainScore
    axles: list[AxleScore]
    scored_samples: int
    log_samples: int
    scored_from_s: float
    scored_to_s: float
    not_scored: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """The whole evaluation as strict JSON values (no nan or infinity)."""
        return json_safe(
            {
                "scored_samples": self.scored_samples,
                "log_samples": self.log_samples,
                "scored_from_s": self.scored_from_s,
                "scored_to_s": self.scored_to_s,
                "not_scored": list(self.not_scored),
                "warnings": list(self.warnings),
                "train": self.train.as_dict(),
                "axles": [s.as_dict() for s in self.axles],
            }
        )


def json_safe(value: Any) -> Any:
    """``value`` with every nan or infinite float replaced by None, at any depth.

    Examples
    --------
    >>> json_safe({"a": float("nan"), "b": [1.0, float("inf")], "c": "x"})
    {'a': None, 'b': [1.0, None], 'c': 'x'}
    """
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def _at_sample(x: float) -> float:
    """A time or time difference as the sample it is (``51.160000000000004`` is 51.16)."""
    return x if math.isnan(x) else round(x, 9)


def score_axle(
    result: AxleResult, truth: Truth, axle: str, method: str, on: Aligned | None = None
) -> AxleScore:
    """Score one compensated axle against the truth (on the log's samples it covers)."""
    on = align(truth, result.time_s) if on is None else on
    sl = slice(on.start, on.stop)
    t = result.time_s[sl]
    d_true = on.distance_m
    d = result.distance_m[sl] - result.distance_m[on.start]
    d_raw = result.distance_raw_m[sl] - result.distance_raw_m[on.start]
    total = d - d_true
    total_raw = d_raw - d_true
    nan = float("nan")
    slip = {"raw_final": nan, "final": nan, "raw_max": nan, "max": nan}
    if truth.can_separate_creep(axle):
        assert truth.speed_mps is not None
        v_true = np.interp(t, truth.time_s, truth.speed_mps)
        u = np.interp(t, truth.time_s, truth.wheel_speed_mps[axle])
        true_spans = [] if truth.intervals is None else truth.intervals.get(axle, [])
        creep = creep_error(t, u, v_true, true_spans)
        e_raw = total_raw - creep
        e = total - creep
        slip = {
            "raw_final": float(e_raw[-1]),
            "final": float(e[-1]),
            "raw_max": float(np.max(np.abs(e_raw))),
            "max": float(np.max(np.abs(e))),
        }
    detection = None
    if truth.intervals is not None:
        found = [(ev.start_s, ev.end_s) for ev in result.events]
        d0 = detection_scores(found, truth.intervals.get(axle, []))
        detection = dataclasses.replace(
            d0,
            onset_error_s=_at_sample(d0.onset_error_s),
            offset_error_s=_at_sample(d0.offset_error_s),
        )
    return AxleScore(
        axle=axle,
        method=method,
        max_error_m=float(np.max(np.abs(total))),
        final_error_m=float(abs(total[-1])),
        raw_max_error_m=float(np.max(np.abs(total_raw))),
        raw_final_error_m=float(abs(total_raw[-1])),
        slip_error_raw_final_m=slip["raw_final"],
        slip_error_final_m=slip["final"],
        slip_error_raw_max_m=slip["raw_max"],
        slip_error_max_m=slip["max"],
        share_final=share_removed(slip["raw_final"], slip["final"]),
        share_max=share_removed(slip["raw_max"], slip["max"]),
        worse_max_m=float(np.max(np.abs(total)) - np.max(np.abs(total_raw))),
        within_etcs=within_etcs(total, d_true),
        detection=detection,
    )


def score_train(fused: Any, on: Aligned, method: str = "fusion") -> TrainScore:
    """Score a fused result's train distance and its bounds against the aligned truth."""
    sl = slice(on.start, on.stop)
    origin = float(fused.distance_m[on.start])
    d = fused.distance_m[sl] - origin
    lo = fused.distance_lo_m[sl] - origin
    hi = fused.distance_hi_m[sl] - origin
    d_true = on.distance_m
    err = d - d_true
    miss = np.maximum(lo - d_true, d_true - hi)
    return TrainScore(
        method=method,
        distance_m=float(d[-1]),
        true_distance_m=float(d_true[-1]),
        max_error_m=float(np.max(np.abs(err))),
        final_error_m=float(abs(err[-1])),
        bounds_share=float(np.mean(miss <= 0.0)),
        bounds_worst_miss_m=float(max(0.0, np.max(miss))),
        within_etcs=within_etcs(err, d_true),
    )


def evaluate_counters(
    counters: dict[str, NDArray[np.int64]],
    axles: dict[str, Any],
    sample_rate_hz: float,
    truth: Truth,
    methods: dict[str, Settings] | None = None,
    start_time_s: float = 0.0,
) -> list[AxleScore]:
    """Compensate every axle with every method and score it (uniform counters)."""
    from slipslide.compensator.reference import apply_reference
    from slipslide.pipeline import compensate_axle

    methods = method_settings() if methods is None else methods
    by_method = {}
    for label, settings in methods.items():
        results = {
            name: compensate_axle(
                counters[name], axle, sample_rate_hz, settings, start_time_s=start_time_s
            )
            for name, axle in axles.items()
        }
        if settings.reference_axle:
            results = apply_reference(
                results, settings.reference_axle, settings.reference_tolerance_mps
            )
        by_method[label] = results
    first = next(iter(next(iter(by_method.values())).values()))
    on = align(truth, first.time_s)
    return [
        score_axle(by_method[label][name], truth, name, label, on)
        for name in axles
        for label in methods
    ]


def format_scores(scores: list[AxleScore]) -> str:
    """The per-axle table of ``slipslide evaluate`` ("-" where a score is not computed);
    columns are right-aligned and always one space apart, however wide a number is."""
    names = [
        "max err m", "final m", "raw max", "raw fin", "slip/slide m", "share", "worse m",
        "prec", "rec", "onset s", "offset s", "ETCS",
    ]  # fmt: skip
    widths = [9, 8, 8, 8, 12, 6, 8, 5, 5, 7, 8, 5]

    def row(axle: str, method: str, cells: list[str]) -> str:
        right = " ".join(c.rjust(w) for c, w in zip(cells, widths, strict=True))
        return f"{axle:<7}{method:<31}{right}"

    head = row("axle", "method", names)
    lines = [head, "-" * len(head)]

    def f(x: float, spec: str = ".2f") -> str:
        return "-" if math.isnan(x) else format(x, spec)

    nan = float("nan")
    for s in scores:
        d = s.detection
        prec, rec, onset, offset = (
            (nan, nan, nan, nan)
            if d is None
            else (d.precision, d.recall, d.onset_error_s, d.offset_error_s)
        )
        share = "-" if math.isnan(s.share_final) else f"{s.share_final * 100:.0f}%"
        cells = [
            f(s.max_error_m), f(s.final_error_m), f(s.raw_max_error_m), f(s.raw_final_error_m),
            f(s.slip_error_final_m), share, f(s.worse_max_m), f(prec), f(rec), f(onset),
            f(offset), "yes" if s.within_etcs else "NO",
        ]  # fmt: skip
        lines.append(row(s.axle, s.method, cells))
    return "\n".join(lines)


def format_train(train: TrainScore) -> str:
    """One line on the fused train distance."""
    return (
        f"train ({train.method}, the default method): {train.distance_m:.2f} m against "
        f"{train.true_distance_m:.2f} m true; max |error| {train.max_error_m:.2f} m, final "
        f"{train.final_error_m:.2f} m; the bounds hold the truth at "
        f"{train.bounds_share * 100:.1f} % of the samples (worst miss "
        f"{train.bounds_worst_miss_m:.2f} m); ETCS 5 m + 5 %: "
        + ("yes" if train.within_etcs else "NO")
    )


def format_evaluation(ev: Evaluation) -> str:
    """What ``slipslide evaluate`` prints: the train, the table, what was not scored."""
    lines = [format_train(ev.train), "", format_scores(ev.axles), ""]
    lines.append(
        "max err / final: |error| of the compensated distance (raw: the axle's own), m; "
        "raw max / raw fin: the axle's uncompensated distance, which for the paper's "
        "methods is its observer's speed integrated (the raw row) and for the fusion its "
        "counted pulses; share: slip/slide error removed at the end (1 - |E_comp|/|E_raw|, creep "
        "separated); worse: max error minus the raw max error; ETCS: |error| <= 5 m + 5 % "
        "at every sample"
    )
    if ev.scored_samples < ev.log_samples:
        lines.append(
            f"scored {ev.scored_samples} of the log's {ev.log_samples} samples, "
            f"{ev.scored_from_s:g} .. {ev.scored_to_s:g} s (the truth's time span); distances "
            "from the first of them"
        )
    lines.extend(f"not scored: {line}" for line in ev.not_scored)
    return "\n".join(lines)


def evaluate_files(
    log_path: str | Path,
    axles_path: str | Path,
    truth_path: str | Path,
    events_path: str | Path | None = None,
) -> Evaluation:
    """Score the fused train distance and every axle under every method against a truth.

    The axles file's settings are the base of every per-axle method of
    :func:`method_settings` (each run segment by segment, as ``slipslide compensate``
    does); an unpowered axle, when the file marks one, is also tried as the reference
    axle. The fused odometry (the default method) is scored as the train and per axle
    (method ``fusion``). The truth needs only ``time_s`` and ``distance_m``
    (:func:`~slipslide.evaluation.truth.read_truth`).
    """
    from slipslide.pipeline import fuse_log, read_inputs

    inputs = read_inputs(log_path, axles_path, method="paper")
    config, log = inputs.config, inputs.log
    names = list(config.axles)
    truth = read_truth(truth_path, events_path, names)
    on = align(truth, log.time_s)
    methods = method_settings(inputs.settings, reference_candidate(config.axles))
    scores = []
    by_method = {label: _compensate(inputs, settings) for label, settings in methods.items()}
    fused_lines: list[str] = []
    fused = fuse_log(inputs, warn=fused_lines.append)
    for name in names:
        for label in methods:
            scores.append(score_axle(by_method[label][name], truth, name, label, on))
        view = cast("AxleResult", _FusedAxle(fused, name, log.time_s))  # what score_axle reads
        scores.append(score_axle(view, truth, name, "fusion", on))
    return Evaluation(
        train=score_train(fused, on),
        axles=scores,
        scored_samples=on.stop - on.start,
        log_samples=on.samples,
        scored_from_s=float(log.time_s[on.start]),
        scored_to_s=float(log.time_s[on.stop - 1]),
        not_scored=tuple(truth.missing(names)),
        warnings=tuple(inputs.warnings) + tuple(f"{log_path}: {w}" for w in fused_lines),
    )


def _compensate(inputs: Any, settings: Settings) -> dict[str, AxleResult]:
    """Every axle of a read log under ``settings``, as ``slipslide compensate`` runs it."""
    from slipslide.compensator.reference import apply_reference
    from slipslide.pipeline import compensate_logged_axle

    log = inputs.log
    results = {}
    for name, axle in inputs.config.axles.items():
        try:
            results[name] = compensate_logged_axle(log, name, axle, settings)
        except InputError as exc:
            row = log.row_of(exc.row - 1) if exc.row is not None else None
            raise InputError(exc.message, file=inputs.log_path, row=row, field=name) from None
    if settings.reference_axle:
        results = apply_reference(
            results, settings.reference_axle, settings.reference_tolerance_mps
        )
    return results


@dataclass(frozen=True)
class _FusedAxle:
    """One axle of a fused result, seen as :func:`score_axle` reads a result."""

    fused: Any
    name: str
    time_s: Any

    @property
    def distance_m(self) -> Any:
        return self.fused.axle_distance_m[self.name]

    @property
    def distance_raw_m(self) -> Any:
        return self.fused.axle_distance_raw_m[self.name]

    @property
    def events(self) -> list[Any]:
        t = self.time_s
        return [
            _Span(float(t[iv.start]), float(t[iv.end]))
            for iv in self.fused.intervals
            if iv.axle == self.name
        ]


@dataclass(frozen=True)
class _Span:
    start_s: float
    end_s: float
