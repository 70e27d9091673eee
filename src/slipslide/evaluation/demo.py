"""``slipslide demo``: the paper-like HTL run, end to end (ALGORITHM.md section 6).

Simulate the ``htl`` scenario, write its files, compensate all three tachometers from
the log exactly as a user would, print a Table I-style summary next to the paper's
figures, and write the figures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

#: Saab, Nasr, Badr (2002), Table I: max |difference| of distance, m.
PAPER_TABLE1 = {
    "1-3": (14.65, 2.64, 2.04),
    "2-3": (15.58, 2.58, 1.74),
}


def table1(
    results: dict[str, Any], pairs: tuple[tuple[str, str], ...]
) -> dict[str, tuple[float, float, float]]:
    """Table I: uncompensated, one compensated, both compensated max differences."""
    from slipslide.evaluation.metrics import max_abs_difference

    table = {}
    for a, ref in pairs:
        ra, rr = results[a], results[ref]
        table[f"{a[-1]}-{ref[-1]}"] = (
            max_abs_difference(ra.distance_raw_m, rr.distance_raw_m),
            max_abs_difference(ra.distance_m, rr.distance_raw_m),
            max_abs_difference(ra.distance_m, rr.distance_m),
        )
    return table


def format_table1(table: dict[str, tuple[float, float, float]]) -> str:
    head = (
        f"{'pair':<6}{'uncompensated m':>17}{'one compensated m':>19}{'both compensated m':>20}"
        f"   paper (same columns)"
    )
    lines = [head, "-" * len(head)]
    for pair, (u, one, both) in table.items():
        p = PAPER_TABLE1.get(pair)
        paper = f"{p[0]:.2f} / {p[1]:.2f} / {p[2]:.2f}" if p else ""
        lines.append(f"{pair:<6}{u:>17.2f}{one:>19.2f}{both:>20.2f}   {paper}")
    return "\n".join(lines)


def run_demo(folder: Path, *, seed: int = 1) -> int:
    from slipslide import plotting
    from slipslide.cli import compensate_log
    from slipslide.io.tables import event_columns, output_columns, write_table
    from slipslide.progress import Progress
    from slipslide.sim import load_scenario, simulate, write_run

    folder.mkdir(parents=True, exist_ok=True)
    scenario = load_scenario("htl")
    print(f"1/3 simulating '{scenario.name}' (seed {seed}): {scenario.description}")
    with Progress("simulate htl") as bar:
        run = simulate(scenario, np.random.default_rng(seed), progress=bar.update, seed=seed)
    write_run(run, folder)
    log_path = str(folder / "log.csv")
    axles_path = str(folder / "axles.toml")
    out = folder / "compensated.csv"
    print(f"2/3 compensating, as: slipslide compensate {log_path} --axles {axles_path} -o {out}")
    log, results, _ = compensate_log(log_path, axles_path)
    write_table(out, output_columns(log.time_s, results))
    write_table(folder / "intervals.csv", event_columns(results))
    _, variant, _ = compensate_log(log_path, axles_path, preset="recommended")
    write_table(folder / "compensated-variant.csv", output_columns(log.time_s, variant))
    pairs = (("tach1", "tach3"), ("tach2", "tach3"))
    truth_end = run.distance_m[-1]
    print("3/3 Table I, max |distance difference| between tachometers:")
    for label, res in (
        ("paper's reading of k1 (default settings)", results),
        ("search-back onset + Hermite variant (--preset recommended)", variant),
    ):
        print(f"\n  {label}")
        print(format_table1(table1(res, pairs)))
        for name, r in res.items():
            accepted = sum(e.accepted for e in r.events)
            print(
                f"  {name}: true {truth_end:.2f} m, raw {r.distance_raw_m[-1]:.2f} m, "
                f"compensated {r.distance_m[-1]:.2f} m, {accepted}/{len(r.events)} intervals "
                "accepted"
            )
    print(
        "\n  With the paper's k1 (the sample before the deviation crossed its threshold) the "
        "wheel is\n  already off its nominal speed at k1; the endpoint guard sees it and "
        "refuses (README, Method)."
    )
    truth = {"time_s": run.time_s, "speed_mps": run.speed_mps}
    figures = []
    for name, r in variant.items():
        fig = plotting.plot_axle(
            r, truth=truth, title=f"{name}: raw vs compensated (search-back + hermite)"
        )
        figures.append(plotting.save(fig, folder / f"speed-{name}.png"))
    curves = {}
    for a in ("tach1", "tach2"):
        curves[f"{a} - tach3 uncompensated"] = (
            variant[a].distance_raw_m - variant["tach3"].distance_raw_m
        )
        curves[f"{a} - tach3 compensated"] = variant[a].distance_m - variant["tach3"].distance_m
    fig = plotting.plot_differences(log.time_s, curves, title="distance differences (Figs. 7-8)")
    figures.append(plotting.save(fig, folder / "differences.png"))
    figures.append(plotting.save(plotting.plot_simulation(run), folder / "simulation.png"))
    for f in figures:
        print(f"wrote {f}")
    return 0
