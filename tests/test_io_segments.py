"""Long gaps and counter resets split a log into segments; the distance carries over."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pytest

from slipslide import Axle, Settings, compensate_axle
from slipslide.cli import main
from slipslide.errors import CounterGlitchError
from slipslide.io.logs import read_log
from slipslide.segments import compensate_segments, gap_pulses, part_settings
from synthetic import counts_from_distance, flicker, profile, with_ramp, write_csv

AXLE = Axle(circumference_m=3.0188)
AXLES_TOML = "sample_rate_hz = 100.0\n[axles.a1]\ncircumference_m = 3.0188\n"


def _run_log(n: int = 6000, seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    speed, _ = profile(rng, n)
    speed, _, _ = with_ramp(speed, speed)
    distance = np.concatenate([[0.0], np.cumsum(speed[:-1]) * 0.01])
    t = np.round(np.arange(distance.size) * 0.01, 2)
    return t, counts_from_distance(distance, AXLE, start=100)


def _write(path: Path, t: np.ndarray, counts: np.ndarray) -> None:
    path.write_text(
        "time_s,a1\n"
        + "\n".join(f"{float(a)!r},{int(b)}" for a, b in zip(t, counts, strict=True))
        + "\n"
    )


def _compensate(tmp_path: Path, capsys, t, counts) -> tuple[np.ndarray, str]:
    _write(tmp_path / "log.csv", t, counts)
    (tmp_path / "axles.toml").write_text(AXLES_TOML)
    out = tmp_path / "out.csv"
    code = main(
        ["compensate", str(tmp_path / "log.csv"), "--axles", str(tmp_path / "axles.toml"),
         "-o", str(out)]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0, err
    table = pacsv.read_csv(out)
    np.testing.assert_array_equal(table.column("time_s").to_numpy(), t)
    return table.column("a1_distance_raw_m").to_numpy(), err


def test_a_long_gap_splits_the_log_and_the_gap_distance_is_carried(tmp_path, capsys):
    t, counts = _run_log()
    whole, _ = _compensate(tmp_path, capsys, t, counts)
    keep = np.r_[0:3000, 3400 : t.size]  # 4 s without samples while moving
    d, err = _compensate(tmp_path, capsys, t[keep], counts[keep])
    assert "gap of 4.01 s between rows 3000 and 3001" in err and "split" in err
    log = read_log(tmp_path / "log.csv", {"a1": AXLE}, sample_rate_hz=100.0)
    assert log.segments == [slice(0, 3000), slice(3000, keep.size)] and log.breaks == ["gap"]
    # the counter kept counting in the gap: the distance after it is the whole run's
    assert abs(d[2999] - whole[2999]) < 1e-9
    assert abs(d[-1] - whole[-1]) < 1.0, (d[-1], whole[-1])
    assert abs(d[3000] - whole[3400]) < 1.0


def test_a_counter_reset_splits_the_log_and_the_distance_continues(tmp_path, capsys):
    t, counts = _run_log()
    whole, _ = _compensate(tmp_path, capsys, t, counts)
    reset = counts.copy()
    reset[4000:] = (counts[4000:] - counts[4000]) % 65536  # the logger restarted at 0
    d, err = _compensate(tmp_path, capsys, t, reset)
    assert "counter reset or jump at row 4001" in err and "split" in err
    assert 0 <= d[4000] - d[3999] < 0.5  # no jump back, nor the counter's jump forward
    step = (counts[4000] - counts[3999]) * AXLE.pulse_distance_m  # the one step lost
    assert abs(d[-1] - (whole[-1] - step)) < 1.0, (d[-1], whole[-1])


def test_join_shifts_events_and_spikes_to_the_whole_log(tmp_path):
    t, counts = _run_log(3000)
    keep = np.r_[0:1500, 1800 : t.size]
    counts = counts[keep].copy()
    counts[2000] = 31337  # a one-sample spike in the second segment
    _write(tmp_path / "log.csv", t[keep], counts)
    log = read_log(tmp_path / "log.csv", {"a1": AXLE}, sample_rate_hz=100.0)
    settings = Settings()
    seen = []

    def run(c, t0, first):
        seen.append((c.size, t0, first))
        return compensate_axle(c, AXLE, 100.0, part_settings(settings, first), start_time_s=t0)

    r = compensate_segments(log, "a1", AXLE, run)
    assert seen == [(1500, 0.0, True), (keep.size - 1500, float(t[1800]), False)]
    assert r.distance_m.size == keep.size and r.spikes.tolist() == [2000]
    # the default start (auto) detects a moving start itself; "rest" becomes "moving"
    assert part_settings(settings, False) is settings
    assert part_settings(Settings(observer_start="rest"), False).observer_start == "moving"
    assert part_settings(settings, True) is settings


def test_a_gap_too_long_to_know_the_counter_is_warned(tmp_path, capsys):
    t, counts = _run_log(3000)
    t = t.copy()
    t[1500:] += 3600.0  # an hour without samples: the counter may have wrapped many times
    d, err = _compensate(tmp_path, capsys, t, counts)
    # the fusion (the default) says it once for the train, with what it takes instead
    assert "may have wrapped" in err and "speeds at its ends" in err
    assert "not counted" not in err
    assert d[1500] == pytest.approx(d[1499], abs=0.5)


def test_at_a_reset_the_other_axles_keep_their_step(tmp_path):
    t, counts = _run_log(3000)
    k = 2000 + int(np.flatnonzero(np.diff(counts[1999:]) > 0)[0])  # a step of some pulses
    reset = counts.copy()
    reset[k:] = (counts[k:] - counts[k] + 3) % 65536
    path = tmp_path / "log.csv"
    path.write_text(
        "time_s,a1,a2\n"
        + "\n".join(
            f"{float(a)!r},{int(b)},{int(c)}" for a, b, c in zip(t, reset, counts, strict=True)
        )
        + "\n"
    )
    log = read_log(path, {"a1": AXLE, "a2": AXLE}, sample_rate_hz=100.0)
    assert log.breaks == ["reset"] and log.segments[1].start == k
    step = int(counts[k] - counts[k - 1])
    assert step > 0
    assert gap_pulses(log, "a2", AXLE, 70.0) == [step]
    assert gap_pulses(log, "a1", AXLE, 70.0) == [None]


def _write_axles(tmp_path: Path, columns: dict[str, np.ndarray], t: np.ndarray) -> None:
    names = list(columns)
    lines = ["time_s," + ",".join(names)]
    lines += [
        f"{float(t[i])!r}," + ",".join(str(columns[n][i]) for n in names) for i in range(t.size)
    ]
    (tmp_path / "log.csv").write_text("\n".join(lines) + "\n")
    toml = 'sample_rate_hz = 100.0\n[vehicle]\nclass = "tram"\n'
    for n in names:
        toml += f"[axles.{n}]\ncircumference_m = 3.0188\npowered = {str(n != 'free').lower()}\n"
    (tmp_path / "axles.toml").write_text(toml)


def _main(tmp_path: Path, out: Path, *options: str) -> int:
    """``slipslide compensate`` of :func:`_write_axles`' files into ``out``."""
    log, axles = str(tmp_path / "log.csv"), str(tmp_path / "axles.toml")
    return main(["compensate", log, "--axles", axles, "-o", str(out), *options])


@pytest.mark.parametrize("reset", [("free",), ("free", "driven"), ("free", "driven", "other")])
@pytest.mark.parametrize("chunk_rows", ["0", "1000"])
def test_a_reset_of_the_free_axle_keeps_the_fused_distance(tmp_path, capsys, reset, chunk_rows):
    # found by a new user: a reset of the free-rolling axle added its wrapped counter
    # step (45240 pulses, about 2250 m) to the fused distance. The step across a reset
    # is now taken from the axles that did not reset, or from the speed when all did.
    t, counts = _run_log()
    distance = counts - counts[0]
    names = ("free", "driven", "other")
    columns = {n: counts.copy() for n in names}
    for n in reset:
        columns[n][4000:] = (counts[4000:] - counts[4000]) % 65536  # restarted at 0
    _write_axles(tmp_path, columns, t)
    out = tmp_path / "out.csv"
    code = _main(tmp_path, out, "--chunk-rows", chunk_rows)
    err = capsys.readouterr().err
    assert code == 0, err
    assert f"of {'axles' if len(reset) > 1 else 'axle'} 'free'" in err
    assert all(f"'{n}' (a step of" in err for n in reset)
    table = pacsv.read_csv(out)
    train = table.column("train_distance_m").to_numpy()
    truth = distance * AXLE.pulse_distance_m
    # one sample's step is estimated, not counted, when every axle reset
    assert np.max(np.abs(train - truth)) < 0.2, np.max(np.abs(train - truth))
    lo, hi = (table.column(c).to_numpy() for c in ("train_distance_lo_m", "train_distance_hi_m"))
    assert np.all((lo <= truth + 0.06) & (truth - 0.06 <= hi))


@pytest.mark.parametrize("kind", ["gap", "reset"])
@pytest.mark.parametrize("chunk_rows", ["0", "1000"])
def test_the_fused_bounds_never_narrow_at_a_break(tmp_path, capsys, kind, chunk_rows):
    # found by a new user: at a long gap (or a reset) the bounds of the part before it
    # were dropped, the width fell from 8.52 m to 0.30 m. Each part now carries the
    # previous part's final under- and over-reading widths, plus what the break adds.
    # 60 s at 100 Hz: from rest at 0.5 m/s^2 to 15 m/s, about 670 m (the bounds widen
    # by circumference_tolerance of it)
    t = np.round(np.arange(6000) * 0.01, 2)
    distance = np.where(t < 30.0, 0.25 * t**2, 225.0 + 15.0 * (t - 30.0))
    counts = counts_from_distance(distance, AXLE, start=100)
    names = ("free", "driven")
    columns = {n: counts.copy() for n in names}
    if kind == "gap":
        keep = np.r_[0:3000, 3400 : t.size]  # 4 s without samples while moving
        t = t[keep]
        columns = {n: c[keep] for n, c in columns.items()}
        k = 3000
    else:
        k = 4500
        columns["driven"][k:] = (counts[k:] - counts[k]) % 65536  # restarted at 0
    truth = (columns["free"] - columns["free"][0]) * AXLE.pulse_distance_m
    _write_axles(tmp_path, columns, t)
    out = tmp_path / "out.csv"
    code = _main(tmp_path, out, "--chunk-rows", chunk_rows)
    assert code == 0, capsys.readouterr().err
    table = pacsv.read_csv(out)
    train, lo, hi = (
        table.column(c).to_numpy()
        for c in ("train_distance_m", "train_distance_lo_m", "train_distance_hi_m")
    )
    under, over = train - lo, hi - train
    assert under[k - 1] > 0.4 and over[k - 1] > 0.4, (under[k - 1], over[k - 1])
    # the break adds at least one pulse to each side
    assert under[k] >= under[k - 1] + AXLE.pulse_distance_m, (under[k - 1], under[k])
    assert over[k] >= over[k - 1] + AXLE.pulse_distance_m, (over[k - 1], over[k])
    assert np.all((lo <= truth + 1e-9) & (truth - 1e-9 <= hi))


def _reversing() -> tuple[np.ndarray, np.ndarray, int]:
    """A counter at 2 m/s forward for 20 s, then backwards; the sample its descent began
    (the first below the one before it, sample 2001: held as dither up to sample 2006,
    where it is more than counter.DITHER_PULSES below the count)."""
    from slipslide.counter import DITHER_PULSES

    t = np.round(np.arange(4000) * 0.01, 2)
    v = np.where(t < 20.0, 2.0, -2.0)
    distance = np.concatenate([[0.0], np.cumsum(v[:-1]) * 0.01])
    counts = counts_from_distance(distance, AXLE, start=30000)
    below = np.maximum.accumulate(counts) - counts
    deeper = int(np.flatnonzero(below > DITHER_PULSES)[0])  # its sample
    first_down = int(np.flatnonzero(np.diff(counts) < 0)[0]) + 1
    assert (first_down, deeper) == (2001, 2006)  # (the chunks' borders below)
    return t, counts, first_down


@pytest.mark.parametrize("method", ["fusion", "paper"])
@pytest.mark.parametrize("chunk_rows", ["0", "1000"])
def test_a_counter_that_counts_down_is_refused_with_its_row(tmp_path, capsys, method, chunk_rows):
    # found by a new user: a reversing train's counters gave "a part of the log between
    # breaks has 1 sample(s)". A counter that keeps counting down is now refused in one
    # line naming the file, the column and the row where the descent began (the first
    # below the one before it), not the row where it is more than the dither a wheel
    # rocking at a pulse edge makes (counter.DITHER_PULSES, held) below the count.
    t, counts, first_down = _reversing()
    _write_axles(tmp_path, {"free": counts, "driven": counts}, t)
    out = tmp_path / "out.csv"
    out.write_text("old\n")
    code = _main(tmp_path, out, "--method", method, "--chunk-rows", chunk_rows)
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(
        f"slipslide: error: {tmp_path / 'log.csv'}, row {first_down + 1}, field 'free': "
        "the counter counts down"
    ), err
    assert "counters must count up" in err and "speed channels" in err
    assert out.read_text() == "old\n"


@pytest.mark.parametrize("chunk_rows", ["1000", "2003", "2006"])
def test_a_reversal_is_named_where_it_began_across_a_chunks_border(tmp_path, capsys, chunk_rows):
    """By chunks (Parquet: batches of exactly chunk_rows rows) the held descent may
    straddle a batch's border (2003) or end just after it (2006): the row named is the
    descent's first still."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    t, counts, first_down = _reversing()
    _write_axles(tmp_path, {"free": counts}, t)
    log = tmp_path / "log.parquet"
    pq.write_table(pa.table({"time_s": t, "free": counts}), log)
    out = tmp_path / "out.csv"
    code = main(["compensate", str(log), "--axles", str(tmp_path / "axles.toml"), "-o",
                 str(out), "--chunk-rows", chunk_rows])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"slipslide: error: {log}, row {first_down + 1}, field 'free'"), err


@pytest.mark.parametrize("chunk_rows", ["0", "1000"])
def test_a_reset_to_near_zero_is_split_not_taken_for_a_reversal(tmp_path, capsys, chunk_rows):
    # the rule that tells them apart: a reset is one step down, then counting up again
    t, counts = _run_log()
    k = 5000
    low = counts.copy()
    low[k:] = (counts[k:] - counts[k] + 2) % 65536
    low[:k] = (counts[:k] - counts[k - 1] + 5) % 65536  # 5 before the reset, 2 after
    assert low[k - 1] == 5 and low[k] == 2 and np.all(np.diff(low[k:]) >= 0)
    _write_axles(tmp_path, {"free": counts, "driven": low}, t)
    out = tmp_path / "out.csv"
    code = _main(tmp_path, out, "--chunk-rows", chunk_rows)
    err = capsys.readouterr().err
    assert code == 0, err
    assert f"counter reset or jump at row {k + 1} of axle 'driven'" in err


@pytest.mark.parametrize("chunk_rows", ["0", "1000"])
def test_a_part_of_one_sample_between_two_jumps_is_left_out(tmp_path, capsys, chunk_rows):
    # two counter jumps on consecutive rows leave a part of one sample between them: it
    # was refused whole ("too short to fuse"); the row is left out, named, the two
    # breaks taken as one, and the free axle carries the distance over them
    t, counts = _run_log()
    k = 4000
    jumped = counts.copy()
    jumped[k] = (counts[k] + 20000) % 65536
    jumped[k + 1 :] = (counts[k + 1 :] + 40000) % 65536
    _write_axles(tmp_path, {"free": counts, "driven": jumped}, t)
    code = _main(tmp_path, tmp_path / "out.csv", "--chunk-rows", chunk_rows)
    err = " ".join(capsys.readouterr().err.split())
    assert code == 0, err
    assert f"row {k + 1} lies alone between two breaks" in err
    res = pacsv.read_csv(tmp_path / "out.csv").to_pydict()
    assert len(res["time_s"]) == t.size - 1
    true = (counts[-1] - counts[0]) % 65536 * AXLE.pulse_distance_m
    assert abs(res["train_distance_m"][-1] - true) < 0.2


@pytest.mark.parametrize("chunk_rows", ["0", "1500"])
def test_a_minute_gap_while_moving_is_counted_within_the_vehicle_limits(
    tmp_path, capsys, chunk_rows
):
    """A new user's 60 s logger gap at 10 m/s with 16-bit counters (a range of 3244 m,
    under the 4200 m that max_speed_mps = 70 allows in a minute): the fusion took the
    train's end speeds times the gap, 150 m short. A passenger train between those end
    speeds cannot run a counter range in 60 s, so the counted steps are the distance."""
    rate, q = 100.0, 2.97 / 60
    t_all = np.arange(0.0, 200.0, 1 / rate)
    accel = np.interp(t_all, [0, 5, 20, 25, 140, 150, 185, 190], [0, 0.5, 0.5, 0, 0, -0.3, -0.3, 0])
    v = np.maximum(np.cumsum(accel) / rate, 0.0)
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) / rate])
    keep = (t_all < 50.0) | (t_all >= 110.0)
    cols = {}
    for name, c in (("free", 2.97), ("driven", 3.0), ("other", 2.94)):
        cols[name] = (np.floor(x / (c / 60) + 0.3).astype(np.int64) % 65536)[keep]
    t = np.round(t_all[keep], 2)
    lines = ["time_s," + ",".join(cols)]
    lines += [f"{float(t[i])!r}," + ",".join(str(cols[n][i]) for n in cols) for i in range(t.size)]
    (tmp_path / "log.csv").write_text("\n".join(lines) + "\n")
    toml = 'sample_rate_hz = 100.0\n[vehicle]\nclass = "passenger"\n'
    for name, c in (("free", 2.97), ("driven", 3.0), ("other", 2.94)):
        toml += f"[axles.{name}]\ncircumference_m = {c}\npulses_per_rev = 60\n"
        toml += f"counter_bits = 16\npowered = {str(name != 'free').lower()}\n"
    (tmp_path / "axles.toml").write_text(toml)
    out = tmp_path / "out.csv"
    assert _main(tmp_path, out, "--chunk-rows", chunk_rows) == 0
    capsys.readouterr()
    res = pacsv.read_csv(out).to_pydict()
    true = x[keep]
    got = np.asarray(res["train_distance_m"])
    assert q * 60 * 10 < true[-1] - got[-1] + 1e9  # (the log is long enough to matter)
    assert abs(got[-1] - true[-1]) < 0.5, (got[-1], true[-1])
    assert np.all(np.asarray(res["train_distance_lo_m"]) <= true + 1e-9)
    assert np.all(true <= np.asarray(res["train_distance_hi_m"]) + 1e-9)


@pytest.mark.parametrize("chunked", [False, True])
def test_a_long_bridged_gap_is_warned_that_its_inside_is_a_guess(tmp_path, chunked):
    """A max_gap_s raised over a gap bridges it with a guess of the wheel's motion
    inside: the warning says so and how to split instead (both readers' words); a gap
    within the default second is warned as before."""
    from slipslide.io.chunks import scan_log

    t, counts = _run_log()
    for gap, long in ((300, True), (50, False)):  # 3 s and 0.5 s without samples
        keep = np.r_[0:3000, 3000 + gap : t.size]
        _write(tmp_path / "log.csv", t[keep], counts[keep])
        if chunked:
            scanned = scan_log(tmp_path / "log.csv", {"a1": AXLE}, sample_rate_hz=100.0,
                               max_gap_s=5.0, chunk_rows=1000, folder=tmp_path)  # fmt: skip
            warnings = scanned.warnings
        else:
            log = read_log(tmp_path / "log.csv", {"a1": AXLE}, sample_rate_hz=100.0,
                           max_gap_s=5.0)  # fmt: skip
            warnings = log.warnings
        line = next(w for w in warnings if "bridged by filling" in w)
        assert ("a max_gap_s below the gap splits the log there instead" in line) is long


@pytest.mark.parametrize("chunk_rows", ["0", "700"])
def test_the_fused_bounds_widen_inside_a_filled_gap(tmp_path, capsys, monkeypatch, chunk_rows):
    """A 4 s gap bridged by filling (max_gap_s = 5) while the train accelerates at
    0.5 m/s^2: the counters are filled at the acceleration from the wheel's speed into the
    gap to the gap's exact step (slipslide.counter.gap_fill), so the fused distance stays
    within a few cm of the truth where the chord between the gap's ends is 1 m off. The
    bounds widen by what the vehicle's limits allow about that chord, a tau (L - tau) / 2
    (passenger: 1.5 m/s^2 below, 3.0 m/s^2 above), plus the fill's distance from the
    chord on the side it lies, on top of the fusion's own widths (the same run with the
    widening taken out), and hold the truth; at every real sample they are the fusion's
    own. By chunks as at once."""
    import slipslide.chunked
    import slipslide.pipeline

    rate, q = 100.0, 2.97 / 60
    t_all = np.arange(0.0, 60.0, 1 / rate)
    accel = np.interp(t_all, [0, 2, 40, 42], [0, 0.5, 0.5, 0])
    v = np.maximum(np.cumsum(accel) / rate, 0.0)
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) / rate])
    keep = (t_all < 20.0) | (t_all >= 24.0)  # 20.00 .. 23.99 s missing
    _write(tmp_path / "log.csv", np.round(t_all[keep], 2),
           np.floor(x / q + 0.3).astype(np.int64)[keep])  # fmt: skip
    (tmp_path / "axles.toml").write_text(
        'sample_rate_hz = 100.0\n[vehicle]\nclass = "passenger"\n'
        "[axles.a1]\ncircumference_m = 2.97\npulses_per_rev = 60\npowered = false\n"
    )
    (tmp_path / "settings.toml").write_text("max_gap_s = 5.0\n")

    def bounds(out: str) -> dict[str, np.ndarray]:
        code = main(["compensate", str(tmp_path / "log.csv"), "--axles",
                     str(tmp_path / "axles.toml"), "--settings", str(tmp_path / "settings.toml"),
                     "-o", str(tmp_path / out), "--chunk-rows", chunk_rows])  # fmt: skip
        assert code == 0, capsys.readouterr().err
        res = pacsv.read_csv(tmp_path / out).to_pydict()
        return {k: np.asarray(res[k]) for k in ("time_s", "train_distance_m",
                                                "train_distance_lo_m", "train_distance_hi_m")}  # fmt: skip

    got = bounds("out.csv")
    with monkeypatch.context() as mp:
        for module in (slipslide.pipeline, slipslide.chunked):
            mp.setattr(module, "filled_widths", lambda *args: None)
        own = bounds("own.csv")
    # the gap's 400 samples filled, 20.00 .. 23.99 s, between the real 19.99 and 24.00 s
    np.testing.assert_allclose(got["time_s"][[1999, 2000, 2399, 2400]], [19.99, 20.0, 23.99, 24.0])
    d = got["train_distance_m"]
    np.testing.assert_array_equal(d, own["train_distance_m"])
    inside = slice(2000, 2400)
    chord = np.interp(np.arange(2000, 2400), [1999, 2400], x[[1999, 2400]])
    assert np.max(np.abs(chord - x[inside])) > 0.8  # the chord: far off the truth
    assert np.max(np.abs(d[inside] - x[inside])) < 0.1  # the fill: near it
    assert np.all(
        (got["train_distance_lo_m"] <= x + 1e-9) & (x <= got["train_distance_hi_m"] + 1e-9)
    )
    tau = (np.arange(2000, 2400) - 1999) / rate
    room = tau * (4.01 - tau) / 2  # the chord's room, per m/s^2
    off = d[inside] - np.interp(np.arange(2000, 2400), [1999, 2400], d[[1999, 2400]])
    assert off.min() < -0.5  # the fill (as the truth) is behind its chord, accelerating
    for key, a, side in (("train_distance_lo_m", -1.5, -np.maximum(off, 0)),
                         ("train_distance_hi_m", 3.0, np.maximum(-off, 0))):  # fmt: skip
        np.testing.assert_allclose(got[key][inside] - own[key][inside], a * room + side, atol=1e-9)
        real = np.r_[0:2000, 2400 : d.size]
        np.testing.assert_array_equal(got[key][real], own[key][real])


def test_hold_dither_holds_a_count_a_pulse_or_two_back_and_carries_across_batches() -> None:
    from slipslide.io.logs import hold_dither

    v = np.array([5, 6, 5, 5, 6, 7, 6, 4, 3, 9, 8, 10], np.int64)
    out, held = hold_dither(v)
    # 5 under 6 twice, 6 under 7, 4 under 7 is 3 below: left for the reset/reversal rules
    np.testing.assert_array_equal(out, [5, 6, 6, 6, 6, 7, 7, 4, 4, 9, 9, 10])
    np.testing.assert_array_equal(held, [2, 3, 6, 8, 10])
    for cut in range(1, v.size):  # batch by batch, the previous batch's last output carried
        first, h1 = hold_dither(v[:cut])
        second, h2 = hold_dither(v[cut:], int(first[-1]))
        np.testing.assert_array_equal(np.concatenate([first, second]), out)
        np.testing.assert_array_equal(np.concatenate([h1, h2 + cut]), held)
    same, none = hold_dither(np.arange(10, dtype=np.int64))
    assert none.size == 0 and same.base is None  # nothing to hold: the values as given


@pytest.mark.parametrize("chunk_rows", ["0", "700"])
def test_an_encoder_rocking_at_a_pulse_edge_at_a_standstill_is_held_not_split(
    tmp_path, capsys, chunk_rows
):
    """A new user's up/down encoder at standstill flickers between two counts (1-30
    samples each): each flicker back was a counter reset, the log split 49 times and the
    distance a pulse longer each time (+2.4 m). The flicker is held at the higher count,
    said once, and the distance is the counters' own."""
    rate, q = 100.0, 3.0188 / 60  # _write_axles' axles
    t = np.round(np.arange(0.0, 60.0, 1 / rate), 2)
    accel = np.interp(t, [0, 5, 15, 20, 35, 40, 50], [0, 0, 0.5, 0, 0, -0.5, 0])
    v = np.maximum(np.cumsum(accel) / rate, 0)
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) / rate])
    c = np.floor(x / q + 0.5).astype(np.int64) + 1000
    back = flicker(t.size, np.random.default_rng(2))
    rocking = c - (back & (v < 1e-6))
    _write_axles(tmp_path, {"free": rocking, "driven": c}, t)
    out = tmp_path / "out.csv"
    assert _main(tmp_path, out, "--chunk-rows", chunk_rows) == 0
    err = capsys.readouterr().err
    assert "counter reset" not in err
    assert err.count("pulses below the count before them") == 1, err
    assert "axle 'free'" in err and "a wheel rocking at a pulse edge" in err
    res = pacsv.read_csv(out).to_pydict()
    assert res["free_distance_raw_m"][-1] == pytest.approx(res["driven_distance_raw_m"][-1])
    assert abs(res["train_distance_m"][-1] - x[-1]) < 2 * q


def test_the_per_axle_method_holds_dither_in_batch_and_streaming() -> None:
    """compensate_axle and the streaming Odometer on raw counts with a flicker of two
    samples a pulse back (it was refused as a counter reset): held, the same counts."""
    from slipslide import Odometer

    raw = np.concatenate([np.arange(100, 400), [399, 398, 398, 399, 400], np.arange(401, 700)])
    res = compensate_axle(raw.astype(np.int64), AXLE, 100.0)
    odo = Odometer(AXLE, sample_rate_hz=100.0, record=True)
    for c in raw.tolist():
        odo.update(c)
    streamed = odo.finish()
    np.testing.assert_array_equal(streamed.distance_raw_m, res.distance_raw_m)
    from slipslide.counter import unwrap_counts

    counts = unwrap_counts(raw, AXLE, sample_rate_hz=100.0).counts
    assert np.diff(counts).min() == 0 and counts[-1] == 599  # 399 held over the flicker


def test_gap_fill_keeps_the_acceleration_into_a_gap_and_ends_on_its_step() -> None:
    """slipslide.counter.gap_fill: a wheel at a constant acceleration through the entry
    window and the gap is filled on its own curve (to a pulse), a steady one on the chord;
    the count ends exactly on the gap's step, never turns back, and wraps with the
    counter; without an entry rate the chord."""
    from slipslide.counter import gap_fill

    k, m = 50, 400  # 0.5 s of rows before a 4 s gap, at 100 Hz
    a = 0.01  # pulses per period^2: a steady 1 m/s^2 on 1 cm pulses
    c = 100.0 + a * np.arange(-k, m + 1) ** 2 / 2 + 3.0 * np.arange(-k, m + 1)
    n = np.floor(c).astype(np.int64)  # counts from k periods before the gap to its end
    entry, step = int(n[k] - n[0]), int(n[-1] - n[k])
    got = gap_fill(int(n[k]), step, m, entry, k, 65536)
    assert np.max(np.abs(got - n[k + 1 : -1])) <= 1
    chord = gap_fill(int(n[k]), step, m, None, k, 65536)
    assert np.max(np.abs(chord - n[k + 1 : -1])) > 150  # a pulse is a cm: 1.5 m off
    steady = gap_fill(7, 800, m, 100, k, 65536)  # 2 pulses a period before and across
    np.testing.assert_array_equal(steady, 7 + 2 * np.arange(1, m))
    wild = gap_fill(65530, 40, m, 4000, k, 65536)  # an entry rate the gap cannot hold
    steps = np.diff(np.concatenate([[65530], wild, [(65530 + 40) % 65536]])) % 65536
    assert steps.sum() == 40  # forward only, across the wrap, onto the step
    assert gap_fill(0, 0, m, 0, k, 65536).tolist() == [0] * (m - 1)


@pytest.mark.parametrize("chunk_rows", [7, 64, 1000])
def test_short_gaps_are_filled_alike_by_both_readers(tmp_path, chunk_rows):
    """Short gaps across a run that accelerates and brakes, one at the log's start (no
    0.5 s of rows before it: the chord), one 0.3 s after another (the chord too) and a
    0.03 s one every 0.97 s (entry windows across the reader's pieces), read by read_log
    and scanned by chunks smaller and larger than the 0.5 s entry window: the same
    samples, the same filled counts."""
    from slipslide.io.chunks import scan_log

    t, counts = _run_log()
    keep = np.ones(t.size, bool)
    for a, b in ((10, 40), (900, 960), (1250, 1300), (1330, 1420), (3017, 3080), (5003, 5004)):
        keep[a:b] = False
    for a in range(1500, 6000, 97):
        keep[a : a + 3] = False
    kwargs = {"sample_rate_hz": 100.0, "max_gap_s": 2.0}
    _write(tmp_path / "log.csv", t[keep], counts[keep])
    log = read_log(tmp_path / "log.csv", {"a1": AXLE}, **kwargs)
    assert log.time_s.size == t.size and len(log.segments) == 1
    # away from the chord where the wheel's speed changes (not a test of the truth)
    assert np.max(np.abs(log.counters["a1"] - counts)) < 10
    scanned = scan_log(tmp_path / "log.csv", {"a1": AXLE}, chunk_rows=chunk_rows,
                       folder=tmp_path, **kwargs)  # fmt: skip
    np.testing.assert_array_equal(scanned.counters(0, scanned.size)[:, 0], log.counters["a1"])


def test_unwrap_counts_holds_a_spike_the_counter_comes_back_from_a_pulse_behind() -> None:
    """A one-sample spike whose next sample is a pulse or two behind the one before it
    (an encoder rocking at a standstill): the spike and the rocking are held at the last
    good count, as the streaming units hold them; it used to be taken for a reset."""
    from slipslide.counter import StreamingUnwrapper, unwrap_counts

    axle = Axle(circumference_m=3.0)
    raw = np.array([990, 995, 999, 31000, 998, 998, 999, 997, 999, 1000, 1003], np.int64)
    got = unwrap_counts(raw, axle, sample_rate_hz=100.0)
    np.testing.assert_array_equal(got.counts, [0, 5, 9, 9, 9, 9, 9, 9, 9, 10, 13])
    np.testing.assert_array_equal(got.spikes, [3])
    stream = StreamingUnwrapper(axle, sample_rate_hz=100.0, max_speed_mps=70.0)
    assert [stream.push(v) for v in raw.tolist()] == got.counts.tolist()
    with pytest.raises(CounterGlitchError):  # three pulses behind: not dither, a jump
        unwrap_counts(np.array([990, 999, 31000, 996, 997], np.int64), axle, sample_rate_hz=100.0)


@pytest.mark.parametrize("chunk_rows", ["0", "200", "301", "302"])
def test_a_spike_before_a_flicker_is_held_by_every_batch_path(tmp_path, capsys, chunk_rows):
    """Two axles on one train that stops; at the standstill one counter spikes for a
    sample and then rocks a pulse back and forth. Every batch path (at once, by chunks
    with the spike and the rocking on either side of a chunk's border) holds both: the
    log is not split (it was refused, a one-sample part), the two axles' counted
    distances agree, and TrainOdometer counts the same."""
    from slipslide import TrainOdometer

    n = 600
    a = np.full(n, 999, np.int64)
    a[:200] = np.arange(200) // 2 + 900
    b = a + 1000
    a[300] = 31000  # the spike, then a pulse back every other sample
    a[301:340:2] = 998
    (tmp_path / "log.csv").write_text(
        "time_s,a,b\n" + "\n".join(f"{i / 100!r},{a[i]},{b[i]}" for i in range(n)) + "\n"
    )
    (tmp_path / "axles.toml").write_text(
        "sample_rate_hz = 100.0\n[axles.a]\ncircumference_m = 3.0\npowered = false\n"
        "[axles.b]\ncircumference_m = 3.0\npowered = false\n"
    )
    out = tmp_path / "out.csv"
    code = main(["compensate", str(tmp_path / "log.csv"), "--axles", str(tmp_path / "axles.toml"),
                 "-o", str(out), "--chunk-rows", chunk_rows])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0, err
    assert "1 one-sample counter spike(s) (row 301)" in err
    res = pacsv.read_csv(out).to_pydict()
    np.testing.assert_array_equal(res["a_distance_raw_m"], res["b_distance_raw_m"])
    odo = TrainOdometer({"a": Axle(circumference_m=3.0, powered=False),
                         "b": Axle(circumference_m=3.0, powered=False)}, 100.0)  # fmt: skip
    for i in range(n):
        odo.update([a[i], b[i]])
    assert odo.axle_distance_m["a"] == odo.axle_distance_m["b"]


@pytest.mark.parametrize("chunk_rows", ["0", "300"])
def test_a_counter_reset_inside_a_short_gap_splits_the_log_once(tmp_path, capsys, chunk_rows):
    """A 0.5 s gap (within max_gap_s) across which one counter restarted from 0: filling
    it handed each filled sample a step no wheel makes and split the log at every one of
    them (52 parts, 51 warnings naming row 0). Now the gap splits the log once, its
    warning says why and names the rows, the other axle carries the distance over it, by
    chunks as at once; TrainOdometer holds that counter over the dropout and warns."""
    from slipslide import TrainOdometer

    t = np.round(np.arange(0.0, 20.0, 0.01), 2)
    c = np.floor(np.arange(t.size) * 0.2).astype(np.int64) + 100  # 20 pulses/s
    keep = (t < 5.0) | (t >= 5.5)
    a = c.copy()
    a[t >= 5.5] -= a[np.searchsorted(t, 5.5)]  # restarted from 0 in the gap
    _write_axles(tmp_path, {"a": a[keep], "free": c[keep]}, t[keep])
    out = tmp_path / "out.csv"
    code = main(["compensate", str(tmp_path / "log.csv"), "--axles", str(tmp_path / "axles.toml"),
                 "-o", str(out), "--chunk-rows", chunk_rows])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0, err
    lines = [w for w in err.splitlines() if "warning" in w]
    assert len(lines) == 1, lines
    assert "gap of 0.51 s between rows 500 and 501 (within max_gap_s = 1 s, but across it" in err
    step = int((a[550] - a[499]) % 65536)  # rows 500 and 501 are samples 499 and 550
    assert f"'a' steps {step} pulses" in " ".join(err.split()), err
    res = pacsv.read_csv(out).to_pydict()
    assert res["time_s"][-1] == 19.99 and len(res["time_s"]) == keep.sum()  # not filled
    true = (c[keep] - c[0]) * AXLE.pulse_distance_m
    assert abs(res["train_distance_m"][-1] - true[-1]) < 0.1
    odo = TrainOdometer({"a": AXLE, "free": Axle(circumference_m=3.0188, powered=False)}, 100.0)
    for i in np.flatnonzero(keep):
        est = odo.update([a[i], c[i]], time_s=float(t[i]))
    assert any(f"'a' steps {step} pulses" in w for w in odo.warnings), odo.warnings
    assert abs(est.distance_m - true[-1]) < 0.5


@pytest.mark.parametrize("bits", [16, 32])
@pytest.mark.parametrize("chunk_rows", ["0", "300"])
def test_the_only_counter_resetting_inside_a_short_gap_adds_no_distance(
    tmp_path, capsys, bits, chunk_rows
):
    """A single-axle log whose counter restarts from 0 inside a 0.5 s gap: the step
    across it (up to 2^bits pulses) is no distance a wheel turns in 0.5 s, so it is not
    carried (it was: +3.3 km with 16 bits, +2e8 m with 32, found by a fuzzer); the fused
    train distance takes the gap from the speed, and the per-axle paper method loses just
    that gap's distance."""
    t = np.round(np.arange(0.0, 20.0, 0.01), 2)
    c = np.floor(np.arange(t.size) * 0.2).astype(np.int64) + 2**bits - 5000
    keep = (t < 5.0) | (t >= 5.5)
    c[t >= 5.5] -= c[np.searchsorted(t, 5.5)]
    c %= 2**bits
    (tmp_path / "log.csv").write_text(
        "time_s,a\n"
        + "\n".join(f"{float(t[i])!r},{int(c[i])}" for i in np.flatnonzero(keep))
        + "\n"
    )
    (tmp_path / "axles.toml").write_text(
        f"sample_rate_hz = 100.0\n[axles.a]\ncircumference_m = 3.0188\ncounter_bits = {bits}\n"
    )
    true = 0.2 * (t[keep][-1] * 100) * AXLE.pulse_distance_m
    for method in ("fusion", "paper"):
        out = tmp_path / f"{method}.csv"
        code = main(["compensate", str(tmp_path / "log.csv"), "--axles",
                     str(tmp_path / "axles.toml"), "-o", str(out), "--method", method,
                     "--chunk-rows", chunk_rows])  # fmt: skip
        err = capsys.readouterr().err
        assert code == 0, err
        assert "may have wrapped" not in err  # (no counter of these wraps in 0.5 s)
        res = pacsv.read_csv(out).to_pydict()
        if method == "fusion":
            assert abs(res["train_distance_m"][-1] - true) < 0.5, res["train_distance_m"][-1]
        else:
            lost = 0.2 * 51 * AXLE.pulse_distance_m  # the gap's 0.51 s not counted
            assert abs(res["a_distance_raw_m"][-1] - (true - lost)) < 0.2


def _restart_in_a_gap() -> tuple[np.ndarray, ...]:
    """A train at 8-10 m/s across a 4 s gap (15-19 s) on driven d1, d2 and a free axle:
    the times, speeds, distances, the rows kept, the counts by axle and the samples
    after the gap (for the free axle's restart)."""
    t = np.round(np.arange(0.0, 30.0, 0.01), 2)
    v = np.interp(t, [0, 10, 30], [0.0, 8.0, 12.0])
    x = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) * 0.01])
    keep = (t < 15.0) | (t >= 19.0)
    cols = {
        n: np.floor(x / AXLE.pulse_distance_m).astype(np.int64) + 7 for n in ("d1", "d2", "free")
    }
    after = t >= 19.0
    return t, v, x, keep, cols, after


@pytest.mark.parametrize("chunk_rows", ["0", "300"])
def test_a_step_across_a_long_gap_beyond_the_trains_reach_is_not_its_distance(
    tmp_path, capsys, chunk_rows
):
    """The free-rolling axle's counter restarts inside a 4 s gap (the log split there),
    its step across it 180 m: within max_speed_mps (280 m in 4 s) but beyond what a
    passenger train at 6-10 m/s can run in 4 s within its limits. It was the train's
    distance over the gap (the free axle's step preferred: +140 m); now that step is left
    out and the driven axles' steps carry the gap."""
    t, _v, x, keep, cols, after = _restart_in_a_gap()
    cols["free"][after] = cols["free"][after] - cols["free"][np.argmax(after)] + 100
    cols["free"][after] += cols["free"][np.argmax(after) - 400] + 3600 - 100  # 180 m step
    _write_axles(tmp_path, {n: c[keep] % 65536 for n, c in cols.items()}, t[keep])
    out = tmp_path / "out.csv"
    code = main(["compensate", str(tmp_path / "log.csv"), "--axles", str(tmp_path / "axles.toml"),
                 "-o", str(out), "--chunk-rows", chunk_rows])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    res = pacsv.read_csv(out).to_pydict()
    true = x[keep] - x[0]
    assert abs(res["train_distance_m"][-1] - true[-1]) < 1.0, res["train_distance_m"][-1]
    parts = tmp_path / "parts.csv"  # by chunks the same (the per-axle columns too)
    code = main(["compensate", str(tmp_path / "log.csv"), "--axles", str(tmp_path / "axles.toml"),
                 "-o", str(parts), "--chunk-rows", "250"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    for name, values in pacsv.read_csv(parts).to_pydict().items():
        np.testing.assert_allclose(values, res[name], rtol=0, atol=1e-9, err_msg=name)
    # the per-axle paper method: that axle loses the gap (37.7 m), it gains no 180 m
    paper = tmp_path / "paper.csv"
    code = main(["compensate", str(tmp_path / "log.csv"), "--axles", str(tmp_path / "axles.toml"),
                 "-o", str(paper), "--method", "paper", "--chunk-rows", chunk_rows])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    got = pacsv.read_csv(paper).to_pydict()
    gap = x[1900] - x[1499]
    assert abs(got["free_distance_raw_m"][-1] - (true[-1] - gap)) < 0.5
    assert abs(got["d1_distance_raw_m"][-1] - true[-1]) < 0.5  # its step carried


def test_gap_fill_keeps_every_filled_step_plausible() -> None:
    """From a standstill into a gap whose step needs 80 % of the largest plausible
    rate on average: at one acceleration the last filled samples would step 1.6x that
    (no wheel can: the readers took each for a reset, row 0), so with ``limit`` the
    acceleration is bent to keep both ends below it; the step stays exact."""
    from slipslide.counter import gap_fill

    m, k, limit = 33, 50, 18
    step = int(0.8 * (limit - 1) * m)
    free = np.diff(np.concatenate([[0], gap_fill(0, step, m, 0, k, 4096), [step]]))
    assert free.max() > limit  # what the readers used to split at
    held = np.diff(np.concatenate([[0], gap_fill(0, step, m, 0, k, 4096, limit), [step]]))
    assert held.max() <= limit and held.min() >= 0 and held.sum() == step


def test_lone_rows_between_breaks_are_left_out_and_their_breaks_joined() -> None:
    """slipslide.io.logs.lone_samples / without_lone: a part of one sample (between two
    gaps, a gap and a reset, at the log's start or end, or two in a row) is left out;
    the breaks on its sides become one, a gap only if both were."""
    from slipslide.io.logs import lone_samples, without_lone

    starts = {10: "gap", 11: "gap", 50: "reset", 51: "gap", 80: "gap"}
    assert lone_samples(starts, 100) == [10, 50]
    assert without_lone(starts, [10, 50]) == {10: "gap", 49: "reset", 78: "gap"}
    ends = {1: "gap", 99: "reset"}  # a lone first row and a lone last row
    assert lone_samples(ends, 100) == [0, 99]
    assert without_lone(ends, [0, 99]) == {}
    chain = {20: "gap", 21: "reset", 22: "gap"}  # two lone rows in a row
    assert lone_samples(chain, 40) == [20, 21]
    assert without_lone(chain, [20, 21]) == {20: "reset"}
    assert lone_samples({1: "gap"}, 3) == [0]
    assert lone_samples({1: "gap"}, 2) == []  # (nothing would be left)


@pytest.mark.parametrize("chunk_rows", ["0", "300"])
def test_a_row_alone_between_two_gaps_is_left_out_not_the_whole_log(tmp_path, capsys, chunk_rows):
    """A logger's lone row between a 2 s dropout and a 0.5 s one across which a counter
    restarted (two breaks one row apart): the log was refused whole ("1 sample(s): too
    short to fuse"). The row is left out with a warning naming it, the two breaks taken
    as one, and the distance is carried over both."""
    t = np.round(np.arange(0.0, 30.0, 0.01), 2)
    c = np.floor(np.arange(t.size) * 0.2).astype(np.int64) + 100  # 10 m/s on 5 cm pulses
    keep = (t < 10.0) | ((t >= 12.0) & (t < 12.01)) | (t >= 12.5)
    a = c.copy()
    a[t >= 12.5] -= a[np.searchsorted(t, 12.5)]  # restarted in the second dropout
    _write_axles(tmp_path, {"a": a[keep], "free": c[keep]}, t[keep])
    out = tmp_path / "out.csv"
    code = main(["compensate", str(tmp_path / "log.csv"), "--axles", str(tmp_path / "axles.toml"),
                 "-o", str(out), "--chunk-rows", chunk_rows])  # fmt: skip
    err = " ".join(capsys.readouterr().err.split())
    assert code == 0, err
    assert "row 1001 lies alone between two breaks" in err
    res = pacsv.read_csv(out).to_pydict()
    assert len(res["time_s"]) == keep.sum() - 1 and 12.0 not in res["time_s"]
    true = (c[keep][-1] - c[0]) * AXLE.pulse_distance_m
    assert abs(res["train_distance_m"][-1] - true) < 0.5, (res["train_distance_m"][-1], true)


@pytest.mark.parametrize("chunk_rows", ["0", "250"])
def test_a_step_across_a_long_gap_short_of_the_trains_least_is_not_its_distance(
    tmp_path, capsys, chunk_rows
):
    """The free-rolling axle's counter restarts inside a 4 s gap at 8-10 m/s so that its
    step across is 14 m, where the train runs at least 25 m in 4 s from those speeds
    within its limits (the logger-defect fuzzer: the only counted free axle's 14 m stood
    for a 60 m gap, 46 m lost). Half that least, less a pulse, is the floor: the step is
    left out and the driven axles carry the gap."""
    from slipslide.segments import least_m

    t, v, x, keep, cols, after = _restart_in_a_gap()
    cols["free"][after] += 280 - (cols["free"][np.argmax(after)] - cols["free"][1499])  # 14 m
    _write_axles(tmp_path, {n: c[keep] % 65536 for n, c in cols.items()}, t[keep])
    assert least_m(float(v[1499]), float(v[1900]), 4.01, 1.6, 3.2) > 2 * 14.0 + 0.1
    out = tmp_path / "out.csv"
    code = main(["compensate", str(tmp_path / "log.csv"), "--axles", str(tmp_path / "axles.toml"),
                 "-o", str(out), "--chunk-rows", chunk_rows])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    res = pacsv.read_csv(out).to_pydict()
    true = x[keep][-1] - x[0]
    assert abs(res["train_distance_m"][-1] - true) < 1.0, (res["train_distance_m"][-1], true)


def _spiky_log() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two axles at 20 pulses/s for 20 s: counter 'a' spikes at rows 51 (inside the
    streaming unit's first, buffered second) and 801, counter 'b' resets at row 1201."""
    t = np.round(np.arange(0.0, 20.0, 0.01), 2)
    c = np.floor(np.arange(t.size) * 0.2).astype(np.int64) + 100
    a, b = c.copy(), c + 500
    a[50], a[800] = 20000, 31000
    b[1200:] -= b[1200] - 3
    return t, a, b


@pytest.mark.parametrize("chunk_rows", ["0", "300"])
def test_streaming_warns_of_a_reset_and_a_spike_at_the_rows_the_batch_names(
    tmp_path, capsys, chunk_rows
):
    """TrainOdometer held the spikes and counted on over the reset without a word, where
    the batch readers warn of both. Now it warns of each once, naming the axle and the
    data row (from 1, as the batch counts them), with or without times."""
    import re

    from slipslide import TrainOdometer

    t, a, b = _spiky_log()
    (tmp_path / "log.csv").write_text(
        "time_s,a,b\n" + "\n".join(f"{float(t[i])!r},{a[i]},{b[i]}" for i in range(t.size)) + "\n"
    )
    (tmp_path / "axles.toml").write_text(
        "sample_rate_hz = 100.0\n[axles.a]\ncircumference_m = 3.0\npowered = false\n"
        "[axles.b]\ncircumference_m = 3.0\n"
    )
    out = tmp_path / "out.csv"
    code = main(["compensate", str(tmp_path / "log.csv"), "--axles", str(tmp_path / "axles.toml"),
                 "-o", str(out), "--chunk-rows", chunk_rows])  # fmt: skip
    err = " ".join(capsys.readouterr().err.split())
    assert code == 0, err
    resets = re.findall(r"counter reset or jump at row (\d+) of axle '(\w+)'", err)
    spikes = re.findall(r"axle '(\w+)': \d+ one-sample counter spike\(s\) \(rows? ([\d, ]+)\)", err)
    batch_resets = {(name, int(row)) for row, name in resets}
    batch_spikes = {(name, int(r)) for name, rows in spikes for r in rows.split(", ")}
    assert batch_resets == {("b", 1201)} and batch_spikes == {("a", 51), ("a", 801)}, err
    axles = {"a": Axle(circumference_m=3.0, powered=False), "b": Axle(circumference_m=3.0)}
    for timed in (False, True):
        odo = TrainOdometer(axles, 100.0)
        for i in range(t.size):
            odo.update([a[i], b[i]], time_s=float(t[i]) if timed else None)
        said = " | ".join(odo.warnings)
        assert len(odo.warnings) == 3, said
        found = re.findall(r"counter reset or jump at row (\d+) of axle '(\w+)'", said)
        assert {(name, int(row)) for row, name in found} == batch_resets, said
        found = re.findall(r"axle '(\w+)': one-sample counter spike \(row (\d+)", said)
        assert {(name, int(row)) for name, row in found} == batch_spikes, said
        assert "a step of 30741 pulses" in said  # (31000 - 259, the count before it)


def test_streaming_warns_of_the_first_few_spikes_of_an_axle_then_once_more():
    """A noisy counter's spikes are each warned up to WARN_EACH, then once that more
    follow: the unit's warnings stay a short list over an endless run."""
    from slipslide import TrainOdometer
    from slipslide.fusion.streaming import WARN_EACH

    c = np.floor(np.arange(3000) * 0.2).astype(np.int64) + 100
    a = c.copy()
    a[200:3000:100] = 40000  # 28 spikes
    odo = TrainOdometer({"a": Axle(circumference_m=3.0), "b": Axle(circumference_m=3.0)}, 100.0)
    for i in range(c.size):
        odo.update([a[i], c[i]])
    assert len(odo.warnings) == WARN_EACH + 1, odo.warnings
    assert all("one-sample counter spike (row" in w for w in odo.warnings[:WARN_EACH])
    assert odo.warnings[-1] == (
        f"axle 'a': more one-sample counter spikes from row {201 + 100 * WARN_EACH} on, not "
        "warned one by one"
    )
    assert odo.axle_distance_m["a"] == odo.axle_distance_m["b"]  # all held


def test_a_runs_warnings_come_by_row_in_both_paths(tmp_path, capsys):
    """The warnings of a run came in the order the code found them (the reader's reset
    at row 1201 before the spikes at rows 51 and 801, the dither at row 1303 before the
    gap at row 1500 or after it by path). Now both paths give the same lines: those
    naming no row first (a dead axle), then by the first row each names; slipslide
    compensate prints them so. (By chunks without the dead axle: with it the chunked path
    hands the log to the whole-log one.)"""
    import re

    from slipslide.chunked import compensate_chunked
    from slipslide.pipeline import compensate_log

    t, a, b = _spiky_log()
    a[1300:1320:2] -= 1  # a pulse back every other row: dither, rows 1303...
    keep = (t < 15.0) | (t >= 17.0)  # a gap of 2 s after row 1500: split there
    log, axles = tmp_path / "log.csv", tmp_path / "axles.toml"
    log.write_text(
        "time_s,a,b,c\n"
        + "\n".join(f"{float(t[i])!r},{a[i]},{b[i]},7" for i in np.flatnonzero(keep))
        + "\n"
    )
    axles.write_text(
        'sample_rate_hz = 100.0\n[vehicle]\nclass = "tram"\n'
        "[axles.a]\ncircumference_m = 3.0\npowered = false\n"
        "[axles.b]\ncircumference_m = 3.0\n[axles.c]\ncircumference_m = 3.0\n"
    )
    whole = compensate_log(log, axles).warnings
    # by chunks without the dead axle (with it the chunked path hands the log to the
    # whole-log one: docs/fusion.md Step 3 rule 0)
    live = tmp_path / "live.toml"
    live.write_text(axles.read_text().replace("[axles.c]\ncircumference_m = 3.0\n", ""))
    chunked = compensate_chunked(log, live, tmp_path / "out.csv", chunk_rows=300).warnings
    assert whole[1:] == chunked
    assert whole[0].startswith(f"{log}: axle 'c' never moves"), whole
    firsts = [int(re.search(r"\brows? (\d+)", w).group(1)) for w in whole[1:]]  # type: ignore[union-attr]
    assert firsts == [51, 1201, 1303, 1500], whole
    code = main(["compensate", str(log), "--axles", str(axles), "-o", str(tmp_path / "o.csv")])
    err = " ".join(capsys.readouterr().err.split())
    assert code == 0, err
    said = [err.index(" ".join(w.split())) for w in whole]
    assert said == sorted(said), err


def test_resets_that_are_a_narrower_counters_wraps_get_a_hint(tmp_path):
    """A new user's logger wraps at 15 bits while the axles file says 16: seven "counter
    reset" warnings and no hint. Now one line per axle asks whether counter_bits is 15,
    the same by chunks; one reset alone gets no such line."""
    from slipslide.chunked import compensate_chunked
    from slipslide.pipeline import compensate_log

    rate = 100.0
    n = 12000
    t = np.arange(n) / rate
    count = np.floor(t * 600.0)  # 30 m/s with 5 cm pulses
    a = count.astype(np.int64) % 32768  # wraps at 15 bits: at 54.6 s and 109.2 s
    log, axles = tmp_path / "log.csv", tmp_path / "axles.toml"
    write_csv(log, {"time_s": t, "a": a, "b": a})
    axles.write_text(
        "sample_rate_hz = 100.0\n[axles.a]\ncircumference_m = 3.0\npowered = false\n"
        "counter_bits = 16\n[axles.b]\ncircumference_m = 3.0\ncounter_bits = 16\n"
    )
    whole = [w for w in compensate_log(log, axles).warnings if "counter_bits 15" in w]
    parts = compensate_chunked(log, axles, tmp_path / "o.csv", chunk_rows=1000).warnings
    assert whole == [w for w in parts if "counter_bits 15" in w]
    assert len(whole) == 2 and "axle 'a' resets" in whole[0] and "not 16?" in whole[0]
    one = tmp_path / "one.csv"
    keep = t < 80.0  # one wrap only
    write_csv(one, {"time_s": t[keep], "a": a[keep], "b": a[keep]})
    assert not [w for w in compensate_log(one, axles).warnings if "counter_bits" in w]
