"""A log of speed channels only read by chunks (:mod:`slipslide.io.messages`) against the
whole-log reading (:func:`slipslide.io.speeds.read_speed_log`): the same grid bit for bit
(times, rows, speeds), the same parts and warnings, or the same error, by chunks of a few
hundred rows (message gaps, backlogs, bursts and shared samples across chunk borders);
and the exact order statistics (:mod:`slipslide.io.selection`) against numpy's.
"""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from slipslide.errors import InputError
from slipslide.io import selection
from slipslide.io.config import read_axles
from slipslide.io.messages import scan_messages
from slipslide.io.speeds import read_speed_log, speed_mapping
from test_speed_channels import AXLES, _csv, _stream, write_case


def _compare(
    log: Path,
    folder: Path,
    *,
    chunk_rows: int = 500,
    sample_rate_hz: float | None = None,
    max_gap_s: float = 1.0,
    axles_text: str = AXLES,
) -> str | None:
    """Read ``log`` both ways and assert they agree; the error both raise (or None)."""
    (folder / "axles.toml").write_text(axles_text)
    config = read_axles(folder / "axles.toml")
    axles = dict(config.axles)
    try:
        whole = read_speed_log(log, axles, config.columns, sample_rate_hz, max_gap_s)
    except InputError as exc:
        whole_error: str | None = str(exc)
    else:
        whole_error = None
    store = folder / "store"
    store.mkdir(exist_ok=True)
    mapping = speed_mapping(log, axles, config.columns)
    if whole_error is not None:
        with pytest.raises(InputError) as raised:
            scan_messages(log, axles, mapping, sample_rate_hz, max_gap_s, chunk_rows, store)
        assert str(raised.value) == whole_error
        return whole_error
    grid = scan_messages(log, axles, mapping, sample_rate_hz, max_gap_s, chunk_rows, store)
    assert grid is not None, "the chunked reading fell back to the whole log"
    assert grid.sample_rate_hz == whole.sample_rate_hz
    assert grid.warnings == whole.warnings
    assert grid.segments == whole.segments
    n = whole.time_s.size
    assert grid.store.size == n and all(b - a == chunk_rows for a, b in grid.store.pieces()
                                        if b < n)  # fmt: skip
    assert grid.store.read("t", 0, n).tobytes() == whole.time_s.tobytes()
    assert grid.store.read("rows", 0, n).tobytes() == whole.rows.tobytes()
    v = grid.speeds.read("v", 0, n)
    for j, name in enumerate(axles):
        assert np.ascontiguousarray(v[:, j]).tobytes() == whole.speeds[name].tobytes(), name
    return None


@pytest.fixture(scope="module")
def case(tmp_path_factory) -> Path:
    """The speed-message run of tests/test_speed_channels.py: a 30-message backlog, a
    0.6 s gap predicted over and a 2.5 s one that splits; epoch-like times (1000 s on)."""
    folder = tmp_path_factory.mktemp("messages")
    log, _, _ = write_case(folder, gaps=((100.0, 100.6), (150.0, 152.5)))
    pq.write_table(pacsv.read_csv(log), folder / "log.parquet", row_group_size=700)
    with open(log, "rb") as fh, gzip.open(folder / "log.csv.gz", "wb") as out:
        out.write(fh.read())
    return folder


@pytest.mark.parametrize(
    ("name", "chunk_rows"),
    [("log.csv", 500), ("log.csv", 37), ("log.parquet", 500), ("log.csv.gz", 500)],
)
def test_a_message_log_by_chunks_equals_the_whole_reading(case, tmp_path, name, chunk_rows):
    assert _compare(case / name, tmp_path, chunk_rows=chunk_rows) is None


def test_on_the_axles_files_grid_and_a_coarse_one(case, tmp_path):
    # 10 Hz: many messages share a sample (averaged, warned), some across chunk borders
    assert _compare(case / "log.csv", tmp_path, sample_rate_hz=10.0, chunk_rows=333) is None
    assert _compare(case / "log.csv", tmp_path, sample_rate_hz=25.0, max_gap_s=2.0) is None


def _write(folder: Path, rows: list[list[str]]) -> Path:
    (folder / "log.csv").write_text(_csv(rows))
    return folder / "log.csv"


def test_a_channel_that_starts_late_and_a_backlog_with_holes(tmp_path):
    rows = _stream(3000)
    for r in rows[:60]:  # ax2 says nothing in the backlog and 0.67 s after it
        r[2] = ""
    for j in range(40):  # a backlog: 40 rows flushed at nearly one time, some empty
        rows[j][0] = f"{0.0001 * j:.4f}"
        if j % 7 == 3:
            rows[j][1] = ""
    for r in rows[40:]:
        r[0] = f"{float(r[0]) + 0.5:.4f}"
    assert _compare(_write(tmp_path, rows), tmp_path, chunk_rows=50) is None


def test_message_gaps_across_chunk_borders(tmp_path):
    rows = _stream(3000)
    keep = [r for k, r in enumerate(rows) if not (495 <= k < 510 or 990 <= k < 1030)]
    assert _compare(_write(tmp_path, keep), tmp_path, chunk_rows=500) is None
    assert _compare(_write(tmp_path, keep), tmp_path, chunk_rows=7) is None


def test_times_in_milliseconds(tmp_path):
    rows = _stream(1500)
    for r in rows:
        r[0] = f"{float(r[0]) * 1000:.1f}"
    assert _compare(_write(tmp_path, rows), tmp_path, chunk_rows=100) is None


def test_epoch_timestamps(tmp_path):
    t0 = np.datetime64("2026-03-01T10:00:00", "ms")
    rows = _stream(1500)
    for r in rows:
        r[0] = str(t0 + np.timedelta64(int(float(r[0]) * 1000), "ms")) + "Z"
    log = _write(tmp_path, rows)
    log.write_text(log.read_text().replace("time_s,", "time,", 1))
    assert _compare(log, tmp_path, chunk_rows=100) is None


@pytest.mark.parametrize("chunk_rows", [500, 6])
def test_a_burst_is_refused_with_the_same_message(tmp_path, chunk_rows):
    rows = _stream(1500)
    for j in range(1000, 1010):
        rows[j][0] = f"{float(rows[1000][0]) + 0.0001 * (j - 1000):.4f}"
    for j in range(1010, len(rows)):
        rows[j][0] = f"{float(rows[j][0]) + 0.01:.4f}"
    error = _compare(_write(tmp_path, rows), tmp_path, chunk_rows=chunk_rows)
    assert error is not None and "a burst of 4 or more messages" in error


def test_a_backlog_without_a_regular_stream_is_refused(tmp_path):
    rows = _stream(60)
    for j, r in enumerate(rows):
        r[0] = f"{1.0 + 0.0001 * j + (0.05 if j % 3 == 0 else 0.0):.4f}"
    error = _compare(_write(tmp_path, rows), tmp_path, chunk_rows=8)
    assert error is not None


def test_the_same_errors(tmp_path):
    def error(change, chunk_rows: int = 100) -> str:
        rows = _stream(1200)
        change(rows)
        found = _compare(_write(tmp_path, rows), tmp_path, chunk_rows=chunk_rows)
        assert found is not None
        return found

    def backwards(rows):
        rows[700][0] = "1.0"

    def silent(rows):
        for r in rows[600:700]:
            r[1] = ""

    def mute(rows):
        for r in rows:
            r[2] = ""

    def too_fast(rows):
        rows[900][1] = "900.0"
        rows[300][2] = "inf"

    def nan_time(rows):
        rows[1100][0] = "nan"
        rows[50][1] = "999"

    def few(rows):
        for r in rows[2:]:
            r[2] = ""

    assert "time goes backwards" in error(backwards)
    assert "has no message for" in error(silent)
    assert "no speed value" in error(mute)
    assert "row 901, field 'AX1_V'" in error(too_fast)
    assert "not a finite number" in error(nan_time)
    assert "too few" in error(few)


def test_what_the_chunked_reading_leaves_to_the_whole_one(tmp_path):
    """Channels out of time order (sorted whole) and a cell pyarrow refuses: None."""
    (tmp_path / "axles.toml").write_text(AXLES)
    config = read_axles(tmp_path / "axles.toml")
    rows = _stream(400)
    for j in range(50, 150, 10):
        rows[j], rows[j + 1] = rows[j + 1], rows[j]
    unordered = _write(tmp_path, rows)
    mapping = speed_mapping(unordered, config.axles, config.columns)
    assert scan_messages(unordered, config.axles, mapping, None, 1.0, 100, tmp_path) is None
    rows = _stream(400)
    rows[200][1] = "fast"
    bad = _write(tmp_path, rows)
    assert scan_messages(bad, config.axles, mapping, None, 1.0, 100, tmp_path) is None


def test_order_statistics_equal_numpys(monkeypatch):
    """Medians and 5th percentiles of streams of steps (regular, repeated, rounded times
    far from 0, a single value), a pass keeping at most 50 numbers."""
    monkeypatch.setattr(selection, "SMALL", 50)
    rng = np.random.default_rng(0)
    for trial in range(200):
        n = int(rng.integers(1, 300))
        x = [
            rng.uniform(0.05, 0.1, n),
            np.round(rng.uniform(0, 1, n), 2) + 1e-9,
            np.full(n, 0.1),
            np.diff(np.round(np.cumsum(rng.uniform(0.05, 0.1, n + 1)) + 1e6, 4)),
        ][trial % 4]
        chunks = np.array_split(x, 7)
        found = selection.order_statistics(
            lambda chunks=chunks: ((c, c) for c in chunks),
            [selection.median_ranks, lambda c: selection.percentile_ranks(c, 5)],
        )
        (cm, vm), (cp, vp) = found
        assert selection.median(cm, vm) == float(np.median(x))
        assert selection.percentile(cp, 5, vp) == float(np.percentile(x, 5))


def test_an_empty_stream_has_a_median_of_0():
    ((count, values),) = selection.order_statistics(
        lambda: iter([(np.zeros(0),)]), [selection.median_ranks]
    )
    assert count == 0 and selection.median(count, values) == 0.0


def _mdf(path: Path, times: dict[str, np.ndarray], values: dict[str, np.ndarray]) -> Path:
    asammdf = pytest.importorskip("asammdf")
    mdf = asammdf.MDF(version="4.10")
    for name, t in times.items():
        raw = np.round(values[name] / 0.1).astype(np.uint16)
        mdf.append([asammdf.Signal(raw, t, name=name, conversion={"a": 0.1, "b": 0.0})])
    mdf.save(path, overwrite=True)
    mdf.close()
    return path


@pytest.mark.parametrize("chunk_rows", [500, 97])
def test_an_mdf4_message_log_by_chunks_equals_the_whole_reading(tmp_path, chunk_rows):
    """Each channel on its own time stamps (a backlog with equal stamps, gaps, a split),
    merged a few records of each at a time into the same stream."""
    from speed_messages import speed_messages
    from test_speed_channels import slip, truth

    t, v, _ = truth()
    log = speed_messages(np.random.default_rng(4), t, {"AX1_V": v + slip(t), "AX2_V": v},
                         gaps=((104.5, 105.2), (150.0, 152.5)))  # fmt: skip
    has = {n: np.isfinite(c) for n, c in log.columns.items()}
    path = _mdf(
        tmp_path / "bus.mf4",
        {n: log.time_s[h] for n, h in has.items()},
        {n: log.columns[n][h] for n, h in has.items()},
    )
    assert _compare(path, tmp_path, chunk_rows=chunk_rows) is None


def test_what_the_chunked_reading_of_mdf4_leaves_to_the_whole_one(tmp_path):
    """A channel whose own stamps go back, a channel missing: None (the whole-log
    reading sorts the one and names the other)."""
    (tmp_path / "axles.toml").write_text(AXLES)
    config = read_axles(tmp_path / "axles.toml")
    t = np.arange(300) * 0.07
    back = t.copy()
    back[150] = 1.0
    v = np.full(300, 36.0)
    for times in ({"AX1_V": t, "AX2_V": back + 0.01}, {"AX1_V": t}):
        path = _mdf(tmp_path / "bus.mf4", times, dict.fromkeys(times, v))
        mapping = speed_mapping(path, config.axles, config.columns)
        assert scan_messages(path, config.axles, mapping, None, 1.0, 50, tmp_path) is None
