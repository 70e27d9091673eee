"""Output files: Parquet round trip, and a failing disk never clobbers the old file."""

from __future__ import annotations

import errno

import numpy as np
import pyarrow.parquet as pq
import pytest

from slipslide.io import tables
from slipslide.io.tables import write_table


def _columns(n: int = 300_000) -> dict[str, object]:
    rng = np.random.default_rng(5)
    return {
        "time_s": np.arange(n) / 100.0,
        "x_distance_m": np.cumsum(rng.random(n)),
        "x_slip": (rng.random(n) < 0.1).astype(np.uint8),
        "label": ["a", "b", "c"] * (n // 3),
    }


def test_parquet_round_trip_is_exact(tmp_path):
    cols = _columns()
    path = tmp_path / "out.parquet"
    write_table(path, cols)
    t = pq.read_table(path)
    assert t.column_names == list(cols)
    np.testing.assert_array_equal(t.column("time_s").to_numpy(), cols["time_s"])
    np.testing.assert_array_equal(t.column("x_distance_m").to_numpy(), cols["x_distance_m"])
    np.testing.assert_array_equal(t.column("x_slip").to_numpy(), cols["x_slip"])
    assert t.column("label").to_pylist() == cols["label"]
    assert not t.schema.field("x_distance_m").nullable
    stats = pq.ParquetFile(path).metadata.row_group(0).column(0).statistics
    assert stats is not None and stats.min == 0.0


def test_empty_and_null_columns_round_trip(tmp_path):
    path = tmp_path / "events.parquet"
    write_table(path, {"axle": [], "start_s": []})
    assert pq.read_table(path).num_rows == 0
    write_table(path, {"v": [1.0, None, 3.0]})
    assert pq.read_table(path).column("v").to_pylist() == [1.0, None, 3.0]


class _FullDisk:
    def __init__(self, real, after: int) -> None:
        self.real, self.left = real, after

    def write(self, data):
        if self.left <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        self.left -= 1
        return self.real.write(data)

    def close(self) -> None:
        self.real.close()

    @property
    def closed(self) -> bool:
        return self.real.closed


def test_disk_error_while_writing_is_raised_and_keeps_old_file(tmp_path, monkeypatch):
    import pyarrow as pa

    path = tmp_path / "out.parquet"
    path.write_bytes(b"previous results")

    def failing_sink(p):  # the disk fills after three of the writer's writes
        return pa.PythonFile(_FullDisk(open(p, "wb"), after=3), mode="w")

    monkeypatch.setattr(tables, "_parquet_sink", failing_sink)
    with pytest.raises(OSError, match="No space left") as info:
        write_table(path, _columns())
    assert info.value.filename == str(path)
    assert path.read_bytes() == b"previous results"
    assert [p.name for p in tmp_path.iterdir()] == ["out.parquet"]
