"""End to end: cdm.simulate (small N0) -> synthesize -> aekit.process -> compare with the truth.

Two burst shapes. The default (20 us linear rise) is the model; the near-abrupt one (0.5 us
rise) is the set-up of the picker benchmark (spec signals.md section 3: a decaying burst
with an abrupt onset), so there the onsets are held to the benchmark targets of the
default picker (issue 4: median/p90 <= 1.5/3 samples at 20 dB, <= 4/8 at 10 dB). With the
slow rise no picker can see the first microseconds under the noise; there the bound is
the recorder's own trigger: a picked onset must not lie after the first threshold
crossing (or before the arrival) by more than a few samples.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

import aekit
from aekit.synth import join_hits, synthesize

cdm = pytest.importorskip("cdm")
if not hasattr(cdm, "simulate") or not hasattr(cdm, "Params"):
    pytest.skip("cdm.simulate has not landed (issue 3)", allow_module_level=True)
batch = pytest.importorskip("aekit.batch", reason="aekit.process has not landed (issue 4)")

FS = 10e6
NS_PER_SAMPLE = 100


def _catalog() -> pd.DataFrame:
    params = dataclasses.replace(cdm.Params.preset("paper"), N0=40)
    return cdm.simulate(params, 0.1, seed=2026)


@pytest.fixture(scope="module", params=[20e-6, 0.5e-6], ids=["rise20us", "rise0.5us"])
def chain(request, tmp_path_factory):
    rise = request.param
    base = tmp_path_factory.mktemp(f"e2e{rise:g}")
    cat = _catalog()
    truth = synthesize(cat, base / "rec", seed=7, rise_s=rise, events_per_file=100)
    files = sorted((base / "rec").glob("*.tradb"))
    summary = batch.process(files, base / "out", progress=False)
    assert summary.n_failed == 0
    hits = aekit.read_table(base / "out" / "hits.parquet")
    j = join_hits(hits, truth)
    assert not j.duplicated(["file", "record"]).any()
    return rise, cat, truth, hits, j


@pytest.mark.slow
def test_hit_count_and_no_event_lost(chain):
    _, cat, truth, hits, j = chain
    meta = truth.attrs["metadata"]["derived"]
    sigma, thr = meta["noise_rms_v"], meta["threshold_v"]
    assert len(cat) > 150 and truth.recorded.sum() > 800
    # one hit per record, and every record found
    assert len(hits) == truth.recorded.sum() == len(j)
    assert (j.channel == j.channel_t).all()
    # no channel lost whose burst reaches the threshold by more than the noise
    strong = truth[truth.amplitude_v > thr + 5 * sigma]
    assert strong.recorded.all()
    assert set(zip(strong.file, strong.record, strict=True)) <= set(
        zip(j.file_t, j.record, strict=True))
    # every catalog event that reaches the threshold on some channel shows up
    assert set(truth.event_id[truth.recorded]) == set(j.event_id)


@pytest.mark.slow
def test_timing_chain_is_exact(chain):
    _, _, _, _, j = chain
    # onset_ns - arrival_ns must equal (onset_sample - arrival_sample) samples: read start_ns,
    # record starts and the ns conversion add nothing (1 ns from rounding each side)
    d = j.onset_error_ns - j.onset_error_samples * NS_PER_SAMPLE
    assert np.abs(d).max() <= 1.0
    assert (j.onset_s == (j.onset_ns - 0) / 1e9).all()  # acquisition start 0 ns


@pytest.mark.slow
def test_onsets_within_picker_error(chain):
    rise, _, _, _, j = chain
    j = j[j.overlaps == 0]
    err = (j.onset_sample - j.arrival_sample).to_numpy()
    snr = j.snr_db_t.to_numpy()
    assert np.isfinite(err).all()
    if rise < 1e-6:
        # picker benchmark set-up: targets at 20 dB for >= 20 dB, at 10 dB for 14-20 dB
        for lo, hi, med, p90 in [(20, 200, 1.5, 3.0), (13.9, 20, 4.0, 8.0)]:
            e = np.abs(err[(snr >= lo) & (snr < hi)])
            assert e.size > 50
            assert np.median(e) <= med and np.percentile(e, 90) <= p90, (lo, np.median(e))
    else:
        # the slow rise: after the arrival and not after the recorder's trigger (+ 8 samples)
        trig = ((j.trigger_ns - j.record_start_ns) / NS_PER_SAMPLE).to_numpy()
        late = trig - j.arrival_sample.to_numpy()
        assert (err >= -8).mean() >= 0.99
        assert (err <= late + 8).mean() >= 0.99
        hi = snr >= 40
        assert np.median(np.abs(err[hi])) <= 3.0


@pytest.mark.slow
def test_peak_amplitudes_within_the_noise(chain):
    rise, _, truth, _, j = chain
    meta = truth.attrs["metadata"]["derived"]
    sigma, lsb = meta["noise_rms_v"], meta["lsb_v"]
    j = j[(j.overlaps == 0) & ~j.clipped_t]
    d = j.amplitude_error_v.to_numpy()
    # max over a record of |A g_k + sigma n_k|: within 6.5 sigma of the noise-free sampled
    # peak (Gaussian tail over 4096 samples and ~1500 records < 1e-6), biased up by the
    # largest noise near the peak
    tol = 6.5 * sigma + lsb
    assert np.abs(d).max() < tol
    assert 0 < d.mean() < 2 * sigma
    # and the continuous peak (amplitude_v of the truth) within the sampling loss
    loss = (j.amplitude_v_t - j.peak_sampled_v) / j.amplitude_v_t
    worst = 1 - np.cos(np.pi * 150e3 / FS) + 0.5 / (rise * FS)  # crest between samples, slope
    assert (loss >= 0).all() and (loss < worst).all()
    # the recorded noise rms is the stated one (plus rounding), within 5 %
    want = np.hypot(sigma, lsb / np.sqrt(12))
    assert np.median(j.rms_noise_v) == pytest.approx(want, rel=0.05)
