"""Events: VisualAE association (against vallenae's EventBuilder) and hand-built known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import aekit.events as ev_mod
from aekit.errors import InputError, ParameterError
from aekit.events import EVENT_COLUMNS, associate, build_events

US = 1000  # ns


def table(times_us: list[float], channels: list[int], amps=None, energies=None) -> pd.DataFrame:
    n = len(times_us)
    t = np.rint(np.asarray(times_us, float) * US).astype(np.int64)
    return pd.DataFrame(
        {
            "channel": np.asarray(channels, np.int64),
            "onset_ns": t,
            "onset_s": t / 1e9,
            "amplitude_v": np.ones(n) if amps is None else np.asarray(amps, float),
            "energy_eu": np.ones(n) if energies is None else np.asarray(energies, float),
        }
    )


# ----------------------------------------------------------------------------- known answers
def test_hand_built_events() -> None:
    # event 1: ch 3, 1, 2 within 80 us; 5 ms quiet; event 2: ch 2 then ch 2 again (duplicate)
    h = table(
        [0, 30, 80, 5000, 5050, 5100],
        [3, 1, 2, 2, 4, 2],
        amps=[0.1, 0.3, 0.2, 1e-3, 2e-3, 5e-3],
        energies=[1, 2, 3, 10, 20, 40],
    )
    ev = build_events(h)
    assert list(ev.columns[: len(EVENT_COLUMNS)]) == EVENT_COLUMNS
    assert ev["channels"].tolist() == ["3,1,2", "2,4"]
    assert ev["first_channel"].tolist() == [3, 2]
    assert ev["n_channels"].tolist() == [3, 2]
    assert ev["onset_ns"].tolist() == [0, 5_000_000]
    assert ev["amplitude_v"].tolist() == [0.3, 2e-3]
    assert ev["amplitude_db"].tolist() == pytest.approx([20 * np.log10(3e5), 20 * np.log10(2e3)])
    assert ev["energy_eu"].tolist() == [6, 30]  # the duplicate's 40 eu belongs to no event
    assert ev["dt_ns"].tolist() == ["0,30000,80000", "0,50000"]
    assert ev["close_reason"].tolist() == ["dt1x", "duplicate"]
    assert not ev["crosstalk"].any()
    a = associate(h)
    assert a["event_id"].tolist() == [0, 0, 0, 1, 1, -1]
    assert a["event_rank"].tolist() == [0, 1, 2, 0, 1, -1]
    assert a["dt_first_ns"].tolist() == [0, 30_000, 80_000, 0, 50_000, -1]


def test_dt1x_dtnx_and_fhcdt() -> None:
    h = table([0, 150, 250, 340], [1, 2, 3, 4])
    # DTNX 200: every step of <= 150 us fits; DT1X 300 closes before the hit at 340 us,
    # which cannot open an event either (only 90 us after the last hit: FHCDT 200)
    ev = build_events(h, dt1x_s=300e-6, dtnx_s=200e-6, fhcdt_s=200e-6)
    assert ev["channels"].tolist() == ["1,2,3"]
    assert ev["close_reason"].tolist() == ["dt1x"]
    # DTNX 120 breaks after the first hit; 150 us > FHCDT 100 us, so that hit opens the next
    # event, which the later steps (100, 90 us) join
    ev = build_events(h, dt1x_s=1e-3, dtnx_s=120e-6, fhcdt_s=100e-6)
    assert ev["channels"].tolist() == ["1", "2,3,4"]
    assert ev["close_reason"].tolist() == ["dtnx", "end"]


def test_one_channel() -> None:
    # a second hit on the same channel closes the event and is discarded; the third hit comes
    # more than FHCDT after the discarded one and opens a new event
    h = table([0, 100, 400, 10_000], [5, 5, 5, 5])
    a = associate(h)
    assert a["event_id"].tolist() == [0, -1, 1, 2]
    ev = build_events(h)
    assert ev["channels"].tolist() == ["5", "5", "5"]
    assert not ev["crosstalk"].any()  # one channel: nothing is crosstalk
    multi = build_events(h, allow_multiple_hits_per_channel=True, dt1x_s=1e-3, dtnx_s=1e-3)
    assert multi["channels"].tolist() == ["5,5,5", "5"]
    assert multi["n_channels"].tolist() == [1, 1] and multi["n_hits"].tolist() == [3, 1]


def test_guard_channel_inhibits() -> None:
    # guard 9 first: inhibits; the sensors' hits within FHCDT do not open an event
    h = table([0, 20, 40, 2000, 2030, 2060], [9, 1, 2, 1, 9, 2])
    ev = build_events(h, channels={1: "normal", 2: "normal", 9: "guard"})
    # second burst: a normal channel first, then the guard joins (kept in the event)
    assert ev["channels"].tolist() == ["1,9,2"]
    only = build_events(h, channels=[1, 2])  # channel 9 unused: dropped
    assert only["channels"].tolist() == ["1,2", "1,2"]
    with pytest.raises(ParameterError, match="channel 9"):
        build_events(h, channels={9: "sentinel"})


def test_crosstalk_flag_and_rejection() -> None:
    # four channels at the same instant (within 0.5 us) = crosstalk; then a real event
    h = table([100.0, 100.2, 100.3, 100.5, 5000, 5040, 5070, 5110], [1, 2, 3, 4, 2, 1, 4, 3])
    ev = build_events(h)
    assert ev["crosstalk"].tolist() == [True, False]
    a = associate(h)
    assert a["crosstalk"].tolist() == [True] * 4 + [False] * 4
    rej = build_events(h, reject_crosstalk=True)
    assert rej["channels"].tolist() == ["2,1,4,3"]
    # 3 of 4 channels at one instant is not "all channels"
    h3 = table([100.0, 100.2, 100.3, 5000], [1, 2, 3, 4])
    assert not associate(h3)["crosstalk"].any()
    assert associate(h3, n_channels=3)["crosstalk"].tolist() == [True, True, True, False]


def test_unsorted_input_keeps_order_and_index() -> None:
    h = table([80, 0, 30], [2, 3, 1]).set_axis([10, 11, 12])
    a = associate(h)
    assert a.index.tolist() == [10, 11, 12]
    assert a["event_rank"].tolist() == [2, 0, 1]
    assert build_events(h)["channels"].tolist() == ["3,1,2"]


def test_empty_and_missing_columns() -> None:
    empty = table([], [])
    ev = build_events(empty)
    assert len(ev) == 0 and list(ev.columns[: len(EVENT_COLUMNS)]) == EVENT_COLUMNS
    assert len(associate(empty)) == 0
    with pytest.raises(InputError, match="onset_ns"):
        build_events(pd.DataFrame({"channel": [1]}))
    with pytest.raises(ParameterError, match="dt1x_s"):
        build_events(table([0], [1]), dt1x_s=-1)


# ----------------------------------------------------------------------------- vs vallenae
def _vallenae_events(h: pd.DataFrame, fhcdt, dt1x, dtnx, channels, allow):
    vp = pytest.importorskip("vallenae.processor")
    from vallenae.io.datatypes import HitRecord

    hs = h.sort_values(["onset_ns", "channel"], kind="stable")
    recs = [
        HitRecord(
            time=t / 1e9,
            channel=int(c),
            param_id=0,
            amplitude=0.0,
            duration=0.0,
            energy=0.0,
            rms=0.0,
            threshold=0.0,
            rise_time=0.0,
            signal_strength=0.0,
            counts=0,
            status=0,
        )
        for t, c in zip(hs["onset_ns"], hs["channel"], strict=True)
    ]
    if isinstance(channels, dict):
        names = {
            "normal": vp.ChannelFunction.NORMAL,
            "guard": vp.ChannelFunction.GUARD,
            "combined": vp.ChannelFunction.COMBINED,
        }
        channels = {k: names[v] for k, v in channels.items()}
    b = vp.EventBuilder(
        fhcdt=fhcdt,
        dt1x_max=dt1x,
        dtnx_max=dtnx,
        channels=channels,
        allow_multiple_hits_per_channel=allow,
    )
    return list(b.process_all(recs))


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("tail", [16, 0, 10**9])  # lockstep + scalar tail, all scalar, all numpy
def test_matches_vallenae_event_builder(seed: int, tail: int, monkeypatch) -> None:
    monkeypatch.setattr(ev_mod, "_TAIL", tail)
    rng = np.random.default_rng(seed)
    n = int(rng.integers(50, 400))
    rate = float(rng.choice([1e3, 5e3, 2e4]))  # hits/s: sparse to heavily overlapping
    nch = int(rng.integers(1, 6))
    # microsecond grid: vallenae compares float seconds, aekit integer ns; whole us avoid
    # rounding ties at the comparison limits
    t_us = np.cumsum(np.rint(rng.exponential(1e6 / rate, n)))
    h = table(t_us.tolist(), rng.integers(1, nch + 1, n).tolist())
    fhcdt, dt1x, dtnx = (float(v) + 0.5e-6 for v in rng.choice([50e-6, 200e-6, 1e-3], 3))
    allow = bool(rng.random() < 0.3)
    channels = [None, [1, 2, 3], {1: "normal", 2: "guard", 3: "combined", 4: "normal"}][seed % 3]
    ev = build_events(
        h,
        fhcdt_s=fhcdt,
        dt1x_s=dt1x,
        dtnx_s=dtnx,
        channels=channels,
        allow_multiple_hits_per_channel=allow,
    )
    ref = _vallenae_events(h, fhcdt, dt1x, dtnx, channels, allow)
    assert len(ev) == len(ref)
    assert ev["channels"].tolist() == [",".join(map(str, e.channel_sequence)) for e in ref]
    assert ev["onset_ns"].tolist() == [round(e.time * 1e9) for e in ref]
    names = {1: "dt1x", 2: "dtnx", 3: "duplicate", 4: "end"}
    assert ev["close_reason"].tolist() == [names[int(e.close_reason)] for e in ref]
