"""A longitudinal accelerometer on the train body: specific force, bias, noise, vibration.

An accelerometer fixed to the car body measures the *specific force* along the track,
not the train's acceleration: on a grade of angle ``theta`` (``tan theta = grade / 100``,
positive uphill) a train at rest reads ``+g sin theta``. Forward positive, the reading is

    f = a + g sin(theta(x_s)) + b0 + b(t) + n + vib(v, t)

(ALGORITHM.md section 8, "Accelerometer input") with

* ``a`` the train's acceleration, as the mean over the sample period that ends at the
  sample time, ``(v_k - v_{k-1}) / T`` (an integrate-and-dump sensor: what a causal
  filter integrates from the previous row to this one); the first row has ``a = 0``;
* ``theta(x_s)`` the grade at the sensor's own position ``x_s`` (``position_m`` behind the
  train's front, like the axles);
* ``b0`` a constant bias drawn per run, ``N(0, bias_std_mps2)``;
* ``b(t)`` a slow drift: an Ornstein-Uhlenbeck process with time constant
  ``drift_time_constant_s`` and stationary standard deviation ``drift_std_mps2``,
  discretised exactly per sample, starting from its stationary distribution;
* ``n`` white noise, ``N(0, noise_std_mps2)`` per sample (at the log's rate);
* ``vib`` body vibration: 1 to ``vibration_components`` sinusoids with frequencies uniform in
  ``[vibration_min_hz, vibration_max_hz]``, random phases, amplitudes summing to
  ``vibration_amplitude_mps2 * min(v / vibration_reference_speed_mps, 2)`` (it grows with
  speed and is zero at rest), each averaged over the sample period like ``a``.

``sign = -1`` is a sensor mounted backwards: the log holds ``-f`` and the axles file says
``sign = -1``. Typical MEMS values (bias instability of 0.1-3 mg, noise of some tens of
mm/s^2 at 100 Hz) set the defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from slipslide.errors import InputError
from slipslide.sim.train import G


@dataclass(frozen=True, kw_only=True)
class AccelerometerSettings:
    """The train body's longitudinal accelerometer (scenario table ``[accelerometer]``).

    Attributes
    ----------
    enabled : bool
        Whether the run has an accelerometer (log column ``accel_mps2``).
    position_m : float
        Behind the train's front, m (on the leading locomotive by default).
    sign : int
        1, or -1 for a sensor mounted backwards.
    bias_std_mps2 : float
        Standard deviation of the constant bias drawn per run, m/s^2.
    drift_std_mps2, drift_time_constant_s : float
        Stationary standard deviation (m/s^2) and time constant (s) of the slow drift.
    noise_std_mps2 : float
        White noise per sample, m/s^2.
    vibration_amplitude_mps2, vibration_reference_speed_mps : float
        Summed amplitude of the vibration at the reference speed, m/s^2 and m/s.
    vibration_components : int
        At most this many sinusoids (1 to it, drawn per run).
    vibration_min_hz, vibration_max_hz : float
        Frequency range of the sinusoids, Hz.
    """

    enabled: bool = True
    position_m: float = 10.0
    sign: int = 1
    bias_std_mps2: float = 0.03
    drift_std_mps2: float = 0.01
    drift_time_constant_s: float = 300.0
    noise_std_mps2: float = 0.03
    vibration_amplitude_mps2: float = 0.05
    vibration_reference_speed_mps: float = 10.0
    vibration_components: int = 3
    vibration_min_hz: float = 2.0
    vibration_max_hz: float = 8.0

    def __post_init__(self) -> None:
        where = "accelerometer"
        if not isinstance(self.enabled, bool):
            raise InputError("must be true or false", field=f"{where}.enabled")
        if isinstance(self.sign, bool) or self.sign not in (1, -1):
            raise InputError(f"must be 1 or -1, got {self.sign!r}", field=f"{where}.sign")
        for name in (
            "position_m",
            "bias_std_mps2",
            "drift_std_mps2",
            "noise_std_mps2",
            "vibration_amplitude_mps2",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value >= 0 and math.isfinite(value)):
                raise InputError(f"must be a number >= 0, got {value!r}", field=f"{where}.{name}")
        for name in ("drift_time_constant_s", "vibration_reference_speed_mps"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0 and math.isfinite(value)):
                raise InputError(f"must be a number > 0, got {value!r}", field=f"{where}.{name}")
        if not (isinstance(self.vibration_components, int) and self.vibration_components >= 1):
            raise InputError("must be a whole number >= 1", field=f"{where}.vibration_components")
        if not 0 < self.vibration_min_hz <= self.vibration_max_hz:
            raise InputError(
                "need 0 < vibration_min_hz <= vibration_max_hz", field=f"{where}.vibration_min_hz"
            )


@dataclass(frozen=True, kw_only=True, eq=False)
class AccelerometerTruth:
    """The accelerometer's reading and its parts, at every nominal sample time.

    Attributes
    ----------
    reading_mps2 : ndarray
        What the sensor writes (``sign`` applied), m/s^2.
    specific_force_mps2 : ndarray
        Noise-free, bias-free specific force at the sensor, forward positive, m/s^2.
    bias_mps2 : ndarray
        Constant bias plus drift, m/s^2.
    grade_percent : ndarray
        Grade at the sensor's position, per cent (positive uphill).
    """

    reading_mps2: NDArray[np.float64]
    specific_force_mps2: NDArray[np.float64]
    bias_mps2: NDArray[np.float64]
    grade_percent: NDArray[np.float64]


def ornstein_uhlenbeck(
    n: int, dt_s: float, std: float, time_constant_s: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """A stationary Ornstein-Uhlenbeck sequence, discretised exactly with step ``dt_s``."""
    if std == 0 or n == 0:
        return np.zeros(n)
    phi = math.exp(-dt_s / time_constant_s)
    shocks = rng.standard_normal(n) * (std * math.sqrt(1.0 - phi * phi))
    shocks[0] = std * rng.standard_normal()
    # x_k = phi x_{k-1} + e_k, x_0 = e_0 drawn from the stationary distribution: what
    # scipy.signal.lfilter([1], [1, -phi], shocks) gives, bit for bit (its transposed
    # direct form adds an exact 0 * e_k), without importing scipy.signal (a second)
    out = np.empty(n)
    x = 0.0
    for k, e in enumerate(shocks.tolist()):
        x = phi * x + e
        out[k] = x
    return out


def accelerometer_readings(
    settings: AccelerometerSettings,
    time_s: NDArray[np.float64],
    speed_mps: NDArray[np.float64],
    grade_percent: NDArray[np.float64],
    rng: np.random.Generator,
) -> AccelerometerTruth:
    """The accelerometer channel at the nominal sample times (every draw from ``rng``).

    Parameters
    ----------
    settings : AccelerometerSettings
    time_s : ndarray
        Nominal sample times ``k T``, s.
    speed_mps : ndarray
        True train speed at ``time_s``, m/s.
    grade_percent : ndarray
        Grade at the sensor's position at ``time_s``, per cent.
    rng : numpy.random.Generator
    """
    s = settings
    n = time_s.size
    T = float(time_s[1] - time_s[0]) if n > 1 else 0.01
    accel = np.zeros(n)
    accel[1:] = np.diff(speed_mps) / T
    theta = np.arctan(grade_percent / 100.0)
    force = accel + G * np.sin(theta)
    bias = s.bias_std_mps2 * rng.standard_normal() + ornstein_uhlenbeck(
        n, T, s.drift_std_mps2, s.drift_time_constant_s, rng
    )
    noise = s.noise_std_mps2 * rng.standard_normal(n)
    count = int(rng.integers(1, s.vibration_components + 1))
    freqs = rng.uniform(s.vibration_min_hz, s.vibration_max_hz, count)
    phases = rng.uniform(0.0, 2.0 * math.pi, count)
    weights = rng.uniform(0.5, 1.0, count)
    weights /= weights.sum()
    level = s.vibration_amplitude_mps2 * np.minimum(speed_mps / s.vibration_reference_speed_mps, 2)
    vib = np.zeros(n)
    for f, p, w in zip(freqs, phases, weights, strict=True):
        omega = 2.0 * math.pi * f
        # mean of sin(omega t + p) over (t - T, t]
        vib += w * (np.cos(omega * (time_s - T) + p) - np.cos(omega * time_s + p)) / (omega * T)
    vib *= level
    reading = s.sign * (force + bias + noise + vib)
    return AccelerometerTruth(
        reading_mps2=reading,
        specific_force_mps2=force,
        bias_mps2=bias,
        grade_percent=np.asarray(grade_percent, dtype=np.float64),
    )
