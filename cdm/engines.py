"""Monte Carlo engines: one line's history is a function of its birth strain and thresholds.

Lines are independent under strain control (no load redistribution), so no lattice is needed.
Each engine returns the raw events (unsorted) as arrays ``line``, ``eps``, ``k_before``, ``s``:

- :func:`run_records` — exact for tau = 1 in O(N0 ln K): restructuring i of a line happens at
  the running maximum of i.i.d. thresholds, so its events are the upper records of an i.i.d.
  sequence. In cumulative-hazard space record values advance by Exp(1) and the number of
  draws to the next record is geometric with success probability exp(-L) (spec section 5.1).
- :func:`run_matrix` — exact for any tau in O(N0 K): draws all K thresholds of a line and
  takes the running maximum (spec section 5.2).
- :func:`run_stepped` — naive strain stepping with step d_eps, the independent check and the
  benchmark baseline; it merges avalanches that fall into one step (a bias ~ d_eps).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cdm.disorder import Weibull
from cdm.errors import NumericalError, ParameterError

__all__ = ["make_births", "run_matrix", "run_records", "run_stepped"]

_KMAX_INT = float(2**62)
_LN2 = math.log(2.0)
_BLOCK = 1 << 16  # lines per block of the records sampler (arrays stay in L2 cache)
_CHUNK = 2_000_000  # threshold-matrix elements per chunk (16 MB of float64)


def make_births(params: Any, kind: str = "stratified",
                rng: np.random.Generator | None = None) -> np.ndarray:
    """Birth strains eps* of the N0 lines (line id = index), dimensionless.

    ``"stratified"``: eps*_i = -beta log1p(-(i + 1/2)/N0), reproducing N(eps) =
    N0 (1 - exp(-eps/beta)) within half a line. ``"random"``: i.i.d. Exp(beta).
    beta = 0: every line exists from eps = 0.
    """
    n = params.N0
    if kind not in ("stratified", "random"):
        raise ParameterError(f"births: expected 'stratified' or 'random', got {kind!r}")
    if params.beta == 0:
        return np.zeros(n)
    if kind == "stratified":
        return -params.beta * np.log1p(-(np.arange(n) + 0.5) / n)
    if rng is None:
        raise ParameterError("births: random births need a generator")
    return rng.exponential(params.beta, n)


def _strain(params: Any, y: np.ndarray) -> np.ndarray:
    """Local strain x = eps_d y^(1/alpha) of the dimensionless threshold y."""
    if params.alpha == 1.0:
        return params.eps_d * y
    return params.eps_d * y ** (1.0 / params.alpha)


def _strain_from_hazard(params: Any, L: np.ndarray) -> np.ndarray:
    """Local strain whose threshold has cumulative hazard L (one power for Weibull)."""
    if isinstance(params.disorder, Weibull):
        return params.eps_d * L ** (1.0 / (params.alpha * params.disorder.m))
    return _strain(params, params.disorder.hazard_inv(L))


def _hazard_budget(params: Any, xmax: np.ndarray) -> np.ndarray:
    """Cumulative hazard of the largest local strain each line reaches."""
    with np.errstate(over="ignore"):
        y = (np.maximum(xmax, 0.0) / params.eps_d) ** params.alpha
    return params.disorder.cum_hazard(y)


def run_records(params: Any, births: np.ndarray, eps_max: float, rng: np.random.Generator
                ) -> dict[str, np.ndarray]:
    """Exact records sampler for tau = 1 (see module docstring); vectorised over lines.

    The loop runs over record rank (a few tens of rounds even for 1e6 lines), never over lines
    or events. Geometric gaps are drawn in floating point, 1 + floor(E / -ln(1 - w)) with
    E ~ Exp(1), and capped at K - n before any integer cast (integer samplers overflow for
    tiny w).
    """
    if params.tau != 1.0:
        raise ParameterError(f"method: 'records' is exact only for tau = 1, got {params.tau:g}")
    born = np.flatnonzero(births < eps_max)
    if born.size <= _BLOCK:
        return _records_block(params, births, born, eps_max, rng)
    # blocks are copied into arrays sized from the expected count as they come, instead of
    # being kept until one final concatenation: that copy was 4 x 8 bytes per event of fresh
    # memory (slow to fault in) on top of the catalog
    out = _Growing(_expected_records(params, births[born], eps_max))
    for i in range(0, born.size, _BLOCK):
        out.append(_records_block(params, births, born[i:i + _BLOCK], eps_max, rng))
    return out.result()


def _expected_records(params: Any, births: np.ndarray, eps_max: float) -> int:
    """Events the records sampler will return, plus a 6-sigma margin.

    In cumulative-hazard space the records of a line are a unit-rate Poisson process, so a
    line has Poisson(Lmax) events, and at most the ~H_K records of K draws.
    """
    cap = math.log(params.K) + 1.0 if params.finite_K else math.inf  # >= H_K
    if math.isfinite(eps_max):
        with np.errstate(over="ignore"):
            lam = float(np.minimum(_hazard_budget(params, eps_max - births), cap).sum())
    else:
        lam = births.size * cap
    if not math.isfinite(lam) or lam > 2**31:
        return 2**20  # runaway lines (K = inf past eps_c) raise later; start small and grow
    return int(lam + 6.0 * math.sqrt(lam)) + 1024


class _Growing:
    """Columns of int64/float64 events appended block by block (grown x1.5 when full)."""

    def __init__(self, capacity: int) -> None:
        self._cap, self._n, self._cols = max(int(capacity), 1), 0, {}

    def append(self, part: dict[str, np.ndarray]) -> None:
        m = next(iter(part.values())).size
        if not self._cols:
            self._cols = {k: np.empty(max(self._cap, m), dtype=v.dtype) for k, v in part.items()}
        if self._n + m > self._cap:
            self._cap = max(int(1.5 * self._cap), self._n + m)
            for k, v in self._cols.items():
                grown = np.empty(self._cap, dtype=v.dtype)
                grown[:self._n] = v[:self._n]
                self._cols[k] = grown
        for k, v in part.items():
            self._cols[k][self._n:self._n + m] = v
        self._n += m

    def result(self) -> dict[str, np.ndarray]:
        return {k: v[:self._n] for k, v in self._cols.items()}


class _ExpPool:
    """Exp(1) variates drawn in bulk and handed out as slices.

    One generator call costs ~2 us whatever its size; the records sampler needs two small
    batches per round, so for small catalogs the calls, not the variates, would dominate.
    """

    def __init__(self, rng: np.random.Generator, size: int) -> None:
        self._rng, self._size = rng, max(int(size), 64)
        self._buf, self._pos = np.empty(0), 0

    def take(self, k: int) -> np.ndarray:
        if self._pos + k > self._buf.size:
            self._buf = self._rng.standard_exponential(max(k, self._size))
            self._pos = 0
        self._pos += k
        return self._buf[self._pos - k:self._pos]


def _log1mexp(L: np.ndarray, small_left: bool = True) -> tuple[np.ndarray, bool]:
    """-ln(1 - exp(-L)) > 0 for L > 0, and whether any L < ln 2 was seen.

    Two branches keep it accurate (and non-zero) for small and for large L alike; the second
    is skipped once no L < ln 2 is left (a line's L only grows).
    """
    rate = np.exp(-L)
    np.negative(np.log1p(-rate, out=rate), out=rate)
    if small_left:
        small = L < _LN2
        if small.any():
            rate[small] = -np.log(-np.expm1(-L[small]))
        else:
            small_left = False
    return rate, small_left


def _check_runaway(n_after: np.ndarray) -> None:
    """K = inf only: refuse counts beyond 2^62 (float draws lose integer exactness)."""
    if not (n_after < _KMAX_INT).all():
        raise NumericalError(
            "K = inf: a line restructures more than 2^62 times before eps_max; "
            "lower eps_max (below eps_c) or give a finite K"
        )


def _records_block(params: Any, births: np.ndarray, line: np.ndarray, eps_max: float,
                   rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Records sampler on one block of lines (blocks keep the working arrays in cache)."""
    K = float(params.K)
    Lmax = _hazard_budget(params, eps_max - births[line]) if math.isfinite(eps_max) \
        else np.full(line.size, np.inf)
    pool = _ExpPool(rng, 8 * line.size)
    L = pool.take(line.size).copy()  # first draw is the first record
    n = np.zeros(line.size)  # draws so far = restructurings before the event (float: exact)
    keep = Lmax >= L
    line, L, n, Lmax = line[keep], L[keep], n[keep], Lmax[keep]
    out_line, out_L, out_k, out_s = [line[:0]], [L[:0]], [n[:0]], [n[:0]]
    small_left = True  # L < ln 2 needs the other branch of log1mexp; a line's L only grows
    with np.errstate(divide="ignore", over="ignore"):
        while line.size:
            # -ln(1 - w) > 0, w = exp(-L) = P(next draw > L)
            rate, small_left = _log1mexp(L, small_left)
            # rate underflows to 0 only beyond L ~ 745: gap = inf, capped below
            gap = np.divide(pool.take(line.size), rate)
            np.floor(gap, out=gap)
            gap += 1.0
            s = np.minimum(gap, K - n, out=gap)
            if not math.isfinite(K):
                _check_runaway(n + s)
            out_line.append(line)
            out_L.append(L)
            out_k.append(n)
            out_s.append(s)
            n = n + s
            L = L + pool.take(line.size)
            alive = Lmax >= L
            if math.isfinite(K):
                alive &= n < K
            line, L, n, Lmax = line[alive], L[alive], n[alive], Lmax[alive]
    lines = np.concatenate(out_line)
    eps = _strain_from_hazard(params, np.concatenate(out_L))
    eps += births[lines]
    np.minimum(eps, eps_max, out=eps)
    return {
        "line": lines.astype(np.int64, copy=False),
        "eps": eps,
        "k_before": np.concatenate(out_k).astype(np.int64),
        "s": np.concatenate(out_s).astype(np.int64),
    }


def _thresholds_y(params: Any, rng: np.random.Generator, n: int, k0: np.ndarray | int,
                  width: int) -> np.ndarray:
    """Dimensionless thresholds y_k = X_k / tau^k for restructuring k -> k+1 (k = k0 + j)."""
    X = params.disorder.sample(rng, (n, width))
    if params.tau != 1.0:
        k = np.asarray(k0)[..., None] + np.arange(width) if np.ndim(k0) else k0 + np.arange(width)
        X = X * np.exp(-np.log(params.tau) * k)
    return X


def run_matrix(params: Any, births: np.ndarray, eps_max: float, rng: np.random.Generator
               ) -> dict[str, np.ndarray]:
    """Exact threshold-matrix engine for any tau: O(N0 K) work, chunked over lines.

    Every line gets its K thresholds; the state i is reached at the running maximum of the
    first i of them. A new maximum (record) starts an event whose size is the distance to the
    next record, or to K.
    """
    if not params.finite_K:
        raise ParameterError("method: 'matrix' needs a finite K (use 'records' for K = inf)")
    K = int(params.K)
    born = np.flatnonzero(births < eps_max)
    per = max(1, _CHUNK // K)
    parts: list[tuple[np.ndarray, ...]] = []
    for c0 in range(0, born.size, per):
        ids = born[c0:c0 + per]
        Y = _thresholds_y(params, rng, ids.size, 0, K)
        M = np.maximum.accumulate(Y, axis=1)
        rows, cols = np.nonzero(Y >= M)  # records (row-major: sorted by line, then k)
        last = np.ones(rows.size, dtype=bool)
        last[:-1] = rows[1:] != rows[:-1]
        nxt = np.empty_like(cols)
        nxt[:-1] = cols[1:]
        size = np.where(last, K - cols, nxt - cols)
        eps = births[ids[rows]] + _strain(params, Y[rows, cols])
        ok = eps <= eps_max
        parts.append((ids[rows[ok]], eps[ok], cols[ok], size[ok]))
    if not parts:
        return {"line": np.zeros(0, np.int64), "eps": np.zeros(0),
                "k_before": np.zeros(0, np.int64), "s": np.zeros(0, np.int64)}
    return {
        "line": np.concatenate([p[0] for p in parts]).astype(np.int64),
        "eps": np.concatenate([p[1] for p in parts]),
        "k_before": np.concatenate([p[2] for p in parts]).astype(np.int64),
        "s": np.concatenate([p[3] for p in parts]).astype(np.int64),
    }


def run_stepped(params: Any, births: np.ndarray, eps_max: float, rng: np.random.Generator,
                d_eps: float) -> dict[str, np.ndarray]:
    """Naive strain stepping (reference only): step eps by d_eps, relax every line.

    At each step every line whose load reaches its current threshold restructures, draws a
    new threshold and repeats until stable; all restructurings of a line within one step form
    one event recorded at the step's strain. Cost O(N0) per step.
    """
    if not (math.isfinite(eps_max)):
        raise ParameterError("eps_max: must be finite for method 'stepped'")
    if d_eps is None or not d_eps > 0:
        raise ParameterError(f"d_eps: must be > 0 for method 'stepped', got {d_eps!r}")
    K = params.K
    n_steps = math.ceil(eps_max / d_eps - 1e-9)
    N = births.size
    k = np.zeros(N, dtype=np.int64)
    # strain at which each line next restructures (birth + threshold of its current state)
    trig = births + _strain(params, _thresholds_y(params, rng, N, 0, 1)[:, 0])
    out_line, out_eps, out_k, out_s = [], [], [], []
    for step in range(1, n_steps + 1):
        eps = min(step * d_eps, eps_max)
        idx = np.flatnonzero(trig <= eps)
        if not idx.size:
            continue
        k0 = k[idx].copy()
        act = idx
        while act.size:
            k[act] += 1
            done = k[act] >= K
            new_y = _thresholds_y(params, rng, act.size, k[act], 1)[:, 0]
            trig[act] = np.where(done, np.inf, births[act] + _strain(params, new_y))
            act = act[trig[act] <= eps]
        out_line.append(idx)
        out_eps.append(np.full(idx.size, eps))
        out_k.append(k0)
        out_s.append(k[idx] - k0)
    cat = np.concatenate
    if not out_line:
        return {"line": np.zeros(0, np.int64), "eps": np.zeros(0),
                "k_before": np.zeros(0, np.int64), "s": np.zeros(0, np.int64)}
    return {"line": cat(out_line).astype(np.int64), "eps": cat(out_eps),
            "k_before": cat(out_k), "s": cat(out_s)}
