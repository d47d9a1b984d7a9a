"""Issue 10: corrupt model catalogs given to ``aekit synth`` are refused with one clear line."""

from __future__ import annotations

import numpy as np
import pytest

import aekit
import cdm
from aekit.cli import main
from aekit.errors import InputError


@pytest.fixture(scope="module")
def catalog():
    return cdm.simulate(cdm.Params.preset("paper", N0=40), 0.1, seed=1)


@pytest.mark.parametrize(
    "column,value,needle",
    [
        ("time_s", np.nan, "non-finite"),
        ("time_s", -5.0, ">= 0"),
        ("time_s", 1e12, "overflow"),  # escaped as IndexError before the fix
        ("amp_src", np.inf, "non-finite"),
        ("amp_src", -1.0, "> 0"),
        ("z_m", np.nan, "non-finite"),
    ],
)
def test_corrupt_catalog_values(tmp_path, catalog, column, value, needle):
    c = catalog.copy()
    c.loc[c.index[0], column] = value
    with pytest.raises(InputError, match=needle) as e:
        aekit.synthesize(c, tmp_path / "s")
    assert "\n" not in str(e.value)
    assert not list((tmp_path / "s").glob("*.tradb"))  # refused before writing anything


def test_catalog_without_rows_or_columns(tmp_path, catalog):
    with pytest.raises(InputError, match="no events"):
        aekit.synthesize(catalog.iloc[:0], tmp_path / "a")
    with pytest.raises(InputError, match="x_m"):
        aekit.synthesize(catalog.drop(columns=["x_m"]), tmp_path / "b")


def test_cli_synth_on_a_waveform_file_exit_2(tmp_path, capsys):
    p = tmp_path / "not_a_catalog.parquet"
    p.write_bytes(b"\x00" * 100)
    code = main(["synth", str(p), "-o", str(tmp_path / "s")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and str(p) in err and len(err.splitlines()) == 1
