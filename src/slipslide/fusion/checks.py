"""Plausibility checks of a fused result: configuration mistakes that no estimator can undo.

The fusion trusts the axles file: a wrong ``pulses_per_rev`` or ``circumference_m`` of the
free-rolling axle, or an accelerometer mounted backwards (``sign``), make every estimate
wrong without any input being malformed. Slip, slide, creep and wear never look like
either over a whole log: creep and wear are 0.1-0.3 % (ALGORITHM.md section 8), a slip or
a slide lasts seconds; a factor between the axles' counts of a whole log, or an
accelerometer that reads against the axles, is the file's mistake. These are warnings,
not errors: the result is returned as computed, with the reason not to trust it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from slipslide.fusion.estimator import FusionResult

#: an axle's factor against the median axle off 1 by more than this: not creep, not wear
#: (0.1-0.3 %), nor a diameter error a wheel lathe leaves (below 1 %)
DISAGREEMENT = 0.03
#: the spans (m of the median axle's count) over which the axles' counts are compared
DISAGREEMENT_SPAN_M = 50.0
#: spans needed before the factor means anything
DISAGREEMENT_MIN_SPANS = 4
#: the accelerometer's correlation with the axles' acceleration below which it reads
#: against them
SIGN_CORRELATION = -0.3
#: the axles' acceleration must vary by at least this much (m/s^2, standard deviation)
#: for the correlation to say anything
SIGN_MIN_STD_MPS2 = 0.02
#: seconds of log the sign check needs
SIGN_MIN_S = 10.0


def disagreement_warning(result: FusionResult) -> str | None:
    """A warning when axles count a distance off the others' by a factor through most of
    the log.

    The log is cut into spans over which the median axle counts ``DISAGREEMENT_SPAN_M``;
    each axle's ratio to the median axle is taken in every span it counted in, and its
    median over those spans is the axle's factor: a calibration mistake is the same factor
    everywhere, a slip or a slide only a few spans, a dead encoder none. Axles reported
    dead are left out.
    """
    names = [n for n in result.axle_distance_raw_m if n not in result.dead]
    if len(names) < 2:
        return None
    raw = np.array([result.axle_distance_raw_m[n] for n in names], dtype=np.float64)
    middle = np.median(raw, axis=0)
    if middle.size == 0 or middle[-1] < DISAGREEMENT_SPAN_M * DISAGREEMENT_MIN_SPANS:
        return None
    marks = np.arange(0.0, middle[-1], DISAGREEMENT_SPAN_M)
    edges = np.searchsorted(np.maximum.accumulate(middle), marks)
    steps = np.diff(raw[:, edges], axis=1)  # each axle's count over each span
    ref = np.diff(middle[edges])
    keep = ref > 0.5 * DISAGREEMENT_SPAN_M
    if keep.sum() < DISAGREEMENT_MIN_SPANS:
        return None
    off = []
    for name, step in zip(names, steps, strict=True):
        counted = keep & (step > 0)  # a span its encoder gave nothing is a dead one
        if counted.sum() >= DISAGREEMENT_MIN_SPANS:
            factor = float(np.median(step[counted] / ref[counted]))
            if abs(factor - 1.0) > DISAGREEMENT:
                off.append((name, factor))
    if not off:
        return None
    listed = ", ".join(f"'{n}' x{f:.3f}" for n, f in off)
    return (
        f"axles count a distance off the other axles' by a factor through most of the log "
        f"({listed}; median over {DISAGREEMENT_SPAN_M:.0f} m spans): slip, slide, creep and "
        "wear never do that; check their circumference_m and pulses_per_rev (the train "
        f"distance {result.distance_m[-1]:.1f} m is not to be trusted)"
    )


def _moving_mean(x: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """The centred mean over ``2 n + 1`` samples (the ends over fewer)."""
    c = np.concatenate(([0.0], np.cumsum(x)))
    k = np.arange(x.size)
    lo = np.maximum(k - n, 0)
    hi = np.minimum(k + n + 1, x.size)
    return (c[hi] - c[lo]) / (hi - lo)


def _axle_accel(raw: NDArray[np.float64], n: int, T: float) -> NDArray[np.float64]:
    """An axle's acceleration from its counted distance: two centred differences over
    ``2 n`` samples each (the ends held)."""
    size = raw.size
    v = np.zeros(size)
    a = np.zeros(size)
    if size > 2 * n:
        v[n:-n] = (raw[2 * n :] - raw[: -2 * n]) / (2 * n * T)
        v[:n], v[-n:] = v[n], v[-n - 1]
        a[n:-n] = (v[2 * n :] - v[: -2 * n]) / (2 * n * T)
        a[:n], a[-n:] = a[n], a[-n - 1]
    return a


def accelerometer_sign_warning(
    result: FusionResult, accel: NDArray[np.float64] | None
) -> str | None:
    """A warning when the accelerometer reads against the axles' acceleration.

    The axles' acceleration is the median over the axles (slips and slides are a
    minority of axles and of the time) of two centred 1 s differences of each counted
    distance; the accelerometer (its sign applied) is smoothed the same way; over the
    whole log, a clearly negative correlation means the sensor points backwards. The
    fusion's own decisions are not used: with a backward sensor they are wrong.
    """
    if accel is None:
        return None
    rate = result.sample_rate_hz
    T = 1.0 / rate
    n = max(1, round(rate))  # 1 s
    size = result.distance_m.size
    if size < SIGN_MIN_S * rate or size <= 4 * n:
        return None
    axles = [
        _axle_accel(np.asarray(raw, dtype=np.float64), n, T)
        for name, raw in result.axle_distance_raw_m.items()
        if name not in result.dead
    ]
    if not axles:
        return None
    a = np.median(np.array(axles), axis=0)
    f = np.asarray(accel, dtype=np.float64)
    if not np.isfinite(f).all():
        return None
    f = _moving_mean(_moving_mean(f, n), n)
    inner = slice(2 * n, size - 2 * n)  # the held ends say nothing
    a, f = a[inner], f[inner]
    if a.std() < SIGN_MIN_STD_MPS2 or f.std() == 0.0:
        return None
    r = float(np.corrcoef(f, a)[0, 1])
    if r >= SIGN_CORRELATION:
        return None
    return (
        f"the accelerometer reads against the axles (correlation {r:.2f} with their "
        "acceleration): is [accelerometer] sign right? (-1 when the sensor points "
        "backwards); the estimates where the train coasts on it are not to be trusted"
    )


def plausibility_warnings(
    result: FusionResult, accel: NDArray[np.float64] | None = None
) -> list[str]:
    """Every check of this module that fires, as one-line warnings."""
    found = [disagreement_warning(result), accelerometer_sign_warning(result, accel)]
    return [w for w in found if w is not None]
