"""Vehicles of the second generator: freight trains, passenger multiple units, trams.

A vehicle is the train's lumped longitudinal dynamics (mass, traction, brakes, running
resistance) plus the instrumented wheels, each simulated as its own rotating body with
its own load, inertia, drive, brake, anti-slip controller and wheel-slide protection.
The wheels of the train that carry no sensor are not simulated one by one: they deliver
their share of the demanded force, capped by the adhesion under the leading vehicle.

Class figures (public orders of magnitude, each drawn per seed around them):

* freight: 2-4 six-axle locomotives of 135 t, 2000-4500 t in all; starting tractive
  effort about 350 kN per locomotive, so 0.1-0.3 m/s^2; air brakes, 0.4-0.6 m/s^2
  service, 0.7-1.0 m/s^2 emergency, slow cylinders (seconds); no wheel-slide protection
  on the wagons.
* passenger multiple unit: 4 cars, 180-300 t, half the axles powered; 1.0 m/s^2,
  1.0-1.2 m/s^2 service, 1.5-2.5 m/s^2 emergency; wheel-slide protection everywhere.
* tram: 30-40 t, two thirds of the wheels powered; 1.2-1.5 m/s^2, 1.2-1.5 m/s^2
  service, 2.5-3.0 m/s^2 emergency of which about 1 m/s^2 from magnetic track brakes
  (independent of adhesion).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

G = 9.81

#: The structured record the engine reads for the whole train (one element).
VEHICLE_DTYPE = np.dtype(
    [
        ("mass_kg", "f8"),
        ("mass_eff_kg", "f8"),
        ("traction_n", "f8"),
        ("power_w", "f8"),
        ("notches", "i8"),
        ("brake_steps", "i8"),
        ("service_decel_mps2", "f8"),
        ("emergency_adhesion_decel_mps2", "f8"),
        ("track_brake_decel_mps2", "f8"),
        ("motor_lag_s", "f8"),
        ("brake_apply_s", "f8"),
        ("brake_release_s", "f8"),
        ("resist0_mps2", "f8"),
        ("resist1_per_s", "f8"),
        ("resist2_per_m", "f8"),
        ("powered_units", "f8"),
        ("rest_powered_units", "f8"),
        ("rest_powered_load_n", "f8"),
        ("rest_braked_load_n", "f8"),
        ("braked_load_n", "f8"),
        ("length_m", "f8"),
    ]
)

#: One record per instrumented wheel (or wheelset).
WHEEL_DTYPE = np.dtype(
    [
        ("offset_m", "f8"),
        ("load_n", "f8"),
        ("mass_eq_kg", "f8"),
        ("powered", "f8"),
        ("braked", "f8"),
        ("wsp", "f8"),
        ("creep_low", "f8"),
        ("creep_high", "f8"),
        ("cut_rate_per_s", "f8"),
        ("restore_rate_per_s", "f8"),
        ("cut_floor", "f8"),
        ("wsp_release_creep", "f8"),
        ("wsp_reapply_creep", "f8"),
        ("wsp_decel_mps2", "f8"),
        ("drift_hold_s", "f8"),
    ]
)


@dataclass(frozen=True, kw_only=True)
class Wheel:
    """One instrumented wheel (wheelset, or independent wheel on a tram).

    Parameters
    ----------
    name : str
        The log column.
    bogie : int
        Bogie number; a dead-bogie fault takes out every wheel of one bogie.
    offset_m : float
        Distance behind the train's front, m.
    powered : bool
    braked : bool
        Whether its friction brake works (a freight reference axle may have it cut out).
    wsp : bool
        Wheel-slide protection on this wheel.
    load_n : float
        Normal force on the rail, N.
    mass_eq_kg : float
        Rotating inertia referred to the tread, ``J / r^2`` (motor and gear included), kg.
    circumference_declared_m, circumference_true_m : float
        What the axles file says, and what the wheel really has, m.
    pulses_per_rev, counter_bits : int
    creep_low, creep_high : float
        Anti-slip controller: torque is cut while the creep exceeds ``creep_high`` and
        restored while it is below ``creep_low``.
    cut_rate_per_s, restore_rate_per_s, cut_floor : float
        How fast the torque factor falls and recovers (1/s) and its floor.
    wsp_release_creep, wsp_reapply_creep : float
        Wheel-slide protection: release below ``-wsp_release_creep`` (or when the wheel
        decelerates ``wsp_decel_mps2`` faster than the train), reapply above
        ``-wsp_reapply_creep``.
    drift_hold_s : float
        A drifting wheel (creep above ``creep_low``) is let drift this long, s, before
        the controller cuts the torque to re-adhere it (``inf``: never).
    """

    name: str
    bogie: int
    offset_m: float
    powered: bool
    braked: bool
    wsp: bool
    load_n: float
    mass_eq_kg: float
    circumference_declared_m: float
    circumference_true_m: float
    pulses_per_rev: int
    counter_bits: int
    creep_low: float
    creep_high: float
    cut_rate_per_s: float
    restore_rate_per_s: float
    cut_floor: float
    wsp_release_creep: float
    wsp_reapply_creep: float
    wsp_decel_mps2: float = 4.0
    drift_hold_s: float = float("inf")

    def __post_init__(self) -> None:
        if not (self.load_n > 0 and self.mass_eq_kg > 0):
            raise ValueError(f"wheel {self.name}: load_n and mass_eq_kg must be > 0")
        if not (self.circumference_declared_m > 0 and self.circumference_true_m > 0):
            raise ValueError(f"wheel {self.name}: circumferences must be > 0")
        if not 0 <= self.creep_low < self.creep_high:
            raise ValueError(f"wheel {self.name}: need 0 <= creep_low < creep_high")
        if not 0 < self.wsp_reapply_creep < self.wsp_release_creep:
            raise ValueError(f"wheel {self.name}: need 0 < wsp_reapply < wsp_release")


@dataclass(frozen=True, kw_only=True)
class Vehicle:
    """The train: lumped dynamics and its instrumented wheels.

    Forces are in N, accelerations in m/s^2 (decelerations as positive magnitudes).
    ``max_accel_mps2`` and ``max_decel_mps2`` are what the axles file declares.
    """

    vehicle_class: str
    mass_kg: float
    rotating_mass_factor: float
    traction_n: float
    power_w: float
    notches: int
    brake_steps: int
    service_decel_mps2: float
    emergency_decel_mps2: float
    track_brake_decel_mps2: float
    motor_lag_s: float
    brake_apply_s: float
    brake_release_s: float
    resist0_mps2: float
    resist1_per_s: float
    resist2_per_m: float
    powered_units: int
    powered_unit_load_n: float
    length_m: float
    wheels: tuple[Wheel, ...]

    def __post_init__(self) -> None:
        if self.vehicle_class not in ("freight", "passenger", "tram"):
            raise ValueError(f"unknown vehicle class {self.vehicle_class!r}")
        if not self.wheels:
            raise ValueError("a vehicle needs at least one instrumented wheel")
        names = [w.name for w in self.wheels]
        if len(set(names)) != len(names):
            raise ValueError(f"wheel names repeat: {names}")
        simulated_powered = sum(w.powered for w in self.wheels)
        if simulated_powered > self.powered_units:
            raise ValueError("more powered instrumented wheels than powered units")
        if self.notches < 1 or self.brake_steps < 1:
            raise ValueError("need at least one notch and one brake step")

    @property
    def max_accel_mps2(self) -> float:
        """Nominal starting acceleration, m/s^2 (tractive effort over mass)."""
        return self.traction_n / self.mass_kg

    @property
    def max_decel_mps2(self) -> float:
        """Emergency deceleration (magnitude), m/s^2."""
        return self.emergency_decel_mps2

    def records(self) -> tuple[NDArray, NDArray]:
        """The engine's structured arrays: one vehicle record, one record per wheel."""
        weight = self.mass_kg * G
        sim_load = sum(w.load_n for w in self.wheels)
        sim_braked = sum(w.load_n for w in self.wheels if w.braked)
        rest_powered = self.powered_units - sum(w.powered for w in self.wheels)
        v = np.zeros(1, VEHICLE_DTYPE)
        r = v[0]
        r["mass_kg"] = self.mass_kg
        r["mass_eff_kg"] = self.mass_kg * (1.0 + self.rotating_mass_factor)
        r["traction_n"] = self.traction_n
        r["power_w"] = self.power_w
        r["notches"] = self.notches
        r["brake_steps"] = self.brake_steps
        r["service_decel_mps2"] = self.service_decel_mps2
        r["emergency_adhesion_decel_mps2"] = self.emergency_decel_mps2 - self.track_brake_decel_mps2
        r["track_brake_decel_mps2"] = self.track_brake_decel_mps2
        r["motor_lag_s"] = self.motor_lag_s
        r["brake_apply_s"] = self.brake_apply_s
        r["brake_release_s"] = self.brake_release_s
        r["resist0_mps2"] = self.resist0_mps2
        r["resist1_per_s"] = self.resist1_per_s
        r["resist2_per_m"] = self.resist2_per_m
        r["powered_units"] = self.powered_units
        r["rest_powered_units"] = rest_powered
        r["rest_powered_load_n"] = self.powered_unit_load_n
        # wheels without a sensor brake with the load they carry; a simulated wheel
        # whose brake is cut out carries load but no brake force
        r["rest_braked_load_n"] = max(weight - sim_load, 0.0)
        r["braked_load_n"] = max(weight - sim_load, 0.0) + sim_braked
        r["length_m"] = self.length_m
        w = np.zeros(len(self.wheels), WHEEL_DTYPE)
        for i, wheel in enumerate(self.wheels):
            w[i]["offset_m"] = wheel.offset_m
            w[i]["load_n"] = wheel.load_n
            w[i]["mass_eq_kg"] = wheel.mass_eq_kg
            w[i]["powered"] = float(wheel.powered)
            w[i]["braked"] = float(wheel.braked)
            w[i]["wsp"] = float(wheel.wsp)
            w[i]["creep_low"] = wheel.creep_low
            w[i]["creep_high"] = wheel.creep_high
            w[i]["cut_rate_per_s"] = wheel.cut_rate_per_s
            w[i]["restore_rate_per_s"] = wheel.restore_rate_per_s
            w[i]["cut_floor"] = wheel.cut_floor
            w[i]["wsp_release_creep"] = wheel.wsp_release_creep
            w[i]["wsp_reapply_creep"] = wheel.wsp_reapply_creep
            w[i]["wsp_decel_mps2"] = wheel.wsp_decel_mps2
            w[i]["drift_hold_s"] = min(wheel.drift_hold_s, 1e9)
        return v, w
