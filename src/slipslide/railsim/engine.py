"""The compiled time-stepping engine of the second generator.

Every compiled function of the loop lives in this module (numba's ``cache=True`` keys on
the file of the jitted function only). One step of ``STEP_S`` (1 ms, whatever the log's
rate, so a seed gives the same physics at 10 Hz and 1000 Hz):

1. the driver (``driver``) moves a notch or a brake step;
2. each instrumented wheel: motor force (demand times the anti-slip factor, with a
   first-order lag), brake force (command, relieved by wheel-slide protection, with
   apply/release lags), then its speed by backward Euler,
   ``m_eq (w1 - w0) / h = F_motor - F_brake - N mu(w1 - v)``, solved by Newton's method
   (the adhered branch is far too stiff for an explicit step); a wheel the brake holds
   (``w1 < 0``) stays locked;
3. the wheels the train carries without sensors: their force demand capped by adhesion;
4. the train: ``M_eff dv/dt = sum F_adh + F_rest - R(v) - M g sin(grade)``, with the
   wheels' force slope in the denominator (a linearised implicit step), ``v >= 0``;
5. samples on the log's grid by linear interpolation inside the step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from slipslide.railsim.adhesion import V_CREEP_MIN_MPS

STEP_S = 0.001
G = 9.81
#: Anti-slip and wheel-slide protection measure creep against at least this speed, m/s.
CONTROL_SPEED_MIN_MPS = 3.0
#: Brake command kept on a wheel while its wheel-slide protection releases (fraction).
WSP_RESIDUAL = 0.1

#: Bearing and rolling drag on every wheel, fraction of its load.
ROLLING_DRAG = 0.001

#: Wheel-slide protection dumps the brake with this time constant, s.
WSP_DUMP_S = 0.08

#: A creep-hold controller pulls a wheel above its target creep back at this rate, 1/s.
HOLD_CUT_RATE_PER_S = 10.0

#: Sand raises the friction scale under the powered wheels to at least this when
#: starting (below SAND_BELOW_MPS with power on), so that no train stalls on leaves.
SAND_MU = 0.2
SAND_BELOW_MPS = 3.0

#: Newton's method on the wheel step: at most this many iterations, stopping once a
#: correction is below the tolerance (m/s).
NEWTON_ITERATIONS = 6
NEWTON_TOLERANCE_MPS = 1e-9

RUNNING, DWELLING, DONE = 0, 1, 2


@njit(cache=True)
def braking_envelope(
    limit: NDArray[np.float64], stop_index: int, decel: float, dx: float
) -> NDArray[np.float64]:  # pragma: no cover - compiled
    """Highest speed at each grid point that meets every limit and stops at the stop."""
    n = limit.size
    env = np.zeros(n)
    k = min(stop_index, n - 1)
    env[k] = 0.0
    for i in range(k - 1, -1, -1):
        reach = math.sqrt(env[i + 1] * env[i + 1] + 2.0 * decel * dx)
        env[i] = min(limit[i], reach)
    return env


@njit(cache=True)
def _adhesion(
    dv: float, vr: float, mu0: float, k: float, a: float, b: float
) -> tuple[float, float]:  # pragma: no cover - compiled
    """Signed coefficient of ``adhesion.adhesion_coefficient`` and its slope d/d(dv)."""
    s = abs(dv)
    e1 = math.exp(-k * s / vr)
    eb = math.exp(-b * s)
    fall = (1.0 - a) * eb + a
    mu = mu0 * (1.0 - e1) * fall
    slope = mu0 * ((k / vr) * e1 * fall - (1.0 - e1) * (1.0 - a) * b * eb)
    if dv < 0.0:
        mu = -mu
    return mu, slope


@njit(cache=True)
def _lag(value: float, target: float, dt: float, tau: float) -> float:  # pragma: no cover
    if tau <= dt:
        return target
    return value + (target - value) * dt / tau


@njit(cache=True)
def _grid_index(x: float, x0: float, n: int) -> int:  # pragma: no cover - compiled
    k = math.floor(x - x0)
    if k < 0:
        return 0
    if k >= n:
        return n - 1
    return k


@njit(cache=True)
def simulate(  # pragma: no cover - compiled
    vehicle: NDArray,
    wheels: NDArray,
    driver: NDArray,
    x0: float,
    mu0_g: NDArray[np.float64],
    stiff_g: NDArray[np.float64],
    fall_ratio_g: NDArray[np.float64],
    fall_rate_g: NDArray[np.float64],
    sin_train_g: NDArray[np.float64],
    envelopes: NDArray[np.float64],
    stops_m: NDArray[np.float64],
    dwell_s: NDArray[np.float64],
    emergencies_m: NDArray[np.float64],
    switch_wheel: NDArray[np.int64],
    switch_m: NDArray[np.float64],
    switch_s: NDArray[np.float64],
    t_out: NDArray[np.float64],
    h: float,
) -> tuple:
    """Run the train until the last stop (plus the tail) or the end of ``t_out``.

    Returns the number of samples written and the sampled arrays: front position (m),
    train speed (m/s), train acceleration (m/s^2), per wheel tread speed (m/s) and
    rolled distance (m), the notch and the brake step (service steps, then emergency).
    """
    ve = vehicle[0]
    dr = driver[0]
    n_w = wheels.shape[0]
    n_out = t_out.size
    n_grid = mu0_g.size
    # the wheels, unpacked by field
    offset = np.empty(n_w)
    load = np.empty(n_w)
    m_eq = np.empty(n_w)
    powered = np.empty(n_w)
    braked = np.empty(n_w)
    wsp = np.empty(n_w)
    c_low = np.empty(n_w)
    c_high = np.empty(n_w)
    cut_rate = np.empty(n_w)
    restore_rate = np.empty(n_w)
    cut_floor = np.empty(n_w)
    wsp_rel = np.empty(n_w)
    wsp_re = np.empty(n_w)
    wsp_decel = np.empty(n_w)
    hold = np.empty(n_w)
    for i in range(n_w):
        offset[i] = wheels[i]["offset_m"]
        load[i] = wheels[i]["load_n"]
        m_eq[i] = wheels[i]["mass_eq_kg"]
        powered[i] = wheels[i]["powered"]
        braked[i] = wheels[i]["braked"]
        wsp[i] = wheels[i]["wsp"]
        c_low[i] = wheels[i]["creep_low"]
        c_high[i] = wheels[i]["creep_high"]
        cut_rate[i] = wheels[i]["cut_rate_per_s"]
        restore_rate[i] = wheels[i]["restore_rate_per_s"]
        cut_floor[i] = wheels[i]["cut_floor"]
        wsp_rel[i] = wheels[i]["wsp_release_creep"]
        wsp_re[i] = wheels[i]["wsp_reapply_creep"]
        wsp_decel[i] = wheels[i]["wsp_decel_mps2"]
        hold[i] = wheels[i]["drift_hold_s"]
    mass = ve["mass_kg"]
    mass_eff = ve["mass_eff_kg"]
    traction = ve["traction_n"]
    power = ve["power_w"]
    notches = ve["notches"]
    service_steps = ve["brake_steps"]
    emergency_step = service_steps + 1
    a_service = ve["service_decel_mps2"]
    a_emergency = ve["emergency_adhesion_decel_mps2"]
    a_track = ve["track_brake_decel_mps2"]
    tau_motor = ve["motor_lag_s"]
    tau_apply = ve["brake_apply_s"]
    tau_release = ve["brake_release_s"]
    r0 = ve["resist0_mps2"]
    r1 = ve["resist1_per_s"]
    r2 = ve["resist2_per_m"]
    powered_units = ve["powered_units"]
    rest_powered = ve["rest_powered_units"]
    rest_powered_load = ve["rest_powered_load_n"]
    rest_braked_load = ve["rest_braked_load_n"]
    braked_load = ve["braked_load_n"]
    tick = dr["tick_s"]
    interval = dr["notch_interval_s"]
    look = dr["look_ahead_s"]
    band = dr["band_mps"]
    band_high = dr["band_high_mps"]
    stop_zone = dr["stop_zone_m"]
    emergency_pause = dr["emergency_pause_s"]
    emergency_min = dr["emergency_min_speed_mps"]
    tail = dr["tail_s"]
    n_legs = stops_m.size
    n_switch = switch_m.size
    # outputs
    x_o = np.zeros(n_out)
    v_o = np.zeros(n_out)
    a_o = np.zeros(n_out)
    w_o = np.zeros((n_out, n_w))
    d_o = np.zeros((n_out, n_w))
    notch_o = np.zeros(n_out, np.int64)
    brake_o = np.zeros(n_out, np.int64)
    # state
    x = 0.0
    v = 0.0
    acc = 0.0
    w = np.zeros(n_w)
    d = np.zeros(n_w)
    w_new = np.zeros(n_w)
    factor = np.ones(n_w)
    f_motor = np.zeros(n_w)
    f_brake = np.zeros(n_w)
    releasing = np.zeros(n_w, np.bool_)
    drifting_for = np.zeros(n_w)
    recovering = np.zeros(n_w, np.bool_)
    stick_until = np.full(n_w, -1.0)
    switch_done = np.zeros(n_switch, np.bool_)
    f_rest_brake = 0.0
    f_rest_motor = 0.0
    notch = 0
    brake = 1
    since_change = 1e9
    next_tick = 0.0
    phase = DWELLING
    leg = 0
    phase_end = 2.0  # the brake is released two seconds into the log
    emergency = False
    next_emergency = 0
    done_at = 0.0
    t = 0.0
    j = 0
    while j < n_out and t_out[j] <= 0.0:
        j += 1  # the initial state is all zeros
    while j < n_out:
        # 1. the driver
        if t >= next_tick:
            next_tick += tick
            since_change += tick
            if phase == RUNNING:
                if next_emergency < emergencies_m.size and x >= emergencies_m[next_emergency]:
                    next_emergency += 1
                    if v > emergency_min:
                        emergency = True
                if emergency:
                    notch = 0
                    brake = emergency_step
                    if v < 0.01:
                        emergency = False
                        phase = DWELLING
                        phase_end = t + emergency_pause
                        brake = service_steps
                elif (x >= stops_m[leg] - stop_zone and v < 2.0) or x >= stops_m[leg]:
                    notch = 0
                    brake = service_steps
                    if v < 0.01:
                        if leg + 1 < n_legs:
                            phase = DWELLING
                            phase_end = t + dwell_s[leg]
                            leg += 1
                        else:
                            phase = DONE
                            done_at = t + tail
                elif since_change >= interval:
                    k1 = _grid_index(x, x0, n_grid)
                    k2 = _grid_index(x + v * look, x0, n_grid)
                    vt = min(envelopes[leg, k1], envelopes[leg, k2])
                    changed = True
                    if v > vt + band_high:
                        if notch > 0:
                            notch = 0
                        elif brake < service_steps:
                            brake += 1
                        else:
                            changed = False
                    elif v > vt:
                        if notch > 0:
                            notch -= 1
                        elif brake > 0 and acc < -0.5 * a_service:
                            brake -= 1
                        else:
                            changed = False
                    elif v > vt - band:
                        if brake > 0:
                            brake -= 1
                        elif (acc < -0.01 or v < 0.5) and notch < notches:
                            notch += 1
                        else:
                            changed = False
                    else:
                        if brake > 0:
                            brake -= 1
                        elif notch < notches:
                            notch += 1
                        else:
                            changed = False
                    if changed:
                        since_change = 0.0
            elif phase == DWELLING:
                notch = 0
                if t >= phase_end:
                    phase = RUNNING
                    brake = 0
                    since_change = interval
        # demands
        f_avail = min(traction, power / max(v, 0.5))
        f_unit = f_avail * notch / notches / powered_units
        if brake == emergency_step:
            brake_total = mass * a_emergency
            track_brake = mass * a_track
        else:
            brake_total = mass * a_service * brake / service_steps
            track_brake = 0.0
        brake_per_n = brake_total / braked_load  # brake force per newton of braked load
        # starting with power on bad rail, the driver sands under the powered wheels
        sanding = notch > 0 and v < SAND_BELOW_MPS
        # 2. instrumented wheels
        vr = max(v, V_CREEP_MIN_MPS)
        vc = max(v, CONTROL_SPEED_MIN_MPS)
        sum_f = 0.0
        sum_slope = 0.0
        for i in range(n_w):
            k = _grid_index(x - offset[i], x0, n_grid)
            mu0 = mu0_g[k]
            stiff = stiff_g[k]
            fa = fall_ratio_g[k]
            fb = fall_rate_g[k]
            if sanding and powered[i] > 0.0:
                mu0 = max(mu0, SAND_MU)
            if powered[i] > 0.0 and hold[i] > 1e8:
                f_motor[i] = _lag(f_motor[i], factor[i] * f_unit, h, tau_motor)
            elif powered[i] > 0.0:
                # creep-hold controller: the torque that holds the slip velocity at its
                # target (creep_low), approached at restore_rate; zero target while it
                # re-adheres the wheel after drift_hold
                target = 0.0 if recovering[i] else c_low[i] * vc
                mu_t, _ = _adhesion(target, vr, mu0, stiff, fa, fb)
                gap = target - (w[i] - v)
                rate = restore_rate[i] if gap > 0.0 else HOLD_CUT_RATE_PER_S
                f_hold = load[i] * mu_t + m_eq[i] * rate * gap
                f_motor[i] = _lag(f_motor[i], min(f_unit, max(f_hold, 0.0)), h, tau_motor)
            command = brake_per_n * load[i] * braked[i]
            if releasing[i]:
                command *= WSP_RESIDUAL
            if releasing[i]:
                tau = WSP_DUMP_S
            elif command > f_brake[i]:
                tau = tau_apply
            else:
                tau = tau_release
            f_brake[i] = _lag(f_brake[i], command, h, tau)
            drag = f_brake[i] + ROLLING_DRAG * load[i]
            for s in range(n_switch):
                if not switch_done[s] and switch_wheel[s] == i and x - offset[i] >= switch_m[s]:
                    switch_done[s] = True
                    stick_until[i] = t + switch_s[s]
            if t < stick_until[i]:
                drag += 3.0 * mu0 * load[i]  # the wheel is held (check rail, frog)
            w0 = w[i]
            mh = m_eq[i] / h
            w1 = w0
            for _ in range(NEWTON_ITERATIONS):
                mu, slope = _adhesion(w1 - v, vr, mu0, stiff, fa, fb)
                g = mh * (w1 - w0) + load[i] * mu - (f_motor[i] - drag)
                step = g / (mh + load[i] * slope)
                w1 -= step
                if abs(step) < NEWTON_TOLERANCE_MPS:
                    break
            if w1 < 0.0:
                w1 = 0.0  # friction holds a locked wheel
            mu, slope = _adhesion(w1 - v, vr, mu0, stiff, fa, fb)
            sum_f += load[i] * mu
            sum_slope += load[i] * max(slope, 0.0)
            w_new[i] = w1
            creep = (w1 - v) / vc
            # anti-slip, threshold mode: cut torque above creep_high, restore below
            # creep_low (creep-hold mode is handled before the wheel step)
            if powered[i] > 0.0 and hold[i] > 1e8:
                if creep > c_high[i]:
                    factor[i] = max(cut_floor[i], factor[i] - cut_rate[i] * h)
                elif creep < c_low[i]:
                    factor[i] = min(1.0, factor[i] + restore_rate[i] * h)
            elif powered[i] > 0.0:
                if creep > 0.5 * c_low[i] and f_unit > 0.0:
                    drifting_for[i] += h
                    if drifting_for[i] > hold[i]:
                        recovering[i] = True
                if recovering[i] and creep < 0.2 * c_low[i]:
                    recovering[i] = False
                    drifting_for[i] = 0.0
            # wheel-slide protection: on creep, or on the wheel decelerating too fast
            if wsp[i] > 0.0 and brake_total > 0.0:
                wheel_acc = (w1 - w0) / h
                if not releasing[i] and (creep < -wsp_rel[i] or wheel_acc - acc < -wsp_decel[i]):
                    releasing[i] = True
                elif releasing[i] and creep > -wsp_re[i] and wheel_acc - acc > -wsp_decel[i]:
                    releasing[i] = False
            else:
                releasing[i] = False
        # 3. the rest of the train, under the front's condition
        k = _grid_index(x, x0, n_grid)
        cap = 0.9 * (max(mu0_g[k], SAND_MU) if sanding else mu0_g[k])
        f_rest_motor = _lag(
            f_rest_motor, rest_powered * min(f_unit, cap * rest_powered_load), h, tau_motor
        )
        rest_command = min(brake_per_n * rest_braked_load, cap * rest_braked_load)
        tau = tau_apply if rest_command > f_rest_brake else tau_release
        f_rest_brake = _lag(f_rest_brake, rest_command, h, tau)
        # 4. the train
        sin_g = sin_train_g[k]
        force = sum_f + f_rest_motor - f_rest_brake - mass * G * sin_g
        if v > 0.0:
            force -= mass * (r0 + r1 * v + r2 * v * v) + track_brake
        v1 = v + h * force / (mass_eff + h * sum_slope)
        if v1 < 0.0:
            v1 = 0.0
        acc = (v1 - v) / h
        x1 = x + 0.5 * (v + v1) * h
        t1 = t + h
        # 5. samples inside this step
        while j < n_out and t_out[j] <= t1 + 1e-12:
            f = (t_out[j] - t) / h
            x_o[j] = x + f * (x1 - x)
            v_o[j] = v + f * (v1 - v)
            a_o[j] = acc
            for i in range(n_w):
                w_o[j, i] = w[i] + f * (w_new[i] - w[i])
                d_o[j, i] = d[i] + f * 0.5 * (w[i] + w_new[i]) * h
            notch_o[j] = notch
            brake_o[j] = brake
            j += 1
        for i in range(n_w):
            d[i] += 0.5 * (w[i] + w_new[i]) * h
            w[i] = w_new[i]
        x = x1
        v = v1
        t = t1
        if phase == DONE and t >= done_at:
            break
    return j, x_o, v_o, a_o, w_o, d_o, notch_o, brake_o
