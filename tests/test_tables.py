"""Table I/O: round trips, metadata, atomic writes, clear errors."""

from __future__ import annotations

import os

import numpy as np
import pandas as pd
import pytest

from aekit.errors import InputError, ParameterError
from aekit.tables import atomic_path, read_metadata, read_table, write_json, write_table


def _all_types() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "i64": np.array([1, -2, 2**62], dtype=np.int64),
            "i32": np.array([1, 2, 3], dtype=np.int32),
            "f64": [0.5, np.nan, 1e300],
            "f32": np.array([1.5, -2.25, 3.0], dtype=np.float32),
            "b": [True, False, True],
            "s": ["a", "bé", ""],
            "ns": np.array([1_700_000_000_123_456_789, 0, -1], dtype=np.int64),
            "cat": pd.Categorical(["x", "y", "x"]),
            "ts": pd.to_datetime([0, 1, 2], unit="ns", utc=True),
        }
    )


def test_parquet_round_trip_every_column_type(tmp_path):
    df = _all_types()
    path = write_table(df, tmp_path / "t.parquet", metadata={"seed": 7, "params": {"K": 87}})
    back = read_table(path)
    pd.testing.assert_frame_equal(back, df, check_dtype=True)
    # int64 nanoseconds survive bit for bit (no float round trip)
    assert back["ns"].to_numpy()[0] == 1_700_000_000_123_456_789


def test_metadata_kept(tmp_path):
    meta = {"seed": 12345, "params": {"N0": 784, "K": float("inf"), "a": 1.01}}
    path = write_table(_all_types(), tmp_path / "t.parquet", metadata=meta)
    got = read_metadata(path)
    assert got["seed"] == 12345
    assert got["params"]["N0"] == 784 and got["params"]["K"] == "inf"
    assert "numpy" in got["versions"] and "pandas" in got["versions"]
    assert read_table(path).attrs["metadata"]["params"]["a"] == 1.01


def test_csv_round_trip(tmp_path):
    df = pd.DataFrame({"a": [1, 2], "x": [0.25, -1e-300], "s": ["p", "q"]})
    path = write_table(df, tmp_path / "t.csv")
    back = read_table(path)
    pd.testing.assert_frame_equal(back, df, check_dtype=False)
    assert back.attrs["metadata"] == {}


def test_interrupted_write_leaves_no_file(tmp_path, monkeypatch):
    import pyarrow.parquet as pq

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pq, "write_table", boom)
    target = tmp_path / "t.parquet"
    with pytest.raises(KeyboardInterrupt):
        write_table(_all_types(), target)
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary file left behind either


def test_interrupted_write_keeps_previous_content(tmp_path):
    target = tmp_path / "t.json"
    write_json({"v": 1}, target)
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("partial")
        raise RuntimeError("crash mid-write")
    assert target.read_text().strip().startswith("{")
    assert '"v": 1' in target.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.json"]


def test_truncated_parquet_is_input_error_naming_file(tmp_path):
    path = write_table(_all_types(), tmp_path / "t.parquet")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=r"t\.parquet"):
        read_table(path)


@pytest.mark.parametrize(
    ("content", "match"),
    [(None, "no such file"), (b"", "empty"), (b"not parquet at all" * 10, "Parquet")],
)
def test_bad_files(tmp_path, content, match):
    path = tmp_path / "bad.parquet"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError, match=match) as info:
        read_table(path)
    assert "bad.parquet" in str(info.value)


def test_missing_columns_named(tmp_path):
    path = write_table(pd.DataFrame({"a": [1]}), tmp_path / "t.parquet")
    with pytest.raises(InputError, match=r"missing column.*amplitude_v"):
        read_table(path, columns=["a", "amplitude_v"])


def test_bad_format_argument(tmp_path):
    with pytest.raises(ParameterError, match="format"):
        write_table(pd.DataFrame({"a": [1]}), tmp_path / "t", format="xlsx")


def test_directory_is_not_a_table(tmp_path):
    os.mkdir(tmp_path / "d.parquet")
    with pytest.raises(InputError, match="directory"):
        read_table(tmp_path / "d.parquet")


def test_written_files_get_the_umask_mode_not_0600(tmp_path):
    import aekit.tables

    old = os.umask(0o022)
    aekit.tables._UMASK = None
    try:
        path = write_table(pd.DataFrame({"a": [1]}), tmp_path / "t.parquet")
        js = write_json({"a": 1}, tmp_path / "t.json")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644
    assert js.stat().st_mode & 0o777 == 0o644
