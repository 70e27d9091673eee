"""Peak memory of reading and compensating a big CSV log, as a ratio to the file's size.

    python benchmarks/memory.py [--mb 200] [--src DIR]
    python benchmarks/memory.py --sim-gb 1.0 [--dir DIR] [--whole]
    python benchmarks/memory.py --speed-mb 100 [--dir DIR] [--mdf]

Writes a 100 Hz, 2-axle CSV of about ``--mb`` MB, then runs in fresh processes, each
reporting its own peak resident memory (``ru_maxrss``):

* ``read_log`` alone (the file layer);
* ``slipslide compensate`` to a CSV output (the whole run).

``--src DIR`` runs the same against another source tree (e.g. an older commit exported
with ``git archive``), for a before/after comparison in one sitting. Ratios only: the
machine's other load does not change memory much, unlike time.

``--sim-gb G`` measures the chunked path (:mod:`slipslide.chunked`) instead: a CSV of
about ``G`` GB and 4 axles made by repeating a simulated run (scenario ``wet``, seed 1,
its three axles and a fourth, a copy of the first with its counter offset) with the
counters and the time continued, then ``compensate`` to Parquet in fresh processes: the
fusion (the default) and ``--method paper``, each by chunks of 262144 rows (what
``compensate`` takes by itself for a big file) and, with ``--whole``, over the whole log in memory
(``--chunk-rows 0``). The files go to ``--dir`` (default: the system's temporary folder);
each output is deleted once measured.

``--speed-mb M`` measures speed channels (:mod:`slipslide.io.speeds`): a CSV of about
``M`` MB of two km/h channels as bus messages (one row a message, 10-20 Hz each, a run
to 20 m/s and back to rest repeated), compensated by chunks (262144 samples) and over the
whole log, the fusion and ``--method paper``; with ``--mdf`` also the same messages as an
MDF4 file (each channel on its own time stamps) and a 2-axle 100 Hz counter log of the
same number of rows as MDF4, which is read whole (peak memory against the file's size).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

_CHILD = r"""
import json, resource, sys, time
from slipslide.io.config import read_axles
from slipslide.io.logs import read_log
what, log, axles, out = sys.argv[1:5]
start = time.perf_counter()
if what == "read":
    config = read_axles(axles)
    n = read_log(log, config.axles, sample_rate_hz=config.sample_rate_hz).time_s.size
else:
    from slipslide.cli import main
    code = main(["compensate", log, "--axles", axles, "-o", out])
    assert code == 0
    n = 0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"peak": peak, "rows": n, "s": time.perf_counter() - start}))
"""

_RUN = r"""
import json, resource, sys, time
from slipslide.cli import main
start = time.perf_counter()
code = main(["compensate", *sys.argv[1:]])
assert code == 0, code
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"peak": peak, "s": time.perf_counter() - start}))
"""

_BASE = r"""
import json, resource
import numpy, pyarrow, pyarrow.csv, numba, scipy
import slipslide.pipeline, slipslide.io.logs
print(json.dumps({"peak": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
"""


def write_log(path: Path, mb: float) -> int:
    """A 2-axle 100 Hz CSV of about ``mb`` MB; returns its rows."""
    n = int(mb * 1e6 / 24)
    t = np.arange(n) / 100.0
    rng = np.random.default_rng(1)
    accel = np.repeat(rng.uniform(-0.15, 0.15, n // 3000 + 1), 3000)[:n]
    speed = np.clip(np.cumsum(accel) / 100.0, 0, 35)
    pulses = np.floor(np.cumsum(speed) / 100.0 / (3.0188 / 60)).astype(np.int64)
    table = pa.table(
        {"time_s": t, "a1": pulses % 65536, "a2": (pulses * 1.001).astype(np.int64) % 65536}
    )
    pacsv.write_csv(table, path)
    return n


def run(src: str | None, *args: str) -> dict[str, float]:
    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = src
    code = _BASE if args[0] == "base" else _CHILD
    done = subprocess.run(
        [sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, check=False
    )
    if done.returncode:
        raise SystemExit(done.stderr)
    return json.loads(done.stdout.strip().splitlines()[-1])


def write_sim_log(folder: Path, gb: float) -> int:
    """The repeated simulated 4-axle log (see the module) and its axles file; its rows."""
    import pyarrow.csv as pacsv

    from slipslide.counter import unwrap_counts
    from slipslide.io.config import read_axles
    from slipslide.sim import load_scenario, simulate, write_run

    run_dir = folder / "run"
    write_run(simulate(load_scenario("wet"), np.random.default_rng(1)), run_dir)
    text = (run_dir / "axles.toml").read_text()
    text = re.sub(r"\[accelerometer\][^\[]*", "", text)
    first = text.index("[axles.tach1]")
    block = text[first:].split("\n[", 1)[0]
    text += "\n" + block.replace("[axles.tach1]", "[axles.tach4]") + "\n"
    (folder / "axles.toml").write_text(text)
    config = read_axles(folder / "axles.toml")
    table = pacsv.read_csv(run_dir / "log.csv")
    t = table.column("time_s").to_numpy()
    names = ["tach1", "tach2", "tach3"]
    counts = [
        unwrap_counts(table.column(n).to_numpy(), config.axles[n]).counts
        + int(table.column(n)[0].as_py())
        for n in names
    ]
    counts.append(counts[0] + 12345)
    names.append("tach4")
    period = float(t[1] - t[0])
    span = float(t[-1] - t[0]) + period
    # the train stands at the end: the next copy starts where it stopped
    step = [int(c[-1] - c[0]) for c in counts]
    log = folder / "log.csv"
    rows = 0
    with pacsv.CSVWriter(
        str(log), pa.schema([("time_s", pa.float64())] + [(n, pa.int64()) for n in names])
    ) as writer:
        r = 0
        while log.stat().st_size < gb * 1e9:
            cols = {"time_s": np.round(t + r * span, 6)}
            for n, c, s in zip(names, counts, step, strict=True):
                cols[n] = (c + r * s) % 65536
            writer.write_table(pa.table(cols))
            rows += t.size
            r += 1
    (run_dir / "log.csv").unlink()
    return rows


def _cycle_speed(t: np.ndarray) -> np.ndarray:
    """A run repeated every 260 s: 0.4 m/s^2 to 20 m/s, cruise, 0.6 m/s^2 to rest, stand."""
    c = t % 260.0
    v = np.minimum(0.4 * c, 20.0)
    return np.where(c > 200.0, np.maximum(20.0 - 0.6 * (c - 200.0), 0.0), v)


def write_speed_log(folder: Path, mb: float, mdf: bool) -> int:
    """The speed-message CSV (and with ``mdf`` its MDF4 and a counter MDF4, see the
    module) and their axles files; the CSV's rows."""
    rng = np.random.default_rng(1)
    n = int(mb * 1e6 / 17 / 2)  # about 17 bytes a row, two channels
    times, values = [], []
    for j, factor in enumerate((1.001, 1.0)):
        t = 0.01 * j + np.cumsum(rng.uniform(0.05, 0.1, n))
        times.append(np.round(t, 4))
        values.append(np.round(_cycle_speed(t) * factor * 3.6, 1))
    end = min(float(t[-1]) for t in times)  # both channels talk to the end
    times = [t[t <= end] for t in times]
    values = [v[: t.size] for t, v in zip(times, values, strict=True)]
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    columns = {"time_s": t[order]}
    starts = [0, times[0].size, t.size]
    for j, name in enumerate(("V1", "V2")):
        v = np.full(t.size, np.nan)
        v[starts[j] : starts[j + 1]] = values[j]
        v = v[order]
        columns[name] = pa.array(v, mask=np.isnan(v))
    pacsv.write_csv(pa.table(columns), folder / "speeds.csv")
    (folder / "speeds.toml").write_text(
        "".join(
            f'[axles.{a}]\nsignal = "speed_kmh"\nresolution = 0.1\ncolumn = "{c}"\n'
            f"powered = {str(a == 'ax1').lower()}\n"
            for a, c in (("ax1", "V1"), ("ax2", "V2"))
        )
    )
    if mdf:
        import asammdf

        out = asammdf.MDF(version="4.10")
        for j, name in enumerate(("V1", "V2")):
            raw = np.round(values[j] / 0.1).astype(np.uint16)
            out.append([asammdf.Signal(raw, times[j], name=name, conversion={"a": 0.1, "b": 0.0})])
        out.save(folder / "speeds.mf4", overwrite=True)
        out.close()
        rows = t.size
        tc = np.arange(rows) / 100.0
        pulses = np.floor(np.cumsum(_cycle_speed(tc)) / 100.0 / (3.0 / 60)).astype(np.int64)
        out = asammdf.MDF(version="4.10")
        out.append(
            [
                asammdf.Signal((pulses % 65536).astype(np.uint16), tc, name="a1"),
                asammdf.Signal(((pulses * 1.001).astype(np.int64) % 65536).astype(np.uint16),
                               tc, name="a2"),
            ]
        )  # fmt: skip
        out.save(folder / "counters.mf4", overwrite=True)
        out.close()
        (folder / "counters.toml").write_text(
            "sample_rate_hz = 100.0\n[axles.a1]\ncircumference_m = 3.0\npowered = false\n"
            "[axles.a2]\ncircumference_m = 3.0\n"
        )
    return int(t.size)


def speed_main(args: argparse.Namespace) -> None:
    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        folder = Path(tmp)
        # written by another process: a child's peak (ru_maxrss) starts from this one's
        # resident memory when it is started (Linux keeps it over fork and exec)
        writer = (
            "import sys; from pathlib import Path; sys.path.insert(0, sys.argv[1]); "
            "import memory; print(memory.write_speed_log(Path(sys.argv[2]), "
            "float(sys.argv[3]), sys.argv[4] == '1'))"
        )
        done = subprocess.run(
            [sys.executable, "-c", writer, str(Path(__file__).parent), str(folder),
             str(args.speed_mb), "1" if args.mdf else "0"],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        rows = int(done.stdout.strip().splitlines()[-1])
        base = run(None, "base")["peak"]
        print(f"imports alone {base / 1e6:.0f} MB")
        logs = [("speeds.csv", "speeds.toml")]
        if args.mdf:
            logs += [("speeds.mf4", "speeds.toml"), ("counters.mf4", "counters.toml")]
        out = folder / "out.parquet"
        for log, axles in logs:
            size = (folder / log).stat().st_size
            print(f"{log}: {size / 1e6:.0f} MB, {rows:,} rows (messages), 2 axles")
            for label, extra in [("fusion", []), ("paper", ["--method", "paper"])]:
                for how in ("chunks", "whole"):
                    rows_arg = ["--chunk-rows", str(1 << 18) if how == "chunks" else "0"]
                    started = time.perf_counter()
                    done = subprocess.run(
                        [sys.executable, "-c", _RUN, str(folder / log), "--axles",
                         str(folder / axles), "-o", str(out), *extra, *rows_arg],
                        capture_output=True, text=True, check=False,
                    )  # fmt: skip
                    wall = time.perf_counter() - started
                    chunked_run = how == "chunks" and "not done by chunks" not in done.stderr
                    said = "by chunks" if chunked_run else "whole log"
                    if done.returncode:
                        tail = done.stderr.strip().splitlines()[-1:]
                        print(f"  {label:<6} {how:<6}: failed: {tail}")
                        continue
                    r = json.loads(done.stdout.strip().splitlines()[-1])
                    print(
                        f"  {label:<6} {how:<6} ({said}): peak {r['peak'] / 1e6:6.0f} MB = "
                        f"{r['peak'] / size:4.2f}x the file, {r['s']:.0f} s ({wall:.0f} s wall)"
                    )
                    out.unlink(missing_ok=True)


def sim_main(args: argparse.Namespace) -> None:
    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        folder = Path(tmp)
        rows = write_sim_log(folder, args.sim_gb)
        log, axles, out = folder / "log.csv", folder / "axles.toml", folder / "out.parquet"
        size = log.stat().st_size
        print(f"log: {size / 1e6:.0f} MB, {rows:,} rows, 4 axles (a simulated run repeated)")
        base = run(None, "base")["peak"]
        print(f"imports alone {base / 1e6:.0f} MB")
        runs = [("fusion", []), ("paper", ["--method", "paper"])]
        for label, extra in runs:
            for how, rows_arg in [("chunks", ["--chunk-rows", str(1 << 18)])] + (
                [("whole", ["--chunk-rows", "0"])] if args.whole else []
            ):
                env = dict(os.environ)
                started = time.perf_counter()
                done = subprocess.run(
                    [sys.executable, "-c", _RUN, str(log), "--axles", str(axles), "-o", str(out),
                     *extra, *rows_arg],
                    env=env, capture_output=True, text=True, check=False,
                )  # fmt: skip
                wall = time.perf_counter() - started
                if done.returncode:
                    print(f"  {label:<6} {how:<6}: failed: {done.stderr.strip().splitlines()[-1:]}")
                    continue
                r = json.loads(done.stdout.strip().splitlines()[-1])
                print(
                    f"  {label:<6} {how:<6}: peak {r['peak'] / 1e6:6.0f} MB = "
                    f"{r['peak'] / size:4.2f}x the file, {r['s']:.0f} s ({wall:.0f} s wall)"
                )
                out.unlink(missing_ok=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mb", type=float, default=200.0)
    ap.add_argument("--src", help="another source tree to measure beside this one")
    ap.add_argument("--sim-gb", type=float, help="measure the chunked path on a G GB log")
    ap.add_argument("--dir", help="folder for the files (default: the system's temporary)")
    ap.add_argument("--whole", action="store_true", help="also the whole-log path")
    ap.add_argument("--speed-mb", type=float, help="measure speed channels on an M MB CSV")
    ap.add_argument("--mdf", action="store_true", help="with --speed-mb: MDF4 logs too")
    args = ap.parse_args()
    if args.speed_mb:
        speed_main(args)
        return
    if args.sim_gb:
        sim_main(args)
        return
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        log, axles, out = folder / "log.csv", folder / "axles.toml", folder / "out.csv"
        rows = write_log(log, args.mb)
        axles.write_text(
            "sample_rate_hz = 100.0\n[axles.a1]\ncircumference_m = 3.0188\n"
            "[axles.a2]\ncircumference_m = 3.0188\n"
        )
        size = log.stat().st_size
        print(f"log: {size / 1e6:.0f} MB, {rows:,} rows, 2 axles")
        trees = [("this tree", None)] + ([(f"--src {args.src}", args.src)] if args.src else [])
        for label, src in trees:
            base = run(src, "base")["peak"]
            print(f"{label}: imports alone {base / 1e6:.0f} MB")
            for what in ("read", "compensate"):
                r = run(src, what, str(log), str(axles), str(out))
                print(
                    f"  {what:<10}: peak {r['peak'] / 1e6:6.0f} MB = {r['peak'] / size:4.2f}x the "
                    f"file ({(r['peak'] - base) / size:4.2f}x beyond the imports), {r['s']:.1f} s"
                )


if __name__ == "__main__":
    main()
