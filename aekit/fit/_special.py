"""Numerically stable special functions of the power-law family (all vectorised).

Every power law here is written in the log-variable ``w = ln(x / xmin)``. For the
continuous law with ``beta = alpha - 1`` on ``w in [0, L]`` (``L = ln(xmax / xmin)``)
``w`` is a truncated exponential with rate ``beta``; every moment is a function of
``t = beta * L`` alone and is evaluated here without the cancellation that the textbook
forms suffer near ``t = 0`` (the alpha = 1 case this project needs most).

For the discrete law the normalising sums ``S_p = sum_k w_k^p k^-alpha`` (with
``w_k = ln(k / ref)``) are computed by a short direct sum plus an Euler-Maclaurin tail
(midpoint form, corrections up to f'''), which is exact to ~1e-12 relative for any real
alpha, bounded or unbounded range. ``scipy.special.zeta`` (Hurwitz) would cover only
``alpha > 1`` and no log-moments, so it is used in the tests as a check, not here.
"""

from __future__ import annotations

import math

import numpy as np

# Taylor series coefficients: g(t) = 1/2 - sum B_2k t^(2k-1)/(2k)!,
# h(t) = -g'(t) = sum B_2k (2k-1) t^(2k-2)/(2k)!  (Bernoulli numbers B_2k)
_B2K = [1 / 6, -1 / 30, 1 / 42, -1 / 30, 5 / 66, -691 / 2730, 7 / 6, -3617 / 510]
_SMALL_T = 0.5


def _series_g(t: np.ndarray) -> np.ndarray:
    out = np.full_like(t, 0.5)
    for k, b in enumerate(_B2K, start=1):
        out -= b * t ** (2 * k - 1) / math.factorial(2 * k)
    return out


def _series_h(t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(t)
    for k, b in enumerate(_B2K, start=1):
        out += b * (2 * k - 1) * t ** (2 * k - 2) / math.factorial(2 * k)
    return out


def trunc_exp_mean(t: np.ndarray) -> np.ndarray:
    """E[w]/L of the truncated exponential with rate beta on [0, L], as a function of t = beta L.

    ``g(t) = 1/t - 1/(e^t - 1)``, decreasing from 1 (t -> -inf) through 1/2 (t = 0) to 0.
    """
    t = np.asarray(t, dtype=float)
    small = np.abs(t) < _SMALL_T
    ts = np.where(small, 1.0, t)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        big = 1.0 / ts - 1.0 / np.expm1(ts)
    return np.where(small, _series_g(np.where(small, t, 0.0)), big)


def trunc_exp_var(t: np.ndarray) -> np.ndarray:
    """Var[w]/L^2 of the truncated exponential, ``1/t^2 - 1/(4 sinh^2(t/2))`` (1/12 at t = 0)."""
    t = np.asarray(t, dtype=float)
    small = np.abs(t) < _SMALL_T
    ts = np.where(small, 1.0, t)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        big = 1.0 / ts**2 - 0.25 / np.sinh(0.5 * ts) ** 2
    return np.where(small, _series_h(np.where(small, t, 0.0)), big)


def log_phi0(z: np.ndarray) -> np.ndarray:
    """``ln((e^z - 1)/z)`` for any real z without overflow (0 at z = 0)."""
    z = np.asarray(z, dtype=float)
    pos = z > 0
    zs = np.where(z == 0, 1.0, np.abs(z))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        # z > 0: z + ln(1 - e^-z) - ln z ; z < 0: ln(1 - e^z) - ln|z|
        out = np.where(pos, zs + np.log(-np.expm1(-zs)), np.log(-np.expm1(-zs))) - np.log(zs)
    return np.where(z == 0, 0.0, out)


# --------------------------------------------------------------------------- discrete sums

_N_DIRECT = 64  # terms summed directly before the Euler-Maclaurin tail (error ~ (a/64)^5 * 3e-5)


def _phi_k(z: np.ndarray, k: int) -> np.ndarray:
    """``phi_k(z) = int_0^1 e^(z s) s^k ds`` for k = 0, 1, 2, stable for all real z."""
    z = np.asarray(z, dtype=float)
    small = np.abs(z) < 2.0
    out = np.empty(z.shape)
    if small.any():
        # Taylor series sum_j z^j / (j! (j + k + 1)); 2^26/26! < 1e-19
        zz = np.where(small, z, 0.0)
        ser = np.zeros(z.shape)
        for j in range(26, -1, -1):  # Horner in z with 1/j! folded in
            ser = ser * zz / (j + 1) + 1.0 / (j + k + 1)
        out = np.where(small, ser, out)
    if not small.all():
        zb = np.where(small, 1.0, z)
        with np.errstate(over="ignore", invalid="ignore"):
            ez = np.exp(zb)
            if k == 0:
                big = np.expm1(zb) / zb
            elif k == 1:
                big = (ez * (zb - 1.0) + 1.0) / zb**2
            else:
                big = (ez * (zb * zb - 2.0 * zb + 2.0) - 2.0) / zb**3
        out = np.where(small, out, big)
    return out


def _log_integral(c: np.ndarray, u0: np.ndarray, u1: np.ndarray, p: int) -> np.ndarray:
    """``int_{u0}^{u1} e^(c u) u^p du`` (u1 may be +inf when c < 0)."""
    d = u1 - u0
    inf = ~np.isfinite(d)
    ds = np.where(inf, 1.0, d)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        js = []
        for k in range(p + 1):
            finite = ds ** (k + 1) * _phi_k(c * ds, k)
            neg_c = np.where(c < 0, -c, np.nan)
            infinite = math.factorial(k) / neg_c ** (k + 1)
            js.append(np.where(inf, infinite, finite))
        total = np.zeros(np.broadcast(c, u0, u1).shape)
        for k in range(p + 1):
            total = total + math.comb(p, k) * u0 ** (p - k) * js[k]
        return np.exp(c * u0) * total


def _g_derivative(a: np.ndarray, y: np.ndarray, p: int, m: int) -> np.ndarray:
    """m-th derivative in y of ``y^-a (ln y)^p`` (0 at y = inf when a > 0)."""
    coeffs = [np.zeros_like(a) for _ in range(p + 1)]
    coeffs[p] = np.ones_like(a)
    c = -a
    for _ in range(m):
        coeffs = [c * coeffs[k] + ((k + 1) * coeffs[k + 1] if k < p else 0.0) for k in range(p + 1)]
        c = c - 1.0
    fin = np.isfinite(y)
    ys = np.where(fin, y, 1.0)
    lg = np.log(ys)
    poly = np.zeros_like(lg * a)
    for k in range(p, -1, -1):
        poly = poly * lg + coeffs[k]
    with np.errstate(over="ignore", under="ignore"):
        val = ys**c * poly
    return np.where(fin, val, 0.0)


def discrete_sums(
    alpha: np.ndarray, lo: np.ndarray, hi: np.ndarray, ref: np.ndarray, p_max: int = 2
) -> list[np.ndarray]:
    """``S_p = sum_{k=lo}^{hi} ln(k/ref)^p (k/ref)^-alpha`` for p = 0..p_max (broadcast).

    Parameters
    ----------
    alpha : array
        Exponents (any real; for ``hi = inf`` the sums diverge unless alpha > 1 and
        ``inf`` is returned).
    lo, hi : array
        Integer bounds (``hi`` may be ``inf``; ``hi < lo`` gives 0).
    ref : array
        Reference value of the log variable (the fit's xmin), keeps the sums near 1.
    """
    alpha, lo, hi, ref = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (alpha, lo, hi, ref))
    )
    k = lo[..., None] + np.arange(_N_DIRECT)
    inrange = k <= hi[..., None]
    w = np.log(k / ref[..., None])
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        base = np.where(inrange, np.exp(-alpha[..., None] * w), 0.0)
    sums = [np.sum(base * w**p, axis=-1) for p in range(p_max + 1)]
    # Euler-Maclaurin (midpoint form) for k = A..hi, A = lo + N_DIRECT
    a_start = lo + _N_DIRECT
    tail = hi >= a_start
    if np.any(tail):
        ya = (a_start - 0.5) / ref
        yb = (hi + 0.5) / ref
        diverge = ~np.isfinite(hi) & (alpha <= 1.0)
        c = 1.0 - alpha
        u0 = np.log(ya)
        u1 = np.log(yb)
        for p in range(p_max + 1):
            integ = ref * _log_integral(c, u0, u1, p)
            d1 = (_g_derivative(alpha, yb, p, 1) - _g_derivative(alpha, ya, p, 1)) / ref
            d3 = (_g_derivative(alpha, yb, p, 3) - _g_derivative(alpha, ya, p, 3)) / ref**3
            em = integ - d1 / 24.0 + 7.0 * d3 / 5760.0
            em = np.where(diverge, np.inf, em)
            sums[p] = sums[p] + np.where(tail, em, 0.0)
    return sums
