"""The amplitude exponent of a synthetic recording is what the catalog implies.

Catalog: sizes s i.i.d. from D(s) = 1/s on 1..87 (the full-loading law of the model, spec
cdm.md section 4), amp_src = s. Theory for the recorded peak A = s G with a geometry factor
G independent of s (G = peak of the channel per unit source): its density is
D_A(a) = (1/a) P(a/K <= G <= a), i.e. exactly 1/a for a in [max G, K min G] and steeper or
flatter only where spreading smears the two cutoffs. So:

1. the source amplitudes fit exponent 1 (discrete truncated MLE on 1..87);
2. the recorded peaks, corrected for the known geometry, give the sources back: exponent 1;
3. the raw maximum-channel peaks fit exponent 1 inside [max G, K min G].
What the raw peaks give over their whole range is measured in benchmarks/bench_synth.py
and reported in docs/synth.md (not assumed here).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import brentq

from aekit.synth import synthesize

K = 87


def fit_discrete(x: np.ndarray, lo: int, hi: int) -> tuple[float, float]:
    """Truncated discrete power-law MLE on lo..hi: (alpha, sigma from the Fisher information)."""
    k = np.arange(lo, hi + 1, dtype=float)
    lk, target = np.log(k), np.mean(np.log(x))

    def moments(a):
        w = np.exp(-a * lk - np.max(-a * lk))
        w /= w.sum()
        m = (w * lk).sum()
        return m, (w * (lk - m) ** 2).sum()

    a = brentq(lambda a: moments(a)[0] - target, -10, 10, xtol=1e-12)
    return a, 1 / np.sqrt(len(x) * moments(a)[1])


def fit_continuous(x: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """Truncated continuous power-law MLE on [lo, hi] (any real alpha): (alpha, sigma)."""
    u, L = np.log(x / lo), np.log(hi / lo)
    target = u.mean()

    def moments(b):  # mean and variance of u under density ~ exp(-b u) on [0, L]
        if abs(b * L) < 1e-6:
            return L / 2, L * L / 12
        e = np.expm1(b * L)
        return 1 / b - L / e, 1 / b**2 - L * L * (e + 1) / e**2

    b = brentq(lambda b: moments(b)[0] - target, -50 / L, 50 / L, xtol=1e-12)
    return 1 + b, 1 / np.sqrt(len(x) * moments(b)[1])


def power_law_fit(x, lo, hi, discrete):
    """The small truncated MLE above (aekit.fit_power_law is cross-checked against it below)."""
    return (fit_discrete if discrete else fit_continuous)(x, lo, hi)


def test_small_mle_recovers_known_exponents():
    rng = np.random.default_rng(1)
    p = np.arange(1, K + 1) ** -1.3
    s = rng.choice(np.arange(1, K + 1), size=20000, p=p / p.sum())
    a, sd = fit_discrete(s, 1, K)
    assert abs(a - 1.3) < 4 * sd and 0.004 < sd < 0.01
    # continuous 1/x on [1, 100]: log-uniform; sigma = sqrt(12) / (ln 100 sqrt(n))
    x = np.exp(rng.uniform(0, np.log(100), 20000))
    a, sd = fit_continuous(x, 1, 100)
    assert abs(a - 1) < 4 * sd
    assert sd == pytest.approx(np.sqrt(12) / np.log(100) / np.sqrt(20000), rel=1e-3)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    n = 5000
    rng = np.random.default_rng(2026)
    p = 1.0 / np.arange(1, K + 1)
    s = rng.choice(np.arange(1, K + 1), size=n, p=p / p.sum())
    r, ph = 0.07 * np.sqrt(rng.random(n)), 2 * np.pi * rng.random(n)
    cat = pd.DataFrame({"event_id": np.arange(n), "time_s": np.sort(rng.random(n)) * 600,
                        "s": s, "amp_src": s.astype(float), "x_m": r * np.cos(ph),
                        "y_m": r * np.sin(ph), "z_m": 0.1 * rng.random(n)})
    # short records: the peak (20 us after the arrival) is inside 512 samples after 128 of
    # pretrigger, and the test needs no more of the waveform
    truth = synthesize(cat, tmp_path_factory.mktemp("exp"), seed=5, record_samples=512,
                       pretrigger_samples=128)
    return cat, truth


@pytest.mark.slow
def test_source_and_corrected_amplitudes_fit_exponent_one(recording):
    cat, truth = recording
    a, sd = power_law_fit(cat["amp_src"].to_numpy(), 1, K, discrete=True)
    assert abs(a - 1) < 3 * sd
    d = truth.attrs["metadata"]["derived"]
    cfg = truth.attrs["metadata"]["synth"]
    assert truth.recorded.groupby(truth.event_id).any().all()  # every event is recorded
    # records without a second burst in them (independent of s: no bias) and not clipped
    rec = truth[truth.recorded & (truth.overlaps == 0) & ~truth.clipped]
    best = rec.loc[rec.groupby("event_id")["peak_recorded_v"].idxmax()]
    assert len(best) > 0.95 * len(cat)
    r = np.maximum(best.distance_m, cfg["min_distance_m"])
    g = (cfg["ref_distance_m"] / r) * np.exp(-cfg["kappa_per_m"] * (r - cfg["ref_distance_m"]))
    corrected = best.peak_recorded_v / (cfg["ref_amplitude_v"] * g)
    # the recording gives the sources back: to within noise and the sampling loss (< 0.4 %)
    err = corrected - best.amp_src
    assert np.abs(err).max() < 0.004 * best.amp_src.max() + 6 * d["noise_rms_v"] / 1e-4 / g.min()
    k = np.clip(np.rint(corrected), 1, K).astype(int)
    assert (k == best.amp_src).mean() > 0.95
    a2, sd2 = power_law_fit(k, 1, K, discrete=True)
    assert abs(a2 - 1) < 3 * sd2


@pytest.mark.slow
def test_raw_max_channel_peaks_fit_one_between_the_smeared_cutoffs(recording):
    _, truth = recording
    cfg = truth.attrs["metadata"]["synth"]
    rec = truth[truth.recorded & (truth.overlaps == 0) & ~truth.clipped]
    best = rec.loc[rec.groupby("event_id")["peak_recorded_v"].idxmax()]
    # geometry factor of the strongest channel of each event (per unit source, in volts)
    all_g = truth.amplitude_v / truth.amp_src
    g_max = all_g.groupby(truth.event_id).max()
    lo, hi = 1.02 * g_max.max(), 0.98 * K * g_max.min()
    assert hi / lo > 3  # the window the theory guarantees is wide enough to fit
    x = best.peak_recorded_v.to_numpy()
    x = x[(x >= lo) & (x <= hi)]
    assert x.size > 1000
    a, sd = power_law_fit(x, lo, hi, discrete=False)
    assert abs(a - 1) < 3 * sd
    assert sd < 0.08
    # sanity of the set-up: a unit source at the reference distance has ref_amplitude_v
    assert cfg["ref_amplitude_v"] == pytest.approx(1e-4)


def test_aekit_fit_power_law_agrees_with_the_small_mle():
    fit = pytest.importorskip("aekit.fit")
    if not hasattr(fit, "fit_power_law"):
        pytest.skip("aekit.fit_power_law has not landed (issue 6)")
    rng = np.random.default_rng(4)
    p = 1.0 / np.arange(1, K + 1)
    s = rng.choice(np.arange(1, K + 1), size=4000, p=p / p.sum())
    x = np.exp(rng.uniform(0, np.log(50), 4000))
    for data, lo, hi, disc in ((s, 1, K, True), (x, 1.0, 50.0, False)):
        mine = power_law_fit(data, lo, hi, disc)
        r = fit.fit_power_law(np.asarray(data, float), discrete=disc, xmin=lo, xmax=hi)
        assert float(r.alpha) == pytest.approx(mine[0], abs=1e-4)
        assert float(r.sigma) == pytest.approx(mine[1], rel=0.05)
