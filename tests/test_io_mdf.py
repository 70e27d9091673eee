"""MDF4 logs (.mf4), written by asammdf itself, read like a CSV log."""

from __future__ import annotations

import numpy as np
import pytest

from slipslide import Axle
from slipslide.errors import InputError
from slipslide.io.logs import read_log

asammdf = pytest.importorskip("asammdf")

AXLES = {"a1": Axle(circumference_m=3.0), "a2": Axle(circumference_m=3.0)}


def _write(path, channels: dict[str, np.ndarray], t: np.ndarray, other_t=None) -> None:
    mdf = asammdf.MDF(version="4.10")
    signals = [asammdf.Signal(v, t, name=n) for n, v in channels.items()]
    mdf.append(signals)
    if other_t is not None:
        mdf.append([asammdf.Signal(np.arange(other_t.size, dtype=np.uint16), other_t, name="late")])
    mdf.save(path, overwrite=True)
    mdf.close()


def test_a_real_mdf4_file_reads_like_the_csv(tmp_path):
    n = 1000
    t = np.arange(n) / 100.0
    c1 = ((np.arange(n) * 3) % 65536).astype(np.uint16)
    c2 = (np.arange(n) // 2).astype(np.uint32)
    path = tmp_path / "run.mf4"
    _write(path, {"AX1_CNT": c1, "a2": c2, "speed": np.ones(n)}, t)
    log = read_log(path, AXLES, columns={"a1": "AX1_CNT"}, sample_rate_hz=100.0)
    np.testing.assert_allclose(log.time_s, t)
    np.testing.assert_array_equal(log.counters["a1"], c1)
    np.testing.assert_array_equal(log.counters["a2"], c2)
    with pytest.raises(
        InputError, match=r"field 'a1': no channel for this axle \(channels: .*AX1_CNT"
    ):
        read_log(path, AXLES)


def test_channels_on_other_time_bases_are_refused(tmp_path):
    t = np.arange(100) / 100.0
    path = tmp_path / "run.mf4"
    _write(path, {"a1": np.arange(100, dtype=np.uint16)}, t, other_t=t + 0.005)
    with pytest.raises(InputError, match="other times than channel 'a1'"):
        read_log(path, {"a1": AXLES["a1"], "a2": AXLES["a2"]}, columns={"a2": "late"})


def test_not_an_mdf_file(tmp_path):
    path = tmp_path / "run.mf4"
    path.write_bytes(b"time_s,a1\n0,1\n")
    with pytest.raises(InputError, match="not a readable MDF file"):
        read_log(path, AXLES)


def test_a_missing_asammdf_is_said(tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_asammdf(name, *args, **kwargs):
        if name == "asammdf":
            raise ImportError(name)
        return real(name, *args, **kwargs)

    path = tmp_path / "run.mf4"
    _write(path, {"a1": np.arange(10, dtype=np.uint16)}, np.arange(10) / 100.0)
    monkeypatch.setattr(builtins, "__import__", no_asammdf)
    with pytest.raises(InputError, match=r'pip install "slipslide\[mdf\]"'):
        read_log(path, {"a1": AXLES["a1"]})
