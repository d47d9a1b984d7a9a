"""Alternatives normalised on the fit's range; Vuong and boundary-corrected nested tests."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import integrate

from aekit.fit import compare_alternatives, fit_power_law
from aekit.fit.alternatives import _Cutoff, _Exponential, _Lognormal, _Stretched
from aekit.fit.core import Law

pytestmark = pytest.mark.filterwarnings("ignore::aekit.fit.FitWarning")


@pytest.mark.parametrize("xmax", [50.0, np.inf])
def test_every_alternative_is_normalised_on_the_range(xmax):
    x = np.array([2.0, 3.0, 10.0])
    for fam, th in [(_Exponential, [math.log(0.2)]), (_Lognormal, [1.0, math.log(0.8)]),
                    (_Stretched, [math.log(0.5), math.log(2.0)]), (_Cutoff, [1.5, 0.3])]:
        m = fam(x, 2.0, xmax, False, 1.5) if fam is _Cutoff else fam(x, 2.0, xmax, False)
        th = np.array(th)
        ln = m.lognorm(th)

        def dens(v, m=m, th=th, ln=ln):
            return math.exp(float(m.logf(th, np.array(v))) - ln)

        top = xmax if np.isfinite(xmax) else np.inf
        total, _ = integrate.quad(dens, 2.0, top, limit=400)
        assert total == pytest.approx(1.0, rel=1e-7), fam.name


def test_discrete_alternatives_are_normalised():
    x = np.array([1.0, 2.0, 5.0])
    k = np.arange(1, 400_001, dtype=float)
    for fam, th in [(_Exponential, [math.log(0.2)]), (_Lognormal, [0.5, math.log(1.2)]),
                    (_Cutoff, [1.0, 0.05])]:
        m = fam(x, 1.0, np.inf, True, 1.0) if fam is _Cutoff else fam(x, 1.0, np.inf, True)
        th = np.array(th)
        assert np.exp(m.logf(th, k) - m.lognorm(th)).sum() == pytest.approx(1.0, rel=1e-9)


def test_power_law_data_prefer_the_power_law():
    x = Law(False, 1.0, 100.0).sample(1.15, 2000, np.random.default_rng(1))
    cmp = compare_alternatives(x, fit_power_law(x, xmin=1.0, xmax=100.0))
    assert cmp.preferred == "power_law"
    assert "power law" in cmp.reason
    tests = {t["alternative"]: t for t in cmp.tests}
    assert tests["exponential"]["favours"] == "power_law"
    assert tests["power_law_cutoff"]["nested"] is True


def test_exponential_data_prefer_the_exponential():
    x = 1.0 + np.random.default_rng(2).exponential(3.0, 2000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = fit_power_law(x, xmin=1.0)
    cmp = compare_alternatives(x, fit)
    assert cmp.preferred in ("exponential", "stretched_exponential", "power_law_cutoff")
    assert cmp.models["exponential"]["params"]["lambda"] == pytest.approx(1 / 3, rel=0.1)
    t = {t["alternative"]: t for t in cmp.tests}["exponential"]
    assert t["llr"] < 0 and t["p_value"] < 1e-6


def test_lognormal_data_prefer_the_lognormal():
    x = np.random.default_rng(3).lognormal(1.0, 0.6, 5000)
    x = x[x >= 1.0]
    cmp = compare_alternatives(x, fit_power_law(x, xmin=1.0, xmax=float(x.max())))
    assert cmp.preferred == "lognormal"
    assert cmp.models["lognormal"]["params"]["mu"] == pytest.approx(1.0, abs=0.1)


def test_cutoff_with_tiny_lambda_is_found():
    """a^-s / s with a = 1.01: lambda = ln 1.01 = 0.00995 (powerlaw calls < 0.01 noise)."""
    rng = np.random.default_rng(4)
    lam = math.log(1.01)
    k = np.arange(1, 5001, dtype=float)
    p = np.exp(-lam * k) / k
    s = rng.choice(k, size=20000, p=p / p.sum())
    fit = fit_power_law(s, discrete=True, xmin=1)
    cmp = compare_alternatives(s, fit)
    assert cmp.preferred == "power_law_cutoff"
    par = cmp.models["power_law_cutoff"]["params"]
    assert par["lambda"] == pytest.approx(lam, rel=0.15)
    assert par["alpha"] == pytest.approx(1.0, abs=0.05)
    nested = {t["alternative"]: t for t in cmp.tests}["power_law_cutoff"]
    assert nested["p_value"] < 1e-6


@pytest.mark.slow
def test_nested_p_value_is_half_chi2_under_the_null():
    """Under a pure (truncated, so every moment finite) power law the score at lambda = 0 is
    negative half of the time: then lambda_hat = 0 and p = 1 (the atom of the boundary
    mixture 0.5 chi2_0 + 0.5 chi2_1); otherwise p = chi2_1.sf / 2 <= 1/2."""
    rng = np.random.default_rng(5)
    law = Law(False, 1.0, 100.0)
    ps = []
    for _ in range(20):
        x = law.sample(1.5, 300, rng)
        cmp = compare_alternatives(x, fit_power_law(x, xmin=1.0, xmax=100.0))
        ps.append({t["alternative"]: t for t in cmp.tests}["power_law_cutoff"]["p_value"])
    ps = np.array(ps)
    assert 0.2 <= np.mean(ps == 1.0) <= 0.8  # binomial(20, 1/2): +-2.7 sd
    assert np.all((ps == 1.0) | (ps <= 0.5))
    assert np.mean(ps < 0.05) <= 0.25
