"""Named state, parameters and event records of the compiled loop (numpy structured dtypes).

Between calls the per-axle state lives in one record of :data:`STATE` and the read-only
parameters in one record of :data:`PARAMS`; the loop unpacks the fields it needs into
locals (registers) and writes them back at the end. A decided interval is one record of
:data:`EVENT`, whose fields are declared once, on :class:`slipslide.result.Event`
(the fields with ``metadata["record"]``).
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np
from numpy.typing import NDArray

from slipslide.result import Event

F8 = np.float64
I8 = np.int64

#: Per-axle state carried from one sample to the next.
STATE = np.dtype(
    [
        # observer state x = [d, v, a, j] (ALGORITHM.md §3)
        ("d", F8),
        ("v", F8),
        ("a", F8),
        ("j", F8),
        # rolling deviation: shifted sums over the window, re-seeded every N samples
        ("s1", F8),
        ("s2", F8),
        ("shift", F8),
        ("filled", I8),  # samples in the window (<= N)
        ("since_reseed", I8),
        ("pos", I8),  # ring-buffer position of the next sample, k % (N + L)
        # distance: the Euler integral of the observer speed (excluding sample k) and
        # the sum of the corrections accepted so far
        ("draw", F8),
        ("correction", F8),
        # the open interval
        ("k", I8),  # index of the next sample
        ("open", I8),  # 1 while an interval is open
        ("k1", I8),
        ("last_excursion", I8),  # last sample of it whose |a| left the quiet band
        ("last_k2", I8),  # end of the last decided interval (the next starts after it)
        ("sum_a", F8),  # sums of a and v over [k1, k]
        ("sum_v", F8),
        ("v1", F8),  # v(k1), a(k1)
        ("a1", F8),
        ("a1_mean", F8),  # mean, min and max of a over the end_average samples up to k1
        ("a1_min", F8),
        ("a1_max", F8),
        # a speed channel: empty samples since its last message (its gain's row)
        ("missed", I8),
    ],
    align=True,
)

#: Read-only parameters (Settings converted to samples and codes by slipslide.pipeline).
PARAMS = np.dtype(
    [
        ("T", F8),  # sample period, s
        ("start_threshold", F8),  # eps1, m/s^2
        ("end_threshold", F8),  # eps2, m/s^2
        ("band", F8),  # quiet band, m/s^2
        ("tolerance0", F8),  # eps3_0, m/s^2
        ("tolerance1", F8),  # eps3_1, m/s^3
        ("max_correction", F8),  # m/s (inf: off)
        ("max_interval", F8),  # s (inf: off)
        ("endpoint_tolerance", F8),  # m/s^2 (inf: off)
        ("max_chord", F8),  # m (inf: off)
        ("min_speed", F8),  # m/s
        ("max_accel", F8),  # the vehicle's largest acceleration, m/s^2 (inf: off)
        ("max_decel", F8),  # the vehicle's largest deceleration (magnitude), m/s^2
        ("quantum", F8),  # pulse distance c/P, m (the size guard's slack)
        # quantisation_sigmas > 0 (else 0): the observer's predicted quantisation noise
        ("speed_noise_var", F8),  # of its speed, (m/s)^2
        ("end_noise_var", F8),  # of an end acceleration (the mean of end_average), (m/s^2)^2
        ("window", I8),  # N, samples
        ("end_guard", I8),  # samples
        ("end_average", I8),  # samples
        ("method", I8),  # codes.Method
        ("onset", I8),  # codes.Onset
        ("end", I8),  # codes.End
        ("acceptance", I8),  # codes.Acceptance
        ("interpolation", I8),  # codes.Interpolation
    ],
    align=True,
)

#: One decided interval: the fields of :class:`slipslide.result.Event` marked ``record``.
EVENT = np.dtype(
    [(f.name, np.dtype(f.metadata["record"])) for f in fields(Event) if "record" in f.metadata],
    align=True,
)


def new_state() -> NDArray[np.void]:
    """A zeroed state record (shape ``(1,)``)."""
    return np.zeros(1, STATE)


def new_params() -> NDArray[np.void]:
    """A zeroed parameter record (shape ``(1,)``) to fill."""
    return np.zeros(1, PARAMS)


def new_events(capacity: int) -> NDArray[np.void]:
    """An event table with room for ``capacity`` records."""
    return np.zeros(capacity, EVENT)


def new_buffers(window: int, end_average: int = 1) -> NDArray[np.float64]:
    """The ring buffers: acceleration and speed over the window, the sample leaving it and
    the ``end_average - 1`` before (the end averages up to the window's oldest sample)."""
    return np.zeros((2, window + max(1, end_average)))
