"""Refuse a log that would not fit in memory, up front, instead of being killed half-way.

The number of rows is estimated from the file (the size over the mean length of its first
lines for CSV, the metadata for Parquet); the memory a run needs is that times the bytes
per sample: :data:`READ_BYTES_PER_COLUMN` for each column read, plus what the caller will
need (``slipslide compensate``: :func:`run_bytes_per_sample`). The memory available is
the smallest of ``MemAvailable`` (``/proc/meminfo``), the cgroup's limit less its use,
and the address-space limit (``ulimit -v``); unknown on other systems (no check).

``compensate`` goes by chunks by itself (:mod:`slipslide.chunked`) when the whole-log
path would need more than :data:`CHUNKED_ABOVE_BYTES` (:func:`chunk_rows_for`); the
chunked path's need (:func:`chunked_bytes`: the time column while the rate is measured, or
one chunk's working arrays) is checked up front the same way (:func:`check_chunked_memory`).
"""

from __future__ import annotations

import os
import resource
import struct
from pathlib import Path

from slipslide.errors import InputError
from slipslide.io import formats

#: Bytes held per sample and column read: the column (8) plus the row number (8) shared by
#: the columns and the checks' differences; ``benchmarks/memory.py`` measured 11.6 on a
#: 171 MB, 3-column CSV (291 MB beyond the imports for 8.3 M rows); rounded up.
READ_BYTES_PER_COLUMN = 16
#: Bytes per sample and axle of ``slipslide compensate`` beyond reading: the result's
#: seven arrays, the unwrapped counts, the kernel's output table and the output being
#: written; measured 40 (663 MB more than reading for 8.3 M rows and 2 axles); x1.5.
RUN_BYTES_PER_SAMPLE_PER_AXLE = 60
#: Share of the available memory a run may plan to use.
HEADROOM = 0.8


def run_bytes_per_sample(axles: int, *, fused: bool = False) -> float:
    """Memory ``slipslide compensate`` needs per sample beyond reading, bytes (``fused``:
    with the fused odometry, :data:`FUSION_BYTES_PER_SAMPLE_PER_AXLE` more per axle)."""
    extra = FUSION_BYTES_PER_SAMPLE_PER_AXLE if fused else 0
    return (RUN_BYTES_PER_SAMPLE_PER_AXLE + extra) * axles


def available_bytes() -> int | None:
    """Memory this process can still use, bytes, or None when unknown."""
    limits: list[int] = []
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    limits.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    try:
        cg = Path("/sys/fs/cgroup")
        limit = (cg / "memory.max").read_text().strip()
        if limit != "max":
            used = int((cg / "memory.current").read_text().strip())
            limits.append(max(int(limit) - used, 0))
    except (OSError, ValueError):
        pass
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        limits.append(max(soft - _address_space_used(), 0))
    return min(limits) if limits else None


def _address_space_used() -> int:
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def estimate_rows(path: Path, columns: int) -> int:
    """Rows of a log file, estimated without reading it all."""
    kind = formats.input_format(path)
    size = path.stat().st_size
    if kind == "parquet":
        import pyarrow.parquet as pq

        try:
            return int(pq.ParquetFile(path).metadata.num_rows)
        except Exception:  # unreadable: the reader says why
            return 0
    if kind == "mdf":
        return size // (8 * (columns + 1))
    if kind == "csv.gz":
        size = _gzip_size(path, size)
    try:
        with formats.open_binary(path) as fh:
            fh.readline(1 << 20)
            sample = fh.read(1 << 16)
    except (OSError, EOFError):
        return 0
    lines = sample.count(b"\n")
    if not lines:
        return 1
    return int(size / (len(sample) / lines)) + 1


def _gzip_size(path: Path, compressed: int) -> int:
    """The uncompressed size from the gzip trailer (modulo 4 GiB), at least 4x compressed."""
    try:
        with path.open("rb") as fh:
            fh.seek(-4, os.SEEK_END)
            (isize,) = struct.unpack("<I", fh.read(4))
    except (OSError, struct.error):
        isize = 0
    return max(isize, 4 * compressed)


def check_memory(path: Path, axles: int, bytes_per_sample: float | None = None) -> None:
    """Refuse a log whose estimated need exceeds :data:`HEADROOM` of what is available."""
    available = available_bytes()
    if available is None:
        return
    rows = estimate_rows(path, axles)
    per_sample = READ_BYTES_PER_COLUMN * (axles + 1) + (bytes_per_sample or 0.0)
    needed = rows * per_sample
    if needed > HEADROOM * available:
        raise InputError(
            f"about {rows:,} rows would need about {_size(needed)} of memory and "
            f"{_size(available)} is available: refusing before running out; split the log "
            "(or compensate fewer axles at a time)",
            file=str(path),
        )


#: Bytes per sample and axle of the fused odometry over the whole log (its passes' and the
#: smoother's arrays): ``benchmarks/memory.py --sim-gb 0.1 --whole`` measured 237
#: (3.0 GB beyond the imports for 3.2 M rows x 4 axles); the forward observers' outputs
#: kept for the passes (:func:`slipslide.fusion.fuse`, in the buffer of the smoother's
#: outputs) added about 4 (peak RSS 1251 -> 1284 MB on ``benchmarks/throughput.py``'s
#: 2.16 M rows x 4 axles).
FUSION_BYTES_PER_SAMPLE_PER_AXLE = 245
#: Samples the chunked path processes at a time by default (:mod:`slipslide.io.chunks`).
DEFAULT_CHUNK_ROWS = 1 << 18
#: Whole-log runs whose estimated need is above this (and above twice the file) go by
#: chunks (:mod:`slipslide.chunked`), as do runs that would not fit in the memory available.
#: 4 GiB keeps a 6 h x 4 axle log (2.6 GB estimated) on the faster whole-log path: the
#: chunked fusion took 5.5 s there against 4.6 s whole (pyarrow reads it in 0.17 s).
CHUNKED_ABOVE_BYTES = 4 << 30
#: Bytes per sample the chunked path holds over the whole log while it measures the rate
#: (:func:`slipslide.io.chunks.scan_log`): the times and their steps (8 each), the median's
#: mask and two copies of the steps; then the times and the periods of the steps.
CHUNKED_BYTES_PER_SAMPLE = 34
#: Bytes per sample of a chunk and axle (the passes' arrays, the samples held), and per
#: sample beyond the axles: ``benchmarks/memory.py --sim-gb 0.1`` measured about 1030 per
#: sample of a chunk of the fusion with 4 axles (540 MB beyond the imports for chunks of
#: 524288 rows), 460 for the paper's method.
CHUNK_BYTES_PER_SAMPLE_PER_AXLE = 220
CHUNK_BYTES_PER_SAMPLE = 200


def whole_log_bytes(path: Path, axles: int, *, fused: bool = True) -> float:
    """Estimated memory of ``slipslide compensate`` over the whole log in memory, bytes
    (``fused``: the fused odometry on top of the per-axle observers)."""
    rows = estimate_rows(path, axles)
    return rows * (READ_BYTES_PER_COLUMN * (axles + 1) + run_bytes_per_sample(axles, fused=fused))


def chunked_bytes(rows: int, axles: int, chunk_rows: int) -> float:
    """Estimated memory of the chunked path over ``rows`` rows (beyond the imports), bytes."""
    chunk = min(rows, chunk_rows) * (
        CHUNK_BYTES_PER_SAMPLE + CHUNK_BYTES_PER_SAMPLE_PER_AXLE * axles
    )
    return max(rows * CHUNKED_BYTES_PER_SAMPLE, chunk)


def chunk_rows_for(
    log_path: str | Path, axles_path: str | Path, *, fused: bool = True
) -> int | None:
    """The chunk size ``compensate`` takes by itself for a log: the default chunk when the
    whole-log path would need more than :data:`CHUNKED_ABOVE_BYTES` and more than twice
    the file, or more than the memory available allows (:func:`big_log_bytes`), else
    None (the whole-log path)."""
    path = Path(log_path)
    try:
        if not path.is_file():
            return None
    except (InputError, OSError):
        return None
    return DEFAULT_CHUNK_ROWS if big_log_bytes(log_path, axles_path, fused=fused) else None


def big_log_bytes(
    log_path: str | Path, axles_path: str | Path, *, fused: bool = True
) -> float | None:
    """The whole-log path's estimated need for a log too big for it (the test of
    :func:`chunk_rows_for`), bytes, else None (also when the files are unreadable: the
    whole-log path names the problem)."""
    from slipslide.io.config import read_axles

    path = Path(log_path)
    try:
        if not path.is_file():
            return None
        axles = len(read_axles(str(axles_path)).axles)
        need = whole_log_bytes(path, axles, fused=fused)
    except (InputError, OSError):
        return None
    if need > max(CHUNKED_ABOVE_BYTES, 2 * path.stat().st_size):
        return need
    available = available_bytes()
    if available is not None and need > HEADROOM * available:
        return need  # the whole log would not fit: by chunks, not refused
    return None


def check_chunked_memory(path: Path, axles: int, chunk_rows: int) -> None:
    """Refuse up front a chunked run whose estimated need exceeds :data:`HEADROOM` of
    what is available."""
    available = available_bytes()
    if available is None:
        return
    rows = estimate_rows(path, axles)
    needed = chunked_bytes(rows, axles, chunk_rows)
    if needed > HEADROOM * available:
        raise InputError(
            f"about {rows:,} rows read by chunks of {chunk_rows:,} would need about "
            f"{_size(needed)} of memory and {_size(available)} is available: refusing "
            "before running out; split the log (or use a smaller --chunk-rows)",
            file=str(path),
        )


#: Bytes per message row that reading a log of speed channels only holds at its peak
#: (:func:`slipslide.io.speeds.read_speed_log`: the messages, their checks and the grid),
#: and per channel: ``benchmarks/memory.py --speed-mb 200 --mdf`` measured 112 beyond the
#: imports for a CSV of 2 channels (11.8 M rows), 90 per message for its MDF4; x1.07.
SPEED_READ_BYTES_PER_ROW = 40
SPEED_READ_BYTES_PER_ROW_PER_CHANNEL = 40
#: Bytes an MDF4 file takes per message at least (a 2-byte value and its 8-byte time
#: stamp), for the messages it may hold.
MDF_BYTES_PER_MESSAGE = 10


def check_speed_read_memory(path: Path, channels: int) -> None:
    """Refuse up front a log of speed channels only whose reading as a whole (its message
    stream in memory, :data:`SPEED_READ_BYTES_PER_ROW`) would exceed :data:`HEADROOM` of
    what is available: by chunks, a stream the chunked reading leaves to the whole one
    (:mod:`slipslide.io.messages`)."""
    available = available_bytes()
    if available is None:
        return
    if formats.input_format(path) == "mdf":
        rows = path.stat().st_size // MDF_BYTES_PER_MESSAGE
    else:
        rows = estimate_rows(path, channels)
    per_row = SPEED_READ_BYTES_PER_ROW + SPEED_READ_BYTES_PER_ROW_PER_CHANNEL * channels
    needed = rows * per_row
    if needed > HEADROOM * available:
        raise InputError(
            f"about {rows:,} speed messages would need about {_size(needed)} of memory to "
            f"read (the messages are read whole) and {_size(available)} is available: "
            "refusing before running out; split the log",
            file=str(path),
        )


def _size(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} TB"
