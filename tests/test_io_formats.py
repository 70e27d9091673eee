"""Logger file formats: what real CSV files look like, gzip, Parquet types, column mapping."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from slipslide import Axle
from slipslide.errors import InputError
from slipslide.io.config import read_axles
from slipslide.io.logs import read_log

AXLES = {"a1": Axle(circumference_m=3.0), "a2": Axle(circumference_m=3.0, counter_bits=20)}
N = 400
T = np.arange(N) / 100.0
C1 = (np.arange(N) * 7 // 4 + 65000) % 65536  # wraps
C2 = np.arange(N) // 3


def _text(rows: list[str], header: str = "time_s,a1,a2") -> str:
    return header + "\n" + "\n".join(rows) + "\n"


def _rows(fmt: str = "{t:.2f},{a},{b}") -> list[str]:
    return [fmt.format(t=t, a=a, b=b) for t, a, b in zip(T, C1, C2, strict=True)]


def _read(tmp_path: Path, text: str | bytes, name: str = "log.csv", **kw: object):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return read_log(path, AXLES, **kw)  # type: ignore[arg-type]


def _same(log) -> None:
    np.testing.assert_allclose(log.time_s, T, atol=1e-9)
    np.testing.assert_array_equal(log.counters["a1"], C1)
    np.testing.assert_array_equal(log.counters["a2"], C2)
    assert log.sample_rate_hz == 100.0
    assert log.warnings == []


@pytest.mark.parametrize(
    ("header", "fmt"),
    [
        ("\ufefftime_s,a1,a2", "{t:.2f},{a},{b}"),  # Excel's UTF-8 byte-order mark
        ("time_s;a1;a2", "{t:.2f};{a};{b}"),
        ("time_s\ta1\ta2", "{t:.2f}\t{a}\t{b}"),
        ('"time_s","a1","a2"', "{t:.2f},{a},{b}"),
        (' time_s , "a1" ,a2 ', "{t:.2f},{a},{b}"),  # spaces around names
        ('\ufeff"time_s" ; "a1" ; "a2"', "{t:.2f};{a};{b}"),
        ("time_s,a1,a2", "{t:.2f},{a}.0,{b}.0"),  # counters written as integral floats
        ("time_s,a1,a2,note,note", "{t:.2f},{a},{b},x,y"),  # unused columns may repeat
    ],
)
def test_csv_dialects_read_the_same(tmp_path, header, fmt):
    _same(_read(tmp_path, _text(_rows(fmt), header)))


def test_a_windows_1252_file_is_read_by_its_names(tmp_path):
    """Excel's "CSV" on a Western-European Windows is Windows-1252: 'Temp_°C' and 'Zähler'
    are single bytes that are not UTF-8 (it was refused as "binary data?"). Its names are
    read as Windows-1252, so an axles file (UTF-8) naming a column 'Zähler' finds it; the
    counters' cells are digits either way."""
    rows = [f"{r},21.5,x\u00b0" for r in _rows()]
    text = _text(rows, "time_s,a1,a2,Temp_\u00b0C,note").encode("cp1252")
    _same(_read(tmp_path, text))
    named = {"Z\u00e4hler": AXLES["a1"], "a2": AXLES["a2"]}
    (tmp_path / "z.csv").write_bytes(_text(_rows(), "time_s,Z\u00e4hler,a2").encode("cp1252"))
    log = read_log(tmp_path / "z.csv", named)
    np.testing.assert_array_equal(log.counters["Z\u00e4hler"], C1)


def test_a_file_that_is_no_text_is_refused_with_its_row(tmp_path):
    text = _text(_rows()).encode() + b"\x81\x90,1,2\n"
    with pytest.raises(InputError, match=r"row 401: not a CSV text file: byte 0x81 is neither"):
        _read(tmp_path, text)


def test_a_byte_that_is_no_text_in_a_counter_is_named_so(tmp_path):
    """Past the first 64 KiB (sniffed) only the columns read are parsed: a stray byte in
    a counter's cell is named as such, with its row and field (it was shown as
    '46080\ufffd' is not a whole number)."""
    lines = [f"{k / 100:.2f},{k * 2},{k}" for k in range(10000)]
    body = ("\n".join(lines[:8999]) + "\n").encode()
    bad = f"{8999 / 100:.2f},{8999 * 2}".encode() + b"\x81," + b"8999\n"
    rest = ("\n".join(lines[9000:]) + "\n").encode()
    path = tmp_path / "log.csv"
    path.write_bytes(b"time_s,a1,a2\n" + body + bad + rest)
    with pytest.raises(InputError, match=r"row 9000, field 'a1': a byte in the cell is not text"):
        read_log(path, AXLES)


def test_decimal_comma_with_semicolons(tmp_path):
    rows = [r.replace(".", ",", 1) for r in _rows("{t:.2f};{a};{b}")]
    _same(_read(tmp_path, _text(rows, "time_s;a1;a2")))


def test_gzip_csv(tmp_path):
    path = tmp_path / "log.csv.gz"
    with gzip.open(path, "wt", encoding="utf-8") as fh:
        fh.write(_text(_rows()))
    _same(read_log(path, AXLES))


@pytest.mark.parametrize(
    "fmt",
    [
        "2024-05-01T10:00:{t:06.3f}Z,{a},{b}",
        "2024-05-01T12:00:{t:06.3f}+02:00,{a},{b}",
        "2024-05-01 10:00:{t:06.3f},{a},{b}",
        "{e:.3f},{a},{b}",  # epoch seconds
        "{ms},{a},{b}",  # epoch milliseconds
    ],
)
def test_timestamps_in_a_time_column_become_seconds_from_the_first_row(tmp_path, fmt):
    rows = [
        fmt.format(t=t, e=1.7e9 + t, ms=1_700_000_000_000 + round(t * 1000), a=a, b=b)
        for t, a, b in zip(T, C1, C2, strict=True)
    ]
    log = _read(tmp_path, _text(rows, "time,a1,a2"))
    np.testing.assert_allclose(log.time_s, T, atol=1e-6)
    assert log.sample_rate_hz == 100.0


def test_a_bad_timestamp_is_named(tmp_path):
    rows = [f"2024-05-01T10:00:{t:06.3f}Z,{a},{b}" for t, a, b in zip(T, C1, C2, strict=True)]
    rows[6] = "yesterday,1,1"
    with pytest.raises(InputError, match=r"row 7, field 'time': 'yesterday' is not an ISO"):
        _read(tmp_path, _text(rows, "time,a1,a2"))


def test_a_non_integral_counter_names_row_and_field(tmp_path):
    rows = _rows("{t:.2f},{a}.0,{b}")
    rows[9] = "0.09,12.5,3"
    with pytest.raises(InputError, match=r"row 10, field 'a1': 12.5 is not a whole number"):
        _read(tmp_path, _text(rows))


def test_column_mapping_from_the_axles_file(tmp_path):
    axles = tmp_path / "axles.toml"
    axles.write_text(
        '[axles.a1]\ncircumference_m = 3.0\ncolumn = "AX1_CNT"\n'
        "[axles.a2]\ncircumference_m = 3.0\ncounter_bits = 20\n"
    )
    config = read_axles(axles)
    assert config.columns == {"a1": "AX1_CNT"}
    path = tmp_path / "log.csv"
    path.write_text(_text(_rows(), "time_s,AX1_CNT,a2"))
    _same(read_log(path, AXLES, columns=config.columns))
    path.write_text(_text(_rows()))
    with pytest.raises(InputError, match=r"no column for axle 'a1' \(column 'AX1_CNT'\)"):
        read_log(path, AXLES, columns=config.columns)
    axles.write_text("[axles.a1]\ncircumference_m = 3.0\ncolumn = 5\n")
    with pytest.raises(InputError, match=r"axles.a1.column"):
        read_axles(axles)


def test_parquet_integer_types_and_a_uint64_above_int64(tmp_path):
    path = tmp_path / "log.parquet"
    table = pa.table(
        {
            "time_s": T,
            "a1": pa.array(C1, pa.uint16()),
            "a2": pa.array(C2.astype(np.float32)),  # integral floats
        }
    )
    pq.write_table(table, path)
    _same(read_log(path, AXLES))
    big = C1.astype(np.uint64)
    big[5] = 2**63 + 5
    pq.write_table(table.set_column(1, "a1", pa.array(big, pa.uint64())), path)
    with pytest.raises(InputError) as info:
        read_log(path, AXLES)
    msg = str(info.value)
    assert (
        "row 6" in msg
        and str(2**63 + 5) in msg
        and "above" in msg
        and "-" not in msg.split(":")[-1]
    )
