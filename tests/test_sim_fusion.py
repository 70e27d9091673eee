"""What the simulator gives the fused odometry: accelerometer column, axles-file tables,
adhered-distance truth, braked and dead axles, and the fusion scenarios."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pyarrow.csv as pacsv
import pytest

from slipslide.cli import main
from slipslide.counter import unwrap_counts
from slipslide.io.config import read_axles
from slipslide.sim import builtin_scenarios, load_scenario, simulate, write_run
from slipslide.sim.run import axles_toml
from slipslide.sim.train import G


def short(name: str, stop_m: float, cruise: float = 4.0, **axle_changes):
    """A built-in scenario cut short; ``axle_changes[name] = {field: value}``."""
    sc = load_scenario(name)
    axles = tuple(dataclasses.replace(a, **axle_changes.get(a.name, {})) for a in sc.axles)
    driver = dataclasses.replace(sc.driver, stop_at_m=stop_m, cruise_speed_mps=cruise)
    return dataclasses.replace(sc, driver=driver, axles=axles)


@pytest.fixture(scope="module")
def clean_run():
    # tach3 reads 0.3 % short: its true circumference is larger than the declared one;
    # tach2's encoder gives no pulses from 40 s to 60 s
    sc = short(
        "clean",
        150.0,
        tach2={"dead_start_s": 40.0, "dead_duration_s": 20.0},
        tach3={"calibration_error": 0.003},
    )
    return simulate(sc, np.random.default_rng(11))


@pytest.fixture(scope="module")
def wet_run():
    return simulate(short("wet", 200.0), np.random.default_rng(3))


def test_log_accelerometer_is_specific_force_plus_bias_and_noise(wet_run):
    run = wet_run
    s = run.scenario.accelerometer
    acc = run.accelerometer
    assert s.enabled and acc is not None and run.accel_log_mps2 is not None
    assert run.accel_log_mps2.size == run.log_time_s.size
    # row k: the train's mean acceleration over the period ending at k (truth accel_mps2
    # is over the period starting at k), plus g sin(grade at the sensor)
    gravity = G * np.sin(np.arctan(acc.grade_percent / 100.0))
    assert np.allclose(acc.specific_force_mps2[1:] - gravity[1:], run.accel_mps2[:-1], atol=1e-9)
    grade = run.scenario.track.grades_percent(run.distance_m - s.position_m)
    assert np.array_equal(acc.grade_percent, grade)
    assert acc.grade_percent.max() > 0.2  # the run climbs: the term is there
    residual = run.accel_log_mps2 - np.concatenate([[0.0], run.accel_mps2[:-1]])
    assert residual.mean() == pytest.approx((acc.bias_mps2 + gravity).mean(), abs=0.003)
    spread = np.std(residual - acc.bias_mps2 - gravity)
    level = s.vibration_amplitude_mps2 * np.minimum(
        run.speed_mps / s.vibration_reference_speed_mps, 2
    )
    assert s.noise_std_mps2 * 0.95 < spread < np.sqrt(s.noise_std_mps2**2 + np.mean(level**2) / 2)


def test_files_carry_the_accelerometer_vehicle_and_adhered_distance(tmp_path, wet_run):
    write_run(wet_run, tmp_path, fusion_tables=True)
    with open(tmp_path / "axles.toml", "rb") as f:
        doc = tomllib.load(f)
    assert doc["accelerometer"] == {"column": "accel_mps2", "sign": 1}
    vehicle = doc["vehicle"]
    assert vehicle["class"] == "freight"
    assert 0 < vehicle["max_accel_mps2"] < 1.0 and 0 < vehicle["max_decel_mps2"] < 1.5
    assert set(doc["axles"]) == {"tach1", "tach2", "tach3"}
    assert doc["sample_rate_hz"] == 100.0
    log = pacsv.read_csv(tmp_path / "log.csv")
    assert log.column_names == ["time_s", "tach1", "tach2", "tach3", "accel_mps2"]
    assert np.array_equal(log.column("accel_mps2").to_numpy(), wet_run.accel_log_mps2)
    truth = pacsv.read_csv(tmp_path / "truth.csv")
    for col in (
        "tach1_adhered_distance_m",
        "tach3_adhered_distance_m",
        "accel_specific_force_mps2",
        "accel_bias_mps2",
        "accel_grade_percent",
    ):
        assert col in truth.column_names
    adhered = truth.column("tach1_adhered_distance_m").to_numpy()
    assert np.allclose(adhered, wet_run.adhered_distance_m["tach1"], rtol=0, atol=1e-12)


def test_the_axles_file_written_is_what_io_reads(tmp_path, wet_run):
    write_run(wet_run, tmp_path)
    config = read_axles(tmp_path / "axles.toml")
    assert list(config.axles) == ["tach1", "tach2", "tach3"]
    assert config.vehicle is not None and config.vehicle.vehicle_class == "freight"
    assert config.accelerometer is not None and config.accelerometer.column == "accel_mps2"
    # the free-rolling tach3 has no friction brake in the scenario, and the file says so
    declared = {a.name: a.braked for a in wet_run.scenario.axles}
    assert declared["tach3"] is False
    assert {n: a.braked for n, a in config.axles.items()} == {
        "tach1": True, "tach2": True, "tach3": False
    }  # fmt: skip
    write_run(wet_run, tmp_path / "plain", fusion_tables=False)
    with open(tmp_path / "plain" / "axles.toml", "rb") as f:
        assert "vehicle" not in tomllib.load(f)


def test_vehicle_limits_bound_the_true_acceleration(wet_run, clean_run):
    for run in (wet_run, clean_run):
        lim = run.vehicle()
        assert run.accel_mps2.max() < lim.max_accel_mps2
        assert -run.accel_mps2.min() < lim.max_decel_mps2
    c = wet_run.scenario.consist
    # by hand for the HTL consist on its line (steepest downgrade -0.1 %): 4 x 800 kN
    expected = (4 * 800e3 + c.mass_kg * G * 0.001) / (1.05 * c.mass_kg)
    assert wet_run.vehicle().max_accel_mps2 == pytest.approx(expected, rel=1e-12)


def test_adhered_distance_is_the_wheel_distance_in_declared_metres_on_clean(clean_run):
    run = clean_run
    assert [e.kind for e in run.events] == ["dead"]
    for spec in run.scenario.axles:
        declared = run.wheel_distance_m[spec.name] / (1.0 + spec.calibration_error)
        assert np.max(np.abs(run.adhered_distance_m[spec.name] - declared)) < 1e-9
        if spec.name == "tach2":
            continue  # its encoder was dead for a while (next test)
        # and it is what the counter reports, within one pulse
        axle = run.axles()[spec.name]
        counted = unwrap_counts(run.counters[spec.name], axle).counts * axle.pulse_distance_m
        gap = counted - run.adhered_distance_m[spec.name]
        assert np.max(np.abs(gap)) <= axle.pulse_distance_m + 1e-9
    # the calibration error shows: tach3 rolls with the train but reads 0.3 % short
    assert run.adhered_distance_m["tach3"][-1] == pytest.approx(
        run.distance_m[-1] / 1.003, abs=0.01
    )


def test_adhered_distance_keeps_the_creep_and_leaves_out_the_slip(wet_run):
    run = wet_run
    slipping = {e.axle for e in run.events if e.kind == "slip"}
    assert {"tach1", "tach2"} <= slipping
    for name in ("tach1", "tach2"):
        adhered = run.adhered_distance_m[name]
        wheel = run.wheel_distance_m[name]
        x = run.distance_m
        # creep only: the powered wheel runs ahead of the train by 0.05-0.5 %, never more
        assert np.all(adhered - x <= 0.005 * x + 0.01)
        assert adhered[-1] - x[-1] > 0.0005 * x[-1]
        # the slips themselves are tens of centimetres that the adhered distance leaves out
        assert wheel[-1] - adhered[-1] > 0.2
        # and it is continuous: no jump at an event
        assert np.max(np.abs(np.diff(adhered - x))) < 0.001


def test_a_dead_encoder_holds_still_and_loses_the_distance(clean_run):
    run = clean_run
    dead = [e for e in run.events if e.kind == "dead"]
    assert len(dead) == 1 and dead[0].axle == "tach2"
    assert dead[0].start_s == pytest.approx(40.0) and dead[0].end_s == pytest.approx(59.99)
    t = run.log_time_s
    c = run.counters["tach2"]
    span = (t >= 40.0) & (t < 60.0)
    assert np.all(c[span] == c[np.flatnonzero(span)[0] - 1])
    axle = run.axles()["tach2"]
    counted = unwrap_counts(c, axle).counts * axle.pulse_distance_m
    wheel = run.wheel_distance_m["tach2"]
    i0, i1 = np.flatnonzero(span)[[0, -1]]
    lost = wheel[i1 + 1] - wheel[i0 - 1]
    assert lost > 10.0  # the train was moving
    shortfall = wheel[-1] - counted[-1]
    assert shortfall == pytest.approx(lost, abs=2 * axle.pulse_distance_m)
    # the wheel itself rolled on: its adhered distance is untouched by the dead span
    assert np.max(np.abs(run.adhered_distance_m["tach2"] - wheel)) < 1e-9
    # the other axles work
    other = run.axles()["tach1"]
    moving = unwrap_counts(run.counters["tach1"], other).counts
    assert moving[i1] - moving[i0] > 100


@pytest.mark.slow
def test_same_seed_same_channels_and_the_accelerometer_leaves_the_counters_alone():
    # (another seed gives another channel: test_sim_accelerometer)
    sc = short("wet", 40.0)
    a = simulate(sc, np.random.default_rng(8))
    b = simulate(sc, np.random.default_rng(8))
    off = dataclasses.replace(
        sc, accelerometer=dataclasses.replace(sc.accelerometer, enabled=False)
    )
    c = simulate(off, np.random.default_rng(8))
    assert a.accel_log_mps2 is not None and b.accel_log_mps2 is not None
    assert np.array_equal(a.accel_log_mps2, b.accel_log_mps2)
    for name in a.counters:
        assert np.array_equal(a.adhered_distance_m[name], b.adhered_distance_m[name])
        assert np.array_equal(a.counters[name], c.counters[name])
    assert c.accel_log_mps2 is None and c.accelerometer is None


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("base = 'htl'\n[accelerometer]\nsign = 2\n", "accelerometer.sign"),
        ("base = 'htl'\n[accelerometer]\ncolour = 1\n", "accelerometer.colour"),
        ("base = 'htl'\nvehicle_class = 'ship'\n", "vehicle_class"),
        (
            "base = 'htl'\n[[axles]]\nname = 'a'\ncircumference_m = 3.0\npowered = true\n"
            "braked = 'yes'\n",
            "axles.a.braked",
        ),
        (
            "base = 'htl'\n[[axles]]\nname = 'a'\ncircumference_m = 3.0\npowered = true\n"
            "dead_duration_s = -1.0\n",
            "axles.a.dead_duration_s",
        ),
    ],
)
def test_bad_new_scenario_keys_exit_2_with_one_line(tmp_path, capsys, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["simulate", str(path), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1


def test_the_fusion_scenarios_are_built_in_and_one_has_no_accelerometer():
    names = builtin_scenarios()
    for name in ("two-powered", "two-powered-noacc", "single-axle", "all-slide", "dead-sensor"):
        assert name in names
    enabled = {name: load_scenario(name).accelerometer.enabled for name in names}
    assert enabled["two-powered-noacc"] is False
    assert sum(enabled.values()) >= len(names) - 1
    assert [a.powered for a in load_scenario("two-powered").axles] == [True, True]
    assert [a.powered for a in load_scenario("single-axle").axles] == [True]
    assert len(load_scenario("dead-sensor").axles) == 4
    # grades within 0-1.5 %, and the long line really climbs and descends
    for name in names:
        lo, hi = load_scenario(name).track.grade_range_percent()
        assert -1.5 <= lo <= hi <= 1.5
    lo, hi = load_scenario("long-haul").track.grade_range_percent()
    assert lo <= -1.0 and hi >= 1.0


def _anomalous(run, kinds: tuple[str, ...]):
    """Per axle, a mask of the samples inside its truth events of these kinds."""
    t = run.time_s
    masks = {name: np.zeros(t.size, dtype=bool) for name in run.counters}
    for e in run.events:
        if e.kind in kinds:
            masks[e.axle] |= (t >= e.start_s) & (t <= e.end_s)
    return masks


@pytest.fixture(scope="module")
def scenario_runs():
    return {}


def _run(cache, name):
    if name not in cache:
        run = simulate(load_scenario(name), np.random.default_rng(1))
        # every run keeps inside what its axles file says the train can do
        lim = run.vehicle()
        assert run.accel_mps2.max() < lim.max_accel_mps2
        assert -run.accel_mps2.min() < lim.max_decel_mps2
        assert run.events, name
        cache[name] = run
    return cache[name]


@pytest.mark.slow
def test_two_powered_both_slip_together_then_both_slide(scenario_runs):
    run = _run(scenario_runs, "two-powered")
    for kinds in (("slip",), ("slide",)):
        m = _anomalous(run, kinds)
        together = m["tach1"] & m["tach2"]
        assert together.sum() * 0.01 > 3.0, kinds  # seconds with both wrong at once
    slip = _anomalous(run, ("slip",))["tach1"]
    assert run.accel_mps2[slip].mean() > 0  # under traction
    slide = _anomalous(run, ("slide",))["tach1"]
    assert run.accel_mps2[slide].mean() < 0  # under braking
    assert run.accel_log_mps2 is not None
    assert run.accelerometer is not None and run.accelerometer.grade_percent.max() >= 0.8


@pytest.mark.slow
def test_two_powered_noacc_is_the_same_run_without_the_channel(scenario_runs):
    run = _run(scenario_runs, "two-powered-noacc")
    assert run.accel_log_mps2 is None
    doc = tomllib.loads(axles_toml(run, fusion_tables=True))
    assert "accelerometer" not in doc
    assert doc["vehicle"]["class"] == "freight"
    ref = _run(scenario_runs, "two-powered")
    for name in ref.counters:
        assert np.array_equal(run.counters[name], ref.counters[name])


@pytest.mark.slow
def test_single_axle_slips_and_slides(scenario_runs):
    run = _run(scenario_runs, "single-axle")
    assert list(run.counters) == ["tach1"]
    kinds = {e.kind for e in run.events}
    assert {"slip", "slide"} <= kinds
    # its accelerometer points backwards, and the axles file says so
    assert tomllib.loads(axles_toml(run, fusion_tables=True))["accelerometer"]["sign"] == -1
    acc = run.accelerometer
    assert acc is not None
    forward = -acc.reading_mps2 - acc.bias_mps2 - acc.specific_force_mps2
    assert abs(forward.mean()) < 0.01


@pytest.mark.slow
def test_all_slide_every_wheel_slides_together(scenario_runs):
    run = _run(scenario_runs, "all-slide")
    m = _anomalous(run, ("slide",))
    together = m["tach1"] & m["tach2"] & m["tach3"]
    assert together.sum() * 0.01 > 3.0
    assert not run.scenario.axles[2].powered  # the free-rolling reference slides too
    assert run.accel_mps2[together].mean() < -0.3


@pytest.mark.slow
def test_dead_sensor_one_encoder_dead_for_a_minute_while_others_slip(scenario_runs):
    run = _run(scenario_runs, "dead-sensor")
    dead = [e for e in run.events if e.kind == "dead"]
    assert [(e.axle, round(e.end_s - e.start_s)) for e in dead] == [("tach3", 60)]
    d = dead[0]
    slips = [e for e in run.events if e.kind == "slip" and d.start_s <= e.start_s <= d.end_s]
    assert slips  # the powered wheels slip while the reference is dead
    t = run.log_time_s
    c = run.counters["tach3"][(t >= d.start_s) & (t <= d.end_s)]
    assert np.all(c == c[0])
    c4 = run.counters["tach4"][(t >= d.start_s) & (t <= d.end_s)]
    assert np.unique(c4).size > 1000


@pytest.mark.slow
def test_passenger_accelerates_and_brakes_beyond_any_freight_bound(scenario_runs):
    run = _run(scenario_runs, "passenger")
    doc = tomllib.loads(axles_toml(run, fusion_tables=True))
    assert doc["vehicle"]["class"] == "passenger"
    assert doc["vehicle"]["max_accel_mps2"] > 0.9
    assert doc["vehicle"]["max_decel_mps2"] > 1.5
    assert run.accel_mps2.max() > 0.8 and run.accel_mps2.min() < -0.8
    assert {"slip", "slide"} <= {e.kind for e in run.events}


@pytest.mark.slow
def test_tram_eight_axles_a_dead_bogie_and_every_wheel_slides(scenario_runs):
    run = _run(scenario_runs, "tram")
    assert len(run.counters) == 8
    dead = sorted((e.axle, e.start_s, e.end_s) for e in run.events if e.kind == "dead")
    assert [d[0] for d in dead] == ["tach5", "tach6"]
    assert dead[0][1:] == dead[1][1:]  # the whole bogie at once
    sliding = {e.axle for e in run.events if e.kind == "slide"}
    assert sliding == set(run.counters)
    doc = tomllib.loads(axles_toml(run, fusion_tables=True))
    assert doc["vehicle"]["class"] == "tram"
    assert run.accel_mps2.max() > 1.0
