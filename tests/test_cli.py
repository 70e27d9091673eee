"""The command line: results equal the API; every bad input exits 2 with one line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from slipslide import Axle, Settings, compensate_axle
from slipslide.cli import main
from synthetic import counts_from_distance, profile, with_ramp, write_csv

AXLES_TOML = """sample_rate_hz = 100.0
[axles.a1]
circumference_m = 2.9714
powered = true
[axles.a3]
circumference_m = 3.0188
"""


def _log(path: Path, n: int = 3000, seed: int = 3, slips: int = 1) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    speed, wheel = profile(rng, n, slips=slips)
    speed, wheel, _ = with_ramp(speed, wheel)
    d1 = np.concatenate([[0.0], np.cumsum(wheel[:-1]) * 0.01])
    d3 = np.concatenate([[0.0], np.cumsum(speed[:-1]) * 0.01])
    cols = {
        "time_s": np.round(np.arange(d1.size) * 0.01, 2),
        "a1": counts_from_distance(d1, Axle(circumference_m=2.9714), start=65000),
        "a3": counts_from_distance(d3, Axle(circumference_m=3.0188), start=12),
    }
    write_csv(path, cols)
    return cols


@pytest.fixture
def case(tmp_path: Path) -> dict[str, Path]:
    log = tmp_path / "log.csv"
    axles = tmp_path / "axles.toml"
    axles.write_text(AXLES_TOML)
    _log(log)
    return {"log": log, "axles": axles, "dir": tmp_path}


def run(capsys, *args: str) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_compensate_writes_the_documented_columns_and_equals_the_api(case, capsys):
    out = case["dir"] / "out.csv"
    events = case["dir"] / "events.csv"
    code, stdout, err = run(
        capsys,
        "compensate",
        case["log"],
        "--axles",
        case["axles"],
        "-o",
        out,
        "--events",
        events,
        "--method",
        "paper",
    )
    assert code == 0, err
    import pyarrow.csv as pacsv

    table = pacsv.read_csv(out)
    expected = ["time_s"] + [
        f"{a}_{c}"
        for a in ("a1", "a3")
        for c in (
            "distance_m",
            "distance_raw_m",
            "speed_mps",
            "speed_raw_mps",
            "accel_mps2",
            "slip",
        )
    ]
    assert table.column_names == expected
    raw = pacsv.read_csv(case["log"])
    api = compensate_axle(
        raw.column("a1").to_numpy(), Axle(circumference_m=2.9714), 100.0, Settings()
    )
    np.testing.assert_array_equal(table.column("a1_distance_m").to_numpy(), api.distance_m)
    np.testing.assert_array_equal(table.column("a1_speed_mps").to_numpy(), api.speed_mps)
    ev = pacsv.read_csv(events)
    assert ev.column_names == [
        "axle",
        "start_s",
        "end_s",
        "duration_s",
        "accepted",
        "correction_m",
        "reason",
        "reference_axle",
    ]
    assert "a1" in stdout and "wrote" in stdout


def test_parquet_output_and_input(case, capsys):
    out = case["dir"] / "out.parquet"
    assert run(capsys, "compensate", case["log"], "--axles", case["axles"], "-o", out)[0] == 0
    t = pq.read_table(out)
    assert t.num_rows == len(_rows(case)) - 1
    import pyarrow.csv as pacsv

    pq.write_table(pacsv.read_csv(case["log"]), case["dir"] / "log.parquet")
    out2 = case["dir"] / "out2.csv"
    code, _, err = run(
        capsys, "compensate", case["dir"] / "log.parquet", "--axles", case["axles"], "-o", out2
    )
    assert code == 0, err
    a = pacsv.read_csv(out2).column("a3_distance_m").to_numpy()
    np.testing.assert_array_equal(a, t.column("a3_distance_m").to_numpy())


def test_json_summary(case, capsys):
    code, stdout, _ = run(
        capsys,
        "compensate",
        case["log"],
        "--axles",
        case["axles"],
        "-o",
        case["dir"] / "o.csv",
        "--json",
    )
    assert code == 0
    data = json.loads(stdout)
    assert set(data["axles"]) == {"a1", "a3"}
    # the default is the fusion: it leaves an anomalous axle out and accepts no interval
    assert data["axles"]["a1"]["method"] == "fusion"
    assert "accepted" not in data["axles"]["a1"] and "used_share" in data["axles"]["a1"]
    assert data["train"]["train_distance_lo_m"] <= data["train"]["train_distance_m"]
    assert data["train"]["train_distance_m"] <= data["train"]["train_distance_hi_m"]


def test_a_settings_file_chooses_the_fusion_and_its_settings(case, capsys):
    settings = case["dir"] / "s.toml"
    settings.write_text('method = "fusion"\n[fusion]\nspeed_gate_mps = 0.12\n')
    args = ["compensate", case["log"], "--axles", case["axles"], "--settings", settings]
    code, stdout, _ = run(capsys, *args, "-o", case["dir"] / "f.csv", "--json")
    assert code == 0 and json.loads(stdout)["train"] is not None
    settings.write_text('method = "fusion"\n[fusion]\nspeed_gate_mps = -1\n')
    out = case["dir"] / "g.csv"
    code, _, err = run(capsys, *args, "-o", out)
    assert code == 2 and not out.exists()
    assert "s.toml" in err and "fusion.speed_gate_mps" in err and len(err.strip().splitlines()) == 1
    settings.write_text('[settings]\nmethod = "paper"\n')
    code, stdout, _ = run(capsys, *args, "-o", case["dir"] / "p.csv", "--json")
    assert code == 0 and json.loads(stdout).get("train") is None


def test_truncation_method_is_selectable(case, capsys):
    code, stdout, _ = run(
        capsys,
        "compensate",
        case["log"],
        "--axles",
        case["axles"],
        "-o",
        case["dir"] / "o.csv",
        "--json",
        "--method",
        "truncation",
    )
    assert code == 0
    assert json.loads(stdout)["axles"]["a1"]["method"] == "truncation"


def _rows(case) -> list[str]:
    return case["log"].read_text().splitlines()


def _bad(
    case,
    capsys,
    *,
    log: str | bytes | None = None,
    axles: str | None = None,
    extra: tuple[str, ...] = (),
) -> str:
    if log is not None:
        if isinstance(log, bytes):
            case["log"].write_bytes(log)
        else:
            case["log"].write_text(log)
    if axles is not None:
        case["axles"].write_text(axles)
    out = case["dir"] / "out.csv"
    out.write_text("precious")
    code, _, err = run(
        capsys, "compensate", case["log"], "--axles", case["axles"], "-o", out, *extra
    )
    assert code == 2
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("slipslide: error")]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert out.read_text() == "precious"  # nothing lost
    return lines[0]


def test_bad_logs(case, capsys):
    rows = _rows(case)
    header, body = rows[0], rows[1:]
    cases = {
        "empty file": "",
        "no data rows": header + "\n",
        "no 'time_s' column": "\n".join(["t," + header.split(",", 1)[1], *body]) + "\n",
        "no column for axle 'a3'": "\n".join(
            [",".join(header.split(",")[:2]), *[",".join(r.split(",")[:2]) for r in body]]
        ),
        "is not a whole number": "\n".join([header, *body[:5], "0.05,abc,1", *body[6:]]),
        "empty cell": "\n".join([header, *body[:5], "0.05,,7", *body[6:]]),
        "time goes backwards": "\n".join([header, *body[:5], body[3], *body[6:]]),
        "negative counter value": "\n".join([header, *body[:5], "0.05,-4,7", *body[6:]]),
        "above the counter's range": "\n".join([header, *body[:5], "0.05,70000,7", *body[6:]]),
        "fields where the header has 3": "\n".join([header, *body[:5], body[5] + ",9", *body[6:]]),
        "repeats with different counter values": "\n".join(
            [header, *body[:6], body[5].rsplit(",", 1)[0] + ",999", *body[6:]]
        ),
    }
    for needle, text in cases.items():
        msg = _bad(case, capsys, log=text)
        assert needle in msg, (needle, msg)
        assert str(case["log"]) in msg
    missing_fields = "\n".join([header, *body[:5], body[5].rsplit(",", 1)[0], *body[6:]])
    assert "row 6" in _bad(case, capsys, log=missing_fields)
    assert "not a CSV text file" in _bad(case, capsys, log=b"\x89PNG\r\n\x1a\n\x00\x00garbage")


def test_row_and_field_are_named(case, capsys):
    rows = _rows(case)
    text = "\n".join([rows[0], *rows[1:11], rows[11].split(",")[0] + ",x1,5", *rows[12:]])
    msg = _bad(case, capsys, log=text)
    assert "row 11" in msg and "field 'a1'" in msg


def test_counter_jump_splits_the_log(case, capsys):
    rows = _rows(case)
    body = rows[1:]
    jumped = []
    for j, r in enumerate(body):
        t, a1, a3 = r.split(",")
        if j >= 2000:
            a1 = str((int(a1) + 30000) % 65536)
        jumped.append(",".join([t, a1, a3]))
    case["log"].write_text("\n".join([rows[0], *jumped]) + "\n")
    out = case["dir"] / "out.csv"
    code, _, err = run(capsys, "compensate", case["log"], "--axles", case["axles"], "-o", out)
    assert code == 0, err
    assert "reset or jump at row 2001" in err and "'a1'" in err and "split" in err


def test_gap_spike_and_duplicate_are_repaired_with_warnings(case, capsys):
    rows = _rows(case)
    header, body = rows[0], rows[1:]
    t, _a1, a3 = body[1500].split(",")
    spiked = ",".join([t, "31337", a3])
    text = "\n".join(
        [header, *body[:1000], body[999], *body[1000:1200], *body[1205:1500], spiked, *body[1501:]]
    )
    case["log"].write_text(text + "\n")
    out = case["dir"] / "out.csv"
    code, _, err = run(capsys, "compensate", case["log"], "--axles", case["axles"], "-o", out)
    assert code == 0, err
    assert "dropped 1 duplicated row" in err
    assert "gap" in err and "5 missing sample" in err
    assert "spike" in err and "a1" in err
    import pyarrow.csv as pacsv

    repaired = pacsv.read_csv(out)
    _log(case["dir"] / "clean.csv")
    code, _, _ = run(
        capsys,
        "compensate",
        case["dir"] / "clean.csv",
        "--axles",
        case["axles"],
        "-o",
        case["dir"] / "clean_out.csv",
    )
    clean = pacsv.read_csv(case["dir"] / "clean_out.csv")
    assert repaired.num_rows == clean.num_rows
    # the distance stays right after the repairs
    d_rep = repaired.column("a3_distance_raw_m").to_numpy()
    d_cln = clean.column("a3_distance_raw_m").to_numpy()
    assert abs(d_rep[-1] - d_cln[-1]) < 0.05


def test_long_gap_splits_the_log(case, capsys):
    rows = _rows(case)
    case["log"].write_text("\n".join([rows[0], *rows[1:1000], *rows[1300:]]) + "\n")
    out = case["dir"] / "out.csv"
    code, _, err = run(capsys, "compensate", case["log"], "--axles", case["axles"], "-o", out)
    assert code == 0, err
    assert "gap of 3" in err and "max_gap_s" in err and "rows 999 and 1000" in err


@pytest.mark.parametrize(
    ("axles", "needle"),
    [
        (
            "[axles.a1]\ncircumference_m = 0.0\n[axles.a3]\ncircumference_m = 3.0\n",
            "axles.a1.circumference_m",
        ),
        ("[axles.a1]\ncircumference_m = -3.0\n[axles.a3]\ncircumference_m = 3.0\n", "must be > 0"),
        (
            "[axles.a1]\ncircumference_m = 3.0\npulses_per_rev = 0\n[axles.a3]\ncircumference_m = 3.0\n",
            "axles.a1.pulses_per_rev",
        ),
        (
            "[axles.a1]\ncircumference_m = 3.0\ncounter_bits = 64\n[axles.a3]\ncircumference_m = 3.0\n",
            "axles.a1.counter_bits",
        ),
        (
            "[axles.a1]\ncircumference_m = 3.0\ncounter_bits = 'x'\n[axles.a3]\ncircumference_m = 3.0\n",
            "counter_bits",
        ),
        (
            "[axles.a1]\ncircumference_m = 3.0\nbraked = 'no'\n[axles.a3]\ncircumference_m = 3.0\n",
            "field 'axles.a1.braked': must be true or false",
        ),
        ("[axles.a1\ncircumference_m = 3.0\n", "malformed TOML"),
        ("sample_rate_hz = 100.0\n", "no axles"),
        ("[axles]\n", "no axles"),
        ("[axles.a1]\npulses_per_rev = 60\n", "axles.a1.circumference_m"),
        ("[axles.a1]\ncircumference_m = 3.0\ncolour = 'red'\n", "axles.a1.colour"),
        (
            "[axles.a1]\ncircumference_m = 3.0\n[axles.a3]\ncircumference_m = 3.0\n[settings]\n"
            "window_s = 0.01\n",
            "window_s",
        ),
        (
            "[axles.a1]\ncircumference_m = 3.0\n[axles.a3]\ncircumference_m = 3.0\n[settings]\n"
            "windw = 300\n",
            "settings.windw",
        ),
    ],
)
def test_bad_axles_files(case, capsys, axles, needle):
    msg = _bad(case, capsys, axles=axles)
    assert needle in msg and str(case["axles"]) in msg


def test_missing_files(case, capsys):
    out = case["dir"] / "o.csv"
    code, _, err = run(
        capsys, "compensate", case["dir"] / "nope.csv", "--axles", case["axles"], "-o", out
    )
    assert code == 2 and "nope.csv: no such file" in err
    code, _, err = run(
        capsys, "compensate", case["log"], "--axles", case["dir"] / "no.toml", "-o", out
    )
    assert code == 2 and "no.toml: no such file" in err
    assert not out.exists()


def test_never_overwrites_its_input(case, capsys):
    before = case["log"].read_text()
    code, _, err = run(
        capsys, "compensate", case["log"], "--axles", case["axles"], "-o", case["log"]
    )
    assert code == 2 and "refusing to overwrite an input" in err
    assert case["log"].read_text() == before


def test_settings_file_overrides(case, capsys):
    settings = case["dir"] / "s.toml"
    settings.write_text("[settings]\nwindow_s = 3.0\nonset = 'search-back'\n")
    code, _, err = run(
        capsys,
        "compensate",
        case["log"],
        "--axles",
        case["axles"],
        "-o",
        case["dir"] / "o.csv",
        "--settings",
        settings,
    )
    assert code == 0, err
    settings.write_text("onset = 'sideways'\n")
    msg = _bad(case, capsys, extra=("--settings", str(settings)))
    assert "onset" in msg and "'sideways'" in msg


def test_preset_flag_and_key_equal_the_api(case, capsys):
    import pyarrow.csv as pacsv

    cols = _log(case["log"], n=6000, seed=1)
    expected = compensate_axle(
        cols["a1"], Axle(circumference_m=2.9714), 100.0, Settings.preset("recommended")
    )
    default = compensate_axle(cols["a1"], Axle(circumference_m=2.9714), 100.0)
    assert expected.distance_m[-1] != default.distance_m[-1]  # the preset changes the result
    out = case["dir"] / "p.csv"
    base = ("compensate", case["log"], "--axles", case["axles"], "-o", out)
    code, _, err = run(capsys, *base, "--preset", "recommended")
    assert code == 0, err
    got = pacsv.read_csv(out).column("a1_distance_m").to_numpy()
    np.testing.assert_array_equal(got, expected.distance_m)
    # the same as a settings key; explicit keys override the preset's
    settings = case["dir"] / "s.toml"
    settings.write_text("[settings]\npreset = 'recommended'\n")
    assert run(capsys, *base, "--settings", settings)[0] == 0
    np.testing.assert_array_equal(pacsv.read_csv(out).column("a1_distance_m").to_numpy(), got)
    settings.write_text("[settings]\npreset = 'recommended'\ninterpolation = 'linear'\n")
    assert run(capsys, *base, "--settings", settings)[0] == 0
    linear = compensate_axle(
        cols["a1"], Axle(circumference_m=2.9714), 100.0, Settings(onset="search-back")
    )
    assert linear.distance_m[-1] != expected.distance_m[-1]
    np.testing.assert_array_equal(
        pacsv.read_csv(out).column("a1_distance_m").to_numpy(), linear.distance_m
    )
    settings.write_text("[settings]\npreset = 'best'\n")
    msg = _bad(case, capsys, extra=("--settings", str(settings)))
    assert "settings.preset" in msg and "'recommended'" in msg


def test_python_m_and_help_start_fast():
    # fast because --help and argument errors import none of the heavy libraries
    probe = (
        "import sys\n"
        "from slipslide.cli import main\n"
        "for argv in (['--help'], ['compensate']):\n"
        "    try:\n"
        "        main(argv)\n"
        "    except SystemExit:\n"
        "        pass\n"
        "heavy = [m for m in ('numba', 'pyarrow', 'matplotlib', 'scipy') if m in sys.modules]\n"
        "print('HEAVY', heavy, file=sys.stderr)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=False
    )
    assert "HEAVY []" in done.stderr, done.stderr
    assert "compensate" in done.stdout and "Traceback" not in done.stderr
    done = subprocess.run(
        [sys.executable, "-m", "slipslide", "compensate"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr


def test_there_is_no_tune_command(capsys):
    # removed (issue 12): its advice lowered the recommended preset's share (README, Settings)
    with pytest.raises(SystemExit) as exc:
        main(["tune", "log.csv", "--axles", "axles.toml"])
    assert exc.value.code == 2
    assert "invalid choice: 'tune'" in capsys.readouterr().err
    assert "tune" not in _commands()


def _commands() -> list[str]:
    from slipslide.cli import _parser

    sub = next(a for a in _parser()._actions if a.dest == "command")
    return list(sub.choices)


def test_a_hint_when_the_papers_reading_accepts_nothing(case, capsys):
    _log(case["log"], n=6000, seed=1)
    settings = case["dir"] / "s.toml"
    settings.write_text("endpoint_tolerance_mps2 = 1e-9\n")  # refuse every interval
    base = ("compensate", case["log"], "--axles", case["axles"], "-o", case["dir"] / "o.csv")
    code, _, err = run(capsys, *base, "--settings", settings, "--method", "paper")
    assert code == 0
    assert "none of" in err and "--preset recommended" in err
    code, _, err = run(capsys, *base, "--settings", settings, "--preset", "recommended")
    assert code == 0 and "none of" not in err


def test_a_settings_file_may_mix_top_level_keys_and_a_settings_table(case, capsys):
    settings = case["dir"] / "mixed.toml"
    settings.write_text('method = "paper"\n[settings]\nonset = "search-back"\n')
    args = ["compensate", case["log"], "--axles", case["axles"], "--settings", settings]
    code, stdout, _ = run(capsys, *args, "-o", case["dir"] / "m.csv", "--json")
    assert code == 0 and json.loads(stdout).get("train") is None  # the paper's method
    settings.write_text('onset = "crossing"\n[settings]\nonset = "search-back"\n')
    code, _, err = run(capsys, *args, "-o", case["dir"] / "n.csv")
    assert code == 2 and "field 'onset': given both at the top level and in [settings]" in err


def test_an_unknown_method_names_every_method_including_the_fusion(case, capsys):
    settings = case["dir"] / "bad.toml"
    settings.write_text('method = "kalman"\n')
    args = ["compensate", case["log"], "--axles", case["axles"], "--settings", settings]
    code, _, err = run(capsys, *args, "-o", case["dir"] / "k.csv")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "'fusion', 'paper', 'truncation', 'raw', got 'kalman'" in err


@pytest.mark.parametrize("chunk_rows", ["0", "400"])
def test_the_summary_raw_distance_is_the_counted_distance(tmp_path, capsys, chunk_rows):
    # found by a new user: on a 20 Hz log the summary's "raw m" was the observer's
    # integral, 0.17 m ahead of pulses x pulse distance even after standing 35 s
    rate = 20.0
    t = np.round(np.arange(int(150 * rate)) / rate, 6)
    # from rest to 15 m/s, braking to a stop at 100 s, standing 50 s
    v = np.interp(t, [0.0, 30.0, 80.0, 100.0], [0.0, 15.0, 15.0, 0.0])
    distance = np.concatenate([[0.0], np.cumsum(v[:-1]) / rate])
    axles = {"a1": Axle(circumference_m=2.9714), "a3": Axle(circumference_m=3.0188)}
    cols = {
        "time_s": t,
        "a1": counts_from_distance(distance, axles["a1"], start=65000),
        "a3": counts_from_distance(distance, axles["a3"], start=12),
    }
    write_csv(tmp_path / "log.csv", cols)
    toml = AXLES_TOML.replace("sample_rate_hz = 100.0", "sample_rate_hz = 20.0")
    (tmp_path / "axles.toml").write_text(toml)
    code, stdout, err = run(
        capsys, "compensate", tmp_path / "log.csv", "--axles", tmp_path / "axles.toml",
        "-o", tmp_path / "o.csv", "--json", "--chunk-rows", chunk_rows,
    )  # fmt: skip
    assert code == 0, err
    summary = json.loads(stdout)["axles"]
    for name, axle in axles.items():
        pulses = int((cols[name][-1] - cols[name][0]) % axle.counter_modulus)
        counted = pulses * axle.pulse_distance_m
        s = summary[name]
        assert abs(s["distance_raw_m"] - counted) < 1e-9, (name, s["distance_raw_m"], counted)
        assert abs(s["distance_raw_m"] + s["correction_m"] - s["distance_m"]) < 1e-9


@pytest.mark.parametrize("method", ["fusion", "paper"])
@pytest.mark.parametrize("chunk_rows", ["0", "400"])
def test_a_counter_too_narrow_for_the_rate_is_refused_naming_the_axle(
    tmp_path, capsys, method, chunk_rows
):
    # found by a new user: counter_bits = 6 at 70 pulses a sample silently gave 280 m
    # for a 1510 m run (the counter wrapped more than once between samples)
    rate = 10.0
    t = np.round(np.arange(1100) / rate, 6)
    v = np.interp(t, [0.0, 10.0, 100.0, 110.0], [0.0, 14.0, 14.0, 14.0])
    distance = np.concatenate([[0.0], np.cumsum(v[:-1]) / rate])
    narrow = Axle(circumference_m=3.0188, counter_bits=6)
    cols = {
        "time_s": t,
        "a1": counts_from_distance(distance, Axle(circumference_m=2.9714)),
        "a3": counts_from_distance(distance, narrow),
    }
    write_csv(tmp_path / "log.csv", cols)
    toml = AXLES_TOML.replace("sample_rate_hz = 100.0", "sample_rate_hz = 10.0")
    (tmp_path / "axles.toml").write_text(toml + "counter_bits = 6\n")
    code, stdout, err = run(
        capsys, "compensate", tmp_path / "log.csv", "--axles", tmp_path / "axles.toml",
        "-o", tmp_path / "o.csv", "--method", method, "--chunk-rows", chunk_rows,
    )  # fmt: skip
    assert code == 2, (stdout, err)
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"slipslide: error: {tmp_path / 'log.csv'}, field 'a3': axle 'a3': ")
    assert "6-bit counter (0..63) is too narrow for 10 Hz" in err
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize("chunk_rows", ["0", "400"])
def test_an_axles_file_without_vehicle_limits_is_warned_of_once(case, capsys, chunk_rows):
    # found by a new user: without [vehicle] the tram's limits were assumed in silence,
    # under which a freight train's slips (0.5 m/s^2 beyond its own 0.3) go unflagged
    args = ["compensate", case["log"], "--axles", case["axles"], "--chunk-rows", chunk_rows]
    code, _, err = run(capsys, *args, "-o", case["dir"] / "a.csv")
    assert code == 0, err
    lines = [w for w in err.splitlines() if "[vehicle]" in w]
    assert lines == [
        f"slipslide: warning: {case['axles']}: no [vehicle] table: a tram's limits are assumed"
        " (up to 1.6 m/s^2 accelerating, 3.2 braking), under which a freight train's slips go"
        ' unflagged: say class = "freight", "passenger" or "tram" (or max_accel_mps2,'
        " max_decel_mps2)"
    ], err
    for method in ("paper", "truncation"):
        code, _, err = run(capsys, *args, "-o", case["dir"] / "b.csv", "--method", method)
        assert code == 0, err
        assert ("[vehicle]" in err) == (method == "paper"), (method, err)
    text = case["axles"].read_text()
    case["axles"].write_text(text.replace("[axles.a1]", '[vehicle]\nclass = "freight"\n[axles.a1]'))
    code, _, err = run(capsys, *args, "-o", case["dir"] / "c.csv")
    assert code == 0, err
    assert "[vehicle]" not in err, err


def test_a_fusion_key_outside_its_table_is_pointed_to_the_fusion_table(case, capsys):
    # a new user's finding: the error listed only the paper's keys
    settings = case["dir"] / "s.toml"
    settings.write_text("speed_gate_mps = 0.2\n")
    out = case["dir"] / "o.csv"
    code, _, err = run(capsys, "compensate", case["log"], "--axles", case["axles"],
                       "--settings", settings, "-o", out)  # fmt: skip
    assert code == 2 and err.count("\n") == 1, err
    assert "field 'settings.speed_gate_mps'" in err and "go in a [fusion] table" in err, err
    assert not out.exists()


def test_a_cold_engine_cache_is_announced_on_a_terminal(case, capsys, monkeypatch):
    # the first run after installing compiles the kernels for about a minute, silently
    # but for this note; only on a terminal (or SLIPSLIDE_PROGRESS=1), as the progress bars
    from slipslide.engine import _cache

    note = "compiling the engine's kernels"
    args = ["compensate", case["log"], "--axles", case["axles"], "-o", case["dir"] / "o.csv"]
    monkeypatch.setattr(_cache, "cold", lambda: True)
    monkeypatch.setenv("SLIPSLIDE_PROGRESS", "1")
    code, _, err = run(capsys, *args)
    assert code == 0 and note in err, err
    monkeypatch.delenv("SLIPSLIDE_PROGRESS")
    code, _, err = run(capsys, *args)  # stderr is no terminal here
    assert code == 0 and note not in err, err
    monkeypatch.setenv("SLIPSLIDE_PROGRESS", "1")
    monkeypatch.setattr(_cache, "cold", lambda: False)
    code, _, err = run(capsys, *args)
    assert code == 0 and note not in err, err


def test_the_engine_cache_is_cold_in_an_empty_folder(tmp_path, monkeypatch):
    from numba.core import config

    from slipslide.engine import _cache

    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path))
    assert _cache.cold()
    folder = _cache.cache_dir()
    folder.mkdir(parents=True)
    (folder / "fusion.bridge_gaps-1.py311.nbi").write_bytes(b"")
    assert not _cache.cold()
