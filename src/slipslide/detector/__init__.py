"""Slip/slide identification (ALGORITHM.md §4 steps 2-4; paper Section II-B).

A rolling standard deviation of the observed acceleration flags slip/slide: an interval
opens when it rises above ``start_threshold_mps2`` and closes when it falls below
``end_threshold_mps2`` (hysteresis). The compiled per-sample steps live in
:mod:`slipslide.engine.detector`; :mod:`.rolling` is the exact rolling deviation as a
plain array function.
"""

from slipslide.detector.rolling import rolling_std

__all__ = ["rolling_std"]
