"""``slipslide evaluate``: every method against a simulated run's ground truth.

:func:`method_settings` is the one registry of the methods compared (the evaluation,
``reproduce`` and ``benchmarks/accuracy.py`` all take theirs from it).

For each axle and each method (raw observer, truncation baseline, the paper's default,
each variant) it reports the max and final absolute distance error, the slip/slide
share removed (ALGORITHM.md section 7, creep separated with the truth's wheel speed),
the detection precision/recall with onset/offset errors, and whether the error stays
inside the ETCS SUBSET-041 allowance at every sample.
"""

from __future__ import annotations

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
class Truth:
    """Ground truth on the log's time grid."""

    time_s: NDArray[np.float64]
    distance_m: NDArray[np.float64]
    speed_mps: NDArray[np.float64]
    wheel_speed_mps: dict[str, NDArray[np.float64]]
    intervals: dict[str, list[tuple[float, float]]]


@dataclass(frozen=True, kw_only=True)
class AxleScore:
    """Scores of one axle under one method."""

    axle: str
    method: str
    max_error_m: float
    final_error_m: float
    slip_error_raw_final_m: float
    slip_error_final_m: float
    slip_error_raw_max_m: float
    slip_error_max_m: float
    share_final: float
    share_max: float
    worse_max_m: float
    within_etcs: bool
    detection: Detection

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}


def score_axle(result: AxleResult, truth: Truth, axle: str, method: str) -> AxleScore:
    """Score one compensated axle against the truth."""
    t = result.time_s
    d_true = np.interp(t, truth.time_s, truth.distance_m)
    d_true = d_true - d_true[0]
    v_true = np.interp(t, truth.time_s, truth.speed_mps)
    u = np.interp(t, truth.time_s, truth.wheel_speed_mps[axle])
    true_intervals = truth.intervals.get(axle, [])
    creep = creep_error(t, u, v_true, true_intervals)
    total = result.distance_m - d_true
    e_raw = result.distance_raw_m - d_true - creep
    e = result.distance_m - d_true - creep
    found = [(ev.start_s, ev.end_s) for ev in result.events]
    return AxleScore(
        axle=axle,
        method=method,
        max_error_m=float(np.max(np.abs(total))),
        final_error_m=float(abs(total[-1])),
        slip_error_raw_final_m=float(e_raw[-1]),
        slip_error_final_m=float(e[-1]),
        slip_error_raw_max_m=float(np.max(np.abs(e_raw))),
        slip_error_max_m=float(np.max(np.abs(e))),
        share_final=share_removed(float(e_raw[-1]), float(e[-1])),
        share_max=share_removed(float(np.max(np.abs(e_raw))), float(np.max(np.abs(e)))),
        worse_max_m=float(np.max(np.abs(total)) - np.max(np.abs(result.distance_raw_m - d_true))),
        within_etcs=within_etcs(total, d_true),
        detection=detection_scores(found, true_intervals),
    )


def truth_from_simulation(run: Any) -> Truth:
    intervals: dict[str, list[tuple[float, float]]] = {}
    for e in run.events:
        intervals.setdefault(e.axle, []).append((e.start_s, e.end_s))
    return Truth(
        time_s=run.time_s,
        distance_m=run.distance_m,
        speed_mps=run.speed_mps,
        wheel_speed_mps=run.wheel_speed_mps,
        intervals=intervals,
    )


def read_truth(truth_path: str | Path, events_path: str | Path | None, axles: list[str]) -> Truth:
    """Read ``truth.csv`` (and ``events.csv``) written by ``slipslide simulate``."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    file = str(truth_path)
    if not Path(truth_path).exists():
        raise InputError("no such file", file=file)
    try:
        table = pacsv.read_csv(truth_path)
    except pa.ArrowException as exc:
        raise InputError(f"cannot read truth: {exc}", file=file) from None
    need = ["time_s", "distance_m", "speed_mps"] + [f"{a}_wheel_speed_mps" for a in axles]
    for name in need:
        if name not in table.column_names:
            raise InputError("missing column", file=file, field=name)
    col = {n: table.column(n).to_numpy().astype(np.float64) for n in need}
    intervals: dict[str, list[tuple[float, float]]] = {}
    if events_path is not None and Path(events_path).exists():
        ev = pacsv.read_csv(events_path)
        if ev.num_rows:
            for a, s, e in zip(
                ev.column("axle").to_pylist(),
                ev.column("start_s").to_pylist(),
                ev.column("end_s").to_pylist(),
                strict=True,
            ):
                intervals.setdefault(str(a), []).append((float(s), float(e)))
    return Truth(
        time_s=col["time_s"],
        distance_m=col["distance_m"],
        speed_mps=col["speed_mps"],
        wheel_speed_mps={a: col[f"{a}_wheel_speed_mps"] for a in axles},
        intervals=intervals,
    )


def evaluate_counters(
    counters: dict[str, NDArray[np.int64]],
    axles: dict[str, Any],
    sample_rate_hz: float,
    truth: Truth,
    methods: dict[str, Settings] | None = None,
    start_time_s: float = 0.0,
) -> list[AxleScore]:
    """Compensate every axle with every method and score it."""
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
    return [
        score_axle(by_method[label][name], truth, name, label)
        for name in axles
        for label in methods
    ]


def format_scores(scores: list[AxleScore]) -> str:
    head = (
        f"{'axle':<7}{'method':<27}{'max err m':>10}{'final m':>9}{'slip/slide m':>13}"
        f"{'share':>9}{'worse m':>9}{'prec':>6}{'rec':>6}{'onset s':>8}{'offset s':>9}{'ETCS':>6}"
    )
    lines = [head, "-" * len(head)]

    def f(x: float, spec: str) -> str:
        return "-" if math.isnan(x) else format(x, spec)

    for s in scores:
        d = s.detection
        lines.append(
            f"{s.axle:<7}{s.method:<27}{s.max_error_m:>10.2f}{s.final_error_m:>9.2f}"
            f"{s.slip_error_final_m:>13.2f}{f(s.share_final * 100, '.0f'):>8}%{s.worse_max_m:>9.2f}"
            f"{f(d.precision, '.2f'):>6}{f(d.recall, '.2f'):>6}{f(d.onset_error_s, '.2f'):>8}"
            f"{f(d.offset_error_s, '.2f'):>9}{'yes' if s.within_etcs else 'NO':>6}"
        )
    return "\n".join(lines)


def evaluate_files(
    log_path: str | Path,
    axles_path: str | Path,
    truth_path: str | Path,
    events_path: str | Path | None = None,
) -> list[AxleScore]:
    """Score every method of :func:`method_settings` on a log against its truth files.

    The axles file's settings are the base of every method; an unpowered axle, when the
    file marks one, is also tried as the reference axle.
    """
    from slipslide.pipeline import fuse_log, read_inputs

    inputs = read_inputs(log_path, axles_path, method="paper")
    config, log = inputs.config, inputs.log
    truth = read_truth(truth_path, events_path, list(config.axles))
    scores = evaluate_counters(
        log.counters,
        config.axles,
        log.sample_rate_hz,
        truth,
        method_settings(inputs.settings, reference_candidate(config.axles)),
        start_time_s=float(log.time_s[0]),
    )
    fused = fuse_log(inputs)
    for name in config.axles:
        view = cast("AxleResult", _FusedAxle(fused, name, log.time_s))  # what score_axle reads
        scores.append(score_axle(view, truth, name, "fusion"))
    return scores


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
