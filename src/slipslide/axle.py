"""The instrumented axle: wheel circumference and the encoder/counter on it (ALGORITHM.md §1),
or a speed channel (the train bus's wheel speed, in m/s or km/h, with its resolution)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from slipslide.errors import InputError

#: What an axle's log column holds: raw counter values, or a wheel speed in m/s or km/h.
SIGNALS = ("counter", "speed_mps", "speed_kmh")
#: Metres per second in one unit of each speed signal.
_SPEED_UNIT_MPS = {"speed_mps": 1.0, "speed_kmh": 1.0 / 3.6}


@dataclass(frozen=True, kw_only=True)
class Axle:
    """An axle generator: wheel, encoder and counter (or the speed it reports).

    Parameters
    ----------
    circumference_m : float
        Wheel circumference, m (paper: 2.9714, 3.0426 powered, 3.0188 unpowered).
        Required for a counter; for a speed channel informative only (0: not given).
    pulses_per_rev : int
        Encoder pulses per wheel revolution ``P`` (paper: 60).
    counter_bits : int
        Width ``M`` of the counter that wraps modulo ``2**M`` (paper: 16).
    powered : bool or None
        Whether the axle is driven (and braked) by a motor. The fusion prefers the
        axles declared ``False`` (free-rolling) as its reference; ``None``: not known,
        taken as driven.
    braked : bool
        Whether the axle's wheels are braked (a friction brake, or the motor's). Default
        ``True``. Under braking a braked free-rolling wheel may creep back unseen, and
        the fusion's distance bounds allow for it; declare ``False`` for an unbraked
        measuring axle (docs/fusion.md Step 2 rule 5).
    name : str
        Label used in outputs.
    signal : {"counter", "speed_mps", "speed_kmh"}
        What the log holds for this axle: raw counter values (default), or the wheel
        speed in m/s or km/h (the observer then measures speed, ALGORITHM.md §3).
    resolution : float or None
        A speed channel's resolution in the signal's units (km/h for ``speed_kmh``):
        its quantisation, variance ``resolution^2 / 12``. Required for a speed channel.
    noise_std_mps : float
        A speed channel's measurement noise beyond quantisation, m/s (default 0).

    Examples
    --------
    >>> axle = Axle(circumference_m=3.0188)
    >>> round(axle.pulse_distance_m, 6)
    0.050313
    """

    circumference_m: float = 0.0
    pulses_per_rev: int = 60
    counter_bits: int = 16
    powered: bool | None = None
    braked: bool = True
    name: str = "axle"
    signal: str = "counter"
    resolution: float | None = None
    noise_std_mps: float = 0.0

    def __post_init__(self) -> None:
        if self.signal not in SIGNALS:
            raise InputError(
                f"must be one of {', '.join(SIGNALS)}, got {self.signal!r}", field="signal"
            )
        c = self.circumference_m
        if isinstance(c, bool) or not isinstance(c, int | float) or not c == c:
            raise InputError(f"must be a number, got {c!r}", field="circumference_m")
        if self.is_speed:
            self._check_speed()
        elif self.resolution is not None:
            raise InputError(
                'only for a speed channel (signal = "speed_mps" or "speed_kmh"); a '
                "counter's resolution is one pulse",
                field="resolution",
            )
        elif self.noise_std_mps != 0.0:
            raise InputError("only for a speed channel", field="noise_std_mps")
        if not (0 < c < 100 or (self.is_speed and c == 0)):
            raise InputError(
                f"must be > 0 m (and a wheel, < 100 m), got {c}", field="circumference_m"
            )
        p = self.pulses_per_rev
        if isinstance(p, bool) or not isinstance(p, int) or p <= 0:
            raise InputError(f"must be a whole number > 0, got {p!r}", field="pulses_per_rev")
        b = self.counter_bits
        if isinstance(b, bool) or not isinstance(b, int) or not 1 <= b <= 63:
            raise InputError(
                f"must be a whole number from 1 to 63, got {b!r}", field="counter_bits"
            )
        if self.powered is not None and not isinstance(self.powered, bool):
            raise InputError(f"must be true or false, got {self.powered!r}", field="powered")
        if not isinstance(self.braked, bool):
            raise InputError(f"must be true or false, got {self.braked!r}", field="braked")

    def _check_speed(self) -> None:
        r = self.resolution
        if r is None:
            raise InputError(
                f"missing: a {self.signal} channel needs its resolution in "
                f"{self.unit_label} (e.g. 0.1)",
                field="resolution",
            )
        if (
            isinstance(r, bool)
            or not isinstance(r, int | float)
            or not (r > 0 and math.isfinite(r))
        ):
            raise InputError(
                f"must be a number > 0 ({self.unit_label}), got {r!r}", field="resolution"
            )
        if r * self.speed_unit_mps > 5.0:
            raise InputError(
                f"{r:g} {self.unit_label} is coarser than any wheel-speed signal (at most 5 m/s)",
                field="resolution",
            )
        s = self.noise_std_mps
        if (
            isinstance(s, bool)
            or not isinstance(s, int | float)
            or not (s >= 0 and math.isfinite(s))
        ):
            raise InputError(f"must be a number >= 0 (m/s), got {s!r}", field="noise_std_mps")

    @property
    def is_speed(self) -> bool:
        """True for a speed channel (``signal`` ``speed_mps`` or ``speed_kmh``)."""
        return self.signal != "counter"

    @property
    def speed_unit_mps(self) -> float:
        """m/s in one unit of the speed signal (1 for m/s, 1/3.6 for km/h)."""
        return _SPEED_UNIT_MPS.get(self.signal, 1.0)

    @property
    def unit_label(self) -> str:
        return "km/h" if self.signal == "speed_kmh" else "m/s"

    @property
    def resolution_mps(self) -> float:
        """A speed channel's resolution in m/s (0 for a counter)."""
        return 0.0 if self.resolution is None else float(self.resolution) * self.speed_unit_mps

    @property
    def speed_variance(self) -> float:
        """Variance of a speed measurement, (m/s)^2: uniform quantisation plus noise."""
        return self.resolution_mps**2 / 12.0 + float(self.noise_std_mps) ** 2

    @property
    def pulse_distance_m(self) -> float:
        """Distance of one encoder pulse ``c / P``, m."""
        return self.circumference_m / self.pulses_per_rev

    @property
    def counter_modulus(self) -> int:
        """``2**M``: the counter wraps to 0 at this value."""
        return 1 << self.counter_bits
