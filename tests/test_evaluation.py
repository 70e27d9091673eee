"""Evaluation: metrics, `slipslide evaluate`, `slipslide reproduce`, seeded end-to-end scores."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from slipslide import Settings
from slipslide.cli import main
from slipslide.evaluation.evaluate import evaluate_counters
from slipslide.evaluation.metrics import creep_error, detection_scores, etcs_allowance_m
from slipslide.evaluation.truth import truth_from_simulation
from slipslide.sim import load_scenario, simulate, write_run


def test_creep_error_integrates_only_outside_the_true_intervals():
    t = np.arange(1000) * 0.01
    v = np.full(1000, 5.0)
    u = v + 0.1
    e = creep_error(t, u, v, [(2.0, 4.0)])
    # 10 s of +0.1 m/s, 2 s of it inside an interval: 0.8 m (Euler, last sample excluded)
    assert e[-1] == pytest.approx(0.1 * 0.01 * (999 - 201), abs=1e-9)


def test_detection_scores_match_by_overlap():
    d = detection_scores([(0.0, 1.0), (5.0, 6.0)], [(0.5, 1.5), (9.0, 9.5)], slack_s=0.0)
    assert (d.precision, d.recall) == (0.5, 0.5)
    assert d.onset_error_s == pytest.approx(-0.5)
    assert d.offset_error_s == pytest.approx(-0.5)


def test_etcs_allowance_is_5m_plus_5_percent():
    # ETCS SUBSET-041 5.3.1.1: +/-(5 m + 5 % of the distance travelled)
    np.testing.assert_allclose(etcs_allowance_m(np.array([0.0, 100.0, 2000.0])), [5.0, 10.0, 105.0])


@pytest.mark.slow  # a whole htl run (about 10 s of CPU) and four methods: end to end
def test_seeded_htl_scores(htl_run):
    run = htl_run
    axles = run.axles()
    methods = {
        "paper": Settings(),
        "raw": Settings(method="raw"),
        "truncation": Settings(method="truncation"),
        "variant": Settings(onset="search-back", interpolation="hermite"),
    }
    scores = {
        (s.axle, s.method): s
        for s in evaluate_counters(run.counters, axles, 100.0, truth_from_simulation(run), methods)
    }
    for axle in ("tach1", "tach2"):
        raw = scores[(axle, "raw")]
        assert abs(raw.slip_error_raw_final_m) > 2.0  # the powered wheels slipped
        # the paper's default never makes the max error worse by more than 0.25 m
        assert scores[(axle, "paper")].worse_max_m <= 0.25
        # the variant removes at least half of the slip/slide error on this seed
        assert scores[(axle, "variant")].share_final >= 0.5
        assert scores[(axle, "variant")].worse_max_m <= 0.25
        # truncation diverges: it ends worse than the raw encoder
        assert scores[(axle, "truncation")].max_error_m > raw.max_error_m
        assert scores[(axle, "variant")].detection.recall >= 0.5


@pytest.mark.slow
def test_evaluate_cli_on_a_simulated_folder(tmp_path, capsys):
    sc = load_scenario("wet")
    sc = dataclasses.replace(sc, driver=dataclasses.replace(sc.driver, stop_at_m=300.0))
    write_run(simulate(sc, np.random.default_rng(3)), tmp_path)
    assert main(["evaluate", str(tmp_path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out, parse_constant=_no_nan)
    methods = {d["method"] for d in data["axles"]}
    assert {"raw", "truncation", "paper", "search-back", "edges", "fusion"} <= methods
    assert {d["axle"] for d in data["axles"]} == {"tach1", "tach2", "tach3"}
    # the simulator's truth has the wheel speeds and the events: everything is scored
    assert data["not_scored"] == [] and data["scored_samples"] == data["log_samples"]
    assert all(d["detection"] is not None for d in data["axles"])
    assert any(d["share_final"] is not None for d in data["axles"])
    assert data["train"]["max_error_m"] < 5.0
    assert main(["evaluate", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "ETCS" in out and "not scored" not in out
    for line in (tmp_path / "events.csv").read_text().splitlines()[1:]:
        assert all(len(x.partition(".")[2]) <= 2 for x in line.split(",")[1:3]), line
    assert main(["evaluate", str(tmp_path / "nope")]) == 2


@pytest.mark.slow
def test_reproduce_writes_tables_figures_and_report(tmp_path, capsys):
    assert main(["reproduce", "-o", str(tmp_path)]) == 0
    import pyarrow.csv as pacsv

    t1 = pacsv.read_csv(tmp_path / "table1.csv")
    assert t1.column("pair").to_pylist() == ["1-3", "2-3"]
    assert t1.column("paper_uncompensated_m").to_pylist() == [14.65, 15.58]
    t2 = pacsv.read_csv(tmp_path / "table2.csv")
    assert sorted(set(t2.column("window_s").to_pylist())) == [float(n) for n in range(2, 10)]
    pngs = sorted(p.name for p in tmp_path.glob("fig*.png"))
    assert len(pngs) >= 7
    report = (tmp_path / "report.md").read_text()
    assert "14.65" in report
    assert "fig7_tach1_tach3.png" in report
    assert "<table>" in (tmp_path / "report.html").read_text()


# --- `slipslide evaluate --truth FILE`: a user's own truth, any times ---------------------

EVAL_AXLES = """sample_rate_hz = 100.0
[axles.a1]
circumference_m = 2.9714
powered = true
[axles.a3]
circumference_m = 3.0188
powered = false
"""


def _no_nan(name: str) -> None:
    raise ValueError(f"not strict JSON: {name}")


@pytest.fixture(scope="module")
def user_case(tmp_path_factory):
    """A two-axle log (a1 slips, a3 rolls true) and its true distance, written as files."""
    from slipslide import Axle
    from synthetic import counts_from_distance, profile, with_ramp

    folder = tmp_path_factory.mktemp("evaluate")
    speed, wheel = profile(np.random.default_rng(3), 6000, slips=2, slip_amp=1.5)
    speed, wheel, _ = with_ramp(speed, wheel)
    T = 0.01
    true = np.concatenate([[0.0], np.cumsum(speed[:-1]) * T])
    slipped = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * T])
    t = np.round(np.arange(true.size) * T, 2)
    a1 = counts_from_distance(slipped, Axle(circumference_m=2.9714), start=65000)
    a3 = counts_from_distance(true, Axle(circumference_m=3.0188), start=12)
    lines = ["time_s,a1,a3"] + [f"{x:.2f},{p},{q}" for x, p, q in zip(t, a1, a3, strict=True)]
    (folder / "log.csv").write_text("\n".join(lines) + "\n")
    (folder / "axles.toml").write_text(EVAL_AXLES)
    return {"dir": folder, "time_s": t, "true_m": true}


def _truth_file(path, time_s, distance_m, extra=""):
    rows = [f"time_s,distance_m{extra}"]
    rows += [f"{float(t)!r},{float(d)!r}" for t, d in zip(time_s, distance_m, strict=True)]
    path.write_text("\n".join(rows) + "\n")
    return path


def _evaluate(capsys, case, truth, *more):
    d = case["dir"]
    args = ["evaluate", "--log", d / "log.csv", "--axles", d / "axles.toml", "--truth", truth]
    code = main([str(a) for a in [*args, *more]])
    out, err = capsys.readouterr()
    return code, out, err


def test_evaluate_scores_a_log_against_a_users_time_and_distance(user_case, tmp_path, capsys):
    from slipslide.pipeline import compensate_log

    d = user_case["dir"]
    fused = compensate_log(d / "log.csv", d / "axles.toml").train
    t, true = user_case["time_s"], user_case["true_m"]
    # the user's truth: 20 Hz, 3 ms off the log's grid, from 5 s to 3 s before the end,
    # from a different origin and 1 % long: every score must follow from these numbers
    tt = np.arange(5.003, t[-1] - 3.0, 0.05)
    dt = 100.0 + 1.01 * np.interp(tt, t, true)
    truth = _truth_file(tmp_path / "truth.csv", tt, dt)
    code, out, err = _evaluate(capsys, user_case, truth, "--json")
    assert code == 0, err
    doc = json.loads(out, parse_constant=_no_nan)  # strict JSON: no NaN, no Infinity
    inside = (t >= tt[0]) & (t <= tt[-1])
    k0 = int(np.flatnonzero(inside)[0])
    assert doc["scored_samples"] == int(inside.sum()) and doc["log_samples"] == t.size
    want_true = np.interp(t[inside], tt, dt) - np.interp(t[k0], tt, dt)  # linear, as said
    est = fused.distance_m[inside] - fused.distance_m[k0]
    train = doc["train"]
    assert train["true_distance_m"] == pytest.approx(want_true[-1], abs=1e-6)
    assert train["distance_m"] == pytest.approx(est[-1], abs=1e-9)
    assert train["max_error_m"] == pytest.approx(np.max(np.abs(est - want_true)), abs=1e-6)
    assert train["final_error_m"] == pytest.approx(abs(est[-1] - want_true[-1]), abs=1e-6)
    lo = fused.distance_lo_m[inside] - fused.distance_m[k0]
    hi = fused.distance_hi_m[inside] - fused.distance_m[k0]
    held = np.mean((lo <= want_true + 1e-9) & (want_true - 1e-9 <= hi))
    assert train["bounds_share"] == pytest.approx(held, abs=2 / t.size)
    assert 0.0 < train["bounds_share"] < 1.0  # 1 % long: the truth leaves the bounds
    allowance = 5.0 + 0.05 * np.abs(want_true)
    assert train["within_etcs"] == bool(np.all(np.abs(est - want_true) <= allowance))
    rows = {(r["axle"], r["method"]): r for r in doc["axles"]}
    assert {"raw", "paper", "search-back+hermite", "fusion"} <= {m for _, m in rows}
    raw = fused.axle_distance_raw_m["a1"][inside] - fused.axle_distance_raw_m["a1"][k0]
    r = rows[("a1", "fusion")]
    assert r["raw_max_error_m"] == pytest.approx(np.max(np.abs(raw - want_true)), abs=1e-6)
    for r in doc["axles"]:  # no wheel speeds, no events: nothing of the sort made up
        assert r["share_final"] is None and r["slip_error_final_m"] is None
        assert r["detection"] is None
    assert any("a1_wheel_speed_mps" in line for line in doc["not_scored"])
    assert any("detection" in line for line in doc["not_scored"])
    code, out, err = _evaluate(capsys, user_case, truth)
    assert code == 0, err
    assert out.startswith("train (fusion, the default method)")
    assert "not scored: slip/slide error and share of a1, a3" in out
    assert f"scored {int(inside.sum())} of the log's {t.size} samples" in out


def test_evaluate_a_truth_on_the_logs_own_samples_scores_every_sample(user_case, tmp_path, capsys):
    t, true = user_case["time_s"], user_case["true_m"]
    truth = _truth_file(tmp_path / "truth.csv", t, true)
    code, out, err = _evaluate(capsys, user_case, truth, "--json")
    assert code == 0, err
    doc = json.loads(out, parse_constant=_no_nan)
    assert doc["scored_samples"] == t.size
    # the free-rolling a3 is the truth to a pulse, and the fusion follows it
    assert doc["train"]["max_error_m"] < 0.1
    assert doc["train"]["bounds_share"] == 1.0 and doc["train"]["within_etcs"]
    rows = {(r["axle"], r["method"]): r for r in doc["axles"]}
    pulse = 3.0188 / 60
    assert rows[("a3", "fusion")]["raw_max_error_m"] < pulse + 1e-6  # its counts are the truth
    assert rows[("a1", "raw")]["max_error_m"] > 3.0  # the slips
    assert rows[("a1", "fusion")]["max_error_m"] < 0.1  # corrected from the free axle


@pytest.mark.parametrize(
    ("write", "expect"),
    [
        (lambda p: p.write_text("time_s,dist\n0,0\n1,1\n"), "field 'distance_m': missing column"),
        (lambda p: p.write_text("time_s,distance_m\n0,0\n1,x\n"), "row 2, field 'distance_m'"),
        (lambda p: p.write_text("time_s,distance_m\n0,0\n1,\n"), "row 2, field 'distance_m'"),
        (lambda p: p.write_text("time_s,distance_m\n0,0\n1,nan\n"), "row 2, field 'distance_m'"),
        (lambda p: p.write_text("time_s,distance_m\n0,0\n0,1\n"), "row 2, field 'time_s'"),
        (
            lambda p: p.write_text("time_s,distance_m\n1000,0\n1010,1\n"),
            "field 'time_s': its times (1000 .. 1010 s) do not overlap the log's",
        ),
        (lambda p: None, "no such file"),
        (  # the log's 60 s at 100 Hz, its truth in milliseconds (a new user's finding)
            lambda p: p.write_text(
                "time_s,distance_m\n" + "".join(f"{k * 10},{k}\n" for k in range(6001))
            ),
            "field 'time_s': its times span 60000 against the log's",
        ),
    ],
    ids=["missing", "text", "empty", "nan", "time-back", "no-overlap", "no-file", "ms"],
)
def test_evaluate_refuses_a_bad_truth_in_one_line(user_case, tmp_path, capsys, write, expect):
    truth = tmp_path / "truth.csv"
    write(truth)
    code, out, err = _evaluate(capsys, user_case, truth)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"slipslide: error: {truth}")
    assert expect in err, err


def test_score_train_counts_the_samples_whose_bounds_hold_the_truth():
    from types import SimpleNamespace

    from slipslide.evaluation.evaluate import score_train
    from slipslide.evaluation.truth import Truth, align

    t = np.arange(10) * 0.1
    d = np.arange(10.0)
    fused = SimpleNamespace(distance_m=d, distance_lo_m=d - 0.5, distance_hi_m=d + 0.5)
    true = d + np.array([0, 0, 0, 0, 0, 0.6, 0.8, 0, 0, -0.2])
    on = align(Truth(time_s=t, distance_m=true), t)
    s = score_train(fused, on)
    assert s.bounds_share == pytest.approx(0.8)
    assert s.bounds_worst_miss_m == pytest.approx(0.3)
    assert s.max_error_m == pytest.approx(0.8) and s.final_error_m == pytest.approx(0.2)


def test_json_safe_leaves_no_nan_at_any_depth():
    from slipslide.evaluation.evaluate import json_safe

    doc = json_safe({"a": [1.0, float("nan")], "b": {"c": np.float64("inf"), "d": np.int64(3)}})
    assert json.loads(json.dumps(doc, allow_nan=False), parse_constant=_no_nan) == {
        "a": [1.0, None],
        "b": {"c": None, "d": 3},
    }


def test_event_times_are_the_samples_times():
    from slipslide import Axle, compensate_axle
    from synthetic import counts_from_distance

    n = 8000
    speed = np.minimum(np.arange(n) * 0.01 * 0.3, 12.0)
    wheel = speed.copy()
    w = np.arange(150)
    for k in (2116, 3387, 5116, 6229):  # slips whose k * T carry floating-point noise
        wheel[k : k + 150] += 1.2 * np.sin(np.pi * w / 150) ** 2
    d = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * 0.01])
    axle = Axle(circumference_m=3.0188)
    r = compensate_axle(counts_from_distance(d, axle), axle, 100.0, Settings.preset("recommended"))
    # k * 0.01 in floating point is 51.160000000000004 for k = 5116: the test can fail
    noisy = [
        k * 0.01
        for e in r.events
        for k in (e.start_index, e.end_index)
        if repr(k * 0.01) != repr(round(k * 0.01, 2))
    ]
    assert noisy, [(e.start_index, e.end_index) for e in r.events]
    for e in r.events:  # printed or written, a time is the sample's: 51.16
        for x in (e.start_s, e.end_s, e.duration_s):
            assert repr(x) == repr(round(x, 2)), repr(x)


def test_evaluate_scores_a_log_with_a_speed_channel(user_case, tmp_path, capsys):
    """a3 logged as a speed (m/s, 0.01 resolution) instead of a counter: scored the same."""
    t, true = user_case["time_s"], user_case["true_m"]
    speed = np.round(np.gradient(true, t), 2)
    counters = (user_case["dir"] / "log.csv").read_text().splitlines()
    lines = ["time_s,a1,a3"] + [
        f"{row.split(',')[0]},{row.split(',')[1]},{v:.2f}"
        for row, v in zip(counters[1:], speed, strict=True)
    ]
    (tmp_path / "log.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "axles.toml").write_text(
        EVAL_AXLES.replace(
            "[axles.a3]\ncircumference_m = 3.0188\n", '[axles.a3]\nsignal = "speed_mps"\n'
        ).replace("powered = false", "powered = false\nresolution = 0.01")
    )
    truth = _truth_file(tmp_path / "truth.csv", t, true)
    case = {"dir": tmp_path}
    code, out, err = _evaluate(capsys, case, truth, "--json")
    assert code == 0, err
    rows = {(r["axle"], r["method"]): r for r in json.loads(out, parse_constant=_no_nan)["axles"]}
    assert rows[("a3", "raw")]["max_error_m"] < 0.1  # the speed's integral is the truth
    assert rows[("a1", "raw")]["max_error_m"] > 3.0
