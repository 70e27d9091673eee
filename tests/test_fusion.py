"""The fused train odometry (ALGORITHM.md section 8, docs/fusion.md): exact cases,
properties and the command line. The independent slow reference is tests/reference_fusion.py.
"""

from __future__ import annotations

import itertools
import math
from functools import partial
from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pytest
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from slipslide import Axle
from slipslide.counter import unwrap_counts
from slipslide.errors import InputError
from slipslide.fusion import FusionResult, FusionSettings, TrainOdometer, Vehicle, fuse
from synthetic import flicker, write_csv

FREE = Axle(circumference_m=3.0188, powered=False)
DRIVEN = Axle(circumference_m=2.9714, powered=True)


def motion(rate: float, seconds: float = 120.0) -> tuple[np.ndarray, np.ndarray]:
    """Train speed and distance: start from rest, cruise, brake, with smooth changes."""
    t = np.arange(0.0, seconds, 1.0 / rate)
    accel = np.interp(t, [0, 2, 30, 35, 80, 85, 110, 112], [0, 0.4, 0.4, 0, 0, -0.5, -0.5, 0])
    v = np.maximum(np.cumsum(accel) / rate, 0.0)
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) / rate])
    return v, x


def counts(distance: np.ndarray, axle: Axle, phase: float = 0.3) -> np.ndarray:
    """Unwrapped pulse counts of a wheel that rolled ``distance`` (declared circumference)."""
    return np.floor(distance / axle.pulse_distance_m + phase).astype(np.int64)


def bump(t: np.ndarray, start: float, width: float, height: float) -> np.ndarray:
    """A smooth slip (height > 0) or slide (< 0) speed excursion, m/s."""
    s = np.clip((t - start) / width, 0.0, 1.0)
    return height * np.sin(np.pi * s) ** 2


def wheel_distance(v_wheel: np.ndarray, rate: float) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum((v_wheel[1:] + v_wheel[:-1]) / 2) / rate])


@pytest.mark.parametrize("rate", [10.0, 100.0, 1000.0])
def test_clean_axles_are_never_changed_and_give_the_distance(rate: float) -> None:
    _, x = motion(rate)
    axles = {"a": FREE, "b": DRIVEN}
    c = {"a": counts(x, FREE), "b": counts(x, DRIVEN, 0.7)}
    res = fuse(c, axles, rate, vehicle=Vehicle.of_class("passenger"))
    assert not res.intervals
    for name in axles:
        np.testing.assert_allclose(
            res.axle_distance_m[name], res.axle_distance_raw_m[name], atol=1e-9
        )
        assert not res.state[name].any()
    # distance within a pulse of the truth (the observer smooths the counts)
    assert np.max(np.abs(res.distance_m - x)) < FREE.pulse_distance_m * 1.5
    assert np.all(res.distance_lo_m <= x) and np.all(x <= res.distance_hi_m)
    assert res.used["a"].all() and not res.used["b"].any()  # the free-rolling axle leads


@pytest.mark.parametrize("smooth", [True, False])
def test_the_train_speed_does_not_ring_below_zero_at_a_stop(smooth: bool) -> None:
    """The observers overshoot below 0 as a braked wheel stops (about -0.1 m/s, the axle
    columns keep it); the train's speed does not: counters count up (docs/fusion.md Step 2
    rule 5)."""
    rate = 100.0
    _, x = motion(rate)
    axles = {"a": FREE, "b": DRIVEN}
    c = {"a": counts(x, FREE), "b": counts(x, DRIVEN, 0.7)}
    res = fuse(c, axles, rate, vehicle=Vehicle.of_class("passenger"), smooth=smooth)
    stop = int(112 * rate)  # braking at 0.5 m/s^2 ends at rest
    assert np.min(res.speed_mps[stop:]) >= 0.0
    assert np.max(np.abs(res.speed_mps[stop + int(5 * rate) :])) < 0.02  # and settles at 0


def test_a_slipping_driven_axle_is_left_out() -> None:
    rate = 100.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    slip = v + bump(t, 20.0, 3.0, 1.5)
    axles = {"free": FREE, "driven": DRIVEN, "driven2": DRIVEN}
    c = {
        "free": counts(x, FREE),
        "driven": counts(wheel_distance(slip, rate), DRIVEN),
        "driven2": counts(x, DRIVEN, 0.1),
    }
    res = fuse(c, axles, rate, vehicle=Vehicle.of_class("passenger"))
    raw_err = res.axle_distance_raw_m["driven"][-1] - x[-1]
    assert raw_err > 2.0
    assert abs(res.distance_m[-1] - x[-1]) < 0.1
    # its own distance is mended from the train: the slip is gone
    assert abs(res.axle_distance_m["driven"][-1] - x[-1]) < 0.2
    mine = [iv for iv in res.intervals if iv.axle == "driven"]
    assert len(mine) == 1, mine  # one interval: the axle was left out from first to last
    (main,) = mine
    assert main.kind == "slip" and main.correction_m < -2.0  # the over-reading taken out
    # the slip begins at 20 s; the backward pass, which sees its rise as a spin-down,
    # flags 0.25 s of it 1.3 s early (a 0.018 m interval of its own before stop 22)
    assert 18.5 < main.start_s < 21.0 and 23.0 < main.end_s < 24.0
    assert res.state["driven"][int(21.5 * rate)] == 1
    assert not any(iv.axle == "free" for iv in res.intervals)


def test_the_state_column_agrees_with_the_intervals() -> None:
    """A slip's samples are all "slip" in the smoother's state (docs/fusion.md Step 3
    rule 9), though the passes flag its spin-down by the acceleration limit (negative)
    and the backward pass sees time reversed; the causal filter keeps its own."""
    rate = 100.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    slip = v + bump(t, 20.0, 3.0, 2.0)
    axles = {"free": FREE, "driven": DRIVEN}
    c = {"free": counts(x, FREE), "driven": counts(wheel_distance(slip, rate), DRIVEN)}
    res = fuse(c, axles, rate, vehicle=Vehicle.of_class("passenger"))
    assert res.intervals
    for iv in res.intervals:
        run = res.state[iv.axle][iv.start : iv.end + 1]
        assert np.all(run == (1 if iv.kind == "slip" else 2)), (iv, np.unique(run))
    flagged = res.state["driven"] != 0
    assert flagged.sum() == sum(iv.end - iv.start + 1 for iv in res.intervals)
    causal = fuse(c, axles, rate, vehicle=Vehicle.of_class("passenger"), smooth=False)
    assert set(np.unique(causal.state["driven"])) <= {0, 1, 2}


def test_stiction_of_the_only_free_axle_is_bridged_by_the_driven_ones() -> None:
    rate = 100.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    stuck = v + bump(t, 60.0, 0.4, -3.0)  # a sharp dip of the unpowered wheel (a switch)
    axles = {"free": FREE, "d1": DRIVEN, "d2": DRIVEN}
    c = {
        "free": counts(wheel_distance(stuck, rate), FREE),
        "d1": counts(x, DRIVEN, 0.2),
        "d2": counts(x, DRIVEN, 0.6),
    }
    res = fuse(c, axles, rate, vehicle=Vehicle.of_class("passenger"))
    raw = abs(res.axle_distance_raw_m["free"][-1] - x[-1])
    assert raw > 0.5
    assert np.max(np.abs(res.distance_m - x)) < 0.15
    assert any(iv.axle == "free" and iv.kind == "slide" for iv in res.intervals)


def test_a_dead_axle_is_reported_and_left_out() -> None:
    """Docs/fusion.md Step 3 rule 0: the batch fuses as if the dead axle were not in the
    file (it was the free-rolling reference while the train started, and pulled the
    estimate to its standstill: 19 m off on the demo run); the causal filter cannot know
    and takes it as standing once the others have run 10 m (streaming rule 0), warning
    from TrainOdometer."""
    rate = 50.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    rng = np.random.default_rng(3)
    accel = np.gradient(v, 1.0 / rate) + rng.normal(0.0, 0.03, v.size)
    axles = {"dead": FREE, "good": DRIVEN, "also": DRIVEN}
    good = counts(wheel_distance(v + bump(t, 30.0, 4.0, 1.0), rate), DRIVEN)
    c = {"dead": np.zeros(v.size, np.int64), "good": good, "also": counts(x, DRIVEN)}
    res = fuse(c, axles, rate, accel=accel)
    alone = fuse({"good": c["good"], "also": c["also"]}, axles, rate, accel=accel)
    assert res.dead == ["dead"]
    for field in ("distance_m", "speed_mps", "accel_mps2", "distance_lo_m", "distance_hi_m"):
        np.testing.assert_array_equal(getattr(res, field), getattr(alone, field))
    for name in ("good", "also"):
        np.testing.assert_array_equal(res.state[name], alone.state[name])
        np.testing.assert_array_equal(res.axle_distance_m[name], alone.axle_distance_m[name])
    assert list(res.state) == ["dead", "good", "also"]  # the axles' order kept
    assert (res.state["dead"] == 2).all() and not res.used["dead"].any()
    np.testing.assert_array_equal(res.axle_distance_m["dead"], res.distance_m)
    assert res.scales["dead"] == 1.0
    whole = [iv for iv in res.intervals if iv.axle == "dead"]
    assert [(iv.start, iv.end, iv.kind) for iv in whole] == [(0, v.size - 1, "slide")]
    assert np.max(np.abs(res.distance_m - x)) < 0.5
    # streaming: a warning once the others have run 10 m, and only of the dead axle
    odo = TrainOdometer(axles, rate, accel=True)
    for k in range(v.size):
        odo.update([int(c["dead"][k]), int(c["good"][k]), int(c["also"][k])], float(accel[k]))
    dead = [w for w in odo.warnings if "given no pulse" in w]
    assert len(dead) == 1 and dead[0].startswith("axle 'dead' has given no pulse"), odo.warnings
    assert "starts again from the others" in dead[0]
    # a train that runs less than 10 m: nobody is dead
    short = np.flatnonzero(x < 9.0)
    few = {n: c[n][short] for n in c}
    assert fuse(few, axles, rate, accel=accel[short]).dead == []


def test_two_driven_axles_slipping_together_coast_on_the_accelerometer() -> None:
    rate = 100.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    rng = np.random.default_rng(7)
    a_true = np.gradient(v, 1.0 / rate)
    accel = a_true + 0.03 + rng.normal(0.0, 0.03, v.size) + 0.05 * np.sin(2 * np.pi * 4 * t)
    slip = v + bump(t, 15.0, 6.0, 1.2)
    d = wheel_distance(slip, rate)
    axles = {"a": DRIVEN, "b": DRIVEN}
    c = {"a": counts(d, DRIVEN), "b": counts(d, DRIVEN, 0.5)}
    raw = np.max(np.abs(c["a"] * DRIVEN.pulse_distance_m - x))
    with_acc = fuse(c, axles, rate, accel=accel, vehicle=Vehicle.of_class("passenger"))
    without = fuse(c, axles, rate, vehicle=Vehicle.of_class("passenger"))
    assert raw > 2.0
    assert np.max(np.abs(with_acc.distance_m - x)) < 0.6 * raw
    assert np.max(np.abs(without.distance_m - x)) <= raw


@pytest.mark.parametrize("smooth", [True, False])
def test_the_bounds_hold_an_unseen_creep_of_driven_axles_used_alone(smooth: bool) -> None:
    """Two driven axles creeping 0.8 % forward together while they pull, and 0.8 % back
    while the train brakes: nothing can see it (no free-rolling axle; a common creep below
    the gates), the distance over-reads by up to 0.8 % of the run. The bounds' creep
    allowance (``creep_ratio`` 1 % of the distance while driven axles alone are used)
    holds the truth; without it (0), and with the free-rolling reference's circumference
    tolerance (0.3 %), the old bounds excluded it."""
    rate = 100.0
    v, x = motion(rate)
    braking = np.gradient(v) < 0.0
    wheel = wheel_distance(v * np.where(braking, 1.0 - 0.008, 1.0 + 0.008), rate)
    axles = {"a": DRIVEN, "b": DRIVEN}
    c = {"a": counts(wheel, DRIVEN), "b": counts(wheel, DRIVEN, 0.6)}
    vehicle = Vehicle.of_class("passenger")
    res = fuse(c, axles, rate, vehicle=vehicle, smooth=smooth)
    # without it, and with the reference wheels' tolerance (driven_circumference_tolerance,
    # 1 %, would hold most of it alone)
    old = fuse(c, axles, rate, vehicle=vehicle, smooth=smooth,
               settings=FusionSettings(creep_ratio=0.0,
                                       driven_circumference_tolerance=0.003))  # fmt: skip
    over = res.distance_m - x
    assert over.max() > 4.0, "the creep is not seen: the distance over-reads"
    assert not any(res.state[n].any() for n in axles)
    np.testing.assert_array_equal(res.distance_m, old.distance_m)  # only the bounds change
    assert np.mean((old.distance_lo_m <= x) & (x <= old.distance_hi_m)) < 0.5
    assert np.all(res.distance_lo_m <= x) and np.all(x <= res.distance_hi_m)
    # braking (A < 0) widens hi too: they may slide back
    hi_w, old_hi_w = res.distance_hi_m - res.distance_m, old.distance_hi_m - old.distance_m
    assert hi_w[-1] > old_hi_w[-1] + 0.5
    # one-sided while they pull: lo widens, hi does not
    k = int(60 * rate)  # cruising
    assert res.distance_m[k] - res.distance_lo_m[k] > 1.5 * (
        res.distance_hi_m[k] - res.distance_m[k]
    )
    assert np.all(res.distance_lo_m <= res.distance_m) and np.all(
        res.distance_m <= res.distance_hi_m
    )


def test_a_common_change_of_the_train_is_not_an_anomaly() -> None:
    """A hard brake application seen by every axle at once opens no interval."""
    rate = 100.0
    t = np.arange(0.0, 60.0, 0.01)
    # brakes and notches build up within about a second (jerk 1-3 m/s^3)
    accel = np.interp(t, [0, 0.5, 20, 20.5, 30, 31, 36, 37], [0, 1.0, 1.0, 0, 0, -2.5, -2.5, 0])
    v = np.maximum(np.cumsum(accel) / rate, 0.0)
    x = wheel_distance(v, rate)
    axles = {"a": DRIVEN, "b": DRIVEN}
    c = {"a": counts(x, DRIVEN), "b": counts(x, DRIVEN, 0.5)}
    res = fuse(c, axles, rate, vehicle=Vehicle.of_class("tram"))
    # brief intervals may open where the quantisation of one axle crosses its gate as the
    # acceleration changes (docs: Method notes), but nothing is corrected by them
    for name in axles:
        assert sum(abs(iv.correction_m) for iv in res.intervals if iv.axle == name) < 0.25
    assert np.max(np.abs(res.distance_m - x)) < 0.1


@hsettings(max_examples=8)  # tests/test_reference_fusion.py sweeps streaming more widely
@given(
    seed=st.integers(0, 10_000),
    bits=st.integers(8, 16),
    rate=st.sampled_from([25.0, 100.0, 400.0]),
)
def test_streaming_equals_the_causal_batch_bit_for_bit(seed: int, bits: int, rate: float) -> None:
    rng = np.random.default_rng(seed)
    v, x = motion(rate, 40.0)
    t = np.arange(v.size) / rate
    axle_a = Axle(circumference_m=3.0, powered=False, counter_bits=bits)
    axle_b = Axle(circumference_m=2.9, powered=True, counter_bits=bits)
    slip = v + bump(t, float(rng.uniform(5, 30)), 2.0, float(rng.uniform(-1, 1.5)))
    n_a = counts(x, axle_a, float(rng.random()))
    n_b = counts(wheel_distance(slip, rate), axle_b, float(rng.random()))
    accel = np.gradient(v, 1.0 / rate) + rng.normal(0, 0.05, v.size)
    axles = {"a": axle_a, "b": axle_b}
    batch = fuse({"a": n_a, "b": n_b}, axles, rate, accel=accel, smooth=False)
    odo = TrainOdometer(axles, rate, accel=True, record=True)
    for k in range(v.size):
        odo.update([n_a[k] % axle_a.counter_modulus, n_b[k] % axle_b.counter_modulus], accel[k])
    streamed = odo.finish()
    for field in ("distance_m", "speed_mps", "accel_mps2", "distance_lo_m", "distance_hi_m"):
        np.testing.assert_array_equal(getattr(streamed, field), getattr(batch, field))
    for name in axles:
        np.testing.assert_array_equal(streamed.state[name], batch.state[name])
        np.testing.assert_array_equal(streamed.used[name], batch.used[name])
        np.testing.assert_array_equal(streamed.axle_distance_m[name], batch.axle_distance_m[name])
    assert streamed.scales == batch.scales


def test_each_streamed_estimate_is_its_recorded_row_and_owns_its_dicts() -> None:
    """Each row's TrainEstimate (from the row the start is fitted on) equals the recorded
    result at that row, exactly, its axles' states and use included while they change
    (a slip, then a slide of the driven axle, a slide of the free one); it is made as TrainEstimate(...) makes one
    and stays as it was when later rows are fed; its dicts are its own."""
    from dataclasses import fields

    from slipslide.fusion import TrainEstimate
    from slipslide.observer.start import start_samples

    rate = 100.0
    rng = np.random.default_rng(5)
    v, _ = motion(rate, 45.0)  # 4500 rows: more than one array of recorded rows
    t = np.arange(v.size) / rate
    axle_a = Axle(circumference_m=3.0, powered=False)
    axle_b = Axle(circumference_m=2.9, powered=True)
    wheel = v + bump(t, 10.0, 2.0, 1.5) + bump(t, 33.0, 2.0, -1.0)
    free = np.maximum(v + bump(t, 24.0, 2.0, -1.0), 0.0)
    n_a = counts(wheel_distance(free, rate), axle_a) % 65536
    n_b = counts(wheel_distance(np.maximum(wheel, 0.0), rate), axle_b) % 65536
    accel = np.gradient(v, 1.0 / rate) + rng.normal(0, 0.05, v.size)
    odo = TrainOdometer({"a": axle_a, "b": axle_b}, rate, accel=True, record=True)
    estimates = [odo.update([n_a[k], n_b[k]], accel[k]) for k in range(v.size)]
    res = odo.finish()
    names = [f.name for f in fields(TrainEstimate)]
    for k in range(start_samples(rate) - 1, v.size):
        est = estimates[k]
        assert list(vars(est)) == names
        assert est == TrainEstimate(
            speed_mps=float(res.speed_mps[k]),
            accel_mps2=float(res.accel_mps2[k]),
            distance_m=float(res.distance_m[k]),
            distance_lo_m=float(res.distance_lo_m[k]),
            distance_hi_m=float(res.distance_hi_m[k]),
            state={n: int(res.state[n][k]) for n in ("a", "b")},
            used={n: bool(res.used[n][k]) for n in ("a", "b")},
        ), k
    assert {1, 2} <= set(np.unique(res.state["b"]))  # the states changed, both ways
    assert 2 in res.state["a"]
    assert {tuple(e.used.values()) for e in estimates[start_samples(rate) :]} == {
        (True, False),
        (False, True),
    }
    last, before = estimates[-1], estimates[-2]
    assert last.state is not before.state and last.used is not before.used
    last.state["a"] = 7
    assert before.state["a"] == 0 and odo.update([n_a[-1], n_b[-1]], accel[-1]).state["a"] == 0


def test_a_streaming_odometer_from_an_axles_file_reads_it_as_compensate_does(
    tmp_path: Path,
) -> None:
    """``TrainOdometer.from_axles_file``: the file's axles, rate, vehicle, accelerometer
    sign and [fusion] table (a new user had to read them by hand and pass them on): fed
    the raw, backwards-mounted sensor's column, it equals the causal batch given the
    sign-corrected accelerometer, the vehicle and the settings."""
    from slipslide.fusion.settings import FusionSettings
    from slipslide.vehicle import Vehicle

    rate = 50.0
    rng = np.random.default_rng(3)
    v, x = motion(rate, 40.0)
    t = np.arange(v.size) / rate
    axle_a = Axle(circumference_m=3.0, powered=False)
    axle_b = Axle(circumference_m=2.9, powered=True)
    slip = v + bump(t, 12.0, 2.0, 1.2)
    n_a = counts(x, axle_a)
    n_b = counts(wheel_distance(slip, rate), axle_b)
    accel = np.gradient(v, 1.0 / rate) + rng.normal(0, 0.05, v.size)
    (tmp_path / "axles.toml").write_text(
        'sample_rate_hz = 50.0\n[vehicle]\nclass = "tram"\n'
        '[accelerometer]\ncolumn = "acc"\nsign = -1\n[fusion]\nreadmit_s = 0.5\nbias_track_s = 0\n'
        "[axles.a]\ncircumference_m = 3.0\npowered = false\n"
        "[axles.b]\ncircumference_m = 2.9\npowered = true\n"
    )
    odo = TrainOdometer.from_axles_file(tmp_path / "axles.toml", record=True)
    for k in range(v.size):
        odo.update([n_a[k] % 65536, n_b[k] % 65536], -accel[k])  # as the sensor logs it
    streamed = odo.finish()
    batch = fuse({"a": n_a, "b": n_b}, {"a": axle_a, "b": axle_b}, rate, accel=accel,
                 smooth=False, vehicle=Vehicle.of_class("tram"),
                 settings=FusionSettings(readmit_s=0.5, bias_track_s=0))  # fmt: skip
    np.testing.assert_array_equal(streamed.distance_m, batch.distance_m)
    np.testing.assert_array_equal(streamed.distance_hi_m, batch.distance_hi_m)
    as_given = fuse({"a": n_a, "b": n_b}, {"a": axle_a, "b": axle_b}, rate, accel=-accel,
                    smooth=False, vehicle=Vehicle.of_class("tram"),
                    settings=FusionSettings(readmit_s=0.5, bias_track_s=0),
                    check_accel=False)  # fmt: skip
    np.testing.assert_array_equal(streamed.state["b"], batch.state["b"])
    # the sign mattered: with it flipped the driven axle's slip is flagged elsewhere (the
    # train's distance follows the free-rolling axle, and the slower common mode takes
    # the flipped prediction's drift back, so the distance and bounds are the same); bias_track_s = 0
    # in the file: the bias learning the tracker's lag follows even a flipped sensor
    # closely enough here that every output is the same
    assert not np.array_equal(as_given.state["b"], batch.state["b"])
    plain = fuse({"a": n_a, "b": n_b}, {"a": axle_a, "b": axle_b}, rate, accel=accel,
                 smooth=False)  # fmt: skip
    assert not np.array_equal(plain.axle_distance_m["b"], batch.axle_distance_m["b"])  # [fusion]
    assert odo.vehicle == Vehicle.of_class("tram") and odo.accel_sign == -1
    with pytest.raises(InputError, match="must be 1 or -1"):
        TrainOdometer({"a": axle_a}, rate, accel=True, accel_sign=2)


def _free_and_slipping(rate: float, seconds: float) -> tuple[dict, dict]:
    """Counts of a free-rolling axle ``a`` and a driven ``b`` that slips at 12 s."""
    v, x = motion(rate, seconds)
    t = np.arange(v.size) / rate
    slip = v + bump(t, 12.0, 2.0, 1.0)
    axle_a, axle_b = Axle(circumference_m=3.0, powered=False), Axle(circumference_m=2.9)
    counts_ = {"a": counts(x, axle_a, 0.3), "b": counts(wheel_distance(slip, rate), axle_b, 0.6)}
    return counts_, {"a": axle_a, "b": axle_b}


def test_one_thread_gives_the_same_result(monkeypatch) -> None:
    # slipslide.threads: a Dask worker (OMP_NUM_THREADS=1) runs F2 and B one after the
    # other, and compensate_log's axles in turn; the result is the same bit for bit
    from slipslide.threads import available_threads

    rate = 100.0
    counts_, axles = _free_and_slipping(rate, 30.0)
    monkeypatch.delenv("SLIPSLIDE_THREADS", raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    assert available_threads() == 2
    two = fuse(counts_, axles, rate)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert available_threads() == 1
    one = fuse(counts_, axles, rate)
    monkeypatch.setenv("SLIPSLIDE_THREADS", "3")
    assert available_threads() == 3
    for field in ("distance_m", "speed_mps", "distance_lo_m", "distance_hi_m"):
        np.testing.assert_array_equal(getattr(one, field), getattr(two, field))
    for name in axles:
        np.testing.assert_array_equal(one.state[name], two.state[name])
    assert one.intervals == two.intervals


def test_the_adaptive_pass_by_blocks_gives_the_whole_log_pass(monkeypatch) -> None:
    # on two threads the forward observers run ahead of the adaptive pass block by block
    # and the pass follows them (fusion.estimator._BLOCK); one thread runs each over the
    # whole log at once: the same result bit for bit, with block ends inside the slip
    from slipslide.fusion import estimator

    rate = 100.0
    counts_, axles = _free_and_slipping(rate, 40.0)
    monkeypatch.setattr(estimator, "_BLOCK", 701)  # 6 blocks, the last one short
    monkeypatch.setenv("SLIPSLIDE_THREADS", "2")
    blocks = fuse(counts_, axles, rate)
    monkeypatch.setenv("SLIPSLIDE_THREADS", "1")
    whole = fuse(counts_, axles, rate)
    assert blocks.intervals and blocks.intervals == whole.intervals
    assert blocks.scales == whole.scales
    for field in ("distance_m", "speed_mps", "accel_mps2", "distance_lo_m", "distance_hi_m"):
        np.testing.assert_array_equal(getattr(blocks, field), getattr(whole, field))
    for name in axles:
        np.testing.assert_array_equal(blocks.state[name], whole.state[name])
        np.testing.assert_array_equal(blocks.used[name], whole.used[name])
        np.testing.assert_array_equal(blocks.axle_distance_m[name], whole.axle_distance_m[name])


def test_settings_and_vehicle_are_validated() -> None:
    with pytest.raises(InputError, match="speed_gate_mps"):
        FusionSettings(speed_gate_mps=0.0)
    with pytest.raises(InputError, match=r"vehicle\.class"):
        Vehicle.from_mapping({"class": "rocket"})
    with pytest.raises(InputError, match=r"vehicle\.max_decel_mps2"):
        Vehicle.from_mapping({"max_decel_mps2": -1})
    assert Vehicle.from_mapping({"class": "freight"}).max_accel_mps2 == 0.5
    odo = TrainOdometer({"a": FREE}, 100.0)
    with pytest.raises(InputError, match=r"^row 1, field 'a': counter value 3\.7 is not a whole"):
        odo.update([3.7])
    with pytest.raises(InputError, match="accelerometer"):
        odo.update([3], accel=0.1)
    # a row as a mapping of axle name to value, in the axles' order (a new user's dict got
    # "needs 3 counter values, got ()")
    two = TrainOdometer({"a": FREE, "b": FREE}, 100.0, record=True)
    listed = TrainOdometer({"a": FREE, "b": FREE}, 100.0, record=True)
    for k in range(300):
        assert two.update({"b": 2 * k, "a": k}) == listed.update([k, 2 * k])
    with pytest.raises(InputError, match=r"one counter value for each axle \(a, b\), got a$"):
        two.update({"a": 1})
    with pytest.raises(InputError, match=r"needs 2 counter values \(one per axle: a, b\), got 0"):
        two.update([])


def test_a_refused_row_names_its_axle_and_row_and_is_not_counted() -> None:
    """A newcomer's findings: a NaN, None or string counter value was reported against
    ``counts_row`` with the whole row, not its axle; a string accelerometer value raised
    a bare TypeError; and a refused row was counted in the rows the warnings name, so
    that every row after it was said one row late against ``finish()``'s samples. A
    refused row now names the row it would have been and its axle, and leaves the
    numbering (and the unit) as they were."""
    odo = TrainOdometer({"a": FREE, "b": DRIVEN}, 100.0, record=True, accel=True)
    ok = TrainOdometer({"a": FREE, "b": DRIVEN}, 100.0, record=True, accel=True)
    t = np.arange(0.0, 40.0, 0.01)
    x = np.concatenate([[0.0], np.cumsum(np.minimum(t[1:] * 0.5, 8.0)) / 100.0])
    a, b = counts(x, FREE), counts(x, DRIVEN)
    b[2000:] += 65536 // 2  # a counter reset, warned of with its row
    bad = {
        500: ([float("nan"), 0], 0.0, r"^row 501, field 'a': counter value nan is not a whole"),
        700: ([1, None], 0.0, r"^row 701, field 'b': counter value None is not a whole"),
        900: ([1, "7"], 0.0, r"^row 901, field 'b': counter value '7' is not a whole"),
        1100: ([1, 2], "x", r"^row 1101, field 'accel': needs a finite accelerometer value"),
        1300: ([1, 2], None, r"^row 1301, field 'accel': needs a finite"),
        1500: ([1, 2**70], 0.0, r"^row 1501, field 'counts_row': .* at most 64 bits"),
    }
    for k in range(t.size):
        if k in bad:
            row, f, message = bad[k]
            with pytest.raises(InputError, match=message):
                odo.update(row, f)
        assert odo.update([a[k], b[k] % 65536], 0.0) == ok.update([a[k], b[k] % 65536], 0.0)
    assert odo.warnings == ok.warnings and any("row 2001" in w for w in odo.warnings)
    mine, theirs = odo.finish(), ok.finish()
    assert mine.distance_m.size == t.size
    np.testing.assert_array_equal(mine.distance_m, theirs.distance_m)


def test_each_fusion_setting_is_declared_once_and_the_readme_says_the_same() -> None:
    # FusionSettings and Vehicle use slipslide.settings.setting(): both ends of each range
    # are checked, integral numbers become floats, and the README's table is describe()
    rows = FusionSettings.describe()
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    for row in rows:
        line = f"| `{row['name']}` | {row['default']:g} | {row['unit']} | {row['range']} |"
        assert line in readme, line
        low, high = row["range"].split(", ")
        bound = float(high.removeprefix("<= "))
        with pytest.raises(InputError, match=rf"field '{row['name']}': must be <="):
            FusionSettings(**{row["name"]: bound * 2})
        edge = float(low.split(" ")[1])
        if low.startswith("> "):
            with pytest.raises(InputError, match=rf"field '{row['name']}': must be >"):
                FusionSettings(**{row["name"]: edge})
        else:
            assert getattr(FusionSettings(**{row["name"]: int(edge)}), row["name"]) == edge
    assert isinstance(FusionSettings(readmit_s=2).readmit_s, float)
    with pytest.raises(InputError, match=r"field 'vehicle\.max_accel_mps2': must be <= 20"):
        Vehicle(max_accel_mps2=21)
    assert isinstance(Vehicle(max_accel_mps2=1).max_accel_mps2, float)


# --- the command line --------------------------------------------------------------------


def _log(folder: Path, *, accel_cell: str | None = None, sign: int = 1) -> tuple[Path, Path]:
    rate = 50.0
    v, x = motion(rate, 60.0)
    a = counts(x, FREE) % FREE.counter_modulus
    b = counts(x, DRIVEN, 0.4) % DRIVEN.counter_modulus
    acc = np.gradient(v, 1.0 / rate)
    lines = ["time_s,free,driven,acc"]
    for k in range(v.size):
        cell = f"{acc[k]:.4f}" if accel_cell is None or k != 10 else accel_cell
        lines.append(f"{k / rate:.2f},{a[k]},{b[k]},{cell}")
    log = folder / "log.csv"
    log.write_text("\n".join(lines) + "\n")
    axles = folder / "axles.toml"
    axles.write_text(
        'sample_rate_hz = 50.0\n[vehicle]\nclass = "passenger"\n'
        f'[accelerometer]\ncolumn = "acc"\nsign = {sign}\n'
        "[axles.free]\ncircumference_m = 3.0188\npowered = false\n"
        "[axles.driven]\ncircumference_m = 2.9714\npowered = true\n"
    )
    return log, axles


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """``slipslide ARGS`` in this process (``python -m slipslide`` itself: tests/test_cli.py):
    exit code, stdout, stderr; an uncaught exception (a traceback) fails the test."""
    from slipslide.cli import main

    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_compensate_defaults_to_the_fusion(tmp_path: Path, capsys) -> None:
    import pyarrow.parquet as pq

    log, axles = _log(tmp_path)
    out = tmp_path / "out.parquet"
    code, _, err = _run(capsys, "compensate", str(log), "--axles", str(axles), "-o", str(out))
    assert code == 0, err
    table = pq.read_table(out)
    for name in (
        "train_speed_mps",
        "train_accel_mps2",
        "train_distance_m",
        "train_distance_lo_m",
        "train_distance_hi_m",
        "free_state",
        "free_used",
        "driven_state",
        "driven_used",
        "driven_distance_m",
    ):
        assert name in table.column_names
    d = table.column("train_distance_m").to_numpy()
    lo = table.column("train_distance_lo_m").to_numpy()
    hi = table.column("train_distance_hi_m").to_numpy()
    assert np.all(lo <= d) and np.all(d <= hi)
    paper = tmp_path / "paper.csv"
    code, _, err = _run(
        capsys, "compensate", str(log), "--axles", str(axles), "-o", str(paper), "--method", "paper"
    )
    assert code == 0, err
    assert "train_distance_m" not in paper.read_text().splitlines()[0]


def test_compensate_plot_draws_the_fusion_or_each_axle(tmp_path: Path, capsys) -> None:
    """``--plot`` under the fusion: one figure of the train and its axles (a new user got
    the per-axle paper figures, flat at 0 under the fusion); --method paper: one per axle."""
    log, axles = _log(tmp_path)
    code, out, err = _run(capsys, "compensate", str(log), "--axles", str(axles),
                          "-o", str(tmp_path / "f.csv"), "--plot", str(tmp_path / "f.png"))  # fmt: skip
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.glob("f*.png")) == ["f-train.png"]
    assert (tmp_path / "f-train.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "f-train.png" in out
    code, out, err = _run(capsys, "compensate", str(log), "--axles", str(axles), "-o",
                          str(tmp_path / "p.csv"), "--method", "paper", "--plot",
                          str(tmp_path / "p.png"))  # fmt: skip
    assert code == 0, err
    names = sorted(p.name for p in tmp_path.glob("p-*.png"))
    assert names and "p-train.png" not in names


def test_compensate_plot_writes_the_format_its_name_ends_in(tmp_path: Path, capsys) -> None:
    """A new user's ``--plot fig.pdf`` wrote PNG bytes into fig-train.pdf: a .pdf or .svg
    name now gets that format; another ending is refused before any work (exit 2, one
    line, the output not written)."""
    log, axles = _log(tmp_path)
    for name, magic in (("g.pdf", b"%PDF"), ("g.svg", b"<?xml")):
        code, _, err = _run(capsys, "compensate", str(log), "--axles", str(axles),
                            "-o", str(tmp_path / "g.csv"), "--plot", str(tmp_path / name))  # fmt: skip
        assert code == 0, err
        made = tmp_path / name.replace("g.", "g-train.")
        assert made.read_bytes()[: len(magic)] == magic
    code, _, err = _run(capsys, "compensate", str(log), "--axles", str(axles),
                        "-o", str(tmp_path / "h.csv"), "--plot", str(tmp_path / "h.jpg"))  # fmt: skip
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and ".png, .pdf or .svg" in err, err
    assert not (tmp_path / "h.csv").exists()


@pytest.mark.parametrize(
    ("cell", "sign", "message"),
    [
        ("abc", 1, "row"),
        ("25.0", 1, "plausible"),
        (None, 2, "sign"),
    ],
)
def test_bad_accelerometer_input_is_one_line_exit_2(
    tmp_path: Path, capsys, cell: str | None, sign: int, message: str
) -> None:
    log, axles = _log(tmp_path, accel_cell=cell, sign=sign)
    out = tmp_path / "out.csv"
    out.write_text("keep me\n")
    code, _, err = _run(capsys, "compensate", str(log), "--axles", str(axles), "-o", str(out))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in err
    assert out.read_text() == "keep me\n"


def test_streaming_with_times_fills_a_gap_as_the_reader_does(tmp_path: Path) -> None:
    """Rows given with their ``time_s``, with jitter, dropouts of 0.3 and 0.9 s and an
    exact duplicate row: the recorded result equals the causal batch over the log as
    ``read_log`` reads it (the gaps filled), bit for bit; fed the same rows without their
    times, the 0.9 s dropout alone costs metres. A time that goes back is refused."""
    from slipslide.io.logs import read_log, read_signal

    rate = 50.0
    rng = np.random.default_rng(5)
    v, x = motion(rate, 60.0)
    t = np.arange(v.size) / rate
    axle_a = Axle(circumference_m=3.0, powered=False)
    axle_b = Axle(circumference_m=2.9, powered=True)
    n_a = counts(x, axle_a) % 65536
    n_b = counts(wheel_distance(v + bump(t, 20.0, 2.0, 1.2), rate), axle_b) % 65536
    accel = np.round(np.gradient(v, 1.0 / rate) + rng.normal(0, 0.05, v.size), 4)
    keep = np.ones(v.size, bool)
    keep[1000:1015] = False  # 0.3 s
    keep[2000:2045] = False  # 0.9 s, at 12 m/s
    idx = np.flatnonzero(keep)
    idx = np.sort(np.concatenate([idx, [500]]))  # row 500 twice
    times = np.round(t + rng.uniform(-0.004, 0.004, t.size), 4)[idx]
    lines = ["time_s,a,b,acc"] + [
        f"{float(times[i])!r},{n_a[k]},{n_b[k]},{float(accel[k])!r}" for i, k in enumerate(idx)
    ]
    (tmp_path / "log.csv").write_text("\n".join(lines) + "\n")
    axles = {"a": axle_a, "b": axle_b}
    log = read_log(tmp_path / "log.csv", axles, sample_rate_hz=rate)
    assert log.time_s.size == v.size and len(log.segments) == 1  # filled, not split
    unwrapped = {n: unwrap_counts(log.counters[n], axles[n], sample_rate_hz=rate).counts
                 for n in axles}  # fmt: skip
    batch = fuse(unwrapped, axles, rate, accel=read_signal(tmp_path / "log.csv", "acc", log),
                 smooth=False)  # fmt: skip
    odo = TrainOdometer(axles, rate, accel=True, record=True)
    untimed = TrainOdometer(axles, rate, accel=True)
    for i, k in enumerate(idx):
        est = odo.update([n_a[k], n_b[k]], accel[k], time_s=times[i])
        late = untimed.update([n_a[k], n_b[k]], accel[k])
    streamed = odo.finish()
    for field in ("distance_m", "speed_mps", "distance_lo_m", "distance_hi_m"):
        np.testing.assert_array_equal(getattr(streamed, field), getattr(batch, field))
    # a 16-bit counter of 5 cm pulses does not wrap in 0.9 s; the duplicate is said once,
    # and not counted among the rows the warnings name (so row r is still sample r - 1)
    first = int(np.flatnonzero(idx == 500)[0]) + 1
    assert odo.warnings == [
        f"a row after row {first} repeats it exactly (time and values): taken once, as the "
        "readers drop a duplicated row (later ones are not said)"
    ]
    assert odo._row_no == v.size - 15 - 45  # (the dropouts' rows were never given)
    assert abs(est.distance_m - x[-1]) < 0.3
    assert abs(late.distance_m - x[-1]) > 5.0  # 0.9 s at 12 m/s taken as one period
    with pytest.raises(InputError, match=r"field 'time_s': time goes back"):
        odo.update([n_a[-1], n_b[-1]], accel[-1], time_s=float(times[-1]) - 1.0)
    with pytest.raises(InputError, match="on every row or on none"):
        odo.update([n_a[-1], n_b[-1]], accel[-1])
    with pytest.raises(InputError, match="field 'a': counter value True is not a whole"):
        odo.update([True, n_b[-1]], accel[-1], time_s=float(times[-1]) + 0.02)


def test_a_refused_timed_row_leaves_the_odometer_as_it_was() -> None:
    """A row refused (a counter value out of range) after a dropout in time used to move
    the unit's sample grid on first: the rows after it were counted against a grid it
    never took. Now the unit after the refusal is the unit that never saw the row."""
    rate = 50.0
    _, x = motion(rate, 20.0)
    axles = {"a": FREE, "b": DRIVEN}
    n_a, n_b = counts(x, FREE) % 65536, counts(x, DRIVEN, 0.7) % 65536
    t = np.arange(x.size) / rate
    keep = np.ones(x.size, dtype=bool)
    keep[600:610] = False  # a 0.2 s dropout before row 610
    odo, clean = TrainOdometer(axles, rate), TrainOdometer(axles, rate)
    for k in np.flatnonzero(keep):
        if k == 610:
            with pytest.raises(InputError, match=r"outside 0 \.\. 2"):
                odo.update([n_a[k], 70000], time_s=t[k])
        e = odo.update([n_a[k], n_b[k]], time_s=t[k])
        e_clean = clean.update([n_a[k], n_b[k]], time_s=t[k])
        assert e == e_clean, k


def test_streaming_warns_of_a_gap_a_counter_may_have_wrapped_in() -> None:
    """An 8-bit counter of 5 cm pulses spans 12.8 m: a 1 s dropout at max_speed_mps = 70
    could hide a wrap. The gap is filled from the step modulo the range and said."""
    axle = Axle(circumference_m=3.0, counter_bits=8, powered=False)
    odo = TrainOdometer({"a": axle}, 10.0)
    for k in range(30):
        odo.update([(k * 2) % 256], time_s=k / 10)
    assert odo.warnings == []
    odo.update([(40 * 2) % 256], time_s=4.0)
    assert len(odo.warnings) == 1 and "the counter of a may have wrapped" in odo.warnings[0]


@pytest.mark.parametrize("smooth", [True, False])
def test_a_train_passing_its_traction_limit_downhill_is_not_an_anomaly(smooth: bool) -> None:
    """The vehicle's limits are its traction's and brakes': on a 3.6 % downgrade a train
    declared at 0.98 m/s^2 accelerates at 1.09. It stood there first, so the accelerometer's
    bias holds the grade and it predicts the 1.09; clamped to 0.98 that prediction fell
    behind every clean axle, and the batch bridged them for 19 s (railsim dev
    ``passenger-grades`` 12 ended 96 m short so)."""
    rate = 100.0
    t = np.arange(0.0, 60.0, 1 / rate)
    acc = np.interp(t, [0, 5, 8, 15, 17, 35, 37, 60], [0, 0, 0.4, 0.4, 1.09, 1.09, 0, 0])
    v = np.cumsum(acc) / rate
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) / rate])
    f = acc + 9.81 * -0.036 + np.random.default_rng(3).normal(0, 0.03, t.size)
    vehicle = Vehicle(max_accel_mps2=0.98, max_decel_mps2=1.7)
    c = {"a": counts(x, FREE), "b": counts(x, DRIVEN, 0.7)}
    res = fuse(c, {"a": FREE, "b": DRIVEN}, rate, accel=f, vehicle=vehicle, smooth=smooth)
    assert not res.intervals
    assert np.max(np.abs(res.distance_m - x)) < 0.05


def test_a_streamed_coast_keeps_the_side_of_agreeing_wheels_in_its_bounds() -> None:
    """The train stood and ran on a 3 % downgrade (the accelerometer's bias holds it) and
    leaves it as it brakes: the prediction brakes 0.29 m/s^2 too little, every clean
    wheel is slower than it, taken for a joint slide, and the causal unit coasts 9.6 m
    long. It cannot know, so its bounds keep the wheels' side open: they held the truth
    on 58 % of the samples, now on all."""
    rate = 50.0
    t = np.arange(0.0, 90.0, 1 / rate)
    acc = np.interp(
        t, [0, 5, 8, 25, 28, 40, 42, 60, 62, 90], [0, 0, 0.8, 0.8, 0, 0, -1.1, -1.1, 0, 0]
    )
    v = np.maximum(np.cumsum(acc) / rate, 0)
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) / rate])
    grade = np.where(t < 41, -0.03, 0.0)
    f = acc + 9.81 * grade + np.random.default_rng(5).normal(0, 0.03, t.size)
    third = Axle(circumference_m=2.98, powered=True)
    axles = {"a": FREE, "b": DRIVEN, "c": third}
    c = [counts(x, FREE), counts(x, DRIVEN, 0.7), counts(x, third, 0.4)]
    odo = TrainOdometer(axles, rate, vehicle=Vehicle.of_class("passenger"), accel=True)
    inside = []
    for k in range(t.size):
        e = odo.update([c[0][k] % 65536, c[1][k] % 65536, c[2][k] % 65536], f[k])
        if math.isfinite(e.distance_lo_m):
            inside.append(e.distance_lo_m <= x[k] <= e.distance_hi_m)
    assert np.mean(inside) == 1.0


@pytest.mark.parametrize("sign", [1, -1])
def test_streaming_leaves_out_an_accelerometer_that_reads_against_the_axles(sign: int) -> None:
    """The batch runs check the accelerometer's sign over the whole log before fusing;
    a streaming unit checks it second by second and warns once, after 30 s of evidence,
    when it reads against the axles, then goes on as a unit without one. Both wheels
    slide together under braking at 90 s: a backwards accelerometer fused as given
    ended 2.5 m long (bounds 9.8 m over), where the unit without one ends as the wheels
    do. Mounted right: no word."""
    rate = 50.0
    rng = np.random.default_rng(11)
    v, x = motion(rate, 120.0)
    t = np.arange(v.size) / rate
    axle_a = Axle(circumference_m=3.0, powered=False)
    axle_b = Axle(circumference_m=2.9, powered=True)
    x_wheel = wheel_distance(np.maximum(v + bump(t, 90.0, 4.0, -1.5), 0.0), rate)
    n_a, n_b = counts(x_wheel, axle_a) % 65536, counts(x_wheel, axle_b) % 65536
    accel = sign * (np.gradient(v, 1.0 / rate) + rng.normal(0, 0.05, v.size))
    odo = TrainOdometer({"a": axle_a, "b": axle_b}, rate, accel=True)
    bare = TrainOdometer({"a": axle_a, "b": axle_b}, rate)
    said = []
    for k in range(v.size):
        e = odo.update([n_a[k], n_b[k]], accel[k])
        e_bare = bare.update([n_a[k], n_b[k]])
        if odo.warnings and not said:
            said.append(k / rate)
    if sign == 1:
        assert odo.warnings == []
        assert abs(e.distance_m - x[-1]) < 0.5  # the accelerometer bridges the slide
    else:
        assert len(odo.warnings) == 1 and "reads against the axles" in odo.warnings[0]
        assert "left out from here on" in odo.warnings[0]
        assert 30.0 <= said[0] <= 60.0  # as soon as 30 s of evidence say so
        for got, want in [
            (e.distance_m, e_bare.distance_m),
            (e.distance_lo_m, e_bare.distance_lo_m),
            (e.distance_hi_m, e_bare.distance_hi_m),
        ]:
            assert abs(got - want) < 0.05


@pytest.mark.parametrize("sign", [1, -1])
def test_the_streaming_sign_check_reads_the_seconds_whose_axles_agree(sign: int) -> None:
    """The streaming sign check correlates the accelerometer with the axles' median
    acceleration second by second; with two axles of three losing pulses above 7 m/s
    (reading the slower the faster the train goes, as a sensor past its bandwidth) the
    median reads against the train whenever it is that fast, and a rightly mounted
    accelerometer was left out (a helper's logs: correlations -0.35 and -0.47 over the
    first 30 s, then 59.5 and 1022 m streamed where 10.4 and 94.7 m with it kept). Only
    the seconds whose axles agree count: mounted right, no word; backwards, the warning
    still comes."""
    rate = 20.0
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 300.0, 1.0 / rate)
    # accelerate and brake between 4 and 12 m/s, mostly above 7 m/s
    accel = 0.6 * np.sign(np.sin(2 * np.pi * t / 26.7 - 0.6)) * (t > 2.0)
    v = np.clip(4.0 + np.cumsum(accel) / rate, 4.0, 12.0)
    a_true = np.gradient(v, 1.0 / rate)
    folded = np.where(v > 7.0, 14.0 - v, v)
    good = counts(wheel_distance(v, rate), DRIVEN) % 65536
    bad = counts(wheel_distance(folded, rate), FREE) % 65536
    f = sign * (a_true + rng.normal(0.0, 0.05, t.size))
    odo = TrainOdometer({"a": FREE, "b": FREE, "c": DRIVEN}, rate, accel=True)
    for k in range(t.size):
        odo.update([bad[k], bad[k], good[k]], f[k])
    said = [w for w in odo.warnings if "reads against the axles" in w]
    assert (len(said) == 1) == (sign == -1), odo.warnings


def test_streaming_takes_dither_spikes_and_a_reset_as_the_reader_does(tmp_path: Path) -> None:
    """Raw counters as a real encoder gives them: an up/down encoder flickering a pulse
    back at the standstills, a one-sample spike, and a counter reset. Each step was taken
    modulo the counter's range (a flicker back was 65535 pulses forward: 92 km on a
    minute's run). Now the unit holds the flicker and the spike and counts on from the
    reset; over the part before the reset, the recorded result equals the causal batch over
    the log as read_log reads it, bit for bit; at the end the distance is within pulses."""
    from slipslide.io.logs import read_log

    rate, q = 100.0, 3.0 / 60
    t = np.arange(0.0, 60.0, 1 / rate)
    accel = np.interp(t, [0, 5, 15, 20, 35, 40, 50], [0, 0, 0.5, 0, 0, -0.5, 0])
    v = np.maximum(np.cumsum(accel) / rate, 0)
    x = wheel_distance(v, rate)
    axle = Axle(circumference_m=3.0, powered=False)
    c = np.floor(x / q + 0.5).astype(np.int64) + 1000
    back = flicker(t.size, np.random.default_rng(2))
    a = c - (back & (v < 1e-6))
    a[2500] += 20000  # a spike
    b = c.copy()
    axles = {"a": axle, "b": Axle(circumference_m=3.0, powered=True)}
    lines = ["time_s,a,b"] + [f"{i / rate!r},{a[i]},{b[i]}" for i in range(t.size)]
    (tmp_path / "log.csv").write_text("\n".join(lines) + "\n")
    log = read_log(tmp_path / "log.csv", axles, sample_rate_hz=rate)
    assert len(log.segments) == 1
    unwrapped = {n: unwrap_counts(log.counters[n], axles[n], sample_rate_hz=rate).counts
                 for n in axles}  # fmt: skip
    batch = fuse(unwrapped, axles, rate, smooth=False)
    odo = TrainOdometer(axles, rate, record=True)
    for i in range(t.size):
        odo.update([a[i], b[i]])
    streamed = odo.finish()
    np.testing.assert_array_equal(streamed.distance_m, batch.distance_m)
    np.testing.assert_array_equal(streamed.axle_distance_m["a"], batch.axle_distance_m["a"])
    assert abs(streamed.distance_m[-1] - x[-1]) < 2 * q
    # a reset of b to 7 at 30 s: the sample into it counted at the pace of the one after
    reset = TrainOdometer(axles, rate)
    b2 = b.copy()
    b2[3000:] = b[3000:] - b[3000] + 7
    for i in range(t.size):
        est = reset.update([a[i], b2[i]])
    assert abs(est.distance_m - x[-1]) < 0.5
    assert abs(reset.axle_distance_m["b"] - x[-1]) < 2 * q  # (the sample's step: 2.5 pulses)


def test_streaming_counts_the_sample_into_a_reset_at_the_wheels_pace() -> None:
    """The free-rolling reference resets at 16 m/s (3.2 pulses a sample): the sample
    into the reset has no step of its own; counted at the pace of the sample after it,
    the train and the axle keep their distance (a new user's streaming run lost that
    sample, 0.15 m, where the batch took it from the other axles)."""
    rate, q = 100.0, 3.0 / 60
    t = np.arange(0.0, 40.0, 1 / rate)
    v = np.minimum(t, 16.0)
    x = wheel_distance(v, rate)
    axles = {"a": Axle(circumference_m=3.0, powered=False), "b": Axle(circumference_m=3.0)}
    c = np.floor(x / q + 0.5).astype(np.int64) + 1000
    a = c.copy()
    a[3000:] = c[3000:] - c[3000] + 7  # restarted at 7 at 30 s
    odo = TrainOdometer(axles, rate)
    for i in range(t.size):
        est = odo.update([a[i], c[i]])
    assert abs(odo.axle_distance_m["a"] - x[-1]) < 2 * q
    assert abs(est.distance_m - x[-1]) < 2 * q


def _two_axle_log(folder: Path, t: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[Path, Path]:
    """A log of ``a`` (free-rolling, :data:`FREE`) and ``b`` (driven, :data:`DRIVEN`) at the
    times ``t`` in ``folder``, and its axles file."""
    log = folder / "log.csv"
    write_csv(log, {"time_s": t, "a": a, "b": b})
    axles = folder / "axles.toml"
    axles.write_text(
        f"sample_rate_hz = {1 / (t[1] - t[0]):g}\n[axles.a]\ncircumference_m = 3.0188\n"
        "powered = false\n[axles.b]\ncircumference_m = 2.9714\npowered = true\n"
    )
    return log, axles


def _said_both_ways(
    folder: Path, t: np.ndarray, a: np.ndarray, b: np.ndarray, key: str
) -> list[str]:
    """The warnings with ``key`` of a two-axle log (``a`` free-rolling, ``b`` driven)
    compensated whole, after checking the chunked path (700 rows a chunk) says the same."""
    from slipslide.chunked import compensate_chunked
    from slipslide.pipeline import compensate_log

    log, axles = _two_axle_log(folder, t, a, b)
    whole = [w for w in compensate_log(log, axles).warnings if key in w]
    parts = compensate_chunked(log, axles, folder / "o.csv", chunk_rows=700).warnings
    assert whole == [w for w in parts if key in w]
    return whole


def test_the_lower_bound_holds_the_driven_axles_reading_where_the_reference_over_reads(
    tmp_path: Path,
) -> None:
    """A newcomer's free-rolling sensor counting 5 spurious pulses a second (1.8 % over,
    under twice the other axles' jitter) was followed, unwarned, and its bounds missed the
    truth; so did the fifth generator's log 01 (1.7 %, bounds 24.8 %). Where the driven
    axles read 1 % or more less than the free-rolling reference (the median of their
    factors over 50 m spans), the batch's lower bound holds their reading too and a line
    says so (docs/fusion.md Step 3 rule 7), the same by chunks: here the reference's wheel
    rolls 2 % less than its declared circumference says (it over-reads 2 %). Nothing is
    said of a sound log, nor of one whose reference reads less."""
    from slipslide.chunked import compensate_chunked
    from slipslide.pipeline import compensate_log

    rate = 50.0
    v, x = motion(rate)
    x = 1.5 * x  # (1.5 km: the check needs 20 spans of 50 m)
    t = np.arange(v.size) / rate
    a, b = counts(x * 1.02, FREE), counts(x, DRIVEN)
    lines = _said_both_ways(tmp_path, t, a, b, "driven axles read")
    assert len(lines) == 1 and "read 2.0 % less than" in lines[0], lines
    log, axles = _two_axle_log(tmp_path, t, a, b)
    train = compensate_log(log, axles).train
    assert train is not None
    D, lo, hi = train.distance_m, train.distance_lo_m, train.distance_hi_m
    assert abs(D[-1] - x[-1] * 1.02) < 0.01 * x[-1]  # it follows the reference
    assert ((lo <= x) & (x <= hi)).all()
    assert D[-1] - lo[-1] > 0.018 * D[-1]
    chunked = compensate_chunked(log, axles, tmp_path / "c.csv", chunk_rows=700)
    assert chunked.warnings == compensate_log(log, axles).warnings
    by_chunks = pacsv.read_csv(tmp_path / "c.csv")
    for name, mine in (("train_distance_lo_m", lo), ("train_distance_hi_m", hi)):
        assert np.allclose(by_chunks.column(name).to_numpy(), mine, rtol=0, atol=1e-9)
    assert not _said_both_ways(tmp_path, t, counts(x, FREE), b, "driven axles read")
    assert not _said_both_ways(tmp_path, t, counts(x * 0.98, FREE), b, "driven axles read")


def test_an_axle_that_stops_counting_mid_run_is_warned_of_in_both_paths(tmp_path: Path) -> None:
    """A new user's free axle stuck from 200 s on: no warning, 1.34 m off. Now a line names
    the axle and the row it stopped at, the same by chunks; axles that stop together at
    the end (a stop) are not warned of."""
    rate = 50.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    a, b = counts(x, FREE), counts(x, DRIVEN)
    stuck = a.copy()
    stuck[3000:] = stuck[3000]  # counts nothing from sample 3001 on (60 s, the train at speed)
    whole = _said_both_ways(tmp_path, t, stuck, b, "counts nothing")  # (no pause as well)
    first = int(np.flatnonzero(stuck == stuck[-1])[0])  # its last pulse's sample
    assert len(whole) == 1 and f"axle 'a' counts nothing from row {first + 2} on" in whole[0]
    assert not _said_both_ways(tmp_path, t, a, b, "counts nothing")


def test_an_axle_that_pauses_mid_run_is_warned_of_in_both_paths(tmp_path: Path) -> None:
    """An independent generator's finding: a counter that froze for 30-40 s and went on,
    its pulses lost, got no warning (the fusion left it out, rightly). Now one line per
    axle says how many such still spans it had and the rows of the longest, the same by
    chunks; a log whose wheels never pause while another counts gets none."""
    rate = 50.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    a, b = counts(x, FREE), counts(x, DRIVEN)
    paused = a.copy()
    paused[2000:2600] = paused[2000]  # 12 s without a pulse, the train at speed
    paused[2600:] -= paused[2600] - paused[2000]  # then on, the pulses of the pause lost
    assert np.all(np.diff(paused) >= 0)
    whole = _said_both_ways(tmp_path, t, paused, b, "counts nothing over")
    first = int(np.flatnonzero(paused == paused[2000])[0])  # its last pulse before the pause
    assert len(whole) == 1, whole
    assert "axle 'a' counts nothing over 1 span" in whole[0]
    assert f"(the longest rows {first + 2}-{2600 + 1}," in whole[0], whole[0]
    assert not _said_both_ways(tmp_path, t, a, b, "counts nothing")


def test_a_free_rolling_axle_that_counts_spurious_pulses_is_left_out_and_warned_of(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The fourth generator's log 17: the only free-rolling sensor counted 20 spurious pulses
    a second while the train moved, the fusion followed it (186 m over 8.7 km) and nothing
    warned. Its count jitters about each second's trend by far more than counting gives
    (about 1/6 pulse^2), and it counts more than the driven wheel, which a free-rolling
    wheel cannot: the batch fusion leaves it out (docs/fusion.md Step 3 rule 0b), names it
    faulty, and one line says so; the chunked path leaves such a log to the whole-log path.
    The same sensor without them, and a driven wheel that slips for 8 s, get no line."""
    from slipslide.chunked import NotChunkable, compensate_chunked
    from slipslide.pipeline import compensate_log

    rate = 50.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    a, b = counts(x, FREE), counts(x, DRIVEN)
    rng = np.random.default_rng(3)
    noisy = a + np.cumsum(rng.poisson(20.0 / rate, v.size) * (v > 1.0))
    log, axles = _two_axle_log(tmp_path, t, noisy, b)
    res = compensate_log(log, axles)
    lines = [w for w in res.warnings if "pulse jitter" in w]
    assert len(lines) == 1 and "axle 'a' counts with " in lines[0], lines
    ratio = float(lines[0].split("counts with ")[1].split("x")[0])
    assert ratio > 2.5, lines[0]
    assert "% more than the other axles" in lines[0] and "left out of the fusion" in lines[0]
    # nor does the factor check call the distance untrustworthy for it (a newcomer's log)
    assert not [w for w in res.warnings if "count a distance off" in w], res.warnings
    train = res.train
    assert train is not None and train.faulty == ["a"] and not train.dead
    assert not train.used["a"].any() and (train.state["a"] == 1).all()
    assert np.array_equal(
        train.axle_distance_raw_m["a"], (noisy - noisy[0]) * FREE.pulse_distance_m
    )
    over = train.axle_distance_raw_m["a"][-1] - x[-1]
    assert over > 20.0, over  # what following it cost
    assert np.max(np.abs(train.distance_m - x)) < 0.5
    with pytest.raises(NotChunkable, match="spurious"):
        compensate_chunked(log, axles, tmp_path / "o.csv", chunk_rows=700)
    assert not (tmp_path / "o.csv").exists()
    # the command's table marks it, its state column is 1 throughout, the fleet row names it
    out = tmp_path / "out.csv"
    code, table, err = _run(
        capsys, "compensate", str(log), "--axles", str(axles), "-o", str(out), "--chunk-rows", "700"
    )
    assert code == 0, err
    row = next(line for line in table.splitlines() if line.startswith("a "))
    assert row.endswith("  faulty"), table
    written = pacsv.read_csv(out)
    assert set(written.column("a_state").to_pylist()) == {1}
    assert set(written.column("a_used").to_pylist()) == {0}
    from slipslide.fleet import summarise

    fleet = summarise(res.columns(), res.summary(), sample_rate_hz=rate, method="fusion")
    assert fleet["axles_faulty"] == "a" and fleet["axles_dead"] == ""
    # fuse() itself says so in its result's warnings
    from slipslide.fusion import fuse

    direct = fuse({"a": noisy, "b": b}, {"a": FREE, "b": DRIVEN}, rate)
    assert direct.faulty == ["a"] and any("'a' counts spurious" in w for w in direct.warnings)
    assert not _said_both_ways(tmp_path, t, a, b, "pulse jitter")
    slipping = counts(wheel_distance(v + bump(t, 40.0, 8.0, 1.0), rate), DRIVEN)
    assert not _said_both_ways(tmp_path, t, a, slipping, "pulse jitter")


def _same_causal(batch: FusionResult, res: FusionResult) -> None:
    """``fuse(smooth=False)``'s result and the streaming unit's recorded one, bit for bit:
    the train's outputs, and per axle its state, use and compensated distance."""
    for field in ("distance_m", "distance_lo_m", "distance_hi_m", "speed_mps", "accel_mps2"):
        assert np.array_equal(getattr(batch, field), getattr(res, field)), field
    for name in res.state:
        for part in ("state", "used", "axle_distance_m"):
            assert np.array_equal(getattr(batch, part)[name], getattr(res, part)[name]), part


def _stops(rate: float) -> np.ndarray:
    """Three runs between stops: 0.5 m/s^2 for 30 s, 60 s at 15 m/s, 0.8 m/s^2 of braking
    to the stop, 30 s standing; the distance (m) at ``rate``."""
    phases = [(0.5, 30.0), (0.0, 60.0), (-0.8, 18.75), (0.0, 30.0)]
    acc = np.concatenate([np.full(int(s * rate), a) for a, s in phases * 3])
    v = np.clip(np.cumsum(acc) / rate, 0.0, 15.0)
    return np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) / rate])


def _streamed(c: dict[str, np.ndarray], axles: dict[str, Axle], rate: float) -> TrainOdometer:
    """The counts ``c`` streamed row by row (``record=True``); each row's estimate's
    axle states and use checked against the recorded result."""
    from slipslide.observer.start import start_samples

    odo = TrainOdometer(axles, rate, record=True)
    rows = np.stack([c[n] for n in axles], axis=1) % 65536
    estimates = [odo.update(row) for row in rows]
    res = odo.finish()
    for k in range(start_samples(rate) - 1, rows.shape[0]):
        assert estimates[k].state == {n: int(res.state[n][k]) for n in axles}, k
        assert estimates[k].used == {n: bool(res.used[n][k]) for n in axles}, k
    return odo


@pytest.mark.parametrize("dies_s", [0.0, 200.0])
def test_streaming_takes_a_dead_free_axle_as_standing_through_the_stops(dies_s: float) -> None:
    """Docs/fusion.md, Streaming rule 0: a free-rolling sensor that gives no pulse while
    the driven axle runs 10 m is dead. Before, the causal filter took it back at each stop
    (it agrees with a standing train) and, preferring it, held the train standing as it
    started again: 38.5 m off over three starts with the sensor dead from the first row,
    22.1 m with it dying at 200 s; now 7.2 m (the first start, before the judgement) and
    0.04 m. It stays out until it counts again; dead from the first row, Step 2 starts
    again from the driven axle once it is judged dead. The recorded streamed result
    equals ``fuse(smooth=False)`` bit for bit."""
    rate = 20.0
    x = _stops(rate)
    t = np.arange(x.size) / rate
    a, b = counts(x, FREE), counts(x, DRIVEN)
    k = int(dies_s * rate)
    c = {"a": np.where(t < dies_s, a, a[k]), "b": b}
    axles = {"a": FREE, "b": DRIVEN}
    odo = _streamed(c, axles, rate)
    res = odo.finish()
    _same_causal(fuse(c, axles, rate, smooth=False), res)
    err = res.distance_m - x
    said = [w for w in odo.warnings if "given no pulse" in w]
    assert len(said) == 1 and said[0].startswith("axle 'a' has given no pulse"), odo.warnings
    judged = int(said[0].split("by row ")[1].split(")")[0]) - 1  # (rows count from 1)
    assert not res.used["a"][judged + 1 :].any()  # never back: it never counts again
    assert np.abs(err[judged + 1 :]).max() < 0.1
    assert np.abs(err).max() < (0.1 if dies_s else 7.5)  # (before the judgement: held)
    inside = (res.distance_lo_m <= x) & (x <= res.distance_hi_m)
    assert inside[judged + 1 :].all()
    # a sound sensor: no judgement, the result as before
    sound = _streamed({"a": a, "b": b}, axles, rate)
    assert not [w for w in sound.warnings if "given no pulse" in w]
    assert np.abs(sound.finish().distance_m - x).max() < 0.1


@pytest.mark.parametrize("rate", [10.0, 50.0])
def test_a_free_sensor_counting_while_the_train_stands_does_not_move_it(rate: float) -> None:
    """Docs/fusion.md Step 2 rule 2, at rest (three or more axles): one free-rolling
    sensor of three that counts about 3 spurious pulses a second while the train stands
    (a new user's log, stop 37) is one wheel that turns, not the train. Before, it was
    the preferred reference and the sound driven axles were flagged drifting against it:
    at 10 Hz the batch ended 51.6 m over and the streamed estimate 7.6 m (the faulty axle
    alone 12.3 m). Now both stay within what the sound axles read (measured here: under
    0.2 m at both rates), the faulty axle is a slip while it chatters, and the streamed
    result equals ``fuse(smooth=False)``."""
    # three runs between stops: 0.5 m/s^2 for 30 s, 60 s at 15 m/s, 0.75 m/s^2 of braking
    # for 20 s to the stop, 30 s standing
    phases = [(0.5, 30.0), (0.0, 60.0), (-0.75, 20.0), (0.0, 30.0)]
    acc = np.concatenate([np.full(round(s * rate), a) for a, s in phases * 3])
    v = np.clip(np.concatenate([[0.0], np.cumsum(acc[:-1]) / rate]), 0.0, 15.0)
    v[np.abs(v) < 1e-9] = 0.0
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) / rate])
    t = np.arange(x.size) / rate
    standing = (v == 0.0) & (t > 5.0)
    extra = np.cumsum(np.random.default_rng(5).poisson(3.0 / rate, x.size) * standing)
    a = counts(x, FREE) + extra
    c = {"a": a, "b": counts(x, DRIVEN), "c": counts(x * 1.001, DRIVEN)}
    axles = {"a": FREE, "b": DRIVEN, "c": DRIVEN}
    assert (extra[-1] * FREE.pulse_distance_m) > 5.0  # the faulty axle alone: metres over
    batch = fuse(c, axles, rate)
    odo = _streamed(c, axles, rate)
    res = odo.finish()
    _same_causal(fuse(c, axles, rate, smooth=False), res)
    for out in (batch, res):
        assert np.abs(out.distance_m - x).max() < 0.3
        assert np.all((out.distance_lo_m <= x) & (x <= out.distance_hi_m))
        late = standing & (np.cumsum(standing) % int(30 * rate) > int(10 * rate))
        assert np.mean(out.state["a"][late] == 1) > 0.9  # a slip: it turns, the train not
        assert not out.used["a"][late].any()
        assert not (out.state["b"][standing] | out.state["c"][standing]).any()


def test_streaming_takes_a_free_bogie_back_when_it_counts_again() -> None:
    """Streaming rule 0: a free-rolling bogie's two sensors that give nothing for the
    first 30 s are dead from the row the driven ones have run 10 m, the driven axles the
    reference (Step 2's parameters without free-rolling axles: 28.4 m short before, as
    stand-ins flagged against a tracker that follows them weakly; now 7.1 m, the first
    start), and taken back once they count. One sensor that counts while the train stands does not make the others
    dead (rule 0's majority)."""
    rate = 20.0
    x = _stops(rate)[: int(300 * rate)]
    t = np.arange(x.size) / rate
    a, b = counts(x, FREE), counts(x * 1.003, DRIVEN)  # (the driven wheels creep 0.3 %)
    k = int(30.0 * rate)
    late = np.where(t < 30.0, 0, a - a[k])
    c = {"f1": late, "f2": late, "d1": b, "d2": b}
    axles = {"f1": FREE, "f2": FREE, "d1": DRIVEN, "d2": DRIVEN}
    odo = _streamed(c, axles, rate)
    res = odo.finish()
    _same_causal(fuse(c, axles, rate, smooth=False), res)
    assert len([w for w in odo.warnings if "given no pulse" in w]) == 2
    assert res.used["f1"][t > 60].mean() > 0.9  # back, the reference again
    assert np.abs(res.distance_m - x).max() < 7.5
    assert abs(res.distance_m[-1] - x[-1]) < 1.5
    # chatter while standing: 10 spurious pulses a second on one of three sensors (15 m
    # over a 30 s stop), the other two standing with the train
    standing = np.diff(x, prepend=0.0) == 0.0
    chatter = a + np.cumsum(standing * (np.arange(x.size) % 2 == 0))
    c = {"f1": chatter, "f2": a, "d1": b}
    three = {"f1": FREE, "f2": FREE, "d1": DRIVEN}
    odo = _streamed(c, three, rate)
    assert not [w for w in odo.warnings if "given no pulse" in w], odo.warnings
    _same_causal(fuse(c, three, rate, smooth=False), odo.finish())


def test_the_streaming_unit_leaves_out_a_free_axle_that_counts_spurious_pulses() -> None:
    """The fifth generator's streamed logs followed their faulty sensors (log 02: 340 m).
    The streaming unit runs the batch's jitter check over the last 300 moving seconds,
    judged every 20 from 120 on, and warns of an axle flagged at three judgements in a
    row, once; a free-rolling one that also reads 1 % more is left out from the next row
    on (docs/fusion.md, Streaming rule 0b): here a free-rolling sensor counting 20
    spurious pulses a second (10 % over), not the sound driven one. Its recorded result
    equals ``fuse(smooth=False)`` bit for bit (the same judgements from the counts), the
    train's distance is near the truth where the faulty axle's is 26 m over, and the
    lower bound, widened by what it over-read, holds the truth from that row on. The same sensor on the
    driven axle is warned of and kept; the sound log gives no warning."""
    from slipslide.fusion.checks import JITTER_FIRST_S, JITTER_JUDGEMENTS

    rate = 50.0
    t = np.arange(0.0, 360.0, 1.0 / rate)
    v = np.minimum(t * 0.5, 10.0)  # accelerate, then cruise at 10 m/s
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) / rate])
    a, b = counts(x, FREE), counts(x, DRIVEN)
    rng = np.random.default_rng(5)
    noise = np.cumsum(rng.poisson(20.0 / rate, v.size) * (v > 1.0))

    def streamed(free: np.ndarray, driven: np.ndarray) -> TrainOdometer:
        odo = TrainOdometer({"a": FREE, "b": DRIVEN}, rate, record=True)
        for k in range(t.size):
            odo.update(np.array([free[k] % 65536, driven[k] % 65536]))
        return odo

    odo = streamed(a + noise, b)
    lines = [w for w in odo.warnings if "pulse jitter" in w]
    assert len(lines) == 1 and lines[0].startswith("axle 'a' counts with "), lines
    assert "% of their counts" in lines[0] and "Left out from the next row on" in lines[0]
    row = int(lines[0].split("by row ")[1].split(")")[0])
    q = max(FREE.pulse_distance_m, DRIVEN.pulse_distance_m)
    moving_from = int(np.argmax(v > q * rate))  # every axle counts > 1 pulse a sample
    first = moving_from + (JITTER_FIRST_S + (JITTER_JUDGEMENTS - 1) * 20) * rate
    assert first - 2 * rate <= row <= first + 2 * rate, (row, first)
    res = odo.finish()
    assert res.faulty == ["a"]
    assert (res.state["a"][row:] == 1).all() and not res.used["a"][row:].any()
    assert res.used["a"][: row - 1].any()  # (used before)
    assert res.used["b"][row:].all()
    over = (a + noise - a[0]) * FREE.pulse_distance_m - x
    assert over[-1] > 25.0
    assert abs(res.distance_m[-1] - x[-1]) < 0.05 * over[-1]
    inside = (res.distance_lo_m <= x) & (x <= res.distance_hi_m)
    assert inside[row:].all()  # (from the row on: before it, the faulty axle led them)
    batch = fuse(
        {"a": a + noise - a[0], "b": b - b[0]}, {"a": FREE, "b": DRIVEN}, rate, smooth=False
    )
    assert batch.faulty == ["a"]
    assert any("Left out from the next sample on" in w for w in batch.warnings)
    _same_causal(batch, res)

    kept = streamed(a, b + noise)  # a driven axle over-reads as a slip does: kept
    lines = [w for w in kept.warnings if "pulse jitter" in w]
    assert len(lines) == 1 and lines[0].startswith("axle 'b' counts with "), lines
    assert "goes on using it" in lines[0] and not kept.finish().faulty
    assert not [w for w in streamed(a, b).warnings if "pulse jitter" in w]


def test_the_streaming_unit_leaves_out_a_free_axle_that_drops_pulses() -> None:
    """Streaming rule 0b, the other way (docs/fusion.md): a free-rolling sensor that
    loses each pulse with probability 0.1 jitters and reads 10 % less; the causal
    filter cannot know that its slow spans will go on (the batch leaves them out as
    slides over the whole log), so the streaming unit leaves it out from the row after
    its third judgement: state 2 (it reads slower than the train, as a slide), unused,
    its raw distance its own count. The driven axle carries the train from there (54 m
    over at the end before the rule, 11 m with it, 6 m of which before the row), the
    bounds holding the truth from that row on, and the recorded result equals
    ``fuse(smooth=False)`` bit for bit."""
    rate = 50.0
    t = np.arange(0.0, 360.0, 1.0 / rate)
    v = np.minimum(t * 0.5, 10.0)
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) / rate])
    a, b = counts(x, FREE), counts(x, DRIVEN)
    rng = np.random.default_rng(11)
    kept = np.concatenate([[a[0]], a[0] + np.cumsum(rng.binomial(np.diff(a), 0.9))])
    odo = TrainOdometer({"a": FREE, "b": DRIVEN}, rate, record=True)
    for k in range(t.size):
        odo.update(np.array([kept[k] % 65536, b[k] % 65536]))
    [line] = [w for w in odo.warnings if "pulse jitter" in w]
    assert line.startswith("axle 'a' counts with ") and "dropped pulses" in line, line
    assert "Left out from the next row on" in line, line
    assert -11.0 < float(line.split("), and ")[1].split(" %")[0]) < -9.0, line
    row = int(line.split("by row ")[1].split(")")[0])
    res = odo.finish()
    assert res.faulty == ["a"]
    assert (res.state["a"][row:] == 2).all() and not res.used["a"][row:].any()
    assert res.used["b"][row:].mean() > 0.98  # (a coast begun before the row: 3 s)
    raw = (kept - kept[0]) * FREE.pulse_distance_m
    np.testing.assert_allclose(res.axle_distance_raw_m["a"], raw, rtol=0, atol=1e-9)
    assert x[-1] - raw[-1] > 300.0  # what the faulty sensor under-read
    error = res.distance_m - x
    assert abs(error[-1]) < 12.0 and abs(error[-1] - error[row]) < 5.0
    inside = (res.distance_lo_m <= x) & (x <= res.distance_hi_m)
    assert inside[row:].all()
    batch = fuse({"a": kept - kept[0], "b": b - b[0]}, {"a": FREE, "b": DRIVEN}, rate, smooth=False)
    assert batch.faulty == ["a"]
    _same_causal(batch, res)


def _columns(d: np.ndarray, a: int, b: int) -> np.ndarray:
    return d[:, a:b]


def test_noisy_counting_does_not_depend_on_the_chunks() -> None:
    """:func:`slipslide.fusion.checks.noisy_counting` read by chunks of 7, 50 and 1000
    samples finds what it finds in one read, to the bit; speed channels (no pulse
    distance) are not looked at."""
    from slipslide.fusion.checks import noisy_counting

    rng = np.random.default_rng(2)
    rate, size = 20.0, 1200
    for _ in range(10):
        n = int(rng.integers(2, 5))
        q = rng.uniform(0.02, 0.05, n)
        steps = rng.poisson(rng.uniform(2.0, 6.0, (n, 1)) * (1 + rng.random((n, size)) * 0.5))
        steps[0] += rng.poisson(rng.uniform(0.0, 2.0), size)  # maybe noisy
        d = np.cumsum(steps, axis=1) * q[:, None]
        names = [f"x{i}" for i in range(n)]
        pulses = [float(v) for v in q]
        want = noisy_counting(names, pulses, partial(_columns, d), size, size, rate)
        for chunk in (7, 50, 1000):
            got = noisy_counting(names, pulses, partial(_columns, d), size, chunk, rate)
            assert got == want
        speed = [None, *pulses[1:]]
        got = noisy_counting(names, speed, partial(_columns, d), size, 50, rate)
        assert all(g[0] != "x0" for g in got)


def test_paused_counting_does_not_depend_on_the_chunks() -> None:
    """:func:`slipslide.fusion.checks.paused_counting` read by chunks of 7, 50 and 1000
    samples gives what a direct scan of each axle's still spans gives (a still span
    counts while at least half of the axles count on)."""
    from slipslide.fusion.checks import paused_counting
    from slipslide.fusion.settings import DEAD_MOVE_M

    def direct(d: np.ndarray) -> list[tuple[str, int, int, int, float]]:
        n, size = d.shape
        found = []
        for i in range(n):
            spans, best = 0, (0, 0, 0.0)
            changes = [0, *(k for k in range(1, size) if d[i, k] != d[i, k - 1])]
            for k0, k1 in itertools.pairwise(changes):  # still from k0 to k1 - 1
                # at least half of the axles count on: the need-th largest of the others
                others = sorted((d[j, k1 - 1] - d[j, k0] for j in range(n) if j != i), reverse=True)
                gain = others[(n + 1) // 2 - 1] if others else 0.0
                if gain > DEAD_MOVE_M:
                    spans += 1
                    if gain > best[2]:
                        best = (k0 + 1 if k0 > 0 else 0, k1 - 1, float(gain))
            if spans:
                found.append((f"x{i}", spans, *best))
        return found

    rng = np.random.default_rng(1)
    for _ in range(30):
        n, size = int(rng.integers(1, 6)), int(rng.integers(50, 400))
        step = rng.random((n, size)) * rng.choice(
            [0.0, 1.0, 3.0], size=(n, size), p=[0.3, 0.5, 0.2]
        )
        d = np.cumsum(step, axis=1)
        want = direct(d)
        for chunk in (7, 50, 1000):
            got = paused_counting([f"x{i}" for i in range(n)], partial(_columns, d), size, chunk)
            assert [g[:4] for g in got] == [w[:4] for w in want]
            assert np.allclose([g[4] for g in got], [w[4] for w in want])


def test_train_odometer_from_a_file_without_vehicle_limits_warns(tmp_path: Path) -> None:
    axles = tmp_path / "axles.toml"
    axles.write_text("sample_rate_hz = 100.0\n[axles.a]\ncircumference_m = 3.0\n")
    odo = TrainOdometer.from_axles_file(axles)
    assert len(odo.warnings) == 1 and "no [vehicle] table" in odo.warnings[0], odo.warnings
    axles.write_text(axles.read_text().replace("[axles.a]", '[vehicle]\nclass = "tram"\n[axles.a]'))
    assert TrainOdometer.from_axles_file(axles).warnings == []


def test_streaming_warns_of_dither_once_an_axle_and_of_a_spike_on_the_last_row(
    tmp_path: Path,
) -> None:
    """A new user's finding: the batch warned of held dither and of a one-sample spike on
    a log's last row, the streaming unit of neither. Now it warns of each axle's first
    dither (in the buffered first second too) and, at finish(), of a value held on the
    last row, naming the rows the batch names."""
    import re

    from slipslide.pipeline import compensate_log

    rate = 100.0
    t = np.arange(0.0, 30.0, 1 / rate)
    x = wheel_distance(np.minimum(t, 10.0), rate)
    c = np.floor(x / (3.0 / 60)).astype(np.int64) + 1000
    a, b = c.copy(), c.copy()
    a[50:60:2] -= 1  # a pulse back, in the first (buffered) second
    b[2000] = b[1999] - 2  # two back, at 20 s
    a[-1] += 20000  # a spike on the last row
    write_csv(tmp_path / "log.csv", {"time_s": t, "a": a, "b": b})
    axles = tmp_path / "axles.toml"
    axles.write_text(
        'sample_rate_hz = 100.0\n[vehicle]\nclass = "tram"\n'
        "[axles.a]\ncircumference_m = 3.0\npowered = false\n[axles.b]\ncircumference_m = 3.0\n"
    )
    batch = compensate_log(tmp_path / "log.csv", axles).warnings
    odo = TrainOdometer.from_axles_file(axles, record=True)
    for i in range(t.size):
        odo.update([a[i], b[i]])
    assert len([w for w in odo.warnings if "pulses below" in w]) == 2, odo.warnings
    odo.finish()
    odo.finish()  # (said once)
    for name in ("a", "b"):
        (line,) = [w for w in batch if f"axle '{name}'" in w and "pulses below" in w]
        (mine,) = [w for w in odo.warnings if f"axle '{name}'" in w and "pulses below" in w]
        first = re.search(r"rows? (\d+)", line).group(1)  # type: ignore[union-attr]
        assert f"(row {first};" in mine, (line, mine)
    (spike,) = [w for w in batch if "spike" in w]
    (mine,) = [w for w in odo.warnings if "spike" in w]
    assert "row 3000" in spike and "row 3000," in mine, (spike, mine)


@pytest.mark.parametrize("smooth", [True, False])
def test_slip_bursts_closer_than_the_readmission_are_one_interval(smooth: bool) -> None:
    """Docs/fusion.md Step 3 rule 9: a new user's slip read as 30.14-30.16 s and
    30.26-35.72 s, the demo's 50 true events as 94 intervals. Two bursts 0.4 s apart,
    between which the axle is never taken back (readmit_s = 1 s), are one interval that
    ends on the second's last anomalous sample; its correction is the whole slip's."""
    rate = 100.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    slip = v + bump(t, 20.0, 1.0, 1.5) + bump(t, 21.4, 1.0, 1.5)
    axles = {"free": FREE, "driven": DRIVEN, "driven2": DRIVEN}
    c = {
        "free": counts(x, FREE),
        "driven": counts(wheel_distance(slip, rate), DRIVEN),
        "driven2": counts(x, DRIVEN, 0.1),
    }
    res = fuse(c, axles, rate, vehicle=Vehicle.of_class("passenger"), smooth=smooth)
    (one,) = [iv for iv in res.intervals if iv.axle == "driven"]
    # (the smoother's backward pass flags the first rise 1.2 s early, as in the test above)
    assert one.kind == "slip" and 18.5 < one.start_s < 20.5 and 22.0 < one.end_s < 24.0, one
    over = res.axle_distance_raw_m["driven"] - res.axle_distance_m["driven"]
    assert abs(-one.correction_m - (over[one.end] - over[one.start - 1])) < 1e-9
    assert one.correction_m < -1.0
    if smooth:  # every sample of it says slip
        assert (res.state["driven"][one.start : one.end + 1] == 1).all()
    # its ends are anomalous samples: the left-out ones after it are in no interval
    assert res.replaced["driven"][one.end + 1]


def test_streaming_refuses_an_implausible_accelerometer_value_as_the_readers_do() -> None:
    # a new user's finding: TrainOdometer took 55 m/s^2, which compensate refuses
    odo = TrainOdometer({"a": Axle(circumference_m=3.0, powered=False)}, 100.0, accel=True)
    odo.update([0], 19.5)
    with pytest.raises(
        InputError, match=r"field 'accel': -55 m/s\^2 is not a plausible specific force"
    ):
        odo.update([1], -55.0)


def test_streaming_rows_stamped_off_their_grid_fill_no_gap() -> None:
    """The readers' grid (counter.step_periods) row by row: rows stamped up to 0.35 of a
    period off their grid point are one period apart, as without their times (a new
    user's 100 Hz stream with 1.5 ms of jitter ended 1.8-2.2 m off)."""
    rate = 100.0
    _, x = motion(rate)
    c = counts(x, FREE)
    t = np.arange(c.size) / rate + np.random.default_rng(5).uniform(-0.0035, 0.0035, c.size)
    assert (np.diff(t) > 0.015).sum() > 20  # steps rounding alone to two periods
    timed = TrainOdometer({"a": FREE}, rate)
    plain = TrainOdometer({"a": FREE}, rate)
    for i in range(c.size):
        a = timed.update([c[i]], time_s=float(t[i]))
        b = plain.update([c[i]])
    assert a == b and timed.warnings == plain.warnings == []


@pytest.mark.parametrize("smooth", [True, False])
def test_a_free_axle_sliding_slowly_under_braking_is_outrun_by_the_driven_one(
    smooth: bool,
) -> None:
    """The braking witness (docs/fusion.md Step 2 rule 2, no accelerometer): the only
    free-rolling wheel slides 40 % deep over 10 s, slowly enough to be followed below the
    gates, while the train brakes at 0.5 m/s^2 and the driven wheel rolls with it. No wheel
    turns faster than a braking train: the driven one takes over. Before the rule the
    distance ended 12.7 m short, the truth outside the bounds on 21 % of the samples."""
    rate = 100.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    dip = 1.0 - bump(t, 90.0, 10.0, 0.4)  # the wheel's share of the train's speed
    axles = {"free": FREE, "driven": DRIVEN}
    c = {"free": counts(wheel_distance(v * dip, rate), FREE), "driven": counts(x, DRIVEN, 0.7)}
    res = fuse(c, axles, rate, vehicle=Vehicle.of_class("freight"), smooth=smooth)
    assert np.abs(res.axle_distance_raw_m["free"] - x).max() > 12.0
    # the causal filter waits readmit_s for the evidence; the smoother mends that too
    assert np.abs(res.distance_m - x).max() < (0.2 if smooth else 1.5)
    assert np.all(res.distance_lo_m <= x) and np.all(x <= res.distance_hi_m)
    middle = int(95 * rate)
    assert res.used["driven"][middle] and not res.used["free"][middle]
    assert res.used["free"][int(115 * rate)]  # back on the free-rolling axle once it rolls


def test_the_causal_filter_takes_two_driven_axles_slower_than_its_coast_as_the_train() -> None:
    """The common mode with an accelerometer and driven axles only, in the causal filter
    alone (docs/fusion.md Step 2 rule 2): both driven wheels slip in bursts while the
    accelerometer's bias rises by 0.15 m/s^2, so the coast on it runs high; between the
    bursts both wheels roll with the train, slower than the coast: the prediction is high,
    not every wheel sliding (none slides while the train accelerates), once they have been
    slower for readmit_s. Before: 45 m over, the truth outside the bounds on 13 % of the
    samples; now 6.9 m (the raw axles 3.5 m: the bursts are still coasted over). The
    smoother's passes keep the rule without this case (their gaps are bridged from both
    ends)."""
    rate = 100.0
    v, x = motion(rate)
    t = np.arange(v.size) / rate
    starts = np.arange(5.0, 30.0, 5.0)
    slip_a = sum(bump(t, s, 2.0, 0.8) for s in starts)
    slip_b = sum(bump(t, s + 0.5, 2.0, 0.7) for s in starts)
    other = Axle(circumference_m=2.9714, powered=True)
    axles = {"a": DRIVEN, "b": other}
    c = {
        "a": counts(wheel_distance(v + slip_a, rate), DRIVEN),
        "b": counts(wheel_distance(v + slip_b, rate), other, 0.6),
    }
    rng = np.random.default_rng(1)
    bias = 0.02 + 0.15 * np.clip((t - 8.0) / 4.0, 0.0, 1.0)
    f = np.gradient(v, 1.0 / rate) + bias + rng.normal(0.0, 0.05, t.size)
    res = fuse(c, axles, rate, accel=f, vehicle=Vehicle.of_class("passenger"), smooth=False)
    raw = min(np.abs(res.axle_distance_raw_m[n] - x).max() for n in axles)
    assert raw > 3.0
    assert np.abs(res.distance_m - x).max() < 10.0
    assert np.all(res.distance_lo_m <= x) and np.all(x <= res.distance_hi_m)


@pytest.mark.parametrize("over", [0.02, -0.02])
def test_streaming_bounds_hold_a_reference_that_over_reads(over: float) -> None:
    """docs/fusion.md, Streaming rule 7: the only free-rolling axle's circumference is
    declared 2 % too large (it reads 2 % over the train, below any jitter check) beside two
    driven axles on the train's speed. The causal filter follows the reference and its
    lower bound, 0.3 % of the distance, leaves the truth behind; from the first kilometre's
    spans on it holds the driven axles' reading too, with a warning naming the row, and the
    recorded stream equals ``fuse(smooth=False)`` bit for bit. Declared 2 % too small (the
    driven axles read more, as creep makes them), nothing widens and nothing is said."""
    rate = 50.0
    t = np.arange(0.0, 300.0, 1 / rate)
    v = np.minimum(t * 0.5, 20.0)
    x = wheel_distance(v, rate)
    true_c = 3.0
    axles = {
        "a": Axle(circumference_m=true_c * (1 + over), powered=False),
        "b": Axle(circumference_m=true_c, powered=True),
        "c": Axle(circumference_m=true_c, powered=True),
    }
    q = true_c / 60
    counts = {n: np.floor(x / q + 0.5 + 0.37 * i).astype(np.int64) for i, n in enumerate(axles)}
    odo = TrainOdometer(axles, rate, record=True)
    lo = np.empty(t.size)
    for k in range(t.size):
        lo[k] = odo.update([int(counts[n][k]) % 65536 for n in axles]).distance_lo_m
    streamed = odo.finish()
    batch = fuse({n: c - c[0] for n, c in counts.items()}, axles, rate, smooth=False)
    np.testing.assert_array_equal(streamed.distance_lo_m, batch.distance_lo_m)
    first = int(rate)  # (the first second's estimates are provisional, unbounded)
    np.testing.assert_array_equal(streamed.distance_lo_m[first:], lo[first:])
    np.testing.assert_array_equal(streamed.distance_m, batch.distance_m)
    truth = x - x[0]
    said = [w for w in odo.warnings if "Streaming rule 7" in w]
    if over > 0:
        assert streamed.distance_m[-1] - truth[-1] > 0.01 * truth[-1]  # it follows a
        km = int(np.searchsorted(truth, 1100.0))
        assert np.all(lo[km:] <= truth[km:] + 1e-9)
        assert np.mean(lo > truth + 1e-9) > 0.001  # before the first km it could not know
        assert len(said) == 1 and "2.0 % less" in said[0] and "by row " in said[0]
        assert [w for w in batch.warnings if "Streaming rule 7" in w]
    else:
        assert not said
        assert not [w for w in batch.warnings if "Streaming rule 7" in w]


def test_the_dead_spans_are_the_same_read_whole_or_by_chunks() -> None:
    """Docs/fusion.md Step 3 rule 0c: ``dead_spans`` and ``span_outs`` read the measured
    distances a chunk at a time (the chunked batch, slipslide.chunked) or whole; both give
    the spans of the rule's plain reading (each silent run, dead where more than half of
    the other counters ran over 10 m), and the same out samples."""
    from slipslide.fusion.dead import dead_spans, span_mask, span_outs

    def plain(y: np.ndarray, counters: list[int]) -> np.ndarray:
        n, N = y.shape
        dead = np.zeros((n, N), dtype=bool)
        for i in counters:
            others = [j for j in counters if j != i]
            counted = np.flatnonzero(np.diff(y[i]) != 0) + 1
            firsts = np.concatenate([[1], counted + 1])
            lasts = np.concatenate([counted - 1, [N - 1]])
            for a, b in zip(firsts, lasts, strict=True):
                if b >= a and 2 * int((np.abs(y[others, b] - y[others, a - 1]) > 10.0).sum()) > len(
                    others
                ):
                    dead[i, a : b + 1] = True
        return dead

    rng = np.random.default_rng(7)
    for _ in range(120):
        n, N = int(rng.integers(2, 6)), int(rng.integers(1, 300))
        inc = rng.poisson(rng.uniform(0, 3), (n, N)) * (rng.random((n, N)) < rng.uniform(0.05, 1))
        for i in range(n):
            if rng.random() < 0.6:
                a = int(rng.integers(0, N))
                inc[i, a : int(rng.integers(a, N + 1))] = 0
        y = np.cumsum(inc, axis=1) * rng.uniform(0.05, 1.0, (n, 1))
        counters = sorted(rng.choice(n, int(rng.integers(2, n + 1)), replace=False).tolist())
        want = plain(y, counters)
        outs = None
        read = partial(lambda y, a, b: y[:, a:b], y)
        for rows in (N, 1, 7, 64):
            spans = dead_spans(read, N, counters, rows)
            got = span_mask([(i, a, b, b + 1) for i, a, b in spans], n, 0, N)
            assert np.array_equal(got.astype(bool) if got.size else np.zeros((n, N), bool), want)
            out = sorted(span_outs(read, spans, counters, 10.0, 0.1, rows))
            assert outs is None or out == outs
            outs = out
    # by hand: a wheel locked under braking (10 Hz: braking at 1 m/s^2 from 10 m/s over
    # 10 s, 5 s standing, then 0.5 m/s^2) is out only once the train moves after the
    # stop; one that stops at a steady speed is out from its first silent sample
    rate = 10.0
    t = np.arange(0, 40, 1 / rate)
    v = np.where(
        t < 10, 10.0, np.where(t < 20, 10.0 - (t - 10), np.where(t < 25, 0.0, 0.5 * (t - 25)))
    )
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2 / rate)])
    y = np.stack([np.floor(x / 0.05) * 0.05] * 3)
    locked = y.copy()
    locked[0, 150:] = locked[0, 149]  # from 15 s: braking (it never counts again)
    spans = dead_spans(lambda a, b: locked[:, a:b], t.size, [0, 1, 2], t.size)
    assert spans == [(0, 150, t.size - 1)]
    ((_, a, b, out),) = span_outs(lambda a, b: locked[:, a:b], spans, [0, 1, 2], rate, 0.1, 50)
    first_move = 1 + int(
        np.flatnonzero((np.diff(locked[1]) != 0) & (np.arange(1, t.size) > 250))[0]
    )
    assert (a, b, out) == (150, t.size - 1, first_move)
    steady = y.copy()
    steady[0, 50:] = steady[0, 49]  # from 5 s: 10 m/s, not braking
    ((_, a, _, out),) = span_outs(
        lambda a, b: steady[:, a:b],
        dead_spans(lambda a, b: steady[:, a:b], t.size, [0, 1, 2], t.size),
        [0, 1, 2],
        rate,
        0.1,
        50,
    )
    assert out == a == 50
