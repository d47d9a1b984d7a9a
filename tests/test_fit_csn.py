"""Clauset, Shalizi & Newman (2009) table 6.1 on the data sets that ``powerlaw`` ships."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest

from aekit.fit import fit_power_law
from aekit.fit.xmin import scan_xmin

powerlaw = pytest.importorskip("powerlaw")
# real data sets are often upper-truncated: the fits say so in a FitWarning, not the point here
pytestmark = pytest.mark.filterwarnings("ignore::aekit.fit.FitWarning")
DATA = os.path.join(os.path.dirname(powerlaw.__file__), "reference_data")


def _load(name: str) -> np.ndarray:
    return np.loadtxt(os.path.join(DATA, f"{name}.txt"))


# name, discrete, CSN xmin (data units), CSN n_tail, CSN alpha, CSN error of alpha
CSN = [
    ("words", True, 7, 2958, 1.95, 0.02),
    ("terrorism", True, 12, 547, 2.4, 0.2),
    ("blackouts", False, 230000, 59, 2.3, 0.3),
    ("cities", False, 52457, 580, 2.37, 0.08),  # CSN print 52.46 thousand
    # CSN print n_tail = 211 for fires, but 521 of the shipped values are >= 6324 (powerlaw
    # finds the same): the table's 211 is not reproducible from these data
    ("fires", False, 6324, 521, 2.2, 0.3),
    ("flares", False, 323, 1711, 1.79, 0.02),
]


@pytest.mark.parametrize(("name", "discrete", "xmin", "n_tail", "alpha", "err"), CSN)
def test_csn_table_xmin_ntail_alpha(name, discrete, xmin, n_tail, alpha, err):
    # CSN's own statistic (left-limit ECDF for continuous data) reproduces every xmin
    fit = fit_power_law(_load(name), discrete=discrete, xmin="auto", ks="csn")
    assert fit.xmin == xmin
    assert fit.n_tail == n_tail
    assert abs(fit.alpha - alpha) <= err
    assert fit.sigma == pytest.approx((fit.alpha - 1) / np.sqrt(fit.n_tail), rel=0.05)


@pytest.mark.parametrize(("name", "discrete", "xmin", "n_tail", "alpha", "err"), CSN)
def test_exact_ks_differs_from_csn_only_for_cities(name, discrete, xmin, n_tail, alpha, err):
    # with the exact two-sided supremum only cities moves (to 52648, 576 points, KS 0.01942
    # vs 0.01946 at CSN's 52457): the two statistics differ by <= 1/n_tail
    fit = fit_power_law(_load(name), discrete=discrete, xmin="auto")
    if name == "cities":
        assert (fit.xmin, fit.n_tail) == (52648, 576)
    else:
        assert (fit.xmin, fit.n_tail) == (xmin, n_tail)
    assert abs(fit.alpha - alpha) <= err


@pytest.mark.parametrize(
    ("name", "scale", "xmin", "n_tail", "alpha", "err"),
    [("quakes", 1e3, 0.794, 11697, 1.64, 0.04), ("surnames", 1e3, 111.92, 239, 2.5, 0.2)],
)
def test_csn_quakes_and_surnames(name, scale, xmin, n_tail, alpha, err):
    """Continuous data with many ties: CSN's alpha at CSN's xmin; our scan finds it too."""
    x = _load(name) / scale
    fixed = fit_power_law(x, xmin=xmin * 0.9999)
    assert fixed.n_tail == n_tail
    assert abs(fixed.alpha - alpha) <= err
    scanned = fit_power_law(x, xmin="auto")
    assert scanned.xmin == pytest.approx(xmin, rel=1e-3)
    assert scanned.n_tail == n_tail


def test_agrees_with_powerlaw_where_it_is_right():
    """Untruncated continuous fit at a known xmin: same MLE to 1e-6, and CSN's KS scan."""
    rng = np.random.default_rng(11)
    for a in (1.7, 2.5, 3.5):
        x = (1 - rng.random(3000)) ** (-1 / (a - 1)) * 2.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = powerlaw.Fit(x, xmin=2.0, verbose=False).power_law.alpha
        ours = fit_power_law(x, xmin=2.0).alpha
        if a <= 3:  # powerlaw clamps its exponents to [0, 3]
            assert ours == pytest.approx(ref, abs=1e-6)
        else:
            assert ours > 3.3 and ref <= 3.0 + 1e-9


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("discrete", [False, True])
def test_branch_and_bound_equals_exhaustive_scan(seed, discrete):
    rng = np.random.default_rng(seed)
    if discrete:
        x = np.concatenate([rng.integers(1, 8, 1500), np.floor((1 - rng.random(2500)) ** -1.0 * 5)])
    else:
        x = np.concatenate([rng.random(2000) * 3 + 0.1, (1 - rng.random(2500)) ** (-1 / 1.5) * 2])
    x = np.sort(x)
    fast = scan_xmin(x, discrete=discrete, min_tail=10)
    full = scan_xmin(x, discrete=discrete, min_tail=10, exhaustive=True)
    assert fast.xmin == full.xmin and fast.ks == pytest.approx(full.ks, rel=1e-12)
    assert fast.n_exact < full.n_exact or full.n_candidates < 300
