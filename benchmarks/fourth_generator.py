"""Accuracy on logs of a fourth generator (the third independent one), a helper's.

Neither of slipslide's own simulators (``slipslide.sim``, ``slipslide.railsim``) nor the
second generator (``benchmarks/independent_logs.py``) made these logs, and nothing here
imports them. Written at stop 31 (2026-12-24) by a helper who read only the README's file
formats; nothing in slipslide was tuned on it before it was written. What it models:

* Truth: a driver/ATO state machine (accelerate, cruise with a wandering set speed, coast,
  brake to a speed or to a stop, dwell, reverse) gives a jerk-limited tractive or brake
  acceleration clipped to the class limits of ``[vehicle]`` (one log with explicit limits);
  gravity on the grade and running resistance come on top, integrated at >= 200 Hz (a
  multiple of the log rate) and sampled. Grades piecewise constant with linear vertical
  curves: long 1-2 % for freight, short +-4 % for metro and tram, +-0.6 % mild, 1.5-2 %
  descents.
* Wheels: creep of driven wheels under traction (0.15-0.4 %) and of braked wheels under
  braking; true circumferences up to 0.3 % off the declared ones; 60-200 ppr, 16-bit (one
  log 12-bit) wrapping counters with a random phase and start. Phenomena: WSP cycling of
  the braked wheels (own phase or one controller for all), traction hunting (own phase or in
  phase), a sustained 3 % macro-slip, driven wheels sliding under an electric brake on a
  descent, counter freezes (pulses lost, a latched value that jumps, a sensor dead from
  mid-log), pulses dropped above a sensor bandwidth, spurious pulses (always, while moving,
  under traction), a flat spot, direction reversals in shunting.
* Accelerometer: scale factor, mount bias, thermal drift, noise, speed-dependent vibration
  and rail joints, optional 0.1 s delay, clipping, one mounted backwards (``sign = -1``
  declared), averaged over each sample period.

The 32 logs (seeds 1001-1032) and, with ``--variants``, 16 variants (ids 101-116, each with
its base log's seed and one change) are generated into a temporary directory, compensated in
process as ``slipslide compensate`` does (:func:`slipslide.pipeline.compensate_log`, batch)
and fed row by row to :class:`slipslide.TrainOdometer` (streamed), then scored against the
truth: max distance error, the best single raw axle's (declared circumferences, chosen with
hindsight), the "floor" (the mean circumference error of the clean free-rolling axles, else
of all clean axles, times the distance: what a fusion trusting them perfectly is still off),
the share of samples inside the bounds and the widest half-width over the ETCS allowance
(5 m + 5 % of the distance). Writes docs/fourth-generator.md and its .json.

    python benchmarks/fourth_generator.py [--jobs 2] [--logs 1,5,7] [--variants] [-o FILE.md]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
import tomllib
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

ROOT = Path(__file__).resolve().parents[1]

G = 9.80665

Rng = np.random.Generator
Leg = tuple[Any, ...]  # ("acc", a, v_to), ("cruise", T), ("brake", d, v_to[, wsp]), ...

# ----------------------------------------------------------------------------- generator
# The helper's generator (gen.py), unchanged but for the output directory and its
# formatting: the same seeds, specs and physics, so the same logs.


CLASS = {  # (max accel, max decel) as the README's classes; service values used below
    "freight": (0.5, 1.2),
    "passenger": (1.5, 3.0),
    "tram": (1.6, 3.2),
}


# ----------------------------------------------------------------------------- track
def grade_profile(rng: Rng, length_m: float, kind: str) -> Callable[[Any], Any]:
    """Piecewise-constant grades (fraction) with linear vertical-curve transitions.
    Returns a function s -> grade."""
    pts_s, pts_g = [0.0], [0.0]
    s = 0.0
    while s < length_m + 5000:
        if kind == "long":
            seg = rng.uniform(3000, 9000)
            g = rng.choice([-1, 1]) * rng.uniform(0.010, 0.020)
            if rng.random() < 0.25:
                g = rng.uniform(-0.003, 0.003)
        elif kind == "steep":
            seg = rng.uniform(200, 800)
            g = rng.uniform(-0.04, 0.04)
        elif kind == "mild":
            seg = rng.uniform(500, 2500)
            g = rng.uniform(-0.006, 0.006)
        elif kind == "down2":
            seg = rng.uniform(4000, 8000)
            g = -rng.uniform(0.015, 0.02) if len(pts_s) % 4 != 1 else rng.uniform(0.0, 0.005)
        else:
            seg, g = 1e9, 0.0
        trans = min(400.0, seg / 3)
        pts_s += [s + trans, s + seg]
        pts_g += [g, g]
        s += seg
    xs = np.array(pts_s)
    gs = np.array(pts_g)
    return lambda x: np.interp(x, xs, gs)


# ----------------------------------------------------------------------------- driver
def simulate_profile(
    rng: Rng,
    fi: float,
    legs: list[Leg],
    amax: float,
    dmax: float,
    jerk: float,
    grade_fn: Callable[[Any], Any],
    v0: float = 0.0,
    res: tuple[float, float] = (0.008, 2e-5),
    t_max: float | None = None,
    wsp_decel: float | None = None,
) -> list[np.ndarray]:
    """Return t, v (>=0), a, s, mode (int codes), leg index, direction, a_tract."""
    dt = 1.0 / fi
    v = v0
    a = 0.0
    at = 0.0  # tractive/brake part (jerk limited)
    s = 0.0
    direction = 1
    T, V, A, S, M, L, D, AT = ([] for _ in range(8))
    t = 0.0
    MODES = {"acc": 1, "cruise": 2, "brake": 3, "dwell": 4, "coast": 5}
    for li, leg in enumerate(legs):
        kind = leg[0]
        if kind == "rev":
            direction = -direction
            continue
        t_leg = 0.0
        v_set = v
        wander = 0.0
        while True:
            gr = float(grade_fn(s))
            a_grav = -G * np.sin(np.arctan(gr)) * direction  # grade defined for +direction
            a_res = -(res[0] + res[1] * v * v) if v > 0.01 else 0.0
            done = False
            if kind == "dwell":
                v, a, at = 0.0, 0.0, 0.0
                if t_leg >= leg[1]:
                    done = True
            else:
                if kind == "acc":
                    a_des, v_to = leg[1], leg[2]
                    a_cmd = min(a_des, 0.6 * (v_to - v) + 0.02)
                    tr = a_cmd - a_grav - a_res
                    if v >= v_to - 0.03 and abs(a) < 0.05:
                        done = True
                elif kind == "cruise":
                    wander += (-wander / 30.0) * dt + 0.05 * np.sqrt(dt) * rng.standard_normal()
                    tr = 0.3 * (v_set + wander - v) - a_grav - a_res
                    if t_leg >= leg[1]:
                        done = True
                elif kind == "coast":
                    tr = 0.0
                    if t_leg >= leg[1]:
                        done = True
                elif kind == "brake":
                    d, v_to = leg[1], leg[2]
                    if wsp_decel is not None and len(leg) > 3 and leg[3]:
                        d = min(d, wsp_decel)
                    if v_to <= 0:
                        a_cmd = -min(d, 0.45 * v + 0.06)
                    else:
                        a_cmd = -min(d, 0.6 * (v - v_to) + 0.02)
                    tr = a_cmd - a_grav - a_res
                    if v_to > 0 and v <= v_to + 0.03:
                        done = True
                tr = float(np.clip(tr, -dmax, amax))
                at += float(np.clip(tr - at, -jerk * dt, jerk * dt))
                a = at + a_grav + a_res
                if kind == "coast":
                    a = a_grav + a_res
                    at = 0.0
                v_new = v + a * dt
                if v_new <= 0.0:
                    v_new = 0.0
                    a = -v / dt if v > 0 else 0.0
                    if kind == "brake":
                        at = 0.0
                        if leg[2] <= 0:
                            done = True
                    elif kind == "coast":
                        at = 0.0
                    # acc/cruise: the brakes hold the train while the traction builds up
                s += 0.5 * (v + v_new) * dt
                v = v_new
            T.append(t)
            V.append(v)
            A.append(a)
            S.append(s)
            M.append(MODES[kind])
            L.append(li)
            D.append(direction)
            AT.append(at)
            t += dt
            t_leg += dt
            if done or (t_max is not None and t >= t_max):
                break
        if t_max is not None and t >= t_max:
            break
    out = [np.array(x) for x in (T, V, A, S, M, L, D, AT)]
    return out


# ----------------------------------------------------------------------------- legs
def legs_mainline(
    rng: Rng,
    vmax: float,
    amax_s: float,
    dmax_s: float,
    total_s: float,
    stops_every: tuple[float, float] = (300, 900),
    dwell: tuple[float, float] = (30, 90),
    wsp_brakes: tuple[Any, ...] = (),
    hunting_starts: tuple[Any, ...] = (),
) -> list[Leg]:
    legs: list[Leg] = []
    t = 0.0
    while t < total_s:
        legs.append(("acc", amax_s * rng.uniform(0.7, 1.0), vmax * rng.uniform(0.8, 1.0)))
        legs.append(("cruise", rng.uniform(*stops_every) * 0.6))
        if rng.random() < 0.5:
            legs.append(("brake", dmax_s * 0.5, vmax * rng.uniform(0.4, 0.7)))
            legs.append(("cruise", rng.uniform(30, 200)))
            legs.append(("acc", amax_s * 0.8, vmax * rng.uniform(0.8, 1.0)))
            legs.append(("cruise", rng.uniform(30, 200)))
        legs.append(("coast", rng.uniform(10, 60)))
        legs.append(("brake", dmax_s * rng.uniform(0.7, 1.0), 0.0, True))
        legs.append(("dwell", rng.uniform(*dwell)))
        t += stops_every[1]
    return legs


def legs_metro(
    rng: Rng,
    vmax: float,
    a_s: float,
    d_s: float,
    total_s: float,
    period: tuple[float, float] = (60, 90),
) -> list[Leg]:
    legs: list[Leg] = []
    t = 0.0
    while t < total_s:
        per = rng.uniform(*period)
        dwell = rng.uniform(18, 28)
        run = per - dwell
        v = vmax * rng.uniform(0.75, 1.0)
        t_acc = v / a_s + 2
        t_brk = v / d_s + 4
        cru = max(2.0, run - t_acc - t_brk)
        legs += [("acc", a_s, v), ("cruise", cru), ("brake", d_s, 0.0, True), ("dwell", dwell)]
        t += per
    return legs


def legs_shunt(rng: Rng, total_s: float, reversals: bool = False) -> list[Leg]:
    legs: list[Leg] = []
    t = 0.0
    while t < total_s:
        v = rng.uniform(0.5, 3.0)
        legs += [
            ("acc", rng.uniform(0.15, 0.35), v),
            ("cruise", rng.uniform(3, 40)),
            ("brake", rng.uniform(0.2, 0.5), 0.0, True),
            ("dwell", rng.uniform(3, 45)),
        ]
        if reversals and rng.random() < 0.4:
            legs.append(("rev",))
        t += 60
    return legs


# ----------------------------------------------------------------------------- spans
def spans_of(
    mode: np.ndarray, legi: np.ndarray, code: int, fi: float, min_len_s: float
) -> list[tuple[int, int]]:
    """Contiguous spans (i0, i1) of a mode, each leg separately, longer than min_len_s."""
    out: list[tuple[int, int]] = []
    m = mode == code
    idx = np.flatnonzero(m)
    if idx.size == 0:
        return out
    breaks = np.flatnonzero((np.diff(idx) > 1) | (np.diff(legi[idx]) != 0))
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    for a, b in zip(starts, ends, strict=True):
        if (b - a) / fi >= min_len_s:
            out.append((int(a), int(b)))
    return out


def envelope(n: int, fi: float, ramp_s: float = 0.7) -> np.ndarray:
    e = np.ones(n)
    r = max(1, min(n // 2, int(ramp_s * fi)))
    e[:r] = np.linspace(0, 1, r)
    e[-r:] = np.linspace(1, 0, r)
    return e


def wsp_waveform(rng: Rng, n: int, fi: float, freq: float, depth: float) -> np.ndarray:
    """Slip ratio of one WSP cycling wheel: fast drop, recovery, adhered part; each cycle
    with its own depth/period jitter.  Values 0..depth."""
    out = np.zeros(n)
    k = int(rng.uniform(0, 1.0 / freq) * fi)  # own phase
    while k < n:
        per = int(fi / (freq * rng.uniform(0.8, 1.25)))
        dep = depth * rng.uniform(0.6, 1.3)
        a = max(1, int(0.40 * per))
        b = max(1, int(0.30 * per))
        seg = np.r_[
            np.linspace(0, dep, a, endpoint=False),
            np.linspace(dep, 0, b, endpoint=False),
            np.zeros(max(0, per - a - b)),
        ]
        m = min(len(seg), n - k)
        out[k : k + m] = seg[:m]
        k += per
    return out


# ----------------------------------------------------------------------------- log
def make_log(
    spec: dict[str, Any], lid: int, outdir: str | Path, seed_id: int | None = None
) -> dict[str, Any]:
    """Write log ``lid`` of ``spec`` (seed 1000 + ``seed_id`` or ``lid``) into ``outdir``:
    log.csv, axles.toml and truth.csv; returns its description, axles and events."""
    rng = np.random.default_rng(1000 + (lid if seed_id is None else seed_id))
    fs = spec["rate"]
    fi = fs * int(np.ceil(200 / fs))
    dec = fi // fs
    vclass = spec["class"]
    amax_c, dmax_c = CLASS[vclass]
    amax = spec.get("amax", amax_c)
    dmax = spec.get("dmax", dmax_c)
    total = spec["minutes"] * 60.0
    kind = spec["profile"]
    vmax = spec.get("vmax", {"freight": 25.0, "passenger": 40.0, "tram": 16.0}[vclass])
    grade_fn = grade_profile(rng, 80000, spec.get("grades", "mild"))
    jerk = {"freight": 0.3, "passenger": 0.8, "tram": 1.2}[vclass]
    if kind == "mainline":
        legs = legs_mainline(
            rng,
            vmax,
            spec.get("a_s", 0.8 * amax),
            spec.get("d_s", 0.7 * dmax),
            total,
            stops_every=spec.get("stops_every", (300, 900)),
        )
    elif kind == "longhaul":
        legs = [("acc", 0.3, vmax), ("cruise", total)]
    elif kind == "metro":
        legs = legs_metro(rng, vmax, spec.get("a_s", 1.0), spec.get("d_s", 1.0), total)
    elif kind == "shunt":
        legs = legs_shunt(rng, total, reversals=spec.get("reversals", False))
    elif kind == "custom":
        legs = spec["legs"](rng, total)
    else:
        raise ValueError(kind)
    v0 = spec.get("v0", 0.0)
    t, v, a, s, mode, legi, direc, at = simulate_profile(
        rng,
        fi,
        legs,
        amax,
        dmax,
        jerk,
        grade_fn,
        v0=v0,
        t_max=total,
        wsp_decel=spec.get("wsp_decel"),
    )
    n = len(t)
    grade = grade_fn(s)

    # ---------------------------------------------------------------- axles
    axles = spec["axles"]  # list of dicts: powered, braked, faults
    ppr_all = spec.get("ppr", int(rng.choice([60, 90, 100, 120, 200])))
    Cdecl_base = {"freight": 2.9845, "passenger": 2.8274, "tram": 2.0420}[vclass]
    meta_axles = []
    wheel_v = []
    events = []
    at_pos = np.clip(at, 0, None)
    at_neg = np.clip(-at, 0, None)
    for i, ax in enumerate(axles):
        powered = ax.get("powered", False)
        braked = ax.get("braked", True)
        cr = 0.0
        if powered:
            cr = cr + rng.uniform(0.0015, 0.004) * at_pos / amax
            if spec.get("regen_driven", True):
                cr = cr - rng.uniform(0.0005, 0.0015) * at_neg / dmax
        if braked:
            cr = cr - rng.uniform(0.0005, 0.002) * at_neg / dmax
        vw = v * (1.0 + cr)
        wheel_v.append(vw)
        meta_axles.append(
            {"name": ax.get("name", f"ax{i + 1}"), "powered": powered, "braked": braked}
        )

    # ---------------------------------------------------------------- phenomena on speeds
    ph = spec.get("ph", {})
    brake_spans = spans_of(mode, legi, 3, fi, 6.0)
    acc_spans = spans_of(mode, legi, 1, fi, 10.0)
    if "wsp" in ph:
        p = ph["wsp"]
        # choose braking spans at speed
        cands = [sp for sp in brake_spans if v[sp[0]] > 6]
        rng.shuffle(cands)
        for sp in cands[: p.get("count", 2)]:
            dur = rng.uniform(*p.get("dur", (5, 40)))
            i0 = sp[0] + int(1.0 * fi)
            i1 = min(sp[1], i0 + int(dur * fi))
            # stop WSP when speed < 1.5 m/s
            low = np.flatnonzero(v[i0:i1] < 1.5)
            if low.size:
                i1 = i0 + int(low[0])
            if i1 - i0 < 2 * fi:
                continue
            freq = rng.uniform(*p.get("freq", (0.5, 3.0)))
            depth = rng.uniform(*p.get("depth", (0.05, 0.30)))
            common = None
            if p.get("in_phase"):
                common = wsp_waveform(rng, i1 - i0, fi, freq, depth)
            env = envelope(i1 - i0, fi, 0.3)
            for j in range(len(axles)):
                if not meta_axles[j]["braked"]:
                    continue
                if p.get("only_driven") and not meta_axles[j]["powered"]:
                    continue
                w = common if common is not None else wsp_waveform(rng, i1 - i0, fi, freq, depth)
                wheel_v[j][i0:i1] = wheel_v[j][i0:i1] - v[i0:i1] * w * env
            events.append(
                {
                    "kind": "wsp",
                    "t0": t[i0],
                    "t1": t[i1 - 1],
                    "freq": freq,
                    "depth": depth,
                    "in_phase": bool(p.get("in_phase")),
                }
            )
    if "hunt" in ph:
        p = ph["hunt"]
        cands = list(acc_spans)
        rng.shuffle(cands)
        for sp in cands[: p.get("count", 2)]:
            dur = rng.uniform(*p.get("dur", (15, 60)))
            i0 = sp[0] + int(rng.uniform(0.5, 3) * fi)
            i1 = min(n, i0 + int(dur * fi))
            if i1 - i0 < 3 * fi:
                continue
            f = rng.uniform(*p.get("freq", (1.0, 4.0)))
            lo_, hi_ = p.get("amp", (0.2, 1.0))
            env = envelope(i1 - i0, fi, 1.0)
            tt = t[i0:i1]
            ph0 = rng.uniform(0, 2 * np.pi)
            for j in range(len(axles)):
                if not meta_axles[j]["powered"]:
                    continue
                phj = ph0 if p.get("in_phase") else rng.uniform(0, 2 * np.pi)
                off = lo_ + (hi_ - lo_) * (0.5 + 0.5 * np.sin(2 * np.pi * f * tt + phj))
                wheel_v[j][i0:i1] += off * env * (v[i0:i1] > 0.05)
            events.append(
                {
                    "kind": "hunt",
                    "t0": t[i0],
                    "t1": t[i1 - 1],
                    "freq": f,
                    "in_phase": bool(p.get("in_phase")),
                }
            )
    if "macroslip" in ph:  # sustained low-level slip of the driven wheels (wet leaves)
        p = ph["macroslip"]
        cands = list(acc_spans) or [(int(0.2 * n), int(0.3 * n))]
        sp = cands[0] if p.get("first") else cands[len(cands) // 2]
        i0 = sp[0] + int(5 * fi)
        i1 = min(n, i0 + int(p.get("dur", 120) * fi))
        ratio = p.get("ratio", 0.03)
        env = envelope(i1 - i0, fi, 10.0)
        for j in range(len(axles)):
            if meta_axles[j]["powered"]:
                wheel_v[j][i0:i1] *= 1 + ratio * env * rng.uniform(0.8, 1.2)
        events.append({"kind": "macroslip", "t0": t[i0], "t1": t[i1 - 1], "ratio": ratio})
    if "dynbrake_slide" in ph:  # electric brake on a long descent: driven wheels slide 1-3 %
        p = ph["dynbrake_slide"]
        m = (grade < -0.012) & (v > 5)
        idx = np.flatnonzero(m)
        if idx.size:
            i0, i1 = idx[0], min(idx[0] + int(p.get("dur", 180) * fi), n)
            env = envelope(i1 - i0, fi, 8.0)
            for j in range(len(axles)):
                if meta_axles[j]["powered"]:
                    r = rng.uniform(0.01, 0.03)
                    wheel_v[j][i0:i1] *= 1 - r * env
            events.append({"kind": "dynbrake_slide", "t0": t[i0], "t1": t[i1 - 1]})
    for j, ax in enumerate(axles):
        if ax.get("flat"):  # a flat spot: once-per-revolution speed ripple (zero mean)
            amp = ax["flat"]
            C = Cdecl_base
            theta = np.cumsum(wheel_v[j]) / fi / C
            phase = theta % 1.0
            bump = np.exp(-0.5 * ((phase - 0.5) / 0.03) ** 2)
            bump -= bump.mean()
            wheel_v[j] = wheel_v[j] * (1 + amp * bump / bump.max())
            events.append({"kind": "flat", "axle": meta_axles[j]["name"], "amp": amp})
    for j in range(len(axles)):
        wheel_v[j] = np.clip(wheel_v[j], 0.0, None)

    # ---------------------------------------------------------------- counters
    cols = {}
    toml_axles = []
    truth_sel = np.arange(0, n, dec)
    for j, ax in enumerate(axles):
        name = meta_axles[j]["name"]
        ppr = ax.get("ppr", ppr_all)
        bits = ax.get("bits", 16)
        Cd = ax.get("C", Cdecl_base) * (1 + rng.uniform(-0.002, 0.002))
        Cd = round(Cd, 4)
        err = ax.get("cerr", rng.uniform(-0.003, 0.003))
        if ax.get("flat"):
            err -= 0.0003  # a flat makes the roll-out a bit shorter
        Ct = Cd * (1 + err)
        dwheel = np.concatenate([[0.0], np.cumsum(0.5 * (wheel_v[j][1:] + wheel_v[j][:-1]) / fi)])
        dwheel += rng.uniform(0, Ct / ppr)  # random pulse phase
        cnt = np.floor(dwheel / (Ct / ppr)).astype(np.int64)
        inc = np.diff(cnt, prepend=cnt[0])
        f = ax.get("faults", {})
        if "drop" in f:  # sensor bandwidth: pulses dropped above f0 pulse frequency
            f0 = f["drop"]
            pf = wheel_v[j] / (Ct / ppr)
            pdrop = np.clip((pf - f0) / (1.5 * f0), 0, 0.6)
            inc = inc - rng.binomial(inc.clip(0), pdrop)
            events.append({"kind": "drop", "axle": name, "f0": f0, "max_pf": float(pf.max())})
        if "spurious" in f:  # extra pulses: rate per s, optionally only under traction
            lam, cond = f["spurious"]
            mask = (
                np.ones(n, bool)
                if cond == "always"
                else (at > 0.05)
                if cond == "traction"
                else (v > 0.2)
            )
            inc = inc + rng.poisson(lam / fi * mask)
            events.append({"kind": "spurious", "axle": name, "rate": lam, "cond": cond})
        cnt = np.cumsum(inc)
        logged = cnt.copy()
        if "freeze" in f:  # (start_frac, dur_s, variant) : 'lost' or 'jump' or 'dead'
            fr, dur, var = f["freeze"]
            i0 = int(fr * n)
            i1 = n if var == "dead" else min(n, i0 + int(dur * fi))
            if var == "jump":  # logger register latched: value held, then catches up
                logged[i0:i1] = cnt[i0]
            else:  # pulses lost while frozen
                logged[i0:i1] = cnt[i0]
                logged[i1:] = cnt[i1:] - (cnt[i1 - 1] - cnt[i0]) if i1 < n else logged[i1:]
            events.append(
                {"kind": "freeze", "axle": name, "t0": t[i0], "t1": t[i1 - 1], "variant": var}
            )
        start = int(rng.integers(0, 2**bits))
        wrapped = (logged + start) % (2**bits)
        cols[name] = wrapped[truth_sel]
        meta_axles[j].update(
            C_decl=Cd,
            C_true=Ct,
            cerr=err,
            ppr=ppr,
            bits=bits,
            raw_dist_end=float(cnt[-1] * Cd / ppr),
        )
        tab = {
            "circumference_m": Cd,
            "pulses_per_rev": ppr,
            "counter_bits": bits,
            "powered": bool(meta_axles[j]["powered"]),
        }
        if not meta_axles[j]["braked"]:
            tab["braked"] = False
        toml_axles.append((name, tab))

    # ---------------------------------------------------------------- accelerometer
    acc_spec = spec.get("accel")
    if acc_spec is not None:
        sf = acc_spec.get("sf", rng.uniform(0.005, 0.02) * rng.choice([-1, 1]))
        bias = acc_spec.get("bias", rng.uniform(0.05, 0.2) * rng.choice([-1, 1]))
        drift_amp = acc_spec.get("drift", rng.uniform(0.01, 0.05))
        tau = rng.uniform(400, 1500)
        drift = drift_amp * (1 - np.exp(-t / tau)) + 0.3 * drift_amp * np.sin(
            2 * np.pi * t / rng.uniform(600, 1800)
        )
        noise = acc_spec.get("noise", 0.03) * rng.standard_normal(n)
        # vibration: speed-dependent carbody/bogie modes + rail joints
        vib_amp = acc_spec.get("vib", 0.08)
        vib = (
            vib_amp
            * np.minimum(v / 10, 1.5)
            * (np.sin(2 * np.pi * 7.3 * t + 1) + 0.6 * np.sin(2 * np.pi * 13.1 * t))
        )
        if fi > 0:
            joint_phase = (s % 25.0) / 25.0
            vib += (
                0.5
                * vib_amp
                * np.minimum(v / 10, 1.5)
                * np.exp(-0.5 * ((joint_phase - 0.5) / 0.004) ** 2)
            )
        a_true_dir = a * direc  # specific force along the body axis (reverses in reverse)
        spf = (1 + sf) * (a_true_dir + G * np.sin(np.arctan(grade))) + bias + drift + noise + vib
        delay = acc_spec.get("delay", 0.0)
        if delay:
            k = int(delay * fi)
            spf = np.r_[np.full(k, spf[0]), spf[:-k]]
        clip = acc_spec.get("clip")
        if clip:
            spf = np.clip(spf, -clip, clip)
        sign = acc_spec.get("sign", 1)
        spf = sign * spf
        # decimation: mean over the sample period ending at the sample
        cs = np.concatenate([[0.0], np.cumsum(spf)])
        idx = truth_sel
        lo = np.maximum(idx - dec + 1, 0)
        acc_log = (cs[idx + 1] - cs[lo]) / (idx + 1 - lo)
        cols["accel_mps2"] = acc_log
        acc_meta = {
            "sf": sf,
            "bias": bias,
            "drift": drift_amp,
            "delay": delay,
            "clip": clip,
            "sign": sign,
        }
    else:
        acc_meta = None

    # ---------------------------------------------------------------- write
    d = str(outdir)
    os.makedirs(d, exist_ok=True)
    tl = t[truth_sel]
    names = list(cols)
    tl = np.round(np.arange(len(truth_sel)) / fs, 6)
    logtab = {"time_s": tl}
    for nm in names:
        logtab[nm] = np.round(cols[nm], 5) if nm == "accel_mps2" else cols[nm].astype(np.int64)
    pacsv.write_csv(pa.table(logtab), os.path.join(d, "log.csv"))
    pacsv.write_csv(
        pa.table(
            {
                "time_s": tl,
                "distance_m": np.round(s[truth_sel], 5),
                "speed_mps": np.round(v[truth_sel], 5),
            }
        ),
        os.path.join(d, "truth.csv"),
    )
    with open(os.path.join(d, "axles.toml"), "w") as fh:
        fh.write(f"sample_rate_hz = {float(fs)}\n\n")
        for name, tab in toml_axles:
            fh.write(f"[axles.{name}]\n")
            for key, val in tab.items():
                if isinstance(val, bool):
                    fh.write(f"{key} = {'true' if val else 'false'}\n")
                else:
                    fh.write(f"{key} = {val}\n")
            fh.write("\n")
        fh.write("[vehicle]\n")
        if spec.get("vehicle_limits"):
            fh.write(f"max_accel_mps2 = {amax}\nmax_decel_mps2 = {dmax}\n\n")
        else:
            fh.write(f'class = "{vclass}"\n\n')
        if acc_meta:
            fh.write('[accelerometer]\ncolumn = "accel_mps2"\n')
            fh.write(f"sign = {acc_meta['sign']}\n")
    meta = {
        "id": lid,
        "desc": spec["desc"],
        "rate": fs,
        "minutes": spec["minutes"],
        "vclass": vclass,
        "n_axles": len(axles),
        "axles": meta_axles,
        "accel": acc_meta,
        "events": events,
        "distance_m": float(s[-1]),
        "vmax_true": float(v.max()),
        "amin_true": float(a.min()),
        "amax_true": float(a.max()),
        "grade_range": [float(grade.min()), float(grade.max())],
    }
    return meta


# ----------------------------------------------------------------------------- specs
def A(powered: bool = False, braked: bool = True, **kw: Any) -> dict[str, Any]:
    d = {"powered": powered, "braked": braked}
    d.update(kw)
    return d


def reverse_shunt_legs(rng: Rng, total: float) -> list[Leg]:
    return legs_shunt(rng, total, reversals=True)


def start_moving_legs_tram(rng: Rng, total: float) -> list[Leg]:
    legs = [("cruise", 20), ("brake", 2.5, 0.0, True), ("dwell", 15)]
    return legs + legs_metro(rng, 14.0, 1.2, 1.2, total)


def emergency_tram_legs(rng: Rng, total: float) -> list[Leg]:
    legs = []
    t = 0
    while t < total:
        legs += [
            ("acc", 1.2, rng.uniform(11, 16)),
            ("cruise", rng.uniform(20, 50)),
            ("brake", 2.6 if rng.random() < 0.5 else 1.2, 0.0, True),
            ("dwell", rng.uniform(15, 30)),
        ]
        t += 100
    return legs


def leafy_metro_legs(rng: Rng, total: float) -> list[Leg]:
    return legs_metro(rng, 22.0, 1.0, 1.1, total)


SPECS: list[dict[str, Any]] = [
    {
        "desc": "long-haul freight, 1-2 % grades, accel SF+bias+drift",
        "class_": "freight",
        "profile": "longhaul",
        "vmax": 27.0,
        "grades": "long",
        "rate": 20,
        "minutes": 30,
        "axles": [A(True), A(True), A(False), A(False)],
        "accel": {},
    },
    {
        "desc": "long-haul freight, no accel, hunting on climb, freeze(lost) on driven",
        "class_": "freight",
        "profile": "longhaul",
        "vmax": 26.0,
        "grades": "long",
        "rate": 10,
        "minutes": 30,
        "axles": [A(True, faults={"freeze": (0.4, 25, "lost")}), A(True), A(False)],
        "ph": {"hunt": {"count": 1, "dur": (40, 60)}},
    },
    {
        "desc": "freight WSP all braked wheels, own phase, accel",
        "class_": "freight",
        "profile": "mainline",
        "vmax": 22.0,
        "rate": 50,
        "minutes": 20,
        "grades": "mild",
        "axles": [A(True), A(True), A(False), A(False)],
        "accel": {},
        "ph": {"wsp": {"count": 3, "dur": (20, 40)}},
        "wsp_decel": 0.5,
    },
    {
        "desc": "passenger WSP all wheels in phase (one controller), accel clipping 1.0",
        "class_": "passenger",
        "profile": "mainline",
        "vmax": 38.0,
        "rate": 100,
        "minutes": 15,
        "grades": "mild",
        "stops_every": (240, 420),
        "axles": [A(True), A(True), A(True), A(True), A(False), A(False)],
        "accel": {"clip": 1.0},
        "ph": {"wsp": {"count": 3, "dur": (15, 35), "in_phase": True}},
        "wsp_decel": 0.7,
    },
    {
        "desc": "tram emergency braking + WSP, accel clipping 2.0",
        "class_": "tram",
        "profile": "custom",
        "legs": emergency_tram_legs,
        "rate": 200,
        "minutes": 10,
        "grades": "steep",
        "axles": [A(True), A(True), A(False), A(False)],
        "accel": {"clip": 2.0},
        "ph": {"wsp": {"count": 4, "dur": (5, 20)}},
        "wsp_decel": 1.5,
    },
    {
        "desc": "metro ATO stops 60-90 s, accel delay 0.1 s + SF 2 %",
        "class_": "passenger",
        "profile": "metro",
        "vmax": 22.0,
        "rate": 100,
        "minutes": 20,
        "grades": "steep",
        "axles": [A(True), A(True), A(False), A(False)],
        "accel": {"delay": 0.1, "sf": 0.02},
    },
    {
        "desc": "metro driven-only 4 axles, hunting at departures, accel",
        "class_": "passenger",
        "profile": "metro",
        "vmax": 22.0,
        "rate": 50,
        "minutes": 20,
        "grades": "steep",
        "axles": [A(True), A(True), A(True), A(True)],
        "accel": {},
        "ph": {"hunt": {"count": 6, "dur": (10, 25)}},
    },
    {
        "desc": "metro 1000 Hz, flat spot on free axle, no accel",
        "class_": "passenger",
        "profile": "metro",
        "vmax": 22.0,
        "rate": 1000,
        "minutes": 6,
        "grades": "mild",
        "axles": [A(True), A(False, flat=0.15)],
    },
    {
        "desc": "shunting 0.5-3 m/s, frequent stops, 60 ppr, no accel",
        "class_": "freight",
        "profile": "shunt",
        "rate": 10,
        "minutes": 20,
        "grades": "mild",
        "ppr": 60,
        "axles": [A(True), A(False)],
    },
    {
        "desc": "shunting, spurious pulses (30/s) on free axle, accel",
        "class_": "freight",
        "profile": "shunt",
        "rate": 20,
        "minutes": 20,
        "grades": "mild",
        "ppr": 100,
        "axles": [A(True), A(False, faults={"spurious": (30.0, "always")}), A(False)],
        "accel": {},
    },
    {
        "desc": "shunting, single driven axle, hunting, accel",
        "class_": "freight",
        "profile": "shunt",
        "rate": 50,
        "minutes": 15,
        "grades": "mild",
        "ppr": 120,
        "axles": [A(True)],
        "accel": {},
        "ph": {"hunt": {"count": 4, "dur": (10, 20), "amp": (0.2, 0.6)}},
    },
    {
        "desc": "single free axle, passenger, no accel, C 0.3 % off",
        "class_": "passenger",
        "profile": "mainline",
        "vmax": 33.0,
        "rate": 100,
        "minutes": 12,
        "stops_every": (180, 300),
        "axles": [A(False, cerr=0.003)],
    },
    {
        "desc": "single driven axle freight, hunting on starts, accel bias",
        "class_": "freight",
        "profile": "mainline",
        "vmax": 22.0,
        "rate": 20,
        "minutes": 25,
        "grades": "long",
        "stops_every": (300, 600),
        "axles": [A(True)],
        "accel": {"bias": 0.15},
        "ph": {"hunt": {"count": 3, "dur": (20, 50)}},
    },
    {
        "desc": "passenger 8 axles, WSP + hunting + flat, accel",
        "class_": "passenger",
        "profile": "mainline",
        "vmax": 40.0,
        "rate": 200,
        "minutes": 15,
        "stops_every": (240, 420),
        "grades": "mild",
        "axles": [
            A(True),
            A(True),
            A(False),
            A(False, flat=0.1),
            A(True),
            A(True),
            A(False),
            A(False),
        ],
        "accel": {},
        "ph": {"wsp": {"count": 2, "dur": (15, 35)}, "hunt": {"count": 2, "dur": (20, 40)}},
    },
    {
        "desc": "high-speed 55 m/s, 200 ppr, free axle drops pulses > 2 kHz, accel",
        "class_": "passenger",
        "profile": "mainline",
        "vmax": 55.0,
        "rate": 100,
        "minutes": 20,
        "stops_every": (600, 1100),
        "ppr": 200,
        "axles": [A(True), A(False, faults={"drop": 2000.0})],
        "accel": {},
    },
    {
        "desc": "freight 6 axles, freeze(jump) on free + freeze(lost) on another free, accel",
        "class_": "freight",
        "profile": "mainline",
        "vmax": 24.0,
        "rate": 20,
        "minutes": 25,
        "grades": "long",
        "stops_every": (400, 700),
        "axles": [
            A(True),
            A(True),
            A(False, faults={"freeze": (0.3, 20, "jump")}),
            A(False, faults={"freeze": (0.6, 40, "lost")}),
            A(False),
            A(False),
        ],
        "accel": {},
    },
    {
        "desc": "tram 4 % grades, spurious pulses on free (reference) axle, accel",
        "class_": "tram",
        "profile": "metro",
        "vmax": 15.0,
        "rate": 50,
        "minutes": 20,
        "grades": "steep",
        "a_s": 1.2,
        "d_s": 1.2,
        "axles": [A(True), A(True), A(False, faults={"spurious": (20.0, "moving")})],
        "accel": {},
    },
    {
        "desc": "driven-only 2 axles, hunting in phase, no accel (unresolvable)",
        "class_": "passenger",
        "profile": "mainline",
        "vmax": 35.0,
        "rate": 50,
        "minutes": 15,
        "stops_every": (200, 400),
        "axles": [A(True), A(True)],
        "ph": {"hunt": {"count": 3, "dur": (30, 50), "in_phase": True}},
    },
    {
        "desc": "driven-only 2 axles, hunting in phase, accel",
        "class_": "passenger",
        "profile": "mainline",
        "vmax": 35.0,
        "rate": 50,
        "minutes": 15,
        "stops_every": (200, 400),
        "axles": [A(True), A(True)],
        "accel": {},
        "ph": {"hunt": {"count": 3, "dur": (30, 50), "in_phase": True}},
    },
    {
        "desc": "freight WSP all wheels in phase, accel",
        "class_": "freight",
        "profile": "mainline",
        "vmax": 22.0,
        "rate": 20,
        "minutes": 20,
        "stops_every": (250, 400),
        "axles": [A(True), A(True), A(False), A(False)],
        "accel": {},
        "ph": {"wsp": {"count": 3, "dur": (20, 40), "in_phase": True}},
        "wsp_decel": 0.5,
    },
    {
        "desc": "tram starts moving, WSP, accel clipping 1.5, 1000 Hz",
        "class_": "tram",
        "profile": "custom",
        "legs": start_moving_legs_tram,
        "v0": 12.0,
        "rate": 1000,
        "minutes": 5,
        "grades": "steep",
        "axles": [A(True), A(True), A(False)],
        "accel": {"clip": 1.5},
        "ph": {"wsp": {"count": 3, "dur": (5, 15)}},
        "wsp_decel": 1.3,
    },
    {
        "desc": "long-haul freight 8 axles, hunting, WSP, flat, accel drift",
        "class_": "freight",
        "profile": "mainline",
        "vmax": 27.0,
        "rate": 50,
        "minutes": 30,
        "grades": "long",
        "stops_every": (900, 1700),
        "axles": [
            A(True),
            A(True),
            A(True),
            A(True),
            A(False, flat=0.12),
            A(False),
            A(False),
            A(False),
        ],
        "accel": {"drift": 0.08},
        "ph": {"wsp": {"count": 1, "dur": (20, 40)}, "hunt": {"count": 2, "dur": (30, 60)}},
    },
    {
        "desc": "shunting with direction reversals (counters count up), accel",
        "class_": "freight",
        "profile": "custom",
        "legs": reverse_shunt_legs,
        "rate": 20,
        "minutes": 15,
        "grades": "mild",
        "ppr": 100,
        "axles": [A(True), A(False), A(False)],
        "accel": {},
    },
    {
        "desc": "metro, long dwells, large thermal drift 0.1, 3 axles",
        "class_": "passenger",
        "profile": "metro",
        "vmax": 20.0,
        "rate": 20,
        "minutes": 25,
        "grades": "mild",
        "axles": [A(True), A(False), A(False)],
        "accel": {"drift": 0.10},
    },
    {
        "desc": "passenger WSP on 2 % descent, all braked, accel",
        "class_": "passenger",
        "profile": "mainline",
        "vmax": 36.0,
        "rate": 50,
        "minutes": 20,
        "grades": "down2",
        "stops_every": (200, 350),
        "axles": [A(True), A(True), A(False), A(False)],
        "accel": {},
        "ph": {"wsp": {"count": 4, "dur": (15, 40)}},
        "wsp_decel": 0.6,
    },
    {
        "desc": "freight macro-slip 3 % of driven axles 2 min, no accel",
        "class_": "freight",
        "profile": "mainline",
        "vmax": 24.0,
        "rate": 10,
        "minutes": 25,
        "grades": "long",
        "stops_every": (500, 800),
        "axles": [A(True), A(True), A(False), A(False)],
        "ph": {"macroslip": {"dur": 120, "ratio": 0.03}},
    },
    {
        "desc": "passenger 12-bit counters 200 ppr, freeze(lost) on free axle, WSP",
        "class_": "passenger",
        "profile": "mainline",
        "vmax": 38.0,
        "rate": 10,
        "minutes": 20,
        "stops_every": (200, 400),
        "ppr": 200,
        "axles": [
            A(True, bits=12),
            A(False, bits=12, faults={"freeze": (0.5, 30, "lost")}),
            A(False, bits=12),
        ],
        "accel": {},
        "ph": {"wsp": {"count": 3, "dur": (10, 30)}},
        "wsp_decel": 0.8,
    },
    {
        "desc": "tram 2 axles, free axle sensor dies mid-log, hunting after, accel",
        "class_": "tram",
        "profile": "metro",
        "vmax": 15.0,
        "rate": 200,
        "minutes": 12,
        "grades": "steep",
        "a_s": 1.2,
        "d_s": 1.2,
        "axles": [A(True), A(False, faults={"freeze": (0.45, 0, "dead")})],
        "accel": {},
        "ph": {"hunt": {"count": 4, "dur": (10, 25)}},
    },
    {
        "desc": "passenger 5 axles, EMI pulses in traction on 2, dropped pulses on 1, SF 2 %",
        "class_": "passenger",
        "profile": "mainline",
        "vmax": 42.0,
        "rate": 20,
        "minutes": 20,
        "stops_every": (240, 500),
        "ppr": 200,
        "axles": [
            A(True, faults={"spurious": (60.0, "traction")}),
            A(True),
            A(False, faults={"spurious": (40.0, "traction")}),
            A(False, faults={"drop": 1500.0}),
            A(False),
        ],
        "accel": {"sf": -0.02},
    },
    {
        "desc": "metro 1000 Hz 8 axles, WSP at every stop (leaves), accel",
        "class_": "passenger",
        "profile": "custom",
        "legs": leafy_metro_legs,
        "rate": 1000,
        "minutes": 6,
        "grades": "mild",
        "axles": [A(True), A(True), A(False), A(False), A(True), A(True), A(False), A(False)],
        "accel": {},
        "ph": {"wsp": {"count": 6, "dur": (8, 25)}},
        "wsp_decel": 0.6,
    },
    {
        "desc": "freight 2 % descent, electric brake slides driven 1-3 %, wagons unbraked",
        "class_": "freight",
        "profile": "longhaul",
        "vmax": 22.0,
        "rate": 10,
        "minutes": 30,
        "grades": "down2",
        "axles": [A(True), A(True), A(False, braked=False), A(False, braked=False)],
        "accel": {},
        "ph": {"dynbrake_slide": {"dur": 240}},
    },
    {
        "desc": "passenger accel mounted backwards (sign=-1), bias, clip, WSP, explicit limits",
        "class_": "passenger",
        "profile": "mainline",
        "vmax": 36.0,
        "rate": 100,
        "minutes": 15,
        "stops_every": (200, 350),
        "vehicle_limits": True,
        "amax": 1.2,
        "dmax": 1.4,
        "axles": [A(True), A(True), A(False)],
        "accel": {"sign": -1, "bias": 0.18, "clip": 1.2},
        "ph": {"wsp": {"count": 3, "dur": (10, 30)}},
        "wsp_decel": 0.7,
    },
]


def _variant(base: int, desc: str, seed_id: int | None = None, **changes: Any) -> dict[str, Any]:
    sp = dict(SPECS[base - 1])
    sp["axles"] = [dict(a) for a in sp["axles"]]
    for k, v in changes.items():
        if k.startswith("ax"):  # axN_key=value: change axle N (1-based)
            n, key = k[2:].split("_", 1)
            a = sp["axles"][int(n) - 1]
            if key == "faults":
                a["faults"] = v
            else:
                a[key] = v
        else:
            sp[k] = v
    sp["desc"] = f"[var of {base:02d}] {desc}"
    sp["_seed_of"] = seed_id if seed_id is not None else base
    return sp


# Variants used to dig into the worst findings (python gen.py --variants -> logs_var/1NN).
# Each keeps its base log's random seed, so only the named change differs.
VARIANTS: list[dict[str, Any]] = [
    _variant(10, "spurious 30/s only while moving", ax2_faults={"spurious": (30.0, "moving")}),
    _variant(10, "spurious 5/s always", ax2_faults={"spurious": (5.0, "always")}),
    _variant(10, "spurious 2/s always", ax2_faults={"spurious": (2.0, "always")}),
    _variant(10, "spurious 0.5/s always", ax2_faults={"spurious": (0.5, "always")}),
    _variant(10, "no fault (clean)", ax2_faults={}),
    _variant(17, "spurious 5/s while moving", ax3_faults={"spurious": (5.0, "moving")}),
    _variant(17, "spurious 10/s while moving", ax3_faults={"spurious": (10.0, "moving")}),
    _variant(17, "no fault (clean)", ax3_faults={}),
    _variant(7, "no hunting", ph={}),
    _variant(7, "no hunting, mild grades", ph={}, grades="mild"),
    _variant(15, "no pulse drop (clean)", ax2_faults={}),
    _variant(15, "no pulse drop, no accel", ax2_faults={}, accel=None),
    _variant(14, "no WSP (hunting + flat only)", ph={"hunt": {"count": 2, "dur": (20, 40)}}),
    _variant(20, "WSP own phase instead of in phase", ph={"wsp": {"count": 3, "dur": (20, 40)}}),
    _variant(11, "no hunting (clean single driven axle)", ph={}),
    _variant(7, "no hunting, no accel", ph={}, accel=None),
]


# ----------------------------------------------------------------------------- scoring
def spec_of(lid: int) -> tuple[dict[str, Any], int | None]:
    """Log ``lid``'s spec (1-32 :data:`SPECS`, 101-116 :data:`VARIANTS`) and its seed id."""
    sp: dict[str, Any]
    seed_id: int | None
    if 1 <= lid <= len(SPECS):
        sp, seed_id = dict(SPECS[lid - 1]), None
    elif 101 <= lid < 101 + len(VARIANTS):
        sp = dict(VARIANTS[lid - 101])
        seed_id = sp.pop("_seed_of")
    else:
        raise ValueError(f"no log {lid}: 1-{len(SPECS)} or 101-{100 + len(VARIANTS)}")
    sp["class"] = sp.pop("class_")
    return sp, seed_id


def floor_m(meta: dict[str, Any]) -> float:
    """|mean declared-circumference error of the clean free-rolling axles (else all clean
    axles)| x distance: what even a perfect fusion trusting them is off by at the end."""
    faulty = {
        e["axle"]
        for e in meta["events"]
        if e.get("axle") and e["kind"] in ("freeze", "drop", "spurious")
    }
    clean = [a for a in meta["axles"] if a["name"] not in faulty]
    ref = [a for a in clean if not a["powered"]] or clean
    if not ref:
        return float("nan")
    return abs(float(np.mean([a["cerr"] for a in ref]))) * meta["distance_m"]


def bounds_score(
    dist: np.ndarray, lo: np.ndarray, hi: np.ndarray, truth: np.ndarray, prefix: str
) -> dict[str, float]:
    """Max error, share of samples inside [lo, hi] (an infinite bound holds), the worst
    miss and the widest finite half-width over the ETCS allowance; all from the first
    sample's distance, as the truth starts at 0."""
    off = dist[0]
    err = dist - off - truth
    k = int(np.argmax(np.abs(err)))
    inside = (lo - off <= truth + 1e-6) & (truth <= hi - off + 1e-6)
    miss = np.where(inside, 0.0, np.maximum(lo - off - truth, truth - (hi - off)))
    half = (hi - lo) / 2
    finite = np.isfinite(half)
    allow = 5.0 + 0.05 * truth
    ratio = float(np.max(half[finite] / allow[finite])) if finite.any() else float("nan")
    return {
        f"{prefix}_m": float(np.abs(err[k])),
        f"{prefix}_signed_at_max_m": float(err[k]),
        f"{prefix}_end_m": float(err[-1]),
        f"{prefix}_inside": float(inside.mean()),
        f"{prefix}_worst_miss_m": float(miss.max()),
        f"{prefix}_half_width_etcs": ratio,
    }


def bounds_line(rows: list[dict[str, Any]]) -> str:
    """The summary's line of the logs whose bounds hold the truth on >= 99 % of the
    samples, batch and streamed, with the others' shares."""
    held = [sum(r[f"{w}_inside"] >= 0.99 for r in rows) for w in ("batch", "stream")]
    missed = [
        ", ".join(f"{r['id']:02d} {100 * r[f'{w}_inside']:.1f} %" for r in rows
                  if r[f"{w}_inside"] < 0.99) or "none"
        for w in ("batch", "stream")
    ]  # fmt: skip
    return (
        f"- bounds hold the truth on >= 99 % of the samples: batch on {held[0]} of "
        f"{len(rows)} logs (missed: {missed[0]}), streamed on {held[1]} (missed: {missed[1]})"
    )


def run_both(folder: Path) -> dict[str, Any]:
    """Compensate the log in ``folder`` (log.csv, axles.toml, truth.csv) in process as
    ``slipslide compensate`` does (batch) and row by row through
    :class:`slipslide.TrainOdometer` (streamed), and score both against the truth: the
    batch result (``res``), the truth from 0 (``truth``), each raw axle's max error
    (``raw_m``, declared circumferences) and the best (``best_raw_m``, ``best_raw_axle``),
    :func:`bounds_score`'s figures with the prefixes ``batch`` and ``stream``, the times
    and the warnings (the folder's name taken out)."""
    from slipslide import TrainOdometer
    from slipslide.pipeline import compensate_log

    log, axles = folder / "log.csv", folder / "axles.toml"
    truth_tab = pacsv.read_csv(folder / "truth.csv")
    times = truth_tab.column("time_s").to_numpy()
    truth = truth_tab.column("distance_m").to_numpy()
    truth = truth - truth[0]
    started = time.perf_counter()
    res = compensate_log(log, axles)
    batch_s = time.perf_counter() - started
    cfg = tomllib.loads(axles.read_text())
    table = pacsv.read_csv(log)
    names = list(cfg["axles"])
    counts = np.stack([table.column(nm).to_numpy() for nm in names], axis=1)
    acc = table.column("accel_mps2").to_numpy() if "accelerometer" in cfg else None
    log_t = table.column("time_s").to_numpy()
    started = time.perf_counter()
    odo = TrainOdometer.from_axles_file(axles)
    stream = np.empty((3, log_t.size))
    for k in range(log_t.size):
        est = odo.update(counts[k], None if acc is None else float(acc[k]), float(log_t[k]))
        stream[:, k] = est.distance_m, est.distance_lo_m, est.distance_hi_m
    stream_s = time.perf_counter() - started
    train = res.train
    assert train is not None
    assert train.time_s.size == times.size
    assert np.allclose(train.time_s, times, atol=1e-6)
    raw = {}
    for j, nm in enumerate(names):
        ax = cfg["axles"][nm]
        inc = np.diff(counts[:, j].astype(np.int64)) % 2 ** ax.get("counter_bits", 16)
        pulses = np.r_[0, np.cumsum(inc)]
        raw[nm] = float(
            np.max(np.abs(pulses * ax["circumference_m"] / ax["pulses_per_rev"] - truth))
        )
    best = min(raw, key=raw.__getitem__)
    out: dict[str, Any] = {"res": res, "truth": truth}
    out |= {"best_raw_m": raw[best], "best_raw_axle": best, "raw_m": raw}
    out |= bounds_score(train.distance_m, train.distance_lo_m, train.distance_hi_m, truth, "batch")
    out |= bounds_score(stream[0], stream[1], stream[2], truth, "stream")
    out |= {
        "batch_s": batch_s,
        "stream_s": stream_s,
        "batch_warnings": [str(w).replace(f"{folder}/", "") for w in res.warnings],
        "stream_warnings": [str(w).replace(f"{folder}/", "") for w in odo.warnings],
    }
    return out


def score(lid: int) -> dict[str, Any]:
    """Generate log ``lid``, compensate it (batch and streamed) and score it."""
    spec, seed_id = spec_of(lid)
    with tempfile.TemporaryDirectory() as tmp:
        meta = make_log(spec, lid, Path(tmp), seed_id=seed_id)
        scored = run_both(Path(tmp))
    axle_code = "".join(
        "P" if a["powered"] else ("F" if a["braked"] else "f") for a in meta["axles"]
    )
    out: dict[str, Any] = {
        "id": lid,
        "seed": 1000 + (lid if seed_id is None else seed_id),
        "desc": meta["desc"],
        "rate_hz": meta["rate"],
        "minutes": meta["minutes"],
        "axles": axle_code,
        "accel": meta["accel"] is not None,
        "distance_m": float(scored["truth"][-1]),
        "floor_m": floor_m(meta),
    }
    out |= {k: v for k, v in scored.items() if k not in ("res", "truth")}
    out["events"] = [e["kind"] for e in meta["events"]]
    return out


def table(rows: list[dict[str, Any]]) -> tuple[list[str], dict[str, Any]]:
    """The markdown table of ``rows`` with its sum row, and the summary."""
    lines = [
        "| id | phenomena | rate Hz | axles (P driven, F free braked, f free unbraked) | accel "
        "| km | floor m | batch max m | streamed max m | best raw max m (axle) "
        "| bounds batch / streamed | widest half-width / ETCS batch / streamed "
        "| warnings batch / streamed |",
        "|---|---|---:|---|---|---:|---:|---:|---:|---:|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['id']:02d} | {r['desc']} | {r['rate_hz']} | {len(r['axles'])} {r['axles']} "
            f"| {'yes' if r['accel'] else 'no'} | {r['distance_m'] / 1000:.1f} "
            f"| {r['floor_m']:.1f} | {r['batch_m']:.2f} | {r['stream_m']:.2f} "
            f"| {r['best_raw_m']:.2f} ({r['best_raw_axle']}) "
            f"| {100 * r['batch_inside']:.1f} % / {100 * r['stream_inside']:.1f} % "
            f"| {r['batch_half_width_etcs']:.2f} / {r['stream_half_width_etcs']:.2f} "
            f"| {len(r['batch_warnings'])} / {len(r['stream_warnings'])} |"
        )
    n = len(rows)
    summary: dict[str, Any] = {
        "logs": n,
        "floor_m": float(np.nansum([r["floor_m"] for r in rows])),
        "batch_m": sum(r["batch_m"] for r in rows),
        "stream_m": sum(r["stream_m"] for r in rows),
        "best_raw_m": sum(r["best_raw_m"] for r in rows),
        "batch_median_m": float(np.median([r["batch_m"] for r in rows])),
        "stream_median_m": float(np.median([r["stream_m"] for r in rows])),
        "best_raw_median_m": float(np.median([r["best_raw_m"] for r in rows])),
        "batch_bounds_99": [r["id"] for r in rows if r["batch_inside"] >= 0.99],
        "stream_bounds_99": [r["id"] for r in rows if r["stream_inside"] >= 0.99],
        "batch_worse_2x_raw": [r["id"] for r in rows if r["batch_m"] > 2 * r["best_raw_m"]],
        "stream_worse_2x_raw": [r["id"] for r in rows if r["stream_m"] > 2 * r["best_raw_m"]],
    }
    lines.append(
        f"| **sum** | {n} log{'s' * (n != 1)} | | | | | {summary['floor_m']:.1f} | **{summary['batch_m']:.1f}** "
        f"| **{summary['stream_m']:.1f}** | **{summary['best_raw_m']:.1f}** "
        f"| bounds >= 99 %: {len(summary['batch_bounds_99'])} / "
        f"{len(summary['stream_bounds_99'])} of {n} | | |"
    )

    def ids(sel: list[int]) -> str:
        return ", ".join(f"{i:02d}" for i in sel) or "none"

    lines += [
        "",
        f"- sums of the max errors: batch {summary['batch_m']:.1f} m, streamed "
        f"{summary['stream_m']:.1f} m, the best raw axles {summary['best_raw_m']:.1f} m, the "
        f"floors {summary['floor_m']:.1f} m; medians batch {summary['batch_median_m']:.1f}, "
        f"streamed {summary['stream_median_m']:.1f}, best raw {summary['best_raw_median_m']:.1f} m",
        bounds_line(rows),
        f"- worse than twice the best raw axle: batch on {len(summary['batch_worse_2x_raw'])} "
        f"of {n} logs ({ids(summary['batch_worse_2x_raw'])}), streamed on "
        f"{len(summary['stream_worse_2x_raw'])} ({ids(summary['stream_worse_2x_raw'])}); the "
        "best raw axle is chosen with hindsight, and the floor column shows where the "
        "reference axles' own circumference errors exceed a luckier raw axle's",
    ]
    return lines, summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("-o", "--output", default=str(ROOT / "docs" / "fourth-generator.md"))
    parser.add_argument("--logs", default=None, help="comma-separated ids (1-32, 101-116 variants)")
    parser.add_argument("--variants", action="store_true", help="also the 16 variants")
    args = parser.parse_args()
    if args.logs:
        lids = [int(x) for x in args.logs.split(",") if x.strip()]
    else:
        lids = list(range(1, len(SPECS) + 1))
        if args.variants:
            lids += list(range(101, 101 + len(VARIANTS)))
    for lid in lids:
        spec_of(lid)  # an unknown id fails here, before the pool starts

    def size(lid: int) -> float:
        sp, _ = spec_of(lid)
        return sp["rate"] * sp["minutes"] * len(sp["axles"])

    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        order = sorted(lids, key=lambda i: -size(i))  # longest first keeps the workers busy
        by_id = dict(zip(order, pool.map(score, order), strict=True))
    elapsed = time.perf_counter() - started
    base = [by_id[i] for i in lids if i < 101]
    var = [by_id[i] for i in lids if i >= 101]
    lines = [
        "# Accuracy on logs of a fourth generator (the third independent one)",
        "",
        f"`python benchmarks/fourth_generator.py` ({len(lids)} logs, {elapsed:.0f} s with "
        f"{args.jobs} jobs): a generator a helper wrote from the README alone at stop 31 "
        "(2026-12-24); nothing in slipslide was tuned on it before it was written (the "
        "benchmark's docstring says what it models). Each log is compensated in process "
        "(batch, the default fusion) and streamed row by row through `TrainOdometer`. Max "
        "distance errors in m; best raw: the raw axle (declared circumference) with the "
        "smallest max error, chosen with hindsight; floor: |mean circumference error of the "
        "clean free-rolling axles (else of all clean axles)| x distance; bounds: the share of "
        "samples whose truth is inside (streamed: unbounded samples count as inside); widest "
        "half-width / ETCS: the max over the samples of (hi - lo)/2 / (5 m + 5 % of the "
        "distance); warnings: the batch's and the streaming unit's.",
        "",
        "The helper's report (the library at 972c2c7, run through the CLI) had on the 32 logs "
        "batch 2099.2 m, streamed 2642.7 m, best raw 854.6 m, floor 784.1 m.",
        "",
    ]
    summary: dict[str, Any] = {}
    if base:
        tab, summary["logs"] = table(base)
        lines += ["## The 32 logs" if len(base) == len(SPECS) else "## Logs", "", *tab, ""]
    if var:
        tab, summary["variants"] = table(var)
        lines += [
            "## Variants (the base log's truth and seed, one change)",
            "",
            *tab,
            "",
        ]
    write_report(
        Path(args.output),
        lines,
        {"elapsed_s": elapsed, "jobs": args.jobs, "summary": summary, "rows": base + var},
    )
    return 0


def write_report(out: Path, lines: list[str], payload: dict[str, Any]) -> None:
    """The benchmark's Markdown ``lines`` to ``out``, its figures ``payload`` beside it
    as ``.json``, and the lines printed (this benchmark's and sensor_faults.py's)."""
    out.write_text("\n".join(lines))
    out.with_suffix(".json").write_text(json.dumps(payload, indent=1) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    raise SystemExit(main())
