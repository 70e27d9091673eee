"""Compiled steps of the fused train odometry (ALGORITHM.md section 8, docs/fusion.md).

Each function is one numbered step of ``docs/fusion.md``; :func:`causal_pass` and
:func:`stream_step` read as its Step 1 and Step 2 listings, :func:`smooth_assemble` as Step 3.
The batch arrays are laid out axle by axle, ``(n, N)``: each axle's samples are contiguous,
so its columns of the result are views, not copies. The state
is named: numpy structured arrays with the dtypes below, one record for the train
(:data:`TRAIN_DTYPE`), one per axle (:data:`AXLE_DTYPE`) and one for the parameters
(:data:`PARAM_DTYPE`), so a new field is one edit here. The batch passes and the streaming
``TrainOdometer`` call the same :func:`filter_step`, so the streamed result equals the causal
batch result bit for bit.

Written for speed without changing a bit of the results: the steps that run at every
sample are inlined into the passes and take the train's state as its record and the
observers' outputs in the axles' records (an array handed to an inlined step is reference
counted, atomically, each time: it cost the passes half their time); the rare ones
(:func:`relock`, :func:`coast_step`) are called. Every step compiles with numpy's error
model: no division here can be by zero (each divisor is a positive setting, a scale
within ``max_scale_deviation`` of 1, or a count tested above 0), and Python's model would
test every one and keep a path to raise from at every sample.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from slipslide.engine.observer import SPEED_GAIN_ROWS, observer_step, speed_observer_step

#: Per-axle states written to ``<axle>_state``.
ADHERED, SLIP, SLIDE = 0, 1, 2

#: Step 2 rule 5: the scales learn only from samples over which the train moved more than
#: this, m. At a standstill ``dD`` is 0 or a rounding error of ``D`` while an axle's
#: observer may still settle by up to millimetres a sample (10 Hz); with ``dD > 0`` those
#: steps counted or not as the last bit of ``D`` fell.
MOVED_M = 1e-9

#: Parameters of one pass (docs/fusion.md, Inputs and Derived).
PARAM_DTYPE = np.dtype(
    [
        ("T", np.float64),  # sampling period, s
        ("a_max", np.float64),  # largest train acceleration, m/s^2
        ("d_max", np.float64),  # largest train deceleration (magnitude), m/s^2
        ("speed_gate", np.float64),  # m/s
        ("speed_gate_ratio", np.float64),  # 1
        ("speed_gate_pulse_s", np.float64),  # s
        ("drift_time_s", np.float64),  # s
        ("alpha_drift", np.float64),  # 1
        ("drift_gate", np.float64),  # m/s
        ("drift_gate_ratio", np.float64),  # 1
        ("readmit_n", np.int64),  # samples
        ("alpha_bias", np.float64),  # 1
        ("scale_prior_m", np.float64),  # m
        ("max_scale_deviation", np.float64),  # 1
        ("bound_pulses", np.float64),  # pulses
        ("circumference_tolerance", np.float64),  # 1
        ("speed_uncertainty", np.float64),  # m/s
        ("a_unc", np.float64),  # m/s^2
        ("leak_s", np.float64),  # s
        ("creep_ratio", np.float64),  # 1, undetected creep of driven axles used alone
        ("brake_creep_ratio", np.float64),  # 1, ... of braked free-rolling ones, braking
        ("beta1", np.float64),  # tracker speed gain
        ("accel_track_ratio", np.float64),  # tracker gain share with an accelerometer
        ("bias_track", np.float64),  # 1/s, the bias's share of the tracker's lag (0: none)
        ("has_free", np.bool_),  # the log has free-rolling (unpowered) axles
        ("log_free", np.bool_),  # has_free as the log has them (Step 3 rule 0c: not out)
        ("causal", np.bool_),  # the causal filter alone (streaming), not a smoother pass
        ("standin_ratio", np.float64),  # tracker gain share while driven axles stand in
        ("relock_s", np.float64),  # s of coasting before the axles may relock it
        ("max_coast_s", np.float64),  # s after which they relock it within a grade's error
        ("runaway_coast_s", np.float64),  # s after which they relock it whatever it predicts
        ("standing_speed", np.float64),  # m/s: a wheel slower than this stands
        ("rolling_speed", np.float64),  # m/s: ... while another faster than this rolls
        ("jerk_limit", np.float64),  # m/s^3, how fast the predicted acceleration may change
        ("accel_margin", np.float64),  # m/s^2 beyond the vehicle's limits
        ("grade_accel", np.float64),  # m/s^2 the accelerometer's prediction may pass them by
        ("braking_accel", np.float64),  # m/s^2: a gap slowing faster than this brakes
        ("island_n", np.int64),  # samples: shorter trusted runs between gaps join them
        ("anchor_n", np.int64),  # samples beside a gap whose speeds give its end speeds
        ("traction_n", np.int64),  # samples of TRACTION_HALF_S (Step 3 rule 6, traction)
        ("time_sign", np.float64),  # 1 forward, -1 for the backward pass
        ("low_speed", np.float64),  # m/s below which the speed gate widens
        ("low_speed_gate", np.float64),  # m/s added to the gate at standstill
        ("turn_m", np.float64),  # m half of the axles turn, beyond a pulse, to end a rest
        ("q_max", np.float64),  # m, largest pulse distance
        ("has_accel", np.bool_),
        ("adaptive", np.bool_),  # adaptive scales (F1, streaming) or fixed (F2, B)
    ]
)

#: The train's state in the causal filter (Step 2).
TRAIN_DTYPE = np.dtype(
    [
        ("D", np.float64),  # distance, m
        ("V", np.float64),  # speed, m/s
        ("A", np.float64),  # acceleration, m/s^2
        ("b", np.float64),  # accelerometer bias incl. g sin(grade), m/s^2
        ("n_bias", np.int64),  # trusted samples the bias has learnt from
        ("P", np.float64),  # tracker speed, m/s
        ("Ap", np.float64),  # tracker acceleration, m/s^2
        ("coast", np.float64),  # time coasting so far, s (0: not coasting)
        ("v_c", np.float64),  # speed when the coast began, m/s
        ("o_c", np.float64),  # the tracker's distance from the speed when it began, m/s
        ("a_c", np.float64),  # the trusted acceleration when it began, m/s^2
        ("on_line", np.bool_),  # every rolling wheel on v_c + a_c t so far
        ("C_lo", np.float64),  # permanent widening of the bounds below D, m
        ("C_hi", np.float64),  # ... and above D, m
        ("lo", np.float64),  # lower distance bound, m
        ("hi", np.float64),  # upper distance bound, m
        ("W", np.int64),  # number of axles used
        ("h", np.int64),  # samples the braking witness has held (Step 2 rule 2)
        ("h_c", np.int64),  # samples every driven axle was slower (common mode)
        ("rolls", np.bool_),  # the train rolls (rule 2's majority, or one axle with P_pred)
        ("rest", np.bool_),  # the train is at rest (rule 2: three or more axles)
        ("D_z", np.float64),  # the distance when it came to rest, m
    ]
)

#: One axle's state: its observer (Step 1) and its test (Step 2).
AXLE_DTYPE = np.dtype(
    [
        ("q", np.float64),  # pulse distance c/P, m
        ("q_gate", np.float64),  # q / speed_gate_pulse_s, m/s (set by filter_init)
        ("q_drift", np.float64),  # q / drift_time_s, m/s (set by filter_init)
        ("unpowered", np.bool_),
        ("braked", np.bool_),  # its wheels are braked (may creep back under braking)
        ("K0", np.float64),  # steady observer gain (d, v, a, j)
        ("K1", np.float64),
        ("K2", np.float64),
        ("K3", np.float64),
        ("x0", np.float64),  # observer state: distance, m
        ("x1", np.float64),  # speed, m/s
        ("x2", np.float64),  # acceleration, m/s^2
        ("x3", np.float64),  # jerk, m/s^3
        ("d", np.float64),  # Step 1's outputs at this sample: distance, m
        ("v", np.float64),  # speed, m/s
        ("a", np.float64),  # acceleration, m/s^2
        ("d_prev", np.float64),  # observer distance at the previous sample, m
        ("z", np.float64),  # observer distance when the train came to rest, m
        ("s", np.float64),  # circumference scale against the train
        ("asum", np.float64),  # adaptive scale: axle distance summed, m
        ("bsum", np.float64),  # adaptive scale: train distance summed, m
        ("m", np.float64),  # drift mean of the speed error, m/s
        ("agree", np.int64),  # samples of agreement, capped at readmit_n
        ("u", np.float64),  # speed scaled to the train, m/s
        ("g", np.float64),  # acceleration scaled to the train, m/s^2
        ("e", np.float64),  # speed error against the prediction, m/s
        ("gate", np.float64),  # speed gate, m/s
        ("state", np.int8),  # ADHERED, SLIP or SLIDE
        ("dead", np.bool_),  # streaming rule 0: no pulse while most others ran 10 m
        ("anomalous", np.bool_),
        ("candidate", np.bool_),
        ("used", np.bool_),
        # a speed channel (slipslide.io.speeds): its observer measures speed, with the
        # gain by the number of empty samples before a message (row ``missed``)
        ("speed", np.bool_),
        ("missed", np.int64),
        ("n_gains", np.int64),
        ("G", np.float64, (SPEED_GAIN_ROWS, 3)),
    ]
)


#: what :func:`median_wheel` takes of each axle
SPEED, ACCEL, MOVED = 0, 1, 2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def wheel_value(r: Any, what: int) -> float:
    """An axle's speed ``u``, acceleration ``a / s`` or distance since the train came to
    rest ``(d - z) / s`` (Step 2 rule 2, at rest)."""
    if what == SPEED:
        return r.u
    if what == ACCEL:
        return r.a / r.s
    return (r.d - r.z) / r.s


@njit(cache=True, nogil=True, error_model="numpy")
def median_wheel(ax: Any, what: int) -> float:
    """Step 2 rule 2's lower median over every axle of :func:`wheel_value`: the
    ``ceil(n / 2)``-th smallest, the median of an odd count, the lower of the middle two
    of an even one (half of the wheels have moved at least that far, or turn at least
    that fast). By rank, without a sort's array: a handful of axles, every sample."""
    n = ax.shape[0]
    k = (n - 1) // 2
    for i in range(n):
        x = wheel_value(ax[i], what)
        rank = 0
        for j in range(n):
            y = wheel_value(ax[j], what)
            if y < x or (y == x and j < i):
                rank += 1
        if rank == k:
            return x
    return wheel_value(ax[0], what)  # (not reached: some value has rank k)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def clamp(x: float, lo: float, hi: float) -> float:
    """``min(max(x, lo), hi)``."""
    return min(max(x, lo), hi)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def stands(u: float, tr: Any, p: Any) -> bool:
    """Step 2 rule 2: a wheel at ``u`` stands while the train rolls (``tr.rolls``, the
    majority): locked, or its sensor dead; never a reference (rule 2b's ``R`` leaves it
    out)."""
    return u < p.standing_speed and tr.rolls


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def observe_axle(ax: Any, i: int, y: float, T: float) -> None:
    """Step 1 for axle ``i``: the observer step of ALGORITHM.md section 3
    (:func:`slipslide.engine.observer.observer_step`) on the axle's record."""
    r = ax[i]
    if r.speed:  # y is the speed (m/s), NaN when the channel had no message
        g = min(r.missed, r.n_gains - 1)
        r.x0, r.x1, r.x2, r.x3 = speed_observer_step(
            r.x0, r.x1, r.x2, r.x3, y, r.G[g, 0], r.G[g, 1], r.G[g, 2], T
        )
        r.missed = r.missed + 1 if y != y else 0
        return
    r.x0, r.x1, r.x2, r.x3 = observer_step(r.x0, r.x1, r.x2, r.x3, y, r.K0, r.K1, r.K2, r.K3, T)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def first_message(y: NDArray[np.float64], i: int, reverse: bool) -> float:
    """A speed channel's first speed in ``y[i]`` (the last when ``reverse``); 0 if none."""
    m = y.shape[1]
    for j in range(m):
        k = m - 1 - j if reverse else j
        if y[i, k] == y[i, k]:
            return y[i, k]
    return 0.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def start_axle(
    ax: Any, i: int, x: float, start: NDArray[np.float64], y: NDArray, reverse: bool
) -> None:
    """Step 1's ``x(0)`` for axle ``i``: ``[x + start[i, 0], start[i, 1], start[i, 2], 0]``
    with ``x`` its first measured value; a speed channel from distance 0 at its first
    message's speed in ``y`` (no fitted start)."""
    r = ax[i]
    r.x0 = x + start[i, 0]
    r.x1 = start[i, 1]
    r.x2 = start[i, 2]
    r.x3 = 0.0
    if r.speed:
        r.x0 = 0.0
        r.x1 = first_message(y, i, reverse)
        r.x2 = 0.0
        r.missed = 0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def measured(
    ax: Any, y: NDArray, i: int, k: int, reverse: bool, last: NDArray[np.float64]
) -> float:
    """Axle ``i``'s measurement at sample ``k`` of ``y`` (n, m) as its pass sees it: forwards
    ``y[i, k]``; backwards in time the train runs forwards, so a counter's distance is
    counted from the end, ``last[i] - y[i, k]`` (a speed channel's speed is as measured)."""
    if reverse and not ax[i].speed:
        return last[i] - y[i, k]
    return y[i, k]


@njit(cache=True, nogil=True, error_model="numpy")
def observe_sample(
    ax: Any,
    y: NDArray,
    k: int,
    reverse: bool,
    last: NDArray[np.float64],
    begin: bool,
    start: NDArray[np.float64],
    T: float,
    to: Any,
) -> None:
    """Step 1 for every axle at sample ``k`` (:func:`start_axle` when ``begin``):
    the observers' distance, speed and acceleration in the records ``to``'s ``d, v, a``
    (the filter's records, or ``ax`` itself: records, unlike arrays of numbers, hold
    them without counting references at every sample)."""
    for i in range(ax.shape[0]):
        x = measured(ax, y, i, k, reverse, last)
        if begin:
            start_axle(ax, i, x, start, y, reverse)
        else:
            observe_axle(ax, i, x, T)
        r = ax[i]
        o = to[i]
        o.d = r.x0
        o.v = r.x1
        o.a = r.x2


@njit(cache=True, nogil=True, error_model="numpy")
def observe_chunk(
    y: NDArray[np.float64],
    ax: Any,
    T: float,
    first: bool,
    start: NDArray[np.float64],
    dva: NDArray,
) -> None:
    """Step 1 over the samples of ``y`` (n, m) (a speed channel: speeds, NaN where it had
    no message) -> ``dva`` (3, n, m): the observers' distances, speeds, accelerations.
    The observers start (:func:`start_axle`: the fitted moving start of
    :mod:`slipslide.observer.start`, zeros at rest) when ``first``, else continue from
    their state in ``ax``: a log read in chunks gives the whole log's outputs."""
    n, m = y.shape
    none = np.empty(0)
    for k in range(m):
        observe_sample(ax, y, k, False, none, first and k == 0, start, T, ax)
        for i in range(n):
            r = ax[i]
            dva[0, i, k] = r.d
            dva[1, i, k] = r.v
            dva[2, i, k] = r.a


@njit(cache=True, nogil=True, error_model="numpy")
def observe_pass(
    y: NDArray,
    start: NDArray[np.float64],
    ax: Any,
    T: float,
    dva: NDArray,
    lo: int,
    hi: int,
) -> None:
    """Step 1 forwards over samples ``[lo, hi)`` of ``y`` (n, N) -> ``dva`` (3, n, N) at
    their indices: the observers' distances, speeds, accelerations, from ``start`` at
    sample 0, else continued from their records ``ax``. The steps :func:`causal_pass`
    takes on its way, so :func:`observed_pass` given ``dva`` is that pass bit for bit:
    the batch runs the forward observers once for its forward passes and the assembly."""
    n = y.shape[0]
    none = np.empty(0)
    for k in range(lo, hi):
        observe_sample(ax, y, k, False, none, k == 0, start, T, ax)
        for i in range(n):
            r = ax[i]
            dva[0, i, k] = r.d
            dva[1, i, k] = r.v
            dva[2, i, k] = r.a


@njit(cache=True, nogil=True, error_model="numpy")
def restart_from(
    train: Any, ax: Any, p: Any, start: NDArray[np.float64], f: float, out: NDArray
) -> None:
    """A streamed first row again from a given start (:func:`start_axle`'s): the
    axles' observers at ``x(0) + start``, Step 2's initial state from them, ``out``
    (``D, V, A, lo, hi``) rewritten. Called right after :func:`stream_row` took row 0."""
    for i in range(ax.shape[0]):
        r = ax[i]
        r.x0 += start[i, 0]
        r.x1 = start[i, 1]
        r.x2 = start[i, 2]
        r.d = r.x0
        r.v = r.x1
    tr = train[0]
    filter_init(tr, ax, p, f)
    out[0] = tr.D
    out[1] = tr.V
    out[2] = tr.A
    out[3] = tr.lo
    out[4] = tr.hi


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def choose_used(ax: Any) -> int:
    """Step 2, rule 3: the unpowered candidates if any, else the powered ones; returns ``W``."""
    n = ax.shape[0]
    any_free = False
    for i in range(n):
        if ax[i].candidate and ax[i].unpowered:
            any_free = True
    W = 0
    for i in range(n):
        use = ax[i].candidate and ax[i].unpowered == any_free
        ax[i].used = use
        if use:
            W += 1
    return W


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def coast_width(t: float, v: float, o: float, p: Any) -> float:
    """``(speed_uncertainty + speed_gate_ratio v + o) t + a_unc t^2 / 2``, m."""
    return (p.speed_uncertainty + p.speed_gate_ratio * v + o) * t + p.a_unc * t * t / 2.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def set_bounds(tr: Any, p: Any) -> None:
    """Step 2, rule 7: ``lo``/``hi`` around ``D``."""
    base = p.bound_pulses * p.q_max + p.circumference_tolerance * tr.D
    open_part = coast_width(tr.coast, tr.v_c, tr.o_c, p) if tr.coast > 0.0 else 0.0
    tr.hi = tr.D + base + tr.C_hi + open_part
    tr.lo = tr.D - base - tr.C_lo - open_part


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def creep_widths(
    p: Any, dD: float, A: float, driven: bool, braked_share: float
) -> tuple[float, float]:
    """Step 2 rule 5, Step 3 rule 7: what a trusted sample's step ``dD`` adds to ``C_lo``
    and ``C_hi`` for a creep below the gates, seen by nothing: pulling, driven axles
    alone over-read (``driven``: no free-rolling axle used); braking (``A``), they may
    also slide, and a braked free-rolling wheel creeps back: both under-read, the
    free-rolling ones by the braked share ``Wb / W`` of the used axles."""
    lo = p.creep_ratio * abs(dD) if driven else 0.0
    hi = 0.0
    if A < -1e-9:  # braking: not a rounding of a standstill's 0
        ratio = p.creep_ratio if driven else p.brake_creep_ratio * braked_share
        hi = ratio * abs(dD)
    return lo, hi


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def accel_prediction(p: Any, f: float, b: float) -> float:
    """The accelerometer's acceleration less the bias ``b``, within the vehicle's limits
    widened by ``grade_accel`` (on a grade the train passes the traction's and brakes'
    limits, and the accelerometer knows it)."""
    return clamp(f - b, -p.d_max - p.grade_accel, p.a_max + p.grade_accel)


@njit(cache=True, nogil=True, error_model="numpy")
def filter_init(tr: Any, ax: Any, p: Any, f: float) -> None:
    """Step 2 at ``k = 0`` from the observers' outputs in ``ax`` (``d``, ``v``): every axle
    a candidate but a dead one, ``V`` the used-set mean (``tr`` the train's record)."""
    n = ax.shape[0]
    for i in range(n):
        r = ax[i]
        r.m = 0.0
        # (a dead axle, streaming rule 0's restart: standing, never a candidate)
        r.agree = 0 if r.dead else p.readmit_n
        r.state = SLIDE if r.dead else ADHERED
        r.anomalous = r.dead
        r.candidate = not r.dead
        r.asum = 0.0
        r.bsum = 0.0
        r.d_prev = r.d
        r.z = r.d
        r.q_gate = r.q / p.speed_gate_pulse_s
        r.q_drift = r.q / p.drift_time_s
        r.u = r.v / r.s
        r.g = 0.0
        r.e = 0.0
        r.gate = 0.0
    W = choose_used(ax)
    total = 0.0
    for i in range(n):
        if ax[i].used:
            total += ax[i].u
    tr.W = W
    tr.V = total / W
    tr.P = tr.V
    tr.Ap = 0.0
    tr.A = 0.0
    tr.D = 0.0
    tr.b = f if p.has_accel else 0.0
    tr.n_bias = 1
    tr.coast = 0.0
    tr.v_c = 0.0
    tr.o_c = 0.0
    tr.a_c = 0.0
    tr.on_line = False
    tr.C_lo = 0.0
    tr.C_hi = 0.0
    tr.h = 0
    tr.h_c = 0
    tr.rolls = False
    tr.rest = False
    tr.D_z = 0.0
    set_bounds(tr, p)


@njit(cache=True, nogil=True, error_model="numpy")
def restart_dead(tr: Any, ax: Any, p: Any, f: float, D: float) -> None:
    """Streaming rule 0 at the start (docs/fusion.md, Streaming): after a row at which an
    axle that never counted was judged dead (``ax.dead`` set), Step 2 again as at
    ``k = 0`` from the observers' outputs in ``ax``, every scale 1 first, the train at
    ``D`` (the others' median count) and its bounds keeping what they allowed (``p`` the
    parameters of the axles not dead)."""
    lo = tr.lo
    hi = tr.hi
    for i in range(ax.shape[0]):
        ax[i].s = 1.0
    filter_init(tr, ax, p, f)
    tr.D = D
    set_bounds(tr, p)
    tr.C_lo = max(0.0, tr.lo - lo)
    tr.C_hi = max(0.0, hi - tr.hi)
    set_bounds(tr, p)


#: Step 2 rule 2's free-rolling common mode: how far below its gate, in gates, a
#: free-rolling wheel may be and still have drifted there with the prediction
FREE_DEPTH_GATES = 2.0


@njit(cache=True, nogil=True, error_model="numpy")
def test_axles(tr: Any, ax: Any, p: Any, P_pred: float, A_pred: float) -> float:
    """Step 2, rule 2: each axle's speed against the tracker's prediction (after the
    common-mode check), its drift mean, its acceleration limits, its state.

    Returns the prediction in force (the common-mode check may move it).
    """
    n = ax.shape[0]
    # majorities: the train rolls when at least half of its axles roll, and stands still
    # when more than half stand (one chattering sensor is one wheel that rolls, not a
    # train whose other wheels are locked or dead). Stands: the train stands still and
    # the prediction is slow (no train slides on locked wheels below low_speed for
    # long): the train stands (a zero-speed update)
    n_stand = 0
    n_roll = 0
    for i in range(n):
        r = ax[i]
        r.u = r.v / r.s
        if r.u < p.standing_speed:
            n_stand += 1
        if r.u > p.rolling_speed:
            n_roll += 1
    # (or some axle rolls with the prediction: wheels that lock under braking while the
    # train runs on are not a standing train)
    tr.rolls = 2 * n_roll >= n or (n_roll > 0 and P_pred > p.rolling_speed)
    still = P_pred < p.low_speed and 2 * n_stand > n  # the train stands
    if n >= 3:  # at rest (one or two axles: no majority tells a wheel from the train)
        if tr.rest:  # until half of the axles have turned (an observer rings as it stops)
            n_turned = 0
            for i in range(n):
                if abs(ax[i].d - ax[i].z) > p.turn_m + ax[i].q:
                    n_turned += 1
            tr.rest = 2 * n_turned < n
        elif still:  # the train came to rest: its distance and each axle's then
            tr.rest = True
            tr.D_z = tr.D
            for i in range(n):
                ax[i].z = ax[i].d_prev
    if still:
        P_pred = 0.0
        tr.Ap = 0.0
    if tr.rest:  # the train moves as its median wheel (one that turns alone is not it)
        P_pred = max(median_wheel(ax, SPEED), 0.0)
    gate = p.speed_gate + p.speed_gate_ratio * P_pred
    widen = p.low_speed_gate * max(0.0, 1.0 - P_pred / p.low_speed)
    for i in range(n):
        r = ax[i]
        r.g = r.a / r.s
        r.e = r.u - P_pred
        r.gate = gate + r.q_gate
        r.gate += widen
    if n >= 2 and (p.has_free or not p.has_accel or p.causal):
        # common mode: every axle off the same way, together, within the vehicle's limits
        pos = 0
        neg = 0
        min_u = np.inf
        max_u = -np.inf
        min_gate = np.inf
        min_e = np.inf
        max_e = -np.inf
        sum_u = 0.0
        sum_g = 0.0
        max_g = -np.inf
        n_free_all = 0
        sum_free_all = 0.0
        within = True
        # the free-rolling axles alone (with an accelerometer and >= 2 of them)
        f_neg = 0
        f_max_e = -np.inf
        f_min_u = np.inf
        f_max_u = -np.inf
        f_min_gate = np.inf
        f_max_g = -np.inf
        f_sum_g = 0.0
        f_within = True
        for i in range(n):
            r = ax[i]
            if r.unpowered:
                n_free_all += 1
                sum_free_all += r.u
                if r.e < -r.gate:
                    f_neg += 1
                f_max_e = max(f_max_e, r.e)
                f_min_u = min(f_min_u, r.u)
                f_max_u = max(f_max_u, r.u)
                f_min_gate = min(f_min_gate, r.gate)
                f_max_g = max(f_max_g, p.time_sign * r.g)
                f_sum_g += r.g
                if r.g < -p.d_max or r.g > p.a_max or r.e < -FREE_DEPTH_GATES * r.gate:
                    f_within = False
            if r.e > r.gate:
                pos += 1
            elif r.e < -r.gate:
                neg += 1
            min_u = min(min_u, r.u)
            max_u = max(max_u, r.u)
            min_e = min(min_e, r.e)
            max_e = max(max_e, r.e)
            min_gate = min(min_gate, r.gate)
            sum_u += r.u
            sum_g += r.g
            max_g = max(max_g, p.time_sign * r.g)
            if r.g < -p.d_max or r.g > p.a_max:
                within = False
        same_side = (pos > 0 and min_e > 0.0) or (neg > 0 and max_e < 0.0)
        if p.has_accel:
            # with an accelerometer: every axle faster, free-rolling ones too (a free
            # wheel cannot spin faster than the train, so the prediction is low), or
            # every axle slower while the prediction does not brake and no wheel gains
            # on it (a free wheel slides only under braking, and a sliding one recovers
            # towards the train: the prediction is high, a grade the bias lags).
            # Forward-time accelerations (the backward pass runs time the other way).
            # Driven axles only (the causal filter alone): the slower case alone (every
            # driven wheel faster may be every one slipping)
            ahead = p.time_sign * A_pred
            slower = neg > 0 and max_e < 0.0 and ahead >= 0.0 and max_g <= ahead
            if not p.has_free:  # driven only: every wheel slower for readmit_s on end (as
                # two driven wheels spin down from one slip, their observers lag below)
                tr.h_c = tr.h_c + 1 if max_e < 0.0 else 0
                slower = slower and tr.h_c >= p.readmit_n
            same_side = slower or (p.has_free and pos > 0 and min_e > 0.0)
        if same_side and max_u - min_u <= min_gate and within:
            P_pred = sum_u / n
            tr.Ap = sum_g / n
            if p.has_accel and p.has_free:  # the free-rolling wheels' mean: driven ones creep
                P_pred = sum_free_all / n_free_all
            for i in range(n):
                r = ax[i]
                r.e = r.u - P_pred
        elif p.has_accel and n_free_all >= 2:
            # every free-rolling axle slower, whatever the driven ones do (they may slip):
            # as above, a free wheel slides only under braking; drifted past its gate by
            # a grade the bias lags, not dropped through it (a sensor or a bogie that
            # stops), none standing, within the vehicle's limits
            ahead = p.time_sign * A_pred
            if (
                f_neg > 0
                and f_max_e < 0.0
                and ahead >= 0.0
                and f_max_g <= ahead
                and f_max_u - f_min_u <= f_min_gate
                and f_within
                and not stands(f_min_u, tr, p)
            ):
                P_pred = sum_free_all / n_free_all
                tr.Ap = f_sum_g / n_free_all
                for i in range(n):
                    r = ax[i]
                    r.e = r.u - P_pred
    if p.has_accel or p.has_free:  # not without an accelerometer on driven axles only
        P_pred = braking_witness(tr, ax, p, P_pred, A_pred)
    n_used = 0
    sum_used = 0.0
    n_free = 0
    sum_free = 0.0
    for i in range(n):
        if ax[i].used:
            n_used += 1
            sum_used += ax[i].u
            if ax[i].unpowered:
                n_free += 1
                sum_free += ax[i].u
    drift_gate = p.drift_gate + p.drift_gate_ratio * P_pred
    for i in range(n):
        r = ax[i]
        fast = abs(r.e) > r.gate
        # a wheel that stands while the train rolls is locked or its sensor dead
        standing = r.dead or stands(r.u, tr, p)  # (dead: streaming rule 0)
        # cross error against the other axles used at k-1 that may judge this one: a
        # driven axle never judges a free-rolling one
        if r.unpowered:
            others = n_free - 1 if r.used else n_free
            total = sum_free - r.u if r.used else sum_free
        else:
            others = n_used - 1 if r.used else n_used
            total = sum_used - r.u if r.used else sum_used
        c = 0.0
        if tr.rest:
            c = 0.0  # the train stands: no drift to judge (turning is its test, below)
        elif others > 0:
            c = r.u - total / others
        elif not r.used:
            c = r.e  # nothing trusted to compare with: the prediction
        if not fast:  # the drift mean sees slow drifts only, not a fast excursion's tail
            r.m = r.m + p.alpha_drift * (clamp(c, -r.gate, r.gate) - r.m)
        dgate = drift_gate + r.q_drift
        drift = abs(r.m) > dgate
        limit = r.g > p.a_max + p.accel_margin or r.g < -(p.d_max + p.accel_margin)
        # a wheel that turns on while the train stands slips or its sensor chatters
        turning = tr.rest and abs(r.d - r.z) > 2.0 * (p.turn_m + r.q)
        r.anomalous = fast or drift or limit or standing or turning
        if r.anomalous:
            r.agree = 0
            w = r.e if fast else (r.m if drift else r.g)
            if standing or turning:
                w = -1.0 if standing else 1.0
            r.state = SLIP if w > 0.0 else SLIDE
        else:
            r.agree = min(r.agree + 1, p.readmit_n)
            r.state = ADHERED
        r.candidate = (not r.anomalous) and r.agree >= p.readmit_n
    if tr.rest:  # at rest a wheel off the median wheel's distance is not the train's
        median = median_wheel(ax, MOVED)
        for i in range(n):
            if abs(wheel_value(ax[i], MOVED) - median) > ax[i].q + p.q_max:
                ax[i].candidate = False
    return P_pred


@njit(cache=True, nogil=True, error_model="numpy")
def braking_witness(tr: Any, ax: Any, p: Any, P_pred: float, A_pred: float) -> float:
    """Step 2 rule 2, the braking witness (but not without an accelerometer on driven
    axles only): while the train brakes, every driven wheel outrunning the free-rolling
    reference (or a coast) by more than a gate for ``readmit_s`` (``tr.h``), then
    together and none spinning up, says the reference slides or the coast is low (no
    wheel turns faster than a braking train); the prediction moves to the slowest driven
    wheel. Returns the prediction in force."""
    n = ax.shape[0]
    reference = tr.W == 0  # a coast (U(k-1) empty), or U(k-1) holds a free-rolling axle
    n_powered = 0
    held = True
    min_u = np.inf
    max_u = -np.inf
    min_gate = np.inf
    sum_g = 0.0
    steady = True
    for i in range(n):
        r = ax[i]
        if r.used and r.unpowered:
            reference = True
        if r.unpowered:
            continue
        n_powered += 1
        if not r.e > r.gate:
            held = False
        if not (p.time_sign * r.g <= 0.0 and -p.d_max <= r.g <= p.a_max):
            steady = False
        min_u = min(min_u, r.u)
        max_u = max(max_u, r.u)
        min_gate = min(min_gate, r.gate)
        sum_g += r.g
    braking = p.time_sign * A_pred < -p.braking_accel
    if reference and braking and n_powered > 0 and held:
        tr.h += 1
    else:
        tr.h = 0
    if tr.h < p.readmit_n or not steady or max_u - min_u > min_gate:
        return P_pred
    tr.h = 0
    P_pred = min_u
    tr.Ap = sum_g / n_powered
    for i in range(n):
        r = ax[i]
        r.e = r.u - P_pred
        if not r.unpowered:
            r.m = 0.0
            r.agree = p.readmit_n - 1
    return P_pred


@njit(cache=True, nogil=True, error_model="numpy")
def relock(tr: Any, ax: Any, p: Any) -> bool:
    """Step 2, rule 2b: end a long coast on the axles that move as a train can: when every
    rolling wheel is slower than the prediction, the fastest and those near it; faster, the
    slowest; otherwise the one nearest the prediction; with an accelerometer, within its
    allowance of the prediction (the causal filter: or wherever every rolling wheel has
    kept to the coast's line, ``tr.on_line``). Returns whether it relocked (the
    prediction is then ``tr.P``)."""
    n = ax.shape[0]
    P_pred = ax[0].u - ax[0].e
    min_e = np.inf
    max_e = -np.inf
    best = -1
    rolling = 0  # the axles of R
    for i in range(n):
        r = ax[i]
        if r.dead or stands(r.u, tr, p):
            continue  # standing while the train rolls: never a reference
        rolling += 1
        min_e = min(min_e, r.e)
        max_e = max(max_e, r.e)
        if best < 0 or abs(r.e) < abs(ax[best].e):
            best = i
    # the first within 1e-9 m/s of the smallest |e|: a tie (two axles, the common-mode
    # prediction at their mean) is not decided by the last bit
    if best >= 0:
        smallest = abs(ax[best].e)
        for i in range(n):
            r = ax[i]
            if r.dead or stands(r.u, tr, p):
                continue
            if abs(r.e) <= smallest + 1e-9:
                best = i
                break
    # (one way out, not a return at each refusal: each return of an inlined step costs
    # the pass reference counting at every sample)
    locked = best >= 0
    V = ax[best].u if locked else 0.0
    for i in range(n):
        r = ax[i]
        if r.dead or stands(r.u, tr, p):
            continue
        if min_e > 0.0:
            V = min(V, r.u)
        elif max_e < 0.0:
            V = max(V, r.u)
    # with an accelerometer the coast is known to within its uncertainty: the wheels must
    # agree with it too (every wheel may slide together under braking); after max_coast_s
    # within what a grade its bias has not learnt explains, after runaway_coast_s whatever
    # it predicts (a coast must never run away)
    banded = False  # in the grade bound's band: past max_coast_s, before runaway_coast_s
    if p.has_accel:
        if tr.coast < p.max_coast_s:
            allow = p.speed_gate + p.a_unc * tr.coast
        elif tr.coast < max(p.max_coast_s, p.runaway_coast_s):
            allow = p.speed_gate + tr.o_c + p.grade_accel * tr.coast
            banded = True
        else:
            allow = np.inf
        # (the causal filter: not where every rolling wheel has kept to the line the
        # train was on when the coast began, which the prediction left)
        if abs(V - P_pred) > allow and not (p.causal and tr.on_line):
            locked = False
    group = 0
    for i in range(n):
        r = ax[i]
        if not r.dead and abs(r.u - V) <= r.gate:  # (dead: streaming rule 0)
            if r.g < -p.d_max or r.g > p.a_max:
                locked = False  # the group is not moving as a train can (yet)
            group += 1
    # in the band, half the rolling wheels at least: a grade leaves the wheels agreeing,
    # sliding ones scatter
    locked = locked and group > 0 and not (banded and 2 * group < rolling)
    if locked:
        tr.P = V
        for i in range(n):
            r = ax[i]
            r.e = r.u - V
            if not r.dead and abs(r.e) <= r.gate:
                r.anomalous = False
                r.state = ADHERED
                r.agree = p.readmit_n
                r.m = 0.0
                r.candidate = True
    return locked


@njit(cache=True, nogil=True, error_model="numpy")
def rest_motion(tr: Any, ax: Any) -> float:
    """Step 2, rules 5 and 6 at rest: the train moves as its median axle since it came to
    rest (one wheel that turns while the others stand is not the train); sets ``tr.V`` to
    the median speed and returns ``dD``."""
    tr.V = max(median_wheel(ax, SPEED), 0.0)
    tr.P = tr.V
    return tr.D_z + median_wheel(ax, MOVED) - tr.D


@njit(cache=True, nogil=True, error_model="numpy")
def trusted_step(tr: Any, ax: Any, p: Any, f: float, A_pred: float, P_pred: float) -> float:
    """Step 2, rule 5: the train from the used axles; bias and scales learnt; returns ``dD``."""
    if tr.coast > 0.0:
        w = coast_width(tr.coast, tr.v_c, tr.o_c, p)
        tr.C_lo += w
        tr.C_hi += w
        tr.coast = 0.0
    dD = 0.0
    V = 0.0
    A = 0.0
    for i in range(ax.shape[0]):
        r = ax[i]
        if r.used:
            dD += (r.d - r.d_prev) / r.s
            V += r.u
            A += r.g
    dD /= tr.W
    tr.V = max(V / tr.W, 0.0)  # counters count up: a stopping wheel's observer rings below 0
    tr.A = A / tr.W
    if tr.rest:
        dD = rest_motion(tr, ax)
    if p.has_accel:
        # a running mean until bias_time_s of trusted samples, then the exponential mean
        tr.n_bias += 1
        alpha = max(p.alpha_bias, 1.0 / tr.n_bias)
        tr.b = tr.b + alpha * (f - tr.A - tr.b)
        # and the tracker's lag, where no slip or slide explains it (the wheels slower
        # than a prediction that accelerates in forward time, faster than one that brakes)
        lag = tr.V - P_pred
        if p.bias_track > 0.0 and lag * p.time_sign * A_pred <= 0.0:
            tr.b -= p.alpha_bias * p.bias_track * lag
    # the tracker follows the preferred (free-rolling) axles; driven axles standing in
    # for them pull it only weakly
    free_used = False
    n_braked = 0
    for i in range(ax.shape[0]):
        if ax[i].used:
            free_used = free_used or ax[i].unpowered
            n_braked += ax[i].braked
    lo, hi = creep_widths(p, dD, tr.A, not free_used, n_braked / tr.W)
    tr.C_lo += lo
    tr.C_hi += hi
    reference = free_used or not p.has_free
    gain = p.beta1 if reference else p.beta1 * p.standin_ratio
    if p.has_accel:
        gain *= p.accel_track_ratio  # the accelerometer predicts well: follow the axles slowly
    tr.P = tr.V if tr.rest else P_pred + gain * (tr.V - P_pred)
    if p.adaptive and dD > MOVED_M and not tr.rest:  # (at rest the train stands)
        for i in range(ax.shape[0]):
            r = ax[i]
            if r.candidate:
                r.asum += r.d - r.d_prev
                r.bsum += dD
                r.s = clamp(
                    (p.scale_prior_m + r.asum) / (p.scale_prior_m + r.bsum),
                    1.0 - p.max_scale_deviation,
                    1.0 + p.max_scale_deviation,
                )
    return dD


@njit(cache=True, nogil=True, error_model="numpy")
def coast_step(tr: Any, ax: Any, p: Any, A_pred: float, P_pred: float) -> float:
    """Step 2, rule 6: no axle trusted; coast on the prediction, kept on the right side of
    the wheels (every wheel faster: not above the slowest; every wheel slower: not below
    the fastest), the bounds widened towards wheels that agree with each other, and the
    upper one towards a wheel faster than a braking coast; ``tr.on_line`` kept while every
    rolling wheel stays within its gate of the speed and acceleration the train had when
    the coast began (rule 2b); returns ``dD``."""
    if tr.coast == 0.0:
        tr.v_c = tr.V
        tr.o_c = abs(tr.P - tr.V)
        tr.a_c = tr.A
        tr.on_line = True
    # every rolling wheel still on the speed and acceleration the train had then? (read
    # by the causal filter's relock alone)
    if p.causal:
        line = tr.v_c + tr.a_c * (tr.coast + p.T)
        for i in range(ax.shape[0]):
            r = ax[i]
            if not (r.dead or stands(r.u, tr, p)) and abs(r.u - line) > r.gate:
                tr.on_line = False
    min_e = np.inf
    max_e = -np.inf
    min_u = np.inf
    max_u = -np.inf
    min_gate = np.inf
    for i in range(ax.shape[0]):
        r = ax[i]
        min_e = min(min_e, r.e)
        max_e = max(max_e, r.e)
        min_u = min(min_u, r.u)
        max_u = max(max_u, r.u)
        min_gate = min(min_gate, r.gate)
    V = P_pred
    if min_e > 0.0:
        V = min(V, min_u)
    if max_e < 0.0:
        V = max(V, max_u)
    hi = 0.0  # the upper side's growth at this sample
    if max_u - min_u <= min_gate:
        # the wheels agree with each other: they may be right and the prediction wrong
        # (a grade its bias has not learnt); the bounds keep their side open
        if min_e > 0.0:
            hi = p.T * (min_u - V)
        elif max_e < 0.0:
            tr.C_lo += p.T * (V - max_u)
    if A_pred < -1e-9 and max_u > V:
        # a wheel faster than a braking coast: no driven wheel slips and no braked one
        # outruns the train under braking, so the coast may be too slow (the distance
        # stays: that wheel may be a sensor's glitch)
        hi = max(hi, p.T * (max_u - V))
    tr.C_hi += hi
    dD = p.T * (tr.V + V) / 2.0
    tr.A = A_pred
    tr.V = V
    if tr.rest:
        dD = rest_motion(tr, ax)
    tr.P = tr.V
    tr.coast += p.T
    return dD


@njit(cache=True, nogil=True, error_model="numpy")
def filter_step(tr: Any, ax: Any, p: Any, f: float) -> None:
    """Step 2 for one sample ``k >= 1``: ``ax``'s ``d, v, a`` the axles' observer outputs
    at ``k``, ``tr`` the train's record (a record, unlike an array, is passed without
    counting references)."""
    # 1. prediction
    if p.has_accel:
        A_pred = accel_prediction(p, f, tr.b)
    else:
        # the used axles' acceleration, followed no faster than the jerk limit
        # (held while driven axles only stand in for the free-rolling ones)
        n_used = 0
        g_used = 0.0
        reference = not p.has_free
        for i in range(ax.shape[0]):
            if ax[i].used:
                n_used += 1
                g_used += ax[i].a / ax[i].s
                if ax[i].unpowered:
                    reference = True
        target = g_used / n_used if n_used > 0 and reference else tr.Ap
        if tr.rest:  # at rest (rule 2): the median wheel's acceleration
            target = median_wheel(ax, ACCEL)
        step = p.jerk_limit * p.T
        tr.Ap = tr.Ap + clamp(target - tr.Ap, -step, step)
        A_pred = clamp(tr.Ap, -p.d_max, p.a_max)
    P_pred = max(tr.P + p.T * A_pred, 0.0)
    # 2. per-axle test (the common-mode check may move the prediction)
    P_pred = test_axles(tr, ax, p, P_pred, A_pred)
    # 2b. relock: a coast that has lasted relock_s ends on axles that agree with each
    # other and move as a train can (every wheel faster: the slowest; slower: the fastest)
    if tr.W == 0 and tr.coast >= p.relock_s and relock(tr, ax, p):
        P_pred = tr.P
    # 4. leak allowance: a used axle found anomalous may already have pulled D
    for i in range(ax.shape[0]):
        r = ax[i]
        if r.used and r.anomalous:
            tr.C_lo += p.leak_s * r.gate
            tr.C_hi += p.leak_s * r.gate
    # 3. used set
    tr.W = choose_used(ax)
    # 5./6. trusted or coasting
    if tr.W > 0:
        dD = trusted_step(tr, ax, p, f, A_pred, P_pred)
    else:
        dD = coast_step(tr, ax, p, A_pred, P_pred)
    for i in range(ax.shape[0]):
        ax[i].d_prev = ax[i].d
    # 7. distance and bounds
    tr.D += dD
    set_bounds(tr, p)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def set_dead(dead: NDArray, k: int, ax: Any, p: Any) -> None:
    """Step 3 rule 0c at sample ``k``: each axle dead or not (``dead`` (n, m), bit 0), and
    the fusion has a free-rolling axle where one of the log's is not out (bit 1)."""
    free = False
    for i in range(ax.shape[0]):
        ax[i].dead = (dead[i, k] & 1) != 0
        free = free or (ax[i].unpowered and (dead[i, k] & 2) == 0)
    p.has_free = p.log_free and free


@njit(cache=True, nogil=True, error_model="numpy")
def pass_sample(
    j: int,
    k: int,
    reverse: bool,
    y: NDArray,
    f: NDArray,
    last: NDArray,
    first: bool,
    start: NDArray,
    obs: Any,
    tr: Any,
    ax: Any,
    p: Any,
) -> None:
    """The ``j``-th step of a pass, at sample ``k``: Step 1 (:func:`observe_sample`), then
    Step 2 (``filter_init`` at the first sample of a log, else :func:`filter_step`)."""
    fk = -f[k] if reverse else f[k]
    begin = first and j == 0
    observe_sample(obs, y, k, reverse, last, begin, start, p.T, ax)
    if begin:
        filter_init(tr, ax, p, fk)
    else:
        filter_step(tr, ax, p, fk)


@njit(cache=True, nogil=True, error_model="numpy")
def causal_pass(
    y: NDArray,
    f: NDArray,
    reverse: bool,
    last: NDArray,
    first: bool,
    start: NDArray,
    obs: Any,
    train: Any,
    ax: Any,
    p: Any,
    out: NDArray,
    bias: NDArray,
    state: NDArray,
    flags: NDArray,
    scale: NDArray,
    dead: NDArray,
) -> None:
    """Steps 1 and 2 over the samples of ``y`` (n, m), the axles' measurements, and ``f``
    (m), the accelerometer (:func:`pass_sample`; the observers in their own records
    ``obs``: sharing the filter's records ``ax`` makes the pass twice as slow).

    Outputs, each at its sample's index; one of no samples is not kept: ``out`` (5, m)
    ``D, V, A, lo, hi``; ``bias`` (m) the accelerometer bias; ``state`` (n, m) the axle
    states and ``flags`` (n, m) bit 0 anomalous, bit 1 candidate, bit 2 used; ``scale``
    (n, m) each axle's scale after the sample. (They are written here, not by a helper:
    a helper taking them makes the pass a third slower.)

    ``first``: the observers start from ``start`` at the pass's first sample and Step 2
    with ``filter_init``; else both continue from ``obs``, ``ax`` and ``train`` (a log
    read in chunks gives the whole log's outputs). ``reverse``: the backward pass, from
    the last sample to the first, the counters' distances from ``last``
    (:func:`measured`) and the accelerometer negated (each direction's step compiled
    with its direction a constant: tested inside the step, it makes the pass twice as
    slow).
    """
    n, m = y.shape
    tr = train[0]
    keep_out = out.shape[1] > 0
    keep_bias = bias.shape[0] > 0
    keep_state = state.shape[1] > 0
    keep_scale = scale.shape[1] > 0
    spans = dead.shape[1] > 0
    for j in range(m):
        k = m - 1 - j if reverse else j
        if spans:
            set_dead(dead, k, ax, p)
        if reverse:
            pass_sample(j, k, True, y, f, last, first, start, obs, tr, ax, p)
        else:
            pass_sample(j, k, False, y, f, last, first, start, obs, tr, ax, p)
        record_sample(k, tr, ax, out, bias, state, flags, keep_out, keep_bias, keep_state)
        if keep_scale:
            for i in range(n):
                scale[i, k] = ax[i].s


@njit(cache=True, nogil=True, error_model="numpy")
def record_sample(
    k: int, tr: Any, ax: Any, out: NDArray, bias: NDArray, state: NDArray, flags: NDArray,
    keep_out: bool, keep_bias: bool, keep_state: bool,
) -> None:  # fmt: skip
    """A pass's outputs at sample ``k`` (those it keeps): ``D, V, A, lo, hi``, the bias,
    each axle's state and flags (1 anomalous, 2 candidate, 4 used)."""
    if keep_out:
        out[0, k] = tr.D
        out[1, k] = tr.V
        out[2, k] = tr.A
        out[3, k] = tr.lo
        out[4, k] = tr.hi
    if keep_bias:
        bias[k] = tr.b
    if keep_state:
        for i in range(ax.shape[0]):
            r = ax[i]
            state[i, k] = r.state
            flags[i, k] = (
                (1 if r.anomalous else 0) | (2 if r.candidate else 0) | (4 if r.used else 0)
            )


@njit(cache=True, nogil=True, error_model="numpy")
def observed_pass(
    dva: NDArray,
    f: NDArray,
    lo: int,
    hi: int,
    train: Any,
    ax: Any,
    p: Any,
    out: NDArray,
    bias: NDArray,
    state: NDArray,
    flags: NDArray,
    dead: NDArray,
) -> None:
    """The forward :func:`causal_pass` of a whole log over its samples ``[lo, hi)``, with
    the observers' outputs given, ``dva`` (3, n, N) of :func:`observe_pass`: Step 2 alone,
    ``filter_init`` at sample 0, else continued from ``train`` and ``ax``, into the same
    outputs at the samples' indices (no scales' column: the batch keeps none)."""
    n = dva.shape[1]
    tr = train[0]
    keep_out = out.shape[1] > 0
    keep_bias = bias.shape[0] > 0
    keep_state = state.shape[1] > 0
    spans = dead.shape[1] > 0
    for k in range(lo, hi):
        if spans:
            set_dead(dead, k, ax, p)
        for i in range(n):
            r = ax[i]
            r.d = dva[0, i, k]
            r.v = dva[1, i, k]
            r.a = dva[2, i, k]
        if k == 0:
            filter_init(tr, ax, p, f[k])
        else:
            filter_step(tr, ax, p, f[k])
        record_sample(k, tr, ax, out, bias, state, flags, keep_out, keep_bias, keep_state)


@njit(cache=True, nogil=True, error_model="numpy")
def stream_step(
    y: NDArray,
    f: float,
    first: bool,
    tr: Any,
    ax: Any,
    p: Any,
) -> None:
    """Step 1 + Step 2 for one streamed sample (``y``: the axles' measured distances)."""
    n = ax.shape[0]
    for i in range(n):
        r = ax[i]
        if first:
            r.x0 = y[i]
            r.x1 = 0.0
            r.x2 = 0.0
            r.x3 = 0.0
        else:
            observe_axle(ax, i, y[i], p.T)
        r.d = r.x0
        r.v = r.x1
        r.a = r.x2
    if first:
        filter_init(tr, ax, p, f)
    else:
        filter_step(tr, ax, p, f)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def hermite(s: float, L: float, va: float, aa: float, vb: float, ab: float) -> float:
    """Cubic Hermite speed at ``s = tau / L`` through ``(va, aa)`` and ``(vb, ab)``."""
    s2 = s * s
    s3 = s2 * s
    return (
        (2 * s3 - 3 * s2 + 1) * va
        + (s3 - 2 * s2 + s) * L * aa
        + (-2 * s3 + 3 * s2) * vb
        + (s3 - s2) * L * ab
    )


@njit(cache=True, nogil=True, error_model="numpy")
def supported(flags_b: NDArray, flags_f: NDArray) -> None:
    """Step 3, rule 4: the backward pass only extends what the forward pass found. A run
    of samples the backward pass excludes an axle for is kept where it overlaps a run the
    forward pass excludes it for; elsewhere the backward pass is confused (it is leaving
    an event, its prediction astray) and the forward pass rules: the run's flags become
    "candidate, not anomalous" (its used bit kept). Both (n, N) in forward order;
    ``flags_b`` is changed in place."""
    n, N = flags_b.shape
    for i in range(n):
        k = 0
        while k < N:
            if (flags_b[i, k] & 2) != 0:
                k += 1
                continue
            a = k  # a run of backward exclusions: [a, k)
            overlap = False
            while k < N and (flags_b[i, k] & 2) == 0:
                overlap = overlap or (flags_f[i, k] & 2) == 0
                k += 1
            if not overlap:
                for j in range(a, k):
                    flags_b[i, j] = (flags_b[i, j] & 4) | 2


@njit(cache=True, nogil=True, error_model="numpy")
def smooth_assemble(
    y: NDArray,
    dva: NDArray,
    obs: Any,
    start: NDArray,
    f: NDArray,
    s: NDArray,
    p: Any,
    bias_f: NDArray,
    state_f: NDArray,
    flags_f: NDArray,
    state_b: NDArray,
    flags_b: NDArray,
    out: NDArray,
    state: NDArray,
    used: NDArray,
    z: NDArray,
    excluded: NDArray,
    brakes: NDArray,
) -> None:
    """Step 3, rules 4-8: exclusion from both passes, trusted samples, gap bridges, bounds,
    per-axle compensated distances. Per axle (n, N): ``y`` the measured distances, the
    passes' ``state_f``/``flags_f`` and ``state_b``/``flags_b`` (both in forward order),
    and the outputs ``state``, ``used``, ``z`` (compensated distances), ``excluded``;
    ``out`` (5, N) gets ``D, V, A, lo, hi``. Each output sample is written after its
    passes' samples are read: ``state``, ``used`` and ``excluded`` may be the passes'
    arrays (``state_f``, and bool views of ``flags_f`` and ``flags_b``).

    The observers (Step 1): ``dva`` (3, n, N) their distances, speeds and accelerations
    (:func:`observe_chunk`); with no samples in ``dva`` they run here, on the way, from
    ``start`` in their records ``obs`` (:func:`observe_sample`), and no column of them is
    kept. A speed channel's measured distance (its observer's) is written into ``y``.
    Each axle's ``unpowered`` and ``braked`` (the used set, rule 7's braked share) are
    read from its record in ``obs``. ``brakes`` (N, with an accelerometer): where its
    reading less F2's bias says the train brakes (:func:`accel_brakes`, rule 5a).
    """
    trusted = np.empty(y.shape[1], dtype=np.bool_)
    driven = np.empty(y.shape[1], dtype=np.bool_)
    share = np.empty(y.shape[1])
    slid = np.empty(y.shape[1])
    islands = p.has_accel and p.island_n > 0
    trusted_samples(
        y, dva, obs, start, s, p.T, state_f, flags_f, state_b, flags_b, out, state, used,
        excluded, trusted, driven, share, slid, islands, p, brakes,
    )  # fmt: skip
    if islands:
        drop_islands(p.island_n, trusted, driven, used, excluded, out)
        out[3, :] = 0.0  # the wheels' span, read; now rule 7's widths
        out[4, :] = 0.0
    n = obs.shape[0]
    q_gate = np.inf  # the smallest pulse term of the speed gates (rule 6's agreeing wheels)
    powered = np.empty(n, dtype=np.bool_)
    q_d = 0.0  # the powered axles' largest pulse (rule 6's driven wheels under traction)
    from_rest = True  # every axle at rest at the log's start (Step 1's start rule)
    for i in range(n):
        q_gate = min(q_gate, obs[i].q / p.speed_gate_pulse_s)
        powered[i] = not obs[i].unpowered
        if powered[i]:
            q_d = max(q_d, obs[i].q)
        if obs[i].speed or start[i, 0] != 0.0 or start[i, 1] != 0.0 or start[i, 2] != 0.0:
            from_rest = False
    bridge_gaps(f, p, bias_f, state, trusted, out, q_gate, y, s, powered, q_d, from_rest, slid)
    compensated_distances(y, s, excluded, out[0], z)
    distance_bounds(p, trusted, driven, share, out)


@njit(cache=True, nogil=True, error_model="numpy")
def trusted_samples(
    y: NDArray, dva: NDArray, obs: Any, start: NDArray, s: NDArray, T: float,
    state_f: NDArray, flags_f: NDArray, state_b: NDArray, flags_b: NDArray, out: NDArray,
    state: NDArray, used: NDArray, excluded: NDArray, trusted: NDArray, driven: NDArray,
    share: NDArray, slid: NDArray, span: bool, p: Any, brakes: NDArray,
) -> None:  # fmt: skip
    """Step 3, rules 4, 5a and 5 (with Step 1 on the way, see :func:`smooth_assemble`):
    each sample's exclusion, state and used set (with an accelerometer, ``p``'s, the
    braked used axles left out while a rolling wheel slides, they brake and ``brakes``
    says the train does); at a trusted
    sample (``trusted``; ``driven`` where its used axles are all powered; ``share`` the
    braked share ``Wb / W`` of its used axles, rule 7; ``slid`` the fastest of the axles
    rule 5a took out, -inf where it took none) the used axles' means ``V``, ``A``
    in ``out[1]``, ``out[2]`` and ``dD`` in ``out[0]``; at a sample of a gap the slowest
    and the fastest axle speed there in ``out[1]``, ``out[2]`` (for rule 6, which
    replaces them). ``out[3]`` and ``out[4]`` (rule 7's open and permanent widths) start
    at 0, or with ``span`` hold those two speeds at every sample (for rule 5b; the caller
    then zeroes them)."""
    n, N = y.shape
    observing = dva.shape[2] == 0
    d_prev = np.empty(n)
    none = np.empty(0)
    for k in range(N):
        # 1. the observers (their outputs in the records' d, v, a)
        if observing:
            observe_sample(obs, y, k, False, none, k == 0, start, T, obs)
        for i in range(n):
            r = obs[i]
            if not observing:
                r.d = dva[0, i, k]
                r.v = dva[1, i, k]
                r.a = dva[2, i, k]
            if r.speed:
                y[i, k] = r.d
        # 4. exclusion and the used set
        any_free = False
        for i in range(n):
            ff = flags_f[i, k]
            fb = flags_b[i, k]
            if (ff & 1) != 0:
                state[i, k] = state_f[i, k]
            elif (fb & 1) != 0:
                state[i, k] = state_b[i, k]
            else:
                state[i, k] = ADHERED
            ex = not ((ff & 2) != 0 and (fb & 2) != 0)
            excluded[i, k] = ex
            if not ex and obs[i].unpowered:
                any_free = True
        W = 0
        Wb = 0
        for i in range(n):
            use = (not excluded[i, k]) and obs[i].unpowered == any_free
            used[i, k] = use
            if use:
                W += 1
                Wb += obs[i].braked
        slid[k] = -np.inf  # the speed of the fastest axle rule 5a takes out (-inf: none)
        if W > 0 and p.has_accel:
            # 5a. braking on a sliding rail: while a braked rolling wheel slides and the
            # used ones brake, the braked ones among them slide too, below the gates (an
            # unbraked wheel read sliding is its sensor's glitch)
            any_slide = False
            for i in range(n):
                if state[i, k] == SLIDE and obs[i].braked and obs[i].v / s[i] >= p.rolling_speed:
                    any_slide = True
            sa = 0.0  # the used axles' mean acceleration, read only where a wheel slides
            if any_slide:
                for i in range(n):
                    if used[i, k]:
                        sa += obs[i].a / s[i]
            # (the accelerometer says the train brakes, or the used axles are all driven:
            # wheels that decelerate beside a sliding one may be spinning down together)
            if any_slide and sa / W < -p.braking_accel and (brakes[k] or not any_free):
                W = 0
                Wb = 0
                for i in range(n):
                    if used[i, k] and obs[i].braked:
                        excluded[i, k] = True
                        used[i, k] = False
                        slid[k] = max(slid[k], obs[i].v / s[i])
                    W += used[i, k]
        # 5. trusted samples
        trusted[k] = W > 0
        driven[k] = W > 0 and not any_free
        share[k] = Wb / W if W > 0 else 0.0
        if W > 0:
            sv = 0.0
            sa = 0.0
            sd = 0.0
            for i in range(n):
                if used[i, k]:
                    r = obs[i]
                    sv += r.v / s[i]
                    sa += r.a / s[i]
                    if k > 0:
                        sd += (r.d - d_prev[i]) / s[i]
            out[1, k] = max(sv / W, 0.0)
            out[2, k] = sa / W
            out[0, k] = sd / W
        out[3, k] = 0.0
        out[4, k] = 0.0
        if W == 0 or span:
            lo_u = np.inf
            hi_u = -np.inf
            for i in range(n):
                lo_u = min(lo_u, obs[i].v / s[i])
                hi_u = max(hi_u, obs[i].v / s[i])
            if span:
                out[3, k] = lo_u
                out[4, k] = hi_u
            if W == 0:
                out[1, k] = lo_u
                out[2, k] = hi_u
        for i in range(n):
            d_prev[i] = obs[i].d


@njit(cache=True, nogil=True, error_model="numpy")
def accel_brakes(
    f: NDArray, bias: NDArray, limit: float, ring: NDArray, acc: NDArray, out: NDArray
) -> None:
    """Step 3, rule 5a's accelerometer test: ``out[k]`` whether the mean of ``f - bias``
    over the last ``ring.size`` samples (fewer at the log's start) is below ``-limit``.
    ``ring`` (zeros) and ``acc`` (``[sum, samples seen]``, zeros) carry the samples before
    ``f[0]`` from one block of a log to the next, so blocks give the whole log's bits."""
    m = ring.size
    for k in range(f.size):
        x = f[k] - bias[k]
        j = int(acc[1]) % m
        acc[0] += x - ring[j]
        ring[j] = x
        acc[1] += 1.0
        out[k] = acc[0] / min(acc[1], m) < -limit


@njit(cache=True, nogil=True, error_model="numpy")
def drop_islands(
    island_n: int,
    trusted: NDArray,
    driven: NDArray,
    used: NDArray,
    excluded: NDArray,
    out: NDArray,
) -> None:
    """Step 3, rule 5b: a run of fewer than ``island_n`` trusted samples with a gap on
    either side joins the gaps (its used axles excluded, its ``V``, ``A`` in ``out`` the
    slowest and fastest wheel, ``out[3]``, ``out[4]``, as a gap's samples have them for
    rule 6)."""
    N = trusted.shape[0]
    n = used.shape[0]
    k = 0
    while k < N:
        if not trusted[k]:
            k += 1
            continue
        a = k
        while k < N and trusted[k]:
            k += 1
        if a > 0 and k < N and k - a < island_n:
            for j in range(a, k):
                trusted[j] = False
                driven[j] = False
                for i in range(n):
                    if used[i, j]:
                        excluded[i, j] = True
                    used[i, j] = False
                out[1, j] = out[3, j]
                out[2, j] = out[4, j]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def driven_cap(
    y: NDArray, s: NDArray, powered: NDArray, q_d: float, k1: int, k2: int, T: float
) -> float:
    """Step 3, rule 6's driven wheels under traction: the counted mean speed of the
    fastest powered axle from sample ``k1`` to ``k2`` (``y`` the measured distances, ``s``
    the scales) plus one of the powered axles' largest pulse ``q_d`` over that time, m/s
    (a driven wheel under traction turns no slower than the train)."""
    span = (k2 - k1) * T
    fastest = -np.inf
    for i in range(y.shape[0]):
        if powered[i]:
            fastest = max(fastest, (y[i, k2] - y[i, k1]) / (span * s[i]))
    return fastest + q_d / span


@njit(cache=True, nogil=True, error_model="numpy")
def bridge_gaps(
    f: NDArray,
    p: Any,
    bias_f: NDArray,
    state: NDArray,
    trusted: NDArray,
    out: NDArray,
    q_gate: float,
    y: NDArray,
    s: NDArray,
    powered: NDArray,
    q_d: float,
    from_rest: bool,
    slid: NDArray,
) -> None:
    """Step 3, rule 6 and the gaps' part of rule 7: each maximal run of samples without a
    trusted one (``trusted``) bridged from the trusted samples at its ends (``V``, ``A``,
    ``dD`` of :func:`trusted_samples` in ``out``), kept on the right side of the wheels
    where all slip or all slide (without an accelerometer, over a span that brakes: not
    below both its fastest wheel and the chord between its ends), or, with an
    accelerometer and free-rolling axles, kept inside the wheels' band where they agree
    within ``tol`` (the smallest pulse term ``q_gate`` in it) and stay within the speeds
    the train can reach from the gap's ends; inside a gap, not above the driven wheels'
    counted speed where the bridge rises (:func:`driven_cap`; ``y`` the measured
    distances, ``s`` the scales, ``powered`` the powered axles, ``q_d`` their largest
    pulse, 0 without one); not below ``slid``, the fastest of the braked axles rule 5a
    took out of the used set at each sample (-inf where none); a gap at the start bridged
    from a standstill if ``from_rest``; its open bound width in ``out[3]`` and the
    permanent one it adds to ``C`` at its end in ``out[4]``."""
    n, N = state.shape
    T = p.T
    dD = out[0]
    V = out[1]
    A = out[2]
    open_w = out[3]
    add_c = out[4]  # added to C from this sample on
    m = p.traction_n  # samples, at least 1
    k = 0
    while k < N:
        if trusted[k]:
            k += 1
            continue
        g0 = k
        while k < N and not trusted[k]:
            k += 1
        g1 = k - 1
        ka = g0 - 1
        kb = g1 + 1
        whole = g0 == 0 and g1 == N - 1
        # a gap at the start of a log whose train stood there is bridged from that
        # standstill, as an interior gap whose start is a sample before the first
        at_start = g0 == 0 and not whole and not from_rest
        at_end = g1 == N - 1 and not whole
        ba = max(ka, 0)  # the sample whose F2 bias the accelerometer's bridge takes
        L = (kb - ka) * T
        va = 0.0 if g0 == 0 else V[ka]
        vb = 0.0 if g1 == N - 1 else V[kb]
        aa = 0.0 if g0 == 0 else clamp(A[ka], -p.d_max, p.a_max)
        ab = 0.0 if g1 == N - 1 else clamp(A[kb], -p.d_max, p.a_max)
        if at_start:
            e = p.speed_uncertainty + p.speed_gate_ratio * vb
        elif at_end:
            e = p.speed_uncertainty + p.speed_gate_ratio * va
        else:
            e = p.speed_uncertainty + p.speed_gate_ratio * max(va, vb)
        ls = kb * T
        w_start = e * ls + p.a_unc * ls * ls / 2.0  # a start gap's width, open and added
        ws = np.empty(0)
        corr = 0.0
        if p.has_accel and not (whole or at_start or at_end):
            if p.anchor_n > 1:
                if ka >= 0:
                    va = anchor_speed(f, bias_f[ka], V, trusted, ka, -1, p.anchor_n, T)
                vb = anchor_speed(f, bias_f[ba], V, trusted, kb, 1, p.anchor_n, T)
            # the accelerometer's speed change from ka, its drift spread over the gap
            w_acc = 0.0
            ws = np.empty(kb - g0 + 1)
            for j in range(g0, kb + 1):
                w_acc += T * (f[j] - bias_f[ba])
                ws[j - g0] = w_acc
            corr = vb - va - ws[kb - g0]
        # the gap's bridge, clipped at 0, before the wheels' limits (an end gap's chain
        # of its own clipped bridge), and its open width
        bridge = np.empty(g1 - g0 + 1)
        prev = va
        for j in range(g0, g1 + 1):
            tau = (j - ka) * T
            if whole:
                bridged = 0.0
            elif at_start:
                bridged = max(vb - ab * (kb - j) * T, 0.0)
                open_w[j] = w_start
            elif at_end:
                ac = accel_prediction(p, f[j], bias_f[ka]) if p.has_accel else aa
                bridged = max(prev + T * ac, 0.0)
                prev = bridged
                open_w[j] = e * tau + p.a_unc * tau * tau / 2.0
            else:
                if p.has_accel:
                    bridged = max(va + ws[j - g0] + corr * tau / L, 0.0)
                else:
                    bridged = max(hermite(tau / L, L, va, aa, vb, ab), 0.0)
                if tau <= L / 2.0:
                    open_w[j] = e * tau + p.a_unc * tau * tau / 2.0
                else:
                    open_w[j] = e * tau + p.a_unc * (L * L / 4.0 - (L - tau) ** 2 / 2.0)
            bridge[j - g0] = bridged
        interior = not (whole or at_start or at_end)
        braking = interior and not p.has_accel and va - vb > p.braking_accel * L
        # with an accelerometer, wheels that agree with each other throughout at speeds the
        # train can reach from the gap's ends may be right and the accelerometer's bridge
        # wrong (a grade it has not learnt): the bounds hold both readings; with
        # free-rolling axles, and no further from the bridge than a grade explains, the
        # wheels are right
        band = False
        near = False
        if p.has_accel and n >= 2 and not whole:
            band, near = wheels_agree(V, A, g0, g1, p, q_gate, bridge, at_start, at_end)
        agreeing = band and near and p.has_free
        apart = 0.0  # the accelerometer's bridge less the wheels' so far, m
        for j in range(g0, g1 + 1):
            lo_u = V[j]  # the slowest and the fastest wheel (trusted_samples)
            hi_u = A[j]
            tau = (j - ka) * T
            bridged = bridge[j - g0]
            # every wheel slipping: the train is not faster than the slowest; every wheel
            # sliding: not slower than the fastest
            all_slip = True
            all_slide = True
            for i in range(n):
                all_slip = all_slip and state[i, j] == SLIP
                all_slide = all_slide and state[i, j] == SLIDE
            kept = clamp(bridged, lo_u, hi_u)  # the bridge inside the wheels' band
            if band:  # the bounds keep the gap's widths and both readings, the bridge's and
                # the wheels' (the distance between them so far)
                apart += T * (bridged - kept)
                open_w[j] += abs(apart)
            if agreeing:  # the bridge kept inside the wheels' band
                bridged = kept
            elif braking:
                # no wheel outruns a braking train: its "slips" are a slide recovering, and
                # a wheel above the Hermite's dip below the chord says the dip is wrong
                if all_slide:
                    bridged = max(bridged, hi_u)
                bridged = max(bridged, min(hi_u, va + (vb - va) * tau / L))
            elif all_slip:
                bridged = min(bridged, lo_u)
            elif all_slide:
                bridged = max(bridged, hi_u)
            if not whole:  # no braked wheel rule 5a left out turns faster than the train
                bridged = max(bridged, slid[j])
            if interior and q_d > 0.0:
                # a train that accelerates is pulled by its driven wheels (or rolls
                # downhill on them unbraked): none turns slower than the train
                h1 = max(j - m, g0)
                h2 = min(j + m, kb)
                if p.has_accel:
                    rise = (ws[h2 - g0] - ws[h1 - g0]) / ((h2 - h1) * T) + corr / L
                else:
                    rise = hermite((h2 - ka) * T / L, L, va, aa, vb, ab) - hermite(
                        (h1 - ka) * T / L, L, va, aa, vb, ab
                    )
                if rise > 1e-9:  # not the rounding of a level bridge
                    c = driven_cap(y, s, powered, q_d, max(j - m, ka, 0), h2, T)
                    if c >= p.rolling_speed:
                        bridged = min(bridged, c)
            if j > 0:  # no faster a change than the train can make (the wheels' clamps jump)
                before = va if j == g0 else V[j - 1]  # from the bridge's own start speed
                bridged = clamp(
                    bridged,
                    before - (p.d_max + p.accel_margin) * T,
                    before + (p.a_max + p.accel_margin) * T,
                )
            V[j] = max(bridged, 0.0)
            if j == 0:
                dD[j] = 0.0
                A[j] = 0.0
            else:
                dD[j] = T * (V[j - 1] + V[j]) / 2.0
                A[j] = (V[j] - V[j - 1]) / T
        if at_start:
            add_c[kb] += w_start + abs(apart)
        elif not (whole or at_end):
            add_c[kb] += e * L + p.a_unc * L * L / 4.0 + abs(apart)


@njit(cache=True, nogil=True, error_model="numpy")
def wheels_agree(
    V: NDArray,
    A: NDArray,
    g0: int,
    g1: int,
    p: Any,
    q_gate: float,
    bridge: NDArray,
    at_start: bool,
    at_end: bool,
) -> tuple[bool, bool]:
    """Step 3, rule 6's agreeing wheels: at every sample of the gap ``g0 .. g1`` the
    slowest and the fastest wheel (``V``, ``A`` there, :func:`trusted_samples`) within
    ``tol`` of each other (``q_gate`` the smallest pulse term of the speed gates), their
    midrange a speed the train can reach from the trusted samples beside the gap (``V``
    there) within its limits and ``accel_margin``; and whether they are also, at every
    sample, no further from the gap's ``bridge`` than ``grade_accel`` explains (a start
    gap ``at_start``, an end gap ``at_end``: from their one end). Returns both, the second
    False where the first is."""
    N = V.size
    T = p.T
    ka = g0 - 1
    kb = g1 + 1
    L = (kb - ka) * T
    up = p.a_max + p.accel_margin
    down = p.d_max + p.accel_margin
    near = True
    for j in range(g0, g1 + 1):
        mid = (V[j] + A[j]) / 2.0
        tol = p.speed_gate + p.speed_gate_ratio * V[j] + q_gate
        if A[j] - V[j] > tol:
            return False, False
        # a bias error moving within grade_accel leaves the bridge at most this far off
        tau = (j - ka) * T
        if at_start:
            room = (kb - j) * T
        elif at_end:
            room = tau
        else:
            room = tau * (L - tau) / L
        near = near and not abs(mid - bridge[j - g0]) > tol + p.grade_accel * room
        if g0 > 0 and not V[ka] - tol - down * tau <= mid <= V[ka] + tol + up * tau:
            return False, False
        if g1 < N - 1:
            rest = (kb - j) * T
            if not V[kb] - tol - up * rest <= mid <= V[kb] + tol + down * rest:
                return False, False
    return True, near


@njit(cache=True, nogil=True, error_model="numpy")
def anchor_speed(
    f: NDArray, b: float, V: NDArray, trusted: NDArray, k0: int, step: int, m: int, T: float
) -> float:
    """Step 3, rule 6: a gap's end speed at ``k0`` (its trusted neighbour), the median over
    up to ``m`` trusted samples of the run beside it (``step`` -1: before, 1: after) of
    each one's speed carried to ``k0`` by the accelerometer (``f - b``)."""
    N = V.size
    vals = np.empty(m)
    c = 0
    w = 0.0  # the accelerometer's speed change from sample j to k0
    j = k0
    while c < m and 0 <= j < N and trusted[j]:
        vals[c] = V[j] + w
        c += 1
        if step < 0:
            w += T * (f[j] - b)  # from j - 1 to j
        else:
            w -= T * (f[j + 1] - b) if j + 1 < N else 0.0
        j += step
    return float(np.median(vals[:c]))


@njit(cache=True, nogil=True, error_model="numpy")
def compensated_distances(
    y: NDArray, s: NDArray, excluded: NDArray, dD: NDArray, z: NDArray
) -> None:
    """Step 3, rule 8: each axle's distance, its own steps where it is not excluded, the
    train's ``dD`` (N) times its scale where it is; ``z`` (n, N)."""
    n, N = y.shape
    for i in range(n):
        zi = 0.0
        z[i, 0] = zi
        for k in range(1, N):
            zi = zi + s[i] * dD[k] if excluded[i, k] else zi + y[i, k] - y[i, k - 1]
            z[i, k] = zi


@njit(cache=True, nogil=True, error_model="numpy")
def distance_bounds(
    p: Any, trusted: NDArray, driven: NDArray, share: NDArray, out: NDArray
) -> None:
    """Step 3, rules 6 and 7: ``D`` the sum of the steps ``dD`` (``out[0]``, replaced by
    it), then ``lo``, ``hi`` in ``out[3]``, ``out[4]`` from the open widths there, the
    permanent ones added to ``C_lo`` and ``C_hi`` (:func:`bridge_gaps`) and the wheels'
    unseen creep at the trusted samples (``trusted``): of driven axles where they alone
    are used (``driven``), and braking (``A`` in ``out[2]``) of the braked share
    (``share``) of the free-rolling ones otherwise."""
    N = out.shape[1]
    D = 0.0
    C_lo = 0.0
    C_hi = 0.0
    for k in range(N):
        dD = out[0, k]
        D += dD
        C_lo += out[4, k]
        C_hi += out[4, k]
        if trusted[k] and k > 0:
            lo, hi = creep_widths(p, dD, out[2, k], driven[k], share[k])
            C_lo += lo
            C_hi += hi
        open_w = out[3, k]
        base = p.bound_pulses * p.q_max + p.circumference_tolerance * D
        out[0, k] = D
        out[3, k] = D - base - C_lo - open_w
        out[4, k] = D + base + C_hi + open_w


#: :func:`unwrap_step`'s codes (its docstring)
UNWRAP_HELD = 1
UNWRAP_RESET = 2
UNWRAP_SPIKE = 3
UNWRAP_DITHER = 4


@njit(cache=True, nogil=True, error_model="numpy")
def unwrap_step(st: NDArray, raw: int, first: bool) -> int:
    """One raw counter value into an axle's count, as the batch reader takes a log
    (:func:`slipslide.counter.hold_dither`, the spike and reset rules of
    :func:`slipslide.counter.unwrap_counts` and :func:`slipslide.io.logs.read_log`).
    ``st``: last good raw value, count, modulus, raw value seen last, largest plausible
    step, dither (pulses). A value a pulse or two back from the last good one is held
    (dither); a plausible step forward from it is counted; an implausible one is held
    (a one-sample spike) unless it is a plausible step from the value seen last, which
    then started again elsewhere (a reset): that step is counted twice, once for the
    sample into the reset, whose own step is lost, so the count goes on at the wheel's
    pace (the batch splits there and takes the train's distance from the other axles).

    ``st[6]`` keeps the last value's code, which is returned: 0 an ordinary value
    (counted, or dither held once ``st[7]`` is set), :data:`UNWRAP_HELD` an implausible
    step held, :data:`UNWRAP_RESET` a reset (the held value before it was the counter's
    first after it started again), :data:`UNWRAP_SPIKE` an ordinary value after a held one
    (which was a one-sample spike), :data:`UNWRAP_DITHER` dither held while ``st[7]`` is
    0 (the caller warns of the first and sets it)."""
    if first:
        st[0] = raw
        st[3] = raw
        st[6] = 0
        return 0
    mod = st[2]
    step = (raw - st[0]) % mod
    code = UNWRAP_SPIKE if st[6] == UNWRAP_HELD else 0
    if step <= st[4]:
        st[1] += step
        st[0] = raw
    elif mod - step > st[5]:  # not dither: a spike, or a reset
        again = (raw - st[3]) % mod
        if st[3] != st[0] and again <= st[4]:
            st[1] += 2 * again
            st[0] = raw
            code = UNWRAP_RESET
        else:  # (after a held one too: the caller takes that one for a spike)
            code = UNWRAP_HELD
    elif code == 0 and st[7] == 0:  # dither, held: the first is said
        code = UNWRAP_DITHER
    st[3] = raw
    st[6] = code
    return code


@njit(cache=True, nogil=True, error_model="numpy")
def stream_row(
    raw: NDArray,
    f: float,
    first: bool,
    train: Any,
    ax: Any,
    params: Any,
    st: NDArray,
    w: NDArray,
) -> int:
    """One streamed row of raw counter values: unwrap (:func:`unwrap_step`), Step 1 +
    Step 2, the axles' compensated distances. ``params`` is the parameters' array of one
    record (not the record: numba types a record given from Python by a slow path, 3-4 us
    a call, against 0.1-0.2 us for an array). ``st`` (n, 8) int64 holds per axle the
    last good raw value, the count, the modulus, the raw value seen last, the largest
    plausible step, the dither (pulses), the last value's :func:`unwrap_step` code and
    whether its dither was said (1).
    ``w`` (5 + 7n float64) is the row's outputs then the axles' running values, in one
    array (each argument costs the call from Python about 0.1 us): ``D, V, A, lo, hi``;
    per axle its ``state``, ``used``, ``candidate`` and scale ``s`` after the row; its
    measured distance at the row (then the previous one, while the row runs); its
    compensated distance; its pulse distance (an input). ``w[: 5 + 5n]`` is what a
    recording caller keeps of the row. Returns the index of an axle whose value is
    outside its counter's range (then nothing changed), else ``-1 - flags``: flag 1 when
    an axle's ``state`` or ``used`` changed in the row (the caller rebuilds its view of
    them only then), flag 2 when an axle's value had a nonzero :func:`unwrap_step` code
    (in ``st[:, 6]``: the caller warns); -1 for an ordinary row."""
    n = ax.shape[0]
    Y = 5 + 4 * n  # offsets in w: the measured distances,
    Z = Y + n  # the compensated distances,
    Q = Z + n  # the pulse distances
    for i in range(n):
        if raw[i] < 0 or raw[i] >= st[i, 2]:
            return i
    y = np.empty(n)
    events = 0
    for i in range(n):
        events |= unwrap_step(st[i], raw[i], first)
        y[i] = st[i, 1] * w[Q + i]
    D_prev = train[0].D
    was = np.empty(n, np.int8)
    for i in range(n):
        was[i] = 2 * ax[i].state + ax[i].used
    tr = train[0]
    stream_step(y, f, first, tr, ax, params[0])
    if not first:
        dD = tr.D - D_prev
        for i in range(n):
            r = ax[i]
            # w[Y + i]: the previous measured distance
            w[Z + i] += (y[i] - w[Y + i]) if r.candidate else r.s * dD
    w[0] = tr.D
    w[1] = tr.V
    w[2] = tr.A
    w[3] = tr.lo
    w[4] = tr.hi
    changed = False
    for i in range(n):
        r = ax[i]
        w[5 + i] = r.state
        w[5 + n + i] = r.used
        w[5 + 2 * n + i] = r.candidate
        w[5 + 3 * n + i] = r.s
        w[Y + i] = y[i]
        if 2 * r.state + r.used != was[i]:
            changed = True
    return -1 - (1 if changed else 0) - (2 if events else 0)


@njit(cache=True, nogil=True, error_model="numpy")
def continue_distances(
    y: NDArray, d: NDArray, s: NDArray, used: NDArray, excluded: NDArray, V: NDArray,
    T: float, D0: float, z0: NDArray, D: NDArray, z: NDArray,
) -> None:  # fmt: skip
    """Step 3 rules 5, 6 and 8 for a log run by chunks (:mod:`slipslide.chunked`): the
    train distance and the axles' compensated distances over a window from its second
    sample on, continued from ``D0``, ``z0`` at its first, with the sums of
    :func:`smooth_assemble` in its order, so that they equal the whole log's bit for bit
    (its own sums start at 0). Per-axle arrays are (n, N)."""
    n, N = y.shape
    D[0] = D0
    for i in range(n):
        z[i, 0] = z0[i]
    for k in range(1, N):
        W = 0
        for i in range(n):
            if used[i, k]:
                W += 1
        if W > 0:  # rule 5: the used axles' mean step
            sd = 0.0
            for i in range(n):
                if used[i, k]:
                    sd += (d[i, k] - d[i, k - 1]) / s[i]
            dD = sd / W
        else:  # rule 6: a gap, the bridged speed integrated
            dD = T * (V[k - 1] + V[k]) / 2.0
        D[k] = D[k - 1] + dD
        for i in range(n):
            if excluded[i, k]:
                z[i, k] = z[i, k - 1] + s[i] * dD
            else:
                z[i, k] = z[i, k - 1] + y[i, k] - y[i, k - 1]
