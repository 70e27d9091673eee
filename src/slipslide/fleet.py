"""A fleet's logs at once: compensate many logger files, in process or on a Dask cluster.

Operators get a log per train per day; ``slipslide batch`` (and :func:`batch`) takes files,
folders and glob patterns, compensates each log exactly as ``slipslide compensate`` does
(same settings resolution, same output columns, same method default), writes the outputs
below one folder mirroring the inputs' folders below their common parent, and writes a
summary table with one row per log (``summary.parquet`` and ``summary.csv``).

The work runs on Dask (``pip install slipslide[fleet]``): a local cluster of processes,
one per core, started and closed here, or an existing cluster (``scheduler=``); with
``workers=1`` it runs in this process without Dask. Dask serves the same code on a laptop
and on a cluster, so the tasks are plain functions of file paths; on a cluster the
workers must see the same paths (a shared file system).

One bad log never stops the batch: its row carries the one-line error that
``compensate`` would print, and the other logs go on. Problems with the batch itself (no
input found, two inputs that would write one output, an output that is an input, a bad
settings file, Dask missing) are :class:`~slipslide.errors.InputError` before any work.
"""

from __future__ import annotations

import contextlib
import glob
import html
import io
import logging
import math
import os
import shutil
import threading
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slipslide.errors import InputError
from slipslide.io.atomic import on_interrupt, temporary_of

#: File endings taken from a folder: the formats ``compensate`` reads (CSV, gzip'd CSV,
#: Parquet, MDF4: :mod:`slipslide.io.formats`), the longest first (an output's name drops it)
LOG_SUFFIXES = (".csv.gz", ".csv", ".parquet", ".mf4", ".mdf")
#: The axles file looked for beside each log when no ``axles=`` is given.
AXLES_NAME = "axles.toml"
#: The summary table's name in the output folder (``.parquet`` and ``.csv``).
SUMMARY_NAME = "summary"
REPORT_NAME = "report.html"
FORMATS = ("parquet", "csv")

_MISSING_DASK = (
    "more than one worker needs Dask: pip install 'slipslide[fleet]' "
    "(or run in this process with --workers 1)"
)


@dataclass(frozen=True, kw_only=True)
class CompensateOptions:
    """What ``slipslide compensate`` takes besides the log and the axles file.

    Attributes
    ----------
    settings_file : str, optional
        Settings TOML; overrides each axles file's ``[settings]``.
    method : str, optional
        Overrides the files' method (``--method``).
    preset : str, optional
        Starting settings (``--preset``).
    chunk_rows : int, optional
        Rows per chunk (``--chunk-rows``; 0: the whole log); by default a log runs by
        chunks when it would not fit in memory, as ``compensate``.
    """

    settings_file: str | None = None
    method: str | None = None
    preset: str | None = None
    chunk_rows: int | None = None

    def check(self) -> None:
        """Raise :class:`InputError` now for a bad settings file, method or preset.

        The same files are read again per log (an axles file's ``[settings]`` sits
        between the defaults and these), so a mistake here would fail every log.
        """
        from slipslide.fusion import FusionSettings
        from slipslide.io.config import per_axle_values, read_fusion_settings, read_settings
        from slipslide.settings import Settings

        if self.chunk_rows is not None and self.chunk_rows != 0 and self.chunk_rows < 2:
            raise InputError(
                f"must be 0 (the whole log) or at least 2, got {self.chunk_rows}",
                field="--chunk-rows",
            )
        values: dict[str, Any] = {}
        if self.settings_file:
            values.update(read_settings(self.settings_file))
        if self.method:
            values["method"] = self.method
        if self.preset:
            values["preset"] = self.preset
        Settings.from_mapping(per_axle_values(values), file=self.settings_file)
        if self.settings_file:
            FusionSettings.from_mapping(
                read_fusion_settings(self.settings_file), file=self.settings_file
            )


@dataclass(frozen=True, kw_only=True)
class Job:
    """One log of a batch: where it is, which axles file, where its output goes.

    Attributes
    ----------
    log : str
        The log file.
    axles : str or None
        The axles file; None when neither ``axles=`` nor ``axles.toml`` beside the log
        exists (the job then fails with that message).
    output : str
        The output file (Parquet or CSV by its ending).
    name : str
        The log's path below the inputs' common parent (what the summary shows).
    size_bytes : int
        The log's size, for the progress over bytes.
    """

    log: str
    axles: str | None
    output: str
    name: str
    size_bytes: int


@dataclass(frozen=True, kw_only=True)
class BatchResult:
    """What a batch did.

    Attributes
    ----------
    rows : list of dict
        One summary row per log, in the order of the inputs (the columns of
        ``summary.parquet``, :func:`summary_columns`).
    outputs : list of Path
        The files written besides the logs' outputs: the summary (and the report).
    elapsed_s : float
        Wall time of the whole batch, start-up of the cluster included, s.
    workers : str
        Where it ran (``"in process"``, ``"local cluster of N processes"``, the scheduler).
    leftovers : int
        Hidden temporaries that an interrupted batch had left beside this one's outputs,
        removed before it started (:func:`remove_leftovers`).
    """

    rows: list[dict[str, Any]]
    outputs: list[Path] = field(default_factory=list)
    elapsed_s: float = 0.0
    workers: str = ""
    leftovers: int = 0

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] != "ok"]

    @property
    def ok(self) -> bool:
        return not self.failed


# --- discovery and output paths -----------------------------------------------------------


def _is_pattern(text: str) -> bool:
    return any(c in text for c in "*?[")


def _walk(folder: Path, skip: Path | None) -> list[Path]:
    """Every log file below ``folder`` (hidden names, the output folder and the output
    folders of earlier batches, those with a ``summary.csv`` beside a ``summary.parquet``,
    skipped)."""
    found: list[Path] = []
    for root, dirs, files in os.walk(folder):
        here = Path(root)
        if here != folder and {"summary.csv", "summary.parquet"} <= set(files):
            dirs[:] = []  # an earlier batch's outputs: not logs
            continue
        dirs[:] = sorted(
            d
            for d in dirs
            if not d.startswith(".") and (skip is None or (here / d).resolve() != skip)
        )
        tables = [
            f for f in sorted(files) if not f.startswith(".") and f.lower().endswith(LOG_SUFFIXES)
        ]
        found.extend(here / f for f in _logs_of_a_run(tables))
    return found


def _logs_of_a_run(tables: list[str]) -> list[str]:
    """The log tables among one folder's ``tables``: all of them, but in a folder that
    ``slipslide simulate`` or ``demo`` wrote (a ``log.*`` beside a ``truth.*``) only its
    log: the truth, the true events and the demo's outputs there are not logs."""
    stems = {f.split(".", 1)[0].lower() for f in tables}
    if "log" in stems and "truth" in stems:
        return [f for f in tables if f.split(".", 1)[0].lower() == "log"]
    return tables


def _stem(name: str) -> str:
    """A log's name without its format's ending (``day.csv.gz`` -> ``day``)."""
    for ending in LOG_SUFFIXES:
        if name.lower().endswith(ending):
            return name[: -len(ending)]
    return Path(name).stem


def _below(path: Path, folder: Path | None) -> bool:
    return folder is not None and path.resolve().is_relative_to(folder)


def discover(inputs: Sequence[str], *, skip: str | Path | None = None) -> list[Path]:
    """The log files named by ``inputs``: files, folders (searched down) or glob patterns.

    Folders give every file ending in one of :data:`LOG_SUFFIXES`; patterns follow
    :func:`glob.glob` with ``**`` for any depth. Files below ``skip`` (the output folder)
    are left out of folders and patterns, so a second run does not take the first
    run's outputs for logs. Duplicates are dropped; the order is the inputs' order.

    Raises
    ------
    InputError
        An input that does not exist, a pattern that matches nothing, no log at all.
    """
    skip_dir = Path(skip).resolve() if skip is not None else None
    found: list[Path] = []
    for text in inputs:
        path = Path(text)
        if path.is_file():
            found.append(path)
        elif path.is_dir():
            if _below(path, skip_dir):
                raise InputError(
                    "is the output folder (-o) or inside it: the outputs would be written "
                    "among the logs (and taken for logs by the next run); give -o a folder "
                    "outside the inputs",
                    file=text,
                )
            logs = [p for p in _walk(path, skip_dir) if not _below(p, skip_dir)]
            if not logs:
                raise InputError(
                    f"no log files ({', '.join('*' + s for s in LOG_SUFFIXES)}) in this folder",
                    file=text,
                )
            found.extend(logs)
        elif _is_pattern(text):
            matches = [Path(m) for m in sorted(glob.glob(text, recursive=True))]
            logs = []
            for m in matches:
                if m.is_dir():
                    logs.extend(_walk(m, skip_dir))
                elif m.is_file():
                    logs.append(m)
            logs = [p for p in logs if not _below(p, skip_dir)]
            if not logs:
                raise InputError("no file matches this pattern", file=text)
            found.extend(logs)
        else:
            raise InputError("no such file or folder", file=text)
    seen: set[Path] = set()
    unique = []
    for p in found:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def plan(
    logs: Sequence[Path],
    outdir: str | Path,
    *,
    axles: str | Path | None = None,
    fmt: str = "parquet",
) -> list[Job]:
    """A :class:`Job` per log: its axles file and its output below ``outdir``.

    The output mirrors the log's folder below the common parent of all the logs'
    folders: ``runs/a/log.csv`` and ``runs/b/log.csv`` become ``OUTDIR/a/log.parquet``
    and ``OUTDIR/b/log.parquet``. The axles file is ``axles`` for every log, else
    ``axles.toml`` beside each log.

    Raises
    ------
    InputError
        ``axles`` missing; an unknown format; two logs that would write one output; an
        output that is a log or an axles file, or the summary.
    """
    if fmt not in FORMATS:
        raise InputError(f"unknown format (expected {' or '.join(FORMATS)})", field="format")
    if axles is not None and not Path(axles).is_file():
        raise InputError("no such axles file", file=str(axles))
    if not logs:
        raise InputError("no logs to compensate")
    out = Path(outdir)
    resolved = [p.resolve() for p in logs]
    parent = Path(os.path.commonpath([str(p.parent) for p in resolved]))
    reserved = {
        (out / f"{SUMMARY_NAME}.parquet").resolve(): "the summary",
        (out / f"{SUMMARY_NAME}.csv").resolve(): "the summary",
    }
    inputs = set(resolved)
    if axles is not None:
        inputs.add(Path(axles).resolve())
    jobs: list[Job] = []
    targets: dict[Path, str] = {}
    for log, real in zip(logs, resolved, strict=True):
        relative = real.relative_to(parent)
        target = out / relative.with_name(f"{_stem(relative.name)}.{fmt}")
        key = target.resolve()
        side = real.parent / AXLES_NAME
        axles_file = str(axles) if axles is not None else (str(side) if side.is_file() else None)
        if key in inputs:
            raise InputError(
                "refusing to overwrite an input file (choose another output folder)",
                file=str(target),
            )
        if key in reserved:
            raise InputError(f"this log's output would overwrite {reserved[key]}", file=str(log))
        if key in targets:
            raise InputError(
                f"{targets[key]} and {log} would both write {target} "
                "(same name, different format?)",
                file=str(log),
            )
        targets[key] = str(log)
        jobs.append(
            Job(
                log=str(log),
                axles=axles_file,
                output=str(target),
                name=relative.as_posix(),
                size_bytes=real.stat().st_size,
            )
        )
    return jobs


# --- the per-log job -----------------------------------------------------------------------


def _compensate_one(
    log_path: str, axles_path: str, options: CompensateOptions, out_path: str
) -> dict[str, Any]:
    """Compensate one log exactly as ``slipslide compensate`` does and write its output.

    This is the one place that calls the compensation; everything else in this module
    reads only the written columns and the per-axle summaries. Returns the log's
    summary (:func:`summarise`) with its ``warnings``.
    """
    from slipslide.chunked import compensate_if_big
    from slipslide.io.tables import write_table
    from slipslide.pipeline import compensate_log

    said: list[str] = []
    run = compensate_if_big(
        log_path, axles_path, out_path, settings_file=options.settings_file,
        method=options.method, preset=options.preset, chunk_rows=options.chunk_rows,
        warn=said.append,
    )  # fmt: skip
    if run is not None:  # by chunks, as compensate would: the output is written
        return summarise(
            ColumnFigures.of_file(out_path),
            run.axles,
            sample_rate_hz=run.sample_rate_hz,
            method=run.method,
            warnings=[*said, *run.warnings],
        )
    result = compensate_log(
        log_path,
        axles_path,
        settings_file=options.settings_file,
        method=options.method,
        preset=options.preset,
    )
    columns = result.columns()
    write_table(out_path, columns)
    return summarise(
        columns,
        result.summary(),
        sample_rate_hz=result.inputs.log.sample_rate_hz,
        method=result.inputs.method,
        warnings=[*said, *result.warnings],
    )


def _failed_row(job: Job, error: str) -> dict[str, Any]:
    return {
        "log": job.name,
        "input": job.log,
        "output": "",
        "axles_file": job.axles or "",
        "status": "failed",
        "error": error,
        "bytes": job.size_bytes,
        "warnings": 0,
        "elapsed_s": None,
    }


def run_job(job: Job, options: CompensateOptions) -> dict[str, Any]:
    """Run one job and return its summary row; never raises for a bad log.

    An :class:`InputError` becomes the row's ``error`` exactly as ``compensate`` would
    print it; any other exception (a bug, or the disk) is named by its type, so one log
    cannot stop the batch.
    """
    start = time.perf_counter()
    row = _failed_row(job, "")
    try:
        if job.axles is None:
            raise InputError(
                f"no axles file: give --axles or put {AXLES_NAME} beside the log", file=job.log
            )
        Path(job.output).parent.mkdir(parents=True, exist_ok=True)
        summary = _compensate_one(job.log, job.axles, options, job.output)
    except InputError as exc:
        row["error"] = str(exc)
    except OSError as exc:
        name = getattr(exc, "filename", None)
        row["error"] = f"{name}: {exc.strerror or exc}" if name else str(exc)
    except Exception as exc:  # one log never stops the batch
        row["error"] = f"{job.log}: unexpected {type(exc).__name__}: {exc}".splitlines()[0]
    else:
        row.update(summary)
        row["status"] = "ok"
        row["output"] = job.output
    row["elapsed_s"] = time.perf_counter() - start
    return row


# --- the summary -----------------------------------------------------------------------------

#: Fused train odometry output columns (ALGORITHM.md section 8), read when present.
TRAIN_COLUMNS = ("train_distance_m", "train_distance_lo_m", "train_distance_hi_m")


@dataclass(frozen=True)
class ColumnFigures:
    """What a log's summary row takes from its output columns.

    Attributes
    ----------
    samples : int
    last : dict of str to float or None
        Each column's last value (None for an empty log).
    share : dict of str to float or None
        Each ``*_used`` / ``*_slip`` column's share of nonzero samples.
    """

    samples: int
    last: dict[str, float | None]
    share: dict[str, float | None]

    @staticmethod
    def of(columns: Mapping[str, Any]) -> ColumnFigures:
        """The figures of columns held in memory."""
        import numpy as np

        samples = len(columns["time_s"])
        last = {k: (float(v[-1]) if len(v) else None) for k, v in columns.items()}
        share = {
            k: (float(np.count_nonzero(np.asarray(v)) / samples) if samples else None)
            for k, v in columns.items()
            if k.endswith(("_used", "_slip"))
        }
        return ColumnFigures(samples, last, share)

    @staticmethod
    def of_file(path: str | Path) -> ColumnFigures:
        """The figures of a written output, read batch by batch (bounded memory: a big
        log compensated by chunks is never held whole)."""
        import numpy as np

        from slipslide.io.formats import output_format

        if output_format(path) == "parquet":
            import pyarrow.parquet as pq

            pf = pq.ParquetFile(str(path))
            names = pf.schema_arrow.names
            batches: Any = pf.iter_batches(batch_size=1 << 18)
        else:
            import pyarrow.csv as pacsv

            batches = pacsv.open_csv(str(path))
            names = batches.schema.names
        counted = [n for n in names if n.endswith(("_used", "_slip"))]
        samples = 0
        nonzero = dict.fromkeys(counted, 0)
        last: dict[str, float | None] = dict.fromkeys(names)
        for batch in batches:
            rows = batch.num_rows
            if rows == 0:
                continue
            samples += rows
            for n in names:
                column = batch.column(n)
                value = column[rows - 1].as_py()
                last[n] = None if value is None else float(value)
                if n in nonzero:
                    nonzero[n] += int(np.count_nonzero(column.to_numpy(zero_copy_only=False)))
        share: dict[str, float | None] = {
            n: (nonzero[n] / samples if samples else None) for n in counted
        }
        return ColumnFigures(samples, last, share)


def summarise(
    columns: Mapping[str, Any] | ColumnFigures,
    axles: Mapping[str, Mapping[str, Any]],
    *,
    sample_rate_hz: float,
    method: str,
    warnings: Sequence[str] = (),
) -> dict[str, Any]:
    """One log's summary row from its output columns and per-axle summaries.

    Parameters
    ----------
    columns : mapping or ColumnFigures
        The output columns as written (``time_s``, ``<axle>_distance_m``, ...; with the
        fused method also ``train_distance_m`` and its bounds, ``<axle>_used`` and
        ``<axle>_state``), or their figures (:meth:`ColumnFigures.of_file`).
    axles : mapping
        Per axle its summary (``CompensatedLog.summary()``): ``intervals`` and
        ``accepted`` (when the method has them), with the fusion ``dead``.
    sample_rate_hz : float
    method : str
    warnings : sequence of str

    Returns
    -------
    dict
        ``samples, sample_rate_hz, duration_s, method``, the train distance and its
        bounds (None without fused columns), ``axles_never_used`` (never used for the
        train: dead or anomalous throughout, and also a driven axle beside free-rolling
        ones that stay adhered, the reference) and
        ``axles_dead`` and ``axles_faulty`` (comma-separated; None without fused columns;
        faulty: a free-rolling sensor counting spurious pulses, docs/fusion.md Step 3 rule
        0b), ``slip_share``
        (the largest per-axle share), ``warnings`` (count) and ``warning_text``, and per
        axle ``<axle>_distance_raw_m``, ``<axle>_distance_m``, ``<axle>_intervals``,
        ``<axle>_accepted``, ``<axle>_slip_share`` (share of samples inside an interval,
        or not used by the fusion) and ``<axle>_used_share`` (fused only).
    """
    figures = columns if isinstance(columns, ColumnFigures) else ColumnFigures.of(columns)
    samples = figures.samples
    row: dict[str, Any] = {
        "samples": samples,
        "sample_rate_hz": float(sample_rate_hz),
        "duration_s": samples / sample_rate_hz,
        "method": method,
    }
    for name in TRAIN_COLUMNS:
        row[name] = figures.last.get(name)
    fused = any(f"{a}_used" in figures.share for a in axles)
    never_used, dead, faulty, shares = [], [], [], []
    per_axle: dict[str, Any] = {}
    for name, s in axles.items():
        per_axle[f"{name}_distance_raw_m"] = figures.last[f"{name}_distance_raw_m"]
        per_axle[f"{name}_distance_m"] = figures.last[f"{name}_distance_m"]
        per_axle[f"{name}_intervals"] = s.get("intervals")
        per_axle[f"{name}_accepted"] = s.get("accepted")
        used = figures.share.get(f"{name}_used")
        if f"{name}_slip" in figures.share:
            slip = figures.share[f"{name}_slip"]
        else:
            slip = None if used is None else 1.0 - used
        per_axle[f"{name}_slip_share"] = slip
        if fused:
            per_axle[f"{name}_used_share"] = used
        if slip is not None:
            shares.append(slip)
        if used == 0.0:
            never_used.append(name)
        if s.get("dead"):
            dead.append(name)
        if s.get("faulty"):
            faulty.append(name)
    row["axles_never_used"] = ", ".join(never_used) if fused else None
    row["axles_dead"] = ", ".join(dead) if any("dead" in s for s in axles.values()) else None
    row["axles_faulty"] = ", ".join(faulty) if any("faulty" in s for s in axles.values()) else None
    row["slip_share"] = max(shares) if shares else None
    row["warnings"] = len(warnings)
    row["warning_text"] = " | ".join(warnings)
    row["_warnings"] = list(warnings)
    row.update(per_axle)
    return row


#: The summary's first columns in this order; per-axle columns follow, axles in the order
#: first seen. ``error`` is empty for a log that succeeded.
LEADING_COLUMNS = (
    "log",
    "status",
    "error",
    "duration_s",
    *TRAIN_COLUMNS,
    "axles_never_used",
    "axles_dead",
    "axles_faulty",
    "slip_share",
    "warnings",
    "elapsed_s",
    "samples",
    "sample_rate_hz",
    "method",
    "bytes",
    "input",
    "output",
    "axles_file",
    "warning_text",
)


def summary_columns(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[Any]]:
    """The summary table: one column per key of any row, None where a row lacks it.

    Keys that start with ``_`` (the warnings as a list) stay out of the table.

    Examples
    --------
    >>> rows = [{"log": "a.csv", "status": "ok", "a1_distance_m": 12.5},
    ...         {"log": "b.csv", "status": "failed", "error": "b.csv: empty file"}]
    >>> columns = summary_columns(rows)
    >>> columns["log"], columns["a1_distance_m"], columns["error"]
    (['a.csv', 'b.csv'], [12.5, None], [None, 'b.csv: empty file'])
    """
    names = list(LEADING_COLUMNS)
    for r in rows:
        names.extend(k for k in r if k not in names and not k.startswith("_"))
    columns: dict[str, Any] = {}
    for n in names:
        values = [r.get(n) for r in rows]
        # a column no log has (the fused ones with another method) keeps its type
        columns[n] = values if any(v is not None for v in values) else _empty(n, len(rows))
    return columns


def _empty(name: str, size: int) -> Any:
    import pyarrow as pa

    if name.endswith(("_m", "_s", "_share", "_hz")):
        kind = pa.float64()
    elif name.endswith(("_intervals", "_accepted", "samples", "warnings", "bytes")):
        kind = pa.int64()
    else:
        kind = pa.string()
    return pa.nulls(size, kind)


def _remove_empty_folders(
    rows: Sequence[Mapping[str, Any]], jobs: Sequence[Job], out: Path
) -> None:
    """The output folders of failed logs that stayed empty, up to ``out`` (once every log
    is done: a folder a failed log made may be another's that is still being written)."""
    failed = {row["input"] for row in rows if row["status"] != "ok"}
    for job in jobs:
        if job.log not in failed:
            continue
        folder = Path(job.output).parent
        while folder != out and folder.is_relative_to(out):
            try:
                folder.rmdir()  # only an empty one
            except OSError:
                break
            folder = folder.parent


def write_summary(rows: Sequence[Mapping[str, Any]], outdir: str | Path) -> list[Path]:
    """Write ``summary.parquet`` and ``summary.csv`` into ``outdir`` (atomically)."""
    from slipslide.io.tables import write_table

    columns = summary_columns(rows)
    paths = [Path(outdir) / f"{SUMMARY_NAME}.parquet", Path(outdir) / f"{SUMMARY_NAME}.csv"]
    for p in paths:
        write_table(p, columns)
    return paths


# --- the report ------------------------------------------------------------------------------


def _fmt(value: Any, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def logs_word(n: int) -> str:
    """ "log" for one, "logs" for any other number (the batch's lines and report)."""
    return "log" if n == 1 else "logs"


def write_report(result: BatchResult, outdir: str | Path) -> Path:
    """A one-page HTML overview: totals, the slip/slide share per log, a row per log.

    The figure (:func:`slipslide.plotting.plot_fleet_slip_share`) is embedded, so the
    page is one file.
    """
    import base64

    from slipslide import plotting
    from slipslide.io.atomic import write_text_atomic

    rows = result.rows
    axle_names: list[str] = []
    for r in rows:
        axle_names.extend(
            k.removesuffix("_slip_share")
            for k in r
            if k.endswith("_slip_share") and k != "slip_share"
        )
    axle_names = list(dict.fromkeys(axle_names))
    shares = {a: [r.get(f"{a}_slip_share") for r in rows] for a in axle_names}
    fig = plotting.plot_fleet_slip_share(
        [r["log"] for r in rows], shares, failed=[r["status"] != "ok" for r in rows]
    )
    png = io.BytesIO()
    fig.savefig(png, dpi=100, format="png")
    image = base64.b64encode(png.getvalue()).decode("ascii")

    ok = [r for r in rows if r["status"] == "ok"]
    hours = sum(r.get("duration_s") or 0.0 for r in ok) / 3600
    train = [r["train_distance_m"] for r in ok if r.get("train_distance_m") is not None]
    head = ["log", "status", "duration, s", "train distance, m", "slip/slide share"]
    head += [f"{a} raw / comp., m" for a in axle_names]
    head += ["warnings", "time, s", "error"]
    body = []
    for r in rows:
        cells = [
            r["log"],
            r["status"],
            _fmt(r.get("duration_s")),
            _fmt(r.get("train_distance_m"), 2),
            _fmt(None if r.get("slip_share") is None else 100 * r["slip_share"], 2) + " %"
            if r.get("slip_share") is not None
            else "",
        ]
        for a in axle_names:
            raw, comp = r.get(f"{a}_distance_raw_m"), r.get(f"{a}_distance_m")
            cells.append(f"{_fmt(raw, 2)} / {_fmt(comp, 2)}" if raw is not None else "")
        cells += [_fmt(r.get("warnings")), _fmt(r.get("elapsed_s"), 2), r.get("error") or ""]
        cls = "" if r["status"] == "ok" else ' class="failed"'
        body.append(
            f"<tr{cls}>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>"
        )
    totals = (
        f"{len(rows)} {logs_word(len(rows))}: {len(ok)} compensated, "
        f"{len(rows) - len(ok)} failed; "
        f"{hours:.2f} h of logs"
        + (f", {sum(train) / 1000:.2f} km of fused train distance" if train else "")
        + f"; {result.elapsed_s:.1f} s on {html.escape(result.workers)}."
    )
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>slipslide fleet report</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; }}
table {{ border-collapse: collapse; font-size: 0.85em; }}
td, th {{ border: 1px solid #ccc; padding: 2px 6px; text-align: right; }}
td:first-child, td:nth-child(2), td:last-child {{ text-align: left; }}
tr.failed {{ background: #fdd; }}
</style></head><body>
<h1>slipslide fleet report</h1>
<p>{totals}</p>
<img alt="slip/slide share per log" src="data:image/png;base64,{image}">
<p>Slip/slide share: the share of samples inside an identified slip/slide interval (or
not used by the fused odometry), per axle; the bar is the largest axle's.</p>
<table><tr>{"".join(f"<th>{html.escape(h)}</th>" for h in head)}</tr>
{chr(10).join(body)}
</table></body></html>
"""
    path = Path(outdir) / REPORT_NAME
    write_text_atomic(path, page)
    return path


# --- execution -------------------------------------------------------------------------------


def remove_leftovers(jobs: Sequence[Job]) -> int:
    """Remove the hidden temporaries beside the outputs of ``jobs`` (``.NAME.XXXXXXXX.part``
    and ``.tmp`` folders of those outputs' names) and return how many there were.

    A process removes its own temporaries when it is interrupted; a batch's Dask workers
    are other processes, killed or still running when the batch is interrupted, and what
    they were writing stays. The batch removes it when interrupted (after stopping its
    workers) and before it starts: an interrupted batch leaves nothing the next one keeps.
    """
    names: dict[Path, set[str]] = {}
    for job in jobs:
        out = Path(job.output)
        names.setdefault(out.parent, set()).add(out.name)
    removed = 0
    for folder, wanted in names.items():
        with contextlib.suppress(OSError):
            for entry in list(folder.iterdir()):
                if temporary_of(entry.name) in wanted and entry.is_dir():
                    shutil.rmtree(entry, ignore_errors=True)
                    removed += 1
    return removed


def _stop_workers(client: Any, futures: Sequence[Any], cluster: Any | None) -> None:
    """On an interrupt: a local ``cluster``'s worker processes killed, its nannies (in this
    process) first told not to start new ones (a worker started as this process exits
    finds its parent gone and prints a traceback); on an existing cluster (no ``cluster``)
    this batch's tasks cancelled: those already running there go on (Dask does not stop
    a running task); what they were writing is removed after this, and one that had not
    begun writing may still write its output, whole."""
    if cluster is not None:
        import psutil  # (a dependency of distributed)

        nannies = list(cluster.workers.values())
        for nanny in nannies:
            with contextlib.suppress(Exception):
                nanny.close_gracefully(reason="slipslide: interrupted")
        own = os.getpid()
        for nanny in nannies:
            with contextlib.suppress(Exception):
                worker = psutil.Process(nanny.pid)
                if worker.ppid() == own:  # (only this process's own children)
                    worker.kill()
        return
    cancel = threading.Thread(target=lambda: client.cancel(list(futures), force=True), daemon=True)
    cancel.start()
    cancel.join(2.0)  # (a scheduler that does not answer: go on)


def _start_resource_tracker() -> None:
    """Start multiprocessing's resource tracker here, before the local cluster does.

    The thread that starts it leaves SIGINT and SIGTERM unblocked (the standard library
    blocks them around the start, then unblocks them), and the cluster would start it
    from its event loop's thread: a signal would then end the process there, at once and
    without removing anything, where :func:`slipslide.io.atomic.removed_on_signal` has
    them blocked in every thread to remove the temporaries first. Started here, this
    thread's signal mask is put back as it was. The tracker process is started without
    its warning of "leaked" semaphores at shutdown: on an interrupt the workers are
    killed (:func:`_stop_workers`) and the tracker removes what they held; that is not
    the user's to see.
    """
    import signal
    import sys
    from multiprocessing import resource_tracker

    mask = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    quiet = "ignore:resource_tracker:UserWarning"  # (given to the tracker as -W)
    sys.warnoptions.append(quiet)
    try:
        resource_tracker.ensure_running()
    finally:
        sys.warnoptions.remove(quiet)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise InputError(_MISSING_DASK) from None
    return distributed


def _warm_up() -> None:
    """Compensate a tiny log end to end: imports, compiled kernels, reader and writer.

    Run on every worker once the cluster is up, so that the time taken in the summary
    is the log's own, not the worker's start-up (3-8 s on a busy 2-core machine).
    """
    import tempfile

    import numpy as np

    from slipslide.io.tables import write_table

    with tempfile.TemporaryDirectory(prefix="slipslide-warm-") as tmp:
        folder = Path(tmp)
        n = 2000
        write_table(
            folder / "log.csv",
            {"time_s": np.arange(n) / 100.0, "a": np.arange(n, dtype=np.int64) // 4},
        )
        (folder / AXLES_NAME).write_text(
            "sample_rate_hz = 100.0\n[axles.a]\ncircumference_m = 3.0\n"
        )
        with contextlib.suppress(InputError):
            _compensate_one(
                str(folder / "log.csv"),
                str(folder / AXLES_NAME),
                CompensateOptions(),
                str(folder / "out.parquet"),
            )


def _in_process(
    jobs: Sequence[Job], options: CompensateOptions, on_done: Callable[[dict[str, Any]], None]
) -> list[dict[str, Any]]:
    rows = []
    for job in jobs:
        row = run_job(job, options)
        on_done(row)
        rows.append(row)
    return rows


def _on_client(
    client: Any,
    jobs: Sequence[Job],
    options: CompensateOptions,
    on_done: Callable[[dict[str, Any]], None],
    submitted: list[Any],
    stopping: threading.Event,
) -> list[dict[str, Any]]:
    """The jobs on a Dask client, ``submitted`` given their futures as they are made
    (``stopping``: set by an interrupt, which cancels them)."""
    distributed = _distributed()
    # the biggest logs first: the last task to finish is a small one
    order = sorted(range(len(jobs)), key=lambda i: -jobs[i].size_bytes)
    batch_id = uuid.uuid4().hex[:12]  # unique on a shared cluster: equal keys share results
    futures = {}
    for i in order:
        future = client.submit(
            run_job, jobs[i], options, pure=False, key=f"slipslide-{batch_id}-{i}"
        )
        submitted.append(future)
        futures[future] = i
    rows: list[dict[str, Any] | None] = [None] * len(jobs)
    for future in distributed.as_completed(futures):
        i = futures[future]
        if stopping.is_set() and future.cancelled():  # (not a failed log: the batch stops)
            continue
        try:
            row = future.result()
        except Exception as exc:  # the worker died (memory, a crash): that log failed
            job = jobs[i]
            row = _failed_row(
                job, f"{job.log}: the worker failed: {type(exc).__name__}: {exc}".splitlines()[0]
            )
        rows[i] = row
        on_done(row)
    return [r for r in rows if r is not None]


def batch(
    inputs: Sequence[str],
    outdir: str | Path,
    *,
    axles: str | None = None,
    options: CompensateOptions | None = None,
    fmt: str = "parquet",
    workers: int | None = None,
    scheduler: str | None = None,
    report: bool = False,
    on_start: Callable[[list[Job], str], None] | None = None,
    on_done: Callable[[dict[str, Any]], None] | None = None,
) -> BatchResult:
    """Compensate every log of ``inputs`` and write the outputs, the summary (and report).

    Parameters
    ----------
    inputs : sequence of str
        Files, folders and glob patterns (:func:`discover`).
    outdir : str or Path
        Output folder (created); outputs mirror the inputs' folders (:func:`plan`).
    axles : str, optional
        The axles file for every log; else ``axles.toml`` beside each log.
    options : CompensateOptions, optional
        Settings file, method and preset, as for ``compensate``.
    fmt : {"parquet", "csv"}
    workers : int, optional
        1: in this process, without Dask. N > 1: a local Dask cluster of N processes.
        Default: a local cluster with one process per core.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``); not with ``workers``.
    report : bool
        Also write ``report.html`` (:func:`write_report`).
    on_start : callable, optional
        ``on_start(jobs, where)`` once the jobs are planned and the workers are up.
    on_done : callable, optional
        ``on_done(row)`` as each log finishes, in the order they finish.

    Raises
    ------
    InputError
        Problems with the batch itself (see the module docstring); a bad log is a
        failed row instead.

    Notes
    -----
    The local cluster starts its worker processes by ``spawn``: a script that calls this
    with more than one worker needs the ``if __name__ == "__main__":`` guard.
    """
    start = time.perf_counter()
    options = options or CompensateOptions()
    if workers is not None and workers < 1:
        raise InputError("must be at least 1", field="workers")
    if workers is not None and scheduler is not None:
        raise InputError("give --workers or --scheduler, not both", field="scheduler")
    options.check()
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", file=str(out))
    jobs = plan(discover(inputs, skip=out), out, axles=axles, fmt=fmt)
    done = on_done or (lambda row: None)
    leftovers = remove_leftovers(jobs)
    if workers == 1:
        out.mkdir(parents=True, exist_ok=True)
        where = "1 worker in process"
        _warm_up()  # as on a cluster: the first log's time is its own
        if on_start:
            on_start(jobs, where)
        rows = _in_process(jobs, options, done)
    else:
        distributed = _distributed()
        out.mkdir(parents=True, exist_ok=True)
        with contextlib.ExitStack() as stack:
            cluster: Any = None  # (a local one)
            if scheduler is not None:
                try:
                    client = stack.enter_context(distributed.Client(scheduler, timeout=20))
                except OSError as exc:
                    raise InputError(
                        f"cannot reach the Dask scheduler: {exc}", field="scheduler"
                    ) from None
                where = f"the Dask cluster at {scheduler}"
            else:
                import dask

                _start_resource_tracker()
                n = workers or os.cpu_count() or 1
                # the workers' statistical profiler (for a dashboard nobody here watches)
                # takes the GIL every 10 ms: about a tenth of their CPU time in the benchmark
                stack.enter_context(dask.config.set({"distributed.worker.profile.enabled": False}))
                cluster = stack.enter_context(
                    distributed.LocalCluster(
                        n_workers=n,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=":0",  # a free port: never "8787 in use"
                        silence_logs=logging.ERROR,  # no "worker still alive" at close
                    )
                )
                client = stack.enter_context(distributed.Client(cluster))
                where = f"a local Dask cluster of {n} processes"
            submitted: list[Any] = []
            stopping = threading.Event()

            def interrupted() -> None:
                stopping.set()
                _stop_workers(client, submitted, cluster)
                remove_leftovers(jobs)

            stack.enter_context(on_interrupt(interrupted))
            client.run(_warm_up)
            if on_start:
                on_start(jobs, where)
            rows = _on_client(client, jobs, options, done, submitted, stopping)
    _remove_empty_folders(rows, jobs, out)
    paths = write_summary(rows, out)
    result = BatchResult(
        rows=rows,
        outputs=paths,
        elapsed_s=time.perf_counter() - start,
        workers=where,
        leftovers=leftovers,
    )
    if report:
        paths.append(write_report(result, out))
    return result
