"""Accuracy benchmark: seeded simulations of every scenario, every method, against truth.

    python benchmarks/accuracy.py [--quick] [--jobs 2] [--seed-offset K] [--out docs/accuracy.md]

For each run and each axle whose raw slip/slide error is at least 0.5 m it records the
share of that error removed at the end of the run (ALGORITHM.md section 7, creep
separated with the truth), the same share of the largest error over the run (which a
final slide that cancels earlier slips cannot flatter) and how much the method changed the axle's maximum absolute
distance error (positive: worse). It prints, per method, the median and the worst share,
the number of axle-runs made worse by more than 0.25 m, and the median share per
scenario; then checks the floors of the evaluation issue: the default never makes an
axle's max error worse by more than 0.25 m, and the median share on ``htl``.

The defaults were chosen on the seeds listed in ``RUNS``; ``--seed-offset 100`` runs the
same plan on seeds the choices never saw (docs/accuracy.md shows both).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

RUNS = {
    "htl": range(1, 11),
    "wet": range(1, 6),
    "leaves": range(1, 5),
    "heavy-braking": range(1, 5),
    "low-accel-slip": range(1, 4),
    "clean": range(1, 4),
    "long-haul": range(1, 3),
}
QUICK = {"htl": range(1, 4), "wet": range(1, 3), "clean": range(1, 2)}
MIN_RAW_ERROR_M = 0.5


def methods(axles: dict) -> dict:
    from slipslide import Settings
    from slipslide.evaluation.evaluate import method_settings, reference_candidate

    return method_settings(Settings(), reference_candidate(axles))


def one_run(job: tuple[str, int]) -> list[dict]:
    from slipslide.evaluation.evaluate import evaluate_counters
    from slipslide.evaluation.truth import truth_from_simulation
    from slipslide.sim import load_scenario, simulate

    scenario, seed = job
    run = simulate(load_scenario(scenario), np.random.default_rng(seed))
    axles = run.axles()
    truth = truth_from_simulation(run)
    rows = []
    rate = run.scenario.sample_rate_hz
    for s in evaluate_counters(run.counters, axles, rate, truth, methods(axles)):
        rows.append(
            {
                "scenario": scenario,
                "seed": seed,
                "axle": s.axle,
                "method": s.method,
                "raw_slip_m": s.slip_error_raw_final_m,
                "comp_slip_m": s.slip_error_final_m,
                "share": s.share_final,
                "share_max": s.share_max,
                "worse_m": s.worse_max_m,
                "etcs": s.within_etcs,
                "recall": s.detection.recall,
                "precision": s.detection.precision,
            }
        )
    return rows


def summarise(rows: list[dict]) -> tuple[str, dict]:
    names = list(dict.fromkeys(r["method"] for r in rows))
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    lines = [
        "| method | median share | median share of max | worst share | worse > 0.25 m | "
        "max worse m | within ETCS | " + " | ".join(f"{s} median" for s in scenarios) + " |",
        "|---|---:|---:|---:|---:|---:|---:|" + "---:|" * len(scenarios),
    ]
    stats = {}
    for m in names:
        mine = [r for r in rows if r["method"] == m]
        counted = [r for r in mine if abs(r["raw_slip_m"]) >= MIN_RAW_ERROR_M]
        shares = np.array([r["share"] for r in counted]) if counted else np.array([math.nan])
        of_max = [r["share_max"] for r in counted]
        worse = np.array([r["worse_m"] for r in mine])
        per = []
        for sc in scenarios:
            sh = [r["share"] for r in counted if r["scenario"] == sc]
            per.append(f"{np.median(sh) * 100:.0f} %" if sh else "-")
        etcs = sum(r["etcs"] for r in mine)
        stats[m] = {
            "median": float(np.median(shares)),
            "median_max": float(np.median(of_max)) if of_max else math.nan,
            "worst": float(np.min(shares)),
            "worse_count": int(np.sum(worse > 0.25)),
            "max_worse": float(np.max(worse)),
            "htl_median": float(
                np.median([r["share"] for r in counted if r["scenario"] == "htl"] or [math.nan])
            ),
        }
        lines.append(
            f"| {m} | {stats[m]['median'] * 100:.0f} % | {stats[m]['median_max'] * 100:.0f} % | "
            f"{stats[m]['worst'] * 100:.0f} % | "
            f"{stats[m]['worse_count']} of {len(mine)} | {stats[m]['max_worse']:.2f} | "
            f"{etcs} of {len(mine)} | " + " | ".join(per) + " |"
        )
    return "\n".join(lines), stats


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--quick", action="store_true", help="a few runs only")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed-offset", type=int, default=0, help="add K to every seed")
    p.add_argument("--out", help="also write the table as Markdown to this file")
    args = p.parse_args()
    from slipslide.engine import _cache

    _cache.clear()  # start from a cold cache: what is measured is the code as it is now
    plan = QUICK if args.quick else RUNS
    jobs = [(sc, seed + args.seed_offset) for sc, seeds in plan.items() for seed in seeds]
    from slipslide.progress import Progress

    rows: list[dict] = []
    t0 = time.perf_counter()
    with Progress(f"{len(jobs)} runs", delay_s=0.0) as bar, ProcessPoolExecutor(args.jobs) as pool:
        bar.enabled = True
        for j, result in enumerate(pool.map(one_run, jobs), 1):
            rows.extend(result)
            bar.update(j, len(jobs))
    table, stats = summarise(rows)
    elapsed = time.perf_counter() - t0
    default = stats["paper"]
    best = max(
        stats,
        key=lambda m: stats[m]["htl_median"] if not math.isnan(stats[m]["htl_median"]) else -1,
    )
    floors = [
        f"- default ('paper') never worse by more than 0.25 m: "
        f"{'MET' if default['worse_count'] == 0 else 'NOT MET'} "
        f"(max change of an axle's max error {default['max_worse']:+.2f} m)",
        f"- median share on htl >= 86 % (paper): default {default['htl_median'] * 100:.0f} % "
        f"({'MET' if default['htl_median'] >= 0.86 else 'NOT MET'}); best method '{best}' "
        f"{stats[best]['htl_median'] * 100:.0f} %",
    ]
    first, last = args.seed_offset + 1, args.seed_offset + max(len(v) for v in plan.values())
    text = (
        f"{len(jobs)} seeded runs ({', '.join(f'{k} x{len(v)}' for k, v in plan.items())}; "
        f"seeds from {first} to at most {last}), "
        f"{len(rows)} axle-method results, {elapsed:.0f} s.\n"
        f"Shares count axle-runs whose raw slip/slide error is at least {MIN_RAW_ERROR_M} m.\n\n"
        f"{table}\n\n" + "\n".join(floors) + "\n"
    )
    print(text)
    if args.out:
        command = "python benchmarks/accuracy.py" + (
            f" --seed-offset {args.seed_offset}" if args.seed_offset else ""
        )
        Path(args.out).write_text(
            f"# Accuracy benchmark\n\n`{command}`\n\n" + text, encoding="utf-8"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
