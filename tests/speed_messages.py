"""Speed-message logs for the speed-channel tests: what a logger of the train bus writes.

Each axle's wheel speed, in km/h rounded to the channel's resolution, as messages at
irregular times (every 50-100 ms: 10-20 Hz, timestamps not on any grid), merged into one
stream (a row per message, the other channels' cells empty), with gaps and a backlog of
messages at the start that all carry nearly the same time (a logger flushing its buffer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, kw_only=True)
class MessageLog:
    """The rows of a merged stream: ``time_s`` and one column per axle (NaN: empty)."""

    time_s: NDArray[np.float64]
    columns: dict[str, NDArray[np.float64]]
    backlog_rows: int

    def write_csv(self, path: str, *, epoch: float = 0.0) -> None:
        names = list(self.columns)
        with open(path, "w") as fh:
            fh.write(",".join(["time_s", *names]) + "\n")
            for k, t in enumerate(self.time_s):
                cells = [
                    "" if np.isnan(self.columns[n][k]) else f"{self.columns[n][k]:.1f}"
                    for n in names
                ]
                fh.write(f"{t + epoch:.4f}," + ",".join(cells) + "\n")


def message_times(
    rng: np.random.Generator,
    start_s: float,
    end_s: float,
    *,
    gaps: tuple[tuple[float, float], ...] = (),
    min_interval_s: float = 0.05,
    max_interval_s: float = 0.1,
) -> NDArray[np.float64]:
    """Times of one channel's messages: intervals uniform in ``[min, max]``, minus gaps."""
    n = int((end_s - start_s) / min_interval_s) + 2
    t = start_s + np.cumsum(rng.uniform(min_interval_s, max_interval_s, n))
    t = t[t < end_s]
    for a, b in gaps:
        t = t[(t < a) | (t > b)]
    return t


def speed_messages(
    rng: np.random.Generator,
    truth_t: NDArray[np.float64],
    speeds_mps: dict[str, NDArray[np.float64]],
    *,
    resolution_kmh: float = 0.1,
    gaps: tuple[tuple[float, float], ...] = (),
    backlog: int = 30,
) -> MessageLog:
    """Messages of every channel from speeds sampled on ``truth_t`` (linear in between)."""
    rows_t: list[NDArray[np.float64]] = []
    rows_c: list[NDArray[np.int64]] = []
    values: list[NDArray[np.float64]] = []
    names = list(speeds_mps)
    first = float(truth_t[0]) + 0.3
    for j, name in enumerate(names):
        t = message_times(rng, first + 0.01 * j, float(truth_t[-1]), gaps=gaps)
        v = np.interp(t, truth_t, speeds_mps[name]) * 3.6
        rows_t.append(t)
        rows_c.append(np.full(t.size, j))
        values.append(np.round(v / resolution_kmh) * resolution_kmh)
    t = np.concatenate(rows_t)
    c = np.concatenate(rows_c)
    v = np.concatenate(values)
    order = np.argsort(t, kind="stable")
    t, c, v = t[order], c[order], v[order]
    # the backlog: buffered messages (the train at rest) flushed at nearly one time, two
    # of them with the same time, before the live stream
    flush = first - 0.05
    bt = flush + 1e-4 * np.arange(backlog)
    if backlog > 3:
        bt[3] = bt[2]
    bc = np.arange(backlog) % len(names)
    bv = np.zeros(backlog)
    t = np.concatenate([bt, t])
    c = np.concatenate([bc, c])
    v = np.concatenate([bv, v])
    columns = {}
    for j, name in enumerate(names):
        col = np.full(t.size, np.nan)
        col[c == j] = v[c == j]
        columns[name] = col
    return MessageLog(time_s=t, columns=columns, backlog_rows=backlog)
