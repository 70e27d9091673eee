"""Wheel-rail adhesion of the second generator: a creep-force law and rail conditions.

The law (written for this generator, not taken from the main simulator)::

    mu(dv) = sign(dv) * mu0 * (1 - exp(-k * |s|)) * ((1 - A) * exp(-B * |dv|) + A)
    s = dv / max(v, V_CREEP_MIN_MPS),  dv = wheel surface speed - train speed

* The rising branch ``mu0 * (1 - exp(-k |s|))`` is the first term of Burckhardt's tyre
  friction model (Burckhardt, *Fahrwerktechnik: Radschlupf-Regelsysteme*, Vogel 1993,
  ``c1 (1 - exp(-c2 s)) - c3 s``), with ``k`` set for the stiff steel contact so that the
  peak falls at 1-3 % creep as measured on locomotives, and so that the initial slope
  ``mu0 k N`` is near Kalker's linear creep coefficient of a loaded wheel (about
  ``1e7 N`` per unit creep for 100 kN: a braked or driven wheel at 10 % of its load
  creeps about 0.1 %).
* The falling branch is Polach's exponential decrease of friction with the *slip
  velocity* (Polach, "Creep forces in simulations of traction vehicles running on
  adhesion limit", Wear 258, 2005: ``mu = mu0 ((1 - A) exp(-B w) + A)``, ``w`` the slip
  velocity in m/s); it makes the adhesion of a spinning or locked wheel fall with speed.
* ``mu0, k, A, B`` per rail condition are our own round numbers inside the published
  ranges (dry 0.3-0.4, wet 0.15-0.2, leaf film 0.02-0.1; e.g. RSSB's adhesion guidance
  and Polach 2005, table 2).

``V_CREEP_MIN_MPS`` keeps the creep finite at standstill.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Below this train speed, m/s, creep is taken relative to it (standstill regularisation).
V_CREEP_MIN_MPS = 1.0


@dataclass(frozen=True, kw_only=True)
class RailCondition:
    """Parameters of the creep-force law for one rail-head condition.

    Parameters
    ----------
    mu0 : float
        Friction coefficient scale (the plateau of the rising branch).
    creep_stiffness : float
        ``k``: how fast the coefficient rises with creep (1/creep).
    fall_ratio : float
        Polach's ``A``: the coefficient at infinite slip velocity over ``mu0``.
    fall_rate_s_per_m : float
        Polach's ``B``, s/m.
    """

    mu0: float
    creep_stiffness: float
    fall_ratio: float
    fall_rate_s_per_m: float

    def __post_init__(self) -> None:
        if not 0 < self.mu0 < 1:
            raise ValueError(f"mu0 must be in (0, 1), got {self.mu0}")
        if not self.creep_stiffness > 0:
            raise ValueError("creep_stiffness must be > 0")
        if not 0 < self.fall_ratio <= 1:
            raise ValueError("fall_ratio must be in (0, 1]")
        if not self.fall_rate_s_per_m >= 0:
            raise ValueError("fall_rate_s_per_m must be >= 0")

    def scaled(self, factor: float) -> RailCondition:
        """The same condition with ``mu0`` multiplied by ``factor`` (seed variation)."""
        return RailCondition(
            mu0=self.mu0 * factor,
            creep_stiffness=self.creep_stiffness,
            fall_ratio=self.fall_ratio,
            fall_rate_s_per_m=self.fall_rate_s_per_m,
        )


#: Rail-head conditions by name.
CONDITIONS: dict[str, RailCondition] = {
    "dry": RailCondition(mu0=0.36, creep_stiffness=300.0, fall_ratio=0.45, fall_rate_s_per_m=0.35),
    "damp": RailCondition(mu0=0.26, creep_stiffness=260.0, fall_ratio=0.42, fall_rate_s_per_m=0.45),
    "wet": RailCondition(mu0=0.18, creep_stiffness=220.0, fall_ratio=0.40, fall_rate_s_per_m=0.5),
    "leaves": RailCondition(
        mu0=0.07, creep_stiffness=160.0, fall_ratio=0.35, fall_rate_s_per_m=0.8
    ),
    "oil": RailCondition(mu0=0.10, creep_stiffness=180.0, fall_ratio=0.5, fall_rate_s_per_m=0.6),
}


def adhesion_coefficient(
    slip_velocity_mps: ArrayLike,
    train_speed_mps: ArrayLike,
    condition: RailCondition,
) -> NDArray[np.float64]:
    """Signed adhesion coefficient ``F / N`` of the law above (plain NumPy).

    The compiled engine evaluates the same law (``engine._adhesion``); the tests hold
    the two to each other.

    Parameters
    ----------
    slip_velocity_mps : array_like
        Wheel surface speed minus train speed, m/s (positive: slip, negative: slide).
    train_speed_mps : array_like
        Train speed, m/s.
    condition : RailCondition

    Examples
    --------
    >>> dry = CONDITIONS["dry"]
    >>> round(float(adhesion_coefficient(0.2, 10.0, dry)), 3)  # 2 % creep: near the peak
    0.346
    >>> float(adhesion_coefficient(-0.2, 10.0, dry)) < 0
    True
    """
    dv = np.asarray(slip_velocity_mps, dtype=np.float64)
    vr = np.maximum(np.asarray(train_speed_mps, dtype=np.float64), V_CREEP_MIN_MPS)
    a = np.abs(dv)
    c = condition
    rise = 1.0 - np.exp(-c.creep_stiffness * a / vr)
    fall = (1.0 - c.fall_ratio) * np.exp(-c.fall_rate_s_per_m * a) + c.fall_ratio
    return np.sign(dv) * c.mu0 * rise * fall


def peak_coefficient(train_speed_mps: float, condition: RailCondition) -> float:
    """Largest coefficient over creep at a train speed (numerically, for reports)."""
    dv = np.linspace(0.0, max(train_speed_mps, V_CREEP_MIN_MPS) * 0.3, 3001)
    return float(np.max(adhesion_coefficient(dv, train_speed_mps, condition)))
