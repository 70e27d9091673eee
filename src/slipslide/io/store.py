"""Long tables on disk: the chunked readers' samples, appended in pieces and read back by
sample range (:class:`ChunkStore`)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


class ChunkStore:
    """Columns of a long table on disk, appended in pieces and read back by sample range.

    Each piece is one ``.npy`` file per field in ``folder``; :meth:`read` loads only the
    pieces a range touches.
    """

    def __init__(self, folder: Path, name: str) -> None:
        self.folder = folder
        self.name = name
        self.starts: list[int] = []
        self.size = 0

    def append(self, **fields: NDArray) -> None:
        sizes = {v.shape[0] for v in fields.values()}
        if len(sizes) != 1:
            raise ValueError("fields of one piece differ in length")
        (m,) = sizes
        if m == 0:
            return
        j = len(self.starts)
        for key, values in fields.items():
            np.save(self.folder / f"{self.name}-{j}-{key}.npy", values, allow_pickle=False)
        self.starts.append(self.size)
        self.size += m

    def move_piece(self, source: ChunkStore, j: int, **fields: NDArray) -> None:
        """Append piece ``j`` of ``source`` by renaming its files (no copy), with ``fields``
        added to it."""
        m = ([*source.starts[1:], source.size][j]) - source.starts[j]
        k = len(self.starts)
        for path in source.folder.glob(f"{source.name}-{j}-*.npy"):
            key = path.name[len(f"{source.name}-{j}-") : -len(".npy")]
            path.replace(self.folder / f"{self.name}-{k}-{key}.npy")
        for key, values in fields.items():
            np.save(self.folder / f"{self.name}-{k}-{key}.npy", values, allow_pickle=False)
        self.starts.append(self.size)
        self.size += m

    def read(self, key: str, a: int, b: int) -> NDArray:
        """Field ``key`` over samples ``[a, b)``."""
        a, b = max(a, 0), min(b, self.size)
        j0 = int(np.searchsorted(self.starts, a, side="right")) - 1
        parts = []
        j = max(j0, 0)
        while j < len(self.starts) and self.starts[j] < b:
            s0 = self.starts[j]
            piece = np.load(self.folder / f"{self.name}-{j}-{key}.npy")
            parts.append(piece[max(a - s0, 0) : b - s0])
            j += 1
        if not parts:
            return np.zeros((0,), np.int64)
        return parts[0].copy() if len(parts) == 1 else np.concatenate(parts)

    def pieces(self) -> Iterator[tuple[int, int]]:
        """``(start, stop)`` of every piece, in order."""
        ends = [*self.starts[1:], self.size]
        return zip(self.starts, ends, strict=True)

    def remove(self) -> None:
        for path in self.folder.glob(f"{self.name}-*.npy"):
            path.unlink(missing_ok=True)
        self.starts, self.size = [], 0


def row_at(store: ChunkStore, index: int) -> int | None:
    """The data row of sample ``index`` of ``store`` (the next real one for a filled one)."""
    if not 0 <= index < store.size:
        return None
    a = index
    while a < store.size:
        rows = store.read("rows", a, a + 4096)
        real = rows[rows > 0]
        if real.size:
            return int(real[0])
        a += 4096
    return None
