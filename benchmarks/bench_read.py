"""Reading speed: aekit.read against obspy.read and vallenae on the same files (ratios in one run).

Files (written once into a temporary directory): a Vallen .tradb with 8 channels x R triggered
records of 4096 samples at 10 MHz (FLAC and raw blobs, written with vallenae), and a MiniSEED file
with 8 continuous channels at 1 MHz. Each reader is timed best-of-N in interleaved rounds.

Run: ``python -m benchmarks.bench_read [--quick]`` -> docs/bench_read.json, docs/bench_read.png
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from aekit.tables import atomic_path, versions, write_json

DOCS = Path(__file__).resolve().parent.parent / "docs"
TR_MV = 0.0030445


def _tradb(path: Path, records: int, compression: bool) -> int:
    import vallenae as vae

    rng = np.random.default_rng(0)
    with vae.io.TraDatabase(str(path), mode="rwc", compression=compression) as db:
        con = db.connection()
        for ch in range(1, 9):
            con.execute('INSERT INTO tr_params (ID, SetupID, Chan, "ADC_µV", TR_mV) '
                        "VALUES (?, 1, ?, 1.5, ?)", (ch, ch, TR_MV))
        con.commit()
        k = 0
        for r in range(records):
            for ch in range(1, 9):
                k += 1
                data = (rng.normal(0, 30, 4096).astype(np.int16) * (TR_MV * 1e-3))
                db.write(vae.io.TraRecord(time=(r * 10_000 + ch + 0.5) / 1e7, channel=ch,
                                          param_id=ch, pretrigger=1024, threshold=1e-4,
                                          samplerate=10_000_000, samples=4096, data=data,
                                          trai=k))
    return records * 8 * 4096


def _mseed(path: Path, n: int) -> int:
    from obspy import Stream, Trace, UTCDateTime

    rng = np.random.default_rng(1)
    st = Stream()
    for ch in range(1, 9):
        tr = Trace(data=rng.integers(-2000, 2000, n).astype(np.int32))
        tr.stats.sampling_rate = 1e6
        tr.stats.starttime = UTCDateTime(2026, 1, 1)
        tr.stats.station, tr.stats.channel = "AE", f"{ch:03d}"
        st.append(tr)
    st.write(str(path), format="MSEED")
    return 8 * n


def _best(fns: dict[str, Callable[[], object]], rounds: int) -> dict[str, float]:
    best = dict.fromkeys(fns, np.inf)
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


def run(quick: bool) -> dict:
    import obspy
    import vallenae as vae

    import aekit

    records = 50 if quick else 250
    n_mseed = 500_000 if quick else 2_000_000
    rounds = 3 if quick else 5
    out: dict = {"setup": {"tradb": f"8 channels x {records} records x 4096 samples, 10 MHz",
                           "mseed": f"8 channels x {n_mseed} samples, 1 MHz, STEIM2 int32",
                           "timing": "best of interleaved rounds in one run (ratios side by "
                                     "side on a shared 2-core machine)",
                           "quick": quick, "versions": versions()}, "files": {}}
    with tempfile.TemporaryDirectory() as d, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = Path(d)
        cases = {}
        for label, comp in (("tradb_flac", True), ("tradb_raw", False)):
            p = d / f"{label}.tradb"
            cases[label] = (p, _tradb(p, records, comp))
        p = d / "cont.mseed"
        cases["mseed"] = (p, _mseed(p, n_mseed))
        for label, (p, nsamp) in cases.items():
            fns: dict[str, Callable[[], object]] = {
                "aekit.read": lambda p=p: aekit.read(p),
                "obspy.read": lambda p=p: obspy.read(str(p)),
            }
            if label == "mseed":  # the reader's int32 counts, as aekit process reads
                fns["aekit.read(dtype=None)"] = lambda p=p: aekit.read(p, dtype=None)
            if label.startswith("tradb"):
                def vread(p=p):
                    with vae.io.TraDatabase(str(p)) as db:
                        return db.read(show_progress=False)
                fns["vallenae TraDatabase.read"] = vread
            best = _best(fns, rounds)
            out["files"][label] = {
                "samples": nsamp,
                "ms_per_1e6_samples": {k: 1e3 * v / nsamp * 1e6 for k, v in best.items()},
                "ratio_aekit_vs_obspy": best["obspy.read"] / best["aekit.read"],
            }
    return out


def chart(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = list(res["files"])
    readers = ["aekit.read", "aekit.read(dtype=None)", "obspy.read",
               "vallenae TraDatabase.read"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    w = 0.2
    for i, r in enumerate(readers):
        vals = [res["files"][f]["ms_per_1e6_samples"].get(r, np.nan) for f in files]
        ax.bar(np.arange(len(files)) + (i - 1.5) * w, vals, w, label=r,
               color=["C0", "C9", "C3", "C1"][i])
    ax.set_xticks(np.arange(len(files)), files)
    ax.set_ylabel("read time per 1e6 samples (ms)")  # < 10x span: linear
    ax.set_title("Reading recorder files (ratios in one run; obspy.read of .tradb uses aekit's "
                 "plugin)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.2)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller files (< 60 s)")
    args = ap.parse_args(argv)
    res = run(args.quick)
    write_json(res, DOCS / "bench_read.json")
    chart(res, DOCS / "bench_read.png")
    for f, r in res["files"].items():
        cells = ", ".join(f"{k} {v:.1f}" for k, v in r["ms_per_1e6_samples"].items())
        print(f"{f:12s} ms/1e6 samples: {cells}; obspy/aekit time ratio "
              f"{r['ratio_aekit_vs_obspy']:.2f}")


if __name__ == "__main__":
    main()
