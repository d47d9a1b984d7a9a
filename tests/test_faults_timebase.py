"""Issue 10: a far-off time (corrupted start date, mixed time bases) is never 5 GB of windows.

Found by the fuzz test: before the guards one MiniSEED with epoch times beside a .tradb (ns
since 0) asked aekit.activity for ~6e7 windows and the process grew past 5 GB. Now a batch
leaves out (and lists in failures.csv) the few inputs outside the time base most inputs share;
when no time base holds a strict majority (two files, two dates) it refuses with InputError.
"""

from __future__ import annotations

from pathlib import Path

import faults_util as fu
import numpy as np
import pandas as pd
import pytest
from obspy import UTCDateTime

import aekit
from aekit.errors import InputError
from aekit.windows import MAX_WINDOWS


def test_activity_refuses_an_absurd_span():
    hits = aekit.detect_hits(aekit.read(fu.DATA / "sample.tradb"))
    hits.loc[hits.index[-1], "onset_s"] = 1e10  # 317 years after the others
    with pytest.raises(InputError, match="time base") as e:
        aekit.activity(hits)
    assert "windows of 30 s" in str(e.value)
    # a long but real test (a week in 30 s windows) is fine
    hits.loc[hits.index[-1], "onset_s"] = 7 * 86400.0
    a = aekit.activity(hits)
    assert len(a) == 7 * 86400 // 30 + 1 < MAX_WINDOWS
    assert a["n_hits"].sum() == len(hits)


def test_batch_of_two_time_bases_names_the_file_with_the_far_off_date(tmp_path):
    # one good and one bad file: no majority says which is wrong, so the batch refuses
    good = fu.write_valid("SAC", tmp_path / "good.sac")
    st = fu.stream(1)
    st[0].stats.starttime = UTCDateTime(2090, 1, 1)  # a flipped year in the header
    st[0].data = st[0].data.astype(np.float32)
    bad = tmp_path / "bad_date.sac"
    st.write(str(bad), format="SAC")
    with pytest.raises(InputError, match=r"bad_date\.sac") as e:
        aekit.process([good, bad], tmp_path / "out", retries=0)
    assert "time base" in str(e.value)
    # the per-file work is kept: a rerun without the bad file resumes from the good part
    s = aekit.process([good], tmp_path / "out", retries=0)
    assert s.n_resumed == 1 and s.n_hits == 1


# --------------------------------------------------------------------------- batch drops it

def _sac(path, start, seed=0, n_channels=1):
    st = fu.stream(n_channels, seed=seed)
    for tr in st:
        tr.stats.starttime = start
        tr.data = tr.data.astype(np.float32)
    st.write(str(path), format="SAC")
    return path


@pytest.mark.parametrize("bad_year", [2090, 1971])  # a flipped year bit; a clock reset to 1970
def test_batch_drops_and_lists_the_one_far_off_file(tmp_path, bad_year):
    t = UTCDateTime(2023, 5, 1, 12)
    good = [_sac(tmp_path / f"good{i}.sac", t + 60 * i, seed=i) for i in range(3)]
    bad = _sac(tmp_path / "bad_date.sac", UTCDateTime(bad_year, 1, 1), seed=9)
    inputs = [good[0], bad, *good[1:]]  # the outlier may come first in time or in order
    s = aekit.process(inputs, tmp_path / "out", retries=0, progress=False)
    assert s.exit_code == 3 and s.n_failed == 1 and s.n_files == 4
    fail = s.failures.iloc[0]
    assert fail["file"] == str(bad) and fail["error_type"] == "InputError"
    assert "time base" in fail["message"] and f"{bad_year}-01-01" in fail["message"]
    # the good files are processed in full, on their own time base
    hits = aekit.tables.read_table(tmp_path / "out" / "hits.parquet")
    assert set(hits["file"].map(lambda f: Path(f).name)) == {p.name for p in good}
    assert s.n_hits == len(hits) == 3
    assert hits["onset_s"].between(0, 180).all()
    act = pd.read_csv(tmp_path / "out" / "activity.csv")
    assert act["n_hits"].sum() == 3 and len(act) == 5  # 0..150 s in 30 s windows
    listed = pd.read_csv(tmp_path / "out" / "failures.csv")
    assert listed["file"].tolist() == [str(bad)]
    # a rerun resumes every part (the bad one too) and drops the same file again
    before = (tmp_path / "out" / "hits.parquet").read_bytes()
    s2 = aekit.process(inputs, tmp_path / "out", retries=0, progress=False)
    assert s2.n_resumed == 4 and s2.failures["file"].tolist() == [str(bad)]
    assert (tmp_path / "out" / "hits.parquet").read_bytes() == before


def test_cli_lists_the_far_off_file_and_exits_3(tmp_path, capsys):
    from aekit.cli import main

    t = UTCDateTime(2023, 5, 1, 12)
    good = [_sac(tmp_path / f"g{i}.sac", t + i, seed=i) for i in range(2)]
    bad = _sac(tmp_path / "bad.sac", UTCDateTime(2090, 1, 1), seed=5)
    code = main(["process", str(good[0]), str(good[1]), str(bad), "-o", str(tmp_path / "o")])
    assert code == 3
    assert pd.read_csv(tmp_path / "o" / "failures.csv")["file"].tolist() == [str(bad)]
    out = capsys.readouterr()
    assert "1 failed" in out.err + out.out


# --------------------------------------------------------------------------- the split itself

YEAR = 365 * 86400 * 10**9
SPAN_S = MAX_WINDOWS * 30.0  # 9.5 years


def test_split_keeps_all_when_the_span_fits():
    from aekit.batch_timebase import split_time_base

    ext = [(0, 10), None, (5 * YEAR, 9 * YEAR)]
    s = split_time_base(ext, SPAN_S)
    assert s.keep.tolist() == [True, True, True] and (s.lo_ns, s.hi_ns) == (0, 9 * YEAR)
    assert split_time_base([None, None], SPAN_S).keep.all()
    assert split_time_base([], SPAN_S).keep.size == 0


def test_split_drops_the_minority_on_either_side():
    from aekit.batch_timebase import split_time_base

    t = 53 * YEAR  # 2023
    ext = [(t, t + 10**12), (t + 10**9, t + 2 * 10**12), (0, 0), (t, t), (120 * YEAR, 120 * YEAR)]
    s = split_time_base(ext, SPAN_S)
    assert s.keep.tolist() == [True, True, False, True, False]
    assert (s.lo_ns, s.hi_ns) == (t, t + 2 * 10**12)
    # a file that itself spans decades (one corrupted record time) fits no group
    s = split_time_base([(t, t), (t, t), (t, 120 * YEAR)], SPAN_S)
    assert s.keep.tolist() == [True, True, False]
    # an input without times (None) never counts against the others and is kept
    s = split_time_base([(t, t), None, (0, 0), (t, t)], SPAN_S)
    assert s.keep.tolist() == [True, True, False, True]


def test_split_refuses_without_a_strict_majority():
    from aekit.batch_timebase import split_time_base

    t = 53 * YEAR
    with pytest.raises(InputError, match=r"no time base.*a\.sac.*b\.sac"):
        split_time_base([(t, t), (120 * YEAR, 120 * YEAR)], SPAN_S, names=["a.sac", "b.sac"])
    with pytest.raises(InputError, match="input 0"):  # 2 vs 2: still ambiguous
        split_time_base([(0, 0), (1, 1), (t, t), (t, t)], SPAN_S)


def test_split_on_many_inputs_matches_a_direct_count():
    from aekit.batch_timebase import split_time_base

    rng = np.random.default_rng(3)
    n = 3000  # more anchors than one block of the group count
    lo = 53 * YEAR + rng.integers(0, 10**15, n)
    hi = lo + rng.integers(0, 10**12, n)
    far = rng.choice(n, 40, replace=False)
    lo[far[:20]] -= 40 * YEAR
    hi[far[:20]] -= 40 * YEAR
    hi[far[20:]] += 60 * YEAR
    s = split_time_base(list(zip(lo.tolist(), hi.tolist(), strict=True)), SPAN_S)
    want = np.ones(n, bool)
    want[far] = False
    assert (s.keep == want).all()
    # a window so long that anchor + span overflows int64 keeps everything
    assert split_time_base([(0, 0), (200 * YEAR, 200 * YEAR)], 1e30).keep.all()
