"""Scenarios: TOML descriptions of a run (consist, track, rail, driver, axles, encoders).

The built-in ones live in ``slipslide/sim/scenarios/*.toml``; a user's own file has the
same shape. Every problem is an :class:`~slipslide.errors.InputError` naming the file
and the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

from slipslide.errors import InputError
from slipslide.sim.accelerometer import AccelerometerSettings
from slipslide.sim.adhesion import CONDITIONS
from slipslide.sim.control import AntiSlipSettings, DriverSettings
from slipslide.sim.encoder import EncoderSettings
from slipslide.sim.track import AdhesionZone, Segment, Switch, Track
from slipslide.sim.train import Consist

#: What ``[vehicle] class`` of an axles file may say.
VEHICLE_CLASSES = ("freight", "passenger", "tram")


@dataclass(frozen=True, kw_only=True)
class AxleSpec:
    """An instrumented axle.

    ``braked``: the axle's own friction brake (tread or disc, with wheel-slide protection)
    acts with the train's air brake, with the axle's share of its force; an unbraked
    unpowered axle only feels its bearings (the paper's tachometer 3, brake disabled).
    ``dead_start_s``/``dead_duration_s``: the encoder gives no pulses over that span (a
    broken cable): the counter holds still and the distance rolled meanwhile is lost.
    """

    name: str
    circumference_m: float
    powered: bool
    position_m: float = 10.0
    calibration_error: float = 0.0
    inertia_kgm2: float = 0.0
    braked: bool = False
    dead_start_s: float = 0.0
    dead_duration_s: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.circumference_m, int | float) and 0 < self.circumference_m < 100):
            raise InputError(
                f"must be > 0, got {self.circumference_m!r}",
                field=f"axles.{self.name}.circumference_m",
            )
        if not isinstance(self.powered, bool):
            raise InputError("must be true or false", field=f"axles.{self.name}.powered")
        if not abs(self.calibration_error) < 0.2:
            raise InputError("must be within +/-0.2", field=f"axles.{self.name}.calibration_error")
        if not self.position_m >= 0:
            raise InputError("must be >= 0", field=f"axles.{self.name}.position_m")
        if not isinstance(self.braked, bool):
            raise InputError("must be true or false", field=f"axles.{self.name}.braked")
        for key in ("dead_start_s", "dead_duration_s"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and value >= 0 and math.isfinite(value)):
                raise InputError(
                    f"must be a number >= 0, got {value!r}", field=f"axles.{self.name}.{key}"
                )

    @property
    def inertia(self) -> float:
        """Rotational inertia at the wheel, kg m^2: wheelset, plus motor through the gear.

        Defaults: a 40-inch locomotive wheelset about 150 kg m^2 plus an AC traction
        motor rotor of about 20 kg m^2 through an 83:20 gear (x 17.2); a 36-inch freight
        wheelset about 100 kg m^2.
        """
        if self.inertia_kgm2 > 0:
            return self.inertia_kgm2
        return 150.0 + 20.0 * (83 / 20) ** 2 if self.powered else 100.0


@dataclass(frozen=True, kw_only=True)
class RandomPatches:
    """Low-adhesion patches drawn per seed: ``count`` patches between ``start_m`` and
    ``end_m``, lengths and adhesion scales uniform in their ranges."""

    count: int = 0
    start_m: float = 0.0
    end_m: float = 0.0
    min_length_m: float = 5.0
    max_length_m: float = 15.0
    min_scale: float = 0.4
    max_scale: float = 0.7
    condition: str = "contaminated"

    def __post_init__(self) -> None:
        if not (isinstance(self.count, int) and 0 <= self.count <= 10_000):
            raise InputError("must be a whole number 0..10000", field="random_patches.count")
        if self.count and not self.end_m > self.start_m:
            raise InputError("must be > start_m", field="random_patches.end_m")
        if not 0 < self.min_length_m <= self.max_length_m:
            raise InputError("need 0 < min_length_m <= max_length_m", field="random_patches")
        if not 0 < self.min_scale <= self.max_scale:
            raise InputError("need 0 < min_scale <= max_scale", field="random_patches")
        if self.condition not in CONDITIONS:
            raise InputError(
                f"unknown rail condition {self.condition!r}", field="random_patches.condition"
            )


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """Everything one simulated run needs.

    ``accelerometer`` is the TOML table ``[accelerometer]`` (:class:`AccelerometerSettings`,
    on by default); ``vehicle_class`` is what the axles file's ``[vehicle] class`` says.
    """

    name: str
    description: str
    consist: Consist
    track: Track
    driver: DriverSettings
    controller: AntiSlipSettings
    encoder: EncoderSettings
    axles: tuple[AxleSpec, ...]
    rail: str = "dry"
    random_patches: RandomPatches = RandomPatches()
    accelerometer: AccelerometerSettings = field(default_factory=AccelerometerSettings)
    vehicle_class: str = "freight"
    adhesion_noise: float = 0.05
    adhesion_noise_length_m: float = 30.0
    sample_rate_hz: float = 100.0
    substeps: int = 2
    max_duration_s: float = 900.0
    rest_after_stop_s: float = 8.0
    event_slip_velocity_mps: float = 0.15

    def __post_init__(self) -> None:
        if self.rail not in CONDITIONS:
            raise InputError(
                f"unknown rail condition {self.rail!r} (known: {', '.join(CONDITIONS)})",
                field="rail",
            )
        if self.vehicle_class not in VEHICLE_CLASSES:
            raise InputError(
                f"must be one of {', '.join(VEHICLE_CLASSES)}, got {self.vehicle_class!r}",
                field="vehicle_class",
            )
        if not self.axles:
            raise InputError("a scenario needs at least one [[axles]] entry", field="axles")
        names = [a.name for a in self.axles]
        if len(set(names)) != len(names):
            raise InputError("axle names must be unique", field="axles")
        if not (self.sample_rate_hz > 0 and math.isfinite(self.sample_rate_hz)):
            raise InputError("must be > 0", field="sample_rate_hz")
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= 100):
            raise InputError("must be a whole number from 1 to 100", field="substeps")
        if not 0 < self.max_duration_s <= 7 * 86400:
            raise InputError("must be in (0, 604800]", field="max_duration_s")
        if not 0 <= self.adhesion_noise < 0.5:
            raise InputError("must be in [0, 0.5)", field="adhesion_noise")
        for zone in self.track.zones:
            if zone.condition not in CONDITIONS:
                raise InputError(
                    f"unknown rail condition {zone.condition!r}", field="track.zones.condition"
                )


def _build(cls: type, table: Any, prefix: str, file: str) -> Any:
    if not isinstance(table, dict):
        raise InputError("must be a table", file=file, field=prefix)
    known = {f.name for f in fields(cls) if not f.name.startswith("_")}
    for key in table:
        if key not in known:
            raise InputError(
                f"unknown key (known: {', '.join(sorted(known))})",
                file=file,
                field=f"{prefix}.{key}",
            )
    try:
        return cls(**table)
    except InputError as exc:
        raise exc.located(file=file, field=prefix) from None
    except TypeError as exc:
        raise InputError(str(exc), file=file, field=prefix) from None


def scenario_from_mapping(data: dict[str, Any], *, file: str = "<scenario>") -> Scenario:
    """Build and validate a :class:`Scenario` from parsed TOML."""
    data = dict(data)
    try:
        track_table = dict(data.pop("track"))
        axles_table = data.pop("axles")
    except KeyError as exc:
        raise InputError("missing table", file=file, field=str(exc.args[0])) from None
    segments = tuple(
        _build(Segment, s, "track.segments", file) for s in track_table.pop("segments", [])
    )
    zones = tuple(
        _build(AdhesionZone, z, "track.zones", file) for z in track_table.pop("zones", [])
    )
    switches = tuple(
        _build(Switch, s, "track.switches", file) for s in track_table.pop("switches", [])
    )
    track = _build(
        Track,
        {**track_table, "segments": segments, "zones": zones, "switches": switches},
        "track",
        file,
    )
    if not isinstance(axles_table, list):
        raise InputError("must be an array of tables [[axles]]", file=file, field="axles")
    axles = tuple(_build(AxleSpec, a, "axles", file) for a in axles_table)
    parts = {
        "consist": Consist,
        "driver": DriverSettings,
        "controller": AntiSlipSettings,
        "encoder": EncoderSettings,
        "random_patches": RandomPatches,
        "accelerometer": AccelerometerSettings,
    }
    built = {key: _build(cls, data.pop(key, {}), key, file) for key, cls in parts.items()}
    data.setdefault("name", Path(file).stem)
    data.setdefault("description", "")
    return _build(Scenario, {**data, **built, "track": track, "axles": axles}, "scenario", file)


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with slipslide."""
    folder = resources.files("slipslide.sim") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a scenario TOML file by path."""
    text: str
    path = Path(name_or_path)
    if str(name_or_path) in builtin_scenarios():
        res = resources.files("slipslide.sim") / "scenarios" / f"{name_or_path}.toml"
        text = res.read_text(encoding="utf-8")
        file = f"{name_or_path}.toml"
    elif path.exists():
        file = str(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError) as exc:
            raise InputError(f"cannot read scenario: {exc}", file=file) from None
    else:
        raise InputError(
            "no such scenario file, and not a built-in scenario "
            f"({', '.join(builtin_scenarios())})",
            file=str(name_or_path),
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"malformed TOML: {exc}", file=file) from None
    data = _resolve_base(data, file, seen=(str(name_or_path),))
    return scenario_from_mapping(data, file=file)


def _resolve_base(data: dict[str, Any], file: str, seen: tuple[str, ...]) -> dict[str, Any]:
    """``base = "htl"``: start from that built-in scenario, tables merged, arrays replaced."""
    base = data.pop("base", None)
    if base is None:
        return data
    if not isinstance(base, str) or base not in builtin_scenarios():
        raise InputError(
            f"base must name a built-in scenario ({', '.join(builtin_scenarios())})",
            file=file,
            field="base",
        )
    if base in seen:
        raise InputError("scenarios refer to each other in a loop", file=file, field="base")
    res = resources.files("slipslide.sim") / "scenarios" / f"{base}.toml"
    parent = _resolve_base(
        tomllib.loads(res.read_text(encoding="utf-8")), f"{base}.toml", (*seen, base)
    )
    parent.pop("name", None)
    parent.pop("description", None)
    return _merge(parent, data)


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for key, value in b.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out
