"""Issue 9: outside its region each method reports failure instead of a wrong number.

Reduced cells of the stability map (benchmarks/stability.py, docs/performance.md). Outcomes:
ok (within tolerance), reported (NaN / quality < 0.5 / FitError / FitWarning /
NumericalError), silent (a confident wrong number). Limits are generous binomial bounds on
fixed-seed cells; the known unsafe cells (AIC at 10 dB, Hinkley at 20 dB, every picker on
slowly rising bursts, untruncated fits of short-range data at n <= 20) are documented in
docs/performance.md and not asserted here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import aekit
import cdm
from aekit.pickers import PICKERS
from benchmarks import stability as S
from cdm.errors import NumericalError

SAFE_PICKERS = ("threshold", "stalta", "recursive_stalta", "energy_ratio", "two_step")


@pytest.mark.parametrize("name", SAFE_PICKERS)
def test_pickers_never_confidently_wrong_on_abrupt_bursts(name):
    for snr in (20.0, 10.0, 6.0, 3.0, 0.0):
        c = S.picker_cell(name, snr, 0.0, 60, seed=100 + int(snr))
        assert c["silent"] <= 0.10, (name, snr, c)
        assert c["ok"] + c["reported"] + c["silent"] == pytest.approx(1.0)


def test_default_picker_region():
    # inside its region (>= 6 dB, abrupt burst) the default picker is right; outside it says so
    for snr in (40.0, 20.0, 10.0, 6.0):
        assert S.picker_cell(aekit.pickers.DEFAULT_PICKER, snr, 0.0, 60, seed=7)["ok"] >= 0.9
    far = S.picker_cell(aekit.pickers.DEFAULT_PICKER, -6.0, 0.0, 60, seed=8)
    assert far["reported"] >= 0.9 and far["silent"] <= 0.05


@pytest.mark.parametrize("name", list(PICKERS))
def test_every_picker_declines_on_pure_noise(name):
    x = np.random.default_rng(5).standard_normal((60, S.PICK_N))
    on, q = aekit.pick(x, S.PICK_FS, method=name)
    on, q = np.asarray(on), np.asarray(q)
    assert np.mean(np.isfinite(on) & (q >= 0.5)) <= 0.05, name


@pytest.mark.parametrize("name", list(PICKERS))
def test_every_picker_declines_far_below_its_region(name):
    c = S.picker_cell(name, -6.0, 0.0, 40, seed=9)
    assert c["reported"] >= 0.9, (name, c)


def test_stability_map_finds_the_silent_cells():
    # the map must be able to see a failure: AIC on slowly rising bursts at 20 dB is
    # confidently late by more than 10 samples (the picker engineer's known limitation)
    c = S.picker_cell("aic", 20.0, 20e-6, 40, seed=11)
    assert c["silent"] >= 0.5


# ----------------------------------------------------------------------------- fitter
@pytest.mark.parametrize("alpha", [0.8, 1.15, 2.5])
@pytest.mark.parametrize("n", [10, 200])
def test_truncated_fit_is_calibrated_in_its_region(alpha, n):
    c = S.fit_cell(n, alpha, 2.0, truncated=True, reps=10, seed=int(100 * alpha) + n)
    assert c["silent"] <= 0.1 and c["ok"] >= 0.8, c  # |z| > 3 should be 0.3 % of fits


def test_fit_below_min_tail_is_reported():
    assert S.fit_cell(5, 1.15, 2.0, truncated=True, reps=5, seed=1)["reported"] == 1.0


@pytest.mark.parametrize("alpha", [0.8, 1.0])
def test_untruncated_model_of_exponent_1_data_warns(alpha):
    # no untruncated power law exists at alpha <= 1: the fit must warn, not return a number
    c = S.fit_cell(200, alpha, 4.0, truncated=False, reps=5, seed=3)
    assert c["reported"] == 1.0, c


# ----------------------------------------------------------------------------- analytic
def test_analytic_law_accurate_up_to_eps_c():
    p_inf = S._analytic_params(math.inf)
    ec = cdm.eps_c(p_inf)
    for K in (100, 100_000, math.inf):
        p = S._analytic_params(K)
        for d in (1e-3, 1e-8, 1e-13):
            got = float(cdm.sigma(p, [ec - d], form="fixed")[0])
            ref = S._exact_sigma(ec - d, K)
            allowed = S.AN_TOL + 100 * 2.2e-16 * S._condition(ec - d, d, K)
            assert abs(got - ref) <= allowed * abs(ref), (K, d, got, ref)


def test_analytic_law_beyond_float_range_is_reported():
    # K = 1e6 beyond eps_c: a^K = exp(9950) is no float64 number
    p = S._analytic_params(1_000_000)
    with pytest.raises(NumericalError):
        cdm.sigma(p, [3 * cdm.eps_c(S._analytic_params(math.inf))], form="fixed")
    assert np.isfinite(cdm.log_sigma(p, [0.2])).all()


# ----------------------------------------------------------------------------- simulator
@pytest.mark.parametrize("K", [1, 10, 10_000, 1_000_000_000])
@pytest.mark.parametrize("n0", [1, 1000])
def test_simulator_exact_in_its_region(K, n0):
    c = S.sim_cell(K, n0, seed=K % 97 + n0)
    assert c["outcome"] == "ok", c
    assert c["sum_s_is_K"]


def test_simulator_runaway_is_reported():
    # K = inf: sizes are geometric with mean 1 / (1 - P0(x)), finite at any strain, but at
    # 10 eps_c a line restructures more than 2^62 times -> int64 counts cannot hold it
    p = cdm.Params.preset("paper", N0=100, K=math.inf, beta=0.0)
    c = cdm.simulate(p, 2 * cdm.eps_c(p), seed=1)  # still representable: a number
    assert c["s"].min() >= 1 and np.isfinite(c["eps"]).all()
    with pytest.raises(NumericalError, match="2\\^62"):
        cdm.simulate(p, 10 * cdm.eps_c(p), seed=1)
