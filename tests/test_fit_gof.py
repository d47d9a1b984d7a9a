"""Goodness of fit (bootstrap), the Deluca-Corral range search and the ``aekit fit`` CLI."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pandas as pd
import pytest

from aekit.cli import main
from aekit.fit import fit_power_law
from aekit.fit.bootstrap import ks_rows
from aekit.fit.core import Law, ks_distance


@pytest.mark.parametrize("discrete", [False, True])
def test_vectorised_ks_equals_single_ks(discrete):
    law = Law(discrete, 1.0, 100.0 if discrete else np.inf)
    rng = np.random.default_rng(1)
    y = np.sort(law.sample(1.8, (5, 300), rng), axis=1)
    a = np.array([1.7, 1.8, 1.9, 2.0, 1.5])
    rows = ks_rows(law, a, y)
    single = [ks_distance(law, float(a[i]), y[i]) for i in range(5)]
    np.testing.assert_allclose(rows, single, rtol=1e-12)


def test_parametric_pvalue_is_uniform_under_the_null():
    """p-values of replicated true power laws: about 10 % below 0.1."""
    rng = np.random.default_rng(2)
    law = Law(False, 1.0, 100.0)
    ps = np.array([
        fit_power_law(law.sample(1.15, 300, rng), xmin=1.0, xmax=100.0, bootstrap=200,
                      seed=rng).p_value
        for _ in range(40)
    ])
    assert 0.35 <= np.mean(ps) <= 0.65
    assert np.mean(ps < 0.1) <= 0.25


def test_pvalue_rejects_a_lognormal_as_power_law():
    x = np.random.default_rng(3).lognormal(0.0, 1.0, 3000)
    x = x[x >= 1.0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = fit_power_law(x, xmin=1.0, bootstrap=200, seed=4)
    assert fit.p_value < 0.01
    assert "rejected" in fit.summary()


@pytest.mark.slow
def test_semiparametric_bootstrap_with_xmin_scan():
    rng = np.random.default_rng(5)
    x = np.concatenate([rng.random(300) * 2 + 0.5, (1 - rng.random(700)) ** (-1 / 1.5) * 2.5])
    calls = []
    fit = fit_power_law(x, xmin="auto", bootstrap=60, seed=6,
                        progress=lambda done, total: calls.append((done, total)))
    assert fit.p_value > 0.05
    assert calls[-1] == (60, 60)
    assert fit.n_bootstrap == 60 and "bootstrap" in fit.method


@pytest.mark.slow
def test_deluca_corral_finds_the_power_law_range():
    """A truncated power law on [10, 1000] between a flat body and a steep tail."""
    rng = np.random.default_rng(7)
    pl = Law(False, 10.0, 1000.0).sample(1.2, 1500, rng)
    body = rng.uniform(1.0, 10.0, 300)
    tail = 1000.0 * np.exp(rng.exponential(0.25, 50))
    fit = fit_power_law(np.concatenate([body, pl, tail]), xmax="auto", seed=8, n_sims=100)
    assert 5.0 <= fit.xmin <= 20.0 and 600.0 <= fit.xmax <= 1500.0
    assert abs(fit.alpha - 1.2) < 4 * fit.sigma + 0.02
    assert fit.p_value >= 0.1 and "Deluca-Corral" in fit.method


def test_cli_fit_writes_the_contract_json(tmp_path, capsys):
    x = Law(False, 1.0, 100.0).sample(1.15, 1000, np.random.default_rng(9))
    table = tmp_path / "hits.csv"
    pd.DataFrame({"amplitude_v": x}).to_csv(table, index=False)
    out = tmp_path / "fit.json"
    code = main(["fit", str(table), "--column", "amplitude_v", "--xmin", "1", "--xmax", "100",
                 "--reference", "1.15", "--reference-err", "0.05", "--json", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "alpha = " in text and "consistent" in text
    d = json.loads(out.read_text())
    for key in ("alpha", "sigma", "ci_low", "ci_high", "xmin", "xmax", "n", "n_tail",
                "discrete", "method", "p_value"):
        assert key in d
    assert set(d["reference"]) >= {"delta", "err", "z", "consistent"}
    assert d["reference"]["delta"] == 1.15 and d["xmax"] == 100.0
    assert abs(d["alpha"] - 1.15) < 4 * d["sigma"]


def test_cli_fit_auto_discrete_and_compare(tmp_path, capsys):
    from aekit.fit._laws import disc_sample

    s = disc_sample(1.0, 1.0, 100.0, 2000, np.random.default_rng(10))
    table = tmp_path / "catalog.parquet"
    pd.DataFrame({"s": s.astype(np.int64)}).to_parquet(table)
    code = main(["fit", str(table), "--column", "s", "--discrete", "--xmin", "1",
                 "--xmax", "100", "--compare", "--bootstrap", "50", "--seed", "1"])
    assert code == 0
    text = capsys.readouterr().out
    assert "discrete power law on [1, 100]" in text and "Preferred:" in text


def test_cli_bad_data_one_line_exit_2(tmp_path, capsys):
    table = tmp_path / "bad.csv"
    pd.DataFrame({"x": [1.0, 2.0, np.nan, -1.0, 5.0] * 5}).to_csv(table, index=False)
    assert main(["fit", str(table), "--column", "x"]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "bad.csv" in lines[0] and "NaN" in lines[0]
    assert main(["fit", str(table), "--column", "x", "--xmin", "none", "--drop-invalid"]) == 0
    assert "dropped 10 of 25" in capsys.readouterr().out


def test_cli_missing_column_and_bad_xmax(tmp_path, capsys):
    table = tmp_path / "t.csv"
    pd.DataFrame({"x": np.arange(1.0, 50.0)}).to_csv(table, index=False)
    assert main(["fit", str(table), "--column", "y"]) == 2
    assert "missing column" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["fit", str(table), "--column", "x", "--xmax", "big"])
    assert info.value.code == 2 and "--xmax" in capsys.readouterr().err


def test_cli_one_line_error_in_a_subprocess(tmp_path):
    table = tmp_path / "eq.csv"
    pd.DataFrame({"x": [3.0] * 30}).to_csv(table, index=False)
    out = subprocess.run([sys.executable, "-m", "aekit.cli", "fit", str(table), "--column", "x",
                          "--xmin", "none"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "equal" in out.stderr


def test_deluca_corral_discrete_sizes():
    """1/s on 1..1000 plus a sparse far tail: the range stops near 1000, alpha ~ 1."""
    from aekit.fit._laws import disc_sample

    rng = np.random.default_rng(12)
    s = np.concatenate([disc_sample(1.0, 1.0, 1000.0, 3000, rng), rng.integers(1000, 10**5, 30)])
    fit = fit_power_law(s, discrete=True, xmax="auto", seed=1)
    assert fit.xmin <= 5 and 500 <= fit.xmax <= 1000  # the widest grid range that passes
    assert np.log10(fit.xmax / fit.xmin) >= 2.0
    assert abs(fit.alpha - 1.0) < 4 * fit.sigma
