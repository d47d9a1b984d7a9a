"""Per-hit features: known answers on synthetic bursts, a naive reference, Vallen hardware."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from aekit.errors import ParameterError
from aekit.features import EU_V2S, amplitude_db, hit_features, snr_db

DATA = Path(__file__).parent / "data" / "vallen"
FS = 1e6


def cos_burst(n_total: int, start: int, length: int, amp: float, period: int = 10) -> np.ndarray:
    """Constant-amplitude cosine burst (first sample at the crest) in silence."""
    x = np.zeros(n_total)
    k = np.arange(length)
    x[start : start + length] = amp * np.cos(2 * np.pi * k / period)
    return x


# ----------------------------------------------------------------------------- known answers
def test_cosine_burst_exact_values() -> None:
    # 100 periods of 10 samples, crest first: every sample of the burst is inside the hit
    # (last sample cos(2 pi 999/10) = 0.809 A >= thr = 0.5 A)
    a, thr = 0.01, 0.005
    x = cos_burst(3000, 500, 1000, a)
    f = hit_features(x, FS, thr).iloc[0]
    assert f.start_sample == 500 and f.end_sample == 1499
    assert f.duration_s == pytest.approx(999 / FS, rel=1e-12)
    # sum of cos^2 over whole periods is N/2 exactly
    assert f.energy_eu == pytest.approx(a**2 / 2 * 1000 / FS / EU_V2S, rel=1e-12)
    mean_abs = np.mean(np.abs(np.cos(2 * np.pi * np.arange(10) / 10)))
    assert f.signal_strength_vs == pytest.approx(a * mean_abs * 1000 / FS, rel=1e-12)
    # rising crossings of +thr: one per period (cos 0.309 -> 0.809 at k = 9) plus the start
    assert f.counts == 101
    assert f.peak_sample == 500 and f.rise_time_s == 0.0
    assert f.amplitude_v == pytest.approx(a)
    assert f.amplitude_db == pytest.approx(80.0)  # 10 mV = 1e4 uV
    assert not f.clipped


def test_rise_time_and_counts_convention_negative_start() -> None:
    x = cos_burst(2000, 100, 600, 0.3)
    x[100:700] *= -1  # the hit opens on a negative excursion: the start does not count
    x[437] = 1.0  # single spike: the peak
    f = hit_features(x, FS, 0.15).iloc[0]
    assert f.peak_sample == 437
    assert f.rise_time_s == pytest.approx((437 - 100) / FS)
    # -cos: above +0.15 at k = 4, 5, 6 of each period -> one rising crossing per period
    assert f.counts == 60


def test_hdt_ends_hit_at_gap() -> None:
    x = cos_burst(5000, 100, 300, 0.01) + cos_burst(5000, 700, 300, 0.01)
    # exceedance gap between the bursts: 700 - 399 = 301 samples
    short = hit_features(x, FS, 0.005, hdt_s=200e-6).iloc[0]
    long = hit_features(x, FS, 0.005, hdt_s=400e-6).iloc[0]
    assert short.end_sample == 399
    assert long.end_sample == 999
    assert long.energy_eu == pytest.approx(2 * short.energy_eu, rel=1e-12)


def test_pdt_bounds_peak_search() -> None:
    x = cos_burst(4000, 100, 1500, 0.2)
    x[150] = 0.5
    x[450] = 1.0  # a larger peak 300 samples later
    early = hit_features(x, FS, 0.1, pdt_s=200e-6).iloc[0]
    late = hit_features(x, FS, 0.1, pdt_s=400e-6).iloc[0]
    whole = hit_features(x, FS, 0.1).iloc[0]
    assert early.peak_sample == 150 and early.amplitude_v == pytest.approx(0.5)
    assert late.peak_sample == 450 and whole.peak_sample == 450


def test_interpolated_peak_recovers_sampling_loss() -> None:
    # 150 kHz at 500 kHz: the sampled peak loses up to 1 - cos(pi f / fs) = 41 % on one crest;
    # a short Gaussian burst (sigma 5 us, still band-limited below fs/2) loses up to 21 %
    fs, f0, sigma = 500e3, 150e3, 5e-6
    n = np.arange(512)
    losses, errors = [], []
    for shift in np.linspace(0, 1, 9):
        t = (n - 256 - shift) / fs
        x = np.exp(-0.5 * (t / sigma) ** 2) * np.cos(2 * np.pi * f0 * t)  # true peak 1.0 at t=0
        sampled = hit_features(x, fs, 0.05).iloc[0].amplitude_v
        interp = hit_features(x, fs, 0.05, interpolate=True).iloc[0].amplitude_v
        losses.append(1 - sampled)
        errors.append(abs(interp - 1.0))
    assert max(losses) > 0.15  # the defect exists at some phases ...
    assert max(errors) < 0.01  # ... and interpolation removes it to < 1 % (measured 0.4 %)


def test_noise_rms_and_snr() -> None:
    rng = np.random.default_rng(7)
    sigma, n_pre = 1e-5, 5000
    x = rng.normal(0, sigma, 8000)
    x += cos_burst(8000, n_pre, 2000, 1e-3)
    f = hit_features(x, FS, 2e-4, pretrigger=n_pre).iloc[0]
    # relative standard error of an RMS from N samples ~ 1 / sqrt(2N) = 1 %: allow 5 sigma
    assert f.rms_noise_v == pytest.approx(sigma, rel=0.05)
    assert f.snr_db == pytest.approx(20 * np.log10(f.amplitude_v / sigma), rel=0.01)
    assert f.snr_db == pytest.approx(40.0, abs=0.5)


def test_clipped_flag() -> None:
    x = cos_burst(3000, 200, 1000, 1.0, period=50)
    clipped = np.clip(x, -0.6, 0.6)
    assert hit_features(clipped, FS, 0.1).iloc[0].clipped
    assert hit_features(clipped, FS, 0.1, clip_v=0.6).iloc[0].clipped
    assert not hit_features(x, FS, 0.1).iloc[0].clipped
    assert not hit_features(x, FS, 0.1, clip_v=1.5).iloc[0].clipped
    # coarsely quantised small signal: flat crests of 3+ equal samples, but only 20 steps high
    q = 1e-6
    small = np.round(cos_burst(3000, 200, 1000, 20 * q, period=100) / q) * q
    assert not hit_features(small, FS, 5 * q).iloc[0].clipped


def test_record_without_exceedance_and_scalar_helpers() -> None:
    x = np.zeros((2, 500))
    x[1, 100:200] = cos_burst(100, 0, 100, 1.0)
    f = hit_features(x, FS, 0.5)
    assert f.start_sample.tolist() == [-1, 100]
    assert np.isnan(f.energy_eu[0]) and np.isnan(f.amplitude_v[0]) and f.counts[0] == 0
    assert amplitude_db(1e-6) == pytest.approx(0.0)
    assert snr_db(np.array([1.0]), np.array([0.1]))[0] == pytest.approx(20.0)
    with pytest.raises(ParameterError, match="threshold_v"):
        hit_features(x, FS, 0.0)
    with pytest.raises(ParameterError, match="fs"):
        hit_features(x, -1.0, 0.5)


# ----------------------------------------------------------------------------- naive reference
def _naive(x: np.ndarray, fs: float, thr: float, hdt: float, pdt: float) -> dict[str, float]:
    """Straightforward one-record implementation of the same definitions (loops allowed)."""
    ex = np.flatnonzero(np.abs(x) >= thr)
    if len(ex) == 0:
        return {"start": -1}
    s, e = ex[0], ex[0]
    for a, b in itertools.pairwise(ex):
        if b - a > hdt:
            break
        e = b
    seg = x[s : e + 1]
    best, pk, last_new = -1.0, s, s
    for k in range(s, e + 1):
        if abs(x[k]) > best:
            if k - last_new > pdt and best >= 0:
                break
            best, pk, last_new = abs(x[k]), k, k
    up = x[s : e + 1] >= thr
    cnt = int(up[0]) + int(np.sum(up[1:] & ~up[:-1]))
    return {
        "start": s,
        "end": e,
        "peak": pk,
        "energy": np.sum(seg**2) / fs / EU_V2S,
        "ss": np.sum(np.abs(seg)) / fs,
        "counts": cnt,
    }


def test_vectorised_equals_naive_reference() -> None:
    rng = np.random.default_rng(42)
    n_rec, n_smp = 40, 3000
    lengths = rng.integers(500, n_smp + 1, n_rec)
    data = np.zeros((n_rec, n_smp))
    for i, ln in enumerate(lengths):  # build random bursty records
        t = np.arange(ln)
        on = rng.integers(50, ln // 2)
        env = np.where(t >= on, np.exp(-(t - on) / rng.uniform(30, 400)), 0.0)
        data[i, :ln] = rng.normal(0, 0.02, ln) + env * np.sin(2 * np.pi * t / rng.uniform(4, 30))
        data[i, :ln] += np.where(rng.random(ln) < 0.002, rng.normal(0, 0.5, ln), 0.0)
    thr = rng.uniform(0.05, 0.3, n_rec)
    hdt, pdt = 60e-6, 25e-6
    f = hit_features(data, FS, thr, lengths=lengths, hdt_s=hdt, pdt_s=pdt)
    for i in range(n_rec):
        ref = _naive(data[i, : lengths[i]], FS, thr[i], hdt * FS, pdt * FS)
        row = f.iloc[i]
        assert row.start_sample == ref["start"]
        if ref["start"] < 0:
            continue
        assert row.end_sample == ref["end"]
        assert row.peak_sample == ref["peak"]
        assert row.counts == ref["counts"]
        assert row.energy_eu == pytest.approx(ref["energy"], rel=1e-10)
        assert row.signal_strength_vs == pytest.approx(ref["ss"], rel=1e-10)


# ----------------------------------------------------------------------------- Vallen hardware
@pytest.fixture(scope="module")
def vallen():
    vae = pytest.importorskip("vallenae")
    with vae.io.PriDatabase(str(DATA / "sample.pridb")) as pri:
        hw = pri.read_hits()
    with vae.io.TraDatabase(str(DATA / "sample.tradb")) as tra:
        recs = list(tra.iread())
    return hw, recs


def test_features_match_vallen_hardware(vallen) -> None:
    hw, recs = vallen
    by_trai = {int(r.trai): r for r in recs}
    n = max(len(r.data) for r in recs)
    data = np.zeros((len(hw), n))
    lengths, thr = [], []
    for i, trai in enumerate(hw["trai"].astype(int)):
        r = by_trai[trai]
        data[i, : len(r.data)] = r.data
        lengths.append(len(r.data))
        thr.append(r.threshold)  # the threshold as stored with the waveform (TR units)
    fs = float(recs[0].samplerate)
    f = hit_features(data, fs, np.array(thr), lengths=lengths, pretrigger=500, hdt_s=400e-6)
    fi = hit_features(data, fs, np.array(thr), lengths=lengths, pretrigger=500, interpolate=True)
    dt = 1 / fs
    # energy: same definition, same samples -> agreement to 1e-5 (measured: 4e-6)
    np.testing.assert_allclose(f.energy_eu, hw.energy, rtol=1e-5)
    # amplitude: the hardware peak comes from its 10 MHz ADC, the waveform is stored at 5 MHz:
    # sampled peaks are up to 0.4 % low, the interpolated ones within 0.1 %
    ratio = f.amplitude_v.to_numpy() / hw.amplitude.to_numpy()
    assert np.all((ratio > 0.995) & (ratio <= 1.0 + 1e-6))
    np.testing.assert_allclose(fi.amplitude_v, hw.amplitude, rtol=1.5e-3)
    # signal strength: 0.03-0.04 % below ... the hardware's (measured)
    np.testing.assert_allclose(f.signal_strength_vs * 1e9, hw.signal_strength, rtol=6e-4)
    # duration and rise time: within one stored sample (the hardware times on a 0.1 us base)
    np.testing.assert_allclose(f.duration_s, hw.duration, atol=1.01 * dt)
    np.testing.assert_allclose(f.rise_time_s, hw.rise_time, atol=1.01 * dt)
    # counts without hysteresis: 0.8-2.3 % more than the hardware's
    c = f.counts.to_numpy() / hw.counts.to_numpy()
    assert np.all((c >= 1.0) & (c < 1.03))


def test_blocked_processing_equals_one_pass(monkeypatch) -> None:
    import aekit.features as feat

    rng = np.random.default_rng(5)
    n = 200_000
    x = rng.normal(0, 0.02, n)
    starts = np.sort(rng.choice(np.arange(1000, n - 3000, 3000), 40, replace=False))
    for s in starts:
        x[s : s + 2000] += np.exp(-np.arange(2000) / 300) * np.sin(np.arange(2000) * 0.7)
    # hit windows as in continuous detection, noise windows just before them, unsorted order
    order = rng.permutation(len(starts))
    w0, w1 = starts[order], starts[order] + 2500
    kw = {"noise_start": w0 - 500, "noise_stop": w0, "hdt_samples": 80.0, "pdt_samples": 40.0}
    one = feat.segment_features(x, FS, 0.2, w0, w1, interpolate=True, **kw)
    monkeypatch.setattr(feat, "_CHUNK", 4000)  # ~2 windows per block
    blocked = feat.segment_features(x, FS, 0.2, w0, w1, interpolate=True, **kw)
    for key, val in one.items():
        np.testing.assert_allclose(blocked[key], val, rtol=1e-12, err_msg=key)
    rec = x[: 190 * 1000].reshape(190, 1000)
    small = feat.hit_features(rec, FS, 0.2, hdt_s=50e-6)
    monkeypatch.setattr(feat, "_CHUNK", 1 << 40)
    whole = feat.hit_features(rec, FS, 0.2, hdt_s=50e-6)
    np.testing.assert_allclose(small.to_numpy(float), whole.to_numpy(float), rtol=1e-12)
