"""Accuracy at every logging rate: one physical run, logged at 10, 25, 50, 100, 200, 1000 Hz.

    python benchmarks/rates.py [--rates 10,25,50,100,200,1000] [--quick] [--jobs 2]
                               [--seed-offset K] [--cache DIR] [--out FILE]
                               [--threshold-floor K] [--quantisation-sigmas Z]

Each (scenario, seed) is simulated once by ``slipslide.sim`` at the highest rate asked for
(1000 Hz, one substep of 1 ms), and every lower rate is the same run logged more slowly:

* the counters are the 1000 Hz readings at every ``m``-th sample (``m = 1000 / rate``):
  what a logger reading the same encoder every ``m`` ms writes;
* the accelerometer is integrate-and-dump, so a slower sample is the mean of the ``m``
  fast readings of its period. Its white noise is drawn at 1000 Hz with the scenario's
  ``noise_std_mps2`` times ``sqrt(1000 / 100)``: a fixed noise density that gives the
  scenario's figure at 100 Hz (and less at 10 Hz, more at 1000 Hz, as a real sensor);
* the truth is the 1000 Hz truth, read at the log's samples.

The main simulator does not give the same motion at every rate for one seed (its step is
``1 / (rate * substeps)`` and its driver acts once per sample: htl seed 1 has 46 true
intervals at 10 Hz, none of them the switch stiction, 50 at 100 Hz and 53 at 1000 Hz),
so simulating at each rate would compare different runs. Here only the logging rate
differs.

Every method runs with the same settings at every rate (they are in seconds and m/s^2,
converted at the log's rate): the per-axle paper method with the ``paper`` preset and
the ``recommended`` preset (``benchmarks/accuracy.py``'s share of the slip/slide error
removed at the end of the run, creep separated, on axle-runs whose raw slip/slide error is
at least 0.5 m), and the fused train odometry (read from files as ``slipslide
compensate`` reads them): its max |distance error| against the run's physical limit
(``benchmarks/fusion_accuracy.py``) and the share of each axle's slip/slide error its
per-axle distance removes. It also counts the recommended preset's intervals per rate
(found, refused, accepted where the truth has none) and measures the observer's
acceleration noise on the free-rolling axle against its model quantisation floor
(:func:`quantisation_floor_mps2`), which explain the rates where it falls short
(docs/accuracy-rates.md). ``--threshold-floor K`` is an experiment, not a setting of the
library: the recommended preset's thresholds raised to ``K`` times that floor.
``--quantisation-sigmas Z`` scores the recommended preset with the library's
``quantisation_sigmas = Z`` (an option in no preset; docs/accuracy-rates.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pickle
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from slipslide.observer.model import quantisation_floor_mps2

ROOT = Path(__file__).resolve().parent.parent
RATES = (10.0, 25.0, 50.0, 100.0, 200.0, 1000.0)
REFERENCE_HZ = 100.0
RUNS = {
    "htl": range(1, 9),
    "wet": range(1, 6),
    "heavy-braking": range(1, 5),
    "leaves": range(1, 5),
    "low-accel-slip": range(1, 4),
    "clean": range(1, 4),
}
QUICK = {"htl": range(1, 2)}
MIN_RAW_ERROR_M = 0.5
#: the per-axle methods, by the label of ``method_settings`` (accuracy.py's names)
PER_AXLE = {"paper": "paper", "search-back+hermite": "recommended"}


def simulate_fast(scenario: str, seed: int, rate_hz: float) -> Any:
    """The run at ``rate_hz`` with one substep, the accelerometer noise at a fixed density."""
    from slipslide.sim import load_scenario, simulate

    sc = load_scenario(scenario)
    if sc.encoder.jitter_s or sc.encoder.drop_probability or sc.encoder.spike_probability:
        raise SystemExit(f"{scenario}: logger defects cannot be decimated; pick another")
    acc = dataclasses.replace(
        sc.accelerometer,
        noise_std_mps2=sc.accelerometer.noise_std_mps2 * math.sqrt(rate_hz / REFERENCE_HZ),
    )
    fast = dataclasses.replace(sc, sample_rate_hz=rate_hz, substeps=1, accelerometer=acc)
    return simulate(fast, np.random.default_rng(seed), seed=seed)


def logged_at(run: Any, rate_hz: float) -> Any:
    """``run`` (simulated at its own rate) as a logger at ``rate_hz`` writes it; truth kept."""
    fast = run.scenario.sample_rate_hz
    m = round(fast / rate_hz)
    if abs(m * rate_hz - fast) > 1e-9 * fast:
        raise SystemExit(f"{rate_hz:g} Hz does not divide the simulation's {fast:g} Hz")
    n = run.log_time_s.size
    keep = np.arange(0, n, m)
    accel = None
    if run.accel_log_mps2 is not None:
        # integrate-and-dump: sample k*m is the mean over the m fast periods ending at it
        c = np.concatenate([[0.0], np.cumsum(run.accel_log_mps2)])
        accel = np.empty(keep.size)
        accel[0] = run.accel_log_mps2[0]
        accel[1:] = (c[keep[1:] + 1] - c[keep[1:] + 1 - m]) / m
    return dataclasses.replace(
        run,
        scenario=dataclasses.replace(run.scenario, sample_rate_hz=rate_hz),
        log_time_s=run.log_time_s[keep],
        counters={name: c_[keep] for name, c_ in run.counters.items()},
        accel_log_mps2=accel,
    )


def _axle_row(base: dict[str, Any], axle: str, method: str, s: Any) -> dict[str, Any]:
    """One axle-run's row of the tables from its score (an AxleScore)."""
    return {
        **base,
        "axle": axle,
        "method": method,
        "raw_slip_m": s.slip_error_raw_final_m,
        "share": s.share_final,
        "share_max": s.share_max,
        "max_m": s.max_error_m,
        "raw_max_m": s.raw_max_error_m,
        "worse_m": s.worse_max_m,
    }


class _FusedView:
    """One axle of a fused result as :func:`score_axle` reads an axle result."""

    def __init__(self, fused: Any, name: str, time_s: np.ndarray) -> None:
        self.distance_m = fused.axle_distance_m[name]
        self.distance_raw_m = fused.axle_distance_raw_m[name]
        self.time_s = time_s
        self.events: list[Any] = []


def score_rate(
    run: Any,
    rate_hz: float,
    truth: Any,
    folder: Path,
    floor_k: float | None = None,
    sigmas: float | None = None,
) -> list[dict[str, Any]]:
    """Every method on ``run`` logged at ``rate_hz``: per-axle rows and one train row.

    ``floor_k`` (an experiment, ``--threshold-floor``): the recommended preset's start and
    end thresholds and endpoint tolerance raised to at least ``floor_k`` times the
    observer's quantisation floor at this rate (the largest over the run's axles).
    """
    from slipslide.codes import Reason
    from slipslide.evaluation.evaluate import (
        evaluate_counters,
        method_settings,
        score_axle,
        score_train,
    )
    from slipslide.evaluation.truth import align
    from slipslide.io.atomic import write_text_atomic
    from slipslide.io.tables import write_table
    from slipslide.pipeline import fuse_log, read_inputs
    from slipslide.sim.run import axles_toml

    log = logged_at(run, rate_hz)
    axles = log.axles()
    base = {"scenario": run.scenario.name, "seed": run.seed, "rate_hz": rate_hz}
    every = method_settings()
    methods = {label: every[label] for label in PER_AXLE}
    rec = methods["search-back+hermite"]
    if sigmas:  # the library's noise-aware option (--quantisation-sigmas)
        rec = rec.replace(quantisation_sigmas=sigmas)
        methods["search-back+hermite"] = rec
    if floor_k:
        q = floor_k * max(
            quantisation_floor_mps2(rate_hz, a.pulse_distance_m, rec.jerk_rate_std_mps4)
            for a in axles.values()
        )
        rec = rec.replace(
            start_threshold_mps2=max(rec.start_threshold_mps2, q),
            end_threshold_mps2=max(rec.end_threshold_mps2, q),
            endpoint_tolerance_mps2=max(rec.endpoint_tolerance_mps2, q),
        )
        methods["search-back+hermite"] = rec
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for s in evaluate_counters(log.counters, axles, rate_hz, truth, methods):
        rows.append(_axle_row(base, s.axle, PER_AXLE[s.method], s))
    t_axle = time.perf_counter() - t0
    from slipslide.pipeline import compensate_axle

    # the recommended preset's intervals against the true ones (slip, slide, stiction)
    for row in rows:
        if row["method"] != "recommended":
            continue
        name = row["axle"]
        events = compensate_axle(log.counters[name], axles[name], rate_hz, rec).events
        true = [(e.start_s, e.end_s) for e in run.events if e.axle == name]
        false = [
            abs(e.correction_m)
            for e in events
            if e.accepted and not any(a <= e.end_s and b >= e.start_s for a, b in true)
        ]
        row.update(
            intervals=len(events),
            accepted=sum(e.accepted for e in events),
            too_long=sum(e.reason == Reason.TOO_LONG for e in events),
            endpoints=sum(e.reason == Reason.ENDPOINTS for e in events),
            noise=sum(e.reason == Reason.NOISE for e in events),
            false_accepted=len(false),
            false_over_quarter_m=sum(c > 0.25 for c in false),
            false_max_m=max(false, default=0.0),
        )

    free = [n for n, a in axles.items() if a.powered is False]
    deviation = math.nan
    floor = math.nan
    if free:
        observed = compensate_axle(
            log.counters[free[0]], axles[free[0]], rate_hz, every["paper"].replace(method="raw")
        )
        v = np.interp(log.log_time_s, run.time_s, run.speed_mps)
        deviation = float(np.median(observed.accel_std_mps2[v > 1.0]))
        floor = quantisation_floor_mps2(
            rate_hz, axles[free[0]].pulse_distance_m, every["paper"].jerk_rate_std_mps4
        )
    t1 = time.perf_counter()
    cols: dict[str, object] = {"time_s": np.round(log.log_time_s, 9), **log.counters}
    if log.accel_log_mps2 is not None:
        cols["accel_mps2"] = log.accel_log_mps2
    write_table(folder / "log.csv", cols)
    write_text_atomic(folder / "axles.toml", axles_toml(log))
    inputs = read_inputs(folder / "log.csv", folder / "axles.toml")
    fused = fuse_log(inputs)
    t_fuse = time.perf_counter() - t1
    t = inputs.log.time_s
    on = align(truth, t)
    train = score_train(fused, on)
    for name in axles:
        s = score_axle(_FusedView(fused, name, t), truth, name, "fusion", on)  # type: ignore[arg-type]
        rows.append(_axle_row(base, name, "fusion", s))
    d_true = on.distance_m
    limits = []
    for name, axle in axles.items():
        if axle.powered is False:
            adh = np.interp(t, run.time_s, run.adhered_distance_m[name])
            limits.append(float(np.max(np.abs(adh - adh[0] - d_true))) + axle.pulse_distance_m)
    rows.append(
        {
            **base,
            "axle": "train",
            "method": "fusion-train",
            "max_m": train.max_error_m,
            "limit_m": min(limits) if limits else None,
            "bounds_share": train.bounds_share,
            "t_axle_s": t_axle,
            "free_deviation_mps2": deviation,
            "floor_mps2": floor,
            "t_fuse_s": t_fuse,
        }
    )
    return rows


def one_run(
    job: tuple[str, int, tuple[float, ...], str | None, float | None, float | None],
) -> list[dict[str, Any]]:
    """Simulate one (scenario, seed) at the top rate and score it at every rate."""
    from slipslide.evaluation.truth import truth_from_simulation

    scenario, seed, rates, cache, floor_k, sigmas = job
    t0 = time.perf_counter()
    kept = None if cache is None else Path(cache) / f"{scenario}-{seed}-{max(rates):g}.pickle"
    if kept is not None and kept.exists():
        with kept.open("rb") as f:
            run = pickle.load(f)  # our own file, written below
    else:
        run = simulate_fast(scenario, seed, max(rates))
        if kept is not None:
            kept.parent.mkdir(parents=True, exist_ok=True)
            with kept.open("wb") as f:
                pickle.dump(run, f)
    t_sim = time.perf_counter() - t0
    truth = truth_from_simulation(run)
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for rate in rates:
            rows.extend(score_rate(run, rate, truth, Path(tmp), floor_k, sigmas))
    for r in rows:
        r["t_sim_s"] = t_sim
    return rows


def _pct(x: float) -> str:
    return "-" if math.isnan(x) else f"{x * 100:.0f}"


def _median(xs: list[float]) -> float:
    xs = [x for x in xs if not math.isnan(x)]
    return statistics.median(xs) if xs else math.nan


def _rows(
    rows: list[dict[str, Any]], method: str, rate: float, scenario: str
) -> list[dict[str, Any]]:
    return [
        r
        for r in rows
        if r["method"] == method
        and r["rate_hz"] == rate
        and (scenario == "all" or r["scenario"] == scenario)
    ]


def tables(rows: list[dict[str, Any]], rates: tuple[float, ...]) -> list[str]:
    """The Markdown tables: share, max error, change of max error, fused train, floor."""
    ref = REFERENCE_HZ if REFERENCE_HZ in rates else rates[0]
    groups = [*dict.fromkeys(r["scenario"] for r in rows), "all"]
    methods = ("paper", "recommended", "fusion")
    head = " | ".join(f"{r:g} Hz" for r in rates)
    # the axle-runs counted at every rate: raw slip/slide error >= 0.5 m at the reference
    counted = {
        (r["scenario"], r["seed"], r["axle"])
        for r in rows
        if r["method"] == "paper"
        and r["rate_hz"] == ref
        and abs(r["raw_slip_m"]) >= MIN_RAW_ERROR_M
    }

    def key(r: dict[str, Any]) -> tuple[str, int, str]:
        return (r["scenario"], r["seed"], r["axle"])

    def label(sc: str) -> str:
        return f"**{sc}**" if sc == "all" else sc

    out = [
        "### Share of the slip/slide error removed at the end (median over axle-runs, %)",
        "",
        f"Axle-runs whose raw slip/slide error is at least {MIN_RAW_ERROR_M} m at {ref:g} Hz "
        f"(the same axle-runs at every rate); in brackets the difference from {ref:g} Hz in "
        "points; the last column the worst share at each rate.",
        "",
        f"| scenario | method | axle-runs | {head} | worst share, % ({', '.join(f'{r:g}' for r in rates)} Hz) |",
        "|---|---|---:|" + "---:|" * len(rates) + "---|",
    ]
    for sc in groups:
        for method in methods:
            shares = {
                rate: [r["share"] for r in _rows(rows, method, rate, sc) if key(r) in counted]
                for rate in rates
            }
            if not shares[ref]:
                continue
            med = {rate: _median(v) for rate, v in shares.items()}
            cells = [
                _pct(med[rate])
                if rate == ref
                else f"{_pct(med[rate])} ({(med[rate] - med[ref]) * 100:+.0f})"
                for rate in rates
            ]
            worst = " / ".join(_pct(min(shares[rate])) for rate in rates)
            out.append(
                f"| {label(sc)} | {method} | {len(shares[ref])} | "
                + " | ".join(cells)
                + f" | {worst} |"
            )
    out += [
        "",
        "### Max |distance error| of an axle, m (median over the same axle-runs; worst)",
        "",
        "The axle's compensated distance against the train's true distance (creep included), "
        "the max over the run; `raw` is the observer's distance without compensation.",
        "",
        f"| scenario | method | {head} |",
        "|---|---|" + "---:|" * len(rates),
    ]
    for sc in groups:
        for method in ("raw", *methods):
            source = "paper" if method == "raw" else method
            field = "raw_max_m" if method == "raw" else "max_m"
            cells = []
            for rate in rates:
                sel = [r[field] for r in _rows(rows, source, rate, sc) if key(r) in counted]
                cells.append(f"{statistics.median(sel):.2f} ({max(sel):.2f})" if sel else "-")
            if any(c != "-" for c in cells):
                out.append(f"| {label(sc)} | {method} | " + " | ".join(cells) + " |")
    out += [
        "",
        "### Largest change of an axle's max error by the method, m (positive: worse)",
        "",
        f"Over every axle-run (also those under {MIN_RAW_ERROR_M} m and the clean run).",
        "",
        f"| scenario | method | {head} |",
        "|---|---|" + "---:|" * len(rates),
    ]
    for sc in groups:
        for method in methods:
            cells = []
            for rate in rates:
                sel = [r["worse_m"] for r in _rows(rows, method, rate, sc)]
                cells.append(f"{max(sel):+.2f}" if sel else "-")
            out.append(f"| {label(sc)} | {method} | " + " | ".join(cells) + " |")
    out += [
        "",
        "### Fused train distance: max |error| minus the run's physical limit, m",
        "",
        "Median over the runs (worst in brackets) of the fused train distance's max |error| "
        "minus the limit: the best free-rolling axle with creep only, plus one pulse "
        "(`benchmarks/fusion_accuracy.py`); the last column is the median limit, m.",
        "",
        f"| scenario | runs | {head} | limit m |",
        "|---|---:|" + "---:|" * len(rates) + "---:|",
    ]
    for sc in groups:
        cells = []
        for rate in rates:
            sel = [r for r in _rows(rows, "fusion-train", rate, sc) if r["limit_m"] is not None]
            gaps = [r["max_m"] - r["limit_m"] for r in sel]
            cells.append(f"{statistics.median(gaps):+.3f} ({max(gaps):+.3f})" if gaps else "-")
        lims = [r["limit_m"] for r in _rows(rows, "fusion-train", ref, sc) if r["limit_m"]]
        lim = f"{statistics.median(lims):.3f}" if lims else "-"
        n = len(_rows(rows, "fusion-train", ref, sc))
        out.append(f"| {label(sc)} | {n} | " + " | ".join(cells) + f" | {lim} |")
    out += [
        "",
        "### The recommended preset's intervals, summed over every axle-run",
        "",
        "Found; accepted; refused as longer than `max_interval_s`; refused by the endpoint "
        "guard; refused by the noise guard (`quantisation_sigmas`); accepted where the truth has no slip, slide or stiction (of them changing "
        "the distance by more than 0.25 m; the largest change, m).",
        "",
        f"| | {head} |",
        "|---|" + "---:|" * len(rates),
    ]
    fields = {
        "found": "intervals",
        "accepted": "accepted",
        "refused: too long": "too_long",
        "refused: endpoint guard": "endpoints",
        "refused: noise guard": "noise",
        "accepted without a true interval": "false_accepted",
        "of them > 0.25 m": "false_over_quarter_m",
    }
    for title, field in fields.items():
        cells = [
            str(sum(r[field] for r in _rows(rows, "recommended", rate, "all"))) for rate in rates
        ]
        out.append(f"| {title} | " + " | ".join(cells) + " |")
    cells = [
        f"{max(r['false_max_m'] for r in _rows(rows, 'recommended', rate, 'all')):.2f}"
        for rate in rates
    ]
    out.append("| largest of them, m | " + " | ".join(cells) + " |")
    out += [
        "",
        "### The observer's acceleration noise on the free-rolling axle, m/s^2",
        "",
        "Measured: the median over every run of the rolling deviation of acceleration "
        "(`window_s`) of the free-rolling axle while the train moves faster than 1 m/s "
        "(what the detector compares with `start_threshold_mps2` = 0.08 and "
        "`end_threshold_mps2` = 0.05). Model: the quantisation floor of the observer's "
        "acceleration at that rate (`quantisation_floor_mps2`, white quantisation).",
        "",
        f"| | {head} |",
        "|---|" + "---:|" * len(rates),
    ]
    measured = []
    model = []
    for rate in rates:
        sel = _rows(rows, "fusion-train", rate, "all")
        dev = [r["free_deviation_mps2"] for r in sel]
        flo = [r["floor_mps2"] for r in sel]
        measured.append(f"{_median(dev):.3f}")
        model.append(f"{_median(flo):.3f}")
    out.append("| measured deviation (median) | " + " | ".join(measured) + " |")
    out.append("| model quantisation floor | " + " | ".join(model) + " |")
    return out


def _compact(row: dict[str, Any]) -> dict[str, Any]:
    """A row for the JSON file: floats to 6 significant digits, nan as None."""
    out: dict[str, Any] = {}
    for k, v in row.items():
        if isinstance(v, float):
            v = None if math.isnan(v) else float(f"{v:.6g}")
        out[k] = v
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--rates", default="10,25,50,100,200,1000", help="Hz, comma-separated")
    p.add_argument("--quick", action="store_true", help="one htl run only")
    p.add_argument("--max-seeds", type=int, help="at most this many seeds per scenario")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed-offset", type=int, default=0, help="add K to every seed")
    p.add_argument(
        "--threshold-floor",
        type=float,
        metavar="K",
        help="experiment: the recommended preset's thresholds and endpoint tolerance raised\n"
        "to at least K times the observer's quantisation floor at the log's rate",
    )
    p.add_argument(
        "--quantisation-sigmas",
        type=float,
        metavar="Z",
        help="score the recommended preset with quantisation_sigmas = Z (in no preset)",
    )
    p.add_argument("--cache", help="keep the simulated runs in this folder and reuse them")
    p.add_argument("--out", help="also write the tables as Markdown (and the rows as .json)")
    args = p.parse_args()
    rates = tuple(sorted(float(x) for x in args.rates.split(",")))
    plan = QUICK if args.quick else RUNS
    if args.max_seeds:
        plan = {sc: seeds[: args.max_seeds] for sc, seeds in plan.items()}
    jobs = [
        (
            sc,
            seed + args.seed_offset,
            rates,
            args.cache,
            args.threshold_floor,
            args.quantisation_sigmas,
        )
        for sc, seeds in plan.items()
        for seed in seeds
    ]
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        for j, result in enumerate(pool.map(one_run, jobs), 1):
            rows.extend(result)
            tr = [r for r in result if r["method"] == "fusion-train"]
            print(
                f"[{j}/{len(jobs)}] {result[0]['scenario']} seed {result[0]['seed']}: sim "
                f"{result[0]['t_sim_s']:.0f} s, per-axle "
                f"{sum(r['t_axle_s'] for r in tr):.0f} s, fusion "
                f"{sum(r['t_fuse_s'] for r in tr):.0f} s",
                file=sys.stderr,
                flush=True,
            )
    elapsed = time.perf_counter() - t0
    lines = tables(rows, rates)
    command = "python benchmarks/rates.py" + (
        f" --seed-offset {args.seed_offset}" if args.seed_offset else ""
    )
    if args.max_seeds:
        command += f" --max-seeds {args.max_seeds}"
    if args.threshold_floor:
        command += f" --threshold-floor {args.threshold_floor:g}"
    if args.quantisation_sigmas:
        command += f" --quantisation-sigmas {args.quantisation_sigmas:g}"
    text = (
        f"`{command}`: {len(jobs)} runs ({', '.join(f'{k} x{len(v)}' for k, v in plan.items())}"
        f", seeds from {args.seed_offset + 1}), each logged at {', '.join(f'{r:g}' for r in rates)}"
        f" Hz; {elapsed:.0f} s.\n\n" + "\n".join(lines) + "\n"
    )
    print(text)
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
        Path(args.out).with_suffix(".json").write_text(
            json.dumps([_compact(r) for r in rows], separators=(",", ":")) + "\n"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
