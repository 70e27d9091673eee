"""What the logger records: wrapping pulse counters and the accelerometer channel.

* Counter: ``floor(rolled distance / (c_true / P))`` pulses since the start, plus a
  random start value, modulo ``2**bits``. The axles file declares ``c_declared``, so a
  counter read with it over-/under-reads by ``c_declared / c_true``.
* Dead sensors: the counter holds its value; the pulses of that span are lost (the
  counter resumes from the held value, the distance it missed never comes back).
* Accelerometer: the longitudinal specific force of the car body, forward positive,
  ``a + g sin(grade) + bias + drift(t) + white noise + vibration``, where the
  vibration is a narrow-band body mode of a few Hz whose amplitude grows with speed.
  A sensor mounted backwards (``sign = -1`` in the axles file) records the negation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from slipslide.railsim.vehicle import G


@dataclass(frozen=True, kw_only=True)
class AccelerometerModel:
    """One accelerometer's errors (drawn per run).

    Parameters
    ----------
    bias_mps2 : float
        Constant bias, m/s^2.
    drift_mps2 : float
        Amplitude of the slow (thermal) drift, m/s^2, with period ``drift_period_s``.
    walk_mps2_per_sqrt_s : float
        Bias random walk, m/s^2 per sqrt(s).
    noise_mps2 : float
        White noise per sample, m/s^2 (standard deviation).
    vibration_mps2 : tuple of float
        Amplitude of each body mode at ``speed_ref_mps``, m/s^2.
    vibration_hz : tuple of float
        Frequency of each mode, Hz.
    """

    bias_mps2: float
    drift_mps2: float
    drift_period_s: float
    walk_mps2_per_sqrt_s: float
    noise_mps2: float
    vibration_mps2: tuple[float, ...]
    vibration_hz: tuple[float, ...]
    speed_ref_mps: float

    @classmethod
    def draw(cls, rng: np.random.Generator, speed_ref_mps: float) -> AccelerometerModel:
        modes = int(rng.integers(1, 3))
        return cls(
            bias_mps2=float(rng.normal(0.0, 0.05)),
            drift_mps2=float(rng.uniform(0.0, 0.02)),
            drift_period_s=float(rng.uniform(200.0, 900.0)),
            walk_mps2_per_sqrt_s=float(rng.uniform(0.0, 0.001)),
            noise_mps2=float(rng.uniform(0.01, 0.05)),
            vibration_mps2=tuple(float(rng.uniform(0.02, 0.12)) for _ in range(modes)),
            vibration_hz=tuple(float(rng.uniform(1.0, 4.0)) for _ in range(modes)),
            speed_ref_mps=speed_ref_mps,
        )

    def bias(self, time_s: NDArray[np.float64], rng: np.random.Generator) -> NDArray:
        """Bias plus drift, m/s^2, on ``time_s``."""
        dt = float(time_s[1] - time_s[0]) if time_s.size > 1 else 1.0
        phase = rng.uniform(0.0, 2.0 * np.pi)
        walk = np.cumsum(rng.standard_normal(time_s.size)) * self.walk_mps2_per_sqrt_s * np.sqrt(dt)
        drift = self.drift_mps2 * np.sin(2.0 * np.pi * time_s / self.drift_period_s + phase)
        return self.bias_mps2 + drift + walk

    def measure(
        self,
        time_s: NDArray[np.float64],
        accel_mps2: NDArray[np.float64],
        sin_grade: NDArray[np.float64],
        speed_mps: NDArray[np.float64],
        bias_mps2: NDArray[np.float64],
        rng: np.random.Generator,
    ) -> NDArray[np.float64]:
        """The specific force the sensor records, m/s^2 (forward positive)."""
        dt = float(time_s[1] - time_s[0]) if time_s.size > 1 else 1.0
        out = accel_mps2 + G * sin_grade + bias_mps2
        out = out + self.noise_mps2 * rng.standard_normal(time_s.size)
        level = np.clip(speed_mps / self.speed_ref_mps, 0.0, 1.5)
        for amp, hz in zip(self.vibration_mps2, self.vibration_hz, strict=True):
            # a lightly damped body mode: the phase wanders, so the line has a width
            wander = np.cumsum(rng.standard_normal(time_s.size)) * 0.3 * np.sqrt(dt)
            out = out + amp * level * np.sin(2.0 * np.pi * hz * time_s + wander)
        return out


def counter_values(
    rolled_m: NDArray[np.float64],
    circumference_true_m: float,
    pulses_per_rev: int,
    counter_bits: int,
    start: int,
    dead: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Raw counter values and the pulses counted so far (before the wrap).

    Parameters
    ----------
    rolled_m : ndarray
        Distance the wheel tread has rolled, m (non-decreasing).
    dead : ndarray of bool, optional
        Samples where the sensor reads nothing: the counter holds.

    Returns
    -------
    raw : ndarray of int64
        ``(start + counted) mod 2**bits``.
    counted : ndarray of int64
        Pulses counted since the start (lost ones excluded).

    Examples
    --------
    >>> raw, n = counter_values(np.array([0.0, 0.5, 1.0, 1.5]), 1.0, 4, 2, start=3)
    >>> raw.tolist(), n.tolist()
    ([3, 1, 3, 1], [0, 2, 4, 6])
    """
    pulses = np.floor(rolled_m * pulses_per_rev / circumference_true_m + 1e-9).astype(np.int64)
    if dead is not None and dead.any():
        step = np.diff(pulses, prepend=pulses[:1])
        step[dead] = 0
        pulses = np.cumsum(step)
    raw = (start + pulses) % (1 << counter_bits)
    return raw.astype(np.int64), pulses
