"""The power-law family on a range: moments, normaliser, CDF, sampler and MLE (vectorised).

Continuous: density ``C x^-alpha`` on ``[xmin, xmax]`` (``xmax = inf`` allowed when alpha > 1).
Discrete: mass ``C k^-alpha`` on the integers ``xmin..xmax``.

Both are one-parameter exponential families in ``w = ln(x / xmin)``: the log-likelihood is
``l(alpha) = -n [ln Q(alpha) + alpha * mean(w)] + const`` and the MLE solves
``E_alpha[w] = mean(w)``, a monotone root that exists for every real alpha once the range is
bounded (alpha <= 1 included). ``Var_alpha(w)`` is the Fisher information per point.

All functions broadcast over alpha and the range bounds, so one call fits thousands of
bootstrap replicates or xmin candidates at once.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import special

from aekit.errors import FitError
from aekit.fit._special import (
    discrete_sums,
    log_phi0,
    trunc_exp_mean,
    trunc_exp_var,
)

# Exponent bracket for the discrete root search (continuous fits need none: the root is
# found in t = (alpha - 1) ln(xmax/xmin) between analytic bounds).
ALPHA_LO, ALPHA_HI = -30.0, 60.0

# ------------------------------------------------------------------------------ continuous


def cont_mean_var(beta: np.ndarray, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """E[w] and Var[w] of the continuous law, beta = alpha - 1, L = ln(xmax/xmin) (may be inf)."""
    beta, L = np.broadcast_arrays(np.asarray(beta, float), np.asarray(L, float))
    fin = np.isfinite(L)
    Ls = np.where(fin, L, 1.0)
    t = beta * Ls
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.where(fin, Ls * trunc_exp_mean(t), 1.0 / beta)
        v = np.where(fin, Ls**2 * trunc_exp_var(t), 1.0 / beta**2)
    return m, v


def cont_logq(beta: np.ndarray, L: np.ndarray) -> np.ndarray:
    """``ln int_0^L e^(-beta u) du`` (the normaliser in w; ``-ln beta`` when L = inf)."""
    beta, L = np.broadcast_arrays(np.asarray(beta, float), np.asarray(L, float))
    fin = np.isfinite(L)
    Ls = np.where(fin, L, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        untr = np.where(beta > 0, -np.log(np.where(beta > 0, beta, 1.0)), np.inf)
        return np.where(fin, np.log(Ls) + log_phi0(-beta * Ls), untr)


def cont_cdf(beta: np.ndarray, w: np.ndarray, L: np.ndarray) -> np.ndarray:
    """P(W <= w) for the continuous law (w = ln(x/xmin) >= 0)."""
    if np.ndim(L) == 0 and not np.isfinite(L):  # untruncated: the hot path of the xmin scan
        return -np.expm1(-np.asarray(beta, float) * np.asarray(w, float))
    beta, w, L = np.broadcast_arrays(*(np.asarray(v, float) for v in (beta, w, L)))
    fin = np.isfinite(L)
    Ls = np.where(fin, L, 1.0)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        untr = -np.expm1(-beta * w)
        ab = np.abs(beta)
        # ratio (1 - e^{-beta w}) / (1 - e^{-beta L}); for beta < 0 factor out e^{|beta| (w - L)}
        ratio = np.expm1(-ab * w) / np.expm1(-ab * Ls)
        tr = np.where(beta >= 0, ratio, np.exp(ab * (w - Ls)) * ratio)
        tr = np.where(beta == 0, w / Ls, tr)
    out = np.where(fin, tr, untr)
    return np.clip(out, 0.0, 1.0)


def cont_solve(wbar: np.ndarray, L: np.ndarray) -> np.ndarray:
    """MLE of beta = alpha - 1 from mean(w) on [0, L] (closed form 1/wbar when L = inf)."""
    if np.ndim(L) == 0 and not np.isfinite(L):
        with np.errstate(divide="ignore"):
            return 1.0 / np.asarray(wbar, float)
    wbar, L = np.broadcast_arrays(np.asarray(wbar, float), np.asarray(L, float))
    fin = np.isfinite(L)
    Ls = np.where(fin, L, 1.0)
    rho = np.clip(np.where(fin, wbar / Ls, 0.5), 1e-300, 1 - 1e-16)
    # g(t) = rho has its root in [-1/(1 - rho), 1/rho] (g(t) ~ 1/t and g(-t) = 1 - g(t))
    lo = -1.0 / (1.0 - rho)
    hi = 1.0 / rho
    t0 = np.clip(6.0 * (0.5 - rho), lo, hi)  # slope of g at 0 is -1/12

    def fun(t, idx):
        return trunc_exp_mean(t), -trunc_exp_var(t)

    t = newton_decreasing(fun, rho, lo, hi, t0)
    with np.errstate(divide="ignore"):
        return np.where(fin, t / Ls, 1.0 / wbar)


def cont_sample(
    beta: np.ndarray, L: np.ndarray, u: np.ndarray
) -> np.ndarray:
    """w = ln(x/xmin) from uniforms u by the inverse CDF of the continuous law."""
    beta, L, u = np.broadcast_arrays(*(np.asarray(v, float) for v in (beta, L, u)))
    fin = np.isfinite(L)
    Ls = np.where(fin, L, 1.0)
    bs = np.where(beta == 0, 1.0, beta)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        tr = -np.log1p(u * np.expm1(-bs * Ls)) / bs
        tr = np.where(beta == 0, u * Ls, tr)
        untr = -np.log1p(-u) / bs
    return np.where(fin, np.clip(tr, 0.0, Ls), untr)


# -------------------------------------------------------------------------------- discrete


def disc_moments(
    alpha: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ln Q, E[w], Var[w]) of the discrete law on lo..hi with w = ln(k/lo)."""
    s0, s1, s2 = discrete_sums(alpha, lo, hi, lo, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        m = s1 / s0
        v = np.maximum(s2 / s0 - m * m, 0.0)
        return np.log(s0), m, v


def disc_cdf(alpha: np.ndarray, k: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """P(X <= k) of the discrete law on lo..hi (k integer-valued, lo <= k).

    For alpha > 1 the Hurwitz zeta function (scipy) gives the tail sums directly (fast);
    otherwise (alpha <= 1, bounded range) the direct + Euler-Maclaurin sums are used.
    """
    alpha, k, lo, hi = np.broadcast_arrays(*(np.asarray(v, float) for v in (alpha, k, lo, hi)))
    shape = alpha.shape
    alpha, k, lo, hi = (v.reshape(-1) for v in (alpha, k, lo, hi))
    fast = alpha > 1.0
    out = np.empty(alpha.shape)
    if fast.any():
        a, kk, ll, hh = alpha[fast], k[fast], lo[fast], hi[fast]
        z_end = np.where(np.isfinite(hh), special.zeta(a, np.where(np.isfinite(hh), hh, 0) + 1),
                         0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[fast] = 1.0 - (special.zeta(a, kk + 1.0) - z_end) / (special.zeta(a, ll) - z_end)
    slow = ~fast
    if slow.any():
        a, kk, ll, hh = alpha[slow], k[slow], lo[slow], hi[slow]
        (s_all,) = discrete_sums(a, ll, hh, ll, 0)
        (s_above,) = discrete_sums(a, kk + 1.0, hh, ll, 0)
        with np.errstate(invalid="ignore"):
            out[slow] = 1.0 - s_above / s_all
    return np.clip(out, 0.0, 1.0).reshape(shape)


def disc_solve(wbar: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """MLE of alpha for the discrete law from mean(w), w = ln(k/lo); any real alpha if hi < inf."""
    wbar, lo, hi = np.broadcast_arrays(*(np.asarray(v, float) for v in (wbar, lo, hi)))
    shape = wbar.shape
    wbar, lo, hi = (v.reshape(-1) for v in (wbar, lo, hi))
    untr = ~np.isfinite(hi)
    a_lo = np.where(untr, 1.0 + 1e-12, ALPHA_LO)
    a_hi = np.full_like(wbar, ALPHA_HI)
    # start from the continuous law on [lo - 1/2, hi + 1/2] (the midpoint approximation)
    half = lo - 0.5
    wc = wbar + np.log(lo / half)
    Lc = np.where(untr, np.inf, np.log((hi + 0.5) / half))
    a0 = 1.0 + cont_solve(wc, Lc)
    a0 = np.clip(np.nan_to_num(a0, nan=2.0), a_lo + 1e-6, a_hi - 1e-6)

    def fun(a, idx):
        _, m, v = disc_moments(a, lo[idx], hi[idx])
        return m, -v

    return newton_decreasing(fun, wbar, a_lo, a_hi, a0).reshape(shape)


def disc_sample(
    alpha: float, lo: float, hi: float, size: tuple[int, ...] | int, rng: np.random.Generator
) -> np.ndarray:
    """Integers from the discrete law on lo..hi: exact table below lo + 10^4, above it the
    continuous law on [k - 1/2, k + 1/2) rounded (pmf error ~ alpha^2 / (24 k^2) < 1e-8)."""
    size = (size,) if np.isscalar(size) else tuple(size)
    top = min(hi, lo + 10_000 - 1)
    k = np.arange(lo, top + 1, dtype=float)
    logq, _, _ = disc_moments(np.array(alpha), np.array(lo), np.array(hi))
    pmf = np.exp(-alpha * np.log(k / lo) - logq)
    cum = np.cumsum(pmf)
    p_table = min(cum[-1], 1.0)
    u = rng.random(size)
    idx = np.searchsorted(cum, u * cum[-1] if top >= hi else u, side="right")
    out = np.empty(size)
    in_table = (idx < k.size) & ((u < p_table) | (top >= hi))
    out[in_table] = k[np.minimum(idx[in_table], k.size - 1)]
    rest = ~in_table
    if np.any(rest):
        a0 = top + 0.5
        L = np.log((hi + 0.5) / a0) if np.isfinite(hi) else np.inf
        w = cont_sample(np.full(int(rest.sum()), alpha - 1.0), L, rng.random(int(rest.sum())))
        out[rest] = np.clip(np.floor(a0 * np.exp(w) + 0.5), top + 1, hi)
    return out


# ------------------------------------------------------------------------- shared solver


def newton_decreasing(
    fun: Callable[[np.ndarray, tuple], tuple[np.ndarray, np.ndarray]],
    target: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    x0: np.ndarray,
    *,
    tol: float = 1e-13,
    maxit: int = 200,
) -> np.ndarray:
    """Vectorised safeguarded Newton for ``f(x) = target`` with f decreasing on [lo, hi].

    ``fun(x, idx)`` returns (f, f') for the still-active elements ``idx`` (a tuple from
    ``np.nonzero``) at their current values ``x``. Each element keeps a bracket; a Newton
    step leaving it is replaced by bisection, so convergence is guaranteed and quadratic
    near the root.
    """
    shape = np.broadcast(target, lo, hi, x0).shape
    target, lo, hi, x = (np.array(np.broadcast_to(v, shape), dtype=float).reshape(-1)
                         for v in (target, lo, hi, x0))
    active = np.ones(x.shape, dtype=bool)
    for _ in range(maxit):
        if not active.any():
            break
        idx = np.nonzero(active)
        xa = x[idx]
        f, d = fun(xa, idx)
        r = f - target[idx]
        lo_a = np.where(r > 0, xa, lo[idx])
        hi_a = np.where(r > 0, hi[idx], xa)
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = xa - r / d
        bad = ~np.isfinite(xn) | (xn <= lo_a) | (xn >= hi_a)
        xn = np.where(bad, 0.5 * (lo_a + hi_a), xn)
        xn = np.where(r == 0, xa, xn)  # already the root (the bracket has collapsed onto it)
        lo[idx], hi[idx] = lo_a, hi_a
        done = (np.abs(xn - xa) <= tol * (1.0 + np.abs(xa))) | (r == 0)
        x[idx] = xn
        still = active.copy()
        still[idx] = ~done
        active = still
    return x.reshape(shape)


def require_root_inside(alpha: np.ndarray, what: str) -> None:
    """Raise FitError when a discrete root search ended on the exponent bracket."""
    a = np.asarray(alpha)
    if np.any(a <= ALPHA_LO + 1e-6) or np.any(a >= ALPHA_HI - 1e-6):
        raise FitError(
            f"{what}: the maximum-likelihood exponent lies outside [{ALPHA_LO:g}, {ALPHA_HI:g}]"
            " (data concentrated at one end of the range)"
        )
