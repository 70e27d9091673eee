"""SIGTERM/SIGINT: the run stops within a second and leaves no temporary file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pytest

pytestmark = pytest.mark.slow


def _case(tmp_path: Path, n: int = 600_000) -> list[str]:
    t = np.arange(n) / 100.0
    speed = np.minimum(t * 0.3, 20.0)
    pulses = np.floor(np.cumsum(speed) / 100.0 / 0.05).astype(np.int64)
    pacsv.write_csv(
        pa.table({"time_s": t, "a1": pulses % 65536, "a2": (pulses + 7) % 65536}),
        tmp_path / "log.csv",
    )
    (tmp_path / "axles.toml").write_text(
        "sample_rate_hz = 100.0\n[axles.a1]\ncircumference_m = 3.0\n"
        "[axles.a2]\ncircumference_m = 3.0\n"
    )
    return [sys.executable, "-m", "slipslide", "compensate", str(tmp_path / "log.csv"),
            "--axles", str(tmp_path / "axles.toml"), "-o", str(tmp_path / "out.csv")]  # fmt: skip


def _stop(proc: subprocess.Popen, sig: int) -> tuple[int, float, str]:
    sent = time.monotonic()
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:  # pragma: no cover - the failure this test is for
        proc.kill()
        raise
    return proc.returncode, time.monotonic() - sent, err


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_while_writing_removes_the_temporary(tmp_path, sig, code):
    cmd = _case(tmp_path)
    (tmp_path / "out.csv").write_text("old")
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".out.csv.*.part")):
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline
        time.sleep(0.005)
    returncode, took, err = _stop(proc, sig)
    assert returncode == code, err
    assert took < 1.0
    assert "interrupted" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["axles.toml", "log.csv", "out.csv"]
    assert (tmp_path / "out.csv").read_text() == "old"


def test_a_signal_while_reading_stops_within_a_second(tmp_path):
    # a log long enough that the run is still busy 1.5 s in: 600 000 rows were done, and
    # the process exiting, by then on a warm cache (the signal then met no handler)
    cmd = _case(tmp_path, n=3_000_000)
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    time.sleep(1.5)
    assert proc.poll() is None
    returncode, took, err = _stop(proc, signal.SIGINT)
    assert returncode == 130 and took < 1.0, (returncode, took, err)


@pytest.mark.parametrize("group", [False, True], ids=["SIGTERM-to-the-client", "Ctrl-C"])
def test_an_interrupted_batch_on_a_local_cluster_leaves_nothing_behind(tmp_path, group):
    """``slipslide batch`` on a local Dask cluster of two worker processes, two logs by
    chunks. The workers write their outputs' temporaries themselves, and those were left
    in OUTDIR (hundreds of MB) when the batch was interrupted: SIGTERM to the batch, or
    SIGINT to its whole process group as Ctrl-C sends it. Now the batch kills its workers
    and removes what they were writing: exit 143/130 within two seconds, no hidden
    folder left in OUTDIR, no worker process left."""
    psutil = pytest.importorskip("psutil")
    pytest.importorskip("distributed", reason="needs Dask: pip install -e .[fleet]")
    logs = tmp_path / "logs"
    logs.mkdir()
    cmd = _case(logs)
    (logs / "log.csv").rename(logs / "a.csv")
    (logs / "b.csv").write_bytes((logs / "a.csv").read_bytes())
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "slipslide", "batch", str(logs), "-o", str(out),
           "--workers", "2", "--chunk-rows", "20000"]  # fmt: skip
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, start_new_session=group)
    deadline = time.monotonic() + 180
    while not [p for p in out.glob(".*") if p.name.endswith((".part", ".tmp"))]:
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline
        time.sleep(0.01)
    time.sleep(0.2)
    children = psutil.Process(proc.pid).children(recursive=True)
    assert children  # the cluster's processes
    sent = time.monotonic()
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=20)
    took = time.monotonic() - sent
    assert proc.returncode == (130 if group else 143), err
    assert took < 2.0, took
    assert "interrupted" in err and "Traceback" not in err and "leaked" not in err, err
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []
    _, alive = psutil.wait_procs(children, timeout=5)  # (the resource tracker ends itself)
    assert not alive, [p.cmdline() for p in alive]
