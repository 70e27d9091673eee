"""``slipslide demo``: the paper-like HTL run, end to end (ALGORITHM.md section 6).

Simulate the ``htl`` scenario, write its files, compensate all three tachometers from
the log exactly as a user would (:func:`slipslide.pipeline.compensate_log`), compute
Table I next to the paper's figures, and write the figures. :func:`run_demo` returns
what it did; the command line prints it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slipslide.evaluation.paper import PAIRS, table1
from slipslide.evaluation.progress import ProgressFactory, silent

#: The two readings the demo compares: label, preset.
READINGS = (
    ("paper's reading of k1 (default settings)", None),
    ("search-back onset + Hermite variant (--preset recommended)", "recommended"),
)


@dataclass(frozen=True, kw_only=True, eq=False)
class DemoResult:
    """What :func:`run_demo` made.

    Attributes
    ----------
    scenario, description : str
    seed : int
    true_distance_m : float
        The simulated train's distance at the end, m.
    readings : dict of str to CompensatedLog
        Per reading of :data:`READINGS` (label), every axle compensated by the paper's
        per-axle method.
    fused : CompensatedLog
        The default: the fused train odometry (ALGORITHM.md section 8).
    fused_max_error_m : float
        Max |train distance - true distance| over the run, m.
    raw_max_error_m : dict of str to float
        The same for each raw axle.
    tables : dict of str to dict
        Table I per reading.
    files : list of Path
        Every file written.
    warnings : tuple of str
    """

    scenario: str
    description: str
    seed: int
    true_distance_m: float
    readings: dict[str, Any]
    tables: dict[str, dict[str, tuple[float, float, float]]]
    fused: Any
    fused_max_error_m: float
    raw_max_error_m: dict[str, float]
    files: list[Path]
    warnings: tuple[str, ...]


def run_demo(
    folder: Path,
    *,
    seed: int = 1,
    progress: ProgressFactory = silent,
    stage: Callable[[str], None] | None = None,
) -> DemoResult:
    """Simulate ``htl``, compensate its log with both readings, write tables and figures.

    ``stage(text)`` is told each step before it starts (the command prints it).
    """
    from slipslide import plotting
    from slipslide.io.tables import write_table
    from slipslide.pipeline import compensate_log
    from slipslide.sim import load_scenario, simulate, write_run

    say = stage or (lambda text: None)
    folder.mkdir(parents=True, exist_ok=True)
    scenario = load_scenario("htl")
    say(f"1/3 simulating '{scenario.name}' (seed {seed}): {scenario.description}")
    with progress("simulate htl") as bar:
        run = simulate(scenario, np.random.default_rng(seed), progress=bar.update, seed=seed)
    files = list(write_run(run, folder))
    log_path = folder / "log.csv"
    axles_path = folder / "axles.toml"
    out = folder / "compensated.csv"
    say(f"2/3 compensating, as: slipslide compensate {log_path} --axles {axles_path} -o {out}")
    fused = compensate_log(log_path, axles_path)
    readings = {
        label: compensate_log(log_path, axles_path, method="paper", preset=p)
        for label, p in READINGS
    }
    _, variant = (readings[label] for label, _ in READINGS)
    write_table(out, fused.columns())
    write_table(folder / "intervals.csv", fused.event_columns())
    write_table(folder / "compensated-variant.csv", variant.columns())
    true_d = np.interp(fused.time_s, run.time_s, run.distance_m)
    true_d = true_d - true_d[0]
    assert fused.train is not None
    fused_err = float(np.max(np.abs(fused.train.distance_m - true_d)))
    raw_err = {
        name: float(np.max(np.abs(d - true_d)))
        for name, d in fused.train.axle_distance_raw_m.items()
    }
    files += [out, folder / "intervals.csv", folder / "compensated-variant.csv"]
    say("3/3 Table I, max |distance difference| between tachometers:")
    tables = {label: table1(r.axles, PAIRS) for label, r in readings.items()}
    truth = {"time_s": run.time_s, "speed_mps": run.speed_mps}
    for name, r in variant.axles.items():
        fig = plotting.plot_axle(
            r, truth=truth, title=f"{name}: raw vs compensated (search-back + hermite)"
        )
        files.append(plotting.save(fig, folder / f"speed-{name}.png"))
    curves = {}
    v = variant.axles
    for a in ("tach1", "tach2"):
        curves[f"{a} - tach3 uncompensated"] = v[a].distance_raw_m - v["tach3"].distance_raw_m
        curves[f"{a} - tach3 compensated"] = v[a].distance_m - v["tach3"].distance_m
    fig = plotting.plot_differences(
        variant.time_s, curves, title="distance differences (Figs. 7-8)"
    )
    files.append(plotting.save(fig, folder / "differences.png"))
    files.append(plotting.save(plotting.plot_simulation(run), folder / "simulation.png"))
    return DemoResult(
        scenario=scenario.name,
        description=scenario.description,
        seed=seed,
        true_distance_m=float(run.distance_m[-1]),
        readings=readings,
        tables=tables,
        fused=fused,
        fused_max_error_m=fused_err,
        raw_max_error_m=raw_err,
        files=files,
        warnings=tuple(w for r in (fused, *readings.values()) for w in r.warnings),
    )
