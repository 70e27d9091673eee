"""Logger-defect fuzzing: random logs with the defects real logger files have, run through
``slipslide compensate`` at once and by chunks.

Each case is a 20-90 s run of one train (accelerate, cruise, brake, stop) logged at 10,
50, 100 or 200 Hz with 1-4 axles and 12, 16 or 32-bit counters, damaged at random:
short and long gaps in time, counter resets (also inside a gap), one-sample spikes, an
encoder rocking a pulse back (also right after a spike), duplicated rows and timestamp
jitter. A case is reported when a run prints a traceback or exits other than 0/2, the
chunked run differs from the whole-log one, a log is refused, the train distance is off
the truth by more than 5 m + 2 %, or the run prints more than 12 warnings.

    python benchmarks/logger_defects.py --cases 60 --seed 1000 [--light]

Prints one line per reported case and the count. Not a unit test: each case runs the
CLI twice in a subprocess (several seconds). Found at stop 20: a counter reset inside a
short gap split the log at every filled sample; a reset inside a gap carried as distance
(+3.3 km to +1e8 m); a fill stepping as no wheel can; a row alone between two breaks
refusing the whole file; the per-axle carry differing by chunks.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def make_case(seed: int, folder: Path, heavy: bool) -> tuple[float, list[str]]:
    """Write ``folder/log.csv`` and ``folder/axles.toml``; the true distance and the defects."""
    rng = np.random.default_rng(seed)
    rate = float(rng.choice([10, 50, 100, 200]))
    dur = float(rng.uniform(20, 90))
    n = int(dur * rate)
    t = np.arange(n) / rate
    knots = [0, dur * 0.1, dur * 0.4, dur * 0.5, dur * 0.8, dur]
    acc = np.interp(t, knots, [0.8, 0.8, 0, 0, -0.8, 0]) * rng.uniform(0.3, 1.2)
    v = np.maximum(np.cumsum(acc) / rate, 0)
    x = np.cumsum(v) / rate
    axes = int(rng.integers(1, 5))
    bits = int(rng.choice([12, 16, 32]))
    mod = 2**bits
    cols = {}
    for j in range(axes):
        c = np.floor(x / ((3.0 + 0.01 * j) / 60) + rng.uniform(0, 1)).astype(np.int64)
        cols[f"a{j}"] = (c + int(rng.integers(0, mod))) % mod
    keep = np.ones(n, bool)
    kinds = ["gap", "longgap", "reset", "spike", "dither", "gapreset", "spikedither"]
    events = []
    for _ in range(int(rng.integers(3, 12) if heavy else rng.integers(0, 5))):
        kind = str(rng.choice(kinds if heavy else kinds[:5]))
        k = int(rng.integers(5, n - 5))
        name = f"a{int(rng.integers(0, axes))}"
        col = cols[name]
        if kind == "gap":
            keep[k : k + int(rng.integers(2, int(rate * 0.9) + 3))] = False
        elif kind == "longgap":
            keep[k : k + int(rate * rng.uniform(1.5, 5))] = False
        elif kind == "reset":
            col[k:] = (col[k:] - col[k] + int(rng.integers(0, 50))) % mod
        elif kind == "spike":
            col[k] = (col[k] + mod // 2) % mod
        elif kind == "dither":
            col[k : min(k + 40, n) : 2] = (col[k : min(k + 40, n) : 2] - 1) % mod
        elif kind == "gapreset":
            g = min(int(rng.integers(2, int(rate * 0.9) + 3)), n - k - 2)
            keep[k : k + g] = False
            col[k + g :] = (col[k + g :] - col[k + g]) % mod
        else:  # spikedither
            col[k] = (col[k] + mod // 2) % mod
            col[k + 1 : min(k + 40, n) : 2] = (col[k + 1 : min(k + 40, n) : 2] - 1) % mod
        events.append(f"{kind}@{k}/{name}")
    idx = np.flatnonzero(keep)
    if rng.random() < 0.3:
        idx = np.sort(np.concatenate([idx, idx[rng.integers(0, idx.size, 3)]]))
    tj = t + (rng.uniform(-0.2, 0.2, n) / rate if rng.random() < 0.5 else 0)
    lines = ["time_s," + ",".join(cols)]
    lines += [f"{float(tj[i])!r}," + ",".join(str(int(cols[c][i])) for c in cols) for i in idx]
    (folder / "log.csv").write_text("\n".join(lines) + "\n")
    toml = f'sample_rate_hz = {rate}\n[vehicle]\nclass = "passenger"\n'
    for j in range(axes):
        toml += f"[axles.a{j}]\ncircumference_m = {3.0 + 0.01 * j}\npulses_per_rev = 60\n"
        toml += f"counter_bits = {bits}\npowered = {'true' if j % 2 == 0 else 'false'}\n"
    (folder / "axles.toml").write_text(toml)
    return float(x[-1] - x[0]), [f"{rate:g} Hz, {axes} axles, {bits} bits", *events]


def check(folder: Path, true_m: float, rng: np.random.Generator) -> list[str]:
    import pyarrow.csv as pacsv

    runs: list[subprocess.CompletedProcess[str]] = []
    for extra in ([], ["--chunk-rows", str(int(rng.integers(50, 2000)))]):
        out = folder / f"out{len(runs)}.csv"
        cmd = ["slipslide", "compensate", str(folder / "log.csv"), "--axles",
               str(folder / "axles.toml"), "-o", str(out), *extra]  # fmt: skip
        runs.append(subprocess.run(cmd, capture_output=True, text=True))
    problems = []
    for r in runs:
        if "Traceback" in r.stderr or r.returncode not in (0, 2):
            problems.append(f"exit {r.returncode}: {r.stderr.strip()[-200:]}")
    if runs[0].returncode != runs[1].returncode:
        problems.append(f"exit {runs[0].returncode} at once, {runs[1].returncode} by chunks")
    elif runs[0].returncode != 0:
        problems.append("refused: " + runs[0].stderr.strip()[-200:])
    else:
        a = pacsv.read_csv(folder / "out0.csv").to_pydict()
        b = pacsv.read_csv(folder / "out1.csv").to_pydict()
        diff = max(float(np.max(np.abs(np.asarray(a[k], float) - np.asarray(b[k], float))))
                   for k in a)  # fmt: skip
        if diff > 1e-6:
            problems.append(f"by chunks {diff:.3g} apart")
        err = abs(a["train_distance_m"][-1] - true_m)
        if err > 5 + 0.02 * true_m:
            problems.append(f"train distance {err:.1f} m off {true_m:.0f} m")
        if runs[0].stderr.count("warning") > 12:
            problems.append(f"{runs[0].stderr.count('warning')} warnings")
    return problems


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--light", action="store_true", help="0-4 defects of 5 kinds (else 3-11 of 7)")
    args = ap.parse_args()
    bad = 0
    with tempfile.TemporaryDirectory(prefix="slipslide-defects-") as tmp:
        for seed in range(args.seed, args.seed + args.cases):
            folder = Path(tmp) / str(seed)
            folder.mkdir()
            true_m, what = make_case(seed, folder, heavy=not args.light)
            problems = check(folder, true_m, np.random.default_rng(seed + 10**6))
            if problems:
                bad += 1
                print(seed, "; ".join(what), "|", " || ".join(problems), flush=True)
            shutil.rmtree(folder, ignore_errors=True)
    print(f"{bad} of {args.cases} cases reported", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
