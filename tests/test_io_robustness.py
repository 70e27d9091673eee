"""The issue's broken inputs: one clear line and exit 2 each, never a traceback or a hang."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from slipslide import Axle
from slipslide.cli import main
from slipslide.io import memory
from slipslide.io.logs import read_log

AXLES_TOML = "sample_rate_hz = 100.0\n[axles.a1]\ncircumference_m = 3.0\n"
ROWS = [f"{k / 100:.2f},{(k * 3) % 65536}" for k in range(600)]


@pytest.fixture
def case(tmp_path: Path) -> dict[str, Path]:
    (tmp_path / "axles.toml").write_text(AXLES_TOML)
    return {"log": tmp_path / "log.csv", "axles": tmp_path / "axles.toml", "dir": tmp_path}


def _error(case, capsys, text: str | None = None, *, log=None, axles=None) -> str:
    if text is not None:
        case["log"].write_text(text)
    out = case["dir"] / "out.csv"
    out.write_text("precious")
    code = main(
        ["compensate", str(log or case["log"]), "--axles", str(axles or case["axles"]),
         "-o", str(out)]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith("slipslide: error: ")]
    assert len(lines) == 1, err
    assert out.read_text() == "precious"
    assert "np.float64" not in err and "np.int64" not in err
    return lines[0]


def _log(rows: list[str], header: str = "time_s,a1") -> str:
    return header + "\n" + "\n".join(rows) + "\n"


def test_a_header_with_spaces_around_the_names_works(case, capsys):
    case["log"].write_text(_log(ROWS, " time_s ,  a1 "))
    code = main(["compensate", str(case["log"]), "--axles", str(case["axles"]),
                 "-o", str(case["dir"] / "out.csv")])  # fmt: skip
    assert code == 0, capsys.readouterr().err


def test_a_cell_over_128_kib_is_a_clear_error(case, capsys):
    rows = list(ROWS)
    rows[40] = "0.40," + "7" * (200 * 1024)
    msg = _error(case, capsys, _log(rows))
    assert "row 41" in msg and "a1" in msg
    rows[40] = "0.40,x" + "7" * (200 * 1024)
    msg = _error(case, capsys, _log(rows))
    assert "row 41" in msg and "128 KiB" in msg


def test_duplicate_column_names_are_refused(case, capsys):
    msg = _error(case, capsys, _log([r + ",5" for r in ROWS], "time_s,a1,a1"))
    assert "field 'a1'" in msg and "2 columns have this name" in msg
    msg = _error(case, capsys, _log([r + ",5" for r in ROWS], "time_s,a1, time_s"))
    assert "field 'time_s'" in msg and "columns 1, 3" in msg
    # a header that names one axle twice and lost another's: the duplicate is named (a
    # newcomer's 'ax1,ax1' had been told only that 'a2' had no column)
    two = case["dir"] / "two.toml"
    two.write_text(AXLES_TOML + "[axles.a2]\ncircumference_m = 3.0\n")
    msg = _error(case, capsys, _log([r + ",5" for r in ROWS], "time_s,a1,a1"), axles=two)
    assert "field 'a1'" in msg and "2 columns have this name" in msg


def test_nan_cells_are_reported_as_nan(case, capsys):
    rows = list(ROWS)
    rows[9] = "0.09,NaN"
    assert "row 10, field 'a1': NaN is not a whole number" in _error(case, capsys, _log(rows))
    rows[9] = "nan,27"
    assert "row 10, field 'time_s': time is NaN" in _error(case, capsys, _log(rows))
    rows[9] = "0.09,"
    assert "row 10, field 'a1': empty cell" in _error(case, capsys, _log(rows))


def test_integers_beyond_64_bits_and_blank_lines_get_a_row(case, capsys):
    rows = list(ROWS)
    rows[19] = "0.19,9223372036854775808"
    msg = _error(case, capsys, _log(rows))
    assert "row 20, field 'a1'" in msg and "too large" in msg
    rows = list(ROWS)
    rows[19] = "   "
    msg = _error(case, capsys, _log(rows))
    assert "row 20" in msg and "only spaces" in msg
    rows = [*ROWS[:19], "", *ROWS[19:]]  # an empty line is skipped, not an error
    case["log"].write_text(_log(rows))
    assert read_log(case["log"], {"a1": Axle(circumference_m=3.0)}).time_s.size == len(ROWS)


def test_a_fifo_is_refused_instead_of_hanging(case, capsys):
    fifo = case["dir"] / "fifo"
    os.mkfifo(fifo)
    case["log"].write_text(_log(ROWS))
    result: list[str] = []

    def run() -> None:
        result.append(_error(case, capsys, axles=fifo))
        result.append(_error(case, capsys, log=fifo))

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(timeout=20)
    if worker.is_alive():  # pragma: no cover - the hang this test is for
        with open(fifo, "w"):  # release the reader
            pass
        pytest.fail("reading a FIFO hung")
    assert len(result) == 2
    assert all("FIFO" in m and str(fifo) in m for m in result)


def test_an_out_of_memory_risk_is_refused_up_front(case, capsys, monkeypatch):
    case["log"].write_text(_log(ROWS))
    size = case["log"].stat().st_size
    rows = memory.estimate_rows(case["log"], 1)
    assert abs(rows - len(ROWS)) < 0.05 * len(ROWS)
    monkeypatch.setattr(memory, "available_bytes", lambda: 1000)
    msg = _error(case, capsys)
    assert "memory" in msg and "refusing before running out" in msg and str(case["log"]) in msg
    monkeypatch.setattr(memory, "available_bytes", lambda: 1000 * size)
    assert read_log(case["log"], {"a1": Axle(circumference_m=3.0)}).time_s.size == len(ROWS)


def test_available_memory_is_known_here():
    available = memory.available_bytes()
    assert available is None or available > 0
