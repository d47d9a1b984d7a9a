"""``aekit simulate`` and ``aekit curve``: files, metadata, summaries and one-line errors."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import cdm
from aekit.cli import main
from aekit.tables import read_table
from cdm.simulate import CATALOG_COLUMNS


def test_simulate_writes_catalog_with_params_and_seed(tmp_path, capsys):
    out = tmp_path / "cat.parquet"
    assert main(["simulate", "--seed", "5", "--K", "50", "-o", str(out)]) == 0
    line = capsys.readouterr().out.strip()
    assert len(line.splitlines()) == 1 and "events" in line and "seed 5" in line
    df = read_table(out)
    assert tuple(df.columns) == CATALOG_COLUMNS
    meta = df.attrs["metadata"]
    p = cdm.Params.from_dict(meta["params"])
    assert p == cdm.Params.preset("paper", K=50)
    assert meta["seed"] == 5 and meta["method"] == "records"
    # the file holds exactly the catalog of the Python API
    ref = cdm.simulate(p, 0.1, seed=5)
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    assert f"{len(ref)} events" in line


def test_simulate_options_and_csv(tmp_path, capsys):
    out = tmp_path / "cat.csv"
    rc = main(["simulate", "--preset", "literal", "--N0", "300", "--K", "inf", "--beta", "0",
               "--eps-max", "0.001", "--seed", "2", "--births", "random", "-o", str(out)])
    assert rc == 0
    df = pd.read_csv(out)
    assert len(df) > 0 and df["eps"].max() <= 0.001
    assert (df["eps_star"] == 0).all()
    main(["simulate", "--method", "stepped", "--d-eps", "1e-3", "--N0", "100", "--seed", "1",
          "-o", str(tmp_path / "st.parquet")])
    assert read_table(tmp_path / "st.parquet").attrs["metadata"]["method"] == "stepped"


@pytest.mark.parametrize("argv, word", [
    (["--K", "lots"], "--K"),
    (["--preset", "nope"], "preset"),
    (["--K", "inf"], "K = inf"),  # beyond eps_c at eps 0.1
    (["--gamma", "nan"], "gamma"),
])
def test_simulate_errors_are_one_line_exit_2(tmp_path, capsys, argv, word):
    rc = main(["simulate", *argv, "-o", str(tmp_path / "x.parquet")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and word in err and "Traceback" not in err
    assert not (tmp_path / "x.parquet").exists()


@pytest.mark.parametrize("form", ["full", "fixed", "infinite"])
def test_curve_writes_the_analytic_law(tmp_path, capsys, form):
    out = tmp_path / "curve.csv"
    assert main(["curve", "--form", form, "--eps-max", "0.05", "--points", "201",
                 "-o", str(out)]) == 0
    assert "points" in capsys.readouterr().out
    df = pd.read_csv(out)
    assert list(df.columns) == ["eps", "sigma_over_E0", "force_n"]
    p = cdm.Params.preset("paper")
    eps = np.linspace(0, 0.05, 201)
    assert np.allclose(df["eps"], eps)
    s = cdm.sigma(p, eps, form=form)
    fin = np.isfinite(s)
    assert np.allclose(df["sigma_over_E0"][fin], s[fin], rtol=1e-12)
    assert np.allclose(df["force_n"][fin], 784 * 4600.0 * s[fin], rtol=1e-12)
    if form == "infinite":
        assert math.isinf(df["force_n"].iloc[-1])  # beyond eps_c = 0.0208


def test_curve_parquet_metadata(tmp_path):
    out = tmp_path / "curve.parquet"
    assert main(["curve", "--preset", "literal", "--K", "20", "-o", str(out)]) == 0
    meta = read_table(out).attrs["metadata"]
    assert cdm.Params.from_dict(meta["params"]) == cdm.Params.preset("literal", K=20)
