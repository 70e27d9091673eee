"""The fused train odometry over every axle of a log (ALGORITHM.md section 8).

One train speed, acceleration and distance from all axle generators and an optional
accelerometer, with each axle's state (adhered, slip, slide), whether it was used, its
circumference scale against the train, its compensated distance and ETCS-style distance
bounds. The exact algorithm is ``docs/fusion.md``; the compiled steps are in
:mod:`slipslide.engine.fusion`. The batch estimate is a smoother (a forward and a backward
pass); ``smooth=False`` gives the causal filter that :class:`~slipslide.TrainOdometer`
streams.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from slipslide.axle import Axle
from slipslide.errors import InputError
from slipslide.fusion.checks import (
    REFERENCE_SPLIT,
    faulty_rows,
    left_out_line,
    reference_ratio,
    reference_shares,
    spurious_free,
)
from slipslide.fusion.dead import (
    DeadJudgement,
    dead_line,
    dead_rows,
    dead_span_outs,
    span_mask,
)
from slipslide.fusion.settings import DEAD_MOVE_M, TRACTION_HALF_S, FusionSettings
from slipslide.observer.start import fit_start
from slipslide.threads import available_threads
from slipslide.vehicle import Vehicle


@dataclass(frozen=True, kw_only=True)
class AxleInterval:
    """A span over which one axle was anomalous (docs/fusion.md, Step 3 rule 9)."""

    axle: str
    start: int
    end: int
    start_s: float
    end_s: float
    kind: str
    correction_m: float

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def as_dict(self) -> dict[str, Any]:
        return {
            "axle": self.axle,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "duration_s": round(self.duration_s, 9),
            "kind": self.kind,
            "correction_m": self.correction_m,
        }


@dataclass(frozen=True, kw_only=True, eq=False)
class FusionResult:
    """The fused estimate of a whole log.

    Attributes
    ----------
    sample_rate_hz : float
    distance_m, speed_mps, accel_mps2 : ndarray
        Train distance (m, from 0 at the first sample), speed (m/s), acceleration (m/s^2).
    distance_lo_m, distance_hi_m : ndarray
        Under- and over-reading bounds of the train distance, m.
    state : dict of str to ndarray of int8
        Per axle 0 adhered, 1 slip, 2 slide.
    used : dict of str to ndarray of bool
        Per axle, whether it entered the train estimate at that sample.
    axle_distance_m, axle_distance_raw_m : dict of str to ndarray
        Per axle: its distance with the anomalous spans taken from the train, and its own.
    replaced : dict of str to ndarray of bool
        Per axle, the samples whose distance step came from the train (left out).
    scales : dict of str to float
        Each axle's circumference scale against the train (1 + creep and wear difference).
    intervals : list of AxleInterval
    dead : list of str
        Axles that never moved while the train did.
    faulty : list of str
        Free-rolling axles left out as counting spurious pulses (docs/fusion.md Step 3
        rule 0b: twice the other axles' pulse jitter and 1 % more counts, over the whole
        log; the causal filter from the row after its own jitter check flags one, over the
        last 300 moving seconds, and one that counts 1 % less too: streaming rule 0b).
    smoothed : bool
        True for the batch smoother, False for the causal filter.
    warnings : tuple of str
        What :func:`fuse` decided that its caller should know: an accelerometer that
        reads against the axles, an axle counting spurious pulses, left out (one line
        each; :func:`slipslide.compensate_log` says the second in its jitter line).
    """

    sample_rate_hz: float
    distance_m: NDArray[np.float64]
    speed_mps: NDArray[np.float64]
    accel_mps2: NDArray[np.float64]
    distance_lo_m: NDArray[np.float64]
    distance_hi_m: NDArray[np.float64]
    state: dict[str, NDArray[np.int8]]
    used: dict[str, NDArray[np.bool_]]
    axle_distance_m: dict[str, NDArray[np.float64]]
    axle_distance_raw_m: dict[str, NDArray[np.float64]]
    replaced: dict[str, NDArray[np.bool_]]
    scales: dict[str, float]
    intervals: list[AxleInterval] = field(default_factory=list)
    dead: list[str] = field(default_factory=list)
    faulty: list[str] = field(default_factory=list)
    smoothed: bool = True
    warnings: tuple[str, ...] = ()

    @property
    def time_s(self) -> NDArray[np.float64]:
        return np.arange(self.distance_m.size) / self.sample_rate_hz

    def summary(self) -> dict[str, Any]:
        """Distances at the end, bounds, intervals per axle and the axles left out."""
        return {
            "train_distance_m": float(self.distance_m[-1]),
            "train_distance_lo_m": float(self.distance_lo_m[-1]),
            "train_distance_hi_m": float(self.distance_hi_m[-1]),
            "axles": {
                name: {
                    "distance_raw_m": float(self.axle_distance_raw_m[name][-1]),
                    "distance_m": float(self.axle_distance_m[name][-1]),
                    "scale": self.scales[name],
                    "intervals": sum(1 for iv in self.intervals if iv.axle == name),
                    "used_share": float(self.used[name].mean()),
                    "dead": name in self.dead,
                    "faulty": name in self.faulty,
                }
                for name in self.state
            },
        }


def parameters(
    axles: list[Axle],
    sample_rate_hz: float,
    vehicle: Vehicle,
    settings: FusionSettings,
    *,
    has_accel: bool,
    adaptive: bool,
    reverse: bool = False,
    smoother: bool = False,
) -> NDArray:
    """The engine's parameter record (docs/fusion.md, Derived); ``smoother`` for the batch
    smoother's passes (Step 3: ``smoother_accel_track_ratio``, ``smoother_max_coast_s``), else
    the causal filter's. With an accelerometer and three or more axles, none free-rolling,
    the passes are the causal filter's (Step 3, driven axles only)."""
    from slipslide.engine.fusion import PARAM_DTYPE

    st = settings
    if smoother and has_accel and len(axles) >= 3 and not any(a.powered is False for a in axles):
        smoother = False
    T = 1.0 / sample_rate_hz
    a_max, d_max = vehicle.max_accel_mps2, vehicle.max_decel_mps2
    if reverse:
        a_max, d_max = d_max, a_max
    p = np.zeros(1, dtype=PARAM_DTYPE)
    r = p[0]
    r["T"] = T
    r["a_max"] = a_max
    r["d_max"] = d_max
    r["speed_gate"] = st.speed_gate_mps
    r["speed_gate_ratio"] = st.speed_gate_ratio
    r["speed_gate_pulse_s"] = st.speed_gate_pulse_s
    r["drift_time_s"] = st.drift_time_s
    r["alpha_drift"] = min(1.0, T / st.drift_time_s)
    r["drift_gate"] = st.drift_gate_mps
    r["drift_gate_ratio"] = st.drift_gate_ratio
    r["readmit_n"] = max(1, round(st.readmit_s / T))
    r["alpha_bias"] = min(1.0, T / st.bias_time_s)
    r["scale_prior_m"] = st.scale_prior_m
    r["max_scale_deviation"] = st.max_scale_deviation
    r["bound_pulses"] = st.bound_pulses
    r["circumference_tolerance"] = (  # Step 2 rule 7: the reference's, or the driven wheels'
        st.circumference_tolerance
        if any(a.powered is False for a in axles)
        else st.driven_circumference_tolerance
    )
    r["speed_uncertainty"] = st.speed_uncertainty_mps
    r["a_unc"] = (
        st.accel_uncertainty_mps2
        if has_accel
        else st.coast_accel_ratio * (vehicle.max_accel_mps2 + vehicle.max_decel_mps2)
    )
    r["leak_s"] = st.leak_s
    r["creep_ratio"] = st.creep_ratio
    r["brake_creep_ratio"] = st.brake_creep_ratio
    r["beta1"] = min(1.0, 2.0 * T / st.track_time_s)
    r["jerk_limit"] = st.jerk_limit_mps3
    r["relock_s"] = st.relock_s
    r["max_coast_s"] = st.smoother_max_coast_s if smoother else st.max_coast_s
    r["runaway_coast_s"] = st.runaway_coast_s
    r["standing_speed"] = st.standing_speed_mps
    r["rolling_speed"] = st.rolling_speed_mps
    r["accel_track_ratio"] = st.smoother_accel_track_ratio if smoother else st.accel_track_ratio
    lag_s = st.smoother_bias_track_s if smoother else st.bias_track_s
    r["bias_track"] = 1.0 / lag_s if lag_s > 0 else 0.0
    r["has_free"] = any(a.powered is False for a in axles)
    r["log_free"] = r["has_free"]
    r["causal"] = not smoother
    r["standin_ratio"] = st.standin_ratio
    r["accel_margin"] = st.accel_margin_mps2
    r["grade_accel"] = st.grade_accel_mps2
    r["braking_accel"] = st.braking_accel_mps2
    r["island_n"] = round(st.island_s / T)
    r["anchor_n"] = round(st.anchor_s / T)
    r["traction_n"] = max(1, round(TRACTION_HALF_S / T))
    r["time_sign"] = -1.0 if reverse else 1.0
    r["low_speed"] = st.low_speed_mps
    r["low_speed_gate"] = st.low_speed_gate_mps
    r["turn_m"] = st.standstill_turn_m
    r["q_max"] = max(a.pulse_distance_m for a in axles)
    r["has_accel"] = has_accel
    r["adaptive"] = adaptive
    return p


def axle_records(
    axles: list[Axle],
    sample_rate_hz: float,
    settings: FusionSettings,
    scales: NDArray[np.float64] | None = None,
    speed_rows: int = 1,
) -> NDArray:
    """The engine's per-axle records: pulse distance, powered flag, observer gain, scale
    (a speed channel: its gain table for up to ``speed_rows - 1`` empty samples)."""
    from slipslide.engine.fusion import AXLE_DTYPE

    ax = np.zeros(len(axles), dtype=AXLE_DTYPE)
    for i, axle in enumerate(axles):
        r = ax[i]
        if axle.is_speed:
            _speed_record(r, axle, sample_rate_hz, settings, speed_rows)
        else:
            K = _gain(1.0 / sample_rate_hz, settings.jerk_rate_std_mps4, axle.pulse_distance_m)
            r["q"] = axle.pulse_distance_m
            r["K0"], r["K1"], r["K2"], r["K3"] = K
        r["unpowered"] = axle.powered is False
        r["braked"] = axle.braked
        r["s"] = 1.0 if scales is None else scales[i]
    return ax


def _speed_record(
    r: Any, axle: Axle, sample_rate_hz: float, settings: FusionSettings, rows: int
) -> None:
    """A speed channel's observer in its record: the gain table by empty samples
    (:func:`slipslide.observer.model.speed_gains`). Its quantum ``q`` is the distance its
    resolution makes over ``speed_gate_pulse_s`` (so the gates widen by one resolution,
    as a counter's do by one pulse per that time)."""
    from slipslide.engine.observer import SPEED_GAIN_ROWS

    rows = max(1, min(rows, SPEED_GAIN_ROWS))
    table = _speed_table(
        1.0 / sample_rate_hz, settings.jerk_rate_std_mps4, axle.speed_variance, rows
    )
    r["speed"] = True
    r["q"] = axle.resolution_mps * settings.speed_gate_pulse_s
    r["n_gains"] = rows
    r["G"][:rows] = table[:, 1:]


@lru_cache(maxsize=64)
def _speed_table(T: float, sigma: float, variance: float, rows: int) -> NDArray[np.float64]:
    from slipslide.observer.model import speed_gains

    return speed_gains(T, sigma, variance, rows)


def observer_starts(
    y: NDArray[np.float64], axles: list[Axle], sample_rate_hz: float
) -> NDArray[np.float64]:
    """Step 1's start per axle, ``(n, 3)``: ``x(0) - y(0)``, ``v(0)``, ``a(0)`` fitted to the
    first second of its distances ``y`` (n, m) when it shows motion, else zeros (at rest;
    docs/fusion.md Step 1, :mod:`slipslide.observer.start`)."""
    start = np.zeros((len(axles), 3))
    for i, axle in enumerate(axles):
        if axle.is_speed:
            continue  # a speed channel starts at its first message's speed
        s = fit_start(y[i], axle.pulse_distance_m, sample_rate_hz)
        if s.moving:
            start[i] = (s.offset_m, s.speed_mps, s.accel_mps2)
    return start


@lru_cache(maxsize=64)
def _gain(T: float, sigma: float, q: float) -> NDArray[np.float64]:
    from slipslide.observer.model import steady_state_gain

    return steady_state_gain(T, sigma, q)


def _check_inputs(
    counts: Mapping[str, ArrayLike],
    axles: Mapping[str, Axle],
    sample_rate_hz: float,
    accel: ArrayLike | None,
) -> tuple[list[str], NDArray[np.float64], NDArray[np.float64] | None]:
    if not counts:
        raise InputError("no axles to fuse")
    names = list(counts)
    missing = [n for n in names if n not in axles]
    if missing:
        raise InputError(f"no axle description for {', '.join(missing)}", field="axles")
    if not (sample_rate_hz > 0 and np.isfinite(sample_rate_hz)):
        raise InputError(f"must be > 0, got {sample_rate_hz!r}", field="sample_rate_hz")
    cols = [np.asarray(counts[n]) for n in names]
    N = cols[0].shape[0]
    if N < 2 or any(c.shape != (N,) for c in cols):
        raise InputError("every axle needs the same number (>= 2) of samples", field="counts")
    y = np.empty((len(names), N))  # axle by axle: each one's samples contiguous
    for i, (n, c) in enumerate(zip(names, cols, strict=True)):
        if axles[n].is_speed:  # a speed channel's speeds, m/s (NaN: no message)
            y[i] = c
            if not np.isfinite(y[i]).any():
                raise InputError("no speed value (every sample is empty)", field=n)
            continue
        k = _count_to_distance(c, axles[n].pulse_distance_m, y[i])
        if k >= 0:  # raw counter values (a wrap) or a counter that counts down
            raise InputError(
                f"the count goes down at sample {k} ({c[k - 1]} -> {c[k]}): fuse takes "
                "unwrapped counts, which never decrease (slipslide.unwrap_counts)",
                field=n,
            )
    f = None
    if accel is not None:
        f = np.ascontiguousarray(np.asarray(accel, dtype=np.float64))
        if f.shape != (N,):
            raise InputError("must have one value per sample", field="accel")
        if not np.all(np.isfinite(f)):
            raise InputError("must be finite numbers", field="accel")
    return names, y, f


def _count_to_distance(c: NDArray, q: float, out: NDArray[np.float64]) -> int:
    """An axle's distances counted from its first sample, as a streaming unit counts,
    ``out[:] = (c - c[0]) * q`` (the count's steps, exact integers, straight into the row:
    no temporary column); returns the first sample at which the count goes down (then
    ``out`` is unfinished), else -1. int64 counts in one compiled pass
    (:func:`slipslide.engine.columns.counted_distances`, the same bits), others by numpy."""
    if c.dtype == np.int64:
        from slipslide.engine.columns import counted_distances

        return int(counted_distances(c, q, out))
    down = np.flatnonzero(c[1:] < c[:-1])
    if down.size:
        return int(down[0]) + 1
    np.subtract(c, c[0], out=out)
    out *= q
    return -1


def fuse(
    counts: Mapping[str, ArrayLike],
    axles: Mapping[str, Axle],
    sample_rate_hz: float,
    *,
    accel: ArrayLike | None = None,
    vehicle: Vehicle | None = None,
    settings: FusionSettings | None = None,
    smooth: bool = True,
    check_accel: bool = True,
) -> FusionResult:
    """Fuse every axle (and an accelerometer) into one train odometry.

    Parameters
    ----------
    counts : mapping of str to array of int
        Unwrapped pulse counts per axle (:func:`~slipslide.unwrap_counts`: raw counter
        values, which wrap, are refused), same length;
        for a speed channel (``axles[name].is_speed``) its speeds in m/s, NaN where it
        had no message (:mod:`slipslide.io.speeds`).
    axles : mapping of str to Axle
        Circumference, pulses per revolution and ``powered`` of each axle; unpowered axles
        are the preferred reference.
    sample_rate_hz : float
    accel : array of float, optional
        Longitudinal specific force, m/s^2, forward positive (sign already applied).
    vehicle : Vehicle, optional
        The train's acceleration/deceleration limits (default: the most permissive class).
    settings : FusionSettings, optional
    smooth : bool
        True: the batch smoother (docs/fusion.md Step 3); False: the causal filter (Step 2).
    check_accel : bool
        Check the accelerometer against the counter axles' counted distances first
        (:func:`slipslide.fusion.checks.accelerometer_before_fusion`): one that reads
        against them (a backwards sensor, a wrong sign) is left out, the train fused from
        the axles alone, and the result's ``warnings`` say so. False: use it as given
        (``slipslide compensate`` checks the whole log, all its parts, before it fuses).

    Returns
    -------
    FusionResult

    Notes
    -----
    With ``smooth``, a counter axle that never counts while another counts more than
    :data:`DEAD_MOVE_M` is left out, as if it were not given (docs/fusion.md Step 3 rule
    0), and put back in the result: state 2 and unused throughout, the train's distance;
    so is a free-rolling axle whose count jitters twice the others' and reads 1 % more
    (rule 0b: spurious pulses), with state 1, reported in ``faulty``. Without ``smooth``
    the causal filter makes the streaming unit's judgements (docs/fusion.md, Streaming
    rules 0, 0b and 7): an axle that gives no pulse while most of the others run 10 m is
    taken as standing until it counts again (:mod:`slipslide.fusion.dead`).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 60, 0.01)
    >>> x = np.where(t < 30, 0.1 * t**2, 90 + 6 * (t - 30))            # metres
    >>> axle = Axle(circumference_m=3.0, powered=False)
    >>> n = np.floor(x / axle.pulse_distance_m).astype(np.int64)
    >>> res = fuse({"a": n, "b": n}, {"a": axle, "b": axle}, 100.0)
    >>> bool(abs(res.distance_m[-1] - x[-1]) < 0.1)
    True
    """
    if smooth:
        dead = dead_before(counts, axles)
        if len(dead) == len(counts):
            dead = []
        live = [name for name in counts if name not in dead]
        faulty: list[str] = []
        counters = [n for n in live if not axles[n].is_speed]
        arrays = {n: np.asarray(counts[n]) for n in counters}

        def counted(n: str, a: int = 0, b: int | None = None) -> NDArray[np.float64]:
            """Axle ``n``'s counted distance over ``[a, b)``, from its first sample."""
            c = arrays[n]
            return (c[a:b].astype(np.float64) - float(c[0])) * axles[n].pulse_distance_m

        if len(counters) >= 2:  # (spurious_free looks for a free-rolling one)
            faulty = spurious_free(
                counters,
                [axles[n] for n in counters],
                lambda a, b: np.stack([counted(n, a, b) for n in counters]),
                len(arrays[counters[0]]),
                _CHECK_ROWS,  # (small reads: no fresh memory for the whole log)
                sample_rate_hz,
            )
            if len(faulty) == len(live):
                faulty = []
        if dead or faulty:
            result = _fuse(
                {name: counts[name] for name in live if name not in faulty},
                axles,
                sample_rate_hz,
                accel=accel,
                vehicle=vehicle,
                settings=settings,
                smooth=True,
                check_accel=check_accel,
            )
            put = with_dead(result, list(counts), dead, {n: counted(n) for n in faulty})
            said = tuple(
                f"axle '{n}' counts spurious pulses (its count jitters at least twice the "
                "other axles' and it counts at least 1 % more, which a free-rolling wheel "
                "cannot): left out (docs/fusion.md Step 3 rule 0b)"
                for n in faulty
            )
            return dataclasses.replace(put, warnings=put.warnings + said) if said else put
    return _fuse(
        counts,
        axles,
        sample_rate_hz,
        accel=accel,
        vehicle=vehicle,
        settings=settings,
        smooth=smooth,
        check_accel=check_accel,
    )


def dead_before(counts: Mapping[str, ArrayLike], axles: Mapping[str, Axle]) -> list[str]:
    """Docs/fusion.md Step 3 rule 0: the counter axles whose count never changes while
    another counter axle's counted distance grows by more than :data:`DEAD_MOVE_M`
    (speed channels are neither)."""
    moved: dict[str, bool] = {}
    reach = 0.0
    for name, c in counts.items():
        if axles[name].is_speed:
            continue
        a = np.asarray(c)
        moved[name] = bool(a.size and (a != a[0]).any())
        if a.size:
            reach = max(reach, float(a[-1] - a[0]) * axles[name].pulse_distance_m)
    if reach <= DEAD_MOVE_M:
        return []
    return [name for name, m in moved.items() if not m]


def with_dead(
    result: FusionResult,
    names: list[str],
    dead: list[str],
    faulty: Mapping[str, NDArray[np.float64]] | None = None,
) -> FusionResult:
    """The batch result of the other axles with the dead ones put back (docs/fusion.md Step
    3 rule 0): state 2 and not used at every sample, their distance the train's (scale 1),
    replaced throughout, one interval over the whole log, and reported dead; and rule
    0b's, ``faulty`` with their counted distances: the same, but state 1, their raw
    distance their own, and reported faulty."""
    N = result.distance_m.size
    D = result.distance_m
    faulty = faulty or {}

    def put(field: dict[str, Any], value: Callable[[str], Any]) -> dict[str, Any]:
        return {name: field[name] if name in field else value(name) for name in names}

    intervals = list(result.intervals)
    for name in names:
        if name in dead or name in faulty:
            raw = float(faulty[name][-1]) if name in faulty else 0.0
            intervals.append(
                AxleInterval(
                    axle=name,
                    start=0,
                    end=N - 1,
                    start_s=0.0,
                    end_s=round((N - 1) / result.sample_rate_hz, 9),
                    kind="slip" if name in faulty else "slide",
                    correction_m=float(D[-1]) - raw,
                )
            )
    intervals.sort(key=lambda iv: (iv.start, iv.axle))
    return dataclasses.replace(
        result,
        state=put(result.state, lambda n: np.full(N, 1 if n in faulty else 2, dtype=np.int8)),
        used=put(result.used, lambda n: np.zeros(N, dtype=np.bool_)),
        axle_distance_m=put(result.axle_distance_m, lambda n: D.copy()),
        axle_distance_raw_m=put(
            result.axle_distance_raw_m, lambda n: faulty[n] if n in faulty else np.zeros(N)
        ),
        replaced=put(result.replaced, lambda n: np.ones(N, dtype=np.bool_)),
        scales=put(result.scales, lambda n: 1.0),
        intervals=intervals,
        dead=[name for name in names if name in dead or name in result.dead],
        faulty=[name for name in names if name in faulty],
    )


def _fuse(
    counts: Mapping[str, ArrayLike],
    axles: Mapping[str, Axle],
    sample_rate_hz: float,
    *,
    accel: ArrayLike | None,
    vehicle: Vehicle | None,
    settings: FusionSettings | None,
    smooth: bool,
    check_accel: bool,
) -> FusionResult:
    """:func:`fuse` over the axles given (Steps 1-3 without rule 0)."""
    from slipslide.engine import fusion as eng

    vehicle = vehicle or Vehicle()
    settings = settings or FusionSettings()
    names, y, f = _check_inputs(counts, axles, sample_rate_hz, accel)
    axl = [axles[n] for n in names]
    n, N = y.shape
    said: list[str] = []
    if f is not None and check_accel:
        from slipslide.fusion.checks import accelerometer_check_arrays

        moved = [i for i in range(n) if not axl[i].is_speed and y[i, -1] != y[i, 0]]
        line = accelerometer_check_arrays(y[moved] if moved else None, f, sample_rate_hz)
        if line is not None:
            f = None
            said.append(line)
    has_accel = f is not None
    f_arr = f if f is not None else np.zeros(N)
    speed = np.array([ax_.is_speed for ax_ in axl])
    rows = _longest_empty_run(y[speed]) + 1 if speed.any() else 1
    # backwards in time the train runs forwards: distances from the end, same speeds
    last = np.ascontiguousarray(y[:, -1])
    ahead = observer_starts(y, axl, sample_rate_hz)
    behind = observer_starts(reversed_head(y, sample_rate_hz), axl, sample_rate_hz)
    # Step 3 rule 0c: the batch knows each silent run's end (the causal filter alone:
    # streaming rule 0 judges as the streaming unit does)
    spans = np.empty((n, 0), dtype=np.int8)
    if smooth:
        counted = np.flatnonzero(~speed).tolist()  # (the counter axles)
        braking = settings.braking_accel_mps2
        outs = dead_span_outs(lambda a, b: y[:, a:b], N, counted, sample_rate_hz, braking, N)
        spans = span_mask(outs, n, 0, N)

    def pass_parameters(adaptive: bool, reverse: bool = False) -> NDArray:
        """The engine's parameter record of this fusion's passes (the smoother's share of
        the tracker with ``smooth``, the causal filter's without)."""
        return parameters(
            axl,
            sample_rate_hz,
            vehicle,
            settings,
            has_accel=has_accel,
            adaptive=adaptive,
            reverse=reverse,
            smoother=smooth,
        )

    def run(
        scales: NDArray | None,
        reverse: bool = False,
        *,
        out: NDArray | None = None,
        bias: NDArray | None = None,
        state: NDArray | None = None,
        flags: NDArray | None = None,
        scale: NDArray | None = None,
    ) -> NDArray[np.float64]:
        """One causal pass over the log (Steps 1 and 2, the observers on the way) into the
        outputs given (:func:`slipslide.engine.fusion.causal_pass`); returns the axles'
        scales at its end."""
        ax = axle_records(axl, sample_rate_hz, settings, scales, speed_rows=rows)
        obs = axle_records(axl, sample_rate_hz, settings, speed_rows=rows)
        p = pass_parameters(scales is None, reverse)
        train = np.zeros(1, dtype=eng.TRAIN_DTYPE)
        none_f, none_k = np.empty((n, 0)), np.empty((n, 0), dtype=np.int8)
        eng.causal_pass(
            y,
            f_arr,
            reverse,
            last,
            True,
            behind if reverse else ahead,
            obs,
            train,
            ax,
            p[0],
            np.empty((5, 0)) if out is None else out,
            np.empty(0) if bias is None else bias,
            none_k if state is None else state,
            none_k if flags is None else flags,
            none_f if scale is None else scale,
            spans,
        )
        return np.array(ax["s"])

    def observed(
        dva: NDArray[np.float64],
        scales: NDArray | None,
        *,
        ready: Callable[[int], int] | None = None,
        bias: NDArray | None = None,
        state: NDArray | None = None,
        flags: NDArray | None = None,
    ) -> NDArray[np.float64]:
        """The forward :func:`run` with the observers' outputs given, ``dva`` (3, n, N) of
        :func:`slipslide.engine.fusion.observe_pass` (the same bits,
        :func:`slipslide.engine.fusion.observed_pass`); returns the axles' scales.
        ``ready(k)``: the end of the samples from ``k`` on whose outputs are in ``dva``
        (waiting for them); None: all are."""
        ax = axle_records(axl, sample_rate_hz, settings, scales, speed_rows=rows)
        p = pass_parameters(scales is None)
        train = np.zeros(1, dtype=eng.TRAIN_DTYPE)
        none_k = np.empty((n, 0), dtype=np.int8)
        k = 0
        while k < N:
            end = N if ready is None else ready(k)
            eng.observed_pass(
                dva,
                f_arr,
                k,
                end,
                train,
                ax,
                p[0],
                np.empty((5, 0)),
                np.empty(0) if bias is None else bias,
                none_k if state is None else state,
                none_k if flags is None else flags,
                spans,
            )
            k = end
        return np.array(ax["s"])

    def observe() -> NDArray[np.float64]:
        """Step 1 alone: the observers' distances, speeds, accelerations (3, n, N)."""
        dva = np.empty((3, n, N))
        ax = axle_records(axl, sample_rate_hz, settings, speed_rows=rows)
        eng.observe_chunk(y, ax, 1.0 / sample_rate_hz, True, ahead, dva)
        return dva

    faulty: list[str] = []
    if not smooth:
        out = np.empty((5, N))
        state = np.empty((n, N), dtype=np.int8)
        flags = np.empty((n, N), dtype=np.int8)
        scale_k = np.empty((n, N))
        events = []
        unpowered = [a.powered is False for a in axl]
        counters = n >= 2 and not speed.any()  # the streaming unit's kind of log
        deaths: list[tuple[int, DeadJudgement]] = []
        if counters and any(unpowered):
            q = np.array([a.pulse_distance_m for a in axl])
            events = faulty_rows(y, q, unpowered, sample_rate_hz)
        if counters:  # streaming rule 0: dead sensors, judged before rule 0b at a row
            deaths = dead_rows(
                y, sample_rate_hz, settings.braking_accel_mps2, [(r, f[0]) for r, f in events]
            )
        if events or deaths:  # Step 2 in pieces (streaming rules 0 and 0b)
            scales = _causal_pieces(
                y, f_arr, ahead, axl, sample_rate_hz, vehicle, settings, has_accel, events,
                deaths, out, state, flags, scale_k,
            )  # fmt: skip
            lines: list[tuple[int, int, str]] = []  # (row, rule 0 before 0b, line)
            for r, judged in deaths:
                for j in judged.first:
                    where = f"by sample {r}"
                    lines.append((r, 0, dead_line(names[j], judged.ran[j], where, judged.start)))
            for r, found in events:
                faulty.append(names[found[0]])
                lines.append(
                    (r, 1, left_out_line(names[found[0]], found, f"by sample {r}", "sample"))
                )
            said.extend(line for _, _, line in sorted(lines, key=lambda e: e[:2]))
        else:
            scales = run(None, out=out, state=state, flags=flags, scale=scale_k)
        if counters and any(unpowered) and not all(unpowered):
            # streaming rule 7: the lower bound holds the driven axles' reading too
            share, first = reference_shares(y, unpowered, sample_rate_hz, events)
            if first is not None:
                wide = share > 0
                out[3, wide] -= share[wide] * np.abs(out[0, wide])
                said.append(streaming_reference_line(first[1], f"by sample {first[0]}"))
        if speed.any():  # a speed channel's measured distance: its estimated speed's integral
            y[speed] = observe()[0][speed]
        used = (flags & 4) != 0
        excluded = (flags & 2) == 0
        z = _compensated(y, out[0], excluded, scale_k)
    else:
        # the forward observers run once (Step 1) for the adaptive pass, the forward
        # pass and the assembly, which then run Step 2 alone; the backward pass runs its
        # own (only it needs them: a table of them is fresh memory). Their outputs
        # (3, n, N) share one buffer with the assembly's out (5, N) and z (n, N): the
        # assembly reads each sample's observer outputs before it writes that sample, and
        # z after the last, so the outputs take no memory of their own (fresh memory
        # costs the kernel a zeroed page at each first touch)
        T = 1.0 / sample_rate_hz
        buf = np.empty(max(3 * n, n + 5) * N)
        dva_f = buf[: 3 * n * N].reshape(3, n, N)
        obs_f = axle_records(axl, sample_rate_hz, settings, speed_rows=rows)
        threads = available_threads() > 1
        state2 = np.empty((n, N), dtype=np.int8)
        flags2 = np.empty((n, N), dtype=np.int8)
        stateb = np.empty((n, N), dtype=np.int8)
        flagsb = np.empty((n, N), dtype=np.int8)
        bias = np.zeros(N)  # the accelerometer's bias (none: 0)
        keep_bias = bias if has_accel else None
        if threads:
            # the forward observers run ahead of the adaptive pass on another thread,
            # block by block; then F2 and B, independent given the scales, side by side
            # (the compiled passes release the GIL; slipslide.threads: one after the
            # other where processes share the cores already)
            with ThreadPoolExecutor(max_workers=1) as pool:
                blocks = range(0, N, _BLOCK)
                done = [threading.Event() for _ in blocks]
                observed_ok = [False] * len(done)

                def observe_ahead() -> None:
                    try:
                        for j, a in enumerate(blocks):
                            eng.observe_pass(y, ahead, obs_f, T, dva_f, a, min(N, a + _BLOCK))
                            observed_ok[j] = True
                            done[j].set()
                    finally:
                        for event in done:  # a failure: nothing waits for it (raised below)
                            event.set()

                ahead_obs = pool.submit(observe_ahead)

                def ready(k: int) -> int:
                    j = k // _BLOCK
                    done[j].wait()
                    if not observed_ok[j]:
                        ahead_obs.result()  # its error
                        raise RuntimeError("the forward observers stopped")  # pragma: no cover
                    return min(N, (j + 1) * _BLOCK)

                scales = observed(dva_f, None, ready=ready)  # adaptive: only its scales kept
                ahead_obs.result()
                back = pool.submit(run, scales, True, state=stateb, flags=flagsb)
                observed(dva_f, scales, bias=keep_bias, state=state2, flags=flags2)
                back.result()
        else:
            eng.observe_pass(y, ahead, obs_f, T, dva_f, 0, N)
            scales = observed(dva_f, None)
            run(scales, True, state=stateb, flags=flagsb)
            observed(dva_f, scales, bias=keep_bias, state=state2, flags=flags2)
        eng.supported(flagsb, flags2)
        p = pass_parameters(False)
        z = buf[: n * N].reshape(n, N)
        out = buf[n * N : (n + 5) * N].reshape(5, N)
        # the outputs over the passes' arrays (each sample read before it is written)
        state, used, excluded = state2, flags2.view(np.bool_), flagsb.view(np.bool_)
        brakes = np.zeros(N if has_accel else 0, dtype=np.bool_)  # rule 5a's accelerometer
        if has_accel:
            eng.accel_brakes(f_arr, bias, *brakes_carry(p[0]), brakes)
        eng.smooth_assemble(
            y,
            dva_f,  # the forward observers' outputs
            obs_f,
            ahead,
            f_arr,
            scales,
            p[0],
            bias,
            state2,
            flags2,
            stateb,
            flagsb,
            out,
            state,
            used,
            z,
            excluded,
            brakes,
        )
    raw = y if not y[:, 0].any() else y - y[:, :1]  # (every axle's y(0) is 0)
    if smooth:  # Step 3 rule 7: the bounds hold the driven axles' reading too
        below = reference_width(reference_of(axl, lambda a, b: raw[:, a:b], N, _CHECK_ROWS))
        if below:
            out[3] -= below * np.abs(out[0])
            said.append(reference_line(below))
    result = _result(names, sample_rate_hz, out, state, used, z, raw, scales, smooth, excluded)
    if faulty:
        result = dataclasses.replace(result, faulty=[m for m in names if m in faulty])
    return dataclasses.replace(result, warnings=tuple(said)) if said else result


def reference_width(s_d: float | None) -> float:
    """Step 3 rule 7's reference against the driven axles: the share of ``|D|`` by which
    the batch's lower bound widens (0 where the driven axles read less than the reference
    by under :data:`REFERENCE_SPLIT`, or more), from ``s_d``, how many times the
    reference's count they count (:func:`~slipslide.fusion.checks.reference_ratio`;
    None: no such pair)."""
    if s_d is None or 1.0 - s_d < REFERENCE_SPLIT:
        return 0.0
    return 1.0 - s_d


def reference_of(
    axles: Sequence[Axle],
    raw_of: Callable[[int, int], NDArray[np.float64]],
    size: int,
    rows: int,
) -> float | None:
    """:func:`~slipslide.fusion.checks.reference_ratio` of the fused axles ``axles`` from
    their counted distances ``raw_of(a, b)`` (axles x samples ``[a, b)``, from the part's
    first sample; ``rows`` a read), over the counter axles that counted at all (one that
    never did says nothing)."""
    if size == 0:
        return None
    moved = raw_of(size - 1, size)[:, 0] != raw_of(0, 1)[:, 0]
    keep = [i for i, a in enumerate(axles) if not a.is_speed and bool(moved[i])]
    return reference_ratio(
        [axles[i].powered is False for i in keep],
        lambda a, b: raw_of(a, b)[keep],
        size,
        rows,
    )


#: how Step 3 rule 7's line begins (the batch paths pick it out of a part's warnings)
REFERENCE_LINE_HEAD = "the driven axles read "


def reference_line(below: float) -> str:
    """The warning of :func:`reference_width`'s widening of the lower bound."""
    return (
        f"{REFERENCE_LINE_HEAD}{100 * below:.1f} % less than the free-rolling reference "
        "(the median of their factors over 50 m spans), more than declared circumferences "
        "and creep differ: the reference may over-read (spurious pulses below the jitter "
        "check, a wheel worn more than the others, a circumference declared too large), "
        f"and the train distance follows it; its lower bound allows {100 * below:.1f} % of "
        "it (docs/fusion.md Step 3 rule 7)"
    )


def streaming_reference_line(below: float, where: str) -> str:
    """The warning of streaming rule 7's first widening of the lower bound (``where``
    names the row it is judged at)."""
    return (
        f"the driven axles have read {100 * below:.1f} % less than the free-rolling "
        f"reference ({where}; the median of their factors over the 50 m spans so far), "
        "more than declared circumferences and creep differ: the reference may over-read, "
        f"and the train distance follows it; its lower bound allows {100 * below:.1f} % of "
        "it from the next row on (docs/fusion.md, Streaming rule 7)"
    )


def leave_out_axle(
    train: NDArray, ax: NDArray, keep: list[int], D: float, y_others: NDArray[np.float64]
) -> NDArray:
    """Streaming rule 0b's step at the row an axle is left out (docs/fusion.md,
    Streaming): the Step 2 records of the axles kept (``ax[keep]``, a copy) with their
    scales back to 1, and the train's bounds widened once by what its distance ``D`` has
    over their measured distances' median ``y_others`` (below) or under it (above; both
    paths: the streaming unit and ``fuse(smooth=False)``)."""
    median = float(np.median(y_others))
    train[0]["C_lo"] += max(0.0, D - median)
    train[0]["C_hi"] += max(0.0, median - D)
    kept = ax[keep].copy()
    kept["s"], kept["asum"], kept["bsum"] = 1.0, 0.0, 0.0
    return kept


def left_out_state(over: float) -> int:
    """Streaming rule 0b: the state of an axle left out, judged ``over`` more than the
    others (both paths): slip where it read more, slide where it read less."""
    from slipslide.engine import fusion as eng

    return eng.SLIP if over > 0 else eng.SLIDE


def _causal_pieces(
    y: NDArray[np.float64], f: NDArray[np.float64], start: NDArray[np.float64],
    axl: list[Axle], rate: float, vehicle: Vehicle, settings: FusionSettings,
    has_accel: bool, events: list[tuple[int, tuple[int, float, float, int, float]]],
    deaths: list[tuple[int, DeadJudgement]],
    out: NDArray, state: NDArray, flags: NDArray, scale: NDArray,
) -> NDArray[np.float64]:  # fmt: skip
    """The causal filter (adaptive scales) over a log of counters with streaming rule
    0b's ``events`` (``(r, found)``, :func:`slipslide.fusion.checks.faulty_rows`) and
    rule 0's ``deaths`` (:func:`slipslide.fusion.dead.dead_rows`): Step 2 over samples
    ``0 .. r``, then from ``r + 1`` on over the axles then in the fusion, the dead ones
    taken as standing, as the streaming unit runs (docs/fusion.md, Streaming), into the
    outputs given; returns the scales at the end."""
    from slipslide.engine import fusion as eng

    n, N = y.shape
    ax = axle_records(axl, rate, settings)
    obs = axle_records(axl, rate, settings)
    train = np.zeros(1, dtype=eng.TRAIN_DTYPE)
    live = list(range(n))
    dead = np.zeros(n, dtype=np.bool_)  # streaming rule 0: taken as standing
    out_ = np.zeros(n, dtype=np.bool_)  # ... and left out of Step 2's parameters
    scales = np.ones(n)
    rows = sorted({r for r, _ in events} | {r for r, _ in deaths})
    left = {r: [f for k, f in events if k == r] for r in rows}
    judged = dict(deaths)

    def params() -> NDArray:
        return parameters(
            [axl[i] for i in live if not out_[i]], rate, vehicle, settings,
            has_accel=has_accel, adaptive=True,
        )  # fmt: skip

    a = 0
    for r in [*rows, N - 1]:
        idx = np.array(live)
        m = r + 1 - a
        if m > 0:
            o, st = np.empty((5, m)), np.empty((len(live), m), dtype=np.int8)
            fl, sc = np.empty((len(live), m), dtype=np.int8), np.empty((len(live), m))
            eng.causal_pass(
                np.ascontiguousarray(y[idx, a : r + 1]), f[a : r + 1], False,
                np.ascontiguousarray(y[idx, -1]), a == 0, np.ascontiguousarray(start[idx]),
                obs, train, ax, params()[0], o, np.empty(0), st, fl, sc,
                np.empty((len(live), 0), dtype=np.int8),
            )  # fmt: skip
            out[:, a : r + 1] = o
            state[idx, a : r + 1] = st
            flags[idx, a : r + 1] = fl
            scale[idx, a : r + 1] = sc
            scales[idx] = ax["s"]
            a = r + 1
        if r == N - 1:
            break
        judgement = judged.get(r)
        if judgement is not None:  # rule 0 first, then rule 0b
            dead[list(judgement.alive)] = False
            dead[list(judgement.dead)] = True
            out_[:] = False
            out_[list(judgement.out)] = True
            ax["dead"] = dead[idx]
            if judgement.start is not None:  # (the next piece reads the scales it set)
                eng.restart_dead(train[0], ax, params()[0], float(f[r]), judgement.start)
        for found in left[r]:
            j = found[0]
            keep = [k for k, i in enumerate(live) if i != j]
            others = [live[k] for k in keep]
            ax = leave_out_axle(train, ax, keep, float(out[0, r]), y[others, r])
            obs = obs[keep].copy()
            live = others
            state[j, r + 1 :] = left_out_state(found[4])
            flags[j, r + 1 :] = 0
            scale[j, r + 1 :] = 1.0
            scales[j] = 1.0
    return scales


def brakes_carry(p: Any) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """The arguments of :func:`slipslide.engine.fusion.accel_brakes` after ``f`` and
    ``bias`` for the smoother's parameters ``p`` (one record), from a log's first sample:
    ``braking_accel``, the ring of the last ``readmit_n`` samples and its running sum."""
    return float(p["braking_accel"]), np.zeros(int(p["readmit_n"])), np.zeros(2)


#: Samples rule 0b's check reads at a time (:func:`fuse`; the result is the same by any).
_CHECK_ROWS = 1 << 16

#: Samples the forward observers run ahead of the adaptive pass at a time (:func:`fuse`).
_BLOCK = 1 << 16


def reversed_head(y: NDArray[np.float64], sample_rate_hz: float) -> NDArray[np.float64]:
    """The first samples of the reversed log (``y`` (n, N), measured distances), as the
    backward pass measures them: the distances from the end, enough for
    :func:`observer_starts`."""
    from slipslide.observer.start import start_samples

    m = min(y.shape[1], start_samples(sample_rate_hz) + 1)
    tail = y[:, y.shape[1] - m :]
    return tail[:, -1:] - tail[:, ::-1]


def _longest_empty_run(z: NDArray[np.float64]) -> int:
    """The most consecutive NaN samples in any row of ``z`` (m, N)."""
    longest = 0
    for i in range(z.shape[0]):
        empty = np.isnan(z[i])
        if empty.any():
            edges = np.diff(empty.astype(np.int8), prepend=0, append=0)
            runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
            longest = max(longest, int(runs.max()))
    return longest


def _compensated(y: NDArray, D: NDArray, excluded: NDArray, scales: NDArray) -> NDArray[np.float64]:
    """Docs/fusion.md Step 3 rule 8 with a given exclusion and per-sample scales (n, N)."""
    dD = np.diff(D, prepend=D[0])
    dy = np.diff(y, axis=1, prepend=y[:, :1])
    step = np.where(excluded, scales * dD, dy)
    step[:, 0] = 0.0
    return np.cumsum(step, axis=1)


class IntervalRuns:
    """Step 3, rule 9: the axles' intervals, fed a block of samples at a time (the whole
    log in :func:`_result`, chunk by chunk in :mod:`slipslide.chunked`): the runs of
    anomalous samples, those with only left-out samples between them joined, each from
    its first anomalous sample to its last, with its correction."""

    def __init__(self, n: int) -> None:
        self.n = n
        #: per axle the interval in progress: first sample, the correction before it, its
        #: last anomalous sample so far and the correction there; or None
        self.open: list[list[Any] | None] = [None] * n
        #: per axle: every sample after the open interval's last so far was left out
        self.clear = [False] * n
        self.prev_corr = [0.0] * n  # the correction at the last sample seen
        self.found: list[tuple[int, int, int, float]] = []  # start, axle, end, correction

    def add(self, a: int, state: NDArray, excluded: NDArray, z: NDArray, raw: NDArray) -> None:
        """The samples from ``a`` on: per axle (n, m) ``state``, ``excluded``, ``z`` and
        ``raw``."""
        m = state.shape[1]
        if m == 0:
            return
        for i in range(self.n):
            corr = z[i] - raw[i]  # (one axle at a time: an (n, m) copy less)
            anomalous = state[i] != 0
            out = anomalous | excluded[i]
            edges = np.diff(anomalous.astype(np.int8), prepend=0, append=0)
            starts = np.flatnonzero(edges == 1)
            ends = np.flatnonzero(edges == -1) - 1
            for s0, e0 in zip(starts.tolist(), ends.tolist(), strict=True):
                iv = self.open[i]
                if iv is not None:
                    last = iv[2] - a  # (negative: in an earlier block)
                    joined = (
                        bool(out[last + 1 : s0].all())
                        if last >= 0
                        else (self.clear[i] and bool(out[:s0].all()))
                    )
                    if joined:
                        iv[2], iv[3] = a + e0, float(corr[e0])
                        continue
                    self._close(i)
                before = (corr[s0 - 1] if s0 > 0 else self.prev_corr[i]) if a + s0 > 0 else 0.0
                self.open[i] = [a + s0, float(before), a + e0, float(corr[e0])]
            iv = self.open[i]
            if iv is not None:
                last = iv[2] - a
                if last >= 0:
                    self.clear[i] = bool(out[last + 1 :].all())
                else:
                    self.clear[i] = self.clear[i] and bool(out.all())
                if not self.clear[i]:  # a trusted sample after it: it ended
                    self._close(i)
            self.prev_corr[i] = float(corr[-1])

    def _close(self, i: int) -> None:
        iv = self.open[i]
        assert iv is not None
        self.found.append((iv[0], i, iv[2], iv[3] - iv[1]))
        self.open[i] = None

    def done(self) -> list[tuple[int, int, int, float]]:
        for i in range(self.n):
            if self.open[i] is not None:
                self._close(i)
        return self.found


def _result(
    names: list[str],
    rate: float,
    out: NDArray,
    state: NDArray,
    used: NDArray,
    z: NDArray,
    raw: NDArray,
    scales: NDArray,
    smooth: bool,
    excluded: NDArray,
) -> FusionResult:
    """The result of ``out`` (5, N) ``D, V, A, lo, hi`` and the axles' rows (n, N)."""
    from slipslide.engine.fusion import SLIDE, SLIP

    D = out[0]
    intervals: list[AxleInterval] = []
    dead: list[str] = []
    runs = IntervalRuns(len(names))
    runs.add(0, state, excluded, z, raw)  # (the passes' states)
    if smooth:  # rule 9: each run takes its interval's kind (the state agrees with events)
        state = state.copy()
    for s0, i, e0, correction in runs.done():
        if smooth:
            state[i, s0 : e0 + 1] = SLIP if correction < 0 else SLIDE
        intervals.append(
            AxleInterval(
                axle=names[i],
                start=s0,
                end=e0,
                start_s=round(s0 / rate, 9),
                end_s=round(e0 / rate, 9),
                kind="slip" if correction < 0 else "slide",
                correction_m=float(correction),
            )
        )
    for i, name in enumerate(names):
        if raw[i, -1] == 0.0 and D[-1] > 10.0:
            dead.append(name)
    intervals.sort(key=lambda iv: (iv.start, iv.axle))
    return FusionResult(
        sample_rate_hz=rate,
        distance_m=D,
        speed_mps=out[1],
        accel_mps2=out[2],
        distance_lo_m=out[3],
        distance_hi_m=out[4],
        state={nm: state[i] for i, nm in enumerate(names)},
        used={nm: used[i] for i, nm in enumerate(names)},
        axle_distance_m={nm: z[i] for i, nm in enumerate(names)},
        axle_distance_raw_m={nm: raw[i] for i, nm in enumerate(names)},
        replaced={nm: excluded[i] for i, nm in enumerate(names)},
        scales={nm: float(scales[i]) for i, nm in enumerate(names)},
        intervals=intervals,
        dead=dead,
        smoothed=smooth,
    )
