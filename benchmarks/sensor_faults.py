"""Accuracy on logs whose axle sensors are faulty: a fifth generator, a helper's.

Neither of slipslide's own simulators (``slipslide.sim``, ``slipslide.railsim``) nor the
other generators' benchmarks made these logs, and nothing here imports them. Written by a
helper, at stop 33 (2026-12-25), from the README's formats alone; written before the rules
it led to were built. What it models:

* Truth: a 0.1 s control loop with a phase machine (dwell, accelerate, cruise with set
  speeds that change, optional coast, brake to a stop or to a lower speed) with class-
  dependent acceleration, braking, speeds and stop spacing, a jerk limit, grades piecewise
  linear in distance and running resistance; coasting follows gravity and resistance. The
  speed is piecewise linear between control ticks, integrated exactly on a grid of >= 100
  Hz (a multiple of the log rate) and sampled.
* Wheels: per-mass tractive effort F = a + g sin(grade) + R(v); driven wheels creep
  c F / a_ref (c 0.05-0.3 %) under traction and braking, free-rolling (braked) wheels under
  braking only; true circumferences 0-0.2 % off the declared ones; mild slips (driven axles,
  under traction, 2-6 s, 0.2-2 m/s, with an anti-slip oscillation) and slides (braked axles,
  under braking, 1.5-5 s, 0.2-2.5 m/s and < 50 % of the speed). Counters: floor(revolutions
  x ppr + phase) at the log samples, wrapping at 16 or 32 bits from a random start (half of
  the 32-bit ones wrap early).
* The sensor fault, on one axle of each log but the controls: spurious Poisson pulses
  (constant while moving, proportional to the speed, proportional to the traction while
  accelerating, or in bursts) or dropped pulses (above a sensor bandwidth, or a share at
  random). Groups: A a free-rolling axle counts spurious pulses (01-05 the only free-rolling
  one), B a free-rolling axle drops pulses, C a driven axle counts spurious pulses, D clean
  controls (the trains of logs 01, 03, 06, 11, 16 and 02 without the fault).
* Accelerometer (most logs): train acceleration + g sin(grade) + a bias of 0.02-0.1 m/s^2
  drifting slowly + white noise of 0.05-0.2 m/s^2.

The 24 logs (seeds 5001-5018, the controls their trains' seeds) are generated into a
temporary directory, compensated in process as ``slipslide compensate`` does
(:func:`slipslide.pipeline.compensate_log`, batch) and fed row by row to
:class:`slipslide.TrainOdometer` (streamed), then scored against the truth: max distance
error, the best single raw axle's (declared circumferences, chosen with hindsight), the
share of samples inside the bounds, the widest half-width over the ETCS allowance (5 m + 5 %
of the distance) and the axles the batch left out as faulty. Writes docs/sensor-faults.md
and its .json.

    python benchmarks/sensor_faults.py [--jobs 2] [--logs 1,5,7] [-o FILE.md]
"""

from __future__ import annotations

import argparse
import csv
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from fourth_generator import bounds_line, run_both, write_report

ROOT = Path(__file__).resolve().parents[1]

Rng = np.random.Generator

# ----------------------------------------------------------------------------- generator
# The helper's generator (gen.py), unchanged but for the output directory and its
# formatting: the same seeds, specs and physics (and its g), so the same logs.

G = 9.81

CLASSES: dict[str, dict[str, Any]] = {
    "freight": {
        "acc": (0.10, 0.40),
        "brk": (0.40, 0.90),
        "v": (12, 22),
        "cruise": (300, 900),
        "dwell": (30, 120),
        "grade": 0.010,
    },
    "passenger": {
        "acc": (0.40, 1.00),
        "brk": (0.70, 1.30),
        "v": (20, 34),
        "cruise": (120, 500),
        "dwell": (20, 60),
        "grade": 0.015,
    },
    "tram": {
        "acc": (0.70, 1.20),
        "brk": (0.90, 1.50),
        "v": (8, 17),
        "cruise": (20, 90),
        "dwell": (15, 40),
        "grade": 0.025,
    },
}

GROUPS = {
    "A": "free axle spurious",
    "B": "free axle drops",
    "C": "driven axle spurious",
    "D": "clean",
}


def grade_profile(rng: Rng, cls: str, length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Knots (m, 200-1500 m apart) and grades (fraction) of a piecewise-linear profile."""
    knots_l = [0.0]
    while knots_l[-1] < length_m + 5000:
        knots_l.append(knots_l[-1] + rng.uniform(200, 1500))
    knots = np.array(knots_l)
    gmax = CLASSES[cls]["grade"]
    vals = rng.uniform(-gmax, gmax, len(knots))
    vals[rng.random(len(knots)) < 0.3] = 0.0
    return knots, vals


def resistance(v: float) -> float:
    """Running resistance per mass, m/s^2."""
    return 0.008 + 0.00012 * v * v


def motion(rng: Rng, cls: str, duration_s: float) -> dict[str, Any]:
    """The 0.1 s control loop: times and speeds at the ticks, and per step the acceleration,
    the tractive effort per mass, the grade and the phase (0 dwell, 1 accelerate, 2 cruise,
    3 coast, 4 brake); with the drawn acceleration, braking and top speed."""
    p = CLASSES[cls]
    a_acc = rng.uniform(*p["acc"])
    b_brk = rng.uniform(*p["brk"])
    jerk = rng.uniform(0.4, 1.0)
    vmax = rng.uniform(*p["v"])
    gk, gv = grade_profile(rng, cls, vmax * duration_s)
    dt = 0.1
    n = round(duration_s / dt)
    v = np.zeros(n + 1)
    a = np.zeros(n)
    force = np.zeros(n)
    grade = np.zeros(n + 1)
    phase_arr = np.zeros(n, dtype=np.int8)
    s = 0.0
    vel = 0.0
    acmd = 0.0
    phase = 0
    t_left = rng.uniform(5, 20)
    v_target = vmax * rng.uniform(0.7, 1.0)
    v_brake_to = 0.0
    t_retarget = rng.uniform(60, 200)
    for k in range(n):
        gr = np.interp(s, gk, gv)
        grade[k] = gr
        sing = np.sin(np.arctan(gr))
        t_left -= dt
        if phase == 0:
            a_t = 0.0
            acmd = 0.0
            if t_left <= 0:
                phase = 1
                v_target = vmax * rng.uniform(0.6, 1.0)
        elif phase == 1:
            v1 = 0.45 * vmax
            a_t = a_acc * min(1.0, v1 / max(vel, 1e-3))
            if vel >= v_target - 0.3:
                phase = 2
                t_left = rng.uniform(*p["cruise"])
                t_retarget = rng.uniform(40, 200)
        elif phase == 2:
            t_retarget -= dt
            if t_retarget <= 0:
                v_target = float(np.clip(v_target + rng.uniform(-4, 4), 0.4 * vmax, vmax))
                t_retarget = rng.uniform(40, 200)
            a_t = float(np.clip(0.4 * (v_target - vel), -0.5 * b_brk, 0.6 * a_acc))
            if t_left <= 0:
                if rng.random() < 0.35 and cls != "tram":
                    phase = 3
                    t_left = rng.uniform(20, 70)
                else:
                    phase = 4
                    v_brake_to = 0.0 if rng.random() < 0.75 else vel * rng.uniform(0.3, 0.7)
        elif phase == 3:
            a_t = -G * sing - resistance(vel)
            if t_left <= 0 or vel < 2.0:
                phase = 4
                v_brake_to = 0.0 if rng.random() < 0.8 else vel * rng.uniform(0.3, 0.7)
        elif v_brake_to <= 0.0:
            a_t = -b_brk * min(1.0, max(vel, 0.0) / 1.5 + 0.15)
        else:
            a_t = -b_brk
            if vel <= v_brake_to:
                phase = 2
                v_target = vel
                t_left = rng.uniform(*p["cruise"]) * 0.5
                a_t = 0.0
        # jerk limit (coasting follows gravity directly)
        if phase == 3:
            acmd = a_t
        else:
            acmd += float(np.clip(a_t - acmd, -jerk * dt, jerk * dt))
        if phase == 0:
            acmd = 0.0
        vn = vel + acmd * dt
        if vn <= 0.0:
            if phase in (3, 4):
                acmd = -vel / dt
                vn = 0.0
                phase = 0
                t_left = rng.uniform(*p["dwell"])
            else:
                vn = 0.0
                acmd = -vel / dt
        if phase == 4 and v_brake_to <= 0.0 and vn < 0.05:
            acmd = -vel / dt
            vn = 0.0
            phase = 0
            t_left = rng.uniform(*p["dwell"])
        a[k] = acmd
        phase_arr[k] = phase
        force[k] = 0.0 if phase in (0, 3) else acmd + G * sing + resistance(vel)
        s += 0.5 * (vel + vn) * dt
        vel = vn
        v[k + 1] = vel
    grade[n] = np.interp(s, gk, gv)
    t = np.arange(n + 1) * dt
    return {
        "t": t,
        "v": v,
        "a": a,
        "F": force,
        "grade": grade,
        "phase": phase_arr,
        "a_acc": a_acc,
        "b_brk": b_brk,
        "vmax": vmax,
    }


def cumtrapz(y: np.ndarray, dt: float) -> np.ndarray:
    """Cumulative trapezoidal integral of ``y`` sampled every ``dt``, from 0."""
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * dt)
    return out


def bump(tt: np.ndarray, t0: float, dur: float, rng: Rng) -> np.ndarray:
    """Slip envelope (sin^2 over ``dur`` from ``t0``) with an anti-slip oscillation."""
    x = (tt - t0) / dur
    env = np.where((x > 0) & (x < 1), np.sin(np.pi * np.clip(x, 0, 1)) ** 2, 0.0)
    osc = 1.0 + 0.35 * np.sin(2 * np.pi * (tt - t0) / rng.uniform(0.8, 1.6))
    return env * osc


def build(spec: dict[str, Any]) -> dict[str, Any]:
    """Simulate log ``spec``: the log times, true distance and speed, the raw (wrapped)
    counts per axle, the accelerometer (or None), the slip/slide events and the fault's
    net pulses (and metres)."""
    rng = np.random.default_rng(spec["seed"])
    cls = spec["cls"]
    rate = spec["rate"]
    dur = spec["minutes"] * 60.0
    m = max(1, int(np.ceil(100.0 / rate)))
    frate = rate * m
    mo = motion(rng, cls, dur)
    nf = round(dur * frate) + 1
    tf = np.arange(nf) / frate
    v = np.interp(tf, mo["t"], mo["v"])
    idx = np.minimum((tf / 0.1).astype(np.int64), len(mo["a"]) - 1)
    a_true = mo["a"][idx]
    force = mo["F"][idx]
    phase = mo["phase"][idx]
    grade = np.interp(tf, mo["t"], mo["grade"])
    s = cumtrapz(v, 1.0 / frate)
    trac = np.clip(force / mo["a_acc"], 0, 1.0)
    brak = np.clip(-force / mo["b_brk"], 0, 1.0)
    names = spec["axles"]
    roles = spec["roles"]
    nax = len(names)
    ppr = spec["ppr"]
    circ_nom = spec["circ"]
    events: list[tuple[str, str, float, float]] = []
    wheel = {}
    # slip / slide event times (candidates shared by the axles)
    trac_idx = np.flatnonzero((trac > 0.4) & (v > 1.5) & (phase == 1))
    brak_idx = np.flatnonzero((brak > 0.4) & (v > 3.0) & (phase == 4))
    n_slip = int(rng.integers(2, 4 + spec["minutes"] // 4))
    n_slide = int(rng.integers(1, 3 + spec["minutes"] // 6))
    slip_ev = []
    for _ in range(n_slip):
        if len(trac_idx) == 0:
            break
        k = trac_idx[rng.integers(len(trac_idx))]
        drv = [i for i in range(nax) if roles[i] == "P"]
        who = list(rng.choice(drv, size=int(rng.integers(1, len(drv) + 1)), replace=False))
        slip_ev.append((tf[k], rng.uniform(2, 6), rng.uniform(0.2, 2.0), who))
    slide_ev = []
    for _ in range(n_slide):
        if len(brak_idx) == 0:
            break
        k = brak_idx[rng.integers(len(brak_idx))]
        cand = [i for i in range(nax) if roles[i] == "P" or rng.random() < 0.3]
        if not cand:
            cand = [0]
        who = list(rng.choice(cand, size=int(rng.integers(1, len(cand) + 1)), replace=False))
        slide_ev.append((tf[k], rng.uniform(1.5, 5), rng.uniform(0.2, 2.5), who))
    circ_err = rng.uniform(0, 0.002, nax) * rng.choice([-1, 1], nax)
    creep = rng.uniform(0.0005, 0.003, nax)
    counts = {}
    every = slice(0, nf, m)
    ns = len(tf[every])
    for i, nm in enumerate(names):
        cr = creep[i] * (trac - brak) if roles[i] == "P" else -creep[i] * 0.5 * brak
        w = v * (1.0 + cr)
        for t0, d, amp, who in slip_ev:
            if i in who:
                lo, hi = np.searchsorted(tf, [t0, t0 + d])
                w[lo:hi] += amp * rng.uniform(0.7, 1.0) * bump(tf[lo:hi], t0, d, rng)
                events.append((nm, "slip", round(t0, 3), round(t0 + d, 3)))
        for t0, d, amp, who in slide_ev:
            if i in who:
                lo, hi = np.searchsorted(tf, [t0, t0 + d])
                dv = amp * rng.uniform(0.7, 1.0) * bump(tf[lo:hi], t0, d, rng)
                w[lo:hi] -= np.minimum(dv, 0.5 * v[lo:hi])
                events.append((nm, "slide", round(t0, 3), round(t0 + d, 3)))
        w = np.maximum(w, 0.0)
        wd = cumtrapz(w, 1.0 / frate)
        revs = wd / (circ_nom[i] * (1.0 + circ_err[i]))
        pulses = np.floor(revs * ppr + rng.random()).astype(np.int64)[every]
        wheel[nm] = w[every]
        counts[nm] = pulses
    # the sensor fault
    t = tf[every]
    dts = 1.0 / rate
    fault = spec.get("fault")
    fault_pulses = 0
    if fault:
        nm = fault["axle"]
        c = counts[nm]
        n = np.diff(c)
        ws = wheel[nm]
        moving = ws[1:] > 0.1
        kind = fault["kind"]
        if kind in ("const", "speed", "traction", "burst"):
            if kind == "const":
                lam = np.full(ns - 1, fault["rate"])
            elif kind == "speed":
                lam = fault["rate"] * ws[1:]  # pulses per metre
            elif kind == "traction":
                tr_s = trac[every][1:]
                lam = fault["rate"] * np.clip(tr_s, 0, 1) * (phase[every][1:] == 1)
            else:
                per = fault["period"]
                ph = rng.uniform(0, per)
                lam = np.where(((t[1:] + ph) % per) < fault["burst_s"], fault["rate"], 0.0)
            lam = lam * moving
            n = n + rng.poisson(lam * dts)
        elif kind == "bandwidth":
            f = ws[1:] * ppr / circ_nom[names.index(nm)]
            keep = np.where(f > fault["bw"], fault["bw"] / np.maximum(f, 1e-9), 1.0)
            n = rng.binomial(n, keep)
        elif kind == "drop":
            n = rng.binomial(n, 1.0 - fault["p"])
        fault_pulses = int(n.sum() - np.diff(c).sum())
        counts[nm] = np.concatenate([[c[0]], c[0] + np.cumsum(n)])
    # accelerometer
    acc = None
    if spec["accel"]:
        b0 = rng.uniform(0.02, 0.1) * rng.choice([-1, 1])
        per = rng.uniform(600, 1800)
        drift = 0.015 * np.sin(2 * np.pi * t / per + rng.uniform(0, 6.3))
        rw = np.cumsum(rng.normal(0, 1, ns)) * np.sqrt(dts) * 2e-4
        noise = rng.normal(0, rng.uniform(0.05, 0.2), ns)
        acc = a_true[every] + G * np.sin(np.arctan(grade[every])) + b0 + drift + rw + noise
    # wrapping counters
    raw = {}
    for nm in names:
        bits = spec["bits"]
        mod = 1 << bits
        if bits == 32 and rng.random() < 0.5:
            off = mod - int(rng.integers(1000, 50000))  # wraps early
        else:
            off = int(rng.integers(0, mod))
        raw[nm] = (counts[nm] - counts[nm][0] + off) % mod
    fault_m = fault_pulses * (circ_nom[names.index(fault["axle"])] / ppr if fault else 0.0)
    return {
        "fault_pulses": fault_pulses,
        "fault_m": fault_m,
        "t": t,
        "truth_d": s[every],
        "truth_v": v[every],
        "raw": raw,
        "acc": acc,
        "events": events,
        "circ_err": circ_err,
        "creep": creep,
        "mo": mo,
    }


def write(spec: dict[str, Any], res: dict[str, Any], outdir: str | Path) -> None:
    """Write log.csv, axles.toml, truth.csv and events.csv of ``spec`` into ``outdir``."""
    d = str(outdir)
    os.makedirs(d, exist_ok=True)
    names = spec["axles"]
    cols = [res["t"]] + [res["raw"][n] for n in names]
    fmt = ["%.4f"] + ["%d"] * len(names)
    header = "time_s," + ",".join(names)
    if res["acc"] is not None:
        cols.append(res["acc"])
        fmt.append("%.4f")
        header += ",accel_mps2"
    arr = np.column_stack([c.astype(np.float64) for c in cols])
    np.savetxt(os.path.join(d, "log.csv"), arr, fmt=fmt, delimiter=",", header=header, comments="")
    with open(os.path.join(d, "axles.toml"), "w") as f:
        f.write(f'sample_rate_hz = {float(spec["rate"])}\n\n[vehicle]\nclass = "{spec["cls"]}"\n\n')
        if res["acc"] is not None:
            f.write('[accelerometer]\ncolumn = "accel_mps2"\n\n')
        for i, n in enumerate(names):
            f.write(
                f"[axles.{n}]\ncircumference_m = {spec['circ'][i]:.4f}\n"
                f"pulses_per_rev = {spec['ppr']}\ncounter_bits = {spec['bits']}\n"
                f"powered = {'true' if spec['roles'][i] == 'P' else 'false'}\n\n"
            )
    np.savetxt(
        os.path.join(d, "truth.csv"),
        np.column_stack([res["t"], res["truth_d"], res["truth_v"]]),
        fmt=["%.4f", "%.5f", "%.5f"],
        delimiter=",",
        header="time_s,distance_m,speed_mps",
        comments="",
    )
    with open(os.path.join(d, "events.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["axle", "kind", "start_s", "end_s"])
        w.writerows(res["events"])


def fault_text(fl: dict[str, Any] | None) -> str:
    """The manifest's description of a fault."""
    if not fl:
        return "none"
    k = fl["kind"]
    a = fl["axle"]
    if k == "const":
        return f"{a}: spurious Poisson {fl['rate']}/s while moving"
    if k == "speed":
        return f"{a}: spurious {fl['rate']}/m (rate prop. to speed)"
    if k == "traction":
        return f"{a}: spurious up to {fl['rate']}/s prop. to traction (accelerating only)"
    if k == "burst":
        return f"{a}: bursts {fl['rate']}/s for {fl['burst_s']} s every {fl['period']} s"
    if k == "bandwidth":
        return f"{a}: drops above {fl['bw']} Hz pulse rate (counts capped at bw)"
    if k == "drop":
        return f"{a}: drops {fl['p'] * 100:.0f}% of pulses at random"
    return str(k)


def circs(rng: Rng, cls: str, n: int) -> list[float]:
    """Declared circumferences of ``n`` axles (within 1 % of a class-dependent base)."""
    base = rng.uniform(2.05, 2.3) if cls == "tram" else rng.uniform(2.6, 3.0)
    return [round(base * (1 + rng.uniform(-0.01, 0.01)), 4) for _ in range(n)]


def specs() -> list[dict[str, Any]]:
    """The 24 logs' specs (ids "01"-"24")."""
    out: list[dict[str, Any]] = []

    def add(
        i: int,
        group: str,
        cls: str,
        rate: int,
        roles: str,
        minutes: int,
        ppr: int,
        bits: int,
        accel: bool,
        fault: dict[str, Any],
        desc: str,
    ) -> None:
        rr = np.random.default_rng(1000 + i)
        out.append(
            {
                "id": f"{i:02d}",
                "group": group,
                "cls": cls,
                "rate": rate,
                "roles": list(roles),
                "axles": [f"ax{k + 1}" for k in range(len(roles))],
                "minutes": minutes,
                "ppr": ppr,
                "bits": bits,
                "accel": accel,
                "fault": fault,
                "seed": 5000 + i,
                "circ": circs(rr, cls, len(roles)),
                "desc": desc,
            }
        )

    def spurious(axle: str, kind: str, rate: float, **kw: float) -> dict[str, Any]:
        return {"axle": axle, "kind": kind, "rate": rate, **kw}

    # A: a free-rolling axle counts spurious pulses (01-05: it is the only free-rolling one)
    add(1, "A", "passenger", 100, "PPPF", 12, 100, 16, True, spurious("ax4", "const", 10),
        "only free axle, constant EMI")  # fmt: skip
    add(2, "A", "freight", 10, "PF", 30, 60, 32, False, spurious("ax2", "speed", 0.8),
        "only free axle, speed-prop. spurious")  # fmt: skip
    add(3, "A", "tram", 50, "PFPP", 15, 120, 16, True, spurious("ax2", "traction", 40),
        "only free axle, traction-current EMI")  # fmt: skip
    add(4, "A", "passenger", 200, "PPF", 8, 200, 16, True,
        spurious("ax3", "burst", 60, burst_s=3, period=60), "only free axle, EMI bursts")  # fmt: skip
    add(5, "A", "freight", 20, "PPPPPF", 25, 80, 32, False, spurious("ax6", "const", 3),
        "only free axle, weak constant EMI")  # fmt: skip
    add(6, "A", "passenger", 50, "PPFF", 20, 100, 16, True, spurious("ax3", "const", 25),
        "2 free axles, strong constant EMI")  # fmt: skip
    add(7, "A", "tram", 20, "PFPFPFPF", 10, 60, 16, True, spurious("ax4", "speed", 2.0),
        "4 free axles, speed-prop. spurious")  # fmt: skip
    add(8, "A", "freight", 100, "PPFFF", 18, 150, 32, True, spurious("ax4", "traction", 20),
        "3 free axles, traction-current EMI")  # fmt: skip
    add(9, "A", "passenger", 10, "PFF", 40, 90, 16, False,
        spurious("ax2", "burst", 100, burst_s=4, period=60), "2 free axles, EMI bursts")  # fmt: skip
    add(10, "A", "tram", 200, "FPPF", 6, 180, 32, True, spurious("ax1", "const", 2),
        "2 free axles, weak constant EMI")  # fmt: skip
    # B: a free-rolling axle drops pulses
    add(11, "B", "passenger", 200, "PPFF", 10, 200, 16, True,
        {"axle": "ax3", "kind": "bandwidth", "bw": 1400}, "2 free axles, bandwidth 1.4 kHz")  # fmt: skip
    add(12, "B", "passenger", 100, "PPF", 15, 200, 16, False,
        {"axle": "ax3", "kind": "bandwidth", "bw": 1500}, "only free axle, bandwidth 1.5 kHz")  # fmt: skip
    add(13, "B", "freight", 20, "PPFF", 30, 120, 32, True,
        {"axle": "ax4", "kind": "drop", "p": 0.05}, "2 free axles, 5% random drops")  # fmt: skip
    add(14, "B", "tram", 50, "PFPF", 12, 100, 16, True,
        {"axle": "ax2", "kind": "drop", "p": 0.02}, "2 free axles, 2% random drops")  # fmt: skip
    add(15, "B", "freight", 10, "PF", 35, 70, 32, False,
        {"axle": "ax2", "kind": "drop", "p": 0.10}, "only free axle, 10% random drops")  # fmt: skip
    # C: a driven axle counts spurious pulses
    add(16, "C", "passenger", 50, "PPFF", 20, 100, 16, True, spurious("ax1", "const", 15),
        "driven axle, constant EMI")  # fmt: skip
    add(17, "C", "freight", 100, "PPF", 15, 150, 32, False, spurious("ax2", "traction", 30),
        "driven axle, traction-current EMI")  # fmt: skip
    add(18, "C", "tram", 20, "PF", 10, 60, 16, True, spurious("ax1", "speed", 1.0),
        "driven axle, speed-prop. spurious")  # fmt: skip
    # D: clean controls (the trains, seeds and circumferences of 01, 03, 06, 11, 16, 02)
    for i, src in zip(range(19, 25), [1, 3, 6, 11, 16, 2], strict=True):
        out.append(
            out[src - 1]
            | {
                "id": f"{i:02d}",
                "group": "D",
                "fault": None,
                "desc": f"clean control: train of log {src:02d}",
            }
        )
    return out


SPECS = specs()


# ----------------------------------------------------------------------------- scoring
def spec_of(lid: int) -> dict[str, Any]:
    """Log ``lid``'s spec (1-24)."""
    if not 1 <= lid <= len(SPECS):
        raise ValueError(f"no log {lid}: 1-{len(SPECS)}")
    return SPECS[lid - 1]


def make_log(lid: int, outdir: str | Path) -> dict[str, Any]:
    """Generate log ``lid`` into ``outdir`` (log.csv, axles.toml, truth.csv, events.csv);
    returns what :func:`build` does."""
    spec = spec_of(lid)
    res = build(spec)
    write(spec, res, outdir)
    return res


def score(lid: int) -> dict[str, Any]:
    """Generate log ``lid``, compensate it (batch and streamed) and score it (as
    ``benchmarks/fourth_generator.py`` does, :func:`fourth_generator.run_both`)."""
    spec = spec_of(lid)
    with tempfile.TemporaryDirectory() as tmp:
        gen = make_log(lid, Path(tmp))
        scored = run_both(Path(tmp))
    train = scored["res"].train
    fault = spec["fault"]
    out: dict[str, Any] = {
        "id": lid,
        "seed": spec["seed"],
        "group": spec["group"],
        "desc": spec["desc"],
        "class": spec["cls"],
        "rate_hz": spec["rate"],
        "minutes": spec["minutes"],
        "axles": "".join(spec["roles"]),
        "accel": bool(spec["accel"]),
        "fault": fault_text(fault),
        "fault_axle": fault["axle"] if fault else None,
        "fault_pulses": gen["fault_pulses"],
        "fault_m": float(gen["fault_m"]),
        "slip_slide_events": len(gen["events"]),
        "distance_m": float(scored["truth"][-1]),
        "best_raw_m": scored["best_raw_m"],
        "best_raw_axle": scored["best_raw_axle"],
        "raw_m": scored["raw_m"],
        "batch_faulty": [str(a) for a in train.faulty],
        "batch_dead": [str(a) for a in train.dead],
    }
    out |= {k: v for k, v in scored.items() if k.startswith(("batch_", "stream_"))}
    return out


def left_out(r: dict[str, Any]) -> str:
    """The axles the batch left out: faulty ones, and dead ones marked so."""
    names = r["batch_faulty"] + [f"{a} (dead)" for a in r["batch_dead"]]
    return " ".join(names) or "-"


def table(rows: list[dict[str, Any]]) -> tuple[list[str], dict[str, Any]]:
    """The markdown table of ``rows`` with its sum rows (per group and in all), and the
    summary."""
    lines = [
        "| id | group | description | rate Hz | axles (P driven, F free-rolling) | accel | km "
        "| batch max m | streamed max m | best raw max m (axle) | bounds batch / streamed "
        "| widest half-width / ETCS batch / streamed | left out as faulty (batch) "
        "| warnings batch / streamed |",
        "|---|---|---|---:|---|---|---:|---:|---:|---:|---|---|---|---|",
    ]
    for r in rows:
        roles = " ".join(f"ax{k + 1}:{c}" for k, c in enumerate(r["axles"]))
        lines.append(
            f"| {r['id']:02d} | {r['group']} | {r['desc']}; {r['fault']} | {r['rate_hz']} "
            f"| {roles} | {'yes' if r['accel'] else 'no'} | {r['distance_m'] / 1000:.1f} "
            f"| {r['batch_m']:.2f} | {r['stream_m']:.2f} "
            f"| {r['best_raw_m']:.2f} ({r['best_raw_axle']}) "
            f"| {100 * r['batch_inside']:.1f} % / {100 * r['stream_inside']:.1f} % "
            f"| {r['batch_half_width_etcs']:.2f} / {r['stream_half_width_etcs']:.2f} "
            f"| {left_out(r)} | {len(r['batch_warnings'])} / {len(r['stream_warnings'])} |"
        )

    def sums(sel: list[dict[str, Any]]) -> dict[str, Any]:
        return {
            "logs": len(sel),
            "batch_m": sum(r["batch_m"] for r in sel),
            "stream_m": sum(r["stream_m"] for r in sel),
            "best_raw_m": sum(r["best_raw_m"] for r in sel),
            "batch_bounds_99": [r["id"] for r in sel if r["batch_inside"] >= 0.99],
            "stream_bounds_99": [r["id"] for r in sel if r["stream_inside"] >= 0.99],
            "faulty_left_out": [r["id"] for r in sel if r["batch_faulty"]],
            "fault_axle_left_out": [
                r["id"] for r in sel if r["fault_axle"] and r["fault_axle"] in r["batch_faulty"]
            ],
            "batch_warnings": sum(len(r["batch_warnings"]) for r in sel),
            "stream_warnings": sum(len(r["stream_warnings"]) for r in sel),
        }

    groups = sorted({r["group"] for r in rows})
    summary: dict[str, Any] = {
        "groups": {g: sums([r for r in rows if r["group"] == g]) for g in groups},
        "all": sums(rows),
    }
    for name, s in [*summary["groups"].items(), ("all", summary["all"])]:
        label = f"{name} {GROUPS[name]}" if name in GROUPS else name
        n = s["logs"]
        lines.append(
            f"| **sum** | {label} | {n} log{'s' * (n != 1)} | | | | "
            f"| **{s['batch_m']:.1f}** | **{s['stream_m']:.1f}** | **{s['best_raw_m']:.1f}** "
            f"| bounds >= 99 %: {len(s['batch_bounds_99'])} / {len(s['stream_bounds_99'])} "
            f"of {n} | | {len(s['faulty_left_out'])} log{'s' * (len(s['faulty_left_out']) != 1)} "
            f"| {s['batch_warnings']} / {s['stream_warnings']} |"
        )

    n = len(rows)
    a = summary["all"]
    faulty = [r for r in rows if r["fault_axle"]]
    lines += [
        "",
        "- sums of the max errors per group: "
        + "; ".join(
            f"{g} ({GROUPS.get(g, g)}) batch {s['batch_m']:.1f} m, streamed {s['stream_m']:.1f} "
            f"m, best raw {s['best_raw_m']:.1f} m"
            for g, s in summary["groups"].items()
        )
        + f"; all batch {a['batch_m']:.1f} m, streamed {a['stream_m']:.1f} m, best raw "
        f"{a['best_raw_m']:.1f} m",
        bounds_line(rows),
        f"- the batch left the faulty axle out on {len(a['fault_axle_left_out'])} of the "
        f"{len(faulty)} logs with a fault, and left an axle out on "
        f"{sum(1 for r in rows if not r['fault_axle'] and r['batch_faulty'])} of the "
        f"{n - len(faulty)} clean controls",
    ]
    return lines, summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("-o", "--output", default=str(ROOT / "docs" / "sensor-faults.md"))
    parser.add_argument("--logs", default=None, help=f"comma-separated ids (1-{len(SPECS)})")
    args = parser.parse_args()
    if args.logs:
        lids = [int(x) for x in args.logs.split(",") if x.strip()]
    else:
        lids = list(range(1, len(SPECS) + 1))
    for lid in lids:
        spec_of(lid)  # an unknown id fails here, before the pool starts

    def size(lid: int) -> float:
        sp = spec_of(lid)
        return float(sp["rate"] * sp["minutes"] * len(sp["axles"]))

    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        order = sorted(lids, key=lambda i: -size(i))  # longest first keeps the workers busy
        by_id = dict(zip(order, pool.map(score, order), strict=True))
    elapsed = time.perf_counter() - started
    rows = [by_id[i] for i in lids]
    tab, summary = table(rows)
    lines = [
        "# Accuracy on logs with faulty axle sensors (a fifth generator)",
        "",
        f"`python benchmarks/sensor_faults.py` ({len(lids)} logs, {elapsed:.0f} s with "
        f"{args.jobs} jobs): a generator a helper wrote at stop 33 (2026-12-25) from the "
        "README's formats alone, before the rules it led to were built (the benchmark's "
        "docstring says what it models). One axle of each log but the clean controls has a "
        "faulty sensor: group A a free-rolling axle counts spurious pulses, B a free-rolling "
        "axle drops pulses, C a driven axle counts spurious pulses, D clean controls (the "
        "trains of 01, 03, 06, 11, 16 and 02 without the fault). Each log is compensated in "
        "process (batch, the default fusion) and streamed row by row through "
        "`TrainOdometer`. Max distance errors in m; best raw: the raw axle (declared "
        "circumference) with the smallest max error, chosen with hindsight; bounds: the "
        "share of samples whose truth is inside (streamed: unbounded samples count as "
        "inside); widest half-width / ETCS: the max over the samples of (hi - lo)/2 / (5 m + "
        "5 % of the distance); left out as faulty: `FusionResult.faulty` (and `dead`); "
        "warnings: the batch's and the streaming unit's.",
        "",
        "## Logs" if len(rows) < len(SPECS) else f"## The {len(SPECS)} logs",
        "",
        *tab,
        "",
    ]
    write_report(
        Path(args.output),
        lines,
        {"elapsed_s": elapsed, "jobs": args.jobs, "summary": summary, "rows": rows},
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
