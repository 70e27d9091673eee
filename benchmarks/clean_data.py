"""Clean data is never changed: every preset over thousands of seeds (issue 12).

    python benchmarks/clean_data.py [--seeds 3000] [--limit 0.05]

Each seed draws the property test's clean log (``tests/test_compensator.py``,
``test_clean_data_is_never_changed``: a smooth run from rest whose own acceleration
changes by less than twice the start threshold within a window, no slip, a random pulse
phase; 100 Hz, 5 cm pulses) and runs every preset of :data:`slipslide.settings.PRESETS`
plus the onset/interpolation variants the property test draws. It reports, per
configuration, the largest change ``max |distance - distance_raw|`` over the run, the
seed it comes from and how many seeds exceed ``--limit`` (m). Exit code 1 when a preset
exceeds it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from slipslide import Settings, compensate_axle
from slipslide.settings import PRESETS
from synthetic import AXLE, counts_from_distance, profile

T = 0.01


def clean_log(seed: int) -> np.ndarray:
    """The property test's clean log for ``seed`` (raw counts)."""
    rng = np.random.default_rng(seed)
    speed, _ = profile(rng, 5000, slips=0, accel_range=(0.0, 0.15))
    d = np.concatenate([[0.0], np.cumsum(speed[:-1]) * T])
    return counts_from_distance(d, phase=rng.random())


def configurations() -> dict[str, Settings]:
    out = {f"preset {name}": Settings.preset(name) for name in PRESETS}
    for onset in ("crossing", "search-back"):
        for interpolation in ("linear", "hermite"):
            out[f"{onset}+{interpolation}"] = Settings(onset=onset, interpolation=interpolation)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3000)
    parser.add_argument("--limit", type=float, default=0.05, help="m")
    args = parser.parse_args(argv)
    configs = configurations()
    worst = dict.fromkeys(configs, (0.0, -1))
    over = dict.fromkeys(configs, 0)
    for seed in range(args.seeds):
        raw = clean_log(seed)
        for name, settings in configs.items():
            r = compensate_axle(raw, AXLE, 100.0, settings)
            change = float(np.max(np.abs(r.distance_m - r.distance_raw_m)))
            over[name] += change > args.limit
            if change > worst[name][0]:
                worst[name] = (change, seed)
    print(f"clean data, seeds 0..{args.seeds - 1}: largest change of the distance over a run")
    print(f"| configuration | worst change m | seed | seeds over {args.limit:.2f} m |")
    print("|---|---:|---:|---:|")
    for name in configs:
        change, seed = worst[name]
        print(f"| {name} | {change:.3f} | {seed if seed >= 0 else '-'} | {over[name]} |")
    failed = [n for n in configs if n.startswith("preset") and over[n]]
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
