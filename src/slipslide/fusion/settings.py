"""Settings of the fused train odometry and the vehicle's limits (ALGORITHM.md section 8).

Every field is declared once, with its unit, its range and why it has its default, in the
field's metadata; validation and the settings-file keys are derived from it. All are
physical quantities, so one file serves a 10 Hz and a 1000 Hz log.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from slipslide.errors import InputError


def _f(default: float, unit: str, lo: float, hi: float, doc: str, *, open_lo: bool = True) -> Any:
    return field(
        default=default, metadata={"unit": unit, "range": (lo, hi), "open_lo": open_lo, "doc": doc}
    )


def _validate(obj: object, prefix: str = "") -> None:
    for f in fields(obj):  # type: ignore[arg-type]
        meta = f.metadata
        if "range" not in meta:
            continue
        value = getattr(obj, f.name)
        lo, hi = meta["range"]
        ok = (
            not isinstance(value, bool)
            and isinstance(value, int | float)
            and math.isfinite(value)
            and (value > lo if meta["open_lo"] else value >= lo)
            and value <= hi
        )
        if not ok:
            op = ">" if meta["open_lo"] else ">="
            raise InputError(
                f"must be a number {op} {lo:g} and <= {hi:g} ({meta['unit']}), got {value!r}",
                field=prefix + f.name,
            )
        object.__setattr__(obj, f.name, float(value))


@dataclass(frozen=True, kw_only=True)
class FusionSettings:
    """Tunables of the fused estimator (docs/fusion.md, Inputs).

    Examples
    --------
    >>> FusionSettings().readmit_s
    1.0
    >>> FusionSettings(speed_gate_mps=-1)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    slipslide.errors.InputError: field 'speed_gate_mps': must be a number > 0 ... got -1
    """

    jerk_rate_std_mps4: float = _f(
        1.0, "m/s^4", 0.0, 1e4, "sigma_u of each axle's observer (ALGORITHM.md section 3)"
    )
    speed_gate_mps: float = _f(
        0.1, "m/s", 0.0, 10.0, "fixed part of the gate on an axle's speed against the train's"
    )
    speed_gate_ratio: float = _f(
        0.02, "1", 0.0, 0.5, "part of the gate proportional to speed (creep of driven wheels)"
    )
    speed_gate_pulse_s: float = _f(
        0.5, "s", 0.0, 60.0, "the gate adds one pulse distance per this time (quantisation)"
    )
    drift_time_s: float = _f(
        5.0, "s", 0.0, 600.0, "time constant of the drift mean that catches slow creep drift"
    )
    drift_gate_mps: float = _f(0.03, "m/s", 0.0, 10.0, "fixed part of the drift gate")
    drift_gate_ratio: float = _f(
        0.005, "1", 0.0, 0.5, "part of the drift gate proportional to speed"
    )
    readmit_s: float = _f(
        1.0, "s", 0.0, 600.0, "an axle must agree this long before it is used again"
    )
    bias_time_s: float = _f(
        10.0, "s", 0.0, 1e5, "time constant of the accelerometer bias (incl. g sin(grade))"
    )
    scale_prior_m: float = _f(
        200.0, "m", 0.0, 1e7, "streaming scale estimate: prior weight of scale 1, in metres"
    )
    max_scale_deviation: float = _f(
        0.02, "1", 0.0, 0.5, "a circumference scale stays within 1 +/- this"
    )
    bound_pulses: float = _f(
        2.0, "pulses", 0.0, 1e3, "quantisation part of the distance bounds", open_lo=False
    )
    circumference_tolerance: float = _f(
        0.003,
        "1",
        0.0,
        0.5,
        "relative uncertainty of the reference wheels' circumference (bounds)",
        open_lo=False,
    )
    speed_uncertainty_mps: float = _f(
        0.05,
        "m/s",
        0.0,
        10.0,
        "speed uncertainty at the ends of a bridged span (bounds)",
        open_lo=False,
    )
    accel_uncertainty_mps2: float = _f(
        0.05, "m/s^2", 0.0, 10.0, "accelerometer's acceleration uncertainty while coasting"
    )
    coast_accel_ratio: float = _f(
        0.25,
        "1",
        0.0,
        1.0,
        "without accelerometer: coasting uncertainty as a share of the"
        " vehicle's acceleration range (bounds)",
    )
    leak_s: float = _f(
        0.5,
        "s",
        0.0,
        60.0,
        "causal bounds: time a slip may pull the distance before it is caught",
        open_lo=False,
    )

    track_time_s: float = _f(
        2.0,
        "s",
        0.0,
        600.0,
        "time constant of the slow train tracker an axle is tested"
        " against (events faster than this are seen even on the only reference axle)",
    )
    accel_margin_mps2: float = _f(
        0.5,
        "m/s^2",
        0.0,
        50.0,
        "an axle accelerating beyond the vehicle's limits by more than this is anomalous",
        open_lo=False,
    )

    standin_ratio: float = _f(
        0.2,
        "1",
        0.0,
        1.0,
        "while driven axles stand in for the free-rolling ones, the"
        " tracker follows them with this share of its gain",
        open_lo=False,
    )
    relock_s: float = _f(
        3.0,
        "s",
        0.0,
        3600.0,
        "a coast this long ends on the axles once they agree with each"
        " other and move as the train can (a coast must not outlive the wheels' recovery)",
    )
    max_coast_s: float = _f(
        10.0,
        "s",
        0.0,
        3600.0,
        "with an accelerometer, a coast this long relocks on the"
        " wheels even where they disagree with its prediction (a coast must not run away)",
    )
    standing_speed_mps: float = _f(
        0.05,
        "m/s",
        0.0,
        10.0,
        "a wheel slower than this while another rolls faster than"
        " rolling_speed_mps is locked or its sensor dead",
    )
    rolling_speed_mps: float = _f(1.0, "m/s", 0.0, 100.0, "see standing_speed_mps")
    accel_track_ratio: float = _f(
        0.2,
        "1",
        0.0,
        1.0,
        "with an accelerometer the tracker follows the axles with this"
        " share of its gain (the accelerometer predicts; the axles only correct)",
    )
    jerk_limit_mps3: float = _f(
        2.0,
        "m/s^3",
        0.0,
        1e3,
        "without accelerometer, the predicted train acceleration"
        " follows the trusted axles no faster than this (brakes and notches build up over"
        " seconds; a wheel's slip or stiction is faster)",
    )
    low_speed_mps: float = _f(
        1.0,
        "m/s",
        0.0,
        100.0,
        "below this speed the pulses are sparse and the speed gate"
        " widens linearly towards standstill",
    )
    low_speed_gate_mps: float = _f(
        0.2, "m/s", 0.0, 10.0, "what the speed gate gains at standstill", open_lo=False
    )

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def from_mapping(cls, values: dict[str, Any], *, file: str | None = None) -> FusionSettings:
        """Build from a settings table (``[fusion]``), naming the file and key on error."""
        known = {f.name for f in fields(cls)}
        for key in values:
            if key not in known:
                raise InputError(
                    f"unknown fusion setting (known: {', '.join(sorted(known))})",
                    file=file,
                    field=f"fusion.{key}",
                )
        try:
            return cls(**values)
        except InputError as exc:
            raise InputError(exc.message, file=file, field=f"fusion.{exc.field}") from None
