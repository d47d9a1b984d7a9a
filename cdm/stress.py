"""Stress along a simulated catalog: the Monte Carlo counterpart of eq. (1).

sigma/E0(eps) = (1/N0) sum over born lines of a^k(eps) (eps - eps*)^alpha. Each event of a
line raises its a^k by a^k_before (a^s - 1) from its strain on. For alpha = 1 the sum is
piecewise linear between births and events and is evaluated exactly with cumulative sums;
for other alpha it is evaluated on a strain grid (states per line, chunked).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from cdm.engines import make_births
from cdm.errors import ParameterError
from cdm.params import Params
from cdm.simulate import child_rng, seed_sequence

__all__ = ["catalog_births", "stress_along_catalog"]

_CELLS = 4_000_000  # line x grid cells per chunk


def catalog_births(catalog: pd.DataFrame, params: Params | None = None) -> np.ndarray:
    """Birth strains of all N0 lines of a catalog, rebuilt from its metadata (seed, births)."""
    meta = dict(catalog.attrs.get("metadata") or {})
    if params is None:
        if "params" not in meta:
            raise ParameterError("params: not given and the catalog has no metadata['params']")
        params = Params.from_dict(meta["params"])
    kind = meta.get("births", "stratified")
    rng = None
    if kind == "random":
        if meta.get("seed") is None:
            raise ParameterError("births: random births need the catalog's seed in metadata")
        rng = child_rng(seed_sequence(meta["seed"]), "births")
    return make_births(params, kind, rng)


def stress_along_catalog(
    catalog: pd.DataFrame,
    eps: Any = None,
    *,
    params: Params | None = None,
    births: np.ndarray | None = None,
    sem: bool = False,
) -> pd.DataFrame:
    """Mean stress per line sigma/E0 of a simulated catalog at strains ``eps``.

    Parameters
    ----------
    catalog : DataFrame
        Output of :func:`cdm.simulate` (columns line_id, eps, eps_star, k_before, s).
    eps : array_like, optional
        Strains (dimensionless). Default: the catalog's event strains (exact values there).
    params : Params, optional
        Default: ``catalog.attrs["metadata"]["params"]``.
    births : ndarray, optional
        Birth strain of every line (length N0); default rebuilt from the metadata.
    sem : bool
        Also return the standard error of the mean over lines (costs O(N0 len(eps))).

    Returns
    -------
    DataFrame
        Columns eps, sigma_over_E0, force_n (N0 E0 sigma/E0, N) and, with ``sem=True``, sigma_sem
        (standard error of the line mean: exact for i.i.d. random births, conservative for
        stratified ones).
    """
    meta = dict(catalog.attrs.get("metadata") or {})
    if params is None:
        if "params" not in meta:
            raise ParameterError("params: not given and the catalog has no metadata['params']")
        params = Params.from_dict(meta["params"])
    if births is None:
        births = catalog_births(catalog, params)
    births = np.asarray(births, dtype=float)
    if births.size != params.N0:
        raise ParameterError(f"births: expected {params.N0} lines, got {births.size}")
    grid = np.sort(np.asarray(catalog["eps"], dtype=float)) if eps is None else \
        np.atleast_1d(np.asarray(eps, dtype=float))
    line = np.asarray(catalog["line_id"], dtype=np.int64)
    ev_eps = np.asarray(catalog["eps"], dtype=float)
    # jump of a^k at each event, in float (a^k stays finite for K ln a < 709)
    jump = np.exp(np.asarray(catalog["k_before"]) * params.ln_a) * np.expm1(
        np.asarray(catalog["s"]) * params.ln_a)
    N0 = params.N0
    m2 = None
    if params.alpha == 1.0:
        mean = _exact_alpha1(grid, births, line, ev_eps, jump) / N0
        if sem:
            _, m2 = _on_grid(grid, births, line, ev_eps, jump, 1.0)
    else:
        mean, m2 = _on_grid(grid, births, line, ev_eps, jump, params.alpha)
    out = pd.DataFrame({"eps": grid, "sigma_over_E0": mean, "force_n": N0 * params.E0 * mean})
    if sem:
        out["sigma_sem"] = np.sqrt(np.maximum(m2 - mean**2, 0.0) / max(N0 - 1, 1))
    return out


def _exact_alpha1(grid, births, line, ev_eps, jump):
    """sum_l a^k_l (eps - eps*_l) over born lines, exact, from sorted cumulative sums."""
    bs = np.sort(births)
    cb = np.concatenate([[0.0], np.cumsum(bs)])
    nb = np.searchsorted(bs, grid, side="right")
    base = nb * grid - cb[nb]
    o = np.argsort(ev_eps, kind="stable")
    e_sorted, j_sorted = ev_eps[o], jump[o]
    cj = np.concatenate([[0.0], np.cumsum(j_sorted)])
    cjs = np.concatenate([[0.0], np.cumsum(j_sorted * births[line[o]])])
    ne = np.searchsorted(e_sorted, grid, side="right")
    return base + cj[ne] * grid - cjs[ne]


def _on_grid(grid, births, line, ev_eps, jump, alpha):
    """Mean and second moment over lines of a^k (eps - eps*)^alpha at each grid strain."""
    N0, G = births.size, grid.size
    o = np.argsort(grid)
    gs = grid[o]
    gi = np.searchsorted(gs, ev_eps, side="left")  # first grid point at or after the event
    mean = np.zeros(G)
    m2 = np.zeros(G)
    per = max(1, _CELLS // max(G, 1))
    for l0 in range(0, N0, per):
        l1 = min(N0, l0 + per)
        sel = (line >= l0) & (line < l1) & (gi < G)
        A = np.zeros((l1 - l0, G + 1))
        np.add.at(A, (line[sel] - l0, gi[sel]), jump[sel])
        ak = 1.0 + np.cumsum(A[:, :G], axis=1)
        x = gs[None, :] - births[l0:l1, None]
        with np.errstate(invalid="ignore"):
            c = np.where(x > 0, ak * np.maximum(x, 0.0) ** alpha, 0.0)
        mean += c.sum(axis=0)
        m2 += (c * c).sum(axis=0)
    mean_o, m2_o = np.empty(G), np.empty(G)
    mean_o[o], m2_o[o] = mean / N0, m2 / N0
    return mean_o, m2_o
