"""Streaming odometer: one sample at a time, as an onboard unit runs (ALGORITHM.md §4).

:class:`Odometer` keeps only the window's ring buffers and a few scalars, so its memory
is bounded by the window however long it runs. It calls the same compiled step as the
batch :func:`~slipslide.compensate_axle`; with ``record=True`` its :meth:`~Odometer.finish`
returns a result equal to the batch one sample for sample.

An onboard unit cannot rewrite the past: it applies an accepted interval's correction
when the interval closes (the sample it is decided at, about one window after the slip
ended), so :attr:`Estimate.distance_m` is the batch result's ``distance_online_m``. The
batch ``distance_m`` re-integrates the distance from ``k1`` (the paper's Step 6) and
equals the onboard distance from each decided sample on; ``finish()`` gives both.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from slipslide.axle import Axle
from slipslide.counter import StreamingUnwrapper
from slipslide.engine import layout
from slipslide.engine.loop import run_axle
from slipslide.observer.start import AT_REST, Start, start_samples
from slipslide.result import AxleResult, Event
from slipslide.runner import (
    assemble_result,
    check_rate,
    gains_for,
    needs_start_fit,
    new_engine_state,
    observer_start,
    open_event,
)
from slipslide.settings import Settings
from slipslide.vehicle import Vehicle


class Estimate(NamedTuple):
    """What the unit reports after one sample (a named tuple: cheap to make per sample).

    Attributes
    ----------
    speed_mps : float
        Observer speed now, m/s (a slip's speed is only replaced in hindsight).
    accel_mps2 : float
        Observer acceleration now, m/s^2.
    distance_m : float
        Distance with every correction decided so far, m.
    in_interval : bool
        Whether a slip/slide interval is open.
    event : Event or None
        The interval decided at this sample, if any.
    """

    speed_mps: float
    accel_mps2: float
    distance_m: float
    in_interval: bool
    event: Event | None = None


def _entry_point(*args: Any) -> Callable[..., tuple[int, int]]:
    """The compiled entry of :func:`~slipslide.engine.loop.run_axle` for these argument types.

    Calling it directly skips numba's per-call type dispatch (about 0.7 us of the few
    microseconds a streaming sample costs). A zero-length call compiles it if needed
    and leaves the state as it is.
    """
    import numba

    run_axle(*args)
    signature = tuple(numba.typeof(a) for a in args)
    entry = getattr(run_axle.overloads.get(signature), "entry_point", None)
    return run_axle if entry is None else entry


class Odometer:
    """Slip/slide-compensated odometry of one axle, one counter reading at a time.

    Parameters
    ----------
    axle : Axle
    sample_rate_hz : float
    settings : Settings, optional
        ``method`` must be ``"paper"`` or ``"raw"`` (truncation needs hindsight-free
        integration only and is a batch baseline).
    record : bool
        Keep every sample so that :meth:`finish` can return the whole result.
    vehicle : Vehicle, optional
        The train's acceleration limits for Step 5's size guard (default: the most
        permissive class), as in :func:`~slipslide.compensate_axle`.

    Examples
    --------
    >>> from slipslide import Axle
    >>> odo = Odometer(Axle(circumference_m=3.0), record=True)
    >>> for k in range(3000):                   # at rest, then one pulse per sample
    ...     est = odo.update(max(0, k - 1000) % 65536)
    >>> round(est.speed_mps, 2)
    5.0
    >>> odo.finish().distance_m.size
    3000
    """

    def __init__(
        self,
        axle: Axle,
        sample_rate_hz: float = 100.0,
        settings: Settings | None = None,
        record: bool = False,
        vehicle: Vehicle | None = None,
    ) -> None:
        self.axle = axle
        self.settings = Settings() if settings is None else settings
        from slipslide.errors import InputError

        if axle.is_speed:
            raise InputError(
                "is a speed channel: the streaming Odometer takes counters only (a log of "
                "speed channels: slipslide.compensate_speeds or slipslide compensate)",
                field="signal",
            )
        if self.settings.method == "truncation":
            raise InputError("the streaming Odometer runs 'paper' or 'raw'", field="method")
        if self.settings.reference_axle:
            raise InputError(
                "a reference axle needs the other axle's samples too: use it in batch "
                "(slipslide compensate, or apply_reference on the axles' results)",
                field="reference_axle",
            )
        self.sample_rate_hz = check_rate(sample_rate_hz)
        self.record = record
        self._vehicle = vehicle
        self._table = layout.new_events(1)  # room for the one event a sample can decide
        self._count = np.empty(1, np.int64)
        self._out = np.empty((5, 1))
        self._scale = axle.pulse_distance_m
        # auto / moving: the start is fitted to the first second, which is buffered
        self._pending: list[int] | None = [] if needs_start_fit(self.settings) else None
        self._begin(AT_REST)
        self._unwrap = StreamingUnwrapper(
            axle, sample_rate_hz=self.sample_rate_hz, max_speed_mps=self.settings.max_speed_mps
        )
        self.events_decided = 0
        self.last_event: Event | None = None
        self._events: list[Event] = []
        self._spikes: list[int] = []
        self._rec = [array("d") for _ in range(5)]

    def _begin(self, start: Start) -> None:
        """Fresh engine state and the compiled entry for this start."""
        self._gains = gains_for(self.axle, self.sample_rate_hz, self.settings, start).table
        self._state, self._params, self._bufs = new_engine_state(
            self.settings, self.sample_rate_hz, self._vehicle, self._scale, start
        )
        # the same argument objects every sample: the count array is refilled in place
        self._args = (
            self._count,
            self._scale,
            0,
            self._state,
            self._params,
            self._bufs,
            self._gains,
            self._table,
            0,
            self._out,
        )
        self._run = _entry_point(np.empty(0, np.int64), *self._args[1:])
        self._open = self._state["open"]  # a view: read without a copy

    @property
    def samples(self) -> int:
        """Samples taken so far."""
        return int(self._state[0]["k"])

    def update(self, count: int) -> Estimate:
        """Take one raw counter reading; return the estimate after it.

        With ``observer_start`` ``auto`` (the default) or ``moving`` the first second of
        readings is buffered to fit the start (:mod:`slipslide.observer.start`); until it
        is full the estimate is provisional: the counter's distance since the first
        reading and its mean speed, no acceleration. The recorded result
        (:meth:`finish`) is the batch one throughout.
        """
        unwrap = self._unwrap
        spikes_before = unwrap.spikes
        unwrapped = unwrap.push(count)
        pending = self._pending
        if pending is not None:
            if unwrap.spikes != spikes_before:
                self._spikes.append(unwrap.index)
            pending.append(unwrapped)
            if len(pending) < start_samples(self.sample_rate_hz):
                y = (unwrapped - pending[0]) * self._scale
                t = (len(pending) - 1) / self.sample_rate_hz
                return Estimate(y / t if t > 0 else 0.0, 0.0, y, False, None)
            return self._flush()
        return self._step(unwrapped, unwrap.spikes != spikes_before)

    def _flush(self) -> Estimate:
        """The start fitted to the buffered first second; run the engine over it."""
        pending = self._pending
        assert pending is not None
        self._pending = None
        counts = np.asarray(pending, np.int64)
        self._begin(observer_start(counts, self.axle, self.sample_rate_hz, self.settings))
        estimate = None
        for c in pending:
            estimate = self._step(int(c), False)
        assert estimate is not None
        return estimate

    def _step(self, unwrapped: int, spiked: bool) -> Estimate:
        """One unwrapped count through the compiled loop."""
        self._count[0] = unwrapped
        decided = self._run(*self._args)[1]
        v, a, s, draw, dist = self._out[:, 0].tolist()
        event = None
        if decided:
            event = Event.from_record(self._table[0], self.sample_rate_hz, 0.0)
            self.events_decided += 1
            self.last_event = event
        if self.record:
            rec = self._rec
            rec[0].append(v)
            rec[1].append(a)
            rec[2].append(s)
            rec[3].append(draw)
            rec[4].append(dist)
            if event is not None:
                self._events.append(event)
            if spiked:
                self._spikes.append(self._unwrap.index)
        return Estimate(v, a, dist, self._open[0] == 1, event)

    def finish(self) -> AxleResult:
        """The whole run as :func:`~slipslide.compensate_axle` would return it."""
        if not self.record:
            raise RuntimeError("finish() needs Odometer(..., record=True)")
        if self._pending:  # a log shorter than the start fit
            self._flush()
        n = self.samples
        events = list(self._events)
        last = open_event(self._state, n, self.sample_rate_hz, 0.0)
        if last is not None:
            events.append(last)
        arrays = [np.frombuffer(r, dtype=np.float64).copy() for r in self._rec]
        return assemble_result(
            axle=self.axle,
            settings=self.settings,
            sample_rate_hz=self.sample_rate_hz,
            start_time_s=0.0,
            speed=arrays[0],
            accel=arrays[1],
            deviation=arrays[2],
            distance_raw=arrays[3],
            distance=arrays[4],
            events=events,
            spikes=np.asarray(self._spikes, np.int64),
        )
