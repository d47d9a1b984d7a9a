"""Analytic laws of cdm against the spec's reference values, brute-force sums and quadrature."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, special

import cdm
from cdm import Params, Uniform, Weibull

# spec section 7: alpha = 1, Weibull m = 2, eps_d = 0.02, a = q = 1.01
REF = Params(alpha=1.0, disorder=Weibull(2.0), eps_d=0.02, a=1.01, q=1.01, K=100, beta=0.0)


def brute_hk(P: float, a: float, K: int) -> float:
    """E[a^k] = (1-P) sum_{i<K} (aP)^i + (aP)^K, summed term by term."""
    i = np.arange(K)
    return float((1 - P) * np.sum((a * P) ** i) + (a * P) ** K)


# --------------------------------------------------------------------------- spec section 7
def test_reference_eps_c():
    assert cdm.eps_c(REF) == pytest.approx(0.04296566311296154, rel=1e-14)
    assert cdm.eps_c(REF.replace(disorder=Uniform(0.0, 1.0))) == pytest.approx(
        0.0198019802, rel=1e-9)
    # Weibull closed form eps_d [ln(a/(a-1))]^(1/(alpha m))
    assert cdm.eps_c(REF) == pytest.approx(0.02 * math.log(101.0) ** 0.5, rel=1e-14)


def test_reference_sigma_fixed_K100():
    s = cdm.sigma(REF, [0.02, 0.04, 0.1], form="fixed")
    assert s == pytest.approx([0.02034966, 0.06652464, 0.27048138], abs=5e-9)  # 8 decimals


def test_reference_divergence_prefactor():
    assert float(cdm.threshold_density(REF, cdm.eps_c(REF))) == pytest.approx(2.1270, abs=5e-5)
    assert cdm.divergence_prefactor(REF) == pytest.approx(1.9802e-4, rel=1e-4)


def test_divergence_asymptote_is_the_limit_of_eq3():
    ec, C = cdm.eps_c(REF), cdm.divergence_prefactor(REF)
    for d in (1e-5, 1e-6, 1e-7):
        s = float(cdm.sigma(REF, ec - d, form="infinite"))
        # next-order term is O(d / eps_c) relative
        assert s * d == pytest.approx(C, rel=50 * d / ec + 1e-9)
    assert np.allclose(cdm.divergence_asymptote(REF, ec - 1e-7) * 1e-7, C)
    assert np.isinf(cdm.sigma(REF, ec * 1.001, form="infinite"))


def test_finite_K_plateau_at_eps_c():
    for K in (10, 87, 1000, 100000):
        p = REF.replace(K=K)
        ec = cdm.eps_c(p)
        assert float(cdm.hardening(p, ec)) == pytest.approx(1 + 0.01 * K / 1.01, rel=1e-11)
        assert float(cdm.sigma(p, ec, form="fixed")) == pytest.approx(
            ec * (1 + 0.01 * K / 1.01), rel=1e-11)


# --------------------------------------------------------------------------- H_K
@pytest.mark.parametrize("K", [1, 2, 10, 87, 100, 1000, 12345])
def test_harmonic_number_vs_brute_force(K):
    brute = math.fsum(1.0 / i for i in range(1, K + 1))
    assert cdm.harmonic(K) == pytest.approx(brute, rel=1e-12)
    assert cdm.log_harmonic(K) == pytest.approx(math.log(brute), rel=1e-12)


def test_harmonic_reference_numbers():
    assert cdm.harmonic([10, 87, 100, 1000]) == pytest.approx(
        [2.928968, 5.048860, 5.187378, 7.485471], abs=1e-6)


@pytest.mark.parametrize("K", [1, 5, 87, 1000])
def test_hardening_vs_brute_sum(K):
    p = REF.replace(K=K)
    eps = np.array([1e-4, 0.01, 0.03, cdm.eps_c(p), 0.06, 0.1])
    P = Weibull(2.0).cdf(eps / 0.02)
    brute = np.array([brute_hk(x, 1.01, K) for x in P])
    assert cdm.hardening(p, eps) == pytest.approx(brute, rel=1e-12)


def test_log_hardening_finite_at_K_1e5():
    p = REF.replace(K=100000)
    eps = np.array([0.01, cdm.eps_c(p), 0.05, 0.2, 1.0])
    lh = cdm.log_hardening(p, eps)
    assert np.all(np.isfinite(lh))
    # brute force in logs: ln[(1-P) sum (aP)^i + (aP)^K] via logsumexp over 1e5 terms
    for e, v in zip(eps, lh, strict=True):
        y = (e / 0.02) ** 2
        logP, logQ = math.log(-math.expm1(-y)), -y
        i = np.arange(100000)
        terms = np.append(logQ + i * (math.log(1.01) + logP), 100000 * (math.log(1.01) + logP))
        assert v == pytest.approx(special.logsumexp(terms), rel=1e-10)
    # beyond eps_c it tends to K ln a = 995 (a^K overflows float64, its log does not)
    assert lh[-1] == pytest.approx(100000 * math.log(1.01), rel=1e-12)


def test_infinite_form_is_the_large_K_limit_below_eps_c():
    eps = np.linspace(0.001, 0.9 * cdm.eps_c(REF), 30)
    assert cdm.sigma(REF, eps, form="infinite") == pytest.approx(
        cdm.sigma(REF.replace(K=100000), eps, form="fixed"), rel=1e-12)


def test_large_strain_limit_is_a_to_the_K():
    p = REF.replace(K=87)
    assert float(cdm.hardening(p, 1.0)) == pytest.approx(1.01**87, rel=1e-13)


# --------------------------------------------------------------------------- eq. (1)
def quad_full(p: Params, e: float) -> float:
    def f(x: float) -> float:
        return math.exp(-(e - x) / p.beta) / p.beta * float(cdm.sigma(p, x, form="fixed"))
    val, _ = integrate.quad(f, 0.0, e, limit=500, epsabs=0.0, epsrel=1e-12)
    return val


@pytest.mark.parametrize("p", [Params.preset("paper"), Params.preset("literal"),
                               Params.preset("paper", K=1000)])
def test_eq1_integrator_vs_adaptive_quadrature(p):
    eps = np.linspace(0.0, 0.1, 10001)  # the speed target's grid
    s = cdm.sigma(p, eps)
    idx = np.linspace(40, 10000, 12).astype(int)
    ref = np.array([quad_full(p, eps[i]) for i in idx])
    assert s[idx] == pytest.approx(ref, rel=1e-6)


def test_eq1_small_strain_limit_and_zero_slope():
    p = Params.preset("paper")
    e = np.array([1e-6, 1e-5])
    lim = e ** (1 + p.alpha) / ((1 + p.alpha) * p.beta)
    assert cdm.sigma(p, e) == pytest.approx(lim, rel=2e-3)


def test_eq1_with_beta_zero_is_eq2_and_force_scale():
    p = Params.preset("paper", beta=0.0)
    e = np.linspace(0, 0.1, 7)
    assert np.array_equal(cdm.sigma(p, e), cdm.sigma(p, e, form="fixed"))
    assert cdm.force(p, e) == pytest.approx(784 * 4600.0 * cdm.sigma(p, e))


def test_form_argument_is_checked():
    with pytest.raises(cdm.ParameterError, match="form"):
        cdm.sigma(REF, 0.01, form="fancy")


# --------------------------------------------------------------------------- general tau
@pytest.mark.parametrize("tau_q", [1.0 / 1.02, 1.02])
def test_general_tau_product_formula_matches_state_probabilities(tau_q):
    p = REF.replace(q=1.01 / tau_q, K=60)
    eps = np.array([0.005, 0.02, 0.05, 0.1])
    P = cdm.state_probabilities(p, eps)
    assert P.sum(axis=1) == pytest.approx(1.0, abs=1e-12)
    assert (P >= -1e-15).all()
    ak = P @ (1.01 ** np.arange(61))
    assert cdm.hardening(p, eps) == pytest.approx(ak, rel=1e-10)


def test_general_path_reduces_to_tau1_formula():
    from cdm.analytic import _hardening_general

    eps = np.linspace(0.001, 0.1, 20)
    for K in (10, 1000):
        p = REF.replace(K=K)
        assert _hardening_general(p, eps) == pytest.approx(cdm.hardening(p, eps), rel=1e-11)


# --------------------------------------------------------------------------- event statistics
def test_size_distribution_full_loading_and_K_inf():
    p = REF.replace(K=100)
    s = np.arange(1, 121)
    D = cdm.size_distribution(p, s)
    assert D[:100] == pytest.approx(1.0 / s[:100], rel=1e-15)
    assert (D[100:] == 0).all()
    Dinf = cdm.size_distribution(REF.replace(K=math.inf), s)
    assert Dinf == pytest.approx(1.01 ** (-s) / s, rel=1e-12)


def test_size_distribution_partial_loading_fixed():
    p = REF.replace(K=50)
    em = 0.03
    P = float(Weibull(2.0).cdf(em / 0.02))  # y = (eps / eps_d)^alpha, alpha = 1
    s = np.arange(1, 51)
    assert cdm.size_distribution(p, s, em) == pytest.approx(P**s / s, rel=1e-12)
    # restructurings per line: sum_s s D(s) = E[k] from the state probabilities
    Ek = cdm.state_probabilities(p, [em])[0] @ np.arange(51)
    assert np.sum(s * cdm.size_distribution(p, s, em)) == pytest.approx(Ek, rel=1e-12)


def test_size_distribution_with_creation_vs_quadrature():
    p = Params.preset("paper")
    em = 0.04
    for s in (1, 7, 60):
        def f(e: float, s: int = s) -> float:
            y = ((em - e) / p.eps_d) ** p.alpha
            return math.exp(-e / p.beta) / p.beta * (-math.expm1(-y)) ** s
        ref = integrate.quad(f, 0, em, epsabs=0, epsrel=1e-12, limit=300)[0] / s
        assert float(cdm.size_distribution(p, s, em)) == pytest.approx(ref, rel=1e-9)


def test_event_rate_integrates_to_the_event_count():
    p = REF.replace(K=40)
    em = 0.05
    total = integrate.quad(lambda e: float(cdm.event_rate(p, e)), 0, em, epsrel=1e-11,
                           limit=200)[0]
    assert total == pytest.approx(cdm.size_distribution(p, np.arange(1, 41), em).sum(),
                                  rel=1e-8)
    s = 3
    part = integrate.quad(lambda e: float(cdm.event_rate(p, e, s)), 0, em, epsrel=1e-11)[0]
    assert part == pytest.approx(float(cdm.size_distribution(p, s, em)), rel=1e-8)


def test_size_law_at_one_strain_is_a_truncated_geometric():
    p = REF.replace(K=30)
    s = np.arange(1, 31)
    law = cdm.size_law_at(p, 0.04, s)
    assert law.sum() == pytest.approx(1.0, rel=1e-12)
    P = float(Weibull(2.0).cdf(0.04 / 0.02))
    assert law == pytest.approx(P ** (s - 1) * (1 - P) / (1 - P**30), rel=1e-12)


def test_tau_not_one_event_laws_refuse():
    with pytest.raises(cdm.ParameterError, match="tau"):
        cdm.size_distribution(REF.replace(q=1.0), [1, 2])


def test_eq1_K_inf_accurate_right_up_to_eps_c_and_log_divergence():
    p = REF.replace(K=math.inf, beta=0.01)
    ec, C = cdm.eps_c(p), cdm.divergence_prefactor(p)
    for d in (1e-3, 1e-5, 1e-7):
        e = ec - d

        def f(x: float, e: float = e) -> float:
            return math.exp(-(e - x) / p.beta) / p.beta * float(cdm.sigma(p, x, form="fixed"))

        ref = integrate.quad(f, 0.0, e, limit=2000, epsabs=0.0, epsrel=1e-12,
                             points=[e - 10 * d])[0]
        assert float(cdm.sigma(p, e)) == pytest.approx(ref, rel=1e-9)
    # with creation the divergence is logarithmic: sigma ~ (C/beta) ln(beta / (eps_c - eps))
    s1, s2 = cdm.sigma(p, [ec - 1e-8, ec - 1e-9])
    assert (s2 - s1) / (C / p.beta * math.log(10.0)) == pytest.approx(1.0, abs=1e-4)
    assert np.isinf(cdm.sigma(p, [ec, ec + 0.01])).all()


def test_general_tau_with_K_inf():
    ductile = REF.replace(q=1.01 * 1.02, K=math.inf)  # tau < 1: the state sum converges
    eps = np.array([0.0, 0.01, 0.05, 1.0])
    assert cdm.sigma(ductile, eps) == pytest.approx(
        cdm.sigma(ductile.replace(K=5000), eps), rel=1e-12)
    fragile = REF.replace(q=1.01 / 1.02, K=math.inf)  # tau > 1: runaway avalanche, infinite
    s = cdm.sigma(fragile, eps)
    assert s[0] == 0 and np.isinf(s[1:]).all()
    # with creation the infinity stays +inf (no NaN from the recursive filter)
    s = cdm.sigma(fragile.replace(beta=0.01), [0.0, 0.01, 0.05])
    assert s[0] == 0 and np.isposinf(s[1:]).all()
