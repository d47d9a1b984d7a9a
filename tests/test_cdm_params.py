"""cdm.Params (validation, presets, serialisation) and the threshold distributions."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

import cdm
from cdm import ParameterError, Params, Uniform, Weibull


def test_paper_preset_values():
    p = Params.preset("paper")
    assert (p.N0, p.E0, p.d0, p.alpha, p.a, p.q, p.K, p.beta) == (
        784, 4600.0, 3.0, 1.5, 1.01, 1.01, 87, 0.01)
    assert p.disorder == Weibull(1.0)
    assert p.tau == 1.0
    assert p.eps_d == pytest.approx((3.0 / 4600.0) ** (1 / 1.5), rel=1e-15)
    assert p == Params()  # the defaults are the paper preset


def test_literal_preset_values():
    p = Params.preset("literal")
    assert (p.alpha, p.K, p.disorder) == (1.0, 100, Weibull(2.0))
    assert p.eps_d == pytest.approx(3.0 / 4600.0, rel=1e-15)


def test_preset_with_changes_and_unknown_preset():
    assert Params.preset("paper", K=10).K == 10
    with pytest.raises(ParameterError, match="preset"):
        Params.preset("nope")


def test_replace_rederives_eps_d_unless_given():
    p = Params.preset("paper")
    assert p.replace(d0=6.0).eps_d == pytest.approx((6.0 / 4600.0) ** (1 / 1.5))
    g = p.replace(eps_d=0.02)
    assert g.eps_d == 0.02
    assert g.replace(d0=6.0).eps_d == 0.02  # given explicitly: kept
    with pytest.raises(ParameterError, match="nonsense"):
        p.replace(nonsense=1)


@pytest.mark.parametrize("p", [
    Params.preset("paper"),
    Params.preset("literal", K=math.inf),
    Params(disorder=Uniform(0.2, 1.5), eps_d=0.02, beta=0.0),
    Params(a_minus_1=1e-12, q=1.0 + 1e-12, K=1000),
])
def test_to_dict_from_dict_roundtrip_through_json(p):
    d = json.loads(json.dumps(p.to_dict()))
    q = Params.from_dict(d)
    assert q == p
    assert q.eps_d == p.eps_d
    assert q.to_dict() == p.to_dict()


def test_to_dict_format():
    d = Params.preset("paper", K=math.inf).to_dict()
    assert d["K"] == "inf"
    assert d["disorder"] == {"kind": "weibull", "m": 1.0}


def test_a_minus_1_keeps_tiny_differences():
    p = Params(a_minus_1=1e-13, q=1.0, K=math.inf)
    assert p.am1 == 1e-13
    assert p.ln_a == pytest.approx(1e-13, rel=1e-12)
    # eps_c from L_c = ln a - ln(a - 1): finite and exact even though a rounds to 1 + 1e-13
    Lc = math.log1p(1e-13) - math.log(1e-13)
    assert cdm.eps_c(p) == pytest.approx(p.eps_d * Lc ** (1 / 1.5), rel=1e-12)


@pytest.mark.parametrize("kw, name", [
    ({"N0": 0}, "N0"), ({"N0": 1.5}, "N0"), ({"N0": True}, "N0"),
    ({"K": 0}, "K"), ({"K": 2.5}, "K"), ({"K": -math.inf}, "K"), ({"K": "many"}, "K"),
    ({"a": 0.0}, "a"), ({"a": -1.0}, "a"), ({"q": 0.0}, "q"),
    ({"beta": -0.01}, "beta"), ({"alpha": 0.0}, "alpha"), ({"alpha": math.nan}, "alpha"),
    ({"E0": 0.0}, "E0"), ({"d0": -3.0}, "d0"), ({"eps_d": 0.0}, "eps_d"),
    ({"E0": math.inf}, "E0"), ({"disorder": {"kind": "pareto"}}, "disorder"),
])
def test_invalid_parameters_raise_naming_them(kw, name):
    with pytest.raises(ParameterError, match=rf"^{name}\b"):
        Params(**kw)


@pytest.mark.parametrize("make, name", [
    (lambda: Weibull(0.0), "Weibull m"), (lambda: Weibull(math.inf), "Weibull m"),
    (lambda: Uniform(1.0, 1.0), "Uniform hi"), (lambda: Uniform(-1.0, 1.0), "Uniform lo"),
])
def test_invalid_disorder_raises(make, name):
    with pytest.raises(ParameterError, match=name):
        make()


def test_parameter_error_is_a_value_error():
    with pytest.raises(ValueError):
        Params(N0=-1)


# --------------------------------------------------------------------------- disorder
def test_weibull_survival_never_one_minus_cdf():
    w = Weibull(1.0)
    # at y = 50, 1 - cdf is exactly 0 in float64, the survival function is not
    assert 1.0 - w.cdf(50.0) == 0.0
    assert w.sf(50.0) == pytest.approx(math.exp(-50.0), rel=1e-14)
    assert w.logsf(800.0) == -800.0
    # tiny y: cdf = y^m without cancellation
    assert Weibull(2.0).cdf(1e-10) == pytest.approx(1e-20, rel=1e-12)
    assert Weibull(2.0).logcdf(1e-10) == pytest.approx(math.log(1e-20), rel=1e-12)


@pytest.mark.parametrize("dist", [Weibull(1.0), Weibull(2.0), Weibull(0.7), Uniform(0.3, 2.0)])
def test_hazard_inverse_and_density(dist):
    y = np.linspace(0.35, 1.9, 40)  # inside the support of every case
    assert np.allclose(dist.hazard_inv(dist.cum_hazard(y)), y, rtol=1e-12)
    assert np.allclose(dist.cdf(y) + dist.sf(y), 1.0, rtol=1e-14)
    # pdf is the derivative of the cdf (central differences, error O(h^2))
    h = 1e-6
    num = (dist.cdf(y + h) - dist.cdf(y - h)) / (2 * h)
    assert np.allclose(dist.pdf(y), num, rtol=1e-6)


@pytest.mark.parametrize("dist", [Weibull(1.5), Uniform(0.2, 1.0)])
def test_sampling_follows_the_cdf(dist):
    x = dist.sample(np.random.default_rng(11), 20000)
    assert stats.kstest(x, dist.cdf).pvalue > 1e-3


def test_uniform_support_edges():
    u = Uniform(0.0, 1.0)
    assert u.hazard_inv(np.inf) == 1.0
    assert u.cum_hazard(1.0) == np.inf
    assert u.cdf(-1.0) == 0.0 and u.cdf(2.0) == 1.0


def test_d0_may_be_omitted_when_eps_d_is_given():
    p = Params(eps_d=0.02, d0=None)
    assert p.eps_d == 0.02
    assert Params.from_dict(json.loads(json.dumps(p.to_dict()))) == p
    with pytest.raises(ParameterError, match=r"^d0"):
        Params(d0=None)


def test_numpy_scalars_are_accepted_and_normalised():
    p = Params(N0=np.int64(100), K=np.int64(87), beta=np.float32(0.01))
    assert type(p.N0) is int and type(p.K) is int and type(p.beta) is float
    json.dumps(p.to_dict())
