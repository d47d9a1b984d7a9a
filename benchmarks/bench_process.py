"""Speed of the whole chain (aekit.read + aekit.detect_hits + aekit.build_events) against
obspy.read alone on the same files, measured side by side in one run.

Data (written once into a temporary directory):

- (a) triggered: Vallen .tradb files from :func:`aekit.synthesize` (8 channels, 4096-sample
  records with 1024 pretrigger at 10 MHz), read by ObsPy through aekit's tradb plugin;
- (b) continuous: MiniSEED files of 8 channels x 0.1 s at 1 MHz with 10 bursts each
  (:func:`aekit.batch_testing.write_mseed_files`, the data of benchmarks/bench_batch.py).

The chain runs per file as ``aekit process`` does (:func:`aekit.batch.detect_file`: read, then
detect_hits with the default picker and thresholds), then build_events once on all hits.
Each side is timed best-of-N in interleaved rounds (the machine is shared); the headline is
the ratio chain_time / obspy_read_time (issue 4: <= 2).

Run: ``python -m benchmarks.bench_process [--quick]`` -> docs/bench_process.json, .png
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from aekit.tables import atomic_path, versions, write_json

DOCS = Path(__file__).resolve().parent.parent / "docs"


def _catalog(n: int, span_s: float, seed: int = 0) -> pd.DataFrame:
    """Model catalog: sizes from D(s) ~ 1/s on 1..87, sources uniform in the 70 mm disk."""
    rng = np.random.default_rng(seed)
    k = np.arange(1, 88)
    s = rng.choice(k, size=n, p=(1.0 / k) / (1.0 / k).sum())
    r, ph = 0.07 * np.sqrt(rng.random(n)), 2 * np.pi * rng.random(n)
    t = np.sort(rng.random(n)) * span_s + 0.01
    return pd.DataFrame({
        "event_id": np.arange(n), "eps": t / 6000, "time_s": t, "line_id": rng.integers(0, 784, n),
        "eps_star": 0.0, "k_before": 0, "s": s, "df_n": 1.0, "amp_src": s.astype(float),
        "x_m": r * np.cos(ph), "y_m": r * np.sin(ph), "z_m": 0.1 * rng.random(n),
    })


def _triggered_files(d: Path, n_events: int, per_file: int) -> list[Path]:
    from aekit.synth.synthesize import synthesize

    synthesize(_catalog(n_events, span_s=n_events * 0.01), d, seed=1,
               events_per_file=per_file, max_bytes=4e9)
    return sorted(d.glob("*.tradb"))


def _continuous_files(d: Path, n_files: int) -> list[Path]:
    from aekit.batch_testing import write_mseed_files

    return write_mseed_files(d, n_files, n_channels=8, duration_s=0.1, bursts_per_file=10, seed=1)


def _obspy_read(files: list[Path]) -> dict:
    from obspy import read

    t = time.perf_counter()
    n = sum(len(read(str(p))) for p in files)
    return {"total": time.perf_counter() - t, "traces": n}


def _chain(files: list[Path], **options) -> dict:
    """read + detect_hits per file (as aekit process), then build_events on all hits."""
    import aekit
    from aekit.batch import READ_OPTIONS

    t_read = t_det = 0.0
    parts = []
    n_tr = 0
    t_all = time.perf_counter()
    for p in files:
        t0 = time.perf_counter()
        st = aekit.read(str(p), **READ_OPTIONS)  # as aekit.batch.detect_file reads
        t1 = time.perf_counter()
        run_t0 = min(int(tr.stats.aekit.t0_ns) for tr in st)
        parts.append(aekit.detect_hits(st, run_t0_ns=run_t0, **options))
        t2 = time.perf_counter()
        t_read += t1 - t0
        t_det += t2 - t1
        n_tr += len(st)
        # aekit process reads each file in a function (aekit.batch.detect_file) whose stream
        # is gone before the next read: holding it here would make every read fresh memory
        del st
    t3 = time.perf_counter()
    hits = pd.concat(parts, ignore_index=True).sort_values(
        ["onset_ns", "channel"], kind="stable", ignore_index=True)
    events = aekit.build_events(hits)
    t4 = time.perf_counter()
    return {"total": t4 - t_all, "aekit_read": t_read, "detect_hits": t_det,
            "build_events": t4 - t3, "traces": n_tr, "hits": len(hits), "events": len(events)}


def _measure(files: list[Path], rounds: int, **options) -> dict:
    _obspy_read(files[:1])  # imports and plugin look-up out of the timings
    _chain(files[:1], **options)
    ob, ch = [], []
    for _ in range(rounds):  # interleaved: both sides see the same machine load
        ob.append(_obspy_read(files))
        ch.append(_chain(files, **options))
    best_ob = min(ob, key=lambda r: r["total"])
    best_ch = min(ch, key=lambda r: r["total"])
    return {
        "files": len(files),
        "mb": round(sum(p.stat().st_size for p in files) / 1e6, 2),
        "obspy_read_s": best_ob["total"],
        "chain_s": best_ch["total"],
        "chain_parts_s": {k: best_ch[k] for k in ("aekit_read", "detect_hits", "build_events")},
        "ratio_chain_over_obspy_read": best_ch["total"] / best_ob["total"],
        # the same from each round's pair (the machine is shared: a spread, not one number)
        "ratio_paired_rounds": [c["total"] / o["total"] for o, c in zip(ob, ch, strict=True)],
        "traces": best_ch["traces"], "hits": best_ch["hits"], "events": best_ch["events"],
        "all_rounds_s": {"obspy_read": [r["total"] for r in ob],
                         "chain": [r["total"] for r in ch]},
    }


_KEYS = ("triggered_tradb", "continuous_mseed", "continuous_mseed_fixed_threshold",
         "continuous_mseed_subsampled_threshold")


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller data, 2 rounds (< 60 s)")
    ap.add_argument("--out", type=Path, default=DOCS, help="output directory (default docs/)")
    args = ap.parse_args(argv)
    n_events, per_file, n_cont, rounds = (250, 50, 40, 2) if args.quick else (1000, 100, 200, 5)
    load0 = os.getloadavg()[0]
    work = Path(tempfile.mkdtemp(prefix="aekit-bench-process-"))
    try:
        trig = _triggered_files(work / "trig", n_events, per_file)
        cont = _continuous_files(work / "cont", n_cont)
        res_t = _measure(trig, rounds)
        res_c = _measure(cont, rounds)
        # the same files with a fixed recorder-style threshold: no whole-trace MAD pass
        res_f = _measure(cont, rounds, threshold_v=60.0)
        # the automatic threshold from the MAD of a 16384-sample spread subsample
        from aekit.hits import THRESHOLD_SAMPLE

        res_s = _measure(cont, rounds, threshold_sample=THRESHOLD_SAMPLE)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    res_t["what"] = ("Vallen .tradb from aekit.synthesize: 8 channels, 4096-sample records "
                     "(1024 pretrigger) at 10 MHz")
    res_c["what"] = "MiniSEED STEIM2, 8 channels x 0.1 s at 1 MHz, 10 bursts per file"
    res_f["what"] = ("the continuous files with threshold_v=60 counts (6 noise rms) given, "
                     "instead of the automatic 6-sigma MAD threshold")
    res_s["what"] = ("the continuous files with the automatic threshold from the MAD of 16384 "
                     "samples spread over each trace (detect_hits(threshold_sample=16384)) "
                     "instead of the exact whole-trace MAD (the default)")
    result = {
        "what": "whole chain (aekit.read + detect_hits per file, then build_events) against "
                "obspy.read alone on the same files; best of interleaved rounds; timings are "
                "ratios measured side by side in one run on a shared 2-core machine",
        "target": "ratio_chain_over_obspy_read <= 2 (issue 4)",
        "triggered_tradb": res_t,
        "continuous_mseed": res_c,
        "continuous_mseed_fixed_threshold": res_f,
        "continuous_mseed_subsampled_threshold": res_s,
        "rounds": rounds,
        "load_average_1min_at_start": load0,
        "versions": versions(),
        "command": "python -m benchmarks.bench_process" + (" --quick" if args.quick else ""),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(result, args.out / "bench_process.json")
    _plot(result, args.out / "bench_process.png")
    for key in _KEYS:
        r = result[key]
        print(f"{key}: obspy.read {r['obspy_read_s']:.2f} s, chain {r['chain_s']:.2f} s "
              f"(read {r['chain_parts_s']['aekit_read']:.2f}, detect "
              f"{r['chain_parts_s']['detect_hits']:.2f}, events "
              f"{r['chain_parts_s']['build_events']:.3f}), ratio "
              f"{r['ratio_chain_over_obspy_read']:.2f} (rounds {min(r['ratio_paired_rounds']):.2f}-"
              f"{max(r['ratio_paired_rounds']):.2f}), {r['hits']} hits")
    return result


def _plot(r: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(18, 4.4))
    for ax, key, title in zip(axes, _KEYS,
                              ("(a) triggered .tradb, 10 MHz", "(b) continuous MiniSEED, 1 MHz",
                               "(b) with a fixed threshold_v (no MAD)",
                               "(b) threshold_sample=16384 (subsampled MAD)"),
                              strict=True):
        d = r[key]
        p = d["chain_parts_s"]
        ax.bar([0], [d["obspy_read_s"]], color="0.6", label="obspy.read only (anchor)")
        bottom = 0.0
        for name, color in (("aekit_read", "C0"), ("detect_hits", "C1"),
                            ("build_events", "C2")):
            ax.bar([1], [p[name]], bottom=bottom, color=color, label=f"aekit: {name}")
            bottom += p[name]
        ax.axhline(2 * d["obspy_read_s"], color="k", ls="--", lw=0.8,
                   label="2 x obspy.read (target)")
        top = max(bottom, 2 * d["obspy_read_s"])
        ax.set_ylim(0, 1.45 * top)  # room for the legend above the bars and the target line
        ax.set_xticks([0, 1], ["obspy.read", "aekit chain"])
        ax.set_ylabel("wall time, s (best of rounds)")
        ax.set_title(f"{title}\n{d['files']} files, {d['traces']} traces, {d['hits']} hits: "
                     f"ratio {d['ratio_chain_over_obspy_read']:.2f}", fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle("whole chain vs obspy.read: ratios measured side by side in one run "
                 "(shared 2-core machine)", fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


if __name__ == "__main__":
    main()
