"""The Vallen .tradb ObsPy plugin: real files, exact timing, round trip with vallenae, bad files."""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import numpy as np
import obspy
import pytest

import aekit
from aekit.errors import InputError
from aekit.io.tradb import is_tradb, read_tradb

DATA = Path(__file__).parent / "data" / "vallen"
TR_MV = 0.0030445  # mV per count, the Vallen steel-plate example's scale (3.04 uV per count)


def _write_tradb(path: Path, records: list[dict], *, tr_mv: float = TR_MV) -> None:
    """Write a .tradb with vallenae: tr_params rows first (SQL), then TraRecords."""
    import vallenae as vae

    with vae.io.TraDatabase(str(path), mode="rwc") as db:
        con = db.connection()
        for ch in sorted({r["channel"] for r in records}):
            con.execute(
                'INSERT INTO tr_params (ID, SetupID, Chan, "ADC_µV", TR_mV) VALUES (?, 1, ?, ?, ?)',
                (ch, ch, tr_mv * 1e3 / 2, tr_mv),
            )
        con.commit()
        for k, r in enumerate(records, start=1):
            ticks = r["ticks"]
            db.write(vae.io.TraRecord(
                # vallenae stores int(time * 1e7): + half a tick so that truncation is exact
                time=(ticks + 0.5) / 1e7, channel=r["channel"], param_id=r["channel"],
                pretrigger=r["pretrigger"], threshold=r.get("threshold", 1e-4),
                samplerate=int(r["fs"]), samples=len(r["data"]), data=r["data"], trai=k,
            ))


def _counts(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.integers(-3000, 3000, n).astype(np.int16)


def test_obspy_read_uses_the_plugin():
    st = obspy.read(str(DATA / "sample.tradb"))
    assert len(st) == 4
    assert is_tradb(DATA / "sample.tradb")
    assert not is_tradb(DATA / "README.md")
    assert not is_tradb(DATA / "sample.pridb")  # SQLite, but no tr_data table


def test_real_file_matches_vallenae_and_pridb_times():
    import vallenae as vae

    st = aekit.read(DATA / "sample.tradb")
    assert [tr.stats.aekit.record for tr in st] == [1, 2, 3, 4]
    with vae.io.TraDatabase(str(DATA / "sample.tradb")) as db:
        for tr in st:
            y, _ = db.read_wave(tr.stats.aekit.record)
            # vallenae scales to float32 volts; aekit to float64: equal to float32 rounding
            np.testing.assert_allclose(tr.data, y, rtol=1e-6, atol=0)
            assert tr.data.dtype == np.float64
    # the hardware hit time (.pridb, integer 100 ns ticks) is the trigger: sample `pretrigger`
    con = sqlite3.connect(f"file:{DATA / 'sample.pridb'}?mode=ro", uri=True)
    hit_ticks = dict(con.execute("SELECT TRAI, Time FROM ae_data WHERE TRAI > 0").fetchall())
    con.close()
    for tr in st:
        a = tr.stats.aekit
        assert a.layout == "triggered" and a.pretrigger == 500 and a.t0_ns == 0
        assert a.start_ns + a.pretrigger * 200 == hit_ticks[a.record] * 100  # 5 MHz: 200 ns
        assert tr.stats.starttime.ns == a.start_ns
        assert a.threshold_v == pytest.approx(1e-4, rel=0.01)
        assert a.file.endswith("sample.tradb")


@pytest.mark.parametrize("fs", [1e6, 5e6, 10e6])
def test_round_trip_identical_to_the_ns(tmp_path, fs):
    rng = np.random.default_rng(int(fs))
    recs = []
    for k, ch in enumerate([1, 2, 3, 8, 1]):
        counts = _counts(rng, 2048 + 17 * k)
        recs.append({"channel": ch, "ticks": 123_456_789 + 10_000 * k + k, "pretrigger": 100 + k,
                     "fs": fs, "data": counts * (TR_MV * 1e-3), "counts": counts})
    path = tmp_path / "rt.tradb"
    _write_tradb(path, recs)
    st = aekit.read(path)
    assert len(st) == len(recs)
    for tr, r in zip(st, recs, strict=True):  # written in time order: read back in that order
        a = tr.stats.aekit
        assert a.channel == r["channel"] and a.record == recs.index(r) + 1
        assert tr.stats.sampling_rate == fs
        np.testing.assert_array_equal(tr.data, r["counts"].astype(np.float64) * (TR_MV * 1e-3))
        trig_ns = r["ticks"] * 100
        assert a.start_ns == trig_ns - round(r["pretrigger"] * 1e9 / fs)
        assert tr.stats.starttime.ns == a.start_ns
        assert a.pretrigger == r["pretrigger"]


def test_continuous_records_are_joined(tmp_path):
    rng = np.random.default_rng(3)
    fs, n = 5e6, 1000  # 1000 samples = 200 us = 2000 ticks
    recs = []
    for k in range(4):
        for ch in (1, 2):
            c = _counts(rng, n)
            recs.append({"channel": ch, "ticks": 50_000 + 2000 * k, "pretrigger": 0, "fs": fs,
                         "data": c * (TR_MV * 1e-3), "counts": c})
    path = tmp_path / "cont.tradb"
    _write_tradb(path, recs)
    st = aekit.read(path)
    assert len(st) == 2
    for tr in st:
        ch = tr.stats.aekit.channel
        mine = [r for r in recs if r["channel"] == ch]
        np.testing.assert_array_equal(
            tr.data, np.concatenate([r["counts"] for r in mine]) * (TR_MV * 1e-3))
        assert tr.stats.aekit.layout == "continuous" and tr.stats.aekit.record == -1
        assert tr.stats.aekit.start_ns == 50_000 * 100
        assert tr.stats.npts == len(tr.data) == 4 * n  # the header counts the joined samples
    assert len(aekit.read(path, layout="triggered")) == 8
    # a gap on one channel keeps the file triggered in auto mode
    recs[-1]["ticks"] += 1
    gap = tmp_path / "gap.tradb"
    _write_tradb(gap, recs)
    assert len(aekit.read(gap)) == 8


def test_channel_selection_and_headonly():
    st = read_tradb(DATA / "sample.tradb", channel=[1, 2])
    assert sorted(tr.stats.aekit.channel for tr in st) == [1, 2]
    head = read_tradb(DATA / "sample.tradb", headonly=True)
    assert len(head) == 4 and all(tr.stats.npts == 0 for tr in head)


def test_flac_and_raw_blobs_decode_the_same():
    a = aekit.read(DATA / "signal-flac.tradb")[0]
    b = aekit.read(DATA / "signal-raw.tradb")[0]
    np.testing.assert_array_equal(a.data, b.data)


def test_bad_tradb_files(tmp_path):
    src = DATA / "signal-raw.tradb"
    raw = src.read_bytes()
    trunc = tmp_path / "trunc.tradb"
    trunc.write_bytes(raw[: len(raw) // 2])
    flip = tmp_path / "flip.tradb"
    b = bytearray(raw)
    b[0] ^= 0xFF
    flip.write_bytes(bytes(b))
    empty = tmp_path / "empty.tradb"
    empty.write_bytes(b"")
    for p in (trunc, flip, empty, tmp_path / "missing.tradb"):
        with pytest.raises(InputError, match=p.name):
            aekit.read(p)
    # header says more samples than the blob holds
    short = tmp_path / "short.tradb"
    shutil.copy(src, short)
    con = sqlite3.connect(short)
    con.execute("UPDATE tr_data SET Samples = Samples + 5")
    con.commit()
    con.close()
    with pytest.raises(InputError, match="truncated"):
        aekit.read(short)
    # a record whose ParamID has no tr_params row
    orphan = tmp_path / "orphan.tradb"
    shutil.copy(src, orphan)
    con = sqlite3.connect(orphan)
    con.execute("DELETE FROM tr_params")
    con.commit()
    con.close()
    with pytest.raises(InputError, match="tr_params"):
        aekit.read(orphan)
