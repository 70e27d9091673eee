"""A second, independently written generator of axle-counter logs (issue 11, item 5).

Written from physics and public figures without reading :mod:`slipslide.sim`, so that
settings chosen on one generator's logs can be reported on the other's. It differs from
the main simulator in its dynamics: a driver with discrete notches and brake steps,
speed limits at curve entries with braking curves, stations; traction capped by the
available adhesion with an anti-slip controller (and one that lets the wheels drift at
2-10 % creep); wheel-slide protection that releases and reapplies; freight wagons
without it that lock; simultaneous slip of every powered wheel on one contaminated
stretch; grades; an accelerometer with bias, drift, noise and body vibration; a dead
bogie; 0.2-1 % circumference errors.

Estimators never import this package (import-linter contract in ``pyproject.toml``).

Examples
--------
>>> import numpy as np
>>> from slipslide import railsim
>>> run = railsim.generate("single-axle", np.random.default_rng(1), sample_rate_hz=10.0)
>>> run.axle_names
['ax1']
"""

from slipslide.railsim.adhesion import CONDITIONS, RailCondition, adhesion_coefficient
from slipslide.railsim.run import RailRun, generate, scenario_names
from slipslide.railsim.scenario import SCENARIOS, RailScenario
from slipslide.railsim.truth import RailEvent
from slipslide.railsim.write import main_simulate2, write_run

__all__ = [
    "CONDITIONS",
    "SCENARIOS",
    "RailCondition",
    "RailEvent",
    "RailRun",
    "RailScenario",
    "adhesion_coefficient",
    "generate",
    "main_simulate2",
    "scenario_names",
    "write_run",
]
