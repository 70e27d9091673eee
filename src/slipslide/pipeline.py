"""The whole per-axle pipeline, batch form (ALGORITHM.md §1, §3-5).

Unwrap the counter, observe speed and acceleration (§3), take the rolling deviation,
open and close intervals with hysteresis, test and compensate them (§4), integrate the
distance, or run the §5 truncation baseline. :func:`pipeline_run` is the one compiled
loop of all of it; :func:`compensate_axle` runs it over a whole log and
:class:`~slipslide.Odometer` over one sample at a time, so the two agree bit for bit.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from slipslide import _state as S
from slipslide.axle import Axle
from slipslide.compensator.interpolation import hermite_intervals, interpolate_intervals
from slipslide.compensator.kernel import close_interval
from slipslide.compensator.truncation import truncate_acceleration
from slipslide.counter import unwrap_counts
from slipslide.detector.kernel import open_interval, rolling_std_update
from slipslide.errors import InputError
from slipslide.observer.kernel import observer_step
from slipslide.observer.model import ObserverGains, observer_gains
from slipslide.result import AxleResult, Event
from slipslide.settings import Settings


@njit(cache=True, nogil=True)
def pipeline_run(
    counts: NDArray[np.int64],
    scale: float,
    offset: int,
    f: NDArray[np.float64],
    i: NDArray[np.int64],
    bufs: NDArray[np.float64],
    gains: NDArray[np.float64],
    events: NDArray[np.float64],
    n_events: int,
    out: NDArray[np.float64],
) -> tuple[int, int]:
    """Run every step over ``counts[offset:]`` (the next samples of the stream), in place.

    The measurement is ``y = count * scale`` (pulses times ``c/P``). The state comes from
    ``f``/``i`` (sample ``i[I_K]`` is ``counts[offset]``) and goes back there; inside the
    loop it lives in scalars. ``out[:, offset + j]`` gets speed, acceleration, deviation,
    raw distance and distance. Decided intervals are appended to ``events`` from row
    ``n_events``; when it is full the run stops early. Returns ``(samples done,
    n_events)``. The batch path calls this once for a whole log, the
    streaming Odometer once per sample: one implementation, so they agree bit for bit.
    """
    # parameters
    T = f[S.P_T]
    start_threshold = f[S.P_START]
    end_threshold = f[S.P_END]
    band = f[S.P_BAND]
    min_speed = f[S.P_MIN_SPEED]
    window = i[S.Q_N]
    detect = i[S.Q_DETECT] == 1
    search_back = i[S.Q_ONSET] == 1
    average = i[S.Q_END_AVG]
    last_gain = gains.shape[0] - 1
    capacity = events.shape[0]
    # state
    x0 = f[S.F_X]
    x1 = f[S.F_X + 1]
    x2 = f[S.F_X + 2]
    x3 = f[S.F_X + 3]
    s1 = f[S.F_S1]
    s2 = f[S.F_S2]
    shift = f[S.F_SHIFT]
    draw = f[S.F_DRAW]
    sum_a = f[S.F_SUM_A]
    sum_v = f[S.F_SUM_V]
    v1 = f[S.F_V1]
    a1 = f[S.F_A1]
    corr = f[S.F_CORRECTION]
    a1m = f[S.F_A1_MEAN]
    a1lo = f[S.F_A1_MIN]
    a1hi = f[S.F_A1_MAX]
    k = i[S.I_K]
    flag = i[S.I_FLAG]
    k1 = i[S.I_K1]
    last_exc = i[S.I_LAST_EXC]
    filled = i[S.I_FILLED]
    since = i[S.I_SINCE_RESEED]
    last_k2 = i[S.I_LAST_K2]
    pos = i[S.I_POS]
    event = np.empty(S.E_SIZE)
    done = 0
    for j in range(offset, counts.shape[0]):
        # Step 1: observer
        g = min(k, last_gain)
        y = counts[j] * scale
        x0, x1, x2, x3 = observer_step(
            x0, x1, x2, x3, y, gains[g, 0], gains[g, 1], gains[g, 2], gains[g, 3], T
        )
        v = x1
        a = x2
        bufs[0, pos] = a
        bufs[1, pos] = v
        # Step 2: rolling deviation
        s, s1, s2, shift, filled, since = rolling_std_update(
            s1, s2, shift, filled, since, bufs, pos, a, window
        )
        decided = False
        if detect:
            if flag == 0:
                # Step 3
                if s > start_threshold and v >= min_speed:
                    k1, last_exc, sum_a, sum_v, v1, a1, a1m, a1lo, a1hi = open_interval(
                        bufs, k, filled, last_k2, window, band, search_back, average
                    )
                    flag = 1
            else:
                sum_a += a
                sum_v += v
                if abs(a) > band:
                    last_exc = k
                # Step 4, then 5-6 inside close_interval
                if s < end_threshold:
                    applied, last_k2 = close_interval(
                        bufs,
                        k,
                        k1,
                        last_exc,
                        sum_a,
                        sum_v,
                        v1,
                        a1,
                        a1m,
                        a1lo,
                        a1hi,
                        f,
                        i,
                        event,
                    )
                    corr += applied
                    flag = 0
                    decided = True
        # Step 7: Euler integration; corrections count from the sample they are decided at
        out[0, j] = v
        out[1, j] = a
        out[2, j] = s
        out[3, j] = draw
        out[4, j] = draw + corr
        draw = draw + T * v
        pos = pos + 1 if pos < window else 0
        k += 1
        done = j + 1 - offset
        if decided:
            events[n_events, :] = event
            n_events += 1
            if n_events == capacity:
                break
    f[S.F_X] = x0
    f[S.F_X + 1] = x1
    f[S.F_X + 2] = x2
    f[S.F_X + 3] = x3
    f[S.F_S1] = s1
    f[S.F_S2] = s2
    f[S.F_SHIFT] = shift
    f[S.F_DRAW] = draw
    f[S.F_SUM_A] = sum_a
    f[S.F_SUM_V] = sum_v
    f[S.F_V1] = v1
    f[S.F_A1] = a1
    f[S.F_CORRECTION] = corr
    f[S.F_A1_MEAN] = a1m
    f[S.F_A1_MIN] = a1lo
    f[S.F_A1_MAX] = a1hi
    i[S.I_K] = k
    i[S.I_FLAG] = flag
    i[S.I_K1] = k1
    i[S.I_LAST_EXC] = last_exc
    i[S.I_FILLED] = filled
    i[S.I_SINCE_RESEED] = since
    i[S.I_LAST_K2] = last_k2
    i[S.I_POS] = pos
    return done, n_events


def new_kernel_state(
    settings: Settings, sample_rate_hz: float
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """Fresh state arrays with the parameters filled in, and the ring buffers."""
    f, i, bufs = S.new_state(settings.window_samples)
    f[S.F_X + 1] = settings.initial_speed_mps
    f[S.P_T] = 1.0 / sample_rate_hz
    f[S.P_START] = settings.start_threshold_mps2
    f[S.P_END] = settings.end_threshold_mps2
    f[S.P_BAND] = settings.quiet_band_mps2
    f[S.P_TOL0] = settings.acceptance_tolerance_mps2
    f[S.P_TOL1] = settings.acceptance_tolerance_growth_mps3
    f[S.P_MAX_CORR] = settings.max_correction_mps
    f[S.P_MAX_INTERVAL] = settings.max_interval_s
    f[S.P_ENDPOINT_TOL] = settings.endpoint_tolerance_mps2
    f[S.P_MAX_CHORD] = settings.max_chord_error_m
    f[S.P_MIN_SPEED] = settings.min_speed_mps
    i[S.Q_N] = settings.window_samples
    i[S.Q_ONSET] = 1 if settings.onset == "search-back" else 0
    i[S.Q_END] = 1 if settings.end == "last-excursion" else 0
    i[S.Q_ACCEPT] = 1 if settings.acceptance == "edges" else 0
    i[S.Q_GUARD] = settings.end_guard_samples
    i[S.Q_DETECT] = 1 if settings.method == "paper" else 0
    i[S.Q_END_AVG] = settings.end_average_samples
    i[S.Q_HERMITE] = 1 if settings.interpolation == "hermite" else 0
    return f, i, bufs


def gains_for(axle: Axle, sample_rate_hz: float, settings: Settings) -> ObserverGains:
    """The observer gains these settings ask for (cached per parameter set)."""
    return _gains_cached(
        1.0 / sample_rate_hz,
        settings.jerk_rate_std_mps4,
        axle.pulse_distance_m,
        settings.observer_start == "rest",
    )


_GAIN_CACHE: dict[tuple[float, float, float, bool], ObserverGains] = {}


def _gains_cached(T: float, sigma: float, quantum: float, from_rest: bool) -> ObserverGains:
    key = (T, sigma, quantum, from_rest)
    gains = _GAIN_CACHE.get(key)
    if gains is None:
        if len(_GAIN_CACHE) > 64:
            _GAIN_CACHE.clear()
        gains = observer_gains(T, sigma, quantum, from_rest=from_rest)
        _GAIN_CACHE[key] = gains
    return gains


def event_from_row(row: NDArray[np.float64], sample_rate_hz: float, start_time_s: float) -> Event:
    """An :class:`Event` from one row of the compiled kernel's event table."""
    k1 = int(row[S.E_K1])
    k2 = int(row[S.E_K2])
    T = 1.0 / sample_rate_hz
    return Event(
        start_index=k1,
        end_index=k2,
        decided_index=int(row[S.E_CLOSE]),
        start_s=start_time_s + k1 * T,
        end_s=start_time_s + k2 * T,
        duration_s=(k2 - k1) * T,
        accepted=bool(row[S.E_ACCEPTED]),
        correction_m=float(row[S.E_CORRECTION]),
        slope_mps2=float(row[S.E_SLOPE]),
        reference_mps2=float(row[S.E_REFERENCE]),
        tolerance_mps2=float(row[S.E_TOLERANCE]),
        reason=S.REASONS[int(row[S.E_REASON])],
        start_accel_mps2=float(row[S.E_A1]),
        end_accel_mps2=float(row[S.E_A2]),
    )


def open_event(
    f: NDArray[np.float64],
    i: NDArray[np.int64],
    n: int,
    sample_rate_hz: float,
    start_time_s: float,
) -> Event | None:
    """The interval still open after ``n`` samples, reported and not compensated."""
    if i[S.I_FLAG] != 1 or n == 0:
        return None
    row = np.zeros(S.E_SIZE)
    row[S.E_K1] = i[S.I_K1]
    row[S.E_K2] = n - 1
    row[S.E_CLOSE] = n - 1
    row[S.E_CORRECTION] = 0.0
    row[S.E_SLOPE] = math.nan
    row[S.E_REFERENCE] = math.nan
    row[S.E_TOLERANCE] = math.nan
    row[S.E_REASON] = S.R_OPEN_AT_END
    row[S.E_A1] = math.nan
    row[S.E_A2] = math.nan
    return event_from_row(row, sample_rate_hz, start_time_s)


def assemble_result(
    *,
    axle: Axle,
    settings: Settings,
    sample_rate_hz: float,
    start_time_s: float,
    speed: NDArray[np.float64],
    accel: NDArray[np.float64],
    deviation: NDArray[np.float64],
    distance_raw: NDArray[np.float64],
    distance: NDArray[np.float64],
    events: list[Event],
    spikes: NDArray[np.int64],
) -> AxleResult:
    """Build the result from per-sample outputs and decided events (batch and stream)."""
    n = speed.size
    slip = np.zeros(n, np.uint8)
    for e in events:
        slip[e.start_index : e.end_index + 1] = 1
    if settings.method == "truncation":
        baseline = truncate_acceleration(
            accel,
            float(speed[0]) if n else 0.0,
            1.0 / sample_rate_hz,
            settings.max_accel_mps2,
            settings.max_decel_mps2,
        )
        speed_out = baseline.speed_mps
        distance = baseline.distance_m
        slip = baseline.truncated.astype(np.uint8)
    else:
        if settings.interpolation == "hermite":
            cubic = [
                (e.start_index, e.end_index, e.start_accel_mps2, e.end_accel_mps2)
                for e in events
                if e.accepted
            ]
            speed_out = hermite_intervals(speed, cubic, 1.0 / sample_rate_hz)
        else:
            accepted = [(e.start_index, e.end_index) for e in events if e.accepted]
            speed_out = interpolate_intervals(speed, accepted)
    return AxleResult(
        distance_m=distance,
        distance_raw_m=distance_raw,
        speed_mps=speed_out,
        speed_raw_mps=speed,
        accel_mps2=accel,
        accel_std_mps2=deviation,
        slip=slip,
        events=events,
        spikes=spikes,
        sample_rate_hz=sample_rate_hz,
        start_time_s=start_time_s,
        axle=axle,
        settings=settings,
    )


def compensate_counts(
    counts: NDArray[np.int64],
    axle: Axle,
    sample_rate_hz: float,
    settings: Settings,
    *,
    start_time_s: float = 0.0,
    spikes: NDArray[np.int64] | None = None,
) -> AxleResult:
    """Run the pipeline on unwrapped pulse counts (pulses since the first sample)."""
    counts = np.ascontiguousarray(counts, dtype=np.int64)
    n = counts.size
    if settings.observer_start == "moving":
        settings = settings.replace(
            initial_speed_mps=initial_speed(counts, axle.pulse_distance_m, sample_rate_hz)
        )
    gains = gains_for(axle, sample_rate_hz, settings).table
    f, i, bufs = new_kernel_state(settings, sample_rate_hz)
    out, ready = _output_buffer(n)
    table = np.empty((256, S.E_SIZE))
    start, n_events = 0, 0
    while start < n:
        # run up to the end of the next block whose memory is mapped
        end = ready(start)
        done, n_events = pipeline_run(
            counts[:end], axle.pulse_distance_m, start, f, i, bufs, gains, table, n_events, out
        )
        start += done
        if n_events == table.shape[0]:
            table = np.concatenate([table, np.empty_like(table)])
    events = [event_from_row(table[j], sample_rate_hz, start_time_s) for j in range(n_events)]
    last = open_event(f, i, n, sample_rate_hz, start_time_s)
    if last is not None:
        events.append(last)
    return assemble_result(
        axle=axle,
        settings=settings,
        sample_rate_hz=sample_rate_hz,
        start_time_s=start_time_s,
        speed=out[0],
        accel=out[1],
        deviation=out[2],
        distance_raw=out[3],
        distance=out[4],
        events=events,
        spikes=np.zeros(0, np.int64) if spikes is None else spikes,
    )


#: Samples per block of the output buffer mapped ahead of the compiled loop.
_BLOCK = 1 << 16


def _output_buffer(n: int) -> tuple[NDArray[np.float64], Callable[[int], int]]:
    """The ``(5, n)`` output array and ``ready(start)``: the end of the block at ``start``,
    once its pages are mapped.

    Fresh memory costs the kernel a page fault (and a page of zeros) on first write:
    about 10 ns of the loop's 20-30 ns per sample. For long logs a helper thread writes
    the blocks ahead of the loop, so the faults are taken on the other core; the loop
    only ever enters blocks the helper has finished, so it never overwrites a result.
    """
    out = np.empty((5, n))
    if n < 8 * _BLOCK:
        return out, lambda start: n
    starts = range(0, n, _BLOCK)
    done = [threading.Event() for _ in starts]

    def touch() -> None:
        for event, a in zip(done, starts, strict=True):
            out[:, a : a + _BLOCK] = 0.0
            event.set()

    threading.Thread(target=touch, name="slipslide-prefault", daemon=True).start()

    def ready(start: int) -> int:
        block = start // _BLOCK
        done[block].wait()
        return min(n, (block + 1) * _BLOCK)

    return out, ready


def initial_speed(
    counts: NDArray[np.int64], pulse_distance_m: float, sample_rate_hz: float, seconds: float = 1.0
) -> float:
    """Least-squares speed over the first ``seconds`` of counts, m/s (>= 0).

    Examples
    --------
    >>> round(initial_speed(np.arange(0, 300, 2), 0.05, 100.0), 6)
    10.0
    """
    m = int(min(counts.size, max(2, round(seconds * sample_rate_hz))))
    if m < 2:
        return 0.0
    t = np.arange(m) / sample_rate_hz
    y = counts[:m].astype(np.float64) * pulse_distance_m
    slope = float(np.polyfit(t, y, 1)[0])
    return max(slope, 0.0)


def check_rate(sample_rate_hz: float) -> float:
    if isinstance(sample_rate_hz, bool) or not isinstance(sample_rate_hz, int | float):
        raise InputError(f"must be a number, got {sample_rate_hz!r}", field="sample_rate_hz")
    if not (sample_rate_hz > 0 and math.isfinite(sample_rate_hz)):
        raise InputError(f"must be > 0 Hz, got {sample_rate_hz}", field="sample_rate_hz")
    return float(sample_rate_hz)


def compensate_axle(
    counts: ArrayLike,
    axle: Axle,
    sample_rate_hz: float = 100.0,
    settings: Settings | None = None,
    *,
    start_time_s: float = 0.0,
) -> AxleResult:
    """Speed, acceleration and slip/slide-compensated distance of one axle.

    Parameters
    ----------
    counts : array_like of int
        Raw counter readings (wrapping modulo ``2**axle.counter_bits``), one per sample
        at a uniform rate.
    axle : Axle
    sample_rate_hz : float
        Sampling rate ``1/T``, Hz (paper: 100).
    settings : Settings, optional
        Defaults to ``Settings()``; ``settings.method`` picks the paper's algorithm, the
        truncation baseline or the observer alone.
    start_time_s : float
        Time of the first sample, s (for the events' times).

    Returns
    -------
    AxleResult

    Examples
    --------
    >>> import numpy as np
    >>> from slipslide import Axle, compensate_axle
    >>> axle = Axle(circumference_m=3.0)
    >>> t = np.arange(9000) / 100.0                # from rest, smoothly, to 4.6 m/s
    >>> v = np.where(t < 40, 2.3 * (1 - np.cos(np.pi * t / 40)), 4.6)
    >>> d = np.cumsum(v) / 100.0
    >>> raw = np.floor(d / axle.pulse_distance_m).astype(int) % 65536
    >>> r = compensate_axle(raw, axle)
    >>> round(float(r.speed_mps[-1]), 1), [e.accepted for e in r.events]
    (4.6, [])
    """
    settings = Settings() if settings is None else settings
    rate = check_rate(sample_rate_hz)
    unwrapped = unwrap_counts(
        counts, axle, sample_rate_hz=rate, max_speed_mps=settings.max_speed_mps
    )
    return compensate_counts(
        unwrapped.counts,
        axle,
        rate,
        settings,
        start_time_s=start_time_s,
        spikes=unwrapped.spikes,
    )
