"""Axle encoders: pulses per revolution, an M-bit wrapping counter, sampling.

The pulse count of an axle is ``floor(P * s_w / c_true + phase)`` with ``s_w`` the
distance rolled by the wheel surface and ``c_true = c * (1 + calibration_error)`` the
true circumference, while the log states the nominal ``c``. The counter holds the
count modulo ``2**M`` and starts at a random value. Optional defects for robustness
tests: sampling-time jitter, dropped samples (rows missing from the log) and one-sample
spikes (a reading replaced by a random value); per axle, a dead span (no pulses at all
for a while: the counter holds still and the distance rolled meanwhile is lost).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from slipslide.errors import InputError


@dataclass(frozen=True, kw_only=True)
class EncoderSettings:
    """Encoder, counter and logger defects shared by the instrumented axles."""

    pulses_per_rev: int = 60
    counter_bits: int = 16
    jitter_s: float = 0.0
    drop_probability: float = 0.0
    spike_probability: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.pulses_per_rev, int) and self.pulses_per_rev > 0):
            raise InputError("must be a whole number > 0", field="encoder.pulses_per_rev")
        if not (isinstance(self.counter_bits, int) and 1 <= self.counter_bits <= 63):
            raise InputError("must be a whole number from 1 to 63", field="encoder.counter_bits")
        for name in ("jitter_s", "drop_probability", "spike_probability"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value >= 0 and math.isfinite(value)):
                raise InputError(f"must be a number >= 0, got {value!r}", field=f"encoder.{name}")
        if self.drop_probability >= 0.5 or self.spike_probability >= 0.5:
            raise InputError("probabilities must be < 0.5", field="encoder")


def counter_readings(
    wheel_distance_m: NDArray[np.float64],
    true_circumference_m: float,
    enc: EncoderSettings,
    rng: np.random.Generator,
) -> NDArray[np.int64]:
    """Raw counter values at the sample times from the wheel's rolled distance."""
    phase = rng.random()
    start = int(rng.integers(0, 1 << enc.counter_bits))
    pulses = np.floor(wheel_distance_m * (enc.pulses_per_rev / true_circumference_m) + phase)
    counts = (pulses.astype(np.int64) + start) % (1 << enc.counter_bits)
    if enc.spike_probability > 0:
        spikes = rng.random(counts.size) < enc.spike_probability
        spikes[0] = False
        counts[spikes] = rng.integers(0, 1 << enc.counter_bits, int(spikes.sum()))
    return counts


def dead_span_distance(
    wheel_distance_m: NDArray[np.float64],
    time_s: NDArray[np.float64],
    start_s: float,
    duration_s: float,
) -> NDArray[np.float64]:
    """The distance an encoder counts when it gives no pulses from ``start_s`` for
    ``duration_s``: it holds still over the span and the distance rolled meanwhile is lost.
    """
    if duration_s <= 0:
        return wheel_distance_m
    dead = (time_s >= start_s) & (time_s < start_s + duration_s)
    steps = np.diff(wheel_distance_m, prepend=wheel_distance_m[:1])
    steps[dead] = 0.0
    return np.asarray(wheel_distance_m[0] + np.cumsum(steps), dtype=np.float64)
