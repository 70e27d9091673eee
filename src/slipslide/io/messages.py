"""A log of speed channels only (a message stream), read by chunks into its sample grid.

:func:`scan_messages` does what :func:`slipslide.io.speeds.read_speed_log` does (the same
checks, repairs, grid, warnings and errors; see :mod:`slipslide.io.speeds`) for a CSV,
Parquet or MDF4 log, holding a chunk of it at a time instead of the whole message stream:

1. one streaming pass over the file checks the cells as the whole-log reading does and
   keeps the times (s) and speeds (m/s) on disk (:class:`~slipslide.io.store.ChunkStore`,
   8 bytes a row and channel more; an MDF4 log's channels merged into one stream a
   range of records at a time, :func:`slipslide.io.mdf.mdf_message_batches`);
2. passes over those pieces find what needs the whole stream: the median step (read as
   milliseconds?), each channel's median step (its backlog at the start, its regular
   steps), its first regular run, the 5th percentile of its regular steps (the grid's
   rate), a channel's time going backwards, a burst. The medians and the percentile are
   exact (:mod:`slipslide.io.selection`: the values ``np.median`` and ``np.percentile``
   give over the whole stream);
3. a last pass puts the messages on the grid (each sample's messages averaged in the
   same order, so the same sums), checks each channel's silences in each part, and
   leaves the samples on disk as the chunked path reads them.

Returns None (the caller reads the log whole, as before) where this does not apply: rows
of different channels out of time order (taken in time order: a sort of the whole
stream; in MDF4, a channel whose own stamps go back), and any cell, time or channel
that pyarrow, the time column's reader or asammdf refuses (the whole-log reading then
names the same problem, the first as it finds them).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from slipslide.axle import Axle
from slipslide.errors import InputError
from slipslide.io import formats, logs, selection, speeds
from slipslide.io.store import ChunkStore, row_at


@dataclass(frozen=True, kw_only=True)
class GriddedLog:
    """The sample grid of a message stream, on disk, as :func:`scan_messages` leaves it.

    Attributes
    ----------
    store : ChunkStore
        Fields ``t`` (the grid's times, s), ``rows`` (the data row of a sample's first
        message, 0 where it has none) and ``c`` (no counter: samples x 0).
    speeds : ChunkStore
        Field ``v``: samples x channels, m/s (NaN: no message), in the axles' order.
    sample_rate_hz : float
    segments : list of slice
        The parts between gaps longer than ``max_gap_s``.
    warnings : list of str
    """

    store: ChunkStore
    speeds: ChunkStore
    sample_rate_hz: float
    segments: list[slice]
    warnings: list[str]


class _Fallback(Exception):
    """The whole-log reading is needed (see the module)."""


@dataclass(frozen=True, kw_only=True)
class _Messages:
    """The log's rows on disk (field ``t``: time as read, s; ``v``: rows x channels, m/s)
    with ``scale`` the time is divided by (1000: read as milliseconds)."""

    raw: ChunkStore
    scale: float

    def pieces(self) -> Iterator[tuple[int, NDArray[np.float64], NDArray[np.float64]]]:
        """``(first row index, times, speeds)`` of every piece, in order."""
        for a, b in self.raw.pieces():
            t = self.raw.read("t", a, b)
            yield a, (t / self.scale if self.scale != 1.0 else t), self.raw.read("v", a, b)

    def time_at(self, i: int) -> float:
        return float(self.raw.read("t", i, i + 1)[0] / self.scale)


class _Steps:
    """The steps between one channel's consecutive messages from row index ``start`` on,
    fed a piece at a time (the last message carried to the next piece)."""

    def __init__(self, start: int = 0) -> None:
        self.start = start
        self.last_i = -1
        self.last_t = 0.0
        self.messages = 0

    def feed(
        self, a: int, t: NDArray[np.float64], v: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """The steps ending in this piece (rows from index ``a``) and each one's later
        message (row index)."""
        k = np.flatnonzero(np.isfinite(v)) + a
        if self.start > a:
            k = k[k >= self.start]
        if not k.size:
            return np.zeros(0), k
        tm = t[k - a]
        if self.last_i >= 0:
            steps, later = np.diff(tm, prepend=self.last_t), k
        else:
            steps, later = np.diff(tm), k[1:]
        self.last_i, self.last_t = int(k[-1]), float(tm[-1])
        self.messages += k.size
        return steps, later


def scan_messages(
    p: Path,
    axles: Mapping[str, Axle],
    mapping: Mapping[str, str],
    sample_rate_hz: float | None,
    max_gap_s: float,
    chunk_rows: int,
    folder: Path,
) -> GriddedLog | None:
    """A log of speed channels only on its grid, by chunks (see the module); None where
    the whole-log reading is needed.

    Raises
    ------
    InputError
        As :func:`slipslide.io.speeds.read_speed_log`.
    """
    file = str(p)
    names = list(axles)
    raw = ChunkStore(folder, "messages")
    try:
        try:
            counts = _read(p, axles, mapping, chunk_rows, raw)
        except _Fallback:
            return None
        warnings: list[str] = []
        step = _merged_median(raw)
        scale = 1000.0 if logs.in_milliseconds(step, None, file, warnings) else 1.0
        messages = _Messages(raw=raw, scale=scale)
        columns = [mapping[n] for n in names]
        starts, medians = _backlog(messages, names, columns, counts, file)
        cut = max(starts, default=0)
        if cut:
            warnings.append(_dropped(messages, starts, cut, file))
        if _checked_order(messages, starts, cut, names, file):
            return None
        if cut:  # each channel's steps after its backlog
            after = _channel_medians(messages, starts)
            counts, medians = [m for m, _ in after], [step for _, step in after]
        shortest = _regular(
            messages, starts, medians, counts, names, columns, file, sample_rate_hz is None
        )
        if sample_rate_hz is not None:
            rate = float(sample_rate_hz)
        else:
            rate = float(f"{1.0 / min(shortest):.3g}")
        grid = _grid(messages, starts, rate, max_gap_s, chunk_rows, folder, file)
        _check_silences(grid, names, columns, max_gap_s, file)
        warnings += [
            speeds.shared_line(file, name, shared, rate)
            for name, shared in zip(names, grid.shared, strict=True)
            if shared
        ]
        per_channel = [speeds.channel_rate(n, m) for n, m in zip(names, medians, strict=True)]
        warnings.insert(0, speeds.grid_line(file, per_channel, rate))
        warnings += grid.lines
        return GriddedLog(
            store=grid.store, speeds=grid.speeds, sample_rate_hz=rate,
            segments=grid.segments, warnings=warnings,
        )  # fmt: skip
    finally:
        raw.remove()


# --- 1. the file's rows ------------------------------------------------------------------


def _batches(
    p: Path, mapping: Mapping[str, str], chunk_rows: int
) -> tuple[str, Iterator[dict[str, Any]]]:
    """The time column's name and the file's batches (time and speed columns)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    file = str(p)
    columns = list(dict.fromkeys(mapping.values()))
    if formats.input_format(p) == "parquet":
        try:
            pf = pq.ParquetFile(p)
        except (pa.ArrowException, OSError):
            raise _Fallback from None
        raw = {n.strip(): n for n in pf.schema_arrow.names}
        time_column = logs._check_columns(list(raw), mapping, file)
        wanted = [time_column, *columns]

        def parquet() -> Iterator[dict[str, Any]]:
            for batch in pf.iter_batches(batch_size=chunk_rows, columns=[raw[c] for c in wanted]):
                yield {c: batch.column(raw[c]) for c in wanted}

        return time_column, parquet()
    dialect = formats.sniff_csv(p)
    time_column = logs._check_columns(dialect.names, mapping, file)
    wanted = [time_column, *columns]
    per_row = logs.csv_bytes_per_row(p)
    # pyarrow's streaming reader holds about 36 blocks decoded ahead: 1 MB blocks at most
    block = int(min(max(chunk_rows * per_row, 1 << 14), 1 << 20))
    types = logs.csv_column_types(time_column, [], None, columns)
    return time_column, logs.csv_batches(p, dialect, wanted, types, block)


def _rows(
    p: Path, mapping: Mapping[str, str], chunk_rows: int
) -> Iterator[tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]]:
    """The file's time (s) and speed columns (the axle's unit, NaN: no message) a batch
    at a time, as the whole-log reading converts them (an MDF4 log: the channels' stream,
    :func:`slipslide.io.mdf.mdf_message_batches`)."""
    columns = list(dict.fromkeys(mapping.values()))
    if formats.input_format(p) == "mdf":
        from slipslide.io.mdf import mdf_message_batches

        for t, v in mdf_message_batches(p, columns, chunk_rows):
            yield t, {c: v[:, j] for j, c in enumerate(columns)}
        return
    time_column, batches = _batches(p, mapping, chunk_rows)
    collector = logs._Collector(str(p), time_column, {}, 0)
    first = None
    for cells in batches:
        collector.add({time_column: cells[time_column]})
        kind = collector.time_kind
        held = collector.time_ns if kind == "ns" else collector.time
        t_raw = held.array().copy()
        held.size = 0
        if not t_raw.size:
            continue
        if first is None:
            first = t_raw[0]
        t = logs.seconds_from(kind, t_raw, first)
        yield (
            t,
            {
                c: logs._combined(cells[c]).to_numpy(zero_copy_only=False).astype(np.float64)
                for c in columns
            },
        )


def _read(
    p: Path,
    axles: Mapping[str, Axle],
    mapping: Mapping[str, str],
    chunk_rows: int,
    raw: ChunkStore,
) -> list[int]:
    """Read the file's rows into ``raw`` (time s as read, speeds m/s), checked as
    :func:`slipslide.io.speeds._message_stream` checks the whole columns; each channel's
    messages. :class:`_Fallback` where the whole-log reading must say what is wrong (a
    cell or time the readers refuse) or sort the rows (an MDF4 channel out of order)."""
    import pyarrow as pa

    from slipslide.io.mdf import ChannelOutOfOrder

    file = str(p)
    mdf = formats.input_format(p) == "mdf"
    if not mdf and p.stat().st_size == 0:
        raise InputError("empty file", file=file)
    names = list(axles)
    n = 0
    bad_time: tuple[int, float] | None = None
    bad: list[tuple[int, float] | None] = [None] * len(names)
    counts = [0] * len(names)
    try:
        for t, cells in _rows(p, mapping, chunk_rows):
            if bad_time is None and not np.isfinite(t).all():
                i = int(np.flatnonzero(~np.isfinite(t))[0])
                bad_time = (n + i + 1, float(t[i]))
            v = np.empty((t.size, len(names)))
            for j, name in enumerate(names):
                x = cells[mapping[name]]
                unit = axles[name].speed_unit_mps
                if bad[j] is None:
                    wrong = np.flatnonzero(np.isinf(x) | (np.abs(x) * unit > speeds.MAX_SPEED_MPS))
                    if wrong.size:
                        bad[j] = (n + int(wrong[0]) + 1, float(x[int(wrong[0])]))
                counts[j] += int(np.isfinite(x).sum())
                v[:, j] = x * unit
            raw.append(t=t, v=v)
            n += t.size
    except (InputError, pa.ArrowException, OSError, ValueError, ChannelOutOfOrder):
        raise _Fallback from None
    if n == 0 and not mdf:
        raise InputError("no data rows (header only)", file=file)
    if not mdf:  # the time is checked before the speeds (an MDF4 log's after them)
        _refuse_time(bad_time, file)
    for j, name in enumerate(names):
        found = bad[j]
        if found is not None:
            raise speeds.implausible_speed(found[1], axles[name], file, found[0], mapping[name])
        if counts[j] == 0:
            raise speeds.no_speed_value(n, file, mapping[name])
    _refuse_time(bad_time, file)
    if n < 2:
        raise InputError("needs at least two rows", file=file)
    return counts


def _refuse_time(bad_time: tuple[int, float] | None, file: str) -> None:
    if bad_time is not None:
        row, value = bad_time
        raise InputError(
            f"time is {logs._plain(value)}, not a finite number", file=file, row=row,
            field=logs.TIME,
        )  # fmt: skip


# --- 2. what needs the whole stream ------------------------------------------------------


def _merged_median(raw: ChunkStore) -> float:
    """The median of the positive steps of the time as read (every row)."""

    def source() -> Iterator[list[NDArray[np.float64]]]:
        last: float | None = None
        for a, b in raw.pieces():
            t = raw.read("t", a, b)
            steps = np.diff(t) if last is None else np.diff(t, prepend=last)
            last = float(t[-1])
            yield [steps[steps > 0]]

    ((count, values),) = selection.order_statistics(source, [selection.median_ranks])
    return selection.median(count, values)


def _channel_medians(messages: _Messages, starts: list[int]) -> list[tuple[int, float]]:
    """Each channel's messages from row index ``starts[j]`` on: how many, and the median
    of its positive steps (:func:`slipslide.io.speeds._median_step`)."""
    feeders: list[_Steps] = []

    def source() -> Iterator[list[NDArray[np.float64]]]:
        feeders[:] = [_Steps(s) for s in starts]
        for a, t, v in messages.pieces():
            out = []
            for j, feeder in enumerate(feeders):
                steps, _ = feeder.feed(a, t, v[:, j])
                out.append(steps[steps > 0])
            yield out

    found = selection.order_statistics(source, [selection.median_ranks] * len(starts))
    return [
        (f.messages, selection.median(c, vals)) for f, (c, vals) in zip(feeders, found, strict=True)
    ]


def _first_run(
    messages: _Messages, starts: list[int], medians: list[float], runs: list[int]
) -> list[int | None]:
    """Per channel, the index of the first of ``runs[j]`` regular steps in a row (None:
    no such run), its steps counted from ``starts[j]``."""
    k = len(starts)
    found: list[int | None] = [None] * k
    feeders = [_Steps(s) for s in starts]
    length = [0] * k  # regular steps in a row before this piece
    done = [0] * k  # steps before this piece
    for a, t, v in messages.pieces():
        for j in range(k):
            if found[j] is not None:
                continue
            steps, _ = feeders[j].feed(a, t, v[:, j])
            regular = steps >= speeds.NEARLY_EQUAL * medians[j]
            hit = _run_end(regular, length[j], runs[j])
            if hit is not None:
                found[j] = done[j] + hit - runs[j] + 1
            else:
                tail = np.flatnonzero(~regular)
                length[j] = (
                    regular.size - 1 - int(tail[-1]) if tail.size else length[j] + regular.size
                )
            done[j] += steps.size
        if all(f is not None for f in found):
            break
    return found


def _run_end(regular: NDArray[np.bool_], carried: int, run: int) -> int | None:
    """The first index where ``run`` True in a row end (``carried`` True before it)."""
    if not regular.size:
        return None
    i = np.arange(regular.size)
    last_false = np.maximum.accumulate(np.where(regular, -1, i))
    length = np.where(last_false >= 0, i - last_false, carried + i + 1)
    hits = np.flatnonzero(length >= run)
    return int(hits[0]) if hits.size else None


def _message_index(messages: _Messages, j: int, start: int, m: int) -> int:
    """The row index of channel ``j``'s ``m``-th message from row index ``start`` on."""
    seen = 0
    for a, _, v in messages.pieces():
        k = np.flatnonzero(np.isfinite(v[:, j])) + a
        k = k[k >= start]
        if seen + k.size > m:
            return int(k[m - seen])
        seen += k.size
    raise AssertionError("fewer messages than counted")


def _backlog(
    messages: _Messages, names: list[str], columns: list[str], counts: list[int], file: str
) -> tuple[list[int], list[float]]:
    """Per channel, as :func:`slipslide.io.speeds._backlog`: the row index its regular
    stream begins at (0: no backlog); and its median step."""
    k = len(names)
    medians = _channel_medians(messages, [0] * k)
    runs = [min(speeds.REGULAR_RUN, max(m - 1, 1)) for m, _ in medians]
    first = _first_run(messages, [0] * k, [m for _, m in medians], runs)
    starts = []
    for j in range(k):
        if counts[j] < 2:
            starts.append(0)
            continue
        if first[j] is None:
            raise speeds.no_regular_stream(names[j], runs[j], file, columns[j])
        s = int(first[j])  # type: ignore[arg-type]
        # the message that ends the first irregular step run is still part of the burst
        starts.append(0 if s == 0 else _message_index(messages, j, 0, s + 1))
    return starts, [m for _, m in medians]


def _dropped(messages: _Messages, starts: list[int], cut: int, file: str) -> str:
    """The warning for the rows before ``cut`` left without a message."""
    head: list[int] = []
    count, first, last = 0, 0, 0
    for a, _, v in messages.pieces():
        if a >= cut:
            break
        has = _kept_values(v, a, starts)
        rows = np.flatnonzero(~np.isfinite(has).any(axis=1)) + a
        rows = rows[rows < cut] + 1
        if rows.size:
            if not count:
                first = int(rows[0])
            head += rows[: 5 - len(head)].tolist()
            count += rows.size
            last = int(rows[-1])
    return speeds.backlog_warning(file, count, speeds.ranges_text(head, count, first, last))


def _kept_values(v: NDArray[np.float64], a: int, starts: list[int]) -> NDArray[np.float64]:
    """A piece's speeds (rows from index ``a``) with each channel's backlog left out."""
    if not any(s > a for s in starts):
        return v
    v = v.copy()
    for j, s in enumerate(starts):
        if s > a:
            v[: s - a, j] = np.nan
    return v


def _checked_order(
    messages: _Messages, starts: list[int], cut: int, names: list[str], file: str
) -> bool:
    """Refuse a channel's time going backwards after the start (the first channel's
    first); True where rows of different channels are out of time order (the whole-log
    reading sorts them)."""
    k = len(starts)
    feeders = [_Steps(s) for s in starts]
    back: list[tuple[int, int] | None] = [None] * k
    unordered = False
    last: float | None = None
    for a, t, v in messages.pieces():
        kept = _kept_values(v, a, starts)
        if a < cut:
            keep = np.isfinite(kept).any(axis=1) | (np.arange(a, a + t.size) >= cut)
            tk = t[keep]
        else:
            tk = t
        if tk.size:
            steps = np.diff(tk) if last is None else np.diff(tk, prepend=last)
            unordered = unordered or bool((steps < 0).any())
            last = float(tk[-1])
        for j in range(k):
            steps, later = feeders[j].feed(a, t, v[:, j])
            if back[j] is None:
                neg = np.flatnonzero(steps < 0)
                if neg.size:
                    back[j] = (_before(messages, j, int(later[neg[0]]), starts[j]),
                               int(later[neg[0]]))  # fmt: skip
    for j in range(k):
        found = back[j]
        if found is not None:
            i, jj = found
            raise speeds.backwards(
                names[j], messages.time_at(i), messages.time_at(jj), jj + 1, file
            )
    return unordered


def _before(messages: _Messages, j: int, i: int, start: int) -> int:
    """The row index of channel ``j``'s message before the one at row index ``i``."""
    b = i
    while b > start:
        a = max(start, b - 4096)
        v = messages.raw.read("v", a, b)[:, j]
        k = np.flatnonzero(np.isfinite(v))
        if k.size:
            return a + int(k[-1])
        b = a
    raise AssertionError("no message before")


def _regular(
    messages: _Messages,
    starts: list[int],
    medians: list[float],
    counts: list[int],
    names: list[str],
    columns: list[str],
    file: str,
    shortest: bool,
) -> list[float]:
    """Refuse too few messages or a burst after the start (the first channel's first,
    as :func:`slipslide.io.speeds._message_stream`); with ``shortest`` each channel's
    5th percentile of its regular steps (else none)."""
    k = len(starts)
    bursts = _bursts(messages, starts, medians)
    for j in range(k):
        if counts[j] < 2:
            raise speeds.too_few(names[j], counts[j], file, columns[j])
        found = bursts[j]
        if found is not None:
            raise speeds.burst(names[j], found[0], found[1], file, columns[j])
    if not shortest:
        return []

    def source() -> Iterator[list[NDArray[np.float64]]]:
        feeders = [_Steps(s) for s in starts]
        for a, t, v in messages.pieces():
            out = []
            for j, feeder in enumerate(feeders):
                steps, _ = feeder.feed(a, t, v[:, j])
                out.append(steps[steps >= speeds.NEARLY_EQUAL * medians[j]])
            yield out

    ranks = [lambda c: selection.percentile_ranks(c, 5)] * k
    stats = selection.order_statistics(source, ranks)
    return [selection.percentile(c, 5, vals) for c, vals in stats]


def _bursts(
    messages: _Messages, starts: list[int], medians: list[float]
) -> list[tuple[int, int] | None]:
    """Per channel the rows of its first burst (:func:`slipslide.io.speeds._refuse_burst`):
    :data:`~slipslide.io.speeds.BURST_STEPS` nearly equal steps in a row."""
    k = len(starts)
    run = speeds.BURST_STEPS
    found: list[tuple[int, int] | None] = [None] * k
    feeders = [_Steps(s) for s in starts]
    length = [0] * k
    #: the row indices of the latest messages (a burst's first is ``run`` steps back)
    recent: list[list[int]] = [[] for _ in range(k)]
    for a, t, v in messages.pieces():
        for j in range(k):
            if found[j] is not None:
                continue
            if not recent[j] and feeders[j].last_i < 0:
                first_k = np.flatnonzero(np.isfinite(v[:, j])) + a
                first_k = first_k[first_k >= starts[j]]
                if first_k.size:
                    recent[j] = [int(first_k[0])]
            steps, later = feeders[j].feed(a, t, v[:, j])
            bad = steps < speeds.NEARLY_EQUAL * medians[j]
            hit = _run_end(bad, length[j], run)
            known = np.concatenate([np.array(recent[j], np.int64), later])
            if hit is not None:
                # the burst's last message is ``later[hit]``, its first ``run`` before
                end = len(recent[j]) + hit
                found[j] = (int(known[end - run]) + 1, int(known[end]) + 1)
                continue
            tail = np.flatnonzero(~bad)
            length[j] = bad.size - 1 - int(tail[-1]) if tail.size else length[j] + bad.size
            recent[j] = known[-(run + 1) :].tolist()
    return found


# --- 3. the grid ----------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class _Gridded:
    """What :func:`_grid` made: the samples on disk, the parts, each channel's messages
    averaged with another (their count) and the gap lines."""

    store: ChunkStore
    speeds: ChunkStore
    segments: list[slice]
    shared: list[int]
    lines: list[str]


class _Writer:
    """The grid's samples as they are made, written in pieces of ``chunk_rows``."""

    def __init__(self, folder: Path, chunk_rows: int) -> None:
        self.store, self.speeds = ChunkStore(folder, "log"), ChunkStore(folder, "speeds")
        self.chunk_rows = chunk_rows
        self.held: list[tuple[NDArray, NDArray, NDArray]] = []
        self.size = 0

    def add(self, t: NDArray[np.float64], rows: NDArray[np.int64], v: NDArray) -> None:
        self.held.append((t, rows, v))
        self.size += t.size
        while self.size >= self.chunk_rows:
            self._write(self.chunk_rows)

    def close(self) -> None:
        if self.size:
            self._write(self.size)

    def _write(self, m: int) -> None:
        t, rows, v = (np.concatenate([h[i] for h in self.held]) for i in range(3))
        self.store.append(t=t[:m], rows=rows[:m], c=np.zeros((m, 0), np.int64))
        self.speeds.append(v=v[:m])
        self.held = [(t[m:], rows[m:], v[m:])] if t.size > m else []
        self.size = t.size - m


class _Parts:
    """The grid's parts as the messages come (see :func:`slipslide.io.speeds._on_grid`):
    each message's sample, the gaps said."""

    def __init__(self, rate: float, max_gap_s: float, file: str) -> None:
        self.rate, self.T, self.limit = rate, 1.0 / rate, max_gap_s + 1e-12
        self.max_gap_s, self.file = max_gap_s, file
        self.starts: list[int] = []  # the first sample of each part
        self.firsts: list[float] = []  # the time of its first message
        self.last_slot, self.last_t, self.last_row = -1, 0.0, 0
        self.short, self.longest = 0, -np.inf
        self.head: list[int] = []
        self.lines: list[str] = []

    def slots(self, tm: NDArray[np.float64], rows: NDArray[np.int64]) -> NDArray[np.int64]:
        """The samples of messages at ``tm`` (rows ``rows``), the next in order."""
        if self.starts:
            gaps = np.diff(tm, prepend=self.last_t)
            before = np.concatenate([[self.last_row], rows[:-1]])
        else:  # the first message: no gap before it
            gaps = np.concatenate([[np.nan], np.diff(tm)])
            before = np.concatenate([[0], rows[:-1]])
        short = np.flatnonzero((gaps > 2.5 * self.T) & (gaps <= self.limit))
        if short.size:
            self.short += short.size
            self.longest = max(self.longest, float(gaps[short].max()))
            self.head += before[short[: 5 - len(self.head)]].tolist()
        new = np.flatnonzero(gaps > self.limit).tolist()
        if not self.starts:
            new = [0, *new]
        slot = np.empty(tm.size, np.int64)
        bounds = [0, *new, tm.size]
        for g0, g1 in itertools.pairwise(bounds):
            if g0 == g1:
                continue
            if g0 in new:
                if self.starts:
                    self.lines.append(speeds.long_gap_line(
                        self.file, float(gaps[g0]), int(before[g0]), int(rows[g0]),
                        self.max_gap_s,
                    ))  # fmt: skip
                self.starts.append(self.last_slot + 1)
                self.firsts.append(float(tm[g0]))
            local = np.rint((tm[g0:g1] - self.firsts[-1]) * self.rate).astype(np.int64)
            slot[g0:g1] = self.starts[-1] + local
            self.last_slot = int(slot[g1 - 1])
        self.last_t, self.last_row = float(tm[-1]), int(rows[-1])
        return slot

    def times(self, a: int, b: int) -> NDArray[np.float64]:
        """The grid's times of samples ``[a, b)`` (each part's from its first message)."""
        s = np.arange(a, b)
        g = np.searchsorted(self.starts, s, side="right") - 1
        return np.asarray(self.firsts)[g] + (s - np.asarray(self.starts, np.int64)[g]) * self.T

    def gap_lines(self) -> list[str]:
        lines = []
        if self.short:
            lines.append(speeds.short_gaps_line(self.file, self.short, self.longest, self.head))
        return lines + self.lines


def _grid(
    messages: _Messages,
    starts: list[int],
    rate: float,
    max_gap_s: float,
    chunk_rows: int,
    folder: Path,
    file: str,
) -> _Gridded:
    """The messages at their nearest samples of a ``rate`` grid, split after long
    silences, as :func:`slipslide.io.speeds._on_grid` puts them: a sample's messages are
    all averaged at once (the last sample of a piece waits for the next piece's)."""
    k = len(starts)
    parts = _Parts(rate, max_gap_s, file)
    out = _Writer(folder, chunk_rows)
    shared = [0] * k
    made = 0
    held = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, k)))

    def make(slot: NDArray[np.int64], rows: NDArray[np.int64], v: NDArray, upto: int) -> None:
        """Samples ``[made, upto)``, every message of each in ``slot``, ``rows``, ``v``."""
        nonlocal made
        n = upto - made
        if n <= 0:
            return
        local = slot - made
        sample_rows = np.zeros(n, np.int64)
        if local.size:  # the first message of each sample
            first = np.flatnonzero(np.concatenate([[True], local[1:] != local[:-1]]))
            sample_rows[local[first]] = rows[first]
        z = np.full((n, k), np.nan)
        for j in range(k):
            has = np.isfinite(v[:, j])
            s = local[has]
            c = np.bincount(s, minlength=n)
            z[c > 0, j] = np.bincount(s, weights=v[has, j], minlength=n)[c > 0] / c[c > 0]
            shared[j] += int((c[c > 1] - 1).sum())
        out.add(parts.times(made, upto), sample_rows, z)
        made = upto

    for a, t, v in messages.pieces():
        v = _kept_values(v, a, starts)
        msg = np.flatnonzero(np.isfinite(v).any(axis=1))
        if not msg.size:
            continue
        rows = msg + a + 1
        slot = np.concatenate([held[0], parts.slots(t[msg], rows)])
        rows = np.concatenate([held[1], rows])
        vm = np.concatenate([held[2], v[msg]])
        tail = int(np.searchsorted(slot, slot[-1], side="left"))
        held = (slot[tail:], rows[tail:], vm[tail:])
        make(slot[:tail], rows[:tail], vm[:tail], int(slot[-1]))
    make(*held, int(held[0][-1]) + 1)
    out.close()
    size = made
    bounds = [*parts.starts, size]
    return _Gridded(
        store=out.store, speeds=out.speeds,
        segments=[slice(s0, s1) for s0, s1 in itertools.pairwise(bounds)],
        shared=shared, lines=parts.gap_lines(),
    )  # fmt: skip


class _Silence:
    """One channel's longest silence in a part, as
    :func:`slipslide.io.speeds.check_silence` measures it: from the part's first sample
    through each message to its last sample (the first longest kept)."""

    def __init__(self, start: int, t0: float) -> None:
        self.start, self.last_i, self.last_t = start, start, t0
        self.worst, self.edges, self.known = -np.inf, (start, start), 0

    def feed(self, idx: NDArray[np.int64], t: NDArray[np.float64]) -> None:
        """Samples ``idx`` (times ``t``) have a message."""
        if not idx.size:
            return
        silent = np.diff(t, prepend=self.last_t)
        w = int(np.argmax(silent))
        if float(silent[w]) > self.worst:
            self.worst = float(silent[w])
            self.edges = (self.last_i if w == 0 else int(idx[w - 1]), int(idx[w]))
        self.last_i, self.last_t = int(idx[-1]), float(t[-1])
        self.known += idx.size

    def problem(
        self, last: int, t_last: float, max_gap_s: float
    ) -> tuple[str, int, int, float] | None:
        """The part ends at sample ``last`` (time ``t_last``): what is wrong (``"none"``:
        no message; ``"silent"``: silent too long), between which samples, how long."""
        if self.known == 0:
            return ("none", self.start, last, 0.0)
        if t_last - self.last_t > self.worst:
            self.worst, self.edges = t_last - self.last_t, (self.last_i, last)
        if self.worst > max_gap_s + 1e-12:
            return ("silent", *self.edges, self.worst)
        return None


def _check_silences(
    grid: _Gridded, names: list[str], columns: list[str], max_gap_s: float, file: str
) -> None:
    """Refuse a channel silent longer than ``max_gap_s`` in a part (the first channel's
    first part first), as :func:`slipslide.io.speeds.check_silence` over the grid."""
    k = len(names)
    failed: list[tuple[str, int, int, float] | None] = [None] * k
    for seg in grid.segments:
        t0 = float(grid.store.read("t", seg.start, seg.start + 1)[0])
        watch = [_Silence(seg.start, t0) for _ in range(k)]
        t_last = t0
        for a, b in grid.store.pieces():
            a, b = max(a, seg.start), min(b, seg.stop)
            if a >= b:
                continue
            t = grid.store.read("t", a, b)
            v = grid.speeds.read("v", a, b)
            for j in range(k):
                idx = np.flatnonzero(np.isfinite(v[:, j]))
                watch[j].feed(idx + a, t[idx])
            t_last = float(t[-1])
        for j in range(k):
            if failed[j] is None:
                failed[j] = watch[j].problem(seg.stop - 1, t_last, max_gap_s)
    for j in range(k):
        found = failed[j]
        if found is None:
            continue
        what, a, b, worst = found
        if what == "none":
            raise speeds.no_message(
                names[j], row_at(grid.store, a), row_at(grid.store, b), file, columns[j]
            )
        raise speeds.too_silent(
            names[j], worst, row_at(grid.store, a), row_at(grid.store, b), max_gap_s, file,
            columns[j],
        )  # fmt: skip
