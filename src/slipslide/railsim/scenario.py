"""Built-in scenarios of the second generator, each randomised per seed.

A :class:`RailScenario` is a handful of knobs; :func:`draw` turns it and an ``rng`` into
one concrete setup (vehicle, line, driver, sensor faults). What varies per seed:
train mass and tractive effort, notch timing, the line (curves, limits, grades,
stations), where the contaminated patches lie and how slippery they are, the wheels'
true circumferences (0.2-1 % off on powered wheels, 0-0.3 % on free-rolling ones), the
controllers' thresholds, the counters' start values, the accelerometer's bias, drift,
noise and vibration, and which bogie goes dead when.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slipslide.railsim.adhesion import CONDITIONS
from slipslide.railsim.driver import Driver
from slipslide.railsim.track import Curve, Patch, Switch, TrackPlan
from slipslide.railsim.vehicle import G, Vehicle, Wheel

KINDS = ("slip", "slide", "stiction", "dead")
PLACES = ("curve-exit", "departure", "braking", "anywhere")
#: Longest run, s of train time (a run is cut there if the train has not arrived).
MAX_DURATION_S = 600.0
#: Steepest grade a freight run gets, fraction.
FREIGHT_MAX_GRADE = 0.005


@dataclass(frozen=True, kw_only=True)
class RailScenario:
    """Knobs of a scenario family (ranges are drawn per seed).

    Parameters
    ----------
    name, description : str
    vehicle_class : {"freight", "passenger", "tram"}
    powered_sensors, unpowered_sensors : (int, int)
        Inclusive range of instrumented powered and free-rolling wheels.
    base_conditions : tuple of str
        The rail's general condition, one drawn per run (names of ``CONDITIONS``).
    patch_conditions : tuple of str
        Conditions of the contaminated patches.
    patches : (int, int)
        How many patches.
    patch_length_m : (float, float)
    patch_places : tuple of str
        Where patches go: ``"curve-exit"`` (where the driver notches up), ``"departure"``
        (a station start), ``"braking"`` (before a stop), ``"anywhere"``.
    ensure_places : tuple of str
        Places that always get one more patch, in the first of ``patch_conditions``
        (what makes ``expects`` hold on every seed).
    adjacent_powered : bool
        The instrumented powered wheels are neighbours on one bogie.
    stops : (int, int)
        Intermediate stops (the run also ends at a stop).
    curves : (int, int)
    max_grade : float
        Largest grade, fraction (0.03 = 3 %).
    duration_s : (float, float)
        Planned train time, s (the run is cut at the upper end, 600 s at most).
    creep_drift : bool
        The anti-slip controller holds a spinning wheel at 2-10 % creep for seconds.
    stiction : bool
        Free-rolling wheels stick briefly through switches.
    dead_bogie : bool
        One bogie's sensors read nothing for about a minute.
    emergency : bool
        One emergency brake application on a contaminated stretch.
    wagon_brakes : bool
        The free-rolling (wagon) wheels brake, without wheel-slide protection (freight).
    accelerometer : float
        Probability that the run has the accelerometer channel.
    expects : tuple of str
        Event kinds every seed of the scenario produces (the tests hold it to this).
    """

    name: str
    description: str
    vehicle_class: str
    powered_sensors: tuple[int, int]
    unpowered_sensors: tuple[int, int]
    base_conditions: tuple[str, ...] = ("dry",)
    patch_conditions: tuple[str, ...] = ("wet",)
    patches: tuple[int, int] = (1, 3)
    patch_length_m: tuple[float, float] = (80.0, 300.0)
    patch_places: tuple[str, ...] = ("curve-exit", "departure")
    ensure_places: tuple[str, ...] = ()
    adjacent_powered: bool = False
    stops: tuple[int, int] = (0, 1)
    curves: tuple[int, int] = (1, 3)
    max_grade: float = 0.01
    duration_s: tuple[float, float] = (180.0, 480.0)
    creep_drift: bool = False
    stiction: bool = False
    dead_bogie: bool = False
    emergency: bool = False
    wagon_brakes: bool = False
    accelerometer: float = 0.8
    expects: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.vehicle_class not in ("freight", "passenger", "tram"):
            raise ValueError(f"vehicle_class: unknown {self.vehicle_class!r}")
        for name in (*self.base_conditions, *self.patch_conditions):
            if name not in CONDITIONS:
                raise ValueError(f"unknown rail condition {name!r} (known: {list(CONDITIONS)})")
        if self.powered_sensors[1] + self.unpowered_sensors[1] < 1:
            raise ValueError("a scenario needs at least one instrumented wheel")
        if not 0 <= self.max_grade <= 0.05:
            raise ValueError("max_grade must be within 0..0.05")
        if not 60.0 <= self.duration_s[0] <= self.duration_s[1] <= 600.0:
            raise ValueError("duration_s must lie within 60..600 s")
        for place in (*self.patch_places, *self.ensure_places):
            if place not in PLACES:
                raise ValueError(f"unknown patch place {place!r} (known: {PLACES})")
        for kind in self.expects:
            if kind not in KINDS:
                raise ValueError(f"expects: unknown kind {kind!r}")


@dataclass(frozen=True, kw_only=True)
class Setup:
    """One drawn run: everything the engine and the sensor model need."""

    scenario: RailScenario
    vehicle: Vehicle
    plan: TrackPlan
    driver: Driver
    duration_s: float
    plan_decel_mps2: float
    accelerometer: bool
    accelerometer_sign: int
    dead_bogie: int | None
    dead_fraction: tuple[float, float] | None


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _n(rng: np.random.Generator, span: tuple[int, int]) -> int:
    return int(rng.integers(span[0], span[1] + 1))


def _error(rng: np.random.Generator, powered: bool) -> float:
    """True circumference over the declared one, minus 1."""
    size = _u(rng, 0.002, 0.010) if powered else _u(rng, 0.0, 0.003)
    return size if rng.random() < 0.5 else -size


def _controller(rng: np.random.Generator, cls: str, drift: bool) -> dict[str, float]:
    if drift:
        target = _u(rng, 0.02, 0.10)
        return {
            "creep_low": target,
            "creep_high": target + _u(rng, 0.005, 0.015),
            "cut_rate_per_s": 1.0,
            "restore_rate_per_s": _u(rng, 0.3, 1.0),  # approach to the held creep, 1/s
            "cut_floor": 0.0,
            "drift_hold_s": _u(rng, 3.0, 12.0),
        }
    high = {"freight": (0.06, 0.15), "passenger": (0.04, 0.09), "tram": (0.03, 0.07)}[cls]
    cut = {"freight": (3.0, 6.0), "passenger": (5.0, 10.0), "tram": (8.0, 15.0)}[cls]
    restore = {"freight": (0.08, 0.25), "passenger": (0.2, 0.5), "tram": (0.4, 0.9)}[cls]
    return {
        "creep_low": _u(rng, 0.008, 0.02),
        "creep_high": _u(rng, *high),
        "cut_rate_per_s": _u(rng, *cut),
        "restore_rate_per_s": _u(rng, *restore),
        "cut_floor": 0.0,
    }


def _wsp(rng: np.random.Generator, cls: str) -> dict[str, float]:
    rel = {"freight": (0.12, 0.2), "passenger": (0.08, 0.15), "tram": (0.06, 0.12)}[cls]
    decel = {"freight": (2.5, 4.0), "passenger": (3.0, 5.0), "tram": (4.0, 6.0)}[cls]
    return {
        "wsp_release_creep": _u(rng, *rel),
        "wsp_reapply_creep": _u(rng, 0.02, 0.04),
        "wsp_decel_mps2": _u(rng, *decel),
    }


def _wheels(
    rng: np.random.Generator,
    sc: RailScenario,
    slots: list[tuple[int, float, bool, float, tuple[float, float], float]],
    pulses: int,
) -> tuple[Wheel, ...]:
    """Wheels from slots ``(bogie, offset, powered, load, mass range, circumference)``."""
    out = []
    for i, (bogie, offset, powered, load, mass_range, circ) in enumerate(slots):
        err = _error(rng, powered)
        braked = True if powered or sc.vehicle_class != "freight" else sc.wagon_brakes
        wsp = powered or sc.vehicle_class != "freight"
        out.append(
            Wheel(
                name=f"ax{i + 1}",
                bogie=bogie,
                offset_m=offset,
                powered=powered,
                braked=braked,
                wsp=wsp,
                load_n=load * _u(rng, 0.95, 1.05),
                mass_eq_kg=_u(rng, *mass_range),
                circumference_declared_m=circ,
                circumference_true_m=circ * (1.0 + err),
                pulses_per_rev=pulses,
                counter_bits=16,
                **_controller(rng, sc.vehicle_class, sc.creep_drift and powered),
                **_wsp(rng, sc.vehicle_class),
            )
        )
    return tuple(out)


def _pick(rng: np.random.Generator, slots: list, count: int) -> list:
    if count >= len(slots):
        return list(slots)
    chosen = np.sort(rng.choice(len(slots), size=count, replace=False))
    return [slots[int(k)] for k in chosen]


def _vehicle(rng: np.random.Generator, sc: RailScenario) -> Vehicle:
    n_pow = _n(rng, sc.powered_sensors)
    n_free = _n(rng, sc.unpowered_sensors)
    cls = sc.vehicle_class
    if cls == "freight":
        locos = int(rng.integers(2, 5))
        loco_mass = 135e3
        per_loco = _u(rng, 300e3, 400e3)
        traction = locos * per_loco
        accel = _u(rng, 0.12, 0.28)  # what the train's tonnage allows
        mass = traction / accel
        wagons_mass = max(mass - locos * loco_mass, 20 * 60e3)
        mass = locos * loco_mass + wagons_mass
        wagons = round(wagons_mass / _u(rng, 70e3, 100e3))
        length = locos * 22.0 + wagons * 15.0
        axle_load = loco_mass * G / 6
        wagon_load = (wagons_mass / max(wagons, 1)) * G / 4
        circ_loco = _u(rng, 3.80, 3.93)
        circ_wagon = _u(rng, 2.80, 2.89)
        powered_slots = [
            (1 + k // 3, off, True, axle_load, (1800.0, 3000.0), circ_loco)
            for k, off in enumerate((4.0, 6.0, 8.0, 15.5, 17.5, 19.5))
        ]
        w0 = locos * 22.0
        free_slots = [
            (3 + k // 2, w0 + off, False, wagon_load, (400.0, 600.0), circ_wagon)
            for k, off in enumerate((2.0, 3.8, 12.5, 14.3))
        ]
        pulses = int(rng.choice([60, 100]))
        kwargs: dict[str, Any] = {
            "rotating_mass_factor": 0.06,
            "power_w": locos * _u(rng, 4.0e6, 6.0e6),
            "notches": 8,
            "brake_steps": 3,
            "service_decel_mps2": _u(rng, 0.35, 0.5),
            "emergency_decel_mps2": _u(rng, 0.7, 1.0),
            "track_brake_decel_mps2": 0.0,
            "motor_lag_s": 0.5,
            "brake_apply_s": _u(rng, 2.0, 3.5),
            "brake_release_s": 1.5,
            "resist0_mps2": 0.014,
            "resist1_per_s": 1.0e-4,
            "resist2_per_m": 2.5e-5,
            "powered_units": 6 * locos,
            "powered_unit_load_n": axle_load,
        }
    elif cls == "passenger":
        mass = _u(rng, 180e3, 300e3)
        traction = mass * _u(rng, 0.95, 1.1)
        length = 4 * 24.0
        axle_load = mass * G / 16
        circ = _u(rng, 2.60, 2.72)
        powered_slots = [
            (1 + k // 2, off, True, axle_load, (800.0, 1300.0), circ)
            for k, off in enumerate((2.5, 5.0, 19.0, 21.5))
        ]
        free_slots = [
            (3 + k // 2, off, False, axle_load, (300.0, 450.0), circ)
            for k, off in enumerate((26.5, 29.0, 43.0, 45.5))
        ]
        pulses = int(rng.choice([80, 100, 120]))
        emergency = _u(rng, 1.5, 2.5)
        kwargs = {
            "rotating_mass_factor": 0.08,
            "power_w": traction * _u(rng, 14.0, 20.0),
            "notches": 5,
            "brake_steps": 5,
            "service_decel_mps2": _u(rng, 1.0, 1.2),
            "emergency_decel_mps2": emergency,
            "track_brake_decel_mps2": max(emergency - 1.6, 0.0),
            "motor_lag_s": 0.2,
            "brake_apply_s": _u(rng, 0.6, 1.0),
            "brake_release_s": 0.4,
            "resist0_mps2": 0.01,
            "resist1_per_s": 1.0e-4,
            "resist2_per_m": 2.0e-5,
            "powered_units": 8,
            "powered_unit_load_n": axle_load,
        }
    else:  # tram: independent wheels, 12 in all, 8 powered in two motor bogies
        mass = _u(rng, 34e3, 45e3)
        traction = mass * _u(rng, 1.2, 1.5)
        length = 30.0
        wheel_load = mass * G / 12
        circ = _u(rng, 2.00, 2.10)
        powered_slots = [
            (1, off, True, wheel_load, (250.0, 400.0), circ) for off in (3.0, 3.0, 4.8, 4.8)
        ]
        free_slots = [
            (2, off, False, wheel_load, (80.0, 150.0), circ) for off in (14.5, 14.5, 16.3, 16.3)
        ]
        pulses = int(rng.choice([100, 128]))
        emergency = _u(rng, 2.5, 3.0)
        kwargs = {
            "rotating_mass_factor": 0.1,
            "power_w": traction * _u(rng, 8.0, 12.0),
            "notches": 4,
            "brake_steps": 4,
            "service_decel_mps2": _u(rng, 1.2, 1.5),
            "emergency_decel_mps2": emergency,
            "track_brake_decel_mps2": _u(rng, 0.9, 1.3),
            "motor_lag_s": 0.1,
            "brake_apply_s": _u(rng, 0.3, 0.5),
            "brake_release_s": 0.2,
            "resist0_mps2": 0.012,
            "resist1_per_s": 2.0e-4,
            "resist2_per_m": 3.0e-5,
            "powered_units": 8,
            "powered_unit_load_n": wheel_load,
        }
    if sc.adjacent_powered and 1 < n_pow < len(powered_slots):
        # neighbouring axles of one bogie: they meet the same rail within a second
        starts = [
            k
            for k in range(len(powered_slots) - n_pow + 1)
            if powered_slots[k][0] == powered_slots[k + n_pow - 1][0]
        ]
        k = int(rng.choice(starts))
        chosen = powered_slots[k : k + n_pow]
    else:
        chosen = _pick(rng, powered_slots, n_pow)
    slots = chosen + _pick(rng, free_slots, n_free)
    slots.sort(key=lambda s: s[1])
    return Vehicle(
        vehicle_class=cls,
        mass_kg=mass,
        traction_n=traction,
        length_m=length,
        wheels=_wheels(rng, sc, slots, pulses),
        **kwargs,
    )


def _fast_spot(
    rng: np.random.Generator,
    bounds: np.ndarray,
    curves: list[Curve],
    v_line: float,
    vehicle: Vehicle,
) -> float:
    """A front position where the train should run near its highest speed of the run.

    From a rough speed estimate (accelerate from each stop, brake into the next, curve
    limits), one of the places within 85 % of the highest.
    """
    x = np.arange(0.0, float(bounds[-1]), 5.0)
    a = min(vehicle.max_accel_mps2, 1.0) * 0.7
    b = 0.5 * vehicle.service_decel_mps2
    leg = np.clip(np.searchsorted(bounds, x, side="right") - 1, 0, bounds.size - 2)
    since = x - bounds[leg]
    until = bounds[leg + 1] - x
    v = np.minimum.reduce([np.sqrt(2 * a * since), np.sqrt(2 * b * until), np.full(x.size, v_line)])
    for c in curves:
        near = (x >= c.start_m - 100.0) & (x <= c.end_m + vehicle.length_m)
        v[near] = np.minimum(v[near], c.limit_mps)
    good = np.flatnonzero(v >= 0.85 * v.max())
    return float(x[int(rng.choice(good))])


def _plan(rng: np.random.Generator, sc: RailScenario, vehicle: Vehicle) -> tuple[TrackPlan, float]:
    cls = sc.vehicle_class
    line = {"freight": (14.0, 22.0), "passenger": (25.0, 38.0), "tram": (12.0, 19.0)}[cls]
    curve_limit = {"freight": (8.0, 13.0), "passenger": (14.0, 22.0), "tram": (4.0, 8.0)}[cls]
    curve_len = {"freight": (150.0, 500.0), "passenger": (200.0, 600.0), "tram": (20.0, 70.0)}[cls]
    dwell = {"freight": (20.0, 40.0), "passenger": (20.0, 40.0), "tram": (12.0, 25.0)}[cls]
    v_line = _u(rng, *line)
    duration = _u(rng, *sc.duration_s)
    stops = _n(rng, sc.stops)
    dwells = tuple(_u(rng, *dwell) for _ in range(stops))
    moving = max(duration - sum(dwells) - 10.0, 40.0)
    # average speed of a leg: about half of the line speed for short legs
    a_typ = min(vehicle.max_accel_mps2, 1.0)
    legs = stops + 1
    leg_time = moving / legs
    ramp = v_line / a_typ + v_line / (0.6 * vehicle.service_decel_mps2)
    mean_speed = v_line * (1.0 - 0.5 * min(ramp / leg_time, 1.0)) * 0.75
    length = max(mean_speed * moving, 300.0 * legs)
    cuts = np.sort(rng.uniform(0.25, 0.75, size=stops)) if stops else np.zeros(0)
    bounds = np.concatenate([[0.0], (np.arange(stops) + cuts) / legs * length, [length]])
    stops_m = tuple(float(b) for b in bounds[1:])
    curves: list[Curve] = []
    n_curves = _n(rng, sc.curves)
    for _ in range(n_curves):
        span = _u(rng, *curve_len)
        start = _u(rng, 0.08 * length, max(0.85 * length - span, 0.1 * length))
        curves.append(
            Curve(start_m=start, end_m=start + span, limit_mps=min(_u(rng, *curve_limit), v_line))
        )
    curves.sort(key=lambda c: c.start_m)

    def place(kind: str) -> float:
        if kind == "curve-exit" and curves:
            c = curves[int(rng.integers(len(curves)))]
            return c.end_m + vehicle.length_m + _u(rng, -40.0, 10.0)
        if kind == "departure":
            starts = [0.0, *stops_m[:-1]]
            return starts[int(rng.integers(len(starts)))] + _u(rng, -5.0, 20.0)
        if kind == "braking":
            return stops_m[int(rng.integers(len(stops_m)))] - _u(rng, 60.0, 250.0)
        return _u(rng, 0.0, 0.9 * length)

    kinds = [str(rng.choice(list(sc.patch_places))) for _ in range(_n(rng, sc.patches))]
    places = [place(kind) for kind in kinds]
    names = [str(rng.choice(list(sc.patch_conditions))) for _ in kinds]
    for kind in sc.ensure_places:  # the patch that makes the scenario's promise
        kinds.append(kind)
        places.append(place(kind))
        names.append(sc.patch_conditions[0])
    patches = []
    for p, kind, name in zip(places, kinds, names, strict=True):
        if cls == "freight" and kind == "departure" and name in ("leaves", "oil"):
            name = "wet"  # a heavy freight train would stall starting on leaves
        patches.append(
            Patch(
                start_m=p,
                end_m=p + _u(rng, *sc.patch_length_m),
                condition=CONDITIONS[name].scaled(_u(rng, 0.8, 1.2)),
            )
        )
    emergencies: list[float] = []
    if sc.emergency:
        at = _fast_spot(rng, bounds, curves, v_line, vehicle)
        emergencies.append(at)
        # a heavy leaf film or oil (0.03-0.07) under every instrumented wheel when the
        # driver brakes, short enough that the train restarts on good rail
        name = str(rng.choice(["leaves", "oil"]))
        cond = CONDITIONS[name].scaled(_u(rng, 0.45, 0.7))
        rear = max(w.offset_m for w in vehicle.wheels)
        patches.append(
            Patch(start_m=at - rear - 30.0, end_m=at + _u(rng, 60.0, 120.0), condition=cond)
        )
    grades: list[tuple[float, float]] = []
    # a freight train's ruling grade is small (it must be able to start on wet rail)
    steepest = min(sc.max_grade, FREIGHT_MAX_GRADE) if cls == "freight" else sc.max_grade
    if steepest > 0:
        pos = -vehicle.length_m - 100.0
        while pos < length + 800.0:
            grades.append((pos, _u(rng, -steepest, steepest)))
            pos += _u(rng, 200.0, 900.0)
    switches: list[Switch] = []
    free = [i for i, w in enumerate(vehicle.wheels) if not w.powered]
    if sc.stiction and free:
        for _ in range(int(rng.integers(2, 4))):
            switches.append(
                Switch(
                    position_m=_u(rng, 0.1 * length, 0.9 * length),
                    wheel=int(rng.choice(free)),
                    duration_s=_u(rng, 0.08, 0.3),
                )
            )
    base = CONDITIONS[str(rng.choice(list(sc.base_conditions)))].scaled(_u(rng, 0.9, 1.1))
    plan = TrackPlan(
        line_speed_mps=v_line,
        base=base,
        stops_m=stops_m,
        dwell_s=dwells,
        curves=tuple(curves),
        patches=tuple(patches),
        grades=tuple(grades),
        switches=tuple(switches),
        emergencies_m=tuple(emergencies),
    )
    return plan, duration


def draw(sc: RailScenario, rng: np.random.Generator) -> Setup:
    """One concrete run of a scenario (everything random is drawn here)."""
    vehicle = _vehicle(rng, sc)
    plan, planned = _plan(rng, sc, vehicle)
    driver = Driver(
        notch_interval_s=_u(rng, 0.8, 3.0),
        look_ahead_s=_u(rng, 2.0, 5.0),
        band_mps=_u(rng, 1.0, 2.0),
        band_high_mps=_u(rng, 0.3, 0.8),
        emergency_pause_s=_u(rng, 5.0, 12.0),
        emergency_min_speed_mps=3.0,
        tail_s=_u(rng, 3.0, 8.0),
    )
    accel = bool(rng.random() < sc.accelerometer)
    sign = -1 if accel and rng.random() < 0.15 else 1
    bogies = sorted({w.bogie for w in vehicle.wheels})
    dead = int(rng.choice(bogies)) if sc.dead_bogie else None
    frac = (_u(rng, 0.2, 0.6), _u(rng, 45.0, 75.0)) if sc.dead_bogie else None
    return Setup(
        scenario=sc,
        vehicle=vehicle,
        plan=plan,
        driver=driver,
        duration_s=min(planned * 1.6, MAX_DURATION_S),
        plan_decel_mps2=_u(rng, 0.5, 0.7) * vehicle.service_decel_mps2,
        accelerometer=accel,
        accelerometer_sign=sign,
        dead_bogie=dead,
        dead_fraction=frac,
    )


SCENARIOS: dict[str, RailScenario] = {
    s.name: s
    for s in (
        RailScenario(
            name="clean-dry",
            description="passenger unit on dry rail, gentle driving: no slip, no slide",
            vehicle_class="passenger",
            powered_sensors=(2, 3),
            unpowered_sensors=(1, 2),
            patches=(0, 0),
            max_grade=0.01,
            expects=(),
        ),
        RailScenario(
            name="freight-notch",
            description="freight train notching up out of curves onto wet rail; stiction "
            "of the wagon axle through switches",
            vehicle_class="freight",
            powered_sensors=(2, 4),
            unpowered_sensors=(1, 1),
            base_conditions=("dry", "damp"),
            patch_conditions=("wet", "leaves"),
            patches=(2, 4),
            patch_places=("curve-exit", "departure"),
            curves=(2, 4),
            stiction=True,
            duration_s=(300.0, 540.0),
            expects=("slip", "stiction"),
        ),
        RailScenario(
            name="mu-adhesion-limited",
            description="multiple unit on wet rail with leaf patches: traction and braking "
            "above the available adhesion, powered wheels slip, wheel-slide protection cycles",
            vehicle_class="passenger",
            powered_sensors=(2, 4),
            unpowered_sensors=(1, 2),
            base_conditions=("wet", "damp"),
            patch_conditions=("leaves", "wet"),
            patches=(3, 5),
            patch_places=("departure", "braking", "curve-exit"),
            ensure_places=("braking",),
            stops=(1, 2),
            duration_s=(240.0, 480.0),
            expects=("slip", "slide"),
        ),
        RailScenario(
            name="tram-8axle",
            description="tram with eight wheel sensors (four powered), stations every few "
            "hundred metres, tight curves, wet patches",
            vehicle_class="tram",
            powered_sensors=(4, 4),
            unpowered_sensors=(4, 4),
            base_conditions=("dry", "damp"),
            patch_conditions=("wet", "leaves"),
            patches=(2, 4),
            patch_places=("departure", "curve-exit", "braking"),
            ensure_places=("departure",),
            stops=(3, 6),
            curves=(2, 5),
            max_grade=0.02,
            duration_s=(240.0, 480.0),
            expects=("slip",),
        ),
        RailScenario(
            name="tram-emergency",
            description="tram emergency brake on a contaminated stretch: every wheel slides "
            "together, wheel-slide protection releases and reapplies",
            vehicle_class="tram",
            powered_sensors=(2, 4),
            unpowered_sensors=(2, 4),
            base_conditions=("dry", "damp"),
            patch_conditions=("wet",),
            patches=(0, 2),
            stops=(1, 3),
            emergency=True,
            duration_s=(150.0, 360.0),
            expects=("slide",),
        ),
        RailScenario(
            name="passenger-grades",
            description="multiple unit on 0-3 % grades: starts uphill on damp rail, the "
            "accelerometer sees g*sin(grade)",
            vehicle_class="passenger",
            powered_sensors=(2, 4),
            unpowered_sensors=(1, 2),
            base_conditions=("dry", "damp"),
            patch_conditions=("wet", "leaves"),
            patches=(1, 3),
            patch_places=("departure", "anywhere"),
            ensure_places=("departure",),
            stops=(1, 3),
            max_grade=0.03,
            duration_s=(240.0, 540.0),
            accelerometer=0.9,
            expects=("slip",),
        ),
        RailScenario(
            name="creep-drift",
            description="creep-controlled powered wheels drift at 2-10 % creep for seconds "
            "on long damp and wet stretches (slow, small accelerations)",
            vehicle_class="freight",
            powered_sensors=(2, 3),
            unpowered_sensors=(1, 1),
            base_conditions=("damp",),
            patch_conditions=("wet",),
            patches=(2, 3),
            patch_length_m=(300.0, 700.0),
            patch_places=("departure", "curve-exit", "anywhere"),
            creep_drift=True,
            duration_s=(300.0, 540.0),
            expects=("slip",),
        ),
        RailScenario(
            name="bogie-dead",
            description="passenger unit whose one bogie's sensors read nothing for about a "
            "minute, with slips on wet patches",
            vehicle_class="passenger",
            powered_sensors=(2, 4),
            unpowered_sensors=(2, 2),
            base_conditions=("dry", "damp"),
            patch_conditions=("wet", "leaves"),
            patches=(1, 3),
            stops=(1, 2),
            dead_bogie=True,
            duration_s=(240.0, 480.0),
            expects=("dead",),
        ),
        RailScenario(
            name="two-powered-allslip",
            description="only two powered axles instrumented, both slipping together on "
            "the same leaf patches (no free-rolling reference)",
            vehicle_class="freight",
            powered_sensors=(2, 2),
            unpowered_sensors=(0, 0),
            base_conditions=("dry", "damp"),
            patch_conditions=("leaves", "wet"),
            patches=(2, 4),
            patch_places=("departure", "curve-exit"),
            ensure_places=("curve-exit",),
            adjacent_powered=True,
            duration_s=(240.0, 480.0),
            accelerometer=0.7,
            expects=("slip",),
        ),
        RailScenario(
            name="single-axle",
            description="one powered axle only, slips on wet and leaf patches, slides "
            "when braking for the stop",
            vehicle_class="passenger",
            powered_sensors=(1, 1),
            unpowered_sensors=(0, 0),
            base_conditions=("damp", "wet"),
            patch_conditions=("leaves", "wet"),
            patches=(2, 4),
            patch_places=("departure", "braking", "curve-exit"),
            stops=(1, 2),
            duration_s=(180.0, 420.0),
            expects=("slip",),
        ),
        RailScenario(
            name="freight-brake-lock",
            description="freight train braking hard on wet rail: wagon wheels without "
            "wheel-slide protection lock, the locomotive's wheels slide with protection",
            vehicle_class="freight",
            powered_sensors=(2, 3),
            unpowered_sensors=(1, 2),
            base_conditions=("damp",),
            patch_conditions=("wet", "leaves"),
            patches=(1, 2),
            patch_places=("departure",),
            emergency=True,
            wagon_brakes=True,
            duration_s=(240.0, 480.0),
            expects=("slide",),
        ),
    )
}
