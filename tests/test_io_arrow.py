"""numpy <-> pyarrow without pyarrow's pandas shim (slipslide.io.arrow)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pyarrow as pa
import pytest

from slipslide.io.arrow import from_numpy, to_numpy


@pytest.mark.parametrize("dtype", [np.int8, np.int64, np.uint64, np.float32, np.float64])
def test_round_trip_shares_the_values(dtype):
    x = np.arange(10, dtype=dtype)
    a = from_numpy(x)
    assert a.type == pa.from_numpy_dtype(np.dtype(dtype)) and a.null_count == 0
    np.testing.assert_array_equal(to_numpy(a), x)
    # a slice (an offset into the buffer) and a chunked array of two pieces
    np.testing.assert_array_equal(to_numpy(a.slice(3, 4)), x[3:7])
    chunked = pa.chunked_array([a.slice(0, 4), a.slice(4)])
    np.testing.assert_array_equal(to_numpy(chunked), x)
    assert to_numpy(a.slice(0, 0)).size == 0


def test_what_is_not_plain_numbers_falls_back_to_pyarrow():
    with_null = pa.array([1.0, None, 3.0])
    got = to_numpy(with_null)
    assert np.isnan(got[1]) and got[2] == 3.0
    assert to_numpy(pa.array([True, False])).tolist() == [True, False]
    assert from_numpy(np.array([True, False])).type == pa.bool_()
    strided = np.arange(10.0)[::2]
    np.testing.assert_array_equal(to_numpy(from_numpy(strided)), strided)


def test_a_compensate_run_does_not_import_pandas(tmp_path):
    # pyarrow's own conversions import pandas when installed: 0.3-1 s of start-up
    log = tmp_path / "log.csv"
    t = np.arange(300) / 100.0
    counts = np.floor(np.cumsum(np.full(300, 10.0)) / 100.0 / 0.05).astype(int)
    log.write_text("time_s,a\n" + "".join(f"{a:.2f},{b}\n" for a, b in zip(t, counts, strict=True)))
    axles = tmp_path / "axles.toml"
    axles.write_text("sample_rate_hz = 100.0\n[axles.a]\ncircumference_m = 3.0\n")
    script = textwrap.dedent(
        f"""
        import sys
        from slipslide.cli import main
        code = main(["compensate", r"{log}", "--axles", r"{axles}",
                     "-o", r"{tmp_path / "out.parquet"}"])
        assert code == 0, code
        print("pandas" in sys.modules)
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False"
