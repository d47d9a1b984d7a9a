"""Monte Carlo engines of cdm: exact laws, agreement between engines, reproducibility.

Tolerances: counts are compared with Pearson chi-square (expected counts >= 20 per bin),
strain distributions with two-sample KS, means with 4 standard errors; all seeds fixed.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import cdm
from cdm import NumericalError, ParameterError, Params, Weibull
from cdm.engines import make_births, run_records
from cdm.simulate import CATALOG_COLUMNS, lattice_positions, time_order

REF = Params(alpha=1.0, disorder=Weibull(2.0), eps_d=0.02, a=1.01, q=1.01, K=100, beta=0.0)


def binned_chi2(counts: np.ndarray, expected: np.ndarray, min_expected: float = 20.0):
    """Pearson chi-square after merging neighbouring sizes until each bin expects >= 20."""
    edges, acc = [0], 0.0
    for i, e in enumerate(expected):
        acc += e
        if acc >= min_expected:
            edges.append(i + 1)
            acc = 0.0
    if edges[-1] != expected.size:
        edges[-1] = expected.size
    c = np.add.reduceat(counts, edges[:-1])
    e = np.add.reduceat(expected, edges[:-1])
    chi2 = float(np.sum((c - e) ** 2 / e))
    return chi2, len(c)


def two_sample_size_p(a: np.ndarray, b: np.ndarray, K: int) -> float:
    """Chi-square test of homogeneity of two size samples on log-spaced bins."""
    bins = np.unique(np.concatenate([np.arange(1, 11),
                                     np.round(np.geomspace(11, K + 1, 12)).astype(int)]))
    bins = np.append(bins, np.inf)
    tab = np.array([np.histogram(a, bins)[0], np.histogram(b, bins)[0]])
    tab = tab[:, tab.sum(axis=0) > 0]
    return float(stats.chi2_contingency(tab)[1])


# --------------------------------------------------------------------------- catalog contract
def test_catalog_contract_columns_types_and_metadata():
    p = Params.preset("paper")
    df = cdm.simulate(p, 0.1, seed=1)
    assert tuple(df.columns) == CATALOG_COLUMNS
    for c in ("event_id", "line_id", "k_before", "s"):
        assert df[c].dtype == np.int64
    assert np.array_equal(df["event_id"], np.arange(len(df)))
    assert df["eps"].is_monotonic_increasing
    assert np.allclose(df["time_s"], df["eps"] * 0.1 / (1e-3 / 60), rtol=1e-15)
    assert df["time_s"].iloc[-1] <= 600.0 + 1e-9
    births = -0.01 * np.log1p(-(df["line_id"] + 0.5) / 784)
    assert np.allclose(df["eps_star"], births, rtol=1e-14)
    x = df["eps"] - df["eps_star"]
    dF = 4600.0 * 1.01 ** df["k_before"] * (1.01 ** df["s"] - 1) * x**1.5
    assert np.allclose(df["df_n"], dF, rtol=1e-11)
    assert np.array_equal(df["amp_src"], df["s"].astype(float))
    assert (np.hypot(df["x_m"], df["y_m"]) <= 0.07 + 1e-12).all()
    assert ((df["z_m"] >= 0) & (df["z_m"] <= 0.1)).all()
    meta = df.attrs["metadata"]
    assert Params.from_dict(meta["params"]) == p
    assert meta["seed"] == 1 and meta["method"] == "records" and meta["births"] == "stratified"
    assert {"eps_max", "height_m", "speed_m_s", "radius_m", "gamma"} <= set(meta)
    # the paper preset loaded to eps = 0.1 gives about 3960 events (spec section 8)
    expected = 784 * cdm.size_distribution(p, np.arange(1, 88), 0.1).sum()
    assert abs(len(df) - expected) < 4 * math.sqrt(expected)


def test_gamma_and_geometry_options():
    df = cdm.simulate(REF.replace(N0=500), 0.05, seed=2, gamma=1.5, height_m=0.2,
                      radius_m=0.05, speed_m_s=1e-4)
    assert np.allclose(df["amp_src"], df["s"] ** 1.5)
    assert np.allclose(df["time_s"], df["eps"] * 0.2 / 1e-4)
    assert (np.hypot(df["x_m"], df["y_m"]) <= 0.05 + 1e-12).all()
    assert df["z_m"].max() <= 0.2


def test_lattice_positions_unique_inside_disk():
    x, y = lattice_positions(784, 0.07, np.random.default_rng(0))
    assert x.size == 784
    assert len(set(zip(x.round(12), y.round(12), strict=True))) == 784
    assert (np.hypot(x, y) <= 0.07 + 1e-12).all()
    pitch = 2 * 0.07 / math.sqrt(784 * 4 / math.pi)
    d = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :])
    np.fill_diagonal(d, np.inf)
    assert np.median(d.min(axis=1)) == pytest.approx(pitch, rel=1e-9)


def test_time_order_equals_stable_argsort():
    rng = np.random.default_rng(3)
    e = rng.random(100000) * 0.1
    e[:5000] = 0.05  # ties
    e[5000:6000] = np.nextafter(0.05, 1)  # neighbours that share the packed high bits
    assert np.array_equal(time_order(e), np.argsort(e, kind="stable"))


# --------------------------------------------------------------------------- reproducibility
def test_same_seed_same_catalog_bit_for_bit():
    p = Params.preset("paper")
    for method in ("records", "matrix"):
        a = cdm.simulate(p, 0.1, seed=123, method=method, births="random")
        b = cdm.simulate(p, 0.1, seed=123, method=method, births="random")
        pd.testing.assert_frame_equal(a, b, check_exact=True)
        assert a.attrs == b.attrs
    c = cdm.simulate(p, 0.1, seed=124)
    assert not c["eps"].equals(cdm.simulate(p, 0.1, seed=123)["eps"])


def test_seed_sequence_is_not_mutated_and_reproduces():
    p = Params.preset("paper")
    ss = np.random.SeedSequence(99).spawn(3)[1]
    a = cdm.simulate(p, 0.05, seed=ss)
    b = cdm.simulate(p, 0.05, seed=ss)
    assert ss.n_children_spawned == 0
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    # the recorded seed reproduces the catalog
    again = cdm.simulate(p, 0.05, seed=a.attrs["metadata"]["seed"])
    pd.testing.assert_frame_equal(a, again, check_exact=True)
    fresh = cdm.simulate(p, 0.05)
    pd.testing.assert_frame_equal(
        fresh, cdm.simulate(p, 0.05, seed=fresh.attrs["metadata"]["seed"]), check_exact=True)


# --------------------------------------------------------------------------- exact laws
@pytest.mark.parametrize("K, N0", [(10, 5000), (100, 20000), (1000, 20000)])
def test_full_loading_events_restructurings_and_one_over_s(K, N0):
    p = REF.replace(K=K, N0=N0)
    df = cdm.simulate(p, math.inf, seed=K)
    per_line = np.bincount(df["line_id"], minlength=N0)
    se = per_line.std(ddof=1) / math.sqrt(N0)
    assert abs(per_line.mean() - cdm.harmonic(K)) < 4 * se
    restruct = np.bincount(df["line_id"], weights=df["s"], minlength=N0)
    assert (restruct == K).all()  # every line ends at exactly K restructurings
    counts = np.bincount(df["s"], minlength=K + 1)[1:]
    chi2, dof = binned_chi2(counts, N0 / np.arange(1, K + 1))
    assert chi2 / dof < 1.5
    assert stats.chi2.sf(chi2, dof) > 1e-3


def test_partial_loading_D_is_P0_to_the_s_over_s():
    p = REF.replace(K=200, N0=30000)
    em = 0.05  # P0 = 1 - exp(-6.25) = 0.998
    df = cdm.simulate(p, em, seed=8)
    s = np.arange(1, 201)
    expected = 30000 * cdm.size_distribution(p, s, em)
    P = -math.expm1(-((em / 0.02) ** 2))
    assert expected == pytest.approx(30000 * P**s / s, rel=1e-12)
    counts = np.bincount(df["s"], minlength=201)[1:]
    chi2, dof = binned_chi2(counts, expected)
    assert stats.chi2.sf(chi2, dof) > 1e-3 and chi2 / dof < 1.5


def test_creation_size_distribution_matches_simulation():
    p = Params.preset("paper", N0=20000)
    df = cdm.simulate(p, 0.04, seed=9)
    s = np.arange(1, 88)
    expected = 20000 * cdm.size_distribution(p, s, 0.04)
    chi2, dof = binned_chi2(np.bincount(df["s"], minlength=88)[1:], expected)
    assert stats.chi2.sf(chi2, dof) > 1e-3


def test_K_inf_stopped_at_eps_c_gives_a_power_minus_s_over_s():
    p = REF.replace(K=math.inf, N0=20000)
    ec = cdm.eps_c(p)
    df = cdm.simulate(p, ec, seed=10)
    smax = int(df["s"].max())
    s = np.arange(1, smax + 200)
    expected = 20000 * 1.01 ** (-s) / s
    counts = np.bincount(df["s"], minlength=s.size + 1)[1:s.size + 1]
    chi2, dof = binned_chi2(counts, expected)
    assert stats.chi2.sf(chi2, dof) > 1e-3


def test_K_inf_beyond_eps_c_raises_numerical_error():
    with pytest.raises(NumericalError, match="K = inf"):
        cdm.simulate(Params.preset("paper", K=math.inf), 0.1, seed=1)


# --------------------------------------------------------------------------- engines agree
@pytest.mark.slow
def test_records_matrix_stepped_agree_in_distribution():
    p = Params.preset("paper", N0=2000)
    cats = {
        "records": cdm.simulate(p, 0.05, seed=7, method="records"),
        "matrix": cdm.simulate(p, 0.05, seed=7, method="matrix"),
        "stepped": cdm.simulate(p, 0.05, seed=7, method="stepped", d_eps=2e-5),
    }
    for a, b in (("records", "matrix"), ("records", "stepped"), ("matrix", "stepped")):
        assert two_sample_size_p(cats[a]["s"], cats[b]["s"], 87) > 1e-3, (a, b)
        assert stats.ks_2samp(cats[a]["eps"], cats[b]["eps"]).pvalue > 1e-3, (a, b)


@pytest.mark.slow
def test_stepped_converges_mean_size_bias():
    p = Params.preset("paper", N0=100000)
    s = np.arange(1, 88)
    D = cdm.size_distribution(p, s, 0.1)
    exact = float((s * D).sum() / D.sum())
    rec = cdm.simulate(p, 0.1, seed=5)
    se = rec["s"].std() / math.sqrt(len(rec)) / exact
    assert abs(rec["s"].mean() / exact - 1) < 4 * se  # the exact engine: no bias
    bias3 = cdm.simulate(p, 0.1, seed=5, method="stepped", d_eps=1e-3)["s"].mean() / exact - 1
    bias4 = cdm.simulate(p, 0.1, seed=5, method="stepped", d_eps=1e-4)["s"].mean() / exact - 1
    assert bias4 < 0.01  # merged avalanches: +0.8 % at 1e-4 (spec section 5.3)
    assert bias3 > bias4 + 4 * se  # and it grows with the step (+5 % or more at 1e-3)
    assert bias3 > 0.03


def test_matrix_equals_records_law_for_tau_1_at_larger_N0():
    p = REF.replace(K=300, N0=20000)
    a = cdm.simulate(p, 0.06, seed=21, method="records")
    b = cdm.simulate(p, 0.06, seed=22, method="matrix")
    assert two_sample_size_p(a["s"], b["s"], 300) > 1e-3
    assert stats.ks_2samp(a["eps"], b["eps"]).pvalue > 1e-3


# --------------------------------------------------------------------------- stress
@pytest.mark.slow
def test_mc_stress_matches_eq1_z_scores():
    p = Params.preset("paper", N0=100000)
    grid = np.array([0.005, 0.02, 0.05, 0.1])
    theory = cdm.sigma(p, grid)
    z = []
    for seed in range(6):
        df = cdm.simulate(p, 0.1, seed=seed, births="random")  # i.i.d. lines: exact s.e.
        st = cdm.stress_along_catalog(df, grid, sem=True)
        z.extend((st["sigma_over_E0"] - theory) / st["sigma_sem"])
    z = np.asarray(z)
    rms = float(np.sqrt(np.mean(z**2)))
    assert 0.5 < rms < 1.6, z
    assert np.abs(z).max() < 4.5


def test_stress_alpha1_exact_path_equals_grid_path():
    from cdm.stress import _on_grid

    p = Params.preset("literal", N0=3000)
    df = cdm.simulate(p, 0.01, seed=4)
    g = np.linspace(0.0, 0.01, 37)
    exact = cdm.stress_along_catalog(df, g)["sigma_over_E0"].to_numpy()
    births = -p.beta * np.log1p(-(np.arange(3000) + 0.5) / 3000)
    jump = 1.01 ** df["k_before"].to_numpy() * (1.01 ** df["s"].to_numpy() - 1)
    grid, _ = _on_grid(g, births, df["line_id"].to_numpy(), df["eps"].to_numpy(), jump, 1.0)
    assert exact == pytest.approx(grid, rel=1e-10, abs=1e-18)
    st = cdm.stress_along_catalog(df, g)
    assert np.allclose(st["force_n"], 3000 * 4600.0 * st["sigma_over_E0"])


@pytest.mark.parametrize("tau", [1.02, 1 / 1.02])
def test_general_tau_matrix_stress_vs_product_formula(tau):
    p = REF.replace(q=1.01 / tau, K=50, N0=20000)
    assert p.tau == pytest.approx(tau)
    df = cdm.simulate(p, 0.1, seed=3)
    assert df.attrs["metadata"]["method"] == "matrix"
    g = np.array([0.01, 0.02, 0.04, 0.06, 0.1])
    st = cdm.stress_along_catalog(df, g, sem=True)
    th = cdm.sigma(p, g)
    assert np.abs(st["sigma_over_E0"] / th - 1).max() < 0.01
    assert np.abs((st["sigma_over_E0"] - th) / st["sigma_sem"]).max() < 4.5


@pytest.mark.slow
def test_general_tau_stepped_agrees_with_matrix():
    p = REF.replace(q=1.01 / 1.02, K=50, N0=4000)
    a = cdm.simulate(p, 0.08, seed=3, method="matrix")
    b = cdm.simulate(p, 0.08, seed=4, method="stepped", d_eps=2e-5)
    assert two_sample_size_p(a["s"], b["s"], 50) > 1e-3
    assert stats.ks_2samp(a["eps"], b["eps"]).pvalue > 1e-3


# --------------------------------------------------------------------------- errors
@pytest.mark.parametrize("kw, name", [
    ({"method": "fancy"}, "method"), ({"eps_max": 0.0}, "eps_max"),
    ({"eps_max": -1.0}, "eps_max"), ({"seed": -3}, "seed"), ({"seed": "abc"}, "seed"),
    ({"births": "poisson"}, "births"), ({"height_m": 0.0}, "height_m"),
    ({"method": "stepped", "d_eps": -1.0}, "d_eps"),
    ({"method": "stepped", "eps_max": math.inf}, "eps_max"),
])
def test_simulate_invalid_arguments(kw, name):
    args = {"eps_max": 0.05, **kw}
    eps_max = args.pop("eps_max")
    with pytest.raises(ParameterError, match=rf"^{name}\b"):
        cdm.simulate(REF, eps_max, **args)


def test_engine_choice_errors():
    with pytest.raises(ParameterError, match="records"):
        cdm.simulate(REF.replace(q=1.0), 0.05, method="records")
    with pytest.raises(ParameterError, match="matrix"):
        cdm.simulate(REF.replace(K=math.inf), 0.02, method="matrix")
    with pytest.raises(ParameterError, match="params"):
        cdm.simulate({"N0": 10}, 0.05)


@pytest.mark.parametrize("method", ["records", "matrix", "stepped"])
def test_empty_catalog_keeps_the_contract(method):
    df = cdm.simulate(Params.preset("paper"), 1e-6, seed=1, method=method)  # no line born yet
    assert len(df) == 0 and tuple(df.columns) == CATALOG_COLUMNS
    assert df["s"].dtype == np.int64 and df["eps"].dtype == np.float64
    assert (cdm.stress_along_catalog(df, [1e-6])["sigma_over_E0"] == 0).all()


def test_records_blocks_grow_past_a_low_estimate(monkeypatch):
    # more lines than one block: blocks are copied into arrays sized from the expected count;
    # an estimate far too low must grow them without changing a single event
    import cdm.engines as eng

    p = Params.preset("paper", N0=eng._BLOCK + 5000)
    b = make_births(p)
    ref = run_records(p, b, 0.1, np.random.default_rng(4))
    n_exp = eng._expected_records(p, b, 0.1)
    assert ref["s"].size < n_exp < 1.2 * ref["s"].size  # Poisson count + 6 sigma
    monkeypatch.setattr(eng, "_expected_records", lambda *a: 10)
    low = run_records(p, b, 0.1, np.random.default_rng(4))
    for key in ref:
        assert np.array_equal(ref[key], low[key])
