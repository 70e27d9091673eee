"""Time taken from the log: jitter, logged times kept, rate contradictions, milliseconds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pytest

from slipslide import Axle
from slipslide.cli import main
from slipslide.errors import InputError
from slipslide.io.logs import read_log

AXLE = Axle(circumference_m=3.0)


def _log(path: Path, t: np.ndarray, speed_mps: float = 5.0, decimals: int = 4) -> np.ndarray:
    """A wheel at constant speed sampled at the times ``t`` (the counter follows t)."""
    pulses = np.floor((t - t[0]) * speed_mps / AXLE.pulse_distance_m).astype(int) % 65536
    path.write_text(
        "time_s,a1\n"
        + "\n".join(f"{a:.{decimals}f},{b}" for a, b in zip(t, pulses, strict=True))
        + "\n"
    )
    return pulses


def _axles(tmp_path: Path, rate: float | None) -> Path:
    path = tmp_path / "axles.toml"
    head = f"sample_rate_hz = {rate}\n" if rate else ""
    path.write_text(head + "[axles.a1]\ncircumference_m = 3.0\n")
    return path


def test_jitter_of_2_ms_at_100_hz_is_accepted_and_the_logged_times_are_kept(tmp_path, capsys):
    rng = np.random.default_rng(4)
    t = 10.0 + np.arange(3000) / 100.0 + rng.uniform(-0.002, 0.002, 3000)
    _log(tmp_path / "log.csv", t)
    out = tmp_path / "out.csv"
    code = main(
        ["compensate", str(tmp_path / "log.csv"), "--axles", str(_axles(tmp_path, 100.0)),
         "-o", str(out)]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0, err
    table = pacsv.read_csv(out)
    np.testing.assert_array_equal(table.column("time_s").to_numpy(), np.round(t, 4))
    # the distance is the counter's: the jitter does not change it
    t0 = 10.0 + np.arange(3000) / 100.0
    pulses = _log(tmp_path / "clean.csv", t0)
    pulses_jittered = np.floor((t - t[0]) * 5.0 / AXLE.pulse_distance_m).astype(int)
    main(["compensate", str(tmp_path / "clean.csv"), "--axles", str(tmp_path / "axles.toml"),
          "-o", str(tmp_path / "clean_out.csv")])  # fmt: skip
    clean = pacsv.read_csv(tmp_path / "clean_out.csv").column("a1_distance_raw_m").to_numpy()
    d = table.column("a1_distance_raw_m").to_numpy()
    expected = (pulses_jittered[-1] - pulses[-1]) * AXLE.pulse_distance_m
    assert abs((d[-1] - clean[-1]) - expected) < 0.05


def test_cumulative_jitter_keeps_the_logged_times(tmp_path):
    rng = np.random.default_rng(1)
    t = np.cumsum(0.01 * (1 + rng.uniform(-0.2, 0.2, 4000)))
    _log(tmp_path / "log.csv", t, decimals=6)
    log = read_log(tmp_path / "log.csv", {"a1": AXLE})
    np.testing.assert_allclose(log.time_s, t, atol=1e-6)
    assert log.time_s.size == t.size
    grid = t[0] + np.arange(t.size) / log.sample_rate_hz
    assert np.abs(grid - t).max() > 0.05  # a uniform grid would be this far off
    assert any("wanders" in w for w in log.warnings)


def test_a_rate_contradicting_the_axles_file_is_refused_with_the_measured_rate(tmp_path):
    t = np.arange(2000) / 80.0
    _log(tmp_path / "log.csv", t)
    with pytest.raises(InputError, match=r"give 80 Hz.*sample_rate_hz = 100.*20\.0 % apart"):
        read_log(tmp_path / "log.csv", {"a1": AXLE}, sample_rate_hz=100.0)
    assert read_log(tmp_path / "log.csv", {"a1": AXLE}, sample_rate_hz=80.5).sample_rate_hz == 80.5
    with pytest.raises(InputError, match=r"give 80 Hz"):
        read_log(tmp_path / "log.csv", {"a1": AXLE}, sample_rate_hz=81.0)  # 1.25 %
    # half the rate is not mistaken for every other sample missing
    with pytest.raises(InputError, match=r"give 80 Hz.*sample_rate_hz = 160"):
        read_log(tmp_path / "log.csv", {"a1": AXLE}, sample_rate_hz=160.0)


@pytest.mark.parametrize("chunked", [False, True])
def test_the_rate_refusal_names_the_time_column_the_log_has(tmp_path, chunked):
    """A log timed by an ISO-8601 ``time`` column: the refusal's field is ``time``, not
    ``time_s`` (a new user's log; both readers)."""
    from datetime import datetime, timedelta

    from slipslide.io.chunks import scan_log

    t = np.arange(600) / 50.0
    pulses = np.floor(t * 5.0 / AXLE.pulse_distance_m).astype(int)
    t0 = datetime(2026, 12, 23, 8, 0, 0)
    stamps = [(t0 + timedelta(seconds=float(x))).isoformat(timespec="milliseconds") for x in t]
    log = tmp_path / "log.csv"
    log.write_text("time,a1\n" + "".join(f"{a},{b}\n" for a, b in zip(stamps, pulses, strict=True)))
    with pytest.raises(InputError, match=r"give 50 Hz") as caught:
        if chunked:
            scan_log(log, {"a1": AXLE}, sample_rate_hz=100.0, folder=tmp_path)
        else:
            read_log(log, {"a1": AXLE}, sample_rate_hz=100.0)
    assert caught.value.field == "time"


@pytest.mark.parametrize("rate", [None, 100.0])
def test_milliseconds_in_time_s_are_detected_and_said(tmp_path, rate):
    t = np.arange(1000) * 10.0  # ms
    pulses = _log(tmp_path / "log.csv", t, speed_mps=0.005, decimals=0)
    log = read_log(tmp_path / "log.csv", {"a1": AXLE}, sample_rate_hz=rate)
    assert log.sample_rate_hz == 100.0
    np.testing.assert_allclose(log.time_s, t / 1000.0)
    np.testing.assert_array_equal(log.counters["a1"], pulses)
    assert len(log.warnings) == 1 and "read as milliseconds (100 Hz)" in log.warnings[0]


def test_seconds_at_one_hz_are_not_taken_for_milliseconds(tmp_path):
    t = np.arange(100) * 0.5
    _log(tmp_path / "log.csv", t, speed_mps=0.1)
    log = read_log(tmp_path / "log.csv", {"a1": AXLE})
    assert log.sample_rate_hz == 2.0 and log.warnings == []


def test_time_going_backwards_is_still_refused_with_plain_numbers(tmp_path):
    t = np.arange(500) / 100.0
    t[200] = 1.5
    _log(tmp_path / "log.csv", t)
    with pytest.raises(InputError) as info:
        read_log(tmp_path / "log.csv", {"a1": AXLE}, sample_rate_hz=100.0)
    assert "row 201" in str(info.value) and "(1.99 then 1.5)" in str(info.value)
    assert "np." not in str(info.value)


@pytest.mark.parametrize("rate", [10.0, 100.0])
def test_the_paper_method_warns_where_its_thresholds_stand_in_the_noise(tmp_path, capsys, rate):
    # docs/accuracy-rates.md: at 10-25 Hz the observer's quantisation noise in acceleration
    # reaches the paper method's thresholds; the fusion holds at every rate
    from slipslide.cli import main

    t = np.arange(0.0, 60.0, 1.0 / rate)
    d = np.where(t < 30, 0.2 * t**2, 180 + 12 * (t - 30))
    counts = np.floor(d / (3.0188 / 60)).astype(np.int64) % 65536
    log = tmp_path / "log.csv"
    log.write_text(
        "time_s,a1\n" + "".join(f"{a:.2f},{b}\n" for a, b in zip(t, counts, strict=True))
    )
    (tmp_path / "axles.toml").write_text(
        f"sample_rate_hz = {rate}\n[axles.a1]\ncircumference_m = 3.0188\n"
    )
    for method in ("paper", "fusion"):
        argv = ["compensate", str(log), "--axles", str(tmp_path / "axles.toml"),
                "-o", str(tmp_path / "out.csv"), "--method", method]  # fmt: skip
        assert main(argv) == 0
        err = capsys.readouterr().err
        warned = (
            "axle 'a1': its observed acceleration's quantisation noise at 10 Hz (0.095 m/s^2)"
            in err
        )
        assert warned == (rate == 10.0 and method == "paper"), err
        assert "''s" not in err  # found by a new user: "axle 'a1''s observed acceleration"


def test_the_low_rate_warning_names_every_axle_in_the_noise() -> None:
    """A new user's three 0.05 m-pulse axles at 10 Hz: the warning named only one."""
    from slipslide.axle import Axle
    from slipslide.pipeline import _low_rate_warning
    from slipslide.settings import Settings

    axles = {n: Axle(circumference_m=c) for n, c in (("t1", 2.97), ("t2", 3.02), ("t3", 2.95))}
    text = _low_rate_warning(axles, 10.0, Settings())
    assert text.startswith("axle 't2' (also 't1', 't3'):"), text
    assert _low_rate_warning(axles, 1000.0, Settings()) == ""


@pytest.mark.parametrize("rate", [None, 100.0])
@pytest.mark.parametrize("chunked", [False, True])
def test_rows_stamped_off_their_grid_by_up_to_0_35_period_make_no_gap(tmp_path, rate, chunked):
    """A new user's finding: each row's time off its grid point (a logger stamping late or
    early), not each step, by Gaussian 1.5 ms at 100 Hz or uniform +/-3 ms: rounding each
    step alone took a step of 1.55 periods (0.3 late after 0.25 early) for a missing
    sample, 94 gaps where none was and 2.2 % of the distance lost, or the rate refused as
    101.4 Hz. The grid that follows the rows finds none, and the rate is the clock's; a
    real gap of three missing samples among the same jitter is still found, as three."""
    from slipslide.io.chunks import scan_log

    rng = np.random.default_rng(7)
    n = 6000
    grid = np.arange(n) / 100.0
    uniform = rng.uniform(-0.0035, 0.0035, n)
    for jitter in (uniform, np.clip(rng.normal(0, 0.0015, n), -0.0035, 0.0035)):
        t = 5.0 + grid + jitter
        assert (np.diff(t) > 0.015).sum() > 20  # steps rounding alone to two periods
        for keep in (np.ones(n, bool), np.arange(n) // 3 != 1000):  # rows 3000-3002 missing
            _log(tmp_path / "log.csv", t[keep], decimals=6)
            axles = {"a1": AXLE}
            if chunked:
                got = scan_log(tmp_path / "log.csv", axles, sample_rate_hz=rate, folder=tmp_path,
                               chunk_rows=700)  # fmt: skip
                size, filled, hz = got.size, got.filled, got.sample_rate_hz
            else:
                log = read_log(tmp_path / "log.csv", axles, sample_rate_hz=rate)
                size, hz = log.time_s.size, log.sample_rate_hz
                filled = size - int(keep.sum())
                assert not any("gap" in w for w in log.warnings) or not keep.all(), log.warnings
            assert abs(hz - 100.0) < 0.01  # (the end rows' own jitter over 60 s)
            assert size == n and filled == n - int(keep.sum())
