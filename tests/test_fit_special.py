"""Numerics of the power-law family: discrete sums, truncated-exponential moments, solvers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import special

from aekit.fit import _laws
from aekit.fit._special import discrete_sums, log_phi0, trunc_exp_mean, trunc_exp_var


@pytest.mark.parametrize(
    ("a", "lo", "hi"),
    [(1.0, 1, 100), (1.0, 1, 100_000), (0.5, 3, 5000), (-0.5, 1, 300), (2.5, 7, 3000),
     (1.0, 200, 10**6), (3.5, 1, 50)],
)
def test_discrete_sums_match_brute_force(a, lo, hi):
    k = np.arange(lo, hi + 1, dtype=float)
    w = np.log(k / lo)
    f = np.exp(-a * w)
    brute = [f.sum(), (f * w).sum(), (f * w * w).sum()]
    got = discrete_sums(np.array(a), np.array(lo), np.array(hi), np.array(lo))
    np.testing.assert_allclose([float(g) for g in got], brute, rtol=1e-11)


@pytest.mark.parametrize(("a", "lo"), [(1.01, 1), (1.95, 7), (2.5, 12), (3.5, 1), (2.2, 230000)])
def test_untruncated_sum_matches_hurwitz_zeta(a, lo):
    (s0,) = discrete_sums(np.array(a), np.array(lo), np.array(np.inf), np.array(lo), 0)
    assert float(s0) == pytest.approx(special.zeta(a, lo) * lo**a, rel=1e-11)
    if a < 1.1:  # the finite difference below is not accurate next to the pole at 1
        return
    # the first log-moment against a numerical derivative of zeta
    s = discrete_sums(np.array(a), np.array(lo), np.array(np.inf), np.array(lo), 1)
    h = 1e-5
    zp = special.zeta(a + h, lo) * lo ** (a + h)
    dz = (zp - special.zeta(a - h, lo) * lo ** (a - h)) / (2 * h)
    assert float(s[1]) == pytest.approx(-dz, rel=1e-6)


def test_untruncated_sum_diverges_at_alpha_le_1():
    (s0,) = discrete_sums(np.array(1.0), np.array(1.0), np.array(np.inf), np.array(1.0), 0)
    assert np.isinf(s0)


def test_truncated_exponential_moments_are_stable_near_zero():
    t = np.array([-40.0, -3.0, -0.6, -0.4, -1e-7, 0.0, 1e-7, 0.4, 0.6, 3.0, 40.0, 800.0])
    ts = np.where(t == 0, 1e-300, t)
    with np.errstate(over="ignore"):
        ref_mean = np.where(t == 0, 0.5, 1 / ts - 1 / np.expm1(ts))
    np.testing.assert_allclose(trunc_exp_mean(t)[np.abs(t) > 1e-3],
                               ref_mean[np.abs(t) > 1e-3], rtol=1e-12, atol=1e-15)
    assert trunc_exp_mean(np.array(1e-7)) == pytest.approx(0.5 - 1e-7 / 12, rel=1e-14)
    assert trunc_exp_var(np.array(0.0)) == pytest.approx(1 / 12, rel=1e-15)
    # the series and the closed form agree across the switch at |t| = 0.5
    tt = np.array([0.4999999, 0.5000001])
    np.testing.assert_allclose(trunc_exp_var(tt), 1 / tt**2 - 0.25 / np.sinh(tt / 2) ** 2,
                               rtol=1e-10)
    assert float(log_phi0(np.array(800.0))) == pytest.approx(800 - np.log(800), rel=1e-14)


@pytest.mark.parametrize("L", [np.log(10), np.log(100), 12.0, np.inf])
def test_continuous_solver_inverts_the_mean(L):
    beta = np.array([-2.0, -0.3, -1e-9, 0.0, 0.15, 1.0, 2.5]) if np.isfinite(L) \
        else np.array([0.05, 0.15, 1.0, 2.5, 7.0])
    m, _ = _laws.cont_mean_var(beta, L)
    np.testing.assert_allclose(_laws.cont_solve(m, L), beta, atol=1e-10)


@pytest.mark.parametrize("hi", [100.0, 10_000.0, np.inf])
def test_discrete_solver_inverts_the_mean(hi):
    alpha = np.array([0.3, 0.9, 1.0, 1.2, 2.5, 4.0]) if np.isfinite(hi) \
        else np.array([1.2, 1.95, 2.5, 4.0])
    _, m, _ = _laws.disc_moments(alpha, 1.0, hi)
    np.testing.assert_allclose(_laws.disc_solve(m, 1.0, hi), alpha, atol=1e-9)


def test_discrete_sampler_matches_the_law():
    rng = np.random.default_rng(5)
    x = _laws.disc_sample(1.0, 1.0, 100.0, 200_000, rng)
    assert x.min() == 1 and x.max() == 100
    k = np.arange(1, 101)
    p = (1 / k) / np.sum(1 / k)
    freq = np.bincount(x.astype(int), minlength=101)[1:] / x.size
    # chi-square style: every frequency within 5 binomial sd
    assert np.all(np.abs(freq - p) <= 5 * np.sqrt(p * (1 - p) / x.size))
    # untruncated, beyond the exact table the rounded continuous law takes over
    y = _laws.disc_sample(1.5, 1.0, np.inf, 400_000, rng)
    frac = np.mean(y >= 20_000)
    expect = special.zeta(1.5, 20_000) / special.zeta(1.5, 1)
    assert abs(frac - expect) < 5 * np.sqrt(expect / y.size)
