"""slipslide: train odometry from axle generators, with wheel slip/slide compensation.

The method is Saab, Nasr and Badr, "Compensation of axle-generator errors due to wheel
slip and slide", IEEE Trans. Vehicular Technology 51(3), 2002: a steady-state Kalman
observer of speed and acceleration, a rolling standard deviation of the acceleration that
flags slip/slide, and a linear speed interpolation over each flagged interval that passes
a consistency test.

>>> import slipslide
>>> sorted(slipslide.__all__)[:3]
['Axle', 'AxleResult', 'CompensatedLog']
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

__all__ = [
    "Axle",
    "AxleResult",
    "CompensatedLog",
    "Estimate",
    "Event",
    "InputError",
    "Odometer",
    "Settings",
    "TrainOdometer",
    "apply_reference",
    "compensate_axle",
    "compensate_log",
    "compensate_speeds",
    "unwrap_counts",
]

# Lazy attributes keep `import slipslide` (and `slipslide --help`) free of numba.
_LAZY = {
    "Axle": "slipslide.axle",
    "AxleResult": "slipslide.result",
    "CompensatedLog": "slipslide.pipeline",
    "Event": "slipslide.result",
    "Estimate": "slipslide.odometer",
    "InputError": "slipslide.errors",
    "Odometer": "slipslide.odometer",
    "Settings": "slipslide.settings",
    "TrainOdometer": "slipslide.fusion.streaming",
    "apply_reference": "slipslide.compensator.reference",
    "compensate_axle": "slipslide.pipeline",
    "compensate_log": "slipslide.pipeline",
    "compensate_speeds": "slipslide.pipeline",
    "unwrap_counts": "slipslide.counter",
}

if TYPE_CHECKING:  # pragma: no cover
    from slipslide.axle import Axle
    from slipslide.compensator.reference import apply_reference
    from slipslide.counter import unwrap_counts
    from slipslide.errors import InputError
    from slipslide.fusion.streaming import TrainOdometer
    from slipslide.odometer import Estimate, Odometer
    from slipslide.pipeline import (
        CompensatedLog,
        compensate_axle,
        compensate_log,
        compensate_speeds,
    )
    from slipslide.result import AxleResult, Event
    from slipslide.settings import Settings


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'slipslide' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
