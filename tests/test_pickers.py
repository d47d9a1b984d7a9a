"""Onset pickers on synthetic bursts with known fractional onsets (spec set-up).

150 kHz burst, tau 100 us, fs 10 MHz, 4096-sample records, white noise, SNR = 20 log10(peak /
noise rms), onsets uniform in [1792, 2304). Bounds are the values measured with
benchmarks/bench_pickers.py (docs/pickers.md) plus a margin for 200 instead of 1000 records
(the sampling spread of a median of 200 is ~7 % of the spread of the errors).
"""

from __future__ import annotations

import numpy as np
import pytest

import aekit
from aekit.errors import ParameterError
from aekit.pickers import DEFAULT_PICKER, PICKERS, Pick, pick, synthetic_burst

FS = 10e6
N = 4096
M = 200
SNRS = (40, 20, 10, 6, 3)

# (median, p90, max missed fraction) where a picker works; ("fail", min missed) where it must
# fail by returning NaN. Every picker at every SNR. Measured (1000 records): docs/pickers.md.
EXPECT = {
    "threshold": {40: (0.7, 0.9, 0.0), 20: (6.5, 8.0, 0.02), 10: (80, 400, 0.4),
                  6: ("fail", 0.7), 3: ("fail", 0.8)},
    "stalta": {40: (1.5, 1.8, 0.0), 20: (9.0, 10.0, 0.0), 10: (30, 55, 0.05),
               6: ("fail", 0.6), 3: ("fail", 0.9)},
    "recursive_stalta": {40: (1.2, 1.4, 0.0), 20: (7.5, 8.5, 0.0), 10: (21, 27, 0.05),
                         6: ("fail", 0.7), 3: ("fail", 0.9)},
    "aic": {40: (0.65, 1.0, 0.0), 20: (2.6, 3.8, 0.0), 10: (5.2, 25, 0.02), 6: (9.5, 150, 0.05),
            3: (40, 700, 0.4)},
    "hinkley": {40: (2.2, 2.6, 0.0), 20: (2.8, 20, 0.05), 10: ("fail", 0.9), 6: ("fail", 0.9),
                3: ("fail", 0.9)},
    "energy_ratio": {40: (2.7, 9.5, 0.0), 20: (2.9, 9.5, 0.0), 10: (5.5, 13, 0.05),
                     6: (8.0, 20, 0.35), 3: ("fail", 0.6)},
    "modified_energy_ratio": {40: (2.0, 2.5, 0.0), 20: (6.5, 8.5, 0.0), 10: (12, 18, 0.05),
                              6: (14, 25, 0.6), 3: ("fail", 0.8)},
    # the spec's targets for the default picker, and tighter measured bounds
    "two_step": {40: (0.3, 0.6, 0.0), 20: (0.8, 1.8, 0.0), 10: (1.8, 5.0, 0.01),
                 6: (3.0, 12.0, 0.02), 3: (5.5, 45.0, 0.05)},
}
TARGETS = {20: (1.5, 3.0, 0.0), 10: (4.0, 8.0, 0.0), 6: (5.0, 12.0, 0.0), 3: (np.inf, 60.0, 0.1)}


@pytest.fixture(scope="module")
def records():
    rng = np.random.default_rng(20261214)
    out = {}
    for snr in SNRS:
        on = rng.uniform(1792, 2304, M)
        out[snr] = (on, synthetic_burst(N, FS, on, snr, rng))
    return out


@pytest.fixture(scope="module")
def picks(records):
    return {(name, snr): pick(x, FS, name) for name in PICKERS for snr, (_, x) in records.items()}


def _stats(err: np.ndarray) -> tuple[float, float, float]:
    miss = float(np.mean(np.isnan(err)))
    e = np.abs(err[~np.isnan(err)])
    if e.size == 0:
        return np.nan, np.nan, miss
    return float(np.median(e)), float(np.percentile(e, 90)), miss


CASES = [(name, snr) for name, per in EXPECT.items() for snr in per]


@pytest.mark.parametrize(("name", "snr"), CASES)
def test_picker_accuracy_or_failure(records, picks, name, snr):
    on, _ = records[snr]
    p = picks[(name, snr)]
    med, p90, miss = _stats(p.onset - on)
    exp = EXPECT[name][snr]
    if exp[0] == "fail":
        assert miss >= exp[1], f"{name} at {snr} dB should miss >= {exp[1]:.0%}, missed {miss:.0%}"
    else:
        bmed, bp90, bmiss = exp
        assert miss <= bmiss, f"{name} {snr} dB missed {miss:.1%}"
        assert med <= bmed, f"{name} {snr} dB median {med:.2f} > {bmed}"
        assert p90 <= bp90, f"{name} {snr} dB p90 {p90:.2f} > {bp90}"


@pytest.mark.parametrize("snr", sorted(TARGETS))
def test_default_picker_meets_spec_targets(records, picks, snr):
    on, _ = records[snr]
    med, p90, miss = _stats(picks[(DEFAULT_PICKER, snr)].onset - on)
    bmed, bp90, bmiss = TARGETS[snr]
    assert med <= bmed and p90 <= bp90 and miss <= bmiss, (med, p90, miss)


def test_two_step_is_sub_sample_at_high_snr(records, picks):
    on, _ = records[40]
    err = np.abs(picks[("two_step", 40)].onset - on)
    # an integer pick has |error| uniform on [0, 0.5] at best: median 0.25
    assert np.median(err) < 0.25


@pytest.mark.parametrize("name", list(PICKERS))
def test_never_a_silent_edge_pick(picks, name):
    """Onsets are mid-record: a finite pick within 40 samples of an edge would be an edge pick."""
    for snr in SNRS:
        o = picks[(name, snr)].onset
        o = o[np.isfinite(o)]
        assert not np.any((o < 40) | (o > N - 40)), (name, snr)


@pytest.mark.parametrize("name", list(PICKERS))
def test_quality_range_and_nan_means_zero(picks, name):
    for snr in SNRS:
        p = picks[(name, snr)]
        assert np.all((p.quality >= 0) & (p.quality <= 1))
        assert np.all(p.quality[np.isnan(p.onset)] == 0)


@pytest.mark.parametrize("name", list(PICKERS))
def test_quality_falls_with_snr(picks, name):
    q40 = np.mean(picks[(name, 40)].quality)
    q3 = np.mean(picks[(name, 3)].quality)
    assert q40 > q3


@pytest.mark.parametrize("name", list(PICKERS))
def test_noise_only_records_give_nan(name):
    x = np.random.default_rng(7).standard_normal((300, N))
    p = pick(x, FS, name)
    # measured false-pick rates 0-0.6 %; 2 % bounds them with binomial margin on 300 records
    assert np.mean(np.isfinite(p.onset)) <= 0.02


@pytest.mark.parametrize("name", list(PICKERS))
def test_burst_that_began_before_the_record_gives_nan(name):
    rng = np.random.default_rng(8)
    x = synthetic_burst(N, FS, np.full(50, -300.0), 20, rng)
    p = pick(x, FS, name)
    assert np.mean(np.isnan(p.onset)) >= 0.95


def test_two_step_rejects_a_burst_at_the_very_end():
    rng = np.random.default_rng(9)
    x = synthetic_burst(N, FS, np.full(50, N - 96.5), 20, rng)
    assert np.mean(np.isnan(pick(x, FS, "two_step").onset)) >= 0.9


@pytest.mark.parametrize("name", list(PICKERS))
def test_bad_rows_give_nan_and_do_not_spoil_others(name):
    rng = np.random.default_rng(10)
    x = synthetic_burst(N, FS, np.array([2000.3, 2000.3, 2000.3, 2000.3]), 30, rng)
    x[1, 100] = np.nan
    x[2, :] = 0.5  # constant
    x[3, 50] = np.inf
    p = pick(x, FS, name)
    assert np.isnan(p.onset[1:]).all() and (p.quality[1:] == 0).all()
    assert abs(p.onset[0] - 2000.3) < 10


@pytest.mark.parametrize("name", list(PICKERS))
def test_one_record_equals_row_of_many(records, name):
    _, x = records[20]
    many = pick(x[:5], FS, name)
    one = pick(x[2], FS, name)
    assert isinstance(one, Pick) and isinstance(one.onset, float)
    np.testing.assert_equal(one.onset, many.onset[2])
    np.testing.assert_equal(one.quality, many.quality[2])


@pytest.mark.parametrize(("fs", "n"), [(1e6, 1024), (2e6, 2048), (5e6, 4096)])
def test_two_step_at_other_sampling_rates(fs, n):
    rng = np.random.default_rng(11)
    on = rng.uniform(n / 2 - 100, n / 2 + 100, 200)
    for snr, (bmed, bp90) in {40: (0.4, 0.8), 20: (0.6, 1.5)}.items():
        med, p90, miss = _stats(pick(synthetic_burst(n, fs, on, snr, rng), fs).onset - on)
        assert miss <= 0.02 and med <= bmed and p90 <= bp90, (fs, snr, med, p90, miss)


def test_two_step_calibration_for_another_burst_shape():
    """A burst with a 20 us rise: the default calibration is late, its own calibration is not."""
    rng = np.random.default_rng(12)
    on = rng.uniform(1900, 2100, 200)
    x = synthetic_burst(N, FS, on, 40, rng, rise=20e-6)
    default = np.median(np.abs(pick(x, FS).onset - on))
    own = np.median(np.abs(pick(x, FS, burst={"rise": 20e-6}).onset - on))
    assert default > 3.0  # measured 5.0: the reference calibration does not fit this shape
    assert own < 1.0  # measured 0.6


def test_linear_rise_shape_is_the_synthesizers_burst():
    from aekit.pickers import burst_shape
    from aekit.synth.waveforms import BurstShape, burst

    fs = 5e6
    t = np.arange(-50, 2000) - 0.37  # samples since the arrival, fractional
    want = np.where(t > 0, burst(t, BurstShape(150e3, 20e-6, 100e-6, fs)), 0.0)
    got = burst_shape(t / fs, 150e3, 100e-6, 20e-6, rise_kind="linear")
    assert np.max(np.abs(got - want)) < 1e-12
    dense = burst_shape(np.linspace(0, 60e-6, 60001), 150e3, 100e-6, 20e-6, rise_kind="linear")
    assert np.argmax(np.abs(dense)) == 20000 and np.max(np.abs(dense)) == 1.0  # crest at rise
    with pytest.raises(ParameterError, match="rise_kind"):
        burst_shape(t / fs, rise=20e-6, rise_kind="cubic")
    with pytest.raises(ParameterError, match="rise_kind"):
        pick(np.zeros((1, 4096)), FS, burst={"rise": 20e-6, "rise_kind": "cubic"})


@pytest.mark.parametrize("snr", [25, 30, 45, 60])
def test_two_step_calibrated_on_the_synthesizers_linear_rise(snr):
    """aekit.synthesize's bursts (20 us linear rise, 5 MHz): their own calibration is unbiased.

    benchmarks/bench_rise.py (400 records per SNR): medians +0.06, +0.03, +0.01, -0.01 us at
    25, 30, 45, 60 dB with rise_kind="linear", against +1.22 and +1.25 us at 25 and 30 dB with
    the exponential rise of the same initial slope. Around 35-40 dB the picks switch between two
    modes (~1.3 us apart), so those SNRs are not tested on the median.
    """
    from aekit.synth.waveforms import BurstShape, burst

    fs, n = 5e6, 2048
    rng = np.random.default_rng(snr)
    on = rng.uniform(500, 530, 200)
    t = np.arange(n)[None, :] - on[:, None]
    x = np.where(t > 0, burst(t, BurstShape(150e3, 20e-6, 100e-6, fs)), 0.0)
    x = x + 10 ** (-snr / 20) * rng.standard_normal(x.shape)
    shape = {"f0": 150e3, "tau": 100e-6, "rise": 20e-6}
    lin = (pick(x, fs, burst={**shape, "rise_kind": "linear"}).onset - on) / fs * 1e6
    exp = (pick(x, fs, burst=shape).onset - on) / fs * 1e6
    assert np.isfinite(lin).all()
    assert abs(np.median(lin)) < 0.1  # us; 0.5 sample at 5 MHz
    if snr <= 30:
        assert np.median(exp) > 0.8  # the exponential-rise calibration picks these late


def test_two_step_corrections_order(records):
    on, x = records[10]
    raw = np.nanmedian(pick(x, FS, correction="none").onset - on)
    const = np.nanmedian(pick(x, FS, correction="constant").onset - on)
    cal = np.nanmedian(pick(x, FS).onset - on)
    assert raw > const > cal - 0.5  # the uncorrected pick is late; the calibration removes it
    assert abs(cal) < 1.0


def test_pick_errors():
    x = np.zeros(N)
    with pytest.raises(ParameterError, match="unknown picker"):
        pick(x, FS, "nope")
    with pytest.raises(ParameterError, match="unknown option"):
        pick(x, FS, "aic", sta_s=1.0)
    with pytest.raises(ParameterError, match="fs"):
        pick(x, 0.0)
    with pytest.raises(ParameterError, match="1-D"):
        pick(np.zeros((2, 2, 2)), FS)
    with pytest.raises(ParameterError, match="samples per record"):
        pick(np.zeros(4), FS)
    with pytest.raises(ParameterError, match="window_s"):
        pick(np.zeros(100), FS, "two_step")
    with pytest.raises(ParameterError, match="Nyquist"):
        pick(np.zeros(4096), 500e3, "two_step")
    with pytest.raises(ParameterError, match="k_sigma"):
        pick(x, FS, "threshold", k_sigma=-1)


@pytest.mark.parametrize("name", list(PICKERS))
def test_no_records_give_empty_arrays(name):
    p = pick(np.zeros((0, N)), FS, name)
    assert p.onset.shape == (0,) and p.quality.shape == (0,)


def test_lazy_export_and_names():
    assert aekit.pick is pick
    assert DEFAULT_PICKER in PICKERS
    for name in ("threshold", "stalta", "recursive_stalta", "aic", "hinkley", "energy_ratio",
                 "two_step"):
        assert name in PICKERS


def test_synthetic_burst_properties():
    rng = np.random.default_rng(13)
    clean = synthetic_burst(N, FS, [1000.25, 2000.75], None, rng)
    assert clean.shape == (2, N)
    # the sampled peak misses the true unit peak by at most 1 - cos(pi f0 / fs) = 0.11 %
    assert np.all(np.abs(clean).max(axis=1) <= 1.0)
    assert np.all(np.abs(clean).max(axis=1) >= 1.0 - (1.0 - np.cos(np.pi * 150e3 / FS)))
    assert np.all(clean[0, :1001] == 0) and clean[0, 1001] != 0
    assert np.all(clean[1, :2001] == 0) and clean[1, 2001] != 0
    noisy = synthetic_burst(N, FS, 3000.0, 20.0, np.random.default_rng(1))
    again = synthetic_burst(N, FS, 3000.0, 20.0, np.random.default_rng(1))
    np.testing.assert_array_equal(noisy, again)
    sigma = np.std(noisy[:2900])
    assert abs(sigma / 0.1 - 1) < 3.5 / np.sqrt(2 * 2900)  # 3.5 sigma of the rms estimate
    with pytest.raises(ParameterError):
        synthetic_burst(1, FS, 0.0, 20.0, rng)


def test_two_step_picks_the_first_arrival_not_the_loudest():
    """A weak first wave (26 dB over the noise) 300 samples before one 26 dB louder."""
    rng = np.random.default_rng(14)
    m = 100
    weak = synthetic_burst(N, FS, np.full(m, 1500.4), None, rng, amplitude=0.05)
    strong = synthetic_burst(N, FS, np.full(m, 1800.0), None, rng, amplitude=1.0)
    x = weak + strong + 0.0025 * rng.standard_normal((m, N))
    on = pick(x, FS).onset
    assert np.mean(np.abs(on - 1500.4) < 3) >= 0.95


def test_real_pencil_lead_breaks_picked_before_the_hardware_trigger():
    """Vallen steel-plate records: the recorder triggered at sample 500 (100 uV threshold); the
    first arrival starts a few samples earlier. Record 3 has a weak first wave (~0.4 mV) before a
    ~20 mV one 300 samples later: the first arrival must be picked."""
    from pathlib import Path

    st = aekit.read(Path(__file__).parent / "data" / "vallen" / "sample.tradb")
    for tr in st:
        p = pick(tr.data, tr.stats.sampling_rate)
        assert 470 < p.onset <= 501 and p.quality > 0.5, (tr.stats.aekit.record, p)


@pytest.mark.parametrize("name", list(PICKERS))
@pytest.mark.parametrize("scale", [1e-7, 1e6])
def test_onsets_do_not_depend_on_the_volt_scale(records, name, scale):
    """Real AE data are microvolts: no absolute floor may change a pick."""
    _, x = records[20]
    a = pick(x[:40], FS, name)
    b = pick(x[:40] * scale, FS, name)
    np.testing.assert_allclose(b.onset, a.onset, rtol=0, atol=1e-6, equal_nan=True)


@pytest.mark.parametrize("name", list(PICKERS))
def test_onsets_move_with_the_record_window(name):
    """Cropping 300 samples off the start moves every onset by exactly 300 samples."""
    rng = np.random.default_rng(15)
    long = synthetic_burst(N + 300, FS, rng.uniform(2100, 2600, 40), 20, rng)
    a = pick(long[:, :N], FS, name).onset
    b = pick(long[:, 300:], FS, name).onset
    both = np.isfinite(a) & np.isfinite(b)
    assert both.mean() > 0.9
    # the STA/LTA and filter start-up and whole-record statistics differ slightly between crops
    assert np.median(np.abs(b[both] + 300 - a[both])) < 0.05
