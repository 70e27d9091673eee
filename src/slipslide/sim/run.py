"""Run a scenario: the time loop of train, wheelsets, controllers and encoders.

The train is one mass (with its rotating-mass factor) under the locomotives' tractive
and dynamic-brake forces, the cars' air brakes, Davis running resistance and grade and
curve resistance at the train's mid-point. The instrumented wheelsets turn under their
motor force (anti-slip/WSP controlled) and the creep force of their contact; a ``braked``
instrumented axle also carries its share of the air brake through its own friction
brake, under the same wheel-slide protection. The locomotive axles that are not
instrumented pull with their command limited to 90 % of the adhesion peak under their
own locomotive, as their own controllers hold them. Encoders sample the rolled wheel
distance at the log's rate (an encoder's dead span loses its pulses); the body's
accelerometer (:mod:`.accelerometer`) reads the specific force at its own position.

Ground truth for the fused odometry (ALGORITHM.md section 8):

* ``adhered_distance_m`` per axle, the *physical limit* of an odometer without an
  absolute reference: the distance the axle's counter would report, in the declared
  circumference's metres (so with its calibration error ``c_true / c_declared``), had the
  wheel never slipped, slid or stuck: the wheel's rolled distance outside its slip, slide
  and stiction spans, the train's distance times ``1 + c`` (``c`` the axle's creep just
  before) inside them (:func:`adhered_distances`). The limit of a run is the max
  ``|adhered - true distance|`` of its best free-rolling axle plus one pulse.
* :class:`VehicleLimits`: what the consist can do on its line, a true bound of the
  train's acceleration and deceleration, written to the axles file's ``[vehicle]``.
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slipslide.axle import Axle
from slipslide.sim.accelerometer import AccelerometerTruth, accelerometer_readings
from slipslide.sim.adhesion import CONDITIONS, peak_coefficient
from slipslide.sim.control import AntiSlip, Driver
from slipslide.sim.encoder import counter_readings, dead_span_distance
from slipslide.sim.scenario import Scenario
from slipslide.sim.track import CURVE_RESISTANCE_N_PER_KG_DEG, AdhesionZone, Track
from slipslide.sim.train import LBF_PER_TON_TO_N_PER_KG, G, grade_and_curve_resistance_n
from slipslide.sim.wheelset import implicit_wheel_step

#: Roller-bearing starting resistance, about 5 lbf/ton below 1 m/s (AREMA ch. 16).
STARTING_RESISTANCE_N_PER_KG = 5.0 * LBF_PER_TON_TO_N_PER_KG
#: Length of a locomotive and of a car, m (for the train's mid-point).
LOCO_LENGTH_M = 22.3
CAR_LENGTH_M = 17.7


@dataclass(frozen=True, kw_only=True)
class TruthEvent:
    """A true slip, slide or stiction interval of one axle."""

    axle: str
    start_s: float
    end_s: float
    kind: str


@dataclass(frozen=True, kw_only=True, eq=False)
class SimulationResult:
    """A simulated run: the log as a logger writes it and the ground truth.

    Attributes
    ----------
    log_time_s : ndarray
        Time column of the log (dropped samples removed), s.
    counters : dict of str to ndarray
        Raw counter readings per axle, aligned with ``log_time_s``.
    time_s : ndarray
        Every nominal sample time, s.
    distance_m, speed_mps, accel_mps2 : ndarray
        True train motion at ``time_s``.
    wheel_speed_mps, wheel_distance_m, creep : dict of str to ndarray
        Per axle: wheel surface speed, rolled distance and creepage.
    events : list of TruthEvent
        True slip, slide and stiction intervals of the wheels, and the dead spans of the
        encoders (``kind = "dead"``).
    stiction : dict of str to ndarray of bool
        Per axle: a switch holds the wheel back.
    adhered_distance_m : dict of str to ndarray
        Per axle: what its counter would report, in the declared circumference's metres,
        had the wheel never slipped, slid or stuck (see :func:`adhered_distances`).
    accel_log_mps2 : ndarray or None
        The accelerometer column of the log (aligned with ``log_time_s``), m/s^2; None
        without an accelerometer.
    accelerometer : AccelerometerTruth or None
        The accelerometer's reading and its parts at ``time_s``.
    """

    scenario: Scenario
    seed: int | None
    log_time_s: NDArray[np.float64]
    counters: dict[str, NDArray[np.int64]]
    time_s: NDArray[np.float64]
    distance_m: NDArray[np.float64]
    speed_mps: NDArray[np.float64]
    accel_mps2: NDArray[np.float64]
    wheel_speed_mps: dict[str, NDArray[np.float64]]
    wheel_distance_m: dict[str, NDArray[np.float64]]
    creep: dict[str, NDArray[np.float64]]
    events: list[TruthEvent]
    stiction: dict[str, NDArray[np.bool_]]
    adhered_distance_m: dict[str, NDArray[np.float64]]
    accel_log_mps2: NDArray[np.float64] | None
    accelerometer: AccelerometerTruth | None

    def axles(self) -> dict[str, Axle]:
        """The axles as a user's axles file states them: nominal circumference and the
        scenario's encoder (what ``axles.toml`` says)."""
        enc = self.scenario.encoder
        return {
            a.name: Axle(
                circumference_m=a.circumference_m,
                pulses_per_rev=enc.pulses_per_rev,
                counter_bits=enc.counter_bits,
                powered=a.powered,
                name=a.name,
            )
            for a in self.scenario.axles
        }

    def vehicle(self) -> VehicleLimits:
        """The train's class and acceleration limits (what ``axles.toml`` says)."""
        return vehicle_limits(self.scenario)


def _noise_field(
    length_m: float, spacing_m: float, amplitude: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    n = math.ceil(length_m / spacing_m) + 2
    if amplitude <= 0:
        return np.ones(n)
    return np.clip(1.0 + amplitude * rng.standard_normal(n), 0.5, 1.5)


def _with_random_patches(track: Track, sc: Scenario, rng: np.random.Generator) -> Track:
    """The track with the scenario's random low-adhesion patches added (drawn from rng)."""
    rp = sc.random_patches
    if rp.count == 0:
        return track
    starts = np.sort(rng.uniform(rp.start_m, rp.end_m, rp.count))
    lengths = rng.uniform(rp.min_length_m, rp.max_length_m, rp.count)
    scales = rng.uniform(rp.min_scale, rp.max_scale, rp.count)
    zones = tuple(
        AdhesionZone(start_m=float(s), end_m=float(s + ln), condition=rp.condition, scale=float(c))
        for s, ln, c in zip(starts, lengths, scales, strict=True)
    )
    return dataclasses.replace(track, zones=zones + track.zones, _grid={})


#: Speeds (m/s) of the adhesion peak tables that the locomotives' traction limit reads.
PEAK_SPEEDS = np.arange(0.0, 80.0, 0.5)


@functools.cache
def _peak_table(condition: str) -> NDArray[np.float64]:
    """The peak adhesion coefficient of a rail condition at :data:`PEAK_SPEEDS` (computed
    once per process: a numerical search, 400 creep forces a speed)."""
    table = np.array([peak_coefficient(s, CONDITIONS[condition]) for s in PEAK_SPEEDS])
    table.flags.writeable = False
    return table


def interp(x: float, xp: list[float], fp: list[float]) -> float:
    """``float(numpy.interp(x, xp, fp))`` for one finite ``x`` and increasing ``xp``, in
    the same arithmetic as numpy's (bit for bit), without its per-call cost."""
    j = bisect.bisect_right(xp, x) - 1
    if j < 0:
        return fp[0]
    if j >= len(xp) - 1:
        return fp[-1]
    if xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    return slope * (x - xp[j]) + fp[j]


def simulate(
    scenario: Scenario,
    rng: np.random.Generator,
    *,
    progress: object = None,
    seed: int | None = None,
) -> SimulationResult:
    """Simulate ``scenario``; every random draw comes from ``rng``.

    Parameters
    ----------
    scenario : Scenario
    rng : numpy.random.Generator
    progress : callable, optional
        Called as ``progress(done, total)`` with sample counts now and then.
    seed : int, optional
        Recorded in the result only.
    """
    sc = scenario
    consist = sc.consist
    fs = sc.sample_rate_hz
    T = 1.0 / fs
    dt = T / sc.substeps
    n_max = round(sc.max_duration_s * fs)
    track = sc.track
    travel = max(track.length_m, sc.driver.stop_at_m) + 100.0
    noise = _noise_field(travel + 1000.0, sc.adhesion_noise_length_m, sc.adhesion_noise, rng)
    spacing = sc.adhesion_noise_length_m
    track = _with_random_patches(track, sc, rng)
    jitter = np.zeros(n_max)
    if sc.encoder.jitter_s > 0:
        jitter = np.clip(rng.normal(0.0, sc.encoder.jitter_s, n_max), -0.4 * T, 0.4 * T)

    # the loop reads Python floats from lists (the same values as the arrays and the
    # Track methods give: numpy scalar look-ups cost several times more)
    speeds = PEAK_SPEEDS.tolist()
    peak_tables = {name: _peak_table(name).tolist() for name in CONDITIONS}

    cond_params = {name: c.params for name, c in CONDITIONS.items()}
    mass = consist.mass_kg
    m_eff = consist.effective_mass_kg
    train_length = consist.locomotives * LOCO_LENGTH_M + consist.cars * CAR_LENGTH_M
    axles = sc.axles
    na = len(axles)
    powered = [a.powered for a in axles]
    radius = [a.circumference_m * (1.0 + a.calibration_error) / (2 * math.pi) for a in axles]
    m_eq = [a.inertia / r**2 for a, r in zip(axles, radius, strict=True)]
    load = [consist.locomotive_axle_load_n if p else consist.car_axle_load_n for p in powered]
    anti = [AntiSlip(sc.controller) for _ in axles]
    braked = [a.braked for a in axles]
    # a braked axle's share of the train's air brake force, N at full application
    brake_n = [consist.air_brake_decel_mps2 * q / G for q in load]
    n_instr_powered = sum(powered)
    # the axles that are not instrumented, per locomotive (the instrumented ones are on
    # the leading locomotive), each locomotive at its own place in the train
    per_loco = [consist.locomotive_axles] * consist.locomotives
    per_loco[0] = max(per_loco[0] - n_instr_powered, 0)
    loco_offsets = [LOCO_LENGTH_M * (i + 0.5) for i in range(consist.locomotives)]
    loco_axle_load = consist.locomotive_axle_load_n
    loco_axles = consist.locomotive_axles
    tractive_limit_n = consist.tractive_limit_n
    dynamic_brake_limit_n = consist.dynamic_brake_limit_n
    switches = track.switches
    jitter_at = jitter.tolist()
    driver = Driver(sc.driver)
    bearing_n = 150.0
    stick_left = [0.0] * na
    stick_force = [0.0] * na

    metres = track.metre_tables()
    metre_index = metres.index
    # per metre: the rail condition and the zone's scale (the open rail outside zones)
    zone_cond = [sc.rail if z is None else z.condition for z in metres.zone]
    zone_scale = [1.0 if z is None else z.scale for z in metres.zone]
    curve_scale = metres.curve_adhesion_scale
    grade_at = metres.grade_percent
    curve_at = metres.curve_deg
    noise_at = noise.tolist()
    last_noise = noise.size - 2

    def adhesion(pos: float) -> tuple[str, float]:
        m = metre_index(pos)
        j = pos / spacing
        i0 = min(max(int(j), 0), last_noise)
        fr = min(max(j - i0, 0.0), 1.0)
        field = noise_at[i0] * (1 - fr) + noise_at[i0 + 1] * fr
        return zone_cond[m], zone_scale[m] * field * curve_scale[m]

    # outputs at nominal sample times
    out_t = np.arange(n_max, dtype=np.float64) * T
    out_x = np.zeros(n_max)
    out_v = np.zeros(n_max)
    out_u = np.zeros((na, n_max))
    out_sw = np.zeros((na, n_max))
    out_sw_sampled = np.zeros((na, n_max))
    out_stick = np.zeros((na, n_max), dtype=bool)

    x = 0.0
    v = 0.0
    a = 0.0
    u = [0.0] * na
    sw = [0.0] * na
    forces_prev = [0.0] * na
    t = 0.0
    stopped_for = 0.0
    n = n_max
    next_read = 0  # next counter sample: read at k*T + jitter[k]; truth at k*T
    prev_t = 0.0
    prev_sw = list(sw)
    for k in range(n_max):
        out_x[k] = x
        out_v[k] = v
        for j in range(na):
            out_u[j, k] = u[j]
            out_sw[j, k] = sw[j]
            out_stick[j, k] = stick_left[j] > 0
        if progress is not None and k % 10000 == 0:
            progress(k, n_max)  # type: ignore[operator]
        if driver.stopping and v == 0.0:
            stopped_for += T
            if stopped_for >= sc.rest_after_stop_s:
                n = k + 1
                break
        driver.step(t, x, v, a, T)
        for _ in range(sc.substeps):
            tract = driver.notch * tractive_limit_n(v) / loco_axles
            brake = driver.dynamic * dynamic_brake_limit_n(v) / loco_axles
            command = tract - brake  # per locomotive axle, N
            sign = 1.0 if command >= 0 else -1.0
            other = 0.0
            for count, offset in zip(per_loco, loco_offsets, strict=True):
                cond_l, scale_l = adhesion(x - offset)
                peak = interp(v, speeds, peak_tables[cond_l]) * scale_l
                other += count * min(abs(command), 0.9 * peak * loco_axle_load)
            other *= sign
            drives = [0.0] * na
            conds: list[tuple[str, float]] = []
            for j in range(na):
                pos = x - axles[j].position_m
                conds.append(adhesion(pos))
                if powered[j]:
                    if braked[j]:
                        total = command - driver.air * brake_n[j]
                        s_j = 1.0 if total >= 0 else -1.0
                        drives[j] = total * anti[j].step(u[j] - v, v, s_j, dt)
                    else:
                        drives[j] = command * anti[j].step(u[j] - v, v, sign, dt)
                    continue
                drives[j] = -bearing_n if u[j] > 0 else 0.0
                if braked[j]:
                    wsp = anti[j].step(u[j] - v, v, -1.0, dt)
                    drives[j] -= driver.air * brake_n[j] * wsp
                for switch in switches:
                    if pos - v * dt < switch.position_m <= pos and stick_left[j] <= 0:
                        stick_left[j] = switch.duration_s
                        stick_force[j] = switch.stiction_torque_nm / radius[j]
                if stick_left[j] > 0:
                    if u[j] > 0:
                        drives[j] -= stick_force[j]
                    stick_left[j] -= dt
            # the train (not stiff): explicit step with forces at the start of the step
            resist = consist.running_resistance_n(v)
            mid = metre_index(x - train_length / 2)
            resist += grade_and_curve_resistance_n(mass, grade_at[mid], curve_at[mid])
            if v < 1.0:
                resist += STARTING_RESISTANCE_N_PER_KG * mass * (1.0 - v)
            air = driver.air * consist.air_brake_decel_mps2 * mass
            traction = other + sum(forces_prev)
            if v <= 0.0 and traction <= air + resist:
                v_new = 0.0  # static: brakes and resistance hold a train at rest
            else:
                v_new = max(0.0, v + dt * (traction - air - resist) / m_eff)
            for j in range(na):
                cond_name, scale = conds[j]
                u_new, force = implicit_wheel_step(
                    u[j], v_new, drives[j], m_eq[j], load[j], *cond_params[cond_name](scale), dt
                )
                sw[j] += 0.5 * dt * (u[j] + u_new)
                u[j] = u_new
                forces_prev[j] = force if powered[j] else 0.0
            a = (v_new - v) / dt
            x += 0.5 * dt * (v + v_new)
            v = v_new
            t += dt
            while next_read < n_max and next_read * T + jitter_at[next_read] <= t + 1e-12:
                tr = next_read * T + jitter_at[next_read]
                w = 0.0 if t <= prev_t else (tr - prev_t) / (t - prev_t)
                for j in range(na):
                    out_sw_sampled[j, next_read] = prev_sw[j] + w * (sw[j] - prev_sw[j])
                next_read += 1
            prev_t = t
            prev_sw = list(sw)
    # reads still pending when the loop ended (the train at rest): the current distance
    while next_read < n:
        for j in range(na):
            out_sw_sampled[j, next_read] = sw[j]
        next_read += 1
    if progress is not None:
        progress(n, n)  # type: ignore[operator]
    time_s = out_t[:n]
    speed = out_v[:n]
    names = [a_.name for a_ in axles]
    wheel_speed = {nm: out_u[j, :n].copy() for j, nm in enumerate(names)}
    wheel_distance = {nm: out_sw[j, :n].copy() for j, nm in enumerate(names)}
    creep = {nm: (out_u[j, :n] - speed) / np.maximum(speed, 0.5) for j, nm in enumerate(names)}
    stiction = {nm: out_stick[j, :n].copy() for j, nm in enumerate(names)}
    counters = {}
    dead_events: list[TruthEvent] = []
    for j, spec in enumerate(axles):
        c_true = spec.circumference_m * (1.0 + spec.calibration_error)
        counted = dead_span_distance(
            out_sw_sampled[j, :n], time_s, spec.dead_start_s, spec.dead_duration_s
        )
        counters[spec.name] = counter_readings(counted, c_true, sc.encoder, rng)
        dead = np.flatnonzero(
            (time_s >= spec.dead_start_s) & (time_s < spec.dead_start_s + spec.dead_duration_s)
        )
        if spec.dead_duration_s > 0 and dead.size:
            dead_events.append(
                TruthEvent(
                    axle=spec.name,
                    start_s=float(time_s[dead[0]]),
                    end_s=float(time_s[dead[-1]]),
                    kind="dead",
                )
            )
    keep = np.ones(n, dtype=bool)
    if sc.encoder.drop_probability > 0:
        keep = rng.random(n) >= sc.encoder.drop_probability
        keep[0] = keep[-1] = True
    # drawn last, so the counters of a seed are the same with or without an accelerometer
    accel: AccelerometerTruth | None = None
    if sc.accelerometer.enabled:
        grade = track.grades_percent(out_x[:n] - sc.accelerometer.position_m)
        accel = accelerometer_readings(sc.accelerometer, time_s, speed, grade, rng)
    wheel_events = truth_events(time_s, speed, wheel_speed, stiction, sc.event_slip_velocity_mps)
    declared = {a_.name: 1.0 / (1.0 + a_.calibration_error) for a_ in axles}
    adhered = adhered_distances(
        time_s,
        speed,
        out_x[:n],
        wheel_speed,
        wheel_distance,
        creep,
        wheel_events,
        declared,
    )
    events = sorted(wheel_events + dead_events, key=lambda ev: (ev.start_s, ev.axle))
    return SimulationResult(
        scenario=sc,
        seed=seed,
        log_time_s=time_s[keep],
        counters={nm: c[keep] for nm, c in counters.items()},
        time_s=time_s,
        distance_m=out_x[:n].copy(),
        speed_mps=speed.copy(),
        # the acceleration over each sample period, consistent with the speed samples
        accel_mps2=np.append(np.diff(speed), 0.0) / T,
        wheel_speed_mps=wheel_speed,
        wheel_distance_m=wheel_distance,
        creep=creep,
        events=events,
        stiction=stiction,
        adhered_distance_m=adhered,
        accel_log_mps2=None if accel is None else accel.reading_mps2[keep],
        accelerometer=accel,
    )


@dataclass(frozen=True, kw_only=True)
class VehicleLimits:
    """What the train can do: its class and its acceleration bounds (both magnitudes).

    Attributes
    ----------
    vehicle_class : str
        "freight", "passenger" or "tram".
    max_accel_mps2 : float
        Largest acceleration, m/s^2: every locomotive's starting tractive effort (within
        dry adhesion) plus gravity on the line's steepest downgrade, over the effective mass.
    max_decel_mps2 : float
        Largest deceleration without sliding, m/s^2 (a positive magnitude): full air brake
        plus every locomotive's full dynamic brake, running resistance at 1.2 times the
        cruise speed plus the starting resistance, gravity on the steepest upgrade and the
        resistance of the sharpest curve, over the effective mass.
    """

    vehicle_class: str
    max_accel_mps2: float
    max_decel_mps2: float


def vehicle_limits(scenario: Scenario) -> VehicleLimits:
    """The acceleration bounds of ``scenario``'s consist on its line (:class:`VehicleLimits`)."""
    c = scenario.consist
    down, up = scenario.track.grade_range_percent()
    adhesion_n = c.locomotive_axles * CONDITIONS["dry"].mu0 * c.locomotive_axle_load_n
    traction = c.locomotives * min(c.starting_tractive_effort_n, adhesion_n)
    accel = (traction + c.mass_kg * G * max(0.0, -down) / 100.0) / c.effective_mass_kg
    brake = (
        c.air_brake_decel_mps2 * c.mass_kg
        + c.locomotives * min(c.dynamic_brake_n, adhesion_n)
        + c.running_resistance_n(1.2 * scenario.driver.cruise_speed_mps)
        + STARTING_RESISTANCE_N_PER_KG * c.mass_kg
        + c.mass_kg * G * max(0.0, up) / 100.0
        + c.mass_kg * CURVE_RESISTANCE_N_PER_KG_DEG * scenario.track.max_curve_deg()
    )
    return VehicleLimits(
        vehicle_class=scenario.vehicle_class,
        max_accel_mps2=accel,
        max_decel_mps2=brake / c.effective_mass_kg,
    )


def adhered_distances(
    time_s: NDArray[np.float64],
    speed_mps: NDArray[np.float64],
    distance_m: NDArray[np.float64],
    wheel_speed_mps: dict[str, NDArray[np.float64]],
    wheel_distance_m: dict[str, NDArray[np.float64]],
    creep: dict[str, NDArray[np.float64]],
    events: list[TruthEvent],
    scale: dict[str, float],
    tail_s: float = 2.0,
    merge_gap_s: float = 2.0,
) -> dict[str, NDArray[np.float64]]:
    """Per axle, the distance its counter would report had the wheel never slipped.

    The physical limit of an odometer without an absolute reference (ALGORITHM.md
    section 8): the distance a wheel rolls with creep only. Outside the axle's slip,
    slide and stiction spans it is the wheel's own rolled distance; inside a span, the
    train's distance times ``1 + c`` with ``c`` the axle's creep just before the span (the
    median over the second that ends 0.25 s before it; 0 for a span at the start).
    Each truth event is widened into a span by its tails, the samples next to it (up to
    ``tail_s``) whose slip velocity ``|u - v|`` still exceeds ``0.02 m/s + 0.5 % of v``
    (the wheel slipping below the event threshold), and spans closer than
    ``merge_gap_s`` are joined: the slip between the bursts of one episode is slip, not
    creep. The result is in the declared circumference's metres (``scale = c_declared /
    c_true``), so it includes the axle's calibration error, and starts at 0. The limit of
    a run is the max ``|adhered - true distance|`` of its best free-rolling axle plus one
    pulse.
    """
    n = time_s.size
    T = float(time_s[1] - time_s[0]) if n > 1 else 0.01
    tail = round(tail_s / T)
    gap = round(merge_gap_s / T)
    dx = np.diff(distance_m)
    out: dict[str, NDArray[np.float64]] = {}
    for name, u in wheel_speed_mps.items():
        slipping = np.abs(u - speed_mps) > 0.02 + 0.005 * speed_mps
        spans: list[list[int]] = []
        for ev in events:
            if ev.axle != name:
                continue
            s = round(ev.start_s / T)
            e = round(ev.end_s / T)
            lo = s
            while lo > 0 and s - lo < tail and slipping[lo - 1]:
                lo -= 1
            hi = e
            while hi < n - 1 and hi - e < tail and slipping[hi + 1]:
                hi += 1
            if spans and lo - spans[-1][1] <= gap:
                spans[-1][1] = max(spans[-1][1], hi)
            else:
                spans.append([lo, hi])
        steps = np.diff(wheel_distance_m[name])
        for lo, hi in spans:
            # the creep just before: the median over the second that ends 0.25 s before
            # the span (the last samples before it are already the onset)
            before = creep[name][max(lo - round(1.0 / T), 0) : max(lo - round(0.25 / T), 0)]
            c = float(np.median(before)) if before.size else 0.0
            # the intervals touching the span: from sample lo - 1 to sample hi + 1
            a = max(lo - 1, 0)
            steps[a : hi + 1] = dx[a : hi + 1] * (1.0 + c)
        out[name] = np.concatenate([[0.0], np.cumsum(steps)]) * scale[name]
    return out


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """[start, end] index pairs of the True runs of ``mask``."""
    if not mask.any():
        return []
    d = np.diff(mask.astype(np.int8), prepend=0, append=0)
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def truth_events(
    time_s: NDArray[np.float64],
    speed: NDArray[np.float64],
    wheel_speed: dict[str, NDArray[np.float64]],
    stiction: dict[str, NDArray[np.bool_]],
    threshold_mps: float,
    merge_gap_s: float = 0.5,
    min_duration_s: float = 0.05,
) -> list[TruthEvent]:
    """True slip/slide intervals: ``|u - v| > threshold``, gaps under ``merge_gap_s`` merged."""
    events: list[TruthEvent] = []
    T = float(time_s[1] - time_s[0]) if time_s.size > 1 else 0.01
    gap = round(merge_gap_s / T)
    for name, u in wheel_speed.items():
        w = u - speed
        runs = _runs(np.abs(w) > threshold_mps)
        merged: list[list[int]] = []
        for s, e in runs:
            if merged and s - merged[-1][1] <= gap:
                merged[-1][1] = e
            else:
                merged.append([s, e])
        for s, e in merged:
            if (e - s) * T < min_duration_s:
                continue
            if stiction[name][max(0, s - gap) : e + 1].any():
                kind = "stiction"
            else:
                kind = "slip" if w[s : e + 1].mean() > 0 else "slide"
            events.append(
                TruthEvent(axle=name, start_s=float(time_s[s]), end_s=float(time_s[e]), kind=kind)
            )
    events.sort(key=lambda ev: (ev.start_s, ev.axle))
    return events


def _ceil4(value: float) -> float:
    """``value`` rounded up to 4 decimals: a written bound stays a bound."""
    return math.ceil(value * 1e4) / 1e4


def axles_toml(result: SimulationResult, *, fusion_tables: bool = True) -> str:
    """The axles file a user would write for this run (what ``compensate`` reads).

    With ``fusion_tables``: a ``[vehicle]`` table (class and acceleration limits, see
    :class:`VehicleLimits`) and, when the run has an accelerometer, an ``[accelerometer]``
    table naming its log column and sign.
    """
    sc = result.scenario
    lines = [
        f"# axles of simulated scenario '{sc.name}'",
        f"sample_rate_hz = {sc.sample_rate_hz!r}",
        "",
    ]
    if fusion_tables:
        lim = result.vehicle()
        c = sc.consist
        down, up = sc.track.grade_range_percent()
        lines += [
            "[vehicle]",
            f"# {c.locomotives} locomotives and {c.cars} cars, {c.mass_kg / 1000:.0f} t; "
            f"grades {down:.2f} % to {up:.2f} %",
            f'class = "{lim.vehicle_class}"',
            "# starting tractive effort of every locomotive plus the steepest downgrade",
            f"max_accel_mps2 = {_ceil4(lim.max_accel_mps2)!r}",
            "# magnitude: full air brake and dynamic brake (no sliding), resistance,",
            "# the steepest upgrade and the sharpest curve",
            f"max_decel_mps2 = {_ceil4(lim.max_decel_mps2)!r}",
            "",
        ]
        if sc.accelerometer.enabled:
            lines += [
                "[accelerometer]",
                "# longitudinal specific force, m/s^2, forward positive after the sign",
                'column = "accel_mps2"',
                f"sign = {sc.accelerometer.sign}",
                "",
            ]
    for spec in sc.axles:
        lines += [
            f"[axles.{spec.name}]",
            f"circumference_m = {spec.circumference_m!r}",
            f"pulses_per_rev = {sc.encoder.pulses_per_rev}",
            f"counter_bits = {sc.encoder.counter_bits}",
            f"powered = {'true' if spec.powered else 'false'}",
            # a free-rolling axle without a friction brake (a motor brakes the powered ones)
            *([] if spec.powered or spec.braked else ["braked = false"]),
            "",
        ]
    return "\n".join(lines)


def write_run(
    result: SimulationResult, directory: str | Path, *, fusion_tables: bool = True
) -> list[Path]:
    """Write ``log.csv``, ``axles.toml``, ``truth.csv`` and ``events.csv`` into ``directory``.

    ``log.csv``: ``time_s``, one raw counter column per axle and, with an accelerometer,
    ``accel_mps2``. ``truth.csv``: per nominal sample the train's ``distance_m``,
    ``speed_mps``, ``accel_mps2`` (mean over the next sample period); per axle
    ``<axle>_wheel_speed_mps``, ``<axle>_creep``, ``<axle>_wheel_distance_m`` (rolled, m) and
    ``<axle>_adhered_distance_m`` (see :func:`adhered_distances`); with an accelerometer
    ``accel_specific_force_mps2`` (noise- and bias-free reading), ``accel_bias_mps2`` and
    ``accel_grade_percent``. ``events.csv``: ``axle, start_s, end_s, kind`` with kind slip,
    slide, stiction or dead. ``fusion_tables`` adds ``[vehicle]`` and ``[accelerometer]``
    to ``axles.toml`` (see :func:`axles_toml`); on by default, ``io.config`` reads them.
    """
    from slipslide.io.atomic import write_text_atomic
    from slipslide.io.tables import write_table

    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    # times as the sample's time (0.3, not 0.30000000000000004: k * T in floating point)
    log: dict[str, object] = {"time_s": np.round(result.log_time_s, 9), **result.counters}
    if result.accel_log_mps2 is not None:
        log["accel_mps2"] = result.accel_log_mps2
    truth: dict[str, object] = {
        "time_s": np.round(result.time_s, 9),
        "distance_m": result.distance_m,
        "speed_mps": result.speed_mps,
        "accel_mps2": result.accel_mps2,
    }
    for name in result.counters:
        truth[f"{name}_wheel_speed_mps"] = result.wheel_speed_mps[name]
        truth[f"{name}_creep"] = result.creep[name]
        truth[f"{name}_wheel_distance_m"] = result.wheel_distance_m[name]
        truth[f"{name}_adhered_distance_m"] = result.adhered_distance_m[name]
    if result.accelerometer is not None:
        truth["accel_specific_force_mps2"] = result.accelerometer.specific_force_mps2
        truth["accel_bias_mps2"] = result.accelerometer.bias_mps2
        truth["accel_grade_percent"] = result.accelerometer.grade_percent
    events = {
        "axle": [e.axle for e in result.events],
        "start_s": np.round(np.array([e.start_s for e in result.events], dtype=np.float64), 9),
        "end_s": np.round(np.array([e.end_s for e in result.events], dtype=np.float64), 9),
        "kind": [e.kind for e in result.events],
    }
    paths = [folder / "log.csv", folder / "axles.toml", folder / "truth.csv", folder / "events.csv"]
    write_table(paths[0], log)
    write_text_atomic(paths[1], axles_toml(result, fusion_tables=fusion_tables))
    write_table(paths[2], truth)
    write_table(paths[3], events)
    return paths
