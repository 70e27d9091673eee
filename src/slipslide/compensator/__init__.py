"""Slip/slide compensation (ALGORITHM.md §4 steps 5-7) and the truncation baseline (§5).

A closed interval ``[k1, k2]`` gets a candidate speed, the straight line from ``v(k1)``
to ``v(k2)``; it replaces the observed speed when the Step 5 consistency test passes.
The compiled close-and-test step lives in :mod:`slipslide.engine.compensator`;
:mod:`.interpolation` holds the array form that rebuilds the compensated speed,
:mod:`.truncation` the §5 baseline,
:mod:`.reference` the rebuilding of refused intervals from another axle (beyond the paper).
"""

from slipslide.compensator.interpolation import hermite_intervals, interpolate_intervals
from slipslide.compensator.reference import apply_reference
from slipslide.compensator.truncation import Truncated, truncate_acceleration

__all__ = [
    "Truncated",
    "apply_reference",
    "hermite_intervals",
    "interpolate_intervals",
    "truncate_acceleration",
]
