"""Reading a big log in chunks: the same checks and repairs as :func:`~slipslide.io.logs.read_log`,
with only a few arrays of the whole log in memory.

:func:`scan_log` streams the file in record batches (pyarrow's CSV streaming reader,
``ParquetFile.iter_batches``, an MDF4 file's records a range at a time:
:func:`slipslide.io.mdf.mdf_batches`), checks every batch as :func:`read_log` checks the whole
(types, finite times, counter ranges, time going backwards, duplicated rows, the rate,
jitter, gaps, counter resets), and leaves the regularised log on disk in a
:class:`ChunkStore` (time, data row and raw counters per sample) with its segments and
warnings. :meth:`ScannedLog.unwrapped` then unwraps each segment's counters chunk by chunk
(:func:`~slipslide.counter.unwrap_counts` on each chunk with its neighbours, the spike
decision carried over the borders). Held in memory over the whole log: the time column
and the sample periods of its steps (8 bytes each per sample), while the rate is measured.
:func:`scan_speed_log` reads a log with speed channels: the counters so, each speed
column whole; a log of speed channels only by chunks too
(:func:`slipslide.io.messages.scan_messages`), or where that does not apply (channels out
of time order) as :func:`slipslide.io.speeds.read_speed_log` reads it (its message stream
in memory), then on disk.

The results equal :func:`read_log`'s and :func:`unwrap_counts`'s exactly (the tests compare
them); only when a file has several problems may a different one be named first (a
chunk's problems are named before a later chunk's).
"""

from __future__ import annotations

import bisect
import itertools
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from slipslide.axle import Axle
from slipslide.counter import (
    DITHER_PULSES,
    descents,
    entry_periods,
    gap_fill,
    hold_dither,
    is_dither,
    max_step_pulses,
    spike_returns,
    step_periods,
)
from slipslide.errors import CounterGlitchError, InputError
from slipslide.io import formats, logs
from slipslide.io.memory import (
    DEFAULT_CHUNK_ROWS,
    check_chunked_memory,
    check_speed_read_memory,
)
from slipslide.io.store import ChunkStore
from slipslide.io.store import row_at as _row_at


@dataclass(kw_only=True)
class ScannedLog:
    """A log checked and regularised by :func:`scan_log`, its samples on disk.

    Attributes
    ----------
    file : str
    names : list of str
        Axle names, the order of the counters' columns.
    store : ChunkStore
        Fields ``t`` (s, as :attr:`Log.time_s`), ``rows`` (as :attr:`Log.rows`) and ``c``
        (samples x axles raw counters, int64).
    size : int
        Samples.
    sample_rate_hz : float
    segments : list of slice
    breaks : list of str
    warnings : list of str
    filled : int
        Samples filled in the short gaps (``rows`` 0 there).
    speeds : ChunkStore or None
        The speed channels (:mod:`slipslide.io.speeds`): field ``v``, samples x channels,
        m/s (NaN: no message), in the order of ``speed_names``; None without any.
    speed_names : list of str
    """

    file: str
    names: list[str]
    store: ChunkStore
    size: int
    sample_rate_hz: float
    segments: list[slice] = field(default_factory=list)
    breaks: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    filled: int = 0
    speeds: ChunkStore | None = None
    speed_names: list[str] = field(default_factory=list)

    def time(self, a: int, b: int) -> NDArray[np.float64]:
        return self.store.read("t", a, b)

    def counters(self, a: int, b: int) -> NDArray[np.int64]:
        return self.store.read("c", a, b)

    def row_of(self, index: int) -> int | None:
        """As :meth:`Log.row_of`: the data row of sample ``index`` (the next real one)."""
        return _row_at(self.store, index)

    def speed(self, a: int, b: int) -> NDArray[np.float64]:
        """The speed channels over samples ``[a, b)`` (samples x channels, m/s)."""
        assert self.speeds is not None
        return self.speeds.read("v", a, b)


# --- reading batches ------------------------------------------------------------------


class _Restart(Exception):
    """pyarrow refused a batch with the integer counter type: read again as floats."""


def _batches(
    path: Path,
    mapping: Mapping[str, str],
    chunk_rows: int,
    counter_type: Any,
    accel: str | None = None,
) -> Iterator[tuple[logs._Collector, dict[str, Any]]]:
    """The file's record batches as column dicts (CSV or Parquet), with the collector that
    converts them (its row count is the rows before the batch)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    file = str(path)
    kind = formats.input_format(path)
    if kind == "mdf":  # the channels' master is the time (s), as logs.read_log reads it
        from slipslide.io.mdf import mdf_batches

        collector = logs._Collector(file, logs.TIME, mapping, 0)
        for t, channels in mdf_batches(path, list(dict.fromkeys(mapping.values())), chunk_rows):
            yield (
                collector,
                {logs.TIME: pa.array(t), **{c: pa.array(v) for c, v in channels.items()}},
            )
        return
    if kind == "parquet":
        try:
            pf = pq.ParquetFile(path)
        except (pa.ArrowException, OSError) as exc:
            raise InputError(f"not a readable Parquet file: {exc}", file=file) from None
        names = [n.strip() for n in pf.schema_arrow.names]
        time_column = logs._check_columns(names, mapping, file)
        raw = {n.strip(): n for n in pf.schema_arrow.names}
        wanted = [time_column, *dict.fromkeys(mapping.values())]
        if accel is not None:
            _check_accel(accel, list(raw), file)
            wanted += [accel] if accel not in wanted else []
        collector = logs._Collector(file, time_column, mapping, 0)
        try:
            for batch in pf.iter_batches(batch_size=chunk_rows, columns=[raw[c] for c in wanted]):
                yield collector, {c: batch.column(raw[c]) for c in wanted}
        except (pa.ArrowException, OSError) as exc:
            raise InputError(f"not a readable Parquet file: {exc}", file=file) from None
        return
    dialect = formats.sniff_csv(path)
    names = dialect.names
    time_column = logs._check_columns(names, mapping, file)
    wanted = [time_column, *dict.fromkeys(mapping.values())]
    if accel is not None:
        _check_accel(accel, names, file)
        wanted += [accel] if accel not in wanted else []
    per_row = logs.csv_bytes_per_row(path)
    # pyarrow's streaming reader holds about 36 blocks decoded ahead: 1 MB blocks (36 MB)
    block = int(min(max(chunk_rows * per_row, 1 << 14), 1 << 20))
    types = logs.csv_column_types(
        time_column, mapping.values(), counter_type, [accel] if accel is not None else []
    )
    collector = logs._Collector(file, time_column, mapping, 0)
    try:
        for columns in logs.csv_batches(path, dialect, wanted, types, block):
            yield collector, columns
    except pa.ArrowInvalid as exc:
        raise _Restart(str(exc)) from None


def _check_accel(column: str, names: list[str], file: str) -> None:
    if column not in names:
        raise InputError(
            f"no column for the accelerometer (columns: {', '.join(names)})",
            file=file,
            field=column,
        )


def _take(
    collector: logs._Collector, columns: dict[str, Any], names: list[str]
) -> tuple[NDArray, dict[str, NDArray[np.int64]]]:
    """Convert one batch (the collector's checks) and empty its buffers again."""
    collector.add(columns)
    if collector.time_kind == "ns":
        t = collector.time_ns.array().copy()
    else:
        t = collector.time.array().copy()
    counts = {n: collector.values[n].array().copy() for n in names}
    collector.time.size = 0
    collector.time_ns.size = 0
    for buffer in collector.values.values():
        buffer.size = 0
    return t, counts


# --- the scan -------------------------------------------------------------------------


def scan_log(
    path: str | Path,
    axles: dict[str, Axle],
    *,
    columns: Mapping[str, str] | None = None,
    sample_rate_hz: float | None = None,
    max_gap_s: float = 1.0,
    max_speed_mps: float = 70.0,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    folder: Path,
    accel_column: str | None = None,
) -> ScannedLog:
    """Check and regularise a CSV, Parquet or MDF4 log as :func:`read_log` does, in chunks.

    The samples go to a :class:`ChunkStore` in ``folder``; raises :class:`InputError` as
    :func:`read_log` does. ``accel_column``: also the accelerometer channel (field ``a``),
    checked and filled as :func:`logs.read_signal` does.
    """
    import pyarrow as pa

    file = str(path)
    p = formats.check_regular_file(path, "log file")
    if p.stat().st_size == 0:
        raise InputError("empty file", file=file)
    check_chunked_memory(p, len(axles), chunk_rows)
    mapping = {name: (columns or {}).get(name, name) for name in axles}
    names = list(axles)
    error = ""
    for counter_type in (pa.int64(), pa.float64()):
        raw = ChunkStore(folder, "raw")
        try:
            t, dropped, rows_read, held, began = _first_pass(
                p, axles, mapping, chunk_rows, counter_type, raw, accel_column
            )
        except _Restart as exc:
            raw.remove()
            error = str(exc)
            continue
        break
    else:
        dialect = formats.sniff_csv(p)
        time_column = logs._time_column(dialect.names, file)
        problem = logs._locate_csv_problem(
            p, dialect, time_column, mapping, Exception(error) if error else None
        )
        if accel_column is not None and problem.row is None:
            problem = logs._bad_signal_cell(p, accel_column, "the accelerometer", "m/s^2")
        raise problem
    if rows_read == 0:
        raise InputError("no data rows (header only)", file=file)
    warnings: list[str] = list(held)  # as read_log: the dither first, then the duplicates
    if dropped:
        count, first_rows = dropped
        warnings.append(logs.duplicated_rows_warning(file, count, first_rows))
    if t.size < 2:
        raise InputError("needs at least two samples", file=file)
    t, dt, whole, measured = _measure_rate(t, sample_rate_hz, file, warnings)
    if sample_rate_hz is not None:
        if abs(measured / sample_rate_hz - 1) > logs.RATE_TOLERANCE:
            raise InputError(
                f"the log's times give {measured:.6g} Hz ({int(whole.sum())} sample periods "
                f"in {float(t[-1] - t[0]):.6g} s) but the axles file says sample_rate_hz = "
                f"{sample_rate_hz:g}: {abs(measured / sample_rate_hz - 1) * 100:.1f} % apart "
                f"(more than {logs.RATE_TOLERANCE * 100:g} %); fix sample_rate_hz or the times",
                file=file,
                field=logs.time_field(p),
            )
        rate = float(sample_rate_hz)
        del whole
        whole = step_periods(dt, 1.0 / rate)
    else:
        rate = measured
    logs.check_counters_fit(axles, mapping, rate, max_speed_mps, file)
    del dt
    T = 1.0 / rate
    worst, worst_k, carry = -1.0, 0, 0
    for a in range(0, t.size, chunk_rows):
        b = min(a + chunk_rows, t.size)
        # sample periods from the first sample to each of [a, b)
        periods = carry + np.concatenate([[0], np.cumsum(whole[a : b - 1])])
        drift = np.abs((t[a:b] - t[0]) - periods * T)
        k = int(np.argmax(drift))
        if float(drift[k]) > worst:
            worst, worst_k = float(drift[k]), a + k
        carry = int(periods[-1]) + (int(whole[b - 1]) if b - 1 < whole.size else 0)
    if worst > T:
        row = int(raw.read("rows", worst_k, worst_k + 1)[0])
        warnings.append(
            f"{file}: time_s wanders up to {worst:.3g} s (row {row}) "
            f"from a constant {rate:.6g} Hz; the samples are taken one period apart, the output "
            "keeps the logged times"
        )
    found_breaks, found_short = [], []
    for a in range(0, whole.size, chunk_rows):
        w = whole[a : a + chunk_rows]
        long_gap = (w - 1) * T > max_gap_s + 1e-12
        found_breaks.append(np.flatnonzero(long_gap) + a)
        found_short.append(np.flatnonzero((w > 1) & ~long_gap) + a)
    breaks_at = np.concatenate(found_breaks)
    short = np.concatenate(found_short)
    # a short gap a counter cannot cross in its time (a reset in it) splits, as a long one
    crossing = logs.implausible_crossings(
        _crossing_steps(raw, short, [axles[n] for n in names]), whole[short], names, axles,
        rate, max_speed_mps,
    )  # fmt: skip
    crossed = {int(short[g]): c for g, c in crossing.items()}
    if crossed:
        breaks_at = np.union1d(breaks_at, list(crossed)).astype(np.int64)
        short = np.setdiff1d(short, list(crossed)).astype(np.int64)
    short_whole = whole[short]
    entry_k = entry_periods(rate)  # a gap's entry rate needs entry_k periods of rows
    known = logs.entry_known(short, whole, entry_k)
    del whole
    filled = ChunkStore(folder, "log")
    limits = [max_step_pulses(axles[n], rate, max_speed_mps) for n in names]
    _fill(
        raw, t, short, short_whole, axles, names, filled, accel_column is not None,
        (entry_k, known, limits),
    )  # fmt: skip
    shift = np.concatenate([[0], np.cumsum(short_whole - 1)])
    # a sample's index once the gaps before it are filled
    gap_after = (breaks_at + shift[np.searchsorted(short, breaks_at, side="left")]).astype(np.int64)
    del t
    raw.remove()
    missing = int((short_whole - 1).sum())  # samples filled
    if short.size:
        longest = int(short_whole.max())
        warnings.append(logs.bridged_gaps_warning(file, short.size, missing, (longest - 1) * T))
    starts = {int(i) + 1: "gap" for i in gap_after}
    for i, i0 in zip(gap_after.tolist(), breaks_at.tolist(), strict=True):
        tt = filled.read("t", i, i + 2)
        rr = filled.read("rows", i, i + 2)
        warnings.append(
            logs.gap_break_warning(
                file, float(tt[1] - tt[0]), (int(rr[0]), int(rr[1])), max_gap_s, crossed.get(i0)
            )
        )
    gaps = set(gap_after.tolist())
    resets: dict[int, list[tuple[str, int]]] = {}
    around: dict[str, list[tuple[int, int]]] = {}  # each reset's values before and after it
    part_ends = [*sorted(g + 1 for g in gaps), filled.size]
    for j, (name, axle) in enumerate(axles.items()):
        limit = max_step_pulses(axle, rate, max_speed_mps)
        for i in _resets(filled, j, axle, rate, max_speed_mps, gaps):
            if starts.get(i) != "gap":
                logs.check_counts_up(
                    lambda a, b: filled.read("c", a, b)[:, j],  # noqa: B023 (called at once)
                    i,
                    part_ends[bisect.bisect_right(part_ends, i)],
                    axle,
                    limit,
                    (file, mapping[name], logs.began_at(began[name], _row_at(filled, i))),
                )
                values = filled.read("c", i - 1, i + 1)[:, j]
                step = int((int(values[1]) - int(values[0])) % axle.counter_modulus)
                resets.setdefault(i, []).append((name, step))
                around.setdefault(name, []).append((int(values[0]), int(values[1])))
    for i in sorted(resets):
        starts[i] = "reset"
        row = int(filled.read("rows", i, i + 1)[0])
        names, steps = [n for n, _ in resets[i]], [k for _, k in resets[i]]
        warnings.append(logs.reset_warning(file, row, names, steps))
    for name, axle in axles.items():
        limit = max_step_pulses(axle, rate, max_speed_mps)
        hint = logs.bits_hint(file, name, axle, around.get(name, []), limit)
        if hint is not None:
            warnings.append(hint)
    edges = sorted(starts)
    bounds = [0, *edges, filled.size]
    return ScannedLog(
        file=file,
        names=names,
        store=filled,
        size=filled.size,
        sample_rate_hz=rate,
        segments=[slice(a, b) for a, b in itertools.pairwise(bounds)],
        breaks=[starts[i] for i in edges],
        warnings=warnings,
        filled=missing,
    )


def _measure_rate(
    t: NDArray[np.float64],
    sample_rate_hz: float | None,
    file: str,
    warnings: list[str],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], float]:
    """:func:`logs._milliseconds` then :func:`logs._periods` (the same values), with the
    steps' medians taken in place: the times, their steps, the sample periods of each
    step and the measured rate, 24 bytes a sample at most (``t`` is changed in place)."""
    dt = np.diff(t)  # every step > 0: duplicates were dropped, backward steps refused

    def median(scale: float) -> float:
        value = float(np.median(dt, overwrite_input=True))
        np.subtract(t[1:], t[:-1], out=dt)  # the steps again, as np.diff gives them
        if scale != 1.0:
            np.divide(dt, scale, out=dt)
        return value

    step = median(1.0)
    scale = 1000.0 if logs.in_milliseconds(step, sample_rate_hz, file, warnings) else 1.0
    if scale != 1.0:
        dt /= scale
    T = median(scale)
    if scale != 1.0:
        t /= scale
    whole, rate = logs._periods(dt, T)
    return t, dt, whole, rate


def _first_pass(
    p: Path,
    axles: dict[str, Axle],
    mapping: Mapping[str, str],
    chunk_rows: int,
    counter_type: Any,
    out: ChunkStore,
    accel: str | None = None,
) -> tuple[
    NDArray[np.float64], tuple[int, list[int]] | None, int, list[str], dict[str, dict[int, int]]
]:
    """Read every batch: convert, check, hold each counter's dither
    (:func:`slipslide.counter.hold_dither`), drop duplicated rows; the rows and counters to ``out``;
    returns the times (s, the whole log), the duplicates, the rows read, the dither
    warnings and per axle the rows where a drop its dither hid began
    (:func:`slipslide.counter.descents`, by data rows)."""
    file = str(p)
    names = list(axles)
    from slipslide.io.memory import estimate_rows

    # sized from the file, so that it does not grow (a growth holds 2.5x the column)
    times = logs._Buffer(np.float64, int(estimate_rows(p, len(names)) * 1.05) + 1024)
    first: Any = None
    prev_t: float | None = None
    prev_c: NDArray[np.int64] | None = None
    n_dropped, dropped_rows = 0, list[int]()
    dither: dict[str, tuple[int, list[int]]] = {}  # per axle: samples held, first rows
    began: dict[str, dict[int, int]] = {name: {} for name in names}
    still: dict[str, int | None] = dict.fromkeys(names)  # a held run's first row, if open
    offset = 0
    kind = ""
    for collector, columns in _batches(p, mapping, chunk_rows, counter_type, accel):
        collector.rows = offset
        accel_values = None
        if accel is not None:
            accel_values = logs.specific_force_values(columns[accel], accel, file, offset)
        raw_t, counts = _take(collector, columns, names)
        m = raw_t.size
        if m == 0:
            continue
        kind = collector.time_kind
        if first is None:
            first = raw_t[0]
        t = logs.seconds_from(kind, raw_t, first)
        logs.check_times_are_finite(t, file, offset)
        c = np.empty((m, len(names)), np.int64)
        for j, (name, axle) in enumerate(axles.items()):
            logs.check_counter_range(counts[name], axle, file, mapping[name], offset)
            before = None if prev_c is None else int(prev_c[j])
            values, at = hold_dither(counts[name], before)
            _descents(values, at, before, offset, began[name], still, name)
            if at.size:
                count, first_rows = dither.get(name, (0, []))
                first_rows += (offset + at[: max(0, 5 - len(first_rows))] + 1).tolist()
                dither[name] = (count + at.size, first_rows)
            c[:, j] = values
        # steps from the previous batch's last row on
        tt = t if prev_t is None else np.concatenate([[prev_t], t])
        cc = c if prev_c is None else np.concatenate([prev_c[None, :], c])
        base = offset if prev_t is None else offset - 1  # raw index of tt[0]
        dt = np.diff(tt)
        logs.check_time_goes_forward(tt, dt, file, base)
        keep = np.ones(m, dtype=bool)
        same = np.flatnonzero(dt == 0)
        if same.size:
            identical = np.all(cc[same] == cc[same + 1], axis=1)
            if not identical.all():
                i = base + int(same[~identical][0]) + 1
                raise InputError(
                    f"time {logs._plain(tt[i - base])} repeats with different counter values",
                    file=file,
                    row=i + 1,
                    field=logs.TIME,
                )
            drop = same + (1 if prev_t is None else 0)  # index into this batch
            keep[drop] = False
            n_dropped += same.size
            dropped_rows.extend((offset + drop[: max(0, 5 - len(dropped_rows))] + 1).tolist())
        rows = np.arange(offset + 1, offset + m + 1, dtype=np.int64)
        times.append(t[keep])
        if accel_values is not None:
            out.append(rows=rows[keep], c=c[keep], a=accel_values[keep])
        else:
            out.append(rows=rows[keep], c=c[keep])
        prev_t, prev_c = float(t[-1]), c[-1].copy()
        offset += m
    dropped = (n_dropped, dropped_rows) if n_dropped else None
    held = [logs.dither_warning(file, n, *dither[n]) for n in names if n in dither]
    return times.array(), dropped, offset, held, began


def _descents(
    values: NDArray[np.int64], at: NDArray[np.int64], before: int | None, offset: int,
    began: dict[int, int], still: dict[str, int | None], name: str,
) -> None:  # fmt: skip
    """:func:`slipslide.counter.descents` of one batch's held counter (the batch after
    data row ``offset``, ``before`` the held value before it) into ``began`` by data
    rows, a held run open at a batch's end carried over in ``still[name]``."""
    found, open_at = descents(values, at)
    rows = {offset + k + 1: offset + s + 1 for k, s in found.items()}
    carried = still[name]
    if carried is not None:  # a held run from the batch before
        if at.size and at[0] == 0:  # goes on into this one: its first row is that one's
            rows = {k: carried if r == offset + 1 else r for k, r in rows.items()}
            if open_at == 0:
                open_at = carried - offset - 1
        elif before is not None and before - int(values[0]) > DITHER_PULSES:
            rows[offset + 1] = carried  # ended by a deeper drop into this batch's first
    began.update(rows)
    still[name] = None if open_at is None else offset + open_at + 1


def _crossing_steps(raw: ChunkStore, short: NDArray[np.int64], axles: list[Axle]) -> NDArray:
    """Each counter's step across the short gaps after samples ``short`` (sorted), modulo
    its range, piece by piece: (gaps, axles)."""
    masks = np.array([a.counter_modulus - 1 for a in axles], dtype=np.int64)
    out = np.empty((short.size, len(axles)), np.int64)
    for a, b in raw.pieces():
        lo, hi = np.searchsorted(short, [a, b])
        if lo == hi:
            continue
        c = raw.read("c", a, b + 1)  # (the first sample of the next piece with it)
        idx = short[lo:hi] - a
        out[lo:hi] = (c[idx + 1] - c[idx]) & masks
    return out


def _fill(
    raw: ChunkStore,
    t: NDArray[np.float64],
    short: NDArray[np.int64],
    short_whole: NDArray[np.int64],
    axles: dict[str, Axle],
    names: list[str],
    out: ChunkStore,
    has_accel: bool,
    entry: tuple[int, NDArray[np.bool_], list[int]],
) -> None:
    """The samples with the short gaps filled, as :func:`logs._fill_gaps` (and the
    accelerometer as :func:`logs.read_signal`), piece by piece; ``entry``: the periods
    a gap's entry rate is measured over, for each gap whether they are all rows, and each
    counter's largest plausible step in one sample."""
    entry_k, known, limits = entry
    moduli = np.array([axles[n].counter_modulus for n in names], dtype=object)
    pieces = list(raw.pieces())
    g = 0  # next short gap
    tail = np.empty((0, len(names)), np.int64)  # the raw counts of the entry_k rows before
    for j, (a, b) in enumerate(pieces):
        if not (g < short.size and short[g] < b):  # no gap to fill: the piece as it is
            tail = np.concatenate([tail, raw.read("c", max(a, b - entry_k), b)])[-entry_k:]
            out.move_piece(raw, j, t=t[a:b])
            continue
        rows = raw.read("rows", a, b)
        c = raw.read("c", a, b)
        before_piece, tail = tail, np.concatenate([tail, c[-entry_k:]])[-entry_k:]
        acc = raw.read("a", a, b) if has_accel else None
        tt = t[a:b]
        gaps_here = []
        while g < short.size and short[g] < b:
            gaps_here.append((int(short[g]), int(short_whole[g]), bool(known[g])))
            g += 1
        if not gaps_here:
            if acc is not None:
                out.append(t=tt, rows=rows, c=c, a=acc)
            else:
                out.append(t=tt, rows=rows, c=c)
            continue
        extra = sum(m - 1 for _, m, _ in gaps_here)
        size = (b - a) + extra
        new_t = np.empty(size)
        new_rows = np.zeros(size, np.int64)
        new_c = np.empty((size, len(names)), np.int64)
        new_a = np.empty(size) if acc is not None else None
        cursor, src = 0, 0
        for gi, m, ok in gaps_here:
            j = gi - a  # the sample before the gap, in this piece
            n_copy = j + 1 - src
            new_t[cursor : cursor + n_copy] = tt[src : j + 1]
            new_rows[cursor : cursor + n_copy] = rows[src : j + 1]
            new_c[cursor : cursor + n_copy] = c[src : j + 1]
            if new_a is not None and acc is not None:
                new_a[cursor : cursor + n_copy] = acc[src : j + 1]
                a_next = acc[j + 1] if j + 1 < acc.size else raw.read("a", gi + 1, gi + 2)[0]
                # as np.interp over the whole log's real samples does between these two
                x0 = float(cursor + n_copy - 1)
                new_a[cursor + n_copy : cursor + n_copy + m - 1] = np.interp(
                    np.arange(cursor + n_copy, cursor + n_copy + m - 1, dtype=np.float64),
                    [x0, x0 + m],
                    [float(acc[j]), float(a_next)],
                )
            cursor += n_copy
            src = j + 1
            t_next = float(t[gi + 1])
            c_next = c[j + 1] if j + 1 < c.shape[0] else raw.read("c", gi + 1, gi + 2)[0]
            new_t[cursor : cursor + m - 1] = tt[j] + (t_next - tt[j]) * np.arange(1, m) / m
            back = None  # the counts entry_k periods before the gap
            if ok:
                at = j - entry_k  # (before this piece: in the rows kept of the ones before)
                back = c[at] if at >= 0 else before_piece[at]
            for i, modulus in enumerate(moduli):
                v0 = int(c[j, i])
                step = (int(c_next[i]) - v0) % modulus
                into = None if back is None else (v0 - int(back[i])) % modulus
                new_c[cursor : cursor + m - 1, i] = gap_fill(
                    v0, step, m, into, entry_k, int(modulus), limits[i]
                )
            cursor += m - 1
        n_copy = (b - a) - src
        new_t[cursor : cursor + n_copy] = tt[src:]
        new_rows[cursor : cursor + n_copy] = rows[src:]
        new_c[cursor : cursor + n_copy] = c[src:]
        if new_a is not None and acc is not None:
            new_a[cursor : cursor + n_copy] = acc[src:]
            out.append(t=new_t, rows=new_rows, c=new_c, a=new_a)
        else:
            out.append(t=new_t, rows=new_rows, c=new_c)


def _resets(
    store: ChunkStore, j: int, axle: Axle, rate: float, max_speed_mps: float, gap_after: set[int]
) -> list[int]:
    """As :func:`logs._resets` for axle column ``j``, piece by piece (state carried)."""
    mask = axle.counter_modulus - 1
    limit = max_step_pulses(axle, rate, max_speed_mps)
    out: list[int] = []
    spike = -2
    n = store.size
    prev: int | None = None
    for a, b in store.pieces():
        values = store.read("c", a, b)[:, j]
        ext = values if prev is None else np.concatenate([[prev], values])
        base = a if prev is None else a - 1  # sample index of ext[0]
        steps = (ext[1:] - ext[:-1]) & mask
        nxt = store.read("c", b, b + 1)[:, j] if b < n else np.zeros(0, np.int64)
        look = np.concatenate([ext, nxt])
        for s_local in np.flatnonzero(steps > limit).tolist():
            s = base + s_local
            i = s + 1
            if s in gap_after or spike == i - 1:
                continue
            if i + 1 >= n or s + 1 in gap_after:
                spike = i
                continue
            li = i - base
            if spike_returns(int(look[li - 1]), int(look[li + 1]), mask, limit):
                spike = i
                continue
            out.append(i)
        prev = int(values[-1])
    return out


# --- unwrapping -----------------------------------------------------------------------


def unwrap_segment(
    scanned: ScannedLog,
    seg: slice,
    axles: dict[str, Axle],
    max_speed_mps: float,
    chunk_rows: int,
    out: ChunkStore,
) -> list[NDArray[np.int64]]:
    """Unwrap every axle over ``seg`` as :func:`unwrap_counts` does over the segment, into
    ``out`` (field ``n``: samples x axles pulses since the segment's first sample, one
    piece per chunk from the segment's start). Returns each axle's spikes (sample indices
    of the whole log). A :class:`CounterGlitchError` names the segment's sample (1-based)."""
    from slipslide.counter import unwrap_counts

    names = list(axles)
    n_ax = len(names)
    rate = scanned.sample_rate_hz
    total = np.zeros(n_ax, np.int64)
    last_good = np.zeros(n_ax, np.int64)  # the last sample's value once repaired
    was_spike = np.zeros(n_ax, dtype=bool)
    spikes: list[list[int]] = [[] for _ in names]
    limits = [max_step_pulses(axles[n], rate, max_speed_mps) for n in names]
    for a in range(seg.start, seg.stop, chunk_rows):
        b = min(a + chunk_rows, seg.stop)
        c = scanned.counters(a, b + 1 if b < seg.stop else b)
        has_next = b < seg.stop
        counts = np.empty((b - a, n_ax), np.int64)
        for i, name in enumerate(names):
            col = c[:, i]
            modulus = axles[name].counter_modulus
            # (back to a pulse or two behind the held count: dither of it, as below)
            out_of_spike = was_spike[i] and not is_dither(int(last_good[i]), int(col[0]), modulus)
            if a == seg.start:
                window, lead = col, 0
            elif out_of_spike:
                # the step out of a spike: measured from the held count, never re-tested
                window, lead = col, 0
            else:
                window, lead = np.concatenate([[last_good[i]], col]), 1
            try:
                un = unwrap_counts(
                    window, axles[name], sample_rate_hz=rate, max_speed_mps=max_speed_mps
                )
            except CounterGlitchError as exc:
                row = exc.row - lead + (a - seg.start) if exc.row is not None else None
                raise CounterGlitchError(exc.message, row=row) from None
            part = un.counts[lead : lead + (b - a)]
            if a != seg.start and out_of_spike:
                back = (int(col[0]) - int(last_good[i])) % modulus
                if back > 2 * limits[i]:  # pragma: no cover - refused by the scan
                    raise CounterGlitchError("counter jumped", row=a - seg.start + 1)
                part = part + back
            counts[:, i] = part + total[i]
            local = [int(s) - lead for s in un.spikes.tolist()]
            local = [s for s in local if 0 <= s < b - a]
            spikes[i].extend(a + s for s in local)
            last = b - a - 1
            was_spike[i] = bool(local) and local[-1] == last and has_next
            if not has_next and local and local[-1] == last:
                was_spike[i] = False
            total[i] = counts[last, i]
            # the value the next chunk steps from, as repaired (a spike and dither held):
            # the window's first value and the count since it
            last_good[i] = (int(window[0]) + int(un.counts[lead + last])) % modulus
        out.append(n=counts)
    return [np.asarray(s, np.int64) for s in spikes]


# --- speed channels -----------------------------------------------------------------


def scan_speed_log(
    path: str | Path,
    axles: dict[str, Axle],
    *,
    columns: Mapping[str, str] | None = None,
    sample_rate_hz: float | None = None,
    max_gap_s: float = 1.0,
    max_speed_mps: float = 70.0,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    folder: Path,
) -> ScannedLog:
    """A log with speed channels (:mod:`slipslide.io.speeds`) checked and regularised as
    :func:`slipslide.io.speeds.read_log` does, its samples on disk (:attr:`ScannedLog.speeds`).

    With counters the counters are scanned by :func:`scan_log` and each speed sits on the
    sample of its row (the time and one column at a time over the whole log, 8 bytes a row
    each, are held while reading, as :func:`scan_log` holds the time column). Of speed
    channels only, the log is read and put on its grid by chunks
    (:func:`slipslide.io.messages.scan_messages`); where that does not apply (channels
    out of time order, a cell only the whole-log reading names) the message
    stream is put on its grid by :func:`slipslide.io.speeds.read_speed_log` and its arrays
    moved to disk. Raises :class:`InputError` as :func:`slipslide.io.speeds.read_log` does.
    """
    from slipslide.io import speeds

    file = str(path)
    counter_axles = {n: a for n, a in axles.items() if not a.is_speed}
    speed_axles = {n: a for n, a in axles.items() if a.is_speed}
    names = list(speed_axles)
    p = formats.check_regular_file(path, "log file")
    if not counter_axles:
        check_chunked_memory(p, len(axles), chunk_rows)
        from slipslide.io.messages import scan_messages

        mapping = speeds.speed_mapping(p, speed_axles, columns)
        grid = scan_messages(p, speed_axles, mapping, sample_rate_hz, max_gap_s, chunk_rows, folder)
        if grid is not None:
            return ScannedLog(
                file=file, names=[], store=grid.store, size=grid.store.size,
                sample_rate_hz=grid.sample_rate_hz, segments=grid.segments,
                breaks=["gap"] * (len(grid.segments) - 1), warnings=grid.warnings,
                speeds=grid.speeds, speed_names=names,
            )  # fmt: skip
        # a stream only the whole-log reading takes (see slipslide.io.messages)
        check_speed_read_memory(p, len(axles))
        log = speeds.read_speed_log(p, speed_axles, columns, sample_rate_hz, max_gap_s)
        store, sp = ChunkStore(folder, "log"), ChunkStore(folder, "speeds")
        for a in range(0, log.time_s.size, chunk_rows):
            b = min(a + chunk_rows, log.time_s.size)
            store.append(t=log.time_s[a:b], rows=log.rows[a:b], c=np.zeros((b - a, 0), np.int64))
            sp.append(v=np.stack([log.speeds[n][a:b] for n in names], axis=1))
        return ScannedLog(
            file=file, names=[], store=store, size=store.size,
            sample_rate_hz=log.sample_rate_hz, segments=list(log.segments),
            breaks=list(log.breaks), warnings=list(log.warnings), speeds=sp, speed_names=names,
        )  # fmt: skip
    mapping = speeds.mixed_mapping(p, speed_axles, columns)
    scanned = scan_log(
        p, counter_axles, columns=columns, sample_rate_hz=sample_rate_hz, max_gap_s=max_gap_s,
        max_speed_mps=max_speed_mps, chunk_rows=chunk_rows, folder=folder,
    )  # fmt: skip
    store = scanned.store
    top = max((int(store.read("rows", a, b).max(initial=0)) for a, b in store.pieces()), default=0)
    raw = speeds.speed_columns(p, speed_axles, mapping, top)
    sp = ChunkStore(folder, "speeds")
    for a, b in store.pieces():
        rows = store.read("rows", a, b)
        real = rows > 0
        v = np.full((b - a, len(names)), np.nan)
        for j, name in enumerate(names):
            v[real, j] = raw[name][rows[real] - 1]
        sp.append(v=v)
    del raw
    for j, name in enumerate(names):
        for seg in scanned.segments:
            speeds.check_silence(
                scanned.time(seg.start, seg.stop), sp.read("v", seg.start, seg.stop)[:, j],
                seg.start, scanned.row_of, name, mapping[name], max_gap_s, file,
            )  # fmt: skip
    scanned.speeds, scanned.speed_names = sp, names
    return scanned


def temporary_folder(near: str | Path) -> Path:
    """A fresh hidden folder for the chunks beside ``near`` (the output), removed also on
    SIGINT/SIGTERM (:func:`slipslide.io.atomic.scratch_folder`)."""
    from slipslide.io.atomic import scratch_folder

    return scratch_folder(Path(near))


def remove_folder(folder: Path) -> None:
    from slipslide.io.atomic import remove_scratch

    remove_scratch(folder)
