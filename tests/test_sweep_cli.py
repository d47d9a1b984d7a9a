"""``aekit simulate --sweep``: the CLI branch to aekit.sweep with the real cdm.simulate."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from aekit.batch_cli import MAX_RUNS
from aekit.cli import main


def test_cli_sweep_grid_with_replicates(tmp_path, capsys):
    out = tmp_path / "sw"
    code = main(["simulate", "--N0", "150", "--sweep", "K=10,30", "--sweep", "beta=0,0.01",
                 "--replicates", "2", "--seed", "11", "-o", str(out)])
    text = capsys.readouterr()
    assert code == 0, text.err
    assert "8 run(s) (0 failed)" in text.out and len(text.out.strip().splitlines()) == 1
    t = pd.read_csv(out / "summary.csv")
    assert len(t) == 8 and sorted(set(t["K"])) == [10, 30]
    assert len(list((out / "runs").glob("run_*.parquet"))) == 8
    # full loading, fixed or created lines: every line ends with K restructurings
    assert (t["n_restructurings"] == 150 * t["K"]).all()
    # D(s) = 1/s on 1..K: the discrete fit on [1, K] gives alpha = 1 within 4 sigma
    fitted = t.dropna(subset=["exponent"])
    if len(fitted):
        assert (abs(fitted["exponent"] - 1.0) < 4 * fitted["exponent_sigma"]).all()
    # same seed, same sweep: resumed, identical summary
    before = (out / "summary.csv").read_bytes()
    assert main(["simulate", "--N0", "150", "--sweep", "K=10,30", "--sweep", "beta=0,0.01",
                 "--replicates", "2", "--seed", "11", "-o", str(out)]) == 0
    assert "8 resumed" in capsys.readouterr().out
    assert (out / "summary.csv").read_bytes() == before


def test_cli_sweep_table_and_base_options(tmp_path, capsys):
    sets = tmp_path / "sets.csv"
    pd.DataFrame({"K": [5, 8], "m": [1.0, 2.0]}).to_csv(sets, index=False)
    code = main(["simulate", "--N0", "80", "--beta", "0", "--sweep-table", str(sets),
                 "--seed", "3", "-o", str(tmp_path / "o")])
    assert code == 0, capsys.readouterr().err
    t = pd.read_csv(tmp_path / "o" / "summary.csv")
    assert t["K"].tolist() == [5, 8] and t["m"].tolist() == [1.0, 2.0]
    assert (t["n_restructurings"] == 80 * t["K"]).all()


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--sweep", f"K=1-{MAX_RUNS}"], "sweep set"),
        (["--sweep", "K"], "--sweep"),
        (["--sweep", "K=" + ",".join(map(str, range(1, MAX_RUNS + 2)))], "--yes"),
        (["--sweep", "Kmax=1,2"], "Kmax"),
        (["--sweep", "K=1,2", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
         "--scheduler"),
    ],
)
def test_cli_sweep_errors_one_line_exit_2(tmp_path, capsys, extra, needle):
    code = main(["simulate", "--N0", "10", "--seed", "1", "-o", str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "o" / "summary.csv").exists()


def test_cli_sweep_refuses_a_catalog_file_as_output(tmp_path, capsys):
    code = main(["simulate", "--sweep", "K=5,6", "-o", str(tmp_path / "cat.parquet")])
    assert code == 2 and "directory" in capsys.readouterr().err
    assert math.isfinite(MAX_RUNS)
