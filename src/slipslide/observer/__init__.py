"""The speed and acceleration observer (ALGORITHM.md §3; paper Section III-B, eq. 6).

A Kalman filter on the constant-jerk-derivative model observes distance, speed,
acceleration and jerk from the encoder distance. :mod:`.model` holds the model and the
gains (the compiled recursion is :mod:`slipslide.engine.observer`).
"""

from slipslide.observer.model import ObserverGains, observer_gains, steady_state_gain
from slipslide.observer.observe import Observation, observe

__all__ = ["Observation", "ObserverGains", "observe", "observer_gains", "steady_state_gain"]
