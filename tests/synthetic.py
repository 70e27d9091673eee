"""Shared helpers: synthetic encoder logs with known speed and optional slips."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slipslide import Axle

AXLE = Axle(circumference_m=3.0188, name="tach3")


def counts_from_distance(
    distance_m: np.ndarray, axle: Axle = AXLE, phase: float = 0.0, start: int = 0
) -> np.ndarray:
    """Raw wrapped counter readings of a wheel that rolled ``distance_m``."""
    pulses = np.floor(distance_m / axle.pulse_distance_m + phase).astype(np.int64)
    return (pulses - pulses[0] + start) % axle.counter_modulus


def profile(
    rng: np.random.Generator,
    n: int,
    rate: float = 100.0,
    slips: int = 0,
    slip_amp: float = 0.6,
    accel_range: tuple[float, float] = (-0.05, 0.25),
) -> tuple[np.ndarray, np.ndarray]:
    """A smooth run from rest (speed in m/s) and the wheel speed with slip bursts added."""
    T = 1.0 / rate
    knots = np.sort(rng.uniform(0, n, 6).astype(int))
    accel = np.zeros(n)
    levels = rng.uniform(accel_range[0], accel_range[1], knots.size)
    for k, level in zip(knots, levels, strict=True):
        accel[k:] = level
    speed = np.maximum(np.cumsum(accel) * T, 0.0)
    speed = np.convolve(speed, np.ones(200) / 200, mode="same")
    wheel = speed.copy()
    for _ in range(slips):
        k = int(rng.integers(n // 5, n - 800))
        width = int(rng.integers(100, 300))
        t = np.arange(width)
        burst = slip_amp * np.sin(np.pi * t / width) * (1 + 0.5 * np.sin(2 * np.pi * 3 * t / width))
        wheel[k : k + width] += burst * (speed[k] > 1.0)
    return speed, wheel


def with_ramp(
    speed: np.ndarray, wheel: np.ndarray, accel: float = 0.3, rate: float = 100.0
) -> tuple[np.ndarray, np.ndarray, int]:
    """Prepend a start from rest (the paper's start) at ``accel``; returns the offset too."""
    n0 = int(speed[0] / accel * rate) + 500
    ramp = np.minimum(np.arange(n0) / rate * accel, speed[0])
    return np.concatenate([ramp, speed]), np.concatenate([ramp, wheel]), n0


def flicker(n: int, rng: np.random.Generator) -> np.ndarray:
    """Where an up/down encoder rocking at a pulse edge reads one pulse back: on and off
    in turns, 1-29 samples each (a boolean mask of ``n`` samples)."""
    out, k, on = np.zeros(n, bool), 0, False
    while k < n:
        d = int(rng.integers(1, 30))
        out[k : k + d] = on
        on, k = not on, k + d
    return out


def write_csv(path: Path, cols: dict[str, np.ndarray]) -> None:
    """A log as CSV: ``time_s`` as exact floats, every other column as integers."""
    names = list(cols)
    lines = [",".join(names)]
    for row in zip(*(cols[n] for n in names), strict=True):
        lines.append(
            ",".join(
                repr(float(v)) if n == "time_s" else str(int(v))
                for n, v in zip(names, row, strict=True)
            )
        )
    path.write_text("\n".join(lines) + "\n")
