"""Reproduce the paper's two model figures with cdm.

1. F(eps) of the "paper" preset (eq. 1, gradual creation of force lines) with the power-law
   fit over eps in [0.005, 0.05] (the paper quotes 2.6; this preset gives 2.63).
2. D(s) of a simulated catalog (loading to eps = 0.1) against the exact law and 1/s on
   log-log axes.

Usage: ``python examples/paper_model_figures.py [-o OUTDIR] [--seed S] [--N0 N]``
(writes OUTDIR/paper_model_figures.png, default OUTDIR = .).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import cdm


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--outdir", default=".", help="output directory")
    ap.add_argument("--seed", type=int, default=1, help="random seed of the catalog")
    ap.add_argument("--N0", type=int, default=784, help="number of force lines")
    args = ap.parse_args(argv)

    p = cdm.Params.preset("paper", N0=args.N0)
    eps = np.linspace(0.0, 0.1, 1001)
    F = cdm.force(p, eps)
    lo, hi = 0.005, 0.05
    expo = cdm.power_law_exponent(eps, F, lo, hi)

    cat = cdm.simulate(p, 0.1, seed=args.seed)
    s = cat["s"].to_numpy()
    K = int(p.K)
    sizes = np.arange(1, K + 1)
    counts = np.bincount(s, minlength=K + 1)[1:]
    exact = p.N0 * cdm.size_distribution(p, sizes, 0.1)

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.4))
    ax[0].plot(eps, F / 1e3, lw=2, label="model, eq. (1) with creation")
    sel = (eps >= lo) & (eps <= hi)
    c = np.exp(np.mean(np.log(F[sel]) - expo * np.log(eps[sel])))
    ax[0].plot(eps[sel], c * eps[sel] ** expo / 1e3, "k--",
               label=f"power-law fit on [{lo}, {hi}]: exponent {expo:.2f}")
    ax[0].plot(eps, cdm.force(p, eps, form="fixed") / 1e3, ":", label="fixed N0 (eq. 2)")
    ax[0].set_xlabel("strain eps")
    ax[0].set_ylabel("force F (kN)")
    ax[0].set_title(f"F(eps), preset 'paper' (alpha {p.alpha}, K {K}, beta {p.beta})")
    ax[0].legend(fontsize=8)

    nz = counts > 0
    ax[1].loglog(sizes[nz], counts[nz], "o", ms=4,
                 label=f"simulated catalog ({len(cat)} events, seed {args.seed})")
    ax[1].loglog(sizes, exact, "-", label="exact expectation (creation, eps_max 0.1)")
    ax[1].loglog(sizes, p.N0 / sizes, "k--", lw=0.8, label="N0 / s")
    ax[1].set_xlabel("avalanche size s (restructurings)")
    ax[1].set_ylabel("number of events D(s)")
    ax[1].set_title("size distribution: exponent 1")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    out = Path(args.outdir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "paper_model_figures.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"power-law exponent over [{lo}, {hi}]: {expo:.3f}; {len(cat)} events; -> {path}")
    return path


if __name__ == "__main__":
    main()
