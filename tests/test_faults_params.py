"""Issue 10: absurd parameters give one clear error naming the argument (exit 2 at the CLI).

Negative windows, thresholds above full scale, N0 = 0, K = 0, eps_max <= 0, a sweep of a
million runs without confirmation, unknown pickers, and an impossible problem size.
"""

from __future__ import annotations

import math
import shutil
import time
from pathlib import Path

import faults_util as fu
import numpy as np
import pytest

import aekit
import cdm
from aekit.cli import main
from aekit.errors import ParameterError
from aekit.sweep import run_sweep

TRADB = fu.DATA / "sample.tradb"


def _cli(argv: list[str], capsys) -> tuple[int, str]:
    """Exit code and stderr of ``aekit ARGV`` (argparse errors exit through SystemExit)."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err.strip()
    return code, err


# ----------------------------------------------------------------------------- model
@pytest.mark.parametrize(
    "change,name",
    [({"N0": 0}, "N0"), ({"N0": -5}, "N0"), ({"K": 0}, "K"), ({"K": -1}, "K"),
     ({"K": 2.5}, "K"), ({"a": 0.0}, "a"), ({"a": math.nan}, "a"), ({"beta": -0.01}, "beta")],
)
def test_absurd_model_parameters(change, name):
    with pytest.raises(ParameterError) as e:
        cdm.Params.preset("paper", **change)
    assert str(e.value).startswith(f"{name}:") and "\n" not in str(e.value)


@pytest.mark.parametrize("eps_max", [0.0, -0.1, math.nan])
def test_eps_max_not_positive(eps_max):
    with pytest.raises(ParameterError, match="eps_max"):
        cdm.simulate(cdm.Params.preset("paper"), eps_max, seed=1)
    with pytest.raises(ParameterError, match="eps_max"):
        cdm.size_distribution(cdm.Params.preset("paper"), [1, 2], eps_max=eps_max)


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["simulate", "--N0", "0"], "--N0"),
        (["simulate", "--K", "0"], "K"),
        (["simulate", "--K", "many"], "--K"),
        (["simulate", "--eps-max", "0"], "--eps-max"),
        (["simulate", "--eps-max", "-1"], "--eps-max"),
        (["curve", "--eps-max", "0"], "--eps-max"),
    ],
)
def test_cli_model_parameters_exit_2(tmp_path, capsys, argv, needle):
    out = tmp_path / ("c.csv" if argv[0] == "curve" else "c.parquet")
    code, err = _cli([*argv, "-o", str(out)], capsys)
    assert code == 2
    assert needle in err and "Traceback" not in err
    assert not out.exists()


def test_cli_impossible_size_is_a_usage_error(tmp_path, capsys):
    # 1e11 lines need ~750 GiB: one line and exit 2, not an "internal error"
    code, err = _cli(["simulate", "--N0", "100000000000", "--seed", "1", "-o",
                      str(tmp_path / "c.parquet")], capsys)
    assert code == 2 and "memory" in err and len(err.splitlines()) == 1


def test_million_run_sweep_needs_confirmation(tmp_path):
    grid = {"N0": list(range(1, 1001)), "K": list(range(1, 1001))}  # 1e6 runs
    t = time.perf_counter()
    with pytest.raises(ParameterError, match="1000000 runs") as e:
        run_sweep(cdm.Params.preset("paper"), grid, tmp_path / "sw")
    assert "yes" in str(e.value)
    assert time.perf_counter() - t < 5.0  # refused before the runs are even listed
    assert not (tmp_path / "sw").exists()
    with pytest.raises(ParameterError, match="runs exceed"):
        run_sweep(cdm.Params.preset("paper"), {"K": [10, 20]}, tmp_path / "sw2",
                  replicates=600_000)
    # a sweep that is big but confirmed is not refused for its size (bad values still are)
    with pytest.raises(ParameterError, match="N0"):
        run_sweep(cdm.Params.preset("paper"), {"N0": [0] * 20_000}, tmp_path / "sw3",
                  yes=True)


# ----------------------------------------------------------------------------- signal chain
def test_negative_windows_in_detect_hits():
    st = aekit.read(TRADB)
    for name in ("hdt_s", "hlt_s", "pdt_s", "pick_window_s"):
        with pytest.raises(ParameterError, match=name):
            aekit.detect_hits(st, **{name: -1e-4})
    with pytest.raises(ParameterError, match="threshold_v"):
        aekit.detect_hits(st, threshold_v=-0.01)


def test_negative_activity_window():
    hits = aekit.detect_hits(aekit.read(TRADB))
    for w in (-30.0, 0.0, math.inf):
        with pytest.raises(ParameterError, match="window"):
            aekit.activity(hits, window=w)


def test_process_window_and_retries(tmp_path):
    with pytest.raises(ParameterError, match="window"):
        aekit.process(TRADB, tmp_path / "o", window=-30)
    with pytest.raises(ParameterError, match="retries"):
        aekit.process(TRADB, tmp_path / "o", retries=-1)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("kw", [{"threshold_db": 120.0}, {"threshold_v": 0.5}])
def test_threshold_above_full_scale(kw):
    # the Vallen example: int16 counts of 3.04 uV -> full scale 0.0998 V (100 dB_AE)
    st = aekit.read(TRADB)
    assert st[0].stats.aekit.clip_v == pytest.approx(32767 * st[0].stats.tradb.tr_mv * 1e-3)
    with pytest.raises(ParameterError, match="full scale") as e:
        aekit.detect_hits(st, **kw)
    assert next(iter(kw)) in str(e.value) and str(TRADB) in str(e.value)
    # just below full scale is a legal (if useless) threshold: no error
    assert len(aekit.detect_hits(st, threshold_v=0.99 * st[0].stats.aekit.clip_v)) == 0


def test_cli_threshold_above_full_scale_exit_2(tmp_path, capsys):
    code, err = _cli(["process", str(TRADB), "-o", str(tmp_path / "o"), "--no-progress",
                      "--threshold-db", "130"], capsys)
    assert code == 2 and "full scale" in err and "threshold_db" in err


def test_cli_unknown_picker_exit_2(tmp_path, capsys):
    code, err = _cli(["process", str(TRADB), "-o", str(tmp_path / "o"), "--no-progress",
                      "--picker", "nosuch"], capsys)
    assert code == 2 and "nosuch" in err


def test_cli_some_bad_inputs_exit_3_not_2(tmp_path, capsys):
    # one unreadable file among good ones is a partial batch (3), not a usage error (2)
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(TRADB, src / "good.tradb")
    (src / "bad.mseed").write_bytes(b"garbage" * 100)
    code, err = _cli(["process", str(src), "-o", str(tmp_path / "o"), "--no-progress"],
                     capsys)
    assert code == 3 and "failed" in err


@pytest.mark.parametrize("argv", [["process", "--window", "-30"], ["process", "--window", "0"],
                                  ["process", "--workers", "0"]])
def test_cli_negative_process_options_exit_2(tmp_path, capsys, argv):
    code, err = _cli([argv[0], str(TRADB), "-o", str(tmp_path / "o"), *argv[1:]], capsys)
    assert code == 2 and argv[1] in err
    assert not Path(tmp_path / "o").exists()


def test_picker_options_are_checked():
    x = np.random.default_rng(0).standard_normal(2048)
    with pytest.raises(ParameterError, match="method"):
        aekit.pick(x, 1e6, method="nosuch")
    with pytest.raises(ParameterError):
        aekit.pick(x, -1e6)
    with pytest.raises(ParameterError, match="unknown option"):
        aekit.pick(x, 1e6, method="aic", window_typo=3)
