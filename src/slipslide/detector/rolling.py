"""Rolling standard deviation as a plain array function (ALGORITHM.md §4 step 2)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from slipslide.engine.detector import rolling_std_loop


def rolling_std(values: ArrayLike, window_samples: int) -> NDArray[np.float64]:
    """Population standard deviation of the last ``window_samples`` values at each sample.

    The first ``window_samples - 1`` outputs use the samples seen so far.

    Examples
    --------
    >>> rolling_std([0.0, 2.0, 0.0, 2.0, 5.0, 5.0], 2).tolist()
    [0.0, 1.0, 1.0, 1.0, 1.5, 0.0]
    """
    a = np.ascontiguousarray(values, dtype=np.float64)
    if window_samples < 1:
        raise ValueError("window_samples must be >= 1")
    out = np.empty_like(a)
    rolling_std_loop(a, int(window_samples), out)
    return out
