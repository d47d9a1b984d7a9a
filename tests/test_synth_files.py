"""Synthetic recorder files: what is written reads back as the truth says (vallenae, aekit.read)."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pandas as pd
import pytest

import aekit
from aekit.errors import InputError, OutputError, ParameterError
from aekit.synth import TRUTH_COLUMNS, synthesize
from aekit.synth.waveforms import BurstShape, burst

FS = 10e6
SHAPE = BurstShape(150e3, 20e-6, 100e-6, FS)


def catalog(n: int = 40, seed: int = 0, span_s: float = 2.0, k_max: int = 87) -> pd.DataFrame:
    """Hand-built model catalog: sizes from D(s) ~ 1/s, positions uniform in the disk."""
    rng = np.random.default_rng(seed)
    p = 1.0 / np.arange(1, k_max + 1)
    s = rng.choice(np.arange(1, k_max + 1), size=n, p=p / p.sum())
    r, ph = 0.07 * np.sqrt(rng.random(n)), 2 * np.pi * rng.random(n)
    t = np.sort(rng.random(n)) * span_s + 0.01
    return pd.DataFrame({
        "event_id": np.arange(n), "eps": t / 6000, "time_s": t, "line_id": rng.integers(0, 784, n),
        "eps_star": 0.0, "k_before": 0, "s": s, "df_n": 1.0, "amp_src": s.astype(float),
        "x_m": r * np.cos(ph), "y_m": r * np.sin(ph), "z_m": 0.1 * rng.random(n),
    })


def read_vallen(path):
    from vallenae.io import TraDatabase

    with TraDatabase(str(path)) as db:
        df = db.read(show_progress=False)
        ticks = dict(db.connection().execute("SELECT TRAI, Time FROM tr_data").fetchall())
    return df, ticks


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    truth = synthesize(catalog(), out, seed=11)
    return out, truth


def test_outputs_and_truth_contract(run):
    out, _ = run
    assert {p.name for p in out.iterdir()} == {"synth.tradb", "truth.parquet", "sensors.csv",
                                               "synth.json"}
    back = aekit.read_table(out / "truth.parquet", columns=TRUTH_COLUMNS)
    assert len(back) == 40 * 8
    assert back.attrs["metadata"]["synth"]["seed"] == back.attrs["metadata"]["seed"] == 11
    assert back.attrs["metadata"]["derived"]["noise_rms_v"] == pytest.approx(1e-5)  # 100 uV, 20 dB
    assert back["arrival_ns"].dtype == np.int64
    np.testing.assert_array_equal(back["arrival_s"], back["arrival_ns"] / 1e9)
    sens = pd.read_csv(out / "sensors.csv")
    assert sens["channel"].tolist() == list(range(1, 9))
    assert json.loads((out / "synth.json").read_text())["files"] == ["synth.tradb"]
    # SNR per channel is peak / noise rms
    np.testing.assert_allclose(10 ** (back.snr_db / 20) * 1e-5, back.amplitude_v, rtol=1e-12)


def test_records_read_back_exactly(run):
    """Samples = noise-free burst + noise; timing exact to the ns; threshold and pretrigger."""
    out, truth = run
    meta = truth.attrs["metadata"]["derived"]
    sigma, lsb, thr = meta["noise_rms_v"], meta["lsb_v"], meta["threshold_v"]
    df, ticks = read_vallen(out / "synth.tradb")
    rec = truth[truth.recorded].set_index("record")
    assert len(df) == len(rec) > 100
    assert sorted(df.index) == sorted(rec.index)
    r = rec.loc[df.index]
    # vallenae: Time is the trigger instant (sample `pretrigger` of the record), integer ticks
    np.testing.assert_array_equal([ticks[i] for i in df.index], r.trigger_ns // 100)
    np.testing.assert_array_equal(df.pretrigger, r.pretrigger)
    np.testing.assert_array_equal(r.trigger_ns - r.record_start_ns, r.pretrigger * 100)
    assert (df.threshold < thr).all() and (df.threshold > thr - lsb / 8).all()
    x = np.stack(df.data.to_numpy())
    g = r.amplitude_v.to_numpy()[:, None] * burst(np.arange(x.shape[1])[None, :]
                                                  - r.arrival_sample.to_numpy()[:, None], SHAPE)
    res = (x - g)[r.overlaps.to_numpy() == 0]
    # residual = white noise + rounding: rms sqrt(sigma^2 + lsb^2/12) within 1 %
    want = np.sqrt(sigma**2 + lsb**2 / 12)
    assert res.std() == pytest.approx(want, rel=0.01)
    assert abs(res.mean()) < 5 * want / np.sqrt(res.size)
    # every record holds its trigger: a sample at or above the threshold at index pretrigger
    trig = np.abs(x[np.arange(len(x)), df.pretrigger.to_numpy()])
    assert (trig >= thr * (1 - 1e-6)).all()
    # pretrigger lies before the arrival; the arrival lies within one trigger window before
    a = r.arrival_sample.to_numpy()
    assert (a <= df.pretrigger.to_numpy() + 1).all()
    assert (df.pretrigger.to_numpy() - a < SHAPE.trigger_window).all()


def test_recorded_means_noise_can_cross_the_threshold(run):
    _, truth = run
    meta = truth.attrs["metadata"]["derived"]
    sigma, thr = meta["noise_rms_v"], meta["threshold_v"]
    a = truth.amplitude_v
    assert truth.recorded[a > thr + 5 * sigma].all()  # no channel lost above the threshold
    assert not truth.recorded[a < thr - 6 * sigma].any()
    assert truth.recorded.sum() == (truth.record >= 0).sum()
    assert truth.file[truth.recorded].eq("synth.tradb").all()
    assert truth.file[~truth.recorded].eq("").all()


def test_aekit_reader_maps_records_to_truth(run):
    out, truth = run
    st = aekit.read(out / "synth.tradb")
    rec = truth[truth.recorded].set_index("record")
    assert len(st) == len(rec)
    for tr in st[:50]:
        a = tr.stats.aekit
        row = rec.loc[a.record]
        assert a.channel == row.channel and a.layout == "triggered"
        assert a.start_ns == row.record_start_ns and a.t0_ns == 0
        assert a.pretrigger == row.pretrigger


def test_same_seed_same_samples_and_split_files_identical(run, tmp_path):
    out, truth = run
    cat = catalog()
    t2 = synthesize(cat, tmp_path / "split", seed=11, events_per_file=7)
    names = sorted(p.name for p in (tmp_path / "split").glob("*.tradb"))
    assert names == [f"synth_{k:04d}.tradb" for k in range(6)]
    one, _ = read_vallen(out / "synth.tradb")
    parts = pd.concat([read_vallen(tmp_path / "split" / n)[0] for n in names])
    assert len(parts) == len(one)
    for trai in one.index[::7]:
        np.testing.assert_array_equal(one.loc[trai, "data"], parts.loc[trai, "data"])
    pd.testing.assert_series_equal(truth.recorded, t2.recorded)
    t3 = synthesize(cat, tmp_path / "other", seed=12)
    other, _ = read_vallen(tmp_path / "other" / "synth.tradb")
    common = one.index.intersection(other.index)[:5]
    assert not np.array_equal(one.loc[common[0], "data"], other.loc[common[0], "data"])
    assert len(t3) == len(truth)


def test_overlapping_events_superpose(tmp_path):
    cat = catalog(3)
    cat.loc[1, "time_s"] = cat.loc[0, "time_s"] + 60e-6  # second burst 60 us after the first
    cat.loc[:, ["x_m", "y_m", "z_m", "amp_src"]] = [0.0, 0.0, 0.05, 20.0]
    cat.loc[1, "amp_src"] = 5.0  # the sum stays inside the int16 range set by the largest peak
    truth = synthesize(cat, tmp_path, seed=1, snr_db=60)
    assert not truth.clipped.any()
    sigma = truth.attrs["metadata"]["derived"]["noise_rms_v"]
    df, _ = read_vallen(tmp_path / "synth.tradb")
    first = truth[(truth.event_id == 0) & truth.recorded]
    assert (first.overlaps == 1).all()
    row = first.iloc[0]
    second = truth[(truth.event_id == 1) & (truth.channel == row.channel)].iloc[0]
    n = 4096
    k = np.arange(n)
    g = (row.amplitude_v * burst(k - row.arrival_sample, SHAPE)
         + second.amplitude_v * burst(k - row.arrival_sample
                                      - (second.arrival_ns - row.arrival_ns) / 100, SHAPE))
    res = df.loc[row.record, "data"] - g
    lsb = truth.attrs["metadata"]["derived"]["lsb_v"]
    assert np.abs(res).max() < 6 * np.hypot(sigma, lsb)


def test_continuous_mode_streams(tmp_path):
    cat = catalog(6, span_s=0.004)
    truth = synthesize(cat, tmp_path, seed=3, mode="continuous", snr_db=30)
    st = aekit.read(tmp_path / "synth.tradb")
    assert len(st) == 8
    assert all(tr.stats.aekit.layout == "continuous" and tr.stats.aekit.start_ns == 0 for tr in st)
    sigma = truth.attrs["metadata"]["derived"]["noise_rms_v"]
    lsb = truth.attrs["metadata"]["derived"]["lsb_v"]
    for tr in st:
        rows = truth[truth.channel == tr.stats.aekit.channel]
        k = np.arange(len(tr.data))  # (stats.npts of joined traces: see report)
        g = sum(a * burst(k - s, SHAPE) for a, s in zip(rows.amplitude_v, rows.arrival_sample,
                                                         strict=True))
        res = tr.data - g
        assert res.std() == pytest.approx(np.sqrt(sigma**2 + lsb**2 / 12), rel=0.02)


def test_mseed_round_trips_at_1mhz_and_refuses_10mhz(tmp_path):
    cat = catalog(8)
    t_m = synthesize(cat, tmp_path / "m", seed=5, fs=1e6, format="mseed", record_samples=1024,
                     pretrigger_samples=256)
    t_v = synthesize(cat, tmp_path / "v", seed=5, fs=1e6, record_samples=1024,
                     pretrigger_samples=256)
    pd.testing.assert_frame_equal(t_m.drop(columns="file"), t_v.drop(columns="file"))
    # at 1 MHz the sampled peak is up to 13 % below the continuous one; the written peak is
    # the sampled one plus noise
    d = t_v.attrs["metadata"]["derived"]
    ok = t_v.recorded & (t_v.overlaps == 0)
    dev = (t_v.peak_recorded_v - t_v.peak_sampled_v)[ok]
    assert np.abs(dev).max() < 6.5 * d["noise_rms_v"] + d["lsb_v"]
    loss = (1 - t_v.peak_sampled_v / t_v.amplitude_v)[ok]
    assert 0.05 < loss.max() < 0.14 and loss.min() >= 0
    st = aekit.read(tmp_path / "m" / "synth.mseed", layout="triggered")
    sv = aekit.read(tmp_path / "v" / "synth.tradb")
    key = {(tr.stats.aekit.channel, tr.stats.aekit.start_ns): tr.data for tr in sv}
    assert len(st) == len(sv)
    for tr in st:
        np.testing.assert_allclose(tr.data, key[(tr.stats.aekit.channel, tr.stats.aekit.start_ns)],
                                   rtol=1e-6, atol=0)
    # the writer's own read-back check (used when aekit.io.write is missing) gives the same file
    import sys

    saved = sys.modules.get("aekit.io.write")
    sys.modules["aekit.io.write"] = None  # import fails -> fallback
    try:
        synthesize(cat, tmp_path / "m2", seed=5, fs=1e6, format="mseed", record_samples=1024,
                   pretrigger_samples=256)
    finally:
        if saved is None:
            del sys.modules["aekit.io.write"]
        else:
            sys.modules["aekit.io.write"] = saved
    assert ((tmp_path / "m2" / "synth.mseed").read_bytes()
            == (tmp_path / "m" / "synth.mseed").read_bytes())
    with pytest.raises(ParameterError, match="MiniSEED"):
        synthesize(cat, tmp_path / "bad", fs=10e6, format="mseed")
    assert not (tmp_path / "bad").exists()


def test_refusals_write_nothing(tmp_path):
    cat = catalog(20)
    with pytest.raises(OutputError, match="max_bytes"):
        synthesize(cat, tmp_path / "a", max_bytes=1e5)
    assert not (tmp_path / "a").exists()
    with pytest.raises(OutputError, match="max_bytes"):  # 1 s continuous at 10 MHz: 160 MB
        synthesize(catalog(3, span_s=1.0), tmp_path / "b", mode="continuous", max_bytes=1e8)
    with pytest.raises(ParameterError, match="fs"):
        synthesize(cat, tmp_path / "c", fs=3e6)
    with pytest.raises(ParameterError, match="record_samples"):
        synthesize(cat, tmp_path / "c", record_samples=1000, pretrigger_samples=900)
    with pytest.raises(InputError, match="amp_src"):
        synthesize(cat.drop(columns="amp_src"), tmp_path / "c")
    with pytest.raises(InputError, match="no events"):
        synthesize(cat.iloc[:0], tmp_path / "c")
    bad = cat.copy()
    bad.loc[3, "x_m"] = np.nan
    with pytest.raises(InputError, match="x_m"):
        synthesize(bad, tmp_path / "c")
    many = pd.DataFrame({"event_id": np.arange(1_250_001), "time_s": 1.0, "amp_src": 1.0,
                         "x_m": 0.0, "y_m": 0.0, "z_m": 0.0})
    with pytest.raises(ParameterError, match="truth rows"):
        synthesize(many, tmp_path / "c")
    with pytest.raises(ParameterError, match="events_per_file"):
        synthesize(cat, tmp_path / "c", mode="continuous", events_per_file=3)
    for snr in (-500.0, -20.5, 121.0):  # nothing would trigger / absurd: refused, not empty files
        with pytest.raises(ParameterError, match="snr_db"):
            synthesize(cat, tmp_path / "c", snr_db=snr)
    assert not (tmp_path / "c").exists()
    plan = synthesize(cat, tmp_path / "d", dry_run=True)
    assert not (tmp_path / "d").exists() and plan.attrs["metadata"]["plan"]["n_records"] > 0
    synthesize(cat, tmp_path / "e", seed=1)
    with pytest.raises(OutputError, match="exists"):
        synthesize(cat, tmp_path / "e", seed=1)
    synthesize(cat, tmp_path / "e", seed=1, overwrite=True)


def test_tradb_schema_is_vallens(run):
    out, truth = run
    con = sqlite3.connect(out / "synth.tradb")
    params = con.execute('SELECT ID, Chan, "ADC_µV", TR_mV FROM tr_params').fetchall()
    info = dict(con.execute("SELECT Key, Value FROM tr_globalinfo").fetchall())
    con.close()
    assert [p[1] for p in params] == list(range(1, 9))
    lsb = truth.attrs["metadata"]["derived"]["lsb_v"]
    assert params[0][3] == pytest.approx(lsb * 1e3)
    assert params[0][2] == pytest.approx(lsb * 1e6 / 16)
    assert int(info["TimeBase"]) == 10_000_000
    assert int(info["TRAI"]) == truth.recorded.sum()


def test_cli_synth(tmp_path, capsys):
    from aekit.cli import main

    cat_path = tmp_path / "cat.parquet"
    aekit.write_table(catalog(10), cat_path, metadata={"seed": 4})
    args = ["synth", str(cat_path), "-o", str(tmp_path / "o"), "--seed", "2"]
    assert main([*args, "--events-per-file", "5"]) == 0
    cap = capsys.readouterr()
    assert "records of 4096 samples in 2 file(s)" in cap.err
    assert "wrote" in cap.out
    t = aekit.read_table(tmp_path / "o" / "truth.parquet")
    assert t.attrs["metadata"]["catalog_metadata"]["seed"] == 4
    assert main([*args, "--max-bytes", "1000"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "max_bytes" in err


def test_join_hits_matches_by_file_name_and_record(run):
    from aekit.synth import join_hits

    _, truth = run
    rec = truth[truth.recorded].iloc[:3]
    hits = pd.DataFrame({"file": [f"/elsewhere/{f}" for f in rec.file], "record": rec.record,
                         "onset_ns": rec.arrival_ns + 200, "onset_sample": rec.arrival_sample + 2,
                         "amplitude_v": rec.peak_sampled_v + 1e-6, "channel": rec.channel})
    j = join_hits(hits, truth)
    np.testing.assert_array_equal(j.onset_error_ns, 200)
    np.testing.assert_allclose(j.onset_error_samples, 2)
    np.testing.assert_allclose(j.amplitude_error_v, 1e-6)
    assert (j.channel == j.channel_t).all()
    bad = hits.assign(record=hits.record + 10**6)
    with pytest.raises(InputError, match="no record in the truth"):
        join_hits(bad, truth)
