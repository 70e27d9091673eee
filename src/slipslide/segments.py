"""Compensate a log part by part and join the parts, the distance carried over the breaks.

:func:`slipslide.io.logs.read_log` splits a log after a gap longer than ``max_gap_s``
and at a counter reset or jump (:attr:`Log.segments`). Each part is compensated on its
own (the observer starts afresh, as after a power-up); the joined result continues the
distance from the end of the previous part:

* over a **gap**, the counter kept counting: when no wheel could have wrapped the
  counter in the gap (``gap * max_speed_mps`` below one counter range), the counter
  step across the gap is the distance travelled in it, exactly, and is added; otherwise
  the distance in the gap is unknown and not added (a warning says so);
* at a **reset** (of any axle: the log is split for all) an axle whose own step there is
  plausible has it added; the axle that reset loses that one step.

* for a **speed channel** (:mod:`slipslide.io.speeds`) the distance over a gap is
  estimated from the speeds at its ends (trapezoid rule) and added, with a warning; at a
  reset of another axle the step is one sample's integral of the speed.

Speed, acceleration and slip are the parts' own; the speed over a gap is unknown (there
are no samples in it), so a part after a break starts its observer as on a log that
starts while moving (:func:`part_settings`: ``observer_start = "moving"`` where the
settings say ``"rest"``; the default ``"auto"`` tells from the part's first second), not
from rest. Event indices and the spikes are shifted to the whole log's
samples, and event times are the logged times of their samples.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from slipslide.axle import Axle
from slipslide.counter import max_step_pulses, may_wrap
from slipslide.errors import InputError
from slipslide.io.logs import Log
from slipslide.result import ARRAY_FIELDS, AxleResult, Event
from slipslide.settings import Settings


def counter_step(before: int, after: int, axle: Axle) -> int:
    """The counter's step from ``before`` to ``after``, modulo its range (pulses)."""
    return int((int(after) - int(before)) % axle.counter_modulus)


def step_if_distance(
    step: int, kind: str, gap_s: float, axle: Axle, limit_pulses: int, max_speed_mps: float
) -> int | None:
    """``step`` (:func:`counter_step`) across a break of ``kind`` (``gap`` of ``gap_s``
    seconds, else a reset) when it is the distance travelled, else None: over a gap when
    no wheel at ``max_speed_mps`` could have wrapped the counter in it and the step is
    one it could turn in that time (``ceil(v_max gap_s / c) + 1`` pulses; a larger one
    is a reset or jump inside the gap), at a reset when the step is within
    ``limit_pulses`` (one sample at ``max_speed_mps``)."""
    if kind == "gap":
        reachable = step <= max_step_pulses(axle, 1.0 / gap_s, max_speed_mps)
        known = reachable and not may_wrap(gap_s * max_speed_mps, axle)
    else:
        known = step <= limit_pulses
    return step if known else None


def gap_steps(log: Log, name: str, axle: Axle) -> list[int | None]:
    """Each break's counter step modulo the counter's range over a gap, None at a reset
    (for :func:`fused_break`)."""
    values = log.counters[name]
    return [
        counter_step(values[s.start - 1], values[s.start], axle) if kind == "gap" else None
        for s, kind in zip(log.segments[1:], log.breaks, strict=True)
    ]


def gap_pulses(log: Log, name: str, axle: Axle, max_speed_mps: float) -> list[int | None]:
    """Counter step across each break when it is the distance travelled, else None
    (:func:`step_if_distance`)."""
    from slipslide.counter import max_step_pulses

    values = log.counters[name]
    limit = max_step_pulses(axle, log.sample_rate_hz, max_speed_mps)
    return [
        step_if_distance(
            counter_step(values[s.start - 1], values[s.start], axle),
            kind,
            float(log.time_s[s.start] - log.time_s[s.start - 1]),
            axle,
            limit,
            max_speed_mps,
        )
        for s, kind in zip(log.segments[1:], log.breaks, strict=True)
    ]


def fused_gap(
    axles: dict[str, Axle],
    pulses: dict[str, int | None],
    scales: dict[str, float],
    end_speeds_mps: tuple[float, float],
    dt_s: float,
) -> tuple[float, float]:
    """The train's distance over a break of a fused log and the spread of its estimates, m.

    The median of the counted steps across the break (``pulses``: :func:`gap_pulses`,
    None where the step is not the distance: an axle that reset, or a gap long enough
    to wrap its counter) of the free-rolling axles, else of every counter axle, each
    divided by its scale; with no counted step (every axle reset, or speed channels
    only) the train speeds at the break's two ends times ``dt_s``.
    """
    counted = {n: k for n, k in pulses.items() if k is not None and not axles[n].is_speed}
    use = [n for n in counted if axles[n].powered is False] or list(counted)
    steps = [counted[n] * axles[n].pulse_distance_m / scales[n] for n in use]
    if not steps:
        steps = [end_speeds_mps[0] * dt_s, end_speeds_mps[1] * dt_s]
    return float(np.median(steps)), float(np.ptp(steps))


def reachable_m(v0: float, v1: float, dt_s: float, a_max: float, d_max: float) -> float:
    """The longest distance a train can run in ``dt_s`` from speed ``v0`` to ``v1`` (m/s)
    within its limits ``a_max``, ``d_max`` (m/s^2): accelerate, then brake (m). An upper
    bound also where the two speeds cannot be joined in ``dt_s``."""
    v0, v1 = max(v0, 0.0), max(v1, 0.0)
    peak = max((dt_s + v0 / a_max + v1 / d_max) / (1.0 / a_max + 1.0 / d_max), v0, v1)
    t1, t2 = (peak - v0) / a_max, (peak - v1) / d_max
    return (v0 + peak) / 2 * t1 + peak * max(0.0, dt_s - t1 - t2) + (peak + v1) / 2 * t2


def least_m(v0: float, v1: float, dt_s: float, a_max: float, d_max: float) -> float:
    """The shortest distance a train can run in ``dt_s`` from speed ``v0`` to ``v1``
    (m/s) within its limits (m/s^2): brake, stand if it must, then accelerate (m). 0
    where the two speeds cannot be joined in ``dt_s`` (no bound then)."""
    v0, v1 = max(v0, 0.0), max(v1, 0.0)
    if abs(v1 - v0) > (a_max if v1 > v0 else d_max) * dt_s:
        return 0.0
    low = (v0 * a_max + v1 * d_max - a_max * d_max * dt_s) / (a_max + d_max)
    if low <= 0.0:
        return v0 * v0 / (2.0 * d_max) + v1 * v1 / (2.0 * a_max)
    t1, t2 = (v0 - low) / d_max, (v1 - low) / a_max
    return (v0 + low) / 2 * t1 + (v1 + low) / 2 * t2


def beyond_reach(
    step: int, axle: Axle, end_speeds_mps: tuple[float, float], dt_s: float,
    limits: tuple[float, float],
) -> bool:  # fmt: skip
    """Whether a counter ``step`` across a gap of ``dt_s`` is more than twice what the
    train can run in it from ``end_speeds_mps`` within its ``limits``
    (:func:`reachable_m`), or less than half the least it can run (:func:`least_m`),
    by more than a pulse: a counter reset inside the gap, not a distance (twice and
    half: those speeds are estimates at the parts' ends, some per cent off)."""
    v0, v1 = end_speeds_mps
    c = axle.pulse_distance_m
    most = reachable_m(v0, v1, dt_s, *limits)
    least = least_m(v0, v1, dt_s, *limits)
    return step > math.ceil(2.0 * most / c) + 1 or step < math.floor(least / (2.0 * c)) - 1


def break_width(carried_m: float, part_end_m: float, step_m: float) -> float:
    """The under- (or over-) reading width a part after a break carries, m.

    ``carried_m`` is what the previous part carried, ``part_end_m`` that part's own width
    at its last sample and ``step_m`` what the break adds (the spread of the distance
    estimates across it plus one pulse): the width never shrinks across a break.
    """
    return carried_m + float(part_end_m) + step_m


@dataclasses.dataclass(frozen=True, kw_only=True)
class FusedOffsets:
    """What a fused part's values are shifted by once joined to the parts before it, m.

    Attributes
    ----------
    distance_m : float
        The train distance's (its bounds take ``under_m`` below and ``over_m`` above).
    under_m, over_m : float
        The under- and over-reading widths the bounds carry (:func:`break_width`).
    axle_m, axle_raw_m : tuple of float
        Each axle's compensated and counted distance's, in the axles' order.
    """

    distance_m: float = 0.0
    under_m: float = 0.0
    over_m: float = 0.0
    axle_m: tuple[float, ...] = ()
    axle_raw_m: tuple[float, ...] = ()


@dataclasses.dataclass(frozen=True, kw_only=True)
class FusedEnd:
    """A fused part's own values (unshifted) at its last sample, m and m/s: what the
    break step (:func:`fused_break`) continues from."""

    distance_m: float
    under_m: float  # distance_m - the lower bound
    over_m: float  # the upper bound - distance_m
    speed_mps: float
    axle_m: tuple[float, ...]
    axle_raw_m: tuple[float, ...]


def fused_break(
    before: FusedOffsets,
    end: FusedEnd,
    axles: dict[str, Axle],
    pulses: dict[str, int | None],
    scales: dict[str, float],
    first_scales: Sequence[float],
    first_speed_mps: float,
    dt_s: float,
    *,
    gap_steps: dict[str, int] | None = None,
    limits: tuple[float, float] | None = None,
) -> FusedOffsets:
    """The offsets of the part after a break of a fused log: the one break step of the
    whole-log path (:func:`slipslide.pipeline.fuse_log`) and the chunked one.

    ``before``: the previous part's offsets; ``end``: its values at its last sample;
    ``pulses``: each counter axle's step across the break (:func:`gap_pulses`);
    ``scales``: the new part's; ``first_scales``: the first part's, in the axles' order
    (the axles' distances continue by the train's gap times them); ``first_speed_mps``:
    the new part's first train speed; ``dt_s``: the time across the break.
    ``gap_steps``: over a gap, each counter axle's step modulo its counter's range, and
    ``limits``: the vehicle's ``(max_accel, max_decel)``: a step beyond twice what the
    train can run in the gap from the speeds at its ends within those limits
    (:func:`reachable_m`, plus a pulse) is not counted (a counter reset inside the gap;
    twice, as those speeds are the fused ones at the parts' ends), and an axle whose step
    :func:`gap_pulses` could not take (a wrap possible at ``max_speed_mps``) has it
    counted when the train cannot have run a counter range in that reach and the step is
    within it.
    """
    if gap_steps and limits is not None:
        bound = reachable_m(end.speed_mps, first_speed_mps, dt_s, *limits)
        pulses = dict(pulses)
        for n, counted in gap_steps.items():
            a = axles[n]
            if beyond_reach(counted, a, (end.speed_mps, first_speed_mps), dt_s, limits):
                pulses[n] = None
            elif (
                pulses.get(n) is None
                and not may_wrap(bound, a)
                and counted <= math.ceil(bound / a.pulse_distance_m) + 1
            ):
                pulses[n] = counted
    gap, spread = fused_gap(axles, pulses, scales, (end.speed_mps, first_speed_mps), dt_s)
    distance = before.distance_m + end.distance_m + gap
    # the axles' offsets take the gap back from the train's
    gap = distance - before.distance_m - end.distance_m
    step = spread + max(a.pulse_distance_m for a in axles.values())
    return FusedOffsets(
        distance_m=distance,
        under_m=break_width(before.under_m, end.under_m, step),
        over_m=break_width(before.over_m, end.over_m, step),
        axle_m=tuple(
            o + z + gap * s for o, z, s in zip(before.axle_m, end.axle_m, first_scales, strict=True)
        ),
        axle_raw_m=tuple(
            o + r + gap * s
            for o, r, s in zip(before.axle_raw_m, end.axle_raw_m, first_scales, strict=True)
        ),
    )


def filled_widths(
    rows: NDArray[np.int64],
    T: float,
    a_max: float,
    d_max: float,
    distance: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """How far below and above the fused distance the true one may be inside the short
    gaps :func:`slipslide.io.logs.read_log` filled (``rows`` 0: a filled sample; None: no
    filled sample).

    Only a filled gap's ends are measured, ``L`` apart: ``tau`` after the first, a train
    whose acceleration stays within ``[-d_max, a_max]`` is at most
    ``d_max tau (L - tau) / 2`` ahead of the chord between them and
    ``a_max tau (L - tau) / 2`` behind it. The readers fill along a curve, not the chord
    (:func:`slipslide.counter.gap_fill`), so the fused ``distance`` (the samples' own,
    same length as ``rows``; None: taken to follow the chord) is away from the chord by
    ``s``; the widths are ``a_max tau (L - tau) / 2 + max(s, 0)`` below and
    ``d_max tau (L - tau) / 2 + max(-s, 0)`` above, so the bounds hold wherever the
    chord's do. Zero at every real sample (the counters are exact there).
    """
    filled = rows == 0
    if not filled.any():
        return None
    n = rows.size
    idx = np.arange(n)
    before = np.maximum.accumulate(np.where(filled, -1, idx))
    after = np.minimum.accumulate(np.where(filled, n, idx)[::-1])[::-1]
    inside = filled & (before >= 0) & (after < n)
    tau = (idx - before) * T
    q = np.where(inside, tau * ((after - before) * T - tau) / 2, 0.0)
    under, over = a_max * q, d_max * q
    if distance is not None:
        a, b = np.where(inside, before, 0), np.where(inside, after, 0)
        span = np.where(inside, (b - a).astype(np.float64), 1.0)
        chord = distance[a] + (distance[b] - distance[a]) * (idx - a) / span
        s = np.where(inside, distance - chord, 0.0)
        under, over = under + np.maximum(s, 0.0), over + np.maximum(-s, 0.0)
    return under, over


def axle_wrap_message(name: str, row: int | None) -> str:
    """What the per-axle methods say of a gap where axle ``name``'s counter may have
    wrapped at ``max_speed_mps`` (:func:`gap_pulses`): its step is not added."""
    return (
        f"axle '{name}': the counter may have wrapped in the gap before row {row}: the "
        "distance travelled in it is not counted"
    )


def fused_wrap_warnings(
    breaks: Sequence[str],
    carried: Sequence[Sequence[int | None]],
    rows: Sequence[int | None],
    spans: Sequence[float],
    axles: Sequence[Axle],
    max_speed_mps: float,
) -> list[str]:
    """What a fused log says of each gap where a counter may have wrapped at
    ``max_speed_mps``, once for the train, not per axle: ``breaks`` the kind of each
    break, ``carried`` each counter axle's :func:`gap_pulses`, ``rows`` the row after each
    break, ``spans`` its time (s), ``axles`` the counter axles; said where some counter
    may wrap in it (:func:`slipslide.counter.may_wrap`: a step refused only for being
    more than a wheel turns in the gap is a reset inside it, which the reader said) (the
    whole-log path and the chunked one)."""
    wraps = [any(may_wrap(dt * max_speed_mps, a) for a in axles) for dt in spans]
    return [
        f"a counter may have wrapped in the gap before row {row} at max_speed_mps: the "
        "train distance over it is the counted steps where the vehicle's limits rule a "
        "wrap out, else the train's speeds at its ends times the gap"
        for j, (kind, row) in enumerate(zip(breaks, rows, strict=True))
        if kind == "gap" and wraps[j] and any(c[j] is None for c in carried)
    ]


def short_part_message(size: int) -> str:
    """Why the fusion refuses a part of ``size`` samples (fewer than 2) between breaks."""
    return (
        f"the part of the log from this row to the next break (a gap longer than "
        f"max_gap_s or a counter reset or jump) has {size} sample(s): too short to fuse"
    )


def part_settings(settings: Settings, first: bool) -> Settings:
    """The settings for a part: after a break the train may be moving (see the module)."""
    if first or settings.observer_start != "rest":
        return settings
    return dataclasses.replace(settings, observer_start="moving")


def compensate_segments(
    log: Log,
    name: str,
    axle: Axle,
    compensate: Callable[[NDArray[np.int64], float, bool], AxleResult],
    *,
    max_speed_mps: float = 70.0,
    warn: Callable[[str], None] | None = None,
    limits: tuple[float, float] | None = None,
) -> AxleResult:
    """Run ``compensate(raw_counts, start_time_s, first)`` on every segment; join the parts.

    An :class:`InputError` from a part has its row shifted to the whole log's sample
    (1-based), as if the log had not been split. ``limits``: the vehicle's
    ``(max_accel, max_decel)``; a step across a gap :func:`beyond_reach` from the axle's
    own speeds at the parts' ends is not carried (a reset inside the gap).
    """
    parts: list[AxleResult] = []
    for j, seg in enumerate(log.segments):
        counts = log.counters[name][seg]
        try:
            parts.append(compensate(counts, float(log.time_s[seg.start]), j == 0))
        except InputError as exc:
            row = exc.row + seg.start if exc.row is not None else None
            raise InputError(exc.message, file=exc.file, row=row, field=exc.field) from None
    carried = gap_pulses(log, name, axle, max_speed_mps)
    if limits is not None:
        for j, (seg, kind) in enumerate(zip(log.segments[1:], log.breaks, strict=True)):
            step, before, after = carried[j], parts[j], parts[j + 1]
            if kind != "gap" or step is None or not before.speed_mps.size:
                continue
            ends = (float(before.speed_mps[-1]), float(after.speed_mps[0]))
            dt = float(log.time_s[seg.start] - log.time_s[seg.start - 1])
            if beyond_reach(step, axle, ends, dt, limits):
                carried[j] = None
    if warn is not None:
        for seg, pulses, kind in zip(log.segments[1:], carried, log.breaks, strict=True):
            dt = float(log.time_s[seg.start] - log.time_s[seg.start - 1])
            if pulses is None and kind == "gap" and may_wrap(dt * max_speed_mps, axle):
                warn(axle_wrap_message(name, log.row_of(seg.start)))
    return join_segments(parts, log, [p or 0 for p in carried], axle.pulse_distance_m)


def compensate_speed_segments(
    log: Log,
    name: str,
    compensate: Callable[[NDArray[np.float64], float, bool], AxleResult],
    *,
    warn: Callable[[str], None] | None = None,
) -> AxleResult:
    """:func:`compensate_segments` for a speed channel: ``compensate(speed_mps, start_time_s,
    first)`` on every segment; over each break the distance is the trapezoid of the
    estimated speeds at its ends over the time between them (see module)."""
    parts: list[AxleResult] = []
    for j, seg in enumerate(log.segments):
        try:
            parts.append(compensate(log.speeds[name][seg], float(log.time_s[seg.start]), j == 0))
        except InputError as exc:
            row = exc.row + seg.start if exc.row is not None else None
            raise InputError(exc.message, file=exc.file, row=row, field=exc.field) from None
    carried: list[float] = []
    for j, seg in enumerate(log.segments[1:]):
        i = seg.start
        dt = float(log.time_s[i] - log.time_s[i - 1])
        before, after = float(parts[j].speed_mps[-1]), float(parts[j + 1].speed_mps[0])
        carried.append(0.5 * (before + after) * dt)
        if warn is not None and log.breaks[j] == "gap":
            warn(
                f"axle '{name}': the distance over the gap before row {log.row_of(i)} "
                f"({dt:.6g} s) is estimated from the speeds at its ends: {carried[-1]:.6g} m"
            )
    return join_segments(parts, log, carried, 1.0)


def join_segments(
    parts: list[AxleResult], log: Log, carried_pulses: Sequence[float], pulse_distance_m: float
) -> AxleResult:
    """One result from the parts of ``log.segments``: distances continued (see module)."""
    if len(parts) == 1:
        only = parts[0]
        return dataclasses.replace(only, events=[_logged(e, log, 0) for e in only.events])
    arrays: dict[str, list[NDArray]] = {f: [] for f in ARRAY_FIELDS}
    events: list[Event] = []
    spikes: list[NDArray[np.int64]] = []
    offset_m = offset_raw_m = 0.0
    for j, (seg, part) in enumerate(zip(log.segments, parts, strict=True)):
        if j:
            offset_m += carried_pulses[j - 1] * pulse_distance_m
            offset_raw_m += carried_pulses[j - 1] * pulse_distance_m
        for f in ARRAY_FIELDS:
            values = getattr(part, f)
            if f == "distance_m":
                values = values + offset_m
            elif f == "distance_raw_m":
                values = values + offset_raw_m
            arrays[f].append(values)
        if part.distance_m.size:
            offset_m = float(arrays["distance_m"][-1][-1])
            offset_raw_m = float(arrays["distance_raw_m"][-1][-1])
        events.extend(_logged(e, log, seg.start) for e in part.events)
        spikes.append(part.spikes + seg.start)
    first = parts[0]
    joined: dict[str, object] = {f: np.concatenate(v) for f, v in arrays.items()}
    return dataclasses.replace(
        first,
        **joined,  # type: ignore[arg-type]
        events=events,
        spikes=np.concatenate(spikes),
        start_time_s=float(log.time_s[0]),
    )


def _logged(event: Event, log: Log, start: int) -> Event:
    """The event on the whole log's samples, with the logged times of its samples."""
    last = log.time_s.size - 1
    k1 = event.start_index + start
    k2 = event.end_index + start
    t1 = round(float(log.time_s[min(k1, last)]), 9)  # as the sample's time, not k * T
    t2 = round(float(log.time_s[min(k2, last)]), 9)
    return dataclasses.replace(
        event,
        start_index=k1,
        end_index=k2,
        decided_index=event.decided_index + start,
        start_s=t1,
        end_s=t2,
        duration_s=round(t2 - t1, 9),
    )
