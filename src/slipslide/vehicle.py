"""The train's own limits and its body sensor (the axles file's ``[vehicle]`` and
``[accelerometer]`` tables; ALGORITHM.md section 8).

The limits are the largest acceleration and deceleration the train can do: they bound the
fused estimator's prediction and its coasting, so they come from the vehicle, never from
a freight constant.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slipslide.errors import InputError
from slipslide.settings import check_fields, setting

#: Largest plausible longitudinal specific force of a train, m/s^2 (issue 11: |a| > 20).
MAX_SPECIFIC_FORCE_MPS2 = 20.0


def _limit(default: float, doc: str) -> Any:
    return setting(default, unit="m/s^2", above=0.0, maximum=20.0, doc=doc)


#: Vehicle classes: (max acceleration, max deceleration magnitude), m/s^2. Freight trains
#: accelerate at 0.1-0.3 m/s^2 and brake at up to about 1; multiple units and trams
#: accelerate at 1-1.5 and brake at up to 2.5-3 (emergency). The limits bound the
#: prediction and the coasting, so they are the largest the class can do.
VEHICLE_CLASSES: dict[str, tuple[float, float]] = {
    "freight": (0.5, 1.2),
    "passenger": (1.5, 3.0),
    "tram": (1.6, 3.2),
}

#: Without a [vehicle] table the most permissive class is assumed (it never clamps a real
#: train's motion; a freight file should say so for tighter coasting).
DEFAULT_CLASS = "tram"


@dataclass(frozen=True, kw_only=True)
class Vehicle:
    """The train's own limits (the axles file's ``[vehicle]`` table).

    Examples
    --------
    >>> Vehicle.of_class("freight").max_accel_mps2
    0.5
    """

    max_accel_mps2: float = _limit(
        VEHICLE_CLASSES[DEFAULT_CLASS][0], "largest acceleration the train can do"
    )
    max_decel_mps2: float = _limit(
        VEHICLE_CLASSES[DEFAULT_CLASS][1], "largest deceleration (magnitude) the train can do"
    )
    vehicle_class: str = DEFAULT_CLASS

    def __post_init__(self) -> None:
        check_fields(self, numbers_as_float=True, prefix="vehicle.")
        if self.vehicle_class not in VEHICLE_CLASSES:
            raise InputError(
                f"must be one of {', '.join(VEHICLE_CLASSES)}, got {self.vehicle_class!r}",
                field="vehicle.class",
            )

    @classmethod
    def of_class(cls, name: str) -> Vehicle:
        if name not in VEHICLE_CLASSES:
            raise InputError(
                f"must be one of {', '.join(VEHICLE_CLASSES)}, got {name!r}", field="vehicle.class"
            )
        a, d = VEHICLE_CLASSES[name]
        return cls(max_accel_mps2=a, max_decel_mps2=d, vehicle_class=name)

    @classmethod
    def from_mapping(cls, values: dict[str, Any], *, file: str | None = None) -> Vehicle:
        """From a ``[vehicle]`` table: ``class`` and/or ``max_accel_mps2``, ``max_decel_mps2``."""
        known = ("class", "max_accel_mps2", "max_decel_mps2")
        for key in values:
            if key not in known:
                raise InputError(
                    f"unknown key (known: {', '.join(known)})", file=file, field=f"vehicle.{key}"
                )
        try:
            name = values.get("class", DEFAULT_CLASS)
            if not isinstance(name, str):
                raise InputError(f"must be a string, got {name!r}", field="vehicle.class")
            base = cls.of_class(name)
            return cls(
                max_accel_mps2=values.get("max_accel_mps2", base.max_accel_mps2),
                max_decel_mps2=values.get("max_decel_mps2", base.max_decel_mps2),
                vehicle_class=name,
            )
        except InputError as exc:
            raise InputError(exc.message, file=file, field=exc.field) from None


@dataclass(frozen=True, kw_only=True)
class Accelerometer:
    """The longitudinal accelerometer: its log column and its mounting sign.

    The column holds the specific force in m/s^2, forward positive once multiplied by
    ``sign``: ``a_train + g sin(grade) + bias + noise``.
    """

    column: str
    sign: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.column, str) or not self.column.strip():
            raise InputError(
                f"must be a column name (a non-empty string), got {self.column!r}",
                field="accelerometer.column",
            )
        if isinstance(self.sign, bool) or self.sign not in (1, -1):
            raise InputError(f"must be 1 or -1, got {self.sign!r}", field="accelerometer.sign")

    @classmethod
    def from_mapping(cls, values: Any, *, file: str | None = None) -> Accelerometer:
        if not isinstance(values, dict):
            raise InputError(
                'must be a table with column = "..."', file=file, field="accelerometer"
            )
        for key in values:
            if key not in ("column", "sign"):
                raise InputError(
                    "unknown key (known: column, sign)", file=file, field=f"accelerometer.{key}"
                )
        if "column" not in values:
            raise InputError(
                "missing (the log column of the accelerometer)",
                file=file,
                field="accelerometer.column",
            )
        try:
            return cls(column=values["column"], sign=values.get("sign", 1))
        except InputError as exc:
            raise InputError(exc.message, file=file, field=exc.field) from None


def no_vehicle_message(axles_file: str | Path) -> str:
    """The warning for an axles file without a ``[vehicle]`` table (README, Vehicle limits):
    the most permissive class's limits are assumed, which a slower train's slips stay
    under."""
    v = Vehicle()
    return (
        f"{axles_file}: no [vehicle] table: a tram's limits are assumed (up to "
        f"{v.max_accel_mps2:g} m/s^2 accelerating, {v.max_decel_mps2:g} braking), under which "
        'a freight train\'s slips go unflagged: say class = "freight", "passenger" or '
        '"tram" (or max_accel_mps2, max_decel_mps2)'
    )
