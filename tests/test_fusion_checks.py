"""Plausibility checks of a fused result (slipslide.fusion.checks): a wrong pulses_per_rev
or a backward accelerometer is warned about; a dead minute, a slip or a clean log is not."""

from __future__ import annotations

import numpy as np
import pytest
from tests.test_fusion import DRIVEN, FREE, bump, counts, motion, wheel_distance

from slipslide import Axle
from slipslide.fusion import Vehicle, fuse
from slipslide.fusion.checks import accelerometer_sign_warning, disagreement_warning

RATE = 50.0


def _two_free(declared_b: Axle) -> tuple[dict[str, np.ndarray], dict[str, Axle]]:
    _, x = motion(RATE)
    c = {"a": counts(x, FREE), "b": counts(x, FREE, 0.6)}  # both wheels really FREE
    return c, {"a": FREE, "b": declared_b}


def test_a_wrong_pulses_per_rev_is_warned_about() -> None:
    wrong = Axle(circumference_m=FREE.circumference_m, pulses_per_rev=40, powered=False)
    c, axles = _two_free(wrong)  # b counts 60 a turn, declared 40: it reads 1.5x
    res = fuse(c, axles, RATE)
    line = disagreement_warning(res)
    assert line is not None
    assert "'a' x0.800" in line and "'b' x1.200" in line
    assert "pulses_per_rev" in line


@pytest.mark.parametrize("error", [0.0, 0.003, 0.01])
def test_creep_wear_and_a_lathe_error_are_not(error: float) -> None:
    near = Axle(circumference_m=FREE.circumference_m * (1 + error), powered=False)
    c, axles = _two_free(near)
    assert disagreement_warning(fuse(c, axles, RATE)) is None


def test_a_dead_minute_and_a_slip_are_not() -> None:
    v, x = motion(RATE)
    t = np.arange(v.size) / RATE
    dead = counts(x, FREE)
    hold = (t > 40) & (t < 100)
    dead[hold] = dead[np.argmax(hold) - 1]  # the encoder gives nothing for a minute
    dead[t >= 100] -= dead[t >= 100][0] - dead[np.argmax(hold) - 1]
    slipping = counts(wheel_distance(v + bump(t, 20.0, 8.0, 2.0), RATE), DRIVEN)
    c = {"dead": dead, "good": counts(x, FREE, 0.6), "slip": slipping}
    res = fuse(c, {"dead": FREE, "good": FREE, "slip": DRIVEN}, RATE)
    assert abs(res.axle_distance_raw_m["dead"][-1] - x[-1]) > 100.0  # it did lose that
    assert disagreement_warning(res) is None


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_backward_accelerometer_is_warned_about(sign: float) -> None:
    v, x = motion(RATE)
    rng = np.random.default_rng(3)
    accel = np.gradient(v, 1.0 / RATE) + 0.02 + rng.normal(0.0, 0.05, v.size)
    c = {"a": counts(x, FREE), "b": counts(x, DRIVEN, 0.5)}
    axles = {"a": FREE, "b": DRIVEN}
    f = sign * accel  # as read with the wrong sign in the axles file
    res = fuse(c, axles, RATE, accel=f, vehicle=Vehicle.of_class("passenger"))
    line = accelerometer_sign_warning(res, f)
    if sign > 0:
        assert line is None
    else:
        assert line is not None and "sign" in line


def _log(tmp_path, ppr_b: int, extra: str = "") -> tuple[str, str]:  # type: ignore[no-untyped-def]
    _, x = motion(RATE)
    n = counts(x, FREE)
    log = tmp_path / "log.csv"
    t = np.arange(n.size) / RATE
    rows = ["time_s,a,b"] + [f"{t[k]:.2f},{n[k] % 65536},{n[k] % 65536}" for k in range(n.size)]
    log.write_text("\n".join(rows) + "\n")
    axles = tmp_path / "axles.toml"
    axles.write_text(
        f"sample_rate_hz = {RATE}\n"
        "[axles.a]\ncircumference_m = 3.0188\npulses_per_rev = 60\npowered = false\n"
        f"[axles.b]\ncircumference_m = 3.0188\npulses_per_rev = {ppr_b}\npowered = false\n" + extra
    )
    return str(log), str(axles)


@pytest.mark.parametrize("method", [None, "paper"])
def test_paper_settings_under_the_fusion_are_said_to_be_ignored(tmp_path, method) -> None:  # type: ignore[no-untyped-def]
    from slipslide.pipeline import compensate_log

    log, axles = _log(tmp_path, 60, '[settings]\nonset = "search-back"\nmax_gap_s = 2.0\n')
    said = [w for w in compensate_log(log, axles, method=method).warnings if "ignores" in w]
    if method is None:
        assert len(said) == 1 and "onset sets the paper's" in said[0]
        assert "max_gap_s" not in said[0]  # the fusion's run reads that one
    else:
        assert said == []


def test_the_command_prints_the_warning(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from slipslide.cli import main

    log, axles = _log(tmp_path, 90)
    assert main(["compensate", log, "--axles", axles, "-o", str(tmp_path / "o.csv")]) == 0
    err = capsys.readouterr().err
    assert "pulses_per_rev" in err and "x1.2" in err


def test_raw_counter_values_are_refused_by_fuse() -> None:
    from slipslide.errors import InputError

    _, x = motion(RATE)
    n = counts(x, FREE)
    with pytest.raises(InputError, match="unwrapped counts") as info:
        fuse({"a": n % 4096, "b": n}, {"a": FREE, "b": FREE}, RATE)  # a 12-bit counter
    assert info.value.field == "a"
    k = int(np.flatnonzero(np.diff(n % 4096) < 0)[0]) + 1  # the first sample it goes down
    assert f"at sample {k} (" in info.value.message


@pytest.mark.parametrize("dtype", [np.int64, np.int32, np.float64])
def test_the_counted_distances_are_numpys(dtype: type) -> None:
    """fuse's measured distances ``(c - c[0]) * q`` (compiled for int64 counts) are the
    numpy expression's bits, and a count that goes down is found at its first sample."""
    from slipslide.fusion.estimator import _count_to_distance

    rng = np.random.default_rng(5)
    c = (np.cumsum(rng.integers(0, 40, 5000)) + 3_000_000_017).astype(dtype)
    q = FREE.pulse_distance_m
    want = np.empty(c.size)
    np.subtract(c, c[0], out=want)
    want *= q
    got = np.empty(c.size)
    assert _count_to_distance(c, q, got) == -1
    assert np.array_equal(got.view(np.int64), want.view(np.int64))
    c[1234] = c[1233] - 1
    assert _count_to_distance(c, q, got) == 1234


@pytest.mark.parametrize("rows", [97, 1000, 2999])
def test_the_checks_by_chunks_give_the_whole_arrays_lines(rows: int) -> None:
    """slipslide.fusion.checks.*_by_chunks read in chunks of any size: the same lines (the
    span edges found chunk by chunk; the correlation merged, equal to rounding)."""
    from slipslide.fusion.checks import _Moments, plausibility_by_chunks, plausibility_warnings

    v, x = motion(RATE)
    rng = np.random.default_rng(3)
    f = -(np.gradient(v, 1.0 / RATE) + 0.02 + rng.normal(0.0, 0.05, v.size))
    wrong = Axle(circumference_m=FREE.circumference_m, pulses_per_rev=40, powered=False)
    c = {"a": counts(x, FREE), "b": counts(x, FREE, 0.6), "c": counts(x, DRIVEN, 0.5)}
    res = fuse(c, {"a": FREE, "b": wrong, "c": DRIVEN}, RATE, accel=f)
    whole = plausibility_warnings(res, f)
    assert len(whole) == 2
    raw = np.array([res.axle_distance_raw_m[n] for n in c])
    got = plausibility_by_chunks(
        list(c), lambda a, b: raw[:, a:b], lambda a, b: f[a:b], f.size, RATE,
        float(res.distance_m[-1]), rows,
    )  # fmt: skip
    assert got == whole
    one, merged = _Moments(), _Moments()
    one.add(f, x)
    for a in range(0, f.size, rows):
        merged.add(f[a : a + rows], x[a : a + rows])
    np.testing.assert_allclose(merged.m2, one.m2, rtol=1e-12)
    assert merged.co == pytest.approx(one.co, rel=1e-12)


def test_the_whole_results_checks_read_the_chunked_paths_default_chunks() -> None:
    from slipslide.fusion.checks import CHECK_ROWS
    from slipslide.io.memory import DEFAULT_CHUNK_ROWS

    assert CHECK_ROWS == DEFAULT_CHUNK_ROWS


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 8])
def test_the_compiled_column_medians_are_numpys_bit_for_bit(n: int) -> None:
    from slipslide.engine.columns import column_medians

    rng = np.random.default_rng(n)
    x = np.round(rng.normal(size=(n, 4000)) * 3) / 3  # ties
    x[:, :500] = rng.choice([0.0, -0.0, 1.0], size=(n, 500))  # signed zeros
    x[rng.integers(0, n, 40), rng.integers(500, 4000, 40)] = np.nan
    want, got = np.median(x, axis=0), column_medians(x)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    ok = ~np.isnan(want)
    assert np.array_equal(got[ok].view(np.int64), want[ok].view(np.int64))
