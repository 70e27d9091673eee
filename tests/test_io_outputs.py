"""Output files: format by suffix, umask, all-or-nothing runs, names in errors, bad targets."""

from __future__ import annotations

import errno
import gzip
import os
import stat
from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from slipslide.cli import main
from slipslide.errors import InputError
from slipslide.io import atomic, tables
from slipslide.io.atomic import all_or_nothing, write_text_atomic
from slipslide.io.tables import write_table

AXLES = "sample_rate_hz = 100.0\n[axles.a1]\ncircumference_m = 3.0\n"


@pytest.fixture
def case(tmp_path: Path) -> dict[str, Path]:
    n = 1500
    t = np.arange(n) / 100.0
    speed = np.minimum(t * 0.5, 5.0)
    pulses = np.floor(np.cumsum(speed) / 100.0 / 0.05).astype(int) % 65536
    log = tmp_path / "log.csv"
    log.write_text(
        "time_s,a1\n" + "\n".join(f"{a:.2f},{b}" for a, b in zip(t, pulses, strict=True)) + "\n"
    )
    axles = tmp_path / "axles.toml"
    axles.write_text(AXLES)
    return {"log": log, "axles": axles, "dir": tmp_path}


def _run(capsys, *args: object) -> tuple[int, str]:
    code = main([str(a) for a in args])
    _, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, err


@pytest.mark.parametrize("name", ["out.csv", "out.csv.gz", "out.parquet", "OUT.CSV"])
def test_output_format_by_suffix(tmp_path, name):
    cols = {"time_s": np.arange(5) / 10, "x": np.arange(5.0)}
    path = tmp_path / name
    write_table(path, cols)
    if name.endswith(".gz"):
        with gzip.open(path, "rb") as fh:
            assert fh.read().startswith(b'"time_s","x"')
        assert pacsv.read_csv(path).column("x").to_pylist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    elif name.endswith(".parquet"):
        assert pq.read_table(path).num_rows == 5
    else:
        assert path.read_text().startswith('"time_s","x"')


def test_unknown_suffix_is_refused_before_any_work(case, capsys):
    # the log does not even exist: the output's name is refused first
    code, err = _run(
        capsys, "compensate", case["dir"] / "nope.csv", "--axles", case["axles"], "-o",
        case["dir"] / "x.xlsx",
    )  # fmt: skip
    assert code == 2 and "x.xlsx: unknown output format .xlsx" in err
    assert not (case["dir"] / "x.xlsx").exists()
    with pytest.raises(InputError, match="unknown output format"):
        write_table(case["dir"] / "x.txt", {"a": [1]})
    code, err = _run(
        capsys, "compensate", case["log"], "--axles", case["axles"], "-o", case["dir"] / "o.csv",
        "--events", case["dir"] / "e.xlsx",
    )  # fmt: skip
    assert code == 2 and "e.xlsx: unknown output format" in err


def test_outputs_respect_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        write_table(tmp_path / "a.csv", {"x": [1]})
        write_text_atomic(tmp_path / "b.txt", "x")
        os.umask(0o077)
        write_table(tmp_path / "c.parquet", {"x": [1]})
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.csv").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "b.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "c.parquet").stat().st_mode) == 0o600


def test_output_equal_to_settings_or_events_is_refused(case, capsys):
    settings = case["dir"] / "settings.toml"
    settings.write_text("max_gap_s = 1.0\n")
    code, err = _run(
        capsys, "compensate", case["log"], "--axles", case["axles"], "-o", settings,
        "--settings", settings,
    )  # fmt: skip
    assert code == 2 and "overwrite an input" in err
    assert settings.read_text() == "max_gap_s = 1.0\n"
    out = case["dir"] / "out.csv"
    code, err = _run(
        capsys, "compensate", case["log"], "--axles", case["axles"], "-o", out, "--events", out
    )
    assert code == 2 and "two outputs" in err and not out.exists()


def test_a_run_with_several_outputs_replaces_none_unless_all_are_written(case, capsys, monkeypatch):
    out, events = case["dir"] / "out.csv", case["dir"] / "events.csv"
    out.write_text("old output")
    events.write_text("old events")
    real = tables.write_table

    def failing(path, columns):
        if Path(path) == events:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, columns)

    monkeypatch.setattr(tables, "write_table", failing)
    code, err = _run(
        capsys, "compensate", case["log"], "--axles", case["axles"], "-o", out, "--events", events
    )
    assert code == 2 and "No space left" in err
    assert out.read_text() == "old output" and events.read_text() == "old events"
    assert sorted(p.name for p in case["dir"].iterdir()) == [
        "axles.toml", "events.csv", "log.csv", "out.csv",
    ]  # fmt: skip
    monkeypatch.setattr(tables, "write_table", real)
    code, err = _run(
        capsys, "compensate", case["log"], "--axles", case["axles"], "-o", out, "--events", events
    )
    assert code == 0, err
    assert out.read_text().startswith('"time_s"') and events.read_text().startswith('"axle"')


def test_all_or_nothing_removes_every_temporary(tmp_path):
    with pytest.raises(RuntimeError), all_or_nothing():
        write_text_atomic(tmp_path / "a.txt", "a")
        write_text_atomic(tmp_path / "b.txt", "b")
        assert len(list(tmp_path.glob(".*.part"))) == 2
        raise RuntimeError("later failure")
    assert list(tmp_path.iterdir()) == []
    assert atomic._live == set()
    with pytest.raises(InputError, match="written twice"), all_or_nothing():
        write_text_atomic(tmp_path / "a.txt", "a")
        write_text_atomic(tmp_path / "a.txt", "b")
    assert list(tmp_path.iterdir()) == []


def test_an_unwritable_folder_is_reported_against_the_output_name(case, capsys):
    folder = Path("/sys")
    probe = folder / ".slipslide-probe"
    try:
        probe.write_text("x")
    except OSError:
        pass
    else:  # pragma: no cover - a writable /sys
        probe.unlink()
        pytest.skip("no unwritable folder to test with")
    with pytest.raises(PermissionError) as info:
        write_table(folder / "out.csv", {"x": [1]})
    assert info.value.filename == str(folder / "out.csv")
    code, err = _run(
        capsys, "compensate", case["log"], "--axles", case["axles"], "-o", folder / "out.csv"
    )
    assert code == 2 and "/sys/out.csv" in err and ".part" not in err


def test_a_folder_as_output_is_refused_up_front(case, capsys):
    (case["dir"] / "events.csv").mkdir()
    out = case["dir"] / "out.csv"
    code, err = _run(
        capsys, "compensate", case["log"], "--axles", case["axles"], "-o", out,
        "--events", case["dir"] / "events.csv",
    )  # fmt: skip
    assert code == 2 and "events.csv" in err and "folder" in err and not out.exists()
