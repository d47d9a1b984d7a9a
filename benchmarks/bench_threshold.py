"""Accuracy of the opt-in subsampled automatic threshold (detect_hits(threshold_sample=16384)).

The automatic threshold of a continuous trace is a multiple of the robust noise sigma, 1.4826 x
the median absolute deviation (MAD). ``threshold_sample`` takes the MAD of a spread subsample
(:func:`aekit.hits.spread_sample`, runs of 8 samples) instead of the whole trace. Relative error
against the whole-trace MAD on traces of 1e5 samples, four kinds of data: white Gaussian noise,
noise band-limited to 100-300 kHz at 1 MHz and at 10 MHz (correlated over ~30 samples), and
the benchmark's continuous MiniSEED data (``benchmarks/bench_process.py``: int32 counts, noise
sigma 10, 10 bursts of <= 2 ms per 0.1 s trace at 1 MHz).
Theory for iid samples: rms 1.166 sqrt(1/n_sub - 1/n_all).

Run: ``python -m benchmarks.bench_threshold [--quick]`` -> docs/bench_threshold.json, .png
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from aekit.tables import atomic_path, versions, write_json

DOCS = Path(__file__).resolve().parent.parent / "docs"
N_ALL = 100_000


def traces(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """n traces of N_ALL samples of one kind of data (see the module docstring)."""
    from scipy import signal

    x = rng.standard_normal((n, N_ALL))
    if kind == "white":
        return x
    if kind.startswith("band"):
        fs = 1e6 if kind == "band_1MHz" else 10e6
        sos = signal.butter(4, (100e3, 300e3), btype="band", fs=fs, output="sos")
        return signal.sosfilt(sos, x, axis=1)
    # the continuous files of benchmarks/bench_process.py (int32 counts, sigma 10, 10 bursts)
    import tempfile

    import aekit
    from aekit.batch_testing import write_mseed_files

    with tempfile.TemporaryDirectory() as d:
        files = write_mseed_files(d, math.ceil(n / 8), n_channels=8, duration_s=0.1,
                                  bursts_per_file=10, seed=int(rng.integers(2**31)))
        rows = [tr.data for f in files for tr in aekit.read(str(f))]
    return np.stack(rows[:n])


KINDS = {
    "white": "white Gaussian (float)",
    "band_1MHz": "band-limited 100-300 kHz at 1 MHz",
    "band_10MHz": "band-limited 100-300 kHz at 10 MHz (correlated over ~30 samples)",
    "counts": "integer counts, sigma 10, 10 bursts of 2 ms per trace (the benchmark's data)",
}


def run(n: int) -> list[dict]:
    from aekit.hits import THRESHOLD_SAMPLE, _mad_sigma, spread_sample

    rows = []
    for i, (kind, label) in enumerate(KINDS.items()):
        x = traces(kind, n, np.random.default_rng(100 + i))
        r = np.array([_mad_sigma(spread_sample(row, THRESHOLD_SAMPLE)) / _mad_sigma(row) - 1.0
                      for row in x])  # a few hundred traces, not a hot path
        rows.append({"kind": kind, "label": label, "traces": n, "n_sub": THRESHOLD_SAMPLE,
                     "rms": float(np.sqrt(np.mean(r**2))), "max_abs": float(np.abs(r).max()),
                     "errors": r.tolist()})
        last = rows[-1]
        print(f"{label:70s} rms {100 * last['rms']:.2f} %  max {100 * last['max_abs']:.1f} %")
    return rows


def plot(rows: list[dict], theory: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.4))
    bins = np.linspace(-0.06, 0.06, 61)
    for i, r in enumerate(rows):
        ax.hist(np.clip(r["errors"], bins[0], bins[-1]), bins=bins, histtype="step",
                color=f"C{i}", label=f"{r['label']} (rms {100 * r['rms']:.2f} %)")
    for s in (-theory, theory):
        ax.axvline(s, color="k", lw=0.8, ls=":")
    ax.set_xlabel("subsampled MAD / whole-trace MAD - 1 (dotted: +-1 theory rms, iid)")
    ax.set_ylabel("traces")
    ax.set_title("threshold_sample = 16384 on 1e5-sample traces", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    from aekit.hits import THRESHOLD_SAMPLE

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="60 traces per kind, < 60 s")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = run(60 if args.quick else 300)
    theory = 1.166 * math.sqrt(1 / THRESHOLD_SAMPLE - 1 / N_ALL)
    res = {"what": __doc__.splitlines()[0], "quick": args.quick, "samples": N_ALL,
           "theory_rms_iid": theory, "rows": rows, "versions": versions(),
           "command": "python -m benchmarks.bench_threshold",
           "elapsed_s": time.perf_counter() - t0}
    DOCS.mkdir(exist_ok=True)
    write_json(res, DOCS / "bench_threshold.json")
    plot(rows, theory, DOCS / "bench_threshold.png")
    print(f"theory (iid) rms {100 * theory:.2f} %; wrote {DOCS / 'bench_threshold.json'} "
          f"and .png in {res['elapsed_s']:.1f} s")
    return res


if __name__ == "__main__":
    main()
