"""Library entry points of the batch method: one axle, or every axle of a log file.

:func:`compensate_axle` runs the paper's method (ALGORITHM.md §1, §3-5) over one axle's
counter readings; :func:`compensate_log` reads a log with its axles file and settings
(:func:`read_inputs`, the one reader every command uses) and compensates every axle,
returning a :class:`CompensatedLog` and printing nothing.


Unwrap the counter, then run the compiled per-axle loop
(:func:`slipslide.engine.loop.run_axle`: observer, rolling deviation, intervals opened
and closed with hysteresis, tested and compensated), or the §5 truncation baseline.
:func:`compensate_axle` runs the loop over a whole log and
:class:`~slipslide.Odometer` over one sample at a time, so the two agree bit for bit.
This module turns :class:`~slipslide.Settings` into the engine's parameter record and
the engine's output into an :class:`~slipslide.AxleResult`.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from slipslide.axle import Axle
from slipslide.codes import Reason
from slipslide.compensator.reference import apply_reference
from slipslide.counter import unwrap_counts
from slipslide.engine import layout
from slipslide.engine.loop import run_axle
from slipslide.errors import InputError
from slipslide.io.config import AxlesConfig, read_axles, read_settings
from slipslide.io.logs import Log, read_log
from slipslide.result import AxleResult, Event, event_columns, output_columns
from slipslide.runner import (
    assemble_result,
    check_rate,
    gains_for,
    initial_speed,
    new_engine_state,
    open_event,
)
from slipslide.settings import Settings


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
    state, params, bufs = new_engine_state(settings, sample_rate_hz)
    out, ready = _output_buffer(n)
    table = layout.new_events(256)
    start, n_events = 0, 0
    while start < n:
        # run up to the end of the next block whose memory is mapped
        end = ready(start)
        done, n_events = run_axle(
            counts[:end], axle.pulse_distance_m, start, state, params, bufs, gains, table,
            n_events, out,
        )  # fmt: skip
        start += done
        if n_events == table.shape[0]:
            table = np.concatenate([table, layout.new_events(table.shape[0])])
    events = [Event.from_record(table[j], sample_rate_hz, start_time_s) for j in range(n_events)]
    last = open_event(state, n, sample_rate_hz, start_time_s)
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


@dataclass(frozen=True, kw_only=True)
class LogInputs:
    """What :func:`read_inputs` read: the axles file, the settings and the log.

    Attributes
    ----------
    log_path, axles_path : str
    config : AxlesConfig
        The axles file (axles, its rate, its ``[settings]`` table).
    settings : Settings
        The axles file's settings, then the settings file's, then the method and preset.
    log : Log
        The log on a uniform grid (time, counters, the rows each sample came from).
    warnings : tuple of str
        What the reader repaired (duplicated rows, short gaps), one line each.
    """

    log_path: str
    axles_path: str
    config: AxlesConfig
    settings: Settings
    log: Log
    warnings: tuple[str, ...] = ()


def read_settings_for(
    config: AxlesConfig,
    settings_file: str | None = None,
    method: str | None = None,
    preset: str | None = None,
) -> Settings:
    """Settings from the axles file's table, overridden by a settings file, a method and
    a preset (in that order of precedence, lowest first)."""
    values = dict(config.settings)
    if settings_file:
        values.update(read_settings(settings_file))
    if method:
        values["method"] = method
    if preset:
        values["preset"] = preset
    return Settings.from_mapping(values, file=settings_file)


def read_inputs(
    log_path: str | Path,
    axles_path: str | Path,
    *,
    settings_file: str | Path | None = None,
    method: str | None = None,
    preset: str | None = None,
) -> LogInputs:
    """Read an axles file, the settings and a log: the one way every command reads them.

    Every problem is an :class:`~slipslide.InputError` naming the file (and row, field).
    """
    log_file, axles_file = str(log_path), str(axles_path)
    settings_name = None if settings_file is None else str(settings_file)
    config = read_axles(axles_file)
    settings = read_settings_for(config, settings_name, method, preset)
    if settings.reference_axle and settings.reference_axle not in config.axles:
        raise InputError(
            f"no axle '{settings.reference_axle}' in {axles_file} "
            f"(axles: {', '.join(config.axles)})",
            file=settings_name or axles_file,
            field="settings.reference_axle",
        )
    log = read_log(
        log_file, config.axles, sample_rate_hz=config.sample_rate_hz, max_gap_s=settings.max_gap_s
    )
    return LogInputs(
        log_path=log_file,
        axles_path=axles_file,
        config=config,
        settings=settings,
        log=log,
        warnings=tuple(log.warnings),
    )


@dataclass(frozen=True, kw_only=True, eq=False)
class CompensatedLog:
    """Every axle of a log, compensated (:func:`compensate_log`).

    Attributes
    ----------
    log_path : str
    time_s : ndarray
        Time of each sample, s (the log's grid).
    axles : dict of str to AxleResult
        Per axle, in the axles file's order.
    settings : Settings
        The settings the axles ran with.
    warnings : tuple of str
        Everything worth a user's attention, one line each (repairs of the log, counter
        spikes, intervals still open at the end, a hint when nothing was accepted).
    inputs : LogInputs
        What was read.
    """

    log_path: str
    time_s: NDArray[np.float64]
    axles: dict[str, AxleResult]
    settings: Settings
    warnings: tuple[str, ...]
    inputs: LogInputs

    def columns(self) -> dict[str, Any]:
        """The output file's columns: ``time_s`` and six per axle."""
        return output_columns(self.time_s, self.axles)

    def event_columns(self) -> dict[str, Any]:
        """The events file's columns: one row per interval of every axle."""
        return event_columns(self.axles)

    def summary(self) -> dict[str, dict[str, Any]]:
        """Per-axle figures (:meth:`AxleResult.summary`)."""
        return {name: r.summary() for name, r in self.axles.items()}


def compensate_log(
    log_path: str | Path,
    axles_path: str | Path,
    *,
    settings_file: str | Path | None = None,
    method: str | None = None,
    preset: str | None = None,
) -> CompensatedLog:
    """Read a log and its axles file and compensate every axle (``slipslide compensate``).

    Parameters
    ----------
    log_path : str or Path
        The log: CSV, or Parquet when it ends in ``.parquet``.
    axles_path : str or Path
        The axles TOML file (with an optional ``[settings]`` table).
    settings_file : str or Path, optional
        A settings TOML whose keys override the axles file's.
    method : {"paper", "truncation", "raw"}, optional
        Overrides the settings' method.
    preset : str, optional
        A name of :data:`slipslide.settings.PRESETS`; the files' keys override it.

    Returns
    -------
    CompensatedLog
        Nothing is printed: what a user should see is in ``warnings``.

    Raises
    ------
    InputError
        For any bad input, naming the file, row and field.
    """
    inputs = read_inputs(
        log_path, axles_path, settings_file=settings_file, method=method, preset=preset
    )
    log, settings, config = inputs.log, inputs.settings, inputs.config
    log_file = inputs.log_path
    warnings = list(inputs.warnings)

    def one(name: str) -> AxleResult:
        try:
            return compensate_axle(
                log.counters[name],
                config.axles[name],
                log.sample_rate_hz,
                settings,
                start_time_s=float(log.time_s[0]),
            )
        except InputError as exc:
            row = log.row_of(exc.row - 1) if exc.row is not None else None
            raise InputError(exc.message, file=log_file, row=row, field=name) from None

    # the compiled loop releases the GIL: axles run in parallel threads
    names = list(config.axles)
    if len(names) > 1:
        with ThreadPoolExecutor(max_workers=min(len(names), os.cpu_count() or 1)) as pool:
            computed = list(pool.map(one, names))
    else:
        computed = [one(n) for n in names]
    results: dict[str, AxleResult] = {}
    for name, result in zip(names, computed, strict=True):
        if result.spikes.size:
            rows = [log.row_of(int(i)) for i in result.spikes[:5]]
            warnings.append(
                f"{log_file}: axle '{name}': {result.spikes.size} one-sample counter spike(s) "
                f"(rows {', '.join(str(r) for r in rows)}"
                f"{', ...' if result.spikes.size > 5 else ''})"
                " held at the last good count"
            )
        still_open = [e for e in result.events if e.reason == Reason.OPEN_AT_END]
        if still_open:
            warnings.append(
                f"{log_file}: axle '{name}': an interval from {still_open[0].start_s:.2f} s is "
                "still open at the end of the log and was not compensated"
            )
        results[name] = result
    intervals = [e for r in results.values() for e in r.events]
    if (
        settings.method == "paper"
        and settings.onset == "crossing"
        and len(intervals) >= 3
        and not any(e.accepted for e in intervals)
    ):
        warnings.append(
            f"{log_file}: none of {len(intervals)} intervals was accepted with the paper's "
            "reading of the start index (the wheel is usually off its speed there already: "
            "README, Table I); --preset recommended searches back for the onset"
        )
    if settings.reference_axle:
        results = apply_reference(
            results, settings.reference_axle, settings.reference_tolerance_mps
        )
    return CompensatedLog(
        log_path=log_file,
        time_s=log.time_s,
        axles=results,
        settings=settings,
        warnings=tuple(warnings),
        inputs=inputs,
    )
