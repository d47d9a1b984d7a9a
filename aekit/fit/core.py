"""Fixed-range maximum-likelihood fit: exponent, Fisher error, interval, log-likelihood, KS.

Vectorised over replicates: :func:`alpha_from_wbar` and :func:`interval_from_wbar` take arrays
of ``mean(w)`` (one per sample) so that coverage studies and bootstraps fit thousands of
samples in one call.

Intervals
---------
* continuous, untruncated: exact. ``sum ln(x/xmin)`` is Gamma(n, rate alpha - 1), so the
  equal-tailed interval from the Gamma quantiles has exactly the stated coverage at any n.
* every other case (truncated, discrete): profile likelihood (likelihood-ratio) interval,
  ``2 [l(alpha_hat) - l(alpha)] <= chi2_1(level)``; it follows the skew of the likelihood
  near alpha = 1 where a Wald interval from the Fisher error does not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from aekit.fit import _laws


@dataclass(frozen=True)
class Law:
    """A power law's support: continuous [xmin, xmax] or discrete xmin..xmax (xmax may be inf)."""

    discrete: bool
    xmin: float
    xmax: float

    @property
    def L(self) -> float:
        return float(np.log(self.xmax / self.xmin)) if np.isfinite(self.xmax) else np.inf

    @property
    def truncated(self) -> bool:
        return bool(np.isfinite(self.xmax))

    def solve(self, wbar: np.ndarray) -> np.ndarray:
        if self.discrete:
            return _laws.disc_solve(wbar, self.xmin, self.xmax)
        return 1.0 + _laws.cont_solve(wbar, self.L)

    def logq(self, alpha: np.ndarray) -> np.ndarray:
        if self.discrete:
            return _laws.disc_moments(alpha, self.xmin, self.xmax)[0]
        return _laws.cont_logq(np.asarray(alpha) - 1.0, self.L)

    def logq_mean(self, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ln Q(alpha) and E_alpha[w] in one pass (the discrete sums give both)."""
        if self.discrete:
            logq, m, _ = _laws.disc_moments(alpha, self.xmin, self.xmax)
            return logq, m
        return self.logq(alpha), _laws.cont_mean_var(np.asarray(alpha) - 1.0, self.L)[0]

    def mean_var(self, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.discrete:
            _, m, v = _laws.disc_moments(alpha, self.xmin, self.xmax)
            return m, v
        return _laws.cont_mean_var(np.asarray(alpha) - 1.0, self.L)

    def cdf(self, alpha: float, x: np.ndarray) -> np.ndarray:
        """P(X <= x) (x inside the support)."""
        x = np.asarray(x, float)
        if self.discrete:
            return _laws.disc_cdf(alpha, np.floor(x), self.xmin, self.xmax)
        return _laws.cont_cdf(alpha - 1.0, np.log(x / self.xmin), self.L)

    def sample(self, alpha: float, size, rng: np.random.Generator) -> np.ndarray:
        if self.discrete:
            return _laws.disc_sample(alpha, self.xmin, self.xmax, size, rng)
        w = _laws.cont_sample(np.full(size, alpha - 1.0), self.L, rng.random(size))
        x = self.xmin * np.exp(w)
        return np.minimum(x, self.xmax) if self.truncated else x

    def loglik_points(self, alpha: float, x: np.ndarray) -> np.ndarray:
        """Log density (continuous, per unit x) or log mass (discrete) at each point."""
        w = np.log(np.asarray(x, float) / self.xmin)
        out = -alpha * w - float(self.logq(np.array(alpha)))
        return out if self.discrete else out - np.log(self.xmin)

    def cramer_rao(self, alpha: float, n: int) -> float:
        """Cramer-Rao bound on the standard deviation of alpha_hat, 1/sqrt(n Var(w))."""
        return float(1.0 / np.sqrt(n * self.mean_var(np.array(alpha))[1]))


def alpha_from_wbar(law: Law, wbar: np.ndarray) -> np.ndarray:
    """MLE for each sample mean of w (vectorised)."""
    return np.asarray(law.solve(np.asarray(wbar, float)), float)


def sigma_from_alpha(law: Law, alpha: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Standard error from the Fisher information, 1/sqrt(n Var_alpha(ln X))."""
    _, v = law.mean_var(np.asarray(alpha, float))
    with np.errstate(divide="ignore"):
        return 1.0 / np.sqrt(np.asarray(n) * v)


def interval_from_wbar(
    law: Law, wbar: np.ndarray, alpha: np.ndarray, n: np.ndarray, level: float
) -> tuple[np.ndarray, np.ndarray, str]:
    """Confidence interval of alpha for each sample (exact Gamma or profile likelihood)."""
    wbar, alpha, n = np.broadcast_arrays(*(np.asarray(v, float) for v in (wbar, alpha, n)))
    if not law.discrete and not law.truncated:
        s = n * wbar  # sum of ln(x/xmin) ~ Gamma(n, rate beta)
        lo = stats.gamma.ppf(0.5 * (1 - level), n) / s
        hi = stats.gamma.ppf(0.5 * (1 + level), n) / s
        return 1.0 + lo, 1.0 + hi, "exact (Gamma)"
    q = 0.5 * stats.chi2.ppf(level, 1)
    h_hat = law.logq(alpha) + alpha * wbar
    sig = np.nan_to_num(sigma_from_alpha(law, alpha, n), nan=1.0, posinf=1.0)
    sig = np.clip(sig, 1e-4, 10.0)

    def excess(a):
        """n [h(a) - h(alpha_hat)] - q and its derivative n (wbar - E_a[w])."""
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            logq, m = law.logq_mean(a)
            d = n * (logq + a * wbar - h_hat) - q
        bad = np.isnan(d) | np.isinf(d)
        return np.where(bad, np.inf, d), np.where(bad, np.nan, n * (wbar - m))

    ends = []
    for side in (-1.0, 1.0):
        # h is convex: from a point beyond the root, Newton steps approach it monotonically
        step = 1.5 * np.sqrt(2 * q) * sig
        far = alpha + side * step
        for _ in range(60):  # expand until the likelihood has dropped by more than q
            d, _ = excess(far)
            ok = d > 0
            if ok.all():
                break
            step = np.where(ok, step, 2.0 * step)
            far = np.where(ok, far, alpha + side * step)
        near = alpha.copy()
        x = far
        for _ in range(60):
            d, dd = excess(x)
            pos = d > 0
            far = np.where(pos, x, far)
            near = np.where(pos, near, x)
            with np.errstate(invalid="ignore", divide="ignore"):
                xn = x - d / dd
            # keep inside the bracket (bisect when Newton cannot be trusted: the infinite
            # excess of an untruncated law at alpha <= 1)
            lo_b, hi_b = np.minimum(near, far), np.maximum(near, far)
            badn = ~np.isfinite(xn) | (xn <= lo_b) | (xn >= hi_b)
            xn = np.where(badn, 0.5 * (near + far), xn)
            done = np.abs(xn - x) <= 1e-12 * (1.0 + np.abs(x))
            x = xn
            if done.all():
                break
        ends.append(x)
    return ends[0], ends[1], "profile likelihood"


def ks_distance(law: Law, alpha: float, x_sorted: np.ndarray) -> float:
    """Exact two-sided KS distance sup |F_n - F| between the data and the fitted law.

    Continuous: ``max_i max(i/n - F(x_i), F(x_i) - (i-1)/n)`` over the sorted data (ties
    handled: the per-point form equals the supremum). Discrete: both step functions jump
    at integers only, so the supremum is attained at a data value or just before the next
    one (F evaluated at ``next - 1``).
    """
    x = np.asarray(x_sorted, float)
    n = x.size
    if law.discrete:
        v, c = np.unique(x, return_counts=True)
        e_after = np.cumsum(c) / n
        f_at = law.cdf(alpha, v)
        nxt = np.append(v[1:] - 1.0, np.nan)
        f_next = np.append(law.cdf(alpha, nxt[:-1]), 1.0)
        f_first = law.cdf(alpha, v[0] - 1.0) if v[0] > law.xmin else 0.0
        return float(max(np.max(e_after - f_at), np.max(f_next - e_after), f_first))
    f = law.cdf(alpha, x)
    i = np.arange(n)
    return float(max(np.max((i + 1) / n - f), np.max(f - i / n)))
