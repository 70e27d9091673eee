"""``generate``: one seeded run of the second generator, and ``write_run``: its files.

The files are the ones the main simulator writes, so every slipslide command reads them:

* ``log.csv``: ``time_s``, one raw counter column per axle (``0 .. 2**bits - 1``,
  wrapping), and ``accel_mps2`` when the run has an accelerometer;
* ``axles.toml``: ``sample_rate_hz``, ``[vehicle]`` (``class``, ``max_accel_mps2``,
  ``max_decel_mps2``), ``[accelerometer]`` (``column``, ``sign``) when present, and
  ``[axles.<name>]`` with the *declared* circumference;
* ``truth.csv``: ``time_s, distance_m, speed_mps, accel_mps2`` and per axle
  ``<axle>_wheel_speed_mps``, ``<axle>_wheel_distance_m`` (rolled, m) and
  ``<axle>_adhered_distance_m`` (``truth``);
* ``events.csv``: ``axle, start_s, end_s, kind`` (slip, slide, stiction, dead).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from slipslide.errors import InputError
from slipslide.railsim.engine import STEP_S, simulate
from slipslide.railsim.scenario import SCENARIOS, RailScenario, Setup, draw
from slipslide.railsim.sensors import AccelerometerModel, counter_values
from slipslide.railsim.track import Track, build_track
from slipslide.railsim.truth import (
    RailEvent,
    adhered_distance,
    anomaly_spans,
    spans,
    wheel_events,
)
from slipslide.railsim.vehicle import Wheel

DEFAULT_RATE_HZ = 100.0
ACCEL_COLUMN = "accel_mps2"


@dataclass(frozen=True, kw_only=True)
class RailRun:
    """A generated run: the log as a logger would record it, and the truth.

    Attributes
    ----------
    scenario : str
    vehicle_class : str
    max_accel_mps2, max_decel_mps2 : float
        The vehicle's declared limits (magnitudes), m/s^2.
    sample_rate_hz : float
    time_s : ndarray
    counters : dict of str to ndarray of int64
        Raw counter values per axle.
    wheels : tuple of Wheel
        The axles (declared and true circumference, pulses, bits, powered).
    accel_mps2 : ndarray or None
        The accelerometer column as logged (already multiplied by ``accel_sign``).
    accel_sign : int
        What the axles file declares (``-1``: the sensor points backwards).
    distance_m, speed_mps, true_accel_mps2 : ndarray
        Train motion, m, m/s, m/s^2.
    sin_grade : ndarray
        Sine of the grade under the instrumented vehicle.
    wheel_speed_mps, wheel_distance_m, adhered_distance_m : dict of str to ndarray
    events : tuple of RailEvent
    notch, brake_step : ndarray of int64
        The driver's controller (brake steps above the service range are emergency).
    accel_bias_mps2 : ndarray or None
        The accelerometer's true bias (with drift), before the sign.
    """

    scenario: str
    vehicle_class: str
    max_accel_mps2: float
    max_decel_mps2: float
    sample_rate_hz: float
    time_s: NDArray[np.float64]
    counters: dict[str, NDArray[np.int64]]
    wheels: tuple[Wheel, ...]
    accel_mps2: NDArray[np.float64] | None
    accel_sign: int
    distance_m: NDArray[np.float64]
    speed_mps: NDArray[np.float64]
    true_accel_mps2: NDArray[np.float64]
    sin_grade: NDArray[np.float64]
    wheel_speed_mps: dict[str, NDArray[np.float64]]
    wheel_distance_m: dict[str, NDArray[np.float64]]
    adhered_distance_m: dict[str, NDArray[np.float64]]
    events: tuple[RailEvent, ...]
    notch: NDArray[np.int64]
    brake_step: NDArray[np.int64]
    accel_bias_mps2: NDArray[np.float64] | None = None
    setup: Setup | None = field(default=None, repr=False, compare=False)

    @property
    def axle_names(self) -> list[str]:
        return [w.name for w in self.wheels]

    def kinds(self) -> set[str]:
        """Event kinds present in the run."""
        return {e.kind for e in self.events}


def scenario_names() -> list[str]:
    """Names of the built-in scenarios."""
    return list(SCENARIOS)


def _scenario(scenario: str | RailScenario) -> RailScenario:
    if isinstance(scenario, RailScenario):
        return scenario
    if scenario not in SCENARIOS:
        raise InputError(f"unknown scenario (built in: {', '.join(SCENARIOS)})", field="scenario")
    return SCENARIOS[scenario]


def generate(
    scenario: str | RailScenario,
    rng: np.random.Generator,
    *,
    sample_rate_hz: float | None = None,
) -> RailRun:
    """Generate one run of a scenario.

    Parameters
    ----------
    scenario : str or RailScenario
        A built-in name (:func:`scenario_names`) or a scenario object.
    rng : numpy.random.Generator
        The only source of randomness: the same seed gives the same run.
    sample_rate_hz : float, optional
        Log rate, 10-1000 Hz (default 100). The physics runs on a 1 ms step whatever the
        rate, so one seed gives the same motion at every rate.

    Examples
    --------
    >>> run = generate("clean-dry", np.random.default_rng(3), sample_rate_hz=10.0)
    >>> run.vehicle_class, run.events
    ('passenger', ())
    """
    sc = _scenario(scenario)
    rate = DEFAULT_RATE_HZ if sample_rate_hz is None else float(sample_rate_hz)
    if not 10.0 <= rate <= 1000.0:
        raise InputError(f"must be within 10..1000 Hz, got {rate:g}", field="sample_rate_hz")
    setup = draw(sc, rng)
    vehicle = setup.vehicle
    track = build_track(
        setup.plan,
        train_length_m=vehicle.length_m,
        plan_decel_mps2=setup.plan_decel_mps2,
        rng=rng,
    )
    t_out = np.arange(int(setup.duration_s * rate) + 1) / rate
    n, x, v, a, w, d, notch, brake = _simulate(setup, track, t_out)
    t_out, x, v, a, w, d = t_out[:n], x[:n], v[:n], a[:n], w[:n], d[:n]
    events: list[RailEvent] = []
    wheel_speed = {}
    wheel_distance = {}
    adhered = {}
    plan = setup.plan
    for i, wheel in enumerate(vehicle.wheels):
        windows = []
        for sw in plan.switches:
            if sw.wheel == i and x[-1] >= sw.position_m + wheel.offset_m:
                t0 = float(np.interp(sw.position_m + wheel.offset_m, x, t_out))
                windows.append((t0, t0 + sw.duration_s + 0.5))
        found = wheel_events(t_out, v, w[:, i], windows)
        for s, e, kind in found:
            events.append(RailEvent(axle=wheel.name, start_s=t_out[s], end_s=t_out[e], kind=kind))
        wheel_speed[wheel.name] = w[:, i].copy()
        wheel_distance[wheel.name] = d[:, i].copy()
        adhered[wheel.name] = adhered_distance(
            t_out,
            v,
            w[:, i],
            d[:, i],
            anomaly_spans(t_out, v, w[:, i]),
            wheel.circumference_declared_m / wheel.circumference_true_m,
        )
    dead_mask = np.zeros(t_out.size, dtype=bool)
    if setup.dead_bogie is not None and setup.dead_fraction is not None:
        frac, length = setup.dead_fraction
        t0 = frac * float(t_out[-1])
        dead_mask = (t_out >= t0) & (t_out < t0 + length)
        for s, e in spans(dead_mask, t_out, 0.0):
            for wheel in vehicle.wheels:
                if wheel.bogie == setup.dead_bogie:
                    events.append(
                        RailEvent(axle=wheel.name, start_s=t_out[s], end_s=t_out[e], kind="dead")
                    )
    counters = {}
    for i, wheel in enumerate(vehicle.wheels):
        start = int(rng.integers(0, 1 << wheel.counter_bits))
        dead = dead_mask if wheel.bogie == setup.dead_bogie else None
        counters[wheel.name], _ = counter_values(
            d[:, i],
            wheel.circumference_true_m,
            wheel.pulses_per_rev,
            wheel.counter_bits,
            start,
            dead,
        )
    front = min(wh.offset_m for wh in vehicle.wheels)
    sin_grade = track.sin_grade[track.index(x - front)]
    accel = None
    bias = None
    if setup.accelerometer:
        model = AccelerometerModel.draw(rng, speed_ref_mps=plan.line_speed_mps)
        bias = model.bias(t_out, rng)
        accel = setup.accelerometer_sign * model.measure(t_out, a, sin_grade, v, bias, rng)
    events.sort(key=lambda e: (e.start_s, e.axle))
    return RailRun(
        scenario=sc.name,
        vehicle_class=vehicle.vehicle_class,
        max_accel_mps2=vehicle.max_accel_mps2,
        max_decel_mps2=vehicle.max_decel_mps2,
        sample_rate_hz=rate,
        time_s=t_out,
        counters=counters,
        wheels=vehicle.wheels,
        accel_mps2=accel,
        accel_sign=setup.accelerometer_sign,
        distance_m=x,
        speed_mps=v,
        true_accel_mps2=a,
        sin_grade=sin_grade,
        wheel_speed_mps=wheel_speed,
        wheel_distance_m=wheel_distance,
        adhered_distance_m=adhered,
        events=tuple(events),
        notch=notch[:n],
        brake_step=brake[:n],
        accel_bias_mps2=bias,
        setup=setup,
    )


def _simulate(setup: Setup, track: Track, t_out: NDArray[np.float64]) -> tuple:
    vehicle_rec, wheel_rec = setup.vehicle.records()
    plan = setup.plan
    sw = plan.switches
    return simulate(
        vehicle_rec,
        wheel_rec,
        setup.driver.record(),
        track.x0_m,
        track.mu0,
        track.creep_stiffness,
        track.fall_ratio,
        track.fall_rate,
        track.sin_grade_train,
        track.envelopes,
        np.asarray(plan.stops_m, dtype=np.float64),
        np.asarray((*plan.dwell_s, 0.0), dtype=np.float64),
        np.asarray(plan.emergencies_m, dtype=np.float64),
        np.asarray([s.wheel for s in sw], dtype=np.int64),
        np.asarray([s.position_m for s in sw], dtype=np.float64),
        np.asarray([s.duration_s for s in sw], dtype=np.float64),
        t_out,
        STEP_S,
    )
