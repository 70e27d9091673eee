"""Performance benchmark: ratios measured in one process against baselines run beside.

    python benchmarks/throughput.py [--quick] [--out docs/performance.md]

* batch: the whole per-axle pipeline (unwrap, observer, rolling deviation, detection,
  compensation, distance) on in-memory arrays, against filterpy's KalmanFilter
  predict/update loop alone on the same data;
* end to end: ``slipslide compensate`` of a 6-hour, 4-axle, 100 Hz CSV to Parquet (one
  train: every axle follows its speed), against pyarrow merely reading the same CSV;
* streaming: median ``Odometer.update()`` time per sample and the process's resident
  memory while it runs (flat means bounded); median ``TrainOdometer.update()`` time per
  row of 4 axles, with an accelerometer and without, against a Python no-op call with
  the same arguments timed alike (``--streaming``: these rows alone);
* batch peak memory (tracemalloc) against the input and output array bytes;
* start-up: ``slipslide --help`` and the first compensate call in a fresh process.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

RATE = 100.0


def synthetic_counts(n: int, seed: int, circumference: float = 3.0188) -> np.ndarray:
    """Raw 16-bit counter readings of a day-like run: stops, cruising, slips."""
    rng = np.random.default_rng(seed)
    T = 1 / RATE
    accel = np.repeat(rng.uniform(-0.15, 0.15, n // 3000 + 1), 3000)[:n]
    speed = np.clip(np.cumsum(accel) * T, 0, 35)
    slips = rng.integers(0, n - 400, n // 20000)
    for k in slips:
        speed[k : k + 200] += 0.8 * np.sin(np.linspace(0, np.pi, 200)) * (speed[k] > 2)
    d = np.concatenate([[0.0], np.cumsum(speed[:-1]) * T])
    pulses = np.floor(d / (circumference / 60) + rng.random()).astype(np.int64)
    return (pulses + int(rng.integers(0, 65536))) % 65536


def train_speed(n: int, rng: np.random.Generator) -> np.ndarray:
    """The train's speed, m/s, over ``n`` samples of a day in service: runs between
    stations (a dwell of 20-120 s, traction at 0.2-0.5 m/s^2 up to a cruise of 10-35 m/s
    held for 1-10 minutes, braking at 0.3-0.7 m/s^2 to a stop)."""
    T = 1 / RATE
    accel = np.zeros(n)
    k = 0
    while k < n:
        k += int(rng.uniform(20, 120) * RATE)  # dwell
        cruise = rng.uniform(10, 35)
        up, down = rng.uniform(0.2, 0.5), rng.uniform(0.3, 0.7)
        t_up, t_hold = int(cruise / up * RATE), int(rng.uniform(60, 600) * RATE)
        t_down = int(cruise / down * RATE)
        accel[k : k + t_up] = up
        accel[k + t_up + t_hold : k + t_up + t_hold + t_down] = -down
        k += t_up + t_hold + t_down
    return np.clip(np.cumsum(accel) * T, 0, 35)


def axle_counts(
    speed: np.ndarray,
    rng: np.random.Generator,
    circumference: float,
    *,
    powered: bool,
) -> np.ndarray:
    """Raw 16-bit counter readings of one axle of the train moving at ``speed``: its own
    wear (a scale within 0.3 % of the declared circumference), slips of 2 s up to 0.8 m/s
    while a driven axle accelerates, slides of 2 s up to 0.5 m/s while any axle brakes."""
    T = 1 / RATE
    wheel = speed * (1 + rng.uniform(-0.003, 0.003))
    dv = np.diff(speed, prepend=0.0)
    bump = np.sin(np.linspace(0, np.pi, 200))
    for k in rng.integers(0, speed.size - 400, speed.size // 20000):
        if powered and dv[k] > 0 and speed[k] > 2:
            wheel[k : k + 200] += 0.8 * bump
        elif dv[k] < 0 and speed[k] > 2:
            wheel[k : k + 200] -= np.minimum(0.5 * bump, wheel[k : k + 200])
    d = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * T])
    pulses = np.floor(d / (circumference / 60) + rng.random()).astype(np.int64)
    return (pulses + int(rng.integers(0, 65536))) % 65536


def best_of(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def bench_batch(n: int) -> dict:
    from filterpy.kalman import KalmanFilter

    from slipslide import Axle, Settings, compensate_axle
    from slipslide.observer.model import model_matrices

    axle = Axle(circumference_m=3.0188)
    raw = synthetic_counts(n, 1)
    compensate_axle(raw[:5000], axle)  # compile / load the cache
    t_ours = best_of(lambda: compensate_axle(raw, axle))
    m = 20_000
    y = (raw[:m] - raw[0]) % 65536 * axle.pulse_distance_m
    A, _, H, Q, R = model_matrices(1 / RATE, Settings().jerk_rate_std_mps4, axle.pulse_distance_m)

    def filterpy_loop() -> None:
        kf = KalmanFilter(dim_x=4, dim_z=1)
        kf.F, kf.H, kf.Q, kf.R = A, H, Q, R
        for z in y:
            kf.predict()
            kf.update(z)

    t_fp = best_of(filterpy_loop, repeat=2)
    ours = n / t_ours
    base = m / t_fp
    return {"ours_sps": ours, "filterpy_sps": base, "ratio": ours / base}


def write_train_log(folder: Path, n: int, axles: int = 4) -> Path:
    """``folder/log.csv`` (``n`` rows at 100 Hz, ``axles`` counters of one train) and
    ``folder/axles.toml``; returns the log's path."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    # one train: every axle of the log follows the same speed (its own wear and slips);
    # the first half of the axles are driven, the others free-rolling
    rng = np.random.default_rng(11)
    speed = train_speed(n, rng)
    cols = {"time_s": pa.array(np.round(np.arange(n) / RATE, 2))}
    lines = ["sample_rate_hz = 100.0"]
    for j in range(axles):
        c, powered = 3.0 + 0.01 * j, j < axles // 2
        cols[f"a{j}"] = pa.array(axle_counts(speed, rng, c, powered=powered))
        lines += [f"[axles.a{j}]", f"circumference_m = {c}", f"powered = {str(powered).lower()}"]
    log = folder / "log.csv"
    pacsv.write_csv(pa.table(cols), log)
    (folder / "axles.toml").write_text("\n".join(lines) + "\n")
    return log


def bench_end_to_end(n: int, axles: int = 4) -> dict:
    import pyarrow.csv as pacsv

    from slipslide.cli import main

    folder = Path(tempfile.mkdtemp(prefix="slipslide-bench-"))
    log = write_train_log(folder, n, axles)
    out = folder / "out.parquet"
    argv = ["compensate", str(log), "--axles", str(folder / "axles.toml"), "-o", str(out), "--json"]
    devnull = open(os.devnull, "w")  # noqa: SIM115

    def run() -> None:
        old = sys.stdout
        sys.stdout = devnull
        try:
            assert main(argv) == 0
        finally:
            sys.stdout = old

    run()
    # alternate the two so that a noisy neighbour hits both alike; each timed
    # compensate writes a new file (the previous output is removed beforehand,
    # untimed: replacing a 400 MB file costs the file system 0.1-0.3 s to free it)
    reads, ours = [], []
    for _ in range(5):
        t = time.perf_counter()
        pacsv.read_csv(log)
        reads.append(time.perf_counter() - t)
        out.unlink(missing_ok=True)
        t = time.perf_counter()
        run()
        ours.append(time.perf_counter() - t)
    t_read, t_ours = min(reads), min(ours)
    size = log.stat().st_size
    devnull.close()
    shutil.rmtree(folder, ignore_errors=True)
    return {
        "rows": n,
        "axles": axles,
        "csv_mb": size / 1e6,
        "read_s": t_read,
        "compensate_s": t_ours,
        "ratio": t_ours / t_read,
    }


def rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def bench_streaming(n_timed: int, n_memory: int) -> dict:
    from slipslide import Axle, Odometer

    axle = Axle(circumference_m=3.0188)
    raw = synthetic_counts(max(n_timed, 1_000_000), 3).tolist()
    odo = Odometer(axle)
    samples = []
    clock = time.perf_counter_ns
    update = odo.update
    for c in raw[:n_timed]:
        t = clock()
        update(c)
        samples.append(clock() - t)
    median_us = float(np.median(samples)) / 1000
    # memory: a long run with counts made on the fly (no list of 10 M values in memory)
    odo = Odometer(axle)
    update = odo.update
    steps = [int(v) for v in np.diff(np.asarray(raw[:100_001])) % 65536]
    del raw, samples[n_timed:]
    memory = []
    heap = []
    count = 0
    done = 0
    block = 1_000_000
    n_steps = len(steps)
    tracemalloc.start()
    while done < n_memory:
        for k in range(block):
            count = (count + steps[k % n_steps]) % 65536
            update(count)
        done += block
        memory.append(rss_mb())
        heap.append(tracemalloc.get_traced_memory()[0] / 1e3)
    tracemalloc.stop()
    return {
        "median_us": median_us,
        "p90_us": float(np.percentile(samples, 90)) / 1000,
        "rss_mb": memory,
        "heap_kb": heap,
        "samples": done,
    }


def train_rows(n: int, axles: int = 4) -> tuple[np.ndarray, list[float]]:
    """``n`` rows of raw counter values of one train (``axles`` axles, the first half
    driven, as :func:`write_train_log`'s) and its accelerometer (the speed's derivative
    plus 0.05 m/s^2 of noise), m/s^2."""
    rng = np.random.default_rng(12)
    speed = train_speed(n, rng)
    cols = [axle_counts(speed, rng, 3.0 + 0.01 * j, powered=j < axles // 2) for j in range(axles)]
    accel = np.gradient(speed, 1 / RATE) + rng.normal(0, 0.05, n)
    return np.ascontiguousarray(np.column_stack(cols), dtype=np.int64), accel.tolist()


def bench_train_streaming(n: int, axles: int = 4) -> dict:
    """``TrainOdometer.update()`` per row of ``axles`` counters, with an accelerometer and
    without, against a Python no-op call with the same arguments timed alike, in
    alternate blocks of rows (a noisy neighbour hits both)."""
    from slipslide import Axle, TrainOdometer

    rows, accel = train_rows(n, axles)
    # the axles as train_rows made them (write_train_log's)
    named = {
        f"a{j}": Axle(circumference_m=3.0 + 0.01 * j, powered=j < axles // 2) for j in range(axles)
    }

    def no_op(counts_row: np.ndarray, accel: float | None = None) -> None:
        return None

    clock = time.perf_counter_ns
    result = {}
    for with_accel in (True, False):
        update = TrainOdometer(named, RATE, accel=with_accel).update
        ours: list[int] = []
        base: list[int] = []
        block = 2000
        for lo in range(0, n, block):
            for fn, times in ((no_op, base), (update, ours)):
                if with_accel:
                    for row, a in zip(rows[lo : lo + block], accel[lo : lo + block], strict=True):
                        t = clock()
                        fn(row, a)
                        times.append(clock() - t)
                else:
                    for row in rows[lo : lo + block]:
                        t = clock()
                        fn(row)
                        times.append(clock() - t)
        skip = int(2 * RATE)  # the first second's rows are buffered, then run at once
        ours_a, base_a = np.array(ours[skip:]), np.array(base[skip:])
        median = float(np.median(ours_a)) / 1000
        noop = float(np.median(base_a)) / 1000
        result["accel" if with_accel else "plain"] = {
            "median_us": median,
            "p90_us": float(np.percentile(ours_a, 90)) / 1000,
            "noop_us": noop,
            "ratio": median / noop,
        }
    result["axles"] = axles
    return result


def bench_memory(n: int) -> dict:
    from slipslide import Axle, compensate_axle
    from slipslide.result import ARRAY_FIELDS

    axle = Axle(circumference_m=3.0188)
    raw = synthetic_counts(n, 4)
    compensate_axle(raw[:5000], axle)
    tracemalloc.start()
    r = compensate_axle(raw, axle)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    inputs = raw.nbytes
    # the result's arrays, each buffer once (some fields are views of one array)
    buffers: dict[int, int] = {}
    for name in ARRAY_FIELDS:
        a = getattr(r, name)
        base = a if a.base is None else a.base
        buffers[id(base)] = getattr(base, "nbytes", a.nbytes)
    outputs = sum(buffers.values())
    return {
        "peak_mb": peak / 1e6,
        "input_mb": inputs / 1e6,
        "output_mb": outputs / 1e6,
        "ratio": (peak - outputs) / inputs,
    }


def bench_startup() -> dict:
    def wall(cmd: list[str]) -> float:
        return best_of(lambda: subprocess.run(cmd, check=True, capture_output=True), repeat=5)

    help_s = wall([sys.executable, "-m", "slipslide", "--help"])
    code = (
        "import time; t=time.perf_counter(); import numpy as np; "
        "from slipslide import Axle, compensate_axle; "
        "compensate_axle(np.arange(3000) % 65536, Axle(circumference_m=3.0)); "
        "print(time.perf_counter()-t)"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)  # warm cache
    first = min(
        float(
            subprocess.run(
                [sys.executable, "-c", code], check=True, capture_output=True, text=True
            ).stdout
        )
        for _ in range(3)
    )
    return {"help_s": help_s, "first_call_s": first}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out")
    p.add_argument(
        "--streaming", action="store_true", help="only the streaming TrainOdometer's rows"
    )
    args = p.parse_args()
    from slipslide.engine import _cache

    _cache.clear()  # start from a cold cache: what is timed is the code as it is now
    train = bench_train_streaming(200_000 if not args.quick else 50_000)
    train_rows_ = [
        (
            f"streaming TrainOdometer.update(), {train['axles']} axles"
            + (" + accelerometer" if key == "accel" else ""),
            f"median {train[key]['median_us']:.2f} us (p90 {train[key]['p90_us']:.2f})",
            f"Python no-op call {train[key]['noop_us']:.2f} us",
            f"{train[key]['ratio']:.1f}x",
            "<= 10 us",
        )
        for key in ("accel", "plain")
    ]
    if args.streaming:
        header = ["| what | slipslide | baseline | ratio | target |", "|---|---|---|---|---|"]
        print("\n".join(header + ["| " + " | ".join(r) + " |" for r in train_rows_]))
        return 0
    n = 2_160_000
    batch = bench_batch(n if not args.quick else 500_000)
    e2e = bench_end_to_end(n if not args.quick else 200_000)
    stream = bench_streaming(200_000, 10_000_000 if not args.quick else 2_000_000)
    mem = bench_memory(n if not args.quick else 500_000)
    start = bench_startup()
    rss = stream["rss_mb"]
    rows = [
        (
            "batch pipeline, per axle",
            f"{batch['ours_sps'] / 1e6:.1f} M samples/s",
            f"filterpy KalmanFilter loop {batch['filterpy_sps'] / 1e3:.1f} k samples/s",
            f"{batch['ratio']:.0f}x",
            ">= 1000x (aim 3000x)",
        ),
        (
            f"compensate {e2e['rows'] / 1e6:.2f} M rows x {e2e['axles']} axles CSV -> Parquet",
            f"{e2e['compensate_s']:.2f} s",
            f"pyarrow read_csv {e2e['read_s']:.2f} s",
            f"{e2e['ratio']:.2f}x the read",
            "<= 4x (aim 1.5x)",
        ),
        (
            "streaming update()",
            f"median {stream['median_us']:.2f} us (p90 {stream['p90_us']:.2f})",
            "",
            "",
            "<= 5 us",
        ),
        *train_rows_,
        (
            f"streaming memory over {stream['samples'] / 1e6:.0f} M samples",
            f"Python heap {stream['heap_kb'][0]:.1f} -> {stream['heap_kb'][-1]:.1f} kB after "
            f"each 1 M; RSS {rss[0]:.1f} -> {rss[-1]:.1f} MB",
            "",
            "",
            "flat",
        ),
        (
            "batch peak memory",
            f"{mem['peak_mb']:.0f} MB",
            f"input {mem['input_mb']:.0f} MB, output {mem['output_mb']:.0f} MB",
            f"(peak - output) = {mem['ratio']:.2f}x input",
            "<= 3x input + output",
        ),
        ("slipslide --help", f"{start['help_s']:.2f} s", "", "", "< 0.5 s"),
        ("first compensate call (cache warm)", f"{start['first_call_s']:.2f} s", "", "", "< 1.5 s"),
    ]
    table = ["| what | slipslide | baseline | ratio | target |", "|---|---|---|---|---|"]
    table += ["| " + " | ".join(r) + " |" for r in rows]
    text = "\n".join(table)
    print(text)
    if args.out:
        Path(args.out).write_text(
            "# Performance\n\n`python benchmarks/throughput.py`, on this "
            "project's 2-core CI machine.\n\n" + text + "\n",
            encoding="utf-8",
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
