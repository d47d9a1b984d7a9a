"""aekit.read over ObsPy formats: stats.aekit, channels, layouts, directories and clear errors."""

from __future__ import annotations

import pickle
import shutil
import warnings
from pathlib import Path

import numpy as np
import obspy
import pytest
from obspy import Stream, Trace, UTCDateTime

import aekit
from aekit.errors import InputError, ParameterError
from aekit.io.read import ReadWarning, detect_format

DATA = Path(__file__).parent / "data" / "vallen"
OBSPY_DATA = Path(obspy.__file__).parent / "io"
T0_NS = 1_765_000_000 * 10**9 + 250_000  # a start on the 1 us grid


def _stream(nch: int, fs: float, n: int = 3000, seed: int = 0) -> Stream:
    rng = np.random.default_rng(seed)
    traces = []
    for ch in range(1, nch + 1):
        tr = Trace(data=rng.integers(-1000, 1000, n).astype(np.int32))
        tr.stats.sampling_rate = fs
        tr.stats.starttime = UTCDateTime(ns=T0_NS + 1000 * ch)
        tr.stats.station, tr.stats.channel = "AE", f"{ch:03d}"
        traces.append(tr)
    return Stream(traces)


@pytest.mark.parametrize("nch", [1, 3, 8, 12])
def test_mseed_any_channel_count(tmp_path, nch):
    st = _stream(nch, 1e6)
    path = tmp_path / "x.mseed"
    st.write(str(path), format="MSEED")
    back = aekit.read(path)
    assert [tr.stats.aekit.channel for tr in back] == list(range(1, nch + 1))
    for a, b in zip(st, back, strict=True):
        np.testing.assert_array_equal(a.data, b.data)
        s = b.stats.aekit
        assert s.start_ns == a.stats.starttime.ns and s.t0_ns == T0_NS + 1000
        assert s.layout == "continuous" and s.record == -1 and s.pretrigger == 0
        assert np.isnan(s.threshold_v) and s.file == str(path)
        assert b.data.dtype == np.float64


def test_triggered_layout_for_obspy_formats(tmp_path):
    path = tmp_path / "x.mseed"
    _stream(4, 1e6).write(str(path), format="MSEED")
    back = aekit.read(path, layout="triggered", pretrigger=256)
    assert [tr.stats.aekit.record for tr in back] == [1, 2, 3, 4]  # start-time order
    assert all(tr.stats.aekit.pretrigger == 256 for tr in back)
    with pytest.raises(ParameterError, match="layout"):
        aekit.read(path, layout="burst")


@pytest.mark.filterwarnings("ignore")  # ObsPy warns about its own rounding
def test_sac_at_10_mhz_keeps_its_sampling_rate(tmp_path):
    tr = Trace(data=np.arange(5000, dtype=np.float32))
    tr.stats.sampling_rate = 10e6
    tr.stats.starttime = UTCDateTime(ns=T0_NS)
    path = tmp_path / "x.sac"
    tr.write(str(path), format="SAC")
    assert obspy.read(str(path))[0].stats.sampling_rate == 0.0  # ObsPy's default rounding
    back = aekit.read(path)[0]
    assert back.stats.sampling_rate == 10e6
    np.testing.assert_array_equal(back.data, tr.data)


@pytest.mark.parametrize("fmt", ["TSPAIR", "SLIST", "GSE2", "WAV"])
def test_other_formats(tmp_path, fmt):
    tr = _stream(1, 100.0, n=500)[0]
    path = tmp_path / f"x.{fmt.lower()}"
    tr.write(str(path), format=fmt)
    back = aekit.read(path)
    assert detect_format(path) == fmt
    np.testing.assert_array_equal(back[0].data, tr.data)
    assert back[0].stats.aekit.channel == 1


def test_seg2_file_from_obspy(tmp_path):
    src = OBSPY_DATA / "seg2" / "tests" / "data" / "20180307_031245000.0.seg2"
    path = tmp_path / "shot.seg2"
    shutil.copy(src, path)
    st = aekit.read(path)
    assert len(st) >= 1 and st[0].stats.sampling_rate == 8000.0
    assert st[0].stats.aekit.start_ns == st[0].stats.starttime.ns


def test_directory_expands_to_recorder_files(tmp_path):
    shutil.copy(DATA / "sample.tradb", tmp_path / "a.tradb")
    shutil.copy(DATA / "sample.pridb", tmp_path / "a.pridb")  # hit features, not waveforms
    (tmp_path / "README.txt").write_text("notes")
    sub = tmp_path / "sub"
    sub.mkdir()
    _stream(2, 1e6).write(str(sub / "b.mseed"), format="MSEED")
    st = aekit.read(tmp_path)
    files = sorted({Path(tr.stats.aekit.file).name for tr in st})
    assert files == ["a.tradb", "b.mseed"] and len(st) == 6
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="no recorder file"):
        aekit.read(empty)


def test_missing_empty_unknown_and_pickle(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        aekit.read(tmp_path / "nope.mseed")
    (tmp_path / "empty.mseed").write_bytes(b"")
    with pytest.raises(InputError, match="empty"):
        aekit.read(tmp_path / "empty.mseed")
    (tmp_path / "noise.mseed").write_bytes(np.random.default_rng(0).bytes(5000))
    with pytest.raises(InputError, match=r"noise\.mseed"):
        aekit.read(tmp_path / "noise.mseed")
    (tmp_path / "text.sac").write_text("time,value\n0,1\n")
    with pytest.raises(InputError, match="unknown format"):
        aekit.read(tmp_path / "text.sac")
    # a pickled Stream is never unpickled: not detected, and refused when asked for
    pk = tmp_path / "x.pickle"
    pk.write_bytes(pickle.dumps(_stream(1, 100.0)))
    with pytest.raises(InputError, match="unknown format"):
        aekit.read(pk)
    with pytest.raises(ParameterError, match="PICKLE"):
        aekit.read(pk, format="PICKLE")


def test_truncated_and_wrong_format(tmp_path):
    path = tmp_path / "x.mseed"
    _stream(2, 1e6, n=20000).write(str(path), format="MSEED")
    raw = path.read_bytes()
    (tmp_path / "cut.mseed").write_bytes(raw[:100])
    with pytest.raises(InputError, match=r"cut\.mseed"):
        aekit.read(tmp_path / "cut.mseed")
    with pytest.raises(InputError, match="cannot read as SAC"):
        aekit.read(path, format="SAC")


def test_nan_samples_zero_length_and_skip(tmp_path):
    st = _stream(3, 1e6)
    for tr in st:
        tr.data = tr.data.astype(np.float64)
    st[1].data[10] = np.nan
    path = tmp_path / "nan.mseed"
    st.write(str(path), format="MSEED")
    with pytest.raises(InputError, match=r"channel 2: 1 NaN/inf samples .*first at sample 10"):
        aekit.read(path)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        kept = aekit.read(path, errors="skip")
    assert [tr.stats.aekit.channel for tr in kept] == [1, 3]
    assert any(issubclass(x.category, ReadWarning) for x in w)
    with pytest.raises(ParameterError, match="errors"):
        aekit.read(path, errors="ignore")


def test_zero_length_record_in_tradb(tmp_path):
    import vallenae as vae

    path = tmp_path / "zero.tradb"
    with vae.io.TraDatabase(str(path), mode="rwc") as db:
        db.connection().execute(
            'INSERT INTO tr_params (ID, SetupID, Chan, "ADC_µV", TR_mV) '
            "VALUES (1, 1, 1, 1.5, 0.003)"
        )
        db.connection().commit()
        db.write(vae.io.TraRecord(time=0.5, channel=1, param_id=1, pretrigger=0,
                                  threshold=1e-4, samplerate=int(1e6), samples=0,
                                  data=np.zeros(0, dtype=np.float32), trai=1))
    with pytest.raises(InputError, match="zero-length"):
        aekit.read(path)


def test_mixed_sampling_rates(tmp_path):
    st = _stream(2, 1e6)
    st[1].stats.sampling_rate = 5e5
    path = tmp_path / "mixed.mseed"
    st.write(str(path), format="MSEED")
    with pytest.raises(InputError, match="mixed sampling rates"):
        aekit.read(path)
    assert len(aekit.read(path, allow_mixed_rates=True)) == 2


def test_several_files_keep_their_own_t0(tmp_path):
    a, b = tmp_path / "a.mseed", tmp_path / "b.mseed"
    _stream(2, 1e6).write(str(a), format="MSEED")
    later = _stream(2, 1e6)
    for tr in later:
        tr.stats.starttime += 30
    later.write(str(b), format="MSEED")
    st = aekit.read([a, b])
    t0 = sorted({tr.stats.aekit.t0_ns for tr in st})
    assert t0 == [T0_NS + 1000, T0_NS + 1000 + 30 * 10**9]


def test_overlapping_continuous_traces_warn(tmp_path):
    st = _stream(1, 1e6, n=2000)
    late = st[0].copy()
    late.stats.starttime += 0.001  # starts 1000 samples in: overlaps the first by 1000 us
    st.append(late)
    path = tmp_path / "ov.mseed"
    st.write(str(path), format="MSEED")
    with pytest.warns(ReadWarning, match="overlap by 1000 us"):
        back = aekit.read(path)
    assert len(back) == 2  # kept, not merged: the user decides


def test_gse2_reader_runs_isolated(tmp_path, monkeypatch):
    """A GSE2 decoder crash (simulated by killing the child) is an InputError, not a crash."""
    import importlib
    import os

    rd = importlib.import_module("aekit.io.read")  # the module (aekit.io.read is the function)

    tr = _stream(1, 100.0, n=500)[0]
    path = tmp_path / "x.gse2"
    tr.write(str(path), format="GSE2")

    def boom(*args):
        os._exit(-11)

    monkeypatch.setattr(rd, "_child_read", boom)
    with pytest.raises(InputError, match="decoder crashed"):
        aekit.read(path)


# ---------------------------------------------------------------- direct plugin call, dtype
def _same_stream(a: Stream, b: Stream) -> None:
    assert len(a) == len(b)
    for ta, tb in zip(a, b, strict=True):
        assert ta.id == tb.id and ta.stats.starttime.ns == tb.stats.starttime.ns
        assert ta.stats.sampling_rate == tb.stats.sampling_rate and ta.stats.npts == tb.stats.npts
        assert ta.data.dtype == tb.data.dtype
        np.testing.assert_array_equal(ta.data, tb.data)
        assert ta.stats._format == tb.stats._format
        for key in ("mseed", "sac", "seg2", "gse2"):
            assert dict(ta.stats.get(key, {})) == dict(tb.stats.get(key, {})), key


@pytest.mark.parametrize("fmt", ["MSEED", "SAC", "TSPAIR", "SLIST", "WAV", "SEGY"])
def test_direct_reader_gives_what_obspy_read_gives(tmp_path, fmt):
    """aekit.read calls the plugin's reader itself: the same traces as obspy.read."""
    single = fmt in ("WAV", "SEGY", "SAC")  # one trace per file in these formats
    st = _stream(1 if single else 3, 1e6 if fmt != "WAV" else 8000.0, n=4000)
    if fmt in ("SAC", "SEGY"):
        for tr in st:
            tr.data = tr.data.astype(np.float32)
    path = tmp_path / f"x.{fmt.lower()}"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        st.write(str(path), format=fmt)
        kw = {"round_sampling_interval": False} if fmt == "SAC" else {}
        ref = obspy.read(str(path), format=fmt, **kw)
        back = aekit.read(path, dtype=None)
    _same_stream(ref, back)


def test_obspy_read_keywords_still_apply(tmp_path):
    """starttime/endtime/dtype of obspy.read: the read goes through obspy.read and trims."""
    path = tmp_path / "x.mseed"
    st = _stream(2, 1e6, n=5000)
    st.write(str(path), format="MSEED")
    t = UTCDateTime(ns=T0_NS + 1_000_000)  # 1 ms in: 1000 samples cut
    back = aekit.read(path, starttime=t)
    assert all(tr.stats.starttime >= t for tr in back)
    assert [tr.stats.npts for tr in back] == [tr.stats.npts for tr in st.copy().trim(starttime=t)]
    assert all(tr.stats.aekit.start_ns == tr.stats.starttime.ns for tr in back)


def test_dtype_of_the_samples(tmp_path):
    path = tmp_path / "x.mseed"
    st = _stream(2, 1e6)
    st.write(str(path), format="MSEED", encoding="STEIM2")
    assert all(tr.data.dtype == np.float64 for tr in aekit.read(path))  # the default
    native = aekit.read(path, dtype=None)
    assert all(tr.data.dtype == np.int32 for tr in native)
    f32 = aekit.read(path, dtype="float32")
    for a, b, c in zip(st, native, f32, strict=True):
        np.testing.assert_array_equal(a.data, b.data)
        assert c.data.dtype == np.float32
        np.testing.assert_array_equal(c.data, a.data.astype(np.float32))
    assert aekit.read(DATA / "sample.tradb", dtype=None)[0].data.dtype == np.float64
    for bad in ("complex128", "no-such-type", object):
        with pytest.raises(ParameterError, match="dtype"):
            aekit.read(path, dtype=bad)
