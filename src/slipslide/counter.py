"""Counter unwrapping with glitch detection (ALGORITHM.md §1).

A one-direction encoder feeds an ``M``-bit counter that wraps modulo ``2**M``. The
unwrapped count is ``n(k) = n(k-1) + ((raw(k) - raw(k-1)) mod 2**M)``. A step larger than
any wheel can make in one sample is a glitch, never integrated silently:

* a **one-sample spike** (the next sample is consistent with the one before the spike)
  is repaired by holding the last good count for that sample, and reported;
* anything else (a reset, a jump that persists, garbage) raises
  :class:`~slipslide.errors.CounterGlitchError`.

Holding (rather than interpolating) the spike sample is what a streaming unit can do
without delay, so the batch and streaming paths see identical counts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from slipslide.axle import Axle
from slipslide.errors import CounterGlitchError, InputError


@dataclass(frozen=True, kw_only=True)
class Unwrapped:
    """Unwrapped counts of one axle.

    Attributes
    ----------
    counts : ndarray of int64
        Pulses since the first sample (``counts[0] == 0``).
    spikes : ndarray of int64
        Sample indices whose raw value was a one-sample spike, replaced by a hold.
    """

    counts: NDArray[np.int64]
    spikes: NDArray[np.int64]


#: Pulses a counter may read below the count before it and still be that count: an
#: up/down (quadrature) encoder whose wheel rocks at a pulse edge at a standstill
#: (:func:`slipslide.counter.hold_dither`, the streaming unwrap).
DITHER_PULSES = 2


def hold_dither(
    values: NDArray[np.int64], before: int | None = None
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """A counter column with its dither held: a value 1..:data:`DITHER_PULSES` below the
    output before it (``before``: the previous batch's last output) takes that output,
    so the count never steps back by a pulse or two; a larger step back is left for the
    reset and reversal rules. Returns the values and the indices held.

    A wheel standing at a pulse edge of an up/down encoder flickers between two counts:
    each flicker back and up again was taken for a counter reset, the log split there
    and a pulse gained each time (49 splits and +2.4 m over a minute's standstill).
    """
    if before is None:
        drop, first = values[:-1] - values[1:], 1  # into each sample from the one before
    else:
        drop, first = np.concatenate([[before], values[:-1]]) - values, 0
    cand = np.flatnonzero((drop > 0) & (drop <= DITHER_PULSES)) + first
    if cand.size == 0:
        return values, cand
    out = values.copy()
    held: list[int] = []
    end = 0
    n = values.size
    for c in cand.tolist():
        if c < end:
            continue
        last = int(out[c - 1]) if c > 0 else int(before)  # type: ignore[arg-type]
        k = c
        while k < n and 0 < last - int(values[k]) <= DITHER_PULSES:
            out[k] = last
            held.append(k)
            k += 1
        end = k
    return out, np.asarray(held, np.int64)


def descents(out: NDArray[np.int64], held: NDArray[np.int64]) -> tuple[dict[int, int], int | None]:
    """Where a counter's held dither hid the start of a deeper drop: ``out`` and ``held``
    as :func:`hold_dither` returns them. For each run of held samples followed by a
    sample more than :data:`DITHER_PULSES` below the held count, ``{that sample: the
    run's first}`` (where the counter began to go down, the reversal rule's error names
    it); and the first sample of a run still open at the end (``None`` when none)."""
    if held.size == 0:
        return {}, None
    cut = np.flatnonzero(np.diff(held) != 1)
    first = held[np.concatenate([[0], cut + 1])]
    last = held[np.concatenate([cut, [held.size - 1]])]
    inside = last + 1 < out.size
    after = last[inside] + 1
    deeper = out[after - 1] - out[after] > DITHER_PULSES
    found = dict(zip(after[deeper].tolist(), first[inside][deeper].tolist(), strict=True))
    still = int(first[-1]) if int(last[-1]) == out.size - 1 else None
    return found, still


GAP_ENTRY_S = 0.5
"""How far back the speed into a filled gap is measured, s (:func:`gap_fill`)."""


def entry_periods(sample_rate_hz: float) -> int:
    """The sample periods over which :func:`gap_fill`'s entry rate is measured: the last
    ``GAP_ENTRY_S`` seconds, at least one."""
    return max(round(GAP_ENTRY_S * sample_rate_hz), 1)


def gap_fill(
    before: int,
    step: int,
    m: int,
    entry_step: int | None,
    entry_k: int,
    modulus: int,
    limit: int | None = None,
) -> NDArray[np.int64]:
    """The ``m - 1`` counts a reader puts inside a short gap of ``m`` sample periods
    across which the counter steps ``step`` pulses (modulo its range) from ``before``.

    The wheel is taken to keep one acceleration through the ``entry_k`` periods of real
    samples before the gap and the gap itself: the pulses per period are
    ``c_in = entry_step / entry_k`` on average before it (``entry_step`` None: not known,
    a gap or a part's start among them) and ``step / m`` across it, so at the gap's start
    they are ``c0 = c_in + (step / m - c_in) k / (m + k)`` (each mean is the rate at its
    span's middle), and the count ``j`` periods in is
    ``floor(c0 j + (step - c0 m) j^2 / m^2)``. ``c0`` is capped at ``2 step / m``: the wheel
    then reaches standstill just at the gap's end, and never turns back; with ``limit``
    (the largest plausible step in one sample, :func:`max_step_pulses`) the rates at both
    ends stay below it (``c0`` within ``[2 step / m - limit + 1, limit - 1]``; the chord
    where that is empty), so no filled sample steps as no wheel can. Without an entry
    rate the step is spread evenly (the chord). Either way the count is exact at the gap's
    end, and the three readers (:func:`slipslide.io.logs.read_log`, the chunked reader and
    :class:`slipslide.TrainOdometer`) fill alike.

    Spreading the step evenly would hand the estimators a speed step into every gap a
    train accelerates or brakes across (at 1 m/s^2 over 4 s, 2 m/s at each end), which
    they took for a slip and a slide.
    """
    j = np.arange(1, m, dtype=np.int64)
    if entry_step is None:
        inside = (step * j) // m
    else:
        c_in = entry_step / entry_k
        mean = step / m
        lo, hi = 0.0, 2.0 * mean
        if limit is not None:
            lo, hi = max(lo, 2.0 * mean - (limit - 1)), min(hi, limit - 1.0)
        c0 = c_in + (mean - c_in) * entry_k / (m + entry_k)
        c0 = min(max(c0, lo), hi) if lo <= hi else mean
        x = j.astype(np.float64)
        inside = np.floor(c0 * x + (step - c0 * m) * (x * x) / (m * m)).astype(np.int64)
        inside = np.clip(inside, 0, step)
    return (before + inside) % modulus


def is_dither(held: int, value: int, modulus: int) -> bool:
    """Whether counter ``value`` is 1..:data:`DITHER_PULSES` pulses behind the ``held``
    count (modulo the counter's range): dither of that count, held at it."""
    return 0 < (held - value) % modulus <= DITHER_PULSES


def spike_returns(before: int, after: int, mask: int, limit: int) -> bool:
    """Whether a counter that made an implausible step into one sample is back after it:
    the sample after is within ``2 limit`` pulses forward of the sample before, or a pulse
    or two behind it (an up/down encoder rocking at a standstill, held as dither). The one
    sample between is then a spike (held at the last good count), not a reset; the rule
    of both readers and :func:`unwrap_counts` (``mask``: the counter's range minus one).
    The streaming units hold such a sample as dither of the last good count alike."""
    return (after - before) & mask <= 2 * limit or is_dither(before, after, mask + 1)


def may_wrap(distance_m: float, axle: Axle) -> bool:
    """Whether a wheel rolling ``distance_m`` unseen could wrap ``axle``'s counter (then
    its step across a gap is not the distance: :func:`slipslide.segments.step_if_distance`
    and :func:`slipslide.segments.fused_break`, the streaming fill)."""
    return not distance_m / axle.pulse_distance_m < axle.counter_modulus - 1


def max_step_pulses(axle: Axle, sample_rate_hz: float, max_speed_mps: float) -> int:
    """Largest plausible counter step in one sample: ``ceil(v_max*T*P/c) + 1`` pulses."""
    return math.ceil(max_speed_mps / sample_rate_hz / axle.pulse_distance_m) + 1


def check_counter_width(axle: Axle, sample_rate_hz: float, max_speed_mps: float) -> None:
    """Refuse a counter too narrow for the rate: one that may wrap between two samples.

    Unwrapping (§1) takes each step modulo ``2**counter_bits``, so the counter's range
    must exceed the pulses a wheel can turn in one sample at ``max_speed_mps``
    (``max_speed_mps * T / pulse_distance``, rounded up); otherwise whole wraps are lost
    without a trace. Raises :class:`~slipslide.errors.InputError` naming the axle.
    """
    per_sample = max_speed_mps / sample_rate_hz / axle.pulse_distance_m
    if math.ceil(per_sample - 1e-9) < axle.counter_modulus:  # (rounding of v T / c)
        return
    raise InputError(
        f"axle '{axle.name}': its {axle.counter_bits}-bit counter (0..{axle.counter_modulus - 1})"
        f" is too narrow for {sample_rate_hz:g} Hz: at max_speed_mps = {max_speed_mps:g} m/s "
        f"a wheel turns up to {per_sample:.4g} pulses a sample and the counter may wrap "
        "between samples unseen; its range must exceed that (more counter_bits, a higher "
        "rate or a lower max_speed_mps)",
        field="counter_bits",
    )


def unwrap_counts(
    raw: ArrayLike,
    axle: Axle,
    *,
    sample_rate_hz: float = 100.0,
    max_speed_mps: float = 70.0,
) -> Unwrapped:
    """Unwrap raw counter readings into pulses since the first sample.

    Parameters
    ----------
    raw : array_like of int
        Counter values ``0 .. 2**counter_bits - 1``, one per sample.
    axle : Axle
        Gives the counter width and the pulse distance.
    sample_rate_hz : float
        Sampling rate, Hz.
    max_speed_mps : float
        Fastest plausible wheel surface speed, m/s; sets the glitch threshold.

    Returns
    -------
    Unwrapped

    Raises
    ------
    CounterGlitchError
        A step no wheel can make that is not a one-sample spike; ``row`` is the
        1-based sample index of the step.
    InputError
        A value outside the counter's range.

    Examples
    --------
    >>> axle = Axle(circumference_m=3.0, counter_bits=4)
    >>> unwrap_counts([14, 15, 0, 2], axle).counts.tolist()
    [0, 1, 2, 4]
    """
    values = np.asarray(raw)
    if values.ndim != 1:
        raise InputError("counter readings must be one-dimensional")
    if values.size == 0:
        return Unwrapped(counts=np.zeros(0, np.int64), spikes=np.zeros(0, np.int64))
    if values.dtype.kind not in "iu":
        if (
            values.dtype.kind == "f"
            and np.all(np.isfinite(values))
            and np.all(values == np.round(values))
        ):
            values = values.astype(np.int64)
        else:
            raise InputError("counter readings must be whole numbers")
    values = values.astype(np.int64, copy=False)
    check_counter_width(axle, sample_rate_hz, max_speed_mps)
    modulus = axle.counter_modulus
    limit = max_step_pulses(axle, sample_rate_hz, max_speed_mps)
    counts = np.empty(values.size, np.int64)
    if _unwrap_clean(values, modulus - 1, limit, counts):
        return Unwrapped(counts=counts, spikes=np.zeros(0, np.int64))
    # slow path: say which value is out of range, or repair / refuse the glitches
    bad = np.flatnonzero((values < 0) | (values > modulus - 1))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"counter value {int(values[i])} outside 0..{modulus - 1} "
            f"({axle.counter_bits}-bit counter)",
            row=i + 1,
        )
    values = hold_dither(values)[0]  # (the readers have held it already)
    steps = np.empty(values.size, np.int64)
    steps[0] = 0
    np.subtract(values[1:], values[:-1], out=steps[1:])
    # (a - b) mod 2**M as a bit mask: exact for every M up to 63 in int64
    np.bitwise_and(steps, modulus - 1, out=steps)
    suspects = np.flatnonzero(steps > limit)
    spikes: list[int] = []
    if suspects.size:
        values = values.copy()
        for i in suspects.tolist():
            if spikes and spikes[-1] == i - 1:
                continue  # the step out of a spike, already re-measured from the last good count
            _repair(values, steps, i, limit, modulus, spikes)
    counts = np.cumsum(steps)
    return Unwrapped(counts=counts, spikes=np.asarray(spikes, np.int64))


@njit(cache=True, nogil=True)
def _unwrap_clean(
    values: NDArray[np.int64], mask: int, limit: int, counts: NDArray[np.int64]
) -> bool:
    """The fast path: unwrap in one pass; False at the first value out of range or
    implausible step (the caller then takes the slow path that names or repairs it)."""
    total = 0
    previous = values[0]
    if previous < 0 or previous > mask:
        return False
    counts[0] = 0
    for k in range(1, values.shape[0]):
        value = values[k]
        if value < 0 or value > mask:
            return False
        step = (value - previous) & mask
        if step > limit:
            return False
        total += step
        counts[k] = total
        previous = value
    return True


def _repair(
    values: NDArray[np.int64],
    steps: NDArray[np.int64],
    i: int,
    limit: int,
    modulus: int,
    spikes: list[int],
) -> None:
    """Decide whether the implausible step into sample ``i`` is a one-sample spike
    (:func:`spike_returns`)."""
    prev = int(values[i - 1])
    if i + 1 < values.size:
        back = (int(values[i + 1]) - prev) % modulus
        if back <= 2 * limit:
            # sample i is a spike: hold the last good count there.
            values[i] = prev
            steps[i] = 0
            steps[i + 1] = back
            spikes.append(i)
            return
        if spike_returns(prev, int(values[i + 1]), modulus - 1, limit):
            # a spike, and the samples after it a pulse or two behind the last good
            # count: dither of that count, held
            values[i] = prev
            steps[i] = 0
            k = i + 1
            while k < values.size and is_dither(prev, int(values[k]), modulus):
                values[k] = prev
                steps[k] = 0
                k += 1
            if k < values.size:
                steps[k] = (int(values[k]) - prev) % modulus
            spikes.append(i)
            return
    else:
        # the last sample: nothing after it to confirm; hold it and report it.
        values[i] = prev
        steps[i] = 0
        spikes.append(i)
        return
    raise CounterGlitchError(
        f"counter jumped by {int(steps[i])} pulses in one sample (at most {limit} are "
        "physically possible) and did not come back: a counter reset or jump, refusing "
        "to integrate it",
        row=i + 1,
    )


class StreamingUnwrapper:
    """One-sample-at-a-time twin of :func:`unwrap_counts` (identical counts).

    A spike is detected when its sample arrives (the step is implausible) and held at
    the last good count; the next sample confirms it was a spike, or raises.
    """

    __slots__ = ("_limit", "_modulus", "_pending", "_prev", "count", "index", "spikes")

    def __init__(self, axle: Axle, *, sample_rate_hz: float, max_speed_mps: float) -> None:
        check_counter_width(axle, sample_rate_hz, max_speed_mps)
        self._limit = max_step_pulses(axle, sample_rate_hz, max_speed_mps)
        self._modulus = axle.counter_modulus
        self._prev = -1
        self._pending = -1
        self.count = 0
        self.index = -1
        self.spikes = 0

    def push(self, raw: int) -> int:
        """Take one raw reading; return the unwrapped count for this sample."""
        self.index += 1
        raw = int(raw)
        if not 0 <= raw < self._modulus:
            raise InputError(
                f"counter value {raw} outside 0..{self._modulus - 1}", row=self.index + 1
            )
        if self._prev < 0:
            self._prev = raw
            return 0
        if is_dither(self._prev, raw, self._modulus):
            self._pending = -1  # a pulse or two back from the last good value: held
            return self.count
        step = (raw - self._prev) % self._modulus
        if self._pending >= 0:
            # the previous sample was held as a suspected spike.
            self._pending = -1
            if step <= 2 * self._limit:
                self._prev = raw
                self.count += step
                return self.count
            raise CounterGlitchError(
                "counter jumped in one sample beyond what a wheel can do and did not come "
                "back: a counter reset or jump, refusing to integrate it",
                row=self.index,
            )
        if step > self._limit:
            self._pending = raw
            self.spikes += 1
            return self.count
        self._prev = raw
        self.count += step
        return self.count


#: The sample grid's phase follows the rows' times by this share a row
#: (:func:`step_periods`): a row's own jitter moves it by 5 % of that jitter, and a
#: clock 1 % off its rate leaves it 0.2 periods behind the rows.
GRID_FOLLOW = 0.05


def step_periods(dt: NDArray[np.float64], T: float) -> NDArray[np.int64]:
    """The sample periods in each step between rows (at least 1): the whole number
    nearest to the step, or fewer where a grid that follows the rows' times says so.

    Each row is also put on the grid point nearest to it, the grid's phase following the
    rows by :data:`GRID_FOLLOW` of their offset a row; a step counts the fewer of the
    two. A row stamped late (0.3 periods after one 0.25 early: a step of 1.55) is then
    not a missing sample, as rounding the step alone said (a new user's 100 Hz log with
    1.5 ms of timestamp jitter: 94 gaps where none was, 2.2 % of its distance lost, or
    its rate refused as 101.4 Hz at +/-3 ms); and a clock that itself runs irregularly,
    each step up to 20 % off and the times wandering off the grid, is never given a gap
    that no step of 1.5 periods or more shows. The same rule, row by row, in
    :class:`~slipslide.TrainOdometer` (:func:`grid_steps`).
    """
    out = np.empty(dt.size, np.int64)
    grid = np.zeros(2)
    grid_steps(np.ascontiguousarray(dt, dtype=np.float64), float(T), GRID_FOLLOW, out, grid)
    return out


@njit(cache=True, nogil=True)
def grid_steps(dt: NDArray, T: float, follow: float, out: NDArray, grid: NDArray) -> None:
    """:func:`step_periods` into ``out``, from and into ``grid``: the last row's time less
    its grid point and the rows' followed offset from the grid, s (both 0 at the first
    row; a streaming caller keeps them between rows)."""
    offset = grid[0]
    phase = grid[1]
    for k in range(dt.size):
        alone = max(1, int(np.rint(dt[k] / T)))
        x = dt[k] + offset  # from the previous row's grid point to this row
        m = min(alone, max(1, int(np.rint((x - phase) / T))))
        out[k] = m
        offset = x - m * T
        phase += follow * (offset - phase)
    grid[0] = offset
    grid[1] = phase
