"""Counter unwrapping (ALGORITHM.md §1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slipslide import Axle, compensate_axle
from slipslide.counter import StreamingUnwrapper, max_step_pulses, unwrap_counts
from slipslide.errors import CounterGlitchError, InputError


def test_wrap_is_undone_exactly():
    axle = Axle(circumference_m=3.0, counter_bits=4)
    raw = [14, 15, 0, 2, 5, 9, 13, 1]
    assert unwrap_counts(raw, axle).counts.tolist() == [0, 1, 2, 4, 7, 11, 15, 19]


@settings(max_examples=60, deadline=None)
@given(
    steps=st.lists(st.integers(0, 3), min_size=2, max_size=400),
    bits=st.integers(3, 16),
    start=st.integers(0, 2**16 - 1),
)
def test_wrapping_counter_gives_the_distance_of_an_unwrapped_one(steps, bits, start):
    axle_small = Axle(circumference_m=3.0, counter_bits=bits)
    axle_wide = Axle(circumference_m=3.0, counter_bits=63)
    pulses = np.cumsum([0, *steps])
    wrapped = (pulses + start) % axle_small.counter_modulus
    # at most 3 pulses a sample (15 m/s at 100 Hz): a 3-bit counter cannot wrap unseen
    vmax = 3 * axle_small.pulse_distance_m * 100.0
    a = unwrap_counts(wrapped, axle_small, max_speed_mps=vmax).counts
    b = unwrap_counts(pulses + start, axle_wide, max_speed_mps=vmax).counts
    np.testing.assert_array_equal(a, b)


def test_wrapping_counters_give_identical_compensated_distance(rng):
    from synthetic import counts_from_distance, profile

    _speed, wheel = profile(rng, 6000, slips=2)
    distance = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * 0.01])
    narrow = Axle(circumference_m=3.0188, counter_bits=10)
    wide = Axle(circumference_m=3.0188, counter_bits=40)
    r1 = compensate_axle(counts_from_distance(distance, narrow), narrow)
    r2 = compensate_axle(counts_from_distance(distance, wide), wide)
    np.testing.assert_array_equal(r1.distance_m, r2.distance_m)
    np.testing.assert_array_equal(r1.speed_mps, r2.speed_mps)


def test_one_sample_spike_is_held_and_reported():
    axle = Axle(circumference_m=3.0)
    raw = np.arange(100) % 65536
    raw[40] = 30000
    u = unwrap_counts(raw, axle)
    assert u.spikes.tolist() == [40]
    assert u.counts[39] == 39 and u.counts[40] == 39 and u.counts[41] == 41
    assert u.counts[-1] == 99  # the distance stays right


def test_counter_reset_is_refused_with_its_row():
    axle = Axle(circumference_m=3.0)
    raw = np.concatenate([np.arange(1000, 1050), np.arange(0, 50)])
    with pytest.raises(CounterGlitchError) as err:
        unwrap_counts(raw, axle)
    assert err.value.row == 51
    assert "reset or jump" in str(err.value)


def test_values_outside_the_counter_are_refused():
    axle = Axle(circumference_m=3.0, counter_bits=8)
    with pytest.raises(InputError, match=r"outside 0\.\.255"):
        unwrap_counts([1, 2, 256], axle)
    with pytest.raises(InputError, match="outside"):
        unwrap_counts([1, -2, 3], axle)


def test_glitch_threshold_follows_speed_and_pulse():
    axle = Axle(circumference_m=3.0, pulses_per_rev=60)
    # 70 m/s at 100 Hz is 0.7 m = 14 pulses of 5 cm, plus one
    assert max_step_pulses(axle, 100.0, 70.0) == 15


@settings(max_examples=40, deadline=None)
@given(
    steps=st.lists(st.integers(0, 12), min_size=2, max_size=300),
    spike_at=st.integers(1, 250),
    spike=st.integers(0, 65535),
)
def test_streaming_unwrapper_is_the_batch_twin(steps, spike_at, spike):
    axle = Axle(circumference_m=3.0)
    raw = (np.cumsum([0, *steps]) + 777) % 65536
    if spike_at < raw.size - 1:
        raw[spike_at] = spike
    stream = StreamingUnwrapper(axle, sample_rate_hz=100.0, max_speed_mps=70.0)
    try:
        batch = unwrap_counts(raw, axle).counts.tolist()
    except CounterGlitchError:
        with pytest.raises(CounterGlitchError):
            for value in raw:
                stream.push(int(value))
        return
    assert [stream.push(int(v)) for v in raw] == batch


def test_a_counter_that_may_wrap_between_samples_is_refused():
    # found by a new user: a 6-bit counter at 70 pulses a sample wrapped more than once
    # between samples and gave 280 m for a 1510 m run, silently
    axle = Axle(name="ax2", circumference_m=3.0, counter_bits=6)  # 0.05 m a pulse
    fits = 63 * axle.pulse_distance_m * 10.0  # 63 pulses a sample at 10 Hz
    unwrap_counts([0, 63, 62], axle, sample_rate_hz=10.0, max_speed_mps=fits)
    StreamingUnwrapper(axle, sample_rate_hz=10.0, max_speed_mps=fits)
    too_fast = 64 * axle.pulse_distance_m * 10.0
    with pytest.raises(InputError, match=r"axle 'ax2': its 6-bit counter .* too narrow"):
        unwrap_counts([0, 1, 2], axle, sample_rate_hz=10.0, max_speed_mps=too_fast)
    with pytest.raises(InputError, match="64 pulses a sample"):
        StreamingUnwrapper(axle, sample_rate_hz=10.0, max_speed_mps=too_fast)
    with pytest.raises(InputError, match="too narrow for 10 Hz"):
        compensate_axle([0, 1, 2] * 100, axle, 10.0)  # the default max_speed_mps, 70 m/s
