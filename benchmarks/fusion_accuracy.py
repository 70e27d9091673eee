"""Accuracy of the fused train odometry on two independent log generators (issue 11 floors).

Every run is written to files by its generator (``slipslide.sim``, the main simulator, and
``slipslide.railsim``, written separately with other dynamics), read back and compensated
exactly as ``slipslide compensate`` does, and scored against the generator's truth:

* fused max |distance error| against the physical limit of the run: the max |error| its
  best free-rolling axle shows with creep only (``<axle>_adhered_distance_m`` of the
  truth, in the declared circumference) plus one pulse; and, a diagnostic with no floor,
  against the mean of the free-rolling axles with creep only: railsim's free wheels are
  0-0.3 % off their declared circumference, and without an absolute reference no
  estimator can tell which of them is right;
* the best raw axle, the bounds' coverage and their width against +/-(5 m + 5 %);
* clean runs: the largest change of an axle's distance, and the intervals found;
* single-axle runs: the share of the slip/slide error removed, fusion vs the paper's
  ``recommended`` preset.

The settings were chosen on main-simulator seeds 1-2 (htl, wet, leaves, clean,
heavy-braking, low-accel-slip, long-haul), and some rules and settings on railsim's dev
seeds 1-12 (docs/fusion-experiments.md); the report is on other seeds of both
(``--seed-offset``, default 100), which no choice saw.

    python benchmarks/fusion_accuracy.py [--runs 30] [--seed-offset 100] [--jobs 2]

``--no-accelerometer`` takes every run's ``[accelerometer]`` table out of its axles file
(the same runs, fused from the wheels alone; docs/fusion-accuracy-noaccel.md).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SIM_SCENARIOS = [
    "htl",
    "wet",
    "leaves",
    "heavy-braking",
    "low-accel-slip",
    "clean",
    "two-powered",
    "two-powered-noacc",
    "single-axle",
    "all-slide",
    "dead-sensor",
]
LONG = ["long-haul"]


def _read_truth(path: Path) -> dict[str, np.ndarray]:
    import pyarrow.csv as pacsv

    table = pacsv.read_csv(path)
    return {name: table.column(name).to_numpy() for name in table.column_names}


def _generate(family: str, scenario: str, seed: int, folder: Path) -> None:
    rng = np.random.default_rng(seed)
    if family == "sim":
        from slipslide.sim import load_scenario, simulate, write_run

        write_run(simulate(load_scenario(scenario), rng, seed=seed), folder)
    else:
        from slipslide.railsim import generate, write_run

        write_run(generate(scenario, rng), folder)


def _strip_accelerometer(axles_file: Path) -> None:
    """The axles file without its ``[accelerometer]`` table (the log keeps the column,
    which then nobody reads)."""
    kept: list[str] = []
    inside = False
    for line in axles_file.read_text().splitlines():
        if line.strip().startswith("["):
            inside = line.strip() == "[accelerometer]"
        if not inside:
            kept.append(line)
    axles_file.write_text("\n".join(kept) + "\n")


def _stream(folder: Path) -> dict[str, np.ndarray]:
    """The log through :class:`slipslide.TrainOdometer` row by row (counters, the
    accelerometer, ``time_s``): its distance and bounds per row."""
    import pyarrow.csv as pacsv

    from slipslide import TrainOdometer
    from slipslide.io.config import read_axles

    config = read_axles(folder / "axles.toml")
    odo = TrainOdometer.from_axles_file(folder / "axles.toml")
    table = pacsv.read_csv(folder / "log.csv")
    counts = np.stack(
        [table.column(config.columns.get(n, n)).to_numpy() for n in odo.names], axis=1
    ).astype(np.int64)
    meter = config.accelerometer
    accel = table.column(meter.column).to_numpy() if meter is not None else None
    times = table.column("time_s").to_numpy()
    out = np.empty((3, times.size))
    for k in range(times.size):
        e = odo.update(counts[k], None if accel is None else float(accel[k]), float(times[k]))
        out[:, k] = e.distance_m, e.distance_lo_m, e.distance_hi_m
    return {"time_s": times, "distance_m": out[0], "lo": out[1], "hi": out[2]}


def score_run(job: tuple[Any, ...]) -> dict[str, Any]:
    """Generate, compensate (fusion; paper recommended on single-axle logs) and score;
    ``job`` is ``(family, scenario, seed)``, and a fourth item true strips the
    accelerometer."""
    from slipslide.pipeline import compensate_log

    family, scenario, seed = job[:3]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        _generate(family, scenario, seed, folder)
        if len(job) > 3 and job[3]:
            _strip_accelerometer(folder / "axles.toml")
        t_gen = time.perf_counter() - t0
        t1 = time.perf_counter()
        res = compensate_log(folder / "log.csv", folder / "axles.toml")
        t_fuse = time.perf_counter() - t1
        stream = _stream(folder)
        truth = _read_truth(folder / "truth.csv")
        axles = res.inputs.config.axles
        paper = None
        if len(axles) == 1:
            paper = compensate_log(
                folder / "log.csv", folder / "axles.toml", method="paper", preset="recommended"
            )
    train = res.train
    assert train is not None
    t = res.time_s
    d_true = np.interp(t, truth["time_s"], truth["distance_m"])
    d_true_0 = float(d_true[0])
    d_true = d_true - d_true_0
    err = train.distance_m - d_true
    out: dict[str, Any] = {
        "family": family,
        "scenario": scenario,
        "seed": seed,
        "axles": len(axles),
        "free": sum(1 for a in axles.values() if a.powered is False),
        "accel": res.inputs.accel_mps2 is not None,
        "distance_m": float(d_true[-1]),
        "fused_max_m": float(np.max(np.abs(err))),
        "fused_final_m": float(err[-1]),
        "t_generate_s": t_gen,
        "t_compensate_s": t_fuse,
    }
    raw_max = {}
    raw_final = {}
    for name in axles:
        e = train.axle_distance_raw_m[name] - d_true
        raw_max[name] = float(np.max(np.abs(e)))
        raw_final[name] = float(e[-1])
    out["best_raw_max_m"] = min(raw_max.values())
    # the causal unit, row by row (TrainOdometer, with the rows' times)
    s_true = np.interp(stream["time_s"], truth["time_s"], truth["distance_m"]) - d_true_0
    s_err = stream["distance_m"] - s_true
    bounded = np.isfinite(stream["lo"])  # (the first second's rows are provisional)
    s_in = (stream["lo"] - 1e-9 <= s_true) & (s_true <= stream["hi"] + 1e-9)
    out["stream_max_m"] = float(np.max(np.abs(s_err)))
    out["stream_inside"] = float(s_in[bounded].mean())
    s_half = (stream["hi"] - stream["lo"])[bounded] / 2
    out["stream_tightness"] = float(np.max(s_half / (5.0 + 0.05 * np.abs(s_true[bounded]))))
    limits = []
    adhered = []  # the free-rolling axles' adhered distances, the dead ones left out
    for name, axle in axles.items():
        key = f"{name}_adhered_distance_m"
        if axle.powered is False and key in truth:
            adh = np.interp(t, truth["time_s"], truth[key])
            adh = adh - adh[0]
            limits.append(float(np.max(np.abs(adh - d_true))) + axle.pulse_distance_m)
            if name not in train.dead:
                adhered.append(adh)
    out["limit_m"] = min(limits) if limits else None
    # what the free-rolling axles' mean shows with creep only: the limit of an estimator
    # that cannot tell which of them has the true circumference (a diagnostic, no floor)
    out["limit_mean_m"] = (
        float(np.max(np.abs(np.mean(adhered, axis=0) - d_true)))
        + max(a.pulse_distance_m for a in axles.values())
        if adhered
        else None
    )
    inside = (d_true >= train.distance_lo_m - 1e-9) & (d_true <= train.distance_hi_m + 1e-9)
    out["inside"] = float(inside.mean())
    half = (train.distance_hi_m - train.distance_lo_m) / 2
    out["tightness"] = float(np.max(half / (5.0 + 0.05 * np.abs(d_true))))
    # the estimate's own error against the same allowance: above 0.1, no bounds that hold
    # the truth can be 10x tighter than ETCS there (the two floors conflict)
    out["error_etcs"] = float(np.max(np.abs(err) / (5.0 + 0.05 * np.abs(d_true))))
    out["intervals"] = len(train.intervals)
    out["clean_change_m"] = float(
        max(np.max(np.abs(train.axle_distance_m[n] - train.axle_distance_raw_m[n])) for n in axles)
    )
    powered = [n for n, a in axles.items() if a.powered is not False]
    if powered:
        out["powered_raw_max_m"] = max(raw_max[n] for n in powered)
    if paper is not None:
        (name,) = axles
        e_raw = raw_final[name]
        r = paper.axles[name]
        e_paper = float(r.distance_m[-1] - d_true[-1])
        out["single_raw_final_m"] = e_raw
        out["single_paper_final_m"] = e_paper
        out["single_fused_final_m"] = float(train.axle_distance_m[name][-1] - d_true[-1])
        e_paper_max = float(np.max(np.abs(r.distance_m - d_true)))
        out["single_paper_max_m"] = e_paper_max
        out["single_raw_max_m"] = raw_max[name]
    return out


def _share(raw: float, comp: float) -> float:
    return 1.0 - abs(comp) / abs(raw) if abs(raw) > 1e-9 else math.nan


def summarise(rows: list[dict[str, Any]], title: str) -> list[str]:
    """Markdown lines: per scenario, then the floors."""
    lines = [f"### {title}", ""]
    lines.append(
        "| scenario | runs | axles | accel | fused max m (median / worst) | limit m (median) "
        "| fused - limit m (median / worst) | best raw max m (median) | worse than best raw "
        "| bounds hold (min share) | bound width / ETCS (max) | fused error / ETCS (max) "
        "| intervals (median) | streaming max m (median / worst) | streaming bounds hold "
        "(min share) | streaming bound width / ETCS (max) |"
    )
    lines.append("|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    by: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault(r["scenario"], []).append(r)
    for sc, rs in by.items():
        fused = [r["fused_max_m"] for r in rs]
        lim = [r["limit_m"] for r in rs if r["limit_m"] is not None]
        gap = [r["fused_max_m"] - r["limit_m"] for r in rs if r["limit_m"] is not None]
        worse = sum(1 for r in rs if r["fused_max_m"] > r["best_raw_max_m"])
        lim_s = f"{statistics.median(lim):.3f}" if lim else "-"
        gap_s = f"{statistics.median(gap):+.3f} / {max(gap):+.3f}" if gap else "-"
        lines.append(
            f"| {sc} | {len(rs)} | {rs[0]['axles']} | {'yes' if rs[0]['accel'] else 'no'} "
            f"| {statistics.median(fused):.3f} / {max(fused):.3f} | {lim_s} | {gap_s} "
            f"| {statistics.median([r['best_raw_max_m'] for r in rs]):.3f} "
            f"| {worse} of {len(rs)} | {min(r['inside'] for r in rs):.4f} "
            f"| {max(r['tightness'] for r in rs):.3f} "
            f"| {max(r['error_etcs'] for r in rs):.3f} "
            f"| {statistics.median([r['intervals'] for r in rs]):.0f} "
            f"| {statistics.median([r['stream_max_m'] for r in rs]):.3f} / "
            f"{max(r['stream_max_m'] for r in rs):.3f} "
            f"| {min(r['stream_inside'] for r in rs):.4f} "
            f"| {max(r['stream_tightness'] for r in rs):.3f} |"
        )
    lines.append("")
    return lines


def floors(rows: list[dict[str, Any]]) -> list[str]:
    """The issue's floors, each with its number and MET / NOT MET."""
    out = []

    def verdict(ok: bool) -> str:
        return "MET" if ok else "NOT MET"

    multi = [r for r in rows if r["axles"] >= 2 and r["limit_m"] is not None]
    if multi:
        gaps = [r["fused_max_m"] - r["limit_m"] for r in multi]
        med, worst = statistics.median(gaps), max(gaps)
        out.append(
            f"- fused within 0.1 m of the limit (median over {len(multi)} runs with >= 2 "
            f"axles incl. a free-rolling one): {med:+.3f} m, {verdict(med <= 0.1)}"
        )
        w = max(multi, key=lambda r: r["fused_max_m"] - r["limit_m"])
        out.append(
            f"- worst within 0.3 m of the limit: {worst:+.3f} m ({w['scenario']} seed "
            f"{w['seed']}), {verdict(worst <= 0.3)}"
        )
        means = [r for r in multi if r.get("limit_mean_m") is not None]
        if means:
            g = [r["fused_max_m"] - r["limit_mean_m"] for r in means]
            out.append(
                "  - (diagnostic, no floor) against the free-rolling axles' mean with creep "
                "only, which no estimator without an absolute reference can beat when their "
                f"circumferences differ: median {statistics.median(g):+.3f} m, worst "
                f"{max(g):+.3f} m over {len(means)} runs"
            )
    worse = [r for r in rows if r["fused_max_m"] > r["best_raw_max_m"] + 1e-9]
    out.append(
        f"- never worse than the best raw axle: {len(worse)} of {len(rows)} runs worse"
        + (
            " ("
            + ", ".join(
                f"{r['scenario']} {r['seed']}: {r['fused_max_m']:.3f} > {r['best_raw_max_m']:.3f}"
                for r in worse[:4]
            )
            + ")"
            if worse
            else ""
        )
        + f", {verdict(not worse)}"
    )
    two_acc = [r for r in rows if r["axles"] == 2 and r["free"] == 0 and r["accel"]]
    if two_acc:
        worst = max(r["fused_max_m"] for r in two_acc)
        out.append(
            f"- two powered axles with the accelerometer: max error {worst:.3f} m over "
            f"{len(two_acc)} runs (<= 1 m), {verdict(worst <= 1.0)}"
        )
    two_no = [r for r in rows if r["axles"] == 2 and r["free"] == 0 and not r["accel"]]
    if two_no:
        bad = [r for r in two_no if r["fused_max_m"] > r["best_raw_max_m"] + 1e-9]
        out.append(
            f"- two powered axles without it: worse than the better raw axle on {len(bad)} "
            f"of {len(two_no)} runs, {verdict(not bad)}"
        )
    drift = [r for r in rows if r["scenario"] in ("low-accel-slip", "creep-drift")]
    if drift:
        shares = [_share(r.get("powered_raw_max_m", math.nan), r["fused_max_m"]) for r in drift]
        shares = [s for s in shares if not math.isnan(s)]
        if shares:
            worst = min(shares)
            out.append(
                f"- slow creep drift removed from the train distance: worst {worst:.0%}, "
                f"median {statistics.median(shares):.0%} over {len(shares)} runs (>= 80 %), "
                f"{verdict(worst >= 0.8)}"
            )
            # what is left at the limit is the free-rolling axle's own error (its creep and
            # its circumference off the declared one), which no fusion can take out
            removable = [
                1.0
                - max(r["fused_max_m"] - r["limit_m"], 0.0)
                / (r["powered_raw_max_m"] - r["limit_m"])
                for r in drift
                if r.get("limit_m") is not None
                and r.get("powered_raw_max_m", 0.0) > r["limit_m"] + 1e-9
            ]
            if removable:
                out.append(
                    "  - (diagnostic, no floor) of the drift above the limit (the powered "
                    "axles' max error less the best free-rolling axle's with creep only): "
                    f"worst {min(removable):.0%}, median {statistics.median(removable):.0%} "
                    f"over {len(removable)} runs"
                )
    single = [r for r in rows if "single_raw_final_m" in r]
    if single:
        fused_s = [_share(r["single_raw_max_m"], r["fused_max_m"]) for r in single]
        paper_s = [_share(r["single_raw_max_m"], r["single_paper_max_m"]) for r in single]
        worse_s = sum(1 for r in single if r["fused_max_m"] > r["single_raw_max_m"] + 1e-9)
        out.append(
            f"- single-axle logs, share of the max error removed: fusion median "
            f"{statistics.median(fused_s):.0%}, recommended preset median "
            f"{statistics.median(paper_s):.0%}; fusion worse than raw on {worse_s} of "
            f"{len(single)}, {verdict(statistics.median(fused_s) >= statistics.median(paper_s) and not worse_s)}"
        )
    clean = [r for r in rows if r["scenario"] in ("clean", "clean-dry")]
    if clean:
        change = max(r["clean_change_m"] for r in clean)
        n_int = sum(r["intervals"] for r in clean)
        out.append(
            f"- clean data: largest change {change:.3f} m (<= 0.05 m), intervals {n_int} "
            f"(0), {verdict(change <= 0.05 and n_int == 0)}"
        )
    held = min(r["inside"] for r in rows)
    tight = max(r["tightness"] for r in rows)
    out.append(
        f"- bounds contain the truth in >= 99 % of every run's samples: worst run "
        f"{held:.2%}, {verdict(held >= 0.99)}; >= 10x tighter than 5 m + 5 %: widest "
        f"{tight:.3f} of it, {verdict(tight <= 0.1)}"
    )
    s_held = [r for r in rows if r["stream_inside"] >= 0.99]
    s_worse = [r for r in rows if r["stream_max_m"] > r["best_raw_max_m"] + 1e-9]
    out.append(
        f"  - (the causal TrainOdometer, row by row; the issue's bounds floor is for every "
        f"run) streaming bounds hold on {len(s_held)} of {len(rows)} runs, worst "
        f"{min(r['stream_inside'] for r in rows):.2%}, widest "
        f"{max(r['stream_tightness'] for r in rows):.3f} of ETCS; its max error median "
        f"{statistics.median([r['stream_max_m'] for r in rows]):.3f} m, worse than the best "
        f"raw axle on {len(s_worse)} of {len(rows)} runs"
    )
    conflict = [r for r in rows if r["error_etcs"] > 0.1]
    rest = [r for r in rows if r["error_etcs"] <= 0.1]
    out.append(
        f"- the two bound floors conflict (the fused error itself exceeds 0.1x ETCS, so bounds "
        f"that hold it cannot be 10x tighter) on {len(conflict)} of {len(rows)} runs; of the "
        f"other {len(rest)}: bounds hold on {sum(r['inside'] >= 0.99 for r in rest)}, within "
        f"0.1x ETCS on {sum(r['tightness'] <= 0.1 for r in rest)}, both on "
        f"{sum(r['inside'] >= 0.99 and r['tightness'] <= 0.1 for r in rest)}"
    )
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30, help="runs per family (>= 30)")
    parser.add_argument("--seed-offset", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--long", action="store_true", help="add long-haul (1 h) runs")
    parser.add_argument("-o", "--output", default=str(ROOT / "docs" / "fusion-accuracy.md"))
    parser.add_argument("--families", default="sim,railsim")
    parser.add_argument(
        "--no-accelerometer",
        action="store_true",
        help="take the [accelerometer] table out of every run's axles file",
    )
    args = parser.parse_args()
    from slipslide.railsim import scenario_names

    jobs: list[tuple[Any, ...]] = []
    families = args.families.split(",")
    if "sim" in families:
        sims = SIM_SCENARIOS + (LONG if args.long else [])
        for k in range(args.runs):
            seed = args.seed_offset + 1 + k // len(sims)
            jobs.append(("sim", sims[k % len(sims)], seed, args.no_accelerometer))
    if "railsim" in families:
        rails = scenario_names()
        for k in range(args.runs):
            seed = args.seed_offset + 1 + k // len(rails)
            jobs.append(("railsim", rails[k % len(rails)], seed, args.no_accelerometer))
    rows: list[dict[str, Any]] = []
    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for i, row in enumerate(pool.map(score_run, jobs), 1):
            rows.append(row)
            print(
                f"[{i}/{len(jobs)}] {row['family']} {row['scenario']} seed {row['seed']}: fused "
                f"{row['fused_max_m']:.3f} m, limit "
                f"{row['limit_m'] if row['limit_m'] is None else round(row['limit_m'], 3)}, "
                f"best raw {row['best_raw_max_m']:.3f} m",
                file=sys.stderr,
                flush=True,
            )
    lines = [
        "# Fused train odometry: accuracy on two generators",
        "",
        f"`python benchmarks/fusion_accuracy.py --runs {args.runs} --seed-offset "
        f"{args.seed_offset}{' --no-accelerometer' if args.no_accelerometer else ''}` "
        f"({len(rows)} runs, {time.perf_counter() - started:.0f} s). "
        "Settings chosen on main-simulator seeds 1-2, and some rules and settings on "
        "railsim's dev seeds 1-12 (docs/fusion-experiments.md); the seeds here were never "
        "used to choose them, but for two rules found tracing one of them: Step 2 rule 6's "
        "coast offset `o_c` in the streamed bounds (railsim `passenger-grades` 103, stop "
        "29; it has no setting), and Step 2 rule 7's tolerance for driven axles only "
        "(`driven_circumference_tolerance`, stop 35: railsim `single-axle` 101, its "
        "bounds missing on its wheel's 1 % circumference error, was run with it once "
        "before it was adopted; the 1 % is the issue's 0.2-1 % wear, not a fit).",
        "",
    ]
    for fam in families:
        fam_rows = [r for r in rows if r["family"] == fam]
        if not fam_rows:
            continue
        lines += summarise(fam_rows, f"{fam} (seeds from {args.seed_offset + 1})")
        lines += ["Floors:", "", *floors(fam_rows), ""]
    lines += ["Floors over both families:", "", *floors(rows), ""]
    Path(args.output).write_text("\n".join(lines) + "\n")
    Path(args.output).with_suffix(".json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
