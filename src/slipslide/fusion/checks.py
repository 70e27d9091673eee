"""Plausibility checks of a fused result: configuration mistakes that no estimator can undo.

The fusion trusts the axles file: a wrong ``pulses_per_rev`` or ``circumference_m`` of the
free-rolling axle, or an accelerometer mounted backwards (``sign``), make every estimate
wrong without any input being malformed. Slip, slide, creep and wear never look like
either over a whole log: creep and wear are 0.1-0.3 % (ALGORITHM.md section 8), a slip or
a slide lasts seconds; a factor between the axles' counts of a whole log, or an
accelerometer that reads against the axles, is the file's mistake. A factor is a
warning: the result is returned as computed, with the reason not to trust it. The
accelerometer's sign needs only the counted distances, so the batch paths check it before
fusing (:func:`accelerometer_before_fusion`) and, when it reads against the axles, fuse
without it (:func:`slipslide.pipeline.fuse_log`, :mod:`slipslide.chunked`): a backwards
accelerometer costs more than none.
"""

from __future__ import annotations

from bisect import insort
from collections import deque
from collections.abc import Callable, Collection, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from slipslide.fusion.settings import DEAD_MOVE_M

if TYPE_CHECKING:  # pragma: no cover (fusion.estimator calls this module before fusing)
    from slipslide.axle import Axle
    from slipslide.fusion.estimator import FusionResult

#: an axle's factor against the median axle off 1 by more than this: not creep, not wear
#: (0.1-0.3 %), nor a diameter error a wheel lathe leaves (below 1 %)
DISAGREEMENT = 0.03
#: the spans (m of the median axle's count) over which the axles' counts are compared
DISAGREEMENT_SPAN_M = 50.0
#: spans needed before the factor means anything
DISAGREEMENT_MIN_SPANS = 4
#: ... and before the driven axles' factor against the free-rolling reference does (Step 3
#: rule 7: 1 km, over which a slip or a slide of seconds is a few spans, not the median)
REFERENCE_MIN_SPANS = 20
#: Step 3 rule 7 (and streaming rule 7): the driven axles reading this much less than the
#: free-rolling reference (the median of their factors) say the reference may over-read,
#: and the lower bound holds their reading too (docs/fusion.md). Their circumferences are
#: declared to 0.3 % and they creep 0.1-0.3 % (more, not less); railsim's powered wheels
#: are 0.2-1 % off their declared circumference
REFERENCE_SPLIT = 0.01
#: the accelerometer's correlation with the axles' acceleration below which it reads
#: against them
SIGN_CORRELATION = -0.3
#: the axles' acceleration must vary by at least this much (m/s^2, standard deviation)
#: for the correlation to say anything
SIGN_MIN_STD_MPS2 = 0.02
#: seconds of log the sign check needs
SIGN_MIN_S = 10.0
#: the accelerometer's gain on the axles' acceleration (its regression on theirs) outside
#: this range is the wrong unit (in g it is about 0.1); simulated runs of both generators
#: with the right one: 0.44-1.22
GAIN_RANGE = (0.25, 4.0)
#: ... where they correlate at least this well (the unit scales the accelerometer, not
#: its correlation; where every wheel slides for long, the axles' acceleration is far
#: from the train's and the gain says nothing)
GAIN_MIN_CORRELATION = 0.8
#: an axle's pulse jitter (its count's variance about a straight line over each second)
#: this many times the other axles' median, the median over the seconds when every axle
#: counts more than a pulse a sample: spurious or dropped pulses. The fourth generator's
#: faulty sensors (spurious pulses at 5-30 a second, pulses dropped above a bandwidth,
#: interference under traction) 2.1-50x; its sound sensors, railsim's, the main
#: simulator's and the independent logs' (164 logs) 0.02-1.97x
NOISY_RATIO = 2.0
#: ... and at least this many pulse^2 (counting alone gives about 1/6 about a smooth speed)
NOISY_PULSES2 = 0.25
#: the seconds of such counting the jitter check needs
NOISY_MIN_S = 20
#: a free-rolling axle flagged by the jitter check that counts this much more than the
#: other axles (the median over the same seconds of its count over theirs, less 1) counts
#: pulses its wheel does not turn: the batch fusion leaves it out (docs/fusion.md Step 3
#: rule 0b). A free-rolling wheel creeps 0.1-0.3 % at most, and the declared
#: circumferences are within about 0.3 %; the fourth generator's spurious sources 1.5-52 %
OVER_READ = 0.01
#: samples the checks of a whole result read at a time (bounded memory): the chunked
#: path's default chunk (:data:`slipslide.io.memory.DEFAULT_CHUNK_ROWS`), so by default
#: both paths merge the sign check's correlation over the same chunks, to the same bits
CHECK_ROWS = 1 << 18


def disagreement_warning(result: FusionResult) -> str | None:
    """A warning when axles count a distance off the others' by a factor through most of
    the log (:func:`disagreement_by_chunks` over the result's arrays)."""
    raws = _raw_of(result)
    size = result.distance_m.size
    end = float(result.distance_m[-1]) if size else 0.0
    return disagreement_by_chunks(list(raws), _reader(raws), size, end, CHECK_ROWS)


def _raw_of(result: FusionResult) -> dict[str, NDArray[np.float64]]:
    """The counted distances of the axles not reported dead nor left out as faulty (its
    own line has said that one counts more than the others)."""
    out = result.axle_distance_raw_m.items()
    return {n: r for n, r in out if n not in result.dead and n not in result.faulty}


def _reader(
    raws: dict[str, NDArray[np.float64]],
) -> Callable[[int, int], NDArray[np.float64]]:
    return lambda a, b: np.array([np.asarray(r[a:b], dtype=np.float64) for r in raws.values()])


def span_steps(
    raw_of: Callable[[int, int], NDArray[np.float64]],
    size: int,
    chunk_rows: int,
    middle_of: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    min_spans: int = DISAGREEMENT_MIN_SPANS,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]] | None:
    """The counts of :func:`disagreement_by_chunks`' spans: the log cut where a middle
    count (``middle_of`` of the counted distances, per sample) reaches each multiple of
    ``DISAGREEMENT_SPAN_M`` (the first sample where its running maximum does), read
    ``chunk_rows`` samples at a time (the result does not depend on the chunks); each
    axle's count over each span, the middle's, and the spans that count (the middle
    counted at least half a span in them). None with fewer than ``min_spans``."""
    end = float(middle_of(raw_of(size - 1, size))[0])
    if end < DISAGREEMENT_SPAN_M * min_spans:
        return None
    marks = np.arange(0.0, end, DISAGREEMENT_SPAN_M)
    at_raw: list[NDArray[np.float64]] = []  # each axle's count at each edge (n, chunk's edges)
    at_middle: list[NDArray[np.float64]] = []
    found, top = 0, -np.inf
    for a in range(0, size, chunk_rows):
        if found == marks.size:
            break
        raw = raw_of(a, min(a + chunk_rows, size))
        middle = middle_of(raw)
        running = np.maximum(np.maximum.accumulate(middle), top)
        top = float(running[-1])
        local = np.searchsorted(running, marks[found:])
        local = local[local < running.size]
        at_raw.append(raw[:, local])
        at_middle.append(middle[local])
        found += local.size
    steps = np.diff(np.concatenate(at_raw, axis=1), axis=1)  # each axle's count over each span
    ref = np.diff(np.concatenate(at_middle))
    keep = ref > 0.5 * DISAGREEMENT_SPAN_M
    if keep.sum() < min_spans:
        return None
    return steps, ref, keep


def reference_ratio(
    unpowered: Sequence[bool],
    raw_of: Callable[[int, int], NDArray[np.float64]],
    size: int,
    chunk_rows: int,
) -> float | None:
    """Docs/fusion.md Step 3 rule 7's ``s_d``: how many times the free-rolling reference's
    count the driven axles count, the median over the driven axles of the median over
    :func:`span_steps`' spans of the mean free-rolling count (the spans each counted in,
    at least :data:`REFERENCE_MIN_SPANS`) of each one's count over the reference's (slips
    and slides move a few spans only).
    ``raw_of(a, b)``: the counted distances of the counter axles (``unpowered``, in order;
    the fused ones) over ``[a, b)``. None without both kinds or with too few spans."""
    free = np.array([bool(u) for u in unpowered])
    if free.all() or not free.any() or size == 0:
        return None
    middle = lambda r: r[free].mean(axis=0)  # noqa: E731
    spans = span_steps(raw_of, size, chunk_rows, middle, REFERENCE_MIN_SPANS)
    if spans is None:
        return None
    steps, ref, keep = spans
    factors = []
    for step in steps[~free]:
        counted = keep & (step > 0)
        if counted.sum() >= REFERENCE_MIN_SPANS:
            factors.append(float(np.median(step[counted] / ref[counted])))
    return float(np.median(factors)) if factors else None


def disagreement_by_chunks(
    names: list[str],
    raw_of: Callable[[int, int], NDArray[np.float64]],
    size: int,
    distance_m: float,
    chunk_rows: int,
) -> str | None:
    """A warning when axles count a distance off the others' by a factor through most of
    the log, reading the counted distances ``raw_of(a, b)`` (axles ``names`` x samples
    ``[a, b)``, dead axles left out) ``chunk_rows`` samples at a time; ``distance_m`` is
    the train distance at the end (for the message).

    The log is cut into spans over which the median axle counts ``DISAGREEMENT_SPAN_M``;
    each axle's ratio to the median axle is taken in every span it counted in, and its
    median over those spans is the axle's factor: a calibration mistake is the same factor
    everywhere, a slip or a slide only a few spans, a dead encoder none. The spans' edges
    (the first sample where the median axle's running maximum reaches each mark) are found
    chunk by chunk: the result does not depend on the chunks.
    """
    if len(names) < 2 or size == 0:
        return None
    spans = span_steps(raw_of, size, chunk_rows, _medians)
    if spans is None:
        return None
    steps, ref, keep = spans
    off = []
    for name, step in zip(names, steps, strict=True):
        counted = keep & (step > 0)  # a span its encoder gave nothing is a dead one
        if counted.sum() >= DISAGREEMENT_MIN_SPANS:
            factor = float(np.median(step[counted] / ref[counted]))
            if abs(factor - 1.0) > DISAGREEMENT:
                off.append((name, factor))
    if not off:
        return None
    listed = ", ".join(f"'{n}' x{f:.3f}" for n, f in off)
    return (
        f"axles count a distance off the other axles' by a factor through most of the log "
        f"({listed}; median over {DISAGREEMENT_SPAN_M:.0f} m spans): slip, slide, creep and "
        "wear never do that; check their circumference_m and pulses_per_rev (the train "
        f"distance, {distance_m:.1f} m, follows such an axle where it is the reference)"
    )


def _medians(x: NDArray) -> NDArray[np.float64]:
    """``np.median(x, axis=0)``, compiled for float64 (the same bits,
    :func:`slipslide.engine.columns.column_medians`: numpy's partition across the few
    axles of each sample cost this check most of its time)."""
    if x.dtype != np.float64 or x.ndim != 2 or x.shape[0] == 0:
        return np.asarray(np.median(x, axis=0))
    from slipslide.engine.columns import column_medians

    return column_medians(x)


def _moving_mean(x: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """The centred mean over ``2 n + 1`` samples (the ends over fewer)."""
    c = np.concatenate(([0.0], np.cumsum(x)))
    k = np.arange(x.size)
    lo = np.maximum(k - n, 0)
    hi = np.minimum(k + n + 1, x.size)
    return (c[hi] - c[lo]) / (hi - lo)


def _axle_accel(raw: NDArray[np.float64], n: int, T: float) -> NDArray[np.float64]:
    """An axle's acceleration from its counted distance: two centred differences over
    ``2 n`` samples each (the ends held)."""
    size = raw.size
    v = np.zeros(size)
    a = np.zeros(size)
    if size > 2 * n:
        v[n:-n] = (raw[2 * n :] - raw[: -2 * n]) / (2 * n * T)
        v[:n], v[-n:] = v[n], v[-n - 1]
        a[n:-n] = (v[2 * n :] - v[: -2 * n]) / (2 * n * T)
        a[:n], a[-n:] = a[n], a[-n - 1]
    return a


def accelerometer_sign_warning(
    result: FusionResult, accel: NDArray[np.float64] | None, breaks: Sequence[int] = ()
) -> str | None:
    """A warning when the accelerometer reads against the axles' acceleration
    (:func:`sign_by_chunks` over the result's arrays; ``breaks``: the first sample of
    each part after a break of the log)."""
    if accel is None:
        return None
    raws = _raw_of(result)
    size = result.distance_m.size
    f = np.asarray(accel, dtype=np.float64)
    return sign_by_chunks(
        _reader(raws) if raws else None,
        lambda a, b: f[a:b],
        size,
        result.sample_rate_hz,
        CHECK_ROWS,
        breaks,
    )


class _Moments:
    """Means, centred sums of squares and co-moment of two series, merged chunk by chunk
    (Chan, Golub and LeVeque's pairwise update)."""

    def __init__(self) -> None:
        self.n = 0
        self.mean = np.zeros(2)
        self.m2 = np.zeros(2)
        self.co = 0.0
        self.low, self.high = np.inf, -np.inf

    def add(self, f: NDArray[np.float64], a: NDArray[np.float64]) -> None:
        m = f.size
        if m == 0:
            return
        self.low, self.high = min(self.low, float(f.min())), max(self.high, float(f.max()))
        mean = np.array([f.mean(), a.mean()])
        df, da = f - mean[0], a - mean[1]
        m2 = np.array([np.sum(df * df), np.sum(da * da)])
        co = float(np.sum(df * da))
        if self.n == 0:
            self.n, self.mean, self.m2, self.co = m, mean, m2, co
            return
        n = self.n + m
        d = mean - self.mean
        w = self.n * m / n
        self.mean = self.mean + d * (m / n)
        self.m2 = self.m2 + m2 + d * d * w
        self.co = self.co + co + float(d[0] * d[1]) * w
        self.n = n


def accelerometer_fit(
    raw_of: Callable[[int, int], NDArray[np.float64]] | None,
    accel_of: Callable[[int, int], NDArray[np.float64]],
    size: int,
    rate: float,
    chunk_rows: int,
    breaks: Sequence[int] = (),
) -> tuple[float, float] | None:
    """The correlation of the accelerometer with the axles' acceleration, and its gain on
    it (the slope of its regression on theirs: 1 in the right unit), reading the
    axles' counted distances ``raw_of(a, b)`` (axles x samples ``[a, b)``, dead axles left
    out; None: none left) and the accelerometer ``accel_of(a, b)`` (its sign applied)
    ``chunk_rows`` samples at a time; None where it says nothing.

    The axles' acceleration is the median over the axles (slips and slides are a
    minority of axles and of the time) of two centred 1 s differences of each counted
    distance; the accelerometer is smoothed the same way (two centred 1 s means); over the
    whole log but its first and last 2 s and the 2 s either side of each break
    (``breaks``: the first sample of each part after one; the counted distances step
    there by the distance over a gap, which no accelerometer reads), a clearly negative
    correlation means the sensor points backwards. The fusion's own decisions are not
    used: with a backward sensor they are wrong. A constant accelerometer (or one with a
    non-finite value), fewer than :data:`SIGN_MIN_S` seconds, or axles whose acceleration
    varies by less than :data:`SIGN_MIN_STD_MPS2` say nothing.

    Each chunk is read with 2 s either side, so the smoothed series equal the whole log's
    up to the rounding of the moving means' running sums; the correlation is merged chunk
    by chunk (:class:`_Moments`): logs read in different chunks give it to about 1e-12,
    the same verdict unless it sits that close to the threshold (or to a rounding of its
    two printed decimals). The whole-log path reads in chunks of :data:`CHECK_ROWS`, the
    chunked path's default: the same bits there.
    """
    if raw_of is None:
        return None
    T = 1.0 / rate
    n = max(1, round(rate))  # 1 s
    if size < SIGN_MIN_S * rate or size <= 4 * n:
        return None
    moments = _Moments()
    finite = True
    for a in range(0, size, chunk_rows):
        b = min(a + chunk_rows, size)
        lo, hi = max(a - 2 * n, 0), min(b + 2 * n, size)
        f = np.asarray(accel_of(lo, hi), dtype=np.float64)
        finite = finite and bool(np.isfinite(f[a - lo : b - lo]).all())
        k0, k1 = max(a, 2 * n), min(b, size - 2 * n)  # the held ends say nothing
        if not finite or k0 >= k1:
            continue
        raw = raw_of(lo, hi)
        axles = [_axle_accel(np.asarray(r, dtype=np.float64), n, T) for r in raw]
        acc = np.median(np.array(axles), axis=0)[k0 - lo : k1 - lo]
        smooth = _moving_mean(_moving_mean(f, n), n)[k0 - lo : k1 - lo]
        near = [k for k in breaks if k0 - 2 * n < k < k1 + 2 * n]
        if near:  # the samples whose 2 s either side cross a break
            keep = np.ones(k1 - k0, dtype=bool)
            for k in near:
                keep[max(k - 2 * n - k0, 0) : max(k + 2 * n - k0, 0)] = False
            smooth, acc = smooth[keep], acc[keep]
        moments.add(smooth, acc)
    if not finite or moments.n == 0:
        return None
    std = np.sqrt(moments.m2 / moments.n)
    if std[1] < SIGN_MIN_STD_MPS2 or std[0] == 0.0 or moments.low == moments.high:
        return None
    r = float(np.clip(moments.co / np.sqrt(moments.m2[0] * moments.m2[1]), -1.0, 1.0))
    return r, float(moments.co / moments.m2[1])


def sign_by_chunks(
    raw_of: Callable[[int, int], NDArray[np.float64]] | None,
    accel_of: Callable[[int, int], NDArray[np.float64]],
    size: int,
    rate: float,
    chunk_rows: int,
    breaks: Sequence[int] = (),
) -> str | None:
    """A warning when the accelerometer reads against the axles' acceleration: its
    correlation (:func:`accelerometer_fit`) below :data:`SIGN_CORRELATION` (a result
    fused with it, as :func:`~slipslide.fusion.fuse` called directly returns one)."""
    fit = accelerometer_fit(raw_of, accel_of, size, rate, chunk_rows, breaks)
    r = None if fit is None else fit[0]
    if r is None or r >= SIGN_CORRELATION:
        return None
    return (
        f"the accelerometer reads against the axles (correlation {r:.2f} with their "
        "acceleration): is [accelerometer] sign right? (-1 when the sensor points "
        "backwards); the estimates where the train coasts on it are not to be trusted"
    )


def accelerometer_before_fusion(
    raw_of: Callable[[int, int], NDArray[np.float64]] | None,
    accel_of: Callable[[int, int], NDArray[np.float64]],
    size: int,
    rate: float,
    chunk_rows: int,
    breaks: Sequence[int] = (),
    *,
    sign: float = 1.0,
) -> str | None:
    """The line to warn with when the accelerometer reads against the axles, checked
    before fusing (None: fuse with it): its correlation (:func:`accelerometer_fit`) below
    :data:`SIGN_CORRELATION`, or its gain outside :data:`GAIN_RANGE` (the wrong unit).
    The caller then fuses without it, as if the axles file declared none; it is not
    flipped (nor scaled), since a wrong column could read against the axles too.
    ``sign``: the declared ``[accelerometer] sign`` (for the advice).

    ``raw_of`` reads the counted distances of every axle that moved in the log (each
    part's counts from its first sample, times the pulse distance; an axle whose count
    is the same at the end of every part as at its start is left out: the fusion would
    report it dead, and before fusing nothing else is known of it); both batch paths
    read the same values.
    """
    fit = accelerometer_fit(raw_of, accel_of, size, rate, chunk_rows, breaks)
    if fit is None:
        return None
    r, gain = fit
    if r < SIGN_CORRELATION:
        return (
            f"the accelerometer reads against the axles (correlation {r:.2f} with their "
            "acceleration): left out, the train fused from the axles alone; if it points "
            f"backwards set [accelerometer] sign = {-sign:g}"
        )
    if r < GAIN_MIN_CORRELATION or GAIN_RANGE[0] <= gain <= GAIN_RANGE[1]:
        return None  # a gain says the unit only where the two clearly move together
    return (
        f"the accelerometer reads {gain:.3g} times the axles' acceleration (1 in m/s^2; "
        f"{1 / 9.80665:.3g} in g): left out, the train fused from the axles alone; give "
        "its column in m/s^2"
    )


def accelerometer_check_arrays(
    counted: NDArray[np.float64] | None,
    accel: NDArray[np.float64],
    rate: float,
    breaks: Sequence[int] = (),
    *,
    sign: float = 1.0,
) -> str | None:
    """:func:`accelerometer_before_fusion` over arrays held whole (:func:`~slipslide.fusion.fuse`,
    :func:`slipslide.pipeline.fuse_log`): ``counted`` the counted distances (axles x
    samples, the axles that moved; None: none), ``accel`` the accelerometer (its sign
    applied), read in chunks of :data:`CHECK_ROWS` as the chunked path reads its own."""
    return accelerometer_before_fusion(
        None if counted is None else (lambda a, b: counted[:, a:b]),
        lambda a, b: accel[a:b],
        accel.size,
        rate,
        CHECK_ROWS,
        breaks,
        sign=sign,
    )


def plausibility_warnings(
    result: FusionResult, accel: NDArray[np.float64] | None = None, breaks: Sequence[int] = ()
) -> list[str]:
    """Every check of this module that fires, as one-line warnings (``breaks``: the first
    sample of each part after a break of the log)."""
    found = [disagreement_warning(result), accelerometer_sign_warning(result, accel, breaks)]
    return [w for w in found if w is not None]


def plausibility_by_chunks(
    names: list[str],
    raw_of: Callable[[int, int], NDArray[np.float64]],
    accel_of: Callable[[int, int], NDArray[np.float64]] | None,
    size: int,
    rate: float,
    distance_m: float,
    chunk_rows: int,
    breaks: Sequence[int] = (),
) -> list[str]:
    """:func:`plausibility_warnings` of a log read ``chunk_rows`` samples at a time: the
    counted distances of the axles ``names`` (not dead) ``raw_of(a, b)`` (axles x samples),
    the accelerometer ``accel_of(a, b)`` (its sign applied; None without one) and the
    train distance at the end ``distance_m``; ``breaks`` the first sample of each part
    after a break (:func:`disagreement_by_chunks`, :func:`sign_by_chunks`)."""
    found = [disagreement_by_chunks(names, raw_of, size, distance_m, chunk_rows)]
    if accel_of is not None:
        raws = raw_of if names else None
        found.append(sign_by_chunks(raws, accel_of, size, rate, chunk_rows, breaks))
    return [w for w in found if w is not None]


def stopped_counting(
    names: Sequence[str],
    read: Callable[[int, int], NDArray[np.float64]],
    size: int,
    chunk_rows: int,
) -> list[tuple[str, int, float]]:
    """The axles that stop counting before the log's end while another counts on: each as
    ``(name, k, metres)``, ``k`` the first sample of its still span to the end, ``metres``
    what the furthest other axle counted after it, when over
    :data:`~slipslide.fusion.settings.DEAD_MOVE_M` (a sensor that died mid-run; the
    fusion leaves a standing wheel out while the train rolls, docs/fusion.md Step 2 rule 2,
    and this says so). An axle that never counts is the dead axles' case, not this one.

    ``read(a, b)``: the axles' counted distances over samples ``[a, b)``, (n, b - a) m,
    in order (the whole log and the chunked path alike). Read from the end, ``chunk_rows``
    samples at a time, until every axle's last change is found: on most logs one chunk.
    """
    n = len(names)
    if size < 2:
        return []
    final = read(size - 1, size)[:, 0]
    last = np.full(n, -1, dtype=np.int64)  # the first sample with each axle's final value
    b = size
    while b > 1 and (last < 0).any():
        a = max(0, b - chunk_rows)
        r = read(a, b)
        for i in np.flatnonzero(last < 0).tolist():
            moved = np.flatnonzero(r[i] != final[i])  # (counted distances only grow)
            if moved.size:
                last[i] = a + int(moved[-1]) + 1
        b = a
    out = []
    for i in range(n):
        k = int(last[i])  # its last pulse: the still span starts after it
        if k < 0 or k >= size - 1:
            continue  # never counted (dead), or counted to the end
        at = read(k, k + 1)[:, 0]
        gain = max((final[j] - at[j] for j in range(n) if j != i), default=0.0)
        if gain > DEAD_MOVE_M:
            out.append((names[i], k + 1, float(gain)))
    return out


def pause_samples(max_speed_mps: float, sample_rate_hz: float) -> int:
    """:func:`paused_counting`'s ``min_samples``: the fewest samples over which another
    axle can count :data:`~slipslide.fusion.settings.DEAD_MOVE_M` at ``max_speed_mps``,
    halved for the timestamps' jitter."""
    return max(1, int(0.5 * DEAD_MOVE_M / max_speed_mps * sample_rate_hz))


def paused_counting(
    names: Sequence[str],
    read: Callable[[int, int], NDArray[np.float64]],
    size: int,
    chunk_rows: int,
    min_samples: int = 1,
) -> list[tuple[str, int, int, int, float]]:
    """The axles that count nothing for a while and then count again, while at least half
    of the axles (another one of two) count more than
    :data:`~slipslide.fusion.settings.DEAD_MOVE_M` meanwhile (a sensor or its cable
    dropping out, or a wheel locked under braking; one sensor that counts while the
    others stand does not make them paused): each as ``(name,
    spans, k0, k1, metres)``, ``spans`` how many such still spans it has, ``k0 .. k1``
    the samples without a pulse of the one over which another axle counted the most
    (from the sample after its last pulse, as :func:`stopped_counting`'s), ``metres``. A still
    span that lasts to the log's end is :func:`stopped_counting`'s, one over the whole
    log the dead axles'.

    ``read(a, b)`` as :func:`stopped_counting`'s; read forward ``chunk_rows`` samples at a
    time (the result does not depend on the chunks). ``min_samples``: the fewest samples a
    still span can have and another axle count that far meanwhile (at the largest speed
    the log allows; shorter ones are not looked at).
    """
    n = len(names)
    need = (n + 1) // 2  # of the other axles counting on (with this one: at least half)
    spans = [0] * n
    best: list[tuple[int, int, float]] = [(0, 0, 0.0)] * n
    start = np.zeros(n, dtype=np.int64)  # the first sample of each axle's still span
    at_start = np.zeros((n, n))  # every axle's distance at it, (axle, axle)
    last = np.zeros(n)  # each axle's distance at the sample before the chunk
    for a in range(0, size, chunk_rows):
        r = read(a, min(a + chunk_rows, size))
        if a == 0:
            last = r[:, 0].copy()
            at_start[:] = r[:, 0]
        for i in range(n):
            moved = np.flatnonzero(np.diff(r[i], prepend=last[i]) != 0)  # (distances grow)
            if moved.size == 0:
                continue
            # the still spans that end here: [start, k - 1] before each change at k
            ends = moved - 1  # in the chunk; -1 is the sample before it
            begins = np.concatenate(([start[i] - a], moved[:-1]))
            others = [j for j in range(n) if j != i]
            long = np.flatnonzero(ends - begins + 1 >= min_samples)
            if others and long.size:
                e, b = ends[long], begins[long]
                rest = r[others]
                d_end = np.where(e >= 0, rest[:, np.maximum(e, 0)], last[others][:, None])
                d_begin = np.where(b >= 0, rest[:, np.maximum(b, 0)], at_start[i, others][:, None])
                # the train rolls: at least half of the axles count (this one does not;
                # one chattering sensor is not a train that rolls, docs/fusion.md Step 2
                # rule 2's majority), so the need-th largest of the others' distances
                gain = np.sort(d_end - d_begin, axis=0)[len(others) - need]
                for m in np.flatnonzero(gain > DEAD_MOVE_M).tolist():
                    spans[i] += 1
                    if gain[m] > best[i][2]:
                        k0 = a + int(b[m])  # its last pulse: the still samples follow it
                        best[i] = (k0 + 1 if k0 > 0 else 0, a + int(e[m]), float(gain[m]))
            start[i] = a + int(moved[-1])
            at_start[i] = r[:, moved[-1]]
        last = r[:, -1].copy()
    return [(names[i], spans[i], best[i][0], best[i][1], best[i][2]) for i in range(n) if spans[i]]


def paused_warnings(
    found: list[tuple[str, int, int, int, float]], row_of: Callable[[int], int | None]
) -> list[str]:
    """One line for each of :func:`paused_counting`'s axles (rows as the log counts them)."""
    return [
        f"axle '{name}' counts nothing over {spans} span{'s' if spans > 1 else ''} while "
        f"at least half of the axles count on (the longest rows {row_of(k0)}-{row_of(k1)}, "
        f"{metres:.0f} m on the others): a sensor that drops out, or a wheel locked under "
        "braking? Left out while it stands"
        for name, spans, k0, k1, metres in found
    ]


def noisy_counting(
    names: Sequence[str],
    pulses_m: Sequence[float | None],
    read: Callable[[int, int], NDArray[np.float64]],
    size: int,
    chunk_rows: int,
    sample_rate_hz: float,
) -> list[tuple[str, float, float, int, float]]:
    """The counter axles whose count jitters well beyond what counting gives (spurious
    pulses from interference or a loose sensor, pulses dropped above a sensor's
    bandwidth): each as ``(name, ratio, pulses2, seconds, over)``.

    Over each second (``round(sample_rate_hz)`` samples, at least 5) in which every
    counter axle counts more than one pulse a sample, each axle's count increments (in
    its pulses, ``pulses_m`` each; None: a speed channel, not looked at) less their
    straight line over the second have a variance; ``ratio`` is the median over those
    seconds of an axle's variance over the median of the other axles' (at least two
    counter axles), ``pulses2`` the median of its own, ``seconds`` how many there were,
    ``over`` the median of its counted distance over the median of the other axles' in
    each second, less 1 (spurious pulses read more, dropped ones less).
    Reported where ``ratio >= NOISY_RATIO``, ``pulses2 >= NOISY_PULSES2`` and ``seconds >=
    NOISY_MIN_S``. A slip, a slide or a flat spot moves a wheel's count for some seconds
    only, and counting alone gives about 1/6 pulse^2 whatever the speed. ``read(a, b)`` as
    :func:`stopped_counting`'s, forward ``chunk_rows`` samples at a time (the result does
    not depend on the chunks).
    """
    counters = [i for i, q in enumerate(pulses_m) if q is not None and q > 0]
    if len(counters) < 2 or size < 3:
        return []
    q = np.array([pulses_m[i] for i in counters], dtype=np.float64)[:, None]
    m = max(5, round(sample_rate_hz))
    x = np.arange(m, dtype=np.float64) - (m - 1) / 2.0
    xx = float(x @ x)
    var_blocks: list[NDArray[np.float64]] = []
    sum_blocks: list[NDArray[np.float64]] = []
    carry = np.empty((len(counters), 0))
    last: NDArray[np.float64] | None = None
    for a in range(0, size, chunk_rows):
        r = read(a, min(a + chunk_rows, size))[counters]
        inc = np.diff(r, axis=1, prepend=r[:, :1] if last is None else last) / q
        if last is None:
            inc = inc[:, 1:]
        last = r[:, -1:].copy()
        inc = np.concatenate([carry, inc], axis=1)
        nb = inc.shape[1] // m
        carry = inc[:, nb * m :]
        if nb == 0:
            continue
        blocks = inc[:, : nb * m].reshape(len(counters), nb, m)
        var, counted, _ = second_jitter(blocks, q, x, xx)
        if var.size:
            var_blocks.append(var)
            sum_blocks.append(counted)
    if not var_blocks:
        return []
    found = noisy_seconds(np.concatenate(var_blocks, axis=1), np.concatenate(sum_blocks, axis=1))
    return [(names[counters[j]], r, p2, sec, over) for j, r, p2, sec, over in found]


def second_jitter(
    blocks: NDArray[np.float64], q: NDArray[np.float64], x: NDArray[np.float64], xx: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.intp]]:
    """:func:`noisy_counting`'s figures of each moving second of ``blocks`` (axles x
    seconds x samples, count increments in pulses; ``q`` the pulse distances (axles, 1),
    ``x`` the sample index about its middle, ``xx = x @ x``): the variance about each
    second's straight line and the counted distance, (axles, moving seconds) each, and
    the moving seconds' indices in ``blocks``."""
    m = blocks.shape[2]
    mean = blocks.mean(axis=2)
    slope = (blocks * x).sum(axis=2) / xx  # (row by row, not BLAS: the same bits by chunks)
    res = blocks - mean[:, :, None] - slope[:, :, None] * x
    var = (res * res).sum(axis=2) / (m - 2)
    moving = (mean > 1.0).all(axis=0)
    return var[:, moving], blocks.sum(axis=2)[:, moving] * q, np.flatnonzero(moving)


def noisy_seconds(
    var: NDArray[np.float64], counted: NDArray[np.float64]
) -> list[tuple[int, float, float, int, float]]:
    """The axles (rows) :func:`noisy_counting` reports from its moving seconds' variances
    ``var`` and counted distances ``counted`` (axles x seconds): ``(row, ratio, pulses2,
    seconds, over)`` each, none with fewer than :data:`NOISY_MIN_S` seconds."""
    seconds = var.shape[1]
    if seconds < NOISY_MIN_S:
        return []
    out = []
    for j in range(var.shape[0]):
        others = np.delete(var, j, axis=0)
        ratio = float(np.median(var[j] / np.maximum(np.median(others, axis=0), 1e-3)))
        own = float(np.median(var[j]))
        if ratio >= NOISY_RATIO and own >= NOISY_PULSES2:
            rest = np.median(np.delete(counted, j, axis=0), axis=0)
            over = float(np.median(counted[j] / rest)) - 1.0
            out.append((j, ratio, own, seconds, over))
    return out


def spurious_free(
    names: Sequence[str],
    axles: Sequence[Axle],
    read: Callable[[int, int], NDArray[np.float64]],
    size: int,
    chunk_rows: int,
    sample_rate_hz: float,
) -> list[str]:
    """Docs/fusion.md Step 3 rule 0b: the free-rolling counter axles among ``names``
    (``axles`` in order; speed channels are not looked at) that :func:`noisy_counting`
    flags and that read at least :data:`OVER_READ` more than the other counter axles:
    spurious pulses, left out of the batch fusion. ``read(a, b)``: the counted distances
    of ``names`` over samples ``[a, b)`` (axles x samples, from the part's first sample),
    read ``chunk_rows`` at a time.
    """
    if not any(a.powered is False and not a.is_speed for a in axles):
        return []
    pulses_m = [None if a.is_speed else a.pulse_distance_m for a in axles]
    found = noisy_counting(names, pulses_m, read, size, chunk_rows, sample_rate_hz)
    free = {n for n, a in zip(names, axles, strict=True) if a.powered is False}
    return [name for name, _, _, _, over in found if name in free and over >= OVER_READ]


#: the moving seconds the streaming unit's jitter check keeps (the last ones), and how
#: many it needs before it judges (a judgement on fewer flagged sound sensors at a flat
#: spot: the medians of a few minutes vary more than a whole log's)
JITTER_WINDOW_S = 300
JITTER_FIRST_S = 120
#: ... and it warns of an axle flagged at this many judgements in a row
JITTER_JUDGEMENTS = 3


class JitterWatch:
    """The batch's jitter check (:func:`noisy_counting`) second by second over the last
    :data:`JITTER_WINDOW_S` moving seconds, judged every :data:`NOISY_MIN_S` of them, as
    the streaming unit runs it (docs/fusion.md, Streaming): the axles it newly flags.
    :meth:`row` takes a streamed row's measured distances; :func:`faulty_rows` gives it
    a whole log's seconds at once (:meth:`second`), with the same judgements."""

    def __init__(
        self,
        q: NDArray[np.float64],
        rate: float,
        rows: Callable[[NDArray[np.float64]], None] | None = None,
    ) -> None:
        self.rows = rows  # given each second's rows (the streaming unit's ReferenceWatch)
        self.m = m = max(5, round(rate))
        self.q = q[:, None].copy()
        self.x = np.arange(m, dtype=np.float64) - (m - 1) / 2.0
        self.xx = float(self.x @ self.x)
        self.buf = np.empty((q.size, m + 1))  # a second's measured distances and the one before
        self.k = 0
        self.started = False  # a second has ended
        self.var: deque[NDArray[np.float64]] = deque(maxlen=JITTER_WINDOW_S)
        self.counted: deque[NDArray[np.float64]] = deque(maxlen=JITTER_WINDOW_S)
        self.fresh = 0  # moving seconds since the last judgement
        self.said: set[int] = set()
        self.streak: dict[int, int] = {}  # per axle flagged: the judgements in a row

    def row(self, y: NDArray[np.float64]) -> list[tuple[int, float, float, int, float]]:
        """Take a row's measured distances ``y``; at the end of a second judged, the axles
        newly flagged (as :func:`noisy_seconds` gives them)."""
        self.buf[:, self.k] = y
        self.k += 1
        if self.k <= self.m:
            return []
        if self.rows is not None:  # the second's rows (the first second: its m + 1)
            self.rows(self.buf[:, 1:] if self.started else self.buf)
        self.started = True
        inc = np.diff(self.buf, axis=1) / self.q
        self.buf[:, 0] = self.buf[:, self.m]
        self.k = 1
        var, counted, _ = second_jitter(inc[:, None, :], self.q, self.x, self.xx)
        if not var.size:
            return []
        return self.second(var[:, 0], counted[:, 0])

    def second(
        self, var: NDArray[np.float64], counted: NDArray[np.float64]
    ) -> list[tuple[int, float, float, int, float]]:
        """Take a moving second's jitter ``var`` and counted distances ``counted`` (per
        axle, :func:`second_jitter`'s); at a judgement, the axles newly flagged."""
        self.var.append(var)
        self.counted.append(counted)
        self.fresh += 1
        if self.fresh < NOISY_MIN_S or len(self.var) < JITTER_FIRST_S:
            return []
        self.fresh = 0
        found = noisy_seconds(np.array(self.var).T, np.array(self.counted).T)
        self.streak = {f[0]: self.streak.get(f[0], 0) + 1 for f in found}
        new = [f for f in found if f[0] not in self.said and self.streak[f[0]] >= JITTER_JUDGEMENTS]
        self.said.update(f[0] for f in new)
        return new


def leaves_out(
    found: Sequence[tuple[int, float, float, int, float]],
    unpowered: Sequence[bool],
    live: Collection[int],
) -> list[tuple[int, float, float, int, float]]:
    """Streaming rule 0b (docs/fusion.md, Streaming): of the axles a :class:`JitterWatch`
    judgement newly flags (``found``), those the causal filter leaves out from the next
    row on: unpowered, reading at least :data:`OVER_READ` more or less than the others
    (spurious or dropped pulses), in the fusion (``live``), while another axle stays in
    it, in the order found."""
    out: list[tuple[int, float, float, int, float]] = []
    left = len(live)
    for f in found:
        j, over = f[0], f[4]
        if unpowered[j] and abs(over) >= OVER_READ and j in live and left > 1:
            out.append(f)
            left -= 1
    return out


def faulty_rows(
    y: NDArray[np.float64], q: NDArray[np.float64], unpowered: Sequence[bool], rate: float
) -> list[tuple[int, tuple[int, float, float, int, float]]]:
    """Streaming rule 0b's events of a log of counter axles (``y`` (n, N) their measured
    distances from the first sample, ``q`` their pulse distances): ``(r, found)`` for each
    axle the causal filter leaves out after row ``r``, in order, as the streaming unit's
    :class:`JitterWatch` judges row by row (the same seconds, the same bits)."""
    n, N = y.shape
    watch = JitterWatch(q, rate)
    m = watch.m
    S = (N - 1) // m
    if n < 2 or S < 1:
        return []
    events: list[tuple[int, tuple[int, float, float, int, float]]] = []
    live = set(range(n))
    step = 4096  # seconds at a time (bounded memory)
    for a in range(0, S, step):
        b = min(a + step, S)
        inc = np.diff(y[:, a * m : b * m + 1], axis=1) / watch.q
        blocks = inc.reshape(n, b - a, m)
        var, counted, moving = second_jitter(blocks, watch.q, watch.x, watch.xx)
        for t, s in enumerate(moving.tolist()):
            new = watch.second(var[:, t], counted[:, t])
            for f in leaves_out(new, unpowered, live) if new else ():
                live.discard(f[0])
                events.append(((a + s + 1) * m, f))
    return events


def _sorted_median(v: Sequence[float]) -> float:
    """The median of the sorted ``v`` (an even count: the mean of the middle two)."""
    h = len(v) // 2
    return float(v[h]) if len(v) % 2 else (v[h - 1] + v[h]) / 2


class ReferenceWatch:
    """Streaming rule 7 (docs/fusion.md, Streaming): the driven axles' factor against the
    free-rolling reference over the 50 m spans of the counts so far, judged every second
    (at the rows rule 0b's seconds end at, from the first kilometre on), as Step 3 rule 7
    judges a whole log; :attr:`share`, the lower bound's widening ``w`` in force (a share
    of ``|D|``). :meth:`block` takes the rows of each second (the streaming unit's
    :class:`JitterWatch` hands it its seconds' rows, :func:`reference_shares` a whole
    log's, with the same judgements), :meth:`judge` judges after them."""

    def __init__(self, unpowered: Sequence[bool], rate: float) -> None:
        self.m = max(5, round(rate))
        self.unpowered = [bool(u) for u in unpowered]
        self.restart(range(len(self.unpowered)))

    def restart(self, live: Collection[int]) -> None:
        """Start again from the next row, over the axles ``live`` (rule 0b left the others
        out): no span yet, ``w = 0``."""
        self.free = [i for i in live if self.unpowered[i]]
        self.driven = [i for i in live if not self.unpowered[i]]
        self.top = -np.inf  # R, the reference's running maximum
        self.base: float | None = None  # R at the start row: mark j is base + 50 j
        self.j = 0  # the next mark
        self.edge: NDArray[np.float64] | None = None  # every axle's y at the last edge
        self.edge_r = 0.0  # and the reference's r there
        self.factors: dict[int, list[float]] = {i: [] for i in self.driven}
        self.changed = False  # a span came since the last judgement
        self.due = False  # rows came since the last judgement (a judgement row)
        self.share = 0.0

    def block(self, y: NDArray[np.float64]) -> None:
        """Take the rows ``y`` (every axle's measured distances; the rows since the last
        judgement, or from the start row): the spans whose edges they hold."""
        self.due = True
        if not self.free or not self.driven:
            return
        r = y[self.free[0]].copy()  # the reference: the sum in axle order, then the mean
        for i in self.free[1:]:
            r += y[i]
        r /= len(self.free)
        R = np.maximum.accumulate(r)
        if self.base is None:
            self.base = float(R[0])
        np.maximum(R, self.top, out=R)
        self.top = float(R[-1])
        while self.top >= self.base + DISAGREEMENT_SPAN_M * self.j:
            e = int(np.searchsorted(R, self.base + DISAGREEMENT_SPAN_M * self.j))
            y_e, r_e = y[:, e].copy(), float(r[e])
            if self.edge is not None and r_e - self.edge_r > 0.5 * DISAGREEMENT_SPAN_M:
                ref = r_e - self.edge_r
                for i in self.driven:
                    step = float(y_e[i] - self.edge[i])
                    if step > 0:
                        insort(self.factors[i], step / ref)
                        self.changed = True
            self.edge, self.edge_r = y_e, r_e
            self.j += 1

    def judge(self) -> float:
        """The judgement after the rows taken: the share in force from the next row on."""
        self.due = False
        if self.changed:
            self.changed = False
            medians = sorted(
                _sorted_median(f) for f in self.factors.values() if len(f) >= REFERENCE_MIN_SPANS
            )
            if medians:
                below = 1.0 - _sorted_median(medians)
                self.share = below if below >= REFERENCE_SPLIT else 0.0
        return self.share


def reference_shares(
    y: NDArray[np.float64],
    unpowered: Sequence[bool],
    rate: float,
    events: Sequence[tuple[int, tuple[int, float, float, int, float]]],
) -> tuple[NDArray[np.float64], tuple[int, float] | None]:
    """Streaming rule 7's widening of a log of counter axles (``y`` (n, N) their measured
    distances from the first sample; ``events`` rule 0b's, :func:`faulty_rows`): the share
    ``w`` of ``|D|`` in force at each sample, as the streaming unit's
    :class:`ReferenceWatch` judges row by row, and the first judgement with ``w > 0``, its
    row and ``w`` (None: none)."""
    n, N = y.shape
    watch = ReferenceWatch(unpowered, rate)
    m = watch.m
    out: dict[int, set[int]] = {}
    for r, f in events:
        out.setdefault(r, set()).add(f[0])
    live = list(range(n))
    first: tuple[int, float] | None = None
    rows, shares = [0], [0.0]  # where the share in force changes, and to what
    a = 0
    for r in range(m, N, m):
        if r in out:
            live = [i for i in live if i not in out[r]]
            watch.restart(live)
            new = 0.0
        else:
            watch.block(y[:, a : r + 1])
            new = watch.judge()
        a = r + 1
        if new != shares[-1] and r + 1 < N:
            rows.append(r + 1)
            shares.append(new)
        if new > 0 and first is None:
            first = (r, new)
    w = np.repeat(np.array(shares), np.diff(np.append(rows, N)))
    return w, first


def left_out_line(
    name: str, found: tuple[int, float, float, int, float], where: str, unit: str = "row"
) -> str:
    """The warning of an axle streaming rule 0b leaves out (``found`` as
    :class:`JitterWatch` gives it), ``where`` naming the row (``unit``) it is judged at."""
    _, ratio, pulses2, seconds, over = found
    span = f"the last {seconds} s while every axle counted, {where})"
    return (
        jitter_head(name, ratio, pulses2, span)
        + f", and {100 * over:+.1f} % of their counts, which a free-rolling wheel cannot: "
        + (
            "spurious pulses (interference, a loose sensor)"
            if over > 0
            else "dropped pulses (a failing sensor, pulses above its bandwidth)"
        )
        + f"? Left out from the next {unit} on (docs/fusion.md, Streaming rule 0b)"
    )


def jitter_head(name: str, ratio: float, pulses2: float, over: str) -> str:
    """The start of a jitter warning (:func:`noisy_warnings`, the streaming unit's):
    the axle, its ratio and own jitter, the median ``over`` what (the text after "the
    median over")."""
    return (
        f"axle '{name}' counts with {ratio:.1f}x the pulse jitter of the other axles "
        f"({pulses2:.2f} pulse^2 about each second's trend, where counting alone gives "
        f"about 0.17; the median over {over}"
    )


def noisy_warnings(
    found: list[tuple[str, float, float, int, float]], faulty: Collection[str] = ()
) -> list[str]:
    """One line for each of :func:`noisy_counting`'s axles; for those the batch fusion
    left out (``faulty``, docs/fusion.md Step 3 rule 0b) the line says so, and one names
    each of ``faulty`` that the whole log's check did not flag (it is decided part by
    part)."""
    lines = []
    for name, ratio, pulses2, seconds, over in found:
        line = (
            jitter_head(name, ratio, pulses2, f"{seconds} s while every axle counts)")
            + ": spurious or dropped pulses (interference, a loose sensor)? "
        )
        if name in faulty:
            line += (
                f"It counts {100 * over:.1f} % more than the other axles, which a "
                "free-rolling wheel cannot: left out of the fusion"
            )
        else:
            line += "Its distance may be off, and the fused one with it where it is the reference"
        lines.append(line)
    flagged = {f[0] for f in found}
    for name in faulty:
        if name not in flagged:
            lines.append(
                f"axle '{name}' counts spurious pulses in part of the log (more pulse jitter "
                "than the other axles, and more counts, than a free-rolling wheel can have): "
                "left out of the fusion there"
            )
    return lines


def still_warnings(
    names: Sequence[str],
    read: Callable[[int, int], NDArray[np.float64]],
    size: int,
    chunk_rows: int,
    max_speed_mps: float,
    sample_rate_hz: float,
    row_of: Callable[[int], int | None],
    axles: Sequence[Axle],
    faulty: Collection[str] = (),
) -> list[str]:
    """The lines of :func:`stopped_counting`, :func:`paused_counting` and
    :func:`noisy_counting` for the axles ``names`` (``axles``, in order; the dead ones
    left out: they never count), read by ``read(a, b)`` as those take it, whole-log and
    by chunks alike; ``faulty``: the axles the batch fusion left out as counting spurious
    pulses (:func:`noisy_warnings`)."""
    if not names:
        return []
    stopped = stopped_counting(names, read, size, chunk_rows)
    shortest = pause_samples(max_speed_mps, sample_rate_hz)
    paused = paused_counting(names, read, size, chunk_rows, shortest)
    pulses_m = [None if a.is_speed else a.pulse_distance_m for a in axles]
    noisy = noisy_counting(names, pulses_m, read, size, chunk_rows, sample_rate_hz)
    return (
        stopped_warnings(stopped, row_of)
        + paused_warnings(paused, row_of)
        + noisy_warnings(noisy, faulty)
    )


def stopped_warnings(
    found: list[tuple[str, int, float]], row_of: Callable[[int], int | None]
) -> list[str]:
    """One line for each of :func:`stopped_counting`'s axles (rows as the log counts them)."""
    return [
        f"axle '{name}' counts nothing from row {row_of(k)} on, while another axle counts "
        f"{metres:.0f} m more: a sensor that stopped, or a wheel locked to a stop? Left out "
        "while it stands"
        for name, k, metres in found
    ]
