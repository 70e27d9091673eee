"""Result types of a compensation run: :class:`AxleResult` and :class:`Event`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from slipslide.axle import Axle
from slipslide.codes import Reason
from slipslide.settings import Settings

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure


def _doc(text: str, **metadata: Any) -> dict[str, Any]:
    return {"doc": text, **metadata}


@dataclass(frozen=True, kw_only=True)
class Event:
    """One identified slip/slide interval ``[k1, k2]`` (ALGORITHM.md §4).

    Each field is declared once, here, with its documentation in ``metadata["doc"]``.
    The fields with ``metadata["record"]`` are the compiled engine's event record
    (:data:`slipslide.engine.layout.EVENT` is built from them, and
    :meth:`from_record` reads them back by name); those with ``metadata["column"]`` are
    the columns of the events file, in this order. A new field is one line here (and the
    line of the kernel that computes it).
    """

    start_index: int = field(metadata=_doc("``k1``, sample index.", record="i8"))
    end_index: int = field(metadata=_doc("``k2``, sample index.", record="i8"))
    decided_index: int = field(
        metadata=_doc(
            "Sample at which the interval closed and was decided (``>= k2``); a streaming "
            "unit reports the correction from this sample on.",
            record="i8",
        )
    )
    start_s: float = field(metadata=_doc("Time of ``k1``, s.", column=True))
    end_s: float = field(metadata=_doc("Time of ``k2``, s.", column=True))
    duration_s: float = field(metadata=_doc("``end_s - start_s``, s.", column=True))
    accepted: bool = field(
        metadata=_doc("Whether the speed was replaced and the distance corrected.", column=True)
    )
    correction_m: float = field(
        metadata=_doc(
            "``T * sum(vc - v)`` over ``[k1, k2)``: the distance correction, m (applied "
            "only when accepted).",
            record="f8",
            column=True,
        )
    )
    reason: Reason = field(
        metadata=_doc(
            "Why the interval was refused (:class:`~slipslide.codes.Reason`; "
            "``Reason.ACCEPTED`` when accepted). The events file writes ``reason.text``.",
            record="i8",
            column=True,
        )
    )
    slope_mps2: float = field(
        metadata=_doc(
            "Slope of the candidate ``(v(k2) - v(k1)) / (k2 - k1) T``, m/s^2.", record="f8"
        )
    )
    reference_mps2: float = field(
        metadata=_doc("The acceleration the slope is compared with (Step 5), m/s^2.", record="f8")
    )
    tolerance_mps2: float = field(metadata=_doc("``eps3`` for this duration, m/s^2.", record="f8"))
    start_accel_mps2: float = field(
        default=float("nan"),
        metadata=_doc(
            "Mean acceleration over the ``end_average_s`` up to ``k1`` (the Hermite "
            "candidate's start slope), m/s^2.",
            record="f8",
        ),
    )
    end_accel_mps2: float = field(
        default=float("nan"),
        metadata=_doc("The same up to ``k2``, m/s^2.", record="f8"),
    )
    reference_axle: str = field(
        default="",
        metadata=_doc(
            "The axle whose speed replaced this interval after Step 5 refused it "
            "(``Settings.reference_axle``); empty when the axle's own candidate was used.",
            column=True,
        ),
    )

    @classmethod
    def from_record(cls, record: Any, sample_rate_hz: float, start_time_s: float) -> Event:
        """The event of one engine record (a row of :data:`slipslide.engine.layout.EVENT`)."""
        values: dict[str, Any] = {name: record[name].item() for name in _RECORD_FIELDS}
        reason = Reason(values.pop("reason"))
        k1, k2 = values["start_index"], values["end_index"]
        T = 1.0 / sample_rate_hz
        return cls(
            **values,
            reason=reason,
            accepted=reason == Reason.ACCEPTED,
            # the samples' times (51.16 s, not 51.160000000000004: k * T in floating point)
            start_s=round(start_time_s + k1 * T, 9),
            end_s=round(start_time_s + k2 * T, 9),
            duration_s=round((k2 - k1) * T, 9),
        )

    @classmethod
    def columns(cls) -> tuple[str, ...]:
        """The fields written to the events file, in order."""
        return _COLUMN_FIELDS

    def as_dict(self) -> dict[str, Any]:
        """The events file's fields of this event (``reason`` as its text)."""
        row: dict[str, Any] = {name: getattr(self, name) for name in _COLUMN_FIELDS}
        row["reason"] = self.reason.text
        return row


_RECORD_FIELDS = tuple(f.name for f in fields(Event) if "record" in f.metadata)
_COLUMN_FIELDS = tuple(f.name for f in fields(Event) if f.metadata.get("column"))


#: The per-sample array fields of :class:`AxleResult`.
ARRAY_FIELDS = (
    "distance_m",
    "distance_online_m",
    "distance_raw_m",
    "speed_mps",
    "speed_raw_mps",
    "accel_mps2",
    "accel_std_mps2",
    "slip",
)


@dataclass(frozen=True, kw_only=True, eq=False)
class AxleResult:
    """Speed, acceleration and distance of one axle, raw and compensated.

    Attributes
    ----------
    distance_m : ndarray
        Compensated distance since the first sample, m: the Euler integral of the
        compensated speed, i.e. re-integrated from ``k1`` over each accepted interval
        (the paper's Step 6, ALGORITHM.md §4), so the error falls over the interval
        itself, not only after it. For ``method="truncation"`` the baseline's distance.
    distance_online_m : ndarray
        What an onboard unit reports (:class:`~slipslide.Odometer`): the encoder-side
        Euler integral plus each accepted correction from the sample at which its
        interval was decided (about one window after it ended). Equal to
        ``distance_m`` from each decided sample on.
    distance_raw_m : ndarray
        Euler integral of the observer speed, uncompensated, m.
    speed_mps : ndarray
        Compensated speed (accepted intervals replaced by their line), m/s.
    speed_raw_mps : ndarray
        Observer speed, m/s.
    accel_mps2 : ndarray
        Observer acceleration, m/s^2.
    accel_std_mps2 : ndarray
        Rolling standard deviation of the acceleration over the window, m/s^2.
    slip : ndarray of uint8
        1 inside an identified interval (accepted or not), else 0.
    events : list of Event
        The identified intervals in order.
    spikes : ndarray of int64
        Samples whose counter value was a one-sample spike, held at the last good count.
    sample_rate_hz : float
    start_time_s : float
        Time of sample 0, s.
    axle : Axle
    settings : Settings
    """

    distance_m: NDArray[np.float64]
    distance_online_m: NDArray[np.float64]
    distance_raw_m: NDArray[np.float64]
    speed_mps: NDArray[np.float64]
    speed_raw_mps: NDArray[np.float64]
    accel_mps2: NDArray[np.float64]
    accel_std_mps2: NDArray[np.float64]
    slip: NDArray[np.uint8]
    events: list[Event] = field(default_factory=list)
    spikes: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    sample_rate_hz: float = 100.0
    start_time_s: float = 0.0
    axle: Axle | None = None
    settings: Settings = field(default_factory=Settings)

    @property
    def time_s(self) -> NDArray[np.float64]:
        """Sample times, s."""
        return self.start_time_s + np.arange(self.distance_m.size) / self.sample_rate_hz

    @property
    def total_correction_m(self) -> float:
        """Sum of the accepted corrections, m."""
        return float(sum(e.correction_m for e in self.events if e.accepted))

    def summary(self) -> dict[str, Any]:
        """Per-axle figures for the command line's summary."""
        accepted = [e for e in self.events if e.accepted]
        return {
            "samples": int(self.distance_m.size),
            "duration_s": float(self.distance_m.size / self.sample_rate_hz),
            "distance_raw_m": float(self.distance_raw_m[-1]) if self.distance_m.size else 0.0,
            "distance_m": float(self.distance_m[-1]) if self.distance_m.size else 0.0,
            "intervals": len(self.events),
            "accepted": len(accepted),
            "refused": len(self.events) - len(accepted),
            # what the method changed by the end (the paper's: its accepted corrections;
            # truncation has no intervals)
            "correction_m": (
                float(self.distance_m[-1] - self.distance_raw_m[-1])
                if self.distance_m.size
                else 0.0
            ),
            "spikes": int(self.spikes.size),
            "method": self.settings.method,
        }

    def plot(self, truth: Any = None) -> Figure:
        """Speed, acceleration with the deviation, and the intervals (matplotlib figure)."""
        from slipslide import plotting

        return plotting.plot_axle(self, truth=truth)


def output_columns(time_s: Any, results: Mapping[str, Any]) -> dict[str, Any]:
    """The documented output columns: ``time_s`` and six per axle."""
    columns: dict[str, Any] = {"time_s": time_s}
    for name, r in results.items():
        columns[f"{name}_distance_m"] = r.distance_m
        columns[f"{name}_distance_raw_m"] = r.distance_raw_m
        columns[f"{name}_speed_mps"] = r.speed_mps
        columns[f"{name}_speed_raw_mps"] = r.speed_raw_mps
        columns[f"{name}_accel_mps2"] = r.accel_mps2
        columns[f"{name}_slip"] = r.slip
    return columns


def event_columns(results: Mapping[str, Any]) -> dict[str, Any]:
    """One row per identified interval of every axle (the ``--events`` file): the axle and
    the fields of :meth:`slipslide.result.Event.columns`."""
    rows = [(name, e.as_dict()) for name, r in results.items() for e in r.events]
    columns: dict[str, Any] = {"axle": [n for n, _ in rows]}
    for name in Event.columns():
        columns[name] = [row[name] for _, row in rows]
    return columns
