"""Ground truth to score a log against: a user's ``time_s, distance_m`` or a simulation's.

A truth file needs only ``time_s`` (s) and ``distance_m`` (m, the train's distance
travelled); ``speed_mps`` and per axle ``<axle>_wheel_speed_mps`` (what ``slipslide
simulate`` writes) are optional. Its times need not be the log's: :func:`align` takes
the log's samples inside the truth's time span and interpolates the truth onto them
(linear, ALGORITHM.md section 7 scores every sample). What the truth lacks is not made
up: without the train's and an axle's wheel speed the creep-separated slip/slide share
of that axle is not computed, and without an events file (the true intervals) the
detection scores are not (:attr:`Truth.missing` says which, in words).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from slipslide.errors import InputError

#: the columns a truth file must have
REQUIRED = ("time_s", "distance_m")


@dataclass(frozen=True, kw_only=True)
class Truth:
    """Ground truth on its own time grid.

    Attributes
    ----------
    time_s : ndarray
        Strictly increasing times, s, in the log's ``time_s``.
    distance_m : ndarray
        The train's distance travelled, m (any origin: scores take it from the first
        scored sample).
    speed_mps : ndarray or None
        The train's speed, m/s, when the truth has it.
    wheel_speed_mps : dict of str to ndarray
        Per axle its wheel's circumferential speed, m/s (the simulator's truth); empty
        for a user's truth.
    intervals : dict of str to list of (start_s, end_s), or None
        The true slip/slide intervals per axle; None when no events file was given.
    file : str or None
        Where the truth was read from (for messages).
    """

    time_s: NDArray[np.float64]
    distance_m: NDArray[np.float64]
    speed_mps: NDArray[np.float64] | None = None
    wheel_speed_mps: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    intervals: dict[str, list[tuple[float, float]]] | None = None
    file: str | None = None

    def can_separate_creep(self, axle: str) -> bool:
        """Whether the slip/slide part of ``axle``'s error can be told from its creep: the
        train's and the wheel's speed give the creep, the true intervals where it stops."""
        return (
            self.speed_mps is not None
            and axle in self.wheel_speed_mps
            and self.intervals is not None
        )

    def missing(self, axles: list[str]) -> list[str]:
        """What is not scored for lack of truth, one sentence each (empty: nothing)."""
        out = []
        without = [a for a in axles if not self.can_separate_creep(a)]
        if without:
            lacks = [f"{a}_wheel_speed_mps" for a in without if a not in self.wheel_speed_mps]
            if self.speed_mps is None:
                lacks.insert(0, "speed_mps")
            because = f"the truth has no {', '.join(lacks)}" if lacks else ""
            if self.intervals is None:
                because += (" and " if because else "") + "no events truth was given"
            out.append(
                f"slip/slide error and share of {', '.join(without)}: {because} (creep is "
                "told from slip/slide by the train's and the wheel's speed outside the true "
                "intervals)"
            )
        if self.intervals is None:
            out.append(
                "detection (precision, recall, onset, offset): no events truth was given "
                "(--events-truth: axle, start_s, end_s)"
            )
        return out


@dataclass(frozen=True, kw_only=True)
class Aligned:
    """The truth on the log's samples ``start .. stop - 1`` (the ones it covers)."""

    start: int
    stop: int
    distance_m: NDArray[np.float64]  # from the first scored sample: distance_m[0] == 0
    samples: int  # of the whole log


def align(truth: Truth, time_s: NDArray[np.float64]) -> Aligned:
    """The truth interpolated onto the log's samples inside its time span.

    Raises
    ------
    InputError
        When fewer than two of the log's samples lie inside the truth's times.
    """
    t = np.asarray(time_s, dtype=np.float64)
    t0, t1 = float(truth.time_s[0]), float(truth.time_s[-1])
    span, log_span = t1 - t0, float(t[-1] - t[0])
    step = float(np.median(np.diff(truth.time_s)))
    log_step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    if (
        log_span > 0
        and log_step > 0
        and all(900.0 <= r <= 1100.0 for r in (span / log_span, step / log_step))
    ):
        # (a new user's truth in ms scored 44.9 m off "against 0.00 m true", exit 0)
        raise InputError(
            f"its times span {span:g} against the log's {log_span:g} s: milliseconds? "
            "Write time_s in seconds",
            file=truth.file,
            field="time_s",
        )
    slack = 1e-9 * max(1.0, abs(t0), abs(t1))  # a time written with fewer digits
    start = int(np.searchsorted(t, t0 - slack, side="left"))
    stop = int(np.searchsorted(t, t1 + slack, side="right"))
    if stop - start < 2:
        raise InputError(
            f"its times ({t0:g} .. {t1:g} s) do not overlap the log's ({t[0]:g} .. "
            f"{t[-1]:g} s) by two samples",
            file=truth.file,
            field="time_s",
        )
    d = np.interp(t[start:stop], truth.time_s, truth.distance_m)
    return Aligned(start=start, stop=stop, distance_m=d - d[0], samples=t.size)


def truth_from_simulation(run: Any) -> Truth:
    """The truth of a :class:`slipslide.sim.SimulationResult`, with its events."""
    intervals: dict[str, list[tuple[float, float]]] = {name: [] for name in run.counters}
    for e in run.events:
        intervals.setdefault(e.axle, []).append((e.start_s, e.end_s))
    return Truth(
        time_s=run.time_s,
        distance_m=run.distance_m,
        speed_mps=run.speed_mps,
        wheel_speed_mps=run.wheel_speed_mps,
        intervals=intervals,
    )


def read_truth(truth_path: str | Path, events_path: str | Path | None, axles: list[str]) -> Truth:
    """Read a truth file (CSV, gzip'd CSV or Parquet) and, when given, an events file.

    The truth needs ``time_s`` and ``distance_m``; ``speed_mps`` and
    ``<axle>_wheel_speed_mps`` are read when present. The events file (``axle, start_s,
    end_s``, as ``slipslide simulate`` writes) gives the true intervals; an axle it does
    not name had none.

    Raises
    ------
    InputError
        A missing file or column, a cell that is not a finite number (with its row), or
        times that do not increase.
    """
    file = str(truth_path)
    optional = ["speed_mps"] + [f"{a}_wheel_speed_mps" for a in axles]
    col = _float_columns(Path(truth_path), list(REQUIRED), optional)
    t = col["time_s"]
    if t.size < 2:
        raise InputError("needs at least two rows", file=file)
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise InputError(
            f"time {t[i]:g} s does not increase (previous row {t[i - 1]:g} s)",
            file=file,
            row=i + 1,
            field="time_s",
        )
    intervals = None
    if events_path is not None:
        intervals = _read_events(Path(events_path), axles)
    return Truth(
        time_s=t,
        distance_m=col["distance_m"],
        speed_mps=col.get("speed_mps"),
        wheel_speed_mps={
            a: col[f"{a}_wheel_speed_mps"] for a in axles if f"{a}_wheel_speed_mps" in col
        },
        intervals=intervals,
        file=file,
    )


def _read_events(path: Path, axles: list[str]) -> dict[str, list[tuple[float, float]]]:
    """True intervals per axle from ``axle, start_s, end_s`` rows (floats checked)."""
    import pyarrow as pa

    file = str(path)
    table = _read_table(path, ["axle", "start_s", "end_s"], [], text=["axle"])
    intervals: dict[str, list[tuple[float, float]]] = {a: [] for a in axles}
    if table.num_rows == 0:
        return intervals
    names = table.column("axle").cast(pa.string()).to_pylist()
    starts = _finite(table.column("start_s"), file, "start_s")
    ends = _finite(table.column("end_s"), file, "end_s")
    for row, (a, s, e) in enumerate(zip(names, starts, ends, strict=True), 1):
        if a is None or a.strip() not in axles:
            raise InputError(
                f"axle {a!r} is not in the axles file ({', '.join(axles)})",
                file=file,
                row=row,
                field="axle",
            )
        if e < s:
            raise InputError("end_s is before start_s", file=file, row=row, field="end_s")
        intervals[a.strip()].append((float(s), float(e)))
    return intervals


def _float_columns(
    path: Path, required: list[str], optional: list[str]
) -> dict[str, NDArray[np.float64]]:
    table = _read_table(path, required, optional)
    return {n: _finite(table.column(n), str(path), n) for n in table.column_names}


def _finite(array: Any, file: str, name: str) -> NDArray[np.float64]:
    """A column as floats; an empty, NaN or infinite cell is an error naming its row."""
    import pyarrow as pa

    chunked = array.combine_chunks() if isinstance(array, pa.ChunkedArray) else array
    if chunked.null_count:
        row = int(np.flatnonzero(chunked.is_null().to_numpy(zero_copy_only=False))[0]) + 1
        raise InputError("empty cell", file=file, row=row, field=name)
    try:
        values = chunked.cast(pa.float64()).to_numpy(zero_copy_only=False)
    except pa.ArrowException:
        raise InputError("not a number", file=file, field=name) from None
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise InputError(
            f"{values[bad[0]]} is not a finite number", file=file, row=int(bad[0]) + 1, field=name
        )
    return np.asarray(values, dtype=np.float64)


def _read_table(
    path: Path, required: list[str], optional: list[str], text: tuple[str, ...] | list[str] = ()
) -> Any:
    """The named columns of a CSV (any dialect the logs may have) or Parquet file."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    from slipslide.io import formats

    file = str(path)
    p = formats.check_regular_file(path, "truth file")
    if p.stat().st_size == 0:
        raise InputError("empty file", file=file)
    if formats.input_format(p) == "parquet":
        try:
            pf = pq.ParquetFile(p)
            names = [n.strip() for n in pf.schema_arrow.names]
        except (pa.ArrowException, OSError) as exc:
            raise InputError(f"cannot read: {exc}", file=file) from None
        _check_names(names, required, file)
        wanted = [n for n in required + optional if n in names]
        raw = [pf.schema_arrow.names[names.index(n)] for n in wanted]
        table = pf.read(columns=raw).rename_columns(wanted)
        for n in wanted:
            if (
                n not in text
                and not pa.types.is_integer(table.column(n).type)
                and not (pa.types.is_floating(table.column(n).type))
            ):
                raise InputError(f"holds {table.column(n).type}, not numbers", file=file, field=n)
        return table
    dialect = formats.sniff_csv(p)
    names = dialect.names
    _check_names(names, required, file)
    wanted = [n for n in required + optional if n in names]
    # other columns get names that cannot clash (a duplicate name was refused above)
    pa_names = [n if n in wanted else f"\x00{j}" for j, n in enumerate(names)]
    types = {n: (pa.string() if n in text else pa.float64()) for n in wanted}
    try:
        with pa.input_stream(str(p), compression="detect") as stream:
            return pacsv.read_csv(
                stream,
                read_options=pacsv.ReadOptions(column_names=pa_names, skip_rows=1),
                parse_options=pacsv.ParseOptions(delimiter=dialect.delimiter),
                convert_options=pacsv.ConvertOptions(
                    column_types=types,
                    include_columns=wanted,
                    null_values=[""],
                    strings_can_be_null=True,
                    decimal_point="," if dialect.decimal_comma else ".",
                ),
            )
    except pa.ArrowInvalid:
        raise _bad_cell(p, dialect, [n for n in wanted if n not in text]) from None
    except (pa.ArrowException, OSError) as exc:
        raise InputError(f"cannot read: {exc}", file=file) from None


def _check_names(names: list[str], required: list[str], file: str) -> None:
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise InputError("column named twice", file=file, field=n)
        seen.add(n)
    for n in required:
        if n not in names:
            raise InputError(f"missing column (columns: {', '.join(names)})", file=file, field=n)


def _bad_cell(path: Path, dialect: Any, numeric: list[str]) -> InputError:
    """The first cell of the numeric columns that is not a number, with its row."""
    import csv

    from slipslide.io import formats

    where = {n: dialect.names.index(n) for n in numeric}
    with formats.text_lines(path) as fh:
        reader = csv.reader(fh, delimiter=dialect.delimiter)
        next(reader, None)
        for row, cells in enumerate(reader, 1):
            if not any(c.strip() for c in cells):
                continue
            for name, j in where.items():
                cell = cells[j].strip() if j < len(cells) else ""
                if dialect.decimal_comma:
                    cell = cell.replace(",", ".")
                if cell == "":
                    continue  # an empty cell is read as a null and reported as such
                try:
                    float(cell)
                except ValueError:
                    return InputError(
                        f"{cell[:40]!r} is not a number", file=str(path), row=row, field=name
                    )
    return InputError("cannot read (a cell is not a number)", file=str(path))
