"""The simulator: physics sanity, adhesion bounds, determinism, scenario validation."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np
import pytest

from slipslide.cli import main
from slipslide.counter import unwrap_counts
from slipslide.sim import builtin_scenarios, load_scenario, simulate, write_run
from slipslide.sim.adhesion import CONDITIONS, creep_force, peak_coefficient
from slipslide.sim.run import PEAK_SPEEDS, _peak_table, interp
from slipslide.sim.train import Consist


def short(name: str, stop_m: float = 250.0, cruise: float = 4.0):
    sc = load_scenario(name)
    return dataclasses.replace(
        sc, driver=dataclasses.replace(sc.driver, stop_at_m=stop_m, cruise_speed_mps=cruise)
    )


@pytest.mark.parametrize("name", ["dry", "wet", "contaminated"])
def test_adhesion_never_exceeds_its_peak_and_falls_past_it(name):
    cond = CONDITIONS[name]
    ws = np.concatenate([np.linspace(-5, 5, 401), [1e-4, -1e-4]])
    for v in (0.0, 0.5, 3.0, 10.0, 30.0):
        for scale in (1.0, 0.6):
            f = np.array([creep_force(w, v, 1.0, cond, scale) for w in ws])
            assert np.all(np.abs(f) <= cond.mu0 * scale + 1e-12)
            assert np.all(np.sign(f) == np.sign(ws))
    peak = peak_coefficient(10.0, cond)
    assert creep_force(4.0, 10.0, 1.0, cond) < 0.97 * peak  # the falling branch


def test_davis_resistance_reference_value():
    # Davis (1926) for one loaded 130 t, 4-axle car at 20 mph, by hand:
    # w = 143.3 short tons, 35.83 t/axle: 1.3 + 29/35.83 + 0.045*20 + 0.0425*400/143.3
    c = Consist(locomotives=1, cars=1)
    w = 130_000 / 907.18474
    per_ton = 1.3 + 29 / (w / 4) + 0.045 * 20 + 0.0005 * 85 * 400 / w
    car_n = per_ton * w * 4.448222
    loco = Consist(locomotives=1, cars=0).running_resistance_n(20 * 0.44704)
    assert c.running_resistance_n(20 * 0.44704) - loco == pytest.approx(car_n, rel=1e-9)
    assert c.running_resistance_n(0.0) == 0.0
    assert c.running_resistance_n(10.0) < c.running_resistance_n(20.0)


@pytest.fixture(scope="module")
def clean_run():
    return simulate(short("clean", 250.0, 6.0), np.random.default_rng(5))


def test_energy_never_exceeds_what_the_locomotives_delivered(clean_run):
    run = clean_run
    c = run.scenario.consist
    T = 1.0 / run.scenario.sample_rate_hz
    kinetic = 0.5 * c.effective_mass_kg * run.speed_mps**2
    max_work = np.cumsum(np.full(run.speed_mps.size, c.locomotives * c.power_w * T))
    assert np.all(kinetic <= max_work)
    # force balance bounds: no faster than every powered axle at the friction limit, no
    # harder braking than full air brake plus full dynamic brake plus resistance
    traction_limit = c.powered_axles * CONDITIONS["dry"].mu0 * c.locomotive_axle_load_n
    assert run.accel_mps2.max() <= traction_limit / c.effective_mass_kg
    brake_limit = c.air_brake_decel_mps2 * c.mass_kg + c.locomotives * c.dynamic_brake_n
    resistance = c.running_resistance_n(float(run.speed_mps.max())) + 0.01 * c.mass_kg * 9.81
    assert run.accel_mps2.min() >= -(brake_limit + resistance) / c.effective_mass_kg
    assert run.speed_mps[-1] == 0.0
    assert run.distance_m[-1] == pytest.approx(250.0, abs=5.0)


def test_clean_run_encoder_distance_equals_truth_within_quantisation(clean_run):
    run = clean_run
    assert run.events == []
    for spec in run.scenario.axles:
        axle = run.axles()[spec.name]
        counts = unwrap_counts(run.counters[spec.name], axle).counts
        encoder = counts * axle.pulse_distance_m
        wheel = run.wheel_distance_m[spec.name] - run.wheel_distance_m[spec.name][0]
        assert np.max(np.abs(encoder - wheel)) <= axle.pulse_distance_m + 1e-9
        if not spec.powered:  # a free-rolling wheel: the train's own distance
            assert np.max(np.abs(encoder - run.distance_m)) <= axle.pulse_distance_m + 0.01


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.mark.slow
def test_same_seed_gives_byte_identical_files(tmp_path):
    sc = short("wet", 150.0)
    for sub in ("a", "b"):
        write_run(simulate(sc, np.random.default_rng(42)), tmp_path / sub)
    write_run(simulate(sc, np.random.default_rng(43)), tmp_path / "c")
    assert _digest(tmp_path / "a") == _digest(tmp_path / "b")
    assert _digest(tmp_path / "a")["log.csv"] != _digest(tmp_path / "c")["log.csv"]


@pytest.mark.slow  # a whole htl run (about 10 s of CPU): end to end
def test_htl_makes_slips_and_stiction_like_the_paper(htl_run):
    run = htl_run
    assert 480 < run.time_s[-1] < 560  # paper: 8 min 34 s
    assert run.distance_m[-1] == pytest.approx(2442.0, abs=10.0)
    kinds = {(e.axle, e.kind) for e in run.events}
    assert ("tach1", "slip") in kinds
    assert ("tach2", "slip") in kinds
    stiction = [e.start_s for e in run.events if e.kind == "stiction"]
    assert len(stiction) == 2
    assert abs(stiction[0] - 300) < 30 and abs(stiction[1] - 460) < 30
    first_slips = [e.start_s for e in run.events if e.kind == "slip"]
    assert min(first_slips) < 120  # while starting from rest


@pytest.mark.parametrize("loop", [True, False])
def test_the_metre_tables_give_what_the_track_methods_give(loop):
    """The simulator's loop reads Track.metre_tables(): the same values as the methods,
    on a loop and on an open line, before its start, past its end and between metres."""
    track = dataclasses.replace(load_scenario("htl").track, loop=loop, _grid={})
    assert track.zones and track.max_curve_deg() > 0 and track.grade_range_percent() != (0, 0)
    tables = track.metre_tables()
    rng = np.random.default_rng(3)
    xs = np.concatenate([rng.uniform(-3 * track.length_m, 3 * track.length_m, 4000), [0.0]])
    for x in xs.tolist():
        m = tables.index(x)
        assert tables.curve_deg[m] == track.curve_deg(x)
        assert tables.grade_percent[m] == track.grade_percent(x)
        assert tables.curve_adhesion_scale[m] == track.curve_adhesion_scale(x)
        assert tables.zone[m] is track.zone_at(x)


def test_interp_is_numpys_bit_for_bit():
    """The simulator's scalar interpolation of the adhesion peak tables (sim.run.interp)."""
    xp = PEAK_SPEEDS
    fp = _peak_table("wet")
    rng = np.random.default_rng(8)
    xs = np.concatenate([rng.uniform(-1.0, 85.0, 3000), xp, [xp[-1], np.nextafter(xp[-1], 0)]])
    got = np.array([interp(x, xp.tolist(), fp.tolist()) for x in xs.tolist()])
    assert np.array_equal(got, np.interp(xs, xp, fp))


def test_every_builtin_scenario_loads():
    names = builtin_scenarios()
    for required in (
        "htl",
        "wet",
        "leaves",
        "heavy-braking",
        "long-haul",
        "low-accel-slip",
        "clean",
    ):
        assert required in names
    for name in names:
        assert load_scenario(name).axles


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[track\nlength_m = 1\n", "malformed TOML"),
        ("base = 'htl'\nrail = 'ice'\n", "unknown rail condition"),
        ("base = 'htl'\ncolour = 1\n", "scenario.colour"),
        ("base = 'htl'\n[driver]\ncruise_speed_mps = -1.0\n", "driver.cruise_speed_mps"),
        ("base = 'htl'\n[consist]\nlocomotives = 0\n", "consist.locomotives"),
        ("base = 'nowhere'\n", "base must name"),
        ("[track]\nlength_m = 100.0\n", "axles"),
        ("base = 'htl'\naxles = []\n", "at least one"),
    ],
)
def test_bad_scenarios_exit_2_with_one_line(tmp_path, capsys, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["simulate", str(path), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_simulate_cli_writes_the_four_files_and_a_plot(tmp_path, capsys):
    sc_file = tmp_path / "s.toml"
    sc_file.write_text("base = 'clean'\n[driver]\nstop_at_m = 80.0\ncruise_speed_mps = 3.0\n")
    code = main(["simulate", str(sc_file), "--seed", "3", "-o", str(tmp_path / "o"), "--plot"])
    assert code == 0, capsys.readouterr().err
    names = {p.name for p in (tmp_path / "o").iterdir()}
    assert {"log.csv", "axles.toml", "truth.csv", "events.csv", "run.png"} <= names
    import pyarrow.csv as pacsv

    truth = pacsv.read_csv(tmp_path / "o" / "truth.csv")
    for col in (
        "time_s",
        "distance_m",
        "speed_mps",
        "accel_mps2",
        "tach1_wheel_speed_mps",
        "tach1_creep",
    ):
        assert col in truth.column_names
