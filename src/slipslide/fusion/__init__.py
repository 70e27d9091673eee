"""Fused train odometry over every axle and an accelerometer (ALGORITHM.md section 8).

Beyond the paper (which leaves multi-sensor fusion out of scope, Section II): one train
state observed by every axle generator, each axle left out while it slips, slides or is
dead, free-rolling axles preferred, coasting on the accelerometer (or the last trusted
acceleration) when no axle can be trusted. The exact algorithm is ``docs/fusion.md``.
"""

from slipslide.fusion.estimator import AxleInterval, FusionResult, fuse
from slipslide.fusion.settings import FusionSettings
from slipslide.fusion.streaming import TrainEstimate, TrainOdometer
from slipslide.vehicle import VEHICLE_CLASSES, Accelerometer, Vehicle

__all__ = [
    "VEHICLE_CLASSES",
    "Accelerometer",
    "AxleInterval",
    "FusionResult",
    "FusionSettings",
    "TrainEstimate",
    "TrainOdometer",
    "Vehicle",
    "fuse",
]
