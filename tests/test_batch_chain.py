"""aekit.process on the real signal chain: aekit.read + aekit.detect_hits per file, then events.

Mixed inputs (MiniSEED at 1 MHz written here, Vallen .tradb from vallenae's examples): the
merged tables must equal what the chain gives when called directly on each file, re-based on
the run start and sorted by onset_ns, channel, file.
"""

from __future__ import annotations

from importlib.util import find_spec
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import aekit
from aekit.batch import detect_file, process
from aekit.batch_testing import simple_post, write_mseed_files
from aekit.tables import read_table

VALLEN = Path(__file__).parent / "data" / "vallen"


def events_post(hits, window, load):
    """Real events; real activity when aekit.windows has landed, else the stand-in."""
    events = aekit.build_events(hits)
    if find_spec("aekit.windows"):
        return events, aekit.activity(hits, events, window=window, load=load)
    return events, simple_post(hits, window)[1]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> list[Path]:
    d = tmp_path_factory.mktemp("chain")
    # near the .tradb records (acquisition-relative ns since 0), so one run spans seconds
    files = write_mseed_files(d, 3, n_channels=4, duration_s=0.05, seed=21,
                              start_ns=5_000_000_000)
    return [*files, VALLEN / "sample.tradb"]


def _direct(inputs):
    frames, t0s = [], []
    for f in inputs:
        st = aekit.read(str(Path(f).absolute()))
        t0 = min(int(tr.stats.aekit.t0_ns) for tr in st)
        frames.append(aekit.detect_hits(st, run_t0_ns=t0))
        t0s.append(t0)
    hits = pd.concat([h for h in frames if len(h)], ignore_index=True)
    hits["onset_s"] = (hits["onset_ns"].to_numpy(np.int64) - min(t0s)) / 1e9
    return hits.sort_values(["onset_ns", "channel", "file"], kind="stable", ignore_index=True)


def test_real_chain_matches_direct_calls(inputs, tmp_path):
    s = process(inputs, tmp_path, post=events_post, window=1.0, progress=False)
    assert s.exit_code == 0 and s.n_files == 4
    hits = read_table(tmp_path / "hits.parquet")
    want = _direct(inputs)
    assert len(hits) == len(want) > 20
    assert set(hits["file"]) == {str(Path(f).absolute()) for f in inputs}
    pd.testing.assert_frame_equal(hits, want, check_dtype=False)
    events = read_table(tmp_path / "events.parquet")
    pd.testing.assert_frame_equal(events, aekit.build_events(want), check_dtype=False)
    # detect_file is what process used: its t0 is the file's acquisition start
    h, t0 = detect_file(str((VALLEN / "sample.tradb").absolute()), {})
    assert t0 == 0 and len(h) == (hits["file"].str.endswith("sample.tradb")).sum()


def test_real_chain_settings_reach_detect_hits(inputs, tmp_path):
    low = process(inputs[:1], tmp_path / "a", post=events_post, threshold_db=150.0,
                  progress=False)
    high = process(inputs[:1], tmp_path / "b", post=events_post, threshold_db=170.0,
                   progress=False)
    assert low.n_hits > high.n_hits > 0
    h = read_table(tmp_path / "a" / "hits.parquet")
    assert np.allclose(h["threshold_v"], 10 ** (150 / 20) * 1e-6)


@pytest.mark.skipif(not find_spec("aekit.windows"), reason="aekit.windows has not landed")
def test_default_post_is_build_events_and_activity(inputs, tmp_path):
    s = process(inputs, tmp_path, window=1.0, progress=False)
    assert s.exit_code == 0
    hits = read_table(tmp_path / "hits.parquet")
    events = aekit.build_events(hits)
    act = pd.read_csv(tmp_path / "activity.csv")
    want = aekit.activity(hits, events, window=1.0)
    pd.testing.assert_frame_equal(act, want.reset_index(drop=True), check_dtype=False)


def test_mixed_time_bases_are_refused_not_expanded(tmp_path):
    from aekit.errors import InputError

    epoch = write_mseed_files(tmp_path / "in", 1, n_channels=2, seed=2)  # 2023 epoch times
    with pytest.raises(InputError, match="time base"):
        process([*epoch, VALLEN / "sample.tradb"], tmp_path / "o", progress=False)
    assert len(list((tmp_path / "o" / "parts").glob("*.parquet"))) == 2  # kept for a rerun


def test_picker_options_reach_detect_hits(inputs, tmp_path):
    opts = {"burst": {"rise": 20e-6}}  # the two-step picker calibrated for a slow rise
    s = process(inputs[:1], tmp_path / "a", post=events_post, picker_options=opts,
                progress=False)
    assert s.exit_code == 0 and s.settings["picker_options"] == opts
    got = read_table(tmp_path / "a" / "hits.parquet")
    st = aekit.read(str(Path(inputs[0]).absolute()))
    t0 = min(int(tr.stats.aekit.t0_ns) for tr in st)
    want = aekit.detect_hits(st, run_t0_ns=t0, picker_options=opts)
    assert np.array_equal(got["onset_ns"].to_numpy(), np.sort(want["onset_ns"].to_numpy()))
    default = process(inputs[:1], tmp_path / "b", post=events_post, progress=False)
    assert "picker_options" not in default.settings  # plain runs keep their part keys
    assert not np.array_equal(got["onset_ns"], read_table(tmp_path / "b" / "hits.parquet")
                              ["onset_ns"])
    # an option the picker does not know fails every input with that one ParameterError
    bad = process(inputs[:1], tmp_path / "c", post=events_post,
                  picker_options={"burst": {"nosuch": 1.0}}, progress=False, retries=0)
    assert bad.n_failed == 1 and bad.failures["error_type"].tolist() == ["ParameterError"]
    assert "nosuch" in bad.failures["message"].iloc[0]
