"""The streaming Odometer equals the batch pipeline exactly (STYLE.md: procedure form)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slipslide import Odometer, Settings, compensate_axle
from slipslide.codes import Reason
from slipslide.result import ARRAY_FIELDS
from synthetic import AXLE, counts_from_distance, profile

T = 0.01


def _same(a, b):
    for name in ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert [repr(e) for e in a.events] == [repr(e) for e in b.events]  # nan-safe
    np.testing.assert_array_equal(a.spikes, b.spikes)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 100_000),
    slips=st.integers(0, 4),
    onset=st.sampled_from(["crossing", "search-back"]),
    end=st.sampled_from(["crossing", "last-excursion"]),
    acceptance=st.sampled_from(["mean", "edges"]),
    interpolation=st.sampled_from(["linear", "hermite"]),
    start=st.sampled_from(["rest", "steady"]),
    window=st.integers(50, 600),
    spike=st.booleans(),
)
def test_batch_equals_streaming_on_random_logs(
    seed, slips, onset, end, acceptance, interpolation, start, window, spike
):
    rng = np.random.default_rng(seed)
    _speed, wheel = profile(rng, 3000, slips=slips, slip_amp=float(rng.uniform(0.2, 1.5)))
    d = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * T])
    raw = counts_from_distance(d, start=int(rng.integers(0, 65536)))
    if spike:
        raw[int(rng.integers(100, 2900))] = int(rng.integers(0, 65536))
    s = Settings(
        onset=onset,
        end=end,
        acceptance=acceptance,
        interpolation=interpolation,
        observer_start=start,
        window_s=window / 100.0,
    )
    batch = compensate_axle(raw, AXLE, 100.0, s)
    odo = Odometer(AXLE, 100.0, s, record=True)
    reported = [odo.update(int(c)) for c in raw]
    _same(batch, odo.finish())
    # what the unit reported at each sample is the batch's onboard distance there
    np.testing.assert_array_equal([e.distance_m for e in reported], batch.distance_online_m)


def test_corrections_appear_when_their_interval_closes(rng):
    _speed, wheel = profile(rng, 6000, slips=3)
    d = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * T])
    raw = counts_from_distance(d)
    odo = Odometer(AXLE, settings=Settings(onset="search-back"))
    decided = [k for k, c in enumerate(raw) if odo.update(int(c)).event is not None]
    batch = compensate_axle(raw, AXLE, settings=Settings(onset="search-back"))
    assert decided == [
        e.decided_index
        for e in batch.events
        if e.decided_index < raw.size - 1 or e.reason != Reason.OPEN_AT_END
    ]


def _heap_growth(odo: Odometer, blocks: int = 3, n: int = 5000) -> list[int]:
    """Python heap bytes allocated and kept over each block of ``n`` updates."""
    import tracemalloc

    tracemalloc.start()
    try:
        grown = []
        for block in range(blocks):
            before = tracemalloc.get_traced_memory()[0]
            for k in range(n):
                odo.update((block * n + k) % 65536)
            grown.append(tracemalloc.get_traced_memory()[0] - before)
        return grown
    finally:
        tracemalloc.stop()


def test_memory_is_bounded_by_the_window():
    # without recording nothing accumulates; with it, every sample is kept (the check
    # sees a growth when there is one)
    bounded = _heap_growth(Odometer(AXLE, settings=Settings(window_s=3.0)))
    recording = _heap_growth(Odometer(AXLE, settings=Settings(window_s=3.0), record=True))
    assert max(bounded[1:]) < 4096
    assert min(recording[1:]) > 5000 * 5 * 8 // 2  # five float arrays, grown in steps
    with pytest.raises(RuntimeError, match="record=True"):
        Odometer(AXLE).finish()


def test_blockwise_batch_run_equals_one_pass(rng, monkeypatch):
    """Long logs run block by block behind the prefault thread: same result, bit for bit."""
    from slipslide import pipeline

    _, wheel = profile(rng, 120_000, slips=6, accel_range=(-0.02, 0.03))
    raw = counts_from_distance(np.concatenate([[0.0], np.cumsum(wheel[:-1]) / 100.0]))
    settings = Settings.preset("recommended")
    monkeypatch.setattr(pipeline, "_BLOCK", 1 << 30)  # one block, no helper thread
    whole = compensate_axle(raw, AXLE, 100.0, settings)
    monkeypatch.setattr(pipeline, "_BLOCK", 1 << 12)  # 30 blocks, with the helper
    blocks = compensate_axle(raw, AXLE, 100.0, settings)
    assert sum(e.accepted for e in whole.events) >= 2, "the log should hold accepted intervals"
    _same(blocks, whole)
