"""KS-minimising choice of xmin (Clauset, Shalizi & Newman 2009) — exact and fast.

Every distinct data value with at least ``min_tail`` points at or above it (and two distinct
values) is a candidate. For each, the MLE follows in O(1) from suffix sums of ln x
(continuous) or one vectorised root search (discrete), and the exact two-sided KS distance
is the supremum of ``|F_n - F|`` over the tail.

Computing every KS distance exactly costs O(n^2) (what ``powerlaw.Fit`` does: minutes at
n = 1e5). Instead a branch-and-bound gives the same minimum:

1. each candidate is evaluated at M ranks of its tail; the largest deviation there is a
   *lower* bound of its KS distance, and because F_n and F are both monotone the deviation
   between two evaluated ranks a < b is at most ``max(E(b) - F(a), F(b) - E(a))``, an
   *upper* bound;
2. candidates whose lower bound exceeds the smallest upper bound cannot win and are
   dropped; the rest are re-bounded with a finer grid (M = 64, then 1024);
3. survivors are evaluated exactly in order of their lower bound until the next lower bound
   exceeds the best exact distance.

The answer is identical to the exhaustive scan (tested against it); the cost is
O(n * 64 + survivors), a few seconds at n = 1e6.

Ties: the ECDF is evaluated with all tied points at once (the supremum of the step
function), the same for continuous and discrete data; the candidate set is the distinct
values. This is CSN's convention for discrete data; for continuous data with ties
(quakes, surnames) CSN's own code used the left-limit ECDF only, which is why their xmin
for those two sets is not reproduced exactly (see docs/fitting.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aekit.errors import FitError, ParameterError
from aekit.fit import _laws

_GRIDS = (32, 512)
_EXACT_BUDGET = 500_000  # padded elements per batch (bigger arrays only thrash the cache)


@dataclass(frozen=True)
class XminScan:
    """Result of the scan: chosen xmin, its exponent and KS distance, and diagnostics."""

    xmin: float
    alpha: float
    ks: float
    n_tail: int
    n_candidates: int
    n_exact: int


class _Tails:
    """Distinct values, counts and per-candidate exponents of one data set."""

    def __init__(
        self, x_sorted: np.ndarray, discrete: bool, xmax: float, min_tail: int, ks: str = "exact"
    ):
        v, c = np.unique(x_sorted, return_counts=True)
        self.v, self.discrete, self.xmax = v, discrete, xmax
        # CSN's continuous code compares F with the ECDF's left limits only: (i-1)/n
        self.csn = ks == "csn" and not discrete
        U = v.size
        # N[u] = points >= v[u]; N[U] = 0
        self.N = np.append(np.cumsum(c[::-1])[::-1], 0).astype(float)
        logv = self.logv = np.log(v)
        T = np.append(np.cumsum((c * logv)[::-1])[::-1], 0.0)
        # candidates: enough points and at least two distinct values in the tail
        cand = np.nonzero((self.N[:U] >= min_tail) & (np.arange(U) <= U - 2))[0]
        if cand.size == 0:
            raise FitError(
                f"xmin='auto': no candidate xmin leaves min_tail={min_tail} points with two "
                f"distinct values (n = {int(self.N[0])}); lower min_tail or give xmin"
            )
        self.cand = cand
        wbar = T[cand] / self.N[cand] - logv[cand]
        lo = v[cand]
        if discrete:
            self.alpha = _laws.disc_solve(wbar, lo, xmax)
        else:
            L = np.log(xmax / lo) if np.isfinite(xmax) else np.inf
            self.alpha = 1.0 + _laws.cont_solve(wbar, L)

    def cdf(self, k: np.ndarray, v_at: np.ndarray) -> np.ndarray:
        """Model CDF of candidate rows k (indices into cand) at values v_at (2-D)."""
        j = self.cand[k][:, None]
        a = self.alpha[k][:, None]
        if self.discrete:
            return _laws.disc_cdf(np.broadcast_to(a, v_at.shape), v_at, self.v[j], self.xmax)
        w = np.log(v_at) - self.logv[j]
        L = np.log(self.xmax) - self.logv[j] if np.isfinite(self.xmax) else np.inf
        return _laws.cont_cdf(a - 1.0, w, L)

    def _cont_cdf_idx(self, k: np.ndarray, g: np.ndarray) -> np.ndarray:
        j = self.cand[k][:, None]
        w = self.logv[g] - self.logv[j]
        beta = self.alpha[k][:, None] - 1.0
        if not np.isfinite(self.xmax):
            return -np.expm1(-beta * w)
        return _laws.cont_cdf(beta, w, np.log(self.xmax) - self.logv[j])

    def deviations(self, k: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The two one-sided deviations of candidates k at distinct-value indices g >= j:
        ``E(after v_g) - F(v_g)`` and ``F(just before v_{g+1}) - E(after v_g)``."""
        j = self.cand[k][:, None]
        U = self.v.size
        e_after = 1.0 - self.N[g + 1] / self.N[j]
        last = g >= U - 1
        gn = np.minimum(g + 1, U - 1)
        if self.discrete:
            f_at = self.cdf(k, self.v[g])
            f_next = np.where(last, 1.0, self.cdf(k, np.where(last, self.v[g], self.v[gn] - 1.0)))
        else:
            # continuous: F just before the next value is F at it; one evaluation serves both
            both = self._cont_cdf_idx(k, np.concatenate([g, gn], axis=1))
            f_at, f_next = both[:, : g.shape[1]], np.where(last, 1.0, both[:, g.shape[1]:])
        if self.csn:
            # CSN's term (E_after - 1/n) - F
            f_at = f_at + 1.0 / self.N[j]
        return e_after - f_at, f_next - e_after

    def bounds(self, k: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the KS distance of candidates k from m grid ranks."""
        j = self.cand[k]
        U = self.v.size
        q = np.linspace(0.0, 1.0, m)
        g = j[:, None] + np.floor(q[None, :] * (U - 1 - j)[:, None]).astype(np.int64)
        t1, t2 = self.deviations(k, g)
        lb = np.maximum(t1.max(axis=1), t2.max(axis=1))
        # between grid ranks a < b: E(u) - F(u) <= E(b) - F(a) = t1[b] + (F(b) - F(a)), and
        # F(next u) - E(u) <= t2[b] + (E(b) - E(a)); both increments are >= 0 and computed
        # from the monotone pieces
        jj = j[:, None]
        e = 1.0 - self.N[g + 1] / self.N[jj]
        fa = e - t1
        ub1 = t1[:, 1:] + (fa[:, 1:] - fa[:, :-1])
        ub2 = t2[:, 1:] + (e[:, 1:] - e[:, :-1])
        ub = np.maximum(ub1.max(axis=1), ub2.max(axis=1))
        return lb, np.maximum(lb, ub)

    def at_points(self, k: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Largest deviation of candidates k at given distinct-value indices (a lower bound)."""
        j = self.cand[k][:, None]
        valid = g >= j
        t1, t2 = self.deviations(k, np.where(valid, g, j))
        return np.where(valid, np.maximum(t1, t2), -np.inf).max(axis=1)

    def exact(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact KS distances of candidates k and the index where each is attained."""
        j = self.cand[k]
        U = self.v.size
        if U - j.min() > 20_000:  # long tails: one contiguous vector per candidate
            out = [self._exact_one(int(kk)) for kk in k]
            return np.array([o[0] for o in out]), np.array([o[1] for o in out], dtype=np.int64)
        width = int(U - j.min())
        g = j[:, None] + np.arange(width)[None, :]
        valid = g <= U - 1
        g = np.minimum(g, U - 1)
        t1, t2 = self.deviations(k, g)
        d = np.where(valid, np.maximum(t1, t2), -np.inf)
        arg = np.argmax(d, axis=1)
        return d[np.arange(k.size), arg], g[np.arange(k.size), arg]

    def _exact_one(self, k: int) -> tuple[float, int]:
        j = int(self.cand[k])
        n = self.N[j]
        e_after = 1.0 - self.N[j + 1 :] / n
        a = float(self.alpha[k])
        if self.discrete:
            f_at = _laws.disc_cdf(a, self.v[j:], self.v[j], self.xmax)
            f_next = np.append(_laws.disc_cdf(a, self.v[j + 1 :] - 1.0, self.v[j], self.xmax), 1.0)
        else:
            L = np.log(self.xmax) - self.logv[j] if np.isfinite(self.xmax) else np.inf
            f = _laws.cont_cdf(a - 1.0, self.logv[j:] - self.logv[j], L)
            f_at, f_next = f, np.append(f[1:], 1.0)
        if self.csn:
            f_at = f_at + 1.0 / n
        d = np.maximum(e_after - f_at, f_next - e_after)
        i = int(np.argmax(d))
        return float(d[i]), j + i


def scan_xmin(
    x_sorted: np.ndarray,
    *,
    discrete: bool,
    xmax: float = np.inf,
    min_tail: int = 10,
    exhaustive: bool = False,
    ks: str = "exact",
) -> XminScan:
    """Choose xmin by minimising the exact KS distance (branch-and-bound, exact answer).

    Parameters
    ----------
    x_sorted : ndarray
        Validated data, sorted ascending, all ``<= xmax``.
    discrete : bool
        Integer data and the discrete law.
    xmax : float
        Upper end of the fitted range (inf: untruncated).
    min_tail : int
        Smallest number of points at or above a candidate xmin.
    exhaustive : bool
        Evaluate every candidate exactly (O(n^2); for tests).
    ks : {"exact", "csn"}
        "exact": the two-sided supremum. "csn": for continuous data the statistic of CSN's
        published code, ``max |F(x_i) - (i-1)/n|`` (up to 1/n smaller), to reproduce their
        table; discrete data always use the exact supremum (as CSN's code does).
    """
    if ks not in ("exact", "csn"):
        raise ParameterError(f"ks: expected 'exact' or 'csn', got {ks!r}")
    t = _Tails(np.asarray(x_sorted, float), discrete, xmax, min_tail, ks)
    C = t.cand.size
    U = t.v.size
    rows = np.arange(C)
    tail_len = (U - t.cand).astype(float)
    # per-element cost of the discrete CDF is higher than the continuous one
    budget = _EXACT_BUDGET // (8 if discrete else 1)
    d = np.full(C, np.inf)
    if exhaustive or tail_len.sum() <= 0.4 * budget:
        for batch in _batches(rows, tail_len, budget):
            d[batch] = t.exact(batch)[0]
        n_exact = C
    else:
        d, n_exact = _branch_and_bound(t, tail_len, budget)
    dmin = float(np.min(d))
    # ties: the smallest xmin (largest tail) among the minimisers, as CSN
    k = int(np.nonzero(d <= dmin)[0].min())
    return XminScan(
        xmin=float(t.v[t.cand[k]]),
        alpha=float(t.alpha[k]),
        ks=dmin,
        n_tail=int(t.N[t.cand[k]]),
        n_candidates=C,
        n_exact=n_exact,
    )


def _batches(rows: np.ndarray, tail_len: np.ndarray, budget: float):
    """Split candidate rows (any order) into batches whose padded size stays within budget."""
    start = 0
    while start < rows.size:
        width = tail_len[rows[start]]
        stop = start + 1
        while stop < rows.size:
            w2 = max(width, tail_len[rows[stop]])
            if (stop - start + 1) * w2 > budget:
                break
            width, stop = w2, stop + 1
        yield rows[start:stop]
        start = stop


def _branch_and_bound(t: _Tails, tail_len: np.ndarray, budget: float):
    C = t.cand.size
    rows = np.arange(C)
    d = np.full(C, np.inf)
    lb = np.full(C, -np.inf)
    # 1. exact distances at anchors spread over the candidates; the index where each attains
    #    its supremum gives tight lower bounds for the candidates around it
    anchors = np.unique(np.linspace(0, C - 1, min(C, 48)).astype(np.int64))
    args = np.empty(anchors.size, dtype=np.int64)
    n_exact = 0
    for batch_pos in _batches(np.arange(anchors.size), tail_len[anchors], budget):
        dd, gg = t.exact(anchors[batch_pos])
        d[anchors[batch_pos]] = dd
        args[batch_pos] = gg
        n_exact += batch_pos.size
    best = float(d.min())
    # 2. lower bounds of all candidates at the arg-max of their 6 nearest anchors
    pos = np.searchsorted(anchors, rows)
    near = np.clip(pos[:, None] + np.arange(-3, 3)[None, :], 0, anchors.size - 1)
    pts = args[near]
    lb = _chunked1(lambda k, sel: t.at_points(k, pts[sel]), rows, 6, budget)
    alive = rows[(lb <= best) & ~np.isfinite(d)]
    # 3. survivors: bounds from a grid of ranks (the upper bounds may improve `best`)
    for m in _GRIDS:
        if alive.size <= 256:
            break
        lb_m, ub_m = _chunked(lambda k, m=m: t.bounds(k, m), alive, 2 * m, budget)
        lb[alive] = np.maximum(lb[alive], lb_m)
        best = min(best, float(ub_m.min()))
        alive = alive[lb[alive] <= best]
    # 4. exact evaluation in order of the lower bound; each result's arg-max tightens the
    #    bounds of the rest
    while alive.size:
        alive = alive[np.argsort(lb[alive], kind="stable")]
        batch = next(_batches(alive[:64], tail_len, budget))
        dd, gg = t.exact(batch)
        d[batch] = dd
        n_exact += batch.size
        best = min(best, float(dd.min()))
        rest = alive[batch.size:]
        rest = rest[lb[rest] <= best]
        if rest.size:
            pts = np.broadcast_to(gg[None, :], (rest.size, gg.size))
            lb_pts = _chunked1(lambda k, sel, pts=pts: t.at_points(k, pts[sel]), rest, gg.size,
                               budget)
            lb[rest] = np.maximum(lb[rest], lb_pts)
            rest = rest[lb[rest] <= best]
        alive = rest
    return d, n_exact


def _chunked(fn, rows: np.ndarray, per_row: int, budget: float):
    step = max(1, int(budget // per_row))
    parts = [fn(rows[s : s + step]) for s in range(0, rows.size, step)]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _chunked1(fn, rows: np.ndarray, per_row: int, budget: float):
    step = max(1, int(budget // per_row))
    return np.concatenate(
        [fn(rows[s : s + step], slice(s, s + step)) for s in range(0, rows.size, step)]
    )
