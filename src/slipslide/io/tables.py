"""Write columns as CSV, gzip'd CSV or Parquet (by the file name), atomically, with pyarrow.

The format is the name's ending (:func:`slipslide.io.formats.output_format`): ``.csv``,
``.csv.gz`` or ``.parquet``; any other ending is refused before anything is written.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: Bytes handed to the disk thread and not yet written are bounded by this many pages
#: (pyarrow hands over about 1 MB at a time).
_QUEUED_WRITES = 32


def write_table(path: str | Path, columns: Mapping[str, Any]) -> None:
    """Write ``columns`` (name -> array or list) to ``path`` in the format its name says.

    Parquet files are written uncompressed, without dictionary encoding, with
    statistics for ``time_s`` only, and with non-nullable fields for columns that hold
    no null: measured floats barely compress (snappy saves about 10 %), and each of
    those choices roughly halves the writer's CPU time (``benchmarks/throughput.py``).
    The encoder and the disk run in parallel (:class:`_ThreadedSink`).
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
            with _ThreadedSink(tmp) as sink:
                pq.write_table(
                    table,
                    sink,
                    compression="none",
                    use_dictionary=False,
                    write_statistics=stats or False,
                )
        else:
            import pyarrow.csv as pacsv

            options = pacsv.WriteOptions(quoting_style="needed")
            if kind == "csv.gz":
                with pa.CompressedOutputStream(str(tmp), "gzip") as stream:
                    pacsv.write_csv(table, stream, options)
            else:
                pacsv.write_csv(table, tmp, options)

    write_atomic(path, write)


class _ThreadedSink:
    """A write-only binary file whose writes go to disk on a second thread.

    pyarrow's Parquet writer encodes and writes on one thread; handing each encoded
    page to a thread that does the (GIL-free) ``write`` system call lets the next page
    be encoded meanwhile.  An error on the disk thread is raised by the next
    ``write`` or by ``close``.
    """

    def __init__(self, path: Path) -> None:
        self._file = open(path, "wb", buffering=0)  # noqa: SIM115 (closed by close())
        self._queue: queue.Queue[bytes | None] = queue.Queue(maxsize=_QUEUED_WRITES)
        self._error: BaseException | None = None
        self._position = 0
        self.closed = False
        self._thread = threading.Thread(target=self._drain, name="slipslide-writer", daemon=True)
        self._thread.start()

    def _drain(self) -> None:
        while (chunk := self._queue.get()) is not None:
            if self._error is None:
                try:
                    view = memoryview(chunk)
                    while view:
                        view = view[self._file.write(view) :]
                except BaseException as exc:  # re-raised on the caller's thread
                    self._error = exc

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    def write(self, data: Any) -> int:
        self._raise()
        chunk = bytes(data)
        self._queue.put(chunk)
        self._position += len(chunk)
        return len(chunk)

    def tell(self) -> int:
        return self._position

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def flush(self) -> None:
        self._raise()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._queue.put(None)
        self._thread.join()
        self._file.close()
        self._raise()

    def __enter__(self) -> _ThreadedSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _arrow(values: Any) -> Any:
    import pyarrow as pa

    from slipslide.io.arrow import from_numpy

    if isinstance(values, np.ndarray):
        return from_numpy(values)
    return pa.array(list(values))
