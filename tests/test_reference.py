"""Refused intervals rebuilt from a quiet reference axle (beyond the paper)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slipslide import Axle, Settings, compensate_axle
from slipslide.codes import Reason
from slipslide.compensator.reference import apply_reference
from slipslide.errors import InputError
from synthetic import counts_from_distance

RATE = 100.0
POWERED = Axle(circumference_m=2.9714, name="tach1")
REFERENCE = Axle(circumference_m=3.0188, name="tach3")
#: every own candidate refused, so that only the reference can act
REFUSE_ALL = Settings.preset("recommended", endpoint_tolerance_mps2=1e-9)


def _run(slide: bool = True, reference_slips: bool = False, n: int = 9000):
    """From rest to 12 m/s, then braking at -0.1 m/s^2; tach1 slides for 2 s at 60 s."""
    t = np.arange(n) / RATE
    speed = np.minimum(0.5 * t, 12.0) - 0.1 * np.maximum(t - 30.0, 0.0)
    speed = np.convolve(np.concatenate([np.zeros(100), speed]), np.ones(100) / 100)[100 : 100 + n]
    wheel = speed.copy()
    if slide:
        k = int(60 * RATE)
        wheel[k : k + 200] -= 1.0 * np.sin(np.linspace(0, np.pi, 200)) ** 2
    ref = speed.copy()
    if reference_slips:
        k = int(59 * RATE)
        ref[k : k + 150] -= 0.8 * np.sin(np.linspace(0, np.pi, 150)) ** 2

    def dist(v: np.ndarray) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(v[:-1]) / RATE])

    true = dist(speed)
    counts = {
        "tach1": counts_from_distance(dist(wheel), POWERED, start=100),
        "tach3": counts_from_distance(dist(ref), REFERENCE, start=7),
    }
    return true, counts


def _results(counts, settings):
    return {
        "tach1": compensate_axle(counts["tach1"], POWERED, RATE, settings),
        "tach3": compensate_axle(counts["tach3"], REFERENCE, RATE, settings),
    }


def test_a_quiet_reference_rebuilds_the_slide():
    true, counts = _run()
    own = _results(counts, REFUSE_ALL)
    slide = [e for e in own["tach1"].events if e.start_s < 61 < e.end_s]
    assert slide and not slide[0].accepted, "the own candidate is refused in this setup"
    raw_error = abs(own["tach1"].distance_m[-1] - true[-1])
    assert raw_error > 0.5
    out = apply_reference(own, "tach3", 0.05)
    r = out["tach1"]
    e = next(ev for ev in r.events if ev.start_index == slide[0].start_index)
    assert e.accepted and e.reference_axle == "tach3" and e.reason == Reason.ACCEPTED
    # the slide's lost distance comes back to within a few pulses
    assert abs(r.distance_m[-1] - true[-1]) < 0.15
    assert abs(r.distance_m[-1] - true[-1]) < 0.2 * raw_error
    # the candidate meets the axle's own speed at both ends
    k1, k2 = e.start_index, e.end_index
    assert r.speed_mps[k1] == pytest.approx(r.speed_raw_mps[k1], abs=1e-12)
    assert r.speed_mps[k2] == pytest.approx(r.speed_raw_mps[k2], abs=1e-12)
    # onboard: the correction shows from the sample the interval was decided on
    delta = r.distance_online_m - own["tach1"].distance_online_m
    assert np.all(delta[: e.decided_index] == 0.0)
    assert delta[e.decided_index] == pytest.approx(e.correction_m)
    # batch: re-integrated from k1 (Step 6), the whole correction from k2 on
    batch = r.distance_m - own["tach1"].distance_m
    assert np.all(batch[: k1 + 1] == 0.0)
    assert batch[k2] == pytest.approx(e.correction_m, abs=1e-9)
    expected = np.concatenate([[0.0], np.cumsum(r.speed_mps[:-1])]) / RATE
    np.testing.assert_allclose(r.distance_m, expected, atol=1e-6)
    # the reference itself is left as it was
    assert out["tach3"] is own["tach3"]


def test_a_reference_with_its_own_interval_is_not_used():
    _, counts = _run(reference_slips=True)
    own = _results(counts, REFUSE_ALL)
    assert own["tach3"].events, "the reference flags its own slide"
    out = apply_reference(own, "tach3", 0.05)
    assert out["tach1"] is own["tach1"]


def test_ends_that_disagree_are_refused():
    _, counts = _run()
    own = _results(counts, REFUSE_ALL)
    # a tolerance below the two observers' speed difference at the ends
    out = apply_reference(own, "tach3", 1e-6)
    assert out["tach1"] is own["tach1"]


def test_clean_axles_are_unchanged_and_names_are_checked():
    _, counts = _run(slide=False)
    own = _results(counts, Settings.preset("recommended"))
    out = apply_reference(own, "tach3", 0.05)
    np.testing.assert_array_equal(out["tach1"].distance_m, own["tach1"].distance_m)
    with pytest.raises(InputError, match="no axle 'tach9'"):
        apply_reference(own, "tach9", 0.05)


def test_cli_reference_setting(tmp_path: Path, capsys):
    import pyarrow as pa
    import pyarrow.csv as pacsv

    from slipslide.cli import main

    true, counts = _run()
    log = tmp_path / "log.csv"
    pacsv.write_csv(pa.table({"time_s": np.round(np.arange(true.size) / RATE, 2), **counts}), log)
    axles = tmp_path / "axles.toml"
    axles.write_text(
        "sample_rate_hz = 100.0\n[axles.tach1]\ncircumference_m = 2.9714\n"
        "[axles.tach3]\ncircumference_m = 3.0188\npowered = false\n"
        "[settings]\npreset = 'recommended'\nendpoint_tolerance_mps2 = 1e-9\n"
        "reference_axle = 'tach3'\n"
    )
    out = tmp_path / "out.csv"
    events = tmp_path / "events.csv"
    code = main(
        ["compensate", str(log), "--axles", str(axles), "-o", str(out), "--events", str(events)]
    )
    err = capsys.readouterr().err
    assert code == 0, err
    d = pacsv.read_csv(out).column("tach1_distance_m").to_numpy()
    assert abs(d[-1] - true[-1]) < 0.15
    ev = pacsv.read_csv(events).to_pylist()
    assert any(e["reference_axle"] == "tach3" and e["accepted"] for e in ev)
    # an unknown reference is a one-line error naming the setting, and nothing is written
    axles.write_text(axles.read_text().replace("'tach3'\n", "'tach4'\n"))
    out.write_text("precious")
    code = main(["compensate", str(log), "--axles", str(axles), "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "settings.reference_axle" in err and "tach4" in err
    assert out.read_text() == "precious"


def test_the_streaming_odometer_refuses_a_reference():
    from slipslide import Odometer

    with pytest.raises(InputError, match="batch"):
        Odometer(POWERED, RATE, Settings(reference_axle="tach3"))
