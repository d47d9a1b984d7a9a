"""The fast (batched) continuous-hit path of aekit.detect_hits against straightforward references.

The fast path measures all traces of a stream in one pass (one feature call, one 2-D pick call);
the reference below is the plain per-trace computation (threshold from np.median, exceedances,
hit chain, segment_features and one pick call per trace). Results must be identical bit for bit.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from obspy import Stream, Trace, UTCDateTime

import aekit
import aekit.errors
import aekit.hits
from aekit.features import hit_spans, peak, rms_v, segment_features, snr_db
from aekit.hits import _mad_sigma, hit_chain

FS = 1e6
START_NS = 1_700_000_000_000_000_000


def _burst_trace(n: int, n_bursts: int, rng: np.random.Generator, *, integer: bool) -> np.ndarray:
    x = rng.normal(0.0, 10.0, n)
    t = np.arange(4000) / FS
    for i0 in rng.integers(500, n - 4500, n_bursts):
        a = 200.0 * rng.uniform(1.0, 30.0)
        x[i0 : i0 + 4000] += a * (1 - np.exp(-t / 20e-6)) * np.exp(-t / 3e-4) * np.sin(
            2 * np.pi * 150e3 * t + rng.uniform(0, 6.3))
    return np.round(x) if integer else x


def _stream(n_traces: int = 4, n: int = 60_000, seed: int = 3, *, integer: bool = True,
            clip_v: list | None = None) -> Stream:
    rng = np.random.default_rng(seed)
    st = Stream()
    for ch in range(1, n_traces + 1):
        tr = Trace(_burst_trace(n, 6, rng, integer=integer))
        tr.stats.sampling_rate = FS
        tr.stats.starttime = UTCDateTime(ns=START_NS)
        tr.stats.aekit = {"file": "f.mseed", "channel": ch, "record": -1,
                          "layout": "continuous", "pretrigger": 0, "threshold_v": np.nan,
                          "start_ns": START_NS + 1000 * ch, "t0_ns": START_NS}
        if clip_v is not None and clip_v[ch - 1] is not None:
            tr.stats.aekit["clip_v"] = clip_v[ch - 1]
        st.append(tr)
    return st


def _reference(st: Stream, *, picker: str = "two_step", interpolate: bool = False,
               pdt_s: float | None = 200e-6, threshold_v: float | None = None,
               sample: int | None = None) -> pd.DataFrame:
    """Per-trace hits computed the plain way (the pre-batching algorithm).

    ``sample``: the automatic threshold from the MAD of every (len // (sample // 8))-th run
    of 8 samples (the subsample of aekit.hits.spread_sample, written out here).
    """
    hdt, hlt, w, noise_n = 400e-6 * FS, 1000e-6 * FS, 200, 100
    pdt = np.inf if pdt_s is None else pdt_s * FS
    rows = []
    for tr in st:
        x = np.asarray(tr.data, float)
        ae = tr.stats.aekit
        s = x
        if sample is not None and len(x) >= 2 * sample:
            runs = x[: len(x) // 8 * 8].reshape(-1, 8)
            s = runs[:: runs.shape[0] // (sample // 8)][: sample // 8].ravel()
        thr = threshold_v or 6.0 * (1.4826 * float(np.median(np.abs(s - np.median(s)))))
        pos = np.flatnonzero(np.abs(x) >= thr)
        j0, j1 = hit_chain(pos, hdt, hdt + hlt)
        first, last = pos[j0], pos[j1]
        f = segment_features(x, FS, thr, first, last + 1, hdt_samples=hdt, pdt_samples=pdt,
                             interpolate=interpolate, clip_v=ae.get("clip_v"))
        onset = first.astype(float)
        quality = np.full(len(first), np.nan)
        lo = first - w // 2
        inside = np.flatnonzero((lo >= 0) & (lo + w <= len(x)))
        if picker != "exceedance" and len(inside):
            on, q = aekit.pick(x[lo[inside, None] + np.arange(w)], FS, method=picker)
            good = np.isfinite(on)
            onset[inside[good]] = lo[inside[good]] + on[good]
            quality[inside[good]] = q[good]
        stop = np.maximum(np.floor(onset).astype(np.int64), 0)
        prev_end = np.concatenate([[-1], last[:-1]]) + 1
        rms = rms_v(x, np.maximum(stop - noise_n, prev_end), stop)
        rows.append(pd.DataFrame({
            "channel": ae["channel"], "onset_sample": onset, "amplitude_v": f["amplitude_v"],
            "energy_eu": f["energy_eu"], "signal_strength_vs": f["signal_strength_vs"],
            "duration_s": f["duration_s"], "rise_time_s": f["rise_time_s"],
            "counts": f["counts"], "clipped": f["clipped"], "rms_noise_v": rms,
            "snr_db": snr_db(f["amplitude_v"], rms), "pick_quality": quality,
            "threshold_v": thr}))
    ref = pd.concat(rows, ignore_index=True)
    ns = np.array([tr.stats.aekit["start_ns"] for tr in st])[ref["channel"].to_numpy() - 1]
    ref["onset_ns"] = ns + np.rint(ref["onset_sample"].to_numpy() * (1e9 / FS)).astype(np.int64)
    return ref.sort_values(["onset_ns", "channel"], kind="stable", ignore_index=True)


def _detect(st: Stream, **kw) -> pd.DataFrame:
    # the reference takes the exact whole-trace MAD: so does the fast path here (the default)
    return aekit.detect_hits(st, threshold_sample=None, **kw)


def _same(fast: pd.DataFrame, ref: pd.DataFrame) -> None:
    assert len(fast) == len(ref) > 10
    for col in ref.columns:
        a, b = fast[col].to_numpy(), ref[col].to_numpy()
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), col


@pytest.mark.parametrize("picker", ["two_step", "exceedance", "aic", "stalta"])
def test_batched_continuous_hits_equal_the_per_trace_reference(picker):
    st = _stream()
    _same(_detect(st, picker=picker), _reference(st, picker=picker))


@pytest.mark.parametrize("integer", [False, True])
def test_subsampled_threshold_equals_the_reference(integer):
    st = _stream(n_traces=3, seed=13, integer=integer)  # traces of 60 000 samples
    fast = aekit.detect_hits(st, threshold_sample=aekit.hits.THRESHOLD_SAMPLE)
    _same(fast, _reference(st, sample=aekit.hits.THRESHOLD_SAMPLE))
    sub = fast.groupby("channel")["threshold_v"].first().to_numpy()
    whole = _detect(st).groupby("channel")["threshold_v"].first().to_numpy()
    assert not np.array_equal(sub, whole)  # not the whole-trace MAD
    for bad in (100, 2048.5, "x"):
        with pytest.raises(aekit.errors.ParameterError, match="threshold_sample"):
            aekit.detect_hits(st, threshold_sample=bad)


def test_subsampled_mad_error_on_white_noise_matches_theory():
    # MAD of n iid Gaussian samples: rms relative error 1.166 / sqrt(n); the subsample and the
    # whole trace share samples, so their difference has rms 1.166 sqrt(1/n_sub - 1/n_all)
    from aekit.hits import _mad_sigma, spread_sample

    rng = np.random.default_rng(21)
    n_all, n_sub = 65_536, aekit.hits.THRESHOLD_SAMPLE
    r = np.array([_mad_sigma(spread_sample(x, n_sub)) / _mad_sigma(x) - 1.0
                  for x in rng.normal(0.0, 1.0, (80, n_all))])
    expected = 1.166 * np.sqrt(1 / n_sub - 1 / n_all)  # 0.79 %
    # the rms of 80 draws scatters by ~1/sqrt(2 x 80) = 8 %: a +-30 % band around theory
    assert 0.7 * expected < np.sqrt(np.mean(r**2)) < 1.3 * expected
    assert np.abs(r).max() < 5 * expected


@pytest.mark.parametrize("kw", [{"interpolate": True}, {"pdt_s": None},
                                {"threshold_v": 80.0}])
def test_batched_options_equal_the_reference(kw):
    st = _stream(integer=False, seed=5)
    _same(_detect(st, **kw), _reference(st, **kw))


def test_traces_with_and_without_full_scale_use_each_their_own_clip_rule():
    st = _stream(clip_v=[300.0, None, 2000.0, None], seed=7)
    fast = _detect(st, picker="exceedance")
    _same(fast, _reference(st, picker="exceedance"))
    assert fast["clipped"].any()  # the 300 V full scale is reached by the loud bursts


def test_a_stream_equals_its_traces_detected_one_by_one():
    st = _stream(n_traces=3, seed=11)
    one = [aekit.detect_hits(Stream([tr]), run_t0_ns=START_NS) for tr in st]
    each = pd.concat(one, ignore_index=True).sort_values(
        ["onset_ns", "channel"], kind="stable", ignore_index=True)
    pd.testing.assert_frame_equal(aekit.detect_hits(st, run_t0_ns=START_NS), each,
                                  check_exact=True)


def test_long_trace_with_blocked_features_equals_the_reference():
    # hits covering > 2 x 2**18 samples: segment_features splits them into blocks, whose peak
    # key the batched path reproduces
    rng = np.random.default_rng(2)
    st = _stream(n_traces=1, n=10_000)
    x = rng.normal(0, 10.0, 1_600_000)
    t = np.arange(1_600_000) / FS
    x += 5000 * np.sin(2 * np.pi * 150e3 * t) * (np.sin(2 * np.pi * 300 * t) > 0.3)
    st[0].data = np.round(x)
    fast = _detect(st, picker="exceedance")
    ref = _reference(st, picker="exceedance")
    assert (fast["duration_s"] * FS).sum() > 2 * 2**18
    _same(fast, ref)


def test_peak_with_groups_equals_one_call_per_group():
    rng = np.random.default_rng(4)
    x = rng.normal(0, 1, 20_000) * np.repeat(rng.uniform(0.1, 1e4, 40), 500)
    s = np.arange(40) * 500
    sp = hit_spans(x, 0.5, s, s + 500)
    groups = np.repeat(np.arange(4), 10)
    i_all, v_all = peak(x, sp, 50.0, group=groups)
    for g in range(4):
        sel = slice(10 * g, 10 * g + 10)
        sg = hit_spans(x, 0.5, s[sel], s[sel] + 500)
        i_g, v_g = peak(x, sg, 50.0)
        assert np.array_equal(i_all[sel], i_g) and np.array_equal(v_all[sel], v_g)


@pytest.mark.parametrize("n", [1, 2, 1023, 1024, 4097, 100_000, 100_001])
def test_mad_sigma_is_numpys_median_formula_exactly(n):
    rng = np.random.default_rng(n)
    for x in (rng.normal(size=n), np.round(rng.normal(0, 10, n)),
              rng.integers(0, 3, n).astype(float), np.r_[np.zeros(n // 2), np.ones(n - n // 2)],
              rng.integers(-3, 4, n).astype(float), np.r_[np.zeros(n // 2 + 1), np.arange(n // 2)]):
        ref = 1.4826 * np.median(np.abs(x - np.median(x)))
        assert _mad_sigma(x) == ref
        a = np.abs(x)
        keep = a.copy()
        assert _mad_sigma(x, abs_x=a) == ref  # |x| given: used when the median is 0
        assert np.array_equal(a, keep)  # and left as it was


def test_triggered_records_pick_as_one_block():
    # equal-length records are picked as rows of a reshape: same picks as pick() on the stack
    rng = np.random.default_rng(9)
    st = Stream()
    for r in range(12):
        x = _burst_trace(8192, 1, rng, integer=False)[:4096] * 1e-4
        tr = Trace(x)
        tr.stats.sampling_rate = FS
        tr.stats.aekit = {"file": "t.tradb", "channel": 1 + r % 4, "record": r + 1,
                          "layout": "triggered", "pretrigger": 0, "threshold_v": 0.005,
                          "start_ns": r * 10_000_000, "t0_ns": 0}
        st.append(tr)
    hits = aekit.detect_hits(st, picker="aic").sort_values("record")
    on, _q = aekit.pick(np.stack([tr.data for tr in st]), FS, method="aic")
    rec = hits["record"].to_numpy() - 1
    ok = np.isfinite(on[rec])
    assert ok.sum() > 6
    assert np.array_equal(hits["onset_sample"].to_numpy()[ok], on[rec][ok])
