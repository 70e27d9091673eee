"""ASAM MDF4 logs (``.mf4``, ``.mdf``), the format of vehicle data loggers, via asammdf.

asammdf is an optional extra (``pip install "slipslide[mdf]"``). Each axle is a channel
named as the axle (or as its ``column`` in the axles file); the time is the channels'
master (time) channel, s. The axles' channels must share one time base (one channel
group, or groups logged at the same instants): counters from different rasters would
need resampling, which a raw counter does not survive.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slipslide.errors import InputError


def read_mdf_channels(
    path: Path, channels: list[str]
) -> tuple[NDArray[np.float64], dict[str, NDArray]]:
    """The shared time (s) and the samples of ``channels`` of an MDF file."""
    file = str(path)
    try:
        from asammdf import MDF
    except ImportError:
        raise InputError(
            'reading MDF4 needs asammdf: pip install "slipslide[mdf]" (or pip install asammdf)',
            file=file,
        ) from None
    try:
        mdf = MDF(str(path))
    except Exception as exc:  # asammdf raises many kinds on a file that is not MDF
        raise InputError(f"not a readable MDF file: {exc}", file=file) from None
    try:
        known = list(mdf.channels_db)
        time: NDArray[np.float64] | None = None
        first = ""
        out: dict[str, NDArray] = {}
        for name in channels:
            where = mdf.channels_db.get(name, ())
            if not where:
                raise InputError(
                    f"no channel for this axle (channels: {', '.join(sorted(known))})",
                    file=file,
                    field=name,
                )
            if len(where) > 1:
                raise InputError(
                    f"{len(where)} channels have this name (groups "
                    f"{', '.join(str(g) for g, _ in where)}): which one is meant is ambiguous",
                    file=file,
                    field=name,
                )
            signal = mdf.get(name, raw=True)
            stamps = np.asarray(signal.timestamps, dtype=np.float64)
            samples = np.asarray(signal.samples)
            if samples.ndim != 1:
                raise InputError("is not a channel of single values", file=file, field=name)
            if time is None:
                time, first = stamps, name
            elif stamps.shape != time.shape or not np.array_equal(stamps, time):
                raise InputError(
                    f"is sampled at other times than channel '{first}': the counters must "
                    "share one time base",
                    file=file,
                    field=name,
                )
            out[name] = samples
    finally:
        mdf.close()
    assert time is not None
    return time, out
