"""``compensate`` by chunks equals the whole-log path (slipslide.chunked, io/chunks.py)."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute
import pyarrow.csv as pacsv
import pytest

from slipslide import chunked
from slipslide.cli import main
from slipslide.counter import unwrap_counts
from slipslide.errors import InputError
from slipslide.io import memory
from slipslide.io.chunks import ChunkStore, scan_log, unwrap_segment
from slipslide.io.config import read_axles
from slipslide.io.logs import read_log, read_signal

ROWS = 500  # rows per chunk in these tests
#: The fused distance's bounds: their widths recovered from each window (slipslide.chunked).
BOUNDS = ("train_distance_lo_m", "train_distance_hi_m")
BOUNDS_TOLERANCE_M = 1e-9


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """The HTL run's first 8000 samples (3 axles, the first slips, an accelerometer;
    simulated for 81 s only: its counters equal the whole run's there),
    then damaged: duplicated rows, short and long gaps, a counter reset and spikes,
    several of them at chunk borders. ``axles.toml`` leaves out the accelerometer,
    ``axles-acc.toml`` has it."""
    from slipslide.sim import load_scenario, simulate, write_run

    scenario = dataclasses.replace(load_scenario("htl"), max_duration_s=81.0)
    folder = tmp_path_factory.mktemp("chunked")
    write_run(simulate(scenario, np.random.default_rng(1)), folder)
    axles = (folder / "axles.toml").read_text()
    assert "[accelerometer]" in axles
    (folder / "axles-acc.toml").write_text(axles)
    (folder / "axles.toml").write_text(re.sub(r"\[accelerometer\][^\[]*", "", axles))
    # every axle driven: the bounds' creep widening makes them asymmetric (C_lo != C_hi)
    (folder / "axles-driven.toml").write_text(axles.replace("powered = false", "powered = true"))
    table = pacsv.read_csv(folder / "log.csv")
    n = 8000
    t = table.column("time_s").to_numpy()[:n]
    names = [c for c in table.column_names if c not in ("time_s", "accel_mps2")]
    counts = {c: table.column(c).to_numpy()[:n].copy() for c in names}
    counts["accel_mps2"] = table.column("accel_mps2").to_numpy()[:n]
    keep = np.ones(n, bool)
    keep[2498:2501] = False  # a short gap across a border
    keep[5100:5300] = False  # a long gap
    idx = np.flatnonzero(keep)
    idx = np.sort(np.concatenate([idx, [3499, 3499, 4200]]))  # duplicated rows
    t2 = t[idx]
    c2 = {c: v[idx].copy() for c, v in counts.items()}
    first, second = names[0], names[1]
    c2[first][6500:] = (c2[first][6500:] - c2[first][6500]) % 65536  # a reset
    for k in (1996, 3000, 4499):  # spikes: before, at and after borders
        c2[second][k] = (c2[second][k] + 30000) % 65536
    pacsv.write_csv(pa.table({"time_s": t, **counts}), folder / "clean.csv")
    pacsv.write_csv(pa.table({"time_s": t2, **c2}), folder / "damaged.csv")
    return folder


def _compensate(folder: Path, log: str, out: str, *extra: str, axles: str = "axles.toml") -> str:
    code = main(
        ["compensate", str(folder / log), "--axles", str(folder / axles),
         "-o", str(folder / out), "--json", *extra]
    )  # fmt: skip
    assert code == 0
    return (folder / out).read_text() if out.endswith(".csv") else ""


def test_the_scan_equals_read_log_and_the_unwrap_equals_unwrap_counts(run_dir, tmp_path):
    config = read_axles(run_dir / "axles.toml")
    log = read_log(run_dir / "damaged.csv", config.axles, sample_rate_hz=config.sample_rate_hz)
    accel = read_signal(run_dir / "damaged.csv", "accel_mps2", log)
    assert len(log.segments) == 3 and log.breaks == ["gap", "reset"]
    for rows in (ROWS, 333):
        folder = tmp_path / str(rows)
        folder.mkdir()
        scanned = scan_log(
            run_dir / "damaged.csv",
            config.axles,
            sample_rate_hz=config.sample_rate_hz,
            chunk_rows=rows,
            folder=folder,
            accel_column="accel_mps2",
        )
        assert scanned.segments == log.segments and scanned.breaks == log.breaks
        assert scanned.warnings == log.warnings
        np.testing.assert_array_equal(scanned.time(0, scanned.size), log.time_s)
        np.testing.assert_array_equal(scanned.store.read("rows", 0, scanned.size), log.rows)
        np.testing.assert_array_equal(scanned.store.read("a", 0, scanned.size), accel)
        counters = scanned.counters(0, scanned.size)
        for j, name in enumerate(config.axles):
            np.testing.assert_array_equal(counters[:, j], log.counters[name])
        for seg in log.segments:
            store = ChunkStore(folder, "unwrapped")
            spikes = unwrap_segment(scanned, seg, config.axles, 70.0, rows, store)
            got = store.read("n", 0, store.size)
            for j, (name, axle) in enumerate(config.axles.items()):
                want = unwrap_counts(log.counters[name][seg], axle, sample_rate_hz=100.0)
                np.testing.assert_array_equal(got[:, j], want.counts)
                np.testing.assert_array_equal(spikes[j], want.spikes + seg.start)
            store.remove()


@pytest.mark.parametrize("log", ["clean.csv", "damaged.csv"])
def test_the_paper_method_by_chunks_writes_the_same_files(run_dir, log, capsys):
    capsys.readouterr()
    whole = _compensate(run_dir, log, "whole.csv", "--method", "paper", "--events",
                        str(run_dir / "ev-whole.csv"))  # fmt: skip
    out_whole = capsys.readouterr()
    parts = _compensate(run_dir, log, "parts.csv", "--method", "paper", "--events",
                        str(run_dir / "ev-parts.csv"), "--chunk-rows", str(ROWS))  # fmt: skip
    out_parts = capsys.readouterr()
    assert parts == whole  # byte for byte
    assert (run_dir / "ev-parts.csv").read_text() == (run_dir / "ev-whole.csv").read_text()
    assert out_parts.err == out_whole.err  # the same warnings
    assert out_parts.out.replace("parts.csv", "whole.csv") == out_whole.out


@pytest.mark.parametrize(
    ("log", "axles"),
    [
        ("clean.csv", "axles.toml"),
        ("damaged.csv", "axles-acc.toml"),
        ("damaged.csv", "axles-driven.toml"),
    ],
)
def test_the_fusion_by_chunks_equals_the_whole_log(run_dir, log, axles, capsys):
    capsys.readouterr()
    _compensate(run_dir, log, "whole.parquet", "--events", str(run_dir / "ev-whole.csv"),
                axles=axles)  # fmt: skip
    out_whole = capsys.readouterr()
    _compensate(run_dir, log, "parts.parquet", "--events", str(run_dir / "ev-parts.csv"),
                "--chunk-rows", str(ROWS), axles=axles)  # fmt: skip
    out_parts = capsys.readouterr()
    import pyarrow.parquet as pq

    whole = pq.read_table(run_dir / "whole.parquet")
    parts = pq.read_table(run_dir / "parts.parquet")
    assert parts.schema.equals(whole.schema)
    assert parts.num_rows == whole.num_rows
    for name in whole.column_names:
        a, b = whole.column(name).to_numpy(), parts.column(name).to_numpy()
        if name in BOUNDS:
            np.testing.assert_allclose(b, a, rtol=0, atol=BOUNDS_TOLERANCE_M, err_msg=name)
        else:  # distances, speeds, states, flags: bit for bit
            np.testing.assert_array_equal(b, a, err_msg=name)
    if axles == "axles-driven.toml":  # the two widths carried apart across the windows
        d, lo, hi = (whole.column(c).to_numpy() for c in ("train_distance_m", *BOUNDS))
        assert np.max((d - lo) - (hi - d)) > 0.1
    events = (run_dir / "ev-parts.csv").read_text()
    assert events == (run_dir / "ev-whole.csv").read_text() and events.count("\n") > 5
    assert out_parts.err == out_whole.err
    # the summary as written, but for its final bounds: rounding of their recovered widths
    summary_parts = json.loads(out_parts.out.replace("parts.parquet", "whole.parquet"))
    summary_whole = json.loads(out_whole.out)
    for key in BOUNDS:
        got, want = summary_parts["train"].pop(key), summary_whole["train"].pop(key)
        assert abs(got - want) <= BOUNDS_TOLERANCE_M, key
    assert summary_parts == summary_whole


def test_a_failure_midway_leaves_the_old_output_and_no_temporary_file(
    run_dir, tmp_path, monkeypatch
):
    (tmp_path / "axles.toml").write_text((run_dir / "axles.toml").read_text())
    (tmp_path / "log.csv").write_text((run_dir / "damaged.csv").read_text())
    out = tmp_path / "out.csv"
    out.write_text("the previous output\n")
    calls = []
    real = chunked._Writer.write

    def failing(self, columns):
        calls.append(1)
        if len(calls) == 4:
            raise OSError(28, "No space left on device")
        real(self, columns)

    monkeypatch.setattr(chunked._Writer, "write", failing)
    code = main(["compensate", str(tmp_path / "log.csv"), "--axles",
                 str(tmp_path / "axles.toml"), "-o", str(out), "--chunk-rows", str(ROWS)])  # fmt: skip
    assert code != 0 and len(calls) == 4
    assert out.read_text() == "the previous output\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["axles.toml", "log.csv", "out.csv"]


def test_a_bad_cell_in_a_later_chunk_is_named_with_its_row(run_dir, tmp_path, capsys):
    text = (run_dir / "clean.csv").read_text().splitlines()
    cells = text[3001].split(",")
    cells[1] = "x"
    text[3001] = ",".join(cells)
    (tmp_path / "log.csv").write_text("\n".join(text) + "\n")
    (tmp_path / "axles.toml").write_text((run_dir / "axles.toml").read_text())
    code = main(["compensate", str(tmp_path / "log.csv"), "--axles",
                 str(tmp_path / "axles.toml"), "-o", str(tmp_path / "o.csv"),
                 "--chunk-rows", str(ROWS)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "row 3001" in err and "Traceback" not in err, err
    assert not (tmp_path / "o.csv").exists()


def test_big_logs_take_the_chunked_path_by_themselves(run_dir, monkeypatch):
    log, axles = run_dir / "clean.csv", run_dir / "axles.toml"
    assert memory.chunk_rows_for(log, axles) is None  # small: the whole-log path
    monkeypatch.setattr(memory, "CHUNKED_ABOVE_BYTES", 1000)
    assert memory.chunk_rows_for(log, axles) == memory.DEFAULT_CHUNK_ROWS


def test_the_chunked_path_refuses_up_front_what_would_not_fit(run_dir, monkeypatch, tmp_path):
    config = read_axles(run_dir / "axles.toml")
    monkeypatch.setattr(memory, "available_bytes", lambda: 5_000_000)
    assert memory.chunked_bytes(8000, 4, ROWS) < 4_000_000  # fits by small chunks
    scan_log(run_dir / "clean.csv", config.axles, chunk_rows=ROWS, folder=tmp_path)
    with pytest.raises(Exception, match="would need about") as info:
        scan_log(run_dir / "clean.csv", config.axles, chunk_rows=10**6, folder=tmp_path)
    assert "--chunk-rows" in str(info.value)


@pytest.mark.parametrize("log", ["clean.csv", "damaged.csv"])
def test_a_reference_axle_by_chunks_writes_the_same_files(run_dir, log, capsys):
    """Refused intervals rebuilt from the reference axle's speed (5 on the clean log, one
    before the long gap and the reset of the damaged one, its correction carried through
    the later parts): byte for byte, the events and the summary too."""
    (run_dir / "reference.toml").write_text(
        '[settings]\nreference_axle = "tach3"\nreference_tolerance_mps = 0.5\n'
    )
    extra = ("--method", "paper", "--settings", str(run_dir / "reference.toml"))
    capsys.readouterr()
    _compensate(run_dir, log, "whole.csv", *extra, "--events", str(run_dir / "ev-whole.csv"),
                "--chunk-rows", "0")  # fmt: skip
    out_whole = capsys.readouterr()
    _compensate(run_dir, log, "parts.csv", *extra, "--events", str(run_dir / "ev-parts.csv"),
                "--chunk-rows", str(ROWS))  # fmt: skip
    out_parts = capsys.readouterr()
    assert (run_dir / "parts.csv").read_text() == (run_dir / "whole.csv").read_text()
    events = (run_dir / "ev-whole.csv").read_text()
    assert (run_dir / "ev-parts.csv").read_text() == events
    assert events.count(',"tach3"\n') == (5 if log == "clean.csv" else 1)  # rebuilt
    assert out_parts.err == out_whole.err
    assert out_parts.out.replace("parts.csv", "whole.csv") == out_whole.out
    # by chunks indeed: the rebuilt intervals are applied as the chunks are written
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(chunked._Run, "_referenced", lambda *args: None)
        _compensate(run_dir, log, "off.csv", *extra, "--chunk-rows", str(ROWS))
    assert (run_dir / "off.csv").read_text() != (run_dir / "whole.csv").read_text()


def test_an_unknown_reference_axle_is_named_by_chunks_as_over_the_whole_log(run_dir, tmp_path):
    axles = tmp_path / "axles.toml"
    axles.write_text((run_dir / "axles.toml").read_text() + '\n[settings]\nreference_axle = "x"\n')
    with pytest.raises(InputError, match="no axle 'x'") as info:
        chunked.compensate_chunked(run_dir / "clean.csv", axles, tmp_path / "o.csv",
                                   method="paper", chunk_rows=ROWS)  # fmt: skip
    assert info.value.field == "settings.reference_axle"


@pytest.mark.parametrize("rate", [None, 100.0])
@pytest.mark.parametrize("unit", [1.0, 1000.0])
def test_the_scan_measures_the_rate_as_read_log(tmp_path, rate, unit):
    """Jittered times, in seconds or milliseconds, with or without the axles file's rate."""
    from slipslide import Axle

    rng = np.random.default_rng(3)
    n = 3000
    t = np.arange(n) * 0.01 + rng.uniform(-0.002, 0.002, n)
    t[0] = 0.0
    counts = np.cumsum(rng.integers(0, 5, n)) % 65536
    path = tmp_path / "log.csv"
    pacsv.write_csv(pa.table({"time_s": t * unit, "a1": counts}), path)
    axles = {"a1": Axle(circumference_m=3.0)}
    log = read_log(path, axles, sample_rate_hz=rate)
    scanned = scan_log(path, axles, sample_rate_hz=rate, chunk_rows=700, folder=tmp_path)
    assert scanned.sample_rate_hz == log.sample_rate_hz
    assert scanned.warnings == log.warnings and len(log.warnings) == (unit > 1)
    np.testing.assert_array_equal(scanned.time(0, scanned.size), log.time_s)


@pytest.mark.slow
def test_a_signal_while_compensating_by_chunks_leaves_no_temporary(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    n = 600_000
    t = np.arange(n) / 100.0
    pulses = np.floor(np.cumsum(np.minimum(t * 0.3, 20.0)) / 100.0 / 0.05).astype(np.int64)
    pacsv.write_csv(
        pa.table({"time_s": t, "a1": pulses % 65536, "a2": (pulses + 7) % 65536}),
        tmp_path / "log.csv",
    )
    (tmp_path / "axles.toml").write_text(
        "sample_rate_hz = 100.0\n[axles.a1]\ncircumference_m = 3.0\n"
        "[axles.a2]\ncircumference_m = 3.0\n"
    )
    (tmp_path / "out.csv").write_text("old")
    cmd = [sys.executable, "-m", "slipslide", "compensate", str(tmp_path / "log.csv"),
           "--axles", str(tmp_path / "axles.toml"), "-o", str(tmp_path / "out.csv"),
           "--chunk-rows", "20000"]  # fmt: skip
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (list(tmp_path.glob(".out.csv.*.part")) and list(tmp_path.glob(".out.csv.*.tmp"))):
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline
        time.sleep(0.005)
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 143, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["axles.toml", "log.csv", "out.csv"]
    assert (tmp_path / "out.csv").read_text() == "old"


def _same_fused_outputs(folder: Path, whole: str, parts: str) -> None:
    """The two Parquet outputs agree as the fusion's tests demand (bit for bit but the
    bounds)."""
    import pyarrow.parquet as pq

    a_table, b_table = pq.read_table(folder / whole), pq.read_table(folder / parts)
    assert b_table.schema.equals(a_table.schema) and b_table.num_rows == a_table.num_rows
    for name in a_table.column_names:
        a, b = a_table.column(name).to_numpy(), b_table.column(name).to_numpy()
        if name in BOUNDS:
            np.testing.assert_allclose(b, a, rtol=0, atol=BOUNDS_TOLERANCE_M, err_msg=name)
        else:
            np.testing.assert_array_equal(b, a, err_msg=name)


def _both_paths(folder: Path, log: str, *extra: str, axles: str, capsys, out: str = "parquet"):  # type: ignore[no-untyped-def]
    """The whole-log path's and the chunked path's stderr and stdout (outputs written to
    whole.OUT and parts.OUT)."""
    capsys.readouterr()
    _compensate(folder, log, f"whole.{out}", *extra, "--chunk-rows", "0", axles=axles)
    out_whole = capsys.readouterr()
    _compensate(folder, log, f"parts.{out}", *extra, "--chunk-rows", str(ROWS), axles=axles)
    out_parts = capsys.readouterr()
    said_parts = out_parts.out.replace(f"parts.{out}", f"whole.{out}")
    if said_parts.startswith("{"):  # --json: the bounds to BOUNDS_TOLERANCE_M
        _same_summary(json.loads(said_parts), json.loads(out_whole.out))
    else:
        assert said_parts == out_whole.out
    return out_whole.err, out_parts.err


def _same_summary(parts: Any, whole: Any, key: str = "") -> None:
    """Two ``--json`` summaries agree: equal, but a bound's value (its key ends
    ``_lo_m`` or ``_hi_m``) to :data:`BOUNDS_TOLERANCE_M`."""
    if isinstance(whole, dict):
        assert isinstance(parts, dict) and list(parts) == list(whole), key
        for k in whole:
            _same_summary(parts[k], whole[k], k)
    elif isinstance(whole, list):
        assert isinstance(parts, list) and len(parts) == len(whole), key
        for a, b in zip(parts, whole, strict=True):
            _same_summary(a, b, key)
    elif isinstance(whole, float) and key.endswith(("_lo_m", "_hi_m")):
        assert abs(parts - whole) <= BOUNDS_TOLERANCE_M, (key, parts, whole)
    else:
        assert parts == whole, (key, parts, whole)


def test_a_settings_files_fusion_table_and_paper_keys_by_chunks(run_dir, tmp_path, capsys):
    """The settings file's [fusion] table is used (it changes the result) and its
    paper-only [settings] keys are said to be ignored, as over the whole log."""
    (run_dir / "settings.toml").write_text(
        '[settings]\nonset = "search-back"\nmax_gap_s = 1.0\n'
        "[fusion]\njerk_rate_std_mps4 = 9.0\nspeed_gate_mps = 0.2\n"
    )
    extra = ("--settings", str(run_dir / "settings.toml"))
    err_whole, err_parts = _both_paths(run_dir, "damaged.csv", *extra, axles="axles-acc.toml",
                                       capsys=capsys)  # fmt: skip
    assert err_parts == err_whole
    assert (
        "onset sets the paper's per-axle method only: the fusion (the default) ignores it"
        in err_whole
    )
    _same_fused_outputs(run_dir, "whole.parquet", "parts.parquet")
    import pyarrow.parquet as pq

    _compensate(run_dir, "damaged.csv", "plain.parquet", "--chunk-rows", str(ROWS),
                axles="axles-acc.toml")  # fmt: skip
    plain = pq.read_table(run_dir / "plain.parquet").column("train_speed_mps").to_numpy()
    tuned = pq.read_table(run_dir / "parts.parquet").column("train_speed_mps").to_numpy()
    assert not np.array_equal(plain, tuned)  # the [fusion] table was read


@pytest.fixture(scope="module")
def bad_dir(tmp_path_factory) -> Path:
    """A 120 s, 50 Hz run (6000 rows) whose axles file is wrong: axle 'b' declared with
    75 pulses a turn (it gives 60), the accelerometer's sign backwards; axle 'c' slips,
    'd' never counts (dead: left out of the checks, known only at the end), a long gap
    splits the log in two (``log.csv``: standing, ``moving.csv``: at speed)."""
    from tests.test_fusion import DRIVEN, FREE, bump, counts, motion, wheel_distance

    rate = 50.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    rng = np.random.default_rng(5)
    accel = np.gradient(v, 1.0 / rate) + 0.02 + rng.normal(0.0, 0.05, v.size)
    columns = {
        "time_s": t,
        "a": counts(x, FREE) % 65536,
        "b": counts(x, FREE, 0.6) % 65536,
        "c": counts(wheel_distance(v + bump(t, 20.0, 8.0, 2.0), rate), DRIVEN) % 65536,
        "d": np.full(v.size, 1234),
        "accel": accel,
    }
    folder = tmp_path_factory.mktemp("bad")
    # a long gap standing, or moving at 12 m/s (the counted distances step by 24 m there)
    for log, (t0, t1) in (("log.csv", (113.0, 115.0)), ("moving.csv", (60.0, 62.0))):
        keep = (t < t0) | (t > t1)
        pacsv.write_csv(pa.table({k: c[keep] for k, c in columns.items()}), folder / log)
    (folder / "axles.toml").write_text(
        f"sample_rate_hz = {rate}\n"
        '[accelerometer]\ncolumn = "accel"\nsign = -1.0\n'
        "[axles.a]\ncircumference_m = 3.0188\npowered = false\n"
        "[axles.b]\ncircumference_m = 3.0188\npulses_per_rev = 75\npowered = false\n"
        "[axles.c]\ncircumference_m = 2.9714\npowered = true\n"
        "[axles.d]\ncircumference_m = 3.0188\npowered = false\n"
    )
    return folder


@pytest.mark.parametrize("log", ["log.csv", "moving.csv"])
def test_the_plausibility_checks_by_chunks_warn_as_over_the_whole_log(bad_dir, log, capsys):
    """A wrong pulses_per_rev and a backward accelerometer: both warned about, the same
    lines by chunks (the counted distances kept on disk, the factors checked once the
    dead axles are known; the sign before fusing, the axle that never counts left out
    (with it in the axles file the log goes to the whole-log path, rule 0; without it by chunks),
    the accelerometer then left out of the fusion); a gap at speed does not hide the sign
    (the samples around a break are left out: the step over the gap had made the
    correlation -0.30, no warning)."""
    err_whole, err_parts = _both_paths(bad_dir, log, axles="axles.toml", capsys=capsys)
    # 'd' never counts: the batch fusion leaves it out of the whole log (docs/fusion.md
    # Step 3 rule 0), which the chunked path hands to the whole-log one, saying so
    said = "a counter that never changes while another does (not done by chunks)"
    fallback = [line for line in err_parts.splitlines(keepends=True) if said in line]
    assert len(fallback) == 1, err_parts
    assert err_parts.replace(fallback[0], "") == err_whole
    assert "'b' x0.8" in err_whole and "pulses_per_rev" in err_whole
    assert "axle 'd' never moves" in err_whole
    # declared -1 and reading against the axles: the advice is the other sign
    assert err_whole.count("left out, the train fused from the axles alone") == 1
    assert "set [accelerometer] sign = 1\n" in err_whole
    _same_fused_outputs(bad_dir, "whole.parquet", "parts.parquet")
    # without 'd' the checks run by chunks, and say the same
    live = bad_dir / "live.toml"
    text = (bad_dir / "axles.toml").read_text()
    live.write_text(text.replace("[axles.d]\ncircumference_m = 3.0188\npowered = false\n", ""))
    err_whole, err_parts = _both_paths(bad_dir, log, axles="live.toml", capsys=capsys)
    assert err_parts == err_whole
    assert "'b' x0.8" in err_whole and "not done by chunks" not in err_parts
    _same_fused_outputs(bad_dir, "whole.parquet", "parts.parquet")


@pytest.fixture(scope="module")
def sign_dir(tmp_path_factory) -> Path:
    """The two-powered run's first 60 s (6000 rows at 100 Hz, an accelerometer; the
    first 100 s of HTL vary too little for the sign check to say anything):
    ``log.csv`` as simulated, ``flipped.csv`` with the accelerometer's column negated,
    ``flipped-gap.csv`` that with a long gap at speed (two parts); ``axles.toml``
    declares the accelerometer, ``none.toml`` is that without its table."""
    from slipslide.sim import load_scenario, simulate, write_run

    scenario = dataclasses.replace(load_scenario("two-powered"), max_duration_s=60.0)
    folder = tmp_path_factory.mktemp("sign")
    write_run(simulate(scenario, np.random.default_rng(1)), folder)
    axles = (folder / "axles.toml").read_text()
    assert "[accelerometer]" in axles
    (folder / "none.toml").write_text(re.sub(r"\[accelerometer\][^\[]*", "", axles))
    table = pacsv.read_csv(folder / "log.csv")
    columns = {c: table.column(c).to_numpy() for c in table.column_names}
    columns["accel_mps2"] = -columns["accel_mps2"]
    pacsv.write_csv(pa.table(columns), folder / "flipped.csv")
    keep = np.ones(columns["time_s"].size, bool)
    keep[3000:3300] = False  # 3 s: a long gap, at speed
    pacsv.write_csv(pa.table({k: v[keep] for k, v in columns.items()}), folder / "flipped-gap.csv")
    columns["accel_mps2"] = -columns["accel_mps2"] / 9.80665  # as mounted, but in g
    pacsv.write_csv(pa.table(columns), folder / "in-g.csv")
    return folder


LEFT_OUT = "left out, the train fused from the axles alone"


def test_an_accelerometer_in_g_is_left_out_before_fusing(sign_dir, capsys):
    """The accelerometer's column in g (0.102 of m/s^2): both paths say its gain on the
    axles' acceleration and fuse without it, as for a backwards one (the same outputs
    as the axles file without an accelerometer, by chunks as over the whole log)."""
    import pyarrow.parquet as pq

    err = {}
    for axles in ("axles.toml", "none.toml"):
        for rows in ("0", str(ROWS)):
            capsys.readouterr()
            _compensate(sign_dir, "in-g.csv", f"g-{axles}-{rows}.parquet", "--chunk-rows",
                        rows, axles=axles)  # fmt: skip
            err[axles, rows] = capsys.readouterr().err.replace(f"g-{axles}-{rows}", "out")
    said = [line for line in err["axles.toml", "0"].splitlines() if "the accelerometer" in line]
    assert err["axles.toml", str(ROWS)] == err["axles.toml", "0"]
    assert len(said) == 1 and LEFT_OUT in said[0] and "give its column in m/s^2" in said[0]
    gain = float(re.search(r"reads ([0-9.]+) times the axles' acceleration", said[0])[1])
    assert 0.05 < gain < 0.15
    for rows in ("0", str(ROWS)):
        a_table = pq.read_table(sign_dir / f"g-axles.toml-{rows}.parquet")
        assert a_table.equals(pq.read_table(sign_dir / f"g-none.toml-{rows}.parquet"))


@pytest.mark.parametrize("log", ["flipped.csv", "flipped-gap.csv"])
def test_a_backwards_accelerometer_is_left_out_before_fusing(sign_dir, log, capsys):
    """The accelerometer's column negated: both paths check it before fusing and fuse
    without it, saying so once; every output equals the run whose axles file declares no
    accelerometer, bit for bit (the bounds too), by chunks as over the whole log; fused
    with it the train would differ."""
    import pyarrow.parquet as pq

    from slipslide.pipeline import read_inputs

    err = {}
    for axles in ("axles.toml", "none.toml"):
        for rows in ("0", str(ROWS)):
            capsys.readouterr()
            _compensate(sign_dir, log, f"{axles}-{rows}.parquet", "--chunk-rows", rows,
                        axles=axles)  # fmt: skip
            err[axles, rows] = capsys.readouterr().err.replace(f"{axles}-{rows}", "out")
    err_whole = err["axles.toml", "0"]
    assert err["axles.toml", str(ROWS)] == err_whole
    said = [line for line in err_whole.splitlines() if "the accelerometer" in line]
    assert len(said) == 1 and LEFT_OUT in said[0], err_whole
    assert re.search(r"\(correlation -0\.9\d with their acceleration\)", said[0])
    assert said[0].endswith("if it points backwards set [accelerometer] sign = -1")
    for rows in ("0", str(ROWS)):  # the same warnings but that one, the same outputs
        assert err["none.toml", rows] == err_whole.replace(said[0] + "\n", "")
        a_table = pq.read_table(sign_dir / f"axles.toml-{rows}.parquet")
        b_table = pq.read_table(sign_dir / f"none.toml-{rows}.parquet")
        assert a_table.equals(b_table)
    _same_fused_outputs(sign_dir, "axles.toml-0.parquet", f"axles.toml-{ROWS}.parquet")
    if log == "flipped.csv":  # fused with the backwards accelerometer: another train
        from slipslide.fusion import fuse

        inputs = read_inputs(sign_dir / log, sign_dir / "axles.toml")
        counts = {n: unwrap_counts(inputs.log.counters[n], a).counts
                  for n, a in inputs.config.axles.items()}  # fmt: skip
        with_it = fuse(counts, inputs.config.axles, inputs.log.sample_rate_hz,
                       accel=inputs.accel_mps2, vehicle=inputs.config.vehicle,
                       check_accel=False)  # fmt: skip
        left_out = pq.read_table(sign_dir / "axles.toml-0.parquet").column("train_distance_m")
        assert np.max(np.abs(with_it.distance_m - left_out.to_numpy())) > 0.01
        # fuse() itself checks too (arrays, no file): left out, said in its warnings
        checked = fuse(counts, inputs.config.axles, inputs.log.sample_rate_hz,
                       accel=inputs.accel_mps2, vehicle=inputs.config.vehicle)  # fmt: skip
        np.testing.assert_array_equal(checked.distance_m, left_out.to_numpy())
        assert len(checked.warnings) == 1 and LEFT_OUT in checked.warnings[0]
        assert not with_it.warnings


def test_evaluate_says_it_left_a_backwards_accelerometer_out(sign_dir, capsys):
    """``evaluate`` fuses as ``compensate`` does, and says what it left out (a new user
    found it silent): on stderr, and in --json's warnings."""
    args = ["evaluate", "--log", str(sign_dir / "flipped.csv"), "--axles",
            str(sign_dir / "axles.toml"), "--truth", str(sign_dir / "truth.csv")]  # fmt: skip
    capsys.readouterr()
    assert main(args) == 0
    err = capsys.readouterr().err
    assert sum(LEFT_OUT in line for line in err.splitlines()) == 1, err
    assert main([*args, "--json"]) == 0
    out = capsys.readouterr().out
    assert sum(LEFT_OUT in w for w in json.loads(out)["warnings"]) == 1


@pytest.mark.parametrize("rows", ["0", str(ROWS)])
def test_compensate_json_carries_the_warnings(sign_dir, rows, capsys):
    """``compensate --json``: stdout's document has every warning stderr printed (a
    script that reads stdout would miss them), by chunks as over the whole log."""
    capsys.readouterr()
    _compensate(sign_dir, "flipped-gap.csv", "j.parquet", "--chunk-rows", rows)  # --json
    captured = capsys.readouterr()
    printed = [line.removeprefix("slipslide: warning: ") for line in captured.err.splitlines()]
    doc = json.loads(captured.out)
    assert doc["warnings"] == printed and len(printed) >= 2  # the gap's split and LEFT_OUT
    assert any(LEFT_OUT in w for w in doc["warnings"])


def test_an_accelerometer_that_reads_with_the_axles_is_fused_as_before(sign_dir):
    """The accelerometer as mounted: no warning, and the train is the one ``fuse`` gives
    with it (the check before fusing changes nothing)."""
    from slipslide.fusion import fuse
    from slipslide.pipeline import compensate_log

    res = compensate_log(sign_dir / "log.csv", sign_dir / "axles.toml")
    assert not [w for w in res.warnings if "the accelerometer" in w]
    inputs = res.inputs
    assert inputs.accel_mps2 is not None and res.train is not None
    counts = {n: unwrap_counts(inputs.log.counters[n], a).counts
              for n, a in inputs.config.axles.items()}  # fmt: skip
    with_it = fuse(counts, inputs.config.axles, inputs.log.sample_rate_hz,
                   accel=inputs.accel_mps2, vehicle=inputs.config.vehicle)  # fmt: skip
    np.testing.assert_array_equal(res.train.distance_m, with_it.distance_m)
    np.testing.assert_array_equal(res.train.distance_hi_m, with_it.distance_hi_m)


def test_the_truncation_method_by_chunks_writes_the_same_files(run_dir, capsys):
    """The truncation baseline's running sums carried over the chunks and its three parts:
    byte for byte."""
    log = "damaged.csv"
    extra = ("--method", "truncation")
    err_whole, err_parts = _both_paths(run_dir, log, *extra, axles="axles.toml", capsys=capsys,
                                       out="csv")  # fmt: skip
    assert err_parts == err_whole
    whole = (run_dir / "whole.csv").read_text()
    assert (run_dir / "parts.csv").read_text() == whole
    table = pacsv.read_csv(run_dir / "whole.csv")
    clipped = sum(int(pa.compute.sum(table.column(c)).as_py()) for c in table.column_names
                  if c.endswith("_slip"))  # fmt: skip
    assert clipped > 0
    # by chunks indeed (not the whole-log fallback): without the carried sums it differs
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(chunked._Truncation, "apply", lambda self, block: None)
        _compensate(run_dir, log, "off.csv", *extra, "--chunk-rows", str(ROWS))
    assert (run_dir / "off.csv").read_text() != whole


def test_what_still_takes_the_whole_log_path_says_so(tmp_path, monkeypatch, capsys):
    """Speed channels beside an accelerometer are not done by chunks: asked for by chunks,
    or too big for the whole-log path, the run says it goes over the whole log in memory
    (and how much)."""
    n = 2000
    t = np.arange(n) / 100.0
    v = np.round(np.minimum(t * 3.6, 40.0), 1)
    pacsv.write_csv(pa.table({"time_s": t, "v1": v, "a": np.where(t < 11.1, 1.0, 0.0)}),
                    tmp_path / "log.csv")  # fmt: skip
    (tmp_path / "axles.toml").write_text(
        'sample_rate_hz = 100.0\n[axles.v1]\nsignal = "speed_kmh"\nresolution = 0.1\n'
        '[accelerometer]\ncolumn = "a"\n'
    )
    capsys.readouterr()
    _compensate(tmp_path, "log.csv", "whole.csv", "--chunk-rows", "0")
    plain = capsys.readouterr().err
    assert "chunks" not in plain
    _compensate(tmp_path, "log.csv", "forced.csv", "--chunk-rows", str(ROWS))
    err = capsys.readouterr().err
    assert err.endswith(plain)  # one line before the whole-log path's
    assert (
        "an accelerometer beside speed channels (not done by chunks): compensated over the "
        "whole log" in err
    )
    assert "GB" not in err  # small: the whole-log path is fine
    assert (tmp_path / "forced.csv").read_text() == (tmp_path / "whole.csv").read_text()
    monkeypatch.setattr(memory, "CHUNKED_ABOVE_BYTES", 1000)  # as if it were big
    _compensate(tmp_path, "log.csv", "big.csv")
    err = capsys.readouterr().err
    assert "speed channels" in err and "which needs about 0.0 GB" in err
    assert (tmp_path / "big.csv").read_text() == (tmp_path / "whole.csv").read_text()


def test_the_low_rate_warning_by_chunks(tmp_path, capsys):
    """A 10 Hz log under the paper's method: its quantisation warning by chunks too."""
    from tests.test_fusion import DRIVEN, FREE, counts, motion

    rate = 10.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    pacsv.write_csv(
        pa.table({"time_s": t, "a": counts(x, FREE) % 65536, "c": counts(x, DRIVEN) % 65536}),
        tmp_path / "log.csv",
    )
    (tmp_path / "axles.toml").write_text(
        f"sample_rate_hz = {rate}\n[axles.a]\ncircumference_m = 3.0188\npowered = false\n"
        "[axles.c]\ncircumference_m = 2.9714\npowered = true\n"
    )
    err_whole, err_parts = _both_paths(tmp_path, "log.csv", "--method", "paper",
                                       axles="axles.toml", capsys=capsys, out="csv")  # fmt: skip
    assert err_parts == err_whole and "quantisation noise at 10 Hz" in err_whole
    assert (tmp_path / "parts.csv").read_text() == (tmp_path / "whole.csv").read_text()


@pytest.mark.parametrize(
    ("trusted", "island_n", "end"),
    [
        ("1100111", 0, 6),  # no islands: the last trusted sample
        ("1100111", 4, 1),  # a short run after a gap at the end: undecided, held
        ("1100111", 3, 6),  # as long as an island can be: decided
        ("1111111", 4, 6),  # one run from the window's start: decided
        ("0000111", 4, -1),  # nothing decided: the whole window is held
        ("0000000", 4, -1),
        ("1101100", 4, 4),  # the run is followed by a gap: decided (rule 5b kept it)
    ],
)
def test_a_window_ends_before_a_trusted_run_that_may_be_an_island(trusted, island_n, end):
    """Step 3 rule 5b by windows: a short trusted run at a window's end is an island or
    not by what follows it, so the window is written up to the trusted sample before it."""
    flags = np.array([c == "1" for c in trusted])
    assert chunked._window_end(flags, island_n) == end


@pytest.fixture(scope="module")
def slides_dir(tmp_path_factory) -> Path:
    """120 s at 100 Hz, a free-rolling and a driven axle that slide together four times
    (3 s each, 26 s apart: no islands), with an accelerometer: at least three bridged gaps."""
    from tests.test_fusion import DRIVEN, FREE, bump, counts, motion, wheel_distance

    rate = 100.0
    v, _ = motion(rate)
    t = np.arange(v.size) / rate
    slide = sum(bump(t, t0, 3.0, -1.5) for t0 in (10.0, 36.0, 62.0, 88.0))
    wheel = np.maximum(v + slide, 0.0)
    accel = np.gradient(v, 1.0 / rate) + np.random.default_rng(3).normal(0.0, 0.02, v.size)
    folder = tmp_path_factory.mktemp("slides")
    pacsv.write_csv(
        pa.table({"time_s": t, "a": counts(wheel_distance(wheel, rate), FREE) % 65536,
                  "c": counts(wheel_distance(wheel * 1.002, rate), DRIVEN) % 65536,
                  "accel_mps2": accel}),
        folder / "log.csv",
    )  # fmt: skip
    (folder / "axles.toml").write_text(
        f'sample_rate_hz = {rate}\n[accelerometer]\ncolumn = "accel_mps2"\n'
        "[axles.a]\ncircumference_m = 3.0188\npowered = false\n"
        "[axles.c]\ncircumference_m = 2.9714\npowered = true\n"
    )
    return folder


def test_a_gaps_end_speeds_by_chunks_as_over_the_whole_log(slides_dir):
    """Step 3 rule 6's end speeds come from up to ``anchor_s`` of trusted samples beside
    each gap, some near a window's border (137 rows): each window ends where the next one
    holds every sample such a median reads, and the outputs equal the whole log's."""
    import pyarrow.parquet as pq

    _compensate(slides_dir, "log.csv", "whole.parquet")
    _compensate(slides_dir, "log.csv", "parts.parquet", "--chunk-rows", "137")
    _same_fused_outputs(slides_dir, "whole.parquet", "parts.parquet")
    table = pq.read_table(slides_dir / "whole.parquet", columns=["a_used", "c_used"])
    used = (table.column("a_used").to_numpy() + table.column("c_used").to_numpy()) > 0
    assert np.count_nonzero(np.diff(used.astype(np.int8)) == -1) >= 3  # bridged gaps


@pytest.mark.parametrize(
    ("trusted", "anchor_n", "end"),
    [
        ("1111011111", 3, 7),  # a long run at the end: the next gap's anchors held
        ("1111011", 3, 1),  # a run shorter than the anchors at the end: held whole
        ("1110100", 3, 4),  # a run a gap closes: decided, from its start
        ("0111111", 3, 4),
        ("1111111", 1, 6),  # one sample: the last trusted one, as without anchors
    ],
)
def test_a_window_ends_where_the_next_holds_a_gaps_anchors(trusted, anchor_n, end):
    flags = np.array([c == "1" for c in trusted])
    assert chunked._window_end(flags, 0, anchor_n) == end


# --- speed channels by chunks -----------------------------------------------------------

#: A 0.7 s gap in the messages whose empty samples (1989-2002) straddle a chunk border
#: (2000), predicted over; a 2.5 s gap that splits the log.
SPEED_GAPS = ((104.5, 105.2), (150.0, 152.5))


@pytest.fixture(scope="module")
def speed_dir(tmp_path_factory) -> Path:
    """The speed-message run of tests/test_speed_channels.py (two km/h channels at 10-20
    Hz, a backlog at the start, a slip of the powered axle) with :data:`SPEED_GAPS`;
    ``log.parquet`` holds the same rows."""
    import pyarrow.parquet as pq

    from slipslide.io.speeds import read_log as read_speeds
    from test_speed_channels import write_case

    folder = tmp_path_factory.mktemp("speeds")
    log, axles, _ = write_case(folder, gaps=SPEED_GAPS)
    pq.write_table(pacsv.read_csv(log), folder / "log.parquet")
    config = read_axles(axles)
    read = read_speeds(log, config.axles, columns=config.columns)
    empty = np.all([np.isnan(v) for v in read.speeds.values()], axis=0)
    assert empty[1989:2003].all() and len(read.segments) == 2  # the gaps as meant
    return folder


def _same_results(folder: Path, out_whole: Any, out_parts: Any) -> None:
    """whole.parquet and parts.parquet, their events, warnings and summaries agree as
    the chunked path promises (bit for bit but the fused bounds, to 1e-9 m)."""
    _same_fused_outputs(folder, "whole.parquet", "parts.parquet")
    events = (folder / "ev-parts.csv").read_text()
    assert events == (folder / "ev-whole.csv").read_text()
    assert out_parts.err == out_whole.err
    parts = json.loads(out_parts.out.replace("parts.parquet", "whole.parquet"))
    whole = json.loads(out_whole.out)
    for key in BOUNDS if whole.get("train") else ():
        assert abs(parts["train"].pop(key) - whole["train"].pop(key)) <= BOUNDS_TOLERANCE_M
    assert parts == whole


def _whole_and_parts(folder: Path, log: str, *extra: str, capsys, rows: int = ROWS):  # type: ignore[no-untyped-def]
    capsys.readouterr()
    _compensate(folder, log, "whole.parquet", "--events", str(folder / "ev-whole.csv"),
                "--chunk-rows", "0", *extra)  # fmt: skip
    out_whole = capsys.readouterr()
    _compensate(folder, log, "parts.parquet", "--events", str(folder / "ev-parts.csv"),
                "--chunk-rows", str(rows), *extra)  # fmt: skip
    return out_whole, capsys.readouterr()


@pytest.mark.parametrize(
    ("log", "method"), [("log.csv", "fusion"), ("log.parquet", "fusion"), ("log.csv", "paper")]
)
def test_speed_channels_by_chunks_equal_the_whole_log(speed_dir, log, method, capsys, monkeypatch):
    """A log of speed messages by chunks of 500 samples: the same output columns, values
    (the fused bounds to 1e-9 m), events (the slip), warnings and summary as over the
    whole log, across the gap at a chunk border and the split (its distance carried by
    the trapezoid of the speeds at its ends)."""
    # one thread: the whole-log path says its axles' gap lines in the axles' order
    monkeypatch.setenv("SLIPSLIDE_THREADS", "1")
    out_whole, out_parts = _whole_and_parts(speed_dir, log, "--method", method, capsys=capsys)
    assert "not done by chunks" not in out_parts.err
    assert out_whole.err.count(": the distance over the gap before row") == 2  # per axle
    _same_results(speed_dir, out_whole, out_parts)
    assert (speed_dir / "ev-whole.csv").read_text().count("\n") > 1  # the slip


def test_a_speed_channel_that_starts_late_by_chunks(tmp_path, capsys):
    """A channel whose first message comes 0.8 s (15 samples) after the other's and whose
    last comes 0.8 s before it: by chunks of 8 samples its observer still starts at its
    first message going forwards and at its last going backwards (the first and last
    chunks reach them), so the fused result equals the whole log's; the plain grid of
    chunks does not."""
    rng = np.random.default_rng(2)
    rows = []
    for j, (t0, t1) in enumerate(((0.0, 15.0), (0.8, 14.2))):
        t = t0 + np.cumsum(rng.uniform(0.05, 0.1, 350))
        t = t[t < t1]
        v = np.round(np.minimum(t, 20.0) * 0.5 * 3.6, 1)
        rows += [(float(a), j, float(b)) for a, b in zip(t, v, strict=True)]
    rows.sort()
    with open(tmp_path / "log.csv", "w") as fh:
        fh.write("time_s,v1,v2\n")
        for t, j, v in rows:
            fh.write(f"{t:.4f},{v if j == 0 else ''},{v if j == 1 else ''}\n")
    (tmp_path / "axles.toml").write_text(
        "".join(f'[axles.v{i}]\nsignal = "speed_kmh"\nresolution = 0.1\n' for i in (1, 2))
    )
    out_whole, out_parts = _whole_and_parts(tmp_path, "log.csv", capsys=capsys, rows=8)
    _same_results(tmp_path, out_whole, out_parts)
    with pytest.MonkeyPatch.context() as mp:  # the plain grid: the test can fail
        mp.setattr(chunked, "_grid", lambda size, rows, first, last: [
            (a, min(a + rows, size)) for a in range(0, size, rows)
        ])  # fmt: skip
        _compensate(tmp_path, "log.csv", "plain.parquet", "--chunk-rows", "8")
    import pyarrow.parquet as pq

    plain = pq.read_table(tmp_path / "plain.parquet").column("train_distance_m").to_numpy()
    whole = pq.read_table(tmp_path / "whole.parquet").column("train_distance_m").to_numpy()
    assert not np.array_equal(plain, whole)


def test_a_mixed_log_by_chunks_equals_the_whole_log(tmp_path, capsys, monkeypatch):
    """A 100 Hz counter and a sparse km/h channel (its cells empty where it had no
    message): by chunks of 500 rows, across a short gap bridged at a chunk border and a
    long gap that splits the log, the same files and lines as over the whole log."""
    from test_speed_channels import slip, truth

    monkeypatch.setenv("SLIPSLIDE_THREADS", "1")
    rng = np.random.default_rng(4)
    t, v, d = truth(80.0)
    n = 7900
    rows_t = np.arange(n) * 0.01 + rng.uniform(-0.002, 0.002, n)
    rows_t[0] = 0.0
    counts = np.floor(np.interp(rows_t, t, d) / 0.05).astype(np.int64) % 65536
    speed = np.full(n, np.nan)
    msg = np.unique(np.searchsorted(rows_t, np.cumsum(rng.uniform(0.05, 0.1, 1400))))
    msg = msg[msg < n]
    speed[msg] = np.round(np.interp(rows_t[msg], t, v + slip(t)) * 3.6, 1)
    keep = np.ones(n, bool)
    keep[1990:2020] = False  # 0.3 s: bridged, across the border at 2000
    keep[5000:5300] = False  # 3 s: split
    with open(tmp_path / "log.csv", "w") as fh:
        fh.write("time_s,CNT,SPD\n")
        for k in np.flatnonzero(keep):
            cell = "" if np.isnan(speed[k]) else f"{speed[k]:.1f}"
            fh.write(f"{rows_t[k]:.4f},{counts[k]},{cell}\n")
    (tmp_path / "axles.toml").write_text(
        '[axles.cnt]\ncircumference_m = 3.0\ncolumn = "CNT"\npowered = false\n'
        '[axles.spd]\nsignal = "speed_kmh"\nresolution = 0.1\ncolumn = "SPD"\npowered = true\n'
    )
    out_whole, out_parts = _whole_and_parts(tmp_path, "log.csv", capsys=capsys)
    assert "bridged" in out_whole.err and "is estimated from the speeds" in out_whole.err
    _same_results(tmp_path, out_whole, out_parts)


def test_a_speed_only_mdf4_log_by_chunks_equals_the_whole_log(tmp_path, capsys, monkeypatch):
    """MDF4 of speed channels, each on its own time stamps (raw 0.1 km/h steps with a
    conversion): read as one message stream as over the whole log, then by chunks of 500
    samples, across the gap at a border and the split: the same results."""
    asammdf = pytest.importorskip("asammdf")
    from speed_messages import speed_messages
    from test_speed_channels import AXLES, slip, truth

    monkeypatch.setenv("SLIPSLIDE_THREADS", "1")
    t, v, _ = truth()
    wheels = {"AX1_V": v + slip(t), "AX2_V": v}
    log = speed_messages(np.random.default_rng(4), t, wheels, gaps=SPEED_GAPS, backlog=0)
    mdf = asammdf.MDF(version="4.10")
    for name, column in log.columns.items():
        has = np.isfinite(column)
        raw = np.round(column[has] / 0.1).astype(np.uint16)
        mdf.append(
            [asammdf.Signal(raw, log.time_s[has], name=name, conversion={"a": 0.1, "b": 0.0})]
        )
    mdf.save(tmp_path / "bus.mf4", overwrite=True)
    mdf.close()
    (tmp_path / "axles.toml").write_text(AXLES)
    out_whole, out_parts = _whole_and_parts(tmp_path, "bus.mf4", capsys=capsys)
    assert "not done by chunks" not in out_parts.err and "split there" in out_whole.err
    _same_results(tmp_path, out_whole, out_parts)


@pytest.mark.parametrize("method", ["fusion", "paper"])
def test_an_mdf4_log_of_counters_by_chunks_equals_the_whole_log(run_dir, method, capsys):
    """The damaged log (duplicated rows, short and long gaps, a reset, spikes at chunk
    borders) as MDF4, its counters on one time base: read 500 records at a time
    (:func:`slipslide.io.mdf.mdf_batches`), the same results as read whole."""
    asammdf = pytest.importorskip("asammdf")
    table = pacsv.read_csv(run_dir / "damaged.csv")
    t = table.column("time_s").to_numpy()
    mdf = asammdf.MDF(version="4.10")
    names = [c for c in table.column_names if c.startswith("tach")]
    signals = [
        asammdf.Signal(table.column(n).to_numpy().astype(np.uint16), t, name=n) for n in names
    ]
    mdf.append(signals)
    mdf.save(run_dir / "damaged.mf4", overwrite=True)
    mdf.close()
    out_whole, out_parts = _whole_and_parts(run_dir, "damaged.mf4", "--method", method,
                                            capsys=capsys)  # fmt: skip
    assert "not done by chunks" not in out_parts.err and "counter reset" in out_whole.err
    _same_results(run_dir, out_whole, out_parts)


def test_a_speed_log_is_read_by_chunks_where_the_whole_reading_would_not_fit(
    speed_dir, monkeypatch, tmp_path
):
    """A CSV of speed channels only is read by chunks (:mod:`slipslide.io.messages`): not
    refused where reading it whole would not fit (about 120 bytes a message row for 2
    channels) but the chunks do. A stream it leaves to the whole reading (channels out of
    time order) is still refused up front then."""
    from slipslide.io.chunks import scan_speed_log
    from test_speed_channels import _csv, _stream

    config = read_axles(speed_dir / "axles.toml")
    kwargs = {"columns": config.columns, "chunk_rows": ROWS, "folder": tmp_path}
    rows = memory.estimate_rows(speed_dir / "log.csv", 2)
    need = rows * (
        memory.SPEED_READ_BYTES_PER_ROW + 2 * memory.SPEED_READ_BYTES_PER_ROW_PER_CHANNEL
    )
    monkeypatch.setattr(memory, "available_bytes", lambda: int(0.9 * need / memory.HEADROOM))
    assert memory.chunked_bytes(rows, 2, ROWS) < 0.9 * need  # the chunks would fit
    scanned = scan_speed_log(speed_dir / "log.csv", config.axles, **kwargs)
    assert scanned.size > 0 and len(scanned.segments) == 2
    cells = _stream(2 * rows)  # needs more than the log above
    for j in range(50, 150, 10):  # the next channel's message written first
        cells[j], cells[j + 1] = cells[j + 1], cells[j]
    (tmp_path / "unordered.csv").write_text(_csv(cells))
    with pytest.raises(InputError, match="speed messages would need about"):
        scan_speed_log(tmp_path / "unordered.csv", config.axles, **kwargs)
