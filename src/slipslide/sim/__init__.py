"""slipslide.sim: a freight train on a track with wheel-rail adhesion, making tachometer logs.

No public tachometer data set exists for this problem, so slipslide makes its own
evidence: a longitudinal train model (:mod:`.train`), wheel-rail creep forces
(:mod:`.adhesion`), rotational dynamics of each instrumented wheelset with anti-slip and
wheel-slide protection (:mod:`.wheelset`, :mod:`.control`), a track with curves, grades,
adhesion zones and switches (:mod:`.track`), the encoders with their wrapping
counters (:mod:`.encoder`) and a longitudinal accelerometer on the body
(:mod:`.accelerometer`). :func:`simulate` runs a :class:`Scenario` and returns the log
with its ground truth.

The estimators (observer, detector, compensator) never import this package: an
import-linter contract in ``pyproject.toml`` enforces it.
"""

from slipslide.sim.accelerometer import AccelerometerSettings
from slipslide.sim.run import SimulationResult, VehicleLimits, simulate, vehicle_limits, write_run
from slipslide.sim.scenario import Scenario, builtin_scenarios, load_scenario

__all__ = [
    "AccelerometerSettings",
    "Scenario",
    "SimulationResult",
    "VehicleLimits",
    "builtin_scenarios",
    "load_scenario",
    "simulate",
    "vehicle_limits",
    "write_run",
]
