"""cdm.fit_curve (recovery within the stated uncertainty) and the power-law exponent helper."""

from __future__ import annotations

import numpy as np
import pytest

import cdm
from cdm import ParameterError, Params, Weibull


def test_paper_preset_power_law_exponent():
    p = Params.preset("paper")
    eps = np.linspace(0.0, 0.1, 1001)
    F = cdm.force(p, eps)
    # spec section 8: 2.63 over [0.005, 0.05] on a uniform strain grid
    assert cdm.power_law_exponent(eps, F, 0.005, 0.05) == pytest.approx(2.63, abs=0.01)
    # the curve starts with zero slope (gradual creation)
    assert F[1] / eps[1] < 1e-3 * F[-1] / eps[-1]


def test_power_law_exponent_exact_on_a_power_law_and_errors():
    e = np.geomspace(1e-3, 1, 50)
    assert cdm.power_law_exponent(e, 3.0 * e**2.5, 0.01, 0.5) == pytest.approx(2.5, rel=1e-12)
    with pytest.raises(ParameterError, match="lo, hi"):
        cdm.power_law_exponent(e, e, 0.5, 0.1)
    with pytest.raises(ParameterError, match="eps"):
        cdm.power_law_exponent(e, e, 2.0, 3.0)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_fit_curve_recovers_parameters_within_uncertainty(seed):
    true = Params.preset("paper")
    eps = np.linspace(0.001, 0.1, 300)
    F = cdm.force(true, eps)
    noise = 0.01 * F.max()
    rng = np.random.default_rng(seed)
    data = F + rng.normal(0.0, noise, eps.size)
    start = true.replace(eps_d=true.eps_d * 1.25, K=60, beta=0.014)
    fit = cdm.fit_curve(eps, data, params=start, free=("eps_d", "K", "beta"))
    assert fit.success
    truth = {"eps_d": true.eps_d, "K": 87.0, "beta": 0.01}
    for name, v in truth.items():
        assert abs(fit.values[name] - v) < 4 * fit.stderr[name], (name, fit.values, fit.stderr)
        assert fit.stderr[name] < 0.1 * v  # informative, not a huge error bar
    # residual scatter equals the injected noise (chi-square per dof ~ 1)
    assert fit.rms == pytest.approx(noise, rel=0.15)
    assert fit.residuals.shape == eps.shape
    assert round(fit.values["K"]) == fit.params.K
    assert fit.params.eps_d == pytest.approx(fit.values["eps_d"])


def test_fit_curve_with_known_noise_and_disorder_shape():
    true = Params.preset("paper", disorder=Weibull(1.3))
    eps = np.linspace(0.001, 0.1, 250)
    noise = 0.005 * cdm.force(true, 0.1)
    data = cdm.force(true, eps) + np.random.default_rng(7).normal(0.0, noise, eps.size)
    start = true.replace(disorder=Weibull(1.0), eps_d=true.eps_d * 0.9)
    fit = cdm.fit_curve(eps, data, params=start, free=("eps_d", "m"), sigma_n=noise)
    assert abs(fit.values["m"] - 1.3) < 4 * fit.stderr["m"]
    assert abs(fit.values["eps_d"] - true.eps_d) < 4 * fit.stderr["eps_d"]
    assert fit.params.disorder == Weibull(fit.values["m"])
    d = fit.to_dict()
    assert set(d["values"]) == {"eps_d", "m"}


def test_fit_curve_argument_errors():
    eps = np.linspace(0.001, 0.1, 20)
    F = cdm.force(Params.preset("paper"), eps)
    with pytest.raises(ParameterError, match="free"):
        cdm.fit_curve(eps, F, free=("gamma",))
    with pytest.raises(ParameterError, match="free"):
        cdm.fit_curve(eps, F, free=())
    with pytest.raises(ParameterError, match="eps"):
        cdm.fit_curve(eps[:3], F[:3], free=("eps_d", "K", "beta"))
    with pytest.raises(ParameterError, match="force"):
        cdm.fit_curve(eps, F[:-1])
    with pytest.raises(ParameterError, match="sigma_n"):
        cdm.fit_curve(eps, F, sigma_n=-1.0)


def test_fit_reports_an_overflowing_start_instead_of_a_wrong_answer():
    true = Params.preset("paper", a=1.5, q=1.5, K=20, beta=0.0)
    eps = np.linspace(0.001, 0.1, 120)
    data = cdm.force(true, eps, form="fixed")
    start = true.replace(K=1700)  # a^K = e^689: trial points overflow float64
    with pytest.raises(cdm.NumericalError, match="fit_curve"):
        cdm.fit_curve(eps, data, params=start, free=("eps_d", "K"), form="fixed")
