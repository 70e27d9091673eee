"""The second log generator (slipslide.railsim): formats, truth, physics, determinism."""

from __future__ import annotations

import dataclasses
import itertools
import tomllib

import numpy as np
import pytest

from slipslide import railsim
from slipslide.errors import InputError
from slipslide.railsim import engine
from slipslide.railsim.adhesion import CONDITIONS, adhesion_coefficient
from slipslide.railsim.sensors import AccelerometerModel, counter_values
from slipslide.railsim.truth import EVENT_THRESHOLD_MPS, MERGE_GAP_S

SHORT = (70.0, 100.0)


def short(name: str, **changes) -> railsim.RailScenario:
    """A built-in scenario cut to about a minute and a half of train time."""
    return dataclasses.replace(railsim.SCENARIOS[name], duration_s=SHORT, **changes)


@pytest.fixture(scope="module")
def slippery() -> railsim.RailRun:
    sc = short("mu-adhesion-limited", stops=(0, 0), patch_places=("departure",))
    return railsim.generate(sc, np.random.default_rng(5))


@pytest.fixture(scope="module")
def clean() -> railsim.RailRun:
    return railsim.generate(short("clean-dry"), np.random.default_rng(2))


def unwrap(raw: np.ndarray, bits: int) -> np.ndarray:
    steps = np.diff(raw) % (1 << bits)
    return np.concatenate([[0], np.cumsum(steps)])


def test_same_seed_same_run_other_seed_other_run() -> None:
    sc = short("tram-8axle")
    a = railsim.generate(sc, np.random.default_rng(11))
    b = railsim.generate(sc, np.random.default_rng(11))
    c = railsim.generate(sc, np.random.default_rng(12))
    assert a.axle_names == b.axle_names
    for name in a.axle_names:
        np.testing.assert_array_equal(a.counters[name], b.counters[name])
    np.testing.assert_array_equal(a.distance_m, b.distance_m)
    if a.accel_mps2 is not None:
        np.testing.assert_array_equal(a.accel_mps2, b.accel_mps2)
    assert a.events == b.events
    assert a.time_s.size != c.time_s.size or not np.array_equal(a.distance_m, c.distance_m)
    assert a.wheels[0].circumference_true_m != c.wheels[0].circumference_true_m


def test_physics_does_not_depend_on_the_log_rate() -> None:
    sc = short("single-axle")
    slow = railsim.generate(sc, np.random.default_rng(4), sample_rate_hz=10.0)
    fast = railsim.generate(sc, np.random.default_rng(4), sample_rate_hz=100.0)
    common = fast.time_s[::10][: slow.time_s.size]
    np.testing.assert_allclose(slow.time_s[: common.size], common, atol=1e-9)
    np.testing.assert_allclose(
        slow.distance_m[: common.size], fast.distance_m[::10][: common.size], atol=1e-6
    )
    w = slow.axle_names[0]
    np.testing.assert_allclose(
        slow.wheel_distance_m[w][: common.size],
        fast.wheel_distance_m[w][::10][: common.size],
        atol=1e-6,
    )


def test_files_parse_and_match_the_run(tmp_path, slippery) -> None:
    import pyarrow.csv as pacsv

    from slipslide.axle import Axle
    from slipslide.io.logs import read_log

    paths = railsim.write_run(slippery, tmp_path / "run")
    assert [p.name for p in paths] == ["log.csv", "axles.toml", "truth.csv", "events.csv"]
    cfg = tomllib.loads(paths[1].read_text())
    assert cfg["sample_rate_hz"] == 100.0
    assert cfg["vehicle"]["class"] == "passenger"
    assert 0.9 <= cfg["vehicle"]["max_accel_mps2"] <= 1.1
    assert 1.5 <= cfg["vehicle"]["max_decel_mps2"] <= 2.5
    assert set(cfg["axles"]) == set(slippery.axle_names)
    axles = {name: Axle(name=name, **spec) for name, spec in cfg["axles"].items()}
    for w in slippery.wheels:
        assert axles[w.name].circumference_m == pytest.approx(w.circumference_declared_m, abs=1e-6)
        assert axles[w.name].powered is w.powered
    log = read_log(paths[0], axles)  # the project's own reader accepts the log
    assert log.sample_rate_hz == pytest.approx(100.0)
    for name in axles:
        np.testing.assert_array_equal(log.counters[name], slippery.counters[name])
    table = pacsv.read_csv(paths[0])
    if slippery.accel_mps2 is None:
        assert "accelerometer" not in cfg and "accel_mps2" not in table.column_names
    else:
        assert cfg["accelerometer"] == {"column": "accel_mps2", "sign": slippery.accel_sign}
        np.testing.assert_allclose(table.column("accel_mps2").to_numpy(), slippery.accel_mps2)
    truth = pacsv.read_csv(paths[2])
    need = ["time_s", "distance_m", "speed_mps", "accel_mps2"]
    for name in axles:
        need += [
            f"{name}_wheel_speed_mps",
            f"{name}_wheel_distance_m",
            f"{name}_adhered_distance_m",
        ]
    assert truth.column_names == need
    np.testing.assert_allclose(truth.column("distance_m").to_numpy(), slippery.distance_m)
    events = pacsv.read_csv(paths[3])
    assert events.column_names == ["axle", "start_s", "end_s", "kind"]
    assert events.num_rows == len(slippery.events) > 0
    assert set(events.column("kind").to_pylist()) <= {"slip", "slide", "stiction", "dead"}


def test_empty_events_file_has_its_header(tmp_path, clean) -> None:
    paths = railsim.write_run(clean, tmp_path)
    assert paths[3].read_text().splitlines() == ['"axle","start_s","end_s","kind"']


def test_counters_give_the_rolled_distance_within_one_pulse(slippery) -> None:
    for w in slippery.wheels:
        raw = slippery.counters[w.name]
        assert raw.min() >= 0 and raw.max() < 1 << w.counter_bits
        pulses = unwrap(raw, w.counter_bits)
        pulse_m = w.circumference_true_m / w.pulses_per_rev
        rolled = slippery.wheel_distance_m[w.name] - slippery.wheel_distance_m[w.name][0]
        err = pulses * pulse_m - rolled
        assert err.max() <= 1e-9 and err.min() > -pulse_m - 1e-9


def test_counter_wraps_and_start_values_differ() -> None:
    run = railsim.generate(short("tram-8axle"), np.random.default_rng(3))
    starts = {int(run.counters[n][0]) for n in run.axle_names}
    assert len(starts) == len(run.axle_names)  # random start values
    raw, counted = counter_values(np.linspace(0, 100.0, 201), 2.0, 100, 8, start=250)
    assert raw.max() < 256 and counted[-1] == 5000
    np.testing.assert_array_equal(unwrap(raw, 8), counted)


def test_dead_bogie_freezes_its_counters_and_loses_those_pulses() -> None:
    run = railsim.generate(railsim.SCENARIOS["bogie-dead"], np.random.default_rng(8))
    dead = [e for e in run.events if e.kind == "dead"]
    assert dead
    axles = {e.axle for e in dead}
    for e in dead:
        inside = (run.time_s >= e.start_s) & (run.time_s <= e.end_s)
        assert np.unique(run.counters[e.axle][inside]).size == 1
        assert 44.0 <= e.duration_s <= 76.0 or e.end_s == run.time_s[-1]
    wheel = {w.name: w for w in run.wheels}
    bogies = {wheel[a].bogie for a in axles}
    assert len(bogies) == 1
    assert axles == {w.name for w in run.wheels if w.bogie in bogies}
    e = dead[0]
    w = wheel[e.axle]
    pulses = unwrap(run.counters[e.axle], w.counter_bits)
    rolled = run.wheel_distance_m[e.axle] - run.wheel_distance_m[e.axle][0]
    lost = rolled - pulses * w.circumference_true_m / w.pulses_per_rev
    before = run.time_s < e.start_s
    after = run.time_s > e.end_s + 0.01
    pulse_m = w.circumference_true_m / w.pulses_per_rev
    assert np.abs(lost[before]).max() <= pulse_m
    # the counter holds the value of the last live sample, one period before start_s
    last_live = e.start_s - 1.0 / run.sample_rate_hz
    moved = np.interp(e.end_s, run.time_s, rolled) - np.interp(last_live, run.time_s, rolled)
    np.testing.assert_allclose(lost[after], moved, atol=2 * pulse_m)


def test_adhered_distance_is_the_scaled_wheel_distance_without_events(clean) -> None:
    assert clean.events == ()
    for w in clean.wheels:
        scale = w.circumference_declared_m / w.circumference_true_m
        np.testing.assert_array_equal(
            clean.adhered_distance_m[w.name], clean.wheel_distance_m[w.name] * scale
        )


def test_adhered_distance_removes_the_event_excess(slippery) -> None:
    for w in slippery.wheels:
        scale = w.circumference_declared_m / w.circumference_true_m
        mine = [e for e in slippery.events if e.axle == w.name]
        gap = slippery.wheel_distance_m[w.name] * scale - slippery.adhered_distance_m[w.name]
        if not mine:
            assert np.abs(gap).max() < 1e-9
            continue
        before = slippery.time_s < mine[0].start_s - 0.02
        assert np.abs(gap[before]).max() < 1e-9
        # slips make the wheel roll further than adhered, slides less
        slip = sum(e.duration_s for e in mine if e.kind == "slip")
        slide = sum(e.duration_s for e in mine if e.kind != "slip")
        if slip > 5 * slide and slip > 1.0:
            assert gap[-1] > 0.1
        # adhered tracks the train within the creep (bounded by 2 % inside events)
        d = slippery.distance_m
        creep_only = slippery.adhered_distance_m[w.name] / scale - d
        assert np.abs(creep_only).max() < 0.02 * d.max() + 0.5


def test_an_unbraked_free_rolling_axle_is_the_physical_reference() -> None:
    run = railsim.generate(short("creep-drift"), np.random.default_rng(3))
    free = [w for w in run.wheels if not w.powered]
    assert free and not free[0].braked
    w = free[0]
    scale = w.circumference_declared_m / w.circumference_true_m
    creep_only = run.adhered_distance_m[w.name] / scale - run.distance_m
    assert np.abs(creep_only).max() < 2e-4 * run.distance_m[-1] + 0.05


def test_events_follow_their_definition(slippery) -> None:
    t, v = slippery.time_s, slippery.speed_mps
    for name in slippery.axle_names:
        mine = [e for e in slippery.events if e.axle == name]
        diff = slippery.wheel_speed_mps[name] - v
        inside = np.zeros(t.size, dtype=bool)
        for e in mine:
            span = (t >= e.start_s) & (t <= e.end_s)
            inside |= span
            if e.kind == "slip":
                assert diff[span].max() > EVENT_THRESHOLD_MPS
            else:
                assert diff[span].min() < -EVENT_THRESHOLD_MPS
        assert not (np.abs(diff[~inside]) > EVENT_THRESHOLD_MPS).any()
        for kind in ("slip", "slide"):
            same = sorted((e for e in mine if e.kind == kind), key=lambda e: e.start_s)
            for a, b in itertools.pairwise(same):
                assert b.start_s - a.end_s >= MERGE_GAP_S


def test_adhesion_law_engine_equals_numpy() -> None:
    for c in CONDITIONS.values():
        for v in (0.0, 0.5, 4.0, 25.0):
            for dv in (-v, -0.3, -1e-3, 0.0, 2e-3, 0.05, 0.4, 3.0):
                mu, slope = engine._adhesion(
                    dv, max(v, 1.0), c.mu0, c.creep_stiffness, c.fall_ratio, c.fall_rate_s_per_m
                )
                assert mu == pytest.approx(float(adhesion_coefficient(dv, v, c)), abs=1e-12)
                h = 1e-7
                if abs(dv) > 1e-6:
                    fd = (
                        adhesion_coefficient(dv + h, v, c) - adhesion_coefficient(dv - h, v, c)
                    ) / (2 * h)
                    assert slope == pytest.approx(float(fd), rel=1e-4, abs=1e-6)


def test_adhesion_levels_are_ordered_and_fall_past_the_peak() -> None:
    dv = np.linspace(0.0, 5.0, 501)
    peaks = {n: adhesion_coefficient(dv, 10.0, c).max() for n, c in CONDITIONS.items()}
    assert 0.3 < peaks["dry"] < 0.4 and 0.12 < peaks["wet"] < 0.2 and peaks["leaves"] < 0.08
    mu = adhesion_coefficient(dv, 10.0, CONDITIONS["wet"])
    k = int(np.argmax(mu))
    assert 0.005 < dv[k] / 10.0 < 0.05  # peak at 0.5-5 % creep
    assert mu[-1] < 0.75 * mu[k]  # the falling branch


def test_accelerometer_noise_and_bias_statistics() -> None:
    rng = np.random.default_rng(1)
    model = AccelerometerModel(
        bias_mps2=0.04,
        drift_mps2=0.0,
        drift_period_s=300.0,
        walk_mps2_per_sqrt_s=0.0,
        noise_mps2=0.03,
        vibration_mps2=(0.1,),
        vibration_hz=(2.5,),
        speed_ref_mps=20.0,
    )
    t = np.arange(60000) / 100.0
    a = 0.2 * np.sin(t / 30.0)
    grade = np.full(t.size, 0.02)
    still = model.measure(t, a, grade, np.zeros(t.size), model.bias(t, rng), rng)
    resid = still - a - 9.81 * grade
    assert resid.mean() == pytest.approx(0.04, abs=0.002)
    assert resid.std() == pytest.approx(0.03, rel=0.05)
    moving = model.measure(t, a, grade, np.full(t.size, 20.0), model.bias(t, rng), rng)
    vib = moving - a - 9.81 * grade - 0.04
    assert vib.std() == pytest.approx(np.sqrt(0.03**2 + 0.1**2 / 2), rel=0.05)
    spectrum = np.abs(np.fft.rfft(vib))
    freq = np.fft.rfftfreq(t.size, 0.01)
    assert 2.0 < freq[np.argmax(spectrum)] < 3.0


def test_accelerometer_channel_in_a_run(slippery) -> None:
    run = railsim.generate(short("passenger-grades", accelerometer=1.0), np.random.default_rng(6))
    assert run.accel_mps2 is not None and run.accel_bias_mps2 is not None
    f = run.accel_mps2 * run.accel_sign
    resid = f - run.true_accel_mps2 - 9.81 * run.sin_grade - run.accel_bias_mps2
    assert abs(resid.mean()) < 0.01
    assert 0.01 < resid.std() < 0.2
    assert np.abs(run.accel_bias_mps2).max() < 0.3


def test_accelerometer_present_in_most_runs_and_mounted_backwards_in_some() -> None:
    from slipslide.railsim.scenario import draw

    sc = railsim.SCENARIOS["passenger-grades"]
    setups = [draw(sc, np.random.default_rng(s)) for s in range(200)]
    present = sum(s.accelerometer for s in setups)
    backwards = sum(s.accelerometer and s.accelerometer_sign == -1 for s in setups)
    assert 160 <= present < 200 and 5 <= backwards <= 60


def test_vehicle_classes_keep_their_limits() -> None:
    from slipslide.railsim.scenario import draw

    limits = {
        "freight": (0.1, 0.3, 0.5, 1.0),
        "passenger": (0.9, 1.1, 1.5, 2.5),
        "tram": (1.2, 1.5, 2.5, 3.0),
    }
    for sc in railsim.SCENARIOS.values():
        for seed in range(20):
            s = draw(sc, np.random.default_rng(seed))
            lo, hi, dlo, dhi = limits[sc.vehicle_class]
            assert lo <= s.vehicle.max_accel_mps2 <= hi, sc.name
            assert dlo <= s.vehicle.max_decel_mps2 <= dhi, sc.name
            n = len(s.vehicle.wheels)
            assert sc.powered_sensors[0] + sc.unpowered_sensors[0] <= n <= 8
            for w in s.vehicle.wheels:
                err = abs(w.circumference_true_m / w.circumference_declared_m - 1)
                if w.powered:
                    assert 0.002 <= err <= 0.01
                else:
                    assert err <= 0.003


def test_diameter_errors_and_patches_vary_per_seed() -> None:
    from slipslide.railsim.scenario import draw

    sc = railsim.SCENARIOS["freight-notch"]
    setups = [draw(sc, np.random.default_rng(s)) for s in range(30)]
    firsts = {round(s.plan.patches[0].start_m, 3) for s in setups}
    errors = {round(s.vehicle.wheels[0].circumference_true_m, 6) for s in setups}
    assert len(firsts) == 30 and len(errors) == 30


def test_bad_requests_are_input_errors() -> None:
    with pytest.raises(InputError, match="unknown scenario"):
        railsim.generate("no-such", np.random.default_rng(1))
    with pytest.raises(InputError, match=r"10\.\.1000 Hz"):
        railsim.generate("clean-dry", np.random.default_rng(1), sample_rate_hz=5.0)
    with pytest.raises(ValueError, match="unknown rail condition"):
        dataclasses.replace(railsim.SCENARIOS["clean-dry"], patch_conditions=("ice",))


def test_command_hook_writes_the_folder(tmp_path, capsys) -> None:
    import argparse

    from slipslide.railsim.write import main_simulate2

    args = argparse.Namespace(scenario="single-axle", seed=3, output=str(tmp_path / "o"), rate=50.0)
    assert main_simulate2(args) == 0
    out = capsys.readouterr().out
    assert "railsim single-axle, seed 3" in out and "wrote" in out
    assert tomllib.loads((tmp_path / "o" / "axles.toml").read_text())["sample_rate_hz"] == 50.0


@pytest.mark.slow
@pytest.mark.parametrize("name", list(railsim.SCENARIOS))
def test_each_scenario_keeps_its_promises(name) -> None:
    sc = railsim.SCENARIOS[name]
    for seed in (1, 2, 3):
        run = railsim.generate(sc, np.random.default_rng(seed), sample_rate_hz=20.0)
        assert 120.0 <= run.time_s[-1] <= 600.0, (name, seed, run.time_s[-1])
        assert run.distance_m[-1] > 500.0
        kinds = run.kinds()
        assert set(sc.expects) <= kinds, (name, seed, kinds)
        if not sc.expects:
            assert kinds == set()
        if name == "two-powered-allslip":
            # both powered axles slip at the same time somewhere
            a, b = run.axle_names
            both = [
                (e, f)
                for e in run.events
                for f in run.events
                if e.axle == a and f.axle == b and e.start_s < f.end_s and f.start_s < e.end_s
            ]
            assert both
        if name in ("tram-emergency", "freight-brake-lock"):
            # at one instant every instrumented wheel slides
            t = run.time_s
            every = np.ones(t.size, dtype=bool)
            for axle in run.axle_names:
                sliding = np.zeros(t.size, dtype=bool)
                for e in run.events:
                    if e.axle == axle and e.kind == "slide":
                        sliding |= (t >= e.start_s) & (t <= e.end_s)
                every &= sliding
            assert every.any(), (name, seed)
