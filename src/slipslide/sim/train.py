"""Longitudinal train dynamics: consist mass, running, grade and curve resistance, traction.

* Running resistance: the Davis equation (W. J. Davis, "The tractive resistance of
  electric locomotives and cars", General Electric Review 29, 1926), per vehicle
  ``R [lbf/ton] = 1.3 + 29/w + b V + C a V^2 / (w n)`` with ``w`` tons per axle, ``n``
  axles, ``V`` mph, ``b = 0.045`` (cars) or ``0.03`` (locomotives), ``C a`` the drag area
  term (0.0005 * 85 ft^2 for cars, 0.0024 * 120 ft^2 for a leading locomotive). Converted
  to SI here.
* Grade: ``m g grade``; curves: AREMA 0.8 lbf/ton/degree (see :mod:`.track`).
* Rotating masses: an equivalent mass factor (freight: about 1.05; Hay, "Railroad
  Engineering", 1982).
* Tractive effort of an AC4400CW-class locomotive (GE data sheet): about 800 kN
  starting (180 klbf), 3.3 MW at the rail (4400 hp gross less auxiliaries).
* Dynamic brake about 440 kN per locomotive (GE extended-range dynamic brake, 98 klbf)
  above about 4 m/s, fading linearly to zero at standstill; air brakes on the cars.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from slipslide.errors import InputError
from slipslide.sim.track import CURVE_RESISTANCE_N_PER_KG_DEG

G = 9.80665
LBF_PER_TON_TO_N_PER_KG = 4.448222 / 907.18474
MPH = 0.44704


@dataclass(frozen=True, kw_only=True)
class Consist:
    """A freight consist: locomotives and cars.

    Attributes
    ----------
    locomotives, cars : int
    locomotive_mass_kg, car_mass_kg : float
        Per vehicle (AC4400CW about 190 t; a loaded 125-ton-capacity car about 130 t).
    locomotive_axles, car_axles : int
    rotating_mass_factor : float
    starting_tractive_effort_n, power_w, dynamic_brake_n : float
        Per locomotive.
    air_brake_decel_mps2 : float
        Deceleration the cars' air brakes give the whole train at full service, m/s^2.
    """

    locomotives: int = 4
    cars: int = 40
    locomotive_mass_kg: float = 190_000.0
    car_mass_kg: float = 130_000.0
    locomotive_axles: int = 6
    car_axles: int = 4
    rotating_mass_factor: float = 1.05
    starting_tractive_effort_n: float = 800_000.0
    power_w: float = 3.3e6
    dynamic_brake_n: float = 440_000.0
    air_brake_decel_mps2: float = 0.35

    def __post_init__(self) -> None:
        for name in ("locomotives", "locomotive_axles", "car_axles"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) > 0):
                raise InputError(
                    f"must be a whole number > 0, got {getattr(self, name)!r}",
                    field=f"consist.{name}",
                )
        if not (isinstance(self.cars, int) and self.cars >= 0):
            raise InputError(
                f"must be a whole number >= 0, got {self.cars!r}", field="consist.cars"
            )
        for name in (
            "locomotive_mass_kg",
            "car_mass_kg",
            "starting_tractive_effort_n",
            "power_w",
            "rotating_mass_factor",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0 and math.isfinite(value)):
                raise InputError(f"must be a number > 0, got {value!r}", field=f"consist.{name}")

    @property
    def mass_kg(self) -> float:
        return self.locomotives * self.locomotive_mass_kg + self.cars * self.car_mass_kg

    @property
    def effective_mass_kg(self) -> float:
        return self.rotating_mass_factor * self.mass_kg

    @property
    def powered_axles(self) -> int:
        return self.locomotives * self.locomotive_axles

    @property
    def locomotive_axle_load_n(self) -> float:
        return self.locomotive_mass_kg * G / self.locomotive_axles

    @property
    def car_axle_load_n(self) -> float:
        return self.car_mass_kg * G / self.car_axles

    def running_resistance_n(self, speed_mps: float) -> float:
        """Davis running resistance of the whole consist, N (zero at standstill)."""
        if speed_mps <= 0.0:
            return 0.0
        V = speed_mps / MPH

        def davis(mass_kg: float, axles: int, b: float, ca: float) -> float:
            w = mass_kg / 907.18474  # short tons
            per_ton = 1.3 + 29.0 / (w / axles) + b * V + ca * V * V / (w / axles * axles)
            return per_ton * w * 4.448222

        locos = davis(self.locomotive_mass_kg, self.locomotive_axles, 0.03, 0.0024 * 120)
        trailing = davis(self.locomotive_mass_kg, self.locomotive_axles, 0.03, 0.0005 * 120)
        cars = davis(self.car_mass_kg, self.car_axles, 0.045, 0.0005 * 85)
        return locos + (self.locomotives - 1) * trailing + self.cars * cars

    def tractive_limit_n(self, speed_mps: float) -> float:
        """Tractive effort available per locomotive at full notch, N."""
        return min(self.starting_tractive_effort_n, self.power_w / max(speed_mps, 0.1))

    def dynamic_brake_limit_n(self, speed_mps: float) -> float:
        """Dynamic brake effort available per locomotive, N."""
        fade = min(1.0, max(speed_mps, 0.0) / 4.0)
        return self.dynamic_brake_n * fade


def grade_and_curve_resistance_n(mass_kg: float, grade_percent: float, curve_deg: float) -> float:
    """Gravity along a grade plus AREMA curve resistance, N (positive resists motion)."""
    return mass_kg * (G * grade_percent / 100.0 + CURVE_RESISTANCE_N_PER_KG_DEG * curve_deg)
