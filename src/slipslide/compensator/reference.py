"""A second chance for refused intervals: another axle's speed (beyond the paper).

ALGORITHM.md §4 (last note): two axles of one train, longitudinally apart, rarely slip or
slide at the same moment, and an unpowered axle without friction brake (the paper's
tachometer 3) hardly ever. When Step 5 and its guards refuse an interval ``[k1, k2]`` of
one axle, its speed can be rebuilt from a reference axle that was quiet over the whole
interval: the candidate is the reference's speed plus the straight line between the two
axles' speed differences at ``k1`` and ``k2``,

``vc(i) = vr(i) + d1 + (d2 - d1) (i - k1) / (k2 - k1)``,  ``d = v - vr``,

so it meets the axle's own speed at both ends and a constant calibration offset between
the wheels does not leak into the distance. It is used only when both ``|d1|`` and
``|d2|`` are within a tolerance (both wheels nominal at the ends, Assumption A1 seen
from outside). The correction ``T * sum(vc - v)`` over ``[k1, k2)`` is applied from the
sample the interval was decided on (onboard form), and the batch distance is
re-integrated from ``k1``, as for the paper's own candidate.

Batch only: an onboard unit would need the reference axle's stream beside its own.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from slipslide.codes import Reason
from slipslide.errors import InputError
from slipslide.result import AxleResult


def rebuilt_interval(
    v: NDArray[np.float64], vr: NDArray[np.float64], T: float, tolerance_mps: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], float] | None:
    """One interval ``k1 .. k2`` rebuilt from the reference axle's speed.

    ``v`` and ``vr`` are the axle's and the reference's observer speeds over ``k1 .. k2``
    (both ends included), ``T`` the sampling period in s. None when either end differs
    from the reference by more than ``tolerance_mps``; else the candidate speed (the
    reference's, plus the straight line between the two end differences), the partial
    sums of the distance change re-integrated from ``k1`` (Step 6, batch) and the whole
    correction (their last), m.
    """
    d1 = float(v[0] - vr[0])
    d2 = float(v[-1] - vr[-1])
    if abs(d1) > tolerance_mps or abs(d2) > tolerance_mps:
        return None
    n = v.size - 1
    ramp = d1 + (d2 - d1) * np.arange(n + 1) / n
    candidate = vr + ramp
    partial = T * np.cumsum(candidate[:-1] - v[:-1])
    return candidate, partial, float(partial[-1])


def apply_reference(
    results: Mapping[str, AxleResult], reference: str, tolerance_mps: float
) -> dict[str, AxleResult]:
    """Rebuild refused intervals of every axle but ``reference`` from its speed.

    Parameters
    ----------
    results : mapping of str to AxleResult
        The axles of one log, compensated on the same time grid.
    reference : str
        Name of the reference axle in ``results``.
    tolerance_mps : float
        Largest ``|v - vr|`` allowed at ``k1`` and at ``k2``, m/s.

    Returns
    -------
    dict of str to AxleResult
        The same axles; those with a rebuilt interval get new speed, distance and events
        (the event accepted, its ``reference_axle`` set, its ``reason`` cleared).

    Raises
    ------
    InputError
        When ``reference`` is not one of the axles or the grids differ.
    """
    if reference not in results:
        raise InputError(
            f"no axle '{reference}' (axles: {', '.join(results)})", field="reference_axle"
        )
    ref = results[reference]
    vr = ref.speed_raw_mps
    out = dict(results)
    for name, r in results.items():
        if name == reference or r.settings.method != "paper":
            continue
        if r.speed_raw_mps.size != vr.size or r.sample_rate_hz != ref.sample_rate_hz:
            raise InputError(
                f"axle '{name}' and the reference '{reference}' are not on one time grid",
                field="reference_axle",
            )
        v = r.speed_raw_mps
        T = 1.0 / r.sample_rate_hz
        speed = r.speed_mps
        distance = r.distance_m
        online = r.distance_online_m
        events = []
        for e in r.events:
            k1, k2 = e.start_index, e.end_index
            rebuilt = None
            if not (
                e.accepted
                or e.reason == Reason.OPEN_AT_END
                or k2 <= k1
                or ref.slip[k1 : k2 + 1].any()
            ):
                rebuilt = rebuilt_interval(v[k1 : k2 + 1], vr[k1 : k2 + 1], T, tolerance_mps)
            if rebuilt is None:
                events.append(e)
                continue
            candidate, partial, correction = rebuilt
            if speed is r.speed_mps:  # copy on first change
                speed = speed.copy()
                distance = distance.copy()
                online = online.copy()
            speed[k1 : k2 + 1] = candidate
            decided = e.decided_index
            stop = min(decided, distance.size)
            inside = np.arange(k1 + 1, k2 + 1)
            before = inside < stop
            distance[inside[before]] += partial[before]
            distance[k2 + 1 : stop] += correction
            distance[decided:] += correction
            online[decided:] += correction
            events.append(
                replace(
                    e,
                    accepted=True,
                    correction_m=correction,
                    reason=Reason.ACCEPTED,
                    reference_axle=reference,
                )
            )
        if speed is not r.speed_mps:
            out[name] = replace(
                r, speed_mps=speed, distance_m=distance, distance_online_m=online, events=events
            )
    return out
