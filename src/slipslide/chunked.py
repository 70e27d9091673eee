"""``slipslide compensate`` over a big log in chunks: bounded memory, the whole-log results.

:func:`compensate_chunked` reads the log in record batches (:func:`slipslide.io.chunks.scan_log`:
the same checks, repairs and segments as :func:`~slipslide.io.logs.read_log`), keeps the
regularised samples on disk, and writes the output incrementally (Parquet row groups or
CSV batches) to a temporary file renamed onto the output at the end
(:mod:`slipslide.io.atomic`: nothing is replaced when a run fails). Per segment:

* the counters are unwrapped chunk by chunk (:func:`~slipslide.io.chunks.unwrap_segment`);
* **per axle** the compiled loop of ALGORITHM.md section 4 (:func:`slipslide.engine.loop.run_axle`)
  resumes from its state record; the batch re-integration of an accepted interval from
  ``k1`` (Step 6 in hindsight) is applied to the samples still held: a sample is written
  only once no interval can start at or before it (the deviation window plus one sample
  before the current one, or the open interval's ``k1``);
* **the fused odometry** (ALGORITHM.md section 8, docs/fusion.md) runs its passes over the
  chunks with their states carried (:func:`slipslide.engine.fusion.causal_pass`, each
  axle's observer run on the way): the adaptive forward pass (the scales), the forward
  pass with fixed scales (its per-sample results spilled to disk), the backward pass over
  the chunks in reverse order (spilled; Step 3 rule 4's support test carried over the
  chunk borders), then Step 3's assembly (:func:`~slipslide.engine.fusion.smooth_assemble`,
  the observers' outputs from :func:`~slipslide.engine.fusion.observe_chunk`) over
  windows that begin and end at a sample with a trusted axle, so a gap bridge is always
  computed whole; the train distance and the axles' compensated distances of a
  window are continued from the previous window's last sample in the assembly's own
  order of sums (:func:`slipslide.engine.fusion.continue_distances`), its bounds by their widths.

Beside them, as the whole-log path (:func:`slipslide.pipeline.compensate_log`): the
settings are read by the same function (:func:`slipslide.pipeline.read_run_settings`: a
settings file's ``[fusion]`` table, the warnings about a preset and paper-only keys); the
truncation baseline carries its running sums over the chunks (:class:`_Truncation`); a
``reference_axle`` rebuilds refused intervals per segment with ``apply_reference``'s
arithmetic, applied as the chunks are written (:meth:`_Run._rebuild`); a fused log's
breaks take the one break step of both paths (:func:`slipslide.segments.fused_break`);
with an accelerometer, every segment is unwrapped before the first is fused and its sign
checked against the counted distances read across them (:meth:`_Run._check_accelerometer`,
as :func:`slipslide.pipeline.fuse_log`): one that reads against the axles is left out of
the fusion; the check of the axles' factors (:mod:`slipslide.fusion.checks`) reads the
counted distances kept on disk once the dead axles are known.

Everything written equals the whole-log path's bit for bit (the tests compare the files)
except the fusion's distance bounds (``train_distance_lo_m``/``hi_m``), whose widths are
recovered from each window's bounds: they differ by rounding, below 1e-12 m in the tests
(the ``--json`` summary's bounds with them).
The warnings are the same lines; the accelerometer-sign check's correlation is merged
chunk by chunk, so it may differ from the whole log's in its last digits
(:func:`slipslide.fusion.checks.accelerometer_fit`; the two paths decide differently only
when it sits within about 1e-12 of the threshold). Speed channels
(:func:`slipslide.io.chunks.scan_speed_log`) are read as the whole-log path reads them and
run as counters are, their speeds for counts; an MDF4 log of counters is read a range of
records at a time (:func:`slipslide.io.mdf.mdf_batches`). An accelerometer beside speed
channels or in an MDF4 log is not done here (:class:`NotChunkable`: the command says it
takes the whole-log path).
"""

from __future__ import annotations

import dataclasses
import itertools
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from slipslide.axle import Axle
from slipslide.codes import Reason
from slipslide.compensator.reference import rebuilt_interval
from slipslide.counter import may_wrap
from slipslide.errors import InputError
from slipslide.io.chunks import (
    DEFAULT_CHUNK_ROWS,
    ChunkStore,
    ScannedLog,
    remove_folder,
    scan_log,
    scan_speed_log,
    temporary_folder,
    unwrap_segment,
)
from slipslide.result import Event
from slipslide.segments import (
    FusedEnd,
    FusedOffsets,
    axle_wrap_message,
    beyond_reach,
    counter_step,
    filled_widths,
    fused_break,
    fused_wrap_warnings,
    short_part_message,
    step_if_distance,
)
from slipslide.settings import Settings
from slipslide.threads import available_threads

#: Environment variable that forces the chunked path with this many rows per chunk.
CHUNK_ROWS_ENV = "SLIPSLIDE_CHUNK_ROWS"


class NotChunkable(Exception):
    """The run needs something the chunked path does not do (the reason is the message)."""


@dataclass(frozen=True, kw_only=True)
class ChunkedRun:
    """What :func:`compensate_chunked` did (the output is already written).

    Attributes
    ----------
    log_path : str
    samples : int
    sample_rate_hz : float
    method : str
        The method that ran (``fusion``, ``paper`` or ``truncation``).
    warnings : tuple of str
        As :attr:`CompensatedLog.warnings`: the whole run's first, then by row
        (:func:`slipslide.pipeline.by_row`).
    axles : dict
        Per axle the figures of :meth:`CompensatedLog.summary`.
    train : dict or None
        The fused train distance and bounds at the end (:meth:`CompensatedLog.train_summary`).
    """

    log_path: str
    samples: int
    sample_rate_hz: float
    method: str
    warnings: tuple[str, ...]
    axles: dict[str, dict[str, Any]]
    train: dict[str, Any] | None


# --- the output -------------------------------------------------------------------------


class _Writer:
    """Columns appended batch by batch to a CSV, gzip'd CSV or Parquet file (by its name)."""

    def __init__(self, tmp: Path, kind: str) -> None:
        self.tmp, self.kind = tmp, kind
        self._writer: Any = None
        self._stream: Any = None

    def write(self, columns: dict[str, NDArray]) -> None:
        import pyarrow as pa

        arrays = [pa.array(v) for v in columns.values()]
        if self._writer is None:
            schema = pa.schema(
                [pa.field(n, a.type, nullable=False) for n, a in zip(columns, arrays, strict=True)]
            )
            if self.kind == "parquet":
                import pyarrow.parquet as pq

                stats = ["time_s"] if "time_s" in columns else False
                self._writer = pq.ParquetWriter(
                    str(self.tmp),
                    schema,
                    compression="none",
                    use_dictionary=False,
                    write_statistics=stats,
                )
            else:
                import pyarrow.csv as pacsv

                target: Any = str(self.tmp)
                if self.kind == "csv.gz":
                    self._stream = pa.CompressedOutputStream(str(self.tmp), "gzip")
                    target = self._stream
                options = pacsv.WriteOptions(quoting_style="needed")
                self._writer = pacsv.CSVWriter(target, schema, write_options=options)
            self.schema = schema
        self._writer.write_table(pa.Table.from_arrays(arrays, schema=self.schema))

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
        if self._stream is not None:
            self._stream.close()


def _write_columns(path: str, columns: dict[str, Any]) -> None:
    from slipslide.io.tables import write_table

    write_table(path, columns)


# --- per axle (paper, raw) ----------------------------------------------------------------


def _axle_stream(
    counts_of: Callable[[int, int], NDArray[np.int64]],
    size: int,
    axle: Axle,
    rate: float,
    settings: Settings,
    chunk_rows: int,
    emit: Callable[[dict[str, NDArray]], None],
    vehicle: Any = None,
    speed: _SpeedFacts | None = None,
) -> list[Event]:
    """The per-axle loop over one segment of ``size`` samples (``counts_of(a, b)`` its
    unwrapped counts), as :func:`slipslide.pipeline.compensate_counts`: ``emit`` gets the
    segment's six output columns block by block in order; returns the events (indices of
    the segment, times from the segment's start as the whole-log path's parts). A speed
    channel (``speed``: its facts over the segment): ``counts_of`` gives its speeds,
    m/s, as :func:`slipslide.pipeline.compensate_speeds`."""
    from slipslide.codes import Interpolation
    from slipslide.engine import layout
    from slipslide.engine.compensator import reintegrate
    from slipslide.engine.loop import run_axle
    from slipslide.observer.start import start_samples
    from slipslide.runner import gains_for, new_engine_state, observer_start, open_event

    scale = axle.pulse_distance_m
    if speed is not None:  # as compensate_speeds: from its first message's speed
        from slipslide.pipeline import speed_gains_for

        gains = speed_gains_for(axle, rate, settings, speed.longest_empty)
        state, params, bufs = new_engine_state(settings, rate, vehicle, 0.0)
        state[0]["v"] = speed.first_mps
        scale = 1.0
    else:
        # the observer's start from the segment's first second, as the whole-log path's
        head = counts_of(0, min(size, start_samples(rate) + 1))
        begin = observer_start(head, axle, rate, settings)
        gains = gains_for(axle, rate, settings, begin).table
        state, params, bufs = new_engine_state(settings, rate, vehicle, scale, begin)
    margin = bufs.shape[1] + 1
    table = layout.new_events(256)
    n_events = 0
    events: list[Event] = []
    T = 1.0 / rate
    code = int(Interpolation.from_label(settings.interpolation))
    paper = settings.method == "paper"
    truncation = _Truncation(settings, T) if settings.method == "truncation" else None
    held_start = 0
    held: dict[str, NDArray] = {}

    def release(upto: int) -> None:
        nonlocal held_start, held
        n = upto - held_start
        if n <= 0:
            return
        emit({k: v[:n] for k, v in held.items()})
        held = {k: v[n:].copy() for k, v in held.items()}
        held_start = upto

    for a in range(0, size, chunk_rows):
        b = min(a + chunk_rows, size)
        counts = np.ascontiguousarray(counts_of(a, b))
        out = np.empty((5, b - a))
        start = 0
        before = n_events
        while start < b - a:
            done, n_events = run_axle(
                counts, scale, start, state, params, bufs, gains, table, n_events, out,
                speed is not None,
            )  # fmt: skip
            start += done
            if n_events == table.shape[0]:
                table = np.concatenate([table, layout.new_events(table.shape[0])])
        block = {
            "speed_raw": out[0],
            "accel": out[1],
            "distance_raw": out[3],
            "speed": out[0].copy(),
            "distance": out[4].copy(),
            "slip": np.zeros(b - a, np.uint8),
        }
        if truncation is not None:  # the detector is off: no interval
            truncation.apply(block)
        held = block if not held else {k: np.concatenate([held[k], block[k]]) for k in held}
        for j in range(before, n_events):
            e = Event.from_record(table[j], rate, 0.0)
            events.append(e)
            _apply(held, held_start, e, T, code, reintegrate)
        st = state[0]
        first_open = int(st["k1"]) if st["open"] == 1 else int(st["k"])
        if paper:
            release(max(min(first_open - margin, b), held_start))
        else:
            release(b)
    last = open_event(state, size, rate, 0.0)
    if last is not None:
        events.append(last)
        held["slip"][max(last.start_index - held_start, 0) : last.end_index + 1 - held_start] = 1
    release(size)
    return events


@dataclass(frozen=True)
class _SpeedFacts:
    """What a speed channel's runs over a segment take from all of it: its longest run of
    empty samples (the gain table's rows), its first message's speed and the first and
    last samples with a message (the segment's)."""

    longest_empty: int
    first_mps: float
    first: int
    last: int


def _speed_facts(
    read: Callable[[int, int], NDArray[np.float64]], size: int, chunk_rows: int, n: int
) -> list[_SpeedFacts]:
    """:class:`_SpeedFacts` of each of ``n`` speed channels over a segment of ``size``
    samples (``read(a, b)``: samples x channels), chunk by chunk."""
    longest, run = [0] * n, [0] * n
    first, last, first_v = [-1] * n, [-1] * n, [0.0] * n
    for a in range(0, size, chunk_rows):
        b = min(a + chunk_rows, size)
        v = read(a, b)
        for i in range(n):
            known = np.flatnonzero(~np.isnan(v[:, i]))
            if known.size == 0:
                run[i] += b - a
                longest[i] = max(longest[i], run[i])
                continue
            if first[i] < 0:
                first[i], first_v[i] = a + int(known[0]), float(v[known[0], i])
            last[i] = a + int(known[-1])
            inner = int((np.diff(known) - 1).max(initial=0))
            longest[i] = max(longest[i], run[i] + int(known[0]), inner)
            run[i] = b - a - 1 - int(known[-1])
            longest[i] = max(longest[i], run[i])
    return [_SpeedFacts(longest[i], first_v[i], first[i], last[i]) for i in range(n)]


def _grid(size: int, chunk_rows: int, first: int, last: int) -> list[tuple[int, int]]:
    """Chunks of ``chunk_rows`` over ``size`` samples, the first one reaching past sample
    ``first`` and the last one beginning at or before ``last`` (a speed channel's observer
    starts at its first message in the first chunk a pass reads, its last going
    backwards: the whole segment's)."""
    bounds = [0]
    x = max(chunk_rows, first + 1)
    while x < size and x <= last:
        bounds.append(x)
        x += chunk_rows
    bounds.append(size)
    return list(itertools.pairwise(bounds))


class _Truncation:
    """The truncation baseline (:func:`slipslide.compensator.truncation.truncate_acceleration`,
    as :func:`slipslide.runner.assemble_result` runs it over a part) block by block: its
    running sums carried, so the speed and distance equal the whole part's bit for bit
    (``np.cumsum`` adds in order)."""

    def __init__(self, settings: Settings, T: float) -> None:
        self.T = T
        self.low, self.high = settings.max_decel_mps2, settings.max_accel_mps2
        self.v0 = 0.0
        self.speed_sum = 0.0  # sum of T * clipped acceleration before the block
        self.distance = 0.0  # sum of T * speed before the block
        self.first = True

    def apply(self, block: dict[str, NDArray]) -> None:
        """Speed, distance and slip (the clipped samples) of the next ``block``."""
        a = block["accel"]
        if a.size == 0:
            return
        clipped = np.clip(a, self.low, self.high)
        T = self.T
        if self.first:  # as the whole part's: speed[0] = v0, distance[0] = 0
            self.v0 = float(block["speed_raw"][0])
            sums = np.cumsum(T * clipped)
            speed = np.concatenate([[self.v0], sums[:-1] + self.v0])
            distances = np.cumsum(T * speed)
            distance = np.concatenate([[0.0], distances[:-1]])
        else:
            sums = np.cumsum(np.concatenate([[self.speed_sum], T * clipped]))
            speed = sums[:-1] + self.v0
            distances = np.cumsum(np.concatenate([[self.distance], T * speed]))
            distance = distances[:-1]
        self.first = False
        self.speed_sum, self.distance = float(sums[-1]), float(distances[-1])
        block["speed"], block["distance"] = speed, distance
        block["slip"] = (clipped != a).astype(np.uint8)


def _apply(
    held: dict[str, NDArray], start: int, e: Event, T: float, code: int, reintegrate: Any
) -> None:
    """Slip marks and the re-integration of one decided interval on the held samples."""
    k1, k2 = e.start_index - start, e.end_index - start
    if k1 < 0:  # pragma: no cover - the hold-back keeps k1
        raise RuntimeError("an interval starts before the samples still held")
    held["slip"][k1 : k2 + 1] = 1
    if e.accepted:
        reintegrate(
            held["speed"], held["distance"], k1, k2, e.decided_index - start,
            e.start_accel_mps2, e.end_accel_mps2, T, code,
        )  # fmt: skip


# --- the fusion -------------------------------------------------------------------------


class _Fusion:
    """The fused odometry of one segment over chunks (see the module)."""

    def __init__(
        self,
        counts_of: Callable[[int, int], NDArray[np.int64]],
        size: int,
        axles: list[Axle],
        rate: float,
        vehicle: Any,
        settings: Any,
        chunk_rows: int,
        folder: Path,
        tag: str,
        accel_of: Callable[[int, int], NDArray[np.float64]] | None = None,
        speeds: tuple[Callable[[int, int], NDArray[np.float64]], list[int], list[_SpeedFacts]]
        | None = None,
    ) -> None:
        self.counts_of, self.size, self.axles = counts_of, size, axles
        self.accel_of = accel_of
        self.rate, self.vehicle, self.settings = rate, vehicle, settings
        self.chunk_rows, self.folder, self.tag = chunk_rows, folder, tag
        self.q = np.array([a.pulse_distance_m for a in axles])
        self.grid = [(a, min(a + chunk_rows, size)) for a in range(0, size, chunk_rows)]
        #: with speed channels: their reader (samples x channels), each axle's column
        #: (of the counters or of the channels) and the channels' facts
        self.speeds = speeds
        #: Step 3 rule 7's warning, if the bounds were widened (as the whole log's part)
        self.reference_lines: list[str] = []
        self.speed_rows = 1
        self.spans: list[tuple[int, int, int, int]] = []  # Step 3 rule 0c (found by run)
        if speeds is not None:
            facts = speeds[2]
            # as fuse: the gain tables' rows for the longest run of empty samples
            self.speed_rows = max(f.longest_empty for f in facts) + 1
            first, last = max(f.first for f in facts), min(f.last for f in facts)
            self.grid = _grid(size, chunk_rows, first, last)

    def y(self, a: int, b: int) -> NDArray[np.float64]:
        """The measured distances over ``[a, b)``, axle by axle (n, b - a) (a speed
        channel's speeds, m/s, NaN where it had no message)."""
        if self.speeds is None:
            return np.ascontiguousarray((self.counts_of(a, b).astype(np.float64) * self.q).T)
        read, column, _ = self.speeds
        v = read(a, b)
        counts = self.counts_of(a, b) if not all(x.is_speed for x in self.axles) else None
        out = np.empty((len(self.axles), b - a))
        for i, axle in enumerate(self.axles):
            if axle.is_speed:
                out[i] = v[:, column[i]]
            else:
                assert counts is not None
                out[i] = counts[:, column[i]].astype(np.float64) * self.q[i]
        return out

    def _path(self, what: str, a: int) -> Path:
        return self.folder / f"{self.tag}-{what}-{a}.npy"

    def _records(self, scales: NDArray | None, reverse: bool = False) -> tuple[Any, Any, Any, Any]:
        """A pass's records: the observers', the axles' (with ``scales``), parameters, train."""
        from slipslide.engine import fusion as eng
        from slipslide.fusion.estimator import axle_records, parameters

        ax = axle_records(self.axles, self.rate, self.settings, scales, self.speed_rows)
        p = parameters(
            self.axles,
            self.rate,
            self.vehicle,
            self.settings,
            has_accel=self.accel_of is not None,
            adaptive=scales is None,
            smoother=True,
            reverse=reverse,
        )
        return self._observer(), ax, p, np.zeros(1, dtype=eng.TRAIN_DTYPE)

    def _observer(self) -> Any:
        from slipslide.fusion.estimator import axle_records

        return axle_records(self.axles, self.rate, self.settings, speed_rows=self.speed_rows)

    def f(self, a: int, b: int) -> NDArray[np.float64]:
        """The accelerometer over ``[a, b)`` (zeros without one)."""
        f = self.accel_of(a, b) if self.accel_of is not None else np.zeros(b - a)
        return np.ascontiguousarray(f)

    def starts(self, reverse: bool = False) -> NDArray[np.float64]:
        """Step 1's fitted start (docs/fusion.md) from the first samples of the segment,
        or of the reversed segment for the backward pass, as the whole-log path's."""
        from slipslide.fusion.estimator import observer_starts, reversed_head
        from slipslide.observer.start import start_samples

        m = min(self.size, start_samples(self.rate) + 1)
        if reverse:
            head = reversed_head(self.y(self.size - m, self.size), self.rate)
        else:
            head = self.y(0, m)
        return observer_starts(head, self.axles, self.rate)

    def _causal(
        self,
        a: int,
        b: int,
        rec: tuple,
        start: NDArray[np.float64],
        *,
        record: bool,
        reverse: bool = False,
        last: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray, NDArray, NDArray]:
        """One causal pass (:func:`slipslide.engine.fusion.causal_pass`) over ``[a, b)``,
        continued from ``rec``; with ``record`` its bias (m) and the states and flags
        (n, m), in forward order."""
        from slipslide.engine import fusion as eng
        from slipslide.fusion.dead import span_mask

        n, m = len(self.axles), b - a if record else 0
        first = b == self.size if reverse else a == 0
        obs, ax, p, train = rec
        bias = np.empty(m if record and not reverse else 0)
        state = np.empty((n, m), np.int8)
        flags = np.empty((n, m), np.int8)
        eng.causal_pass(
            self.y(a, b), self.f(a, b), reverse, np.empty(0) if last is None else last,
            first, start, obs, train, ax, p[0], np.empty((5, 0)), bias, state, flags,
            np.empty((n, 0)), span_mask(self.spans, n, a, b),
        )  # fmt: skip
        return bias, state, flags

    def run(self, emit: Callable[[dict[str, NDArray]], None]) -> dict[str, Any]:
        n = len(self.axles)
        from slipslide.fusion.dead import dead_span_outs

        # Step 3 rule 0c: the counters' dead spans, over the chunks once
        counters = [i for i, axle in enumerate(self.axles) if not axle.is_speed]
        braking = self.settings.braking_accel_mps2
        self.spans = dead_span_outs(
            self.y, self.size, counters, self.rate, braking, self.chunk_rows
        )
        # 1. the adaptive forward pass: the scales
        ahead, behind = self.starts(), self.starts(reverse=True)
        rec = self._records(None)
        for a, b in self.grid:
            self._causal(a, b, rec, ahead, record=False)
        scales = np.array(rec[1]["s"])
        y_last = np.ascontiguousarray(self.y(self.size - 1, self.size)[:, 0])
        # 2. forward with the scales fixed: spilled
        rec = self._records(scales)
        for a, b in self.grid:
            bias, state2, flags2 = self._causal(a, b, rec, ahead, record=True)
            np.save(self._path("bias", a), bias)
            np.save(self._path("sf", a), np.concatenate([state2, flags2]))
        # 3. backward over the chunks in reverse order, Step 3 rule 4 carried over them
        rec = self._records(scales, reverse=True)
        clears: list[tuple[int, int, int]] = []
        carry = [(False, False, 0)] * n  # (in a run, overlaps the forward's, run's end)
        for a, b in reversed(self.grid):
            _, stateb, flagsb = self._causal(
                a, b, rec, behind, record=True, reverse=True, last=y_last
            )
            np.save(self._path("sb", a), np.concatenate([stateb, flagsb]))
            flags2 = np.load(self._path("sf", a))[n:]
            for i in range(n):
                carry[i] = _support_runs(
                    (flagsb[i] & 2) == 0, (flags2[i] & 2) == 0, a, b, carry[i], clears, i
                )
        # 4. Step 3's assembly over windows between trusted samples
        return self._assemble(scales, clears, emit)

    def _assemble(
        self,
        scales: NDArray,
        clears: list[tuple[int, int, int]],
        emit: Callable[[dict[str, NDArray]], None],
    ) -> dict[str, Any]:
        from slipslide.engine import fusion as eng
        from slipslide.fusion.estimator import (
            brakes_carry,
            parameters,
            reference_line,
            reference_of,
            reference_width,
        )

        n = len(self.axles)
        T = 1.0 / self.rate
        has_accel = self.accel_of is not None
        p = parameters(
            self.axles,
            self.rate,
            self.vehicle,
            self.settings,
            has_accel=has_accel,
            adaptive=False,
            smoother=True,
        )[0]
        island_n = int(p["island_n"]) if has_accel else 0
        anchor_n = int(p["anchor_n"]) if has_accel else 0
        bq = p["bound_pulses"] * p["q_max"]
        tol = p["circumference_tolerance"]
        below = reference_width(reference_of(self.axles, self.y, self.size, self.chunk_rows))
        if below:  # Step 3 rule 7
            self.reference_lines.append(reference_line(below))
        obs = self._observer()
        held: dict[str, NDArray] | None = None
        D0, C0_lo, C0_hi = 0.0, 0.0, 0.0  # the bounds' widths below and above D so far
        z0: NDArray[np.float64] = np.zeros(n)
        emitted = 0  # samples of the segment written
        start = 0  # the segment's sample at the window's start
        from slipslide.fusion.estimator import IntervalRuns

        intervals = IntervalRuns(n)
        carry = brakes_carry(p)  # rule 5a's accelerometer test, carried from block to block
        for a, b in self.grid:
            # every array of a window has its samples last: per axle (n, m), (3, n, m)
            y = self.y(a, b)
            m = b - a
            dva = np.empty((3, n, m))
            eng.observe_chunk(y, obs, T, a == 0, self.starts(), dva)
            sf = np.load(self._path("sf", a))
            sb = np.load(self._path("sb", a))
            flagsb = np.ascontiguousarray(sb[n:])
            for s0, s1, i in clears:
                c0, c1 = max(s0, a) - a, min(s1, b) - a
                if c0 < c1:
                    flagsb[i, c0:c1] = (flagsb[i, c0:c1] & 4) | 2
            block = {
                "y": y,
                "f": self.f(a, b),
                "dva": dva,
                "bias": np.load(self._path("bias", a)),
                "state2": np.ascontiguousarray(sf[:n]),
                "flags2": np.ascontiguousarray(sf[n:]),
                "stateb": np.ascontiguousarray(sb[:n]),
                "flagsb": flagsb,
            }
            block["brakes"] = np.zeros(m if has_accel else 0, dtype=np.bool_)
            if has_accel:
                eng.accel_brakes(block["f"], block["bias"], *carry, block["brakes"])
            for what in ("bias", "sf", "sb"):
                self._path(what, a).unlink()
            w = (
                block
                if held is None
                else {k: np.concatenate([held[k], block[k]], axis=-1) for k in held}
            )
            L = w["y"].shape[1]
            out = np.zeros((5, L))
            state = np.empty((n, L), np.int8)
            used = np.empty((n, L), np.bool_)
            z = np.empty((n, L))
            ex = np.empty((n, L), np.bool_)
            eng.smooth_assemble(
                w["y"], w["dva"], obs, self.starts(), w["f"], scales, p, w["bias"],
                w["state2"], w["flags2"], w["stateb"], w["flagsb"], out, state, used, z, ex,
                w["brakes"],
            )  # fmt: skip
            last = b == self.size
            e = L - 1 if last else _window_end(np.asarray(used.any(axis=0)), island_n, anchor_n)
            skip = emitted - start  # 0 for the first window, else 1 (its start is written)
            if e >= skip:
                D_l = out[0, : e + 1]
                base_l = bq + tol * D_l
                if start:  # continued from the previous window's last sample
                    D_g = np.empty(e + 1)
                    zg = np.empty((n, e + 1))
                    eng.continue_distances(
                        w["y"][:, : e + 1], w["dva"][0, :, : e + 1], scales,
                        used[:, : e + 1], ex[:, : e + 1], out[1, : e + 1], T, D0, z0, D_g, zg,
                    )  # fmt: skip
                    base_g = bq + tol * D_g
                    # the bounds' widths (C and the open gap's) as the window has them
                    lo = D_g - base_g - (C0_lo + (D_l - base_l - out[3, : e + 1]))
                    hi = D_g + base_g + (C0_hi + (out[4, : e + 1] - D_l - base_l))
                else:
                    D_g, lo, hi, zg = D_l, out[3, : e + 1], out[4, : e + 1], z[:, : e + 1]
                sl = slice(skip, e + 1)
                raw = w["y"][:, sl]
                intervals.add(start + skip, state[:, sl], ex[:, sl], zg[:, sl], raw)
                emit(
                    {
                        "D": D_g[sl],
                        "V": out[1, sl],
                        "A": out[2, sl],
                        "lo": lo[sl] - below * np.abs(D_g[sl]) if below else lo[sl],
                        "hi": hi[sl],
                        "state": _samples_first(state[:, sl]),
                        "used": _samples_first(used[:, sl]),
                        "z": _samples_first(zg[:, sl]),
                        "replaced": _samples_first(ex[:, sl]),
                        "raw": _samples_first(raw),
                    }
                )
                emitted = start + e + 1
                D0 = float(D_g[e])
                C0_lo = float(C0_lo + (D_l[e] - base_l[e] - out[3, e]))
                C0_hi = float(C0_hi + (out[4, e] - D_l[e] - base_l[e]))
                z0 = zg[:, e].copy()
            if e > 0:
                start += e
                held = {k: v[..., e:].copy() for k, v in w.items()}
            else:
                held = w
        return {"scales": scales, "intervals": intervals.done()}


def _counter_stands(scanned: ScannedLog, chunk_rows: int) -> bool:
    """Whether in some part of the log a counter never changes while another does: the
    batch fusion may leave that axle out of the part (docs/fusion.md Step 3 rule 0), which
    the whole-log path decides (the passes by chunks take every axle)."""
    for seg in scanned.segments:
        first: NDArray[np.int64] | None = None
        changed: NDArray[np.bool_] | None = None
        for a in range(seg.start, seg.stop, chunk_rows):
            c = scanned.counters(a, min(a + chunk_rows, seg.stop))
            if c.ndim != 2 or c.shape[1] < 2 or c.shape[0] == 0:
                return False  # fewer than two counters: nothing to compare
            if first is None:
                first = c[0].copy()
                changed = np.zeros(c.shape[1], dtype=np.bool_)
            assert changed is not None
            changed |= (c != first).any(axis=0)
            if changed.all():
                break  # every counter changed in this part (most logs: in its first chunk)
        if changed is not None and changed.any() and not changed.all():
            return True
    return False


def _window_end(trusted: NDArray[np.bool_], island_n: int, anchor_n: int = 0) -> int:
    """The last sample of a window (not the log's last) whose result the next window
    cannot change (-1: none), and from which the next window starts.

    It is a trusted sample, in the last trusted run ``[r0, r1]`` of the window that is
    decided: one that a gap closes within the window, or one that runs to the window's
    end and either began with the window or is already as long as an island can be
    (Step 3 rule 5b: what follows a shorter one decides whether it is an island) and as
    ``anchor_n`` samples (rule 6: the end speed of the gap before it needs that many).
    Within that run it is ``max(r0, r1 - anchor_n + 1)``: a gap after the run takes its
    start speed from up to ``anchor_n`` samples of it, which the next window then holds.
    """
    need = max(anchor_n, 1)
    L = trusted.size
    edges = np.flatnonzero(np.diff(np.concatenate(([0], trusted.astype(np.int8), [0]))))
    for r0, r_end in zip(edges[-2::-2], edges[::-2], strict=True):
        r1 = int(r_end) - 1
        if r1 == L - 1 and r0 > 0 and (L - r0 < island_n or L - r0 < need):
            continue  # undecided: what follows the window decides it
        return max(int(r0), r1 - need + 1)
    return -1


def _samples_first(x: NDArray) -> NDArray:
    """An axle-by-axle array (n, m) as the store's columns, sample by sample (m, n)."""
    return np.ascontiguousarray(x.T)


def _support_runs(
    ex_b: NDArray[np.bool_],
    ex_f: NDArray[np.bool_],
    a: int,
    b: int,
    carry: tuple[bool, bool, int],
    clears: list[tuple[int, int, int]],
    axle: int,
) -> tuple[bool, bool, int]:
    """Docs/fusion.md Step 3 rule 4 (:func:`slipslide.engine.fusion.supported`) over
    chunks visited from the last: a run of backward exclusions overlapping no forward
    exclusion is cleared (appended to ``clears`` as ``(start, stop, axle)``). ``carry``:
    whether a run continues past ``b``, whether it overlapped, where it stops."""
    in_run, overlap, stop = carry
    edges = np.diff(ex_b.astype(np.int8), prepend=0, append=0)
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    runs = list(zip(starts.tolist(), ends.tolist(), strict=True))
    out = (False, False, 0)
    for s, e in reversed(runs):
        ov = bool(ex_f[s:e].any())
        run_stop = a + e
        if e == b - a and in_run:
            ov, run_stop = ov or overlap, stop
        if s == 0 and a > 0:
            out = (True, ov, run_stop)
            continue
        if not ov:
            clears.append((a + s, run_stop, axle))
    if in_run and not overlap and not (runs and runs[-1][1] == b - a):
        clears.append((b, stop, axle))  # the run that continued past b began right there
    return out


# --- the run ----------------------------------------------------------------------------


def chunk_rows_setting() -> int | None:
    """Rows per chunk forced by :data:`CHUNK_ROWS_ENV` (for tests), else None."""
    text = os.environ.get(CHUNK_ROWS_ENV, "").strip()
    if not text:
        return None
    try:
        rows = int(text)
    except ValueError:
        raise InputError(
            f"must be a whole number of rows, got {text!r}", field=CHUNK_ROWS_ENV
        ) from None
    if rows < 2 and rows != 0:
        raise InputError(
            f"must be 0 (the whole log) or at least 2, got {rows}", field=CHUNK_ROWS_ENV
        )
    return rows


def _column_reader(store: ChunkStore, i: int) -> Callable[[int, int], NDArray[np.int64]]:
    return lambda a, b: store.read("n", a, b)[:, i]


def _appender(store: ChunkStore, keep: tuple[str, ...]) -> Callable[[dict[str, NDArray]], None]:
    return lambda columns: store.append(**{k: columns[k] for k in keep})


def _logged(e: Event, time_of: Callable[[int], float], start: int, last: int) -> Event:
    """As :func:`slipslide.segments._logged`: the event on the whole log's samples."""
    k1, k2 = e.start_index + start, e.end_index + start
    t1 = round(time_of(min(k1, last)), 9)  # as the sample's time, not k * T
    t2 = round(time_of(min(k2, last)), 9)
    return dataclasses.replace(
        e,
        start_index=k1,
        end_index=k2,
        decided_index=e.decided_index + start,
        start_s=t1,
        end_s=t2,
        duration_s=round(t2 - t1, 9),
    )


def _gap_pulses(
    scanned: ScannedLog, i_axle: int, axle: Axle, max_speed_mps: float
) -> list[int | None]:
    """As :func:`slipslide.segments.gap_pulses`, from the samples on disk."""
    from slipslide.counter import max_step_pulses

    limit = max_step_pulses(axle, scanned.sample_rate_hz, max_speed_mps)
    out: list[int | None] = []
    for seg, kind in zip(scanned.segments[1:], scanned.breaks, strict=True):
        i = seg.start
        values = scanned.counters(i - 1, i + 1)[:, i_axle]
        t = scanned.time(i - 1, i + 1)
        step = counter_step(values[0], values[1], axle)
        out.append(step_if_distance(step, kind, float(t[1] - t[0]), axle, limit, max_speed_mps))
    return out


def compensate_if_big(
    log_path: str | Path,
    axles_path: str | Path,
    output: str | Path,
    *,
    events: str | Path | None = None,
    settings_file: str | Path | None = None,
    method: str | None = None,
    preset: str | None = None,
    chunk_rows: int | None = None,
    whole_log_reason: str | None = None,
    warn: Callable[[str], None] | None = None,
) -> ChunkedRun | None:
    """``compensate``'s choice of path for one log (the command and ``slipslide batch``):
    by chunks when asked (``chunk_rows``, else :data:`CHUNK_ROWS_ENV`; 0 asks for the
    whole-log path) or when the whole log would not fit in memory
    (:func:`slipslide.io.memory.chunk_rows_for`), with the outputs written; None when
    the whole-log path is to run. ``whole_log_reason`` names a need of the caller's that
    only the whole-log path meets (``--plot``); a run that takes the whole-log path
    although asked for by chunks, or too big for it, is said through ``warn``.
    """
    from slipslide.io.atomic import all_or_nothing
    from slipslide.io.memory import big_log_bytes, chunk_rows_for

    rows = chunk_rows if chunk_rows is not None else chunk_rows_setting()
    if rows == 0:
        return None  # asked for the whole-log path
    if rows is not None and rows < 2:
        raise InputError(
            f"must be 0 (the whole log) or at least 2, got {rows}", field="--chunk-rows"
        )
    fused = method in (None, "fusion")
    forced = rows is not None

    def whole(reason: str) -> None:
        need = big_log_bytes(log_path, axles_path, fused=fused)
        if warn is not None and need is not None:
            warn(
                f"{log_path}: {reason}: compensated over the whole log in memory, which "
                f"needs about {need / 1e9:.1f} GB (it may be refused up front or run out "
                "of memory)"
            )
        elif warn is not None and forced:
            warn(f"{log_path}: {reason}: compensated over the whole log in memory")

    if rows is None:
        rows = chunk_rows_for(log_path, axles_path, fused=fused)
    if rows is None:
        return None
    if whole_log_reason is not None:
        whole(whole_log_reason)
        return None
    try:
        with all_or_nothing():
            return compensate_chunked(
                log_path, axles_path, output, events=events, settings_file=settings_file,
                method=method, preset=preset, chunk_rows=rows,
            )  # fmt: skip
    except NotChunkable as exc:
        whole(f"{exc} (not done by chunks)")
        return None


def compensate_chunked(
    log_path: str | Path,
    axles_path: str | Path,
    output: str | Path,
    *,
    events: str | Path | None = None,
    settings_file: str | Path | None = None,
    method: str | None = None,
    preset: str | None = None,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
) -> ChunkedRun:
    """``slipslide compensate`` in chunks: reads, compensates and writes ``output`` (and
    ``events``) with bounded memory; the same outputs as
    :func:`slipslide.pipeline.compensate_log` then :meth:`CompensatedLog.columns`.

    Raises
    ------
    NotChunkable
        For a run the chunked path does not do: an accelerometer beside speed channels or
        in an MDF4 log (the caller takes the whole-log path).
    InputError
        For any bad input, as the whole-log path.
    """
    from slipslide.io import formats
    from slipslide.io.atomic import atomic_path
    from slipslide.io.logs import lone_samples
    from slipslide.pipeline import by_row, read_run_settings
    from slipslide.runner import engine_params
    from slipslide.segments import part_settings
    from slipslide.vehicle import Vehicle

    log_file, axles_file = str(log_path), str(axles_path)
    run_settings = read_run_settings(
        log_file, axles_file, settings_file=settings_file, method=method, preset=preset
    )
    config, log_method, settings = run_settings.config, run_settings.method, run_settings.settings
    settings_name, fusion_settings = run_settings.settings_file, run_settings.fusion
    speed = any(a.is_speed for a in config.axles.values())
    if formats.input_format(log_file) == "mdf" and config.accelerometer is not None:
        raise NotChunkable("an accelerometer in an MDF4 log")
    if speed and config.accelerometer is not None:
        raise NotChunkable("an accelerometer beside speed channels")
    out_kind = formats.output_format(output)
    if events is not None:
        formats.output_format(events)
    fused = log_method == "fusion"
    vehicle = config.vehicle or Vehicle()
    folder = temporary_folder(output)
    try:
        common: dict[str, Any] = {
            "columns": config.columns,
            "sample_rate_hz": config.sample_rate_hz,
            "max_gap_s": settings.max_gap_s,
            "max_speed_mps": settings.max_speed_mps,
            "chunk_rows": chunk_rows,
            "folder": folder,
        }
        if speed:
            scanned = scan_speed_log(log_file, config.axles, **common)
        else:  # an accelerometer only beside counters (speed channels: NotChunkable above)
            accel = None if config.accelerometer is None else config.accelerometer.column
            scanned = scan_log(log_file, config.axles, **common, accel_column=accel)
        starts = {s.start: k for s, k in zip(scanned.segments[1:], scanned.breaks, strict=True)}
        if lone_samples(starts, scanned.size):
            raise NotChunkable("a row alone between two breaks")
        if fused and _counter_stands(scanned, chunk_rows):
            raise NotChunkable("a counter that never changes while another does")
        try:
            engine_params(settings, scanned.sample_rate_hz)
        except InputError as exc:
            raise InputError(
                exc.message, file=settings_name or axles_file, field=f"settings.{exc.field}"
            ) from None
        with atomic_path(output) as tmp:
            writer = _Writer(tmp, out_kind)
            try:
                sign = None if config.accelerometer is None else config.accelerometer.sign
                run = _Run(scanned, config.axles, settings, fusion_settings, vehicle, chunk_rows,
                           folder, writer, fused, part_settings, sign,
                           run_settings.warnings)  # fmt: skip
                run.all_segments()
            finally:
                writer.close()
        if events is not None:
            _write_columns(str(events), run.event_columns())
    finally:
        remove_folder(folder)
    return ChunkedRun(
        log_path=log_file,
        samples=scanned.size,
        sample_rate_hz=float(scanned.sample_rate_hz),
        method=log_method,
        warnings=by_row(run.warnings, run.file),
        axles=run.summary(),
        train=run.train_summary(),
    )


class _Run:
    """Every segment of a scanned log: compensated, joined and written (see the module)."""

    def __init__(
        self,
        scanned: ScannedLog,
        axles: dict[str, Axle],
        settings: Settings,
        fusion_settings: Any,
        vehicle: Any,
        chunk_rows: int,
        folder: Path,
        writer: _Writer,
        fused: bool,
        part_settings: Callable[[Settings, bool], Settings],
        accel_sign: float | None = None,
        warnings: tuple[str, ...] = (),
    ) -> None:
        self.accel_sign = accel_sign
        self.scanned, self.axles, self.settings = scanned, axles, settings
        self.fusion_settings, self.vehicle = fusion_settings, vehicle
        self.chunk_rows, self.folder, self.writer = chunk_rows, folder, writer
        self.fused, self.part_settings = fused, part_settings
        self.names = list(axles)
        # the per-axle columns written (the fusion replaces distance, speed and slip)
        self._kept = (
            ("distance_raw", "speed_raw", "accel")
            if fused
            else ("distance", "distance_raw", "speed", "speed_raw", "accel", "slip")
        )
        self.file = scanned.file
        self.warnings = [*scanned.warnings, *warnings]
        n = len(self.names)
        # the fusion's counted distances, joined over the segments, for the plausibility
        # checks once the dead axles are known (slipslide.fusion.checks)
        self.counted = ChunkStore(folder, "counted")
        # per axle, joined over the segments (slipslide.segments.join_segments)
        self.offset_m = [0.0] * n
        self.offset_raw_m = [0.0] * n
        self.events: list[list[Event]] = [[] for _ in range(n)]
        self.spikes: list[list[int]] = [[] for _ in range(n)]
        # each axle's column: of the counters (scanned.counters, the unwrapped "n") or of
        # the speed channels (scanned.speed)
        counters = [nm for nm in self.names if not axles[nm].is_speed]
        self.column = {
            nm: scanned.speed_names.index(nm) if axles[nm].is_speed else counters.index(nm)
            for nm in self.names
        }
        self.carried = [
            [None] * len(scanned.breaks)
            if axles[nm].is_speed
            else _gap_pulses(scanned, self.column[nm], axles[nm], settings.max_speed_mps)
            for nm in self.names
        ]
        #: per speed channel what it says of each gap (the distance carried over it)
        self.speed_lines: list[list[str]] = [[] for _ in range(n)]
        self.last_speed = [0.0] * n  # each axle's speed at its part's end (per-axle runs)
        # settings.reference_axle (the paper's method only, as apply_reference)
        self.reference = (
            self.names.index(settings.reference_axle)
            if settings.reference_axle and settings.method == "paper"
            else None
        )
        #: per axle its rebuilt intervals: k1, k2, decided (of the whole log), the
        #: candidate speed, the partial sums and the correction
        self.rebuilt: list[list[tuple[int, int, int, NDArray, NDArray, float]]] = [
            [] for _ in range(n)
        ]
        self.last_distance = [0.0] * n  # the distance column's last value written
        self.accepted_before_reference = False
        self.intervals_before_reference = 0
        # the fusion, joined (slipslide.pipeline._join_parts)
        self.joined = FusedOffsets(axle_m=(0.0,) * n, axle_raw_m=(0.0,) * n)
        self.last_end: FusedEnd | None = None  # the last segment's end, unshifted
        self.first_scales: NDArray | None = None
        self.end_D = self.end_lo = self.end_hi = 0.0
        self.end_z = np.zeros(n)
        self.end_raw = np.zeros(n)
        self.used_sum = np.zeros(n)
        self.dead: set[str] = set()
        self.intervals: list[dict[str, Any]] = []
        # the accelerometer read against the axles before fusing: left out (the line)
        self.accel_line: str | None = None
        self.reference_lines: list[str] = []  # Step 3 rule 7's, part by part
        # the segments unwrapped ahead of their turn (the sign check before fusing)
        self.unwrapped: dict[int, tuple[ChunkStore, list[NDArray[np.int64]]]] = {}

    def _accel_reader(self, seg: slice) -> Callable[[int, int], NDArray[np.float64]] | None:
        sign = self.accel_sign
        if sign is None or self.accel_line is not None:
            return None
        store, s0 = self.scanned.store, seg.start
        return lambda a, b: sign * store.read("a", s0 + a, s0 + b)

    def time_of(self, k: int) -> float:
        return float(self.scanned.time(k, k + 1)[0])

    def all_segments(self) -> None:
        if self.fused:
            self._check_sensors()
        if self.fused and self.accel_sign is not None:
            self._check_accelerometer()
        for j, seg in enumerate(self.scanned.segments):
            self.segment(j, seg)
        self._final_warnings()

    def _unwrap(self, j: int, seg: slice) -> tuple[ChunkStore, list[NDArray[np.int64]]]:
        """Segment ``j``'s counters unwrapped into a store, and each axle's spikes."""
        size = seg.stop - seg.start
        if self.fused and size < 2:
            raise InputError(
                short_part_message(size), file=self.file, row=self.scanned.row_of(seg.start)
            )
        sc = self.scanned
        un = ChunkStore(self.folder, f"un{j}")
        counters = {n: a for n, a in self.axles.items() if not a.is_speed}
        try:
            found = (
                unwrap_segment(sc, seg, counters, self.settings.max_speed_mps, self.chunk_rows, un)
                if counters
                else []
            )
        except InputError as exc:
            row = sc.row_of(exc.row - 1 + seg.start) if exc.row is not None else None
            raise InputError(exc.message, file=self.file, row=row, field=exc.field) from None
        spikes = [
            np.zeros(0, np.int64) if a.is_speed else found[self.column[n]]
            for n, a in self.axles.items()
        ]
        return un, spikes

    def _check_sensors(self) -> None:
        """Docs/fusion.md Step 3 rule 0b before fusing, over each segment's unwrapped
        counts (kept for its turn): a free-rolling sensor that counts spurious pulses is
        left out of the batch fusion, which the whole-log path does (the passes by chunks
        take every axle), so such a log raises :class:`NotChunkable`."""
        from slipslide.fusion.checks import spurious_free

        cols = [i for i, n in enumerate(self.names) if not self.axles[n].is_speed]
        axles = [self.axles[self.names[i]] for i in cols]
        if len(cols) < 2 or not any(a.powered is False for a in axles):
            return
        q = np.array([a.pulse_distance_m for a in axles])
        at = [self.column[self.names[i]] for i in cols]  # their columns of the counters
        names, rate = [self.names[i] for i in cols], self.scanned.sample_rate_hz
        for j, seg in enumerate(self.scanned.segments):
            if j not in self.unwrapped:
                self.unwrapped[j] = self._unwrap(j, seg)
            un = self.unwrapped[j][0]

            def counted(a: int, b: int, un: ChunkStore = un) -> NDArray[np.float64]:
                return np.ascontiguousarray((un.read("n", a, b)[:, at] * q).T)

            size = seg.stop - seg.start
            if spurious_free(names, axles, counted, size, self.chunk_rows, rate):
                raise NotChunkable("a free-rolling sensor that counts spurious pulses")

    def _check_accelerometer(self) -> None:
        """The accelerometer's sign before fusing, as :func:`slipslide.pipeline.fuse_log`
        checks it: every segment unwrapped first (kept for its turn), the counted
        distances read across them (:func:`slipslide.fusion.checks.accelerometer_before_fusion`;
        an axle that never moved in any segment left out); one that reads against the
        axles is left out of the fusion (:attr:`accel_line`)."""
        from slipslide.fusion.checks import accelerometer_before_fusion

        segments = self.scanned.segments
        for j, seg in enumerate(segments):
            self.unwrapped[j] = self._unwrap(j, seg)
        stores = [self.unwrapped[j][0] for j in range(len(segments))]
        ends = [
            un.read("n", s.stop - s.start - 1, s.stop - s.start)[0]
            for un, s in zip(stores, segments, strict=True)
        ]
        keep = [i for i in range(len(self.names)) if any(e[i] != 0 for e in ends)]
        q = np.array([self.axles[n].pulse_distance_m for n in self.names])[keep]

        def counted(a: int, b: int) -> NDArray[np.float64]:
            pieces = []
            for un, s in zip(stores, segments, strict=True):
                lo, hi = max(a, s.start), min(b, s.stop)
                if lo < hi:
                    n = un.read("n", lo - s.start, hi - s.start)[:, keep]
                    pieces.append(n.astype(np.float64) * q)
            return np.ascontiguousarray(np.concatenate(pieces).T)

        sign, store = self.accel_sign, self.scanned.store
        assert sign is not None
        self.accel_line = accelerometer_before_fusion(
            counted if keep else None,
            lambda a, b: sign * store.read("a", a, b),
            self.scanned.size,
            self.scanned.sample_rate_hz,
            self.chunk_rows,
            [seg.start for seg in segments[1:]],
            sign=sign,
        )

    def segment(self, j: int, seg: slice) -> None:
        sc, names, rows = self.scanned, self.names, self.chunk_rows
        size = seg.stop - seg.start
        un, spikes = self.unwrapped.pop(j) if j in self.unwrapped else self._unwrap(j, seg)
        settings = self.part_settings(self.settings, j == 0)
        last = sc.size - 1
        stores = [ChunkStore(self.folder, f"ax{j}-{i}") for i in range(len(names))]
        s0 = seg.start
        facts = (
            _speed_facts(lambda a, b: sc.speed(s0 + a, s0 + b), size, rows, len(sc.speed_names))
            if sc.speed_names
            else []
        )

        def reader(i: int) -> Callable[[int, int], NDArray]:
            k = self.column[names[i]]
            if self.axles[names[i]].is_speed:
                return lambda a, b: sc.speed(s0 + a, s0 + b)[:, k]
            return _column_reader(un, k)

        def one(i: int) -> list[Event]:
            axle = self.axles[names[i]]
            return _axle_stream(
                reader(i), size, axle, sc.sample_rate_hz, settings, rows,
                _appender(stores[i], self._kept), self.vehicle,
                facts[self.column[names[i]]] if axle.is_speed else None,
            )  # fmt: skip

        # the compiled loop releases the GIL: axles run in parallel threads, as whole
        with ThreadPoolExecutor(max_workers=min(len(names), available_threads())) as pool:
            computed = list(pool.map(one, range(len(names))))
        for i, evs in enumerate(computed):
            logged = [_logged(e, self.time_of, seg.start, last) for e in evs]
            self.accepted_before_reference |= any(e.accepted for e in logged)
            self.intervals_before_reference += len(logged)
            if self.reference is not None and i != self.reference:
                logged = self._rebuild(i, evs, logged, stores, seg.start)
            self.events[i].extend(logged)
            self.spikes[i].extend(spikes[i].tolist())
        fu = None
        if self.fused:
            fu = ChunkStore(self.folder, f"fu{j}")
            fusion = _Fusion(
                lambda a, b: un.read("n", a, b), size, [self.axles[n] for n in names],
                sc.sample_rate_hz, self.vehicle, self.fusion_settings, rows, self.folder, f"f{j}",
                self._accel_reader(seg),
                (lambda a, b: sc.speed(s0 + a, s0 + b), [self.column[n] for n in names], facts)
                if facts
                else None,
            )  # fmt: skip
            info = fusion.run(lambda cols: fu.append(**cols))
            self.reference_lines.extend(fusion.reference_lines)
            self._join_fusion(j, seg, info, float(fu.read("V", 0, 1)[0]))
        un.remove()
        # per-axle offsets for this part
        if j:
            for i, name in enumerate(names):
                if self.axles[name].is_speed:
                    self._speed_break(i, j, seg, stores[i])
                    continue
                pulses = self.carried[i][j - 1] or 0
                if not self.fused and pulses and self.scanned.breaks[j - 1] == "gap":
                    # as compensate_segments: a step beyond the train's reach is a reset
                    ends = (self.last_speed[i], float(stores[i].read("speed", 0, 1)[0]))
                    dt = float(np.ptp(self.scanned.time(seg.start - 1, seg.start + 1)))
                    limits = (self.vehicle.max_accel_mps2, self.vehicle.max_decel_mps2)
                    if beyond_reach(pulses, self.axles[name], ends, dt, limits):
                        pulses = 0
                        self.carried[i][j - 1] = None
                self.offset_m[i] += pulses * self.axles[name].pulse_distance_m
                self.offset_raw_m[i] += pulses * self.axles[name].pulse_distance_m
        part = range(seg.start, seg.start + size)
        for a in range(0, size, rows):
            b = min(a + rows, size)
            self.writer.write(self._columns(seg.start + a, seg.start + b, a, b, stores, fu, part))
        for i, store in enumerate(stores):
            if size and not self.fused:
                self.offset_m[i] = float(
                    store.read("distance", size - 1, size)[0] + self.offset_m[i]
                )
                self.last_speed[i] = float(store.read("speed", size - 1, size)[0])
            elif size and self.axles[names[i]].is_speed:  # the observer alone (raw)
                self.last_speed[i] = float(store.read("speed_raw", size - 1, size)[0])
            if size:
                self.offset_raw_m[i] = float(
                    store.read("distance_raw", size - 1, size)[0] + self.offset_raw_m[i]
                )
            store.remove()
        if fu is not None:
            fu.remove()

    def _speed_break(self, i: int, j: int, seg: slice, store: ChunkStore) -> None:
        """Speed channel ``i``'s distance over break ``j - 1`` (before ``seg``), as
        :func:`slipslide.segments.compensate_speed_segments`: the trapezoid of its speeds
        at the two ends over the time between them, added to its offsets (and said)."""
        t = self.scanned.time(seg.start - 1, seg.start + 1)
        dt = float(t[1] - t[0])
        key = "speed_raw" if self.fused else "speed"
        carried = 0.5 * (self.last_speed[i] + float(store.read(key, 0, 1)[0])) * dt
        if self.scanned.breaks[j - 1] == "gap":
            self.speed_lines[i].append(
                f"axle '{self.names[i]}': the distance over the gap before row "
                f"{self.scanned.row_of(seg.start)} ({dt:.6g} s) is estimated from the speeds "
                f"at its ends: {carried:.6g} m"
            )
        self.offset_m[i] += carried
        self.offset_raw_m[i] += carried

    def _rebuild(
        self,
        i: int,
        events: list[Event],
        logged: list[Event],
        stores: list[ChunkStore],
        start: int,
    ) -> list[Event]:
        """:func:`slipslide.compensator.reference.apply_reference` over one segment of axle
        ``i``: its refused intervals rebuilt from the reference axle's speed where that was
        quiet, the same arithmetic; the changes to the speed and distance are kept
        (:attr:`rebuilt`) and applied as the chunks are written (:meth:`_columns`)."""
        assert self.reference is not None
        st = self.settings
        T = 1.0 / self.scanned.sample_rate_hz
        ref, own = stores[self.reference], stores[i]
        out = list(logged)
        for j, e in enumerate(events):
            k1, k2 = e.start_index, e.end_index
            if e.accepted or e.reason == Reason.OPEN_AT_END or k2 <= k1:
                continue
            if ref.read("slip", k1, k2 + 1).any():
                continue
            rebuilt = rebuilt_interval(
                own.read("speed_raw", k1, k2 + 1),
                ref.read("speed_raw", k1, k2 + 1),
                T,
                st.reference_tolerance_mps,
            )
            if rebuilt is None:
                continue
            candidate, partial, correction = rebuilt
            g = logged[j]
            self.rebuilt[i].append(
                (g.start_index, g.end_index, g.decided_index, candidate, partial, correction)
            )
            out[j] = dataclasses.replace(
                g,
                accepted=True,
                correction_m=correction,
                reason=Reason.ACCEPTED,
                reference_axle=self.names[self.reference],
            )
        return out

    def _referenced(self, i: int, ga: int, gb: int, speed: NDArray, distance: NDArray) -> None:
        """The rebuilt intervals' changes (:meth:`_rebuild`) to samples ``[ga, gb)`` of
        axle ``i``, in the order and the sums of ``apply_reference``."""
        size = self.scanned.size
        for k1, k2, decided, candidate, partial, correction in self.rebuilt[i]:
            if k1 >= gb:
                break
            lo, hi = max(k1, ga), min(k2 + 1, gb)
            if lo < hi:
                speed[lo - ga : hi - ga] = candidate[lo - k1 : hi - k1]
            stop = min(decided, size)
            # the samples inside before the decided one: the partial sums
            lo, hi = max(k1 + 1, ga), min(k2 + 1, stop, gb)
            if lo < hi:
                distance[lo - ga : hi - ga] += partial[lo - k1 - 1 : hi - k1 - 1]
            lo, hi = max(k2 + 1, ga), min(stop, gb)
            if lo < hi:
                distance[lo - ga : hi - ga] += correction
            lo = max(decided, ga)
            if lo < gb:
                distance[lo - ga :] += correction

    def _join_fusion(self, j: int, seg: slice, info: dict[str, Any], first_V: float) -> None:
        names = self.names
        scales = info["scales"]
        if j == 0:
            self.first_scales = scales
        else:  # the one break step of both paths
            t = self.scanned.time(seg.start - 1, seg.start + 1)
            assert self.first_scales is not None
            assert self.last_end is not None
            self.joined = fused_break(
                self.joined,
                self.last_end,
                self.axles,
                {
                    n: self.carried[i][j - 1]
                    for i, n in enumerate(names)
                    if not self.axles[n].is_speed
                },
                {n: float(scales[i]) for i, n in enumerate(names)},
                [float(s) for s in self.first_scales],
                first_V,
                float(t[1] - t[0]),
                gap_steps=self._gap_steps(seg.start)
                if self.scanned.breaks[j - 1] == "gap"
                else None,
                limits=(self.vehicle.max_accel_mps2, self.vehicle.max_decel_mps2),
            )
        found = sorted(info["intervals"], key=lambda r: (r[0], names[r[1]]))
        for s0, i, e0, corr in found:
            self.intervals.append(
                {"start": s0 + seg.start, "axle": names[i], "end": e0 + seg.start, "corr": corr}
            )

    def _gap_steps(self, i: int) -> dict[str, int]:
        """Each counter axle's step modulo its counter's range across the gap before
        sample ``i`` (as :func:`slipslide.segments.gap_steps`)."""
        values = self.scanned.counters(i - 1, i + 1)
        return {
            n: counter_step(values[0, self.column[n]], values[1, self.column[n]], a)
            for n, a in self.axles.items()
            if not a.is_speed
        }

    def _interval_states(self, name: str, ga: int, gb: int, state: NDArray) -> NDArray:
        """Samples ``[ga, gb)`` of axle ``name``'s state with each interval's samples set to
        its kind (1 slip, 2 slide), as :func:`slipslide.fusion.estimator._result` does."""
        out = np.array(state, dtype=np.int8)
        for iv in self.intervals:
            if iv["axle"] == name and iv["start"] < gb and iv["end"] >= ga:
                lo, hi = max(iv["start"], ga), min(iv["end"] + 1, gb)
                out[lo - ga : hi - ga] = 1 if iv["corr"] < 0 else 2
        return out

    def _filled(
        self, ga: int, gb: int, part: range, fu: ChunkStore
    ) -> tuple[NDArray, NDArray] | None:
        """:func:`slipslide.segments.filled_widths` at samples ``[ga, gb)`` of ``part``,
        from the rows and fused distances around them out to a real sample on either side
        (a filled gap is at most ``max_gap_s`` long, and never crosses a part's ends);
        None without a read when the scan filled nothing."""
        sc = self.scanned
        if sc.filled == 0:
            return None
        m = int(self.settings.max_gap_s * sc.sample_rate_hz) + 2
        while True:
            a0, b0 = max(ga - m, part.start), min(gb + m, part.stop)
            rows = sc.store.read("rows", a0, b0)
            if (a0 == part.start or rows[0] != 0) and (b0 == part.stop or rows[-1] != 0):
                break
            m *= 2
        w = filled_widths(
            rows,
            1.0 / sc.sample_rate_hz,
            self.vehicle.max_accel_mps2,
            self.vehicle.max_decel_mps2,
            fu.read("D", a0 - part.start, b0 - part.start),
        )
        return None if w is None else (w[0][ga - a0 : gb - a0], w[1][ga - a0 : gb - a0])

    def _columns(
        self,
        ga: int,
        gb: int,
        a: int,
        b: int,
        stores: list[ChunkStore],
        fu: ChunkStore | None,
        part: range,
    ) -> dict[str, NDArray]:
        cols: dict[str, NDArray] = {"time_s": self.scanned.time(ga, gb)}
        per = []
        for i, name in enumerate(self.names):
            r = {k: stores[i].read(k, a, b) for k in self._kept}
            per.append(r)
            # the fusion fills the placeholders; they keep the whole-log path's column order
            distance = r["distance"] + self.offset_m[i] if "distance" in r else r["accel"]
            speed = r.get("speed", r["accel"])
            if self.rebuilt[i]:
                self._referenced(i, ga, gb, speed, distance)
            if distance.size and "distance" in r:
                self.last_distance[i] = float(distance[-1])
            cols[f"{name}_distance_m"] = distance
            cols[f"{name}_distance_raw_m"] = r["distance_raw"] + self.offset_raw_m[i]
            cols[f"{name}_speed_mps"] = speed
            cols[f"{name}_speed_raw_mps"] = r["speed_raw"]
            cols[f"{name}_accel_mps2"] = r["accel"]
            cols[f"{name}_slip"] = r.get("slip", r["accel"])
        if fu is None:
            return cols
        f = {
            k: fu.read(k, a, b)
            for k in ("D", "V", "A", "lo", "hi", "state", "used", "z", "replaced", "raw")
        }
        assert self.first_scales is not None
        cols["train_speed_mps"] = f["V"]
        cols["train_accel_mps2"] = f["A"]
        o = self.joined
        cols["train_distance_m"] = f["D"] + o.distance_m
        cols["train_distance_lo_m"] = f["lo"] + (o.distance_m - o.under_m)
        cols["train_distance_hi_m"] = f["hi"] + (o.distance_m + o.over_m)
        widths = self._filled(ga, gb, part, fu)
        if widths is not None:  # inside the short gaps filled (as fuse_log)
            cols["train_distance_lo_m"] -= widths[0]
            cols["train_distance_hi_m"] += widths[1]
        for i, name in enumerate(self.names):
            cols[f"{name}_distance_m"] = f["z"][:, i] + o.axle_m[i]
            cols[f"{name}_speed_mps"] = np.where(
                f["replaced"][:, i], f["V"] * self.first_scales[i], per[i]["speed_raw"]
            )
            states = self._interval_states(name, ga, gb, f["state"][:, i])
            cols[f"{name}_slip"] = (states != 0).astype(np.uint8)
            cols[f"{name}_state"] = states
            cols[f"{name}_used"] = f["used"][:, i].astype(np.uint8)
            self.used_sum[i] += int(f["used"][:, i].sum())
        # as the whole log's axle_distance_raw_m: each part's shifted by its offset
        self.counted.append(
            raw=np.ascontiguousarray(
                np.stack([f["raw"][:, i] + o.axle_raw_m[i] for i in range(len(self.names))], axis=1)
            )
        )
        if b == fu.size:
            end = self.last_end = FusedEnd(
                distance_m=float(f["D"][-1]),
                under_m=float(f["D"][-1] - f["lo"][-1]),
                over_m=float(f["hi"][-1] - f["D"][-1]),
                speed_mps=float(f["V"][-1]),
                axle_m=tuple(float(v) for v in f["z"][-1]),
                axle_raw_m=tuple(float(v) for v in f["raw"][-1]),
            )
            self.end_D = float(cols["train_distance_m"][-1])
            self.end_lo = float(cols["train_distance_lo_m"][-1])
            self.end_hi = float(cols["train_distance_hi_m"][-1])
            for i, name in enumerate(self.names):
                self.end_z[i] = float(cols[f"{name}_distance_m"][-1])
                self.end_raw[i] = float(end.axle_raw_m[i] + o.axle_raw_m[i])
                if end.axle_raw_m[i] == 0.0 and end.distance_m > 10.0:
                    self.dead.add(name)
        return cols

    def _final_warnings(self) -> None:
        file = self.file
        rows = [self.scanned.row_of(seg.start) for seg in self.scanned.segments[1:]]
        spans = [
            float(np.ptp(self.scanned.time(seg.start - 1, seg.start + 1)))
            for seg in self.scanned.segments[1:]
        ]
        vmax = self.settings.max_speed_mps
        if self.fused:  # said once for the train (as the whole-log path)
            for lines in self.speed_lines:
                self.warnings.extend(f"{file}: {line}" for line in lines)
            counters = [i for i, n in enumerate(self.names) if not self.axles[n].is_speed]
            for line in fused_wrap_warnings(
                self.scanned.breaks,
                [self.carried[i] for i in counters],
                rows,
                spans,
                [self.axles[self.names[i]] for i in counters],
                vmax,
            ):
                self.warnings.append(f"{file}: {line}")
        else:
            for i, (name, carried) in enumerate(zip(self.names, self.carried, strict=True)):
                if self.axles[name].is_speed:
                    self.warnings.extend(f"{file}: {line}" for line in self.speed_lines[i])
                    continue
                for row, pulses, kind, dt in zip(
                    rows, carried, self.scanned.breaks, spans, strict=True
                ):
                    wraps_here = may_wrap(dt * vmax, self.axles[name])
                    if pulses is None and kind == "gap" and wraps_here:
                        self.warnings.append(f"{file}: {axle_wrap_message(name, row)}")
        from slipslide.pipeline import axle_warnings, method_warnings

        for i, name in enumerate(self.names):
            spikes = self.spikes[i]
            rows = [self.scanned.row_of(int(k)) for k in spikes[:5]]
            for line in axle_warnings(name, len(spikes), rows, self.events[i]):
                self.warnings.append(f"{file}: {line}")
        for line in method_warnings(
            self.axles,
            self.scanned.sample_rate_hz,
            self.settings,
            self.intervals_before_reference,  # as the whole log's, before the reference
            self.accepted_before_reference,
        ):
            self.warnings.append(f"{file}: {line}")
        if self.fused:
            dead = [n for n in self.names if n in self.dead]
            for name in dead if len(self.scanned.segments) == 1 else sorted(dead):
                self.warnings.append(
                    f"{file}: axle '{name}' never moves while the train travels "
                    f"{self.end_D:.0f} m: reported dead and left out"
                )
            from slipslide.fusion.checks import still_warnings

            counted = self.counted
            live = [i for i, n in enumerate(self.names) if n not in self.dead]

            def read(a: int, b: int) -> NDArray[np.float64]:
                return counted.read("raw", a, b).T[live]

            for line in still_warnings(
                [self.names[i] for i in live],
                read,
                self.scanned.size,
                self.chunk_rows,
                self.settings.max_speed_mps,
                self.scanned.sample_rate_hz,
                self.scanned.row_of,
                [self.axles[self.names[i]] for i in live],
            ):
                self.warnings.append(f"{file}: {line}")
            self.warnings.extend(f"{file}: {line}" for line in self._plausibility())
            if self.accel_line is not None:
                self.warnings.append(f"{file}: {self.accel_line}")
            self.warnings.extend(f"{file}: {line}" for line in self.reference_lines)
        self.counted.remove()

    def _plausibility(self) -> list[str]:
        """The fused result's plausibility check of the axles' factors, from the counted
        distances on disk (the accelerometer's sign was checked before fusing)."""
        from slipslide.fusion.checks import plausibility_by_chunks

        keep = [i for i, n in enumerate(self.names) if n not in self.dead]
        counted = self.counted
        return plausibility_by_chunks(
            [self.names[i] for i in keep],
            lambda a, b: counted.read("raw", a, b)[:, keep].T,
            None,
            self.scanned.size,
            self.scanned.sample_rate_hz,
            self.end_D,
            self.chunk_rows,
            [seg.start for seg in self.scanned.segments[1:]],
        )

    def summary(self) -> dict[str, dict[str, Any]]:
        rate = self.scanned.sample_rate_hz
        out: dict[str, dict[str, Any]] = {}
        for i, name in enumerate(self.names):
            evs = self.events[i]
            accepted = [e for e in evs if e.accepted]
            out[name] = {
                "samples": self.scanned.size,
                "duration_s": float(self.scanned.size / rate),
                "distance_raw_m": self.offset_raw_m[i],
                "distance_m": self.last_distance[i],
                "intervals": len(evs),
                "accepted": len(accepted),
                "refused": len(evs) - len(accepted),
                # as AxleResult.summary: what the method changed by the end
                "correction_m": float(self.last_distance[i] - self.offset_raw_m[i]),
                "spikes": len(self.spikes[i]),
                "method": self.settings.method,
            }
            if self.fused:
                assert self.first_scales is not None
                s = out[name]
                s["distance_raw_m"] = float(self.end_raw[i])  # counted, as the whole log's
                s["distance_m"] = float(self.end_z[i])
                s["correction_m"] = float(self.end_z[i]) - float(self.end_raw[i])
                s["intervals"] = sum(1 for iv in self.intervals if iv["axle"] == name)
                s["used_share"] = float(self.used_sum[i] / self.scanned.size)
                s["scale"] = float(self.first_scales[i])
                s["dead"] = name in self.dead
                s["faulty"] = False  # (a log with one is not done by chunks)
                # the fusion accepts no per-axle interval: it leaves the axle out instead
                s.pop("accepted", None)
                s.pop("refused", None)
                s["method"] = "fusion"
        return out

    def train_summary(self) -> dict[str, Any] | None:
        if not self.fused:
            return None
        return {
            "train_distance_m": self.end_D,
            "train_distance_lo_m": self.end_lo,
            "train_distance_hi_m": self.end_hi,
        }

    def event_columns(self) -> dict[str, Any]:
        if not self.fused:
            rows = [
                (n, e.as_dict())
                for n, evs in zip(self.names, self.events, strict=True)
                for e in evs
            ]
            columns: dict[str, Any] = {"axle": [n for n, _ in rows]}
            for key in Event.columns():
                columns[key] = [row[key] for _, row in rows]
            return columns
        rows2 = []
        for iv in self.intervals:
            start_s = round(self.time_of(iv["start"]), 9)  # the sample's time
            end_s = round(self.time_of(iv["end"]), 9)
            rows2.append(
                {
                    "axle": iv["axle"],
                    "start_s": start_s,
                    "end_s": end_s,
                    "duration_s": round(end_s - start_s, 9),
                    "kind": "slip" if iv["corr"] < 0 else "slide",
                    "correction_m": iv["corr"],
                }
            )
        keys = ("axle", "start_s", "end_s", "duration_s", "kind", "correction_m")
        return {k: [row[k] for row in rows2] for k in keys}
