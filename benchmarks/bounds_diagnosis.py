"""Where the truth leaves the fused distance's bounds, and in which situation (issue 11).

Every run is generated, compensated and read back as ``fusion_accuracy.py`` does; each
sample is put in one situation by the smoother's used set: ``free`` (a free-rolling axle
used), ``driven`` (only driven axles used), ``gap`` (no axle used) or ``after-gap:<used>``
(within ``--after-s`` of a gap's end). Per run and situation: the share of the samples,
the share of them outside the bounds, and the largest miss below ``lo`` (the distance
over-reads) and above ``hi`` (it under-reads), m.

The default is the main simulator's tuning seeds 1-2 of every scenario, the only runs a
bound setting may be chosen on (the held-out runs of ``fusion_accuracy.py`` are reported,
never tuned on).

    python benchmarks/bounds_diagnosis.py [--family sim] [--scenarios a,b] [--seeds 1,2]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fusion_accuracy import _generate, _read_truth


def diagnose(job: tuple[str, str, int, float]) -> dict[str, Any]:
    """One run's bounds by situation."""
    from slipslide.pipeline import compensate_log

    family, scenario, seed, after_s = job
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        _generate(family, scenario, seed, folder)
        res = compensate_log(folder / "log.csv", folder / "axles.toml")
        truth = _read_truth(folder / "truth.csv")
    train = res.train
    assert train is not None
    axles = res.inputs.config.axles
    t = res.time_s
    d = np.interp(t, truth["time_s"], truth["distance_m"])
    d = d - d[0]
    used = np.array([train.used[n] for n in axles])
    free = np.array([a.powered is False for a in axles.values()])
    any_used = used.any(axis=0)
    free_used = (used & free[:, None]).any(axis=0)
    sit = np.where(~any_used, "gap", np.where(free_used, "free", "driven")).astype(object)
    after = round(after_s * train.sample_rate_hz)
    last_gap = -(10**9)
    for k in range(t.size):
        if not any_used[k]:
            last_gap = k
        elif k - last_gap <= after:
            sit[k] = "after-gap:" + sit[k]
    below = train.distance_lo_m - d  # > 0: the truth below lo
    above = d - train.distance_hi_m  # > 0: the truth above hi
    outside = (below > 1e-9) | (above > 1e-9)
    row: dict[str, Any] = {
        "run": f"{family} {scenario} {seed}",
        "inside": float(1.0 - outside.mean()),
        "fused_max_m": float(np.max(np.abs(train.distance_m - d))),
        "situations": {},
    }
    for s in sorted(set(sit)):
        m = sit == s
        row["situations"][s] = (
            float(m.mean()),
            float(outside[m].mean()),
            float(max(0.0, below[m].max())),
            float(max(0.0, above[m].max())),
        )
    return row


def main() -> int:
    from slipslide.sim.scenario import builtin_scenarios

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--family", default="sim", choices=["sim", "railsim"])
    parser.add_argument("--scenarios", default="", help="comma-separated; default: all")
    parser.add_argument("--seeds", default="1,2")
    parser.add_argument("--after-s", type=float, default=5.0)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    if args.scenarios:
        names = args.scenarios.split(",")
    elif args.family == "sim":
        names = [n for n in builtin_scenarios() if n != "long-haul"]
    else:
        from slipslide.railsim import scenario_names as rail_names

        names = rail_names()
    seeds = [int(s) for s in args.seeds.split(",")]
    jobs = [(args.family, n, s, args.after_s) for n in names for s in seeds]
    print("| run | inside | fused max m | situation: share of samples, share outside, "
          "max miss below lo / above hi m |")  # fmt: skip
    print("|---|---:|---:|---|")
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for row in pool.map(diagnose, jobs):
            parts = "; ".join(
                f"{s} {share:.3f}, {out:.3f}, {lo:.2f} / {hi:.2f}"
                for s, (share, out, lo, hi) in row["situations"].items()
            )
            print(f"| {row['run']} | {row['inside']:.4f} | {row['fused_max_m']:.3f} | {parts} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
