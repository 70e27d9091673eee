"""Writing a generated run as the four files of ``slipslide simulate``, and the command.

Every file is written to a temporary name and renamed (``slipslide.io.atomic``), so a
failed write never leaves half a file or clobbers an older one.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from slipslide.errors import InputError
from slipslide.io.atomic import write_text_atomic
from slipslide.io.tables import write_table
from slipslide.railsim.run import ACCEL_COLUMN, RailRun, generate


def axles_toml(run: RailRun) -> str:
    """The axles file of a run (declared circumferences; the truth is in truth.csv)."""
    lines = [
        f"# written by slipslide.railsim, scenario {run.scenario}",
        f"sample_rate_hz = {run.sample_rate_hz!r}",
        "",
        "[vehicle]",
        f'class = "{run.vehicle_class}"',
        f"max_accel_mps2 = {round(run.max_accel_mps2, 4)!r}",
        f"max_decel_mps2 = {round(run.max_decel_mps2, 4)!r}",
    ]
    if run.accel_mps2 is not None:
        lines += ["", "[accelerometer]", f'column = "{ACCEL_COLUMN}"', f"sign = {run.accel_sign}"]
    for w in run.wheels:
        lines += [
            "",
            f"[axles.{w.name}]",
            f"circumference_m = {round(w.circumference_declared_m, 6)!r}",
            f"pulses_per_rev = {w.pulses_per_rev}",
            f"counter_bits = {w.counter_bits}",
            f"powered = {'true' if w.powered else 'false'}",
        ]
        if not w.braked:  # an unbraked wagon's wheel: the axles file says so
            lines.append("braked = false")
    return "\n".join(lines) + "\n"


def log_columns(run: RailRun) -> dict[str, np.ndarray]:
    columns: dict[str, np.ndarray] = {"time_s": np.round(run.time_s, 9)}
    columns.update(run.counters)
    if run.accel_mps2 is not None:
        columns[ACCEL_COLUMN] = run.accel_mps2
    return columns


def truth_columns(run: RailRun) -> dict[str, np.ndarray]:
    columns: dict[str, np.ndarray] = {
        "time_s": np.round(run.time_s, 9),
        "distance_m": run.distance_m,
        "speed_mps": run.speed_mps,
        "accel_mps2": run.true_accel_mps2,
    }
    for name in run.axle_names:
        columns[f"{name}_wheel_speed_mps"] = run.wheel_speed_mps[name]
        columns[f"{name}_wheel_distance_m"] = run.wheel_distance_m[name]
        columns[f"{name}_adhered_distance_m"] = run.adhered_distance_m[name]
    return columns


def event_columns(run: RailRun) -> dict[str, list]:
    return {
        "axle": [e.axle for e in run.events],
        "start_s": [round(float(e.start_s), 9) for e in run.events],
        "end_s": [round(float(e.end_s), 9) for e in run.events],
        "kind": [e.kind for e in run.events],
    }


def write_run(run: RailRun, folder: str | Path) -> list[Path]:
    """Write ``log.csv``, ``axles.toml``, ``truth.csv``, ``events.csv`` into ``folder``."""
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", file=str(out))
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "log.csv", out / "axles.toml", out / "truth.csv", out / "events.csv"]
    write_table(paths[0], log_columns(run))
    write_text_atomic(paths[1], axles_toml(run))
    write_table(paths[2], truth_columns(run))
    events = event_columns(run)
    if not run.events:  # a header-only file still names and types its columns
        import pyarrow as pa

        events = {
            "axle": pa.array([], pa.string()),
            "start_s": pa.array([], pa.float64()),
            "end_s": pa.array([], pa.float64()),
            "kind": pa.array([], pa.string()),
        }
    write_table(paths[3], events)
    return paths


def main_simulate2(args: argparse.Namespace) -> int:
    """The command hook: ``args.scenario``, ``args.seed``, ``args.output`` and optionally
    ``args.rate`` (Hz). Prints one summary line and the files written; returns 0."""
    rate = getattr(args, "rate", None)
    run = generate(args.scenario, np.random.default_rng(args.seed), sample_rate_hz=rate)
    paths = write_run(run, args.output)
    kinds = ", ".join(
        f"{sum(e.kind == k for e in run.events)} {k}" for k in ("slip", "slide", "stiction", "dead")
    )
    print(
        f"railsim {run.scenario}, seed {args.seed}: {run.vehicle_class}, "
        f"{len(run.wheels)} axles, {run.time_s[-1]:.1f} s, {run.distance_m[-1]:.1f} m, "
        f"events: {kinds}"
    )
    for p in paths:
        print(f"wrote {p}")
    return 0
