"""Checked writing: MiniSEED round-trips at 1 MHz, refusals where a format would corrupt data."""

from __future__ import annotations

import numpy as np
import pytest
from obspy import Stream, Trace, UTCDateTime

import aekit
from aekit.errors import OutputError, ParameterError
from aekit.io import is_roundtrip_safe, write

T0_NS = 1_765_000_000 * 10**9


def _stream(fs: float, *, n: int = 200_000, nch: int = 2, start_ns: int = T0_NS) -> Stream:
    rng = np.random.default_rng(1)
    out = []
    for ch in range(1, nch + 1):
        tr = Trace(data=rng.standard_normal(n) * 1e-4)  # float64 volts, as aekit.read gives
        tr.stats.sampling_rate = fs
        tr.stats.starttime = UTCDateTime(ns=start_ns)
        tr.stats.station, tr.stats.channel = "AE", f"{ch:03d}"
        out.append(tr)
    return Stream(out)


def test_mseed_round_trip_at_1_mhz(tmp_path):
    st = _stream(1e6)
    path = write(st, tmp_path / "ok.mseed", "MSEED")
    back = aekit.read(path)
    for a, b in zip(st, back, strict=True):
        np.testing.assert_array_equal(a.data, b.data)
        assert b.stats.sampling_rate == 1e6
        assert b.stats.aekit.start_ns == a.stats.starttime.ns
        assert b.stats.aekit.channel == int(a.stats.channel)


@pytest.mark.parametrize("fs", [5e6, 10e6])
def test_mseed_refused_above_1_mhz(tmp_path, fs):
    target = tmp_path / "bad.mseed"
    with pytest.raises(OutputError, match=r"MSEED would corrupt the data .* split"):
        write(_stream(fs), target, "MSEED")
    assert not target.exists() and list(tmp_path.iterdir()) == []  # no temporary left


def test_start_time_off_the_microsecond_grid_is_refused(tmp_path):
    st = _stream(1e6, n=5000, start_ns=T0_NS + 123)
    with pytest.raises(OutputError, match="start time"):
        write(st, tmp_path / "x.mseed", "MSEED")


def test_sac_refused_for_float64_and_multi_trace(tmp_path):
    with pytest.raises(OutputError, match="samples changed"):
        write(_stream(1e6, n=5000, nch=1), tmp_path / "x.sac", "SAC")
    with pytest.raises(OutputError, match="one trace per file"):
        write(_stream(1e6, n=5000), tmp_path / "y.sac", "SAC")


def test_refused_formats_and_empty():
    with pytest.raises(ParameterError, match="PICKLE"):
        write(_stream(1e3, n=10), "x.pkl", "PICKLE")
    with pytest.raises(ParameterError, match="TRADB"):
        write(_stream(1e3, n=10), "x.tradb", "TRADB")
    with pytest.raises(ParameterError, match="no trace"):
        write(Stream(), "x.mseed", "MSEED")


def test_is_roundtrip_safe_table():
    assert is_roundtrip_safe("MSEED", 1e6) and is_roundtrip_safe("mseed", 1e5)
    assert not is_roundtrip_safe("MSEED", 2e6)
    assert not is_roundtrip_safe("MSEED", 5e6)
    assert not is_roundtrip_safe("MSEED", 10e6)
    assert not is_roundtrip_safe("SAC", 1e6)  # float32 samples
    assert not is_roundtrip_safe("PICKLE", 1e3)
    with pytest.raises(ParameterError):
        is_roundtrip_safe("MSEED", 0)
