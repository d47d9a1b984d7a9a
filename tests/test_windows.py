"""Windowed activity and load curves: window edges, empty windows, strain and force per window."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aekit.errors import InputError, ParameterError
from aekit.windows import ACTIVITY_COLUMNS, activity, read_load_curve


def hits_at(seconds: list[float], energy: list[float], channel: int = 1) -> pd.DataFrame:
    t = np.asarray(seconds, float)
    return pd.DataFrame(
        {
            "channel": channel,
            "onset_ns": np.rint(t * 1e9).astype(np.int64),
            "onset_s": t,
            "amplitude_v": 1e-3,
            "energy_eu": np.asarray(energy, float),
            "signal_strength_vs": np.asarray(energy, float) * 1e-9,
        }
    )


def test_half_open_edges_and_empty_windows() -> None:
    # 29.999 s is in [0, 30); 30.0 opens [30, 60); nothing in [60, 90); 95 s in [90, 120)
    h = hits_at([0.0, 29.999, 30.0, 95.0], [1, 2, 4, 8])
    a = activity(h)
    assert list(a.columns[: len(ACTIVITY_COLUMNS)]) == ACTIVITY_COLUMNS
    assert a["window_start_s"].tolist() == [0, 30, 60, 90]
    assert a["window_end_s"].tolist() == [30, 60, 90, 120]
    assert a["n_hits"].tolist() == [2, 1, 0, 1]
    assert a["energy_eu"].tolist() == [3, 4, 0, 8]
    assert a["cumulative_energy_eu"].tolist() == [3, 7, 7, 15]
    assert a["signal_strength_vs"].tolist() == pytest.approx([3e-9, 4e-9, 0, 8e-9])
    assert a["cumulative_signal_strength_vs"].iloc[-1] == pytest.approx(15e-9)
    # one channel, hits 0, 29.999, 30 ms apart: events built with the defaults (one per hit)
    assert a["n_events"].tolist() == [2, 1, 0, 1]


def test_configurable_window_and_given_events() -> None:
    h = hits_at([0.5, 1.5, 1.6, 7.2], [1, 1, 1, 1])
    ev = pd.DataFrame({"onset_s": [0.5, 7.2]})
    a = activity(h, ev, window=2.0)
    assert a["window_start_s"].tolist() == [0, 2, 4, 6]
    assert a["n_hits"].tolist() == [3, 0, 0, 1]
    assert a["n_events"].tolist() == [1, 0, 0, 1]
    span = activity(h, ev, window=2.0, start_s=0.0, end_s=12.0)
    assert len(span) == 6 and span["n_hits"].sum() == 4
    with pytest.raises(ParameterError, match="window"):
        activity(h, window=0)


def test_no_hits_gives_one_empty_window() -> None:
    a = activity(hits_at([], []))
    assert len(a) == 1 and a["n_hits"].tolist() == [0] and a["energy_eu"].tolist() == [0.0]


def test_load_curve_strain_and_force(tmp_path: Path) -> None:
    # punch test at 1 mm/min on a 100 mm specimen: eps = v t / h
    t = np.arange(0, 121, 1.0)
    disp_mm = t / 60.0
    force = 10.0 * t
    p = tmp_path / "load.csv"
    pd.DataFrame({"Time [s]": t, "Displacement [mm]": disp_mm, "Force [N]": force}).to_csv(
        p, index=False
    )
    curve = read_load_curve(p, height=100.0)
    assert list(curve.columns) == ["time_s", "displacement", "force", "strain"]
    h = hits_at([10.0, 70.0], [5, 6])
    a = activity(h, window=30.0, load=p, height=100.0)
    # windows cover the curve (to 120 s); values at the window centres 15, 45, 75, 105 s
    assert a["window_start_s"].tolist() == [0, 30, 60, 90]
    assert a["strain"].tolist() == pytest.approx(np.array([15, 45, 75, 105]) / 60.0 / 100.0)
    assert a["force"].tolist() == pytest.approx([150, 450, 750, 1050])
    assert a["n_hits"].tolist() == [1, 0, 1, 0]


def test_load_curve_errors_name_file_and_column(tmp_path: Path) -> None:
    missing = tmp_path / "nope.csv"
    with pytest.raises(InputError, match=r"nope\.csv"):
        read_load_curve(missing)
    no_time = tmp_path / "no_time.csv"
    no_time.write_text("disp,force\n0,1\n1,2\n")
    with pytest.raises(InputError, match="no time column"):
        read_load_curve(no_time)
    no_data = tmp_path / "no_data.csv"
    no_data.write_text("time,temperature\n0,20\n1,21\n")
    with pytest.raises(InputError, match="no displacement, strain or force"):
        read_load_curve(no_data)
    bad = tmp_path / "bad.csv"
    bad.write_text("time,strain\n0,0.0\n1,abc\n")
    with pytest.raises(InputError, match=r"'strain' line 3"):
        read_load_curve(bad)
    back = tmp_path / "back.csv"
    back.write_text("t,force\n0,1\n2,2\n1,3\n")
    with pytest.raises(InputError, match="decreases"):
        read_load_curve(back)
    with pytest.raises(InputError, match="energy_eu"):
        activity(pd.DataFrame({"onset_s": [1.0]}))
    with pytest.raises(InputError, match="to build the events"):
        activity(pd.DataFrame({"onset_s": [1.0], "energy_eu": [2.0]}))
    given = activity(
        pd.DataFrame({"onset_s": [1.0], "energy_eu": [2.0]}), pd.DataFrame({"onset_s": [1.0]})
    )
    assert given["n_events"].tolist() == [1]
