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

import contextlib
import dataclasses
import re
import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from slipslide.axle import Axle
from slipslide.codes import Reason
from slipslide.compensator.reference import apply_reference
from slipslide.counter import Unwrapped, unwrap_counts
from slipslide.engine import layout
from slipslide.engine.loop import run_axle
from slipslide.errors import InputError
from slipslide.fusion import FusionResult, FusionSettings, fuse
from slipslide.fusion.checks import accelerometer_check_arrays, disagreement_warning
from slipslide.fusion.estimator import REFERENCE_LINE_HEAD
from slipslide.io.config import (
    AxlesConfig,
    per_axle_values,
    read_axles,
    read_fusion_settings,
    read_settings,
)
from slipslide.io.logs import Log, read_signal
from slipslide.io.memory import run_bytes_per_sample
from slipslide.io.speeds import read_log
from slipslide.observer.model import SPEED_GAIN_ROWS, speed_gains
from slipslide.observer.start import AT_REST, Start
from slipslide.result import AxleResult, Event, event_columns, output_columns
from slipslide.runner import (
    assemble_result,
    check_rate,
    engine_params,
    gains_for,
    new_engine_state,
    observer_start,
    open_event,
)
from slipslide.segments import (
    FusedEnd,
    FusedOffsets,
    compensate_segments,
    compensate_speed_segments,
    filled_widths,
    fused_break,
    fused_wrap_warnings,
    gap_pulses,
    gap_steps,
    part_settings,
    short_part_message,
)
from slipslide.settings import Settings
from slipslide.threads import available_threads
from slipslide.vehicle import Vehicle, no_vehicle_message


def compensate_counts(
    counts: NDArray[np.int64],
    axle: Axle,
    sample_rate_hz: float,
    settings: Settings,
    *,
    start_time_s: float = 0.0,
    spikes: NDArray[np.int64] | None = None,
    vehicle: Vehicle | None = None,
) -> AxleResult:
    """Run the pipeline on unwrapped pulse counts (pulses since the first sample)."""
    counts = np.ascontiguousarray(counts, dtype=np.int64)
    begin = observer_start(counts, axle, sample_rate_hz, settings)
    gains = gains_for(axle, sample_rate_hz, settings, begin).table
    return _run_engine(
        counts, axle.pulse_distance_m, False, gains, axle, sample_rate_hz, settings,
        start_time_s=start_time_s, spikes=spikes, vehicle=vehicle, begin=begin,
    )  # fmt: skip


def compensate_speeds(
    speed_mps: ArrayLike,
    axle: Axle,
    sample_rate_hz: float,
    settings: Settings | None = None,
    *,
    start_time_s: float = 0.0,
    vehicle: Vehicle | None = None,
) -> AxleResult:
    """The paper's method (or the observer alone) on a speed channel.

    Parameters
    ----------
    speed_mps : array_like of float
        The axle's speed, m/s, one value per sample of a uniform grid; NaN where the
        channel had no message (the observer predicts there without a measurement).
    axle : Axle
        A speed channel (``signal`` ``speed_mps`` or ``speed_kmh``): its resolution and
        noise give the measurement variance.
    sample_rate_hz : float
    settings : Settings, optional

    Returns
    -------
    AxleResult
        As for a counter; the raw distance is the integral of the estimated speed.

    Examples
    --------
    >>> import numpy as np
    >>> from slipslide import Axle
    >>> axle = Axle(signal="speed_kmh", resolution=0.1)
    >>> v = np.full(3000, 10.0)                 # 10 m/s for 30 s at 100 Hz
    >>> v[1::2] = np.nan                        # a message every other sample
    >>> r = compensate_speeds(v, axle, 100.0)
    >>> round(float(r.distance_raw_m[-1]), 6)
    299.9
    """
    settings = Settings() if settings is None else settings
    rate = check_rate(sample_rate_hz)
    z = np.ascontiguousarray(speed_mps, dtype=np.float64)
    if not axle.is_speed:
        raise InputError(f"axle '{axle.name}' is a counter, not a speed channel", field="signal")
    known = np.flatnonzero(np.isfinite(z))
    if known.size == 0:
        raise InputError("no speed value (every sample is empty)", field=axle.name)
    gains = speed_gains_for(axle, rate, settings, _longest_empty_run(z))
    # the speed is measured: the observer starts at the first message's speed (a log
    # that starts while moving needs no setting; negative when running in reverse)
    return _run_engine(
        z, 1.0, True, gains, axle, rate, settings, start_time_s=start_time_s,
        initial_speed_mps=float(z[known[0]]), vehicle=vehicle,
    )  # fmt: skip


def _longest_empty_run(z: NDArray[np.float64]) -> int:
    """The most consecutive NaN samples of ``z``."""
    empty = np.isnan(z)
    if not empty.any():
        return 0
    edges = np.diff(empty.astype(np.int8), prepend=0, append=0)
    return int((np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)).max())


def speed_gains_for(
    axle: Axle, sample_rate_hz: float, settings: Settings, longest_empty: int
) -> NDArray[np.float64]:
    """A speed channel's gain table, rows up to ``longest_empty`` empty samples (cached)."""
    rows = min(longest_empty + 1, SPEED_GAIN_ROWS)
    return _speed_gains_cached(
        1.0 / sample_rate_hz, settings.jerk_rate_std_mps4, axle.speed_variance, rows
    )


@lru_cache(maxsize=64)
def _speed_gains_cached(T: float, sigma: float, variance: float, rows: int) -> NDArray[np.float64]:
    table = speed_gains(T, sigma, variance, rows)
    table.setflags(write=False)
    return table


def _run_engine(
    values: NDArray,
    scale: float,
    speed: bool,
    gains: NDArray[np.float64],
    axle: Axle,
    sample_rate_hz: float,
    settings: Settings,
    *,
    start_time_s: float,
    spikes: NDArray[np.int64] | None = None,
    initial_speed_mps: float | None = None,
    vehicle: Vehicle | None = None,
    begin: Start = AT_REST,
) -> AxleResult:
    """The compiled per-axle loop over a whole log, block by block (see module)."""
    n = values.size
    quantum = axle.pulse_distance_m if not speed else 0.0
    state, params, bufs = new_engine_state(settings, sample_rate_hz, vehicle, quantum, begin)
    if initial_speed_mps is not None:
        state[0]["v"] = initial_speed_mps
    out, ready = _output_buffer(n)
    table = layout.new_events(256)
    start, n_events = 0, 0
    while start < n:
        # run up to the end of the next block whose memory is mapped
        end = ready(start)
        done, n_events = run_axle(
            values[:end], scale, start, state, params, bufs, gains, table, n_events, out, speed
        )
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
    vehicle: Vehicle | None = None,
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
    vehicle : Vehicle, optional
        The train's acceleration limits for Step 5's size guard (the axles file's
        ``[vehicle]`` table); default :class:`~slipslide.vehicle.Vehicle`, the most
        permissive class.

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
        vehicle=vehicle,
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
    method: str = "paper"
    fusion: FusionSettings = dataclasses.field(default_factory=FusionSettings)
    accel_mps2: NDArray[np.float64] | None = None


def settings_table(config: AxlesConfig, settings_file: str | None = None) -> dict[str, Any]:
    """The settings keys as written: the axles file's table, a settings file's over it."""
    values = dict(config.settings)
    if settings_file:
        values.update(read_settings(settings_file))
    return values


def read_settings_for(
    config: AxlesConfig,
    settings_file: str | None = None,
    method: str | None = None,
    preset: str | None = None,
) -> Settings:
    """Settings from the axles file's table, overridden by a settings file, a method and
    a preset (in that order of precedence, lowest first)."""
    values = settings_table(config, settings_file)
    if method:
        values["method"] = method
    if preset:
        values["preset"] = preset
    return Settings.from_mapping(per_axle_values(values), file=settings_file)


#: settings keys that only the paper's per-axle method reads (its Steps 3-6): with the
#: fusion they change nothing
PAPER_ONLY = frozenset(
    {
        "window_s",
        "min_speed_mps",
        "start_threshold_mps2",
        "end_threshold_mps2",
        "onset",
        "end",
        "quiet_band_mps2",
        "end_guard_s",
        "acceptance",
        "interpolation",
        "acceptance_tolerance_mps2",
        "acceptance_tolerance_growth_mps3",
        "max_correction_mps",
        "endpoint_tolerance_mps2",
        "max_chord_error_m",
        "end_average_s",
        "max_interval_s",
    }
)


@dataclass(frozen=True, kw_only=True)
class RunSettings:
    """What :func:`read_run_settings` read: everything of a run but the log.

    Attributes
    ----------
    config : AxlesConfig
    method : str
        The log's method (:func:`resolve_method`): ``fusion`` or a per-axle method.
    settings : Settings
        The per-axle settings (method ``raw`` under the fusion).
    fusion : FusionSettings
        The axles file's ``[fusion]`` table with a settings file's over it.
    settings_file : str or None
    warnings : tuple of str
        What the settings imply that a user should know (a preset that picks the paper's
        method, paper-only keys the fusion ignores).
    """

    config: AxlesConfig
    method: str
    settings: Settings
    fusion: FusionSettings
    settings_file: str | None
    warnings: tuple[str, ...] = ()


def read_run_settings(
    log_file: str,
    axles_file: str,
    *,
    settings_file: str | Path | None = None,
    method: str | None = None,
    preset: str | None = None,
) -> RunSettings:
    """The axles file and the settings of a run, checked, with their warnings: the one
    reading of them for the whole-log path (:func:`read_inputs`) and the chunked one
    (:func:`slipslide.chunked.compensate_chunked`)."""
    settings_name = None if settings_file is None else str(settings_file)
    config = read_axles(axles_file)
    log_method = resolve_method(config, settings_name, method, preset)
    implied: tuple[str, ...] = ()
    if preset and method is None and log_method == "paper":
        implied = (
            f"{log_file}: --preset {preset} is a starting point of the paper's per-axle "
            "method: running --method paper (the fusion, the default, has no presets)",
        )
    if log_method == "fusion":
        ignored = sorted(k for k in settings_table(config, settings_name) if k in PAPER_ONLY)
        if ignored:
            sets, them = ("sets", "it") if len(ignored) == 1 else ("set", "them")
            implied += (
                f"{settings_name or axles_file}: {', '.join(ignored)} {sets} the paper's "
                f"per-axle method only: the fusion (the default) ignores {them} (--method "
                f"paper uses {them}; the fusion's settings go in a [fusion] table)",
            )
    if config.vehicle is None and log_method in ("fusion", "paper"):
        implied += (no_vehicle_message(axles_file),)
    # the fusion's per-axle columns are the observer alone (method "raw")
    per_axle = "raw" if log_method == "fusion" else log_method
    settings = read_settings_for(config, settings_name, per_axle, preset)
    fusion_table = dict(config.fusion)
    fusion_file = axles_file
    if settings_name:
        extra = read_fusion_settings(settings_name)
        if extra:
            fusion_table.update(extra)
            fusion_file = settings_name
    fusion_settings = FusionSettings.from_mapping(fusion_table, file=fusion_file)
    if settings.reference_axle and settings.reference_axle not in config.axles:
        raise InputError(
            f"no axle '{settings.reference_axle}' in {axles_file} "
            f"(axles: {', '.join(config.axles)})",
            file=settings_name or axles_file,
            field="settings.reference_axle",
        )
    return RunSettings(
        config=config,
        method=log_method,
        settings=settings,
        fusion=fusion_settings,
        settings_file=settings_name,
        warnings=implied,
    )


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
    run = read_run_settings(
        log_file, axles_file, settings_file=settings_file, method=method, preset=preset
    )
    config, log_method, settings = run.config, run.method, run.settings
    settings_name = run.settings_file
    log = read_log(
        log_file,
        config.axles,
        columns=config.columns,
        sample_rate_hz=config.sample_rate_hz,
        max_gap_s=settings.max_gap_s,
        max_speed_mps=settings.max_speed_mps,
        bytes_per_sample=run_bytes_per_sample(len(config.axles), fused=log_method == "fusion"),
    )
    try:  # durations that are too short for this log's rate, named against the settings
        engine_params(settings, log.sample_rate_hz)
    except InputError as exc:
        raise InputError(
            exc.message, file=settings_name or axles_file, field=f"settings.{exc.field}"
        ) from None
    accel = None
    if config.accelerometer is not None:
        accel = config.accelerometer.sign * read_signal(log_file, config.accelerometer.column, log)
    return LogInputs(
        log_path=log_file,
        axles_path=axles_file,
        config=config,
        settings=settings,
        log=log,
        warnings=tuple(log.warnings) + run.warnings,
        method=log_method,
        fusion=run.fusion,
        accel_mps2=accel,
    )


#: What ``compensate`` can run over a log: the fused train odometry (the default,
#: ALGORITHM.md section 8) or one of the per-axle methods of :class:`Settings`.
METHODS = ("fusion", *Settings.choices("method"))


def resolve_method(
    config: AxlesConfig,
    settings_file: str | None = None,
    method: str | None = None,
    preset: str | None = None,
) -> str:
    """The log's method: ``method``, else the settings files' ``method`` key, else the
    paper's method when a preset of it is named, else the fusion."""
    if method is None:
        table = settings_table(config, settings_file)
        default = "paper" if (preset or table.get("preset")) else "fusion"
        method = table.get("method", default)
    if method not in METHODS:
        raise InputError(
            f"unknown method {method!r} (known: {', '.join(METHODS)})",
            file=settings_file,
            field="method",
        )
    return str(method)


def unwrap_parts(
    log: Log, axles: Mapping[str, Axle], max_speed_mps: float
) -> dict[str, list[Unwrapped]]:
    """Each counter axle's unwrapped counts, part by part (:attr:`Log.segments`), as both
    the per-axle runs and :func:`fuse_log` take them: a fused run unwraps each counter
    once for both (:func:`compensate_log`)."""
    return {
        name: [unwrap_part(log, name, axle, seg, max_speed_mps) for seg in log.segments]
        for name, axle in axles.items()
        if not axle.is_speed
    }


def unwrap_part(log: Log, name: str, axle: Axle, seg: slice, max_speed_mps: float) -> Unwrapped:
    """Counter ``name``'s unwrapped counts over one part ``seg`` of the log."""
    return unwrap_counts(
        log.counters[name][seg],
        axle,
        sample_rate_hz=log.sample_rate_hz,
        max_speed_mps=max_speed_mps,
    )


def fuse_log(
    inputs: LogInputs,
    *,
    smooth: bool = True,
    warn: Callable[[str], None] | None = None,
    unwrapped: Mapping[str, list[Unwrapped]] | None = None,
) -> FusionResult:
    """The fused train odometry of a read log (ALGORITHM.md section 8), segment by segment.

    A log split at a long gap or a counter reset (:attr:`Log.segments`) is fused part by
    part; each part's distances continue from the previous part's end, plus the distance
    over the gap when the free-rolling (else every) axle's counter step across it is known
    (the median of them). The bounds never narrow at a break: each part's carry the
    previous part's final under- and over-reading widths, widened by the spread of those
    steps and one pulse (:func:`slipslide.segments.fused_break`, the break step the
    chunked path takes too).

    Before fusing, the accelerometer's sign is checked against the axles' counted
    distances (:func:`accelerometer_check`): one that reads against them is left out,
    the log fused as if the axles file declared none, and ``warn`` gets the line that
    says so (without the file's name).

    ``unwrapped``: per counter axle its parts' unwrapped counts (:func:`unwrap_parts`),
    when the caller has them already; else they are unwrapped here.
    """
    log, config = inputs.log, inputs.config
    names = list(config.axles)
    vehicle = config.vehicle or Vehicle()
    parts: list[FusionResult] = []
    # each part's shifts: its distances continue the log before it, its bounds carry the
    # under- and over-reading widths of it (slipslide.segments.fused_break)
    offsets = [FusedOffsets(axle_m=(0.0,) * len(names), axle_raw_m=(0.0,) * len(names))]
    pulses = {
        n: gap_pulses(log, n, a, inputs.settings.max_speed_mps)
        for n, a in config.axles.items()
        if not a.is_speed
    }
    steps = {n: gap_steps(log, n, a) for n, a in config.axles.items() if not a.is_speed}
    measured: list[dict[str, NDArray]] = []  # per part its unwrapped counts (speeds)
    for seg in log.segments:
        counts: dict[str, NDArray] = {}
        for name in names:
            if config.axles[name].is_speed:
                counts[name] = log.speeds[name][seg]
                continue
            if unwrapped is not None:
                counts[name] = unwrapped[name][len(measured)].counts
                continue
            axle = config.axles[name]
            counts[name] = unwrap_part(log, name, axle, seg, inputs.settings.max_speed_mps).counts
        if seg.stop - seg.start < 2:
            raise InputError(
                short_part_message(seg.stop - seg.start),
                file=inputs.log_path,
                row=log.row_of(seg.start),
            )
        measured.append(counts)
    accel_all = inputs.accel_mps2
    if accel_all is not None:
        line = accelerometer_check(inputs, measured)
        if line is not None:
            accel_all = None
            if warn is not None:
                warn(line)
    for j, seg in enumerate(log.segments):
        counts = measured[j]
        accel = None if accel_all is None else accel_all[seg]
        part = fuse(
            counts,
            config.axles,
            log.sample_rate_hz,
            accel=accel,
            vehicle=vehicle,
            settings=inputs.fusion,
            smooth=smooth,
            check_accel=False,  # checked above, over every part
        )
        for line in part.warnings:  # Step 3 rule 7's line (batch), part by part
            if line.startswith(REFERENCE_LINE_HEAD) and warn is not None:
                warn(line)
        if j > 0:
            # the step across the break where it is the distance (not an axle that reset)
            before = parts[-1]
            end = FusedEnd(
                distance_m=float(before.distance_m[-1]),
                under_m=float(before.distance_m[-1] - before.distance_lo_m[-1]),
                over_m=float(before.distance_hi_m[-1] - before.distance_m[-1]),
                speed_mps=float(before.speed_mps[-1]),
                axle_m=tuple(float(before.axle_distance_m[n][-1]) for n in names),
                axle_raw_m=tuple(float(before.axle_distance_raw_m[n][-1]) for n in names),
            )
            offsets.append(
                fused_break(
                    offsets[-1],
                    end,
                    config.axles,
                    # (not an axle left out as counting spurious pulses on either side)
                    {
                        n: pulses[n][j - 1]
                        for n in pulses
                        if n not in part.faulty and n not in parts[-1].faulty
                    },
                    part.scales,
                    [parts[0].scales[n] for n in names],
                    float(part.speed_mps[0]),
                    float(log.time_s[seg.start] - log.time_s[seg.start - 1]),
                    gap_steps={n: k for n in steps if (k := steps[n][j - 1]) is not None},
                    limits=(vehicle.max_accel_mps2, vehicle.max_decel_mps2),
                )
            )
        parts.append(part)
        measured[j] = {}  # the part's counts are no longer needed
    joined = parts[0] if len(parts) == 1 else _join_parts(parts, offsets)
    widths = (
        filled_widths(
            log.rows,
            1.0 / log.sample_rate_hz,
            vehicle.max_accel_mps2,
            vehicle.max_decel_mps2,
            joined.distance_m,
        )
        if log.counters  # the rows are the counters' samples (not a speed channel's grid)
        else None
    )
    if widths is None:
        return joined
    return dataclasses.replace(
        joined,
        distance_lo_m=joined.distance_lo_m - widths[0],
        distance_hi_m=joined.distance_hi_m + widths[1],
    )


def accelerometer_check(inputs: LogInputs, measured: list[dict[str, NDArray]]) -> str | None:
    """The line to warn with when the log's accelerometer reads against its axles, from
    each part's unwrapped counts (speeds) ``measured`` before fusing (None: fuse with it;
    :func:`slipslide.fusion.checks.accelerometer_before_fusion`).

    The counted distances are each part's counts times the pulse distance (a speed
    channel: the integral of its speed, an empty sample holding the last speed); an axle
    that never moved in any part is left out, as the chunked path does.
    """
    config, log = inputs.config, inputs.log
    accel = inputs.accel_mps2
    assert accel is not None
    T = 1.0 / log.sample_rate_hz
    rows: list[NDArray[np.float64]] = []
    for name, axle in config.axles.items():
        pieces = [
            _speed_distance(part[name], T)
            if axle.is_speed
            else np.asarray(part[name], dtype=np.float64) * axle.pulse_distance_m
            for part in measured
        ]
        if any(p[-1] != p[0] for p in pieces):
            rows.append(np.concatenate(pieces))
    return accelerometer_check_arrays(
        np.array(rows) if rows else None,
        accel,
        log.sample_rate_hz,
        [seg.start for seg in log.segments[1:]],
        sign=1 if config.accelerometer is None else config.accelerometer.sign,
    )


def _speed_distance(speed: NDArray, T: float) -> NDArray[np.float64]:
    """A speed channel's distance from its first sample, m: the speed (m/s; NaN: no
    message, the last speed held, before the first the first) summed times ``T``."""
    v = np.asarray(speed, dtype=np.float64)
    known = np.isfinite(v)
    if not known.any():
        return np.zeros(v.size)
    idx = np.where(known, np.arange(v.size), 0)
    np.maximum.accumulate(idx, out=idx)
    held = v[idx]
    held[: np.argmax(known)] = v[np.argmax(known)]
    return np.concatenate([[0.0], np.cumsum(held[:-1] * T)])


def _join_parts(parts: list[FusionResult], offsets: list[FusedOffsets]) -> FusionResult:
    def cat(field: str, shift: list[float] | None = None) -> NDArray:
        arrays = [
            getattr(p, field) + (0.0 if shift is None else shift[i]) for i, p in enumerate(parts)
        ]
        return np.concatenate(arrays)

    def cat_axle(field: str, name: str, shift: list[float] | None = None) -> NDArray:
        # no shift: the parts' own dtype (int8 states, bool flags), not float
        arrays = [
            getattr(p, field)[name] if shift is None else getattr(p, field)[name] + shift[i]
            for i, p in enumerate(parts)
        ]
        return np.concatenate(arrays)

    first = parts[0]
    names = list(first.state)
    axle_offsets = {n: [o.axle_m[i] for o in offsets] for i, n in enumerate(names)}
    raw_offsets = {n: [o.axle_raw_m[i] for o in offsets] for i, n in enumerate(names)}
    distance = [o.distance_m for o in offsets]
    lo_shift = [o.distance_m - o.under_m for o in offsets]
    hi_shift = [o.distance_m + o.over_m for o in offsets]
    starts = np.cumsum([0] + [p.distance_m.size for p in parts[:-1]])
    intervals = [
        dataclasses.replace(iv, start=iv.start + int(s0), end=iv.end + int(s0))
        for p, s0 in zip(parts, starts, strict=True)
        for iv in p.intervals
    ]
    return dataclasses.replace(
        first,
        distance_m=cat("distance_m", distance),
        speed_mps=cat("speed_mps"),
        accel_mps2=cat("accel_mps2"),
        distance_lo_m=cat("distance_lo_m", lo_shift),
        distance_hi_m=cat("distance_hi_m", hi_shift),
        state={n: cat_axle("state", n) for n in names},
        used={n: cat_axle("used", n) for n in names},
        replaced={n: cat_axle("replaced", n) for n in names},
        axle_distance_m={n: cat_axle("axle_distance_m", n, axle_offsets[n]) for n in names},
        axle_distance_raw_m={n: cat_axle("axle_distance_raw_m", n, raw_offsets[n]) for n in names},
        intervals=intervals,
        dead=sorted(set().union(*[set(p.dead) for p in parts])),
        faulty=sorted(set().union(*[set(p.faulty) for p in parts])),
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
        spikes, intervals still open at the end, a hint when nothing was accepted): those
        about the whole run first, then those naming a row of the log by that row
        (:func:`by_row`).
    inputs : LogInputs
        What was read.
    """

    log_path: str
    time_s: NDArray[np.float64]
    axles: dict[str, AxleResult]
    settings: Settings
    warnings: tuple[str, ...]
    inputs: LogInputs
    train: FusionResult | None = None

    def columns(self) -> dict[str, Any]:
        """The output file's columns: ``time_s`` and six per axle; with the fusion also
        ``train_*`` and per axle ``<axle>_state`` and ``<axle>_used``, and the axle's
        distance and speed taken from the train over its anomalous spans."""
        columns = output_columns(self.time_s, self.axles)
        train = self.train
        if train is None:
            return columns
        columns["train_speed_mps"] = train.speed_mps
        columns["train_accel_mps2"] = train.accel_mps2
        columns["train_distance_m"] = train.distance_m
        columns["train_distance_lo_m"] = train.distance_lo_m
        columns["train_distance_hi_m"] = train.distance_hi_m
        for name, r in self.axles.items():
            replaced = train.replaced[name]
            columns[f"{name}_distance_m"] = train.axle_distance_m[name]
            # the train's speed times the axle's scale over its replaced samples (one new
            # column, not two)
            speed = r.speed_raw_mps.copy()
            np.multiply(train.speed_mps, train.scales[name], out=speed, where=replaced)
            columns[f"{name}_speed_mps"] = speed
            columns[f"{name}_slip"] = (train.state[name] != 0).view(np.uint8)
            columns[f"{name}_state"] = train.state[name]
            columns[f"{name}_used"] = train.used[name].view(np.uint8)  # bools: 0/1 bytes
        return columns

    def event_columns(self) -> dict[str, Any]:
        """The events file's columns: one row per interval of every axle."""
        if self.train is None:
            return event_columns(self.axles)
        rows = []
        for iv in self.train.intervals:  # times as logged
            row = iv.as_dict()
            row["start_s"] = round(float(self.time_s[iv.start]), 9)  # the sample's time
            row["end_s"] = round(float(self.time_s[iv.end]), 9)
            row["duration_s"] = round(row["end_s"] - row["start_s"], 9)
            rows.append(row)
        keys = ("axle", "start_s", "end_s", "duration_s", "kind", "correction_m")
        return {k: [row[k] for row in rows] for k in keys}

    def summary(self) -> dict[str, Any]:
        """Per-axle figures (:meth:`AxleResult.summary`), and the train's with the fusion."""
        out: dict[str, Any] = {name: r.summary() for name, r in self.axles.items()}
        if self.train is not None:
            fused = self.train.summary()
            for name, s in fused["axles"].items():
                # the axle's counted distance (a speed channel: its estimated speed's
                # integral), not its observer's integral, which runs ahead of it
                out[name]["distance_raw_m"] = s["distance_raw_m"]
                out[name]["distance_m"] = s["distance_m"]
                out[name]["correction_m"] = s["distance_m"] - s["distance_raw_m"]
                out[name]["intervals"] = s["intervals"]
                out[name]["used_share"] = s["used_share"]
                out[name]["scale"] = s["scale"]
                out[name]["dead"] = s["dead"]
                out[name]["faulty"] = s["faulty"]
                # the fusion accepts no per-axle interval: it leaves the axle out instead
                out[name].pop("accepted", None)
                out[name].pop("refused", None)
                out[name]["method"] = "fusion"
        return out

    def train_summary(self) -> dict[str, Any] | None:
        """The fused train distance and its bounds at the end (None without the fusion)."""
        if self.train is None:
            return None
        fused = self.train.summary()
        return {k: v for k, v in fused.items() if k != "axles"}


#: The paper method's detector needs its end threshold above the observer's quantisation
#: noise: at this share of it or more, intervals open on noise and seldom close.
NOISE_SHARE_OF_THRESHOLD = 0.75
#: samples read at a time from the end by the check for axles that stop counting
#: (fusion.checks.stopped_counting: one chunk on most logs)
STOPPED_CHUNK = 1 << 16


_ROW = re.compile(r"\brows?(?:\(s\))? (\d+)")


def by_row(lines: Sequence[str], log_file: str) -> tuple[str, ...]:
    """A run's warnings in the order a user reads a log: first those naming no row of it
    (the settings', the run's as a whole: an interval open at the end, a dead axle), in
    their order, then those naming a row (``row 5``, ``rows 5, 9``, ``between rows 5
    and 6``...) by the first row each names, stably (both paths, the same lines in the
    same order). The row is looked for after the ``log_file: `` a line starts with."""

    def row(line: str) -> int:
        text = line.removeprefix(f"{log_file}: ")
        found = _ROW.search(text)
        return -1 if found is None else int(found.group(1))

    return tuple(sorted(lines, key=row))


def axle_warnings(
    name: str, spikes: int, spike_rows: Sequence[int | None], events: Sequence[Event]
) -> list[str]:
    """An axle's warnings, in both paths' words (without the file): its ``spikes``
    one-sample counter spikes held (the first rows ``spike_rows``), an interval of its
    ``events`` still open at the end of the log."""
    lines = []
    if spikes:
        listed = ", ".join(str(r) for r in spike_rows) + (", ..." if spikes > 5 else "")
        lines.append(
            f"axle '{name}': {spikes} one-sample counter spike(s) "
            f"({'row' if spikes == 1 else 'rows'} {listed}) held at the last good count"
        )
    still_open = [e for e in events if e.reason == Reason.OPEN_AT_END]
    if still_open:
        lines.append(
            f"axle '{name}': an interval from {still_open[0].start_s:.2f} s is still open at "
            "the end of the log and was not compensated"
        )
    return lines


def method_warnings(
    axles: dict[str, Axle], rate_hz: float, settings: Settings, intervals: int, accepted: bool
) -> list[str]:
    """A run's warnings about its per-axle method, in both paths' words (without the
    file): the paper's start index accepting none of 3 or more ``intervals``, and its
    thresholds in the observer's quantisation noise (:func:`_low_rate_warning`)."""
    lines = []
    paper_onset = settings.method == "paper" and settings.onset == "crossing"
    if paper_onset and intervals >= 3 and not accepted:
        lines.append(
            f"none of {intervals} intervals was accepted with the paper's reading of the "
            "start index (the wheel is usually off its speed there already: README, "
            "Table I); --preset recommended searches back for the onset"
        )
    low_rate = _low_rate_warning(axles, rate_hz, settings)
    if low_rate:
        lines.append(low_rate)
    return lines


def _low_rate_warning(axles: dict[str, Axle], rate_hz: float, settings: Settings) -> str:
    """A warning when the paper method's thresholds stand in the quantisation noise of a
    counter axle's observed acceleration at this log's rate (docs/accuracy-rates.md)."""
    from slipslide.observer.model import quantisation_floor_mps2

    if settings.method != "paper":
        return ""
    floors = {
        n: quantisation_floor_mps2(rate_hz, a.pulse_distance_m, settings.jerk_rate_std_mps4)
        for n, a in axles.items()
        if not a.is_speed
    }
    if not floors:
        return ""
    name = max(floors, key=lambda n: floors[n])
    share = floors[name] / settings.end_threshold_mps2
    if share < NOISE_SHARE_OF_THRESHOLD:
        return ""
    limit = NOISE_SHARE_OF_THRESHOLD * settings.end_threshold_mps2
    others = [n for n in floors if n != name and floors[n] >= limit]
    also = f" (also {', '.join(repr(n) for n in others)})" if others else ""
    return (
        f"axle '{name}'{also}: its observed acceleration's quantisation noise at "
        f"{rate_hz:g} Hz ({floors[name]:.3f} m/s^2) is {share:.2f} of end_threshold_mps2 "
        f"({settings.end_threshold_mps2:g}): the paper's method opens intervals on noise "
        "there and may change clean data by metres (docs/accuracy-rates.md: the recommended "
        "preset removes 0-68 % at 10-50 Hz; quantisation_sigmas = 3 is safer there, not "
        "better); the fusion (the default) holds at every rate"
    )


def compensate_logged_axle(
    log: Log,
    name: str,
    axle: Axle,
    settings: Settings,
    *,
    warn: Callable[[str], None] | None = None,
    vehicle: Vehicle | None = None,
    fused: bool = False,
    unwrapped: list[Unwrapped] | None = None,
) -> AxleResult:
    """One axle of a read log (counter or speed channel) under ``settings``: each segment
    on its own, the distance carried over the breaks (as :func:`compensate_log` does);
    ``vehicle`` bounds the size of an accepted correction (the axles file's ``[vehicle]``).
    ``fused``: the run is the fusion's: a counter's possible wrap in a gap is not said per
    axle (a fused log says it once, :func:`slipslide.segments.fused_wrap_warnings`), and
    a step across a gap beyond the train's reach is left to
    :func:`slipslide.segments.fused_break` (the per-axle methods leave it out here,
    :func:`slipslide.segments.beyond_reach`). ``unwrapped``: a counter's parts already
    unwrapped (:func:`unwrap_parts`), taken in order instead of unwrapping them again."""
    if axle.is_speed:
        return compensate_speed_segments(
            log,
            name,
            lambda speeds, t0, first: compensate_speeds(
                speeds,
                axle,
                log.sample_rate_hz,
                part_settings(settings, first),
                start_time_s=t0,
                vehicle=vehicle,
            ),
            warn=warn,
        )
    v = vehicle or Vehicle()
    limits = None if fused else (v.max_accel_mps2, v.max_decel_mps2)
    parts = iter(unwrapped) if unwrapped is not None else None

    def compensate(counts: NDArray[np.int64], t0: float, first: bool) -> AxleResult:
        if parts is None:
            return compensate_axle(
                counts,
                axle,
                log.sample_rate_hz,
                part_settings(settings, first),
                start_time_s=t0,
                vehicle=vehicle,
            )
        part = next(parts)  # compensate_axle's run, its unwrapping done before
        return compensate_counts(
            part.counts,
            axle,
            check_rate(log.sample_rate_hz),
            part_settings(settings, first),
            start_time_s=t0,
            spikes=part.spikes,
            vehicle=vehicle,
        )

    return compensate_segments(
        log,
        name,
        axle,
        compensate,
        max_speed_mps=settings.max_speed_mps,
        warn=None if fused else warn,
        limits=limits,
    )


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

    # a fused run unwraps each counter once, for its own run and the fusion's (a counter
    # that cannot be unwrapped is reported where it was before: by its own run)
    unwrapped = None
    if inputs.method == "fusion":
        with contextlib.suppress(InputError):
            unwrapped = unwrap_parts(log, config.axles, settings.max_speed_mps)

    def one(name: str) -> AxleResult:
        try:
            return compensate_logged_axle(
                log,
                name,
                config.axles[name],
                settings,
                vehicle=config.vehicle,
                warn=lambda line: warnings.append(f"{log_file}: {line}"),
                fused=inputs.method == "fusion",
                unwrapped=None if unwrapped is None else unwrapped.get(name),
            )
        except InputError as exc:
            row = log.row_of(exc.row - 1) if exc.row is not None else None
            raise InputError(exc.message, file=log_file, row=row, field=name) from None

    # the compiled loops release the GIL: axles run in parallel threads, beside the
    # fusion on this one (its first pass has a core to itself otherwise idle); an error
    # of an axle is reported before one of the fusion, as when they ran one after the other
    names = list(config.axles)
    train = None
    failed: InputError | None = None
    fused_lines: list[str] = []  # what the fusion decided (said after the dead axles)
    if available_threads() > 1:
        with ThreadPoolExecutor(max_workers=min(len(names), available_threads())) as pool:
            futures = [pool.submit(one, n) for n in names]
            if inputs.method == "fusion":
                try:
                    train = fuse_log(inputs, warn=fused_lines.append, unwrapped=unwrapped)
                except InputError as exc:
                    failed = exc
            computed = [f.result() for f in futures]
    else:  # slipslide.threads: one after the other where processes share the cores
        computed = [one(n) for n in names]
        if inputs.method == "fusion":
            train = fuse_log(inputs, warn=fused_lines.append, unwrapped=unwrapped)
    if failed is not None:
        raise failed
    if inputs.method == "fusion":
        carried = [
            gap_pulses(log, n, a, settings.max_speed_mps)
            for n, a in config.axles.items()
            if not a.is_speed
        ]
        rows = [log.row_of(seg.start) for seg in log.segments[1:]]
        spans = [float(log.time_s[s.start] - log.time_s[s.start - 1]) for s in log.segments[1:]]
        counters = [a for a in config.axles.values() if not a.is_speed]
        for line in fused_wrap_warnings(
            log.breaks, carried, rows, spans, counters, settings.max_speed_mps
        ):
            warnings.append(f"{log_file}: {line}")
    results: dict[str, AxleResult] = {}
    for name, result in zip(names, computed, strict=True):
        rows = [log.row_of(int(i)) for i in result.spikes[:5]]
        for line in axle_warnings(name, int(result.spikes.size), rows, result.events):
            warnings.append(f"{log_file}: {line}")
        results[name] = result
    intervals = [e for r in results.values() for e in r.events]
    accepted = any(e.accepted for e in intervals)
    for line in method_warnings(
        config.axles, log.sample_rate_hz, settings, len(intervals), accepted
    ):
        warnings.append(f"{log_file}: {line}")
    if settings.reference_axle:
        results = apply_reference(
            results, settings.reference_axle, settings.reference_tolerance_mps
        )
    if train is not None:
        for name in train.dead:
            warnings.append(
                f"{log_file}: axle '{name}' never moves while the train travels "
                f"{train.distance_m[-1]:.0f} m: reported dead and left out"
            )
        from slipslide.fusion.checks import still_warnings

        raw_m = train.axle_distance_raw_m
        live = [n for n in raw_m if n not in train.dead]  # (a dead axle never counts)

        def read(a: int, b: int) -> NDArray[np.float64]:
            return np.stack([raw_m[n][a:b] for n in live])

        for line in still_warnings(
            live,
            read,
            train.distance_m.size,
            STOPPED_CHUNK,
            settings.max_speed_mps,
            log.sample_rate_hz,
            log.row_of,
            [config.axles[n] for n in live],
            train.faulty,
        ):
            warnings.append(f"{log_file}: {line}")
        # the accelerometer's sign was checked before fusing (fuse_log)
        for said in (disagreement_warning(train), *fused_lines):
            if said is not None:
                warnings.append(f"{log_file}: {said}")
    return CompensatedLog(
        log_path=log_file,
        time_s=log.time_s,
        axles=results,
        settings=settings,
        warnings=by_row(warnings, log_file),
        inputs=inputs,
        train=train,
    )
