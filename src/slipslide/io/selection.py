"""Exact order statistics of a long stream of numbers, in bounded memory.

:func:`order_statistics` finds the values at given ranks (0-based, ascending) among the
numbers a re-iterable source yields a chunk at a time, by a radix selection on their
float64 bit patterns (mapped so that they sort as the numbers do): each pass over the
source counts, within the bucket found so far, the numbers by their next
:data:`BITS` bits, until the bucket holds at most :data:`SMALL` numbers, which one more
pass keeps and partitions. A rank's value is exactly the element ``np.partition`` puts
there, so :func:`median` and :func:`percentile` equal ``np.median`` and
``np.percentile`` (its default, linear method) bit for bit (the tests compare them).
Memory: a chunk, ``2 ** BITS`` counts per bucket searched and at most :data:`SMALL`
numbers kept. NaN is not expected (the callers select finite steps).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: Bits of the pattern a pass counts by.
BITS = 16
#: A bucket of at most this many numbers is kept and partitioned (8 MB).
SMALL = 1 << 20

_TOP = np.uint64(1 << 63)
_WIDTH = 64


def _keys(x: NDArray[np.float64]) -> NDArray[np.uint64]:
    """Unsigned integers that sort as ``x`` does (negative numbers' bits flipped)."""
    u = np.ascontiguousarray(x, dtype=np.float64).view(np.uint64)
    return np.where(u & _TOP, ~u, u | _TOP)


def _value(key: int) -> float:
    u = np.uint64(key)
    u = u ^ _TOP if u & _TOP else ~u
    return float(np.array([u], np.uint64).view(np.float64)[0])


@dataclass
class _Search:
    """One rank being searched: the key's ``fixed`` high bits are ``prefix``, ``rank`` is
    counted within that bucket, which holds ``size`` numbers."""

    stat: int
    rank: int
    prefix: int = 0
    fixed: int = 0
    size: int = -1  # unknown before the first pass
    value: float | None = None

    def inside(self, keys: NDArray[np.uint64]) -> NDArray[np.uint64]:
        if self.fixed == 0:
            return keys
        return keys[(keys >> np.uint64(_WIDTH - self.fixed)) == np.uint64(self.prefix)]


def order_statistics(
    source: Callable[[], Iterable[Sequence[NDArray[np.float64]]]],
    ranks: Sequence[Callable[[int], Sequence[int]]],
) -> list[tuple[int, list[float]]]:
    """The values at some ranks of several streams of numbers, each pass one re-reading.

    Parameters
    ----------
    source : callable
        Each call starts a pass: an iterable of chunks, each a sequence of one array per
        statistic (the numbers of that chunk).
    ranks : sequence of callables
        Per statistic, the ranks wanted (0-based, each below the count) given its count.

    Returns
    -------
    list of (int, list of float)
        Per statistic its count and the values at its ranks.
    """
    k = len(ranks)
    first = [np.zeros(1 << BITS, np.int64) for _ in range(k)]
    for chunk in source():
        for s, x in enumerate(chunk):
            if x.size:
                top = _keys(x) >> np.uint64(_WIDTH - BITS)
                first[s] += np.bincount(top.astype(np.int64), minlength=1 << BITS)
    counts = [int(c.sum()) for c in first]
    searches = [_Search(s, int(r)) for s in range(k) for r in ranks[s](counts[s])]
    for search in searches:
        _narrow(search, first[search.stat])
    while True:
        open_ = [x for x in searches if x.value is None]
        if not open_:
            break
        _one_pass(source, open_)
    out: list[tuple[int, list[float]]] = [(counts[s], []) for s in range(k)]
    for search in searches:
        assert search.value is not None
        out[search.stat][1].append(search.value)
    return out


def _narrow(search: _Search, counts: NDArray[np.int64]) -> None:
    """Move ``search`` into the sub-bucket of ``counts`` (by the next bits) holding its
    rank; done when every bit is fixed."""
    below = np.cumsum(counts)
    b = int(np.searchsorted(below, search.rank, side="right"))
    search.rank -= int(below[b - 1]) if b else 0
    search.prefix = (search.prefix << BITS) | b
    search.fixed += BITS
    search.size = int(counts[b])
    if search.fixed == _WIDTH:
        search.value = _value(search.prefix)


def _one_pass(
    source: Callable[[], Iterable[Sequence[NDArray[np.float64]]]], searches: list[_Search]
) -> None:
    """One pass: a small bucket kept (its value found), a big one counted by its next bits."""
    kept: list[list[NDArray[np.uint64]]] = [[] for _ in searches]
    counted = [np.zeros(1 << BITS, np.int64) for _ in searches]
    for chunk in source():
        keys_of: dict[int, NDArray[np.uint64]] = {}
        for j, search in enumerate(searches):
            x = chunk[search.stat]
            if not x.size:
                continue
            if search.stat not in keys_of:
                keys_of[search.stat] = _keys(x)
            inside = search.inside(keys_of[search.stat])
            if search.size <= SMALL:
                kept[j].append(inside)
            else:
                shift = np.uint64(_WIDTH - search.fixed - BITS)
                sub = (inside >> shift) & np.uint64((1 << BITS) - 1)
                counted[j] += np.bincount(sub.astype(np.int64), minlength=1 << BITS)
    for j, search in enumerate(searches):
        if search.size <= SMALL:
            keys = np.concatenate(kept[j]) if kept[j] else np.zeros(0, np.uint64)
            key = int(np.partition(keys, search.rank)[search.rank])
            search.value = _value(key)
        else:
            _narrow(search, counted[j])


def median_ranks(count: int) -> list[int]:
    """The ranks :func:`median` needs of ``count`` numbers (none of none)."""
    if count == 0:
        return []
    return [count // 2] if count % 2 else [count // 2 - 1, count // 2]


def median(count: int, values: Sequence[float]) -> float:
    """``np.median`` from the values at :func:`median_ranks` (0.0 of no number, as
    :func:`slipslide.io.speeds._median_step` says then)."""
    if count == 0:
        return 0.0
    return float(np.mean(np.array(values, np.float64)))


def _virtual(count: int, q: float) -> float:
    return float((count - 1) * np.true_divide(q, 100))


def percentile_ranks(count: int, q: float) -> list[int]:
    """The two ranks :func:`percentile` needs of ``count`` numbers (q in percent)."""
    virtual = _virtual(count, q)
    if virtual >= count - 1:
        return [count - 1, count - 1]
    if virtual < 0:
        return [0, 0]
    low = int(np.floor(virtual))
    return [low, low + 1]


def percentile(count: int, q: float, values: Sequence[float]) -> float:
    """``np.percentile(x, q)`` (linear) of ``count`` numbers ``x`` from the values at
    :func:`percentile_ranks`: numpy's interpolation, the same operations."""
    virtual = np.float64(_virtual(count, q))
    low = percentile_ranks(count, q)[0]
    if virtual >= count - 1:
        low = -1
    gamma = float(virtual - low)
    a, b = np.float64(values[0]), np.float64(values[1])
    diff = b - a
    out = a + diff * gamma
    if gamma >= 0.5:
        out = b - diff * (1 - gamma)
    return float(out)
