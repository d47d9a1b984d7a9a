"""Every failure mode of the spec: a clear FitError / ParameterError or a stated filter."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from aekit.errors import FitError, ParameterError
from aekit.fit import FitWarning, fit_power_law


@pytest.fixture
def pl():
    return (1 - np.random.default_rng(1).random(500)) ** (-1 / 1.5)


@pytest.mark.parametrize(
    ("bad", "word"),
    [(np.nan, "NaN"), (np.inf, "infinite"), (-np.inf, "infinite"), (0.0, "zero or negative"),
     (-3.0, "zero or negative")],
)
def test_invalid_values_raise_with_count(pl, bad, word):
    x = np.append(pl, [bad, bad])
    with pytest.raises(FitError, match=rf"2 {word}"):
        fit_power_law(x)


def test_drop_invalid_states_the_filter(pl):
    x = np.concatenate([pl, [np.nan, np.inf, 0.0, -1.0]])
    fit = fit_power_law(x, drop_invalid=True)
    clean = fit_power_law(pl)
    assert fit.n == pl.size and fit.n_dropped == 4
    assert "dropped 4 of 504" in fit.filter_note and "1 NaN" in fit.filter_note
    assert "dropped 4" in fit.summary()
    assert fit.alpha == clean.alpha


def test_one_nan_does_not_break_the_scan_when_dropped(pl):
    fit = fit_power_law(np.append(pl, np.nan), xmin="auto", drop_invalid=True)
    assert fit.n == pl.size


@pytest.mark.parametrize("x", [[], [2.0], [np.nan, 1.0]])
def test_too_few_points(x):
    with pytest.raises(FitError):
        fit_power_law(x, drop_invalid=True)


def test_fewer_than_min_tail_in_range(pl):
    with pytest.raises(FitError, match="min_tail=10"):
        fit_power_law(pl, xmin=float(np.sort(pl)[-5]))
    fit = fit_power_law(pl, xmin=float(np.sort(pl)[-5]), min_tail=5)
    assert fit.n_tail == 5


def test_all_equal_data():
    with pytest.raises(FitError, match="all 20 values in the range are equal"):
        fit_power_law(np.full(20, 3.0))
    with pytest.raises(FitError, match="equal"):
        fit_power_law(np.full(20, 3.0), discrete=True, xmin=3, xmax=10)


def test_xmin_above_the_data(pl):
    with pytest.raises(FitError, match="above the largest value"):
        fit_power_law(pl, xmin=pl.max() * 2)


def test_xmin_at_the_maximum_is_an_error_not_alpha_3(pl):
    with pytest.raises(FitError):
        fit_power_law(pl, xmin=pl.max(), min_tail=2)


def test_scan_respects_min_tail(pl):
    fit = fit_power_law(pl, xmin="auto", min_tail=100)
    assert fit.n_tail >= 100
    with pytest.raises(FitError, match="min_tail=501"):
        fit_power_law(pl, xmin="auto", min_tail=501)
    with pytest.raises(FitError, match="no candidate xmin"):
        fit_power_law(np.full(50, 3.0), xmin="auto")


def test_discrete_requires_integers(pl):
    with pytest.raises(FitError, match="non-integer"):
        fit_power_law(pl, discrete=True)
    with pytest.raises(ParameterError, match="integer"):
        fit_power_law(np.floor(pl), discrete=True, xmin=1.5)


@pytest.mark.parametrize(
    ("kw", "word"),
    [({"xmin": "best"}, "xmin"), ({"xmin": -1.0}, "xmin"), ({"xmax": 0.0}, "xmax"),
     ({"ci_level": 1.5}, "ci_level"), ({"min_tail": 1}, "min_tail"),
     ({"bootstrap": -1}, "bootstrap"), ({"reference_err": 0.05}, "reference"),
     ({"ks": "two"}, "ks")],
)
def test_bad_parameters(pl, kw, word):
    with pytest.raises(ParameterError, match=word):
        fit_power_law(pl, xmin=kw.pop("xmin", "auto") if "ks" in kw else kw.pop("xmin", None),
                      **kw)


def test_xmax_below_xmin(pl):
    with pytest.raises(FitError, match="xmax"):
        fit_power_law(pl, xmin=2.0, xmax=1.5)


def test_exponent_one_without_xmax_is_flagged():
    """1/x on [1, 100] fitted untruncated gives ~1.4-2.0: the result says why it is wrong."""
    u = np.random.default_rng(2).random(2000)
    x = 100.0**u
    with pytest.warns(FitWarning) as rec:
        fit = fit_power_law(x, xmin=1.0)
    assert any("upper-truncated" in str(r.message) for r in rec)
    assert 1.3 < fit.alpha < 2.0
    assert any("close to 1" in n for n in fit.notes)
    good = fit_power_law(x, xmin=1.0, xmax=100.0)
    assert abs(good.alpha - 1.0) < 4 * good.sigma and not good.notes


def test_clean_power_law_raises_no_warning(pl):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit_power_law(pl, xmin=1.0)


def test_truncated_fit_below_alpha_one():
    rng = np.random.default_rng(3)
    u = rng.random(3000)
    beta = -0.5  # alpha = 0.5 on [1, 100]
    x = np.exp(-np.log1p(u * np.expm1(-beta * np.log(100))) / beta)
    fit = fit_power_law(x, xmin=1.0, xmax=100.0)
    assert abs(fit.alpha - 0.5) < 4 * fit.sigma


def test_heavy_upper_truncation():
    """alpha = 2.5 on [1, 1.5]: almost flat log range; the fit still finds the exponent."""
    from aekit.fit.core import Law

    x = Law(False, 1.0, 1.5).sample(2.5, 5000, np.random.default_rng(4))
    fit = fit_power_law(x, xmin=1.0, xmax=1.5)
    assert abs(fit.alpha - 2.5) < 4 * fit.sigma
    assert fit.sigma > 0.1  # little information in a narrow range, honestly reported


def test_discrete_data_treated_as_continuous_is_biased_and_discrete_is_not():
    from aekit.fit._laws import disc_sample

    x = disc_sample(2.5, 1.0, np.inf, 20000, np.random.default_rng(6))
    cont = fit_power_law(x, xmin=1.0)
    disc = fit_power_law(x, discrete=True, xmin=1)
    assert abs(disc.alpha - 2.5) < 4 * disc.sigma
    assert abs(cont.alpha - 2.5) > 0.3  # the continuous law is wrong for integers near xmin


def test_result_fields_and_dict(pl):
    fit = fit_power_law(pl, xmin=1.0, reference=1.5, reference_err=0.05)
    d = fit.to_dict()
    for key in ("alpha", "sigma", "ci_low", "ci_high", "xmin", "xmax", "n", "n_tail",
                "discrete", "method", "p_value", "reference"):
        assert key in d
    assert set(d["reference"]) >= {"delta", "err", "z", "consistent"}
    assert d["xmax"] is None and d["p_value"] is None
    assert fit.ci == (fit.ci_low, fit.ci_high)
    assert "reference 1.5" in fit.summary()
    import json

    json.dumps(d)


def test_reference_z_and_consistency(pl):
    fit = fit_power_law(pl, xmin=1.0, reference=fit_power_law(pl, xmin=1.0).alpha + 0.5,
                        reference_err=0.05)
    z = -0.5 / np.hypot(fit.sigma, 0.05)
    assert fit.reference["z"] == pytest.approx(z)
    assert fit.reference["consistent"] is False
    assert "not consistent" in fit.summary()


@pytest.mark.parametrize("discrete", [False, True])
def test_pdf_normalised_and_ccdf_consistent(discrete):
    from aekit.fit.core import Law

    law = Law(discrete, 2.0, 300.0)
    x = law.sample(1.3, 3000, np.random.default_rng(7))
    fit = fit_power_law(x, discrete=discrete, xmin=2.0, xmax=300.0)
    if discrete:
        k = np.arange(2, 301)
        assert fit.pdf(k).sum() == pytest.approx(1.0, rel=1e-10)
        assert fit.ccdf(k[::-1])[0] == pytest.approx(fit.pdf(300.0), rel=1e-8)
        assert fit.ccdf(2.0) == 1.0 and fit.ccdf(301.0) == 0.0
    else:
        g = np.geomspace(2.0, 300.0, 200001)
        assert np.trapezoid(fit.pdf(g), g) == pytest.approx(1.0, rel=1e-6)
        assert fit.ccdf(np.array([1.0, 2.0, 300.0, 400.0])).tolist() == pytest.approx(
            [1.0, 1.0, 0.0, 0.0], abs=1e-12)
    emp = np.mean(x >= 20.0)
    assert float(fit.ccdf(20.0)) == pytest.approx(emp, abs=4 * np.sqrt(emp / x.size))
