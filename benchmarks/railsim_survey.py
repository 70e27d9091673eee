"""Survey of the second generator (slipslide.railsim): per scenario, over seeded runs,
the train time and distance, the events per run, whether every seed kept the scenario's
promise (``expects``), and the generation time per run at 100 Hz.

    python benchmarks/railsim_survey.py [--seeds 30] [--rate 100] [SCENARIO ...]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from slipslide import railsim


def every_wheel_slides(run: railsim.RailRun) -> bool:
    t = run.time_s
    every = np.ones(t.size, dtype=bool)
    for axle in run.axle_names:
        sliding = np.zeros(t.size, dtype=bool)
        for e in run.events:
            if e.axle == axle and e.kind == "slide":
                sliding |= (t >= e.start_s) & (t <= e.end_s)
        every &= sliding
    return bool(every.any())


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("scenarios", nargs="*")
    p.add_argument("--seeds", type=int, default=30)
    p.add_argument("--rate", type=float, default=100.0)
    args = p.parse_args()
    names = args.scenarios or railsim.scenario_names()
    railsim.generate("single-axle", np.random.default_rng(0))  # load the compiled engine
    print(
        "| scenario | kept | axles | train time s | distance km | events per run | gen s median (max) |"
    )
    print("|---|---:|---:|---:|---:|---|---:|")
    for name in names:
        sc = railsim.SCENARIOS[name]
        times, durations, distances, axles = [], [], [], []
        kinds: dict[str, int] = {}
        kept = 0
        for seed in range(1, args.seeds + 1):
            t0 = time.perf_counter()
            run = railsim.generate(sc, np.random.default_rng(seed), sample_rate_hz=args.rate)
            times.append(time.perf_counter() - t0)
            durations.append(run.time_s[-1])
            distances.append(run.distance_m[-1] / 1000)
            axles.append(len(run.wheels))
            for e in run.events:
                kinds[e.kind] = kinds.get(e.kind, 0) + 1
            ok = set(sc.expects) <= run.kinds() and (bool(sc.expects) or not run.kinds())
            if name in ("tram-emergency", "freight-brake-lock"):
                ok = ok and every_wheel_slides(run)
            kept += ok
        per_run = ", ".join(f"{k} {v / args.seeds:.1f}" for k, v in sorted(kinds.items()))
        print(
            f"| {name} | {kept}/{args.seeds} | {min(axles)}-{max(axles)} | "
            f"{min(durations):.0f}-{max(durations):.0f} | "
            f"{min(distances):.1f}-{max(distances):.1f} | {per_run or '-'} | "
            f"{np.median(times):.2f} ({max(times):.2f}) |",
            flush=True,
        )


if __name__ == "__main__":
    main()
