"""Accuracy on logs of an independent generator: one a helper wrote from the README alone.

Neither of slipslide's own simulators (``slipslide.sim``, ``slipslide.railsim``) made these
logs, and nothing here imports them: a train speed profile (dwell, jerk-limited
acceleration, cruise, braking to a stop), piecewise-linear grades, 1-8 axles each with a
true circumference up to 0.3 % off the declared one, slips on driven axles under
traction, slides and locks under braking (each wheel its own), every wheel sliding
together in some brakings, dead sensors, wrapping counters, and an accelerometer with
gravity on the grade, a drifting bias, vibration and noise (sometimes with its sign
flipped). Written at stop 29 (2026-12-24) by a helper who read only the README; it found
the relock past ``max_coast_s`` that docs/fusion.md Step 2 rule 2b now bounds (see
docs/fusion-experiments.md, stop 29).

Each log is compensated as ``slipslide compensate`` does (the fusion, batch) and run row
by row through :class:`slipslide.TrainOdometer` (streamed), and scored against its truth:
max distance error, the best single raw axle's (declared circumferences), the share of
samples inside the bounds and the widest half-width. Writes docs/independent-logs.md and
its .json.

    python benchmarks/independent_logs.py [--jobs 2] [-o docs/independent-logs.md]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

G = 9.81
CLASSES = {
    # class: (service accel range, service brake range, cruise speed range, max accel, max decel)
    "freight": ((0.15, 0.40), (0.30, 0.90), (12.0, 25.0)),
    "passenger": ((0.50, 1.10), (0.60, 1.20), (22.0, 44.0)),
    "tram": ((0.80, 1.30), (0.90, 1.50), (9.0, 18.0)),
}


def speed_profile(rng, cls, duration, fs, start_moving=False):
    """Accelerate/cruise/brake/stop cycles with a jerk-limited acceleration.
    Returns t, v, a, phase (1 traction, 0 cruise/dwell, -1 braking)."""
    acc_r, brk_r, vc_r = CLASSES[cls]
    n = round(duration * fs) + 1
    dt = 1.0 / fs
    a_cmd = np.zeros(n)
    phase = np.zeros(n, dtype=np.int8)
    # Build a commanded acceleration on a coarse 10 Hz plan, then resample.
    plan_dt = 0.1
    m = int(duration / plan_dt) + 2
    cmd = np.zeros(m)
    ph = np.zeros(m, dtype=np.int8)
    v = 0.0
    i = 0
    state = "dwell"
    t_left = rng.uniform(3, 15)
    if start_moving:
        v = rng.uniform(*vc_r) * 0.8
        state = "cruise"
        t_left = rng.uniform(10, 60)
    v0 = v
    vc = rng.uniform(*vc_r)
    acc = rng.uniform(*acc_r)
    brk = rng.uniform(*brk_r)
    while i < m:
        if state == "dwell":
            cmd[i] = 0.0
            t_left -= plan_dt
            if t_left <= 0:
                state = "accel"
                vc = rng.uniform(*vc_r)
                acc = rng.uniform(*acc_r)
        elif state == "accel":
            # taper near the target speed
            cmd[i] = acc * min(1.0, max(0.0, (vc - v) / 2.0))
            ph[i] = 1
            if v >= vc - 0.05:
                state = "cruise"
                t_left = rng.uniform(15, 90)
        elif state == "cruise":
            cmd[i] = 0.0
            t_left -= plan_dt
            if t_left <= 0:
                state = "brake"
                brk = rng.uniform(*brk_r)
        elif state == "brake":
            cmd[i] = -brk * min(1.0, max(0.15, v / 2.0))
            ph[i] = -1
            if v <= 0.0:
                v = 0.0
                state = "dwell"
                t_left = rng.uniform(8, 45)
        v = max(0.0, v + cmd[i] * plan_dt)
        i += 1
    # resample commanded acceleration, then jerk-limit with a first-order lag (tau 0.8 s)
    t = np.arange(n) * dt
    idx = np.minimum((t / plan_dt).astype(int), m - 1)
    a_cmd = cmd[idx]
    phase = ph[idx]
    tau = 0.8
    alpha = dt / (tau + dt)
    a = np.empty(n)
    v_arr = np.empty(n)
    aa = 0.0
    vv = v0
    for k in range(n):
        aa += alpha * (a_cmd[k] - aa)
        if vv <= 0.0 and aa < 0:
            aa = 0.0 if a_cmd[k] <= 0 else aa
        a[k] = aa
        v_arr[k] = vv
        vv = max(0.0, vv + aa * dt)
    a = np.where((v_arr <= 0) & (a < 0), 0.0, a)
    return t, v_arr, a, phase


def grade_profile(rng, dist, max_grade):
    """Piecewise-linear grade (rad) along distance, changes every 300-1500 m."""
    L = dist[-1] + 2000
    xs = [0.0]
    while xs[-1] < L:
        xs.append(xs[-1] + rng.uniform(300, 1500))
    gs = rng.uniform(-max_grade, max_grade, len(xs))
    return np.arctan(np.interp(dist, xs, gs))


def bump(t, t0, dur, rise=0.3):
    """0..1 shape: quick rise (rise*dur), plateau, fall."""
    x = (t - t0) / dur
    out = np.zeros_like(t)
    m = (x >= 0) & (x <= 1)
    xr = x[m]
    r = rise
    y = np.where(xr < r, xr / r, np.where(xr > 1 - r, (1 - xr) / r, 1.0))
    out[m] = np.clip(y, 0, 1)
    return out


def spans(phase_mask, fs, min_len_s):
    """Contiguous True spans (start, end index) at least min_len_s long."""
    m = phase_mask.astype(np.int8)
    d = np.diff(np.concatenate([[0], m, [0]]))
    st = np.where(d == 1)[0]
    en = np.where(d == -1)[0]
    return [(s, e) for s, e in zip(st, en, strict=False) if (e - s) / fs >= min_len_s]


def make_log(
    outdir,
    seed,
    cls="freight",
    n_axles=4,
    n_powered=2,
    fs=100.0,
    duration=300.0,
    ppr=None,
    accel=True,
    accel_sign_flip=False,
    start_moving=False,
    slip_rate=1.0,
    slide_rate=1.0,
    all_slide=0,
    dead=0,
    dead_jump=False,
    max_grade=0.02,
    counter_bits=16,
    bias_drift=0.05,
    declare_vehicle=True,
):
    rng = np.random.default_rng(seed)
    os.makedirs(outdir, exist_ok=True)
    t, v, a, phase = speed_profile(rng, cls, duration, fs, start_moving)
    n = len(t)
    dt = 1.0 / fs
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    grade = grade_profile(rng, dist, max_grade)
    desc = [f"{cls} {n_axles}ax({n_powered}p) {fs:g}Hz {duration / 60:.0f}min"]

    axles = []
    powered_idx = (
        set(rng.choice(n_axles, n_powered, replace=False).tolist()) if n_powered else set()
    )
    for i in range(n_axles):
        c_decl = round(rng.uniform(2.6, 3.1), 4)
        err = rng.uniform(-0.003, 0.003)
        axles.append(
            {
                "name": f"ax{i + 1}",
                "c_decl": c_decl,
                "c_true": c_decl * (1 + err),
                "ppr": int(ppr if ppr else rng.choice([60, 90, 100, 128, 200])),
                "powered": i in powered_idx,
            }
        )

    wheel_v = []
    trac = spans(phase == 1, fs, 3.0)
    brake = spans(phase == -1, fs, 3.0)
    n_slip = n_slide = 0
    for ax in axles:
        w = v.copy()
        if ax["powered"]:
            # traction creep ~ 0.1-0.4 % under traction
            w = w * (1 + 0.003 * np.clip(a / 1.0, 0, 1))
            for s, e in trac:
                if rng.random() < 0.6 * slip_rate:
                    L = (e - s) / fs
                    dur = rng.uniform(0.5, min(10.0, max(0.6, L * 0.8)))
                    t0 = t[s] + rng.uniform(0, max(0.01, L - dur))
                    peak = rng.uniform(0.2, 3.0)
                    w = w + peak * bump(t, t0, dur, rise=rng.uniform(0.1, 0.4))
                    n_slip += 1
        for s, e in brake:
            if rng.random() < 0.35 * slide_rate:
                L = (e - s) / fs
                dur = rng.uniform(0.5, min(10.0, max(0.6, L * 0.8)))
                t0 = t[s] + rng.uniform(0, max(0.01, L - dur))
                depth = rng.uniform(0.2, 1.2)  # >1 means lock to 0 for part of it
                sh = bump(t, t0, dur, rise=rng.uniform(0.1, 0.4))
                w = w - np.minimum(depth * sh * np.maximum(v, 3.0), w)
                n_slide += 1
        wheel_v.append(np.maximum(w, 0.0))
    # every wheel slides together during some braking spans
    n_all = 0
    if all_slide and brake:
        picks = rng.choice(len(brake), min(all_slide, len(brake)), replace=False)
        for p in picks:
            s, e = brake[p]
            L = (e - s) / fs
            dur = rng.uniform(2.0, min(12.0, max(2.1, L * 0.8)))
            t0 = t[s] + rng.uniform(0, max(0.01, L - dur))
            for j in range(n_axles):
                depth = rng.uniform(0.1, 0.5)
                sh = bump(t, t0 + rng.uniform(0, 0.5), dur, rise=0.3)
                wheel_v[j] = np.maximum(wheel_v[j] - depth * sh * v, 0.0)
            n_all += 1

    cols = {}
    dead_desc = []
    dead_axes = rng.choice(n_axles, min(dead, n_axles), replace=False) if dead else []
    for j, ax in enumerate(axles):
        wd = np.concatenate([[0.0], np.cumsum(0.5 * (wheel_v[j][1:] + wheel_v[j][:-1]) * dt)])
        revs = wd / ax["c_true"]
        cnt = np.floor(revs * ax["ppr"] + rng.uniform(0, 1)).astype(np.int64)
        if j in dead_axes:
            dd = rng.uniform(10, 60)
            # die while moving
            moving = np.where(v > 3.0)[0]
            k0 = int(rng.choice(moving)) if len(moving) else n // 3
            k1 = min(n - 1, k0 + int(dd * fs))
            inc = np.diff(cnt)
            if dead_jump:
                cnt[k0:k1] = cnt[k0]
            else:
                inc[k0:k1] = 0
                cnt = np.concatenate([[cnt[0]], cnt[0] + np.cumsum(inc)])
            dead_desc.append(
                f"{ax['name']} dead {t[k0]:.0f}-{t[k1]:.0f}s{'(jump)' if dead_jump else ''}"
            )
        start_offset = int(rng.integers(0, 2**counter_bits))
        cols[ax["name"]] = (cnt - cnt[0] + start_offset) % (2**counter_bits)
        ax["counts_unwrapped"] = cnt - cnt[0]

    acc_col = None
    if accel:
        bias0 = rng.uniform(-0.1, 0.1)
        # slowly drifting bias: random walk low-passed
        steps = rng.normal(0, 1, n) * np.sqrt(dt)
        bias = bias0 + bias_drift * np.cumsum(steps) / np.sqrt(max(duration, 1)) * 3
        fvib = rng.uniform(2, 8)
        vib = 0.15 * np.sin(2 * np.pi * fvib * t + rng.uniform(0, 6)) * np.clip(v / 10, 0, 1.5)
        noise = rng.normal(0, 0.04, n)
        acc_col = a + G * np.sin(grade) + bias + vib + noise
        if accel_sign_flip:
            acc_col = -acc_col
        desc.append(f"acc(vib {fvib:.1f}Hz{', FLIPPED' if accel_sign_flip else ''})")
    desc.append(f"grade<={max_grade * 100:.1f}%")
    desc.append(f"slips={n_slip} slides={n_slide} allslide={n_all}")
    if start_moving:
        desc.append(f"start moving {v[0]:.1f}m/s")
    desc += dead_desc

    # write log
    names = [ax["name"] for ax in axles]
    header = ["time_s"] + names + (["accel_mps2"] if accel else [])
    mat = [np.round(t, 6)] + [cols[nm] for nm in names] + ([np.round(acc_col, 5)] if accel else [])
    with open(os.path.join(outdir, "log.csv"), "w") as f:
        f.write(",".join(header) + "\n")
        fmts = ["%.6f"] + ["%d"] * len(names) + (["%.5f"] if accel else [])
        np.savetxt(f, np.column_stack(mat), fmt=fmts, delimiter=",")
    with open(os.path.join(outdir, "truth.csv"), "w") as f:
        f.write("time_s,distance_m,speed_mps\n")
        np.savetxt(f, np.column_stack([t, dist, v]), fmt=["%.6f", "%.6f", "%.6f"], delimiter=",")
    with open(os.path.join(outdir, "axles.toml"), "w") as f:
        f.write(f"sample_rate_hz = {float(fs)}\n")
        for ax in axles:
            f.write(
                f"[axles.{ax['name']}]\ncircumference_m = {ax['c_decl']}\n"
                f"pulses_per_rev = {ax['ppr']}\ncounter_bits = {counter_bits}\n"
                f"powered = {'true' if ax['powered'] else 'false'}\n"
            )
        if declare_vehicle:
            f.write(f'[vehicle]\nclass = "{cls}"\n')
        if accel:
            f.write('[accelerometer]\ncolumn = "accel_mps2"\nsign = 1\n')
    raw = {ax["name"]: ax["counts_unwrapped"] * ax["c_decl"] / ax["ppr"] for ax in axles}
    floor = (
        min(abs(ax["c_decl"] / ax["c_true"] - 1) for ax in axles if not ax["powered"]) * dist[-1]
        if any(not ax["powered"] for ax in axles)
        else float("nan")
    )
    return "; ".join(desc), t, dist, raw, floor


def _log(
    seed: int, cls: str, n_axles: int, n_powered: int, fs: float, duration: float, **kw: Any
) -> tuple[int, dict[str, Any]]:
    """One log of :data:`S`: its seed and :func:`make_log`'s keywords."""
    return seed, {
        "cls": cls,
        "n_axles": n_axles,
        "n_powered": n_powered,
        "fs": fs,
        "duration": duration,
        **kw,
    }


#: The 32 logs: 24 planned, then 8 the helper added to isolate what it found.
S = [
    _log(101, "freight", 4, 2, 100, 600),
    _log(102, "passenger", 4, 4, 100, 600),
    _log(103, "tram", 2, 1, 50, 480),
    _log(104, "freight", 1, 1, 100, 300),
    _log(105, "freight", 1, 0, 20, 300, slide_rate=2),
    _log(106, "passenger", 8, 4, 200, 300, dead=1),
    _log(107, "tram", 4, 2, 10, 600, all_slide=3),
    _log(108, "freight", 4, 2, 10, 900, all_slide=3, accel=False),
    _log(109, "passenger", 3, 2, 1000, 180, slip_rate=2),
    _log(110, "freight", 2, 2, 100, 600, accel=False, slip_rate=1.5),
    _log(111, "passenger", 4, 2, 100, 600, accel_sign_flip=True),
    _log(112, "tram", 4, 4, 50, 600, start_moving=True),
    _log(113, "freight", 6, 3, 100, 720, dead=2, max_grade=0.03),
    _log(114, "passenger", 2, 1, 20, 600, all_slide=4, slide_rate=2),
    _log(115, "tram", 8, 6, 500, 180, slip_rate=2, slide_rate=2),
    _log(116, "freight", 4, 2, 100, 600, ppr=60, counter_bits=12),
    _log(117, "passenger", 4, 2, 100, 600, start_moving=True, accel=False),
    _log(118, "tram", 3, 3, 10, 480, all_slide=2, accel=False),
    _log(119, "freight", 3, 1, 50, 600, dead=1, dead_jump=True),
    _log(120, "passenger", 4, 2, 100, 600, bias_drift=0.3, max_grade=0.035),
    _log(121, "freight", 4, 2, 100, 600, declare_vehicle=False, all_slide=2),
    _log(122, "tram", 2, 2, 20, 600, slip_rate=2, slide_rate=2),
    _log(123, "passenger", 6, 6, 50, 900, all_slide=3),
    _log(124, "freight", 2, 1, 1000, 240, dead=1, slide_rate=2),
    # extra, to isolate findings
    _log(124, "freight", 2, 1, 100, 240, dead=1, slide_rate=2),
    _log(121, "freight", 4, 2, 100, 600, declare_vehicle=True, all_slide=2),
    _log(102, "passenger", 4, 4, 100, 600, accel=False),
    _log(125, "passenger", 4, 4, 100, 600, slide_rate=2),
    _log(126, "freight", 2, 1, 100, 480, dead=1),
    _log(127, "passenger", 4, 2, 10, 600, all_slide=2, accel_sign_flip=True),
    _log(124, "freight", 2, 1, 100, 240, dead=1, slide_rate=2, accel=False),
    _log(124, "freight", 2, 1, 100, 240, dead=1, slide_rate=2, slip_rate=0),
]


def score(i: int) -> dict[str, Any]:
    """Generate log ``i`` of :data:`S`, compensate it (batch and streamed) and score it."""
    import pyarrow.csv as pacsv

    from slipslide import TrainOdometer
    from slipslide.pipeline import compensate_log

    seed, kw = S[i]
    with tempfile.TemporaryDirectory() as tmp:
        desc, _t, dist, raw, _floor = make_log(tmp, seed, **kw)
        truth = dist - dist[0]
        res = compensate_log(Path(tmp) / "log.csv", Path(tmp) / "axles.toml")
        table = pacsv.read_csv(Path(tmp) / "log.csv")
        names = [c for c in table.column_names if c.startswith("ax")]
        counts = np.stack([table.column(c).to_numpy() for c in names], axis=1)
        acc = table.column("accel_mps2").to_numpy() if "accel_mps2" in table.column_names else None
        times = table.column("time_s").to_numpy()
        odo = TrainOdometer.from_axles_file(Path(tmp) / "axles.toml")
        stream = np.empty((3, times.size))
        for k in range(times.size):
            est = odo.update(counts[k], None if acc is None else float(acc[k]), float(times[k]))
            stream[:, k] = est.distance_m, est.distance_lo_m, est.distance_hi_m
    train = res.train
    assert train is not None
    out: dict[str, Any] = {"idx": i, "seed": seed, "desc": desc, "distance_m": float(truth[-1])}
    out["best_raw_m"] = float(min(np.max(np.abs(r - truth)) for r in raw.values()))
    out["batch_m"] = float(np.max(np.abs(train.distance_m - truth)))
    inside = (train.distance_lo_m - 1e-9 <= truth) & (truth <= train.distance_hi_m + 1e-9)
    out["batch_inside"] = float(inside.mean())
    out["batch_half_width_m"] = float(np.max(train.distance_hi_m - train.distance_lo_m) / 2)
    out["stream_m"] = float(np.max(np.abs(stream[0] - truth)))
    bounded = np.isfinite(stream[1])
    s_in = (stream[1] - 1e-9 <= truth) & (truth <= stream[2] + 1e-9)
    out["stream_inside"] = float(s_in[bounded].mean())
    out["stream_half_width_m"] = float(np.max((stream[2] - stream[1])[bounded]) / 2)
    out["warnings"] = [str(w).replace(f"{tmp}/", "") for w in res.warnings]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("-o", "--output", default=str(ROOT / "docs" / "independent-logs.md"))
    args = parser.parse_args()
    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(score, range(len(S))))
    lines = [
        "# Accuracy on logs of an independent generator",
        "",
        f"`python benchmarks/independent_logs.py` ({len(rows)} logs, "
        f"{time.perf_counter() - started:.0f} s): a generator a helper wrote from the README "
        "alone (the benchmark's docstring says what it models); one setting was chosen on it "
        "with two other families (`bias_track_s`, stop 30) and one rule found on it (Step 2 "
        "rule 2b, stop 29). "
        "Max distance errors in m; the best raw axle with its declared circumference; "
        "bounds: the share of samples whose truth is inside, the widest half-width in m.",
        "",
        "| log | scenario | km | best raw | batch | streamed | batch inside | streamed inside "
        "| half-width batch / streamed |",
        "|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['idx']} | {r['desc']} | {r['distance_m'] / 1000:.1f} | {r['best_raw_m']:.1f} "
            f"| {r['batch_m']:.1f} | {r['stream_m']:.1f} | {r['batch_inside']:.3f} "
            f"| {r['stream_inside']:.3f} | {r['batch_half_width_m']:.0f} / "
            f"{r['stream_half_width_m']:.0f} |"
        )
    worse = [r for r in rows if r["batch_m"] > max(2.0, 2.0 * r["best_raw_m"])]
    s_worse = [r for r in rows if r["stream_m"] > max(2.0, 2.0 * r["best_raw_m"])]
    lines += [
        "",
        f"- sum of max errors: batch {sum(r['batch_m'] for r in rows):.1f} m, streamed "
        f"{sum(r['stream_m'] for r in rows):.1f} m, the best raw axles "
        f"{sum(r['best_raw_m'] for r in rows):.1f} m",
        f"- bounds hold the truth on >= 99 % of the samples: batch on "
        f"{sum(r['batch_inside'] >= 0.99 for r in rows)} of {len(rows)} logs, streamed on "
        f"{sum(r['stream_inside'] >= 0.99 for r in rows)}",
        f"- over 2 m and twice the best raw axle: batch on {len(worse)} logs "
        f"({', '.join(str(r['idx']) for r in worse) or 'none'}), streamed on {len(s_worse)} "
        f"({', '.join(str(r['idx']) for r in s_worse) or 'none'}); where the reference axles' "
        "own circumference errors (up to 0.3 %) exceed a luckier raw axle's, no estimator "
        "without an absolute reference does better",
        "",
    ]
    Path(args.output).write_text("\n".join(lines) + "\n")
    Path(args.output).with_suffix(".json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
