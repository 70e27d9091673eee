"""``slipslide batch``: a fleet's logs, in process and on a real Dask LocalCluster.

The outputs must equal ``slipslide compensate``'s bit for bit, one bad log must not stop
the others, and the summary must say what each log gave.
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from slipslide import Axle, fleet
from slipslide.cli import main
from slipslide.errors import InputError
from synthetic import counts_from_distance, profile, with_ramp, write_csv

AXLES_TOML = """sample_rate_hz = 100.0
[axles.a1]
circumference_m = 2.9714
powered = true
[axles.a3]
circumference_m = 3.0188
"""
# the second folder's train has other axles: the summary takes the union of the columns
AXLES_B_TOML = """sample_rate_hz = 100.0
[axles.b1]
circumference_m = 3.0426
powered = true
[axles.b2]
circumference_m = 3.0188
"""


def _columns(seed: int, names: tuple[str, str], n: int = 3000) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    speed, wheel = profile(rng, n, slips=1)
    speed, wheel, _ = with_ramp(speed, wheel)
    d1 = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * 0.01])
    d3 = np.concatenate([[0.0], np.cumsum(speed[:-1]) * 0.01])
    return {
        "time_s": np.round(np.arange(d1.size) * 0.01, 2),
        names[0]: counts_from_distance(d1, Axle(circumference_m=2.9714), start=65000),
        names[1]: counts_from_distance(d3, Axle(circumference_m=3.0188), start=12),
    }


@pytest.fixture(scope="module")
def fleet_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """runs/a: two good logs (one with a bridged gap); runs/b: a Parquet log, a broken one."""
    import pyarrow as pa

    root = tmp_path_factory.mktemp("fleet") / "runs"
    (root / "a").mkdir(parents=True)
    (root / "b").mkdir()
    (root / "a" / "axles.toml").write_text(AXLES_TOML)
    (root / "b" / "axles.toml").write_text(AXLES_B_TOML)
    write_csv(root / "a" / "day1.csv", _columns(1, ("a1", "a3")))
    gap = _columns(2, ("a1", "a3"))
    keep = np.ones(gap["time_s"].size, bool)
    keep[1500:1503] = False  # 30 ms missing: bridged with a warning
    write_csv(root / "a" / "day2.csv", {k: v[keep] for k, v in gap.items()})
    b = _columns(3, ("b1", "b2"))
    pq.write_table(pa.table(b), root / "b" / "day1.parquet")
    broken = _columns(4, ("b1", "b2"), n=1200)
    write_csv(root / "b" / "day2.csv", broken)
    lines = (root / "b" / "day2.csv").read_text().splitlines()
    lines[5] = lines[5].rsplit(",", 1)[0] + ",x12"  # data row 5: not a counter value
    (root / "b" / "day2.csv").write_text("\n".join(lines) + "\n")
    return root


GOOD = ["a/day1.csv", "a/day2.csv", "b/day1.parquet"]
BROKEN = "b/day2.csv"


def _read(path: Path) -> dict[str, np.ndarray]:
    table = pq.read_table(path) if path.suffix == ".parquet" else pacsv.read_csv(path)
    return {n: table.column(n).to_numpy() for n in table.column_names}


def _compensate(log: Path, out: Path) -> dict[str, np.ndarray]:
    assert (
        main(["compensate", str(log), "--axles", str(log.parent / "axles.toml"), "-o", str(out)])
        == 0
    )
    return _read(out)


def _check_batch(root: Path, out: Path, tmp: Path, suffix: str = ".parquet") -> dict[str, list]:
    """The outputs equal compensate's, the summary is right, the broken log is reported."""
    summary = pq.read_table(out / "summary.parquet").to_pydict()
    csv = pacsv.read_csv(out / "summary.csv").to_pydict()
    assert list(csv) == list(summary) and csv["log"] == summary["log"]
    assert csv["error"][3] == summary["error"][3]
    assert summary["log"] == [*GOOD, BROKEN]  # the inputs' order, not the finishing order
    assert summary["status"] == ["ok", "ok", "ok", "failed"]
    rows = {log: {k: v[i] for k, v in summary.items()} for i, log in enumerate(summary["log"])}
    for name in GOOD:
        log = root / name
        mine = _read(out / Path(name).with_suffix(suffix))
        theirs = _compensate(log, tmp / (log.stem + log.parent.name + suffix))
        assert list(mine) == list(theirs)
        for column in theirs:
            np.testing.assert_array_equal(mine[column], theirs[column], err_msg=column)
        row = rows[name]
        assert row["status"] == "ok" and row["error"] == ""
        assert row["output"] == str(out / Path(name).with_suffix(suffix))
        axles = ["a1", "a3"] if name.startswith("a/") else ["b1", "b2"]
        assert row["samples"] == theirs["time_s"].size
        assert row["duration_s"] == pytest.approx(theirs["time_s"].size / 100.0)
        for axle in axles:
            assert row[f"{axle}_distance_m"] == theirs[f"{axle}_distance_m"][-1]
            assert row[f"{axle}_distance_raw_m"] == theirs[f"{axle}_distance_raw_m"][-1]
            assert row[f"{axle}_slip_share"] == pytest.approx(np.mean(theirs[f"{axle}_slip"]))
            # the fusion (the default) leaves axles out and accepts no per-axle interval
            assert row[f"{axle}_intervals"] >= 0 and row[f"{axle}_accepted"] is None
        assert row["slip_share"] == max(row[f"{a}_slip_share"] for a in axles)
        other = ["b1", "b2"] if name.startswith("a/") else ["a1", "a3"]
        assert all(row[f"{a}_distance_m"] is None for a in other)
        # the default method, the fused train odometry: its distance, bounds, axles
        for column in fleet.TRAIN_COLUMNS:
            assert row[column] == theirs[column][-1]
        assert row["train_distance_lo_m"] <= row["train_distance_m"] <= row["train_distance_hi_m"]
        assert row["axles_dead"] == "" and row["method"] == "fusion"
        for axle in axles:
            assert row[f"{axle}_used_share"] == pytest.approx(np.mean(theirs[f"{axle}_used"]))
        assert row["axles_never_used"] == ", ".join(
            a for a in axles if not theirs[f"{a}_used"].any()
        )
        assert row["elapsed_s"] > 0
    # the gap warning belongs to day2 only, even when two logs ran at once in one process
    assert rows["a/day2.csv"]["warnings"] >= 1
    assert "gap" in rows["a/day2.csv"]["warning_text"]
    assert "gap" not in rows["a/day1.csv"]["warning_text"]
    bad = rows[BROKEN]
    assert bad["status"] == "failed" and bad["output"] == ""
    assert (
        bad["error"]
        == f"{root / BROKEN}, row 5, field 'b2': 'x12' is not a whole number (raw counter value)"
    )
    assert not (out / "b" / "day2.parquet").exists()
    return summary


@pytest.fixture(scope="module")
def dask_cluster() -> object:
    distributed = pytest.importorskip("distributed", reason="needs Dask: pip install -e .[fleet]")
    # threads, not processes: worker processes each load numba and the compiled kernels
    # (5-10 s apiece on a busy 2-core runner); the scheduling path is the same
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0"
    ) as cluster:
        yield cluster


def test_batch_on_a_dask_cluster_of_two_workers(
    fleet_dir: Path, dask_cluster: object, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    address = dask_cluster.scheduler_address  # type: ignore[attr-defined]
    code = main(["batch", str(fleet_dir), "-o", str(out), "--scheduler", address, "--report"])
    err = capsys.readouterr().err
    assert code == 1
    assert f"slipslide: error: {fleet_dir / BROKEN}, row 5, field 'b2'" in err
    assert "gap" in err  # the warnings are printed too
    _check_batch(fleet_dir, out, tmp_path)
    page = (out / "report.html").read_text()
    assert "4 logs: 3 compensated, 1 failed" in page and "data:image/png;base64," in page


def test_default_local_cluster_is_started_and_closed(
    fleet_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without --workers: a LocalCluster of one worker per core, closed at the end."""
    distributed = pytest.importorskip("distributed", reason="needs Dask: pip install -e .[fleet]")
    started: list[object] = []
    real = distributed.LocalCluster

    def local(**kwargs: object) -> object:
        assert kwargs["processes"] is True and kwargs["threads_per_worker"] == 1
        cluster = real(**{**kwargs, "processes": False})
        started.append(cluster)
        return cluster

    monkeypatch.setattr(distributed, "LocalCluster", local)
    monkeypatch.setattr(fleet.os, "cpu_count", lambda: 2)
    out = tmp_path / "out"
    result = fleet.batch([str(fleet_dir / "a")], out)
    assert result.ok and len(result.rows) == 2 and result.workers.endswith("2 processes")
    (cluster,) = started
    # worker processes get the task by pickle: a job and the options must survive it
    job = fleet.plan(fleet.discover([str(fleet_dir / "a")]), out)[0]
    options = fleet.CompensateOptions(preset="recommended")
    assert pickle.loads(pickle.dumps((job, options))) == (job, options)
    assert len(cluster.workers) == 0 and cluster.status.name == "closed"  # type: ignore[attr-defined]


def test_workers_1_runs_in_process_without_dask(
    fleet_dir: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # importing it would fail
    out = tmp_path / "out"
    code = main(["batch", str(fleet_dir / "*" / "day*"), "-o", str(out), "--workers", "1"])
    captured = capsys.readouterr()
    assert code == 1
    assert "4 logs on 1 worker in process" in captured.out
    # a failed log says why as it fails, its path once
    assert "FAILED b/day2.csv: row 5, field 'b2': 'x12' is not a whole number" in captured.out
    assert "4 logs: 3 ok, 1 failed" in captured.out
    _check_batch(fleet_dir, out, tmp_path)
    # all good: exit 0, and CSV outputs when asked
    out_csv = tmp_path / "csv"
    assert (
        main(
            [
                "batch",
                *(str(fleet_dir / g) for g in GOOD),
                "-o",
                str(out_csv),
                "--workers",
                "1",
                "--format",
                "csv",
            ]
        )
        == 0
    )
    mine, theirs = _read(out_csv / "a" / "day1.csv"), _read(out / "a" / "day1.parquet")
    for column in theirs:
        np.testing.assert_allclose(mine[column], theirs[column], rtol=1e-15, atol=0, err_msg=column)


def test_a_bar_on_a_terminal(
    fleet_dir: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setenv("SLIPSLIDE_PROGRESS", "1")  # as if stderr were a terminal
    log = str(fleet_dir / GOOD[0])
    assert main(["batch", log, "-o", str(tmp_path / "out"), "--workers", "1"]) == 0
    captured = capsys.readouterr()
    size = (fleet_dir / GOOD[0]).stat().st_size / 1e6
    assert "batch: [" in captured.err and f"1/1 log, {size:.1f}/{size:.1f} MB" in captured.err
    assert "[1/1] ok" not in captured.out  # no plain lines beside the bar


def test_missing_dask_is_one_line(
    fleet_dir: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    out = tmp_path / "out"
    assert main(["batch", str(fleet_dir), "-o", str(out), "--workers", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "slipslide: error: more than one worker needs Dask: pip install 'slipslide[fleet]' "
        "(or run in this process with --workers 1)"
    )
    assert not out.exists()


def test_outputs_mirror_the_folders_below_the_common_parent(tmp_path: Path) -> None:
    for rel in [
        "runs/2024/t1/log.csv",
        "runs/2024/t2/log.csv",
        "runs/2025/t1/log.parquet",
        "runs/2024/t1/.log.csv.part",
    ]:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("time_s\n")
    (tmp_path / "runs/2024/t1/axles.toml").write_text(AXLES_TOML)
    logs = fleet.discover([str(tmp_path / "runs")])
    jobs = fleet.plan(logs, tmp_path / "out")
    assert [j.name for j in jobs] == ["2024/t1/log.csv", "2024/t2/log.csv", "2025/t1/log.parquet"]
    assert [Path(j.output) for j in jobs] == [
        tmp_path / "out/2024/t1/log.parquet",
        tmp_path / "out/2024/t2/log.parquet",
        tmp_path / "out/2025/t1/log.parquet",
    ]
    assert [j.axles for j in jobs] == [str(tmp_path / "runs/2024/t1/axles.toml"), None, None]
    # one folder: its logs land at the top of OUTDIR; --axles serves every log
    jobs = fleet.plan(
        fleet.discover([str(tmp_path / "runs/2024/t2/log.csv")]),
        tmp_path / "o",
        axles=tmp_path / "runs/2024/t1/axles.toml",
        fmt="csv",
    )
    assert [Path(j.output) for j in jobs] == [tmp_path / "o/log.csv"]
    assert jobs[0].axles == str(tmp_path / "runs/2024/t1/axles.toml")
    # a second run does not take the first run's outputs (inside the inputs) for logs
    (tmp_path / "runs/out/2024").mkdir(parents=True)
    (tmp_path / "runs/out/2024/log.parquet").write_text("")
    assert len(fleet.discover([str(tmp_path / "runs")], skip=tmp_path / "runs/out")) == 3
    assert len(fleet.discover([str(tmp_path / "runs/**/*.csv")], skip=tmp_path / "runs/out")) == 2


def test_a_folder_of_simulated_runs_gives_their_logs_only(tmp_path: Path) -> None:
    """``slipslide simulate`` and ``demo`` folders hold a truth, true events and outputs
    beside the log (a new user's batch over them failed 6 of 9 "logs"); elsewhere every
    table is a log, and a file named on the command line is taken whatever its name."""
    for rel in ["runs/wet/log.csv", "runs/wet/truth.csv", "runs/wet/events.csv",
                "runs/demo/log.csv", "runs/demo/truth.csv", "runs/demo/compensated.csv",
                "runs/logger/truth.csv", "runs/logger/day2.csv"]:  # fmt: skip
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("time_s\n")
    found = sorted(str(p.relative_to(tmp_path)) for p in fleet.discover([str(tmp_path / "runs")]))
    assert found == ["runs/demo/log.csv", "runs/logger/day2.csv", "runs/logger/truth.csv",
                     "runs/wet/log.csv"]  # fmt: skip
    named = fleet.discover([str(tmp_path / "runs/wet/truth.csv")])
    assert [p.name for p in named] == ["truth.csv"]


def test_an_earlier_batchs_outputs_and_an_output_among_the_inputs(tmp_path: Path) -> None:
    """A new user's findings: ``batch logs -o logs`` said "no log files in this folder",
    and a second run into another folder below the inputs took the first run's outputs
    (their log.parquet, summary.parquet) for logs and refused them."""
    for rel in ["logs/x/log.csv", "logs/x/out/log.parquet", "logs/x/out/summary.csv",
                "logs/x/out/summary.parquet", "logs/y/day.csv"]:  # fmt: skip
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("time_s\n")
    logs = str(tmp_path / "logs")
    found = sorted(
        str(p.relative_to(tmp_path)) for p in fleet.discover([logs], skip=tmp_path / "o")
    )
    assert found == ["logs/x/log.csv", "logs/y/day.csv"]
    for folder in (logs, str(tmp_path / "logs" / "y")):  # -o the input, or above it
        with pytest.raises(InputError, match=r"is the output folder \(-o\) or inside it") as e:
            fleet.discover([folder], skip=logs)
        assert e.value.file == folder


def test_a_folder_gives_every_format_compensate_reads(tmp_path: Path) -> None:
    """gzip'd CSV and MDF4 too (issue 9: "whatever formats compensate reads"); an output's
    name drops the whole ending (``day.csv.gz`` -> ``day.parquet``)."""
    names = ["a.csv", "b.csv.gz", "c.parquet", "d.mf4", "e.MDF", "notes.txt"]
    for name in names:
        (tmp_path / "logs" / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "logs" / name).write_text("")
    logs = fleet.discover([str(tmp_path / "logs")])
    assert sorted(p.name for p in logs) == names[:5]
    jobs = fleet.plan(logs, tmp_path / "out")
    assert sorted(Path(j.output).name for j in jobs) == [f"{c}.parquet" for c in "abcde"]


@pytest.mark.parametrize(
    ("inputs", "outdir", "fmt", "message"),
    [
        (["runs/nope"], "out", "parquet", "runs/nope: no such file or folder"),
        (["runs/*.mf4"], "out", "parquet", "runs/*.mf4: no file matches this pattern"),
        (["runs/a/log.parquet", "runs/a/log.csv"], "out", "parquet", "would both write"),
        (["runs/a/log.parquet"], "runs/a", "parquet", "refusing to overwrite an input file"),
        (["runs/a/log.csv"], "runs/a", "csv", "refusing to overwrite an input file"),
        (["runs/a/log.csv"], "out", "xls", "invalid choice"),
    ],
)
def test_usage_errors_exit_2_before_any_work(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    inputs: list[str],
    outdir: str,
    fmt: str,
    message: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs/a").mkdir(parents=True)
    (tmp_path / "runs/a/log.csv").write_text("time_s\n")
    (tmp_path / "runs/a/log.parquet").write_text("")
    with pytest.raises(SystemExit) if fmt == "xls" else _no_exit() as exit_code:
        code = main(["batch", *inputs, "-o", outdir, "--workers", "1", "--format", fmt])
    code = exit_code.value.code if fmt == "xls" else code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and err.splitlines()[-1].startswith("slipslide: error: ")
    assert not (tmp_path / outdir / "summary.csv").exists()
    assert (tmp_path / "runs/a/log.csv").read_text() == "time_s\n"


class _no_exit:
    def __enter__(self) -> _no_exit:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


def test_missing_axles_file(
    fleet_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # --axles that does not exist: a usage error
    assert (
        main(
            [
                "batch",
                str(fleet_dir),
                "-o",
                str(tmp_path / "o"),
                "--workers",
                "1",
                "--axles",
                str(tmp_path / "nope.toml"),
            ]
        )
        == 2
    )
    assert (
        capsys.readouterr().err
        == f"slipslide: error: {tmp_path / 'nope.toml'}: no such axles file\n"
    )
    # a log with no axles.toml beside it: that log fails, the others go on
    lone = tmp_path / "lone"
    lone.mkdir()
    (lone / "x.csv").write_bytes((fleet_dir / "a" / "day1.csv").read_bytes())
    result = fleet.batch(
        [str(lone), str(fleet_dir / "a" / "day1.csv")], tmp_path / "out", workers=1
    )
    (lone_row, good_row) = result.rows
    assert lone_row["log"].endswith("lone/x.csv") and lone_row["status"] == "failed"
    assert lone_row["error"] == (
        f"{lone / 'x.csv'}: no axles file: give --axles or put axles.toml beside the log"
    )
    assert good_row["status"] == "ok" and len(result.failed) == 1
    assert main(["batch", str(lone), "-o", str(tmp_path / "o2"), "--workers", "1"]) == 1


def test_bad_settings_fail_the_batch_not_each_log(
    fleet_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(
            [
                "batch",
                str(fleet_dir),
                "-o",
                str(tmp_path / "o"),
                "--workers",
                "1",
                "--method",
                "magic",
            ]
        )
        == 2
    )
    assert "field 'method'" in capsys.readouterr().err
    with pytest.raises(InputError, match="workers"):
        fleet.batch([str(fleet_dir)], tmp_path / "o", workers=0)


def test_summary_reads_the_fused_columns_when_present() -> None:
    n = 5
    columns = {
        "time_s": np.arange(n) * 0.01,
        "train_distance_m": np.linspace(0, 4, n),
        "train_distance_lo_m": np.linspace(0, 3.9, n),
        "train_distance_hi_m": np.linspace(0, 4.1, n),
        "x_distance_m": np.arange(n, dtype=float),
        "x_distance_raw_m": np.arange(n, dtype=float),
        "x_used": np.array([1, 1, 0, 0, 1], np.uint8),
        "x_state": np.array([0, 0, 1, 1, 0], np.int8),
        "y_distance_m": np.zeros(n),
        "y_distance_raw_m": np.zeros(n),
        "y_used": np.zeros(n, np.uint8),
        "y_state": np.zeros(n, np.int8),
    }
    row = fleet.summarise(
        columns,
        {"x": {"dead": False}, "y": {"dead": True}},
        sample_rate_hz=100.0,
        method="fused",
        warnings=["w"],
    )
    assert (row["train_distance_m"], row["train_distance_lo_m"], row["train_distance_hi_m"]) == (
        4.0,
        3.9,
        4.1,
    )
    assert row["axles_never_used"] == "y" and row["axles_dead"] == "y"
    assert row["x_used_share"] == pytest.approx(0.6) and row["x_slip_share"] == pytest.approx(0.4)
    assert row["x_intervals"] is None and row["slip_share"] == 1.0 and row["warnings"] == 1


def test_batch_by_chunks_as_compensate_by_chunks(fleet_dir: Path, tmp_path: Path) -> None:
    """``--chunk-rows`` (a new user: batch had none, and ignored SLIPSLIDE_CHUNK_ROWS):
    each output equals ``compensate --chunk-rows`` byte for byte, the summary row the
    whole-log batch's (its figures read back from the written file)."""
    good = [str(fleet_dir / g) for g in GOOD]
    by_chunks, whole = tmp_path / "chunks", tmp_path / "whole"
    base = ["--workers", "1", "--format", "csv"]
    assert main(["batch", *good, "-o", str(by_chunks), "--chunk-rows", "500", *base]) == 0
    assert main(["batch", *good, "-o", str(whole), *base]) == 0
    for name in GOOD:
        log = fleet_dir / name
        mine = by_chunks / Path(name).with_suffix(".csv")
        theirs = tmp_path / f"{log.parent.name}-{log.stem}.csv"
        argv = ["compensate", str(log), "--axles", str(log.parent / "axles.toml")]
        assert main([*argv, "-o", str(theirs), "--chunk-rows", "500"]) == 0
        assert mine.read_bytes() == theirs.read_bytes(), name
    rows = [pacsv.read_csv(d / "summary.csv").to_pydict() for d in (by_chunks, whole)]
    for key in rows[1]:
        if key in ("elapsed_s", "output"):
            continue
        for a, b in zip(rows[0][key], rows[1][key], strict=True):
            if isinstance(b, float):
                assert a == pytest.approx(b, rel=1e-12, abs=1e-9), key
            else:
                assert a == b, key
    with _no_exit():
        assert main(["batch", *good, "-o", str(tmp_path / "x"), "--chunk-rows", "1", *base]) == 2


def test_a_failed_log_leaves_no_empty_output_folder(fleet_dir: Path, tmp_path: Path) -> None:
    # a new user's finding: out/<folder>/ stayed behind, empty, for a broken log alone
    root = tmp_path / "runs"
    (root / "bad").mkdir(parents=True)
    (root / "bad" / "axles.toml").write_text(AXLES_B_TOML)
    (root / "bad" / "day2.csv").write_bytes((fleet_dir / BROKEN).read_bytes())
    (root / "good").mkdir()
    (root / "good" / "axles.toml").write_text(AXLES_TOML)
    (root / "good" / "day1.csv").write_bytes((fleet_dir / "a" / "day1.csv").read_bytes())
    out = tmp_path / "out"
    assert main(["batch", str(root), "-o", str(out), "--workers", "1"]) == 1
    assert (out / "good" / "day1.parquet").exists()
    assert not (out / "bad").exists()


def test_a_batch_removes_what_an_interrupted_one_left(
    fleet_dir: Path, tmp_path: Path, capsys
) -> None:  # type: ignore[no-untyped-def]
    """An interrupted batch's Dask workers are other processes: what they were writing
    (``.NAME.XXXXXXXX.part`` files, ``.tmp`` folders of a run by chunks) stayed in OUTDIR,
    and no later run removed it. A batch removes such temporaries beside its own
    outputs before it starts, and says how many; others (another output's name, a
    name that only looks alike, the outputs themselves) stay."""
    out = tmp_path / "out"
    (out / "a").mkdir(parents=True)
    left = [out / "a" / ".day1.parquet.0123abcd.part", out / "a" / ".day1.parquet.89abcdef.tmp"]
    for box in left:
        box.mkdir()
        (box / "x.npy").write_bytes(b"0" * 100)
    kept = [out / "a" / ".other.parquet.0123abcd.part", out / "a" / ".day1.parquet.part"]
    for box in kept:
        box.mkdir()
    code = main(["batch", *(str(fleet_dir / g) for g in GOOD), "-o", str(out), "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 0
    assert (
        f"removed 2 hidden temporaries an interrupted batch had left beside the outputs in {out}"
        in err
    )
    assert not any(box.exists() for box in left) and all(box.exists() for box in kept)
    assert (out / "a" / "day1.parquet").is_file()
    jobs = fleet.plan(fleet.discover([str(fleet_dir / g) for g in GOOD]), out)
    assert fleet.remove_leftovers(jobs) == 0


def test_the_resource_tracker_leaves_the_signal_mask_as_it_was() -> None:
    """multiprocessing's resource tracker unblocks SIGINT and SIGTERM in the thread that
    starts it, and the local cluster started it from its event loop's thread: a signal
    then ended a batch there, before its temporaries were removed. The batch starts it
    itself, and the mask of the thread that does is what it was."""
    import signal
    import threading

    def mask_after() -> set[int]:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        fleet._start_resource_tracker()
        return set(signal.pthread_sigmask(signal.SIG_BLOCK, []))

    seen: list[set[int]] = []
    thread = threading.Thread(target=lambda: seen.append(mask_after()))
    thread.start()
    thread.join()
    assert {signal.SIGINT, signal.SIGTERM} <= seen[0]
