"""The axles file (TOML) and the settings file.

Axles file::

    sample_rate_hz = 100.0          # optional
    [axles.tach1]
    circumference_m = 2.9714        # required, > 0
    pulses_per_rev = 60             # default 60
    counter_bits = 16               # default 16, 1..63
    powered = true                  # optional; unpowered axles are the fusion's reference
    braked = true                   # default true; false: an unbraked (measuring) axle
    column = "AX1_CNT"              # optional: the log's column (MDF channel) for this axle
    signal = "counter"              # "counter" (default), "speed_mps" or "speed_kmh"
    [axles.ax2]                     # a speed channel: the bus's wheel speed
    signal = "speed_kmh"            #   circumference_m optional (informative)
    resolution = 0.1                #   required: the signal's resolution, in its units
    noise_std_mps = 0.0             #   optional: noise beyond quantisation, m/s
    [vehicle]                       # optional: class = "freight" | "passenger" | "tram",
    class = "freight"               #   max_accel_mps2, max_decel_mps2 (m/s^2, > 0)
    [accelerometer]                 # optional: the log column of the accelerometer
    column = "accel_mps2"           #   (m/s^2, forward positive), sign = 1 or -1
    [fusion]                        # optional, every key of slipslide.fusion.FusionSettings
    [settings]                      # optional, every key of slipslide.Settings
    window_s = 5.0

A settings file (``--settings FILE``) holds the keys of :class:`~slipslide.Settings`,
at the top level or in a ``[settings]`` table.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slipslide.axle import Axle
from slipslide.errors import InputError
from slipslide.settings import Settings
from slipslide.vehicle import Accelerometer, Vehicle

_AXLE_KEYS = (
    "circumference_m",
    "pulses_per_rev",
    "counter_bits",
    "powered",
    "braked",
    "column",
    "signal",
    "resolution",
    "noise_std_mps",
)
#: Keys that only a counter has.
_COUNTER_KEYS = ("pulses_per_rev", "counter_bits")
_TOP_KEYS = ("axles", "settings", "sample_rate_hz", "vehicle", "accelerometer", "fusion")


@dataclass(frozen=True, kw_only=True)
class AxlesConfig:
    """What an axles file says."""

    axles: dict[str, Axle]
    sample_rate_hz: float | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    #: The ``[vehicle]`` table (None: not given, the most permissive class is assumed).
    vehicle: Vehicle | None = None
    #: The ``[accelerometer]`` table, if the log has one.
    accelerometer: Accelerometer | None = None
    #: The ``[fusion]`` table (validated by :class:`~slipslide.fusion.FusionSettings`).
    fusion: dict[str, Any] = field(default_factory=dict)
    #: The log column of each axle that names one (``column = "AX1_CNT"``).
    columns: dict[str, str] = field(default_factory=dict)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, every failure an :class:`InputError` naming the file."""
    from slipslide.io.formats import check_regular_file

    p = check_regular_file(path, "TOML file")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", file=str(path)) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("not a TOML text file (not UTF-8: binary data?)", file=str(path)) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"malformed TOML: {exc}", file=str(path)) from None


def read_axles(path: str | Path) -> AxlesConfig:
    """Read and validate an axles file."""
    file = str(path)
    data = read_toml(path)
    for key in data:
        if key not in _TOP_KEYS:
            raise InputError(
                "unknown top-level key (expected sample_rate_hz, [axles.*], [vehicle],"
                " [accelerometer], [fusion], [settings])",
                file=file,
                field=key,
            )
    rate = data.get("sample_rate_hz")
    if rate is not None:
        if (
            isinstance(rate, bool)
            or not isinstance(rate, int | float)
            or not (rate > 0 and math.isfinite(rate))
        ):
            raise InputError(
                f"must be a number > 0, got {rate!r}", file=file, field="sample_rate_hz"
            )
        rate = float(rate)
    table = data.get("axles")
    if table is None:
        raise InputError("no axles: add a table [axles.<name>] with circumference_m", file=file)
    if not isinstance(table, dict):
        raise InputError("must be tables [axles.<name>]", file=file, field="axles")
    if not table:
        raise InputError("no axles: [axles] has no [axles.<name>] table", file=file)
    axles: dict[str, Axle] = {}
    columns: dict[str, str] = {}
    for name, spec in table.items():
        where = f"axles.{name}"
        if not isinstance(spec, dict):
            raise InputError("must be a table with circumference_m", file=file, field=where)
        for key in spec:
            if key not in _AXLE_KEYS:
                raise InputError(
                    f"unknown key (known: {', '.join(_AXLE_KEYS)})",
                    file=file,
                    field=f"{where}.{key}",
                )
        signal = spec.get("signal", "counter")
        if signal != "counter":
            for key in _COUNTER_KEYS:
                if key in spec:
                    raise InputError(
                        f"only for a counter, not for signal = {signal!r}",
                        file=file,
                        field=f"{where}.{key}",
                    )
        elif "circumference_m" not in spec:
            raise InputError(
                "missing (the wheel circumference in metres)",
                file=file,
                field=f"{where}.circumference_m",
            )
        if "column" in spec:
            spec = dict(spec)
            column = spec.pop("column")
            if not isinstance(column, str) or not column.strip():
                raise InputError(
                    f"must be a column name (a non-empty string), got {column!r}",
                    file=file,
                    field=f"{where}.column",
                )
            columns[name] = column.strip()
        try:
            axles[name] = Axle(name=name, **spec)
        except InputError as exc:
            raise InputError(exc.message, file=file, field=f"{where}.{exc.field}") from None
    settings = data.get("settings", {})
    if not isinstance(settings, dict):
        raise InputError("must be a table", file=file, field="settings")
    Settings.from_mapping(per_axle_values(settings, file=file), file=file)  # validate, named
    vehicle = None
    if "vehicle" in data:
        if not isinstance(data["vehicle"], dict):
            raise InputError("must be a table", file=file, field="vehicle")
        vehicle = Vehicle.from_mapping(data["vehicle"], file=file)
    accelerometer = None
    if "accelerometer" in data:
        accelerometer = Accelerometer.from_mapping(data["accelerometer"], file=file)
        if accelerometer.column in axles:
            raise InputError("names an axle's column", file=file, field="accelerometer.column")
    fusion = data.get("fusion", {})
    if not isinstance(fusion, dict):
        raise InputError("must be a table", file=file, field="fusion")
    return AxlesConfig(
        axles=axles,
        sample_rate_hz=rate,
        settings=settings,
        vehicle=vehicle,
        accelerometer=accelerometer,
        fusion=fusion,
        columns=columns,
    )


#: The ``method`` value that names the fused train odometry, not a per-axle method.
FUSION = "fusion"


def per_axle_values(table: Mapping[str, Any], *, file: str | None = None) -> dict[str, Any]:
    """A settings table for :class:`~slipslide.Settings`: ``method = "fusion"`` chooses
    the fused train odometry (its per-axle columns are the observer alone, ``raw``)."""
    values = dict(table)
    if "method" in values:
        known = (FUSION, *Settings.choices("method"))
        if values["method"] not in known:
            options = ", ".join(repr(m) for m in known)
            raise InputError(
                f"must be one of {options}, got {values['method']!r}", file=file, field="method"
            )
        if values["method"] == FUSION:
            values["method"] = "raw"
    return values


def read_settings(path: str | Path) -> dict[str, Any]:
    """Keys of a settings file (top level or a ``[settings]`` table), validated.

    ``method`` may be ``"fusion"``; a ``[fusion]`` table of the file is not among the keys
    (:func:`read_fusion_settings`).
    """
    data = read_toml(path)
    table = {k: v for k, v in data.items() if k not in ("settings", "fusion")}
    if "settings" in data:
        inner = data["settings"]
        if not isinstance(inner, dict):
            raise InputError("must be a table", file=str(path), field="settings")
        for key in inner:
            if key in table:
                raise InputError(
                    "given both at the top level and in [settings]", file=str(path), field=key
                )
        table.update(inner)
    Settings.from_mapping(per_axle_values(table, file=str(path)), file=str(path))
    return table


def read_fusion_settings(path: str | Path) -> dict[str, Any]:
    """The ``[fusion]`` table of a settings file (keys of
    :class:`~slipslide.fusion.FusionSettings`, validated by the caller), or empty."""
    table = read_toml(path).get("fusion", {})
    if not isinstance(table, dict):
        raise InputError("must be a table", file=str(path), field="fusion")
    return table
