"""Accuracy of the fixed-range fits: truncated cases, Cramer-Rao bound, interval coverage.

Replicates are fitted in one vectorised call each; tolerances follow from the number of
replicates (binomial sd of a coverage over R = 2000 replicates is 0.010, so +-0.04 is ~4 sd;
the sd of an estimated sd over R replicates is ~1/sqrt(2R) relative).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from aekit.fit import fit_power_law
from aekit.fit._laws import disc_moments
from aekit.fit.core import Law, alpha_from_wbar, interval_from_wbar

R = 2000


def _replicates(law: Law, alpha: float, n: int, seed: int, reps: int = R):
    rng = np.random.default_rng(seed)
    x = law.sample(alpha, (reps, n), rng)
    wbar = np.log(x / law.xmin).mean(axis=1)
    a = alpha_from_wbar(law, wbar)
    return x, wbar, a


def test_truncated_alpha_2_on_1_10():
    """alpha = 2 on [1, 10], n = 2000 gives 2.00 +- 0.04 (powerlaw 2.0 returns 2.344)."""
    law = Law(False, 1.0, 10.0)
    x = law.sample(2.0, 2000, np.random.default_rng(3))
    fit = fit_power_law(x, xmin=1.0, xmax=10.0)
    assert fit.sigma == pytest.approx(law.cramer_rao(2.0, 2000), rel=0.03)
    assert fit.sigma == pytest.approx(0.038, abs=0.002)
    assert abs(fit.alpha - 2.0) < 3 * fit.sigma
    assert fit.ci_low < fit.alpha < fit.ci_high


def test_ae_case_sd_at_cramer_rao_bound():
    """delta = 1.15 on [1, 100], n = 1000: sd over replicates within 10 % of the CRB ~0.024."""
    law = Law(False, 1.0, 100.0)
    crb = law.cramer_rao(1.15, 1000)
    assert crb == pytest.approx(0.0241, abs=0.0005)
    assert crb == pytest.approx(0.761 / np.sqrt(1000), rel=0.02)  # the alpha = 1 value nearby
    _, _, a = _replicates(law, 1.15, 1000, seed=4)
    assert np.std(a) == pytest.approx(crb, rel=0.10)
    assert abs(np.mean(a) - 1.15) < 4 * crb / np.sqrt(R) + 0.002  # bias O(1/n)


def test_discrete_one_over_s_estimates_below_one_as_theory_says():
    """1/s on 1..100: alpha_hat < 1 exactly when mean ln s > E_1[ln s]; by the CLT with the
    Edgeworth skewness term that happens with probability 1/2 - skew/(6 sqrt(2 pi n))."""
    n = 200
    law = Law(True, 1.0, 100.0)
    _, wbar, a = _replicates(law, 1.0, n, seed=5)
    k = np.arange(1, 101)
    p = (1 / k) / np.sum(1 / k)
    w = np.log(k)
    m = np.sum(p * w)
    sd = np.sqrt(np.sum(p * (w - m) ** 2))
    skew = np.sum(p * (w - m) ** 3) / sd**3
    theory = 0.5 - skew / (6 * np.sqrt(2 * np.pi * n))
    frac = np.mean(a < 1.0)
    assert abs(frac - theory) < 4 * np.sqrt(theory * (1 - theory) / R)
    assert a.min() < 0.9  # not clamped at 1 (powerlaw returns >= 1.0000002)
    assert np.all((a < 1.0) == (wbar > m))


def _coverage(law: Law, alpha: float, n: int, seed: int, level: float = 0.68) -> float:
    _, wbar, a = _replicates(law, alpha, n, seed)
    lo, hi, _ = interval_from_wbar(law, wbar, a, np.full(a.size, n), level)
    return float(np.mean((lo <= alpha) & (alpha <= hi)))


@pytest.mark.parametrize(
    ("discrete", "xmin", "xmax", "alpha", "n"),
    [
        (False, 1.0, np.inf, 2.5, 50),  # exact Gamma interval
        (False, 1.0, np.inf, 1.3, 200),
        (False, 1.0, 100.0, 1.15, 200),  # profile likelihood
        (False, 1.0, 10.0, 2.0, 100),
        (False, 1.0, 100.0, 0.6, 200),  # alpha < 1, truncated
        (True, 1.0, 100.0, 1.0, 200),
        (True, 1.0, np.inf, 2.5, 200),
        (True, 5.0, np.inf, 1.8, 300),
    ],
)
def test_interval_coverage(discrete, xmin, xmax, alpha, n):
    cov = _coverage(Law(discrete, xmin, xmax), alpha, n, seed=int(alpha * 100 + n))
    assert abs(cov - 0.68) <= 0.04


@pytest.mark.parametrize(
    ("discrete", "xmax", "alpha"),
    [(False, np.inf, 2.5), (False, 100.0, 1.15), (True, 100.0, 1.0), (True, 1000.0, 1.0)],
)
def test_rmse_at_cramer_rao_bound_n100(discrete, xmax, alpha):
    law = Law(discrete, 1.0, xmax)
    _, _, a = _replicates(law, alpha, 100, seed=7)
    rmse = np.sqrt(np.mean((a - alpha) ** 2))
    assert rmse / law.cramer_rao(alpha, 100) <= 1.1


def test_sigma_is_fisher_not_powerlaws_formula():
    """At alpha = 1 (truncated) sigma = sqrt(12) / (ln(b/a) sqrt(n)), not (alpha-1)/sqrt(n)."""
    law = Law(False, 1.0, 100.0)
    x = law.sample(1.0, 1000, np.random.default_rng(8))
    fit = fit_power_law(x, xmin=1.0, xmax=100.0)
    expected = 1 / (np.log(100) / np.sqrt(12) * np.sqrt(1000))
    assert fit.sigma == pytest.approx(expected, rel=0.05)
    disc = fit_power_law(np.floor(x), discrete=True, xmin=1, xmax=99)
    _, _, v = disc_moments(np.array(disc.alpha), 1.0, 99.0)
    assert disc.sigma == pytest.approx(1 / np.sqrt(1000 * v), rel=1e-9)


def test_discrete_sigma_sqrt_n_values_from_spec():
    """sigma sqrt(n) = 0.681, 0.467, 0.356, 0.288 for 1/s on 1..K, K = 1e2..1e5."""
    for K, ref in [(1e2, 0.681), (1e3, 0.467), (1e4, 0.356), (1e5, 0.288)]:
        _, _, v = disc_moments(np.array(1.0), 1.0, K)
        assert 1 / np.sqrt(float(v)) == pytest.approx(ref, abs=0.001)


@pytest.mark.parametrize(("alpha", "xmax"), [(3.5, np.inf), (4.5, np.inf), (4.0, 10.0)])
def test_alpha_above_3_not_clamped(alpha, xmax):
    law = Law(False, 1.0, xmax)
    x = law.sample(alpha, 3000, np.random.default_rng(9))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = fit_power_law(x, xmin=1.0, xmax=None if np.isinf(xmax) else xmax)
    assert abs(fit.alpha - alpha) < 4 * fit.sigma
    assert fit.alpha > 3.2


@pytest.mark.parametrize(
    ("discrete", "xmax", "alpha", "n"),
    [(False, np.inf, 2.5, 5), (False, 100.0, 1.15, 20), (True, np.inf, 2.5, 10)],
)
def test_small_n_coverage(discrete, xmax, alpha, n):
    """Exact Gamma interval at n = 5; profile likelihood still holds at n = 10-20
    (at n = 10 on a bounded range it drops to ~0.65, see docs/fitting.md)."""
    assert abs(_coverage(Law(discrete, 1.0, xmax), alpha, n, seed=n) - 0.68) <= 0.04
