"""aekit.process in-process: outputs, merge order, resume, failures, retries (stand-in chain).

The engine is tested with the stand-in task of aekit.batch_testing (ObsPy read + vectorised
threshold crossings) and its stand-in events/activity, so these tests are about the batch
machinery; the real chain is exercised in tests/test_batch_chain.py.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from batch_util import OUTPUTS, assert_same_outputs, run_stand_in

from aekit.batch import expand_inputs
from aekit.batch_parts import merge_parts, part_is_valid, write_part
from aekit.batch_testing import threshold_hits, write_mseed_files
from aekit.errors import InputError, ParameterError
from aekit.tables import read_table

N_FILES = 10


@pytest.fixture(scope="module")
def recs(tmp_path_factory) -> list[Path]:
    return write_mseed_files(tmp_path_factory.mktemp("recs"), N_FILES, seed=11)


@pytest.fixture(scope="module")
def reference(recs, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref")
    summary = run_stand_in(recs[0].parent, out)
    assert summary.exit_code == 0 and summary.n_failed == 0
    return out


def test_outputs_counts_and_time_order(recs, reference):
    hits = read_table(reference / "hits.parquet")
    per_file = [threshold_hits(str(p), {}) for p in recs]
    assert len(hits) == sum(len(h) for h, _ in per_file) > 5 * N_FILES
    ns = hits["onset_ns"].to_numpy()
    assert ns.dtype == np.int64 and np.all(np.diff(ns) >= 0)
    # ties on onset_ns are ordered by channel, then file
    key = list(zip(hits["onset_ns"], hits["channel"], hits["file"], strict=True))
    assert key == sorted(key)
    # onset_s is re-based on the run start (earliest file), exactly from integer ns
    run_t0 = min(t0 for _, t0 in per_file)
    assert np.array_equal(hits["onset_s"].to_numpy(), (ns - run_t0) / 1e9)
    # every file's hits are there, unchanged apart from onset_s
    cols = [c for c in hits.columns if c != "onset_s"]
    want = pd.concat([h for h, _ in per_file], ignore_index=True)
    want = want.sort_values(["onset_ns", "channel", "file"], kind="stable", ignore_index=True)
    pd.testing.assert_frame_equal(hits[cols], want[cols], check_dtype=False)
    failures = pd.read_csv(reference / "failures.csv")
    assert list(failures.columns) == ["file", "error_type", "message", "attempts"]
    assert len(failures) == 0
    summary = json.loads((reference / "summary.json").read_text())
    assert summary["counts"]["files"] == N_FILES and summary["counts"]["hits"] == len(hits)
    assert summary["run_t0_ns"] == run_t0 and summary["backend"] == "local"
    assert len(list((reference / "parts").glob("*.parquet"))) == N_FILES
    assert not list(reference.rglob(".*.tmp"))


def test_rerun_reuses_every_part_and_gives_identical_files(recs, reference, tmp_path):
    first = run_stand_in(recs, tmp_path)
    parts = sorted((tmp_path / "parts").glob("*.parquet"))
    stamps = [p.stat().st_mtime_ns for p in parts]
    again = run_stand_in(recs, tmp_path)
    assert first.n_resumed == 0 and again.n_resumed == N_FILES
    assert [p.stat().st_mtime_ns for p in parts] == stamps  # not rewritten
    assert_same_outputs(tmp_path, reference)


def test_missing_or_corrupt_part_is_recomputed(recs, reference, tmp_path):
    run_stand_in(recs, tmp_path)
    parts = sorted((tmp_path / "parts").glob("*.parquet"))
    parts[0].unlink()
    data = parts[1].read_bytes()
    parts[1].write_bytes(data[: len(data) // 2])  # truncated: footer gone
    assert not part_is_valid(parts[1], "anything")
    again = run_stand_in(recs, tmp_path)
    assert again.n_resumed == N_FILES - 2
    assert_same_outputs(tmp_path, reference)


def test_changed_setting_or_input_makes_new_parts(recs, tmp_path):
    run_stand_in(recs, tmp_path)
    other = run_stand_in(recs, tmp_path, threshold_db=46.0)
    assert other.n_resumed == 0
    assert len(list((tmp_path / "parts").glob("*.parquet"))) == 2 * N_FILES
    # a touched input (new mtime) is recomputed, the others are reused
    os.utime(recs[3], ns=(recs[3].stat().st_atime_ns, recs[3].stat().st_mtime_ns + 10**9))
    again = run_stand_in(recs, tmp_path, threshold_db=46.0)
    assert again.n_resumed == N_FILES - 1


_FLAKY_ENV = "AEKIT_TEST_FLAKY_DIR"


def flaky_task(path, settings):
    """Fails on the first attempt for rec_00002, succeeds on the second (marker file)."""
    if path.endswith("rec_00002.mseed"):
        marker = Path(os.environ[_FLAKY_ENV]) / "tried"
        if not marker.exists():
            marker.write_text("1")
            raise OSError("transient read error")
    return threshold_hits(path, settings)


def test_failing_input_is_retried_listed_and_never_stops_the_batch(
    recs, reference, tmp_path, monkeypatch
):
    bad = tmp_path / "in" / "broken.mseed"
    bad.parent.mkdir()
    bad.write_bytes(b"\x00garbage, not a recorder file" * 50)
    monkeypatch.setenv(_FLAKY_ENV, str(tmp_path))
    out = tmp_path / "out"
    summary = run_stand_in([*recs, bad], out, task=flaky_task)
    assert summary.n_files == N_FILES + 1 and summary.n_failed == 1 and summary.exit_code == 3
    fails = pd.read_csv(out / "failures.csv")
    assert fails["file"].tolist() == [str(bad.absolute())]
    assert fails["attempts"].tolist() == [2]  # tried, then retried once
    assert fails["error_type"].iloc[0] and isinstance(fails["message"].iloc[0], str)
    # the flaky input succeeded on its retry; all good inputs give the reference tables
    assert (tmp_path / "tried").exists()
    for name in ("hits.parquet", "events.parquet", "activity.csv"):
        a = read_table(out / name)
        b = read_table(reference / name)
        pd.testing.assert_frame_equal(a, b)
    # a rerun retries the failed input only
    again = run_stand_in([*recs, bad], out, task=flaky_task, retries=0)
    assert again.n_resumed == N_FILES and again.n_failed == 1
    assert pd.read_csv(out / "failures.csv")["attempts"].tolist() == [1]


def test_every_input_failing_still_writes_all_tables(tmp_path):
    bad = tmp_path / "x.mseed"
    bad.write_text("nope")
    summary = run_stand_in([bad], tmp_path / "out", task=threshold_hits)
    assert summary.exit_code == 3 and summary.n_hits == 0
    for name in (*OUTPUTS, "summary.json"):
        assert (tmp_path / "out" / name).is_file(), name


def test_merge_is_stable_across_parts(tmp_path):
    a = pd.DataFrame({"file": ["a"] * 3, "channel": [2, 1, 2], "onset_ns": [5, 5, 5],
                      "onset_s": 0.0, "tag": [0, 1, 2]})
    b = pd.DataFrame({"file": ["b"] * 2, "channel": [1, 2], "onset_ns": [5, 3],
                      "onset_s": 0.0, "tag": [3, 4]})
    pa_, pb_ = tmp_path / "a.parquet", tmp_path / "b.parquet"
    write_part(a, pa_, key="ka", file="a", t0_ns=2)
    write_part(b, pb_, key="kb", file="b", t0_ns=1)
    hits, t0 = merge_parts([pa_, pb_])
    assert t0 == 1
    assert hits["tag"].tolist() == [4, 1, 3, 0, 2]
    assert hits["onset_s"].tolist() == [2e-9, 4e-9, 4e-9, 4e-9, 4e-9]


def test_expand_inputs(recs, tmp_path):
    d = tmp_path / "d"
    (d / "sub").mkdir(parents=True)
    (d / ".hidden").mkdir()
    for p in (d / "b.mseed", d / "sub" / "a.tradb", d / ".hidden" / "c.mseed", d / "n.txt~"):
        p.write_text("x")
    got = expand_inputs([d, d / "b.mseed", d / "sub" / ".." / "b.mseed"])
    assert got == [d.absolute() / "b.mseed", d.absolute() / "sub" / "a.tradb"]
    with pytest.raises(InputError, match="no such file"):
        expand_inputs([tmp_path / "missing.mseed"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no recorder files"):
        expand_inputs(tmp_path / "empty")


def test_unwritable_outdir_is_an_output_error(recs, tmp_path):
    from aekit.errors import OutputError

    blocker = tmp_path / "file"
    blocker.write_text("a file where OUTDIR should be")
    with pytest.raises(OutputError, match="parts"):
        run_stand_in(recs, blocker)


def test_bad_parameters(recs, tmp_path):
    with pytest.raises(ParameterError, match="window"):
        run_stand_in(recs, tmp_path, window=0.0)
    with pytest.raises(ParameterError, match="retries"):
        run_stand_in(recs, tmp_path, retries=-1)
    with pytest.raises(ParameterError, match="workers"):
        run_stand_in(recs, tmp_path, workers=0)


def test_missing_dask_names_the_extra(recs, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import fails
    with pytest.raises(ParameterError, match=r"aekit\[dist\]"):
        run_stand_in(recs, tmp_path, workers=2)


def test_in_process_run_does_not_import_dask(recs, tmp_path):
    code = (
        "import sys; from aekit.batch import process; "
        "from aekit.batch_testing import threshold_hits, simple_post; "
        f"s = process({str(recs[0].parent)!r}, {str(tmp_path)!r}, task=threshold_hits, "
        "post=simple_post, window=0.01); "
        "assert s.n_failed == 0 and s.backend == 'local'; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))"
    )
    env = {k: v for k, v in os.environ.items() if k != "DASK_SCHEDULER_ADDRESS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
