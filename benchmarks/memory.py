"""Peak memory of reading and compensating a big CSV log, as a ratio to the file's size.

    python benchmarks/memory.py [--mb 200] [--src DIR]

Writes a 100 Hz, 2-axle CSV of about ``--mb`` MB, then runs in fresh processes, each
reporting its own peak resident memory (``ru_maxrss``):

* ``read_log`` alone (the file layer);
* ``slipslide compensate`` to a CSV output (the whole run).

``--src DIR`` runs the same against another source tree (e.g. an older commit exported
with ``git archive``), for a before/after comparison in one sitting. Ratios only: the
machine's other load does not change memory much, unlike time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mb", type=float, default=200.0)
    ap.add_argument("--src", help="another source tree to measure beside this one")
    args = ap.parse_args()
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
