"""Benchmark of ``aekit.synthesize``: speed, amplitude exponents, onsets of the chain on it.

Run ``python -m benchmarks.bench_synth [--quick]``; writes docs/bench_synth.json and
docs/bench_synth.png. Timings are wall-clock seconds and ratios measured side by side in one
run on the same shared 2-core machine; absolute seconds depend on its load.

Measured:
1. speed: ``synthesize`` (geometry, trigger, rendering, noise, int16, SQLite) for 250 ..
   4000 events x 8 channels of 4096-sample records, against two anchors on the same
   records: vallenae's ``TraDatabase.write`` (one transaction per record) against aekit's
   ``TradbWriter.write`` on the same 2000 records (scaled per record), and direct
   per-sample float64 cos/exp evaluation of the bursts against
   :func:`aekit.synth.waveforms.burst_matrix`;
2. amplitude exponents of a recording of the "paper" catalog (cdm.simulate, N0 = 784, eps
   to 0.1; a hand-built 1/s catalog if cdm has not landed): the sources, the recorded peaks
   corrected for the known geometry, and the raw maximum-channel peaks over several ranges
   (truncated MLE, exponent and sigma from the Fisher information);
3. (full run only) onsets and peaks of ``aekit.process`` on recordings of a small catalog,
   per SNR band, for the default 20 us rise and for a 0.5 us rise.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import brentq

from aekit.synth import synthesize
from aekit.synth.waveforms import BurstShape, burst, burst_matrix
from aekit.tables import versions, write_json

DOCS = Path(__file__).resolve().parent.parent / "docs"
K = 87


def hand_catalog(n: int, seed: int = 0, span_s: float = 600.0) -> pd.DataFrame:
    """Sizes from D(s) = 1/s on 1..87, positions uniform in the 70 mm disk, z in [0, 0.1]."""
    rng = np.random.default_rng(seed)
    p = 1.0 / np.arange(1, K + 1)
    s = rng.choice(np.arange(1, K + 1), size=n, p=p / p.sum())
    r, ph = 0.07 * np.sqrt(rng.random(n)), 2 * np.pi * rng.random(n)
    return pd.DataFrame({"event_id": np.arange(n), "time_s": np.sort(rng.random(n)) * span_s,
                         "s": s, "amp_src": s.astype(float), "x_m": r * np.cos(ph),
                         "y_m": r * np.sin(ph), "z_m": 0.1 * rng.random(n)})


def paper_catalog(n0: int = 784) -> tuple[pd.DataFrame, str]:
    try:
        import cdm

        params = dataclasses.replace(cdm.Params.preset("paper"), N0=n0)
        return cdm.simulate(params, 0.1, seed=2026), f"cdm.simulate paper preset, N0={n0}"
    except (ImportError, AttributeError):
        return hand_catalog(4000), "hand-built 1/s catalog (cdm not available)"


# ------------------------------------------------------------------ truncated MLE
def fit_discrete(x, lo, hi):
    k = np.arange(lo, hi + 1, dtype=float)
    lk, target = np.log(k), np.mean(np.log(x))

    def mom(a):
        w = np.exp(-a * lk - np.max(-a * lk))
        w /= w.sum()
        m = (w * lk).sum()
        return m, (w * (lk - m) ** 2).sum()

    a = brentq(lambda a: mom(a)[0] - target, -10, 10, xtol=1e-12)
    return a, 1 / np.sqrt(len(x) * mom(a)[1])


def fit_continuous(x, lo, hi):
    u, L = np.log(np.asarray(x) / lo), np.log(hi / lo)

    def mom(b):
        if abs(b * L) < 1e-6:
            return L / 2, L * L / 12
        e = np.expm1(b * L)
        return 1 / b - L / e, 1 / b**2 - L * L * (e + 1) / e**2

    b = brentq(lambda b: mom(b)[0] - u.mean(), -50 / L, 50 / L, xtol=1e-12)
    return 1 + b, 1 / np.sqrt(len(x) * mom(b)[1])


# ------------------------------------------------------------------ 1. speed
def bench_speed(sizes: list[int], tmp: Path) -> dict:
    from vallenae.io import TraDatabase, TraRecord

    rows = []
    for n in sizes:
        cat = hand_catalog(n, seed=n)
        out = tmp / f"speed{n}"
        t, c = time.perf_counter(), time.process_time()
        truth = synthesize(cat, out, seed=1)
        dt, cpu = time.perf_counter() - t, time.process_time() - c
        n_rec = int(truth.recorded.sum())
        size = (out / "synth.tradb").stat().st_size
        rows.append({"events": n, "records": n_rec, "seconds": dt, "cpu_seconds": cpu,
                     "records_per_s": n_rec / dt,
                     "MB": size / 1e6, "MB_per_s": size / 1e6 / dt})
        print(f"synthesize {n} events: {n_rec} records, {dt:.2f} s wall, {cpu:.2f} s CPU, "
              f"{size / 1e6:.0f} MB")
    # anchor 1: vallenae TraDatabase.write (one transaction per record) against
    # aekit's TradbWriter (one executemany) on the same 2000 records; wall and CPU
    from aekit.synth.tradb_write import TradbWriter

    n_anchor = 2000
    data = np.random.default_rng(0).normal(0, 1e-5, 4096).astype(np.float32)
    path = tmp / "anchor.tradb"
    TraDatabase.create(str(path))
    with TraDatabase(str(path), mode="rw") as db:
        with db.connection() as con:
            con.execute('INSERT INTO tr_params (ID, SetupID, Chan, "ADC_µV", TR_mV) '
                        "VALUES (1, 1, 1, 1.0, 0.005)")
        t, c = time.perf_counter(), time.process_time()
        for i in range(n_anchor):
            db.write(TraRecord(time=i * 1e-3, channel=1, param_id=1, pretrigger=1024,
                               threshold=5e-5, samplerate=10_000_000, samples=4096, data=data,
                               trai=i + 1))
        v_wall, v_cpu = time.perf_counter() - t, time.process_time() - c
    counts = np.tile(np.rint(data / 5e-6).astype(np.int16), (n_anchor, 1))
    with TradbWriter(tmp / "mine.tradb", [1], 5e-6, 10e6) as w:  # created before the clock
        t, c = time.perf_counter(), time.process_time()
        w.write(np.arange(n_anchor) * 10_000, np.arange(1, n_anchor + 1), np.ones(n_anchor, int),
                np.full(n_anchor, 1024), 10, counts)
        a_wall, a_cpu = time.perf_counter() - t, time.process_time() - c
    # anchor 2: per-sample float64 cos/exp of the bursts vs the template kernel
    shape = BurstShape(150e3, 20e-6, 100e-6, 10e6)
    off = np.random.default_rng(1).uniform(900, 1100, 4000)
    t = time.process_time()
    burst(np.arange(4096)[None, :] - off[:, None], shape)
    direct = time.process_time() - t
    t = time.process_time()
    burst_matrix(off, 4096, shape)
    kernel = time.process_time() - t
    big = rows[-1]
    return {
        "rows": rows,
        "write_records": n_anchor,
        "anchor_vallenae_write_wall_s_per_record": v_wall / n_anchor,
        "anchor_vallenae_write_cpu_s_per_record": v_cpu / n_anchor,
        "aekit_tradbwriter_wall_s_per_record": a_wall / n_anchor,
        "aekit_tradbwriter_cpu_s_per_record": a_cpu / n_anchor,
        "ratio_vallenae_to_aekit_write_wall": v_wall / a_wall,
        "anchor_vallenae_write_wall_s_for_largest": v_wall / n_anchor * big["records"],
        "burst_4000x4096_direct_float64_cpu_s": direct,
        "burst_4000x4096_burst_matrix_cpu_s": kernel,
        "ratio_direct_to_kernel": direct / kernel,
    }


# ------------------------------------------------------------------ 2. exponents
def bench_exponents(tmp: Path) -> dict:
    cat, source = paper_catalog()
    truth = synthesize(cat, tmp / "exp", seed=3, record_samples=1024, pretrigger_samples=256)
    cfg, der = truth.attrs["metadata"]["synth"], truth.attrs["metadata"]["derived"]
    k_max = int(cat["s"].max()) if "s" in cat else K
    res: dict = {"catalog": source, "events": len(cat), "K": k_max}
    a, sd = fit_discrete(cat["amp_src"].to_numpy(), 1, k_max)
    res["source_discrete_1_K"] = {"alpha": a, "sigma": sd, "n": len(cat)}
    rec = truth[truth.recorded & (truth.overlaps == 0) & ~truth.clipped]
    best = rec.loc[rec.groupby("event_id")["peak_recorded_v"].idxmax()]
    r = np.maximum(best.distance_m, cfg["min_distance_m"])
    g = (cfg["ref_distance_m"] / r) * np.exp(-cfg["kappa_per_m"] * (r - cfg["ref_distance_m"]))
    corr = np.clip(np.rint(best.peak_recorded_v / (cfg["ref_amplitude_v"] * g)), 1, k_max)
    a, sd = fit_discrete(corr.to_numpy(), 1, k_max)
    res["corrected_discrete_1_K"] = {"alpha": a, "sigma": sd, "n": len(corr),
                                     "exact_fraction": float((corr == best.amp_src).mean())}
    x = best.peak_recorded_v.to_numpy()
    gmax = (truth.amplitude_v / truth.amp_src).groupby(truth.event_id).max()
    thr = der["threshold_v"]
    windows = {
        "raw_threshold_to_max": (thr, x.max()),
        "raw_100uV_to_max": (1e-4, x.max()),
        "raw_300uV_to_max": (3e-4, x.max()),
        "raw_1mV_to_max": (1e-3, x.max()),
        "raw_interior_maxG_to_KminG": (1.02 * gmax.max(), 0.98 * k_max * gmax.min()),
    }
    for name, (lo, hi) in windows.items():
        sel = x[(x >= lo) & (x <= hi)]
        a, sd = fit_continuous(sel, lo, hi)
        res[name] = {"alpha": a, "sigma": sd, "n": int(sel.size), "xmin_v": lo, "xmax_v": hi}
    res["_ccdf"] = {"raw_peaks_v": np.sort(x).tolist(), "sources": np.sort(
        cat["amp_src"].to_numpy()).tolist(), "ref_amplitude_v": cfg["ref_amplitude_v"]}
    for k, v in res.items():
        if isinstance(v, dict) and "alpha" in v:
            print(f"{k:32s} alpha {v['alpha']:.3f} +- {v['sigma']:.3f} (n = {v['n']})")
    return res


# ------------------------------------------------------------------ 3. chain on it
def bench_chain(tmp: Path) -> dict:
    try:
        import cdm
        from aekit.batch import process
        from aekit.tables import read_table
    except ImportError:
        return {"skipped": "cdm or aekit.process not available"}
    params = dataclasses.replace(cdm.Params.preset("paper"), N0=100)
    cat = cdm.simulate(params, 0.1, seed=2026)
    bands = [(14, 17), (17, 20), (20, 26), (26, 32), (32, 40), (40, 100)]
    out = {}
    for rise in (20e-6, 0.5e-6):
        d = tmp / f"chain{rise:g}"
        truth = synthesize(cat, d / "rec", seed=7, rise_s=rise)
        t = time.perf_counter()
        process(sorted((d / "rec").glob("*.tradb")), d / "out", progress=False)
        dt = time.perf_counter() - t
        hits = read_table(d / "out" / "hits.parquet")
        rec = truth[truth.recorded]
        j = hits.merge(rec, on="record", suffixes=("", "_t"))
        j = j[j.overlaps == 0]
        err = (j.onset_sample - j.arrival_sample).to_numpy()
        damp = ((j.amplitude_v - j.peak_sampled_v) / truth.attrs["metadata"]["derived"][
            "noise_rms_v"]).to_numpy()
        rows = []
        for lo, hi in bands:
            m = ((j.snr_db_t >= lo) & (j.snr_db_t < hi)).to_numpy()
            e = err[m]
            rows.append({"snr_lo_db": lo, "snr_hi_db": hi, "n": int(m.sum()),
                         "median_err": float(np.median(e)),
                         "median_abs_err": float(np.median(np.abs(e))),
                         "p90_abs_err": float(np.percentile(np.abs(e), 90))})
        out[f"rise_{rise * 1e6:g}us"] = {
            "records": len(rec), "hits": len(hits), "process_s": dt, "bands": rows,
            "amp_minus_sampled_peak_over_sigma": {"mean": float(damp.mean()),
                                                  "max_abs": float(np.abs(damp).max())}}
        print(f"chain rise {rise * 1e6:g} us: {len(hits)} hits for {len(rec)} records")
        for r in rows:
            print(f"  {r['snr_lo_db']}-{r['snr_hi_db']} dB: n {r['n']} median {r['median_err']:.2f}"
                  f" |e| median {r['median_abs_err']:.2f} p90 {r['p90_abs_err']:.2f}")
    return out


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncol = 3 if "rise_20us" in result.get("chain", {}) else 2
    fig, ax = plt.subplots(1, ncol, figsize=(5.2 * ncol, 4.2))
    sp = result["speed"]
    recs = np.array([r["records"] for r in sp["rows"]])
    ax[0].loglog(recs, [r["seconds"] for r in sp["rows"]], "o-", color="C0",
                 label="aekit.synthesize, wall (all steps)")
    ax[0].loglog(recs, [r["cpu_seconds"] for r in sp["rows"]], "o:", color="C0",
                 label="aekit.synthesize, CPU")
    ax[0].loglog(recs, recs * sp["anchor_vallenae_write_wall_s_per_record"], "s--", color="C3",
                 label="anchor: vallenae TraDatabase.write, wall\n(writing only, per record)")
    ax[0].loglog(recs, recs * sp["aekit_tradbwriter_wall_s_per_record"], "^--", color="C1",
                 label="aekit TradbWriter, wall\n(writing only, per record)")
    ax[0].xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax[0].set_xlabel("records of 4096 samples (8 channels)")
    ax[0].set_ylabel("time, s")
    ax[0].set_title("speed (side by side, one run)")
    ax[0].legend(fontsize=7, loc="upper left")
    ex = result["exponents"]
    c = ex["_ccdf"]
    x = np.asarray(c["raw_peaks_v"])
    src = np.asarray(c["sources"]) * c["ref_amplitude_v"]
    for v, lab, col in ((src, "sources x 100 uV (amp_src)", "C2"), (x, "raw max-channel peak",
                                                                      "C0")):
        ax[1].loglog(v, 1 - np.arange(v.size) / v.size, lw=1.5, label=lab, color=col)
    w = ex["raw_interior_maxG_to_KminG"]
    ax[1].axvspan(w["xmin_v"], w["xmax_v"], color="0.9", label="interior window (theory: 1/a)")
    ax[1].set_xlabel("peak amplitude, V")
    ax[1].set_ylabel("fraction of events >= amplitude")
    txt = "\n".join(f"{k.replace('raw_', '')}: {v['alpha']:.3f}+-{v['sigma']:.3f}"
                    for k, v in ex.items() if k.startswith("raw_"))
    ax[1].text(0.02, 0.02, txt, transform=ax[1].transAxes, fontsize=7, va="bottom")
    ax[1].set_title(f"amplitude law ({ex['events']} events)")
    ax[1].legend(fontsize=7, loc="upper right")
    if ncol == 3:
        for key, col in (("rise_20us", "C0"), ("rise_0.5us", "C1")):
            rows = result["chain"][key]["bands"]
            mid = [(r["snr_lo_db"] + min(r["snr_hi_db"], 60)) / 2 for r in rows]
            ax[2].semilogy(mid, [max(r["median_abs_err"], 0.05) for r in rows], "o-", color=col,
                           label=f"{key}: median |error|")
            ax[2].semilogy(mid, [max(r["p90_abs_err"], 0.05) for r in rows], "s--", color=col,
                           label=f"{key}: p90 |error|")
        ax[2].set_xlabel("SNR of the channel, dB (peak / noise rms)")
        ax[2].set_ylabel("onset error of aekit.process, samples (10 MHz)")
        ax[2].set_title("default picker on synthetic records")
        ax[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, no chain (< 60 s)")
    args = ap.parse_args(argv)
    sizes = [250, 1000] if args.quick else [250, 1000, 4000]
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        result = {"quick": args.quick, "versions": versions(),
                  "note": "wall-clock and CPU (process_time) seconds on a shared 2-core "
                          "machine; compare ratios measured side by side in this run",
                  "speed": bench_speed(sizes, tmp), "exponents": bench_exponents(tmp)}
        if not args.quick:
            result["chain"] = bench_chain(tmp)
    DOCS.mkdir(exist_ok=True)
    plot(result, DOCS / "bench_synth.png")
    slim = {k: v for k, v in result.items()}
    slim["exponents"] = {k: v for k, v in result["exponents"].items() if not k.startswith("_")}
    write_json(slim, DOCS / "bench_synth.json")
    return result


if __name__ == "__main__":
    main()
    print(json.dumps({"written": [str(DOCS / "bench_synth.json"), str(DOCS / "bench_synth.png")]}))
