"""Goodness of fit by bootstrap (Clauset, Shalizi & Newman 2009, section 4.1).

* Fixed range: parametric bootstrap. ``n_boot`` samples of ``n_tail`` points are drawn from
  the fitted law, each refitted (alpha re-estimated) and its KS distance taken, all as one
  (replicates x points) array: no loop over replicates or points.
* ``xmin = "auto"``: CSN's semi-parametric bootstrap. Each replicate has n points; with
  probability ``n_tail / n`` a point comes from the fitted law, otherwise it is resampled from
  the data below xmin; the whole procedure (KS scan for xmin, then alpha) is rerun on it.
  The scan is vectorised, the loop is over replicates, with a progress bar when long.

p = fraction of replicates whose KS distance is at least the observed one. Its standard
error is ``sqrt(p (1-p) / n_boot)``: CSN's 2500 replicates give +-0.01.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np

from aekit.errors import FitError
from aekit.fit import _laws
from aekit.fit.core import Law, alpha_from_wbar

Progress = bool | Callable[[int, int], None] | None


def ks_rows(law: Law, alpha: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Exact KS distance of each row of ``y`` (sorted ascending) from the law at ``alpha[row]``."""
    B, m = y.shape
    a = np.asarray(alpha, float)[:, None]
    i = np.arange(m)[None, :]
    if not law.discrete:
        f = _laws.cont_cdf(a - 1.0, np.log(y / law.xmin), law.L)
        return np.maximum(np.max((i + 1) / m - f, axis=1), np.max(f - i / m, axis=1))
    if law.truncated and B * (law.xmax - law.xmin) < 5_000_000:
        k = np.arange(law.xmin, law.xmax + 1.0)
        logp = -a * np.log(k / law.xmin)[None, :]
        pmf = np.exp(logp - logp.max(axis=1, keepdims=True))
        table = np.cumsum(pmf, axis=1)
        table /= table[:, -1:]
        table = np.concatenate([np.zeros((B, 1)), table], axis=1)  # F(xmin - 1) = 0

        def cdf(v):
            idx = (v - law.xmin + 1.0).astype(np.int64)
            return np.take_along_axis(table, np.clip(idx, 0, table.shape[1] - 1), axis=1)
    else:
        def cdf(v):
            return _laws.disc_cdf(np.broadcast_to(a, v.shape), v, law.xmin, law.xmax)
    end = np.ones((B, m), dtype=bool)
    end[:, :-1] = y[:, :-1] != y[:, 1:]
    e_after = (i + 1) / m
    f_at = cdf(y)
    nxt = np.concatenate([y[:, 1:] - 1.0, y[:, -1:]], axis=1)
    f_next = cdf(nxt)
    f_next[:, -1] = 1.0
    t1 = np.where(end, e_after - f_at, -np.inf).max(axis=1)
    t2 = np.where(end, f_next - e_after, -np.inf).max(axis=1)
    first = cdf(np.maximum(y[:, :1] - 1.0, law.xmin))[:, 0] * (y[:, 0] > law.xmin)
    return np.maximum(np.maximum(t1, t2), first)


def _reporter(progress: Progress, total: int, desc: str):
    """Return (update, close) callables for a progress bar or callback."""
    if callable(progress) and not isinstance(progress, bool):
        state = {"done": 0}

        def update(k: int = 1) -> None:
            state["done"] += k
            progress(state["done"], total)

        return update, lambda: None
    if progress is False:
        return (lambda k=1: None), (lambda: None)
    from tqdm.auto import tqdm

    # None: a bar only on an interactive terminal (tqdm's disable=None)
    bar = tqdm(total=total, desc=desc, disable=None if progress is None else False,
               file=sys.stderr, leave=False)
    return bar.update, bar.close


def parametric_pvalue(
    law: Law,
    alpha: float,
    n_tail: int,
    ks_obs: float,
    n_boot: int,
    rng: np.random.Generator,
    progress: Progress = None,
) -> tuple[float, np.ndarray]:
    """p-value of the KS distance for a fixed range (vectorised over replicates)."""
    chunk = max(1, int(2_000_000 // max(n_tail, 1)))
    out = []
    update, close = _reporter(progress, n_boot, "bootstrap")
    try:
        done = 0
        while done < n_boot:
            b = min(chunk, n_boot - done)
            y = np.sort(law.sample(alpha, (b, n_tail), rng), axis=1)
            wbar = np.log(y / law.xmin).mean(axis=1)
            a = alpha_from_wbar(law, wbar)
            out.append(ks_rows(law, a, y))
            done += b
            update(b)
    finally:
        close()
    ks = np.concatenate(out)
    return float(np.mean(ks >= ks_obs)), ks


def semiparametric_pvalue(
    x_sorted: np.ndarray,
    law: Law,
    alpha: float,
    n_tail: int,
    ks_obs: float,
    n_boot: int,
    rng: np.random.Generator,
    *,
    min_tail: int,
    ks_convention: str = "exact",
    progress: Progress = None,
) -> tuple[float, np.ndarray]:
    """CSN's semi-parametric bootstrap p-value when xmin was chosen by the KS scan."""
    from aekit.fit.xmin import scan_xmin

    x = np.asarray(x_sorted, float)
    x = x[x <= law.xmax]
    n = x.size
    body = x[x < law.xmin]
    p_tail = n_tail / n
    ks = np.empty(n_boot)
    update, close = _reporter(progress, n_boot, "bootstrap (xmin scan)")
    try:
        for b in range(n_boot):
            m = int(rng.binomial(n, p_tail)) if body.size else n
            y = np.concatenate([law.sample(alpha, m, rng), rng.choice(body, n - m)]
                               if body.size else [law.sample(alpha, m, rng)])
            try:
                ks[b] = scan_xmin(np.sort(y), discrete=law.discrete, xmax=law.xmax,
                                  min_tail=min_tail, ks=ks_convention).ks
            except FitError:  # a replicate without any admissible xmin: count as a worse fit
                ks[b] = np.inf
            update(1)
    finally:
        close()
    return float(np.mean(ks >= ks_obs)), ks
