"""b-value of integer-dB amplitudes: exact binned MLE, bin conventions, b = delta - 1."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aekit.errors import FitError, ParameterError
from aekit.fit import b_value, fit_power_law
from aekit.fit.core import Law

T = 40.0


def _true_db(b: float, n: int, seed: int) -> np.ndarray:
    lam = b * math.log(10) / 20  # exponential rate per dB
    return T + np.random.default_rng(seed).exponential(1 / lam, n)


@pytest.mark.parametrize("b", [0.15, 1.0])
@pytest.mark.parametrize(("conv", "binning"), [("floor", np.floor), ("round", np.round)])
def test_exact_estimator_unbiased_with_the_matching_convention(b, conv, binning):
    fit = b_value(binning(_true_db(b, 200_000, seed=int(b * 10))), threshold_db=T,
                  convention=conv)
    assert abs(fit.b - b) < 4 * fit.sigma
    assert fit.delta == fit.b + 1
    assert fit.ci_low < fit.b < fit.ci_high


def test_half_bin_corrected_aki_utsu_on_rounded_bins_is_biased_5_4_percent():
    """Rounded integer dB with the threshold on an integer and the usual half-bin correction
    (b = log10 e / (mean M - (M_min - dM/2))): -5.4 % at b = 1, as the spec says."""
    b = 1.0
    d = np.round(_true_db(b, 1_000_000, seed=3))
    utsu = math.log10(math.e) / ((d.mean() - (T - 0.5)) / 20)
    assert utsu / b - 1 == pytest.approx(-0.054, abs=0.003)
    # the exact estimator with the wrong convention inherits the bias; the right one has none
    assert b_value(d, threshold_db=T, convention="floor").b / b - 1 == pytest.approx(-0.053,
                                                                                  abs=0.003)
    assert b_value(d, threshold_db=T, convention="round").b == pytest.approx(b, abs=0.003)


def test_floor_bins_at_a_bin_edge_reduce_to_benders_formula():
    d = np.floor(_true_db(0.3, 5000, seed=4))
    fit = b_value(d, threshold_db=T)
    w = 1.0
    bender = math.log10(1 + w / (d.mean() - T)) / (w / 20)
    assert fit.b == pytest.approx(bender, rel=1e-10)


def test_b_equals_delta_minus_one_from_amplitudes():
    """Amplitudes with D(A) ~ A^-1.15 above 10 uV recorded in integer dB: b = 0.15."""
    law = Law(False, 100.0, np.inf)  # 100 uV = 40 dB
    amp_uv = law.sample(1.15, 100_000, np.random.default_rng(5))
    db = np.floor(20 * np.log10(amp_uv))
    fit = b_value(db, threshold_db=40.0)
    assert abs(fit.delta - 1.15) < 4 * fit.sigma
    # and the continuous fit of the amplitudes agrees
    with pytest.warns(UserWarning):
        cont = fit_power_law(amp_uv, xmin=100.0)
    assert abs(cont.alpha - fit.delta) < 4 * math.hypot(cont.sigma, fit.sigma)


def test_values_below_threshold_are_excluded_and_counted():
    d = np.concatenate([np.floor(_true_db(0.5, 3000, seed=6)), [35.0, 38.0, 39.0]])
    fit = b_value(d, threshold_db=T)
    assert fit.n_below == 3 and fit.n == 3000


def test_threshold_inside_a_bin_uses_the_partial_cell():
    # threshold 40.5 dB, floor bins: the recorded 40 covers only [40.5, 41)
    b = 0.8
    A = 40.5 + np.random.default_rng(7).exponential(20 / (b * math.log(10)), 200_000)
    fit = b_value(np.floor(A), threshold_db=40.5)
    assert abs(fit.b - b) < 4 * fit.sigma


@pytest.mark.parametrize(
    ("d", "kw", "err"),
    [([], {}, FitError), ([40.5, 41.0, 43.0], {}, FitError), ([40.0] * 10, {}, FitError),
     ([np.nan, 41.0, 44.0], {}, FitError), ([40.0, 42.0], {"convention": "centre"},
                                            ParameterError),
     ([40.0, 42.0], {"bin_width": 0.0}, ParameterError), ([30.0, 31.0], {}, FitError)],
)
def test_bad_input(d, kw, err):
    with pytest.raises(err):
        b_value(d, threshold_db=T, **kw)
