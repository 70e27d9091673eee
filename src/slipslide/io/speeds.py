"""Reading speed channels: the train bus's wheel speed, from irregular message streams.

An axle whose axles-file entry says ``signal = "speed_mps"`` or ``"speed_kmh"`` has a
column of speeds (floats, in the signal's units; negative when the log says the train
runs in reverse). A cell may be empty where that channel had no message in that row (the
sparse channels of a merged message stream): the observer then predicts without a
measurement (ALGORITHM.md §3; :func:`slipslide.engine.observer.speed_observer_step`).

**With counter axles** the log's rows are the counters' samples (:func:`read_log`'s
checks and repairs of time as for any counter log); each speed sits on the sample of
the row it was logged in.

**Speed channels only**: the rows are messages at irregular times (not on a grid, with
gaps, and often a backlog at the start). They are put on a uniform sample grid, each
message at the sample nearest to its time (a time error of at most half a period, which
does not accumulate: the distance is the integral of the speed over the real time), and:

* a **backlog at the start** (a burst of messages with non-increasing or nearly equal
  times, as when a logger flushes its buffer: their times are not when they were
  measured) is dropped, with a warning naming the rows;
* the grid's rate is the axles file's ``sample_rate_hz``, else set from the messages
  (one sample per shortest regular message interval, so that messages rarely share a
  sample; those that do are averaged, with a warning);
* gaps in the messages up to ``max_gap_s`` are predicted over; after a longer silence of
  every channel the log is split (:attr:`Log.segments`, warning), the distance carried
  over the gap from the speeds at its ends (:mod:`slipslide.segments`);

* rows of different channels out of time order (a merged stream of sources stamped
  apart) are taken in time order (warning);

An MDF4 log of speed channels only (each channel on its own time stamps, as bus
messages are logged) is read as such a message stream, a row per message in time order
(:func:`slipslide.io.mdf.read_mdf_messages`): its row numbers count those messages.

Refused otherwise, with the one-line error naming file, row and column: a channel's
own time going backwards after the start, a burst of messages later in the log, one
channel silent for longer than ``max_gap_s`` while others talk, a column with no value,
a value that is not a number, or an implausible speed (``|v| > 150 m/s``).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slipslide.axle import Axle
from slipslide.errors import InputError
from slipslide.io import formats, logs
from slipslide.io.logs import (
    TIME,
    Log,
    _check_columns,
    _list,
    _milliseconds,
    _plain,
    read_columns,
    read_float_column,
)

#: Fastest plausible wheel speed in a log, m/s (540 km/h); a larger value is refused.
MAX_SPEED_MPS = 150.0
#: A message step below this share of the channel's median interval is "nearly equal".
NEARLY_EQUAL = 0.25
#: Regular steps in a row that mark the end of a backlog at the start.
REGULAR_RUN = 20
#: Nearly equal steps in a row, after the start, that are a burst (refused).
BURST_STEPS = 3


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
    """Read, check and regularise any logger file: counters, speed channels or both.

    The parameters are those of :func:`slipslide.io.logs.read_log`, which reads a log of
    counters alone (and is what this calls then). With speed channels see the module;
    ``sample_rate_hz`` is then, for a log of speed channels only, the rate of the sample
    grid the messages are put on (measured from the messages when omitted).

    Raises
    ------
    InputError
        On anything that cannot be processed safely.
    """
    from slipslide.io.memory import check_memory

    counter_axles = {n: a for n, a in axles.items() if not a.is_speed}
    speed_axles = {n: a for n, a in axles.items() if a.is_speed}
    if not speed_axles:
        return logs.read_log(
            path,
            axles,
            columns=columns,
            sample_rate_hz=sample_rate_hz,
            max_gap_s=max_gap_s,
            max_speed_mps=max_speed_mps,
            bytes_per_sample=bytes_per_sample,
        )
    p = formats.check_regular_file(path, "log file")
    if not counter_axles:
        check_memory(p, len(axles), bytes_per_sample)
        return read_speed_log(p, speed_axles, columns, sample_rate_hz, max_gap_s)
    # refused (an MDF4 log) or its columns checked before the counters are read
    _speed_mapping(p, speed_axles, columns, _MIXED_MDF_HINT)
    log = logs.read_log(
        p,
        counter_axles,
        columns=columns,
        sample_rate_hz=sample_rate_hz,
        max_gap_s=max_gap_s,
        max_speed_mps=max_speed_mps,
        bytes_per_sample=bytes_per_sample,
    )
    return speeds_on_counter_log(p, log, speed_axles, columns, max_gap_s)


def speed_columns(
    p: Path, axles: Mapping[str, Axle], columns: Mapping[str, str] | None, rows: int
) -> dict[str, NDArray[np.float64]]:
    """Each speed channel's column, m/s per data row (NaN: no message), checked; ``rows``
    data rows are expected (at least)."""
    file = str(p)
    out: dict[str, NDArray[np.float64]] = {}
    for name, axle in axles.items():
        column = (columns or {}).get(name, name)
        array = read_float_column(p, column, f"axle '{name}'", axle.unit_label)
        values = array.to_numpy(zero_copy_only=False).astype(np.float64)
        if values.size < rows:
            raise InputError(
                f"has {values.size} rows where the time column has {rows}", file=file, field=column
            )
        out[name] = _checked_speeds(values, axle, file, column)
    return out


def _checked_speeds(
    values: NDArray[np.float64], axle: Axle, file: str, column: str
) -> NDArray[np.float64]:
    """One channel's values (the axle's unit, NaN: no message) in m/s, refused where a
    value is not a plausible wheel speed or the channel has none."""
    rows = values.size
    bad = np.flatnonzero(np.isinf(values) | (np.abs(values) * axle.speed_unit_mps > MAX_SPEED_MPS))
    if bad.size:
        i = int(bad[0])
        raise implausible_speed(float(values[i]), axle, file, i + 1, column)
    if not np.isfinite(values).any():
        raise no_speed_value(rows, file, column)
    return values * axle.speed_unit_mps


def implausible_speed(raw: float, axle: Axle, file: str, row: int, column: str) -> InputError:
    """The error for a value ``raw`` (the axle's unit) that is not a plausible speed."""
    mps = _plain(round(raw * axle.speed_unit_mps, 3))
    return InputError(
        f"speed {_plain(raw)} {axle.unit_label} ({mps} m/s) is not a plausible wheel "
        f"speed (|v| <= {MAX_SPEED_MPS:g} m/s)",
        file=file,
        row=row,
        field=column,
    )


def no_speed_value(rows: int, file: str, column: str) -> InputError:
    """The error for a column of ``rows`` cells without any speed."""
    return InputError(
        f"no speed value in this column (every one of its {rows} cells is empty or NaN)",
        file=file,
        field=column,
    )


def _speed_mapping(
    p: Path, axles: Mapping[str, Axle], columns: Mapping[str, str] | None, mdf_hint: str | None
) -> dict[str, str]:
    """Each speed axle's column, checked against the log's header (CSV or Parquet; MDF4's
    channels are checked as they are read, or refused with ``mdf_hint``)."""
    file = str(p)
    mapping = {name: (columns or {}).get(name, name) for name in axles}
    kind = formats.input_format(p)
    if kind == "mdf":
        if mdf_hint is None:
            return mapping
        raise InputError(
            f"speed channels are read from CSV, Parquet or speed-only MDF4 logs ({mdf_hint})",
            file=file,
        )
    names = (
        [n.strip() for n in _parquet_names(p)] if kind == "parquet" else formats.sniff_csv(p).names
    )
    _check_columns(names, mapping, file)
    return mapping


#: Why an MDF4 log that mixes counters and speed channels is refused.
_MIXED_MDF_HINT = "beside counters their own time bases are not the counters': export them to CSV"


def speed_mapping(
    p: Path, axles: Mapping[str, Axle], columns: Mapping[str, str] | None
) -> dict[str, str]:
    """The columns of a log of speed channels only, checked against its header (an MDF4
    log's channels as they are read), as :func:`read_speed_log` does first."""
    return _speed_mapping(p, axles, columns, None)


def mixed_mapping(
    p: Path, axles: Mapping[str, Axle], columns: Mapping[str, str] | None
) -> dict[str, str]:
    """The speed channels' columns of a log that has counters too, checked against its
    header before the counters are read (an MDF4 log refused), as :func:`read_log`."""
    return _speed_mapping(p, axles, columns, _MIXED_MDF_HINT)


def speeds_on_counter_log(
    p: Path,
    log: Log,
    axles: Mapping[str, Axle],
    columns: Mapping[str, str] | None,
    max_gap_s: float,
) -> Log:
    """Add the speed channels to a log read for its counter axles (see module)."""
    import dataclasses

    mapping = _speed_mapping(p, axles, columns, _MIXED_MDF_HINT)
    raw = speed_columns(p, axles, mapping, int(log.rows.max(initial=0)))
    real = log.rows > 0
    speeds = {}
    for name, values in raw.items():
        out = np.full(log.rows.size, np.nan)
        out[real] = values[log.rows[real] - 1]
        for seg in log.segments:
            _check_silence(log, out, seg, name, (columns or {}).get(name, name), max_gap_s, str(p))
        speeds[name] = out
    return dataclasses.replace(log, speeds=speeds)


def _check_silence(
    log: Log,
    z: NDArray[np.float64],
    seg: slice,
    name: str,
    column: str,
    max_gap_s: float,
    file: str,
) -> None:
    """Refuse a channel silent for longer than ``max_gap_s`` within a part of the log."""
    check_silence(log.time_s[seg], z[seg], seg.start, log.row_of, name, column, max_gap_s, file)


def check_silence(
    t: NDArray[np.float64],
    z: NDArray[np.float64],
    start: int,
    row_of: Callable[[int], int | None],
    name: str,
    column: str,
    max_gap_s: float,
    file: str,
) -> None:
    """Refuse a channel silent for longer than ``max_gap_s`` within a part of the log:
    ``t`` and ``z`` its times and speeds, ``start`` its first sample, ``row_of`` the data
    row of a sample of the log (:meth:`Log.row_of`; the chunked reader's too)."""
    known = np.flatnonzero(np.isfinite(z))
    if known.size == 0:
        raise no_message(name, row_of(start), row_of(start + t.size - 1), file, column)
    edges = np.concatenate([[0], known, [t.size - 1]])
    silent = np.diff(t[edges])
    worst = int(np.argmax(silent))
    if silent[worst] > max_gap_s + 1e-12:
        a, b = int(edges[worst]) + start, int(edges[worst + 1]) + start
        raise too_silent(name, float(silent[worst]), row_of(a), row_of(b), max_gap_s, file, column)


def no_message(
    name: str, first: int | None, last: int | None, file: str, column: str
) -> InputError:
    """The error for a channel without a message in a part of the log (rows ``first`` to
    ``last``)."""
    return InputError(
        f"axle '{name}' has no message from row {first} to row {last}: its speed there is unknown",
        file=file,
        row=first,
        field=column,
    )


def too_silent(
    name: str,
    silent: float,
    a: int | None,
    b: int | None,
    max_gap_s: float,
    file: str,
    column: str,
) -> InputError:
    """The error for a channel silent for ``silent`` s (rows ``a`` to ``b``)."""
    return InputError(
        f"axle '{name}' has no message for {silent:.6g} s (rows "
        f"{a} to {b}), longer than max_gap_s = {max_gap_s:g} s while "
        "the log goes on: its speed there is unknown",
        file=file,
        row=b,
        field=column,
    )


def read_speed_log(
    p: Path,
    axles: Mapping[str, Axle],
    columns: Mapping[str, str] | None,
    sample_rate_hz: float | None,
    max_gap_s: float,
) -> Log:
    """A log of speed channels only, on a uniform sample grid (see module)."""
    file = str(p)
    mapping = _speed_mapping(p, axles, columns, None)
    stream, rate, warnings = _message_stream(p, axles, mapping, sample_rate_hz, file)
    return _on_grid(stream, rate, max_gap_s, file, warnings, mapping)


def _message_stream(
    p: Path,
    axles: Mapping[str, Axle],
    mapping: Mapping[str, str],
    sample_rate_hz: float | None,
    file: str,
) -> tuple[dict[str, object], float, list[str]]:
    """The messages of a log of speed channels only, checked and repaired (the backlog,
    the order), as ``{"t", "rows", "values"}``, the grid's rate and the warnings so far
    (a function of its own: its working arrays are let go when it returns)."""
    if formats.input_format(p) == "mdf":
        from slipslide.io.mdf import read_mdf_messages

        # each channel on its own time stamps: one message stream, a row a message
        t, channels = read_mdf_messages(p, list(dict.fromkeys(mapping.values())))
        values = {
            name: _checked_speeds(channels[mapping[name]].copy(), axle, file, mapping[name])
            for name, axle in axles.items()
        }
    else:
        t, _ = read_columns(p, {})
        values = {}
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"time is {_plain(t[i])}, not a finite number", file=file, row=i + 1, field=TIME
        )
    if not values:
        values = speed_columns(p, axles, mapping, t.size)
    warnings: list[str] = []
    if t.size < 2:
        raise InputError("needs at least two rows", file=file)
    t, _ = _milliseconds(t, np.diff(t), None, file, warnings)
    rows = np.arange(1, t.size + 1, dtype=np.int64)
    # 1. a backlog at the start: each channel's messages before its regular stream,
    # and the rows left without a message
    cut = 0
    for name, v in values.items():
        start = _backlog(t, v, name, mapping[name], file)
        if start:
            v[:start] = np.nan
            cut = max(cut, start)
    if cut:
        empty = ~np.any([np.isfinite(v[:cut]) for v in values.values()], axis=0)
        dropped = rows[:cut][empty]
        keep = np.ones(t.size, dtype=bool)
        keep[:cut] = ~empty
        warnings.append(backlog_warning(file, dropped.size, _ranges(dropped.tolist())))
        t, rows = t[keep], rows[keep]
        values = {n: v[keep] for n, v in values.items()}
    # each channel's own messages in time order; the merged stream may interleave them
    # out of order (sources stamped apart): taken in time order
    for name, v in values.items():
        idx = np.flatnonzero(np.isfinite(v))
        back = np.flatnonzero(np.diff(t[idx]) < 0)
        if back.size:
            i, j = int(idx[back[0]]), int(idx[back[0] + 1])
            raise backwards(name, float(t[i]), float(t[j]), int(rows[j]), file)
    if np.any(np.diff(t) < 0):
        order = np.argsort(t, kind="stable")
        moved = rows[order != np.arange(t.size)]
        warnings.append(
            f"{file}: {moved.size} row(s) out of time order between axles (rows "
            f"{_list(moved.tolist())}): taken in time order"
        )
        t, rows = t[order], rows[order]
        values = {n: v[order] for n, v in values.items()}
    # 2. bursts later on are refused; the grid's rate from the regular steps
    shortest = []
    for name, v in values.items():
        tm = t[np.isfinite(v)]
        if tm.size < 2:
            raise too_few(name, tm.size, file, mapping[name])
        steps = np.diff(tm)
        regular = steps >= NEARLY_EQUAL * _median_step(steps)
        _refuse_burst(regular, rows[np.isfinite(v)], name, mapping[name], file)
        shortest.append(float(np.percentile(steps[regular], 5)))
    if sample_rate_hz is not None:
        rate = float(sample_rate_hz)
    else:
        rate = float(f"{1.0 / min(shortest):.3g}")
    return {"t": t, "rows": rows, "values": values}, rate, warnings


def _ranges(rows: list[int]) -> str:
    """``1 to 30`` for consecutive rows, else the list (shortened)."""
    return ranges_text(rows[:5], len(rows), rows[0] if rows else 0, rows[-1] if rows else 0)


def ranges_text(head: list[int], count: int, first: int, last: int) -> str:
    """:func:`_ranges` of ``count`` increasing rows from ``first`` to ``last`` whose first
    five are ``head``."""
    if count and last - first == count - 1:
        return f"{first} to {last}" if count > 1 else str(first)
    return _list(head, total=count)


def backlog_warning(file: str, count: int, rows: str) -> str:
    """The warning for ``count`` rows (``rows``: :func:`ranges_text`) of a backlog."""
    return (
        f"{file}: dropped {count} row(s) at the start (rows "
        f"{rows}): a backlog of messages with non-increasing or "
        "nearly equal times (a logger flushing its buffer), whose times are not when "
        "they were measured"
    )


def backwards(name: str, before: float, after: float, row: int, file: str) -> InputError:
    """The error for a channel's own time going back from ``before`` to ``after``."""
    return InputError(
        f"time goes backwards for axle '{name}' ({_plain(before)} then {_plain(after)}) "
        "after the start",
        file=file,
        row=row,
        field=TIME,
    )


def too_few(name: str, count: int, file: str, column: str) -> InputError:
    """The error for a channel of ``count`` (< 2) messages after the start."""
    return InputError(
        f"axle '{name}' has {count} message(s) after the start: too few",
        file=file,
        field=column,
    )


def no_regular_stream(name: str, run: int, file: str, column: str) -> InputError:
    """The error for a channel without ``run`` regular steps in a row."""
    return InputError(
        f"axle '{name}': no regular stream of messages ({run} steps forward in a row) "
        "to start from: the times are not usable",
        file=file,
        field=column,
    )


def burst(name: str, first: int, last: int, file: str, column: str) -> InputError:
    """The error for a burst of messages (rows ``first`` to ``last``) after the start."""
    return InputError(
        f"axle '{name}': a burst of {BURST_STEPS + 1} or more messages at nearly the same "
        f"time (rows {first} to {last}) after the start, as when "
        "a logger flushes its buffer: their times cannot be trusted",
        file=file,
        row=first,
        field=column,
    )


def _parquet_names(p: Path) -> list[str]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return list(pq.ParquetFile(p).schema_arrow.names)
    except (pa.ArrowException, OSError) as exc:
        raise InputError(f"not a readable Parquet file: {exc}", file=str(p)) from None


def _median_step(steps: NDArray[np.float64]) -> float:
    positive = steps[steps > 0]
    return float(np.median(positive)) if positive.size else 0.0


def _backlog(
    t: NDArray[np.float64], v: NDArray[np.float64], name: str, column: str, file: str
) -> int:
    """Rows before the channel's regular stream begins (0: no backlog).

    The stream begins after the last irregular step (nearly equal or backwards: less
    than :data:`NEARLY_EQUAL` of the median interval) that precedes the first
    :data:`REGULAR_RUN` regular steps in a row.
    """
    idx = np.flatnonzero(np.isfinite(v))
    if idx.size < 2:
        return 0
    steps = np.diff(t[idx])
    regular = steps >= NEARLY_EQUAL * _median_step(steps)
    run = min(REGULAR_RUN, regular.size)
    if regular[:run].all():
        return 0
    windows = np.convolve(regular.astype(np.int64), np.ones(run, np.int64), mode="valid")
    starts = np.flatnonzero(windows == run)
    if starts.size == 0:
        raise no_regular_stream(name, run, file, column)
    # the message that ends the first irregular step run is still part of the burst
    return int(idx[int(starts[0]) + 1])


def _refuse_burst(
    regular: NDArray[np.bool_], rows: NDArray[np.int64], name: str, column: str, file: str
) -> None:
    """Refuse :data:`BURST_STEPS` nearly equal steps in a row after the start."""
    bad = (~regular).astype(np.int64)
    if bad.size < BURST_STEPS:
        return
    windows = np.convolve(bad, np.ones(BURST_STEPS, np.int64), mode="valid")
    hits = np.flatnonzero(windows == BURST_STEPS)
    if hits.size:
        i = int(hits[0])
        raise burst(name, int(rows[i]), int(rows[i + BURST_STEPS]), file, column)


def _on_grid(
    stream: dict[str, object],
    rate: float,
    max_gap_s: float,
    file: str,
    warnings: list[str],
    mapping: Mapping[str, str],
) -> Log:
    """Messages at their nearest samples of a ``rate`` grid; split after long silences.

    ``stream`` holds the messages' ``t``, ``rows`` and ``values`` (per channel), and is
    emptied as they are used: each array of the messages is let go once the grid no longer
    needs it (a message stream of millions of rows is several of its arrays at once)."""
    t: NDArray[np.float64] = stream.pop("t")  # type: ignore[assignment]
    rows: NDArray[np.int64] = stream.pop("rows")  # type: ignore[assignment]
    values: dict[str, NDArray[np.float64]] = stream.pop("values")  # type: ignore[assignment]
    T = 1.0 / rate
    any_msg = np.zeros(t.size, dtype=bool)
    for v in values.values():
        any_msg |= np.isfinite(v)
    msg = np.flatnonzero(any_msg)
    del any_msg
    per_channel = []
    for name, v in values.items():
        steps = np.diff(t[np.isfinite(v)])
        per_channel.append(channel_rate(name, _median_step(steps)))
    del steps
    tm = t[msg]
    del t
    gaps = np.diff(tm)
    long_gap = np.flatnonzero(gaps > max_gap_s + 1e-12)  # after message msg[i]
    # what the gaps say (said after the averaging below)
    gap_lines = []
    short = np.flatnonzero((gaps > 2.5 * T) & (gaps <= max_gap_s + 1e-12))
    if short.size:
        gap_lines.append(
            short_gaps_line(
                file, short.size, float(gaps[short].max()), rows[msg[short[:5]]].tolist()
            )
        )
    for i in long_gap.tolist():
        gap_lines.append(
            long_gap_line(file, float(gaps[i]), int(rows[msg[i]]), int(rows[msg[i + 1]]), max_gap_s)
        )
    del gaps, short
    # the groups between long gaps: messages [bounds[g], bounds[g + 1])
    bounds = [0, *(long_gap + 1).tolist(), msg.size]
    slot = np.empty(msg.size, np.int64)
    starts: list[int] = []
    firsts: list[float] = []
    base = 0
    for g0, g1 in itertools.pairwise(bounds):
        t0 = tm[g0]
        local = np.rint((tm[g0:g1] - t0) * rate).astype(np.int64)
        slot[g0:g1] = base + local
        starts.append(base)
        firsts.append(float(t0))
        base += int(local[-1]) + 1
    del tm
    n = base
    # the time of a sample is the grid's: the distance there is the integral of the
    # speed up to it (a message's own time is within half a period)
    grid_t = np.empty(n)
    for g, s0 in enumerate(starts):
        end = starts[g + 1] if g + 1 < len(starts) else n
        grid_t[s0:end] = firsts[g] + np.arange(end - s0) * T
    time_s = grid_t
    sample_rows = np.zeros(n, np.int64)
    # the first message of each sample (slot never decreases: the messages are in order)
    first = np.flatnonzero(np.concatenate([[True], slot[1:] != slot[:-1]])) if slot.size else slot
    sample_rows[slot[first]] = rows[msg[first]]
    del first, rows
    speeds: dict[str, NDArray[np.float64]] = {}
    for name in list(values):
        v = values.pop(name)[msg]
        has = np.isfinite(v)
        s = slot[has]
        c = np.bincount(s, minlength=n)
        z = np.full(n, np.nan)
        z[c > 0] = np.bincount(s, weights=v[has], minlength=n)[c > 0] / c[c > 0]
        shared = int((c[c > 1] - 1).sum())
        del v, has, s, c
        if shared:
            warnings.append(shared_line(file, name, shared, rate))
        speeds[name] = z
    del slot, msg
    segments = [slice(a, b) for a, b in zip(starts, [*starts[1:], n], strict=True)]
    log = Log(
        time_s=time_s,
        counters={},
        rows=sample_rows,
        sample_rate_hz=rate,
        segments=segments,
        breaks=["gap"] * (len(segments) - 1),
        warnings=warnings,
        speeds=speeds,
    )
    for name, z in speeds.items():
        for seg in segments:
            _check_silence(log, z, seg, name, mapping[name], max_gap_s, file)
    warnings.insert(0, grid_line(file, per_channel, rate))
    warnings.extend(gap_lines)
    return log


def channel_rate(name: str, step: float) -> str:
    """A channel's median rate (its median step ``step``) in :func:`grid_line`."""
    return f"'{name}' {1.0 / step:.3g} Hz"


def grid_line(file: str, per_channel: list[str], rate: float) -> str:
    """The first warning of a log of speed channels only: put on a ``rate`` grid."""
    return (
        f"{file}: speed messages at irregular times (median rate {', '.join(per_channel)}): "
        f"each put on the nearest sample of a {rate:g} Hz grid (at most {500.0 / rate:.3g} ms "
        "off); the observer predicts over the samples without a message"
    )


def short_gaps_line(file: str, count: int, longest: float, head: list[int]) -> str:
    """The warning for ``count`` gaps predicted over, the first five after rows ``head``."""
    return (
        f"{file}: {count} gap(s) in the messages (longest "
        f"{longest:.3g} s, after row(s) "
        f"{_list(head, total=count)}): predicted over by the observer"
    )


def long_gap_line(file: str, gap: float, a: int, b: int, max_gap_s: float) -> str:
    """The warning for a gap of ``gap`` s between rows ``a`` and ``b`` that splits."""
    return (
        f"{file}: gap of {gap:.6g} s in the messages between rows "
        f"{a} and {b} is longer than max_gap_s = "
        f"{max_gap_s:g} s: the log is split there and each part compensated; the distance "
        "over the gap is estimated from the speeds at its ends"
    )


def shared_line(file: str, name: str, shared: int, rate: float) -> str:
    """The warning for ``shared`` messages of a channel averaged on a sample."""
    return (
        f"{file}: axle '{name}': {shared} message(s) fall on the same sample as another "
        f"of the axle (closer than 1/{rate:g} Hz): averaged"
    )
