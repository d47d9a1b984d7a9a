"""A hand-made processed run with known answers, for the report tests (not a test module).

Event amplitudes follow a truncated power law of exponent 1.15 on [1e-4, 1e-2] V; each event
has 1-4 hits; the truth table holds every hit's arrival (shifted by a known error) plus a
known number of arrivals that no hit recovered. Hits point at the records of the Vallen
sample database shipped in tests/data so that example waveforms can be read back.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from aekit.tables import write_table

DATA = Path(__file__).parent / "data" / "vallen"
SAMPLE_TRADB = DATA / "sample.tradb"
ALPHA, LO, HI = 1.15, 1e-4, 1e-2
N_EVENTS = 600
N_MISSED = 37  # true arrivals without a hit
ONSET_SHIFT_NS = 400  # hit onset - true arrival, every matched hit
DURATION_S = 300.0


def truncated_power_law(rng: np.random.Generator, n: int, a: float, lo: float, hi: float):
    u = rng.random(n)
    p = 1.0 - a
    return (lo**p + u * (hi**p - lo**p)) ** (1.0 / p)


def sample_records() -> list[tuple[int, int]]:
    """(channel, record) of the traces in the Vallen sample database."""
    import aekit

    st = aekit.read(SAMPLE_TRADB)
    return [(int(tr.stats.aekit.channel), int(tr.stats.aekit.record)) for tr in st]


def make_run(root: Path, *, seed: int = 7, with_truth: bool = True,
             with_load: bool = False) -> Path:
    """Write hits/events/activity/failures/summary under root/out; return that directory."""
    rng = np.random.default_rng(seed)
    rec_dir = root / "recordings"
    rec_dir.mkdir(parents=True, exist_ok=True)
    out = root / "out"
    out.mkdir(parents=True, exist_ok=True)
    recs = sample_records()
    amp = truncated_power_law(rng, N_EVENTS, ALPHA, LO, HI)
    # spaced onsets: no two hits of one channel closer than the 200 µs matching tolerance
    t = np.sort(rng.uniform(0, DURATION_S - 1.0, N_EVENTS)) + np.arange(N_EVENTS) * 1e-3
    onset_ns = np.round(t * 1e9).astype(np.int64)
    nch = rng.integers(1, 5, N_EVENTS)
    ev_idx = np.repeat(np.arange(N_EVENTS), nch)
    k = np.concatenate([np.arange(n) for n in nch])
    hit_amp = amp[ev_idx] * 0.8**k  # first channel carries the event amplitude
    ch_rec = np.array([recs[(i + j) % len(recs)] for i, j in zip(ev_idx, k, strict=True)])
    h_on = onset_ns[ev_idx] + k * 20_000
    energy = 1e6 * hit_amp**2  # eu; any monotone map keeps the ordering
    hits = pd.DataFrame({
        "file": str(SAMPLE_TRADB),
        "channel": ch_rec[:, 0],
        "record": ch_rec[:, 1],
        "onset_ns": h_on,
        "onset_s": h_on / 1e9,
        "onset_sample": 500.0,
        "amplitude_v": hit_amp,
        "amplitude_db": 20 * np.log10(hit_amp / 1e-6),
        "energy_eu": energy,
        "signal_strength_vs": hit_amp * 1e-4,
        "duration_s": 1e-4,
        "rise_time_s": 2e-5,
        "counts": 10,
        "rms_noise_v": 1e-5,
        "snr_db": 20 * np.log10(hit_amp / 1e-5),
        "threshold_v": 1e-4,
        "picker": "two_step",
        "pick_quality": 0.9,
        "clipped": False,
    })
    first = k == 0
    events = pd.DataFrame({
        "event_id": np.arange(N_EVENTS),
        "onset_ns": onset_ns,
        "onset_s": onset_ns / 1e9,
        "n_channels": nch,
        "first_channel": ch_rec[first, 0],
        "channels": [",".join(map(str, ch_rec[ev_idx == i, 0])) for i in range(N_EVENTS)],
        "amplitude_v": amp,
        "amplitude_db": 20 * np.log10(amp / 1e-6),
        "energy_eu": 1e6 * amp**2,
        "crosstalk": False,
    })
    edges = np.arange(0.0, DURATION_S + 30.0, 30.0)
    nh, _ = np.histogram(hits["onset_s"], bins=edges)
    ne, _ = np.histogram(events["onset_s"], bins=edges)
    eh, _ = np.histogram(hits["onset_s"], bins=edges, weights=energy)
    activity = pd.DataFrame({
        "window_start_s": edges[:-1], "window_end_s": edges[1:], "n_hits": nh,
        "n_events": ne, "energy_eu": eh, "cumulative_energy_eu": np.cumsum(eh),
    })
    settings: dict = {"picker": "two_step", "window": 30.0}
    if with_load:
        tl = np.linspace(0, DURATION_S, 301)
        eps = 0.1 * tl / 600.0
        import cdm

        force = cdm.force(cdm.Params.preset("paper"), eps)  # the model's own curve
        load = pd.DataFrame({"time_s": tl, "strain": eps, "force_n": force})
        load.to_csv(root / "load.csv", index=False)
        activity["strain"] = 0.1 * activity["window_end_s"] / 600.0
        settings["load"] = str(root / "load.csv")
    write_table(hits, out / "hits.parquet")
    write_table(events, out / "events.parquet")
    write_table(activity, out / "activity.csv")
    pd.DataFrame({"file": [str(rec_dir / "broken.tradb")],
                  "error": ["not a Vallen .tradb"]}).to_csv(out / "failures.csv", index=False)
    summary = {"inputs": [str(rec_dir)], "settings": settings,
               "counts": {"files": 2, "hits": len(hits), "events": N_EVENTS, "failures": 1}}
    (out / "summary.json").write_text(json.dumps(summary))
    if with_truth:
        missed = pd.DataFrame({
            "event_id": rng.integers(0, N_EVENTS, N_MISSED),
            "channel": 9,  # a channel with no hits: these arrivals cannot be matched
            "arrival_ns": rng.integers(0, int(DURATION_S * 1e9), N_MISSED),
            "amplitude_v": 1e-4,
        })
        truth = pd.DataFrame({
            "event_id": ev_idx,
            "channel": ch_rec[:, 0],
            "arrival_ns": h_on - ONSET_SHIFT_NS,
            "amplitude_v": hit_amp / 1.02,
        })
        truth = pd.concat([truth, missed], ignore_index=True)
        truth["arrival_s"] = truth["arrival_ns"] / 1e9
        truth["distance_m"] = 0.05
        truth["snr_db"] = 20.0
        truth["file"] = str(SAMPLE_TRADB)
        write_table(truth, rec_dir / "truth.parquet")
    return out
