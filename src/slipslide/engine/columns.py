"""Compiled helpers over the fused batch's (n, N) columns, one pass each where numpy
would make several, each bit for bit the numpy expression its docstring names.

Not a step of the fusion (docs/fusion.md): the preparation of its inputs
(:func:`counted_distances`) and the disagreement check's medians (:func:`column_medians`).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True, error_model="numpy")
def column_medians(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.median(x, axis=0)`` of ``x`` (n, m), n >= 1, bit for bit: per column the middle
    value (n odd) or the two middle values' sum halved (n even: numpy's mean of the two),
    NaN where the column holds one. One pass over the column's n values (numpy's
    partition along the short axis is strided and costs 10x)."""
    n, m = x.shape
    out = np.empty(m)
    buf = np.empty(n)
    h = n // 2
    for k in range(m):
        nan = False
        for i in range(n):  # insertion sort of the column's n values
            v = x[i, k]
            if v != v:
                nan = True
            j = i
            while j > 0 and buf[j - 1] > v:
                buf[j] = buf[j - 1]
                j -= 1
            buf[j] = v
        # numpy's mean: a sum from 0.0 (so -0.0 comes out 0.0), divided by the count
        if nan:
            out[k] = np.nan
        elif n % 2 == 1:
            out[k] = (0.0 + buf[h]) / 1.0
        else:
            out[k] = ((0.0 + buf[h - 1]) + buf[h]) / 2.0
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def counted_distances(c: NDArray[np.int64], q: float, out: NDArray[np.float64]) -> int:
    """An axle's counted distances from its first sample, ``out[:] = (c - c[0]) * q``
    (the counts' exact integer steps, then one rounding to float and one product, as
    numpy's ``np.subtract(c, c[0], out=out); out *= q``), in one pass that also looks
    for a count that goes down: returns the first sample ``k`` with ``c[k] < c[k - 1]``
    (``out`` then unfinished), else -1."""
    c0 = c[0]
    out[0] = float(c0 - c0) * q
    for k in range(1, c.shape[0]):
        if c[k] < c[k - 1]:
            return k
        out[k] = float(c[k] - c0) * q
    return -1
