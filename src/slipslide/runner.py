"""One axle through the compiled engine: settings in, result out (ALGORITHM.md §3-5).

Shared by the batch :func:`~slipslide.compensate_axle` and the streaming
:class:`~slipslide.Odometer`: the engine's parameter record from
:class:`~slipslide.Settings` (every setting in physical units, converted to samples at
the log's rate here), the observer gains, and the :class:`~slipslide.AxleResult` built
from the engine's per-sample output and events.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from slipslide.axle import Axle
from slipslide.codes import Acceptance, End, Interpolation, Method, Onset, Reason
from slipslide.compensator.truncation import truncate_acceleration
from slipslide.engine import layout
from slipslide.engine.compensator import reintegrate
from slipslide.errors import InputError
from slipslide.observer.model import ObserverGains, observer_gains, quantisation_noise
from slipslide.observer.start import AT_REST, Start, fit_start
from slipslide.result import AxleResult, Event
from slipslide.settings import Settings
from slipslide.vehicle import Vehicle


def engine_params(
    settings: Settings,
    sample_rate_hz: float,
    vehicle: Vehicle | None = None,
    pulse_distance_m: float = 0.0,
) -> NDArray[np.void]:
    """The engine's parameter record for these settings at this rate.

    ``vehicle`` gives the size guard its limits (default :class:`Vehicle`: the most
    permissive class); ``pulse_distance_m`` its slack.
    """
    vehicle = Vehicle() if vehicle is None else vehicle
    params = layout.new_params()
    p = params[0]
    p["T"] = 1.0 / sample_rate_hz
    p["start_threshold"] = settings.start_threshold_mps2
    p["end_threshold"] = settings.end_threshold_mps2
    p["band"] = settings.quiet_band_mps2
    p["tolerance0"] = settings.acceptance_tolerance_mps2
    p["tolerance1"] = settings.acceptance_tolerance_growth_mps3
    p["max_correction"] = settings.max_correction_mps
    p["max_interval"] = settings.max_interval_s
    p["endpoint_tolerance"] = settings.endpoint_tolerance_mps2
    p["max_chord"] = settings.max_chord_error_m
    p["min_speed"] = settings.min_speed_mps
    p["max_accel"] = vehicle.max_accel_mps2
    p["max_decel"] = vehicle.max_decel_mps2
    p["quantum"] = pulse_distance_m
    # durations in seconds become samples at this log's rate
    p["window"] = settings.samples("window_s", sample_rate_hz, least=2)
    p["end_guard"] = settings.samples("end_guard_s", sample_rate_hz)
    p["end_average"] = max(1, settings.samples("end_average_s", sample_rate_hz))
    p["method"] = Method.from_label(settings.method)
    p["onset"] = Onset.from_label(settings.onset)
    p["end"] = End.from_label(settings.end)
    p["acceptance"] = Acceptance.from_label(settings.acceptance)
    p["interpolation"] = Interpolation.from_label(settings.interpolation)
    z = settings.quantisation_sigmas
    if z > 0.0 and pulse_distance_m > 0.0:
        q = quantisation_noise(
            sample_rate_hz,
            pulse_distance_m,
            settings.jerk_rate_std_mps4,
            int(p["window"]),
            int(p["end_average"]),
        )
        # Steps 3-4 test the squared deviation's excess over the noise's own (its expected
        # square plus z of its standard deviations): the same test as thresholds on s
        noise = q.deviation_sq + z * q.deviation_sq_std
        p["start_threshold"] = math.sqrt(settings.start_threshold_mps2**2 + noise)
        p["end_threshold"] = math.sqrt(settings.end_threshold_mps2**2 + noise)
        p["speed_noise_var"] = q.speed_var
        p["end_noise_var"] = q.end_mean_var
    return params


def new_engine_state(
    settings: Settings,
    sample_rate_hz: float,
    vehicle: Vehicle | None = None,
    pulse_distance_m: float = 0.0,
    start: Start = AT_REST,
) -> tuple[NDArray[np.void], NDArray[np.void], NDArray[np.float64]]:
    """Fresh state record, filled parameter record and ring buffers.

    The state holds the observer's start ``x(0) - [y(0), 0, 0, 0]``: the fitted ``start``
    when it is moving, else ``v0 = initial_speed_mps``.
    """
    params = engine_params(settings, sample_rate_hz, vehicle, pulse_distance_m)
    state = layout.new_state()
    if start.moving:
        state[0]["d"] = start.offset_m
        state[0]["v"] = start.speed_mps
        state[0]["a"] = start.accel_mps2
    else:
        state[0]["v"] = settings.initial_speed_mps
    p = params[0]
    return state, params, layout.new_buffers(int(p["window"]), int(p["end_average"]))


def needs_start_fit(settings: Settings) -> bool:
    """Whether the start depends on the first second of counts (``auto``, ``moving``)."""
    return settings.observer_start in ("auto", "moving")


def observer_start(
    counts: NDArray[np.int64], axle: Axle, sample_rate_hz: float, settings: Settings
) -> Start:
    """The observer's start for these settings and the first second of these counts."""
    if not needs_start_fit(settings):
        return AT_REST
    return fit_start(
        counts * axle.pulse_distance_m,
        axle.pulse_distance_m,
        sample_rate_hz,
        force=settings.observer_start == "moving",
    )


def gains_for(
    axle: Axle, sample_rate_hz: float, settings: Settings, start: Start = AT_REST
) -> ObserverGains:
    """The observer gains these settings ask for (cached per parameter set): the
    time-varying gain from rest for ``rest`` (and ``auto`` not moving), else the DARE gain."""
    mode = settings.observer_start
    return _gains_cached(
        1.0 / sample_rate_hz,
        settings.jerk_rate_std_mps4,
        axle.pulse_distance_m,
        mode == "rest" or (mode == "auto" and not start.moving),
    )


@lru_cache(maxsize=64)
def _gains_cached(T: float, sigma: float, quantum: float, from_rest: bool) -> ObserverGains:
    return observer_gains(T, sigma, quantum, from_rest=from_rest)


def open_event(
    state: NDArray[np.void], n: int, sample_rate_hz: float, start_time_s: float
) -> Event | None:
    """The interval still open after ``n`` samples, reported and not compensated."""
    st = state[0]
    if st["open"] != 1 or n == 0:
        return None
    record = layout.new_events(1)[0]
    record["start_index"] = st["k1"]
    record["end_index"] = n - 1
    record["decided_index"] = n - 1
    record["reason"] = Reason.OPEN_AT_END
    for name in ("slope_mps2", "reference_mps2", "tolerance_mps2"):
        record[name] = math.nan
    record["start_accel_mps2"] = math.nan
    record["end_accel_mps2"] = math.nan
    return Event.from_record(record, sample_rate_hz, start_time_s)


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
        distance_online = distance
    else:
        # Step 6 in hindsight: the speed replaced and the distance re-integrated from k1
        # over each accepted interval; the onboard distance keeps its corrections from
        # the sample each was decided at
        distance_online = distance
        accepted = [e for e in events if e.accepted]
        # without an accepted interval both are the observer's: no copies
        speed_out = speed.copy() if accepted else speed
        distance = distance_online.copy() if accepted else distance_online
        code = int(Interpolation.from_label(settings.interpolation))
        for e in accepted:
            reintegrate(
                speed_out, distance, e.start_index, e.end_index, e.decided_index,
                e.start_accel_mps2, e.end_accel_mps2, 1.0 / sample_rate_hz, code,
            )  # fmt: skip
    return AxleResult(
        distance_m=distance,
        distance_online_m=distance_online,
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


def check_rate(sample_rate_hz: float) -> float:
    if isinstance(sample_rate_hz, bool) or not isinstance(sample_rate_hz, int | float):
        raise InputError(f"must be a number, got {sample_rate_hz!r}", field="sample_rate_hz")
    if not (sample_rate_hz > 0 and math.isfinite(sample_rate_hz)):
        raise InputError(f"must be > 0 Hz, got {sample_rate_hz}", field="sample_rate_hz")
    return float(sample_rate_hz)
