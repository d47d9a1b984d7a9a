"""Stability map: for each method, where it fails and whether it says so (issue 9).

Run ``python -m benchmarks.stability [--quick]``; writes docs/stability.json and
docs/stability_{pickers,fit,analytic,simulator}.png.

Every trial ends in one of three outcomes:

- **ok**: a number within tolerance of the exact answer;
- **reported**: the method declined (NaN onset, quality < 0.5, FitError / FitWarning,
  NumericalError) — a failure the user sees;
- **silent**: a confident number outside tolerance — the failure that must not happen.

A method's failure region is where ``ok`` drops below 50 %; it is safe when ``silent`` stays
small everywhere (``SILENT_MAX``). Maps:

1. pickers vs SNR and burst shape (rise time), every aekit picker, 10 MHz 4096-sample records,
   tolerance 10 samples (1 us);
2. fitter vs n, alpha and range (decades of the truncated law), fitted with the right model
   (xmax given) and with the wrong one (untruncated); silent = no warning and |z| > 3 with the
   fit's own sigma;
3. analytic law sigma/E0 (fixed N0) vs K and the distance to eps_c, against a 50-digit mpmath
   evaluation of x^alpha H_K(P0(x)); tolerance 1e-8 relative plus 100 u cond (near the K = inf
   pole the float64 rounding of the strain itself limits any method to u * eps / d);
4. simulator (records engine, fixed N0, full loading) vs K and N0: the events per line must
   match the harmonic number H_K within 4 standard errors, and the restructurings of each line
   must sum to K exactly.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

DOCS = Path(__file__).resolve().parent.parent / "docs"
SILENT_MAX = 0.05  # a method is "unsafe" in a cell where more than 5 % of answers are silent

# ----------------------------------------------------------------------------- pickers
PICK_FS = 10e6
PICK_N = 4096
PICK_TOL = 10.0  # samples (1 us at 10 MHz)
SNRS = (40.0, 20.0, 10.0, 6.0, 3.0, 0.0, -6.0)
RISES = (0.0, 20e-6, 60e-6)  # burst rise time constant, s: the burst shape axis


def picker_cell(name: str, snr_db: float, rise_s: float, m: int, seed: int) -> dict[str, float]:
    """Outcome fractions of picker ``name`` on ``m`` records at one SNR and rise time."""
    import aekit
    from aekit.pickers import synthetic_burst

    rng = np.random.default_rng(seed)
    onset = rng.uniform(1500.0, 2500.0, m)
    x = synthetic_burst(PICK_N, PICK_FS, onset, snr_db, rng, rise=rise_s)
    on, q = aekit.pick(x, PICK_FS, method=name)
    on, q = np.asarray(on, float), np.asarray(q, float)
    conf = np.isfinite(on) & (q >= 0.5)
    good = np.abs(on - onset) <= PICK_TOL
    ok = np.isfinite(on) & good
    silent = conf & ~good
    # the rest declined: NaN onset, or a wrong onset flagged by quality < 0.5
    return {"ok": float(ok.mean()), "silent": float(silent.mean()),
            "reported": float((~ok & ~silent).mean())}


def picker_map(m: int, seed: int = 1) -> dict[str, Any]:
    from aekit.pickers import PICKERS

    out: dict[str, Any] = {"snr_db": list(SNRS), "rise_s": list(RISES), "records": m,
                           "tolerance_samples": PICK_TOL, "fs_hz": PICK_FS, "pickers": {}}
    for name in PICKERS:
        cells = [[picker_cell(name, s, r, m, seed + 31 * i + j) for j, s in enumerate(SNRS)]
                 for i, r in enumerate(RISES)]
        out["pickers"][name] = cells
    return out


# ----------------------------------------------------------------------------- fitter
FIT_NS = (5, 10, 20, 50, 200, 1000)
FIT_ALPHAS = (0.8, 1.0, 1.15, 1.5, 2.5, 3.5)
FIT_DECADES = (1.0, 2.0, 4.0)


def sample_truncated(alpha: float, lo: float, hi: float, size, rng) -> np.ndarray:
    """Inverse-CDF draws of p(x) ~ x^-alpha on [lo, hi] (any real alpha)."""
    u = rng.random(size)
    if abs(alpha - 1.0) < 1e-12:
        return lo * (hi / lo) ** u
    e = 1.0 - alpha
    return (lo ** e + u * (hi ** e - lo ** e)) ** (1.0 / e)


def fit_cell(n: int, alpha: float, decades: float, truncated: bool, reps: int,
             seed: int) -> dict[str, float]:
    import aekit
    from aekit.errors import FitError

    rng = np.random.default_rng(seed)
    hi = 10.0 ** decades
    counts = {"ok": 0, "reported": 0, "silent": 0}
    for _ in range(reps):
        x = sample_truncated(alpha, 1.0, hi, n, rng)
        try:
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always")
                f = aekit.fit_power_law(x, xmin=1.0, xmax=hi if truncated else None)
            warned = any("FitWarning" in type(m.message).__name__ for m in w)
        except FitError:
            counts["reported"] += 1
            continue
        z = abs(f.alpha - alpha) / f.sigma if f.sigma > 0 else np.inf
        if z <= 3.0:
            counts["ok"] += 1
        elif warned:
            counts["reported"] += 1
        else:
            counts["silent"] += 1
    return {k: v / reps for k, v in counts.items()}


def fit_map(reps: int, seed: int = 2, ns=FIT_NS, alphas=FIT_ALPHAS) -> dict[str, Any]:
    # public fit_power_law per sample (its FitError/FitWarning are part of what is mapped);
    # a truncated fit with its profile-likelihood interval costs ~30-100 ms, hence few reps
    out: dict[str, Any] = {"n": list(ns), "alpha": list(alphas),
                           "decades": list(FIT_DECADES), "reps": reps, "cells": {}}
    k = 0
    for model in ("truncated", "untruncated"):
        for d in FIT_DECADES:
            grid = []
            for a in alphas:
                row = []
                for n in ns:
                    k += 1
                    row.append(fit_cell(n, a, d, model == "truncated", reps, seed + k))
                grid.append(row)
            out["cells"][f"{model}|{d:g}"] = grid
    return out


# ----------------------------------------------------------------------------- analytic
AN_KS = (10, 100, 1000, 10_000, 100_000, 1_000_000)
AN_DIST = tuple(10.0 ** -k for k in range(2, 16))  # eps_c - eps, eps_c = 0.043 (K = inf)
AN_TOL = 1e-8


def _analytic_params(K):
    import cdm

    # the spec's reference set (cdm.md section 7): alpha 1, Weibull m = 2, eps_d 0.02
    return cdm.Params(alpha=1.0, disorder=cdm.Weibull(2.0), eps_d=0.02, a=1.01, q=1.01,
                      K=K, beta=0.0)


def _exact_sigma(eps: Any, K: float, digits: int = 60) -> Any:
    """x^alpha H_K(P0(x)) in mpmath (alpha = 1, Weibull m = 2, eps_d = 0.02, a = 1.01)."""
    import mpmath

    with mpmath.workdps(digits):
        x = mpmath.mpf(eps)
        a = mpmath.mpf("1.01")
        P = -mpmath.expm1(-((x / mpmath.mpf("0.02")) ** 2))
        z = a * P
        if math.isinf(K):
            h = (1 - P) / (1 - z) if z < 1 else mpmath.inf
        else:
            S = mpmath.mpf(K) if z == 1 else (1 - z ** K) / (1 - z)
            h = 1 + (a - 1) * P * S
        return x * h if isinstance(eps, mpmath.mpf) else float(x * h)


def _condition(eps: float, d: float, K: float) -> float:
    """|eps dln(sigma)/deps| by a central difference in 50-digit arithmetic."""
    import mpmath

    with mpmath.workdps(50):
        e, h = mpmath.mpf(eps), mpmath.mpf(d) * mpmath.mpf("1e-6")
        up, dn, mid = (_exact_sigma(e + h, K), _exact_sigma(e - h, K), _exact_sigma(e, K))
        return float(abs(e * (mpmath.mpf(up) - mpmath.mpf(dn)) / (2 * h * mpmath.mpf(mid))))


def analytic_map() -> dict[str, Any]:
    import cdm
    from cdm.errors import NumericalError

    ec = cdm.eps_c(_analytic_params(math.inf))
    Ks = [*AN_KS, math.inf]
    cells = []
    for K in Ks:
        p = _analytic_params(K)
        row = []
        for d in AN_DIST:
            eps = ec - d
            try:
                got = float(cdm.sigma(p, [eps], form="fixed")[0])
            except NumericalError:
                row.append({"rel_err": None, "outcome": "reported"})
                continue
            ref = _exact_sigma(eps, K)
            rel = abs(got - ref) / abs(ref) if ref else abs(got)
            # the input strain itself is rounded to float64: near the K = inf pole no method
            # can beat u * cond, cond = |eps dln(sigma)/deps| (estimated in mpmath)
            cond = _condition(eps, d, K) if ref else 0.0
            allowed = AN_TOL + 100 * 2.2e-16 * cond
            outcome = "ok" if rel <= allowed else "silent"
            row.append({"rel_err": rel, "cond": cond, "allowed": allowed, "outcome": outcome})
        cells.append(row)
    return {"K": [("inf" if math.isinf(k) else k) for k in Ks], "distance": list(AN_DIST),
            "eps_c": ec, "tolerance": AN_TOL, "cells": cells}


# ----------------------------------------------------------------------------- simulator
SIM_KS = (1, 2, 10, 100, 10_000, 1_000_000, 1_000_000_000)
SIM_N0S = (1, 10, 100, 1000, 10_000, 100_000)


def sim_cell(K: int, n0: int, seed: int) -> dict[str, Any]:
    """Full loading, fixed N0: events/line ~ H_K (records of i.i.d. draws), sum s = K per line."""
    import cdm
    from cdm.errors import AekitError

    p = cdm.Params.preset("paper", N0=n0, K=K, beta=0.0)
    try:
        c = cdm.simulate(p, math.inf, seed=seed)
    except AekitError as exc:
        return {"outcome": "reported", "z": None, "error": type(exc).__name__}
    h = float(cdm.harmonic(K))
    var = h - float(np.sum(1.0 / np.arange(1, min(K, 10**7) + 1) ** 2)) if K > 1 else 0.0
    mean = len(c) / n0
    z = (mean - h) / math.sqrt(var / n0) if var > 0 else (0.0 if mean == h else math.inf)
    per_line = np.bincount(c["line_id"].to_numpy(), weights=c["s"].to_numpy(), minlength=n0)
    exact_sum = bool(np.all(per_line == K))
    ok = abs(z) <= 4.0 and exact_sum and bool(np.all(c["s"].to_numpy() >= 1))
    return {"outcome": "ok" if ok else "silent", "z": z, "sum_s_is_K": exact_sum,
            "events": len(c)}


def sim_map(max_n0: int, seed: int = 3) -> dict[str, Any]:
    n0s = [n for n in SIM_N0S if n <= max_n0]
    cells = [[sim_cell(K, n0, seed + 7 * i + j) for j, n0 in enumerate(n0s)]
             for i, K in enumerate(SIM_KS)]
    return {"K": list(SIM_KS), "N0": n0s, "cells": cells}


# ----------------------------------------------------------------------------- charts
_CODE = {"ok": 0, "reported": 1, "silent": 2}


def _outcome_cmap():
    from matplotlib.colors import ListedColormap

    return ListedColormap(["#4caf50", "#ffb300", "#d32f2f"])  # ok / reported / silent


def _text_colour(ok: float, bad: bool) -> str:
    """Readable on the Greens map: light text on dark cells, red (light red) for bad ones."""
    if bad:
        return "#ffcdd2" if ok > 0.55 else "#c62828"
    return "white" if ok > 0.55 else "#333333"


def plot_pickers(res: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(res["pickers"])
    cols = 4
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.0 * cols, 2.9 * rows + 0.8), squeeze=False,
                             layout="constrained")
    for ax, name in zip(axes.flat, names, strict=False):
        cells = res["pickers"][name]
        ok = np.array([[c["ok"] for c in row] for row in cells])
        silent = np.array([[c["silent"] for c in row] for row in cells])
        im = ax.imshow(ok, vmin=0, vmax=1, cmap="Greens", aspect="auto")
        for i in range(ok.shape[0]):
            for j in range(ok.shape[1]):
                bad = silent[i, j] > SILENT_MAX
                ax.text(j, i, f"{100 * silent[i, j]:.0f}", ha="center", va="center",
                        fontsize=8, color=_text_colour(ok[i, j], bad),
                        fontweight="bold" if bad else "normal")
        ax.set_xticks(range(len(res["snr_db"])), [f"{s:g}" for s in res["snr_db"]])
        ax.set_yticks(range(len(res["rise_s"])), [f"{1e6 * r:g}" for r in res["rise_s"]])
        ax.set_title(f"aekit {name}", fontsize=10)
        ax.set_xlabel("SNR (dB)")
        ax.set_ylabel("rise time (us)")
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    fig.colorbar(im, ax=axes, shrink=0.6, label="fraction within 10 samples (ok)")
    fig.suptitle("Picker stability: colour = ok fraction; number = % silent wrong picks "
                 f"(confident, > {res['tolerance_samples']:g} samples off; red > "
                 f"{100 * SILENT_MAX:.0f} %); {res['records']} records/cell, 10 MHz",
                 fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fit(res: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(res["cells"])
    fig, axes = plt.subplots(2, len(res["decades"]), figsize=(4.3 * len(res["decades"]), 7.2),
                             squeeze=False)
    for ax, key in zip(axes.flat, keys, strict=True):
        model, d = key.split("|")
        cells = res["cells"][key]
        ok = np.array([[c["ok"] for c in row] for row in cells])
        silent = np.array([[c["silent"] for c in row] for row in cells])
        rep = np.array([[c["reported"] for c in row] for row in cells])
        ax.imshow(ok, vmin=0, vmax=1, cmap="Greens", aspect="auto")
        for i in range(ok.shape[0]):
            for j in range(ok.shape[1]):
                bad = silent[i, j] > SILENT_MAX
                ax.text(j, i, f"{100 * silent[i, j]:.0f}/{100 * rep[i, j]:.0f}", ha="center",
                        va="center", fontsize=8, color=_text_colour(ok[i, j], bad),
                        fontweight="bold" if bad else "normal")
        ax.set_xticks(range(len(res["n"])), [str(n) for n in res["n"]])
        ax.set_yticks(range(len(res["alpha"])), [f"{a:g}" for a in res["alpha"]])
        ax.set_xlabel("n (sample size, log-spaced)")
        ax.set_ylabel("true alpha")
        ax.set_title(f"aekit fit, {model} model; data on {d} decade(s)", fontsize=9)
    fig.suptitle("Fitter stability: colour = fraction with |alpha_hat - alpha| <= 3 sigma_hat; "
                 "text = % silent / % reported (FitError or FitWarning)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_analytic(res: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.8))
    d = np.array(res["distance"])
    for K, row in zip(res["K"], res["cells"], strict=True):
        err = np.array([np.nan if c["rel_err"] is None else max(c["rel_err"], 1e-17)
                        for c in row])
        ax.loglog(d, err, "o-", ms=4, label=f"K = {K}")
        rep = [x for x, c in zip(d, row, strict=True) if c["outcome"] == "reported"]
        if rep:
            ax.loglog(rep, [1e-17] * len(rep), "kx")
    ax.axhline(res["tolerance"], color="#d32f2f", ls="--", lw=1, label="tolerance 1e-8")
    inf_row = res["cells"][-1]
    ax.loglog(d, [c.get("cond", np.nan) * 2.2e-16 for c in inf_row], "k:", lw=1,
              label="K = inf: float64 input rounding, u * cond")
    ax.invert_xaxis()
    ax.set_xlabel("distance to eps_c (strain), eps_c - eps")
    ax.set_ylabel("relative error of cdm.sigma vs 50-digit mpmath")
    ax.set_title("Analytic law (fixed N0): accuracy vs K and distance to eps_c "
                 "(floor 1e-17 = exact; x = NumericalError)", fontsize=10)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sim(res: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    z = np.array([[np.nan if c["z"] is None else c["z"] for c in row] for row in res["cells"]])
    code = np.array([[_CODE[c["outcome"]] for c in row] for row in res["cells"]])
    ax.imshow(code, cmap=_outcome_cmap(), vmin=0, vmax=2, aspect="auto")
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            ax.text(j, i, "err" if np.isnan(z[i, j]) else f"{z[i, j]:+.1f}", ha="center",
                    va="center", fontsize=8)
    ax.set_xticks(range(len(res["N0"])), [f"{n:g}" for n in res["N0"]])
    ax.set_yticks(range(len(res["K"])), [f"{k:g}" for k in res["K"]])
    ax.set_xlabel("N0 (lines, log-spaced)")
    ax.set_ylabel("K (log-spaced)")
    ax.set_title("Simulator (records engine, full loading): z of events/line vs H_K\n"
                 "green ok (|z| <= 4 and sum s = K), amber reported, red silent", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ----------------------------------------------------------------------------- driver
def summarise(res: dict[str, Any]) -> dict[str, Any]:
    """Worst silent rate per method and the failure regions in words (for performance.md)."""
    out: dict[str, Any] = {"pickers": {}, "fit": {}}
    snrs = res["pickers"]["snr_db"]
    for name, cells in res["pickers"]["pickers"].items():
        # row 0: the abrupt burst of the spec's anchor table; later rows: slower rises
        ok_snr = [s for j, s in enumerate(snrs) if cells[0][j]["ok"] >= 0.5]
        out["pickers"][name] = {
            "max_silent_abrupt": max(c["silent"] for c in cells[0]),
            "max_silent_slow_rise": max(c["silent"] for row in cells[1:] for c in row),
            "lowest_snr_ok_abrupt": min(ok_snr) if ok_snr else None,
        }
    for key, cells in res["fit"]["cells"].items():
        out["fit"][key] = {"max_silent": max(c["silent"] for row in cells for c in row)}
    an = res["analytic"]["cells"]
    out["analytic"] = {"silent_cells": sum(c["outcome"] == "silent" for r in an for c in r),
                       "reported_cells": sum(c["outcome"] == "reported" for r in an for c in r),
                       "max_rel_err": max(c["rel_err"] or 0.0 for r in an for c in r)}
    sm = res["simulator"]["cells"]
    out["simulator"] = {"silent_cells": sum(c["outcome"] == "silent" for r in sm for c in r),
                        "max_abs_z": max(abs(c["z"]) for r in sm for c in r
                                         if c["z"] is not None)}
    return out


def run(quick: bool) -> dict[str, Any]:
    from aekit.tables import versions

    t = {}
    res: dict[str, Any] = {"quick": quick, "versions": versions()}
    t0 = time.perf_counter()
    res["pickers"] = picker_map(40 if quick else 150)
    t["pickers"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    res["fit"] = (fit_map(6, ns=(10, 50, 1000), alphas=(0.8, 1.15, 2.5)) if quick
                  else fit_map(12))
    t["fit"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    res["analytic"] = analytic_map()
    t["analytic"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    res["simulator"] = sim_map(10_000 if quick else 100_000)
    t["simulator"] = time.perf_counter() - t0
    res["elapsed_s"] = t
    res["summary"] = summarise(res)
    return res


def main(argv: list[str] | None = None) -> dict[str, Any]:
    from aekit.tables import write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer trials per cell (< 60 s)")
    ap.add_argument("--out", default=str(DOCS), help="output directory (default docs/)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    res = run(args.quick)
    res["command"] = "python -m benchmarks.stability" + (" --quick" if args.quick else "")
    write_json(res, out / "stability.json")
    plot_pickers(res["pickers"], out / "stability_pickers.png")
    plot_fit(res["fit"], out / "stability_fit.png")
    plot_analytic(res["analytic"], out / "stability_analytic.png")
    plot_sim(res["simulator"], out / "stability_simulator.png")
    print(f"stability: {', '.join(f'{k} {v:.1f} s' for k, v in res['elapsed_s'].items())} "
          f"-> {out}/stability.json, stability_*.png")
    return res


if __name__ == "__main__":
    main()
