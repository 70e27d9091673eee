"""Reading logger files: a time column plus one raw counter column per axle.

Formats (:mod:`slipslide.io.formats`): CSV (UTF-8 with or without a byte-order mark;
``,``, ``;`` or tab delimiters; quoted names, spaces around names), gzip'd CSV, Parquet
and ASAM MDF4 (:mod:`slipslide.io.mdf`). Time is a ``time_s`` column in seconds, or a
``time`` column holding ISO-8601 timestamps or epoch numbers (s, ms, us or ns, told
apart by their size), converted to seconds from the first row. Counters are whole
numbers, also when written as integral floats (``2.0``). An axle's column is named as
the axle unless the axles file maps it (``column = "AX1_CNT"``).

CSV is read in blocks with pyarrow's streaming reader into preallocated arrays, so the
memory held is the columns read (8 bytes a value), not the text; when pyarrow refuses
a block, a slow line-by-line scan finds the exact row and field to name in the error.

After reading, the time column is checked and repaired where that is safe:

* ``time_s`` in milliseconds (a median step of 1 s or more, 10 Hz to 100 kHz once read
  as milliseconds; or exactly 1000x the axles file's rate) is read as milliseconds, with
  a warning;
* exact duplicate rows are dropped (warning);
* timestamp jitter is accepted: each step counts as the whole number of sample periods
  nearest to it (at least one), or one fewer where the grid that follows the rows says so
  (:func:`slipslide.counter.step_periods`); the output keeps the logged times;
* gaps up to ``max_gap_s`` are bridged by filling the missing samples, each counter at
  one acceleration from its speed into the gap to its step across it
  (:func:`slipslide.counter.gap_fill`; warning); the distance after the gap is exact
  because the counter is cumulative;
* a longer gap, or a counter reset or jump (a step no wheel can make that is not a
  one-sample spike), splits the log into :attr:`Log.segments` (warning naming the rows);
  :func:`slipslide.segments.compensate_segments` runs each and carries the distance
  over.

and refused otherwise (empty, header only, missing or duplicated columns, empty, NaN or
non-numeric cells, time going backwards, a repeated time with other counts, counter
values outside the counter's range, a sample rate more than 1 % away from the axles
file's). Rows are counted from 1 after the header (empty lines not counted).
"""

from __future__ import annotations

import bisect
import csv
import itertools
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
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
    max_step_pulses,
    spike_returns,
    step_periods,
)
from slipslide.errors import InputError
from slipslide.io import formats
from slipslide.io.arrow import to_numpy
from slipslide.vehicle import MAX_SPECIFIC_FORCE_MPS2

TIME = "time_s"
#: A column of ISO-8601 timestamps or epoch numbers, used when there is no ``time_s``.
TIMESTAMP = "time"

#: Relative difference between the axles file's rate and the log's that is refused.
RATE_TOLERANCE = 0.01
#: Bytes pyarrow's CSV reader parses at a time.
_BLOCK_BYTES = 4 << 20
#: Largest integer a float64 holds exactly.
_EXACT_FLOAT = 2**53


@dataclass(frozen=True, kw_only=True)
class Log:
    """A logger file, checked, with its samples one sample period apart.

    Attributes
    ----------
    time_s : ndarray
        The logged time of every sample, s (a filled sample of a bridged gap: its time
        spaced evenly between its neighbours). Not a regular grid when the log jitters.
    counters : dict of str to ndarray of int64
        Raw counter values per counter axle, by axle name (bridged gaps filled).
    rows : ndarray of int64
        For each sample the data row it came from (1-based), or 0 for a filled sample.
    sample_rate_hz : float
        The axles file's rate, or the one measured from the times (periods over span).
    segments : list of slice
        Runs of samples to compensate separately: the log is split after each gap
        longer than ``max_gap_s`` and at each counter reset or jump.
    breaks : list of str
        Why each segment after the first starts: ``"gap"`` or ``"reset"``.
    warnings : list of str
        What was repaired or split, one line each.
    speeds : dict of str to ndarray of float64
        The speed of each speed channel (:mod:`slipslide.io.speeds`), m/s, per sample;
        NaN where the channel had no message.
    """

    time_s: NDArray[np.float64]
    counters: dict[str, NDArray[np.int64]]
    rows: NDArray[np.int64]
    sample_rate_hz: float
    segments: list[slice] = field(default_factory=list)
    breaks: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    speeds: dict[str, NDArray[np.float64]] = field(default_factory=dict)

    def row_of(self, index: int) -> int | None:
        """The data row of sample ``index`` (the next real row for a filled one)."""
        if not 0 <= index < self.rows.size:
            return None
        later = self.rows[index:]
        real = later[later > 0]
        return int(real[0]) if real.size else None


#: A bridged gap longer than this (s) gets the warning's second half: inside it the
#: train's acceleration is not seen
LONG_BRIDGE_S = 1.0


def dither_warning(file: str | Path, name: str, count: int, first_rows: Sequence[int]) -> str:
    """The warning for ``count`` held dither samples of axle ``name``, both paths' words."""
    return (
        f"{file}: axle '{name}': {count} sample(s) 1-{DITHER_PULSES} pulses below the count "
        f"before them ({'row' if count == 1 else 'rows'} {_list(first_rows, total=count)}; "
        "a wheel rocking at a pulse edge) held at that count"
    )


def duplicated_rows_warning(file: str | Path, count: int, first_rows: Sequence[int]) -> str:
    """The warning for ``count`` exact duplicate rows dropped (the first five of their data
    rows ``first_rows``), both paths' words."""
    listed = _list(first_rows, total=count)
    return f"{file}: dropped {count} duplicated row(s) ({'row' if count == 1 else 'rows'} {listed})"


def bridged_gaps_warning(file: str | Path, gaps: int, missing: int, longest_s: float) -> str:
    """The warning for ``gaps`` gaps in time bridged by filling
    (:func:`slipslide.counter.gap_fill`; ``missing`` samples filled, the longest
    ``longest_s`` seconds), both paths' words."""
    line = (
        f"{file}: {gaps} gap(s) in time ({missing} missing sample(s), longest "
        f"{longest_s:.6g} s) bridged by filling each counter at one acceleration from its "
        "speed into the gap to its step across it"
    )
    if longest_s > LONG_BRIDGE_S:
        line += (
            ": inside a bridged gap the speed and the distance are that guess (the fused "
            "bounds widen there by what the vehicle's acceleration limits allow: 1 m/s^2 "
            "gives +/-450 m at a minute's gap's middle); "
            "a max_gap_s below the gap splits the log there instead"
        )
    return line


# --- reading columns ------------------------------------------------------------------


class _Buffer:
    """A growing 1-D array filled batch by batch (capacity from an estimate, x1.5 if short)."""

    def __init__(self, dtype: Any, capacity: int) -> None:
        self.data = np.empty(max(capacity, 1024), dtype)
        self.size = 0

    def append(self, values: NDArray) -> None:
        end = self.size + values.size
        if end > self.data.size:
            grown = np.empty(max(end, int(self.data.size * 1.5)), self.data.dtype)
            grown[: self.size] = self.data[: self.size]
            self.data = grown
        self.data[self.size : end] = values
        self.size = end

    def array(self) -> NDArray:
        return self.data[: self.size]


class _Collector:
    """Converts and checks column batches from any reader; rows counted across batches."""

    def __init__(
        self, file: str, time_column: str, counters: Mapping[str, str], rows_hint: int
    ) -> None:
        self.file = file
        self.time_column = time_column
        self.counters = dict(counters)  # axle name -> column name
        self.rows = 0
        self.time_kind = ""  # "s" (time_s), "epoch" or "ns" (timestamps)
        self.time = _Buffer(np.float64, rows_hint)
        self.time_ns = _Buffer(np.int64, 0)
        self.values = {name: _Buffer(np.int64, rows_hint) for name in counters}

    def add(self, columns: Mapping[str, Any]) -> None:
        n = len(columns[self.time_column])
        self._add_time(columns[self.time_column])
        for name, column in self.counters.items():
            self.values[name].append(self._counter(columns[column], column))
        self.rows += n

    # time

    def _null(self, array: Any, column: str) -> None:
        if array.null_count:
            mask = to_numpy(array.is_null())
            row = self.rows + int(np.flatnonzero(mask)[0]) + 1
            raise InputError("empty cell", file=self.file, row=row, field=column)

    def _add_time(self, array: Any) -> None:
        import pyarrow as pa

        column = self.time_column
        array = _combined(array)
        self._null(array, column)
        kind = array.type
        if column == TIME:
            if not (pa.types.is_floating(kind) or pa.types.is_integer(kind)):
                raise InputError(f"must be numbers, found {kind}", file=self.file, field=column)
            self.time_kind = "s"
            self.time.append(to_numpy(array).astype(np.float64))
            return
        import pyarrow.compute as pc  # only for timestamps and text (0.1-0.4 s to import)

        if pa.types.is_timestamp(kind):
            ns = pc.cast(array, pa.timestamp("ns", tz=kind.tz)).cast(pa.int64())
            self._append_ns(to_numpy(ns))
            return
        if pa.types.is_floating(kind) or pa.types.is_integer(kind):
            self._append_epoch(to_numpy(array).astype(np.float64))
            return
        if not pa.types.is_string(kind) and not pa.types.is_large_string(kind):
            raise InputError(
                f"must be timestamps or numbers, found {kind}", file=self.file, field=column
            )
        text = pc.utf8_trim_whitespace(array)
        if self.time_kind in ("", "epoch"):
            try:
                numbers = pc.cast(pc.replace_substring(text, ",", "."), pa.float64())
            except pa.ArrowInvalid:
                if self.time_kind == "epoch":
                    raise self._bad_time(text, _is_number) from None
            else:
                self._append_epoch(to_numpy(numbers))
                return
        for zone in ("UTC", None):
            try:
                stamps = pc.cast(text, pa.timestamp("ns", tz=zone))
            except pa.ArrowInvalid:
                continue
            self._append_ns(to_numpy(stamps.cast(pa.int64())))
            return
        raise self._bad_time(text, _is_timestamp)

    def _append_epoch(self, values: NDArray[np.float64]) -> None:
        if self.time_kind not in ("", "epoch"):
            raise self._mixed()
        self.time_kind = "epoch"
        self.time.append(values)

    def _append_ns(self, values: NDArray[np.int64]) -> None:
        if self.time_kind not in ("", "ns"):
            raise self._mixed()
        self.time_kind = "ns"
        self.time_ns.append(values)

    def _mixed(self) -> InputError:
        return InputError(
            "mixes timestamps and plain numbers", file=self.file, row=self.rows + 1, field="time"
        )

    def _bad_time(self, text: Any, ok: Any) -> InputError:
        for j, cell in enumerate(text.to_pylist()):
            if not ok(cell):
                return InputError(
                    f"{cell[:40]!r} is not an ISO-8601 timestamp or an epoch number",
                    file=self.file,
                    row=self.rows + j + 1,
                    field=self.time_column,
                )
        return InputError(
            "mixes timestamps with and without a time zone", file=self.file, field="time"
        )

    def seconds(self) -> NDArray[np.float64]:
        """Time of every row, s (``time_s`` as logged; timestamps from the first row)."""
        t = self.time_ns.array() if self.time_kind == "ns" else self.time.array()
        return seconds_from(self.time_kind, t, t[0]) if t.size else t.astype(np.float64)

    # counters

    def _counter(self, array: Any, column: str) -> NDArray[np.int64]:
        import pyarrow as pa

        array = _combined(array)
        self._null(array, column)
        kind = array.type
        if pa.types.is_unsigned_integer(kind):
            values = to_numpy(array)
            big = np.flatnonzero(values > np.iinfo(np.int64).max)
            if big.size:
                i = int(big[0])
                raise InputError(
                    f"counter value {int(values[i])} is above the counter's range "
                    "(at most 63 bits)",
                    file=self.file,
                    row=self.rows + i + 1,
                    field=column,
                )
            return values.astype(np.int64)
        if pa.types.is_integer(kind):
            return to_numpy(array).astype(np.int64, copy=False)
        if pa.types.is_floating(kind):
            values = to_numpy(array).astype(np.float64, copy=False)
            bad = np.flatnonzero(
                ~np.isfinite(values)
                | (values != np.round(values))
                | (np.abs(values) >= _EXACT_FLOAT)
            )
            if bad.size:
                i = int(bad[0])
                v = float(values[i])
                if math.isinf(v):
                    what = "a number beyond any counter's range"
                elif math.isfinite(v) and v == round(v):
                    what = f"{_plain(v)} is too large to be an exact counter value"
                else:
                    what = f"{_plain(v)} is not a whole number (raw counter value)"
                raise InputError(what, file=self.file, row=self.rows + i + 1, field=column)
            return values.astype(np.int64)
        raise InputError(
            f"must be whole numbers (raw counter values), found {kind}",
            file=self.file,
            field=column,
        )


def _combined(array: Any) -> Any:
    import pyarrow as pa

    if isinstance(array, pa.ChunkedArray):
        return array.combine_chunks()
    return array


def seconds_from(kind: str, t: NDArray, first: Any) -> NDArray[np.float64]:
    """Seconds from the file's first row of the time values ``t`` (a batch of them, or
    all) whose first value is ``first``: ``time_s`` as logged; nanosecond timestamps;
    epoch numbers in s, ms, us or ns by their size (``kind``: :attr:`_Collector.time_kind`)."""
    if kind == "ns":
        return (t - first).astype(np.float64) / 1e9
    if kind == "epoch":
        f = abs(float(first))
        scale = 1e-9 if f > 1e17 else 1e-6 if f > 1e14 else 1e-3 if f > 1e11 else 1
        return (t - first) * scale
    return t.astype(np.float64, copy=False)


def _plain(value: float) -> str:
    """A number as a user writes it (``nan``, ``2.5``, ``1e+20``), never ``np.float64(...)``."""
    value = float(value)
    if math.isnan(value):
        return "NaN"
    return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")


def _is_number(cell: str | None) -> bool:
    try:
        float((cell or "").replace(",", "."))
    except ValueError:
        return False
    return True


def _is_timestamp(cell: str | None) -> bool:
    try:
        np.datetime64((cell or "").rstrip("Z"))
    except ValueError:
        return False
    return True


def time_field(path: str | Path) -> str:
    """The name of a log's time column as its header has it (``time_s``, or ``time`` for
    timestamps), for a message about the times; ``time_s`` where it cannot be read."""
    try:
        p = Path(path)
        kind = formats.input_format(p)
        if kind == "parquet":
            import pyarrow.parquet as pq

            names = [n.strip() for n in pq.read_schema(p).names]
        elif kind == "mdf":
            return TIME
        else:
            names = formats.sniff_csv(p).names
        return _time_column(names, str(p))
    except Exception:  # the message it serves is about something else; keep it
        return TIME


def _time_column(names: list[str], file: str) -> str:
    if TIME in names:
        return TIME
    if TIMESTAMP in names:
        return TIMESTAMP
    raise InputError(
        f"no '{TIME}' column (nor a '{TIMESTAMP}' column of timestamps; columns: "
        f"{', '.join(names)})",
        file=file,
    )


def _check_columns(names: list[str], counters: Mapping[str, str], file: str) -> str:
    """The time column's name; refuses missing and duplicated columns."""
    time_column = _time_column(names, file)
    # duplicates first: a header that names one axle's column twice has usually lost
    # another's (a copy and paste), and that is the mistake to show
    for column in [time_column, *counters.values()]:
        where = [j + 1 for j, n in enumerate(names) if n == column]
        if len(where) > 1:
            raise InputError(
                f"{len(where)} columns have this name (columns {_list(where)}): which one "
                "is meant is ambiguous; rename the others",
                file=file,
                field=column,
            )
    for name, column in counters.items():
        if column not in names:
            what = f"axle '{name}'" + (f" (column '{column}')" if column != name else "")
            raise InputError(
                f"no column for {what} (columns: {', '.join(names)})", file=file, field=column
            )
    return time_column


def _rows_hint(path: Path, bytes_per_row: float) -> int:
    size = path.stat().st_size
    if formats.input_format(path) == "csv.gz":
        size *= 4
    return int(size / max(bytes_per_row, 1.0) * 1.05) + 16


def csv_column_types(
    time_column: str, counters: Iterable[str], counter_type: Any, extra: Iterable[str] = ()
) -> dict[str, Any]:
    """pyarrow column types of a CSV log: counters as ``counter_type``, a ``time_s``
    column as floats (any other time column as text, parsed later), ``extra`` as floats."""
    import pyarrow as pa

    types = dict.fromkeys(counters, counter_type)
    types[time_column] = pa.float64() if time_column == TIME else pa.string()
    types.update(dict.fromkeys(extra, pa.float64()))
    return types


def csv_bytes_per_row(path: Path) -> float:
    """The mean length of a data row in the first 64 KiB after the header."""
    with formats.open_binary(path) as fh:
        line = fh.readline(formats.CELL_LIMIT * 8)
        sample = fh.read(1 << 16)
    return len(sample) / max(sample.count(b"\n"), 1) if sample else float(len(line) or 64)


def csv_batches(
    path: Path,
    dialect: formats.Dialect,
    wanted: list[str],
    types: Mapping[str, Any],
    block_size: int,
    *,
    whole: bool = False,
) -> Iterator[dict[str, Any]]:
    """The ``wanted`` columns of a CSV log, batch by batch, as pyarrow's streaming reader
    parses them with ``types``; ``whole``: as its table reader does, the whole file at
    once, then its batches (the same values; parsed on every core, where the streaming
    reader uses one: 0.31 s against 0.17-0.20 s for the benchmark's 2.16 M rows on two).
    A cell pyarrow refuses raises ``pyarrow.ArrowInvalid`` (the caller re-reads with
    other types or locates the row); a read error is an InputError naming the file."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    # unique names for pyarrow: unwanted columns may repeat or be blank
    pa_names = [n if n in wanted else f"\x00{j}" for j, n in enumerate(dialect.names)]
    options: dict[str, Any] = {
        "read_options": pacsv.ReadOptions(
            column_names=pa_names, skip_rows=1, block_size=block_size
        ),
        "parse_options": pacsv.ParseOptions(delimiter=dialect.delimiter),
        "convert_options": pacsv.ConvertOptions(
            column_types=dict(types),
            include_columns=wanted,
            null_values=[""],
            strings_can_be_null=True,
            decimal_point="," if dialect.decimal_comma else ".",
        ),
    }
    try:
        with pa.input_stream(str(path), compression="detect") as stream:
            if whole:
                batches: Any = pacsv.read_csv(stream, **options).to_batches()
            else:
                batches = pacsv.open_csv(stream, **options)
            for batch in batches:
                yield {c: batch.column(c) for c in wanted}
    except OSError as exc:
        raise InputError(f"cannot read: {exc}", file=str(path)) from None


def _read_csv(path: Path, counters: Mapping[str, str]) -> _Collector:
    import pyarrow as pa

    file = str(path)
    dialect = formats.sniff_csv(path)
    time_column = _check_columns(dialect.names, counters, file)
    wanted = [time_column, *dict.fromkeys(counters.values())]
    hint = _rows_hint(path, csv_bytes_per_row(path))
    error: Exception | None = None
    for counter_type in (pa.int64(), pa.float64()):
        types = csv_column_types(time_column, counters.values(), counter_type)
        collector = _Collector(file, time_column, counters, hint)
        try:
            for columns in csv_batches(path, dialect, wanted, types, _BLOCK_BYTES, whole=True):
                collector.add(columns)
        except pa.ArrowInvalid as exc:
            error = exc
            continue
        return collector
    raise _locate_csv_problem(path, dialect, time_column, counters, error)


def gap_break_warning(
    file: str,
    dt: float,
    rows: tuple[int, int],
    max_gap_s: float,
    crossing: list[tuple[str, int]] | None = None,
) -> str:
    """The warning for a gap in time the log is split at (both paths' words): longer than
    ``max_gap_s``, or (``crossing``: the axles and their steps across it) a short one whose
    counter step no wheel can turn in it, a reset or jump inside the gap."""
    where = f"{file}: gap of {dt:.6g} s between rows {rows[0]} and {rows[1]}"
    if crossing:
        what = ", ".join(f"'{n}' steps {k} pulses" for n, k in crossing)
        why = (
            f" (within max_gap_s = {max_gap_s:g} s, but across it {what}, more than a wheel "
            "turns in that time: a counter reset or jump inside the gap)"
        )
    else:
        why = f" is longer than max_gap_s = {max_gap_s:g} s"
    return (
        f"{where}{why}: the log is split there and each part compensated; the distance "
        "carries over the gap"
    )


def implausible_crossings(
    steps: NDArray[np.int64], periods: NDArray[np.int64], names: list[str],
    axles: dict[str, Axle], rate: float, max_speed_mps: float,
) -> dict[int, list[tuple[str, int]]]:  # fmt: skip
    """For short gaps ``g`` (``steps`` (gaps, axles): each counter's step across them,
    modulo its range; ``periods``: their sample periods), the axles whose step no wheel
    can turn in that time at ``max_speed_mps`` (``ceil(v_max m T / c) + 1`` pulses), by
    the gap's position in ``steps``. Filling such a gap would hand every filled sample a
    step no wheel can make, and split the log at each (a reset inside the gap)."""
    out: dict[int, list[tuple[str, int]]] = {}
    for j, name in enumerate(names):
        axle = axles[name]
        # (a step one sample could make is plausible over any gap: only the others tested)
        over = np.flatnonzero(steps[:, j] > max_step_pulses(axle, rate, max_speed_mps))
        for g in over.tolist():
            m = int(periods[g])
            if int(steps[g, j]) > max_step_pulses(axle, rate / m, max_speed_mps):
                out.setdefault(g, []).append((name, int(steps[g, j])))
    return out


def bits_hint(
    file: str, name: str, axle: Axle, pairs: list[tuple[int, int]], limit: int
) -> str | None:
    """A hint when an axle's resets all look like wraps of a narrower counter than its
    ``counter_bits``: each ``(before, after)`` value pair steps plausibly (at most
    ``limit`` pulses) modulo the same power of two ``2^b`` below the declared modulus (a
    logger that wraps at 15 bits while the axles file says 16). At least two resets."""
    if len(pairs) < 2:
        return None
    widths = {int(before).bit_length() for before, _ in pairs}
    if len(widths) != 1:
        return None
    b = widths.pop()
    m = 1 << b
    if m >= axle.counter_modulus or any(
        not 0 < (after - before) % m <= limit for before, after in pairs
    ):
        return None
    return (
        f"{file}: axle '{name}' resets {len(pairs)} times, each where a {b}-bit counter "
        f"wraps (just below {m} to just above 0): is its counter_bits {b}, not "
        f"{axle.counter_bits}?"
    )


def reset_warning(file: str, row: int, names: list[str], steps: list[int]) -> str:
    """The warning for a counter reset or jump of ``names`` at ``row`` (their steps)."""
    what = ", ".join(f"'{n}' (a step of {k} pulses)" for n, k in zip(names, steps, strict=True))
    return (
        f"{file}: counter reset or jump at row {row} of "
        f"{'axles' if len(names) > 1 else 'axle'} {what}, a step no wheel can make: the "
        "log is split there and each part compensated; the distance carries over (an "
        "axle that reset loses that one step; the fused train distance takes it from "
        "the other axles, or from the speed when every axle reset)"
    )


def check_counts_up(
    read: Callable[[int, int], NDArray[np.int64]],
    i: int,
    stop: int,
    axle: Axle,
    limit: int,
    where: tuple[str, str, int | None],
) -> None:
    """Refuse a counter that counts down into sample ``i`` (a reversing train).

    The rule that tells a reversal from a reset: the count goes down into ``i`` by a
    step a wheel can make (1..``limit`` pulses below the sample before) and its next
    change before ``stop`` (the end of the part) goes down again. A reset (or a wrap
    at power-up) is one step down followed by counting up, and is split and warned by
    the caller. ``read(a, b)`` gives the counter over samples ``[a, b)`` (its dither
    held); ``where`` is the file, the axle's column and the data row where the descent
    into ``i`` began (:func:`began_at`: the held dither before ``i`` hides it), which the
    error names.
    """
    mask = axle.counter_modulus - 1
    before, value = (int(v) for v in read(i - 1, i + 1))
    if not 0 < (before - value) & mask <= limit:
        return
    a = i + 1
    while a < stop:
        block = read(a, min(a + 4096, stop))
        changed = np.flatnonzero(block != value)
        if changed.size:
            if 0 < (value - int(block[changed[0]])) & mask <= limit:
                file, column, row = where
                raise InputError(
                    f"the counter counts down from this row on (from {before} to {value}, "
                    f"then {int(block[changed[0]])}): counters must count up (a reversing "
                    "train is supported on speed channels only, README: Speed channels)",
                    file=file,
                    row=row,
                    field=column,
                )
            return
        a += block.size


def began_at(rows: dict[int, int], row: int | None) -> int | None:
    """The data row where the descent into data row ``row`` began: ``rows`` maps the
    row after a run of held dither to that run's first (:func:`slipslide.counter.descents`,
    both readers); ``row`` itself when no dither was held before it."""
    return row if row is None else rows.get(row, row)


def check_counters_fit(
    axles: Mapping[str, Axle],
    columns: Mapping[str, str],
    sample_rate_hz: float,
    max_speed_mps: float,
    file: str,
) -> None:
    """Refuse, naming the axle and its column, a counter that may wrap between samples
    at this rate (:func:`slipslide.counter.check_counter_width`)."""
    from slipslide.counter import check_counter_width

    for name, axle in axles.items():
        try:
            check_counter_width(axle, sample_rate_hz, max_speed_mps)
        except InputError as exc:
            raise InputError(exc.message, file=file, field=columns[name]) from None


def check_times_are_finite(t: NDArray[np.float64], file: str, offset: int = 0) -> None:
    """A time that is not a finite number is an error naming its row (``offset`` rows
    precede ``t`` in the file's data)."""
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"time is {_plain(t[i])}, not a finite number",
            file=file,
            row=offset + i + 1,
            field=TIME,
        )


def check_counter_range(
    values: NDArray[np.int64], axle: Axle, file: str, column: str, offset: int = 0
) -> None:
    """A counter value outside ``0..modulus-1`` is an error naming its row and column."""
    out = np.flatnonzero((values < 0) | (values > axle.counter_modulus - 1))
    if out.size:
        i = int(out[0])
        what = (
            "negative counter value" if values[i] < 0 else "counter value above the counter's range"
        )
        raise InputError(
            f"{what} {int(values[i])} (a {axle.counter_bits}-bit counter holds "
            f"0..{axle.counter_modulus - 1})",
            file=file,
            row=offset + i + 1,
            field=column,
        )


def check_time_goes_forward(
    t: NDArray[np.float64], dt: NDArray[np.float64], file: str, offset: int = 0
) -> None:
    """A time step below zero (``dt = diff(t)``) is an error naming the later row."""
    back = np.flatnonzero(dt < 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputError(
            f"time goes backwards ({_plain(t[i - 1])} then {_plain(t[i])})",
            file=file,
            row=offset + i + 1,
            field=TIME,
        )


def _locate_csv_problem(
    path: Path,
    dialect: formats.Dialect,
    time_column: str,
    counters: Mapping[str, str],
    error: Exception | None,
) -> InputError:
    """Scan a CSV file line by line to name the row and field pyarrow refused."""
    file = str(path)
    index = {name: j for j, name in reversed(list(enumerate(dialect.names)))}
    checks = [(TIME, index[TIME])] if time_column == TIME else []
    checks += [(c, index[c]) for c in dict.fromkeys(counters.values())]
    width = len(dialect.names)
    with formats.text_lines(path) as fh:
        reader = csv.reader(fh, delimiter=dialect.delimiter)
        row = 0
        try:
            next(reader, None)
            for fields in reader:
                if not fields:
                    continue  # an empty line: pyarrow skips it too
                row += 1
                if len(fields) == 1 and not fields[0].strip():
                    return InputError(
                        "a line of only spaces where a data row should be", file=file, row=row
                    )
                if len(fields) != width:
                    return InputError(
                        f"{len(fields)} fields where the header has {width}", file=file, row=row
                    )
                for column, j in checks:
                    problem = _cell_problem(fields[j].strip(), column == TIME, dialect)
                    if problem:
                        return InputError(problem, file=file, row=row, field=column)
        except csv.Error as exc:
            return InputError(
                f"unreadable line: a cell is longer than {formats.CELL_LIMIT // 1024} KiB, "
                f"or a quote is not closed ({exc})",
                file=file,
                row=row + 1,
            )
    reason = str(error).splitlines()[0] if error is not None else "unknown"
    return InputError(f"the CSV reader refused the file: {reason}", file=file)


def _cell_problem(cell: str, is_time: bool, dialect: formats.Dialect) -> str:
    if cell == "":
        return "empty cell"
    if "\ufffd" in cell:  # (the lines are read as UTF-8, a byte it cannot read replaced)
        return "a byte in the cell is not text (binary data?)"
    text = cell.replace(",", ".") if dialect.decimal_comma else cell
    if is_time:
        try:
            float(text)
        except ValueError:
            return f"{cell[:40]!r} is not a number"
        return ""
    try:
        value = int(text)
    except ValueError:
        pass
    else:
        if not -(2**63) <= value < 2**63:
            return f"counter value {cell[:40]} does not fit in 64 bits"
        return ""
    try:
        number = float(text)
    except ValueError:
        return f"{cell[:40]!r} is not a whole number (raw counter value)"
    if not math.isfinite(number) or number != round(number):
        return f"{_plain(number)} is not a whole number (raw counter value)"
    return ""


def _read_parquet(path: Path, counters: Mapping[str, str]) -> _Collector:
    import pyarrow as pa
    import pyarrow.parquet as pq

    file = str(path)
    try:
        pf = pq.ParquetFile(path)
    except (pa.ArrowException, OSError) as exc:
        raise InputError(f"not a readable Parquet file: {exc}", file=file) from None
    names = [n.strip() for n in pf.schema_arrow.names]
    time_column = _check_columns(names, counters, file)
    raw = {n.strip(): n for n in pf.schema_arrow.names}
    wanted = [time_column, *dict.fromkeys(counters.values())]
    collector = _Collector(file, time_column, counters, pf.metadata.num_rows)
    try:
        for batch in pf.iter_batches(batch_size=1 << 20, columns=[raw[c] for c in wanted]):
            collector.add({c: batch.column(raw[c]) for c in wanted})
    except (pa.ArrowException, OSError) as exc:
        raise InputError(f"not a readable Parquet file: {exc}", file=file) from None
    return collector


def _read_mdf(path: Path, counters: Mapping[str, str]) -> _Collector:
    import pyarrow as pa

    from slipslide.io.mdf import read_mdf_channels

    time_s, channels = read_mdf_channels(path, list(dict.fromkeys(counters.values())))
    collector = _Collector(str(path), TIME, counters, time_s.size)
    collector.add({TIME: pa.array(time_s), **{c: pa.array(v) for c, v in channels.items()}})
    return collector


def read_columns(
    path: str | Path, counters: Mapping[str, str]
) -> tuple[NDArray[np.float64], dict[str, NDArray[np.int64]]]:
    """Time (s) and the raw counters (by axle name) of a log, unchecked beyond types.

    ``counters`` maps each axle name to its column (or MDF channel) name.
    """
    p = formats.check_regular_file(path, "log file")
    if p.stat().st_size == 0:
        raise InputError("empty file", file=str(path))
    kind = formats.input_format(p)
    if kind == "parquet":
        collector = _read_parquet(p, counters)
    elif kind == "mdf":
        collector = _read_mdf(p, counters)
    else:
        collector = _read_csv(p, counters)
    if collector.rows == 0:
        raise InputError("no data rows (header only)", file=str(path))
    return collector.seconds(), {n: b.array() for n, b in collector.values.items()}


# --- checking the times and counters ----------------------------------------------------


def read_log(
    path: str | Path,
    axles: dict[str, Axle],
    *,
    columns: Mapping[str, str] | None = None,
    sample_rate_hz: float | None = None,
    max_gap_s: float = 1.0,
    max_speed_mps: float = 70.0,
    bytes_per_sample: float | None = None,
) -> Log:
    """Read, check and regularise a logger file of counters (speed channels, and logs
    that mix them with counters: :func:`slipslide.io.speeds.read_log`).

    Parameters
    ----------
    path : str or Path
        CSV (``.csv``, any other name), gzip'd CSV (``.gz``), Parquet (``.parquet``) or
        MDF4 (``.mf4``, ``.mdf``; needs ``slipslide[mdf]``).
    axles : dict of str to Axle
        The axles to read, by name.
    columns : mapping of str to str, optional
        Column (or MDF channel) of each axle, when not named as the axle.
    sample_rate_hz : float, optional
        The axles file's rate: refused when the log's times say otherwise by more than
        1 %. Measured from the times when omitted.
    max_gap_s : float
        Longest gap bridged by interpolation, s; a longer one splits the log.
    max_speed_mps : float
        Fastest plausible wheel speed, m/s: a larger counter step is a reset or a jump.
    bytes_per_sample : float, optional
        Memory the caller will need per sample (all axles) beyond reading; the run is
        refused up front when the file's rows would not fit (:mod:`slipslide.io.memory`).

    Raises
    ------
    InputError
        On anything that cannot be processed safely.
    """
    from slipslide.io.memory import check_memory

    for name, axle in axles.items():
        if axle.is_speed:
            raise InputError(
                "is a speed channel: read the log with slipslide.io.speeds.read_log",
                field=name,
            )
    p = formats.check_regular_file(path, "log file")
    check_memory(p, len(axles), bytes_per_sample)
    file = str(p)
    mapping = {name: (columns or {}).get(name, name) for name in axles}
    t, data = read_columns(p, mapping)
    names = list(axles)
    warnings: list[str] = []
    check_times_are_finite(t, file)
    began: dict[str, dict[int, int]] = {}  # per axle: rows where a drop dither hid began
    for name, axle in axles.items():
        check_counter_range(data[name], axle, file, mapping[name])
        data[name], held = hold_dither(data[name])
        found, _ = descents(data[name], held)
        began[name] = {k + 1: s + 1 for k, s in found.items()}  # (data rows)
        if held.size:
            warnings.append(dither_warning(file, name, held.size, (held[:5] + 1).tolist()))
    n = t.size
    rows = np.arange(1, n + 1, dtype=np.int64)
    dt = np.diff(t)
    check_time_goes_forward(t, dt, file)
    same = np.flatnonzero(dt == 0)
    if same.size:
        identical = np.ones(same.size, dtype=bool)
        for name in names:
            identical &= data[name][same] == data[name][same + 1]
        if not identical.all():
            i = int(same[~identical][0]) + 1
            raise InputError(
                f"time {_plain(t[i])} repeats with different counter values",
                file=file,
                row=i + 1,
                field=TIME,
            )
        keep = np.ones(n, dtype=bool)
        keep[same + 1] = False
        warnings.append(duplicated_rows_warning(file, same.size, (same + 2).tolist()))
        t = t[keep]
        rows = rows[keep]
        data = {k: v[keep] for k, v in data.items()}
        dt = np.diff(t)
    if t.size < 2:
        raise InputError("needs at least two samples", file=file)
    step = _median_step(dt)  # one median for both (the same steps unless read as ms)
    t, dt_s = _milliseconds(t, dt, sample_rate_hz, file, warnings, step)
    whole, measured = _periods(dt_s, step if dt_s is dt else None)
    dt = dt_s
    if sample_rate_hz is not None:
        if abs(measured / sample_rate_hz - 1) > RATE_TOLERANCE:
            raise InputError(
                f"the log's times give {measured:.6g} Hz ({int(whole.sum())} sample periods "
                f"in {float(t[-1] - t[0]):.6g} s) but the axles file says sample_rate_hz = "
                f"{sample_rate_hz:g}: {abs(measured / sample_rate_hz - 1) * 100:.1f} % apart "
                f"(more than {RATE_TOLERANCE * 100:g} %); fix sample_rate_hz or the times",
                file=file,
                field=time_field(p),
            )
        rate = float(sample_rate_hz)
        whole = step_periods(dt, 1.0 / rate)
    else:
        rate = measured
    check_counters_fit(axles, mapping, rate, max_speed_mps, file)
    T = 1.0 / rate
    drift = np.abs((t - t[0]) - np.concatenate([[0], np.cumsum(whole)]) * T)
    if drift.size and float(drift.max()) > T:
        k = int(np.argmax(drift))
        warnings.append(
            f"{file}: time_s wanders up to {float(drift[k]):.3g} s (row {int(rows[k])}) from a "
            f"constant {rate:.6g} Hz; the samples are taken one period apart, the output "
            "keeps the logged times"
        )
    long_gap = (whole - 1) * T > max_gap_s + 1e-12
    short = (whole > 1) & ~long_gap
    counters = {name: data[name] for name in names}
    # a short gap a counter cannot cross in its time (a reset in it) splits, as a long one
    at = np.flatnonzero(short)
    across = np.empty((at.size, len(names)), np.int64)
    for j, name in enumerate(names):
        across[:, j] = (data[name][at + 1] - data[name][at]) & (axles[name].counter_modulus - 1)
    crossing = implausible_crossings(across, whole[at], names, axles, rate, max_speed_mps)
    crossed = {int(at[g]): c for g, c in crossing.items()}
    if crossed:
        long_gap[list(crossed)] = True
        short[list(crossed)] = False
    breaks_at = np.flatnonzero(long_gap)  # a long gap after sample i
    originally = breaks_at.copy()
    if short.any():
        steps = np.where(short, whole, 1)
        longest = int(whole[short].max())
        missing = int((whole[short] - 1).sum())
        limits = {n: max_step_pulses(axles[n], rate, max_speed_mps) for n in names}
        counters, rows, t, breaks_at = _fill_gaps(
            counters, rows, t, steps, breaks_at, axles, whole, entry_periods(rate), limits
        )
        warnings.append(bridged_gaps_warning(file, int(short.sum()), missing, (longest - 1) * T))
    starts = {int(i) + 1: "gap" for i in breaks_at}
    for i, i0 in zip(breaks_at.tolist(), originally.tolist(), strict=True):
        span, between = float(t[i + 1] - t[i]), (int(rows[i]), int(rows[i + 1]))
        warnings.append(gap_break_warning(file, span, between, max_gap_s, crossed.get(i0)))
    gap_after = set(breaks_at.tolist())
    resets: dict[int, list[str]] = {}
    part_ends = [*sorted(g + 1 for g in gap_after), rows.size]
    for name, axle in axles.items():
        values = counters[name]
        limit = max_step_pulses(axle, rate, max_speed_mps)
        for i in _resets(values, axle, rate, max_speed_mps, gap_after):
            if starts.get(i) != "gap":
                real = rows[i:][rows[i:] > 0]  # the next real row for a filled sample
                check_counts_up(
                    lambda a, b: values[a:b],  # noqa: B023 (called at once)
                    i,
                    part_ends[bisect.bisect_right(part_ends, i)],
                    axle,
                    limit,
                    (
                        file,
                        mapping[name],
                        began_at(began[name], int(real[0]) if real.size else None),
                    ),
                )
                resets.setdefault(i, []).append(name)
    around: dict[str, list[tuple[int, int]]] = {}  # each reset's values before and after it
    for i in sorted(resets):
        starts[i] = "reset"
        steps_i = [
            int((counters[n][i] - counters[n][i - 1]) % axles[n].counter_modulus) for n in resets[i]
        ]
        for axle_name in resets[i]:
            before, after = int(counters[axle_name][i - 1]), int(counters[axle_name][i])
            around.setdefault(axle_name, []).append((before, after))
        warnings.append(reset_warning(file, int(rows[i]), resets[i], steps_i))
    for name, axle in axles.items():
        limit = max_step_pulses(axle, rate, max_speed_mps)
        hint = bits_hint(file, name, axle, around.get(name, []), limit)
        if hint is not None:
            warnings.append(hint)
    lone = lone_samples(starts, rows.size)
    if lone:
        warnings.append(lone_rows_warning(file, [int(rows[i]) for i in lone]))
        keep = np.ones(rows.size, bool)
        keep[lone] = False
        t, rows = t[keep], rows[keep]
        counters = {name: values[keep] for name, values in counters.items()}
        starts = without_lone(starts, lone)
    edges = sorted(starts)
    bounds = [0, *edges, rows.size]
    segments = [slice(a, b) for a, b in itertools.pairwise(bounds)]
    return Log(
        time_s=t,
        counters=counters,
        rows=rows,
        sample_rate_hz=rate,
        segments=segments,
        breaks=[starts[i] for i in edges],
        warnings=warnings,
    )


def lone_samples(starts: Mapping[int, str], size: int) -> list[int]:
    """The samples that are a part of the log alone between two breaks (``starts``: the
    first sample of each part after a break, by kind; ``size`` samples), when at least
    two other samples are left."""
    bounds = [0, *sorted(starts), size]
    lone = [a for a, b in itertools.pairwise(bounds) if b - a == 1]
    return lone if size - len(lone) >= 2 else []


def without_lone(starts: Mapping[int, str], lone: Sequence[int]) -> dict[int, str]:
    """The breaks once the ``lone`` samples (:func:`lone_samples`) are taken out: the
    breaks on either side of each become one, a ``gap`` if every one of them was (its
    step then judged over the whole time across), else a ``reset``; none before the
    first part or after the last."""
    gone = set(lone)
    out: dict[int, str] = {}
    for e in sorted(starts):
        if e in gone:
            continue  # the break into a lone sample: joined to the one after it
        kinds = [starts[e]]
        k = e - 1
        while k in gone:
            kinds.append(starts.get(k, "gap"))
            k -= 1
        if k < 0:
            continue  # lone samples at the log's start: no part before them
        out[e - bisect.bisect_left(lone, e)] = "gap" if set(kinds) == {"gap"} else "reset"
    return out


def lone_rows_warning(file: str, rows: list[int]) -> str:
    """The warning for data rows left out as parts alone between two breaks."""
    many = len(rows) > 1
    return (
        f"{file}: row{'s' if many else ''} {_list(rows)} lie{'' if many else 's'} alone "
        "between two breaks (gaps or counter resets), too short to compensate: left out, "
        "the breaks on either side taken as one"
    )


def _milliseconds(
    t: NDArray[np.float64],
    dt: NDArray[np.float64],
    sample_rate_hz: float | None,
    file: str,
    warnings: list[str],
    step: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Read ``time_s`` as milliseconds when its rate is implausible in seconds (``step``:
    :func:`_median_step` of ``dt`` when the caller has it); the same arrays when not."""
    step = _median_step(dt) if step is None else step
    if not in_milliseconds(step, sample_rate_hz, file, warnings):
        return t, dt
    return t / 1000.0, dt / 1000.0


def in_milliseconds(
    step: float, sample_rate_hz: float | None, file: str, warnings: list[str]
) -> bool:
    """Whether ``time_s`` is read as milliseconds, from its median step (said in a
    warning then); raises :class:`InputError` for a step of 0 (no positive step)."""
    if step <= 0:
        raise InputError("cannot infer the sample rate from the time column", file=file, field=TIME)
    if sample_rate_hz is not None:
        in_ms = abs(1000.0 / step / sample_rate_hz - 1) <= RATE_TOLERANCE
    else:
        in_ms = step >= 1.0 and 10.0 <= 1000.0 / step <= 1e5
    if in_ms:
        warnings.append(
            f"{file}: time_s steps by {step:.6g} (median), {1 / step:.3g} Hz in seconds: read "
            f"as milliseconds ({1000 / step:.6g} Hz); write seconds to silence this"
        )
    return in_ms


def _median_step(dt: NDArray[np.float64]) -> float:
    """The median of the steps ``dt`` above 0 (0 without one)."""
    positive = dt[dt > 0]  # a copy of its own: partitioned in place
    return float(np.median(positive, overwrite_input=True)) if positive.size else 0.0


def _periods(dt: NDArray[np.float64], T: float | None = None) -> tuple[NDArray[np.int64], float]:
    """Sample periods in each step (nearest whole number, at least 1) and the rate.

    The period is first the median step (``T``: :func:`_median_step` of ``dt`` when the
    caller has it); each step counts the periods :func:`slipslide.counter.step_periods`
    gives it (a row's time may be off its grid point by up to a third of a period); the
    rate is then the number of periods over the time they span, which jitter does not
    bias.
    """
    T = _median_step(dt) if T is None else T
    whole = step_periods(dt, T)
    span = float(dt.sum())
    rate = float(whole.sum()) / span
    if not (rate > 0 and math.isfinite(rate)):
        raise InputError("cannot infer the sample rate from the time column", field=TIME)
    return whole, float(f"{rate:.6g}")


def _resets(
    values: NDArray[np.int64], axle: Axle, rate: float, max_speed_mps: float, gap_after: set[int]
) -> list[int]:
    """Samples at which the counter resets or jumps (not a one-sample spike).

    The same rule as :func:`slipslide.counter.unwrap_counts`, which would refuse these.
    """
    mask = axle.counter_modulus - 1
    limit = max_step_pulses(axle, rate, max_speed_mps)
    steps = (values[1:] - values[:-1]) & mask
    suspects = np.flatnonzero(steps > limit)
    out: list[int] = []
    spike = -2
    for s in suspects.tolist():
        i = s + 1  # the sample the step goes into
        if s in gap_after or spike == i - 1:
            continue
        if i + 1 >= values.size or s + 1 in gap_after:
            spike = i  # the last sample of a part: held by the unwrapper
            continue
        if spike_returns(int(values[i - 1]), int(values[i + 1]), mask, limit):
            spike = i
            continue
        out.append(i)
    return out


def entry_known(
    gaps: NDArray[np.int64], periods: NDArray[np.int64], entry_k: int
) -> NDArray[np.bool_]:
    """For each gap after sample ``gaps[i]`` (sorted), whether the ``entry_k`` sample
    periods before it are all between successive rows (``periods``: between each row and
    the next, long gaps included): the rows :func:`slipslide.counter.gap_fill`'s entry
    rate is measured over (both readers)."""
    apart = np.flatnonzero(periods != 1)
    last_apart = np.concatenate([[-1], apart])[np.searchsorted(apart, gaps, side="left")]
    return (gaps >= entry_k) & (last_apart < gaps - entry_k)


def _fill_gaps(
    counters: dict[str, NDArray[np.int64]],
    rows: NDArray[np.int64],
    t: NDArray[np.float64],
    whole: NDArray[np.int64],
    breaks_at: NDArray[np.int64],
    axles: dict[str, Axle],
    periods: NDArray[np.int64],
    entry_k: int,
    limits: dict[str, int],
) -> tuple[dict[str, NDArray[np.int64]], NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
    """Insert the missing samples: the time spread evenly, each counter's step as
    :func:`slipslide.counter.gap_fill` puts it (``limits``: each counter's largest
    plausible step in one sample; ``periods``: the sample periods between
    successive rows, long gaps included; the entry rate needs ``entry_k`` periods of
    successive rows before a gap)."""
    positions = np.concatenate([[0], np.cumsum(whole)])
    size = int(positions[-1]) + 1
    new_rows = np.zeros(size, np.int64)
    new_rows[positions] = rows
    new_t = np.empty(size)
    new_t[positions] = t
    out: dict[str, NDArray[np.int64]] = {}
    gaps = np.flatnonzero(whole > 1)
    for g in gaps.tolist():
        m = int(whole[g])
        base = int(positions[g])
        new_t[base + 1 : base + m] = t[g] + (t[g + 1] - t[g]) * np.arange(1, m) / m
    known = entry_known(gaps, periods, entry_k).tolist()
    for name, values in counters.items():
        modulus = axles[name].counter_modulus
        filled = np.zeros(size, np.int64)
        filled[positions] = values
        for g, ok in zip(gaps.tolist(), known, strict=True):
            m = int(whole[g])
            step = (int(values[g + 1]) - int(values[g])) % modulus
            entry = (int(values[g]) - int(values[g - entry_k])) % modulus if ok else None
            base = int(positions[g])
            filled[base + 1 : base + m] = gap_fill(
                int(values[g]), step, m, entry, entry_k, modulus, limits[name]
            )
        out[name] = filled
    return out, new_rows, new_t, positions[breaks_at]


def _list(rows: Sequence[int], most: int = 5, total: int | None = None) -> str:
    """The first ``most`` of ``rows``, and how many in all (``total``, else ``len(rows)``)
    when there are more."""
    count = len(rows) if total is None else total
    text = ", ".join(str(r) for r in rows[:most])
    return text + (f", ... ({count} in all)" if count > most else "")


def specific_force_values(
    array: Any, column: str, file: str, offset: int = 0, *, limit: float = MAX_SPECIFIC_FORCE_MPS2
) -> NDArray[np.float64]:
    """An accelerometer column (a pyarrow array, ``offset`` data rows before it) as floats,
    m/s^2; an empty cell or a value that is not finite or beyond ``limit`` is an error
    naming its row."""
    array = _combined(array)
    if array.null_count:
        mask = to_numpy(array.is_null())
        raise InputError(
            "empty cell", file=file, row=offset + int(np.flatnonzero(mask)[0]) + 1, field=column
        )
    values = to_numpy(array).astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(values) | (np.abs(values) > limit))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"{_plain(float(values[i]))} m/s^2 is not a plausible specific force "
            f"(|a| <= {limit:g})",
            file=file,
            row=offset + i + 1,
            field=column,
        )
    return values


def read_signal(
    path: str | Path, column: str, log: Log, *, limit: float = MAX_SPECIFIC_FORCE_MPS2
) -> NDArray[np.float64]:
    """A float channel of a log (the accelerometer), on the samples of ``log``.

    Read after :func:`read_log` from the same file; each sample takes the value of the
    data row it came from (``log.rows``), a filled sample of a bridged gap the linear
    interpolation of its neighbours. Missing, empty, non-numeric or implausible values
    (``|value| > limit``) are an :class:`InputError` naming the file, row and column.
    """
    file = str(path)
    p = formats.check_regular_file(path, "log file")
    array = read_float_column(p, column, "the accelerometer", "m/s^2")
    values = specific_force_values(array, column, file, limit=limit)
    real = log.rows > 0
    if int(log.rows.max(initial=0)) > values.size:
        raise InputError("has fewer rows than the counters", file=file, field=column)
    out = np.empty(log.rows.size)
    out[real] = values[log.rows[real] - 1]
    if not real.all():
        idx = np.arange(log.rows.size)
        out[~real] = np.interp(idx[~real], idx[real], out[real])
    return out


def read_float_column(p: Path, column: str, what: str, unit: str) -> Any:
    """One column of floats of a log (CSV, Parquet or MDF), empty cells as nulls: a
    pyarrow array with one value per data row. ``what`` and ``unit`` name it in errors."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    file = str(p)
    kind = formats.input_format(p)
    try:
        if kind == "parquet":
            pf = pq.ParquetFile(p)
            raw = {n.strip(): n for n in pf.schema_arrow.names}
            if column not in raw:
                raise InputError(
                    f"no column for {what} (columns: {', '.join(raw)})",
                    file=file,
                    field=column,
                )
            array = pf.read(columns=[raw[column]]).column(0)
        elif kind == "mdf":
            from slipslide.io.mdf import read_mdf_channels

            _, channels = read_mdf_channels(p, [column])
            array = pa.array(channels[column])
        else:
            dialect = formats.sniff_csv(p)
            names = dialect.names
            if column not in names:
                raise InputError(
                    f"no column for {what} (columns: {', '.join(names)})",
                    file=file,
                    field=column,
                )
            pa_names = [n if n == column else f"\x00{j}" for j, n in enumerate(names)]
            with pa.input_stream(str(p), compression="detect") as stream:
                table = pacsv.read_csv(
                    stream,
                    read_options=pacsv.ReadOptions(column_names=pa_names, skip_rows=1),
                    parse_options=pacsv.ParseOptions(delimiter=dialect.delimiter),
                    convert_options=pacsv.ConvertOptions(
                        column_types={column: pa.float64()},
                        include_columns=[column],
                        null_values=[""],
                        decimal_point="," if dialect.decimal_comma else ".",
                    ),
                )
            array = table.column(0)
    except pa.ArrowInvalid:
        array = _blank_as_null(p, column)
        if array is None:
            raise _bad_signal_cell(p, column, what, unit) from None
    except (pa.ArrowException, OSError) as exc:
        raise InputError(f"cannot read: {exc}", file=file, field=column) from None
    return _combined(array)


def _blank_as_null(p: Path, column: str) -> Any:
    """A CSV column of numbers whose cells may be blank (spaces only, a null), or None
    when some cell is not a number either way."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.csv as pacsv

    dialect = formats.sniff_csv(p)
    pa_names = [n if n == column else f"\x00{j}" for j, n in enumerate(dialect.names)]
    try:
        with pa.input_stream(str(p), compression="detect") as stream:
            table = pacsv.read_csv(
                stream,
                read_options=pacsv.ReadOptions(column_names=pa_names, skip_rows=1),
                parse_options=pacsv.ParseOptions(delimiter=dialect.delimiter),
                convert_options=pacsv.ConvertOptions(
                    column_types={column: pa.string()}, include_columns=[column]
                ),
            )
        text = pc.utf8_trim_whitespace(table.column(0))
        if dialect.decimal_comma:
            text = pc.replace_substring(text, ",", ".")
        blank = pc.equal(text, "")
        return pc.if_else(blank, pa.scalar(None, pa.string()), text).cast(pa.float64())
    except (pa.ArrowException, OSError):
        return None


def _bad_signal_cell(path: Path, column: str, what: str, unit: str) -> InputError:
    """The first cell of ``column`` that is not a number, as an error with its row."""
    import csv

    dialect = formats.sniff_csv(path)
    j = dialect.names.index(column)
    with formats.text_lines(path) as fh:
        reader = csv.reader(fh, delimiter=dialect.delimiter)
        next(reader, None)
        for row, cells in enumerate(reader, 1):
            cell = cells[j].strip() if j < len(cells) else ""
            if not cell:
                continue  # an empty cell is a null, not what pyarrow refused
            if dialect.decimal_comma:
                cell = cell.replace(",", ".")
            try:
                float(cell)
            except ValueError:
                return InputError(
                    f"{cell[:40]!r} is not a number ({what}, {unit})",
                    file=str(path),
                    row=row,
                    field=column,
                )
    return InputError(f"must be numbers ({what}, {unit})", file=str(path), field=column)
