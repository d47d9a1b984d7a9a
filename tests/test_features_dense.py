"""The dense record-block path (aekit.features.record_features, hits._triggered_dense) against
the flat segment path it replaces for equal-length records: identical results bit for bit.

The one documented exception is ``interpolate=True``: the BLAS product of the interpolation
rounds with the number of rows in the call (blocks of records differ between the paths), so
the interpolated amplitude is compared to 4 ulp (measured: <= 2 ulp).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from obspy import Stream, Trace

import aekit
import aekit.hits as hits_mod
from aekit.features import (
    RecordWork,
    hit_features,
    record_features,
    record_noise_rms,
    rms_v,
    segment_features,
)

FS = 1e6
EPS = np.finfo(float).eps


def _records(m: int, n: int, rng: np.random.Generator, *, quantise: bool = False) -> np.ndarray:
    """Bursty records: noise, a decaying sine from a random onset, rare spikes, one silent row."""
    t = np.arange(n)
    X = rng.normal(0, 0.02, (m, n))
    for i in range(m):
        on = rng.integers(1, max(n // 2, 2))
        env = np.where(t >= on, np.exp(-(t - on) / rng.uniform(30, 400)), 0.0)
        X[i] += env * np.sin(2 * np.pi * t / rng.uniform(4, 30))
        X[i] += np.where(rng.random(n) < 0.002, rng.normal(0, 0.5, n), 0.0)
    X[1] *= 0.01  # no sample reaches the threshold: no hit
    X[2, -1] = 1.0  # the only exceedance is the last sample
    X[3, 0] = -1.0  # the hit opens on the first sample, on a negative excursion
    if quantise:  # ADC-like levels with a saturated crest (plateau rule of `clipped`)
        X = np.round(X * 2000) / 2000
        X[4, 300:305] = X[4].max() + 0.1
    return X


def _flat(X: np.ndarray, thr, **kw) -> dict[str, np.ndarray]:
    m, n = X.shape
    s0 = np.arange(m, dtype=np.int64) * n
    f = segment_features(X.ravel(), FS, thr, s0, s0 + n, **kw)
    for key in ("first", "last", "peak"):
        f[key] = np.where(f[key] >= 0, f[key] - s0, -1)
    return f


OPTIONS = [
    {},
    {"hdt_samples": 60.0, "pdt_samples": 25.0},  # many rows cut by HDT/PDT: the sparse rows
    {"hdt_samples": 4000.0, "pdt_samples": 2000.0, "clip_v": 0.9},
    {"pdt_samples": 100.0, "clip_v": np.linspace(0.5, 2.0, 40)},
]


@pytest.mark.parametrize("n", [4096, 3000, 777, 16, 12])
@pytest.mark.parametrize("kw", OPTIONS)
@pytest.mark.parametrize("quantise", [False, True])
def test_record_features_equal_the_segment_path(n, kw, quantise):
    rng = np.random.default_rng(n + len(kw))
    X = _records(40, n, rng, quantise=quantise)
    for thr in (0.1, rng.uniform(0.05, 0.3, 40)):
        ref = _flat(X, thr, **kw)
        got = record_features(X, FS, thr, work=RecordWork(16, n) if n > 16 else None, **kw)
        assert set(got) == set(ref) | {"finite"} and got.pop("finite").all()
        for key, val in ref.items():
            assert np.array_equal(got[key], val, equal_nan=val.dtype.kind == "f"), key
        assert (ref["first"] >= 0).sum() >= (30 if n > 16 else 1)
        if quantise and not kw and n > 305:  # the plateau rule fires on row 4
            assert got["clipped"][4] and got["clipped"].sum() < 5


def test_interpolated_amplitude_within_float_rounding_of_the_segment_path():
    X = _records(40, 2000, np.random.default_rng(1))
    ref = _flat(X, 0.1, interpolate=True, pdt_samples=50.0)
    got = record_features(X[:25], FS, 0.1, interpolate=True, pdt_samples=50.0)
    a, b = got["amplitude_v"], ref["amplitude_v"][:25]
    ok = np.isfinite(b)
    assert np.array_equal(np.isfinite(a), ok) and ok.sum() > 20
    # the only difference is the rounding of one 65-tap dot product per grid point
    assert np.all(np.abs(a[ok] - b[ok]) <= 4 * EPS * b[ok])


def test_record_noise_rms_equals_rms_v():
    rng = np.random.default_rng(3)
    X = _records(30, 1024, rng)
    work = RecordWork(30, 1024)
    record_features(X, FS, 0.1, work=work)
    stop = rng.integers(0, 1025, 30)
    stop[:3] = [0, 7, 8]  # fewer than 8 samples give NaN
    s0 = np.arange(30) * 1024
    ref = rms_v(X.ravel(), s0, s0 + stop)
    got = record_noise_rms(work, 30, stop)
    assert np.array_equal(got, ref, equal_nan=True)
    assert np.isnan(got[:2]).all() and np.isfinite(got[2])


def _triggered_stream(n_rec: int, n: int, seed: int, clip: bool) -> Stream:
    rng = np.random.default_rng(seed)
    X = _records(n_rec, n, rng, quantise=True) * 1e-2
    st = Stream()
    for r in range(n_rec):
        tr = Trace(X[r].copy())
        tr.stats.sampling_rate = FS
        ae = {"file": "t.tradb", "channel": 1 + r % 4, "record": r + 1, "layout": "triggered",
              "pretrigger": 256 if r % 3 else 0, "threshold_v": 1e-3 * (1 + r % 4),
              "start_ns": r * 10_000_000, "t0_ns": 0}
        if clip:
            ae["clip_v"] = 0.009
        tr.stats.aekit = ae
        st.append(tr)
    return st


@pytest.mark.parametrize(
    "kw",
    [{}, {"picker": "exceedance", "pdt_s": None}, {"picker": "aic", "hdt_s": 60e-6},
     {"threshold_v": 2e-3}],
)
@pytest.mark.parametrize("clip", [False, True])
def test_detect_hits_dense_records_equal_the_flat_path(monkeypatch, kw, clip):
    # 150 records: the dense path works in blocks of RECORD_BLOCK // n rows, several here
    st = _triggered_stream(150, 2048, 7, clip)
    fast = aekit.detect_hits(st, **kw)
    monkeypatch.setattr(hits_mod, "_DENSE_RECORDS", False)
    ref = aekit.detect_hits(st, **kw)
    assert len(ref) > 100
    pd.testing.assert_frame_equal(fast, ref, check_exact=True)
    if clip:
        assert fast["clipped"].any() and not fast["clipped"].all()


def test_detect_hits_dense_interpolated_within_rounding(monkeypatch):
    st = _triggered_stream(150, 2048, 8, False)
    fast = aekit.detect_hits(st, interpolate=True, picker="exceedance")
    monkeypatch.setattr(hits_mod, "_DENSE_RECORDS", False)
    ref = aekit.detect_hits(st, interpolate=True, picker="exceedance")
    a, b = fast["amplitude_v"].to_numpy(), ref["amplitude_v"].to_numpy()
    assert np.all(np.abs(a - b) <= 4 * EPS * b)
    same = [c for c in ref.columns if c not in ("amplitude_v", "amplitude_db", "snr_db")]
    pd.testing.assert_frame_equal(fast[same], ref[same], check_exact=True)


@pytest.mark.parametrize("equal_lengths", [True, False])
def test_nonfinite_record_named_first_in_stream_order(equal_lengths):
    # records with a recorder threshold are checked on their block, not one by one: the error
    # must still name the earliest bad record, as a check per trace would
    from aekit.errors import InputError

    st = _triggered_stream(150, 2048, 9, True)
    if not equal_lengths:
        st[0].data = st[0].data[:2000]  # the flat path
    st[7].data[42] = np.nan
    st[90].data[3] = np.inf
    with pytest.raises(InputError, match="record 8: non-finite sample at index 42"):
        aekit.detect_hits(st)
    st[7].data[42] = 0.0
    with pytest.raises(InputError, match="record 91: non-finite sample at index 3"):
        aekit.detect_hits(st)


def test_nonfinite_record_reported_before_a_later_error():
    from aekit.errors import InputError

    st = _triggered_stream(20, 2048, 10, False)
    st[2].data[5] = np.nan
    st[6].stats.aekit["layout"] = "bogus"  # an error of a later trace
    with pytest.raises(InputError, match="record 3: non-finite sample at index 5"):
        aekit.detect_hits(st)
    st[2].data[5] = 0.0
    with pytest.raises(InputError, match="unknown layout"):
        aekit.detect_hits(st)


@pytest.mark.parametrize("kw", [{}, {"hdt_s": 60e-6, "pdt_s": 25e-6, "pretrigger": 200},
                                {"clip_v": 0.8, "pretrigger": 100}])
def test_hit_features_dense_equals_the_flat_path(kw):
    # full-length records take the dense path; the same records padded by one column with
    # lengths=n take the flat one (the padding lies outside every window)
    rng = np.random.default_rng(17)
    X = _records(150, 2000, rng, quantise=True)
    onset = rng.uniform(-5, 2000, 150)
    dense = hit_features(X, FS, 0.1, onset=onset, **kw)
    flat = hit_features(np.pad(X, ((0, 0), (0, 1))), FS, 0.1, onset=onset,
                        lengths=np.full(150, 2000), **kw)
    pd.testing.assert_frame_equal(dense, flat, check_exact=True)
    assert (dense["start_sample"] >= 0).sum() > 140
