"""Issue 10: a far-off time (corrupted start date, mixed time bases) is an error, not 5 GB.

Found by the fuzz test: before the guards one MiniSEED with epoch times beside a .tradb (ns
since 0) asked aekit.activity for ~6e7 windows and the process grew past 5 GB.
"""

from __future__ import annotations

import faults_util as fu
import numpy as np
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


def test_batch_names_the_file_with_the_far_off_date(tmp_path):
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
