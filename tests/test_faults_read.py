"""Issue 10: bad recorder files give one clear InputError naming the file (and channel/record).

Every supported format (MiniSEED, SAC, WAV, TSPAIR, SLIST, Vallen .tradb) is checked for:
missing, empty, truncated and header-corrupted files, wrong extensions, non-recorder files,
zero-length traces, NaN/inf samples, mixed sampling rates, gaps/overlaps, channel counts
other than eight, and that ObsPy's PICKLE format is never read (it would execute the file).
"""

from __future__ import annotations

import pickle
import shutil
import sqlite3
import warnings
from pathlib import Path

import faults_util as fu
import numpy as np
import pytest
from obspy import Stream

import aekit
from aekit.errors import InputError, ParameterError
from aekit.io.read import detect_format

FORMATS = list(fu.EXTENSIONS)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> dict[str, Path]:
    return fu.corpus(tmp_path_factory.mktemp("corpus"))


def _one_line(exc: BaseException) -> str:
    text = str(exc)
    assert "\n" not in text, text
    return text


@pytest.mark.parametrize("fmt", FORMATS)
def test_missing_file_names_the_path(tmp_path, fmt):
    p = tmp_path / f"nope{fu.EXTENSIONS[fmt]}"
    with pytest.raises(InputError) as e:
        aekit.read(p)
    assert str(p) in _one_line(e.value)


@pytest.mark.parametrize("fmt", FORMATS)
def test_empty_file(tmp_path, fmt):
    p = tmp_path / f"empty{fu.EXTENSIONS[fmt]}"
    p.write_bytes(b"")
    with pytest.raises(InputError, match="empty") as e:
        aekit.read(p)
    assert str(p) in _one_line(e.value)


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("frac", [0.05, 0.37, 0.61, 0.999])
def test_truncated_file(tmp_path, corpus, fmt, frac):
    raw = corpus[fmt].read_bytes()
    cut = int(len(raw) * frac)
    if fmt == "MSEED":
        cut += 1 if cut % 512 == 0 else 0  # a cut on a record boundary is a valid shorter file
    p = tmp_path / f"cut{fu.EXTENSIONS[fmt]}"
    p.write_bytes(raw[:cut])
    with pytest.raises(InputError) as e:
        aekit.read(p)
    assert str(p) in _one_line(e.value)


def test_mseed_cut_on_record_boundary_is_a_shorter_valid_file(tmp_path, corpus):
    # MiniSEED is a sequence of independent records: nothing can tell this file was longer
    raw = corpus["MSEED"].read_bytes()
    p = tmp_path / "short.mseed"
    p.write_bytes(raw[: 512 * (len(raw) // 1024)])
    st = aekit.read(p)
    assert 0 < sum(tr.stats.npts for tr in st) < 8 * fu.NPTS


# header bytes whose corruption breaks each format's structure (magic / type / size fields)
_HEADER_FLIPS = {
    "MSEED": [6],  # data-quality indicator 'D' of the fixed header
    "SAC": [316, 317],  # npts (int header 9): file size no longer matches
    "WAV": [0, 8],  # 'RIFF', 'WAVE'
    "TSPAIR": [0, 3],  # 'TIMESERIES'
    "SLIST": [0, 3],
    "TRADB": [0, 5],  # 'SQLite format 3'
}


@pytest.mark.parametrize("fmt", FORMATS)
def test_bitflipped_header(tmp_path, corpus, fmt):
    raw = bytearray(corpus[fmt].read_bytes())
    for j in _HEADER_FLIPS[fmt]:
        raw[j] ^= 0x40
    p = tmp_path / f"flip{fu.EXTENSIONS[fmt]}"
    p.write_bytes(bytes(raw))
    with pytest.raises(InputError) as e:
        aekit.read(p)
    assert str(p) in _one_line(e.value)


def test_bitflipped_tradb_blob_names_the_record(tmp_path, corpus):
    p = tmp_path / "blob.tradb"
    shutil.copy(corpus["TRADB"], p)
    con = sqlite3.connect(p)
    trai, blob = con.execute("SELECT TRAI, Data FROM tr_data ORDER BY TRAI LIMIT 1").fetchone()
    bad = bytearray(blob)
    bad[len(bad) // 2:] = bytes(len(bad) - len(bad) // 2)  # the second half of the FLAC stream
    con.execute("UPDATE tr_data SET Data = ? WHERE TRAI = ?", (bytes(bad), trai))
    con.commit()
    con.close()
    with pytest.raises(InputError) as e:
        aekit.read(p)
    msg = _one_line(e.value)
    assert str(p) in msg and f"TRAI {trai}" in msg


@pytest.mark.parametrize("src,wrong", [("MSEED", ".sac"), ("SAC", ".wav"), ("WAV", ".mseed"),
                                       ("SLIST", ".dat"), ("TRADB", ".mseed")])
def test_wrong_extension_is_read_by_content(tmp_path, corpus, src, wrong):
    p = tmp_path / f"renamed{wrong}"
    shutil.copy(corpus[src], p)
    good, renamed = aekit.read(corpus[src]), aekit.read(p)
    assert len(good) == len(renamed)
    for a, b in zip(good, renamed, strict=True):
        np.testing.assert_array_equal(a.data, b.data)
        assert a.stats.aekit.start_ns == b.stats.aekit.start_ns


def test_waveform_named_tradb_is_refused_clearly(tmp_path, corpus):
    p = tmp_path / "really_mseed.tradb"
    shutil.copy(corpus["MSEED"], p)
    with pytest.raises(InputError, match=r"not a Vallen \.tradb") as e:
        aekit.read(p)
    assert str(p) in _one_line(e.value)


@pytest.mark.parametrize(
    "name,content",
    [
        ("notes.mseed", b"These are my lab notes, not a recording.\n" * 20),
        ("image.sac", b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4),
        ("table.wav", b"onset_s,amplitude_v\n0.1,0.2\n" * 50),
        ("archive.tradb", b"PK\x03\x04" + bytes(600)),
        ("noext", bytes(np.random.default_rng(3).integers(0, 256, 4096, dtype=np.uint8))),
    ],
)
def test_not_a_recorder_file(tmp_path, name, content):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(InputError) as e:
        aekit.read(p)
    assert str(p) in _one_line(e.value)


def test_parquet_table_is_not_a_recording(tmp_path):
    import pandas as pd

    p = tmp_path / "hits.parquet"
    aekit.write_table(pd.DataFrame({"a": [1.0, 2.0]}), p)
    # ObsPy's weak WIN detector claims Parquet files: still one InputError naming the file
    with pytest.raises(InputError) as e:
        aekit.read(p)
    assert str(p) in _one_line(e.value)


# ----------------------------------------------------------------------------- PICKLE
class _Payload:
    """Unpickling this writes a marker file: proof that the file's content was executed."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path(self.marker).write_text, ("executed",))


def test_pickle_is_never_unpickled(tmp_path, corpus):
    from obspy.core.util.base import ENTRY_POINTS
    from obspy.core.util.misc import buffered_load_entry_point

    marker = tmp_path / "EXECUTED"
    evil = tmp_path / "evil.mseed"
    evil.write_bytes(pickle.dumps(_Payload(str(marker))))
    # a real ObsPy Stream pickle too: ObsPy's own autodetection would open it
    st_pickle = tmp_path / "stream.sac"
    aekit.read(corpus["SAC"]).write(str(st_pickle), format="PICKLE")
    ep = ENTRY_POINTS["waveform"]["PICKLE"]
    is_pickle = buffered_load_entry_point(ep.dist.name, "obspy.plugin.waveform.PICKLE",
                                          "isFormat")
    assert is_pickle(str(st_pickle))  # the danger is real: ObsPy would detect it
    assert not marker.exists()
    for p in (evil, st_pickle):
        with pytest.raises(InputError, match="unknown format"):
            aekit.read(p)
        with pytest.raises(InputError):
            detect_format(p)
    with pytest.raises(ParameterError, match="PICKLE"):
        aekit.read(st_pickle, format="PICKLE")
    assert not marker.exists()


def test_pickle_in_a_directory_fails_alone_in_a_batch(tmp_path, corpus):
    src = tmp_path / "in"
    src.mkdir()
    marker = tmp_path / "EXECUTED"
    (src / "evil.pickle").write_bytes(pickle.dumps(_Payload(str(marker))))
    shutil.copy(corpus["SAC"], src / "good.sac")
    s = aekit.process(src, tmp_path / "out", retries=0)
    assert not marker.exists()
    assert s.n_failed == 1 and s.n_hits == 1
    assert s.failures.loc[0, "error_type"] == "InputError"


# ----------------------------------------------------------------------------- trace content
def _sac(path: Path, data: np.ndarray, fs: float = fu.FS) -> Path:
    tr = fu.trace(np.asarray(data, dtype=np.float32), 1, fs=fs)
    tr.write(str(path), format="SAC")
    return path


def test_zero_length_trace(tmp_path):
    p = _sac(tmp_path / "zero.sac", np.array([], dtype=np.float32))
    with pytest.raises(InputError, match="zero-length") as e:
        aekit.read(p)
    assert "channel 1" in _one_line(e.value)


def test_zero_length_tradb_record_names_it(tmp_path, corpus):
    p = tmp_path / "zero.tradb"
    shutil.copy(corpus["TRADB"], p)
    con = sqlite3.connect(p)
    trai = con.execute("SELECT MIN(TRAI) FROM tr_data").fetchone()[0]
    con.execute("UPDATE tr_data SET Samples = 0, Data = ? WHERE TRAI = ?", (b"", trai))
    con.commit()
    con.close()
    with pytest.raises(InputError) as e:
        aekit.read(p)
    assert f"TRAI {trai}" in _one_line(e.value) or "zero-length" in str(e.value)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_inf_samples_name_channel_and_sample(tmp_path, bad):
    x = fu.burst_counts().astype(np.float32)
    x[1234] = bad
    p = _sac(tmp_path / "bad.sac", x)
    with pytest.raises(InputError) as e:
        aekit.read(p)
    msg = _one_line(e.value)
    assert str(p) in msg and "channel 1" in msg and "sample 1234" in msg


def test_nan_trace_skipped_on_request_keeps_the_rest(tmp_path):
    st = fu.stream(3)
    for tr in st:
        tr.data = tr.data.astype(np.float32)
    st[1].data[10] = np.nan
    p = tmp_path / "three.mseed"
    st.write(str(p), format="MSEED")
    with pytest.warns(UserWarning, match="dropped"):
        out = aekit.read(p, errors="skip")
    assert sorted(tr.stats.aekit.channel for tr in out) == [1, 3]


def test_mixed_sampling_rates_in_one_file(tmp_path):
    st = fu.stream(2)
    st[1].stats.sampling_rate = 500_000.0
    p = tmp_path / "mixed.mseed"
    st.write(str(p), format="MSEED")
    with pytest.raises(InputError, match="mixed sampling rates") as e:
        aekit.read(p)
    assert str(p) in _one_line(e.value)
    assert len(aekit.read(p, allow_mixed_rates=True)) == 2


@pytest.mark.parametrize("n_channels", [1, 3, 16])
def test_channel_counts_other_than_eight(tmp_path, n_channels):
    p = tmp_path / f"c{n_channels}.mseed"
    fu.stream(n_channels).write(str(p), format="MSEED")
    st = aekit.read(p)
    assert sorted(tr.stats.aekit.channel for tr in st) == list(range(1, n_channels + 1))
    hits = aekit.detect_hits(st)
    assert sorted(hits["channel"]) == list(range(1, n_channels + 1))
    events = aekit.build_events(hits)
    assert events["n_channels"].sum() == n_channels


def test_gap_keeps_pieces_with_exact_times(tmp_path):
    # a continuous channel with a 1000-sample gap: two traces, each timed to the ns, each hit
    a = fu.trace(fu.burst_counts(seed=1), 1)
    b = fu.trace(fu.burst_counts(seed=2), 1, start=fu.START + (fu.NPTS + 1000) / fu.FS)
    p = tmp_path / "gap.mseed"
    Stream([a, b]).write(str(p), format="MSEED")
    st = aekit.read(p)
    assert len(st) == 2
    t0 = fu.START.ns
    assert sorted(tr.stats.aekit.start_ns for tr in st) == [t0, t0 + (fu.NPTS + 1000) * 1000]
    hits = aekit.detect_hits(st)
    assert len(hits) == 2
    expect = np.array([t0, t0 + (fu.NPTS + 1000) * 1000]) + fu.ONSET * 1000
    # two-step/AIC onsets are within a few samples (1 us each) of the true onset
    assert np.all(np.abs(np.sort(hits["onset_ns"].to_numpy()) - expect) < 5_000)


def test_overlap_is_reported(tmp_path):
    a = fu.trace(fu.burst_counts(seed=1), 1)
    b = fu.trace(fu.burst_counts(seed=2), 1, start=fu.START + (fu.NPTS - 500) / fu.FS)
    p = tmp_path / "overlap.mseed"
    Stream([a, b]).write(str(p), format="MSEED")
    with pytest.warns(UserWarning, match="overlap") as w:
        st = aekit.read(p)
    assert str(p) in str(w[0].message) and "channel 1" in str(w[0].message)
    assert len(st) == 2  # nothing silently merged or dropped


def test_valid_files_read_without_warnings(corpus):
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        for p in corpus.values():
            assert len(aekit.read(p)) >= 1


# ----------------------------------------------------------------------------- CLI
def test_cli_missing_input_exit_2(tmp_path, capsys):
    from aekit.cli import main

    code = main(["process", str(tmp_path / "nope.mseed"), "-o", str(tmp_path / "o"),
                 "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "nope.mseed" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("fmt", ["MSEED", "TRADB"])
def test_cli_bad_file_is_listed_in_failures(tmp_path, corpus, capsys, fmt):
    import pandas as pd

    from aekit.cli import main

    bad = tmp_path / f"cut{fu.EXTENSIONS[fmt]}"
    bad.write_bytes(corpus[fmt].read_bytes()[:1000])
    code = main(["process", str(bad), str(corpus["SAC"]), "-o", str(tmp_path / "o"),
                 "--no-progress", "--retries", "0"])
    assert code == 3
    fails = pd.read_csv(tmp_path / "o" / "failures.csv")
    assert list(fails["file"]) == [str(bad.absolute())]
    assert fails.loc[0, "error_type"] == "InputError" and str(bad) in fails.loc[0, "message"]
    assert len(aekit.read_table(tmp_path / "o" / "hits.parquet")) == 1  # the SAC's hit


# corrupt but well-formed SQLite: values no byte fuzzer reaches (found: two escaped as
# OverflowError / ValueError, three gave a trace with a wrong time or channel)
@pytest.mark.parametrize(
    "sql,needle",
    [
        ("UPDATE tr_data SET Time = 9000000000000000000", "out of range"),
        ("UPDATE tr_data SET Chan = 'abc'", "not an integer"),
        ("UPDATE tr_data SET Chan = 0", "1-based"),
        ("UPDATE tr_data SET Pretrigger = 1000000000", "Pretrigger"),
        ("UPDATE tr_data SET Pretrigger = -5", "Pretrigger"),
        ("UPDATE tr_data SET Samples = -1", "Samples"),
        ("UPDATE tr_data SET SampleRate = 0", "sampling rate"),
        ("UPDATE tr_data SET Thr = 1e30", "full scale"),
        ("UPDATE tr_params SET TR_mV = 0", "TR_mV"),
        ("UPDATE tr_data SET DataFormat = 7", "decode"),
        ("UPDATE tr_data SET Data = NULL", "no sample data"),
        ("UPDATE tr_globalinfo SET Value = 'x' WHERE Key = 'TimeBase'", "TimeBase"),
        ("DELETE FROM tr_params", "ParamID"),
    ],
)
def test_corrupt_tradb_header_fields(tmp_path, corpus, sql, needle):
    p = tmp_path / "corrupt.tradb"
    shutil.copy(corpus["TRADB"], p)
    con = sqlite3.connect(p)
    con.execute(sql)
    con.commit()
    con.close()
    with pytest.raises(InputError, match=needle) as e:
        aekit.read(p)
    assert str(p) in _one_line(e.value)


def _read_in_child(path: Path, timeout_s: float = 30.0) -> str:
    """Outcome of aekit.read(path) in a forked child; "HANG" if it outlives ``timeout_s``."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    q = ctx.Queue()

    def work():
        try:
            aekit.read(path)
            q.put("read")
        except Exception as exc:
            q.put(f"{type(exc).__name__}: {exc}")

    proc = ctx.Process(target=work, daemon=True)
    proc.start()
    proc.join(timeout_s)
    if proc.is_alive():
        proc.kill()
        proc.join()
        return "HANG"
    return q.get(timeout=5)


@pytest.mark.parametrize(
    "sql,needle",
    [
        # a SELECT on this "table" never ends: aekit.read hung forever before the fix
        ("ALTER TABLE tr_globalinfo RENAME TO gi; CREATE VIEW tr_globalinfo AS WITH RECURSIVE "
         "c(x) AS (SELECT 1 UNION ALL SELECT x + 1 FROM c) SELECT 'TimeBase' AS Key, x AS Value "
         "FROM c", "is a view"),
        ("ALTER TABLE tr_params ADD COLUMN Bomb BLOB GENERATED ALWAYS AS "
         "(zeroblob(1000000000)) VIRTUAL", "generated"),
    ],
)
def test_crafted_tradb_schema_is_refused_not_run(tmp_path, corpus, sql, needle):
    p = tmp_path / "crafted.tradb"
    shutil.copy(corpus["TRADB"], p)
    con = sqlite3.connect(p)
    con.executescript(sql)
    con.commit()
    con.close()
    out = _read_in_child(p)
    assert out.startswith("InputError") and needle in out and str(p) in out, out
