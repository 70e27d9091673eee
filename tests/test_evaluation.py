"""Evaluation: metrics, `slipslide evaluate`, `slipslide reproduce`, seeded end-to-end scores."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from slipslide import Settings
from slipslide.cli import main
from slipslide.evaluation.evaluate import evaluate_counters, truth_from_simulation
from slipslide.evaluation.metrics import creep_error, detection_scores, etcs_allowance_m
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
    data = json.loads(capsys.readouterr().out)
    methods = {d["method"] for d in data}
    assert {"raw", "truncation", "paper", "search-back", "edges"} <= methods
    assert {d["axle"] for d in data} == {"tach1", "tach2", "tach3"}
    assert main(["evaluate", str(tmp_path)]) == 0
    assert "ETCS" in capsys.readouterr().out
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
