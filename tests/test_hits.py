"""detect_hits: triggered records (Vallen sample data), HDT/HLT detection in continuous traces."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import obspy
import pytest
from obspy.core.util import AttribDict

from aekit.errors import InputError, ParameterError
from aekit.hits import HIT_COLUMNS, detect_hits, hit_chain

DATA = Path(__file__).parent / "data" / "vallen"
FS = 1e6


def cos_burst(x: np.ndarray, start: int, length: int, amp: float, period: int = 10) -> None:
    """Add a constant-amplitude cosine burst, crest first, to ``x`` in place."""
    x[start : start + length] += amp * np.cos(2 * np.pi * np.arange(length) / period)


def trace(x: np.ndarray, fs: float, start_ns: int = 0, **aekit) -> obspy.Trace:
    tr = obspy.Trace(np.asarray(x, dtype=np.float64))
    tr.stats.sampling_rate = fs
    tr.stats.starttime = obspy.UTCDateTime(ns=start_ns)
    meta = {
        "file": "mem",
        "channel": 1,
        "record": -1,
        "layout": "continuous",
        "pretrigger": 0,
        "threshold_v": float("nan"),
        "start_ns": start_ns,
        "t0_ns": start_ns,
    }
    meta.update(aekit)
    tr.stats.aekit = AttribDict(meta)
    return tr


# ----------------------------------------------------------------------------- triggered
@pytest.fixture(scope="module")
def vallen_stream():
    vae = pytest.importorskip("vallenae")
    with vae.io.PriDatabase(str(DATA / "sample.pridb")) as pri:
        hw = pri.read_hits()
    st = obspy.Stream()
    with vae.io.TraDatabase(str(DATA / "sample.tradb")) as tra:
        for r in tra.iread():
            # record start = trigger time minus the pretrigger; Time is s since acquisition start
            start_ns = round(r.time * 1e9) - round(r.pretrigger * 1e9 / r.samplerate)
            st.append(
                trace(
                    r.data,
                    r.samplerate,
                    start_ns,
                    file="sample.tradb",
                    channel=int(r.channel),
                    record=int(r.trai),
                    layout="triggered",
                    pretrigger=int(r.pretrigger),
                    threshold_v=float(r.threshold),
                    t0_ns=0,
                )
            )
    return hw, st


def test_triggered_records_vallen(vallen_stream) -> None:
    hw, st = vallen_stream
    hits = detect_hits(st, picker="exceedance")
    assert list(hits.columns) == HIT_COLUMNS
    assert len(hits) == 4
    hw = hw.set_index("trai").loc[hits["record"]]
    # one stored sample = 200 ns: the hardware triggers on its finer 10 MHz / 0.09 uV ADC
    hw_ns = np.rint(hw["time"].to_numpy() * 1e9).astype(np.int64)
    assert np.all(np.abs(hits["onset_ns"].to_numpy() - hw_ns) <= 200)
    np.testing.assert_allclose(hits["onset_s"], hw["time"], atol=2.1e-7)  # t0_ns = 0
    assert hits["onset_ns"].is_monotonic_increasing
    np.testing.assert_array_equal(hits["channel"], hw["channel"])
    np.testing.assert_allclose(hits["energy_eu"], hw["energy"], rtol=1e-5)
    np.testing.assert_allclose(hits["duration_s"], hw["duration"], atol=2.1e-7)
    assert (hits["picker"] == "exceedance").all() and hits["pick_quality"].isna().all()
    # noise from the 500 pretrigger samples: a few uV, far below the 100 uV threshold
    assert hits["rms_noise_v"].between(2e-6, 2e-5).all()
    np.testing.assert_allclose(hits["snr_db"], 20 * np.log10(hits.amplitude_v / hits.rms_noise_v))


def test_triggered_with_registered_picker(vallen_stream) -> None:
    pickers = pytest.importorskip("aekit.pickers")
    _, st = vallen_stream
    hits = detect_hits(st)
    # interface only (the pickers' accuracy is tested in their own module): every row names
    # the picker that set its onset, onsets lie inside the records, ns follow the samples
    assert hits["picker"].isin([pickers.DEFAULT_PICKER, "exceedance"]).all()
    q = hits["pick_quality"]
    assert (q.isna() | q.between(0, 1)).all()
    assert hits["onset_sample"].between(0, 96_256).all()
    by_record = {tr.stats.aekit.record: tr.stats.aekit.start_ns for tr in st}
    start = hits["record"].map(by_record).to_numpy(np.int64)
    expect = start + np.rint(hits["onset_sample"].to_numpy() * 200).astype(np.int64)  # 5 MHz
    np.testing.assert_array_equal(hits["onset_ns"], expect)


def test_record_below_threshold_gives_no_hit() -> None:
    x = np.zeros(2000)
    cos_burst(x, 300, 500, 1e-3)
    quiet = np.random.default_rng(0).normal(0, 1e-6, 2000)
    st = obspy.Stream(
        [
            trace(x, FS, 0, layout="triggered", record=1, pretrigger=300, threshold_v=1e-4),
            trace(quiet, FS, 10**9, layout="triggered", record=2, pretrigger=300, threshold_v=1e-4),
        ]
    )
    hits = detect_hits(st, picker="exceedance")
    assert hits["record"].tolist() == [1]
    assert hits["onset_sample"].tolist() == [300.0]


def test_onset_ns_exact_at_10mhz_near_today() -> None:
    start = 1_797_000_000_123_456_700  # 2026 in ns: float seconds would be 240 ns coarse here
    x = np.zeros(4096)
    cos_burst(x, 1234, 500, 1e-2)
    tr = trace(
        x,
        10e6,
        start,
        layout="triggered",
        record=7,
        pretrigger=1000,
        threshold_v=1e-3,
        t0_ns=start - 5_000_000_000,
    )
    hits = detect_hits(obspy.Stream([tr]), picker="exceedance")
    assert hits["onset_ns"].iloc[0] == start + 1234 * 100
    assert hits["onset_s"].iloc[0] == pytest.approx(5.0 + 123.4e-6, abs=1e-9)


# ----------------------------------------------------------------------------- continuous
def _reference_chain(pos: np.ndarray, hdt: float, lockout: float) -> list[tuple[int, int]]:
    """Sequential definition: open, extend while gaps <= HDT, then skip the lockout."""
    out, i = [], 0
    while i < len(pos):
        j = i
        while j + 1 < len(pos) and pos[j + 1] - pos[j] <= hdt:
            j += 1
        out.append((i, j))
        i = int(np.searchsorted(pos, pos[j] + lockout, side="left"))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_hit_chain_equals_sequential_definition(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pos = np.unique(rng.integers(0, 200_000, rng.integers(1, 3000)))
    hdt, lockout = float(rng.uniform(5, 200)), float(rng.uniform(5, 2000))
    first, last = hit_chain(pos, hdt, hdt + lockout)
    ref = _reference_chain(pos, hdt, hdt + lockout)
    assert list(zip(first.tolist(), last.tolist(), strict=True)) == ref


def test_continuous_hdt_and_lockout_known_answers() -> None:
    x = np.zeros(50_000)
    cos_burst(x, 10_000, 300, 1e-2)  # A: last exceedance 10_299, re-armed at 10_899
    cos_burst(x, 10_600, 100, 1e-2)  # B: entirely inside A's lockout -> ignored
    cos_burst(
        x, 10_800, 300, 1e-2
    )  # C: starts blind; a hit opens at its first exceedance >= 10_899
    cos_burst(x, 20_000, 200, 1e-2)  # D: two parts 60 samples apart (< HDT) -> one hit
    cos_burst(x, 20_260, 140, 1e-2)
    cos_burst(x, 30_000, 200, 1e-2)  # E: second part 151 samples later (> HDT) but in lockout
    cos_burst(x, 30_350, 100, 1e-2)
    st = obspy.Stream([trace(x, FS, 0, threshold_v=5e-3)])
    hits = detect_hits(st, picker="exceedance", hdt_s=100e-6, hlt_s=500e-6, pdt_s=None)
    assert hits["onset_sample"].tolist() == [10_000, 10_899, 20_000, 30_000]
    assert hits["duration_s"].tolist() == pytest.approx([299e-6, 200e-6, 399e-6, 199e-6])
    assert (hits["record"] == -1).all() and (hits["counts"] > 0).all()
    # no lockout: B and E's second part become hits of their own, C opens at its start
    free = detect_hits(st, picker="exceedance", hdt_s=100e-6, hlt_s=1e-9, pdt_s=None)
    assert free["onset_sample"].tolist() == [10_000, 10_600, 10_800, 20_000, 30_000, 30_350]


def test_continuous_noise_threshold_and_channels() -> None:
    rng = np.random.default_rng(3)
    sigma = 1e-5
    st = obspy.Stream()
    for ch, at in ((1, 40_000), (2, 40_030)):
        x = rng.normal(0, sigma, 100_000)
        cos_burst(x, at, 2000, 1e-3, period=7)
        tr = obspy.Trace(x)  # plain ObsPy trace: no stats.aekit
        tr.stats.sampling_rate = FS
        tr.stats.channel = f"HN{ch}"
        st.append(tr)
    hits = detect_hits(st, picker="exceedance", threshold_db=40.0)  # 100 uV = 10 sigma
    assert hits["channel"].tolist() == [1, 2]
    assert hits["onset_sample"].tolist() == [40_000, 40_030]
    assert hits["threshold_v"].tolist() == pytest.approx([1e-4, 1e-4])
    assert hits["rms_noise_v"].tolist() == pytest.approx([sigma, sigma], rel=0.2)
    # automatic threshold: 6 robust sigma; 2000 x 2 noise samples at 6 sigma -> no false hit
    auto = detect_hits(st, picker="exceedance")
    assert len(auto) == 2
    assert auto["threshold_v"].tolist() == pytest.approx([6 * sigma] * 2, rel=0.05)


def test_empty_stream_and_bad_parameters() -> None:
    empty = detect_hits(obspy.Stream(), picker="exceedance")
    assert list(empty.columns) == HIT_COLUMNS and len(empty) == 0
    st = obspy.Stream([trace(np.zeros(100), FS, 0, threshold_v=1.0)])
    assert len(detect_hits(st, picker="exceedance")) == 0
    with pytest.raises(ParameterError, match="hdt_s"):
        detect_hits(st, hdt_s=0)
    with pytest.raises(ParameterError, match="threshold_v"):
        detect_hits(st, threshold_v=-1.0)
    x = np.zeros(100)
    x[42] = np.nan
    with pytest.raises(InputError, match="non-finite sample at index 42"):
        detect_hits(obspy.Stream([trace(x, FS, 0, threshold_v=1.0)]))


def test_automatic_threshold_of_a_record_without_pretrigger() -> None:
    rng = np.random.default_rng(11)
    sigma = 2e-5
    x = rng.normal(0, sigma, 8192)
    t = np.arange(8192 - 600)
    x[600:] += 5e-3 * np.exp(-t / 3000) * np.sin(2 * np.pi * t / 9)  # burst fills most samples
    tr = trace(x, FS, 0, layout="triggered", record=3)  # no pretrigger, no threshold known
    hits = detect_hits(obspy.Stream([tr]), picker="exceedance")
    # 6 sigma from the quietest block (biased ~15 % low: the minimum of 32 estimates with
    # ~7 % scatter each; measured 0.85 on pure noise); the whole-record MAD is 50x larger here
    assert 0.7 * 6 * sigma < hits["threshold_v"].iloc[0] < 1.05 * 6 * sigma
    assert hits["onset_sample"].iloc[0] == pytest.approx(600, abs=3)
