"""Streaming fused odometry: one row of counters (and the accelerometer) at a time.

The causal filter of ``docs/fusion.md`` (Steps 1-2, adaptive scales), as an onboard unit
runs it. Each :meth:`TrainOdometer.update` runs the same compiled step as
``fuse(..., smooth=False)``, so with ``record=True`` :meth:`TrainOdometer.finish` returns
that result exactly. Memory without recording: the records of the train and the axles.

A free-rolling axle whose count jitters twice the other axles' and reads 1 % more or
less over the last 300 moving seconds (the batch's jitter check, judged every 20 of them,
three judgements in a row: :class:`~slipslide.fusion.checks.JitterWatch`) counts pulses
its wheel does not turn, or drops them: the unit says so in
:attr:`TrainOdometer.warnings` and leaves it out from the next row on, as
``fuse(..., smooth=False)`` does from the same judgements (docs/fusion.md, Streaming rule
0b). What it fused before stays in the distance; the bounds widen by what the distance
had over the other axles' median count, or under it.

An axle that gives no pulse while most of the other axles run 10 m is dead, or its wheel
locked (:class:`~slipslide.fusion.dead.DeadWatch`, judged every second): the unit says so
once and takes it as standing until it counts again, so that a dead free-rolling sensor
is not taken back at a stop, where it agrees with a standing train, and does not hold the
train standing as it starts again (docs/fusion.md, Streaming rule 0). One that never
counted had held the estimate at the start: Step 2 starts again from the others there.

An accelerometer is used as given until it is seen to read against the axles: a
streaming unit cannot look ahead to check its sign, as the batch paths do before fusing
(they leave such an accelerometer out, :func:`slipslide.pipeline.fuse_log`). Once 30 s
of the axles' acceleration say so (:class:`_SignWatch`, a wrong ``sign``), the unit says
it in :attr:`TrainOdometer.warnings` and leaves the accelerometer out from that row on:
it goes on as a unit made without one (docs/fusion.md, Streaming). What it fused before
stays in the distance.

Rows given with their ``time_s`` may come with gaps in time: each step counts as the
whole number of sample periods nearest to it (at least one), as
:func:`slipslide.io.logs.read_log` counts them, and the missing samples are filled as it
fills a short gap (each counter at one acceleration from its speed over the last 0.5 s
of rows to its step across the gap, :func:`slipslide.counter.gap_fill`; the
accelerometer interpolated),
so the distance after a dropout is the counters' own. A dropout so long that a counter
could have wrapped in it unseen (``max_speed_mps`` over its range) is filled all the
same and said in :attr:`TrainOdometer.warnings`; the batch runs split a log at a gap
longer than ``max_gap_s`` instead.

Counters are unwrapped as the batch readers read them (dither held, a one-sample spike
held, a reset counted on from its new value), and a reset or a spike said in
:attr:`TrainOdometer.warnings` as they say it, naming the axle and the row (the rows
given to :meth:`TrainOdometer.update`, from 1, as a log's data rows are numbered): the
compiled step flags a row with one, so an ordinary row costs nothing more.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from slipslide.axle import Axle
from slipslide.counter import (
    DITHER_PULSES,
    GRID_FOLLOW,
    entry_periods,
    gap_fill,
    grid_steps,
    max_step_pulses,
    may_wrap,
)
from slipslide.errors import InputError
from slipslide.fusion.checks import (
    JitterWatch,
    ReferenceWatch,
    _Moments,
    jitter_head,
    leaves_out,
    left_out_line,
)
from slipslide.fusion.dead import DeadJudgement, DeadWatch, dead_line
from slipslide.fusion.estimator import (
    FusionResult,
    _compensated,
    _result,
    axle_records,
    leave_out_axle,
    left_out_state,
    observer_starts,
    parameters,
    streaming_reference_line,
)
from slipslide.fusion.settings import FusionSettings
from slipslide.observer.start import start_samples
from slipslide.vehicle import MAX_SPECIFIC_FORCE_MPS2, Vehicle, no_vehicle_message


@dataclass(frozen=True, kw_only=True)
class TrainEstimate:
    """The train after one streamed row."""

    speed_mps: float
    accel_mps2: float
    distance_m: float
    distance_lo_m: float
    distance_hi_m: float
    state: dict[str, int]
    used: dict[str, bool]


_INT64 = np.dtype(np.int64)
#: What a counter value may be given as (but a truth value: _BOOLS)
_NUMBER = (int, float, np.integer, np.floating)
_CHUNK = 4096  # recorded rows an array (tests run more than this)
_new = object.__new__
_set = object.__setattr__


def _estimate(out: list[float], state: dict[str, int], used: dict[str, bool]) -> TrainEstimate:
    """``TrainEstimate(...)`` of a row's ``D, V, A, lo, hi`` and its axles' dicts (owned
    by it), made as its ``__init__`` would make it, in one write of its attributes: the
    frozen dataclass's ``__init__`` (seven guarded writes, keywords) took 1.7 us a row,
    this 0.5 us."""
    estimate = _new(TrainEstimate)
    _set(
        estimate,
        "__dict__",
        {
            "speed_mps": out[1],
            "accel_mps2": out[2],
            "distance_m": out[0],
            "distance_lo_m": out[3],
            "distance_hi_m": out[4],
            "state": state,
            "used": used,
        },
    )
    return estimate


#: the types of a truth value, which numpy takes for an integer but no counter gives
_BOOLS = frozenset((bool, np.bool_))


class TrainOdometer:
    """Causal fused odometry over every axle, one row at a time.

    Parameters
    ----------
    axles : mapping of str to Axle
    sample_rate_hz : float
    vehicle : Vehicle, optional
    settings : FusionSettings, optional
    accel : bool
        Whether rows come with an accelerometer value (its sign not checked: see the
        module).
    accel_sign : int
        1, or -1 when the sensor points backwards (the axles file's ``[accelerometer]
        sign``): each row's value is multiplied by it.
    record : bool
        Keep every output so that :meth:`finish` can return a :class:`FusionResult`
        (one sample per sample period: the samples filled in a gap in time included).
    max_speed_mps : float
        Fastest the train can run, m/s: a gap in time over which a counter could have
        wrapped at this speed is warned about (:attr:`warnings`).

    Examples
    --------
    >>> axle = Axle(circumference_m=3.0, powered=False)
    >>> odo = TrainOdometer({"a": axle, "b": axle}, 100.0)
    >>> for k in range(1000):                     # 0.5 m/s^2 from rest, 60 pulses of 5 cm
    ...     n = int(0.5 * 0.5 * (k / 100) ** 2 / 0.05)
    ...     est = odo.update([n, n])
    >>> round(est.speed_mps), round(est.distance_m)
    (5, 25)
    """

    def __init__(
        self,
        axles: Mapping[str, Axle],
        sample_rate_hz: float,
        *,
        vehicle: Vehicle | None = None,
        settings: FusionSettings | None = None,
        accel: bool = False,
        accel_sign: int = 1,
        record: bool = False,
        max_speed_mps: float = 70.0,
    ) -> None:
        from slipslide.engine import fusion as eng

        if accel_sign not in (1, -1) or isinstance(accel_sign, bool):
            raise InputError(f"must be 1 or -1, got {accel_sign!r}", field="accel_sign")
        if not axles:
            raise InputError("no axles to fuse")
        if not (
            isinstance(sample_rate_hz, int | float)
            and sample_rate_hz > 0
            and math.isfinite(sample_rate_hz)
        ):
            raise InputError(f"must be > 0, got {sample_rate_hz!r}", field="sample_rate_hz")
        for name, axle in axles.items():
            if axle.is_speed:
                raise InputError(
                    "is a speed channel: the streaming odometer takes counters only (fuse a "
                    "log of speed channels in batch: slipslide compensate)",
                    field=name,
                )
        self._eng = eng
        self.names = list(axles)
        self._axles = [axles[n] for n in self.names]
        self.sample_rate_hz = float(sample_rate_hz)
        self.vehicle = vehicle or Vehicle()
        self.settings = settings or FusionSettings()
        self.has_accel = accel
        self.accel_sign = int(accel_sign)
        n = len(self.names)
        self._ax = axle_records(self._axles, self.sample_rate_hz, self.settings)
        self._live = list(range(n))  # the axles in the compiled step (streaming rule 0b)
        # streaming rule 0: dead sensors, judged at the rows rule 0b's seconds end at
        # (_dead_k counts the rows since the last), warned of once per axle
        braking = self.settings.braking_accel_mps2
        self._dead = DeadWatch(n, self.sample_rate_hz, braking) if n >= 2 else None
        self._dead_k = -1
        self._restarted = False
        self._use_parameters(accel)
        self._train = np.zeros(1, dtype=eng.TRAIN_DTYPE)
        self._n = n
        self._shape = (n,)  # a row's
        # per axle (int64): last good raw value, count, counter modulus, raw value seen
        # last, largest plausible step, dither, the last value's code, dither said
        # (engine.fusion.unwrap_step)
        self._st = np.zeros((n, 8), dtype=np.int64)
        self._st[:, 2] = [a.counter_modulus for a in self._axles]
        self._st[:, 4] = [
            max_step_pulses(a, float(sample_rate_hz), max_speed_mps) for a in self._axles
        ]
        self._st[:, 5] = DITHER_PULSES
        self._pst = self._st.copy()  # the same, over the first second's buffered rows
        # the compiled step's outputs and running values (engine.fusion.stream_row): D, V,
        # A, lo, hi; per axle state, used, candidate, scale; measured distance;
        # compensated distance; pulse distance. A recorded row keeps w[: 5 + 5n].
        self._w = w = np.zeros(5 + 7 * n)
        self._out = w[:5]
        self._y = w[5 + 4 * n : 5 + 5 * n]  # measured distances
        self._zc = w[5 + 5 * n : 5 + 6 * n]  # compensated distances
        self._q = w[5 + 6 * n :]
        self._q[:] = [a.pulse_distance_m for a in self._axles]
        self._kept = w[: 5 + 5 * n]
        self._first = True
        # the first second's rows, buffered until the observers' start is fitted to them
        self._pending: list[tuple[NDArray[np.int64], float]] | None = []
        self._counts: list[NDArray[np.int64]] = []  # their unwrapped counts
        self.record = record
        self._chunks: list[NDArray[np.float64]] = []  # the recorded rows, _CHUNK at a time
        self._rec = np.empty((0, 5 + 5 * n))  # ... and the last ones (made on the first)
        self._rec_i = _CHUNK  # rows in it (as if full: the first recorded row makes it)
        self.max_speed_mps = float(max_speed_mps)
        #: What the unit noticed: a gap in time over which a counter may have wrapped, a
        #: counter reset or a one-sample spike (:meth:`_unwrapped`), a backwards
        #: accelerometer.
        self.warnings: list[str] = []
        self._row_no = 0  # rows given to update(), the data rows of a log, from 1
        # per axle: its implausible value held, while the next says what it was (its row,
        # step, and whether a gap's warning said it already), or None
        self._held: list[tuple[int, int, bool] | None] = [None] * n
        self._said: tuple[int, set[int]] = (0, set())  # a row, the axles a gap said
        self._told = [[0, 0] for _ in range(n)]  # per axle: spikes, resets warned
        self._replay = False  # running the buffered first second (their values said)
        self._last: tuple[float, NDArray[np.int64], float] | None = None  # time, raw, f
        # the rows' sample grid (counter.grid_steps): the step in, its periods, the state
        self._dt, self._m, self._grid = np.zeros(1), np.zeros(1, np.int64), np.zeros(2)
        self._T = 1.0 / float(sample_rate_hz)
        # the rows since the last gap, the last entry_k periods of them (a gap's entry rate)
        self._entry_k = entry_periods(self.sample_rate_hz)
        self._since_gap: deque[NDArray[np.int64]] = deque(maxlen=self._entry_k + 1)
        self._timed: bool | None = None  # rows come with time_s (None: no row yet)
        self._dup_said = False  # an exact duplicate row said
        self._estimate: TrainEstimate | None = None  # the last timed row's
        self._watch = _SignWatch(self.sample_rate_hz, float(self._q.max())) if accel else None
        # streaming rule 0b: the axles (indices) in the compiled step, those left out, and
        # once one is, the compiled step's own unwrap states and row array (the others'),
        # and where its row array's values go in the whole one (_step_without)
        self._left: list[int] = []
        self._unpowered = [a.powered is False for a in self._axles]
        # streaming rule 7: the driven axles' factor against the free-rolling reference,
        # and the lower bound's widening in force (a share of |D|)
        both = any(self._unpowered) and not all(self._unpowered)
        self._reference = ReferenceWatch(self._unpowered, self.sample_rate_hz) if both else None
        self._widen = 0.0
        self._widen_said = False
        # the batch's jitter check over the last moving seconds (a warning once per axle),
        # which hands each second's rows to streaming rule 7's check
        rows = self._reference.block if self._reference is not None else None
        self._jitter = JitterWatch(self._q, self.sample_rate_hz, rows) if n >= 2 else None
        self._stl = self._st
        self._wl = self._w
        self._src = self._dst = np.arange(0)
        # the axles' states and use as of the last row (copied into each estimate)
        self._state: dict[str, int] = {}
        self._used: dict[str, bool] = {}

    @classmethod
    def from_axles_file(
        cls,
        path: str | Path,
        *,
        sample_rate_hz: float | None = None,
        settings: FusionSettings | None = None,
        record: bool = False,
    ) -> TrainOdometer:
        """The odometer an axles file describes: its axles (in the file's order), its
        ``sample_rate_hz`` (or the one given), its ``[vehicle]``, its ``[accelerometer]``
        (rows then need its value, its ``sign`` applied here) and its ``[fusion]`` table
        (unless ``settings`` is given), as ``slipslide compensate`` reads them.

        A streaming unit cannot look ahead: a backwards accelerometer is not found before
        the first row, as the batch runs find it, but once 30 s of the axles' acceleration
        read against it (a warning, and it is left out from that row on; module
        docstring); a gap in time is filled when the rows come with their ``time_s``
        (:meth:`update`).
        """
        from slipslide.io.config import read_axles

        config = read_axles(path)
        rate = sample_rate_hz if sample_rate_hz is not None else config.sample_rate_hz
        if rate is None:
            raise InputError(
                "no sample_rate_hz in the axles file: give sample_rate_hz=", file=str(path)
            )
        if settings is None:
            settings = FusionSettings.from_mapping(dict(config.fusion), file=str(path))
        meter = config.accelerometer
        odometer = cls(
            config.axles,
            rate,
            vehicle=config.vehicle,
            settings=settings,
            accel=meter is not None,
            accel_sign=meter.sign if meter is not None else 1,
            record=record,
        )
        if config.vehicle is None:
            odometer.warnings.append(no_vehicle_message(path))
        return odometer

    def update(
        self,
        counts_row: Sequence[int] | NDArray | Mapping[str, int],
        accel: float | None = None,
        time_s: float | None = None,
    ) -> TrainEstimate:
        """Take one row of raw counter values (one per axle, in the axles' order, or a
        mapping of axle name to value).

        The first second of rows is buffered: the observers start from the state fitted to
        it when it shows motion (docs/fusion.md Step 1). Until it is full the estimate is
        provisional (the axles' mean counter distance and speed, unbounded); the recorded
        result (:meth:`finish`) is the batch one throughout.

        ``time_s``, the row's time (s, given on every row or on none): a step of more than
        one sample period is a gap, filled before this row (module docstring).
        """
        self._row_no += 1
        try:
            timed = time_s is not None
            if timed is not self._timed:
                if self._timed is not None:
                    raise InputError("give time_s on every row or on none", field="time_s")
                self._timed = timed
            raw = counts_row
            if not (isinstance(raw, np.ndarray) and raw.dtype is _INT64):
                raw = self._checked(counts_row)  # (any other int64 dtype too)
            elif raw.shape != self._shape:
                raise InputError(
                    f"needs {self._n} counter values, got {raw.shape}", field="counts_row"
                )
            if self.has_accel:
                try:
                    finite = math.isfinite(accel)  # type: ignore[arg-type]
                except TypeError:  # (None, a string)
                    finite = False
                if not finite:
                    raise InputError(
                        f"needs a finite accelerometer value, got {accel!r}", field="accel"
                    )
                a = float(accel)  # type: ignore[arg-type]
                if abs(a) > MAX_SPECIFIC_FORCE_MPS2:  # as the readers refuse it
                    raise InputError(
                        f"{a:g} m/s^2 is not a plausible specific force "
                        f"(|a| <= {MAX_SPECIFIC_FORCE_MPS2:g})",
                        field="accel",
                    )
                f = self.accel_sign * a
            else:
                if accel is not None:
                    raise InputError(
                        "this odometer was made without an accelerometer", field="accel"
                    )
                f = 0.0
            if time_s is not None:
                return self._timed_row(raw, f, time_s)
            if self._pending is None:
                return self._row(raw, f)
            return self._one(raw, f)
        except InputError as exc:  # refused: not a row of the result, nor of its numbering
            self._row_no -= 1
            if exc.row is None:
                exc.row = self._row_no + 1
            raise

    def _timed_row(self, raw: NDArray[np.int64], f: float, time_s: float) -> TrainEstimate:
        """A row at ``time_s``: the samples of a gap before it filled first."""
        t = float(time_s)
        if not math.isfinite(t):
            raise InputError(f"needs a finite time, got {time_s!r}", field="time_s")
        last = self._last
        grid = (float(self._grid[0]), float(self._grid[1]))  # as it was, if refused
        try:
            if last is not None:
                dt = t - last[0]
                if dt == 0 and np.array_equal(raw, last[1]) and f == last[2] and self._estimate:
                    # an exact duplicate row: taken once, as read_log drops it (not counted
                    # among the rows the warnings name), said the first time
                    self._row_no -= 1
                    if not self._dup_said:
                        self._dup_said = True
                        self.warnings.append(
                            f"a row after row {self._row_no} repeats it exactly (time and "
                            "values): taken once, as the readers drop a duplicated row (later "
                            "ones are not said)"
                        )
                    return self._estimate
                if not dt > 0:
                    raise InputError(
                        f"time goes back or repeats: {t!r} s after {last[0]!r} s",
                        field="time_s",
                    )
                self._dt[0] = dt  # its sample periods, as the readers count them
                grid_steps(self._dt, self._T, GRID_FOLLOW, self._m, self._grid)
                m = int(self._m[0])
                if m > 1:
                    self._in_range(raw)  # refused before the gap is filled
                    self._fill(last[1], raw, last[2], f, m, dt)
                    self._since_gap.clear()
            estimate = self._row(raw, f) if self._pending is None else self._one(raw, f)
        except InputError:  # (a counter value out of range): the unit is as it was
            self._grid[:] = grid
            raise
        self._last = (t, raw.copy(), f)
        self._since_gap.append(self._last[1])
        self._estimate = estimate
        return estimate

    def _fill(
        self, before: NDArray[np.int64], raw: NDArray[np.int64], f0: float, f1: float, m: int,
        dt: float,
    ) -> None:  # fmt: skip
        """The ``m - 1`` samples of a gap, as :func:`slipslide.io.logs.read_log` fills."""
        mod = self._st[:, 2]
        step = (raw - before) % mod
        wraps = [  # the batch's rule for a step across a gap
            name
            for name, axle in zip(self.names, self._axles, strict=True)
            if may_wrap(dt * self.max_speed_mps, axle)
        ]
        if wraps:
            self.warnings.append(
                f"a gap of {dt:.6g} s in time: the counter of {', '.join(wraps)} may have "
                f"wrapped in it unseen (at max_speed_mps = {self.max_speed_mps:g}); its step "
                "across the gap taken as the distance"
            )
        k = self._entry_k
        back = self._since_gap[0] if len(self._since_gap) == k + 1 else None
        inside = np.empty((m - 1, before.size), np.int64)
        crossing = []
        self._said = (self._row_no, set())  # the axles said here: not again (_unwrapped)
        for i, axle in enumerate(self._axles):
            if int(step[i]) > max_step_pulses(axle, self.sample_rate_hz / m, self.max_speed_mps):
                # no wheel turns that far in the gap: a reset inside it (the batch readers
                # split there); held, the row after it taken by the reset rule
                inside[:, i] = before[i]
                crossing.append(f"'{self.names[i]}' steps {int(step[i])} pulses")
                self._said[1].add(i)
                continue
            into = None if back is None else int((before[i] - back[i]) % mod[i])
            one = max_step_pulses(axle, self.sample_rate_hz, self.max_speed_mps)
            inside[:, i] = gap_fill(int(before[i]), int(step[i]), m, into, k, int(mod[i]), one)
        if crossing:
            self.warnings.append(
                f"a gap of {dt:.6g} s in time: across it {', '.join(crossing)}, more than a "
                "wheel turns in that time (a counter reset or jump inside the gap): held "
                "over the gap"
            )
        for j in range(1, m):
            self._one(inside[j - 1], f0 + (f1 - f0) * j / m)

    def _in_range(self, raw: NDArray[np.int64]) -> None:
        """Refuse a row with a counter value outside its counter's range."""
        bad = np.flatnonzero((raw < 0) | (raw >= self._st[:, 2]))
        if bad.size:
            raise self._range_error(raw, int(bad[0]))

    def _range_error(self, raw: NDArray[np.int64], i: int) -> InputError:
        return InputError(
            f"counter value {int(raw[i])} outside 0 .. 2^counter_bits - 1", field=self.names[i]
        )

    def _one(self, raw: NDArray[np.int64], f: float) -> TrainEstimate:
        """One sample period's row, checked."""
        pending = self._pending
        if pending is not None:
            # the first second is buffered: the observers' start is fitted to it
            self._in_range(raw)
            pending.append((raw.copy(), f))
            events = 0
            for i in range(self._n):  # unwrapped as the compiled step will
                events |= self._eng.unwrap_step(self._pst[i], int(raw[i]), len(pending) == 1)
            if events:
                self._unwrapped(raw, self._pst)
            self._counts.append(self._pst[:, 1].copy())
            if len(pending) < start_samples(self.sample_rate_hz):
                y = float(np.mean(self._pst[:, 1] * self._q))
                t = (len(pending) - 1) / self.sample_rate_hz
                return TrainEstimate(
                    speed_mps=y / t if t > 0 else 0.0,
                    accel_mps2=0.0,
                    distance_m=y,
                    distance_lo_m=-math.inf,
                    distance_hi_m=math.inf,
                    state=dict.fromkeys(self.names, 0),
                    used=dict.fromkeys(self.names, False),
                )
            return self._flush()
        return self._row(raw, f)

    def _flush(self) -> TrainEstimate:
        """Fit the start to the buffered rows, then run them (docs/fusion.md Step 1)."""
        pending = self._pending
        assert pending is not None
        self._pending = None
        y = np.array(self._counts, dtype=np.float64) * self._q
        self._counts = []
        start = observer_starts(np.ascontiguousarray(y.T), self._axles, self.sample_rate_hz)
        self._replay = True  # (their values said as they came)
        estimate = self._row(pending[0][0], pending[0][1], start)
        for raw, f in pending[1:]:
            estimate = self._row(raw, f)
        self._replay = False
        return estimate

    def _row(
        self, raw: NDArray[np.int64], f: float, start: NDArray[np.float64] | None = None
    ) -> TrainEstimate:
        """One row through the compiled step (``start``: the first row's fitted start)."""
        first = self._first
        if self._left:  # streaming rule 0b left an axle out
            bad = self._step_without(raw, f)
        else:
            bad = self._eng.stream_row(
                raw,
                f,
                first,
                self._train,
                self._ax,
                self._params,
                self._st,
                self._w,
            )
        if bad != -1:  # (-1: an ordinary row)
            if bad >= 0:
                raise self._range_error(raw, bad)
            if bad <= -3 and not self._replay:  # a value held, or what a held one was
                self._unwrapped(raw, self._st)
                if self._left:  # (a dither said: the compiled step's copy too)
                    self._stl[:, 7] = self._st[self._live, 7]
        if first and start is not None:
            self._eng.restart_from(self._train, self._ax, self._p, start, f, self._out)
            self._axles_kept()
        if not bad & 1 or first or self._restarted:  # (-2, -4) an axle's state or use
            self._restarted = False  # changed (or Step 2 started again): the dicts anew
            self._axle_dicts()
        self._first = False
        if self._widen:  # streaming rule 7: the row's lower bound (not Step 2's record)
            self._out[3] -= self._widen * abs(self._out[0])
        deadwatch = self._dead
        judged = None
        if deadwatch is not None:
            self._dead_k += 1
            if self._dead_k == deadwatch.m:  # a judgement row (r = m, 2m, ..)
                self._dead_k = 0
                judged = deadwatch.judge(self._y, self._live)
        jitter = self._jitter
        leave: list[tuple[int, float, float, int, float]] = []
        if jitter is not None:
            found = jitter.row(self._y)
            if found:
                leave = leaves_out(found, self._unpowered, self._live)
            for j, ratio, pulses2, seconds, over in found:
                where = f"by row {self._row_no}"
                if any(j == g[0] for g in leave):
                    continue  # (said as it is left out)
                span = f"the last {seconds} s while every axle counted, {where})"
                self.warnings.append(
                    jitter_head(self.names[j], ratio, pulses2, span)
                    + f", and {100 * over:+.1f} % of their counts: spurious or dropped pulses "
                    "(interference, a loose sensor)? The streaming unit goes on using it (it "
                    "leaves a free-rolling one out where it counts 1 % more or less)"
                )
        reference = self._reference  # (handed this row's second by the jitter watch)
        if reference is not None and reference.due and not leave:  # a judgement row
            self._widen = share = reference.judge()
            if share and not self._widen_said:
                self._widen_said = True
                self.warnings.append(streaming_reference_line(share, f"by row {self._row_no}"))
        watch = self._watch
        if watch is not None:  # the accelerometer's sign, second by second
            watch.fsum += f
            watch.k += 1
            if watch.k == watch.n:
                line = watch.second(self._y)
                if line is not None:
                    self.warnings.append(f"{line} (row {self._row_no})")
                    self._drop_accelerometer()
        if self.record:
            i = self._rec_i
            if i == _CHUNK:  # full, or none yet
                if self._rec.size:
                    self._chunks.append(self._rec)
                self._rec = np.empty((_CHUNK, self._kept.size))
                i = 0
            self._rec[i] = self._kept
            self._rec_i = i + 1
        estimate = _estimate(self._out.tolist(), self._state.copy(), self._used.copy())
        if judged is not None:  # after the row: from the next one on (before rule 0b)
            self._judged(judged, f)
        for gone in leave:  # after the row: from the next one on
            self.warnings.append(left_out_line(self.names[gone[0]], gone, f"by row {self._row_no}"))
            self._leave_out(gone[0], gone[4])
        if leave and reference is not None:  # streaming rule 7 starts again without them
            reference.restart(self._live)
            self._widen = 0.0
        return estimate

    def _axle_dicts(self) -> None:
        """The axles' state and use dicts anew (the compiled step's records; once an
        axle is left out, the row array's values of all of them)."""
        if self._left:
            n, w = len(self.names), self._w
            state = w[5 : 5 + n].astype(np.int64).tolist()
            used = (w[5 + n : 5 + 2 * n] != 0).tolist()
        else:
            state, used = self._ax["state"].tolist(), self._ax["used"].tolist()
        self._state = dict(zip(self.names, state, strict=True))
        self._used = dict(zip(self.names, used, strict=True))

    def _leave_out(self, j: int, over: float) -> None:
        """Streaming rule 0b (docs/fusion.md, Streaming): axle ``j``, judged ``over``
        more than the others, out of the compiled step from the next row on. The others'
        records go on as they were, their scales set back to 1; the bounds widen by what
        the train's distance has over the others' median count, or under it; ``j`` is put
        back as rule 0b puts it back (state 1 where it read more, 2 where less, unused,
        scale 1, its compensated distance following the train's)."""
        w, N = self._w, len(self.names)
        pos = self._live.index(j)
        keep = [k for k in range(len(self._live)) if k != pos]
        others = [self._live[k] for k in keep]
        ax = leave_out_axle(self._train, self._ax, keep, float(self._out[0]), self._y[others])
        n_old, n = len(self._live), len(others)
        wl = np.empty(5 + 7 * n)
        wl[:5] = self._wl[:5]
        for field in range(7):
            wl[5 + field * n : 5 + (field + 1) * n] = self._wl[5 + field * n_old + np.array(keep)]
        wl[5 + 3 * n : 5 + 4 * n] = 1.0  # the scales
        self._stl = np.ascontiguousarray(self._stl[keep])
        self._ax, self._wl, self._live = ax, wl, others
        self._left.append(j)
        live = np.array(others)
        self._src = np.concatenate(
            [np.arange(5)] + [5 + field * n + np.arange(n) for field in range(7)]
        )
        self._dst = np.concatenate([np.arange(5)] + [5 + field * N + live for field in range(7)])
        w[self._dst] = wl[self._src]
        w[5 + j] = left_out_state(over)
        w[5 + N + j] = w[5 + 2 * N + j] = 0.0  # not used, not a candidate
        w[5 + 3 * N + j] = 1.0
        self._use_parameters(self._accel_on)
        self._axle_dicts()

    def _step_without(self, raw: NDArray[np.int64], f: float) -> int:
        """The compiled step (:func:`~slipslide.engine.fusion.stream_row`) over the axles
        still in the fusion, the left-out ones' counters unwrapped beside it, and the
        row array of all of them (its return as the compiled step's)."""
        eng, st, w, N = self._eng, self._st, self._w, len(self.names)
        for j in self._left:
            if raw[j] < 0 or raw[j] >= st[j, 2]:
                return j
        live = self._live
        bad = eng.stream_row(
            np.ascontiguousarray(raw[live]), f, False, self._train, self._ax, self._params,
            self._stl, self._wl,
        )  # fmt: skip
        if bad >= 0:
            return live[bad]
        st[live] = self._stl
        events = 0
        for j in self._left:
            events |= eng.unwrap_step(st[j], int(raw[j]), False)
        D_prev = float(w[0])
        w[self._dst] = self._wl[self._src]
        dD = float(w[0]) - D_prev
        for j in self._left:  # measured: its own count; compensated: the train's steps
            w[5 + 4 * N + j] = st[j, 1] * self._q[j]
            w[5 + 5 * N + j] += dD
        flags = -1 - bad
        return -1 - (flags | (2 if events else 0))

    def _use_parameters(self, has_accel: bool) -> None:
        """The compiled step's parameters, with or without the accelerometer (one record
        in an array: the compiled step takes the array; a record is slow to pass)."""
        self._accel_on = has_accel  # (False once the accelerometer is dropped)
        out = self._dead.out if self._dead is not None else None
        self._params = parameters(
            [self._axles[i] for i in self._live if out is None or not out[i]],
            self.sample_rate_hz,
            self.vehicle,
            self.settings,
            has_accel=has_accel,
            adaptive=True,
        )
        self._p = self._params[0]

    def _drop_accelerometer(self) -> None:
        """Go on as a unit without an accelerometer (docs/fusion.md, Streaming): the
        prediction's acceleration, now followed from the axles under the jerk limit, starts
        from the train's acceleration in force; the coast allowance is the one without."""
        self._use_parameters(False)
        tr = self._train[0]
        tr["Ap"] = tr["A"]
        self._watch = None

    def _judged(self, judged: DeadJudgement, f: float) -> None:
        """Streaming rule 0 (docs/fusion.md, Streaming): the dead axles taken as standing
        from the next row on, Step 2's parameters those of the others, and, where one never
        counted, Step 2 started again from the others; each warned of the first time."""
        deadwatch = self._dead
        assert deadwatch is not None
        for j in judged.first:
            where = f"by row {self._row_no}"
            self.warnings.append(dead_line(self.names[j], judged.ran[j], where, judged.start))
        self._ax["dead"] = deadwatch.dead[self._live]
        self._use_parameters(self._accel_on)
        if judged.start is not None:
            self._eng.restart_dead(self._train[0], self._ax, self._p, f, judged.start)
            self._restarted = True  # (the records' states changed outside a row)

    def _unwrapped(self, raw: NDArray[np.int64], st: NDArray[np.int64]) -> None:
        """Warn of what the unwrapping of a row found (``st[:, 6]``, the codes of
        :func:`slipslide.engine.fusion.unwrap_step`), as the batch readers warn of the
        same events, naming the row (:attr:`warnings`): a value held because no wheel
        steps that far is, by the value after it, a counter reset (the counter went on
        from it) or a one-sample spike (it came back, or the next one is held too)."""
        eng = self._eng
        for i in np.flatnonzero(st[:, 6]).tolist():
            code, held = int(st[i, 6]), self._held[i]
            if code == eng.UNWRAP_DITHER:  # the first of this axle's, once
                self._st[i, 7] = self._pst[i, 7] = 1
                self.warnings.append(
                    f"axle '{self.names[i]}': a value 1-{DITHER_PULSES} pulses below the "
                    f"count before it (row {self._row_no}; a wheel rocking at a pulse edge) "
                    "held at that count, as any later ones are (not warned one by one)"
                )
            elif code == eng.UNWRAP_HELD:
                if held is not None:
                    self._said_of(i, held, reset=False)
                step = int((int(raw[i]) - int(st[i, 0])) % int(st[i, 2]))
                said = self._said[0] == self._row_no and i in self._said[1]
                self._held[i] = (self._row_no, step, said)
            elif held is not None:
                self._held[i] = None
                self._said_of(i, held, reset=code == eng.UNWRAP_RESET)

    def _said_of(self, i: int, held: tuple[int, int, bool], *, reset: bool) -> None:
        """The warning for axle ``i``'s held value ``held`` (row, step, said by a gap's
        warning already), a reset or a spike: the first :data:`WARN_EACH` of each kind
        an axle has one by one, then one line that more follow (the list stays short)."""
        row, step, said = held
        told = self._told[i]
        k = int(reset)
        if said or told[k] > WARN_EACH:
            return
        told[k] += 1
        name = self.names[i]
        if told[k] > WARN_EACH:
            what = "counter resets or jumps" if reset else "one-sample counter spikes"
            line = f"axle '{name}': more {what} from row {row} on, not warned one by one"
        elif reset:
            line = (
                f"counter reset or jump at row {row} of axle '{name}' (a step of {step} "
                "pulses), a step no wheel can make: counted on from the new value (the "
                "step into that row taken as the one after it; the batch runs split the "
                "log there)"
            )
        else:
            line = (
                f"axle '{name}': one-sample counter spike (row {row}, a step of {step} "
                "pulses) held at the last good count"
            )
        self.warnings.append(line)

    def _axles_kept(self) -> None:
        """The axles' state, used, candidate and scale into ``w`` as the compiled step
        writes them, after :func:`~slipslide.engine.fusion.restart_from` (its Step 2 start
        sets them as the first row's did, today: kept so that a start that changes them
        is recorded as it is)."""
        ax, w, n = self._ax, self._w, self._n
        for j, field in enumerate(("state", "used", "candidate", "s")):
            w[5 + j * n : 5 + (j + 1) * n] = ax[field]

    def _checked(
        self, counts_row: Sequence[int] | NDArray | Mapping[str, int]
    ) -> NDArray[np.int64]:
        """The row as int64 counter values, or a clear error (not a whole number, NaN...);
        a mapping of axle name to value is taken in the axles' order."""
        if isinstance(counts_row, Mapping):
            if set(counts_row) != set(self.names):
                raise InputError(
                    f"needs one counter value for each axle ({', '.join(self.names)}), got "
                    f"{', '.join(map(str, counts_row)) or 'none'}",
                    field="counts_row",
                )
            counts_row = [counts_row[name] for name in self.names]
        if not isinstance(counts_row, np.ndarray) and not _BOOLS.isdisjoint(map(type, counts_row)):
            for name, value in zip(self.names, counts_row, strict=False):
                if type(value) in _BOOLS:  # (an int to numpy, not a count)
                    raise InputError(f"counter value {value!r} is not a whole number", field=name)
        raw = np.asarray(counts_row)
        if raw.shape != (self._n,):
            raise InputError(
                f"needs {self._n} counter values (one per axle: {', '.join(self.names)}), got "
                f"{raw.size} (shape {raw.shape})",
                field="counts_row",
            )
        whole = raw.dtype.kind in "iu" or (
            raw.dtype.kind == "f"
            and bool(np.all(np.isfinite(raw)))
            and bool(np.all(raw == np.round(raw)))
        )
        if not whole:  # name the first axle whose value is not a whole number
            given = raw.tolist() if isinstance(counts_row, np.ndarray) else list(counts_row)
            for name, value in zip(self.names, given, strict=True):
                ok = isinstance(value, _NUMBER) and type(value) not in _BOOLS
                if not (ok and math.isfinite(value) and value == round(value)):
                    raise InputError(f"counter value {value!r} is not a whole number", field=name)
        try:  # (whole numbers of any kind, e.g. Python ints beyond 64 bits)
            return np.ascontiguousarray(raw.astype(np.int64))
        except (OverflowError, TypeError, ValueError):
            raise InputError(
                f"counter values must be whole numbers of at most 64 bits, got {raw.tolist()}",
                field="counts_row",
            ) from None

    @property
    def axle_distance_m(self) -> dict[str, float]:
        """Each axle's compensated distance so far, m."""
        return dict(zip(self.names, self._zc.tolist(), strict=True))

    def finish(self) -> FusionResult:
        """The recorded causal result (``record=True``), equal to ``fuse(..., smooth=False)``
        over the rows so far: the unit goes on taking rows after it, and a later call
        returns the longer result."""
        if not self.record:
            raise InputError("finish() needs TrainOdometer(..., record=True)")
        if self._pending:  # a log shorter than the start fit
            self._flush()
        for i, held in enumerate(self._held):
            if held is not None and not held[2]:  # the last row's value held: a spike
                self._said_of(i, held, reset=False)
                self._held[i] = (held[0], held[1], True)  # (said: not again)
        rows = np.concatenate([*self._chunks, self._rec[: self._rec_i]])  # (N, 5 + 5n)
        if rows.shape[0] < 2:
            raise InputError("needs at least two rows")
        n = self._n

        def cols(j: int, width: int, dtype: Any = np.float64) -> NDArray:
            return np.ascontiguousarray(rows[:, j : j + width].T.astype(dtype))  # (width, N)

        out = cols(0, 5)  # D, V, A, lo, hi
        state = cols(5, n, np.int8)
        used = cols(5 + n, n, np.bool_)
        excluded = ~cols(5 + 2 * n, n, np.bool_)
        scale_k = cols(5 + 3 * n, n)
        y = cols(5 + 4 * n, n)
        z = _compensated(y, out[0], excluded, scale_k)
        result = _result(
            self.names,
            self.sample_rate_hz,
            out,
            state,
            used,
            z,
            y - y[:, :1],
            np.ascontiguousarray(scale_k[:, -1]),
            False,
            excluded,
        )
        if not self._left:
            return result
        faulty = [name for i, name in enumerate(self.names) if i in self._left]
        return dataclasses.replace(result, faulty=faulty)


class _SignWatch:
    """The accelerometer's sign against the axles, as a streaming unit can check it
    (:func:`slipslide.fusion.checks.accelerometer_fit` checks a whole log): each second
    the axles' acceleration (the median over the axles of the second difference of their
    counted distances a second apart) against the accelerometer's mean over the two
    seconds it spans, in the seconds whose axles' accelerations agree within
    :data:`SIGN_AGREE_MPS2` (plus two pulses of the coarsest axle over the span: a
    slipping, sliding or pulse-dropping axle of two is not the median's minority, and
    those seconds correlated a correctly mounted sensor at -0.35 to -0.47 with the axles
    over a helper's logs' first 30 s); once at least :data:`SIGN_WATCH_S` of them vary by at least
    :data:`~slipslide.fusion.checks.SIGN_MIN_STD_MPS2` and correlate below
    :data:`~slipslide.fusion.checks.SIGN_CORRELATION`, one warning (and the unit leaves
    the accelerometer out, :meth:`TrainOdometer._drop_accelerometer`)."""

    def __init__(self, rate: float, q_max: float) -> None:
        self.n = max(1, round(rate))  # rows in a second
        self.span = self.n / rate  # s
        self.agree = SIGN_AGREE_MPS2 + 2.0 * q_max / self.span**2  # m/s^2
        self.k = 0
        self.fsum = 0.0
        self.y: list[NDArray[np.float64]] = []  # the last three seconds' counted distances
        self.f: list[float] = []  # the last two seconds' mean accelerometer
        self.moments = _Moments()  # of (accelerometer, axles), one pair a second
        self.done = False

    def second(self, y: NDArray[np.float64]) -> str | None:
        """A second ended at counted distances ``y`` (per axle): the warning, once."""
        from slipslide.fusion.checks import SIGN_CORRELATION, SIGN_MIN_STD_MPS2

        self.y = [*self.y[-2:], y.copy()]
        self.f = [*self.f[-1:], self.fsum / self.k]
        self.k = 0
        self.fsum = 0.0
        if self.done or len(self.y) < 3:
            return None
        y0, y1, y2 = self.y
        each = (y2 - 2 * y1 + y0) / self.span**2
        moved = y2 > y0
        if moved.any():  # (an axle that counted nothing over the 2 s: dead, or locked)
            each = each[moved]
        if float(each.max() - each.min()) > self.agree:
            return None  # the axles disagree: some slip, slide or lose pulses
        a = float(np.median(each))
        x = (self.f[0] + self.f[1]) / 2
        mo = self.moments
        mo.add(np.array([x]), np.array([a]))
        if mo.n * self.span < SIGN_WATCH_S or mo.m2[0] <= 0.0:
            return None
        if math.sqrt(mo.m2[1] / mo.n) < SIGN_MIN_STD_MPS2:
            return None
        r = mo.co / math.sqrt(mo.m2[0] * mo.m2[1])
        if r >= SIGN_CORRELATION:
            return None
        self.done = True
        return (
            f"the accelerometer reads against the axles (correlation {r:.2f} with their "
            f"acceleration over {mo.n * self.span:.0f} s): is [accelerometer] sign right? (-1 "
            "when the sensor points backwards); left out from here on, as a batch run leaves "
            "it out (the distance before may carry what it fused)"
        )


#: Seconds of the axles' and the accelerometer's accelerations before the streaming
#: sign check says anything (the batch check reads the whole log).
SIGN_WATCH_S = 30.0

#: m/s^2: the streaming sign check takes the seconds whose axles' accelerations agree
#: within this (and two pulses of the coarsest axle over the second).
SIGN_AGREE_MPS2 = 0.1


#: Counter resets, and one-sample spikes, of an axle the streaming unit warns of one by
#: one (then once that more follow).
WARN_EACH = 5
