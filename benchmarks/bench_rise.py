"""Onset accuracy of the two-step picker on the synthesizer's slowly rising bursts, per calibration.

The bursts of :func:`aekit.synthesize` rise linearly over 20 us to a carrier crest (150 kHz,
100 us decay); the picker's default calibration is for abrupt onsets. Records of 2048 samples at
5 MHz (the demo's rate), onsets uniform in [500, 530] samples, white noise at SNR = peak / noise
rms. Three calibrations on the same records: the default, an exponential rise of the same
initial slope (``burst=dict(rise=20e-6)``) and the synthesizer's own shape
(``burst=dict(rise=20e-6, rise_kind="linear")``). Errors are pick - true onset in us.

Run: ``python -m benchmarks.bench_rise [--quick]`` -> docs/bench_rise.json, docs/bench_rise.png
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from aekit.tables import atomic_path, versions, write_json

DOCS = Path(__file__).resolve().parent.parent / "docs"
FS, N = 5e6, 2048
SHAPE = {"f0": 150e3, "tau": 100e-6, "rise": 20e-6}
CALIBRATIONS = {
    "default (abrupt onset)": None,
    "exponential rise, rise=20e-6": SHAPE,
    "rise_kind='linear'": {**SHAPE, "rise_kind": "linear"},
}


def records(snr_db: float, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n noisy synthesizer bursts and their true onsets (samples)."""
    from aekit.synth.waveforms import BurstShape, burst

    rng = np.random.default_rng(seed)
    on = rng.uniform(500.0, 530.0, n)
    t = np.arange(N)[None, :] - on[:, None]
    x = np.where(t > 0, burst(t, BurstShape(SHAPE["f0"], SHAPE["rise"], SHAPE["tau"], FS)), 0.0)
    return x + 10.0 ** (-snr_db / 20.0) * rng.standard_normal(x.shape), on


def run(snrs: list[float], n: int) -> list[dict]:
    import aekit

    rows = []
    for snr in snrs:
        x, on = records(snr, n, seed=int(10 * snr))
        for name, shape in CALIBRATIONS.items():
            p = aekit.pick(x, FS) if shape is None else aekit.pick(x, FS, burst=shape)
            e = (p.onset - on) / FS * 1e6
            ok = np.isfinite(e)
            q10, q50, q90 = np.percentile(e[ok], [10, 50, 90]) if ok.any() else (np.nan,) * 3
            rows.append({"snr_db": snr, "calibration": name, "records": n,
                         "missed": float(1 - ok.mean()), "median_us": float(q50),
                         "p10_us": float(q10), "p90_us": float(q90)})
            print(f"{snr:5.1f} dB  {name:30s} median {q50:+.2f} us  p10/p90 "
                  f"{q10:+.2f} / {q90:+.2f} us")
    return rows


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    for i, name in enumerate(CALIBRATIONS):
        r = [x for x in rows if x["calibration"] == name]
        s = [x["snr_db"] for x in r]
        ax.plot(s, [x["median_us"] for x in r], "o-", color=f"C{i}", label=f"{name}: median")
        ax.fill_between(s, [x["p10_us"] for x in r], [x["p90_us"] for x in r], color=f"C{i}",
                        alpha=0.15, label="p10-p90")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("SNR (dB, peak / noise rms)")
    ax.set_ylabel("pick - true onset (us)")
    ax.set_title("two-step picker on aekit.synthesize bursts (20 us linear rise, 5 MHz)",
                 fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="100 records per SNR, < 60 s")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    n = 100 if args.quick else 400
    rows = run([25.0, 30.0, 35.0, 38.0, 40.0, 45.0, 50.0, 60.0], n)
    res = {"what": __doc__.splitlines()[0], "quick": args.quick, "fs_hz": FS, "samples": N,
           "burst": SHAPE, "rows": rows, "versions": versions(),
           "command": "python -m benchmarks.bench_rise", "elapsed_s": time.perf_counter() - t0}
    DOCS.mkdir(exist_ok=True)
    write_json(res, DOCS / "bench_rise.json")
    plot(rows, DOCS / "bench_rise.png")
    print(f"wrote {DOCS / 'bench_rise.json'} and .png in {res['elapsed_s']:.1f} s")
    return res


if __name__ == "__main__":
    main()
