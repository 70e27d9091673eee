"""Fleet benchmark: ``slipslide batch`` over 40 logs of 1 h x 3 axles, 1 and 2 workers.

    python benchmarks/fleet.py [--logs 40] [--hours 1] [--out docs/fleet-performance.md]

* throughput of :func:`slipslide.fleet.batch` in process (``--workers 1``), on a local Dask
  cluster of 1 process and of 2 processes (the default on 2 cores); the scaling ratio of 2
  workers over 1, both as the whole batch (cluster start-up and close included) and as the
  work alone (from the workers being up to the last log done);
* start-up: a bare ``slipslide --help`` process, ``slipslide compensate --help``, and a
  ``slipslide compensate`` process on a 1-second log (imports and the compiled kernels'
  loading, the cost every per-log process would pay), against ``python -c pass``, a
  process importing numpy and pyarrow's CSV and Parquet modules, and the floor of any
  numba-compiled engine: a process that imports numba and calls one trivial
  ``@njit(cache=True)`` kernel loaded from its cache (numba's import, its typing and
  lowering registries, LLVM's start and the cache load; ``--startup-only`` runs just
  these).

The logs are synthesised with numpy from a speed profile (stops, cruising, a few slips)
through wrapping 16-bit counters, written as CSV with pyarrow: every run reads and writes
real files. The machine's other load makes absolute times noisy; the ratios are measured
in one run, back to back.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RATE = 100.0
AXLES = {"tach1": (2.9714, True), "tach2": (3.0426, True), "tach3": (3.0188, False)}


def speed_profile(n: int, rng: np.random.Generator) -> np.ndarray:
    """A day-like train speed, m/s: accelerations, cruising, braking to stops."""
    T = 1 / RATE
    accel = np.repeat(rng.uniform(-0.15, 0.15, n // 3000 + 1), 3000)[:n]
    return np.clip(np.cumsum(accel) * T, 0, 35)


def counters(speed: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Raw wrapping counters of the three axles; the powered ones slip now and then."""
    T = 1 / RATE
    out = {}
    for name, (circumference, powered) in AXLES.items():
        wheel = speed.copy()
        if powered:
            for k in rng.integers(0, speed.size - 400, speed.size // 20000):
                wheel[k : k + 200] += 0.8 * np.sin(np.linspace(0, np.pi, 200)) * (speed[k] > 2)
        d = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * T])
        pulses = np.floor(d / (circumference / 60) + rng.random()).astype(np.int64)
        out[name] = (pulses + int(rng.integers(0, 65536))) % 65536
    return out


def axles_toml() -> str:
    lines = [f"sample_rate_hz = {RATE}"]
    for name, (circumference, powered) in AXLES.items():
        lines += [f"[axles.{name}]", f"circumference_m = {circumference}"]
        lines += [f"powered = {'true' if powered else 'false'}"]
    return "\n".join(lines) + "\n"


def write_fleet(root: Path, logs: int, hours: float) -> int:
    """``root/trainNN/day.csv`` with an ``axles.toml`` per train folder; returns bytes."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    n = int(hours * 3600 * RATE)
    total = 0
    for i in range(logs):
        rng = np.random.default_rng(1000 + i)
        folder = root / f"train{i:02d}"
        folder.mkdir(parents=True)
        (folder / "axles.toml").write_text(axles_toml())
        cols = {"time_s": np.round(np.arange(n) / RATE, 2), **counters(speed_profile(n, rng), rng)}
        pacsv.write_csv(pa.table(cols), folder / "day.csv")
        total += (folder / "day.csv").stat().st_size
    return total


def _cpu_s(pids: list[int]) -> float:
    import psutil  # a dependency of distributed

    total = 0.0
    for pid in pids:
        t = psutil.Process(pid).cpu_times()
        total += t.user + t.system
    return total


def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class SessionCluster:
    """A scheduler and ``workers`` single-threaded workers, each in its own session.

    Linux's scheduler autogroups share the CPU between sessions, not between processes:
    on a shared machine the processes of one session split one session's share however
    many they are. Separate sessions give each worker the share a process of its own
    would have (what separate cores, or separate machines of a cluster, give). It is the
    ``--scheduler`` path of ``slipslide batch``.
    """

    def __init__(self, workers: int) -> None:
        exe = Path(sys.executable).with_name("dask")
        port = _free_port()
        self.address = f"tcp://127.0.0.1:{port}"
        # as fleet configures its own local cluster: no statistical profiler
        env = {**os.environ, "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False"}
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
        quiet_worker = ["--no-nanny", "--no-dashboard"]
        self.procs = [
            subprocess.Popen(
                [str(exe), "scheduler", "--port", str(port), "--no-dashboard"],
                start_new_session=True,
                **quiet,
            )
        ]
        for _ in range(workers):
            self.procs.append(
                subprocess.Popen(
                    [str(exe), "worker", self.address, "--nthreads", "1", *quiet_worker],
                    start_new_session=True,
                    **quiet,
                )
            )
        import distributed

        with distributed.Client(self.address, timeout=60) as client:
            client.wait_for_workers(workers, timeout=120)

    def __enter__(self) -> SessionCluster:
        return self

    def __exit__(self, *exc: object) -> None:
        for proc in reversed(self.procs):  # only the processes started here
            proc.terminate()
        for proc in self.procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def run_batch(root: Path, out: Path, workers: int, *, cluster: bool | str) -> dict:
    """One batch; wall times, and the CPU seconds the workers spent (psutil)."""
    from slipslide import fleet

    up: list[float] = []
    pids: list[int] = [os.getpid()]
    cpu0: list[float] = []
    cpu1: list[float] = []

    def start(jobs: list, where: str) -> None:
        up.append(time.perf_counter())
        cpu0.append(_cpu_s(pids))

    def done(row: dict) -> None:
        cpu1[:] = [_cpu_s(pids)]

    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    if cluster == "sessions":
        import distributed

        with SessionCluster(workers) as sc, distributed.Client(sc.address) as client:
            pids[:] = list(client.run(os.getpid).values())
            client.run(fleet._warm_up)
            result = fleet.batch(
                [str(root)], out, scheduler=sc.address, on_start=start, on_done=done
            )
            end = time.perf_counter()
            cpu = cpu1[0] - cpu0[0]
    elif cluster and workers > 1:
        # what `slipslide batch` does by default: fleet starts and closes the cluster
        import distributed

        real = distributed.LocalCluster

        def local(**kwargs: object) -> object:  # to learn the worker processes' ids
            lc = real(**kwargs)
            with distributed.Client(lc) as client:
                pids[:] = list(client.run(os.getpid).values())
            return lc

        distributed.LocalCluster = local
        try:
            result = fleet.batch([str(root)], out, workers=workers, on_start=start, on_done=done)
        finally:
            distributed.LocalCluster = real
        end = time.perf_counter()
        cpu = cpu1[0] - cpu0[0]  # at the last log done: the workers are gone by now
    elif cluster:
        # one worker process (workers=1 would mean in process), configured as fleet does
        import dask
        import distributed

        with (
            dask.config.set({"distributed.worker.profile.enabled": False}),
            distributed.LocalCluster(
                n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0"
            ) as lc,
            distributed.Client(lc) as client,
        ):
            pids[:] = list(client.run(os.getpid).values())
            result = fleet.batch(
                [str(root)], out, scheduler=lc.scheduler_address, on_start=start, on_done=done
            )
            end = time.perf_counter()
            cpu = cpu1[0] - cpu0[0]
    else:
        result = fleet.batch([str(root)], out, workers=workers, on_start=start, on_done=done)
        end = time.perf_counter()
        cpu = cpu1[0] - cpu0[0]
    wall = time.perf_counter() - t0  # cluster closed too
    work = end - up[0]  # the workers up and warm: submit, compensate, gather, summary
    assert result.ok, result.failed[:1]
    return {
        "wall_s": wall,
        "work_s": work,
        "startup_s": up[0] - t0,
        "cpu_s": cpu,
        "load": load,
        "logs": len(result.rows),
        "per_log_s": statistics.median(r["elapsed_s"] for r in result.rows),
    }


def bench_startup(folder: Path) -> dict:
    import pyarrow as pa
    import pyarrow.csv as pacsv

    rng = np.random.default_rng(1)
    n = int(RATE)
    cols = {"time_s": np.round(np.arange(n) / RATE, 2), **counters(speed_profile(n, rng), rng)}
    pacsv.write_csv(pa.table(cols), folder / "tiny.csv")
    (folder / "axles.toml").write_text(axles_toml())
    exe = Path(sys.executable).with_name("slipslide")
    floor = folder / "numba_floor.py"
    floor.write_text(
        "import numpy as np\nimport numba\n\n\n@numba.njit(cache=True)\ndef f(x):\n"
        "    return x[0] + 1.0\n\n\nf(np.ones(1))\n"
    )
    commands = {
        "python -c pass": [sys.executable, "-c", "pass"],
        "python: import numpy, pyarrow csv + parquet": [
            sys.executable,
            "-c",
            "import numpy, pyarrow.csv, pyarrow.parquet",
        ],
        "python: numba, one cached kernel": [sys.executable, str(floor)],
        "slipslide --help": [str(exe), "--help"],
        "slipslide compensate --help": [str(exe), "compensate", "--help"],
        "slipslide compensate (1 s log)": [
            str(exe),
            "compensate",
            str(folder / "tiny.csv"),
            "--axles",
            str(folder / "axles.toml"),
            "-o",
            str(folder / "tiny.parquet"),
        ],
    }
    out = {}
    for label, cmd in commands.items():
        subprocess.run(cmd, check=True, capture_output=True)  # warm the OS and numba caches
        times = []
        for _ in range(5):
            t = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - t)
        out[label] = (min(times), statistics.median(times))
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--logs", type=int, default=40)
    p.add_argument("--hours", type=float, default=1.0)
    p.add_argument("--repeat", type=int, default=2, help="runs of each configuration")
    p.add_argument("--out", help="write the results as Markdown here")
    p.add_argument("--startup-only", action="store_true", help="only the start-up processes")
    args = p.parse_args()
    if args.startup_only:
        with tempfile.TemporaryDirectory(prefix="slipslide-startup-") as tmp:
            for label, (best, median) in bench_startup(Path(tmp)).items():
                print(f"{label:>44}: best {best:.3f} s, median {median:.3f} s")
        return 0

    with tempfile.TemporaryDirectory(prefix="slipslide-fleet-") as tmp:
        root = Path(tmp) / "runs"
        t = time.perf_counter()
        size = write_fleet(root, args.logs, args.hours)
        print(f"wrote {args.logs} logs, {size / 1e6:.0f} MB in {time.perf_counter() - t:.1f} s")
        samples = args.logs * int(args.hours * 3600 * RATE)
        runs: dict[str, dict] = {}
        history: list[dict[str, dict]] = []
        # warm the numba cache once so no configuration pays the compilation
        from slipslide import fleet

        fleet.batch([str(root / "train00" / "day.csv")], Path(tmp) / "warm", workers=1)
        # alternate the configurations and keep each one's best run: the machine is shared
        plan = [
            ("in process (--workers 1)", 1, False),
            ("Dask, 2 processes", 2, True),
            ("Dask, 1 process", 1, True),
            ("Dask, 1 worker, own session", 1, "sessions"),
            ("Dask, 2 workers, own sessions", 2, "sessions"),
        ]
        for rep in range(args.repeat):
            history.append({})
            for label, workers, cluster in plan:
                out = Path(tmp) / f"out-{rep}-{workers}-{cluster}"
                r = run_batch(root, out, workers, cluster=cluster)
                print(
                    f"{label:>26}: {r['wall_s']:6.1f} s wall ({r['startup_s']:.1f} s start-up), "
                    f"{r['logs'] / r['work_s']:.2f} logs/s, {size / 1e6 / r['work_s']:.0f} MB/s, "
                    f"median {r['per_log_s']:.2f} s per log, {r['cpu_s']:.1f} CPU s, "
                    f"load {r['load']:.1f}",
                    flush=True,
                )
                history[-1][label] = r
                if label not in runs or r["work_s"] < runs[label]["work_s"]:
                    runs[label] = r
                shutil.rmtree(out)
        startup = bench_startup(Path(tmp))
    for label, (best, median) in startup.items():
        print(f"{label:>32}: best {best:.3f} s, median {median:.3f} s")

    # the load of the machine drifts over minutes: each ratio is taken between the two runs
    # that ran back to back in one repetition, and the median over the repetitions is kept
    pairs = {
        "2 processes (local cluster) / in process": (plan[0][0], plan[1][0]),
        "2 processes / 1 process (local cluster)": (plan[2][0], plan[1][0]),
        "2 workers / 1 worker, each in its own session": (plan[3][0], plan[4][0]),
    }
    each = {k: [h[a]["work_s"] / h[b]["work_s"] for h in history] for k, (a, b) in pairs.items()}
    ratios = {k: statistics.median(v) for k, v in each.items()}
    for k, v in ratios.items():
        print(f"{k}: {v:.2f}x")
    if args.out:
        lines = [
            "# Fleet performance (`benchmarks/fleet.py`)",
            "",
            f"{args.logs} synthesised logs of {args.hours:g} h x 3 axles at 100 Hz "
            f"({samples / 1e6:.1f} M samples per axle in all, {size / 1e6:.0f} MB of CSV), "
            "compensated to Parquet by `slipslide.fleet.batch` (what `slipslide batch` runs), "
            f"on this machine ({os.cpu_count()} cores, shared with other jobs: absolute times "
            "are noisy, the runs are back to back).",
            "",
            "Best of "
            f"{args.repeat} alternating runs each; *work* is from the workers being up (and "
            "warm) to the summary written; *CPU s* is the user + system time of the processes "
            "doing the work (psutil); *load* is the 1-minute load average before the run.",
            "",
            "| run | whole batch, s | of which start-up, s | work, s | logs/s | MB/s | "
            "median s per log | CPU s | load |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for label, _, _ in plan:
            r = runs[label]
            lines.append(
                f"| {label} | {r['wall_s']:.1f} | {r['startup_s']:.1f} | {r['work_s']:.1f} | "
                f"{r['logs'] / r['work_s']:.2f} | {size / 1e6 / r['work_s']:.0f} | "
                f"{r['per_log_s']:.2f} | {r['cpu_s']:.1f} | {r['load']:.1f} |"
            )
        lines += [
            "",
            "Scaling of the work (target >= 1.7x on 2 cores), the ratio of the two runs "
            "that ran back to back, median over the repetitions (each repetition's in "
            "brackets):",
            "",
        ]
        lines += [
            f"- {k}: **{v:.2f}x** ({', '.join(f'{x:.2f}' for x in each[k])})"
            for k, v in ratios.items()
        ]
        lines += [
            "",
            "Start-up of a process (best / median of 5, after one warm-up run):",
            "",
            "| command | best, s | median, s |",
            "|---|---:|---:|",
        ]
        lines += [f"| `{k}` | {b:.3f} | {m:.3f} |" for k, (b, m) in startup.items()]
        out = Path(args.out)
        # the hand-written reading of a run below the tables stays (it names its numbers)
        notes = out.read_text().partition("\n## Reading")[2] if out.exists() else ""
        text = "\n".join(lines) + "\n" + ("\n## Reading" + notes if notes else "")
        out.write_text(text)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
