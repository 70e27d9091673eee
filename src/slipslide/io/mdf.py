"""ASAM MDF4 logs (``.mf4``, ``.mdf``), the format of vehicle data loggers, via asammdf.

asammdf is an optional extra (``pip install "slipslide[mdf]"``). Each axle is a channel
named as the axle (or as its ``column`` in the axles file); the time is the channels'
master (time) channel, s. Counter channels must share one time base (one channel
group, or groups logged at the same instants): counters from different rasters would
need resampling, which a raw counter does not survive. Speed channels (``signal =
"speed_mps"`` or ``"speed_kmh"``, a log of speed channels only) may each have their own
time stamps, as bus messages do: they are read as one message stream
(:func:`read_mdf_messages`; by chunks :func:`mdf_message_batches`) and put on a grid as
a CSV export of them would be.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from slipslide.errors import InputError


def _open(path: Path) -> Any:
    file = str(path)
    try:
        from asammdf import MDF
    except ImportError:
        raise InputError(
            'reading MDF4 needs asammdf: pip install "slipslide[mdf]" (or pip install asammdf)',
            file=file,
        ) from None
    try:
        return MDF(str(path))
    except Exception as exc:  # asammdf raises many kinds on a file that is not MDF
        raise InputError(f"not a readable MDF file: {exc}", file=file) from None


def _locate(mdf: Any, name: str, file: str) -> tuple[int, int]:
    """The group and index of one named channel, refused when missing or ambiguous."""
    where = mdf.channels_db.get(name, ())
    if not where:
        known = sorted(mdf.channels_db)
        raise InputError(
            f"no channel for this axle (channels: {', '.join(known)})", file=file, field=name
        )
    if len(where) > 1:
        raise InputError(
            f"{len(where)} channels have this name (groups "
            f"{', '.join(str(g) for g, _ in where)}): which one is meant is ambiguous",
            file=file,
            field=name,
        )
    group, index = where[0]
    return int(group), int(index)


def _signal(
    mdf: Any, name: str, file: str, *, raw: bool, records: tuple[int, int] | None = None
) -> tuple[NDArray, NDArray]:
    """The time stamps (s) and samples of one named channel (``records``: only
    ``(offset, count)`` of them), refused when missing, ambiguous or not a channel of
    single values."""
    group, index = _locate(mdf, name, file)
    if records is None:
        signal = mdf.get(group=group, index=index, raw=raw)
    else:
        signal = mdf.get(
            group=group, index=index, raw=raw, record_offset=records[0], record_count=records[1]
        )
    stamps = np.asarray(signal.timestamps, dtype=np.float64)
    samples = np.asarray(signal.samples)
    if samples.ndim != 1:
        raise InputError("is not a channel of single values", file=file, field=name)
    return stamps, samples


def read_mdf_channels(
    path: Path, channels: list[str]
) -> tuple[NDArray[np.float64], dict[str, NDArray]]:
    """The shared time (s) and the raw samples of ``channels`` of an MDF file (counters:
    they must share one time base)."""
    file = str(path)
    mdf = _open(path)
    try:
        time: NDArray[np.float64] | None = None
        first = ""
        out: dict[str, NDArray] = {}
        for name in channels:
            stamps, samples = _signal(mdf, name, file, raw=True)
            if time is None:
                time, first = stamps, name
            elif stamps.shape != time.shape or not np.array_equal(stamps, time):
                raise _other_times(name, first, file)
            out[name] = samples
    finally:
        mdf.close()
    assert time is not None
    return time, out


def _other_times(name: str, first: str, file: str) -> InputError:
    return InputError(
        f"is sampled at other times than channel '{first}': the counters must share one time base",
        file=file,
        field=name,
    )


def mdf_batches(
    path: Path, channels: list[str], records: int
) -> Iterator[tuple[NDArray[np.float64], dict[str, NDArray]]]:
    """The shared time (s) and the raw samples of ``channels`` (counters) ``records`` at a
    time, as :func:`read_mdf_channels` reads them whole: each channel located (missing or
    ambiguous: refused) before the first batch, its records counted against the first
    channel's, and each batch's time stamps compared (asammdf reads a range of records,
    ``MDF.get(record_offset=, record_count=)``, from the data blocks it lies in)."""
    file = str(path)
    mdf = _open(path)
    try:
        where = {name: _locate(mdf, name, file) for name in channels}
        cycles = {n: int(mdf.groups[g].channel_group.cycles_nr) for n, (g, _) in where.items()}
        first = channels[0]
        for name in channels[1:]:
            if cycles[name] != cycles[first]:
                raise _other_times(name, first, file)
        for a in range(0, cycles[first], records):
            span = (a, min(records, cycles[first] - a))
            time: NDArray[np.float64] | None = None
            out: dict[str, NDArray] = {}
            for name in channels:
                stamps, samples = _signal(mdf, name, file, raw=True, records=span)
                if time is None:
                    time = stamps
                elif stamps.shape != time.shape or not np.array_equal(stamps, time):
                    raise _other_times(name, first, file)
                out[name] = samples
            assert time is not None
            yield time, out
    finally:
        mdf.close()


def read_mdf_messages(
    path: Path, channels: list[str]
) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """Speed channels of an MDF file as one message stream: every sample of every channel
    is a row, in time order (a channel's own samples keep their order among equal times),
    with that channel's physical value (asammdf applies the channel's conversion) and NaN
    in the other channels, as a CSV export of a bus log has them. Each channel keeps its
    own time stamps: :mod:`slipslide.io.speeds` puts them on a grid."""
    file = str(path)
    mdf = _open(path)
    try:
        read = [_signal(mdf, name, file, raw=False) for name in channels]
    finally:
        mdf.close()
    for name, (_, samples) in zip(channels, read, strict=True):
        if samples.dtype.kind not in "iuf":
            raise InputError(f"holds {samples.dtype} values, not numbers", file=file, field=name)
    time = np.concatenate([stamps for stamps, _ in read])
    order = np.argsort(time, kind="stable")
    out: dict[str, NDArray[np.float64]] = {}
    start = 0
    for name, (stamps, samples) in zip(channels, read, strict=True):
        column = np.full(time.size, np.nan)
        column[start : start + stamps.size] = samples.astype(np.float64)
        out[name] = column[order]
        start += stamps.size
    return time[order], out


class ChannelOutOfOrder(Exception):
    """A channel's own time stamps go back: only the whole stream's sort takes them."""


def mdf_message_batches(
    path: Path, channels: list[str], records: int
) -> Iterator[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """:func:`read_mdf_messages`'s stream a batch at a time: its time and values (rows x
    ``channels``, NaN in the other channels' rows), in the same order, merged from each
    channel's own time stamps read ``records`` at a time (``MDF.get(record_offset=,
    record_count=)``). Each channel's stamps must go forwards (equal ones keep their
    order); :class:`ChannelOutOfOrder` when not. Raises :class:`InputError` for a channel
    missing, ambiguous or not of numbers (as :func:`read_mdf_messages`, possibly another
    first)."""
    file = str(path)
    mdf = _open(path)
    k = len(channels)
    try:
        where = [_locate(mdf, name, file) for name in channels]
        cycles = [int(mdf.groups[g].channel_group.cycles_nr) for g, _ in where]
        done = [0] * k
        stamps: list[NDArray[np.float64]] = [np.zeros(0)] * k
        values: list[NDArray[np.float64]] = [np.zeros(0)] * k

        def fetch(c: int) -> None:
            span = (done[c], min(records, cycles[c] - done[c]))
            t, v = _signal(mdf, channels[c], file, raw=False, records=span)
            if v.dtype.kind not in "iuf":
                raise InputError(
                    f"holds {v.dtype} values, not numbers", file=file, field=channels[c]
                )
            t = np.concatenate([stamps[c], t])
            if np.any(np.diff(t) < 0):
                raise ChannelOutOfOrder(channels[c])
            stamps[c], values[c] = t, np.concatenate([values[c], v.astype(np.float64)])
            done[c] += span[1]

        while True:
            for c in range(k):
                if not stamps[c].size and done[c] < cycles[c]:
                    fetch(c)
            unread = [c for c in range(k) if done[c] < cycles[c]]
            # every message before ``bound`` is read (each channel's own go forwards)
            bound = min((float(stamps[c][-1]) for c in unread), default=np.inf)
            take = [int(np.searchsorted(stamps[c], bound, side="left")) for c in range(k)]
            if sum(take):
                yield _merged(stamps, values, take)
                for c in range(k):
                    stamps[c], values[c] = stamps[c][take[c] :], values[c][take[c] :]
            if not unread:
                return
            for c in unread:
                if float(stamps[c][-1]) == bound:
                    fetch(c)
    finally:
        mdf.close()


def _merged(
    stamps: list[NDArray[np.float64]], values: list[NDArray[np.float64]], take: list[int]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The first ``take[c]`` messages of each channel ``c`` as rows in time order, as
    :func:`read_mdf_messages` orders them (a stable sort of the channels one after the
    other)."""
    time = np.concatenate([s[:m] for s, m in zip(stamps, take, strict=True)])
    order = np.argsort(time, kind="stable")
    out = np.full((time.size, len(take)), np.nan)
    start = 0
    for c, m in enumerate(take):
        out[start : start + m, c] = values[c][:m]
        start += m
    return time[order], out[order]
