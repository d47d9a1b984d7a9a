"""detect_hits on integer ADC counts (``aekit.read(dtype=None)``): the same hits as on float64.

``aekit process`` reads continuous files in the reader's own sample type and detect_hits
measures integer counts without a float64 copy of the trace; every value it derives must be
the one the float64 path gives, bit for bit.
"""

from __future__ import annotations

import numpy as np
import obspy
import pandas as pd
import pytest
from obspy.core.util import AttribDict

import aekit
from aekit.hits import _abs_into, _at_least, _mad_sigma, _median_of_ties, _str_array, detect_hits


def _counts_stream(dtype, n_ch: int = 3, n: int = 60_000, seed: int = 0, offset: int = 0,
                   noise: float = 10.0) -> obspy.Stream:
    """Continuous integer traces: Gaussian noise counts plus a few decaying 100 kHz bursts."""
    rng = np.random.default_rng(seed)
    info = np.iinfo(dtype)
    traces = []
    for ch in range(1, n_ch + 1):
        x = rng.normal(offset, noise, n)
        for t0 in rng.choice(np.arange(1000, n - 3000, 2500), size=8, replace=False):
            k = np.arange(2000)
            x[t0 : t0 + 2000] += rng.uniform(20, 400) * noise * np.exp(-k / 400) * np.sin(
                2 * np.pi * k / 10)
        tr = obspy.Trace(np.clip(np.rint(x), info.min, info.max).astype(dtype))
        tr.stats.sampling_rate = 1e6
        tr.stats.starttime = obspy.UTCDateTime(ns=1_700_000_000 * 10**9)
        tr.stats.aekit = AttribDict({"file": "mem", "channel": ch, "record": -1,
                                     "layout": "continuous", "pretrigger": 0,
                                     "threshold_v": float("nan"),
                                     "start_ns": tr.stats.starttime.ns,
                                     "t0_ns": tr.stats.starttime.ns})
        traces.append(tr)
    return obspy.Stream(traces)


def _as_float(st: obspy.Stream) -> obspy.Stream:
    out = st.copy()
    for tr in out:
        tr.data = tr.data.astype(np.float64)
    return out


@pytest.mark.parametrize("dtype", [np.int32, np.int16, np.int64, np.uint16])
@pytest.mark.parametrize("options", [{}, {"interpolate": True}, {"threshold_sample": 16384},
                                     {"picker": "aic"}, {"threshold_v": 150.0}])
def test_integer_counts_give_the_float64_hits(dtype, options):
    offset = 2000 if np.dtype(dtype).kind == "u" else 0
    st = _counts_stream(dtype, offset=offset)
    native = detect_hits(st, **options)
    ref = detect_hits(_as_float(st), **options)
    # (unsigned counts sit on an offset that |v| >= thr sees as one long hit per trace)
    assert len(ref) > (20 if np.dtype(dtype).kind == "i" else 2)
    pd.testing.assert_frame_equal(native, ref, check_exact=True)
    assert all(tr.data.dtype == dtype for tr in st)  # the input is left as it was


def test_most_negative_count_is_a_full_scale_exceedance():
    """|-2**31| wraps in int32: the unsigned view must still see the largest magnitude."""
    st = _counts_stream(np.int32, n_ch=1)
    x = st[0].data
    x[30_000:30_004] = [np.iinfo(np.int32).min, 0, np.iinfo(np.int32).max, -5]
    native = detect_hits(st)
    ref = detect_hits(_as_float(st))
    pd.testing.assert_frame_equal(native, ref, check_exact=True)
    assert (native["amplitude_v"] == 2.0**31).any()


def test_abs_into_and_at_least_are_exact_for_every_integer_type():
    rng = np.random.default_rng(3)
    for dtype in (np.int8, np.int16, np.int32, np.uint8, np.uint32):  # int64: float64 copy
        info = np.iinfo(dtype)
        x = rng.integers(info.min, info.max, 5000, dtype=dtype, endpoint=True)
        x[:2] = info.min, info.max
        a, _ = _abs_into(x, np.empty(0))
        exact = np.abs(x.astype(object)).astype(float)  # Python ints: no wrap-around
        np.testing.assert_array_equal(a.astype(float), exact)
        for thr in (0.5, 1.0, 7.3, float(info.max) / 3, float(info.max), float(info.max) + 0.5,
                    1e30):
            np.testing.assert_array_equal(_at_least(a, thr), exact >= thr)


def test_median_of_ties_retries_neighbours_and_never_gives_a_wrong_median():
    """The subsample guess may miss by a tie block: the next values are tried, exactly."""
    rng = np.random.default_rng(11)
    found = retried = 0
    for i in range(600):
        n = int(rng.integers(1024, 30_000))
        scale = float(rng.choice([0.3, 1.0, 3.0, 10.0, 100.0]))
        x = rng.normal(float(rng.integers(-5, 6)), scale, n)
        x += (rng.random(n) < 0.05) * rng.normal(0, 50 * scale, n)  # sparse bursts
        x = np.rint(x).astype(rng.choice([np.int32, np.int64, np.float64]))
        for arr in (x, np.abs(x)):
            got = _median_of_ties(arr)
            if got is not None:
                found += 1
                assert got == np.median(arr), i
                retried += _median_of_ties(arr, tries=1) is None
        assert _mad_sigma(x) == 1.4826 * np.median(np.abs(x - np.median(x)))
    assert found > 1000  # the cheap proof succeeds on most tied data
    assert retried > 50  # ... often only on a neighbour of the first guess


def test_str_array_is_pandas_str_array():
    values = np.array(["/data/rec_1.mseed", "b", "/data/rec_1.mseed"], dtype=object)
    got, ref = _str_array(values), pd.array(values.astype(str), dtype="str")
    assert got.dtype == ref.dtype
    pd.testing.assert_extension_array_equal(got, ref)


def test_process_chain_reads_counts_and_matches_float_reads(tmp_path):
    """aekit.read(dtype=None) + detect_hits (what aekit process does) == the float64 read."""
    from aekit.batch import READ_OPTIONS, detect_file
    from aekit.batch_testing import write_mseed_files

    files = write_mseed_files(tmp_path, 2, n_channels=8, duration_s=0.05, bursts_per_file=5,
                              seed=2)
    assert READ_OPTIONS == {"dtype": None}
    for p in files:
        assert aekit.read(p, **READ_OPTIONS)[0].data.dtype == np.int32
        hits, t0 = detect_file(str(p), {})
        st = aekit.read(p)
        ref = detect_hits(st, run_t0_ns=t0)
        pd.testing.assert_frame_equal(hits, ref, check_exact=True)
        assert len(hits) > 10


def test_mixed_types_and_triggered_counts(tmp_path):
    """Int and float traces in one stream, and triggered integer records: the float64 hits."""
    st = _counts_stream(np.int32, n_ch=4, seed=7)
    st[1].data = st[1].data.astype(np.float64)  # one float trace among counts
    st[2].data = st[2].data.astype(np.int16)
    pd.testing.assert_frame_equal(detect_hits(st), detect_hits(_as_float(st)), check_exact=True)
    # triggered ObsPy-format records of counts (read back with dtype=None): converted per record
    path = tmp_path / "rec.mseed"
    trig = _counts_stream(np.int32, n_ch=3, n=30_000, seed=8)
    trig.write(str(path), format="MSEED")
    native = aekit.read(path, layout="triggered", pretrigger=1024, dtype=None)
    assert native[0].data.dtype == np.int32
    ref = aekit.read(path, layout="triggered", pretrigger=1024)
    got, want = detect_hits(native), detect_hits(ref)
    assert len(want) == 3
    pd.testing.assert_frame_equal(got, want, check_exact=True)
