"""aekit.sweep: run lists, child seeds, catalogs, summary, resume, refusal, failures.

Most tests use a stand-in simulator (sizes drawn from D(s) ~ 1/s on 1..K, the exact whole-
loading law of the model) so they are about the sweep machinery; one test runs cdm.simulate.
The sweep on a LocalCluster is in tests/test_batch_dask.py (one cluster for both).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import cdm
from aekit.batch_testing import stand_in_simulate
from aekit.errors import ParameterError
from aekit.sweep import MAX_RUNS, parse_sweep, read_sweep_table, run_sweep, sweep_runs
from aekit.tables import read_metadata, read_table

BASE = cdm.Params.preset("paper", N0=300)


fake_simulate = stand_in_simulate


def _sweep(out, grid, **kw):
    kw.setdefault("simulate", fake_simulate)
    kw.setdefault("progress", False)
    kw.setdefault("seed", 2026)
    return run_sweep(BASE, grid, out, **kw)


def test_parse_sweep_and_run_list():
    grid = parse_sweep(["K=10,87,inf", "beta=0,0.01", "disorder_kind=x"])
    assert grid == {"K": [10, 87, math.inf], "beta": [0, 0.01], "disorder_kind": ["x"]}
    for bad in ("K", "K=", "=1,2"):
        with pytest.raises(ParameterError, match="--sweep"):
            parse_sweep([bad])
    with pytest.raises(ParameterError, match="twice"):
        parse_sweep(["K=1", "K=2"])
    runs = sweep_runs({"K": [10, 20], "beta": [0.0, 0.01]}, replicates=2)
    assert len(runs) == 8
    assert [r["params"]["K"] for r in runs] == [10] * 4 + [20] * 4  # first varies slowest
    assert [r["replicate"] for r in runs[:4]] == [0, 1, 0, 1]
    table = pd.DataFrame({"K": [5, 7], "m": [1.0, 2.0]})
    assert [r["params"] for r in sweep_runs(table)] == [{"K": 5, "m": 1}, {"K": 7, "m": 2}]


def test_sweep_catalogs_child_seeds_and_summary(tmp_path):
    grid = {"K": [10, 40], "beta": [0.0, 0.01]}
    res = _sweep(tmp_path, grid, replicates=2)
    assert res.exit_code == 0 and res.n_runs == 8 and res.n_failed == 0
    t = res.table
    for col in ("run_id", "replicate", "K", "beta", "seed", "spawn_key", "n_events",
                "mean_size", "max_size", "exponent", "catalog", "error"):
        assert col in t.columns, col
    assert t["spawn_key"].tolist() == [str(i) for i in range(8)]
    assert (t["seed"] == "2026").all()
    children = np.random.SeedSequence(2026).spawn(8)
    for i in (0, 5):
        cat = read_table(tmp_path / t["catalog"][i])
        want = fake_simulate(BASE.replace(K=int(t["K"][i]), beta=float(t["beta"][i])), 0.1,
                             seed=children[i])
        pd.testing.assert_frame_equal(cat, want)
        meta = read_metadata(tmp_path / t["catalog"][i])
        assert meta["params"]["K"] == t["K"][i] and meta["seed"]["spawn_key"] == [i]
        assert meta["run"]["stats"]["n_events"] == len(cat) == t["n_events"][i]
        assert t["mean_size"][i] == pytest.approx(cat["s"].mean(), rel=1e-12)
    # replicates differ; mean size follows the 1/s law, K / H_K (4 sigma of the sample mean)
    assert t["n_events"][0] != t["n_events"][1]
    for K in (10, 40):
        sub = t[t["K"] == K]
        hk = (1.0 / np.arange(1, K + 1)).sum()
        mean = K / hk
        var = ((np.arange(1, K + 1) ** 2 / np.arange(1, K + 1)).sum() / hk) - mean**2
        tol = 4 * math.sqrt(var / sub["n_events"].min())
        assert abs(sub["mean_size"] - mean).max() < tol
    back = pd.read_csv(tmp_path / "summary.csv")
    assert len(back) == 8 and (tmp_path / "summary.json").is_file()


def test_rerun_resumes_and_other_seed_differs(tmp_path):
    grid = {"K": [10, 20]}
    first = _sweep(tmp_path, grid, replicates=3)
    text = (tmp_path / "summary.csv").read_bytes()
    again = _sweep(tmp_path, grid, replicates=3)
    assert first.n_resumed == 0 and again.n_resumed == 6
    assert (tmp_path / "summary.csv").read_bytes() == text
    other = _sweep(tmp_path / "o", grid, replicates=3, seed=7)
    assert other.table["n_events"].tolist() != first.table["n_events"].tolist()
    fresh = _sweep(tmp_path / "f", grid, seed=None)
    assert fresh.seed_entropy and str(fresh.seed_entropy) == fresh.table["seed"][0]


def test_large_sweep_refused_without_yes(tmp_path):
    with pytest.raises(ParameterError, match="--yes"):
        _sweep(tmp_path, {"K": list(range(1, MAX_RUNS + 2))})
    assert not (tmp_path / "summary.csv").exists()
    with pytest.raises(ParameterError, match="--yes"):
        _sweep(tmp_path, {"K": [5, 6]}, replicates=3, max_runs=5)
    assert _sweep(tmp_path, {"K": [5, 6]}, replicates=3, max_runs=5, yes=True).n_runs == 6


def test_invalid_set_fails_before_running(tmp_path):
    with pytest.raises(ParameterError, match="K"):
        _sweep(tmp_path, {"K": [10, 0]})
    with pytest.raises(ParameterError, match="not a parameter"):
        _sweep(tmp_path, {"Kmax": [10]})
    assert not list((tmp_path / "runs").glob("*.parquet"))


def test_failing_run_is_reported_not_fatal(tmp_path):
    res = _sweep(tmp_path, {"K": [12, 13, 14]})
    assert res.exit_code == 3 and res.n_failed == 1
    row = res.table.set_index("K").loc[13]
    assert row["error"].startswith("NumericalError") and row["catalog"] == ""
    assert (res.table["error"] == "").sum() == 2


def test_sweep_table_file(tmp_path):
    path = tmp_path / "sets.csv"
    pd.DataFrame({"K": [10, 30], "m": [1.0, 2.0]}).to_csv(path, index=False)
    sets = read_sweep_table(path)
    assert sets == [{"K": 10, "m": 1}, {"K": 30, "m": 2}]
    res = _sweep(tmp_path / "o", sets)
    meta = read_metadata(tmp_path / "o" / res.table["catalog"][1])
    assert meta["params"]["disorder"]["m"] == 2.0 and meta["params"]["K"] == 30


def test_real_cdm_simulate_sweep(tmp_path):
    if not hasattr(cdm, "simulate"):
        pytest.skip("cdm.simulate has not landed")
    res = run_sweep(BASE, {"K": [10]}, tmp_path, replicates=2, seed=1, progress=False)
    assert res.exit_code == 0, res.table["error"].tolist()
    t = res.table
    # fully loaded lines: events per line -> H_10 = 2.929 (creation leaves a few unfinished)
    assert 0.5 * 2.929 * BASE.N0 < t["n_events"][0] < 1.05 * 2.929 * BASE.N0
    again = run_sweep(BASE, {"K": [10]}, tmp_path / "b", replicates=2, seed=1, progress=False)
    assert again.table["n_events"].tolist() == t["n_events"].tolist()
