"""Write columns as CSV, gzip'd CSV or Parquet (by the file name), atomically, with pyarrow.

The format is the name's ending (:func:`slipslide.io.formats.output_format`): ``.csv``,
``.csv.gz`` or ``.parquet``; any other ending is refused before anything is written.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np


def write_table(path: str | Path, columns: Mapping[str, Any]) -> None:
    """Write ``columns`` (name -> array or list) to ``path`` in the format its name says.

    Parquet files are written uncompressed but for the one-byte integer columns
    (:func:`_codecs`), without dictionary encoding, with statistics for ``time_s`` only,
    and with non-nullable fields for columns that hold no null: measured floats barely
    compress (snappy saves about 10 %), and each of those choices roughly halves the
    writer's CPU time (``benchmarks/throughput.py``). Pyarrow writes the file itself
    (:func:`_parquet_sink`) in pages of up to 1 MiB (:func:`_page_options`).
    """
    import pyarrow as pa

    from slipslide.io.atomic import write_atomic
    from slipslide.io.formats import output_format

    kind = output_format(path)
    arrays = {name: _arrow(values) for name, values in columns.items()}
    schema = pa.schema(
        [
            pa.field(name, a.type, nullable=a.null_count > 0 or pa.types.is_null(a.type))
            for name, a in arrays.items()
        ]
    )
    table = pa.Table.from_arrays(list(arrays.values()), schema=schema)

    def write(tmp: Path) -> None:
        if kind == "parquet":
            import pyarrow.parquet as pq

            stats = [n for n in ("time_s",) if n in arrays]
            with _parquet_sink(tmp) as sink:
                pq.write_table(
                    table,
                    sink,
                    compression=_codecs(arrays),
                    use_dictionary=False,
                    write_statistics=stats or False,
                    **_page_options(),
                )
        else:
            import pyarrow.csv as pacsv

            options = pacsv.WriteOptions(quoting_style="needed")
            with _opened(tmp) as file:
                if kind == "csv.gz":
                    with pa.CompressedOutputStream(file, "gzip") as stream:
                        pacsv.write_csv(table, stream, options)
                else:
                    pacsv.write_csv(table, file, options)

    write_atomic(path, write)


def _codecs(arrays: Mapping[str, Any]) -> dict[str, str]:
    """Each Parquet column's codec: snappy for the 8-bit integer columns (the fusion's
    ``<axle>_slip``, ``_state``, ``_used``), none for the others. Parquet stores an 8-bit
    integer in 32 bits (its INT32 type, annotated INT(8)): 12 such columns of the
    benchmark's 2.16 M rows are 104 MB of mostly zeros, which snappy takes down to
    about 1 MB in less CPU time than the writer spends writing them out (the whole
    write, best of 3 on a loaded machine: CPU 0.25-0.27 s -> 0.22-0.25 s, 553 -> 454
    MB). The values and the schema read back the same; a codec is per column chunk in
    the file, which every Parquet reader decodes."""
    import pyarrow as pa

    def byte(kind: Any) -> bool:
        return bool(pa.types.is_integer(kind) and kind.bit_width == 8)

    return {name: "snappy" if byte(a.type) else "none" for name, a in arrays.items()}


def _parquet_sink(path: Path) -> Any:
    """The temporary Parquet file, opened by pyarrow (:func:`_opened`): its writer then
    writes the encoded pages itself, without the GIL. A Python file object costs the
    writer a Python call and a ``bytes`` copy of every page; a thread that took those
    writes off the encoder (the writer before) still paid them, and on two cores shared
    with the compiled passes the whole write took 0.45-0.62 s against 0.25-0.31 s so
    (2.16 M rows x 38 columns, ``benchmarks/throughput.py``'s log)."""
    return _opened(path)


def _opened(path: Path) -> Any:
    """The temporary file, empty (:func:`slipslide.io.atomic.atomic_path` creates it so),
    opened by pyarrow to append, not truncated again: a file truncated on opening is one
    that ext4 and XFS write out to disk on close (their guard for a file replaced by
    truncating it, ext4's ``auto_da_alloc``), 0.17-0.20 s for the benchmark's 553 MB
    Parquet output, where nothing here asks for the data on disk before the kernel
    writes it back. Appended to an empty file, the bytes are the same."""
    import pyarrow as pa

    return pa.OSFile(str(path), "ab")


@cache
def _page_options() -> dict[str, Any]:
    """Data pages cut by their size alone (pyarrow's ``data_page_size``, 1 MiB), not also
    every 20 000 rows (pyarrow's ``max_rows_per_page`` default in the releases that have
    the option; older ones cut by size alone): 160 kB pages of a float column cost the
    writer a page header and a write each, six times as many. The values, the schema
    and the row groups are the same either way; only the pages' boundaries move (any
    Parquet reader reads either)."""
    import inspect

    import pyarrow.parquet as pq

    if "max_rows_per_page" in inspect.signature(pq.ParquetWriter.__init__).parameters:
        return {"max_rows_per_page": 1 << 62}
    return {}


def _arrow(values: Any) -> Any:
    import pyarrow as pa

    from slipslide.io.arrow import from_numpy

    if isinstance(values, np.ndarray):
        return from_numpy(values)
    return pa.array(list(values))
