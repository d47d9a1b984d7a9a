"""Synthetic recordings, the pieces: geometry, propagation, burst, trigger, noise, budget."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aekit.errors import InputError, OutputError, ParameterError
from aekit.synth import budget
from aekit.synth.geometry import default_sensors, read_sensors, sensor_table
from aekit.synth.propagation import amplitudes_v, distances_m, travel_ns
from aekit.synth.waveforms import (
    BurstShape,
    burst,
    burst_matrix,
    event_window_noise,
    quantize,
    record_noise,
    sampled_peak,
    trigger_scan,
)

SHAPE = BurstShape(150e3, 20e-6, 100e-6, 10e6)


# ------------------------------------------------------------------ geometry
def test_default_sensors_two_rings_on_the_wall():
    s = default_sensors()
    assert list(s.columns) == ["channel", "x_m", "y_m", "z_m"]
    assert s["channel"].tolist() == list(range(1, 9))
    r = np.hypot(s.x_m, s.y_m)
    np.testing.assert_allclose(r, 0.07, rtol=0, atol=1e-15)
    az = np.rad2deg(np.arctan2(s.y_m, s.x_m)) % 360
    np.testing.assert_allclose(az[:4], [0, 90, 180, 270], atol=1e-9)
    np.testing.assert_allclose(az[4:], [45, 135, 225, 315], atol=1e-9)
    assert s.z_m[:4].eq(0.025).all() and s.z_m[4:].eq(0.075).all()


def test_sensor_csv_round_trip_and_validation(tmp_path):
    s = default_sensors(radius_m=0.05, ring_z_m=(0.01,), per_ring=3)
    p = tmp_path / "s.csv"
    s.to_csv(p, index=False)
    back = read_sensors(p)
    pd.testing.assert_frame_equal(back, s)
    with pytest.raises(ParameterError, match="duplicate"):
        sensor_table(pd.DataFrame({"channel": [1, 1], "x_m": [0, 1], "y_m": 0, "z_m": 0}))
    with pytest.raises(ParameterError, match="missing column"):
        sensor_table(pd.DataFrame({"channel": [1], "x_m": [0.0]}))
    with pytest.raises(ParameterError, match="finite"):
        sensor_table(pd.DataFrame({"channel": [1], "x_m": [np.nan], "y_m": 0, "z_m": 0}))
    with pytest.raises(InputError, match="no such"):
        read_sensors(tmp_path / "nope.csv")


# ------------------------------------------------------------------ propagation
def test_amplitude_reference_spreading_and_attenuation():
    src = np.array([[0.0, 0.0, 0.0]])
    sen = np.array([[0.07, 0, 0], [0.14, 0, 0], [0.001, 0, 0]])
    d = distances_m(src, sen)
    np.testing.assert_allclose(d, [[0.07, 0.14, 0.001]])
    a = amplitudes_v(np.array([2.0]), d, ref_amplitude_v=1e-4, ref_distance_m=0.07,
                     kappa_per_m=5.0, min_distance_m=0.005)
    # unit source at r_ref gives ref_amplitude_v; doubling r halves (1/r) times exp(-kappa r_ref)
    assert a[0, 0] == pytest.approx(2e-4, rel=1e-14)
    assert a[0, 1] == pytest.approx(2e-4 * 0.5 * np.exp(-5.0 * 0.07), rel=1e-14)
    # below min distance the amplitude is that of min distance
    assert a[0, 2] == pytest.approx(2e-4 * 14 * np.exp(5.0 * 0.065), rel=1e-14)
    np.testing.assert_array_equal(travel_ns(d, 1600.0), [[43750, 87500, 625]])
    with pytest.raises(ParameterError, match="kappa"):
        amplitudes_v(np.ones(1), d, ref_amplitude_v=1, ref_distance_m=1, kappa_per_m=-1,
                     min_distance_m=1e-3)


# ------------------------------------------------------------------ burst
def test_burst_peak_is_exactly_one_at_the_rise_time():
    t = np.linspace(-50, 3000, 200_001)
    g = burst(t, SHAPE)
    assert np.abs(g).max() <= 1.0
    assert burst(np.array([SHAPE.rise]), SHAPE)[0] == pytest.approx(1.0, abs=1e-15)
    assert (g[t < 0] == 0).all()
    # decay: the envelope at rise + decay is 1/e (carrier crest every 1/f0)
    period = SHAPE.fs / SHAPE.f0_hz
    k = SHAPE.rise + round(SHAPE.decay / period) * period
    assert burst(np.array([k]), SHAPE)[0] == pytest.approx(np.exp(-(k - SHAPE.rise) / SHAPE.decay))


@pytest.mark.parametrize("shape", [SHAPE, BurstShape(150e3, 2e-6, 10e-6, 10e6),
                                   BurstShape(100e3, 20e-6, 50e-6, 1e6)])
def test_burst_matrix_equals_direct_evaluation(shape):
    rng = np.random.default_rng(3)
    off = np.concatenate([rng.uniform(-2000, 5000, 300), [0.0, 0.5, -0.25, 4095.99]])
    n = 6000
    got = burst_matrix(off, n, shape)
    ref = burst(np.arange(n)[None, :] - off[:, None], shape)
    # float32 template arithmetic: far below one count (>= 1e-4 of the peak)
    assert np.abs(got - ref).max() < 2e-6
    assert got.dtype == np.float32


@pytest.mark.parametrize("shape", [SHAPE, BurstShape(150e3, 20e-6, 100e-6, 1e6),
                                   BurstShape(150e3, 20e-6, 100e-6, 500e3),
                                   BurstShape(150e3, 2e-6, 10e-6, 2e6),
                                   BurstShape(300e3, 50e-6, 1e-3, 1e6)])
def test_sampled_peak_is_the_max_over_the_whole_grid(shape):
    frac = np.linspace(0, 1, 101)[:-1]
    n = int(shape.rise + 20 * shape.decay) + 10
    brute = np.abs(burst(np.arange(n)[None, :] - frac[:, None], shape)).max(axis=1)
    np.testing.assert_array_equal(sampled_peak(frac, shape), brute)
    assert (brute <= 1).all()


def test_float32_burst_close_to_float64():
    t = np.random.default_rng(0).uniform(-10, 4000, 100_000)
    assert np.abs(burst(t, SHAPE, np.float32) - burst(t, SHAPE)).max() < 1e-5


def test_shape_validation():
    with pytest.raises(ParameterError, match="f0_hz"):
        BurstShape(6e6, 20e-6, 100e-6, 10e6)
    with pytest.raises(ParameterError, match="rise_s"):
        BurstShape(150e3, 1e-9, 100e-6, 10e6)


# ------------------------------------------------------------------ trigger and noise
def test_trigger_without_noise_is_first_crossing_of_the_linear_rise():
    w = SHAPE.trigger_window
    frac = np.array([0.0, 0.3, 0.7])
    amp = np.array([10.0, 10.0, 100.0])  # counts
    j = trigger_scan(frac, amp, np.zeros((3, w), np.float32), 0.0, 5, SHAPE)
    # |A (t/R) cos(omega (t - R))| reaches 4.5 counts (rounds to 5) near t = 0.45 R for A = 10:
    # check against a brute-force scan of the same quantity
    t = np.arange(w)[None, :] - frac[:, None]
    v = np.abs(np.rint(amp[:, None] * burst(t, SHAPE)))
    np.testing.assert_array_equal(j, np.argmax(v >= 5, axis=1))
    assert 0.45 * SHAPE.rise <= j[0] <= 0.45 * SHAPE.rise + 67 and j[2] < j[0]  # 67: a period
    # below threshold by far: never triggers
    assert trigger_scan(frac[:1], np.array([3.0]), np.zeros((1, w), np.float32), 0.0, 5,
                        SHAPE)[0] == -1


def test_noise_streams_are_keyed_and_standard():
    a = record_noise(7, np.array([[0, 5, 1], [0, 5, 2]]), 50_000)
    b = record_noise(7, np.array([[0, 5, 2]]), 50_000)
    np.testing.assert_array_equal(a[1], b[0])  # a record's noise depends only on its key
    assert not np.array_equal(a[0], a[1])
    # standard normal: mean 0 +- 4/sqrt(n), var 1 +- 4 sqrt(2/n)
    n = a.size
    assert abs(a.mean()) < 4 / np.sqrt(n)
    assert abs(a.var() - 1) < 4 * np.sqrt(2 / n)
    w1 = event_window_noise(7, np.array([3, 9]), 8, 100)
    w2 = event_window_noise(7, np.array([9]), 8, 100)
    np.testing.assert_array_equal(w1[1], w2[0])


def test_quantize_rounds_and_flags_clipping():
    x = np.array([[0.4, -0.6, 2.5, 40000.0], [1.0, -1.0, 0.0, -40000.0], [3, 3, 3, 3]],
                 np.float32)
    c, clip = quantize(x.copy())
    assert c.dtype == np.int16
    np.testing.assert_array_equal(c[0], [0, -1, 2, 32767])
    np.testing.assert_array_equal(c[1], [1, -1, 0, -32768])
    np.testing.assert_array_equal(clip, [True, True, False])


# ------------------------------------------------------------------ budget
def test_budget_refuses_before_writing(tmp_path):
    plan = budget.Plan("triggered", "tradb", 10, 8, 80, 4096, 1,
                       budget.estimate_bytes("tradb", 80, 4096, 1))
    assert 80 * 8192 < plan.bytes_estimate < 80 * 8192 * 1.1
    budget.check(plan, 1e9, tmp_path)
    with pytest.raises(OutputError, match="max_bytes"):
        budget.check(plan, 1e5, tmp_path)
    huge = budget.Plan("continuous", "tradb", 1, 8, 10**9, 4096, 1, 10**18)
    with pytest.raises(OutputError, match="free"):
        budget.check(huge, 1e30, tmp_path)
    assert "705.0 kB" in plan.describe() and "80 records" in plan.describe()


# ------------------------------------------------------------------ integer time arithmetic
def test_arrival_samples_exact_without_overflow():
    from aekit.synth.synthesize import _arrival_samples

    rng = np.random.default_rng(8)
    ns = np.concatenate([rng.integers(0, 10**15, 2000), [0, 1, 10**9 - 1, 10**9, 10**15 - 1]])
    for fs in (100_000, 1_000_000, 5_000_000, 10_000_000):
        k, frac = _arrival_samples(ns.astype(np.int64), fs)
        exact = [n * fs for n in ns.tolist()]  # Python ints: no overflow (ns * fs > 2**63)
        assert k.tolist() == [e // 10**9 for e in exact]
        assert frac.tolist() == [(e % 10**9) / 1e9 for e in exact]
