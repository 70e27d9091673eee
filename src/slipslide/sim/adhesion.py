"""Wheel-rail creep force with a falling branch past the adhesion peak (Polach 2005).

O. Polach, "Creep forces in simulations of traction vehicles running on adhesion limit",
Wear 258 (2005) 992-1000. The longitudinal creep force of one wheelset is

    F = (2 Q mu / pi) * (kA e / (1 + (kA e)^2) + arctan(kS e)),   e = G |s| / mu
    mu = mu0 * ((1 - A) exp(-B w) + A)

with ``Q`` the axle load (N), ``s`` the creepage (slip velocity over speed), ``w`` the
slip velocity (m/s), ``kA``/``kS`` Polach's reduction factors in the adhesion and slip
areas, ``mu0`` the maximum friction coefficient, ``A`` the ratio of limit to maximum
friction and ``B`` the exponential decrease rate (s/m). ``G`` lumps Polach's contact
term ``(2/3) C pi a^2 b / (4 Q)``; 180 puts the working creep of a heavy-haul wheel at
about 0.1-0.3 % and the peak at a few per cent, as measured on locomotives.

The parameter sets follow the form and the order of magnitude of Polach's published
dry and wet sets; ``contaminated`` (leaves, grease) is our assumption, chosen to put
the adhesion peak near 0.08-0.10, the level reported for leaf-contaminated rail.
Because ``mu`` only falls with ``w``, the force coefficient ``F / Q`` can never exceed
``mu0``: the tests check exactly that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from slipslide.errors import InputError


@dataclass(frozen=True, kw_only=True)
class RailCondition:
    """Polach parameters of one rail condition."""

    mu0: float
    A: float
    B: float
    kA: float
    kS: float
    G: float = 180.0

    def __post_init__(self) -> None:
        for name in ("mu0", "A", "B", "kA", "kS", "G"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value >= 0 and math.isfinite(value)):
                raise InputError(f"must be a finite number >= 0, got {value!r}", field=name)
        if not 0 < self.mu0 <= 1:
            raise InputError(f"must be in (0, 1], got {self.mu0}", field="mu0")
        if not 0 <= self.A <= 1:
            raise InputError(f"must be in [0, 1], got {self.A}", field="A")

    def params(self, scale: float = 1.0) -> tuple[float, float, float, float, float, float]:
        """``(mu0 * scale, A, B, kA, kS, G)`` for the compiled :func:`polach_force`."""
        return (self.mu0 * scale, self.A, self.B, self.kA, self.kS, self.G)


CONDITIONS: dict[str, RailCondition] = {
    "dry": RailCondition(mu0=0.55, A=0.40, B=0.60, kA=1.00, kS=0.40),
    "wet": RailCondition(mu0=0.30, A=0.40, B=0.20, kA=0.30, kS=0.10),
    "contaminated": RailCondition(mu0=0.12, A=0.35, B=0.30, kA=0.25, kS=0.08),
}


@njit(cache=True, nogil=True)
def polach_force(
    w: float,
    v: float,
    load: float,
    mu0: float,
    A: float,
    B: float,
    kA: float,
    kS: float,
    G: float,
) -> float:
    """Polach creep force for slip velocity ``w`` at speed ``v``, N (sign of ``w``)."""
    aw = abs(w)
    s = aw / max(v, 0.5)  # regularised creepage: finite at standstill
    mu = mu0 * ((1.0 - A) * math.exp(-B * aw) + A)
    if mu <= 0.0 or s == 0.0:
        return 0.0
    e = G * s / mu
    ka = kA * e
    f = (2.0 * load * mu / math.pi) * (ka / (1.0 + ka * ka) + math.atan(kS * e))
    return f if w > 0 else -f


def creep_force(
    slip_velocity_mps: float,
    speed_mps: float,
    axle_load_n: float,
    cond: RailCondition,
    scale: float = 1.0,
) -> float:
    """Longitudinal creep force of a wheelset, N (positive when the wheel is faster).

    ``scale`` (0..1] reduces the available friction, e.g. in curves where lateral
    creep uses part of it, or along a wet patch.
    """
    return float(polach_force(slip_velocity_mps, speed_mps, axle_load_n, *cond.params(scale)))


def peak_coefficient(speed_mps: float, cond: RailCondition, scale: float = 1.0) -> float:
    """Largest ``F/Q`` over slip velocities at this speed (numerical search)."""
    return float(_peak_search(speed_mps, *cond.params(scale)))


@njit(cache=True, nogil=True)
def _peak_search(v: float, mu0: float, A: float, B: float, kA: float, kS: float, G: float) -> float:
    """:func:`peak_coefficient`'s search, compiled: the largest of 399 creep forces."""
    best = 0.0
    for j in range(1, 400):
        w = 0.0025 * j * j / 40.0
        best = max(best, polach_force(w, v, 1.0, mu0, A, B, kA, kS, G))
    return best
