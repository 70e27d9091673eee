"""numpy <-> pyarrow for plain numeric columns, without pyarrow's pandas shim.

pyarrow's own conversions (``Array.to_numpy``, ``pa.array(ndarray)``) import pandas when
it is installed, to recognise pandas types: 0.5-1 s of every ``slipslide`` process's
start-up (measured with ``python -X importtime``), for columns that are plain numbers.
These two functions share the buffers of a primitive numeric column directly and fall
back to pyarrow's conversion for anything else (nulls, booleans, strings, timestamps).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

#: numpy dtypes whose Arrow layout is one values buffer of the same bytes (no bit packing).
_PLAIN = {
    np.dtype(t)
    for t in (np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16, np.uint32, np.uint64)
} | {np.dtype(np.float32), np.dtype(np.float64)}


def to_numpy(array: Any) -> NDArray[Any]:
    """A pyarrow ``Array`` or ``ChunkedArray`` as a numpy array (zero-copy when it can)."""
    import pyarrow as pa

    if isinstance(array, pa.ChunkedArray):
        array = array.combine_chunks()
    kind = array.type
    if array.null_count == 0 and (pa.types.is_integer(kind) or pa.types.is_floating(kind)):
        dtype = np.dtype(kind.to_pandas_dtype())
        if dtype in _PLAIN:
            if len(array) == 0:
                return np.empty(0, dtype=dtype)
            data = array.buffers()[1]
            offset = array.offset * dtype.itemsize  # elements -> bytes
            return np.frombuffer(data, dtype=dtype, count=len(array), offset=offset)
    return np.asarray(array.to_numpy(zero_copy_only=False))


def from_numpy(values: NDArray[Any]) -> Any:
    """A 1-D numpy array as a pyarrow ``Array`` (sharing its buffer when it can)."""
    import pyarrow as pa

    if values.ndim == 1 and values.dtype in _PLAIN:
        values = np.ascontiguousarray(values)
        kind = pa.from_numpy_dtype(values.dtype)
        return pa.Array.from_buffers(kind, len(values), [None, pa.py_buffer(values)])
    return pa.array(values)
