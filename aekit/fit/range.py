"""Widest acceptable fitting range [xmin, xmax] (Deluca & Corral 2013, Acta Geophys. 61:1351).

Candidate edges lie on a logarithmic grid over the data (``per_decade`` per decade, snapped
to integers for discrete data). Pairs are tried from the widest ``ln(xmax/xmin)`` down (ties:
more data first); for each the truncated law is fitted, its KS distance taken, and a Monte
Carlo p-value computed from ``n_sims`` samples of the fitted law *with alpha refitted in each*
(vectorised). The first pair with ``p >= p_threshold`` wins. Replicates run in batches and a
pair is abandoned as soon as it can no longer reach the threshold, and pairs whose Kolmogorov
p-value is below 1 % of the threshold are rejected without simulation, so rejections are cheap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from aekit.errors import FitError
from aekit.fit.bootstrap import Progress, ks_rows
from aekit.fit.core import Law, alpha_from_wbar, ks_distance


@dataclass(frozen=True)
class RangeChoice:
    xmin: float
    xmax: float
    alpha: float
    p_value: float
    ks: float
    n_tail: int
    n_tested: int


def _edges(x: np.ndarray, discrete: bool, per_decade: int) -> np.ndarray:
    lo, hi = np.log10(x[0]), np.log10(x[-1])
    k = max(2, int(np.ceil((hi - lo) * per_decade)) + 1)
    e = np.logspace(lo, hi, k)
    e[0], e[-1] = x[0], x[-1]
    return np.unique(np.round(e)) if discrete else e


def mc_pvalue(
    law: Law, alpha: float, n: int, ks_obs: float, n_sims: int, threshold: float,
    rng: np.random.Generator, batch: int = 25,
) -> float:
    """Monte Carlo p-value with alpha refitted per replicate; stops early once it cannot pass."""
    n_ge = 0
    done = 0
    while done < n_sims:
        b = min(batch, n_sims - done)
        y = np.sort(law.sample(alpha, (b, n), rng), axis=1)
        a = alpha_from_wbar(law, np.log(y / law.xmin).mean(axis=1))
        n_ge += int(np.sum(ks_rows(law, a, y) >= ks_obs))
        done += b
        if (n_ge + n_sims - done) / n_sims < threshold:  # cannot pass any more
            return n_ge / done
    return n_ge / n_sims


def widest_range(
    x_sorted: np.ndarray,
    *,
    discrete: bool,
    p_threshold: float = 0.1,
    n_sims: int = 100,
    min_tail: int = 10,
    per_decade: int = 10,
    rng: np.random.Generator | None = None,
    progress: Progress = None,
) -> RangeChoice:
    """The widest [xmin, xmax] on a log grid whose fitted power law has p >= p_threshold."""
    rng = np.random.default_rng() if rng is None else rng
    x = np.asarray(x_sorted, float)
    e = _edges(x, discrete, per_decade)
    i, j = np.triu_indices(e.size, k=1)
    a, b = e[i], e[j]
    cnt = np.searchsorted(x, b, side="right") - np.searchsorted(x, a, side="left")
    ok = cnt >= min_tail
    a, b, cnt = a[ok], b[ok], cnt[ok]
    order = np.lexsort((-cnt, -np.log(b / a)))
    tested = 0
    for k in order:
        lo, hi = float(a[k]), float(b[k])
        tail = x[(x >= lo) & (x <= hi)]
        if tail[0] == tail[-1]:
            continue
        law = Law(discrete, lo, hi)
        alpha = float(law.solve(np.array(np.log(tail / lo).mean())))
        ks = ks_distance(law, alpha, tail)
        tested += 1
        # Pre-screen: with a fitted exponent the null KS distance is stochastically smaller
        # than Kolmogorov's (Lilliefors), so a Kolmogorov p far below the threshold means
        # the Monte Carlo p is below it too; a 100x margin keeps the shortcut safe.
        if stats.kstwo.sf(ks, tail.size) < 0.01 * p_threshold:
            continue
        p = mc_pvalue(law, alpha, tail.size, ks, n_sims, p_threshold, rng)
        if p >= p_threshold:
            return RangeChoice(lo, hi, alpha, p, ks, int(tail.size), tested)
    raise FitError(
        f"xmax='auto': no range with at least {min_tail} values has p >= {p_threshold:g} "
        f"({tested} tested); the data are not a power law on any range of this grid"
    )
