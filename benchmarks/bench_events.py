"""Event building and hit-feature throughput: aekit against vallenae, side by side in one run.

    python -m benchmarks.bench_events [--quick]

Writes docs/bench_events.json and docs/bench_events.png. Timings are wall-clock ratios measured
in one process on a shared machine (best of ``repeat`` runs): compare the columns with each
other, not with numbers from another run.

Event building: a synthetic 8-channel run, events at 200/s (exponential gaps), each hitting a
random 1-8 channels within 100 us (the travel-time spread of a 140 mm water-filled cylinder).
aekit.build_events is timed on the hits DataFrame (everything included: sorting, association,
crosstalk, the events table with its strings); vallenae's EventBuilder on a prepared list of
HitRecords (its construction not counted). Both give the same events (checked here).

Hit features: triggered records of 4096 samples (decaying 150 kHz burst in noise, 10 MHz);
aekit.features.hit_features on the 2-D block against a loop over records calling vallenae's
feature functions (peak amplitude, energy, signal strength, duration, rise time, counts).

Vallen agreement: aekit.read + aekit.detect_hits on tests/data/vallen/sample.tradb against the
hardware features of the same hits in sample.pridb (ratio and difference ranges over the 4 hits).
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
import pandas as pd

from aekit.events import build_events
from aekit.features import hit_features

DOCS = Path(__file__).resolve().parent.parent / "docs"


def synthetic_hits(n_events: int, seed: int = 0, n_ch: int = 8) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    t0 = np.cumsum(rng.exponential(1 / 200.0, n_events))
    k = rng.integers(1, n_ch + 1, n_events)
    ev = np.repeat(np.arange(n_events), k)
    rank = np.arange(len(ev)) - np.repeat(np.cumsum(k) - k, k)
    perm = rng.random((n_events, n_ch)).argsort(axis=1) + 1  # distinct channels per event
    t = t0[ev] + rng.uniform(0, 100e-6, len(ev))
    onset_ns = np.rint(t * 1e9).astype(np.int64)
    ch = perm[ev, rank]
    o = np.lexsort((ch, onset_ns))  # time order, ties by channel (aekit's order; vallenae too)
    return pd.DataFrame(
        {
            "channel": ch[o],
            "onset_ns": onset_ns[o],
            "onset_s": onset_ns[o] / 1e9,
            "amplitude_v": rng.lognormal(-7, 1, len(ev)),
            "energy_eu": rng.lognormal(8, 2, len(ev)),
        }
    )


def best_of(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def bench_events(sizes_aekit, sizes_vallenae, repeat) -> list[dict]:
    from vallenae.io.datatypes import HitRecord
    from vallenae.processor import EventBuilder

    rows = []
    for n_ev in sorted(set(sizes_aekit) | set(sizes_vallenae)):
        h = synthetic_hits(n_ev)
        row = {"n_events": n_ev, "n_hits": len(h)}
        if n_ev in sizes_aekit:
            dt = best_of(lambda h=h: build_events(h), repeat)
            row["aekit_s"] = dt
            row["aekit_hits_per_s"] = len(h) / dt
        if n_ev in sizes_vallenae:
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
                for t, c in zip(h["onset_ns"].tolist(), h["channel"].tolist(), strict=True)
            ]
            fh, d1, dn = 200e-6, 200e-6, 200e-6
            box: list = []

            def run(recs=recs, box=box, fh=fh, d1=d1, dn=dn):
                box[:] = list(EventBuilder(fhcdt=fh, dt1x_max=d1, dtnx_max=dn).process_all(recs))

            dt = best_of(run, max(1, repeat // 2))
            row["vallenae_s"] = dt
            row["vallenae_hits_per_s"] = len(h) / dt
            ev = build_events(h)
            row["same_events"] = bool(
                len(ev) == len(box)
                and ev["channels"].tolist() == [",".join(map(str, e.channel_sequence)) for e in box]
            )
        rows.append(row)
        print(row)
    return rows


def burst_records(n_rec: int, n_smp: int = 4096, fs: float = 10e6, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n_smp) / fs
    on = rng.integers(800, 1200, n_rec)[:, None] / fs
    env = np.where(t[None, :] >= on, np.exp(-(t[None, :] - on) / 100e-6), 0.0)
    burst = env * np.sin(2 * np.pi * 150e3 * (t[None, :] - on))
    return 1e-2 * burst + rng.normal(0, 1e-4, (n_rec, n_smp))


def bench_features(sizes, repeat) -> list[dict]:
    from vallenae.features import acoustic_emission as vf

    fs, thr = 10e6, 1e-3
    rows = []
    for n in sizes:
        data = burst_records(n)
        dt_a = best_of(lambda d=data: hit_features(d, fs, thr, pretrigger=800), repeat)

        def loop(d=data):
            for x in d:
                first = vf.first_threshold_crossing(x, thr)
                pk = vf.peak_amplitude_index(x)
                vf.peak_amplitude(x)
                vf.energy(x, fs)
                vf.signal_strength(x, fs)
                vf.duration(x, thr, fs)
                vf.rise_time(x, thr, fs, first, pk)
                vf.counts(x, thr)

        dt_v = best_of(loop, max(1, repeat // 2))
        row = {
            "n_records": n,
            "samples_per_record": data.shape[1],
            "aekit_s": dt_a,
            "aekit_hits_per_s": n / dt_a,
            "vallenae_loop_s": dt_v,
            "vallenae_loop_hits_per_s": n / dt_v,
        }
        rows.append(row)
        print(row)
    return rows


def vallen_agreement() -> dict:
    """aekit features of the 4 hits in tests/data/vallen/sample.tradb against the hardware's."""
    import vallenae as vae

    import aekit

    data = Path(__file__).resolve().parent.parent / "tests" / "data" / "vallen"
    st = aekit.read(str(data / "sample.tradb"))
    with vae.io.PriDatabase(str(data / "sample.pridb")) as pri:
        hw = pri.read_hits().set_index("trai")
    out = {}
    pairs = [
        ("amplitude_v", "amplitude", 1.0),
        ("energy_eu", "energy", 1.0),
        ("signal_strength_vs", "signal_strength", 1e9),
        ("duration_s", "duration", 1.0),
        ("rise_time_s", "rise_time", 1.0),
        ("counts", "counts", 1.0),
        ("rms_noise_v", "rms", 1.0),
    ]
    for label, kw in (("sampled", {}), ("interpolated", {"interpolate": True})):
        for picker in ("exceedance", None):
            hits = aekit.detect_hits(st, picker=picker, **kw)
            ref = hw.loc[hits["record"]]
            rows = {}
            for ours, theirs, scale in pairs:
                a = hits[ours].to_numpy(float) * scale
                b = ref[theirs].to_numpy(float)
                rows[ours] = {
                    "ratio_min": float(np.min(a / b)),
                    "ratio_max": float(np.max(a / b)),
                    "diff_min": float(np.min(a - b)),
                    "diff_max": float(np.max(a - b)),
                }
            name = hits["picker"].iloc[0] if picker is None else picker
            out[f"{label}/{name}"] = rows
    return out


def plot(ev_rows, ft_rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    a = [r for r in ev_rows if "aekit_s" in r]
    v = [r for r in ev_rows if "vallenae_s" in r]
    ax1.plot(
        [r["n_hits"] for r in a],
        [r["aekit_hits_per_s"] for r in a],
        "o-",
        color="C0",
        lw=2,
        label="aekit.build_events",
    )
    ax1.plot(
        [r["n_hits"] for r in v],
        [r["vallenae_hits_per_s"] for r in v],
        "s--",
        color="C1",
        label="vallenae EventBuilder (anchor)",
    )
    ax1.axhline(1e6, color="C0", ls=":", lw=1, label="target 1e6 hits/s")
    ax1.axhline(1.6e5, color="C1", ls=":", lw=1, label="vallenae 1.6e5 hits/s (issue)")
    ax1.set(
        xscale="log",
        yscale="log",
        xlabel="hits in the run",
        ylabel="event building throughput (hits/s)",
        title="Event building (8 channels, VisualAE rules)",
    )
    ax1.legend(fontsize=8)
    ax1.grid(True, which="both", alpha=0.3)
    ax2.plot(
        [r["n_records"] for r in ft_rows],
        [r["aekit_hits_per_s"] for r in ft_rows],
        "o-",
        color="C0",
        lw=2,
        label="aekit hit_features (2-D, vectorised)",
    )
    ax2.plot(
        [r["n_records"] for r in ft_rows],
        [r["vallenae_loop_hits_per_s"] for r in ft_rows],
        "s--",
        color="C1",
        label="vallenae.features, loop over records (anchor)",
    )
    ax2.set(
        xscale="log",
        yscale="log",
        xlabel="records (4096 samples each)",
        ylabel="feature throughput (hits/s)",
        title="Per-hit features",
    )
    ax2.legend(fontsize=8)
    ax2.grid(True, which="both", alpha=0.3)
    fig.text(
        0.5,
        0.005,
        "wall-clock, best of repeats, both measured side by side in one run "
        "on a shared 2-core machine",
        ha="center",
        fontsize=8,
    )
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(path, dpi=120)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small sizes (< 60 s)")
    args = p.parse_args(argv)
    if args.quick:
        ev_a, ev_v, ft, rep = [300, 3_000, 30_000, 200_000], [300, 3_000, 30_000], [100, 1000], 3
    else:
        ev_a = [300, 3_000, 30_000, 300_000, 1_000_000]
        ev_v, ft, rep = [300, 3_000, 30_000, 100_000], [100, 1000, 4000], 5
    t0 = time.perf_counter()
    ev_rows = bench_events(ev_a, ev_v, rep)
    ft_rows = bench_features(ft, rep)
    vallen = vallen_agreement()
    for k, v in vallen.items():
        print(k, {f: (round(r["ratio_min"], 6), round(r["ratio_max"], 6)) for f, r in v.items()})
    DOCS.mkdir(exist_ok=True)
    from aekit.tables import versions, write_json

    out = {
        "benchmark": "bench_events",
        "command": "python -m benchmarks.bench_events" + (" --quick" if args.quick else ""),
        "note": "wall-clock ratios measured side by side in one run on a shared machine",
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
        "versions": versions(),
        "events": ev_rows,
        "features": ft_rows,
        "vallen_hardware_agreement": vallen,
        "elapsed_s": time.perf_counter() - t0,
    }
    write_json(out, DOCS / "bench_events.json")
    plot(ev_rows, ft_rows, DOCS / "bench_events.png")
    print(f"wrote {DOCS / 'bench_events.json'} and .png in {out['elapsed_s']:.1f} s")


if __name__ == "__main__":
    main()
