"""Benchmark of aekit.fit against the Cramer-Rao bound and against ``powerlaw`` 2.0.

Two parts, run side by side in one process on the same data (timings are ratios measured
in one run on a shared machine, not absolute speeds):

1. Fixed-range fits in three regimes -- untruncated continuous (alpha 2.5), truncated
   continuous (delta 1.15 on [1, 100], the AE case) and discrete 1/s on 1..K -- over n:
   RMSE / CRB, bias, coverage of the 68 % interval and time per fit, aekit vs powerlaw.
2. The xmin scan (KS-minimising xmin on pure power laws) over n: time of aekit's exact
   branch-and-bound scan vs ``powerlaw.Fit`` and the RMSE of the exponent.

    python -m benchmarks.bench_fit [--quick]

writes docs/bench_fit.json and docs/bench_fit.png (``--out DIR`` to write elsewhere).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import warnings
from pathlib import Path

import numpy as np

from aekit.fit import fit_power_law
from aekit.fit.core import Law, alpha_from_wbar, interval_from_wbar
from aekit.fit.xmin import scan_xmin

DOCS = Path(__file__).resolve().parent.parent / "docs"
REGIMES = {
    "untruncated a=2.5": (False, 1.0, np.inf, 2.5),
    "truncated d=1.15 [1,100]": (False, 1.0, 100.0, 1.15),
    "truncated a=2 [1,10]": (False, 1.0, 10.0, 2.0),
    "discrete 1/s 1..100": (True, 1.0, 100.0, 1.0),
    "discrete s^-0.8 1..100": (True, 1.0, 100.0, 0.8),
    "discrete 1/s 1..1e4": (True, 1.0, 1e4, 1.0),
}


def _pl_fit(x, discrete, xmin, xmax):
    import powerlaw

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        f = powerlaw.Fit(x, xmin=xmin, xmax=None if np.isinf(xmax) else xmax,
                         discrete=discrete, verbose=False)
        return float(f.power_law.alpha), float(f.power_law.sigma)


def fixed_range(ns, reps, pl_reps, seed=0):
    rows = []
    rng = np.random.default_rng(seed)
    for name, (disc, lo, hi, a) in REGIMES.items():
        law = Law(disc, lo, hi)
        for n in ns:
            crb = law.cramer_rao(a, n)
            x = law.sample(a, (reps, n), rng)
            t0 = time.perf_counter()
            wbar = np.log(x / lo).mean(axis=1)
            est = alpha_from_wbar(law, wbar)
            cil, cih, _ = interval_from_wbar(law, wbar, est, np.full(reps, n), 0.68)
            t_vec = (time.perf_counter() - t0) / reps
            # one full fit_power_law call (validation, KS, interval) per sample, a few samples
            k = min(reps, 10)
            t0 = time.perf_counter()
            for i in range(k):
                fit_power_law(x[i], discrete=disc, xmin=lo, xmax=None if np.isinf(hi) else hi)
            t_call = (time.perf_counter() - t0) / k
            m = min(pl_reps, reps)
            t0 = time.perf_counter()
            pl = np.array([_pl_fit(x[i], disc, lo, hi) for i in range(m)])
            t_pl = (time.perf_counter() - t0) / m
            cover = float(np.mean((cil <= a) & (a <= cih)))
            pl_cover = float(np.mean(np.abs(pl[:, 0] - a) <= pl[:, 1]))
            rows.append({
                "regime": name, "n": n, "alpha": a, "crb": crb, "reps": reps,
                "aekit_rmse_over_crb": float(np.sqrt(np.mean((est - a) ** 2)) / crb),
                "aekit_bias": float(np.mean(est) - a),
                "aekit_coverage_68": cover,
                "aekit_s_per_fit_vectorised": t_vec,
                "aekit_s_per_fit_call": t_call,
                "powerlaw_reps": m,
                "powerlaw_rmse_over_crb": float(np.sqrt(np.mean((pl[:, 0] - a) ** 2)) / crb),
                "powerlaw_bias": float(np.mean(pl[:, 0]) - a),
                "powerlaw_coverage_of_its_sigma": pl_cover,
                "powerlaw_s_per_fit": t_pl,
            })
            r = rows[-1]
            print(f"{name:26s} n={n:6d} aekit RMSE/CRB {r['aekit_rmse_over_crb']:.3f} cov "
                  f"{cover:.3f} | powerlaw RMSE/CRB {r['powerlaw_rmse_over_crb']:.2f} "
                  f"bias {r['powerlaw_bias']:+.3f} | {t_call * 1e3:.2f} ms vs "
                  f"{t_pl * 1e3:.2f} ms", flush=True)
    return rows


def _pl_scan(x):
    import powerlaw

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        f = powerlaw.Fit(x, verbose=False)
        return float(f.power_law.alpha), float(f.xmin)


def xmin_scan(plan, seed=1):
    """plan: list of (n, alpha, aekit_reps, powerlaw_reps)."""
    rows = []
    rng = np.random.default_rng(seed)
    for n, a, reps, pl_reps in plan:
        t_ae, t_pl, est_ae, est_pl, same = [], [], [], [], []
        for r in range(reps):
            x = (1 - rng.random(n)) ** (-1 / (a - 1))
            t0 = time.perf_counter()
            sc = scan_xmin(np.sort(x), discrete=False, min_tail=10)
            t_ae.append(time.perf_counter() - t0)
            est_ae.append(sc.alpha)
            if r < pl_reps:
                t0 = time.perf_counter()
                pa, pxmin = _pl_scan(x)
                t_pl.append(time.perf_counter() - t0)
                est_pl.append(pa)
                same.append(bool(pxmin == sc.xmin))
        row = {
            "n": n, "alpha": a, "aekit_reps": reps, "powerlaw_reps": len(t_pl),
            "aekit_s": float(np.median(t_ae)),
            "aekit_rmse": float(np.sqrt(np.mean((np.array(est_ae) - a) ** 2))),
            "powerlaw_s": float(np.median(t_pl)) if t_pl else None,
            "powerlaw_rmse": float(np.sqrt(np.mean((np.array(est_pl) - a) ** 2)))
            if est_pl else None,
            # on the replicates both fitted (the fair comparison)
            "aekit_rmse_same_reps": float(np.sqrt(np.mean((np.array(est_ae[: len(est_pl)])
                                                           - a) ** 2))) if est_pl else None,
            "speedup": float(np.median(t_pl) / np.median(t_ae[: len(t_pl)])) if t_pl else None,
            "same_xmin_as_powerlaw": same,
        }
        rows.append(row)
        sp = f"{row['speedup']:.0f}x" if row["speedup"] else "-"
        print(f"xmin scan n={n:8d} alpha={a}: aekit {row['aekit_s']:.3f} s, powerlaw "
              f"{row['powerlaw_s'] if row['powerlaw_s'] else float('nan'):.2f} s ({sp})",
              flush=True)
    return rows


def plot(fixed, scan, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.8))
    colors = dict(zip(REGIMES, ("C0", "C1", "C2", "C3", "C4", "C5"), strict=True))
    for r in fixed:
        c = colors[r["regime"]]
        s = 20 + 25 * np.log10(r["n"] / 50)
        ax1.scatter(r["aekit_s_per_fit_call"], r["aekit_rmse_over_crb"], color=c, marker="o",
                    s=s, edgecolor="k")
        ax1.scatter(r["powerlaw_s_per_fit"], r["powerlaw_rmse_over_crb"], color=c, marker="x",
                    s=s)
    for name, c in colors.items():
        ax1.scatter([], [], color=c, marker="s", label=name)
    ax1.scatter([], [], color="gray", marker="o", edgecolor="k", label="aekit (o)")
    ax1.scatter([], [], color="gray", marker="x", label="powerlaw 2.0 (x)")
    ax1.axhline(1.0, color="k", lw=0.8)
    ax1.axhline(1.1, color="k", lw=0.8, ls="--")
    ax1.set_xscale("log")
    ax1.set_yscale("log")
    ax1.set_xlabel("time per fit [s] (one fit_power_law call; marker size ~ log n)")
    ax1.set_ylabel("RMSE / Cramer-Rao bound")
    ax1.set_title("Fixed-range fits: accuracy vs time")
    ax1.legend(fontsize=7, loc="upper left")
    for i, a in enumerate(sorted({r["alpha"] for r in scan}, reverse=True)):
        rs = [r for r in scan if r["alpha"] == a]
        ax2.loglog([r["n"] for r in rs], [r["aekit_s"] for r in rs], "o-", color=f"C{i}",
                   label=f"aekit exact KS scan, alpha {a}")
        pl = [(r["n"], r["powerlaw_s"]) for r in rs if r["powerlaw_s"]]
        if pl:
            ax2.loglog(*zip(*pl, strict=True), "x--", color=f"C{i}",
                       label=f"powerlaw.Fit, alpha {a}")
    ax2.set_xlabel("n (pure power law)")
    ax2.set_ylabel("time per scan [s]")
    ax2.set_title("xmin scan (side by side, same data)")
    ax2.legend(fontsize=8)
    fig.text(0.5, 0.005, "timings measured side by side in one run on a shared 2-core machine: "
             "read them as ratios", ha="center", fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small n and few replicates (< 60 s)")
    ap.add_argument("--out", type=Path, default=DOCS, help="directory for the JSON and PNG")
    args = ap.parse_args(argv)
    t0 = time.time()
    if args.quick:
        fixed = fixed_range([100, 1000], reps=300, pl_reps=20)
        plan = [(1000, 2.5, 20, 20), (10_000, 2.5, 3, 1), (100_000, 2.5, 1, 0)]
    else:
        fixed = fixed_range([100, 1000, 10_000], reps=2000, pl_reps=200)
        plan = [(1000, 2.5, 100, 100), (10_000, 2.5, 10, 5), (10_000, 1.5, 5, 1),
                (100_000, 2.5, 3, 1), (1_000_000, 2.5, 1, 0)]
    scan = xmin_scan(plan)
    out = {
        "command": "python -m benchmarks.bench_fit" + (" --quick" if args.quick else ""),
        "note": "timings are ratios measured side by side in one run on a shared machine",
        "machine": platform.platform(),
        "python": platform.python_version(),
        "fixed_range": fixed,
        "xmin_scan": scan,
        "wall_s": time.time() - t0,
    }
    from aekit.tables import write_json

    write_json(out, args.out / "bench_fit.json")
    plot(fixed, scan, args.out / "bench_fit.png")
    print(json.dumps({"wall_s": out["wall_s"]}))


if __name__ == "__main__":
    main()
